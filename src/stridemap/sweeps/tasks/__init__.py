"""The tasks a sweep cell can compute, one class each, and the registry that names them.

A task is a subclass of :class:`~stridemap.sweeps.tasks.base.SweepTask`: its spec fields (cell
inputs, ``[target]``, options and their rules), its store schema and its ``compute(cell)``. The
spec (:mod:`stridemap.sweeps.spec`) and the engine (:mod:`stridemap.sweeps.engine`) know no task
by name: they look it up here (:func:`get_task`) and ask it.

* :mod:`~stridemap.sweeps.tasks.fixedpoints` — ``symmetric`` and ``fixed_touchdown``;
* :mod:`~stridemap.sweeps.tasks.family` — ``family``;
* :mod:`~stridemap.sweeps.tasks.stride` — ``map``;
* :mod:`~stridemap.sweeps.tasks.basin` — ``basin``;
* :mod:`~stridemap.sweeps.tasks.robot` — ``robot_cycle`` (limit cycles of the controlled robot);
* :mod:`~stridemap.sweeps.tasks.robot_basin` — ``robot_basin`` (their basins);
* :mod:`~stridemap.sweeps.tasks.robotmap` — the robot's map factory they share;
* :mod:`~stridemap.sweeps.tasks.records` — the fixed-point record they share.

A new task is a new subclass and a registry entry (:func:`register_task`; on a dask cluster the
workers must import the module that registers it, as they import the built-in ones). This one stores the apex energy E(x)
(Eq. 4.9) of every cell's apex state:

>>> import numpy as np
>>> from stridemap.sweeps.tasks import register_task, TASK_TYPES
>>> from stridemap.sweeps.tasks.base import StoreVariable, SweepTask
>>> @register_task
... class EnergyTask(SweepTask):
...     name = "energy"
...     chunk_cells = 4096
...     def inputs(self, model_name):            # every apex state; no touchdown angle
...         from stridemap.core.model import get_model
...         return tuple(get_model(model_name).state_names)
...     def variables(self, spec):
...         return {"energy": StoreVariable((), np.dtype("f8"), np.nan, {"units": "J"})}
...     def compute(self, cell):
...         x = [cell.inputs[n] for n in cell.map.model.state_names]
...         return {"energy": cell.map.energy(x)}
>>> from stridemap.sweeps.spec import parse_spec
>>> spec = parse_spec('model = "slip"\\ntask = "energy"\\n[fixed]\\ny = 1.0\\n[axes]\\nxdot = [1.0, 2.0]\\n')
>>> from stridemap.sweeps.engine import compute_chunk
>>> compute_chunk(spec, 0)["arrays"]["energy"].round(3).tolist()
[824.8, 944.8]
>>> del TASK_TYPES["energy"]
"""
from __future__ import annotations

from .base import SweepTask
from .basin import BasinTask
from .family import FamilyTask
from .fixedpoints import FixedTouchdownTask, SymmetricTask
from .stride import MapTask
from .robot import RobotCycleTask
from .robot_basin import RobotBasinTask

__all__ = ["TASK_TYPES", "get_task", "register_task", "task_names", "SweepTask"]

#: The registry: task name → its :class:`~stridemap.sweeps.tasks.base.SweepTask` subclass.
TASK_TYPES: dict[str, type[SweepTask]] = {
    cls.name: cls for cls in (SymmetricTask, FixedTouchdownTask, FamilyTask, MapTask, BasinTask, RobotCycleTask,
                                   RobotBasinTask)}


def register_task(cls: type[SweepTask]) -> type[SweepTask]:
    """Add a task class to :data:`TASK_TYPES` under its ``name`` (ValueError if the name is taken or
    the class is not a concrete SweepTask); returns the class, so it also works as a decorator."""
    if not (isinstance(cls, type) and issubclass(cls, SweepTask)) or getattr(cls, "__abstractmethods__", None):
        raise ValueError(f"a task is a concrete subclass of SweepTask, got {cls!r}")
    name = getattr(cls, "name", None)
    if not isinstance(name, str) or not name:
        raise ValueError(f"task class {cls.__name__} needs a name")
    if name in TASK_TYPES and TASK_TYPES[name] is not cls:
        raise ValueError(f"task {name!r} is already registered ({TASK_TYPES[name].__name__})")
    TASK_TYPES[name] = cls
    return cls


def task_names() -> tuple[str, ...]:
    """The registered task names, in registration order."""
    return tuple(TASK_TYPES)


def get_task(name: str) -> SweepTask:
    """The task ``name`` (an instance of its registered class); KeyError if none is registered."""
    return TASK_TYPES[name]()
