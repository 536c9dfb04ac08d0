"""The built-in templates of stridemap, written with :mod:`stridemap.derive.template`.

Each module defines ``template()`` returning a fresh :class:`~stridemap.derive.template.Template`;
``make derive`` writes every one of them into ``generated/`` (:data:`BUILTIN`).

Example
-------
>>> from stridemap.derive.templates import BUILTIN
>>> [p.name for p in BUILTIN]
['scout2.py', 'slip.py']
"""
from pathlib import Path

#: the built-in template files, in name order
BUILTIN = tuple(sorted(p for p in Path(__file__).parent.glob("*.py") if p.name != "__init__.py"))
