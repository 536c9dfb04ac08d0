"""Stride-to-stride control of a return map: linear laws, deadbeat, closed loop, basins, terrain.

Everything here works on any map of the stride-map protocol (``evaluate(x, u)`` returning a stride
with ``.next``, ``.A``, ``.B``), the passive :class:`~stridemap.ReturnMap` and the controlled robot
alike. By concept:

* :mod:`~stridemap.control.protocol` — the stride-map protocol (:class:`StrideMap`) and the
  coercion of states and inputs;
* :mod:`~stridemap.control.limits` — admissible inputs: the touchdown-angle box, the toe
  clearance, the robot's torques;
* :mod:`~stridemap.control.controllability` — the rank and PBH margins of (A, B);
* :mod:`~stridemap.control.energy` — the energy level of a conservative map (Eqs. 4.9–4.11);
* :mod:`~stridemap.control.linear` — LQR, pole placement (Eq. 4.8) and the open loop;
* :mod:`~stridemap.control.deadbeat` — the one-stride deadbeat input, with a terrain preview;
* :mod:`~stridemap.control.closedloop` — the closed loop x_{n+1} = P(x_n, κ(x_n)), on rough ground too;
* :mod:`~stridemap.control.basin` and :mod:`~stridemap.control.terrain` — basins of attraction
  and survival on rough ground.

Example
-------
>>> from stridemap.control import lqr, place, simulate
>>> lqr.__module__, place.__module__, simulate.__module__
('stridemap.control.linear', 'stridemap.control.linear', 'stridemap.control.closedloop')
"""
from .protocol import (HALF_PI, LinearisedStride, StrideMap, as_map_input, as_state, as_touchdown,
                       design_input_indices, map_input_names, parameter_vector, touchdown_map)
from .limits import InputLimits, RobotInputLimits, check_limits, default_limits
from .controllability import Controllability, controllability, sorted_by_modulus
from .energy import EnergyLevel, energy_and_gradient, energy_level, project_to_energy_level
from .linear import STABILITY_MARGIN, LinearController, PassiveController, check_weight_matrix, lqr, place
from .deadbeat import (START_OFFSETS, DeadbeatController, DeadbeatResult, TerrainDeadbeatController,
                       UnreachableTargetError, deadbeat_input)
from .closedloop import ClosedLoopRun, simulate

__all__ = [
    "StrideMap", "LinearisedStride", "HALF_PI", "touchdown_map", "map_input_names", "parameter_vector", "as_state",
    "as_touchdown", "as_map_input", "design_input_indices", "InputLimits", "RobotInputLimits",
    "default_limits", "check_limits", "Controllability", "controllability", "sorted_by_modulus",
    "EnergyLevel", "energy_level", "project_to_energy_level", "energy_and_gradient", "LinearController",
    "lqr", "place", "PassiveController", "STABILITY_MARGIN", "check_weight_matrix", "DeadbeatResult",
    "deadbeat_input", "DeadbeatController", "TerrainDeadbeatController", "UnreachableTargetError",
    "START_OFFSETS", "ClosedLoopRun", "simulate",
]
