"""Write docs/massive.md and docs/figures/massive/: the hopper whose leg has mass.

Usage::

    python docs/make_massive.py                                    # docs/massive.md (about a minute)
    python docs/make_massive.py --out /tmp/m.md --figures /tmp/fig     # elsewhere (the test)

The template is ``examples/templates/massive_hopper.py``, written with the public API only
(``stridemap.derive.MassiveLeg``, ``MassiveTemplate``) and registered by the ``stridemap-examples``
package, so every number here comes through ``ReturnMap("massive_hopper")`` as a user gets it.
The independent scipy peer (``tests/oracles/peer_massive.py``) is compared where it is present.
Every number in the document is computed here; every output is written atomically.
"""
from __future__ import annotations

import argparse
import functools
import math
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

from stridemap import ReturnMap  # noqa: E402
from stridemap.core.compiled import compiler_available  # noqa: E402
from stridemap.core.massivemap import MAX_STEP  # noqa: E402
from stridemap.core.model import get_model  # noqa: E402
from stridemap.errors import StrideError  # noqa: E402
from stridemap.util.atomic import write_atomic as _write_atomic  # noqa: E402

write_atomic = functools.partial(_write_atomic, parents=True)

DEG = math.pi / 180
G_REF = 22 * DEG
#: the template's example: the leg at rest at its setpoint, 0.2 m above the monopod's 22° fixed point
X = np.array([1.3, 0.0, G_REF, 4.5, 0.0, 0.0])
#: a start whose leg swings and whose torso pitches
X_SWING = np.array([1.35, 0.03, 18 * DEG, 4.0, 0.2, -0.5])
#: the massive-leg parameters scaled to zero in the massless limit (the servo's frequency stays)
LEG = dict(mu=1.0, Iu=0.02, mf=0.5, If=0.01, kp=300.0, kd=15.0)
EPS = (1.0, 0.3, 1e-1, 3e-2, 1e-2, 3e-3, 1e-3, 1e-4)


def hopper(params=None, **kw) -> ReturnMap:
    """The hopper's map with parameter overrides (name → value)."""
    model = get_model("massive_hopper")
    return ReturnMap(model, model.params_type(**(params or {})), **kw)


def central(P, x, u, h=1e-6):
    nx, nu = len(x), len(u)
    J = np.zeros((nx, nx + nu))
    for j in range(nx + nu):
        e = np.zeros(nx + nu)
        e[j] = h
        J[:, j] = (P(x + e[:nx], u + e[nx:]) - P(x - e[:nx], u - e[nx:])) / (2 * h)
    return J[:, :nx], J[:, nx:]


def rel(a, b) -> float:
    return float(np.abs(a - b).max() / np.abs(b).max())


#: a hopping cycle: the stance torque tau_st = −12 N m feeds the impact losses, γ_ref = 18°
FP_PARAMS, FP_GAMMA = {"tau_st": -12.0}, 18 * DEG
FP_GUESS = np.array([1.29, -0.05, 0.38, 3.2, 0.14, -0.6])


#: the parameters of the sensitivity table: the leg's masses and inertias (through the mass matrix
#: and the impacts), its geometry, spring and servo, the body's mass
SENS_PARAMS = ("mu", "Iu", "mf", "If", "cf", "l0", "k", "kp", "kd", "m")


def parameter_differences(P, x, u, names, rel_step=1e-5):
    """∂x_{n+1}/∂θ by central differences of the map with θ moved (the same path as P)."""
    out = {}
    for n in names:
        v = float(getattr(P.params, n))
        h = rel_step * max(abs(v), 1e-3)
        f = [hopper({**P.params.as_dict(), n: v + sg * h}, compiled=P.compiled).evaluate(x, u, jacobian=False).next
             for sg in (1, -1)]
        out[n] = (f[0] - f[1]) / (2 * h)
    return out


def parameter_section(w, paths, Pf, xs, sf):
    """The exact parameter sensitivities, checked, and the fixed point's derivative along the leg mass."""
    w("## Parameter sensitivities\n")
    w("`P.parameter_sensitivities(x, u, names)` gives ∂P/∂θ of the next apex along template parameters θ, exact "
      "as A and B are: the tangents are carried along θ (the variational equation with ∂f/∂θ, the impacts' "
      "jump maps differentiated along θ, which reach the masses and inertias through the mass matrix, and "
      "the event-time terms). The compiled path builds a library of its own for the parameters asked for "
      "(once; the map's own is not rebuilt). At the leg-swinging start, against central differences of maps "
      "with θ moved by 1e-5 of its value, the largest error relative to max(1, the largest entry):\n")
    w("| θ | value | largest entry of ∂P/∂θ | " + " | ".join(f"{k.split()[0]} against differences" for k in paths)
      + (" | compiled against interpreted |" if len(paths) == 2 else " |"))
    w("|---|---|---|" + "---|" * len(paths) + ("---|" if len(paths) == 2 else ""))
    d = {k: p.parameter_sensitivities(X_SWING, [G_REF], SENS_PARAMS) for k, p in paths.items()}
    fd = {k: parameter_differences(p, X_SWING, [G_REF], SENS_PARAMS) for k, p in paths.items()}
    last = list(paths)[-1]
    for n in SENS_PARAMS:
        v = getattr(paths[last].params, n)
        cells = [f"{np.abs(d[k][n] - fd[k][n]).max() / max(1.0, np.abs(fd[k][n]).max()):.1e}" for k in paths]
        a, b = (d[k][n] for k in paths)
        both = f" | {np.abs(b - a).max() / np.abs(a).max():.1e} |" if len(paths) == 2 else " |"
        w(f"| {n} | {v:g} | {np.abs(d[last][n]).max():.4g} | " + " | ".join(cells) + both)
    w("")
    # the fixed point's derivative: x* = P(x*, θ) gives (I − A) ∂x*/∂θ = ∂P/∂θ
    dP = Pf.parameter_sensitivities(xs, [FP_GAMMA], ("mu",))["mu"]
    dx = np.linalg.solve(np.eye(len(xs)) - sf.A, dP)
    h = 1e-4
    mu = Pf.params.mu
    resolved = [fixed_point(hopper({**FP_PARAMS, "mu": mu + sg * h}), [FP_GAMMA], xs)[0] for sg in (1, -1)]
    dx_fd = (resolved[0] - resolved[1]) / (2 * h)
    w(f"The hopping cycle above moves with the lower leg's mass mu as (I − A) ∂x\\*/∂mu = ∂P/∂mu, one linear solve "
      f"with the exact A and ∂P/∂mu: ∂x\\*/∂mu = ({', '.join(f'{v:.6f}' for v in dx)}) per kg, against the fixed "
      f"points re-solved at mu ± {h:g} kg, largest difference {np.abs(dx - dx_fd).max():.1e}.\n")


def fixed_point(P, u, x, tol=1e-12):
    """Newton on P(x, u) − x = 0 with the exact A: (x*, stride, iterations)."""
    for it in range(1, 30):
        s = P.evaluate(x, u)
        r = s.next - x
        if np.abs(r).max() < tol:
            return x, s, it
        x = x - np.linalg.solve(s.A - np.eye(len(x)), r)
    raise RuntimeError("Newton did not converge")


def peer_module():
    sys.path.insert(0, str(ROOT / "tests" / "oracles"))
    try:
        import peer_massive
    except ImportError:
        return None
    return peer_massive


def massless_limit():
    mono = ReturnMap("monopod").evaluate([X[0], X[1], X[3], X[4]], [G_REF])
    rows = []
    for eps in EPS:
        P = hopper({k: v * eps for k, v in LEG.items()})
        s = P.evaluate(X, [G_REF], jacobian=False)
        rows.append((eps, (LEG["mu"] + LEG["mf"]) * eps, np.abs(s.next[[0, 1, 3, 4]] - mono.next).max(),
                     s.impact_loss, s.next))
    return mono, rows


def figure(path: Path, rows):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.0, 3.8))
    mass = [r[1] for r in rows]
    ax.loglog(mass, [r[2] for r in rows], "o-", label="max |torso apex − monopod's|")
    ax.loglog(mass, [r[3] / 100 for r in rows], "s--", label="impact losses / 100 J")
    ax.set_xlabel("leg mass m_u + m_f [kg] (inertias and servo gains scaled alike)")
    ax.set_ylabel("difference [SI]")
    ax.set_title("The massless limit: the massive hopper's next apex → the monopod's", fontsize=9)
    ax.grid(True, which="both", lw=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    import io
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, metadata={"Software": None})
    plt.close(fig)
    write_atomic(path, buf.getvalue())


def fmt(v, n=6) -> str:
    return f"{v:.{n}g}"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "massive.md")
    ap.add_argument("--figures", type=Path, default=ROOT / "docs" / "figures" / "massive")
    args = ap.parse_args(argv)
    t0 = time.time()
    paths = {"interpreted (CasADi erk)": hopper(compiled=False)}
    if compiler_available():
        paths["compiled (DOP853)"] = hopper(compiled=True)
    P = list(paths.values())[-1]
    m = P.model
    L = []
    w = L.append
    w("# A hopper whose leg has mass\n")
    w("The massless legs of the thesis (§2.2) have no dynamics of their own. This example gives the "
      "monopod's leg (docs/monopod.md) mass, as the Working Model replica of §2.7 has: an upper part that "
      "turns with the hip, a lower part that slides in it, the spring and damper between the two, a "
      "mechanical stop at l0, and a leg servo in flight. Touchdown and the stop are plastic impacts, "
      "derived from the mass matrix and the contact Jacobians in sympy, and the map's Jacobians A and B are "
      "exact through them. The template is `examples/templates/massive_hopper.py`; this page is written "
      "by `docs/make_massive.py` (`make massive`).\n")
    w("The template is registered like every other (`stridemap models` lists it, its kind read from the "
      "generated module), and `ReturnMap(\"massive_hopper\")` is its return map: the map's inputs u are the "
      "flight servo's setpoints, and each stride is a `Stride` whose `touchdown` is the leg angle at "
      "touchdown (a result) and whose `flows` hold the hip work, the damper loss and the kinetic energy lost "
      "at each impact. The solvers, `stridemap map`, `stridemap solve` and the sweeps take it as they take "
      "any model.\n")
    w("## The model\n")
    w("q = (x, y, θ, φ, l): the torso's centre of mass, its pitch, the hip angle relative to the torso and "
      "the leg length; γ = θ + φ is the absolute leg angle. In flight the hip servo τ = kp (γ_ref − γ) − kd γ̇ "
      "holds the absolute leg angle at the map's input γ_ref; in stance τ = tau_st. The modes are locked "
      "flight (the stop holds l = l0), stance (the toe pinned, the KKT system with the toe's Jacobian) and "
      "free flight (after a lift-off with l < l0). A stride runs apex → touchdown (impact at the toe, the "
      "stop released) → stop (impact on the prismatic joint, the toe released) → apex; a lift-off before "
      "the stop (the normal force λ_y falling through zero) is followed by the stop in free flight. The "
      "section state is (y, θ, φ, ẋ, θ̇, φ̇) at the apex, with l = l0 and ẏ = l̇ = 0.\n")
    w("| parameter | default | unit | |\n|---|---|---|---|")
    for p in m.metadata["params"]:
        w(f"| {p['name']} | {p['default']:g} | {p['unit']} | {p['description']} |")
    w("")
    w("## One stride\n")
    w(f"From x = ({', '.join(fmt(v, 4) for v in X)}) (y [m], θ, φ [rad], ẋ [m/s], θ̇, φ̇ [rad/s]: the leg at "
      f"rest at γ_ref = 22°, 0.2 m above the massless monopod's 22° fixed point), on each path:\n")
    strides = {k: p.evaluate(X, [G_REF]) for k, p in paths.items()}
    w("| | " + " | ".join(strides) + " |\n|---|" + "---|" * len(strides))
    rowsd = [("events", lambda s: ", ".join(f"{n} {t:.9f} s" for n, t in s.event_times.items())),
             ("next apex", lambda s: "(" + ", ".join(f"{v:.9f}" for v in s.next) + ")"),
             ("touchdown angle γ_td [deg]", lambda s: f"{s.touchdown[0] / DEG:.9f}"),
             ("kinetic energy lost at touchdown [J]", lambda s: f"{s.impact_loss_touchdown:.9f}"),
             ("kinetic energy lost at the stop [J]", lambda s: f"{s.impact_loss_stop:.9f}"),
             ("hip work W_hip [J]", lambda s: f"{s.hip_work:.9f}"),
             ("damper loss W_damp [J]", lambda s: f"{s.damper_loss:.9f}"),
             ("E_start, E_end [J]", lambda s: f"{s.energy_start:.6f}, {s.energy_end:.6f}"),
             ("balance residual / E_start", lambda s: f"{s.energy_residual / s.energy_start:.1e}")]
    for name, f in rowsd:
        w(f"| {name} | " + " | ".join(f(s) for s in strides.values()) + " |")
    w("")
    w("The balance is E_end − E_start = W_hip − W_damp − ΔE_touchdown − ΔE_stop; its residual is the "
      "integration error (tolerance 1e-12).\n")
    w("## Exact Jacobians through the impacts\n")
    w("Each impact is a jump map Δ(z) (the KKT solve of the plastic impact, a CasADi expression), so "
      "∂Δ/∂z is exact; the integrators add the event-time terms (the tangent carried to the event "
      "instant, jumped, and integrated on from the event, which with an autonomous field is the "
      "saltation matrix Ξ = ∂Δ/∂z + (f⁺ − ∂Δ/∂z f⁻) ∇hᵀ / (∇h · f⁻) applied in another order). Against "
      "central differences (h = 1e-6), the largest error relative to the largest entry:\n")
    w("| path | start | A | B |\n|---|---|---|---|")
    jac = {}
    for k, p in paths.items():
        for label, x in (("leg at rest", X), ("leg swinging", X_SWING)):
            s = p.evaluate(x, [G_REF])
            A, B = central(p, x, np.array([G_REF]))
            jac[(k, label)] = s
            w(f"| {k} | {label} | {rel(s.A, A):.1e} | {rel(s.B, B):.1e} |")
    w("")
    if len(paths) == 2:
        (ka, a), (kb, b) = [(k, jac[(k, "leg swinging")]) for k in paths]
        w(f"Compiled against interpreted (leg swinging): next apex {np.abs(a.next - b.next).max():.1e}, "
          f"A {rel(a.A, b.A):.1e}, B {rel(a.B, b.B):.1e} (relative to the largest entry).\n")
    w(f"Both integrators control the error of the states, not of their tangents. At the apex the servo "
      f"rests at its setpoint, so from the states alone the steps would grow over the servo's period "
      f"while the tangents, which excite the servo, need it resolved; the steps are capped at "
      f"{MAX_STEP['dop853'] * 1e3:g} ms (DOP853) and {MAX_STEP['erk'] * 1e3:g} ms (erk) "
      f"(`ReturnMap(\"massive_hopper\", max_step=)`).\n")
    w("`benchmarks/massive_compiled.py` times the compiled map + A, B against the massless monopod's in one "
      "run (`benchmarks/massive_compiled.json`): the hopper's servo and leg dynamics take about three times "
      "the monopod's steps, each about three times its work (the 5 × 5 mass matrix against a ballistic flight).\n")
    peer = peer_module()
    if peer is not None:
        w("## Against the independent scipy implementation\n")
        w("`tests/oracles/peer_massive.py` implements the same hopper from its own hand derivation with "
          "scipy's DOP853 and event functions; its Jacobians are central differences.\n")
        w("| start | next apex | event times | impact losses | W_hip | A | B |\n|---|---|---|---|---|---|---|")
        for label, x in (("leg at rest", X), ("leg swinging", X_SWING)):
            ref = peer.stride(x, G_REF)
            s = jac[(list(paths)[-1], label)]
            A_ref, B_ref = peer.jacobians(x, G_REF)
            dt = max(abs(s.event_times[n] - t) for n, t in ref["events"])
            dl = max(abs(s.flows[f"impact_loss_{n}"] - v) for n, v in ref["losses"].items())
            w(f"| {label} | {np.abs(s.next - ref['next']).max():.1e} | {dt:.1e} s | {dl:.1e} J | "
              f"{abs(s.hip_work - ref['W_hip']):.1e} J | {rel(s.A, A_ref):.1e} | {rel(s.B[:, 0], B_ref[:, 0]):.1e} |")
        w("")
    w("## A hopping cycle and its stability\n")
    Pf = hopper(FP_PARAMS)
    xs, sf, its = fixed_point(Pf, [FP_GAMMA], FP_GUESS)
    ev = np.linalg.eigvals(sf.A)
    ev = ev[np.argsort(-np.abs(ev))]
    w(f"With a stance torque tau_st = {FP_PARAMS['tau_st']:g} N m (its work in stance feeds the impact losses) and "
      f"γ_ref = {FP_GAMMA / DEG:g}°, Newton with the exact A converges in {its} iterations from "
      f"({', '.join(f'{v:g}' for v in FP_GUESS)}) to the fixed point\n")
    w(f"x\\* = ({', '.join(f'{v:.9f}' for v in xs)}),  |P(x\\*) − x\\*| {'<' if np.abs(sf.next - xs).max() < 1e-12 else '≥'} 1e-12,\n")
    w(f"with ΔE_touchdown = {sf.impact_loss_touchdown:.6f} J, ΔE_stop = {sf.impact_loss_stop:.6f} J, "
      f"W_hip = {sf.hip_work:.6f} J, a stride of {sf.stride_time:.6f} s and {sf.x_advance:.6f} m. "
      f"The eigenvalues of A:\n")
    w("| eigenvalue | modulus |\n|---|---|")
    for z in ev:
        zs = f"{z.real:.6f}" if abs(z.imag) < 1e-12 else f"{z.real:.6f} {'+' if z.imag > 0 else '−'} {abs(z.imag):.6f}i"
        w(f"| {zs} | {abs(z):.6f} |")
    rho = np.abs(ev).max()
    w("")
    w(f"The spectral radius is {rho:.6f}: the cycle is {'stable' if rho < 1 else 'unstable'} at a fixed servo "
      f"setpoint. One eigenvalue is zero to rounding ({'below' if abs(ev[-1]) < 1e-12 else 'at'} 1e-12): the touchdown impact maps the four "
      f"velocities of locked flight onto the three of stance (five, the stop released, less the toe's two), "
      f"so one direction of the apex state is forgotten and A has rank {np.linalg.matrix_rank(sf.A, 1e-10)}.\n")
    from stridemap.solvers.fixedpoint import fixed_touchdown
    gen = fixed_touchdown(Pf, [FP_GAMMA], FP_GUESS)
    w(f"The generic solver (`stridemap.solvers.fixedpoint.fixed_touchdown`: the setpoint fixed, the state "
      f"solved; `stridemap solve massive_hopper --guess {','.join(f'{v:g}' for v in FP_GUESS)} --touchdown-deg "
      f"{FP_GAMMA / DEG:g} --param tau_st={FP_PARAMS['tau_st']:g}`) finds the same fixed point "
      f"(max difference {np.abs(gen.state - xs).max():.1e}) in {gen.iterations} iterations; the touchdown angle "
      f"there is {gen.touchdown[0] / DEG:.6f}°, not quite the setpoint (the servo has not settled when the leg "
      f"lands). A fixed-point sweep runs over the setpoint and the stance torque (`stridemap sweep` with "
      f"`model = \"massive_hopper\"`, `task = \"fixed_touchdown\"`, axes `tau_st` and `gamma_ref_deg`). The "
      f"impacts take energy at every stride, so the fixed point is isolated: there is no family and nothing to "
      f"pin.\n")
    parameter_section(w, paths, Pf, xs, sf)
    w("## The massless limit\n")
    mono, rows = massless_limit()
    w("Scaling the leg's masses, inertias and servo gains (mu, Iu, mf, If, kp, kd) by ε keeps the servo's "
      "frequency; as ε → 0 the torso part (y, θ, ẋ, θ̇) of the next apex tends to the massless monopod's "
      f"(`examples/templates/monopod.py`, touchdown angle γ_ref) from the same apex. The monopod's next apex: "
      f"({', '.join(f'{v:.9f}' for v in mono.next)}).\n")
    w("| ε | leg mass [kg] | max difference of the torso apex | impact losses [J] |\n|---|---|---|---|")
    for eps, mass, diff, loss, _ in rows:
        w(f"| {eps:g} | {mass:g} | {diff:.3e} | {loss:.3e} |")
    w("")
    slope = np.polyfit(np.log([r[1] for r in rows[3:]]), np.log([r[2] for r in rows[3:]]), 1)[0]
    w(f"The difference falls linearly with the leg mass (log-log slope {slope:.3f} for ε ≤ {rows[3][0]:g}), as "
      f"do the impact losses.\n")
    figure(args.figures / "limit.png", rows)
    w("![the massless limit](figures/massive/limit.png)\n")
    w("## Where strides fail\n")
    try:
        P(np.array([1.1, 0.0, G_REF, 4.5, 0.07, -0.07]), [G_REF])
        fail = "reaches the apex"
    except StrideError as exc:
        fail = (f"faults at t = {exc.time:.4f} s after " + ", ".join(n for n, _ in exc.events) + ": "
                + str(exc).split("fails: ")[-1].split(" at t=")[0])
    w(f"* From the apex at 1.1 m (the massless monopod's fixed point, x = (1.1, 0, 22°, 4.5, 0.07, −0.07)) the "
      f"stride {fail}. The hip is at most l0 above the ground there, and the servo swings the locked leg "
      f"forward through the vertical soon after the stop: the toe strikes the ground before the apex. A "
      f"massless leg is placed at its touchdown angle without swinging.")
    try:
        hopper({"b": 20.0})(X, [G_REF])
        damp = "reaches the apex"
    except StrideError as exc:
        damp = (f"faults at t = {exc.time:.4f} s after " + ", ".join(n for n, _ in exc.events) + ": "
                + str(exc).split("fails: ")[-1].split(" at t=")[0])
    w(f"* With a damper of b = 20 N s/m the stride {damp}. The damper resists the extension, so the "
      f"normal force falls to zero before the lower leg reaches the stop; the lift-off releases the "
      f"toe's tangential force too (the hopper's `liftoff=\"release\"`), and the compressed spring drives the "
      f"free foot back into the ground. A template may ask for a sliding lift-off instead "
      f"(`liftoff=\"slide\"`, the Scout II replica of docs/replica.md).")
    w("* Several massive legs: the Scout II replica (docs/replica.md) bounds on two, with the double "
      "touchdown as one impact.\n")
    write_atomic(args.out, "\n".join(L))
    print(f"wrote {args.out} in {time.time() - t0:.0f} s")


if __name__ == "__main__":
    main()
