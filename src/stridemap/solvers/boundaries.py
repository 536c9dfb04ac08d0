"""Exact stability boundaries along a symmetric family (Sections 4.2-4.3).

Along a family w(s) = (θ, γ_b^td, γ_f^td, θ̇)(s) of symmetric fixed points
(:func:`stridemap.solvers.continuation.symmetric_family`), the spectral radius ρ(s) of the map
restricted to the energy level (Eq. 4.10: the eigenvalues of A without the energy one, Eq. 4.11) crosses 1 where the passive bound gains or loses
stability. Between two consecutive family points with ρ − 1 of opposite signs the
crossing is located by Brent's method on f(τ) = ρ(w(τ)) − 1, where w(τ) is the exact fixed
point on the chord's normal plane: Gauss-Newton on Eqs. (4.3)-(4.4) plus
dᵀ(w − (w_a + τ d)) = 0, d = w_b − w_a (the pseudo-arclength corrector, so a fold of θ̇
between the points does not matter). Every ρ is computed from the exact A of the map
(no difference quotients); the bracket is narrowed until θ̇ is known to 1e-10 rad/s.

The crossing is classified by the critical eigenvalue λ (the largest |λ| other than the
energy eigenvalue) at the root: a real λ through +1 is a ``fold``, through −1 a
``flip`` (period doubling), a complex pair a ``neimark_sacker`` (torus) crossing.

Example
-------
>>> import numpy as np
>>> from stridemap import ReturnMap
>>> from stridemap.solvers.continuation import symmetric_family
>>> P = ReturnMap("scout2")
>>> fam = symmetric_family(P, 0.35, 3.5, thetadot_max=np.radians(300))
>>> [(c.kind, round(float(np.degrees(c.thetadot)), 3)) for c in stability_crossings(P, fam)]
[('fold', 114.312), ('neimark_sacker', 282.064)]
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from .continuation import Family, family_residual
from ..errors import NoConvergenceError, StrideError
from .fixedpoint import finish_fixed_point, symmetric_layout
from .newton import gauss_newton
from ..core.returnmap import ReturnMap

__all__ = ["Crossing", "stability_crossings", "classify", "critical", "radius", "THETADOT_TOL"]

#: Accuracy of a located crossing in pitch rate [rad/s].
THETADOT_TOL = 1e-10
#: |Im λ| above this (relative to |λ|) makes the critical eigenvalue a complex pair.
COMPLEX_TOL = 1e-7


@dataclass(frozen=True)
class Crossing:
    """A crossing of ρ through 1 between family points ``index − 1`` and ``index``.

    thetadot [rad/s] (to :data:`THETADOT_TOL`); kind: fold | flip | neimark_sacker (or ""
    when ``error`` says why it could not be located); eigenvalue: the critical λ at the root;
    state (the model's apex state, e.g. (y, θ, ẋ, θ̇)) and touchdown (rad) of the fixed point there; spectral_radius there
    (≈ 1); direction: +1 if the family becomes unstable with increasing index, −1 if stable.
    """

    index: int
    thetadot: float
    kind: str
    eigenvalue: complex
    state: np.ndarray
    touchdown: np.ndarray
    spectral_radius: float
    direction: int
    error: str = ""


def critical(report) -> np.ndarray:
    """The eigenvalues that decide stability: those of the map on the energy level (Eq. 4.10)
    when the energy eigenvalue was identified, else those of A without it.

    On the energy level the unit eigenvalue is removed exactly, so a real eigenvalue near +1
    is not entangled with it (in A the pair near 1 is ill-conditioned, errors ~ sqrt(eps))."""
    if report.unit_index is not None and len(report.eigenvalues_energy_level):
        return np.asarray(report.eigenvalues_energy_level, complex)
    return np.asarray(report.eigenvalues, complex)


def radius(report) -> float:
    """Spectral radius of :func:`critical` (equals ``report.spectral_radius`` at a fixed point)."""
    return float(np.max(np.abs(critical(report))))


def classify(report) -> tuple[str, complex]:
    """(kind, λ) of the critical eigenvalue of a :class:`~stridemap.solvers.stability.StabilityReport`."""
    w = critical(report)
    lam = complex(w[int(np.argmax(np.abs(w)))])
    if abs(lam.imag) > COMPLEX_TOL * max(abs(lam), 1.0):
        return "neimark_sacker", lam
    return ("fold" if lam.real > 0 else "flip"), lam


def stability_crossings(P: ReturnMap, fam: Family, *, tol: float = THETADOT_TOL) -> list[Crossing]:
    """Every crossing of ρ through 1 between consecutive points of ``fam``, located and classified."""
    y, xdot = fam.y, fam.xdot
    lay = symmetric_layout(P.model)
    out = []
    pts = fam.points
    for i in range(1, len(pts)):
        ra, rb = radius(pts[i - 1].stability) - 1.0, radius(pts[i].stability) - 1.0
        if not (np.sign(ra) * np.sign(rb) < 0):
            continue
        wa, wb = (lay.family_point(p.state, p.touchdown) for p in (pts[i - 1], pts[i]))
        d = wb - wa
        last = {}

        def solve(tau):
            wp = wa + tau * d
            z0 = last.get("z", wp)

            def fun(z):
                r, Jz, s = family_residual(P, y, xdot, z)
                return np.append(r, np.dot(d, z - wp)), np.vstack([Jz, d]), s

            res = gauss_newton(fun, z0 if np.linalg.norm(z0 - wp) < np.linalg.norm(d) else wp,
                               tol=1e-11 * max(1.0, abs(xdot), abs(wp[3])), maxiter=12)
            last["z"] = res.z
            x = lay.state(y, res.z[0], xdot, res.z[3])
            fp = finish_fixed_point(P, "symmetric", res, x, res.z[1:3], res.data)
            return fp

        def f(tau):
            return radius(solve(tau).stability) - 1.0

        direction = 1 if rb > 0 else -1
        try:
            # θ̇ moves by at most |d|∞ per unit τ: this xtol pins θ̇ to ``tol``
            tau = brentq(f, 0.0, 1.0, xtol=tol / max(1.0, float(np.max(np.abs(d)))), rtol=4 * np.finfo(float).eps,
                         maxiter=200)
            fp = solve(tau)
        except (NoConvergenceError, StrideError, ValueError) as exc:
            mid = 0.5 * (wa + wb)
            out.append(Crossing(i, float(mid[3]), "", complex(np.nan, np.nan), np.full(4, np.nan),
                                np.full(2, np.nan), float("nan"), direction, f"{type(exc).__name__}: {exc}"))
            continue
        kind, lam = classify(fp.stability)
        out.append(Crossing(i, float(fp.state[3]), kind, lam, fp.state, fp.touchdown,
                            radius(fp.stability), direction))
    return out
