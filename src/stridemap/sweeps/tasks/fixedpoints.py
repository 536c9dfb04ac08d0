"""The fixed-point tasks: one Newton solve per cell, in the symmetric or the fixed-touchdown scheme.

* ``symmetric``: the bounding fixed point of the symmetric scheme (Eqs. 4.1-4.4) at the cell's
  apex height y, forward speed ẋ and pitch rate θ̇ (:func:`stridemap.solvers.fixedpoint.symmetric`);
* ``fixed_touchdown``: the fixed point x* = P(x*, u) at the cell's touchdown angles u, from the
  cell's apex state as the Newton guess; option ``pin`` = a state name keeps that state at the
  cell's value (Eq. 3.24; :func:`stridemap.solvers.fixedpoint.fixed_touchdown`).

Each cell stores the fixed point's record (:data:`~stridemap.sweeps.tasks.records.FIXED_POINT_VARIABLES`).

Example
-------
>>> from stridemap.sweeps.tasks import get_task
>>> get_task("symmetric").inputs("scout2")
('y', 'xdot', 'thetadot')
>>> get_task("fixed_touchdown").inputs("slip")
('y', 'xdot', 'touchdown_angle')
"""
from __future__ import annotations

from ...core.model import get_model
from .base import Cell, Option, SweepTask
from .records import FIXED_POINT_VARIABLES, fixed_point_record

__all__ = ["SymmetricTask", "FixedTouchdownTask", "pitch_inputs"]


def pitch_inputs(model_name: str, task: str, need: tuple) -> tuple:
    """``need`` if the model has pitch (θ, θ̇ in its apex state), else ValueError (the tasks of the
    symmetric scheme)."""
    m = get_model(model_name)
    states = m.state_names
    if m.pitch_index is None or not {"theta", "thetadot"} <= set(states):
        raise ValueError(f"task {task!r} needs a model with pitch (theta, thetadot); "
                         f"{model_name!r} has apex state {states}")
    return need


class SymmetricTask(SweepTask):
    """The symmetric-scheme fixed point at the cell's (y, ẋ, θ̇) (Eqs. 4.1-4.4)."""

    name = "symmetric"
    chunk_cells = 256          # a solve takes ≈ 3 ms
    tallies = {"verdicts": "verdict"}

    def inputs(self, model_name):
        return pitch_inputs(model_name, self.name, ("y", "xdot", "thetadot"))

    def variables(self, spec):
        return dict(FIXED_POINT_VARIABLES)

    def compute(self, cell: Cell) -> dict:
        from ...solvers import fixedpoint
        i = cell.inputs
        fp = fixedpoint.symmetric(cell.map, i["y"], i["xdot"], i["thetadot"], maxiter=cell.spec.option("maxiter"))
        return fixed_point_record(fp, len(cell.map.model.state_names))


class FixedTouchdownTask(SweepTask):
    """The fixed point at the cell's touchdown angles, Newton from the cell's apex state (Eq. 3.24)."""

    name = "fixed_touchdown"
    chunk_cells = 128
    options = {"pin": Option(None, "state")}
    tallies = {"verdicts": "verdict"}

    def variables(self, spec):
        return dict(FIXED_POINT_VARIABLES)

    def check_options(self, spec, where):
        super().check_options(spec, where)
        pin = spec.option("pin")
        if pin is not None and pin not in get_model(spec.model).state_names:
            raise where.at(f"pin must be an apex state, got {pin!r}", where.of("options", "pin"))

    def compute(self, cell: Cell) -> dict:
        from ...solvers import fixedpoint
        m, i = cell.map.model, cell.inputs
        x0 = [i[n] for n in m.state_names]
        u = [i[n] for n in m.input_names]
        pin = cell.spec.option("pin")
        fp = fixedpoint.fixed_touchdown(cell.map, u, x0, pin=None if pin is None else (pin, i[pin]),
                                        maxiter=cell.spec.option("maxiter"))
        return fixed_point_record(fp, len(m.state_names))
