"""The built-in templates as derivation models, and their phases.

``MODELS[name]()`` is the :class:`~stridemap.derive.core.Model` of the built-in template
``name`` (:mod:`stridemap.derive.templates`); its ``phase_table`` lists every (phase,
coordinate set) the template's contact patterns give (:meth:`Template.model`).

Example
-------
>>> from stridemap.derive.models import MODELS, phase
>>> sorted(MODELS), sorted(MODELS["slip"]().phase_table)
(['scout2', 'slip'], [('flight', 'cartesian'), ('stance', 'cartesian'), ('stance', 'joint')])
>>> phase(MODELS["slip"](), "stance", "joint").independent
[l(t), gamma(t)]
>>> phase(MODELS["slip"](), "hop", "joint")
Traceback (most recent call last):
...
ValueError: unknown phase 'hop'/'joint' of slip; valid: flight/cartesian, stance/joint, stance/cartesian
"""
from __future__ import annotations

import importlib

from .core import Model, Phase
from .templates import BUILTIN


def _coord(model, name):
    (c,) = [c for c in model.coordinates if c.func.__name__ == name]
    return c


def phase(model: Model, name: str, coords: str) -> Phase:
    """One (phase, coordinate set) of the model; unknown names list the valid ones."""
    table = model.phase_table
    if (name, coords) not in table:
        valid = ", ".join(f"{p}/{c}" for p, c in table)
        raise ValueError(f"unknown phase {name!r}/{coords!r} of {model.name}; valid: {valid}")
    stance, independent = table[(name, coords)]
    return Phase(model, name, coords, stance, [_coord(model, n) for n in independent])


def phases(model: Model) -> list:
    """Every (phase, coordinate set) of the model, in output order."""
    return [phase(model, p, c) for p, c in model.phase_table]


def _builtin(name):
    # imported on call: the template files import stridemap.derive themselves
    return lambda: importlib.import_module(f"{__package__}.templates.{name}").template().model()


#: name → a fresh derivation Model of each built-in template
MODELS = {path.stem: _builtin(path.stem) for path in BUILTIN}
