"""stridemap.control.basin: per-cell outcomes, area and reach, pure cells (process pool = local loop)."""
import numpy as np
import pytest

from stridemap.control.basin import BasinSpec, basin, grid_cells, run_cell, run_cells, summarise
from stridemap.control import PassiveController, lqr, simulate
from stridemap.solvers.fixedpoint import fixed_touchdown

DEG = np.pi / 180


@pytest.fixture(scope="module")
def fig310(scout2):
    return fixed_touchdown(scout2, [16 * DEG, 12 * DEG], [0.38, 0, 1.4, 2.0944])


@pytest.fixture(scope="module")
def specs(scout2, fig310):
    c = lqr(scout2, fig310.state, fig310.touchdown)
    kw = dict(axes=("thetadot", "y"), energy=fig310.energy, max_strides=25, tol=1e-6)
    return (BasinSpec("scout2", None, fig310.state, fig310.touchdown, controller=c, **kw),
            BasinSpec("scout2", None, fig310.state, fig310.touchdown, **kw))


def test_cells_match_a_direct_closed_loop_run(scout2, fig310, specs):
    ctrl_spec, _ = specs
    a = fig310.state[3] * np.array([0.95, 1.0, 1.05])
    b = fig310.state[0] * np.array([0.98, 1.0, 1.02])
    res = run_cells(ctrl_spec, grid_cells(a, b))
    for r in res:
        x0 = np.array(r.start)
        assert abs(scout2.energy(x0) - fig310.energy) < 1e-9 * fig310.energy
        run = simulate(scout2, ctrl_spec.controller, x0, 25, target=fig310.state, tol=1e-6, stop_when_converged=True)
        if r.outcome == "converged":
            assert run.converged_at == r.strides
        else:
            assert run.failure == r.outcome and run.failure_stride == r.strides
    centre = next(r for r in res if (r.i, r.j) == (1, 1))
    assert centre.outcome == "converged" and centre.strides == 0


def test_controlled_basin_is_larger_than_passive(fig310, specs):
    a = fig310.state[3] * np.linspace(0.8, 1.2, 5)
    b = fig310.state[0] * np.linspace(0.96, 1.04, 5)
    ctl, pas = (basin(s, a, b) for s in specs)
    assert pas.area_fraction < 0.2 < 0.5 < ctl.area_fraction
    assert ctl.reach > pas.reach
    assert set(pas.counts) - {"converged", "survived"}   # the passive gait fails somewhere: a named failure
    for name in pas.counts:
        assert name in ("converged", "survived", "no_state", "InadmissibleState") or name.endswith("Error")
    assert sum(ctl.counts.values()) == 25


def test_process_pool_gives_the_same_cells(fig310, specs):
    a = fig310.state[3] * np.linspace(0.9, 1.1, 3)
    b = fig310.state[0] * np.linspace(0.98, 1.02, 3)
    cells = grid_cells(a, b)
    assert run_cells(specs[0], cells, workers=2) == run_cells(specs[0], cells)


def test_no_state_cells_and_area(fig310, specs):
    # far too high: not enough energy on the level for the kinetic terms
    res = run_cell(specs[1], grid_cells([fig310.state[3]], [5.0])[0])
    assert res.outcome == "no_state" and res.start is None
    b = summarise(specs[1], [fig310.state[3]], [fig310.state[0], 5.0],
                  [run_cell(specs[1], c) for c in grid_cells([fig310.state[3]], [fig310.state[0], 5.0])])
    assert b.area_fraction == 1.0 and b.counts == {"converged": 1, "no_state": 1}


def test_bad_specs(fig310):
    x, u = fig310.state, fig310.touchdown
    with pytest.raises(ValueError, match="axes must be two different"):
        BasinSpec("scout2", None, x, u, axes=("y", "y"))
    with pytest.raises(ValueError, match="axes must be two different"):
        BasinSpec("scout2", None, x, u, axes=("y", "z"))
    with pytest.raises(ValueError, match="solve_for"):
        BasinSpec("scout2", None, x, u, axes=("y", "xdot"), energy=90.0)
    with pytest.raises(ValueError, match="state must be 4"):
        BasinSpec("scout2", None, x[:3], u)
    with pytest.raises(ValueError, match="max_strides"):
        BasinSpec("scout2", None, x, u, max_strides=0)
    with pytest.raises(ValueError, match="input\\(P, x\\)"):
        BasinSpec("scout2", None, x, u, controller=object())
    with pytest.raises(ValueError, match="non-empty"):
        grid_cells([], [1.0])
    assert BasinSpec("scout2", None, x, u, controller=PassiveController(u)).controller is not None
