"""Deadbeat stride-to-stride control: the input that reaches a target apex in one stride.

u_n = argmin_u ‖W^{1/2} (P(x_n, u) − x_target)‖² (:func:`deadbeat_input`), by Gauss-Newton
with the exact B = ∂P/∂u (Eq. 4.8): each step solves W^{1/2} B Δu = −W^{1/2} (P(x_n, u) − x_target)
in the least-squares sense, clipped to the input limits and halved while the residual does not
decrease. It reaches the target in one stride when it is reachable, else the nearest reachable
state in the weighted least-squares sense; a stride that fails at the starting input is retried
with all inputs opened or closed together by :data:`START_OFFSETS`.

* :class:`DeadbeatController`: the target is the fixed point x*, every stride.
* :class:`TerrainDeadbeatController`: told the ground heights h of the coming stride, it aims at
  x* moved onto the terrain level and put on the robot's own energy level (the massless-leg
  template conserves energy and no touchdown angle changes it, Eq. 4.11), and solves over that
  ground.

Example
-------
>>> import numpy as np
>>> from stridemap import ReturnMap
>>> P = ReturnMap("slip", compiled=False)
>>> target = P([1.0, 7.0], np.deg2rad([27.0]))
>>> r = deadbeat_input(P, [1.0, 7.0], target, guess=np.deg2rad([26.0]))
>>> round(float(np.degrees(r.input[0])), 6), r.reached
(27.0, True)
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..core.returnmap import ReturnMap, Stride
from ..errors import NoConvergenceError, StrideError
from .energy import project_to_energy_level
from .limits import InputLimits
from .linear import check_weight_matrix
from .protocol import HALF_PI, as_state, as_touchdown

__all__ = ["DeadbeatResult", "deadbeat_input", "DeadbeatController", "TerrainDeadbeatController",
           "UnreachableTargetError", "START_OFFSETS"]


class UnreachableTargetError(NoConvergenceError):
    """The deadbeat target cannot be reached in one stride (the weighted residual stays above tol)."""


@dataclass(frozen=True)
class DeadbeatResult:
    """One deadbeat solve: input u [rad], the stride it gives (next = P(x, u)), the weighted
    residual ‖W^{1/2}(P(x,u) − target)‖∞, reached (residual ≤ tol), iterations, evaluations."""

    input: np.ndarray
    stride: Stride
    residual: float
    reached: bool
    iterations: int
    evaluations: int


def _weights(P, weights, target):
    """W^{1/2} of the deadbeat residual (see :func:`deadbeat_input`)."""
    if weights is None:
        return np.diag(1.0 / np.maximum(np.abs(target), 0.1))
    w = np.asarray(weights, float)
    if w.ndim == 1:
        if w.size != P.nx or not np.isfinite(w).all() or (w < 0).any() or not w.any():
            raise ValueError(f"weights must be {P.nx} non-negative numbers (not all zero), got {weights}")
        return np.diag(np.sqrt(w))
    W = check_weight_matrix("weights", w, P.nx, psd=True)
    vals, vecs = np.linalg.eigh(W)
    return (vecs * np.sqrt(np.clip(vals, 0, None))).T


def deadbeat_input(P: ReturnMap, x, target, *, weights=None, guess=None, limits: InputLimits | None = None,
                   tol: float = 1e-10, maxiter: int = 20, exact: bool = False, ground=None) -> DeadbeatResult:
    """u minimising ‖W^{1/2}(P(x, u) − target)‖² (Gauss-Newton with the exact B = ∂P/∂u).

    ``weights``: n non-negative numbers (W diagonal) or an n × n PSD matrix; default
    W = diag(1/max(|target_i|, 0.1)²). ``guess``: the starting input, e.g. u* of the fixed point
    (default: the middle of the limits' box, made admissible). Steps are clipped to ``limits``; a trial stride that
    fails (:class:`~stridemap.errors.StrideError`) or does not decrease the residual is halved.
    ``exact``: raise :class:`UnreachableTargetError` when the weighted residual stays above
    ``tol`` (the target is not reachable in one stride from x). ``ground``: the ground height under
    each leg's touchdown of this stride [m] (None: flat): the stride, its B and the toe clearance
    are then those over that ground (a controller that knows the terrain ahead).

    Example
    -------
    >>> import numpy as np
    >>> from stridemap import ReturnMap
    >>> P = ReturnMap("scout2", compiled=False)
    >>> x = np.array([0.33, 0.0, 1.4, 2.5])
    >>> target = P(x, np.deg2rad([17.0, 13.0]))        # reachable by construction
    >>> r = deadbeat_input(P, x, target, guess=np.deg2rad([16, 12]), exact=True)
    >>> np.round(np.degrees(r.input), 8).tolist(), r.reached
    ([17.0, 13.0], True)
    """
    x = as_state(P, x, "apex state")
    target = as_state(P, target, "target")
    limits = limits or InputLimits()
    if not (isinstance(tol, (int, float)) and 0 < tol < 1):
        raise ValueError(f"tol must be in (0, 1), got {tol!r}")
    if not (isinstance(maxiter, int) and maxiter >= 1):
        raise ValueError(f"maxiter must be a positive integer, got {maxiter!r}")
    Wh = _weights(P, weights, target)
    lo, hi = limits.bounds(P.nu)
    u = as_touchdown(P, guess if guess is not None else 0.5 * (lo + hi), "guess")
    s, u, evals = _admissible_start(P, x, limits.admissible(P, x, u, ground), limits, lo, hi, ground)
    r = Wh @ (s.next - target)
    cost = float(r @ r)
    it = 0
    for it in range(1, maxiter + 1):
        if np.max(np.abs(r)) <= tol:
            it -= 1
            break
        J = Wh @ s.B
        du = np.linalg.lstsq(J, -r, rcond=1e-10)[0]
        lam, accepted = 1.0, False
        for _ in range(20):
            ut = np.clip(u + lam * du, lo, hi)
            try:
                st = P.evaluate(x, ut, jacobian=True, ground=ground)
                evals += 1
            except (StrideError, ValueError):
                lam *= 0.5
                continue
            rt = Wh @ (st.next - target)
            ct = float(rt @ rt)
            if ct < cost:
                accepted = True
                break
            lam *= 0.5
        if not accepted:
            break
        step = np.max(np.abs(ut - u))
        u, s, r, cost_prev, cost = ut, st, rt, cost, ct
        if step <= 1e-13 * max(1.0, np.abs(u).max()) or cost_prev - cost <= 1e-15 * max(cost_prev, 1e-300):
            break
    res = float(np.max(np.abs(r)))
    out = DeadbeatResult(input=u, stride=s, residual=res, reached=res <= tol, iterations=it, evaluations=evals)
    if exact and not out.reached:
        raise UnreachableTargetError(
            f"the target {target} is not reachable in one stride from {x}: the nearest reachable state "
            f"{s.next} leaves a weighted residual {res:.3g} > tol {tol:g} (try weights on fewer states, "
            f"or a target on the same energy level)", it, [res], u)
    return out


#: Offsets [rad] tried, in this order, on every input together when the starting input fails.
START_OFFSETS = tuple(math.radians(d) for d in (2, -2, 4, -4, 6, -6, 8, -8, 12, -12, 16, 20, 25, 30))


def _admissible_start(P, x, u, limits, lo, hi, ground=None):
    """The first admissible stride from u, u + δ·1 (δ in START_OFFSETS, limits applied).

    A stride that fails from the start leaves Gauss-Newton no Jacobian; opening or closing
    all legs together is the one-parameter search a leg-placement controller can afford.
    Raises the first start's StrideError when none works."""
    first, evals = None, 0
    for d in (0.0,) + START_OFFSETS:
        ut = limits.admissible(P, x, np.clip(u + d, lo, hi), ground) if d else u
        try:
            s = P.evaluate(x, ut, jacobian=True, ground=ground)
            return s, ut, evals + 1
        except ValueError as exc:
            if d == 0.0 and "touchdown angle" in str(exc):
                raise ValueError(f"deadbeat: the starting input is not admissible: {exc}") from None
            first = first or exc
        except StrideError as exc:
            first = first or exc
        evals += 1
    raise first


@dataclass(frozen=True)
class DeadbeatController:
    """u_n = the deadbeat input towards ``state_ref`` from x_n (see :func:`deadbeat_input`),
    started from ``input_ref``; reaches x* in one stride where reachable, else the nearest
    reachable state in the weighted least-squares sense.

    Example
    -------
    >>> import numpy as np
    >>> c = DeadbeatController(np.array([0.33, 0.0, 1.41, 2.5]), np.deg2rad([16.0, 12.0]))
    >>> c.weights is None
    True
    """

    state_ref: np.ndarray
    input_ref: np.ndarray
    weights: np.ndarray | None = None
    limits: InputLimits = field(default_factory=InputLimits)
    tol: float = 1e-10
    maxiter: int = 6

    def __post_init__(self):
        x = np.asarray(self.state_ref, float).reshape(-1)
        u = np.asarray(self.input_ref, float).reshape(-1)
        if not np.isfinite(x).all():
            raise ValueError(f"state_ref must be finite, got {self.state_ref}")
        if not (np.isfinite(u).all() and (np.abs(u) < HALF_PI).all()):
            raise ValueError(f"input_ref must be finite angles in (-90°, 90°) [rad], got {self.input_ref}")
        object.__setattr__(self, "state_ref", x)
        object.__setattr__(self, "input_ref", u)
        if self.weights is not None:
            object.__setattr__(self, "weights", np.asarray(self.weights, float))
        if not isinstance(self.limits, InputLimits):
            raise ValueError("limits must be an InputLimits")

    def solve(self, P: ReturnMap, x) -> DeadbeatResult:
        """The deadbeat solve from apex x towards ``state_ref`` (:func:`deadbeat_input`)."""
        return deadbeat_input(P, x, self.state_ref, weights=self.weights, guess=self.input_ref,
                              limits=self.limits, tol=self.tol, maxiter=self.maxiter)

    def input(self, P: ReturnMap, x) -> np.ndarray:
        """u_n: the input of :meth:`solve`."""
        return self.solve(P, x).input


@dataclass(frozen=True)
class TerrainDeadbeatController(DeadbeatController):
    """The deadbeat controller with a terrain preview: it is told the ground heights h of the
    coming stride (one per leg, [m]) and chooses u over that ground.

    Target: the fixed point moved onto the terrain level ℓ = mean(h) — apex height y* + ℓ, the
    other states at x* — and then put on the robot's own energy level E(x_n) by solving the
    forward speed (:func:`~stridemap.control.energy.project_to_energy_level`): the massless-leg
    template conserves energy and no touchdown angle can change it (Eq. 4.11), so after a step down of |Δ| the excess
    m g |Δ| goes into speed, after a step up it is taken from speed. Where no such state exists
    (a step up higher than the kinetic energy allows), the target is x* + ℓ e_y unprojected
    (the nearest reachable state in the weighted least-squares sense). The solve is
    :func:`deadbeat_input` with ``ground=h``: the stride, B and the toe clearance over that ground.

    Example
    -------
    >>> import numpy as np
    >>> from stridemap import ReturnMap
    >>> P = ReturnMap("scout2", compiled=False)
    >>> c = TerrainDeadbeatController(np.array([0.33, 0.0, 1.41, 2.5]), np.deg2rad([16.0, 12.0]))
    >>> t = c.target(P, np.array([0.33, 0.0, 1.41, 2.5]), [-0.01, -0.01])
    >>> round(float(t[0]), 6), bool(t[2] > 1.41), round(P.energy(t) - P.energy([0.33, 0.0, 1.41, 2.5]), 9)
    (0.32, True, 0.0)
    """

    def target(self, P: ReturnMap, x, ground) -> np.ndarray:
        """The stride's target over ``ground`` (see the class docstring)."""
        names = P.model.state_names
        if "y" not in names:
            raise ValueError(f"the terrain target needs an apex height state 'y'; the model has {names}")
        t = self.state_ref.copy()
        t[names.index("y")] += float(np.mean(ground))
        try:
            return project_to_energy_level(P, t, P.energy(x))
        except ValueError:
            return t

    def input_on_ground(self, P: ReturnMap, x, ground) -> np.ndarray:
        """u_n over the ground heights ``ground`` of the coming stride."""
        x = as_state(P, x, "apex state")
        return deadbeat_input(P, x, self.target(P, x, ground), weights=self.weights, guess=self.input_ref,
                              limits=self.limits, tol=self.tol, maxiter=self.maxiter, ground=ground).input

