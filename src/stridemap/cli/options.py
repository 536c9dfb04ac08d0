"""The options of every command that takes a MODEL, and what they build: the model's parameters
and its return map.

MODEL is a registered name (``stridemap models``) or the path of a template file or of a
generated module. ``--params FILE.toml`` gives overrides as top-level ``NAME = value`` entries
or in a table named for the model (the model's own table wins); each ``--param NAME=VALUE``
then overrides the file.

Example
-------
>>> import argparse
>>> from stridemap.core.model import get_model
>>> p = argparse.ArgumentParser()
>>> add_model_options(p)
>>> args = p.parse_args(["slip", "--param", "k=21000"])
>>> model_params(get_model(args.model), args).k
21000.0
"""
from __future__ import annotations

import math
import tomllib

from ..solvers.fixedpoint import MAX_PITCH_RATE
from .parsing import UsageError, assignments, parse_floats

__all__ = ["add_model_options", "model_params", "return_map", "touchdown_radians", "state_vector",
           "MAX_PITCH_RATE_DEG"]

#: The largest pitch rate of the symmetric scheme [deg/s] (``--pitch-rate-deg``): the solvers' bound
#: :data:`stridemap.solvers.fixedpoint.MAX_PITCH_RATE` in degrees.
MAX_PITCH_RATE_DEG = math.degrees(MAX_PITCH_RATE)


def add_model_options(p) -> None:
    """Add MODEL, ``--param``, ``--params``, ``--json`` and ``--no-compile`` to the parser ``p``."""
    p.add_argument("model", help="a registered model (stridemap models) or the path of a template file "
                                 "or of a generated module")
    p.add_argument("--param", action="append", metavar="NAME=VALUE", help="override a model parameter (SI)")
    p.add_argument("--params", metavar="FILE.toml", help="parameter overrides from a TOML file")
    p.add_argument("--json", action="store_true", help="print JSON (SI units, radians)")
    p.add_argument("--no-compile", action="store_true", help="use interpreted CasADi (no C compiler)")


def model_params(model, args):
    """The model's default parameters with the overrides of ``--params`` and ``--param``; a file
    that cannot be read, an unknown table, a value that is not a number or out of its interval
    raises :class:`~stridemap.cli.parsing.UsageError`."""
    p = model.default_params()
    changes = {}
    if getattr(args, "params", None):
        try:
            with open(args.params, "rb") as fh:
                data = tomllib.load(fh)
        except (OSError, tomllib.TOMLDecodeError) as exc:
            raise UsageError(f"cannot read --params {args.params}: {exc}") from None
        from ..core.model import MODELS
        tables = {k for k, v in data.items() if isinstance(v, dict)}
        unknown = tables - set(MODELS) - {model.name}
        if unknown:
            raise UsageError(f"--params {args.params}: unknown table(s) {sorted(unknown)}; "
                             f"use top-level NAME = value or a [{model.name}] table")
        flat = {k: v for k, v in data.items() if not isinstance(v, dict)}
        if tables and model.name not in tables and not flat:
            raise UsageError(f"--params {args.params} has no [{model.name}] table and no top-level values")
        changes.update(flat)
        changes.update(data.get(model.name, {}))   # the model's own table wins
        for k, v in changes.items():
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise UsageError(f"--params {args.params}: {k} must be a number, got {v!r}")
    changes.update(assignments(getattr(args, "param", None), "--param"))
    try:
        return p.replace(**changes) if changes else p
    except ValueError as exc:
        raise UsageError(str(exc)) from None


def return_map(model, params, args):
    """The model's :class:`~stridemap.core.returnmap.ReturnMap` at ``params``: compiled C where a
    compiler is available, interpreted CasADi with ``--no-compile``."""
    from ..core.returnmap import ReturnMap
    return ReturnMap(model, params, compiled=False if args.no_compile else "auto")


def touchdown_radians(model, degrees, option: str = "--touchdown-deg") -> list[float]:
    """The touchdown angles of ``option`` [deg] in radians: one per map input of ``model``, each
    within (-90, 90) deg from the vertical; else :class:`~stridemap.cli.parsing.UsageError` naming
    the option, the input and the range in degrees.

    >>> from stridemap.core.model import get_model
    >>> [round(v, 6) for v in touchdown_radians(get_model("slip"), [26.0])]
    [0.453786]
    """
    names = list(model.input_names)
    legs = [n or "leg" for n in model.gait.legs]
    if len(names) == len(legs):      # one angle per leg: the legs by name
        what = "one per leg" if len(legs) > 1 else "one"
        labels = [f" of leg {leg}" for leg in legs] if len(legs) > 1 else [""]
        listed = f" ({what}: {' '.join(legs)})" if len(legs) > 1 else ""
    else:                            # inputs shared by several legs
        labels = [f" {n}" for n in names] if len(names) > 1 else [""]
        listed = f" ({', '.join(names)})" if len(names) > 1 else ""
    if len(degrees) != len(names):
        raise UsageError(f"{option} takes {len(names)} angle(s){listed}, got {len(degrees)}")
    for label, v in zip(labels, degrees):
        if not abs(v) < 90:
            raise UsageError(f"{option}{label} must be within (-90, 90) deg from the vertical, got {v:g}")
    return [math.radians(v) for v in degrees]


def state_vector(model, text: str, option: str) -> list[float]:
    """The comma-separated state of ``option`` (SI, rad) with one number per state of ``model``;
    else :class:`~stridemap.cli.parsing.UsageError` naming the option and the state names."""
    x = parse_floats(text, option)
    if len(x) != len(model.state_names):
        raise UsageError(f"{option} takes {len(model.state_names)} numbers: {','.join(model.state_names)} "
                         f"(SI, rad), got {len(x)}")
    return x
