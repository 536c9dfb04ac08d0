"""The controlled-robot mode of the hybrid system: hip torques from a :class:`~stridemap.core.actuation.HipActuation`.

With a ``controller`` (e.g. the bounding controller of :mod:`stridemap.robot.controller`) each
leg's stance is a *sweep* — the commanded torque −T through the drive — until its sweep limit,
then a *coast* (no torque). The drive's regime (current mode / voltage-limited, driving /
back-driven) is a discrete state of each leg, switched by zero-crossing events:

* sweep limit of leg i (sweeping):       h_i = φ_i − γ_sweep,i
* regime of leg i (sweeping):            ±g_i (the drive's regime indicator)
* power flow of leg i (sweeping):        ±(the drive's power-flow indicator)

so the right-hand side is smooth between events and A, B are exact. The state carries per leg
the flags ``sweep``, ``vlim``, ``drv`` (constant between events) and the energy flows
W_hip = ∫ Σ τ_i φ̇_i dt, W_damp = ∫ Σ b l̇_i² dt, W_el = ∫ V_b i_b dt and the time each leg
spends sweeping and voltage-limited; the map inputs are each leg's touchdown angle, ground
height, sweep torque and sweep limit.

:class:`RobotMode` is a part of :class:`~stridemap.core.hybrid.HybridSystem` (a mixin, not for
use alone): it uses the host's state layout and leg kinematics; :func:`check_controllable` says
whether a model can be driven.

Example
-------
>>> from stridemap import get_model
>>> from stridemap.core.hybrid import HybridSystem
>>> hs = HybridSystem(get_model("scout2"))
>>> hs.controller is None, isinstance(hs, RobotMode)
(True, True)
"""
from __future__ import annotations

import casadi as ca

from .actuation import HipActuation

__all__ = ["RobotMode", "check_controllable"]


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


class RobotMode:
    """The hybrid system driven by a controller (part of :class:`~stridemap.core.hybrid.HybridSystem`;
    see the module docstring)."""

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

    def robot_terms(self, Z, P):
        """The controlled robot's terms at the hybrid state Z and parameters P (symbolic).

        Returns
        -------
        tuple
            ``(legs, speed, sweep, drive, h_sweep)``: per leg its kinematics (l, γ, l̇, γ̇), the
            hip speed φ̇ = γ̇ − θ̇ and the sweep flag; the drive (flag form, see
            :meth:`~stridemap.core.actuation.HipActuation.drive_flags`) of the controller flags
            in Z and its inputs in P; per leg the sweep-limit indicator.
        """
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

    def _driven_parameters(self, Z, P, pv):
        """:meth:`robot_terms` at (Z, P), and the parameter vector ``pv`` with the hip torques the
        drive delivers in place of the parameters' constant τ."""
        terms = self.robot_terms(Z, P)
        dr = terms[3]
        p_only, _ = self.model.split_param_vector(pv)
        return terms, ca.vertcat(p_only, *[dr.legs[i].torque for i in range(self.model.nlegs)])

    def _energy_flows(self, ode, Z, pv, contact, live, terms):
        """Set in ``ode`` the rates of the energy flows (hip work, damper loss, battery energy) and
        of each leg's sweeping and voltage-limited times (frozen once ``done``: ``live`` = 0)."""
        legs, speed, sweep, dr, h_sweep = terms
        nl = self.model.nlegs
        b = self.model.param(pv, "b")
        hip = sum(ca.if_else(contact[i], dr.legs[i].mechanical_power, 0) for i in range(nl))
        damp = sum(ca.if_else(contact[i], b * legs[i][2] ** 2, 0) for i in range(nl))
        ode[self.index["W_hip"]] = live * hip
        ode[self.index["W_damp"]] = live * damp
        ode[self.index["W_el"]] = live * dr.battery_power
        for i in range(nl):
            ode[self.index[f"t_sweep{i}"]] = live * sweep[i]
            ode[self.index[f"t_vlim{i}"]] = live * self._s(Z, f"vlim{i}")

    def _robot_indicator(self, e, Z, modes, done, one, terms):
        """The indicator of a controller event ``e`` (sweep limit, regime, power flow; +1 where
        it is not armed)."""
        legs, speed, sweep, dr, h_sweep = terms
        i = e.leg
        if e.kind == "sweep":  # the sweep limit: h = φ − γ_sweep falls through zero
            on = ca.logic_and(ca.logic_and(modes[i] == 1, sweep[i] == 1), done == 0)
            return ca.if_else(on, h_sweep[i], one)
        if e.kind == "regime":  # current mode ↔ voltage-limited: ±g falls through zero
            g = dr.legs[i].regime_indicator
            vl = self._s(Z, f"vlim{i}")
            return ca.if_else(ca.logic_and(sweep[i] == 1, done == 0), ca.if_else(vl == 1, -g, g), one)
        # flow: driving ↔ back-driven: ±(power-flow indicator) falls through zero
        g = dr.legs[i].power_flow_indicator
        dv = self._s(Z, f"drv{i}")
        return ca.if_else(ca.logic_and(sweep[i] == 1, done == 0), ca.if_else(dv == 1, g, -g), one)
