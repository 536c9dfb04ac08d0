"""stridemap.control.protocol: the stride-map protocol of the return map and the controlled robot, the
coercion of states and inputs, and the package's re-exports."""
import importlib

import numpy as np
import pytest

import stridemap.control as control
from stridemap.control import (StrideMap, as_map_input, as_state, as_touchdown, design_input_indices,
                               map_input_names, parameter_vector)
from stridemap.core.params import Scout2Params
from stridemap.robot.controlled import ControlledMap


def test_both_maps_follow_the_protocol(scout2):
    robot = ControlledMap(Scout2Params(b=90.0))
    assert isinstance(scout2, StrideMap) and isinstance(robot, StrideMap)
    assert not isinstance(object(), StrideMap)
    assert map_input_names(scout2) == ("back_touchdown_angle", "front_touchdown_angle")
    assert map_input_names(robot) == robot.input_names and len(map_input_names(robot)) == 3 * robot.nu
    np.testing.assert_array_equal(parameter_vector(scout2), scout2.model.param_vector(scout2.params))


def test_coercion(scout2):
    robot = ControlledMap(Scout2Params(b=90.0))
    assert as_state(scout2, np.ones((4, 1))).shape == (4,)
    assert as_touchdown(scout2, [[0.1], [0.2]]).tolist() == [0.1, 0.2]
    assert as_map_input(robot, [0.1, 0.2, 10.0, 10.0, -0.1, -0.1]).tolist() == [0.1, 0.2, 10.0, 10.0, -0.1, -0.1]
    assert design_input_indices(robot, "back_torque") == [2]
    assert design_input_indices(robot, None) == list(range(6))
    with pytest.raises(ValueError, match="apex state must have 4 values"):
        as_state(scout2, [1.0, 2.0], "apex state")
    with pytest.raises(ValueError, match="must be finite"):
        as_state(scout2, [1.0, 2.0, np.inf, 0.0])
    with pytest.raises(ValueError, match="angles in"):
        as_map_input(scout2, [0.1, 1.6])                      # a ReturnMap's inputs are touchdown angles
    with pytest.raises(ValueError, match="must have 6 values"):
        as_map_input(robot, [0.1, 0.2])
    with pytest.raises(ValueError, match="distinct"):
        design_input_indices(robot, [2, "back_torque"])
    with pytest.raises(ValueError, match="indices"):
        design_input_indices(robot, [True])


def test_the_package_re_exports_every_public_name_of_its_modules():
    mods = [importlib.import_module(f"stridemap.control.{m}") for m in
            ("protocol", "limits", "controllability", "energy", "linear", "deadbeat", "closedloop")]
    names = [n for m in mods for n in m.__all__]
    assert sorted(names) == sorted(control.__all__) and len(set(names)) == len(names)
    assert all(getattr(control, n) is getattr(m, n) for m in mods for n in m.__all__)
