"""The hip actuation a hybrid system can be driven by: the interface the engine knows.

The engine (:mod:`~stridemap.core.hybrid`) never imports a controller or a drive. A controller
that drives the hips implements :class:`HipActuation`; the hybrid system calls only these
methods, on floats or CasADi symbols alike. The bounding controller of Section 1.4 with the
Section 2.6 drive (:class:`stridemap.robot.controller.BoundingController`) is one implementation.

Example
-------
>>> import math
>>> from stridemap.core.actuation import HipActuation
>>> from stridemap.robot import BoundingController
>>> c = BoundingController(touchdown=(0.3, 0.2), torque=(5.0, 5.0), sweep_limit=(-0.2, -0.3))
>>> isinstance(c, HipActuation), c.nlegs
(True, 2)
>>> round(c.sweep_indicator(0, 0.1, 0.0), 12)        # γ − θ − γ_sweep, ahead of the limit
0.3
"""
from __future__ import annotations

from abc import ABC, abstractmethod

__all__ = ["HipActuation"]


class HipActuation(ABC):
    """A per-leg hip actuation: a sweep phase in stance that ends at a sweep limit, through a drive.

    Subclasses provide

    * ``nlegs`` — the number of legs it drives;
    * :meth:`sweep_indicator` — the indicator whose downward zero crossing ends a leg's sweep;
    * :meth:`drive_flags` — the hip torques and electrical flows of the drive, with its regime
      given by flags (constant between events).
    """

    @property
    @abstractmethod
    def nlegs(self) -> int:
        """The number of legs driven."""

    @abstractmethod
    def sweep_indicator(self, leg: int, gamma, theta, sweep_limit=None):
        """h(γ, θ, γ_sweep) [rad] of leg ``leg``: > 0 while the leg is ahead of its sweep limit
        (``sweep_limit`` may be a symbol; default: the actuation's own value)."""

    @abstractmethod
    def drive_flags(self, torques, speeds, polarity, limited, driving):
        """The drive's output (torques [N m], currents [A], battery voltage [V]) for commanded
        ``torques`` at hip ``speeds`` [rad/s], with the regime given by the flags ``polarity``,
        ``limited`` (speed-limited) and ``driving`` (power flows from the battery), one per leg."""
