"""The controlled robot's map in a sweep: one factory, one cache per process, one seed cycle.

Every robot sweep task builds its map here (:func:`robot_map`), from a :class:`RobotMapSpec` — the
template parameters (with the leg damping ``b``), the drive (:class:`~stridemap.robot.drive.DriveParams`),
the sweep reference, the integrator tolerance and the ``compiled`` setting of
:class:`~stridemap.robot.controlled.ControlledMap`. Switching a sweep to another map path is the
one argument ``compiled`` of the spec (option ``compiled`` of the robot tasks); the construction of
the map is nowhere else. A :class:`RobotMapSpec` is picklable and callable (``spec()`` is the map),
so it can travel to a worker process inside a :class:`~stridemap.control.basin.BasinSpec`.

The robot's *seed* is the limit cycle of its model's preset (:func:`stridemap.robot.presets.preset_for`,
Scout II's :data:`~stridemap.robot.presets.DEFAULT` where the model has none: its controller, damping
and start apex, the default drive): :func:`seed_cycle` solves it once per process, model and
tolerance; the limit-cycle task continues every cell without a solved neighbour from it.

Example
-------
>>> from stridemap.sweeps.tasks.robotmap import RobotMapSpec, robot_map, DRIVE_NAMES
>>> s = RobotMapSpec.of(b=90.0, drive={"R_in": 0.2})
>>> s.drive.R_in, s.params.b, robot_map(s) is robot_map(s)
(0.2, 90.0, True)
>>> "V_nom" in DRIVE_NAMES and "i_max" in DRIVE_NAMES
True
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ...core.mapcache import SHARED_MAPS
from ...core.model import get_model
from ...core.returnmap import DEFAULT_TOL
from ...robot.drive import DriveParams
from ...robot.presets import DEFAULT as PRESET, preset_for

__all__ = ["RobotMapSpec", "robot_map", "seed_cycle", "preset_inputs", "DRIVE_NAMES", "INT_DRIVE_NAMES",
           "COMPILED"]

#: The fields of :class:`~stridemap.robot.drive.DriveParams` (each may be an axis of a robot sweep).
DRIVE_NAMES = tuple(f.name for f in dataclasses.fields(DriveParams))
#: The integer drive fields (an axis value is rounded to the integer).
INT_DRIVE_NAMES = tuple(f.name for f in dataclasses.fields(DriveParams) if f.type in (int, "int"))
#: The ``compiled`` argument of :class:`~stridemap.robot.controlled.ControlledMap` when a spec asks for
#: the compiled path (option ``compiled = true``); without it the interpreted map (``False``).
COMPILED = "auto"


@dataclass(frozen=True)
class RobotMapSpec:
    """What identifies a controlled robot's map: ``model`` (template name), ``params`` (its parameter
    dataclass, leg damping ``b`` included), ``drive``, ``sweep_reference``, ``tol`` and ``compiled``
    (passed to :class:`~stridemap.robot.controlled.ControlledMap`). Calling it returns this process's
    map (:func:`robot_map`)."""

    model: str
    params: object
    drive: DriveParams
    sweep_reference: str = "body"
    tol: float = DEFAULT_TOL
    compiled: object = False

    @classmethod
    def of(cls, *, model: str | None = None, params=None, b: float | None = None, drive=None,
           sweep_reference: str | None = None, tol: float | None = None, compiled=False) -> "RobotMapSpec":
        """A spec from overrides of the default preset: ``params`` (a parameter dataclass, default the
        template's), ``b`` (replaces its damping), ``drive`` (a DriveParams or a dict of its fields,
        integer fields rounded), ``sweep_reference`` (default the preset's), ``tol`` (default that of
        ReturnMap), ``compiled`` (True: :data:`COMPILED`)."""
        name = PRESET.model if model is None else model
        p = get_model(name).default_params() if params is None else params
        if b is not None:
            p = p.replace(b=float(b))
        if not isinstance(drive, DriveParams):
            kw = {k: (int(round(v)) if k in INT_DRIVE_NAMES else float(v)) for k, v in dict(drive or {}).items()}
            drive = DriveParams(**kw)
        return cls(name, p, drive, PRESET.sweep_reference if sweep_reference is None else sweep_reference,
                   DEFAULT_TOL if tol is None else float(tol), COMPILED if compiled is True else compiled)

    def __call__(self):
        return robot_map(self)


_SEEDS: dict = {}


def robot_map(spec: RobotMapSpec):
    """This process's :class:`~stridemap.robot.controlled.ControlledMap` of ``spec``, built on first use
    (the only place a robot sweep builds one)."""
    from ...robot.controlled import ControlledMap
    return SHARED_MAPS.get_or_build(("robot", spec), lambda: ControlledMap(
        spec.params, drive=spec.drive, sweep_reference=spec.sweep_reference, model=spec.model, tol=spec.tol,
        compiled=spec.compiled))


def preset_inputs(R) -> np.ndarray:
    """The controller vector of the preset of ``R``'s model (:func:`~stridemap.robot.presets.preset_for`:
    touchdown angles [rad], torques [N m], sweep limits [rad]) in the input order of map ``R``."""
    c = preset_for(R.model).controller
    return np.r_[np.radians(c["touchdown_deg"]), np.asarray(c["torque"], float), np.radians(c["sweep_limit_deg"])]


def seed_cycle(tol: float = DEFAULT_TOL, compiled=False, model: str | None = None):
    """The limit cycle (:class:`~stridemap.robot.limitcycle.LimitCycle`) of the preset of ``model``
    (default the default preset's; :func:`~stridemap.robot.presets.preset_for`) at its damping and
    controller with the default drive, solved once per process, model, tolerance and map path."""
    from ...robot.limitcycle import limit_cycle
    preset = PRESET if model is None else preset_for(model)
    key = (preset.model, float(tol), compiled)
    c = _SEEDS.get(key)
    if c is None:
        spec = RobotMapSpec.of(model=preset.model, b=preset.damping, tol=tol, compiled=compiled)
        R = robot_map(spec)
        c = _SEEDS[key] = limit_cycle(R, preset_inputs(R), preset.start)
    return c
