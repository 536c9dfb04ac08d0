"""The command-line interface (in-process through main(), one subprocess check)."""
import json
import math
import subprocess
import sys

import pytest

from stridemap.cli.app import main


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    # in-process the command's filter of CasADi's experimental-event notice (stridemap.core.capture,
    # on fd 2) does not see pytest's captured stderr: drop the notice here
    err = "".join(ln for ln in err.splitlines(True) if "Event support is experimental" not in ln)
    return code, out, err


def test_solve_slip_neutral_json(capsys):
    code, out, err = run(capsys, "solve", "slip", "--apex-height", "1", "--speed", "7", "--neutral", "--json")
    assert code == 0, err
    d = json.loads(out)
    assert d["scheme"] == "neutral" and d["converged"]
    assert math.degrees(d["touchdown"]["touchdown_angle"]) == pytest.approx(28.8678, abs=1e-3)
    for key in ("model", "params", "iterations", "residual", "state", "liftoff", "energy", "stride_time",
                "sequence", "eigenvalues", "eigenvalues_energy_level", "spectral_radius", "stable", "verdict", "A", "B"):
        assert key in d


def test_solve_slip_fixed_angle_on_energy_level(capsys):
    code, out, _ = run(capsys, "solve", "slip", "--apex-height", "1", "--speed", "7", "--touchdown-deg", "26",
                       "--json")
    d = json.loads(out)
    assert code == 0 and d["scheme"] == "fixed_touchdown"
    assert d["state"]["xdot"] == pytest.approx(7.1, abs=0.05)


def test_solve_scout2_fig_3_10(capsys):
    code, out, _ = run(capsys, "solve", "scout2", "--touchdown-deg", "16", "12", "--guess", "0.38,0,1.4,2.0944",
                       "--json")
    d = json.loads(out)
    assert code == 0 and d["converged"] and d["residual"] <= 1e-12
    assert d["state"]["y"] == pytest.approx(0.32, abs=0.01)
    assert math.degrees(d["state"]["thetadot"]) == pytest.approx(143.75, abs=0.5)
    assert d["sequence"] == ["back_touchdown", "front_touchdown", "back_liftoff", "front_liftoff", "apex"]
    assert len(d["A"]) == 4 and len(d["B"][0]) == 2


def test_solve_scout2_pin(capsys):
    code, out, _ = run(capsys, "solve", "scout2", "--touchdown-deg", "16", "12", "--guess", "0.38,0,1.4,2.0944",
                       "--pin", "y=0.33", "--json")
    assert code == 0 and json.loads(out)["state"]["y"] == pytest.approx(0.33, abs=1e-10)


def test_solve_scout2_symmetric_human_readable(capsys):
    code, out, _ = run(capsys, "solve", "scout2", "--apex-height", "0.35", "--speed", "3", "--pitch-rate-deg", "120")
    assert code == 0 and "symmetric fixed point" in out and "deg" in out


def test_map_json(capsys):
    code, out, _ = run(capsys, "map", "scout2", "--state", "0.36,0.01,2.2,1.9", "--touchdown-deg", "22", "17",
                       "--json")
    d = json.loads(out)
    assert code == 0
    assert set(d) >= {"model", "params", "state", "touchdown", "next", "liftoff", "sequence", "event_times",
                      "stride_time", "energy_drift", "A", "B"}
    assert abs(d["energy_drift"]) < 1e-10


def test_family_csv(capsys, tmp_path):
    f = tmp_path / "fam.csv"
    code, out, _ = run(capsys, "family", "scout2", "--apex-height", "0.35", "--speed", "3",
                       "--pitch-rate-deg-max", "60", "--max-points", "5", "--csv", str(f))
    assert code == 0
    rows = f.read_text().strip().splitlines()
    assert rows[0].startswith("y,theta,xdot,thetadot") and len(rows) >= 3


@pytest.mark.parametrize("argv,msg", [
    (["solve", "slip", "--apex-height", "1", "--speed", "7", "--neutral", "--touchdown-deg", "20"], "--neutral"),
    (["solve", "walker", "--apex-height", "1"], "unknown model"),
    (["map", "scout2", "--state", "0.3,x,1,1", "--touchdown-deg", "16", "12"], "comma-separated"),
    (["solve", "scout2", "--touchdown-deg", "16", "12", "--param", "m=-1"], "'m' must be > 0"),
    (["solve", "scout2", "--apex-height", "0.35"], "missing --speed, --pitch-rate-deg"),
    (["family", "scout2", "--apex-height", "-0.35", "--speed", "1"], "argument --apex-height: must be > 0 m"),
    (["family", "scout2", "--apex-height", "0.35", "--speed", "1", "--pitch-rate-deg-max", "-5"],
     "--pitch-rate-deg-max must be > 0 deg/s"),
    (["solve", "scout2", "--apex-height", "0.35", "--speed", "3", "--pitch-rate-deg", "1e12"],
     "argument --pitch-rate-deg: must be within ±3600 deg/s"),
])
def test_bad_input_is_one_clear_line(capsys, argv, msg):
    code, out, err = run(capsys, *argv, "--json")
    assert code == 2
    assert msg in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert json.loads(out) == {"schema_version": "stridemap/1", "command": argv[0], "converged": False,
                               "error": {"class": json.loads(out)["error"]["class"], "message": err.strip()[len("error: "):]}}


def test_stride_failure_exit_code(capsys):
    code, out, err = run(capsys, "map", "scout2", "--state", "0.1,0,1,1", "--touchdown-deg", "22", "17")
    assert code == 1 and "ToeStubError" in err


def test_non_convergence_json(capsys):
    code, out, err = run(capsys, "solve", "scout2", "--touchdown-deg", "16", "12", "--guess", "0.2,0,1.4,2", "--json")
    assert code == 1 and json.loads(out)["converged"] is False


def test_params_file(capsys, tmp_path):
    f = tmp_path / "p.toml"
    f.write_text("m = 20.0\n[scout2]\nk_b = 6000.0\nk_f = 6500.0\n")
    code, out, _ = run(capsys, "map", "scout2", "--state", "0.36,0.01,2.2,1.9", "--touchdown-deg", "22", "17",
                       "--params", str(f), "--json")
    d = json.loads(out)
    assert code == 0 and (d["params"]["k_b"], d["params"]["k_f"], d["params"]["m"]) == (6000.0, 6500.0, 20.0)


@pytest.mark.parametrize("text,msg", [("[slip]\nk = 1.0\n", "no [scout2] table"),
                                      ("[walker]\nk = 1.0\n", "unknown table"),
                                      ("k_b = true\n", "must be a number")])
def test_params_file_errors(capsys, tmp_path, text, msg):
    f = tmp_path / "p.toml"
    f.write_text(text)
    code, out, err = run(capsys, "map", "scout2", "--state", "0.36,0.01,2.2,1.9", "--touchdown-deg", "22", "17",
                         "--params", str(f))
    assert code == 2 and msg in err


def test_family_unwritable_csv_fails_before_computing(capsys):
    code, out, err = run(capsys, "family", "scout2", "--apex-height", "0.35", "--speed", "1",
                         "--csv", "/nonexistent/dir/x.csv")
    assert code == 2 and "cannot write --csv" in err and "Traceback" not in err


def test_python_dash_m_help_shows_examples():
    r = subprocess.run([sys.executable, "-m", "stridemap", "solve", "--help"], capture_output=True, text=True)
    assert r.returncode == 0 and "stridemap solve scout2 --touchdown-deg 16 12" in r.stdout


@pytest.mark.parametrize("as_json", [True, False])
def test_marginal_verdict_reaches_json_and_text(capsys, monkeypatch, as_json):
    """A radius 1 + 1e-12 is printed as marginal (JSON verdict, stable false; text summary)."""
    import numpy as np

    import stridemap.solvers.fixedpoint as fpm
    from stridemap.solvers.stability import analyse

    marginal = np.array([[1.0, 0.0], [0.0, -(1 + 1e-12)]])   # energy eigenvalue 1, the other on the circle
    monkeypatch.setattr(fpm, "analyse", lambda A, g, conservative=True: analyse(marginal, [1.0, 0.0]))
    code, out, _ = run(capsys, "solve", "slip", "--apex-height", "1", "--speed", "7", "--neutral",
                       *(["--json"] if as_json else []))
    assert code == 0
    if as_json:
        d = json.loads(out)
        assert d["verdict"] == "marginal" and d["stable"] is False
    else:
        assert out.rstrip().endswith(": marginal")


def test_cache_problems_are_one_line_warnings_on_the_command_line(tmp_path):
    """A cache path that is a file: one warning line, and the command still succeeds."""
    import os
    import subprocess
    import sys
    bad = tmp_path / "not-a-dir"
    bad.write_text("")
    env = dict(os.environ, STRIDEMAP_CACHE=str(bad))
    proc = subprocess.run([sys.executable, "-m", "stridemap", "map", "slip", "--state", "1,7", "--touchdown-deg", "26"],
                          capture_output=True, text=True, env=env, timeout=300)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("warning: compile cache") and "unusable" in lines[0], lines
    assert "next apex" in proc.stdout


def test_no_command_lists_every_command(capsys):
    """`stridemap` alone once listed the commands without `simulate`."""
    from stridemap.cli.app import build_parser
    assert main([]) == 2
    err = capsys.readouterr().err
    sub = next(a for a in build_parser()._actions if a.__class__.__name__ == "_SubParsersAction")
    assert set(sub.choices) >= {"simulate", "map", "solve", "family", "control", "models", "derive", "sweep"}
    assert all(name in err for name in sub.choices), err


def test_family_csv_columns_come_from_the_model():
    """Scout II keeps the thesis's column names; another two-legged template gets its own."""
    from stridemap.cli.family import csv_fields
    from stridemap.core.model import get_model
    assert csv_fields(get_model("scout2"))[:8] == ["y", "theta", "xdot", "thetadot", "gamma_b_td", "gamma_f_td",
                                                   "gamma_b_lo", "gamma_f_lo"]
    walker = csv_fields(get_model("biped_walk"))
    assert walker[:7] == ["y", "xdot", "ydot", "gamma_l_td", "gamma_r_td", "gamma_l_lo", "gamma_r_lo"]


def test_a_list_option_may_start_with_a_minus_sign(capsys):
    """`--state -1,5` reaches the model's own check (argparse alone says "expected one argument")."""
    from stridemap.cli.app import main
    assert main(["map", "slip", "--state", "-1,5", "--touchdown-deg", "25"]) == 2
    assert "apex height y must be > 0 m, got -1.0" in capsys.readouterr().err
    assert main(["solve", "scout2", "--touchdown-deg", "16", "12", "--guess", "-0.38,0,1.4,2.0944"]) == 2   # bad input, refused before the solver starts
    assert "apex height y must be > 0 m, got -0.38" in capsys.readouterr().err


@pytest.mark.parametrize("opt,value,msg", [("--pitch-rate-deg-max", "-5", "--pitch-rate-deg-max must be > 0 deg/s"),
                                           ("--max-points", "0", "--max-points must be >= 1")])
def test_family_limits_are_checked_in_the_options_own_units(opt, value, msg, capsys):
    from stridemap.cli.app import main
    assert main(["family", "scout2", "--apex-height", "0.35", "--speed", "1", opt, value]) == 2
    assert msg in capsys.readouterr().err


def test_version(capsys):
    import stridemap
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    assert capsys.readouterr().out.strip() == f"stridemap {stridemap.__version__}"
