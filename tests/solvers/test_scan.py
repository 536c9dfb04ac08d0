"""solvers.scan: every fixed point on a pinned level, checked against a dense scan done here."""
import math

import numpy as np
import pytest

from stridemap import ReturnMap
from stridemap.errors import StrideError
from stridemap.solvers.fixedpoint import NoFixedPointError, check_pin, fixed_touchdown
from stridemap.solvers.scan import level_line, scan_level


@pytest.fixture(scope="module")
def P():
    return ReturnMap("slip")


def dense_roots(P, angle, E, n=1500):
    """Independent count of the SLIP fixed points on the energy level E: y' − y changes sign with
    the forward speed kept positive, on a dense grid of heights (ẋ from E = m g y + m ẋ²/2)."""
    p = P.params
    top = E / (p.m * p.g)
    ys = np.linspace(p.l0 * math.cos(angle) + 1e-9, top * (1 - 1e-9), n)
    f, back = [], []
    for y in ys:
        xd = math.sqrt(2 * (E - p.m * p.g * y) / p.m)
        try:
            s = P.evaluate([y, xd], [angle], jacobian=False)
            f.append(s.next[0] - y)
            back.append(s.next[1] < 0)
        except StrideError:
            f.append(np.nan)
            back.append(False)
    f = np.array(f)
    return [0.5 * (ys[k] + ys[k + 1]) for k in range(n - 1)
            if np.isfinite(f[k]) and np.isfinite(f[k + 1]) and f[k] * f[k + 1] < 0 and not back[k] and not back[k + 1]]


@pytest.mark.parametrize("deg", [20.0, 22.0, 26.0])
def test_scan_finds_every_fixed_point_on_the_level(P, deg):
    E = P.energy([1.0, 5.0])
    u = math.radians(deg)
    sc = scan_level(P, [u], ("energy", E), [1.0, 5.0])
    roots = dense_roots(P, u, E)
    assert len(sc.points) == len(roots)
    for fp, y in zip(sc.points, roots):
        assert fp.full_residual < 1e-10 and abs(fp.energy - E) < 1e-9 * E
        assert abs(fp.state[0] - y) < 2 * E / (P.params.m * P.params.g) / 1500
    assert list(sc.points) == sorted(sc.points, key=lambda fp: fp.state[0])
    assert sc.coordinate == "y" and sc.solved == "xdot"


def test_scan_on_a_state_level(P):
    sc = scan_level(P, [math.radians(22.0)], ("xdot", 5.0), [1.0, 5.0])
    assert sc.points and all(fp.state[1] == pytest.approx(5.0, abs=1e-11) for fp in sc.points)
    assert sc.solved is None and sc.bounds == (0.2, 2.0)


def test_level_line_keeps_the_pin(P):
    E = 1500.0
    _, solved, x_of, top = level_line(P, ("energy", E), [1.0, 5.0])
    assert solved == "xdot" and top == pytest.approx(E / (80 * 9.81))
    for y in (0.5, 1.0, 1.5):
        assert P.energy(x_of(y)) == pytest.approx(E, rel=1e-14)
    assert x_of(top * 1.01) is None


def test_bad_pins_and_bounds(P):
    with pytest.raises(ValueError, match="unknown pin"):
        scan_level(P, [0.4], ("z", 1.0))
    with pytest.raises(ValueError, match="must be > 0"):
        check_pin(P, ("energy", -1.0))
    with pytest.raises(ValueError, match="lo < hi"):
        scan_level(P, [0.4], ("energy", 1500.0), bounds=(1.0, 0.5))
    with pytest.raises(ValueError, match="pinned state"):
        scan_level(P, [0.4], ("y", 1.0), coordinate="y")


def test_no_fixed_point_error_is_a_no_convergence_error():
    from stridemap.errors import NoConvergenceError
    exc = NoFixedPointError("none on the level")
    assert isinstance(exc, NoConvergenceError) and str(exc) == "no fixed point: none on the level"


def test_scan_at_a_section_other_than_the_apex():
    """The walker's section (vertical stance leg, state y, xdot, ydot): the line keeps ydot at the
    guess; where the section state is inadmissible (the stance leg not compressed) f is undefined."""
    W = ReturnMap("biped_walk")
    u = [math.radians(21.0)]
    sc = scan_level(W, u, ("energy", W.energy([0.97, 1.116, 0.0])), [0.97, 1.116, 0.0])
    direct = fixed_touchdown(W, u, [0.97, 1.116, 0.0], pin=("energy", W.energy([0.97, 1.116, 0.0])))
    assert len(sc.points) == 1 and np.abs(sc.points[0].state - direct.state).max() < 1e-9
    assert np.isnan(sc.values).any()
