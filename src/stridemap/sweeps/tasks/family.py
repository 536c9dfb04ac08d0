"""The ``family`` task: one continuation family of symmetric fixed points along θ̇ per cell (Section 4.2).

A cell's inputs are the apex height y and forward speed ẋ; the family runs from θ̇ = 0 up to
``thetadot_max`` (:func:`stridemap.solvers.continuation.symmetric_family`, at most ``max_points``
points, pseudo-arclength steps from ``step`` up to ``step_max``). It stores each point's
fixed-point record along a ``point`` dimension (NaN after the last), ``n_points``, the
``stop_reason``, and with ``boundaries`` (default) the stability boundaries on the family —
where ρ crosses 1 (fold, flip, Neimark-Sacker; :func:`stridemap.solvers.boundaries.stability_crossings`),
at most :data:`MAX_CROSSINGS` along a ``crossing`` dimension.

Option ``guess`` (:mod:`stridemap.sweeps.guesses`): a family starts at the pronking limit,
an exact start (the neutral angle of the pronk), so with ``continue`` (the default) a family
whose first point does not converge from it starts again from the first point of the nearest
solved cell's family; ``fixed``: the pronking limit alone, as earlier versions did.

Example
-------
>>> from stridemap.sweeps.tasks import get_task
>>> t = get_task("family")
>>> t.inputs("scout2"), t.options["thetadot_max"].default > 5
(('y', 'xdot'), True)
"""
from __future__ import annotations

import math

import numpy as np

from ...errors import NoConvergenceError, StrideError
from ..guesses import RETRY_STATUSES, nearest_solved
from .base import MAX_PITCH_RATE, MSG_LEN, Cell, LABEL_LEN, Option, StoreVariable, SweepTask
from .fixedpoints import pitch_inputs
from .records import FIXED_POINT_VARIABLES, fixed_point_record, status_of

__all__ = ["FamilyTask", "MAX_CROSSINGS", "STEP_MIN"]

#: At most this many stability crossings are stored per family.
MAX_CROSSINGS = 16
#: The continuation's smallest step (``step_min`` of symmetric_family): a family stops below it.
STEP_MIN = 1e-4


class FamilyTask(SweepTask):
    """A family of symmetric fixed points along θ̇ at the cell's (y, ẋ), with its stability boundaries."""

    name = "family"
    chunk_cells = 1
    options = {"thetadot_max": Option(math.radians(300.0)), "max_points": Option(200, "count"),
               "step": Option(0.05), "step_max": Option(0.3), "boundaries": Option(True, "flag"),
               "guess": Option("continue", "choice", ("continue", "fixed"))}
    seed_variables = ("apex", "touchdown")

    def continues(self, spec):
        return spec.option("guess") == "continue"

    def retryable(self, exc):
        return status_of(exc) in RETRY_STATUSES

    def inputs(self, model_name):
        return pitch_inputs(model_name, self.name, ("y", "xdot"))

    def check_options(self, spec, where):
        """θ̇ is the continuation parameter (no axis); 0 < thetadot_max ≤ 3600°/s; 0 < step ≤ step_max;
        max_points and step within the spec's limits (``[limits] max_points``, ``min_step``,
        :class:`~stridemap.sweeps.limits.Limits`); then the common rules."""
        if "thetadot" in [a.name for a in spec.axes]:
            raise where.at("task 'family' continues along thetadot: thetadot cannot be an axis",
                           where.of("axes", "thetadot") or where.of("axes", "thetadot_deg"))
        tm = spec.option("thetadot_max")
        if not 0 < tm <= MAX_PITCH_RATE:
            raise where.at(f"thetadot_max must be in (0, 3600] deg/s, got {math.degrees(tm):.4g} deg/s",
                           where.of("options", "thetadot_max") or where.of("options", "thetadot_max_deg"))
        step, step_max = spec.option("step"), spec.option("step_max")
        if not 0 < step <= step_max:
            raise where.at(f"need 0 < step <= step_max, got step = {step!r}, step_max = {step_max!r}",
                           where.of("options", "step") or where.of("options", "step_max") or where.of("options"))
        limits = spec.limits
        if spec.option("max_points") > limits.max_points:
            raise where.at(f"max_points = {spec.option('max_points')} is more than the {limits.max_points} points "
                           f"a family may have; raise the bound with [limits] max_points = ... in the spec",
                           where.of("options", "max_points"))
        if step < limits.min_step:
            raise where.at(f"step = {step!r} is below the smallest step {limits.min_step!r}; give a larger step, "
                           f"or lower the bound with [limits] min_step = ... in the spec",
                           where.of("options", "step"))
        super().check_options(spec, where)

    def variables(self, spec):
        f8, i4 = np.dtype("f8"), np.dtype("i4")
        lab, msg = np.dtype(f"<U{LABEL_LEN}"), np.dtype(f"<U{MSG_LEN}")
        out = {k: StoreVariable(("point",) + v.dims, v.dtype, v.fill, v.attrs) for k, v in FIXED_POINT_VARIABLES.items()}
        out["n_points"] = StoreVariable((), i4, -1, {"description": "points of the family"})
        out["stop_reason"] = StoreVariable((), msg, "", {})
        out["n_crossings"] = StoreVariable((), i4, -1, {"description": "stability boundaries found along the family"})
        out["crossing_thetadot"] = StoreVariable(("crossing",), f8, np.nan, {"units": "rad/s",
                                                                          "description": "pitch rate where rho = 1"})
        out["crossing_kind"] = StoreVariable(("crossing",), lab, "", {"description": "fold | flip | neimark_sacker"})
        out["crossing_eig_real"] = StoreVariable(("crossing",), f8, np.nan,
                                                 {"description": "critical eigenvalue, real part"})
        out["crossing_eig_imag"] = StoreVariable(("crossing",), f8, np.nan,
                                                 {"description": "critical eigenvalue, imag part"})
        out["crossing_apex"] = StoreVariable(("crossing", "state"), f8, np.nan, {})
        out["crossing_touchdown"] = StoreVariable(("crossing", "leg"), f8, np.nan, {"units": "rad"})
        out["crossing_spectral_radius"] = StoreVariable(("crossing",), f8, np.nan, {})
        out["crossing_error"] = StoreVariable(("crossing",), msg, "", {})
        return out

    def dims(self, spec):
        return {"point": spec.option("max_points"), "crossing": MAX_CROSSINGS}

    def compute(self, cell: Cell) -> dict:
        from ...solvers.continuation import symmetric_family
        spec, P, i = cell.spec, cell.map, cell.inputs
        kw = dict(thetadot_max=spec.option("thetadot_max"), max_points=spec.option("max_points"),
                  step=spec.option("step"), step_min=min(STEP_MIN, spec.option("step")),
                  step_max=max(spec.option("step"), spec.option("step_max")))
        try:
            fam = symmetric_family(P, i["y"], i["xdot"], **kw)
        except (NoConvergenceError, StrideError):
            near = nearest_solved(cell.index, cell.solved) if self.continues(spec) else None
            if near is None:
                raise
            from ...solvers.fixedpoint import symmetric_layout
            lay = symmetric_layout(P.model)
            apex, td = np.asarray(near["apex"]), np.asarray(near["touchdown"])
            apex, td = (apex[0], td[0]) if apex.ndim == 2 else (apex, td)     # the family's first point
            fam = symmetric_family(P, i["y"], i["xdot"], start=lay.family_point(apex, td), **kw)
        rec = self.empty_record(spec)
        n = len(P.model.state_names)
        for k, fp in enumerate(fam.points):
            for name, v in fixed_point_record(fp, n).items():
                rec[name][k] = v
        rec["n_points"] = len(fam.points)
        rec["stop_reason"] = fam.stop_reason[:MSG_LEN]
        if spec.option("boundaries"):
            from ...solvers.boundaries import stability_crossings
            cr = stability_crossings(P, fam)
            rec["n_crossings"] = len(cr)
            for k, c in enumerate(cr[:MAX_CROSSINGS]):
                rec["crossing_thetadot"][k] = c.thetadot
                rec["crossing_kind"][k] = c.kind
                rec["crossing_eig_real"][k] = c.eigenvalue.real
                rec["crossing_eig_imag"][k] = c.eigenvalue.imag
                rec["crossing_apex"][k] = c.state
                rec["crossing_touchdown"][k] = c.touchdown
                rec["crossing_spectral_radius"][k] = c.spectral_radius
                rec["crossing_error"][k] = c.error[:MSG_LEN]
        else:
            rec["n_crossings"] = 0
        return rec
