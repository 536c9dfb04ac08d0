"""Independent scipy implementation of the stridemap return maps ("the peer").

This module is deliberately self-contained: it does not import ``stridemap`` or
anything under ``generated/``.  The equations of motion are written by hand in
numpy from the thesis:

* SLIP (Section 2.4): point mass on a massless spring leg.  Stance uses the
  Cartesian form, Eq. (2.9): ``l = sqrt((x_toe - x)^2 + y^2)`` and the
  potential ``k (l - l0)^2 / 2 + m g y``; flight is ballistic.
* Scout II bounding template (Section 2.5, Appendix A, conservative model of
  Section 3.4.1: no damping, no hip torque).  Cartesian coordinates
  ``q = (x, y, theta)`` in every phase, ``M = diag(m, m, I)`` (Eq. A3) and
  ``V = dU/dq`` with ``U = m g y + sum_legs k_i (l_i - l0)^2 / 2`` where the
  back leg length is ``sqrt((x_b_toe + L cos th - x)^2 + (L sin th - y)^2)``
  and the front one ``sqrt((x_f_toe - L cos th - x)^2 + (L sin th + y)^2)``
  (Appendix A; its ``-10`` is an OCR slip for ``-l0``).

Conventions.  Leg angles ``gamma`` are measured from the vertical with the toe
ahead of the hip for ``gamma > 0``: ``x_hip = x_toe - l sin(gamma)``,
``y_hip = l cos(gamma)``.  Pitch ``theta > 0`` is nose up; the back hip is at
``(x - L cos th, y - L sin th)`` and the front hip at ``(x + L cos th, y + L sin th)``.
A leg touches down when its hip height falls to ``l0 cos(gamma_td)``
(Eqs. 2.10, 2.48a/b) with its toe placed at ``x_hip + l0 sin(gamma_td)``; it
lifts off when its length returns to ``l0`` (Eqs. 2.11, 2.48c/d).  The apex is
the downward zero crossing of ``ydot`` in flight after every leg has completed a
stance.  Integration uses ``scipy.integrate.solve_ivp(method="DOP853")``,
restarted at every event as the thesis did with MATLAB event functions.

Every angle in the API is in radians and every rate in rad/s (SI units); use
:func:`numpy.deg2rad` at the call site.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Callable, Mapping

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

__all__ = [
    "PeerError",
    "ToeStubError",
    "NoTouchdownError",
    "NoLiftoffError",
    "NoApexError",
    "GroundContactError",
    "LegTensionError",
    "SlipParams",
    "Scout2Params",
    "slip_map",
    "slip_energy",
    "slip_neutral_angle",
    "slip_iterate",
    "scout2_map",
    "scout2_energy",
    "fd_jacobian",
    "newton_fixed_touchdown",
    "newton_symmetric",
    "fixed_point_at_pitch_rate",
    "scout2_eigenvalues",
    "symmetric_branch",
    "findings",
]


# ---------------------------------------------------------------------------
# Errors
# ---------------------------------------------------------------------------


class PeerError(RuntimeError):
    """Base class of every failure of a peer return-map evaluation."""


class ToeStubError(PeerError):
    """The apex (start) state is already at or below a touchdown height."""


class NoTouchdownError(PeerError):
    """A leg did not touch down within the time limit."""


class NoLiftoffError(PeerError):
    """A leg in stance did not return to its rest length within the time limit."""


class NoApexError(PeerError):
    """No apex (downward zero crossing of ydot) after the last lift-off."""


class GroundContactError(PeerError):
    """The body (point mass, or a hip of the torso) reached the ground."""


class LegTensionError(PeerError):
    """At touchdown the hip moves away from the toe: the spring would pull."""


# ---------------------------------------------------------------------------
# Parameters
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class SlipParams:
    """SLIP parameters, Table 3.1 (g is the standard value; not stated)."""

    m: float = 80.0
    l0: float = 1.0
    k: float = 20000.0
    g: float = 9.81


#: Spring constant of Table 2.3 (ambiguous: per physical or per virtual leg).
SCOUT2_TABLE_STIFFNESS = 3520.0


@dataclass(frozen=True)
class Scout2Params:
    """Scout II bounding-template parameters, Table 2.3.

    ``kb`` and ``kf`` are the stiffnesses of the back and front *virtual*
    legs.  The default (7040 N/m) reads Table 2.3's 3520 N/m as the stiffness
    of one physical leg, a virtual leg being two physical legs in parallel;
    this is the convention that reproduces Fig. 3.10 (see
    ``docs/peer_findings.md``).  Use :meth:`per_virtual_leg` for 3520 N/m.
    """

    m: float = 19.32
    I: float = 1.092
    L: float = 0.276
    l0: float = 0.323
    g: float = 9.81
    kb: float = 2.0 * SCOUT2_TABLE_STIFFNESS
    kf: float = 2.0 * SCOUT2_TABLE_STIFFNESS

    @classmethod
    def per_physical_leg(cls, **kw) -> "Scout2Params":
        """Table 2.3's 3520 N/m per physical leg: virtual legs of 7040 N/m."""
        return cls(kb=2.0 * SCOUT2_TABLE_STIFFNESS, kf=2.0 * SCOUT2_TABLE_STIFFNESS, **kw)

    @classmethod
    def per_virtual_leg(cls, **kw) -> "Scout2Params":
        """Table 2.3's 3520 N/m taken as the virtual-leg stiffness."""
        return cls(kb=SCOUT2_TABLE_STIFFNESS, kf=SCOUT2_TABLE_STIFFNESS, **kw)


def _params(params, cls):
    if params is None:
        return cls()
    if isinstance(params, cls):
        return params
    if isinstance(params, Mapping):
        names = {f.name for f in fields(cls)}
        unknown = set(params) - names
        if unknown:
            raise TypeError(f"unknown {cls.__name__} field(s): {sorted(unknown)}")
        return cls(**dict(params))
    raise TypeError(f"params must be None, a {cls.__name__} or a mapping, got {type(params)!r}")


def _event(fun, direction, terminal=True):
    fun.direction = direction
    fun.terminal = terminal
    return fun


def _integrate(rhs, t0, s0, t_end, events, rtol, atol, dense):
    """One solve_ivp segment; returns the solution and the first event fired.

    ``events`` is a list of ``(name, function)``; the result's ``hit`` is a
    list of the names whose event fired at the terminal time (normally one).
    """
    funcs = [f for _, f in events]
    sol = solve_ivp(
        rhs,
        (t0, t_end),
        s0,
        method="DOP853",
        rtol=rtol,
        atol=atol,
        events=funcs,
        dense_output=dense,
    )
    if sol.status == -1:
        raise PeerError(f"integration failed at t={sol.t[-1]:.6g}: {sol.message}")
    hit = []
    if sol.status == 1:
        t_stop = sol.t[-1]
        for (name, _), te in zip(events, sol.t_events):
            if te.size and abs(te[-1] - t_stop) <= 1e-14 * max(1.0, abs(t_stop)):
                hit.append(name)
    return sol, hit


# ---------------------------------------------------------------------------
# SLIP
# ---------------------------------------------------------------------------


def slip_energy(s, p: SlipParams, x_toe=None) -> float:
    """Total energy of SLIP state ``s = (x, y, xdot, ydot)``; spring if in stance."""
    x, y, vx, vy = s
    e = 0.5 * p.m * (vx * vx + vy * vy) + p.m * p.g * y
    if x_toe is not None:
        l = np.hypot(x_toe - x, y)
        e += 0.5 * p.k * (l - p.l0) ** 2
    return float(e)


def _slip_rhs(p: SlipParams, x_toe):
    m, k, l0, g = p.m, p.k, p.l0, p.g
    if x_toe is None:
        def rhs(t, s):
            return np.array([s[2], s[3], 0.0, -g])
    else:
        def rhs(t, s):
            dx = s[0] - x_toe
            dy = s[1]
            l = np.sqrt(dx * dx + dy * dy)
            f = k * (l0 - l) / (m * l)  # spring force per unit mass / length
            return np.array([s[2], s[3], f * dx, f * dy - g])
    return rhs


def slip_map(state, gamma_td, params=None, rtol=1e-12, atol=1e-12, t_max=10.0, dense=False):
    """Apex-to-apex return map of the conservative SLIP.

    Parameters
    ----------
    state : (y, xdot)
        Apex height [m] and forward speed [m/s] (ydot = 0, x = 0).
    gamma_td : float
        Touchdown angle from the vertical [rad], toe ahead of the hip.
    params : SlipParams or mapping, optional
    rtol, atol : float
        solve_ivp (DOP853) tolerances.
    t_max : float
        Time limit of each phase [s].
    dense : bool
        Also return the sampled trajectory.

    Returns
    -------
    dict with ``next`` = (y, xdot) at the next apex, ``liftoff`` = lift-off leg
    angle [rad] (negative: toe behind the mass), ``sequence`` = event names
    (``touchdown``, ``liftoff``, ``apex``), ``event_times`` (name -> t),
    ``stride_time``, ``x_advance`` (forward distance of the stride),
    ``energy_drift`` ((E_end - E_start) / E_start), ``x_toe`` and, if dense,
    ``trajectory`` (t, state (N x 4) and phase label per sample).

    Raises
    ------
    ToeStubError if the apex is not above the touchdown height, NoTouchdownError,
    NoLiftoffError, NoApexError (lift-off with ydot <= 0 or time limit),
    GroundContactError (y reaches 0) and LegTensionError (the mass moves away
    from the toe at touchdown, only possible for gamma_td < 0).
    """
    p = _params(params, SlipParams)
    y0, vx0 = float(state[0]), float(state[1])
    gamma_td = float(gamma_td)
    y_td = p.l0 * np.cos(gamma_td)
    if not y0 > y_td:
        raise ToeStubError(
            f"SLIP apex height {y0:.6g} m is not above the touchdown height "
            f"l0 cos(gamma_td) = {y_td:.6g} m (toe stub)"
        )
    s = np.array([0.0, y0, vx0, 0.0])
    e0 = slip_energy(s, p)
    ground = _event(lambda t, s: s[1], -1)
    t = 0.0
    seq, times = [], {}
    traj_t, traj_s, traj_ph = [], [], []

    def record(sol, phase):
        if not dense:
            return
        tt = np.linspace(sol.t[0], sol.t[-1], 60)
        traj_t.append(tt)
        traj_s.append(sol.sol(tt).T)
        traj_ph.extend([phase] * tt.size)

    # flight to touchdown
    td = _event(lambda t, s: s[1] - y_td, -1)
    sol, hit = _integrate(_slip_rhs(p, None), t, s, t + t_max,
                          [("touchdown", td), ("ground", ground)], rtol, atol, dense)
    if "touchdown" not in hit:
        if "ground" in hit:
            raise GroundContactError("SLIP mass reached the ground in flight")
        raise NoTouchdownError(f"no SLIP touchdown within {t_max} s")
    record(sol, "flight")
    t, s = sol.t[-1], sol.y[:, -1].copy()
    seq.append("touchdown")
    times["touchdown"] = t
    if -s[2] * np.sin(gamma_td) + s[3] * np.cos(gamma_td) > 0.0:
        raise LegTensionError("SLIP touchdown with the mass moving away from the toe")
    x_toe = s[0] + p.l0 * np.sin(gamma_td)

    # stance to lift-off
    lo = _event(lambda t, s: np.hypot(s[0] - x_toe, s[1]) - p.l0, +1)
    sol, hit = _integrate(_slip_rhs(p, x_toe), t, s, t + t_max,
                          [("liftoff", lo), ("ground", ground)], rtol, atol, dense)
    if "liftoff" not in hit:
        if "ground" in hit:
            raise GroundContactError("SLIP mass reached the ground in stance")
        raise NoLiftoffError(f"no SLIP lift-off within {t_max} s of touchdown")
    record(sol, "stance")
    t, s = sol.t[-1], sol.y[:, -1].copy()
    seq.append("liftoff")
    times["liftoff"] = t
    gamma_lo = float(np.arctan2(x_toe - s[0], s[1]))
    if not s[3] > 0.0:
        raise NoApexError(f"SLIP lift-off with ydot = {s[3]:.6g} <= 0: no apex follows")

    # flight to apex
    ap = _event(lambda t, s: s[3], -1)
    sol, hit = _integrate(_slip_rhs(p, None), t, s, t + t_max,
                          [("apex", ap), ("ground", ground)], rtol, atol, dense)
    if "apex" not in hit:
        raise NoApexError(f"no SLIP apex within {t_max} s of lift-off")
    record(sol, "flight")
    t, s = sol.t[-1], sol.y[:, -1].copy()
    seq.append("apex")
    times["apex"] = t
    e1 = slip_energy(s, p)
    out = dict(
        next=(float(s[1]), float(s[2])),
        liftoff=gamma_lo,
        sequence=seq,
        event_times=times,
        stride_time=float(t),
        x_advance=float(s[0]),
        energy_drift=(e1 - e0) / e0,
        x_toe=float(x_toe),
    )
    if dense:
        out["trajectory"] = dict(t=np.concatenate(traj_t), state=np.vstack(traj_s), phase=traj_ph)
    return out


def slip_neutral_angle(y, xdot, params=None, bracket=(np.deg2rad(5.0), np.deg2rad(60.0)),
                       n_scan=56, xtol=1e-15, rtol=1e-12, atol=1e-12):
    """Neutral touchdown angle of the SLIP at apex ``(y, xdot)`` [rad].

    The neutral angle gives a symmetric stance (lift-off angle = -touchdown
    angle), hence next apex = current apex.  Because energy is conserved, the
    single residual ``xdot' - xdot`` suffices; it is bracketed by a scan of
    ``n_scan`` angles in ``bracket`` (skipping angles where the map fails) and
    solved with :func:`scipy.optimize.brentq`.  If several roots exist the one
    with the smallest angle is returned.
    """
    p = _params(params, SlipParams)

    def resid(g):
        return slip_map((y, xdot), g, p, rtol=rtol, atol=atol)["next"][1] - xdot

    grid = np.linspace(bracket[0], bracket[1], n_scan)
    prev = None
    for g in grid:
        try:
            r = resid(g)
        except PeerError:
            prev = None
            continue
        if prev is not None and np.sign(r) != np.sign(prev[1]):
            return float(brentq(resid, prev[0], g, xtol=xtol, rtol=4 * np.finfo(float).eps))
        if r == 0.0:
            return float(g)
        prev = (g, r)
    raise PeerError(f"no neutral SLIP touchdown angle found in {np.rad2deg(bracket)} deg")


def slip_iterate(state, gamma_td, n, params=None, rtol=1e-12, atol=1e-12):
    """Apply the SLIP map ``n`` times at a fixed touchdown angle.

    Returns an array of shape (k + 1, 2) of apex states (y, xdot), the first row
    the initial state; ``k = n`` unless a stride fails, in which case the
    exception is re-raised with the stride number.
    """
    out = [tuple(map(float, state))]
    s = out[0]
    for i in range(n):
        try:
            s = slip_map(s, gamma_td, params, rtol=rtol, atol=atol)["next"]
        except PeerError as exc:
            raise type(exc)(f"stride {i + 1}: {exc}") from exc
        out.append(s)
    return np.array(out)


# ---------------------------------------------------------------------------
# Scout II bounding template
# ---------------------------------------------------------------------------

_LEGS = ("back", "front")
_SIGN = {"back": -1.0, "front": +1.0}


def _hip(s, leg, p):
    sg = _SIGN[leg]
    return s[0] + sg * p.L * np.cos(s[2]), s[1] + sg * p.L * np.sin(s[2])


def _leg_length(s, leg, toe, p):
    hx, hy = _hip(s, leg, p)
    return np.hypot(hx - toe, hy)


def _leg_angle(s, leg, toe, p):
    hx, hy = _hip(s, leg, p)
    return float(np.arctan2(toe - hx, hy))


def _hip_velocity(s, leg, p):
    sg, th, w = _SIGN[leg], s[2], s[5]
    return s[3] - sg * p.L * np.sin(th) * w, s[4] + sg * p.L * np.cos(th) * w


#: Time [s] within which another leg's event counts as coinciding with the event that stopped
#: the integrator, and is applied in the same transition (at its own instant, see
#: ``_coinciding``).  The root finder locates one of two coinciding events; the other one's
#: indicator is then zero to rounding, and a restarted integration would not see it cross.
COINCIDENT_TIME = 1e-10


def _touchdown_indicator(s, leg, h_td, p):
    """Touchdown indicator ``y_hip - l0 cos(gamma_td)`` and its time derivative (it falls)."""
    return _hip(s, leg, p)[1] - h_td, _hip_velocity(s, leg, p)[1]


def _liftoff_indicator(s, leg, toe, p):
    """Lift-off indicator ``l - l0`` and its time derivative ``ldot`` (it rises)."""
    hx, hy = _hip(s, leg, p)
    vx, vy = _hip_velocity(s, leg, p)
    dx = hx - toe
    l = np.hypot(dx, hy)
    return l - p.l0, (dx * vx + hy * vy) / l


def _coinciding(g, g_dot, direction):
    """Time shift to the zero of indicator ``g`` if it is crossing it in ``direction`` (+1 rising,
    -1 falling) within ``COINCIDENT_TIME`` of now, else None.

    Only the rate decides, never the sign of ``g`` (which is rounding at a coincidence): a leg
    that has just touched down has ``l = l0`` too but is being compressed (``ldot < 0``), so it
    does not lift off; a hip rising away from its touchdown height does not touch down.
    """
    if not direction * g_dot > 0.0 or abs(g) > COINCIDENT_TIME * abs(g_dot):
        return None
    return -g / g_dot


def scout2_energy(s, p: Scout2Params, toes=None) -> float:
    """Total energy of state ``s = (x, y, th, xdot, ydot, thdot)``.

    ``toes`` maps leg name -> toe x for the legs in stance (springs included).
    """
    x, y, th, vx, vy, w = s
    e = 0.5 * p.m * (vx * vx + vy * vy) + 0.5 * p.I * w * w + p.m * p.g * y
    for leg, toe in (toes or {}).items():
        k = p.kb if leg == "back" else p.kf
        e += 0.5 * k * (_leg_length(s, leg, toe, p) - p.l0) ** 2
    return float(e)


def _scout2_rhs(p: Scout2Params, toes):
    """Right-hand side ``M qdd = -V`` (Appendix A) for the legs in ``toes``."""
    m, I, L, l0, g = p.m, p.I, p.L, p.l0, p.g
    legs = [(_SIGN[leg], p.kb if leg == "back" else p.kf, toe) for leg, toe in toes.items()]

    def rhs(t, s):
        x, y, th, vx, vy, w = s
        c, sn = np.cos(th), np.sin(th)
        fx, fy, tau = 0.0, -m * g, 0.0
        for sg, k, toe in legs:
            rx, ry = sg * L * c, sg * L * sn  # hip relative to the COM
            dx, dy = x + rx - toe, y + ry  # hip relative to the toe
            l = np.sqrt(dx * dx + dy * dy)
            f = k * (l0 - l) / l
            fxi, fyi = f * dx, f * dy  # spring force on the hip
            fx += fxi
            fy += fyi
            tau += rx * fyi - ry * fxi
        return np.array([vx, vy, w, fx / m, fy / m, tau / I])

    return rhs


def _phase_name(toes):
    if not toes:
        return "double_flight"
    if len(toes) == 2:
        return "double_stance"
    return f"{next(iter(toes))}_stance"


def scout2_map(state, touchdown, params=None, rtol=1e-12, atol=1e-12, dense=False, t_max=5.0):
    """Apex-to-apex return map of the conservative Scout II bounding template.

    Parameters
    ----------
    state : (y, theta, xdot, thetadot)
        Apex state [m, rad, m/s, rad/s]; ydot = 0 and x = 0 at the apex.
    touchdown : (gamma_b, gamma_f)
        Touchdown angles of the back and front virtual legs [rad].
    params : Scout2Params or mapping, optional
    rtol, atol : float
        solve_ivp (DOP853) tolerances.
    dense : bool
        Also return the trajectory sampled in every phase.
    t_max : float
        Time limit of the stride [s].

    The legs are independent: each one goes flight -> touchdown -> stance ->
    lift-off -> flight once per stride, in whatever order the dynamics gives
    (e.g. back TD, front TD, back LO, front LO, or back TD, back LO, front TD,
    front LO with a mid-stride double flight).  The stride ends at the first
    downward zero crossing of ydot after both legs have lifted off.  Events of
    the two legs that coincide (within ``COINCIDENT_TIME``, e.g. both
    touchdowns and both lift-offs of a pronk) are applied in one transition,
    each at its own instant, whichever of them the integrator located; they are
    listed in time order, ties in leg order (back, front).

    Returns
    -------
    dict with ``next`` = (y, theta, xdot, thetadot) at the next apex,
    ``liftoff`` = (gamma_b_lo, gamma_f_lo) [rad], ``sequence`` (event names
    ``back_touchdown``, ``front_touchdown``, ``back_liftoff``,
    ``front_liftoff``, ``apex``), ``event_times`` (name -> t), ``stride_time``,
    ``x_advance``, ``energy_drift`` ((E_end - E_start) / E_start, where E is
    the total energy), ``toes`` (toe x of each leg), ``max_energy_drift``
    (largest relative drift seen at any event) and, if dense, ``trajectory``
    (``t``, ``state`` (N x 6: x, y, th, xdot, ydot, thdot), ``phase`` per
    sample, ``lb``, ``lf`` leg lengths).

    Raises
    ------
    ToeStubError when a hip starts at or below its touchdown height;
    GroundContactError when a hip reaches the ground; NoTouchdownError,
    NoLiftoffError, NoApexError when the stride does not complete (time limit,
    or ydot <= 0 at the last lift-off); LegTensionError when a hip moves away
    from its toe at touchdown.  Each leg lands at most once per stride.
    """
    p = _params(params, Scout2Params)
    y0, th0, vx0, w0 = map(float, state)
    gtd = {"back": float(touchdown[0]), "front": float(touchdown[1])}
    h_td = {leg: p.l0 * np.cos(gtd[leg]) for leg in _LEGS}
    s = np.array([0.0, y0, th0, vx0, 0.0, w0])
    for leg in _LEGS:
        hy = _hip(s, leg, p)[1]
        if not hy > h_td[leg]:
            raise ToeStubError(
                f"{leg} hip starts at {hy:.6g} m, not above its touchdown height "
                f"l0 cos(gamma_td) = {h_td[leg]:.6g} m (toe stub)"
            )
    e0 = scout2_energy(s, p)
    status = {leg: "flight" for leg in _LEGS}  # flight -> stance -> done
    toes: dict[str, float] = {}  # legs currently in stance -> toe x
    toe_x: dict[str, float] = {}  # every toe placed in this stride
    lo_angle: dict[str, float] = {}
    seq: list[str] = []
    times: dict[str, float] = {}
    t = 0.0
    max_drift = 0.0
    traj_t, traj_s, traj_ph = [], [], []

    def touch(leg, t_now, s_now):
        hx, hy = _hip(s_now, leg, p)
        vhx, vhy = _hip_velocity(s_now, leg, p)
        if -vhx * np.sin(gtd[leg]) + vhy * np.cos(gtd[leg]) > 0.0:
            raise LegTensionError(
                f"{leg} touchdown at t={t_now:.6g} s with the hip moving away from the toe "
                f"(leg would extend beyond l0 at once)"
            )
        toes[leg] = hx + p.l0 * np.sin(gtd[leg])
        toe_x[leg] = float(toes[leg])
        status[leg] = "stance"
        seq.append(f"{leg}_touchdown")
        times[f"{leg}_touchdown"] = float(t_now)

    def lift(leg, t_now, s_now):
        lo_angle[leg] = _leg_angle(s_now, leg, toes[leg], p)
        del toes[leg]
        status[leg] = "done"
        seq.append(f"{leg}_liftoff")
        times[f"{leg}_liftoff"] = float(t_now)

    while True:
        events = []
        for leg in _LEGS:
            if status[leg] == "flight":
                events.append((f"{leg}_touchdown", _event(
                    (lambda lg: lambda t, s: _hip(s, lg, p)[1] - h_td[lg])(leg), -1)))
            elif status[leg] == "stance":
                events.append((f"{leg}_liftoff", _event(
                    (lambda lg, toe: lambda t, s: _leg_length(s, lg, toe, p) - p.l0)(leg, toes[leg]),
                    +1)))
        all_done = all(status[leg] == "done" for leg in _LEGS)
        if all_done:
            if not s[4] > 0.0:
                raise NoApexError(
                    f"last lift-off at t={t:.6g} s with ydot = {s[4]:.6g} <= 0: no apex follows"
                )
            events.append(("apex", _event(lambda t, s: s[4], -1)))
        for leg in _LEGS:
            events.append((f"{leg}_ground", _event(
                (lambda lg: lambda t, s: _hip(s, lg, p)[1])(leg), -1)))

        phase = _phase_name(toes)
        sol, hit = _integrate(_scout2_rhs(p, dict(toes)), t, s, t_max, events, rtol, atol, dense)
        if dense:
            tt = np.linspace(sol.t[0], sol.t[-1], 80) if sol.t[-1] > sol.t[0] else sol.t[-1:]
            ss = sol.sol(tt).T if sol.t[-1] > sol.t[0] else sol.y[:, -1:].T
            traj_t.append(tt)
            traj_s.append(ss)
            traj_ph.extend([phase] * len(tt))
        t, s = float(sol.t[-1]), sol.y[:, -1].copy()
        if not hit:
            pend = [leg for leg in _LEGS if status[leg] != "done"]
            if any(status[leg] == "stance" for leg in pend):
                raise NoLiftoffError(f"no lift-off within the stride time limit {t_max} s ({phase})")
            if pend:
                raise NoTouchdownError(f"no touchdown of {pend} within {t_max} s")
            raise NoApexError(f"no apex within the stride time limit {t_max} s")
        grounded = [h for h in hit if h.endswith("_ground")]
        if grounded:
            raise GroundContactError(f"{grounded[0].split('_')[0]} hip reached the ground at t={t:.6g} s")
        if "apex" in hit:
            seq.append("apex")
            times["apex"] = t
            break
        # One transition: the events the integrator stopped at, then every other leg's event
        # that coincides with them (within COINCIDENT_TIME), each applied at its own instant:
        # the state is carried along the current field to the zero of its indicator first,
        # s <- s + f(s) delta with delta = -g / gdot (first order; |delta| <= 1e-10 s).  So the
        # outcome does not depend on which of two coinciding events the root finder reports.
        # Only a leg that was in stance before the transition can lift off in it, and only while
        # extending; only a leg in flight before its touchdown, descending, can touch down.
        n_seq = len(seq)
        in_stance = {leg for leg in _LEGS if status[leg] == "stance"}
        moved = set()
        for name in hit:
            leg, kind = name.split("_")
            (touch if kind == "touchdown" else lift)(leg, t, s)
            moved.add(leg)
        for leg in _LEGS:
            if leg in moved:
                continue
            if status[leg] == "flight":
                delta = _coinciding(*_touchdown_indicator(s, leg, h_td[leg], p), -1)
                act = touch
            elif status[leg] == "stance" and leg in in_stance:
                delta = _coinciding(*_liftoff_indicator(s, leg, toes[leg], p), +1)
                act = lift
            else:
                continue
            if delta is None:
                continue
            s = s + _scout2_rhs(p, dict(toes))(t, s) * delta
            t = t + delta
            act(leg, t, s)
            moved.add(leg)
        # coinciding events are listed in time order, ties (to rounding) in leg order
        # (back, front), whichever of them the integrator located
        step = sorted(seq[n_seq:], key=lambda n: (times[n], _LEGS.index(n.split("_")[0])))
        for k in range(1, len(step)):
            j = k
            while (j > 0 and times[step[j]] - times[step[j - 1]] <= 1e-14 * max(1.0, abs(times[step[j]]))
                   and _LEGS.index(step[j].split("_")[0]) < _LEGS.index(step[j - 1].split("_")[0])):
                step[j - 1], step[j] = step[j], step[j - 1]
                j -= 1
        seq[n_seq:] = step
        e_now = scout2_energy(s, p, toes)
        max_drift = max(max_drift, abs(e_now - e0) / abs(e0))

    e1 = scout2_energy(s, p)
    drift = (e1 - e0) / e0
    out = dict(
        next=(float(s[1]), float(s[2]), float(s[3]), float(s[5])),
        liftoff=(lo_angle["back"], lo_angle["front"]),
        sequence=seq,
        event_times=times,
        stride_time=t,
        x_advance=float(s[0]),
        energy_drift=float(drift),
        max_energy_drift=float(max(max_drift, abs(drift))),
        toes=dict(toe_x),
    )
    if dense:
        T = np.concatenate(traj_t)
        S = np.vstack(traj_s)
        lengths = {}
        for leg in _LEGS:
            lg = np.full(T.size, p.l0)
            t_td, t_lo = times[f"{leg}_touchdown"], times[f"{leg}_liftoff"]
            on = (T >= t_td) & (T <= t_lo)
            hx = S[on, 0] + _SIGN[leg] * p.L * np.cos(S[on, 2])
            hy = S[on, 1] + _SIGN[leg] * p.L * np.sin(S[on, 2])
            lg[on] = np.hypot(hx - toe_x[leg], hy)
            lengths[leg] = lg
        out["trajectory"] = dict(t=T, state=S, phase=traj_ph, lb=lengths["back"], lf=lengths["front"])
    return out


# ---------------------------------------------------------------------------
# Finite differences, Newton searches, stability
# ---------------------------------------------------------------------------


def fd_jacobian(fun: Callable[[np.ndarray], np.ndarray], x, dx=1e-6) -> np.ndarray:
    """Central-difference Jacobian of ``fun`` at ``x`` (Eq. 3.25).

    ``dx`` is a scalar or one step per component; ``2 len(x)`` evaluations.
    """
    x = np.asarray(x, dtype=float)
    steps = np.broadcast_to(np.asarray(dx, dtype=float), x.shape)
    cols = []
    for i in range(x.size):
        e = np.zeros_like(x)
        e[i] = steps[i]
        cols.append((np.asarray(fun(x + e), dtype=float) - np.asarray(fun(x - e), dtype=float))
                    / (2.0 * steps[i]))
    return np.column_stack(cols)


def _scout2_P(touchdown, params, rtol, atol, counter):
    def P(x):
        counter[0] += 1
        return np.array(scout2_map(x, touchdown, params, rtol=rtol, atol=atol)["next"])
    return P


def scout2_eigenvalues(x, touchdown, params=None, dx=1e-6, rtol=1e-12, atol=1e-12):
    """FD linearisation ``A = dP/dx`` of the fixed-touchdown map at ``x`` (Eq. 4.8).

    Returns dict(A=4x4 array, eigenvalues sorted by decreasing magnitude,
    unit=eigenvalue closest to 1, nfev).
    """
    cnt = [0]
    A = fd_jacobian(_scout2_P(touchdown, params, rtol, atol, cnt), x, dx)
    lam = np.linalg.eigvals(A)
    lam = lam[np.argsort(-np.abs(lam))]
    return dict(A=A, eigenvalues=lam, unit=lam[np.argmin(np.abs(lam - 1.0))], nfev=cnt[0])


def newton_fixed_touchdown(x0, touchdown, params=None, tol=1e-12, maxit=30, dx=1e-6,
                           method="minnorm", null_dim=1, line_search=True, max_halvings=12,
                           ls_floor=1e-6, rtol=1e-12, atol=1e-12):
    """Newton search for a fixed point of the Scout II map at fixed touchdown angles.

    Solves ``F(x) = P(x) - x = 0`` over ``x = (y, theta, xdot, thetadot)``
    with the central-difference Jacobian of Eqs. (3.24)-(3.25): one nominal
    and eight perturbed map evaluations per iteration.

    Energy is conserved, so ``I - dP/dx`` is singular at every fixed point
    (the fixed points form one-parameter families).  ``method="minnorm"``
    (default) drops the ``null_dim`` smallest singular values of
    ``dP/dx - I`` and takes the minimum-norm step, which converges to the
    family member near the guess.  ``method="plain"`` is the thesis update
    ``x += (I - dP/dx)^{-1} (P(x) - x)`` (Eq. 3.24).

    With ``line_search=True`` the step is halved (up to ``max_halvings``
    times) while the map fails at the trial point or ``max|P(x) - x|`` does
    not decrease (a full step is always accepted once the trial residual is
    below ``ls_floor``, where Newton is trusted and the residual is at the
    level of integration noise); ``line_search=False`` takes full steps as
    the thesis did.
    Stops when ``max|P(x) - x| < tol`` or the step is below ``tol``.

    Returns dict(x, residual (max|P(x)-x| at x), converged, iterations, nfev,
    history (list of (x, residual) per iterate), sequence, liftoff, result
    (the scout2_map output at x)).  A map failure (e.g. a toe stub at an
    iterate) is returned as ``converged=False`` with ``error`` set.
    """
    if method not in ("minnorm", "plain"):
        raise ValueError("method must be 'minnorm' or 'plain'")
    cnt = [0]
    P = _scout2_P(touchdown, params, rtol, atol, cnt)
    x = np.asarray(x0, dtype=float).copy()
    history = []
    converged = False
    error = None
    it = 0
    res = None
    try:
        for it in range(1, maxit + 1):
            Fx = P(x) - x
            res = float(np.max(np.abs(Fx)))
            history.append((x.copy(), res))
            if res < tol:
                converged = True
                it -= 1
                break
            J = fd_jacobian(P, x, dx) - np.eye(x.size)
            if method == "plain":
                step = np.linalg.solve(J, -Fx)
            else:
                U, S, Vt = np.linalg.svd(J)
                k = S.size - null_dim
                step = -Vt[:k].T @ ((U[:, :k].T @ Fx) / S[:k])
            if line_search:
                lam = 1.0
                for _ in range(max_halvings + 1):
                    try:
                        x_try = x + lam * step
                        res_try = float(np.max(np.abs(P(x_try) - x_try)))
                        if res_try < res or res_try < ls_floor:
                            break
                    except PeerError:
                        pass
                    lam *= 0.5
                else:
                    raise PeerError(f"no decrease along the Newton step (residual {res:.3g})")
                step = lam * step
            x = x + step
            if float(np.max(np.abs(step))) < tol:
                Fx = P(x) - x
                res = float(np.max(np.abs(Fx)))
                history.append((x.copy(), res))
                converged = res < 1e3 * tol
                break
    except (PeerError, np.linalg.LinAlgError) as exc:
        error = f"{type(exc).__name__}: {exc}"
    out = dict(x=x, residual=res, converged=converged, iterations=it, nfev=cnt[0],
               history=history, error=error)
    if error is None:
        r = scout2_map(x, touchdown, params, rtol=rtol, atol=atol)
        out.update(sequence=r["sequence"], liftoff=r["liftoff"], result=r)
    return out


def _symmetric_residual(y, xdot, thetadot, params, rtol, atol, counter):
    def R(z):
        counter[0] += 1
        th, gb, gf = z
        r = scout2_map((y, th, xdot, thetadot), (gb, gf), params, rtol=rtol, atol=atol)
        n = r["next"]
        lb, lf = r["liftoff"]
        return np.array([n[1] - th, n[3] - thetadot, gb + lf, gf + lb])
    return R


def newton_symmetric(y, xdot, thetadot, guess, params=None, tol=1e-11, maxit=30, dx=1e-6,
                     rtol=1e-12, atol=1e-12, max_halvings=12):
    """Symmetric-gait search of Section 4.2 at given apex height, speed and pitch rate.

    Unknowns ``z = (theta, gamma_b_td, gamma_f_td)`` (``guess``), residuals
    ``(theta' - theta, thetadot' - thetadot, gamma_b_td + gamma_f_lo,
    gamma_f_td + gamma_b_lo)`` (Eqs. 4.1-4.4, the lift-off angles mapped to
    touchdown angles by the symmetry Eq. 3.26).  Gauss-Newton with the 4x3
    central-difference Jacobian and a least-squares step; the step is halved
    (up to ``max_halvings`` times) when the map fails or the residual grows.

    After convergence the fixed-point conditions ``y' = y`` and
    ``xdot' = xdot`` (Eq. 4.5) are checked and returned as ``fixed_check``.

    Returns dict(theta, touchdown=(gamma_b, gamma_f), residual (max-abs of the
    four residuals), converged, iterations, nfev, fixed_check=(y'-y,
    xdot'-xdot), sequence, liftoff, result) or, on failure, ``converged=False``
    and ``error``.
    """
    cnt = [0]
    R = _symmetric_residual(y, xdot, thetadot, params, rtol, atol, cnt)
    z = np.asarray(guess, dtype=float).copy()
    converged = False
    error = None
    it = 0
    res = None
    try:
        r = R(z)
        res = float(np.max(np.abs(r)))
        for it in range(1, maxit + 1):
            if res < tol:
                converged = True
                it -= 1
                break
            J = fd_jacobian(R, z, dx)
            step = np.linalg.lstsq(J, -r, rcond=None)[0]
            lam = 1.0
            for _ in range(max_halvings + 1):
                try:
                    z_new = z + lam * step
                    r_new = R(z_new)
                    res_new = float(np.max(np.abs(r_new)))
                    if res_new < max(res, 10 * tol) or lam < 1.0 and res_new < res:
                        break
                except PeerError:
                    pass
                lam *= 0.5
            else:
                raise PeerError(f"no decrease along the Gauss-Newton step (residual {res:.3g})")
            z, r, res = z_new, r_new, res_new
        else:
            converged = res < tol
    except PeerError as exc:
        error = f"{type(exc).__name__}: {exc}"
    out = dict(theta=float(z[0]), touchdown=(float(z[1]), float(z[2])), residual=res,
               converged=converged, iterations=it, nfev=cnt[0], error=error)
    if error is None:
        m = scout2_map((y, z[0], xdot, thetadot), (z[1], z[2]), params, rtol=rtol, atol=atol)
        out.update(fixed_check=(m["next"][0] - y, m["next"][2] - xdot),
                   sequence=m["sequence"], liftoff=m["liftoff"], result=m)
    return out


def fixed_point_at_pitch_rate(thetadot, touchdown, guess, params=None, tol=1e-12, maxit=30,
                              dx=1e-6, rtol=1e-12, atol=1e-12):
    """Member of a fixed-touchdown family of fixed points with a given pitch rate.

    The fixed points at fixed touchdown angles form one-parameter families
    (energy); this picks the member with apex pitch rate ``thetadot`` by
    Gauss-Newton on ``P(x) - x = 0`` (4 equations) over ``(y, theta, xdot)``
    from ``guess = (y, theta, xdot)``.

    Returns dict(x=(y, theta, xdot, thetadot), residual, converged,
    iterations, nfev).
    """
    cnt = [0]
    P = _scout2_P(touchdown, params, rtol, atol, cnt)

    def F(z):
        x = np.array([z[0], z[1], z[2], thetadot])
        return P(x) - x

    z = np.asarray(guess, dtype=float).copy()
    r = F(z)
    res = float(np.max(np.abs(r)))
    converged = res < tol
    it = 0
    while not converged and it < maxit:
        it += 1
        J = fd_jacobian(F, z, dx)
        step = np.linalg.lstsq(J, -r, rcond=None)[0]
        lam = 1.0
        while True:
            try:
                r_new = F(z + lam * step)
                res_new = float(np.max(np.abs(r_new)))
                if res_new < res or res_new < 1e-6 or lam < 1e-4:
                    break
            except PeerError:
                if lam < 1e-4:
                    raise
            lam *= 0.5
        z, r, res = z + lam * step, r_new, res_new
        converged = res < tol
    return dict(x=np.array([z[0], z[1], z[2], thetadot]), residual=res, converged=converged,
                iterations=it, nfev=cnt[0])


def symmetric_branch(y, xdot, thetadots, guess, params=None, **kw):
    """Continue a branch of symmetric fixed points (Section 4.2) in the pitch rate.

    ``thetadots`` is an increasing or decreasing sequence [rad/s]; ``guess``
    = (theta, gamma_b, gamma_f) at the first one.  A secant predictor in
    ``thetadot`` seeds :func:`newton_symmetric` at each point.  Stops at the
    first failure.  Returns a list of dicts (thetadot plus the
    :func:`newton_symmetric` output).
    """
    out = []
    ws, zs = [], []
    for w in thetadots:
        pred = np.asarray(guess, dtype=float) if not zs else zs[-1]
        if len(zs) >= 2:
            pred = zs[-1] + (zs[-1] - zs[-2]) * (w - ws[-1]) / (ws[-1] - ws[-2])
        r = newton_symmetric(y, xdot, w, pred, params, **kw)
        if not r["converged"] and len(zs) >= 2:
            r = newton_symmetric(y, xdot, w, zs[-1], params, **kw)
        if not r["converged"]:
            break
        ws.append(float(w))
        zs.append(np.array([r["theta"], *r["touchdown"]]))
        out.append(dict(thetadot=float(w), **r))
    return out


# ---------------------------------------------------------------------------
# Findings (docs/peer_findings.md): ``python tests/oracles/peer.py``
# ---------------------------------------------------------------------------


def _deg(a):
    return np.rad2deg(a)


def findings(out=print):
    """Recompute the numbers of ``docs/peer_findings.md`` and print them."""
    d = np.deg2rad
    td = (d(16.0), d(12.0))
    guess = np.array([0.38, 0.0, 1.4, d(120.0)])

    out("== Q1: Fig. 3.10, touchdown (16, 12) deg, guess (0.38, 0, 1.4, 120 deg/s)")
    for label, p in (("k = 3520 N/m per virtual leg", Scout2Params.per_virtual_leg()),
                     ("k = 7040 N/m per virtual leg (3520 per physical leg)",
                      Scout2Params.per_physical_leg())):
        out(f"-- {label}")
        for meth, ls in (("minnorm", True), ("plain", False), ("plain", True)):
            r = newton_fixed_touchdown(guess, td, p, method=meth, line_search=ls)
            tag = f"{meth}{' + line search' if ls else ' (thesis, full steps)'}"
            if not r["converged"]:
                out(f"   {tag}: NOT converged after {r['iterations']} it, {r['nfev']} maps, "
                    f"residual {r['residual']:.3g}; {r['error']}")
                continue
            x = r["x"]
            ev = scout2_eigenvalues(x, td, p)
            lb, lf = r["liftoff"]
            out(f"   {tag}: converged in {r['iterations']} it, {r['nfev']} maps, "
                f"max|P(x)-x| = {r['residual']:.2e}")
            out(f"      x* = (y {x[0]:.10f} m, theta {x[1]:.3e} rad, xdot {x[2]:.10f} m/s, "
                f"thetadot {x[3]:.10f} rad/s = {_deg(x[3]):.8f} deg/s)")
            out(f"      lift-off (b, f) = ({_deg(lb):.10f}, {_deg(lf):.10f}) deg; "
                f"gb_td + gf_lo = {_deg(td[0] + lf):.2e} deg, gf_td + gb_lo = {_deg(td[1] + lb):.2e} deg")
            out(f"      sequence {r['sequence']}")
            out(f"      eig(A) = {np.array2string(ev['eigenvalues'], precision=8)}; "
                f"|eig| = {np.array2string(np.abs(ev['eigenvalues']), precision=8)}")
        try:
            fp = fixed_point_at_pitch_rate(d(143.75), td, (0.33, 0.0, 1.41), p)
            x = fp["x"]
            out(f"   family member at thetadot = 143.75 deg/s: converged={fp['converged']} "
                f"y {x[0]:.10f}, theta {x[1]:.2e}, xdot {x[2]:.10f} (residual {fp['residual']:.1e})")
        except PeerError as exc:
            out(f"   family member at thetadot = 143.75 deg/s: none near (0.33, 0, 1.41): {exc}")
    p = Scout2Params.per_physical_leg()
    r = newton_fixed_touchdown(guess, td, p, method="plain", line_search=False, tol=1e-6,
                               rtol=1e-6, atol=1e-7)
    x = r["x"]
    out(f"-- thesis settings (plain Newton, |dx| < 1e-6, rtol 1e-6, atol 1e-7), k = 7040: "
        f"converged={r['converged']} in {r['iterations']} it: y {x[0]:.6f}, theta {x[1]:.1e}, "
        f"xdot {x[2]:.6f}, thetadot {_deg(x[3]):.4f} deg/s")

    out("== Q2: SLIP neutral touchdown angle at (xdot, y) = (7 m/s, 1 m)")
    g = slip_neutral_angle(1.0, 7.0)
    m = slip_map((1.0, 7.0), g)
    out(f"   gamma_td = {_deg(g):.9f} deg; lift-off {_deg(m['liftoff']):.9f} deg; next apex "
        f"(y {m['next'][0]:.12f}, xdot {m['next'][1]:.12f})")

    out("== Q3: SLIP from (7 m/s, 1 m) at 26 deg")
    h = slip_iterate((1.0, 7.0), d(26.0), 100)
    for i in (1, 2, 3, 5, 10, 20, 60, 100):
        out(f"   stride {i:3d}: y {h[i, 0]:.10f} m, xdot {h[i, 1]:.10f} m/s")
    out(f"   |change over strides 60..100| = {np.abs(h[100] - h[60]).max():.1e}")

    out("== Q4: symmetric scheme (Sec. 4.2), y = 0.35 m, xdot = 1 m/s, k = 7040")
    targets = (30.0, 60.0, 120.0, 200.0)
    sweeps = {
        "internal": [(np.arange(10.0, 201.0, 10.0), (0.0, d(12.57), d(10.18)))],
        "external": [(np.arange(120.0, 29.0, -10.0), (0.0, d(34.26), d(-22.67))),
                     (np.arange(120.0, 201.0, 10.0), (0.0, d(34.26), d(-22.67)))],
    }
    for name, runs in sweeps.items():
        out(f"-- {name} branch")
        found = {}
        for ws, z0 in runs:
            for r in symmetric_branch(0.35, 1.0, d(ws), z0, p):
                found[round(float(_deg(r["thetadot"])), 6)] = r
        for w in targets:
            r = found.get(w)
            if r is None:
                out(f"   {w:5.0f} deg/s: not reached by continuation")
                continue
            ev = scout2_eigenvalues((0.35, r["theta"], 1.0, d(w)), r["touchdown"], p)
            out(f"   {w:5.0f} deg/s: gamma_b {_deg(r['touchdown'][0]):.7f}, gamma_f "
                f"{_deg(r['touchdown'][1]):.7f} deg, theta {r['theta']:.1e}, "
                f"(y'-y, xdot'-xdot) = ({r['fixed_check'][0]:.1e}, {r['fixed_check'][1]:.1e}), "
                f"residual {r['residual']:.1e}, |eig| {np.array2string(np.abs(ev['eigenvalues']), precision=4)}")
            out(f"          sequence {r['sequence']}")
        seq_of = {w: ("double stance" if r["sequence"][1:3] == ["front_touchdown", "back_liftoff"]
                      else "mid-stride double flight" if r["sequence"][1] == "back_liftoff"
                      else "/".join(r["sequence"][:4]))
                  for w, r in sorted(found.items())}
        changes = [(w0, w1, seq_of[w0], seq_of[w1]) for w0, w1 in zip(list(seq_of)[:-1], list(seq_of)[1:])
                   if seq_of[w0] != seq_of[w1]]
        for w0, w1, a, b in changes:
            out(f"   sequence changes between {w0:g} and {w1:g} deg/s: {a} -> {b}")

if __name__ == "__main__":
    findings()
