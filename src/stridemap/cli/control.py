"""``stridemap control MODEL ...``: a stride-to-stride controller designed at a fixed point
(x*, u*) (:mod:`stridemap.control`): the linear law u = u* − K (x − x*) of Eq. 4.8 by LQR or
pole placement, deadbeat, or the passive open loop u = u*; its closed-loop eigenvalues; a run
of the closed loop from a perturbed state on the energy level; and with ``--step-limits K`` the
largest step down and up survived for K strides (:mod:`stridemap.control.terrain`).

The fixed point is the one of ``solve``: fixed touchdown angles (``--touchdown-deg`` with
``--guess``) or the symmetric scheme (``--apex-height --speed --pitch-rate-deg``); giving both is
refused, naming both, as in ``solve`` (:mod:`stridemap.cli.scheme`). ``--strides`` and
``--step-limits`` are at most :data:`~stridemap.cli.parsing.MAX_STRIDES` unless
``$STRIDEMAP_MAX_STRIDES`` raises the bound. Ctrl-C during the closed-loop run or the step limits
keeps what was computed: the fixed point and the controller (and the run, if it was done) are
printed (``--json``: with ``"interrupted": true``), stderr says what did not complete, and the exit
status is :data:`~stridemap.cli.output.EXIT_INTERRUPTED`.

Example
-------
>>> from stridemap.cli.app import main
>>> main(["control", "slip", "--touchdown-deg", "26", "--guess", "0.93,7.1", "--strides", "2"])  # doctest: +ELLIPSIS
slip lqr controller at the fixed point ...
0
"""
from __future__ import annotations

import argparse
import math

import numpy as np

from ..core.model import get_model
from ..errors import is_interrupt
from .options import MAX_PITCH_RATE_DEG, model_params, return_map, touchdown_radians
from ..util.signals import sigint_ignored
from .output import EXIT_INTERRUPTED, echo, echo_err, echo_json
from .parsing import Number, UsageError, parse_floats, require, stride_count
from .report import as_list, eigenvalue_pairs, input_dict, state_dict
from .scheme import check_scheme_options

__all__ = ["add_parser", "cmd_control", "PERTURB_FLOOR", "LIMIT_DEG"]

#: ``control --limit-deg`` default: the controller's touchdown angles stay within ±80°.
LIMIT_DEG = 80.0

CONTROL_EXAMPLE = """examples:
  stridemap control scout2 --touchdown-deg 16 12 --guess 0.38,0,1.4,2.0944 --design lqr --perturb 0.05
  stridemap control scout2 --apex-height 0.35 --speed 1 --pitch-rate-deg 120 --design place --poles 0.3,0.2,0.1
  stridemap control scout2 --touchdown-deg 16 12 --guess 0.38,0,1.4,2.0944 --design deadbeat --json
  stridemap control biped_walk --touchdown-deg 21 --guess 0.978,1.09,0 --perturb 0.01
  stridemap control examples/templates/damped_slip.py --touchdown-deg 26 --guess 0.93,7.1 --design deadbeat
  (MODEL: a registered name, stridemap models lists them, or the path of a template file)"""


def add_parser(sub, common):
    """Add ``control`` to the subparsers ``sub``; ``common`` adds the model options."""
    fmt = argparse.RawDescriptionHelpFormatter
    pc = sub.add_parser("control", help="design a stride-to-stride controller at a fixed point and run the "
                        "closed loop", epilog=CONTROL_EXAMPLE, formatter_class=fmt)
    common(pc)
    pc.add_argument("--touchdown-deg", type=Number("deg"), nargs="+", help="fixed point at these touchdown angles [deg]")
    pc.add_argument("--guess", help="initial guess of the fixed point, comma-separated in the model's state order "
                                    "(SI, rad; stridemap models lists it)")
    pc.add_argument("--apex-height", type=Number("m", positive=True), help="symmetric fixed point: apex height y [m]")
    pc.add_argument("--speed", type=Number("m/s", positive=True), help="symmetric fixed point: forward speed xdot [m/s]")
    pc.add_argument("--pitch-rate-deg", type=Number("deg/s", within=MAX_PITCH_RATE_DEG),
                    help="symmetric fixed point: pitch rate [deg/s], within ±3600")
    pc.add_argument("--design", choices=("lqr", "place", "deadbeat", "terrain-deadbeat", "passive"), default="lqr",
                    help="controller (default lqr; terrain-deadbeat: deadbeat told the ground ahead; "
                         "passive: the open loop u = u*)")
    pc.add_argument("--q", help="LQR: diagonal of Q on the design coordinates, comma-separated")
    pc.add_argument("--r", help="LQR: diagonal of R [1/rad^2], comma-separated")
    pc.add_argument("--poles", help="place: closed-loop poles on the design coordinates, e.g. 0.3,0.2,0.1")
    pc.add_argument("--limit-deg", type=Number("deg"),
                    help=f"touchdown angles limited to ±this [deg] (default {LIMIT_DEG:g}; not with --design passive)")
    pc.add_argument("--perturb", type=Number(), default=0.05,
                    help="relative perturbation of the last state before the run (of max(|x*|, 0.1) for a "
                         "state near zero), projected onto the energy level (default 0.05)")
    pc.add_argument("--strides", type=int, default=30,
                    help="closed-loop strides to run (default 30; at most 10000 unless $STRIDEMAP_MAX_STRIDES allows more)")
    pc.add_argument("--step-limits", type=int, metavar="K",
                    help="rough ground: the largest step down and up (the level changes by the step at stride 0 "
                         "and stays) survived for K strides, by bisection to 0.25 mm (stridemap.control.terrain)")
    pc.set_defaults(func=cmd_control)


#: ``control --perturb`` perturbs the last state by a share of max(|x*|, PERTURB_FLOOR): a state
#: that is zero at the fixed point (a walker's vertical speed) is still perturbed.
PERTURB_FLOOR = 0.1


def cmd_control(args):
    """Design the controller, report open/closed-loop eigenvalues, run the perturbed closed loop."""
    from .. import control as ctl
    from ..solvers import fixedpoint as fpm
    model = get_model(args.model)
    if model.massive:
        raise UsageError(f"control needs massless legs: the controllers' input limits keep each leg's touchdown "
                         f"above the ground, and {model.name}'s inputs are the flight servo's setpoints (its legs "
                         f"have mass); solve its fixed point with `stridemap solve`")
    check_scheme_options(args, model)
    params = model_params(model, args)
    if args.limit_deg is not None and args.design == "passive":
        raise UsageError("--limit-deg and --design passive cannot be given together: the passive open loop "
                         "u = u* has no limits to apply")
    limit_deg = LIMIT_DEG if args.limit_deg is None else args.limit_deg
    if not (0 < limit_deg < 90):
        raise UsageError(f"--limit-deg must be in (0, 90) deg, got {limit_deg:g}")
    stride_count(args.strides, "--strides", lower=0)
    if not (math.isfinite(args.perturb) and abs(args.perturb) < 0.5):
        raise UsageError(f"--perturb must be a relative perturbation in (-0.5, 0.5), got {args.perturb}")
    if args.step_limits is not None:
        stride_count(args.step_limits, "--step-limits")
        from ..control.terrain import rough_ground_refusal
        why = rough_ground_refusal(model)
        if why is not None:
            raise UsageError(f"--step-limits: {why}")
    for opt in ("guess", "q", "r", "poles"):     # every option is checked before the map is built
        if getattr(args, opt):
            parse_floats(getattr(args, opt), f"--{opt}")
    if args.touchdown_deg:
        touchdown_radians(model, args.touchdown_deg)
    else:
        require(args, "apex_height", "speed", "pitch_rate_deg")
    P = return_map(model, params, args)
    if args.touchdown_deg:
        if len(args.touchdown_deg) != P.nu:
            raise UsageError(f"--touchdown-deg takes {P.nu} angle(s) ({', '.join(model.input_names)}), "
                             f"got {len(args.touchdown_deg)}")
        guess = parse_floats(args.guess, "--guess") if args.guess else None
        if guess is None or len(guess) != P.nx:
            raise UsageError(f"give --guess with {P.nx} numbers ({','.join(model.state_names)}; SI, rad)")
        fp = fpm.fixed_touchdown(P, touchdown_radians(model, args.touchdown_deg), guess)
    else:
        require(args, "apex_height", "speed", "pitch_rate_deg")
        fp = fpm.symmetric(P, args.apex_height, args.speed, math.radians(args.pitch_rate_deg))
    lim = ctl.InputLimits(lower=-math.radians(limit_deg), upper=math.radians(limit_deg))
    out = {"model": model.name, "params": params.as_dict(), "design": args.design,
           "fixed_point": {"state": state_dict(model, fp.state), "touchdown": input_dict(model, fp.touchdown),
                           "energy": fp.energy, "spectral_radius_passive": fp.stability.spectral_radius}}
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
            Q = np.diag(parse_floats(args.q, "--q")) if args.q else None
            R = np.diag(parse_floats(args.r, "--r")) if args.r else None
            c = ctl.lqr(P, fp.state, fp.touchdown, Q, R, limits=lim)
        else:
            if not args.poles or args.q or args.r:
                raise UsageError("--design place needs --poles (and no --q/--r)")
            c = ctl.place(P, fp.state, fp.touchdown, parse_floats(args.poles, "--poles"), limits=lim)
        out.update({"coordinates": list(c.coordinates), "energy_level": c.energy_level, "gain": as_list(c.gain),
                    "open_loop_eigenvalues": eigenvalue_pairs(c.open_loop_eigenvalues),
                    "closed_loop_eigenvalues": eigenvalue_pairs(c.closed_loop_eigenvalues),
                    "closed_loop_spectral_radius": c.spectral_radius})
    x0 = fp.state.copy()
    k = P.nx - 1
    scale = max(abs(x0[k]), PERTURB_FLOOR)   # a coordinate zero at x* is perturbed by a share of the floor
    x0[k] += args.perturb * scale
    solve = "xdot" if "xdot" in model.state_names and model.state_names[k] != "xdot" else model.state_names[0]
    x0 = ctl.project_to_energy_level(P, x0, fp.energy, solve)
    run = err = None
    try:
        run = ctl.simulate(P, c, x0, args.strides, tol=1e-8)
        err = np.max(np.abs(run.states - fp.state) / np.maximum(np.abs(fp.state), 0.1), axis=1)
        out["run"] = {"start": state_dict(model, x0), "strides": len(run.inputs), "converged_at": run.converged_at,
                      "failure": run.failure, "failure_stride": run.failure_stride, "relative_error": as_list(err)}
        if args.step_limits is not None:
            from ..control.terrain import step_limit
            out["step_limits"] = {}
            for d in ("down", "up"):
                sl = step_limit(P, c, fp.state, args.step_limits, d)
                out["step_limits"][d] = {"strides": sl.strides, "limit": sl.limit, "failed": sl.failed,
                                         "failure": sl.failure, "failure_stride": sl.failure_stride,
                                         "settled": state_dict(model, sl.settled), "simulations": sl.simulations}
    except BaseException as exc:
        if not is_interrupt(exc):
            raise
        with sigint_ignored():   # keep what was computed: the fixed point, the controller, the run if done
            stage = "the closed-loop run" if run is None else "the step limits"
            echo_err(f"interrupted: {stage} did not complete; the fixed point and the controller"
                     f"{' and the run' if run is not None else ''} are printed")
            out["interrupted"] = True
            _control_output(model, args, fp, c, out, run, err, k, scale)
        return EXIT_INTERRUPTED
    _control_output(model, args, fp, c, out, run, err, k, scale)
    return 0


def _control_output(model, args, fp, c, out, run, err, k, scale):
    if args.json:
        echo_json("control", out)
        return
    deg = math.degrees
    echo(f"{model.name} {args.design} controller at the fixed point "
         + ", ".join(f"{n} = {v:.6g}" for n, v in zip(model.state_names, fp.state))
         + "; touchdown [deg] " + ", ".join(f"{deg(v):.4f}" for v in fp.touchdown))
    echo(f"  passive spectral radius {fp.stability.spectral_radius:.6f}")
    if args.design in ("lqr", "place"):
        where = "on the energy level" if c.energy_level else "in full coordinates"
        echo(f"  designed {where}, coordinates ({', '.join(c.coordinates)})")
        echo("  closed-loop eigenvalues: " + ", ".join(f"{z.real:.6f}{z.imag:+.6f}j"
                                                    for z in c.closed_loop_eigenvalues)
             + f"  (radius {c.spectral_radius:.6f})")
        echo("  gain K [rad per state unit]: " + "; ".join(", ".join(f"{v:.5g}" for v in row) for row in c.gain))
    if run is None:
        return
    tail = (f"converged (relative 1e-8) after {run.converged_at} strides" if run.converged_at is not None else
            f"failed at stride {run.failure_stride}: {run.failure}" if run.failure else
            f"not converged after {len(run.inputs)} strides (error {err[-1]:.3g})")
    floor = f" of {PERTURB_FLOOR:g} (|{model.state_names[k]}*| < {PERTURB_FLOOR:g})" if scale > abs(fp.state[k]) else ""
    echo(f"  closed loop from {model.state_names[k]} {args.perturb:+.0%}{floor} on the energy level: {tail}")
    for d, sl in out.get("step_limits", {}).items():
        then = ("no failure up to the largest step tried" if sl["failed"] is None else
                f"{sl['failure']} at stride {sl['failure_stride']} after a step of {1000 * sl['failed']:.2f} mm")
        echo(f"  largest step {d} survived for {sl['strides']} strides: {1000 * sl['limit']:.2f} mm ({then})")
