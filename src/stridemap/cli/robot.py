"""The controlled robot on the command line: the options and the configuration shared by
``stridemap simulate`` (:mod:`stridemap.cli.simulate`) and ``stridemap solve --robot``
(:mod:`stridemap.cli.solve`).

``stridemap simulate MODEL --strides N [--config FILE.toml] [controller and drive options]
[--json | --csv]`` runs N strides of :class:`~stridemap.robot.controlled.ControlledMap` from a start apex
and prints, per stride, the apex state, the event sequence and the energy flows (hip work,
damper loss, battery energy, each leg's sweep and voltage-limited time). ``stridemap solve
MODEL --robot ...`` finds the limit cycle of that controller (Newton on all four states,
:func:`stridemap.robot.limitcycle.limit_cycle`, from ``--guess`` or the start apex) and says which case it
is in. Options override the config file (:mod:`stridemap.robot.config`), which overrides the
defaults. The passive commands are unchanged.

Example
-------
>>> import argparse
>>> from stridemap.core.model import get_model
>>> p = argparse.ArgumentParser()
>>> _ = p.add_argument("model")
>>> add_robot_options(p)
>>> cfg = robot_config(get_model("scout2"), p.parse_args(["scout2", "--damping", "45", "--torque", "25", "28"]))
>>> cfg.params, cfg.controller.torque
({'b': 45.0}, (25.0, 28.0))
"""
from __future__ import annotations

import dataclasses

from .parsing import assignments, parse_floats

__all__ = ["add_robot_options", "robot_config", "controlled_map", "drive_dict"]


def add_robot_options(p, *, solve: bool = False):
    """Controller, drive and damping options (shared by ``simulate`` and ``solve --robot``)."""
    g = p.add_argument_group("controlled robot (stridemap.robot.config)")
    g.add_argument("--config", metavar="FILE.toml", help="controller, drive, params and start apex from TOML")
    g.add_argument("--torque", type=float, nargs="+", metavar="NM", help="sweep torque per leg [N m]")
    g.add_argument("--sweep-limit-deg", type=float, nargs="+", help="sweep-limit hip angle per leg [deg]")
    g.add_argument("--sweep-reference", choices=("body", "ground"), help="sweep limit on the hip (body) or absolute angle")
    g.add_argument("--drive", action="append", metavar="NAME=VALUE", help="a stridemap.robot.drive.DriveParams field (SI)")
    g.add_argument("--damping", type=float, metavar="B", help="leg damping per virtual leg [N s/m] (default 90)")
    if not solve:
        g.add_argument("--touchdown-deg", type=float, nargs="+", help="touchdown angle per leg [deg]")
        g.add_argument("--state", help="start apex y,theta,xdot,thetadot (SI, rad)")


def robot_config(model, args):
    """The :class:`~stridemap.robot.config.RobotConfig` of the options: ``--config`` (or the
    defaults) overridden by ``--param``, ``--damping``, ``--drive``, the controller options and the
    start apex (``--state``, or ``--guess`` of ``solve --robot``)."""
    from ..core.hybrid import check_controllable
    from ..robot.config import build, load
    check_controllable(model)  # before the config's per-leg defaults are checked against it
    ov = {"params": {}, "drive": {}, "controller": {}}
    ov["params"].update(assignments(getattr(args, "param", None), "--param"))
    if args.damping is not None:
        ov["params"]["b"] = args.damping
    ov["drive"].update(assignments(args.drive, "--drive"))
    for opt, key in (("touchdown_deg", "touchdown_deg"), ("torque", "torque"), ("sweep_limit_deg", "sweep_limit_deg")):
        v = getattr(args, opt, None)
        if v is not None:
            ov["controller"][key] = list(v)
    if args.sweep_reference:
        ov["controller"]["sweep_reference"] = args.sweep_reference
    state = getattr(args, "state", None) or getattr(args, "guess", None)
    if state:
        ov["start"] = parse_floats(state, "--state" if getattr(args, "state", None) else "--guess")
    legs = tuple(n or "leg" for n in model.gait.legs)
    src = "command-line options "
    if args.config:
        return load(args.config, legs=legs, nstate=len(model.state_names), overrides=ov,
                    params_type=model.params_type)
    return build({}, source=src, legs=legs, nstate=len(model.state_names), overrides=ov,
                 params_type=model.params_type)


def controlled_map(model, cfg):
    """The :class:`~stridemap.robot.controlled.ControlledMap` of the configuration (its params,
    drive and sweep reference)."""
    from ..robot.controlled import ControlledMap
    params = model.default_params().replace(**cfg.params)
    return ControlledMap(params, drive=cfg.drive, sweep_reference=cfg.controller.sweep_reference, model=model)


def drive_dict(d) -> dict:
    """The drive parameters as {field: value}, for JSON."""
    return {f.name: getattr(d, f.name) for f in dataclasses.fields(d)}
