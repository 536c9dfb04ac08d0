"""An :class:`~stridemap.core.actuation.Actuation` on legs with mass: what it sees and what it drives.

A template with massive legs (:mod:`stridemap.core.massive`) has its own hip laws: a flight
servo toward the setpoints and a stance law. ``ReturnMap(model, params, actuation=...)`` of such
a template hands the hips in stance to the actuation:

* **inputs**: the map's inputs are the actuation's (:attr:`Actuation.input_names`, in its
  order: B has one column for each, exact). The actuation's touchdown input of leg i
  (:attr:`Actuation.touchdown_inputs`) is the setpoint of that leg's flight servo (the template's
  setpoint that its flight law reads, :meth:`MassiveSystem.setpoint_index
  <stridemap.core.massive.MassiveSystem.setpoint_index>`): the massive leg swings toward it, and
  the angle at touchdown is a result (``stride.touchdown``), not the input itself.
* **hip torques**: on the ground (stance, and a toe sliding after its lift-off) the hip torque of
  leg i is the actuation's τ_i (:meth:`Actuation.field`) in place of the template's stance law
  (for the replica its constant parameters ``tau_b``, ``tau_f``, which no longer matter).
  In the air (modes 0, 2 and 3) the hip follows the template's flight law: the servo
  τ_fl,i = kp (γ_ref − γ) − kd γ̇ of the replica toward the setpoint, and where the template swings in
  flight a leg after its stop holding its angle at the stop while another leg is on the ground
  (:meth:`MassiveSystem.flight_law_torques <stridemap.core.massive.MassiveSystem.flight_law_torques>`).
  The actuation sees that law as :attr:`MassiveActuatedState.flight_torques` (the command), and
  may deliver it itself: an :class:`~stridemap.core.actuation.ActuationField` with
  ``flight_torques`` gives the hip torques in the air (the bounding controller's drive delivers
  the servo's command, as the robot's motors do: :mod:`stridemap.robot.controller`); without them
  (``flight_torques=None``, e.g. :class:`~stridemap.core.actuation.StanceTorque`) the template's
  law acts on the hip directly, as without an actuation. Such an actuation's
  :meth:`~stridemap.core.actuation.Actuation.settle` is also applied at the start apex
  (:attr:`MassiveSystem.start_settle <stridemap.core.massive.MassiveSystem.start_settle>`): the
  drives of the legs in flight are on from the start.
* **energy**: the hip work W_hip = ∫ Σ τ_i φ̇_i dt (φ_i the hip coordinate of leg i, τ_i the torque
  the hip receives, on the ground and in the air) and the
  damper loss are integrated as for the template, so E_end − E_start = W_hip − W_damp − ΔE_td −
  ΔE_stop holds with the actuation's torques.

What the actuation sees (:class:`MassiveActuatedState`, the interface of
:class:`~stridemap.core.actuated.ActuatedState`): per leg (l, γ, l̇, γ̇) — the leg length hip to
toe, the absolute leg angle from the vertical (the template's ``leg_angle``) and their rates —,
the pitch θ and θ̇ (0 and None without pitch), per leg the hip speed φ̇ (the rate of the leg's
hip coordinate, the power τ φ̇), and per leg its mode in the actuation's terms
(:data:`ACTUATION_MODE`): 0 flight before touchdown (the massive mode 0), 1 on the ground
(stance, 1, and sliding, 4), 2 in the air after the lift-off (free flight, 2, and locked after the
stop, 3).

* **discrete regimes, flows, runtime constants** as for massless legs (:mod:`stridemap.core.actuation`):
  the actuation's flags are states ``f"{name}{i}"``, its events ``f"{kind}_{leg}"`` (its
  indicators), its flows states after the hip work and the damper loss (outputs of the stride,
  ``stride.flows``), its runtime constants entries of u after its inputs (no columns of B). Its
  :meth:`~stridemap.core.actuation.Actuation.on_touchdown` follows each touchdown (a double
  touchdown: each leg's), its :meth:`~stridemap.core.actuation.Actuation.on_liftoff` each toe
  leaving the ground (the lift-off to free flight, the stop from stance or sliding, the sliding
  toe's lift-off), then its :meth:`~stridemap.core.actuation.Actuation.settle`.

A template without one flight setpoint per leg, or with another number of legs than the
actuation's, is refused by name (:func:`check_massive_actuated`).

Example
-------
>>> import numpy as np
>>> from stridemap import ReturnMap
>>> from stridemap.core.actuation import StanceTorque
>>> P = ReturnMap("scout2_replica", actuation=StanceTorque(("back", "front")), compiled=False)
>>> P.input_names
('back_touchdown_angle', 'front_touchdown_angle', 'back_torque', 'front_torque')
>>> x, u = P.model.example
>>> s = P.evaluate(x, [*u, -12.0, -12.0])
>>> s.B.shape
(8, 4)
>>> bool(abs(s.energy_residual) < 1e-9 * s.energy_start)
True
"""
from __future__ import annotations

from functools import cached_property

import casadi as ca

from .actuation import Actuation, missing_event_methods

__all__ = ["MassiveActuatedState", "check_massive_actuated", "ACTUATION_MODE", "MASSIVE_EVENTS"]

#: the event kinds of the massive-leg engine: an actuation's events must be called otherwise
MASSIVE_EVENTS = ("touchdown", "stop", "stop_free", "liftoff", "slip", "slide_liftoff", "apex", "ground", "retouch")

#: the massive leg's mode (:data:`~stridemap.core.massive.MODE_NAMES`) → the actuation's mode
#: (0 flight before touchdown, 1 on the ground, 2 in the air after the lift-off)
ACTUATION_MODE = {0: 0, 1: 1, 2: 2, 3: 2, 4: 1}


def check_massive_actuated(model, actuation) -> None:
    """Raise a ValueError, naming what is missing, unless ``actuation`` can drive the massive-leg
    ``model`` (a :class:`~stridemap.core.massive.MassiveModel`): one leg per driven leg, one touchdown
    input per leg, one flight setpoint per leg (the actuation's touchdown inputs take their place),
    and an actuation without flags, events, flows or runtime constants.

    >>> from stridemap import get_model
    >>> from stridemap.core.actuation import StanceTorque
    >>> check_massive_actuated(get_model("massive_hopper").massive_model, StanceTorque(("back", "front")))
    Traceback (most recent call last):
    ...
    ValueError: the stance torque drives 2 leg(s); model 'massive_hopper' has 1
    """
    if not isinstance(actuation, Actuation):
        raise ValueError(f"actuation must be a stridemap.core.actuation.Actuation, got {type(actuation).__name__}")
    who, name = actuation.name, model.name
    if actuation.nlegs != model.nlegs:
        raise ValueError(f"{who} drives {actuation.nlegs} leg(s); model {name!r} has {model.nlegs}")
    if len(actuation.touchdown_inputs) != model.nlegs:
        raise ValueError(f"{who} names {len(actuation.touchdown_inputs)} touchdown input(s) for {model.nlegs} legs")
    if len(model.input_names) != model.nlegs:
        raise ValueError(f"model {name!r} has {len(model.input_names)} flight setpoint(s) "
                         f"{tuple(model.input_names)} for {model.nlegs} leg(s); {who} needs one per leg "
                         f"(its touchdown inputs become them)")
    missing = missing_event_methods(actuation)
    if missing:
        raise ValueError(f"{who} ({type(actuation).__name__}) declares events {tuple(actuation.event_kinds)} but "
                         f"does not define {' and '.join(m + '()' for m in missing)}")
    clash = [k for k in actuation.event_kinds if k in MASSIVE_EVENTS]
    if clash:
        raise ValueError(f"{who}: event kind(s) {clash} are the massive-leg engine's own; name them otherwise")


class MassiveActuatedState:
    """What an actuation sees of the hybrid state Z of a massive-leg stride, with P = (u, pv)
    (CasADi symbols; the interface of :class:`~stridemap.core.actuated.ActuatedState`).

    Attributes
    ----------
    legs: per leg (l, γ, l̇, γ̇): its length hip to toe, its absolute angle from the vertical, their rates
    theta, theta_dot: the pitch and its rate (0 and None without pitch)
    hip_speed: per leg φ̇, the rate of its hip coordinate (the hip torque's power is τ φ̇)
    modes: per leg :data:`ACTUATION_MODE` of its mode: 0 flight before touchdown, 1 on the ground,
        2 in the air after the lift-off
    flight_torques: per leg the template's flight-law torque at the state (the servo's command in
        the air; :meth:`MassiveSystem.flight_law_torques
        <stridemap.core.massive.MassiveSystem.flight_law_torques>`), built when first read
    done: 1 once the stride has ended
    Z, P: the hybrid state and parameters themselves
    """

    def __init__(self, hs, Z, P):
        m = hs.model
        nq, nu = m.nq, hs.n_inputs
        q, qd = Z[0:nq], Z[nq:2 * nq]
        self._hs, self.Z, self.P, self._pv = hs, Z, P, P[nu:]   # (u: inputs, then runtime constants)
        self.done = Z[hs.index["done"]]
        k = m.pitch_index
        self.theta, self.theta_dot = (0.0, None) if k is None else (q[k], qd[k])
        self.legs, self.hip_speed, self.modes = [], [], []
        for i in range(m.nlegs):
            g, gd = m.leg_angle(i, q, qd, self._pv)
            li = m.length_index[i]
            self.legs.append((q[li], g, qd[li], gd))
            self.hip_speed.append(qd[m.angle_index[i]])
            mode = Z[hs.index[f"mode{i}"]]
            self.modes.append(ca.if_else(mode == 0, 0, ca.if_else(ca.logic_or(mode == 1, mode == 4), 1, 2)))

    @cached_property
    def flight_torques(self) -> list:
        """Per leg the template's flight-law torque τ_fl,i at the state [N m] (see the class docstring)."""
        return self._hs.flight_law_torques(self.Z, self.P)

    def flag(self, name: str, leg: int):
        """The flag ``name`` of leg ``leg``."""
        return self.Z[self._hs.index[f"{name}{leg}"]]

    def input(self, k: int):
        """The actuation's input ``k`` (its index in :attr:`Actuation.input_names`)."""
        return self.P[k]

    def parameter(self, name: str):
        """The actuation's runtime constant ``name`` (:attr:`Actuation.parameter_names`; in u after its inputs)."""
        return self.P[self._hs.parameter_position[name]]

    def damping(self, leg: int):
        """The damping b_i [N s/m] of leg ``leg``."""
        m = self._hs.model
        return m.param(self._pv, m.legs[leg]["damping"])

    def param(self, name: str):
        """The model parameter ``name``."""
        return self._hs.model.param(self._pv, name)

    def updated(self, updates: dict) -> "MassiveActuatedState":
        """The state with the flag ``updates`` ``{(name, leg): value}`` applied."""
        return MassiveActuatedState(self._hs, self._hs.with_flags(self.Z, updates), self.P)
