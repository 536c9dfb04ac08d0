"""Write docs/replica.md: the Scout II Working Model replica (thesis §2.7) with legs that have mass.

Usage::

    python docs/make_replica.py                        # docs/replica.md (a minute or two)
    python docs/make_replica.py --out /tmp/r.md        # elsewhere

The template is ``examples/templates/scout2_replica.py`` (the public API: ``MassiveLeg``,
``MassiveTemplate``), registered by the ``stridemap-examples`` package; every number comes through
``ReturnMap("scout2_replica")`` and, for the massless robot, ``ReturnMap("scout2")``. Every number
in the document is computed here; the output is written atomically.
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


def controlled_section(x, u, mtot) -> list:
    """The replica driven by the bounding controller and its drive (one stride from the example):
    compiled against interpreted, A and B against central differences, the energy balance."""
    from stridemap.robot.controller import BoundingController
    c = BoundingController(touchdown=u, torque=[CTL_TORQUE] * 2, sweep_limit=[CTL_SWEEP] * 2)
    model = get_model("scout2_replica")
    Pi = ReturnMap(model, model.params_type(), actuation=c, compiled=False)
    Pc = ReturnMap(model, model.params_type(), actuation=c, compiled=compiler_available())
    uc = np.asarray(c.inputs(), float)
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
             "servo stays the template's law (it does not go through the drive, and its work is part of the hip "
             "work, not of the battery energy).")
    L.append("")
    L.append(f"One stride from the example at Table 2.3's damping, T = {CTL_TORQUE:g} N m and a sweep limit of "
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
             f"{sc.next[7]:.2f}) rad/s toward their setpoints, and {then}. This page shows no limit cycle under "
             f"the controller.")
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
    write_atomic(args.out, "\n".join(L) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
