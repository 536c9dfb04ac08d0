"""The ``stridemap`` command line: one module per command, the shared parsing and output named publicly."""
from .app import EXIT_BROKEN_PIPE, EXIT_INTERRUPTED, main

__all__ = ["main", "EXIT_INTERRUPTED", "EXIT_BROKEN_PIPE"]
