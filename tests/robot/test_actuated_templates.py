"""The bounding controller drives any template whose legs declare a hip torque: Scout II, and a
monopod and a damped SLIP with a hip torque (registered, or written here from the examples).
On each, over strides with different event and regime sequences: the power balance
E_end − E_start = W_hip − W_damp to 1e-9 relative, and A and B against central differences."""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from stridemap import ReturnMap, get_model
from stridemap.robot import BoundingController, ControlledMap, RobotStride

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import actuated_templates as at  # noqa: E402

DEG = np.pi / 180


@pytest.fixture(scope="module")
def models(tmp_path_factory):
    return at.actuated_models(tmp_path_factory.mktemp("templates"))


def cases(m):
    """(start apex, controller inputs) of strides of ``m`` with different event and regime sequences."""
    if m.name == "scout2":
        return [((0.33, 0.0, 1.0, 1.5), np.r_[24 * DEG, 10 * DEG, 15.0, 15.0, 0.0, 0.0]),
                ((0.3501, 0.02557, 1.4, -0.2003), np.r_[25.065 * DEG, 23.728 * DEG, 27.0, 29.3, -5 * DEG, -5 * DEG])]
    x, td, _ = at.point(m)
    n = m.nlegs
    return [(x, np.r_[td, [T] * n, td - dsw * DEG]) for T, dsw in ((0.0, 15), (10.0, 5), (20.0, 30), (40.0, 15))]


def robot(m, reference="body"):
    _, _, b = at.point(m)
    return ControlledMap(m.default_params().replace(**{n: b for n in m.damping}), model=m, sweep_reference=reference,
                         compiled=False)


def same_flows(a, b) -> bool:
    return a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)


def test_three_templates_run_actuated(models):
    assert len(models) >= 3


def test_power_balance_on_every_event_sequence(models):
    for m in models:
        R = robot(m)
        seen = set()
        for x, u in cases(m):
            s = R.evaluate(x, u, jacobian=False)
            assert isinstance(s, RobotStride) and s.damping == at.point(m)[2]
            balance = s.energy_end - s.energy_start - (s.hip_work - s.damper_loss)
            assert abs(balance) < 1e-9 * abs(s.energy_start), (m.name, u, balance)
            assert s.battery_energy >= 0 or s.limited_time.any()
            seen.add((s.sequence, tuple(s.sweep_time > 0), tuple(s.limited_time > 0)))
        assert len(seen) >= 2, (m.name, seen)


def test_exact_jacobians_against_central_differences(models):
    h = 1e-6
    for m in models:
        R = robot(m)
        x, u = cases(m)[1]
        x = np.asarray(x, float)
        s = R.evaluate(x, u)
        A = np.stack([(R(x + h * e, u) - R(x - h * e, u)) / (2 * h) for e in np.eye(x.size)], axis=1)
        B = np.stack([(R(x, u + h * e) - R(x, u - h * e)) / (2 * h) for e in np.eye(u.size)], axis=1)
        assert s.B.shape == (x.size, 3 * m.nlegs)
        assert np.abs(A - s.A).max() < 1e-5 * max(1.0, np.abs(s.A).max()), m.name
        assert np.abs(B - s.B).max() < 1e-5 * max(1.0, np.abs(s.B).max()), m.name


def test_the_controlled_map_is_the_return_map_with_the_controller_as_actuation(models):
    for m in models:
        R = robot(m)
        x, u = cases(m)[1]
        plain = ReturnMap(m, R.params, actuation=R.actuation, compiled=False)
        a, b = R.evaluate(x, u), plain.evaluate(x, u)
        assert plain.input_names == R.input_names == R.actuation.input_names
        assert np.array_equal(a.next, b.next) and np.array_equal(a.B, b.B) and same_flows(a.flows, b.flows)


def test_without_pitch_both_sweep_references_are_one_map(models):
    for m in models:
        if m.pitch_index is not None:
            continue
        x, u = cases(m)[2]
        a, b = robot(m, "body").evaluate(x, u), robot(m, "ground").evaluate(x, u)
        assert np.array_equal(a.next, b.next) and np.array_equal(a.B, b.B)


def test_a_template_without_hip_torque_is_refused_by_name():
    with pytest.raises(ValueError, match="^model 'slip': leg 'leg' declares no hip torque; the bounding controller "
                                         "needs one per leg$"):
        ControlledMap(model="slip")
    c = BoundingController(touchdown=(0.3,), torque=(1.0,), sweep_limit=(0.1,), legs=("leg",))
    with pytest.raises(ValueError, match="the bounding controller drives 1 leg"):
        ReturnMap("scout2", actuation=c)
    assert get_model("slip").generated.INPUTS == ()


@pytest.mark.slow
def test_compiled_and_interpreted_agree_on_every_template(models):
    """The compiled DOP853 driver runs every actuated template: next apex, A, B and the flows agree
    with the interpreted erk map to 1e-9 (relative to max(1, |entry|))."""
    from stridemap.core.compiled import compiler_available
    if not compiler_available():
        pytest.skip("no C compiler")
    for m in models:
        if m.name == "scout2":   # (tests/robot/test_robot_compiled.py)
            continue
        R = robot(m)
        C = ControlledMap(R.params, model=m, compiled=True)
        assert C.compiled and ReturnMap.integrator.fget(C) == "dop853"
        for x, u in cases(m):
            a, b = R.evaluate(x, u), C.evaluate(x, u)
            assert a.sequence == b.sequence
            for f in ("next", "A", "B"):
                assert np.abs(getattr(a, f) - getattr(b, f)).max() < 1e-9 * max(1.0, np.abs(getattr(a, f)).max()), (m.name, f)
            for k in a.flows:
                assert np.allclose(a.flows[k], b.flows[k], rtol=1e-9, atol=1e-12), (m.name, k)
            balance = b.energy_end - b.energy_start - (b.hip_work - b.damper_loss)
            assert abs(balance) < 1e-9 * abs(b.energy_start)


def test_a_controlled_map_is_shared_by_threads_bit_for_bit():
    """Each thread evaluates through its own buffers (no lock): the same strides as one thread."""
    from concurrent.futures import ThreadPoolExecutor
    m = get_model("scout2")
    R = robot(m)
    x, u = cases(m)[0]
    us = [u + np.r_[0, 0, dT, dT, 0, 0] for dT in (0.0, -0.5, -1.0, 0.5)]
    one = [R.evaluate(x, v) for v in us]
    with ThreadPoolExecutor(4) as pool:
        many = list(pool.map(lambda v: R.evaluate(x, v), us))
    for a, b in zip(one, many):
        assert np.array_equal(a.next, b.next) and np.array_equal(a.B, b.B) and same_flows(a.flows, b.flows)
