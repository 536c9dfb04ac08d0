"""``stridemap family MODEL --apex-height Y --speed V``: the symmetric fixed-point family continued
in pitch rate (:func:`stridemap.solvers.continuation.symmetric_family`).

``--csv FILE`` streams one row per point (:func:`csv_fields`) to a hidden temporary file next to
FILE and renames it over FILE only when the family is complete (:mod:`stridemap.util.atomic`). On
Ctrl-C the points completed so far are printed (``--json``: with ``"interrupted": true``), FILE is
left as it was and their rows go to ``<stem>.partial.csv``; the exit status is
:data:`~stridemap.cli.output.EXIT_INTERRUPTED`.

Example
-------
>>> from stridemap.core.model import get_model
>>> csv_fields(get_model("scout2"))[:8]
['y', 'theta', 'xdot', 'thetadot', 'gamma_b_td', 'gamma_f_td', 'gamma_b_lo', 'gamma_f_lo']
"""
from __future__ import annotations

import argparse
import csv
import io
import math
import os
import sys
import time

from ..core.model import get_model
from ..solvers.fixedpoint import MAX_PITCH_RATE
from .options import model_params, return_map
from ..util.signals import sigint_ignored
from .output import EXIT_INTERRUPTED, echo, echo_err, echo_json
from .parsing import Number, UsageError, require
from .report import fixed_point_json

__all__ = ["add_parser", "cmd_family", "csv_fields"]

FAMILY_EXAMPLE = """example:
  stridemap family scout2 --apex-height 0.35 --speed 1 --pitch-rate-deg-max 300 --csv family.csv
  (MODEL: any model with the symmetric scheme, two legs on a pitching body: a registered name or the path of
  a template file; stridemap models lists the schemes)"""


def add_parser(sub, common):
    """Add ``family`` to the subparsers ``sub``; ``common`` adds the model options."""
    pf = sub.add_parser("family", help="continue the symmetric fixed-point family in pitch rate",
                        epilog=FAMILY_EXAMPLE, formatter_class=argparse.RawDescriptionHelpFormatter)
    common(pf)
    pf.add_argument("--apex-height", type=Number("m", positive=True), help="apex height y [m]")
    pf.add_argument("--speed", type=Number("m/s", positive=True), help="forward speed xdot [m/s]")
    pf.add_argument("--pitch-rate-deg-max", type=Number("deg/s"), default=300.0,
                    help="largest pitch rate [deg/s], in (0, 3600] (default 300)")
    pf.add_argument("--max-points", type=int, default=200, help="at most this many points")
    pf.add_argument("--csv", metavar="FILE", help="write one row per point")
    pf.set_defaults(func=cmd_family)


def csv_fields(model) -> list[str]:
    """``family --csv`` columns: the model's state names, then each leg's touchdown and lift-off
    angle [rad] (``gamma_<leg>_td`` / ``gamma_<leg>_lo``, the leg's initial where the initials are
    unique: Scout II's ``gamma_b_td``, ``gamma_f_td``, …), then the fixed point's summary."""
    legs = [n or "leg" for n in model.gait.legs]
    tags = [n[0] for n in legs] if len({n[0] for n in legs}) == len(legs) else legs
    return [*model.state_names, *(f"gamma_{t}_td" for t in tags), *(f"gamma_{t}_lo" for t in tags),
            "energy", "stride_time", "sequence", "spectral_radius", "stable", "verdict", "residual"]


def _csv_line(values) -> str:
    buf = io.StringIO()
    csv.writer(buf).writerow(values)
    return buf.getvalue()


def _csv_row(p) -> str:
    return _csv_line([*p.state, *p.touchdown, *p.liftoff, p.energy, p.stride.stride_time, p.stride.label,
                      p.stability.spectral_radius, int(p.stability.stable), p.stability.verdict, p.residual])


def cmd_family(args):
    """Continue the family, streaming ``--csv`` rows, and print it (or what was completed)."""
    from ..util.atomic import AtomicTextFile
    from ..solvers.continuation import FamilyInterrupted, symmetric_family
    model = get_model(args.model)
    if not model.has_symmetric_scheme:
        raise UsageError(f"family needs the symmetric scheme (two legs on a pitching body, Section 4.2); "
                         f"{model.name} has {model.nlegs} leg(s)")
    require(args, "apex_height", "speed")
    top = math.degrees(MAX_PITCH_RATE)
    if not (0 < args.pitch_rate_deg_max <= top):
        raise UsageError(f"--pitch-rate-deg-max must be > 0 deg/s and at most {top:g} deg/s (as solve and the "
                         f"sweep specs), got {args.pitch_rate_deg_max:g}")
    if args.max_points < 1:
        raise UsageError(f"--max-points must be >= 1, got {args.max_points}")
    params = model_params(model, args)
    P = return_map(model, params, args)
    out = None
    if args.csv:                 # fail before computing if FILE cannot be written
        try:
            out = AtomicTextFile(args.csv, newline="")
            out.write(_csv_line(csv_fields(model)))
        except OSError as exc:
            if out is not None:
                out.discard()
            raise UsageError(f"cannot write --csv {args.csv}: {exc.strerror or exc}") from None

    def on_point(p):             # stream each row to the temporary file as its point completes
        out.write(_csv_row(p))
        out.flush()

    bar = None
    if not args.json and sys.stderr.isatty():
        from tqdm import tqdm
        bar = tqdm(total=args.max_points, desc="family", unit="pt", file=sys.stderr)
    t0 = time.perf_counter()
    try:
        fam = symmetric_family(P, args.apex_height, args.speed,
                               thetadot_max=math.radians(args.pitch_rate_deg_max), max_points=args.max_points,
                               progress=(lambda n: bar.update(1)) if bar else None,
                               on_point=on_point if out is not None else None)
    except FamilyInterrupted as exc:
        with sigint_ignored():
            if bar:
                bar.close()
            return _family_interrupted(model, params, args, exc.family, out, time.perf_counter() - t0)
    except BaseException:
        if out is not None:
            out.discard()
        raise
    wall = time.perf_counter() - t0
    if bar:
        bar.close()
    if out is not None:
        out.commit()
    _family_output(model, params, args, fam, wall)
    return 0


def _family_interrupted(model, params, args, fam, out, wall):
    from ..util.atomic import atomic_text_writer, partial_path
    n = len(fam.points)
    where = ""
    if out is not None:
        out.discard()            # the stream may lag the family by a row: write the partial file anew
        untouched = f"{args.csv} left as it was" if os.path.exists(args.csv) else f"{args.csv} not written"
        if n == 0:
            where = f"; {untouched}"
        else:
            kept = partial_path(args.csv)
            with atomic_text_writer(kept, newline="") as fh:
                fh.write(_csv_line(csv_fields(model)))
                for p in fam.points:
                    fh.write(_csv_row(p))
            where = f"; the {n} rows are in {kept} ({untouched})"
    echo_err(f"interrupted: {n} point{'s' if n != 1 else ''} of the family completed{where}")
    _family_output(model, params, args, fam, wall)
    return EXIT_INTERRUPTED


def _family_output(model, params, args, fam, wall):
    if args.json:
        pts = []
        for p in fam.points:
            d = fixed_point_json(model, p)
            del d["params"]      # given once, at the top
            pts.append(d)
        echo_json("family", {
            "model": model.name, "params": params.as_dict(), "apex_height": fam.y, "speed": fam.xdot,
            "interrupted": fam.interrupted, "stop_reason": fam.stop_reason, "evaluations": fam.evaluations,
            "wall_time": wall, "n_points": len(pts),
            "events": [{"index": e.index, "kind": e.kind, "detail": e.detail} for e in fam.events],
            "points": pts})
        return
    head = f"{model.name} family at y = {args.apex_height} m, xdot = {args.speed} m/s: {len(fam.points)} points"
    if fam.points:
        e0, e1 = fam.energy_range
        head += (f", pitch rate {math.degrees(fam.thetadot.min()):.2f}..{math.degrees(fam.thetadot.max()):.2f} "
                 f"deg/s, energy {e0:.3f}..{e1:.3f} J")
    echo(head + f", {fam.evaluations} map evaluations, {wall:.2f} s")
    echo(f"  stopped: {fam.stop_reason}")
    for ev in fam.events:
        p = fam.points[ev.index]
        echo(f"  at point {ev.index} (pitch rate {math.degrees(p.state[3]):.2f} deg/s): {ev.kind}: {ev.detail}")
    if args.csv and not fam.interrupted:
        echo(f"  written: {args.csv}")
