"""The bipedal spring-mass walker example (examples/templates/biped_walk.py; Geyer et al. 2006).

A general stride end to end: section at vertical orientation of the stance leg, legs cycling
back to swing, the left/right swap at the end, one shared touchdown angle. Every numerical
claim is checked independently: A and B against central differences, compiled DOP853 against
interpreted erk, the energy balance, the section geometry from the dense trajectory.
"""
import json
import math
from pathlib import Path

import numpy as np
import pytest

from stridemap import ReturnMap, get_model
from stridemap.cli.app import main
from stridemap.errors import GroundContactError
from stridemap.solvers.fixedpoint import fixed_touchdown
from stridemap.solvers.stability import energy_gradient

ROOT = Path(__file__).resolve().parents[2]
GENERATED = ROOT / "examples" / "generated" / "biped_walk.py"
TEMPLATE = ROOT / "examples" / "templates" / "biped_walk.py"
DEG = math.pi / 180

#: a walking stride (double support) and a running one (the left leg lifts off before the right
#: leg touches down), at the defaults m = 80 kg, l0 = 1 m, k = 20 kN/m
WALK = ([0.97, 1.116, 0.0], [21 * DEG])
RUN = ([0.98, 3.0, 0.0], [25 * DEG])
#: a stable walking fixed point (k = 15 kN/m, gamma_td = 20 deg, E = 820 J); see docs/walker.md
STABLE = dict(k=15000.0, gamma=20 * DEG, E=820.0, guess=[0.976, 1.11, 0.0])


@pytest.fixture(scope="module")
def model():
    return get_model(GENERATED)


@pytest.fixture(scope="module")
def maps(model):
    return {"compiled": ReturnMap(model, compiled=True), "erk": ReturnMap(model, compiled=False)}


def _fd(P, x, u, h=1e-6):
    x, u = np.asarray(x, float), np.asarray(u, float)
    A = np.column_stack([(P(x + h * e, u) - P(x - h * e, u)) / (2 * h) for e in np.eye(len(x))])
    B = np.column_stack([(P(x, u + h * e) - P(x, u - h * e)) / (2 * h) for e in np.eye(len(u))])
    return A, B


def test_registered_by_name_and_by_path(model):
    assert get_model("biped_walk").metadata == model.metadata
    assert get_model(TEMPLATE).state_names == ("y", "xdot", "ydot")
    assert model.input_names == ("touchdown_angle",)
    assert model.gait.section.kind == "vertical" and model.gait.section.event == "right_vertical"
    assert model.gait.relabel == (1, 0) and model.gait.cycle
    assert not model.has_neutral_angle and not model.has_symmetric_scheme


@pytest.mark.parametrize("case, label, sequence", [
    (WALK, "walking", ("right_touchdown", "left_liftoff", "right_vertical")),
    (RUN, "running", ("left_liftoff", "right_touchdown", "right_vertical")),
])
def test_stride_jacobians_against_differences_and_the_other_integrator(maps, case, label, sequence):
    x, u = case
    s = {k: P.evaluate(x, u) for k, P in maps.items()}
    for k, st in s.items():
        assert st.sequence == sequence and st.label == label, k
        assert st.A.shape == (3, 3) and st.B.shape == (3, 1)
        assert abs(st.energy_drift) < 1e-10, k
        assert st.event_counts == {"left_touchdown": 0, "left_liftoff": 1, "right_touchdown": 1,
                                   "right_liftoff": 0}
        A, B = _fd(maps[k], x, u)
        assert np.abs(st.A - A).max() < 2e-6 * max(1, np.abs(A).max()), k
        assert np.abs(st.B - B).max() < 2e-6 * max(1, np.abs(B).max()), k
    c, e = s["compiled"], s["erk"]
    assert np.abs(c.next - e.next).max() < 1e-10
    assert np.abs(c.A - e.A).max() < 1e-7 and np.abs(c.B - e.B).max() < 1e-7
    assert c.stride_time == pytest.approx(e.stride_time, abs=1e-10)


def test_energy_at_the_section_includes_the_stance_spring(model, maps):
    x = np.array(WALK[0])
    p = model.default_params()
    E = 0.5 * p.m * (x[1] ** 2 + x[2] ** 2) + p.m * p.g * x[0] + 0.5 * p.k * (p.l0 - x[0]) ** 2
    assert maps["compiled"].energy(x) == pytest.approx(E, rel=1e-14)
    g = energy_gradient(model, p, x)
    h = 1e-6
    fd = [(maps["compiled"].energy(x + h * e) - maps["compiled"].energy(x - h * e)) / (2 * h) for e in np.eye(3)]
    assert np.allclose(g, fd, rtol=1e-7)
    s = maps["compiled"].evaluate(*WALK)
    assert s.energy_start == pytest.approx(E, rel=1e-14)
    assert maps["compiled"].energy(s.next) == pytest.approx(E, rel=1e-10)   # the next section state


def test_section_is_the_right_legs_vertical_orientation_then_the_swap(maps):
    """The stride ends with the right leg alone in stance, its toe under the hip (x = x_toe); the
    next state is read as the left leg's (the swap), so the next stride starts from it."""
    P = maps["erk"]
    tr = P.trajectory(*WALK, n=400)
    s = tr.stride
    assert list(tr.contact[0]) == [True, False] and list(tr.contact[-1]) == [False, True]
    assert tr.q[-1, 0] == pytest.approx(tr.toe[-1, 1], abs=1e-9)      # x_end = x_toe of the right leg
    assert tr.q[0, 0] == pytest.approx(tr.toe[0, 0], abs=1e-12)       # started over the left toe
    assert s.x_advance == pytest.approx(tr.toe[-1, 1], abs=1e-9)      # the step length
    assert s.event_times["right_vertical"] == pytest.approx(s.stride_time)
    # relabelled: the next stride starts from the state at the right leg's vertical as the left leg's
    s2 = P.evaluate(s.next, WALK[1])
    assert s2.sequence == s.sequence


def test_walking_fixed_point_with_its_energy_eigenvalue(model):
    res = {}
    for compiled in (True, False):
        P = ReturnMap(model, model.params_type(k=STABLE["k"]), compiled=compiled)
        fp = fixed_touchdown(P, [STABLE["gamma"]], STABLE["guess"], pin=("energy", STABLE["E"]))
        assert fp.residual < 1e-11 and fp.stride.label == "walking"
        assert fp.energy == pytest.approx(STABLE["E"], rel=1e-12)
        assert abs(fp.state[2]) < 1e-10                       # symmetric: ydot = 0 at midstance
        assert fp.liftoff[0] == pytest.approx(-STABLE["gamma"], abs=1e-10)   # lift-off mirrors touchdown
        ev = fp.stability.eigenvalues
        k1 = np.argmin(np.abs(ev - 1))
        assert abs(ev[k1] - 1) < 1e-8                         # conservation of energy
        assert fp.stability.verdict == "stable" and fp.stability.spectral_radius < 0.95
        res[compiled] = fp
    a, b = res[True], res[False]
    assert np.abs(a.state - b.state).max() < 1e-10
    assert np.sort_complex(a.stability.eigenvalues) == pytest.approx(np.sort_complex(b.stability.eigenvalues),
                                                                      abs=1e-7)


def test_a_fall_is_a_clear_error_naming_the_repeated_event(maps):
    with pytest.raises(GroundContactError, match=r"left_liftoff \(2 times, last\)"):
        maps["compiled"].evaluate([0.92, 1.116, 0.0], WALK[1])


def test_bad_inputs(maps):
    P = maps["compiled"]
    with pytest.raises(ValueError, match="needs 1 number"):
        P.evaluate(WALK[0], [20 * DEG, 20 * DEG])
    with pytest.raises(ValueError, match=r"section state x needs 3 numbers"):
        P.evaluate([0.97, 1.1], WALK[1])
    with pytest.raises(ValueError, match="not compressed"):
        P.evaluate([1.01, 1.1, 0.0], WALK[1])
    with pytest.raises(ValueError, match="touchdown_angle must be a finite angle"):
        P.evaluate(WALK[0], [95 * DEG])


def _run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_cli_map_and_solve_by_name_and_path_in_the_same_json_keys(capsys):
    code, out, err = _run(capsys, "map", "biped_walk", "--state", "0.97,1.116,0", "--touchdown-deg", "21", "--json")
    assert code == 0, err
    d = json.loads(out)
    code, out_slip, _ = _run(capsys, "map", "slip", "--state", "1,7", "--touchdown-deg", "26", "--json")
    assert set(d) == set(json.loads(out_slip))
    assert d["sequence"] == ["right_touchdown", "left_liftoff", "right_vertical"] and d["sequence_label"] == "walking"
    assert np.shape(d["A"]) == (3, 3) and np.shape(d["B"]) == (3, 1)
    code, out2, _ = _run(capsys, "map", str(TEMPLATE), "--state", "0.97,1.116,0", "--touchdown-deg", "21", "--json")
    assert code == 0 and json.loads(out2)["next"] == d["next"]
    code, out, err = _run(capsys, "solve", "biped_walk", "--touchdown-deg", "20", "--guess", "0.976,1.11,0",
                          "--pin", "energy=820", "--param", "k=15000", "--json")
    assert code == 0, err
    s = json.loads(out)
    code, out_slip, _ = _run(capsys, "solve", "slip", "--apex-height", "1", "--speed", "7", "--touchdown-deg", "26",
                             "--json")
    assert set(s) == set(json.loads(out_slip))
    assert s["verdict"] == "stable" and s["touchdown"] == {"touchdown_angle": pytest.approx(20 * DEG)}
    assert min(abs(complex(*z) - 1) for z in s["eigenvalues"]) < 1e-8
    code, out, _ = _run(capsys, "solve", "biped_walk", "--touchdown-deg", "20", "--apex-height", "0.976",
                        "--speed", "1.11", "--param", "k=15000")
    assert code == 0 and "stable" in out


def test_cli_errors_are_one_line(capsys):
    code, _, err = _run(capsys, "map", "biped_walk", "--state", "0.97,1.116,0", "--touchdown-deg", "21", "20")
    assert code == 2 and "--touchdown-deg takes 1 angle(s), got 2" in err and len(err.strip().splitlines()) == 1
    code, _, err = _run(capsys, "solve", "biped_walk", "--touchdown-deg", "21", "20", "--guess", "0.97,1.1,0")
    assert code == 2 and "--touchdown-deg takes 1 angle(s), got 2" in err
    code, _, err = _run(capsys, "solve", "biped_walk", "--neutral", "--apex-height", "1", "--speed", "1")
    assert code == 2 and "--neutral needs a one-legged model" in err


def test_generated_module_is_current_and_byte_identical(tmp_path):
    """`stridemap derive examples/templates/biped_walk.py --out examples/generated` (make derive)
    reproduces the committed files byte for byte."""
    from stridemap.derive import build, load_template
    build(load_template(TEMPLATE), tmp_path, log=lambda *a: None)
    assert (tmp_path / "biped_walk.py").read_bytes() == GENERATED.read_bytes()
    assert ((tmp_path / "equations" / "biped_walk.json").read_bytes()
            == (GENERATED.parent / "equations" / "biped_walk.json").read_bytes())
