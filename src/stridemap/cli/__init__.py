"""The ``stridemap`` command line: one module per command group, shared parsing and output."""
from .app import EXIT_BROKEN_PIPE, EXIT_INTERRUPTED, main

__all__ = ["main", "EXIT_INTERRUPTED", "EXIT_BROKEN_PIPE"]
