"""Parameter sweeps on dask.distributed into a resumable zarr store.

:func:`run_sweep` evaluates a :class:`~stridemap.sweeps.spec.SweepSpec` on every cell of
its grid and writes an :mod:`xarray` Dataset to a zarr store (zarr format 2):

* **coordinates** = the spec's axes (SI, rad), plus ``state`` (apex state names),
  ``leg`` and ``eig``; a family task adds ``point`` (points along θ̇) and
  ``crossing`` (stability boundaries located on the family);
* **variables** per cell, declared by the task (:mod:`stridemap.sweeps.tasks`, one class per task, whose
  docstrings give the details): ``apex`` (the apex state), ``touchdown``, ``liftoff`` (rad), ``energy`` [J]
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
(``OUT.zarr/.sweep/chunk-NNNNNN.json``, written to a temporary file and renamed) with the
chunk's ledger: the size and CRC-32 of every chunk file it wrote (:mod:`stridemap.sweeps.store`).
Started again after a kill at any moment (client or worker), the same command checks every
marked chunk against its ledger and recomputes the chunks without a marker and those whose files
are missing or damaged (their cells are counted in ``SweepSummary.cells_redone``); a completed
store (``.sweep/complete.json``) whose chunks are intact is never written again; a store made
from another spec (``attrs["spec_sha256"]``) is refused. :func:`open_store` checks the finished
chunks before it opens a store and names a damaged array and chunk in a :class:`StoreError`.

Each worker process keeps one :class:`~stridemap.core.returnmap.ReturnMap` per
(model, params, tol) in its map cache (:func:`stridemap.core.mapcache.shared_map`) and reuses it
across dask tasks; a chunk looks it up once per position along the parameter axes. The spec goes to
every worker once (``client.scatter``), with the generated module of a model that is not built in
(:mod:`stridemap.sweeps.model`); the store records the model's name and content hash
(``attrs["model"]``, ``attrs["model_sha256"]``) and is resumed only with the same model content.

Where: a small sweep (at most :data:`IN_PROCESS_CHUNKS` chunks of its task's default size) and
``workers=1`` run in this process, without dask, a writer thread writing each chunk while the next
is computed (:func:`runs_in_process`); otherwise a LocalCluster of ``workers`` processes or the
cluster at ``scheduler``. The store is the same, bit for bit, either way (only the markers'
timings and process ids differ), and so are its resume and its verification. The consolidated
metadata (``.zmetadata``) is written with the store and never changes afterwards (chunks change no
metadata), and the store's ledger restores it on a resume: ``xr.open_zarr`` opens a store without
a warning.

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
from .cluster import run_chunks
from .limits import check_workers
from .model import check_model_content, model_record
from .spec import SweepSpec, load_spec
from .store import (LEDGER_VERSION, StoreError, chunk_ledger, complete_path, file_record, marker_path, meta_dir,
                    read_json, read_layout, store_ledger, store_ledger_path, verify_store)
from .tasks import TASK_TYPES, get_task
from .tasks.base import MARGINAL_TOL, MSG_LEN, Cell, cell_map
from .tasks.basin import basin_spec
from .tasks.records import verdict
from .guesses import chunk_plan, repair_pass

__all__ = ["run_sweep", "runs_in_process", "IN_PROCESS_CHUNKS", "open_store", "SweepSummary", "StoreError", "chunk_shape", "chunk_regions",
           "compute_chunk", "store_schema", "verdict", "basin_spec", "error_code", "ERROR_CODES", "MARGINAL_TOL",
           "DEFAULT_CHUNK_CELLS"]

#: error_code → exception name (0: no error). Unlisted StrideError subclasses get "StrideError".
ERROR_CODES = ("", "ValueError", "NoConvergenceError",
               *[n for n in _errors.__all__
                 if isinstance(getattr(_errors, n), type) and issubclass(getattr(_errors, n), StrideError)])
#: Default cells per chunk (one dask task) of the built-in tasks (their ``chunk_cells``): a symmetric
#: solve takes ≈ 3 ms, a map ≈ 0.3 ms, so a chunk is ≈ 0.5-1 s of work against a few ms of
#: scheduling and writing (measured in benchmarks/).
DEFAULT_CHUNK_CELLS = {name: cls.chunk_cells for name, cls in TASK_TYPES.items()}
#: Store version 2: markers carry a ledger (:mod:`stridemap.sweeps.store`).
STORE_VERSION = LEDGER_VERSION


# -- the grid --------------------------------------------------------------------------------------
def chunk_shape(spec: SweepSpec) -> tuple[int, ...]:
    """Chunk shape over the axes: the last axes whole, then as much of the next as fits
    (:attr:`SweepSpec.chunk_shape <stridemap.sweeps.spec.SweepSpec.chunk_shape>`)."""
    return spec.chunk_shape


def chunk_regions(spec: SweepSpec) -> list[tuple[slice, ...]]:
    """The region (one slice per axis) of every chunk, in C order; its index is the chunk id."""
    cs = chunk_shape(spec)
    counts = [math.ceil(n / c) for n, c in zip(spec.shape, cs)]
    return [tuple(slice(i * c, min((i + 1) * c, n)) for i, c, n in zip(idx, cs, spec.shape))
            for idx in np.ndindex(*counts)] if spec.axes else [()]


# -- variables ----------------------------------------------------------------------------------------
def store_schema(spec: SweepSpec) -> dict:
    """name → :class:`~stridemap.sweeps.tasks.base.StoreVariable` of every data variable of the store
    (the task's variables, then ``error_code`` and ``error``). A fixed-point cell's ``status`` says
    why it failed (its ``description`` lists them: :data:`stridemap.sweeps.guesses.STATUSES`).

    >>> from stridemap.sweeps.spec import parse_spec
    >>> spec = parse_spec('model = "slip"\\ntask = "fixed_touchdown"\\n[fixed]\\ny = 1.0\\nxdot = 5.0\\n'
    ...                   'touchdown_angle_deg = 22\\n')
    >>> print(store_schema(spec)["status"].attrs["description"].replace("; ", "\\n"))  # doctest: +ELLIPSIS
    solved: a fixed point was found
    newton_failed: Newton did not converge from any guess tried (a fixed point may exist)
    no_fixed_point: a scan of the cell's level found no fixed point ...
    stride_failed: ...
    invalid: ...
    """
    return get_task(spec.task).store_variables(spec)


def _blank(spec: SweepSpec, block: tuple[int, ...]) -> dict:
    sizes = get_task(spec.task).dim_sizes(spec)
    return {k: np.full(block + tuple(sizes[d] for d in v.dims), v.fill, dtype=v.dtype)
            for k, v in store_schema(spec).items()}


# -- worker side ------------------------------------------------------------------------------------
def error_code(exc: BaseException) -> int:
    """Index in :data:`ERROR_CODES` of the exception's class (or its nearest listed base)."""
    for cls in type(exc).__mro__:
        if cls.__name__ in ERROR_CODES:
            return ERROR_CODES.index(cls.__name__)
    return ERROR_CODES.index("ValueError")


def compute_chunk(spec: SweepSpec, chunk: int, seeds: dict | None = None, previous: dict | None = None) -> dict:
    """Compute chunk ``chunk`` (an index into :func:`chunk_regions`): its arrays and statistics.

    Runs on a dask worker (or anywhere). Returns ``{"chunk", "arrays", "cells", "failures",
    "seconds", "pid"}``; a cell's StrideError / NoConvergenceError / ValueError is recorded in
    its ``error_code``, ``error`` and the task's failure record, never raised. A task that
    continues from solved neighbours (:mod:`stridemap.sweeps.guesses`) gets the cells solved
    before it and ``seeds`` (grid index → record of solved cells outside the chunk); with
    ``previous`` (the chunk's arrays from the store: the repair pass) only its retryable failed
    cells are computed again.
    """
    region = chunk_regions(spec)[chunk]
    block = tuple(s.stop - s.start for s in region)
    task = get_task(spec.task)
    out = _blank(spec, block) if previous is None else {k: np.array(v) for k, v in previous.items()}
    blank = _blank(spec, (1,) * len(block))
    t0 = time.perf_counter()
    cells = [tuple(s.start + i for s, i in zip(region, local)) for local in np.ndindex(*block)]
    continues = task.continues(spec)
    plan = chunk_plan(task, cells, region, out, seeds, previous is not None)
    # the cells of a chunk share their parameters along the input axes: one parameter dataclass and
    # one map lookup per distinct parameter-axis position (the same objects a lookup per cell gives)
    param_axes = [k for k, a in enumerate(spec.axes) if a.kind == "param"]
    maps = {}
    for index in (plan if continues or previous is not None else cells):
        local = tuple(i - s.start for s, i in zip(region, index))
        try:
            pkey = tuple(index[k] for k in param_axes)
            P = maps.get(pkey)
            if P is None:
                P = maps[pkey] = cell_map(spec, spec.cell_params(index))
            record = task.compute(Cell(spec, index, spec.cell_inputs(index), P, plan.solved if continues else {}))
        except (StrideError, NoConvergenceError, ValueError) as exc:
            # a failed cell is data: its variables stay at their fill values, its error is kept
            out["error_code"][local] = error_code(exc)
            out["error"][local] = f"{type(exc).__name__}: {exc}"[:MSG_LEN]
            for k, v in task.failure_record(exc).items():
                out[k][local] = v
            if continues:
                plan.failed(index, task.retryable(exc))
        else:
            if out["error_code"][local] > 0:    # a cell tried again: nothing of its failure is left
                for k, v in blank.items():
                    out[k][local] = v[(0,) * len(block)]
            for k, v in record.items():
                out[k][local] = v
            out["error_code"][local] = 0
            if continues:
                plan.done(index, record)
    failures = int((out["error_code"] > 0).sum())
    return {"chunk": chunk, "arrays": out, "cells": int(np.prod(block, dtype=np.int64)),
            "failures": failures, "seconds": time.perf_counter() - t0, "pid": os.getpid()}


# -- the store ----------------------------------------------------------------------------------------
def _atomic_write(path: Path, data: bytes):
    """Write ``data`` to ``path`` atomically (:func:`stridemap.util.atomic.write_atomic`)."""
    write_atomic(path, data)


def _attrs(spec: SweepSpec) -> dict:
    return {"spec_sha256": spec.digest(), "spec": json.dumps(spec.normalized(), sort_keys=True),
            **model_record(spec.model), "task": spec.task, "chunk_shape": list(chunk_shape(spec)),
            "error_codes": json.dumps(dict(enumerate(ERROR_CODES))), "store_version": STORE_VERSION,
            "stridemap_sweep": "written by stridemap.sweeps.engine.run_sweep; chunks with a marker in .sweep/ are final"}


def _create_store(spec: SweepSpec, store: Path):
    """Metadata and coordinates of an empty store, made in a temporary directory and renamed."""
    import dask.array as da
    import xarray as xr
    m = get_model(spec.model)
    cs = chunk_shape(spec)
    sizes = get_task(spec.task).dim_sizes(spec)
    dims0 = tuple(a.name for a in spec.axes)
    data = {}
    for k, v in store_schema(spec).items():
        shape = spec.shape + tuple(sizes[d] for d in v.dims)
        chunks = cs + tuple(sizes[d] for d in v.dims)
        data[k] = xr.Variable(dims0 + v.dims, da.full(shape, v.fill, dtype=v.dtype, chunks=chunks), attrs=v.attrs)
    coords = {a.name: xr.Variable((a.name,), np.array(a.values), attrs={
        "units": _units(a.name), "kind": a.kind}) for a in spec.axes}
    coords["state"] = np.array(m.state_names)
    coords["leg"] = np.array([leg or "leg" for leg in m.gait.legs])
    ds = xr.Dataset(data, coords=coords, attrs=_attrs(spec))
    store.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=store.parent, prefix=store.name + ".", suffix=".creating"))
    try:
        # consolidated metadata (.zmetadata), so that xr.open_zarr opens the store without a warning; the
        # engine itself reads the arrays' own metadata (use_consolidated=False), which the ledger checks
        ds.to_zarr(tmp, compute=False, consolidated=True, zarr_format=2, mode="w")
        meta_dir(tmp).mkdir()
        # an (empty) zarr group, so that zarr sees a known component; the markers live inside it
        _atomic_write(meta_dir(tmp) / ".zgroup", b'{"zarr_format": 2}')
        _atomic_write(meta_dir(tmp) / "spec.json", json.dumps(spec.normalized(), indent=1).encode())
        _atomic_write(store_ledger_path(tmp), json.dumps(store_ledger(tmp)).encode())
        try:
            os.rename(tmp, store)   # atomic; fails if another process created the store meanwhile
        except OSError:
            if not store.exists():
                raise
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)


def _repair_store_files(spec: SweepSpec, store: Path):
    """Rewrite the files made with the store (metadata, coordinates, their ledger) that differ from a
    fresh store of the same spec (which has the same bytes); chunk files and markers are left alone."""
    scratch = Path(tempfile.mkdtemp(dir=store.parent, prefix=store.name + ".", suffix=".repair"))
    try:
        fresh = scratch / "fresh.zarr"
        _create_store(spec, fresh)
        for key, rec in json.loads(store_ledger_path(fresh).read_bytes()).items():
            if file_record(store / key) != rec:
                (store / key).parent.mkdir(parents=True, exist_ok=True)
                _atomic_write(store / key, (fresh / key).read_bytes())
        if read_json(store_ledger_path(store)) != read_json(store_ledger_path(fresh)):
            _atomic_write(store_ledger_path(store), store_ledger_path(fresh).read_bytes())
    finally:
        shutil.rmtree(scratch, ignore_errors=True)


def _units(name: str) -> str:
    return {"y": "m", "xdot": "m/s", "theta": "rad", "thetadot": "rad/s", "m": "kg", "I": "kg m^2",
            "L": "m", "l0": "m", "k": "N/m", "k_b": "N/m", "k_f": "N/m", "b": "N s/m", "g": "m/s^2",
            "tau_b": "N m", "tau_f": "N m", "j": "1"}.get(name, "rad" if "angle" in name else "SI")


def _check_store(spec: SweepSpec, store: Path):
    import zarr
    try:
        g = zarr.open_group(str(store), mode="r", zarr_format=2, use_consolidated=False)
        digest = g.attrs.get("spec_sha256")
    except Exception as exc:  # noqa: BLE001 - any failure to read means: not our store
        raise StoreError(f"{store} exists but is not a stridemap sweep store ({type(exc).__name__}: {exc}); "
                         f"choose another --store or remove it") from None
    if digest is None:
        raise StoreError(f"{store} is a zarr store without a sweep spec hash; choose another --store")
    other_model = check_model_content(dict(g.attrs), spec.model)
    if other_model:
        raise StoreError(f"{store} {other_model}")
    if digest != spec.digest():
        raise StoreError(
            f"{store} was made from another spec (spec hash {digest[:12]}…, this spec {spec.digest()[:12]}…); "
            f"a store is resumed only by the same spec. Use another --store, or the original spec "
            f"(it is in {store}/.sweep/spec.json)")


@contextlib.contextmanager
def _lock(store: Path):
    """An exclusive lock on the store for this process (released by the OS if the process dies)."""
    path = meta_dir(store) / "lock"
    fh = open(path, "a")
    try:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            raise StoreError(f"{store} is being written by another sweep (lock {path})") from None
        yield
    finally:
        fh.close()


def _write_chunk(store: Path, spec: SweepSpec, result: dict, arrays: dict, pool, layout=None):
    """The chunk's region of every variable (in parallel threads: zarr's per-array cost is ≈ 2 ms),
    then its completion marker with the ledger of the files just written (``layout``: the store's
    :class:`~stridemap.sweeps.store.ChunkLayout`, read from the store if not given)."""
    region = chunk_regions(spec)[result["chunk"]]
    list(pool.map(lambda kv: arrays[kv[0]].__setitem__(region, kv[1]), result["arrays"].items()))
    info = {k: result[k] for k in ("chunk", "cells", "failures", "seconds", "pid")}
    info["codes"] = np.bincount(result["arrays"]["error_code"].ravel().clip(0),
                                minlength=len(ERROR_CODES)).tolist()
    info["ledger"] = chunk_ledger(store, layout or read_layout(store), result["chunk"])
    _atomic_write(marker_path(store, result["chunk"]), json.dumps(info).encode())


def open_store(store, *, verify: bool = True):
    """The store as an :class:`xarray.Dataset` (lazy; ``.load()`` to read it).

    With ``verify`` (default) every finished chunk of a sweep store is first checked against its
    ledger (:func:`stridemap.sweeps.store.verify_store`; reads each chunk file once, decompresses
    nothing): damage raises :class:`StoreError` naming the array and the chunk, instead of an
    error deep in zarr or silent fill values. Chunks not computed yet read as fill values.
    """
    import xarray as xr
    if verify and meta_dir(Path(store)).is_dir():
        report = verify_store(store)
        if report.damage:
            d = report.damage[0]
            more = f" (and {len(report.damage) - 1} more damaged files)" if len(report.damage) > 1 else ""
            raise StoreError(f"{store}: damaged sweep store: array {d.array}, {d.line()}{more}; "
                             f"`stridemap sweep --verify {store}` lists them, running the same sweep again "
                             f"recomputes them")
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
    #: chunks (and their cells) recomputed because their files were missing or damaged
    redone_chunks: int = 0
    cells_redone: int = 0
    #: fixed-point tasks: cells by status, and the failed cells the repair pass solved
    statuses: dict = field(default_factory=dict)
    cells_repaired: int = 0

    def text(self) -> str:
        rate = (f", {self.cells_computed / self.seconds:.1f} cells/s" if self.seconds > 0 and self.computed_chunks
                else "")
        head = (f"sweep {self.store}: already complete, nothing recomputed" if self.already_complete else
                f"sweep {self.store}: {self.computed_chunks} chunks computed, {self.resumed_chunks} already done, "
                f"{self.seconds:.1f} s{rate}"
                + (f", {self.cells_redone} cells redone ({self.redone_chunks} damaged or missing chunks)"
                   if self.redone_chunks else ""))
        lines = [head, f"  {self.cells} cells, {self.failures} failed"
                 + (" (" + ", ".join(f"{k}: {v}" for k, v in sorted(self.failures_by_error.items())) + ")"
                    if self.failures_by_error else "")]
        if self.verdicts:
            lines.append("  verdicts: " + ", ".join(f"{k}: {v}" for k, v in sorted(self.verdicts.items())))
        if self.outcomes:
            lines.append("  outcomes: " + ", ".join(f"{k}: {v}" for k, v in sorted(self.outcomes.items())))
        if self.statuses:
            lines.append("  statuses: " + ", ".join(f"{k}: {v}" for k, v in sorted(self.statuses.items()))
                         + (f" ({self.cells_repaired} solved by the repair pass)" if self.cells_repaired else ""))
        return "\n".join(lines)


def _default_workers() -> int:
    return len(os.sched_getaffinity(0))


#: A sweep of at most this many chunks of its task's default size (:data:`DEFAULT_CHUNK_CELLS`, each
#: ≈ 0.5-1 s of work) runs in this process unless ``workers`` or ``scheduler`` says otherwise: starting
#: a LocalCluster (≈ 1-2 s, and each worker loads its model's compiled code) would cost more than the
#: second core saves (measured in ``benchmarks/sweep_speed.py``).
IN_PROCESS_CHUNKS = 4


def runs_in_process(spec: SweepSpec, *, workers: int | None = None, scheduler: str | None = None) -> bool:
    """Whether :func:`run_sweep` computes ``spec`` in this process, without dask: without a
    ``scheduler``, for ``workers=1`` (one worker process: this one), and by default (``workers`` None)
    on a machine with one usable core or for a sweep of at most :data:`IN_PROCESS_CHUNKS` default chunks.

    >>> from stridemap.sweeps.spec import parse_spec
    >>> small = parse_spec('model = "slip"\\ntask = "map"\\n[fixed]\\ny = 1.0\\ntouchdown_angle_deg = 26\\n'
    ...                    '[axes]\\nxdot = [4.0, 5.0]\\n')
    >>> runs_in_process(small), runs_in_process(small, workers=2), runs_in_process(small, workers=1)
    (True, False, True)
    """
    if scheduler is not None:
        return False
    if workers is not None:
        return workers == 1
    default = get_task(spec.task).chunk_cells
    return _default_workers() == 1 or spec.ncells <= IN_PROCESS_CHUNKS * default


def run_sweep(spec, store, *, scheduler: str | None = None, workers: int | None = None,
              local: bool = False, progress: bool = True, file=None) -> SweepSummary:
    """Run (or resume) a sweep into the zarr store ``store``; return a :class:`SweepSummary`.

    Parameters
    ----------
    spec: a :class:`~stridemap.sweeps.spec.SweepSpec`, or the path of a spec file.
    store: the zarr directory (created if missing; resumed if made by the same spec).
    scheduler: address of a running dask scheduler (``tcp://host:port``), used unchanged.
    workers: worker processes (default: the usable cores, ``len(os.sched_getaffinity(0))``; at most
        the spec's ``[limits] max_workers``, :class:`~stridemap.sweeps.limits.Limits`): more than one
        is a LocalCluster of single-threaded processes, closed at the end; one is this process, without
        a cluster (:func:`runs_in_process`); by default a small sweep also runs in this process.
    local: compute in this process without dask, whatever its size (doctests, tests).
    progress: show a tqdm bar (cells, failures, ETA) on ``file`` (default stderr); none if that
        stream is closed (e.g. ``2>&-``).

    The store, its resume and its results are the same, bit for bit, in this process and on any
    cluster. The bounds are checked before anything is made: the spec's resources when it is parsed
    (:func:`stridemap.sweeps.limits.check_resources`), ``workers`` here. The local cluster's worker
    processes ignore SIGINT: a Ctrl-C reaches only this process, whose KeyboardInterrupt closes the
    cluster quietly (dask's log messages of the shutdown are silenced) and propagates; the chunks
    finished before it keep their markers, so the same call resumes the store.
    """
    if not isinstance(spec, SweepSpec):
        spec = load_spec(spec)
    store = Path(store)
    if scheduler is not None and workers is not None:
        raise ValueError("--workers sets the size of the local cluster; with --scheduler the cluster is "
                         "the one at that address: give one of them")
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise ValueError(f"workers must be a positive integer, got {workers!r}")
    if scheduler is None and not local:
        check_workers(workers, spec.limits)
    _open_standard_streams()
    file = sys.stderr if file is None else file
    progress = progress and _writable(file)
    t0 = time.perf_counter()
    if store.exists():
        _check_store(spec, store)
    else:
        _create_store(spec, store)
        _check_store(spec, store)
    regions = chunk_regions(spec)
    n = len(regions)
    complete = complete_path(store)
    layout = read_layout(store)
    report = verify_store(store)
    if report.complete and not report.damage and not report.pending:
        # the numbers are read from the (verified) data, not from the completion record, which is no checksum
        import zarr
        done = _summarize(spec, store, n, 0, n, 0.0,
                          zarr.open_group(str(store), mode="r", zarr_format=2, use_consolidated=False))
        done.already_complete = True
        return done
    with _lock(store):
        import zarr
        from concurrent.futures import ThreadPoolExecutor
        report = verify_store(store)     # again: now that this process holds the lock
        if any(d.chunk < 0 for d in report.damage):     # metadata or coordinates: rewritten as made
            _repair_store_files(spec, store)
            layout = read_layout(store)
            report = verify_store(store)
        group = zarr.open_group(str(store), mode="r+", zarr_format=2, use_consolidated=False)
        lost = [k for k in store_schema(spec) if k not in group]
        if lost:
            raise StoreError(f"{store}: the arrays {', '.join(lost)} are missing (deleted?); the store cannot be "
                             f"resumed: run the sweep into a new --store")
        arrays = {k: group[k] for k in store_schema(spec)}
        pool = ThreadPoolExecutor(max_workers=8, thread_name_prefix="stridemap-sweep-write")
        done = {c: read_json(marker_path(store, c)) or {} for c in report.intact}
        redo = list(report.damaged)
        pending = [c for c in range(n) if c not in done]
        if pending:     # the store is no longer complete: first its record goes, then the damaged markers
            complete.unlink(missing_ok=True)
            for c in redo:
                marker_path(store, c).unlink(missing_ok=True)
        sizes = [int(np.prod([s.stop - s.start for s in r], dtype=np.int64)) for r in regions]
        bar = None
        if progress:
            from tqdm import tqdm
            bar = tqdm(total=spec.ncells, initial=sum(sizes[c] for c in done), unit="cell", desc="sweep",
                       file=file, dynamic_ncols=True, smoothing=0.1)
        failures = sum(d["failures"] if isinstance(d.get("failures"), int) else 0 for d in done.values())
        computed = 0

        def finished(result):
            nonlocal failures, computed
            _write_chunk(store, spec, result, arrays, pool, layout)
            failures += result["failures"]
            computed += 1
            if bar is not None:
                bar.update(result["cells"])
                bar.set_postfix(failures=failures, refresh=False)

        try:
            if pending and (local or runs_in_process(spec, workers=workers, scheduler=scheduler)):
                _compute_here(spec, pending, finished)
            elif pending:
                run_chunks(compute_chunk, spec, pending, finished, scheduler=scheduler,
                           workers=workers or _default_workers())
            def rewrite(result):        # a repaired chunk: its marker counts both computations' time
                result["seconds"] += (read_json(marker_path(store, result["chunk"])) or {}).get("seconds", 0.0)
                _write_chunk(store, spec, result, arrays, pool, layout)

            repaired = repair_pass(spec, get_task(spec.task), regions, arrays, compute_chunk, rewrite)
        finally:
            pool.shutdown()
            if bar is not None:
                bar.close()
        summary = _summarize(spec, store, n, computed, n - len(pending), time.perf_counter() - t0, group)
        summary.cells_computed = sum(sizes[c] for c in pending)
        summary.redone_chunks, summary.cells_redone = len(redo), sum(sizes[c] for c in redo)
        summary.cells_repaired = repaired
        _atomic_write(complete, json.dumps({"failures": summary.failures,
                                            "failures_by_error": summary.failures_by_error,
                                            "verdicts": summary.verdicts,
                                            "outcomes": summary.outcomes}).encode())
    return summary


def _compute_here(spec: SweepSpec, chunks, finished):
    """Compute ``chunks`` in this process, in order; each result is passed to ``finished`` (which writes
    it) in one writer thread while the next chunk is computed, in the order of ``chunks``. On an error
    or an interrupt the chunks already computed are still written (their markers kept), then it raises."""
    from concurrent.futures import ThreadPoolExecutor
    with ThreadPoolExecutor(max_workers=1, thread_name_prefix="stridemap-sweep-finish") as writer:
        last = None
        try:
            for c in chunks:
                result = compute_chunk(spec, c)
                if last is not None:
                    last.result()       # one chunk in writing at a time (and its error raised here)
                last = writer.submit(finished, result)
        finally:
            if last is not None:
                last.result()


def _open_standard_streams():
    """Open /dev/null on a closed stdin, stdout or stderr file descriptor (``2>&-``), before any
    file of the store is opened: else the next file opened would get that number, and the worker
    processes, which inherit it as their stderr, would write their messages into it."""
    for fd in (0, 1, 2):
        try:
            os.fstat(fd)
        except OSError:
            got = os.open(os.devnull, os.O_RDWR)      # the lowest free descriptor: ``fd``
            if got != fd:
                os.dup2(got, fd)
                os.close(got)


def _writable(file) -> bool:
    """Whether ``file`` is an open stream (not None, not closed)."""
    return file is not None and not getattr(file, "closed", False) and hasattr(file, "write")


def _summarize(spec, store, n, computed, resumed, seconds, group) -> SweepSummary:
    codes = np.asarray(group["error_code"][...]).ravel()
    by = {ERROR_CODES[c]: int(k) for c, k in enumerate(np.bincount(codes.clip(0), minlength=len(ERROR_CODES)))
          if c > 0 and k}
    tally = {}
    for name, var in get_task(spec.task).tallies.items():   # e.g. verdicts: the non-empty values of verdict
        vals, counts = np.unique(np.asarray(group[var][...]).ravel(), return_counts=True)
        tally[name] = {str(v): int(k) for v, k in zip(vals, counts) if v}
    return SweepSummary(str(store), spec.ncells, int((codes > 0).sum()), n, computed, resumed, seconds,
                        False, by, tally.get("verdicts", {}), outcomes=tally.get("outcomes", {}),
                        statuses=tally.get("statuses", {}))
