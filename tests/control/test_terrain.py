"""stridemap.control.terrain and simulate over rough ground: flat = today's closed loop bit for bit, a step is a
translation, the terrain-aware deadbeat uses the stride over the coming ground, bisection brackets,
random-terrain counts reproducible, the linear covariance from B_ground against the simulation."""
import itertools

import numpy as np
import pytest

from stridemap.control import (DeadbeatController, PassiveController, TerrainDeadbeatController, lqr, place,
                               project_to_energy_level, simulate)
from stridemap.solvers.fixedpoint import fixed_touchdown
from stridemap.control.terrain import (RandomTerrain, random_survival, step_ground, step_limit, step_survival,
                               terrain_covariance)

from conftest import DEG, Q_FIG310, R_FIG310


def _old_simulate(P, c, x0, strides):
    """The closed loop as simulate computed it before the ground input (flat)."""
    xs = [np.asarray(x0, float)]
    for _ in range(strides):
        xs.append(P(xs[-1], c.input(P, xs[-1])))
    return np.array(xs)


def test_flat_ground_is_todays_simulate_bit_for_bit(scout2, fig310, ctrl):
    x0 = project_to_energy_level(scout2, fig310.state + [0, 0.01, 0, 0.1], fig310.energy)
    for c in (ctrl, DeadbeatController(fig310.state, fig310.touchdown)):
        n = 6 if isinstance(c, DeadbeatController) else 15
        old = _old_simulate(scout2, c, x0, n)
        flat = simulate(scout2, c, x0, n)
        zero = simulate(scout2, c, x0, n, ground=np.zeros((n, 2)))
        assert flat.ground is None and zero.ground.shape == (n, 2)
        assert flat.states.tobytes() == old.tobytes()
        assert zero.states.tobytes() == old.tobytes()     # ground 0 is flat ground, to the last bit


def test_a_step_is_a_translation_of_the_flat_closed_loop(scout2, fig310, ctrl):
    """Level Δ from stride 0 on, from x*  ≡  flat ground from x* − Δ e_y, moved up by Δ
    (the LQR law has no y column; the toe clearance is inactive for this small step)."""
    d = -0.01
    step = step_survival(scout2, ctrl, fig310.state, 12, d)
    flat = simulate(scout2, ctrl, fig310.state - [d, 0, 0, 0], 12)
    assert step.failure is None and flat.failure is None
    np.testing.assert_allclose(step.states - [d, 0, 0, 0], flat.states, rtol=0, atol=1e-9)
    # the energy is conserved over the step; relative to the new level it rose by m g |Δ|
    E = [scout2.energy(x) for x in step.states]
    assert np.ptp(E) < 1e-8
    # the closed loop settles on a gait of the new energy level, not on x*
    assert np.abs(step.states[-1] - step.states[-2]).max() < 1e-4
    assert abs(step.states[-1][2] - fig310.state[2]) > 1e-3


def test_terrain_deadbeat_targets_the_new_level_and_solves_over_that_ground(scout2, fig310):
    c = TerrainDeadbeatController(fig310.state, fig310.touchdown)
    h = np.array([-0.02, -0.02])
    x = fig310.state
    t = c.target(scout2, x, h)
    assert t[0] == pytest.approx(fig310.state[0] - 0.02, abs=1e-15)
    assert scout2.energy(t) == pytest.approx(scout2.energy(x), abs=1e-9) and t[2] > x[2]   # excess into speed
    u = c.input_on_ground(scout2, x, h)
    s = scout2.evaluate(x, u, ground=h)
    Wh = np.diag(1 / np.maximum(np.abs(t), 0.1))
    # the normal equations of the least squares over *this* ground (B of the stride over h)
    grad = (Wh @ s.B).T @ (Wh @ (s.next - t))
    s0 = scout2.evaluate(x, fig310.touchdown, ground=h)
    grad0 = (Wh @ s0.B).T @ (Wh @ (s0.next - t))
    assert np.abs(grad).max() < 1e-6 * np.abs(grad0).max()
    cost = lambda v: np.sum((Wh @ (scout2.evaluate(x, v, ground=h, jacobian=False).next - t)) ** 2)  # noqa: E731
    for du in itertools.product((-1e-3, 0, 1e-3), repeat=2):
        assert cost(u + du) >= cost(u) - 1e-14
    # simulate hands the heights only to a terrain-aware controller
    run = simulate(scout2, c, x, 1, ground=h[None, :])
    np.testing.assert_array_equal(run.inputs[0], u)
    blind = simulate(scout2, DeadbeatController(fig310.state, fig310.touchdown), x, 1, ground=h[None, :])
    assert not np.array_equal(blind.inputs[0], u)


def test_step_limit_brackets_the_survival_edge(scout2, fig310, ctrl):
    lim = step_limit(scout2, ctrl, fig310.state, 20, "down", resolution=5e-4)
    assert lim.failure is not None and 0 < lim.limit < lim.failed <= lim.limit + 5e-4
    assert step_survival(scout2, ctrl, fig310.state, 20, -lim.limit).failure is None
    r = step_survival(scout2, ctrl, fig310.state, 20, -lim.failed)
    assert r.failure == lim.failure and r.failure_stride == lim.failure_stride
    # the passive Fig. 3.10 bound (rho = 1.57) does not survive 20 strides after any step: limit below 0.25 mm
    p = step_limit(scout2, PassiveController(fig310.touchdown), fig310.state, 20, "up", start=2.5e-4,
                   resolution=1e-4)
    assert p.limit == 0.0 and 0 < p.failed <= 1e-4 and p.failure is not None


def test_random_terrain_counts_are_reproducible(scout2, fig310):
    c = place(scout2, fig310.state, fig310.touchdown, [0.3, 0.2, 0.1])
    t = RandomTerrain(0.003, seed=7)
    a = random_survival(scout2, c, fig310.state, t, 6, 40)
    b = random_survival(scout2, c, fig310.state, t, 6, 40)
    assert np.array_equal(a.survived, b.survived) and np.array_equal(a.failure_strides, b.failure_strides)
    # every run replays its own heights: the same outcome run by run through simulate
    for r in range(6):
        run = simulate(scout2, c, fig310.state, 40, ground=t.heights(r, 40, 2))
        assert (run.failure is None) == a.survived[r]
    assert 0 < a.fraction < 1   # the 3 mm terrain fails some runs of this low gait, not all
    pooled = random_survival(scout2, c, fig310.state, t, 6, 40, workers=2)
    assert np.array_equal(pooled.survived, a.survived) and pooled.failures == a.failures
    u = RandomTerrain(0.003, seed=7, distribution="uniform").heights(0, 20000, 2)
    assert np.abs(u).max() <= np.sqrt(3) * 0.003 and u.std() == pytest.approx(0.003, rel=0.02)


def test_linear_covariance_from_b_ground_matches_the_simulation(scout2, fig310, ctrl):
    sigma = 2e-4
    S = terrain_covariance(scout2, ctrl, sigma)
    t = RandomTerrain(sigma, seed=11)
    dev = []
    for r in range(24):
        run = simulate(scout2, ctrl, fig310.state, 110, ground=t.heights(r, 110, 2))
        assert run.failure is None
        dev.append(run.states[10:] - fig310.state)
    dev = np.concatenate(dev)
    sim_std = dev.std(axis=0)
    pred_std = np.sqrt(np.diag(S))
    # every state (y through the energy level): within 5 % (2400 correlated samples; measured ≈ 1 %)
    np.testing.assert_allclose(sim_std, pred_std, rtol=0.05)


def test_bad_terrain_inputs(scout2, fig310, ctrl):
    with pytest.raises(ValueError, match="at least strides = 5 rows"):
        simulate(scout2, ctrl, fig310.state, 5, ground=np.zeros(3))
    with pytest.raises(ValueError, match="must be finite"):
        simulate(scout2, ctrl, fig310.state, 2, ground=[0.0, float("nan")])
    with pytest.raises(ValueError, match=r"ground\(0, x\) must be one height or 2"):
        simulate(scout2, ctrl, fig310.state, 2, ground=lambda n, x: [0, 0, 0])
    with pytest.raises(ValueError, match="ground heights"):
        simulate(scout2, ctrl, fig310.state, 2, ground=lambda n, x: True)
    with pytest.raises(ValueError, match="within"):
        simulate(scout2, ctrl, fig310.state, 2, ground=[0.5, 0.5])
    with pytest.raises(ValueError, match="direction"):
        step_limit(scout2, ctrl, fig310.state, 5, "sideways")
    with pytest.raises(ValueError, match="start must be a height"):
        step_limit(scout2, ctrl, fig310.state, 5, "up", start=0)
    with pytest.raises(ValueError, match="sigma"):
        RandomTerrain(-0.01)
    with pytest.raises(ValueError, match="distribution"):
        RandomTerrain(0.01, distribution="cauchy")
    with pytest.raises(ValueError, match="step height"):
        step_ground(float("inf"), 3, 2)
    with pytest.raises(ValueError, match="LinearController"):
        terrain_covariance(scout2, DeadbeatController(fig310.state, fig310.touchdown), 0.01)
