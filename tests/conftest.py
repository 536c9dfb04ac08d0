"""Shared fixtures, and how the suite is split between pytest-xdist workers.

The independent oracles (scipy peers) are in tests/oracles/.

``make test`` runs the suite on pytest-xdist workers (``-n auto --dist loadgroup``). A module
with a module-scoped fixture (a map, a fixed point, a cluster, a directory of figures) runs on
one worker, so each such fixture is built once, as in a serial run; the tests of every other
module are spread one by one. On the workers, the modules that hold slow tests are handed
out first (whole, in their own order), so that the long ones do not come last.
"""
import os
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "oracles"))  # the independent oracles: peer.py, peer_walker.py
os.environ.setdefault("MPLBACKEND", "Agg")

from stridemap import ReturnMap  # noqa: E402

DEG = np.pi / 180.0

#: Test strides of each Scout II event sequence (found by continuation at y = 0.35 m).
SCOUT2_DOUBLE_STANCE = [
    ([0.32, 0.0, 1.42, 143.75 * DEG], [16 * DEG, 12 * DEG]),
    ([0.36, 0.01, 2.2, 1.9], [22 * DEG, 17 * DEG]),
    ([0.35, 0.0, 3.0, 120 * DEG], [27.05 * DEG, 22.1 * DEG]),
]
SCOUT2_MID_FLIGHT = [
    ([0.35, 0.0, 1.0, 177.0 * DEG], [13.07 * DEG, 6.72 * DEG]),
    ([0.35, 0.0, 3.0, 180.0 * DEG], [26.35 * DEG, 23.5 * DEG]),
]
SLIP_STATES = [([1.0, 7.0], [26 * DEG]), ([1.0, 5.0], [22 * DEG]), ([0.95, 6.0], [28 * DEG])]


@pytest.fixture(scope="session")
def scout2():
    return ReturnMap("scout2")


@pytest.fixture(scope="session")
def slip():
    return ReturnMap("slip")


@pytest.fixture(scope="session")
def peer():
    import peer as _peer
    return _peer


#: LQR weights of the closed-loop Fig. 3.10 bound (Bryson: 2 cm, 0.05 m/s, 0.2 rad/s; 5 deg)
Q_FIG310 = np.diag([1 / 0.02 ** 2, 1 / 0.05 ** 2, 1 / 0.2 ** 2])
R_FIG310 = np.eye(2) / (5 * DEG) ** 2


@pytest.fixture(scope="module")
def fig310(scout2):
    """The Fig. 3.10 fixed point from the thesis's guess."""
    from stridemap.solvers.fixedpoint import fixed_touchdown
    return fixed_touchdown(scout2, [16 * DEG, 12 * DEG], [0.38, 0, 1.4, 2.0944])


@pytest.fixture(scope="module")
def ctrl(scout2, fig310):
    """LQR at the Fig. 3.10 point with Q_FIG310, R_FIG310."""
    from stridemap.control import lqr
    return lqr(scout2, fig310.state, fig310.touchdown, Q=Q_FIG310, R=R_FIG310)


def _module_scoped(item) -> bool:
    """Whether the test uses a module-scoped fixture (its own module's or this file's)."""
    info = getattr(item, "_fixtureinfo", None)
    return info is not None and any(defs and defs[-1].scope == "module" for defs in info.name2fixturedefs.values())


def _test_file(item) -> str:
    return item.nodeid.split("::", 1)[0]


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(config, items):
    """Keep modules with module-scoped fixtures on one xdist worker; on the workers, slow modules first."""
    grouped = {_test_file(item) for item in items if _module_scoped(item)}
    for item in items:
        if _test_file(item) in grouped:
            item.add_marker(pytest.mark.xdist_group(_test_file(item)))
    if hasattr(config, "workerinput"):      # an xdist worker: every worker sorts alike (a stable sort)
        slow = {_test_file(item) for item in items if item.get_closest_marker("slow")}
        items.sort(key=lambda item: _test_file(item) not in slow)


def central(P, x, u, h=1e-6):
    """(A, B) of the map ``P`` at (x, u) by central differences with the step h in every variable
    (the tests' independent check of the exact Jacobians)."""
    x, u = np.asarray(x, float), np.asarray(u, float)
    nx, nu = len(x), len(u)
    J = np.zeros((nx, nx + nu))
    for j in range(nx + nu):
        e = np.zeros(nx + nu)
        e[j] = h
        J[:, j] = (P(x + e[:nx], u + e[nx:]) - P(x - e[:nx], u - e[nx:])) / (2 * h)
    return J[:, :nx], J[:, nx:]
