"""stridemap.control.controllability: the Kalman rank and the PBH margins on hand-made pairs
(the template against the robot: test_linear_robot.py)."""
import numpy as np
import pytest

from stridemap.control import controllability, sorted_by_modulus


def test_controllability_hand_example_and_bad_input():
    # a double integrator driven through its velocity: controllable; the same with B on a decoupled mode: not
    A = np.array([[1.0, 1.0], [0.0, 1.0]])
    assert controllability(A, np.array([[0.0], [1.0]])).controllable
    c = controllability(np.diag([0.5, 2.0]), np.array([[0.0], [1.0]]))
    assert c.rank == 1 and np.isclose(c.eigenvalues[0], 2.0) and c.pbh[0] > 0.5 and c.pbh[1] < 1e-12
    with pytest.raises(ValueError, match="state_scale and input_scale"):
        controllability(A, np.array([[0.0], [1.0]]), state_scale=[1.0, -1.0])
    with pytest.raises(ValueError, match="finite n x n"):
        controllability(np.ones((2, 3)), np.ones((2, 1)))


def test_eigenvalues_sorted_by_decreasing_modulus_stably():
    w = sorted_by_modulus([0.5, -1.0, 1.0, 0.2j])
    assert w.dtype == complex and w.tolist() == [-1.0, 1.0, 0.5, 0.2j]
