"""Gaits as data: the legs, the phase of every contact pattern and the event table.

A gait is not a chain of if-statements: the return map tracks each leg's contact
state independently (``flight → stance → flight``) and looks the active phase
up in :attr:`Gait.phases`. Whatever order of events the dynamics produce is
recorded; :attr:`Gait.sequences` only *names* the known orders (Fig. 2.4 and
the mid-stride-flight bound).

Example
-------
>>> from stridemap.core.gait import SCOUT2_BOUND
>>> SCOUT2_BOUND.phase_of((1, 0))
'back_stance'
>>> SCOUT2_BOUND.classify(("back_touchdown", "front_touchdown", "back_liftoff",
...                        "front_liftoff", "apex"))
'double_stance'
"""
from __future__ import annotations

import importlib
from dataclasses import dataclass
from types import MappingProxyType
from typing import Mapping

from ..util.sequence import sequence_problem

__all__ = ["Gait", "Section", "SLIP_HOP", "SCOUT2_BOUND", "APEX", "gait_of"]

APEX = "apex"


@dataclass(frozen=True)
class Section:
    """The Poincaré section of a gait, as the runtime reads it from the metadata.

    kind: ``"apex"`` (flight apex ẏ = 0, every leg lifted off: the default), ``"vertical"``
        (x_toe − x_hip of the single stance leg falls through zero) or ``"stance_apex"`` (ẏ falls
        through zero with the section leg alone in stance).
    leg: the stance leg at the start of a stride (index; None at an apex).
    end_leg: the leg whose section event ends the stride (``leg`` mapped back through the
        gait's relabelling).
    event: the name of the event that ends the stride (``apex``, ``right_vertical``).
    next_leg: at an apex, the leg that steps next (index), or None (every leg steps: the
        apex-to-apex stride). The other legs lifted off before the section: they start waiting
        (mode 2) and the stride ends at the first apex after ``next_leg`` has lifted off.
    end_next_leg: the leg that steps next at the end of the stride (``next_leg`` mapped back
        through the relabelling: the other leg of a biped).

    Example
    -------
    >>> Section().kind, Section().event
    ('apex', 'apex')
    >>> Section("apex", next_leg=1, end_next_leg=0).start_pattern(2)
    (0, 0)
    """

    kind: str = "apex"
    leg: int | None = None
    end_leg: int | None = None
    event: str = APEX
    next_leg: int | None = None
    end_next_leg: int | None = None

    def __post_init__(self):
        if self.kind not in ("apex", "vertical", "stance_apex"):
            raise ValueError(f"section kind must be 'apex', 'vertical' or 'stance_apex', got {self.kind!r}")
        if (self.kind != "apex") != (self.leg is not None and self.end_leg is not None):
            raise ValueError(f"a {self.kind!r} section needs its stance leg and end leg (and an apex has none)")
        if (self.next_leg is None) != (self.end_next_leg is None) or (self.kind != "apex" and self.next_leg is not None):
            raise ValueError("only an apex section names the leg that steps next, with the one that steps next at "
                             "its end (next_leg, end_next_leg)")

    def start_pattern(self, nlegs: int) -> tuple[int, ...]:
        """Contact pattern at the start of a stride (1: stance)."""
        return tuple(int(i == self.leg) for i in range(nlegs))

    def end_pattern(self, nlegs: int) -> tuple[int, ...]:
        """Contact pattern at the end of a stride, before the relabelling."""
        return tuple(int(i == self.end_leg) for i in range(nlegs))

    def waiting(self, leg: int) -> bool:
        """Leg ``leg`` starts the stride lifted off, waiting (an apex with a ``next_leg`` other than it)."""
        return self.next_leg is not None and leg != self.next_leg


@dataclass(frozen=True)
class Gait:
    """Legs, phases and event table of a gait.

    Attributes
    ----------
    name: gait name.
    legs: leg names in model order (``("",)`` for a single unnamed leg).
    phases: contact pattern (one 0/1 flag per leg) → phase name (Section 2.2).
    sequences: label → ordered event names of the known section-to-section strides.
    section: the Poincaré section (:class:`Section`; default the flight apex).
    cycle: after lift-off a leg returns to swing at its touchdown angle (may touch down again).
    relabel: leg permutation applied at the end of a stride (leg i becomes leg relabel[i]),
        or None.
    """

    name: str
    legs: tuple[str, ...]
    phases: Mapping[tuple[int, ...], str]
    sequences: Mapping[str, tuple[str, ...]]
    section: Section = Section()
    cycle: bool = False
    relabel: tuple[int, ...] | None = None

    def __post_init__(self):
        object.__setattr__(self, "phases", MappingProxyType(dict(self.phases)))
        object.__setattr__(self, "sequences", MappingProxyType(dict(self.sequences)))
        n = len(self.legs)
        for pattern in self.phases:
            if len(pattern) != n or any(c not in (0, 1) for c in pattern):
                raise ValueError(f"contact pattern {pattern} does not match legs {self.legs}")
        if len(self.phases) != 2 ** n:
            raise ValueError(f"gait {self.name!r} must name a phase for all {2 ** n} contact patterns")
        if self.relabel is not None and sorted(self.relabel) != list(range(n)):
            raise ValueError(f"relabel {self.relabel} must be a permutation of the legs 0..{n - 1}")
        for label, seq in self.sequences.items():   # the rule the derive vocabulary checks too
            problem = sequence_problem(label, seq, self.legs, section_event=self.section.event,
                                       start=self.section.start_pattern(n), end=self.section.end_pattern(n),
                                       cycle=self.cycle, complete=not self.general, next_leg=self.section.next_leg)
            if problem:
                raise ValueError(problem)

    @property
    def general(self) -> bool:
        """More than the apex-to-apex stride with one touchdown and lift-off per leg."""
        return self.section.kind != "apex" or self.cycle or self.relabel is not None

    def event_name(self, leg: int, kind: str) -> str:
        """``back_touchdown`` etc.; ``touchdown`` for an unnamed single leg."""
        prefix = self.legs[leg]
        return f"{prefix}_{kind}" if prefix else kind

    def event_names(self) -> tuple[str, ...]:
        """All events of one stride: each leg's touchdown and lift-off, then apex."""
        out = []
        for i in range(len(self.legs)):
            out += [self.event_name(i, "touchdown"), self.event_name(i, "liftoff")]
        return tuple(out) + (self.section.event,)

    def phase_of(self, contact: tuple[int, ...]) -> str:
        try:
            return self.phases[tuple(int(c) for c in contact)]
        except KeyError:
            raise ValueError(f"no phase for contact pattern {contact}; valid: {list(self.phases)}") from None

    def classify(self, sequence) -> str | None:
        """Label of a realised event sequence, or ``None`` if it is not a named one."""
        seq = tuple(sequence)
        for label, known in self.sequences.items():
            if known == seq:
                return label
        return None

    def phase_sequence(self, sequence) -> tuple[str, ...]:
        """The phases visited by an event sequence, starting at the section (in flight at an apex)."""
        contact = list(self.section.start_pattern(len(self.legs)))
        phases = [self.phase_of(contact)]
        for ev in sequence:
            if ev == self.section.event:
                break
            for i in range(len(self.legs)):
                if ev == self.event_name(i, "touchdown"):
                    contact[i] = 1
                elif ev == self.event_name(i, "liftoff"):
                    contact[i] = 0
            phases.append(self.phase_of(contact))
        return tuple(phases)


def gait_of(meta: dict) -> Gait:
    """The gait of a template's metadata (``TEMPLATE`` of a generated module)."""
    legs = tuple(meta["legs"])
    sec = meta.get("section", "apex")

    def index(key):   # a leg of the section by name (None where the section names none)
        return None if sec.get(key) is None else legs.index(sec[key])
    section = Section() if isinstance(sec, str) else Section(
        kind=sec["kind"], leg=index("leg"), end_leg=index("end_leg"), event=sec["event"],
        next_leg=index("next_leg"), end_next_leg=index("end_next_leg"))
    relabel = meta.get("relabel")
    return Gait(name=meta["gait"], legs=legs, phases=dict(meta["phases"]),
                sequences={k: tuple(v) for k, v in meta["sequences"].items()}, section=section,
                cycle=bool(meta.get("cycle", False)), relabel=None if relabel is None else tuple(relabel))


def _builtin(module: str) -> Gait:
    return gait_of(importlib.import_module(f"stridemap._generated.{module}").TEMPLATE)


#: SLIP running (Fig. 2.5): flight → touchdown → stance → lift-off → flight → apex
#: (the built-in ``slip`` template's gait).
SLIP_HOP = _builtin("slip")

#: Scout II bounding (Fig. 2.4) and the bound with a mid-stride double flight, among the other
#: named orders (the built-in ``scout2`` template's gait).
SCOUT2_BOUND = _builtin("scout2")
