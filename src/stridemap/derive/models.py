"""The built-in template files of the repository as derivation models, and their phases.

The built-in templates (SLIP, Scout II) are template files like any user's, written with the
public vocabulary of :mod:`stridemap.derive.template`; they live in the source repository's
``derive/templates/`` folder (:data:`TEMPLATE_DIR`), not in the installed package, which
reads only their generated modules (``stridemap._generated``). :func:`builtin_templates` lists
the files, ``MODELS[name]()`` is the :class:`~stridemap.derive.core.Model` of the built-in
template ``name``; its ``phase_table`` lists every (phase, coordinate set) the template's
contact patterns give (:meth:`Template.model`).

Example
-------
>>> [p.name for p in builtin_templates()]
['scout2.py', 'slip.py']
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

from pathlib import Path

from .core import Model, Phase

__all__ = ["TEMPLATE_DIR", "builtin_templates", "MODELS", "phase", "phases"]

#: the repository's folder of built-in template files (``<repository>/derive/templates``); it
#: exists in a source checkout (an editable install), not in an installed wheel
TEMPLATE_DIR = Path(__file__).resolve().parents[3] / "derive" / "templates"


def builtin_templates(directory=None) -> tuple[Path, ...]:
    """The built-in template files (every ``*.py`` of ``directory``, default :data:`TEMPLATE_DIR`),
    in name order; a missing folder is a :class:`FileNotFoundError` saying where they are."""
    folder = TEMPLATE_DIR if directory is None else Path(directory)
    if not folder.is_dir():
        raise FileNotFoundError(f"no template folder {str(folder)!r}: the built-in template files are in the "
                                f"source repository's derive/templates/ (pass its path)")
    return tuple(sorted(p for p in folder.glob("*.py") if not p.name.startswith("_")))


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


def _builtin(path):
    # loaded on call: a template file imports stridemap.derive itself
    def make():
        from .loading import load_template
        return load_template(path).model()
    return make


#: name → a fresh derivation Model of each built-in template file (empty without the repository's
#: derive/templates/ folder)
MODELS = {path.stem: _builtin(path) for path in (builtin_templates() if TEMPLATE_DIR.is_dir() else ())}
