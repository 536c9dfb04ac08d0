"""Command line of the controlled robot: ``stridemap simulate`` and ``stridemap solve --robot``.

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
>>> from stridemap.cli.app import main
>>> main(["simulate", "scout2", "--strides", "1", "--csv"])   # doctest: +ELLIPSIS
stride,y,theta,xdot,thetadot,...
0
"""
from __future__ import annotations

import csv
import io
import json
import math

import numpy as np

__all__ = ["add_robot_options", "add_simulate_parser", "cmd_simulate", "cmd_solve_robot"]

SIMULATE_EXAMPLE = """examples:
  stridemap simulate scout2 --strides 10
  stridemap simulate scout2 --strides 20 --torque 25 28 --damping 45 --json
  stridemap simulate scout2 --strides 5 --config robot.toml --drive R_in=0.3 --csv"""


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


def add_simulate_parser(sub, common, usage_error):
    import argparse
    ps = sub.add_parser("simulate", help="run N strides of the controlled robot (controller + drive + damping)",
                        epilog=SIMULATE_EXAMPLE, formatter_class=argparse.RawDescriptionHelpFormatter)
    common(ps)
    ps.add_argument("--strides", type=int, required=True, help="number of strides")
    ps.add_argument("--csv", action="store_true", help="print one CSV row per stride")
    add_robot_options(ps)
    ps.set_defaults(func=lambda a: cmd_simulate(a, usage_error))


def _config(model, args, usage_error, floats):
    from ..core.hybrid import check_controllable
    from ..robot.config import build, load
    check_controllable(model)  # before the config's per-leg defaults are checked against it
    ov = {"params": {}, "drive": {}, "controller": {}}
    from .app import assignments
    ov["params"].update(assignments(getattr(args, "param", None), "--param", usage_error))
    if args.damping is not None:
        ov["params"]["b"] = args.damping
    ov["drive"].update(assignments(args.drive, "--drive", usage_error))
    for opt, key in (("touchdown_deg", "touchdown_deg"), ("torque", "torque"), ("sweep_limit_deg", "sweep_limit_deg")):
        v = getattr(args, opt, None)
        if v is not None:
            ov["controller"][key] = list(v)
    if args.sweep_reference:
        ov["controller"]["sweep_reference"] = args.sweep_reference
    state = getattr(args, "state", None) or getattr(args, "guess", None)
    if state:
        ov["start"] = floats(state, "--state" if getattr(args, "state", None) else "--guess")
    legs = tuple(n or "leg" for n in model.gait.legs)
    src = "command-line options "
    if args.config:
        return load(args.config, legs=legs, nstate=len(model.state_names), overrides=ov,
                    params_type=model.params_type)
    return build({}, source=src, legs=legs, nstate=len(model.state_names), overrides=ov,
                 params_type=model.params_type)


def _robot(model, cfg):
    from ..robot.controlled import ControlledMap
    params = model.default_params().replace(**cfg.params)
    return ControlledMap(params, drive=cfg.drive, sweep_reference=cfg.controller.sweep_reference, model=model)


def _stride_row(k, model, s):
    row = {"stride": k}
    row.update({n: float(v) for n, v in zip(model.state_names, s.next)})
    legs = [n or "leg" for n in model.gait.legs]
    row.update({"speed": s.speed, "stride_time": s.stride_time, "x_advance": s.x_advance,
                "sequence": s.label or " > ".join(s.sequence), "energy_start": s.energy_start,
                "energy_end": s.energy_end, "hip_work": s.hip_work, "damper_loss": s.damper_loss,
                "battery_energy": s.battery_energy})
    for i, leg in enumerate(legs):
        row[f"{leg}_sweep_time"] = float(s.sweep_time[i])
        row[f"{leg}_limited_time"] = float(s.limited_time[i])
        row[f"{leg}_liftoff"] = float(s.liftoff[i])
    return row


def cmd_simulate(args, usage_error):
    from .app import _floats, _print
    from ..errors import StrideError
    from ..core.model import get_model
    if args.strides < 1:
        raise usage_error(f"--strides must be >= 1, got {args.strides}")
    if args.json and args.csv:
        raise usage_error("choose one of --json and --csv")
    model = get_model(args.model)
    cfg = _config(model, args, usage_error, _floats)
    R = _robot(model, cfg)
    x = np.asarray(cfg.start, float)
    rows, error = [], None
    for k in range(1, args.strides + 1):
        try:
            s = R.evaluate(x, cfg.controller, jacobian=False)
        except StrideError as exc:
            error = f"stride {k}: {type(exc).__name__}: {exc}"
            break
        rows.append(_stride_row(k, model, s))
        x = s.next
    c = cfg.controller
    if args.json:
        _print(json.dumps({
            "model": model.name, "params": R.params.as_dict(), "drive": _drive_dict(cfg.drive),
            "controller": {"inputs": dict(zip(c.input_names, c.inputs())), "sweep_reference": c.sweep_reference},
            "start": dict(zip(model.state_names, cfg.start)), "strides": rows, "completed": len(rows),
            "error": error}, indent=2))
    elif args.csv:
        buf = io.StringIO()
        names = list(rows[0]) if rows else ["stride"] + list(model.state_names)
        w = csv.DictWriter(buf, fieldnames=names, lineterminator="\n")
        w.writeheader()
        for r in rows:
            w.writerow({k: (f"{v:.12g}" if isinstance(v, float) else v) for k, v in r.items()})
        _print(buf.getvalue().rstrip("\n"))
    else:
        deg = math.degrees
        _print(f"{model.name} controlled: b = {R.params.b:g} N s/m, touchdown [deg] "
               + ", ".join(f"{deg(v):.3f}" for v in c.touchdown) + ", torque [N m] "
               + ", ".join(f"{v:g}" for v in c.torque) + ", sweep limit [deg] "
               + ", ".join(f"{deg(v):.3f}" for v in c.sweep_limit) + f" ({c.sweep_reference})")
        names = list(model.state_names)
        angular = {model.pitch_state, f"{model.pitch_state}dot"}     # printed in degrees
        labels = [n + ("[deg/s]" if n.endswith("dot") else "[deg]") if n in angular else n for n in names]
        widths = [max(10, len(lab) + 1) for lab in labels]

        def cell(n, v, w):
            return f"{deg(v):{w}.4f}" if n in angular else f"{v:{w}.5f}"
        _print("  n" + "".join(f"{lab:>{w}}" for lab, w in zip(labels, widths))
               + "   speed  W_hip[J] W_damp[J] W_bat[J]  sequence")
        for r in rows:
            _print(f"{r['stride']:3d}" + "".join(cell(n, r[n], w) for n, w in zip(names, widths))
                   + f" {r['speed']:7.4f} {r['hip_work']:8.3f} {r['damper_loss']:8.3f} {r['battery_energy']:8.3f}"
                   f"  {r['sequence']}")
    if error is not None:
        from .app import _err
        _err(f"error: {error}")
        return 1
    return 0


def _drive_dict(d):
    import dataclasses
    return {f.name: getattr(d, f.name) for f in dataclasses.fields(d)}


def cmd_solve_robot(args, usage_error):
    from .app import _floats, _print
    from ..robot.limitcycle import limit_cycle
    from ..core.model import get_model
    model = get_model(args.model)
    for opt in ("apex_height", "speed", "pitch_rate_deg", "pin"):
        if getattr(args, opt, None) is not None:
            raise usage_error(f"--{opt.replace('_', '-')} is for the passive schemes; the robot's limit cycle is "
                              f"isolated: give the controller and --guess")
    if args.neutral:
        raise usage_error("--neutral is for the passive SLIP; the robot's limit cycle is isolated")
    cfg = _config(model, args, usage_error, _floats)
    R = _robot(model, cfg)
    cyc = limit_cycle(R, cfg.controller, cfg.start)
    s, st = cyc.stride, cyc.stability
    p = R.params
    eps = cyc.specific_resistance(p.m, p.g)
    what = ("isolated fixed point of the dissipative controlled map (Newton on all "
            f"{len(model.state_names)} states, every eigenvalue counts)" if cyc.case == "isolated" else
            "member of a family of the conservative map (no damping, no torque: the energy eigenvalue is removed)")
    if args.json:
        c = cfg.controller
        _print(json.dumps({
            "model": model.name, "case": cyc.case, "converged": True, "params": p.as_dict(),
            "drive": _drive_dict(cfg.drive),
            "controller": {"inputs": dict(zip(c.input_names, c.inputs())), "sweep_reference": c.sweep_reference},
            "iterations": cyc.iterations, "residual": cyc.residual, "evaluations": cyc.evaluations,
            "state": dict(zip(model.state_names, map(float, cyc.state))), "speed": cyc.speed,
            "stride_time": s.stride_time, "sequence": list(s.sequence), "sequence_label": s.label,
            "hip_work": s.hip_work, "damper_loss": s.damper_loss, "battery_energy": s.battery_energy,
            "mechanical_power": cyc.mechanical_power, "electrical_power": cyc.electrical_power,
            "specific_resistance": eps, "sweep_time": s.sweep_time.tolist(), "limited_time": s.limited_time.tolist(),
            "eigenvalues": [[float(z.real), float(z.imag)] for z in st.eigenvalues],
            "spectral_radius": st.spectral_radius, "verdict": st.verdict, "stable": st.stable,
            "A": s.A.tolist(), "B": s.B.tolist()}, indent=2))
        return 0
    deg = math.degrees
    _print(f"{model.name} controlled limit cycle: converged in {cyc.iterations} iterations "
           f"(residual {cyc.residual:.2e}, {cyc.evaluations} map evaluations)")
    _print(f"  case: {what}")
    _print("  state: " + ", ".join(
        f"{n} = {deg(v):.6g} deg{'/s' if 'dot' in n else ''}" if n.startswith("theta") else f"{n} = {v:.8g}"
        for n, v in zip(model.state_names, cyc.state)))
    _print(f"  speed {cyc.speed:.4f} m/s, stride time {s.stride_time:.4f} s, sequence: {' -> '.join(s.sequence)} ({s.label})")
    _print(f"  per stride: hip work {s.hip_work:.3f} J, damper loss {s.damper_loss:.3f} J, battery {s.battery_energy:.3f} J; "
           f"power {cyc.mechanical_power:.2f} W mechanical, {cyc.electrical_power:.2f} W electrical; "
           f"specific resistance {eps:.3f}")
    _print("  eigenvalues of A: " + ", ".join(f"{z.real:.6f}{z.imag:+.6f}j" for z in st.eigenvalues))
    _print(f"  spectral radius {st.spectral_radius:.6f}: {st.verdict}")
    return 0
