"""Errors that help: each a one-line message on stderr, naming the command-line option and its unit,
with the advice that fits (the accuracy floor only near the floor), a directory given as MODEL
named as a directory, rough ground on a walker refused with its reason."""
import pytest

from stridemap.cli.app import main
from stridemap.solvers.newton import stall_advice


def one_line(capsys, *argv):
    code = main(list(argv))
    # (CasADi's own notice when a process first builds an integrator with events is not ours)
    err = "\n".join(line for line in capsys.readouterr().err.splitlines() if not line.startswith("CasADi - "))
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    return code, err.strip()


def test_a_stalled_newton_far_from_the_floor_suggests_a_guess_a_scan_or_a_branch(capsys):
    """Stalled at 0.579 (the floor is about 2e-10): once told "the integration accuracy floor; loosen tol"."""
    code, err = one_line(capsys, "solve", "scout2", "--touchdown-deg", "30", "5", "--guess", "0.38,0,1.4,2.0944")
    assert code == 1 and "the residual stalled at 0.579" in err
    assert "far above the integration accuracy floor" in err and "loosen tol" not in err
    assert "another guess" in err and "solve --scan" in err and "another branch" in err


def test_the_floor_advice_only_near_the_floor():
    assert "loosen tol" in stall_advice(5e-11, 1e-12)
    assert "loosen tol" in stall_advice(1e-9, 1e-12)           # within 10 x the floor (1e-10)
    assert "loosen tol" not in stall_advice(2.6e-2, 1e-12)
    assert "loosen tol" in stall_advice(1e-6, 1e-12, floor=1e-6)     # a caller that knows its floor
    assert "far above" in stall_advice(1e-3, 1e-12, floor=1e-6)


@pytest.mark.parametrize("argv,msg", [
    (["solve", "scout2", "--apex-height", "0.35", "--speed", "-3", "--pitch-rate-deg", "100"],
     "argument --speed: must be > 0 m/s, got -3"),
    (["family", "scout2", "--apex-height", "0.35", "--speed", "0"], "argument --speed: must be > 0 m/s, got 0"),
    (["solve", "slip", "--apex-height", "-1", "--speed", "7", "--neutral"], "argument --apex-height: must be > 0 m"),
    (["control", "scout2", "--apex-height", "0.35", "--speed", "1", "--pitch-rate-deg", "4000"],
     "argument --pitch-rate-deg: must be within ±3600 deg/s, got 4000"),
    (["solve", "scout2", "--apex-height", "0.35", "--speed", "3", "--pitch-rate-deg", "-5000"],
     "argument --pitch-rate-deg: must be within ±3600 deg/s, got -5000"),
])
def test_errors_name_the_option_and_its_unit(capsys, argv, msg):
    """Once "forward speed xdot must be > 0" (the library's key) for --speed."""
    code, err = one_line(capsys, *argv)
    assert code == 2 and msg in err and "xdot" not in err


def test_a_toe_stub_names_the_touchdown_option_in_degrees(capsys):
    code, err = one_line(capsys, "map", "slip", "--state", "0.5,7", "--touchdown-deg", "10")
    assert code == 1 and "ToeStubError" in err and "increase |touchdown_angle| (--touchdown-deg, in deg)" in err


@pytest.mark.parametrize("command", [
    ["map", "{d}", "--state", "1,7", "--touchdown-deg", "26"],
    ["solve", "{d}", "--apex-height", "1", "--speed", "7", "--neutral"],
    ["family", "{d}", "--apex-height", "0.35", "--speed", "1"],
    ["control", "{d}", "--touchdown-deg", "26", "--guess", "0.93,7.1"],
    ["simulate", "{d}", "--strides", "1"],
    ["derive", "{d}", "--out", "{d}/gen"],
], ids=lambda c: c[0])
@pytest.mark.parametrize("trailing", ["", "/"])
def test_a_directory_given_as_model_is_named_as_one(capsys, tmp_path, command, trailing):
    d = str(tmp_path / "templates") + trailing
    (tmp_path / "templates").mkdir(exist_ok=True)
    code, err = one_line(capsys, *[a.format(d=d.rstrip("/")) if a == "{d}/gen" else a.format(d=d) for a in command])
    assert code == 2 and ("is a directory" in err or "is a folder" in err) and "does not exist" not in err


def test_rough_ground_on_a_walker_is_refused_with_its_reason(capsys):
    """Once "ground heights (one height per leg) needs 2 numbers (left leg, right leg), got 1", after
    the fixed point and the controller were computed."""
    code, err = one_line(capsys, "control", "biped_walk", "--touchdown-deg", "20", "--guess", "0.976,1.11,0",
                         "--param", "k=15000", "--design", "deadbeat", "--step-limits", "5")
    assert code == 2 and "--step-limits: rough ground (a step or random terrain) is not defined for biped_walk" in err
    assert "share 1 touchdown angle" in err and "right_vertical" in err and "needs 2 numbers" not in err


def test_rough_ground_in_the_library_is_refused_with_its_reason():
    import numpy as np
    from stridemap import ReturnMap
    from stridemap.control import PassiveController
    from stridemap.control.terrain import RandomTerrain, random_survival, step_limit, step_survival
    P = ReturnMap("biped_walk", compiled=False)
    c = PassiveController(np.deg2rad([20.0]))
    x = [0.976, 1.11, 0.0]
    for call in (lambda: step_limit(P, c, x, 2, "down"), lambda: step_survival(P, c, x, 2, -0.01),
                 lambda: random_survival(P, c, x, RandomTerrain(0.01), 2, 2)):
        with pytest.raises(ValueError, match="rough ground .* is not defined for biped_walk: its 2 legs share"):
            call()


@pytest.mark.parametrize("command", ["map", "solve", "control"])
def test_help_examples_are_not_only_the_builtins(capsys, command):
    with pytest.raises(SystemExit):
        main([command, "--help"])
    out = capsys.readouterr().out
    assert "examples/templates/" in out and "biped_walk" in out


_MISTAKES = {    # a one-line change of a correct template file, and what the message must name
    "gravity=m": (("gravity=g,", "gravity=m,"), "not linear in m"),
    "damping=k": (("damping=c)", "damping=k)"), "damping force not linear"),
    "angle=x": (("angle=gamma,", "angle=x,"), "constraint 0 is not satisfied"),
    "no velocity": (("    P.set_vel(N, P.pos_from(O).dt(N))\n", "\n"), "Velocity of point P has not been defined"),
}


@pytest.mark.slow
@pytest.mark.parametrize("mistake", sorted(_MISTAKES))
def test_a_template_that_fails_its_derivation_checks_is_one_line_naming_the_file(capsys, tmp_path, mistake):
    pytest.importorskip("sympy")
    from pathlib import Path
    base = (Path(__file__).parents[1] / "data" / "templates" / "named_leg_slip.py").read_text()
    (old, new), words = _MISTAKES[mistake]
    assert old in base
    path = tmp_path / "my_slip.py"
    path.write_text(base.replace(old, new))
    code = main(["derive", str(path), "--out", str(tmp_path / "gen"), "--json"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "Traceback" not in err and len(err.splitlines()) == 1, err
    assert str(path) in err and "cannot derive the template" in err and words in err, err
    code, err = one_line(capsys, "map", str(path), "--state", "1,5", "--touchdown-deg", "25")
    assert code == 2 and words in err


@pytest.mark.parametrize("old, new, words", [
    ("bodies=[Particle(\"mass\", P, m)]", "bodies=[]", "bodies is empty"),
    ("def template():", "def template():\n    return 42\n\n\ndef _unused():", "it returned int 42"),
])
def test_a_template_without_bodies_or_returning_something_else_is_named(capsys, tmp_path, old, new, words):
    pytest.importorskip("sympy")
    from pathlib import Path
    base = (Path(__file__).parents[1] / "data" / "templates" / "named_leg_slip.py").read_text()
    assert old in base
    path = tmp_path / "t.py"
    path.write_text(base.replace(old, new))
    code, err = one_line(capsys, "derive", str(path), "--out", str(tmp_path / "gen"))
    assert code == 2 and words in err, err


@pytest.mark.parametrize("argv, words", [
    (["solve", "slip", "--pin", "y=1", "--pin", "xdot=5", "--touchdown-deg", "22", "--guess", "1,5"],
     "--pin given 2 times (y=1, xdot=5)"),
    (["solve", "scout2", "--robot", "--scan"], "--robot and --scan cannot be given together"),
    (["map", "slip", "--state", "1,5", "--touchdown-deg", "25", "--param", "k=1000", "--param", "k=20000"],
     "--param k given twice (k=1000 and k=20000)"),
    (["solve", "scout2", "--touchdown-deg", "16", "12", "--guess=-0.38,0,1.4,2"],
     "--guess -0.38,0,1.4,2: apex height y must be > 0 m"),
])
def test_conflicting_or_inadmissible_options_are_refused_as_bad_input(capsys, argv, words):
    code, err = one_line(capsys, *argv)
    assert code == 2 and words in err, err
