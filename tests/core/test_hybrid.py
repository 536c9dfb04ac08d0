"""Hybrid system: exact Jacobians where events of different legs coincide.

The legs' events are independent (each touchdown depends on its own hip, each lift-off on its
own leg length), so the map is smooth across an exact coincidence and A, B, the lift-off and
time Jacobians there must equal the one-sided derivatives from either side. The coinciding
event is applied inside the first one's transition (``COINCIDENT_TIME``); it must keep its own
event-time (saltation) term. Checked in both integrators against second-order one-sided
finite differences on both sides of the coincidence.
"""
import numpy as np
import pytest
from scipy.optimize import brentq

from conftest import DEG
from stridemap import ReturnMap
from stridemap.solvers.fixedpoint import symmetric

H = 1e-5  # one-sided second-order differences: truncation ~1e-10, rounding ~1e-7


@pytest.fixture(scope="module")
def maps():
    return {"compiled": ReturnMap("scout2"), "interpreted": ReturnMap("scout2", compiled=False)}


def _outputs(P, w):
    s = P.evaluate(w[:4], w[4:], jacobian=False)
    return np.concatenate([s.next, s.liftoff, [s.x_advance, s.stride_time]])


def _exact(P, w):
    s = P.evaluate(w[:4], w[4:])
    return (np.vstack([np.hstack([s.A, s.B]), np.hstack([s.dliftoff_dx, s.dliftoff_du]),
                       np.hstack([s.dtimes_dx, s.dtimes_du])]), s)


def _one_sided(P, w, side):
    """(-3 f(w) + 4 f(w + s h e_k) - f(w + 2 s h e_k)) / (2 s h) for every input k."""
    f0 = _outputs(P, w)
    cols = []
    for k in range(w.size):
        e = np.zeros_like(w)
        e[k] = side * H
        cols.append((-3 * f0 + 4 * _outputs(P, w + e) - _outputs(P, w + 2 * e)) / (2 * side * H))
    return np.column_stack(cols)


def _coincidence(P, x, u, first, second, lo, hi):
    """The pitch rate in [lo, hi] at which events ``first`` and ``second`` happen together."""
    def gap(th):
        t = P.evaluate([x[0], x[1], x[2], th], u, jacobian=False).event_times
        return t[first] - t[second]
    th = brentq(gap, lo, hi, xtol=1e-15, rtol=1e-15)
    return np.array([x[0], x[1], x[2], th, *u])


def _pronk():
    fp = symmetric(ReturnMap("scout2"), 0.35, 1.0, 0.0)
    return np.concatenate([fp.state, fp.touchdown])


#: exactly coinciding events of different legs: label -> (input w = (x, u), the coinciding pairs)
CASES = {
    # θ̇ = 0 pronk: both touchdowns together, then both lift-offs together
    "both_touchdowns_and_liftoffs": (
        lambda P: _pronk(), [("back_touchdown", "front_touchdown"), ("back_liftoff", "front_liftoff")]),
    # the example: front touchdown with back lift-off
    "front_touchdown_back_liftoff": (
        lambda P: _coincidence(P, [0.35, 0.0, 1.0], [0.2444239062699843, 0.09558860412576324],
                               "front_touchdown", "back_liftoff", 2.6, 3.2),
        [("front_touchdown", "back_liftoff")]),
    # nose-down pitch: back touchdown with front lift-off
    "back_touchdown_front_liftoff": (
        lambda P: _coincidence(P, [0.35, 0.0, 1.0], [0.0956, 0.2444], "back_touchdown",
                               "front_liftoff", -3.0, -2.75),
        [("back_touchdown", "front_liftoff")]),
}


@pytest.mark.parametrize("integrator", ["compiled", "interpreted"])
@pytest.mark.parametrize("case", sorted(CASES))
def test_jacobians_exact_at_coinciding_events(maps, integrator, case):
    P = maps[integrator]
    build, pairs = CASES[case]
    w = build(maps["compiled"])
    J, s = _exact(P, w)
    for a, b in pairs:
        assert abs(s.event_times[a] - s.event_times[b]) < 1e-12, (a, b, s.event_times)
    if integrator == "compiled":
        # each coincidence took the whole transition's Jacobian, with the cascade (the driver
        # takes the event's alone only where no other event coincides)
        assert P.integrator_stats(w[:4], w[4:])["cascaded_transitions"] == len(pairs)
    scale = np.maximum(1.0, np.abs(J))
    for side in (+1, -1):
        J_fd = _one_sided(P, w, side)
        assert np.max(np.abs(J - J_fd) / scale) < 2e-5, (case, side, np.abs(J - J_fd).max())


def test_compiled_and_interpreted_agree_at_front_touchdown_back_liftoff(maps):
    """A reported case: the compiled map once raised a spurious ExtraTouchdownError here."""
    x = [0.35, 7.825945498496902e-15, 1.0, 2.8889608073876167]
    u = [0.2444239062699843, 0.09558860412576324]
    a, b = maps["compiled"].evaluate(x, u), maps["interpreted"].evaluate(x, u)
    assert a.sequence[-1] == b.sequence[-1] == "apex"
    assert set(a.sequence) == set(b.sequence)
    np.testing.assert_allclose(a.next, b.next, rtol=0, atol=1e-10)
    np.testing.assert_allclose(a.A, b.A, rtol=0, atol=1e-8)
    np.testing.assert_allclose(a.B, b.B, rtol=0, atol=1e-8)


def test_pronk_spectral_radius_is_the_limit_of_bounding(maps):
    """θ̇ = 0 gives the same eigenvalues as θ̇ → 0 (was 3.16 against 5.73)."""
    P = maps["compiled"]
    at0 = symmetric(P, 0.35, 1.0, 0.0)
    near = symmetric(P, 0.35, 1.0, 1e-3 * DEG)
    assert abs(at0.stability.spectral_radius - near.stability.spectral_radius) < 1e-4
    assert at0.stability.spectral_radius == pytest.approx(5.7304, abs=1e-4)


def test_pronk_at_1_9_mps_is_unstable(maps):
    """Reported 'stable' before (the lost event-time term), spectral radius is about 5.03."""
    fp = symmetric(maps["compiled"], 0.3075, 1.9, 0.0)
    assert fp.stability.spectral_radius == pytest.approx(5.0275, abs=1e-3)
    assert not fp.stability.stable


# -- events that start and end within one step ---------------------------
SHORT_STANCES = [
    # (model, x, u, error class, the leg's lift-off, upper bound of its time [s])
    ("slip", [np.cos(1e-6) + 1e-12, 5.0], [1e-6], "NoApexError", "liftoff", 2e-6),
    ("scout2", [0.322999998386, 0.0, 2.0, 0.0], [1e-4, 12 * DEG], "ExtraTouchdownError", "back_liftoff", 2e-4),
]


@pytest.mark.parametrize("model,x,u,error,liftoff,t_max", SHORT_STANCES)
def test_a_stance_shorter_than_a_step_is_resolved(model, x, u, error, liftoff, t_max):
    """Lift-off ~1e-6 s after touchdown: was reported at the end of a 0.014 s step (compiled SLIP)
    and at 0.038 s (interpreted Scout II); both integrators must find it and agree."""
    times = []
    for compiled in (True, False):
        with pytest.raises(Exception) as ei:
            ReturnMap(model, compiled=compiled).evaluate(x, u, jacobian=False)
        assert type(ei.value).__name__ == error
        t = dict(ei.value.events)
        assert t[liftoff] < t_max, (compiled, ei.value.events)
        times.append(t[liftoff])
    # the lift-off indicator moves at ~1e-5 m/s here, so its time is defined to ~1e-7 s only
    assert times[0] == pytest.approx(times[1], abs=1e-9)


#: docs/reproduction.md's branch-search grid points where a lifted-off leg dips below its
#: touchdown height inside one step (erk used to miss the re-touch the DOP853 driver found)
RETOUCH_DIPS = [([0.35, 0.0, 1.0, 210 * DEG], [15 * DEG, 35 * DEG]),
                ([0.35, 0.0, 3.5, 270 * DEG], [30 * DEG, 45 * DEG])]


@pytest.mark.parametrize("x,u", RETOUCH_DIPS)
def test_both_integrators_report_the_same_retouch(x, u):
    from stridemap import ExtraTouchdownError
    faults = []
    for compiled in (True, False):
        with pytest.raises(ExtraTouchdownError) as ei:
            ReturnMap("scout2", compiled=compiled).evaluate(x, u, jacobian=False)
        faults.append(ei.value)
    assert [n for n, _ in faults[0].events] == [n for n, _ in faults[1].events]
    assert faults[0].time == pytest.approx(faults[1].time, abs=1e-9)


def test_a_hip_lowest_point_below_the_touchdown_height_is_refused_by_erk():
    """erk sees crossings only at its step ends; a hip that dipped below its touchdown height
    and rose again within one step is caught at the hip's lowest point (turning-point event)
    and refused, since the touchdown time cannot be located (FAULT_GRAZE)."""
    from stridemap.core.hybrid import FAULT_GRAZE, FAULT_RETOUCH, HybridSystem
    from stridemap.core.model import get_model
    model = get_model("scout2")
    hs = HybridSystem(model, turning_points=True)
    P = ReturnMap("scout2", compiled=False)
    pv = P._pv
    turn = [k for k, e in enumerate(hs.events) if e.kind == "turn" and e.leg == 0][0]
    z = hs.initial_vector([0.35, 0.0, 1.0, 0.0], pv)
    u = np.array([10 * DEG, 10 * DEG])
    p = np.concatenate([u, np.zeros(2), pv])  # touchdown angles, flat ground, parameters
    z[hs.index["rising0"]] = 0           # the back hip was descending ...
    for y, expect in ((0.1, FAULT_GRAZE), (0.35, 0)):   # ... and turns below / above l0 cos γ
        z[1] = y
        post = np.asarray(hs.transition(turn, 0, z, [], p, [])[0]).ravel()
        assert post[hs.index["fault"]] == expect
        assert post[hs.index["done"]] == (1 if expect else 0)
        assert post[hs.index["rising0"]] == 1
    # the same for a lifted-off leg: a re-touch
    z[hs.index["mode0"]] = 2
    z[hs.index["gamma_lo0"]] = -10 * DEG
    z[1] = 0.1
    post = np.asarray(hs.transition(turn, 0, z, [], p, [])[0]).ravel()
    assert post[hs.index["fault"]] == FAULT_RETOUCH + 0
    # and the map reports FAULT_GRAZE as a clear IntegrationError
    from stridemap.errors import IntegrationError
    D = np.array([0, 0, 1, FAULT_GRAZE, 0.05])
    with pytest.raises(IntegrationError, match="stepped over a grazing touchdown.*compiled"):
        P._diagnose(np.zeros(P.layout.ny), D, [])


# -- found by review: events that coincide with turning points or sit at the resolution limit ---
@pytest.mark.parametrize("thetadot", [0.0, 1e-13, 1e-12, 1e-11])
def test_pronk_apex_found_by_both_integrators(maps, thetadot):
    """θ̇ ≈ 0: the hips' highest points coincide with the apex (erk lost the apex, 28 % of pronks)."""
    x, u = [0.35, 0.0, 1.0, thetadot], np.deg2rad([15, 15])
    a = maps["compiled"].evaluate(x, u, jacobian=False)
    b = maps["interpreted"].evaluate(x, u, jacobian=False)
    assert a.sequence[-1] == b.sequence[-1] == "apex"
    np.testing.assert_allclose(a.next, b.next, rtol=0, atol=1e-10)
    assert a.stride_time == pytest.approx(b.stride_time, abs=1e-9)


def test_random_pronks_agree_between_integrators(maps):
    rng = np.random.default_rng(7)
    for _ in range(30):
        x = [rng.uniform(0.3, 0.4), 0.0, rng.uniform(0.5, 3.0), 0.0]
        g = rng.uniform(0.0, np.deg2rad(30))
        out = []
        for P in (maps["compiled"], maps["interpreted"]):
            try:
                out.append(("apex", P.evaluate(x, [g, g], jacobian=False).next))
            except Exception as exc:  # a stride error is an outcome too
                out.append((type(exc).__name__, None))
        assert out[0][0] == out[1][0], (x, g, out)
        if out[0][0] == "apex":
            np.testing.assert_allclose(out[0][1], out[1][1], rtol=0, atol=1e-9)


@pytest.mark.parametrize("xdot", [6.7248593891177055, 6.72485938911775, 6.72485938911778])
def test_liftoff_at_the_apex_is_not_a_step_underflow(xdot):
    """SLIP lift-off an instant before the apex (flight of ~1e-14 s): the compiled step cap used to
    fall below 10 ulp (IntegrationError); erk lost the apex."""
    a = ReturnMap("slip").evaluate([1.0, xdot], [np.deg2rad(20)], jacobian=False)
    b = ReturnMap("slip", compiled=False).evaluate([1.0, xdot], [np.deg2rad(20)], jacobian=False)
    assert a.sequence == b.sequence == ("touchdown", "liftoff", "apex")
    np.testing.assert_allclose(a.next, b.next, rtol=0, atol=1e-9)


@pytest.mark.parametrize("y", [1.0477246953480255, 1.047724700085994, 1.0477246955059563])
def test_stances_below_the_resolution_of_the_leg_length(y):
    """Touchdown at l̇ ≈ −1e-14 … −3e-8 m/s: compression below rounding; erk held the leg in
    stance under tension (GroundContactError 0.27 s later) or lost the compression event."""
    from stridemap import NoApexError
    for compiled in (True, False):
        with pytest.raises(NoApexError) as ei:
            ReturnMap("slip", compiled=compiled).evaluate([y, 4.0], [-0.3490658503988659], jacobian=False)
        assert [n for n, _ in ei.value.events] == ["touchdown", "liftoff"]


def test_integrator_stats_reports_driver_failures_as_integration_errors(monkeypatch):
    from stridemap.errors import IntegrationError
    P = ReturnMap("slip")
    def fail(*args):
        raise RuntimeError("Error in Function::call for 'slip_stride_stats' [External]\nEvaluation failed")
    monkeypatch.setattr(P, "_stats", fail)
    with pytest.raises(IntegrationError, match="compiled integrator failed"):
        P.integrator_stats([1.0, 7.0], [np.deg2rad(26)])
