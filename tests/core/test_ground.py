"""Ground heights under each leg as map inputs: exact ∂P/∂h, flat ground unchanged."""
import json
from pathlib import Path

import numpy as np
import pytest

from conftest import DEG, SCOUT2_DOUBLE_STANCE, SCOUT2_MID_FLIGHT, SLIP_STATES
from stridemap import ReturnMap, ToeStubError

REFERENCE = json.loads((Path(__file__).resolve().parents[1] / "data" / "flat_ground_reference.json").read_text())


@pytest.fixture(scope="module")
def maps():
    return {(m, c): ReturnMap(m, compiled=c) for m in ("slip", "scout2") for c in (True, False)}


CASES = [("scout2", x, u, [0.005, -0.015]) for x, u in SCOUT2_DOUBLE_STANCE[:2] + SCOUT2_MID_FLIGHT[:1]]
CASES += [("slip", x, u, [0.03]) for x, u in SLIP_STATES[:2]]


@pytest.mark.parametrize("compiled", [True, False])
@pytest.mark.parametrize("model,x,u,h", CASES)
def test_ground_jacobian_matches_finite_differences(maps, compiled, model, x, u, h):
    P = maps[(model, compiled)]
    s = P.evaluate(x, u, ground=h)
    assert s.B_ground.shape == (P.nx, P.nu)
    d = 1e-6
    for i in range(P.nu):
        e = np.zeros(P.nu)
        e[i] = d
        fd = (P.evaluate(x, u, ground=np.add(h, e), jacobian=False).next
              - P.evaluate(x, u, ground=np.subtract(h, e), jacobian=False).next) / (2 * d)
        assert np.max(np.abs(s.B_ground[:, i] - fd)) / max(1.0, np.max(np.abs(fd))) < 1e-6
    # A and B over uneven ground too
    for j in range(P.nx):
        e = np.zeros(P.nx)
        e[j] = d
        fd = (P.evaluate(np.add(x, e), u, ground=h, jacobian=False).next
              - P.evaluate(np.subtract(x, e), u, ground=h, jacobian=False).next) / (2 * d)
        assert np.max(np.abs(s.A[:, j] - fd)) / max(1.0, np.max(np.abs(fd))) < 1e-6
    assert abs(s.energy_drift) < 1e-10  # the terrain does no work: energy is conserved


def test_ground_jacobians_agree_between_integrators(maps):
    x, u = SCOUT2_DOUBLE_STANCE[0]
    a = maps[("scout2", True)].evaluate(x, u, ground=[0.005, -0.015])
    b = maps[("scout2", False)].evaluate(x, u, ground=[0.005, -0.015])
    np.testing.assert_allclose(a.B_ground, b.B_ground, rtol=0, atol=1e-8)
    np.testing.assert_allclose(a.next, b.next, rtol=0, atol=1e-10)


@pytest.mark.parametrize("model,x,u", [("scout2", *SCOUT2_DOUBLE_STANCE[1]), ("slip", *SLIP_STATES[0])])
def test_raised_ground_is_a_translation(maps, model, x, u):
    """A stride from y + h over ground at h is the flat stride from y, moved up by h."""
    P = maps[(model, True)]
    h = 0.04
    flat = P.evaluate(x, u, jacobian=False)
    up = P.evaluate(np.add(x, np.r_[h, np.zeros(P.nx - 1)]), u, ground=[h] * P.nu, jacobian=False)
    np.testing.assert_allclose(up.next[0] - h, flat.next[0], rtol=0, atol=1e-11)
    np.testing.assert_allclose(up.next[1:], flat.next[1:], rtol=0, atol=1e-10)
    assert up.x_advance == pytest.approx(flat.x_advance, abs=1e-11)
    assert up.sequence == flat.sequence


@pytest.mark.parametrize("compiled", [True, False])
def test_flat_ground_is_todays_map(maps, compiled):
    """ground=None and ground=0 give the map of before the ground input existed.

    The compiled entries of the reference were recorded again when the driver's arithmetic changed
    (reciprocals for divisions, merged subexpressions, the look-ahead step cap): the
    next apexes moved by up to 4.0e-13 and A by up to 1.2e-11, inside the tol = 1e-12
    integration error. The interpreted entries are those of before the ground input."""
    for key, r in REFERENCE.items():
        model, comp, _ = key.split("-")
        if comp != str(compiled):
            continue
        P = maps[(model, compiled)]
        s = P.evaluate(r["x"], r["u"])
        ref = np.array([float.fromhex(v) for v in r["next"]])
        # same machine and library: the same bits; elsewhere (another CPU's FMA use) to rounding
        np.testing.assert_allclose(s.next, ref, rtol=0, atol=1e-13)
        np.testing.assert_allclose(s.A.ravel(), [float.fromhex(v) for v in r["A"]], rtol=0, atol=1e-10)
        zero = P.evaluate(r["x"], r["u"], ground=np.zeros(P.nu), jacobian=False)
        assert zero.next.tobytes() == P.evaluate(r["x"], r["u"], jacobian=False).next.tobytes()


def test_ground_input_is_validated(maps):
    P = maps[("scout2", True)]
    x, u = SCOUT2_DOUBLE_STANCE[0]
    with pytest.raises(ValueError, match="one height per leg"):
        P.evaluate(x, u, ground=[0.01])
    with pytest.raises(ValueError, match="ground height under the back leg must be finite"):
        P.evaluate(x, u, ground=[float("nan"), 0])
    with pytest.raises(ValueError, match=r"within \(-l0, l0\)"):
        P.evaluate(x, u, ground=[0, 0.5])
    # the ground raised above the touchdown height at the start apex: a toe stub at once
    with pytest.raises(ToeStubError):
        P.evaluate(x, u, ground=[0.2, 0.0])
