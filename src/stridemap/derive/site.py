"""Where a vocabulary object is written in a template file, so that a refusal names the line.

A :class:`Site` is the file and line of the call that built a :class:`~stridemap.derive.Template`
(the frame that called the constructor, found by :func:`caller_site`); :meth:`Site.locate` finds,
in that file's source, the line of one keyword argument of the call (``sequences=``,
``cycle=``) and, for a dict-valued keyword, of one of its keys (the sequence ``"hop"``), so a
message reads ``my_template.py:47: my_hop: sequence 'hop' ...``. Where the source cannot be read
(an interactive session) or the keyword is not written out (``Template(**args)``), the call's own
line is used.

Example
-------
>>> site = Site("<doc>", 3)
>>> site.locate("sequences", "hop")
'<doc>:3'
"""
from __future__ import annotations

import ast
import dataclasses
import os
import sys
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

__all__ = ["Site", "caller_site"]

_HERE = str(Path(__file__).resolve().parent) + os.sep


@dataclass(frozen=True)
class Site:
    """A call in a source file: ``filename`` (as the interpreter names it), 1-based ``line`` and the
    name of what is called there (``callee``)."""

    filename: str
    line: int
    callee: str = "Template"

    def __str__(self) -> str:
        return f"{self.filename}:{self.line}"

    def locate(self, keyword: str | None = None, key=None) -> str:
        """``file:line`` of the keyword argument ``keyword`` of the call at this site (of the entry
        ``key`` where its value is a dict literal); the call's line where it is not written out."""
        line = self.line
        call = _call_at(self.filename, self.line, self.callee)
        if call is not None and keyword is not None:
            for kw in call.keywords:
                if kw.arg == keyword:
                    line = kw.value.lineno
                    if key is not None and isinstance(kw.value, ast.Dict):
                        for k in kw.value.keys:
                            if isinstance(k, ast.Constant) and k.value == key:
                                line = k.lineno
                    break
        return f"{self.filename}:{line}"


def caller_site() -> Site | None:
    """The site of the first frame outside stridemap.derive and the dataclass machinery (the line of
    the user's ``Template(...)`` call); None without one."""
    frame = sys._getframe(1)
    skip = (_HERE, str(Path(dataclasses.__file__).resolve()))
    while frame is not None:
        name = frame.f_code.co_filename
        inside = name.startswith("<") and frame.f_code.co_name == "__init__"   # a dataclass __init__
        if not inside and not name.startswith(skip):
            return Site(name, frame.f_lineno)
        frame = frame.f_back
    return None


def _call_at(filename: str, line: int, callee: str):
    """The call of ``callee`` (a name or attribute) that spans ``line`` of ``filename``, innermost
    first; else the outermost call that starts on ``line``; None without one."""
    tree = _parse(filename)
    if tree is None:
        return None
    calls = [node for node in ast.walk(tree) if isinstance(node, ast.Call)
             and node.lineno <= line <= (node.end_lineno or node.lineno)]
    named = [c for c in calls if getattr(c.func, "id", getattr(c.func, "attr", None)) == callee]
    if named:
        return max(named, key=lambda c: (c.lineno, c.col_offset))
    here = [c for c in calls if c.lineno == line]
    return min(here, key=lambda c: c.col_offset) if here else None


def _parse(filename: str):
    path = Path(filename)
    try:
        stamp = path.stat().st_mtime_ns
    except OSError:
        return None
    return _parse_cached(str(path), stamp)


@lru_cache(maxsize=32)
def _parse_cached(filename: str, stamp: int):
    try:
        return ast.parse(Path(filename).read_text(errors="replace"))
    except (OSError, SyntaxError, ValueError):
        return None
