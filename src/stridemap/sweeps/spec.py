"""Sweep specifications: a TOML file parsed into a frozen, validated :class:`SweepSpec`.

A spec names a model, fixed parameters, the axes of a grid and the task computed
in every cell of it (``stridemap sweep SPEC.toml --store OUT.zarr``). The model is a registered
name (built in or an entry point) or the path of a template file or of a generated module,
relative to the spec file's directory (:mod:`stridemap.sweeps.model`). Values are SI
and radians; a name ending in ``_deg`` gives an angle (θ, θ̇, a touchdown angle,
``thetadot_max``) in degrees and is stored under the name without the suffix.

.. code-block:: toml

    model = "scout2"
    task = "symmetric"          # symmetric | fixed_touchdown | family | map | basin

    [params]                    # fixed model parameters (the model's dataclass; derived: j = I/(m L^2),
                                #   k = both leg stiffnesses)
    k_b = 7040.0

    [fixed]                     # fixed cell inputs of the task
    y = 0.35

    [axes]                      # the grid: a range {start, stop, num} or a list
    xdot = { start = 2.0, stop = 4.0, num = 3 }
    thetadot_deg = [60, 120]

    [options]                   # optional: tol, chunk_cells, maxiter; family: thetadot_max(_deg),
    chunk_cells = 4             #   max_points, step, step_max; fixed_touchdown: pin, scan_points;
                                #   symmetric, fixed_touchdown, family: guess

    [limits]                    # optional: the bounds of the sweep (stridemap.sweeps.limits), e.g.
    max_cells = 2_000_000       #   max_store_bytes, max_worker_bytes, max_workers, max_points, min_step

Cell inputs per task (model state names and input names come from the model; each task is a
class of :mod:`stridemap.sweeps.tasks`, which documents it and tells how to add one):

* ``symmetric``: the apex y, ẋ and θ̇ of the symmetric scheme (Eqs. 4.1-4.4);
* ``fixed_touchdown``: every touchdown angle and every apex state (the Newton guess;
  ``pin`` = a state name pins that state to the cell's value, ``pin = "energy"`` the energy of the
  cell's apex state, ``pin = {energy = 1200.0}`` a value, Eq. 3.24; ``guess`` = ``"continue"`` |
  ``"scan"`` | ``"fixed"``, :mod:`stridemap.sweeps.guesses`);
* ``family``: y, ẋ — one continuation family along θ̇ per cell (Section 4.2);
* ``map``: every apex state and touchdown angle (one stride, Eq. 3.19);
* ``robot_cycle``, ``robot_basin``: the controlled robot's limit cycles and their basins
  (:mod:`stridemap.sweeps.tasks.robot`, :mod:`stridemap.sweeps.tasks.robot_basin`); controller inputs
  and drive fields are cell inputs, sweep limits also as ``NAME_deg``;
* ``basin``: a basin of attraction (:mod:`stridemap.control.basin`): a ``[target]`` table gives the fixed
  point (every apex state and touchdown angle; with ``solve_target = true``, the default, it is
  the Newton guess of the fixed-touchdown scheme), ``[axes]`` exactly two apex states (the
  slice; the other states stay at x*, and with ``energy_level = true``, the default, the state
  ``solve_for`` — default the forward speed — is solved from the fixed point's energy), no
  ``[fixed]``. Options: ``controller`` = ``"passive"`` | ``"lqr"`` | ``"place"`` | ``"deadbeat"``,
  ``q`` and ``r`` (diagonals of the LQR weights; default Bryson's rule of ``control.lqr``),
  ``poles`` (pole placement), ``max_strides`` (30), ``converge_tol`` (1e-6, relative).

.. code-block:: toml

    model = "scout2"
    task = "basin"
    [target]
    y = 0.38
    theta = 0.0
    xdot = 1.4
    thetadot_deg = 120
    back_touchdown_angle_deg = 16
    front_touchdown_angle_deg = 12
    [axes]
    thetadot = { start = 1.25, stop = 3.75, num = 41 }
    y = { start = 0.302, stop = 0.355, num = 41 }
    [options]
    controller = "lqr"
    q = [2500, 400, 25]
    r = [131.3, 131.3]

Every axis may also run over a model parameter (``k_b``, ``I``, ``L``, …) or a derived
one of the parameter dataclass (``DERIVED``): ``j`` = I/(m L²), Eq. 4.12, which sets I at the
cell's m and L, and ``k``, which sets k_b = k_f = k. Two of the ``[params]`` keys and parameter
axes that set the same field (``[params] k_b`` and an axis ``k``; ``[params] j`` and an axis ``I``)
are refused, naming both (:func:`param_writes`). The grid, the store and a worker's chunk are held
to the bounds of :mod:`stridemap.sweeps.limits` (raised in ``[limits]``), checked before any
value of an axis is made. A bad spec —
unknown name, empty or repeated axis, a value outside the admissible region (the
parameter dataclass's validation, y > 0, |θ| < 90°, |θ̇| ≤ 3600°/s, touchdown angles
in (−90°, 90°)) — raises :class:`SpecError` naming the line of the spec.

Example
-------
>>> spec = parse_spec('''
... model = "scout2"
... task = "symmetric"
... [fixed]
... y = 0.35
... [axes]
... xdot = {start = 2.0, stop = 3.0, num = 3}
... thetadot_deg = [60, 120]
... ''')
>>> spec.shape, [a.name for a in spec.axes]
((3, 2), ['xdot', 'thetadot'])
>>> parse_spec('model = "scout2"\\ntask = "symmetric"\\n[axes]\\nk_z = [1, 2]\\n')
Traceback (most recent call last):
...
stridemap.sweeps.specerror.SpecError: spec line 4: unknown name 'k_z' in [axes]; valid ...
"""
from __future__ import annotations

import hashlib
import json
import math
import re
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..core.model import MODELS, get_model
from .model import is_builtin, local_model, resolve_model, shipped_model
from .limits import Limits, check_resources, parse_limits
from .specerror import SpecError, SpecLines
from .tasks import get_task, task_names
from .tasks.base import MAX_PITCH_RATE, input_problem, parse_pin
from .tasks.basin import BASIN_CONTROLLERS

__all__ = ["SweepSpec", "Axis", "SpecError", "parse_spec", "load_spec", "TASKS", "BASIN_CONTROLLERS",
           "task_inputs", "param_names", "param_writes", "MAX_PITCH_RATE", "Limits"]

#: The built-in tasks a cell can compute (:data:`stridemap.sweeps.tasks.TASK_TYPES` has every registered one).
TASKS = task_names()


@dataclass(frozen=True)
class Axis:
    """One grid axis: ``name`` (SI name of a parameter or cell input), ``values`` (SI, rad),
    ``kind`` (``param`` or ``input``), ``line`` (where the spec defines it)."""

    name: str
    values: tuple
    kind: str
    line: int | None = None

    def __post_init__(self):
        if self.kind not in ("param", "input"):
            raise ValueError(f"axis kind must be 'param' or 'input', got {self.kind!r}")
        if len(self.values) == 0:
            raise ValueError(f"axis {self.name!r} is empty")

    def __len__(self):
        return len(self.values)


@dataclass(frozen=True)
class SweepSpec:
    """A validated sweep: model, task, fixed parameters and inputs, axes and options.

    Attributes
    ----------
    model: a registered model name, or the absolute path of a template file or of a generated
        module (:mod:`stridemap.sweeps.model`; a relative path in a spec file is relative to its directory).
    task: a registered task (:data:`stridemap.sweeps.tasks.TASK_TYPES`; built in: :data:`TASKS`).
    params: fixed parameter overrides as sorted ``(name, value)`` pairs (SI; ``j`` allowed).
    fixed: fixed cell inputs, sorted ``(name, value)`` pairs (SI, rad).
    axes: the grid axes in spec order (the store's dimensions).
    options: the task options with defaults filled in, sorted ``(name, value)`` pairs.
    source: the spec's file name (for messages), or None.
    target: the ``[target]`` of a task that takes one (the basin task's fixed point (x*, u*)) as
    sorted ``(name, value)`` pairs (SI, rad); empty for the other tasks.
    limits: the bounds of the sweep (:class:`~stridemap.sweeps.limits.Limits`, the ``[limits]``
    table); not part of :meth:`normalized` nor of the hash.
    """

    model: str
    task: str
    params: tuple
    fixed: tuple
    axes: tuple
    options: tuple
    source: str | None = None
    target: tuple = ()
    limits: Limits = Limits()

    def __post_init__(self):
        _validate(self)

    @property
    def shape(self) -> tuple[int, ...]:
        """Grid shape: the length of every axis, in order."""
        return tuple(len(a) for a in self.axes)

    @property
    def ncells(self) -> int:
        return int(np.prod(self.shape, dtype=np.int64)) if self.axes else 1

    @property
    def chunk_shape(self) -> tuple[int, ...]:
        """Chunk shape over the axes (``chunk_cells`` cells, default the task's): the last axes
        whole, then as much of the next as fits."""
        target = self.option("chunk_cells") or get_task(self.task).chunk_cells
        out = []
        size = 1
        for n in reversed(self.shape):
            c = max(1, min(n, target // size))
            out.append(c)
            size *= c
        return tuple(reversed(out))

    def option(self, name):
        """The value of option ``name`` (its default if the spec does not set it)."""
        return dict(self.options)[name]

    def normalized(self) -> dict:
        """The spec as plain JSON data (SI, resolved defaults): what the store's hash covers."""
        model = get_model(self.model)
        base = model.default_params().as_dict()
        out = {
            "model": self.model if is_builtin(self.model) else model.name, "task": self.task, "default_params": base,
            "params": {k: v for k, v in self.params}, "fixed": {k: v for k, v in self.fixed},
            "axes": [{"name": a.name, "kind": a.kind, "values": list(a.values)} for a in self.axes],
            "options": {k: (list(v) if isinstance(v, tuple) else v) for k, v in self.options},
        }
        if get_task(self.task).target:   # only a task with a target (the others' hashes unchanged)
            out["target"] = {k: v for k, v in self.target}
        if not is_builtin(self.model):   # another model: by name and content (stridemap.sweeps.model)
            out["model_sha256"] = model.digest
        return out

    def __reduce__(self):
        # pickled for a dask worker: a model other than a built-in travels with its generated module
        fields = {f: getattr(self, f) for f in self.__dataclass_fields__}
        return _unpickle_spec, (fields, shipped_model(self.model))

    def digest(self) -> str:
        """sha256 of :meth:`normalized` (sorted keys, floats by repr)."""
        text = json.dumps(self.normalized(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()

    def cell_params(self, index):
        """The parameter dataclass of the cell at grid ``index`` (a tuple of axis positions)."""
        changes = dict(self.params)
        for a, i in zip(self.axes, index):
            if a.kind == "param":
                changes[a.name] = a.values[i]
        return _build_params(self.model, changes)

    def cell_inputs(self, index) -> dict:
        """The task inputs (fixed values and input-axis values) of the cell at ``index``."""
        out = dict(self.fixed)
        for a, i in zip(self.axes, index):
            if a.kind == "input":
                out[a.name] = a.values[i]
        return out


def _unpickle_spec(fields: dict, shipped) -> "SweepSpec":
    """A pickled :class:`SweepSpec` in this process: its model named as this process resolves it to the
    same content (:func:`stridemap.sweeps.model.local_model`); not validated again."""
    fields = dict(fields, model=local_model(fields["model"], shipped))
    spec = SweepSpec.__new__(SweepSpec)
    for f, v in fields.items():
        object.__setattr__(spec, f, v)
    return spec


# -- names ------------------------------------------------------------------------------------
def task_inputs(model_name: str, task: str) -> tuple[str, ...]:
    """The cell inputs of ``task`` on a model (all required; :meth:`SweepTask.inputs
    <stridemap.sweeps.tasks.base.SweepTask.inputs>`)."""
    return get_task(task).inputs(model_name)


def param_names(model_name: str) -> tuple[str, ...]:
    """The fields of the model's parameter dataclass and its derived parameters (``DERIVED``)."""
    pt = get_model(model_name).params_type
    return pt.names() + tuple(n for n in getattr(pt, "DERIVED", {}) if n not in pt.names())


def _is_angle(model_name: str, name: str, task: str | None = None) -> bool:
    m = get_model(model_name)
    extra = getattr(get_task(task), "angle_inputs", None) if task else None   # e.g. the robot's sweep limits
    return name.startswith("theta") or name in m.input_names or bool(extra and name in extra(model_name))


def _build_params(model_name: str, changes: dict):
    """Parameter dataclass from overrides; derived parameters (the dataclass's ``DERIVED``, e.g.
    ``j``: I = j m L², Eq. 4.12, at the final m, L; ``k``: both leg stiffnesses) are applied last."""
    m = get_model(model_name)
    changes = dict(changes)
    names = m.params_type.names()
    derived = {n: changes.pop(n) for n in list(changes) if n not in names}
    p = m.default_params().replace(**changes) if changes else m.default_params()
    if derived:
        p = p.with_derived(**derived)
    return p


# -- parsing --------------------------------------------------------------------------------------
def load_spec(path) -> SweepSpec:
    """Read and validate a spec file (see the module docstring for the format)."""
    p = Path(path)
    try:
        text = p.read_text()
    except OSError as exc:
        raise SpecError(f"cannot read the spec: {exc.strerror}", None, str(path)) from None
    return parse_spec(text, source=str(path))


def parse_spec(text: str, source: str | None = None) -> SweepSpec:
    """Parse and validate the TOML text of a spec; :class:`SpecError` with the line on bad input."""
    L = SpecLines(text, source)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        m = re.search(r"line (\d+)", str(exc))
        raise SpecError(f"not valid TOML: {exc}", int(m.group(1)) if m else None, source) from None
    known = {"model", "task", "params", "fixed", "axes", "options", "target", "limits"}
    for k in data:
        if k not in known:
            raise L.error(f"unknown key {k!r}; a spec has {', '.join(sorted(known))}", k)
    for k in ("model", "task"):
        if k not in data:
            raise SpecError(f"missing {k} = \"...\" (models: {', '.join(MODELS)}; tasks: {', '.join(task_names())})",
                            None, source)
    model, task = data["model"], data["task"]
    try:
        model = resolve_model(model, source)     # a name, or a path relative to the spec's directory
    except ValueError as exc:
        raise L.error(str(exc), "model") from None
    if task not in task_names():
        raise L.error(f"unknown task {task!r}; valid tasks: {', '.join(task_names())}", "task")
    T = get_task(task)
    if "target" in data and not T.target:
        names, what = _target_tasks()
        raise L.error(f"[target] belongs to {names} only ({what})", "target")
    for k in ("params", "fixed", "axes", "options", "target", "limits"):
        if k in data and not isinstance(data[k], dict):
            raise L.error(f"{k} must be a table ([{k}])", k)
    limits = parse_limits(data.get("limits"), L)
    try:
        inputs = T.inputs(model)
    except ValueError as exc:
        raise L.error(str(exc), "task") from None
    pnames = param_names(model)

    def si(section, key, value, *, allow_deg=True):
        """(SI name, SI value) of a scalar entry; degrees converted."""
        name = key
        deg = allow_deg and key.endswith("_deg")
        if deg:
            name = key[:-4]
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise L.error(f"{key} must be a number, got {value!r}", section, key)
        v = float(value)
        if not math.isfinite(v):
            raise L.error(f"{key} must be finite, got {v!r}", section, key)
        return name, (math.radians(v) if deg else v), deg

    def check_name(section, key, name, deg, allowed):
        if name not in allowed:
            raise L.error(f"unknown name {key!r} in [{section}]; valid for model {model!r}, task {task!r}: "
                          f"{', '.join(allowed)} (angles also as NAME_deg)", section, key)
        if deg and not _is_angle(model, name, task):
            raise L.error(f"{key!r}: only angles take the _deg suffix; give {name} in SI units", section, key)

    params = {}
    for key, value in data.get("params", {}).items():
        name, v, deg = si("params", key, value)
        check_name("params", key, name, deg, pnames)
        params[name] = v
    fixed = {}
    for key, value in data.get("fixed", {}).items():
        name, v, deg = si("fixed", key, value)
        check_name("fixed", key, name, deg, inputs)
        fixed[name] = v
    target = {}
    if T.target:
        tnames = T.target_names(model)
        for key, value in data.get("target", {}).items():
            name, v, deg = si("target", key, value)
            check_name("target", key, name, deg, tnames)
            target[name] = v
    axes = []
    lines = {}
    cells = 1           # the grid so far: refused before the values of a too large axis are made
    for key, value in data.get("axes", {}).items():
        deg = key.endswith("_deg")
        name = key[:-4] if deg else key
        check_name("axes", key, name, deg, pnames + inputs)
        if isinstance(value, dict):
            extra = set(value) - {"start", "stop", "num"}
            if extra or set(value) != {"start", "stop", "num"}:
                raise L.error(f"axis {key}: a range is {{start = ..., stop = ..., num = ...}}, got keys "
                              f"{sorted(value)}", "axes", key)
            _, a, _ = si("axes", key, value["start"], allow_deg=False)
            _, b, _ = si("axes", key, value["stop"], allow_deg=False)
            num = value["num"]
            if isinstance(num, bool) or not isinstance(num, int):
                raise L.error(f"axis {key}: num must be an integer, got {num!r}", "axes", key, "num")
            if num < 1:
                raise L.error(f"axis {key} is empty (num = {num}); give num >= 1", "axes", key, "num")
            _check_cells(L, key, num, cells, limits)
            if not math.isfinite(b - a):
                raise L.error(f"axis {key}: stop - start overflows ({a!r} to {b!r}); give a finite range",
                              "axes", key)
            vals = np.linspace(a, b, num).tolist()
        elif isinstance(value, list):
            if not value:
                raise L.error(f"axis {key} is empty; give at least one value", "axes", key)
            vals = [si("axes", key, v, allow_deg=False)[1] for v in value]
        else:
            raise L.error(f"axis {key} must be a list or a range {{start, stop, num}}, got {value!r}", "axes", key)
        _check_cells(L, key, len(vals), cells, limits)
        cells *= len(vals)
        if deg:
            vals = [math.radians(v) for v in vals]
        kind = "param" if name in pnames else "input"
        if name in params or name in fixed:
            raise L.error(f"{name} is both fixed and an axis; keep one", "axes", key)
        if name in lines:
            raise L.error(f"axis {name} given twice", "axes", key)
        lines[name] = L.of("axes", key)
        axes.append(Axis(name, tuple(float(v) for v in vals), kind, lines[name]))
    kinds = T.all_options()
    opts = {n: o.default for n, o in kinds.items()}
    for key, value in data.get("options", {}).items():
        deg = key.endswith("_deg")
        name = key[:-4] if deg else key
        if name not in opts:
            raise L.error(f"unknown option {key!r} for task {task!r}; valid: {', '.join(sorted(opts))}",
                          "options", key)
        o = kinds[name]
        if o.kind == "choice":
            if value not in o.choices:
                raise L.error(f"{name} must be one of {', '.join(o.choices)}, got {value!r}", "options", key)
            opts[name] = value
        elif o.kind == "pin":
            try:
                opts[name] = parse_pin(model, value)
            except ValueError as exc:
                raise L.error(str(exc), "options", key) from None
        elif o.kind == "state":
            states = get_model(model).state_names
            if value not in states:
                raise L.error(f"{name} must be one of the apex states {states}, got {value!r}", "options", key)
            opts[name] = value
        elif o.kind == "numbers":
            if not isinstance(value, list) or not value or not all(
                    isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in value):
                raise L.error(f"{key} must be a non-empty list of finite numbers, got {value!r}", "options", key)
            opts[name] = tuple(float(v) for v in value)
        elif o.kind == "flag":
            if not isinstance(value, bool):
                raise L.error(f"{key} must be true or false, got {value!r}", "options", key)
            opts[name] = value
        elif o.kind == "count":
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise L.error(f"{key} must be a positive integer, got {value!r}", "options", key)
            opts[name] = value
        else:
            _, v, _ = si("options", key, value)
            opts[name] = v
    spec = SweepSpec.__new__(SweepSpec)   # validated below with the spec's line numbers
    for f, v in dict(model=model, task=task, params=tuple(sorted(params.items())),
                     fixed=tuple(sorted(fixed.items())), axes=tuple(axes),
                     options=tuple(sorted(opts.items())), source=source,
                     target=tuple(sorted(target.items())), limits=limits).items():
        object.__setattr__(spec, f, v)
    _validate(spec, L)
    return spec


def _check_cells(L: SpecLines, key: str, num: int, cells: int, limits: Limits):
    """SpecError if an axis of ``num`` values on a grid of ``cells`` so far exceeds ``max_cells``."""
    if num > limits.max_cells:
        raise L.error(f"axis {key} has {num} values: more than the {limits.max_cells} cells a sweep may have; "
                      f"raise the bound with [limits] max_cells = ... in the spec", "axes", key)
    if cells * num > limits.max_cells:
        raise L.error(f"with axis {key} ({num} values) the grid has {cells * num} cells: more than the "
                      f"{limits.max_cells} a sweep may have; raise the bound with [limits] max_cells = ... "
                      f"in the spec", "axes", key)


def param_writes(model_name: str, name: str, values=()) -> tuple[str, ...]:
    """The fields of the model's parameter dataclass that setting parameter ``name`` writes: itself
    for a field; for a derived parameter (``DERIVED``, e.g. ``k`` → ``k_b``, ``k_f``; ``j`` → ``I``)
    the fields that :meth:`with_derived` changes, found by applying it at ``values`` (SI; default 1.0)
    and at twice and half of them.

    >>> param_writes("scout2", "k"), param_writes("scout2", "j", [0.5]), param_writes("scout2", "m")
    (('k_b', 'k_f'), ('I',), ('m',))
    """
    m = get_model(model_name)
    names = m.params_type.names()
    if name in names:
        return (name,)
    p0 = m.default_params()
    made = [p0]
    for v in list(values or (1.0,))[:3]:
        for x in (v, 2.0 * v, 0.5 * v) if v else (1.0, 2.0):
            try:
                made.append(p0.with_derived(**{name: x}))
            except ValueError:
                pass
    return tuple(f for f in names if len({getattr(p, f) for p in made}) > 1)


def _check_conflicts(spec: SweepSpec, L: SpecLines):
    """SpecError if two of the ``[params]`` keys and parameter axes set the same field (directly or
    through a derived parameter): the later one would silently override the other."""
    derived = getattr(get_model(spec.model).params_type, "DERIVED", {})
    sources = [(f"[params] {n}", n, [v], L.of("params", n)) for n, v in spec.params]
    sources += [(f"axis {a.name}", a.name, list(a.values), a.line) for a in spec.axes if a.kind == "param"]
    seen = []
    for what, name, values, line in sources:
        writes = set(param_writes(spec.model, name, values))
        for what0, name0, writes0 in seen:
            both = sorted(writes & writes0)
            if both:
                how = "; ".join(f"{n} sets {derived[n]}" for n in (name0, name) if n in derived)
                raise L.at(f"{what0} and {what} both set {', '.join(both)}" + (f" ({how})" if how else "")
                           + f": keep one of them", line or L.of("axes"))
        seen.append((what, name, writes))


def _target_tasks() -> tuple[str, str]:
    """The tasks that take a [target] and what it gives, for a message: ("task 'basin'", "the
    fixed point of the basin")."""
    tasks = [T for T in (get_task(n) for n in task_names()) if T.target]
    return " or ".join(f"task {T.name!r}" for T in tasks), "; ".join(T.target for T in tasks)


def _validate(spec: SweepSpec, L: SpecLines | None = None):
    """Admissible region: every cell's parameters and inputs (error with the line of the culprit);
    the task's own rules (:meth:`SweepTask.check_fields <stridemap.sweeps.tasks.base.SweepTask.check_fields>`
    before the values, :meth:`SweepTask.check_options <stridemap.sweeps.tasks.base.SweepTask.check_options>`
    after them)."""
    L = L or SpecLines(None, spec.source)
    try:
        get_model(spec.model)
    except ValueError as exc:
        raise SpecError(str(exc), None, spec.source) from None
    if spec.task not in task_names():
        raise SpecError(f"unknown task {spec.task!r}; valid tasks: {', '.join(task_names())}", None, spec.source)
    T = get_task(spec.task)
    T.inputs(spec.model)
    if spec.target and not T.target:
        raise SpecError(f"[target] belongs to {_target_tasks()[0]} only", L.of("target"), spec.source)
    T.check_fields(spec, L)
    names = [a.name for a in spec.axes]
    if len(set(names)) != len(names):
        raise SpecError(f"repeated axis in {names}", None, spec.source)
    for a in spec.axes:
        if len(set(a.values)) != len(a.values):
            raise SpecError(f"axis {a.name} repeats a value: {list(a.values)}", a.line or L.of("axes"), spec.source)
    _check_conflicts(spec, L)
    # parameters: each axis value with the fixed ones (the constraints are per parameter)
    fixed_p = dict(spec.params)
    try:
        _build_params(spec.model, fixed_p)
    except ValueError as exc:
        raise SpecError(f"[params]: {exc}", L.of("params"), spec.source) from None
    for a in spec.axes:
        if a.kind != "param":
            continue
        for v in a.values:
            try:
                _build_params(spec.model, {**fixed_p, a.name: v})
            except ValueError as exc:
                raise SpecError(f"axis {a.name} value {v!r} leaves the admissible region: {exc}",
                                a.line, spec.source) from None
    fixed_i = dict(spec.fixed)
    for n, v in fixed_i.items():
        msg = input_problem(spec.model, n, v)
        if msg:
            raise SpecError(f"[fixed] {msg}", L.of("fixed", n) or L.of("fixed", n + "_deg"), spec.source)
    for a in spec.axes:
        if a.kind == "input":
            for v in a.values:
                msg = input_problem(spec.model, a.name, v)
                if msg:
                    raise SpecError(f"axis {a.name}: {msg}", a.line, spec.source)
    T.check_options(spec, L)
    check_resources(spec, L)
