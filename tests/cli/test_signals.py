"""The command line under pipes, full disks, Ctrl-C and failures.

The real CLI runs in subprocesses (``python -m stridemap``); every subprocess is killed and
reaped at the end of its test. Interrupts of ``map`` and ``solve`` (far too quick to catch
with a real signal) are checked in-process with CasADi's way of reporting one: a
``RuntimeError('KeyboardInterrupt')`` from inside the call.
"""
import csv
import json
import os
import signal
import subprocess
import sys
import time

import pytest

from stridemap.cli import app as cli
from stridemap.cli.family import csv_fields
from stridemap.core.model import get_model
from stridemap.core.returnmap import ReturnMap

SOLVE = ["solve", "scout2", "--apex-height", "0.35", "--speed", "3", "--pitch-rate-deg", "120"]
# the interpreted family at 3 m/s runs ~10 s (117 points) on this machine: long enough to interrupt
LONG_FAMILY = ["family", "scout2", "--apex-height", "0.35", "--speed", "3", "--max-points", "1000",
               "--pitch-rate-deg-max", "3600", "--no-compile"]


def _default_sigint():
    # a shell or CI runner may start us with SIGINT ignored, which a child would inherit
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@pytest.fixture
def spawn():
    """Start ``python -m stridemap ARGS``; every process started is killed and reaped at teardown."""
    procs = []

    def start(args, **kw):
        kw.setdefault("stdout", subprocess.PIPE)
        kw.setdefault("stderr", subprocess.PIPE)
        p = subprocess.Popen([sys.executable, "-m", "stridemap", *args], text=True,
                             preexec_fn=_default_sigint, **kw)
        procs.append(p)
        return p

    yield start
    for p in procs:
        if p.poll() is None:
            p.kill()
        p.communicate()


def _lines(text):
    return [ln for ln in text.splitlines() if ln.strip()]


def _main(argv):
    """cli.main in-process; an interrupt escaping it fails the test instead of stopping pytest."""
    try:
        return cli.main(argv)
    except KeyboardInterrupt:
        pytest.fail("KeyboardInterrupt escaped main()")


def test_closed_pipe_ends_quietly_with_141(spawn):
    """`stridemap solve ... --json | head -n 0`: today a BrokenPipeError traceback and exit 1."""
    r, w = os.pipe()
    os.close(r)                                    # the reader is already gone
    try:
        p = spawn([*SOLVE, "--json"], stdout=w)
    finally:
        os.close(w)
    _, err = p.communicate(timeout=120)
    assert p.returncode == cli.EXIT_BROKEN_PIPE == 141
    assert err == ""                               # quietly: no traceback, no "Exception ignored"


CONTROL = ["control", "slip", "--touchdown-deg", "26", "--guess", "0.93,7.1", "--strides", "2"]


@pytest.mark.parametrize("argv", [SOLVE, CONTROL], ids=["solve", "control"])
@pytest.mark.parametrize("extra", [["--json"], []])
def test_full_disk_on_stdout_is_one_line_and_exit_1(spawn, extra, argv):
    """stdout to /dev/full: once an OSError traceback (control: the bare '[Errno 28] ...')."""
    with open("/dev/full", "w") as full:
        p = spawn([*argv, *extra], stdout=full)
        _, err = p.communicate(timeout=120)
    assert p.returncode == 1
    assert _lines(err) == ["error: cannot write the output: No space left on device"]


def _wait_for_rows(directory, name, n, proc, timeout=60):
    """Wait until the family has streamed ``n`` rows to its hidden temporary CSV."""
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        assert proc.poll() is None, proc.communicate()
        for f in directory.glob(f".{name}.*.tmp"):
            try:
                if f.read_text().count("\n") >= n + 1:   # header + n rows
                    return
            except FileNotFoundError:
                pass
        time.sleep(0.05)
    raise AssertionError(f"the family did not reach {n} points within {timeout} s")


def _check_partial_csv(path, n):
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == csv_fields(get_model("scout2"))
    assert len(rows) == n + 1
    assert all(len(r) == len(csv_fields(get_model("scout2"))) for r in rows[1:])
    for r in rows[1:]:
        assert r[csv_fields(get_model("scout2")).index("verdict")] in ("stable", "marginal", "unstable")
        [float(v) for v in r[:10]]
    return rows


def test_sigint_during_family_json_and_csv(spawn, tmp_path):
    """Ctrl-C mid-family: exit 130, one line, valid JSON of the points so far, the old CSV untouched,
    the completed rows in fam.partial.csv. Today: exit 1, a RuntimeError: KeyboardInterrupt traceback,
    the old CSV truncated to 0 bytes."""
    target = tmp_path / "fam.csv"
    target.write_text("previous results\n")
    p = spawn([*LONG_FAMILY, "--json", "--csv", str(target)])
    _wait_for_rows(tmp_path, "fam.csv", 3, p)
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=60)
    assert p.returncode == cli.EXIT_INTERRUPTED == 130, err
    lines = _lines(err)
    assert len(lines) == 1 and lines[0].startswith("interrupted: ") and "Traceback" not in err
    d = json.loads(out)
    n = d["n_points"]
    assert d["interrupted"] is True and n == len(d["points"]) >= 3
    assert all(pt["converged"] and pt["residual"] <= 1e-10 for pt in d["points"])
    assert all(pt["verdict"] in ("stable", "marginal", "unstable") for pt in d["points"])
    assert target.read_text() == "previous results\n"           # never mistaken for a finished run
    partial = tmp_path / "fam.partial.csv"
    assert str(partial) in lines[0] and f"{n} rows" in lines[0]
    rows = _check_partial_csv(partial, n)
    # the partial CSV holds exactly the points the JSON reports
    thd = [float(r[csv_fields(get_model("scout2")).index("thetadot")]) for r in rows[1:]]
    assert thd == [pt["state"]["thetadot"] for pt in d["points"]]
    assert sorted(f.name for f in tmp_path.iterdir()) == ["fam.csv", "fam.partial.csv"]   # no debris


def test_sigint_during_family_text(spawn, tmp_path):
    """Without --json: exit 130, one line on stderr, the summary of what was computed on stdout."""
    target = tmp_path / "fam.csv"
    p = spawn([*LONG_FAMILY, "--csv", str(target)])
    _wait_for_rows(tmp_path, "fam.csv", 2, p)
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=60)
    assert p.returncode == 130, err
    lines = _lines(err)
    assert len(lines) == 1 and "fam.partial.csv" in lines[0] and "not written" in lines[0]
    assert "stopped: interrupted" in out and "written:" not in out
    assert not target.exists()
    _check_partial_csv(tmp_path / "fam.partial.csv", int(lines[0].split()[1]))


def test_failed_family_leaves_existing_csv_untouched(tmp_path, capsys):
    """The first fixed point does not exist: exit 1; today the old file was already truncated."""
    target = tmp_path / "fam.csv"
    target.write_text("previous results\n")
    code = cli.main(["family", "scout2", "--apex-height", "0.2", "--speed", "5", "--csv", str(target)])
    err = capsys.readouterr().err
    assert code == 1 and "NoConvergenceError" in err
    assert target.read_text() == "previous results\n"
    assert [f.name for f in tmp_path.iterdir()] == ["fam.csv"]


def test_complete_family_replaces_csv_with_readable_file(tmp_path, capsys):
    target = tmp_path / "fam.csv"
    target.write_text("previous results\n")
    os.chmod(target, 0o644)
    code = cli.main(["family", "scout2", "--apex-height", "0.35", "--speed", "3", "--max-points", "4",
                     "--csv", str(target)])
    assert code == 0, capsys.readouterr().err
    _check_partial_csv(target, 4)
    assert os.stat(target).st_mode & 0o777 == 0o644
    assert [f.name for f in tmp_path.iterdir()] == ["fam.csv"]


def test_family_csv_that_is_a_directory_fails_before_computing(tmp_path, capsys):
    code = cli.main(["family", "scout2", "--apex-height", "0.35", "--speed", "1", "--csv", str(tmp_path)])
    err = capsys.readouterr().err
    assert code == 2 and "cannot write --csv" in err and len(_lines(err)) == 1


def _casadi_interrupt(self, *a, **k):
    raise RuntimeError("KeyboardInterrupt")       # what a Ctrl-C inside a CasADi call looks like


@pytest.mark.parametrize("argv", [
    ["map", "scout2", "--state", "0.36,0.01,2.2,1.9", "--touchdown-deg", "22", "17"],
    SOLVE,
    ["family", "scout2", "--apex-height", "0.35", "--speed", "3"],
])
@pytest.mark.parametrize("as_json", [True, False])
def test_interrupt_inside_casadi_is_exit_130_for_every_command(monkeypatch, capsys, argv, as_json):
    monkeypatch.setattr(ReturnMap, "evaluate", _casadi_interrupt)
    before = signal.getsignal(signal.SIGINT)
    code = _main([*argv, *(["--json"] if as_json else [])])
    out, err = capsys.readouterr()
    assert code == 130
    assert len(_lines(err)) == 1 and _lines(err)[0].startswith("interrupted")
    assert signal.getsignal(signal.SIGINT) is before          # the handler is restored
    if as_json:
        d = json.loads(out)
        assert d["interrupted"] is True
        if argv[0] == "family":
            assert d["points"] == [] and d["n_points"] == 0


def test_python_keyboard_interrupt_mid_family_keeps_points(monkeypatch, capsys):
    """A KeyboardInterrupt raised in Python code (how a Ctrl-C shows on the compiled path) while
    the 4th point is being finished: the 3 completed points are kept."""
    import stridemap.solvers.continuation as cont
    real = cont.finish_fixed_point
    calls = {"n": 0}

    def finish(*a, **k):
        calls["n"] += 1
        if calls["n"] == 3:
            raise KeyboardInterrupt
        return real(*a, **k)

    monkeypatch.setattr(cont, "finish_fixed_point", finish)
    code = _main(["family", "scout2", "--apex-height", "0.35", "--speed", "3", "--json"])
    out, err = capsys.readouterr()
    d = json.loads(out)
    assert code == 130 and d["interrupted"] and d["n_points"] == 3
    assert d["stop_reason"].startswith("interrupted")
    assert all(e["index"] < d["n_points"] for e in d["events"])
