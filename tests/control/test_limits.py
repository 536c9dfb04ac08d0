"""stridemap.control.limits: the touchdown-angle box and the toe clearance (the robot's limits: test_linear_robot.py)."""
import numpy as np
import pytest

from stridemap.control import InputLimits, RobotInputLimits, check_limits, default_limits

from conftest import DEG


def test_input_limits_clip_and_clear_the_toe(scout2):
    lim = InputLimits(lower=-30 * DEG, upper=30 * DEG, clearance=0.002)
    x = np.array([0.31, 0.0, 1.5, 2.5])
    u = lim.admissible(scout2, x, [10 * DEG, 10 * DEG])
    # massless leg: hip height − l0 cos γ = clearance on both legs (θ = 0: hip height = y)
    np.testing.assert_allclose(x[0] - scout2.params.l0 * np.cos(u), 0.002, atol=1e-9)
    np.testing.assert_allclose(lim.clip([1.0, -1.0]), [30 * DEG, -30 * DEG])
    u2 = InputLimits(clearance=None).admissible(scout2, x, [10 * DEG, 10 * DEG])
    np.testing.assert_allclose(u2, [10 * DEG, 10 * DEG])


def test_toe_clearance_of_a_shared_touchdown_angle_opens_the_swing_leg():
    """biped_walk has one input for two legs and the left leg in stance at the section: the
    clearance acts on the right (swing) leg through the one input (once a broadcast ValueError)."""
    from stridemap import ReturnMap
    P = ReturnMap("biped_walk", compiled=False)
    x = np.array([0.978, 1.09, 0.0])
    lim = InputLimits()
    u = lim.admissible(P, x, [10 * DEG])           # toe 7 mm below the ground: opened to the clearance
    assert u.shape == (1,)
    np.testing.assert_allclose(x[0] - np.cos(u[0]), lim.clearance, atol=1e-12)   # l0 = 1 m
    np.testing.assert_allclose(lim.admissible(P, x, [21 * DEG]), [21 * DEG], rtol=0)   # clear already
    u = lim.admissible(P, x, [10 * DEG], ground=[-0.3, 0.01])   # the swing (right) leg's ground counts
    np.testing.assert_allclose(x[0] - np.cos(u[0]) - 0.01, lim.clearance, atol=1e-12)


def test_default_and_checked_limits(scout2):
    assert default_limits(scout2) == InputLimits()
    assert default_limits(object()) == RobotInputLimits()
    check_limits(InputLimits())
    with pytest.raises(ValueError, match="limits must be"):
        check_limits((-1.0, 1.0))


def test_bad_inputs():
    with pytest.raises(ValueError, match="inside \\(-pi/2, pi/2\\)"):
        InputLimits(lower=-2.0)
    with pytest.raises(ValueError, match="lower < upper"):
        InputLimits(lower=0.5, upper=0.1)
    with pytest.raises(ValueError, match="clearance"):
        InputLimits(clearance=-1.0)
    with pytest.raises(ValueError, match="3 values but the map has 2"):
        InputLimits(lower=(-0.5, -0.5, -0.5), upper=0.5).bounds(2)
