"""Tests of the independent scipy peer (tests/oracles/peer.py).

The peer is the oracle the CasADi return map is compared against, so these
tests check it against the thesis equations written out a second time (the
Appendix A vectors literally, the polar SLIP Lagrangian) and against the
physics (energy conservation, unit eigenvalue, symmetric fixed points).
"""

import ast
import sys
from pathlib import Path

import numpy as np
import pytest

BENCH = Path(__file__).resolve().parent
sys.path.insert(0, str(BENCH))

import peer  # noqa: E402

d = np.deg2rad

# Test points (SI units, k = 7040 N/m per virtual leg unless stated).
# Fig. 3.10 fixed point reached by the thesis-style plain Newton from the
# thesis guess: sequence back TD, front TD, back LO, front LO (double stance).
FIG310_TD = (d(16.0), d(12.0))
FIG310_X = np.array([0.32831744050677286, 2.972459968879286e-14, 1.4109826649490143,
                     2.5054694787715657])
# Symmetric fixed point at y = 0.35, xdot = 1, thetadot = 200 deg/s (internal
# branch): back TD, back LO, front TD, front LO (mid-stride double flight).
MF_X = np.array([0.35, 0.0, 1.0, d(200.0)])
MF_TD = (0.21026998943897826, 0.1422644126670042)
# External branch at 30 deg/s: the front leg lands first.
FRONT_FIRST_X = np.array([0.35, 0.0, 1.0, d(30.0)])
FRONT_FIRST_TD = (d(53.1607830), d(-22.7004196))

SEQ_DOUBLE_STANCE = ["back_touchdown", "front_touchdown", "back_liftoff", "front_liftoff", "apex"]
SEQ_MID_FLIGHT = ["back_touchdown", "back_liftoff", "front_touchdown", "front_liftoff", "apex"]


# ---------------------------------------------------------------------------
# Independence and equations of motion
# ---------------------------------------------------------------------------


def test_peer_does_not_import_stridemap_or_generated():
    tree = ast.parse((BENCH / "peer.py").read_text())
    mods = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            mods.update(a.name.split(".")[0] for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            mods.add((node.module or "").split(".")[0])
    assert mods <= {"__future__", "dataclasses", "typing", "numpy", "scipy"}, mods


def _appendix_a_V(s, p, xb=None, xf=None):
    """Appendix A, Eq. (A4), transcribed literally ('-10' read as '-l0')."""
    x, y, theta = s[0], s[1], s[2]
    kb, kf, L, l0, g, m = p.kb, p.kf, p.L, p.l0, p.g, p.m
    sin, cos, sqrt = np.sin, np.cos, np.sqrt
    V1, V2, V3 = 0.0, g * m, 0.0
    if xb is not None:
        xBackToe = xb
        rb = sqrt((xBackToe + L * cos(theta) - x) ** 2 + (L * sin(theta) - y) ** 2)
        V1 += -((kb * (xBackToe + L * cos(theta) - x) * (-l0 + rb)) / rb)
        V2 += -(kb * (-l0 + rb) * (L * sin(theta) - y)) / rb
        V3 += (kb * (-l0 + rb) * (-2 * L * sin(theta) * (xBackToe + L * cos(theta) - x)
                                  + 2 * L * cos(theta) * (L * sin(theta) - y))) / (2 * rb)
    if xf is not None:
        xFrontToe = xf
        rf = sqrt((xFrontToe - L * cos(theta) - x) ** 2 + (L * sin(theta) + y) ** 2)
        V1 += -((kf * (xFrontToe - L * cos(theta) - x) * (-l0 + rf)) / rf)
        V2 += (kf * (L * sin(theta) + y) * (-l0 + rf)) / rf
        V3 += (kf * (2 * L * sin(theta) * (xFrontToe - L * cos(theta) - x)
                     + 2 * L * cos(theta) * (L * sin(theta) + y)) * (-l0 + rf)) / (2 * rf)
    return np.array([V1, V2, V3])


@pytest.mark.parametrize("legs", ["back", "front", "both", "none"])
def test_scout2_rhs_matches_appendix_a(legs):
    p = peer.Scout2Params(kb=7040.0, kf=5000.0)
    rng = np.random.default_rng(3)
    for _ in range(20):
        s = np.array([rng.uniform(-0.2, 0.2), rng.uniform(0.25, 0.34), rng.uniform(-0.3, 0.3),
                      rng.uniform(-2, 2), rng.uniform(-1, 1), rng.uniform(-4, 4)])
        xb = s[0] - p.L * np.cos(s[2]) + rng.uniform(-0.1, 0.1)
        xf = s[0] + p.L * np.cos(s[2]) + rng.uniform(-0.1, 0.1)
        toes = {"none": {}, "back": {"back": xb}, "front": {"front": xf},
                "both": {"back": xb, "front": xf}}[legs]
        V = _appendix_a_V(s, p, toes.get("back"), toes.get("front"))
        qdd = -V / np.array([p.m, p.m, p.I])
        f = peer._scout2_rhs(p, toes)(0.0, s)
        np.testing.assert_allclose(f[:3], s[3:], rtol=0, atol=0)
        np.testing.assert_allclose(f[3:], qdd, rtol=1e-12, atol=1e-10)


def test_slip_rhs_matches_polar_lagrangian():
    """Cartesian stance (Eq. 2.9) against the (l, gamma) Lagrangian of Eq. (2.7)."""
    p = peer.SlipParams()
    rng = np.random.default_rng(5)
    x_toe = 0.3
    for _ in range(20):
        l, gam = rng.uniform(0.7, 1.0), rng.uniform(-0.6, 0.6)
        ldot, gdot = rng.uniform(-3, 3), rng.uniform(-8, 8)
        lddot = l * gdot**2 - p.k / p.m * (l - p.l0) - p.g * np.cos(gam)
        gddot = (-2 * ldot * gdot + p.g * np.sin(gam)) / l
        sg, cg = np.sin(gam), np.cos(gam)
        x, y = x_toe - l * sg, l * cg
        vx = -ldot * sg - l * gdot * cg
        vy = ldot * cg - l * gdot * sg
        ax = -lddot * sg - 2 * ldot * gdot * cg - l * gddot * cg + l * gdot**2 * sg
        ay = lddot * cg - 2 * ldot * gdot * sg - l * gddot * sg - l * gdot**2 * cg
        f = peer._slip_rhs(p, x_toe)(0.0, np.array([x, y, vx, vy]))
        np.testing.assert_allclose(f, [vx, vy, ax, ay], rtol=1e-12, atol=1e-9)


def test_fd_jacobian_central_differences():
    fun = lambda z: np.array([np.sin(z[0]) * z[1], z[0] ** 3 + np.exp(z[1])])
    z = np.array([0.3, -0.7])
    J = peer.fd_jacobian(fun, z, 1e-6)
    exact = np.array([[np.cos(z[0]) * z[1], np.sin(z[0])], [3 * z[0] ** 2, np.exp(z[1])]])
    np.testing.assert_allclose(J, exact, atol=1e-9)


# ---------------------------------------------------------------------------
# SLIP
# ---------------------------------------------------------------------------


def test_slip_energy_conserved_and_outputs():
    r = peer.slip_map((1.0, 7.0), d(26.0))
    assert abs(r["energy_drift"]) < 1e-9
    assert r["sequence"] == ["touchdown", "liftoff", "apex"]
    et = r["event_times"]
    assert 0 < et["touchdown"] < et["liftoff"] < et["apex"] == r["stride_time"]
    assert r["liftoff"] < 0 < r["x_advance"]
    # Raibert: below the neutral angle the SLIP accelerates and apex drops
    assert r["next"][1] > 7.0 and r["next"][0] < 1.0


def test_slip_neutral_angle():
    g = peer.slip_neutral_angle(1.0, 7.0)
    assert abs(np.rad2deg(g) - 28.86783036) < 1e-6
    r = peer.slip_map((1.0, 7.0), g)
    assert abs(r["liftoff"] + g) < 1e-9
    np.testing.assert_allclose(r["next"], (1.0, 7.0), atol=1e-10)


def test_slip_dense_trajectory():
    r = peer.slip_map((1.0, 7.0), d(26.0), dense=True)
    tr = r["trajectory"]
    assert set(tr["phase"]) == {"flight", "stance"}
    st = np.array(tr["phase"]) == "stance"
    l = np.hypot(tr["state"][st, 0] - r["x_toe"], tr["state"][st, 1])
    assert l.max() <= 1.0 + 1e-9 and l.min() < 0.95


# ---------------------------------------------------------------------------
# Scout II
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("x, td", [(FIG310_X, FIG310_TD), (MF_X, MF_TD),
                                   (FRONT_FIRST_X, FRONT_FIRST_TD)])
def test_scout2_energy_conserved(x, td):
    r = peer.scout2_map(x, td)
    assert abs(r["energy_drift"]) < 1e-9
    assert r["max_energy_drift"] < 1e-9


def test_double_stance_sequence_and_fig310_fixed_point():
    r = peer.scout2_map(FIG310_X, FIG310_TD)
    assert r["sequence"] == SEQ_DOUBLE_STANCE
    np.testing.assert_allclose(r["next"], FIG310_X, atol=1e-10)
    lb, lf = r["liftoff"]
    assert abs(FIG310_TD[0] + lf) < 1e-9 and abs(FIG310_TD[1] + lb) < 1e-9  # Eq. 3.26
    et = r["event_times"]
    assert et["back_touchdown"] < et["front_touchdown"] < et["back_liftoff"] < et["front_liftoff"]


def test_mid_stride_double_flight_sequence():
    r = peer.scout2_map(MF_X, MF_TD)
    assert r["sequence"] == SEQ_MID_FLIGHT
    # it is a symmetric fixed point of the Section 4.2 scheme
    np.testing.assert_allclose(r["next"], MF_X, atol=1e-10)
    lb, lf = r["liftoff"]
    assert abs(MF_TD[0] + lf) < 1e-9 and abs(MF_TD[1] + lb) < 1e-9
    # round-number state with the same sequence
    assert peer.scout2_map((0.35, 0.0, 1.0, d(200.0)), (d(12.0), d(8.0)))["sequence"] == SEQ_MID_FLIGHT


def test_front_leg_first_and_simultaneous_touchdown():
    r = peer.scout2_map(FRONT_FIRST_X, FRONT_FIRST_TD)
    assert r["sequence"] == ["front_touchdown", "back_touchdown", "front_liftoff",
                             "back_liftoff", "apex"]
    np.testing.assert_allclose(r["next"], FRONT_FIRST_X, atol=2e-6)
    pronk = peer.scout2_map((0.35, 0.0, 1.0, 0.0), (d(10.0), d(10.0)))
    et = pronk["event_times"]
    assert {"back_touchdown", "front_touchdown", "back_liftoff", "front_liftoff"} <= set(et)
    assert abs(et["back_touchdown"] - et["front_touchdown"]) < 1e-12
    assert abs(et["back_liftoff"] - et["front_liftoff"]) < 1e-9
    assert abs(pronk["next"][1]) < 1e-12 and abs(pronk["next"][3]) < 1e-12


def test_unit_eigenvalue_at_fixed_point():
    p = peer.Scout2Params()
    ev = peer.scout2_eigenvalues(FIG310_X, FIG310_TD, p)
    assert abs(ev["unit"] - 1.0) < 1e-5
    # energy is a left eigenvector: grad E . A = grad E
    y, th, vx, w = FIG310_X
    gE = np.array([p.m * p.g, 0.0, p.m * vx, p.I * w])
    np.testing.assert_allclose(gE @ ev["A"], gE, rtol=0, atol=1e-5 * np.linalg.norm(gE))
    assert np.abs(ev["eigenvalues"]).max() > 1.0  # unstable at this point (Sec. 4.3)


def test_dense_trajectory_phases_and_leg_lengths():
    r = peer.scout2_map(MF_X, MF_TD, dense=True)
    tr = r["trajectory"]
    ph = tr["phase"]
    runs = [q for i, q in enumerate(ph) if i == 0 or ph[i - 1] != q]
    assert runs == ["double_flight", "back_stance", "double_flight", "front_stance", "double_flight"]
    assert tr["lb"].max() <= 0.323 + 1e-9 and tr["lf"].max() <= 0.323 + 1e-9
    assert tr["state"].shape[1] == 6 and tr["t"][-1] == pytest.approx(r["stride_time"])


def test_params_as_mapping():
    a = peer.scout2_map(FIG310_X, FIG310_TD, {"kb": 7040.0, "kf": 7040.0})
    b = peer.scout2_map(FIG310_X, FIG310_TD, peer.Scout2Params.per_physical_leg())
    assert a["next"] == b["next"]
    with pytest.raises(TypeError):
        peer.scout2_map(FIG310_X, FIG310_TD, {"k": 1.0})


# ---------------------------------------------------------------------------
# Failures
# ---------------------------------------------------------------------------


def test_errors():
    with pytest.raises(peer.ToeStubError):
        peer.slip_map((0.9, 7.0), d(10.0))  # apex below l0 cos(10 deg)
    with pytest.raises(peer.ToeStubError):
        peer.scout2_map((0.30, 0.0, 1.0, d(60.0)), (d(17.0), d(4.0)))
    with pytest.raises(peer.ToeStubError):  # pitched: back hip below its touchdown height
        peer.scout2_map((0.33, 0.2, 1.0, 0.0), (d(10.0), d(10.0)))
    with pytest.raises(peer.NoApexError):
        peer.scout2_map((0.33, 0.0, 0.2, 0.0), (d(-30.0), d(-30.0)))
    with pytest.raises(peer.NoApexError):
        peer.slip_map((1.0, 1.0), d(-20.0))
    with pytest.raises(peer.GroundContactError):
        peer.scout2_map((0.35, 0.0, 1.0, d(60.0)), (d(17.0), d(4.0)), {"kb": 300.0, "kf": 300.0})
    with pytest.raises(peer.GroundContactError):
        peer.slip_map((1.0, 2.0), d(15.0), {"k": 500.0})
    with pytest.raises(peer.NoTouchdownError):
        peer.scout2_map((0.35, 0.0, 1.0, d(60.0)), (d(17.0), d(4.0)), t_max=0.01)
    with pytest.raises(peer.NoLiftoffError):
        peer.scout2_map((0.35, 0.0, 1.0, d(60.0)), (d(17.0), d(4.0)), t_max=0.1)
    with pytest.raises(peer.LegTensionError):  # toe behind at 7 m/s: the leg would pull
        peer.slip_map((1.0, 7.0), d(-20.0))
    assert issubclass(peer.ToeStubError, peer.PeerError)


# ---------------------------------------------------------------------------
# Searches (slower)
# ---------------------------------------------------------------------------


@pytest.mark.slow
def test_newton_fixed_touchdown_minnorm_from_thesis_guess():
    r = peer.newton_fixed_touchdown([0.38, 0.0, 1.4, d(120.0)], FIG310_TD, peer.Scout2Params())
    assert r["converged"] and r["residual"] < 1e-12
    np.testing.assert_allclose(r["x"], [0.3197238561, 0.0, 1.3795036608, 2.0984738693], atol=1e-8)
    assert r["sequence"] == SEQ_DOUBLE_STANCE
    assert r["nfev"] >= 9 * r["iterations"] + 1  # 1 nominal + 8 FD maps per iteration


@pytest.mark.slow
def test_thesis_plain_newton_and_stiffness_convention():
    guess = [0.38, 0.0, 1.4, d(120.0)]
    r = peer.newton_fixed_touchdown(guess, FIG310_TD, peer.Scout2Params.per_physical_leg(),
                                    method="plain", line_search=False)
    assert r["converged"]
    # lands on the 7040 N/m family close to the thesis (0.32, 0, 1.42, 143.75 deg/s)
    assert abs(np.rad2deg(r["x"][3]) - 143.75) < 2.0 and abs(r["x"][2] - 1.42) < 0.02
    fam = peer.fixed_point_at_pitch_rate(d(143.75), FIG310_TD, (0.33, 0.0, 1.41))
    assert fam["converged"]
    np.testing.assert_allclose(fam["x"][:3], [0.3284039783, 0.0, 1.4111893641], atol=1e-8)
    soft = peer.newton_fixed_touchdown(guess, FIG310_TD, peer.Scout2Params.per_virtual_leg())
    assert not soft["converged"]


@pytest.mark.slow
def test_slip_open_loop_convergence():
    h = peer.slip_iterate((1.0, 7.0), d(26.0), 60)
    assert abs(h[-1, 1] - 7.1018663690) < 1e-8
    assert np.abs(h[-1] - h[-2]).max() < 1e-10


@pytest.mark.slow
def test_newton_symmetric_internal_branch():
    r = peer.newton_symmetric(0.35, 1.0, d(60.0), (0.0, d(17.0), d(4.0)), peer.Scout2Params())
    assert r["converged"]
    np.testing.assert_allclose(np.rad2deg(r["touchdown"]), [17.1841936, 3.6357671], atol=1e-6)
    assert abs(r["theta"]) < 1e-10
    assert max(map(abs, r["fixed_check"])) < 1e-10  # Eq. 4.5 holds too
    assert r["sequence"] == SEQ_DOUBLE_STANCE


# ---------------------------------------------------------------------------
# Coinciding events, against stridemap
# ---------------------------------------------------------------------------

# theta = thetadot = 0 and equal touchdown angles: the two hips are at the same height to the
# last bit, so both touchdowns coincide exactly, and with equal stiffnesses (a pronk) both
# lift-offs too; with kb != kf only the touchdowns coincide.
COINCIDING = [
    ((0.33, 0.0, 0.2, 0.0), (d(-30.0), d(-30.0)), None),  # lift-off while descending: no apex
    ((0.35, 0.0, 1.0, 0.0), (d(10.0), d(10.0)), None),
    ((0.34, 0.0, 0.5, 0.0), (0.0, 0.0), None),
    ((0.35, 0.0, 2.0, 0.0), (d(18.0), d(18.0)), None),
    ((0.35, 0.0, 1.0, 0.0), (d(10.0), d(10.0)), (7040.0, 5000.0)),
    ((0.35, 0.0, 1.0, 0.0), (d(12.0), d(12.0)), (5000.0, 7040.0)),
]
COINCIDING_IDS = ["descending-pronk", "pronk", "pronk-vertical-legs", "fast-pronk",
                  "stiff-back", "stiff-front"]


def _peer_params(k):
    return None if k is None else {"kb": k[0], "kf": k[1]}


def _outcome(call):
    """("ok", result) or (the error class name, None)."""
    try:
        return "ok", call()
    except Exception as exc:  # a peer.PeerError or a stridemap StrideError
        return type(exc).__name__, None


@pytest.fixture
def located(monkeypatch):
    """Run the peer with its event list in either order; returns ``run(reverse, *args)`` and the
    names of the events the integrator stopped at (``hits``).  solve_ivp reports only the first
    of two terminal events with the same root, in list order, so reversing the list makes it
    locate the front leg's event where the back leg's is located otherwise."""
    orig = peer._integrate
    hits = []

    def run(reverse, *args, **kw):
        def integrate(rhs, t0, s0, t_end, events, rtol, atol, dense):
            sol, hit = orig(rhs, t0, s0, t_end, events[::-1] if reverse else events, rtol, atol, dense)
            hits.extend(hit)
            return sol, hit
        hits.clear()
        monkeypatch.setattr(peer, "_integrate", integrate)
        try:
            return _outcome(lambda: peer.scout2_map(*args, **kw))
        finally:
            monkeypatch.setattr(peer, "_integrate", orig)

    return run, hits


@pytest.mark.parametrize("x, td, k", COINCIDING, ids=COINCIDING_IDS)
def test_coinciding_events_whichever_is_located(x, td, k, located):
    run, hits = located
    kind, r = run(False, x, td, _peer_params(k))
    assert hits[0] == "back_touchdown"
    kind_rev, r_rev = run(True, x, td, _peer_params(k))
    assert hits[0] == "front_touchdown"
    assert kind == kind_rev
    if kind != "ok":
        return
    assert r["sequence"] == r_rev["sequence"]
    assert r["sequence"][:2] == ["back_touchdown", "front_touchdown"]  # ties in leg order
    np.testing.assert_allclose(r["next"], r_rev["next"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(r["liftoff"], r_rev["liftoff"], rtol=0, atol=1e-12)
    for name, t in r["event_times"].items():
        assert abs(r_rev["event_times"][name] - t) < 1e-12, name
    et = r["event_times"]
    assert abs(et["back_touchdown"] - et["front_touchdown"]) < 1e-12
    if k is None:  # the pronk: the lift-offs coincide too, and the pitch stays zero
        assert abs(et["back_liftoff"] - et["front_liftoff"]) < 1e-12
        assert abs(r["next"][1]) < 1e-12 and abs(r["next"][3]) < 1e-12


@pytest.fixture(scope="module")
def stridemaps():
    """stridemap's return maps (compiled DOP853 and the interpreted erk path) by stiffnesses."""
    from stridemap import ReturnMap
    from stridemap.core.params import Scout2Params
    cache = {}

    def get(k, compiled):
        key = (k, compiled)
        if key not in cache:
            params = None if k is None else Scout2Params(k_b=k[0], k_f=k[1])
            cache[key] = ReturnMap("scout2", params, compiled=compiled)
        return cache[key]

    return get


def _agree(ref_kind, ref, ours_kind, ours):
    assert ref_kind == ours_kind
    if ref_kind == "ok":
        assert tuple(ref["sequence"]) == ours.sequence
        assert np.max(np.abs(np.asarray(ref["next"]) - ours.next)) < 1e-9
        assert np.max(np.abs(np.asarray(ref["liftoff"]) - ours.liftoff)) < 1e-9
        for name, t in ours.event_times.items():
            assert abs(ref["event_times"][name] - t) < 1e-9, name


@pytest.mark.parametrize("compiled", [True, False], ids=["compiled", "erk"])
@pytest.mark.parametrize("x, td, k", COINCIDING, ids=COINCIDING_IDS)
def test_coinciding_events_agree_with_stridemap(x, td, k, compiled, stridemaps, located):
    run, _ = located
    ours_kind, ours = _outcome(lambda: stridemaps(k, compiled).evaluate(list(x), list(td), jacobian=False))
    for reverse in (False, True):
        _agree(*run(reverse, x, td, _peer_params(k)), ours_kind, ours)


def test_front_touchdown_at_back_liftoff_agrees_with_stridemap(stridemaps, located):
    """Front touchdown and back lift-off made to coincide (to rounding) by bisection in the
    front touchdown angle: the internal-branch sequence switch of docs/peer_findings.md."""
    from scipy.optimize import brentq

    x, gb = (0.35, 0.0, 1.0, d(164.7625)), d(13.71994)

    def gap(gf):
        et = peer.scout2_map(x, (gb, gf))["event_times"]
        return et["front_touchdown"] - et["back_liftoff"]

    assert gap(d(5.8)) < 0 < gap(d(5.9))
    gf = brentq(gap, d(5.8), d(5.9), xtol=1e-15, rtol=4 * np.finfo(float).eps)
    assert abs(gap(gf)) < 1e-12
    run, _ = located
    for compiled in (True, False):
        ours = stridemaps(None, compiled).evaluate(list(x), [gb, gf], jacobian=False)
        for reverse in (False, True):
            kind, ref = run(reverse, x, (gb, gf))
            assert kind == "ok"
            assert np.max(np.abs(np.asarray(ref["next"]) - ours.next)) < 1e-9
            assert np.max(np.abs(np.asarray(ref["liftoff"]) - ours.liftoff)) < 1e-9
            for name, t in ours.event_times.items():
                assert abs(ref["event_times"][name] - t) < 1e-9, name
