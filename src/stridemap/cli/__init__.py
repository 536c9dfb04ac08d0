"""The ``stridemap`` command line: one module per command, the shared parsing and output named publicly.

Example
-------
>>> from stridemap.cli import main
>>> main(["map", "slip", "--state", "1,7", "--touchdown-deg", "28"])  # doctest: +ELLIPSIS
slip ...
0
"""
from .app import EXIT_BROKEN_PIPE, EXIT_INTERRUPTED, main

__all__ = ["main", "EXIT_INTERRUPTED", "EXIT_BROKEN_PIPE"]
