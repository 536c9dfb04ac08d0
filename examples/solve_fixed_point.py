"""Fixed points of an example template, through the public API only.

Usage::

    python examples/solve_fixed_point.py              # the damped SLIP (examples/templates/damped_slip.py)
    python examples/solve_fixed_point.py --damping 50 # then 5 strides with a 50 N s/m leg damper

``damped_slip`` is registered by name once ``stridemap-examples`` is installed (``pip install -e
./examples``, part of the Makefile's set-up); the path of the template file works as well.

What it prints: the hop with no transient from a 1 m apex at 5 m/s (the neutral touchdown
angle, Section 3.3 of the thesis), the fixed point at a fixed touchdown angle of 23° on the
same energy level and its eigenvalues (one is 1: the energy is conserved, Eq. 4.10), then
what a leg damper c > 0 does to the undamped fixed point: the energy lost in each stride
(``energy_drift``) and the decaying speed.
"""
from __future__ import annotations

import argparse
import sys

import numpy as np

from stridemap import NoConvergenceError, ReturnMap, StrideError, get_model
from stridemap.solvers.fixedpoint import fixed_touchdown, neutral_angle


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--model", default="damped_slip",
                    help="a registered one-legged template or the path of its file (default: damped_slip)")
    ap.add_argument("--damping", type=float, default=25.0, help="leg damping c [N s/m] of the last part (default 25)")
    args = ap.parse_args(argv)
    model = get_model(args.model)
    P = ReturnMap(model)
    y, xdot = 1.0, 5.0

    neutral = neutral_angle(P, y, xdot)
    (gamma,) = np.rad2deg(neutral.touchdown)
    print(f"{model.name}: neutral touchdown angle at y = {y} m, xdot = {xdot} m/s: {gamma:.6f} deg "
          f"({neutral.iterations} iterations, residual {neutral.residual:.1e})")

    u = np.deg2rad([23.0])
    try:
        fp = fixed_touchdown(P, u, [y, xdot], pin=("energy", P.energy([y, xdot])))
    except NoConvergenceError as exc:
        print(f"no fixed point at 23 deg: {exc}", file=sys.stderr)
        return 1
    lam = fp.stability.eigenvalues
    print(f"fixed point at 23 deg on the same energy level: y = {fp.state[0]:.6f} m, xdot = {fp.state[1]:.6f} m/s")
    print(f"  eigenvalues: {', '.join(f'{abs(v):.6f}' for v in lam)} ({fp.stability.verdict})")

    damped = ReturnMap(model, model.params_type(**{name: args.damping for name in model.damping}))
    x = fp.state
    print(f"with leg damping {args.damping:g} N s/m from that fixed point:")
    for n in range(5):
        try:
            s = damped.evaluate(x, u, jacobian=False)
        except StrideError as exc:
            print(f"  stride {n + 1}: {type(exc).__name__}: {exc}")
            break
        print(f"  stride {n + 1}: apex y = {s.next[0]:.6f} m, xdot = {s.next[1]:.6f} m/s, "
              f"energy change {100 * s.energy_drift:.4f} %")
        x = s.next
    return 0


if __name__ == "__main__":
    sys.exit(main())
