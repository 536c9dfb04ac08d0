"""A template with massive legs at run time: its model and the stride as a hybrid ODE with impacts.

:class:`MassiveModel` reads a generated module of a
:class:`~stridemap.derive.massiveleg.MassiveTemplate` (``TEMPLATE["kind"] == "massive"``): the
mass matrix M(q), the bias h(q, q̇), the toe, its Jacobian J_T and J̇_T q̇, the leg angle and the
hip-torque laws. :func:`massive_model` finds one by name (the one registry,
:func:`~stridemap.core.model.get_model`: e.g. the examples' ``massive_hopper``) or by the path of
a generated module.

:class:`MassiveSystem` is the stride apex → apex as one hybrid ODE, in the interface of
:class:`~stridemap.core.hybrid.HybridSystem` that the integrators read (``dae``, ``transition``,
``events``, ``apply``, ``ode_in_contact``, ``initial_state``), so the same compiled DOP853 driver
(:func:`stridemap.core.integrator.compile_stride`) and CasADi's ``erk`` with event sensitivities
integrate it. The leg's mode is a state, constant between events:

* 0 ``L`` locked flight before touchdown, 3 ``L`` locked flight after the stop: the stop holds
  l = l0 (l̇ = 0): the rows of q̈ but l's solve M_rr q̈_r = (E τ_fl − h)_r, q̈_l = 0
  (:func:`~stridemap.core.impacts.ldl_solve`);
* 1 ``S`` stance: the toe pinned where it touched down, q̈ and λ = (λ_x, λ_y) of the KKT
  system with J_T (J_T q̈ + J̇_T q̇ = 0), solved in the coordinates other than x, y
  (:func:`~stridemap.core.impacts.pinned_accelerations`), τ = the stance law;
* 2 ``F`` free flight after a lift-off with l < l0: M q̈ = E τ_fl − h (from the factors of
  M_rr by its Schur complement).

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

The engine integrates one massive leg; the derivation, the generated impact maps (with several
legs also ``impact_touchdown_all``, a double touchdown as one impact) and
:func:`~stridemap.core.impacts.plastic_impact` (stacked rows) are for any number.

Example
-------
>>> hs = MassiveSystem(massive_model("massive_hopper"))
>>> [e.name for e in hs.events]
['touchdown', 'stop', 'liftoff', 'stop', 'apex', 'ground', 'retouch']
"""
from __future__ import annotations

from functools import cached_property

import casadi as ca
import numpy as np

from .impacts import kinetic_energy, ldl_solve, pinned_accelerations
from .model import get_model
from .modes import FAULT_GROUND, FAULT_RETOUCH, EventSpec

__all__ = ["MassiveModel", "MassiveSystem", "massive_model", "MODE_NAMES",
           "FAULT_STOP_AT_TOUCHDOWN", "FAULT_TOE_STAYS", "RETOUCH_DEPTH", "FAULT_NAMES"]

#: The leg's modes (the state ``mode0``).
MODE_NAMES = {0: "locked flight", 1: "stance", 2: "free flight", 3: "locked flight after the stop"}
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
               FAULT_RETOUCH: "the toe touched the ground again before the apex"}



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


def massive_model(name_or_path) -> MassiveModel:
    """The :class:`MassiveModel` of a template with massive legs: a registered name or path (as
    :func:`~stridemap.core.model.get_model` takes it) or a :class:`~stridemap.core.model.Model`."""
    if isinstance(name_or_path, MassiveModel):
        return name_or_path
    model = get_model(name_or_path)
    if not model.massive:
        raise ValueError(f"{model.name!r} is not a template with massive legs")
    return model.massive_model


class MassiveSystem:
    """The hybrid ODE of one apex-to-apex stride of a massive-leg ``model`` (module docstring).

    State (``index``): q, q̇, then per leg ``mode``, ``stance`` (1 in stance, else 0), ``toe`` (x_toe), ``t_td``, ``gamma_td``,
    ``t_stop``, ``t_lo``, ``dE_td``, ``dE_stop``; then ``W_hip``, ``W_damp``, ``clock``, ``done``,
    ``fault``. Parameters P = (u, pv): the setpoints, then the parameter vector.
    """

    def __init__(self, model: MassiveModel):
        if model.nlegs != 1:
            raise NotImplementedError(f"{model.name}: the stride engine integrates one massive leg "
                                      f"(the template has {model.nlegs})")
        qs, ps = ca.SX.sym("q", model.nq), ca.SX.sym("p", model.n_param_vector)
        Jxy = model.toe_jacobian(0, qs, ps)[:, :2]
        if not all(Jxy[i, j].is_constant() and float(ca.evalf(Jxy[i, j])) == (i == j) for i in range(2) for j in range(2)):
            raise NotImplementedError(f"{model.name}: the stance dynamics need a toe that the body's x, y translate "
                                      f"(its Jacobian [I | J_r])")
        self.model = model
        self.passive = False
        self.general = False
        self.cycle = False
        self.actuation = None
        nq = model.nq
        names = [f"q{i}" for i in range(nq)] + [f"qd{i}" for i in range(nq)]
        names += ["mode0", "stance0", "toe0", "t_td0", "gamma_td0", "t_stop0", "t_lo0", "dE_td0", "dE_stop0"]
        names += ["W_hip", "W_damp", "clock", "done", "fault"]
        self.state_names = tuple(names)
        self.index = {n: k for k, n in enumerate(names)}
        self.nz = len(names)
        self.n_td = self.n_inputs = len(model.input_names)
        self.td_index = tuple(range(self.n_td))
        self.np = self.n_inputs + model.n_param_vector
        self.flow_states = ("W_hip", "W_damp")
        self.events = (EventSpec("touchdown", "touchdown", 0), EventSpec("stop", "stop", 0),
                       EventSpec("liftoff", "liftoff", 0), EventSpec("stop", "stop_free", 0),
                       EventSpec("apex", "apex", None), EventSpec("ground", "ground", None),
                       EventSpec("retouch", "retouch", 0))
        self._build()

    # -- helpers ------------------------------------------------------------------------
    def _parts(self, Z, P):
        nq = self.model.nq
        return Z[0:nq], Z[nq:2 * nq], P[:self.n_inputs], P[self.n_inputs:]

    def _s(self, Z, name):
        return Z[self.index[name]]

    def _unit(self, k):
        e = ca.SX.zeros(self.model.nq)
        e[k] = 1
        return e

    def _dynamics(self, Z, P):
        """{mode kind: (q̈, τ)} and λ_y of the stance: the fields of the three constraint sets."""
        m = self.model
        q, qd, u, pv = self._parts(Z, P)
        M, h = m.mass_matrix(q, pv), m.bias(q, qd, pv)
        a, li = m.angle_index[0], m.length_index[0]
        e_a = self._unit(a)
        tau_f, tau_s = m.torque(0, "flight", q, qd, pv, u), m.torque(0, "stance", q, qd, pv, u)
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

    def _field(self, Z, P, qdd, tau):
        m = self.model
        q, qd, u, pv = self._parts(Z, P)
        live = 1 - self._s(Z, "done")
        ode = ca.SX.zeros(self.nz)
        ode[0:m.nq] = live * qd
        ode[m.nq:2 * m.nq] = live * qdd
        a, li = m.angle_index[0], m.length_index[0]
        ode[self.index["W_hip"]] = live * tau * qd[a]
        ode[self.index["W_damp"]] = live * m.param(pv, m.legs[0]["damping"]) * qd[li] ** 2
        ode[self.index["clock"]] = live
        return ode

    def ode_in_contact(self, legs_in_stance):
        """The field where the leg is in stance (``[1]``) or not (``[0]``: locked or free flight,
        by the mode): the compiled driver integrates each step with its configuration's field."""
        Z, P = self.dae["x"], self.dae["p"]
        dyn, _ = self._dynamics(Z, P)
        if legs_in_stance[0]:
            return self._field(Z, P, *dyn["stance"])
        mode = self._s(Z, "mode0")
        qdd = ca.if_else(mode == 2, dyn["free"][0], dyn["locked"][0])
        tau = ca.if_else(mode == 2, dyn["free"][1], dyn["locked"][1])
        return self._field(Z, P, qdd, tau)

    def constant_in_contact(self, legs_in_stance) -> dict:
        """The states known in a contact configuration: ``stance0`` (1 in stance, else 0) and, in
        stance, the mode (1); the compiled driver substitutes them, so that a flight step does not
        evaluate the stance's contact force (the lift-off indicator) and a stance step none of
        the flight indicators.

        >>> hs = MassiveSystem(massive_model("massive_hopper"))
        >>> hs.constant_in_contact([0]), hs.constant_in_contact([1])
        ({11: 0.0}, {11: 1.0, 10: 1.0})
        """
        if legs_in_stance[0]:
            return {self.index["stance0"]: 1.0, self.index["mode0"]: 1.0}
        return {self.index["stance0"]: 0.0}

    def initial_state(self, x, pv=None, u=None):
        """The hybrid state at the section state ``x``: mode 0, l = l0, event times −1."""
        if pv is None:
            raise ValueError("initial_state of a MassiveSystem needs the parameter vector pv")
        z = [0] * self.nz
        for k, v in enumerate(self.model.section_to_qqd(x, pv)):
            z[k] = v
        for n in ("t_td0", "t_stop0", "t_lo0"):
            z[self.index[n]] = -1
        return z

    def initial_vector(self, x, pv, u=None) -> np.ndarray:
        return np.asarray(ca.evalf(ca.vertcat(*self.initial_state([float(v) for v in x], ca.DM(pv)))),
                          float).ravel()

    def _build(self):
        m = self.model
        Z, P = ca.SX.sym("z", self.nz), ca.SX.sym("p", self.np)
        q, qd, u, pv = self._parts(Z, P)
        done, mode = self._s(Z, "done"), self._s(Z, "mode0")
        dyn, lam_y = self._dynamics(Z, P)
        qdd = ca.if_else(mode == 1, dyn["stance"][0], ca.if_else(mode == 2, dyn["free"][0], dyn["locked"][0]))
        tau = ca.if_else(mode == 1, dyn["stance"][1], ca.if_else(mode == 2, dyn["free"][1], dyn["locked"][1]))
        ode = self._field(Z, P, qdd, tau)
        one = ca.SX(1)
        li = m.length_index[0]
        l0 = m.param(pv, m.legs[0]["rest_length"])
        toe_y = m.toe(0, q, pv)[1]
        zero = []
        for e in self.events:
            live = done == 0
            if e.kind == "touchdown":
                zero.append(ca.if_else(ca.logic_and(mode == 0, live), toe_y, one))
            elif e.kind == "stop":
                zero.append(ca.if_else(ca.logic_and(mode == 1, live), l0 - q[li], one))
            elif e.kind == "liftoff":   # (written with the stance flag, so that it drops out of flight steps)
                on = self._s(Z, "stance0")
                zero.append(ca.if_else(live, on * lam_y + (1 - on), one))
            elif e.kind == "stop_free":
                zero.append(ca.if_else(ca.logic_and(mode == 2, live), l0 - q[li], one))
            elif e.kind == "apex":
                zero.append(ca.if_else(ca.logic_and(mode == 3, live), qd[1], one))
            elif e.kind == "ground":
                zero.append(ca.if_else(live, q[1], one))
            elif e.kind == "retouch":
                zero.append(ca.if_else(ca.logic_and(mode >= 2, live), toe_y + RETOUCH_DEPTH, one))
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
    def _stop_impact(self, Z, P, new, check_toe):
        m = self.model
        q, qd, u, pv = self._parts(Z, P)
        li, nq = m.length_index[0], m.nq
        M = m.mass_matrix(q, pv)
        qd_plus, _ = m.impact("stop", 0, q, qd, pv)
        l0 = m.param(pv, m.legs[0]["rest_length"])
        new[li] = l0                           # on the stop (the event's l, to the event tolerance)
        new[nq:2 * nq] = qd_plus
        new[self.index["mode0"]] = 3
        new[self.index["stance0"]] = 0
        new[self.index["t_stop0"]] = self._s(Z, "clock")
        new[self.index["dE_stop0"]] = kinetic_energy(M, qd) - kinetic_energy(M, qd_plus)
        if check_toe:
            vy = ca.mtimes(m.toe_jacobian(0, q, pv), qd_plus)[1]
            stays = vy <= 0
            new[self.index["fault"]] = ca.if_else(stays, FAULT_TOE_STAYS, self._s(Z, "fault"))
            new[self.index["done"]] = ca.if_else(stays, 1, self._s(Z, "done"))
        return new

    def apply(self, e, Z, P, cascade=True):
        """The state right after event ``e`` (its jump map Δ; no events coincide with one leg)."""
        m = self.model
        q, qd, u, pv = self._parts(Z, P)
        nq, li = m.nq, m.length_index[0]
        new = ca.SX(Z)
        if e.kind == "touchdown":
            M = m.mass_matrix(q, pv)
            qd_plus, _ = m.impact("touchdown", 0, q, qd, pv)
            new[nq:2 * nq] = qd_plus
            new[self.index["mode0"]] = 1
            new[self.index["stance0"]] = 1
            new[self.index["toe0"]] = m.toe(0, q, pv)[0]
            new[self.index["t_td0"]] = self._s(Z, "clock")
            new[self.index["gamma_td0"]] = m.leg_angle(0, q, qd, pv)[0]
            new[self.index["dE_td0"]] = kinetic_energy(M, qd) - kinetic_energy(M, qd_plus)
            bad = qd_plus[li] > 0
            new[self.index["fault"]] = ca.if_else(bad, FAULT_STOP_AT_TOUCHDOWN, self._s(Z, "fault"))
            new[self.index["done"]] = ca.if_else(bad, 1, self._s(Z, "done"))
            return new
        if e.kind == "stop":
            return self._stop_impact(Z, P, new, check_toe=True)
        if e.kind == "stop_free":
            return self._stop_impact(Z, P, new, check_toe=False)
        if e.kind == "liftoff":
            new[self.index["mode0"]] = 2
            new[self.index["stance0"]] = 0
            new[self.index["t_lo0"]] = self._s(Z, "clock")
            return new
        new[self.index["done"]] = 1
        if e.kind == "ground":
            new[self.index["fault"]] = FAULT_GROUND
        elif e.kind == "retouch":
            new[self.index["fault"]] = FAULT_RETOUCH
        return new

