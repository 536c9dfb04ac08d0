"""Stride-to-stride control of a return map: linear laws, deadbeat, closed loop, basins, terrain.

Everything here works on any map of the stride-map protocol (``evaluate(x, u)`` returning a stride
with ``.next``, ``.A``, ``.B``), the passive :class:`~stridemap.ReturnMap` and the controlled robot
alike.
"""
from .laws import *  # noqa: F401,F403
from .laws import __all__ as _laws_all

__all__ = list(_laws_all)
