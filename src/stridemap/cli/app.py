"""Command-line interface: ``stridemap map | solve | family | control | simulate | sweep | models | derive``.

All numbers on the command line are SI units, angles in degrees only where a
flag ends in ``-deg``; JSON output is SI and radians throughout. Bad input is one
line on stderr and exit status 2; a stride or solve that fails is exit status 1
(``--json`` then also prints ``{"schema_version": ..., "command": ..., "converged": false, "error":
{"class": ..., "message": ...}}``). Every ``--json`` object is of one JSON Schema, shipped in the
package (:data:`~stridemap.cli.output.SCHEMA_FILE`, documented in docs/cli.md).

MODEL, for every command that takes one, is a registered name (``stridemap models`` lists
them: the built-ins and the ``stridemap.templates`` entry points of installed packages) or
the path of a template file (derived on the fly into the cache; needs the ``derive`` extra)
or of a module written by ``stridemap derive``. What a command offers a model is read from
its metadata: the number of touchdown angles, the state names, the schemes
(``--neutral`` for one leg without pitch, the symmetric scheme for two legs on a pitching
body) and the pins.

Pipes and signals, for every command:

* stdout closed by its reader (``stridemap ... | head -n 0``): the command ends
  quietly with exit status 141 (128 + SIGPIPE, what the shell reports for a
  program killed by SIGPIPE, so ``set -o pipefail`` sees it); any other error
  writing stdout (e.g. a full disk) is one line on stderr and exit status 1, and so is a
  stdout that is closed before the command starts (``stridemap models >&-``): that is found
  before any work is done.
* Ctrl-C (SIGINT): one line on stderr and exit status 130 (128 + SIGINT). What was
  computed is kept: ``simulate`` has printed each stride as it came (``--json``: the strides
  completed, with ``"interrupted": true``), ``family`` prints the points completed so far and
  ``control`` its fixed point and controller (``--json``: with ``"interrupted": true``); ``map``
  and ``solve``, which keep nothing partial, print ``{..., "converged": false, "interrupted": true,
  "error": {"class": "KeyboardInterrupt", ...}}`` with ``--json``.

Bad input, for every command: an empty item in a number list (``1,,7``), a number too large
for a float (``1e400``), ``nan`` or ``inf`` is refused naming the option and its unit
(:mod:`stridemap.cli.parsing`); two options of which one would override or be ignored for the
other are refused naming both (:mod:`stridemap.cli.scheme`, :mod:`stridemap.cli.robot`); a run
of strides is bounded (:data:`~stridemap.cli.parsing.MAX_STRIDES`, raised by
``$STRIDEMAP_MAX_STRIDES``).
* ``family --csv FILE`` writes to a hidden temporary file next to FILE and renames
  it over FILE only when the family is complete (:mod:`stridemap.util.atomic`): a run
  that fails leaves an existing FILE untouched; an interrupted one also leaves
  FILE untouched and writes the rows of the points completed so far (header,
  whole rows) to ``<stem>.partial.csv`` next to it (``family.csv`` →
  ``family.partial.csv``), which the one-line message names.

Example
-------
>>> from stridemap.cli.app import main
>>> main(["solve", "slip", "--apex-height", "1", "--speed", "7", "--neutral"])  # doctest: +ELLIPSIS
slip neutral fixed point: converged ...
0
"""
from __future__ import annotations

import argparse
import sys

from ..errors import NoConvergenceError, StrideError, is_interrupt
from ..core.model import get_model
from . import control, derive, family, models, simulate, solve, sweep
from . import map as map_command
from .options import add_model_options
from ..util.signals import sigint_ignored
from .output import (EXIT_BROKEN_PIPE, EXIT_INTERRUPTED, OutputError, check_stdout, echo_err, echo_json,
                     error_json, flush_stdout, one_line_warning, stdout_to_devnull)
from .parsing import CommandParser, UsageError, join_negative_lists, touchdown_option_words

__all__ = ["main", "build_parser", "command_of", "COMMANDS", "EXIT_INTERRUPTED", "EXIT_BROKEN_PIPE"]

#: The command modules, in the order ``stridemap --help`` lists them; each has
#: ``add_parser(sub, common)``, which adds its subparser with the command as its ``func``.
COMMANDS = (map_command, solve, family, control, simulate, models, derive, sweep)


def build_parser():
    """The ``stridemap`` parser: one subparser per module of :data:`COMMANDS`."""
    from .. import __version__
    ap = CommandParser(prog="stridemap", description="Exact return maps, fixed points and stability of "
                       "legged-locomotion templates: the built-ins (SLIP, Scout II bounding), registered ones "
                       "(stridemap models) and template files given by path.")
    ap.add_argument("--version", action="version", version=f"stridemap {__version__}")
    sub = ap.add_subparsers(dest="command", parser_class=CommandParser)
    for command in COMMANDS:
        command.add_parser(sub, add_model_options)
    return ap


def main(argv=None) -> int:
    """Run the command line; returns the exit status (0, 1 failure, 2 usage, 130, 141)."""
    argv = join_negative_lists(sys.argv[1:] if argv is None else list(argv))
    want_json = "--json" in argv
    import warnings
    saved = warnings.showwarning
    warnings.showwarning = one_line_warning
    try:
        return _main(argv, want_json)
    finally:
        warnings.showwarning = saved


def _main(argv, want_json) -> int:
    try:
        check_stdout()               # no stdout at all: say so before computing anything
        code = _dispatch(argv, want_json)
        flush_stdout()               # an unwritable stdout fails here, not at interpreter exit
        return code
    except OutputError as exc:
        stdout_to_devnull()
        if isinstance(exc.error, BrokenPipeError):
            return EXIT_BROKEN_PIPE
        echo_err(f"error: cannot write the output: {exc.error.strerror or exc.error}")
        return 1


def _dispatch(argv, want_json) -> int:
    args = None
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
        if not getattr(args, "command", None):
            names = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction)).choices
            raise UsageError(f"choose a command: {', '.join(names)} (see stridemap --help)")
        if args.model is not None:
            get_model(args.model)
        return args.func(args)
    except (UsageError, ValueError) as exc:
        return _fail(exc, f"error: {exc}", argv, want_json, 2)
    except (StrideError, NoConvergenceError) as exc:
        text = _option_words(str(exc), args)
        return _fail(exc, f"error: {type(exc).__name__}: {text}", argv, want_json, 1, text)
    except OSError as exc:           # an output file that cannot be written, a full disk
        return _fail(exc, f"error: {exc}", argv, want_json, 1)
    except BaseException as exc:
        if not is_interrupt(exc):
            raise
        with sigint_ignored():
            echo_err("interrupted")
            if want_json:
                echo_json(command_of(argv), {"converged": False, "interrupted": True,
                                             "error": {"class": "KeyboardInterrupt", "message": "interrupted"}})
        return EXIT_INTERRUPTED


def command_of(argv) -> str | None:
    """The command named on the command line ``argv`` (its first word, if that is a command), or None.

    >>> command_of(["solve", "slip", "--neutral"]), command_of(["--version"])
    ('solve', None)
    """
    names = {c.__name__.rsplit(".", 1)[-1] for c in COMMANDS}
    first = next((a for a in argv if not a.startswith("-")), None)
    return first if first in names else None


def _option_words(text, args):
    """``text`` with the model's touchdown inputs named by their option (:func:`touchdown_option_words`)."""
    name = getattr(args, "model", None)
    if name is None or not hasattr(args, "touchdown_deg"):
        return text
    try:
        return touchdown_option_words(text, get_model(name))
    except ValueError:
        return text


def _fail(exc, msg, argv, want_json, code, text=None):
    echo_err(msg)
    if want_json:
        echo_json(command_of(argv), {"converged": False, "error": error_json(exc, text)})
    return code


if __name__ == "__main__":
    sys.exit(main())
