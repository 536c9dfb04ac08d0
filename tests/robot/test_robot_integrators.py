"""The controlled robot's map on its two integrators (CasADi ``erk`` and ``cvodes``): the next apex,
the event sequence and times, A and B (all six controller columns) agree, and the controller
columns of both agree with central finite differences.

Tolerances. Both integrate at tol = 1e-12, but CVODES's event times are resolved to ≈ 1e-10 s
(CasADi locates them by interpolating within its last step, and does not advance by less than
1e-9 s), so the event times may differ by up to ~1e-9 s and everything that depends on them
(the next apex, A, B) by ~1e-8: measured at most 3e-9 in the next apex and 2e-9 in A and B
(relative to max(1, |entry|)) over these strides; asserted 1e-7 (event times 1e-8 s). Finite
differences: the erk map is smooth to ~1e-12, so h = 1e-6 (error ~ 1e-12/h + h² ≈ 1e-6);
CVODES's ~1e-9 step-dependent noise needs h = 1e-4 (error ≈ 1e-9/1e-4 = 1e-5), asserted 1e-4.
"""
import numpy as np
import pytest

from stridemap.robot.controller import BoundingController
from stridemap.errors import IntegrationError
from stridemap import get_model
from stridemap.core.params import Scout2Params

#: the virtual-leg damper of Scout II [N s/m], declared by its template (two physical legs of Table 2.3)
SCOUT2_VIRTUAL_DAMPING = get_model("scout2").constants["virtual_damping"].value
from stridemap.core.returnmap import CVODES_COINCIDENT
from stridemap.robot.controlled import ControlledMap
from stridemap.robot.config import build

ROBOT = Scout2Params(b=SCOUT2_VIRTUAL_DAMPING)

# (start apex, sweep torque [N m], touchdown [deg], sweep limit [deg])
STRIDES = {
    # both legs touch down at one instant (θ = θ̇ = 0, equal angles): coinciding events
    "back_first_back_last": ([0.33, 0, 1.0, 0.0], 3.0, (18, 18), (0, 0)),
    "double_stance": ([0.33, 0, 1.0, 1.5], 15.0, (24, 10), (0, 0)),
    "mid_flight": ([0.4, 0, 2.0, 3.0], 3.0, (24, 18), (0, 0)),
    # the front leg's drive switches current mode -> voltage-limited during its sweep
    "double_stance_saturated": ([0.36, 0, 2.0, 0.0], 25.0, (18, 24), (0, 0)),
}


def controller(T, td, sw):
    return BoundingController(touchdown=np.deg2rad(td), torque=[T, T], sweep_limit=np.deg2rad(sw))


def rel(a, b):
    """max |a − b| relative to max(1, |b|)."""
    return np.abs(np.asarray(a) - np.asarray(b)).max() / max(1.0, np.abs(b).max())


@pytest.fixture(scope="module")
def erk():
    return ControlledMap(ROBOT, compiled=False)


@pytest.fixture(scope="module")
def cvodes():
    return ControlledMap(ROBOT, integrator="cvodes")


@pytest.fixture(scope="module")
def default_cycle(erk):
    from stridemap.robot.limitcycle import limit_cycle
    cfg = build({})
    return limit_cycle(erk, cfg.controller, cfg.start)


def _agree(a, b):
    assert a.sequence == b.sequence and a.label == b.label
    assert max(abs(a.event_times[k] - b.event_times[k]) for k in a.event_times) < 1e-8
    assert rel(b.next, a.next) < 1e-7
    assert b.A.shape == (4, 4) and b.B.shape == (4, 6)
    assert rel(b.A, a.A) < 1e-7, rel(b.A, a.A)
    assert rel(b.B, a.B) < 1e-7, rel(b.B, a.B)      # all six columns: touchdown, torque, sweep limit
    assert abs(b.battery_energy - a.battery_energy) < 1e-7 * abs(a.battery_energy)
    # the power balance holds on CVODES as well (its quadratures are integrated at tol)
    assert abs(b.energy_end - b.energy_start - (b.hip_work - b.damper_loss)) < 1e-8 * b.energy_start


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(STRIDES))
def test_the_two_integrators_agree(erk, cvodes, name):
    x0, T, td, sw = STRIDES[name]
    c = controller(T, td, sw)
    a, b = erk.evaluate(x0, c), cvodes.evaluate(x0, c)
    assert a.label == name.replace("_saturated", "")
    _agree(a, b)
    if name == "back_first_back_last":   # the touchdowns coincide on erk exactly, on CVODES to its resolution
        assert a.event_times["back_touchdown"] == a.event_times["front_touchdown"]
        assert abs(b.event_times["back_touchdown"] - b.event_times["front_touchdown"]) < CVODES_COINCIDENT
    if name.endswith("saturated"):
        assert 0 < b.limited_time[1] < b.sweep_time[1] - 1e-3          # the regime switch happens on both
        assert abs(b.limited_time[1] - a.limited_time[1]) < 1e-8


@pytest.mark.slow
def test_the_two_integrators_agree_at_the_default_limit_cycle(erk, cvodes, default_cycle):
    cyc = default_cycle
    b = cvodes.evaluate(cyc.state, cyc.inputs)
    _agree(cyc.stride, b)
    assert rel(b.next, cyc.state) < 1e-7                         # a fixed point of the CVODES map too
    ev_a = np.sort(np.abs(np.linalg.eigvals(cyc.stride.A)))
    ev_b = np.sort(np.abs(np.linalg.eigvals(b.A)))
    assert np.allclose(ev_a, ev_b, rtol=1e-6, atol=1e-8)


def _fd_controller_columns(R, x0, u, h):
    cols = []
    for k in range(u.size):
        d = np.zeros(u.size)
        d[k] = h
        cols.append((R.evaluate(x0, u + d, jacobian=False).next - R.evaluate(x0, u - d, jacobian=False).next) / (2 * h))
    return np.array(cols).T


@pytest.mark.slow
@pytest.mark.parametrize("name", ["double_stance_saturated", "mid_flight"])
@pytest.mark.parametrize("which, h, tol", [("erk", 1e-6, 2e-6), ("cvodes", 1e-4, 1e-4)])
def test_controller_columns_match_central_differences(erk, cvodes, name, which, h, tol):
    R = {"erk": erk, "cvodes": cvodes}[which]
    x0, T, td, sw = STRIDES[name]
    c = controller(T, td, sw)
    u = np.asarray(c.inputs(), float)
    B = R.evaluate(x0, c).B
    B_fd = _fd_controller_columns(R, x0, u, h)
    assert np.abs(B[:, 2:]).max() > 1e-4                 # the torque and sweep-limit columns are not empty
    assert rel(B, B_fd) < tol, rel(B, B_fd)


def test_integrator_choice_is_validated_and_kept():
    with pytest.raises(ValueError, match="integrator must be one of 'erk', 'cvodes'"):
        ControlledMap(ROBOT, integrator="rk4")
    with pytest.raises(ValueError, match="integrator must be one of"):
        ControlledMap(ROBOT, integrator=None)
    R = ControlledMap(ROBOT)
    assert R.integrator == "erk"
    assert R.with_damping(45.0).integrator == "erk"


@pytest.mark.slow
def test_a_failed_cvodes_event_location_is_a_clear_error(monkeypatch, capfd):
    import stridemap.core.functions as rm
    monkeypatch.setattr(rm, "CVODES_STEP", 2e-2)   # too coarse a grid: an event falls before CVODES's last step
    R = ControlledMap(ROBOT, integrator="cvodes", tol=0.97e-12)   # its own Functions (not the cached ones)
    x0, T, td, sw = STRIDES["double_stance"]
    with pytest.raises(IntegrationError, match=r"CVODES failed on this stride \(Illegal value for t.*integrator=.erk. evaluates it"):
        R.evaluate(x0, controller(T, td, sw))
    assert "Input 0" not in capfd.readouterr().err       # CasADi's dump of the failed call's inputs is dropped


@pytest.mark.slow
def test_trajectories_agree(erk, cvodes):
    """The dense output of both (CVODES reports on its grid merged with the requested instants)."""
    x0, T, td, sw = STRIDES["double_stance"]
    c = controller(T, td, sw)
    a, b = erk.trajectory(x0, c, 50), cvodes.trajectory(x0, c, 50)
    assert np.abs(a["q"] - b["q"]).max() < 1e-7 and (a["contact"] == b["contact"]).all()
    assert abs(b["W_hip"][-1] - b["stride"].hip_work) < 1e-7       # the samples end at the next apex
