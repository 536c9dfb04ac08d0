"""Write docs/replica.md: the Scout II Working Model replica (thesis §2.7) with legs that have mass.

Usage::

    python docs/make_replica.py                        # docs/replica.md (about ten minutes cold)
    python docs/make_replica.py --out /tmp/r.md        # elsewhere

The template is ``examples/templates/scout2_replica.py`` (the public API: ``MassiveLeg``,
``MassiveTemplate``), registered by the ``stridemap-examples`` package; every number comes through
``ReturnMap("scout2_replica")`` and, for the massless robot, ``ReturnMap("scout2")``. Every number
in the document is computed here; the output is written atomically.

The replica's limit cycles under the bounding controller (:func:`replica_cycles`: a homotopy in the
leg mass from the massless robot's default cycle, :func:`mass_homotopy`) are computed once per
process; docs/make_robot.py's side-by-side section (:func:`side_by_side`) calls the same function.
"""
from __future__ import annotations

import argparse
import functools
import importlib.util
import math
from pathlib import Path

import casadi as ca
import numpy as np

ROOT = Path(__file__).resolve().parents[1]

from stridemap import ReturnMap, get_model  # noqa: E402
from stridemap.core.capture import quiet_casadi_event_warning  # noqa: E402
from stridemap.core.actuation import StanceTorque  # noqa: E402
from stridemap.core.compiled import compiler_available  # noqa: E402
from stridemap.core.model import massive_model  # noqa: E402
from stridemap.core.params import Scout2Params  # noqa: E402
from stridemap.errors import StrideError  # noqa: E402
from make_massive import central, rel  # noqa: E402  (the hopper report's checks, one copy)
from stridemap.util.atomic import write_atomic as _write_atomic  # noqa: E402

write_atomic = functools.partial(_write_atomic, parents=True)

DEG = math.pi / 180
U = np.array([22.0, 17.0]) * DEG
#: the template's example: the legs at their setpoints, turning with the torso
X = np.array([0.36, 0.0, U[0], U[1], 1.4, 0.5, -0.5, -0.5])


def replica(params=None, **kw):
    """The replica's map (``ReturnMap`` of the registered model) with parameter overrides."""
    model = get_model("scout2_replica")
    return ReturnMap(model, model.params_type(**(params or {})), **kw)


def losses(s) -> dict:
    """The kinetic energy lost at each impact of a stride: event → J."""
    return {k[len("impact_loss_"):]: v for k, v in s.flows.items() if k.startswith("impact_loss_")}


def template_module():
    spec = importlib.util.spec_from_file_location("scout2_replica_template",
                                                  ROOT / "examples" / "templates" / "scout2_replica.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod




def hybrid_states(P, x, u, times):
    """The hybrid state of the stride from (x, u) at ``times`` (erk, the map's tolerance)."""
    hs = P.hs
    z0 = hs.initial_vector(x, P.p)
    opts = {"transition": hs.transition, "max_event_iter": 50, "event_tol": 1e-14, "abstol": P.tol,
            "reltol": P.tol, "max_events": 4 * len(hs.events), "max_num_steps": 200000, "max_step_size": 0.004}
    with quiet_casadi_event_warning():
        F = ca.integrator("replica_grid", "erk", hs.dae, 0.0, list(times), opts)
    return np.asarray(F(x0=z0, p=np.concatenate([u, P.p]))["xf"])


def flight_pitch(P, s):
    """θ̇ at the last stop (the last toe off the ground) and at the apex: the pitch rate change of
    the final flight, which the swinging legs cause (a massless robot's torso is ballistic)."""
    t_last = max(s.event_times[n] for n in s.event_times if n.startswith("stop"))
    Z = hybrid_states(P, s.state, s.inputs, [t_last + 1e-6, s.stride_time - 1e-9])
    nq = P.massive_model.nq
    return Z[nq + 2, 0], Z[nq + 2, 1]


def contact_ends(P, x, u):
    """Per leg: the time its stance's normal force fell to zero (−1: none), whether it then slid,
    was held or left the ground (t_lo), from the final hybrid state."""
    Z = hybrid_states(P, x, u, [P.evaluate(x, u, jacobian=False).stride_time - 1e-9])[:, 0]
    I = P.hs.index
    return [(Z[I[f"t_slip{i}"]], Z[I[f"t_lo{i}"]], Z[I[f"t_stop{i}"]]) for i in range(P.massive_model.nlegs)]


#: a bounding cycle of the undamped replica (b = 0) at γ_ref = (18°, 14°), ẋ = 1 m/s: the section
#: state and the stance torque c (tau_b = tau_f = −c), the start of the continuation in b
CYCLE_U = np.array([18.0, 14.0]) * DEG
CYCLE_GUESS = np.array([0.42221, 0.00214, 0.34041, 0.25902, 1.0, 0.39165, 0.58455, 0.53818, 10.52781])
CYCLE_B = (0.0, 2.0, 5.0, 8.0, 10.0)


def newton(F, z, tol=1e-10, maxit=40):
    """Newton with a backtracking line search on ``F(z) -> (r, J, stride)``; (z, stride, iterations)
    or (z, None, message) where it stops."""
    try:
        r, J, s = F(z)
    except (StrideError, ValueError) as exc:
        return z, None, str(exc).split("fails: ")[-1]
    for it in range(maxit):
        if np.abs(r).max() < tol:
            return z, s, it
        dz = np.linalg.lstsq(J, -r, rcond=None)[0]
        lam = 1.0
        while lam > 1e-4:
            try:
                r2, J2, s2 = F(z + lam * dz)
                if np.abs(r2).max() < (1 - 0.1 * lam) * np.abs(r).max():
                    break
            except (StrideError, ValueError):
                pass
            lam /= 2
        else:
            return z, None, f"the line search stalls at a residual of {np.abs(r).max():.3g}"
        z, r, J, s = z + lam * dz, r2, J2, s2
    return z, None, f"no convergence in {maxit} iterations"


def replica_cycle(z, b, u, xdot, compiled):
    """The replica's cycle with ẋ pinned and the stance torque c (tau_b = tau_f = −c) solved:
    P(x) = x, x_ẋ = xdot; ∂P/∂c by central differences (h = 1e-6 N m)."""
    maps = {}

    def P(c):
        if c not in maps:
            maps[c] = replica({"b": b, "tau_b": -c, "tau_f": -c}, compiled=compiled)
        return maps[c]

    def F(z):
        x, c = z[:8], float(z[8])
        s = P(c).evaluate(x, u)
        h = 1e-6
        dc = (P(c + h)(x, u) - P(c - h)(x, u)) / (2 * h)
        J = np.zeros((9, 9))
        J[:8, :8], J[:8, 8], J[8, 4] = s.A - np.eye(8), dc, 1.0
        return np.concatenate([s.next - x, [x[4] - xdot]]), J, s
    return newton(F, z)


def massless_cycle(z, b, u, xdot):
    """The massless template's cycle at touchdown angles u with ẋ pinned and the stance torque c
    (tau_b = tau_f = −c) solved, as :func:`replica_cycle` (∂P/∂c exact: the torques are inputs)."""
    M = ReturnMap("scout2", Scout2Params(b=b), actuation=StanceTorque(("back", "front")))

    def F(z):
        x, c = z[:4], float(z[4])
        s = M.evaluate(x, np.array([*u, -c, -c]))
        J = np.zeros((5, 5))
        J[:4, :4], J[:4, 4], J[4, 2] = s.A - np.eye(4), -(s.B[:, 2] + s.B[:, 3]), 1.0
        return np.concatenate([s.next - x, [x[2] - xdot]]), J, s
    return newton(F, np.asarray(z, float))


#: the bounding controller on the replica: sweep torque T [N m] and sweep limit [rad] of both legs
CTL_TORQUE, CTL_SWEEP = 15.0, -15.0 * DEG
#: the controlled stride's start: the example with the legs off their setpoints (φ_b + 0.01, φ_f − 0.01 rad)
OFF_TIE = np.array([0.0, 0.0, 0.01, -0.01, 0.0, 0.0, 0.0, 0.0])


def controlled_section(x, u, mtot) -> list:
    """The replica driven by the bounding controller and its drive (one stride from the example):
    compiled against interpreted, A and B against central differences, the energy balance."""
    from stridemap.robot.controller import BoundingController
    c = BoundingController(touchdown=u, torque=[CTL_TORQUE] * 2, sweep_limit=[CTL_SWEEP] * 2)
    model = get_model("scout2_replica")
    Pi = ReturnMap(model, model.params_type(), actuation=c, compiled=False)
    Pc = ReturnMap(model, model.params_type(), actuation=c, compiled=compiler_available())
    uc = np.asarray(c.inputs(), float)
    x = np.asarray(x, float) + OFF_TIE
    si, sc = Pi.evaluate(x, uc), Pc.evaluate(x, uc)
    A, B = central(Pc, x, uc)
    L = ["", "## Driven by the bounding controller and its drive", ""]
    L.append("`ReturnMap(model, params, actuation=c)` with the bounding controller `c` (robot/controller.py) hands "
             "the hips on the ground to the controller and its §2.6 drive (core/massiveactuated.py): its touchdown "
             "angles are the flight servo's setpoints (the massive leg swings there; the angle at touchdown is a "
             "result), its sweep torque and sweep limit map inputs with exact columns of B, its sweep and drive "
             "regimes events of the stride, its battery energy a flow. The actuation sees per leg (l, γ, l̇, γ̇), "
             "θ, θ̇, the hip speeds φ̇ and each leg's mode as flight before touchdown (mode 0), on the ground "
             "(stance, sliding) or in the air after the lift-off (free flight, locked after the stop). The flight "
             "servo goes through the drive too: its command, the template's law, is delivered by the drive in its "
             "regimes (current mode or voltage-limited, driving or back-driven), and its current is drawn from the "
             "battery.")
    L.append("")
    L.append(f"One stride from the example with the legs {OFF_TIE[2]:g} rad off their setpoints (the back leg ahead, the "
             "front behind: at its setpoint at rest a leg's servo command is zero, a tie in the drive's polarity where "
             f"A and B are one-sided), at Table 2.3's damping, T = {CTL_TORQUE:g} N m and a sweep limit of "
             f"{CTL_SWEEP / DEG:g}° on both legs, setpoints ({u[0] / DEG:g}°, {u[1] / DEG:g}°):")
    L.append("")
    L.append("| | value |")
    L.append("|---|---|")
    L.append(f"| sequence | {', '.join(sc.sequence)} |")
    L.append(f"| next apex (y, θ, φ_b, φ_f, ẋ, θ̇, φ̇_b, φ̇_f) | {vec(sc.next, 4)} |")
    L.append(f"| speed [m/s] | {sc.x_advance / sc.stride_time:.4f} |")
    L.append(f"| hip work [J] / battery energy [J] | {sc.hip_work:.4f} / {sc.flows['battery_energy']:.4f} |")
    L.append(f"| damper loss [J] / impact losses [J] | {sc.damper_loss:.4f} / {sc.impact_loss:.4f} |")
    L.append(f"| W_hip / (m g Δx), W_el / (m g Δx) | {sc.hip_work / (mtot * 9.81 * sc.x_advance):.4f}, "
             f"{sc.flows['battery_energy'] / (mtot * 9.81 * sc.x_advance):.4f} |")
    L.append(f"| energy residual / E | {abs(sc.energy_residual) / sc.energy_start:.1e} |")
    L.append(f"| compiled − interpreted: next, A, B (relative), battery energy [J] | "
             f"{rel(sc.next, si.next):.1e}, {rel(sc.A, si.A):.1e}, {rel(sc.B, si.B):.1e}, "
             f"{abs(sc.flows['battery_energy'] - si.flows['battery_energy']):.1e} |")
    L.append(f"| A, B against central differences (relative) | {rel(sc.A, A):.1e}, {rel(sc.B, B):.1e} |")
    L.append("")
    try:
        nxt = Pc.evaluate(sc.next, uc, jacobian=False)
        then = f"the stride from there runs ({', '.join(nxt.sequence)})"
    except StrideError as exc:
        then = f"the stride from there fails: {str(exc).split('fails: ')[-1].split(' (events')[0]}"
    L.append(f"It is one stride, not a cycle: at its apex the legs swing at φ̇ = ({sc.next[6]:.2f}, "
             f"{sc.next[7]:.2f}) rad/s toward their setpoints, and {then}. The limit cycles under the controller "
             f"are in the next section.")
    L.append("")
    return L


# -- limit cycles under the bounding controller --------------------------------------------------------
#: the flight servo of the cycles: a natural frequency [Hz] and damping ratio of the leg about its hip
SERVO_HZ, SERVO_ZETA = 8.0, 0.7
#: the steps of the leg-mass homotopy: first, largest, smallest step in ε
EPS_START, EPS_STEP, EPS_MIN_STEP = 0.1, 0.05, 1e-3
#: the largest correction of the apex state (max-norm, m, rad, m/s, rad/s) Newton may make from the predictor
#: in one homotopy step: a larger one left the branch (with inputs solved, the cycles at one ε are a family
#: and minimum-norm steps can land far along it); the step is halved instead
MAX_CORRECTION = 0.1
#: the sweep limits [rad] of the branch with the torque held until the stop: below any angle the legs reach
HELD_SWEEP_LIMIT = -15 * DEG


def leg_inertia_about_hip(tm=None) -> float:
    """The virtual leg's inertia about its hip at its stop [kg m^2] (parallel axes on the two parts)."""
    tm = template_module() if tm is None else tm
    p = tm.part_inertias()
    return p["Iu"] + p["mu"] * tm.RU ** 2 + p["If"] + p["mf"] * (tm.LEG_LENGTH - tm.CF) ** 2


def servo_gains(eps: float = 1.0, hz: float = SERVO_HZ, zeta: float = SERVO_ZETA) -> dict:
    """The flight servo's gains (kp, kd) that give the leg of mass ε × Table 2.3's, whose inertia about the
    hip is then ε I_hip, the natural frequency ``hz`` and the damping ratio ``zeta``:
    kp = ε I_hip ω², kd = 2 ζ ε I_hip ω with ω = 2π hz."""
    I, w = eps * leg_inertia_about_hip(), 2 * math.pi * hz
    return {"kp": I * w * w, "kd": 2 * zeta * I * w}


def scaled_legs(eps: float, **gains) -> dict:
    """Parameter overrides for legs of ε × Table 2.3's masses and inertias (mu, mf, Iu, If) with the servo
    :func:`servo_gains` at ε (``gains`` overrides them)."""
    d = get_model("scout2_replica").params_type()
    return {"mu": d.mu * eps, "mf": d.mf * eps, "Iu": d.Iu * eps, "If": d.If * eps, **(gains or servo_gains(eps))}


def default_robot():
    """The massless robot's default limit cycle (robot/config.py's controller at b = 90 N s/m) and its map."""
    from stridemap.robot.config import build
    from stridemap.robot.controlled import ControlledMap
    from stridemap.robot.limitcycle import limit_cycle
    cfg = build({})
    R = ControlledMap(Scout2Params(b=cfg.params["b"]))
    return R, cfg.controller, limit_cycle(R, cfg.controller, cfg.start)


def replica_apex(torso, touchdown) -> np.ndarray:
    """The replica's section state from a massless apex (y, θ, ẋ, θ̇): the legs at the touchdown angles,
    turning with the torso (φ = γ_td − θ, φ̇ = −θ̇)."""
    y, th, xd, thd = torso
    return np.array([y, th, touchdown[0] - th, touchdown[1] - th, xd, thd, -thd, -thd])


def controlled_replica(controller, params=None, compiled=None):
    """The replica driven by ``controller`` (its drive, the flight servo of the template) with overrides."""
    model = get_model("scout2_replica")
    return ReturnMap(model, model.params_type(**(params or {})), actuation=controller,
                     compiled=compiler_available() if compiled is None else compiled)


def clearance_samples(P, x, u, t_end, n=400):
    """Per leg, sampled over [0, t_end] of the stride from (x, u) (erk, the map's tolerance): times, hip
    heights, absolute leg angles γ, toe clearances y_hip − l cos γ and modes. Runs where the stride fails too
    (t_end before the failure)."""
    hs, mm = P.hs, P.massive_model
    grid = list(np.linspace(0.0, t_end, n))
    from stridemap.core.massivemap import erk_integrator
    F = erk_integrator("replica_clearance", hs, P.tol, grid, P.max_step)
    consts = np.asarray(P.actuation.parameter_values, float)    # the controller's runtime constants after u
    uc = np.concatenate([np.asarray(u, float), consts])
    z0 = hs.initial_vector(x, P.p, uc)       # the drives' regimes at the start depend on u
    Z = np.asarray(F(x0=z0, p=np.concatenate([uc, P.p]))["xf"])
    L = P.massive_model.param(P.p, "L")
    t, y, th = np.array(grid), Z[1], Z[2]
    out = []
    for i, (sgn, ia, il) in enumerate(((-1, 3, 4), (1, 5, 6))):
        yh = y + sgn * L * np.sin(th)
        g = th + Z[ia]
        out.append({"t": t, "y_hip": yh, "gamma": g, "clearance": yh - Z[il] * np.cos(g),
                    "mode": Z[hs.index[f"mode{i}"]].round().astype(int), "theta": th, "thetadot": Z[7 + 2],
                    "phidot": Z[7 + ia], "gamma_stop": Z[hs.index[f"gamma_stop{i}"]],
                    "W_el": Z[hs.index["W_el"]] if "W_el" in hs.index else None})
    return out


def flight_battery(samples) -> float:
    """The battery energy [J] drawn while both legs are in the air (modes 0, 2, 3): the flight servos' share of
    W_el (the auxiliary load is zero), summed over the sampled intervals whose ends are both in flight."""
    air = np.isin(samples[0]["mode"], (0, 2, 3)) & np.isin(samples[1]["mode"], (0, 2, 3))
    both = air[:-1] & air[1:]
    return float(np.diff(samples[0]["W_el"])[both].sum())


def swing_summary(samples) -> list:
    """Per leg from :func:`clearance_samples`: (time it passes the vertical in the air, hip height and toe
    clearance there, the least clearance in the air after its stop or lift-off and when)."""
    rows = []
    for s in samples:
        air = np.isin(s["mode"], (2, 3))
        g, t = s["gamma"], s["t"]
        cross = np.where(air[1:] & air[:-1] & (np.sign(g[1:]) != np.sign(g[:-1])))[0]
        k = cross[0] if cross.size else None
        after = air & (t > (t[air][0] + 5e-3 if air.any() else 0))
        j = int(np.argmin(np.where(after, s["clearance"], np.inf))) if after.any() else None
        rows.append({"t_vertical": None if k is None else float(t[k]),
                     "y_hip_vertical": None if k is None else float(s["y_hip"][k]),
                     "clearance_vertical": None if k is None else float(s["clearance"][k]),
                     "min_clearance": None if j is None else float(s["clearance"][j]),
                     "t_min": None if j is None else float(t[j])})
    return rows


def _newton(fun, z, maxiter=30):
    from stridemap.solvers.newton import gauss_newton
    return gauss_newton(fun, z, tol=1e-10, maxiter=maxiter)


def cycle_fixed(P, u, x, maxiter=30):
    """Newton with the exact A on the apex state at the fixed controller inputs u: (x*, stride)."""
    def fun(z):
        s = P.evaluate(z, u)
        return s.next - z, s.A - np.eye(8), s
    r = _newton(fun, x, maxiter)
    return r.z, r.data


def cycle_pinned(P, u, z, free, xdot, maxiter=30):
    """Newton (minimum-norm steps) on (x, u[free]) with P(x, u) = x and the apex speed pinned at xdot; the
    columns of B for the controller's inputs are exact. (z*, stride)."""
    free = list(free)

    def fun(zz):
        uu = u.copy()
        uu[free] = zz[8:]
        s = P.evaluate(zz[:8], uu)
        J = np.zeros((9, 8 + len(free)))
        J[:8, :8], J[:8, 8:], J[8, 4] = s.A - np.eye(8), s.B[:, free], 1.0
        return np.concatenate([s.next - zz[:8], [zz[4] - xdot]]), J, s
    r = _newton(fun, z, maxiter)
    return r.z, r.data


def mass_homotopy(controller, x0, *, free=(), log=None):
    """Limit cycles of the replica with legs of ε × Table 2.3's mass and inertia under the bounding
    controller, continued in ε from :data:`EPS_START` (a secant predictor, the step halved where Newton
    fails or corrects the apex state by more than :data:`MAX_CORRECTION`, grown by 1.5 where it converges,
    at most :data:`EPS_STEP`), the servo of :func:`servo_gains` at
    each ε. ``free``: the controller inputs solved with the state at the first cycle's apex speed (none: the
    controller fixed). Returns (points [(ε, z, stride, ρ of A)], the last failure message)."""
    from stridemap.errors import NoConvergenceError
    u0 = np.asarray(controller.inputs(), float)
    maps = {}

    def P(eps):
        if eps not in maps:
            maps.clear()
            maps[eps] = controlled_replica(controller, scaled_legs(eps))
        return maps[eps]

    def solve(eps, z, xdot):
        if free:
            zz, s = cycle_pinned(P(eps), u0, z, free, xdot)
        else:
            zz, s = cycle_fixed(P(eps), u0, z)
        return zz, s

    pts, eps, step, why = [], x0[0], EPS_STEP, ""
    z = np.asarray(x0[1], float)
    xdot = z[4]
    z, s = solve(eps, z, xdot)
    pts.append((eps, z, s, float(np.abs(np.linalg.eigvals(s.A)).max())))
    while eps < 1.0 and step >= EPS_MIN_STEP:
        e2 = min(1.0, eps + step)
        guess = z if len(pts) < 2 else z + (z - pts[-2][1]) * (e2 - eps) / (eps - pts[-2][0])
        try:
            z2, s2 = solve(e2, guess, xdot)
        except (NoConvergenceError, StrideError, ValueError) as exc:
            why = str(exc).split("fails: ")[-1].split(" (events")[0].split("; this is")[0]
            step /= 2
            continue
        jump = float(np.abs(z2[:8] - guess[:8]).max())
        if jump > MAX_CORRECTION:
            why = (f"Newton converged {jump:.3g} away from the predictor at ε = {e2:.4f} (more than "
                   f"{MAX_CORRECTION:g}: another branch)")
            step /= 2
            continue
        eps, z, s = e2, z2, s2
        pts.append((eps, z, s, float(np.abs(np.linalg.eigvals(s.A)).max())))
        if log:
            log(f"ε = {eps:.4f}: ρ = {pts[-1][3]:.3f}")
        step = min(1.5 * step, EPS_STEP)
    return pts, why


def cycle_row(eps, z, s, rho, samples=None) -> dict:
    """The measures of a replica cycle with legs of ε × Table 2.3's mass: speed, apex, energy per stride and
    the specific resistances W / (m g Δx) with the robot's whole mass m = m_torso + 4 ε 0.97 kg."""
    tm = template_module()
    m = get_model("scout2_replica").params_type().m + 4 * eps * tm.TABLE_LEG_MASS
    wg = m * 9.81 * s.x_advance
    r = {"eps": eps, "z": z, "stride": s, "rho": rho, "mass": m, "speed": s.x_advance / s.stride_time,
         "y": z[0], "theta": z[1], "xdot": z[4], "thetadot": z[5], "impact": s.impact_loss, "damper": s.damper_loss,
         "hip": s.hip_work, "battery": s.flows["battery_energy"], "eps_mech": s.hip_work / wg,
         "eps_el": s.flows["battery_energy"] / wg, "wg": wg}
    if samples is not None:
        t = samples[0]["t"]
        t_stop = max(s.event_times[n] for n in s.event_times if n.startswith("stop"))
        k = int(np.searchsorted(t, t_stop + 1e-6))
        r["thetadot_stop"], r["thetadot_apex"] = samples[0]["thetadot"][k], samples[0]["thetadot"][-1]
        r["theta_range"] = (samples[0]["theta"][k:].min(), samples[0]["theta"][k:].max())
    return r


def sweep_limit_margin(controller, u, x, eps) -> float:
    """The back leg's sweep-limit indicator h = φ_b − γ_sweep [rad] (the body reference) just before its stop
    in the stride from ``x`` at leg mass ``eps``: positive, the limit is not reached and the torque lasts to
    the stop; negative, the torque was removed before the stop; 0, the limit is reached at the stop."""
    P = controlled_replica(controller, scaled_legs(eps))
    s = P.evaluate(x, u, jacobian=False)
    from stridemap.core.massivemap import erk_integrator
    F = erk_integrator("replica_margin", P.hs, P.tol, [0.0, s.event_times["stop_back"] - 1e-9], P.max_step)
    consts = np.asarray(P.actuation.parameter_values, float)    # the controller's runtime constants after u
    uc = np.concatenate([np.asarray(u, float), consts])
    Z = np.asarray(F(x0=P.hs.initial_vector(x, P.p, uc), p=np.concatenate([uc, P.p]))["xf"])[:, -1]
    m = P.massive_model
    return float(Z[m.angle_index[0]] - u[2 * m.nlegs])


def iterate_past(controller, u, x, eps, strides=20):
    """The map at leg mass ``eps`` iterated from ``x``: (eps, strides run, what ended them)."""
    P = controlled_replica(controller, scaled_legs(eps))
    x, msg, n = np.asarray(x, float).copy(), "no failure in 20 strides", 0
    for n in range(1, strides + 1):
        try:
            x = P.evaluate(x, u, jacobian=False).next
        except StrideError as exc:
            msg = str(exc).split("fails: ")[-1]
            break
    return eps, n, msg


@functools.lru_cache(maxsize=1)
def replica_cycles(log=None) -> dict:
    """Everything the cycle sections of docs/replica.md and docs/robot.md print: the massless default cycle,
    the replica's strides from it at full leg mass (the diagnosis), the leg-mass homotopies at the fixed
    default controller and with its touchdown angles and torques solved, and the failure beyond."""
    R, c, cd = default_robot()
    u = np.asarray(c.inputs(), float)
    x1 = replica_apex(cd.state, c.touchdown)
    out = {"massless": cd, "controller": c, "start": x1}
    # the diagnosis: the template's servo and the servo of the cycles, full leg mass
    for key, params in (("template_servo", {}), ("servo", servo_gains(1.0))):
        P = controlled_replica(c, params)
        strides, x = [], x1
        for _ in range(2):
            try:
                s = P.evaluate(x, u, jacobian=False)
            except StrideError as exc:
                t_fail = exc.time if exc.time and exc.time > 0 else None
                ev = getattr(exc, "events", None) or []
                strides.append({"x": x, "fails": str(exc).split("fails: ")[-1].split(" (events")[0], "events": ev,
                                "samples": None if t_fail is None else swing_summary(
                                    clearance_samples(P, x, u, t_fail - 1e-4))})
                break
            smp = clearance_samples(P, x, u, s.stride_time)
            strides.append({"x": x, "stride": s, "summary": swing_summary(smp), "samples": smp})
            x = s.next
        out[key] = strides
    # the leg-mass homotopy at the fixed default controller
    P0 = controlled_replica(c, scaled_legs(EPS_START))
    x0 = P0.evaluate(x1, u, jacobian=False).next
    fixed, why = mass_homotopy(c, (EPS_START, x0), log=log)
    out["fixed"], out["fixed_end"] = fixed, why
    out["beyond_fixed"] = iterate_past(c, u, fixed[-1][1], fixed[-1][0] + 0.01)
    # continued with the touchdown angles and torques solved at the last cycle's apex speed
    e_end, z_end, _, _ = fixed[-1]
    free = (0, 1, 2, 3)
    freed, why2 = mass_homotopy(c, (e_end, np.concatenate([z_end, u[list(free)]])), free=free, log=log)
    out["free"], out["free_end"], out["free_inputs"] = freed, why2, free
    # what happens past the end: the map iterated from the last cycle at a leg mass a step above it
    e_last, z_last, s_last, _ = freed[-1]
    uu = u.copy()
    uu[list(free)] = z_last[8:]
    out["beyond"] = iterate_past(c.with_inputs(uu), uu, z_last[:8], e_last + 0.01)
    # the regime at the solved branch's end: does the back leg's sweep reach its limit before its stop?
    out["free_end_gap"] = sweep_limit_margin(c.with_inputs(uu), uu, z_last[:8], e_last)
    # past it: the sweep limits below any angle the legs reach (the torque held until the stop), the touchdown
    # angles and torques solved, continued to the full leg mass
    u_held = u.copy()
    u_held[4:6] = HELD_SWEEP_LIMIT
    c_held = c.with_inputs(u_held)
    from stridemap.errors import NoConvergenceError
    try:
        held, why3 = mass_homotopy(c_held, (e_last, z_last), free=free, log=log)
    except (NoConvergenceError, StrideError, ValueError) as exc:
        held, why3 = [], str(exc).split("fails: ")[-1].split(" (events")[0]
    out["held"], out["held_end"], out["held_limit"] = held, why3, HELD_SWEEP_LIMIT
    # at the held branch's end: the default sweep limits restored, Newton at that fixed controller
    out["limited"] = []
    ua = u.copy()
    if len(held) > 1:
        e_h, z_h, _, _ = held[-1]
        ua = u_held.copy()
        ua[list(free)] = z_h[8:]
        ua[4:6] = u[4:6]
        try:
            xa, sa = cycle_fixed(controlled_replica(c.with_inputs(ua), scaled_legs(e_h)), ua, z_h[:8])
            out["limited"] = [(e_h, xa, sa, float(np.abs(np.linalg.eigvals(sa.A)).max()))]
        except (NoConvergenceError, StrideError, ValueError) as exc:
            out["limited_fail"] = str(exc).split("fails: ")[-1]
    # where the held branch does not start: the sweep limits solved too, from the solved branch's end
    out["limits"], out["limits_end"], free6 = [], "", tuple(range(len(u)))
    if len(held) <= 1:
        try:
            out["limits"], out["limits_end"] = mass_homotopy(
                c, (e_last, np.concatenate([z_last, u[len(free):]])), free=free6, log=log)
        except (NoConvergenceError, StrideError, ValueError) as exc:
            out["limits_end"] = str(exc).split("fails: ")[-1].split(" (events")[0]
    rows = []
    for part in ("fixed", "free", "held", "limited", "limits"):
        for eps, z, s, rho in out[part][(part in ("free", "held", "limits")):]:   # a branch starts at the last one's end
            uu = (u_held if part == "held" else u).copy()
            if part in ("free", "held"):
                uu[list(free)] = z[8:]
            elif part == "limits":
                uu[list(free6)] = z[8:]
            elif part == "limited":
                uu = ua.copy()
            P = controlled_replica(c.with_inputs(uu), scaled_legs(eps))
            smp = clearance_samples(P, z[:8], uu, s.stride_time, 600)
            r = cycle_row(eps, z, s, rho, smp)
            r["part"], r["inputs"], r["flight_battery"] = part, uu, flight_battery(smp)
            r["summary"] = swing_summary(smp)
            rows.append(r)
    out["rows"] = rows
    return out


def short_sequence(seq) -> str:
    """A stride's events, short: td touchdown, lo lift-off, st stop; _b back, _f front (the apex left out)."""
    ab = {"touchdown": "td", "liftoff": "lo", "stop": "st"}
    return " ".join(ab.get(e.rsplit("_", 1)[0], e) + "_" + e.rsplit("_", 1)[1][0] for e in seq if e != "apex")


def _opt(v, f="{:.4f}"):
    return "—" if v is None else f.format(v)


def stability_runs(rows) -> str:
    """A sentence on where the cycles of ``rows`` (in ε order) are stable (ρ < 1): their runs of ε."""
    runs = []
    for r in rows:
        st = r["rho"] < 1
        if runs and runs[-1][0] == st:
            runs[-1][2] = r["eps"]
        else:
            runs.append([st, r["eps"], r["eps"]])
    if len(runs) == 1:
        return "Every cycle found is " + ("stable (ρ < 1)" if runs[0][0] else "unstable (ρ ≥ 1)")
    part = [f"{'stable' if st else 'unstable'} " + (f"at ε = {a:.4f}" if a == b else f"from ε = {a:.4f} to {b:.4f}")
            for st, a, b in runs]
    return "The cycles are " + ", ".join(part) + " (stable: ρ < 1)"


#: the controller column of the cycles table, per branch of :func:`replica_cycles`
PART_LABEL = {"fixed": "default, fixed", "free": "solved", "held": "held", "limited": "limits restored",
              "limits": "limits solved"}


def cycles_section() -> list:
    """The section of docs/replica.md on the replica's limit cycles under the bounding controller."""
    d = replica_cycles()
    cd, c = d["massless"], d["controller"]
    Ih = leg_inertia_about_hip()
    g1 = servo_gains(1.0)
    par = get_model("scout2_replica").params_type()
    wn_t = math.sqrt(par.kp / Ih)
    L = ["", "## Limit cycles under the bounding controller", ""]
    L.append(f"The massless robot's default cycle (docs/robot.md; robot/config.py's controller: touchdown "
             f"{c.touchdown[0] / DEG:.3f}°, {c.touchdown[1] / DEG:.3f}°, torques {c.torque[0]:g}, {c.torque[1]:g} "
             f"N m, sweep limit {c.sweep_limit[0] / DEG:g}°, b = 90 N s/m) has its apex at (y, θ, ẋ, θ̇) = "
             f"({cd.state[0]:.4f} m, {cd.state[1] / DEG:.3f}°, {cd.state[2]:.4f} m/s, {cd.state[3] / DEG:.2f}°/s). "
             f"The replica starts there with its legs at the touchdown angles, turning with the torso: x = "
             f"{vec(d['start'], 4)}.")
    L.append("")
    L.append("### Where the strides fail: toe clearance")
    L.append("")
    L.append("Per stride from there (full leg mass), each leg: when it passes the vertical in the air after its "
             "stop (γ = 0), the hip height and the toe's clearance y_hip − l cos γ there, and the least clearance in "
             "the air after its stop or lift-off (sampled on 400 points of the stride):")
    L.append("")
    L.append("| servo | stride | outcome | leg | passes the vertical [s] | hip height there [m] | clearance there [m] | "
             "least clearance [m] (at [s]) |")
    L.append("|---|---|---|---|---|---|---|---|")
    names = {"template_servo": f"template's (kp = {par.kp:g}, kd = {par.kd:g})",
             "servo": f"{SERVO_HZ:g} Hz (kp = {g1['kp']:.1f}, kd = {g1['kd']:.2f})"}
    for key in ("template_servo", "servo"):
        for n, st in enumerate(d[key], 1):
            if "stride" in st:
                s = st["stride"]
                outc = (f"apex at {s.stride_time:.4f} s: y = {s.next[0]:.4f} m, ẋ = {s.next[4]:.4f} m/s, θ̇ = "
                        f"{s.next[5]:.3f} rad/s, φ̇ = ({s.next[6]:.2f}, {s.next[7]:.2f}) rad/s")
                summ = st["summary"]
            else:
                outc = f"fails: {st['fails']} (" + ", ".join(f"{e} {t:.4f} s" for e, t in st["events"]) + ")"
                summ = st["samples"]
            for i, leg in enumerate(("back", "front")):
                r = summ[i] if summ else {}
                L.append(f"| {names[key] if n == 1 and i == 0 else ''} | {n if i == 0 else ''} | "
                         f"{outc if i == 0 else ''} | {leg} | {_opt(r.get('t_vertical'))} | "
                         f"{_opt(r.get('y_hip_vertical'))} | {_opt(r.get('clearance_vertical'))} | "
                         f"{_opt(r.get('min_clearance'))} ({_opt(r.get('t_min'))}) |")
    L.append("")
    s1 = d["template_servo"][0].get("stride")
    cv = [r["clearance_vertical"] for k in ("template_servo", "servo") for st in d[k] if "summary" in st
          for r in st["summary"] if r["clearance_vertical"] is not None]
    L.append("The first stride runs, but it ends with the legs still swinging toward their touchdown angles and the "
             "torso pitching nose down "
             + (f"(θ̇ = {s1.next[5] / DEG:.1f}°/s at the apex against the massless cycle's {cd.state[3] / DEG:.1f}°/s)"
                if s1 is not None else "")
             + ": the swinging legs' reaction on the torso. The next stride lands nose first, the front leg reaches "
             "its stop while the back leg is still on the ground, and the front toe, held at its angle at the stop, "
             "touches the ground again as the torso pitches on: the toe clearance the thesis asks the flight "
             "control to assure (§5) is lost in the back leg's stance, not as the legs swing through the vertical "
             f"(there the clearance is {min(cv):.3f}–{max(cv):.3f} m).")
    L.append("")
    L.append(f"**The flight servo of the cycles.** The template's servo (kp = {par.kp:g} N m/rad, kd = {par.kd:g} "
             f"N m s/rad) gives the leg (inertia about the hip {Ih:.4f} kg m^2) {wn_t / (2 * math.pi):.2f} Hz and "
             f"ζ = {par.kd / (2 * Ih * wn_t):.2f}: it settles (to 2 %) in about 4 / (ζ ω_n) = "
             f"{4 / (par.kd / (2 * Ih)):.2f} s, longer than a flight phase (≈ 0.1–0.2 s). The real robot's hip "
             f"servos are stiff position loops; the cycles below use a servo of {SERVO_HZ:g} Hz and ζ = "
             f"{SERVO_ZETA:g} (kp = {g1['kp']:.1f} N m/rad, kd = {g1['kd']:.3f} N m s/rad, settling in "
             f"{4 / (SERVO_ZETA * 2 * math.pi * SERVO_HZ):.3f} s). Its gains are parameters of the template, so the "
             "compiled library of the controller-driven replica is reused.")
    L.append("")
    L.append("### A homotopy in the leg mass")
    L.append("")
    L.append(f"The legs' masses and inertias (mu, mf, Iu, If) are scaled by ε, the servo's gains with them (the same "
             f"{SERVO_HZ:g} Hz and ζ = {SERVO_ZETA:g} at every ε). At ε = {EPS_START:g} the legs are light and the "
             "massless default cycle nearly holds: one stride from it, then Newton with the exact A at the fixed "
             "default controller converges. Continued in ε (secant predictor; the step halved where Newton fails "
             f"or where it corrects the apex state by more than {MAX_CORRECTION:g} (max-norm, SI and rad): a jump to "
             f"another branch, which minimum-norm steps can make where the inputs are solved too; down to "
             f"{EPS_MIN_STEP:g}), then, from the last cycle, with the touchdown angles and torques solved "
             "with the state at that cycle's apex speed (minimum-norm Newton steps; B's columns for the controller's "
             "inputs are exact). Events: td touchdown, lo lift-off (the toe leaves the ground before the stop), st "
             "the stop, _b back, _f front. ρ: the spectral radius of the exact A at the cycle's fixed controller (stable below "
             "1); m = 19.32 + 4 × 0.97 ε kg the robot's mass in the specific resistances W / (m g Δx):")
    L.append("")
    L.append("| controller | ε | apex (y, θ, ẋ, θ̇) | touchdown [deg], torques [N m] | speed [m/s] | ρ | "
             "θ̇ last stop → apex [deg/s] | impact losses [J] | damper [J] | hip work [J] | battery [J] | "
             "battery in flight [J] | ε_mech | ε_el | events |")
    L.append("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in d["rows"]:
        u = r["inputs"]
        L.append(f"| {PART_LABEL[r['part']]} | {r['eps']:.4f} | "
                 f"({r['y']:.4f}, {r['theta'] / DEG:.2f}°, {r['xdot']:.4f}, {r['thetadot'] / DEG:.1f}°/s) | "
                 f"{u[0] / DEG:.2f}, {u[1] / DEG:.2f}; {u[2]:.2f}, {u[3]:.2f} | {r['speed']:.4f} | {r['rho']:.3f} | "
                 f"{r['thetadot_stop'] / DEG:.1f} → {r['thetadot_apex'] / DEG:.1f} | {r['impact']:.3f} | "
                 f"{r['damper']:.3f} | {r['hip']:.3f} | {r['battery']:.3f} | {r['flight_battery']:.3f} | "
                 f"{r['eps_mech']:.4f} | {r['eps_el']:.4f} | "
                 f"{short_sequence(r['stride'].sequence)} |")
    L.append("")
    e_n, n, msg = d["beyond"]
    ef, nf, mf = d["beyond_fixed"]
    last = d["rows"][-1]
    stab = stability_runs(d["rows"])
    free_rows = [r for r in d["rows"] if r["part"] == "free"]
    held_rows = [r for r in d["rows"] if r["part"] == "held"]
    lim_rows = [r for r in d["rows"] if r["part"] == "limited"]
    L.append(f"At the fixed default controller the branch ends at ε = {d['fixed'][-1][0]:.4f} (Newton from the "
             f"predictor at the next step: {d['fixed_end']}); with the touchdown angles and torques solved it ends at "
             f"ε = {d['free'][-1][0]:.4f} ({d['free_end']}). {stab}. Past that end, at ε = {e_n:.4f} with the "
             f"last cycle's controller, the map iterated from the last cycle "
             + (f"runs {n} strides without failing" if msg.startswith("no failure") else f"fails at stride {n}: {msg}")
             + f". At the fixed default controller, at ε = {ef:.4f}, the map iterated from that branch's last cycle "
             + (f"runs {nf} strides without failing" if mf.startswith("no failure") else f"fails at stride {nf}: {mf}")
             + ".")
    L.append("")
    if len(free_rows) >= 2:
        gap = d["free_end_gap"] / DEG
        text = (f"**Where the solved branch ends.** At ε = {free_rows[-1]['eps']:.4f} the back leg's sweep-limit "
                f"indicator h = φ_b − γ_sweep is {gap:.2g}° just before its stop")
        if abs(gap) < 0.01:
            text += (": the sweep reaches its limit at the stop. The branch meets the boundary between the cycles "
                     "whose sweep torque is removed at the sweep limit, before the stop, and those whose torque lasts "
                     f"until the stop; A is one-sided there (ρ {free_rows[-2]['rho']:.3f} at ε = "
                     f"{free_rows[-2]['eps']:.4f}, {free_rows[-1]['rho']:.3f} at the end).")
        elif gap > 0:
            text += ": the limit is not reached, the torque lasts until the stop."
        else:
            text += ": the torque is removed at the sweep limit before the stop."
        text += (f" From there the cycles are continued with the sweep limits at {d['held_limit'] / DEG:g}°, below any "
                 "angle the legs reach (the torque held until the stop), with the touchdown angles and torques "
                 "solved at the same apex speed (controller \"held\" in the table)"
                 + (f": that branch reaches ε = {held_rows[-1]['eps']:.4f}" if held_rows else
                    ": Newton fails at once")
                 + (f" ({d['held_end']})" if d["held_end"] and not (held_rows and held_rows[-1]["eps"] >= 1.0)
                    else "") + ".")
        lim6 = [r for r in d["rows"] if r["part"] == "limits"]
        if len(held_rows) == 0 and (lim6 or d["limits_end"]):
            text += (" With the sweep limits solved too, from the solved branch's end (controller \"limits solved\"), "
                     + (f"the branch reaches ε = {lim6[-1]['eps']:.4f}" if lim6 else "Newton fails at once")
                     + (f" ({d['limits_end']})" if d["limits_end"] and not (lim6 and lim6[-1]["eps"] >= 1.0)
                        else "") + ".")
        L.append(text)
        if lim_rows:
            r = lim_rows[-1]
            st = r["stride"]
            t_cut = st.event_times["stop_back"] - (st.event_times["touchdown_back"] + st.sweep_time[0])
            L.append(f"At its end, with the default sweep limits ({c.sweep_limit[0] / DEG:g}°, "
                     f"{c.sweep_limit[1] / DEG:g}°) restored at that controller, Newton with the exact A at the "
                     f"fixed controller converges (controller \"limits restored\"): the back leg's torque is removed "
                     f"at its sweep limit {1e3 * t_cut:.2f} ms before its stop, so this cycle's A is two-sided.")
        elif "limited_fail" in d:
            L.append(f"At its end, with the default sweep limits restored, Newton fails: {d['limited_fail']}.")
        L.append("")
    full = [r for r in d["rows"] if r["eps"] >= 1.0]
    if full:
        how = {"held": "torque held until the stop", "limited": "the default sweep limits",
               "limits": "the sweep limits solved", "free": "the solved controller", "fixed": "the default controller"}
        L.append("**At Table 2.3's leg mass (ε = 1) the replica has limit cycles under the bounding controller"
                 + (", and none found is stable" if all(r["rho"] >= 1 for r in full) else "") + "**: ρ = " + ", ".join(
                     f"{r['rho']:.3f} ({how[r['part']]})" for r in full) + ". The stable cycles found end at "
                 f"ε = {max(r['eps'] for r in d['rows'] if r['rho'] < 1):.4f}.")
    else:
        L.append("**No limit cycle of the replica at Table 2.3's leg mass (ε = 1) was found**: the branches end "
                 "where Newton stalls.")
    L.append("")
    L.append("**The servo's battery energy.** The flight servo's current is drawn from the battery through the drive "
             "like the sweep's: the column battery in flight is the battery energy drawn while both legs are in the "
             "air (the servos alone; sampled on 600 points), part of the battery energy W_el and so of ε_el. At the "
             f"last cycle it is {last['flight_battery']:.3f} J of {last['battery']:.3f} J "
             f"({last['flight_battery'] / last['battery']:.0%}); the servo of a leg in the air while the other is on "
             "the ground draws more, not separated here.")
    L.append("")
    return L


def side_by_side(template_point, massless_cycle, massless_row) -> list:
    """The section of docs/robot.md that sets the template, the massless robot, the replica (legs with
    mass) and the experiments side by side: ``template_point`` the template's passive fixed point (a
    FixedPoint), ``massless_cycle`` the massless robot's default cycle (a LimitCycle) and ``massless_row`` its
    measures (make_robot's row: speed, eps_mech, eps)."""
    d = replica_cycles()
    fixed = [r for r in d["rows"] if r["part"] == "fixed"][-1]
    stable = [r for r in d["rows"] if r["part"] == "free" and r["rho"] < 1]
    full = [r for r in d["rows"] if r["eps"] >= 1.0]
    # the heaviest cycle: at full leg mass the one with the default sweep limits, else the solved branch's end
    heavy = ([r for r in full if r["part"] == "limited"] or full or [d["rows"][-1]])[-1]
    fp, cd, q = template_point, massless_cycle, massless_row
    sp = fp.stride
    cols = [("template (passive, Fig. 3.10)", f"{sp.x_advance / sp.stride_time:.3f}", f"{fp.state[0]:.4f}",
             f"constant, {math.degrees(fp.state[3]):.1f}°/s (ballistic torso)", "0", "0", "0"),
            ("massless robot (default cycle)", f"{q['speed']:.3f}", f"{cd.state[0]:.4f}",
             f"constant, {math.degrees(cd.state[3]):.1f}°/s (ballistic torso)", "0", f"{q['eps_mech']:.3f}",
             f"{q['eps']:.3f}")]
    what = {"held": "torque held until the stop", "limited": "default sweep limits", "free": "solved controller",
            "limits": "sweep limits solved"}
    reps = [(f"replica, ε = {fixed['eps']:.3f} (default controller)", fixed)]
    if stable:
        reps.append((f"replica, ε = {stable[-1]['eps']:.3f} (solved controller, the heaviest stable cycle)", stable[-1]))
    reps += [(f"replica, ε = {r['eps']:.3f} ({what[r['part']]}, ρ = {r['rho']:.2f})", r) for r in (full or [heavy])]
    for lab, r in reps:
        cols.append((lab, f"{r['speed']:.3f}", f"{r['y']:.4f}",
                     f"{math.degrees(r['thetadot_stop']):.1f} → {math.degrees(r['thetadot_apex']):.1f}°/s",
                     f"{r['impact']:.3f}", f"{r['eps_mech']:.3f}", f"{r['eps_el']:.3f}"))
    cols.append(("experiments (Scout II)", "0.9–1.3", "—", "not found in a source we could read", "—", "0.32",
                 "1.0–1.4"))
    L = ["## Legs with mass: template, massless robot, replica and experiments", ""]
    L.append("The Working Model replica of §2.7 (docs/replica.md: legs with Table 2.3's mass and inertia, the "
             "spring and damper between the leg's parts, the mechanical stop, the same bounding controller and "
             "drive): its cycles are continued from this page's default cycle in the leg mass, ε × Table 2.3's "
             f"(docs/replica.md, \"A homotopy in the leg mass\"), with the flight servo at {SERVO_HZ:g} Hz; "
             + ("at the full leg mass (ε = 1) the cycles found are unstable. " if full else
                f"the branch ends at ε = {heavy['eps']:.3f}. ")
             + "Per stride, at each cycle (ε_mech, ε_el = W / (m g Δx) of the hip work and the battery energy, m "
             "the whole robot: 19.32 kg massless, 19.32 + 3.88 ε kg with legs; the replica's flight servo draws its "
             "current through the drive, in its battery energy):")
    L.append("")
    L.append("| | speed [m/s] | apex height [m] | pitch rate in flight (last stop → apex) | impact losses [J] | "
             "ε_mech | ε_el |")
    L.append("|---|---|---|---|---|---|---|")
    for c in cols:
        L.append("| " + " | ".join(c) + " |")
    L.append("")
    em0, el0 = q["eps_mech"], q["eps"]
    dth = [abs(math.degrees(r["thetadot_apex"] - r["thetadot_stop"])) for r in d["rows"]]
    r = heavy
    gm, ge = (r["eps_mech"] - em0) / (0.32 - em0), (r["eps_el"] - el0) / (1.0 - el0)
    gaps = (f"of the mechanical gap to 0.32 they close {gm:.0%}, of the electrical gap to 1.0 {ge:.0%}" if gm >= 0 else
            f"they widen the mechanical gap to 0.32 (ε_mech {r['eps_mech'] - em0:+.3f}) and close {ge:.0%} of the "
            "electrical gap to 1.0")
    mass = "Table 2.3's full mass" if r["eps"] >= 1 else f"{r['eps']:.2f} of Table 2.3's mass"
    L.append(f"**The energy gap.** Against the massless robot (ε_mech {em0:.3f}, ε_el {el0:.3f}), legs with "
             f"{mass}, their impacts ({r['impact']:.2f} J per stride) and the stop give ε_mech {r['eps_mech']:.3f} "
             f"and ε_el {r['eps_el']:.3f} (the cycle with the {what[r['part']]}): {gaps}. The flight servo's current is in ε_el (through the "
             f"drive; {r['flight_battery']:.2f} J of the battery energy is drawn with both legs in the air). What they "
             "leave: the electronics and amplifier quiescent current (i_aux = 0) and the motor constants "
             "(representative, not Scout II's)"
             + ("" if r["eps"] >= 1 else ", and the rest of the leg mass (ε = 1, where no cycle was found)")
             + ". The pitch motion in flight is where the legs with mass differ most: the massless robot's torso is "
             "ballistic in flight, the replica's pitch rate changes by "
             f"{min(dth):.1f}–{max(dth):.1f}°/s between the last stop and the apex as the legs swing forward "
             "(its reaction on the torso).")
    L.append("")
    return L


def fmt(v, n=6) -> str:
    return f"{v:.{n}f}"


def vec(v, n=6) -> str:
    return "(" + ", ".join(f"{a:.{n}f}" for a in v) + ")"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "replica.md")
    args = ap.parse_args(argv)
    tm = template_module()
    m = massive_model("scout2_replica")
    pv = m.defaults
    par = {n: m.param(pv, n) for n in m.param_names}
    L = []
    L.append("# The Scout II Working Model replica: bounding on legs with mass")
    L.append("")
    L.append("The thesis checks its controllers on a Working Model 2D replica of the robot (§2.7, Fig. 2.14): "
             "a torso and two virtual legs whose lower part slides in the upper part on a spring and a damper, "
             "with a mechanical stop that keeps the lower part in during flight, and the parameters of Table 2.3. "
             "Its template is `examples/templates/scout2_replica.py` (the massive-leg vocabulary of "
             "docs/massive.md); this page is written by `docs/make_replica.py` (`make replica`).")
    L.append("")
    # -- conventions ------------------------------------------------------------------------------------
    L.append("## Conventions")
    L.append("")
    mleg, Ileg, l0 = tm.TABLE_LEG_MASS, tm.TABLE_LEG_INERTIA, tm.LEG_LENGTH
    L.append("**Per virtual leg.** A leg of the planar model stands for the two physical legs of a pair (§2.2), as "
             "in the massless template (docs/conventions.md): its masses, inertias, stiffness and damping are "
             f"twice Table 2.3's per-leg values: {fmt(2 * mleg, 2)} kg, {fmt(2 * Ileg, 4)} kg m^2, "
             f"k = {par['k_b']:.0f} N/m, b = {par['b']:.0f} N s/m. The torso keeps Table 2.3's {par['m']} kg and "
             f"{par['I']} kg m^2; the robot weighs {par['m'] + 4 * mleg:.2f} kg.")
    L.append("")
    L.append("**The unit of the leg inertia.** Table 2.3 prints the leg inertia as \"1.09 kg\". The radius of "
             f"gyration sqrt(I / m) of a {mleg} kg leg under each reading, against a uniform rod of the leg's "
             f"length {l0} m ({l0 / math.sqrt(12):.3f} m):")
    L.append("")
    L.append("| reading | I [kg m^2] | radius of gyration [m] | |")
    L.append("|---|---|---|---|")
    for name, val, verdict in (("kg m^2", 1.09, "impossible: three leg lengths"),
                               ("kg dm^2 (taken)", 1.09e-2, "plausible: a rod with a foot and a spring housing"),
                               ("kg cm^2", 1.09e-4, "implausible: all the mass within 1 cm of the centre")):
        L.append(f"| {name} | {val:.4g} | {math.sqrt(val / mleg):.4f} | {verdict} |")
    L.append("")
    parts = tm.part_inertias()
    I_hip = parts["Iu"] + parts["mu"] * tm.RU ** 2 + parts["If"] + parts["mf"] * (l0 - tm.CF) ** 2
    wn = math.sqrt(par["kp"] / I_hip)
    zeta = par["kd"] / (2 * I_hip * wn)
    L.append("**The split into upper and lower part** is not in the thesis. Assumed: equal masses "
             f"(mu = mf = {parts['mu']:.3f} kg per virtual leg), centres of mass ru = {tm.RU} m from the hip and "
             f"cf = {tm.CF} m from the toe, and equal part inertias Iu = If = {parts['Iu']:.6f} kg m^2 chosen so that "
             "the leg at its stop has Table 2.3's inertia about its centre of mass (parallel axes). The "
             "sensitivity of the results to the split is below.")
    L.append("")
    L.append(f"**The flight servo** τ = kp (γ_ref − γ) − kd γ̇ on the absolute leg angle, kp = {par['kp']} N m/rad, "
             f"kd = {par['kd']} N m s/rad: with the leg's inertia about the hip {I_hip:.4f} kg m^2 a natural frequency "
             f"of {wn / (2 * math.pi):.2f} Hz and a damping ratio of {zeta:.2f}. In stance the hip torques are the "
             f"constants tau_b = tau_f = {par['tau_b']} N m (pushing the legs back: the stand-in for the bounding "
             "controller's sweep).")
    L.append("")
    L.append("**Lift-off with a damper.** With b = 90 N s/m the damper's force, which resists the extension, "
             "exceeds the spring's before the lower leg reaches its stop, and the normal force λ_y falls to zero "
             "while the rigid no-slip contact still demands a tangential force. Releasing both forces (the hopper's "
             "lift-off) lets the compressed spring drive the light lower leg back into the ground within "
             "microseconds. The replica's template asks for a physical lift-off instead (`liftoff=\"slide\"`): at "
             "λ_y = 0 the toe leaves the ground where its free vertical acceleration is upward; else the tangential "
             "force is released first and the toe slides where the sliding contact's normal force holds it down; "
             "where neither is consistent the toe is held on the ground until the stop (its normal force then "
             "pulls, slightly). Sliding, the hip keeps its stance torque.")
    L.append("")
    L.append("**Swing.** A leg that reached its stop holds its absolute angle while the other leg is on the ground "
             "and swings to its setpoint once both are in the air (`swing=\"in_flight\"`).")
    L.append("")
    # -- one stride ---------------------------------------------------------------------------------------
    paths = [("interpreted (CasADi erk)", False)] + ([("compiled (DOP853)", True)] if compiler_available() else [])
    maps = {c: replica(compiled=c) for _, c in paths}
    strides = {c: maps[c].evaluate(X, U) for _, c in paths}
    L.append("## One bounding stride")
    L.append("")
    L.append(f"From x = {vec(X, 4)} (y [m], θ, φ_b, φ_f [rad], ẋ [m/s], θ̇, φ̇_b, φ̇_f [rad/s]: the legs at their "
             "setpoints γ_ref = (22°, 17°), turning with the torso), on each path:")
    L.append("")
    L.append("| | " + " | ".join(n for n, _ in paths) + " |")
    L.append("|---|" + "---|" * len(paths))
    rows = [
        ("events", lambda s: ", ".join(f"{n} {t:.6f} s" for n, t in s.event_times.items())),
        ("next apex", lambda s: vec(s.next, 6)),
        ("touchdown angles γ_td [deg]", lambda s: ", ".join(f"{g / DEG:.4f}" for g in s.touchdown)),
        ("kinetic energy lost [J]", lambda s: ", ".join(f"{n} {v:.6f}" for n, v in losses(s).items())),
        ("hip work W_hip, damper loss W_damp [J]", lambda s: f"{s.hip_work:.6f}, {s.damper_loss:.6f}"),
        ("E_start, E_end [J]", lambda s: f"{s.energy_start:.6f}, {s.energy_end:.6f}"),
        ("balance residual / E_start", lambda s: f"{s.energy_residual / s.energy_start:.1e}"),
    ]
    for label, f in rows:
        L.append(f"| {label} | " + " | ".join(f(strides[c]) for _, c in paths) + " |")
    L.append("")
    ends = contact_ends(maps[False], X, U)
    names = ("back", "front")
    desc = []
    for (t_slip, t_lo, t_stop), nm in zip(ends, names):
        if t_slip < 0 and t_lo < 0:
            desc.append(f"the {nm} toe left the ground at its stop ({t_stop:.6f} s)")
        elif t_slip < 0:
            desc.append(f"the {nm} toe left the ground at {t_lo:.6f} s, before its stop at {t_stop:.6f} s")
        else:
            desc.append(f"the {nm} leg's normal force fell to zero at {t_slip:.6f} s; its toe "
                        + (f"then left the ground at {t_lo:.6f} s" if t_lo >= 0 else "stayed on the ground (sliding or held) until its stop")
                        + f" at {t_stop:.6f} s")
    L.append("Contacts: " + "; ".join(desc) + ".")
    L.append("")
    # -- Jacobians -----------------------------------------------------------------------------------------
    L.append("## Exact Jacobians through the impacts of both legs")
    L.append("")
    L.append("Against central differences (h = 1e-6), the largest error relative to the largest entry:")
    L.append("")
    L.append("| path | A | B |")
    L.append("|---|---|---|")
    for name, c in paths:
        A, B = central(maps[c], X, U)
        L.append(f"| {name} | {rel(strides[c].A, A):.1e} | {rel(strides[c].B, B):.1e} |")
    if len(paths) == 2:
        a, b = strides[True], strides[False]
        L.append("")
        L.append(f"Compiled against interpreted: next apex {rel(a.next, b.next):.1e}, A {rel(a.A, b.A):.1e}, "
                 f"B {rel(a.B, b.B):.1e} (relative to the largest entry).")
    L.append("")
    # -- against the massless robot ----------------------------------------------------------------------
    s = strides[False]
    M0 = ReturnMap("scout2", Scout2Params(b=par["b"]), actuation=StanceTorque(("back", "front")))
    x0 = np.array([X[0], X[1], X[4], X[5]])
    s0 = M0.evaluate(x0, np.array([*s.touchdown, par["tau_b"], par["tau_f"]]))
    w0, d0 = float(np.sum(s0.hip_work)), float(np.sum(s0.damper_loss))
    th_lo, th_apex = flight_pitch(maps[False], s)
    mtot = par["m"] + 4 * mleg
    L.append("## Against the massless robot")
    L.append("")
    L.append("The massless Scout II template (`scout2`, the same torso, k and b = 90 N s/m, the same constant "
             "stance torques) from the same torso apex (y, θ, ẋ, θ̇), touching down at the replica's touchdown "
             "angles (its legs are placed there; the replica's are a result of the servo):")
    L.append("")
    L.append("| | replica (legs with mass) | massless template |")
    L.append("|---|---|---|")
    L.append(f"| sequence | {', '.join(s.sequence)} | {', '.join(s0.sequence)} |")
    L.append(f"| next apex height y [m] | {s.next[0]:.4f} | {s0.next[0]:.4f} |")
    L.append(f"| next apex θ [deg], θ̇ [deg/s] | {s.next[1] / DEG:.3f}, {s.next[5] / DEG:.2f} | "
             f"{s0.next[1] / DEG:.3f}, {s0.next[3] / DEG:.2f} |")
    L.append(f"| next apex ẋ [m/s] | {s.next[4]:.4f} | {s0.next[2]:.4f} |")
    L.append(f"| stride time [s], speed [m/s] | {s.stride_time:.4f}, {s.x_advance / s.stride_time:.4f} | "
             f"{s0.stride_time:.4f}, {s0.x_advance / s0.stride_time:.4f} |")
    L.append(f"| θ̇ at the last lift-off → apex [deg/s] | {th_lo / DEG:.2f} → {th_apex / DEG:.2f} | "
             f"constant in flight (a ballistic torso) |")
    L.append(f"| impact losses [J] | {s.impact_loss:.3f} | 0 |")
    L.append(f"| damper loss [J] | {s.damper_loss:.3f} | {d0:.3f} |")
    L.append(f"| hip work [J] | {s.hip_work:.3f} | {w0:.3f} |")
    L.append(f"| W_hip / (m g Δx) | {s.hip_work / (mtot * 9.81 * s.x_advance):.3f} (m = {mtot:.2f} kg) | "
             f"{w0 / (par['m'] * 9.81 * s0.x_advance):.3f} (m = {par['m']} kg) |")
    L.append("")
    L.append("One stride, not a cycle: the energy is not balanced (E changes over the stride), so the last row is "
             "the hip work of this stride per weight and distance, not the robot's specific resistance, which "
             "docs/robot.md reports at its cycles (0.20–0.25 mechanical against 0.32 measured).")
    L.append("")
    # -- the split ---------------------------------------------------------------------------------------
    L.append("## How much the split of the leg matters")
    L.append("")
    L.append("The leg's total mass and inertia about its centre of mass fixed, the upper part's share of the mass "
             "and the parts' centres of mass varied (interpreted path):")
    L.append("")
    L.append("| upper share | ru = cf [m] | next apex (y, θ, ẋ, θ̇) | impact losses [J] | W_damp [J] | W_hip [J] |")
    L.append("|---|---|---|---|---|---|")
    for frac, rc in ((0.5, 0.1), (0.25, 0.1), (0.75, 0.1), (0.5, 0.07), (0.5, 0.13)):
        p = tm.part_inertias(frac, rc, rc)
        P = replica(p | {"ru": rc, "cf": rc}, compiled=compiler_available())
        try:
            r = P.evaluate(X, U, jacobian=False)
            L.append(f"| {frac} | {rc} | {vec(r.next[[0, 1, 4, 5]], 4)} | {r.impact_loss:.3f} | {r.damper_loss:.3f} | "
                     f"{r.hip_work:.3f} |")
        except StrideError as exc:
            L.append(f"| {frac} | {rc} | fails: {str(exc).split('fails: ')[-1].split(' at t=')[0]} | | | |")
    L.append("")
    # -- where strides fail, cycles ----------------------------------------------------------------------
    L.append("## Where strides fail, and limit cycles")
    L.append("")
    L.append("Strides from apexes with the legs at their setpoints (φ̇ = −θ̇), over apex height, speed, setpoints "
             "and stance torque:")
    L.append("")
    L.append("| tau_b = tau_f [N m] | y [m] | ẋ [m/s] | γ_ref [deg] | outcome |")
    L.append("|---|---|---|---|---|")
    Pc = maps[True] if compiler_available() else maps[False]
    n_ok = n_all = 0
    for tau in (-12.0, -24.0):
        for y0, xd in ((0.36, 1.4), (0.40, 1.4), (0.40, 2.0)):
            for gb, gf in ((22, 17), (20, 20)):
                x = np.array([y0, 0.0, gb * DEG, gf * DEG, xd, 0.5, -0.5, -0.5])
                P = replica({"tau_b": tau, "tau_f": tau}, compiled=Pc.compiled)
                n_all += 1
                try:
                    r = P.evaluate(x, np.array([gb, gf]) * DEG, jacobian=False)
                    n_ok += 1
                    out = f"apex at {r.stride_time:.4f} s, y = {r.next[0]:.4f} m, ẋ = {r.next[4]:.4f} m/s"
                except StrideError as exc:
                    out = "fails: " + str(exc).split("fails: ")[-1].split(" (events")[0]
                L.append(f"| {tau} | {y0} | {xd} | {gb}, {gf} | {out} |")
    L.append("")
    L.append(f"{n_ok} of {n_all} strides reach their apex (\"the toe\" is the back leg's, leg 1 the front leg). "
             "The others end with a toe striking the ground: the "
             "swinging massive leg needs toe clearance, which the massless legs never do (they are placed at "
             "their touchdown angles without swinging); the thesis names the toe clearance the flight control "
             "must assure (§5).")
    L.append("")
    # Newton from the example with the exact A
    x, it, msg = X.copy(), 0, ""
    try:
        r = Pc.evaluate(x, U)
        for it in range(30):
            res = r.next - x
            if np.abs(res).max() < 1e-10:
                break
            dx = np.linalg.lstsq(r.A - np.eye(len(x)), -res, rcond=None)[0]
            lam = 1.0
            while lam > 1e-3:
                try:
                    r2 = Pc.evaluate(x + lam * dx, U)
                    if np.abs(r2.next - x - lam * dx).max() < (1 - 0.1 * lam) * np.abs(res).max():
                        break
                except StrideError:
                    pass
                lam /= 2
            else:
                msg = f"the line search failed at |P(x) − x| = {np.abs(res).max():.3g}"
                break
            x, r = x + lam * dx, r2
        else:
            msg = f"no convergence in 30 iterations (|P(x) − x| = {np.abs(r.next - x).max():.3g})"
    except StrideError as exc:
        msg = str(exc)
    if not msg:
        ev = np.linalg.eigvals(r.A)
        L.append(f"Newton with the exact A from the example converges in {it} iterations to the bounding cycle "
                 f"x* = {vec(x, 6)}, spectral radius {np.abs(ev).max():.4f} "
                 f"({'stable' if np.abs(ev).max() < 1 else 'unstable'}).")
    else:
        L.append(f"A limit cycle at these torques and setpoints: Newton with the exact A and a line search from the "
                 f"example stops: {msg}. No bounding cycle with constant stance torques was found from there.")
    L.append("")
    L.append("## Limit cycles at light damping")
    L.append("")
    L.append("With the forward speed pinned at ẋ = 1 m/s and the stance torque (equal on both legs, tau_b = tau_f = "
             "−c) solved with the state, Newton with the exact A (∂P/∂c by central differences) finds bounding "
             "cycles of the undamped replica at γ_ref = (18°, 14°), continued in the leg damping b:")
    L.append("")
    L.append("| b [N s/m] | x* (y, θ, φ_b, φ_f, ẋ, θ̇, φ̇_b, φ̇_f) | c [N m] | stride [s] | speed [m/s] | "
             "impact losses [J] | W_damp [J] | W_hip / (m g Δx) | ρ(A) | sequence |")
    L.append("|---|---|---|---|---|---|---|---|---|---|")
    z = CYCLE_GUESS.copy()
    cycles = []
    for b in CYCLE_B:
        z_new, sc, info = replica_cycle(z, b, CYCLE_U, 1.0, Pc.compiled)
        if sc is None:
            L.append(f"| {b:g} | Newton stops: {info} | | | | | | | | |")
            break
        z = z_new
        rho = float(np.abs(np.linalg.eigvals(sc.A)).max())
        cycles.append((b, z.copy(), sc, rho))
        L.append(f"| {b:g} | {vec(z[:8], 5)} | {z[8]:.4f} | {sc.stride_time:.4f} | {sc.x_advance / sc.stride_time:.4f} | "
                 f"{sc.impact_loss:.3f} | {sc.damper_loss:.3f} | {sc.hip_work / (mtot * 9.81 * sc.x_advance):.4f} | "
                 f"{rho:.3f} | {', '.join(sc.sequence)} |")
    L.append("")
    L.append("Every cycle found is unstable at its fixed setpoints and torques (ρ > 1). Along the family the apex "
             "falls as the damping grows, and the continuation ends far below Table 2.3's 90 N s/m.")
    L.append("")
    L.append("The massless template at each damped cycle's touchdown angles, the same pinned speed and its own "
             "torque solved (Newton from the replica's torso state and torque):")
    L.append("")
    L.append("| b [N s/m] | | y [m] | θ [deg] | θ̇ [deg/s] | c [N m] | speed [m/s] | impact losses [J] | "
             "W_hip / (m g Δx) | ρ(A) |")
    L.append("|---|---|---|---|---|---|---|---|---|---|")
    for b, zc, sc, rho in cycles:
        if b == 0:
            continue
        L.append(f"| {b:g} | replica | {zc[0]:.4f} | {zc[1] / DEG:.3f} | {zc[5] / DEG:.2f} | {zc[8]:.4f} | "
                 f"{sc.x_advance / sc.stride_time:.4f} | {sc.impact_loss:.3f} | "
                 f"{sc.hip_work / (mtot * 9.81 * sc.x_advance):.4f} | {rho:.3f} |")
        xm, sm, info = massless_cycle(np.array([zc[0], zc[1], zc[4], zc[5], zc[8]]), b, sc.touchdown, 1.0)
        if sm is None:
            L.append(f"| {b:g} | massless | Newton stops: {info} | | | | | | | |")
        else:
            w = float(np.sum(sm.hip_work))
            L.append(f"| {b:g} | massless | {xm[0]:.4f} | {xm[1] / DEG:.3f} | {xm[3] / DEG:.2f} | {xm[4]:.4f} | "
                     f"{sm.x_advance / sm.stride_time:.4f} | 0 | {w / (par['m'] * 9.81 * sm.x_advance):.4f} | "
                     f"{np.abs(np.linalg.eigvals(sm.A)).max():.3f} |")
    L += controlled_section(X, U, mtot)
    L += cycles_section()
    write_atomic(args.out, "\n".join(L) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
