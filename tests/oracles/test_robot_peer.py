"""The controlled robot against an independent implementation (tests/oracles/peer_robot.py).

The peer integrates the robot written from the documentation alone (the body on massless spring
legs, the bounding controller, the Section 2.6 drive) with plain scipy DOP853 at
rtol = atol = 1e-12, every contact, sweep-limit and drive switch an event; it shares no code with
stridemap. Checked on every configuration: the next apex, the stride time and advance, the event
sequence and times, the lift-off angles, the hip work, the damper loss, the battery energy and the
time each leg swept and was voltage-limited, to 1e-9 (energies relative to max(1 J, |W|)); and
on four of them the map's exact A and B against central differences of the peer.

The configurations cover damping 0, 45 and 90 N s/m, both sweep references, current-mode,
voltage-limited and back-driven sweeps (and their switches), a leg without torque, a stance whose
sweep limit is already passed at touchdown, an auxiliary battery load, another drive, the event
sequences double_stance, front_first, back_first_back_last and mid_flight, the monopod with a hip
torque, and the strides both refuse. Each convention of docs/robot-guide.md ("Conventions of the
controlled robot") has a test here that fails if either implementation drops it. Last, the constant
hip torque τ that the monopod and the damped SLIP declare (their template parameter, no drive)
against the peer's ideal torque source.
"""
import math
import re
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
import peer_robot as peer  # noqa: E402

from stridemap import get_model  # noqa: E402
from stridemap.errors import StrideError  # noqa: E402
from stridemap.robot.controlled import ControlledMap  # noqa: E402
from stridemap.robot.drive import DriveParams  # noqa: E402

DEG = math.pi / 180
TOL = 1e-9
#: the default cycle of `stridemap simulate scout2` (docs/robot.md)
DEFAULT_APEX = [0.35005888, 1.46493 * DEG, 1.3999869, -11.4744 * DEG]
DEFAULT_CTRL = ([25.065, 23.728], [27.0, 29.3], [-5.0, -5.0])

#: name: (model, b [N s/m], drive overrides, sweep reference, apex, touchdown [deg], torque [N m],
#: sweep limit [deg], label of the event sequence)
CASES = {
    "b90-current-mode": ("scout2", 90.0, {}, "body", [0.33, 0.0, 1.0, 1.5], [24, 10], [15, 15], [0, 0],
                         "double_stance"),
    "b0-current-mode": ("scout2", 0.0, {}, "body", [0.33, 0.0, 1.0, 1.5], [24, 10], [15, 15], [0, 0],
                        "double_stance"),
    "b45-current-mode": ("scout2", 45.0, {}, "body", [0.33, 0.0, 1.0, 1.5], [24, 10], [15, 15], [0, 0],
                         "double_stance"),
    "default-cycle": ("scout2", 90.0, {}, "body", DEFAULT_APEX, *DEFAULT_CTRL, "front_first"),
    "default-cycle-ground": ("scout2", 90.0, {}, "ground", DEFAULT_APEX, *DEFAULT_CTRL, "front_first"),
    "cycle-A": ("scout2", 90.0, {}, "body", [0.3486, 1.52 * DEG, 1.4110, -8.95 * DEG], [25.08, 23.73],
                [23.99, 26.35], [-5, -5], "back_first_back_last"),
    # voltage-limited from touchdown, back-driven and driving again (docs/robot-guide.md, 2 m/s)
    "2ms-limited": ("scout2", 90.0, {}, "body", [0.36, 0.0, 2.0, 0.0], [18, 18], [40, 40], [-10, -10],
                    "double_stance"),
    # (pitched a little: at θ = 0 with equal touchdown angles both legs touch down at once, a kink of P)
    "2ms-back-driven": ("scout2", 45.0, {}, "body", [0.36, 0.02, 2.0, 0.0], [18, 18], [3, 3], [-15, -15],
                        "double_stance"),
    # the back leg touches down behind its sweep limit (hip angle 25.065° − θ < 24.9°): no torque
    "passed-at-touchdown": ("scout2", 90.0, {}, "body", DEFAULT_APEX, [25.065, 23.728], [27.0, 29.3],
                            [24.9, -5.0], "front_first"),
    "back-leg-no-torque": ("scout2", 90.0, {}, "body", DEFAULT_APEX, [25.065, 23.728], [0.0, 29.3],
                           [-5.0, -5.0], "front_first"),
    "auxiliary-load": ("scout2", 90.0, {"i_aux": 0.5}, "body", DEFAULT_APEX, *DEFAULT_CTRL, "front_first"),
    "weak-battery": ("scout2", 45.0, {"R_in": 0.4, "V_nom": 22.0}, "ground", [0.35, 0.0, 1.3, 0.0], [24, 22],
                     [25, 25], [-8, -8], "front_first"),
    # the front leg becomes voltage-limited at once when the back touches down (the battery sags)
    "regime-at-touchdown": ("scout2", 90.0, {}, "body", [0.34, 0.0, 1.2, 0.0], [22, 20], [40, 40], [-5, -5],
                            "front_first"),
    # the back leg returns to current mode at once when the front reaches its sweep limit ...
    "regime-at-sweep-limit": ("scout2", 90.0, {}, "body", [0.34, 0.0, 1.2, -0.3], [25, 23], [30, 30],
                              [-5, -5], "front_first"),
    # ... and when the front lifts off still sweeping
    "regime-at-liftoff": ("scout2", 90.0, {}, "body", [0.35, 0.0, 1.3, 0.0], [24, 22], [25, 25], [-8, -8],
                          "front_first"),
    "fig310-pitching": ("scout2", 0.0, {}, "body", [0.3283, 0.0, 1.411, 143.57 * DEG], [16, 12], [5, 5],
                        [-10, -10], "double_stance"),
    "mid-flight": ("scout2", 45.0, {}, "body", [0.35, 0.0, 1.2, 3.0], [20, 20], [10, 10], [-5, -5],
                   "mid_flight"),
    "monopod": ("monopod", 100.0, {}, "body", [1.1, 0.0, 4.5, 0.07], [22], [20], [-10], "hop"),
    "monopod-ground": ("monopod", 100.0, {}, "ground", [1.1, 0.0, 4.5, 0.07], [22], [40], [-5], "hop"),
}
#: strides both refuse: (model, b, apex, touchdown, torque, sweep limit, error, leg)
REFUSED = {
    "retouch-back": ("scout2", 90.0, [0.35, 0.0, 1.2, 3.0], [20, 20], [10, 10], [-5, -5], "ExtraTouchdownError",
                     "back"),
    "retouch-front": ("scout2", 45.0, [0.35, 0.0, 1.2, -3.0], [20, 20], [10, 10], [-5, -5],
                      "ExtraTouchdownError", "front"),
    # the back hip descends as the back leg lifts off: the held leg is at the ground at once
    "retouch-at-liftoff": ("scout2", 45.0, [0.33, 0.0, 2.0, 2.0], [14, 10], [10, 10], [-5, -5],
                           "ExtraTouchdownError", "back"),
    "no-apex": ("scout2", 45.0, [0.35, 0.0, 1.2, 4.0], [20, 20], [10, 10], [-5, -5], "NoApexError", None),
}
_MAPS = {}


def engine(model, b, drive, reference):
    key = (model, b, tuple(sorted(drive.items())), reference)
    if key not in _MAPS:
        m = get_model(model)
        _MAPS[key] = ControlledMap(m.params_type(b=b), model=m, drive=DriveParams(**drive),
                                   sweep_reference=reference)
    return _MAPS[key]


def peer_body(model, b):
    return peer.scout2_body(b) if model == "scout2" else peer.monopod_body(b=b)


def both(model, b, drive, reference, x, td, torque, sweep):
    """(engine stride, peer stride) of one configuration (angles in degrees)."""
    u = np.r_[np.deg2rad(td), torque, np.deg2rad(sweep)]
    s = engine(model, b, drive, reference).evaluate(x, u, jacobian=False)
    ctrl = peer.PeerController(tuple(np.deg2rad(td)), tuple(float(t) for t in torque),
                               tuple(np.deg2rad(sweep)), reference)
    p = peer.stride(peer_body(model, b), peer.PeerDrive().replace(**drive), ctrl, x)
    return s, p


def energy_close(a, b):
    return abs(a - b) <= TOL * max(1.0, abs(a))


#: the configurations of the fast run (the others are slow: a map is built per damping, drive and reference)
FAST = ("default-cycle", "passed-at-touchdown", "back-leg-no-torque", "regime-at-touchdown")


@pytest.mark.parametrize("name", [n if n in FAST else pytest.param(n, marks=pytest.mark.slow) for n in CASES])
def test_stride_agrees_with_the_peer(name):
    model, b, drive, ref, x, td, torque, sweep, label = CASES[name]
    s, p = both(model, b, drive, ref, x, td, torque, sweep)
    assert s.label == label and s.sequence == p.label_sequence
    np.testing.assert_allclose(s.next, p.next, rtol=0, atol=TOL)
    np.testing.assert_allclose(s.liftoff, p.liftoff, rtol=0, atol=TOL)
    assert abs(s.stride_time - p.stride_time) <= TOL and abs(s.x_advance - p.x_advance) <= TOL
    for event in s.sequence:
        assert abs(s.event_times[event] - p.event_times[event]) <= TOL, event
    np.testing.assert_allclose(s.sweep_time, p.sweep_time, rtol=0, atol=TOL)
    np.testing.assert_allclose(s.limited_time, p.limited_time, rtol=0, atol=TOL)
    for what in ("hip_work", "damper_loss", "battery_energy", "energy_start", "energy_end"):
        assert energy_close(getattr(s, what), getattr(p, what)), (what, getattr(s, what), getattr(p, what))
    assert abs(p.energy_end - p.energy_start - (p.hip_work - p.damper_loss)) <= TOL * p.energy_start


@pytest.mark.slow
def test_the_configurations_cover_what_they_claim():
    """Every drive regime, switch and sequence named in the module docstring occurs (in the peer)."""
    seen, labels = set(), set()
    for name, (model, b, drive, ref, x, td, torque, sweep, label) in CASES.items():
        ctrl = peer.PeerController(tuple(np.deg2rad(td)), tuple(map(float, torque)),
                                   tuple(np.deg2rad(sweep)), ref)
        p = peer.stride(peer_body(model, b), peer.PeerDrive().replace(**drive), ctrl, x)
        seen |= {e.split("_", 1)[-1] if "_" in e else e for _, e in p.events}
        labels.add(label)
        if p.redecided:
            seen.add("redecided")
    assert {"limited", "current_mode", "back_driven", "driving", "sweep_limit", "redecided"} <= seen
    assert {"double_stance", "front_first", "back_first_back_last", "mid_flight", "hop"} <= labels
    assert {c[1] for c in CASES.values()} >= {0.0, 45.0, 90.0}
    assert {c[3] for c in CASES.values()} == {"body", "ground"}


@pytest.mark.slow
@pytest.mark.parametrize("name", ["default-cycle", "2ms-back-driven", "regime-at-touchdown", "monopod"])
def test_exact_jacobians_agree_with_central_differences_of_the_peer(name):
    """A = ∂P/∂x and B = ∂P/∂u (touchdown angles, torques, sweep limits) of the map against central
    differences (h = 1e-5) of the peer; the event sequence stays put, so the error is O(h²)."""
    model, b, drive, ref, x, td, torque, sweep, _ = CASES[name]
    u = np.r_[np.deg2rad(td), torque, np.deg2rad(sweep)]
    s = engine(model, b, drive, ref).evaluate(x, u)
    nl = len(td)

    def P(x, u):
        ctrl = peer.PeerController(tuple(u[:nl]), tuple(u[nl:2 * nl]), tuple(u[2 * nl:]), ref)
        return peer.stride(peer_body(model, b), peer.PeerDrive().replace(**drive), ctrl, x).next

    h, x = 1e-5, np.asarray(x, dtype=float)
    A = np.column_stack([(P(x + h * e, u) - P(x - h * e, u)) / (2 * h) for e in np.eye(len(x))])
    B = np.column_stack([(P(x, u + h * e) - P(x, u - h * e)) / (2 * h) for e in np.eye(len(u))])
    assert np.abs((A - s.A) / np.maximum(1.0, np.abs(s.A))).max() < 1e-6
    assert np.abs((B - s.B) / np.maximum(1.0, np.abs(s.B))).max() < 1e-6


# -- the conventions (docs/robot-guide.md, "Conventions of the controlled robot") ------------------------
def test_battery_energy_is_at_the_terminals_with_the_auxiliary_load_for_the_whole_stride():
    """With no torque commanded the drive draws nothing, so W_el = (V_nom − R_in i_aux) i_aux × stride time."""
    i_aux = 0.5
    R = engine("scout2", 0.0, {"i_aux": i_aux}, "body")
    s = R.evaluate([0.3283, 0.0, 1.411, 143.57 * DEG], np.r_[np.deg2rad([16, 12]), 0.0, 0.0, 0.0, 0.0],
                   jacobian=False)
    d = DriveParams(i_aux=i_aux)
    assert s.hip_work == 0.0 and abs(s.battery_energy - (d.V_nom - d.R_in * i_aux) * i_aux * s.stride_time) < 1e-12
    # with torque: the auxiliary load adds its flight share too (the peer draws it for the whole stride)
    s0, _ = both("scout2", 90.0, {}, "body", DEFAULT_APEX, *DEFAULT_CTRL)
    s1, p1 = both("scout2", 90.0, {"i_aux": i_aux}, "body", DEFAULT_APEX, *DEFAULT_CTRL)
    assert energy_close(s1.battery_energy, p1.battery_energy)
    assert s1.battery_energy - s0.battery_energy > 0.9 * (d.V_nom - d.R_in * i_aux) * i_aux * s1.stride_time


@pytest.mark.parametrize("name", ["regime-at-touchdown", *(pytest.param(n, marks=pytest.mark.slow)
                                                           for n in ("regime-at-sweep-limit", "regime-at-liftoff"))])
def test_the_drive_regime_is_decided_afresh_when_another_leg_changes_the_current(name):
    """At the other leg's touchdown (sweep limit, lift-off) the sweeping leg's regime jumps: the
    battery sags (recovers), so its indicator changes sign at the event, not by a zero crossing."""
    model, b, drive, ref, x, td, torque, sweep, _ = CASES[name]
    s, p = both(model, b, drive, ref, x, td, torque, sweep)
    assert p.redecided, "the configuration no longer exercises the rule"
    t_event, leg, old, new = p.redecided[0]
    assert old.limited != new.limited
    np.testing.assert_allclose(s.next, p.next, rtol=0, atol=TOL)
    np.testing.assert_allclose(s.limited_time, p.limited_time, rtol=0, atol=TOL)


def test_a_stance_whose_sweep_limit_is_passed_at_touchdown_gets_no_torque():
    """The back leg touches down with torque 27 N m commanded but its hip angle already behind its
    sweep limit: it coasts the whole stance, the same stride as with no back torque at all."""
    s, p = both(*CASES["passed-at-touchdown"][:8])
    assert s.sweep_time[0] == 0.0 and p.sweep_time[0] == 0.0 and s.sweep_time[1] > 0.05
    s0, _ = both(*CASES["back-leg-no-torque"][:8])
    np.testing.assert_allclose(s.next, s0.next, rtol=0, atol=1e-12)
    assert abs(s.hip_work - s0.hip_work) < 1e-12


@pytest.mark.parametrize("name", ["retouch-back", *(pytest.param(n, marks=pytest.mark.slow) for n in REFUSED
                                                    if n != "retouch-back")])
def test_both_refuse_the_same_strides(name):
    """A lifted leg is held at its absolute lift-off angle; if its hip comes down to l0 cos γ_lo before
    the apex, the stride is refused (ExtraTouchdownError); a last lift-off while descending has no apex."""
    model, b, x, td, torque, sweep, error, leg = REFUSED[name]
    u = np.r_[np.deg2rad(td), torque, np.deg2rad(sweep)]
    with pytest.raises(StrideError) as info:
        engine(model, b, {}, "body").evaluate(x, u, jacobian=False)
    assert type(info.value).__name__ == error
    ctrl = peer.PeerController(tuple(np.deg2rad(td)), tuple(map(float, torque)), tuple(np.deg2rad(sweep)))
    expected = peer.PeerExtraTouchdown if error == "ExtraTouchdownError" else peer.PeerNoApex
    with pytest.raises(expected) as mine:
        peer.stride(peer_body(model, b), peer.PeerDrive(), ctrl, x)
    t_engine = float(re.search(r"at t=([0-9.]+) s", str(info.value)).group(1))
    t_peer = float(re.search(r"at t = ([0-9.]+) s", str(mine.value)).group(1))
    assert abs(t_engine - t_peer) < 2e-6                 # the engine's message has 6 digits
    if leg is not None:
        assert f"the {leg} leg" in str(info.value) and repr(leg) in str(mine.value)


# -- the example templates' own hip torque (no drive) ----------------------------------------------------
#: model: (peer body, apex, touchdown [deg], the template's damping parameter)
TEMPLATES = {
    "damped_slip": (peer.damped_slip_body(c=253.0), [1.1, 6.0], 27.0, {"c": 253.0}),
    "monopod": (peer.monopod_body(b=100.0), [1.1, 0.0, 4.5, 0.07], 22.0, {"b": 100.0}),
}


@pytest.mark.parametrize("tau", [0.0, -40.0, 25.0])
@pytest.mark.parametrize("model", TEMPLATES)
def test_a_templates_constant_hip_torque_is_the_peers_ideal_torque(model, tau):
    """The hip torque τ the monopod (on φ = γ − θ) and the damped SLIP (on γ) declare, held for the
    whole stance, against the peer's ideal torque source τ = −T with an unreachable sweep limit."""
    from stridemap import ReturnMap
    body, x, td, damping = TEMPLATES[model]
    m = get_model(model)
    s = ReturnMap(m, m.params_type(tau=tau, **damping), compiled=False).evaluate(x, [td * DEG])
    p = peer.stride(body, None, peer.PeerController((td * DEG,), (-tau,), (-89 * DEG,)), x)
    np.testing.assert_allclose(s.next, p.next, rtol=0, atol=TOL)
    assert abs(s.stride_time - p.stride_time) <= TOL and s.sequence == p.label_sequence
    assert energy_close(s.energy_end - s.energy_start, p.hip_work - p.damper_loss)
    assert (p.hip_work == 0.0) == (tau == 0.0)
