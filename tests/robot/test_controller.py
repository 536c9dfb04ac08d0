"""The Scout II bounding controller: validation, the stance torque law, the sweep-limit indicator."""
import math

import casadi as ca
import numpy as np
import pytest

from stridemap.robot.controller import BoundingController, commanded_torque, sweep_indicator
from stridemap.robot.drive import DriveParams, LegRegime, command_current

TD = tuple(np.deg2rad([16.0, 12.0]))
SW = tuple(np.deg2rad([-10.0, -14.0]))


def ctrl(**kw):
    args = dict(touchdown=TD, torque=(10.0, 8.0), sweep_limit=SW)
    args.update(kw)
    return BoundingController(**args)


def test_fields_and_input_vector_round_trip():
    c = ctrl()
    assert c.nlegs == 2 and c.legs == ("back", "front")
    assert c.inputs() == TD + (10.0, 8.0) + SW
    assert c.input_names[2:4] == ("back_torque", "front_torque")
    c2 = c.with_inputs([0.3, 0.2, 5.0, 6.0, -0.1, -0.2])
    assert (c2.touchdown, c2.torque, c2.sweep_limit) == ((0.3, 0.2), (5.0, 6.0), (-0.1, -0.2))
    assert c2.drive is c.drive
    with pytest.raises(ValueError, match="needs 6 values"):
        c.with_inputs([0.1] * 5)


def test_stance_torque_law():
    assert commanded_torque(10.0, "sweep") == -10.0
    assert commanded_torque(10.0, "coast") == 0.0 and commanded_torque(10.0, "flight") == 0.0
    T = ca.SX.sym("T")
    f = ca.Function("f", [T], [commanded_torque(T, "sweep"), commanded_torque(T, "coast")])
    a, b = f(7.5)
    assert float(a) == -7.5 and float(b) == 0.0
    assert float(ca.Function("d", [T], [ca.jacobian(commanded_torque(T, "sweep"), T)])(1.0)) == -1.0
    with pytest.raises(ValueError, match="mode must be one of flight, sweep, coast"):
        commanded_torque(1.0, "stance")


def test_sweep_indicator_sign_and_zero():
    gamma, theta, lim = 0.05, 0.02, -0.1
    assert sweep_indicator(gamma, theta, lim) == pytest.approx(gamma - theta - lim)
    assert sweep_indicator(gamma, theta, lim, "ground") == pytest.approx(gamma - lim)
    # zero exactly where the hip angle phi = gamma - theta reaches the limit, positive ahead of it
    assert sweep_indicator(lim + theta, theta, lim) == 0.0
    assert sweep_indicator(lim + theta + 1e-9, theta, lim) > 0 > sweep_indicator(lim + theta - 1e-9, theta, lim)
    g, th, s = ca.SX.sym("g"), ca.SX.sym("th"), ca.SX.sym("s")
    J = ca.Function("J", [g, th, s], [ca.jacobian(sweep_indicator(g, th, s), ca.vertcat(g, th, s))])(0.1, 0.2, 0.3)
    assert np.array(J).ravel().tolist() == [1.0, -1.0, -1.0]
    with pytest.raises(ValueError, match="'body' or 'ground'"):
        sweep_indicator(0.0, 0.0, 0.0, "hip")
    c = ctrl(sweep_reference="ground")
    assert c.sweep_indicator(1, 0.0, 0.5) == pytest.approx(-SW[1])


def test_polarity_regime_and_touchdown_mode():
    c = ctrl()
    assert c.polarity(0, "sweep") == -1 and c.polarity(0, "coast") == 0
    assert c.regime(0, "sweep", limited=True) == LegRegime(-1, True, True)
    assert c.regime(1, "coast", limited=True) == LegRegime(0, False, True)
    assert c.stance_mode_at_touchdown(0, TD[0], 0.0) == "sweep"
    # body reference: a body pitched nose-up by more than gamma - limit puts the hip angle behind the limit
    assert c.stance_mode_at_touchdown(0, TD[0], TD[0] - SW[0] + 0.01) == "coast"
    assert ctrl(torque=(0.0, 8.0)).stance_mode_at_touchdown(0, TD[0], 0.0) == "coast"


def test_torque_limit_is_the_amplifier_peak():
    d = DriveParams()
    c = ctrl(torque=(d.max_hip_torque, 0.0))
    assert command_current(d, -c.torque[0]) == pytest.approx(-d.i_max)
    with pytest.raises(ValueError, match=r"'torque\[1\]' = 63.* beyond what the amplifiers can reach.*i_max = 12 A"):
        ctrl(torque=(1.0, 63.0))
    # a weaker drive lowers the limit
    with pytest.raises(ValueError, match=r"'torque\[0\]'.*at most 31.14 N m"):
        ctrl(torque=(40.0, 1.0), drive=DriveParams(motors_per_leg=1, n_motors=2))


@pytest.mark.parametrize("kw,msg", [
    (dict(sweep_limit=(0.3, SW[1])), r"'sweep_limit\[0\]' = 0.3 rad is ahead of the touchdown angle"),
    (dict(sweep_limit=(SW[0], TD[1])), r"'sweep_limit\[1\]'.* is ahead of the touchdown angle"),
    (dict(torque=(-1.0, 8.0)), r"'torque\[0\]' = -1.0 N m .* must be >= 0"),
    (dict(touchdown=(math.pi / 2, TD[1])), r"'touchdown\[0\]' = 1.57.* within \(-pi/2, pi/2\)"),
    (dict(touchdown=(TD[0], math.nan)), r"'touchdown\[1\]' must be finite"),
    (dict(torque=(1.0,)), r"'torque' needs one value per leg \(2\), got 1"),
    (dict(torque=5.0), r"'torque' must be a sequence"),
    (dict(sweep_reference="hip"), r"'sweep_reference' must be 'body' or 'ground'"),
    (dict(drive="scout"), r"'drive' must be a DriveParams"),
])
def test_bad_controller_input(kw, msg):
    with pytest.raises(ValueError, match=msg):
        ctrl(**kw)


def test_zero_torque_leg_needs_no_sweep_order():
    c = ctrl(torque=(0.0, 8.0), sweep_limit=(0.5, SW[1]))   # passive back leg: its limit is never used
    assert c.sweep_limit[0] == 0.5
