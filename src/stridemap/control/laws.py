"""Stride-to-stride controllers on the exact return map: LQR, pole placement, deadbeat.

A controller chooses the touchdown angles u_n of stride n from the apex state x_n,
u_n = κ(x_n), so the closed loop is the map x_{n+1} = P(x_n, κ(x_n)). Every controller
here returns one value per input of the map (``ReturnMap.nu``), whatever those inputs are.

Linear designs (Eq. 4.8)
    Δx_{n+1} = A Δx_n + B Δu_n at a fixed point (x*, u*), with the exact A, B of
    :meth:`~stridemap.core.returnmap.ReturnMap.evaluate`. The law is u = u* − K (x − x*).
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

Maps (the stride-map protocol)
    :func:`lqr`, :func:`place`, :class:`LinearController` and :func:`simulate` take any map ``P``
    with ``P.model.state_names``, ``P.nx``, ``P.evaluate(x, u, jacobian=True)`` returning an object
    with ``.next`` (the next apex), ``.A`` = ∂P/∂x (nx × nx) and ``.B`` = ∂P/∂u (nx × nu), and ``P(x, u)``
    (the next apex). The number and names of the inputs are ``P.input_names`` when the map has
    them (:class:`~stridemap.robot.controlled.ControlledMap`: touchdown angle, torque, sweep limit per leg),
    else ``P.model.input_names`` with ``P.nu`` inputs (:class:`~stridemap.core.returnmap.ReturnMap`:
    the touchdown angles). ``inputs=`` of :func:`lqr`/:func:`place` names the inputs the design
    uses; the others stay at u* (zero rows of K). Input limits are any object with
    ``admissible(P, x, u) -> u``: :class:`InputLimits` for the touchdown angles of a
    ``ReturnMap``, :class:`RobotInputLimits` for the controlled robot (torques clipped to
    [0, the drive's reach]).

Energy control with the hip torques
    On the controlled robot (damped legs, sweep torques through the drive) the energy is not
    conserved and ∇Eᵀ B ≠ 0, so the design is on the full (A, B) (``energy_level_design`` False,
    the default for a map that is not ``passive``) and all nx closed-loop eigenvalues count.
    :func:`controllability` reports the rank of [B, AB, …, A^{n−1}B] and the PBH margins of each
    eigenvalue of A.

Only the massless-leg template is modelled: the leg is placed instantly at its touchdown angle
during flight; actuator dynamics, leg mass and swing time are not. See ``docs/control.md``.

Example
-------
>>> import numpy as np
>>> from stridemap import ReturnMap
>>> from stridemap.solvers.fixedpoint import fixed_touchdown
>>> from stridemap.control.laws import lqr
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

from ..errors import NoConvergenceError, StrideError
from ..core.returnmap import ReturnMap, Stride

__all__ = ["map_input_names", "InputLimits", "RobotInputLimits", "Controllability", "controllability",
           "EnergyLevel", "energy_level", "project_to_energy_level", "LinearController",
           "lqr", "place", "PassiveController", "DeadbeatController", "DeadbeatResult", "deadbeat_input",
           "TerrainDeadbeatController", "UnreachableTargetError", "ClosedLoopRun", "simulate"]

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
    """Per map input u_j: the touchdown indicator of the (first) leg in flight at the section
    whose touchdown angle it is, and its derivative in u_j; an input no flight leg uses (the
    stance leg's at a mid-stance section) gets the constant 1e3 m, which never needs opening."""
    nx, nq, nu = len(model.state_names), model.nq, len(model.input_names)
    x = ca.SX.sym("x", nx)
    u = ca.SX.sym("u", nu)
    pv = ca.SX.sym("p", model.n_param_vector)
    z = ca.vertcat(*model.apex_to_qqd([x[i] for i in range(nx)]))
    q = z[0:nq]
    ind, dind = [], []
    for j, leg in enumerate(_input_legs(model)):
        h = model.touchdown_indicator(leg, q, pv, u[j]) if leg is not None else ca.SX(1e3)
        ind.append(h)
        dind.append(ca.gradient(h, u)[j])
    return ca.Function("apex_touchdown", [x, u, pv], [ca.vertcat(*ind), ca.vertcat(*dind)])


def _input_legs(model) -> tuple:
    """Per map input, the (first) leg in flight at the section whose touchdown angle it is, or
    None (the stance leg's input at a mid-stance section)."""
    sec, td = model.gait.section, model.touchdown_inputs
    flight = [i for i in range(model.nlegs) if not (sec.kind in ("vertical", "stance_apex") and i == sec.leg)]
    return tuple(next((i for i in flight if td[i] == j), None) for j in range(len(model.input_names)))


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


def map_input_names(P) -> tuple:
    """Names of the map's inputs (the stride-map protocol): ``P.input_names`` if the map has them,
    else the model's touchdown inputs (``P.model.input_names``, ``P.nu`` of them).

    Example
    -------
    >>> from stridemap import ReturnMap
    >>> map_input_names(ReturnMap("scout2", compiled=False))
    ('back_touchdown_angle', 'front_touchdown_angle')
    """
    names = getattr(P, "input_names", None)
    if names is not None:
        return tuple(names)
    return tuple(P.model.input_names)[:P.nu]


def _n_inputs(P) -> int:
    return len(map_input_names(P))


def _map_input(P, u, what="input") -> np.ndarray:
    """u as the map's input vector: a ReturnMap's touchdown angles, else finite values, one per input."""
    if isinstance(P, ReturnMap):
        return _as_input(P, u, what)
    names = map_input_names(P)
    u = np.asarray(u, dtype=float)
    if u.shape not in ((len(names),), (len(names), 1)):
        raise ValueError(f"{what} must have {len(names)} values ({', '.join(names)}), got shape {u.shape}")
    u = u.reshape(-1)
    if not np.isfinite(u).all():
        raise ValueError(f"{what} must be finite, got {u}")
    return u


def _input_index(P, inputs) -> list[int]:
    """Indices of the designed inputs (names or indices; None: all)."""
    names = map_input_names(P)
    if inputs is None:
        return list(range(len(names)))
    if isinstance(inputs, (str, int)):
        inputs = (inputs,)
    idx = []
    for v in inputs:
        if isinstance(v, str):
            if v not in names:
                raise ValueError(f"design input {v!r} is not an input of the map ({', '.join(names)})")
            idx.append(names.index(v))
        elif isinstance(v, (int, np.integer)) and not isinstance(v, bool) and 0 <= v < len(names):
            idx.append(int(v))
        else:
            raise ValueError(f"design inputs must be input names ({', '.join(names)}) or indices "
                             f"0..{len(names) - 1}, got {v!r}")
    if not idx or len(set(idx)) != len(idx):
        raise ValueError(f"design inputs must be distinct and not empty, got {inputs!r}")
    return sorted(idx)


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

    def admissible(self, P: ReturnMap, x, u, ground=None) -> np.ndarray:
        """u clipped to the box, then each leg opened until its toe clears the ground by ``clearance``.

        ``ground``: the ground height under each leg's touchdown [m] (None: flat ground at 0); the
        clearance is measured above it (indicator − h_i)."""
        u = self.clip(u)
        if self.clearance is None:
            return u
        lo, hi = self.bounds(u.size)
        ind_f = _apex_functions(P.model)
        pv = _pv(P)
        if ground is None:
            g0 = np.zeros(u.size)
        else:                  # one height per leg: each input's is its flight leg's
            gl = np.broadcast_to(np.asarray(ground, float).reshape(-1), (P.model.nlegs,))
            g0 = np.array([0.0 if leg is None else gl[leg] for leg in _input_legs(P.model)])
        fixing = np.zeros(u.size, bool)
        for _ in range(40):
            h, dh = (np.asarray(v, float).ravel() for v in ind_f(x, u, pv))
            h = h - g0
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


@dataclass(frozen=True)
class RobotInputLimits:
    """Admissible controller vectors u = (γ_td, T, γ_sweep per leg) of the controlled robot.

    ``touchdown``: an :class:`InputLimits` for the touchdown angles (box and toe clearance, applied
    on the template's geometry, ``ControlledMap.template_map``). ``torque_max`` [N m]: upper bound
    of each sweep torque (None: the drive's reach, ``drive.max_hip_torque`` = i_max through the
    transmission, which :class:`~stridemap.robot.controller.BoundingController` refuses to exceed; a
    larger value is capped there); torques below 0 are clipped to 0 (T is the magnitude of the
    backward sweep torque). A sweep limit not behind its (new) touchdown angle while the leg has
    torque is moved to ``sweep_margin`` [rad] behind it.

    Example
    -------
    >>> lim = RobotInputLimits(torque_max=40.0)
    >>> lim.torque_max, lim.touchdown.clearance
    (40.0, 0.002)
    """

    touchdown: InputLimits = field(default_factory=InputLimits)
    torque_max: float | None = None
    sweep_margin: float = math.radians(1.0)

    def __post_init__(self):
        if not isinstance(self.touchdown, InputLimits):
            raise ValueError("touchdown must be an InputLimits (the touchdown-angle box and toe clearance)")
        t = self.torque_max
        if t is not None:
            if isinstance(t, bool) or not isinstance(t, (int, float)) or not (math.isfinite(t) and t > 0):
                raise ValueError(f"torque_max must be a positive torque [N m] or None (the drive's reach), got {t!r}")
            object.__setattr__(self, "torque_max", float(t))
        m = self.sweep_margin
        if isinstance(m, bool) or not isinstance(m, (int, float)) or not (0 < m < 0.5):
            raise ValueError(f"sweep_margin must be in (0, 0.5) rad, got {m!r}")

    def torque_bound(self, P) -> float:
        """The largest admissible torque of the map's drive [N m]."""
        reach = float(P.drive.max_hip_torque)
        return reach if self.torque_max is None else min(self.torque_max, reach)

    def admissible(self, P, x, u) -> np.ndarray:
        """u with the touchdown angles admissible, the torques in [0, :meth:`torque_bound`] and the
        sweep limits behind the touchdown angles."""
        u = np.array(u, dtype=float).reshape(-1)
        nl = P.nu
        if u.size != 3 * nl:
            raise ValueError(f"robot inputs must have {3 * nl} values ({', '.join(map_input_names(P))}), got {u.size}")
        u[:nl] = self.touchdown.admissible(P.template_map, x, u[:nl])
        u[nl:2 * nl] = np.clip(u[nl:2 * nl], 0.0, self.torque_bound(P))
        lo, hi = self.touchdown.bounds(nl)
        sw = np.clip(u[2 * nl:], lo, hi)
        bad = (u[nl:2 * nl] > 0) & ~(sw < u[:nl])
        sw[bad] = u[:nl][bad] - self.sweep_margin
        u[2 * nl:] = sw
        return u


def _default_limits(P):
    return InputLimits() if isinstance(P, ReturnMap) else RobotInputLimits()


def _check_limits(limits):
    if not isinstance(limits, (InputLimits, RobotInputLimits)):
        raise ValueError("limits must be an InputLimits (touchdown angles) or a RobotInputLimits (controlled robot)")


@dataclass(frozen=True)
class Controllability:
    """Controllability of a linear stride map Δx_{n+1} = A Δx_n + B Δu_n.

    ``rank``: numerical rank of the scaled controllability matrix C = [B, AB, …, A^{n−1}B]
    (singular values above ``rtol`` times the largest); ``singular_values``: those of C, relative
    to the largest; ``eigenvalues``: of A; ``pbh``: for each eigenvalue λ, the smallest singular
    value of [A − λI, B] in the scaled units (Popov–Belevitch–Hautus: 0 for a mode no input moves).
    Scaled units: states divided by ``state_scale``, inputs by ``input_scale``.
    """

    rank: int
    n: int
    singular_values: np.ndarray
    eigenvalues: np.ndarray
    pbh: np.ndarray

    @property
    def controllable(self) -> bool:
        return self.rank == self.n


def controllability(A, B, *, state_scale=None, input_scale=None, rtol: float = 1e-8) -> Controllability:
    """Rank and PBH margins of (A, B) in scaled units (see :class:`Controllability`).

    Example
    -------
    >>> import numpy as np
    >>> c = controllability(np.diag([2.0, 0.5]), np.array([[1.0], [0.0]]))
    >>> c.rank, c.controllable, np.round(c.pbh, 6).tolist()
    (1, False, [1.0, 0.0])
    """
    A, B = np.asarray(A, float), np.asarray(B, float)
    n = A.shape[0]
    if A.shape != (n, n) or B.ndim != 2 or B.shape[0] != n or not (np.isfinite(A).all() and np.isfinite(B).all()):
        raise ValueError(f"A must be a finite n x n and B a finite n x m matrix, got {A.shape}, {B.shape}")
    Sx = np.ones(n) if state_scale is None else np.asarray(state_scale, float).reshape(-1)
    Su = np.ones(B.shape[1]) if input_scale is None else np.asarray(input_scale, float).reshape(-1)
    if Sx.shape != (n,) or Su.shape != (B.shape[1],) or (Sx <= 0).any() or (Su <= 0).any():
        raise ValueError("state_scale and input_scale must be positive, one value per state / input")
    As, Bs = A * (1 / Sx)[:, None] * Sx[None, :], B * (1 / Sx)[:, None] * Su[None, :]
    C = np.hstack([np.linalg.matrix_power(As, k) @ Bs for k in range(n)])
    sv = np.linalg.svd(C, compute_uv=False)
    rel = sv / sv[0] if sv[0] > 0 else sv
    rank = int(np.sum(rel > rtol)) if sv[0] > 0 else 0
    lam = _sorted(np.linalg.eigvals(A))
    pbh = np.array([np.linalg.svd(np.hstack([As - z * np.eye(n), Bs]), compute_uv=False)[-1] for z in lam])
    return Controllability(rank=rank, n=n, singular_values=rel, eigenvalues=lam, pbh=pbh)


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
    limits; inputs: names of the inputs the design uses (None: all; the others stay at u*, zero
    rows of K, and B_design has only the designed columns).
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
    inputs: tuple | None = None

    def __post_init__(self):
        n, nu = self.state_ref.size, self.input_ref.size
        if self.gain.shape != (nu, n):
            raise ValueError(f"gain must be {nu}x{n} (inputs x states), got {self.gain.shape}")
        if not np.isfinite(self.gain).all():
            raise ValueError("gain must be finite")
        if self.design not in ("lqr", "place"):
            raise ValueError(f"design must be 'lqr' or 'place', got {self.design!r}")
        _check_limits(self.limits)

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


def _design_system(P: ReturnMap, state, touchdown, energy_level_design, idx=None):
    x = _as_state(P, state, "fixed-point state")
    u = _map_input(P, touchdown, "fixed-point input")
    s = P.evaluate(x, u, jacobian=True)
    B = s.B if idx is None else s.B[:, idx]
    gap = np.max(np.abs(s.next - x)) / max(1.0, np.abs(x).max())
    if gap > 1e-6:
        raise ValueError(f"(state, touchdown) is not a fixed point: max|P(x,u) - x| = {gap:.3g}; "
                         f"solve it first (stridemap.solvers.fixedpoint)")
    use_level = getattr(P, "passive", False) if energy_level_design is None else bool(energy_level_design)
    n = x.size
    if use_level:
        lev = energy_level(getattr(P, "template_map", P), x)
        Ab, Bb = lev.reduce(s.A, B)
        return x, u, s, Ab, Bb, lev.coordinates, lev.coordinate_map, lev.basis, True
    return x, u, s, s.A, B, tuple(P.model.state_names), np.eye(n), np.eye(n), False


def _full_gain(P, Kb, T, idx):
    """K in full coordinates: K̄ T in the designed rows, zero rows for the inputs held at u*."""
    if idx is None:
        return Kb @ T
    K = np.zeros((_n_inputs(P), T.shape[1]))
    K[idx] = Kb @ T
    return K


def _names(P, idx):
    return None if idx is None else tuple(map_input_names(P)[i] for i in idx)


def lqr(P: ReturnMap, state, touchdown, Q=None, R=None, *, limits: InputLimits | None = None,
        energy_level_design: bool | None = None, inputs=None) -> LinearController:
    """Discrete LQR at the fixed point (state, touchdown), on the energy level for a passive map.

    ``Q`` (m × m, symmetric PSD) weights the design coordinates z (``coordinates`` of the result:
    for Scout II θ, ẋ, θ̇), ``R`` (nu × nu, symmetric PD) the input deviations [rad⁻²].
    Defaults (Bryson's rule): Q = diag(1/s²) with s = 5 % of max(|z*_i|, 0.5) on each coordinate,
    R = diag(1/(5°)²).
    ``energy_level_design``: default True for a passive (conservative) map, False otherwise.
    ``P`` is any stride map (module docstring), ``touchdown`` its input vector at the fixed point
    (for :class:`~stridemap.robot.controlled.ControlledMap` the controller vector of a limit cycle);
    ``inputs``: the names (or indices) of the inputs the design uses, the others held at u*
    (default: all); R is then nd × nd for the nd designed inputs, and must be given when the
    inputs are not all angles (the default R is for touchdown angles of a ReturnMap).
    Raises ValueError for a non-stabilisable pair (no stabilising Riccati solution).
    """
    idx = None if inputs is None else _input_index(P, inputs)
    x, u, s, Ab, Bb, names, T, V, lev = _design_system(P, state, touchdown, energy_level_design, idx)
    m, nu = Ab.shape[0], Bb.shape[1]
    if Q is None:
        zs = T @ x
        Q = np.diag(1.0 / (0.05 * np.maximum(np.abs(zs), 0.5)) ** 2)
    if R is None:
        if not isinstance(P, ReturnMap):
            raise ValueError(f"give R ({nu} x {nu}) for the inputs {', '.join(_names(P, idx) or map_input_names(P))}: "
                             f"the default R = I/(5 deg)^2 is for touchdown angles only")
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
                            "angles: use the energy-level design" if getattr(P, "passive", False) and not lev else ""))
    return LinearController(
        model=P.model.name, state_ref=x, input_ref=u, gain=_full_gain(P, Kb, T, idx), design="lqr",
        coordinates=names, energy_level=lev, gain_reduced=Kb, coordinate_map=T, basis=V, A_design=Ab,
        B_design=Bb, open_loop_eigenvalues=_sorted(np.linalg.eigvals(Ab)), closed_loop_eigenvalues=_sorted(cl),
        Q=Q, R=R, riccati=S, limits=limits or _default_limits(P), inputs=_names(P, idx))


def place(P: ReturnMap, state, touchdown, poles, *, limits: InputLimits | None = None,
          energy_level_design: bool | None = None, inputs=None) -> LinearController:
    """Pole placement at the fixed point: eig(Ā − B̄K̄) = ``poles`` (m values, |p| < 1, complex
    ones in conjugate pairs, no pole repeated more than nu times). ``P``, ``inputs``: as for :func:`lqr`.

    Example
    -------
    >>> import numpy as np
    >>> from stridemap import ReturnMap
    >>> from stridemap.solvers.fixedpoint import fixed_touchdown
    >>> P = ReturnMap("scout2", compiled=False)
    >>> fp = fixed_touchdown(P, np.deg2rad([16, 12]), [0.38, 0, 1.4, 2.0944])
    >>> c = place(P, fp.state, fp.touchdown, [0.3, 0.2, 0.1])
    >>> np.round(np.sort(c.closed_loop_eigenvalues.real), 6).tolist()
    [0.1, 0.2, 0.3]
    """
    idx = None if inputs is None else _input_index(P, inputs)
    x, u, s, Ab, Bb, names, T, V, lev = _design_system(P, state, touchdown, energy_level_design, idx)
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
        model=P.model.name, state_ref=x, input_ref=u, gain=_full_gain(P, Kb, T, idx), design="place",
        coordinates=names, energy_level=lev, gain_reduced=Kb, coordinate_map=T, basis=V, A_design=Ab,
        B_design=Bb, open_loop_eigenvalues=_sorted(np.linalg.eigvals(Ab)), closed_loop_eigenvalues=_sorted(cl),
        poles=p, limits=limits or _default_limits(P), inputs=_names(P, idx))


def _sorted(w):
    w = np.asarray(w, complex)
    return w[np.argsort(-np.abs(w), kind="stable")]


# -- passive and deadbeat -------------------------------------------------------------------------------
@dataclass(frozen=True)
class PassiveController:
    """The open loop: constant inputs u* (the thesis's passive gait; on the controlled robot the
    fixed controller of the limit cycle).

    Example
    -------
    >>> PassiveController([0.28, 0.21]).input_ref.tolist()
    [0.28, 0.21]
    """

    input_ref: np.ndarray

    def __post_init__(self):
        u = np.asarray(self.input_ref, float).reshape(-1)
        if not np.isfinite(u).all():
            raise ValueError(f"input_ref must be finite (touchdown angles [rad], or a controller vector), "
                             f"got {self.input_ref}")
        object.__setattr__(self, "input_ref", u)

    def input(self, P: ReturnMap, x) -> np.ndarray:
        """u* (checked as the map's input: angles in (−90°, 90°) for a ReturnMap)."""
        return _map_input(P, self.input_ref, "input_ref")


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
        return deadbeat_input(P, x, self.state_ref, weights=self.weights, guess=self.input_ref,
                              limits=self.limits, tol=self.tol, maxiter=self.maxiter)

    def input(self, P: ReturnMap, x) -> np.ndarray:
        return self.solve(P, x).input


@dataclass(frozen=True)
class TerrainDeadbeatController(DeadbeatController):
    """The deadbeat controller with a terrain preview: it is told the ground heights h of the
    coming stride (one per leg, [m]) and chooses u over that ground.

    Target: the fixed point moved onto the terrain level ℓ = mean(h) — apex height y* + ℓ, the
    other states at x* — and then put on the robot's own energy level E(x_n) by solving the
    forward speed (:func:`project_to_energy_level`): the massless-leg template conserves energy
    and no touchdown angle can change it (Eq. 4.11), so after a step down of |Δ| the excess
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
        x = _as_state(P, x, "apex state")
        return deadbeat_input(P, x, self.target(P, x, ground), weights=self.weights, guess=self.input_ref,
                              limits=self.limits, tol=self.tol, maxiter=self.maxiter, ground=ground).input


# -- closed-loop iteration --------------------------------------------------------------------------------
@dataclass(frozen=True)
class ClosedLoopRun:
    """x_{n+1} = P(x_n, κ(x_n)) from x_0: states (k+1 × nx), inputs (k × nu); ``failure`` the
    error class name of the stride that failed (None if all ran) at stride ``failure_stride``
    with ``message``; ``converged_at``: first n with ‖(x_n − x*)/s‖∞ ≤ tol (None if never);
    ``ground``: the ground heights of every stride that ran (k × nu, [m]; None on flat ground)."""

    states: np.ndarray
    inputs: np.ndarray
    failure: str | None
    failure_stride: int | None
    message: str
    converged_at: int | None
    ground: np.ndarray | None = None

    @property
    def strides(self) -> int:
        """Strides completed."""
        return len(self.inputs)


def _ground_source(P: ReturnMap, ground, strides: int):
    """A function n, x ↦ the validated ground heights of stride n (nu values), or None (flat)."""
    if ground is None:
        return None
    if callable(ground):
        def at(n, x):
            return _as_heights(P, ground(n, x), f"ground({n}, x)")
        return at
    g = np.asarray(ground, dtype=float) if not isinstance(ground, (str, bytes)) else None
    if g is None or g.ndim not in (1, 2) or g.shape[0] < strides or (g.ndim == 2 and g.shape[1] not in (1, P.nu)):
        raise ValueError(f"ground must be None (flat), a callable ground(n, x) -> heights, or an array of "
                         f"at least strides = {strides} rows of 1 or {P.nu} heights [m] (one row per stride), "
                         f"got {getattr(g, 'shape', type(ground).__name__)}")
    rows = [_as_heights(P, g[n], f"ground[{n}]") for n in range(strides)]
    return lambda n, x: rows[n]


def _as_heights(P: ReturnMap, h, what) -> np.ndarray:
    """Ground heights of one stride: a number (all legs) or one per leg; finite, |h| < l0."""
    if isinstance(h, (bool, np.bool_)):
        raise ValueError(f"{what} must be ground heights [m], got {h!r}")
    try:
        a = np.asarray(h, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ValueError(f"{what} must be ground heights [m] (a number or one per leg), got {h!r}") from None
    if a.size == 1:
        a = np.full(P.nu, a[0])
    if a.size != P.nu:
        raise ValueError(f"{what} must be one height or {P.nu} (one per leg) [m], got {a.size}")
    return P._ground(a)


def simulate(P: ReturnMap, controller, x0, strides: int, *, target=None, tol: float = 1e-6,
             scale=None, stop_when_converged: bool = False, ground=None) -> ClosedLoopRun:
    """Iterate the closed-loop map ``strides`` times from ``x0``.

    ``P``: any stride map (module docstring; the controlled robot's ``ControlledMap`` included).
    ``controller``: any object with ``input(P, x) -> u`` (one value per map input; :class:`LinearController`,
    :class:`DeadbeatController`, :class:`PassiveController`). Convergence: ‖(x_n − target)/scale‖∞
    ≤ ``tol`` with ``target`` = the controller's ``state_ref`` by default and ``scale`` =
    max(|target|, 0.1) per state. A failing stride (StrideError, or an input/state leaving the
    admissible region: ValueError) ends the run and is recorded, not raised.

    ``ground`` (rough terrain): None — flat ground, exactly the map without the ground input;
    an array with one row per stride (at least ``strides`` rows) of one height (all legs) or one
    height per leg [m]; or a callable ``ground(n, x_n)`` returning them for stride n from apex
    x_n. Stride n is x_{n+1} = P(x_n, u_n; h_n) with h_n the ground height under each leg's
    touchdown (``ReturnMap.evaluate(..., ground=h_n)``); heights are absolute, like y, so a step
    of Δ from stride 0 on is ``ground=np.full(strides, Δ)``. A controller with a method
    ``input_on_ground(P, x, h)`` (:class:`TerrainDeadbeatController`) is given h_n (a terrain
    preview); any other controller is blind to it (``input(P, x)``). Bad heights raise ValueError.

    Example
    -------
    >>> import numpy as np
    >>> from stridemap import ReturnMap
    >>> P = ReturnMap("slip", compiled=False)
    >>> run = simulate(P, PassiveController(np.deg2rad([28.0])), [1.0, 7.0], 3, target=[1.0, 7.0])
    >>> run.states.shape, run.failure
    ((4, 2), None)
    >>> step = simulate(P, PassiveController(np.deg2rad([28.0])), [1.0, 7.0], 3, ground=[-0.05] * 3)
    >>> step.ground[:, 0].tolist(), step.failure
    ([-0.05, -0.05, -0.05], None)
    """
    x = _as_state(P, x0, "x0")
    if not (isinstance(strides, (int, np.integer)) and strides >= 0):
        raise ValueError(f"strides must be a non-negative integer, got {strides!r}")
    if ground is not None and not isinstance(P, ReturnMap):
        raise ValueError(f"ground: {type(P).__name__} has no terrain input; rough ground needs a ReturnMap")
    terrain = _ground_source(P, ground, int(strides))
    aware = terrain is not None and callable(getattr(controller, "input_on_ground", None))
    if target is None:
        target = getattr(controller, "state_ref", None)
    tgt = None if target is None else _as_state(P, target, "target")
    sc = None
    if tgt is not None:
        sc = np.maximum(np.abs(tgt), 0.1) if scale is None else np.asarray(scale, float)
    states, inputs, heights = [x], [], []
    failure, where, msg, conv = None, None, "", None

    def close(z):
        return tgt is not None and float(np.max(np.abs((z - tgt) / sc))) <= tol

    if close(x):
        conv = 0
    for n in range(int(strides)):
        if conv is not None and stop_when_converged:
            break
        h = None if terrain is None else terrain(n, states[-1])
        try:
            if h is None:
                u = controller.input(P, states[-1])
                xn = P(states[-1], u)
            else:
                u = controller.input_on_ground(P, states[-1], h) if aware else controller.input(P, states[-1])
                xn = P.evaluate(states[-1], u, jacobian=False, ground=h).next
        except (StrideError, ValueError, NoConvergenceError) as exc:
            failure, where, msg = type(exc).__name__, n, str(exc)
            break
        inputs.append(u)
        states.append(xn)
        if h is not None:
            heights.append(h)
        if conv is None and close(xn):
            conv = n + 1
        elif conv is not None and not close(xn):
            conv = None
    return ClosedLoopRun(states=np.array(states), inputs=np.array(inputs).reshape(-1, _n_inputs(P)),
                         failure=failure, failure_stride=where, message=msg, converged_at=conv,
                         ground=None if terrain is None else np.array(heights).reshape(-1, P.nu))
