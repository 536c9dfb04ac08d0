"""Reading the command line: the parser that reports bad input as a :class:`UsageError`, number
lists, ``NAME=VALUE`` assignments and required options.

Bad input is one line on stderr and exit status 2 (:func:`stridemap.cli.app.main` turns a
:class:`UsageError` into that).

Example
-------
>>> parse_floats("0.38, 0,1.4,2.0944", "--guess")
[0.38, 0.0, 1.4, 2.0944]
>>> assignments(["k=21000", "b = 5"], "--param")
{'k': 21000.0, 'b': 5.0}
>>> join_negative_lists(["map", "slip", "--state", "-1,5"])
['map', 'slip', '--state=-1,5']
"""
from __future__ import annotations

import argparse
import math
import re

__all__ = ["UsageError", "CommandParser", "parse_floats", "assignments", "require", "LIST_OPTIONS",
           "join_negative_lists"]


class UsageError(Exception):
    """Bad command-line input (exit status 2)."""


class CommandParser(argparse.ArgumentParser):
    """An :class:`argparse.ArgumentParser` whose errors raise :class:`UsageError` (one clear line)
    instead of printing the usage and exiting."""

    def error(self, message):  # one clear line instead of argparse's exit
        raise UsageError(message)


def parse_floats(text: str, what: str) -> list[float]:
    """The finite numbers of a comma-separated list (spaces ignored, empty items skipped); anything
    else raises :class:`UsageError` naming the option ``what``."""
    try:
        vals = [float(v) for v in text.replace(" ", "").split(",") if v != ""]
    except ValueError:
        raise UsageError(f"{what} must be comma-separated numbers, got {text!r}") from None
    if not all(math.isfinite(v) for v in vals):
        raise UsageError(f"{what} must be finite numbers, got {text!r}")
    return vals


def assignments(items, option: str, error=UsageError) -> dict:
    """``NAME=VALUE`` option values (``--param``, ``--drive``) as {NAME: float}; a malformed item
    raises ``error`` naming the option."""
    out = {}
    for item in items or []:
        if "=" not in item:
            raise error(f"{option} takes NAME=VALUE, got {item!r}")
        k, v = item.split("=", 1)
        try:
            out[k.strip()] = float(v)
        except ValueError:
            raise error(f"{option} {k}: value must be a number, got {v!r}") from None
    return out


def require(args, *names) -> None:
    """Raise :class:`UsageError` naming the options (``apex_height`` → ``--apex-height``) of
    ``names`` that ``args`` lacks (None)."""
    missing = [n for n in names if getattr(args, n) is None]
    if missing:
        raise UsageError("missing " + ", ".join("--" + n.replace("_", "-") for n in missing))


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
