"""The stride as one hybrid ODE: the state, its field, the event indicators and the transitions.

Each leg carries its own mode (0: flight before touchdown, 1: stance, 2: flight after lift-off;
:mod:`stridemap.core.modes`), so the phase at any instant is looked up from the contact
pattern in the gait table and *any* order of events the dynamics produce is followed. The
events (Section 2.5.5) are zero-crossings, positive → negative, of

* touchdown of leg i (mode 0):  y_hip,i − l0 cos γ_i^td      (Eqs. 2.10, 2.48a-b)
* lift-off of leg i (mode 1):   l0 − l_i                     (Eqs. 2.11, 2.48c-d)
* apex (all legs in mode 2):    ẏ                            (Eq. 3.15)

and of the fault indicators that end a stride which leaves the gait table:

* ground contact:               y_hip,i                      (the body reaches the ground)
* re-touch of leg i (mode 2):   y_hip,i − l0 cos γ_i^lo      (the lifted-off leg, held at its
  lift-off angle until the apex (Section 4.2), would strike the ground a second time)
* pitch past vertical:          cos θ                        (Scout II)

:class:`HybridSystem` composes the parts of the stride that a model may or may not have, each in
its own module:

* :mod:`stridemap.core.coincidence`: events of different legs that coincide are applied in one
  transition, each at its own instant, so that A and B stay exact where they do (the pronk);
* :mod:`stridemap.core.turning`: the turning-point events of the interpreted ``erk`` path
  (``turning_points``), which arm the indicators that start at zero;
* :mod:`stridemap.core.sections`: general strides (``Model.general``: a section other than the
  apex, legs that cycle back to swing), whose section event replaces the apex;
* :mod:`stridemap.core.actuated`: an actuated stride (``actuation``,
  :class:`~stridemap.core.actuation.Actuation`): hip torques from the actuation, its discrete
  regimes switched by its own events, its integrated quantities.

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

import casadi as ca
import numpy as np

from .coincidence import COINCIDENT_TIME, CoincidingEvents
from .gait import APEX
from .model import Model
from .modes import (FAULT_DESCENDING, FAULT_GRAZE, FAULT_GROUND, FAULT_NONE, FAULT_PITCH, FAULT_RETOUCH,
                    FAULT_TENSION, EventSpec, all_lifted)
from .actuated import Actuated, check_actuated, leg_damping
from .sections import GeneralSections
from .turning import SIMULTANEOUS_TOL, TurningPoints

__all__ = ["EventSpec", "HybridSystem", "check_actuated", "FAULT_NONE", "FAULT_DESCENDING", "FAULT_TENSION", "FAULT_PITCH",
           "FAULT_GROUND", "FAULT_RETOUCH", "FAULT_GRAZE", "SIMULTANEOUS_TOL", "COINCIDENT_TIME"]


class HybridSystem(CoincidingEvents, TurningPoints, GeneralSections, Actuated):
    """Hybrid ODE of one apex-to-apex stride of ``model``.

    State layout (``self.index``): q, q̇ (Cartesian), per leg mode, toe x,
    touchdown time, lift-off time, lift-off angle; then clock, done and fault code (the
    clock stops with the stride, so its final value is the apex or fault time).
    Parameters: the touchdown angles, then the model parameter vector
    (``Model.param_vector``). With ``passive`` the accelerations are built with b = τ = 0
    substituted (the conservative model of Section 3.4), which is cheaper.

    The parts it is composed of (:class:`~stridemap.core.coincidence.CoincidingEvents`,
    :class:`~stridemap.core.turning.TurningPoints`, :class:`~stridemap.core.sections.GeneralSections`,
    :class:`~stridemap.core.actuated.Actuated`) build their expressions from the helpers
    defined here: ``_s`` (a state by name), ``_parts`` (q, q̇, modes, toes, touchdown angles and
    parameter vector of Z, P), ``_on`` (q over the ground under a leg), ``_hip_vy`` (each hip's
    vertical speed) and the transitions ``_touchdown``, ``_liftoff``, ``_liftoff_checks``.
    """

    def __init__(self, model: Model, *, passive: bool = False, turning_points: bool = False, actuation=None,
                 coincident_time: float = COINCIDENT_TIME, controller=None):
        if not (0 < coincident_time <= 1e-6):
            raise ValueError(f"coincident_time must be in (0, 1e-6] s, got {coincident_time!r}")
        #: [s] the window of ``_cascade`` (COINCIDENT_TIME; wider for an integrator that locates
        #: event times less precisely, e.g. CVODES: ``functions.CVODES_CASCADE_TIME``)
        self.coincident_time = float(coincident_time)
        self.model = model
        self.passive = passive
        self.turning_points = turning_points
        if controller is not None:   # the argument's former name
            if actuation is not None:
                raise ValueError("give actuation= or controller= (its former name), not both")
            actuation = controller
        #: the :class:`~stridemap.core.actuation.Actuation` driving the hips (None: the template's own τ)
        self.actuation = self.controller = actuation
        nq, nl = model.nq, model.nlegs
        gait = model.gait
        #: a general stride (:mod:`stridemap.core.sections`): another section,
        #: legs that cycle back to swing, a relabelling; False keeps the apex-to-apex stride as is
        self.general = model.general
        self.cycle = gait.cycle
        self.section = gait.section
        #: per leg, the index in p of its touchdown angle; the ground heights follow the angles
        self.td_index = model.touchdown_inputs
        self.n_td = len(model.input_names)
        if actuation is not None:
            self._check_actuation(actuation)
            #: per leg the name of its damping parameter; per actuation input its index in p
            self.leg_damping = leg_damping(model)
            self.input_position = self._actuated_inputs(actuation)
            self.parameter_position = self._actuated_parameters(actuation)
            self.td_index = tuple(self.input_position[k] for k in actuation.touchdown_inputs)
            self.n_td = len(actuation.touchdown_inputs)
            leg_states, system_states = self._actuated_layout(actuation)
        names = [f"q{i}" for i in range(nq)] + [f"qd{i}" for i in range(nq)]
        for i in range(nl):
            names += [f"mode{i}", f"toe{i}", f"t_td{i}", f"t_lo{i}", f"gamma_lo{i}"]
            if model.general:  # a leg may touch down and lift off several times: count them
                names += [f"n_td{i}", f"n_lo{i}"]
            if turning_points:
                names.append(f"rising{i}")
            if actuation is not None:  # the actuation's flags (constant between events)
                names += leg_states[i]
        #: the states of the integrated quantities of an actuated system (hip work, damper loss, the
        #: actuation's flows; none without an actuation)
        self.flow_states = tuple(system_states) if actuation is not None else ()
        names += self.flow_states
        # the clock stops when the stride ends, so its final value is the apex (or fault) time
        names += ["clock", "done", "fault"]
        self.state_names = tuple(names)
        self.index = {n: k for k, n in enumerate(names)}
        self.nz = len(names)
        #: the map inputs in p: each leg's touchdown angle, then the ground height under each
        #: leg's next touchdown (0 on flat ground); the model parameter vector follows
        #: with an actuation, its other inputs follow (:attr:`Actuation.input_names` order)
        self.n_inputs = (self.n_td + nl if actuation is None
                         else len(actuation.input_names) + nl + len(actuation.parameter_names))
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
        if actuation is not None:
            for kind in actuation.event_kinds:
                ev += [EventSpec(model.gait.event_name(i, kind), kind, i) for i in range(nl)]
        self.events = tuple(ev)
        self._build()

    # -- helpers ----------------------------------------------------------------------
    def _s(self, Z, name):
        """The state ``name`` of the hybrid state Z."""
        return Z[self.index[name]]

    def _parts(self, Z, P):
        """(q, q̇, modes, toes, touchdown angles, parameter vector) of the state Z and parameters P."""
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
        compiled driver integrates each step with the field of its contact configuration.

        With an actuation its flags (:attr:`~stridemap.core.actuation.Actuation.flags`) stay
        symbolic entries of the state: they are constant between events too (the bounding
        controller's drive is linear in them), so one field per contact configuration serves every
        combination of regimes; the integrated quantities (hip work, damper loss, the actuation's
        flows) are in it as in ``dae["ode"]``.
        """
        Z, P = self.dae["x"], self.dae["p"]
        pv = self._parts(Z, P)[5]
        contact = [ca.SX(float(f)) for f in legs_in_stance]
        if self.actuation is None:
            pv_dyn = self.model.passive_vector(pv) if self.passive else pv
            return self._mechanics(Z, P, contact, pv_dyn)
        terms, pv_dyn = self._driven_parameters(Z, P, pv)
        ode = self._mechanics(Z, P, contact, pv_dyn)
        self._energy_flows(ode, Z, pv, [f == 1 for f in contact], 1 - self._s(Z, "done"), terms)
        fixed = self.constant_in_contact(legs_in_stance)
        if not fixed:
            return ode
        return ca.substitute(ode, ca.vertcat(*[Z[k] for k in fixed]), ca.vertcat(*[ca.SX(v) for v in fixed.values()]))

    def constant_in_contact(self, legs_in_stance) -> dict:
        """The states whose value is known in a contact configuration, ``{index: value}``: with an
        actuation, the flags of each leg out of stance (its
        :attr:`~stridemap.core.actuation.Actuation.idle_flags`: what the start apex and every
        lift-off set, and what the actuation settles to for a leg without a command; the bounding
        controller's no sweep, not limited, driving), so that its terms drop out of
        :meth:`ode_in_contact`; none otherwise.

        >>> from stridemap.core.model import get_model
        >>> HybridSystem(get_model("scout2")).constant_in_contact([1, 0])
        {}
        """
        if self.actuation is None:
            return {}
        idle = self.actuation.idle_flags
        out = {}
        for i, f in enumerate(legs_in_stance):
            if not f:
                out.update({self.index[f"{n}{i}"]: float(v) for n, v in idle.items()})
        return out

    def _on(self, q, P, i):
        """q relative to the ground under leg i (its height h_i = P[nl + i] taken off y = q[1]):
        the leg's kinematics, forces and indicators see the toe on that ground."""
        h = P[self.n_td + i]
        return ca.vertcat(q[0], q[1] - h, q[2:]) if q.numel() > 2 else ca.vertcat(q[0], q[1] - h)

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
            if self.actuation is not None:
                for name, value in self.actuation.initial_flags.items():
                    z[self.index[f"{name}{i}"]] = value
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
        if self.actuation is not None:
            # the hip torques are the actuation's (the parameters' constant tau are replaced)
            terms, pv_dyn = self._driven_parameters(Z, P, pv)
        ode = self._mechanics(Z, P, contact, pv_dyn)
        if self.actuation is not None:   # hip work, damper loss, the actuation's quantities
            self._energy_flows(ode, Z, pv, contact, live, terms)
        one = ca.SX(1)
        all_off = all_lifted(modes)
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
            elif e.kind == "turn":   # a hip's highest / lowest point, a leg's maximum compression
                zero.append(self._turn_indicator(Z, P, i, q, qd, toe, pv, modes, done, one))
            elif e.kind == "apex":
                zero.append(ca.if_else(ca.logic_and(all_off, done == 0), qd[1], one))
            elif e.kind == "section":  # the end leg alone in stance, its toe passing below its hip (an apex: ẏ)
                g = toe[i] - model.hip(i, q, pv)[0] if self.section.kind == "vertical" else qd[1]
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
            elif e.kind == "pitch":
                zero.append(ca.if_else(done == 0, ca.cos(q[model.pitch_index]), one))
            else:   # the actuation's events
                zero.append(self._actuation_indicator(e, Z, P, terms))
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
        if self.actuation is not None:  # the actuation's flags at touchdown
            new = self._actuation_touchdown(new, P, i)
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
        if self.actuation is not None:  # the actuation's flags at lift-off
            new = self._actuation_liftoff(new, P, i)
        return new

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
            return self._settle(new, P) if self.actuation is not None else new
        if e.kind == "liftoff":
            if self.general:  # no apex to reach: the lift-off checks of an apex stride do not apply
                return self._rearm(cas(self._liftoff(Z, P, i), P, i), P)
            new = self._liftoff_checks(Z, cas(self._liftoff(Z, P, i), P, i), P)
            return self._settle(new, P) if self.actuation is not None else new
        if self.actuation is not None and e.kind in self.actuation.event_kinds:
            return self._actuation_event(e, Z, P)
        new = ca.SX(Z)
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
        descending = ca.logic_and(ca.logic_and(all_lifted(modes), qd[1] < 0), done == 0)
        fault = ca.if_else(descending, FAULT_DESCENDING, self._s(new, "fault"))
        # a leg lifting off while its hip descends would re-touch at once (held angle)
        for j in range(self.model.nlegs):
            fresh = ca.logic_and(modes[j] == 2, before[j] == 1)
            sinking = ca.logic_and(ca.logic_and(fresh, self._hip_vy[j](q, qd, pv) < 0), done == 0)
            fault = ca.if_else(ca.logic_and(fault == FAULT_NONE, sinking), FAULT_RETOUCH + j, fault)
        new[self.index["fault"]] = fault
        new[self.index["done"]] = ca.if_else(fault != FAULT_NONE, 1, done)
        return new
