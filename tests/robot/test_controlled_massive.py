"""The controlled robot on legs with mass: ``ControlledMap(model=...)`` of a massive-leg template is
the massive map driven by the bounding controller, with the robot's conveniences."""
from __future__ import annotations

import numpy as np
import pytest

from stridemap import ReturnMap, get_model
from stridemap.robot.controlled import ControlledMap, ControlledMassiveMap, RobotStride
from stridemap.robot.controller import BoundingController

G = np.radians([22.0, 17.0])
X = np.array([0.36, 0.0, G[0], G[1], 1.4, 0.5, -0.5, -0.5])
U = np.array([*G, 15.0, 15.0, np.radians(-15.0), np.radians(-15.0)])


@pytest.fixture(scope="module")
def robot():
    return ControlledMap(model="scout2_replica", compiled=False)


def test_a_massive_template_gets_the_controlled_massive_map(robot):
    assert type(robot) is ControlledMassiveMap and isinstance(robot, ControlledMap)
    assert robot.nu == 2 and robot.damping == 90.0 and robot.integrator == "erk"
    assert robot.input_names == BoundingController(touchdown=G, torque=[1, 1], sweep_limit=[0, 0]).input_names
    assert type(ControlledMap()).__name__ == "ControlledMap"      # massless legs: as before


def test_its_stride_is_the_engine_map_under_the_controller(robot):
    """Bit for bit the massive map with the controller as its actuation, as a RobotStride."""
    c = BoundingController(touchdown=G, torque=[15.0, 15.0], sweep_limit=np.radians([-15.0, -15.0]))
    model = get_model("scout2_replica")
    engine = ReturnMap(model, model.params_type(), actuation=c, compiled=False)
    a, b = robot.evaluate(X, U), engine.evaluate(X, U)
    assert isinstance(a, RobotStride) and a.damping == 90.0
    assert np.array_equal(a.next, b.next) and np.array_equal(a.A, b.A) and np.array_equal(a.B, b.B)
    assert a.battery_energy == b.flows["battery_energy"] and a.hip_work > 0
    assert np.array_equal(robot.evaluate(X, c, jacobian=False).next, a.next)   # the controller object


def test_with_damping_keeps_the_kind(robot):
    R = robot.with_damping(60.0)
    assert type(R) is ControlledMassiveMap and R.damping == 60.0 and R.params.b == 60.0
    assert not np.array_equal(R.evaluate(X, U, jacobian=False).next, robot.evaluate(X, U, jacobian=False).next)


def test_what_it_cannot_do_is_refused_in_a_sentence(robot):
    with pytest.raises(ValueError, match="massless legs only"):
        robot.parameter_sensitivities(X, U)
    with pytest.raises(ValueError, match="integrator of a template with massive legs is 'erk'"):
        ControlledMap(model="scout2_replica", integrator="cvodes", compiled=False)
    with pytest.raises(ValueError, match="must be a Scout2ReplicaParams"):
        ControlledMap(get_model("scout2").default_params(), model="scout2_replica")
