"""``stridemap simulate MODEL --strides N``: N strides of the controlled robot
(:class:`~stridemap.robot.controlled.ControlledMap`: controller, drive and leg damping; options
in :mod:`stridemap.cli.robot`) from a start apex, one row per stride: the apex state, the event
sequence and the energy flows (hip work, damper loss, battery energy, each leg's sweep and
voltage-limited time) as a table, ``--json`` or ``--csv``.

The run streams: a table or CSV row is printed as soon as its stride is computed, ``--json``
keeps the rows as they are computed and prints them at the end, and a progress bar (tqdm) runs on
stderr when stderr is a terminal (and stdout is not, or ``--json`` holds the rows back). N is at
most :data:`~stridemap.cli.parsing.MAX_STRIDES` unless ``$STRIDEMAP_MAX_STRIDES`` raises the
bound. A stride that fails ends the run: the strides before it are printed, the failure is one
line on stderr and the exit status is 1. Ctrl-C ends it too: every stride completed is kept (CSV
and table rows are already out; ``--json`` prints them with ``"interrupted": true``), stderr says
how many, and the exit status is :data:`~stridemap.cli.output.EXIT_INTERRUPTED`.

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
import math
import signal
import sys
import threading

import numpy as np

from ..errors import is_interrupt
from ..util.signals import sigint_ignored
from .output import EXIT_INTERRUPTED, echo, echo_err, echo_json, error_json
from .parsing import refuse_together, stride_count
from .report import leg_names
from .robot import add_robot_options, controlled_map, drive_dict, robot_config

__all__ = ["add_parser", "cmd_simulate", "stride_fields"]

SIMULATE_EXAMPLE = """examples:
  stridemap simulate scout2 --strides 10
  stridemap simulate scout2 --strides 20 --torque 28 30 --json
  stridemap simulate scout2 --strides 20 --config examples/robot.toml --csv"""


def add_parser(sub, common):
    """Add ``simulate`` (with the controlled robot's options) to the subparsers ``sub``; ``common``
    adds the model options."""
    ps = sub.add_parser("simulate", help="run N strides of the controlled robot (controller + drive + damping)",
                        epilog=SIMULATE_EXAMPLE, formatter_class=argparse.RawDescriptionHelpFormatter)
    common(ps)
    ps.add_argument("--strides", type=int, required=True,
                    help="number of strides (at most 10000 unless $STRIDEMAP_MAX_STRIDES allows more)")
    ps.add_argument("--csv", action="store_true", help="print one CSV row per stride")
    add_robot_options(ps)
    ps.set_defaults(func=cmd_simulate)


def stride_fields(model) -> list[str]:
    """The columns of a stride row (``--csv``; ``--json`` nests the same values by state and leg): ``stride``, the
    model's state names, the stride's summary and energy flows, then each leg's sweep time,
    voltage-limited time and lift-off angle."""
    legs = [n or "leg" for n in model.gait.legs]
    return (["stride", *model.state_names, "speed", "stride_time", "x_advance", "sequence", "energy_start",
             "energy_end", "hip_work", "damper_loss", "battery_energy"]
            + [f"{leg}_{k}" for leg in legs for k in ("sweep_time", "limited_time", "liftoff")])


def _emit(out, rows, row):
    """Print ``row`` (if ``out``) and count it in ``rows`` as one step for Ctrl-C: a SIGINT that
    arrives in between is raised after both (in the main thread), so that every row counted is
    printed and every row printed is counted."""
    if threading.current_thread() is not threading.main_thread() or not callable(signal.getsignal(signal.SIGINT)):
        if out is not None:
            out.row(row)
        rows.append(row)
        return
    hit = []
    previous = signal.signal(signal.SIGINT, lambda *_: hit.append(True))
    try:
        if out is not None:
            out.row(row)
        rows.append(row)
    finally:
        signal.signal(signal.SIGINT, previous)
    if hit:
        raise KeyboardInterrupt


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


def _json_stride(model, row) -> dict:
    """A stride row (:func:`stride_fields`) in the JSON schema's shapes: the state by name, each
    leg's sweep time, voltage-limited time and lift-off angle by leg."""
    legs = leg_names(model)
    out = {"stride": row["stride"], "state": {n: row[n] for n in model.state_names}}
    out.update({k: row[k] for k in ("speed", "stride_time", "x_advance", "sequence", "energy_start", "energy_end",
                                    "hip_work", "damper_loss", "battery_energy")})
    for k in ("sweep_time", "limited_time", "liftoff"):
        out[k] = {leg: row[f"{leg}_{k}"] for leg in legs}
    return out


class _Table:
    """The text output, a row at a time."""

    def __init__(self, model, R, c):
        deg = math.degrees
        self.names = list(model.state_names)
        self.angular = {model.pitch_state, f"{model.pitch_state}dot"}     # printed in degrees
        labels = [n + ("[deg/s]" if n.endswith("dot") else "[deg]") if n in self.angular else n for n in self.names]
        self.widths = [max(10, len(lab) + 1) for lab in labels]
        from ..core.actuated import leg_damping
        dampers = tuple(dict.fromkeys(leg_damping(model)))      # the legs' declared damping parameter(s)
        damping = ", ".join(f"{n} = {getattr(R.params, n):g}" for n in dampers)
        echo(f"{model.name} controlled: {damping} N s/m, touchdown [deg] "
             + ", ".join(f"{deg(v):.3f}" for v in c.touchdown) + ", torque [N m] "
             + ", ".join(f"{v:g}" for v in c.torque) + ", sweep limit [deg] "
             + ", ".join(f"{deg(v):.3f}" for v in c.sweep_limit) + f" ({c.sweep_reference})")
        echo("  n" + "".join(f"{lab:>{w}}" for lab, w in zip(labels, self.widths))
             + "   speed  W_hip[J] W_damp[J] W_bat[J]  sequence")

    def row(self, r):
        def cell(n, v, w):
            return f"{math.degrees(v):{w}.4f}" if n in self.angular else f"{v:{w}.5f}"
        echo(f"{r['stride']:3d}" + "".join(cell(n, r[n], w) for n, w in zip(self.names, self.widths))
             + f" {r['speed']:7.4f} {r['hip_work']:8.3f} {r['damper_loss']:8.3f} {r['battery_energy']:8.3f}"
             f"  {r['sequence']}", flush=True)


class _Csv:
    """The ``--csv`` output, a row at a time."""

    def __init__(self, model):
        self.names = stride_fields(model)
        echo(",".join(self.names))

    def row(self, r):
        buf = io.StringIO()
        csv.DictWriter(buf, fieldnames=self.names, lineterminator="\n").writerow(
            {k: (f"{v:.12g}" if isinstance(v, float) else v) for k, v in r.items()})
        echo(buf.getvalue().rstrip("\n"), flush=True)


def _progress_bar(args, total):
    """A tqdm bar on stderr when stderr is a terminal and the rows do not go to that terminal."""
    try:
        if not sys.stderr.isatty() or (not args.json and sys.stdout.isatty()):
            return None
    except (AttributeError, ValueError):
        return None
    from tqdm import tqdm
    return tqdm(total=total, desc="simulate", unit="stride", file=sys.stderr)


def cmd_simulate(args):
    """Run the strides, streaming them; exit status 1 after a stride that failed, 130 on Ctrl-C
    (the strides completed are kept)."""
    from ..errors import StrideError
    from ..core.model import get_model
    stride_count(args.strides, "--strides")
    refuse_together(args, "json", ["csv"], "choose one output format")
    model = get_model(args.model)
    cfg = robot_config(model, args)
    R = controlled_map(model, cfg)
    c = cfg.controller
    x = np.asarray(cfg.start, float)
    rows, error, error_obj, interrupted, out, bar = [], None, None, False, None, None
    try:
        for k in range(1, args.strides + 1):
            try:
                s = R.evaluate(x, c, jacobian=False)
            except StrideError as exc:
                error = f"stride {k}: {type(exc).__name__}: {exc}"
                error_obj = {**error_json(exc), "stride": k}
                break
            if out is None and not args.json:      # the header once the start is known to be valid
                out = _Csv(model) if args.csv else _Table(model, R, c)
            if bar is None and k == 1:
                bar = _progress_bar(args, args.strides)
            _emit(out, rows, _stride_row(k, model, s))
            if bar is not None:
                bar.update(1)
            x = s.next
    except BaseException as exc:
        if not is_interrupt(exc):
            raise
        interrupted = True
    with sigint_ignored():
        if bar is not None:
            bar.close()
        if out is None and not args.json and not interrupted:
            out = _Csv(model) if args.csv else _Table(model, R, c)      # the first stride failed
        if args.json:
            echo_json("simulate", {
                "model": model.name, "params": R.params.as_dict(), "drive": drive_dict(cfg.drive),
                "controller": {"inputs": dict(zip(c.input_names, map(float, c.inputs()))),
                               "sweep_reference": c.sweep_reference},
                "start": {n: float(v) for n, v in zip(model.state_names, cfg.start)},
                "strides": [_json_stride(model, r) for r in rows], "completed": len(rows),
                "error": error_obj, **({"interrupted": True} if interrupted else {})})
        if interrupted:
            n = len(rows)
            echo_err(f"interrupted: {n} of {args.strides} stride{'s' if args.strides != 1 else ''} completed"
                     + (" (all printed)" if n and not args.json else ""))
            return EXIT_INTERRUPTED
    if error is not None:
        echo_err(f"error: {error}")
        return 1
    return 0
