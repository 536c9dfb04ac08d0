"""Pseudo-arclength continuation of symmetric fixed-point families (Section 4.2).

At fixed apex height y and speed ẋ the symmetric fixed points (Eqs. 4.1-4.4)
form curves w(s) = (θ, γ_b^td, γ_f^td, θ̇)(s) (Fig. 4.1). Each step predicts
along the tangent (the null vector of the exact residual Jacobian, from its
SVD) and corrects with Gauss-Newton on the residuals plus the arclength
condition tᵀ(w − w_pred) = 0, so folds where θ̇ turns back are passed. The
step length adapts to the corrector's work. Changes of the event sequence
(double stance vanishing into a mid-stride flight) and of stability (an
eigenvalue crossing the unit circle: a change of the verdict ``stable`` /
``marginal`` / ``unstable`` of :mod:`stridemap.solvers.stability`) are reported as branch events.

A Ctrl-C keeps what was computed: :func:`symmetric_family` then raises
:class:`FamilyInterrupted` (a ``KeyboardInterrupt``) carrying the partial
:class:`Family`, whose points are all converged and whose ``interrupted`` is True.

Example
-------
>>> from stridemap import ReturnMap
>>> from stridemap.solvers.continuation import symmetric_family
>>> fam = symmetric_family(ReturnMap("scout2", compiled=False), 0.35, 3.0,
...                        thetadot_max=1.0, max_points=4)
>>> len(fam.points) >= 2
True
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import NoConvergenceError, is_interrupt
from .fixedpoint import (SymmetricLayout, check_apex, check_guess, finish_fixed_point, pronking_guess, symmetric,
                         symmetric_layout, symmetric_rows)
from .newton import gauss_newton
from ..core.returnmap import ReturnMap
from ..util.validation import check_int, check_real

__all__ = ["Family", "BranchEvent", "FamilyInterrupted", "symmetric_family", "family_residual"]


@dataclass(frozen=True)
class BranchEvent:
    """Something that changes between points ``index − 1`` and ``index`` of a family."""

    index: int
    kind: str  # "sequence" | "stability" | "fold"
    detail: str


@dataclass
class Family:
    """A continued family: its points (FixedPoint), the branch events, why it stopped.

    ``interrupted`` is True when a Ctrl-C stopped the continuation (see
    :class:`FamilyInterrupted`); the points are then those completed before it. ``layout``: where
    the pitch rate sits in the points' states (:func:`~stridemap.solvers.fixedpoint.symmetric_layout`
    of the family's model).
    """

    y: float
    xdot: float
    points: list = field(default_factory=list)
    events: list = field(default_factory=list)
    stop_reason: str = ""
    evaluations: int = 0
    interrupted: bool = False
    layout: SymmetricLayout | None = None

    @property
    def thetadot(self):
        """The pitch rate θ̇ of each point [rad/s]."""
        i = 3 if self.layout is None else self.layout.pitch_rate   # a Family made by hand: Eq. 3.19's order
        return np.array([p.state[i] for p in self.points])

    @property
    def touchdown(self):
        return np.array([p.touchdown for p in self.points])

    @property
    def energy_range(self):
        e = [p.energy for p in self.points]
        return (min(e), max(e)) if e else (np.nan, np.nan)


class FamilyInterrupted(KeyboardInterrupt):
    """Ctrl-C during :func:`symmetric_family`; ``family`` holds the points completed before it.

    A ``KeyboardInterrupt``, so code that does not look for it still stops. Raised for a
    Python ``KeyboardInterrupt`` and for the ``RuntimeError`` CasADi turns one into
    (:func:`stridemap.errors.is_interrupt`).
    """

    def __init__(self, family: Family):
        self.family = family
        super().__init__(f"interrupted after {len(family.points)} points of the family at "
                         f"y = {family.y} m, xdot = {family.xdot} m/s")


def family_residual(P, y, xdot, w):
    """(r, J, stride): the residual of Eqs. (4.3)-(4.4) and its Jacobian along w = (θ, γ_b, γ_f, θ̇)
    (:func:`~stridemap.solvers.fixedpoint.symmetric_residual` with the derivative with respect to the
    pitch rate θ̇ as a fourth column), at apex height y and speed ẋ."""
    th, gb, gf, thd = w
    r, rows, s = symmetric_rows(P, y, xdot, thd, (th, gb, gf))
    return r, np.array(rows), s


def _tangent(J, prev=None):
    _, _, Vt = np.linalg.svd(J)
    t = Vt[-1]
    if prev is not None:
        if np.dot(t, prev) < 0:
            t = -t
    elif t[3] < 0:
        t = -t
    return t


def symmetric_family(P: ReturnMap, y: float, xdot: float, *, thetadot_start: float = 0.05,
                     thetadot_max: float = np.radians(300.0), step: float = 0.05, step_min: float = 1e-4,
                     step_max: float = 0.3, max_points: int = 200, tol: float | None = None,
                     start=None, direction: int = 1, progress=None, on_point=None) -> Family:
    """Trace the symmetric family at (y, ẋ) as θ̇ varies, from the pronking limit or ``start``.

    ``start``: optional (θ, γ_b^td, γ_f^td, θ̇) guess of a point on another branch (e.g. an
    external branch found by a scan); ``direction`` = +1 / −1 continues towards increasing /
    decreasing θ̇ from there. Stops after ``max_points``, when θ̇ leaves [0, ``thetadot_max``]
    or when the step falls below ``step_min`` (the branch leaves the admissible region).
    ``progress``: optional callable taking the number of points so far; ``on_point``: optional
    callable taking each point (a :class:`~stridemap.solvers.fixedpoint.FixedPoint`) as soon as it is
    appended, the first one included (e.g. to stream it to a file). ``tol`` bounds the
    residuals of every point; default 1e-11 · max(1, |ẋ|, |θ̇|) (the integration floor grows
    with the state).

    Raises :class:`FamilyInterrupted` on Ctrl-C, with the points completed so far.
    """
    if not P.model.has_symmetric_scheme:
        raise ValueError(f"symmetric families need two legs on a pitching body (Eqs. 4.1-4.4); "
                         f"{P.model.name} has {P.model.nlegs} leg(s)")
    lay = symmetric_layout(P.model)
    a = check_apex(P, y=y, xdot=xdot)
    y, xdot = a["y"], a["xdot"]
    point_tol = (lambda w: tol) if tol is not None else (lambda w: 1e-11 * max(1.0, abs(xdot), abs(w)))
    thetadot_start = check_real("thetadot_start", thetadot_start, what="")
    thetadot_max = check_real("thetadot_max", thetadot_max, what="")
    if not thetadot_max > 0:
        raise ValueError(f"thetadot_max must be a positive pitch rate [rad/s], got {thetadot_max!r}")
    if isinstance(direction, bool) or direction not in (1, -1):
        raise ValueError(f"direction must be +1 or -1, got {direction!r}")
    step, step_min, step_max = (check_real(n, v, what="") for n, v in
                                (("step", step), ("step_min", step_min), ("step_max", step_max)))
    if not (0 < step_min <= step <= step_max):
        raise ValueError(f"need 0 < step_min <= step <= step_max, got {step_min}, {step}, {step_max}")
    max_points = check_int("max_points", max_points, minimum=1)
    if start is not None:
        labels = (lay.names[lay.pitch],) + P.model.input_names + (lay.names[lay.pitch_rate],)
        start = check_guess("start", start, labels)
    fam = Family(y=float(y), xdot=float(xdot), layout=lay)
    try:
        if start is None:
            fp = symmetric(P, y, xdot, thetadot_start, pronking_guess(P, y, xdot), tol=point_tol(thetadot_start))
        else:
            th0, gb0, gf0, w0 = start
            fp = symmetric(P, y, xdot, w0, (th0, gb0, gf0), tol=point_tol(w0))
        fam.evaluations += fp.evaluations
        fam.points.append(fp)
        if on_point is not None:
            on_point(fp)
        w = lay.family_point(fp.state, fp.touchdown)
        _, J, _ = family_residual(P, y, xdot, w)
        fam.evaluations += 1
        t = _tangent(J)
        if direction * t[3] < 0:
            t = -t
        h = step
        while len(fam.points) < max_points:
            wp = w + h * t
            t_now = t

            def fun(z):
                r, Jz, s = family_residual(P, y, xdot, z)
                return np.append(r, np.dot(t_now, z - wp)), np.vstack([Jz, t_now]), (s, Jz)

            try:
                res = gauss_newton(fun, wp, tol=point_tol(wp[3]), maxiter=8)
                fam.evaluations += res.evaluations
            except NoConvergenceError as exc:
                h *= 0.5
                if h < step_min:
                    fam.stop_reason = f"step below {step_min} (branch left the admissible region: {exc.reason})"
                    break
                continue
            wn = res.z
            if not (0.0 <= wn[3] <= thetadot_max):
                fam.stop_reason = f"pitch rate left [0, {np.degrees(thetadot_max):.0f}] deg/s"
                break
            s, Jn = res.data
            fpn = finish_fixed_point(P, "symmetric", res, lay.state(y, wn[0], xdot, wn[3]), wn[1:3], s)
            fam.evaluations += fpn.evaluations - res.evaluations
            tn = _tangent(Jn, t)
            prev = fam.points[-1]
            k = len(fam.points)
            if fpn.stride.label != prev.stride.label:
                fam.events.append(BranchEvent(k, "sequence", f"{prev.stride.label} -> {fpn.stride.label}"))
            if fpn.stability.verdict != prev.stability.verdict:
                fam.events.append(BranchEvent(k, "stability", f"becomes {fpn.stability.verdict}"))
            if np.sign(tn[3]) != np.sign(t[3]):
                fam.events.append(BranchEvent(k, "fold", f"pitch rate turns back at {np.degrees(wn[3]):.2f} deg/s"))
            fam.points.append(fpn)
            if on_point is not None:
                on_point(fpn)
            if progress is not None:
                progress(len(fam.points))
            w, t = wn, tn
            h = min(step_max, h * 1.5) if res.iterations <= 3 else max(step_min, h * 0.7)
        else:
            fam.stop_reason = f"max_points = {max_points} reached"
    except BaseException as exc:
        if not is_interrupt(exc) or isinstance(exc, FamilyInterrupted):
            raise
        fam.interrupted = True
        fam.stop_reason = "interrupted (Ctrl-C)"
        fam.events = [e for e in fam.events if e.index < len(fam.points)]
        raise FamilyInterrupted(fam) from None
    return fam
