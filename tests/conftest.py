"""Shared fixtures. The scipy peer in benchmarks/peer.py is the independent oracle."""
import os
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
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
