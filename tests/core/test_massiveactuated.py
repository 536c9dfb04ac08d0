"""An actuation on massive legs: the Scout II replica with the stance torque as map inputs (B
columns for them, exact), compiled against interpreted, A and B against central differences, the
energy balance with the actuation's hip work and the impact losses, refusals by name."""
from __future__ import annotations

import numpy as np
import pytest

from stridemap import ReturnMap, get_model
from stridemap.core.actuation import StanceTorque
from stridemap.core.compiled import compiler_available
from stridemap.core.massive import MassiveSystem
from stridemap.core.massiveactuated import ACTUATION_MODE, check_massive_actuated
from conftest import central

G = np.radians([22.0, 17.0])
X = np.array([0.36, 0.0, G[0], G[1], 1.4, 0.5, -0.5, -0.5])   # the template's example
TAU = np.array([-10.0, -14.0])
U = np.concatenate([G, TAU])
needs_cc = pytest.mark.skipif(not compiler_available(), reason="no C compiler")


def actuated(compiled=False, params=None):
    model = get_model("scout2_replica")
    return ReturnMap(model, model.params_type(**(params or {})), actuation=StanceTorque(("back", "front")),
                     compiled=compiled)


@pytest.fixture(scope="module")
def interpreted():
    return actuated()



def test_the_actuation_inputs_are_the_map_inputs(interpreted):
    P = interpreted
    assert type(P).__name__ == "MassiveMap" and P.actuation == StanceTorque(("back", "front"))
    assert P.input_names == ("back_touchdown_angle", "front_touchdown_angle", "back_torque", "front_torque")
    s = P.evaluate(X, U)
    assert s.B.shape == (8, 4) and s.inputs.tolist() == U.tolist()
    assert s.sequence[-1] == "apex" and abs(s.energy_residual) < 1e-9 * s.energy_start
    losses = [v for k, v in s.flows.items() if k.startswith("impact_loss_")]
    assert len(losses) == 4 and all(v > 0 for v in losses)


def test_the_template_torques_give_the_template_map(interpreted):
    """With the template's constant stance torques as inputs, the actuated map is the template's
    (its parameters tau_b, tau_f no longer matter)."""
    base = ReturnMap(get_model("scout2_replica"), compiled=False)
    p = base.params
    u = np.array([*G, p.tau_b, p.tau_f])
    a, b = interpreted.evaluate(X, u), base.evaluate(X, G)
    assert a.sequence == b.sequence
    assert np.abs(a.next - b.next).max() < 1e-12 * np.abs(b.next).max()
    assert np.abs(a.A - b.A).max() < 1e-9 * np.abs(b.A).max()
    assert np.abs(a.B[:, :2] - b.B).max() < 1e-9 * np.abs(b.B).max()
    other = actuated(params={"tau_b": 3.0, "tau_f": 5.0}).evaluate(X, u)
    assert np.abs(other.next - a.next).max() < 1e-12 * np.abs(a.next).max()


def test_interpreted_A_B_agree_with_central_differences(interpreted):
    s = interpreted.evaluate(X, U)
    A, B = central(interpreted, X, U)
    assert np.abs(s.A - A).max() < 1e-6 * np.abs(A).max()
    assert np.abs(s.B - B).max() < 1e-6 * np.abs(B).max()
    assert np.abs(s.B[:, 2:]).max() > 1e-3      # the torques move the next apex


def test_the_hip_work_grows_with_the_stance_torque(interpreted):
    a, b = interpreted.evaluate(X, U, jacobian=False), interpreted.evaluate(X, U * [1, 1, 1.2, 1.2], jacobian=False)
    for s in (a, b):
        assert abs(s.energy_residual) < 1e-9 * s.energy_start
    assert b.hip_work != a.hip_work


@needs_cc
def test_compiled_agrees_with_interpreted():
    """The compiled driver with an actuation on massive legs, on the one-legged hopper (its library
    builds in seconds; the two-legged replica's compiled actuated path is checked under the
    bounding controller below): next apex, A, B, the hip work and the energy balance."""
    m = get_model("massive_hopper")
    x, u = m.example
    u = np.array([*u, 0.5])
    c, i = (ReturnMap(m, actuation=StanceTorque(), compiled=flag) for flag in (True, False))
    a, b = c.evaluate(x, u), i.evaluate(x, u)
    assert a.sequence == b.sequence
    assert np.abs(a.next - b.next).max() < 1e-9 * np.abs(b.next).max()
    for M_a, M_b in ((a.A, b.A), (a.B, b.B)):
        assert np.abs(M_a - M_b).max() < 1e-8 * np.abs(M_b).max()
    assert abs(a.hip_work - b.hip_work) < 1e-9 * abs(b.hip_work)
    assert abs(a.energy_residual) < 1e-9 * a.energy_start
    A, B = central(c, x, u)
    assert np.abs(a.A - A).max() < 1e-6 * np.abs(A).max()
    assert np.abs(a.B - B).max() < 1e-6 * np.abs(B).max()


def test_the_modes_an_actuation_sees():
    assert ACTUATION_MODE == {0: 0, 1: 1, 2: 2, 3: 2, 4: 1}
    hs = MassiveSystem(get_model("scout2_replica").massive_model, StanceTorque(("back", "front")))
    assert hs.n_inputs == 4 and hs.np == 4 + hs.model.n_param_vector


def test_what_cannot_take_the_actuation_is_refused_by_name():
    with pytest.raises(ValueError, match="drives 1 leg.*'scout2_replica' has 2"):
        ReturnMap("scout2_replica", actuation=StanceTorque(("back",)), compiled=False)
    with pytest.raises(ValueError, match="drives 2 leg.*'massive_hopper' has 1"):
        ReturnMap("massive_hopper", actuation=StanceTorque(("back", "front")), compiled=False)

    class Clashing(StanceTorque):
        event_kinds = ("stop",)

        def indicator(self, kind, leg, s, field):
            return 1.0

        def on_event(self, kind, leg, s):
            return {}
    with pytest.raises(ValueError, match=r"\['stop'\] are the massive-leg engine's own"):
        check_massive_actuated(get_model("scout2_replica").massive_model, Clashing(("back", "front")))


# -- the bounding controller with its drive on the replica ---------------------------------
#: sweeps past its limit in the back leg's stance (the sweep event), then coasts
U_CTL = np.array([*G, 15.0, 15.0, np.radians(-15.0), np.radians(-15.0)])


@pytest.fixture(scope="module")
def controlled():
    from stridemap.robot.controller import BoundingController
    c = BoundingController(touchdown=G, torque=[15.0, 15.0], sweep_limit=np.radians([-15.0, -15.0]))
    model = get_model("scout2_replica")
    return ReturnMap(model, model.params_type(), actuation=c, compiled=False)


def test_the_bounding_controller_drives_the_replica(controlled):
    P = controlled
    assert P.input_names[2:] == ("back_torque", "front_torque", "back_sweep_limit", "front_sweep_limit")
    s = P.evaluate(X, U_CTL)
    assert s.B.shape == (8, 6)
    assert s.sequence[-1] == "apex" and abs(s.energy_residual) < 1e-9 * s.energy_start
    assert s.flows["battery_energy"] > s.hip_work > 0           # the drive's losses and the auxiliary load
    assert s.flows["sweep_time"].shape == (2,) and (s.flows["sweep_time"] > 0).all()
    # the controller object itself is an input vector
    assert np.array_equal(P.evaluate(X, P.actuation, jacobian=False).next, s.next)


#: the template's example with the legs off their setpoints: at X itself each leg starts at its
#: servo's setpoint at rest, its command exactly 0 (a tie of the drive's polarity at the start, where
#: the exact A, B are off by 3e-5 of the differences)
X_SERVO = X + np.array([0, 0, 0.01, -0.01, 0, 0, 0, 0])


def test_the_controlled_replica_A_B_agree_with_central_differences(controlled):
    """The servo through the drive in flight (its polarity, regime and power-flow events) and the
    sweep in stance: the exact A, B against central differences."""
    s = controlled.evaluate(X_SERVO, U_CTL)
    assert s.flows["limited_time"].min() > 0
    A, B = central(controlled, X_SERVO, U_CTL)
    assert np.abs(s.A - A).max() < 1e-6 * np.abs(A).max()
    assert np.abs(s.B - B).max() < 1e-6 * np.abs(B).max()


@needs_cc
@pytest.mark.slow
def test_the_controlled_replica_compiled_agrees_with_interpreted(controlled):
    model = get_model("scout2_replica")
    c = ReturnMap(model, model.params_type(), actuation=controlled.actuation, compiled=True)
    a, b = c.evaluate(X, U_CTL), controlled.evaluate(X, U_CTL)
    assert a.sequence == b.sequence
    assert np.abs(a.next - b.next).max() < 1e-9 * np.abs(b.next).max()
    for M_a, M_b in ((a.A, b.A), (a.B, b.B)):
        assert np.abs(M_a - M_b).max() < 1e-8 * np.abs(M_b).max()
    assert abs(a.flows["battery_energy"] - b.flows["battery_energy"]) < 1e-9 * b.flows["battery_energy"]
    assert abs(a.energy_residual) < 1e-9 * a.energy_start


def test_the_one_legged_hopper_takes_the_stance_torque():
    """The hopper's own formulation (one leg, the generated impact maps) with the actuation: at its
    template's stance torque (tau_st) the template's map, and a torque input with its B column."""
    m = get_model("massive_hopper")
    P, base = ReturnMap(m, actuation=StanceTorque(), compiled=False), ReturnMap(m, compiled=False)
    x, u = m.example
    assert P.input_names == ("touchdown_angle", "torque")
    a, b = P.evaluate(x, [*u, base.params.tau_st]), base.evaluate(x, u)
    assert np.abs(a.next - b.next).max() < 1e-12 * np.abs(b.next).max()
    s = P.evaluate(x, [*u, 0.5])
    assert s.B.shape == (6, 2) and abs(s.energy_residual) < 1e-9 * s.energy_start
    A, B = central(P, x, np.array([*u, 0.5]))
    assert np.abs(s.B - B).max() < 1e-6 * np.abs(B).max()


# -- an actuation's event at the instant of the leg's stop ----------------------------------
#: a full-mass replica cycle under the controller (servo 8 Hz, ζ = 0.7, through the drive), its
#: back-leg torque held until the stop (sweep limit −15°; Newton with the exact A on the compiled
#: map); U_COINCIDE puts the back leg's sweep limit at its angle at the stop (bisection on the
#: boundary between a sweep removed before the stop and one held to it): the back leg reaches its
#: sweep limit at the instant of its stop
X_COINCIDE = np.array([0.3536333957496308, 0.021710390469753434, 0.28341664422686735, 0.42614244181801364,
                       1.0630163386872582, 0.027394699051822517, 6.06022177698681, 1.238497721644617])
U_COINCIDE = np.array([0.4897267538866765, 0.4737446519352349, 29.077429983653474, 29.4147615584652,
                       -0.09567886774945916, -0.08726646259971647])


def coinciding(compiled):
    from stridemap.robot.controlled import ControlledMap
    d = get_model("scout2_replica").params_type()
    I_hip = d.Iu + d.mu * d.ru ** 2 + d.If + d.mf * (d.l0 - d.cf) ** 2
    w = 2 * np.pi * 8.0
    return ControlledMap(d.replace(kp=I_hip * w * w, kd=2 * 0.7 * I_hip * w), model="scout2_replica",
                         compiled=compiled)


@pytest.mark.slow
def test_a_sweep_limit_at_the_instant_of_the_stop_applies_both():
    """The sweep-limit event and the stop of one leg at one instant (1e-12 s apart): the interpreted
    integrator, which applies one event at a time, applies the stop with the sweep in one transition
    (it lost the stop before, and the leg extended past it); the stride is the cycle it was solved as."""
    s = coinciding(False).evaluate(X_COINCIDE, U_COINCIDE)
    assert s.sequence == ("touchdown_back", "touchdown_front", "liftoff_front", "stop_front", "stop_back", "apex")
    sweep_end = s.event_times["touchdown_back"] + s.sweep_time[0]
    assert abs(sweep_end - s.event_times["stop_back"]) < 1e-9
    assert np.abs(s.next - X_COINCIDE).max() < 1e-8
    assert abs(s.energy_residual) < 1e-9 * s.energy_start


@needs_cc
@pytest.mark.slow
def test_the_coinciding_sweep_and_stop_agree_on_both_paths():
    a, b = coinciding(True).evaluate(X_COINCIDE, U_COINCIDE), coinciding(False).evaluate(X_COINCIDE, U_COINCIDE)
    assert a.sequence == b.sequence
    assert np.abs(a.next - b.next).max() < 1e-9 * np.abs(b.next).max()
    for M_a, M_b in ((a.A, b.A), (a.B, b.B)):
        assert np.abs(M_a - M_b).max() < 1e-8 * np.abs(M_b).max()
    assert abs(a.battery_energy - b.battery_energy) < 1e-9 * b.battery_energy
