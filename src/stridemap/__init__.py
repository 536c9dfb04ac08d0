"""stridemap: exact return maps of legged-locomotion templates (SLIP, Scout II bounding).

Example
-------
>>> import numpy as np, stridemap
>>> P = stridemap.ReturnMap("slip", compiled=False)
>>> round(float(P([1.0, 7.0], [np.deg2rad(28.0)])[1]), 3) > 0
True
"""
from .errors import (ExtraTouchdownError, GroundContactError, IntegrationError, LegTensionError, PitchOverError, NoApexError, NoConvergenceError,
                     NoLiftoffError, NonFiniteStateError, NoTouchdownError, StrideError, ToeStubError)
from .core.gait import SCOUT2_BOUND, SLIP_HOP, Gait
from .core.model import Model, get_model
from .core.params import Scout2Params, SlipParams
from .core.returnmap import ReturnMap, Stride, Trajectory

__all__ = [
    "ReturnMap", "Stride", "Trajectory", "Model", "get_model", "Gait", "SLIP_HOP", "SCOUT2_BOUND",
    "SlipParams", "Scout2Params", "StrideError", "ToeStubError", "NoTouchdownError", "NoLiftoffError",
    "NoApexError", "GroundContactError", "LegTensionError", "ExtraTouchdownError", "PitchOverError",
    "IntegrationError", "NonFiniteStateError", "NoConvergenceError",
]
__version__ = "0.1.0"
