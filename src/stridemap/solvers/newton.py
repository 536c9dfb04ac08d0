"""Gauss-Newton iteration with exact Jacobians, minimum-norm steps and damping.

Solves r(z) = 0 for residuals that may outnumber the unknowns (a consistent
overdetermined system, e.g. the symmetric scheme of Eqs. 4.1-4.4) or whose
Jacobian is singular (fixed points of a conservative map come in families, so
I − ∂P/∂x is singular, Section 4.3). Each step is the minimum-norm
least-squares solution of J Δz = −r (Eq. 3.23 with a truncated-SVD
pseudo-inverse), so the iteration converges quadratically to the solution
nearest the starting point instead of drifting along the family. A step that
leaves the admissible region (a :class:`~stridemap.errors.StrideError` or
``ValueError`` from the map) or increases the residual is halved.

Example
-------
>>> import numpy as np
>>> from stridemap.solvers.newton import gauss_newton
>>> f = lambda z: (np.array([z[0] ** 2 - 2.0, z[0] ** 2 - 2.0]), np.array([[2 * z[0]], [2 * z[0]]]), None)
>>> round(float(gauss_newton(f, [1.0]).z[0]), 12)
1.414213562373
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.linalg.lapack import dgesdd as _gesdd

from ..errors import NoConvergenceError, StrideError

__all__ = ["gauss_newton", "NewtonResult", "min_norm_step", "stall_advice", "FLOOR_PER_TOL", "NEAR_FLOOR"]

#: The accuracy floor of a residual, per unit of ``tol`` when the caller does not give it: the
#: callers set ``tol`` at the integrator tolerance, and a return map's residual floor is about 1e2
#: times that.
FLOOR_PER_TOL = 1e2
#: A residual that stalls within this factor of the accuracy floor is reported as the floor.
NEAR_FLOOR = 10.0


def stall_advice(residual: float, tol: float, floor: float | None = None) -> str:
    """What to do about a Newton iteration that stopped at ``residual`` > ``tol``.

    Near the accuracy floor (``residual`` ≤ :data:`NEAR_FLOOR` × ``floor``; ``floor`` defaults to
    :data:`FLOOR_PER_TOL` × ``tol``) the integration cannot resolve the residual any better: loosen
    ``tol`` or tighten the integrator. Far above it the iteration is stuck away from any solution:
    there is likely none near the guess.

    >>> stall_advice(3e-11, 1e-12)
    'this is the integration accuracy floor (about 1e-10): loosen tol or tighten the ReturnMap tolerance'
    >>> stall_advice(2.6e-2, 1e-12)     # doctest: +ELLIPSIS
    'this is far above the integration accuracy floor (about 1e-10): likely no solution near the guess; try...'
    """
    floor = FLOOR_PER_TOL * tol if floor is None else float(floor)
    if residual <= NEAR_FLOOR * floor:
        return (f"this is the integration accuracy floor (about {floor:.2g}): loosen tol or tighten the "
                f"ReturnMap tolerance")
    return (f"this is far above the integration accuracy floor (about {floor:.2g}): likely no solution near the "
            f"guess; try another guess, a scan of the energy level for every fixed point (solve --scan), or another "
            f"branch of the family")


def min_norm_step(J, r, rcond: float = 1e-9):
    """Δz = −J⁺ r with singular values below ``rcond · σ_max`` truncated.

    The SVD is LAPACK's ``dgesdd`` (what ``numpy.linalg.svd`` calls), through
    ``scipy.linalg.lapack`` for the small matrices of a Newton step (a third of numpy's call
    overhead); a failed decomposition falls back to numpy, which raises ``LinAlgError``.
    """
    if not (type(J) is np.ndarray and J.ndim == 2 and J.dtype == _FLOAT):
        J = np.atleast_2d(np.asarray(J, float))
    if not np.isfinite(J).all():   # (LAPACK's dgesdd may never return on an inf entry)
        bad = np.argwhere(~np.isfinite(J))[0]
        raise ValueError(f"the Jacobian of the Newton step must be finite, got {J[tuple(bad)]} at entry "
                         f"{tuple(int(i) for i in bad)} (an overflow in the residual function?)")
    U, s, Vt, info = _gesdd(J, full_matrices=0)
    if info != 0:
        U, s, Vt = np.linalg.svd(J, full_matrices=False)
    sl = s.tolist()
    # the singular values come in decreasing order: all are kept if the smallest is
    if sl and sl[-1] > rcond * sl[0]:
        return -(Vt.T @ ((U.T @ r) / s))
    keep = s > rcond * (sl[0] if sl else 0.0)
    return -(Vt[keep].T @ ((U[:, keep].T @ r) / s[keep]))


_FLOAT = np.dtype(float)


def _max_abs(r) -> float:
    """max |r_i| of a float array, as ``float(np.abs(r).max())`` (NaN if any entry is NaN)."""
    if type(r) is np.ndarray and r.ndim == 1 and r.dtype == _FLOAT and r.size:
        rl = r.tolist()
        if math.isfinite(sum(rl)):   # (no inf or NaN entry)
            return max(map(abs, rl))
    return float(np.abs(r).max())


@dataclass
class NewtonResult:
    z: np.ndarray
    residual: float
    iterations: int
    history: list = field(default_factory=list)
    data: object = None
    evaluations: int = 0


def gauss_newton(fun, z0, *, tol=1e-12, maxiter=30, rcond=1e-9, max_halvings=12, scale=None, floor=None):
    """Solve ``fun(z) -> (r, J, data)`` = 0 from ``z0``.

    ``tol`` bounds the max-norm of the residual. ``scale`` (optional) divides the
    unknowns before the least-squares step, making the minimum-norm choice
    unit-aware. ``floor`` is the residual the evaluation of ``fun`` can reach (its accuracy
    floor: for a return map about 1e2 × the integrator tolerance; default
    :data:`FLOOR_PER_TOL` × ``tol``, the callers' ``tol`` being set at the integrator tolerance).
    Returns a :class:`NewtonResult`; raises :class:`~stridemap.errors.NoConvergenceError` with
    the residual history, whose message (:func:`stall_advice`) blames the accuracy floor only
    when the residual stalled near it.
    """
    if not (isinstance(tol, (int, float)) and not isinstance(tol, bool) and 0 < tol < 1):
        raise ValueError(f"tol must be a residual bound in (0, 1), got {tol!r}")
    if not (isinstance(maxiter, int) and not isinstance(maxiter, bool) and maxiter >= 1):
        raise ValueError(f"maxiter must be a positive integer, got {maxiter!r}")
    z = np.asarray(z0, dtype=float).copy()
    if not np.all(np.isfinite(z)):
        raise ValueError(f"the initial guess must be finite, got {z}")
    scale = None if scale is None else np.asarray(scale, float)   # None: 1 (no multiplications)
    evals = 0
    try:
        r, J, data = fun(z)
        evals += 1
    except (StrideError, ValueError) as exc:
        raise NoConvergenceError(f"the initial guess is not admissible: {exc}", 0, [], z) from exc
    res = _max_abs(r)
    hist = [res]
    for it in range(1, maxiter + 1):
        if res <= tol:
            return NewtonResult(z, res, it - 1, hist, data, evals)
        dz = min_norm_step(J, r, rcond) if scale is None else min_norm_step(J * scale, r, rcond) * scale
        lam, last_exc, admissible = 1.0, None, False
        for _ in range(max_halvings + 1):
            zt = z + lam * dz
            try:
                rt, Jt, dt = fun(zt)
                evals += 1
            except (StrideError, ValueError) as exc:
                last_exc = exc
                lam *= 0.5
                continue
            admissible = True
            rest = _max_abs(rt)
            if rest < res or rest <= tol:
                break
            lam *= 0.5
        else:
            if not admissible:
                raise NoConvergenceError(f"every damped step left the admissible region: {last_exc}",
                                         it, hist, z)
            raise NoConvergenceError(f"the residual stalled at {res:.3g} > tol {tol:g}: no damped step "
                                     f"reduces it; {stall_advice(res, tol, floor)}", it, hist, z)
        z, r, J, data, res = zt, rt, Jt, dt, rest
        hist.append(res)
    if res <= tol:
        return NewtonResult(z, res, maxiter, hist, data, evals)
    raise NoConvergenceError(f"residual {res:.3g} > tol {tol:g} after {maxiter} iterations; "
                             f"{stall_advice(res, tol, floor)}", maxiter, hist, z)
