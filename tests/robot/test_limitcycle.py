"""Limit cycles of the controlled robot: residual, eigenvalues against finite differences, the two cases."""
import numpy as np
import pytest

from stridemap.errors import NoConvergenceError
from stridemap.robot.limitcycle import attract, damping_homotopy, input_family, limit_cycle
from stridemap import get_model
from stridemap.core.params import Scout2Params

#: the virtual-leg damper of Scout II [N s/m], declared by its template (two physical legs of Table 2.3)
SCOUT2_VIRTUAL_DAMPING = get_model("scout2").constants["virtual_damping"].value
from stridemap.robot.controlled import ControlledMap
from stridemap.robot.config import build

DEG = np.pi / 180


@pytest.fixture(scope="module")
def robot():
    return ControlledMap(Scout2Params(b=SCOUT2_VIRTUAL_DAMPING))


@pytest.fixture(scope="module")
def cycle(robot):
    cfg = build({})
    return limit_cycle(robot, cfg.controller, cfg.start)


def test_limit_cycle_residual_and_case(robot, cycle):
    assert cycle.case == "isolated" and cycle.damping == 90.0
    assert cycle.residual < 1e-10
    s = robot.evaluate(cycle.state, cycle.inputs, jacobian=False)     # an independent evaluation
    assert np.max(np.abs(s.next - cycle.state)) < 1e-10
    # the energy balance of a cycle: the hips put in what the dampers take out
    assert cycle.stride.hip_work == pytest.approx(cycle.stride.damper_loss, rel=1e-8)
    assert cycle.stride.battery_energy > cycle.stride.hip_work > 0
    # every eigenvalue counts (no energy eigenvalue removed): the default cycle is stable
    assert cycle.stability.unit_index is None and len(cycle.stability.eigenvalues) == 4
    assert cycle.stability.verdict == "stable"
    assert cycle.stability.spectral_radius == pytest.approx(np.max(np.abs(cycle.stability.eigenvalues)))


def test_eigenvalues_match_finite_differences_of_the_map(robot, cycle):
    x, u, h = cycle.state, cycle.inputs, 1e-6
    cols = []
    for k in range(4):
        d = np.zeros(4)
        d[k] = h
        f = lambda s: robot.evaluate(x + s * d, u, jacobian=False).next
        cols.append((f(1) - f(-1)) / (2 * h))
    A_fd = np.array(cols).T
    assert np.allclose(cycle.stride.A, A_fd, rtol=1e-5, atol=2e-6)
    ev = np.sort_complex(np.linalg.eigvals(A_fd))
    assert np.allclose(np.sort_complex(cycle.stability.eigenvalues), ev, atol=1e-4)


def test_forward_iteration_is_attracted_to_the_stable_cycle(robot, cycle):
    c = attract(robot, cycle.inputs, cycle.state + np.array([0.002, 0.0, -0.01, 0.02]), strides=40)
    assert np.allclose(c.state, cycle.state, atol=1e-9)


def test_passive_map_is_the_family_case():
    R0 = ControlledMap(Scout2Params(b=0.0))
    u = np.r_[16 * DEG, 12 * DEG, 0.0, 0.0, 0.0, 0.0]
    c = limit_cycle(R0, u, [0.38, 0.0, 1.4, 120 * DEG])
    assert c.case == "family" and c.stability.unit_index is not None     # energy eigenvalue removed
    assert c.state[2] == pytest.approx(1.4110006, abs=1e-6)             # README's Fig. 3.10 point
    assert c.stability.spectral_radius == pytest.approx(1.574, abs=2e-3)


def test_input_family_moves_speed_and_stops_cleanly(robot, cycle):
    fam = input_family(robot, cycle, ("back_torque", "front_torque"), [1.0, 2.0])
    assert [d for d, _ in fam] == [1.0, 2.0]
    for d, c in fam:
        assert c.residual < 1e-10 and np.allclose(c.inputs[2:4], cycle.inputs[2:4] + d)
    with pytest.raises(ValueError, match="free controller input 'torque' is not one of"):
        input_family(robot, cycle, "torque", [1.0])


@pytest.mark.slow
def test_damping_homotopy_from_the_template_reaches_a_cycle():
    from stridemap import ReturnMap
    from stridemap.solvers.fixedpoint import fixed_touchdown
    P = ReturnMap("scout2")
    fp = fixed_touchdown(P, [16 * DEG, 12 * DEG], [0.38, 0.0, 1.4, 120 * DEG])
    R = ControlledMap(Scout2Params(b=20.0))
    steps = []
    c = damping_homotopy(R, fp.state, np.r_[fp.touchdown, 0, 0, -5 * DEG, -5 * DEG],
                         free=("back_touchdown_angle", "front_touchdown_angle", "back_torque", "front_torque"),
                         on_step=lambda b, cc: steps.append(b))
    assert steps[-1] == 20.0 and c.case == "isolated" and c.residual < 1e-10
    assert c.state[2] == pytest.approx(fp.state[2], abs=1e-9)     # the pinned apex speed
    assert np.all(c.inputs[2:4] > 0)                               # torque makes up for the damper
    with pytest.raises(ValueError, match="pin 'speed' must be one of the apex states"):
        damping_homotopy(R, fp.state, np.r_[fp.touchdown, 0, 0, 0, 0], free=("back_torque",), pin=("speed", 1.0))


def test_no_convergence_is_reported(robot, cycle):
    with pytest.raises(NoConvergenceError):
        limit_cycle(robot, cycle.inputs, cycle.state, maxiter=1, tol=1e-300)
