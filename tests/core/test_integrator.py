"""The compiled DOP853 stride driver (stridemap.core.integrator + stride_driver.c).

Independent checks: scipy's DOP853 coefficients, the interpreted CasADi erk path (a
different integrator with the same hybrid system), energy conservation, and the fault
reports of the erk path. Finite-difference and scipy-peer checks of the compiled map are in
tests/core/test_returnmap.py (its fixtures are compiled).
"""
import numpy as np
import pytest

from conftest import DEG, SCOUT2_DOUBLE_STANCE, SCOUT2_MID_FLIGHT, SLIP_STATES
from stridemap import (ExtraTouchdownError, GroundContactError, IntegrationError, LegTensionError, NoApexError,
                       NoLiftoffError, NoTouchdownError, PitchOverError, ReturnMap, StrideError, ToeStubError)
from stridemap.core.params import Scout2Params, SlipParams
from stridemap.core import integrator
from stridemap.core.compiled import compiler_available
from stridemap.core.model import available_models
from stridemap.solvers.fixedpoint import fixed_touchdown

pytestmark = pytest.mark.skipif(not compiler_available(), reason="the DOP853 driver needs a C compiler")


def test_tableau_is_scipys_dop853():
    from scipy.integrate._ivp import dop853_coefficients as ref
    c, A, b, e3, e5 = integrator.tableau()
    assert np.array_equal(c, ref.C[:12])
    dense = np.zeros((12, 12))
    for i, row in enumerate(A):
        for j, v in row.items():
            dense[i, j] = v
    assert np.array_equal(dense, ref.A[:12, :12])
    assert np.array_equal(b, ref.B) and np.array_equal(e3, ref.E3) and np.array_equal(e5, ref.E5)


@pytest.mark.parametrize("model", ["slip", "scout2"])
def test_compiled_functions_have_the_interpreted_signature(model):
    P = ReturnMap(model)
    assert P.compiled
    for compiled, interp in ((P._stride, P._stride_i), (P._jac, P._jac_i)):
        assert compiled.name_in() == interp.name_in() and compiled.name_out() == interp.name_out()
        for i in range(interp.n_in()):
            assert compiled.size_in(i) == interp.size_in(i)
        for i in range(interp.n_out()):
            assert compiled.size_out(i) == interp.size_out(i)


@pytest.mark.parametrize("x,u", SCOUT2_DOUBLE_STANCE + SCOUT2_MID_FLIGHT)
def test_scout2_energy_drift_is_at_rounding_level(scout2, x, u):
    """DOP853 at tol 1e-12 conserves the energy to ~1e-14 (erk: ~1e-12)."""
    assert abs(scout2.evaluate(x, u, jacobian=False).energy_drift) < 2e-13


@pytest.mark.parametrize("x,u", SLIP_STATES)
def test_slip_energy_drift_is_at_rounding_level(slip, x, u):
    assert abs(slip.evaluate(x, u, jacobian=False).energy_drift) < 2e-13


@pytest.mark.parametrize("x,u", SCOUT2_DOUBLE_STANCE[:2] + SCOUT2_MID_FLIGHT[:1])
def test_driver_and_erk_agree(scout2, x, u):
    """Two integrators, one hybrid system: the same events, next apex, A, B and lift-off Jacobians."""
    b = ReturnMap("scout2", compiled=False).evaluate(x, u)
    a = scout2.evaluate(x, u)
    assert a.sequence == b.sequence and a.phases == b.phases
    assert np.max(np.abs(a.next - b.next)) < 1e-10
    assert max(abs(a.event_times[k] - b.event_times[k]) for k in b.event_times) < 1e-10
    for name in ("A", "B", "dliftoff_dx", "dliftoff_du", "dtimes_dx", "dtimes_du"):
        ref = getattr(b, name)
        assert np.max(np.abs(getattr(a, name) - ref)) < 1e-8 * max(1.0, np.max(np.abs(ref))), name


def test_newton_residual_is_no_longer_floored_by_energy_drift(scout2):
    """With erk the Fig. 3.10 residual stopped at ~4e-13 (its energy drift); DOP853 goes below 1e-13."""
    fp = fixed_touchdown(scout2, [16 * DEG, 12 * DEG], [0.38, 0.0, 1.4, 120 * DEG], tol=1e-13)
    assert fp.residual <= 1e-13
    assert fp.state[0] == pytest.approx(0.328325, abs=5e-6) and fp.state[2] == pytest.approx(1.411, abs=5e-4)


FAULTS = [
    ("scout2", None, {}, [0.30, 0.0, 1.0, 1.0], [5, 30], ToeStubError),
    ("slip", None, {}, [100.0, 2.0], [20], NoTouchdownError),
    ("slip", None, {"t_max": 0.2}, [1.0, 7.0], [26], NoLiftoffError),
    ("slip", None, {"t_max": 0.3}, [1.0, 7.0], [26], NoApexError),
    ("slip", SlipParams(b=2000.0), {}, [1.0, 3.0], [10], NoApexError),
    ("slip", None, {}, [1.0, 7.0], [-20], LegTensionError),
    ("scout2", Scout2Params(k_b=300.0, k_f=300.0), {}, [0.33, 0.0, 1.0, 0.5], [10, 10], GroundContactError),
    ("scout2", None, {}, [0.3828, 0.0413, 1.2818, 0.8046], [0.38, 23.79], ExtraTouchdownError),
    ("scout2", None, {}, [0.36, 0.01, 2.2, 1000.0], [22, 17], PitchOverError),
]


@pytest.mark.parametrize("model,params,kw,x,u_deg,error", FAULTS)
def test_faults_are_reported_as_by_erk(model, params, kw, x, u_deg, error):
    """Every fault of the gait table comes out of the driver as from erk: class, events, time."""
    u = np.asarray(u_deg, float) * DEG
    got = {}
    for compiled in (True, False):
        P = ReturnMap(model, params, compiled=compiled, **kw)
        with pytest.raises(error) as ei:
            P.evaluate(x, u)
        got[compiled] = ei.value
    a, b = got[True], got[False]
    assert [n for n, _ in a.events] == [n for n, _ in b.events]
    assert all(abs(ta - tb) < 1e-9 for (_, ta), (_, tb) in zip(a.events, b.events))
    assert a.time == pytest.approx(b.time, abs=1e-9)



@pytest.mark.parametrize("compiled", [True, False])
def test_integrator_stats_count_the_work(scout2, compiled):
    """Fig. 3.10 stride: DOP853 takes a few dozen steps (scipy's DOP853 about as many), erk hundreds."""
    x, u = SCOUT2_DOUBLE_STANCE[0]
    st = (scout2 if compiled else ReturnMap("scout2", compiled=False)).integrator_stats(x, u)
    assert st["method"] == ("dop853" if compiled else "erk")
    # four contact events and the apex; erk also stops at the turning points that arm the
    # lift-off and re-touch indicators (two maximum compressions, two hips' highest points)
    assert st["events"] == (5 if compiled else 9)
    if compiled:
        assert 20 <= st["steps"] <= 80 and st["sensitivity_steps"] >= st["steps"]
        assert st["event_search_steps"] <= 6 * st["events"]
        assert st["tangent_evaluations"] == 12 * st["sensitivity_steps"]
        # no two events coincide: every transition's Jacobian is its event's alone
        assert st["cascaded_transitions"] == 0
    else:
        assert st["steps"] > 150


def _outcome(P, x, u, jacobian):
    try:
        return ("ok", P.evaluate(x, u, jacobian=jacobian).sequence)
    except StrideError as exc:
        return (type(exc).__name__, tuple(n for n, _ in exc.events))


def test_retouch_faults_do_not_depend_on_rounding(scout2):
    """Found by review: a lifted-off leg's re-touch indicator starts at ±1 ulp, so a sign check
    alone missed 7 % of the re-touch faults near this state, differently with and without the
    Jacobian. Now the driver, with and without A, B, and erk report the same outcome."""
    interp = ReturnMap("scout2", compiled=False)
    rng = np.random.default_rng(0)
    base, ub = np.array([0.3828, 0.0413, 1.2818, 0.8046]), np.array([0.38, 23.79]) * DEG
    kinds = set()
    for _ in range(60):
        x = base + rng.normal(0, 1, 4) * np.array([0.003, 0.01, 0.05, 0.1])
        u = ub + rng.normal(0, 1, 2) * 1.5 * DEG
        a, b, c = _outcome(scout2, x, u, False), _outcome(scout2, x, u, True), _outcome(interp, x, u, False)
        assert a == b == c, (x, u, a, b, c)
        kinds.add(a[0])
    assert kinds == {"ExtraTouchdownError"}  # all re-touch: before the fix ~4 of these 60 were missed


def test_event_just_before_t_max():
    """Found by review: a touchdown 1e-15 s before t_max was an IntegrationError (step underflow)."""
    s = ReturnMap("slip").evaluate([1.0, 7.0], [26 * DEG], jacobian=False)
    for dt in (0.0, 1e-15, 5e-15):
        P = ReturnMap("slip", t_max=s.event_times["touchdown"] + dt)
        with pytest.raises(NoLiftoffError):
            P.evaluate([1.0, 7.0], [26 * DEG])


@pytest.mark.slow
def test_faults_found_with_very_large_steps():
    """At tol 1e-4 the driver takes ~7 steps per stride (~40 ms each), so a lifted-off leg's toe
    can dip through the ground and back inside one step; the in-step (cubic Hermite) checks
    still report the re-touch faults that erk finds at tol 1e-12."""
    coarse, interp = ReturnMap("scout2", tol=1e-4), ReturnMap("scout2", compiled=False)
    assert coarse.integrator_stats(*SCOUT2_DOUBLE_STANCE[0])["steps"] <= 12
    rng = np.random.default_rng(1)
    base, ub = np.array([0.3828, 0.0413, 1.2818, 0.8046]), np.array([0.38, 23.79]) * DEG
    kinds = []
    for _ in range(40):
        x = base + rng.normal(0, 1, 4) * np.array([0.01, 0.03, 0.2, 0.5])
        u = ub + rng.normal(0, 1, 2) * 4 * DEG
        a, b = _outcome(coarse, x, u, False), _outcome(interp, x, u, False)
        assert a[0] == b[0], (x, u, a, b)
        kinds.append(a[0])
    assert kinds.count("ExtraTouchdownError") >= 30


@pytest.mark.skipif(not compiler_available(), reason="no C compiler")
def test_sensitivity_pass_reuses_the_steps_stages(scout2):
    """The tangents of an accepted step come from that step's own stages: the nominal right-hand
    side is evaluated only by the nominal steps (trial, event search, and a partial step to an
    event unless the search's last probe is that step), 13 stages each, plus 2 for the initial
    step size; none by the sensitivity pass."""
    for x, u in SCOUT2_DOUBLE_STANCE[:1] + SCOUT2_MID_FLIGHT[:1]:
        st = scout2.integrator_stats(x, u)
        nominal = st["steps"] + st["rejected"] + st["event_search_steps"] + st["event_steps"]
        assert st["rhs_evaluations"] == 2 + 13 * nominal
        assert 0 <= st["event_steps"] < st["events"]   # most events reuse the search's last probe


@pytest.mark.skipif(not compiler_available(), reason="no C compiler")
@pytest.mark.parametrize("name", sorted(available_models()))
def test_map_with_and_without_jacobian_agree_to_the_last_bit(name):
    """The compiled map with A, B follows the trajectory of the map without them, bit for bit:
    the state after each transition comes from the same generated function in both runs.
    (Before, the Jacobian run took it from the transition-Jacobian function, other code that the
    compiler may round differently: Scout II at the perturbed example point below was 1e-15 off.)"""
    P = ReturnMap(name)
    x0, u0 = (np.asarray(v, float) for v in P.model.example)
    rng = np.random.default_rng(1)
    points = [(x0, u0)] + [(x0 * (1 + 0.01 * rng.standard_normal(x0.size)),
                            u0 * (1 + 0.01 * rng.standard_normal(u0.size))) for _ in range(6)]
    checked = 0
    for x, u in points:
        try:
            full = P.evaluate(x, u)
        except (StrideError, ValueError):
            continue
        bare = P.evaluate(x, u, jacobian=False)
        assert full.next.tobytes() == bare.next.tobytes()
        assert full.liftoff.tobytes() == bare.liftoff.tobytes()
        assert (full.stride_time, full.x_advance) == (bare.stride_time, bare.x_advance)
        checked += 1
    assert checked >= 4


#: the massless templates: their compiled drivers evaluate the start-apex checks (massive legs' maps
#: check their inputs before the driver runs)
MASSLESS = sorted(n for n, m in available_models().items() if not m.massive)


@pytest.mark.skipif(not compiler_available(), reason="no C compiler")
@pytest.mark.parametrize("name", MASSLESS)
def test_driver_refuses_a_start_apex_that_fails_the_start_checks(name):
    """The compiled drivers evaluate the start-apex checks first and return START_REFUSED
    without integrating when one fails (evaluate's fast path then hands the input to the
    detailed checks, which name what is wrong); at the template's example they integrate."""
    from stridemap.core.calls import BufferedCall
    P = ReturnMap(name)
    x, u = (np.asarray(v, float) for v in P.model.example)
    uh = np.concatenate([u, np.zeros(P.model.nlegs)])
    for f in (P._stride, P._jac):
        call = BufferedCall(f, 2)
        assert call(x, uh, P._pv)[0].size > 0
        low = x.copy()
        low[P.model.state_names.index("y")] = -0.01   # every hip below the ground
        call.args[0][:] = low
        call.run()
        assert call.buf.ret() == integrator.START_REFUSED
        with pytest.raises(IntegrationError, match="start-apex checks"):
            call(low, uh, P._pv)
    with pytest.raises(ValueError):
        P.evaluate(low, u)


@pytest.mark.skipif(not compiler_available(), reason="no C compiler")
@pytest.mark.parametrize("name", MASSLESS)
def test_compiled_start_checks_are_casadis_own_values_bit_for_bit(name):
    """The start-apex check compiled into the stride library (which the drivers evaluate first)
    has, bit for bit, the values of CasADi's own evaluation of it (the interpreted path's): it
    is compiled without fused multiply-adds, which -march=native would otherwise let GCC form
    (Scout II: a third of random inputs differed in the last bit)."""
    from stridemap.core.functions import stride_functions
    P = ReturnMap(name)
    assert P.compiled
    interpreted = stride_functions(P.model, P.tol, P.t_max, P.passive, "erk")[4]
    rng = np.random.default_rng(0)
    n_in = P._start.size1_in(1)
    for _ in range(300):
        x = rng.uniform(-1, 1, P.nx)
        x[0] = rng.uniform(0.05, 1.5)
        if P._theta_index is not None:
            x[P._theta_index] = rng.uniform(-0.6, 0.6)
        u = np.zeros(n_in)
        u[:P.nu] = rng.uniform(-0.6, 0.6, P.nu)
        a = np.asarray(interpreted(x, u, P._pv), float)
        b = np.asarray(P._start(x, u, P._pv), float)
        assert a.tobytes() == b.tobytes(), (x, u, a - b)


@pytest.mark.skipif(not compiler_available(), reason="no C compiler")
@pytest.mark.parametrize("name, x, u", [
    # the back hip exactly at its touchdown height by CasADi's arithmetic (check 0.0; with a
    # fused multiply-add 3.3e-18 > 0, and the stride ran into a LegTensionError)
    ("scout2", [0.43698910803825036, 0.48886102561901923, 0.8473531695154692, -0.3453003733518043],
     [-0.3123250597654812, 0.32325201803603154]),
    ("monopod", [1.0870877061022168, -0.47987738208743913, -0.045651048194368826, 0.6662746523662235],
     [0.056883810698336035]),
])
def test_a_start_apex_on_a_checks_boundary_gets_the_interpreted_paths_error(name, x, u):
    """Compiled and interpreted evaluation refuse the same start apexes: at a start whose
    touchdown indicator is exactly 0 (a toe stub), both raise ToeStubError, on every path
    (fast, detailed with a ground, integrator_stats)."""
    x, u = np.array(x), np.array(u)
    P, Pi = ReturnMap(name), ReturnMap(name, compiled=False)
    assert P.compiled and not Pi.compiled
    for M in (P, Pi):
        for jacobian in (True, False):
            with pytest.raises(ToeStubError):
                M.evaluate(x, u, jacobian=jacobian)
            with pytest.raises(ToeStubError):
                M.evaluate(x, u, jacobian=jacobian, ground=np.zeros(P.model.nlegs))
        with pytest.raises(ToeStubError):
            M.integrator_stats(x, u)
