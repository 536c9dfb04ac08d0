"""The massive-leg hopper's return map against the independent scipy peer (tests/oracles/peer_massive.py):
next apex, event times, touchdown angle, impact losses, hip work and damper loss, energies, and A, B."""
from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

from stridemap.core.compiled import compiler_available
from stridemap import ReturnMap, get_model
from stridemap.errors import StrideError

sys.path.insert(0, str(Path(__file__).resolve().parent))
import peer_massive as peer  # noqa: E402

G22 = math.radians(22.0)
POINTS = {
    "clear": (peer.EXAMPLE_CLEAR[0], peer.EXAMPLE_CLEAR[1]),
    "at_rest": (np.array([1.3, 0.0, G22, 4.5, 0.0, 0.0]), G22),
    "swinging": (np.array([1.35, 0.03, math.radians(18.0), 4.0, 0.2, -0.5]), G22),
}
PARAMS = {"defaults": {}, "damped": {"b": 1.0}, "stance_torque": {"tau_st": -5.0}}


@pytest.fixture(scope="module")
def maps():
    return {}


def _map(maps, params):
    key = tuple(sorted(params.items()))
    if key not in maps:
        model = get_model("massive_hopper")
        maps[key] = ReturnMap(model, model.params_type(**params), compiled=compiler_available())
    return maps[key]


@pytest.mark.parametrize("pname", list(PARAMS))
@pytest.mark.parametrize("point", list(POINTS))
def test_the_stride_agrees_with_the_peer(maps, point, pname):
    x, g = POINTS[point]
    params = PARAMS[pname]
    ref = peer.stride(x, g, params)
    assert ref["fault"] is None
    s = _map(maps, params).evaluate(x, [g], jacobian=False)
    assert s.sequence == tuple(n for n, _ in ref["events"])
    scale = np.abs(ref["next"]).max()
    np.testing.assert_allclose(s.next, ref["next"], rtol=0, atol=1e-9 * scale)
    for name, t in ref["events"]:
        assert s.event_times[name] == pytest.approx(t, abs=1e-10)
    assert s.touchdown[0] == pytest.approx(ref["gamma_td"], abs=1e-10)
    for name, loss in ref["losses"].items():
        assert s.flows[f"impact_loss_{name}"] == pytest.approx(loss, rel=1e-8, abs=1e-9)
    for mine, theirs in ((s.hip_work, ref["W_hip"]), (s.damper_loss, ref["W_damp"])):
        assert mine == pytest.approx(theirs, rel=1e-8, abs=1e-9)
    assert s.energy_start == pytest.approx(ref["E_start"], rel=1e-13)
    assert s.energy_end == pytest.approx(ref["E_end"], rel=1e-11)


def test_both_fault_at_the_specs_example_point(maps):
    x, g = peer.EXAMPLE
    assert peer.stride(x, g)["fault"] == "retouch"
    with pytest.raises(StrideError, match="touched the ground again"):
        _map(maps, {}).evaluate(x, [g], jacobian=False)


@pytest.mark.parametrize("point", ["clear", pytest.param("swinging", marks=pytest.mark.slow)])
def test_A_and_B_agree_with_the_peers_central_differences(maps, point):
    x, g = POINTS[point]
    A_ref, B_ref = peer.jacobians(x, g)
    s = _map(maps, {}).evaluate(x, [g])
    assert np.abs(s.A - A_ref).max() < 1e-6 * np.abs(A_ref).max()
    assert np.abs(s.B[:, 0] - B_ref[:, 0]).max() < 1e-6 * np.abs(B_ref[:, 0]).max()


def test_a_sinking_lower_leg_is_a_re_touch_for_the_peer_and_the_engine():
    """At b = 20 N s/m the normal force reaches zero before the stop; with both contact forces
    released there the spring drives the lower leg back into the ground: both report a re-touch
    within a microsecond of each other."""
    import dataclasses
    import re
    m = get_model("massive_hopper")
    s, gamma = peer.EXAMPLE_CLEAR
    r = peer.stride(s, gamma, {"b": 20.0})
    assert r["fault"] == "retouch"
    P = ReturnMap(m, dataclasses.replace(m.default_params(), b=20.0), compiled=False)
    with pytest.raises(StrideError, match="touched the ground again before the apex") as e:
        P.evaluate(s, [gamma])
    t_engine = float(re.search(r"at t=([0-9.]+) s", str(e.value)).group(1))
    assert abs(t_engine - r["events"][-1][1]) < 1e-5 and math.isfinite(t_engine)
