"""Compiled event-driven DOP853 integration of one stride, with exact forward sensitivities.

The compiled return map integrates the hybrid ODE of :mod:`stridemap.core.hybrid` (the same
state, indicators and transitions as the CasADi ``erk`` path) with the explicit
Runge–Kutta pair of order 8(5,3) of Dormand and Prince (DOP853; Hairer, Nørsett and
Wanner, *Solving ODEs I*, §II.10; the coefficients and the step-size control of
``scipy.integrate.DOP853``), the method the thesis's MATLAB/scipy workflow of §3.4.2 relies
on. Only the continuous states q, q̇ enter the error control (rtol = atol = ``tol``).

With w = (x, u) the map inputs, S = ∂z/∂w the sensitivity of the hybrid state z and
P_w = ∂p/∂w (constant), each accepted step and each event update

* step:  z⁺ = Φ_h(z),  S⁺ = ∂Φ_h/∂z · S + ∂Φ_h/∂p · P_w — the exact derivative of the discrete
  step: the Runge–Kutta stages of the variational equation, Kd_s = J_s·(S + h Σ_j a_sj Kd_j) +
  ∂f/∂u(Y_s)·P_w with the stage Jacobians J_s = ∂f/∂z(Y_s) at the stage states Y_s of the
  accepted nominal step (which the step returns, so they are not recomputed). One CasADi
  Function gives the nonzeros of J_s and ∂f/∂u; the C driver applies them to all directions
  at once, on the rows they can change only (the same recursion, seeded with 0 and forced by
  the stage derivatives, gives ∂Φ_s/∂s for the event-time terms);
* after an event, an indicator that starts at zero and rises (a lift-off indicator after the
  touchdown, a re-touch indicator after the lift-off) caps the next step at half the time to its
  predicted peak, ½ ġ/|g̈| (when g̈ < 0), so that a stance or flight shorter than one step is
  resolved by the ordinary sign checks instead of being stepped over;
* event k, located in the step in which its indicator g_k turns ≤ 0 as the root s* of
  g_k(Φ_s(z), p) = 0 (Illinois regula falsi on the partial step, to ~1e-15 s):
  ds*/dw = −(∇_z g_k · S* + ∇_p g_k · P_w) / (∇_z g_k · ∂Φ_s/∂s),
  S⁻ = S* + ∂Φ_s/∂s · ds*/dw,   S⁺ = ∂Δ_k/∂z · S⁻ + ∂Δ_k/∂p · P_w,
  where S* = ∂Φ_{s*}/∂z · S + ∂Φ_{s*}/∂p · P_w and Δ_k is the transition of
  :class:`~stridemap.core.hybrid.HybridSystem`.
  Integrating on from the event makes the state at every later instant a function of the
  event time, so these are the event-time (saltation) terms of A and B (Eq. 4.8).

Every formula above is a CasADi SX Function code-generated to C, except the products of
the stage and transition Jacobians with the tangents (and the event-time update), which are
short C loops: the generated code holds each Jacobian once, not once per direction. A hand-written C driver
(``stride_driver.c``) holds the control flow — accept/reject, sign checks, bracketing, which
event comes first, stop at the apex or at ``t_max`` — and those loops, and exposes the stride
as a CasADi external Function, so it is called like any other compiled Function.

A controlled system (a :class:`~stridemap.core.hybrid.HybridSystem` with a controller, e.g. the
robot of :mod:`stridemap.robot.controlled`) runs on the same driver: its drive's regime flags are
entries of the state, constant between events, and the drive is linear in them, so one step
Function per contact configuration serves every combination of regimes
(:meth:`~stridemap.core.hybrid.HybridSystem.ode_in_contact`; a leg's flags out of stance are
constants there). Its sensitivities are taken along the inputs it names (``compile_stride(...,
inputs=)``: touchdown angles, torques and sweep limits, not the ground heights), and its
per-event Functions, most of its code, are compiled lighter (``light_events``). A template with
massive legs (:class:`~stridemap.core.massive.MassiveSystem`) has one step Function per
configuration of its legs' constraint kinds (stance, locked, free flight or sliding), not of
their contacts only, so that a flight step does not evaluate the other kinds' accelerations; with
several legs it gives its stage Jacobians itself (:meth:`MassiveSystem.ode_jacobians_in_kinds
<stridemap.core.massive.MassiveSystem.ode_jacobians_in_kinds>`: the accelerations' derivative by
the implicit function theorem, without columns for its modes and flags, whose tangents are zero),
and the indicators inactive in a configuration are constants of its step
(:meth:`MassiveSystem.inactive_indicators <stridemap.core.massive.MassiveSystem.inactive_indicators>`).

Example
-------
>>> import numpy as np
>>> from stridemap import ReturnMap
>>> P = ReturnMap("slip")                      # compiled: this driver (erk without a compiler)
>>> st = P.integrator_stats([1.0, 7.0], [np.deg2rad(26)])
>>> st["method"] == ("dop853" if P.compiled else "erk"), st["events"]   # touchdown, lift-off, apex
(True, 3)
"""
from __future__ import annotations

import hashlib
from importlib import resources

import casadi as ca

from . import compiled as _compiled

__all__ = ["tableau", "compile_stride", "tangent_rows", "MAX_STEPS", "STATS", "RETURN_CODES", "START_REFUSED"]

#: The counters returned by the compiled ``stats`` Function (one map + Jacobian evaluation).
STATS = ("steps", "rejected", "events", "event_search_steps", "sensitivity_steps", "rhs_evaluations",
         "tangent_evaluations", "cascaded_transitions", "event_steps")
#: Return codes of the compiled drivers (``stride_driver.c``) → what failed.
RETURN_CODES = {
    1: "more than MAX_STEPS = 200000 steps (a very stiff or heavily damped leg?)",
    2: "the step size fell below 10 ulp of the time (the state blew up or the leg is too stiff)",
    3: "more events than the gait table allows (events chattering)",
    4: "an event indicator became non-finite during the event search",
    10: "a generated function returned an error",
    20: "the start apex fails the start-apex checks (a hip at or below the ground or its touchdown height)",
}
#: The drivers' return code for a start apex that fails the start-apex checks (nothing integrated).
START_REFUSED = 20
#: Steps (accepted or rejected, event searches excluded) before the stride is abandoned.
MAX_STEPS = 200000

# DOP853 coefficients (Hairer's dop853.f, as in scipy.integrate._ivp.dop853_coefficients).
_C = (0.0, 0.05260015195876773, 0.0789002279381516, 0.1183503419072274, 0.2816496580927726,
      0.3333333333333333, 0.25, 0.3076923076923077, 0.6512820512820513, 0.6, 0.8571428571428571, 1.0)
_A = (
    {},
    {0: 0.05260015195876773},
    {0: 0.0197250569845379, 1: 0.0591751709536137},
    {0: 0.02958758547680685, 2: 0.08876275643042054},
    {0: 0.2413651341592667, 2: -0.8845494793282861, 3: 0.924834003261792},
    {0: 0.037037037037037035, 3: 0.17082860872947386, 4: 0.12546768756682242},
    {0: 0.037109375, 3: 0.17025221101954405, 4: 0.06021653898045596, 5: -0.017578125},
    {0: 0.03709200011850479, 3: 0.17038392571223998, 4: 0.10726203044637328, 5:
     -0.015319437748624402, 6: 0.008273789163814023},
    {0: 0.6241109587160757, 3: -3.3608926294469414, 4: -0.868219346841726, 5: 27.59209969944671,
     6: 20.154067550477894, 7: -43.48988418106996},
    {0: 0.47766253643826434, 3: -2.4881146199716677, 4: -0.590290826836843, 5:
     21.230051448181193, 6: 15.279233632882423, 7: -33.28821096898486, 8:
     -0.020331201708508627},
    {0: -0.9371424300859873, 3: 5.186372428844064, 4: 1.0914373489967295, 5: -8.149787010746927,
     6: -18.52006565999696, 7: 22.739487099350505, 8: 2.4936055526796523, 9:
     -3.0467644718982196},
    {0: 2.273310147516538, 3: -10.53449546673725, 4: -2.0008720582248625, 5: -17.9589318631188,
     6: 27.94888452941996, 7: -2.8589982771350235, 8: -8.87285693353063, 9: 12.360567175794303,
     10: 0.6433927460157636},
)
_B = (0.054293734116568765, 0.0, 0.0, 0.0, 0.0, 4.450312892752409, 1.8915178993145003,
      -5.801203960010585, 0.3111643669578199, -0.1521609496625161, 0.20136540080403034,
      0.04471061572777259)
_E3 = (-0.18980075407240762, 0.0, 0.0, 0.0, 0.0, 4.450312892752409, 1.8915178993145003,
      -5.801203960010585, -0.4226823213237919, -0.1521609496625161, 0.20136540080403034,
      0.02265179219836082, 0.0)
_E5 = (0.01312004499419488, 0.0, 0.0, 0.0, 0.0, -1.2251564463762044, -0.4957589496572502,
      1.6643771824549864, -0.35032884874997366, 0.3341791187130175, 0.08192320648511571,
      -0.022355307863886294, 0.0)


def tableau():
    """The DOP853 coefficients (c, A rows as {column: value}, b, e3, e5) used by the driver."""
    return _C, _A, _B, _E3, _E5


def _lincomb(coefs, terms):
    out = None
    for c, t in zip(coefs, terms):
        if c == 0:
            continue
        out = c * t if out is None else out + c * t
    return out


def _step_expr(f, z, p, h):
    """One DOP853 step Φ_h(z), its 12 stage states and 13 stage derivatives (the last at Φ_h(z))."""
    K, Y = [f(z, p)], [z]
    for s in range(1, 12):
        row = _A[s]
        Y.append(z + h * _lincomb([row[j] for j in sorted(row)], [K[j] for j in sorted(row)]))
        K.append(f(Y[-1], p))
    z1 = z + h * _lincomb(_B, K)
    K.append(f(z1, p))
    return z1, Y, K


def _error_norm(K, z, z1, h, tol, ndyn):
    """scipy's DOP853 error norm (``_estimate_error_norm``) over the continuous states."""
    e5 = _lincomb(_E5, [k[:ndyn] for k in K])
    e3 = _lincomb(_E3, [k[:ndyn] for k in K])
    scale = tol + tol * ca.fmax(ca.fabs(z[:ndyn]), ca.fabs(z1[:ndyn]))
    n5 = ca.sumsqr(e5 / scale)
    n3 = ca.sumsqr(e3 / scale)
    den = n5 + 0.01 * n3
    return ca.if_else(den == 0, 0, ca.fabs(h) * n5 / ca.sqrt(ca.fmax(den, 1e-300) * ndyn))


def _dense_outputs(f):
    """``f`` with every output densified (codegen writes sparse outputs compressed)."""
    if all(f.nnz_out(i) == f.numel_out(i) for i in range(f.n_out())):
        return f
    ins = f.sx_in()
    return ca.Function(f.name(), ins, [ca.densify(o) for o in f.call(ins)], f.name_in(), f.name_out())


def tangent_rows(hs, init, Z, P, cols, posts, field_rows) -> set:
    """The rows of the hybrid state whose tangents ∂z/∂w can be nonzero during a stride.

    Those of S0 (the start apex), the rows ``field_rows`` the steps can change (those of ∂f/∂z,
    ∂f/∂u and of the field itself, which enters the event-time terms), and, to a fixed point, every
    row a transition in ``posts`` makes depend on one of them or on the inputs (``cols``: the
    columns ∂/∂u of the differentiated inputs). The other rows (the leg modes, the drive's regime
    flags, done and fault: piecewise constant) have zero tangents throughout, so the transitions'
    Jacobians need no columns for them.
    """
    nz = hs.nz
    S0 = init.call(init.sx_in())[2]
    rows = {r for r in range(nz) if any(not S0[r, c].is_zero() for c in range(S0.size2()))} | set(field_rows)
    def entries(m):   # (row, column) of the entries of m that are not the constant 0
        jr, jc = m.sparsity().get_triplet()
        return [(r, c) for k, (r, c) in enumerate(zip(jr, jc)) if not m.nz[k].is_zero()]

    deps = []
    for post in posts:
        deps.append((entries(ca.jacobian(post, Z)), {r for r, _ in entries(cols(ca.jacobian(post, P)))}))
    changed = True
    while changed:
        changed = False
        for pairs, from_inputs in deps:
            new = {r for r, c in pairs if c in rows} | from_inputs
            if not new <= rows:
                rows |= new
                changed = True
    return rows


def _sub_functions(prefix, hs, outputs, init, dirs, prune=False):
    """The SX Functions the C driver calls (all arithmetic of the integration); ``dirs``: the
    indices in u of the differentiated inputs; with ``prune`` the transitions' Jacobians have
    the columns of :func:`tangent_rows` only."""
    cols = _input_columns(dirs)
    nz, np_, nw = hs.nz, hs.np, init.size2_out(2)
    ndyn = 2 * hs.model.nq
    Z, P, h, tol = ca.SX.sym("z", nz), ca.SX.sym("p", np_), ca.SX.sym("h"), ca.SX.sym("tol")
    S = ca.SX.sym("S", nz, nw)
    # the driver stops at `done`, so the right-hand side is built with done = 0 (no freezing)
    ode = ca.substitute(hs.dae["ode"], hs.dae["x"][hs.index["done"]], 0)
    f = ca.Function("f", [hs.dae["x"], hs.dae["p"]], [ode])
    # w = (x, the inputs u[dirs]), with p = (u, pv), u the map inputs
    nx = len(hs.model.state_names)
    # the stage Jacobians: ∂f/∂z and the columns ∂f/∂u of the differentiated inputs, as their
    # nonzeros; the C driver applies them to the tangents (the variational stages) itself
    jz = ca.jacobian(ode, hs.dae["x"])
    frozen = _frozen_columns(hs)
    if frozen:   # no columns for the states without tangents (a massive-leg system's flags and modes)
        r, c = jz.sparsity().get_triplet()
        kept = [(i, j) for i, j in zip(r, c) if j not in frozen]
        jz = ca.project(jz, ca.Sparsity.triplet(nz, nz, [i for i, _ in kept], [j for _, j in kept]))
    ju = cols(ca.jacobian(ode, hs.dae["p"]))
    # the indicators at the step's end and their time derivatives ∇g(z1) · f(z1), with f(z1) = K[12]
    # (the step's last stage derivative): the driver's crossing checks need them after every step
    F = ca.SX.sym("F", nz)
    # the indicators as functions of (Z, P) (also those of the events below)
    zero = ca.substitute(ca.substitute(hs.dae["zero"], hs.dae["x"], Z), hs.dae["p"], P)
    g_gd = ca.Function("g_gd", [Z, P, F], [zero, ca.jtimes(zero, Z, F)])
    # one step and one stage-Jacobian Function per contact configuration (which legs are in
    # stance; constant within a step): each holds the forces of its own phase only, so a flight
    # or single-stance step does not compute the other legs' (the driver picks by the modes)
    steps, jzs, step_rows = [], [], set()
    fields = _contact_fields(hs)
    for c, ode_c in enumerate(fields):
        ode_c = ca.substitute(ode_c, hs.dae["x"][hs.index["done"]], 0)
        # the indicators with the states known in this configuration (a controlled leg's flags
        # out of stance, HybridSystem.constant_in_contact) fixed: its regime indicators drop out
        fixed = _configuration_constants(hs, c) if len(fields) > 1 else {}
        g_gd_c = g_gd if not fixed else ca.Function("g_gd", [Z, P, F], ca.substitute(
            list(g_gd(Z, P, F)), [ca.vertcat(*[Z[k] for k in fixed])], [ca.vertcat(*[ca.SX(v) for v in fixed.values()])]))
        if _gives_jacobians(hs):   # and the indicators inactive in its kinds: their constant 1, rate 0
            g_c, gd_c = g_gd_c(Z, P, F)
            for k in hs.inactive_indicators(_leg_kinds(hs, c)):
                g_c[k], gd_c[k] = 1, 0
            g_gd_c = ca.Function("g_gd", [Z, P, F], [g_c, gd_c])
        step_rows |= {r for r in ode_c.sparsity().row() if not (ode_c[r].is_constant() and
                                                               float(ca.evalf(ode_c[r])) == 0.0)}
        f_c = ca.Function("f", [hs.dae["x"], hs.dae["p"]], [ode_c])
        z1, Ys, K = _step_expr(f_c, Z, P, h)
        err = _error_norm(K, Z, z1, h, tol, ndyn)
        g1, gd1 = g_gd_c(z1, P, K[12])
        # the step also returns its stage states and stage derivatives, which the sensitivity
        # pass of an accepted step reuses instead of recomputing them
        steps.append(_cheaper(_dense_outputs(ca.Function(f"{prefix}_step{c}", [Z, P, h, tol],
                                          [z1, err, ca.horzcat(*Ys), ca.horzcat(*K[:12]), g1, gd1]))))
        # on the pattern of the full field's Jacobian (the configuration's is a subset: its field
        # is the full one with the contact flags fixed, which removes dependencies only)
        given = _field_jacobians(hs, c)
        jz_c, ju_c = (ca.jacobian(ode_c, hs.dae["x"]), cols(ca.jacobian(ode_c, hs.dae["p"]))) if given is None \
            else (given[0], cols(given[1]))
        if not (jz_c.sparsity().is_subset(jz.sparsity()) and ju_c.sparsity().is_subset(ju.sparsity())):
            raise RuntimeError(f"{hs.model.name}: the field of contact configuration {c} depends on states "
                               f"the full field does not (HybridSystem.ode_in_contact is inconsistent)")
        jz_c, ju_c = ca.project(jz_c, jz.sparsity()), ca.project(ju_c, ju.sparsity())
        jzs.append(_cheaper(_dense_outputs(ca.Function(f"{prefix}_jz{c}", [hs.dae["x"], hs.dae["p"]],
                                                       [_nonzeros(jz_c), _nonzeros(ju_c)]))))
    fns = {
        "rhs": ca.Function(f"{prefix}_rhs", [Z, P], [f(Z, P)]),
        "step": ca.Function.conditional(f"{prefix}_step", steps, steps[0]),
        "jz": ca.Function.conditional(f"{prefix}_jz", jzs, jzs[0]),
    }
    sparsity = {"jz": jz.sparsity(), "ju": ju.sparsity(),
                # nonzeros of ∂f/∂z that are constants (folded into the C products)
                "jz_const": {i: float(ca.evalf(jz.nz[i])) for i in range(jz.nnz()) if jz.nz[i].is_constant()}}
    # events: indicators, transitions and the event-time sensitivity (module docstring)
    # indicators and their time derivatives ġ = ∇_z g · f (for the in-step crossing checks)
    zero_dot = ca.jtimes(zero, Z, f(Z, P))
    fns["zero_dot"] = ca.Function(f"{prefix}_zero_dot", [Z, P], [zero, zero_dot])
    # and their second time derivatives g̈ = ∇_z ġ · f (the step cap after a transition)
    fns["zero_ddot"] = ca.Function(f"{prefix}_zero_ddot", [Z, P], [zero, zero_dot, ca.jtimes(zero_dot, Z, f(Z, P))])
    # the transition of each event and its sensitivity update as separate Functions behind a
    # switch on the event index (codegen: a C switch), so that an event costs its own branch
    # only, not every event's (the transition of events.py is one if_else chain over all)
    def at(expr):
        return ca.substitute(expr, ca.vertcat(hs.dae["x"], hs.dae["p"]), ca.vertcat(Z, P))

    jumps, posts, posts_s = [], [], []
    for n_e, e in enumerate(hs.events):
        post_e = at(hs.apply(e, hs.dae["x"], hs.dae["p"]))
        # event e alone (no coinciding event of another leg): where no other event coincides
        # the two are equal entry by entry, so `cascaded` = the number of entries that differ
        # tells the driver which Jacobian to take (a coinciding event always changes a mode)
        post_s = at(hs.apply(e, hs.dae["x"], hs.dae["p"], cascade=False))
        cascaded = ca.sum1(post_e != post_s)
        jumps.append(_dense_outputs(ca.Function(f"{prefix}_jump{n_e}", [Z, P], [post_e, cascaded])))
        posts.append(post_e)
        posts_s.append(post_s)
    # with the sensitivities: the transition and its Jacobians, ∂Δ/∂z as its nonzeros row by row
    # (padded to the largest count), ∂Δ/∂u, ∇_z g_k and ∂g_k/∂u; the C driver applies them
    # (smap_jump_tangent: the event-time term and the jump of the tangents). Two sets: of the
    # whole transition, with the coinciding events (≈ 40 KB of code each for Scout II's
    # touchdowns and lift-offs, which differentiate the other legs' fields), and of the event
    # alone (≈ 2 KB), which is all but the pronk's strides need
    def jump_jacobians(name, ps):
        jac_t = [ca.jacobian(post_e, Z).T for post_e in ps]   # column j of the transpose = row j
        if keep is not None:   # ∂Δ/∂z on the columns whose tangents can be nonzero only
            jac_t = [ca.project(jt, jt.sparsity().intersect(keep)) for jt in jac_t]
        max_nnz = max(1, *(j.nnz() for j in jac_t))
        out = []
        for n_e, (post_e, jt) in enumerate(zip(ps, jac_t)):
            jv = ca.vertcat(jt.nz[:] if jt.nnz() else ca.SX(0, 1), ca.SX.zeros(max_nnz - jt.nnz(), 1))
            jp = ca.densify(cols(ca.jacobian(post_e, P)))
            gz = ca.densify(ca.jacobian(zero[n_e], Z)).T
            gp = ca.densify(cols(ca.jacobian(zero[n_e], P))).T
            out.append(_dense_outputs(ca.Function(f"{prefix}_{name}{n_e}", [Z, P], [post_e, jv, jp, gz, gp])))
        return ca.Function.conditional(f"{prefix}_{name}", out, out[0]), jac_t

    fns["jump"] = ca.Function.conditional(f"{prefix}_jump", jumps, jumps[0])
    keep = None
    if prune:   # the rows of the transposed Jacobians (columns of ∂Δ/∂z) of the tangent rows
        rows = tangent_rows(hs, init, Z, P, cols, posts + posts_s, set(jz.row()) | set(ju.row()) | step_rows)
        keep = ca.Sparsity.triplet(nz, nz, [r for r in sorted(rows) for _ in range(nz)],
                                   [c for _ in sorted(rows) for c in range(nz)])
        sparsity["tangent_rows"] = sorted(rows)
        if rows & set(frozen):
            raise RuntimeError(f"{hs.model.name}: states {sorted(rows & set(frozen))} have tangents, but the stage "
                               f"Jacobians leave them out (MassiveSystem.piecewise_constant_states)")
    fns["jump_jac_alone"], sparsity["jump_alone"] = jump_jacobians("jump_jac_alone", posts_s)
    fns["jump_jac"], sparsity["jump"] = jump_jacobians("jump_jac", posts)
    fns["init"] = init
    fns["finish"] = ca.Function(f"{prefix}_finish", outputs.sx_in()[:3], outputs.call(outputs.sx_in()[:3])[:2])
    zf, z0, pv = outputs.sx_in()[:3]
    Sf, S0 = ca.SX.sym("Sf", nz, nw), ca.SX.sym("S0", nz, nw)
    Y, D, dYdzf, dYdz0 = outputs(zf, z0, pv)
    J = ca.mtimes(dYdzf, Sf) + ca.mtimes(dYdz0, S0)
    fns["finish_sens"] = ca.Function(f"{prefix}_finish_sens", [zf, Sf, z0, S0, pv],
                                     [Y, D, ca.densify(J[:, :nx]), ca.densify(J[:, nx:])])
    # the C driver reads every output as a dense array: no structural zeros may be dropped
    fns = {k: _dense_outputs(f) for k, f in fns.items()}
    # the arithmetic of every step (not the once-per-stride init and finish: their outputs,
    # e.g. the energies, stay those of the model's own expressions to the last bit)
    fns = {k: _cheaper(f) if k in _PER_STEP else f for k, f in fns.items()}
    sparsity["n_contact"] = len(steps)
    # the rows whose stage derivatives can be nonzero (in some configuration): the others' are 0
    sparsity["step_rows"] = sorted(step_rows)
    return fns, sparsity


#: The sub-functions evaluated at every step (``_cheaper`` rewrites them).
_PER_STEP = ("rhs", "zero_dot", "zero_ddot")   # (and each configuration's step and jz)


def _cheaper(f: ca.Function) -> ca.Function:
    """``f`` (an SX Function) with the same outputs computed with fewer expensive operations.

    Two rewrites of its expression graph, both exact in real arithmetic (in floating point
    they change results at the level of rounding):

    * every division a / b becomes a · (1/b), with one reciprocal per distinct denominator
      (1/b of a constant is folded): a division costs 4–15 multiplications' time, and the
      derivatives of a rigid-body right-hand side divide many terms by the same leg length,
      mass or inertia (the quotient rule of ∂f/∂z alone makes 26 divisions of Scout II's
      double stance, 8 distinct denominators);
    * common subexpressions are merged (``casadi.cse``): the algorithmic derivative rebuilds
      sin θ, cos θ and the leg lengths once per Jacobian entry.
    """
    ins = f.sx_in()
    work, version, recip = {}, {}, {}
    outs = [[None] * f.nnz_out(j) for j in range(f.n_out())]
    for k in range(f.n_instructions()):
        op, i, o = f.instruction_id(k), f.instruction_input(k), f.instruction_output(k)
        if op == ca.OP_INPUT:
            val = ins[i[0]].nz[i[1]]
        elif op == ca.OP_OUTPUT:
            outs[o[0]][o[1]] = work[i[0]]
            continue
        elif op == ca.OP_CONST:
            val = ca.SX(f.instruction_constant(k))
        elif op == ca.OP_DIV:
            b = work[i[1]]
            if b.is_constant():
                val = work[i[0]] * ca.SX(1.0 / float(ca.evalf(b)))
            else:
                key = version[i[1]]
                if key not in recip:
                    # 0.5 · (2/b) is 1/b to the last bit (scaling by 2 is exact); written so, CasADi
                    # does not fold x · (1/b) back into x / b as it builds the product (it would
                    # with 1/b itself; switching its simplification off instead is process-wide)
                    recip[key] = 0.5 * (2 / b)
                val = work[i[0]] * recip[key]
        elif len(i) == 1:
            val = ca.SX.unary(op, work[i[0]])
        elif len(i) == 2:
            val = ca.SX.binary(op, work[i[0]], work[i[1]])
        else:
            raise ValueError(f"{f.name()}: operation {op} with {len(i)} operands is not rewritten")
        work[o[0]] = val
        version[o[0]] = k
    res = ca.cse([ca.SX(f.sparsity_out(j), ca.vertcat(*col) if col else ca.SX(0, 1)) for j, col in enumerate(outs)])
    return ca.Function(f.name(), ins, res, f.name_in(), f.name_out())


def _leg_kinds(hs, c):
    """The group of constraint kinds of each leg in configuration c of a system with
    ``mode_kinds`` (:meth:`MassiveSystem.ode_in_kinds <stridemap.core.massive.MassiveSystem.ode_in_kinds>`):
    leg i in group ``hs.kind_groups[(c // ng**i) % ng]``, ng the number of groups."""
    ng = len(hs.kind_groups)
    return [hs.kind_groups[(c // ng ** i) % ng] for i in range(hs.model.nlegs)]


def _field_jacobians(hs, c):
    """(∂f/∂z, ∂f/∂p) of configuration c's field at done = 0 where the system gives them in a
    cheaper form than the field's own derivative (:meth:`MassiveSystem.ode_jacobians_in_kinds
    <stridemap.core.massive.MassiveSystem.ode_jacobians_in_kinds>`: legs with mass, by the implicit
    function theorem), else None (differentiate the field)."""
    if not _gives_jacobians(hs):
        return None
    return hs.ode_jacobians_in_kinds(_leg_kinds(hs, c))


def _gives_jacobians(hs) -> bool:
    """Whether ``hs`` gives its stage Jacobians (:func:`_field_jacobians`): a massive-leg system
    of several legs or a sliding toe (not the one-legged formulation)."""
    return getattr(hs, "mode_kinds", None) is not None and hasattr(hs, "ode_jacobians_in_kinds") and not hs.single


def _frozen_columns(hs) -> list:
    """The columns of ∂f/∂z left out of the stage Jacobians (:attr:`MassiveSystem.piecewise_constant_states
    <stridemap.core.massive.MassiveSystem.piecewise_constant_states>`: their tangents are zero) where
    ``hs`` gives them, else none."""
    return sorted(hs.piecewise_constant_states) if _gives_jacobians(hs) else []


def _configuration_constants(hs, c):
    """The states known in configuration c of :func:`_contact_fields` (``{index: value}``)."""
    if getattr(hs, "mode_kinds", None) is not None:
        return hs.constant_in_kinds(_leg_kinds(hs, c))
    return hs.constant_in_contact([(c >> i) & 1 for i in range(hs.model.nlegs)])


def _contact_fields(hs):
    """The field of ``hs`` in each contact configuration c (leg i in stance iff bit i of c is set),
    or the one full field when it cannot be split (:meth:`HybridSystem.ode_in_contact`). A system
    whose legs have more constraint kinds than stance and not (``hs.mode_kinds``: the mode of each
    leg → its group of kinds, ``hs.kind_groups``; legs with mass: stance, locked, and free or
    sliding) has one configuration per combination of groups instead, c = Σ_i group_i · ng^i
    (:meth:`MassiveSystem.ode_in_kinds <stridemap.core.massive.MassiveSystem.ode_in_kinds>`): a
    locked flight step then computes the accelerations of its own constraints only, not those of
    every kind its modes select among."""
    nl = hs.model.nlegs
    if getattr(hs, "mode_kinds", None) is not None:
        return [hs.ode_in_kinds(_leg_kinds(hs, c)) for c in range(len(hs.kind_groups) ** nl)]
    fields = [hs.ode_in_contact([(c >> i) & 1 for i in range(nl)]) for c in range(2 ** nl)]
    return [hs.dae["ode"]] if any(f is None for f in fields) else fields


def _nonzeros(m):
    """The structural nonzeros of ``m`` (column-major) as a dense column (one entry at least)."""
    return m.nz[:] if m.nnz() else ca.SX.zeros(1, 1)


def _jacobian_products(jz, ju, moving, ntp, const) -> str:
    """C of the stage-Jacobian products on the moving rows, unrolled for the sparsity patterns.

    The tangents are direction-contiguous (entry (r, c) at r·ntp + c, see ``stride_driver.c``),
    so each product is a loop over the ntp directions, which the compiler vectorises.
    ``smap_jz_times(j, vm, s, k)``: k = (∂f/∂z · v)[moving] for the stage tangent v, which is vm
    on the moving rows and s (the tangent at the step start) on the others, with j the nonzeros
    of ∂f/∂z in CasADi's column-major order; entries that are constant in the expression (the 1 of
    ∂q/∂q̇, structural zeros) are folded into the code. ``smap_ju_add(q, c, j, k)``: direction
    c of k += (∂f/∂u_q)[moving]. ``const``: nonzero index → value of the constant nonzeros.
    """
    mi = {r: m for m, r in enumerate(moving)}

    def operand(col):   # the stage tangent of row col: moving rows in vm, the others those of s
        return f"vm[{mi[col] * ntp} + c]" if col in mi else f"s[{col * ntp} + c]"

    nzs = {}
    for col in range(jz.size2()):
        for i in range(jz.colind()[col], jz.colind()[col + 1]):
            if i in const:
                v = const[i]
                if v == 0.0:
                    continue
                term = operand(col) if v == 1.0 else f"{v!r} * {operand(col)}"
            else:
                term = f"j[{i}] * {operand(col)}"
            nzs.setdefault(jz.row()[i], []).append(term)
    lines = ["static inline void smap_jz_times(const casadi_real *restrict j, const casadi_real *restrict vm,",
             "                                 const casadi_real *restrict s, casadi_real *restrict k) {",
             "  (void)j; (void)vm; (void)s;"]
    for m, r in enumerate(moving):
        lines.append(f"  for (int c = 0; c < {ntp}; ++c) k[{m * ntp} + c] = {' + '.join(nzs.get(r, ['0']))};")
    lines += ["}",
              "static inline void smap_ju_add(int q, int c, const casadi_real *j, casadi_real *k) {",
              "  (void)j; (void)k; (void)c;", "  switch (q) {"]
    for col in range(ju.size2()):
        terms = [f"k[{mi[ju.row()[i]] * ntp} + c] += j[{i}];" for i in range(ju.colind()[col], ju.colind()[col + 1])]
        if terms:
            lines.append(f"  case {col}: {' '.join(terms)} break;")
    lines += ["  default: break;", "  }", "}"]
    return "\n".join(lines) + "\n"


def _stage_sums(ldk: int) -> str:
    """C of the Runge–Kutta combinations of the tangent stages, unrolled for the DOP853 tableau.

    ``smap_stage_sum(s, Kd, acc)``: acc = Σ_j a_sj Kd_j for stage s < 12, and Σ_i b_i Kd_i for
    s = 12, over the nonzero coefficients only, one expression per entry (kept in a register,
    vectorised over the ``ldk`` = N_MOV · NTP entries of a stage).
    """
    lines = ["static inline void smap_stage_sum(int s, const casadi_real *restrict Kd, casadi_real *restrict acc) {",
             "  switch (s) {"]
    rows = [{j: a for j, a in sorted(_A[s].items()) if a != 0.0} for s in range(12)]
    rows.append({j: b for j, b in enumerate(_B) if b != 0.0})
    for s, row in enumerate(rows):
        if not row:
            continue
        expr = " + ".join(f"{a!r} * Kd[{j * ldk} + q]" for j, a in row.items())
        lines.append(f"  case {s}: for (int q = 0; q < {ldk}; ++q) acc[q] = {expr}; break;")
    lines += ["  default: break;", "  }", "}"]
    return "\n".join(lines) + "\n"


def _c_array(values) -> str:
    return "{" + ", ".join(repr(float(v)) if isinstance(v, float) else str(int(v)) for v in values) + "}"


def _input_columns(dirs):
    """The columns ``dirs`` (indices in u) of a Jacobian ∂·/∂p with p = (u, pv): a slice where
    they are the first inputs in order (the passive maps' touchdown angles), else a selection."""
    dirs = list(dirs)
    if dirs == list(range(len(dirs))):
        return lambda m: m[:, :len(dirs)]
    return lambda m: m[:, dirs]


def _init_function(prefix, hs, dirs):
    """(x, u, pv) -> (z0, p, S0 = ∂z0/∂w): the hybrid state at the start apex.

    u holds all map inputs (``hs.n_inputs``: touchdown angles, ground heights, and a controller's
    inputs); the sensitivities are taken along w = (x, p[dirs]), p = (u, pv): inputs, and model
    parameters at indices from ``hs.n_inputs`` on."""
    model = hs.model
    nx = len(model.state_names)
    x, u, pv = ca.SX.sym("x", nx), ca.SX.sym("u", hs.n_inputs), ca.SX.sym("pv", model.n_param_vector)
    z0 = ca.vertcat(*hs.initial_state([x[i] for i in range(nx)], pv, u))
    dirs = list(dirs)
    up = ca.vertcat(u, pv)
    w_u = up[:len(dirs)] if dirs == list(range(len(dirs))) else ca.vertcat(*[up[i] for i in dirs])
    S0 = ca.densify(ca.jacobian(z0, ca.vertcat(x, w_u)))
    return ca.Function(f"{prefix}_init", [x, u, pv], [z0, ca.vertcat(u, pv), S0])


def _dense_sparsity(m, n):
    colind = [m * j for j in range(n + 1)]
    rows = [i for _ in range(n) for i in range(m)]
    return "{" + ", ".join(str(v) for v in [m, n, *colind, *rows]) + "}"


def compile_stride(names, hs, outputs, tol: float, t_max: float, n_dir: int | None = None, start=None,
                   inputs=None, light_events: bool = False, max_step: float | None = None):
    """Compile the DOP853 stride drivers of ``hs``; returns ``(stride, stride_jac, stats)``, and
    ``start`` compiled after them if given.

    ``names`` are the two Function names, ``outputs(zf, z0, pv) -> (Y, D, ∂Y/∂zf, ∂Y/∂z0)`` maps
    the final hybrid state to the stride outputs (see :mod:`stridemap.core.stride`). The
    Functions have the signature of the interpreted ones: ``stride(x, u, p) -> (Y, D)`` and
    ``stride_jac(x, u, p) -> (Y, D, dY/dx, dY/du)``; ``stats(x, u, p)`` runs ``stride_jac`` and
    returns its counters (see :data:`STATS`). ``u`` holds all ``hs.n_inputs`` map inputs;
    dY/du has the columns of the first ``n_dir`` of them (default: the touchdown angles), or with
    ``inputs`` (a sequence of indices in u, instead of ``n_dir``) of those inputs, in that order
    (a controlled robot: its touchdown angles, torques and sweep limits, not its ground heights);
    an index i >= ``hs.n_inputs`` is the model parameter pv[i − n_inputs] (e.g. a damping; the
    outputs must not depend on it but through the final state).
    ``start``: the start-apex check ``(x, u, p) -> c`` (SX or MX; see :mod:`stridemap.core.functions`),
    compiled into the same library without fused multiply-adds (``compiled.EXACT_PRAGMA``: its
    values those of CasADi's evaluation of it, bit for bit, so that a start apex on the boundary
    of the checks is refused or accepted as by the interpreted path); the drivers then evaluate
    it first and return :data:`START_REFUSED` without integrating unless every entry of c is > 0.
    ``light_events``: compile the per-event Functions (the transitions and their Jacobians of the
    event alone) at ``compiled.LIGHT_OPT`` and the whole transitions' Jacobians at
    ``compiled.LIGHTEST_OPT``, each in a translation unit of its own: for a hybrid system whose
    transitions are most of its code (the controlled robot: its drive settles at every touchdown,
    lift-off and sweep limit; a massive-leg template: its impacts), which run a few times per
    stride, against the steps' hundreds; and
    differentiate the transitions along the states whose tangents can be nonzero only
    (:func:`tangent_rows`: not along the leg modes and the drive's regime flags), which cuts the
    robot's whole-transition Jacobians by a quarter.
    ``max_step``: a cap on the step size [s] (None: none). The error control sees the states, not
    their tangents: where the nominal trajectory rests in a fast mode the tangents excite (a leg
    servo at its setpoint), steps sized for the states alone would not resolve the tangents.
    Raises ``RuntimeError`` without a C compiler.
    """
    model = hs.model
    if inputs is not None and n_dir is not None:
        raise ValueError("compile_stride takes n_dir or inputs, not both")
    dirs = list(range(hs.n_td if n_dir is None else n_dir)) if inputs is None else [int(i) for i in inputs]
    if not all(0 <= i < hs.np for i in dirs) or len(set(dirs)) != len(dirs):
        raise ValueError(f"inputs must be distinct indices in [0, {hs.np}), got {dirs}")
    if any(i >= hs.n_inputs for i in dirs):   # along a model parameter: Y may depend on it through z only
        pv = outputs.sx_in()[2]
        direct = ca.jacobian(outputs.call(outputs.sx_in()[:3])[0], pv)
        k = [i - hs.n_inputs for i in dirs if i >= hs.n_inputs]
        if any(not direct[:, j].is_zero() for j in k):
            raise ValueError(f"the stride outputs depend on model parameter(s) {k} directly: no tangent along them")
    key = f"{names[0]}_{tol!r}_{t_max!r}".encode()
    prefix = "smi_" + hashlib.sha256(key).hexdigest()[:10]
    init = _init_function(prefix, hs, dirs)
    subs, sp = _sub_functions(prefix, hs, outputs, init, dirs, prune=light_events)
    # the Jacobians of the whole transitions (≈ 40 KB of code each for Scout II, run only where
    # events coincide) last: a translation unit of their own at compiled.LIGHT_OPT (-O1),
    # compiled while the rest is: about half the build's time otherwise
    if start is not None:   # (before the light jump_jac)
        subs["start"] = _dense_outputs(start if start.is_a("SXFunction") else start.expand())
    if light_events:
        light = ("jump", "jump_jac_alone")
        for k in (*light, "jump_jac"):
            subs[k] = subs.pop(k)
    else:
        light = ()
        subs["jump_jac"] = subs.pop("jump_jac")
    fs = list(subs.values())
    for f in fs:  # the driver reads every output as a dense array
        assert all(f.nnz_out(i) == f.numel_out(i) for i in range(f.n_out())), f.name()
    nx, nl = len(model.state_names), len(dirs)
    ny, nd = outputs.size1_out(0), outputs.size1_out(1)
    defs = {
        "NZ": hs.nz, "NP": hs.np, "NW": nx + nl, "NE": hs.dae["zero"].size1(), "NDYN": 2 * model.nq,
        "NX": nx, "NL": nl, "NPV": model.n_param_vector, "NY": ny, "ND": nd,
        "IDX_CLOCK": hs.index["clock"], "IDX_DONE": hs.index["done"],
        "TOL": repr(float(tol)), "T_MAX": repr(float(t_max)), "MAX_STEPS": MAX_STEPS,
        "MAX_EVENTS": 4 * len(hs.events),
        "SZ_ARG": max(8, *(f.sz_arg() for f in fs)), "SZ_RES": max(8, *(f.sz_res() for f in fs)),
        "SZ_IW": max(1, *(f.sz_iw() for f in fs)), "SZ_W": max(1, *(f.sz_w() for f in fs)),
        "DRIVER_MAP": names[0], "DRIVER_JAC": names[1], "DRIVER_STATS": names[0] + "_stats",
        "SP_X": _dense_sparsity(nx, 1), "SP_U": _dense_sparsity(hs.n_inputs, 1),
        "SP_P": _dense_sparsity(model.n_param_vector, 1), "SP_Y": _dense_sparsity(ny, 1),
        "SP_D": _dense_sparsity(nd, 1), "SP_DYDX": _dense_sparsity(ny, nx), "SP_DYDU": _dense_sparsity(ny, nl),
    }
    jz, ju = sp["jz"], sp["ju"]
    moving = sorted(set(jz.row()) | set(ju.row()))   # the rows whose tangents the stages change
    rk_cols = [[j for j in sorted(_A[s]) if _A[s][j] != 0.0] for s in range(12)]
    b_cols = [j for j in range(12) if _B[j] != 0.0]
    defs.update({
        "RK_NNZ": _c_array([len(c) for c in rk_cols]),
        "RK_COL": "{" + ", ".join(_c_array((c + [0] * 12)[:12]) for c in rk_cols) + "}",
        "RK_VAL": "{" + ", ".join(_c_array(([_A[s][j] for j in c] + [0.0] * 12)[:12]) for s, c in enumerate(rk_cols)) + "}",
        "RK_NB": len(b_cols), "RK_BCOL": _c_array(b_cols), "RK_BVAL": _c_array([_B[j] for j in b_cols]),
    })
    defs.update({
        "NNZ_JZ": max(1, jz.nnz()), "NNZ_JU": max(1, ju.nnz()),
        # directions + ∂/∂h, padded to a multiple of 4 (one or two vector registers)
        "NTP": -(-(nx + nl + 1) // 4) * 4,
        "N_MOV": max(1, len(moving)), "MOV_ROWS": _c_array(moving or [0]),
        "N_STEP_ROWS": max(1, len(sp["step_rows"])), "STEP_ROWS": _c_array(sp["step_rows"] or [0]),
        "N_CONTACT": sp["n_contact"], "N_LEGS": model.nlegs,
        "MODE_IDX": _c_array([hs.index[f"mode{i}"] for i in range(model.nlegs)]),
    })
    if getattr(hs, "mode_kinds", None) is not None:   # configurations by the legs' kinds (_contact_fields)
        defs.update({"N_KINDS": len(hs.kind_groups), "MODE_KIND": _c_array(hs.mode_kinds),
                     "N_MODES": len(hs.mode_kinds)})
    if max_step is not None:
        defs["MAX_STEP_SIZE"] = repr(float(max_step))
    for k, f in subs.items():
        defs[f"F_{k.upper()}"] = f.name()
    if start is not None:
        defs["N_START"] = subs["start"].nnz_out(0)
    for key, tag in (("jump", ""), ("jump_alone", "_ALONE")):
        jt = sp[key]
        max_nnz = max(1, *(j.nnz() for j in jt))
        defs.update({
            "N_EVENTS": len(jt), f"JUMP{tag}_NNZ": max_nnz,
            f"JUMP{tag}_PTR": "{" + ", ".join(_c_array(j.colind()) for j in jt) + "}",
            f"JUMP{tag}_COL": "{" + ", ".join(_c_array((j.row() + [0] * max_nnz)[:max_nnz]) for j in jt) + "}",
        })
    header = "\n".join(f"#define {k} {v}" for k, v in defs.items()) + "\n" + _jacobian_products(jz, ju, moving, defs["NTP"], sp["jz_const"]) + _stage_sums(defs["N_MOV"] * defs["NTP"])
    driver = resources.files("stridemap.core").joinpath("stride_driver.c").read_text()
    exports = (names[0], names[1], names[0] + "_stats", *(() if start is None else (subs["start"].name(),)))
    # -fno-semantic-interposition: calls between the generated functions (casadi_sq, the
    # sub-functions) bind locally and may be inlined, instead of going through the PLT
    lib = _compiled.compile_functions(names[0] + "_dop853", fs, extra_source=header + "\n" + driver,
                                      flags=("-O3", "-march=native", "-fno-semantic-interposition"),
                                      exports=exports, exact=() if start is None else (subs["start"].name(),),
                                      **(dict(light=tuple(subs[k].name() for k in light),
                                              lightest=(subs["jump_jac"].name(),)) if light_events
                                         else dict(light=(subs["jump_jac"].name(),))))
    return tuple(lib[n] for n in exports)
