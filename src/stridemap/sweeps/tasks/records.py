"""The record of a fixed point (or of one stride) in a sweep store, shared by the tasks.

A fixed point x* = P(x*, u*) of a scheme is stored as its apex state, touchdown and lift-off
angles, the energy E(x*) (Eq. 4.9), the stride's time and advance, its event-sequence label, the
eigenvalues of A = ∂P/∂x (Eq. 4.8) and those of the map restricted to the energy level
(Eq. 4.10), the spectral radius ρ without the energy eigenvalue (Eq. 4.11) and its verdict, and the
solve's residuals and counts (:data:`FIXED_POINT_VARIABLES`, :func:`fixed_point_record`). A cell
of a fixed-point task also stores its ``status`` (:data:`STATUS_VARIABLES`, :func:`status_of`):
``solved``, or why not — ``newton_failed`` (no guess converged: a fixed point may exist),
``no_fixed_point`` (a scan of the level found none), ``stride_failed``, ``invalid``
(:data:`stridemap.sweeps.guesses.STATUSES`) — and ``n_fixed_points``, how many fixed points
a scan found on the cell's level (−1: no scan).

Example
-------
>>> from types import SimpleNamespace
>>> verdict(SimpleNamespace(spectral_radius=0.5)), verdict(SimpleNamespace(spectral_radius=1 + 1e-10))
('stable', 'marginal')
>>> eig_record("eig", [0.5 + 0.25j], 2)["eig_imag"].tolist()
[0.25, nan]
>>> from stridemap.solvers.fixedpoint import NoFixedPointError
>>> status_of(NoFixedPointError("none on the level")), status_of(ValueError("y < 0"))
('no_fixed_point', 'invalid')
"""
from __future__ import annotations

import numpy as np

from ...errors import NoConvergenceError, StrideError
from ...solvers.fixedpoint import NoFixedPointError
from ..guesses import STATUSES
from .base import LABEL_LEN, MARGINAL_TOL, StoreVariable

__all__ = ["FIXED_POINT_VARIABLES", "STATUS_VARIABLES", "fixed_point_record", "eig_record", "verdict",
           "status_of", "MASSIVE_FLOW_VARIABLES", "flow_record"]

_F8, _I4, _LAB = np.dtype("f8"), np.dtype("i4"), np.dtype(f"<U{LABEL_LEN}")
_NAN = np.nan

#: The store variables of a fixed point, per cell (map cells: the start apex and its stride).
FIXED_POINT_VARIABLES = {
    "apex": StoreVariable(("state",), _F8, _NAN, {"units": "SI (m, rad, m/s, rad/s)",
                                                  "description": "apex state of the fixed point (map: the start apex)"}),
    "touchdown": StoreVariable(("leg",), _F8, _NAN, {"units": "rad", "description": "touchdown angle per leg"}),
    "liftoff": StoreVariable(("leg",), _F8, _NAN, {"units": "rad", "description": "lift-off angle per leg (Eq. 4.3)"}),
    "energy": StoreVariable((), _F8, _NAN, {"units": "J", "description": "apex energy (Eq. 4.9)"}),
    "stride_time": StoreVariable((), _F8, _NAN, {"units": "s"}),
    "x_advance": StoreVariable((), _F8, _NAN, {"units": "m"}),
    "sequence": StoreVariable((), _LAB, "", {"description": "event-sequence label of the gait table ('' unnamed)"}),
    "eig_real": StoreVariable(("eig",), _F8, _NAN, {"description": "eigenvalues of A = dP/dx (Eq. 4.8), real part"}),
    "eig_imag": StoreVariable(("eig",), _F8, _NAN, {"description": "eigenvalues of A, imaginary part"}),
    "level_eig_real": StoreVariable(("eig",), _F8, _NAN, {"description": "eigenvalues on the energy level (Eq. 4.10)"}),
    "level_eig_imag": StoreVariable(("eig",), _F8, _NAN, {"description": "imaginary part of level_eig"}),
    "spectral_radius": StoreVariable((), _F8, _NAN, {"description": "largest |eigenvalue| without the energy one"}),
    "verdict": StoreVariable((), _LAB, "", {"description": f"stable | unstable | marginal (|rho - 1| <= {MARGINAL_TOL})"}),
    "residual": StoreVariable((), _F8, _NAN, {"description": "max-norm residual of the scheme"}),
    "full_residual": StoreVariable((), _F8, _NAN, {"description": "max |P(x) - x|"}),
    "iterations": StoreVariable((), _I4, -1, {}),
    "evaluations": StoreVariable((), _I4, -1, {"description": "return-map evaluations"}),
}


#: The energy flows of a stride with massive legs (a map cell's stride, a fixed point's stride).
MASSIVE_FLOW_VARIABLES = {
    "hip_work": StoreVariable((), _F8, _NAN, {"units": "J", "description": "hip work W_hip over the stride"}),
    "damper_loss": StoreVariable((), _F8, _NAN, {"units": "J", "description": "damper loss W_damp over the stride"}),
    "impact_loss": StoreVariable((), _F8, _NAN, {"units": "J", "description": "kinetic energy lost at the stride's "
                                                                          "impacts (touchdown and stop, every leg)"}),
}


def flow_record(stride) -> dict:
    """The :data:`MASSIVE_FLOW_VARIABLES` of a stride with massive legs."""
    return {"hip_work": float(stride.flows["hip_work"]), "damper_loss": float(stride.flows["damper_loss"]),
            "impact_loss": stride.impact_loss}


#: The status of a fixed-point cell and the fixed points its scan found.
STATUS_VARIABLES = {
    "status": StoreVariable((), np.dtype("<U16"), "", {"description": "; ".join(f"{k}: {v}"
                                                                              for k, v in STATUSES.items())}),
    "n_fixed_points": StoreVariable((), _I4, -1, {"description": "fixed points a scan found on the cell's level "
                                                                 "(-1: no scan)"}),
}


def status_of(exc: BaseException) -> str:
    """The ``status`` of a cell that failed with ``exc``: ``no_fixed_point`` (a scan found none),
    ``newton_failed``, ``stride_failed`` or ``invalid`` (a ValueError)."""
    if isinstance(exc, NoFixedPointError):
        return "no_fixed_point"
    if isinstance(exc, NoConvergenceError):
        return "newton_failed"
    if isinstance(exc, StrideError):
        return "stride_failed"
    return "invalid"


def verdict(report) -> str:
    """``report.verdict`` if the stability module provides one, else from the spectral radius:
    ``marginal`` if |ρ − 1| ≤ :data:`~stridemap.sweeps.tasks.base.MARGINAL_TOL`, ``stable`` if ρ < 1,
    else ``unstable``."""
    v = getattr(report, "verdict", None)
    if v is not None:
        return str(v)
    rho = report.spectral_radius
    if abs(rho - 1.0) <= MARGINAL_TOL:
        return "marginal"
    return "stable" if rho < 1.0 else "unstable"


def eig_record(prefix: str, w, n: int) -> dict:
    """``{prefix_real, prefix_imag}``: the eigenvalues ``w`` in arrays of length ``n``, NaN after them."""
    w = np.asarray(w, complex)
    re, im = np.full(n, _NAN), np.full(n, _NAN)
    re[: w.size] = w.real
    im[: w.size] = w.imag
    return {prefix + "_real": re, prefix + "_imag": im}


def fixed_point_record(fp, n: int) -> dict:
    """The :data:`FIXED_POINT_VARIABLES` of a :class:`~stridemap.solvers.fixedpoint.FixedPoint`
    (``n``: the number of apex states, the length of the eigenvalue arrays)."""
    rec = {
        "apex": fp.state,
        "touchdown": fp.touchdown,
        "liftoff": fp.liftoff,
        "energy": fp.energy,
        "stride_time": fp.stride.stride_time,
        "x_advance": fp.stride.x_advance,
        "sequence": (fp.stride.label or "")[:LABEL_LEN],
    }
    rec.update(eig_record("eig", fp.stability.eigenvalues, n))
    rec.update(eig_record("level_eig", fp.stability.eigenvalues_energy_level, n))
    rec.update({
        "spectral_radius": fp.stability.spectral_radius,
        "verdict": verdict(fp.stability),
        "residual": fp.residual,
        "full_residual": fp.full_residual,
        "iterations": fp.iterations,
        "evaluations": fp.evaluations,
    })
    return rec
