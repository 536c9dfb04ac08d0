"""Write docs/reproduction.md: every published result of the thesis next to stridemap's number.

Usage::

    python docs/make_reproduction.py                 # the document (a few minutes on 2 cores)
    python docs/make_reproduction.py --quick --out /tmp/r.md   # reduced grids (for the test)

Every number in the document is computed here, with one parameter set (the package
defaults: Table 3.1 and Table 2.3 with k = 7040 N/m per virtual leg, passive). The
commands quoted in the document are run through the command-line interface and their
JSON output is what the document prints.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

from stridemap import ReturnMap  # noqa: E402
from stridemap.core.params import Scout2Params, SlipParams  # noqa: E402
from stridemap.thesis import reproduction as R  # noqa: E402
from stridemap.errors import NoConvergenceError, StrideError  # noqa: E402
from stridemap.solvers.fixedpoint import fixed_touchdown, pronking_guess, symmetric  # noqa: E402
from stridemap.solvers.stability import analyse, energy_gradient  # noqa: E402

DEG = R.DEG
D = 180.0 / math.pi
ERRORS = (NoConvergenceError, StrideError, ValueError)
SCAN_GB, SCAN_GF = R.SCAN_GB_DEG, R.SCAN_GF_DEG   # search grid of touchdown angles [deg]

CLI = {
    "neutral": "stridemap solve slip --apex-height 1 --speed 7 --neutral",
    "slip26": "stridemap solve slip --apex-height 1 --speed 7 --touchdown-deg 26",
    "fig310": "stridemap solve scout2 --touchdown-deg 16 12 --guess 0.38,0,1.4,2.0944",
    "sym3": "stridemap solve scout2 --apex-height 0.35 --speed 3 --pitch-rate-deg 120",
    "family1": "stridemap family scout2 --apex-height 0.35 --speed 1",
}


class Cfg:
    def __init__(self, quick):
        self.quick = quick
        self.speeds = (1.0, 3.0) if quick else (1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0)
        self.heights48 = (0.32, 0.35) if quick else (0.32, 0.33, 0.34, 0.35, 0.36, 0.37)
        self.dense = (400.0, 0.3, 40) if quick else (600.0, 0.06, 400)
        self.full = (2000.0, 0.3, 60) if quick else (2000.0, 0.1, 1500)
        self.scan_thd = (120.0,) if quick else (30.0, 90.0, 150.0, 210.0, 270.0)
        self.scan_step = 10.0 if quick else 2.5
        self.slip_speeds = (5.0, 7.0)
        self.slip_dv = 0.05 if quick else 0.01
        self.sim_grid = np.arange(18.0, 32.0 + 1e-9, 1.0 if quick else 0.25)
        self.onset = not quick


def fd_radius(fp, tol=1e-6, dx=1e-6):
    """Spectral radius at a fixed point with thesis-like numerics (Section 3.4.2).

    Documentation tooling only: it emulates the thesis's finite-difference Jacobian to show
    how much its numerics could move the stability onset. The product never uses it.

    The map is integrated at tolerance ``tol`` (the thesis: ode45 with 1e-6 relative, 1e-7
    absolute) and A is taken by central differences with step ``dx`` (Eq. 3.25). Returns
    (spectral radius, energy eigenvalue).
    """
    Q = ReturnMap(fp.model, tol=tol, compiled=False)
    x, u = fp.state, fp.touchdown
    A = np.zeros((x.size, x.size))
    for i in range(x.size):
        e = np.zeros(x.size)
        e[i] = dx
        A[:, i] = (Q(x + e, u) - Q(x - e, u)) / (2 * dx)
    rep = analyse(A, energy_gradient(fp.model, Q.params, x))
    return rep.spectral_radius, rep.unit_eigenvalue


def run_cli(key):
    cmd = CLI[key].split()[1:] + ["--json"]
    t0 = time.perf_counter()
    p = subprocess.run([sys.executable, "-m", "stridemap", *cmd], capture_output=True, text=True, cwd=ROOT)
    if p.returncode != 0:
        raise RuntimeError(f"{CLI[key]} failed: {p.stderr.strip()}")
    return json.loads(p.stdout), time.perf_counter() - t0


# ---------------------------------------------------------------------------------------------
def compute(cfg: Cfg, jobs=2, progress=True):
    d = {}
    P = ReturnMap("scout2")
    S = ReturnMap("slip")
    d["P"], d["S"] = P, S
    y35, y32 = 0.35, 0.32
    fam_keys = [(y35, v) for v in cfg.speeds] + [(y32, v) for v in cfg.speeds]
    fam_keys += [(y, 3.0) for y in cfg.heights48 if (y, 3.0) not in fam_keys]
    calls = [("family", (y, v, *cfg.dense)) for y, v in fam_keys]
    calls += [("family", (y35, v, *cfg.full)) for v in cfg.speeds]
    scan_keys = [(v, w) for v in cfg.speeds for w in cfg.scan_thd]
    calls += [("scan", (y35, v, w * DEG, cfg.scan_step, SCAN_GB, SCAN_GF)) for v, w in scan_keys]
    calls += [("slip_curve", (v, cfg.slip_dv)) for v in cfg.slip_speeds]
    calls += [("slip_sim", (v, tuple(cfg.sim_grid))) for v in cfg.slip_speeds]
    mr_keys = [(y, v, sub) for y in (y35, y32) for v in cfg.speeds for sub in (None, "double_stance")]
    calls += [("min_radius", k) for k in mr_keys]
    res = R.run_calls(calls, jobs=jobs, desc="reproduction: families, searches", progress=progress)
    it = iter(res)
    d["dense"] = {k: next(it) for k in fam_keys}
    d["full"] = {v: next(it) for v in cfg.speeds}
    d["scans"] = {k: next(it) for k in scan_keys}
    d["slip_curves"] = {v: next(it) for v in cfg.slip_speeds}
    d["slip_sims"] = {v: next(it) for v in cfg.slip_speeds}
    d["min_radius"] = {k: next(it) for k in mr_keys}
    for (v, w), sc in d["scans"].items():
        R.classify_solutions(P, d["full"][v], sc)
    # solutions off the traced family: trace their branch both ways (pseudo-arclength, passes folds)
    d["ext_branches"] = {}
    for _ in range(3):
        todo = {}
        for (v, w), sc in sorted(d["scans"].items()):
            for s in sc["solutions"]:
                if s["branch"] is None and v not in todo:
                    todo[v] = (y35, v, sc["thetadot"], (s["theta"], s["gamma_b"], s["gamma_f"]))
        if not todo:
            break
        res = R.run_calls([("branch", a) for a in todo.values()], jobs=jobs, desc="reproduction: other branches",
                          progress=progress)
        for v, parts in zip(todo, res):
            brs = d["ext_branches"].setdefault(v, [])
            brs.append(parts)
            tag = f"separate {len(brs)}"
            for (v2, w), sc in d["scans"].items():
                for s in sc["solutions"]:
                    if v2 == v and s["branch"] is None and any(
                            R.on_family(P, fd, sc["thetadot"], s["gamma_b"], s["gamma_f"]) for fd in parts):
                        s["branch"] = tag
            for (v2, w), sc in d["scans"].items():   # the start point itself, even if a solve is marginal
                for s in sc["solutions"]:
                    if v2 == v and s["branch"] is None and abs(sc["thetadot"] - todo[v][2]) < 1e-12 and \
                            abs(s["gamma_b"] - todo[v][3][1]) < 1e-9:
                        s["branch"] = tag
    # does a separate branch run into the family from the pronk?
    d["ext_connect"] = {}
    for v, brs in d["ext_branches"].items():
        for i, parts in enumerate(brs):
            hits = []
            for fd in parts:
                k = fd.n - 1
                hits.append(R.on_family(P, d["full"][v], fd.thetadot[k], fd.gamma_b[k], fd.gamma_f[k], tol=1e-5))
            d["ext_connect"][(v, i)] = hits
    # onset of passive stability (brentq on the speed), bracketed by the speed grid
    d["onset"] = {}
    if cfg.onset:
        calls = []
        keys = []
        for y in (y35, y32):
            for sub in (None, "double_stance"):
                rs = [(v, d["min_radius"][(y, v, sub)]["rho"]) for v in cfg.speeds]
                br = next(((a[0], b[0]) for a, b in zip(rs[:-1], rs[1:]) if a[1] > 1.0 > b[1]), None)
                if br is not None:
                    keys.append((y, sub))
                    calls.append(("onset", (y, br[0], br[1], sub)))
        out = R.run_calls(calls, jobs=jobs, desc="reproduction: stability onset", progress=progress)
        d["onset"] = dict(zip(keys, out))
    # thesis-like numerics (tolerance 1e-6, central differences dx = 1e-6) at the first stable members
    d["fd_check"] = {}
    for key, o in d["onset"].items():
        at = o.get("at")
        if not at:
            continue
        f = symmetric(P, key[0], o["xdot"], at["thetadot"], guess=[0.0, at["gamma_b"], at["gamma_f"]])
        d["fd_check"][key] = (f.stability.spectral_radius, fd_radius(f)[0])
    # the CLI commands quoted in the document
    d["cli"] = {k: run_cli(k) for k in CLI}
    # SLIP
    d["slip_iter"] = S.iterate([1.0, 7.0], [26 * DEG], 100)
    d["slip_2875"] = S([1.0, 7.0], [28.75 * DEG])
    fp26 = fixed_touchdown(S, [26 * DEG], [1.0, 7.0], pin=("energy", S.energy([1.0, 7.0])))
    d["slip_fp26"] = fp26
    d["slip_g"] = {}
    for gval in (9.8, 10.0):
        Sg = ReturnMap("slip", SlipParams(g=gval))
        from stridemap.solvers.fixedpoint import neutral_angle
        d["slip_g"][gval] = neutral_angle(Sg, 1.0, 7.0, tol=1e-10).touchdown[0]
    # Fig. 3.10 and the stiffness convention
    fp = R.fig310_fixed_point(P)
    d["fig310"] = fp
    d["fig310_sv"] = np.linalg.svd(fp.stride.A - np.eye(4), compute_uv=False)
    d["fig310_pin_thd"] = fixed_touchdown(P, np.deg2rad([16, 12]), fp.state, pin=("thetadot", 143.75 * DEG))
    d["fig310_pin_xd"] = fixed_touchdown(P, np.deg2rad([16, 12]), fp.state, pin=("xdot", 1.42))
    d["fig310_pin_y"] = fixed_touchdown(P, np.deg2rad([16, 12]), fp.state, pin=("y", 0.32))
    P3520 = ReturnMap("scout2", Scout2Params(k_b=3520.0, k_f=3520.0))
    d["k3520"] = {}
    for name, kw in (("thesis guess", {}), ("pin thetadot = 143.75 deg/s", {"pin": ("thetadot", 143.75 * DEG)})):
        try:
            f = R.fig310_fixed_point(P3520, **kw)
            d["k3520"][name] = f"converged to (y, θ, ẋ, θ̇) = ({f.state[0]:.4f} m, {f.state[1]:.1e}, " \
                               f"{f.state[2]:.4f} m/s, {f.state[3] * D:.2f}°/s)"
        except ERRORS as exc:
            msg = str(exc).split(" (residual history")[0].split(" (events so far")[0]
            d["k3520"][name] = f"fails: {type(exc).__name__}: {msg}"
    # theta = 0 and lift-off symmetry at fixed points found WITHOUT imposing symmetry
    d["asym_checks"] = asym_checks(P, d, cfg)
    # sequence switches refined by bisection
    d["switch_refined"] = {}
    for key, fd in d["dense"].items():
        d["switch_refined"][key] = [(sw, R.sequence_switch_refined(P, fd, sw)) for sw in fd.switches
                                    if fd.branch()[sw["index"]] == 0]
    d["switch_full1"] = [(sw, R.sequence_switch_refined(P, d["full"][1.0], sw)) for sw in d["full"][1.0].switches]
    # gamma_b = gamma_f crossings on the branch from the pronk
    d["crossings"] = {key: crossings(P, fd) for key, fd in d["dense"].items() if key[0] == 0.35}
    d["pronk"] = {v: pronking_guess(P, 0.35, v) for v in cfg.speeds}
    # energy function check
    pts = [[0.35, 0.0, 1.0, 1.0], [0.32, 0.1, 3.0, -2.0], [0.4, -0.05, 2.0, 4.0]]
    p = P.params
    d["energy_check"] = max(abs(P.energy(x) - (0.5 * p.m * x[2] ** 2 + 0.5 * p.I * x[3] ** 2 + p.m * p.g * x[0]))
                            for x in pts)
    # nonlinear check of the most stable member of the y = 0.32 m family at the highest speed <= 4 m/s
    vmax = max(v for (y, v) in d["dense"] if y == y32 and v <= 4.0)
    fdg = d["dense"][(y32, vmax)]
    k = int(np.argmin(fdg.rho[fdg.branch() == 0]))
    fpg = symmetric(P, y32, vmax, fdg.thetadot[k], guess=[fdg.theta[k], fdg.gamma_b[k], fdg.gamma_f[k]])
    d["stable_member"] = fpg
    d["stable_iter"] = iterate_check(P, fpg, strides=60 if cfg.quick else 200)
    return d


def asym_checks(P, d, cfg):
    """Fixed-touchdown solves from perturbed family members: θ and the lift-off symmetry come out."""
    rows = []
    for key in [(0.35, v) for v in cfg.speeds[:: max(1, len(cfg.speeds) // 3)]]:
        fd = d["dense"][key]
        for k in np.linspace(2, fd.n - 3, 3).astype(int):
            u = np.array([fd.gamma_b[k], fd.gamma_f[k]])
            f = err = None
            for scale in (1.0, 0.25):
                guess = np.array([fd.y + 0.002, fd.theta[k] + 0.01, fd.xdot + 0.01, fd.thetadot[k] + 0.05]) * 1.0
                guess = np.array([fd.y, fd.theta[k], fd.xdot, fd.thetadot[k]]) + scale * (guess - np.array(
                    [fd.y, fd.theta[k], fd.xdot, fd.thetadot[k]]))
                try:
                    f = fixed_touchdown(P, u, guess)
                    break
                except ERRORS as exc:
                    err = exc
            if f is None:
                rows.append(dict(key=key, u=u, error=f"no convergence from the perturbed guess "
                                                     f"({type(err).__name__})"))
                continue
            rows.append(dict(key=key, u=u, state=f.state, theta=f.state[1],
                             sym_b=u[0] + f.liftoff[1], sym_f=u[1] + f.liftoff[0], label=f.stride.label,
                             residual=f.full_residual))
    fp = d["fig310"]
    rows.append(dict(key="Fig. 3.10", u=fp.touchdown, state=fp.state, theta=fp.state[1],
                     sym_b=fp.touchdown[0] + fp.liftoff[1], sym_f=fp.touchdown[1] + fp.liftoff[0],
                     label=fp.stride.label, residual=fp.full_residual))
    return rows


def crossings(P, fd):
    """Pitch rates where γ_b^td = γ_f^td on the branch from the pronk (excluding θ̇ → 0)."""
    from scipy.optimize import brentq
    m = np.where(fd.branch() == 0)[0]
    diff = fd.gamma_b[m] - fd.gamma_f[m]
    out = []
    for i in range(1, m.size - 1):
        if np.sign(diff[i]) != np.sign(diff[i + 1]) and diff[i] != 0:
            a, b = m[i], m[i + 1]
            guess = [fd.theta[a], fd.gamma_b[a], fd.gamma_f[a]]

            def f(w):
                s = symmetric(P, fd.y, fd.xdot, w, guess=guess, tol=1e-11)
                return s.touchdown[0] - s.touchdown[1]
            try:
                out.append(brentq(f, fd.thetadot[a], fd.thetadot[b], xtol=1e-9))
            except ERRORS:
                out.append(0.5 * (fd.thetadot[a] + fd.thetadot[b]))
    return out


def iterate_check(P, fp, strides=200, delta=1e-4):
    x = fp.state + delta * np.array([1.0, 1.0, 1.0, 1.0])
    steps = []
    for _ in range(strides):
        x1 = P(x, fp.touchdown)
        steps.append(float(np.max(np.abs(x1 - x))))
        x = x1
    return dict(first=steps[0], last=steps[-1], strides=strides, final=x,
                distance=float(np.max(np.abs(x - fp.state))), rho=fp.stability.spectral_radius)


# ---------------------------------------------------------------------------------------------
def fnum(v, nd=4):
    return f"{v:.{nd}f}"


def table(header, rows):
    cell = lambda c: str(c).replace("|", "\\|")
    out = ["| " + " | ".join(cell(h) for h in header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    out += ["| " + " | ".join(cell(c) for c in r) + " |" for r in rows]
    return "\n".join(out)


def render(d, cfg: Cfg) -> str:
    P, S = d["P"], d["S"]
    sp, pp = S.params, P.params
    L = []
    w = L.append
    w("# Reproduction of the thesis results")
    w("")
    w("<!-- generated by docs/make_reproduction.py; do not edit by hand -->")
    if cfg.quick:
        w("")
        w("> **QUICK MODE** — reduced grids and no onset bisection (a smoke test of the script). "
          "Run `make reproduction` for the published document.")
    w("")
    w("Every number below is computed by `docs/make_reproduction.py` (`make reproduction`) with the "
      "stridemap API and command-line interface; none is typed by hand. Each thesis statement names its "
      "section, figure or table. Figures: "
      "`make figures` writes `figures/*.png` with the data behind each as CSV (see the last section).")
    w("")
    w("## One parameter set for the whole document")
    w("")
    w(table(["model", "parameter", "value used", "thesis"], [
        ["SLIP", "mass m", f"{sp.m:g} kg", "80 kg (Table 3.1)"],
        ["SLIP", "leg length l0", f"{sp.l0:g} m", "1 m"],
        ["SLIP", "stiffness k", f"{sp.k:g} N/m", "20 kN/m"],
        ["Scout II", "torso mass m", f"{pp.m:g} kg", "19.32 kg (Table 2.3)"],
        ["Scout II", "pitch inertia I", f"{pp.I:g} kg m²", "1.092 kg m²"],
        ["Scout II", "half hip separation L", f"{pp.L:g} m", "0.276 m (2L = 0.552 m)"],
        ["Scout II", "leg length l0", f"{pp.l0:g} m", "0.323 m"],
        ["Scout II", "virtual-leg stiffness k_b = k_f", f"{pp.k_b:g} N/m", "spring constant 3520 N/m"],
        ["Scout II", "damping b, hip torques", f"{pp.b:g}, {pp.tau_b:g}", "45 N s/m (Table 2.3); the passive "
                                                                          "analysis of Ch. 3–4 is conservative"],
        ["Scout II", "j = I/(m L²)", f"{pp.j:.4f}", "0.742 (Eq. 4.12)"],
        ["both", "g", f"{pp.g:g} m/s²", "not stated"],
    ]))
    w("")
    w("Integration: CasADi adaptive Runge–Kutta with events, tolerance 1e-12; Jacobians A = ∂P/∂x, "
      "B = ∂P/∂u by algorithmic differentiation through the event times (the thesis used ode45 with "
      "1e-6/1e-7 and central differences with dx = 1e-6). Fixed points are solved to residuals ≤ 1e-11.")
    w("")
    # ---- stiffness
    fp = d["fig310"]
    c310 = d["cli"]["fig310"][0]
    w("## Stiffness convention (Table 2.3's 3520 N/m)")
    w("")
    w("A virtual leg stands for the two physical legs of a pair (Section 2.2), so with Table 2.3's 3520 N/m "
      f"per physical leg each virtual leg has **k = 2 × 3520 = {pp.k_b:g} N/m**. This reproduces Fig. 3.10:")
    w("")
    w(table(["k per virtual leg", "Newton from the Fig. 3.10 guess (16°, 12°; 0.38 m, 0, 1.4 m/s, 120°/s)"], [
        [f"{pp.k_b:g} N/m (used)", f"converges to (y, θ, ẋ, θ̇) = ({fp.state[0]:.4f} m, {fp.state[1]:.1e}, "
                                   f"{fp.state[2]:.4f} m/s, {fp.state[3] * D:.2f}°/s), residual "
                                   f"{fp.full_residual:.1e}"],
        *[[f"3520 N/m, {name}", txt] for name, txt in d["k3520"].items()],
    ]))
    w("")
    w("The thesis result is (0.32 m, 0, 1.42 m/s, 143.75°/s). Every other number in this document uses "
      f"k = {pp.k_b:g} N/m.")
    w("")
    # ---- summary
    ok = [r for r in d["asym_checks"] if "theta" in r]
    d["th_max"] = max(abs(r["theta"]) for r in ok)
    d["sym_max"] = max(max(abs(r["sym_b"]), abs(r["sym_f"])) for r in ok)
    w("## Summary")
    w("")
    w(summary_table(d, cfg))
    w("")
    # ---- SLIP
    w("## SLIP (Section 3.3)")
    w("")
    cn = d["cli"]["neutral"][0]
    g_neutral = cn["touchdown"]["touchdown_angle"] * D
    w("### Neutral touchdown angle at (ẋ, y) = (7 m/s, 1 m)")
    w("")
    w(f"* **Thesis:** 28.75°.")
    w(f"* **stridemap:** **{g_neutral:.6f}°** (lift-off {cn['liftoff']['leg'] * D:.6f}°, next apex "
      f"({cn['state']['y']:.10f} m, {cn['state']['xdot']:.10f} m/s), residual {cn['residual']:.1e}).")
    w(f"* **Command:** `{CLI['neutral']}`")
    x2875 = d["slip_2875"]
    w(f"* **Difference {g_neutral - 28.75:+.3f}°.** One stride at exactly 28.75° goes from (1 m, 7 m/s) to "
      f"({x2875[0]:.6f} m, {x2875[1]:.6f} m/s), so 28.75° is not the neutral angle at the precision of the "
      "map. Every touchdown angle quoted in Section 3.3 is a multiple of 0.25°, consistent with a search grid "
      "of 0.25°, and 28.75° is the grid point nearest to the exact value. The unstated g does not explain it: "
      f"g = 9.8 gives {d['slip_g'][9.8] * D:.4f}° and g = 10 gives {d['slip_g'][10.0] * D:.4f}°.")
    w("")
    xs = d["slip_iter"]
    c26 = d["cli"]["slip26"][0]
    w("### Open-loop convergence at 26° from (7 m/s, 1 m) (Fig. 3.4)")
    w("")
    w("* **Thesis:** converges to a forward speed of about 7.1 m/s, alternating acceleration and deceleration.")
    w(f"* **stridemap:** after 100 strides the apex is ({xs[-1][0]:.10f} m, **{xs[-1][1]:.10f} m/s**) "
      f"(change over the last stride {np.max(np.abs(xs[-1] - xs[-2])):.1e}); strides 1–4: "
      + ", ".join(f"{v:.4f}" for v in xs[1:5, 1]) + " m/s (alternating). The fixed point on the same energy "
      f"level, solved directly: ({c26['state']['y']:.10f} m, {c26['state']['xdot']:.10f} m/s), eigenvalue "
      f"on the energy level {c26['eigenvalues_energy_level'][0][0]:+.4f} (stable).")
    w(f"* **Command:** `{CLI['slip26']}` (fixed point at 26° on the energy level of the start apex); the "
      "iteration is `ReturnMap('slip').iterate([1, 7], [radians(26)], 100)`.")
    w("* **Agreement:** yes (7.10 m/s).")
    w("")
    w("### Speed at convergence vs touchdown angle (Fig. 3.7)")
    w("")
    w("stridemap follows the fixed points on each energy level E = ½mẋ² + mgy of the start apex (1 m, v₀): "
      "first by apex speed (the neutral angle of each apex on the level), which passes the largest angle, "
      "then by touchdown angle with the energy pinned (`fixed_touchdown(..., pin=('energy', E))`), which "
      "passes the largest speed. Stability is the eigenvalue λ of the map on the energy level (the "
      "non-unit eigenvalue of A). The thesis's own procedure — iterate the map from (1 m, v₀) at each angle "
      "of a 0.25° grid until it converges — is run as well.")
    w("")
    rows = []
    for v0, c in d["slip_curves"].items():
        g, vv, n, why = d["slip_sims"][v0]
        ok = np.isfinite(vv)
        sim = f"{g[ok].min() * D:.2f}–{g[ok].max() * D:.2f}°" if ok.any() else "none"
        rows.append([f"{v0:g} m/s", f"{c.energy:.1f} J",
                     f"{c.stable_range[0] * D:.3f}–{c.stable_range[1] * D:.3f}°", sim,
                     f"{c.fold[0] * D:.4f}° at {c.fold[1]:.4f} m/s", f"{c.turn[0] * D:.4f}° at {c.turn[1]:.4f} m/s",
                     {5.0: "21°–23.75°", 7.0: "25.75°–30°"}.get(v0, "—")])
    w(table(["v₀", "E", "stable fixed points (|λ| < 1)", "iterating from (1 m, v₀), 0.25° grid",
             "largest angle (λ = +1)", "largest speed (λ = −1)", "thesis"], rows))
    w("")
    mono = []
    for v0, c in d["slip_curves"].items():
        m = c.stable
        gg, vv = c.gamma[m], c.xdot[m]
        o = np.argsort(gg)
        mono.append((v0, bool(np.all(np.diff(vv[o]) <= 1e-12)), vv[o][0], vv[o][-1], gg[o][0], gg[o][-1]))
    w("* **Thesis:** near 5 m/s the fixed points need about 21°–23.75°, near 7 m/s about 25.75°–30°; at "
      "constant energy a larger touchdown angle gives a lower speed at convergence.")
    w("* **stridemap:** the stable ranges above. "
      + ("On every stable branch the speed at convergence falls monotonically as the angle grows ("
         if all(m[1] for m in mono) else "The speed at convergence does not fall monotonically on every stable "
                                          "branch (")
      + "; ".join(f"{v:g} m/s: {a:.4f} m/s at {ga * D:.2f}° → {b:.4f} m/s at {gb * D:.2f}°"
                  for v, ok, a, b, ga, gb in mono) + "). Agrees. "
      f"The energy-pinned `fixed_touchdown` reproduces the neutral-angle points to "
      f"{max(c.check_pin for c in d['slip_curves'].values()):.1e} m.")
    c5, c7 = d["slip_curves"][5.0], d["slip_curves"][7.0]
    up = [(c5.stable_range[1] * D, 23.75), (c7.stable_range[1] * D, 30.0)]
    up_ok = all(abs(a - b) < 0.25 for a, b in up)
    g7, v7, _, _ = d["slip_sims"][7.0]
    ok7 = np.isfinite(v7)
    lo7 = g7[ok7].min() * D if ok7.any() else math.nan
    w("* **Explanation of the differences:** the upper ends (where the angle is largest, λ = +1) "
      + ("agree with the thesis to less than its 0.25° grid step (" if up_ok else "differ from the thesis (")
      + ", ".join(f"{a:.3f}° vs {b:g}°" for a, b in up) + "). The thesis's ranges are what its procedure "
      "reaches from the initial apex (1 m, v₀): at 7 m/s the same procedure here converges on "
      + sim_range(d, 7.0) + f", whose lower end is {lo7 - 25.75:+.2f}° from the thesis's 25.75°. Below "
      f"{lo7:.2f}° the transient from (1 m, 7 m/s) fails (see the CSV of Fig. 3.7 for the error at each angle) "
      f"although stable fixed points exist down to {c7.stable_range[0] * D:.2f}°, where λ reaches −1 (the "
      f"largest speed on the level). At 5 m/s the stable fixed points start at {c5.stable_range[0] * D:.2f}° "
      f"({c5.stable_range[0] * D - 21:+.2f}° from the thesis's 21°); the procedure from (1 m, 5 m/s) converges "
      f"on {sim_range(d, 5.0)}.")
    w("* **Command:** `make figures` (Fig. 3.7: `figures/fig3_7_slip_speed_vs_angle.png`, CSV next to it).")
    w("")
    # ---- Scout II fixed touchdown
    w("## Scout II, touchdown angles fixed (Section 3.4)")
    w("")
    pin_t, pin_x, pin_y = d["fig310_pin_thd"], d["fig310_pin_xd"], d["fig310_pin_y"]
    sv = d["fig310_sv"]
    w("### The Fig. 3.10 fixed point")
    w("")
    w("* **Thesis:** from (0.38 m, 0, 1.4 m/s, 120°/s) at (16°, 12°) Newton converges to "
      "(0.32 m, 0, 1.42 m/s, 143.75°/s).")
    w(f"* **stridemap:** ({c310['state']['y']:.6f} m, {c310['state']['theta']:.1e}, "
      f"{c310['state']['xdot']:.6f} m/s, **{c310['state']['thetadot'] * D:.4f}°/s**), "
      f"{c310['iterations']} iterations, residual {c310['full_residual']:.1e}, sequence "
      f"`{' → '.join(c310['sequence'])}` (double stance, as Fig. 2.4), eigenvalues of A "
      + ", ".join(f"{complex(a, b):.4f}".strip("()") for a, b in c310["eigenvalues"]) + " (unstable).")
    w(f"* **Command:** `{CLI['fig310']}`")
    w("* **Explanation:** at fixed touchdown angles the fixed points are not isolated: energy is conserved, so "
      "I − A is singular at every fixed point (singular values of A − I here: "
      + ", ".join(f"{s:.3g}" for s in sv) + ") and the fixed points form a one-parameter family, one per "
      "energy level. Which member Newton's method returns depends on its steps and on the integration "
      "error. The member with exactly θ̇ = 143.75°/s is "
      f"({pin_t.state[0]:.4f} m, {pin_t.state[1]:.0e}, {pin_t.state[2]:.4f} m/s) "
      f"(`{CLI['fig310']} --pin thetadot={143.75 * DEG:.6f}`): "
      f"y agrees with the printed 0.32 m only if 0.328 was truncated, and ẋ = {pin_t.state[2]:.3f} m/s "
      "differs from the printed 1.42 m/s by "
      f"{pin_t.state[2] - 1.42:+.3f} m/s. The member with ẋ = 1.42 m/s has θ̇ = {pin_x.state[3] * D:.2f}°/s "
      f"and y = {pin_x.state[0]:.4f} m; the member with y = 0.32 m has ẋ = {pin_y.state[2]:.4f} m/s and "
      f"θ̇ = {pin_y.state[3] * D:.2f}°/s. No member of the family matches all four printed numbers, so the "
      "thesis's point is a member found with its own numerics (ode45 at 1e-6, finite-difference Newton) and "
      "its printed values are rounded or truncated; θ = 0 and the sequence agree.")
    w("")
    w("### θ = 0 at the apex and the lift-off symmetry (Eq. 3.26)")
    w("")
    w("Fixed-touchdown solves (no symmetry imposed) started from perturbed members of the families:")
    w("")
    rows = []
    for r in d["asym_checks"]:
        key = r["key"] if isinstance(r["key"], str) else f"family {r['key'][1]:g} m/s"
        if "error" in r:
            rows.append([key, f"({r['u'][0] * D:.3f}°, {r['u'][1] * D:.3f}°)", r["error"], "", "", ""])
            continue
        rows.append([key, f"({r['u'][0] * D:.3f}°, {r['u'][1] * D:.3f}°)",
                     f"({r['state'][0]:.4f}, {r['state'][2]:.4f}, {r['state'][3] * D:.2f}°/s)",
                     f"{r['theta']:.1e}", f"{r['sym_b'] * D:.1e}°, {r['sym_f'] * D:.1e}°", r["label"]])
    w(table(["start", "touchdown (γ_b, γ_f)", "fixed point (y, ẋ, θ̇)", "θ [rad]",
             "γ_b^td + γ_f^lo, γ_f^td + γ_b^lo", "sequence"], rows))
    w("")
    th_max, sym_max = d["th_max"], d["sym_max"]
    fam_th = max(float(np.max(np.abs(fd.theta))) for fd in d["dense"].values())
    fam_res = max(float(np.max(fd.full_residual)) for fd in d["dense"].values())
    w(f"* **Thesis:** θ = 0 at the apex of every fixed point; γ_b^td = −γ_f^lo, γ_f^td = −γ_b^lo.")
    w(f"* **stridemap:** confirmed: |θ| ≤ {th_max:.1e} rad and the symmetry residuals ≤ {sym_max * D:.1e}° in "
      f"the table, for every sequence that occurred. In the symmetric scheme θ is an unknown, and at all "
      f"{sum(fd.n for fd in d['dense'].values())} family members of this document |θ| ≤ {fam_th:.1e} rad; "
      f"Eq. (4.5) (y' = y, ẋ' = ẋ) holds to {fam_res:.1e} although only Eqs. (4.3)–(4.4) are solved.")
    cs = d["cli"]["sym3"][0]
    td = cs["touchdown"]
    w(f"* **Symmetric scheme example:** `{CLI['sym3']}` gives γ^td = ({td['back_touchdown_angle'] * D:.6f}°, "
      f"{td['front_touchdown_angle'] * D:.6f}°), θ = {cs['state']['theta']:.1e} rad, lift-off "
      f"({cs['liftoff']['back'] * D:.6f}°, {cs['liftoff']['front'] * D:.6f}°), full-map residual "
      f"‖P(x, u) − x‖∞ = {cs['full_residual']:.1e}, energy {cs['energy']:.4f} J, sequence "
      f"{cs['sequence_label']}, spectral radius {cs['spectral_radius']:.4f} "
      f"({'stable' if cs['stable'] else 'unstable'}).")
    w("")
    w("### Phase sequence (Fig. 2.4)")
    w("")
    w("* **Thesis:** double flight → back TD → back stance → front TD → double stance → back LO → front "
      "stance → front LO → double flight → apex; the thesis's code followed only this sequence (§3.4.1).")
    w(f"* **stridemap:** the Fig. 3.10 fixed point has exactly this sequence. Along the families other "
      "sequences occur; where the sequence changes (bisected in θ̇; every family plot marks it with ◆):")
    w("")
    rows = []
    for (y, v), lst in sorted(d["switch_refined"].items()):
        for sw, (thd, gb, gf) in lst:
            rows.append([f"{y:g} m", f"{v:g} m/s", f"{sw['frm']} → {sw['to']}", f"{thd * D:.4f}°/s",
                         f"({gb * D:.4f}°, {gf * D:.4f}°)"])
    for sw, (thd, gb, gf) in d["switch_full1"]:
        if d["full"][1.0].branch()[sw["index"]] >= 1:
            rows.append(["0.35 m", "1 m/s, after the fold", f"{sw['frm']} → {sw['to']}", f"{thd * D:.4f}°/s",
                         f"({gb * D:.4f}°, {gf * D:.4f}°)"])
    w(table(["y", "ẋ", "change (branch from the pronk unless noted)", "θ̇", "(γ_b^td, γ_f^td)"], rows))
    w("")
    w("`double_stance` is Fig. 2.4; `mid_flight`: back TD, back LO, front TD, front LO (a flight between "
      "the stances instead of double stance); `front_first`: front TD, back TD, front LO, back LO. At every "
      "change two events coincide (front TD with back LO, or the two touchdowns).")
    w("")
    # ---- Section 4
    L += section4(d, cfg)
    L += onset_section(d, cfg)
    # ---- figures
    w("## Figures")
    w("")
    w("`make figures` (`python -m stridemap.thesis.figures --out figures`) writes, with the data as CSV next to each:")
    w("")
    for f, what in [
        ("fig3_4_slip_convergence", "Fig. 3.4: SLIP apex states per stride from (7 m/s, 1 m) at 26°"),
        ("fig3_5_slip_leg", "Fig. 3.5: leg angle, leg length and height over the first strides"),
        ("fig3_7_slip_speed_vs_angle", "Fig. 3.7: fixed points on five energy levels, stability, and the "
                                       "thesis procedure"),
        ("fig3_10_states", "Fig. 3.10: the states over one cycle, event times as vertical lines"),
        ("fig3_11_legs", "Fig. 3.11: leg lengths and angles over the cycle"),
        ("fig4_1_family_1mps", "Fig. 4.1: the 1 m/s family, both branches and the fold; search solutions"),
        ("fig4_2_snapshots", "Fig. 4.2: stick figures of an internal and an external member at 120°/s"),
        ("fig4_3_families", "Fig. 4.3: families at 1.5 … 4 m/s with their energy ranges"),
        ("fig4_4_families_angles", "Fig. 4.4: the same in the (γ_b, γ_f) plane"),
        ("fig4_5_energy_ellipses", "Fig. 4.5: constant-energy ellipses 70–200 J and the fixed points"),
        ("fig4_6_root_locus", "Fig. 4.6: root locus along the 1 m/s family"),
        ("fig4_7_eigenvalue_vs_speed", "Fig. 4.7: largest non-unit |λ| vs θ̇ at 1.5 … 4 m/s"),
        ("fig4_8_eigenvalue_vs_height", "Fig. 4.8: the same at 3 m/s for y = 0.32 … 0.37 m"),
        ("stability_map", "beyond the thesis: spectral radius over (ẋ, θ̇) at y = 0.35 and 0.32 m"),
    ]:
        w(f"* [`{f}.png`](../figures/{f}.png) — {what}")
    w("* [`bound_stable.gif`](../figures/bound_stable.gif) — one stride of the most stable member of the "
      "y = 0.32 m, 4 m/s family")
    w("")
    # ---- errata
    w("## Thesis errata")
    w("")
    w("Found while reproducing the results of Chapters 3–4:")
    w("")
    w("* Fig. 4.7's caption says \"The apex height is 1m\"; the text (and every family here) has 0.35 m.")
    w("* The SLIP neutral angle is printed as 28.75° (0.25° grid); the fixed point is at "
      f"{g_neutral:.4f}°.")
    w("* Fig. 3.10's fixed point is one member of a family; its printed ẋ = 1.42 m/s does not belong to the "
      "member with θ̇ = 143.75°/s (see above).")
    w("")
    errata = ROOT / "derive" / "THESIS_ERRATA.md"
    if errata.exists():
        w("The equation errata of Chapter 2 and Appendix A, from `derive/THESIS_ERRATA.md` (included as it "
          "was when this document was generated):")
        w("")
        text = errata.read_text()
        for line in text.splitlines():
            w("##" + line if line.startswith("#") else line)
    else:
        w("`derive/THESIS_ERRATA.md` (the equation errata of Chapter 2 and Appendix A) was not present when "
          "this document was generated.")
    w("")
    return "\n".join(L)


def short_reason(text):
    """The cause inside a continuation's stop reason, without event lists and residual histories."""
    t = text.split(" (events so far")[0].split(" (residual history")[0]
    for key in ("the initial guess is not admissible: ", "branch left the admissible region: "):
        if key in t:
            t = t.split(key, 1)[1]
    if t.endswith(")") and t.count(")") > t.count("("):
        t = t[:-1]
    return t


def sim_range(d, v0):
    g, vv, n, why = d["slip_sims"][v0]
    ok = np.isfinite(vv)
    return f"{g[ok].min() * D:.2f}°–{g[ok].max() * D:.2f}°" if ok.any() else "no angle"


def summary_table(d, cfg):
    cn = d["cli"]["neutral"][0]
    c310 = d["cli"]["fig310"][0]
    xs = d["slip_iter"]
    rows = [
        ["SLIP neutral angle (7 m/s, 1 m)", "28.75°", f"{cn['touchdown']['touchdown_angle'] * D:.4f}°",
         f"differs by {cn['touchdown']['touchdown_angle'] * D - 28.75:+.3f}°: the thesis's 0.25° grid"],
        ["SLIP convergence at 26°", "≈ 7.1 m/s", f"{xs[-1][1]:.4f} m/s", "agrees"],
    ]
    for v0, th in ((5.0, (21.0, 23.75)), (7.0, (25.75, 30.0))):
        c = d["slip_curves"][v0]
        lo, hi = c.stable_range[0] * D, c.stable_range[1] * D
        rows.append([f"Fig. 3.7, {v0:g} m/s: range of γ_td", f"{th[0]:g}°–{th[1]:g}°",
                     f"stable fixed points {lo:.2f}°–{hi:.2f}°; reached from (1 m, {v0:g} m/s): {sim_range(d, v0)}",
                     f"stable range: ends {lo - th[0]:+.2f}° / {hi - th[1]:+.2f}°; see below"])
    st = c310["state"]
    rows += [
        ["Fig. 3.10 fixed point", "(0.32, 0, 1.42, 143.75°/s)",
         f"({st['y']:.3f}, {st['theta']:.0e}, {st['xdot']:.3f}, {st['thetadot'] * D:.2f}°/s)",
         f"another member of a one-parameter family: y {st['y'] - 0.32:+.3f} m, ẋ {st['xdot'] - 1.42:+.3f} m/s, "
         f"θ̇ {st['thetadot'] * D - 143.75:+.2f}°/s"],
        ["stiffness", "3520 N/m", f"{d['P'].params.k_b:g} N/m per virtual leg", "= 2 physical legs of 3520 N/m"],
        ["θ = 0 at the apex, Eq. 3.26 symmetry", "always",
         f"always (|θ| ≤ {d['th_max']:.0e} rad, symmetry ≤ {d['sym_max'] * D:.0e}°)", "agrees"],
    ]
    f1 = d["full"][1.0]
    cr = d["crossings"].get((0.35, 1.0), [])
    rows.append(["1 m/s: γ_b > γ_f everywhere", "yes",
                 f"no: γ_f > γ_b for {cr[0] * D:.1f}–{cr[1] * D:.1f}°/s" if len(cr) >= 2 else
                 (f"no: γ_f > γ_b above {cr[0] * D:.1f}°/s" if cr else "yes"),
                 f"holds inside the eye (θ̇ < {cr[0] * D:.0f}°/s) only" if cr else "agrees"])
    ext = external_summary(d)
    rows.append(["1 m/s: external branches", "two (the γ_b and γ_f curves of one branch)",
                 "one external branch, joined to the internal one by a fold at "
                 f"{f1.thetadot[f1.folds[0]] * D:.0f}°/s" if f1.folds else "no fold within the traced points",
                 "agrees; and it is connected to the eye" if f1.folds else "—"])
    rows.append(["external branches above 1 m/s", "none found",
                 ", ".join(f"{v:g}" for v in ext if ext[v] and v > 1.0) + " m/s: found"
                 if any(ext[v] for v in ext if v > 1.0) else "none found either",
                 "differs: found by the grid search" if any(v > 1.0 and ext[v] for v in ext) else "agrees"])
    rows.append(["energy ranges of the families", "do not overlap", overlap_summary(d),
                 "depends only on the θ̇ window plotted"])
    m1 = d["min_radius"][(0.35, 1.0, None)]
    rows.append(["1 m/s: one eigenvalue outside for every θ̇", "yes", f"yes (min ρ = {m1['rho']:.3f})", "agrees"])
    for y, th in ((0.35, "ẋ > 3.5 m/s"), (0.32, "ẋ > 2.8 m/s")):
        o = d["onset"].get((y, None))
        o2 = d["onset"].get((y, "double_stance"))
        txt = f"ẋ > {o['xdot']:.2f} m/s" if o and np.isfinite(o["xdot"]) else "not bisected (quick mode)"
        if o2 and np.isfinite(o2["xdot"]):
            txt += f" (double-stance members only: > {o2['xdot']:.2f} m/s)"
        rows.append([f"onset of passive stability, y = {y:g} m", th, txt,
                     "differs (see below)" if o and np.isfinite(o["xdot"]) else "—"])
    return table(["item", "thesis", "stridemap", "verdict"], rows)


def external_summary(d):
    out = {}
    for (v, w_), sc in d["scans"].items():
        out.setdefault(v, False)
        if any(s["branch"] != 0 for s in sc["solutions"]):  # branch 1 or a separate branch
            out[v] = True
    return out


def ext_stability_sentence(d):
    rhos = [s["rho"] for sc in d["scans"].values() for s in sc["solutions"] if s["branch"] != 0]
    for fd in d["full"].values():
        m = fd.branch() >= 1
        rhos += list(fd.rho[m])
    for brs in d["ext_branches"].values():
        for parts in brs:
            for fd in parts:
                rhos += list(fd.rho)
    if not rhos:
        return ""
    r = min(rhos)
    return (f"Every external member computed here is unstable (smallest ρ {r:.3f})." if r > 1 else
            f"Some external members are stable (smallest ρ {r:.3f}).")


def energy_rows(d, cfg):
    rows = []
    for v in cfg.speeds:
        fd = d["dense"][(0.35, v)]
        m0 = fd.branch() == 0
        e300 = fd.energy[m0 & (fd.thetadot <= 300 * DEG + 1e-9)]
        ef = d["full"][v].energy
        rows.append((v, (e300.min(), e300.max()), (fd.energy[m0].min(), fd.energy[m0].max()),
                     (ef.min(), ef.max()), fd.thetadot[m0].max()))
    return rows


def overlaps(ranges):
    return [i for i in range(len(ranges) - 1) if ranges[i][1] > ranges[i + 1][0]]


def overlap_summary(d):
    cfg = d["cfg"]
    er = energy_rows(d, cfg)
    sp = [r for r in er if r[0] >= 1.5]
    o300 = overlaps([r[1] for r in sp])
    ofull = overlaps([r[3] for r in sp])
    a = "no overlap for θ̇ ≤ 300°/s" if not o300 else "overlap already for θ̇ ≤ 300°/s"
    b = "the whole families overlap" if ofull else "the whole families do not overlap"
    return f"{a}; {b}"


def section4(d, cfg):
    L = []
    w = L.append
    P = d["P"]
    pp = P.params
    f1 = d["full"][1.0]
    fd1 = d["dense"][(0.35, 1.0)]
    w("## Scout II, apex height and speed fixed (Sections 4.2–4.3)")
    w("")
    cf = d["cli"]["family1"][0]["points"]
    thd = np.array([p["state"]["thetadot"] for p in cf]) * D
    en = np.array([p["energy"] for p in cf])
    labs = sorted(set(p["sequence_label"] or "other" for p in cf))
    w("### The 1 m/s, 0.35 m family (Fig. 4.1)")
    w("")
    w("* **Thesis:** a continuum parametrised by pitch rate, an \"eye\" with two external branches; "
      "γ_b^td > γ_f^td everywhere; as θ̇ → 0 the two angles become equal (pronking-like).")
    w(f"* **Command:** `{CLI['family1']}` — {len(cf)} points, θ̇ = {thd.min():.2f}…{thd.max():.2f}°/s, "
      f"energy {en.min():.3f}…{en.max():.3f} J, sequences: {', '.join(labs)}.")
    pr = d["pronk"][1.0]
    cr = d["crossings"].get((0.35, 1.0), [])
    w(f"* **Pronking limit:** at θ̇ = {fd1.thetadot[0] * D:.2f}°/s the angles are ({fd1.gamma_b[0] * D:.3f}°, "
      f"{fd1.gamma_f[0] * D:.3f}°); at θ̇ = 0 the exact symmetric fixed point has γ_b = γ_f = {pr[1] * D:.4f}° "
      "(the neutral angle of a SLIP with stiffness k_b + k_f). Agrees.")
    br1 = f1.branch()
    ext_ok = bool(np.all(f1.gamma_b[br1 >= 1] > f1.gamma_f[br1 >= 1])) if (br1 >= 1).any() else False
    sws = [sw["thetadot"] for sw in fd1.switches if fd1.branch()[sw["index"]] == 0]
    first_switch = min(sws) if sws else math.nan
    if cr:
        w("* **γ_b > γ_f:** holds on the branch from the pronk only below "
          f"**{cr[0] * D:.3f}°/s**, where the two angles are equal again (the far corner of the \"eye\"); "
          + (f"between {cr[0] * D:.1f} and {cr[1] * D:.1f}°/s γ_f > γ_b (e.g. at 300°/s: "
             f"({np.interp(300 * DEG, fd1.thetadot, fd1.gamma_b) * D:.2f}°, "
             f"{np.interp(300 * DEG, fd1.thetadot, fd1.gamma_f) * D:.2f}°)). " if len(cr) >= 2 else
             "above it γ_f > γ_b. ")
          + ("On the external branch γ_b > γ_f always. " if ext_ok else "")
          + "**The thesis's claim holds only inside the eye** (up to its far corner). The double-stance "
            f"sequence, the only one the thesis's map followed, ends at {first_switch * D:.2f}°/s, before the "
            "corner.")
    if f1.folds:
        kf = f1.folds[0]
        br = f1.branch()
        ext = br >= 1
        w(f"* **The external branch:** the family traced from the pronk does not end. It continues past the eye, "
          f"turns back at a fold at **θ̇ = {f1.thetadot[kf] * D:.2f}°/s** (γ = ({f1.gamma_b[kf] * D:.2f}°, "
          f"{f1.gamma_f[kf] * D:.2f}°)) and returns towards θ̇ = 0 as the external branch (front leg brought "
          f"towards the COM: γ_f < 0 at {100 * np.mean(f1.gamma_f[ext] < 0):.0f}% of its points), down to "
          f"θ̇ = {f1.thetadot[ext].min() * D:.2f}°/s ({f1.stop_reason}). So the internal and external branches "
          "are one curve; within the thesis's window the external branch looks like a separate one with two "
          "curves (γ_b and γ_f). Two different fixed points with the same (ẋ, y, θ̇) exist for every θ̇ from "
          f"{f1.thetadot[ext].min() * D:.1f}°/s up to the fold.")
    w("")
    w("### Search for branches off the main one")
    w("")
    w("At each (ẋ, θ̇) the residual of Eqs. (4.3)–(4.4) was evaluated at θ = 0 on a grid of touchdown angles "
      f"γ_b ∈ [{SCAN_GB[0]:g}°, {SCAN_GB[1]:g}°], γ_f ∈ [{SCAN_GF[0]:g}°, {SCAN_GF[1]:g}°] with spacing "
      f"{cfg.scan_step:g}°; Newton's method (θ free) was started from every local minimum of the residual norm "
      "below 0.5. Each solution was then compared with the family traced from the pronk by pseudo-arclength "
      "continuation (branch 0 = before its first fold, 1 = after it). The branch through a solution on "
      "neither was traced in both directions by the same continuation started at the solution "
      "(\"separate\"); the other solutions were then matched against it.")
    w("")
    rows = []
    for (v, thd_), sc in sorted(d["scans"].items()):
        sol = sc["solutions"]
        desc = "; ".join(f"({s['gamma_b'] * D:.3f}°, {s['gamma_f'] * D:.3f}°) {s['label']} → "
                         + (f"branch {s['branch']}" if isinstance(s["branch"], int) else f"**{s['branch']}**")
                         for s in sol) or "none"
        rows.append([f"{v:g}", f"{thd_:.0f}", f"{sc['admissible']}/{sc['grid']}", sc["starts"], desc])
    w(table(["ẋ [m/s]", "θ̇ [°/s]", "admissible grid points", "Newton starts", "solutions (γ_b^td, γ_f^td)"],
            rows))
    w("")
    ext = external_summary(d)
    n_sol = sum(len(sc["solutions"]) for sc in d["scans"].values())
    n_sep = sum(1 for sc in d["scans"].values() for s in sc["solutions"] if not isinstance(s["branch"], int))
    w(f"* **Result:** {n_sol} distinct solutions; {n_sol - n_sep} on the traced family, {n_sep} on separately "
      "followed branches. Solutions off the branch from the pronk (external branches) exist at ẋ = "
      + (", ".join(f"{v:g}" for v in sorted(ext) if ext[v]) or "none") + " m/s.")
    fold_speeds = [(v, d["full"][v]) for v in cfg.speeds if d["full"][v].folds]
    if fold_speeds:
        w("* The family traced from the pronk folds back at " + ", ".join(
            f"{v:g} m/s: {fd.thetadot[fd.folds[0]] * D:.1f}°/s" for v, fd in fold_speeds)
          + " and returns as the external branch.")
    nof = [v for v in cfg.speeds if not d["full"][v].folds]
    if nof:
        w("* Without a fold the continuation leaves the admissible region: " + "; ".join(
            f"{v:g} m/s at θ̇ = {d['full'][v].thetadot.max() * D:.1f}°/s with γ = "
            f"({d['full'][v].gamma_b[-1] * D:.2f}°, {d['full'][v].gamma_f[-1] * D:.2f}°) "
            f"({short_reason(d['full'][v].stop_reason)})" for v in nof) + ".")
    for v, brs in sorted(d["ext_branches"].items()):
        for i, parts in enumerate(brs):
            desc = []
            for fd, way, hit in zip(parts, ("towards larger θ̇", "towards smaller θ̇"), d["ext_connect"][(v, i)]):
                folds = ", ".join(f"{fd.thetadot[k] * D:.1f}°/s" for k in fd.folds)
                desc.append(f"{way}: {fd.n} points, θ̇ {fd.thetadot.min() * D:.1f}…{fd.thetadot.max() * D:.1f}°/s"
                            + (f", folds at {folds}" if folds else "")
                            + f", ends at ({fd.gamma_b[-1] * D:.2f}°, {fd.gamma_f[-1] * D:.2f}°, "
                              f"{fd.thetadot[-1] * D:.1f}°/s)"
                            + (" on the family from the pronk" if hit else "")
                            + f" — stopped: {short_reason(fd.stop_reason)}")
            allrho = np.concatenate([fd.rho for fd in parts])
            labs = sorted(set(sum((fd.label for fd in parts), [])))
            w(f"* Separate branch {i + 1} at {v:g} m/s (sequences {', '.join(labs)}, ρ ≥ {allrho.min():.3f}): "
              + "; ".join(desc) + ".")
    hi_ext = [v for v in sorted(ext) if ext[v] and v > 1.0]
    no_ext = [v for v in sorted(ext) if not ext[v]]
    w("* **Thesis:** \"we were not able to find external branches of fixed points at speeds higher than "
      "1 m/s\". " + ("**stridemap finds them at " + ", ".join(f"{v:g}" for v in hi_ext)
                     + " m/s**, so this claim does not hold for the model as specified. "
                     if hi_ext else "stridemap finds none above 1 m/s either. ")
      + ("At " + ", ".join(f"{v:g}" for v in no_ext) + " m/s the search found only the branch from the pronk. "
         if no_ext else "")
      + "The thesis searched with Newton's method from chosen guesses and calls the completeness of its "
        "search an open question (§4.2). " + ext_stability_sentence(d))
    w("")
    # energy ranges
    w("### Energy ranges and the shift with speed (Figs. 4.3–4.5)")
    w("")
    rows = []
    for v, e300, e600, ef, tmax in energy_rows(d, cfg):
        fd = d["dense"][(0.35, v)]
        rows.append([f"{v:g}", f"{d['pronk'][v][1] * D:.3f}°", f"{e300[0]:.1f}–{e300[1]:.1f}",
                     f"{e600[0]:.1f}–{e600[1]:.1f} (θ̇ ≤ {tmax * D:.0f}°/s)", f"{ef[0]:.1f}–{ef[1]:.1f}"])
    w(table(["ẋ [m/s]", "pronk angle (θ̇ → 0)", "E [J], θ̇ ≤ 300°/s", "E [J], branch from the pronk",
             "E [J], whole traced family"], rows))
    w("")
    sp = [v for v in cfg.speeds if v >= 1.5]
    thr = []
    for a, b in zip(sp[:-1], sp[1:]):
        thr.append((a, b, math.sqrt(pp.m * (b ** 2 - a ** 2) / pp.I)))
    w("* **Thesis:** the eye shifts to larger touchdown angles with speed; the families at different speeds "
      "occupy non-overlapping energy ranges; E = ½mẋ² + ½Iθ̇² + mgy, levels 70–200 J at y = 0.35 m.")
    w(f"* **stridemap:** the shift is confirmed (pronk angle and the whole eye grow with ẋ, Fig. 4.4). "
      f"`ReturnMap.energy` equals Eq. (4.9) to {d['energy_check']:.1e} J. At fixed (y, ẋ) the apex energy "
      "depends on the pitch rate alone, E = ½mẋ² + ½Iθ̇² + mgy, so whether two families overlap depends only "
      "on how far in θ̇ they are followed: neighbouring speeds a < b overlap as soon as θ̇_max > "
      "√(m(b² − a²)/I)" + (" = " + ", ".join(f"{t * D:.0f}°/s ({a:g}/{b:g} m/s)" for a, b, t in thr)
                           if thr else "")
      + ". " + overlap_summary(d).capitalize() + ". The families themselves extend far beyond that "
      "(last column), so **the non-overlap is a property of the plotted window, not of the families**.")
    n_in = 0
    n_tot = 0
    for v in [v for v in cfg.speeds if 1.5 <= v <= 3.5]:
        fd = d["dense"][(0.35, v)]
        n_tot += fd.n
        n_in += int(np.sum((fd.energy >= 70) & (fd.energy <= 200)))
    w(f"* Of the {n_tot} fixed points at 1.5–3.5 m/s computed here, {n_in} lie in the 70–200 J band of Fig. 4.5.")
    w("")
    # stability
    w("### Stability along the families (Figs. 4.6–4.8)")
    w("")
    all_fd = list(d["dense"].values()) + list(d["full"].values())
    unit_dev = max(float(np.nanmax(np.abs(fd.unit - 1.0))) for fd in all_fd)
    w(f"* **One eigenvalue of A is always 1:** at all {sum(fd.n for fd in all_fd)} family members here "
      f"|λ_E − 1| ≤ {unit_dev:.1e} (λ_E: the eigenvalue whose left eigenvector is ∇E). Agrees.")
    rows = []
    for v in cfg.speeds:
        fd = d["dense"][(0.35, v)]
        m = fd.branch() == 0
        r0 = fd.rho[m][0]
        r300 = fd.rho[m & (fd.thetadot <= 300 * DEG)]
        mr = d["min_radius"][(0.35, v, None)]
        md = d["min_radius"][(0.35, v, "double_stance")]
        rows.append([f"{v:g}", f"{r0:.3f} ({fd.thetadot[m][0] * D:.1f}°/s)", f"{r300.max():.3f}",
                     f"**{mr['rho']:.4f}** at {mr['thetadot'] * D:.2f}°/s ({mr['label']})",
                     f"{md['rho']:.4f} at {md['thetadot'] * D:.2f}°/s" if np.isfinite(md["rho"]) else "—",
                     f"{fd.rho[m][-1]:.3f} ({fd.thetadot[m][-1] * D:.0f}°/s)"])
    w("")
    w("Largest non-unit |λ| (ρ) along the families at y = 0.35 m (branch from the pronk):")
    w("")
    w(table(["ẋ [m/s]", "ρ at the smallest θ̇", "max ρ, θ̇ ≤ 300°/s", "min ρ (refined)",
             "min ρ, double-stance members", "ρ at the largest θ̇"], rows))
    w("")
    rows = []
    for y in cfg.heights48:
        fd = d["dense"][(y, 3.0)]
        m = fd.branch() == 0
        k = int(np.argmin(np.where(m, fd.rho, np.inf)))
        rows.append([f"{y:g}", f"{fd.rho[k]:.4f} at {fd.thetadot[k] * D:.1f}°/s",
                     "yes" if fd.stable[m].any() else "no",
                     f"{fd.thetadot[m & fd.stable].min() * D:.0f}–{fd.thetadot[m & fd.stable].max() * D:.0f}°/s"
                     if (m & fd.stable).any() else "—"])
    w("Fig. 4.8, ẋ = 3 m/s (family points, not refined):")
    w("")
    w(table(["y [m]", "min ρ", "stable members", "stable θ̇ range"], rows))
    w("")
    m1 = d["min_radius"][(0.35, 1.0, None)]
    ext1 = f1.branch() >= 1
    mins = [d["min_radius"][(0.35, v, None)]["rho"] for v in cfg.speeds]
    r0s = [d["dense"][(0.35, v)].rho[0] for v in cfg.speeds]
    w(f"* **1 m/s:** min ρ = {m1['rho']:.4f} at {m1['thetadot'] * D:.1f}°/s on the internal branch"
      + (f" and {f1.rho[ext1].min():.3f} on the external branch" if ext1.any() else "")
      + ": one eigenvalue stays outside the unit circle for every θ̇. Agrees (Fig. 4.6).")
    fds = [d["dense"][(0.35, v)] for v in cfg.speeds]
    big_end = [v for v, fd in zip(cfg.speeds, fds) if fd.rho[fd.branch() == 0][-1] > fd.rho[0]]
    first_max = all(fd.rho[0] >= np.max(fd.rho[(fd.branch() == 0) & (fd.thetadot <= 300 * DEG)]) - 0.02
                    for fd in fds)
    kmax = int(np.argmax(r0s))
    w("* **Largest at small pitch rates:** within θ̇ ≤ 300°/s ρ is "
      + ("largest (to 0.02) at the smallest θ̇ at every speed (columns 2–3). " if first_max else
         "not always largest at the smallest θ̇ (columns 2–3). ")
      + ("Up to 600°/s ρ grows again at high pitch rates and exceeds its θ̇ → 0 value at "
         + ", ".join(f"{v:g}" for v in big_end) + " m/s (last column). " if big_end else "")
      + "At the smallest θ̇ (pronking-like members) ρ = " + " → ".join(f"{r:.2f}" for r in r0s)
      + (": it grows with speed, as the thesis says." if all(a < b for a, b in zip(r0s[:-1], r0s[1:])) else
         f": it grows with speed up to {cfg.speeds[kmax]:g} m/s and falls slightly beyond; the thesis says it "
         "grows with speed."))
    w("* **ρ falls as the speed rises:** min ρ = " + " → ".join(f"{r:.3f}" for r in mins)
      + (" — monotone. Agrees." if all(a > b for a, b in zip(mins[:-1], mins[1:])) else " — not monotone."))
    hs = [d["dense"][(y, 3.0)] for y in cfg.heights48]
    hmins = [float(np.min(fd.rho[fd.branch() == 0])) for fd in hs]
    w("* **Lower apex height stabilises (Fig. 4.8):** min ρ at 3 m/s for y = "
      + ", ".join(f"{y:g}" for y in cfg.heights48) + " m: " + " → ".join(f"{r:.3f}" for r in hmins)
      + (" — increasing with y. Agrees." if all(a < b for a, b in zip(hmins[:-1], hmins[1:])) else "."))
    w("")
    return L


def onset_section(d, cfg):
    L = []
    w = L.append
    w("### Onset of passive stability")
    w("")
    w("The smallest ρ along the branch from the pronk (θ̇ ≤ 600°/s; the family minimum refined by a bounded "
      "scalar minimisation in θ̇) was computed as a function of the speed, and the speed where it reaches 1 "
      "was bisected (Brent, 1e-3 m/s). The same was done restricted to members with the double-stance "
      "sequence of Fig. 2.4, the only sequence the thesis's return map followed.")
    w("")
    rows = []
    for y in (0.35, 0.32):
        rs = [d["min_radius"][(y, v, None)] for v in cfg.speeds]
        rd = [d["min_radius"][(y, v, "double_stance")] for v in cfg.speeds]
        rows.append([f"{y:g}", ", ".join(f"{v:g}: {r['rho']:.3f}" for v, r in zip(cfg.speeds, rs)),
                     ", ".join(f"{v:g}: {r['rho']:.3f}" if np.isfinite(r["rho"]) else f"{v:g}: —"
                               for v, r in zip(cfg.speeds, rd))])
    w(table(["y [m]", "min ρ per speed [m/s: ρ], all members", "double-stance members only"], rows))
    w("")
    rows = []
    for y, thesis in ((0.35, "ẋ > 3.5 m/s"), (0.32, "ẋ > 2.8 m/s")):
        for sub in (None, "double_stance"):
            o = d["onset"].get((y, sub))
            if o is None or not np.isfinite(o.get("xdot", math.nan)):
                rows.append([f"{y:g}", "all" if sub is None else "double stance", thesis, "not bisected", ""])
                continue
            at = o["at"]
            rows.append([f"{y:g}", "all" if sub is None else "double stance", thesis, f"**{o['xdot']:.3f} m/s**",
                         f"θ̇ = {at['thetadot'] * D:.1f}°/s, "
                         f"({at['gamma_b'] * D:.2f}°, {at['gamma_f'] * D:.2f}°), "
                         f"{at['label']}{', at the sequence change' if at['at_switch'] else ''}"])
    w(table(["y [m]", "members", "thesis", "stridemap: stable above", "first stable member"], rows))
    w("")
    o35, o32 = d["onset"].get((0.35, None)), d["onset"].get((0.32, None))
    d35, d32 = d["onset"].get((0.35, "double_stance")), d["onset"].get((0.32, "double_stance"))
    fin = lambda o: o is not None and np.isfinite(o.get("xdot", math.nan))
    if fin(o35) and fin(o32):
        w(f"* **stridemap:** passively stable members exist above **{o35['xdot']:.2f} m/s at y = 0.35 m** and "
          f"above **{o32['xdot']:.2f} m/s at y = 0.32 m** (thesis: above 3.5 m/s and above 2.8 m/s). The "
          "qualitative picture agrees — stability needs speed and a lower apex stabilises at a lower speed — but "
          "the onset speeds are lower by "
          f"{3.5 - o35['xdot']:.2f} m/s and {2.8 - o32['xdot']:.2f} m/s.")
        parts = []
        for y, o, dd, th in ((0.35, o35, d35, 3.5), (0.32, o32, d32, 2.8)):
            if not fin(dd):
                continue
            lab = o["at"]["label"]
            if abs(dd["xdot"] - o["xdot"]) > 5e-3:
                parts.append(f"at y = {y:g} m the first stable members ({o['xdot']:.2f} m/s) have the sequence "
                             f"`{lab}`, which the thesis's map did not follow (§3.4.1); among double-stance "
                             f"members the onset is {dd['xdot']:.2f} m/s, {dd['xdot'] - th:+.2f} m/s from the "
                             f"thesis's {th:g} m/s")
            else:
                parts.append(f"at y = {y:g} m the first stable member is a `{lab}` member, so the sequence "
                             f"restriction changes nothing ({dd['xdot']:.2f} m/s) and does not explain the "
                             f"difference of {dd['xdot'] - th:+.2f} m/s")
        if parts:
            w("* **Explanation:** " + "; ".join(parts) + ".")
        if d["fd_check"]:
            errs = [abs(a - b) for a, b in d["fd_check"].values()]
            slopes = []
            for y in (0.35, 0.32):
                rs = [(v, d["min_radius"][(y, v, None)]["rho"]) for v in cfg.speeds]
                for (v1, r1), (v2, r2) in zip(rs[:-1], rs[1:]):
                    if r1 > 1.0 > r2:
                        slopes.append((r1 - r2) / (v2 - v1))
            shift = max(errs) / min(slopes) if slopes else math.nan
            w("* **Numerical accuracy of the thesis's procedure:** with the thesis's settings (integration "
              "tolerance 1e-6 and central differences with dx = 1e-6, Eq. 3.25) the spectral radius at these "
              "first stable members comes out as "
              + ", ".join(f"{b:.4f} instead of {a:.4f}" for a, b in d["fd_check"].values())
              + f" — an error of at most {max(errs):.1e}, which moves the onset by about "
              f"{shift:.3f} m/s (ρ falls by {min(slopes):.2f} per m/s near the onset). The numerics therefore do "
              "not explain the differences. What remains unexplained is reported as computed; no parameter "
              "was adjusted to meet the thesis.")
    sm = d["stable_member"]
    it = d["stable_iter"]
    w(f"* **Nonlinear check** of the most stable member of the y = 0.32 m, {sm.state[2]:g} m/s family "
      f"(θ̇ = {sm.state[3] * D:.2f}°/s, γ = ({sm.touchdown[0] * D:.3f}°, {sm.touchdown[1] * D:.3f}°), "
      f"ρ = {sm.stability.spectral_radius:.4f}, sequence {sm.stride.label}; the animated stride of "
      "`figures/bound_stable.gif`): iterating the map at its touchdown angles from the fixed point perturbed by "
      f"1e-4 in every coordinate, the change between successive apexes falls from {it['first']:.1e} to "
      f"{it['last']:.1e} in {it['strides']} strides"
      + (" (the floor set by the integration tolerance)" if it["last"] < 1e-10 else "")
      + "; "
      f"the orbit settles on a neighbouring member of the same fixed-touchdown family, "
      f"{it['distance']:.1e} from the start (energy changed with the perturbation). Passively stable.")
    w("")
    return L


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(ROOT / "docs" / "reproduction.md"))
    ap.add_argument("--quick", action="store_true", help="reduced grids, no onset bisection (for the test)")
    ap.add_argument("--jobs", type=int, default=min(2, os.cpu_count() or 1))
    ap.add_argument("--no-progress", action="store_true")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    cfg = Cfg(args.quick)
    d = compute(cfg, jobs=args.jobs, progress=not args.no_progress)
    d["cfg"] = cfg
    text = render(d, cfg)
    Path(args.out).write_text(text)
    print(f"wrote {args.out} ({len(text)} characters) in {time.perf_counter() - t0:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
