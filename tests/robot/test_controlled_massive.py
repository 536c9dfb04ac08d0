"""The controlled robot on legs with mass: ``ControlledMap(model=...)`` of a massive-leg template is
the massive map driven by the bounding controller, with the robot's conveniences."""
from __future__ import annotations

import numpy as np
import pytest

from stridemap import ReturnMap, get_model
from stridemap.robot.controlled import ControlledMap, ControlledMassiveMap, RobotStride
from stridemap.robot.controller import BoundingController

G = np.radians([22.0, 17.0])
X = np.array([0.36, 0.0, G[0], G[1], 1.4, 0.5, -0.5, -0.5])
U = np.array([*G, 15.0, 15.0, np.radians(-15.0), np.radians(-15.0)])


@pytest.fixture(scope="module")
def robot():
    return ControlledMap(model="scout2_replica", compiled=False)


def test_a_massive_template_gets_the_controlled_massive_map(robot):
    assert type(robot) is ControlledMassiveMap and isinstance(robot, ControlledMap)
    assert robot.nu == 2 and robot.damping == 90.0 and robot.integrator == "erk"
    assert robot.input_names == BoundingController(touchdown=G, torque=[1, 1], sweep_limit=[0, 0]).input_names
    assert type(ControlledMap()).__name__ == "ControlledMap"      # massless legs: as before


def test_its_stride_is_the_engine_map_under_the_controller(robot):
    """Bit for bit the massive map with the controller as its actuation, as a RobotStride."""
    c = BoundingController(touchdown=G, torque=[15.0, 15.0], sweep_limit=np.radians([-15.0, -15.0]))
    model = get_model("scout2_replica")
    engine = ReturnMap(model, model.params_type(), actuation=c, compiled=False)
    a, b = robot.evaluate(X, U), engine.evaluate(X, U)
    assert isinstance(a, RobotStride) and a.damping == 90.0
    assert np.array_equal(a.next, b.next) and np.array_equal(a.A, b.A) and np.array_equal(a.B, b.B)
    assert a.battery_energy == b.flows["battery_energy"] and a.hip_work > 0
    assert np.array_equal(robot.evaluate(X, c, jacobian=False).next, a.next)   # the controller object


def test_with_damping_keeps_the_kind(robot):
    R = robot.with_damping(60.0)
    assert type(R) is ControlledMassiveMap and R.damping == 60.0 and R.params.b == 60.0
    assert not np.array_equal(R.evaluate(X, U, jacobian=False).next, robot.evaluate(X, U, jacobian=False).next)


@pytest.mark.slow
def test_parameter_sensitivities_match_central_differences(robot):
    """∂P/∂b, ∂P/∂(drive fields) and ∂P/∂(the lower leg's mass, the upper leg's inertia) of the
    massive robot (erk's forward and event sensitivities along the template's parameters and the
    drive's coefficients, chained to the drive's fields) against central differences of maps of
    the neighbouring damping, drives and legs."""
    import dataclasses
    c = BoundingController(touchdown=G, torque=[15.0, 15.0], sweep_limit=np.radians([-15.0, -15.0]))
    names = ("b", "mf", "Iu", "V_nom", "K_T")
    d = robot.parameter_sensitivities(X, c, names)
    fd = {"b": (robot.with_damping(90.0 + 1e-4).evaluate(X, c, jacobian=False).next
                - robot.with_damping(90.0 - 1e-4).evaluate(X, c, jacobian=False).next) / 2e-4}
    for n in names[1:3]:
        v = getattr(robot.params, n)
        h = 1e-5 * abs(v)
        f = [ControlledMap(robot.params.replace(**{n: v + s * h}), model="scout2_replica", compiled=False)
             .evaluate(X, c, jacobian=False).next for s in (1, -1)]
        fd[n] = (f[0] - f[1]) / (2 * h)
    for n in names[3:]:
        v = getattr(c.drive, n)
        h = 1e-6 * abs(v)
        f = []
        for s in (1, -1):
            dr = c.drive.replace(**{n: v + s * h})
            R = ControlledMap(robot.params, drive=dr, model="scout2_replica", compiled=False)
            f.append(R.evaluate(X, dataclasses.replace(c, drive=dr), jacobian=False).next)
        fd[n] = (f[0] - f[1]) / (2 * h)
    for n in names:
        assert np.abs(d[n]).max() > 1e-4, n
        assert np.abs(d[n] - fd[n]).max() <= 1e-5 * max(1.0, np.abs(fd[n]).max()), (n, d[n], fd[n])
    with pytest.raises(ValueError, match="unknown parameter"):
        robot.parameter_sensitivities(X, c, ("I_leg",))


def test_what_it_cannot_do_is_refused_in_a_sentence(robot):
    with pytest.raises(ValueError, match="integrator of a template with massive legs is 'erk'"):
        ControlledMap(model="scout2_replica", integrator="cvodes", compiled=False)
    with pytest.raises(ValueError, match="must be a Scout2ReplicaParams"):
        ControlledMap(get_model("scout2").default_params(), model="scout2_replica")


# -- the flight servo through the drive ------------------------------------------------------
def preset_map():
    """The replica preset's map (0.4 of Table 2.3's leg mass, the 8 Hz servo) and its controller."""
    from stridemap.robot.config import build
    from stridemap.robot.presets import SCOUT2_REPLICA
    m = get_model("scout2_replica")
    cfg = build({}, preset=SCOUT2_REPLICA, params_type=m.params_type, nstate=8)
    R = ControlledMap(m.params_type().replace(**cfg.params), model="scout2_replica", compiled=False)
    return R, cfg.controller, np.array(SCOUT2_REPLICA.start)


@pytest.fixture(scope="module")
def preset():
    return preset_map()


def dense_drive(R, c, x, n_seg=3000):
    """An independent reconstruction of the battery energy: the stride sampled densely between its
    events (each piece on its own grid, so the integrand's jumps fall between pieces), at each sample
    the commands in numpy (sweep −T; in the air the replica's servo kp (γ_ref − γ) − kd γ̇, γ_ref the
    leg's setpoint, or its angle at the stop while the other leg is on the ground), the consistent
    regimes and the drive from robot/drive.py (regimes_at, drive), and V_b i_b by the trapezoidal rule.
    Returns (the stride, W_el by quadrature, ∫ Σ max(τ φ̇, 0)/η of the driving legs, max |τ_cmd| in the air,
    whether a leg was voltage-limited in the air)."""
    import casadi as ca
    from dataclasses import asdict
    from stridemap.core.massivemap import erk_integrator
    from stridemap.robot.drive import LegRegime, drive, regimes_at
    u = np.asarray(c.inputs(), float)
    s = R.evaluate(x, u, jacobian=False)
    hs, mm, p = R.hs, R.massive_model, R.params
    pv = mm.param_vector(asdict(p))
    full = np.concatenate([u, np.asarray(c.parameter_values, float)])
    cuts = sorted({0.0, s.stride_time, *s.event_times.values(),
                   *[s.event_times[f"touchdown_{leg}"] + s.sweep_time[i] for i, leg in enumerate(c.legs)]})
    grid = np.concatenate([np.linspace(a + 1e-11, b - 1e-11, n_seg) for a, b in zip(cuts[:-1], cuts[1:]) if b - a > 1e-9])
    F = erk_integrator("servo_dense", hs, R.tol, list(grid), R.max_step)
    Zs = np.asarray(F(x0=hs.initial_vector(x, pv, full), p=np.concatenate([full, pv]))["xf"])
    z, pp = ca.SX.sym("z", hs.nz), ca.SX.sym("p", mm.n_param_vector)
    q, qd = z[:mm.nq], z[mm.nq:2 * mm.nq]
    ang = ca.Function("ang", [z, pp], [ca.vertcat(*[ca.vertcat(*mm.leg_angle(i, q, qd, pp)) for i in range(2)])])
    G = np.asarray(ang.map(Zs.shape[1])(Zs, pv)).T             # γ_b, γ̇_b, γ_f, γ̇_f
    d, eta = c.drive, c.drive.efficiency
    P_el, P_mech, P_air = np.empty(grid.size), np.empty(grid.size), np.empty(grid.size)
    tau_air, limited_air = 0.0, False
    for k in range(grid.size):
        Z = Zs[:, k]
        modes = [Z[hs.index[f"mode{i}"]] for i in range(2)]
        cmds, air = [], []
        for i in range(2):
            if modes[i] in (1, 4):
                cmds.append(-c.torque[i] if Z[hs.index[f"sweep{i}"]] == 1 else 0.0)
                air.append(False)
                continue
            ref = c.touchdown[i]
            if modes[i] == 3 and modes[1 - i] in (1, 4):
                ref = Z[hs.index[f"gamma_stop{i}"]]
            cmds.append(p.kp * (ref - G[k, 2 * i]) - p.kd * G[k, 2 * i + 1])
            air.append(True)
        speeds = [Z[mm.nq + mm.angle_index[i]] for i in range(2)]
        try:
            reg = regimes_at(d, cmds, speeds)
        except ValueError:
            # a servo command crossing zero at the no-load speed (|τ| < 0.01 N m: the back EMF is
            # beyond what −V_b can hold, outside the drive model): the map's flags there
            assert min(abs(t) for t, a in zip(cmds, air) if a) < 0.01
            reg = [LegRegime(int(np.sign(t)), bool(Z[hs.index[f"vlim{i}"]]) and t != 0, bool(Z[hs.index[f"drv{i}"]]))
                   for i, t in enumerate(cmds)]
        out = drive(d, cmds, speeds, reg)
        P_el[k] = out.battery_power
        P_air[k] = sum(leg.electrical_power for leg, a in zip(out.legs, air) if a)
        P_mech[k] = sum(max(leg.mechanical_power, 0.0) / eta for leg, r in zip(out.legs, reg) if r.driving and r.polarity)
        for i in range(2):
            if air[i]:
                tau_air = max(tau_air, abs(cmds[i]))
                limited_air = limited_air or reg[i].limited
    pieces = np.split(np.arange(grid.size), range(n_seg, grid.size, n_seg))   # (each piece n_seg samples)
    quad = lambda f: sum(np.trapezoid(f[ix], grid[ix]) for ix in pieces)   # noqa: E731
    dense_drive.servo_energy = quad(P_air)    # (the servoing legs' share of W_el, for reports)
    return s, quad(P_el), quad(P_mech), tau_air, limited_air


def test_the_battery_energy_is_the_drive_s_V_b_i_b_with_the_servo(preset):
    """W_el of the map against the drive's equations evaluated in numpy over a dense trajectory: the
    servoing legs draw their current too (rule 1), and where they drive, at least their hip work over η."""
    R, c, x = preset
    s, W_el, W_drive, tau_air, limited_air = dense_drive(R, c, x)
    assert abs(s.battery_energy - W_el) < 1e-6 * W_el
    assert s.battery_energy >= W_drive > 0
    assert tau_air < c.drive.max_hip_torque                       # the servo's command stays within i_max
    assert limited_air                                             # the voltage limit binds in flight here
    assert abs(s.energy_residual) < 1e-9 * s.energy_start
