"""An independent scipy model of the controlled robot: a pitching body on massless spring legs
with hip torques from the bounding controller through the drive.

Written from the documentation only (docs/robot-guide.md and its "Conventions of the controlled
robot", docs/robot.md, docs/conventions.md, the docstrings of ``stridemap.robot.drive``,
``stridemap.robot.controller`` and ``stridemap.robot.controlled``, ``stridemap simulate --help``),
not from the engine's code: it imports neither ``stridemap`` nor CasADi nor the generated
equations. Only the parameter *values* are the templates' (``stridemap models scout2``: Table 2.3)
and the drive's (the documented defaults of ``DriveParams``).

The model
---------
One rigid body (mass m, pitch inertia I about its centre of mass C = (x, y), pitch θ > 0 nose up)
and n massless prismatic legs. Leg i is pinned at a hip fixed in the body, at body-frame offset
(a_i, c_i) from C along the body axes b_x = (cos θ, sin θ), b_y = (−sin θ, cos θ):

    h_i = C + a_i b_x + c_i b_y        (Scout II: a = ∓L, c = 0; the monopod: a = 0, c = −d).

In flight a leg is held at its absolute touchdown angle γ_td (from the vertical, toe ahead of the
hip); it touches down when its hip descends to height l0 cos γ_td, and its toe is pinned at
x_toe = h_x + l0 sin γ_td, y = 0. In stance the leg vector r = h − toe gives the length l = |r| and
the absolute angle γ = atan2(−r_x, r_y) (x_hip = x_toe − l sin γ, y_hip = l cos γ); the hip angle
relative to the body is φ = γ − θ. The legs being massless, the body's Lagrange equations with the
toes pinned are

    diag(m, m, I) q̈ = −m g e_y + Σ_stance [ −(k (l − l0) + b l̇) ∂l/∂q + τ ∂φ/∂q ],   q = (x, y, θ),

i.e. the spring potential ½ k (l − l0)², the Rayleigh dissipation ½ b l̇² and the hip power
Π = τ φ̇ of every stance leg (thesis Eq. 2.25). A stance ends when l returns to l0 (lift-off,
l̇ > 0); the stride ends at the flight apex (ẏ = 0 from above) once every leg has touched down and
lifted off. A lifted leg is held at its absolute lift-off angle γ_lo; if its hip descends to
l0 cos γ_lo before the apex, the leg would touch the ground a second time and the stride is
refused (:class:`PeerExtraTouchdown`).

The controller (Section 1.4): per leg a touchdown angle γ_td, a sweep torque T >= 0 and a sweep
limit γ_sweep. From touchdown the commanded hip torque is τ_cmd = −T while the sweep indicator
h = φ − γ_sweep (``reference="body"``) or γ − γ_sweep (``"ground"``) is positive; at its downward
zero crossing the torque is removed (coast, τ_cmd = 0) until lift-off. A leg that touches down
with h <= 0 (or T = 0) coasts the whole stance.

The drive (Section 2.6, per virtual leg of n motors, gear N, efficiency η): the command current
i_cmd = τ_cmd / (n η N K_T) with polarity s = sign(τ_cmd). In current mode i = i_cmd and the
supply current is s i = |i_cmd|; voltage-limited, i = (s V_b − K_ω N φ̇) / R_A and the supply s i.
The battery V_b = V_nom − R_in i_b with i_b = i_aux + Σ n s i (closed form below). The motor torque
K_T i reaches the hip as n η N K_T i while the motor drives the hip and n N K_T i / η while the
hip back-drives it. The regime indicator g = (n η N K_T / R_A)(V_b − s K_ω N φ̇) − s τ_cmd is
> 0 in current mode; the power-flow indicator is s φ̇ in current mode, s i voltage-limited.

Between events the discrete state (contacts, sweep/coast, every sweeping leg's regime) is fixed,
so the right-hand side is smooth; every switch is a terminal event of ``solve_ivp`` (DOP853) and
the integration restarts from the event state. The regimes are decided afresh (the unique
consistent set, current mode at g = 0) at the start of every stance sweep and whenever a
touchdown, a sweep limit or a lift-off changes the current draw; at a regime or power-flow event
only the switching leg changes. Integrated with the state: W_hip = ∫ Σ τ φ̇ dt,
W_damp = ∫ Σ b l̇² dt, W_el = ∫ V_b i_b dt (at the battery terminals, i_aux for the whole stride).

Example
-------
>>> import numpy as np
>>> body = scout2_body(b=90.0)
>>> ctrl = PeerController(touchdown=tuple(np.deg2rad([24, 10])), torque=(15.0, 15.0), sweep_limit=(0.0, 0.0))
>>> s = stride(body, PeerDrive(), ctrl, [0.33, 0.0, 1.0, 1.5])
>>> s.label_sequence
('back_touchdown', 'front_touchdown', 'back_liftoff', 'front_liftoff', 'apex')
>>> bool(abs(s.energy_end - s.energy_start - (s.hip_work - s.damper_loss)) < 1e-9 * s.energy_start)
True
"""
from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field

import numpy as np
from scipy.integrate import solve_ivp

#: Table 2.3 with 3520 N/m per physical leg, two physical legs per virtual leg (docs/conventions.md)
SCOUT2 = dict(m=19.32, I=1.092, L=0.276, l0=0.323, k=7040.0, g=9.81)


#: [s] events are not looked for this close after the event that starts a segment
START_GUARD = 1e-12


class PeerError(RuntimeError):
    """The peer refuses the stride (the reason in the message)."""


class PeerExtraTouchdown(PeerError):
    """A lifted leg, held at its lift-off angle, would touch the ground again before the apex."""


class PeerNoApex(PeerError):
    """The last lift-off happens while the body descends (ẏ < 0): no flight apex follows."""


@dataclass(frozen=True)
class PeerLeg:
    """One massless spring leg: hip at body-frame offset (a, c), stiffness k, rest length l0, damping b."""

    name: str
    a: float
    c: float
    k: float
    l0: float
    b: float = 0.0

    def event(self, what: str) -> str:
        return f"{self.name}_{what}" if self.name else what


@dataclass(frozen=True)
class PeerBody:
    """One rigid body (m, I) under gravity g, and its legs; ``pitching=False``: a point mass (θ ≡ 0).

    The apex state is (y, θ, ẋ, θ̇) for a pitching body, (y, ẋ) for a point mass.
    """

    m: float
    I: float
    g: float
    legs: tuple
    pitching: bool = True


def scout2_body(b: float = 0.0, **changes) -> PeerBody:
    """Scout II (Table 2.3): hips at ∓L along the body axis, virtual legs of 7040 N/m, damping b."""
    p = {**SCOUT2, **changes}
    legs = tuple(PeerLeg(n, a, 0.0, p["k"], p["l0"], b) for n, a in (("back", -p["L"]), ("front", p["L"])))
    return PeerBody(p["m"], p["I"], p["g"], legs)


def monopod_body(m=80.0, I=7.2, d=0.1, l0=1.0, k=20000.0, b=0.0, g=9.81) -> PeerBody:
    """The monopod example template: one leg, hip a distance d below the centre of mass (c = −d)."""
    return PeerBody(m, I, g, (PeerLeg("", 0.0, -d, k, l0, b),))


def damped_slip_body(m=80.0, l0=1.0, k=20000.0, c=0.0, g=9.81) -> PeerBody:
    """The damped SLIP example template: a point mass, its hip torque on the absolute leg angle."""
    return PeerBody(m, 1.0, g, (PeerLeg("", 0.0, 0.0, k, l0, c),), pitching=False)


@dataclass(frozen=True)
class PeerDrive:
    """The Section 2.6 drive's constants (the values of ``DriveParams``' documented defaults)."""

    V_nom: float = 24.4
    R_in: float = 0.15
    K_T: float = 0.0389
    K_omega: float = 0.0389
    R_A: float = 1.16
    N: float = 72.38 * 48.0 / 34.0
    eta: float = 0.68 * 0.96
    n: int = 2
    i_aux: float = 0.0

    def replace(self, **changes) -> "PeerDrive":
        return PeerDrive(**{**self.__dict__, **changes})


@dataclass(frozen=True)
class PeerController:
    """Per leg touchdown angle [rad], sweep torque T >= 0 [N m], sweep limit [rad]; the sweep reference."""

    touchdown: tuple
    torque: tuple
    sweep_limit: tuple
    reference: str = "body"


@dataclass(frozen=True)
class Regime:
    """A sweeping leg's drive regime: polarity s, voltage-limited, driving (power motor → hip)."""

    s: int
    limited: bool
    driving: bool


@dataclass(frozen=True)
class PeerStride:
    """One stride of the peer: the next apex (y, θ, ẋ, θ̇) and what the stride did."""

    next: np.ndarray
    stride_time: float
    x_advance: float
    hip_work: float
    damper_loss: float
    battery_energy: float
    energy_start: float
    energy_end: float
    label_sequence: tuple
    event_times: dict
    liftoff: np.ndarray
    sweep_time: np.ndarray
    limited_time: np.ndarray
    events: tuple = field(default=())      # every event, drive switches included: (time, name)
    redecided: tuple = field(default=())   # (time, leg, old Regime, new Regime) at others' events


# -- the drive --------------------------------------------------------------------------------------
def battery_voltage(dr: PeerDrive, cmd, speed, regimes: dict) -> float:
    """V_b of a regime set; ``regimes`` maps a sweeping leg to its Regime (other legs draw nothing).

    V_b = (V_nom − R_in (i_aux + Σ_C n s i_cmd) + (R_in K_ω / R_A) Σ_S n s ω) / (1 + R_in n_S / R_A).
    """
    num, den = dr.V_nom - dr.R_in * dr.i_aux, 1.0
    for j, r in regimes.items():
        if r.limited:
            num += dr.R_in * dr.K_omega / dr.R_A * dr.n * r.s * dr.N * speed[j]
            den += dr.R_in * dr.n / dr.R_A
        else:
            num -= dr.R_in * dr.n * r.s * cmd[j] / (dr.n * dr.eta * dr.N * dr.K_T)
    return num / den


def leg_current(dr: PeerDrive, cmd_j, speed_j, r: Regime, V_b) -> float:
    """Motor current [A]: the commanded one in current mode, (s V_b − K_ω ω) / R_A voltage-limited."""
    if r.limited:
        return (r.s * V_b - dr.K_omega * dr.N * speed_j) / dr.R_A
    return cmd_j / (dr.n * dr.eta * dr.N * dr.K_T)


def hip_torque(dr: PeerDrive, current, r: Regime) -> float:
    """n η N K_T i driving, n N K_T i / η back-driven."""
    eff = dr.eta if r.driving else 1.0 / dr.eta
    return dr.n * eff * dr.N * dr.K_T * current


def regime_indicator(dr: PeerDrive, cmd_j, speed_j, r: Regime, V_b) -> float:
    return dr.n * dr.eta * dr.N * dr.K_T / dr.R_A * (V_b - r.s * dr.K_omega * dr.N * speed_j) - r.s * cmd_j


def flow_indicator(dr: PeerDrive, cmd_j, speed_j, r: Regime, V_b) -> float:
    if r.limited:
        return r.s * leg_current(dr, cmd_j, speed_j, r, V_b)
    return r.s * speed_j


def decide_regimes(dr: PeerDrive, cmd, speed, sweeping) -> dict:
    """The consistent regimes of the sweeping legs (fewest voltage-limited first; g = 0: current mode)."""
    sweeping = list(sweeping)
    for n_lim in range(len(sweeping) + 1):
        for lim in itertools.combinations(sweeping, n_lim):
            trial = {j: Regime(int(np.sign(cmd[j])), j in lim, True) for j in sweeping}
            V_b = battery_voltage(dr, cmd, speed, trial)
            ok = all((regime_indicator(dr, cmd[j], speed[j], r, V_b) <= 0) if r.limited
                     else (regime_indicator(dr, cmd[j], speed[j], r, V_b) >= 0) for j, r in trial.items())
            if ok:
                return {j: Regime(r.s, r.limited, bool(flow_indicator(dr, cmd[j], speed[j], r, V_b) > 0))
                        for j, r in trial.items()}
    raise PeerError("no consistent drive regime")


# -- the body and its legs --------------------------------------------------------------------------
def hip(leg: PeerLeg, q):
    """Hip position and its derivative with respect to θ."""
    x, y, th = q
    c, s = math.cos(th), math.sin(th)
    h = np.array([x + leg.a * c - leg.c * s, y + leg.a * s + leg.c * c])
    dh = np.array([-leg.a * s - leg.c * c, leg.a * c - leg.c * s])
    return h, dh


def hip_velocity(leg, q, qd):
    h, dh = hip(leg, q)
    return np.array([qd[0], qd[1]]) + dh * qd[2]


def stance_leg(leg: PeerLeg, toe: float, q, qd):
    """l, γ, φ of a stance leg, their gradients ∂/∂q and rates."""
    h, dh = hip(leg, q)
    r = h - np.array([toe, 0.0])
    l2 = r @ r
    l = math.sqrt(l2)
    dr = np.array([[1.0, 0.0, dh[0]], [0.0, 1.0, dh[1]]])     # ∂r/∂q
    Jl = (r @ dr) / l
    Jg = (-r[1] * dr[0] + r[0] * dr[1]) / l2                 # γ = atan2(−r_x, r_y)
    Jp = Jg - np.array([0.0, 0.0, 1.0])
    gamma = math.atan2(-r[0], r[1])
    return l, gamma, gamma - q[2], Jl, Jp, Jl @ qd, Jp @ qd


def energy(body: PeerBody, q, qd, stance: dict) -> float:
    e = 0.5 * body.m * (qd[0] ** 2 + qd[1] ** 2) + 0.5 * body.I * qd[2] ** 2 + body.m * body.g * q[1]
    for j, toe in stance.items():
        leg = body.legs[j]
        l = stance_leg(leg, toe, q, qd)[0]
        e += 0.5 * leg.k * (l - leg.l0) ** 2
    return e


# -- one stride ---------------------------------------------------------------------------------------
def stride(body: PeerBody, dr: PeerDrive | None, ctrl: PeerController, x0, *, rtol=1e-12, atol=1e-12,
           t_max=4.0) -> PeerStride:
    """One apex-to-apex stride from x0 (see :class:`PeerBody`) under ``ctrl`` (see the module docstring).

    ``dr=None``: an ideal torque source instead of the drive (the hip receives τ_cmd = −T while
    sweeping, no battery): a template's own constant hip torque τ = −T for the whole stance when
    the sweep limit is out of reach.

    Every regime of a leg that keeps sweeping through another leg's touchdown, sweep limit or
    lift-off and that the afresh decision there changes is listed in ``redecided``.
    """
    nl = len(body.legs)
    legs = body.legs
    if body.pitching:
        y0, th0, xd0, thd0 = (float(v) for v in x0)
    else:
        (y0, xd0), th0, thd0 = (float(v) for v in x0), 0.0, 0.0
    z = np.array([0.0, y0, th0, xd0, 0.0, thd0, 0.0, 0.0, 0.0])
    t = 0.0
    mode = ["flight"] * nl                     # flight (before touchdown) / stance / lifted
    toe = [None] * nl
    sweeping = [False] * nl
    regimes: dict = {}
    lo_angle = [None] * nl
    sweep_time, limited_time = np.zeros(nl), np.zeros(nl)
    sequence, events, event_times, redecided = [], [], {}, []
    e_start = energy(body, z[:3], z[3:6], {})
    for j, leg in enumerate(legs):
        h, _ = hip(leg, z[:3])
        if h[1] <= leg.l0 * math.cos(ctrl.touchdown[j]):
            raise PeerError(f"leg {leg.name!r} starts below its touchdown height")

    def cmd_of():
        return [-ctrl.torque[j] if sweeping[j] else 0.0 for j in range(nl)]

    def speeds(q, qd):
        out = [0.0] * nl
        for j in range(nl):
            if mode[j] == "stance":
                out[j] = stance_leg(legs[j], toe[j], q, qd)[6]
        return out

    def drive_state(q, qd):
        """(commands, speeds, V_b, hip torques, battery power) in the fixed regime set."""
        cmd, sp = cmd_of(), speeds(q, qd)
        if dr is None:                         # an ideal torque source: the hip receives the command
            return cmd, sp, 0.0, cmd, 0.0
        V_b = battery_voltage(dr, cmd, sp, regimes)
        tau = [0.0] * nl
        i_b = dr.i_aux
        for j, r in regimes.items():
            i = leg_current(dr, cmd[j], sp[j], r, V_b)
            tau[j] = hip_torque(dr, i, r)
            i_b += dr.n * r.s * i
        return cmd, sp, V_b, tau, V_b * i_b

    def rhs(_t, zz):
        q, qd = zz[:3], zz[3:6]
        _, _, _, tau, p_el = drive_state(q, qd)
        Q = np.array([0.0, -body.m * body.g, 0.0])
        w_hip = w_damp = 0.0
        for j in range(nl):
            if mode[j] != "stance":
                continue
            leg = legs[j]
            l, _, _, Jl, Jp, ld, pd = stance_leg(leg, toe[j], q, qd)
            Q += -(leg.k * (l - leg.l0) + leg.b * ld) * Jl + tau[j] * Jp
            w_hip += tau[j] * pd
            w_damp += leg.b * ld * ld
        qdd = Q / np.array([body.m, body.m, body.I])
        if not body.pitching:
            qdd[2] = 0.0
        return np.concatenate([qd, qdd, [w_hip, w_damp, p_el]])

    def redecide(q, qd):
        nonlocal regimes
        if dr is None:
            return
        cmd, sp = cmd_of(), speeds(q, qd)
        new = decide_regimes(dr, cmd, sp, [j for j in range(nl) if sweeping[j]])
        for j in set(new) & set(regimes):
            if new[j] != regimes[j]:
                redecided.append((t, legs[j].name, regimes[j], new[j]))
        regimes = new

    def sweep_h(j, q):
        leg = legs[j]
        gamma = stance_leg(leg, toe[j], q, np.zeros(3))[1]
        ang = gamma - q[2] if ctrl.reference == "body" else gamma
        return ang - ctrl.sweep_limit[j]

    while True:
        evs, kinds = [], []

        def add(fun, direction, kind, t0=t):
            # an indicator that the last event has just zeroed (a lifted leg's height above its
            # lift-off touchdown height, a toggled drive regime's indicator) must not fire again
            # at once: within START_GUARD of the segment's start it reads as on its safe side
            def guarded(tt, zz):
                return float(direction) * -1.0 if tt - t0 < START_GUARD else fun(tt, zz)

            guarded.terminal, guarded.direction = True, direction
            evs.append(guarded)
            kinds.append(kind)

        for j in range(nl):
            leg = legs[j]
            if mode[j] == "flight":
                ytd = leg.l0 * math.cos(ctrl.touchdown[j])
                add(lambda tt, zz, leg=leg, ytd=ytd: hip(leg, zz[:3])[0][1] - ytd, -1, ("touchdown", j))
            elif mode[j] == "lifted":
                ylo = leg.l0 * math.cos(lo_angle[j])
                add(lambda tt, zz, leg=leg, ylo=ylo: hip(leg, zz[:3])[0][1] - ylo, -1, ("retouch", j))
            else:
                add(lambda tt, zz, leg=leg, j=j: stance_leg(leg, toe[j], zz[:3], zz[3:6])[0] - leg.l0, +1,
                    ("liftoff", j))
                if sweeping[j]:
                    add(lambda tt, zz, j=j: sweep_h(j, zz[:3]), -1, ("sweep", j))
                if sweeping[j] and dr is not None:
                    r = regimes[j]

                    def g_fun(tt, zz, j=j, r=r):
                        cmd, sp, V_b, _, _ = drive_state(zz[:3], zz[3:6])
                        return regime_indicator(dr, cmd[j], sp[j], r, V_b)

                    def f_fun(tt, zz, j=j, r=r):
                        cmd, sp, V_b, _, _ = drive_state(zz[:3], zz[3:6])
                        return flow_indicator(dr, cmd[j], sp[j], r, V_b)

                    add(g_fun, +1 if r.limited else -1, ("regime", j))
                    add(f_fun, +1 if not r.driving else -1, ("flow", j))
        if all(m == "lifted" for m in mode):
            add(lambda tt, zz: zz[4], -1, ("apex", None))
        sol = solve_ivp(rhs, (t, t_max), z, method="DOP853", rtol=rtol, atol=atol, events=evs)
        if sol.status != 1:
            raise PeerError(f"no event before t_max = {t_max} s (status {sol.status}: {sol.message})")
        hits = [(sol.t_events[i][0], i) for i in range(len(evs)) if len(sol.t_events[i])]
        t_e, i_e = min(hits)
        z_e = sol.y_events[i_e][0]
        dt = t_e - t
        for j in range(nl):
            sweep_time[j] += dt if sweeping[j] else 0.0
            limited_time[j] += dt if j in regimes and regimes[j].limited else 0.0
        t, z = t_e, z_e.copy()
        kind, j = kinds[i_e]
        q, qd = z[:3], z[3:6]
        if kind == "apex":
            events.append((t, "apex"))
            sequence.append("apex")
            event_times["apex"] = t
            break
        leg = legs[j]
        if kind == "retouch":
            raise PeerExtraTouchdown(f"leg {leg.name!r} would touch the ground again at t = {t:.9f} s")
        if kind == "touchdown":
            h, _ = hip(leg, q)
            toe[j] = h[0] + leg.l0 * math.sin(ctrl.touchdown[j])
            mode[j] = "stance"
            sweeping[j] = (ctrl.torque[j] > 0 or (dr is None and ctrl.torque[j] != 0)) and sweep_h(j, q) > 0
            name = leg.event("touchdown")
            redecide(q, qd)
        elif kind == "liftoff":
            lo_angle[j] = stance_leg(leg, toe[j], q, qd)[1]
            mode[j], sweeping[j] = "lifted", False
            name = leg.event("liftoff")
            redecide(q, qd)
            if hip_velocity(leg, q, qd)[1] < 0:
                raise PeerExtraTouchdown(f"leg {leg.name!r} lifts off with its hip descending at t = {t:.9f} s")
            if all(m == "lifted" for m in mode) and qd[1] < 0:
                raise PeerNoApex(f"the last lift-off is at t = {t:.9f} s while descending: no apex follows")
        elif kind == "sweep":
            sweeping[j] = False
            name = leg.event("sweep_limit")
            redecide(q, qd)
        elif kind == "regime":
            r = regimes[j]
            regimes[j] = Regime(r.s, not r.limited, r.driving)
            name = leg.event("limited" if not r.limited else "current_mode")
        else:
            r = regimes[j]
            regimes[j] = Regime(r.s, r.limited, not r.driving)
            name = leg.event("back_driven" if r.driving else "driving")
        events.append((t, name))
        if kind in ("touchdown", "liftoff"):
            sequence.append(name)
            event_times[name] = t
    q, qd = z[:3], z[3:6]
    apex = [q[1], q[2], qd[0], qd[2]] if body.pitching else [q[1], qd[0]]
    return PeerStride(next=np.array(apex), stride_time=t, x_advance=q[0],
                      hip_work=z[6], damper_loss=z[7], battery_energy=z[8], energy_start=e_start,
                      energy_end=energy(body, q, qd, {}), label_sequence=tuple(sequence),
                      event_times=event_times, liftoff=np.array(lo_angle, dtype=float),
                      sweep_time=sweep_time, limited_time=limited_time, events=tuple(events),
                      redecided=tuple(redecided))
