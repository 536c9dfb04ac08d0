"""The biped walker (examples/templates/biped_walk.py) against an independent implementation.

tests/oracles/peer_walker.py integrates the model of Geyer, Seyfarth & Blickhan (2006) with plain
scipy DOP853 (rtol = atol = 1e-12) and event functions written from the model's description,
sharing no code with stridemap. Checked here: the next section state, stride time and sequence
of walking and running strides (compiled and interpreted), A and B against central differences
of the peer map, and fixed points found by stridemap — walking (stable, k = 15 kN/m; and the
narrow stable window at k = 19 kN/m that the 0.5° grid of docs/walker.md steps over) and
running — as fixed points of the peer map with the eigenvalues of the peer's Jacobian.
"""
import math
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from peer_walker import PeerWalker  # noqa: E402

from stridemap import ReturnMap, get_model  # noqa: E402
from stridemap.solvers.fixedpoint import fixed_touchdown  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
GENERATED = ROOT / "examples" / "generated" / "biped_walk.py"
DEG = math.pi / 180
WALKING = ("right_touchdown", "left_liftoff", "right_vertical")
RUNNING = ("left_liftoff", "right_touchdown", "right_vertical")

#: (k [N/m], gamma_td [deg], section state (y, xdot, ydot), sequence)
STRIDES = {
    "walk": (20000.0, 21.0, [0.97, 1.116, 0.0], WALKING),
    "walk-asymmetric": (20000.0, 18.0, [0.975, 1.05, 0.05], WALKING),
    "walk-soft": (15000.0, 20.0, [0.97629, 1.11346, 0.0], WALKING),
    "run": (20000.0, 25.0, [0.98, 3.0, 0.0], RUNNING),
    # running from a section below the touchdown height (l0 cos gamma = 0.9539 m): the right leg
    # waits to be armed; the left leg, lifting off below that height too, must not overtake it
    "run-below": (30000.0, 17.5, [0.93, 3.87, -0.19], RUNNING),
    "run-below-2": (20000.0, 24.0, [0.855, 5.095, -0.05], RUNNING),
}


@pytest.fixture(scope="module")
def model():
    return get_model(GENERATED)


def _maps(model, k):
    p = model.params_type(k=k)
    return {"compiled": ReturnMap(model, p, compiled=True), "erk": ReturnMap(model, p, compiled=False)}


@pytest.mark.parametrize("case", sorted(STRIDES))
def test_strides_agree_with_the_peer(model, case):
    k, gd, x, sequence = STRIDES[case]
    peer = PeerWalker(k=k)
    ps = peer.step(x, gd * DEG)
    assert ps.sequence == sequence
    A, B = peer.jacobians(x, gd * DEG)
    for name, P in _maps(model, k).items():
        s = P.evaluate(x, [gd * DEG])
        assert s.sequence == ps.sequence, name
        assert s.event_counts["left_touchdown"] == 0 and s.event_counts["right_liftoff"] == 0, name
        assert np.abs(s.next - ps.next).max() < 1e-9, name
        assert s.stride_time == pytest.approx(ps.stride_time, abs=1e-9), name
        assert s.x_advance == pytest.approx(ps.step_length, abs=1e-9), name
        assert np.abs(s.A - A).max() < 1e-6 * max(1.0, np.abs(A).max()), name
        assert np.abs(s.B - B).max() < 1e-6 * max(1.0, np.abs(B).max()), name


def _fixed_point_against_the_peer(model, k, gd, guess, pin=None):
    P = ReturnMap(model, model.params_type(k=k))
    fp = fixed_touchdown(P, [gd * DEG], guess, pin=pin)
    peer = PeerWalker(k=k)
    ps = peer.step(fp.state, gd * DEG)
    assert ps.sequence == fp.stride.sequence
    assert np.abs(ps.next - fp.state).max() < 1e-9            # a fixed point of the peer map too
    A, _ = peer.jacobians(fp.state, gd * DEG)
    ev_peer = np.sort_complex(np.linalg.eigvals(A))
    ev = np.sort_complex(fp.stability.eigenvalues)
    assert np.abs(ev_peer - ev).max() < 1e-5
    return fp, ev_peer


def test_the_stable_walking_fixed_point_is_one_of_the_peer_map(model):
    """k = 15 kN/m, gamma = 20 deg, E = 820 J (docs/walker.md): eigenvalues 1, 0.812859 ± 0.425967j."""
    fp, ev = _fixed_point_against_the_peer(model, 15000.0, 20.0, [0.976, 1.11, 0.0], pin=("energy", 820.0))
    assert fp.state == pytest.approx([0.976290, 1.113457, 0.0], abs=1e-6)
    assert ev == pytest.approx(np.sort_complex([1.0, 0.812859 - 0.425967j, 0.812859 + 0.425967j]), abs=1e-5)
    # the peer finds the same symmetric fixed point by itself (ydot = 0 on the energy level, Brent in y)
    (x_peer,) = [s for s in PeerWalker(k=15000.0).symmetric_fixed_points(20 * DEG, 820.0, [0.970, 0.980])]
    assert np.abs(x_peer - fp.state).max() < 1e-8


def test_the_narrow_stable_window_at_19_kN_per_m_is_real(model):
    """docs/walker.md's 0.5-degree grid has no stable cell at k = 19 kN/m; between its cells
    (gamma = 16.75 deg, alpha0 = 73.25 deg) the symmetric walking fixed point is stable, with
    spectral radius 0.994 from the peer's finite-difference Jacobian as well."""
    fp, ev = _fixed_point_against_the_peer(model, 19000.0, 16.8, [0.9738, 1.10, 0.0], pin=("energy", 820.0))
    assert abs(fp.state[2]) < 1e-10 and fp.stride.label == "walking"
    rho = max(abs(z) for z in ev if abs(z - 1) > 1e-4)
    assert rho == pytest.approx(fp.stability.spectral_radius, abs=1e-5)
    assert 0.99 < rho < 1.0


def test_a_running_fixed_point_and_its_one_sided_neighbourhood(model):
    """A symmetric running fixed point (k = 20 kN/m, gamma = 24 deg): at vertical the hip is below
    the touchdown height, and a perturbation that lifts the left leg off below it must not let
    that leg hop again (the legs alternate); so A matches central differences of stridemap's own
    map on both sides (it did not when the lifted-off leg could overtake the waiting swing leg)."""
    fp, ev = _fixed_point_against_the_peer(model, 20000.0, 24.0, [0.86, 5.0, 0.0])
    assert fp.stride.label == "running" and fp.state[0] < math.cos(24 * DEG)
    P = ReturnMap(model, model.params_type(k=20000.0))
    x, u, h = fp.state, [24 * DEG], 1e-6
    A = np.column_stack([(P(x + h * e, u) - P(x - h * e, u)) / (2 * h) for e in np.eye(3)])
    assert np.abs(A - fp.stride.A).max() < 1e-6 * max(1.0, np.abs(A).max())
    for d in (-0.05, 0.05):
        s = P.evaluate(x + [0, 0, d], u)
        assert s.sequence == RUNNING and s.event_counts["left_touchdown"] == 0
