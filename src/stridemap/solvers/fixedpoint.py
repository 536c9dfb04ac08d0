"""Fixed points of the return map: the search schemes of Sections 3.4.2 and 4.2.

Schemes
-------
``fixed_touchdown`` (Eqs. 3.19-3.24)
    Unknowns: the apex state x; touchdown angles u given. Residual P(x, u) − x
    with Jacobian A − I. Energy conservation makes I − A singular at every
    fixed point (families, Section 4.3), so steps are minimum-norm (truncated
    SVD); a ``pin`` (``energy``, ``y``, ``xdot``, ``thetadot``) adds one equation
    and picks the family member.
``symmetric`` (Eqs. 4.1-4.4, Scout II)
    Given y, ẋ and θ̇ at the apex; unknowns θ, γ_b^td, γ_f^td from
    θ' = θ, θ̇' = θ̇, γ_b^td = −γ_f^lo, γ_f^td = −γ_b^lo. The solution is then
    checked to be a fixed point of the full map (Eq. 4.5: y' = y, ẋ' = ẋ, to
    ``FULL_RESIDUAL_TOL``); otherwise :class:`~stridemap.errors.NoConvergenceError`.
``neutral`` (SLIP, Section 3.3)
    Given the apex (y, ẋ); the touchdown angle with P(x, γ) = x (symmetric stance).

Example
-------
>>> import numpy as np
>>> from stridemap import ReturnMap
>>> from stridemap.solvers.fixedpoint import neutral_angle
>>> fp = neutral_angle(ReturnMap("slip", compiled=False), y=1.0, xdot=7.0)
>>> round(float(np.degrees(fp.touchdown[0])), 2)
28.87
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from ..errors import NoConvergenceError, StrideError
from .newton import gauss_newton
from ..core.params import SlipParams
from ..core.returnmap import ReturnMap, Stride
from .stability import StabilityReport, analyse, energy_gradient
from ..util.validation import check_real, real_vector

__all__ = ["FixedPoint", "fixed_touchdown", "symmetric", "neutral_angle", "pronking_guess"]

#: Default Scout II guess (y, θ, ẋ, θ̇) of the fixed-touchdown scheme: the thesis's Fig. 3.10 guess.
DEFAULT_SCOUT2_GUESS = (0.38, 0.0, 1.4, math.radians(120.0))



@dataclass(frozen=True)
class FixedPoint:
    """A converged fixed point with its stride and stability.

    scheme: ``fixed_touchdown`` | ``symmetric`` | ``neutral``; state, touchdown, liftoff
    (SI, rad); residual: max-norm of the scheme's residual; full_residual: ‖P(x,u) − x‖∞;
    iterations, evaluations (return-map calls), history (residual per iteration);
    energy [J]; stride: the :class:`~stridemap.core.returnmap.Stride` with A and B;
    stability: :class:`~stridemap.solvers.stability.StabilityReport`.
    """

    model: str
    scheme: str
    state: np.ndarray
    touchdown: np.ndarray
    liftoff: np.ndarray
    residual: float
    full_residual: float
    iterations: int
    evaluations: int
    history: list
    energy: float
    stride: Stride
    stability: StabilityReport


def _same(a: np.ndarray, b) -> bool:
    """``np.array_equal(a, b)`` for a 1-D float array ``a`` and a 1-D array or sequence ``b``."""
    b = np.asarray(b)
    return a.shape == b.shape and bool((a == b).all())


def _finish(P: ReturnMap, scheme, res, x, u, stride: Stride | None = None) -> FixedPoint:
    """Package a converged solve; ``stride`` = the last Newton evaluation at (x, u), if any."""
    extra = 0
    if stride is None or not (_same(stride.state, x) and _same(stride.touchdown, u)):
        stride = P.evaluate(x, u, jacobian=True)
        extra = 1
    g = P._apex_energy(stride.state)[1]   # = energy_gradient(P.model, P.params, stride.state)
    st = analyse(stride.A, g, conservative=P.passive)
    return FixedPoint(
        model=P.model.name, scheme=scheme, state=stride.state, touchdown=stride.touchdown,
        liftoff=stride.liftoff, residual=res.residual,
        full_residual=float(np.abs(stride.next - stride.state).max()), iterations=res.iterations,
        evaluations=res.evaluations + extra, history=res.history, energy=stride.energy_start,
        stride=stride, stability=st)


def _pin_row(P: ReturnMap, pin, x):
    name, value = pin
    names = P.model.state_names
    if name == "energy":
        E, g = P._apex_energy(x)   # = P.energy(x), energy_gradient(P.model, P.params, x)
        return E - value, g
    k = names.index(name)
    e = np.zeros(len(names))
    e[k] = 1.0
    return x[k] - value, e


#: Default residual bound: 1e-12 relative to the size of the apex state (absolute below 1).
REL_TOL = 1e-12


def _tol(tol, *scale):
    """``tol`` if given, else REL_TOL · max(1, |state|∞): the integration floor grows with the state."""
    if tol is not None:
        return tol
    return REL_TOL * max([1.0] + [abs(float(v)) for v in np.ravel(scale)])


def _check_apex(P: ReturnMap, **values):
    """Finite real apex quantities, y > 0 (clear errors before any map evaluation); returns floats."""
    values = {n: check_real(n, v, what="") for n, v in values.items()}
    if "y" in values and values["y"] <= 0:
        raise ValueError(f"apex height y must be > 0 m, got {values['y']}")
    if "xdot" in values and values["xdot"] <= 0:
        raise ValueError(f"forward speed xdot must be > 0 m/s (the legs are placed ahead in the direction of "
                         f"travel, +x), got {values['xdot']}")
    if "thetadot" in values and abs(values["thetadot"]) > math.radians(3600):
        raise ValueError(f"pitch rate must be within ±3600 deg/s, got {math.degrees(values['thetadot']):.4g} deg/s")
    return values


def _check_energy_balance(P: ReturnMap) -> None:
    """A damped leg with no hip torque loses energy at every stance (W_damp = ∫ b l̇² dt > 0) and
    nothing puts it back, so no periodic gait exists: refuse before any Newton step stalls."""
    m, p = P.model, P.params
    damped = {n: getattr(p, n) for n in m.damping if getattr(p, n) != 0}
    driven = any(getattr(p, n) != 0 for n in m.generated.INPUTS)
    if damped and not driven:
        what = ", ".join(f"{n} = {v:g}" for n, v in damped.items())
        raise ValueError(f"{m.name}: leg damping {what} dissipates energy at every stance and no hip torque "
                         f"puts it back, so the map has no fixed point; set the damping to 0 for the passive "
                         f"gait, or add energy (hip torques, or the controlled robot: stridemap.robot.limitcycle)")


def _angles(P: ReturnMap, touchdown) -> np.ndarray:
    """Touchdown angles u [rad] as a 1-D float array (ValueError naming ``touchdown``)."""
    return real_vector("touchdown", touchdown, P.nu, labels=P.model.input_names, scalar_ok=True)


def _guess(name, guess, labels) -> np.ndarray:
    """A finite initial guess as a 1-D float array (ValueError naming ``name`` and its entries)."""
    g = real_vector(name, guess, len(labels), labels=labels, scalar_ok=len(labels) == 1)
    for n, v in zip(labels, g):
        if not math.isfinite(v):
            raise ValueError(f"{name} {n} must be finite, got {v}")
    return g


def fixed_touchdown(P: ReturnMap, touchdown, guess, *, pin=None, tol=None, maxiter=40) -> FixedPoint:
    """Fixed point x = P(x, u) at fixed touchdown angles u (Eq. 3.20, Newton Eq. 3.24).

    ``pin=("energy", E)`` (or ``("y", v)``, ``("xdot", v)``, ``("thetadot", v)``) selects
    the family member; without a pin the minimum-norm step converges to the
    member nearest ``guess``. ``tol`` bounds max|P(x) − x| (and the pin residual);
    default 1e-12 · max(1, |guess|∞).
    """
    _check_energy_balance(P)
    u = _angles(P, touchdown)
    x0 = _guess("guess", guess, P.model.state_names)
    if pin is not None:
        if not (isinstance(pin, tuple) and len(pin) == 2):
            raise ValueError("pin must be a (name, value) pair, e.g. ('energy', 150.0)")
        if pin[0] not in P.model.pins:
            raise ValueError(f"unknown pin {pin[0]!r} for {P.model.name}; valid: {', '.join(P.model.pins)}")
        pin = (pin[0], check_real(f"pin {pin[0]!r} value", pin[1], what=""))
        if pin[0] in ("energy", "y", "xdot") and pin[1] <= 0:
            unit = {"energy": "J (kinetic plus potential above the ground)", "y": "m", "xdot": "m/s"}[pin[0]]
            raise ValueError(f"pin {pin[0]} = {pin[1]:g} cannot hold at a gait: it must be > 0 {unit}")

    eye = np.eye(P.nx)

    def fun(x):
        s = P.evaluate(x, u, jacobian=True)
        r = s.next - x
        J = s.A - eye
        if pin is not None:
            rp, gp = _pin_row(P, pin, x)
            r = np.append(r, rp)
            J = np.vstack([J, gp])
        return r, J, s

    res = gauss_newton(fun, x0, tol=_tol(tol, x0), maxiter=maxiter)
    return _finish(P, "fixed_touchdown", res, res.z, u, res.data)


def symmetric(P: ReturnMap, y, xdot, thetadot, guess=None, *, tol=None, maxiter=40) -> FixedPoint:
    """Symmetric fixed point at given apex height, speed and pitch rate (Eqs. 4.1-4.4).

    ``guess`` = (θ, γ_b^td, γ_f^td); default: the pronking limit (see
    :func:`pronking_guess`), continued in pitch rate if the direct solve fails.
    """
    if not P.model.has_symmetric_scheme:
        raise ValueError(f"the symmetric scheme (Eqs. 4.1-4.4) needs two legs on a pitching body; "
                         f"{P.model.name} has {P.model.nlegs} leg(s)"
                         f"{'' if P.model.pitch_index is not None else ' and no pitch'}"
                         f"{'; use neutral_angle' if P.model.has_neutral_angle else ''}")
    _check_energy_balance(P)
    a = _check_apex(P, y=y, xdot=xdot, thetadot=thetadot)
    y, xdot, thetadot = a["y"], a["xdot"], a["thetadot"]
    tol = _tol(tol, y, xdot, thetadot)
    if guess is None:
        g = pronking_guess(P, y, xdot)
        try:
            return _symmetric(P, y, xdot, thetadot, g, tol, maxiter)
        except NoConvergenceError:
            # continue from the pronk in pitch rate, in steps of at most 0.25 rad/s
            fp = _symmetric(P, y, xdot, 0.0, g, tol, maxiter)
            evals = fp.evaluations
            steps = int(abs(thetadot) / 0.25) + 1
            for w in np.linspace(0.0, thetadot, steps + 1)[1:]:
                gz = np.array([fp.state[1], *fp.touchdown])
                fp = _symmetric(P, y, xdot, w, gz, tol, maxiter)
                evals += fp.evaluations
            return dataclasses.replace(fp, evaluations=evals)
    return _symmetric(P, y, xdot, thetadot, _guess("guess", guess, ("theta",) + P.model.input_names), tol, maxiter)


def symmetric_residual(P: ReturnMap, y, xdot, thetadot, z):
    """Residual and Jacobian of Eqs. (4.3)-(4.4) at z = (θ, γ_b, γ_f)."""
    r, rows, s = _symmetric_rows(P, y, xdot, thetadot, z)
    return r, np.array([row[:3] for row in rows]), s


def _symmetric_rows(P: ReturnMap, y, xdot, thetadot, z):
    """(r, rows, stride) of Eqs. (4.3)-(4.4) at z = (θ, γ_b, γ_f): ``rows`` the Jacobian's rows as
    lists, along (θ, γ_b, γ_f, θ̇) (the last column for continuation in θ̇)."""
    th, gb, gf = z
    s = P.evaluate(np.array([y, th, xdot, thetadot]), np.array([gb, gf]), jacobian=True)
    nxt, lo = s.next.tolist(), s.liftoff.tolist()
    A, B, Lx, Lu = s.A.tolist(), s.B.tolist(), s.dliftoff_dx.tolist(), s.dliftoff_du.tolist()
    r = np.array([nxt[1] - th, nxt[3] - thetadot, gb + lo[1], gf + lo[0]])
    rows = [[A[1][1] - 1, B[1][0], B[1][1], A[1][3]],
            [A[3][1], B[3][0], B[3][1], A[3][3] - 1],
            [Lx[1][1], 1 + Lu[1][0], Lu[1][1], Lx[1][3]],
            [Lx[0][1], Lu[0][0], 1 + Lu[0][1], Lx[0][3]]]
    return r, rows, s


#: A symmetric solution must also be a fixed point of the full map (Eq. 4.5) to this bound.
FULL_RESIDUAL_TOL = 1e-8


def _symmetric(P, y, xdot, thetadot, guess, tol, maxiter):
    res = gauss_newton(lambda z: symmetric_residual(P, y, xdot, thetadot, z), guess, tol=tol, maxiter=maxiter)
    th, gb, gf = res.z
    fp = _finish(P, "symmetric", res, np.array([y, th, xdot, thetadot]), np.array([gb, gf]), res.data)
    if fp.full_residual > max(FULL_RESIDUAL_TOL, 1e3 * tol):
        raise NoConvergenceError(
            f"the symmetric solution is not a fixed point of the full map (Eq. 4.5): "
            f"max|P(x) - x| = {fp.full_residual:.3g}", res.iterations, res.history, res.z)
    return fp


def _neutral_slip(P: ReturnMap, y, xdot, tol=None, maxiter=40, guess=None):
    """SLIP neutral angle: scan for a sign change of ẋ' − ẋ, then Gauss-Newton."""
    x = np.array([y, xdot], float)

    def fun(z):
        s = P.evaluate(x, z, jacobian=True)
        return s.next - x, s.B, s

    if guess is None:
        lo = math.acos(min(1.0, y / P.params.l0)) if y < P.params.l0 else 0.0
        grid = np.linspace(lo + 1e-3, math.radians(80), 80)
        prev = None
        for gmm in grid:
            try:
                d = P.evaluate(x, [gmm], jacobian=False).next[1] - xdot
            except StrideError:
                prev = None
                continue
            if prev is not None and np.sign(d) != np.sign(prev[1]):
                guess = [prev[0] - prev[1] * (gmm - prev[0]) / (d - prev[1])]
                break
            prev = (gmm, d)
        if guess is None:
            raise NoConvergenceError(f"no neutral touchdown angle found for apex (y={y}, xdot={xdot}) "
                                     f"between {math.degrees(lo):.1f}° and 80°", 0, [], None)
    res = gauss_newton(fun, np.atleast_1d(np.asarray(guess, float)), tol=_tol(tol, y, xdot), maxiter=maxiter)
    return res


def neutral_angle(P: ReturnMap, y, xdot, *, guess=None, tol=None, maxiter=40) -> FixedPoint:
    """SLIP touchdown angle with no transient from apex (y, ẋ): P(x, γ) = x (Section 3.3)."""
    if not P.model.has_neutral_angle:
        raise ValueError(f"neutral_angle needs one leg and no pitch; {P.model.name} has {P.model.nlegs} "
                         f"leg(s){'; use symmetric()' if P.model.has_symmetric_scheme else ''}")
    _check_energy_balance(P)
    a = _check_apex(P, y=y, xdot=xdot)
    y, xdot = a["y"], a["xdot"]
    if guess is not None:
        guess = _guess("guess", guess, P.model.input_names)
    res = _neutral_slip(P, y, xdot, tol, maxiter, guess)
    return _finish(P, "neutral", res, np.array([y, xdot], float), res.z, res.data)


#: Parameters through which a two-legged template's pronk reduces to the thesis's SLIP (Sec. 4.1).
_SLIP_PRONK_PARAMS = ("m", "l0", "k_b", "k_f", "b", "g")


def pronking_guess(P: ReturnMap, y, xdot) -> np.ndarray:
    """(θ, γ_b, γ_f) of the pronking limit θ̇ → 0: both legs act as one SLIP of stiffness k_b + k_f.

    With θ = θ̇ = 0 and equal angles both legs touch down and lift off together
    and their torques about the centre of mass cancel, so the neutral angle of
    that SLIP is an exact symmetric fixed point at zero pitch rate. A two-legged
    pitching template whose parameters are not the thesis's (m, l0, k_b, k_f, b, g) gets
    the neutral angle of its own map on the pronk subspace instead (θ = θ̇ = 0, one
    angle for both legs; :func:`_pronk_neutral`), a guess for :func:`symmetric`.
    """
    a = _check_apex(P, y=y, xdot=xdot)
    y, xdot = a["y"], a["xdot"]
    p = P.params
    if not all(hasattr(p, n) for n in _SLIP_PRONK_PARAMS):
        g = _pronk_neutral(P, y, xdot)
        return np.array([0.0, g, g])
    slip = ReturnMap("slip", SlipParams(m=p.m, l0=p.l0, k=p.k_b + p.k_f, b=p.b, g=p.g),
                     tol=min(P.tol, 1e-12), compiled=P.compiled)
    g = _neutral_slip(slip, y, xdot).z[0]
    return np.array([0.0, g, g])


class _PronkMap:
    """``P`` on the pronk subspace: apex (y, ẋ) with θ = θ̇ = 0 and one touchdown angle for
    both legs; B is the sum of the two angle columns (both legs move together)."""

    def __init__(self, P: ReturnMap):
        self.P, self.params = P, P.params

    def evaluate(self, x, u, jacobian=True):
        y, xdot = x
        g = float(np.atleast_1d(u)[0])
        s = self.P.evaluate(np.array([y, 0.0, xdot, 0.0]), np.array([g, g]), jacobian=jacobian)
        keep = [0, 2]
        B = None if s.B is None else (s.B[keep, 0] + s.B[keep, 1]).reshape(2, 1)
        return dataclasses.replace(s, next=s.next[keep], B=B) if jacobian else _Next(s.next[keep])


@dataclasses.dataclass(frozen=True)
class _Next:
    next: np.ndarray


def _pronk_neutral(P: ReturnMap, y, xdot) -> float:
    """Neutral angle of ``P`` on the pronk subspace (see :class:`_PronkMap`) [rad]."""
    return float(_neutral_slip(_PronkMap(P), y, xdot).z[0])
