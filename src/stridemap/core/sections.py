"""General sections: strides from a section other than the flight apex, legs that cycle back to swing.

A general stride (``Model.general``: a section other than the flight apex, legs that cycle back
to swing, a relabelling) starts in the contact state of its section (``Gait.section``: the
section leg in stance with its toe placed, the other legs in swing) and ends at a *section*
event, which replaces the apex:

* vertical orientation of the end leg:   x_toe,e − x_hip,e   (with the end leg alone in stance)
* apex of the end leg's single stance:   ẏ                   (with the end leg alone in stance)
* flight apex after the step of leg n:   ẏ                   (no leg in stance, leg n lifted off)

where the end leg is the section leg mapped back through the relabelling (a biped ends at the
other leg's vertical and swaps). At a flight apex that names the leg n stepping next
(``Section.next_leg``: a runner's stride is one step) leg n starts in swing at its touchdown
angle and every other leg starts *waiting* (mode 2, lifted off before the section, t_lo = −1);
the stride ends at the first apex with leg n lifted off (mode 2), so the start apex, where ẏ is
zero too, does not end it. With ``cycle`` a leg returns to swing after its lift-off: it
waits (mode 2) until it is *armed* (mode 0, held at its touchdown angle) — in the transition if
its hip is more than ``ARM_HEIGHT`` above its touchdown height and no other leg is waiting to
touch down, else at its re-arm event

* re-arm of leg i (mode 2, no other leg in mode 0, no other leg j waiting with t_lo,j < t_lo,i):
  −(y_hip,i − l0 cos γ_i^td)

(a swing leg that starts the stride below its touchdown height waits with t_lo = −1, so the
stance leg lifting off cannot overtake it: the legs alternate, as in running)
so a leg may touch down and lift off any number of times between sections (counted in
``n_td``, ``n_lo``). The apex lift-off checks (descending, re-touch) do not apply.

:class:`GeneralSections` is a part of :class:`~stridemap.core.hybrid.HybridSystem` (a mixin,
not for use alone): it uses the host's state layout, leg kinematics and ``section``.

Example
-------
>>> from stridemap import get_model
>>> from stridemap.core.hybrid import HybridSystem
>>> hs = HybridSystem(get_model("slip"))   # an apex-to-apex stride: no section event, no cycling
>>> hs.general, hs.cycle, isinstance(hs, GeneralSections)
(False, False, True)
"""
from __future__ import annotations

import casadi as ca

__all__ = ["ARM_HEIGHT", "GeneralSections"]

#: Height [m] above its touchdown height at which a waiting cycling leg is armed in a transition
#: (a leg exactly at it, e.g. the other leg's touchdown height in a flight, is left to its
#: "rearm" event, so that rounding never arms a leg that is descending through its touchdown).
ARM_HEIGHT = 1e-9


class GeneralSections:
    """The section and cycling legs of a general stride (part of
    :class:`~stridemap.core.hybrid.HybridSystem`; see the module docstring)."""

    def _end_contact(self, modes):
        """The contact state at the end of a general stride: the end leg alone in stance (no leg in
        stance at a flight apex, and the leg that stepped, ``next_leg``, lifted off)."""
        out = 1
        for j, md in enumerate(modes):
            out = ca.logic_and(out, (md == 1) if j == self.section.end_leg else (md != 1))
            if j == self.section.next_leg:
                out = ca.logic_and(out, md == 2)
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

    def _section_start(self, z, pv, u, x):
        """The contact state at the section: the section's stance leg in stance (mode 1, its toe
        where the section puts it, its lift-off armed: it is compressed), every other leg in swing
        at its touchdown angle — armed (mode 0) if its hip is above its touchdown height, else, for
        a cycling leg, waiting (mode 2) to be armed when it rises above it. At a flight apex with a
        ``next_leg`` that leg is armed and the others wait (they lifted off before the section)."""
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
            if self.section.next_leg is not None:
                z[self.index[f"mode{i}"]] = 2 if self.section.waiting(i) else 0
                if self.turning_points:
                    z[self.index[f"rising{i}"]] = ca.if_else(self._hip_vy[i](q, qd, pv) > 0, 1, 0)
                continue
            g = m.touchdown_indicator(i, self._on(q, P, i), pv, P[self.td_index[i]])
            z[self.index[f"mode{i}"]] = ca.if_else(g > 0, 0, 2) if self.cycle else 0
            if self.turning_points:
                z[self.index[f"rising{i}"]] = ca.if_else(self._hip_vy[i](q, qd, pv) > 0, 1, 0)
        return z
