"""Return map: exact Jacobians vs finite differences, energy, independent integration, faults."""

import numpy as np
import pytest

from conftest import DEG, SCOUT2_DOUBLE_STANCE, SCOUT2_MID_FLIGHT, SLIP_STATES
from stridemap import GroundContactError, NoApexError, NoLiftoffError, NoTouchdownError, ReturnMap
from stridemap.core.params import Scout2Params, SlipParams
from stridemap.core.compiled import compiler_available


def central_fd(P, x, u, h=1e-6):
    """Central finite differences of the map (tests only): (A_fd, B_fd, dliftoff_dx, dliftoff_du)."""
    x, u = np.asarray(x, float), np.asarray(u, float)
    def col(fun, z, j):
        e = np.zeros_like(z); e[j] = h
        return (fun(z + e) - fun(z - e)) / (2 * h)
    fx = lambda z: np.concatenate([(s := P.evaluate(z, u, jacobian=False)).next, s.liftoff])
    fu = lambda w: np.concatenate([(s := P.evaluate(x, w, jacobian=False)).next, s.liftoff])
    Jx = np.column_stack([col(fx, x, j) for j in range(x.size)])
    Ju = np.column_stack([col(fu, u, j) for j in range(u.size)])
    n = P.nx
    return Jx[:n], Ju[:n], Jx[n:], Ju[n:]


def rel_err(a, b):
    return np.max(np.abs(a - b)) / max(1.0, np.max(np.abs(b)))


@pytest.mark.parametrize("x,u", SCOUT2_DOUBLE_STANCE + SCOUT2_MID_FLIGHT)
def test_scout2_jacobians_match_finite_differences(scout2, x, u):
    s = scout2.evaluate(x, u)
    A, B, Lx, Lu = central_fd(scout2, x, u)
    assert rel_err(s.A, A) < 1e-6
    assert rel_err(s.B, B) < 1e-6
    assert rel_err(s.dliftoff_dx, Lx) < 1e-6
    assert rel_err(s.dliftoff_du, Lu) < 1e-6


def test_both_event_sequences_are_reached_and_named(scout2):
    labels = {scout2.evaluate(x, u, jacobian=False).label for x, u in SCOUT2_DOUBLE_STANCE}
    assert labels == {"double_stance"}
    s = scout2.evaluate(*SCOUT2_MID_FLIGHT[0], jacobian=False)
    assert s.label == "mid_flight"
    assert s.sequence == ("back_touchdown", "back_liftoff", "front_touchdown", "front_liftoff", "apex")
    assert s.phases == ("double_flight", "back_stance", "double_flight", "front_stance", "double_flight")


@pytest.mark.parametrize("x,u", SLIP_STATES)
def test_slip_jacobians_match_finite_differences(slip, x, u):
    s = slip.evaluate(x, u)
    A, B, Lx, Lu = central_fd(slip, x, u)
    assert rel_err(s.A, A) < 1e-6 and rel_err(s.B, B) < 1e-6
    assert rel_err(s.dliftoff_dx, Lx) < 1e-6 and rel_err(s.dliftoff_du, Lu) < 1e-6


@pytest.mark.parametrize("x,u", SCOUT2_DOUBLE_STANCE + SCOUT2_MID_FLIGHT)
def test_scout2_energy_conserved_over_a_stride(scout2, x, u):
    s = scout2.evaluate(x, u, jacobian=False)
    assert abs(s.energy_drift) < 1e-10
    assert abs(scout2.energy(s.next) - scout2.energy(x)) / scout2.energy(x) < 1e-10


@pytest.mark.parametrize("x,u", SLIP_STATES)
def test_slip_energy_conserved(slip, x, u):
    assert abs(slip.evaluate(x, u, jacobian=False).energy_drift) < 1e-10


@pytest.mark.parametrize("x,u", SCOUT2_DOUBLE_STANCE + SCOUT2_MID_FLIGHT)
def test_scout2_matches_independent_scipy_integration(scout2, peer, x, u):
    """Also guards casadi's event traps: events must fire on the right crossing (the lift-off
    indicator starts at 0 at touchdown), be converged (max_event_iter), and keep the state
    through transitions; any of these failing moves event times or the next apex by >> 1e-9."""
    ours = scout2.evaluate(x, u, jacobian=False)
    ref = peer.scout2_map(x, u, rtol=1e-12, atol=1e-12)
    assert tuple(ref["sequence"]) == ours.sequence
    assert np.max(np.abs(np.asarray(ref["next"]) - ours.next)) < 1e-9
    assert np.max(np.abs(np.asarray(ref["liftoff"]) - ours.liftoff)) < 1e-9
    assert abs(ref["stride_time"] - ours.stride_time) < 1e-9
    for name, t in ours.event_times.items():
        assert abs(ref["event_times"][name] - t) < 1e-9, name


@pytest.mark.parametrize("x,u", SLIP_STATES)
def test_slip_matches_independent_scipy_integration(slip, peer, x, u):
    ours = slip.evaluate(x, u, jacobian=False)
    ref = peer.slip_map(x, u[0], rtol=1e-12, atol=1e-12)
    assert np.max(np.abs(np.asarray(ref["next"]) - ours.next)) < 1e-9
    assert abs(float(np.ravel(ref["liftoff"])[0]) - ours.liftoff[0]) < 1e-9
    assert abs(ref["stride_time"] - ours.stride_time) < 1e-9


def test_slip_open_loop_converges_to_about_7_1(slip):
    """Fig. 3.4: from (7 m/s, 1 m) at 26 deg the open-loop map settles near 7.1 m/s."""
    xs = slip.iterate([1.0, 7.0], [26 * DEG], 80)
    assert np.max(np.abs(xs[-1] - xs[-2])) < 1e-8
    assert xs[-1][1] == pytest.approx(7.1, abs=0.05)


def test_compiled_and_interpreted_agree(scout2):
    """With a C compiler the default map is compiled (DOP853 driver) and agrees with the
    interpreted one (CasADi erk, an independent integrator) to the integration tolerance;
    without one, 'auto' falls back to the interpreted Function with a warning."""
    interp = ReturnMap("scout2", compiled=False)
    x, u = SCOUT2_DOUBLE_STANCE[0]
    b = interp.evaluate(x, u)
    if compiler_available():
        assert scout2.compiled
        a = scout2.evaluate(x, u)
        assert a.sequence == b.sequence
        assert np.max(np.abs(a.next - b.next)) < 1e-10   # two methods at tol 1e-12: ~1e-12 apart
        assert np.max(np.abs(a.A - b.A)) < 1e-8 * max(1.0, np.max(np.abs(b.A)))
        assert np.max(np.abs(a.B - b.B)) < 1e-8 * max(1.0, np.max(np.abs(b.B)))
        assert max(abs(a.event_times[k] - b.event_times[k]) for k in b.event_times) < 1e-10
    else:
        with pytest.warns(UserWarning, match="compiled evaluation unavailable"):
            fallback = ReturnMap("scout2")
        assert not fallback.compiled


def test_trajectory_is_consistent_with_the_map(slip):
    tr = slip.trajectory([1.0, 7.0], [26 * DEG], n=200)
    assert tr.t[-1] == pytest.approx(tr.stride.stride_time)
    assert tr.q[-1, 1] == pytest.approx(tr.stride.next[0], abs=1e-10)
    assert tr.contact.any() and not tr.contact[0].any() and not tr.contact[-1].any()
    # stance leg length recomputed from the body and toe positions
    st = tr.contact[:, 0]
    l = np.hypot(tr.toe[st, 0] - tr.q[st, 0], tr.q[st, 1])
    assert np.max(np.abs(l - tr.leg_length[st, 0])) < 1e-12 and np.all(l < 1.0)


# -- stride faults (bad input: tests/cli/test_bad_input.py) -------------------------------------------
def test_apex_too_high_gives_no_touchdown(slip):
    with pytest.raises(NoTouchdownError, match="did not touch down"):
        slip.evaluate([100.0, 2.0], [20 * DEG])


def test_body_hitting_the_ground(peer):
    soft = ReturnMap("scout2", Scout2Params(k_b=300.0, k_f=300.0), compiled=False)
    with pytest.raises(GroundContactError, match="hit the ground") as ei:
        soft.evaluate([0.33, 0.0, 1.0, 0.5], [10 * DEG, 10 * DEG])
    assert ei.value.events[0][0] in ("back_touchdown", "front_touchdown")


def test_leg_that_never_lifts_off():
    short = ReturnMap("slip", t_max=0.2, compiled=False)
    with pytest.raises(NoLiftoffError) as ei:
        short.evaluate([1.0, 7.0], [26 * DEG])
    assert [n for n, _ in ei.value.events] == ["touchdown"]


def test_apex_that_never_comes():
    P = ReturnMap("slip", compiled=False)
    s = P.evaluate([1.0, 7.0], [26 * DEG], jacobian=False)
    short = ReturnMap("slip", t_max=0.5 * (s.event_times["liftoff"] + s.stride_time), compiled=False)
    with pytest.raises(NoApexError) as ei:
        short.evaluate([1.0, 7.0], [26 * DEG])
    assert [n for n, _ in ei.value.events] == ["touchdown", "liftoff"]


def test_descending_lift_off_is_reported_with_sequence():
    """A lift-off while descending (possible with damping) cannot reach an apex."""
    P = ReturnMap("slip", SlipParams(b=2000.0), compiled=False)
    with pytest.raises(NoApexError, match="descending") as ei:
        P.evaluate([1.0, 3.0], [10 * DEG])
    assert [n for n, _ in ei.value.events] == ["touchdown", "liftoff"]
    assert ei.value.time == pytest.approx(ei.value.events[-1][1])


def test_damping_dissipates_energy():
    P = ReturnMap("slip", SlipParams(b=50.0), compiled=False)
    s = P.evaluate([1.0, 7.0], [26 * DEG], jacobian=False)
    assert -0.05 < s.energy_drift < -1e-4


def test_lifted_off_leg_through_the_ground_is_reported(scout2):
    """Found by review: a lifted-off back leg (held at its lift-off angle) would strike the ground."""
    from stridemap import ExtraTouchdownError
    with pytest.raises(ExtraTouchdownError, match="back leg.*touch the ground again") as ei:
        scout2.evaluate([0.3828, 0.0413, 1.2818, 0.8046], [0.38 * DEG, 23.79 * DEG])
    assert [n for n, _ in ei.value.events][-1] == "back_liftoff"


def test_pitching_past_vertical_is_reported(scout2):
    from stridemap import PitchOverError
    with pytest.raises(PitchOverError, match="past the vertical"):
        scout2.evaluate([0.36, 0.01, 2.2, 1000.0], [22 * DEG, 17 * DEG])


def test_touchdown_with_the_leg_in_tension_is_reported(slip):
    """Toe behind the hip while moving forward: the hip moves away from the toe at touchdown."""
    from stridemap import LegTensionError
    with pytest.raises(LegTensionError, match="hip moves away from the toe") as ei:
        slip.evaluate([1.0, 7.0], [-20 * DEG])
    assert ei.value.events[0][0] == "touchdown"


def test_simultaneous_touchdown_of_both_legs(scout2):
    """Pronking (theta = thetadot = 0, equal angles): both legs land and leave together."""
    s = scout2.evaluate([0.35, 0.0, 1.0, 0.0], [10 * DEG, 10 * DEG], jacobian=False)
    t = s.event_times
    # the second leg's event is applied at its own instant, which equals the first's to the
    # resolution of the event location: each time is located to 1e-15 (1 + t + h) s (stride_driver.c
    # smap_locate; the lift-off times differ by 1.03e-15 s with the driver's reciprocal arithmetic)
    res = lambda a, b: 2e-15 * (1 + max(t[a], t[b]))
    assert abs(t["back_touchdown"] - t["front_touchdown"]) < res("back_touchdown", "front_touchdown")
    assert abs(t["back_liftoff"] - t["front_liftoff"]) < res("back_liftoff", "front_liftoff")
    assert s.label == "double_stance"
    assert abs(s.next[1]) < 1e-12 and abs(s.next[3]) < 1e-12


@pytest.mark.parametrize("thetadot", [1e-12, 1e-10, 1e-8, 1e-6, 1e-4])
def test_nearly_simultaneous_events_are_all_seen(scout2, thetadot):
    """Touchdowns a hair apart: every event fires once, the gap scales with the pitch rate."""
    s = scout2.evaluate([0.35, 0.0, 1.0, thetadot], [10 * DEG, 10 * DEG], jacobian=False)
    assert s.label == "double_stance"
    gap = s.event_times["front_touchdown"] - s.event_times["back_touchdown"]
    assert 0 <= gap < 1e-4 * thetadot / 1e-4 * 6e-2 + 1e-11


# -- the second interpreted integrator: CVODES with the same events (ReturnMap(integrator="cvodes")) --
@pytest.mark.slow
@pytest.mark.parametrize("model, x, u", [
    ("scout2", [0.32832495, 0, 1.4110006, 2.5058], [16 * DEG, 12 * DEG]),    # Fig. 3.10, double stance
    ("scout2", [0.35, 0.0, 1.0, 0.0], [10 * DEG, 10 * DEG]),                  # pronk: coinciding events
    ("slip", [1.0, 7.0], [28 * DEG]),
])
def test_cvodes_and_erk_agree_on_the_passive_maps(model, x, u):
    """CVODES resolves event times to ≈ 1e-10 s: P, A, B agree with erk to ≈ 1e-9 (asserted 1e-7)."""
    Pe, Pc = ReturnMap(model, compiled=False), ReturnMap(model, integrator="cvodes")
    assert (Pe.integrator, Pc.integrator) == ("erk", "cvodes") and not Pc.compiled
    a, b = Pe.evaluate(x, u), Pc.evaluate(x, u)
    assert a.sequence == b.sequence and a.label == b.label
    assert max(abs(a.event_times[k] - b.event_times[k]) for k in a.event_times) < 1e-8
    for name in ("next", "A", "B", "dliftoff_dx", "dliftoff_du"):
        va, vb = getattr(a, name), getattr(b, name)
        assert np.abs(va - vb).max() < 1e-7 * max(1.0, np.abs(va).max()), name
    h = np.full(Pc.model.nlegs, 0.01)     # the ground-height columns too
    ga, gb = Pe.evaluate(x, u, ground=h), Pc.evaluate(x, u, ground=h)
    assert np.abs(ga.B_ground - gb.B_ground).max() < 1e-7 * max(1.0, np.abs(ga.B_ground).max())
    assert Pc.integrator_stats(x, u)["method"] == "cvodes"


def test_integrator_option_keeps_the_default_and_is_validated():
    assert ReturnMap("slip", compiled=False).integrator == "erk"
    with pytest.raises(ValueError, match="integrator must be one of 'erk', 'cvodes'"):
        ReturnMap("slip", integrator="dopri")
    with pytest.raises(ValueError, match="integrator='cvodes' is interpreted: use compiled=False"):
        ReturnMap("slip", integrator="cvodes", compiled=True)


def test_pickling_a_map_says_what_to_do_instead(slip):
    import pickle
    with pytest.raises(TypeError, match="cannot be pickled.*shared_map"):
        pickle.dumps(slip)
