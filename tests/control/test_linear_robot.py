"""stridemap.control on the controlled robot (ControlledMap): energy control with the hip torques.

Independent checks: the LQR gain against python-control's ``dlqr``; the closed-loop eigenvalues
against central differences of x ↦ P(x, u* − K(x − x*)) on the ControlledMap; the closed loop
iterated on the ControlledMap from a −5 % speed perturbation (an energy change), which the fixed
controller does not survive at the unstable cycle B.
"""
import control as ct
import numpy as np
import pytest

from stridemap.control import (InputLimits, LinearController, PassiveController, RobotInputLimits, controllability,
                               lqr, map_input_names, place, simulate)
from stridemap.robot.limitcycle import limit_cycle
from stridemap.core.params import Scout2Params
from stridemap.robot.controlled import ControlledMap

from conftest import DEG

#: Cycle B of docs/robot.md (damping homotopy from the 1 m/s passive bound, b = 90 N s/m):
#: rho = 3.366, 0.917 m/s; polished by Newton in the fixture.
CYCLE_B_STATE = [0.3354886010950449, 0.03967272429343186, 1.0, 0.43377130123656815]
CYCLE_B_INPUTS = [0.48119067988697267, 0.28841954737586634, 17.254963148528468, 12.094257113259676,
                  -5 * DEG, -5 * DEG]
TD_TORQUE = ("back_touchdown_angle", "front_touchdown_angle", "back_torque", "front_torque")
Q4 = np.diag(1 / np.array([0.01, 0.02, 0.05, 0.2]) ** 2)       # 1 cm, 0.02 rad, 5 cm/s, 0.2 rad/s
R4 = np.diag([1 / (5 * DEG) ** 2] * 2 + [1 / 5.0 ** 2] * 2)    # 5 deg per angle, 5 N m per torque


@pytest.fixture(scope="module")
def robot():
    return ControlledMap(Scout2Params(b=90.0))


@pytest.fixture(scope="module")
def cycle_b(robot):
    c = limit_cycle(robot, CYCLE_B_INPUTS, CYCLE_B_STATE)
    assert c.stability.spectral_radius > 3 and abs(c.speed - 0.9168) < 1e-3
    return c


@pytest.fixture(scope="module")
def lqr_b(robot, cycle_b):
    return lqr(robot, cycle_b.state, cycle_b.inputs, Q=Q4, R=R4, inputs=TD_TORQUE)


def test_protocol_input_names(robot):
    assert map_input_names(robot) == robot.input_names and len(robot.input_names) == 6
    assert robot.nx == 4


def test_lqr_gain_matches_python_control(lqr_b, cycle_b):
    K, S, E = ct.dlqr(lqr_b.A_design, lqr_b.B_design, lqr_b.Q, lqr_b.R)
    np.testing.assert_allclose(lqr_b.gain_reduced, K, rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(lqr_b.riccati, S, rtol=1e-8, atol=1e-8)
    np.testing.assert_allclose(np.sort_complex(lqr_b.closed_loop_eigenvalues), np.sort_complex(E), atol=1e-9)
    # the full 4-state design: no energy level, the sweep limits held (zero rows), all 4 eigenvalues count
    assert not lqr_b.energy_level and lqr_b.coordinates == ("y", "theta", "xdot", "thetadot")
    assert lqr_b.inputs == TD_TORQUE and lqr_b.gain.shape == (6, 4)
    np.testing.assert_array_equal(lqr_b.gain[4:], 0)
    np.testing.assert_allclose(lqr_b.A_design, cycle_b.stride.A, atol=0)
    np.testing.assert_allclose(lqr_b.B_design, cycle_b.stride.B[:, :4], atol=0)
    assert lqr_b.closed_loop_eigenvalues.size == 4 and lqr_b.spectral_radius < 0.2


def test_closed_loop_eigenvalues_match_finite_differences(robot, lqr_b):
    x, h = lqr_b.state_ref, 1e-6
    J = np.zeros((4, 4))
    for i in range(4):
        e = h * np.eye(4)[i]
        J[:, i] = (robot(x + e, lqr_b.linear_input(x + e)) - robot(x - e, lqr_b.linear_input(x - e))) / (2 * h)
    fd = np.linalg.eigvals(J)
    np.testing.assert_allclose(np.sort_complex(fd), np.sort_complex(lqr_b.closed_loop_eigenvalues), atol=2e-6)


def test_energy_perturbation_restored_by_torque_lqr(robot, cycle_b, lqr_b):
    x0 = cycle_b.state * np.array([1, 1, 0.95, 1])            # -5 % apex speed: 4.8 J less kinetic energy
    run = simulate(robot, lqr_b, x0, 20, tol=1e-8, stop_when_converged=True)
    assert run.failure is None and run.converged_at is not None and run.converged_at <= 15
    assert run.inputs.shape == (run.strides, 6)
    torque = run.inputs[:, 2:4]
    assert (torque >= 0).all() and (torque <= robot.drive.max_hip_torque).all()
    E = robot.template_map.energy
    assert E(cycle_b.state) - E(x0) > 0.9 and abs(E(run.states[-1]) - E(cycle_b.state)) < 1e-5   # energy restored
    passive = simulate(robot, PassiveController(cycle_b.inputs), x0, 20, target=cycle_b.state, tol=1e-8)
    assert passive.converged_at is None and passive.failure is not None   # the fixed controller falls


def test_place_with_torques_only(robot, cycle_b):
    c = place(robot, cycle_b.state, cycle_b.inputs, [0.4, 0.3, 0.2, 0.1], inputs=("back_torque", "front_torque"))
    np.testing.assert_allclose(np.sort(c.closed_loop_eigenvalues.real), [0.1, 0.2, 0.3, 0.4], atol=1e-6)
    np.testing.assert_array_equal(c.gain[[0, 1, 4, 5]], 0)


def test_controllability_template_vs_robot(scout2, fig310, cycle_b):
    # the passive template: the energy is uncontrollable by the touchdown angles (Eq. 4.11)
    s = scout2.evaluate(fig310.state, fig310.touchdown)
    sx = np.array([0.01, 0.02, 0.05, 0.2])
    tmpl = controllability(s.A, s.B, state_scale=sx, input_scale=[5 * DEG] * 2)
    assert tmpl.rank == 3 and not tmpl.controllable
    assert np.min(np.abs(tmpl.eigenvalues - 1)) < 1e-8 and tmpl.pbh[np.argmin(np.abs(tmpl.eigenvalues - 1))] < 1e-8
    # the robot: controllable with the torques, and (through damper and drive) with the touchdown angles too
    A, B = cycle_b.stride.A, cycle_b.stride.B
    both = controllability(A, B[:, :4], state_scale=sx, input_scale=[5 * DEG] * 2 + [5.0] * 2)
    torques = controllability(A, B[:, 2:4], state_scale=sx, input_scale=[5.0] * 2)
    assert both.controllable and torques.controllable
    assert (both.pbh > 1e-3).all()


def test_robot_input_limits_clip_torque_to_the_drive(robot, cycle_b):
    lim = RobotInputLimits()
    u = np.array(cycle_b.inputs, float)
    u[2], u[3] = -3.0, 1e3
    v = lim.admissible(robot, cycle_b.state, u)
    assert v[2] == 0.0 and v[3] == robot.drive.max_hip_torque
    robot.controller(v)                                           # the controller validation accepts it
    u2 = np.array(cycle_b.inputs, float)
    u2[4] = u2[0] + 0.1                                           # sweep limit ahead of touchdown: moved behind
    w = lim.admissible(robot, cycle_b.state, u2)
    assert w[4] < w[0]
    assert RobotInputLimits(torque_max=20.0).torque_bound(robot) == 20.0


def test_bad_inputs(robot, cycle_b):
    with pytest.raises(ValueError, match="give R"):
        lqr(robot, cycle_b.state, cycle_b.inputs, Q=Q4, inputs=TD_TORQUE)
    with pytest.raises(ValueError, match="not an input of the map"):
        lqr(robot, cycle_b.state, cycle_b.inputs, Q=Q4, R=R4, inputs=("back_torque", "hip"))
    with pytest.raises(ValueError, match="no terrain input"):
        simulate(robot, PassiveController(cycle_b.inputs), cycle_b.state, 1, ground=[0.0] * 1)
    with pytest.raises(ValueError, match="torque_max"):
        RobotInputLimits(torque_max=-1.0)
    with pytest.raises(ValueError, match="limits must be"):
        LinearController(model="scout2", state_ref=np.zeros(4), input_ref=np.zeros(2), gain=np.zeros((2, 4)),
                         design="lqr", coordinates=(), energy_level=False, gain_reduced=np.zeros((2, 4)),
                         coordinate_map=np.eye(4), basis=np.eye(4), A_design=np.eye(4), B_design=np.zeros((4, 2)),
                         open_loop_eigenvalues=np.ones(4), closed_loop_eigenvalues=np.ones(4), limits="none")
    assert isinstance(InputLimits(), InputLimits)


@pytest.mark.slow
def test_unstable_cycle_b_converges_from_5_percent_in_each_state_but_y_down(robot, cycle_b, lqr_b):
    x = cycle_b.state
    for i in range(4):
        for sg in (-1, 1):
            d = np.zeros(4)
            d[i] = sg * (0.05 if i == 1 else 0.05 * abs(x[i]))
            run = simulate(robot, lqr_b, x + d, 30, tol=1e-8, stop_when_converged=True)
            if (i, sg) == (0, -1):
                # 1.7 cm lower: the first stride's back leg re-touches before the apex (docs/control.md)
                assert run.failure == "ExtraTouchdownError" and run.failure_stride == 0
                continue
            assert run.failure is None and run.converged_at is not None, (i, sg, run.failure, run.message)
