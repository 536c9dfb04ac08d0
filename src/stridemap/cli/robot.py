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

from .parsing import Number, UsageError, assignments, option_name, parse_floats

__all__ = ["add_robot_options", "check_robot_model", "robot_preset", "robot_config", "controlled_map", "drive_dict"]


def add_robot_options(p, *, solve: bool = False):
    """Controller, drive and damping options (shared by ``simulate`` and ``solve --robot``)."""
    g = p.add_argument_group("controlled robot (stridemap.robot.config)")
    g.add_argument("--config", metavar="FILE.toml", help="controller, drive, params and start apex from TOML")
    g.add_argument("--torque", type=Number("N m"), nargs="+", metavar="NM", help="sweep torque per leg [N m]")
    g.add_argument("--sweep-limit-deg", type=Number("deg"), nargs="+", help="sweep-limit hip angle per leg [deg]")
    g.add_argument("--sweep-reference", choices=("body", "ground"), help="sweep limit on the hip (body) or absolute angle")
    g.add_argument("--drive", action="append", metavar="NAME=VALUE", help="a stridemap.robot.drive.DriveParams field (SI)")
    g.add_argument("--damping", type=Number("N s/m"), metavar="B",
                   help="leg damping per virtual leg [N s/m], every leg's declared damping parameter (Scout II: b; "
                        "default: the robot preset's); the same as --param b=B")
    if not solve:
        g.add_argument("--touchdown-deg", type=Number("deg"), nargs="+", help="touchdown angle per leg [deg]")
        g.add_argument("--state", help="start apex, comma-separated in the model's state order (SI, rad; "
                                       "stridemap models lists it)")


def check_robot_model(model) -> None:
    """Raise :class:`~stridemap.cli.parsing.UsageError`, in words, unless the bounding controller
    can drive ``model``: a hip torque declared by every leg
    (:func:`~stridemap.core.actuated.check_actuated`). A template without pitch has θ = 0."""
    from ..core.actuated import check_actuated
    from ..core.massiveactuated import check_massive_actuated
    from ..robot.controller import BoundingController
    legs = tuple(n or "leg" for n in model.gait.legs)
    n = len(legs)
    c = BoundingController(touchdown=(0.1,) * n, torque=(0.0,) * n, sweep_limit=(0.0,) * n, legs=legs)
    try:
        if model.massive:
            check_massive_actuated(model.massive_model, c)
        else:
            check_actuated(model, c)
    except ValueError as exc:
        raise UsageError(f"{exc} (stridemap models lists each model's inputs)") from None


def _check_controller_options(model, args) -> None:
    """The controller options of the command line, per leg and in degrees, before the configuration
    (which names its own keys) sees them."""
    legs = [n or "leg" for n in model.gait.legs]
    for dest, unit in (("touchdown_deg", "deg"), ("torque", "N m"), ("sweep_limit_deg", "deg")):
        v = getattr(args, dest, None)
        if v is None:
            continue
        if len(v) != len(legs):
            raise UsageError(f"{option_name(dest)} takes {len(legs)} value(s), one per leg ({' '.join(legs)}), "
                             f"got {len(v)}")
        for leg, x in zip(legs, v):
            if unit == "deg" and not abs(x) < 90:
                raise UsageError(f"{option_name(dest)} of leg {leg} must be within (-90, 90) deg from the vertical, "
                                 f"got {x:g}")
            if unit == "N m" and x < 0:
                raise UsageError(f"--torque of leg {leg} must be >= 0 N m (the magnitude of the backward sweep "
                                 f"torque), got {x:g}")
    if args.config is None and (getattr(args, "touchdown_deg", None) or args.sweep_limit_deg):
        preset = robot_preset(model)
        ctrl = {"touchdown_deg": (), "sweep_limit_deg": (), "torque": ()} if preset is None else preset.controller
        td = getattr(args, "touchdown_deg", None) or ctrl["touchdown_deg"]
        sw = args.sweep_limit_deg or ctrl["sweep_limit_deg"]
        torque = args.torque or ctrl["torque"]
        for leg, a, b, t in zip(legs, td, sw, torque):
            if t > 0 and not b < a:
                given = getattr(args, "touchdown_deg", None)
                raise UsageError(f"--sweep-limit-deg {b:g} of leg {leg} is not behind its touchdown angle {a:g} deg"
                                 f"{'' if given else ' (the default; --touchdown-deg sets it)'}: the leg sweeps back "
                                 f"from touchdown to the sweep limit, so choose a sweep limit below the touchdown "
                                 f"angle")


def robot_preset(model):
    """The robot preset whose defaults apply to ``model`` (its own in
    :data:`stridemap.robot.presets.PRESETS`), or None: a model no preset is for takes no defaults."""
    from ..robot.presets import PRESETS
    return PRESETS.get(model.name)


def robot_config(model, args):
    """The :class:`~stridemap.robot.config.RobotConfig` of the options: ``--config`` (or the
    defaults) overridden by ``--param``, ``--damping``, ``--drive``, the controller options and the
    start apex (``--state``, or ``--guess`` of ``solve --robot``).

    ``--damping B`` and ``--param b=...`` both set the damping and are refused together;
    ``--params FILE`` is not read by the controlled robot (its parameters are the ``[params]``
    table of ``--config``) and is refused."""
    from ..robot.config import build, load
    check_robot_model(model)  # before the config's per-leg defaults are checked against it
    if getattr(args, "params", None):
        raise UsageError(f"--params {args.params} is not read by the controlled robot: put the parameters in the "
                         f"[params] table of --config FILE.toml, or give --param NAME=VALUE")
    ov = {"params": {}, "drive": {}, "controller": {}}
    ov["params"].update(assignments(getattr(args, "param", None), "--param"))
    if args.damping is not None:   # every leg's declared damping parameter (Scout II: b)
        from ..core.actuated import leg_damping
        for n in dict.fromkeys(leg_damping(model)):
            if n in ov["params"]:
                raise UsageError(f"--param {n}={ov['params'][n]:g} and --damping {args.damping:g} both set the leg "
                                 f"damping {n}: give one of them")
            ov["params"][n] = args.damping
    _check_controller_options(model, args)
    ov["drive"].update(assignments(args.drive, "--drive"))
    for opt, key in (("touchdown_deg", "touchdown_deg"), ("torque", "torque"), ("sweep_limit_deg", "sweep_limit_deg")):
        v = getattr(args, opt, None)
        if v is not None:
            ov["controller"][key] = list(v)
    if args.sweep_reference:
        ov["controller"]["sweep_reference"] = args.sweep_reference
    state = getattr(args, "state", None) or getattr(args, "guess", None)
    if state:
        what = "--state" if getattr(args, "state", None) else "--guess"
        ov["start"] = parse_floats(state, what)
        if len(ov["start"]) != len(model.state_names):
            raise UsageError(f"{what} takes {len(model.state_names)} numbers: {','.join(model.state_names)} "
                             f"(SI, rad), got {len(ov['start'])}")
    legs = tuple(n or "leg" for n in model.gait.legs)
    src = "command-line options "
    preset = robot_preset(model)
    if args.config:
        return load(args.config, legs=legs, nstate=len(model.state_names), overrides=ov,
                    params_type=model.params_type, preset=preset)
    return build({}, source=src, legs=legs, nstate=len(model.state_names), overrides=ov,
                 params_type=model.params_type, preset=preset)


def controlled_map(model, cfg):
    """The :class:`~stridemap.robot.controlled.ControlledMap` of the configuration (its params,
    drive and sweep reference)."""
    from ..robot.controlled import ControlledMap
    params = model.default_params().replace(**cfg.params)
    return ControlledMap(params, drive=cfg.drive, sweep_reference=cfg.controller.sweep_reference, model=model)


def drive_dict(d) -> dict:
    """The drive parameters as {field: value}, for JSON."""
    return {f.name: getattr(d, f.name) for f in dataclasses.fields(d)}
