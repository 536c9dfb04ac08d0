"""Write docs/walker.md and its figures: the bipedal spring-mass walker (Geyer et al. 2006).

Usage::

    python docs/make_walker.py                                   # the document (`make walker`)
    python docs/make_walker.py --quick --out /tmp/w.md --figures /tmp/fig   # a coarse grid (the test)

The model is the example template ``examples/templates/biped_walk.py`` (registered as
``biped_walk`` by the examples package; loaded here by path so that the script runs from a
checkout too). Every number in the document is computed here with the compiled map and the
template's defaults (m = 80 kg, l0 = 1 m, g = 9.81 m/s²; k as stated). Fixed points are found
on the symmetric branch: from section states with ẏ = 0 on the energy level, a scan in y for a
sign change of ẏ at the next section, then Newton with the energy pinned
(``fixedpoint.fixed_touchdown``). Asymmetric fixed points (ẏ ≠ 0 at vertical) are not searched
for and not counted in the table or the region (Newton from a symmetric seed can land on one; the
finer search at a gap of the band reports those it lands on). tests/oracles/test_walker_peer.py checks
fixed points of this page with an independent scipy implementation of the model.
Finite differences appear only as the independent check of A at the fixed points.
"""
from __future__ import annotations

import argparse
import contextlib
import functools
import io
import math
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

from stridemap import ReturnMap, get_model  # noqa: E402
from stridemap.util.atomic import write_atomic as _write_atomic  # noqa: E402
from stridemap.cli.app import main as cli_main  # noqa: E402
from stridemap.errors import StrideError  # noqa: E402
from stridemap.solvers.fixedpoint import fixed_touchdown  # noqa: E402
from stridemap.solvers.newton import NoConvergenceError  # noqa: E402

write_atomic = functools.partial(_write_atomic, parents=True)

DEG = math.pi / 180
MODEL = ROOT / "examples" / "generated" / "biped_walk.py"
E_SYS = 820.0          # Geyer et al. (2006): the system energy of their walking/running maps [J]
K_REF = 20000.0        # the template's default stiffness [N/m]
STABLE_CASE = (15000.0, 20.0)   # (k, gamma_td deg): a stable walking fixed point shown in detail
#: the example walking set of the reimplementation github.com/atharvasunder/GeyerEA06 (main.m):
#: k [N/m], alpha0 = 69 deg (gamma_td [deg]), E [J]
K_EX, G_EX, E_EX = 13969.44, 21.0, 816.192


def speed_at(P, y, E):
    """ẋ on the energy level E at section height y with ẏ = 0 (None where the level is below)."""
    p = P.params
    v2 = 2 * (E - p.m * p.g * y - 0.5 * p.k * (p.l0 - y) ** 2) / p.m
    return math.sqrt(v2) if v2 > 0 else None


def fixed_points(P, gamma, E, n_scan=96):
    """Symmetric fixed points at touchdown angle gamma [rad] and energy E: a scan of ẏ_next over
    the section height y (ẏ = 0), each sign change polished by Newton. Returns FixedPoints (distinct)."""
    ys = np.linspace(0.80, 0.9995, n_scan)
    out, prev = [], None
    for y in ys:
        v = speed_at(P, y, E)
        if v is None:
            prev = None
            continue
        x = np.array([y, v, 0.0])
        try:
            r = P(x, [gamma])[2]
        except (StrideError, ValueError):
            prev = None
            continue
        if prev is not None and np.sign(r) != np.sign(prev[1]):
            try:
                fp = fixed_touchdown(P, [gamma], prev[0], pin=("energy", E))
            except (StrideError, ValueError, NoConvergenceError):
                fp = None
            if fp is not None and not any(np.abs(fp.state - q.state).max() < 1e-7 for q in out):
                out.append(fp)
        prev = (x, r)
    return out


def is_symmetric(fp, tol=1e-8):
    """A symmetric fixed point: ẏ = 0 at vertical (Newton from a symmetric seed can also land on
    an asymmetric one, ẏ ≠ 0, which the region and the table do not count)."""
    return abs(fp.state[2]) < tol


def refine(model, k, gamma_deg, E, half=0.5, step=0.02):
    """A finer search around a grid cell: fixed points at gamma_deg ± half [deg] in ``step``
    steps (k [N/m]). Returns [(gamma_deg, [FixedPoint])] with symmetric and asymmetric ones."""
    P = ReturnMap(model, model.params_type(k=float(k)))
    out = []
    for gd in np.arange(gamma_deg - half, gamma_deg + half + 1e-9, step):
        out.append((float(gd), [fp for fp in fixed_points(P, gd * DEG, E) if fp.stride.label == "walking"]))
    return out


def cli(*argv):
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        code = cli_main(list(argv))
    if code:
        raise RuntimeError(f"stridemap {' '.join(argv)} failed ({code})")
    return buf.getvalue().rstrip()


def region(model, gammas, ks, E):
    """Per (k, gamma) cell: 2 stable walking, 1 walking (unstable only), 4 stable running,
    3 running (unstable only), 0 none; and the smallest spectral radius of each gait."""
    code = np.zeros((len(ks), len(gammas)), int)
    rho = np.full((len(ks), len(gammas)), np.nan)
    n_eval = 0
    for a, k in enumerate(ks):
        P = ReturnMap(model, model.params_type(k=float(k)))
        for b, g in enumerate(gammas):
            fps = [fp for fp in fixed_points(P, g, E) if is_symmetric(fp)]
            walk = [fp.stability.spectral_radius for fp in fps if fp.stride.label == "walking"]
            run = [fp.stability.spectral_radius for fp in fps if fp.stride.label == "running"]
            if walk:
                code[a, b] = 2 if min(walk) < 1 else 1
                rho[a, b] = min(walk)
            elif run:
                code[a, b] = 4 if min(run) < 1 else 3
            n_eval += P.n_evaluations
            P.n_evaluations = 0
    return code, rho, n_eval


def _save(fig, path):
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    write_atomic(path, buf.getvalue())


def plot_region(path, gammas, ks, code, rho, E):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap
    alpha = 90 - np.degrees(gammas)
    fig, ax = plt.subplots(1, 2, figsize=(11, 4.4))
    cmap = ListedColormap(["white", "#c6dbef", "#08519c", "#fdd0a2", "#d94801"])
    ax[0].pcolormesh(alpha, ks / 1000, code, cmap=cmap, vmin=-0.5, vmax=4.5, shading="nearest")
    ax[0].set_xlabel("angle of attack α0 = 90° − γ_td [deg]")
    ax[0].set_ylabel("leg stiffness k [kN/m]")
    ax[0].set_title(f"symmetric fixed points at E = {E:.0f} J")
    import matplotlib.patches as mp
    ax[0].legend(handles=[mp.Patch(color=cmap(2), label="stable walking"),
                          mp.Patch(color=cmap(1), label="walking, unstable"),
                          mp.Patch(color=cmap(4), label="stable running"),
                          mp.Patch(color=cmap(3), label="running, unstable")],
                 loc="upper left", fontsize=8, framealpha=0.9)
    im = ax[1].pcolormesh(alpha, ks / 1000, np.where(code == 2, rho, np.nan), cmap="viridis", vmin=0.5, vmax=1.0,
                          shading="nearest")
    ax[1].set_xlabel("angle of attack α0 = 90° − γ_td [deg]")
    ax[1].set_title("spectral radius of stable walking (energy eigenvalue removed)")
    fig.colorbar(im, ax=ax[1])
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)


def plot_stride(path, P, fp):
    """Two steps at the fixed point: the second is the map applied again after the swap, so each
    physical leg's full stance (touchdown in step 1, lift-off in step 2) is shown."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    p = P.params
    tr1 = P.trajectory(fp.state, fp.touchdown, n=600)
    tr2 = P.trajectory(tr1.stride.next, fp.touchdown, n=600)
    T, X = tr1.stride.stride_time, tr1.stride.x_advance

    def fy(tr):
        force = np.where(tr.contact, p.k * (p.l0 - tr.leg_length), 0.0)
        return force * np.cos(tr.leg_angle) / (p.m * p.g)
    f1, f2 = fy(tr1), fy(tr2)
    t = np.concatenate([tr1.t, T + tr2.t])
    leg_a = np.concatenate([f1[:, 0], f2[:, 1]])   # the left leg of step 1 is the right leg of step 2
    leg_b = np.concatenate([f1[:, 1], f2[:, 0]])
    fig, ax = plt.subplots(1, 2, figsize=(11, 3.8))
    ax[0].plot(np.concatenate([tr1.q[:, 0], X + tr2.q[:, 0]]), np.concatenate([tr1.q[:, 1], tr2.q[:, 1]]), "k")
    ax[0].set_xlabel("x [m]")
    ax[0].set_ylabel("y [m]")
    ax[0].set_title("centre of mass over two steps (vertical to vertical)")
    ax[1].plot(t, leg_a, label="leg A (stance at the start)")
    ax[1].plot(t, leg_b, label="leg B (touches down in step 1)")
    ax[1].plot(t, leg_a + leg_b, "k", label="total")
    ax[1].axvline(T, color="0.7", lw=0.8)
    ax[1].set_xlabel("t [s]")
    ax[1].set_ylabel("vertical ground force / body weight")
    ax[1].set_ylim(0, 2.6)
    ax[1].legend(fontsize=7, ncol=3, loc="upper center")
    ax[1].set_title("vertical ground reaction forces")
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)


def fmt_ev(ev):
    nz = [z for z in ev if abs(z - 1) > 1e-6]
    return ", ".join(f"{z.real:.4f}{z.imag:+.4f}j" for z in nz)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "walker.md")
    ap.add_argument("--figures", type=Path, default=ROOT / "docs" / "figures" / "walker")
    ap.add_argument("--quick", action="store_true", help="a coarse grid (for the test)")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    model = get_model(MODEL)
    P20 = ReturnMap(model, model.params_type(k=K_REF))
    lines = []
    w = lines.append

    # 1. fixed points at k = 20 kN/m and E = 820 J over the touchdown angle
    gam_list = np.arange(12.0, 27.0, 2.0 if args.quick else 1.0)
    rows = []
    for gd in gam_list:
        for fp in fixed_points(P20, gd * DEG, E_SYS):
            if is_symmetric(fp):
                rows.append((gd, fp))
    # 2. the stable case in detail
    k_s, g_s = STABLE_CASE
    Ps = ReturnMap(model, model.params_type(k=k_s))
    Pe = ReturnMap(model, model.params_type(k=k_s), compiled=False)
    (fp_s,) = [fp for fp in fixed_points(Ps, g_s * DEG, E_SYS) if fp.stride.label == "walking"][:1]
    x, u = fp_s.state, fp_s.touchdown
    h = 1e-6
    A_fd = np.column_stack([(Ps(x + h * e, u) - Ps(x - h * e, u)) / (2 * h) for e in np.eye(3)])
    fd_err = float(np.abs(A_fd - fp_s.stride.A).max())
    se = Pe.evaluate(x, u)
    ce_err = float(max(np.abs(se.next - fp_s.stride.next).max(), np.abs(se.A - fp_s.stride.A).max()))
    tr = Pe.trajectory(x, u, n=2000)
    ymin, ymax = float(tr.q[:, 1].min()), float(tr.q[:, 1].max())
    corr = float(np.corrcoef(0.5 * Pe.params.m * tr.qd[:, 0] ** 2, Pe.params.m * Pe.params.g * tr.q[:, 1])[0, 1])
    dsup = fp_s.stride.event_times["left_liftoff"] - fp_s.stride.event_times["right_touchdown"]
    # the example walking set of the reimplementation atharvasunder/GeyerEA06 (main.m)
    P_ex = ReturnMap(model, model.params_type(k=K_EX))
    ex = [fp for fp in fixed_points(P_ex, G_EX * DEG, E_EX, n_scan=400) if fp.stride.label == "walking"
          and is_symmetric(fp)]
    if ex:
        ex_text = ("Our map there: " + "; ".join(
            f"a symmetric walking fixed point y = {fp.state[0]:.5f} m, ẋ = {fp.state[1]:.5f} m/s at vertical, "
            f"spectral radius {fp.stability.spectral_radius:.4f} ({fp.stability.verdict})" for fp in ex) + ".")
    else:
        ex_text = "Our map has no symmetric walking fixed point there."
    # 3. the region
    if args.quick:
        gammas, ks = np.arange(12.0, 31.0, 3.0) * DEG, np.arange(8000.0, 32001.0, 8000.0)
    else:
        gammas, ks = np.arange(6.0, 36.01, 0.5) * DEG, np.arange(3000.0, 40001.0, 1000.0)
    t1 = time.perf_counter()
    code, rho, n_eval = region(model, gammas, ks, E_SYS)
    t_region = time.perf_counter() - t1
    args.figures.mkdir(parents=True, exist_ok=True)
    plot_region(args.figures / "region.png", gammas, ks, code, rho, E_SYS)
    plot_stride(args.figures / "stride.png", Pe, fp_s)
    stable = np.argwhere(code == 2)
    a_st = 90 - np.degrees(gammas[stable[:, 1]]) if len(stable) else np.array([np.nan])
    k_st = ks[stable[:, 0]] if len(stable) else np.array([np.nan])
    k20 = int(np.argmin(np.abs(ks - K_REF)))
    a20 = 90 - np.degrees(gammas[code[k20] == 2]) if (code[k20] == 2).any() else np.array([np.nan])
    best = np.unravel_index(np.nanargmin(np.where(code == 2, rho, np.nan)), rho.shape) if len(stable) else None

    rel = lambda p: Path(p).resolve().relative_to(ROOT) if Path(p).resolve().is_relative_to(ROOT) else Path(p)  # noqa: E731
    figrel = lambda name: Path(__import__("os").path.relpath(args.figures / name, args.out.parent))  # noqa: E731
    w("# The bipedal spring-mass walker (Geyer, Seyfarth & Blickhan 2006)")
    w("")
    w(f"*Generated by `make walker` (`docs/make_walker.py`{' --quick' if args.quick else ''}); every number below "
      f"is computed by that script. Do not edit by hand.*")
    w("")
    w("The example template `examples/templates/biped_walk.py` is the model of Geyer, "
      "Seyfarth & Blickhan, *Compliant leg behaviour explains basic dynamics of walking and running*, "
      "Proc. R. Soc. B 273:2861–2867 (2006), written only with the public API (`stridemap.derive`): a point "
      "mass m on two massless springs (l0, k); a swing leg is held at its touchdown angle γ_td (from the "
      "vertical; the paper's angle of attack is α0 = 90° − γ_td) and touches down when y = l0 cos γ_td; a "
      "stance leg lifts off at l = l0 and swings forward to γ_td again (`cycle=True`). The Poincaré section "
      "is vertical orientation of the single stance leg (`Section(\"vertical\", leg=\"left\")`), the state "
      "there x = (y, ẋ, ẏ), the input u = (γ_td) shared by both legs; one stride is one step — right "
      "touchdown, double support, left lift-off, right vertical — then the swap left ↔ right "
      "(`relabel`). Where the left leg lifts off before the right one touches down the map follows the "
      "flight and reports the sequence `running`.")
    w("")
    w("```console")
    for argv in (("map", "biped_walk", "--state", "0.97,1.116,0", "--touchdown-deg", "21"),
                 ("solve", "biped_walk", "--touchdown-deg", f"{g_s:g}", "--guess", "0.976,1.11,0", "--pin",
                  f"energy={E_SYS:g}", "--param", f"k={k_s:g}")):
        w("$ stridemap " + " ".join(argv))
        w(cli(*[str(MODEL) if a == "biped_walk" else a for a in argv]))
    w("```")
    w("")
    w("(run by path here; after the set-up of the README the name `biped_walk` works the same.) "
      "The map conserves energy, so A has the eigenvalue 1 (the energy level, removed by "
      "`stability.analyse` as for the SLIP); the other two decide stability.")
    w("")
    w(f"## Walking fixed points at E = {E_SYS:g} J, k = {K_REF / 1000:g} kN/m")
    w("")
    w("Symmetric fixed points (ẏ = 0 at vertical) for each touchdown angle; more than one per angle "
      "where the scan in y found several.")
    w("")
    w("| γ_td [deg] | α0 [deg] | y [m] | ẋ [m/s] | sequence | step [m] | step time [s] | eigenvalues (besides 1) "
      "| ρ | verdict |")
    w("|---|---|---|---|---|---|---|---|---|---|")
    for gd, fp in rows:
        s = fp.stride
        w(f"| {gd:g} | {90 - gd:g} | {fp.state[0]:.4f} | {fp.state[1]:.4f} | {s.label} | {s.x_advance:.4f} | "
          f"{s.stride_time:.4f} | {fmt_ev(fp.stability.eigenvalues)} | {fp.stability.spectral_radius:.4f} | "
          f"{fp.stability.verdict} |")
    w("")
    w(f"## A stable walking fixed point: k = {k_s / 1000:g} kN/m, γ_td = {g_s:g}° (α0 = {90 - g_s:g}°), "
      f"E = {E_SYS:g} J")
    w("")
    st = fp_s.stability
    w(f"* state at vertical: y = {x[0]:.6f} m, ẋ = {x[1]:.6f} m/s, ẏ = {x[2]:.1e} m/s; lift-off angle "
      f"{np.degrees(fp_s.liftoff[0]):.6f}° (= −γ_td: the step is symmetric)")
    w(f"* step length {fp_s.stride.x_advance:.4f} m, step time {fp_s.stride.stride_time:.4f} s, mean speed "
      f"{fp_s.stride.x_advance / fp_s.stride.stride_time:.4f} m/s; double support {dsup:.4f} s")
    w(f"* eigenvalues of A: {', '.join(f'{z.real:.6f}{z.imag:+.6f}j' for z in st.eigenvalues)}; spectral radius "
      f"without the energy eigenvalue {st.spectral_radius:.6f}: **{st.verdict}**")
    w(f"* checks: A against central differences (h = 1e-6) max |ΔA| = {fd_err:.1e}; compiled DOP853 against "
      f"interpreted erk max difference in P and A {ce_err:.1e}; energy drift over the step "
      f"{fp_s.stride.energy_drift:.1e}")
    w("")
    w(f"![stride]({figrel('stride.png')})")
    w("")
    w("Two steps at this fixed point (the second is the map applied again after the swap): each leg's "
      "vertical ground reaction force over its whole stance has two humps, as in human walking, with the "
      "minimum at midstance, where the centre of mass is highest.")
    w("")
    w(f"## The region of stable walking at E = {E_SYS:g} J")
    w("")
    w(f"Grid: γ_td from {np.degrees(gammas[0]):g}° to {np.degrees(gammas[-1]):g}° in steps of "
      f"{np.degrees(gammas[1] - gammas[0]):g}°, k from {ks[0] / 1000:g} to {ks[-1] / 1000:g} kN/m in steps of "
      f"{(ks[1] - ks[0]) / 1000:g} kN/m ({code.size} cells, {n_eval} map evaluations, "
      f"{t_region:.0f} s). A cell is *stable walking* if one of its symmetric walking fixed points has "
      f"spectral radius < 1.")
    w("")
    w(f"![region]({figrel('region.png')})")
    w("")
    if len(stable):
        w(f"* stable walking in {len(stable)} of {code.size} cells: α0 from {a_st.min():g}° to {a_st.max():g}°, "
          f"k from {k_st.min() / 1000:g} to {k_st.max() / 1000:g} kN/m; the band runs diagonally — stiffer legs "
          f"need a steeper angle of attack.")
        w(f"* at k = {ks[k20] / 1000:g} kN/m: "
          + (f"stable walking for α0 = {a20.min():g}° to {a20.max():g}° ({len(a20)} cells)." if np.isfinite(a20).all()
             else "no stable walking cell."))
        w(f"* smallest spectral radius {rho[best]:.4f} at α0 = {90 - np.degrees(gammas[best[1]]):g}°, "
          f"k = {ks[best[0]] / 1000:g} kN/m.")
        rows_st = sorted(set(stable[:, 0]))
        n_asym = 0
        for r in range(rows_st[0], rows_st[-1] + 1):
            if r not in rows_st and np.isfinite(rho[r]).any():
                c = int(np.nanargmin(rho[r]))
                g_c = float(np.degrees(gammas[c]))
                fine = refine(model, ks[r], g_c, E_SYS, half=0.5 if not args.quick else 0.1,
                              step=0.02 if not args.quick else 0.05)
                sym = [(gd, fp.stability.spectral_radius) for gd, fps in fine for fp in fps if is_symmetric(fp)]
                asym = [(gd, fp.stability.spectral_radius) for gd, fps in fine for fp in fps if not is_symmetric(fp)]
                sym_st = [(gd, r_) for gd, r_ in sym if r_ < 1]
                asym_st = [(gd, r_) for gd, r_ in asym if r_ < 1]
                text = (f"* k = {ks[r] / 1000:g} kN/m has no stable cell on the grid (a gap in the band): its symmetric "
                        f"walking fixed points there have spectral radius ≥ {rho[r, c]:.4f} (smallest at "
                        f"α0 = {90 - g_c:g}°). A finer search (γ_td from {fine[0][0]:.2f}° to {fine[-1][0]:.2f}° in "
                        f"steps of {fine[1][0] - fine[0][0]:.2f}°) ")
                if sym_st:
                    lo, hi = min(g for g, _ in sym_st), max(g for g, _ in sym_st)
                    text += (f"finds stable symmetric walking for γ_td = {lo:.2f}° to {hi:.2f}° (α0 = {90 - hi:.2f}° to "
                             f"{90 - lo:.2f}°; {len(sym_st)} of its {len(fine)} angles), smallest spectral radius "
                             f"{min(r_ for _, r_ in sym_st):.4f}: the gap is the grid stepping over a window narrower "
                             f"than its {np.degrees(gammas[1] - gammas[0]):g}° step, not a hole in the band.")
                else:
                    text += (f"finds no stable symmetric walking either (smallest spectral radius "
                             f"{min((r_ for _, r_ in sym), default=float('inf')):.4f}).")
                n_asym += len(asym)
                if asym_st:
                    lo, hi = min(g for g, _ in asym_st), max(g for g, _ in asym_st)
                    text += (f" The same search also lands on asymmetric walking fixed points (ẏ ≠ 0 at vertical; "
                             f"not counted in the region), stable at {len(asym_st)} of these angles (γ_td = {lo:.2f}° to {hi:.2f}°, smallest "
                             f"spectral radius {min(r_ for _, r_ in asym_st):.4f}).")
                w(text)
    else:
        n_asym = 0
        w("* no stable walking cell on this grid.")
    w(f"* cells with stable symmetric running (a flight between lift-off and touchdown): {(code == 4).sum()}; "
      f"with unstable running only: {(code == 3).sum()}.")
    w("")
    w("## Compared with the published results")
    w("")
    w("**What the sources we could reach say.** We searched stored copies of the paper and of the work that "
      "restates it; none of the reachable text gives the digits of the published walking region, so the region "
      "above is *not* compared digit by digit, and its boundaries should be checked against the paper's Figs. 3 "
      "and 4 before they are quoted as a reproduction. What the sources do state:")
    w("")
    w("* Geyer, Seyfarth & Blickhan (2006), abstract (publications.ri.cmu.edu, *Compliant leg behaviour explains "
      "basic dynamics of walking and running*): \"Exploring the parameter space of this model, we further show "
      "that it not only combines the basic dynamics of walking and running in one mechanical system, but also "
      "reveals these gaits to be just two out of the many solutions to legged locomotion offered by compliant leg "
      "behaviour and accessed by energy or speed.\" No numbers of the walking region are in the abstract; of a "
      "scribd upload of the full text, the stored excerpt we could reach ends after the title block.")
    w("* Rummel, Blum, Maus, Rode & Seyfarth (2010), *Stable and robust walking with compliant legs*, ICRA 2010 "
      "(stored copy: slideblast.com): the same bipedal spring-mass model, its Fig. 1 marking touchdown (TD) and "
      "*vertical leg orientation (VLO)* — our section — and the abstract: \"We identified several types of "
      "walking patterns, e.g. symmetric and asymmetric walking\" and \"The aim of this study is the "
      "identification of a stiffness range which allows for stable walking\". The stiffness range itself is "
      "not in the reachable text." + (" Our finer searches at the gaps above, too, land on asymmetric walking fixed "
      "points (ẏ ≠ 0 at vertical) next to the symmetric ones." if n_asym else ""))
    w("* Rummel, Blum & Seyfarth (2010), *Robust and efficient walking with spring-like legs*, Bioinspir. "
      "Biomim. (manuscript, stored copy: studylib.net): its introduction calls the model \"The simplest model, "
      "which is able to represent such leg dynamics and centre of mass motion of human walking\" (Geyer et al. "
      "2006); no region digits in the reachable text.")
    w("* The independent MATLAB reimplementation github.com/atharvasunder/GeyerEA06 (read, not run; no results "
      "are stored in it): its Poincaré section is the apex of the centre of mass (ẏ = 0, falling) in single "
      "support, and its walking return map (`return_map_walking.m`) maps (x − x_toe, y) at the apex on the "
      "energy level — a 2-D map, like ours on the energy level, not a 1-D map of the apex height alone. Its "
      "walking-domain scan (`parameter_domain_calculation.m`: k from 0 to 50 kN/m, α0 from 50° to 80°, E from "
      "770 to 870 J, cross-section at E = 816 ± 15 J in `plot_domains.m`) counts a parameter set as walking if "
      "a start with ẏ = 0 survives 60 steps (\"we assume it is stable\"), not by eigenvalues. Its example "
      f"walking set (`main.m`): k = {K_EX:.2f} N/m, α0 = {90 - G_EX:g}°, E = {E_EX:g} J, started at vertical "
      "with y = 0.965 m, ẏ = 0. " + ex_text)
    w("")
    w("A section at the single-support apex (the reimplementation's; the brief of this work names it as the "
      "paper's, which we could not check in its text) and ours at vertical leg "
      "orientation cut the same periodic orbits, so a fixed point's eigenvalues (besides the energy eigenvalue "
      "1) are the same on either section; a 1-D map of the apex height alone would see only one of them, which "
      "is why we report the full map. Which section, and whether a 1-D or the 2-D map, the paper's Figs. 3/4 "
      "used we could not read.")
    w("")
    w("What the abstract states, and what this model gives at the stable fixed point above "
      f"(k = {k_s / 1000:g} kN/m, α0 = {90 - g_s:g}°):")
    w("")
    w(f"* *double support as an essential part of walking*: {dsup:.3f} s of the {fp_s.stride.stride_time:.3f} s "
      f"step ({100 * dsup / fp_s.stride.stride_time:.0f} %) is double support;")
    w(f"* *a small vertical oscillation of the body*: the centre of mass moves between {ymin:.4f} m and "
      f"{ymax:.4f} m ({1000 * (ymax - ymin):.1f} mm peak to peak, highest at midstance);")
    w(f"* *out-of-phase changes in forward kinetic and gravitational potential energies*: over the step the "
      f"correlation of ½mẋ² with mgy is {corr:.3f} (−1: exactly out of phase);")
    w(f"* *walking and running in one mechanical system*: the same map reports `walking` and `running` strides "
      f"(tests/examples/test_walker.py evaluates both; on this grid at E = {E_SYS:g} J, {(code == 4).sum()} cells have a "
      f"stable symmetric running fixed point).")
    w("")
    w("Differences to keep in mind: we search only symmetric fixed points (ẏ = 0 at vertical), so asymmetric "
      "walking solutions are not in the map; a cell counts as stable if any of its fixed points is; the "
      "swing leg has no ground-clearance condition (it touches down when y falls to l0 cos γ_td, also right "
      "after its own lift-off if the body descends); and the grid resolution limits the boundaries to one cell.")
    w("")
    w(f"*Total generation time {time.perf_counter() - t0:.0f} s.*")
    write_atomic(args.out, "\n".join(lines) + "\n")
    print(f"wrote {rel(args.out)} and {rel(args.figures)}/ in {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    sys.exit(main())
