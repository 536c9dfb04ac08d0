"""A limit cycle of the Scout II replica (legs with mass) under the bounding controller and its drive:
the default controller of robot/config.py, the legs at 0.4 of Table 2.3's mass and inertia, the flight
servo at 8 Hz and a damping ratio of 0.7 (docs/replica.md, "A homotopy in the leg mass"). The stored
cycle is checked on the interpreted path (the controller-driven replica's functions, no new compiled
library): its residual, its stability and the eigenvalues of the exact A against central differences."""
from __future__ import annotations

import math

import numpy as np
import pytest

from stridemap import ReturnMap, get_model
from stridemap.robot.config import build

EPS = 0.4                      # the legs' share of Table 2.3's mass and inertia
SERVO_HZ, SERVO_ZETA = 8.0, 0.7
#: the cycle's apex (y, θ, φ_b, φ_f, ẋ, θ̇, φ̇_b, φ̇_f) with the flight servo through the drive, Newton
#: with the exact A on the interpreted map (residual 8.3e-13)
CYCLE = np.array([0.3558384513531549, 0.015295969349714562, 0.2645125906725895, 0.37510067804938324,
                  1.1384118754755088, -0.4029239411634133, 6.116203116611454, 1.5985404476441023])


def scaled_params(model, eps=EPS):
    """The replica's parameters with legs of eps × the template's masses and inertias and the servo of
    SERVO_HZ, SERVO_ZETA for the leg's inertia about its hip (kp = I ω², kd = 2 ζ I ω)."""
    d = model.params_type()
    I_hip = d.Iu + d.mu * d.ru ** 2 + d.If + d.mf * (d.l0 - d.cf) ** 2
    w, I = 2 * math.pi * SERVO_HZ, eps * I_hip
    return model.params_type(mu=eps * d.mu, mf=eps * d.mf, Iu=eps * d.Iu, If=eps * d.If, kp=I * w * w,
                             kd=2 * SERVO_ZETA * I * w)


@pytest.fixture(scope="module")
def cycle_map():
    model = get_model("scout2_replica")
    c = build({}).controller
    return ReturnMap(model, scaled_params(model), actuation=c, compiled=False), np.asarray(c.inputs(), float)


@pytest.mark.slow
def test_the_stored_cycle_is_a_fixed_point_of_the_interpreted_map(cycle_map):
    P, u = cycle_map
    s = P.evaluate(CYCLE, u)
    assert np.abs(s.next - CYCLE).max() < 1e-9
    assert s.sequence == ("touchdown_front", "touchdown_back", "liftoff_front", "stop_front", "stop_back", "apex")
    assert abs(s.energy_residual) < 1e-9 * s.energy_start
    assert np.abs(np.linalg.eigvals(s.A)).max() < 0.6          # stable: ρ = 0.558
    assert s.flows["battery_energy"] > s.hip_work > 0


@pytest.mark.slow
def test_the_cycle_eigenvalues_agree_with_central_differences(cycle_map):
    P, u = cycle_map
    s = P.evaluate(CYCLE, u)
    h = 1e-6
    A = np.column_stack([(P(CYCLE + h * e, u) - P(CYCLE - h * e, u)) / (2 * h) for e in np.eye(8)])
    assert np.abs(s.A - A).max() < 1e-6 * np.abs(A).max()
    ev, ev_fd = (np.sort_complex(np.linalg.eigvals(M)) for M in (s.A, A))
    key = lambda e: (round(abs(e), 6), e.imag)
    ev, ev_fd = sorted(ev, key=key), sorted(ev_fd, key=key)
    assert np.abs(np.array(ev) - np.array(ev_fd)).max() < 1e-5


#: a cycle at Table 2.3's full leg mass with the default sweep limits (−5°) and the flight servo through the
#: drive (a controller found by a held-torque branch as in docs/replica.md, whose "limits restored" cycle is
#: another of this kind), Newton with the exact A on the interpreted map (residual 2.6e-13)
FULL_CYCLE = np.array([0.3540309161639255, 0.022546014372063654, 0.28901609692208213, 0.42632397687278073,
                       1.0449245711536606, 0.024174475707706658, 6.06283852990889, 1.1938545451292628])
FULL_INPUTS = np.array([0.4895465645436306, 0.4737743295451564, 29.077720718143663, 29.4147793244371,
                        -0.08726646259971647, -0.08726646259971647])


@pytest.mark.slow
def test_a_full_mass_cycle_with_the_default_sweep_limits_is_unstable():
    model = get_model("scout2_replica")
    c = build({}).controller.with_inputs(FULL_INPUTS)
    P = ReturnMap(model, scaled_params(model, 1.0), actuation=c, compiled=False)
    assert P.params.mu == model.params_type().mu                                  # the full leg mass
    s = P.evaluate(FULL_CYCLE, FULL_INPUTS)
    assert np.abs(s.next - FULL_CYCLE).max() < 1e-9
    assert s.sequence == ("touchdown_back", "touchdown_front", "liftoff_front", "stop_front", "stop_back", "apex")
    # the back leg's torque is removed at its sweep limit before its stop: away from the coincidence, A two-sided
    t_cut = s.event_times["stop_back"] - (s.event_times["touchdown_back"] + s.sweep_time[0])
    assert 5e-4 < t_cut < 1.2e-3
    h = 1e-6
    A = np.column_stack([(P(FULL_CYCLE + h * e, FULL_INPUTS) - P(FULL_CYCLE - h * e, FULL_INPUTS)) / (2 * h)
                         for e in np.eye(8)])
    assert np.abs(s.A - A).max() < 1e-6 * np.abs(A).max()
    rho, rho_fd = (np.abs(np.linalg.eigvals(M)).max() for M in (s.A, A))
    assert rho == pytest.approx(1.3682, abs=1e-3) and rho_fd == pytest.approx(rho, abs=1e-5)   # unstable
