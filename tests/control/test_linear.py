"""stridemap.control.linear: LQR against python-control, closed loop against finite differences, the open loop."""
import itertools

import control as ct
import numpy as np
import pytest

from stridemap.control import (LinearController, PassiveController, energy_level, lqr, place,
                               project_to_energy_level, simulate)
from stridemap.solvers.fixedpoint import symmetric

from conftest import DEG


def test_lqr_gain_matches_python_control(ctrl):
    K, S, E = ct.dlqr(ctrl.A_design, ctrl.B_design, ctrl.Q, ctrl.R)
    np.testing.assert_allclose(ctrl.gain_reduced, K, rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(ctrl.riccati, S, rtol=1e-8, atol=1e-8)
    np.testing.assert_allclose(np.sort_complex(ctrl.closed_loop_eigenvalues), np.sort_complex(E), atol=1e-9)
    assert ctrl.energy_level and ctrl.coordinates == ("theta", "xdot", "thetadot")
    np.testing.assert_allclose(ctrl.gain[:, 0], 0)   # y is solved from the energy: no y feedback
    assert ctrl.spectral_radius < 1


def test_passive_fig310_is_unstable_and_energy_is_uncontrollable(scout2, fig310, ctrl):
    assert abs(fig310.stability.spectral_radius - 1.5738) < 1e-3
    np.testing.assert_allclose(np.abs(ctrl.open_loop_eigenvalues).max(), fig310.stability.spectral_radius, rtol=1e-9)
    # Eq. 4.11: the energy row of B is zero and ∇E is a left eigenvector of A (eigenvalue 1)
    g = energy_level(scout2, fig310.state).gradient
    assert np.abs(g @ fig310.stride.B).max() < 1e-9 * np.abs(g).max()
    np.testing.assert_allclose(g @ fig310.stride.A, g, atol=1e-9 * np.abs(g).max())
    # the full-coordinate closed loop keeps the energy eigenvalue 1
    w = np.linalg.eigvals(ctrl.closed_loop_matrix(fig310.stride.A, fig310.stride.B))
    assert np.min(np.abs(w - 1)) < 1e-8


def _fd_closed_loop(P, c, x, h=1e-6):
    J = np.zeros((x.size, x.size))
    for i in range(x.size):
        e = np.zeros(x.size)
        e[i] = h
        J[:, i] = (P(x + e, c.linear_input(x + e)) - P(x - e, c.linear_input(x - e))) / (2 * h)
    return J


@pytest.mark.parametrize("design", ["lqr", "place"])
def test_closed_loop_eigenvalues_match_finite_differences(scout2, fig310, ctrl, design):
    c = ctrl if design == "lqr" else place(scout2, fig310.state, fig310.touchdown, [0.5, 0.3 + 0.2j, 0.3 - 0.2j])
    J = _fd_closed_loop(scout2, c, fig310.state)
    red = c.coordinate_map @ J @ c.basis
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(red)), np.sort_complex(c.closed_loop_eigenvalues),
                               atol=2e-6)
    full = np.sort_complex(np.linalg.eigvals(J))
    want = np.sort_complex(np.append(c.closed_loop_eigenvalues, 1.0))
    np.testing.assert_allclose(full, want, atol=2e-6)


def test_full_coordinate_lqr_refuses_the_uncontrollable_energy(scout2, fig310):
    """Without the energy-level reduction the eigenvalue 1 cannot be moved: a clear error."""
    with pytest.raises(ValueError, match="stabilis"):
        lqr(scout2, fig310.state, fig310.touchdown, Q=np.eye(4), R=np.eye(2), energy_level_design=False)


def test_place_reaches_requested_poles(scout2, fig310):
    c = place(scout2, fig310.state, fig310.touchdown, [0.1, 0.2, 0.3])
    np.testing.assert_allclose(np.sort(np.linalg.eigvals(c.A_design - c.B_design @ c.gain_reduced).real),
                               [0.1, 0.2, 0.3], atol=1e-9)


def test_fig310_closed_loop_converges_from_5_percent_on_the_energy_level(scout2, fig310, ctrl):
    """Done-when: ±5 % in each state (θ, zero at x*, by ±0.05 rad), projected back onto the energy
    level (ẋ adjusted; y for a perturbation in ẋ), converges under the LQR law."""
    x, E = fig310.state, fig310.energy
    for i, sign in itertools.product(range(4), (-1, 1)):
        d = np.zeros(4)
        d[i] = sign * (0.05 if i == 1 else 0.05 * abs(x[i]))
        x0 = project_to_energy_level(scout2, x + d, E, "y" if i == 2 else "xdot")
        assert abs(scout2.energy(x0) - E) < 1e-9 * E
        assert np.all(np.abs(x0 - x) >= np.abs(d) - 1e-12)
        run = simulate(scout2, ctrl, x0, 30, tol=1e-8)
        assert run.failure is None, (i, sign, run.message)
        assert run.converged_at is not None and run.converged_at <= 20, (i, sign)
    passive = simulate(scout2, PassiveController(fig310.touchdown), project_to_energy_level(
        scout2, x + [0, 0, 0, 0.05 * x[3]], E), 30, target=x, tol=1e-8)
    assert passive.converged_at is None   # without control the same perturbation does not converge


def test_one_mps_family_becomes_stable(scout2):
    for thd in (60.0, 180.0):
        fp = symmetric(scout2, 0.35, 1.0, thd * DEG)
        assert not fp.stability.stable
        c = lqr(scout2, fp.state, fp.touchdown)
        assert c.spectral_radius < 1
        x0 = project_to_energy_level(scout2, fp.state + [0, 0.01, 0, 0.02 * fp.state[3]], fp.energy)
        run = simulate(scout2, c, x0, 40, tol=1e-7)
        assert run.failure is None and run.converged_at is not None, run.message


@pytest.mark.parametrize("kw, match", [
    (dict(Q=np.eye(2)), "Q must be a 3x3"),
    (dict(Q=-np.eye(3)), "positive semidefinite"),
    (dict(Q=np.array([[1, 2, 0], [0, 1, 0], [0, 0, 1.0]])), "symmetric"),
    (dict(R=np.zeros((2, 2))), "positive definite"),
    (dict(R=np.diag([1.0, -1.0])), "positive definite"),
    (dict(R=np.eye(3)), "R must be a 2x2"),
])
def test_lqr_bad_weights(scout2, fig310, kw, match):
    with pytest.raises(ValueError, match=match):
        lqr(scout2, fig310.state, fig310.touchdown, **kw)


def test_bad_inputs(scout2, fig310):
    x, u = fig310.state, fig310.touchdown
    with pytest.raises(ValueError, match="4 values"):
        lqr(scout2, x[:3], u)
    with pytest.raises(ValueError, match="2 values"):
        lqr(scout2, x, [0.1])
    with pytest.raises(ValueError, match="not a fixed point"):
        lqr(scout2, x + [0, 0, 0.1, 0], u)
    with pytest.raises(ValueError, match="inside the unit circle"):
        place(scout2, x, u, [1.2, 0.1, 0.2])
    with pytest.raises(ValueError, match="3 values"):
        place(scout2, x, u, [0.1, 0.2])
    with pytest.raises(ValueError, match="conjugate"):
        place(scout2, x, u, [0.1 + 0.1j, 0.2, 0.3])
    with pytest.raises(ValueError, match="gain must be 2x4"):
        c = lqr(scout2, x, u)
        LinearController(**{**c.__dict__, "gain": np.zeros((4, 2))})


def test_passive_controller_still_checks_angles_on_a_return_map(scout2):
    with pytest.raises(ValueError, match="angles in"):
        PassiveController([2.0, 0.1]).input(scout2, [0.33, 0.0, 1.4, 2.5])
    with pytest.raises(ValueError, match="finite"):
        PassiveController([np.nan, 0.1])
