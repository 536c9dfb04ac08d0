"""Errors raised when a stride leaves the assumed hybrid behaviour.

Every failure of a stride is a :class:`StrideError` that names what happened, when
(seconds after the start apex) and which events had already occurred, so that
a caller sees the realised phase sequence instead of a silent wrong number.

Example
-------
>>> import numpy as np
>>> from stridemap import ReturnMap, ToeStubError
>>> try:
...     ReturnMap("slip", compiled=False).evaluate([0.9, 7.0], [np.deg2rad(10)])
... except ToeStubError as exc:
...     print(type(exc).__name__, exc.events)
ToeStubError ()
"""
from __future__ import annotations

from dataclasses import dataclass, field

__all__ = [
    "StrideError",
    "ToeStubError",
    "NoTouchdownError",
    "NoLiftoffError",
    "NoApexError",
    "GroundContactError",
    "NonFiniteStateError",
    "LegTensionError",
    "ExtraTouchdownError",
    "PitchOverError",
    "IntegrationError",
    "NoConvergenceError",
    "is_interrupt",
]


class StrideError(RuntimeError):
    """A stride that did not complete the gait's event table.

    Attributes
    ----------
    time:
        Time of the failure [s] after the start apex (``None`` if not timed).
    events:
        The events seen before the failure, as ``(name, time)`` pairs in order.
    """

    def __init__(self, message: str, *, time: float | None = None, events=()):
        self.time = time
        self.events = tuple(events)
        seq = " -> ".join(f"{n}@{t:.6g}s" for n, t in self.events) or "none"
        when = f" at t={time:.6g} s" if time is not None else ""
        super().__init__(f"{message}{when} (events so far: {seq})")


class ToeStubError(StrideError):
    """A hip is already at or below its touchdown height at the start apex."""


class NoTouchdownError(StrideError):
    """A leg never reached its touchdown height within the time limit."""


class NoLiftoffError(StrideError):
    """A leg in stance never returned to its rest length within the time limit."""


class NoApexError(StrideError):
    """Both legs lifted off but no apex (vertical velocity crossing zero downward) came."""


class GroundContactError(StrideError):
    """The body (a hip) reached the ground."""


class LegTensionError(StrideError):
    """At touchdown the hip moves away from the toe: the massless spring leg would pull."""


class ExtraTouchdownError(StrideError):
    """A lifted-off leg, held at its lift-off angle, would touch the ground again before the apex:
    more events than the gait table allows."""


class PitchOverError(StrideError):
    """The torso pitched past the vertical (|θ| reached 90°)."""


class IntegrationError(StrideError):
    """CasADi's integrator failed (e.g. too many steps for a very stiff leg)."""


class NonFiniteStateError(StrideError):
    """The integration produced a NaN or an infinite value."""


@dataclass
class NoConvergenceError(RuntimeError):
    """A Newton or continuation solve that did not converge.

    Carries the iteration count, the residual history, the last iterate and why.
    """

    reason: str
    iterations: int = 0
    residuals: list = field(default_factory=list)
    last: object = None

    def __post_init__(self):
        hist = ", ".join(f"{r:.3g}" for r in self.residuals[-8:])
        super().__init__(
            f"no convergence after {self.iterations} iterations: {self.reason}"
            f" (residual history: [{hist}]; last iterate: {self.last})"
        )


def is_interrupt(exc: BaseException) -> bool:
    """True for a Ctrl-C: a ``KeyboardInterrupt``, or the ``RuntimeError`` CasADi turns it into.

    CasADi checks for pending signals inside its own calls and reports one by throwing,
    which reaches Python as ``RuntimeError('...KeyboardInterrupt...')``; callers that must
    tell an interrupt from a failure (continuation, the command line) use this test.

    >>> is_interrupt(KeyboardInterrupt()), is_interrupt(RuntimeError("KeyboardInterrupt"))
    (True, True)
    >>> is_interrupt(RuntimeError("CasADi could not evaluate F")), is_interrupt(StrideError("no apex"))
    (False, False)
    """
    if isinstance(exc, KeyboardInterrupt):
        return True
    return (type(exc) is RuntimeError) and "KeyboardInterrupt" in str(exc)
