"""The controlled robot's map: power balance, exact A and B (controller columns included), two integrators."""
import numpy as np
import pytest

from stridemap import ReturnMap
from stridemap.robot.controller import BoundingController
from stridemap.robot.drive import DriveParams
from stridemap import get_model
from stridemap.core.params import Scout2Params

#: the virtual-leg damper of Scout II [N s/m], declared by its template (two physical legs of Table 2.3)
SCOUT2_VIRTUAL_DAMPING = get_model("scout2").constants["virtual_damping"].value
from stridemap.robot.controlled import ControlledMap

ROBOT = Scout2Params(b=SCOUT2_VIRTUAL_DAMPING)

# (start apex, sweep torque [N m], touchdown [deg], sweep limit [deg]) -> the event sequence it realises
CASES = {
    "back_first_back_last": ([0.33, 0, 1.0, 0.0], 3.0, (18, 18), (0, 0)),
    "front_first": ([0.33, 0, 1.0, 0.0], 8.0, (24, 18), (-10, -10)),
    "double_stance": ([0.33, 0, 1.0, 1.5], 15.0, (24, 10), (0, 0)),
    "front_first_back_last": ([0.4, 0, 1.0, 0.0], 3.0, (24, 10), (0, 0)),
    "mid_flight": ([0.4, 0, 2.0, 3.0], 3.0, (24, 18), (0, 0)),
    # voltage-limited sweeps, with a current-mode -> voltage-limited switch of the front leg
    "double_stance_saturated": ([0.36, 0, 2.0, 0.0], 25.0, (18, 24), (0, 0)),
}


def controller(T, td, sw, drive=None):
    return BoundingController(touchdown=np.deg2rad(td), torque=[T, T], sweep_limit=np.deg2rad(sw),
                              **({} if drive is None else {"drive": drive}))


@pytest.fixture(scope="module")
def robot_map():
    return ControlledMap(ROBOT, compiled=False)


@pytest.mark.parametrize("name", sorted(CASES))
def test_power_balance_for_every_sequence(robot_map, name):
    x0, T, td, sw = CASES[name]
    s = robot_map.evaluate(x0, controller(T, td, sw), jacobian=False)
    assert s.label == name.replace("_saturated", "")
    assert s.drive == DriveParams() and s.damping == 90.0       # every result names what it used
    # E_end - E_start = int (hip power - damper power) dt
    balance = s.energy_end - s.energy_start - (s.hip_work - s.damper_loss)
    assert abs(balance) <= 1e-9 * s.energy_start, balance
    assert s.damper_loss > 0 and np.all(s.sweep_time > 0)
    if name != "mid_flight":   # there the legs are swept back beyond the no-load speed: regeneration
        assert s.battery_energy > 0
    if name.endswith("saturated"):
        assert s.limited_time[0] == pytest.approx(s.sweep_time[0], rel=1e-9)     # back: limited throughout
        assert 0 < s.limited_time[1] < s.sweep_time[1] - 1e-3                    # front: a regime switch


def _fd(R, x0, u, h=1e-6):
    x0, u = np.asarray(x0, float), np.asarray(u, float)
    cols = []
    for k in range(x0.size + u.size):
        d = np.zeros(x0.size + u.size)
        d[k] = h
        f = lambda s: R.evaluate(x0 + s * d[:x0.size], u + s * d[x0.size:], jacobian=False).next
        cols.append((f(1) - f(-1)) / (2 * h))
    J = np.array(cols).T
    return J[:, :x0.size], J[:, x0.size:]


@pytest.mark.parametrize("name", ["double_stance", "double_stance_saturated", "mid_flight"])
def test_A_and_B_with_controller_columns_match_finite_differences(robot_map, name):
    R = robot_map
    x0, T, td, sw = CASES[name]
    c = controller(T, td, sw)
    s = R.evaluate(x0, c)
    A_fd, B_fd = _fd(R, x0, c.inputs())
    assert s.B.shape == (4, 6)
    assert np.allclose(s.A, A_fd, rtol=1e-5, atol=2e-6)
    assert np.allclose(s.B, B_fd, rtol=1e-5, atol=2e-6)
    # the torque columns are not zero; the sweep-limit columns are where the limit is reached first
    assert np.abs(s.B[:, 2:4]).max() > 1e-4
    if name != "double_stance_saturated":
        assert np.abs(s.B[:, 4:6]).max() > 1e-3


def test_ideal_drive_equals_the_constant_torque_template():
    """An ideal drive (lossless, a battery that never limits) delivers exactly the commanded -T; with
    the sweep limit never reached that is the template with constant stance torques tau = -T."""
    ideal = DriveParams(V_nom=1e5, planetary_efficiency=1.0, sprocket_efficiency=1.0)
    params = Scout2Params(b=10.0)
    R = ControlledMap(params, drive=ideal)
    x0, T = [0.32832495, 0, 1.4110006, 2.5058], 2.0
    c = controller(T, (16, 12), (-80, -80), drive=ideal)
    s = R.evaluate(x0, c)
    P = ReturnMap("scout2", params.replace(tau_b=-T, tau_f=-T), compiled=True)
    ref = P.evaluate(x0, np.deg2rad([16, 12]))
    assert np.allclose(s.next, ref.next, rtol=0, atol=1e-9)          # erk vs DOP853
    assert np.allclose(s.A, ref.A, rtol=1e-8, atol=1e-9)
    assert np.allclose(s.B[:, :2], ref.B, rtol=1e-8, atol=1e-9)
    assert np.all(s.limited_time == 0)


def test_zero_torque_is_the_damped_template():
    params = Scout2Params(b=10.0)
    R = ControlledMap(params)
    x0 = [0.32832495, 0, 1.4110006, 2.5058]
    s = R.evaluate(x0, controller(0.0, (16, 12), (0, 0)))
    ref = ReturnMap("scout2", params, compiled=True).evaluate(x0, np.deg2rad([16, 12]))
    assert np.allclose(s.next, ref.next, rtol=0, atol=1e-9)          # erk vs DOP853
    assert s.hip_work == 0 and s.battery_energy == 0 and np.all(s.sweep_time == 0)
    assert s.energy_end - s.energy_start == pytest.approx(-s.damper_loss, rel=1e-9)


def test_bad_robot_input(robot_map):
    with pytest.raises(ValueError, match="'tau_b' = 1.0 must be 0 for the controlled robot"):
        ControlledMap(Scout2Params(tau_b=1.0), compiled=False)
    with pytest.raises(ValueError, match="drive must be a DriveParams"):
        ControlledMap(ROBOT, drive="maxon", compiled=False)
    R = robot_map
    with pytest.raises(ValueError, match="controller input vector needs 6 values"):
        R.evaluate([0.33, 0, 1.0, 0.0], [0.2, 0.2, 1.0])
    with pytest.raises(ValueError, match=r"'sweep_limit\[0\]' .* ahead of the touchdown angle"):
        R.evaluate([0.33, 0, 1.0, 0.0], [0.2, 0.2, 1.0, 1.0, 0.3, 0.0])
    with pytest.raises(ValueError, match="drive and sweep_reference must be those of the map"):
        R.evaluate([0.33, 0, 1.0, 0.0], controller(3.0, (18, 18), (0, 0), drive=DriveParams(R_in=0.2)))


@pytest.mark.parametrize("name", ["double_stance_saturated", "mid_flight", "front_first"])
def test_drive_flags_along_the_stride_are_the_consistent_regime(robot_map, name):
    """At every sample of the stride the hybrid state's drive flags (voltage-limited, driving) are
    the regime drive.regimes_at finds from the commands and hip speeds alone, and the torque in
    the right-hand side is what drive.drive delivers: the regime events are where they should be."""
    import casadi as ca

    from stridemap.robot.drive import drive, regimes_at
    from stridemap.core.functions import casadi_integrator
    R = robot_map
    x0, T, td, sw = CASES[name]
    c = controller(T, td, sw)
    s = R.evaluate(x0, c, jacobian=False)
    hs = R.hybrid
    nl = 2
    grid = list(np.linspace(0.0, s.stride_time, 801)[1:-1])
    F = casadi_integrator("robot_dense", hs, R.tol, grid)
    p = np.concatenate([c.touchdown, np.zeros(nl), c.torque, c.sweep_limit, c.parameter_values, R._pv])
    Zs = np.asarray(F(x0=hs.initial_vector(x0, R._pv), p=p)["xf"])
    Z, P = ca.SX.sym("z", hs.nz), ca.SX.sym("p", hs.np)
    st = hs.actuated_state(Z, P)
    fld = hs.actuation.field(st)
    f = ca.Function("f", [Z, P], [ca.vertcat(*st.hip_speed, *fld.torques)])
    I = hs.index
    checked = switched = 0
    for z in Zs.T:
        out = np.asarray(f(z, p)).ravel()
        w, tau = out[:nl], out[nl:]
        cmd = [-c.torque[i] * z[I[f"sweep{i}"]] for i in range(nl)]
        ref = regimes_at(c.drive, cmd, list(w))
        delivered = drive(c.drive, cmd, list(w), ref)
        near = any(abs(leg.regime_indicator) < 1e-3 or abs(leg.power_flow_indicator) < 1e-3
                   for leg, r in zip(delivered.legs, ref) if r.polarity)
        if near:
            continue
        for i in range(nl):
            if z[I[f"mode{i}"]] != 1 or z[I[f"sweep{i}"]] == 0:
                continue
            assert bool(z[I[f"vlim{i}"]]) is ref[i].limited and bool(z[I[f"drv{i}"]]) is ref[i].driving
            assert tau[i] == pytest.approx(delivered.legs[i].torque, rel=1e-12, abs=1e-12)
            checked += 1
            switched += ref[i].limited or not ref[i].driving
    assert checked > 50
    assert (switched > 0) is (name != "front_first")   # front_first: current mode and driving throughout


def test_trajectory_energy_follows_the_hip_and_damper_work(robot_map):
    """E(t) of the sampled stride = E(0) + W_hip(t) - W_damp(t) at every sample, and it ends at the next apex."""
    from stridemap.robot.config import build
    cfg = build({})
    tr = robot_map.trajectory(cfg.start, cfg.controller, n=80)
    p = robot_map.params
    q, qd, L, C = tr["q"], tr["qd"], tr["leg_length"], tr["contact"]
    E = 0.5 * p.m * (qd[:, 0] ** 2 + qd[:, 1] ** 2) + 0.5 * p.I * qd[:, 2] ** 2 + p.m * p.g * q[:, 1]
    for i, k in enumerate((p.k_b, p.k_f)):
        E = E + np.where(C[:, i], 0.5 * k * (p.l0 - L[:, i]) ** 2, 0.0)
    assert np.allclose(E - (E[0] + tr["W_hip"] - tr["W_damp"]), 0.0, atol=1e-8 * E[0])
    s = tr["stride"]
    assert tr["W_hip"][-1] == pytest.approx(s.hip_work, rel=1e-9)
    assert np.allclose([q[-1, 1], q[-1, 2]], s.next[:2], atol=1e-9)
    assert tr["sweeping"].any(axis=0).all() and tr["limited"].any(axis=0).all()   # both legs saturate
    with pytest.raises(ValueError, match="trajectory needs 2 <= n"):
        robot_map.trajectory(cfg.start, cfg.controller, n=1)


def test_a_model_named_like_the_builtin_is_used_as_given(tmp_path):
    """A one-legged model called ``scout2`` (the generated monopod renamed) is built as itself,
    not as the built-in scout2 (the robot's Functions were once cached by model name)."""
    from pathlib import Path

    from stridemap import get_model
    src = Path(__file__).resolve().parents[2] / "examples" / "generated" / "monopod.py"
    text = src.read_text().replace("NAME = 'monopod'", "NAME = 'scout2'").replace(
        "TEMPLATE = {'name': 'monopod'", "TEMPLATE = {'name': 'scout2'")
    (tmp_path / "renamed.py").write_text(text)
    variant = get_model(tmp_path / "renamed.py")
    assert variant.name == "scout2" and variant is not get_model("scout2") and variant.nlegs == 1
    assert ControlledMap(model=variant).input_names == ("leg_touchdown_angle", "leg_torque", "leg_sweep_limit")
