"""A spec that cannot run: :class:`SpecError`, and the TOML line it points at.

:mod:`tomllib` gives values without positions; :func:`key_lines` recovers the 1-based line of every
table and key of the text, and :class:`SpecLines` turns a key path into that line (or its nearest
enclosing table's) for an error message.

Example
-------
>>> lines = SpecLines('model = "scout2"\\n[axes]\\nxdot = {start = 1, stop = 2, num = 3}\\n', "s.toml")
>>> lines.of("axes", "xdot", "num"), lines.of("axes", "y"), lines.of("options")
(3, 2, None)
>>> str(lines.error("axis xdot is empty", "axes", "xdot"))
's.toml line 3: axis xdot is empty'
"""
from __future__ import annotations

import re

__all__ = ["SpecError", "SpecLines", "key_lines"]


class SpecError(ValueError):
    """A spec that cannot run; ``line`` is its 1-based line in the TOML text (None if unknown)."""

    def __init__(self, message: str, line: int | None = None, source: str | None = None):
        self.line = line
        self.source = source
        where = " ".join(w for w in (source or "spec", f"line {line}" if line else "") if w)
        super().__init__(f"{where}: {message}")


_HEADER = re.compile(r"^\s*\[\s*([^\[\]]+?)\s*\]\s*(#.*)?$")
_KEY = re.compile(r"^\s*([A-Za-z0-9_.\"' -]+?)\s*=")


def key_lines(text: str) -> dict:
    """Map each key path (tuple) to its 1-based line: tables, keys, and the keys of inline tables."""
    lines = {}
    table = ()
    for n, line in enumerate(text.splitlines(), 1):
        h = _HEADER.match(line)
        if h:
            table = tuple(p.strip().strip("\"'") for p in h.group(1).split("."))
            lines.setdefault(table, n)
            continue
        k = _KEY.match(line)
        if k:
            path = table + tuple(p.strip().strip("\"'") for p in k.group(1).split("."))
            lines.setdefault(path, n)
            # inline table keys on the same line: {start = 1, ...}
            brace = line.find("{")
            if brace >= 0:
                for sub in re.findall(r"([A-Za-z0-9_]+)\s*=", line[brace:]):
                    lines.setdefault(path + (sub,), n)
    return lines


class SpecLines:
    """The lines of a spec's keys (``text`` None: none known) and its ``source`` (file name or None),
    to make :class:`SpecError` s that point at a key."""

    def __init__(self, text: str | None, source: str | None):
        self.map = key_lines(text) if text is not None else {}
        self.source = source

    def of(self, *path) -> int | None:
        """Line of the key ``path`` (e.g. ``("options", "tol")``), else of its nearest table, else None."""
        while path:
            if path in self.map:
                return self.map[path]
            path = path[:-1]
        return None

    def error(self, msg: str, *path) -> SpecError:
        """A SpecError at the line of ``path`` (:meth:`of`)."""
        return SpecError(msg, self.of(*path), self.source)

    def at(self, msg: str, line: int | None) -> SpecError:
        """A SpecError at ``line`` (None: no line)."""
        return SpecError(msg, line, self.source)
