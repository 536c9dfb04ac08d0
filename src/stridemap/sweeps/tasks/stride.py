"""The ``map`` task: one stride per cell, x_{n+1} = P(x_n, u_n) (Eq. 3.19), with A = ∂P/∂x.

A cell's inputs are every apex state and touchdown angle. It stores the start apex (``apex``),
``next_apex`` = P(x, u), the stride's angles, energy E(x) (Eq. 4.9) and relative energy drift
(E_end − E_start)/E_start, time, advance and label, the eigenvalues of A (Eq. 4.8) and of A on
the energy level (Eq. 4.10), the spectral radius without the energy eigenvalue (Eq. 4.11) and
``full_residual`` = ‖P(x) − x‖∞ (one evaluation, no iterations). With massive legs the inputs are
the flight servo's setpoints, ``touchdown`` is the leg angle at touchdown (a result), and the
stride's hip work, damper loss and impact losses are stored too (``hip_work``, ``damper_loss``,
``impact_loss``).

Example
-------
>>> from stridemap.sweeps.tasks import get_task
>>> t = get_task("map")
>>> [k for k in t.variables(None) if k not in ("apex", "touchdown")][:3]
['liftoff', 'energy', 'stride_time']
>>> t.variables(None)["next_apex"].dims
('state',)
"""
from __future__ import annotations

from functools import lru_cache

import numpy as np

from .base import LABEL_LEN, Cell, StoreVariable, SweepTask
from ...core.model import get_model
from .records import FIXED_POINT_VARIABLES, MASSIVE_FLOW_VARIABLES, eig_record, flow_record

__all__ = ["MapTask"]


@lru_cache(maxsize=32)
def _names(model) -> tuple:
    """(state names, input names) of a model (Model.input_names is computed on every access)."""
    return tuple(model.state_names), tuple(model.input_names)


class MapTask(SweepTask):
    """One stride of the return map at the cell's (x, u), with its stability analysis."""

    name = "map"
    chunk_cells = 2048         # a stride takes ≈ 0.3 ms
    tallies = {"verdicts": "verdict"}

    def variables(self, spec):
        out = dict(FIXED_POINT_VARIABLES)
        out["next_apex"] = StoreVariable(("state",), np.dtype("f8"), np.nan, {"description": "P(x, u), Eq. (3.19)"})
        out["energy_drift"] = StoreVariable((), np.dtype("f8"), np.nan,
                                            {"description": "(E_end - E_start) / E_start"})
        if spec is not None and get_model(spec.model).massive:   # the stride's energy flows
            out.update(MASSIVE_FLOW_VARIABLES)
        return out

    def compute(self, cell: Cell) -> dict:
        from ...solvers.stability import analyse
        P, i = cell.map, cell.inputs
        m = P.model
        states, inputs = _names(m)
        x = [i[n] for n in states]
        u = [i[n] for n in inputs]
        s = P.evaluate(x, u, jacobian=True)
        # ∇E at the apex: the floats of stability.energy_gradient(m, P.params, s.state), through the
        # map's buffered call (as the fixed-point solvers take it), without its argument checks
        st = analyse(s.A, P.energy_and_gradient(np.asarray(s.state, float))[1], conservative=P.passive)
        n = len(m.state_names)
        rec = {
            "apex": s.state,
            "next_apex": s.next,
            "touchdown": s.touchdown,
            "liftoff": s.liftoff,
            "energy": s.energy_start,
            "energy_drift": s.energy_drift,
            "stride_time": s.stride_time,
            "x_advance": s.x_advance,
            "sequence": (s.label or "")[:LABEL_LEN],
        }
        rec.update(eig_record("eig", st.eigenvalues, n))
        rec.update(eig_record("level_eig", st.eigenvalues_energy_level, n))
        rec["spectral_radius"] = st.spectral_radius
        rec["full_residual"] = float(np.max(np.abs(s.next - s.state)))
        rec["iterations"] = 0
        rec["evaluations"] = 1
        if m.massive:
            rec.update(flow_record(s))
        return rec
