"""``stridemap simulate MODEL --strides N``: N strides of the controlled robot
(:class:`~stridemap.robot.controlled.ControlledMap`: controller, drive and leg damping; options
in :mod:`stridemap.cli.robot`) from a start apex, one row per stride: the apex state, the event
sequence and the energy flows (hip work, damper loss, battery energy, each leg's sweep and
voltage-limited time) as a table, ``--json`` or ``--csv``. A stride that fails ends the run:
the strides before it are printed, the failure is one line on stderr and the exit status is 1.

Example
-------
>>> from stridemap.cli.app import main
>>> main(["simulate", "scout2", "--strides", "1", "--csv"])   # doctest: +ELLIPSIS
stride,y,theta,xdot,thetadot,...
0
"""
from __future__ import annotations

import argparse
import csv
import io
import json
import math

import numpy as np

from .output import echo, echo_err
from .parsing import UsageError
from .robot import add_robot_options, controlled_map, drive_dict, robot_config

__all__ = ["add_parser", "cmd_simulate"]

SIMULATE_EXAMPLE = """examples:
  stridemap simulate scout2 --strides 10
  stridemap simulate scout2 --strides 20 --torque 25 28 --damping 45 --json
  stridemap simulate scout2 --strides 5 --config robot.toml --drive R_in=0.3 --csv"""


def add_parser(sub, common):
    """Add ``simulate`` (with the controlled robot's options) to the subparsers ``sub``; ``common``
    adds the model options."""
    ps = sub.add_parser("simulate", help="run N strides of the controlled robot (controller + drive + damping)",
                        epilog=SIMULATE_EXAMPLE, formatter_class=argparse.RawDescriptionHelpFormatter)
    common(ps)
    ps.add_argument("--strides", type=int, required=True, help="number of strides")
    ps.add_argument("--csv", action="store_true", help="print one CSV row per stride")
    add_robot_options(ps)
    ps.set_defaults(func=cmd_simulate)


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


def cmd_simulate(args):
    """Run the strides and print them; exit status 1 after a stride that failed."""
    from ..errors import StrideError
    from ..core.model import get_model
    if args.strides < 1:
        raise UsageError(f"--strides must be >= 1, got {args.strides}")
    if args.json and args.csv:
        raise UsageError("choose one of --json and --csv")
    model = get_model(args.model)
    cfg = robot_config(model, args)
    R = controlled_map(model, cfg)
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
        echo(json.dumps({
            "model": model.name, "params": R.params.as_dict(), "drive": drive_dict(cfg.drive),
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
        echo(buf.getvalue().rstrip("\n"))
    else:
        deg = math.degrees
        echo(f"{model.name} controlled: b = {R.params.b:g} N s/m, touchdown [deg] "
             + ", ".join(f"{deg(v):.3f}" for v in c.touchdown) + ", torque [N m] "
             + ", ".join(f"{v:g}" for v in c.torque) + ", sweep limit [deg] "
             + ", ".join(f"{deg(v):.3f}" for v in c.sweep_limit) + f" ({c.sweep_reference})")
        names = list(model.state_names)
        angular = {model.pitch_state, f"{model.pitch_state}dot"}     # printed in degrees
        labels = [n + ("[deg/s]" if n.endswith("dot") else "[deg]") if n in angular else n for n in names]
        widths = [max(10, len(lab) + 1) for lab in labels]

        def cell(n, v, w):
            return f"{deg(v):{w}.4f}" if n in angular else f"{v:{w}.5f}"
        echo("  n" + "".join(f"{lab:>{w}}" for lab, w in zip(labels, widths))
             + "   speed  W_hip[J] W_damp[J] W_bat[J]  sequence")
        for r in rows:
            echo(f"{r['stride']:3d}" + "".join(cell(n, r[n], w) for n, w in zip(names, widths))
                 + f" {r['speed']:7.4f} {r['hip_work']:8.3f} {r['damper_loss']:8.3f} {r['battery_energy']:8.3f}"
                 f"  {r['sequence']}")
    if error is not None:
        echo_err(f"error: {error}")
        return 1
    return 0
