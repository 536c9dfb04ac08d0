"""Parameter sets of the models, as validated frozen dataclasses.

Every field is in SI units (stated per field). Constructors reject values that are
not real numbers (``bool``, strings, complex; NumPy integers and floats are fine),
non-finite values, non-positive masses/lengths/stiffnesses/gravity and negative
damping with a :class:`ValueError` that names the parameter and the allowed range.

Example
-------
>>> from stridemap.params import Scout2Params
>>> p = Scout2Params()
>>> p.k_b
7040.0
>>> p.replace(k_b=5000.0).k_b
5000.0
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, fields

from .validation import check_real

__all__ = ["SlipParams", "Scout2Params", "SCOUT2_TABLE_STIFFNESS", "THESIS_DAMPING", "SCOUT2_VIRTUAL_DAMPING"]

#: Table 2.3 "spring constant" [N/m]: the stiffness of one *physical* leg.
SCOUT2_TABLE_STIFFNESS = 3520.0
#: Table 2.3 damping constant [N s/m]: the damper of one *physical* leg (used only where
#: damping is switched on).
THESIS_DAMPING = 45.0
#: Damping of one *virtual* leg [N s/m]: two physical legs' dampers in parallel, the same
#: convention as the stiffness (README, "Stiffness and damping"). Use ``Scout2Params(b=...)``.
SCOUT2_VIRTUAL_DAMPING = 2 * THESIS_DAMPING


class _Params:
    """Shared behaviour: vector in generated-code order, replace(), from_mapping()."""

    _positive: tuple = ()
    _nonnegative: tuple = ()

    def __post_init__(self):
        for f in fields(self):
            v = check_real(f.name, getattr(self, f.name),
                       positive=f.name in self._positive,
                       nonnegative=f.name in self._nonnegative)
            object.__setattr__(self, f.name, v)

    @classmethod
    def names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in fields(cls))

    def replace(self, **changes):
        """Return a copy with some fields changed (validated again)."""
        unknown = set(changes) - set(self.names())
        if unknown:
            raise ValueError(
                f"unknown parameter(s) {sorted(unknown)} for {type(self).__name__}; "
                f"valid names: {', '.join(self.names())}")
        return dataclasses.replace(self, **changes)

    def as_dict(self) -> dict[str, float]:
        return {n: getattr(self, n) for n in self.names()}

    def vector(self, order) -> list[float]:
        """Values in the given name order (the generated code's ``PARAMS``/``INPUTS``)."""
        return [getattr(self, n) for n in order]


@dataclass(frozen=True)
class SlipParams(_Params):
    """Spring-loaded inverted pendulum (Table 3.1, Section 2.4).

    Attributes
    ----------
    m: point mass [kg] (80)
    l0: leg rest length [m] (1)
    k: leg stiffness [N/m] (20 000)
    b: leg damping [N s/m] (0: the passive conservative model)
    g: gravitational acceleration [m/s^2] (9.81)
    """

    m: float = 80.0
    l0: float = 1.0
    k: float = 20000.0
    b: float = 0.0
    g: float = 9.81

    _positive = ("m", "l0", "k", "g")
    _nonnegative = ("b",)


@dataclass(frozen=True)
class Scout2Params(_Params):
    """Scout II bounding template (Table 2.3, Section 2.5).

    Each *virtual* leg stands for the two physical legs of a pair (Section 2.2),
    so its stiffness is twice Table 2.3's per-leg spring constant:
    ``k_b = k_f = 2 * 3520 = 7040`` N/m by default (see README, "Stiffness and damping").

    Attributes
    ----------
    m: torso mass [kg] (19.32)
    I: torso pitch moment of inertia [kg m^2] (1.092)
    L: half hip separation [m] (0.276)
    l0: leg rest length [m] (0.323)
    k_b, k_f: back / front virtual-leg stiffness [N/m] (7040)
    b: leg damping of each virtual leg [N s/m] (0: passive; Table 2.3's 45 per physical leg
       gives ``SCOUT2_VIRTUAL_DAMPING`` = 90 per virtual leg). One ``b`` serves both legs: the
       derivation has a common damping symbol, Δ = ½ b (l̇_b² + l̇_f²) over the stance legs.
    g: gravitational acceleration [m/s^2] (9.81)
    tau_b, tau_f: constant hip torques during stance [N m] (0: passive)
    """

    m: float = 19.32
    I: float = 1.092
    L: float = 0.276
    l0: float = 0.323
    k_b: float = 2 * SCOUT2_TABLE_STIFFNESS
    k_f: float = 2 * SCOUT2_TABLE_STIFFNESS
    b: float = 0.0
    g: float = 9.81
    tau_b: float = 0.0
    tau_f: float = 0.0

    _positive = ("m", "I", "L", "l0", "k_b", "k_f", "g")
    _nonnegative = ("b",)

    @property
    def j(self) -> float:
        """Dimensionless pitch inertia j = I / (m L^2), Eq. (4.12)."""
        return self.I / (self.m * self.L ** 2)
