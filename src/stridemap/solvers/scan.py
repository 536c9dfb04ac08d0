"""Every fixed point on a level: a 1-D scan of the fixed-point condition, then Newton from each bracket.

At fixed touchdown angles u the fixed points x* = P(x*, u) of a conservative map come in
one-parameter families (energy conservation makes I − A singular, Section 4.3). A pin — the
energy, E(x) = E (Eq. 4.9), or one state, x_p = v — picks isolated members: the fixed points on
that level. A level may hold several of them, or none;
:func:`~stridemap.solvers.fixedpoint.fixed_touchdown` finds the one its Newton reaches from a
guess, :func:`scan_level` looks for all of them along a line on the level:

    x(s): the scan coordinate x_c = s; the level's solved state x_v such that the pin holds
    (E(x(s)) = E: the energy is a quadratic polynomial in a velocity and linear in the height, so
    x_v is found exactly from three energy values); every other state at the guess.

On that line the scalar

    f(s) = P(x(s), u)_c − s

vanishes at every fixed point the line passes through. f is sampled at ``num`` points of
[lo, hi]; every sign change between two successive samples at which the stride completes is a
bracket (where the stride stops completing between two samples, the edge is located by bisection
and sampled too). In each bracket the root of f is found (Brent's method; a root at which the
stride reverses the solved speed, ẋ' = −ẋ, is a stride backwards and is dropped), and Newton
(:func:`~stridemap.solvers.fixedpoint.fixed_touchdown` with the pin) starts from x(root). The
converged points are kept once each (equal to 1e-8 relative), ordered by the scan coordinate.

For a two-state section (the SLIP apex (y, ẋ)) the line *is* the level, and since the map keeps
the energy, x_c' = x_c on the level is the whole fixed-point condition: the scan finds every fixed
point in [lo, hi] at which f changes sign between samples (two roots between neighbouring
samples, or a double root at a fold, are missed: raise ``num``). With more states the other
states are held at the guess along the line and Newton then solves for all of them: the scan
finds the fixed points whose Newton basin the line crosses.

Example
-------
>>> import numpy as np
>>> from stridemap import ReturnMap
>>> from stridemap.solvers.scan import scan_level
>>> P = ReturnMap("slip", compiled=False)
>>> E = P.energy([1.0, 5.0])
>>> sc = scan_level(P, [np.radians(22.0)], ("energy", E), [1.0, 5.0], num=40)
>>> [round(float(fp.state[0]), 4) for fp in sc.points]       # two fixed points on the level
[0.9403, 1.3377]
>>> [fp.stability.verdict for fp in sc.points]
['stable', 'unstable']
>>> scan_level(P, [np.radians(26.0)], ("energy", E), [1.0, 5.0], num=40).points   # none at 26 deg
()
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..core.returnmap import ReturnMap
from ..errors import NoConvergenceError, StrideError
from ..util.validation import check_int, check_real
from .fixedpoint import (FixedPoint, check_energy_balance, check_guess, check_pin, default_guess, fixed_touchdown,
                         state_slot)

__all__ = ["LevelScan", "scan_level", "level_line", "SCAN_POINTS", "EDGE_BISECTIONS"]

#: Default number of samples of a scan.
SCAN_POINTS = 80
#: Bisections that locate the edge of the region where the stride completes, between two samples.
EDGE_BISECTIONS = 24


@dataclass(frozen=True)
class LevelScan:
    """What :func:`scan_level` found.

    points: the distinct fixed points (:class:`~stridemap.solvers.fixedpoint.FixedPoint`), ordered
    by the scan coordinate; coordinate: the state scanned; solved: the state solved from the pin
    (None for a state pin); bounds: (lo, hi); samples, values: s and f(s) (NaN where the stride
    failed or the level has no state); brackets: the (s_a, s_b) pairs where f changes sign;
    failed: brackets whose Newton did not converge; backward: brackets dropped because the stride
    there runs backwards (ẋ' = −ẋ: x_c' = x_c without a fixed point); evaluations: return-map
    evaluations in all.
    """

    pin: tuple
    coordinate: str
    solved: str | None
    bounds: tuple
    samples: np.ndarray
    values: np.ndarray
    brackets: tuple
    points: tuple
    failed: int
    evaluations: int
    backward: int = 0

    def describe(self) -> str:
        """One line: the level, the line, what was found (for messages)."""
        name, v = self.pin
        level = f"{name} = {v:.6g}" + (" J" if name == "energy" else "")
        return (f"on the level {level}, {self.coordinate} in [{self.bounds[0]:.4g}, {self.bounds[1]:.4g}] "
                f"({self.samples.size} samples): {len(self.brackets)} sign change(s) of "
                f"{self.coordinate}' - {self.coordinate}, {len(self.points)} fixed point(s)"
                + "".join(f"; {n} {why}" for n, why in ((self.backward, "dropped: the stride there runs backwards, "
                                                          "its speed reversed (xdot' = -xdot), not a fixed point"),
                                                         (self.failed, "where Newton did not converge")) if n))


def level_line(P: ReturnMap, pin, guess, coordinate: str | None = None):
    """The line x(s) of a scan (module docstring) as ``(coordinate, solved, x_of, hi)``.

    ``x_of(s)``: the state on the level with the scan coordinate s (None if the level has no state
    there, e.g. a negative kinetic energy); ``solved``: the state set from an energy pin (the
    forward speed ẋ, positive root; the height y if ẋ is the coordinate), None for a state pin;
    ``hi``: for an energy pin along the height, the height at which the solved speed vanishes (the
    top of the level), else None. Default coordinate: the height y (the forward speed ẋ if y is
    pinned).
    """
    m = P.model
    names = tuple(m.state_names)
    iy, ix = state_slot(m, 1), state_slot(m, m.nq)
    pin = check_pin(P, pin)
    x0 = check_guess("guess", guess, names)
    if coordinate is None:
        k = iy if pin[0] != names[iy] else ix
        if k is None:
            raise ValueError(f"{m.name}: give the scan coordinate (a state of {', '.join(names)})")
        coordinate = names[k]
    if coordinate not in names:
        raise ValueError(f"scan coordinate must be a state of {m.name} ({', '.join(names)}), got {coordinate!r}")
    c = names.index(coordinate)
    if pin[0] == coordinate:
        raise ValueError(f"the scan coordinate {coordinate} is the pinned state: scan another one")
    if pin[0] != "energy":
        p = names.index(pin[0])

        def x_of(s):
            x = x0.copy()
            x[c], x[p] = s, pin[1]
            return x
        return coordinate, None, x_of, None
    v = ix if c != ix else iy
    if v is None:
        raise ValueError(f"{m.name}: an energy pin needs the forward speed and the height in the state "
                         f"({', '.join(names)}) to solve the level")
    E = pin[1]

    def coeffs(x):
        # E(x with x_v = t) = a t² + b t + e, exact: the energy is quadratic in a velocity, linear in y
        e0, ep, em = (P.energy(_with(x, v, t)) for t in (0.0, 1.0, -1.0))
        return 0.5 * (ep + em) - e0, 0.5 * (ep - em), e0

    def x_of(s):
        x = x0.copy()
        x[c] = s
        a, b, e = coeffs(x)
        if abs(a) < 1e-300:             # linear (the height): b t + e = E
            t = (E - e) / b if b != 0 else math.nan
        else:
            disc = b * b - 4 * a * (e - E)
            if disc < 0:
                return None
            t = (-b + math.sqrt(disc)) / (2 * a)       # the larger root: forward speed > 0
        if not math.isfinite(t) or (v == ix and t <= 0):
            return None
        x[v] = t
        return x

    hi = None
    if c == iy:       # the top of the level: the height where the speed is 0, E = E(y_top, 0, ...)
        x = _with(x0, v, 0.0)
        e1, e2 = P.energy(_with(x, c, 1.0)), P.energy(_with(x, c, 2.0))
        slope = e2 - e1
        if slope > 0:
            hi = 1.0 + (E - e1) / slope
    return coordinate, names[v], x_of, hi


class _Undefined(Exception):
    """f is undefined at a point inside a bracket (the stride failed there)."""


def _reversed(P, x, u, k) -> bool:
    """Whether the stride from x reverses the sign of state k (the speed solved from the energy)."""
    try:
        return bool(np.sign(P.evaluate(x, u, jacobian=False).next[k]) * np.sign(x[k]) < 0)
    except (StrideError, ValueError):
        return False


def _with(x, k, value):
    y = np.array(x, float)
    y[k] = value
    return y


def scan_level(P: ReturnMap, touchdown, pin, guess=None, *, coordinate: str | None = None, bounds=None,
               num: int = SCAN_POINTS, tol=None, maxiter: int = 40) -> LevelScan:
    """Every fixed point found on the level ``pin`` at touchdown angles u by a scan (module docstring).

    Parameters
    ----------
    P: the return map (conservative: a damped map without torques has no fixed point, ValueError).
    touchdown: the touchdown angles u [rad].
    pin: ``("energy", E)`` [J] or ``(state, value)``: the level (one of the model's ``pins``).
    guess: the state whose other entries the line keeps (default: the template's guess or example,
        :func:`~stridemap.solvers.fixedpoint.default_guess`).
    coordinate: the state scanned (default the height y; the forward speed if y is pinned).
    bounds: (lo, hi) of the coordinate; default along the height: (0.05, 1 − 1e-9) × the top of an
        energy level (where the speed vanishes), else (0.2, 2) × the guess's value.
    num: the samples of f (≥ 2); tol, maxiter: of each Newton.

    Returns
    -------
    LevelScan: ``points`` is empty when no fixed point was found; the caller decides whether that
    is a :class:`~stridemap.solvers.fixedpoint.NoFixedPointError`.
    """
    check_energy_balance(P)
    u = np.atleast_1d(np.asarray(touchdown, float))
    pin = check_pin(P, pin)
    x0 = check_guess("guess", default_guess(P.model) if guess is None else guess, P.model.state_names)
    num = check_int("num", num, minimum=2)
    coordinate, solved, x_of, top = level_line(P, pin, x0, coordinate)
    c = P.model.state_names.index(coordinate)
    if bounds is None:
        if top is not None:
            lo, hi = 0.05 * top, top * (1 - 1e-9)
        else:
            ref = abs(float(x0[c]))
            if ref == 0:
                raise ValueError(f"give the scan bounds of {coordinate} (the guess has {coordinate} = 0)")
            lo, hi = 0.2 * ref, 2.0 * ref
    else:
        lo, hi = (check_real("scan bound", b, what="") for b in bounds)
    if not lo < hi:
        raise ValueError(f"scan bounds must have lo < hi, got ({lo!r}, {hi!r})")
    evals = 0

    def f_of(sk):
        nonlocal evals
        x = x_of(sk)
        if x is None:
            return math.nan
        evals += 1
        try:
            return float(P.evaluate(x, u, jacobian=False).next[c] - sk)
        except (StrideError, ValueError):     # the stride fails, or x is no admissible section state
            return math.nan

    s = list(np.linspace(lo, hi, num))
    f = [f_of(sk) for sk in s]
    # where the stride stops completing between two samples (e.g. the toe-stub height l0 cos γ), the
    # edge of the region is located by bisection and sampled too: a root close to it is bracketed
    for k in range(num - 2, -1, -1):
        if np.isfinite(f[k]) != np.isfinite(f[k + 1]):
            a, b = (s[k], s[k + 1]) if np.isfinite(f[k]) else (s[k + 1], s[k])     # a: defined
            fa = f[k] if np.isfinite(f[k]) else f[k + 1]
            for _ in range(EDGE_BISECTIONS):
                mid = 0.5 * (a + b)
                fm = f_of(mid)
                if np.isfinite(fm):
                    a, fa = mid, fm
                else:
                    b = mid
            s.insert(k + 1, a)
            f.insert(k + 1, fa)
    s, f = np.array(s), np.array(f)     # NaN: the stride failed, or the level has no admissible state there
    brackets = tuple((float(s[k]), float(s[k + 1])) for k in range(s.size - 1)
                     if np.isfinite(f[k]) and np.isfinite(f[k + 1]) and np.sign(f[k]) * np.sign(f[k + 1]) < 0)
    points, failed, backward = [], 0, 0
    for a, b in brackets:
        k = int(np.searchsorted(s, a))
        fa, fb = f[k], f[k + 1]
        root = a - fa * (b - a) / (fb - fa)
        try:     # the root of f in the bracket (exact for a two-state section), then Newton on all states
            from scipy.optimize import brentq

            def g(z):
                v = f_of(z)
                if not math.isfinite(v):
                    raise _Undefined
                return v
            root = brentq(g, a, b, xtol=1e-13 * max(1.0, abs(b)), rtol=4 * np.finfo(float).eps, maxiter=100)
        except (_Undefined, RuntimeError):
            pass        # f undefined inside the bracket, or Brent did not converge: the secant point
        start = x_of(root)
        if start is None:
            start = x_of(a)
        if solved is not None and _reversed(P, start, u, P.model.state_names.index(solved)):
            backward += 1   # x_c' = x_c with the forward speed reversed: a stride back, no fixed point
            continue
        try:
            fp = fixed_touchdown(P, u, start, pin=pin, tol=tol, maxiter=maxiter)
        except (NoConvergenceError, StrideError, ValueError):
            failed += 1
            continue
        evals += fp.evaluations
        if not any(np.abs(fp.state - q.state).max() <= 1e-8 * max(1.0, np.abs(q.state).max()) for q in points):
            points.append(fp)
    points.sort(key=lambda fp: fp.state[c])
    return LevelScan(pin=pin, coordinate=coordinate, solved=solved, bounds=(float(lo), float(hi)), samples=s,
                     values=f, brackets=brackets, points=tuple(points), failed=failed, evaluations=evals,
                     backward=backward)
