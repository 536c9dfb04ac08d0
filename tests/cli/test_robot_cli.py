"""stridemap simulate and solve --robot: JSON, CSV, config files, errors naming the parameter."""
import csv
import io
import json

import numpy as np
import pytest

from stridemap.cli.app import main
from stridemap.robot.config import DEFAULT_START


def run(capsys, *argv):
    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


def test_simulate_json_strides_and_energy_flows(capsys):
    code, out, err = run(capsys, "simulate", "scout2", "--strides", "3", "--json")
    assert code == 0, err
    d = json.loads(out)
    assert d["completed"] == 3 and d["error"] is None and d["params"]["b"] == 90.0
    assert d["drive"]["R_in"] == 0.15 and d["controller"]["inputs"]["back_torque"] == 27.0
    assert list(d["start"].values()) == list(DEFAULT_START)
    for r in d["strides"]:
        # every stride balances: E_end - E_start = W_hip - W_damp
        assert r["energy_end"] - r["energy_start"] == pytest.approx(r["hip_work"] - r["damper_loss"], abs=1e-8)
        assert r["battery_energy"] > r["hip_work"] > 0 and r["sequence"]
    # near the default limit cycle the apex hardly moves
    assert abs(d["strides"][-1]["state"]["xdot"] - DEFAULT_START[2]) < 1e-3


def test_simulate_csv_matches_json(capsys):
    _, js, _ = run(capsys, "simulate", "scout2", "--strides", "2", "--json", "--torque", "25", "28")
    code, out, err = run(capsys, "simulate", "scout2", "--strides", "2", "--csv", "--torque", "25", "28")
    assert code == 0, err
    rows = list(csv.DictReader(io.StringIO(out)))
    ref = json.loads(js)["strides"]
    assert len(rows) == 2
    for r, q in zip(rows, ref):
        flat = {**q["state"], **q, "back_limited_time": q["limited_time"]["back"]}
        for k in ("y", "theta", "xdot", "thetadot", "hip_work", "battery_energy", "back_limited_time"):
            assert float(r[k]) == pytest.approx(flat[k], rel=1e-10, abs=1e-12)


def test_config_file_and_options_override(tmp_path, capsys):
    f = tmp_path / "robot.toml"
    f.write_text("[params]\nb = 45.0\n[drive]\nR_in = 0.3\n[controller]\ntorque = [20.0, 21.0]\n"
                 "[start]\nstate = [0.35, 0.0, 1.3, 0.0]\n")
    code, out, err = run(capsys, "simulate", "scout2", "--strides", "1", "--json", "--config", str(f),
                         "--torque", "22", "23")
    assert code == 0, err
    d = json.loads(out)
    assert d["params"]["b"] == 45.0 and d["drive"]["R_in"] == 0.3
    assert d["controller"]["inputs"]["back_torque"] == 22.0 and d["controller"]["inputs"]["front_torque"] == 23.0
    assert d["start"]["xdot"] == 1.3


@pytest.mark.parametrize("argv,fragment", [
    (["--drive", "R_in=-1"], r"\[drive\] R_in: drive parameter 'R_in' must be >= 0"),
    (["--sweep-limit-deg", "30", "-5"], r"--sweep-limit-deg 30 of leg back is not behind its touchdown angle "
                                         r"25.065 deg \(the default; --touchdown-deg sets it\)"),
    (["--torque", "100", "10"], r"'torque\[0\]' = 100.0 N m of leg 'back' is beyond what the amplifiers"),
    (["--damping", "-3"], r"damping 'b' must be >= 0"),
    (["--drive", "K_X=1"], r"K_X: unknown drive parameter"),
    (["--strides", "0"], r"--strides must be >= 1"),
])
def test_bad_options_are_one_line_and_exit_2(capsys, argv, fragment):
    import re
    args = ["simulate", "scout2", "--strides", "1", *argv]
    code, out, err = run(capsys, *args)
    assert code == 2 and re.search(fragment, err), err
    assert err.count("\n") == 1


def test_bad_config_file_names_the_file_and_key(tmp_path, capsys):
    f = tmp_path / "bad.toml"
    f.write_text("[controller]\ntorque = [20.0, 20.0]\nsweep_limit_deg = [40.0, -5.0]\n")
    code, _, err = run(capsys, "simulate", "scout2", "--strides", "1", "--config", str(f))
    assert code == 2 and f"{f}: [controller] sweep_limit_deg" in err
    code, _, err = run(capsys, "simulate", "scout2", "--strides", "1", "--config", str(tmp_path / "missing.toml"))
    assert code == 2 and "cannot read the config file" in err


def test_simulate_reports_a_fall_with_exit_1(capsys):
    code, out, err = run(capsys, "simulate", "scout2", "--strides", "5", "--json", "--state", "0.33,0,1.0,0",
                         "--touchdown-deg", "14", "10", "--torque", "10", "10")
    d = json.loads(out)
    assert code == 1 and d["completed"] < 5 and "error: stride" in err
    assert d["error"]["class"].endswith("Error") and d["error"]["stride"] == d["completed"] + 1


def test_solve_robot_says_which_case(capsys):
    code, out, err = run(capsys, "solve", "scout2", "--robot", "--json")
    assert code == 0, err
    d = json.loads(out)
    assert d["case"] == "isolated" and d["residual"] < 1e-10 and d["verdict"] == "stable"
    assert len(d["eigenvalues"]) == 4 and np.array(d["B"]).shape == (4, 6)
    assert 0.3 < d["specific_resistance"] < 1.0
    code, out, _ = run(capsys, "solve", "scout2", "--robot", "--damping", "0", "--torque", "0", "0",
                       "--touchdown-deg", "16", "12", "--guess", "0.38,0,1.4,2.0944")
    assert code == 0 and "member of a family of the conservative map" in out
    code, _, err = run(capsys, "solve", "scout2", "--robot", "--apex-height", "0.3")
    assert code == 2 and "--apex-height is for the passive schemes" in err


def test_passive_solve_is_unchanged(capsys):
    code, out, _ = run(capsys, "solve", "scout2", "--touchdown-deg", "16", "12", "--guess", "0.38,0,1.4,2.0944")
    assert code == 0 and out.startswith("scout2 fixed_touchdown fixed point") and "case:" not in out


@pytest.mark.parametrize("command", [["simulate", "--strides", "1"], ["solve", "--robot"]])
def test_a_model_the_robot_cannot_drive_is_named_first(capsys, command):
    """`simulate slip` once said the default touchdown angles needed 1 number, not that SLIP has no
    hip torques and no pitch."""
    code, _, err = run(capsys, command[0], "slip", *command[1:])
    assert code == 2
    assert "model 'slip': leg 'leg' declares no hip torque; the bounding controller needs one per leg" in err
    assert "touchdown_deg" not in err and "()" not in err


def test_the_documented_simulate_examples_run(capsys, monkeypatch):
    """Every example of `stridemap simulate --help` (also in docs/robot-guide.md) runs all its strides."""
    import shlex
    from pathlib import Path
    from stridemap.cli.simulate import SIMULATE_EXAMPLE
    root = Path(__file__).resolve().parents[2]
    monkeypatch.chdir(root)                       # examples/robot.toml is named relative to the checkout
    guide = (root / "docs" / "robot-guide.md").read_text()
    lines = [ln.strip() for ln in SIMULATE_EXAMPLE.splitlines()[1:] if ln.strip()]
    assert len(lines) >= 3
    for line in lines:
        argv = shlex.split(line)[1:]
        if "--strides" in argv and "--json" not in argv and "--csv" not in argv:
            continue                               # the plain table: covered by the json/csv examples
        code = main(argv)
        out = capsys.readouterr()
        assert code == 0, (line, out.err)
        n = int(argv[argv.index("--strides") + 1])
        if "--json" in argv:
            assert len(json.loads(out.out)["strides"]) == n
        else:
            assert len(out.out.strip().splitlines()) == n + 1          # header + one row per stride
        if "simulate scout2 --strides 20" in line:
            assert line in guide


@pytest.mark.slow
def test_solve_robot_on_legs_with_mass_solves_the_replica_preset(capsys):
    """``solve scout2_replica --robot``: the replica's preset (its leg parameters, the default controller)
    and its stable cycle on all eight states; the specific resistance per the whole robot's weight."""
    from stridemap.robot.presets import SCOUT2_REPLICA
    code, out, err = run(capsys, "solve", "scout2_replica", "--robot", "--json")
    assert code == 0, err
    d = json.loads(out)
    assert d["converged"] and d["case"] == "isolated" and d["params"]["mu"] == dict(SCOUT2_REPLICA.params)["mu"]
    assert np.allclose(list(d["state"].values()), SCOUT2_REPLICA.start, atol=1e-9)
    assert d["stable"] and len(d["eigenvalues"]) == 8
    assert d["specific_resistance"] == pytest.approx(
        d["battery_energy"] / (d["stride_time"] * (19.32 + 4 * 0.388) * 9.81 * d["speed"]), rel=1e-9)
