"""Basins of attraction of a fixed point on a 2-D slice of apex states, with or without control.

A slice fixes every apex state at the fixed point x* except two (``axes``); with ``energy``
given, one more state (``solve_for``, default the forward speed) is solved from E(x) = E
(Eq. 4.9), so the slice lies on the energy level of a conservative map — the only states that
can converge to x*, since no touchdown angle changes the energy (Eq. 4.11). Each cell's start
is iterated through the closed loop x_{n+1} = P(x_n, κ(x_n)) for up to ``max_strides``; its
outcome is

* ``"converged"`` with the first stride n at which ‖(x_n − x*)/s‖∞ ≤ ``tol`` (s = max(|x*|, 0.1));
* ``"survived"``: no failure and no convergence within ``max_strides``;
* the failure class: the :class:`~stridemap.errors.StrideError` subclass name (``ToeStubError``,
  ``PitchOverError``, ``NoApexError``, ``ExtraTouchdownError`` …) with the stride where it
  happened, or ``"InadmissibleState"`` for a start or apex the map does not accept
  (hip below ground, |θ| ≥ 90°);
* ``"no_state"``: no apex state on the energy level at this cell (not enough energy).

The basin's ``area_fraction`` is the fraction of cells with a state that converge; ``reach`` is
the largest half-width r (relative to |x*| on each axis) such that every cell within r of x*
converges — how far the basin reaches.

:func:`run_cell` is a pure function of (spec, cell): picklable inputs, no shared state except a
per-process cache of return maps, so any engine (a process pool here, the sweep engine's
``basin`` and ``robot_basin`` tasks) can run a list of cells. With ``stride_map`` the basin is one of
another stride map, e.g. of a limit cycle of the controlled robot (no energy level: the states
off the axes stay at x*).

Example
-------
>>> import numpy as np
>>> from stridemap.control.basin import BasinSpec, basin
>>> spec = BasinSpec("slip", None, state=(1.0, 7.0), input=(np.deg2rad(28.8678),),
...                  axes=("y", "xdot"), max_strides=3, tol=1e-3, compiled=False)
>>> b = basin(spec, [1.0], [7.0])
>>> b.outcomes.tolist()
[['converged']]
"""
from __future__ import annotations

import math
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field

import numpy as np

from .closedloop import simulate
from .energy import project_to_energy_level
from .linear import PassiveController
from ..core.model import get_model
from ..core.returnmap import DEFAULT_TOL, ReturnMap
from ..core.mapcache import shared_map

__all__ = ["BasinSpec", "BasinCell", "CellResult", "Basin", "grid_cells", "run_cell", "run_cells", "basin"]


@dataclass(frozen=True)
class BasinSpec:
    """What a basin computation needs, all picklable.

    model: model name; params: its parameter dataclass (None: defaults); state x*, input u*
    (the fixed point, SI / rad); controller: an object with ``input(P, x) -> u`` (None: the
    passive gait u = u*); axes: the two varied state names; energy [J]: put the slice on this
    energy level by solving ``solve_for`` (None: the other states stay at x*); max_strides;
    tol: convergence bound on ‖(x_n − x*)/s‖∞; map_tol, compiled: the ReturnMap settings.
    stride_map: another stride map than the model's ReturnMap — a picklable callable returning it
    in the worker process (e.g. the controlled robot's,
    :class:`stridemap.sweeps.tasks.robotmap.RobotMapSpec`); ``input`` is then that map's input
    vector (for the robot the controller vector of its limit cycle), ``energy`` must be None (a
    forced, damped map has no energy level) and ``map_tol``, ``compiled`` are the callable's own.
    """

    model: str
    params: object
    state: tuple
    input: tuple
    axes: tuple = ("thetadot", "y")
    controller: object = None
    energy: float | None = None
    solve_for: str | None = None
    max_strides: int = 30
    tol: float = 1e-6
    map_tol: float = DEFAULT_TOL
    compiled: object = "auto"
    stride_map: object = None

    def __post_init__(self):
        m = get_model(self.model)
        names = m.state_names
        x = tuple(float(v) for v in np.asarray(self.state, float).reshape(-1))
        u = tuple(float(v) for v in np.asarray(self.input, float).reshape(-1))
        if len(x) != len(names) or not all(map(math.isfinite, x)):
            raise ValueError(f"state must be {len(names)} finite values ({', '.join(names)}), got {self.state}")
        if self.stride_map is not None:
            if not callable(self.stride_map) or self.energy is not None:
                raise ValueError("stride_map must be a callable returning the stride map, and energy None with it")
            if not (u and all(map(math.isfinite, u))):
                raise ValueError(f"input must be the map's finite input vector, got {self.input}")
        elif len(u) != m.nlegs or not all(math.isfinite(v) and abs(v) < math.pi / 2 for v in u):
            raise ValueError(f"input must be {m.nlegs} angles in (-90°, 90°) [rad], got {self.input}")
        object.__setattr__(self, "state", x)
        object.__setattr__(self, "input", u)
        axes = tuple(self.axes)
        if len(axes) != 2 or axes[0] == axes[1] or not all(a in names for a in axes):
            raise ValueError(f"axes must be two different state names out of {', '.join(names)}, got {self.axes}")
        object.__setattr__(self, "axes", axes)
        if self.energy is not None:
            if not (isinstance(self.energy, (int, float)) and math.isfinite(self.energy)):
                raise ValueError(f"energy must be a finite number [J] or None, got {self.energy!r}")
            sf = self.solve_for or ("xdot" if "xdot" in names else names[0])
            if sf not in names or sf in axes:
                raise ValueError(f"solve_for must be a state name not on the axes {axes}, got {sf!r}")
            object.__setattr__(self, "solve_for", sf)
        if not (isinstance(self.max_strides, int) and 1 <= self.max_strides <= 10000):
            raise ValueError(f"max_strides must be an integer in [1, 10000], got {self.max_strides!r}")
        if not (isinstance(self.tol, (int, float)) and 0 < self.tol < 1):
            raise ValueError(f"tol must be a relative bound in (0, 1), got {self.tol!r}")
        if self.controller is not None and not callable(getattr(self.controller, "input", None)):
            raise ValueError("controller must have an input(P, x) method (see stridemap.control.linear), or be None")


@dataclass(frozen=True)
class BasinCell:
    """One grid cell: indices (i along axis 0, j along axis 1) and the two axis values."""

    i: int
    j: int
    a: float
    b: float


@dataclass(frozen=True)
class CellResult:
    """Outcome of one cell (see the module docstring); ``strides``: the convergence stride, or the
    stride that failed, or ``max_strides`` for ``survived``; ``start``: the start apex (None for
    ``no_state``)."""

    i: int
    j: int
    outcome: str
    strides: int
    start: tuple | None = None


@dataclass(frozen=True)
class Basin:
    """A computed basin: outcomes and strides grids (len(a_values) × len(b_values)), area, reach."""

    spec: BasinSpec
    a_values: np.ndarray
    b_values: np.ndarray
    outcomes: np.ndarray
    strides: np.ndarray
    area_fraction: float
    reach: float
    counts: dict = field(default_factory=dict)


def _map(spec: BasinSpec):
    if spec.stride_map is not None:
        return spec.stride_map()
    return shared_map(spec.model, spec.params, tol=spec.map_tol, compiled=spec.compiled)


def grid_cells(a_values, b_values) -> list[BasinCell]:
    """The cells of the grid a_values × b_values (row-major)."""
    a = np.asarray(a_values, float).reshape(-1)
    b = np.asarray(b_values, float).reshape(-1)
    if a.size < 1 or b.size < 1 or not (np.isfinite(a).all() and np.isfinite(b).all()):
        raise ValueError("a_values and b_values must be non-empty finite sequences")
    return [BasinCell(i, j, float(va), float(vb)) for i, va in enumerate(a) for j, vb in enumerate(b)]


def run_cell(spec: BasinSpec, cell: BasinCell) -> CellResult:
    """Iterate the closed loop from one cell's start apex (pure: depends only on its arguments)."""
    P = _map(spec)
    names = P.model.state_names
    x = np.array(spec.state)
    x[names.index(spec.axes[0])] = cell.a
    x[names.index(spec.axes[1])] = cell.b
    if spec.energy is not None:
        try:
            x = project_to_energy_level(P, x, spec.energy, spec.solve_for)
        except ValueError:
            return CellResult(cell.i, cell.j, "no_state", 0, None)
    ctrl = spec.controller if spec.controller is not None else PassiveController(np.array(spec.input))
    run = simulate(P, ctrl, x, spec.max_strides, target=np.array(spec.state), tol=spec.tol,
                   stop_when_converged=True)
    start = tuple(float(v) for v in x)
    if run.converged_at is not None:
        return CellResult(cell.i, cell.j, "converged", int(run.converged_at), start)
    if run.failure is None:
        return CellResult(cell.i, cell.j, "survived", spec.max_strides, start)
    name = run.failure if run.failure not in ("ValueError",) else "InadmissibleState"
    return CellResult(cell.i, cell.j, name, int(run.failure_stride), start)


def _run_chunk(spec, cells):
    return [run_cell(spec, c) for c in cells]


def run_cells(spec: BasinSpec, cells, *, workers: int = 1) -> list[CellResult]:
    """run_cell over a list of cells: a local loop (``workers`` = 1) or a process pool."""
    cells = list(cells)
    if not (isinstance(workers, int) and workers >= 1):
        raise ValueError(f"workers must be a positive integer, got {workers!r}")
    if workers == 1 or len(cells) < 2 * workers:
        return _run_chunk(spec, cells)
    chunks = [cells[k::workers] for k in range(workers)]
    with ProcessPoolExecutor(max_workers=workers) as ex:
        parts = list(ex.map(_run_chunk, [spec] * workers, chunks))
    out = [r for part in parts for r in part]
    return sorted(out, key=lambda r: (r.i, r.j))


def summarise(spec: BasinSpec, a_values, b_values, results) -> Basin:
    """Collect cell results into a :class:`Basin` (area fraction, reach, counts per outcome)."""
    a = np.asarray(a_values, float).reshape(-1)
    b = np.asarray(b_values, float).reshape(-1)
    outcomes = np.full((a.size, b.size), "", dtype=object)
    strides = np.zeros((a.size, b.size), dtype=int)
    for r in results:
        outcomes[r.i, r.j] = r.outcome
        strides[r.i, r.j] = r.strides
    valid = outcomes != "no_state"
    conv = outcomes == "converged"
    area = float(conv.sum() / valid.sum()) if valid.any() else 0.0
    names = get_model(spec.model).state_names
    sa = max(abs(spec.state[names.index(spec.axes[0])]), 1e-3)
    sb = max(abs(spec.state[names.index(spec.axes[1])]), 1e-3)
    da = np.abs(a - spec.state[names.index(spec.axes[0])])[:, None] / sa
    db = np.abs(b - spec.state[names.index(spec.axes[1])])[None, :] / sb
    dist = np.maximum(da, db)
    bad = valid & ~conv
    reach = float(dist[bad].min()) if bad.any() else float(dist.max())
    counts = {k: int((outcomes == k).sum()) for k in sorted(set(outcomes.ravel()))}
    return Basin(spec=spec, a_values=a, b_values=b, outcomes=outcomes.astype(str), strides=strides,
                 area_fraction=area, reach=reach, counts=counts)


def basin(spec: BasinSpec, a_values, b_values, *, workers: int = 1) -> Basin:
    """The basin of ``spec`` on the grid a_values × b_values (values of ``spec.axes``)."""
    cells = grid_cells(a_values, b_values)
    return summarise(spec, a_values, b_values, run_cells(spec, cells, workers=workers))
