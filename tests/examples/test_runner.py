"""The bipedal spring-mass runner example (examples/templates/biped_run.py; Seyfarth et al. 2002).

A stride at the flight apex that names the leg stepping next: one step of the right leg, the
left leg swinging forward again once the right one has touched down, the swap of left and right
at the end. Tried as a new user would (derive the template file, then solve the generated module
by path, on the command line), and checked against the one-legged SLIP, whose map it is.
"""
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from stridemap import ReturnMap, get_model
from stridemap.cli.app import main
from stridemap.errors import ToeStubError
from stridemap.solvers.fixedpoint import fixed_touchdown

ROOT = Path(__file__).resolve().parents[2]
GENERATED = ROOT / "examples" / "generated" / "biped_run.py"
TEMPLATE = ROOT / "examples" / "templates" / "biped_run.py"
DEG = math.pi / 180
STEP = ("right_touchdown", "right_liftoff", "apex")


@pytest.fixture(scope="module")
def model():
    return get_model(GENERATED)


def _run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_the_gait_at_the_apex_names_the_next_leg(model):
    g = model.gait
    assert model.state_names == ("y", "xdot") and model.input_names == ("touchdown_angle",)
    assert g.general and g.cycle and g.relabel == (1, 0)
    assert (g.section.kind, g.section.next_leg, g.section.end_next_leg, g.section.event) == ("apex", 1, 0, "apex")
    assert g.section.start_pattern(2) == (0, 0) == g.section.end_pattern(2)
    assert get_model("biped_run").name == "biped_run"      # registered by the examples package


@pytest.mark.parametrize("compiled", [True, False], ids=["compiled", "erk"])
def test_one_stride_is_the_right_legs_step_and_the_slips_stride(model, compiled):
    """The same map as the SLIP's: to rounding in the compiled DOP853 (the same steps), to the integration
    tolerance in the interpreted erk (the general stride's event handling takes other steps)."""
    slip = get_model("slip")
    tol = 1e-13 if compiled else 1e-11
    for k, gd, x in ((20000.0, 22.0, [1.0, 5.0]), (12000.0, 26.0, [1.1, 3.0])):
        s = ReturnMap(model, model.params_type(k=k), compiled=compiled).evaluate(x, [gd * DEG])
        r = ReturnMap(slip, slip.params_type(k=k, m=80.0, l0=1.0), compiled=compiled).evaluate(x, [gd * DEG])
        assert s.sequence == STEP and s.label == "running"
        assert s.event_counts == {"left_touchdown": 0, "left_liftoff": 0, "right_touchdown": 1, "right_liftoff": 1}
        assert np.abs(s.next - r.next).max() < tol and abs(s.stride_time - r.stride_time) < tol
        assert np.abs(s.A - r.A).max() < 1e-9 and np.abs(s.B - r.B).max() < 1e-9
        assert abs(s.liftoff[1] - r.liftoff[0]) < 100 * tol


def test_the_start_apex_does_not_end_the_stride_and_a_low_apex_is_a_toe_stub(model):
    P = ReturnMap(model, compiled=True)
    s = P.evaluate([1.0, 5.0], [22 * DEG])
    assert s.stride_time > 0.3                               # ẏ = 0 at the start is not the section event
    with pytest.raises(ToeStubError, match="below its touchdown height"):
        P.evaluate([0.9, 5.0], [22 * DEG])                    # l0 cos 22° = 0.927 m


def test_a_fixed_point_at_5_m_s_is_a_period_one_run(model):
    P = ReturnMap(model, compiled=True)
    fp = fixed_touchdown(P, [22 * DEG], [1.0, 5.0], pin=("xdot", 5.0))
    assert abs(fp.state[1] - 5.0) < 1e-12 and fp.stride.sequence == STEP
    assert abs(fp.stride.liftoff[1] + 22 * DEG) < 1e-9        # the symmetric stance: γ_lo = −γ_td
    ev = np.sort(np.abs(np.linalg.eigvals(fp.stride.A)))
    assert abs(ev[1] - 1) < 1e-8 and ev[0] < 1                # the energy eigenvalue, and a stable one


def test_derive_then_solve_by_path_as_a_new_user(tmp_path):
    """`stridemap derive examples/templates/biped_run.py`, then `stridemap solve <generated path>`."""
    exe = [sys.executable, "-m", "stridemap"]
    r = subprocess.run(exe + ["derive", str(TEMPLATE), "--out", str(tmp_path)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "biped_run.py").read_bytes() == GENERATED.read_bytes()
    r = subprocess.run(exe + ["solve", str(tmp_path / "biped_run.py"), "--touchdown-deg", "22", "--guess", "1.0,5",
                              "--pin", "xdot=5", "--json"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    assert d["verdict"] == "stable" and d["sequence"] == list(STEP)
    assert d["state"]["xdot"] == pytest.approx(5.0, abs=1e-12)


def test_cli_map_by_name_and_template_path_agree(capsys):
    code, out, err = _run(capsys, "map", "biped_run", "--state", "1,5", "--touchdown-deg", "22", "--json")
    assert code == 0, err
    d = json.loads(out)
    code, out2, err = _run(capsys, "map", str(TEMPLATE), "--state", "1,5", "--touchdown-deg", "22", "--json")
    assert code == 0, err
    assert json.loads(out2)["next"] == d["next"] and d["sequence"] == list(STEP)
    code, _, err = _run(capsys, "map", "biped_run", "--state", "1,5", "--touchdown-deg", "22", "20")
    assert code == 2 and "--touchdown-deg takes 1 angle(s), got 2" in err


def test_generated_module_is_current_and_byte_identical(tmp_path):
    from stridemap.derive import build, load_template
    build(load_template(TEMPLATE), tmp_path, log=lambda *a: None)
    assert (tmp_path / "biped_run.py").read_bytes() == GENERATED.read_bytes()
    assert ((tmp_path / "equations" / "biped_run.json").read_bytes()
            == (GENERATED.parent / "equations" / "biped_run.json").read_bytes())


def test_a_section_after_a_touchdown_has_a_zero_eigenvalue():
    """docs/templates.md: the walker's running step (flight, then the touchdown of the leg whose vertical
    ends it) factors through the touchdown state, so det A = 0; its walking step (double support) and the
    runner's apex have no such zero."""
    walker = get_model(ROOT / "examples" / "generated" / "biped_walk.py")
    P = ReturnMap(walker, walker.params_type(k=20000.0))
    run = fixed_touchdown(P, [24 * DEG], [0.86, 5.0, 0.0])
    assert run.stride.label == "running"
    ev = np.sort(np.abs(np.linalg.eigvals(run.stride.A)))
    assert ev[0] < 1e-12 and abs(ev[2] - 1) < 1e-8 and abs(ev[1] - (np.trace(run.stride.A) - 1)) < 1e-9
    P = ReturnMap(walker, walker.params_type(k=15000.0))
    walk = fixed_touchdown(P, [20 * DEG], [0.976, 1.11, 0.0], pin=("energy", 820.0))
    assert walk.stride.label == "walking" and np.abs(np.linalg.eigvals(walk.stride.A)).min() > 0.5
