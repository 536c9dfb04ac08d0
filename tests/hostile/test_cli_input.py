"""Hostile input to the command line: conflicts, nonsense, unbounded runs, interrupts, closed streams.

Every case is a row of :data:`ROWS`: the command line, the exit status and a regular expression
of the one line on stderr; no row may print a traceback. The CLI runs in-process
(:func:`stridemap.cli.app.main` with captured streams); only a closed stdout and a real Ctrl-C run
a subprocess.

The property-based tests (hypothesis) run a small, derandomized search so that CI takes seconds;
for a longer search set ``STRIDEMAP_HYPOTHESIS_EXAMPLES``, e.g.
``STRIDEMAP_HYPOTHESIS_EXAMPLES=5000 pytest tests/hostile/test_cli_input.py -k hypothesis``.
"""
import json
import math
import os
import re
import signal
import subprocess
import threading
import sys
import time

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from stridemap.cli import app as cli
from stridemap.cli.parsing import MAX_STRIDES, UsageError, parse_floats
from stridemap.solvers.fixedpoint import MAX_PITCH_RATE
from stridemap.sweeps.tasks.base import MAX_PITCH_RATE as SWEEP_MAX_PITCH_RATE

EXAMPLES = int(os.environ.get("STRIDEMAP_HYPOTHESIS_EXAMPLES", "60"))
BIG = "1" + "0" * 400                     # 10**400 written out: too large for a float
GUESS2 = "0.38,0,1.4,2.0944"
SYMMETRIC = ["--apex-height", "0.35", "--speed", "1", "--pitch-rate-deg", "120"]

# (id, argv, exit status, regex of the one line on stderr)
ROWS = [
    # -- number lists: empty items, out of range ------------------------------------------------
    ("state empty middle", ["map", "slip", "--state", "1,,7", "--touchdown-deg", "26"], 2,
     r"^error: --state has an empty item \(number 2 of '1,,7'\)"),
    ("state trailing comma", ["map", "slip", "--state", "1,7,", "--touchdown-deg", "26"], 2,
     r"^error: --state has an empty item \(number 3 of '1,7,'\)"),
    ("state leading comma", ["map", "slip", "--state", ",1,7", "--touchdown-deg", "26"], 2,
     r"--state has an empty item \(number 1"),
    ("state only spaces", ["map", "slip", "--state", "  ", "--touchdown-deg", "26"], 2, r"--state is empty"),
    ("state spaces inside a number", ["map", "slip", "--state", "1 0,7", "--touchdown-deg", "26"], 2,
     r"--state must be comma-separated numbers, got '1 0,7' \(item 1: '1 0'\)"),
    ("state too long", ["map", "slip", "--state", "1,7,3", "--touchdown-deg", "26"], 2,
     r"--state takes 2 numbers: y,xdot \(SI, rad\), got 3"),
    ("state 1e400", ["map", "slip", "--state", "1e400,7", "--touchdown-deg", "26"], 2,
     r"--state item 1: 1e400 is out of range: larger than any float"),
    ("guess empty item", ["solve", "scout2", "--touchdown-deg", "16", "12", "--guess", "0.38,,1.4,2"], 2,
     r"--guess has an empty item"),
    ("robot start empty item", ["simulate", "scout2", "--strides", "1", "--state", "0.35,0,1.4,"], 2,
     r"--state has an empty item \(number 4"),
    ("poles empty item", ["control", "slip", "--touchdown-deg", "26", "--guess", "0.93,7.1", "--design", "place",
                          "--poles", "0.3,,0.1"], 2, r"--poles has an empty item"),
    ("angle 10**400", ["map", "slip", "--state", "1,7", "--touchdown-deg", BIG], 2,
     r"argument --touchdown-deg: 100000000000… \(401 characters\) is out of range: larger than any float "
     r"\(1.8e\+308\) \[deg\]"),
    ("angle 1e400", ["solve", "slip", "--apex-height", "1", "--speed", "7", "--touchdown-deg", "1e400"], 2,
     r"argument --touchdown-deg: 1e400 is out of range.*\[deg\]"),
    ("speed inf", ["solve", "slip", "--neutral", "--apex-height", "1", "--speed", "inf"], 2,
     r"argument --speed: must be a finite number \[m/s\], got 'inf'"),
    ("pitch rate nan", ["solve", "scout2", "--apex-height", "0.35", "--speed", "1", "--pitch-rate-deg", "nan"], 2,
     r"argument --pitch-rate-deg: must be a finite number \[deg/s\]"),
    ("family max 1e400", ["family", "scout2", "--apex-height", "0.35", "--speed", "1",
                          "--pitch-rate-deg-max", "1e400"], 2, r"argument --pitch-rate-deg-max: 1e400 is out of range"),
    ("torque 1e400", ["simulate", "scout2", "--strides", "1", "--torque", "1e400", "1"], 2,
     r"argument --torque: 1e400 is out of range.*\[N m\]"),
    ("damping 1e400", ["simulate", "scout2", "--strides", "1", "--damping", "1e400"], 2,
     r"argument --damping: 1e400 is out of range.*\[N s/m\]"),
    ("param 1e400", ["map", "slip", "--state", "1,7", "--touchdown-deg", "26", "--param", "k=1e400"], 2,
     r"--param k: 1e400 is out of range"),
    ("param nan", ["map", "slip", "--state", "1,7", "--touchdown-deg", "26", "--param", "k=nan"], 2,
     r"--param k: must be a finite number, got 'nan'"),
    ("pin 1e999", ["solve", "scout2", "--touchdown-deg", "16", "12", "--pin", "y=1e999"], 2,
     r"--pin y: 1e999 is out of range"),
    # -- angles named as options, in degrees --------------------------------------------------------
    ("map angle 100 deg", ["map", "slip", "--state", "1,7", "--touchdown-deg", "100"], 2,
     r"^error: --touchdown-deg must be within \(-90, 90\) deg from the vertical, got 100$"),
    ("map angle of a leg", ["map", "scout2", "--state", "0.36,0.01,2.2,1.9", "--touchdown-deg", "16", "-91"], 2,
     r"--touchdown-deg of leg front must be within \(-90, 90\) deg"),
    ("map one angle for two legs", ["map", "scout2", "--state", "0.36,0.01,2.2,1.9", "--touchdown-deg", "16"], 2,
     r"--touchdown-deg takes 2 angle\(s\) \(one per leg: back front\), got 1"),
    ("solve angle 100 deg", ["solve", "scout2", "--touchdown-deg", "100", "12"], 2,
     r"--touchdown-deg of leg back must be within \(-90, 90\) deg"),
    ("robot touchdown 95 deg", ["simulate", "scout2", "--strides", "1", "--touchdown-deg", "95", "10"], 2,
     r"^error: --touchdown-deg of leg back must be within \(-90, 90\) deg from the vertical, got 95$"),
    ("robot sweep limit 100 deg", ["simulate", "scout2", "--strides", "1", "--sweep-limit-deg", "100", "100"], 2,
     r"--sweep-limit-deg of leg back must be within \(-90, 90\) deg"),
    ("robot sweep limit ahead", ["simulate", "scout2", "--strides", "1", "--touchdown-deg", "20", "20",
                                 "--sweep-limit-deg", "-5", "25"], 2,
     r"--sweep-limit-deg 25 of leg front is not behind its touchdown angle 20 deg: "),
    ("robot torque per leg", ["simulate", "scout2", "--strides", "1", "--torque", "10"], 2,
     r"--torque takes 2 value\(s\), one per leg \(back front\), got 1"),
    ("robot negative torque", ["simulate", "scout2", "--strides", "1", "--torque", "-1", "10"], 2,
     r"--torque of leg back must be >= 0 N m"),
    ("robot start too short", ["simulate", "scout2", "--strides", "1", "--state", "0.35,0,1.4"], 2,
     r"--state takes 4 numbers: y,theta,xdot,thetadot \(SI, rad\), got 3"),
    # -- conflicts: refused, naming both options, the same in every command --------------------------
    ("control target with touchdowns", ["control", "scout2", "--touchdown-deg", "16", "12", "--guess", GUESS2,
                                        *SYMMETRIC], 2,
     r"^error: --touchdown-deg and --apex-height/--speed/--pitch-rate-deg cannot be given together"),
    ("solve target with touchdowns", ["solve", "scout2", "--touchdown-deg", "16", "12", *SYMMETRIC], 2,
     r"^error: --touchdown-deg and --apex-height/--speed/--pitch-rate-deg cannot be given together"),
    ("solve apex height with touchdowns", ["solve", "scout2", "--touchdown-deg", "16", "12",
                                           "--apex-height", "0.35"], 2,
     r"--touchdown-deg and --apex-height cannot be given together"),
    ("control apex height with touchdowns (slip)", ["control", "slip", "--touchdown-deg", "26", "--guess", "0.93,7.1",
                                                    "--apex-height", "1"], 2,
     r"--touchdown-deg and --apex-height cannot be given together"),
    ("solve guess and speed (slip)", ["solve", "slip", "--touchdown-deg", "26", "--guess", "1,7", "--speed", "7"], 2,
     r"--guess and --speed cannot be given together"),
    ("solve pitch rate for slip", ["solve", "slip", "--touchdown-deg", "26", "--apex-height", "1", "--speed", "7",
                                   "--pitch-rate-deg", "10"], 2,
     r"--touchdown-deg and --pitch-rate-deg cannot be given together: slip has no symmetric scheme"),
    ("solve neutral and pin", ["solve", "slip", "--neutral", "--apex-height", "1", "--speed", "7", "--pin", "y=1"], 2,
     r"--neutral and --pin cannot be given together"),
    ("solve neutral and guess", ["solve", "slip", "--neutral", "--apex-height", "1", "--speed", "7",
                                 "--guess", "1,7"], 2, r"--neutral and --guess cannot be given together"),
    ("solve neutral and touchdowns", ["solve", "slip", "--neutral", "--apex-height", "1", "--speed", "7",
                                      "--touchdown-deg", "20"], 2,
     r"--neutral and --touchdown-deg cannot be given together"),
    ("solve symmetric and pin", ["solve", "scout2", *SYMMETRIC, "--pin", "y=0.3"], 2,
     r"--pin and --apex-height/--speed/--pitch-rate-deg cannot be given together"),
    ("solve symmetric and guess", ["solve", "scout2", *SYMMETRIC, "--guess", GUESS2], 2,
     r"--guess and --apex-height/--speed/--pitch-rate-deg cannot be given together"),
    ("control symmetric and guess", ["control", "scout2", *SYMMETRIC, "--guess", GUESS2], 2,
     r"--guess and --apex-height/--speed/--pitch-rate-deg cannot be given together"),
    ("simulate damping twice", ["simulate", "scout2", "--strides", "1", "--param", "b=30", "--damping", "70"], 2,
     r"^error: --param b=30 and --damping 70 both set the leg damping b: give one of them$"),
    ("solve robot damping twice", ["solve", "scout2", "--robot", "--param", "b=30", "--damping", "70"], 2,
     r"^error: --param b=30 and --damping 70 both set the leg damping b"),
    ("simulate params file ignored", ["simulate", "scout2", "--strides", "1", "--params", "p.toml"], 2,
     r"--params p.toml is not read by the controlled robot"),
    ("solve robot and apex height", ["solve", "scout2", "--robot", "--apex-height", "0.35"], 2,
     r"--robot and --apex-height cannot be given together"),
    ("solve robot and neutral", ["solve", "scout2", "--robot", "--neutral"], 2,
     r"--robot and --neutral cannot be given together"),
    ("solve damping without robot", ["solve", "scout2", "--touchdown-deg", "16", "12", "--damping", "70"], 2,
     r"^error: --damping belongs to the controlled robot: give it with --robot"),
    ("solve torque without robot", ["solve", "scout2", *SYMMETRIC, "--torque", "20", "20"], 2,
     r"--torque belongs to the controlled robot"),
    ("control passive with limit", ["control", "slip", "--touchdown-deg", "26", "--guess", "0.93,7.1",
                                    "--design", "passive", "--limit-deg", "30"], 2,
     r"--limit-deg and --design passive cannot be given together"),
    ("simulate json and csv", ["simulate", "scout2", "--strides", "1", "--json", "--csv"], 2,
     r"--json and --csv cannot be given together"),
    # -- bounds -------------------------------------------------------------------------------------
    ("simulate 10**7 strides", ["simulate", "scout2", "--strides", "10000000"], 2,
     rf"^error: --strides must be at most {MAX_STRIDES} strides, got 10000000; set STRIDEMAP_MAX_STRIDES"),
    ("simulate 0 strides", ["simulate", "scout2", "--strides", "0"], 2, r"--strides must be >= 1, got 0"),
    ("control 20000 strides", ["control", "slip", "--touchdown-deg", "26", "--guess", "0.93,7.1",
                               "--strides", "20000"], 2, r"--strides must be at most 10000 strides"),
    ("control step limits 10**6", ["control", "slip", "--touchdown-deg", "26", "--guess", "0.93,7.1",
                                   "--step-limits", "1000000"], 2, r"--step-limits must be at most 10000 strides"),
    ("family pitch rate 1e9", ["family", "scout2", "--apex-height", "0.35", "--speed", "1",
                               "--pitch-rate-deg-max", "1e9"], 2,
     r"^error: --pitch-rate-deg-max must be > 0 deg/s and at most 3600 deg/s \(as solve and the sweep specs\)"),
    ("family pitch rate 3601", ["family", "scout2", "--apex-height", "0.35", "--speed", "1",
                                "--pitch-rate-deg-max", "3601"], 2, r"at most 3600 deg/s"),
    ("solve pitch rate 4000", ["solve", "scout2", "--apex-height", "0.35", "--speed", "1",
                               "--pitch-rate-deg", "4000"], 2, r"argument --pitch-rate-deg: must be within ±3600 deg/s"),
    # -- messages -----------------------------------------------------------------------------------
    ("model is a directory", ["map", "src", "--state", "1,7", "--touchdown-deg", "26"], 2,
     r"^error: model 'src' is a directory; give a template file or a generated module"),
    ("model is a directory/", ["solve", "src/", "--apex-height", "1", "--speed", "7", "--neutral"], 2,
     r"model 'src/' is a directory"),
    ("simulate slip", ["simulate", "slip", "--strides", "1"], 2,
     r"^error: model 'slip': leg 'leg' declares no hip torque; the bounding controller needs one per leg"),
    ("simulate monopod", ["simulate", "monopod", "--strides", "1"], 2,
     r"^error: command-line options \[controller\] touchdown_deg is required: the robot presets' defaults are for "
     r"'scout2', 'scout2_replica' only \(give \[controller\] touchdown_deg in the configuration file, or --touchdown-deg"),
    ("solve robot slip", ["solve", "slip", "--robot"], 2, r"model 'slip': leg 'leg' declares no hip torque"),
]


def _without_casadi_notice(err):
    """stderr without CasADi's 'Event support is experimental' notice: in-process (captured by
    pytest) the command's filter of fd 2 (stridemap.core.capture) does not apply."""
    return "".join(ln for ln in err.splitlines(True) if "Event support is experimental" not in ln)


def _run(capsys, argv):
    code = cli.main(argv)
    out, err = capsys.readouterr()
    return code, out, _without_casadi_notice(err)


@pytest.mark.parametrize("argv,code,regex", [r[1:] for r in ROWS], ids=[r[0] for r in ROWS])
def test_hostile_input_is_one_clear_line(capsys, monkeypatch, tmp_path, argv, code, regex):
    monkeypatch.chdir(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))
    got, out, err = _run(capsys, argv)
    assert got == code, err
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert re.search(regex, lines[0]), lines[0]


@pytest.mark.parametrize("argv,code,regex", [r[1:] for r in ROWS[:3] + ROWS[-6:-4]],
                         ids=[r[0] for r in ROWS[:3] + ROWS[-6:-4]])
def test_hostile_input_with_json_is_valid_json(capsys, monkeypatch, argv, code, regex):
    monkeypatch.chdir(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))
    got, out, err = _run(capsys, [*argv, "--json"])
    assert got == code and re.search(regex, err)
    d = json.loads(out)
    assert d == {"schema_version": "stridemap/1", "command": argv[0], "converged": False,
                 "error": {"class": d["error"]["class"], "message": err.strip()[len("error: "):]}}


def test_one_pitch_rate_bound_everywhere():
    assert MAX_PITCH_RATE == SWEEP_MAX_PITCH_RATE == math.radians(3600.0)


@pytest.mark.parametrize("env,argv,regex", [
    ("2", ["simulate", "scout2", "--strides", "3"], r"--strides must be at most 2 strides, got 3"),
    ("lots", ["simulate", "scout2", "--strides", "3"], r"STRIDEMAP_MAX_STRIDES must be a positive whole number"),
    ("0", ["simulate", "scout2", "--strides", "3"], r"STRIDEMAP_MAX_STRIDES must be a positive whole number"),
])
def test_the_stride_bound_is_raised_or_lowered_by_the_environment(capsys, monkeypatch, env, argv, regex):
    monkeypatch.setenv("STRIDEMAP_MAX_STRIDES", env)
    code, _, err = _run(capsys, argv)
    assert code == 2 and re.search(regex, err) and len(err.strip().splitlines()) == 1


def test_the_stride_bound_can_be_raised(capsys, monkeypatch):
    from stridemap.cli.parsing import stride_count
    monkeypatch.setenv("STRIDEMAP_MAX_STRIDES", str(10 * MAX_STRIDES))
    assert stride_count(5 * MAX_STRIDES, "--strides") == 5 * MAX_STRIDES


# -- simulate streams and keeps what it computed ---------------------------------------------------------
def _interrupt_at(monkeypatch, n, exc=KeyboardInterrupt):
    """ControlledMap.evaluate raises ``exc`` at its ``n``-th call (a Ctrl-C during stride n)."""
    from stridemap.robot.controlled import ControlledMap
    real = ControlledMap.evaluate
    calls = {"n": 0}

    def evaluate(self, *a, **k):
        calls["n"] += 1
        if calls["n"] == n:
            raise exc() if isinstance(exc, type) else exc
        return real(self, *a, **k)

    monkeypatch.setattr(ControlledMap, "evaluate", evaluate)


@pytest.mark.parametrize("exc", [KeyboardInterrupt, RuntimeError("KeyboardInterrupt")], ids=["python", "casadi"])
def test_simulate_csv_interrupted_keeps_the_rows(capsys, monkeypatch, exc):
    _interrupt_at(monkeypatch, 4, exc)
    code, out, err = _run(capsys, ["simulate", "scout2", "--strides", "50", "--csv"])
    assert code == 130
    rows = out.strip().splitlines()
    assert rows[0].startswith("stride,y,theta,xdot,thetadot,") and [r.split(",")[0] for r in rows[1:]] == ["1", "2", "3"]
    assert err.strip().splitlines() == ["interrupted: 3 of 50 strides completed (all printed)"]


def test_simulate_json_interrupted_keeps_the_strides(capsys, monkeypatch):
    _interrupt_at(monkeypatch, 3)
    code, out, err = _run(capsys, ["simulate", "scout2", "--strides", "50", "--json"])
    d = json.loads(out)
    assert code == 130 and d["interrupted"] is True and d["completed"] == 2
    assert [r["stride"] for r in d["strides"]] == [1, 2] and d["error"] is None
    assert err.strip().splitlines() == ["interrupted: 2 of 50 strides completed"]


def test_simulate_text_interrupted_in_the_first_stride(capsys, monkeypatch):
    _interrupt_at(monkeypatch, 1)
    code, out, err = _run(capsys, ["simulate", "scout2", "--strides", "5"])
    assert code == 130 and out == "" and err.strip() == "interrupted: 0 of 5 strides completed"


def test_simulate_json_complete_has_no_interrupted_key(capsys):
    code, out, _ = _run(capsys, ["simulate", "scout2", "--strides", "2", "--json"])
    d = json.loads(out)
    assert code == 0 and "interrupted" not in d and d["completed"] == 2


def test_control_interrupted_in_the_run_prints_fixed_point_and_controller(capsys, monkeypatch):
    import stridemap.control as ctl

    def simulate(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(ctl, "simulate", simulate)
    code, out, err = _run(capsys, ["control", "slip", "--touchdown-deg", "26", "--guess", "0.93,7.1", "--json"])
    d = json.loads(out)
    assert code == 130 and d["interrupted"] is True and "run" not in d and d["gain"]
    assert err.strip() == ("interrupted: the closed-loop run did not complete; the fixed point and the controller "
                           "are printed")
    code, out, err = _run(capsys, ["control", "slip", "--touchdown-deg", "26", "--guess", "0.93,7.1"])
    assert code == 130 and out.startswith("slip lqr controller at the fixed point") and "gain K" in out


def _default_sigint():
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def test_simulate_ctrl_c_keeps_the_streamed_rows():
    """A real SIGINT while `simulate --csv` streams: every row printed is whole, stderr counts them."""
    p = subprocess.Popen([sys.executable, "-m", "stridemap", "simulate", "scout2", "--strides", "10000", "--csv"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, preexec_fn=_default_sigint)
    try:
        lines = [p.stdout.readline() for _ in range(4)]        # the header and three rows, as computed
        assert lines[0].startswith("stride,") and lines[3].startswith("3,"), lines
        p.send_signal(signal.SIGINT)
        # read through the text readers (communicate would read the pipes only, and lose the rows
        # readline has already buffered: the compiled robot streams several rows per read)
        watchdog = threading.Timer(60, p.kill)
        watchdog.start()
        rest, err = p.stdout.read(), p.stderr.read()
        p.wait(timeout=60)
        watchdog.cancel()
    finally:
        if p.poll() is None:
            p.kill()
            p.communicate()
    rows = [ln for ln in "".join(lines[1:]).splitlines() + rest.splitlines() if ln]
    assert p.returncode == 130
    assert [int(r.split(",")[0]) for r in rows] == list(range(1, len(rows) + 1))
    assert all(len(r.split(",")) == len(lines[0].split(",")) for r in rows)
    assert err.strip().splitlines()[-1] == f"interrupted: {len(rows)} of 10000 strides completed (all printed)"
    assert "Traceback" not in err


# -- streams: a closed stdout ------------------------------------------------------------------------------
@pytest.mark.parametrize("argv", [["models"], ["map", "slip", "--state", "1,7", "--touchdown-deg", "26"],
                                  ["solve", "slip", "--apex-height", "1", "--speed", "7", "--neutral", "--json"],
                                  ["simulate", "scout2", "--strides", "1", "--csv"]],
                         ids=["models", "map", "solve", "simulate"])
def test_no_stdout_in_process_is_exit_1(capsys, monkeypatch, argv):
    """``sys.stdout`` is None when file descriptor 1 is closed at start-up: found before any work."""
    monkeypatch.setattr(sys, "stdout", None)
    code = cli.main(argv)
    err = _without_casadi_notice(capsys.readouterr().err)
    assert code == 1 and err == "error: cannot write the output: stdout is closed\n"


@pytest.mark.parametrize("cmd", ["models", "map slip --state 1,7 --touchdown-deg 26 --json",
                                 "sweep docs/studies/atlas.toml --store never.zarr"],
                         ids=["models", "map-json", "sweep"])
def test_closed_stdout_is_exit_1_with_one_line(cmd, tmp_path):
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    r = subprocess.run(["bash", "-c", f"exec {sys.executable} -m stridemap {cmd} >&-"], capture_output=True,
                       text=True, cwd=root, timeout=120)
    assert r.returncode == 1
    assert r.stderr == "error: cannot write the output: stdout is closed\n"
    assert not os.path.exists(os.path.join(root, "never.zarr"))


# -- a broken entry point --------------------------------------------------------------------------------
@pytest.fixture
def broken_entry_point(tmp_path, monkeypatch):
    """An installed distribution ``brokenpkg 0.1`` whose ``stridemap.templates`` entry point names a
    module that does not exist."""
    dist = tmp_path / "brokenpkg-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: brokenpkg\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text("[stridemap.templates]\nbroken = no_such_module_xyz.tpl\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    return "broken"


BROKEN = (r"^error: entry point broken = no_such_module_xyz.tpl of distribution brokenpkg 0.1 cannot be loaded: "
          r"ModuleNotFoundError: No module named 'no_such_module_xyz'$")


@pytest.mark.parametrize("argv", [
    ["map", "broken", "--state", "1,7", "--touchdown-deg", "26"],
    ["solve", "broken", "--apex-height", "1", "--speed", "7", "--neutral"],
    ["family", "broken", "--apex-height", "0.35", "--speed", "1"],
    ["control", "broken", "--touchdown-deg", "26", "--guess", "1,7"],
    ["simulate", "broken", "--strides", "1"],
], ids=lambda a: a[0])
def test_broken_entry_point_is_one_line_in_every_command(capsys, broken_entry_point, argv):
    code, out, err = _run(capsys, argv)
    assert code == 2 and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1 and re.search(BROKEN, err.strip()), err


def test_broken_entry_point_in_models_and_sweep(capsys, broken_entry_point, tmp_path):
    code, out, err = _run(capsys, ["models"])
    assert code == 0 and err == ""
    assert re.search(r"^broken: could not be loaded \(entry point broken = no_such_module_xyz.tpl of distribution "
                     r"brokenpkg 0.1 cannot be loaded: ModuleNotFoundError", out.splitlines()[-1])
    spec = tmp_path / "broken.toml"
    spec.write_text('model = "broken"\ntask = "map"\n[axes]\ny = [1.0]\nxdot = [7.0]\ntouchdown_angle_deg = [26]\n')
    code, out, err = _run(capsys, ["sweep", str(spec), "--store", str(tmp_path / "s.zarr")])
    assert code == 2 and len(err.strip().splitlines()) == 1 and "broken" in err and "Traceback" not in err


# -- hypothesis: number lists ------------------------------------------------------------------------------
FIELD_PARTS = st.sampled_from(["0", "1", "7", "26", "1.5", ".5", "5.", "-", "+", "e", "E", "e3", "e-2", "e400",
                               " ", "\t", "nan", "inf", "-inf", "Infinity", "_", "1_0", "١", "²", "∞", "x", ",,"])
LISTS = st.lists(st.one_of(FIELD_PARTS, st.sampled_from([","])), max_size=12).map("".join)


def _float_or_none(field):
    try:
        return float(field)
    except ValueError:
        return None


@settings(derandomize=True, max_examples=EXAMPLES, deadline=None)
@given(LISTS)
def test_hypothesis_parse_floats_is_float_of_each_field_or_one_line(text):
    try:
        vals = parse_floats(text, "--state")
    except UsageError as exc:
        msg = str(exc)
        assert msg.startswith("--state") and "\n" not in msg
        fields = text.split(",")
        assert any(not f.strip() or _float_or_none(f) is None or not math.isfinite(_float_or_none(f))
                   for f in fields)
        return
    fields = text.split(",")
    assert vals == [float(f) for f in fields]
    assert all(math.isfinite(v) for v in vals)


@settings(derandomize=True, max_examples=max(10, EXAMPLES // 3), deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.one_of(LISTS, st.text(max_size=12)))
def test_hypothesis_map_state_exit_status_and_one_line(capsys, text):
    code = cli.main(["map", "slip", "--state", text, "--touchdown-deg", "26", "--no-compile"])
    out, err = capsys.readouterr()
    err = _without_casadi_notice(err)
    assert code in (0, 1, 2)
    assert "Traceback" not in err
    if code:
        assert len(err.strip().splitlines()) == 1, err


def test_simulate_progress_bar_only_on_a_terminal_stderr(capsys, monkeypatch):
    """The tqdm bar goes to a terminal stderr (here a fake one) while --json holds the rows back;
    never to a stderr that is a file or pipe."""
    import io

    class Tty(io.StringIO):
        def isatty(self):
            return True

    tty = Tty()
    monkeypatch.setattr(sys, "stderr", tty)
    code = cli.main(["simulate", "scout2", "--strides", "2", "--json"])
    assert code == 0 and "simulate: 100%" in tty.getvalue() and "2/2" in tty.getvalue()
    monkeypatch.undo()
    code, out, err = _run(capsys, ["simulate", "scout2", "--strides", "2", "--csv"])
    assert code == 0 and err == ""
