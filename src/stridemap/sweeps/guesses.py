"""Where a fixed-point cell's Newton starts: the guess strategies of the sweep tasks.

A fixed point is found by Newton's method, which converges only from a guess close enough to
it. Over a grid the fixed point moves continuously with the inputs and parameters (away from
folds), so the fixed point of a neighbouring cell is a good guess. The option ``guess`` of the
fixed-point tasks (:mod:`stridemap.sweeps.tasks.fixedpoints`, :mod:`~stridemap.sweeps.tasks.family`)
chooses:

* ``continue`` (the default): a cell may start from the fixed point of the *nearest solved cell* —
  nearest in grid steps, |i − j|₁ over the axes, ties to the first in C order — among the cells
  solved so far in the chunk (each task says in which order it tries that guess and its own; a
  cell with no solved cell yet has only its own). The cells of a chunk are solved in C order (each
  cell after the first has a grid neighbour before it), then failed cells are tried again while a
  neighbour of theirs has been solved since their last try (:class:`CellPlan`). After every
  chunk is done, a **repair pass** (:func:`repair_pass`) tries the failed
  cells that have a solved neighbour in *another* chunk of the store, from it, in rounds until no
  cell is gained (:func:`repair_seeds`); it runs on resume too, so an interrupted repair is
  finished by the same command;
* ``scan`` (``fixed_touchdown``): every fixed point on the cell's pinned level
  (:func:`stridemap.solvers.scan.scan_level`), the one nearest the cell's guess kept;
* ``fixed``: every cell from its own guess (the cell's apex state, or the scheme's default):
  independent cells, the results of earlier versions bit for bit.

What each task does with the guess, and which failures are tried again (:data:`RETRY_STATUSES`:
a Newton that did not converge, a stride of the guess that failed; never ``no_fixed_point`` or
an invalid input), is in the tasks' docstrings.

Example
-------
>>> solved = {(0, 0): "a", (2, 3): "b"}
>>> nearest_solved((1, 3), solved)
'b'
>>> nearest_solved((1, 1), solved), nearest_solved((0, 0), {})
('a', None)
>>> plan = CellPlan([(0,), (1,), (2,)], {})
>>> for i in plan:
...     plan.failed(i, retry=True) if i == (0,) else plan.done(i, "x")
>>> plan.tries        # cell 0 failed with no solved neighbour; tried again once cell 1 was solved
[(0,), (1,), (2,), (0,)]
"""
from __future__ import annotations

from itertools import product

import numpy as np

__all__ = ["GUESSES", "RETRY_STATUSES", "STATUSES", "CellPlan", "nearest_solved", "neighbours", "repair_seeds",
           "chunk_plan", "repair_pass"]

#: The guess strategies of the fixed-point tasks (module docstring).
GUESSES = ("continue", "scan", "fixed")

#: The statuses of a fixed-point cell (the store variable ``status``).
STATUSES = {
    "solved": "a fixed point was found",
    "newton_failed": "Newton did not converge from any guess tried (a fixed point may exist)",
    "no_fixed_point": "a scan of the cell's level found no fixed point (two-state section: none on the level "
                      "in the scanned range; more states: none from the scan's line)",
    "stride_failed": "a stride of the guess left the gait (StrideError) and no other guess converged",
    "invalid": "the cell's input is outside the model's admissible region (ValueError)",
}

#: Statuses whose cells the continuation tries again from a newly solved neighbour.
RETRY_STATUSES = ("newton_failed", "stride_failed")


def nearest_solved(index, solved: dict):
    """The value of ``solved`` (grid index → record) at the index nearest ``index`` in grid steps
    (the L1 distance; ties to the smallest index), or None if ``solved`` is empty."""
    if not solved:
        return None
    index = tuple(int(a) for a in index)
    best = min(solved, key=lambda j: (sum(abs(int(a) - b) for a, b in zip(j, index)), tuple(j)))
    return solved[best]


def neighbours(index, shape) -> list:
    """The grid neighbours of ``index`` (every index at most one step away on each axis, itself
    excluded) inside a grid of ``shape``."""
    out = []
    for d in product((-1, 0, 1), repeat=len(index)):
        j = tuple(a + b for a, b in zip(index, d))
        if any(d) and all(0 <= a < n for a, n in zip(j, shape)):
            out.append(j)
    return out


class CellPlan:
    """The order in which a chunk's cells are computed under ``guess = "continue"``.

    Iterating yields the ``cells`` (grid indices) in order, then each cell that failed with a
    retryable status again as long as one of its grid neighbours has been solved since its last try
    (the neighbours in ``solved`` — the seeds — count as solved before the first try); the cells
    ``retry`` (failed earlier: the repair pass) are tried once after the ``cells``, then likewise. The caller
    reports every try with :meth:`done` (its record, kept in :attr:`solved` for the next guesses)
    or :meth:`failed`. ``tries`` lists every index yielded.
    """

    def __init__(self, cells, solved: dict, retry=()):
        self.cells = [tuple(c) for c in cells]
        self.solved = dict(solved)
        self.tries = []
        # failed cell → solved neighbours at its last try (``retry``: failed before, tried once at least)
        self._waiting = {tuple(c): -1 for c in retry}

    def _solved_near(self, index) -> int:
        return sum(1 for j in self.solved if j != index and max(abs(a - b) for a, b in zip(j, index)) <= 1)

    def __iter__(self):
        for c in self.cells:
            self.tries.append(c)
            yield c
        while True:
            again = [c for c, n in self._waiting.items() if self._solved_near(c) > n]
            if not again:
                return
            for c in sorted(again):
                self.tries.append(c)
                yield c

    def done(self, index, record):
        """Cell ``index`` was solved: its record is a guess for the cells after it."""
        index = tuple(index)
        self.solved[index] = record
        self._waiting.pop(index, None)

    def failed(self, index, retry: bool):
        """Cell ``index`` failed; with ``retry`` it is tried again once a neighbour is solved."""
        index = tuple(index)
        if retry:
            self._waiting[index] = self._solved_near(index)
        else:
            self._waiting.pop(index, None)


def repair_seeds(regions, solved: np.ndarray, retry: np.ndarray, fresh: np.ndarray | None = None) -> dict:
    """The repair pass of a store: chunk id → the solved cells (grid indices) outside the chunk next
    to one of its retryable failed cells, for every chunk that has such a pair.

    ``regions``: the chunks' regions (one slice per axis); ``solved``, ``retry``: boolean grids
    (the cells solved; the failed cells worth another try); ``fresh``: if given, only the solved
    cells in it count (those solved in the previous round: a cell is not tried twice from the same
    neighbours).

    >>> import numpy as np
    >>> solved = np.array([True, True, False, False]); retry = ~solved
    >>> repair_seeds([(slice(0, 2),), (slice(2, 4),)], solved, retry)
    {1: [(1,)]}
    """
    shape = solved.shape
    out = {}
    for c, region in enumerate(regions):
        inside = lambda j: all(s.start <= a < s.stop for a, s in zip(j, region))  # noqa: E731
        block = retry[region]
        if not block.any():
            continue
        seeds = set()
        for local in zip(*np.nonzero(block)):
            index = tuple(int(s.start + a) for s, a in zip(region, local))
            for j in neighbours(index, shape):
                if solved[j] and not inside(j) and (fresh is None or fresh[j]):
                    seeds.add(j)
        if seeds:
            out[c] = sorted(seeds)
    return out


def chunk_plan(task, cells, region, arrays: dict, seeds: dict | None, repair: bool) -> CellPlan:
    """The :class:`CellPlan` of a chunk: its ``cells`` (grid indices, C order) with ``seeds`` (grid
    index → record of solved cells outside it) as solved; with ``repair`` (``arrays`` are the
    chunk's arrays from the store) its solved cells are guesses too and only its failed cells that
    :meth:`~stridemap.sweeps.tasks.base.SweepTask.retry_mask` marks are tried."""
    if not repair:
        return CellPlan(cells, dict(seeds or {}))
    solved, retry = dict(seeds or {}), []
    again = task.retry_mask(arrays)
    for index in cells:
        local = tuple(i - s.start for s, i in zip(region, index))
        if arrays["error_code"][local] == 0:
            solved[index] = {k: arrays[k][local] for k in task.seed_variables}
        elif again[local]:
            retry.append(index)
    return CellPlan([], solved, retry)


def repair_pass(spec, task, regions, arrays, compute, finished) -> int:
    """The repair pass of the store of a continuing ``task`` (module docstring), in this process:
    in rounds, every chunk (``regions``: their regions) with a retryable failed cell next to a cell
    solved in another chunk (in the first round any solved cell, then those solved in the round
    before) is computed again from those cells, ``compute(spec, chunk, seeds=..., previous=...)``
    (the engine's ``compute_chunk``), and handed to ``finished`` (which writes it), until a round
    solves no cell. ``arrays``: the store's arrays by name. Returns the cells it solved."""
    if not task.continues(spec) or not spec.axes:
        return 0
    names = tuple(task.store_variables(spec))
    fresh, gained = None, 0
    while True:
        codes = np.asarray(arrays["error_code"][...])
        solved = codes == 0
        retry = task.retry_mask({k: np.asarray(arrays[k][...]) for k in ("status", "error_code", "error")
                                 if k in arrays})
        todo = repair_seeds(regions, solved, retry, fresh)
        if not todo:
            return gained
        now = np.zeros_like(solved)
        for c, seed_cells in todo.items():
            region = regions[c]
            seeds = {j: {k: np.asarray(arrays[k][j]) for k in task.seed_variables} for j in seed_cells}
            previous = {k: np.asarray(arrays[k][region]) for k in names}
            result = compute(spec, c, seeds=seeds, previous=previous)
            newly = (result["arrays"]["error_code"] == 0) & (previous["error_code"] != 0)
            if newly.any():
                now[region] |= newly
                finished(result)
        if not now.any():
            return gained
        gained += int(now.sum())
        fresh = now
