"""The event sequences a stride can run: one rule for the template vocabulary and the runtime gait.

A named sequence of a gait is the order of its events in one stride, from the Poincaré section to
the next: each leg's touchdown (``<leg>_touchdown``, ``touchdown`` for an unnamed single leg) and
lift-off (``<leg>_liftoff``), ending with the section event (``apex``, ``right_vertical``, ...).
A sequence can be run when, replaying it from the contact state at the section,

* it ends with the section event, which comes once (the stride ends there);
* every other event is a touchdown or lift-off of one of the legs;
* a leg touches down only from swing and lifts off only from stance; without ``cycle`` a leg that
  lifted off waits for the end of the stride (it does not touch down again);
* at the section event the contact state is the section's (every leg lifted off at the flight
  apex, only the section's stance leg in stance at a stance-leg section);
* a *complete* stride (the apex-to-apex stride: flight-apex section, no cycling, no relabelling)
  has each leg's touchdown and lift-off exactly once;
* a stride from a flight apex that names the leg stepping next (``next_leg``: one step of a
  runner) has that leg's touchdown, and it comes first: the other legs lifted off before the
  section and wait (with ``cycle`` they are armed again only once the next leg has touched down).

:func:`sequence_problem` says what is wrong with a sequence (or None); the derive vocabulary
(:class:`stridemap.derive.Template`) and the runtime gait (:class:`stridemap.core.gait.Gait`)
both call it, so a template accepted at derive time is a gait the runtime builds.

Example
-------
>>> from stridemap.util.sequence import sequence_problem
>>> legs = ("back", "front")
>>> sequence_problem("bound", ("back_touchdown", "front_touchdown", "back_liftoff", "front_liftoff", "apex"), legs)
>>> sequence_problem("bound", ("back_touchdown", "front_touchdown", "back_liftoff", "apex"), legs)
"sequence 'bound' is incomplete: front_liftoff is missing (an apex-to-apex stride has each leg's touchdown and lift-off once, then 'apex')"
>>> sequence_problem("bound", ("back_liftoff", "back_touchdown", "front_touchdown", "front_liftoff", "apex"), legs)
"sequence 'bound': 'back_liftoff' before 'back_touchdown': a leg lifts off only from stance"
"""
from __future__ import annotations

__all__ = ["event_name", "stride_events", "sequence_problem"]


def event_name(leg: str, kind: str) -> str:
    """``back_touchdown`` for leg ``back`` and kind ``touchdown``; ``touchdown`` for an unnamed leg."""
    return f"{leg}_{kind}" if leg else kind


def stride_events(legs, section_event: str = "apex") -> tuple[str, ...]:
    """Every event of one stride: each leg's touchdown and lift-off, in leg order, then the section event.

    >>> stride_events(("left", "right"), "right_vertical")
    ('left_touchdown', 'left_liftoff', 'right_touchdown', 'right_liftoff', 'right_vertical')
    """
    out = []
    for leg in legs:
        out += [event_name(leg, "touchdown"), event_name(leg, "liftoff")]
    return tuple(out) + (section_event,)


def sequence_problem(label, seq, legs, *, section_event: str = "apex", start=None, end=None, cycle: bool = False,
                     complete: bool = True, next_leg: int | None = None) -> str | None:
    """What keeps the event sequence ``seq`` (named ``label``) from being run, in one line; None if nothing.

    Parameters
    ----------
    label: the sequence's name (for the message).
    seq: the event names, in order.
    legs: the leg names, in model order (``("",)`` for a single unnamed leg).
    section_event: the event that ends the stride.
    start, end: the contact pattern (one 0/1 flag per leg, 1: stance) at the start of the stride and
        the one required at its end, before any relabelling (default: every leg in flight).
    cycle: a leg returns to swing after its lift-off and may touch down again.
    complete: every leg's touchdown and lift-off exactly once (the apex-to-apex stride).
    next_leg: at a flight apex, the index of the leg that steps next (the others lifted off before
        the section): its touchdown must come, and come before any other leg's; None: every leg in
        swing at the start may touch down.

    Example
    -------
    >>> run = ("left", "right")
    >>> sequence_problem("step", ("right_touchdown", "right_liftoff", "apex"), run, cycle=True, complete=False,
    ...                  next_leg=1)
    >>> sequence_problem("step", ("apex",), run, cycle=True, complete=False, next_leg=1)
    "sequence 'step' is incomplete: right_touchdown is missing (the stride is a step of the right leg, next_leg: its touchdown and lift-off, then 'apex')"
    """
    legs = tuple(legs)
    n = len(legs)
    start = (0,) * n if start is None else tuple(start)
    end = (0,) * n if end is None else tuple(end)
    names = stride_events(legs, section_event)
    valid = ", ".join(names)
    if (not isinstance(seq, (tuple, list)) or not seq or not all(isinstance(e, str) for e in seq)):
        return f"sequence {label!r} must be a tuple of event names ending with {section_event!r}, got {seq!r}"
    seq = tuple(seq)
    if seq[-1] != section_event:
        return (f"sequence {label!r} must be a tuple ending with {section_event!r}, got {seq!r} "
                f"(a sequence must be made of the events {valid})")
    for ev in seq:
        if ev not in names:
            return f"sequence {label!r}: unknown event {ev!r}; a sequence must be made of the events {valid}"
    if section_event in seq[:-1]:
        return f"sequence {label!r}: {section_event!r} ends the stride, so it comes once, last; got {seq!r}"
    which = {event_name(leg, kind): (i, kind) for i, leg in enumerate(legs) for kind in ("touchdown", "liftoff")}
    contact, lifted = list(start), [False] * n
    stepped = next_leg is None
    for ev in seq[:-1]:
        i, kind = which[ev]
        if kind == "touchdown":
            if not stepped and i != next_leg:
                nxt = event_name(legs[next_leg], "touchdown")
                return (f"sequence {label!r}: {ev!r} before {nxt!r}: the stride is a step of the {legs[next_leg]} leg "
                        f"(next_leg); the other legs lifted off before the section and wait for it")
            stepped = True
            if contact[i]:
                return (f"sequence {label!r}: {ev!r} while that leg is in stance (its "
                        f"{event_name(legs[i], 'liftoff')!r} must come first)")
            if lifted[i] and not cycle:
                return (f"sequence {label!r}: {ev!r} after {event_name(legs[i], 'liftoff')!r}: without cycle a leg "
                        f"touches down once per stride")
            contact[i] = 1
        else:
            if not contact[i]:
                return (f"sequence {label!r}: {ev!r} before {event_name(legs[i], 'touchdown')!r}: a leg lifts off "
                        f"only from stance")
            contact[i], lifted[i] = 0, True
    if complete:
        missing = [e for e in names[:-1] if e not in seq]
        if missing:
            return (f"sequence {label!r} is incomplete: {', '.join(missing)} {'is' if len(missing) == 1 else 'are'} "
                    f"missing (an apex-to-apex stride has each leg's touchdown and lift-off once, then "
                    f"{section_event!r})")
    if not stepped:
        nxt = event_name(legs[next_leg], "touchdown")
        return (f"sequence {label!r} is incomplete: {nxt} is missing (the stride is a step of the {legs[next_leg]} "
                f"leg, next_leg: its touchdown and lift-off, then {section_event!r})")
    if tuple(contact) != end:
        def stance(pattern):
            on = [legs[i] or "the leg" for i, c in enumerate(pattern) if c]
            return "no leg" if not on else ", ".join(on)
        return (f"sequence {label!r} reaches {section_event!r} with {stance(contact)} in stance; the section needs "
                f"{stance(end)} in stance (add or remove a touchdown or lift-off)")
    return None
