"""A template with massive legs at run time: its model and the stride as a hybrid ODE with impacts.

:class:`MassiveModel` reads a generated module of a
:class:`~stridemap.derive.massiveleg.MassiveTemplate` (``TEMPLATE["kind"] == "massive"``): the
mass matrix M(q), the bias h(q, q̇), the toe, its Jacobian J_T and J̇_T q̇, the leg angle and the
hip-torque laws. The one registry finds it: ``get_model(name).massive_model``
(:func:`~stridemap.core.model.get_model`, :func:`~stridemap.core.model.massive_model`: e.g. the
examples' ``massive_hopper``, or the path of a generated module).

:class:`MassiveSystem` is the stride apex → apex as one hybrid ODE, in the interface of
:class:`~stridemap.core.hybrid.HybridSystem` that the integrators read (``dae``, ``transition``,
``events``, ``apply``, ``ode_in_contact``, ``initial_state``; and ``ode_in_kinds``, one field per
configuration of the legs' constraint kinds), so the same compiled DOP853 driver
(:func:`stridemap.core.integrator.compile_stride`) and CasADi's ``erk`` with event sensitivities
integrate it. The leg's mode is a state, constant between events:

* 0 ``L`` locked flight before touchdown, 3 ``L`` locked flight after the stop: the stop holds
  l = l0 (l̇ = 0): the rows of q̈ but l's solve M_rr q̈_r = (E τ_fl − h)_r, q̈_l = 0
  (:func:`~stridemap.core.impacts.ldl_solve`);
* 1 ``S`` stance: the toe pinned where it touched down, q̈ and λ = (λ_x, λ_y) of the KKT
  system with J_T (J_T q̈ + J̇_T q̇ = 0), solved in the coordinates other than x, y
  (:func:`~stridemap.core.impacts.pinned_accelerations`), τ = the stance law;
* 2 ``F`` free flight after a lift-off with l < l0: M q̈ = E τ_fl − h (from the factors of
  M_rr by its Schur complement);
* 4 sliding (a template whose lift-off slides, below): the toe on the ground, its tangential
  force released.

Events (zero-crossings + → −; an inactive indicator is held at +1):

* touchdown (mode 0): the toe height T_y. Plastic impact at the toe, the stop released
  (the generated ``impact_touchdown``: the KKT system with J = J_T); records x_toe, the touchdown
  angle γ_td (a result), the loss ΔE_td. Fault :data:`FAULT_STOP_AT_TOUCHDOWN` if l̇⁺ > 0.
* stop (mode 1): l0 − l. Plastic impact on the prismatic joint (the generated ``impact_stop``:
  J = s_l), the toe released;
  loss ΔE_stop; mode 3. Fault :data:`FAULT_TOE_STAYS` if the toe's vertical velocity after it
  is ≤ 0.
* lift-off (mode 1): λ_y; no jump; mode 2. Then the stop (mode 2): the same stop impact, mode 3.
* apex (mode 3): ẏ of the torso's centre of mass. The stride ends.
* faults: the torso's centre of mass at y = 0 (``ground``), the toe below the ground after the
  stop or lift-off by more than :data:`RETOUCH_DEPTH` (``retouch``); no apex by t_max.

The hip work W_hip = ∫ τ φ̇ dt and the damper loss W_damp = ∫ b l̇² dt are states of the ODE,
so that E_end − E_start = W_hip − W_damp − ΔE_td − ΔE_stop holds along the stride.

Jacobians through the impacts: each transition Δ (with the impact's KKT solve) is a CasADi
expression, so its derivative ∂Δ/∂z is exact, and the integrators apply the event-time terms
(see :mod:`stridemap.core.impacts` for how they make up the saltation matrix).

Several legs (the Scout II replica, ``examples/templates/scout2_replica.py``): each leg has its
own mode, events (``touchdown_<leg>``, ``stop_<leg>``, ...) and impacts, and the apex is armed
once every leg is back at its stop (mode 3). The field of each combination of the legs' kinds
(locked, stance, free, sliding) eliminates the locked legs' lengths (q̈_l = 0) and adds the rows
of the toes on the ground by the Schur complement of the remaining mass matrix
(:func:`~stridemap.core.impacts.schur_accelerations`). An impact keeps the other legs'
constraints (a toe in stance or sliding, a leg at its stop) through it: the plastic impact with
the rows of the constraint set after the event (:func:`~stridemap.core.impacts.schur_impact`).
A touchdown with the other toes at the ground within
:data:`~stridemap.core.coincidence.COINCIDENT_TIME` is the double touchdown, one impact with every
toe (the generated ``impact_touchdown_all``; its loss is recorded at the leg located first).

Two choices a template makes (:class:`~stridemap.derive.massiveleg.MassiveTemplate`):

* ``liftoff="slide"``: a damped leg's normal force falls to zero before the stop while the
  no-slip contact still demands a tangential force; releasing both lets the compressed spring
  drive the lower leg back into the ground. With ``"slide"``, at λ_y = 0 the toe leaves the
  ground (mode 2) where its free vertical acceleration
  (:meth:`MassiveSystem.free_toe_acceleration`) is upward; else the tangential force is released
  and the toe slides (mode 4, the sliding contact's normal force λ_y,s holding it down, its
  lift-off at λ_y,s = 0 with the same check); where neither is consistent the toe is held on the
  ground until the stop (``held<i>``: its lift-off indicator disarmed). A sliding toe keeps the
  stance torque; the stop from sliding is the stop impact.
* ``swing="in_flight"``: a leg after its stop holds its absolute angle at the stop (its flight
  law with its setpoint replaced by that angle) while another leg is on the ground, and swings to
  its setpoint once no leg is.

One leg with neither choice is integrated in the hopper's formulation above (its numbers to the
last bit).

With an ``actuation`` (:mod:`stridemap.core.massiveactuated`) the hip torque on the ground is the
actuation's, its flags, events and flows are states, events and rates of the system, and its
inputs and runtime constants the entries of u.

Example
-------
>>> from stridemap.core.model import get_model
>>> hs = MassiveSystem(get_model("massive_hopper").massive_model)
>>> [e.name for e in hs.events]
['touchdown', 'stop', 'liftoff', 'stop', 'apex', 'ground', 'retouch']
"""
from __future__ import annotations

from functools import cached_property
from itertools import product

import casadi as ca
import numpy as np

from .coincidence import COINCIDENT_TIME
from .impacts import kinetic_energy, kkt_solve, ldl_solve, pinned_accelerations, schur_accelerations, schur_impact
from .modes import FAULT_GROUND, FAULT_RETOUCH, EventSpec

__all__ = ["MassiveModel", "MassiveSystem", "MODE_NAMES",
           "FAULT_STOP_AT_TOUCHDOWN", "FAULT_TOE_STAYS", "RETOUCH_DEPTH", "FAULT_NAMES"]

#: The leg's modes (the state ``mode0``).
MODE_NAMES = {0: "locked flight", 1: "stance", 2: "free flight", 3: "locked flight after the stop", 4: "sliding"}
#: At touchdown the impact leaves the lower leg extending (l̇⁺ > 0): the stop would hold it.
FAULT_STOP_AT_TOUCHDOWN = -10
#: After the stop impact the toe's vertical velocity is ≤ 0: the toe stays on the ground.
FAULT_TOE_STAYS = -11
#: [m] how far the toe may be below the ground after the stop or a lift-off before that counts
#: as a re-touch (the toe starts on the ground there: a margin above rounding, far below any
#: real re-touch).
RETOUCH_DEPTH = 1e-9
#: fault code → what happened
FAULT_NAMES = {FAULT_STOP_AT_TOUCHDOWN: "stop at touchdown (the impact leaves the lower leg extending)",
               FAULT_TOE_STAYS: "the toe stays on the ground after the stop impact",
               FAULT_GROUND: "the torso's centre of mass reached the ground",
               FAULT_RETOUCH: "the toe touched the ground again before the apex"} | {
    FAULT_RETOUCH + i: f"the toe of leg {i} touched the ground again before the apex" for i in range(1, 8)}



class MassiveModel:
    """The runtime model of a generated massive-leg module (see the module docstring).

    Attributes: ``name``, ``coordinates`` (q), ``nq``, ``nlegs``, ``state_names`` and
    ``section_index`` (the section state and its indices in [q; q̇]), ``input_names`` (the
    setpoints), ``param_names``, ``defaults`` (the parameter vector of the defaults),
    ``n_param_vector``, ``units``, ``t_max``, ``example``; per leg ``angle_index`` and
    ``length_index``.
    """

    def __init__(self, module):
        meta = module.TEMPLATE
        if meta.get("kind") != "massive":
            raise ValueError(f"{meta.get('name')!r} is not a template with massive legs")
        self.module = module
        self.meta = meta
        self.name = self.tag = meta["name"]
        self.coordinates = tuple(meta["coordinates"])
        self.nq = len(self.coordinates)
        self.legs = tuple(meta["legs"])
        self.nlegs = len(self.legs)
        self.state_names = tuple(meta["state_names"])
        self.section_index = tuple(meta["section_index"])
        self.input_names = tuple(meta["input_names"])
        self.param_names = tuple(p["name"] for p in meta["params"])
        self.units = {p["name"]: p["unit"] for p in meta["params"]}
        self.defaults = np.array([p["default"] for p in meta["params"]], float)
        self.n_param_vector = len(self.param_names)
        self.t_max = float(meta["t_max"])
        self.pitch_index = meta.get("pitch_index")
        ex = meta.get("example")
        self.example = None if ex is None else (np.array(ex["state"], float), np.array(ex["input"], float))
        self.angle_index = tuple(leg["angle_index"] for leg in self.legs)
        self.length_index = tuple(leg["length_index"] for leg in self.legs)

    def __repr__(self):
        return f"MassiveModel({self.name!r})"

    def param_vector(self, params=None) -> np.ndarray:
        """The parameter vector (PARAMS order): the defaults with ``params`` (name → value) set."""
        p = self.defaults.copy()
        for k, v in (params or {}).items():
            if k not in self.param_names:
                raise ValueError(f"{self.name}: unknown parameter {k!r}; known: {', '.join(self.param_names)}")
            p[self.param_names.index(k)] = float(v)
        return p

    def param(self, pv, name):
        """The entry ``name`` of the parameter vector pv."""
        return pv[self.param_names.index(name)]

    # -- the generated expressions -----------------------------------------------------
    def mass_matrix(self, q, pv):
        return self.module.mass_matrix(q, pv)

    def bias(self, q, qd, pv):
        return self.module.bias(q, qd, pv)

    def energies(self, q, qd, pv):
        """(T, V, E)."""
        return self.module.energies(q, qd, pv)

    def toe(self, i, q, pv):
        return getattr(self.module, f"toe{self.legs[i]['suffix']}")(q, pv)

    def toe_jacobian(self, i, q, pv):
        return getattr(self.module, f"toe_jacobian{self.legs[i]['suffix']}")(q, pv)

    def toe_bias(self, i, q, qd, pv):
        return getattr(self.module, f"toe_bias{self.legs[i]['suffix']}")(q, qd, pv)

    def leg_angle(self, i, q, qd, pv):
        """(γ, γ̇) of leg i."""
        return getattr(self.module, f"leg_angle{self.legs[i]['suffix']}")(q, qd, pv)

    def torque(self, i, phase, q, qd, pv, u):
        """The hip torque of leg i in ``phase`` (``"flight"`` or ``"stance"``)."""
        return getattr(self.module, f"{phase}_torque{self.legs[i]['suffix']}")(q, qd, pv, u)

    def impact(self, kind, i, q, qd, pv):
        """(q̇⁺, Λ) of the generated impact map ``kind`` of leg i: ``"touchdown"`` (the toe stops,
        the stop released) or ``"stop"`` (the length rate stops, the toe released)."""
        return getattr(self.module, f"impact_{kind}{self.legs[i]['suffix']}")(q, qd, pv)

    def section_to_qqd(self, x, pv):
        """[q; q̇] at a section state x: x = 0, l = l0 and ẏ = l̇ = 0."""
        z = [0] * (2 * self.nq)
        for k, i in enumerate(self.section_index):
            z[i] = x[k]
        for i, li in enumerate(self.length_index):
            z[li] = self.param(pv, self.legs[i]["rest_length"])
        return z

    @cached_property
    def energy_function(self) -> ca.Function:
        """``(q, qd, pv) -> E``."""
        q, qd, p = ca.SX.sym("q", self.nq), ca.SX.sym("qd", self.nq), ca.SX.sym("pv", self.n_param_vector)
        return ca.Function(f"{self.name}_energy", [q, qd, p], [self.energies(q, qd, p)[2]])


class MassiveSystem:
    """The hybrid ODE of one apex-to-apex stride of a massive-leg ``model`` (module docstring).

    State (``index``): q, q̇, then per leg i ``mode<i>``, ``stance<i>`` (1 in stance, else 0),
    ``toe<i>`` (x_toe), ``t_td<i>``, ``gamma_td<i>``, ``t_stop<i>``, ``t_lo<i>``, ``dE_td<i>``,
    ``dE_stop<i>`` (and ``t_slip<i>``, ``held<i>`` where the template's lift-off slides,
    ``gamma_stop<i>`` where its legs swing in flight); then ``W_hip``,
    ``W_damp``, ``clock``, ``done``, ``fault``. Parameters P = (u, pv): the setpoints (with an
    ``actuation``: its inputs, :mod:`stridemap.core.massiveactuated`), then the parameter vector.
    """

    def __init__(self, model: MassiveModel, actuation=None):
        qs, ps = ca.SX.sym("q", model.nq), ca.SX.sym("p", model.n_param_vector)
        for i in range(model.nlegs):
            Jxy = model.toe_jacobian(i, qs, ps)[:, :2]
            if not all(Jxy[r, c].is_constant() and float(ca.evalf(Jxy[r, c])) == (r == c)
                       for r in range(2) for c in range(2)):
                raise ValueError(f"{model.name}: leg {i}'s toe does not move one to one with the body's x, y "
                                 f"(its Jacobian is not [I | J_r]); the massive-leg stance is solved in the "
                                 f"coordinates other than x, y, so make x, y the first two coordinates and "
                                 f"the translation of the body that carries the hips")
        self.model = model
        self.passive = False
        self.general = False
        self.cycle = False
        #: what drives the hips on the ground in place of the template's stance law (None: the
        #: template's laws; :mod:`stridemap.core.massiveactuated`)
        self.actuation = actuation
        if actuation is not None:
            from .massiveactuated import check_massive_actuated
            check_massive_actuated(model, actuation)
        #: the template's lift-off: ``"release"`` or ``"slide"`` (:class:`~stridemap.derive.MassiveTemplate`)
        self.liftoff = model.meta.get("liftoff", "release")
        self.slide = self.liftoff == "slide"
        #: when a leg swings to its setpoint after its stop: ``"at_stop"`` or ``"in_flight"``
        self.swing = model.meta.get("swing", "at_stop")
        #: one leg that does not slide: the hopper's formulation (locked and free flight from one
        #: factorisation, the stance by the toe's null space, the generated impact maps)
        self.single = model.nlegs == 1 and not self.slide and self.swing == "at_stop"
        nq, nl = model.nq, model.nlegs
        names = [f"q{i}" for i in range(nq)] + [f"qd{i}" for i in range(nq)]
        for i in range(nl):
            names += [f"mode{i}", f"stance{i}", f"toe{i}", f"t_td{i}", f"gamma_td{i}", f"t_stop{i}", f"t_lo{i}",
                      f"dE_td{i}", f"dE_stop{i}"] + ([f"t_slip{i}", f"held{i}"] if self.slide else []) + (
                [f"gamma_stop{i}"] if self.swing == "in_flight" else [])
        act = actuation
        if act is not None:    # its flags per leg, then its flows (:mod:`stridemap.core.massiveactuated`)
            names += [f"{n}{i}" for i in range(nl) for n in act.flags]
        names += ["W_hip", "W_damp"]
        if act is not None:
            for f in act.flows:
                names += [f"{f.state}{i}" for i in range(nl)] if f.per_leg else [f.state]
        names += ["clock", "done", "fault"]
        self.state_names = tuple(names)
        self.index = {n: k for k, n in enumerate(names)}
        self.nz = len(names)
        #: the template's flight setpoints
        self.n_setpoints = len(model.input_names)
        # the map inputs (all differentiated): the setpoints, or an actuation's inputs
        self.n_td = self.n_inputs = self.n_setpoints if actuation is None else len(actuation.input_names)
        if actuation is not None:
            # the actuation's runtime constants follow its inputs in u (not differentiated)
            self.n_inputs += len(actuation.parameter_names)
            self.parameter_position = {n: self.n_td + j for j, n in enumerate(actuation.parameter_names)}
        self.td_index = tuple(range(self.n_td))
        self.np = self.n_inputs + model.n_param_vector
        self.flow_states = ("W_hip", "W_damp")
        events = []
        for i in range(nl):
            sfx = model.legs[i]["suffix"]
            events += [EventSpec(f"touchdown{sfx}", "touchdown", i), EventSpec(f"stop{sfx}", "stop", i),
                       EventSpec(f"{'slip' if self.slide else 'liftoff'}{sfx}", "liftoff", i),
                       EventSpec(f"stop{sfx}", "stop_free", i)]
            if self.slide:
                events.append(EventSpec(f"liftoff{sfx}", "slide_liftoff", i))
        if actuation is not None:
            for i in range(nl):
                events += [EventSpec(f"{k}{model.legs[i]['suffix']}", f"actuation:{k}", i)
                           for k in actuation.event_kinds]
        events += [EventSpec("apex", "apex", None), EventSpec("ground", "ground", None)]
        events += [EventSpec(f"retouch{model.legs[i]['suffix']}", "retouch", i) for i in range(nl)]
        self.events = tuple(events)
        if actuation is not None:
            setpoints = [self.setpoint_index(i) for i in range(nl)]
            if sorted(setpoints) != list(range(self.n_setpoints)):
                raise ValueError(f"model {model.name!r}: the legs' flight laws read the setpoints {setpoints}; "
                                 f"{actuation.name} needs each leg's own setpoint")
            self._setpoint_of = tuple(setpoints)
        self._build()

    # -- helpers ------------------------------------------------------------------------
    def _parts(self, Z, P):
        """(q, q̇, the template's setpoints, pv) of (Z, P); with an actuation the setpoint of leg i
        is the actuation's touchdown input of leg i."""
        nq = self.model.nq
        if self.actuation is None:
            return Z[0:nq], Z[nq:2 * nq], P[:self.n_inputs], P[self.n_inputs:]
        u = [None] * self.n_setpoints
        for i, k in enumerate(self.actuation.touchdown_inputs):
            u[self._setpoint_of[i]] = P[k]
        return Z[0:nq], Z[nq:2 * nq], ca.vertcat(*u), P[self.n_inputs:]

    def stance_torques(self, Z, P):
        """Per leg the hip torque on the ground: the template's stance law, or with an actuation
        its torques (:meth:`Actuation.field <stridemap.core.actuation.Actuation.field>` at the
        :class:`~stridemap.core.massiveactuated.MassiveActuatedState` of (Z, P); cached on Z, P)."""
        m = self.model
        if self.actuation is None:
            q, qd, u, pv = self._parts(Z, P)
            return [m.torque(i, "stance", q, qd, pv, u) for i in range(m.nlegs)]
        return list(self.actuation_field(Z, P)[1].torques)

    def flight_law_torques(self, Z, P):
        """Per leg the template's flight law at (Z, P), as the engine applies it in the air: the
        servo τ = kp (γ_ref − γ) − kd γ̇ of the replica toward the leg's setpoint; where the template
        swings in flight (``swing="in_flight"``), a leg after its stop (mode 3) while another leg is
        on the ground (stance or sliding) holds its angle at the stop (its setpoint replaced by
        ``gamma_stop<i>``). An actuation that drives the hips in the air too
        (:attr:`ActuationField.flight_torques <stridemap.core.actuation.ActuationField>`) reads
        these as its commands (:attr:`MassiveActuatedState.flight_torques
        <stridemap.core.massiveactuated.MassiveActuatedState.flight_torques>`)."""
        m = self.model
        q, qd, u, pv = self._parts(Z, P)
        taus = [m.torque(i, "flight", q, qd, pv, u) for i in range(m.nlegs)]
        if self.swing == "in_flight":
            modes = [self._s(Z, f"mode{j}") for j in range(m.nlegs)]
            for i in range(m.nlegs):
                ground = 0
                for j in range(m.nlegs):
                    if j != i:
                        ground = ca.logic_or(ground, ca.logic_or(modes[j] == 1, modes[j] == 4))
                hold = m.torque(i, "flight", q, qd, pv, self._hold_inputs(Z, u, i))
                taus[i] = ca.if_else(ca.logic_and(modes[i] == 3, ground), hold, taus[i])
        return taus

    def actuated_state(self, Z, P):
        """What the actuation sees of (Z, P) (:class:`~stridemap.core.massiveactuated.MassiveActuatedState`)."""
        from .massiveactuated import MassiveActuatedState
        return MassiveActuatedState(self, Z, P)

    def actuation_field(self, Z, P):
        """(state, field) of the actuation at (Z, P) (cached on Z, P)."""
        key = (id(Z), id(P))
        cache = self.__dict__.setdefault("_field_cache", {})
        if key not in cache:
            st = self.actuated_state(Z, P)
            fld = self.actuation.field(st)
            if len(fld.torques) != self.model.nlegs:
                raise ValueError(f"{self.actuation.name} gave {len(fld.torques)} hip torque(s) for "
                                 f"{self.model.nlegs} legs")
            if fld.flight_torques is not None and len(fld.flight_torques) != self.model.nlegs:
                raise ValueError(f"{self.actuation.name} gave {len(fld.flight_torques)} flight hip torque(s) for "
                                 f"{self.model.nlegs} legs")
            cache[key] = (Z, P, (st, fld))
        return cache[key][2]

    def with_flags(self, Z, updates: dict):
        """Z with the actuation's flag ``updates`` ``{(name, leg): value}`` applied."""
        new = ca.SX(Z)
        for (name, leg), value in updates.items():
            new[self.index[f"{name}{leg}"]] = value
        return new

    def _actuation_after(self, Z, new, P):
        """``new`` (the state after an engine event from Z) with the actuation's flags updated: its
        :meth:`on_touchdown` for each leg that went from mode 0 to stance, its :meth:`on_liftoff`
        for each leg whose toe left the ground (actuation mode 1 → 2), then its :meth:`settle`
        where any did, or (an actuation that drives the hips in the air, :attr:`start_settle`)
        where a leg in free flight reached its stop (the impact changes the velocities the
        servo's command reads)."""
        if self.actuation is None:
            return new
        act, nl = self.actuation, self.model.nlegs
        any_change = 0
        for i in range(nl):
            before, after = self._s(Z, f"mode{i}"), self._s(new, f"mode{i}")
            td = ca.logic_and(before == 0, after == 1)
            lo = ca.logic_and(ca.logic_or(before == 1, before == 4), ca.logic_or(after == 2, after == 3))
            if self.start_settle is not None:
                any_change = ca.logic_or(any_change, ca.logic_and(before == 2, after == 3))
            up = self.with_flags(new, act.on_touchdown(i, self.actuated_state(new, P)))
            new = ca.if_else(td, up, new)
            up = self.with_flags(new, act.on_liftoff(i, self.actuated_state(new, P)))
            new = ca.if_else(lo, up, new)
            any_change = ca.logic_or(any_change, ca.logic_or(td, lo))
        settled = self.with_flags(new, act.settle(self.actuated_state(new, P)))
        return ca.if_else(any_change, settled, new)

    def _s(self, Z, name):
        return Z[self.index[name]]

    def _unit(self, k):
        e = ca.SX.zeros(self.model.nq)
        e[k] = 1
        return e

    def _dynamics(self, Z, P):
        """{mode kind: (q̈, τ)} and λ_y of the stance: the fields of the three constraint sets (one leg)."""
        m = self.model
        q, qd, u, pv = self._parts(Z, P)
        M, h = m.mass_matrix(q, pv), m.bias(q, qd, pv)
        a, li = m.angle_index[0], m.length_index[0]
        e_a = self._unit(a)
        tau_f = m.torque(0, "flight", q, qd, pv, u)
        if self.actuation is not None and self.actuation_field(Z, P)[1].flight_torques is not None:
            tau_f = self.actuation_field(Z, P)[1].flight_torques[0]   # the actuation's drive delivering the law
        tau_s = m.torque(0, "stance", q, qd, pv, u) if self.actuation is None else self.stance_torques(Z, P)[0]
        rhs_f = tau_f * e_a - h
        # locked flight: the rows r ≠ l, M_rr q̈_r = b_r; free flight from the same factors by the
        # Schur complement of M_rr: q̈_l = (b_l − M_lr M_rr⁻¹ b_r) / (M_ll − M_lr M_rr⁻¹ M_rl),
        # q̈_r = M_rr⁻¹ b_r − M_rr⁻¹ M_rl q̈_l
        rest = [k for k in range(m.nq) if k != li]
        W = ldl_solve(M[rest, rest], ca.horzcat(rhs_f[rest], M[rest, li]))
        a_locked, w_l = W[:, 0], W[:, 1]
        a_l = (rhs_f[li] - ca.dot(M[li, rest].T, a_locked)) / (M[li, li] - ca.dot(M[li, rest].T, w_l))
        qdd_locked, qdd_free = ca.SX.zeros(m.nq), ca.SX.zeros(m.nq)
        for k, r in enumerate(rest):
            qdd_locked[r] = a_locked[k]
            qdd_free[r] = a_locked[k] - w_l[k] * a_l
        qdd_free[li] = a_l
        # stance: the toe pinned (its Jacobian is [I | J_r]: the body's x, y translate the toe)
        qdd_stance, lam = pinned_accelerations(M, tau_s * e_a - h, m.toe_jacobian(0, q, pv), m.toe_bias(0, q, qd, pv))
        return {"locked": (qdd_locked, tau_f), "free": (qdd_free, tau_f), "stance": (qdd_stance, tau_s)}, lam[1]

    # -- several legs (or a sliding toe): the constraint set of each combination of leg kinds ----
    @property
    def kinds(self) -> tuple:
        """The constraint kinds a leg can be in: ``locked`` (modes 0, 3), ``stance`` (1), ``free``
        (2) and, where the template's lift-off slides, ``slide`` (4)."""
        return ("stance", "free", "slide", "locked") if self.slide else ("stance", "free", "locked")

    def _kind_is(self, Z, i, kind):
        mode = self._s(Z, f"mode{i}")
        return {"stance": mode == 1, "free": mode == 2, "slide": mode == 4}.get(kind)

    def _select(self, Z, value, legs, fixed=None):
        """value(kinds) selected by the modes of ``legs`` (the other legs' kinds given in ``fixed``):
        nested if_else on each leg's mode, the last kind (locked) the default."""
        fixed = dict(fixed or {})
        legs = list(legs)
        if not legs:
            return value(tuple(fixed[i] for i in range(self.model.nlegs)))
        i, rest = legs[0], legs[1:]
        out = self._select(Z, value, rest, fixed | {i: self.kinds[-1]})
        for kind in reversed(self.kinds[:-1]):
            out = ca.if_else(self._kind_is(Z, i, kind), self._select(Z, value, rest, fixed | {i: kind}), out)
        return out

    @staticmethod
    def _rows(kinds):
        """The constraint rows of a combination of leg kinds: (``toe``, leg, its rows) of the legs
        in stance (both rows) or sliding (the vertical row), (``stop``, leg, None) of a locked leg."""
        rows = []
        for i, kind in enumerate(kinds):
            if kind == "stance":
                rows.append(("toe", i, slice(0, 2)))
            elif kind == "slide":
                rows.append(("toe", i, slice(1, 2)))
            elif kind == "locked":
                rows.append(("stop", i, None))
        return rows

    def _constraints(self, kinds, q, qd, pv):
        """(J, J̇ q̇) of a combination of leg kinds (None where no leg is constrained)."""
        m = self.model
        J, c = [], []
        for what, i, sl in self._rows(kinds):
            if what == "toe":
                J.append(m.toe_jacobian(i, q, pv)[sl, :])
                c.append(m.toe_bias(i, q, qd, pv)[sl])
            else:
                J.append(self._unit(m.length_index[i]).T)
                c.append(ca.SX(0))
        if not J:
            return None, None
        return ca.vertcat(*J), ca.vertcat(*c)

    def _constrained_problem(self, kinds, Z, P):
        """(M_r, rhs_r, J, c, rest, [τ_i], own) of the legs in ``kinds``: M_r q̈_r = rhs_r + Jᵀ λ,
        J q̈_r + c = 0 in the coordinates ``rest`` (the locked legs' lengths eliminated, q̈_l = 0;
        J, c None without a toe on the ground), rhs = τ − h with the hip torques τ_i, and ``own``
        the (leg, row of λ) of each normal force."""
        m = self.model
        q, qd, u, pv = self._parts(Z, P)
        M, h = m.mass_matrix(q, pv), m.bias(q, qd, pv)
        # a sliding toe is still on the ground: the hip keeps its stance law until the toe leaves
        # the ground (the stop or the sliding contact's lift-off)
        air = None   # an actuation's hip torques in the air (its drive delivering the flight law), if it gives them
        if self.actuation is None:
            taus = [m.torque(i, "stance" if k in ("stance", "slide") else "flight", q, qd, pv, u)
                    for i, k in enumerate(kinds)]
        else:
            fld = self.actuation_field(Z, P)[1]
            ground, air = list(fld.torques), fld.flight_torques
            taus = [ground[i] if k in ("stance", "slide") else m.torque(i, "flight", q, qd, pv, u)
                    for i, k in enumerate(kinds)]
            if air is not None:
                # the actuation's torque in the air where the leg is in the air; a leg on the ground
                # taken as released (the lift-off's check of the free toe's acceleration,
                # :meth:`free_toe_acceleration`) gets the template's law, its command
                for i, k in enumerate(kinds):
                    if k not in ("stance", "slide"):
                        mode = self._s(Z, f"mode{i}")
                        taus[i] = ca.if_else(ca.logic_or(mode == 1, mode == 4), taus[i], air[i])
        if self.swing == "in_flight" and air is None and any(k in ("stance", "slide") for k in kinds):
            # a leg after its stop holds its angle at the stop while another leg is on the ground
            for i, k in enumerate(kinds):
                if k == "locked":
                    hold = self._hold_inputs(Z, u, i)
                    taus[i] = ca.if_else(self._s(Z, f"mode{i}") == 3, m.torque(i, "flight", q, qd, pv, hold), taus[i])
        rhs = -h
        for i, tau in enumerate(taus):
            rhs = rhs + tau * self._unit(m.angle_index[i])
        locked = {m.length_index[i] for i, k in enumerate(kinds) if k == "locked"}
        rest = [k for k in range(m.nq) if k not in locked]
        J, c = [], []
        own = []   # (leg, row of λ) of the normal forces
        for i, kind in enumerate(kinds):
            if kind in ("stance", "slide"):
                Ji, ci = m.toe_jacobian(i, q, pv), m.toe_bias(i, q, qd, pv)
                if kind == "stance":
                    J.append(Ji[:, rest])
                    c.append(ci)
                    own.append((i, sum(r.shape[0] for r in J) - 1))
                else:
                    J.append(Ji[1, rest])
                    c.append(ci[1])
                    own.append((i, sum(r.shape[0] for r in J) - 1))
        return (M[rest, rest], rhs[rest], ca.vertcat(*J) if J else None, ca.vertcat(*c) if c else None,
                rest, taus, own)

    def _accelerations(self, kinds, Z, P):
        """(q̈, [τ_i], [λ_y,i]) with the legs in ``kinds``: the locked legs' lengths eliminated
        (q̈_l = 0), the toes' rows by the Schur complement of the remaining mass matrix
        (:func:`~stridemap.core.impacts.schur_accelerations`); λ_y,i the normal force of a leg on
        the ground (0 for the others)."""
        m = self.model
        M_r, rhs_r, J, c, rest, taus, own = self._constrained_problem(kinds, Z, P)
        qdd_r, lam = schur_accelerations(M_r, rhs_r, J, c)
        qdd = ca.SX.zeros(m.nq)
        for k, r in enumerate(rest):
            qdd[r] = qdd_r[k]
        lam_y = [ca.SX(0)] * m.nlegs
        for i, row in own:
            lam_y[i] = lam[row]
        return qdd, taus, lam_y

    def _acceleration_jacobian(self, kinds, Z, P, W):
        """(q̈, ∂q̈/∂W, [τ_i]) with the legs in ``kinds`` (W: entries of Z and P) (:meth:`_accelerations`), the
        derivative by the implicit function theorem: with the residuals R₁ = M_r q̈_r − rhs_r − Jᵀ λ
        and R₂ = J q̈_r + c, differentiated at fixed (q̈_r, λ) (the derivatives of explicit
        expressions, no solve), M_r ∂q̈_r = −∂R₁ + Jᵀ ∂λ, J ∂q̈_r = −∂R₂
        (:func:`~stridemap.core.impacts.kkt_solve`: the factors of M_r and of J M_r⁻¹ Jᵀ are those
        of the accelerations themselves). The same derivative as differentiating q̈ through its
        solve, in about half the operations."""
        m = self.model
        M_r, rhs_r, J, c, rest, taus, _ = self._constrained_problem(kinds, Z, P)
        qdd_r, lam = schur_accelerations(M_r, rhs_r, J, c)
        Q = ca.SX.sym("qdd_r", len(rest))
        R1 = ca.mtimes(M_r, Q) - rhs_r
        if J is None:
            dR1 = ca.substitute(ca.jacobian(R1, W), Q, qdd_r)
            dqdd_r, _ = kkt_solve(M_r, None, -dR1, None)
        else:
            L = ca.SX.sym("lambda", J.shape[0])
            dR1 = ca.substitute(ca.jacobian(R1 - ca.mtimes(J.T, L), W), ca.vertcat(Q, L), ca.vertcat(qdd_r, lam))
            dR2 = ca.substitute(ca.jacobian(ca.mtimes(J, Q) + c, W), Q, qdd_r)
            dqdd_r, _ = kkt_solve(M_r, J, -dR1, -dR2)
        qdd, dqdd = ca.SX.zeros(m.nq), ca.SX(m.nq, W.shape[0])
        for k, r in enumerate(rest):
            qdd[r] = qdd_r[k]
            dqdd[r, :] = dqdd_r[k, :]
        return qdd, dqdd, taus

    def setpoint_index(self, leg) -> int:
        """The index in u of the setpoint that the flight law of ``leg`` reads (the one it depends
        on; a law that reads none or several cannot be held)."""
        m = self.model
        q, qd = ca.SX.sym("q", m.nq), ca.SX.sym("qd", m.nq)
        pv, u = ca.SX.sym("pv", m.n_param_vector), ca.SX.sym("u", self.n_setpoints)
        tau = m.torque(leg, "flight", q, qd, pv, u)
        k = [j for j in range(self.n_setpoints) if ca.depends_on(tau, u[j])]
        if len(k) != 1:
            raise ValueError(f"{m.name}: the flight law of leg {leg} reads {len(k)} setpoints; swing='in_flight' "
                             f"needs one per leg")
        return k[0]

    def _hold_inputs(self, Z, u, leg):
        """The setpoints with that of ``leg`` replaced by its angle at the stop."""
        k = self.setpoint_index(leg)
        return ca.vertcat(*[self._s(Z, f"gamma_stop{leg}") if j == k else u[j] for j in range(self.n_setpoints)])

    def _combos(self, Z, P):
        """{kinds: (q̈, [τ_i], [λ_y,i])} of every combination of leg kinds (cached on Z, P)."""
        key = (id(Z), id(P))
        cache = self.__dict__.setdefault("_combo_cache", {})
        if key not in cache:
            cache[key] = (Z, P, {kinds: self._accelerations(kinds, Z, P)
                                 for kinds in product(self.kinds, repeat=self.model.nlegs)})
        return cache[key][2]

    def _field(self, Z, P, qdd, taus):
        m = self.model
        q, qd, u, pv = self._parts(Z, P)
        live = 1 - self._s(Z, "done")
        ode = ca.SX.zeros(self.nz)
        ode[0:m.nq] = live * qd
        ode[m.nq:2 * m.nq] = live * qdd
        taus = taus if isinstance(taus, (list, tuple)) else [taus]
        hip = taus[0] * qd[m.angle_index[0]]
        damp = m.param(pv, m.legs[0]["damping"]) * qd[m.length_index[0]] ** 2
        for i in range(1, m.nlegs):
            hip = hip + taus[i] * qd[m.angle_index[i]]
            damp = damp + m.param(pv, m.legs[i]["damping"]) * qd[m.length_index[i]] ** 2
        ode[self.index["W_hip"]] = live * hip
        ode[self.index["W_damp"]] = live * damp
        ode[self.index["clock"]] = live
        if self.actuation is not None:
            rates = self.actuation_field(Z, P)[1].rates
            for f in self.actuation.flows:
                if f.per_leg:
                    for i in range(m.nlegs):
                        ode[self.index[f"{f.state}{i}"]] = live * rates[f.state][i]
                else:
                    ode[self.index[f.state]] = live * rates[f.state]
        return ode

    def _general_field(self, Z, P, fixed):
        """The field with the legs in ``fixed`` (leg → kind) given, the others by their modes."""
        combos = self._combos(Z, P)
        free_legs = [i for i in range(self.model.nlegs) if i not in fixed]
        sel = lambda f: self._select(Z, f, free_legs, fixed)   # noqa: E731
        qdd = sel(lambda k: combos[k][0])
        taus = [sel(lambda k, i=i: combos[k][1][i]) for i in range(self.model.nlegs)]
        return self._field(Z, P, qdd, taus)

    def ode_in_contact(self, legs_in_stance):
        """The field where the legs flagged in ``legs_in_stance`` are in stance and the others not
        (locked, free flight or sliding, by their modes): the compiled driver integrates each step
        with its configuration's field."""
        Z, P = self.dae["x"], self.dae["p"]
        if not self.single:
            stance = {i: "stance" for i, f in enumerate(legs_in_stance) if f}
            fixed = dict(stance)
            flight = [i for i in range(self.model.nlegs) if i not in stance]
            # a leg out of stance is locked, free or sliding: select over those kinds only
            combos = self._combos(Z, P)
            kinds = [k for k in self.kinds if k != "stance"]

            def sel(f, legs, fx):
                if not legs:
                    return f(tuple(fx[i] for i in range(self.model.nlegs)))
                i, rest = legs[0], legs[1:]
                out = sel(f, rest, fx | {i: kinds[-1]})
                for kind in reversed(kinds[:-1]):
                    out = ca.if_else(self._kind_is(Z, i, kind), sel(f, rest, fx | {i: kind}), out)
                return out
            qdd = sel(lambda k: combos[k][0], flight, fixed)
            taus = [sel(lambda k, i=i: combos[k][1][i], flight, fixed) for i in range(self.model.nlegs)]
            return self._field(Z, P, qdd, taus)
        dyn, _ = self._dynamics(Z, P)
        if legs_in_stance[0]:
            return self._field(Z, P, *dyn["stance"])
        mode = self._s(Z, "mode0")
        qdd = ca.if_else(mode == 2, dyn["free"][0], dyn["locked"][0])
        tau = ca.if_else(mode == 2, dyn["free"][1], dyn["locked"][1])
        return self._field(Z, P, qdd, tau)

    @property
    def kind_groups(self) -> tuple:
        """The groups of constraint kinds (:attr:`kinds`) a leg's configuration distinguishes in the
        compiled driver (:meth:`ode_in_kinds`): stance, locked flight (the long phases), and the
        short ones after a lift-off (free flight, sliding) together."""
        if self.single:
            return (("stance",), ("locked",), ("free",))
        return (("stance",), ("locked",), ("free", "slide") if self.slide else ("free",))

    @property
    def mode_kinds(self) -> tuple:
        """The group in :attr:`kind_groups` of each leg mode 0..4 (:data:`MODE_NAMES`): locked for
        0 and 3, stance 1, free 2, sliding 4 (locked where the template does not slide: its legs
        never reach mode 4). The compiled driver picks the step of a state by it.

        >>> from stridemap.core.model import get_model
        >>> MassiveSystem(get_model("massive_hopper").massive_model).mode_kinds
        (1, 0, 2, 1, 1)
        """
        kind = {0: "locked", 1: "stance", 2: "free", 3: "locked", 4: "slide" if self.slide else "locked"}
        groups = self.kind_groups
        return tuple(next(g for g, kinds in enumerate(groups) if kind[m] in kinds) for m in range(5))

    def ode_in_kinds(self, groups):
        """The field where each leg i is in one of the constraint kinds ``groups[i]`` (a tuple of
        names of :attr:`kinds`, selected by the leg's mode where there are several): the
        accelerations of those constraints only (:meth:`ode_in_contact` selects among all of a
        flight leg's locked, free and sliding kinds, which evaluates each). Within one step the
        modes are constant, so the compiled driver integrates each step with the field of its
        configuration; the two agree wherever the modes are in ``groups``.

        >>> from stridemap.core.model import get_model
        >>> hs = MassiveSystem(get_model("massive_hopper").massive_model)
        >>> hs.kinds, hs.ode_in_kinds([("free",)]).shape
        (('stance', 'free', 'locked'), (24, 1))
        """
        Z, P = self.dae["x"], self.dae["p"]
        groups = [tuple(g) for g in groups]
        if self.single:
            dyn, _ = self._dynamics(Z, P)
            (kind,) = groups[0]
            return self._field(Z, P, *dyn[kind])
        combos = self._combos(Z, P)
        qdd = self._by_kinds(Z, groups, lambda k: combos[k][0])
        taus = [self._by_kinds(Z, groups, lambda k, i=i: combos[k][1][i]) for i in range(self.model.nlegs)]
        return self._field(Z, P, qdd, taus)

    def _by_kinds(self, Z, groups, f):
        """``f(kinds)`` selected by the legs' modes over their kind ``groups``: nested ``if_else`` on
        the modes of legs 0, 1, ..., the last kind of each group its default."""
        def sel(i, fixed):
            if i == len(groups):
                return f(tuple(fixed))
            out = sel(i + 1, fixed + [groups[i][-1]])
            for kind in reversed(groups[i][:-1]):
                out = ca.if_else(self._kind_is(Z, i, kind), sel(i + 1, fixed + [kind]), out)
            return out
        return sel(0, [])

    def ode_jacobians_in_kinds(self, groups):
        """(∂f/∂Z, ∂f/∂P) of the field :meth:`ode_in_kinds` ``(groups)`` at ``done`` = 0 (the
        compiled driver stops at done), or None for the one-legged formulation (differentiated
        directly). With f = F(Z, P, q̈(Z, P)) (the field's explicit rows: q̇, the flows, the
        hips' work), ∂f/∂w = ∂F/∂w + ∂F/∂q̈ · ∂q̈/∂w, the accelerations' derivative by the implicit
        function theorem (:meth:`_acceleration_jacobian`), selected by the modes as the
        accelerations are: the compiled driver's stage Jacobians, the same as differentiating the
        field in real arithmetic with half the operations in a stance.

        >>> from stridemap.core.model import get_model
        >>> hs = MassiveSystem(get_model("scout2_replica").massive_model)
        >>> jz, jp = hs.ode_jacobians_in_kinds([("locked",), ("locked",)])
        >>> jz.shape == (hs.nz, hs.nz), jp.shape == (hs.nz, hs.np)
        (True, True)
        """
        if self.single:
            return None
        Z, P = self.dae["x"], self.dae["p"]
        frozen = set(self.piecewise_constant_states)
        live = [k for k in range(self.nz) if k not in frozen]
        W = ca.vertcat(*[Z[k] for k in live], P)
        groups = [tuple(g) for g in groups]
        jacs = {}

        def part(kinds, j):
            if kinds not in jacs:
                jacs[kinds] = self._acceleration_jacobian(kinds, Z, P, W)
            return jacs[kinds][j]

        qdd = self._by_kinds(Z, groups, lambda k: part(k, 0))
        dqdd = self._by_kinds(Z, groups, lambda k: part(k, 1))
        taus = [self._by_kinds(Z, groups, lambda k, i=i: part(k, 2)[i]) for i in range(self.model.nlegs)]
        Q = ca.SX.sym("qdd", self.model.nq)
        F = ca.substitute(self._field(Z, P, Q, taus), Z[self.index["done"]], 0)
        jac = ca.substitute(ca.jacobian(F, W) + ca.mtimes(ca.jacobian(F, Q), dqdd), Q, qdd)
        jz = ca.SX(self.nz, self.nz)
        jz[:, live] = jac[:, :len(live)]
        return jz, jac[:, len(live):]

    def inactive_indicators(self, groups) -> tuple:
        """The indices of the events whose indicators are their inactive constant 1 wherever each
        leg i is in one of the kinds ``groups[i]``: the sliding lift-off of a leg that cannot slide
        there (its indicator reads the sliding contact's normal force, which ``if_else`` would
        evaluate in every step). The compiled driver's steps take them as constants.

        >>> from stridemap.core.model import get_model
        >>> hs = MassiveSystem(get_model("scout2_replica").massive_model)
        >>> [hs.events[k].name for k in hs.inactive_indicators([("locked",), ("free", "slide")])]
        ['liftoff_back']
        """
        groups = [tuple(g) for g in groups]
        return tuple(k for k, e in enumerate(self.events)
                     if e.kind == "slide_liftoff" and "slide" not in groups[e.leg])

    @property
    def piecewise_constant_states(self) -> tuple:
        """The indices of the states that only the transitions set, to constants (the leg modes,
        ``stance<i>``, ``held<i>``, an actuation's flags, ``done``, ``fault``): their tangents are
        zero throughout a stride, so the stage Jacobians of :meth:`ode_jacobians_in_kinds` have no
        columns for them (the compiled driver checks that no transition gives them a tangent).

        >>> from stridemap.core.model import get_model
        >>> hs = MassiveSystem(get_model("massive_hopper").massive_model)
        >>> [hs.state_names[k] for k in hs.piecewise_constant_states]
        ['mode0', 'stance0', 'done', 'fault']
        """
        names = [f"{n}{i}" for i in range(self.model.nlegs) for n in ("mode", "stance", "held")]
        if self.actuation is not None:
            names += [f"{n}{i}" for i in range(self.model.nlegs) for n in self.actuation.flags]
        return tuple(self.index[n] for n in (*names, "done", "fault") if n in self.index)

    def constant_in_kinds(self, groups) -> dict:
        """The states known where each leg i is in one of the kinds ``groups[i]``: those of
        :meth:`constant_in_contact` (``stance<i>``, the mode in stance) and the mode of a leg in
        free flight or sliding alone (a locked leg's mode is 0 or 3).

        >>> from stridemap.core.model import get_model
        >>> hs = MassiveSystem(get_model("massive_hopper").massive_model)
        >>> hs.constant_in_kinds([("free",)])
        {11: 0.0, 10: 2.0}
        """
        groups = [tuple(g) for g in groups]
        out = self.constant_in_contact([g == ("stance",) for g in groups])
        for i, g in enumerate(groups):
            if g in (("free",), ("slide",)):
                out[self.index[f"mode{i}"]] = 2.0 if g == ("free",) else 4.0
        return out

    def constant_in_contact(self, legs_in_stance) -> dict:
        """The states known in a contact configuration: ``stance<i>`` (1 in stance, else 0) and, in
        stance, the mode (1); the compiled driver substitutes them, so that a flight step does not
        evaluate the stance's contact force (the lift-off indicator) and a stance step none of
        the flight indicators.

        >>> from stridemap.core.model import get_model
        >>> hs = MassiveSystem(get_model("massive_hopper").massive_model)
        >>> hs.constant_in_contact([0]), hs.constant_in_contact([1])
        ({11: 0.0}, {11: 1.0, 10: 1.0})
        """
        out = {}
        for i, f in enumerate(legs_in_stance):
            if f:
                out[self.index[f"stance{i}"]] = 1.0
                out[self.index[f"mode{i}"]] = 1.0
            else:
                out[self.index[f"stance{i}"]] = 0.0
        return out

    def initial_state(self, x, pv=None, u=None):
        """The hybrid state at the section state ``x``: every leg in mode 0, l = l0, event times −1."""
        if pv is None:
            raise ValueError("initial_state of a MassiveSystem needs the parameter vector pv")
        z = [0] * self.nz
        for k, v in enumerate(self.model.section_to_qqd(x, pv)):
            z[k] = v
        for i in range(self.model.nlegs):
            for n in ("t_td", "t_stop", "t_lo") + (("t_slip",) if self.slide else ()):
                z[self.index[f"{n}{i}"]] = -1
            if self.actuation is not None:
                for n in self.actuation.flags:
                    z[self.index[f"{n}{i}"]] = self.actuation.initial_flags.get(n, 0)
        if self.start_settle is not None:
            # the regimes of the drives already on at the start apex (an actuation driving the
            # legs in flight): its settle at the start state (rule 2 of the bounding controller);
            # 0/1 values through a comparison, so that ∂z0/∂(x, u) is structurally zero there
            if u is None:
                raise ValueError(f"initial_state of a MassiveSystem with {self.actuation.name} in flight needs "
                                 "the map inputs u (the drive's regime at the start depends on them)")
            keys, F = self.start_settle
            vals = F(ca.vertcat(*z), ca.vertcat(*[u[k] for k in range(self.n_inputs)], pv))
            for j, (name, leg) in enumerate(keys):
                z[self.index[f"{name}{leg}"]] = ca.if_else(vals[j] > 0.5, 1, 0)
        return z

    @cached_property
    def start_settle(self):
        """None, or (the flags, ``(Z, P) -> their values``) of the actuation's
        :meth:`~stridemap.core.actuation.Actuation.settle` at the start apex, where the actuation
        drives the hips in the air (its field gives :attr:`flight_torques
        <stridemap.core.actuation.ActuationField.flight_torques>`): every leg is in flight there,
        so its drive's regime is decided at the start as after a touchdown or lift-off."""
        if self.actuation is None:
            return None
        Z, P = ca.SX.sym("z", self.nz), ca.SX.sym("p", self.np)
        st = self.actuated_state(Z, P)
        if self.actuation.field(st).flight_torques is None:
            return None
        updates = self.actuation.settle(st)
        if not updates:
            return None
        keys = tuple(updates)
        return keys, ca.Function("start_settle", [Z, P], [ca.vertcat(*[updates[k] for k in keys])])

    def initial_vector(self, x, pv, u=None) -> np.ndarray:
        """:meth:`initial_state` at a numeric apex ``x``, parameter vector ``pv`` (and map inputs
        ``u``, needed where :attr:`start_settle` is not None), as an array."""
        u = None if u is None else [float(v) for v in np.asarray(u, float).ravel()]
        return np.asarray(ca.evalf(ca.vertcat(*self.initial_state([float(v) for v in x], ca.DM(pv), u))),
                          float).ravel()

    def _normal_forces(self, Z, P):
        """Per leg (λ_y in stance, λ_y of the sliding contact): the normal forces the lift-off
        indicators read, selected by the other legs' modes."""
        nl = self.model.nlegs
        if self.single:
            return [self._dynamics(Z, P)[1]], [None]
        combos = self._combos(Z, P)
        st, sl = [], []
        for i in range(nl):
            others = [j for j in range(nl) if j != i]
            st.append(self._select(Z, lambda k, i=i: combos[k][2][i], others, {i: "stance"}))
            sl.append(self._select(Z, lambda k, i=i: combos[k][2][i], others, {i: "slide"}) if self.slide else None)
        return st, sl

    def free_toe_acceleration(self, Z, P, leg):
        """The vertical acceleration of the toe of ``leg`` were it released (free flight, the other
        legs as their modes are): ÿ_T = (J_T q̈_free + J̇_T q̇)_y."""
        m = self.model
        q, qd, u, pv = self._parts(Z, P)
        combos = self._combos(Z, P)
        qdd = self._select(Z, lambda k: combos[k][0], [j for j in range(m.nlegs) if j != leg], {leg: "free"})
        return (ca.mtimes(m.toe_jacobian(leg, q, pv), qdd) + m.toe_bias(leg, q, qd, pv))[1]

    def _build(self):
        m = self.model
        Z, P = ca.SX.sym("z", self.nz), ca.SX.sym("p", self.np)
        q, qd, u, pv = self._parts(Z, P)
        done = self._s(Z, "done")
        if self.single:
            mode = self._s(Z, "mode0")
            dyn, lam_y = self._dynamics(Z, P)
            qdd = ca.if_else(mode == 1, dyn["stance"][0], ca.if_else(mode == 2, dyn["free"][0], dyn["locked"][0]))
            tau = ca.if_else(mode == 1, dyn["stance"][1], ca.if_else(mode == 2, dyn["free"][1], dyn["locked"][1]))
            ode = self._field(Z, P, qdd, tau)
            lam_st, lam_sl = [lam_y], [None]
        else:
            ode = self._general_field(Z, P, {})
            lam_st, lam_sl = self._normal_forces(Z, P)
        one = ca.SX(1)
        zero = []
        for e in self.events:
            live = done == 0
            i = e.leg
            if i is not None:
                mode = self._s(Z, f"mode{i}")
                li = m.length_index[i]
                l0 = m.param(pv, m.legs[i]["rest_length"])
                toe_y = m.toe(i, q, pv)[1]
            if e.kind == "touchdown":
                zero.append(ca.if_else(ca.logic_and(mode == 0, live), toe_y, one))
            elif e.kind == "stop":
                zero.append(ca.if_else(ca.logic_and(mode == 1, live), l0 - q[li], one))
            elif e.kind == "liftoff":   # (written with the stance flag, so that it drops out of flight steps)
                on = self._s(Z, f"stance{i}")
                if self.slide:   # (a held toe's lift-off is disarmed until the stop)
                    on = on * (1 - self._s(Z, f"held{i}"))
                zero.append(ca.if_else(live, on * lam_st[i] + (1 - on), one))
            elif e.kind == "stop_free":
                moving = mode == 2 if not self.slide else ca.logic_or(mode == 2, mode == 4)
                zero.append(ca.if_else(ca.logic_and(moving, live), l0 - q[li], one))
            elif e.kind == "slide_liftoff":
                armed = ca.logic_and(mode == 4, self._s(Z, f"held{i}") == 0)
                zero.append(ca.if_else(ca.logic_and(armed, live), lam_sl[i], one))
            elif e.kind.startswith("actuation:"):
                st, fld = self.actuation_field(Z, P)
                zero.append(self.actuation.indicator(e.kind[len("actuation:"):], i, st, fld))
            elif e.kind == "apex":
                armed = self._s(Z, "mode0") == 3
                for j in range(1, m.nlegs):
                    armed = ca.logic_and(armed, self._s(Z, f"mode{j}") == 3)
                zero.append(ca.if_else(ca.logic_and(armed, live), qd[1], one))
            elif e.kind == "ground":
                zero.append(ca.if_else(live, q[1], one))
            elif e.kind == "retouch":
                lifted = mode >= 2 if not self.slide else ca.logic_or(mode == 2, mode == 3)
                zero.append(ca.if_else(ca.logic_and(lifted, live), toe_y + RETOUCH_DEPTH, one))
        self.dae = {"x": Z, "p": P, "ode": ode, "zero": ca.vertcat(*zero)}
        k = ca.SX.sym("index")
        t = ca.SX.sym("t")
        post = ca.SX(Z)
        for n_e, e in enumerate(self.events):
            post = ca.if_else(k == n_e, self.apply(e, Z, P), post)
        empty = ca.SX(0, 1)
        self.transition = ca.Function("transition", [k, t, Z, empty, P, empty], [post, empty],
                                      ca.event_in(), ca.event_out())

    # -- transitions ------------------------------------------------------------------------
    def _impact(self, Z, P, leg, kind):
        """q̇⁺ of the impact of ``leg`` that puts it in ``kind`` (``stance``: touchdown; ``locked``:
        the stop), the other legs' constraints (a toe in stance or sliding, a leg at its stop)
        holding through it: the plastic impact with the rows of the constraint set after the event
        (:func:`~stridemap.core.impacts.schur_impact`), selected by the other legs' modes."""
        m = self.model
        q, qd, u, pv = self._parts(Z, P)
        if self.single:
            return m.impact("touchdown" if kind == "stance" else "stop", leg, q, qd, pv)[0]
        M = m.mass_matrix(q, pv)

        def after(kinds):
            J, _ = self._constraints(kinds, q, qd, pv)
            return schur_impact(M, J, qd)[0]
        return self._select(Z, after, [j for j in range(m.nlegs) if j != leg], {leg: kind})

    def _stop_impact(self, Z, P, new, leg, check_toe):
        m = self.model
        q, qd, u, pv = self._parts(Z, P)
        li, nq = m.length_index[leg], m.nq
        M = m.mass_matrix(q, pv)
        qd_plus = self._impact(Z, P, leg, "locked")
        l0 = m.param(pv, m.legs[leg]["rest_length"])
        new[li] = l0                           # on the stop (the event's l, to the event tolerance)
        new[nq:2 * nq] = qd_plus
        new[self.index[f"mode{leg}"]] = 3
        new[self.index[f"stance{leg}"]] = 0
        if self.slide:
            new[self.index[f"held{leg}"]] = 0
        if self.swing == "in_flight":
            new[self.index[f"gamma_stop{leg}"]] = m.leg_angle(leg, q, qd, pv)[0]
        new[self.index[f"t_stop{leg}"]] = self._s(Z, "clock")
        new[self.index[f"dE_stop{leg}"]] = kinetic_energy(M, qd) - kinetic_energy(M, qd_plus)
        if check_toe is not None:
            vy = ca.mtimes(m.toe_jacobian(leg, q, pv), qd_plus)[1]
            stays = vy <= 0
            if check_toe is not True:   # (a sliding toe: only where the leg slid)
                stays = ca.logic_and(check_toe, stays)
            new[self.index["fault"]] = ca.if_else(stays, FAULT_TOE_STAYS, self._s(Z, "fault"))
            new[self.index["done"]] = ca.if_else(stays, 1, self._s(Z, "done"))
        return new

    def _touch(self, Z, P, new, leg, qd_plus):
        """The per-leg records of a touchdown of ``leg`` (mode, toe, time, angle)."""
        m = self.model
        q, qd, u, pv = self._parts(Z, P)
        new[self.index[f"mode{leg}"]] = 1
        new[self.index[f"stance{leg}"]] = 1
        new[self.index[f"toe{leg}"]] = m.toe(leg, q, pv)[0]
        new[self.index[f"t_td{leg}"]] = self._s(Z, "clock")
        new[self.index[f"gamma_td{leg}"]] = m.leg_angle(leg, q, qd, pv)[0]
        return new

    def _coinciding_touchdowns(self, Z, P, leg):
        """1 where every other leg is in mode 0 with its toe's height within
        :data:`~stridemap.core.coincidence.COINCIDENT_TIME` of zero, falling: a double touchdown."""
        m = self.model
        q, qd, u, pv = self._parts(Z, P)
        out = 1
        for j in range(m.nlegs):
            if j == leg:
                continue
            g = m.toe(j, q, pv)[1]
            gd = ca.mtimes(m.toe_jacobian(j, q, pv), qd)[1]
            near = ca.logic_and(gd < 0, ca.fabs(g) <= COINCIDENT_TIME * ca.fabs(gd))
            out = ca.logic_and(out, ca.logic_and(self._s(Z, f"mode{j}") == 0, near))
        return out

    def _touchdown(self, Z, P, leg, cascade):
        m = self.model
        q, qd, u, pv = self._parts(Z, P)
        nq = m.nq
        new = ca.SX(Z)
        M = m.mass_matrix(q, pv)
        qd_plus = self._impact(Z, P, leg, "stance")
        new[nq:2 * nq] = qd_plus
        new = self._touch(Z, P, new, leg, qd_plus)
        new[self.index[f"dE_td{leg}"]] = kinetic_energy(M, qd) - kinetic_energy(M, qd_plus)
        bad = qd_plus[m.length_index[leg]] > 0
        new[self.index["fault"]] = ca.if_else(bad, FAULT_STOP_AT_TOUCHDOWN, self._s(Z, "fault"))
        new[self.index["done"]] = ca.if_else(bad, 1, self._s(Z, "done"))
        if not cascade or m.nlegs == 1:
            return new
        # a double touchdown: one impact with both toes (the generated impact_touchdown_all); its
        # loss is recorded at the leg located first
        both = ca.SX(Z)
        qd_all = m.module.impact_touchdown_all(q, qd, pv)[0]
        both[nq:2 * nq] = qd_all
        bad = 0
        for j in range(m.nlegs):
            both = self._touch(Z, P, both, j, qd_all)
            bad = ca.logic_or(bad, qd_all[m.length_index[j]] > 0)
        both[self.index[f"dE_td{leg}"]] = kinetic_energy(M, qd) - kinetic_energy(M, qd_all)
        both[self.index["fault"]] = ca.if_else(bad, FAULT_STOP_AT_TOUCHDOWN, self._s(Z, "fault"))
        both[self.index["done"]] = ca.if_else(bad, 1, self._s(Z, "done"))
        return ca.if_else(self._coinciding_touchdowns(Z, P, leg), both, new)

    def apply(self, e, Z, P, cascade=True):
        """The state right after event ``e`` (its jump map Δ). With several legs and ``cascade``,
        a touchdown with the other legs' toes at the ground at the same instant is the double
        touchdown, one impact with every toe. With an actuation, its own events change its flags
        (:meth:`Actuation.on_event <stridemap.core.actuation.Actuation.on_event>`), an event of a
        leg at the instant of that leg's stop is followed by the stop in the same transition
        (``_coinciding_stop``), and the engine's touchdowns and lift-offs are followed by its
        flag updates."""
        if self.actuation is None:
            return self._apply(e, Z, P, cascade)
        if e.kind.startswith("actuation:"):
            new = self.with_flags(Z, self.actuation.on_event(e.kind[len("actuation:"):], e.leg,
                                                             self.actuated_state(Z, P)))
            if not cascade or e.leg is None:
                return new
            stop = next(ev for ev in self.events if ev.kind == "stop" and ev.leg == e.leg)
            both = self._actuation_after(new, self._apply(stop, new, P, cascade), P)
            return ca.if_else(self._coinciding_stop(new, P, e.leg), both, new)
        return self._actuation_after(Z, self._apply(e, Z, P, cascade), P)

    def _coinciding_stop(self, Z, P, leg):
        """1 where ``leg`` is in stance with its length within
        :data:`~stridemap.core.coincidence.COINCIDENT_TIME` of the stop, extending: an actuation's
        event of the leg at the instant of its stop, which is applied with it (one transition, as a
        double touchdown is one impact; an integrator that applies one event at a time would
        otherwise lose the stop, whose indicator the first transition leaves at zero)."""
        m = self.model
        q, qd, u, pv = self._parts(Z, P)
        li = m.length_index[leg]
        gap = m.param(pv, m.legs[leg]["rest_length"]) - q[li]
        rate = qd[li]
        near = ca.logic_and(rate > 0, ca.fabs(gap) <= COINCIDENT_TIME * rate)
        return ca.logic_and(self._s(Z, f"mode{leg}") == 1, near)

    def _apply(self, e, Z, P, cascade=True):
        m = self.model
        new = ca.SX(Z)
        i = e.leg
        if e.kind == "touchdown":
            return self._touchdown(Z, P, i, cascade)
        if e.kind == "stop":
            return self._stop_impact(Z, P, new, i, check_toe=True)
        if e.kind == "stop_free":
            return self._stop_impact(Z, P, new, i, check_toe=(self._s(Z, f"mode{i}") == 4) if self.slide else None)
        if e.kind == "liftoff":
            new[self.index[f"stance{i}"]] = 0
            if self.slide:
                # the toe leaves the ground where its free acceleration agrees (upward); else the
                # tangential force is released first and the toe slides where the sliding
                # contact's normal force holds it down; else the toe is held until the stop
                _, lam_sl = self._normal_forces(Z, P)
                leaves = self.free_toe_acceleration(Z, P, i) >= 0
                slides = ca.logic_and(ca.logic_not(leaves), lam_sl[i] > 0)
                new[self.index[f"mode{i}"]] = ca.if_else(leaves, 2, ca.if_else(slides, 4, 1))
                new[self.index[f"stance{i}"]] = ca.if_else(ca.logic_or(leaves, slides), 0, 1)
                new[self.index[f"held{i}"]] = ca.if_else(ca.logic_or(leaves, slides), 0, 1)
                new[self.index[f"t_slip{i}"]] = ca.if_else(leaves, -1, self._s(Z, "clock"))
                new[self.index[f"t_lo{i}"]] = ca.if_else(leaves, self._s(Z, "clock"), -1)
            else:
                new[self.index[f"mode{i}"]] = 2
                new[self.index[f"t_lo{i}"]] = self._s(Z, "clock")
            return new
        if e.kind == "slide_liftoff":
            # the sliding toe leaves the ground where its free acceleration agrees, else it is
            # held on the ground (still sliding) until the stop
            leaves = self.free_toe_acceleration(Z, P, i) >= 0
            new[self.index[f"mode{i}"]] = ca.if_else(leaves, 2, 4)
            new[self.index[f"held{i}"]] = ca.if_else(leaves, 0, 1)
            new[self.index[f"t_lo{i}"]] = ca.if_else(leaves, self._s(Z, "clock"), -1)
            return new
        new[self.index["done"]] = 1
        if e.kind == "ground":
            new[self.index["fault"]] = FAULT_GROUND
        elif e.kind == "retouch":
            new[self.index["fault"]] = FAULT_RETOUCH + i
        return new
