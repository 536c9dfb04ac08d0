"""Compiled evaluation: CasADi Functions code-generated to C and loaded back.

``compile_function`` writes C for a set of Functions (``casadi.CodeGenerator``),
builds a shared library with the system C compiler and loads it with
``casadi.external``. Libraries are cached under ``$STRIDEMAP_CACHE`` (default
``~/.cache/stridemap``), keyed by a hash of the serialised Functions, so a
library is built once per machine and model version. Without a compiler the
interpreted Functions are used (``compiler_available()`` tells which).

Example
-------
>>> import casadi as ca
>>> from stridemap.compiled import compile_functions, compiler_available
>>> x = ca.SX.sym("x")
>>> f = ca.Function("square_plus_one", [x], [x ** 2 + 1])
>>> float(compile_functions("doc_example", [f])["square_plus_one"](3.0)) if compiler_available() else 10.0
10.0
"""
from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import casadi as ca

__all__ = ["compile_functions", "compiler_available", "cache_dir"]


def cache_dir() -> Path:
    root = os.environ.get("STRIDEMAP_CACHE") or os.path.join(os.path.expanduser("~"), ".cache", "stridemap")
    return Path(root)


def _compiler() -> str | None:
    for cc in (os.environ.get("CC"), "gcc", "cc", "clang"):
        if cc and shutil.which(cc):
            return cc
    return None


def compiler_available() -> bool:
    return _compiler() is not None


def compile_functions(name: str, functions, *, flags=("-O3", "-march=native"), extra_source: str = "",
                      exports=None) -> dict[str, ca.Function]:
    """Compile ``functions`` into one cached shared library; return the loaded Functions.

    ``extra_source`` is C appended to the generated file (it may call the generated
    functions); ``exports`` names the functions to load (default: those of ``functions``),
    which may be external-API functions defined in ``extra_source``.
    Raises ``RuntimeError`` if no C compiler is found or compilation fails.
    """
    cc = _compiler()
    if cc is None:
        raise RuntimeError("no C compiler found (set CC or install gcc) for compiled evaluation")
    h = hashlib.sha256()
    h.update(ca.__version__.encode())
    h.update(" ".join(flags).encode())
    for f in functions:
        h.update(f.serialize().encode())
    h.update(extra_source.encode())
    key = h.hexdigest()[:16]
    out = cache_dir() / f"{name}_{key}.so"
    if not out.exists():
        out.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory() as tmp:
            cfile = f"{name}_{key}.c"
            cg = ca.CodeGenerator(cfile, {"with_header": False})
            for f in functions:
                cg.add(f)
            cg.generate(tmp + os.sep)
            if extra_source:
                with open(Path(tmp) / cfile, "a") as fh:
                    fh.write("\n" + extra_source)
            so_tmp = Path(tmp) / "lib.so"
            cmd = [cc, *flags, "-fPIC", "-shared", str(Path(tmp) / cfile), "-o", str(so_tmp), "-lm"]
            res = subprocess.run(cmd, capture_output=True, text=True)
            if res.returncode != 0:
                raise RuntimeError(f"compiling {name} failed: {res.stderr[-2000:]}")
            # atomic publish: concurrent processes may compile the same key
            fd, part = tempfile.mkstemp(dir=out.parent, suffix=".part")
            os.close(fd)
            shutil.copyfile(so_tmp, part)
            os.replace(part, out)
    exports = [f.name() for f in functions] if exports is None else list(exports)
    return {n: ca.external(n, str(out)) for n in exports}
