"""Compiled evaluation: CasADi Functions code-generated to C, built once, cached, loaded back.

``compile_functions`` writes C for a set of Functions (``casadi.CodeGenerator``), builds a
shared library with the system C compiler and loads it with ``casadi.external``. Without a
compiler the interpreted Functions are used (``compiler_available()`` tells which). The
cache is designed so that no state of the cache directory, the disk or the compiler can
crash or break the process: every problem ends in a working library, or in a
``RuntimeError`` with a one-line message, on which :class:`~stridemap.core.returnmap.ReturnMap`
falls back to interpreted CasADi.

Cache design
------------
* **Where.** ``$STRIDEMAP_CACHE`` (default ``~/.cache/stridemap``, see :func:`cache_dir`).
  If it cannot be used (it is a file, it is not writable, the disk is full, the library
  built there does not load), one :class:`CacheWarning` names the reason and a private
  per-user cache ``<tmp>/stridemap-cache-<uid>`` (mode 0700) is used; if that fails too,
  ``RuntimeError`` (one line) and the caller falls back to interpreted evaluation.
* **Key.** An entry ``<name>_<key>.so`` is keyed by the SHA-256 of: the CasADi version,
  the generated C source (identified by what CasADi's deterministic code generator makes
  it from: the serialised Functions, its options and ``extra_source``; the C's own
  SHA-256 is in the manifest), the flags, the
  compiler (``CC`` split like a shell command, so ``CC="ccache gcc"`` works; its resolved
  path and ``--version`` output) and the CPU target: the compiler's own expansion of the
  flags (``cc <flags> -### -E -``, which resolves ``-march=native`` to the concrete
  architecture and feature list), else the machine and ``/proc/cpuinfo`` flags. A home
  directory shared by two machines therefore keeps one entry per CPU target, never
  loading code built for another CPU (SIGILL). The compiler is probed once per process.
* **Integrity.** A manifest ``<name>_<key>.json`` records the library's size and SHA-256 at
  publish; the library is verified against it *before* it is loaded, so a truncated file
  is never mapped (SIGBUS) and a corrupt one never reaches the loader. An entry that fails
  the check or does not load is deleted and rebuilt once, with one ``CacheWarning``.
* **Publishing.** Building happens in ``<name>_<key>.build-<random>/`` inside the cache
  (the compiler's temporary files included, ``TMPDIR`` points there); the library and its
  manifest are renamed into place (atomic), so no partial entry and no ``.part`` file is
  left, whatever fails. Entries get the usual umask-respecting modes (0644/0755), so a
  cache shared between users works.
* **Concurrency.** Building holds an exclusive ``fcntl.flock`` on ``<name>_<key>.lock``:
  processes (and threads) needing the same entry wait for the first and then load its
  result instead of compiling again. A cache hit takes no lock and runs no compiler: it
  verifies the checksum (≈1 ms for a 1 MB library) and loads.
* **Compilers at once.** A library's translation units are compiled side by side, at most
  :func:`compile_jobs` at a time (``$STRIDEMAP_COMPILE_JOBS``, default the CPUs the process may
  use), then linked.
* **Interruption.** The compiler runs in its own process group under a small supervisor
  that kills the whole group when the calling process dies (it watches a pipe to it), so
  a SIGKILL leaves no orphan compiler. Build directories whose entry lock is free and that
  are older than :data:`STALE_SECONDS` are removed by later builds.

Example
-------
>>> import casadi as ca
>>> from stridemap.core.compiled import compile_functions, compiler_available
>>> x = ca.SX.sym("x")
>>> f = ca.Function("square_plus_one", [x], [x ** 2 + 1])
>>> float(compile_functions("doc_example", [f])["square_plus_one"](3.0)) if compiler_available() else 10.0
10.0
"""
from __future__ import annotations

import errno
import hashlib
import json
import os
import platform
import re
import shlex
import shutil
import stat
import subprocess
import sys
import tempfile
import threading
import time
import warnings
from contextlib import contextmanager
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import casadi as ca

try:
    import fcntl
except ImportError:  # not POSIX: entries are still published atomically, builds just do not wait
    fcntl = None

__all__ = ["compile_functions", "compiler_available", "cache_dir", "compile_jobs", "CacheWarning", "STALE_SECONDS"]

#: Age [s] after which a build directory whose entry lock is free counts as abandoned.
STALE_SECONDS = 3600.0

#: Bumped when the layout of entries or manifests changes (part of every key).
_FORMAT = 2
_BUILD_MARK = ".build-"


class CacheWarning(RuntimeWarning):
    """A compile-cache problem that was worked around (a rebuilt entry, a fallback cache)."""


class _CacheUnusable(Exception):
    """This cache directory cannot provide the entry; the next one (or interpreted) must."""


def cache_dir() -> Path:
    """The configured cache directory: ``$STRIDEMAP_CACHE``, default ``~/.cache/stridemap``."""
    root = os.environ.get("STRIDEMAP_CACHE") or os.path.join(os.path.expanduser("~"), ".cache", "stridemap")
    return Path(root)


def compile_jobs() -> int:
    """How many compilers a build runs at the same time: ``$STRIDEMAP_COMPILE_JOBS`` (a whole
    number >= 1), default the CPUs this process may use. A library's translation units (see
    :func:`compile_functions`) are compiled at most this many at a time; ``1`` builds them one
    after the other (on a machine shared with other work).

    A value that is not a whole number >= 1 raises ``ValueError`` naming the variable.

    >>> compile_jobs() >= 1
    True
    """
    raw = os.environ.get("STRIDEMAP_COMPILE_JOBS", "").strip()
    if not raw:
        try:
            return max(1, len(os.sched_getaffinity(0)))
        except (AttributeError, OSError):
            return max(1, os.cpu_count() or 1)
    if not re.fullmatch(r"[0-9]+", raw) or int(raw) < 1:
        raise ValueError(f"STRIDEMAP_COMPILE_JOBS must be a whole number >= 1 (the compilers a build runs at once), "
                         f"got {raw!r}")
    return int(raw)


def _warn(message: str) -> None:
    warnings.warn(" ".join(message.split()), CacheWarning, stacklevel=2)


def _one_line(text: str, limit: int = 300) -> str:
    text = " ".join(str(text).split())
    return text if len(text) <= limit else text[:limit - 3] + "..."


# --------------------------------------------------------------------------------- compiler
@dataclass(frozen=True)
class _Toolchain:
    """A working C compiler: the command (``CC`` split like a shell word list) and its identity."""

    argv: tuple[str, ...]
    path: str
    version: str


def _compiler_env(**extra) -> dict[str, str]:
    env = dict(os.environ, LC_ALL="C", LANG="C")
    env.update(extra)
    return env


def _probe(argv: list[str]) -> tuple[_Toolchain | None, str]:
    exe = shutil.which(argv[0])
    if exe is None:
        return None, "was not found"
    try:
        res = subprocess.run([*argv, "--version"], stdin=subprocess.DEVNULL, capture_output=True,
                             text=True, timeout=60, env=_compiler_env())
    except (OSError, subprocess.SubprocessError) as exc:
        return None, f"cannot be run ({_one_line(exc)})"
    if res.returncode != 0:
        return None, f"failed on --version (exit {res.returncode})"
    return _Toolchain(tuple(argv), os.path.realpath(exe), res.stdout.strip()), ""


_TOOLCHAIN_LOCK = threading.Lock()


@lru_cache(maxsize=None)
def _find_toolchain(cc_env: str | None) -> _Toolchain | None:
    candidates = []
    if cc_env is not None and cc_env.strip():
        try:
            candidates.append(shlex.split(cc_env))
        except ValueError as exc:
            _warn(f"CC={cc_env!r} cannot be parsed ({exc}); trying gcc, cc, clang instead")
    for argv in (*candidates, ["gcc"], ["cc"], ["clang"]):
        tc, why = _probe(argv)
        if tc is not None:
            return tc
        if candidates and argv is candidates[0]:
            _warn(f"CC={cc_env!r} {why}; trying gcc, cc, clang instead")
    return None


def _toolchain() -> _Toolchain | None:
    with _TOOLCHAIN_LOCK:  # probe once per process (per value of CC), warn once
        return _find_toolchain(os.environ.get("CC"))


def compiler_available() -> bool:
    """Whether a working C compiler was found (``$CC``, then gcc, cc, clang)."""
    return _toolchain() is not None


def _cpuinfo() -> str:
    try:
        with open("/proc/cpuinfo") as fh:
            lines = [ln.strip() for ln in fh if ln.startswith(("model name", "flags", "Features", "CPU part"))]
        return "\n".join(dict.fromkeys(lines))
    except OSError:
        return platform.processor()


@lru_cache(maxsize=None)
def _target(tc: _Toolchain, flags: tuple[str, ...]) -> str:
    """The CPU target the flags select: the compiler's expansion of them (``-###``), else the CPU."""
    try:
        res = subprocess.run([*tc.argv, *flags, "-###", "-E", "-x", "c", "-"], stdin=subprocess.DEVNULL,
                             capture_output=True, text=True, timeout=60, env=_compiler_env())
        lines = (res.stdout + res.stderr).splitlines()
        keep = [ln.strip() for ln in lines if ln.startswith("Target:") or "cc1" in ln]
        if res.returncode == 0 and keep:
            return "\n".join([platform.machine(), *keep])
    except (OSError, subprocess.SubprocessError):
        pass
    return "\n".join([platform.machine(), _cpuinfo()])


# The supervisor: runs the compiler in a new process group and kills that group as soon as
# its stdin (a pipe held by the calling process) reaches EOF, i.e. when the caller dies.
_SUPERVISOR = r"""
import os, signal, subprocess, sys, threading
signal.signal(signal.SIGINT, signal.SIG_IGN)  # the caller decides what an interrupt means
child = subprocess.Popen(sys.argv[1:], start_new_session=True, stdin=subprocess.DEVNULL)
def stop(*_):
    try:
        os.killpg(child.pid, signal.SIGKILL)
    except OSError:
        pass
    os._exit(125)
signal.signal(signal.SIGTERM, stop)
signal.signal(signal.SIGHUP, stop)
def watch():
    try:
        while os.read(0, 4096):
            pass
    finally:
        stop()
threading.Thread(target=watch, daemon=True).start()
rc = child.wait()
os._exit(rc if rc >= 0 else 128 - rc)
"""


def _run_compilers(cmds: list[list[str]], build: Path) -> list[tuple[int, str]]:
    """Run the commands ``cmds`` in ``build`` (also their TMPDIR), at most :func:`compile_jobs` at
    the same time (the next one starting as soon as any finishes), each under its own
    supervisor; returns (exit code, output) of each. If this process is interrupted while they
    run, every supervisor sees its pipe close and kills its compiler."""
    jobs = compile_jobs()
    env = _compiler_env(TMPDIR=str(build))
    procs, logs = [], []
    try:
        for k, cmd in enumerate(cmds):
            while sum(proc.poll() is None for proc in procs) >= jobs:
                time.sleep(0.05)
            log_path = build / ("compile.log" if len(cmds) == 1 else f"compile{k}.log")
            logs.append(log_path)
            with open(log_path, "wb") as log:
                if sys.executable:
                    procs.append(subprocess.Popen([sys.executable, "-I", "-S", "-c", _SUPERVISOR, *cmd], cwd=build,
                                                  stdin=subprocess.PIPE, stdout=log, stderr=log, env=env))
                else:
                    procs.append(subprocess.Popen(cmd, cwd=build, stdin=subprocess.DEVNULL, stdout=log, stderr=log,
                                                  env=env, start_new_session=True))
        rcs = [proc.wait() for proc in procs]
    finally:
        for proc in procs:
            if proc.stdin is not None:
                proc.stdin.close()  # on an exception, this tells the supervisor to kill the compiler
        for proc in procs:
            if proc.poll() is None:
                proc.wait()
    return [(rc, path.read_text(errors="replace")) for rc, path in zip(rcs, logs)]


_FS_TROUBLE = re.compile(r"No space left on device|Disk quota exceeded|Read-only file system|"
                         r"Permission denied|error writing to|cannot open output file|final link failed")


# ------------------------------------------------------------------------------------ entries
_CODEGEN_OPTIONS = {"with_header": False}


def _generate(name: str, functions, extra_source: str, light: tuple = (), exact: tuple = (),
              lightest: tuple = ()) -> list[str]:
    """The C of the library: its translation units, compiled at the same time.

    The first holds the Functions and ``extra_source``. With ``light`` Functions (the last ones
    of ``functions``) a unit of their own compiles them at :data:`LIGHT_OPT` (``#pragma GCC
    optimize``): large code that runs a few times per call, where ``-O3`` costs compile time and
    buys no speed. With ``exact`` ones, a unit of their own compiles them with
    :data:`EXACT_PRAGMA`: every operation rounded on its own, so that their values are, bit for
    bit, those of CasADi's evaluation of the same Function (e.g. a check whose sign decides
    between an error and a stride, which the interpreted path evaluates). Each extra unit is
    generated under its own prefix (``<name>_light``, ``<name>_exact``: no symbol in common);
    the first declares their entry points, which ``extra_source`` may call. ``lightest`` ones (the
    very last of ``functions``, after the light ones) get a unit of their own at
    :data:`LIGHTEST_OPT` (``<name>_lightest``): very large code that runs rarely.
    """
    names = [f.name() for f in functions]
    n_heavy = len(functions) - len(light) - len(lightest)
    if light and names[n_heavy:n_heavy + len(light)] != list(light):
        raise ValueError("the light Functions must be the last ones")
    if lightest and names[len(names) - len(lightest):] != list(lightest):
        raise ValueError("the lightest Functions must be the last ones")
    if not set(exact) <= set(names[:n_heavy]):
        raise ValueError("the exact Functions must be among the Functions, and not light")
    gcc = "#if defined(__GNUC__) && !defined(__clang__)\n{}\n#endif\n"

    def unit(suffix, fns, pragma):
        cg = ca.CodeGenerator(f"{name}{suffix}.c", dict(_CODEGEN_OPTIONS))
        for f in fns:
            cg.add(f)
        if pragma is None:
            return cg.dump()
        return (gcc.format(f"#pragma GCC push_options\n{pragma}") + cg.dump() + "\n"
                + gcc.format("#pragma GCC pop_options"))

    main = unit("", [f for f in functions[:n_heavy] if f.name() not in exact], None)
    units = []
    if exact:
        units.append(unit("_exact", [f for f in functions if f.name() in exact], EXACT_PRAGMA))
    if light:
        units.append(unit("_light", functions[n_heavy:n_heavy + len(light)], f'#pragma GCC optimize ("{LIGHT_OPT}")'))
    if lightest:
        units.append(unit("_lightest", functions[len(names) - len(lightest):],
                          f'#pragma GCC optimize ("{LIGHTEST_OPT}")'))
    if units:
        main += ("\n/* the Functions of the other translation units */\n"
                 + "".join(f"int {n}(const casadi_real** arg, casadi_real** res, casadi_int* iw, casadi_real* w, "
                           f"int mem);\n" for n in [*exact, *light, *lightest]))
    return [main + "\n" + extra_source + "\n" if extra_source else main, *units]


#: The pragma of the ``exact`` Functions: every operation rounded on its own, as CasADi's virtual
#: machine evaluates it (no fused multiply-add, which ``-march=native`` allows GCC to form).
EXACT_PRAGMA = '#pragma GCC optimize ("fp-contract=off")'

#: Optimisation level of the ``light`` Functions (GCC only; other compilers ignore the pragma).
LIGHT_OPT = "O1"

#: Optimisation level of the ``lightest`` Functions (GCC only): code run at most a few times per
#: call whose size makes even -O1 slow to compile (the controlled robot's whole-transition
#: Jacobians, 1.1 MB of C, which -O0 compiles in about a third of the time -O1 takes).
LIGHTEST_OPT = "O0"


def _code_fingerprint(name: str, functions, extra_source: str) -> str:
    """SHA-256 of everything the generated C is a function of (see the module docstring).

    CasADi's code generator is deterministic, so this identifies the C source exactly; it
    is 4x cheaper than generating it (23 ms against 93 ms for the Scout II driver), which
    keeps a cache hit cheap. The SHA-256 of the C itself is recorded in the manifest.
    """
    h = hashlib.sha256()
    h.update(json.dumps([name, _CODEGEN_OPTIONS, ca.__version__]).encode())
    for f in functions:
        h.update(b"\0function\0" + f.serialize().encode())
    h.update(b"\0extra_source\0" + extra_source.encode())
    return h.hexdigest()


def _verify(so: Path, manifest: Path) -> tuple[str, tuple | None]:
    """``("ok" | "missing" | <why it is invalid>, identity of the library file)``."""
    try:
        st = os.stat(so)
    except FileNotFoundError:
        return "missing", None
    except OSError as exc:
        return f"cannot be read ({_one_line(exc)})", None
    ident = (st.st_ino, st.st_size, st.st_mtime_ns)
    try:
        with open(manifest) as fh:
            meta = json.load(fh)
        expected_sha, expected_size = str(meta["sha256"]), int(meta["size"])
    except FileNotFoundError:
        return "has no manifest", ident
    except (OSError, ValueError, KeyError, TypeError):
        return "has an unreadable manifest", ident
    if st.st_size != expected_size:
        return f"is {st.st_size} bytes instead of {expected_size} (truncated or corrupt)", ident
    try:
        with open(so, "rb") as fh:
            digest = hashlib.sha256(fh.read()).hexdigest()
    except OSError as exc:
        return f"cannot be read ({_one_line(exc)})", ident
    if digest != expected_sha:
        return "fails its SHA-256 check (corrupt)", ident
    return "ok", ident


def _load(so: Path, exports) -> tuple[dict | None, str]:
    try:
        return {n: ca.external(n, str(so)) for n in exports}, ""
    except RuntimeError as exc:
        lines = [ln.strip() for ln in str(exc).splitlines() if ln.strip()]
        why = next((ln for ln in lines if "Cannot load" in ln or "dlopen" in ln or "symbol" in ln.lower()),
                   lines[-1] if lines else "unknown error")
        return None, _one_line(why)


@contextmanager
def _flock(path: Path, blocking: bool = True):
    """An exclusive ``flock`` on ``path`` (created 0644 under the umask); yields whether it was got.

    Where the file system has no locks (some network mounts), it yields True unlocked: the
    atomic publish still keeps entries whole, concurrent builds merely duplicate work.
    """
    if fcntl is None:
        yield True
        return
    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
    except PermissionError:
        fd = os.open(path, os.O_RDONLY)  # a shared cache: another user's lock file still locks
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | (0 if blocking else fcntl.LOCK_NB))
            got = True
        except BlockingIOError:
            got = False
        except OSError as exc:
            if exc.errno not in (errno.ENOLCK, errno.EOPNOTSUPP, errno.ENOTSUP, errno.EINVAL):
                raise
            got = blocking
        yield got
    finally:
        os.close(fd)


def _remove(*paths: Path) -> None:
    for p in paths:
        try:
            p.unlink()
        except FileNotFoundError:
            pass


def _clean_stale(root: Path, own_stem: str) -> None:
    """Remove abandoned build directories (ours: all of them, as we hold our lock; others': stale ones)."""
    now = time.time()
    try:
        names = os.listdir(root)
    except OSError:
        return
    for n in names:
        if _BUILD_MARK not in n and not n.endswith(".part"):
            continue
        p = root / n
        try:
            st = os.lstat(p)
        except OSError:
            continue
        if n.endswith(".part"):  # left by versions that published through a copy
            if stat.S_ISREG(st.st_mode) and now - st.st_mtime > STALE_SECONDS:
                _remove(p)
            continue
        if not stat.S_ISDIR(st.st_mode):
            continue
        stem = n.rsplit(_BUILD_MARK, 1)[0]
        if stem == own_stem:
            shutil.rmtree(p, ignore_errors=True)
        elif now - st.st_mtime > STALE_SECONDS:
            try:
                with _flock(root / f"{stem}.lock", blocking=False) as got:
                    if got:
                        shutil.rmtree(p, ignore_errors=True)
            except OSError:
                pass


def _compile_failure(rc: int, log: str, stem: str, tc: _Toolchain) -> Exception:
    """The error of a compiler run that exited with ``rc`` (``_CacheUnusable`` for a disk problem)."""
    lines = [ln for ln in log.splitlines() if ln.strip()]
    first = next((ln for ln in lines if "error" in ln.lower()), lines[-1] if lines else "")
    why = f"{Path(tc.argv[0]).name} failed (exit {rc}): {_one_line(first, 200)}"
    if _FS_TROUBLE.search(log):
        return _CacheUnusable(why)
    return RuntimeError(f"compiling {stem} failed: {why}")


def _build(root: Path, stem: str, tc: _Toolchain, flags, make_source, key_info: dict) -> None:
    """Compile ``make_source()`` (the translation units) and publish ``<stem>.so`` and
    ``<stem>.json`` in ``root`` (lock held). The units are compiled side by side (at most
    :func:`compile_jobs` at a time), then linked."""
    units = make_source()
    build = Path(tempfile.mkdtemp(prefix=stem + _BUILD_MARK, dir=root))
    try:
        lib = f"{stem}.so"
        cfiles = [f"{stem}.c"] if len(units) == 1 else [f"{stem}_{k}.c" for k in range(len(units))]
        for cfile, source in zip(cfiles, units):
            with open(build / cfile, "w") as fh:
                fh.write(source)
        if len(units) == 1:
            steps = [[[*tc.argv, *flags, "-fPIC", "-shared", cfiles[0], "-o", lib, "-lm"]]]
        else:
            objs = [c[:-2] + ".o" for c in cfiles]
            steps = [[[*tc.argv, *flags, "-fPIC", "-c", c, "-o", o] for c, o in zip(cfiles, objs)],
                     [[*tc.argv, *flags, "-fPIC", "-shared", *objs, "-o", lib, "-lm"]]]
        for cmds in steps:
            for rc, log in _run_compilers(cmds, build):
                if rc != 0:
                    raise _compile_failure(rc, log, stem, tc)
        with open(build / lib, "rb") as fh:
            data = fh.read()
        meta = {"sha256": hashlib.sha256(data).hexdigest(), "size": len(data), **key_info,
                "c_source_sha256": hashlib.sha256("\0".join(units).encode()).hexdigest()}
        with open(build / "manifest.json", "w") as fh:
            json.dump(meta, fh, indent=1)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(build / lib, root / lib)  # the library first: until its manifest follows it fails the check
        os.replace(build / "manifest.json", root / f"{stem}.json")
    finally:
        shutil.rmtree(build, ignore_errors=True)


def _obtain(root: Path, stem: str, tc: _Toolchain, flags, make_source, key_info: dict, exports):
    """The loaded entry ``stem`` of cache ``root``, built if needed; ``_CacheUnusable`` if it cannot be."""
    so, manifest = root / f"{stem}.so", root / f"{stem}.json"
    state, ident = _verify(so, manifest)
    failed = None  # identity of a verified library that did not load
    if state == "ok":  # the warm path: no lock, no compiler
        lib, why = _load(so, exports)
        if lib is not None:
            return lib
        failed, state = ident, f"does not load ({why})"
    try:
        root.mkdir(parents=True, exist_ok=True)
        if not root.is_dir():
            raise NotADirectoryError(errno.ENOTDIR, "not a directory", str(root))
        with _flock(root / f"{stem}.lock"):
            _clean_stale(root, stem)
            state, ident = _verify(so, manifest)  # another process may have (re)built it meanwhile
            if state == "ok":
                if ident == failed:
                    state = f"does not load ({why})"
                else:
                    lib, why = _load(so, exports)
                    if lib is not None:
                        return lib
                    state = f"does not load ({why})"
            if state != "missing":
                _warn(f"compile cache entry {so} {state}; deleted, rebuilding")
                _remove(manifest, so)
            _build(root, stem, tc, flags, make_source, key_info)
            lib, why = _load(so, exports)
            if lib is None:
                _remove(manifest, so)
                raise _CacheUnusable(f"a library freshly built there does not load ({why})")
            return lib
    except OSError as exc:
        raise _CacheUnusable(_one_line(f"{type(exc).__name__}: {exc}")) from exc


def _private_cache() -> Path:
    """A per-user cache in the temporary directory (0700, owned by us), else a fresh one."""
    uid = os.getuid() if hasattr(os, "getuid") else 0
    p = Path(tempfile.gettempdir()) / f"stridemap-cache-{uid}"
    try:
        p.mkdir(mode=0o700, exist_ok=True)
        st = os.lstat(p)
        if stat.S_ISDIR(st.st_mode) and st.st_uid == uid and not st.st_mode & 0o022:
            return p
    except OSError:
        pass
    return Path(tempfile.mkdtemp(prefix="stridemap-cache-"))


def compile_functions(name: str, functions, *, flags=("-O3", "-march=native"), extra_source: str = "",
                      exports=None, light=(), exact=(), lightest=()) -> dict[str, ca.Function]:
    """Compile ``functions`` into one cached shared library; return the loaded Functions.

    Parameters
    ----------
    name: prefix of the cache entry (``<name>_<key>.so``) and of the generated C symbols.
    functions: CasADi Functions to code-generate.
    flags: compiler flags (``-fPIC -shared`` are added).
    extra_source: C appended to the generated file (it may call the generated functions).
    exports: names of the functions to load (default: those of ``functions``), which may be
        external-API functions defined in ``extra_source``.
    light: names of the last Functions of ``functions`` to compile at :data:`LIGHT_OPT`, as a
        translation unit of their own compiled at the same time as the rest (code run a few
        times per call: cheaper to compile; see :func:`_generate`).
    exact: names of Functions (not light) to compile without fused multiply-adds
        (:data:`EXACT_PRAGMA`, a translation unit of their own): their values those of
        CasADi's own evaluation, bit for bit.
    lightest: names of the very last Functions (after the light ones) to compile at
        :data:`LIGHTEST_OPT`, in a translation unit of their own.

    Returns a dict name → ``casadi.Function``. See the module docstring for the cache (key,
    checksum, locking, fallbacks). Raises ``RuntimeError`` (one-line message) if no C compiler
    is found, compilation fails, or no cache directory is usable.
    """
    tc = _toolchain()
    if tc is None:
        raise RuntimeError("no C compiler found (set CC or install gcc) for compiled evaluation")
    flags = tuple(flags)
    exports = [f.name() for f in functions] if exports is None else list(exports)
    key_info = {"format": _FORMAT, "casadi": ca.__version__, "compiler": list(tc.argv),
                "compiler_path": tc.path, "compiler_version": tc.version, "flags": list(flags),
                "target": _target(tc, flags), "code": _code_fingerprint(name, functions, extra_source)}
    if light:   # (compiled as a translation unit of their own)
        key_info["light"] = [*light, LIGHT_OPT, "unit"]
    if exact:
        key_info["exact"] = [*exact, EXACT_PRAGMA, "unit"]
    if lightest:
        key_info["lightest"] = [*lightest, LIGHTEST_OPT, "unit"]
    source = []

    def make_source() -> list[str]:  # generated only when a build needs it (once)
        if not source:
            source.append(_generate(name, functions, extra_source, tuple(light), tuple(exact), tuple(lightest)))
        return source[0]

    key = hashlib.sha256(json.dumps(key_info, sort_keys=True).encode()).hexdigest()[:20]
    stem = f"{name}_{key}"
    primary = cache_dir()
    try:
        return _obtain(primary, stem, tc, flags, make_source, key_info, exports)
    except _CacheUnusable as exc:
        problem = f"compile cache {primary} unusable: {exc}"
    try:
        private = _private_cache()
    except OSError as exc:
        raise RuntimeError(_one_line(f"{problem}; no private cache either ({exc})")) from None
    if private.resolve() != primary.resolve():
        _warn(f"{problem}; using {private} (set STRIDEMAP_CACHE to a writable directory)")
        try:
            return _obtain(private, stem, tc, flags, make_source, key_info, exports)
        except _CacheUnusable as exc:
            problem = f"{problem}; private cache {private} unusable too: {exc}"
    raise RuntimeError(_one_line(problem, 500))
