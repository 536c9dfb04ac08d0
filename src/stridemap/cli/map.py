"""``stridemap map MODEL --state X --touchdown-deg U...``: one stride of the return map
x_{k+1} = P(x_k, u_k) with its Jacobians A = ∂P/∂x, B = ∂P/∂u.

The text output names the stride's event sequence, the next state, the lift-off angles and the
mechanical energy [J] of the start and of the next section state (the apex for most models) with
its relative drift; ``--json`` (the schema of :mod:`stridemap.cli.output`) adds the event times, the
stride time, the forward advance, A and B.

Example
-------
>>> from stridemap.cli.app import main
>>> main(["map", "slip", "--state", "1,7", "--touchdown-deg", "26"])  # doctest: +ELLIPSIS
slip stride: ...
0
"""
from __future__ import annotations

import argparse

from ..core.model import get_model
from .options import model_params, return_map, state_vector, touchdown_radians
from .output import echo, echo_json
from .parsing import Number
from .report import as_list, degree_list, input_dict, leg_dict, liftoff_angles, massive_json, state_dict

__all__ = ["add_parser", "cmd_map"]

MAP_EXAMPLE = """examples:
  stridemap map slip --state 1,7 --touchdown-deg 26
  stridemap map scout2 --state 0.36,0.01,2.2,1.9 --touchdown-deg 22 17 --json
  stridemap map biped_walk --state 0.97,1.116,0 --touchdown-deg 21
  stridemap map examples/templates/monopod.py --state 1.1,0,5,0 --touchdown-deg 25   # a template file"""


def add_parser(sub, common):
    """Add ``map`` to the subparsers ``sub``; ``common`` adds the model options."""
    pm = sub.add_parser("map", help="evaluate one stride of the return map", epilog=MAP_EXAMPLE,
                        formatter_class=argparse.RawDescriptionHelpFormatter)
    common(pm)
    pm.add_argument("--state", required=True, help="the section state (the apex for most models), comma-separated "
                                                   "in the model's state order (SI, rad; stridemap models lists it)")
    pm.add_argument("--touchdown-deg", type=Number("deg"), nargs="+", required=True,
                    help="touchdown angle(s) [deg], one per map input (stridemap models lists them; with "
                         "massive legs the flight servo's leg-angle setpoints)")
    pm.set_defaults(func=cmd_map)


def cmd_map(args):
    """Evaluate one stride with its Jacobians and print it."""
    model = get_model(args.model)
    params = model_params(model, args)
    x = state_vector(model, args.state, "--state")
    u = touchdown_radians(model, args.touchdown_deg)
    P = return_map(model, params, args)
    s = P.evaluate(x, u, jacobian=True)
    if args.json:
        out = {
            "model": model.name, "params": params.as_dict(), "state": state_dict(model, s.state),
            "touchdown": input_dict(model, s.inputs if model.massive else s.touchdown),
            "next": state_dict(model, s.next), "liftoff": leg_dict(model, liftoff_angles(model, s)),
            "sequence": list(s.sequence), "sequence_label": s.label, "event_times": s.event_times,
            "stride_time": s.stride_time, "x_advance": s.x_advance, "energy": s.energy_start,
            "energy_next": s.energy_end, "energy_drift": s.energy_drift,
            "A": as_list(s.A), "B": as_list(s.B)}
        if model.massive:
            out.update(massive_json(model, s))
        echo_json("map", out)
    elif model.massive:
        echo(f"{model.name} stride: {' -> '.join(s.sequence)} ({s.label}), stride time {s.stride_time:.6f} s")
        echo("  next apex: " + ", ".join(f"{n} = {v:.10g}" for n, v in zip(model.state_names, s.next)))
        echo("  touchdown angle [deg]: " + degree_list(s.touchdown.tolist()))
        echo("  flows [J]: " + ", ".join(f"{n} {v:.6f}" for n, v in s.flows.items()))
        echo(f"  energy: start {s.energy_start:.6f} J, next {s.energy_end:.6f} J, balance residual "
             f"{s.energy_residual:.2e} J")
    else:
        echo(f"{model.name} stride: {' -> '.join(s.sequence)} ({s.label}), stride time {s.stride_time:.6f} s")
        where = f"state at {model.gait.section.event}" if model.general else "apex"
        echo(f"  next {where}: " + ", ".join(f"{n} = {v:.10g}" for n, v in zip(model.state_names, s.next)))
        echo("  lift-off [deg]: " + degree_list(liftoff_angles(model, s)))
        echo(f"  energy: start {s.energy_start:.6f} J, next {s.energy_end:.6f} J, drift {s.energy_drift:.2e}")
    return 0
