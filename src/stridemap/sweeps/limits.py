"""The bounds a sweep is held to, and the resources it needs, known from its spec before it runs.

A sweep's size follows from its spec alone: the grid has N = ∏ nᵢ cells (the axes' lengths), a
cell takes b bytes in the store (the task's store schema, :mod:`stridemap.sweeps.tasks`: Σ over
the variables of itemsize × the sizes of their per-cell dimensions), so the store holds N·b bytes
(uncompressed), and a worker holds one chunk of c cells at a time, the chunk's arrays and the copy
it sends to the client: 2·c·b bytes (:func:`estimate`). A spec is refused, with one line naming the
bound, before anything is allocated, any store is made or any cluster is started, when

* the grid has more than ``max_cells`` cells (default 1,000,000; checked on every range axis
  before its values are made, so ``num = 1000000000`` costs nothing);
* the store would exceed ``max_store_bytes`` (default 4 GiB, uncompressed);
* a worker's chunk would exceed ``max_worker_bytes`` (default 1 GiB; lower ``chunk_cells``);
* a ``family`` task asks for more than ``max_points`` points per family (default 10,000) or a
  ``step`` below ``min_step`` (default 1e-4, the continuation's smallest step);
* ``--workers`` asks for more local worker processes than ``max_workers`` (default
  :data:`WORKERS_PER_CPU` × ``os.cpu_count()``; no bound with ``--scheduler``, whose cluster is
  someone else's).

Every bound is raised (or lowered) the same way, in a ``[limits]`` table of the spec; the limits
are not part of the spec's hash (:meth:`SweepSpec.digest <stridemap.sweeps.spec.SweepSpec.digest>`),
so raising them does not make a store another spec's:

.. code-block:: toml

    [limits]
    max_cells = 20_000_000
    max_store_bytes = 32e9
    max_workers = 64

Example
-------
>>> from stridemap.sweeps.spec import parse_spec
>>> spec = parse_spec('''
... model = "scout2"
... task = "symmetric"
... [fixed]
... y = 0.35
... [axes]
... xdot = {start = 2.0, stop = 3.0, num = 100}
... thetadot_deg = [60, 120]
... ''')
>>> r = estimate(spec)
>>> r.cells, r.bytes_per_cell, r.store_bytes
(200, 1533, 306600)
>>> parse_spec('model = "scout2"\\ntask = "symmetric"\\n[fixed]\\ny = 0.35\\nthetadot = 1.0\\n'
...            '[axes]\\nxdot = {start = 2.0, stop = 3.0, num = 1000000000}\\n')
Traceback (most recent call last):
...
stridemap.sweeps.specerror.SpecError: spec line 7: axis xdot has 1000000000 values: more than the 1000000 ...
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass, fields

import numpy as np

from .specerror import SpecLines
from .tasks import get_task

__all__ = ["Limits", "Resources", "estimate", "check_resources", "check_workers", "parse_limits",
           "WORKERS_PER_CPU", "WORKING_COPIES"]

#: Default bound of ``--workers``: this many worker processes per CPU of the machine.
WORKERS_PER_CPU = 2
#: Copies of a chunk's arrays a worker holds at once: the arrays and their serialised copy.
WORKING_COPIES = 2


@dataclass(frozen=True)
class Limits:
    """The bounds of a sweep (a spec's ``[limits]`` table; the defaults are these field defaults).

    Attributes
    ----------
    max_cells: cells of the grid (the product of the axes' lengths).
    max_store_bytes: bytes of the store, uncompressed (cells × bytes per cell).
    max_worker_bytes: bytes a worker holds for one chunk (:data:`WORKING_COPIES` × chunk cells ×
        bytes per cell).
    max_workers: worker processes of a local cluster (None: :data:`WORKERS_PER_CPU` ×
        ``os.cpu_count()``).
    max_points: points of one family (the ``family`` task's ``max_points``).
    min_step: smallest first continuation step (the ``family`` task's ``step``).
    """

    max_cells: int = 1_000_000
    max_store_bytes: int = 4 * 2 ** 30
    max_worker_bytes: int = 2 ** 30
    max_workers: int | None = None
    max_points: int = 10_000
    min_step: float = 1e-4

    def workers(self) -> int:
        """The bound on local worker processes on this machine."""
        if self.max_workers is not None:
            return self.max_workers
        return WORKERS_PER_CPU * (os.cpu_count() or 1)


@dataclass(frozen=True)
class Resources:
    """What a sweep needs: ``cells`` of the grid, ``chunks``, ``chunk_cells`` (cells of the largest
    chunk), ``bytes_per_cell`` (store schema), ``store_bytes`` (uncompressed) and ``worker_bytes``
    (one chunk on a worker)."""

    cells: int
    chunks: int
    chunk_cells: int
    bytes_per_cell: int
    store_bytes: int
    worker_bytes: int


def parse_limits(table, where: SpecLines) -> Limits:
    """The :class:`Limits` of a spec's ``[limits]`` table (None: the defaults): positive integers
    (byte sizes may be written as floats, ``32e9``), ``min_step`` a positive number; an unknown key
    or a bad value is a :class:`~stridemap.sweeps.specerror.SpecError` at its line."""
    if table is None:
        return Limits()
    if not isinstance(table, dict):
        raise where.error("limits must be a table ([limits])", "limits")
    names = [f.name for f in fields(Limits)]
    out = {}
    for key, value in table.items():
        if key not in names:
            raise where.error(f"unknown limit {key!r} in [limits]; valid: {', '.join(names)}", "limits", key)
        number = isinstance(value, (int, float)) and not isinstance(value, bool)
        if key == "min_step":
            if not number or not (math.isfinite(value) and value > 0):
                raise where.error(f"[limits] min_step must be a positive number, got {value!r}", "limits", key)
            out[key] = float(value)
            continue
        if isinstance(value, float) and number and math.isfinite(value) and value == int(value):
            value = int(value)
        if not number or isinstance(value, float) or value < 1:
            raise where.error(f"[limits] {key} must be a positive integer, got {value!r}", "limits", key)
        out[key] = value
    return Limits(**out)


def _itemsize(dtype) -> int:
    return int(np.dtype(dtype).itemsize)


def estimate(spec) -> Resources:
    """The :class:`Resources` of a spec, from its grid, its chunk shape and its task's store schema
    (no array is made)."""
    task = get_task(spec.task)
    sizes = task.dim_sizes(spec)
    per_cell = sum(_itemsize(v.dtype) * math.prod(sizes[d] for d in v.dims)
                   for v in task.store_variables(spec).values())
    cells = math.prod(spec.shape)
    cs = spec.chunk_shape
    chunk = math.prod(cs)
    chunks = math.prod(math.ceil(n / c) for n, c in zip(spec.shape, cs))
    return Resources(cells, chunks, chunk, per_cell, cells * per_cell, WORKING_COPIES * chunk * per_cell)


def _size(n: int) -> str:
    """Bytes for a message: 1.5 GiB, 12 MiB, 300 B."""
    for unit, k in (("GiB", 2 ** 30), ("MiB", 2 ** 20), ("KiB", 2 ** 10)):
        if n >= k:
            return f"{n / k:.3g} {unit}"
    return f"{n} B"


def check_resources(spec, where: SpecLines | None = None) -> Resources:
    """The :class:`Resources` of ``spec`` if they are within its limits (``spec.limits``), else a
    :class:`~stridemap.sweeps.specerror.SpecError` naming the bound and how to raise it."""
    where = where or SpecLines(None, spec.source)
    lim = spec.limits
    cells = math.prod(spec.shape)
    if cells > lim.max_cells:
        axes = " x ".join(f"{a.name} {len(a)}" for a in spec.axes)
        raise where.at(f"the grid has {cells} cells ({axes}): more than the {lim.max_cells} a sweep may have; "
                       f"raise the bound with [limits] max_cells = ... in the spec", where.of("axes"))
    r = estimate(spec)
    if r.store_bytes > lim.max_store_bytes:
        raise where.at(f"the store would take {_size(r.store_bytes)} ({r.cells} cells x {r.bytes_per_cell} B, "
                       f"uncompressed): more than the {_size(lim.max_store_bytes)} of [limits] max_store_bytes; "
                       f"raise it in the spec, or sweep fewer cells", where.of("axes"))
    if r.worker_bytes > lim.max_worker_bytes:
        raise where.at(f"a chunk of {r.chunk_cells} cells takes {_size(r.worker_bytes)} on a worker: more than "
                       f"the {_size(lim.max_worker_bytes)} of [limits] max_worker_bytes; lower [options] "
                       f"chunk_cells, or raise the bound in the spec",
                       where.of("options", "chunk_cells") or where.of("axes"))
    return r


def check_workers(workers, limits: Limits) -> None:
    """ValueError if ``workers`` local worker processes exceed ``limits`` (:meth:`Limits.workers`).

    >>> check_workers(100000, Limits(max_workers=8))
    Traceback (most recent call last):
    ...
    ValueError: --workers 100000 is more than the 8 local worker processes allowed ([limits] max_workers); ...
    """
    bound = limits.workers()
    if workers is not None and workers > bound:
        how = ("[limits] max_workers" if limits.max_workers is not None else
               f"{WORKERS_PER_CPU} x the {os.cpu_count() or 1} CPUs of this machine")
        raise ValueError(f"--workers {workers} is more than the {bound} local worker processes allowed ({how}); "
                        f"give fewer, raise the bound with [limits] max_workers = ... in the spec, or use "
                        f"--scheduler ADDRESS of a running cluster")
