"""``stridemap models [--json]``: every available template (the built-ins and the
``stridemap.templates`` entry points of installed packages) with its states, inputs, parameters
(default, unit, interval), schemes, pins and where it came from; a template that cannot be
loaded is listed with its error, one that would shadow a built-in's name (refused: the name means
the built-in) with its source.

Example
-------
>>> from stridemap.cli.app import main
>>> main(["models"])  # doctest: +ELLIPSIS
slip: ...
0
"""
from __future__ import annotations

import re

from .output import echo, echo_json

__all__ = ["add_parser", "cmd_models", "load_error"]


def add_parser(sub, common):
    """Add ``models`` to the subparsers ``sub`` (it takes no model: ``common`` is not used)."""
    pl = sub.add_parser("models", help="list every available template (states, inputs, parameters, source)")
    pl.add_argument("--json", action="store_true", help="print JSON")
    pl.set_defaults(func=cmd_models, model=None)


def load_error(text: str) -> dict:
    """The load error of a template as JSON ``{"class", "message"}``: :func:`stridemap.core.model.available_models`
    gives ``"Class: message"``, or the message alone for a ``ValueError``.

    >>> load_error("ImportError: no module named foo")
    {'class': 'ImportError', 'message': 'no module named foo'}
    >>> load_error("model 'x' has no TEMPLATE")
    {'class': 'ValueError', 'message': "model 'x' has no TEMPLATE"}
    """
    m = re.fullmatch(r"([A-Z]\w*(?:Error|Exception|Warning)): (.*)", text, re.DOTALL)
    return {"class": m.group(1), "message": m.group(2)} if m else {"class": "ValueError", "message": text}


def cmd_models(args):
    """``stridemap models [--json]``: every available template and where it came from."""
    from ..core.model import available_models, shadowing
    errors = []
    models = available_models(errors)
    rows = [m.describe() for m in models.values()]
    shadows = shadowing(models)
    if args.json:
        echo_json("models", {"models": rows, "errors": [{"name": n, "error": load_error(e)} for n, e in errors],
                             "shadowed": [{"name": s.name, "source": s.source, "reason": s.reason} for s in shadows]})
        return 0
    for d in rows:
        echo(f"{d['name']}: {d['title']}")
        echo(f"  source: {d['source']}")
        if d.get("kind") == "massive":
            echo("  legs with mass: impacts at touchdown and at the stop; the inputs are the flight servo's setpoints")
        echo(f"  states: {', '.join(d['states'])}   inputs: {', '.join(d['inputs'])}")
        echo("  params: " + ", ".join(f"{p['name']} = {p['default']:g} {p['unit']} {p['interval']}"
                                      for p in d["params"]))
        schemes = ["fixed_touchdown"] + (["neutral"] if d["neutral_angle"] else []) + (
            ["symmetric"] if d["symmetric_scheme"] else [])
        pins = ", ".join(d["pins"]) or "none (isolated fixed points)"
        echo(f"  schemes: {', '.join(schemes)}   pins: {pins}   t_max: {d['t_max']:g} s")
    for n, e in errors:
        echo(f"{n}: could not be loaded ({e})")
    for s in shadows:
        echo(f"{s.name}: shadowing refused ({s.source}): {s.reason}")
    return 0
