"""Simultaneous events: the events of other legs that coincide with the one located.

One event is located per event search, and an indicator whose zero is within rounding of the
transition is not detected again once the integration restarts from it (both legs touching down
together when pronking, a lift-off at the other leg's touchdown). So each transition also
applies the events of other legs whose *falling* indicator g_j (ġ_j < 0) has its zero within
``coincident_time`` of now, each at its own instant: the state is carried along the field f to
the zero of g_j (first order), then event j's transition is applied,

    δ_j = −g_j(z) / ġ_j(z),   z ← z + f(z) δ_j,   z ← Δ_j(z),

whose derivative ∂δ_j/∂z = −∇g_j/ġ_j is exactly event j's own event-time (saltation) term, so
that A and B stay exact where events coincide (the pronk, θ̇ = 0).

:class:`CoincidingEvents` is a part of :class:`~stridemap.core.hybrid.HybridSystem` (a mixin,
not for use alone): it uses the host's field ``_rhs``, the indicator Functions ``_td_dot``,
``_lo_dot``, ``_turn_dot``, ``_apex_dot`` (value and rate ġ = ∇g·f, built in ``_build``) and its
transitions.

Example
-------
>>> from stridemap import get_model
>>> from stridemap.core.hybrid import HybridSystem
>>> hs = HybridSystem(get_model("scout2"))
>>> hs.coincident_time == COINCIDENT_TIME, isinstance(hs, CoincidingEvents)
(True, True)
"""
from __future__ import annotations

import casadi as ca

from .modes import all_lifted

__all__ = ["COINCIDENT_TIME", "CoincidingEvents"]

#: Time [s] within which another event counts as coinciding with the one located and is applied
#: in the same transition (casadi does not detect a crossing that starts within rounding of
#: zero after a restart; the first-order shift to it changes the state by O(δ²) only).
COINCIDENT_TIME = 1e-10


class CoincidingEvents:
    """The transitions' treatment of coinciding events (part of
    :class:`~stridemap.core.hybrid.HybridSystem`; see the module docstring)."""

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
            armed = self._end_contact(modes) if self.general else all_lifted(modes)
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
