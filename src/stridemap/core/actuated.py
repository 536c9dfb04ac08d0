"""The actuated hybrid system: hip torques from an :class:`~stridemap.core.actuation.Actuation`.

With an ``actuation`` the hybrid system of :mod:`stridemap.core.hybrid` gets, besides its own
states and events,

* per leg the actuation's flags (:attr:`Actuation.flags`, state ``f"{name}{i}"``), constant
  between events and changed only by transitions: the actuation's own events
  (:attr:`Actuation.event_kinds`, whose indicators it gives) and the engine's touchdown and
  lift-off (:meth:`Actuation.on_touchdown`, :meth:`Actuation.on_liftoff`, then
  :meth:`Actuation.settle`), so the field is smooth between events and A, B are exact;
* the hip torques of :meth:`Actuation.field` in place of the parameters' constant τ (the
  template's legs must each declare a hip torque: :func:`check_actuated`);
* the integrated quantities W_hip = ∫ Σ τ_i φ̇_i dt and W_damp = ∫ Σ b_i l̇_i² dt over each
  leg's stance (b_i: the damping parameter leg i declares, :func:`leg_damping`), then the
  actuation's own :attr:`Actuation.flows`; all frozen once the stride is done;
* the map inputs: the actuation's touchdown angles, then the ground height under each leg, then
  the actuation's other inputs (:attr:`Actuation.input_names` order), then its runtime constants
  (:attr:`Actuation.parameter_names`, not differentiated), then the model parameters.

The hip angle is φ_i = γ_i − θ and its rate φ̇_i = γ̇_i − θ̇ (θ = 0 for a template without
pitch, whose hip angle is the absolute leg angle).

:class:`Actuated` is a part of :class:`~stridemap.core.hybrid.HybridSystem` (a mixin, not for
use alone): it uses the host's state layout and leg kinematics. :class:`ActuatedState` is what
the actuation sees of a hybrid state.

Example
-------
>>> from stridemap import get_model
>>> from stridemap.core.actuation import StanceTorque
>>> from stridemap.core.hybrid import HybridSystem
>>> hs = HybridSystem(get_model("scout2"), actuation=StanceTorque(("back", "front")))
>>> hs.n_inputs, hs.state_names[-5:]
(6, ('W_hip', 'W_damp', 'clock', 'done', 'fault'))
>>> check_actuated(get_model("slip"), StanceTorque())
Traceback (most recent call last):
...
ValueError: model 'slip': leg 'leg' declares no hip torque; the stance torque needs one per leg
"""
from __future__ import annotations

import casadi as ca

from .actuation import DAMPER_LOSS, HIP_WORK, Actuation, missing_event_methods

__all__ = ["Actuated", "ActuatedState", "check_actuated", "leg_damping", "leg_torque", "ENGINE_EVENTS"]

#: Event kinds of the engine: an actuation's events must be called otherwise.
ENGINE_EVENTS = ("touchdown", "liftoff", "apex", "section", "ground", "retouch", "rearm", "turn", "pitch")


def _leg_name(model, i) -> str:
    return model.gait.legs[i] or "leg"


def leg_damping(model) -> tuple[str, ...]:
    """Per leg, the name of the damping parameter b_i its declaration names (the template's
    ``SpringLeg(damping=...)``).

    The generated metadata lists the distinct damping parameters in leg order
    (``TEMPLATE["damping"]``; ``TEMPLATE["leg_damping"]``, one per leg, where given): one name
    is every leg's, one per leg is each leg's own. Any other count is ambiguous and raises a
    ValueError.

    >>> from stridemap import get_model
    >>> leg_damping(get_model("scout2"))
    ('b', 'b')
    """
    per_leg = model.metadata.get("leg_damping")
    if per_leg is not None:
        return tuple(per_leg)
    names, nl = tuple(model.damping), model.nlegs
    if len(names) == 1:
        return names * nl
    if len(names) == nl:
        return names
    raise ValueError(f"model {model.name!r}: {len(names)} damping parameters {names} for {nl} legs; cannot tell "
                     f"which leg declares which (derive the template again to record each leg's damping)")


def leg_torque(model) -> tuple:
    """Per leg, the name of the hip-torque parameter τ_i its declaration names
    (``SpringLeg(torque=...)``), or None for a leg that declares none.

    Read from the generated metadata (``TEMPLATE["leg_torque"]``); a module derived before it was
    recorded falls back on the torque parameters (``generated.INPUTS``) in leg order, one per leg.

    >>> from stridemap import get_model
    >>> leg_torque(get_model("scout2")), leg_torque(get_model("slip"))
    (('tau_b', 'tau_f'), (None,))
    """
    per_leg = model.metadata.get("leg_torque")
    if per_leg is not None:
        return tuple(per_leg)
    torques = tuple(model.generated.INPUTS)
    return torques if len(torques) == model.nlegs else (None,) * model.nlegs


def check_actuated(model, actuation: Actuation) -> None:
    """Raise a ValueError, naming what is missing, unless ``actuation`` can drive ``model``: one
    leg per driven leg, a hip torque declared by every leg (``SpringLeg(torque=...)``, the
    generated ``INPUTS`` in leg order), an apex-to-apex stride and one damping parameter per leg."""
    if not isinstance(actuation, Actuation):
        raise ValueError(f"actuation must be a stridemap.core.actuation.Actuation, got {type(actuation).__name__}")
    m, who = model, actuation.name
    if actuation.nlegs != m.nlegs:
        raise ValueError(f"{who} drives {actuation.nlegs} leg(s); model {m.name!r} has {m.nlegs}")
    torques = tuple(m.generated.INPUTS)
    bare = [_leg_name(m, i) for i, t in enumerate(leg_torque(m)) if t is None]
    if bare and len(torques) in (0, m.nlegs):
        raise ValueError(f"model {m.name!r}: leg {bare[0]!r} declares no hip torque; {who} needs one per leg")
    if len(torques) != m.nlegs:
        raise ValueError(f"model {m.name!r} declares {len(torques)} hip torque(s) {torques} for {m.nlegs} legs "
                         f"({', '.join(_leg_name(m, i) for i in range(m.nlegs))}); {who} needs one per leg")
    if m.general:
        raise ValueError(f"model {m.name!r}: {who} needs the apex-to-apex stride (this template's stride is "
                         f"{m.gait.section.kind!r}, with legs that may touch down more than once)")
    leg_damping(m)
    if len(actuation.touchdown_inputs) != m.nlegs:
        raise ValueError(f"{who} names {len(actuation.touchdown_inputs)} touchdown input(s) for {m.nlegs} legs")
    missing = missing_event_methods(actuation)
    if missing:
        raise ValueError(f"{who} ({type(actuation).__name__}) declares events {tuple(actuation.event_kinds)} but "
                         f"does not define {' and '.join(m + '()' for m in missing)}: an actuation with events "
                         f"defines indicator() and on_event()")
    clash = [k for k in actuation.event_kinds if k in ENGINE_EVENTS]
    if clash:
        raise ValueError(f"{who}: event kind(s) {clash} are the engine's own; name them otherwise")


class ActuatedState:
    """What an actuation sees of the hybrid state Z with the parameters P (CasADi symbols).

    Attributes
    ----------
    legs: per leg (l, γ, l̇, γ̇) over the ground under it
    theta, theta_dot: the pitch and its rate (0 without pitch)
    hip_speed: per leg φ̇ = γ̇ − θ̇
    modes: per leg 0 (flight before touchdown), 1 (stance), 2 (flight after lift-off)
    done: 1 once the stride has ended
    Z, P: the hybrid state and parameters themselves
    flight_torques: None: massless legs have no flight dynamics, so no hip torque in flight
        (:class:`~stridemap.core.massiveactuated.MassiveActuatedState` gives the template's law there)
    """

    flight_torques = None

    def __init__(self, hs, Z, P):
        m = hs.model
        self._hs, self.Z, self.P = hs, Z, P
        q, qd, modes, toe, _, pv = hs._parts(Z, P)
        self.modes, self.done, self._pv = modes, hs._s(Z, "done"), pv
        if m.pitch_index is None:
            self.theta, self.theta_dot = 0.0, None
        else:
            self.theta, self.theta_dot = q[m.pitch_index], qd[m.pitch_index]
        self.legs = [m.leg(i, hs._on(q, P, i), qd, toe, pv) for i in range(m.nlegs)]
        td = self.theta_dot
        self.hip_speed = [lg[3] if td is None else lg[3] - td for lg in self.legs]

    def flag(self, name: str, leg: int):
        """The flag ``name`` of leg ``leg``."""
        return self.Z[self._hs.index[f"{name}{leg}"]]

    def input(self, k: int):
        """The actuation's input ``k`` (its index in :attr:`Actuation.input_names`)."""
        return self.P[self._hs.input_position[k]]

    def parameter(self, name: str):
        """The actuation's runtime constant ``name`` (:attr:`Actuation.parameter_names`)."""
        return self.P[self._hs.parameter_position[name]]

    def damping(self, leg: int):
        """The damping b_i [N s/m] of leg ``leg``."""
        return self._hs.model.param(self._pv, self._hs.leg_damping[leg])

    def param(self, name: str):
        """The model parameter ``name``."""
        return self._hs.model.param(self._pv, name)

    def updated(self, updates: dict) -> "ActuatedState":
        """The state with the flag ``updates`` ``{(name, leg): value}`` applied."""
        return ActuatedState(self._hs, self._hs._with_flags(self.Z, updates), self.P)


class Actuated:
    """The hybrid system driven by an actuation (part of :class:`~stridemap.core.hybrid.HybridSystem`;
    see the module docstring)."""

    def _check_actuation(self, actuation):
        check_actuated(self.model, actuation)
        if self.passive:
            raise ValueError("an actuated hybrid system cannot be passive")

    def _actuated_layout(self, actuation):
        """(per leg its flag states, the system states of the integrated quantities) the actuation adds."""
        nl = self.model.nlegs
        per_leg = [[f"{n}{i}" for n in actuation.flags] for i in range(nl)]
        system = [HIP_WORK, DAMPER_LOSS]
        for f in actuation.flows:
            system += [f"{f.state}{i}" for i in range(nl)] if f.per_leg else [f.state]
        return per_leg, system

    def _actuated_inputs(self, actuation):
        """Per actuation input, its index in P: touchdown angles first, the ground heights, then the rest."""
        nl = self.model.nlegs
        td = list(actuation.touchdown_inputs)
        pos, k = {}, len(td) + nl
        for j, i in enumerate(td):
            pos[i] = j
        for i in range(len(actuation.input_names)):
            if i not in pos:
                pos[i], k = k, k + 1
        return tuple(pos[i] for i in range(len(actuation.input_names)))

    def _actuated_parameters(self, actuation):
        """Per runtime constant of the actuation (:attr:`Actuation.parameter_names`), its index in P:
        after the map inputs (touchdown angles, ground heights, the actuation's other inputs)."""
        k = len(actuation.input_names) + self.model.nlegs
        return {n: k + j for j, n in enumerate(actuation.parameter_names)}

    def actuated_state(self, Z, P) -> ActuatedState:
        """The :class:`ActuatedState` of (Z, P)."""
        return ActuatedState(self, Z, P)

    def _with_flags(self, Z, updates: dict):
        new = ca.SX(Z)
        for (name, leg), value in updates.items():
            new[self.index[f"{name}{leg}"]] = value
        return new

    def _driven_parameters(self, Z, P, pv):
        """The actuation's field at (Z, P) (``terms``: the :class:`ActuatedState` and the
        :class:`~stridemap.core.actuation.ActuationField`), and the parameter vector ``pv`` with
        the hip torques of the field in place of the parameters' constant τ."""
        s = self.actuated_state(Z, P)
        fld = self.controller.field(s)
        if len(fld.torques) != self.model.nlegs:
            raise ValueError(f"{self.controller.name} gave {len(fld.torques)} hip torque(s) for "
                             f"{self.model.nlegs} legs")
        p_only, _ = self.model.split_param_vector(pv)
        by_name = dict(zip(leg_torque(self.model), fld.torques))     # each leg's torque to its parameter
        return (s, fld), ca.vertcat(p_only, *(by_name[n] for n in self.model.generated.INPUTS))

    def _energy_flows(self, ode, Z, pv, contact, live, terms):
        """Set in ``ode`` the rates of the hip work, the damper loss and the actuation's flows
        (frozen once ``done``: ``live`` = 0)."""
        s, fld = terms
        nl = self.model.nlegs
        hip = sum(ca.if_else(contact[i], fld.torques[i] * s.hip_speed[i], 0) for i in range(nl))
        damp = sum(ca.if_else(contact[i], self.model.param(pv, self.leg_damping[i]) * s.legs[i][2] ** 2, 0)
                   for i in range(nl))
        ode[self.index[HIP_WORK]] = live * hip
        ode[self.index[DAMPER_LOSS]] = live * damp
        for f in self.controller.flows:
            rate = fld.rates[f.state]
            if f.per_leg:
                for i in range(nl):
                    ode[self.index[f"{f.state}{i}"]] = live * rate[i]
            else:
                ode[self.index[f.state]] = live * rate

    def _actuation_indicator(self, e, Z, P, terms):
        """The indicator of the actuation's event ``e`` (+1 where it is not armed)."""
        s, fld = terms
        return self.controller.indicator(e.kind, e.leg, s, fld)

    def _actuation_event(self, e, Z, P):
        """The state right after the actuation's event ``e``."""
        return self._with_flags(Z, self.controller.on_event(e.kind, e.leg, self.actuated_state(Z, P)))

    def _actuation_touchdown(self, new, P, i):
        return self._with_flags(new, self.controller.on_touchdown(i, self.actuated_state(new, P)))

    def _actuation_liftoff(self, new, P, i):
        return self._with_flags(new, self.controller.on_liftoff(i, self.actuated_state(new, P)))

    def _settle(self, Z, P):
        """Z with the flags the actuation makes consistent with it (after a touchdown or a lift-off)."""
        return self._with_flags(Z, self.controller.settle(self.actuated_state(Z, P)))

