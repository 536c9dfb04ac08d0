"""``stridemap solve MODEL ...``: a fixed point x* = P(x*, u*) of the return map, its stability,
and with ``--robot`` the limit cycle of the controlled robot.

The scheme follows from the options and the model's metadata:

* ``--neutral`` (one leg without pitch): the neutral touchdown angle at the apex
  (:func:`stridemap.solvers.fixedpoint.neutral_angle`);
* ``--touchdown-deg``: the touchdown angles fixed, the state solved on a pinned member of the
  family (``--pin``, else the energy of the guess; :func:`~stridemap.solvers.fixedpoint.fixed_touchdown`);
* ``--apex-height --speed --pitch-rate-deg`` (two legs on a pitching body): the symmetric scheme
  of Section 4.2 (:func:`~stridemap.solvers.fixedpoint.symmetric`);
* ``--scan`` with ``--touchdown-deg``: every fixed point on the pinned level (``--pin``, else the
  energy of the guess), each with its stability (:func:`stridemap.solvers.scan.scan_level`);
* ``--robot``: Newton on all the states of the controlled map
  (:func:`stridemap.robot.limitcycle.limit_cycle`; options in :mod:`stridemap.cli.robot`).

Example
-------
>>> from stridemap.cli.app import main
>>> main(["solve", "slip", "--apex-height", "1", "--speed", "7", "--neutral"])  # doctest: +ELLIPSIS
slip neutral fixed point: converged ...
0
"""
from __future__ import annotations

import argparse
import math
import time

from ..core.model import get_model
from .options import MAX_PITCH_RATE_DEG, model_params, return_map, touchdown_radians
from .output import echo, echo_json
from .parsing import Number, UsageError, option_name, parse_floats, parse_number, require
from .report import degree_list, eigenvalue_pairs, fixed_point_json, leg_dict, liftoff_angles, state_dict
from .robot import add_robot_options, controlled_map, drive_dict, robot_config
from .scheme import check_scheme_options

__all__ = ["add_parser", "cmd_solve", "cmd_solve_robot", "ROBOT_OPTIONS"]

#: The options (argparse dests) of ``solve`` read only with ``--robot``; without it they are refused.
ROBOT_OPTIONS = ("config", "torque", "sweep_limit_deg", "sweep_reference", "drive", "damping")

SOLVE_EXAMPLE = """examples:
  stridemap solve slip --apex-height 1 --speed 7 --neutral --json
  stridemap solve slip --apex-height 1 --speed 7 --touchdown-deg 26 --json
  stridemap solve scout2 --touchdown-deg 16 12 --guess 0.38,0,1.4,2.0944 --json
  stridemap solve scout2 --touchdown-deg 16 12 --guess 0.38,0,1.4,2.0944 --pin y=0.33
  stridemap solve scout2 --apex-height 0.35 --speed 3 --pitch-rate-deg 120 --json
  stridemap solve biped_walk --touchdown-deg 20 --guess 0.976,1.11,0 --pin energy=820 --param k=15000
  stridemap solve examples/templates/monopod.py --touchdown-deg 22 --guess 1.1,0,4.5,0.07 --pin y=1.1
  stridemap solve slip --touchdown-deg 22 --pin energy=1784.8 --scan      # every fixed point on the level
  (MODEL: a registered name, stridemap models lists them, or the path of a template file)"""


def add_parser(sub, common):
    """Add ``solve`` (with the controlled robot's options) to the subparsers ``sub``; ``common``
    adds the model options."""
    ps = sub.add_parser("solve", help="find a fixed point", epilog=SOLVE_EXAMPLE,
                        formatter_class=argparse.RawDescriptionHelpFormatter)
    common(ps)
    ps.add_argument("--apex-height", type=Number("m", positive=True),
                    help="apex height y [m] (at another section: its height y)")
    ps.add_argument("--speed", type=Number("m/s", positive=True), help="forward speed xdot [m/s]")
    ps.add_argument("--pitch-rate-deg", type=Number("deg/s", within=MAX_PITCH_RATE_DEG),
                    help="symmetric scheme (two legs on a pitching body): pitch rate [deg/s], within ±3600")
    ps.add_argument("--touchdown-deg", type=Number("deg"), nargs="+", help="fixed touchdown angle(s) [deg]")
    ps.add_argument("--neutral", action="store_true",
                    help="one leg without pitch: the neutral touchdown angle at the apex")
    ps.add_argument("--guess", help="initial section state, comma-separated in the model's state order (SI, rad; "
                    "`stridemap models` lists it); default: the template's declared guess or example point")
    ps.add_argument("--pin", metavar="NAME=VALUE", action="append",
                    help="family member: energy=J or a state of the model's pins (SI, rad; stridemap models lists "
                    "them); one --pin only")
    ps.add_argument("--scan", action="store_true", help="with --touchdown-deg: every fixed point on the pinned level "
                    "(--pin, else the energy of the guess), each with its stability (stridemap.solvers.scan)")
    ps.add_argument("--robot", action="store_true", help="the controlled robot's limit cycle (controller, drive, "
                    "damping; --guess is the start apex; see stridemap.cli.robot)")
    add_robot_options(ps, solve=True)
    ps.set_defaults(func=cmd_solve)


def cmd_solve(args):
    """Solve for the fixed point of the scheme the options choose and print it."""
    from ..solvers import fixedpoint as fpm
    if getattr(args, "robot", False):
        return cmd_solve_robot(args)
    for opt in ROBOT_OPTIONS:
        if getattr(args, opt, None) is not None:
            raise UsageError(f"{option_name(opt)} belongs to the controlled robot: give it with --robot "
                             f"(the passive fixed point has no controller, drive or config)")
    model = get_model(args.model)
    td = args.touchdown_deg
    check_scheme_options(args, model, target_as_guess=True)
    params = model_params(model, args)
    if args.neutral:             # every option is checked before the map is built (and compiled)
        if not model.has_neutral_angle:
            raise UsageError(f"--neutral needs a one-legged model without pitch; for {model.name} give "
                             f"--apex-height, --speed and --pitch-rate-deg, or --touchdown-deg")
        require(args, "apex_height", "speed")
    elif model.has_symmetric_scheme and not td:
        require(args, "apex_height", "speed", "pitch_rate_deg")
    if args.guess:
        parse_floats(args.guess, "--guess")
    if td:
        touchdown_radians(model, td)
    _pin(args)
    if getattr(args, "scan", False) and model.massive:
        raise UsageError(f"--scan lists the fixed points on an energy level; {model.name}'s legs have mass, its "
                         f"impacts take energy at every stride and its fixed points are isolated: solve from --guess")
    if getattr(args, "scan", False) and (args.neutral or not td):
        raise UsageError("--scan lists the fixed points at fixed touchdown angles: give --touchdown-deg "
                         "(and --pin energy=J, or a guess whose energy is the level)")
    P = return_map(model, params, args)
    _check_guess(args, model, P, td)
    t0 = time.perf_counter()
    if getattr(args, "scan", False):
        return _solve_scan(args, model, params, P, td, t0)
    if args.neutral:
        if not model.has_neutral_angle:
            raise UsageError(f"--neutral needs a one-legged model without pitch; for {model.name} give "
                             f"--apex-height, --speed and --pitch-rate-deg, or --touchdown-deg")
        if td:
            raise UsageError("--neutral computes the touchdown angle: do not also give --touchdown-deg")
        require(args, "apex_height", "speed")
        fp = fpm.neutral_angle(P, args.apex_height, args.speed)
    elif not model.has_symmetric_scheme:
        n_in = len(model.input_names)
        if not td or len(td) != n_in:
            raise UsageError(f"{model.name}: give {'--neutral, or ' if model.has_neutral_angle else ''}"
                             f"{n_in} --touchdown-deg angle(s) with --apex-height and --speed")
        if args.guess:
            x0 = parse_floats(args.guess, "--guess")
            if len(x0) != len(model.state_names):
                raise UsageError(f"--guess takes {len(model.state_names)} numbers: "
                                 f"{','.join(model.state_names)} (SI, rad)")
        elif tuple(model.state_names) == ("y", "xdot"):
            if args.apex_height is None or args.speed is None:
                missing = [o for o, v in (("--apex-height", args.apex_height), ("--speed", args.speed)) if v is None]
                raise UsageError(f"{model.name} at fixed touchdown angles needs a start: give {' and '.join(missing)} "
                                 f"(the apex the search starts from), or --guess {','.join(model.state_names)}")
            x0 = [args.apex_height, args.speed]
        elif model.general and tuple(model.state_names[:2]) == ("y", "xdot"):
            # a section other than the apex: the guess is (y, xdot) with every other state 0
            require(args, "apex_height", "speed")
            x0 = [args.apex_height, args.speed] + [0.0] * (len(model.state_names) - 2)
        else:
            raise UsageError(f"{model.name}: give --guess {','.join(model.state_names)} (SI, rad)")
        if model.massive and _pin(args):
            raise UsageError(f"{model.name}: a fixed point of a template with massive legs is isolated (its impacts "
                             f"take energy at every stride): no --pin")
        pin = _pin(args) or (None if model.massive else ("energy", P.energy(x0)))
        fp = fpm.fixed_touchdown(P, touchdown_radians(model, td), x0, pin=pin)
    elif td:
        if len(td) != model.nlegs:
            raise UsageError(f"{model.name}: --touchdown-deg takes {model.nlegs} angles "
                             f"({' '.join(model.gait.legs)})")
        if args.pitch_rate_deg is not None:
            raise UsageError("--pitch-rate-deg belongs to the symmetric scheme; with --touchdown-deg use --pin")
        if args.guess:
            guess = parse_floats(args.guess, "--guess")
        else:
            try:
                guess = list(fpm.default_guess(model))
            except ValueError as exc:
                raise UsageError(f"{exc}: --guess {','.join(model.state_names)} (SI, rad)") from None
        if len(guess) != len(model.state_names):
            raise UsageError(f"--guess takes {len(model.state_names)} numbers: {','.join(model.state_names)} (SI, rad)")
        fp = fpm.fixed_touchdown(P, touchdown_radians(model, td), guess, pin=_pin(args))
    else:
        require(args, "apex_height", "speed", "pitch_rate_deg")
        if args.guess:
            raise UsageError("--guess is for --touchdown-deg; the symmetric scheme starts from the pronking limit")
        fp = fpm.symmetric(P, args.apex_height, args.speed, math.radians(args.pitch_rate_deg))
    wall = time.perf_counter() - t0
    if args.json:
        out = fixed_point_json(model, fp, wall)
        out["params"] = params.as_dict()
        echo_json("solve", out)
    else:
        echo(_summary(model, fp))
    return 0


def _scan_guess(args, model):
    """The state a scan's line runs through: ``--guess``, else (``--apex-height``, ``--speed``) for a
    (y, ẋ) state, else the template's default guess."""
    from ..solvers import fixedpoint as fpm
    n = len(model.state_names)
    if args.guess:
        x0 = parse_floats(args.guess, "--guess")
        if len(x0) != n:
            raise UsageError(f"--guess takes {n} numbers: {','.join(model.state_names)} (SI, rad)")
        return x0
    if tuple(model.state_names[:2]) == ("y", "xdot") and args.apex_height is not None and args.speed is not None:
        return [args.apex_height, args.speed] + [0.0] * (n - 2)
    try:
        return list(fpm.default_guess(model))
    except ValueError as exc:
        raise UsageError(f"{exc}: --guess {','.join(model.state_names)} (SI, rad)") from None


def _solve_scan(args, model, params, P, td, t0):
    """``solve --scan``: every fixed point :func:`stridemap.solvers.scan.scan_level` finds on the level."""
    from ..solvers.scan import scan_level
    if len(td) != len(model.input_names):
        raise UsageError(f"{model.name}: --touchdown-deg takes {len(model.input_names)} angle(s)")
    x0 = _scan_guess(args, model)
    pin = _pin(args) or ("energy", P.energy(x0))
    sc = scan_level(P, touchdown_radians(model, td), pin, x0)
    wall = time.perf_counter() - t0
    if args.json:
        points = []
        for fp in sc.points:
            one = fixed_point_json(model, fp)
            one.pop("params", None)
            points.append(one)
        echo_json("solve", {"model": model.name, "params": params.as_dict(), "scheme": "scan",
                            "pin": {pin[0]: pin[1]}, "touchdown": dict(zip(model.input_names, map(math.radians, td))),
                            "coordinate": sc.coordinate, "bounds": list(sc.bounds), "samples": int(sc.samples.size),
                            "brackets": [list(b) for b in sc.brackets], "failed_brackets": sc.failed, "backward_brackets": sc.backward,
                            "count": len(sc.points), "fixed_points": points, "evaluations": sc.evaluations,
                            "wall_time": wall})
        return 0
    echo(f"{model.name} scan {sc.describe()}")
    for k, fp in enumerate(sc.points, 1):
        st = fp.stability
        echo(f"  [{k}] {_state_text(model, fp.state)[9:]}; touchdown [deg] "
             + ", ".join(f"{math.degrees(v):.6f}" for v in fp.touchdown)
             + f"; energy {fp.energy:.6f} J; {fp.stride.label}; spectral radius {st.spectral_radius:.6f}: {st.verdict}")
    if sc.failed:
        echo(f"  ({sc.failed} bracket(s) where Newton did not converge)")
    return 0


def _check_guess(args, model, P, td) -> None:
    """A ``--guess`` the map cannot start from (y <= 0, a pitch or angle past 90 deg, a hip under the
    ground) is bad input (exit 2), refused before the solver starts."""
    if not (args.guess and td):
        return
    x0 = parse_floats(args.guess, "--guess")
    if len(x0) != len(model.state_names) or len(td) != len(model.input_names):
        return                   # the scheme's own checks name the expected counts
    try:
        P.check_inputs(x0, touchdown_radians(model, td))
    except ValueError as exc:
        raise UsageError(f"--guess {args.guess}: {exc}") from None


def _pin(args):
    """``--pin NAME=VALUE`` as (NAME, value), or None."""
    if not args.pin:
        return None
    if len(args.pin) > 1:
        raise UsageError(f"--pin given {len(args.pin)} times ({', '.join(args.pin)}): a member of the family is "
                         f"pinned by one quantity; give one --pin")
    pin = args.pin[0]
    if "=" not in pin:
        raise UsageError(f"--pin takes NAME=VALUE (energy, or a state the model pins: stridemap models lists "
                         f"them), got {pin!r}")
    k, v = pin.split("=", 1)
    return (k.strip(), parse_number(v, f"--pin {k.strip()}:"))


def _state_text(model, x) -> str:
    """``  state: y = ..., theta = ... deg, ...``: pitch angles and rates in degrees."""
    deg = math.degrees
    return "  state: " + ", ".join(
        f"{n} = {deg(v):.6g} deg{'/s' if 'dot' in n else ''}" if n.startswith("theta") else f"{n} = {v:.8g}"
        for n, v in zip(model.state_names, x))


def _eigenvalues_text(st) -> str:
    return "  eigenvalues of A: " + ", ".join(f"{z.real:.6f}{z.imag:+.6f}j" for z in st.eigenvalues)


def _summary(model, fp):
    deg = math.degrees
    st = fp.stability
    parts = [f"{model.name} {fp.scheme} fixed point: converged in {fp.iterations} iterations "
             f"(residual {fp.residual:.2e}, {fp.evaluations} map evaluations)"]
    parts.append(_state_text(model, fp.state))
    if model.massive:   # the setpoints given, the touchdown angle a result, the energy flows
        parts.append("  setpoints [deg]: " + ", ".join(f"{n} = {deg(v):.6f}" for n, v in zip(model.input_names,
                                                                                            fp.inputs))
                     + "   touchdown angle [deg]: " + degree_list(fp.touchdown.tolist()))
        parts.append("  flows [J]: " + ", ".join(f"{n} {v:.6f}" for n, v in fp.stride.flows.items()))
    else:
        parts.append("  touchdown [deg]: " + ", ".join(f"{deg(v):.6f}" for v in fp.touchdown)
                     + "   lift-off [deg]: " + degree_list(liftoff_angles(model, fp.stride)))
    parts.append(f"  energy {fp.energy:.6f} J, stride time {fp.stride.stride_time:.6f} s, "
                 f"sequence: {' -> '.join(fp.stride.sequence)} ({fp.stride.label})")
    parts.append(_eigenvalues_text(st))
    which = "" if model.massive else " (without the energy eigenvalue)"   # (massive legs: no energy eigenvalue)
    parts.append(f"  spectral radius{which} {st.spectral_radius:.6f}: {st.verdict}")
    return "\n".join(parts)


def cmd_solve_robot(args):
    """``solve --robot``: the controlled robot's limit cycle, its case (isolated, or a member of
    the conservative family), energy flows, specific resistance and stability."""
    from ..robot.limitcycle import limit_cycle, robot_mass
    model = get_model(args.model)
    for opt in ("apex_height", "speed", "pitch_rate_deg", "pin"):
        if getattr(args, opt, None) is not None:
            raise UsageError(f"--robot and --{opt.replace('_', '-')} cannot be given together: --{opt.replace('_', '-')} "
                             f"is for the passive schemes; the robot's limit cycle is isolated: give the controller "
                             f"and --guess")
    if getattr(args, "scan", False):
        raise UsageError("--robot and --scan cannot be given together: --scan lists the fixed points of a passive "
                         "level; the robot's limit cycle is isolated (solve it from --guess)")
    if args.neutral:
        raise UsageError("--robot and --neutral cannot be given together: --neutral is for a passive model with "
                         "one leg; the robot's limit cycle is isolated")
    cfg = robot_config(model, args)
    R = controlled_map(model, cfg)
    cyc = limit_cycle(R, cfg.controller, cfg.start)
    s, st = cyc.stride, cyc.stability
    p = R.params
    eps = cyc.specific_resistance(robot_mass(R), p.g)
    what = ("isolated fixed point of the dissipative controlled map (Newton on all "
            f"{len(model.state_names)} states, every eigenvalue counts)" if cyc.case == "isolated" else
            "member of a family of the conservative map (no damping, no torque: the energy eigenvalue is removed)")
    if args.json:
        c = cfg.controller
        echo_json("solve", {
            "model": model.name, "case": cyc.case, "converged": True, "params": p.as_dict(),
            "drive": drive_dict(cfg.drive),
            "controller": {"inputs": dict(zip(c.input_names, map(float, c.inputs()))),
                           "sweep_reference": c.sweep_reference},
            "iterations": cyc.iterations, "residual": cyc.residual, "evaluations": cyc.evaluations,
            "state": state_dict(model, cyc.state), "speed": cyc.speed,
            "energy": s.energy_start, "energy_next": s.energy_end,
            "stride_time": s.stride_time, "sequence": list(s.sequence), "sequence_label": s.label,
            "hip_work": s.hip_work, "damper_loss": s.damper_loss, "battery_energy": s.battery_energy,
            "mechanical_power": cyc.mechanical_power, "electrical_power": cyc.electrical_power,
            "specific_resistance": eps, "sweep_time": leg_dict(model, s.sweep_time),
            "limited_time": leg_dict(model, s.limited_time),
            "eigenvalues": eigenvalue_pairs(st.eigenvalues),
            "spectral_radius": st.spectral_radius, "verdict": st.verdict, "stable": st.stable,
            "A": s.A.tolist(), "B": s.B.tolist()})
        return 0
    echo(f"{model.name} controlled limit cycle: converged in {cyc.iterations} iterations "
         f"(residual {cyc.residual:.2e}, {cyc.evaluations} map evaluations)")
    echo(f"  case: {what}")
    echo(_state_text(model, cyc.state))
    echo(f"  speed {cyc.speed:.4f} m/s, stride time {s.stride_time:.4f} s, sequence: {' -> '.join(s.sequence)} ({s.label})")
    echo(f"  per stride: hip work {s.hip_work:.3f} J, damper loss {s.damper_loss:.3f} J, battery {s.battery_energy:.3f} J; "
         f"power {cyc.mechanical_power:.2f} W mechanical, {cyc.electrical_power:.2f} W electrical; "
         f"specific resistance {eps:.3f}")
    echo(_eigenvalues_text(st))
    echo(f"  spectral radius {st.spectral_radius:.6f}: {st.verdict}")
    return 0
