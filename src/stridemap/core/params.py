"""Parameter sets of the models: validated frozen dataclasses built from template metadata.

:func:`params_class` makes the parameter dataclass of a generated module from its
``TEMPLATE["params"]`` and ``TEMPLATE["torques"]``: one float field per parameter, with the
default, unit and admissible range the template states. :class:`SlipParams` and
:class:`Scout2Params` are the classes of the two built-in templates.

Every field is in SI units (``units`` maps field → unit). Constructors reject values that are
not real numbers (``bool``, strings, complex; NumPy integers and floats are fine),
non-finite values, and values outside the parameter's range (``positive``: masses, lengths,
stiffnesses, gravity; ``nonnegative``: damping; ``real``: hip torques) with a
:class:`ValueError` that names the parameter and the allowed range.

Example
-------
>>> from stridemap.core.params import Scout2Params
>>> p = Scout2Params()
>>> p.k_b
7040.0
>>> p.replace(k_b=5000.0).k_b
5000.0
>>> Scout2Params.units["k_b"]
'N/m'
"""
from __future__ import annotations

import dataclasses
import importlib
import json
import threading
from dataclasses import fields

from ..util.validation import check_real

__all__ = ["SlipParams", "Scout2Params", "params_class"]

_FIELDS = ("name", "default", "unit", "range", "description")


class _Params:
    """Shared behaviour: vector in generated-code order, replace(), as_dict()."""

    _positive: tuple = ()
    _nonnegative: tuple = ()
    _spec: str = ""
    units: dict = {}

    def __post_init__(self):
        for f in fields(self):
            v = check_real(f.name, getattr(self, f.name),
                           positive=f.name in self._positive,
                           nonnegative=f.name in self._nonnegative)
            object.__setattr__(self, f.name, v)

    @classmethod
    def names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in fields(cls))

    def replace(self, **changes):
        """Return a copy with some fields changed (validated again)."""
        unknown = set(changes) - set(self.names())
        if unknown:
            raise ValueError(
                f"unknown parameter(s) {sorted(unknown)} for {type(self).__name__}; "
                f"valid names: {', '.join(self.names())}")
        return dataclasses.replace(self, **changes)

    #: Derived parameters: name → what setting it means (see :meth:`with_derived`).
    DERIVED: dict = {}

    def with_derived(self, **values):
        """Return a copy with derived parameters set (:attr:`DERIVED`; validated again).

        The base class has none; a subclass that lists names in ``DERIVED`` implements them.
        """
        unknown = set(values) - set(self.DERIVED)
        if unknown:
            raise ValueError(f"unknown derived parameter(s) {sorted(unknown)} for {type(self).__name__}; "
                             f"valid: {', '.join(self.DERIVED) or 'none'}")
        return self

    def as_dict(self) -> dict[str, float]:
        return {n: getattr(self, n) for n in self.names()}

    def vector(self, order) -> list[float]:
        """Values in the given name order (the generated code's ``PARAMS``/``INPUTS``)."""
        return [getattr(self, n) for n in order]

    def __reduce__(self):
        # picklable wherever its class came from (a template loaded from a path too)
        return (_rebuild, (self._spec, self.as_dict()))


def _rebuild(spec: str, values: dict):
    return params_class(json.loads(spec))(**values)


_CLASSES: dict = {}
_LOCK = threading.Lock()


def params_class(meta: dict, namespace: dict | None = None) -> type:
    """The frozen, validated parameter dataclass described by a template's metadata.

    ``meta``: the ``TEMPLATE`` dict of a generated module (keys ``name``, ``params_class``,
    ``params`` and optionally ``torques``; each parameter a dict with ``name``, ``default``,
    ``unit``, ``range``, ``description``). Equal metadata gives the same class (thread-safe).

    >>> meta = {"name": "demo", "params_class": "DemoParams", "params": (
    ...     {"name": "m", "default": 2.0, "unit": "kg", "range": "positive", "description": "mass"},)}
    >>> P = params_class(meta)
    >>> P().m, P(m=3).m, P.units
    (2.0, 3.0, {'m': 'kg'})
    >>> P(m=-1)
    Traceback (most recent call last):
    ...
    ValueError: parameter 'm' must be > 0, got -1.0
    """
    entries = [{k: e[k] for k in _FIELDS} for e in (*meta["params"], *meta.get("torques", ()))]
    spec = {"name": meta["name"], "params_class": meta["params_class"], "params": entries}
    key = json.dumps(spec, sort_keys=True)
    with _LOCK:
        cls = _CLASSES.get(key)
        if cls is not None:
            return cls
        doc = [f"Parameters of the {meta['name']} template.", "", "Attributes", "----------"]
        doc += [f"{e['name']}: {e['description'] or e['name']} [{e['unit']}] "
                f"(default {e['default']:g}; {e['range']})" for e in entries]
        ns = {"_positive": tuple(e["name"] for e in entries if e["range"] == "positive"),
              "_nonnegative": tuple(e["name"] for e in entries if e["range"] == "nonnegative"),
              "_spec": key, "units": {e["name"]: e["unit"] for e in entries},
              "__doc__": "\n".join(doc)}
        ns.update(namespace or {})
        cls = dataclasses.make_dataclass(
            meta["params_class"],
            [(e["name"], float, dataclasses.field(default=float(e["default"]))) for e in entries],
            bases=(_Params,), namespace=ns, frozen=True)
        cls.__module__ = __name__
        _CLASSES[key] = cls
        return cls


def _builtin(module: str, doc: str, namespace: dict | None = None) -> type:
    cls = params_class(importlib.import_module(f"stridemap._generated.{module}").TEMPLATE, namespace)
    cls.__doc__ = doc + "\n\n" + cls.__doc__.split("\n", 2)[2]
    return cls


def _j(self) -> float:
    """Dimensionless pitch inertia j = I / (m L^2), Eq. (4.12)."""
    return self.I / (self.m * self.L ** 2)


#: Spring-loaded inverted pendulum (Table 3.1, Section 2.4): the built-in ``slip`` template's.
SlipParams = _builtin("slip", "Spring-loaded inverted pendulum (Table 3.1, Section 2.4).")

def _with_derived(self, *, k=None, j=None):
    """Copy with the stiffness of both legs (``k`` [N/m]: k_b = k_f = k) and/or the
    dimensionless inertia (``j``: I = j m L², Eq. 4.12, at this m and L) set.

    >>> Scout2Params().with_derived(k=10000.0, j=1.0).k_f, Scout2Params(L=0.3).with_derived(j=1.0).I
    (10000.0, 1.7388)
    """
    p = self
    if k is not None:
        k = check_real("k", k, positive=True)
        p = p.replace(k_b=k, k_f=k)
    if j is not None:
        j = check_real("j", j, positive=True)
        p = p.replace(I=j * p.m * p.L ** 2)
    return p


#: Scout II bounding template (Table 2.3, Section 2.5): the built-in ``scout2`` template's.
Scout2Params = _builtin("scout2", """Scout II bounding template (Table 2.3, Section 2.5).

Each *virtual* leg stands for the two physical legs of a pair (Section 2.2), so its
stiffness is twice Table 2.3's per-leg spring constant: ``k_b = k_f = 2 * 3520 = 7040`` N/m
by default (docs/conventions.md, "Stiffness and damping"). ``j`` is the dimensionless pitch inertia
I / (m L^2) of Eq. (4.12).""", {
    "j": property(_j),
    "with_derived": _with_derived,
    # derived parameters a sweep may set (applied after the fields, ``k`` before ``j``)
    "DERIVED": {"k": "k_b = k_f = k, both virtual legs [N/m]",
                "j": "I = j m L^2 at the current m and L (Eq. 4.12) [1]"},
})
