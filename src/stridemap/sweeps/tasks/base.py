"""What a sweep task is: :class:`SweepTask`, the abstract base of the tasks a cell can compute.

A task declares

* its **spec fields**: the cell inputs it needs (:meth:`SweepTask.inputs`, in ``[fixed]`` or
  ``[axes]``), whether it takes a ``[target]`` (:attr:`SweepTask.target`), its ``[options]`` with
  their defaults and kinds (:attr:`SweepTask.options`, added to :data:`COMMON_OPTIONS`), and the
  rules a spec of it must satisfy (:meth:`SweepTask.check_fields`, :meth:`SweepTask.check_options`);
* its **store schema**: the variables of a cell (:meth:`SweepTask.variables`: dimensions after the
  grid's, dtype, fill value, attributes), the sizes of its own dimensions (:meth:`SweepTask.dims`),
  the default cells per chunk (:attr:`SweepTask.chunk_cells`) and what a summary counts
  (:attr:`SweepTask.tallies`);
* its **computation**: :meth:`SweepTask.compute` of a :class:`Cell` returns the cell's record,
  variable name → value of the variable's per-cell shape; variables left out keep their fill
  value. A cell that fails raises (StrideError, NoConvergenceError, ValueError): the engine stores
  the error and the task's :meth:`SweepTask.failure_record` of it (a fixed-point task's
  ``status``); every other variable of the cell stays at its fill value;
* its **guesses** (:mod:`stridemap.sweeps.guesses`): whether its cells continue from solved
  neighbours (:meth:`SweepTask.continues`; the solved records reach :meth:`SweepTask.compute` in
  :attr:`Cell.solved`), which failures are tried again (:meth:`SweepTask.retryable`), and which
  variables of a stored cell make its guess (:attr:`SweepTask.seed_variables`).

Example
-------
>>> from stridemap.sweeps.tasks import get_task
>>> t = get_task("map")
>>> t.inputs("slip"), t.chunk_cells
(('y', 'xdot', 'touchdown_angle'), 2048)
>>> sorted(t.all_options())
['chunk_cells', 'maxiter', 'tol']
"""
from __future__ import annotations

import abc
import math
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from ...core.mapcache import shared_map
from ...core.model import get_model
from ...core.returnmap import DEFAULT_TOL
from ...solvers.fixedpoint import MAX_PITCH_RATE
from ..specerror import SpecLines

__all__ = ["SweepTask", "Option", "StoreVariable", "Cell", "COMMON_OPTIONS", "ERROR_VARIABLES", "MSG_LEN",
           "LABEL_LEN", "MARGINAL_TOL", "MAX_PITCH_RATE", "input_problem", "cell_map", "parse_pin"]

#: Characters kept of an error message, a stop reason, a label.
MSG_LEN, LABEL_LEN = 240, 32
#: |ρ − 1| at or below this is the "marginal" verdict (the stability module's tolerance).
MARGINAL_TOL = 1e-9

#: Kinds of an option value: ``number`` (a finite float; ``NAME_deg`` in degrees), ``count`` (an
#: integer ≥ 1), ``flag`` (true / false), ``numbers`` (a non-empty list of finite numbers),
#: ``state`` (an apex state name of the model), ``choice`` (one of :attr:`Option.choices`), ``pin``
#: (a pin of the model, :func:`parse_pin`).
OPTION_KINDS = ("number", "count", "flag", "numbers", "state", "choice", "pin")


@dataclass(frozen=True)
class Option:
    """An option of a task: its ``default`` (SI; None: none / the library default), its ``kind`` (one
    of :data:`OPTION_KINDS`) and, for ``choice``, the admissible ``choices``."""

    default: Any
    kind: str = "number"
    choices: tuple = ()

    def __post_init__(self):
        if self.kind not in OPTION_KINDS:
            raise ValueError(f"option kind must be one of {OPTION_KINDS}, got {self.kind!r}")


#: The options of every task: integrator tolerance, cells per chunk, Newton iterations.
COMMON_OPTIONS = {"tol": Option(None), "chunk_cells": Option(None, "count"), "maxiter": Option(40, "count")}


@dataclass(frozen=True)
class StoreVariable:
    """A data variable of the store: ``dims`` after the grid's (names of model or task dimensions),
    ``dtype``, ``fill`` (the value of a cell not computed or failed), ``attrs``."""

    dims: tuple
    dtype: np.dtype
    fill: Any
    attrs: dict = field(default_factory=dict)


#: The variables every store has: the error of a failed cell.
ERROR_VARIABLES = {
    "error_code": StoreVariable((), np.dtype("i1"), -1, {"description": "0: none; see attrs error_codes"}),
    "error": StoreVariable((), np.dtype(f"<U{MSG_LEN}"), "", {"description": "error message of a failed cell"}),
}


@dataclass(frozen=True)
class Cell:
    """One cell of a sweep: the ``spec``, its grid ``index`` (one position per axis), its ``inputs``
    (fixed values and input-axis values, SI / rad), ``map``, this process's return map at the
    cell's parameters (:func:`cell_map`), and ``solved``: grid index → record of the cells solved
    before it that a task continuing from neighbours may start from (empty otherwise;
    :mod:`stridemap.sweeps.guesses`)."""

    spec: Any
    index: tuple
    inputs: dict
    map: Any
    solved: dict = field(default_factory=dict)


def parse_pin(model_name: str, value):
    """The value of a ``pin`` option, checked: None; a name — ``"energy"`` (the energy of the cell's
    apex state) or an apex state (that state at the cell's value) — or a table of one pin and its
    value, ``{energy = 1200.0}`` [J] or ``{y = 1.0}`` (SI; ``NAME_deg`` in degrees), returned as a
    ``(name, value)`` pair in SI (such a pair is taken too). ValueError saying what a pin may be otherwise.

    >>> parse_pin("slip", "energy"), parse_pin("slip", {"energy": 1200}), parse_pin("slip", "y")
    ('energy', ('energy', 1200.0), 'y')
    """
    m = get_model(model_name)
    if m.massive and value is not None:
        raise ValueError(f"{m.name}: a fixed point of a template with massive legs is isolated (its impacts take "
                         f"energy at every stride): there is no family member to pin; leave out the pin")
    names = ("energy",) + tuple(n for n in m.state_names)
    what = (f"pin must be one of the apex states {tuple(m.state_names)} or \"energy\" (the value from the "
            f"cell), or one pin with its value, e.g. {{energy = 1200.0}} (pins of {m.name}: {', '.join(m.pins)})")
    if value is None or (isinstance(value, str) and value in names):
        return value
    if isinstance(value, (tuple, list)) and len(value) == 2 and isinstance(value[0], str):
        value = {value[0]: value[1]}          # a parsed pin (name, value), e.g. from SweepSpec.options
    if isinstance(value, dict) and len(value) == 1:
        (key, v), = value.items()
        name = key[:-4] if key.endswith("_deg") else key
        if name in m.pins and not isinstance(v, bool) and isinstance(v, (int, float)) and math.isfinite(v):
            if key.endswith("_deg") and not name.startswith("theta"):
                raise ValueError(f"pin {key}: only angles take the _deg suffix; give {name} in SI units")
            v = math.radians(v) if key.endswith("_deg") else float(v)
            if name in ("energy", "y", "xdot") and v <= 0:
                raise ValueError(f"pin {name} = {v:g} cannot hold at a gait: it must be > 0")
            return (name, v)
    raise ValueError(f"{what}; got {value!r}")


def cell_map(spec, params):
    """This process's ReturnMap of a spec at ``params`` (:func:`stridemap.core.mapcache.shared_map`, at
    the spec's ``tol``, default that of ReturnMap)."""
    tol = spec.option("tol")
    return shared_map(spec.model, params, tol=DEFAULT_TOL if tol is None else tol)


def input_problem(model_name: str, name: str, v: float) -> str | None:
    """Why ``name = v`` is outside the admissible region of a cell input, or None: y > 0,
    |θ| < 90°, |θ̇| ≤ 3600°/s, touchdown angles in (−90°, 90°) from the vertical."""
    m = get_model(model_name)
    deg = math.degrees(v)
    if name == "y" and not v > 0:
        return f"apex height y must be > 0 m, got {v!r}"
    if name == "theta" and not abs(v) < math.pi / 2:
        return f"pitch angle theta must be within (-90, 90) deg, got {deg:.6g} deg"
    if name == "thetadot" and not abs(v) <= MAX_PITCH_RATE:
        return f"pitch rate must be within ±3600 deg/s, got {deg:.6g} deg/s"
    if name in m.input_names and not abs(v) < math.pi / 2:
        return f"touchdown angle {name} must be within (-90, 90) deg from the vertical, got {deg:.6g} deg"
    return None


class SweepTask(abc.ABC):
    """A task computed in every cell of a sweep (see the module docstring).

    Attributes
    ----------
    name: the task's name in a spec (``task = "NAME"``).
    chunk_cells: default cells per chunk (one dask task): ≈ 0.5-1 s of work.
    options: the task's own options, name → :class:`Option` (besides :data:`COMMON_OPTIONS`).
    target: what a ``[target]`` table gives (None: the task takes none).
    tallies: summary field → variable whose non-empty values a sweep summary counts
        (``verdicts``, ``outcomes``).
    """

    name: ClassVar[str]
    chunk_cells: ClassVar[int]
    options: ClassVar[dict] = {}
    target: ClassVar[str | None] = None
    tallies: ClassVar[dict] = {}

    # -- spec fields ----------------------------------------------------------------------------
    def all_options(self) -> dict:
        """Every option of the task: :data:`COMMON_OPTIONS` then :attr:`options`."""
        return {**COMMON_OPTIONS, **self.options}

    def inputs(self, model_name: str) -> tuple[str, ...]:
        """The cell inputs (all required); by default every apex state and touchdown angle.
        ValueError if the model cannot run the task."""
        m = get_model(model_name)
        return tuple(m.state_names) + tuple(m.input_names)

    def target_names(self, model_name: str) -> tuple[str, ...]:
        """The names a ``[target]`` table takes (none unless :attr:`target`)."""
        return ()

    def check_fields(self, spec, where: SpecLines):
        """Rules on the cell inputs of a spec, checked before the axes and values: every input given,
        in ``[fixed]`` or ``[axes]``."""
        given = set(dict(spec.fixed)) | {a.name for a in spec.axes if a.kind == "input"}
        missing = [n for n in self.inputs(spec.model) if n not in given]
        if missing:
            raise where.at(f"task {spec.task!r} needs {', '.join(missing)} (in [fixed] or [axes])", None)

    def check_options(self, spec, where: SpecLines):
        """Rules on the options, checked after the parameters and inputs: tol in [1e-15, 1e-3]."""
        tol = spec.option("tol")
        if tol is not None and not 1e-15 <= tol <= 1e-3:
            raise where.at(f"tol must be in [1e-15, 1e-3], got {tol!r}", where.of("options", "tol"))

    # -- store schema -----------------------------------------------------------------------------
    @abc.abstractmethod
    def variables(self, spec) -> dict:
        """name → :class:`StoreVariable` of the task's data variables (without :data:`ERROR_VARIABLES`)."""

    def dims(self, spec) -> dict:
        """Sizes of the task's own dimensions (besides ``state``, ``leg``, ``eig``)."""
        return {}

    def store_variables(self, spec) -> dict:
        """Every data variable of the store: :meth:`variables` then :data:`ERROR_VARIABLES`."""
        return {**self.variables(spec), **ERROR_VARIABLES}

    def dim_sizes(self, spec) -> dict:
        """Size of every dimension after the grid's: ``state`` and ``eig`` (apex states), ``leg``,
        and :meth:`dims`."""
        m = get_model(spec.model)
        return {"state": len(m.state_names), "leg": m.nlegs, "eig": len(m.state_names), **self.dims(spec)}

    def empty_record(self, spec) -> dict:
        """A record of every task variable at its fill value (per-cell shapes)."""
        sizes = self.dim_sizes(spec)
        return {k: np.full(tuple(sizes[d] for d in v.dims), v.fill, dtype=v.dtype)
                for k, v in self.variables(spec).items()}

    # -- computation ------------------------------------------------------------------------------
    @abc.abstractmethod
    def compute(self, cell: Cell) -> dict:
        """The record of ``cell``: variable name → value of its per-cell shape (the rest stays at
        the fill value); raises the cell's StrideError / NoConvergenceError / ValueError."""

    def failure_record(self, exc: BaseException) -> dict:
        """The variables a failed cell stores besides its error (default: none)."""
        return {}

    # -- guesses (stridemap.sweeps.guesses) -----------------------------------------------------
    #: The variables of a solved cell that a neighbour's guess is made of (read from the store by
    #: the repair pass); empty: the task does not continue.
    seed_variables: ClassVar[tuple] = ()

    def continues(self, spec) -> bool:
        """Whether the cells of ``spec`` start from solved neighbours (default: no)."""
        return False

    def retryable(self, exc: BaseException) -> bool:
        """Whether a cell that failed with ``exc`` may succeed from another guess (default: no)."""
        return False

    def retry_mask(self, arrays: dict) -> np.ndarray:
        """The stored cells (``arrays``: ``error_code``, ``error`` and, if the task has it, ``status``)
        whose failure another guess may mend, as :meth:`retryable` says of the exception (default:
        every failure but an invalid input, a ValueError)."""
        err = np.asarray(arrays["error"])
        return (np.asarray(arrays["error_code"]) > 0) & ~np.char.startswith(err, "ValueError")
