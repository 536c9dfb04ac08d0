"""Parameter defaults and the gait table (parameter validation: tests/test_bad_input.py)."""
import pytest

from stridemap import SCOUT2_BOUND, Scout2Params


def test_defaults_and_dimensionless_inertia():
    p = Scout2Params()
    assert p.k_b == p.k_f == 7040.0
    assert p.j == pytest.approx(0.742, abs=5e-4)   # Eq. 4.12


def test_gait_table():
    assert SCOUT2_BOUND.phase_of((1, 1)) == "double_stance"
    seq = SCOUT2_BOUND.sequences["mid_flight"]
    assert SCOUT2_BOUND.phase_sequence(seq) == (
        "double_flight", "back_stance", "double_flight", "front_stance", "double_flight")
    with pytest.raises(ValueError, match="no phase"):
        SCOUT2_BOUND.phase_of((2, 0))
