"""What CasADi prints on file descriptor 2, filtered or captured.

CasADi's C++ code writes to the process's stderr (fd 2) directly, not through ``sys.stderr``: its
notice that event support is experimental (casadi 3.8) on every integrator with events, and, when
an evaluation fails, SUNDIALS's message followed by a dump of the failed call's inputs. The two
context managers here redirect fd 2 to a temporary file for the duration of a block:

* :func:`quiet_casadi_event_warning` drops the notice and passes everything else on;
* :func:`captured_stderr` also hands the text to the block's caller, which may report a failure
  itself (the CVODES path turns it into an :class:`~stridemap.errors.IntegrationError`).

Redirections are serialised across threads: fd 2 belongs to the whole process, and a thread
restoring it while another's redirection is active would lose that one's output.

Example
-------
>>> with captured_stderr() as err:
...     pass
>>> err
['', True]
"""
from __future__ import annotations

import contextlib
import os
import sys
import tempfile
import threading

__all__ = ["captured_stderr", "quiet_casadi_event_warning"]

_EXPERIMENTAL = "Event support is experimental"
#: File descriptor 2 is process-wide: one redirection at a time (else a thread restores another's).
_STDERR_LOCK = threading.RLock()


@contextlib.contextmanager
def quiet_casadi_event_warning():
    """Drop CasADi's 'Event support is experimental' notice (printed by C++ on stderr).

    Event support is experimental in casadi 3.8; the project pins the version and
    guards the known traps with tests, so the notice is noise for users. Any
    other stderr output is passed through. Redirections are serialised: fd 2 belongs
    to the whole process.
    """
    with _STDERR_LOCK:
        with _redirect_stderr():
            yield


@contextlib.contextmanager
def _redirect_stderr():
    """fd 2 redirected to a temporary file for the block; afterwards its lines, without CasADi's
    experimental-event notice, are written to ``sys.stderr`` (the caller holds the lock)."""
    try:
        fd = sys.stderr.fileno()
    except (AttributeError, OSError, ValueError):
        yield
        return
    sys.stderr.flush()
    saved = os.dup(fd)
    with tempfile.TemporaryFile(mode="w+b") as tmp:
        os.dup2(tmp.fileno(), fd)
        try:
            yield
        finally:
            os.dup2(saved, fd)
            os.close(saved)
            tmp.seek(0)
            rest = [ln for ln in tmp.read().decode(errors="replace").splitlines(True) if _EXPERIMENTAL not in ln]
            if rest:
                sys.stderr.write("".join(rest))


@contextlib.contextmanager
def captured_stderr():
    """Capture fd 2 for the block (serialised with the other redirections).

    Yields
    ------
    list
        ``[text, forward]``: after the block ``text`` holds what was written. Unless the block
        raised or set ``forward`` to False (a failure it reports itself), the text without
        CasADi's experimental-event notice is passed on to stderr.
    """
    out = ["", True]
    with _STDERR_LOCK:
        try:
            fd = sys.stderr.fileno()
        except (AttributeError, OSError, ValueError):
            yield out
            return
        sys.stderr.flush()
        saved = os.dup(fd)
        ok = False
        with tempfile.TemporaryFile(mode="w+b") as tmp:
            os.dup2(tmp.fileno(), fd)
            try:
                yield out
                ok = True
            finally:
                os.dup2(saved, fd)
                os.close(saved)
                tmp.seek(0)
                out[0] = tmp.read().decode(errors="replace")
    rest = [ln for ln in out[0].splitlines(True) if _EXPERIMENTAL not in ln]
    if ok and out[1] and rest:
        sys.stderr.write("".join(rest))
