"""Stride-to-stride controllers on the exact return map: LQR, pole placement, deadbeat.

A controller chooses the touchdown angles u_n of stride n from the apex state x_n,
u_n = κ(x_n), so the closed loop is the map x_{n+1} = P(x_n, κ(x_n)). Every controller
here returns one value per input of the map (``ReturnMap.nu``), whatever those inputs are.

Linear designs (Eq. 4.8)
    Δx_{n+1} = A Δx_n + B Δu_n at a fixed point (x*, u*), with the exact A, B of
    :meth:`~stridemap.returnmap.ReturnMap.evaluate`. The law is u = u* − K (x − x*).
    For a conservative (passive) map the touchdown angles cannot change the energy
    (Eq. 4.11: the first row of B in energy coordinates is zero), so the energy eigenvalue 1
    is uncontrollable and a Riccati equation on the full (A, B) has no stabilising solution.
    The design is therefore made on the map restricted to the energy level: with the state
    whose energy gradient is largest (y) eliminated, z = T Δx are the other states and
    Ā = T A V, B̄ = T B with the tangent basis V (T V = I, ∇Eᵀ V = 0). K = K̄ T in full
    coordinates (a zero column for the eliminated state); the closed-loop eigenvalues are
    1 (energy) and eig(Ā − B̄ K̄).

    * :func:`lqr`: K̄ = (R + B̄ᵀ S B̄)⁻¹ B̄ᵀ S Ā with S the stabilising solution of the discrete
      algebraic Riccati equation S = Āᵀ S Ā − Āᵀ S B̄ (R + B̄ᵀ S B̄)⁻¹ B̄ᵀ S Ā + Q
      (``scipy.linalg.solve_discrete_are``); it minimises Σ zᵀ Q z + Δuᵀ R Δu of the linear map.
    * :func:`place`: K̄ with eig(Ā − B̄ K̄) = the requested poles (``scipy.signal.place_poles``).

Deadbeat (:func:`deadbeat_input`, :class:`DeadbeatController`)
    u_n = argmin_u ‖W^{1/2} (P(x_n, u) − x_target)‖², by Gauss-Newton with the exact B:
    reaches the target in one stride when it is reachable, else the nearest reachable state
    in the weighted least-squares sense.

Input limits (:class:`InputLimits`)
    Every controller's output is clipped to a box inside (−90°, 90°) and, where a leg's toe
    would start below the ground at the apex (a toe stub), its angle is opened until the toe
    clears by ``clearance`` metres (the touchdown indicator of the model, exact derivative).

Only the massless-leg template is modelled: the leg is placed instantly at its touchdown angle
during flight; actuator dynamics, leg mass and swing time are not. See ``docs/control.md``.

Example
-------
>>> import numpy as np
>>> from stridemap import ReturnMap
>>> from stridemap.fixedpoint import fixed_touchdown
>>> from stridemap.control import lqr
>>> P = ReturnMap("scout2", compiled=False)
>>> fp = fixed_touchdown(P, np.deg2rad([16, 12]), [0.38, 0, 1.4, 2.0944])
>>> round(fp.stability.spectral_radius, 2)
1.57
>>> c = lqr(P, fp.state, fp.touchdown, Q=np.eye(3), R=np.eye(2))
>>> c.coordinates, c.energy_level
(('theta', 'xdot', 'thetadot'), True)
>>> bool(np.abs(c.closed_loop_eigenvalues).max() < 1)
True
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
import threading

import casadi as ca
import numpy as np
import scipy.linalg as sla
import scipy.signal as ssig

from .errors import NoConvergenceError, StrideError
from .returnmap import ReturnMap, Stride

__all__ = ["InputLimits", "EnergyLevel", "energy_level", "project_to_energy_level", "LinearController",
           "lqr", "place", "PassiveController", "DeadbeatController", "DeadbeatResult", "deadbeat_input",
           "UnreachableTargetError", "ClosedLoopRun", "simulate"]

HALF_PI = math.pi / 2
#: A closed loop with an eigenvalue this close to the unit circle is not stabilised (the energy
#: eigenvalue of a conservative map is 1 only to ~1e-11, so a plain "< 1" test would accept it).
STABILITY_MARGIN = 1e-6


class UnreachableTargetError(NoConvergenceError):
    """The deadbeat target cannot be reached in one stride (the weighted residual stays above tol)."""


# -- exact apex quantities of a model (CasADi derivatives of the model energy) ------------------------
_APEX_CACHE: dict = {}
_APEX_LOCK = threading.Lock()


def _apex_functions(model):
    """CasADi Function of the start apex (built once per model, thread-safe): the touchdown
    indicators and their ∂/∂u_i (the energy and ∇E come from :meth:`Model.apex_energy`)."""
    key = (model.name, id(model))
    with _APEX_LOCK:
        fn = _APEX_CACHE.get(key)
        if fn is None:
            fn = _APEX_CACHE[key] = _build_apex_functions(model)
    return fn


def _build_apex_functions(model):
    nx, nl, nq = len(model.state_names), model.nlegs, model.nq
    x = ca.SX.sym("x", nx)
    u = ca.SX.sym("u", nl)
    pv = ca.SX.sym("p", model.n_param_vector)
    z = ca.vertcat(*model.apex_to_qqd([x[i] for i in range(nx)]))
    q = z[0:nq]
    ind = ca.vertcat(*[model.touchdown_indicator(i, q, pv, u[i]) for i in range(nl)])
    dind = ca.vertcat(*[ca.gradient(ind[i], u)[i] for i in range(nl)])
    return ca.Function("apex_touchdown", [x, u, pv], [ind, dind])


def _pv(P: ReturnMap):
    return np.asarray(P.model.param_vector(P.params), float)


def _energy_and_gradient(P: ReturnMap, x):
    return P.model.apex_energy(x, _pv(P))


def _as_state(P: ReturnMap, x, what="state") -> np.ndarray:
    x = np.asarray(x, dtype=float)
    if x.shape not in ((P.nx,), (P.nx, 1)):
        raise ValueError(f"{what} must have {P.nx} values ({', '.join(P.model.state_names)}), got shape {x.shape}")
    x = x.reshape(-1)
    if not np.isfinite(x).all():
        raise ValueError(f"{what} must be finite, got {x}")
    return x


def _as_input(P: ReturnMap, u, what="input") -> np.ndarray:
    u = np.asarray(u, dtype=float)
    if u.shape not in ((P.nu,), (P.nu, 1)):
        raise ValueError(f"{what} must have {P.nu} values ({', '.join(P.model.input_names)}), got shape {u.shape}")
    u = u.reshape(-1)
    if not (np.isfinite(u).all() and (np.abs(u) < HALF_PI).all()):
        raise ValueError(f"{what} must be finite angles in (-90°, 90°) [rad], got {u}")
    return u


# -- input limits ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class InputLimits:
    """Admissible touchdown angles: a box [lower, upper] [rad] inside (−π/2, π/2), and toe clearance.

    ``clearance`` [m]: at the start apex every leg's touchdown indicator (hip height − l0 cos γ
    for the massless leg, Eq. 2.48) must be at least this; an angle that violates it is opened
    (|γ| increased, Newton on the exact indicator) until it holds or the box stops it.
    ``None`` disables the clearance check. ``lower``/``upper``: a number (every input) or one
    value per input.

    Example
    -------
    >>> import numpy as np
    >>> lim = InputLimits(lower=-np.deg2rad(60), upper=np.deg2rad(60))
    >>> np.round(np.degrees(lim.clip([1.2, -0.1])), 3).tolist()
    [60.0, -5.73]
    """

    lower: float | tuple = -math.radians(80.0)
    upper: float | tuple = math.radians(80.0)
    clearance: float | None = 0.002

    def __post_init__(self):
        lo, hi = np.atleast_1d(np.asarray(self.lower, float)), np.atleast_1d(np.asarray(self.upper, float))
        if lo.ndim != 1 or hi.ndim != 1 or not (np.isfinite(lo).all() and np.isfinite(hi).all()):
            raise ValueError(f"input limits must be finite numbers or 1-D sequences [rad], got {self.lower}, {self.upper}")
        if (lo <= -HALF_PI).any() or (hi >= HALF_PI).any():
            raise ValueError("input limits must lie strictly inside (-pi/2, pi/2) rad (leg angles from the vertical)")
        if lo.size != hi.size and 1 not in (lo.size, hi.size):
            raise ValueError(f"lower and upper input limits have different lengths ({lo.size}, {hi.size})")
        if (np.broadcast_to(lo, np.broadcast_shapes(lo.shape, hi.shape))
                >= np.broadcast_to(hi, np.broadcast_shapes(lo.shape, hi.shape))).any():
            raise ValueError(f"need lower < upper for every input limit, got {self.lower}, {self.upper}")
        object.__setattr__(self, "lower", float(lo[0]) if lo.size == 1 else tuple(lo.tolist()))
        object.__setattr__(self, "upper", float(hi[0]) if hi.size == 1 else tuple(hi.tolist()))
        if self.clearance is not None:
            c = self.clearance
            if isinstance(c, bool) or not isinstance(c, (int, float)) or not (0 <= c < 1):
                raise ValueError(f"clearance must be a toe clearance in [0, 1) m or None, got {c!r}")
            object.__setattr__(self, "clearance", float(c))

    def bounds(self, nu: int):
        lo, hi = np.asarray(self.lower, float), np.asarray(self.upper, float)
        for b in (lo, hi):
            if b.ndim and b.size != nu:
                raise ValueError(f"input limits have {b.size} values but the map has {nu} inputs")
        return np.broadcast_to(lo, (nu,)).copy(), np.broadcast_to(hi, (nu,)).copy()

    def clip(self, u) -> np.ndarray:
        """u clipped to the box."""
        u = np.asarray(u, float).reshape(-1)
        lo, hi = self.bounds(u.size)
        return np.clip(u, lo, hi)

    def admissible(self, P: ReturnMap, x, u) -> np.ndarray:
        """u clipped to the box, then each leg opened until its toe clears the ground by ``clearance``."""
        u = self.clip(u)
        if self.clearance is None:
            return u
        lo, hi = self.bounds(u.size)
        ind_f = _apex_functions(P.model)
        pv = _pv(P)
        fixing = np.zeros(u.size, bool)
        for _ in range(40):
            h, dh = (np.asarray(v, float).ravel() for v in ind_f(x, u, pv))
            fixing |= h < self.clearance
            # legs being opened: Newton to the clearance (it overshoots a convex indicator)
            active = fixing & (np.abs(h - self.clearance) > 1e-13) & ~((u <= lo) | (u >= hi))
            if not active.any():
                break
            for i in np.flatnonzero(active):
                d = dh[i]
                if abs(d) < 1e-9:   # vertical leg: open towards the toe ahead (or keep the sign)
                    u[i] += 1e-3 if u[i] >= 0 else -1e-3
                else:
                    u[i] += (self.clearance - h[i]) / d
            u = np.clip(u, lo, hi)
        return u


# -- the energy level --------------------------------------------------------------------------------
@dataclass(frozen=True)
class EnergyLevel:
    """Coordinates of the energy level E(x) = E* near x* (Eqs. 4.9-4.11).

    ``eliminated``: index of the state solved from the energy (largest |∂E/∂x_i|, y);
    ``coordinates``: names of the remaining states z = T Δx; ``coordinate_map`` T (m × n, rows
    of the identity); ``basis`` V (n × m) with T V = I and ∇Eᵀ V = 0, so Δx = V z on the level.
    """

    state: np.ndarray
    energy: float
    gradient: np.ndarray
    eliminated: int
    coordinates: tuple
    coordinate_map: np.ndarray
    basis: np.ndarray

    def reduce(self, A, B):
        """(Ā, B̄) = (T A V, T B): the linearised map on the level (valid when ∇Eᵀ A = ∇Eᵀ, ∇Eᵀ B = 0)."""
        return self.coordinate_map @ A @ self.basis, self.coordinate_map @ B


def energy_level(P: ReturnMap, x) -> EnergyLevel:
    """The :class:`EnergyLevel` through apex state ``x`` (exact ∇E from the model's energy).

    Example
    -------
    >>> from stridemap import ReturnMap
    >>> lev = energy_level(ReturnMap("scout2", compiled=False), [0.33, 0.0, 1.4, 2.5])
    >>> lev.coordinates
    ('theta', 'xdot', 'thetadot')
    """
    x = _as_state(P, x)
    E, g = _energy_and_gradient(P, x)
    if not np.any(g):
        raise ValueError("the energy gradient vanishes at this state: no energy level coordinates")
    k = int(np.argmax(np.abs(g)))
    keep = [i for i in range(x.size) if i != k]
    T = np.eye(x.size)[keep]
    V = np.eye(x.size)[:, keep].copy()
    V[k, :] = -g[keep] / g[k]
    names = tuple(P.model.state_names[i] for i in keep)
    return EnergyLevel(state=x, energy=E, gradient=g, eliminated=k, coordinates=names, coordinate_map=T, basis=V)


def project_to_energy_level(P: ReturnMap, x, energy: float, solve_for: str | None = None, *, tol=1e-13):
    """x with the state ``solve_for`` changed so that E(x) = ``energy`` (Newton, exact ∂E/∂x_i).

    Default ``solve_for``: the forward speed if the model has one, else the first state.
    The root nearest the given value is taken (for E = ½mẋ² + …, the same sign of ẋ).
    Raises ValueError if no such state exists (e.g. not enough energy for the other states).

    Example
    -------
    >>> from stridemap import ReturnMap
    >>> P = ReturnMap("scout2", compiled=False)
    >>> x = project_to_energy_level(P, [0.32, 0.0, 1.4, 2.5], 90.0)
    >>> round(P.energy(x), 9)
    90.0
    """
    x = _as_state(P, x).copy()
    names = P.model.state_names
    if solve_for is None:
        solve_for = "xdot" if "xdot" in names else names[0]
    if solve_for not in names:
        raise ValueError(f"solve_for must be one of {', '.join(names)}, got {solve_for!r}")
    if not (isinstance(energy, (int, float)) and math.isfinite(energy)):
        raise ValueError(f"energy must be a finite number [J], got {energy!r}")
    i = names.index(solve_for)
    scale = max(1.0, abs(float(energy)))
    for _ in range(60):
        E, g = _energy_and_gradient(P, x)
        r = E - energy
        if abs(r) <= tol * scale:
            return x
        if abs(g[i]) < 1e-12 * scale:
            break
        step = -r / g[i]
        # never cross the zero of the gradient (keeps ẋ on its side of 0)
        if g[i] != 0 and abs(step) > 0.5 * abs(x[i]) and x[i] != 0 and np.sign(x[i] + step) != np.sign(x[i]):
            step = -0.5 * x[i]
        x[i] += step
    raise ValueError(f"no apex state with energy {energy:.6g} J by changing {solve_for} "
                     f"(other states {dict(zip(names, np.round(x, 6)))}): the energy level does not reach it")


# -- linear controllers -------------------------------------------------------------------------------
def _check_matrix(name, M, n, *, psd=False, pd=False):
    M = np.asarray(M, dtype=float)
    if M.shape != (n, n):
        raise ValueError(f"{name} must be a {n}x{n} matrix, got shape {M.shape}")
    if not np.isfinite(M).all():
        raise ValueError(f"{name} must be finite")
    if not np.allclose(M, M.T, rtol=1e-10, atol=1e-12 * max(1.0, np.abs(M).max())):
        raise ValueError(f"{name} must be symmetric")
    w = np.linalg.eigvalsh(0.5 * (M + M.T))
    floor = 1e-12 * max(1.0, np.abs(w).max())
    if pd and w.min() <= floor:
        raise ValueError(f"{name} must be positive definite (smallest eigenvalue {w.min():.3g}); "
                         f"weight every input, e.g. R = np.eye({n})")
    if psd and w.min() < -floor:
        raise ValueError(f"{name} must be positive semidefinite (smallest eigenvalue {w.min():.3g})")
    return 0.5 * (M + M.T)


@dataclass(frozen=True)
class LinearController:
    """u = u* − K (x − x*), then the :class:`InputLimits` (Eq. 4.8 linearisation at (x*, u*)).

    Attributes
    ----------
    model: model name; state_ref x*, input_ref u* (SI, rad); gain K (nu × nx, full coordinates,
    [rad per state unit]); design: ``"lqr"`` | ``"place"``; coordinates: the states the design
    used (the energy-level coordinates when ``energy_level``); gain_reduced K̄ (K = K̄ T);
    coordinate_map T, basis V; A_design, B_design (Ā, B̄); Q, R (LQR weights on z and Δu) or
    poles (requested); riccati: S (LQR); open_loop_eigenvalues eig(Ā);
    closed_loop_eigenvalues eig(Ā − B̄K̄) (without the energy eigenvalue 1 when ``energy_level``);
    limits.
    """

    model: str
    state_ref: np.ndarray
    input_ref: np.ndarray
    gain: np.ndarray
    design: str
    coordinates: tuple
    energy_level: bool
    gain_reduced: np.ndarray
    coordinate_map: np.ndarray
    basis: np.ndarray
    A_design: np.ndarray
    B_design: np.ndarray
    open_loop_eigenvalues: np.ndarray
    closed_loop_eigenvalues: np.ndarray
    Q: np.ndarray | None = None
    R: np.ndarray | None = None
    poles: np.ndarray | None = None
    riccati: np.ndarray | None = field(default=None, repr=False)
    limits: InputLimits = field(default_factory=InputLimits)

    def __post_init__(self):
        n, nu = self.state_ref.size, self.input_ref.size
        if self.gain.shape != (nu, n):
            raise ValueError(f"gain must be {nu}x{n} (inputs x states), got {self.gain.shape}")
        if not np.isfinite(self.gain).all():
            raise ValueError("gain must be finite")
        if self.design not in ("lqr", "place"):
            raise ValueError(f"design must be 'lqr' or 'place', got {self.design!r}")
        if not isinstance(self.limits, InputLimits):
            raise ValueError("limits must be an InputLimits")

    @property
    def spectral_radius(self) -> float:
        """Largest |eigenvalue| of the closed loop (energy eigenvalue excluded)."""
        return float(np.max(np.abs(self.closed_loop_eigenvalues))) if self.closed_loop_eigenvalues.size else 0.0

    def linear_input(self, x) -> np.ndarray:
        """The unconstrained law u* − K (x − x*)."""
        return self.input_ref - self.gain @ (np.asarray(x, float).reshape(-1) - self.state_ref)

    def input(self, P: ReturnMap, x) -> np.ndarray:
        """u_n = limits(u* − K (x_n − x*)) for apex state x_n."""
        x = _as_state(P, x, "apex state")
        return self.limits.admissible(P, x, self.linear_input(x))

    def closed_loop_matrix(self, A, B) -> np.ndarray:
        """A − B K (full coordinates; its eigenvalues are 1 and eig(Ā − B̄K̄) on the energy level)."""
        return np.asarray(A, float) - np.asarray(B, float) @ self.gain


def _design_system(P: ReturnMap, state, touchdown, energy_level_design):
    x = _as_state(P, state, "fixed-point state")
    u = _as_input(P, touchdown, "fixed-point input")
    s = P.evaluate(x, u, jacobian=True)
    gap = np.max(np.abs(s.next - x)) / max(1.0, np.abs(x).max())
    if gap > 1e-6:
        raise ValueError(f"(state, touchdown) is not a fixed point: max|P(x,u) - x| = {gap:.3g}; "
                         f"solve it first (stridemap.fixedpoint)")
    use_level = P.passive if energy_level_design is None else bool(energy_level_design)
    n = x.size
    if use_level:
        lev = energy_level(P, x)
        Ab, Bb = lev.reduce(s.A, s.B)
        return x, u, s, Ab, Bb, lev.coordinates, lev.coordinate_map, lev.basis, True
    return x, u, s, s.A, s.B, tuple(P.model.state_names), np.eye(n), np.eye(n), False


def lqr(P: ReturnMap, state, touchdown, Q=None, R=None, *, limits: InputLimits | None = None,
        energy_level_design: bool | None = None) -> LinearController:
    """Discrete LQR at the fixed point (state, touchdown), on the energy level for a passive map.

    ``Q`` (m × m, symmetric PSD) weights the design coordinates z (``coordinates`` of the result:
    for Scout II θ, ẋ, θ̇), ``R`` (nu × nu, symmetric PD) the input deviations [rad⁻²].
    Defaults (Bryson's rule): Q = diag(1/s²) with s = 5 % of max(|z*_i|, 0.5) on each coordinate,
    R = diag(1/(5°)²).
    ``energy_level_design``: default True for a passive (conservative) map, False otherwise.
    Raises ValueError for a non-stabilisable pair (no stabilising Riccati solution).
    """
    x, u, s, Ab, Bb, names, T, V, lev = _design_system(P, state, touchdown, energy_level_design)
    m, nu = Ab.shape[0], Bb.shape[1]
    if Q is None:
        zs = T @ x
        Q = np.diag(1.0 / (0.05 * np.maximum(np.abs(zs), 0.5)) ** 2)
    if R is None:
        R = np.eye(nu) / math.radians(5.0) ** 2
    Q = _check_matrix("Q", Q, m, psd=True)
    R = _check_matrix("R", R, nu, pd=True)
    try:
        S = sla.solve_discrete_are(Ab, Bb, Q, R)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise ValueError(f"no stabilising LQR solution on {names}: (A, B) not stabilisable or Q too "
                         f"degenerate ({exc}); weight more states in Q") from None
    Kb = np.linalg.solve(R + Bb.T @ S @ Bb, Bb.T @ S @ Ab)
    cl = np.linalg.eigvals(Ab - Bb @ Kb)
    if not np.isfinite(S).all() or np.abs(cl).max() >= 1.0 - STABILITY_MARGIN:
        raise ValueError(f"the LQR design does not stabilise the map on {names} "
                         f"(closed-loop radius {np.abs(cl).max():.10g}): the pair is not stabilisable"
                         + ("; the energy of a conservative map is uncontrollable by the touchdown "
                            "angles: use the energy-level design" if P.passive and not lev else ""))
    return LinearController(
        model=P.model.name, state_ref=x, input_ref=u, gain=Kb @ T, design="lqr", coordinates=names,
        energy_level=lev, gain_reduced=Kb, coordinate_map=T, basis=V, A_design=Ab, B_design=Bb,
        open_loop_eigenvalues=_sorted(np.linalg.eigvals(Ab)), closed_loop_eigenvalues=_sorted(cl),
        Q=Q, R=R, riccati=S, limits=limits or InputLimits())


def place(P: ReturnMap, state, touchdown, poles, *, limits: InputLimits | None = None,
          energy_level_design: bool | None = None) -> LinearController:
    """Pole placement at the fixed point: eig(Ā − B̄K̄) = ``poles`` (m values, |p| < 1, complex
    ones in conjugate pairs, no pole repeated more than nu times).

    Example
    -------
    >>> import numpy as np
    >>> from stridemap import ReturnMap
    >>> from stridemap.fixedpoint import fixed_touchdown
    >>> P = ReturnMap("scout2", compiled=False)
    >>> fp = fixed_touchdown(P, np.deg2rad([16, 12]), [0.38, 0, 1.4, 2.0944])
    >>> c = place(P, fp.state, fp.touchdown, [0.3, 0.2, 0.1])
    >>> np.round(np.sort(c.closed_loop_eigenvalues.real), 6).tolist()
    [0.1, 0.2, 0.3]
    """
    x, u, s, Ab, Bb, names, T, V, lev = _design_system(P, state, touchdown, energy_level_design)
    m = Ab.shape[0]
    p = np.asarray(poles, dtype=complex).reshape(-1)
    if p.size != m:
        raise ValueError(f"poles must have {m} values (one per design coordinate {names}), got {p.size}")
    if not np.isfinite(p).all() or (np.abs(p) >= 1).any():
        raise ValueError(f"poles must lie strictly inside the unit circle (a stable stride-to-stride map), got {p}")
    if not np.allclose(np.sort_complex(p), np.sort_complex(p.conj())):
        raise ValueError("complex poles must come in conjugate pairs")
    pp = p.real if np.allclose(p.imag, 0) else p
    try:
        res = ssig.place_poles(Ab, Bb, pp)
    except (ValueError, np.linalg.LinAlgError) as exc:
        raise ValueError(f"pole placement failed on {names}: {exc}") from None
    Kb = np.real_if_close(res.gain_matrix)
    cl = np.linalg.eigvals(Ab - Bb @ Kb)
    if np.max(np.abs(np.sort_complex(cl) - np.sort_complex(p))) > 1e-6:
        raise ValueError(f"pole placement could not reach the poles {p} (got {cl}): uncontrollable coordinates")
    return LinearController(
        model=P.model.name, state_ref=x, input_ref=u, gain=Kb @ T, design="place", coordinates=names,
        energy_level=lev, gain_reduced=Kb, coordinate_map=T, basis=V, A_design=Ab, B_design=Bb,
        open_loop_eigenvalues=_sorted(np.linalg.eigvals(Ab)), closed_loop_eigenvalues=_sorted(cl),
        poles=p, limits=limits or InputLimits())


def _sorted(w):
    w = np.asarray(w, complex)
    return w[np.argsort(-np.abs(w), kind="stable")]


# -- passive and deadbeat -------------------------------------------------------------------------------
@dataclass(frozen=True)
class PassiveController:
    """The open loop: constant touchdown angles u* (the thesis's passive gait).

    Example
    -------
    >>> PassiveController([0.28, 0.21]).input_ref.tolist()
    [0.28, 0.21]
    """

    input_ref: np.ndarray

    def __post_init__(self):
        u = np.asarray(self.input_ref, float).reshape(-1)
        if not (np.isfinite(u).all() and (np.abs(u) < HALF_PI).all()):
            raise ValueError(f"input_ref must be finite angles in (-90°, 90°) [rad], got {self.input_ref}")
        object.__setattr__(self, "input_ref", u)

    def input(self, P: ReturnMap, x) -> np.ndarray:
        return _as_input(P, self.input_ref, "input_ref")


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
    if weights is None:
        return np.diag(1.0 / np.maximum(np.abs(target), 0.1))
    w = np.asarray(weights, float)
    if w.ndim == 1:
        if w.size != P.nx or not np.isfinite(w).all() or (w < 0).any() or not w.any():
            raise ValueError(f"weights must be {P.nx} non-negative numbers (not all zero), got {weights}")
        return np.diag(np.sqrt(w))
    W = _check_matrix("weights", w, P.nx, psd=True)
    vals, vecs = np.linalg.eigh(W)
    return (vecs * np.sqrt(np.clip(vals, 0, None))).T


def deadbeat_input(P: ReturnMap, x, target, *, weights=None, guess=None, limits: InputLimits | None = None,
                   tol: float = 1e-10, maxiter: int = 20, exact: bool = False) -> DeadbeatResult:
    """u minimising ‖W^{1/2}(P(x, u) − target)‖² (Gauss-Newton with the exact B = ∂P/∂u).

    ``weights``: n non-negative numbers (W diagonal) or an n × n PSD matrix; default
    W = diag(1/max(|target_i|, 0.1)²). ``guess``: the starting input, e.g. u* of the fixed point
    (default: the middle of the limits' box, made admissible). Steps are clipped to ``limits``; a trial stride that
    fails (:class:`~stridemap.errors.StrideError`) or does not decrease the residual is halved.
    ``exact``: raise :class:`UnreachableTargetError` when the weighted residual stays above
    ``tol`` (the target is not reachable in one stride from x).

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
    x = _as_state(P, x, "apex state")
    target = _as_state(P, target, "target")
    limits = limits or InputLimits()
    if not (isinstance(tol, (int, float)) and 0 < tol < 1):
        raise ValueError(f"tol must be in (0, 1), got {tol!r}")
    if not (isinstance(maxiter, int) and maxiter >= 1):
        raise ValueError(f"maxiter must be a positive integer, got {maxiter!r}")
    Wh = _weights(P, weights, target)
    lo, hi = limits.bounds(P.nu)
    u = _as_input(P, guess if guess is not None else 0.5 * (lo + hi), "guess")
    s, u, evals = _admissible_start(P, x, limits.admissible(P, x, u), limits, lo, hi)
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
                st = P.evaluate(x, ut, jacobian=True)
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


def _admissible_start(P, x, u, limits, lo, hi):
    """The first admissible stride from u, u + δ·1 (δ in START_OFFSETS, limits applied).

    A stride that fails from the start leaves Gauss-Newton no Jacobian; opening or closing
    all legs together is the one-parameter search a leg-placement controller can afford.
    Raises the first start's StrideError when none works."""
    first, evals = None, 0
    for d in (0.0,) + START_OFFSETS:
        ut = limits.admissible(P, x, np.clip(u + d, lo, hi)) if d else u
        try:
            s = P.evaluate(x, ut, jacobian=True)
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
        return deadbeat_input(P, x, self.state_ref, weights=self.weights, guess=self.input_ref,
                              limits=self.limits, tol=self.tol, maxiter=self.maxiter)

    def input(self, P: ReturnMap, x) -> np.ndarray:
        return self.solve(P, x).input


# -- closed-loop iteration --------------------------------------------------------------------------------
@dataclass(frozen=True)
class ClosedLoopRun:
    """x_{n+1} = P(x_n, κ(x_n)) from x_0: states (k+1 × nx), inputs (k × nu); ``failure`` the
    error class name of the stride that failed (None if all ran) at stride ``failure_stride``
    with ``message``; ``converged_at``: first n with ‖(x_n − x*)/s‖∞ ≤ tol (None if never)."""

    states: np.ndarray
    inputs: np.ndarray
    failure: str | None
    failure_stride: int | None
    message: str
    converged_at: int | None


def simulate(P: ReturnMap, controller, x0, strides: int, *, target=None, tol: float = 1e-6,
             scale=None, stop_when_converged: bool = False) -> ClosedLoopRun:
    """Iterate the closed-loop map ``strides`` times from ``x0``.

    ``controller``: any object with ``input(P, x) -> u`` (nu values; :class:`LinearController`,
    :class:`DeadbeatController`, :class:`PassiveController`). Convergence: ‖(x_n − target)/scale‖∞
    ≤ ``tol`` with ``target`` = the controller's ``state_ref`` by default and ``scale`` =
    max(|target|, 0.1) per state. A failing stride (StrideError, or an input/state leaving the
    admissible region: ValueError) ends the run and is recorded, not raised.

    Example
    -------
    >>> import numpy as np
    >>> from stridemap import ReturnMap
    >>> P = ReturnMap("slip", compiled=False)
    >>> run = simulate(P, PassiveController(np.deg2rad([28.0])), [1.0, 7.0], 3, target=[1.0, 7.0])
    >>> run.states.shape, run.failure
    ((4, 2), None)
    """
    x = _as_state(P, x0, "x0")
    if not (isinstance(strides, (int, np.integer)) and strides >= 0):
        raise ValueError(f"strides must be a non-negative integer, got {strides!r}")
    if target is None:
        target = getattr(controller, "state_ref", None)
    tgt = None if target is None else _as_state(P, target, "target")
    sc = None
    if tgt is not None:
        sc = np.maximum(np.abs(tgt), 0.1) if scale is None else np.asarray(scale, float)
    states, inputs = [x], []
    failure, where, msg, conv = None, None, "", None

    def close(z):
        return tgt is not None and float(np.max(np.abs((z - tgt) / sc))) <= tol

    if close(x):
        conv = 0
    for n in range(int(strides)):
        if conv is not None and stop_when_converged:
            break
        try:
            u = controller.input(P, states[-1])
            xn = P(states[-1], u)
        except (StrideError, ValueError, NoConvergenceError) as exc:
            failure, where, msg = type(exc).__name__, n, str(exc)
            break
        inputs.append(u)
        states.append(xn)
        if conv is None and close(xn):
            conv = n + 1
        elif conv is not None and not close(xn):
            conv = None
    return ClosedLoopRun(states=np.array(states), inputs=np.array(inputs).reshape(-1, P.nu),
                         failure=failure, failure_stride=where, message=msg, converged_at=conv)
