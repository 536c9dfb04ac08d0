"""Signals: holding off Ctrl-C while something must not be interrupted.

Example
-------
>>> import signal
>>> from stridemap.util.signals import sigint_ignored
>>> with sigint_ignored():
...     signal.getsignal(signal.SIGINT) is signal.SIG_IGN
True
>>> signal.getsignal(signal.SIGINT) is signal.SIG_IGN
False
"""
from __future__ import annotations

import contextlib
import signal
import threading

__all__ = ["sigint_ignored"]


@contextlib.contextmanager
def sigint_ignored():
    """SIGINT (Ctrl-C) ignored inside the block, the previous handler restored after it.

    Used while the partial results of a first Ctrl-C are written, and while worker processes are
    started (they inherit the ignored SIGINT, so only the parent handles Ctrl-C). Signal handlers
    can be set only in the main thread: elsewhere nothing changes.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)
