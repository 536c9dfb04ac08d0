"""The stride as one hybrid ODE: leg modes, event indicators and transitions.

Each leg carries its own mode (0: flight before touchdown, 1: stance, 2: flight
after lift-off), so the phase at any instant is looked up from the contact
pattern in the gait table and *any* order of events the dynamics produce is
followed. The events (Section 2.5.5) are zero-crossings, positive → negative, of

* touchdown of leg i (mode 0):  y_hip,i − l0 cos γ_i^td      (Eqs. 2.10, 2.48a-b)
* lift-off of leg i (mode 1):   l0 − l_i                     (Eqs. 2.11, 2.48c-d)
* apex (all legs in mode 2):    ẏ                            (Eq. 3.15)

and of the fault indicators that end a stride which leaves the gait table:

* ground contact:               y_hip,i                      (the body reaches the ground)
* re-touch of leg i (mode 2):   y_hip,i − l0 cos γ_i^lo      (the lifted-off leg, held at its
  lift-off angle until the apex (Section 4.2), would strike the ground a second time)
* pitch past vertical:          cos θ                        (Scout II)

With ``turning_points`` (the interpreted ``erk`` path, which sees a crossing only as a sign
change at its step ends) each leg also has a direction flag and a turning-point event: the
hip's highest / lowest point in flight (ẏ_hip = 0) and the leg's maximum compression in stance
(l̇ = 0). The lift-off indicator is armed only after the maximum compression, so it never
starts at zero; at a hip's lowest point an indicator below zero means the step went across a
touchdown height and back: a re-touch fault for a lifted-off leg, and for a leg before its
touchdown a refusal (``FAULT_GRAZE``: its time cannot be located). The compiled DOP853 driver
finds such crossings itself (cubic Hermite checks, a step cap after each event) and runs
without these events.

General strides (``Model.general``: a section other than the flight apex, legs that cycle back
to swing, a relabelling; issue 11 item 4). The stride starts in the contact state of its section
(``Gait.section``: the section leg in stance with its toe placed, the other legs in swing) and
ends at a *section* event, which replaces the apex:

* vertical orientation of the end leg:   x_toe,e − x_hip,e   (with the end leg alone in stance)
* apex of the end leg's single stance:   ẏ                   (with the end leg alone in stance)

where the end leg is the section leg mapped back through the relabelling (a biped ends at the
other leg's vertical and swaps). With ``cycle`` a leg returns to swing after its lift-off: it
waits (mode 2) until it is *armed* (mode 0, held at its touchdown angle) — in the transition if
its hip is more than ``ARM_HEIGHT`` above its touchdown height and no other leg is waiting to
touch down, else at its re-arm event

* re-arm of leg i (mode 2, no other leg in mode 0, no other leg j waiting with t_lo,j < t_lo,i):
  −(y_hip,i − l0 cos γ_i^td)

(a swing leg that starts the stride below its touchdown height waits with t_lo = −1, so the
stance leg lifting off cannot overtake it: the legs alternate, as in running)
so a leg may touch down and lift off any number of times between sections (counted in
``n_td``, ``n_lo``). The apex lift-off checks (descending, re-touch) do not apply.

Simultaneous events of different legs are applied in one transition, each at its own instant
(see ``HybridSystem._cascade``), so that A and B stay exact where events coincide (the pronk).

An inactive indicator is held at +1. Transitions switch the leg mode, place the
toe at touchdown (x_toe = x_hip + l0 sin γ^td), and record event times and
lift-off angles in states that are constant between events; the apex (or a fault)
freezes the dynamics, so the state at the end of the integration horizon is the
apex state. With massless legs there is no velocity jump at any event
(Section 3.4.1); the event-time (saltation) terms of the Jacobian come from
CasADi's event sensitivities.

Example
-------
>>> from stridemap.core.model import get_model
>>> from stridemap.core.hybrid import HybridSystem
>>> hs = HybridSystem(get_model("slip"))
>>> [e.name for e in hs.events]
['touchdown', 'liftoff', 'apex', 'ground', 'retouch']
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from .gait import APEX
from .actuation import HipActuation
from .model import Model

__all__ = ["EventSpec", "HybridSystem", "check_controllable", "FAULT_NONE", "FAULT_DESCENDING", "FAULT_TENSION", "FAULT_PITCH",
           "FAULT_GROUND", "FAULT_RETOUCH", "FAULT_GRAZE", "SIMULTANEOUS_TOL", "COINCIDENT_TIME"]

#: Time [s] within which another event counts as coinciding with the one located and is applied
#: in the same transition (casadi does not detect a crossing that starts within rounding of
#: zero after a restart; the first-order shift to it changes the state by O(δ²) only).
COINCIDENT_TIME = 1e-10
#: Indicator value [m] at or below which a lift-off indicator counts as zero at a maximum
#: compression (a stance whose compression is below the resolution of l).
SIMULTANEOUS_TOL = 1e-12

#: Height [m] above its touchdown height at which a waiting cycling leg is armed in a transition
#: (a leg exactly at it, e.g. the other leg's touchdown height in a flight, is left to its
#: "rearm" event, so that rounding never arms a leg that is descending through its touchdown).
ARM_HEIGHT = 1e-9

FAULT_NONE = 0
#: The last lift-off happened with ẏ < 0: no apex can follow.
FAULT_DESCENDING = -1
#: At a touchdown the hip moves away from the toe (l̇ > 0): the massless leg would pull.
FAULT_TENSION = -2
#: The torso pitched past the vertical (|θ| = 90°).
FAULT_PITCH = -3
#: A touchdown indicator was below zero at a hip's lowest point: the integrator stepped over a
#: grazing touchdown whose time it cannot locate (turning-point detection, erk path only).
FAULT_GRAZE = -4
#: The hip of leg i reached the ground: fault code FAULT_GROUND + i.
FAULT_GROUND = 1
#: Leg i, lifted off, would touch the ground again before the apex: FAULT_RETOUCH + i.
FAULT_RETOUCH = 101


@dataclass(frozen=True)
class EventSpec:
    """One zero-crossing event: its name, kind and leg (``None`` for apex and pitch)."""

    name: str
    kind: str
    leg: int | None


def check_controllable(model) -> None:
    """Raise a ValueError unless ``model`` has a body pitch and one hip torque per leg (what the
    bounding controller of :mod:`stridemap.robot.controller` drives).

    >>> from stridemap import get_model
    >>> check_controllable(get_model("scout2"))
    >>> check_controllable(get_model("slip"))
    Traceback (most recent call last):
    ...
    ValueError: model 'slip' has no hip torque per leg and body pitch: the bounding controller needs one (it has inputs ())
    """
    m = model
    if len(m.generated.INPUTS) != m.nlegs or m.pitch_index is None:
        raise ValueError(f"model {m.name!r} has no hip torque per leg and body pitch: the bounding controller "
                         f"needs one (it has inputs {m.generated.INPUTS})")


class HybridSystem:
    """Hybrid ODE of one apex-to-apex stride of ``model``.

    State layout (``self.index``): q, q̇ (Cartesian), per leg mode, toe x,
    touchdown time, lift-off time, lift-off angle; then clock, done and fault code (the
    clock stops with the stride, so its final value is the apex or fault time).
    Parameters: the touchdown angles, then the model parameter vector
    (``Model.param_vector``). With ``passive`` the accelerations are built with b = τ = 0
    substituted (the conservative model of Section 3.4), which is cheaper.
    """

    def __init__(self, model: Model, *, passive: bool = False, turning_points: bool = False, controller=None,
                 coincident_time: float = COINCIDENT_TIME):
        if not (0 < coincident_time <= 1e-6):
            raise ValueError(f"coincident_time must be in (0, 1e-6] s, got {coincident_time!r}")
        #: [s] the window of ``_cascade`` (COINCIDENT_TIME; wider for an integrator that locates
        #: event times less precisely, e.g. CVODES in ``returnmap._cvodes_integrator``)
        self.coincident_time = float(coincident_time)
        self.model = model
        self.passive = passive
        self.turning_points = turning_points
        self.controller = controller
        nq, nl = model.nq, model.nlegs
        gait = model.gait
        #: a general stride (events.py module docstring, "General strides"): another section,
        #: legs that cycle back to swing, a relabelling; False keeps the apex-to-apex stride as is
        self.general = model.general
        self.cycle = gait.cycle
        self.section = gait.section
        #: per leg, the index in p of its touchdown angle; the ground heights follow the angles
        self.td_index = model.touchdown_inputs
        self.n_td = len(model.input_names)
        if controller is not None:
            if self.general:
                raise ValueError(f"model {model.name!r}: the bounding controller needs the apex-to-apex stride")
            self._check_controller(controller)
        names = [f"q{i}" for i in range(nq)] + [f"qd{i}" for i in range(nq)]
        for i in range(nl):
            names += [f"mode{i}", f"toe{i}", f"t_td{i}", f"t_lo{i}", f"gamma_lo{i}"]
            if model.general:  # a leg may touch down and lift off several times: count them
                names += [f"n_td{i}", f"n_lo{i}"]
            if turning_points:
                names.append(f"rising{i}")
            if controller is not None:  # controller mode and drive regime flags (constant between events)
                names += [f"sweep{i}", f"vlim{i}", f"drv{i}"]
        if controller is not None:  # energy flows: hip work, damper loss, battery energy; time
            # each leg spends sweeping and voltage-limited
            names += ["W_hip", "W_damp", "W_el"] + [f"t_sweep{i}" for i in range(nl)] + [f"t_vlim{i}" for i in range(nl)]
        # the clock stops when the stride ends, so its final value is the apex (or fault) time
        names += ["clock", "done", "fault"]
        self.state_names = tuple(names)
        self.index = {n: k for k, n in enumerate(names)}
        self.nz = len(names)
        #: the map inputs in p: each leg's touchdown angle, then the ground height under each
        #: leg's next touchdown (0 on flat ground); the model parameter vector follows
        #: with a controller, each leg's sweep torque and sweep limit follow (controller inputs)
        self.n_inputs = 4 * nl if controller is not None else self.n_td + nl
        self.np = self.n_inputs + model.n_param_vector
        ev = []
        for i in range(nl):
            ev.append(EventSpec(model.gait.event_name(i, "touchdown"), "touchdown", i))
            ev.append(EventSpec(model.gait.event_name(i, "liftoff"), "liftoff", i))
        if self.general:
            ev.append(EventSpec(self.section.event, "section", self.section.end_leg))
        else:
            ev.append(EventSpec(APEX, "apex", None))
        # a cycling leg swings forward after lift-off: it cannot re-touch at its lift-off angle,
        # it is armed again ("rearm") once its hip is above its touchdown height
        for kind in ("ground", "rearm") if self.cycle else ("ground", "retouch"):
            ev += [EventSpec(model.gait.event_name(i, kind), kind, i) for i in range(nl)]
        if model.pitch_index is not None:
            ev.append(EventSpec("pitch", "pitch", None))
        if turning_points:
            ev += [EventSpec(model.gait.event_name(i, "turn"), "turn", i) for i in range(nl)]
        if controller is not None:
            for kind in ("sweep", "regime", "flow"):
                ev += [EventSpec(model.gait.event_name(i, kind), kind, i) for i in range(nl)]
        self.events = tuple(ev)
        self._build()

    # -- helpers ----------------------------------------------------------------------
    def _s(self, Z, name):
        return Z[self.index[name]]

    def _parts(self, Z, P):
        m, nq, nl = self.model, self.model.nq, self.model.nlegs
        q = Z[0:nq]
        qd = Z[nq:2 * nq]
        modes = [self._s(Z, f"mode{i}") for i in range(nl)]
        toe = ca.vertcat(*[self._s(Z, f"toe{i}") for i in range(nl)])
        gam = [P[self.td_index[i]] for i in range(nl)]
        pv = P[self.n_inputs:]
        return q, qd, modes, toe, gam, pv

    def _mechanics(self, Z, P, contact, pv_dyn):
        """The field of q, q̇ and the clock (zero elsewhere) with the legs ``contact`` (0/1, symbolic
        or constant) in stance: Eq. (3.14) in the phase they select, frozen once ``done``."""
        model, nq, nl = self.model, self.model.nq, self.model.nlegs
        q, qd, toe = Z[0:nq], Z[nq:2 * nq], ca.vertcat(*[self._s(Z, f"toe{i}") for i in range(nl)])
        live = 1 - self._s(Z, "done")
        qdd = model.accelerations(q, qd, toe, contact, pv_dyn, ground=[P[self.n_td + i] for i in range(nl)])
        ode = ca.SX.zeros(self.nz)
        ode[0:nq] = live * qd
        ode[nq:2 * nq] = live * qdd
        ode[self.index["clock"]] = live
        return ode

    def ode_in_contact(self, legs_in_stance):
        """``dae["ode"]`` for the states whose legs in stance (``mode == 1``) are exactly
        ``legs_in_stance`` (one 0/1 flag per leg), with the flags as constants: the forces of the
        other phases are not in the expression. Within one step the modes are constant, so the
        compiled driver integrates each step with the field of its contact configuration. None
        for a controlled robot, whose field reads the modes in other ways (its drive states)."""
        if self.controller is not None:
            return None
        pv = self._parts(self.dae["x"], self.dae["p"])[5]
        pv_dyn = self.model.passive_vector(pv) if self.passive else pv
        return self._mechanics(self.dae["x"], self.dae["p"], [ca.SX(float(f)) for f in legs_in_stance], pv_dyn)

    def _on(self, q, P, i):
        """q relative to the ground under leg i (its height h_i = P[nl + i] taken off y = q[1]):
        the leg's kinematics, forces and indicators see the toe on that ground."""
        h = P[self.n_td + i]
        return ca.vertcat(q[0], q[1] - h, q[2:]) if q.numel() > 2 else ca.vertcat(q[0], q[1] - h)

    def _end_contact(self, modes):
        """The contact pattern at the end of a general stride: the end leg alone in stance."""
        out = 1
        for j, md in enumerate(modes):
            out = ca.logic_and(out, (md == 1) if j == self.section.end_leg else (md != 1))
        return out

    def _may_arm(self, Z, modes, i):
        """Leg i waits (mode 2) and no other leg is in swing waiting to touch down: a cycling leg
        is armed again only after the other swing legs have touched down. A swing leg waits too
        (mode 2) where it starts below its touchdown height, or where it lifted off earlier than
        leg i: another waiting leg j comes first if t_lo,j < t_lo,i (t_lo = −1: in swing since the
        section), so that a leg just lifted off cannot overtake it — the legs alternate."""
        out = modes[i] == 2
        t_i = self._s(Z, f"t_lo{i}")
        for j, md in enumerate(modes):
            if j != i:
                first = ca.logic_and(md == 2, self._s(Z, f"t_lo{j}") < t_i)
                out = ca.logic_and(out, ca.logic_and(md != 0, ca.logic_not(first)))
        return out

    def _rearm(self, Z, P):
        """Arm the waiting cycling legs that may be armed and are above their touchdown height."""
        if not self.cycle:
            return Z
        for i in range(self.model.nlegs):
            q, qd, modes, toe, gam, pv = self._parts(Z, P)
            g = self.model.touchdown_indicator(i, self._on(q, P, i), pv, gam[i])
            Z = ca.if_else(ca.logic_and(self._may_arm(Z, modes, i), g > ARM_HEIGHT), self._arm(Z, P, i), Z)
        return Z

    def _arm(self, Z, P, i):
        """Leg i in swing again, held at its touchdown angle (mode 0)."""
        new = ca.SX(Z)
        new[self.index[f"mode{i}"]] = 0
        if self.turning_points:  # the direction its hip moves in now
            q, qd, _, _, _, pv = self._parts(Z, P)
            new[self.index[f"rising{i}"]] = ca.if_else(self._hip_vy[i](q, qd, pv) > 0, 1, 0)
        return new

    @staticmethod
    def _all_lifted(modes):
        out = 1
        for md in modes:
            out = ca.logic_and(out, md == 2)
        return out

    def _check_controller(self, controller):
        m = self.model
        if not isinstance(controller, HipActuation):
            raise ValueError(f"controller must be a HipActuation (e.g. a BoundingController), "
                             f"got {type(controller).__name__}")
        check_controllable(m)
        if controller.nlegs != m.nlegs:
            raise ValueError(f"the controller has {controller.nlegs} leg(s); model {m.name!r} has {m.nlegs}")
        if self.passive:
            raise ValueError("a controlled hybrid system cannot be passive")

    def _kinematics(self, Z, P):
        """Per leg (l, γ, l̇, γ̇), the hip speed φ̇ = γ̇ − θ̇ and the sweep-limit indicator."""
        m, nl = self.model, self.model.nlegs
        q, qd, modes, toe, gam, pv = self._parts(Z, P)
        theta, theta_dot = q[m.pitch_index], qd[m.pitch_index]
        legs = [m.leg(i, self._on(q, P, i), qd, toe, pv) for i in range(nl)]
        speed = [lg[3] - theta_dot for lg in legs]
        h_sweep = [self.controller.sweep_indicator(i, legs[i][1], theta, P[3 * nl + i]) for i in range(nl)]
        return legs, speed, h_sweep

    def _drive(self, Z, P, speed, vlim=None, drv=None):
        """The drive (flag form) of the controller flags in Z (``vlim``/``drv`` override them)."""
        nl = self.model.nlegs
        sweep = [self._s(Z, f"sweep{i}") for i in range(nl)]
        cmd = [-P[2 * nl + i] * sweep[i] for i in range(nl)]
        vlim = [self._s(Z, f"vlim{i}") for i in range(nl)] if vlim is None else vlim
        drv = [self._s(Z, f"drv{i}") for i in range(nl)] if drv is None else drv
        return self.controller.drive_flags(cmd, speed, [-sw for sw in sweep], vlim, drv)

    def _robot(self, Z, P):
        """Per leg: kinematics, hip speed φ̇ = γ̇ − θ̇, sweep flag, the drive (flag form) and the
        sweep-limit indicator; built from the controller flags in Z and its inputs in P."""
        legs, speed, h_sweep = self._kinematics(Z, P)
        sweep = [self._s(Z, f"sweep{i}") for i in range(self.model.nlegs)]
        return legs, speed, sweep, self._drive(Z, P, speed), h_sweep

    def _settle_drive(self, Z, P):
        """Drive flags consistent with the state: after a change of the commands (touchdown, sweep
        limit, lift-off) every sweeping leg is put in the regime its indicator selects. The
        regime sets are tried with fewer voltage-limited legs first (as ``drive.regimes_at``);
        the battery equation has one solution, so the first consistent set is the regime."""
        import itertools
        nl = self.model.nlegs
        new = ca.SX(Z)
        sweep = [Z[self.index[f"sweep{i}"]] for i in range(nl)]
        speed = self._kinematics(Z, P)[1]
        ones = [1] * nl
        sets = [c for n in range(nl + 1) for c in itertools.combinations(range(nl), n)]
        choice = [ca.SX(0) for _ in range(nl)]
        for chosen in reversed(sets):
            vl = [sweep[i] * (1 if i in chosen else 0) for i in range(nl)]
            dr = self._drive(Z, P, speed, vl, ones)
            ok = 1
            for i in range(nl):
                g = dr.legs[i].regime_indicator
                ok = ca.logic_and(ok, ca.logic_or(sweep[i] == 0, g <= 0 if i in chosen else g >= 0))
            choice = [ca.if_else(ok, vl[i], choice[i]) for i in range(nl)]
        dr = self._drive(Z, P, speed, choice, ones)
        for i in range(nl):
            new[self.index[f"vlim{i}"]] = choice[i]
            new[self.index[f"drv{i}"]] = ca.if_else(dr.legs[i].power_flow_indicator >= 0, 1, 0)
        return new

    def initial_state(self, x, pv=None, u=None):
        """Hybrid state at the start apex ``x`` (apex coordinates of the model).

        With ``turning_points`` the model parameter vector ``pv`` is needed too (the direction
        in which each hip moves at the apex depends on the geometry). A general stride needs
        ``pv`` and the map inputs ``u`` (touchdown angles, ground heights): the contact state at
        the section (:meth:`_section_start`).
        """
        z = [0] * self.nz
        for k, v in enumerate(self.model.apex_to_qqd(x)):
            z[k] = v
        if self.general:
            if pv is None or u is None:
                raise ValueError("initial_state of a general stride needs the parameter vector pv and the inputs u")
            return self._section_start(z, pv, u, x)
        for i in range(self.model.nlegs):
            for n in ("t_td", "t_lo"):
                z[self.index[f"{n}{i}"]] = -1
            if self.controller is not None:
                z[self.index[f"drv{i}"]] = 1
        if self.turning_points:  # the direction each hip moves in at the start apex
            if pv is None:
                raise ValueError("initial_state of a HybridSystem with turning points needs the "
                                 "parameter vector pv")
            nq = self.model.nq
            q, qd = ca.vertcat(*z[0:nq]), ca.vertcat(*z[nq:2 * nq])
            for i in range(self.model.nlegs):
                z[self.index[f"rising{i}"]] = ca.if_else(self._hip_vy[i](q, qd, pv) > 0, 1, 0)
        return z

    def initial_vector(self, x, pv, u=None) -> np.ndarray:
        """:meth:`initial_state` at a numeric apex ``x`` and parameter vector ``pv``, as an array."""
        u = None if u is None else ca.DM(np.asarray(u, float))
        return np.asarray(ca.evalf(ca.vertcat(*self.initial_state([float(v) for v in x], ca.DM(pv), u))),
                          float).ravel()

    def _section_start(self, z, pv, u, x):
        """The contact state at the section: the section's stance leg in stance (mode 1, its toe
        where the section puts it, its lift-off armed: it is compressed), every other leg in swing
        at its touchdown angle — armed (mode 0) if its hip is above its touchdown height, else, for
        a cycling leg, waiting (mode 2) to be armed when it rises above it."""
        m, nq, nl = self.model, self.model.nq, self.model.nlegs
        P = ca.vertcat(u, pv)
        q, qd = ca.vertcat(*z[0:nq]), ca.vertcat(*z[nq:2 * nq])
        toes = m.section_toes(q, pv, x)
        for i in range(nl):
            z[self.index[f"t_td{i}"]] = -1
            z[self.index[f"t_lo{i}"]] = -1
            z[self.index[f"toe{i}"]] = toes[i]
            if i == self.section.leg:
                z[self.index[f"mode{i}"]] = 1
                continue
            g = m.touchdown_indicator(i, self._on(q, P, i), pv, P[self.td_index[i]])
            z[self.index[f"mode{i}"]] = ca.if_else(g > 0, 0, 2) if self.cycle else 0
            if self.turning_points:
                z[self.index[f"rising{i}"]] = ca.if_else(self._hip_vy[i](q, qd, pv) > 0, 1, 0)
        return z

    def _build(self):
        model, nq, nl = self.model, self.model.nq, self.model.nlegs
        qs, qds, ps = ca.SX.sym("q", nq), ca.SX.sym("qd", nq), ca.SX.sym("p", model.n_param_vector)
        self._hip_vy = [ca.Function(f"hip_vy{i}", [qs, qds, ps],
                                    [ca.jtimes(model.hip(i, qs, ps)[1], qs, qds)]) for i in range(nl)]
        Z = ca.SX.sym("z", self.nz)
        P = ca.SX.sym("p", self.np)
        q, qd, modes, toe, gam, pv = self._parts(Z, P)
        done = self._s(Z, "done")
        live = 1 - done
        contact = [md == 1 for md in modes]
        pv_dyn = model.passive_vector(pv) if self.passive else pv
        if self.controller is not None:
            # the hip torques are what the drive delivers (the parameters' constant tau are replaced)
            legs, speed, sweep, dr, h_sweep = self._robot(Z, P)
            p_only, _ = model.split_param_vector(pv)
            pv_dyn = ca.vertcat(p_only, *[dr.legs[i].torque for i in range(nl)])
        ode = self._mechanics(Z, P, contact, pv_dyn)
        if self.controller is not None:
            b = model.param(pv, "b")
            hip = sum(ca.if_else(contact[i], dr.legs[i].mechanical_power, 0) for i in range(nl))
            damp = sum(ca.if_else(contact[i], b * legs[i][2] ** 2, 0) for i in range(nl))
            ode[self.index["W_hip"]] = live * hip
            ode[self.index["W_damp"]] = live * damp
            ode[self.index["W_el"]] = live * dr.battery_power
            for i in range(nl):
                ode[self.index[f"t_sweep{i}"]] = live * sweep[i]
                ode[self.index[f"t_vlim{i}"]] = live * self._s(Z, f"vlim{i}")
        one = ca.SX(1)
        all_off = self._all_lifted(modes)
        l0 = model.param(pv, "l0")
        zero = []
        for e in self.events:
            i = e.leg
            if e.kind == "touchdown":
                g = model.touchdown_indicator(i, self._on(q, P, i), pv, gam[i])
                zero.append(ca.if_else(ca.logic_and(modes[i] == 0, done == 0), g, one))
            elif e.kind == "liftoff":
                g = model.liftoff_indicator(i, self._on(q, P, i), toe, pv)
                on = ca.logic_and(modes[i] == 1, done == 0)
                if self.turning_points:  # armed at the leg's maximum compression
                    on = ca.logic_and(on, self._s(Z, f"rising{i}") == 0)
                zero.append(ca.if_else(on, g, one))
            elif e.kind == "turn":
                # turning points: a hip's highest / lowest point in flight, a leg's maximum
                # compression in stance (the sign changes of ẏ_hip and of l̇)
                vy = self._hip_vy[i](q, qd, pv)
                up = self._s(Z, f"rising{i}") == 1
                l_dot = model.leg(i, self._on(q, P, i), qd, toe, pv)[2]
                flight = ca.if_else(up, vy, -vy)
                stance = ca.if_else(up, -l_dot, one)
                zero.append(ca.if_else(done == 0, ca.if_else(modes[i] == 1, stance, flight), one))
            elif e.kind == "apex":
                zero.append(ca.if_else(ca.logic_and(all_off, done == 0), qd[1], one))
            elif e.kind == "section":  # the end leg alone in stance, its toe passing below its hip
                g = qd[1] if self.section.kind == "stance_apex" else toe[i] - model.hip(i, q, pv)[0]
                zero.append(ca.if_else(ca.logic_and(self._end_contact(modes), done == 0), g, one))
            elif e.kind == "rearm":  # a waiting cycling leg whose hip rises above its touchdown height
                g = model.touchdown_indicator(i, self._on(q, P, i), pv, gam[i])
                zero.append(ca.if_else(ca.logic_and(self._may_arm(Z, modes, i), done == 0), -g, one))
            elif e.kind == "ground":
                zero.append(ca.if_else(done == 0, model.hip(i, self._on(q, P, i), pv)[1], one))
            elif e.kind == "retouch":
                g_lo = self._s(Z, f"gamma_lo{i}")
                g = model.hip(i, self._on(q, P, i), pv)[1] - l0 * ca.cos(g_lo)
                zero.append(ca.if_else(ca.logic_and(modes[i] == 2, done == 0), g, one))
            elif e.kind == "sweep":  # the sweep limit: h = φ − γ_sweep falls through zero
                on = ca.logic_and(ca.logic_and(modes[i] == 1, sweep[i] == 1), done == 0)
                zero.append(ca.if_else(on, h_sweep[i], one))
            elif e.kind == "regime":  # current mode ↔ voltage-limited: ±g falls through zero
                g = dr.legs[i].regime_indicator
                vl = self._s(Z, f"vlim{i}")
                zero.append(ca.if_else(ca.logic_and(sweep[i] == 1, done == 0), ca.if_else(vl == 1, -g, g), one))
            elif e.kind == "flow":  # driving ↔ back-driven: ±(power-flow indicator) falls through zero
                g = dr.legs[i].power_flow_indicator
                dv = self._s(Z, f"drv{i}")
                zero.append(ca.if_else(ca.logic_and(sweep[i] == 1, done == 0), ca.if_else(dv == 1, g, -g), one))
            else:  # pitch
                zero.append(ca.if_else(done == 0, ca.cos(q[model.pitch_index]), one))
        self.dae = {"x": Z, "p": P, "ode": ode, "zero": ca.vertcat(*zero)}
        # the field and the raw touchdown / lift-off indicators with their time derivatives ġ = ∇g·f,
        # for the event-time shift of coinciding events (_cascade)
        self._rhs = ca.Function("rhs", [Z, P], [ode])
        self._td_dot, self._lo_dot = [], []
        for i in range(nl):
            g_td = model.touchdown_indicator(i, self._on(q, P, i), pv, gam[i])
            g_lo = model.liftoff_indicator(i, self._on(q, P, i), toe, pv)
            self._td_dot.append(ca.Function(f"td_dot{i}", [Z, P], [g_td, ca.jtimes(g_td, Z, ode)]))
            self._lo_dot.append(ca.Function(f"lo_dot{i}", [Z, P], [g_lo, ca.jtimes(g_lo, Z, ode)]))
        # the turning-point and apex indicators (as in `zero`), for coinciding turning points
        kinds = [(e.kind, e.leg) for e in self.events]
        gz = self.dae["zero"]
        self._turn_dot = {}
        if self.turning_points:
            for i in range(nl):
                g = gz[kinds.index(("turn", i))]
                self._turn_dot[i] = ca.Function(f"turn_dot{i}", [Z, P], [g, ca.jtimes(g, Z, ode)])
        g = gz[kinds.index(("section", self.section.end_leg) if self.general else ("apex", None))]
        self._apex_dot = ca.Function("apex_dot", [Z, P], [g, ca.jtimes(g, Z, ode)])

        # transition
        k = ca.SX.sym("index")
        t = ca.SX.sym("t")
        post = ca.SX(Z)
        for n_e, e in enumerate(self.events):
            post = ca.if_else(k == n_e, self._apply(e, Z, P), post)
        empty = ca.SX(0, 1)
        self.transition = ca.Function("transition", [k, t, Z, empty, P, empty], [post, empty],
                                      ca.event_in(), ca.event_out())

    # -- transitions ------------------------------------------------------------------------
    def _touchdown(self, Z, P, i):
        q, qd, modes, toe, gam, pv = self._parts(Z, P)
        new = ca.SX(Z)
        hx, _ = self.model.hip(i, q, pv)
        new[self.index[f"mode{i}"]] = 1
        new[self.index[f"toe{i}"]] = hx + self.model.param(pv, "l0") * ca.sin(gam[i])
        new[self.index[f"t_td{i}"]] = self._s(Z, "clock")
        if self.general:
            new[self.index[f"n_td{i}"]] = self._s(Z, f"n_td{i}") + 1
        if self.turning_points:  # the leg starts compressing (LegTension otherwise)
            new[self.index[f"rising{i}"]] = 1
        if self.controller is not None:  # sweep if a torque is commanded and the leg is ahead of its limit
            nl = self.model.nlegs
            h = self._kinematics(new, P)[2][i]
            new[self.index[f"sweep{i}"]] = ca.if_else(ca.logic_and(P[2 * nl + i] > 0, h > 0), 1, 0)
        return new

    def _liftoff(self, Z, P, i):
        q, qd, modes, toe, gam, pv = self._parts(Z, P)
        new = ca.SX(Z)
        _, g_now, _, _ = self.model.leg(i, self._on(q, P, i), qd, toe, pv)
        new[self.index[f"mode{i}"]] = 2
        new[self.index[f"t_lo{i}"]] = self._s(Z, "clock")
        if self.general:
            new[self.index[f"n_lo{i}"]] = self._s(Z, f"n_lo{i}") + 1
        new[self.index[f"gamma_lo{i}"]] = g_now
        if self.turning_points:  # the hip rises after lift-off (an immediate re-touch otherwise)
            new[self.index[f"rising{i}"]] = 1
        if self.controller is not None:  # no torque after lift-off: the amplifier is off
            new[self.index[f"sweep{i}"]] = 0
            new[self.index[f"vlim{i}"]] = 0
            new[self.index[f"drv{i}"]] = 1
        return new

    def _cascade(self, Z, P, skip, own_turn=True):
        """Apply the events of other legs that coincide with the one located (simultaneous events).

        One event is located per event search; an indicator g_j of another leg whose zero is
        within ``COINCIDENT_TIME`` of the transition (|g_j/ġ_j|, before or after it) and that is
        *falling* (ġ_j < 0: a hip descending to its touchdown height, a leg extending to its
        rest length) belongs to an event at (almost) the same instant, whose crossing would not be detected again from zero (e.g.
        both legs touching down together when pronking). It is applied here *as its own event*:
        the state is first carried along the post-transition field f to the instant of g_j = 0,

            δ_j = −g_j(z) / ġ_j(z),   z ← z + f(z) δ_j,   z ← Δ_j(z),

        a first-order time shift (δ_j ≲ 1e-12 s, so the nominal state changes by O(δ_j²)),
        whose derivative ∂δ_j/∂z = −∇g_j/ġ_j is exactly event j's own event-time (saltation)
        term. Without it, event j would inherit event i's time sensitivity and A, B would be
        wrong at exact coincidences (the pronk, θ̇ = 0). Both integrators differentiate the
        transition, so both get the exact Jacobian; because all outputs are taken at events
        (the apex), the shifted clock needs no correction.

        With turning points (erk), another leg's turning point at the same instant is cascaded
        the same way, and after a turning point so is the apex (a hip's highest point and the
        apex coincide when θ̇ ≈ 0), and the leg's own turning point right after its touchdown or
        lift-off (a touchdown at l̇ ≈ 0).
        """
        before = self._parts(Z, P)[2]  # modes before this transition
        for j in range(self.model.nlegs):
            if j == skip:
                if self.turning_points and own_turn:  # e.g. a touchdown at l̇ ≈ 0: compression at once
                    g, gd = self._turn_dot[j](Z, P)
                    Z = ca.if_else(self._coincides(g, gd), self._turn_raw(self._shift(Z, P, g, gd), P, j), Z)
                continue
            modes = self._parts(Z, P)[2]
            g, gd = self._td_dot[j](Z, P)
            td = ca.logic_and(modes[j] == 0, self._coincides(g, gd))
            Z = ca.if_else(td, self._touchdown(self._shift(Z, P, g, gd), P, j), Z)
            # only a leg that was already in stance, and is extending, can lift off (a leg that
            # touched down an instant ago has l = l0 too, but is being compressed: ġ > 0)
            g, gd = self._lo_dot[j](Z, P)
            lo = ca.logic_and(before[j] == 1, self._coincides(g, gd))
            if self.turning_points:  # armed only after the maximum compression
                lo = ca.logic_and(lo, self._s(Z, f"rising{j}") == 0)
            Z = ca.if_else(lo, self._liftoff(self._shift(Z, P, g, gd), P, j), Z)
            if self.turning_points:
                g, gd = self._turn_dot[j](Z, P)
                Z = ca.if_else(self._coincides(g, gd), self._turn_raw(self._shift(Z, P, g, gd), P, j), Z)
        if self.turning_points:  # the apex right after the last lift-off or a hip's highest point
            modes = self._parts(Z, P)[2]
            g, gd = self._apex_dot(Z, P)
            # (the section indicator of a general stride is +1 where it is not armed)
            armed = self._end_contact(modes) if self.general else self._all_lifted(modes)
            apex = ca.logic_and(ca.logic_and(armed, self._s(Z, "done") == 0), self._coincides(g, gd))
            at_apex = self._shift(Z, P, g, gd)
            at_apex[self.index["done"]] = 1
            Z = ca.if_else(apex, at_apex, Z)
        return Z

    def _coincides(self, g, gd):
        """Indicator g falling (ġ < 0) and its zero within ``coincident_time`` (default
        COINCIDENT_TIME) of now (|g/ġ|)."""
        return ca.logic_and(gd < 0, ca.fabs(g) <= self.coincident_time * ca.fabs(gd))

    def _shift(self, Z, P, g, gd):
        """z + f(z) δ with δ = −g/ġ: the state carried to the zero of an indicator g (first order)."""
        delta = ca.if_else(gd == 0, 0, -g / ca.if_else(gd == 0, 1, gd))
        return Z + self._rhs(Z, P) * delta

    def _turn(self, Z, P, i):
        """Turning point of leg i, with any coinciding event (``_cascade``) and the apex."""
        return self._cascade(self._turn_raw(Z, P, i), P, i, own_turn=False)

    def _turn_raw(self, Z, P, i):
        """A turning point of leg i: flip its direction flag; at a hip's lowest point in flight,
        an indicator below zero means the step stepped over a crossing and back (a grazing
        touchdown: FAULT_GRAZE; a re-touch of a lifted-off leg: FAULT_RETOUCH + i). At a maximum
        compression whose lift-off indicator is already within SIMULTANEOUS_TOL of zero (a stance
        whose compression is below the resolution of l), the leg lifts off at once."""
        before = Z
        q, qd, modes, toe, gam, pv = self._parts(Z, P)
        new = ca.SX(Z)
        flag = self.index[f"rising{i}"]
        up = Z[flag] == 1
        new[flag] = ca.if_else(modes[i] == 1, 0, 1 - Z[flag])
        lowest = ca.logic_and(modes[i] != 1, 1 - up)
        g_td = self.model.touchdown_indicator(i, self._on(q, P, i), pv, gam[i])
        g_rt = self.model.hip(i, self._on(q, P, i), pv)[1] - self.model.param(pv, "l0") * ca.cos(self._s(Z, f"gamma_lo{i}"))
        graze = ca.logic_and(lowest, ca.logic_and(modes[i] == 0, g_td < 0))
        retouch = 0 if self.cycle else ca.logic_and(lowest, ca.logic_and(modes[i] == 2, g_rt < 0))
        fault = ca.if_else(graze, FAULT_GRAZE, ca.if_else(retouch, FAULT_RETOUCH + i, self._s(Z, "fault")))
        new[self.index["fault"]] = fault
        new[self.index["done"]] = ca.if_else(ca.logic_or(graze, retouch), 1, self._s(Z, "done"))
        g_lo = self.model.liftoff_indicator(i, self._on(q, P, i), toe, pv)
        flat = ca.logic_and(ca.logic_and(modes[i] == 1, up), g_lo <= SIMULTANEOUS_TOL)
        lifted = (self._rearm(self._liftoff(new, P, i), P) if self.general
                  else self._liftoff_checks(before, self._liftoff(new, P, i), P))
        return ca.if_else(flat, lifted, new)

    def apply(self, e, Z, P, cascade=True):
        """State right after event ``e`` (and any event simultaneous with it): the branch of
        :attr:`transition` for ``e``.

        With ``cascade=False``, event ``e`` alone: the coinciding events of other legs
        (``_cascade``) are not applied. Where none coincides, both are the same expression
        branch by branch (the cascade's conditions are false), so they have the same value
        and, the conditions being piecewise constant, the same Jacobian; the compiled driver
        differentiates this one then, a twentieth of the code (Scout II's touchdown: 166
        against 3124 operations).
        """
        return self._apply(e, Z, P, cascade)

    def _apply(self, e, Z, P, cascade=True):
        """State right after event ``e`` (and any event simultaneous with it)."""
        i = e.leg
        # the coinciding events of other legs, or none (cascade=False)
        cas = self._cascade if cascade else (lambda Z_, P_, skip, own_turn=True: Z_)
        done, clock = self._s(Z, "done"), self._s(Z, "clock")
        if e.kind == "touchdown":
            new = cas(self._touchdown(Z, P, i), P, i)
            q, qd, modes, toe, _, pv = self._parts(new, P)
            tension = 0
            for j in range(self.model.nlegs):
                l_dot = self.model.leg(j, self._on(q, P, j), qd, toe, pv)[2]
                fresh = ca.logic_and(modes[j] == 1, self._parts(Z, P)[2][j] == 0)
                tension = ca.logic_or(tension, ca.logic_and(fresh, l_dot > 0))
            # a fault or the apex applied by the cascade stands
            new[self.index["fault"]] = ca.if_else(ca.logic_and(tension, self._s(new, "done") == 0), FAULT_TENSION,
                                                  self._s(new, "fault"))
            new[self.index["done"]] = ca.if_else(tension, 1, self._s(new, "done"))
            if self.cycle:
                new = self._rearm(new, P)
            return self._settle_drive(new, P) if self.controller is not None else new
        if e.kind == "liftoff":
            if self.general:  # no apex to reach: the lift-off checks of an apex stride do not apply
                return self._rearm(cas(self._liftoff(Z, P, i), P, i), P)
            new = self._liftoff_checks(Z, cas(self._liftoff(Z, P, i), P, i), P)
            return self._settle_drive(new, P) if self.controller is not None else new
        new = ca.SX(Z)
        if e.kind == "sweep":  # the torque is removed
            new[self.index[f"sweep{i}"]] = 0
            return self._settle_drive(new, P)
        if e.kind in ("regime", "flow"):
            flag = self.index[(f"vlim{i}" if e.kind == "regime" else f"drv{i}")]
            new[flag] = 1 - Z[flag]
            return new
        if e.kind in ("apex", "section"):
            new[self.index["done"]] = 1
            return new
        if e.kind == "rearm":
            return self._arm(Z, P, i)
        if e.kind == "turn":
            return self._turn(Z, P, i) if cascade else self._turn_raw(Z, P, i)
        code = {"ground": FAULT_GROUND + (i or 0), "retouch": FAULT_RETOUCH + (i or 0), "pitch": FAULT_PITCH}[e.kind]
        new[self.index["done"]] = 1
        new[self.index["fault"]] = code
        return new

    def _liftoff_checks(self, Z, new, P):
        """Faults right after a lift-off (``Z`` before, ``new`` after it, possibly already ended
        by a fault or the apex in the cascade, which then stands)."""
        done = self._s(new, "done")
        q, qd, modes, _, _, pv = self._parts(new, P)
        before = self._parts(Z, P)[2]
        # all legs off while the body descends: no apex can follow
        descending = ca.logic_and(ca.logic_and(self._all_lifted(modes), qd[1] < 0), done == 0)
        fault = ca.if_else(descending, FAULT_DESCENDING, self._s(new, "fault"))
        # a leg lifting off while its hip descends would re-touch at once (held angle)
        for j in range(self.model.nlegs):
            fresh = ca.logic_and(modes[j] == 2, before[j] == 1)
            sinking = ca.logic_and(ca.logic_and(fresh, self._hip_vy[j](q, qd, pv) < 0), done == 0)
            fault = ca.if_else(ca.logic_and(fault == FAULT_NONE, sinking), FAULT_RETOUCH + j, fault)
        new[self.index["fault"]] = fault
        new[self.index["done"]] = ca.if_else(fault != FAULT_NONE, 1, done)
        return new
