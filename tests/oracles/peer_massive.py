"""Independent scipy implementation of the massive-leg hopper ("the massive peer").

A test oracle: plain numpy/scipy, written from the physics of the massive-leg hopper (a planar
torso on one telescoping leg with mass, a hip servo in flight, a mechanical stop at the rest
length) and sharing no code with ``stridemap`` or ``generated/``. Everything is derived by hand
below, from the positions of the bodies; tests/oracles/test_peer_massive_self.py re-derives the
equations of motion from the Lagrangian with sympy and checks them against this file.

Model
-----
Generalized coordinates ``q = (x, y, theta, phi, l)``; ``gamma = theta + phi`` the absolute leg
angle from the vertical (toe ahead of the hip for ``gamma > 0``), ``theta > 0`` nose up.

* torso: mass ``m``, pitch inertia ``I`` about its centre of mass ``C = (x, y)``; torso axis
  ``b_y = (-sin theta, cos theta)``, hip ``H = C - d b_y``.
* leg unit vector ``e = (sin gamma, -cos gamma)`` (hip to toe), its normal
  ``n = de/dgamma = (cos gamma, sin gamma)``; toe ``T = H + l e``.
* upper leg: mass ``mu``, inertia ``Iu``, centre ``Pu = H + ru e``; lower leg: mass ``mf``,
  inertia ``If``, centre ``Pf = H + (l - cf) e``; both turn at ``gamma_dot``.
* spring ``V_s = k (l0 - l)^2 / 2`` and damper force ``-b l_dot`` on ``l``; stop ``l <= l0``.
* hip torque ``tau`` on ``phi``: flight ``tau = kp (gamma_ref - gamma) - kd gamma_dot``,
  stance ``tau = tau_st``.

Equations of motion (d'Alembert / Kane with the generalized speeds ``q_dot``). A point
``P = H + r e`` (``r`` = ``ru``, ``l - cf`` or ``l``) has the Jacobian ``J_P = dP/dq``, 2 x 5,
with the columns

    dP/dx = (1, 0),  dP/dy = (0, 1),  dP/dtheta = d a + r n,  dP/dphi = r n,  dP/dl = s e,

``a = (cos theta, sin theta) = -db_y/dtheta`` and ``s = dr/dl`` (0 for the upper leg, 1 for the
lower leg and the toe); its acceleration is ``P_dd = J_P q_dd + c_P`` with the velocity-product
("bias") term

    c_P = d theta_dot^2 b_y + 2 r_dot gamma_dot n - r gamma_dot^2 e        (r_dot = s l_dot).

With the bodies' angular rates ``theta_dot = w_t . q_dot`` and ``gamma_dot = w_g . q_dot``
(``w_t = (0,0,1,0,0)``, ``w_g = (0,0,1,1,0)``, constant), virtual work gives

    M q_dd + h = Q,
    M = m J_C^T J_C + mu J_u^T J_u + mf J_f^T J_f + I w_t w_t^T + (Iu + If) w_g w_g^T,
    h = mu J_u^T c_u + mf J_f^T c_f                       (c_C = 0: the torso's centre is (x, y)),
    Q = sum_i m_i J_i^T (0, -g) + (k (l0 - l) - b l_dot) e_l + tau e_phi,

the sums over the torso's centre C, the upper leg's Pu and the lower leg's Pf (the gravity
term is ``-dV_g/dq``); ``Tk = q_dot^T M q_dot / 2`` and
``V = g (m y + mu Pu_y + mf Pf_y) + k (l0 - l)^2 / 2``.

Modes: ``L`` (the stop holds ``l = l0``: ``l_dd = 0`` and the other four rows of ``M q_dd = Q - h``
are solved), ``S`` (toe pinned: the KKT system ``[[M, -J_T^T], [J_T, 0]] [q_dd; lam] =
[Q - h; -c_T]``, ``lam`` the ground force on the toe), ``F`` (free: ``M q_dd = Q - h``).
Impacts solve the KKT systems of the spec: touchdown ``[[M, -J_T^T], [J_T, 0]] [q_dot+; Lam] =
[M q_dot-; 0]``, stop ``[[M, -e_l], [e_l^T, 0]] [q_dot+; Lam] = [M q_dot-; 0]``.

The stride runs apex -> touchdown -> (stop | liftoff -> stop) -> apex with ``solve_ivp``
(DOP853, one call per mode, event functions with ``direction = -1``); the work integrals
``W_hip = int tau phi_dot dt`` and ``W_damp = int b l_dot^2 dt`` are two extra ODE states.

Choices where the specification is open
---------------------------------------
1. Event names: ``"touchdown"``, ``"stop"`` (the stop impact, from stance (3a) or from free
   flight (3b)), ``"liftoff"`` (3b, the normal force ``lam_y`` crossing zero; no jump) and
   ``"apex"``. ``losses`` has the keys ``"touchdown"`` and ``"stop"``.
2. Times in ``events`` are measured from the start of the stride (the apex, ``t = 0``).
3. A fault ends the stride: ``fault`` is one of ``"stop at touchdown"`` (``l_dot+ > 0`` after
   the toe impact), ``"toe stays on the ground"`` (toe's ``v_y <= 0`` after the stance stop
   impact), ``"torso on the ground"`` (torso centre ``y`` crosses 0, any mode),
   ``"retouch"`` (``T_y`` crosses 0 in L or F after the lift-off; in F with the current ``l``,
   in L with ``l = l0``) and ``"t_max"`` (no apex within 4 s of the start). On a fault
   ``next`` is ``None``; ``events`` holds the events up to and including the fault (as
   ``(fault, time)``) and the work and energy entries are those at the fault.
4. The stop impact from F (3b) checks nothing (the toe is already off the ground).
5. ``lam_y`` is not checked at the start of stance: if it were negative right after the
   touchdown impact, the lift-off event (a ``+ -> -`` crossing) would not fire at ``t = 0``.
   ``stride`` reports the normal force just after the touchdown as ``lam_y_td`` (an extra key)
   so a caller can check it.
6. The apex is the ``+ -> -`` crossing of the torso's ``y_dot`` in mode L after the lift-off
   (the leg's centre of mass is not used). The touchdown is only looked for before any stance,
   the apex only after the lift-off; the torso's ``y = 0`` is watched in every mode.
7. Extra keys: ``x_toe``, ``x_end`` (the distance travelled), ``t_end``, ``mode_sequence``,
   ``lam_y_td``, ``drift`` (the toe-constraint violation ``max |T - T_td|`` at the end of the
   stance: the drift of the acceleration-level constraint, ~1e-13 m) and ``impact_states``
   (``{name: (q, q_dot-, q_dot+)}`` at each impact).
8. ``jacobians``: ``A = dnext/ds`` (6 x 6), ``B = dnext/d(gamma_ref, tau_st, kp)`` (6 x 3),
   central differences with the absolute step ``h`` in every variable.
9. After the lift-off (3b) the toe leaves the ground tangentially: its height grows like
   ``t^3`` (``lam_y`` is continuous, so the toe's vertical velocity and acceleration are both
   zero at the lift-off), and ``T_y`` as the re-touch indicator in F fires spuriously on
   integration noise (Radau and LSODA do, ~1e-7 s after the lift-off). In F the re-touch
   indicator is therefore ``T_y + RETOUCH_CLEARANCE`` (1e-9 m): positive at the lift-off, a
   re-touch is reported when the toe sinks 1 nm below the ground (a toe that starts at the
   ground and goes down is caught; one that rises clear of it is not falsely stopped). In L
   after the stop the toe leaves with a finite upward velocity and the indicator is ``T_y``
   itself.

Every angle is in radians, every rate in rad/s.
"""

from __future__ import annotations

import math
from typing import Mapping

import numpy as np
from scipy.integrate import solve_ivp

__all__ = [
    "DEFAULTS",
    "SECTION",
    "EXAMPLE",
    "EXAMPLE_CLEAR",
    "T_MAX",
    "RETOUCH_CLEARANCE",
    "params_with",
    "scaled",
    "points",
    "mass_matrix",
    "bias",
    "generalized_forces",
    "energy",
    "kinetic_energy",
    "potential_energy",
    "toe_jacobian",
    "toe_bias",
    "flight_torque",
    "accelerations",
    "impact_touchdown",
    "impact_stop",
    "linear_momentum",
    "angular_momentum",
    "stride",
    "jacobians",
    "massless_stride",
]

#: The spec's parameters (SI units).
DEFAULTS: dict[str, float] = {
    "m": 80.0, "I": 7.2, "d": 0.1, "l0": 1.0, "k": 20000.0, "b": 0.0, "g": 9.81,
    "mu": 1.0, "Iu": 0.02, "ru": 0.3, "mf": 0.5, "If": 0.01, "cf": 0.2,
    "kp": 300.0, "kd": 15.0, "tau_st": 0.0,
}

#: Names of the section state, in order.
SECTION = ("y", "theta", "phi", "xdot", "thetadot", "phidot")

#: The spec's example point: (section state, gamma_ref). Its stride ends in a re-touch: the hip
#: is l0 above the ground at the apex, and the servo swings the locked leg forward through the
#: vertical soon after the stop, the toe reaching 2.6 cm below the ground.
EXAMPLE = (np.array([1.1, 0.0, math.radians(22.0), 4.5, 0.07, -0.07]), math.radians(22.0))

#: The example point with the apex at y = 1.3 m: the toe clears the ground and the stride
#: reaches the next apex.
EXAMPLE_CLEAR = (np.array([1.3, 0.0, math.radians(22.0), 4.5, 0.07, -0.07]), math.radians(22.0))

T_MAX = 4.0

#: In F the toe leaves the ground tangentially (``T_y ~ t^3`` after ``lam_y`` crosses 0), so the
#: re-touch indicator there is ``T_y + RETOUCH_CLEARANCE``: it fires when the toe sinks 1 nm below
#: the ground (choice 9 of the module docstring).
RETOUCH_CLEARANCE = 1e-9


def params_with(params: Mapping[str, float] | None = None, **overrides: float) -> dict[str, float]:
    """The defaults updated with ``params`` and ``overrides``; unknown names are refused.

    >>> params_with(b=10.0)["b"], params_with()["k"]
    (10.0, 20000.0)
    """
    p = dict(DEFAULTS)
    for src in (params or {}), overrides:
        for key, val in src.items():
            if key not in DEFAULTS:
                raise KeyError(f"unknown parameter {key!r}")
            p[key] = float(val)
    return p


def scaled(eps: float, params: Mapping[str, float] | None = None) -> dict[str, float]:
    """The parameters with the leg's masses, inertias and servo gains (mu, Iu, mf, If, kp, kd) times ``eps``."""
    p = params_with(params)
    for key in ("mu", "Iu", "mf", "If", "kp", "kd"):
        p[key] *= eps
    return p


# ---------------------------------------------------------------------------
# Kinematics
# ---------------------------------------------------------------------------


def _unit_vectors(theta, gamma):
    a = np.array([math.cos(theta), math.sin(theta)])        # -d b_y / d theta
    by = np.array([-math.sin(theta), math.cos(theta)])      # torso axis
    e = np.array([math.sin(gamma), -math.cos(gamma)])       # hip -> toe
    n = np.array([math.cos(gamma), math.sin(gamma)])        # d e / d gamma
    return a, by, e, n


def _leg_point(q, qdot, p, r, s):
    """Position, Jacobian (2 x 5) and bias acceleration of ``H + r e`` with ``dr/dl = s``."""
    x, y, theta, phi, l = q
    d = p["d"]
    a, by, e, n = _unit_vectors(theta, theta + phi)
    pos = np.array([x, y]) - d * by + r * e
    J = np.zeros((2, 5))
    J[:, 0] = (1.0, 0.0)
    J[:, 1] = (0.0, 1.0)
    J[:, 2] = d * a + r * n
    J[:, 3] = r * n
    J[:, 4] = s * e
    if qdot is None:
        return pos, J, None
    thd, gd, ld = qdot[2], qdot[2] + qdot[3], qdot[4]
    c = d * thd**2 * by + 2.0 * s * ld * gd * n - r * gd**2 * e
    return pos, J, c


def points(q, p):
    """Positions of the torso's centre C, hip H, upper-leg centre Pu, lower-leg centre Pf and toe T.

    >>> pts = points([0.0, 1.1, 0.0, 0.0, 1.0], DEFAULTS)
    >>> [round(float(v), 12) for v in (pts["H"][1], pts["Pu"][1], pts["Pf"][1], pts["T"][1])]
    [1.0, 0.7, 0.2, 0.0]
    """
    q = np.asarray(q, float)
    l = q[4]
    return {
        "C": q[:2].copy(),
        "H": _leg_point(q, None, p, 0.0, 0.0)[0],
        "Pu": _leg_point(q, None, p, p["ru"], 0.0)[0],
        "Pf": _leg_point(q, None, p, l - p["cf"], 1.0)[0],
        "T": _leg_point(q, None, p, l, 1.0)[0],
    }


_W_THETA = np.array([0.0, 0.0, 1.0, 0.0, 0.0])
_W_GAMMA = np.array([0.0, 0.0, 1.0, 1.0, 0.0])


def _bodies(q, qdot, p):
    """(mass, Jacobian, bias) of the three point masses: torso centre, upper leg, lower leg."""
    l = q[4]
    JC = np.zeros((2, 5))
    JC[0, 0] = JC[1, 1] = 1.0
    _, Ju, cu = _leg_point(q, qdot, p, p["ru"], 0.0)
    _, Jf, cf = _leg_point(q, qdot, p, l - p["cf"], 1.0)
    return [(p["m"], JC, None if qdot is None else np.zeros(2)), (p["mu"], Ju, cu), (p["mf"], Jf, cf)]


def mass_matrix(q, params=None):
    """The mass matrix ``M(q)`` (5 x 5) of ``Tk = q_dot^T M q_dot / 2``.

    ``M = sum_i m_i J_i^T J_i + I w_t w_t^T + (Iu + If) w_g w_g^T`` over the torso's centre, the
    upper leg's and the lower leg's centres of mass. In closed form (``rf = l - cf``):
    ``M_xx = M_yy = m + mu + mf``, ``M_ll = mf``, ``M_phiphi = Iu + If + mu ru^2 + mf rf^2``,
    ``M_thetal = mf d sin phi``, ``M_phil = 0``, ...

    >>> M = mass_matrix([0.0, 1.1, 0.0, 0.0, 1.0])
    >>> float(M[0, 0]), float(M[4, 4]), round(float(M[3, 3]), 12), float(M[3, 4])
    (81.5, 0.5, 0.44, 0.0)
    """
    p = _p(params)
    q = np.asarray(q, float)
    M = np.zeros((5, 5))
    for mass, J, _ in _bodies(q, None, p):
        M += mass * J.T @ J
    M += p["I"] * np.outer(_W_THETA, _W_THETA) + (p["Iu"] + p["If"]) * np.outer(_W_GAMMA, _W_GAMMA)
    return M


def _complete(params):
    return all(key in params for key in DEFAULTS)


def _p(params):
    return params if params is not None and _complete(params) else params_with(params)


def bias(q, qdot, params=None):
    """The velocity-product term ``h(q, q_dot) = sum_i m_i J_i^T c_i`` of ``M q_dd + h = Q``."""
    p = _p(params)
    q, qdot = np.asarray(q, float), np.asarray(qdot, float)
    h = np.zeros(5)
    for mass, J, c in _bodies(q, qdot, p):
        h += mass * J.T @ c
    return h


def generalized_forces(q, qdot, tau, params=None):
    """Applied generalized forces: gravity, spring and damper on ``l``, hip torque ``tau`` on ``phi``.

    ``Q = sum_i m_i J_i^T (0, -g) + (k (l0 - l) - b l_dot) e_l + tau e_phi``.
    """
    p = _p(params)
    q, qdot = np.asarray(q, float), np.asarray(qdot, float)
    Q = np.zeros(5)
    grav = np.array([0.0, -p["g"]])
    for mass, J, _ in _bodies(q, None, p):
        Q += mass * J.T @ grav
    Q[4] += p["k"] * (p["l0"] - q[4]) - p["b"] * qdot[4]
    Q[3] += tau
    return Q


def toe_jacobian(q, params=None):
    """``J_c = dT/dq`` (2 x 5), the toe's Jacobian."""
    p = _p(params)
    q = np.asarray(q, float)
    return _leg_point(q, None, p, q[4], 1.0)[1]


def toe_bias(q, qdot, params=None):
    """``J_c_dot q_dot``: the toe's acceleration at ``q_dd = 0``."""
    p = _p(params)
    q, qdot = np.asarray(q, float), np.asarray(qdot, float)
    return _leg_point(q, qdot, p, q[4], 1.0)[2]


def kinetic_energy(q, qdot, params=None):
    """``Tk = q_dot^T M(q) q_dot / 2``."""
    qdot = np.asarray(qdot, float)
    return 0.5 * float(qdot @ mass_matrix(q, _p(params)) @ qdot)


def potential_energy(q, params=None):
    """``V = g (m y + mu Pu_y + mf Pf_y) + k (l0 - l)^2 / 2``."""
    p = _p(params)
    pts = points(q, p)
    return float(p["g"] * (p["m"] * pts["C"][1] + p["mu"] * pts["Pu"][1] + p["mf"] * pts["Pf"][1])
            + 0.5 * p["k"] * (p["l0"] - q[4]) ** 2)


def energy(q, qdot, params=None):
    """Total mechanical energy ``E = Tk + V``.

    >>> round(energy([0.0, 1.1, 0.0, 0.0, 1.0], [4.5, 0.0, 0.0, 0.0, 0.0]), 9)
    1696.3155
    """
    p = _p(params)
    return kinetic_energy(q, qdot, p) + potential_energy(q, p)


def linear_momentum(q, qdot, params=None):
    """Total linear momentum ``sum_i m_i J_i q_dot`` (2,)."""
    p = _p(params)
    q, qdot = np.asarray(q, float), np.asarray(qdot, float)
    return sum(mass * (J @ qdot) for mass, J, _ in _bodies(q, None, p))


def angular_momentum(q, qdot, point, params=None):
    """Angular momentum of the whole system about a fixed ``point`` (z component).

    ``sum_i m_i (r_i - point) x v_i + I theta_dot + (Iu + If) gamma_dot``.
    """
    p = _p(params)
    q, qdot = np.asarray(q, float), np.asarray(qdot, float)
    pts = points(q, p)
    centres = (pts["C"], pts["Pu"], pts["Pf"])
    total = p["I"] * qdot[2] + (p["Iu"] + p["If"]) * (qdot[2] + qdot[3])
    for (mass, J, _), r in zip(_bodies(q, None, p), centres):
        v = J @ qdot
        rel = r - np.asarray(point, float)
        total += mass * (rel[0] * v[1] - rel[1] * v[0])
    return float(total)


# ---------------------------------------------------------------------------
# Dynamics in each mode, impacts
# ---------------------------------------------------------------------------


def flight_torque(q, qdot, gamma_ref, p):
    """The flight servo ``tau = kp (gamma_ref - gamma) - kd gamma_dot``."""
    return p["kp"] * (gamma_ref - (q[2] + q[3])) - p["kd"] * (qdot[2] + qdot[3])


def accelerations(mode, q, qdot, tau, params=None):
    """``(q_dd, lam)`` in mode ``"L"``, ``"S"`` or ``"F"``; ``lam`` is the toe's ground force in S, else None.

    L: ``l_dd = 0`` and rows x, y, theta, phi of ``M q_dd = Q - h``. S: the KKT system with the
    toe pinned. F: ``M q_dd = Q - h``.
    """
    p = _p(params)
    q, qdot = np.asarray(q, float), np.asarray(qdot, float)
    M = mass_matrix(q, p)
    rhs = generalized_forces(q, qdot, tau, p) - bias(q, qdot, p)
    if mode == "L":
        qdd = np.zeros(5)
        qdd[:4] = np.linalg.solve(M[:4, :4], rhs[:4])
        return qdd, None
    if mode == "F":
        return np.linalg.solve(M, rhs), None
    if mode == "S":
        J = toe_jacobian(q, p)
        K = np.zeros((7, 7))
        K[:5, :5] = M
        K[:5, 5:] = -J.T
        K[5:, :5] = J
        sol = np.linalg.solve(K, np.concatenate([rhs, -toe_bias(q, qdot, p)]))
        return sol[:5], sol[5:]
    raise ValueError(f"unknown mode {mode!r}")


def impact_touchdown(q, qdot_minus, params=None):
    """Plastic toe impact, stop released: ``M (q_dot+ - q_dot-) = J_c^T Lam``, ``J_c q_dot+ = 0``.

    Returns ``(q_dot+, Lam)``; ``Lam`` is the impulse of the ground on the toe.
    """
    p = _p(params)
    M = mass_matrix(q, p)
    J = toe_jacobian(q, p)
    K = np.zeros((7, 7))
    K[:5, :5] = M
    K[:5, 5:] = -J.T
    K[5:, :5] = J
    sol = np.linalg.solve(K, np.concatenate([M @ np.asarray(qdot_minus, float), np.zeros(2)]))
    return sol[:5], sol[5:]


def impact_stop(q, qdot_minus, params=None):
    """Plastic stop impact, toe free: ``M (q_dot+ - q_dot-) = s_l^T Lam``, ``s_l q_dot+ = 0``, ``s_l = e_l``.

    Returns ``(q_dot+, Lam)``.
    """
    p = _p(params)
    M = mass_matrix(q, p)
    K = np.zeros((6, 6))
    K[:5, :5] = M
    K[4, 5] = -1.0
    K[5, 4] = 1.0
    sol = np.linalg.solve(K, np.concatenate([M @ np.asarray(qdot_minus, float), [0.0]]))
    return sol[:5], sol[5]


# ---------------------------------------------------------------------------
# The stride
# ---------------------------------------------------------------------------


def _rhs(mode, stance, gamma_ref, p):
    def f(t, z):
        q, qdot = z[:5], z[5:10]
        tau = p["tau_st"] if stance else flight_torque(q, qdot, gamma_ref, p)
        qdd, _ = accelerations(mode, q, qdot, tau, p)
        return np.concatenate([qdot, qdd, [tau * qdot[3], p["b"] * qdot[4] ** 2]])
    return f


def _event(fun):
    fun.terminal = True
    fun.direction = -1
    return fun


def _toe_height(z, p, l=None):
    q = z[:5]
    ll = q[4] if l is None else l
    return q[1] - p["d"] * math.cos(q[2]) - ll * math.cos(q[2] + q[3])


def _segment(mode, stance, z0, t0, events, gamma_ref, p, rtol, atol, method):
    """Integrate one mode from ``(t0, z0)``; returns ``(name, t, z)`` of the first event, or ``("t_max", ...)``."""
    names = list(events)
    funcs = [_event(events[n]) for n in names]
    sol = solve_ivp(_rhs(mode, stance, gamma_ref, p), (t0, T_MAX), z0, method=method,
                    events=funcs, rtol=rtol, atol=atol)
    if sol.status == -1:
        raise RuntimeError(f"integration failed in mode {mode}: {sol.message}")
    hits = [(sol.t_events[i][0], names[i], sol.y_events[i][0])
            for i in range(len(names)) if len(sol.t_events[i])]
    if not hits:
        return "t_max", sol.t[-1], sol.y[:, -1]
    t, name, z = min(hits, key=lambda h: h[0])
    return name, t, np.array(z)


def stride(s, gamma_ref, params=None, rtol=1e-12, atol=1e-12, method="DOP853"):
    """One apex-to-apex stride of the massive-leg hopper.

    Parameters
    ----------
    s : array_like, shape (6,)
        Section state ``(y, theta, phi, xdot, thetadot, phidot)`` at the apex (``x = 0``,
        ``l = l0``, ``l_dot = 0``, ``y_dot = 0``).
    gamma_ref : float
        The flight servo's absolute leg-angle reference (rad).
    params : mapping, optional
        Overrides of :data:`DEFAULTS`.
    rtol, atol : float
        solve_ivp tolerances; ``method`` its integrator (DOP853 by default).

    Returns
    -------
    dict
        ``next`` (the section state at the next apex, or None on a fault), ``events``
        (``[(name, t), ...]``), ``gamma_td``, ``losses`` (``{"touchdown": dE, "stop": dE}``),
        ``W_hip``, ``W_damp``, ``E_start``, ``E_end``, ``fault`` and the extra keys of the
        module's choice 7.
    """
    p = _p(params)
    s = np.asarray(s, float)
    y, theta, phi, xdot, thd, phd = s
    z = np.array([0.0, y, theta, phi, p["l0"], xdot, 0.0, thd, phd, 0.0, 0.0, 0.0])
    out = {"next": None, "events": [], "gamma_td": None, "losses": {}, "W_hip": 0.0, "W_damp": 0.0,
           "E_start": float(energy(z[:5], z[5:10], p)), "E_end": None, "fault": None, "x_toe": None,
           "x_end": None, "t_end": None, "mode_sequence": [], "lam_y_td": None, "drift": None,
           "impact_states": {}}
    ground = lambda t, z: z[1]                                   # noqa: E731

    def finish(name, t, z, fault=None):
        out["events"].append((name, float(t)))
        out["W_hip"], out["W_damp"] = float(z[10]), float(z[11])
        out["E_end"] = float(energy(z[:5], z[5:10], p))
        out["t_end"], out["x_end"] = float(t), float(z[0])
        out["fault"] = fault
        return out

    faults = {"ground": "torso on the ground", "retouch": "retouch", "t_max": "t_max"}

    # 1-2. locked flight until touchdown
    out["mode_sequence"].append("L")
    name, t, z = _segment("L", False, z, 0.0, {
        "touchdown": lambda t, z: _toe_height(z, p, p["l0"]), "ground": ground},
        gamma_ref, p, rtol, atol, method)
    if name != "touchdown":
        return finish(name, t, z, faults[name])
    q = z[:5]
    qdot_plus, _ = impact_touchdown(q, z[5:10], p)
    out["losses"]["touchdown"] = kinetic_energy(q, z[5:10], p) - kinetic_energy(q, qdot_plus, p)
    out["impact_states"]["touchdown"] = (q.copy(), z[5:10].copy(), qdot_plus.copy())
    out["gamma_td"] = float(q[2] + q[3])
    toe = points(q, p)["T"]
    out["x_toe"] = float(toe[0])
    z = z.copy()
    z[5:10] = qdot_plus
    out["events"].append(("touchdown", float(t)))
    if qdot_plus[4] > 0.0:
        return finish("stop at touchdown", t, z, "stop at touchdown")
    out["lam_y_td"] = float(accelerations("S", q, qdot_plus, p["tau_st"], p)[1][1])

    # 3. stance until the stop (3a) or the lift-off (3b)
    out["mode_sequence"].append("S")

    def normal_force(t, z):
        return accelerations("S", z[:5], z[5:10], p["tau_st"], p)[1][1]

    name, t, z = _segment("S", True, z, t, {
        "stop": lambda t, z: p["l0"] - z[4], "liftoff": normal_force, "ground": ground},
        gamma_ref, p, rtol, atol, method)
    if name not in ("stop", "liftoff"):
        return finish(name, t, z, faults[name])
    out["drift"] = float(np.max(np.abs(points(z[:5], p)["T"] - np.array([out["x_toe"], 0.0]))))
    if name == "liftoff":
        out["events"].append(("liftoff", float(t)))
        out["mode_sequence"].append("F")
        name, t, z = _segment("F", False, z, t, {
            "stop": lambda t, z: p["l0"] - z[4],
            "retouch": lambda t, z: _toe_height(z, p) + RETOUCH_CLEARANCE,
            "ground": ground}, gamma_ref, p, rtol, atol, method)
        if name != "stop":
            return finish(name, t, z, faults[name])
        from_stance = False
    else:
        from_stance = True
    q = z[:5]
    qdot_plus, _ = impact_stop(q, z[5:10], p)
    out["losses"]["stop"] = kinetic_energy(q, z[5:10], p) - kinetic_energy(q, qdot_plus, p)
    out["impact_states"]["stop"] = (q.copy(), z[5:10].copy(), qdot_plus.copy())
    z = z.copy()
    z[4] = p["l0"]                      # the event put l at l0 to the root finder's precision
    z[5:10] = qdot_plus
    z[9] = 0.0
    out["events"].append(("stop", float(t)))
    if from_stance and (toe_jacobian(q, p) @ qdot_plus)[1] <= 0.0:
        return finish("toe stays on the ground", t, z, "toe stays on the ground")

    # 4. locked flight until the apex
    out["mode_sequence"].append("L")
    name, t, z = _segment("L", False, z, t, {
        "apex": lambda t, z: z[6], "retouch": lambda t, z: _toe_height(z, p, p["l0"]),
        "ground": ground}, gamma_ref, p, rtol, atol, method)
    if name != "apex":
        return finish(name, t, z, faults[name])
    finish("apex", t, z)
    out["next"] = np.array([z[1], z[2], z[3], z[5], z[7], z[8]])
    return out


def jacobians(s, gamma_ref, params=None, h=1e-6, **kw):
    """``(A, B)`` of the stride map by central differences with step ``h``.

    ``A = d next / d s`` (6 x 6); ``B = d next / d (gamma_ref, tau_st, kp)`` (6 x 3).
    """
    p = _p(params)
    s = np.asarray(s, float)

    def nxt(s_, g_, p_):
        r = stride(s_, g_, p_, **kw)
        if r["fault"] is not None:
            raise RuntimeError(f"fault {r['fault']!r} in a finite-difference stride")
        return r["next"]

    A = np.zeros((6, 6))
    for j in range(6):
        dp, dm = s.copy(), s.copy()
        dp[j] += h
        dm[j] -= h
        A[:, j] = (nxt(dp, gamma_ref, p) - nxt(dm, gamma_ref, p)) / (2 * h)
    B = np.zeros((6, 3))
    B[:, 0] = (nxt(s, gamma_ref + h, p) - nxt(s, gamma_ref - h, p)) / (2 * h)
    for j, key in enumerate(("tau_st", "kp"), start=1):
        pp, pm = dict(p), dict(p)
        pp[key] += h
        pm[key] -= h
        B[:, j] = (nxt(s, gamma_ref, pp) - nxt(s, gamma_ref, pm)) / (2 * h)
    return A, B


# ---------------------------------------------------------------------------
# The massless monopod: the limit mu, Iu, mf, If, kp, kd -> 0
# ---------------------------------------------------------------------------


def _massless_rhs(stance, x_toe, p):
    m, I, d, l0, k, b, g, tau = (p[n] for n in ("m", "I", "d", "l0", "k", "b", "g", "tau_st"))

    def f(t, z):
        x, y, th, xd, yd, thd = z
        acc = np.array([0.0, -g, 0.0])
        if stance:
            Hx, Hy = x + d * math.sin(th), y - d * math.cos(th)
            u, v = x_toe - Hx, Hy                   # toe - hip = l (sin gamma, -cos gamma)
            l = math.hypot(u, v)
            e = np.array([u, -v]) / l
            n = np.array([v, u]) / l                # (cos gamma, sin gamma)
            dH = np.array([[1.0, 0.0, d * math.cos(th)], [0.0, 1.0, d * math.sin(th)]])
            dl = -e @ dH                            # dl/dq,   q = (x, y, theta)
            dgamma = -(n @ dH) / l                  # dgamma/dq
            dphi = dgamma - np.array([0.0, 0.0, 1.0])
            ldot = dl @ np.array([xd, yd, thd])
            Q = (k * (l0 - l) - b * ldot) * dl + tau * dphi
            acc = acc + Q / np.array([m, m, I])
        return np.concatenate([[xd, yd, thd], acc])
    return f


def massless_stride(s, gamma_ref, params=None, rtol=1e-12, atol=1e-12):
    """One stride of the massless monopod (torso on a massless spring leg), apex to apex.

    The torso (m, I) with the hip at ``C - d b_y``; in flight the massless leg is held at the
    absolute angle ``gamma_ref`` (no torque on the torso); touchdown when the hip's height
    falls to ``l0 cos gamma_ref``, the toe placed at ``H_x + l0 sin gamma_ref``; in stance the
    leg's length and angle follow from the pinned toe and the torso feels
    ``Q = (k (l0 - l) - b l_dot) dl/dq + tau_st dphi/dq`` (``phi = gamma - theta``);
    lift-off when ``l`` returns to ``l0``; apex at the ``+ -> -`` crossing of ``y_dot``.

    Parameters
    ----------
    s : array_like
        ``(y, theta, xdot, thetadot)`` at the apex (``y_dot = 0``), or the massive model's
        6-vector section state (its phi entries are then ignored).

    Returns
    -------
    dict
        ``next`` ``(y, theta, xdot, thetadot)``, ``events``, ``x_toe``.
    """
    p = _p(params)
    s = np.asarray(s, float)
    if s.size == 6:
        s = s[[0, 1, 3, 4]]
    y, th, xd, thd = s
    d, l0 = p["d"], p["l0"]
    z = np.array([0.0, y, th, xd, 0.0, thd])
    events = []

    def run(stance, z, t0, evs, x_toe=None):
        names = list(evs)
        sol = solve_ivp(_massless_rhs(stance, x_toe, p), (t0, T_MAX), z, method="DOP853",
                        events=[_event(evs[n]) for n in names], rtol=rtol, atol=atol)
        hits = [(sol.t_events[i][0], names[i], sol.y_events[i][0])
                for i in range(len(names)) if len(sol.t_events[i])]
        if not hits:
            raise RuntimeError("massless stride: no event before t_max")
        t, name, zz = min(hits, key=lambda h: h[0])
        events.append((name, float(t)))
        return name, t, np.array(zz)

    ground = lambda t, z: z[1]                               # noqa: E731
    name, t, z = run(False, z, 0.0, {
        "touchdown": lambda t, z: z[1] - d * math.cos(z[2]) - l0 * math.cos(gamma_ref),
        "ground": ground})
    if name != "touchdown":
        raise RuntimeError(f"massless stride: {name}")
    x_toe = z[0] + d * math.sin(z[2]) + l0 * math.sin(gamma_ref)

    def length(t, z):
        return l0 - math.hypot(x_toe - z[0] - d * math.sin(z[2]), z[1] - d * math.cos(z[2]))

    name, t, z = run(True, z, t, {"liftoff": length, "ground": ground}, x_toe)
    if name != "liftoff":
        raise RuntimeError(f"massless stride: {name}")
    name, t, z = run(False, z, t, {"apex": lambda t, z: z[4], "ground": ground})
    if name != "apex":
        raise RuntimeError(f"massless stride: {name}")
    return {"next": np.array([z[1], z[2], z[3], z[5]]), "events": events, "x_toe": x_toe,
            "x_end": float(z[0])}


if __name__ == "__main__":                                     # pragma: no cover
    # print the peer's results at the spec's example point and at the clearing point
    for label, (s0, g0) in (("example", EXAMPLE), ("clearing", EXAMPLE_CLEAR)):
        res = stride(s0, g0)
        print(f"== {label}: s = {[float(v) for v in s0]}, gamma_ref = {g0!r}")
        for key in ("next", "events", "gamma_td", "losses", "W_hip", "W_damp", "E_start", "E_end",
                    "fault"):
            val = res[key]
            if isinstance(val, np.ndarray):
                val = [float(v) for v in val]
            print(f"  {key}: {val!r}")
