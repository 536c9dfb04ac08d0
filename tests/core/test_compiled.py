"""The compile cache (stridemap.core.compiled): no state of the cache, the disk or the compiler crashes
the process.

Entries are corrupted, caches made unusable and compilers replaced by small shell scripts;
every check runs against a cache in a temporary directory (``STRIDEMAP_CACHE``), and
corrupted libraries are only ever loaded by child processes (a SIGBUS there cannot take
the test run down, and the test process never holds a mapping of a file it corrupts).
"""
from __future__ import annotations

import builtins
import errno
import math
import os
import signal
import stat
import subprocess
import sys
import tempfile
import threading
import time
import warnings
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from stridemap.core import compiled
from stridemap.core import functions, returnmap
from stridemap.core.compiled import compile_functions, compiler_available


#: A child process compiling one small Function: argv = entry name, constant k[, barrier dir].
CHILD = r"""
import os, sys, time
import casadi as ca
from stridemap.core.compiled import compile_functions
name, k = sys.argv[1], float(sys.argv[2])
x = ca.SX.sym("x")
f = ca.Function("tiny", [x], [ca.sin(x) * ca.exp(x) + k])
if len(sys.argv) > 3:  # a barrier: everyone starts compiling at once
    open(os.path.join(sys.argv[3], f"ready-{os.getpid()}"), "w").close()
    while not os.path.exists(os.path.join(sys.argv[3], "go")):
        time.sleep(0.005)
print(repr(float(compile_functions(name, [f])["tiny"](0.3))))
"""


def tiny(k: float) -> ca.Function:
    x = ca.SX.sym("x")
    return ca.Function("tiny", [x], [ca.sin(x) * ca.exp(x) + k])


def expected(k: float) -> float:
    return math.sin(0.3) * math.exp(0.3) + k


def _clear_process_caches():
    for obj in list(vars(compiled).values()):
        if callable(getattr(obj, "cache_clear", None)):
            obj.cache_clear()


class Cache:
    """A private cache root and temporary directory for one test (in-process and for children)."""

    def __init__(self, base: Path):
        self.base = base
        self.root = base / "cache"
        self.tmp = base / "tmp"
        self.tmp.mkdir()

    def env(self, **extra) -> dict[str, str]:
        env = {k: v for k, v in os.environ.items() if k != "CC"}
        env.update(STRIDEMAP_CACHE=str(self.root), TMPDIR=str(self.tmp), PYTHONWARNINGS="default")
        env.update(extra)
        return env

    def child(self, name: str, k: float, *extra_argv, env=None, **kw) -> subprocess.CompletedProcess:
        return subprocess.run([sys.executable, "-c", CHILD, name, repr(k), *extra_argv],
                              env=self.env() if env is None else env, capture_output=True, text=True,
                              timeout=300, **kw)

    def entries(self, pattern="*.so") -> list[Path]:
        return sorted(self.root.glob(pattern))

    def script(self, name: str, body: str) -> Path:
        p = self.base / name
        p.write_text("#!/bin/sh\n" + body)
        p.chmod(0o755)
        return p


@pytest.fixture
def cache(tmp_path, monkeypatch):
    c = Cache(tmp_path)
    monkeypatch.setenv("STRIDEMAP_CACHE", str(c.root))
    monkeypatch.setenv("TMPDIR", str(c.tmp))
    monkeypatch.setattr(tempfile, "tempdir", str(c.tmp))
    monkeypatch.delenv("CC", raising=False)
    _clear_process_caches()
    yield c
    _clear_process_caches()


def cache_warnings(stderr: str) -> list[str]:
    return [ln for ln in stderr.splitlines() if "CacheWarning" in ln]


def recorded(fn, *args, **kw):
    """(result or exception, [(category name, message)]) of ``fn(*args, **kw)``."""
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        try:
            out = fn(*args, **kw)
        except Exception as exc:  # noqa: BLE001 - the tests inspect it
            out = exc
    return out, [(type(x.message).__name__, str(x.message)) for x in w]


#: A compiler wrapper: logs every call ("probe" or "compile") to $CC_LOG, can sleep before
#: compiling ($CC_SLEEP), pretend to be another compiler version ($CC_VERSION) or CPU
#: target ($CC_MARCH, appended so that it wins over -march=native), or a full disk below
#: $CC_FULL (gcc's message when it cannot write its output).
WRAPPER = r"""
case " $* " in
  *" --version "*)
    [ -n "$CC_LOG" ] && echo "version" >> "$CC_LOG"
    if [ -n "$CC_VERSION" ]; then echo "$CC_VERSION"; exit 0; fi
    exec gcc "$@" ;;
  *" -### "*)
    [ -n "$CC_LOG" ] && echo "target" >> "$CC_LOG"
    exec gcc "$@" $CC_MARCH ;;
esac
[ -n "$CC_LOG" ] && echo "compile $*" >> "$CC_LOG"
if [ -n "$CC_FULL" ]; then
  case "$PWD" in "$CC_FULL"*)
    echo "cc1: fatal error: error writing to ./ccAbCdEf.s: No space left on device" >&2; exit 1 ;;
  esac
fi
[ -n "$CC_SLEEP" ] && sleep "$CC_SLEEP"
exec gcc "$@" $CC_MARCH
"""


def log_lines(path: Path, kind: str) -> list[str]:
    return [ln for ln in path.read_text().splitlines() if ln.startswith(kind)] if path.exists() else []


# ----------------------------------------------------------------------- corrupt entries
def _truncate(so: Path, good: bytes):
    with open(so, "r+b") as fh:  # in place, like `head -c N good.so > entry`
        fh.truncate(len(good) // 2)


def _flip(so: Path, good: bytes):
    bad = bytearray(good)
    for i in range(len(bad) // 2, len(bad) // 2 + 64):
        bad[i] ^= 0xFF
    so.write_bytes(bytes(bad))


def _garbage(so: Path, good: bytes):
    so.write_bytes(b"\x7fELF" + os.urandom(len(good) - 4))


def _garbage_with_valid_checksum(so: Path, good: bytes):
    """Not a library at all, but its manifest agrees: the loader's failure is what must be caught."""
    import hashlib
    import json
    bad = b"not a shared library\n" * 50
    so.write_bytes(bad)
    manifest = so.with_suffix(".json")
    meta = json.loads(manifest.read_text()) if manifest.exists() else {}
    meta.update(sha256=hashlib.sha256(bad).hexdigest(), size=len(bad))
    manifest.write_text(json.dumps(meta))


@pytest.mark.parametrize("corrupt", [_truncate, _flip, _garbage, _garbage_with_valid_checksum],
                         ids=["truncated", "corrupt-but-loadable", "garbage", "does-not-load"])
def test_an_invalid_entry_is_never_loaded_and_is_rebuilt_once_with_one_notice(cache, corrupt):
    first = cache.child("corrupt", 1.0)
    assert first.returncode == 0, first.stderr
    assert float(first.stdout) == pytest.approx(expected(1.0), rel=1e-15)
    (so,) = cache.entries()
    good = so.read_bytes()
    corrupt(so, good)
    second = cache.child("corrupt", 1.0)
    assert second.returncode == 0, f"exit {second.returncode}: {second.stderr[-2000:]}"  # SIGBUS: -7
    assert second.stdout == first.stdout
    notes = cache_warnings(second.stderr)
    assert len(notes) == 1 and "rebuilding" in notes[0], second.stderr
    assert len(second.stderr.splitlines()) <= 2, second.stderr  # the warning and its source line
    assert cache.entries() == [so] and so.read_bytes() == good  # rebuilt (builds are reproducible)
    third = cache.child("corrupt", 1.0)
    assert third.returncode == 0 and third.stdout == first.stdout and third.stderr == ""


# ------------------------------------------------------------------------------- the key
@pytest.mark.parametrize("variable, machine_a, machine_b", [
    ("CC_MARCH", "-march=x86-64", "-march=x86-64-v2"),     # two CPUs sharing a home directory
    ("CC_VERSION", "gcc (Fake) 12.2.0", "gcc (Fake) 13.1.0"),  # a compiler upgrade
], ids=["cpu-target", "compiler-version"])
def test_the_key_holds_the_cpu_target_and_the_compiler(cache, monkeypatch, variable, machine_a, machine_b):
    if variable == "CC_MARCH" and not os.uname().machine == "x86_64":
        machine_a, machine_b = "-O1", "-O2"  # another flag set selected by the same compiler
    cc = cache.script("cc-wrapper", WRAPPER)
    monkeypatch.setenv("CC", str(cc))
    results = []
    for value in (machine_a, machine_b, machine_a):
        monkeypatch.setenv(variable, value)
        _clear_process_caches()  # a new process on that machine
        results.append(float(compile_functions("key", [tiny(2.0)])["tiny"](0.3)))
    assert results == pytest.approx([expected(2.0)] * 3, rel=1e-15)
    assert len(cache.entries()) == 2  # one per target / compiler version, the third call a hit


def test_the_key_holds_the_compiler_path(cache, monkeypatch):
    compile_functions("which_cc", [tiny(3.0)])
    monkeypatch.setenv("CC", str(cache.script("other-cc", "exec gcc \"$@\"\n")))
    _clear_process_caches()
    compile_functions("which_cc", [tiny(3.0)])
    assert len(cache.entries()) == 2


# ------------------------------------------------------------------- unusable caches
def test_a_cache_path_that_is_a_file_falls_back_to_a_private_cache(cache, monkeypatch):
    blocker = cache.base / "a_file"
    blocker.write_text("not a directory")
    monkeypatch.setenv("STRIDEMAP_CACHE", str(blocker))
    lib, notes = recorded(compile_functions, "file_cache", [tiny(4.0)])
    assert isinstance(lib, dict), lib
    assert float(lib["tiny"](0.3)) == pytest.approx(expected(4.0), rel=1e-15)
    assert len(notes) == 1 and notes[0][0] == "CacheWarning" and "\n" not in notes[0][1], notes
    assert str(blocker) in notes[0][1] and "using" in notes[0][1]
    assert blocker.read_text() == "not a directory"
    private = cache.tmp / f"stridemap-cache-{os.getuid()}"
    assert len(list(private.glob("file_cache_*.so"))) == 1
    assert stat.S_IMODE(private.stat().st_mode) == 0o700


def _unprivileged():
    """``preexec_fn``: as root, drop the capabilities that bypass file permissions, so that a
    0555 directory is read-only and another user's 0600 file unreadable, as for anyone else."""
    if os.geteuid() != 0:
        return
    import ctypes
    libc = ctypes.CDLL(None, use_errno=True)
    for cap in (1, 2):  # CAP_DAC_OVERRIDE, CAP_DAC_READ_SEARCH
        if libc.prctl(24, cap, 0, 0, 0) != 0:  # PR_CAPBSET_DROP (gone after exec)
            raise OSError(ctypes.get_errno(), "prctl(PR_CAPBSET_DROP)")


def test_an_unwritable_cache_falls_back_to_a_private_cache(cache):
    cache.root.mkdir()
    cache.root.chmod(0o555)
    try:
        res = cache.child("readonly", 5.0, preexec_fn=_unprivileged)
    finally:
        cache.root.chmod(0o755)
    assert res.returncode == 0, res.stderr[-2000:]
    assert float(res.stdout) == pytest.approx(expected(5.0), rel=1e-15)
    notes = cache_warnings(res.stderr)
    assert len(notes) == 1 and "unusable" in notes[0] and "using" in notes[0], res.stderr
    assert list(cache.root.iterdir()) == []
    assert len(list(cache.tmp.glob("stridemap-cache-*/readonly_*.so"))) == 1


def test_entries_are_readable_by_other_users_of_a_shared_cache(cache):
    old = os.umask(0o022)
    try:
        res = cache.child("shared", 6.0)
    finally:
        os.umask(old)
    assert res.returncode == 0, res.stderr
    files = [p for p in cache.root.iterdir() if p.suffix in (".so", ".json")]
    assert files and all(p.stat().st_mode & 0o044 == 0o044 for p in files), \
        [(p.name, oct(p.stat().st_mode)) for p in files]
    if os.geteuid() == 0:  # make it another user's cache (read-only to us) and load from it
        for p in [cache.root, *cache.root.iterdir()]:
            os.chown(p, 65534, 65534)
        other = cache.child("shared", 6.0, preexec_fn=_unprivileged)
        assert other.returncode == 0 and other.stdout == res.stdout and other.stderr == "", other.stderr
        assert list(cache.tmp.iterdir()) == []  # a hit: no private cache, nothing compiled


def _full_disk(monkeypatch, below: Path):
    """Every file opened for writing below ``below`` is created but nothing fits (ENOSPC)."""
    real_open = builtins.open

    def full_open(file, mode="r", *args, **kwargs):
        if isinstance(file, (str, os.PathLike)) and any(c in mode for c in "wax+") \
                and os.path.abspath(file).startswith(str(below)):
            real_open(file, mode, *args, **kwargs).close()
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(file))
        return real_open(file, mode, *args, **kwargs)

    monkeypatch.setattr(builtins, "open", full_open)


def _leftovers(d: Path) -> list[str]:
    return sorted(p.name for p in d.rglob("*") if p.suffix == ".part" or ".build-" in p.name
                  or p.suffix in (".so", ".c")) if d.exists() else []


def test_a_full_cache_disk_falls_back_to_a_private_cache_and_leaves_no_part_file(cache, monkeypatch):
    _full_disk(monkeypatch, cache.root)
    lib, notes = recorded(compile_functions, "full", [tiny(7.0)])
    assert isinstance(lib, dict), repr(lib)
    assert float(lib["tiny"](0.3)) == pytest.approx(expected(7.0), rel=1e-15)
    assert [n[0] for n in notes] == ["CacheWarning"] and "No space left" in notes[0][1], notes
    assert _leftovers(cache.root) == []


def test_full_disks_everywhere_give_one_line_runtime_error_and_no_leftovers(cache, monkeypatch):
    _full_disk(monkeypatch, cache.base)  # the cache and the private fallback
    err, notes = recorded(compile_functions, "full_everywhere", [tiny(8.0)])
    assert isinstance(err, RuntimeError) and "\n" not in str(err), repr(err)
    assert "No space left" in str(err)
    assert [n[0] for n in notes] == ["CacheWarning"]
    assert _leftovers(cache.base) == []


def test_a_compiler_that_runs_out_of_disk_falls_back_to_a_private_cache(cache, monkeypatch):
    monkeypatch.setenv("CC", str(cache.script("cc-wrapper", WRAPPER)))
    monkeypatch.setenv("CC_FULL", str(cache.root))
    lib, notes = recorded(compile_functions, "gcc_full", [tiny(9.0)])
    assert isinstance(lib, dict), repr(lib)
    assert float(lib["tiny"](0.3)) == pytest.approx(expected(9.0), rel=1e-15)
    assert [n[0] for n in notes] == ["CacheWarning"] and "No space left" in notes[0][1], notes
    assert _leftovers(cache.root) == []


def test_returnmap_falls_back_to_interpreted_when_no_cache_is_usable(cache, monkeypatch):
    blocker = cache.base / "a_file"
    blocker.write_text("")
    monkeypatch.setenv("STRIDEMAP_CACHE", str(blocker))
    _full_disk(monkeypatch, cache.tmp)  # and no room for a private cache
    functions.compiled_functions.cache_clear()  # compile again (later tests get it from the disk cache)
    P, notes = recorded(returnmap.ReturnMap, "slip")
    assert isinstance(P, returnmap.ReturnMap), repr(P)
    assert P.compiled is False
    assert [n[0] for n in notes] == ["CacheWarning", "UserWarning"], notes
    assert all("\n" not in n[1] for n in notes) and "interpreted" in notes[1][1]
    s = P.evaluate([1.0, 7.0], [np.deg2rad(26)])
    assert np.all(np.isfinite(s.next))
    functions.compiled_functions.cache_clear()


# --------------------------------------------------------------------------------- CC
@pytest.mark.parametrize("cc", ["/nonexistent", "'unbalanced quote", "/bin/false"])
def test_a_bad_cc_is_reported_in_one_line_and_the_next_compiler_used(cache, monkeypatch, cc):
    monkeypatch.setenv("CC", cc)
    lib, notes = recorded(compile_functions, "bad_cc", [tiny(10.0)])
    assert isinstance(lib, dict), repr(lib)
    assert float(lib["tiny"](0.3)) == pytest.approx(expected(10.0), rel=1e-15)
    assert len(notes) == 1 and notes[0][0] == "CacheWarning" and cc in notes[0][1] and "\n" not in notes[0][1]
    assert compiler_available() and len(recorded(compiler_available)[1]) == 0  # warned once per process


def test_a_bad_cc_without_any_other_compiler_means_interpreted(cache, monkeypatch):
    monkeypatch.setenv("CC", "/nonexistent")
    monkeypatch.setenv("PATH", str(cache.tmp))  # no gcc, cc or clang
    available, notes = recorded(compiler_available)
    assert available is False
    assert len(notes) == 1 and "/nonexistent" in notes[0][1]
    err, _ = recorded(compile_functions, "no_cc", [tiny(11.0)])
    assert isinstance(err, RuntimeError) and "no C compiler" in str(err)


def test_cc_with_arguments_is_honoured(cache, monkeypatch):
    cc = cache.script("cc-wrapper", WRAPPER)
    cc.chmod(0o644)  # not executable: only usable as an argument of sh, like `CC="ccache gcc"`
    log = cache.base / "cc.log"
    monkeypatch.setenv("CC", f"sh '{cc}'")
    monkeypatch.setenv("CC_LOG", str(log))
    lib, notes = recorded(compile_functions, "cc_args", [tiny(12.0)])
    assert isinstance(lib, dict) and notes == [], (lib, notes)
    assert float(lib["tiny"](0.3)) == pytest.approx(expected(12.0), rel=1e-15)
    assert len(log_lines(log, "compile")) == 1


def test_a_warm_process_runs_the_compiler_probes_once_and_compiles_nothing(cache, monkeypatch):
    log = cache.base / "cc.log"
    monkeypatch.setenv("CC", str(cache.script("cc-wrapper", WRAPPER)))
    monkeypatch.setenv("CC_LOG", str(log))
    for k in (13.0, 13.0, 14.0, 13.0):
        assert float(compile_functions("warm", [tiny(k)])["tiny"](0.3)) == pytest.approx(expected(k), rel=1e-15)
    assert len(log_lines(log, "version")) == 1 and len(log_lines(log, "target")) == 1
    assert len(log_lines(log, "compile")) == 2


# ------------------------------------------------------------------------- concurrency
def test_concurrent_processes_compile_once_and_agree_bit_for_bit(cache):
    log, barrier = cache.base / "cc.log", cache.base / "barrier"
    barrier.mkdir()
    env = cache.env(CC=str(cache.script("cc-wrapper", WRAPPER)), CC_LOG=str(log), CC_SLEEP="1")
    n = 3
    procs = [subprocess.Popen([sys.executable, "-c", CHILD, "concurrent", "15.0", str(barrier)], env=env,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for _ in range(n)]
    try:
        deadline = time.monotonic() + 120
        while len(list(barrier.glob("ready-*"))) < n and time.monotonic() < deadline:
            time.sleep(0.01)
        (barrier / "go").touch()
        outs = [p.communicate(timeout=300) for p in procs]
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
                p.wait()
    assert [p.returncode for p in procs] == [0] * n, [o[1][-1000:] for o in outs]
    assert len({o[0] for o in outs}) == 1 and float(outs[0][0]) == pytest.approx(expected(15.0), rel=1e-15)
    assert len(log_lines(log, "compile")) == 1, log.read_text()
    assert all(o[1] == "" for o in outs)


def test_concurrent_threads_compile_once(cache, monkeypatch):
    log = cache.base / "cc.log"
    monkeypatch.setenv("CC", str(cache.script("cc-wrapper", WRAPPER)))
    monkeypatch.setenv("CC_LOG", str(log))
    monkeypatch.setenv("CC_SLEEP", "0.5")
    results = [None] * 3

    def work(i):
        results[i] = float(compile_functions("threads", [tiny(16.0)])["tiny"](0.3))

    threads = [threading.Thread(target=work, args=(i,)) for i in range(3)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert results[0] is not None and results == [results[0]] * 3
    assert results[0] == pytest.approx(expected(16.0), rel=1e-15)
    assert len(log_lines(log, "compile")) == 1


# ------------------------------------------------------------------------ interruption
#: A compiler that never finishes: a shell with a child (like gcc and cc1), both pids noted.
SLOW_CC = r"""
case " $* " in
  *" --version "*) echo "slowcc 1.0"; exit 0 ;;
  *" -### "*) echo "Target: slow"; echo " slowcc1 $*"; exit 0 ;;
esac
sleep 300 &
echo "$$ $!" > "$CC_PIDS.tmp" && mv "$CC_PIDS.tmp" "$CC_PIDS"
wait
"""


def _alive(pid: int) -> bool:
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except FileNotFoundError:
        return False
    except OSError:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return False
        return True
    return fields[0] != "Z"  # a zombie is dead (an init that does not reap keeps it listed)


def _processes_in(d: Path) -> list[int]:
    """Pids of live processes whose working directory is ``d`` or below."""
    found = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                cwd = os.readlink(f"/proc/{entry}/cwd")
            except OSError:
                continue
            if cwd.startswith(str(d)) and _alive(int(entry)):
                found.append(int(entry))
    return found


def test_sigkill_during_compilation_leaves_no_orphan_and_later_runs_clean_up(cache, monkeypatch):
    pids_file = cache.base / "cc.pids"
    env = cache.env(CC=str(cache.script("slowcc", SLOW_CC)), CC_PIDS=str(pids_file))
    child = subprocess.Popen([sys.executable, "-c", CHILD, "killed", "17.0"], env=env,
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    compiler_pids = []
    try:
        deadline = time.monotonic() + 120
        while not pids_file.exists() and time.monotonic() < deadline and child.poll() is None:
            time.sleep(0.02)
        assert pids_file.exists(), "the compiler never started"
        compiler_pids = [int(p) for p in pids_file.read_text().split()]
        assert all(_alive(p) for p in compiler_pids)
        child.send_signal(signal.SIGKILL)
        child.wait()
        # the compiler sleeps 300 s: gone within 60 s (a bound a loaded machine keeps) means it was killed
        deadline = time.monotonic() + 60
        while any(_alive(p) for p in compiler_pids) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert not any(_alive(p) for p in compiler_pids), "the compiler outlived the killed process"
        builds = [p for p in cache.root.iterdir() if ".build-" in p.name] if cache.root.exists() else []
        assert len(builds) == 1, builds  # the build directory lives in the cache, recognisably named
        deadline = time.monotonic() + 60
        while _processes_in(builds[0]) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert _processes_in(builds[0]) == []
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()
        for p in compiler_pids:
            if _alive(p):
                os.kill(p, signal.SIGKILL)
    # a later run removes it once stale (its lock is free: the builder is dead)
    assert float(compile_functions("later", [tiny(18.0)])["tiny"](0.3)) == pytest.approx(expected(18.0), rel=1e-15)
    assert builds[0].exists()  # not yet stale
    old = time.time() - 2 * compiled.STALE_SECONDS
    os.utime(builds[0], (old, old))
    compile_functions("later", [tiny(19.0)])
    assert not builds[0].exists()
    assert [p.name for p in cache.root.iterdir() if ".build-" in p.name] == []


#: A child compiling a Function that takes gcc several seconds at -O3 (≈ 7000 instructions).
BIG_CHILD = r"""
import sys
import casadi as ca
from stridemap.core.compiled import compile_functions
x = ca.SX.sym("x", 8)
e = x
for i in range(6):
    e = ca.sin(ca.mtimes(ca.DM([[((3 * r + 5 * c + i) % 7) / 7.0 for c in range(8)] for r in range(8)]), e)) * e
f = ca.Function("big", [x], [ca.jacobian(e, x)])
if sys.argv[2] == "1":
    compile_functions(sys.argv[1], [f])
else:   # two translation units, compiled at the same time
    g = ca.Function("big_light", [x], [ca.jacobian(e * e, x)])
    compile_functions(sys.argv[1], [f, g], light=("big_light",))
"""


def _compiler_processes(marker: str) -> list[int]:
    """Live processes (gcc, cc1, as, ld, a supervisor) whose command line names ``marker``."""
    found = []
    for entry in os.listdir("/proc"):
        if entry.isdigit() and int(entry) != os.getpid():
            try:
                cmdline = Path(f"/proc/{entry}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
            except OSError:
                continue
            if marker in cmdline and _alive(int(entry)):
                found.append(int(entry))
    return found


@pytest.mark.parametrize("units", [1, 2])
def test_sigkill_during_a_real_compilation_leaves_no_compiler_running(cache, units):
    marker = f"realkill{os.getpid()}u{units}_"  # in the name of the generated C file
    child = subprocess.Popen([sys.executable, "-c", BIG_CHILD, marker[:-1], str(units)], env=cache.env(),
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 120
        while not _compiler_processes(marker) and time.monotonic() < deadline and child.poll() is None:
            time.sleep(0.02)
        running = _compiler_processes(marker)
        assert running, "the compiler never started"
        time.sleep(0.2)  # well inside cc1 (a full compile takes seconds)
        child.send_signal(signal.SIGKILL)
        child.wait()
        # Wait for the compilers to go (up to 60 s: a bound that holds on a loaded machine), then
        # check that they were killed rather than left to finish: no library was linked, and not
        # every translation unit became an object file.
        deadline = time.monotonic() + 60
        while _compiler_processes(marker) and time.monotonic() < deadline:
            time.sleep(0.02)
        assert _compiler_processes(marker) == [], "a compiler outlived the killed process"
        made = sorted(p.name for p in cache.root.rglob("*") if p.suffix in (".so", ".o"))
        assert not any(n.endswith(".so") for n in made) and len(made) < units, (
            f"the compilation finished instead of being killed: {made}")
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()
        for pid in _compiler_processes(marker):
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass


def test_an_abandoned_build_of_the_same_entry_is_removed_by_its_rebuild(cache):
    compile_functions("abandoned", [tiny(20.0)])
    (so,) = cache.entries("abandoned_*.so")
    stem = so.name[:-3]
    stray = cache.root / f"{stem}.build-deadbeef"
    stray.mkdir()
    (stray / f"{stem}.c").write_text("/* interrupted */")
    so.unlink()
    so.with_suffix(".json").unlink(missing_ok=True)
    assert float(compile_functions("abandoned", [tiny(20.0)])["tiny"](0.3)) == pytest.approx(expected(20.0),
                                                                                                rel=1e-15)
    assert not stray.exists()


def test_light_functions_are_compiled_at_the_light_level(cache):
    """``light`` Functions (the last ones) are a translation unit of their own, under their own
    symbol prefix and ``#pragma GCC optimize(LIGHT_OPT)``; the other unit holds the rest and
    ``extra_source`` and declares the light entry points; the library works; a light Function
    that is not among the last ones is refused."""
    x = ca.SX.sym("x")
    heavy, light = ca.Function("lr_heavy", [x], [ca.sin(x) * x]), ca.Function("lr_light", [x], [x ** 3 + 1])
    main, unit = compiled._generate("lr_test", [heavy, light], "/* extra */", ("lr_light",))
    assert "int lr_heavy(" in main and "CASADI_SYMBOL_EXPORT int lr_light(" not in main
    assert main.index("int lr_light(") < main.index("/* extra */") and "#pragma GCC" not in main
    push, pop = unit.index("#pragma GCC push_options"), unit.index("#pragma GCC pop_options")
    assert push < unit.index("CASADI_SYMBOL_EXPORT int lr_light(") < pop and "lr_heavy" not in unit
    assert f'#pragma GCC optimize ("{compiled.LIGHT_OPT}")' in unit[push:pop]
    assert "lr_test_light_" in unit and "lr_test_light_" not in main   # no internal symbol in common
    assert compiled._generate("lr_test", [heavy], "/* extra */") == [main.split("\n/* the Functions of the other")[0] + "\n/* extra */\n"]
    with pytest.raises(ValueError, match="last ones"):
        compiled._generate("lr_test", [heavy, light], "", ("lr_heavy",))
    if compiler_available():
        lib = compile_functions("lr_test", [heavy, light], light=("lr_light",))
        assert float(lib["lr_light"](2.0)) == 9.0 and float(lib["lr_heavy"](1.0)) == pytest.approx(math.sin(1.0))


#: A compiler that fails on the light unit (``<stem>_1.c``) and compiles everything else.
LIGHT_FAILS = r"""
case " $* " in
  *"_1.c "*) sleep 0.2; echo "lr.c:1:1: error: boom in the light unit" >&2; exit 1 ;;
esac
exec gcc "$@"
"""


def test_a_failing_unit_of_a_two_unit_build_is_reported_and_leaves_nothing(cache, monkeypatch):
    """With ``light`` Functions the two units compile at the same time; one that fails gives the
    one-line error of the build (its first error line) and leaves no entry and no build directory;
    the other unit's compiler has finished (no process is left in the cache)."""
    x = ca.SX.sym("x")
    heavy, light = ca.Function("lf_heavy", [x], [ca.sin(x) * x]), ca.Function("lf_light", [x], [x ** 3 + 1])
    monkeypatch.setenv("CC", str(cache.script("light-fails", LIGHT_FAILS)))
    err, _ = recorded(compile_functions, "lf_test", [heavy, light], light=("lf_light",))
    assert isinstance(err, RuntimeError) and "boom in the light unit" in str(err) and "\n" not in str(err)
    assert cache.entries() == [] and list(cache.root.glob("*.build-*")) == []
    assert _processes_in(cache.root) == []
    monkeypatch.delenv("CC")
    _clear_process_caches()
    lib = compile_functions("lf_test", [heavy, light], light=("lf_light",))
    assert float(lib["lf_light"](2.0)) == 9.0 and float(lib["lf_heavy"](1.0)) == pytest.approx(math.sin(1.0))


def test_exact_functions_are_a_unit_without_fused_multiply_adds(cache):
    """``exact`` Functions are a translation unit of their own under EXACT_PRAGMA (and its own
    prefix); their compiled values are CasADi's own, bit for bit, where -O3 -march=native fuses
    a·b + c (x·y + z over random inputs); an exact Function that is light is refused."""
    x, y, z = ca.SX.sym("x"), ca.SX.sym("y"), ca.SX.sym("z")
    heavy = ca.Function("ex_heavy", [x, y, z], [x * y + z])
    exact = ca.Function("ex_exact", [x, y, z], [x * y + z])
    light = ca.Function("ex_light", [x], [x ** 3 + 1])
    main, eunit, lunit = compiled._generate("ex_test", [heavy, exact, light], "", ("ex_light",), ("ex_exact",))
    assert compiled.EXACT_PRAGMA in eunit and "CASADI_SYMBOL_EXPORT int ex_exact(" in eunit
    assert "CASADI_SYMBOL_EXPORT int ex_exact(" not in main and "int ex_exact(" in main and "ex_test_exact_" in eunit
    with pytest.raises(ValueError, match="exact"):
        compiled._generate("ex_test", [heavy, light], "", ("ex_light",), ("ex_light",))
    if compiler_available():
        lib = compile_functions("ex_test", [heavy, exact, light], light=("ex_light",), exact=("ex_exact",))
        rng = np.random.default_rng(1)
        fused = 0
        for a, b, c in rng.standard_normal((400, 3)):
            vm = float(exact(a, b, c))
            assert float(lib["ex_exact"](a, b, c)) == vm
            fused += float(lib["ex_heavy"](a, b, c)) != vm
        assert fused > 0   # (-march=native fuses the heavy one: the pragma is what keeps the exact one)


# ------------------------------------------------------------------- compilers at once
JOBS_WRAPPER = r"""
case " $* " in
  *" -c "*) echo "start" >> "$CC_LOG"; sleep 0.3; gcc "$@"; rc=$?; echo "end" >> "$CC_LOG"; exit $rc ;;
esac
exec gcc "$@"
"""


def _three_units(k: float):
    """Three Functions in three translation units (the main one, a light and a lightest one)."""
    x = ca.SX.sym("x")
    fs = [ca.Function(n, [x], [k * x + i]) for i, n in enumerate(("main_unit", "light_unit", "lightest_unit"))]
    return fs, {"light": ("light_unit",), "lightest": ("lightest_unit",)}


def test_compile_jobs_bounds_the_compilers_running_at_once(cache, monkeypatch):
    """With STRIDEMAP_COMPILE_JOBS=1 the units of a library compile one after the other (each
    ends before the next starts) and the library still works; a bad value is refused by name."""
    log = cache.base / "cc.log"
    monkeypatch.setenv("CC", str(cache.script("cc-jobs", JOBS_WRAPPER)))
    monkeypatch.setenv("CC_LOG", str(log))
    monkeypatch.setenv("STRIDEMAP_COMPILE_JOBS", "1")
    _clear_process_caches()
    fs, kw = _three_units(2.0)
    got = compile_functions("jobs_one", fs, **kw)
    assert [float(got[f.name()](1.0)) for f in fs] == [2.0, 3.0, 4.0]
    assert log.read_text().split() == ["start", "end"] * 3
    monkeypatch.setenv("STRIDEMAP_COMPILE_JOBS", "0")
    with pytest.raises(ValueError, match="STRIDEMAP_COMPILE_JOBS must be a whole number >= 1"):
        compile_functions("jobs_zero", _three_units(5.0)[0], **kw)
