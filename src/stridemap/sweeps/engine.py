"""Parameter sweeps on dask.distributed into a resumable zarr store.

:func:`run_sweep` evaluates a :class:`~stridemap.sweeps.spec.SweepSpec` on every cell of
its grid and writes an :mod:`xarray` Dataset to a zarr store (zarr format 2):

* **coordinates** = the spec's axes (SI, rad), plus ``state`` (apex state names),
  ``leg`` and ``eig``; a family task adds ``point`` (points along θ̇) and
  ``crossing`` (stability boundaries located on the family);
* **variables** per cell: ``apex`` (the apex state), ``touchdown``, ``liftoff`` (rad), ``energy`` [J]
  (Eq. 4.9), ``stride_time`` [s], ``x_advance`` [m], ``sequence`` (the event-sequence
  label), the eigenvalues of A = ∂P/∂x (Eq. 4.8) as ``eig_real``/``eig_imag`` and those of
  the map restricted to the energy level (``level_eig_*``, Eq. 4.10), ``spectral_radius``
  (without the energy eigenvalue, Eq. 4.11), ``verdict`` (stable | unstable | marginal:
  |ρ − 1| ≤ 1e-9), ``residual``, ``full_residual`` = ‖P(x) − x‖∞, ``iterations``,
  ``evaluations`` and ``error_code``/``error`` — a failed cell (StrideError,
  NoConvergenceError, ValueError) is data: the code (``attrs["error_codes"]``) and the
  message, the numbers NaN. ``map`` cells store ``next_apex`` and the eigenvalues of A.
* ``basin`` cells (:func:`stridemap.control.basin.run_cell` on the cell's start apex) store
  ``outcome`` (``converged`` | ``survived`` | ``no_state`` | the failure class, e.g.
  ``ToeStubError``, or ``InadmissibleState``), ``strides`` (strides to converge, or the stride
  that failed, or ``max_strides`` for ``survived``) and ``start`` (the start apex). The fixed
  point and the controller are made once per worker process and spec; a failure of the cell's
  closed loop is its outcome (``error_code`` 0), only a failed design or target solve is an error.

The grid is cut into chunks (``options.chunk_cells`` cells, default per task so that the
scheduling overhead stays below 5 % of the work, see ``benchmarks/sweep_bench.py``); one
dask task computes one chunk, which is also one zarr chunk of every variable. The client
writes a finished chunk's region and *then* a completion marker
(``OUT.zarr/.sweep/chunk-NNNNNN.json``, written to a temporary file and renamed). Started
again after a kill at any moment (client or worker), the same command recomputes exactly
the chunks without a marker; a completed store (``.sweep/complete.json``) is never written
again; a store made from another spec (``attrs["spec_sha256"]``) is refused.

Each worker process keeps one :class:`~stridemap.core.returnmap.ReturnMap` per
(model, params, tol) in a module-level cache and reuses it across tasks.

Example
-------
>>> import tempfile, os
>>> from stridemap.sweeps.spec import parse_spec
>>> spec = parse_spec('''
... model = "scout2"
... task = "map"
... [fixed]
... y = 0.35
... theta = 0.0
... thetadot = 1.0
... back_touchdown_angle_deg = 25
... front_touchdown_angle_deg = 20
... [axes]
... xdot = [2.5, 3.0]
... ''')
>>> out = os.path.join(tempfile.mkdtemp(), "m.zarr")
>>> summary = run_sweep(spec, out, local=True, progress=False)
>>> summary.cells, summary.failures
(2, 0)
>>> ds = open_store(out)
>>> ds.sequence.values.tolist()
['double_stance', 'double_stance']
"""
from __future__ import annotations

import contextlib
import fcntl
import json
import math
import os
import shutil
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import errors as _errors
from ..util.atomic import write_atomic
from ..errors import NoConvergenceError, StrideError
from ..core.model import get_model
from .spec import SweepSpec, load_spec

__all__ = ["run_sweep", "open_store", "SweepSummary", "StoreError", "chunk_shape", "chunk_regions",
           "compute_chunk", "verdict", "basin_spec", "ERROR_CODES", "MARGINAL_TOL"]

#: |ρ − 1| at or below this is the "marginal" verdict (the stability module's tolerance).
MARGINAL_TOL = 1e-9
#: Characters kept of an error message, a stop reason, a label.
MSG_LEN, LABEL_LEN = 240, 32
#: error_code → exception name (0: no error). Unlisted StrideError subclasses get "StrideError".
ERROR_CODES = ("", "ValueError", "NoConvergenceError",
               *[n for n in _errors.__all__
                 if isinstance(getattr(_errors, n), type) and issubclass(getattr(_errors, n), StrideError)])
#: Default cells per chunk (one dask task): a symmetric solve takes ≈ 3 ms, a map ≈ 0.3 ms, so a
#: chunk is ≈ 0.5-1 s of work against a few ms of scheduling and writing (measured in benchmarks/).
DEFAULT_CHUNK_CELLS = {"symmetric": 256, "fixed_touchdown": 128, "map": 2048, "family": 1, "basin": 16}
#: At most this many stability crossings are stored per family.
MAX_CROSSINGS = 16
STORE_VERSION = 1


class StoreError(RuntimeError):
    """A store that cannot be used for this sweep (another spec, locked, not a sweep store)."""


# -- the grid --------------------------------------------------------------------------------------
def chunk_shape(spec: SweepSpec) -> tuple[int, ...]:
    """Chunk shape over the axes: the last axes whole, then as much of the next as fits."""
    target = spec.option("chunk_cells") or DEFAULT_CHUNK_CELLS[spec.task]
    out = []
    size = 1
    for n in reversed(spec.shape):
        c = max(1, min(n, target // size))
        out.append(c)
        size *= c
    return tuple(reversed(out))


def chunk_regions(spec: SweepSpec) -> list[tuple[slice, ...]]:
    """The region (one slice per axis) of every chunk, in C order; its index is the chunk id."""
    cs = chunk_shape(spec)
    counts = [math.ceil(n / c) for n, c in zip(spec.shape, cs)]
    return [tuple(slice(i * c, min((i + 1) * c, n)) for i, c, n in zip(idx, cs, spec.shape))
            for idx in np.ndindex(*counts)] if spec.axes else [()]


# -- variables ----------------------------------------------------------------------------------------
def _schema(spec: SweepSpec) -> dict:
    """name → (extra dims, dtype, fill, attrs) of every data variable of the store."""
    f8, i4 = np.dtype("f8"), np.dtype("i4")
    lab, msg = np.dtype(f"<U{LABEL_LEN}"), np.dtype(f"<U{MSG_LEN}")
    nan = np.nan
    per = {
        "apex": (("state",), f8, nan, {"units": "SI (m, rad, m/s, rad/s)",
                                       "description": "apex state of the fixed point (map: the start apex)"}),
        "touchdown": (("leg",), f8, nan, {"units": "rad", "description": "touchdown angle per leg"}),
        "liftoff": (("leg",), f8, nan, {"units": "rad", "description": "lift-off angle per leg (Eq. 4.3)"}),
        "energy": ((), f8, nan, {"units": "J", "description": "apex energy (Eq. 4.9)"}),
        "stride_time": ((), f8, nan, {"units": "s"}),
        "x_advance": ((), f8, nan, {"units": "m"}),
        "sequence": ((), lab, "", {"description": "event-sequence label of the gait table ('' unnamed)"}),
        "eig_real": (("eig",), f8, nan, {"description": "eigenvalues of A = dP/dx (Eq. 4.8), real part"}),
        "eig_imag": (("eig",), f8, nan, {"description": "eigenvalues of A, imaginary part"}),
        "level_eig_real": (("eig",), f8, nan, {"description": "eigenvalues on the energy level (Eq. 4.10)"}),
        "level_eig_imag": (("eig",), f8, nan, {"description": "imaginary part of level_eig"}),
        "spectral_radius": ((), f8, nan, {"description": "largest |eigenvalue| without the energy one"}),
        "verdict": ((), lab, "", {"description": f"stable | unstable | marginal (|rho - 1| <= {MARGINAL_TOL})"}),
        "residual": ((), f8, nan, {"description": "max-norm residual of the scheme"}),
        "full_residual": ((), f8, nan, {"description": "max |P(x) - x|"}),
        "iterations": ((), i4, -1, {}),
        "evaluations": ((), i4, -1, {"description": "return-map evaluations"}),
    }
    if spec.task == "map":
        per["next_apex"] = (("state",), f8, nan, {"description": "P(x, u), Eq. (3.19)"})
        per["energy_drift"] = ((), f8, nan, {"description": "(E_end - E_start) / E_start"})
    out = {}
    if spec.task == "basin":
        out["outcome"] = ((), lab, "", {"description": "converged | survived | no_state | failure class "
                                                     "(StrideError subclass, InadmissibleState)"})
        out["strides"] = ((), i4, -1, {"description": "strides to converge / stride of the failure / "
                                                      "max_strides (survived); 0 for no_state"})
        out["start"] = (("state",), f8, nan, {"units": "SI (m, rad, m/s, rad/s)",
                                              "description": "start apex of the cell (on the energy level)"})
    elif spec.task == "family":
        for k, (dims, dt, fill, at) in per.items():
            out[k] = (("point",) + dims, dt, fill, at)
        out["n_points"] = ((), i4, -1, {"description": "points of the family"})
        out["stop_reason"] = ((), msg, "", {})
        out["n_crossings"] = ((), i4, -1, {"description": "stability boundaries found along the family"})
        out["crossing_thetadot"] = (("crossing",), f8, nan, {"units": "rad/s",
                                                             "description": "pitch rate where rho = 1"})
        out["crossing_kind"] = (("crossing",), lab, "", {"description": "fold | flip | neimark_sacker"})
        out["crossing_eig_real"] = (("crossing",), f8, nan, {"description": "critical eigenvalue, real part"})
        out["crossing_eig_imag"] = (("crossing",), f8, nan, {"description": "critical eigenvalue, imag part"})
        out["crossing_apex"] = (("crossing", "state"), f8, nan, {})
        out["crossing_touchdown"] = (("crossing", "leg"), f8, nan, {"units": "rad"})
        out["crossing_spectral_radius"] = (("crossing",), f8, nan, {})
        out["crossing_error"] = (("crossing",), msg, "", {})
    else:
        out.update(per)
    out["error_code"] = ((), np.dtype("i1"), -1, {"description": "0: none; see attrs error_codes"})
    out["error"] = ((), msg, "", {"description": "error message of a failed cell"})
    return out


def _dim_sizes(spec: SweepSpec) -> dict:
    m = get_model(spec.model)
    d = {"state": len(m.state_names), "leg": m.nlegs, "eig": len(m.state_names)}
    if spec.task == "family":
        d["point"] = spec.option("max_points")
        d["crossing"] = MAX_CROSSINGS
    return d


def _blank(spec: SweepSpec, block: tuple[int, ...]) -> dict:
    sizes = _dim_sizes(spec)
    return {k: np.full(block + tuple(sizes[d] for d in dims), fill, dtype=dt)
            for k, (dims, dt, fill, _) in _schema(spec).items()}


# -- worker side ------------------------------------------------------------------------------------
#: Per worker process: (model, params, tol) → ReturnMap, built once and reused across tasks.
_MAPS: dict = {}


def _returnmap(model: str, params, tol):
    key = (model, params, tol)
    P = _MAPS.get(key)
    if P is None:
        from ..core.returnmap import DEFAULT_TOL, ReturnMap
        P = _MAPS[key] = ReturnMap(model, params, tol=DEFAULT_TOL if tol is None else tol)
    return P


def verdict(report) -> str:
    """``report.verdict`` if the stability module provides one, else from the spectral radius:
    ``marginal`` if |ρ − 1| ≤ :data:`MARGINAL_TOL`, ``stable`` if ρ < 1, else ``unstable``."""
    v = getattr(report, "verdict", None)
    if v is not None:
        return str(v)
    rho = report.spectral_radius
    if abs(rho - 1.0) <= MARGINAL_TOL:
        return "marginal"
    return "stable" if rho < 1.0 else "unstable"


def error_code(exc: BaseException) -> int:
    """Index in :data:`ERROR_CODES` of the exception's class (or its nearest listed base)."""
    for cls in type(exc).__mro__:
        if cls.__name__ in ERROR_CODES:
            return ERROR_CODES.index(cls.__name__)
    return ERROR_CODES.index("ValueError")


def _put_eigs(out, key_prefix, idx, w):
    w = np.asarray(w, complex)
    out[key_prefix + "_real"][idx][: w.size] = w.real
    out[key_prefix + "_imag"][idx][: w.size] = w.imag


def _put_fixed_point(out, idx, fp):
    out["apex"][idx] = fp.state
    out["touchdown"][idx] = fp.touchdown
    out["liftoff"][idx] = fp.liftoff
    out["energy"][idx] = fp.energy
    out["stride_time"][idx] = fp.stride.stride_time
    out["x_advance"][idx] = fp.stride.x_advance
    out["sequence"][idx] = (fp.stride.label or "")[:LABEL_LEN]
    _put_eigs(out, "eig", idx, fp.stability.eigenvalues)
    _put_eigs(out, "level_eig", idx, fp.stability.eigenvalues_energy_level)
    out["spectral_radius"][idx] = fp.stability.spectral_radius
    out["verdict"][idx] = verdict(fp.stability)
    out["residual"][idx] = fp.residual
    out["full_residual"][idx] = fp.full_residual
    out["iterations"][idx] = fp.iterations
    out["evaluations"][idx] = fp.evaluations


#: Per worker process: spec digest → (BasinSpec, None) or (None, the exception of its design).
_BASINS: dict = {}


def basin_spec(spec: SweepSpec, P=None):
    """The :class:`~stridemap.control.basin.BasinSpec` of a basin sweep: the fixed point of ``[target]``
    (Newton on the fixed-touchdown scheme from it when ``solve_target``), the controller of the
    options designed there, the two axes, the energy level and the convergence settings."""
    from .. import control
    from ..solvers import fixedpoint
    from ..control.basin import BasinSpec
    from ..core.returnmap import DEFAULT_TOL
    if spec.task != "basin":
        raise ValueError(f"basin_spec needs a basin spec, got task {spec.task!r}")
    P = P or _returnmap(spec.model, spec.cell_params(()), spec.option("tol"))
    m = P.model
    t = dict(spec.target)
    x = np.array([t[n] for n in m.state_names])
    u = np.array([t[n] for n in m.input_names])
    if spec.option("solve_target"):
        fp = fixedpoint.fixed_touchdown(P, u, x, maxiter=spec.option("maxiter"))
        x, u = fp.state, fp.touchdown
    kind = spec.option("controller")
    if kind == "passive":
        c = None
    elif kind == "lqr":
        q, r = spec.option("q"), spec.option("r")
        c = control.lqr(P, x, u, Q=None if q is None else np.diag(q), R=None if r is None else np.diag(r))
    elif kind == "place":
        c = control.place(P, x, u, list(spec.option("poles")))
    else:
        c = control.DeadbeatController(x, u)
    energy = P.energy(x) if spec.option("energy_level") else None
    return BasinSpec(spec.model, P.params, tuple(x), tuple(u), axes=tuple(a.name for a in spec.axes),
                     controller=c, energy=energy, solve_for=spec.option("solve_for") if energy is not None else None,
                     max_strides=spec.option("max_strides"), tol=spec.option("converge_tol"),
                     map_tol=DEFAULT_TOL if spec.option("tol") is None else spec.option("tol"))


def _basin_of(spec: SweepSpec, P):
    key = spec.digest()
    got = _BASINS.get(key)
    if got is None:
        try:
            got = (basin_spec(spec, P), None)
        except (StrideError, NoConvergenceError, ValueError) as exc:
            got = (None, exc)
        _BASINS[key] = got
    if got[1] is not None:
        raise got[1]
    return got[0]


def _cell(spec: SweepSpec, P, inputs: dict, out: dict, idx, index=None):
    """Compute one cell into ``out[...][idx]`` (raises the cell's error)."""
    from ..solvers import fixedpoint
    m = P.model
    maxiter = spec.option("maxiter")
    if spec.task == "basin":
        from ..control.basin import BasinCell, run_cell
        bs = _basin_of(spec, P)
        r = run_cell(bs, BasinCell(int(index[0]), int(index[1]), inputs[bs.axes[0]], inputs[bs.axes[1]]))
        out["outcome"][idx] = r.outcome[:LABEL_LEN]
        out["strides"][idx] = r.strides
        if r.start is not None:
            out["start"][idx] = r.start
    elif spec.task == "symmetric":
        fp = fixedpoint.symmetric(P, inputs["y"], inputs["xdot"], inputs["thetadot"], maxiter=maxiter)
        _put_fixed_point(out, idx, fp)
    elif spec.task == "fixed_touchdown":
        x0 = [inputs[n] for n in m.state_names]
        u = [inputs[n] for n in m.input_names]
        pin = spec.option("pin")
        fp = fixedpoint.fixed_touchdown(P, u, x0, pin=None if pin is None else (pin, inputs[pin]),
                                        maxiter=maxiter)
        _put_fixed_point(out, idx, fp)
    elif spec.task == "map":
        from ..solvers.stability import analyse, energy_gradient
        x = [inputs[n] for n in m.state_names]
        u = [inputs[n] for n in m.input_names]
        s = P.evaluate(x, u, jacobian=True)
        st = analyse(s.A, energy_gradient(m.name, P.params, s.state), conservative=P.passive)
        out["apex"][idx] = s.state
        out["next_apex"][idx] = s.next
        out["touchdown"][idx] = s.touchdown
        out["liftoff"][idx] = s.liftoff
        out["energy"][idx] = s.energy_start
        out["energy_drift"][idx] = s.energy_drift
        out["stride_time"][idx] = s.stride_time
        out["x_advance"][idx] = s.x_advance
        out["sequence"][idx] = (s.label or "")[:LABEL_LEN]
        _put_eigs(out, "eig", idx, st.eigenvalues)
        _put_eigs(out, "level_eig", idx, st.eigenvalues_energy_level)
        out["spectral_radius"][idx] = st.spectral_radius
        out["full_residual"][idx] = float(np.max(np.abs(s.next - s.state)))
        out["iterations"][idx] = 0
        out["evaluations"][idx] = 1
    elif spec.task == "family":
        from ..solvers.continuation import symmetric_family
        fam = symmetric_family(P, inputs["y"], inputs["xdot"], thetadot_max=spec.option("thetadot_max"),
                               max_points=spec.option("max_points"), step=spec.option("step"),
                               step_max=max(spec.option("step"), spec.option("step_max")))
        for k, fp in enumerate(fam.points):
            _put_fixed_point(out, idx + (k,), fp)
        out["n_points"][idx] = len(fam.points)
        out["stop_reason"][idx] = fam.stop_reason[:MSG_LEN]
        if spec.option("boundaries"):
            from ..solvers.boundaries import stability_crossings
            cr = stability_crossings(P, fam)
            out["n_crossings"][idx] = len(cr)
            for k, c in enumerate(cr[:MAX_CROSSINGS]):
                j = idx + (k,)
                out["crossing_thetadot"][j] = c.thetadot
                out["crossing_kind"][j] = c.kind
                out["crossing_eig_real"][j] = c.eigenvalue.real
                out["crossing_eig_imag"][j] = c.eigenvalue.imag
                out["crossing_apex"][j] = c.state
                out["crossing_touchdown"][j] = c.touchdown
                out["crossing_spectral_radius"][j] = c.spectral_radius
                out["crossing_error"][j] = c.error[:MSG_LEN]
        else:
            out["n_crossings"][idx] = 0


def compute_chunk(spec: SweepSpec, chunk: int) -> dict:
    """Compute chunk ``chunk`` (an index into :func:`chunk_regions`): its arrays and statistics.

    Runs on a dask worker (or anywhere). Returns ``{"chunk", "arrays", "cells", "failures",
    "seconds", "pid"}``; a cell's StrideError / NoConvergenceError / ValueError is recorded in
    its ``error_code`` and ``error``, never raised.
    """
    region = chunk_regions(spec)[chunk]
    block = tuple(s.stop - s.start for s in region)
    out = _blank(spec, block)
    t0 = time.perf_counter()
    failures = 0
    for local in np.ndindex(*block):
        index = tuple(s.start + i for s, i in zip(region, local))
        try:
            params = spec.cell_params(index)
            P = _returnmap(spec.model, params, spec.option("tol"))
            _cell(spec, P, spec.cell_inputs(index), out, local, index)
            out["error_code"][local] = 0
        except (StrideError, NoConvergenceError, ValueError) as exc:
            # a failed cell is data: drop whatever part of it was filled, keep the error
            for k, (dims, dt, fill, _) in _schema(spec).items():
                if k not in ("error_code", "error"):
                    out[k][local] = fill
            out["error_code"][local] = error_code(exc)
            out["error"][local] = f"{type(exc).__name__}: {exc}"[:MSG_LEN]
            failures += 1
    return {"chunk": chunk, "arrays": out, "cells": int(np.prod(block, dtype=np.int64)),
            "failures": failures, "seconds": time.perf_counter() - t0, "pid": os.getpid()}


# -- the store ----------------------------------------------------------------------------------------
def _atomic_write(path: Path, data: bytes):
    """Write ``data`` to ``path`` atomically (:func:`stridemap.util.atomic.write_atomic`)."""
    write_atomic(path, data)


def _meta_dir(store: Path) -> Path:
    return store / ".sweep"


def _marker(store: Path, chunk: int) -> Path:
    return _meta_dir(store) / f"chunk-{chunk:06d}.json"


def _attrs(spec: SweepSpec) -> dict:
    return {"spec_sha256": spec.digest(), "spec": json.dumps(spec.normalized(), sort_keys=True),
            "model": spec.model, "task": spec.task, "chunk_shape": list(chunk_shape(spec)),
            "error_codes": json.dumps(dict(enumerate(ERROR_CODES))), "store_version": STORE_VERSION,
            "stridemap_sweep": "written by stridemap.sweeps.engine.run_sweep; chunks with a marker in .sweep/ are final"}


def _create_store(spec: SweepSpec, store: Path):
    """Metadata and coordinates of an empty store, made in a temporary directory and renamed."""
    import dask.array as da
    import xarray as xr
    m = get_model(spec.model)
    cs = chunk_shape(spec)
    sizes = _dim_sizes(spec)
    dims0 = tuple(a.name for a in spec.axes)
    data = {}
    for k, (dims, dt, fill, at) in _schema(spec).items():
        shape = spec.shape + tuple(sizes[d] for d in dims)
        chunks = cs + tuple(sizes[d] for d in dims)
        data[k] = xr.Variable(dims0 + dims, da.full(shape, fill, dtype=dt, chunks=chunks), attrs=at)
    coords = {a.name: xr.Variable((a.name,), np.array(a.values), attrs={
        "units": _units(a.name), "kind": a.kind}) for a in spec.axes}
    coords["state"] = np.array(m.state_names)
    coords["leg"] = np.array([leg or "leg" for leg in m.gait.legs])
    ds = xr.Dataset(data, coords=coords, attrs=_attrs(spec))
    store.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=store.parent, prefix=store.name + ".", suffix=".creating"))
    try:
        ds.to_zarr(tmp, compute=False, consolidated=False, zarr_format=2, mode="w")
        _meta_dir(tmp).mkdir()
        # an (empty) zarr group, so that zarr sees a known component; the markers live inside it
        _atomic_write(_meta_dir(tmp) / ".zgroup", b'{"zarr_format": 2}')
        _atomic_write(_meta_dir(tmp) / "spec.json", json.dumps(spec.normalized(), indent=1).encode())
        try:
            os.rename(tmp, store)   # atomic; fails if another process created the store meanwhile
        except OSError:
            if not store.exists():
                raise
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)


def _units(name: str) -> str:
    return {"y": "m", "xdot": "m/s", "theta": "rad", "thetadot": "rad/s", "m": "kg", "I": "kg m^2",
            "L": "m", "l0": "m", "k": "N/m", "k_b": "N/m", "k_f": "N/m", "b": "N s/m", "g": "m/s^2",
            "tau_b": "N m", "tau_f": "N m", "j": "1"}.get(name, "rad" if "angle" in name else "SI")


def _check_store(spec: SweepSpec, store: Path):
    import zarr
    try:
        g = zarr.open_group(str(store), mode="r", zarr_format=2)
        digest = g.attrs.get("spec_sha256")
    except Exception as exc:  # noqa: BLE001 - any failure to read means: not our store
        raise StoreError(f"{store} exists but is not a stridemap sweep store ({type(exc).__name__}: {exc}); "
                         f"choose another --store or remove it") from None
    if digest is None:
        raise StoreError(f"{store} is a zarr store without a sweep spec hash; choose another --store")
    if digest != spec.digest():
        raise StoreError(
            f"{store} was made from another spec (spec hash {digest[:12]}…, this spec {spec.digest()[:12]}…); "
            f"a store is resumed only by the same spec. Use another --store, or the original spec "
            f"(it is in {store}/.sweep/spec.json)")


@contextlib.contextmanager
def _lock(store: Path):
    """An exclusive lock on the store for this process (released by the OS if the process dies)."""
    path = _meta_dir(store) / "lock"
    fh = open(path, "a")
    try:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            raise StoreError(f"{store} is being written by another sweep (lock {path})") from None
        yield
    finally:
        fh.close()


def _write_chunk(store: Path, spec: SweepSpec, result: dict, arrays: dict, pool):
    """The chunk's region of every variable (in parallel threads: zarr's per-array cost is ≈ 2 ms),
    then its completion marker."""
    region = chunk_regions(spec)[result["chunk"]]
    list(pool.map(lambda kv: arrays[kv[0]].__setitem__(region, kv[1]), result["arrays"].items()))
    info = {k: result[k] for k in ("chunk", "cells", "failures", "seconds", "pid")}
    info["codes"] = np.bincount(result["arrays"]["error_code"].ravel().clip(0),
                                minlength=len(ERROR_CODES)).tolist()
    _atomic_write(_marker(store, result["chunk"]), json.dumps(info).encode())


def _done_chunks(store: Path, n: int) -> dict:
    out = {}
    for c in range(n):
        p = _marker(store, c)
        if p.exists():
            out[c] = json.loads(p.read_text())
    return out


def open_store(store):
    """The store as an :class:`xarray.Dataset` (lazy; ``.load()`` to read it)."""
    import xarray as xr
    return xr.open_zarr(str(store), consolidated=False, zarr_format=2)


# -- the client -----------------------------------------------------------------------------------------
@dataclass
class SweepSummary:
    """What a sweep did: cells in the grid, failed cells (by error name), chunks computed now
    and found already done, wall time [s], whether the store was already complete."""

    store: str
    cells: int
    failures: int
    chunks: int
    computed_chunks: int
    resumed_chunks: int
    seconds: float
    already_complete: bool = False
    failures_by_error: dict = field(default_factory=dict)
    verdicts: dict = field(default_factory=dict)
    cells_computed: int = 0
    outcomes: dict = field(default_factory=dict)

    def text(self) -> str:
        rate = (f", {self.cells_computed / self.seconds:.1f} cells/s" if self.seconds > 0 and self.computed_chunks
                else "")
        head = (f"sweep {self.store}: already complete, nothing recomputed" if self.already_complete else
                f"sweep {self.store}: {self.computed_chunks} chunks computed, {self.resumed_chunks} already done, "
                f"{self.seconds:.1f} s{rate}")
        lines = [head, f"  {self.cells} cells, {self.failures} failed"
                 + (" (" + ", ".join(f"{k}: {v}" for k, v in sorted(self.failures_by_error.items())) + ")"
                    if self.failures_by_error else "")]
        if self.verdicts:
            lines.append("  verdicts: " + ", ".join(f"{k}: {v}" for k, v in sorted(self.verdicts.items())))
        if self.outcomes:
            lines.append("  outcomes: " + ", ".join(f"{k}: {v}" for k, v in sorted(self.outcomes.items())))
        return "\n".join(lines)


def _default_workers() -> int:
    return len(os.sched_getaffinity(0))


def run_sweep(spec, store, *, scheduler: str | None = None, workers: int | None = None,
              local: bool = False, progress: bool = True, file=None) -> SweepSummary:
    """Run (or resume) a sweep into the zarr store ``store``; return a :class:`SweepSummary`.

    Parameters
    ----------
    spec: a :class:`~stridemap.sweeps.spec.SweepSpec`, or the path of a spec file.
    store: the zarr directory (created if missing; resumed if made by the same spec).
    scheduler: address of a running dask scheduler (``tcp://host:port``), used unchanged.
    workers: worker processes of the default LocalCluster (default: the usable cores,
        ``len(os.sched_getaffinity(0))``), one thread each; the cluster is closed at the end.
    local: compute in this process without dask (small sweeps, doctests).
    progress: show a tqdm bar (cells, failures, ETA) on ``file`` (default stderr).
    """
    if not isinstance(spec, SweepSpec):
        spec = load_spec(spec)
    store = Path(store)
    if scheduler is not None and workers is not None:
        raise ValueError("--workers sets the size of the local cluster; with --scheduler the cluster is "
                         "the one at that address: give one of them")
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise ValueError(f"workers must be a positive integer, got {workers!r}")
    file = sys.stderr if file is None else file
    t0 = time.perf_counter()
    if store.exists():
        _check_store(spec, store)
    else:
        _create_store(spec, store)
        _check_store(spec, store)
    regions = chunk_regions(spec)
    n = len(regions)
    complete = _meta_dir(store) / "complete.json"
    if complete.exists():
        info = json.loads(complete.read_text())
        return SweepSummary(str(store), spec.ncells, info["failures"], n, 0, n, 0.0, True,
                            info["failures_by_error"], info["verdicts"], outcomes=info.get("outcomes", {}))
    with _lock(store):
        import zarr
        from concurrent.futures import ThreadPoolExecutor
        group = zarr.open_group(str(store), mode="r+", zarr_format=2)
        arrays = {k: group[k] for k in _schema(spec)}
        pool = ThreadPoolExecutor(max_workers=8, thread_name_prefix="stridemap-sweep-write")
        done = _done_chunks(store, n)
        pending = [c for c in range(n) if c not in done]
        sizes = [int(np.prod([s.stop - s.start for s in r], dtype=np.int64)) for r in regions]
        bar = None
        if progress:
            from tqdm import tqdm
            bar = tqdm(total=spec.ncells, initial=sum(sizes[c] for c in done), unit="cell", desc="sweep",
                       file=file, dynamic_ncols=True, smoothing=0.1)
        failures = sum(d["failures"] for d in done.values())
        computed = 0

        def finished(result):
            nonlocal failures, computed
            _write_chunk(store, spec, result, arrays, pool)
            failures += result["failures"]
            computed += 1
            if bar is not None:
                bar.update(result["cells"])
                bar.set_postfix(failures=failures, refresh=False)

        try:
            if pending and local:
                for c in pending:
                    finished(compute_chunk(spec, c))
            elif pending:
                _run_dask(spec, pending, finished, scheduler, workers)
        finally:
            pool.shutdown()
            if bar is not None:
                bar.close()
        summary = _summarize(spec, store, n, computed, n - len(pending), time.perf_counter() - t0, group)
        summary.cells_computed = sum(sizes[c] for c in pending)
        _atomic_write(complete, json.dumps({"failures": summary.failures,
                                            "failures_by_error": summary.failures_by_error,
                                            "verdicts": summary.verdicts,
                                            "outcomes": summary.outcomes}).encode())
    return summary


def _run_dask(spec, pending, finished, scheduler, workers):
    from distributed import Client, LocalCluster, as_completed
    cluster = None
    try:
        if scheduler is None:
            cluster = LocalCluster(n_workers=workers or _default_workers(), threads_per_worker=1,
                                   processes=True, dashboard_address=None, host="127.0.0.1")
            client = Client(cluster)
        else:
            client = Client(scheduler)
        with client:
            key = spec.digest()[:16]
            futures = [client.submit(compute_chunk, spec, c, key=f"stridemap-sweep-{key}-{c}")
                       for c in pending]
            for fut in as_completed(futures):
                finished(fut.result())
                fut.release()
    finally:
        if cluster is not None:
            cluster.close()


def _summarize(spec, store, n, computed, resumed, seconds, group) -> SweepSummary:
    codes = np.asarray(group["error_code"][...]).ravel()
    by = {ERROR_CODES[c]: int(k) for c, k in enumerate(np.bincount(codes.clip(0), minlength=len(ERROR_CODES)))
          if c > 0 and k}
    ver = {}
    if "verdict" in group and spec.task != "family":
        vals, counts = np.unique(np.asarray(group["verdict"][...]).ravel(), return_counts=True)
        ver = {str(v): int(k) for v, k in zip(vals, counts) if v}
    outc = {}
    if spec.task == "basin":
        vals, counts = np.unique(np.asarray(group["outcome"][...]).ravel(), return_counts=True)
        outc = {str(v): int(k) for v, k in zip(vals, counts) if v}
    return SweepSummary(str(store), spec.ncells, int((codes > 0).sum()), n, computed, resumed, seconds,
                        False, by, ver, outcomes=outc)
