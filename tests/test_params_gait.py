"""Parameter validation and the gait table."""
import math

import pytest

from stridemap import SCOUT2_BOUND, Scout2Params, SlipParams, get_model


@pytest.mark.parametrize("field,value,msg", [
    ("m", 0.0, "'m' must be > 0"), ("I", -1.0, "'I' must be > 0"), ("l0", 0.0, "'l0' must be > 0"),
    ("k_b", -5.0, "'k_b' must be > 0"), ("g", 0.0, "'g' must be > 0"), ("b", -0.1, "'b' must be >= 0"),
    ("L", math.nan, "'L' must be finite"), ("k_f", math.inf, "'k_f' must be finite"),
])
def test_scout2_params_validated(field, value, msg):
    with pytest.raises(ValueError, match=msg):
        Scout2Params(**{field: value})


def test_slip_params_validated():
    with pytest.raises(ValueError, match="'k' must be > 0"):
        SlipParams(k=0)
    with pytest.raises(ValueError, match="unknown parameter.*valid names"):
        SlipParams().replace(kk=1.0)


def test_defaults_and_dimensionless_inertia():
    p = Scout2Params()
    assert p.k_b == p.k_f == 7040.0
    assert p.j == pytest.approx(0.742, abs=5e-4)   # Eq. 4.12


def test_unknown_model_lists_valid_ones():
    with pytest.raises(ValueError, match="valid models: slip, scout2"):
        get_model("hexapod")


def test_gait_table():
    assert SCOUT2_BOUND.phase_of((1, 1)) == "double_stance"
    seq = SCOUT2_BOUND.sequences["mid_flight"]
    assert SCOUT2_BOUND.phase_sequence(seq) == (
        "double_flight", "back_stance", "double_flight", "front_stance", "double_flight")
    with pytest.raises(ValueError, match="no phase"):
        SCOUT2_BOUND.phase_of((2, 0))
