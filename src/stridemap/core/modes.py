"""The vocabulary of the hybrid stride: leg modes, events and fault codes.

Each leg carries its own mode in the hybrid state:

* 0: flight before touchdown (held at its touchdown angle γ_i^td),
* 1: stance (its toe on the ground),
* 2: flight after lift-off (held at its lift-off angle γ_i^lo until the apex, Section 4.2; a
  cycling leg of a general stride waits in mode 2 until it is armed again, see
  :mod:`stridemap.core.sections`),

so the phase at any instant is looked up from the contact pattern in the gait table. An
event (:class:`EventSpec`) is the zero-crossing, positive → negative, of its indicator
(Section 2.5.5; the indicators are listed in :mod:`stridemap.core.hybrid`). A stride that leaves
the gait table ends with a fault code in the state ``fault`` (0: none), which
:func:`stridemap.core.stride.diagnose` turns into the specific error.

Example
-------
>>> EventSpec("touchdown", "touchdown", 0)
EventSpec(name='touchdown', kind='touchdown', leg=0)
>>> all_lifted([2, 2]), FAULT_RETOUCH + 1
(1.0, 102)
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

__all__ = ["EventSpec", "all_lifted", "FAULT_NONE", "FAULT_DESCENDING", "FAULT_TENSION", "FAULT_PITCH",
           "FAULT_GRAZE", "FAULT_GROUND", "FAULT_RETOUCH"]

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


def all_lifted(modes):
    """1 (true) where every leg is in mode 2 (flight after lift-off): ∧_i (mode_i = 2).

    ``modes`` are the legs' modes, symbolic (casadi SX) or numbers; the result is of their kind.
    """
    out = 1
    for md in modes:
        out = ca.logic_and(out, md == 2)
    return out
