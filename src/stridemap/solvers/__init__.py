"""Solvers on a return map: Newton's method, fixed points, families, stability, boundaries.

* :mod:`~stridemap.solvers.newton` — the Gauss–Newton iteration with minimum-norm steps;
* :mod:`~stridemap.solvers.fixedpoint` — fixed points in the thesis's two search schemes
  (touchdown angles fixed, Section 3.4; apex height and speed fixed, Section 4.2);
* :mod:`~stridemap.solvers.scan` — every fixed point on a pinned level (a scan, then Newton);
* :mod:`~stridemap.solvers.continuation` — families of symmetric fixed points (Chapter 4);
* :mod:`~stridemap.solvers.stability` — eigenvalues of A and the stability verdict;
* :mod:`~stridemap.solvers.boundaries` — exact fold, flip and Neimark–Sacker boundaries.

Example
-------
The neutral touchdown angle of the SLIP at the apex (y, ẋ) = (1 m, 7 m/s), Section 3.3 (the
thesis prints 28.75°):

>>> import numpy as np
>>> from stridemap import ReturnMap
>>> from stridemap.solvers import neutral_angle
>>> fp = neutral_angle(ReturnMap("slip", compiled=False), 1.0, 7.0)
>>> round(float(np.degrees(fp.touchdown[0])), 2)
28.87
"""
from .continuation import BranchEvent, Family, FamilyInterrupted, symmetric_family
from .fixedpoint import FixedPoint, default_guess, fixed_touchdown, neutral_angle, pronking_guess, symmetric
from .newton import NewtonResult, gauss_newton
from .scan import LevelScan, scan_level
from .stability import StabilityReport, analyse, energy_gradient

__all__ = ["FixedPoint", "fixed_touchdown", "symmetric", "neutral_angle", "pronking_guess", "default_guess", "Family",
           "BranchEvent", "FamilyInterrupted", "symmetric_family", "StabilityReport", "analyse",
           "energy_gradient", "NewtonResult", "gauss_newton", "LevelScan", "scan_level"]
