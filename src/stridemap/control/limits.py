"""Input limits of a stride-to-stride law: the touchdown-angle box, the toe clearance, the robot's torques.

Every controller's output u = κ(x) is made admissible before the stride runs:

Touchdown angles (:class:`InputLimits`)
    u is clipped to a box [lower, upper] inside (−π/2, π/2) (leg angles from the vertical) and,
    where a leg's toe would start below the ground at the apex (a toe stub), its angle is opened
    until the toe clears by ``clearance`` metres: with the touchdown indicator of the massless leg
    at the start apex, h_i(x, u) = hip height − l0 cos γ_i (Eq. 2.48), measured above the ground
    height g_i under that leg, each violating angle takes Newton steps
    γ_i ← γ_i + (c − (h_i − g_i)) / (∂h_i/∂γ_i) (exact derivative, CasADi) until h_i − g_i = c
    or the box stops it.
The controlled robot (:class:`RobotInputLimits`)
    u = (γ_td, T, γ_sweep per leg): the touchdown angles as above on the template's geometry,
    the sweep torques clipped to [0, the drive's reach], and a sweep limit not behind its
    touchdown angle (while the leg has torque) moved behind it.

Any object with ``admissible(P, x, u) -> u`` serves as the limits of a law; :func:`default_limits`
picks the one for a map.

Example
-------
>>> import numpy as np
>>> from stridemap import ReturnMap
>>> P = ReturnMap("scout2", compiled=False)
>>> u = InputLimits().admissible(P, [0.30, 0.0, 1.4, 2.5], np.deg2rad([2.0, 1.0]))   # low apex: toes stub
>>> bool(np.all(np.abs(u) > np.deg2rad([2.0, 1.0])))
True
"""
from __future__ import annotations

import math
import threading
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from ..core.returnmap import ReturnMap
from .protocol import HALF_PI, map_input_names, parameter_vector, touchdown_map

__all__ = ["InputLimits", "RobotInputLimits", "default_limits", "check_limits"]


# -- the touchdown indicators at the start apex (CasADi, exact derivatives in the inputs) ------------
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
        """(lower, upper): the box as two arrays of ``nu`` values [rad] (ValueError if the limits
        have another number of values)."""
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
        pv = parameter_vector(P)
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


def default_limits(P):
    """The limits a law uses when none are given: :class:`InputLimits` for a
    :class:`~stridemap.core.returnmap.ReturnMap`, :class:`RobotInputLimits` for any other map."""
    return InputLimits() if touchdown_map(P) else RobotInputLimits()


def check_limits(limits):
    """Raise ValueError unless ``limits`` is an :class:`InputLimits` or a :class:`RobotInputLimits`."""
    if not isinstance(limits, (InputLimits, RobotInputLimits)):
        raise ValueError("limits must be an InputLimits (touchdown angles) or a RobotInputLimits (controlled robot)")

