"""Command-line interface: ``stridemap map | solve | family | sweep``.

All numbers on the command line are SI units, angles in degrees only where a
flag ends in ``-deg``; JSON output is SI and radians throughout. Bad input is one
line on stderr and exit status 2; a stride or solve that fails is exit status 1
(``--json`` then also prints ``{"converged": false, "error": ...}``).

Example
-------
>>> from stridemap.cli import main
>>> main(["solve", "slip", "--apex-height", "1", "--speed", "7", "--neutral"])  # doctest: +ELLIPSIS
slip neutral fixed point: converged ...
0
"""
from __future__ import annotations

import argparse
import csv
import json
import math
import sys
import time
import tomllib

import numpy as np

from .errors import NoConvergenceError, StrideError
from .model import get_model

__all__ = ["main"]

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
        from .model import MODELS
        tables = {k for k, v in data.items() if isinstance(v, dict)}
        unknown = tables - set(MODELS)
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
    for item in getattr(args, "param", None) or []:
        if "=" not in item:
            raise UsageError(f"--param takes NAME=VALUE, got {item!r}")
        k, v = item.split("=", 1)
        try:
            changes[k.strip()] = float(v)
        except ValueError:
            raise UsageError(f"--param {k}: value must be a number, got {v!r}") from None
    try:
        return p.replace(**changes) if changes else p
    except ValueError as exc:
        raise UsageError(str(exc)) from None


def _returnmap(model, params, args):
    from .returnmap import ReturnMap
    return ReturnMap(model, params, compiled=False if args.no_compile else "auto")


def _lst(a):
    return np.asarray(a, float).tolist()


def _state_dict(model, x):
    return {n: float(v) for n, v in zip(model.state_names, x)}


def _angles(model, u):
    if model.name == "slip":
        return {"angle": float(u[0])}
    return {"back": float(u[0]), "front": float(u[1])}


def _fp_json(model, fp, wall=None):
    st = fp.stability
    out = {
        "model": model.name, "params": None, "scheme": fp.scheme, "converged": True,
        "iterations": fp.iterations, "residual": fp.residual, "full_residual": fp.full_residual,
        "evaluations": fp.evaluations,
        "state": _state_dict(model, fp.state), "touchdown": _angles(model, fp.touchdown),
        "liftoff": _angles(model, fp.liftoff), "energy": fp.energy, "stride_time": fp.stride.stride_time,
        "x_advance": fp.stride.x_advance, "sequence": list(fp.stride.sequence), "sequence_label": fp.stride.label,
        "event_times": fp.stride.event_times,
        "eigenvalues": [[float(z.real), float(z.imag)] for z in st.eigenvalues],
        "eigenvalues_energy_level": [[float(z.real), float(z.imag)] for z in st.eigenvalues_energy_level],
        "spectral_radius": st.spectral_radius, "stable": st.stable,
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
                 + "   lift-off [deg]: " + ", ".join(f"{deg(v):.6f}" for v in fp.liftoff))
    parts.append(f"  energy {fp.energy:.6f} J, stride time {fp.stride.stride_time:.6f} s, "
                 f"sequence: {' -> '.join(fp.stride.sequence)} ({fp.stride.label})")
    parts.append("  eigenvalues of A: " + ", ".join(f"{z.real:.6f}{z.imag:+.6f}j" for z in st.eigenvalues))
    parts.append(f"  spectral radius (without the energy eigenvalue) {st.spectral_radius:.6f}: "
                 f"{'stable' if st.stable else 'unstable'}")
    return "\n".join(parts)


def cmd_map(args):
    model = get_model(args.model)
    params = _params(model, args)
    x = _floats(args.state, "--state")
    u = [math.radians(v) for v in args.touchdown_deg]
    P = _returnmap(model, params, args)
    s = P.evaluate(x, u, jacobian=True)
    if args.json:
        print(json.dumps({
            "model": model.name, "params": params.as_dict(), "state": _lst(s.state), "touchdown": _lst(s.touchdown),
            "next": _lst(s.next), "liftoff": _lst(s.liftoff), "sequence": list(s.sequence),
            "sequence_label": s.label, "event_times": s.event_times, "stride_time": s.stride_time,
            "x_advance": s.x_advance, "energy_drift": s.energy_drift, "A": _lst(s.A), "B": _lst(s.B)}, indent=2))
    else:
        print(f"{model.name} stride: {' -> '.join(s.sequence)} ({s.label}), stride time {s.stride_time:.6f} s")
        print("  next apex: " + ", ".join(f"{n} = {v:.10g}" for n, v in zip(model.state_names, s.next)))
        print("  lift-off [deg]: " + ", ".join(f"{math.degrees(v):.6f}" for v in s.liftoff))
        print(f"  energy drift {s.energy_drift:.2e}")
    return 0


def cmd_solve(args):
    from . import fixedpoint as fpm
    model = get_model(args.model)
    params = _params(model, args)
    P = _returnmap(model, params, args)
    t0 = time.perf_counter()
    td = args.touchdown_deg
    if args.neutral:
        if model.name != "slip":
            raise UsageError("--neutral is for slip; for scout2 give --apex-height, --speed and --pitch-rate-deg")
        if td:
            raise UsageError("--neutral computes the touchdown angle: do not also give --touchdown-deg")
        _need(args, "apex_height", "speed")
        fp = fpm.neutral_angle(P, args.apex_height, args.speed)
    elif model.name == "slip":
        if not td or len(td) != 1:
            raise UsageError("slip: give --neutral, or one --touchdown-deg with --apex-height and --speed")
        _need(args, "apex_height", "speed")
        x0 = [args.apex_height, args.speed]
        pin = _pin(args) or ("energy", P.energy(x0))
        fp = fpm.fixed_touchdown(P, [math.radians(td[0])], x0, pin=pin)
    elif td:
        if len(td) != 2:
            raise UsageError("scout2: --touchdown-deg takes two angles (back front)")
        if args.pitch_rate_deg is not None:
            raise UsageError("--pitch-rate-deg belongs to the symmetric scheme; with --touchdown-deg use --pin")
        guess = _floats(args.guess, "--guess") if args.guess else list(fpm.DEFAULT_SCOUT2_GUESS)
        if len(guess) != 4:
            raise UsageError("--guess takes 4 numbers: y,theta,xdot,thetadot (SI, rad)")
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
        print(json.dumps(out, indent=2))
    else:
        print(_summary(model, fp))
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


CSV_FIELDS = ["y", "theta", "xdot", "thetadot", "gamma_b_td", "gamma_f_td", "gamma_b_lo", "gamma_f_lo",
              "energy", "stride_time", "sequence", "spectral_radius", "stable", "residual"]


def cmd_family(args):
    from .continuation import symmetric_family
    model = get_model(args.model)
    if model.name != "scout2":
        raise UsageError("family is defined for scout2 (symmetric fixed points, Section 4.2)")
    _need(args, "apex_height", "speed")
    params = _params(model, args)
    P = _returnmap(model, params, args)
    csv_file = None
    if args.csv:
        try:
            csv_file = open(args.csv, "w", newline="")
        except OSError as exc:
            raise UsageError(f"cannot write --csv {args.csv}: {exc.strerror}") from None
    bar = None
    if not args.json and sys.stderr.isatty():
        from tqdm import tqdm
        bar = tqdm(total=args.max_points, desc="family", unit="pt", file=sys.stderr)
    t0 = time.perf_counter()
    try:
        fam = symmetric_family(P, args.apex_height, args.speed,
                               thetadot_max=math.radians(args.pitch_rate_deg_max), max_points=args.max_points,
                               progress=(lambda n: bar.update(1)) if bar else None)
    except BaseException:
        if csv_file is not None:
            csv_file.close()
        raise
    wall = time.perf_counter() - t0
    if bar:
        bar.close()
    if csv_file is not None:
        with csv_file as fh:
            w = csv.writer(fh)
            w.writerow(CSV_FIELDS)
            for p in fam.points:
                w.writerow([*p.state, *p.touchdown, *p.liftoff, p.energy, p.stride.stride_time,
                            p.stride.label, p.stability.spectral_radius, int(p.stability.stable), p.residual])
    if args.json:
        pts = []
        for p in fam.points:
            d = _fp_json(model, p)
            d["params"] = params.as_dict()
            pts.append(d)
        print(json.dumps(pts, indent=2))
    else:
        e0, e1 = fam.energy_range
        print(f"scout2 family at y = {args.apex_height} m, xdot = {args.speed} m/s: {len(fam.points)} points, "
              f"pitch rate {math.degrees(fam.thetadot.min()):.2f}..{math.degrees(fam.thetadot.max()):.2f} deg/s, "
              f"energy {e0:.3f}..{e1:.3f} J, {fam.evaluations} map evaluations, {wall:.2f} s")
        print(f"  stopped: {fam.stop_reason}")
        for ev in fam.events:
            p = fam.points[ev.index]
            print(f"  at point {ev.index} (pitch rate {math.degrees(p.state[3]):.2f} deg/s): {ev.kind}: {ev.detail}")
        if args.csv:
            print(f"  written: {args.csv}")
    return 0


def cmd_sweep(args):
    """``stridemap sweep SPEC.toml --store OUT.zarr``: a parameter sweep (stridemap.sweep)."""
    from .sweep import StoreError, run_sweep
    from .sweepspec import load_spec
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


def build_parser():
    ap = _Parser(prog="stridemap", description="Exact return maps, fixed points and stability of "
                 "legged-locomotion templates (SLIP, Scout II bounding).")
    sub = ap.add_subparsers(dest="command", parser_class=_Parser)

    def common(p):
        p.add_argument("model", help="slip or scout2")
        p.add_argument("--param", action="append", metavar="NAME=VALUE", help="override a model parameter (SI)")
        p.add_argument("--params", metavar="FILE.toml", help="parameter overrides from a TOML file")
        p.add_argument("--json", action="store_true", help="print JSON (SI units, radians)")
        p.add_argument("--no-compile", action="store_true", help="use interpreted CasADi (no C compiler)")

    fmt = argparse.RawDescriptionHelpFormatter
    pm = sub.add_parser("map", help="evaluate one stride of the return map", epilog=MAP_EXAMPLE, formatter_class=fmt)
    common(pm)
    pm.add_argument("--state", required=True, help="apex state, SI/rad: slip y,xdot; scout2 y,theta,xdot,thetadot")
    pm.add_argument("--touchdown-deg", type=float, nargs="+", required=True, help="touchdown angle(s) [deg]")
    pm.set_defaults(func=cmd_map)

    ps = sub.add_parser("solve", help="find a fixed point", epilog=SOLVE_EXAMPLE, formatter_class=fmt)
    common(ps)
    ps.add_argument("--apex-height", type=float, help="apex height y [m]")
    ps.add_argument("--speed", type=float, help="forward speed xdot [m/s]")
    ps.add_argument("--pitch-rate-deg", type=float, help="scout2 symmetric scheme: pitch rate [deg/s]")
    ps.add_argument("--touchdown-deg", type=float, nargs="+", help="fixed touchdown angle(s) [deg]")
    ps.add_argument("--neutral", action="store_true", help="slip: the neutral touchdown angle at the apex")
    ps.add_argument("--guess", help="scout2 initial guess y,theta,xdot,thetadot (SI, rad)")
    ps.add_argument("--pin", help="family member: energy=J | y=m | xdot=m/s | thetadot=rad/s")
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

    pw = sub.add_parser("sweep", help="run or resume a parameter sweep (dask) into a zarr store",
                        epilog="example:\n  stridemap sweep docs/studies/atlas.toml --store atlas.zarr --workers 2",
                        formatter_class=fmt)
    pw.add_argument("spec", help="sweep spec (TOML; see stridemap.sweepspec)")
    pw.add_argument("--store", required=True, metavar="OUT.zarr", help="zarr store (created, or resumed)")
    pw.add_argument("--scheduler", metavar="ADDRESS", help="use a running dask scheduler (tcp://host:port)")
    pw.add_argument("--workers", type=int, help="worker processes of the local cluster (default: usable cores)")
    pw.add_argument("--quiet", action="store_true", help="no progress bar")
    pw.set_defaults(func=cmd_sweep, model=None)
    return ap


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    want_json = "--json" in argv
    try:
        args = build_parser().parse_args(argv)
        if not getattr(args, "command", None):
            raise UsageError("choose a command: map, solve, family or sweep (see stridemap --help)")
        if args.model is not None:
            get_model(args.model)
        return args.func(args)
    except (UsageError, ValueError) as exc:
        return _fail(f"error: {exc}", want_json, 2)
    except (StrideError, NoConvergenceError) as exc:
        return _fail(f"error: {type(exc).__name__}: {exc}", want_json, 1)


def _fail(msg, want_json, code):
    print(msg, file=sys.stderr)
    if want_json:
        print(json.dumps({"converged": False, "error": msg}))
    return code


if __name__ == "__main__":
    sys.exit(main())
