"""The model of a sweep: how a spec names it, what the store records of it, how workers get it.

A spec's ``model`` is what a MODEL argument of the command line is (:func:`stridemap.core.model.get_model`):

* a **registered name**: a built-in model (``slip``, ``scout2``) or a template an installed package
  registers through the ``stridemap.templates`` entry points (``biped_walk`` of the examples);
* the **path of a template file** (derived once into the cache, which needs the ``derive`` extra) or
  of a **generated module** (``stridemap derive``'s output). A relative path is relative to the
  directory of the spec file (so that a spec and its template move together and the spec means the
  same from any working directory); a spec given as text without a file name
  (:func:`~stridemap.sweeps.spec.parse_spec` without ``source``) resolves it against the working
  directory. The spec keeps the absolute path.

A store records the model's name and **content hash** (``attrs["model"]``, ``attrs["model_sha256"]``:
the SHA-256 of the generated module, :attr:`stridemap.core.model.Model.digest`); a sweep resumes a store
only with the same model content (:func:`check_model_content`). The spec hash
(:meth:`SweepSpec.digest <stridemap.sweeps.spec.SweepSpec.digest>`) of a model other than a built-in
covers the model by name and content, not by path: a template that moved is the same sweep, a template
that changed is another one.

On a dask cluster the workers need the model's equations. A spec that is pickled for a worker
carries, for any model other than a built-in, the generated module's source (:class:`ShippedModel`);
unpickled in another process, the spec names the model this process resolves to the same content
(its own path or registered name if it gives the same generated module), or else the shipped source
written to this process's cache (``$STRIDEMAP_CACHE/sweep-models/``, default
``~/.cache/stridemap/sweep-models/``; :func:`install_shipped`). A worker therefore needs neither the
template file, nor the entry-point package, nor sympy; it needs stridemap and casadi.

Example
-------
>>> resolve_model("slip", None)
'slip'
>>> resolve_model("no_such_model", None)      # doctest: +ELLIPSIS
Traceback (most recent call last):
ValueError: unknown model 'no_such_model'; valid models: slip, scout2...
>>> shipped_model("scout2") is None           # a built-in travels by name
True
"""
from __future__ import annotations

import hashlib
import os
import threading
from dataclasses import dataclass
from pathlib import Path

from ..core.model import MODELS, get_model

__all__ = ["resolve_model", "is_builtin", "model_record", "ShippedModel", "shipped_model", "install_shipped",
           "local_model", "check_model_content", "shipped_dir"]


def is_builtin(model: str) -> bool:
    """Whether the spec's ``model`` is the name of a built-in model (:data:`stridemap.core.model.MODELS`)."""
    return isinstance(model, str) and model in MODELS


def _looks_like_path(name: str) -> bool:
    return name.endswith(".py") or os.sep in name or "/" in name


def resolve_model(model, source: str | None) -> str:
    """The spec's ``model`` as the spec keeps it: a registered name unchanged, a path made absolute
    (relative to the directory of the spec file ``source``, or to the working directory without one).
    ValueError (one line: what is wrong and what is valid) if no model is found."""
    if not isinstance(model, str) or not model:
        raise ValueError(f"model must be a registered name or the path of a template file or of a generated "
                         f"module, got {model!r}")
    if is_builtin(model):
        return model
    if _looks_like_path(model) or os.path.isdir(model):
        path = Path(model).expanduser()
        if not path.is_absolute() and source is not None:
            path = Path(source).resolve().parent / path
        path = path.resolve()
        if path.is_dir():
            raise ValueError(f"model {model!r} is a directory ({path}); give a template file or a generated "
                             f"module (a .py file) in it, or a registered name (stridemap models)")
        if not path.is_file():
            where = (f"relative to the spec's directory {Path(source).resolve().parent}" if source is not None
                     and not Path(model).expanduser().is_absolute() else "")
            raise ValueError(f"model file {model!r} does not exist" + (f" ({path}: a path in a spec is {where})"
                                                                      if where else ""))
        get_model(str(path))    # a template file is derived here, once; its errors are the spec's
        return str(path)
    get_model(model)            # an entry point, or the message listing the valid names
    return model


def model_record(model: str) -> dict:
    """What a store records of the spec's model: ``{"model": its name, "model_sha256": its content hash}``.

    >>> sorted(model_record("slip"))
    ['model', 'model_sha256']
    """
    m = get_model(model)
    return {"model": m.name, "model_sha256": m.digest}


def check_model_content(store_attrs: dict, model: str) -> str | None:
    """Why a store with attributes ``store_attrs`` cannot be resumed with the spec's ``model`` (its
    recorded content hash differs), or None (same content, or a store that predates the record)."""
    recorded = store_attrs.get("model_sha256")
    if recorded is None:
        return None
    rec = model_record(model)
    if recorded == rec["model_sha256"]:
        return None
    return (f"was made from model {store_attrs.get('model', '?')!r} with content hash {str(recorded)[:12]}…; "
            f"the spec's model {rec['model']!r} ({model}) has content hash {rec['model_sha256'][:12]}…: "
            f"a store is resumed only with the same model; use another --store, or the model it was made from")


@dataclass(frozen=True)
class ShippedModel:
    """The generated module of a spec's model, as a pickled spec carries it to a dask worker:
    ``name`` (the model's), ``digest`` (SHA-256 of ``source``) and ``source`` (the module's bytes)."""

    name: str
    digest: str
    source: bytes


def shipped_model(model: str) -> ShippedModel | None:
    """The :class:`ShippedModel` of the spec's ``model`` (None for a built-in: every worker has it)."""
    if is_builtin(model):
        return None
    m = get_model(model)
    f = getattr(m.generated, "__file__", None)
    if not f:
        raise ValueError(f"model {model!r} has no generated module file to send to the workers")
    data = Path(f).read_bytes()
    return ShippedModel(m.name, hashlib.sha256(data).hexdigest(), data)


def shipped_dir() -> Path:
    """Where a worker writes the generated modules it is sent: ``$STRIDEMAP_CACHE/sweep-models``
    (default ``~/.cache/stridemap/sweep-models``)."""
    return Path(os.environ.get("STRIDEMAP_CACHE") or Path.home() / ".cache" / "stridemap") / "sweep-models"


def install_shipped(shipped: ShippedModel) -> str:
    """Write a shipped generated module into :func:`shipped_dir` (once per content; atomically) and
    return its path, which :func:`~stridemap.core.model.get_model` resolves to the same model content."""
    from ..util.atomic import write_atomic
    if hashlib.sha256(shipped.source).hexdigest() != shipped.digest:
        raise ValueError(f"the generated module of model {shipped.name!r} was damaged on its way to this worker")
    path = shipped_dir() / f"{shipped.name}_{shipped.digest[:16]}.py"
    try:
        same = path.read_bytes() == shipped.source
    except OSError:
        same = False
    if not same:
        path.parent.mkdir(parents=True, exist_ok=True)
        write_atomic(path, shipped.source)
    return str(path)


_LOCAL: dict = {}
_LOCK = threading.Lock()


def local_model(model: str, shipped: ShippedModel | None) -> str:
    """The name of the spec's ``model`` in this process: ``model`` itself if it resolves here to the
    shipped content (or is a built-in), else the path of the installed shipped module. Remembered per
    (model, content) for the life of the process."""
    if shipped is None:
        return model
    key = (model, shipped.digest)
    with _LOCK:
        if key not in _LOCAL:
            try:
                same = get_model(model).digest == shipped.digest
            except Exception:  # noqa: BLE001 - a missing file, an absent package, no sympy: use the shipped module
                same = False
            _LOCAL[key] = model if same else install_shipped(shipped)
        return _LOCAL[key]
