"""stridemap.sweeps.atlas: stable intervals from exact crossings, checked against independent solves and
against the point verdicts of a dense family; area and onset against closed forms."""
import math

import numpy as np
import pytest

from stridemap import ReturnMap
from stridemap.sweeps.atlas import Boundary, family_stability, main_branch, onset_speed, stable_area
from stridemap.solvers.boundaries import stability_crossings
from stridemap.solvers.continuation import symmetric_family
from stridemap.solvers.fixedpoint import symmetric

DEG = math.pi / 180


def test_main_branch_stops_at_the_fold_and_at_padding():
    assert main_branch([0.1, 0.2, 0.3, np.nan, np.nan]) == 3
    assert main_branch([0.1, 0.2, 0.3, 0.25, 0.1]) == 3
    assert main_branch([0.1]) == 1 and main_branch([np.nan, np.nan]) == 0


def test_intervals_from_crossings_and_fallback():
    th = np.array([0.1, 1.0, 2.0, 3.0, 4.0, 5.0, 4.5])     # the last point is past a fold
    rho = np.array([0.5, 0.9, 1.4, 1.2, 0.7, 0.6, 2.0])
    fs = family_stability(th, rho, [1.7, np.nan], ["flip", ""])
    assert fs.n_main == 6 and fs.folded
    # stable from the start to the flip at 1.7; the change between 3 and 4 has no crossing: interpolated
    assert [b.kind for b in fs.boundaries] == ["flip", "interpolated"] and fs.unlocated == 1
    x = 3.0 + math.log(1.2) / (math.log(1.2) - math.log(0.7))
    np.testing.assert_allclose(fs.intervals, [[0.1, 1.7], [x, 5.0]], rtol=0, atol=1e-15)
    assert fs.stable_length == pytest.approx(1.6 + 5.0 - x, abs=1e-15)
    assert fs.rho_min == 0.5 and fs.rho_first == 0.5 and fs.thetadot_rho_min == 0.1
    assert [b.direction for b in fs.boundaries] == [1, -1]
    with pytest.raises(ValueError, match="direction"):
        Boundary(1.0, "fold", 0)
    with pytest.raises(ValueError, match="same shape"):
        family_stability([0.1, 0.2], [1.0])


def test_area_and_onset():
    assert stable_area([1.0, 2.0, 4.0], [0.0, 1.0, 3.0]) == pytest.approx(0.5 + 4.0)
    assert stable_area([1.0], [2.0]) == 0.0
    with pytest.raises(ValueError, match="increase"):
        stable_area([2.0, 1.0], [1.0, 1.0])
    assert onset_speed([1.0, 2.0], [0.9, 0.5]) == 1.0          # stable at the lowest grid speed
    assert math.isnan(onset_speed([1.0, 2.0], [1.5, np.nan]))
    # exact for rho_min = exp(c (x0 - x)): log-linear
    x = np.linspace(2.0, 4.0, 9)
    assert onset_speed(x, np.exp(0.7 * (3.1 - x))) == pytest.approx(3.1, abs=1e-12)


@pytest.mark.slow
def test_stable_interval_of_a_real_family_against_independent_solves():
    P = ReturnMap("scout2")
    y, v = 0.35, 3.5
    fam = symmetric_family(P, y, v, thetadot_max=600 * DEG, step=0.01, step_max=0.01, max_points=1200)
    cr = stability_crossings(P, fam)
    th = fam.thetadot
    rho = np.array([p.stability.spectral_radius for p in fam.points])
    fs = family_stability(th, rho, [c.thetadot for c in cr], [c.kind for c in cr])
    assert fs.stable and fs.unlocated == 0 and not fs.folded
    assert {b.kind for b in fs.boundaries} <= {"fold", "flip", "neimark_sacker"}
    # against the verdicts of the points: the stable length agrees to the point spacing
    n = fs.n_main
    spacing = np.diff(th[:n]).max()
    by_points = np.sum(np.diff(th[:n]) * (rho[:n][1:] < 1))
    assert abs(by_points - fs.stable_length) < 2 * spacing * len(fs.boundaries)
    # independent symmetric solves: inside each interval stable, just outside each boundary not
    for lo, hi in fs.intervals:
        mid = symmetric(P, y, v, 0.5 * (lo + hi))
        assert mid.stability.spectral_radius < 1
    for b in fs.boundaries:
        inside = b.thetadot - b.direction * 1e-4
        outside = b.thetadot + b.direction * 1e-4
        g = [p for p in fam.points if abs(p.state[3] - b.thetadot) < 0.2][0]
        gz = (g.state[1], *g.touchdown)
        assert symmetric(P, y, v, inside, gz).stability.spectral_radius < 1
        assert symmetric(P, y, v, outside, gz).stability.spectral_radius > 1
