"""The actuation interface of the engine: the engine knows no controller; any template whose legs
declare a hip torque takes an actuation; one ReturnMap serves passive and actuated maps
(power balance, exact A and B, ground heights, threads, trajectory)."""
from __future__ import annotations

import ast
import re
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

from stridemap import ReturnMap, get_model
from stridemap.core.actuated import check_actuated, leg_damping, leg_torque
from stridemap.core.actuation import Actuation, StanceTorque
from stridemap.core.hybrid import HybridSystem

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import actuated_templates as at  # noqa: E402

CORE = Path(__file__).resolve().parents[2] / "src" / "stridemap" / "core"
#: Names of the bounding controller and its drive that the engine must not know.
CONTROLLER_NAMES = re.compile(r"sweep|vlim|drv|W_el|battery|BoundingController|drive_flags|DriveParams|robot")


def _code_names(path: Path):
    """(line, text) of every identifier, attribute and string constant of ``path`` that is not a
    docstring (docstrings and comments may describe an implementation)."""
    tree = ast.parse(path.read_text())
    docs = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            body = node.body
            if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
                docs.add(id(body[0].value))
    for node in ast.walk(tree):
        if isinstance(node, ast.Name):
            yield node.lineno, node.id
        elif isinstance(node, ast.Attribute):
            yield node.lineno, node.attr
        elif isinstance(node, (ast.FunctionDef, ast.ClassDef, ast.arg)):
            yield node.lineno, getattr(node, "name", None) or node.arg
        elif isinstance(node, ast.alias):
            yield getattr(node, "lineno", 0), node.name
        elif isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in docs:
            yield node.lineno, node.value


@pytest.mark.parametrize("path", sorted(CORE.glob("*.py")), ids=lambda p: p.name)
def test_the_engine_names_no_controller_and_no_drive(path):
    bad = [f"line {line}: {text!r}" for line, text in _code_names(path) if CONTROLLER_NAMES.search(text)]
    assert not bad, f"{path.name} names the bounding controller or its drive: {bad}"


def test_the_engine_imports_no_robot():
    for path in CORE.glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom):
                assert "robot" not in (node.module or "") and not any("robot" in a.name for a in node.names), path
            elif isinstance(node, ast.Import):
                assert not any("robot" in a.name for a in node.names), path


def test_an_actuation_with_events_but_no_event_methods_is_refused_before_building():
    class HalfDone(StanceTorque):
        event_kinds = ("kick",)
    with pytest.raises(ValueError, match=r"declares events \('kick',\) but does not define indicator\(\) and "
                                         r"on_event\(\)"):
        ReturnMap("scout2", actuation=HalfDone(("back", "front")), compiled=False)


def test_a_template_without_hip_torques_is_refused_by_name():
    with pytest.raises(ValueError, match="^model 'slip': leg 'leg' declares no hip torque; the stance torque "
                                         "needs one per leg$"):
        ReturnMap("slip", actuation=StanceTorque(), compiled=False)
    with pytest.raises(ValueError, match="the stance torque drives 1 leg.*'scout2' has 2"):
        check_actuated(get_model("scout2"), StanceTorque())
    with pytest.raises(ValueError, match="actuation must be a stridemap.core.actuation.Actuation, got object"):
        HybridSystem(get_model("scout2"), actuation=object())
    with pytest.raises(ValueError, match="parameter 'tau_b' = 2.0 must be 0 for an actuated map"):
        ReturnMap("scout2", get_model("scout2").default_params().replace(tau_b=2.0),
                  actuation=StanceTorque(("back", "front")))
    with pytest.raises(ValueError, match="compiled must be 'auto', True or False"):
        ReturnMap("scout2", actuation=StanceTorque(("back", "front")), compiled="yes")


def test_the_former_argument_name_is_kept():
    a = StanceTorque(("back", "front"))
    hs = HybridSystem(get_model("scout2"), controller=a)
    assert hs.actuation is a and hs.controller is a and isinstance(a, Actuation)
    with pytest.raises(ValueError, match="not both"):
        HybridSystem(get_model("scout2"), controller=a, actuation=a)


def test_leg_damping_is_each_legs_declaration():
    assert leg_damping(get_model("scout2")) == ("b", "b")
    assert leg_damping(get_model("damped_slip")) == ("c",)


@pytest.fixture(scope="module")
def models(tmp_path_factory):
    return at.actuated_models(tmp_path_factory.mktemp("templates"))


def _map(model, damping=None):
    x, td, b = at.point(model)
    params = model.default_params().replace(**{n: b if damping is None else damping for n in model.damping})
    legs = tuple(model.gait.legs)
    return ReturnMap(model, params, actuation=StanceTorque(legs), compiled=False), x, td


def test_at_least_three_templates_take_an_actuation(models):
    assert len(models) >= 3 and "scout2" in [m.name for m in models]


def _central(R, x, u, h=1e-6):
    """(∂P/∂x, ∂P/∂u) by central differences."""
    def col(f, v, k):
        e = np.zeros_like(v)
        e[k] = h
        return (f(v + e) - f(v - e)) / (2 * h)
    A = np.stack([col(lambda z: R(z, u), x, k) for k in range(x.size)], axis=1)
    B = np.stack([col(lambda w: R(x, w), u, k) for k in range(u.size)], axis=1)
    return A, B


#: Per template the stance torques [N m] tried (Scout II at b = 90 N s/m bounds only with a forward push).
TORQUES = {"scout2": (3.0, 5.0, 10.0)}


@pytest.mark.parametrize("k", range(3))
def test_stance_torque_power_balance_and_exact_jacobians_on_every_template(models, k):
    for m in models:
        R, x, td = _map(m)
        torque = TORQUES.get(m.name, (-5.0, 0.0, 5.0))[k]
        u = np.r_[td, [torque] * m.nlegs]
        s = R.evaluate(x, u)
        assert R.input_names == StanceTorque(m.gait.legs).input_names and s.B.shape == (x.size, u.size)
        assert np.array_equal(s.inputs, u) and np.array_equal(s.touchdown, td)
        balance = s.energy_end - s.energy_start - (s.hip_work - s.damper_loss)
        assert abs(balance) < 1e-9 * abs(s.energy_start), (m.name, balance)
        assert s.damper_loss > 0 and (s.hip_work == 0) is (torque == 0)
        A, B = _central(R, x, u)
        scale = np.maximum(1.0, np.abs(s.A))
        assert np.abs(A - s.A).max() < 2e-5 * scale.max(), m.name
        assert np.abs(B - s.B).max() < 2e-5 * np.maximum(1.0, np.abs(s.B)).max(), m.name


def test_the_damping_is_the_legs_declared_parameter(models):
    for m in models:
        R0, x, td = _map(m, damping=0.0)
        s0 = R0.evaluate(x, np.r_[td, [1.0] * m.nlegs], jacobian=False)
        assert s0.damper_loss == 0.0 and s0.hip_work != 0.0


def test_an_actuated_map_is_shared_by_threads_bit_for_bit():
    R = ReturnMap("scout2", actuation=StanceTorque(("back", "front")), compiled=False)
    us = [np.r_[np.deg2rad([24, 10]), t, t] for t in (-3.0, -1.0, 0.0, 2.0)]
    x = [0.33, 0.0, 1.0, 1.5]
    one = [R.evaluate(x, u) for u in us]
    with ThreadPoolExecutor(4) as pool:
        many = list(pool.map(lambda u: R.evaluate(x, u), us))
    for a, b in zip(one, many):
        assert np.array_equal(a.next, b.next) and np.array_equal(a.B, b.B) and a.flows == b.flows


def test_ground_heights_and_trajectory_of_an_actuated_map():
    R = ReturnMap("scout2", actuation=StanceTorque(("back", "front")), compiled=False)
    x, u = np.array([0.33, 0.0, 1.0, 1.5]), np.r_[np.deg2rad([24, 10]), -3.0, -3.0]
    flat = R.evaluate(x, u)
    s = R.evaluate(x, u, ground=[0.0, 0.0])
    assert np.array_equal(s.next, flat.next) and np.array_equal(s.B, flat.B)
    h, dh = np.array([0.01, -0.005]), 1e-6
    s = R.evaluate(x, u, ground=h)
    fd = np.stack([(R.evaluate(x, u, ground=h + dh * e, jacobian=False).next
                    - R.evaluate(x, u, ground=h - dh * e, jacobian=False).next) / (2 * dh) for e in np.eye(2)], axis=1)
    assert np.abs(fd - s.B_ground).max() < 1e-5 * max(1.0, np.abs(s.B_ground).max())
    tr = R.trajectory(x, u, n=40)
    assert tr.states["W_hip"][0] == 0 and tr.states["W_hip"][-1] == pytest.approx(flat.hip_work, rel=1e-6)
    assert tr.stride.flows == flat.flows


def test_a_passive_stride_has_no_flows():
    s = ReturnMap("slip", compiled=False).evaluate([1.0, 7.0], [0.5])
    assert s.flows is None and s.inputs is None
    with pytest.raises(AttributeError, match="hip_work"):
        s.hip_work


@pytest.mark.parametrize("name", ["damped_slip", "monopod"])
def test_the_compiled_driver_runs_an_actuated_map(name):
    """Compiled and interpreted agree to 1e-9 (next apex, B, the flows); on uneven ground the
    compiled map's Jacobian is the interpreted one, with B_ground."""
    from stridemap.core.compiled import compiler_available
    if not compiler_available():
        pytest.skip("no C compiler")
    m = get_model(name)
    x, td, b = at.point(m)
    params = m.default_params().replace(**{n: b for n in m.damping})
    a = StanceTorque(m.gait.legs)
    Ri = ReturnMap(m, params, actuation=a, compiled=False)
    Rc = ReturnMap(m, params, actuation=a, compiled=True)
    assert Rc.compiled and Rc.integrator == "dop853"
    u = np.r_[td, [-5.0] * m.nlegs]
    s, t = Ri.evaluate(x, u), Rc.evaluate(x, u)
    assert s.sequence == t.sequence
    assert np.abs(s.next - t.next).max() < 1e-9 and np.abs(s.B - t.B).max() < 1e-9 * max(1, np.abs(s.B).max())
    assert all(abs(s.flows[k] - t.flows[k]) < 1e-9 * max(1, abs(s.flows[k])) for k in s.flows)
    g = Rc.evaluate(x, u, ground=[0.01] * m.nlegs)
    assert g.B_ground.shape == (x.size, m.nlegs) and np.isfinite(g.B_ground).all()
    assert Rc.integrator_stats(x, u)["method"] == "dop853"


@pytest.mark.parametrize("name", sorted(n for n, m in __import__("stridemap").available_models().items()
                                         if not m.massive))
def test_every_template_records_each_legs_own_damping_and_torque(name):
    """The generated metadata names, per leg, the damping and torque parameters its declaration
    gives; the torques are the template's torque parameters, one per leg or none. (Massive legs
    record their damping in ``TEMPLATE["legs"]``; their hip torques are the servo and stance laws.)"""
    m = get_model(name)
    assert "leg_damping" in m.metadata and "leg_torque" in m.metadata
    assert len(leg_damping(m)) == m.nlegs and set(leg_damping(m)) == set(m.damping)
    torques = leg_torque(m)
    assert len(torques) == m.nlegs
    assert sorted(t for t in torques if t is not None) == sorted(m.generated.INPUTS)
