"""Solvers on a return map: Newton's method, fixed points, families, stability, boundaries.

* :mod:`~stridemap.solvers.newton` — the Gauss–Newton iteration with minimum-norm steps;
* :mod:`~stridemap.solvers.fixedpoint` — fixed points in the thesis's two search schemes
  (touchdown angles fixed, Section 3.4; apex height and speed fixed, Section 4.2);
* :mod:`~stridemap.solvers.continuation` — families of symmetric fixed points (Chapter 4);
* :mod:`~stridemap.solvers.stability` — eigenvalues of A and the stability verdict;
* :mod:`~stridemap.solvers.boundaries` — exact fold, flip and Neimark–Sacker boundaries.
"""
from .continuation import BranchEvent, Family, FamilyInterrupted, symmetric_family
from .fixedpoint import FixedPoint, default_guess, fixed_touchdown, neutral_angle, pronking_guess, symmetric
from .newton import NewtonResult, gauss_newton
from .stability import StabilityReport, analyse, energy_gradient

__all__ = ["FixedPoint", "fixed_touchdown", "symmetric", "neutral_angle", "pronking_guess", "default_guess", "Family",
           "BranchEvent", "FamilyInterrupted", "symmetric_family", "StabilityReport", "analyse",
           "energy_gradient", "NewtonResult", "gauss_newton"]
