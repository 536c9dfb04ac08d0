"""The biped runner (examples/templates/biped_run.py) against an independent implementation.

tests/oracles/peer_runner.py integrates the spring-mass runner of Seyfarth et al. (2002) with plain
scipy DOP853 (rtol = atol = 1e-13) and closed-form flights, written from the model's description
and sharing no code with stridemap. Checked here: the next apex, stride time and lift-off angle
(compiled and interpreted), A and B against central differences of the peer map, and a fixed
point found by stridemap at 5 m/s as a fixed point of the peer map with the peer's eigenvalue.
"""
import math
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from peer_runner import PeerRunner  # noqa: E402

from stridemap import ReturnMap, get_model  # noqa: E402
from stridemap.solvers.fixedpoint import fixed_touchdown  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
GENERATED = ROOT / "examples" / "generated" / "biped_run.py"
DEG = math.pi / 180

#: (k [N/m], gamma_td [deg], apex state (y, xdot))
STEPS = {
    "nominal": (20000.0, 22.0, [1.0, 5.0]),
    "soft": (12000.0, 25.0, [1.05, 4.0]),
    "stiff-fast": (30000.0, 18.0, [0.98, 6.0]),
    "slow-high": (20000.0, 20.0, [1.2, 2.0]),
}


@pytest.fixture(scope="module")
def model():
    return get_model(GENERATED)


@pytest.mark.parametrize("case", sorted(STEPS))
@pytest.mark.parametrize("compiled", [True, False], ids=["compiled", "erk"])
def test_steps_agree_with_the_peer(model, case, compiled):
    k, gd, x = STEPS[case]
    peer = PeerRunner(k=k)
    ps = peer.step(x, gd * DEG)
    A, B = peer.jacobians(x, gd * DEG, h=1e-5)
    s = ReturnMap(model, model.params_type(k=k), compiled=compiled).evaluate(x, [gd * DEG])
    assert s.sequence == ("right_touchdown", "right_liftoff", "apex")
    assert np.abs(s.next - ps.next).max() < 5e-12
    assert abs(s.stride_time - ps.stride_time) < 1e-11
    assert abs(s.liftoff[1] - ps.liftoff_angle) < 1e-10
    assert np.abs(s.A - A).max() < 5e-8 * max(1.0, np.abs(A).max())
    assert np.abs(s.B - B).max() < 5e-8 * max(1.0, np.abs(B).max())
    assert s.B.shape == (2, 1)


def test_a_fixed_point_at_5_m_s_is_the_peers(model):
    P = ReturnMap(model, model.params_type(), compiled=True)
    fp = fixed_touchdown(P, [22 * DEG], [1.0, 5.0], pin=("xdot", 5.0))
    peer = PeerRunner()
    assert np.abs(peer.map(fp.state, 22 * DEG) - fp.state).max() < 3e-12
    A, _ = peer.jacobians(fp.state, 22 * DEG, h=1e-5)
    ev = np.sort(np.linalg.eigvals(A).real)
    ours = np.sort(np.linalg.eigvals(fp.stride.A).real)
    assert abs(ev[1] - 1) < 1e-7 and np.abs(ev - ours).max() < 1e-7   # the energy eigenvalue, and the other
