"""The controlled robot's map on the compiled DOP853 driver against the interpreted ``erk`` path.

Both integrate the same hybrid ODE at tol = 1e-12 (the compiled one without turning-point
events: the driver checks in-step crossings itself), so they agree to the integration error: the
next apex, A, B (all six controller columns), the event times and the energy flows, measured to
≤ 1e-10 here; asserted 1e-9 (relative to max(1, |entry|)). The compiled A and B agree with central
differences of the compiled map, and its power balance E_end − E_start = W_hip − W_damp holds to
1e-9 relative on every event sequence.
"""
import warnings

import numpy as np
import pytest

from stridemap import get_model
from stridemap.core.compiled import compiler_available
from stridemap.core.params import Scout2Params
from stridemap.core import returnmap as returnmap_module
from stridemap.robot.controlled import ControlledMap, sensitivity_inputs
from stridemap.robot.controller import BoundingController
from stridemap.robot.drive import DriveParams
from stridemap.robot.presets import SCOUT2

pytestmark = pytest.mark.skipif(not compiler_available(), reason="no C compiler")

VIRTUAL_DAMPING = get_model("scout2").constants["virtual_damping"].value

# (start apex, sweep torque [N m], touchdown [deg], sweep limit [deg], sweep reference) -> its sequence
CASES = {
    # both legs touch down at one instant (θ = θ̇ = 0, equal angles): coinciding events
    "back_first_back_last": ([0.33, 0, 1.0, 0.0], 3.0, (18, 18), (0, 0), "body"),
    "front_first": ([0.33, 0, 1.0, 0.0], 8.0, (24, 18), (-10, -10), "body"),
    "double_stance": ([0.33, 0, 1.0, 1.5], 15.0, (24, 10), (0, 0), "body"),
    "front_first_back_last": ([0.4, 0, 1.0, 0.0], 3.0, (24, 10), (0, 0), "body"),
    "mid_flight": ([0.4, 0, 2.0, 3.0], 3.0, (24, 18), (0, 0), "body"),
    # voltage-limited sweeps, with a current-mode -> voltage-limited switch of the front leg
    "double_stance_saturated": ([0.36, 0, 2.0, 0.0], 25.0, (18, 24), (0, 0), "body"),
    # the back leg's sweep limit is passed at its touchdown: that stance gets no torque
    "double_stance_limit_passed": ([0.33, 0, 1.0, 1.5], 15.0, (24, 10), (20, 4), "body"),
    "mid_flight_limit_passed": ([0.4, 0, 2.0, 3.0], 3.0, (24, 18), (10, 0), "body"),
    # the sweep limit measured from the vertical
    "front_first_ground": ([0.33, 0, 1.0, 0.0], 8.0, (24, 18), (-10, -10), "ground"),
    "double_stance_ground": ([0.33, 0, 1.0, 1.5], 15.0, (24, 10), (0, 0), "ground"),
}
FAST = ("double_stance", "double_stance_saturated", "back_first_back_last")


def rel(a, b):
    """max |a − b| relative to max(1, |b|)."""
    return np.abs(np.asarray(a) - np.asarray(b)).max() / max(1.0, np.abs(b).max())


_MAPS = {}


def robot(b, reference, compiled):
    key = (b, reference, compiled)
    if key not in _MAPS:
        _MAPS[key] = ControlledMap(Scout2Params(b=b), sweep_reference=reference, compiled=compiled)
    return _MAPS[key]


def controller(T, td, sw, reference):
    return BoundingController(touchdown=np.deg2rad(td), torque=[T, T], sweep_limit=np.deg2rad(sw),
                              sweep_reference=reference)


def _agree(c, i):
    assert c.sequence == i.sequence and c.label == i.label
    assert max(abs(c.event_times[k] - i.event_times[k]) for k in c.event_times) < 1e-9
    assert rel(c.next, i.next) < 1e-9, rel(c.next, i.next)
    assert c.A.shape == i.A.shape and c.B.shape == i.B.shape == (c.next.size, 3 * c.sweep_time.size)
    assert rel(c.A, i.A) < 1e-9, rel(c.A, i.A)
    assert rel(c.B, i.B) < 1e-9, rel(c.B, i.B)     # touchdown, torque and sweep-limit columns
    for n in ("hip_work", "damper_loss", "battery_energy", "energy_start", "energy_end"):
        assert abs(getattr(c, n) - getattr(i, n)) <= 1e-9 * max(1.0, abs(getattr(i, n))), n
    assert np.abs(c.sweep_time - i.sweep_time).max() < 1e-9
    assert np.abs(c.limited_time - i.limited_time).max() < 1e-9


def _balance(s):
    assert abs(s.energy_end - s.energy_start - (s.hip_work - s.damper_loss)) <= 1e-9 * s.energy_start


def _case(name, b):
    x0, T, td, sw, ref = CASES[name]
    c = controller(T, td, sw, ref)
    return robot(b, ref, True).evaluate(x0, c), robot(b, ref, False).evaluate(x0, c)


@pytest.mark.parametrize("name", FAST)
def test_compiled_agrees_with_interpreted(name):
    sc, si = _case(name, VIRTUAL_DAMPING)
    assert si.label == name.replace("_saturated", "")
    _agree(sc, si)
    _balance(sc)


@pytest.mark.slow
@pytest.mark.parametrize("b", [0.0, VIRTUAL_DAMPING])
@pytest.mark.parametrize("name", sorted(CASES))
def test_compiled_agrees_with_interpreted_on_every_sequence(name, b):
    sc, si = _case(name, b)
    if b == VIRTUAL_DAMPING:   # the sequence the case is named for (at b = 0 some strides are others)
        assert si.label == name.split("_saturated")[0].split("_limit")[0].split("_ground")[0]
    _agree(sc, si)
    _balance(sc)
    if "limit_passed" in name:   # the back stance had no torque (nor the front one at b = 0 from the first)
        assert sc.sweep_time[0] == 0 and (sc.sweep_time[1] > 0 or b == 0)
    if name.endswith("saturated"):
        assert 0 < sc.limited_time[1] < sc.sweep_time[1] - 1e-3


def test_compiled_at_the_default_cycle():
    """The default robot (presets.DEFAULT) at its limit cycle: the compiled map agrees, and is that cycle."""
    u = np.concatenate([np.deg2rad(SCOUT2.touchdown_deg), SCOUT2.torque, np.deg2rad(SCOUT2.sweep_limit_deg)])
    x = np.asarray(SCOUT2.start)
    sc = robot(SCOUT2.damping, "body", True).evaluate(x, u)
    si = robot(SCOUT2.damping, "body", False).evaluate(x, u)
    _agree(sc, si)
    _balance(sc)
    assert rel(sc.next, x) < 1e-3


def _fd(R, x0, u, h=1e-6):
    x0, u = np.asarray(x0, float), np.asarray(u, float)
    cols = []
    for k in range(x0.size + u.size):
        d = np.zeros(x0.size + u.size)
        d[k] = h
        f = lambda s: R.evaluate(x0 + s * d[:x0.size], u + s * d[x0.size:], jacobian=False).next
        cols.append((f(1) - f(-1)) / (2 * h))
    J = np.array(cols).T
    return J[:, :x0.size], J[:, x0.size:]


@pytest.mark.parametrize("name", ["double_stance", "double_stance_saturated", "mid_flight_limit_passed",
                                  "front_first_ground"])
def test_compiled_A_and_B_match_central_differences(name):
    x0, T, td, sw, ref = CASES[name]
    R = robot(VIRTUAL_DAMPING, ref, True)
    c = controller(T, td, sw, ref)
    s = R.evaluate(x0, c)
    A_fd, B_fd = _fd(R, x0, c.inputs())
    assert np.allclose(s.A, A_fd, rtol=1e-6, atol=1e-6)
    assert np.allclose(s.B, B_fd, rtol=1e-6, atol=1e-6)
    assert np.abs(s.B[:, 2:4]).max() > 1e-4     # the torque columns are not zero


def test_compiled_with_and_without_the_jacobian_give_the_same_stride():
    x0, T, td, sw, ref = CASES["double_stance_saturated"]
    R = robot(VIRTUAL_DAMPING, ref, True)
    c = controller(T, td, sw, ref)
    a, b = R.evaluate(x0, c), R.evaluate(x0, c, jacobian=False)
    assert np.array_equal(a.next, b.next) and a.event_times == b.event_times
    assert a.battery_energy == b.battery_energy and b.A is None


def test_compiled_choice_is_validated_and_kept(monkeypatch):
    R = robot(VIRTUAL_DAMPING, "body", True)
    assert R.compiled is True and R.with_damping(10.0).compiled is True
    assert ControlledMap(Scout2Params(b=0.0), compiled=False).compiled is False
    with pytest.raises(ValueError, match="compiled must be 'auto', True or False"):
        ControlledMap(Scout2Params(b=0.0), compiled="yes")
    with pytest.raises(ValueError, match="integrator='cvodes' is interpreted"):
        ControlledMap(Scout2Params(b=0.0), compiled=True, integrator="cvodes")
    assert ControlledMap(Scout2Params(b=0.0), compiled="auto", integrator="cvodes").compiled is False
    # without a compiler: "auto" falls back to the interpreted map with a warning, True raises
    monkeypatch.setattr(returnmap_module, "compiler_available", lambda: False)
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        assert ControlledMap(Scout2Params(b=0.0), compiled="auto").compiled is False
    assert any("compiled evaluation unavailable" in str(x.message) for x in w)
    with pytest.raises(RuntimeError, match="no C compiler"):
        ControlledMap(Scout2Params(b=0.0), compiled=True)


def test_sensitivity_inputs_are_the_controller_inputs():
    """The driver differentiates along (γ_td, T, γ_sweep), not along the ground heights."""
    assert sensitivity_inputs(2) == [0, 1, 4, 5, 6, 7]
    R = robot(VIRTUAL_DAMPING, "body", True)
    assert len(sensitivity_inputs(R.nu)) == len(R.input_names)


def test_coinciding_touchdowns_take_the_whole_transition():
    """θ = θ̇ = 0 with equal angles: both legs touch down at one instant (a cascaded transition)."""
    x0, T, td, sw, ref = CASES["back_first_back_last"]
    R = robot(VIRTUAL_DAMPING, ref, True)
    c = controller(T, td, sw, ref)
    assert R.integrator_stats(x0, c.inputs())["cascaded_transitions"] >= 1


def test_a_one_legged_template_runs_compiled():
    """The monopod (one leg with a hip torque) under the controller: compiled agrees with erk."""
    m = get_model("monopod")
    x, u = m.example
    Rc, Ri = ControlledMap(model=m, compiled=True), ControlledMap(model=m, compiled=False)
    c = [float(u[0]), 2.0, -0.1]
    sc, si = Rc.evaluate(x, c), Ri.evaluate(x, c)
    assert sc.B.shape == (4, 3) and sc.sweep_time[0] > 0
    _agree(sc, si)
    _balance(sc)


LQR_STRIDE = ([0.35669410731573353, 0.09542784166641843, 1.2110422738498692, 0.7933396429208798],
              [0.641321300656236, 0.28739575469874223, 24.687456872867642, 27.50144014786393, -0.08726646259971647,
               -0.08726646259971647])


def test_compiled_and_interpreted_agree_at_a_stride_of_the_lqr_basin():
    """A stride of the robot's LQR basin (docs/control.md: the default cycle, LQR on angles and
    torques, the cell at y −2 %, θ̇ + 1.5 rad/s, its fourth stride). Just after the front touchdown
    the front drive's power-flow event switches it from back-driven to driving at a hip speed of 0,
    where the driving regime sends the hip speed straight back: the event is taken once (the
    driver once applied it again a femtosecond later, from the rounding residue of its own
    transition, and left the leg back-driven, which ended its stance 16 ms early)."""
    x, u = LQR_STRIDE
    si = robot(90.0, "body", False).evaluate(x, u)
    sc = robot(90.0, "body", True).evaluate(x, u)
    assert si.event_times["front_liftoff"] == pytest.approx(0.25263008, abs=1e-7)
    _agree(sc, si)
    _balance(sc)


@pytest.fixture(scope="module")
def lqr_basin():
    """The default cycle and its LQR on angles + torques (docs/control.md's robot basin)."""
    from stridemap.control import lqr
    from stridemap.robot.config import build
    from stridemap.robot.limitcycle import limit_cycle
    R = robot(90.0, "body", True)
    cfg = build({})
    cyc = limit_cycle(R, cfg.controller, cfg.start)
    Q = np.diag(1 / np.array([0.01, 0.02, 0.05, 0.2]) ** 2)
    Rw = np.diag([1 / np.deg2rad(5) ** 2] * 2 + [1 / 5.0 ** 2] * 2)
    c = lqr(R, cyc.state, cyc.inputs, Q=Q, R=Rw, inputs=("back_touchdown_angle", "front_touchdown_angle",
                                                        "back_torque", "front_torque"))
    return cyc, c


# cells (y index, θ̇ index) of the 11 × 11 slice: where the stall at ω = 0 decides the outcome (the
# first four; the compiled driver once converged there, the interpreted paths fail), and two that converge
BASIN_CELLS = [(4, 10), (6, 9), (9, 9), (10, 10), (4, 9), (0, 0)]


@pytest.mark.parametrize("cell", BASIN_CELLS[:3])
def test_compiled_and_interpreted_agree_on_every_stride_of_basin_cells(lqr_basin, cell):
    """The closed loop of the LQR basin from a cell's start: the compiled run and every one of its
    strides on the interpreted path agree to 1e-8 (next apex, event times), and so do the outcomes."""
    from stridemap.control import simulate
    cyc, c = lqr_basin
    i, j = cell
    x0 = cyc.state.copy()
    x0[0], x0[3] = cyc.state[0] * np.linspace(0.9, 1.1, 11)[i], cyc.state[3] + np.linspace(-1.5, 1.5, 11)[j]
    Rc, Ri = robot(90.0, "body", True), robot(90.0, "body", False)
    runs = [simulate(R, c, x0, 30, target=cyc.state, tol=1e-6, stop_when_converged=True) for R in (Rc, Ri)]
    assert (runs[0].converged_at, runs[0].failure, runs[0].strides) == (runs[1].converged_at, runs[1].failure,
                                                                        runs[1].strides)
    for k in range(runs[0].strides):
        sc = Rc.evaluate(runs[0].states[k], runs[0].inputs[k], jacobian=False)
        si = Ri.evaluate(runs[0].states[k], runs[0].inputs[k], jacobian=False)
        assert sc.sequence == si.sequence, k
        assert max(abs(sc.event_times[e] - si.event_times[e]) for e in si.event_times) < 1e-8, k
        assert np.abs(sc.next - si.next).max() < 1e-8, k


@pytest.mark.slow
@pytest.mark.parametrize("cell", BASIN_CELLS[3:])
def test_compiled_and_interpreted_agree_on_every_stride_of_more_basin_cells(lqr_basin, cell):
    test_compiled_and_interpreted_agree_on_every_stride_of_basin_cells(lqr_basin, cell)


def test_parameter_sensitivities_match_central_differences():
    """∂P/∂b, ∂P/∂(the template's spring, hip spacing, mass) and ∂P/∂(drive constants) of the
    compiled map (the tangents along the template's parameters and the drive's coefficients,
    chained to the drive's fields) against central differences of maps of the neighbouring
    damping, robots and drives (the same library: parameters and drive are runtime arguments)."""
    x0, T, td, sw, ref = CASES["double_stance_saturated"]
    R = robot(VIRTUAL_DAMPING, ref, True)
    c = controller(T, td, sw, ref)
    names = ("b", "k_f", "L", "m", "V_nom", "R_in", "K_T", "planetary_efficiency", "K_omega")
    d = R.parameter_sensitivities(x0, c, names)
    u = c.inputs()
    fd = {"b": (R.with_damping(VIRTUAL_DAMPING + 1e-5).evaluate(x0, u, jacobian=False).next
                - R.with_damping(VIRTUAL_DAMPING - 1e-5).evaluate(x0, u, jacobian=False).next) / 2e-5}
    for n in names[1:]:
        template = n in R.model.generated.PARAMS
        v = getattr(R.params if template else R.drive, n)
        h = 1e-6 * max(1.0, abs(v))
        f = [ControlledMap(R.params.replace(**{n: v + s * h}) if template else R.params,
                           drive=R.drive if template else R.drive.replace(**{n: v + s * h}), sweep_reference=ref)
             .evaluate(x0, u, jacobian=False).next for s in (1, -1)]
        fd[n] = (f[0] - f[1]) / (2 * h)
    for n in names:
        v = getattr(R.params if n in R.model.generated.PARAMS else R.drive, n)
        scale = max(1.0, abs(v))      # (per relative change of the parameter where it is large)
        assert np.allclose(d[n] * scale, fd[n] * scale, rtol=1e-6, atol=1e-7), n
        assert np.abs(d[n]).max() * abs(v) > 1e-4, n   # (per relative change: every one is felt)
    for bad, match in ((("k",), "unknown parameter"), (("b", "b"), "distinct")):
        with pytest.raises(ValueError, match=match):
            R.parameter_sensitivities(x0, c, bad)
    assert R.parameter_sensitivities(x0, c, ()) == {}
    with pytest.raises(ValueError, match="must be finite"):
        R.parameter_sensitivities([np.nan, *x0[1:]], c, ())
    # one name as a string; the template's parameters in another order: the same columns
    np.testing.assert_allclose(R.parameter_sensitivities(x0, c, "V_nom")["V_nom"], d["V_nom"], rtol=1e-9,
                               atol=1e-12)      # (another library: the drive's constants alone)
    e = R.parameter_sensitivities(x0, c, ("m", "K_T", "L", "b", "k_f"))
    assert all(np.array_equal(e[n], d[n]) for n in e)


def test_parameter_sensitivities_refuse_a_name_of_both_kinds(monkeypatch):
    """A template parameter named like a drive field is refused, not silently taken as one of them."""
    x0, T, td, sw, ref = CASES["double_stance_saturated"]
    R = robot(VIRTUAL_DAMPING, ref, True)
    c = controller(T, td, sw, ref)
    names = DriveParams.names()
    monkeypatch.setattr(DriveParams, "names", classmethod(lambda cls: (*names, "L")))
    with pytest.raises(ValueError, match=r"\['L'\] name both a parameter of the template 'scout2' and a drive field"):
        R.parameter_sensitivities(x0, c, ("b", "L"))


def test_one_library_serves_every_drive():
    """Maps of different drives share the compiled functions (the drive's coefficients are runtime
    parameters) and still give each drive's own stride."""
    from stridemap.core.functions import compiled_actuated_functions
    from stridemap.robot.drive import DriveParams
    a = ControlledMap(Scout2Params(b=90.0), compiled=True)
    b = ControlledMap(Scout2Params(b=90.0), drive=DriveParams(V_nom=22.0), compiled=True)
    assert a.actuation.key == b.actuation.key
    assert (compiled_actuated_functions(a.model, a.actuation, a.tol, a.t_max)
            is compiled_actuated_functions(b.model, b.actuation, b.tol, b.t_max))
    x0, T, td, sw, ref = CASES["double_stance_saturated"]
    c = controller(T, td, sw, ref)
    sa, sb = a.evaluate(x0, c.inputs()), b.evaluate(x0, c.inputs())
    si = ControlledMap(Scout2Params(b=90.0), drive=DriveParams(V_nom=22.0), compiled=False).evaluate(x0, c.inputs())
    assert np.abs(sa.next - sb.next).max() > 1e-4
    _agree(sb, si)
