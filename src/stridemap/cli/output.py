"""What the command line writes, and how it ends under pipes and signals.

Every command prints through :func:`echo`: an error writing stdout becomes an
:class:`OutputError`, handled once by :func:`stridemap.cli.app.main` (a reader that went away:
exit status :data:`EXIT_BROKEN_PIPE`, quietly; any other error: one line on stderr and exit
status 1). ``--json`` output is one object of the schema :data:`SCHEMA_VERSION` (the JSON Schema
file :data:`SCHEMA_FILE`, shipped in the package): :func:`json_document` adds the version and the
command to a command's fields, :func:`error_json` is an error as ``{"class", "message"}``.
Messages go to stderr through :func:`echo_err`, one line each, and never fail. A stdout
that is missing or closed before the command starts (``stridemap models >&-``: Python then sets
``sys.stdout`` to None, and ``print`` would write nothing without an error) is found by
:func:`check_stdout` before any work, and is the same one line and exit status 1.

Example
-------
>>> echo("next apex: y = 1")
next apex: y = 1
>>> EXIT_INTERRUPTED, EXIT_BROKEN_PIPE
(130, 141)
>>> json_document("derive", {"name": "my_slip"})
{'schema_version': 'stridemap/1', 'command': 'derive', 'name': 'my_slip'}
>>> error_json(ValueError("--speed must be a number [m/s]"))
{'class': 'ValueError', 'message': '--speed must be a number [m/s]'}
"""
from __future__ import annotations

import errno
import json
import os
import signal
import sys
from pathlib import Path

__all__ = ["EXIT_INTERRUPTED", "EXIT_BROKEN_PIPE", "OutputError", "check_stdout", "echo", "echo_err", "flush_stdout",
           "stdout_to_devnull", "one_line_warning", "SCHEMA_VERSION", "SCHEMA_FILE", "json_document", "error_json",
           "echo_json", "load_schema"]

#: Exit status after Ctrl-C (128 + SIGINT).
EXIT_INTERRUPTED = 128 + signal.SIGINT
#: Exit status when the reader of stdout went away (128 + SIGPIPE).
EXIT_BROKEN_PIPE = 128 + signal.SIGPIPE


#: The version of the JSON output of every command (the ``schema_version`` field of each object).
SCHEMA_VERSION = "stridemap/1"
#: The JSON Schema (draft 2020-12) of every command's ``--json`` output, shipped in the package.
SCHEMA_FILE = Path(__file__).with_name("schema") / "stridemap-1.json"


def json_document(command: str | None, fields: dict) -> dict:
    """One ``--json`` object: ``schema_version`` (:data:`SCHEMA_VERSION`) and ``command`` (None
    when the command line named none), then ``fields``."""
    return {"schema_version": SCHEMA_VERSION, "command": command, **fields}


def error_json(exc: BaseException, message: str | None = None) -> dict:
    """An error as JSON: ``{"class": <the exception's class name>, "message": <its one line>}``
    (``message`` instead of ``str(exc)`` when given)."""
    return {"class": type(exc).__name__, "message": str(exc) if message is None else message}


def echo_json(command: str, fields: dict) -> None:
    """Print :func:`json_document` of ``command`` and ``fields`` (indented, through :func:`echo`)."""
    echo(json.dumps(json_document(command, fields), indent=2))


def load_schema() -> dict:
    """The JSON Schema of :data:`SCHEMA_FILE` as a dict."""
    with open(SCHEMA_FILE, encoding="utf-8") as fh:
        return json.load(fh)


class OutputError(Exception):
    """Writing stdout failed; ``error`` is the OSError (BrokenPipeError: the reader left)."""

    def __init__(self, error: OSError):
        super().__init__(str(error))
        self.error = error


def _closed() -> OutputError:
    return OutputError(OSError(errno.EBADF, "stdout is closed"))


def check_stdout() -> None:
    """Raise an :class:`OutputError` if there is no stdout to write to: ``sys.stdout`` is None (file
    descriptor 1 was closed when Python started), closed, or a file whose descriptor is closed.
    A stream without a descriptor (captured in-process) is fine."""
    out = sys.stdout
    if out is None or getattr(out, "closed", False):
        raise _closed()
    try:
        fd = out.fileno()
    except (AttributeError, OSError, ValueError):
        return
    try:
        os.fstat(fd)
    except OSError:
        raise _closed() from None


def echo(text: str = "", *, flush: bool = False) -> None:
    """``print(text)`` to stdout (``flush``: at once, for output that streams); an OSError, or a
    missing or closed stdout, becomes an :class:`OutputError` (handled once, in main)."""
    if sys.stdout is None:
        raise _closed()
    try:
        print(text, flush=flush)
    except OSError as exc:
        raise OutputError(exc) from None
    except ValueError:               # "I/O operation on closed file"
        raise _closed() from None


def flush_stdout() -> None:
    """Flush stdout now, so that an unwritable stdout fails here (an :class:`OutputError`), not at
    interpreter exit."""
    try:
        if sys.stdout is not None and not sys.stdout.closed:
            sys.stdout.flush()
    except OSError as exc:
        raise OutputError(exc) from None


def echo_err(text: str) -> None:
    """One line on stderr; a stderr nobody reads is not an error."""
    try:
        print(text, file=sys.stderr, flush=True)
    except (OSError, ValueError, AttributeError):
        pass


def stdout_to_devnull() -> None:
    """Point the stdout file descriptor at /dev/null, so that the interpreter's own flush of
    what is still buffered (at exit) cannot fail again (the Python docs' SIGPIPE recipe)."""
    try:
        fd = sys.stdout.fileno()
    except (AttributeError, OSError, ValueError):
        return                  # not a real file (e.g. captured in-process): nothing at exit
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, fd)
    finally:
        os.close(devnull)


def one_line_warning(message, category, filename, lineno, file=None, line=None):
    """Warnings on the command line as one line each (no source excerpt): a
    :func:`warnings.showwarning` replacement."""
    try:
        (file or sys.stderr).write(f"warning: {message}\n")
    except OSError:
        pass
