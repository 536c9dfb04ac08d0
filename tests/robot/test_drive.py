"""The Section 2.6 drive: thesis numbers, four quadrants, shared battery sag, regime switches."""
import itertools
import math

import casadi as ca
import numpy as np
import pytest
from scipy.optimize import brentq

from stridemap.robot.drive import (DriveParams, LegRegime, battery_voltage, command_current, drive, leg_drive,
                             no_load_speed, regime_indicator, regimes_at, stall_torque, torque_speed_slope)

P = DriveParams()


def reference_circuit(p, torques, speeds):
    """Independent solution of the circuit of Fig. 2.12: bisection on V_b with explicit min().

    Each motor's supply current is min(|i_cmd|, (V_b - s K_w w)/R_A) (the amplifier cannot give
    more than the battery voltage allows); V_b = V_nom - R_in sum(i_s).
    """
    n, N = p.motors_per_leg, p.gear_ratio
    eta = p.efficiency
    cmds = [t / (n * eta * N * p.K_T) for t in torques]

    def supply(V):
        out = []
        for i, w in zip(cmds, speeds):
            s = np.sign(i)
            out.append(0.0 if s == 0 else min(abs(i), (V - s * p.K_omega * N * w) / p.R_A))
        return out

    V = brentq(lambda V: V - (p.V_nom - p.R_in * (p.i_aux + n * sum(supply(V)))), -100, 100, xtol=1e-15, rtol=1e-15)
    torques_out = []
    for i, w, i_s in zip(cmds, speeds, supply(V)):
        s = np.sign(i)
        cur = s * i_s
        tau_m = p.K_T * cur
        driving = tau_m * w >= 0
        torques_out.append(n * N * tau_m * (eta if driving else 1 / eta))
    return V, torques_out


# -- thesis numbers -----------------------------------------------------------------------------

def test_thesis_constants_are_the_defaults():
    assert (P.V_nom, P.R_in, P.i_max) == (24.4, 0.15, 12.0)                       # Eq. 2.49 fit, Sec. 2.6.2
    assert P.gear_ratio == pytest.approx(72.38 * 48 / 34)                          # Table 2.3
    assert P.efficiency == pytest.approx(0.68 * 0.96)
    assert P.n_motors == 4 and P.motors_per_leg == 2


def test_no_load_speed_stall_torque_and_slope_eqs_2_50_to_2_53():
    p = P.replace(R_in=0.0)        # ideal battery: the terminal voltage is V_nom
    for V in (24.4, 18.0):
        pv = p.replace(V_nom=V)
        # the motor-shaft torque of the voltage-limited regime (Eq. 2.54, second line) at hip speed w
        def shaft_torque(w):
            out = leg_drive(pv, 1.0, w, LegRegime(1, limited=True), V)
            return out.current * pv.K_T

        w0 = no_load_speed(pv, V) / pv.gear_ratio          # hip speed of the no-load motor speed
        assert shaft_torque(w0) == pytest.approx(0.0, abs=1e-14)
        assert shaft_torque(0.0) == pytest.approx(stall_torque(pv, V), rel=1e-14)
        assert stall_torque(pv, V) == pytest.approx(pv.K_T * V / pv.R_A)
        assert no_load_speed(pv, V) == pytest.approx(V / pv.K_omega)
        # slope dw/dtau of the torque-speed line, in motor-shaft units (Eq. 2.53), the same at both voltages
        w1, w2 = 0.3 * w0, 0.7 * w0
        slope = (w2 - w1) * pv.gear_ratio / (shaft_torque(w2) - shaft_torque(w1))
        assert slope == pytest.approx(torque_speed_slope(pv), rel=1e-12)
    assert torque_speed_slope(P) == pytest.approx(-P.R_A / (P.K_omega * P.K_T))


def test_current_mode_limit_speed_eq_2_55():
    # omega_max = (V_b - R_A i)/K_omega: the regime indicator is zero exactly there (one leg, ideal battery)
    p = P.replace(R_in=0.0)
    tau = 30.0
    i = command_current(p, tau)
    w_max = (p.V_nom - p.R_A * i) / p.K_omega / p.gear_ratio
    g = regime_indicator(p, tau, w_max, LegRegime(1), p.V_nom)
    assert abs(g) < 1e-12
    assert regimes_at(p, [tau], [w_max * (1 - 1e-9)])[0].limited is False
    assert regimes_at(p, [tau], [w_max * (1 + 1e-9)])[0].limited is True


# -- the four quadrants ---------------------------------------------------------------------------

@pytest.mark.parametrize("s_tau,s_w", list(itertools.product([1, -1], [1, -1])))
def test_four_quadrants_in_current_mode(s_tau, s_w):
    tau, w = 15.0 * s_tau, 0.8 * s_w
    reg = regimes_at(P, [tau], [w])
    out = drive(P, [tau], [w], reg)
    leg = out.legs[0]
    assert not reg[0].limited
    driving = s_tau == s_w                           # quadrants 1 and 3
    assert reg[0].driving is driving
    expected = tau if driving else tau / P.efficiency ** 2
    assert leg.torque == pytest.approx(expected, rel=1e-14)
    # series amplifier: the battery supplies |i_cmd| in every current-mode quadrant (no regeneration)
    assert leg.supply_current == pytest.approx(abs(command_current(P, tau)), rel=1e-14)
    assert leg.mechanical_power * (1 if driving else -1) > 0
    # odd symmetry: reversing command and speed reverses the torque, keeps the battery
    mirror = drive(P, [-tau], [-w], regimes_at(P, [-tau], [-w]))
    assert mirror.legs[0].torque == pytest.approx(-leg.torque, rel=1e-14)
    assert mirror.battery_voltage == pytest.approx(out.battery_voltage, rel=1e-14)


def test_voltage_limited_regime_and_regeneration_beyond_no_load():
    tau = 30.0
    w_nl = no_load_speed(P, P.V_nom) / P.gear_ratio
    for w, regen in ((0.85 * w_nl, False), (1.2 * w_nl, True)):
        reg = regimes_at(P, [tau, 0.0], [w, 0.0])
        out = drive(P, [tau, 0.0], [w, 0.0], reg)
        leg = out.legs[0]
        assert reg[0].limited
        assert leg.motor_voltage == pytest.approx(out.battery_voltage, rel=1e-14)   # ideal conductor
        if regen:       # beyond the no-load speed the current reverses: a braking torque, back-driven (1/eta)
            assert leg.torque < 0 and leg.mechanical_power < 0
        else:
            assert 0 < leg.torque < tau
        assert (leg.supply_current < 0) is regen and (out.battery_voltage > P.V_nom) is regen
        assert reg[0].driving is (not regen)
        V, ref = reference_circuit(P, [tau, 0.0], [w, 0.0])
        assert out.battery_voltage == pytest.approx(V, rel=1e-13)
        assert leg.torque == pytest.approx(ref[0], rel=1e-12)


# -- battery sag shared by the motors -------------------------------------------------------------

def test_battery_sag_is_shared_by_all_motors():
    tau = 20.0
    i = command_current(P, tau)
    one = drive(P, [tau, 0.0], [0.0, 0.0], regimes_at(P, [tau, 0.0], [0.0, 0.0]))
    two = drive(P, [tau, tau], [0.0, 0.0], regimes_at(P, [tau, tau], [0.0, 0.0]))
    assert one.battery_voltage == pytest.approx(P.V_nom - P.R_in * 2 * i, rel=1e-14)    # 2 motors
    assert two.battery_voltage == pytest.approx(P.V_nom - P.R_in * 4 * i, rel=1e-14)    # 4 motors
    # a saturated leg gets less torque when the other leg loads the battery
    tau, w = 40.0, 4.0
    alone = drive(P, [tau, 0.0], [w, 0.0], regimes_at(P, [tau, 0.0], [w, 0.0])).legs[0].torque
    shared = drive(P, [tau, 40.0], [w, 0.5], regimes_at(P, [tau, 40.0], [w, 0.5])).legs[0].torque
    assert shared < alone < tau
    V, ref = reference_circuit(P, [tau, 40.0], [w, 0.5])
    assert shared == pytest.approx(ref[0], rel=1e-12)


@pytest.mark.parametrize("seed", range(6))
def test_random_operating_points_match_the_reference_circuit(seed):
    rng = np.random.default_rng(seed)
    p = P.replace(R_in=float(rng.uniform(0, 0.5)), i_aux=float(rng.uniform(0, 3)))
    torques = list(rng.uniform(-1, 1, 2) * p.max_hip_torque)
    speeds = list(rng.uniform(-4, 4, 2))
    try:
        reg = regimes_at(p, torques, speeds)
    except ValueError as exc:                     # driven backwards beyond the battery: outside the model
        assert "outside the drive model" in str(exc)
        return
    out = drive(p, torques, speeds, reg)
    V, ref = reference_circuit(p, torques, speeds)
    assert out.battery_voltage == pytest.approx(V, rel=1e-12)
    for leg, r in zip(out.legs, ref):
        assert leg.torque == pytest.approx(r, rel=1e-11, abs=1e-12)
    # the power balance of the electrical side: battery = motor terminals + amplifier losses; source = battery + R_in i_b^2
    n = p.motors_per_leg
    amp = sum(n * (out.battery_voltage * leg.supply_current - leg.motor_voltage * leg.current) for leg in out.legs)
    terminals = sum(n * leg.motor_voltage * leg.current for leg in out.legs)
    assert out.battery_power - p.i_aux * out.battery_voltage == pytest.approx(terminals + amp, rel=1e-12, abs=1e-9)
    assert amp >= -1e-9
    assert out.source_power == pytest.approx(out.battery_power + p.R_in * out.battery_current ** 2, rel=1e-12)
    for leg, w, rg in zip(out.legs, speeds, reg):
        # motor: terminal power = copper loss + shaft power (K_omega = K_T); hip = shaft power x eta^(+-1)
        shaft = n * p.K_T * leg.current * p.gear_ratio * w
        assert n * leg.motor_voltage * leg.current == pytest.approx(leg.copper_loss + shaft, rel=1e-12, abs=1e-9)
        eta = p.efficiency if rg.driving else 1 / p.efficiency
        assert leg.mechanical_power == pytest.approx(eta * shaft, rel=1e-12, abs=1e-12)


# -- the regime switch as an event ----------------------------------------------------------------

def test_regime_indicator_is_zero_at_the_switch_and_torque_continuous():
    torques = [-25.0, -10.0]
    other = -1.5

    def g_current(w):
        regs = [LegRegime(-1), LegRegime(-1)]
        V = battery_voltage(P, torques, [w, other], regs)
        return regime_indicator(P, torques[0], w, regs[0], V)

    w_star = brentq(g_current, -6.0, 0.0, xtol=1e-15)
    assert regimes_at(P, torques, [w_star + 1e-7, other])[0].limited is False
    assert regimes_at(P, torques, [w_star - 1e-7, other])[0].limited is True
    cur = drive(P, torques, [w_star, other], (LegRegime(-1), LegRegime(-1)))
    lim = drive(P, torques, [w_star, other], (LegRegime(-1, limited=True), LegRegime(-1)))
    assert abs(cur.legs[0].regime_indicator) < 1e-11 and abs(lim.legs[0].regime_indicator) < 1e-11
    assert lim.legs[0].torque == pytest.approx(cur.legs[0].torque, rel=1e-12)
    assert lim.legs[0].torque == pytest.approx(torques[0], rel=1e-12)
    assert lim.battery_voltage == pytest.approx(cur.battery_voltage, rel=1e-13)
    assert lim.legs[1].torque == pytest.approx(cur.legs[1].torque, rel=1e-13)
    # away from the switch the limited-regime indicator is the current-mode one / (1 + n R_in / R_A)
    w = w_star - 0.2
    c2 = drive(P, torques, [w, other], (LegRegime(-1), LegRegime(-1))).legs[0].regime_indicator
    l2 = drive(P, torques, [w, other], (LegRegime(-1, limited=True), LegRegime(-1))).legs[0].regime_indicator
    assert c2 < 0 and l2 < 0
    assert l2 == pytest.approx(c2 / (1 + P.motors_per_leg * P.R_in / P.R_A), rel=1e-12)
    # delivered torque, as a function of speed through the switch: continuous, slope changes
    eps = 1e-8
    lo = drive(P, torques, [w_star - eps, other], regimes_at(P, torques, [w_star - eps, other])).legs[0].torque
    hi = drive(P, torques, [w_star + eps, other], regimes_at(P, torques, [w_star + eps, other])).legs[0].torque
    assert abs(hi - lo) < 1e-6


def test_power_flow_switch_in_the_limited_regime_is_at_no_load_speed():
    tau = 20.0
    w_nl_hip = lambda V: no_load_speed(P, V) / P.gear_ratio
    reg = LegRegime(1, limited=True)
    V = battery_voltage(P, [tau, 0.0], [w_nl_hip(P.V_nom), 0.0], [reg, LegRegime(0)])
    out = leg_drive(P, tau, w_nl_hip(V), reg, V)
    assert abs(out.power_flow_indicator) < 1e-12 and abs(out.torque) < 1e-12


# -- CasADi symbols -------------------------------------------------------------------------------

def test_functions_accept_casadi_symbols_and_agree_with_floats():
    T = ca.SX.sym("T", 2)
    w = ca.SX.sym("w", 2)
    for regs in itertools.product([LegRegime(-1), LegRegime(-1, True), LegRegime(-1, False, False)],
                                  [LegRegime(-1), LegRegime(-1, True), LegRegime(0)]):
        out = drive(P, [T[0], T[1]], [w[0], w[1]], regs)
        f = ca.Function("f", [T, w], [ca.vertcat(out.legs[0].torque, out.legs[1].torque, out.battery_voltage,
                                                 out.legs[0].regime_indicator, out.battery_power)])
        tv = [-20.0, 0.0 if regs[1].polarity == 0 else -12.0]
        wv = [-2.0, -1.0]
        num = drive(P, tv, wv, regs)
        ref = [num.legs[0].torque, num.legs[1].torque, num.battery_voltage, num.legs[0].regime_indicator,
               num.battery_power]
        assert np.allclose(np.array(f(tv, wv)).ravel(), ref, rtol=1e-14, atol=1e-14)
        # exact derivative of the delivered torque wrt speed and command vs central differences
        J = ca.Function("J", [T, w], [ca.jacobian(out.legs[0].torque, ca.vertcat(T, w))])(tv, wv).full().ravel()
        h = 1e-6
        for k in range(4):
            x = np.r_[tv, wv].astype(float)
            xp, xm = x.copy(), x.copy()
            xp[k] += h
            xm[k] -= h
            fd = (float(f(xp[:2], xp[2:])[0]) - float(f(xm[:2], xm[2:])[0])) / (2 * h)
            assert J[k] == pytest.approx(fd, rel=1e-7, abs=1e-8)


# -- bad input ------------------------------------------------------------------------------------

@pytest.mark.parametrize("field,value,msg", [
    ("R_in", -0.1, "'R_in' must be >= 0"), ("R_A", 0.0, "'R_A' must be > 0"), ("K_T", -1.0, "'K_T' must be > 0"),
    ("V_nom", math.nan, "'V_nom' must be finite"), ("i_max", 0.0, "'i_max' must be > 0"),
    ("planetary_efficiency", 1.2, "'planetary_efficiency' is an efficiency"),
    ("sprocket_efficiency", 0.0, "'sprocket_efficiency' is an efficiency"),
    ("motors_per_leg", 0, "'motors_per_leg' must be >= 1"), ("n_motors", 2.5, "'n_motors' must be a whole number"),
    ("n_motors", 1, "'n_motors' .* must be >= 'motors_per_leg'"), ("K_omega", "x", "'K_omega' must be a real number"),
])
def test_bad_drive_parameters(field, value, msg):
    with pytest.raises(ValueError, match=msg):
        DriveParams(**{field: value})


def test_bad_drive_calls():
    with pytest.raises(ValueError, match="above the amplifier peak i_max = 12 A"):
        command_current(P, 1.01 * P.max_hip_torque)
    assert command_current(P, P.max_hip_torque) == pytest.approx(P.i_max)
    with pytest.raises(ValueError, match="regime polarity 1 does not match"):
        drive(P, [-5.0], [0.0], [LegRegime(1)])
    with pytest.raises(ValueError, match="exceed the 4 motors on the battery"):
        drive(P, [1.0] * 3, [0.0] * 3, [LegRegime(1)] * 3)
    with pytest.raises(ValueError, match="polarity. must be -1, 0 or"):
        LegRegime(2)
    with pytest.raises(ValueError, match="outside the drive model"):
        regimes_at(P, [30.0], [-9.0])                 # hip driven back far beyond the no-load speed
    with pytest.raises(ValueError, match="unknown drive parameter"):
        P.replace(R=1.0)


def test_flag_form_equals_the_regime_form_in_every_regime():
    """drive_flags (regime as 0/1 symbols, for the hybrid ODE) == drive (LegRegime) everywhere."""
    from stridemap.robot.drive import drive_flags
    T, w = ca.SX.sym("T", 2), ca.SX.sym("w", 2)
    pol, lim, drv = ca.SX.sym("s", 2), ca.SX.sym("l", 2), ca.SX.sym("d", 2)
    out = drive_flags(P, [T[0], T[1]], [w[0], w[1]], [pol[0], pol[1]], [lim[0], lim[1]], [drv[0], drv[1]])
    f = ca.Function("f", [T, w, pol, lim, drv], [ca.vertcat(
        *[getattr(leg, k) for leg in out.legs for k in ("torque", "current", "supply_current", "motor_voltage",
                                                        "regime_indicator", "mechanical_power", "electrical_power")],
        out.battery_voltage, out.battery_power)])
    choices = [LegRegime(s, l, d) for s in (-1, 1) for l in (False, True) for d in (False, True)] + [LegRegime(0)]
    wv = [-2.5, 1.5]
    for r0, r1 in itertools.product(choices, repeat=2):
        tv = [18.0 * r0.polarity, 25.0 * r1.polarity]
        ref = drive(P, tv, wv, (r0, r1))
        expect = [getattr(leg, k) for leg in ref.legs for k in ("torque", "current", "supply_current", "motor_voltage",
                                                                 "regime_indicator", "mechanical_power",
                                                                 "electrical_power")]
        for k, r in enumerate((r0, r1)):
            if r.polarity == 0:            # the flag form has no special case for an idle leg's indicator
                expect[7 * k + 4] = P.motors_per_leg * P.efficiency * P.gear_ratio * P.K_T / P.R_A * ref.battery_voltage
        expect += [ref.battery_voltage, ref.battery_power]
        got = np.array(f(tv, wv, [r0.polarity, r1.polarity], [int(r0.limited), int(r1.limited)],
                         [int(r0.driving), int(r1.driving)])).ravel()
        assert np.allclose(got, expect, rtol=1e-13, atol=1e-12), (r0, r1)
