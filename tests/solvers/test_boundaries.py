"""Exact stability boundaries along a family: located to 1e-10 in pitch rate, classified,
checked by independent symmetric solves on either side."""
import numpy as np
import pytest

from stridemap.solvers.boundaries import classify, radius, stability_crossings
from stridemap.solvers.continuation import symmetric_family
from stridemap.solvers.fixedpoint import symmetric


@pytest.fixture(scope="module")
def crossings(scout2):
    fam = symmetric_family(scout2, 0.35, 3.5, thetadot_max=np.radians(300))
    return fam, stability_crossings(scout2, fam)


def test_crossings_bracket_the_radius_change(crossings):
    fam, cr = crossings
    rho = np.array([radius(p.stability) for p in fam.points])
    flips = [i for i in range(1, len(rho)) if (rho[i - 1] - 1) * (rho[i] - 1) < 0]
    assert [c.index for c in cr] == flips and len(cr) == 2
    for c in cr:
        lo, hi = sorted(fam.thetadot[[c.index - 1, c.index]])
        assert lo < c.thetadot < hi and not c.error
        assert abs(c.spectral_radius - 1) < 1e-10


def test_independent_solves_straddle_each_crossing(scout2, crossings):
    _, cr = crossings
    for c in cr:
        side = []
        for dt in (-1e-9, 1e-9):
            fp = symmetric(scout2, 0.35, 3.5, c.thetadot + dt, guess=[c.state[1], *c.touchdown])
            side.append(radius(fp.stability) - 1)
            # the radius on the energy level is the spectral radius of A without the energy eigenvalue
            assert radius(fp.stability) == pytest.approx(fp.stability.spectral_radius, abs=1e-6)
        assert side[0] * side[1] < 0, (c, side)     # so |thetadot - crossing| < 1e-9 rad/s


def test_classification(crossings):
    _, cr = crossings
    assert [c.kind for c in cr] == ["fold", "neimark_sacker"]
    fold, ns = cr
    assert fold.eigenvalue.imag == 0 and fold.eigenvalue.real == pytest.approx(1, abs=1e-10)
    assert abs(ns.eigenvalue) == pytest.approx(1, abs=1e-10) and abs(ns.eigenvalue.imag) > 0.5
    assert fold.direction == -1 and ns.direction == 1     # stable between them


def test_classify_flip():
    from types import SimpleNamespace
    rep = SimpleNamespace(eigenvalues=np.array([1.0, -1.0, 0.2]), unit_index=0,
                          eigenvalues_energy_level=np.array([-1.0, 0.2]))
    assert classify(rep) == ("flip", -1.0)
