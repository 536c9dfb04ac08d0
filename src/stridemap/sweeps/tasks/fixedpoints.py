"""The fixed-point tasks: one fixed point per cell, in the symmetric or the fixed-touchdown scheme.

* ``symmetric``: the bounding fixed point of the symmetric scheme (Eqs. 4.1-4.4) at the cell's
  apex height y, forward speed ẋ and pitch rate θ̇ (:func:`stridemap.solvers.fixedpoint.symmetric`);
* ``fixed_touchdown``: the fixed point x* = P(x*, u) at the cell's touchdown angles u (Eq. 3.24;
  :func:`stridemap.solvers.fixedpoint.fixed_touchdown`). Option ``pin`` picks the member of the
  family (:func:`~stridemap.sweeps.tasks.base.parse_pin`): a state name keeps that state at the
  cell's value, ``"energy"`` the energy E(x) (Eq. 4.9) of the cell's apex state, a table
  ``{energy = 1200.0}`` (or ``{xdot = 5.0}``) that value in every cell; without a pin the member
  is the one nearest the guess. For a template with massive legs u are the flight servo's setpoints
  (its inputs, e.g. ``gamma_ref_deg``), ``touchdown`` stores the leg angle at touchdown (a result)
  and ``hip_work``, ``damper_loss``, ``impact_loss`` the fixed point's energy flows; the fixed point
  is isolated: no pin, no scan (the ``continue`` guess tries the cell's state and the nearest solved
  cell's fixed point).

Option ``guess`` (:mod:`stridemap.sweeps.guesses`):

* ``continue`` (default) — ``fixed_touchdown``: with a pin, Newton from the fixed point of the
  nearest solved cell, then from the cell's apex state (without a pin the cell's apex state picks
  the member, so it comes first), then a scan of the cell's level (the pin's, or the energy of
  the cell's apex state without a pin; :func:`stridemap.solvers.scan.scan_level`, the fixed point
  nearest the first guess kept): a cell fails with ``no_fixed_point`` only where the scan found
  none. ``symmetric``: the scheme's own start first (the pronking limit, exact at
  θ̇ = 0, continued in θ̇), then the nearest solved cell's (θ, γ_b, γ_f);
* ``scan`` (``fixed_touchdown``): the scan alone, ``scan_points`` samples (default
  :data:`~stridemap.solvers.scan.SCAN_POINTS`);
* ``fixed``: the cell's apex state (the scheme's default start for ``symmetric``) alone, as
  earlier versions did.

Each cell stores the fixed point's record (:data:`~stridemap.sweeps.tasks.records.FIXED_POINT_VARIABLES`)
and its ``status`` (:data:`~stridemap.sweeps.tasks.records.STATUS_VARIABLES`).

Example
-------
>>> from stridemap.sweeps.tasks import get_task
>>> get_task("symmetric").inputs("scout2")
('y', 'xdot', 'thetadot')
>>> get_task("fixed_touchdown").inputs("slip")
('y', 'xdot', 'touchdown_angle')
>>> get_task("fixed_touchdown").options["guess"].choices
('continue', 'scan', 'fixed')
"""
from __future__ import annotations

import numpy as np

from ...core.model import get_model
from ...errors import NoConvergenceError, StrideError
from ..guesses import GUESSES, RETRY_STATUSES, nearest_solved
from .base import Cell, Option, SweepTask, parse_pin
from .records import (FIXED_POINT_VARIABLES, MASSIVE_FLOW_VARIABLES, STATUS_VARIABLES, fixed_point_record,
                      flow_record, status_of)

__all__ = ["SymmetricTask", "FixedTouchdownTask", "FixedPointTask", "pitch_inputs"]


def pitch_inputs(model_name: str, task: str, need: tuple) -> tuple:
    """``need`` if the model has pitch (θ, θ̇ in its apex state), else ValueError (the tasks of the
    symmetric scheme)."""
    m = get_model(model_name)
    states = m.state_names
    if m.pitch_index is None or not {"theta", "thetadot"} <= set(states):
        raise ValueError(f"task {task!r} needs a model with pitch (theta, thetadot); "
                         f"{model_name!r} has apex state {states}")
    return need


class FixedPointTask(SweepTask):
    """What the fixed-point tasks share: the record with its ``status``, the ``guess`` option, the
    continuation from solved neighbours (their ``apex`` and ``touchdown``)."""

    tallies = {"verdicts": "verdict", "statuses": "status"}
    seed_variables = ("apex", "touchdown")

    def variables(self, spec):
        return {**FIXED_POINT_VARIABLES, **STATUS_VARIABLES}

    def failure_record(self, exc):
        return {"status": status_of(exc)}

    def continues(self, spec):
        return spec.option("guess") == "continue"

    def retryable(self, exc):
        return status_of(exc) in RETRY_STATUSES

    def retry_mask(self, arrays):
        return np.isin(np.asarray(arrays["status"]), RETRY_STATUSES)

    @staticmethod
    def solved_record(fp, n: int, **extra) -> dict:
        """The record of a solved cell: its fixed point, ``status`` = solved, ``extra`` variables."""
        return {**fixed_point_record(fp, n), "status": "solved", **extra}


class SymmetricTask(FixedPointTask):
    """The symmetric-scheme fixed point at the cell's (y, ẋ, θ̇) (Eqs. 4.1-4.4)."""

    name = "symmetric"
    chunk_cells = 256          # a solve takes ≈ 3 ms
    options = {"guess": Option("continue", "choice", ("continue", "fixed"))}

    def inputs(self, model_name):
        return pitch_inputs(model_name, self.name, ("y", "xdot", "thetadot"))

    def compute(self, cell: Cell) -> dict:
        from ...solvers import fixedpoint
        i, P = cell.inputs, cell.map
        n = len(P.model.state_names)
        maxiter = cell.spec.option("maxiter")
        try:
            fp = fixedpoint.symmetric(P, i["y"], i["xdot"], i["thetadot"], maxiter=maxiter)
        except (NoConvergenceError, StrideError):
            near = nearest_solved(cell.index, cell.solved) if self.continues(cell.spec) else None
            if near is None:
                raise
            lay = fixedpoint.symmetric_layout(P.model)
            guess = [near["apex"][lay.pitch], *near["touchdown"]]
            fp = fixedpoint.symmetric(P, i["y"], i["xdot"], i["thetadot"], guess, maxiter=maxiter)
        return self.solved_record(fp, n)


class FixedTouchdownTask(FixedPointTask):
    """The fixed point at the cell's touchdown angles, on the pinned member of its family (Eq. 3.24)."""

    name = "fixed_touchdown"
    chunk_cells = 128
    options = {"pin": Option(None, "pin"), "guess": Option("continue", "choice", GUESSES),
               "scan_points": Option(None, "count")}

    def variables(self, spec):
        out = super().variables(spec)
        if spec is not None and get_model(spec.model).massive:   # the fixed point's energy flows
            out.update(MASSIVE_FLOW_VARIABLES)
        return out

    @staticmethod
    def solved_record(fp, n: int, **extra) -> dict:
        """The record of a solved cell (:meth:`FixedPointTask.solved_record`), with massive legs
        also the energy flows of its stride."""
        rec = FixedPointTask.solved_record(fp, n, **extra)
        if fp.stride.outputs is not None:   # (massive legs)
            rec.update(flow_record(fp.stride))
        return rec

    def check_options(self, spec, where):
        super().check_options(spec, where)
        try:
            parse_pin(spec.model, spec.option("pin"))
        except ValueError as exc:
            raise where.at(str(exc), where.of("options", "pin")) from None
        if get_model(spec.model).massive and spec.option("guess") == "scan":
            raise where.at(f"{get_model(spec.model).name}: guess = \"scan\" scans an energy level, and a template "
                           f"with massive legs has none (its impacts take energy); use \"continue\" or \"fixed\"",
                           where.of("options", "guess"))
        n = spec.option("scan_points")
        if n is not None and n < 2:
            raise where.at(f"scan_points must be at least 2, got {n}", where.of("options", "scan_points"))

    @staticmethod
    def level(cell: Cell, x0) -> tuple | None:
        """The cell's pin as ``(name, value)``: a name takes its value from the cell (``energy``:
        E(x0) of the cell's apex state x0), a table its own value; None without a pin."""
        pin = cell.spec.option("pin")
        if pin is None or isinstance(pin, tuple):
            return None if pin is None else tuple(pin)
        if pin == "energy":
            return ("energy", cell.map.energy(x0))
        return (pin, cell.inputs[pin])

    def compute(self, cell: Cell) -> dict:
        from ...solvers import fixedpoint
        m, i, P = cell.map.model, cell.inputs, cell.map
        n = len(m.state_names)
        x0 = [i[k] for k in m.state_names]
        u = [i[k] for k in m.input_names]
        maxiter = cell.spec.option("maxiter")
        guess = cell.spec.option("guess")
        pin = self.level(cell, x0)
        if guess == "fixed":        # as earlier versions: Newton from the cell's apex state
            fp = fixedpoint.fixed_touchdown(P, u, x0, pin=pin, maxiter=maxiter)
            return self.solved_record(fp, n)
        starts = [x0]
        if guess == "continue":
            near = nearest_solved(cell.index, cell.solved)
            if near is not None:       # with a pin the neighbour first; without, the cell's state picks the member
                starts.insert(0 if pin is not None else 1, np.asarray(near["apex"], float))
            for k, start in enumerate(starts):
                try:
                    return self.solved_record(fixedpoint.fixed_touchdown(P, u, start, pin=pin, maxiter=maxiter), n)
                except (NoConvergenceError, StrideError):
                    if m.massive and k == len(starts) - 1:
                        raise   # (no energy level to scan: the last start's error)
                    # the next start; after the last, the scan
        return self.scanned(cell, u, pin or ("energy", P.energy(x0)), starts[0], maxiter)

    def scanned(self, cell: Cell, u, level, reference, maxiter) -> dict:
        """The record of the fixed point nearest ``reference`` among those a scan of ``level`` finds
        (:func:`stridemap.solvers.scan.scan_level`, the line through ``reference``);
        :class:`~stridemap.solvers.fixedpoint.NoFixedPointError` if it finds none, NoConvergenceError
        if it bracketed some but no Newton converged."""
        from ...solvers.fixedpoint import NoFixedPointError
        from ...solvers.scan import SCAN_POINTS, scan_level
        P = cell.map
        ref = np.asarray(reference, float)
        sc = scan_level(P, u, level, ref, num=cell.spec.option("scan_points") or SCAN_POINTS, maxiter=maxiter)
        if not sc.points:
            if sc.failed:
                raise NoConvergenceError(f"a scan {sc.describe()}; Newton failed from {sc.failed} bracket(s)",
                                         0, [], None)
            raise NoFixedPointError(sc.describe())
        scale = np.maximum(1.0, np.abs(ref))
        fp = min(sc.points, key=lambda q: float(np.abs((q.state - ref) / scale).max()))
        return self.solved_record(fp, len(P.model.state_names), n_fixed_points=len(sc.points))
