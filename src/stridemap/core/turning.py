"""Turning points of the interpreted path: the events that arm the indicators starting at zero.

The interpreted ``erk`` integrator sees a crossing only as a sign change at its step ends, so an
indicator that starts at zero right after an event (lift-off after touchdown: l = l0; re-touch
after lift-off) would be missed or found at once. With ``turning_points`` each leg has a
direction flag (``rising``) and a turning-point event, the zero-crossing of

* in flight:  ±ẏ_hip,i   (the hip's highest / lowest point; + while rising)
* in stance:  −l̇_i       (the leg's maximum compression, while compressing)

The lift-off indicator is armed only after the maximum compression, so it never starts at zero;
at a hip's lowest point an indicator below zero means the step went across a touchdown height
and back: a re-touch fault for a lifted-off leg (``FAULT_RETOUCH + i``), and for a leg before
its touchdown a refusal (``FAULT_GRAZE``: its time cannot be located). The compiled DOP853
driver finds such crossings itself (cubic Hermite checks, a step cap after each event) and runs
without these events.

:class:`TurningPoints` is a part of :class:`~stridemap.core.hybrid.HybridSystem` (a mixin, not
for use alone): it uses the host's state layout, leg kinematics and transitions.

Example
-------
>>> from stridemap import get_model
>>> from stridemap.core.hybrid import HybridSystem
>>> hs = HybridSystem(get_model("slip"), turning_points=True)
>>> [e.name for e in hs.events if e.kind == "turn"], "rising0" in hs.index
(['turn'], True)
"""
from __future__ import annotations

import casadi as ca

from .modes import FAULT_GRAZE, FAULT_RETOUCH

__all__ = ["SIMULTANEOUS_TOL", "TurningPoints"]

#: Indicator value [m] at or below which a lift-off indicator counts as zero at a maximum
#: compression (a stance whose compression is below the resolution of l).
SIMULTANEOUS_TOL = 1e-12


class TurningPoints:
    """The turning-point events of leg i (part of :class:`~stridemap.core.hybrid.HybridSystem`;
    see the module docstring)."""

    def _turn_indicator(self, Z, P, i, q, qd, toe, pv, modes, done, one):
        """The turning-point indicator of leg i (``+1`` once the stride is done): a hip's highest /
        lowest point in flight, the leg's maximum compression in stance (the sign changes of
        ẏ_hip and of l̇)."""
        vy = self._hip_vy[i](q, qd, pv)
        up = self._s(Z, f"rising{i}") == 1
        l_dot = self.model.leg(i, self._on(q, P, i), qd, toe, pv)[2]
        flight = ca.if_else(up, vy, -vy)
        stance = ca.if_else(up, -l_dot, one)
        return ca.if_else(done == 0, ca.if_else(modes[i] == 1, stance, flight), one)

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
