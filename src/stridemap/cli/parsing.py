"""Reading the command line: the parser that reports bad input as a :class:`UsageError`, numbers
and number lists, ``NAME=VALUE`` assignments, required options, option conflicts and stride
counts.

Bad input is one line on stderr and exit status 2 (:func:`stridemap.cli.app.main` turns a
:class:`UsageError` into that). A number is what Python's :func:`float` reads, and finite: ``nan``
and ``inf`` are refused, and so is a number too large for a double (``1e400``, or 10**400 written
out), as out of range, naming the option and its unit, instead of becoming ``inf``.

Example
-------
>>> parse_floats("0.38, 0,1.4,2.0944", "--guess")
[0.38, 0.0, 1.4, 2.0944]
>>> parse_floats("1,,7", "--state")
Traceback (most recent call last):
...
stridemap.cli.parsing.UsageError: --state has an empty item (number 2 of '1,,7'): give one number between each pair of commas
>>> parse_number("1e400", "--speed", "m/s")
Traceback (most recent call last):
...
stridemap.cli.parsing.UsageError: --speed 1e400 is out of range: larger than any float (1.8e+308) [m/s]
>>> assignments(["k=21000", "b = 5"], "--param")
{'k': 21000.0, 'b': 5.0}
>>> join_negative_lists(["map", "slip", "--state", "-1,5"])
['map', 'slip', '--state=-1,5']
"""
from __future__ import annotations

import argparse
import math
import os
import re
import sys

__all__ = ["UsageError", "CommandParser", "parse_number", "Number", "parse_floats", "assignments", "require",
           "touchdown_option_words",
           "option_name", "refuse_together", "MAX_STRIDES", "MAX_STRIDES_ENV", "max_strides", "stride_count",
           "LIST_OPTIONS", "join_negative_lists"]


class UsageError(Exception):
    """Bad command-line input (exit status 2)."""


class CommandParser(argparse.ArgumentParser):
    """An :class:`argparse.ArgumentParser` whose errors raise :class:`UsageError` (one clear line)
    instead of printing the usage and exiting."""

    def error(self, message):  # one clear line instead of argparse's exit
        raise UsageError(message)


def _shown(text: str) -> str:
    """``text`` for a message: an endless number is cut (its first digits, its length)."""
    return text if len(text) <= 24 else f"{text[:12]}… ({len(text)} characters)"


def parse_number(text: str, what: str, unit: str = "") -> float:
    """The finite number ``text`` (what :func:`float` reads) of the option ``what``; a value that is
    not a number, ``nan``, ``inf`` or too large for a float raises :class:`UsageError` naming ``what``
    and its ``unit``.

    >>> parse_number(" 26 ", "--touchdown-deg", "deg")
    26.0
    """
    u = f" [{unit}]" if unit else ""
    try:
        v = float(text)
    except (ValueError, TypeError):
        raise UsageError(f"{what} must be a number{u}, got {_shown(str(text))!r}") from None
    if math.isnan(v) or (math.isinf(v) and re.search(r"inf", str(text), re.IGNORECASE)):
        raise UsageError(f"{what} must be a finite number{u}, got {_shown(str(text))!r}")
    if math.isinf(v):
        raise UsageError(f"{what} {_shown(str(text).strip())} is out of range: larger than any float "
                         f"({sys.float_info.max:.2g}){u}")
    return v


class Number:
    """An argparse ``type``: a finite number in ``unit`` (:func:`parse_number`); ``positive``: > 0;
    ``within``: |value| <= within (in ``unit``). argparse names the option in its message
    (``argument --speed: must be > 0 m/s, got -3``), so an error names the option and its unit,
    never the library's name of the quantity.

    >>> Number("m/s")("1.5")
    1.5
    >>> Number("m/s", positive=True)("-3")
    Traceback (most recent call last):
    ...
    argparse.ArgumentTypeError: must be > 0 m/s, got -3
    """

    def __init__(self, unit: str = "", *, positive: bool = False, within: float | None = None):
        self.unit = unit
        self.positive = positive
        self.within = within
        self.__name__ = "number"

    def __call__(self, text: str) -> float:
        try:
            v = parse_number(text, "", self.unit)
        except UsageError as exc:
            raise argparse.ArgumentTypeError(str(exc).lstrip()) from None
        u = f" {self.unit}" if self.unit else ""
        if self.positive and not v > 0:
            raise argparse.ArgumentTypeError(f"must be > 0{u}, got {v:g}")
        if self.within is not None and not abs(v) <= self.within:
            raise argparse.ArgumentTypeError(f"must be within ±{self.within:g}{u}, got {v:g}")
        return v

    def __repr__(self):
        return f"Number({self.unit!r})"


def parse_floats(text: str, what: str, unit: str = "") -> list[float]:
    """The finite numbers of a comma-separated list (spaces around an item ignored); an empty item
    (``1,,7``, ``1,7,``), an item that is not a number, ``nan``, ``inf`` or a number too large for a
    float raises :class:`UsageError` naming the option ``what``."""
    items = str(text).split(",")
    vals = []
    for i, item in enumerate(items, 1):
        if not item.strip():
            if len(items) == 1:
                raise UsageError(f"{what} is empty: give comma-separated numbers")
            raise UsageError(f"{what} has an empty item (number {i} of {_shown(str(text))!r}): give one number "
                             f"between each pair of commas")
        try:
            v = float(item)
        except ValueError:
            raise UsageError(f"{what} must be comma-separated numbers, got {_shown(str(text))!r} "
                             f"(item {i}: {_shown(item.strip())!r})") from None
        if not math.isfinite(v):
            parse_number(item, f"{what} item {i}:", unit)
        vals.append(v)
    return vals


def assignments(items, option: str, error=UsageError) -> dict:
    """``NAME=VALUE`` option values (``--param``, ``--drive``) as {NAME: float}; a malformed item
    raises ``error`` naming the option."""
    out = {}
    for item in items or []:
        if "=" not in item:
            raise error(f"{option} takes NAME=VALUE, got {item!r}")
        k, v = item.split("=", 1)
        if k.strip() in out:
            raise error(f"{option} {k.strip()} given twice ({k.strip()}={out[k.strip()]:g} and {item.strip()}): "
                        f"give each name once")
        try:
            out[k.strip()] = parse_number(v, f"{option} {k.strip()}:")
        except UsageError as exc:
            raise error(str(exc).replace(": must be a number", ": value must be a number")) from None
    return out


def touchdown_option_words(message: str, model) -> str:
    """A library message in the words of the command line: a map input named as ``|name|`` (the
    library's key of a touchdown angle, e.g. the toe-stub advice "increase |touchdown_angle|") is
    followed by the option that sets it and its unit.

    >>> from stridemap.core.model import get_model
    >>> touchdown_option_words("raise the apex height or increase |touchdown_angle|", get_model("slip"))
    'raise the apex height or increase |touchdown_angle| (--touchdown-deg, in deg)'
    """
    for name in model.input_names:
        message = message.replace(f"|{name}|", f"|{name}| (--touchdown-deg, in deg)")
    return message


def require(args, *names) -> None:
    """Raise :class:`UsageError` naming the options (``apex_height`` → ``--apex-height``) of
    ``names`` that ``args`` lacks (None)."""
    missing = [n for n in names if getattr(args, n) is None]
    if missing:
        raise UsageError("missing " + ", ".join("--" + n.replace("_", "-") for n in missing))


def option_name(dest: str) -> str:
    """The option of an argparse ``dest``: ``apex_height`` → ``--apex-height``."""
    return "--" + dest.replace("_", "-")


def refuse_together(args, first: str, others, why: str) -> None:
    """Raise :class:`UsageError` if the option ``first`` (an argparse dest) is given together with
    any of ``others``: the message names both options and says ``why`` they conflict."""
    if getattr(args, first, None) in (None, False, []):
        return
    given = [o for o in others if getattr(args, o, None) not in (None, False, [])]
    if given:
        raise UsageError(f"{option_name(first)} and {'/'.join(option_name(o) for o in given)} "
                         f"cannot be given together: {why}")


#: The most strides a command runs (``simulate --strides``, ``control --strides``,
#: ``control --step-limits``) unless the environment variable :data:`MAX_STRIDES_ENV` raises it:
#: 10000 Scout II strides take a few minutes.
MAX_STRIDES = 10000
#: The environment variable that raises :data:`MAX_STRIDES`.
MAX_STRIDES_ENV = "STRIDEMAP_MAX_STRIDES"


def max_strides() -> int:
    """:data:`MAX_STRIDES`, or the positive integer in ``$STRIDEMAP_MAX_STRIDES``."""
    text = os.environ.get(MAX_STRIDES_ENV, "").strip()
    if not text:
        return MAX_STRIDES
    try:
        n = int(text)
    except ValueError:
        n = 0
    if n < 1:
        raise UsageError(f"{MAX_STRIDES_ENV} must be a positive whole number of strides, got {text!r}")
    return n


def stride_count(n: int, what: str, lower: int = 1) -> int:
    """``n`` if it is in [``lower``, :func:`max_strides`], else :class:`UsageError` naming the
    option ``what``, the bound and how to raise it."""
    if n < lower:
        raise UsageError(f"{what} must be >= {lower}, got {n}")
    top = max_strides()
    if n > top:
        raise UsageError(f"{what} must be at most {top} strides, got {n}; set {MAX_STRIDES_ENV} to allow a "
                         f"longer run")
    return n


#: Options whose value is a comma-separated list that may start with a minus sign.
LIST_OPTIONS = ("--state", "--guess", "--poles", "--q", "--r")


def join_negative_lists(argv) -> list:
    """``--state -1,5`` → ``--state=-1,5`` for the :data:`LIST_OPTIONS`: argparse takes a value
    that starts with ``-`` and is not a plain number for an option and refuses it ("expected one
    argument")."""
    out, i = [], 0
    while i < len(argv):
        a = argv[i]
        if a in LIST_OPTIONS and i + 1 < len(argv) and re.match(r"-[\d.]", argv[i + 1]):
            out.append(f"{a}={argv[i + 1]}")
            i += 2
            continue
        out.append(a)
        i += 1
    return out
