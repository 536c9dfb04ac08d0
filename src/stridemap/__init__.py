"""stridemap: exact return maps of legged-locomotion templates, and what is built on them.

The public vocabulary, by what a user does:

* **models** — :func:`get_model`, :func:`available_models`, :class:`Model`;
* **the engine** — :class:`ReturnMap` (the stride-to-stride map P(x, u) on a Poincaré section,
  with exact A = ∂P/∂x and B = ∂P/∂u; ``actuation=`` an :class:`Actuation` driving the hips,
  e.g. :class:`StanceTorque`), :class:`Stride`, :class:`Trajectory`, :class:`Gait`;
* **solvers** — :func:`fixed_touchdown`, :func:`symmetric`, :func:`neutral_angle`,
  :class:`FixedPoint`, :func:`symmetric_family`, :class:`Family`, :func:`analyse`,
  :class:`StabilityReport`, :func:`stability_crossings`;
* **control** — :func:`lqr`, :func:`place`, :class:`LinearController`, :class:`PassiveController`,
  :class:`DeadbeatController`, :func:`deadbeat_input`, :class:`InputLimits`,
  :func:`controllability`, :func:`energy_level` (the closed loop: :func:`stridemap.control.simulate`);
* **the controlled robot** — :class:`BoundingController`, :class:`DriveParams`,
  :class:`ControlledMap` (the ReturnMap actuated by the bounding controller), :class:`RobotStride`,
  :func:`limit_cycle`;
* **errors** — :class:`StrideError` and its subclasses (what went wrong in a stride, and when),
  :class:`NoConvergenceError`.

Solvers, controllers and the robot are imported on first use, so that ``import stridemap`` (and
the command line) stays quick.

Example
-------
>>> import numpy as np, stridemap
>>> P = stridemap.ReturnMap("slip", compiled=False)
>>> s = P.evaluate([1.0, 7.0], [np.deg2rad(28.0)])
>>> s.next.shape, s.A.shape, s.B.shape
((2,), (2, 2), (2, 1))
>>> stridemap.neutral_angle.__module__
'stridemap.solvers.fixedpoint'
"""
from __future__ import annotations

import importlib
import warnings
from typing import TYPE_CHECKING

from .core.gait import Gait
from .core.model import Model, available_models, get_model
from .core.returnmap import ReturnMap, Stride, Trajectory
from .errors import (ExtraTouchdownError, GroundContactError, IntegrationError, LegTensionError,
                     NoApexError, NoConvergenceError, NoLiftoffError, NonFiniteStateError,
                     NoTouchdownError, PitchOverError, StrideError, ToeStubError)

#: name → module of the names imported on first use.
_LAZY = {
    **dict.fromkeys(("fixed_touchdown", "symmetric", "neutral_angle", "FixedPoint"),
                    "stridemap.solvers.fixedpoint"),
    **dict.fromkeys(("symmetric_family", "Family"), "stridemap.solvers.continuation"),
    **dict.fromkeys(("analyse", "StabilityReport"), "stridemap.solvers.stability"),
    "stability_crossings": "stridemap.solvers.boundaries",
    **dict.fromkeys(("lqr", "place", "LinearController", "PassiveController", "DeadbeatController",
                     "deadbeat_input", "InputLimits", "controllability", "energy_level"),
                    "stridemap.control"),
    **dict.fromkeys(("BoundingController", "DriveParams", "ControlledMap", "RobotStride", "limit_cycle"),
                    "stridemap.robot"),
    **dict.fromkeys(("Actuation", "StanceTorque"), "stridemap.core.actuation"),
}

#: Former top-level names of the thesis's two built-in templates → where they live now.
_DEPRECATED = {
    "Scout2Params": ("stridemap.core.params", "Scout2Params", "get_model('scout2').default_params()"),
    "SlipParams": ("stridemap.core.params", "SlipParams", "get_model('slip').default_params()"),
    "SCOUT2_BOUND": ("stridemap.core.gait", "SCOUT2_BOUND", "get_model('scout2').gait"),
    "SLIP_HOP": ("stridemap.core.gait", "SLIP_HOP", "get_model('slip').gait"),
}

__all__ = [
    "get_model", "available_models", "Model",
    "ReturnMap", "Stride", "Trajectory", "Gait",
    *_LAZY,
    "StrideError", "ToeStubError", "NoTouchdownError", "NoLiftoffError", "NoApexError", "GroundContactError",
    "LegTensionError", "ExtraTouchdownError", "PitchOverError", "IntegrationError", "NonFiniteStateError",
    "NoConvergenceError",
]
__version__ = "0.1.0"

if TYPE_CHECKING:  # what static tools (and the API reference) see of the names imported on first use
    from .control import (DeadbeatController, InputLimits, LinearController, PassiveController,
                          controllability, deadbeat_input, energy_level, lqr, place)
    from .core.actuation import Actuation, StanceTorque
    from .robot import BoundingController, ControlledMap, DriveParams, RobotStride, limit_cycle
    from .solvers.boundaries import stability_crossings
    from .solvers.continuation import Family, symmetric_family
    from .solvers.fixedpoint import FixedPoint, fixed_touchdown, neutral_angle, symmetric
    from .solvers.stability import StabilityReport, analyse


def __getattr__(name: str):
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    if name in _DEPRECATED:
        module, attr, instead = _DEPRECATED[name]
        warnings.warn(f"stridemap.{name} is deprecated: use {module}.{attr} or {instead}",
                      DeprecationWarning, stacklevel=2)
        return getattr(importlib.import_module(module), attr)
    raise AttributeError(f"module 'stridemap' has no attribute {name!r}")


def __dir__():
    return sorted({*globals(), *__all__})
