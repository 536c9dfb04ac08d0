"""stridemap.control.laws: LQR against python-control, closed loop against finite differences, deadbeat."""
import itertools

import control as ct
import numpy as np
import pytest

from stridemap.control.laws import (DeadbeatController, InputLimits, LinearController, PassiveController,
                               UnreachableTargetError, deadbeat_input, energy_level, lqr, place,
                               project_to_energy_level, simulate)
from stridemap.solvers.fixedpoint import fixed_touchdown, symmetric

from conftest import DEG, Q_FIG310, R_FIG310


def test_energy_level_basis_is_tangent(scout2, fig310):
    lev = energy_level(scout2, fig310.state)
    assert lev.eliminated == 0 and lev.coordinates == ("theta", "xdot", "thetadot")
    np.testing.assert_allclose(lev.gradient @ lev.basis, 0, atol=1e-12)
    np.testing.assert_allclose(lev.coordinate_map @ lev.basis, np.eye(3), atol=0)
    # ∇E against central differences of P.energy (FD only in tests)
    h = 1e-6
    fd = [(scout2.energy(fig310.state + h * e) - scout2.energy(fig310.state - h * e)) / (2 * h) for e in np.eye(4)]
    np.testing.assert_allclose(lev.gradient, fd, rtol=1e-7, atol=1e-7)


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


def test_input_limits_clip_and_clear_the_toe(scout2):
    lim = InputLimits(lower=-30 * DEG, upper=30 * DEG, clearance=0.002)
    x = np.array([0.31, 0.0, 1.5, 2.5])
    u = lim.admissible(scout2, x, [10 * DEG, 10 * DEG])
    # massless leg: hip height − l0 cos γ = clearance on both legs (θ = 0: hip height = y)
    np.testing.assert_allclose(x[0] - scout2.params.l0 * np.cos(u), 0.002, atol=1e-9)
    np.testing.assert_allclose(lim.clip([1.0, -1.0]), [30 * DEG, -30 * DEG])
    u2 = InputLimits(clearance=None).admissible(scout2, x, [10 * DEG, 10 * DEG])
    np.testing.assert_allclose(u2, [10 * DEG, 10 * DEG])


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
    with pytest.raises(ValueError, match="inside \\(-pi/2, pi/2\\)"):
        InputLimits(lower=-2.0)
    with pytest.raises(ValueError, match="lower < upper"):
        InputLimits(lower=0.5, upper=0.1)
    with pytest.raises(ValueError, match="clearance"):
        InputLimits(clearance=-1.0)
    with pytest.raises(ValueError, match="weights must be 4"):
        deadbeat_input(scout2, x, x, weights=[1, 1], guess=u)
    with pytest.raises(ValueError, match="target must have 4"):
        deadbeat_input(scout2, x, x[:2], guess=u)
    with pytest.raises(ValueError, match="gain must be 2x4"):
        c = lqr(scout2, x, u)
        LinearController(**{**c.__dict__, "gain": np.zeros((4, 2))})
    with pytest.raises(ValueError, match="no apex state with energy"):
        project_to_energy_level(scout2, x, 1.0)
    with pytest.raises(ValueError, match="strides"):
        simulate(scout2, PassiveController(u), x, -1)


# -- the command line: stridemap control ---------------------------------------------------------
def test_cli_control_lqr_json(capsys):
    import json

    from stridemap.cli.app import main
    rc = main(["control", "scout2", "--touchdown-deg", "16", "12", "--guess", "0.38,0,1.4,2.0944", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert rc == 0 and out["energy_level"] and out["coordinates"] == ["theta", "xdot", "thetadot"]
    assert out["fixed_point"]["spectral_radius_passive"] > 1.5 > 1 > out["closed_loop_spectral_radius"]
    assert out["run"]["failure"] is None and out["run"]["converged_at"] is not None


@pytest.mark.parametrize("argv, match", [
    (["--r=-1,1"], "positive definite"),
    (["--design", "place"], "needs --poles"),
    (["--design", "place", "--poles", "0.1,0.2"], "3 values"),
    (["--design", "deadbeat", "--q", "1,1,1"], "belong to lqr"),
    (["--limit-deg", "95"], "--limit-deg"),
    (["--step-limits", "0"], "--step-limits"),
    (["--design", "passive", "--poles", "0.1,0.2,0.3"], "not to passive"),
])
def test_cli_control_bad_input(capsys, argv, match):
    from stridemap.cli.app import main
    rc = main(["control", "scout2", "--touchdown-deg", "16", "12", "--guess", "0.38,0,1.4,2.0944", *argv])
    assert rc == 2 and match in capsys.readouterr().err


def test_cli_control_step_limits(capsys, scout2, fig310, ctrl):
    """--step-limits K: the terrain module's bisection for the designed controller, in JSON and text."""
    import json

    from stridemap.cli.app import main
    from stridemap.control.terrain import step_limit
    argv = ["control", "scout2", "--touchdown-deg", "16", "12", "--guess", "0.38,0,1.4,2.0944",
            "--q", ",".join(repr(float(v)) for v in np.diag(Q_FIG310)), "--r", ",".join(repr(float(v)) for v in np.diag(R_FIG310)),
            "--step-limits", "8"]
    assert main(argv + ["--json"]) == 0
    out = json.loads(capsys.readouterr().out)["step_limits"]
    for d in ("down", "up"):
        ref = step_limit(scout2, ctrl, fig310.state, 8, d)
        assert out[d]["limit"] == ref.limit and out[d]["failed"] == ref.failed and out[d]["failure"] == ref.failure
    assert main(argv) == 0
    text = capsys.readouterr().out
    assert f"largest step down survived for 8 strides: {1000 * out['down']['limit']:.2f} mm" in text


# -- a walker: one shared touchdown angle, a mid-stance section -------------------------------------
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


def test_cli_control_perturbs_a_state_that_is_zero_at_the_fixed_point(capsys):
    """biped_walk's last state ẏ is 0 at x*: --perturb 0.01 once moved it by 0 and reported
    'converged after 0 strides'; now by 0.01 × 0.1 m/s, and the LQR loop converges."""
    import json

    from stridemap.cli.app import main
    rc = main(["control", "biped_walk", "--touchdown-deg", "21", "--guess", "0.978,1.09,0", "--perturb", "0.01",
               "--json"])
    out = json.loads(capsys.readouterr().out)
    assert rc == 0 and abs(out["fixed_point"]["state"]["ydot"]) < 1e-9
    np.testing.assert_allclose(out["run"]["start"][2], 1e-3, rtol=1e-6)
    assert out["run"]["failure"] is None and out["run"]["converged_at"] > 0
