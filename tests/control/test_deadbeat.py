"""stridemap.control.deadbeat: one-stride targets, the least-squares stationary point, the hard corner."""
import itertools

import numpy as np
import pytest

from stridemap.control import (DeadbeatController, UnreachableTargetError, deadbeat_input,
                               project_to_energy_level, simulate)

from conftest import DEG


def test_deadbeat_reaches_reachable_target_in_one_stride(scout2, fig310):
    x0 = project_to_energy_level(scout2, fig310.state + [0, 0.02, 0, 0.1], fig310.energy)
    u_t = fig310.touchdown + [1.5 * DEG, -1.0 * DEG]
    target = scout2(x0, u_t)
    r = deadbeat_input(scout2, x0, target, guess=fig310.touchdown, exact=True, tol=1e-10)
    assert r.reached and r.iterations <= 8
    np.testing.assert_allclose(scout2(x0, r.input), target, atol=1e-9)
    np.testing.assert_allclose(r.input, u_t, atol=1e-8)


def test_deadbeat_least_squares_is_a_stationary_point(scout2, fig310):
    """Unreachable target: the result satisfies the normal equations Bᵀ W (P − x*) = 0."""
    x0 = project_to_energy_level(scout2, fig310.state + [0, 0.02, 0, 0.1], fig310.energy)
    r = deadbeat_input(scout2, x0, fig310.state, guess=fig310.touchdown)
    Wh = np.diag(1 / np.maximum(np.abs(fig310.state), 0.1))
    grad = (Wh @ r.stride.B).T @ (Wh @ (r.stride.next - fig310.state))
    s0 = scout2.evaluate(x0, fig310.touchdown)
    grad0 = (Wh @ s0.B).T @ (Wh @ (s0.next - fig310.state))
    assert np.abs(grad).max() < 1e-6 * np.abs(grad0).max()
    # and no other input nearby does better (a minimum, not a saddle)
    cost = lambda u: np.sum((Wh @ (scout2(x0, u) - fig310.state)) ** 2)  # noqa: E731
    for du in itertools.product((-1e-3, 0, 1e-3), repeat=2):
        assert cost(r.input + du) >= cost(r.input) - 1e-14
    with pytest.raises(UnreachableTargetError, match="not reachable"):
        deadbeat_input(scout2, x0, fig310.state, guess=fig310.touchdown, exact=True)
    # two targets for two inputs: (y, xdot) reachable where (y, theta, xdot, thetadot) is not
    r2 = deadbeat_input(scout2, x0, fig310.state, guess=fig310.touchdown, weights=[1, 0, 1, 0], exact=True)
    np.testing.assert_allclose(r2.stride.next[[0, 2]], fig310.state[[0, 2]], atol=1e-9)


def test_deadbeat_controller_survives_the_hard_corner(scout2, fig310, ctrl):
    """y − 5 % with θ = −0.05 rad: the linear law re-touches at stride 0, the deadbeat does not."""
    x0 = project_to_energy_level(scout2, fig310.state + [-0.05 * fig310.state[0], -0.05, 0, 0], fig310.energy)
    lin = simulate(scout2, ctrl, x0, 5)
    assert lin.failure == "ExtraTouchdownError" and lin.failure_stride == 0
    db = simulate(scout2, DeadbeatController(fig310.state, fig310.touchdown), x0, 10)
    assert db.failure is None
    assert np.abs(db.states[-1] - fig310.state).max() < np.abs(x0 - fig310.state).max()


def test_bad_inputs(scout2, fig310):
    x, u = fig310.state, fig310.touchdown
    with pytest.raises(ValueError, match="weights must be 4"):
        deadbeat_input(scout2, x, x, weights=[1, 1], guess=u)
    with pytest.raises(ValueError, match="target must have 4"):
        deadbeat_input(scout2, x, x[:2], guess=u)
