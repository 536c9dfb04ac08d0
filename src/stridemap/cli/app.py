"""Command-line interface: ``stridemap map | solve | family | control | simulate | sweep | models | derive``.

All numbers on the command line are SI units, angles in degrees only where a
flag ends in ``-deg``; JSON output is SI and radians throughout. Bad input is one
line on stderr and exit status 2; a stride or solve that fails is exit status 1
(``--json`` then also prints ``{"converged": false, "error": ...}``).

MODEL, for every command that takes one, is a registered name (``stridemap models`` lists
them: the built-ins and the ``stridemap.templates`` entry points of installed packages) or
the path of a template file (derived on the fly into the cache; needs the ``derive`` extra)
or of a module written by ``stridemap derive``. What a command offers a model is read from
its metadata: the number of touchdown angles, the state names, the schemes
(``--neutral`` for one leg without pitch, the symmetric scheme for two legs on a pitching
body) and the pins.

Pipes and signals, for every command:

* stdout closed by its reader (``stridemap ... | head -n 0``): the command ends
  quietly with exit status 141 (128 + SIGPIPE, what the shell reports for a
  program killed by SIGPIPE, so ``set -o pipefail`` sees it); any other error
  writing stdout (e.g. a full disk) is one line on stderr and exit status 1.
* Ctrl-C (SIGINT): one line on stderr and exit status 130 (128 + SIGINT). With
  ``--json`` stdout still gets valid JSON: ``{"converged": false,
  "interrupted": true, ...}`` for ``map`` and ``solve``, and for ``family`` the
  points completed so far with ``"interrupted": true``.
* ``family --csv FILE`` writes to a hidden temporary file next to FILE and renames
  it over FILE only when the family is complete (:mod:`stridemap.util.atomic`): a run
  that fails leaves an existing FILE untouched; an interrupted one also leaves
  FILE untouched and writes the rows of the points completed so far (header,
  whole rows) to ``<stem>.partial.csv`` next to it (``family.csv`` →
  ``family.partial.csv``), which the one-line message names.

Example
-------
>>> from stridemap.cli.app import main
>>> main(["solve", "slip", "--apex-height", "1", "--speed", "7", "--neutral"])  # doctest: +ELLIPSIS
slip neutral fixed point: converged ...
0
"""
from __future__ import annotations

import argparse
import contextlib
import csv
import io
import json
import math
import os
import re
import signal
import sys
import threading
import time
import tomllib

import numpy as np

from ..errors import NoConvergenceError, StrideError, is_interrupt
from ..core.model import get_model

__all__ = ["main", "EXIT_INTERRUPTED", "EXIT_BROKEN_PIPE"]

#: Exit status after Ctrl-C (128 + SIGINT).
EXIT_INTERRUPTED = 128 + signal.SIGINT
#: Exit status when the reader of stdout went away (128 + SIGPIPE).
EXIT_BROKEN_PIPE = 128 + signal.SIGPIPE

MAP_EXAMPLE = """example:
  stridemap map scout2 --state 0.36,0.01,2.2,1.9 --touchdown-deg 22 17 --json
  stridemap map slip --state 1,7 --touchdown-deg 26"""
SOLVE_EXAMPLE = """examples:
  stridemap solve slip --apex-height 1 --speed 7 --neutral --json
  stridemap solve slip --apex-height 1 --speed 7 --touchdown-deg 26 --json
  stridemap solve scout2 --touchdown-deg 16 12 --guess 0.38,0,1.4,2.0944 --json
  stridemap solve scout2 --touchdown-deg 16 12 --guess 0.38,0,1.4,2.0944 --pin y=0.33
  stridemap solve scout2 --apex-height 0.35 --speed 3 --pitch-rate-deg 120 --json"""
FAMILY_EXAMPLE = """example:
  stridemap family scout2 --apex-height 0.35 --speed 1 --pitch-rate-deg-max 300 --csv family.csv"""


class UsageError(Exception):
    """Bad command-line input (exit status 2)."""


class _OutputError(Exception):
    """Writing stdout failed; ``error`` is the OSError (BrokenPipeError: the reader left)."""

    def __init__(self, error: OSError):
        super().__init__(str(error))
        self.error = error


def _print(text: str = "") -> None:
    """print() to stdout; an OSError becomes an _OutputError (handled once, in main)."""
    try:
        print(text)
    except OSError as exc:
        raise _OutputError(exc) from None


def _flush_stdout() -> None:
    try:
        if sys.stdout is not None:
            sys.stdout.flush()
    except OSError as exc:
        raise _OutputError(exc) from None


def _err(text: str) -> None:
    """One line on stderr; a stderr nobody reads is not an error."""
    try:
        print(text, file=sys.stderr, flush=True)
    except (OSError, ValueError, AttributeError):
        pass


def _stdout_to_devnull() -> None:
    """Point the stdout file descriptor at /dev/null, so that the interpreter's own flush of
    what is still buffered (at exit) cannot fail again (the Python docs' SIGPIPE recipe)."""
    try:
        fd = sys.stdout.fileno()
    except (AttributeError, OSError, ValueError):
        return                  # not a real file (e.g. captured in-process): nothing at exit
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, fd)
    finally:
        os.close(devnull)


@contextlib.contextmanager
def _sigint_ignored():
    """Ignore a second Ctrl-C while the partial results of the first are written."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one clear line instead of argparse's exit
        raise UsageError(message)


def _floats(text: str, what: str) -> list[float]:
    try:
        vals = [float(v) for v in text.replace(" ", "").split(",") if v != ""]
    except ValueError:
        raise UsageError(f"{what} must be comma-separated numbers, got {text!r}") from None
    if not all(math.isfinite(v) for v in vals):
        raise UsageError(f"{what} must be finite numbers, got {text!r}")
    return vals


def _params(model, args):
    p = model.default_params()
    changes = {}
    if getattr(args, "params", None):
        try:
            with open(args.params, "rb") as fh:
                data = tomllib.load(fh)
        except (OSError, tomllib.TOMLDecodeError) as exc:
            raise UsageError(f"cannot read --params {args.params}: {exc}") from None
        from ..core.model import MODELS
        tables = {k for k, v in data.items() if isinstance(v, dict)}
        unknown = tables - set(MODELS) - {model.name}
        if unknown:
            raise UsageError(f"--params {args.params}: unknown table(s) {sorted(unknown)}; "
                             f"use top-level NAME = value or a [{model.name}] table")
        flat = {k: v for k, v in data.items() if not isinstance(v, dict)}
        if tables and model.name not in tables and not flat:
            raise UsageError(f"--params {args.params} has no [{model.name}] table and no top-level values")
        changes.update(flat)
        changes.update(data.get(model.name, {}))   # the model's own table wins
        for k, v in changes.items():
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise UsageError(f"--params {args.params}: {k} must be a number, got {v!r}")
    changes.update(assignments(getattr(args, "param", None), "--param", UsageError))
    try:
        return p.replace(**changes) if changes else p
    except ValueError as exc:
        raise UsageError(str(exc)) from None


def assignments(items, option: str, error) -> dict:
    """``NAME=VALUE`` option values (``--param``, ``--drive``) as {NAME: float}; a malformed item
    raises ``error`` naming the option."""
    out = {}
    for item in items or []:
        if "=" not in item:
            raise error(f"{option} takes NAME=VALUE, got {item!r}")
        k, v = item.split("=", 1)
        try:
            out[k.strip()] = float(v)
        except ValueError:
            raise error(f"{option} {k}: value must be a number, got {v!r}") from None
    return out


def _returnmap(model, params, args):
    from ..core.returnmap import ReturnMap
    return ReturnMap(model, params, compiled=False if args.no_compile else "auto")


def _lst(a):
    return np.asarray(a, float).tolist()


def _state_dict(model, x):
    return {n: float(v) for n, v in zip(model.state_names, x)}


def _angles(model, u):
    """Angles keyed by leg name (``angle`` for an unnamed single leg); inputs shared by several
    legs are keyed by the input's name."""
    if len(u) != model.nlegs:
        return {n: float(v) for n, v in zip(model.input_names, u)}
    return {(leg or "angle"): float(v) for leg, v in zip(model.gait.legs, u)}


def _liftoffs(model, stride) -> list:
    """Each leg's lift-off angle [rad], or None for a leg that did not lift off in the stride (a
    general stride: the stance leg at the section that is still in stance at its end)."""
    counts = stride.event_counts
    return [None if counts is not None and counts.get(model.gait.event_name(i, "liftoff"), 1) == 0
            else float(v) for i, v in enumerate(stride.liftoff)]


def _deg_list(values) -> str:
    """Angles in degrees for the text output; ``—`` for a missing one."""
    return ", ".join("—" if v is None else f"{math.degrees(v):.6f}" for v in values)


def _fp_json(model, fp, wall=None):
    st = fp.stability
    out = {
        "model": model.name, "params": None, "scheme": fp.scheme, "converged": True,
        "iterations": fp.iterations, "residual": fp.residual, "full_residual": fp.full_residual,
        "evaluations": fp.evaluations,
        "state": _state_dict(model, fp.state), "touchdown": _angles(model, fp.touchdown),
        "liftoff": {(leg or "angle"): v for leg, v in zip(model.gait.legs, _liftoffs(model, fp.stride))},
        "energy": fp.energy, "stride_time": fp.stride.stride_time,
        "x_advance": fp.stride.x_advance, "sequence": list(fp.stride.sequence), "sequence_label": fp.stride.label,
        "event_times": fp.stride.event_times,
        "eigenvalues": [[float(z.real), float(z.imag)] for z in st.eigenvalues],
        "eigenvalues_energy_level": [[float(z.real), float(z.imag)] for z in st.eigenvalues_energy_level],
        "spectral_radius": st.spectral_radius, "stable": st.stable, "verdict": st.verdict,
        "A": _lst(fp.stride.A), "B": _lst(fp.stride.B),
    }
    if wall is not None:
        out["wall_time"] = wall
    return out


def _summary(model, fp):
    deg = math.degrees
    st = fp.stability
    parts = [f"{model.name} {fp.scheme} fixed point: converged in {fp.iterations} iterations "
             f"(residual {fp.residual:.2e}, {fp.evaluations} map evaluations)"]
    parts.append("  state: " + ", ".join(
        f"{n} = {deg(v):.6g} deg{'/s' if 'dot' in n else ''}" if n.startswith("theta") else f"{n} = {v:.8g}"
        for n, v in zip(model.state_names, fp.state)))
    parts.append("  touchdown [deg]: " + ", ".join(f"{deg(v):.6f}" for v in fp.touchdown)
                 + "   lift-off [deg]: " + _deg_list(_liftoffs(model, fp.stride)))
    parts.append(f"  energy {fp.energy:.6f} J, stride time {fp.stride.stride_time:.6f} s, "
                 f"sequence: {' -> '.join(fp.stride.sequence)} ({fp.stride.label})")
    parts.append("  eigenvalues of A: " + ", ".join(f"{z.real:.6f}{z.imag:+.6f}j" for z in st.eigenvalues))
    parts.append(f"  spectral radius (without the energy eigenvalue) {st.spectral_radius:.6f}: {st.verdict}")
    return "\n".join(parts)


def cmd_map(args):
    model = get_model(args.model)
    params = _params(model, args)
    x = _floats(args.state, "--state")
    u = [math.radians(v) for v in args.touchdown_deg]
    P = _returnmap(model, params, args)
    s = P.evaluate(x, u, jacobian=True)
    if args.json:
        _print(json.dumps({
            "model": model.name, "params": params.as_dict(), "state": _lst(s.state), "touchdown": _lst(s.touchdown),
            "next": _lst(s.next), "liftoff": _liftoffs(model, s), "sequence": list(s.sequence),
            "sequence_label": s.label, "event_times": s.event_times, "stride_time": s.stride_time,
            "x_advance": s.x_advance, "energy_drift": s.energy_drift, "A": _lst(s.A), "B": _lst(s.B)}, indent=2))
    else:
        _print(f"{model.name} stride: {' -> '.join(s.sequence)} ({s.label}), stride time {s.stride_time:.6f} s")
        where = f"state at {model.gait.section.event}" if model.general else "apex"
        _print(f"  next {where}: " + ", ".join(f"{n} = {v:.10g}" for n, v in zip(model.state_names, s.next)))
        _print("  lift-off [deg]: " + _deg_list(_liftoffs(model, s)))
        _print(f"  energy drift {s.energy_drift:.2e}")
    return 0


def cmd_solve(args):
    from ..solvers import fixedpoint as fpm
    if getattr(args, "robot", False):
        from .robot import cmd_solve_robot
        return cmd_solve_robot(args, UsageError)
    model = get_model(args.model)
    params = _params(model, args)
    P = _returnmap(model, params, args)
    t0 = time.perf_counter()
    td = args.touchdown_deg
    if args.neutral:
        if not model.has_neutral_angle:
            raise UsageError(f"--neutral needs a one-legged model without pitch; for {model.name} give "
                             f"--apex-height, --speed and --pitch-rate-deg, or --touchdown-deg")
        if td:
            raise UsageError("--neutral computes the touchdown angle: do not also give --touchdown-deg")
        _need(args, "apex_height", "speed")
        fp = fpm.neutral_angle(P, args.apex_height, args.speed)
    elif not model.has_symmetric_scheme:
        n_in = len(model.input_names)
        if not td or len(td) != n_in:
            raise UsageError(f"{model.name}: give {'--neutral, or ' if model.has_neutral_angle else ''}"
                             f"{n_in} --touchdown-deg angle(s) with --apex-height and --speed")
        if args.guess:
            x0 = _floats(args.guess, "--guess")
            if len(x0) != len(model.state_names):
                raise UsageError(f"--guess takes {len(model.state_names)} numbers: "
                                 f"{','.join(model.state_names)} (SI, rad)")
        elif tuple(model.state_names) == ("y", "xdot"):
            _need(args, "apex_height", "speed")
            x0 = [args.apex_height, args.speed]
        elif model.general and tuple(model.state_names[:2]) == ("y", "xdot"):
            # a section other than the apex: the guess is (y, xdot) with every other state 0
            _need(args, "apex_height", "speed")
            x0 = [args.apex_height, args.speed] + [0.0] * (len(model.state_names) - 2)
        else:
            raise UsageError(f"{model.name}: give --guess {','.join(model.state_names)} (SI, rad)")
        pin = _pin(args) or ("energy", P.energy(x0))
        fp = fpm.fixed_touchdown(P, [math.radians(v) for v in td], x0, pin=pin)
    elif td:
        if len(td) != model.nlegs:
            raise UsageError(f"{model.name}: --touchdown-deg takes {model.nlegs} angles "
                             f"({' '.join(model.gait.legs)})")
        if args.pitch_rate_deg is not None:
            raise UsageError("--pitch-rate-deg belongs to the symmetric scheme; with --touchdown-deg use --pin")
        guess = _floats(args.guess, "--guess") if args.guess else list(fpm.DEFAULT_SCOUT2_GUESS)
        if len(guess) != len(model.state_names):
            raise UsageError(f"--guess takes {len(model.state_names)} numbers: {','.join(model.state_names)} (SI, rad)")
        fp = fpm.fixed_touchdown(P, [math.radians(v) for v in td], guess, pin=_pin(args))
    else:
        _need(args, "apex_height", "speed", "pitch_rate_deg")
        if args.guess:
            raise UsageError("--guess is for --touchdown-deg; the symmetric scheme starts from the pronking limit")
        fp = fpm.symmetric(P, args.apex_height, args.speed, math.radians(args.pitch_rate_deg))
    wall = time.perf_counter() - t0
    if args.json:
        out = _fp_json(model, fp, wall)
        out["params"] = params.as_dict()
        _print(json.dumps(out, indent=2))
    else:
        _print(_summary(model, fp))
    return 0


def _need(args, *names):
    missing = [n for n in names if getattr(args, n) is None]
    if missing:
        raise UsageError("missing " + ", ".join("--" + n.replace("_", "-") for n in missing))


def _pin(args):
    if not args.pin:
        return None
    if "=" not in args.pin:
        raise UsageError(f"--pin takes NAME=VALUE (energy|y|xdot|thetadot), got {args.pin!r}")
    k, v = args.pin.split("=", 1)
    try:
        return (k.strip(), float(v))
    except ValueError:
        raise UsageError(f"--pin value must be a number, got {v!r}") from None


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
    from ..util.atomic import AtomicTextFile
    from ..solvers.continuation import FamilyInterrupted, symmetric_family
    model = get_model(args.model)
    if not model.has_symmetric_scheme:
        raise UsageError(f"family needs the symmetric scheme (two legs on a pitching body, Section 4.2); "
                         f"{model.name} has {model.nlegs} leg(s)")
    _need(args, "apex_height", "speed")
    params = _params(model, args)
    P = _returnmap(model, params, args)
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
    if not (args.pitch_rate_deg_max > 0):
        raise UsageError(f"--pitch-rate-deg-max must be > 0 deg/s, got {args.pitch_rate_deg_max:g}")
    if args.max_points < 1:
        raise UsageError(f"--max-points must be >= 1, got {args.max_points}")
    t0 = time.perf_counter()
    try:
        fam = symmetric_family(P, args.apex_height, args.speed,
                               thetadot_max=math.radians(args.pitch_rate_deg_max), max_points=args.max_points,
                               progress=(lambda n: bar.update(1)) if bar else None,
                               on_point=on_point if out is not None else None)
    except FamilyInterrupted as exc:
        with _sigint_ignored():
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
    _err(f"interrupted: {n} point{'s' if n != 1 else ''} of the family completed{where}")
    _family_output(model, params, args, fam, wall)
    return EXIT_INTERRUPTED


def _family_output(model, params, args, fam, wall):
    if args.json:
        pts = []
        for p in fam.points:
            d = _fp_json(model, p)
            del d["params"]      # given once, at the top
            pts.append(d)
        _print(json.dumps({
            "model": model.name, "params": params.as_dict(), "apex_height": fam.y, "speed": fam.xdot,
            "interrupted": fam.interrupted, "stop_reason": fam.stop_reason, "evaluations": fam.evaluations,
            "wall_time": wall, "n_points": len(pts),
            "events": [{"index": e.index, "kind": e.kind, "detail": e.detail} for e in fam.events],
            "points": pts}, indent=2))
        return
    head = f"{model.name} family at y = {args.apex_height} m, xdot = {args.speed} m/s: {len(fam.points)} points"
    if fam.points:
        e0, e1 = fam.energy_range
        head += (f", pitch rate {math.degrees(fam.thetadot.min()):.2f}..{math.degrees(fam.thetadot.max()):.2f} "
                 f"deg/s, energy {e0:.3f}..{e1:.3f} J")
    _print(head + f", {fam.evaluations} map evaluations, {wall:.2f} s")
    _print(f"  stopped: {fam.stop_reason}")
    for ev in fam.events:
        p = fam.points[ev.index]
        _print(f"  at point {ev.index} (pitch rate {math.degrees(p.state[3]):.2f} deg/s): {ev.kind}: {ev.detail}")
    if args.csv and not fam.interrupted:
        _print(f"  written: {args.csv}")


CONTROL_EXAMPLE = """examples:
  stridemap control scout2 --touchdown-deg 16 12 --guess 0.38,0,1.4,2.0944 --design lqr --perturb 0.05
  stridemap control scout2 --apex-height 0.35 --speed 1 --pitch-rate-deg 120 --design place --poles 0.3,0.2,0.1
  stridemap control scout2 --touchdown-deg 16 12 --guess 0.38,0,1.4,2.0944 --design deadbeat --json"""


def add_control_parser(sub, common):
    """``stridemap control``: a stride-to-stride controller at a fixed point (stridemap.control.laws)."""
    fmt = argparse.RawDescriptionHelpFormatter
    pc = sub.add_parser("control", help="design a stride-to-stride controller at a fixed point and run the "
                        "closed loop", epilog=CONTROL_EXAMPLE, formatter_class=fmt)
    common(pc)
    pc.add_argument("--touchdown-deg", type=float, nargs="+", help="fixed point at these touchdown angles [deg]")
    pc.add_argument("--guess", help="initial guess of the fixed point y,theta,xdot,thetadot (SI, rad)")
    pc.add_argument("--apex-height", type=float, help="symmetric fixed point: apex height y [m]")
    pc.add_argument("--speed", type=float, help="symmetric fixed point: forward speed xdot [m/s]")
    pc.add_argument("--pitch-rate-deg", type=float, help="symmetric fixed point: pitch rate [deg/s]")
    pc.add_argument("--design", choices=("lqr", "place", "deadbeat", "terrain-deadbeat", "passive"), default="lqr",
                    help="controller (default lqr; terrain-deadbeat: deadbeat told the ground ahead; "
                         "passive: the open loop u = u*)")
    pc.add_argument("--q", help="LQR: diagonal of Q on the design coordinates, comma-separated")
    pc.add_argument("--r", help="LQR: diagonal of R [1/rad^2], comma-separated")
    pc.add_argument("--poles", help="place: closed-loop poles on the design coordinates, e.g. 0.3,0.2,0.1")
    pc.add_argument("--limit-deg", type=float, default=80.0, help="touchdown angles limited to ±this [deg]")
    pc.add_argument("--perturb", type=float, default=0.05,
                    help="relative perturbation of the last state before the run (of max(|x*|, 0.1) for a "
                         "state near zero), projected onto the energy level (default 0.05)")
    pc.add_argument("--strides", type=int, default=30, help="closed-loop strides to run (default 30)")
    pc.add_argument("--step-limits", type=int, metavar="K",
                    help="rough ground: the largest step down and up (the level changes by the step at stride 0 "
                         "and stays) survived for K strides, by bisection to 0.25 mm (stridemap.control.terrain)")
    pc.set_defaults(func=cmd_control)


#: ``control --perturb`` perturbs the last state by a share of max(|x*|, PERTURB_FLOOR): a state
#: that is zero at the fixed point (a walker's vertical speed) is still perturbed.
PERTURB_FLOOR = 0.1


def cmd_control(args):
    """Design the controller, report open/closed-loop eigenvalues, run the perturbed closed loop."""
    from ..control import laws as ctl
    from ..solvers import fixedpoint as fpm
    model = get_model(args.model)
    params = _params(model, args)
    if not (0 < args.limit_deg < 90):
        raise UsageError(f"--limit-deg must be in (0, 90), got {args.limit_deg}")
    if not (isinstance(args.strides, int) and 0 <= args.strides <= 10000):
        raise UsageError(f"--strides must be in [0, 10000], got {args.strides}")
    if not (math.isfinite(args.perturb) and abs(args.perturb) < 0.5):
        raise UsageError(f"--perturb must be a relative perturbation in (-0.5, 0.5), got {args.perturb}")
    P = _returnmap(model, params, args)
    if args.touchdown_deg:
        if len(args.touchdown_deg) != P.nu:
            raise UsageError(f"--touchdown-deg takes {P.nu} angle(s)")
        guess = _floats(args.guess, "--guess") if args.guess else None
        if guess is None or len(guess) != P.nx:
            raise UsageError(f"give --guess with {P.nx} numbers ({','.join(model.state_names)}; SI, rad)")
        fp = fpm.fixed_touchdown(P, [math.radians(v) for v in args.touchdown_deg], guess)
    else:
        _need(args, "apex_height", "speed", "pitch_rate_deg")
        fp = fpm.symmetric(P, args.apex_height, args.speed, math.radians(args.pitch_rate_deg))
    lim = ctl.InputLimits(lower=-math.radians(args.limit_deg), upper=math.radians(args.limit_deg))
    out = {"model": model.name, "params": params.as_dict(), "design": args.design,
           "fixed_point": {"state": _state_dict(model, fp.state), "touchdown": _lst(fp.touchdown),
                           "energy": fp.energy, "spectral_radius_passive": fp.stability.spectral_radius}}
    if args.step_limits is not None and not (1 <= args.step_limits <= 10000):
        raise UsageError(f"--step-limits must be a number of strides in [1, 10000], got {args.step_limits}")
    if args.design in ("deadbeat", "terrain-deadbeat", "passive"):
        if args.q or args.r or args.poles:
            raise UsageError(f"--q, --r and --poles belong to lqr/place, not to {args.design}")
        c = (ctl.PassiveController(fp.touchdown) if args.design == "passive" else
             ctl.DeadbeatController(fp.state, fp.touchdown, limits=lim) if args.design == "deadbeat" else
             ctl.TerrainDeadbeatController(fp.state, fp.touchdown, limits=lim))
    else:
        if args.design == "lqr":
            if args.poles:
                raise UsageError("--poles belongs to --design place")
            Q = np.diag(_floats(args.q, "--q")) if args.q else None
            R = np.diag(_floats(args.r, "--r")) if args.r else None
            c = ctl.lqr(P, fp.state, fp.touchdown, Q, R, limits=lim)
        else:
            if not args.poles or args.q or args.r:
                raise UsageError("--design place needs --poles (and no --q/--r)")
            c = ctl.place(P, fp.state, fp.touchdown, _floats(args.poles, "--poles"), limits=lim)
        out.update({"coordinates": list(c.coordinates), "energy_level": c.energy_level, "gain": _lst(c.gain),
                    "open_loop_eigenvalues": [[z.real, z.imag] for z in c.open_loop_eigenvalues],
                    "closed_loop_eigenvalues": [[z.real, z.imag] for z in c.closed_loop_eigenvalues],
                    "closed_loop_spectral_radius": c.spectral_radius})
    x0 = fp.state.copy()
    k = P.nx - 1
    scale = max(abs(x0[k]), PERTURB_FLOOR)   # a coordinate zero at x* is perturbed by a share of the floor
    x0[k] += args.perturb * scale
    solve = "xdot" if "xdot" in model.state_names and model.state_names[k] != "xdot" else model.state_names[0]
    x0 = ctl.project_to_energy_level(P, x0, fp.energy, solve)
    run = ctl.simulate(P, c, x0, args.strides, tol=1e-8)
    err = np.max(np.abs(run.states - fp.state) / np.maximum(np.abs(fp.state), 0.1), axis=1)
    out["run"] = {"start": _lst(x0), "strides": len(run.inputs), "converged_at": run.converged_at,
                  "failure": run.failure, "failure_stride": run.failure_stride, "error": _lst(err)}
    if args.step_limits is not None:
        from ..control.terrain import step_limit
        out["step_limits"] = {}
        for d in ("down", "up"):
            sl = step_limit(P, c, fp.state, args.step_limits, d)
            out["step_limits"][d] = {"strides": sl.strides, "limit": sl.limit, "failed": sl.failed,
                                     "failure": sl.failure, "failure_stride": sl.failure_stride,
                                     "settled": _lst(sl.settled), "simulations": sl.simulations}
    if args.json:
        _print(json.dumps(out, indent=2))
    else:
        deg = math.degrees
        _print(f"{model.name} {args.design} controller at the fixed point "
              + ", ".join(f"{n} = {v:.6g}" for n, v in zip(model.state_names, fp.state))
              + "; touchdown [deg] " + ", ".join(f"{deg(v):.4f}" for v in fp.touchdown))
        _print(f"  passive spectral radius {fp.stability.spectral_radius:.6f}")
        if args.design in ("lqr", "place"):
            where = "on the energy level" if c.energy_level else "in full coordinates"
            _print(f"  designed {where}, coordinates ({', '.join(c.coordinates)})")
            _print("  closed-loop eigenvalues: " + ", ".join(f"{z.real:.6f}{z.imag:+.6f}j"
                                                          for z in c.closed_loop_eigenvalues)
                  + f"  (radius {c.spectral_radius:.6f})")
            _print("  gain K [rad per state unit]: " + "; ".join(", ".join(f"{v:.5g}" for v in row) for row in c.gain))
        tail = (f"converged (relative 1e-8) after {run.converged_at} strides" if run.converged_at is not None else
                f"failed at stride {run.failure_stride}: {run.failure}" if run.failure else
                f"not converged after {len(run.inputs)} strides (error {err[-1]:.3g})")
        floor = f" of {PERTURB_FLOOR:g} (|{model.state_names[k]}*| < {PERTURB_FLOOR:g})" if scale > abs(fp.state[k]) else ""
        _print(f"  closed loop from {model.state_names[k]} {args.perturb:+.0%}{floor} on the energy level: {tail}")
        for d, sl in out.get("step_limits", {}).items():
            then = ("no failure up to the largest step tried" if sl["failed"] is None else
                    f"{sl['failure']} at stride {sl['failure_stride']} after a step of {1000 * sl['failed']:.2f} mm")
            _print(f"  largest step {d} survived for {sl['strides']} strides: {1000 * sl['limit']:.2f} mm ({then})")
    return 0


def cmd_sweep(args):
    """``stridemap sweep SPEC.toml --store OUT.zarr``: a parameter sweep (stridemap.sweeps.engine)."""
    from ..sweeps.engine import StoreError, run_sweep
    from ..sweeps.spec import load_spec
    spec = load_spec(args.spec)
    if args.workers is not None and args.workers < 1:
        raise UsageError(f"--workers must be >= 1, got {args.workers}")
    try:
        summary = run_sweep(spec, args.store, scheduler=args.scheduler, workers=args.workers,
                            progress=not args.quiet)
    except StoreError as exc:
        raise UsageError(str(exc)) from None
    print(summary.text())
    return 0


def cmd_models(args):
    """``stridemap models [--json]``: every available template and where it came from."""
    from ..core.model import available_models
    errors = []
    models = available_models(errors)
    rows = [m.describe() for m in models.values()]
    if args.json:
        _print(json.dumps({"models": rows, "errors": [{"name": n, "error": e} for n, e in errors]}, indent=2))
        return 0
    for d in rows:
        _print(f"{d['name']}: {d['title']}")
        _print(f"  source: {d['source']}")
        _print(f"  states: {', '.join(d['states'])}   inputs: {', '.join(d['inputs'])}")
        _print("  params: " + ", ".join(f"{p['name']} = {p['default']:g} {p['unit']} {p['interval']}"
                                        for p in d["params"]))
        schemes = ["fixed_touchdown"] + (["neutral"] if d["neutral_angle"] else []) + (
            ["symmetric"] if d["symmetric_scheme"] else [])
        _print(f"  schemes: {', '.join(schemes)}   pins: {', '.join(d['pins'])}   t_max: {d['t_max']:g} s")
    for n, e in errors:
        _print(f"{n}: could not be loaded ({e})")
    return 0


def cmd_derive(args):
    """``stridemap derive TEMPLATE.py [--name NAME] --out DIR``: derive a template file."""
    try:
        from ..derive import TemplateError, build, load_template
    except ImportError as exc:
        raise UsageError(f"stridemap derive needs sympy: pip install 'stridemap[derive]' ({exc})") from None
    try:
        tpl = load_template(args.template)
        py, js = build(tpl, args.out, name=args.name, log=(lambda *a: None) if args.json else print)
    except TemplateError as exc:
        raise UsageError(str(exc)) from None
    if args.json:
        _print(json.dumps({"name": tpl.name, "module": str(py), "equations": str(js)}, indent=2))
    else:
        _print(f"wrote {py} and {js}")
    return 0


def build_parser():
    ap = _Parser(prog="stridemap", description="Exact return maps, fixed points and stability of "
                 "legged-locomotion templates (SLIP, Scout II bounding).")
    sub = ap.add_subparsers(dest="command", parser_class=_Parser)

    def common(p):
        p.add_argument("model", help="a registered model (stridemap models) or the path of a template file "
                                     "or of a generated module")
        p.add_argument("--param", action="append", metavar="NAME=VALUE", help="override a model parameter (SI)")
        p.add_argument("--params", metavar="FILE.toml", help="parameter overrides from a TOML file")
        p.add_argument("--json", action="store_true", help="print JSON (SI units, radians)")
        p.add_argument("--no-compile", action="store_true", help="use interpreted CasADi (no C compiler)")

    fmt = argparse.RawDescriptionHelpFormatter
    pm = sub.add_parser("map", help="evaluate one stride of the return map", epilog=MAP_EXAMPLE, formatter_class=fmt)
    common(pm)
    pm.add_argument("--state", required=True, help="apex state, SI/rad: slip y,xdot; scout2 y,theta,xdot,thetadot")
    pm.add_argument("--touchdown-deg", type=float, nargs="+", required=True,
                    help="touchdown angle(s) [deg], one per map input (stridemap models lists them)")
    pm.set_defaults(func=cmd_map)

    ps = sub.add_parser("solve", help="find a fixed point", epilog=SOLVE_EXAMPLE, formatter_class=fmt)
    common(ps)
    ps.add_argument("--apex-height", type=float, help="apex height y [m] (at another section: its height y)")
    ps.add_argument("--speed", type=float, help="forward speed xdot [m/s]")
    ps.add_argument("--pitch-rate-deg", type=float, help="scout2 symmetric scheme: pitch rate [deg/s]")
    ps.add_argument("--touchdown-deg", type=float, nargs="+", help="fixed touchdown angle(s) [deg]")
    ps.add_argument("--neutral", action="store_true", help="slip: the neutral touchdown angle at the apex")
    ps.add_argument("--guess", help="scout2 initial guess y,theta,xdot,thetadot (SI, rad)")
    ps.add_argument("--pin", help="family member: energy=J | y=m | xdot=m/s | thetadot=rad/s")
    ps.add_argument("--robot", action="store_true", help="the controlled robot's limit cycle (controller, drive, "
                    "damping; --guess is the start apex; see stridemap.cli.robot)")
    from .robot import add_robot_options, add_simulate_parser
    add_robot_options(ps, solve=True)
    ps.set_defaults(func=cmd_solve)

    pf = sub.add_parser("family", help="continue the symmetric fixed-point family in pitch rate",
                        epilog=FAMILY_EXAMPLE, formatter_class=fmt)
    common(pf)
    pf.add_argument("--apex-height", type=float, help="apex height y [m]")
    pf.add_argument("--speed", type=float, help="forward speed xdot [m/s]")
    pf.add_argument("--pitch-rate-deg-max", type=float, default=300.0, help="largest pitch rate [deg/s]")
    pf.add_argument("--max-points", type=int, default=200, help="at most this many points")
    pf.add_argument("--csv", metavar="FILE", help="write one row per point")
    pf.set_defaults(func=cmd_family)

    add_control_parser(sub, common)
    add_simulate_parser(sub, common, UsageError)
    pl = sub.add_parser("models", help="list every available template (states, inputs, parameters, source)")
    pl.add_argument("--json", action="store_true", help="print JSON")
    pl.set_defaults(func=cmd_models, model=None)
    pd = sub.add_parser("derive", help="derive a template file into a generated module (needs sympy)",
                        epilog="example:\n  stridemap derive my_slip.py --out gen\n  stridemap map gen/my_slip.py "
                               "--state 1,5 --touchdown-deg 25", formatter_class=fmt)
    pd.add_argument("template", help="template file (defines template() returning a stridemap.derive.Template)")
    pd.add_argument("--name", help="name of the generated model (default: the template's)")
    pd.add_argument("--out", required=True, metavar="DIR", help="writes DIR/<name>.py and DIR/equations/<name>.json")
    pd.add_argument("--json", action="store_true", help="print the written paths as JSON")
    pd.set_defaults(func=cmd_derive, model=None)
    pw = sub.add_parser("sweep", help="run or resume a parameter sweep (dask) into a zarr store",
                        epilog="example:\n  stridemap sweep docs/studies/atlas.toml --store atlas.zarr --workers 2",
                        formatter_class=fmt)
    pw.add_argument("spec", help="sweep spec (TOML; see stridemap.sweeps.spec)")
    pw.add_argument("--store", required=True, metavar="OUT.zarr", help="zarr store (created, or resumed)")
    pw.add_argument("--scheduler", metavar="ADDRESS", help="use a running dask scheduler (tcp://host:port)")
    pw.add_argument("--workers", type=int, help="worker processes of the local cluster (default: usable cores)")
    pw.add_argument("--quiet", action="store_true", help="no progress bar")
    pw.set_defaults(func=cmd_sweep, model=None)
    return ap


def _one_line_warning(message, category, filename, lineno, file=None, line=None):
    """Warnings on the command line as one line each (no source excerpt)."""
    try:
        (file or sys.stderr).write(f"warning: {message}\n")
    except OSError:
        pass


#: Options whose value is a comma-separated list that may start with a minus sign.
LIST_OPTIONS = ("--state", "--guess", "--poles", "--q", "--r")


def _join_negative_lists(argv) -> list:
    """``--state -1,5`` → ``--state=-1,5``: argparse takes a value that starts with ``-`` and is
    not a plain number for an option and refuses it ("expected one argument")."""
    out, i = [], 0
    while i < len(argv):
        a = argv[i]
        if a in LIST_OPTIONS and i + 1 < len(argv) and re.match(r"-[\d.]", argv[i + 1]):
            out.append(f"{a}={argv[i + 1]}")
            i += 2
            continue
        out.append(a)
        i += 1
    return out


def main(argv=None) -> int:
    """Run the command line; returns the exit status (0, 1 failure, 2 usage, 130, 141)."""
    argv = _join_negative_lists(sys.argv[1:] if argv is None else list(argv))
    want_json = "--json" in argv
    import warnings
    saved = warnings.showwarning
    warnings.showwarning = _one_line_warning
    try:
        return _main(argv, want_json)
    finally:
        warnings.showwarning = saved


def _main(argv, want_json) -> int:
    try:
        code = _dispatch(argv, want_json)
        _flush_stdout()              # an unwritable stdout fails here, not at interpreter exit
        return code
    except _OutputError as exc:
        _stdout_to_devnull()
        if isinstance(exc.error, BrokenPipeError):
            return EXIT_BROKEN_PIPE
        _err(f"error: cannot write the output: {exc.error.strerror or exc.error}")
        return 1


def _dispatch(argv, want_json) -> int:
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
        if not getattr(args, "command", None):
            names = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction)).choices
            raise UsageError(f"choose a command: {', '.join(names)} (see stridemap --help)")
        if args.model is not None:
            get_model(args.model)
        return args.func(args)
    except (UsageError, ValueError) as exc:
        return _fail(f"error: {exc}", want_json, 2)
    except (StrideError, NoConvergenceError) as exc:
        return _fail(f"error: {type(exc).__name__}: {exc}", want_json, 1)
    except OSError as exc:           # an output file that cannot be written, a full disk
        return _fail(f"error: {exc}", want_json, 1)
    except BaseException as exc:
        if not is_interrupt(exc):
            raise
        with _sigint_ignored():
            _err("interrupted")
            if want_json:
                _print(json.dumps({"converged": False, "interrupted": True, "error": "interrupted"}))
        return EXIT_INTERRUPTED


def _fail(msg, want_json, code):
    _err(msg)
    if want_json:
        _print(json.dumps({"converged": False, "error": msg}))
    return code


if __name__ == "__main__":
    sys.exit(main())
