"""Every command's ``--json`` output against the JSON Schema shipped in the package
(src/stridemap/cli/schema/stridemap-1.json, :data:`stridemap.cli.output.SCHEMA_FILE`): successes,
failures (bad input, a failed stride, a failed solve), partial results and Ctrl-C, and the same
shapes across commands (states and inputs by name, eigenvalues as pairs, errors as {class, message})."""
import importlib.resources
import json
import shutil
from pathlib import Path

import jsonschema
import pytest

from stridemap.cli.app import main
from stridemap.cli.output import SCHEMA_FILE, SCHEMA_VERSION, load_schema
from stridemap.core.model import get_model

ROOT = Path(__file__).resolve().parents[2]
SCHEMA = load_schema()
VALIDATOR = jsonschema.Draft202012Validator(SCHEMA, format_checker=jsonschema.FormatChecker())


def run_json(capsys, *argv):
    code = main([*argv, "--json"])
    out = capsys.readouterr()
    doc = json.loads(out.out)
    errors = sorted(VALIDATOR.iter_errors(doc), key=lambda e: list(e.path))
    assert not errors, "\n".join(f"{list(e.path)}: {e.message[:300]}" for e in errors)
    assert doc["schema_version"] == SCHEMA_VERSION
    return code, doc, out.err


def test_the_schema_is_valid_and_shipped_in_the_package():
    jsonschema.Draft202012Validator.check_schema(SCHEMA)
    assert SCHEMA["$defs"]["schema_version"]["const"] == SCHEMA_VERSION
    shipped = importlib.resources.files("stridemap.cli") / "schema" / "stridemap-1.json"
    assert shipped.is_file() and json.loads(shipped.read_text()) == SCHEMA
    assert SCHEMA_FILE.name == "stridemap-1.json"
    pyproject = (ROOT / "pyproject.toml").read_text()
    assert '"stridemap.cli" = ["schema/*.json"]' in pyproject      # installed, not only in the source tree


def test_every_command_with_json_is_in_the_schema():
    from stridemap.cli.app import COMMANDS
    with_json = {c.__name__.rsplit(".", 1)[-1] for c in COMMANDS}
    assert set(SCHEMA["$defs"]["command"]["enum"]) == with_json


# -- map: every registered template -----------------------------------------------------------------
MAP_CASES = {
    "slip": (["--state", "1,7", "--touchdown-deg", "26"]),
    "scout2": (["--state", "0.36,0.01,2.2,1.9", "--touchdown-deg", "22", "17"]),
    "biped_walk": (["--state", "0.97,1.116,0", "--touchdown-deg", "21"]),
    "damped_slip": (["--state", "1,5", "--touchdown-deg", "25"]),
    "monopod": (["--state", "1.1,0,5,0", "--touchdown-deg", "25"]),
    "massive_hopper": (["--state", "1.3,0,0.3839724354387525,4.5,0,0", "--touchdown-deg", "22"]),
}


@pytest.mark.parametrize("name", sorted(MAP_CASES))
def test_map(capsys, name):
    code, d, err = run_json(capsys, "map", name, *MAP_CASES[name])
    assert code == 0, err
    m = get_model(name)
    assert d["command"] == "map" and list(d["state"]) == list(m.state_names) == list(d["next"])
    assert list(d["touchdown"]) == list(m.input_names)
    assert list(d["liftoff"]) == [n or "leg" for n in m.gait.legs]
    assert d["energy_next"] == pytest.approx(d["energy"] * (1 + d["energy_drift"]), rel=1e-12)
    assert len(d["A"]) == len(m.state_names) and len(d["B"][0]) == len(m.input_names)


def test_map_and_solve_of_a_template_with_massive_legs(capsys):
    """The inputs are the servo's setpoints; the touchdown angle (a result) and the flows are added,
    the lift-off angle is null (not recorded)."""
    code, d, err = run_json(capsys, "map", "massive_hopper", *MAP_CASES["massive_hopper"])
    assert code == 0, err
    assert list(d["touchdown"]) == ["gamma_ref"] and d["liftoff"] == {"leg": None}
    assert d["touchdown_angle"]["leg"] == pytest.approx(d["touchdown"]["gamma_ref"], abs=1e-12)
    assert set(d["flows"]) == {"hip_work", "damper_loss", "impact_loss_touchdown", "impact_loss_stop"}
    balance = d["flows"]["hip_work"] - d["flows"]["damper_loss"] - d["flows"]["impact_loss_touchdown"] \
        - d["flows"]["impact_loss_stop"]
    assert d["energy_next"] - d["energy"] == pytest.approx(balance, abs=1e-9 * d["energy"])
    code, d, err = run_json(capsys, "solve", "massive_hopper", "--guess", "1.29,-0.05,0.38,3.2,0.14,-0.6",
                            "--touchdown-deg", "18", "--param", "tau_st=-12")
    assert code == 0, err
    assert d["scheme"] == "fixed_touchdown" and d["full_residual"] < 1e-12
    assert d["state"]["y"] == pytest.approx(1.288026726, abs=1e-9)
    assert d["touchdown"]["gamma_ref"] == pytest.approx(0.3141592653589793, abs=1e-15)
    assert d["spectral_radius"] == pytest.approx(7.168929, abs=1e-6) and d["verdict"] == "unstable"
    code, d, err = run_json(capsys, "models")
    hop = next(e for e in d["models"] if e["name"] == "massive_hopper")
    assert hop["kind"] == "massive" and hop["pins"] == [] and hop["inputs"] == ["gamma_ref"]


@pytest.mark.parametrize("option", [["--pin", "energy=1400"], ["--scan"]], ids=["pin", "scan"])
def test_a_pin_and_a_scan_are_refused_for_massive_legs(capsys, option):
    code, d, err = run_json(capsys, "solve", "massive_hopper", "--guess", "1.29,-0.05,0.38,3.2,0.14,-0.6",
                            "--touchdown-deg", "18", *option)
    assert code == 2 and "isolated" in d["error"]["message"]


def test_map_by_template_path(capsys):
    code, d, err = run_json(capsys, "map", str(ROOT / "examples" / "templates" / "monopod.py"),
                            *MAP_CASES["monopod"])
    assert code == 0, err
    assert d["model"] == "monopod"


# -- solve ------------------------------------------------------------------------------------------
@pytest.mark.parametrize("argv", [
    ["slip", "--apex-height", "1", "--speed", "7", "--neutral"],
    ["slip", "--apex-height", "1", "--speed", "7", "--touchdown-deg", "26"],
    ["scout2", "--touchdown-deg", "16", "12", "--guess", "0.38,0,1.4,2.0944"],
    ["scout2", "--apex-height", "0.35", "--speed", "3", "--pitch-rate-deg", "120"],
    ["biped_walk", "--touchdown-deg", "20", "--guess", "0.976,1.11,0", "--pin", "energy=820", "--param", "k=15000"],
], ids=["neutral", "fixed", "scout2-fixed", "symmetric", "walker"])
def test_solve(capsys, argv):
    code, d, err = run_json(capsys, "solve", *argv)
    assert code == 0, err
    m = get_model(argv[0])
    assert d["converged"] is True and list(d["state"]) == list(m.state_names)
    assert list(d["touchdown"]) == list(m.input_names)
    assert all(len(z) == 2 for z in d["eigenvalues"])
    assert d["energy_next"] == pytest.approx(d["energy"], rel=1e-9)      # a fixed point: the same level


def test_solve_robot(capsys):
    code, d, err = run_json(capsys, "solve", "scout2", "--robot")
    assert code == 0, err
    assert d["case"] in ("isolated", "family") and set(d["sweep_time"]) == {"back", "front"}


# -- family, control, simulate, models, derive ------------------------------------------------------
def test_family(capsys):
    code, d, err = run_json(capsys, "family", "scout2", "--apex-height", "0.35", "--speed", "1",
                            "--pitch-rate-deg-max", "150", "--max-points", "3")
    assert code == 0, err
    assert d["n_points"] == len(d["points"]) > 0 and "params" not in d["points"][0]


@pytest.mark.parametrize("argv", [
    ["slip", "--touchdown-deg", "26", "--guess", "0.93,7.1", "--strides", "3", "--step-limits", "1"],
    ["scout2", "--touchdown-deg", "16", "12", "--guess", "0.38,0,1.4,2.0944", "--design", "deadbeat",
     "--strides", "2"],
    ["slip", "--touchdown-deg", "26", "--guess", "0.93,7.1", "--design", "passive", "--strides", "2"],
], ids=["lqr-step-limits", "deadbeat", "passive"])
def test_control(capsys, argv):
    code, d, err = run_json(capsys, "control", *argv)
    assert code == 0, err
    m = get_model(argv[0])
    assert list(d["fixed_point"]["touchdown"]) == list(m.input_names)
    assert list(d["run"]["start"]) == list(m.state_names)


def test_simulate(capsys):
    code, d, err = run_json(capsys, "simulate", "scout2", "--strides", "2")
    assert code == 0, err
    assert d["error"] is None and [r["stride"] for r in d["strides"]] == [1, 2]
    assert list(d["strides"][0]["state"]) == list(get_model("scout2").state_names)


def test_simulate_failed_stride_is_an_error_object(capsys):
    code, d, err = run_json(capsys, "simulate", "scout2", "--strides", "3", "--state", "0.2,0,1.4,0")
    assert code == 1 and d["completed"] == 0
    assert d["error"]["stride"] == 1 and d["error"]["class"].endswith("Error") and d["error"]["message"] in err


def test_models(capsys):
    code, d, err = run_json(capsys, "models")
    assert code == 0 and {"slip", "scout2"} <= {m["name"] for m in d["models"]}


def test_derive(capsys, tmp_path):
    pytest.importorskip("sympy")
    tpl = tmp_path / "my_slip.py"
    shutil.copy(ROOT / "examples" / "templates" / "damped_slip.py", tpl)
    code, d, err = run_json(capsys, "derive", str(tpl), "--name", "my_slip", "--out", str(tmp_path / "gen"))
    assert code == 0, err
    assert Path(d["module"]).is_file() and Path(d["equations"]).is_file() and d["name"] == "my_slip"


def test_sweep_and_its_verify_report(capsys, tmp_path):
    spec = tmp_path / "two.toml"
    spec.write_text('model = "slip"\ntask = "map"\n[fixed]\ny = 1.0\nxdot = 7.0\n[axes]\n'
                    'touchdown_angle_deg = [24.0, 26.0]\n')
    store = tmp_path / "two.zarr"
    code, d, err = run_json(capsys, "sweep", str(spec), "--store", str(store), "--quiet")
    assert code == 0, err
    assert d["cells"] == 2 and d["failures"] == 0 and d["store"] == str(store) and not d["already_complete"]
    code, d, err = run_json(capsys, "sweep", str(spec), "--store", str(store), "--quiet")
    assert code == 0 and d["already_complete"] and d["computed_chunks"] == 0
    code, d, err = run_json(capsys, "sweep", "--verify", str(store))
    assert code == 0 and d["ok"] and d["damage"] == [] and d["intact"] == d["chunks"]


# -- failures, for every command ---------------------------------------------------------------------
@pytest.mark.parametrize("argv,cls,status", [
    (["map", "slip", "--state", "1,7", "--touchdown-deg", "89.9"], "GroundContactError", 1),
    (["map", "slip", "--state", "1,x", "--touchdown-deg", "26"], "UsageError", 2),
    (["solve", "walker", "--apex-height", "1"], "ValueError", 2),
    (["solve", "slip", "--touchdown-deg", "5", "--guess", "1,7"], "NoConvergenceError", 1),
    (["family", "slip", "--apex-height", "1", "--speed", "7"], "UsageError", 2),
    (["control", "slip", "--touchdown-deg", "26"], "UsageError", 2),
    (["simulate", "slip", "--strides", "2"], "UsageError", 2),
    (["derive", "no_such_template.py", "--out", "gen"], "UsageError", 2),
    (["sweep", "no_such_spec.toml", "--store", "out.zarr"], "SpecError", 2),
    (["no-such-command"], "UsageError", 2),
])
def test_failure_is_an_error_object(capsys, argv, cls, status):
    code, d, err = run_json(capsys, *argv)
    assert code == status
    assert d["converged"] is False and d["error"]["class"] == cls
    assert d["command"] == (argv[0] if argv[0] != "no-such-command" else None)
    ours = [line for line in err.splitlines() if not line.startswith("CasADi - ")]   # (CasADi's own notices)
    assert len(ours) == 1 and d["error"]["message"] in ours[0]


def test_interrupted_map_is_an_error_object(capsys, monkeypatch):
    import stridemap.cli.map as cli_map

    def interrupt(*a, **k):
        raise KeyboardInterrupt
    monkeypatch.setattr(cli_map, "return_map", interrupt)
    code, d, err = run_json(capsys, "map", "slip", "--state", "1,7", "--touchdown-deg", "26")
    assert code == 130 and d["interrupted"] is True and d["error"]["class"] == "KeyboardInterrupt"


def test_the_schema_refuses_the_old_shapes(capsys):
    """The schema is strict: a state as a list, an unknown field or a string error is refused."""
    code, d, err = run_json(capsys, "map", "slip", *MAP_CASES["slip"])
    for bad in ({**d, "state": [1.0, 7.0]}, {**d, "extra": 1}, {**d, "schema_version": "stridemap/0"}):
        assert not VALIDATOR.is_valid(bad)
    assert not VALIDATOR.is_valid({"schema_version": SCHEMA_VERSION, "command": "map", "converged": False,
                                   "error": "error: a string"})


def test_interrupted_control_keeps_its_fixed_point_in_the_schema(capsys, monkeypatch):
    import stridemap.control as ctl

    def interrupt(*a, **k):
        raise KeyboardInterrupt
    monkeypatch.setattr(ctl, "simulate", interrupt)
    code, d, err = run_json(capsys, "control", "slip", "--touchdown-deg", "26", "--guess", "0.93,7.1")
    assert code == 130 and d["interrupted"] is True and "run" not in d
    assert list(d["fixed_point"]["state"]) == ["y", "xdot"]
