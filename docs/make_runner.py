"""Write docs/runner.md and its figure: the bipedal spring-mass runner against Seyfarth et al. (2002).

Usage::

    python docs/make_runner.py                                   # the document (`make runner`)
    python docs/make_runner.py --quick --out /tmp/r.md --figures /tmp/fig   # a coarse grid (the test)

The model is the example template ``examples/templates/biped_run.py`` (registered as ``biped_run``
by the examples package; loaded here by path so that the script runs from a checkout too): two
alternating massless spring legs on a point mass, the flight apex as the section with the right
leg stepping next, the legs swapped at the end of a stride. Every number in the document is
computed here with the compiled map and the template's defaults (m = 80 kg, l0 = 1 m,
g = 9.81 m/s²; k and the angle as stated). Fixed points are found by a scan in the apex height y
for a sign change of y' − y, then Newton with the energy (or the speed) pinned
(``fixedpoint.fixed_touchdown``); the stability verdict is the spectral radius of A without the
energy eigenvalue. tests/oracles/test_runner_peer.py checks the map, A and B with an independent
scipy implementation of the model.
"""
from __future__ import annotations

import argparse
import contextlib
import functools
import io
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

from stridemap import ReturnMap, get_model  # noqa: E402
from stridemap.cli.app import main as cli_main  # noqa: E402
from stridemap.errors import StrideError  # noqa: E402
from stridemap.solvers.fixedpoint import fixed_touchdown  # noqa: E402
from stridemap.solvers.newton import NoConvergenceError  # noqa: E402
from stridemap.util.atomic import write_atomic as _write_atomic  # noqa: E402

write_atomic = functools.partial(_write_atomic, parents=True)

DEG = math.pi / 180
MODEL = ROOT / "examples" / "generated" / "biped_run.py"
TEMPLATE = ROOT / "examples" / "templates" / "biped_run.py"
V_REF = 5.0            # Seyfarth et al. (2002): the running speed of their stable window [m/s]
Y_REF = 1.0            # the apex height that, with V_REF, sets their system energy [m]
SPEEDS = (3.0, 3.5, 4.0, 5.0, 6.0, 7.0)   # the speed study (energy-pinned, coarse grid)
K_FINE = 20000.0       # the stiffness of the finer search in the angle of attack [N/m]


def apex_speed(P, y, E):
    """ẋ at a flight apex of height y on the energy level E (None above the level)."""
    p = P.params
    v2 = 2 * (E - p.m * p.g * y) / p.m
    return math.sqrt(v2) if v2 > 0 else None


def fixed_points(P, gamma, *, E=None, speed=None, n_scan=16):
    """The running fixed points at touchdown angle gamma on the energy level E or at apex speed
    ``speed``: a scan in y for a sign change of y' − y, then Newton with the pin; distinct ones."""
    p = P.params
    y_td = p.l0 * math.cos(gamma)
    y_hi = y_td + 1.0 if E is None else min(y_td + 1.0, E / (p.m * p.g) - 1e-3)
    if y_hi <= y_td + 2e-3:
        return []
    ys = np.linspace(y_td + 1e-3, y_hi, n_scan)
    xs = [(y, speed if E is None else apex_speed(P, y, E)) for y in ys]
    r = []
    for y, v in xs:
        try:
            r.append(P.evaluate([y, v], [gamma], jacobian=False).next[0] - y)
        except (StrideError, ValueError):
            r.append(math.nan)
    out = []
    pin = ("energy", E) if E is not None else ("xdot", speed)
    for a in range(len(ys) - 1):
        if not (np.isfinite(r[a]) and np.isfinite(r[a + 1])) or r[a] * r[a + 1] > 0:
            continue
        y0 = ys[a] - r[a] * (ys[a + 1] - ys[a]) / (r[a + 1] - r[a])
        guess = [y0, speed if E is None else apex_speed(P, y0, E)]
        try:
            fp = fixed_touchdown(P, [gamma], guess, pin=pin)
        except (StrideError, NoConvergenceError, ValueError):
            continue
        if fp.stride.sequence == ("right_touchdown", "right_liftoff", "apex") and not any(
                abs(fp.state[0] - q.state[0]) < 1e-7 for q in out):
            out.append(fp)
    return out


def region(model, alphas, ks, *, E=None, speed=None):
    """Per (k, α0) cell: 0 no running fixed point, 1 unstable ones only, 2 a stable one; the
    smallest spectral radius; the stable fixed points; map evaluations."""
    code = np.zeros((len(ks), len(alphas)), int)
    rho = np.full((len(ks), len(alphas)), np.nan)
    stable, n_eval = {}, 0
    for a, k in enumerate(ks):
        P = ReturnMap(model, model.params_type(k=float(k)))
        for b, al in enumerate(alphas):
            fps = fixed_points(P, (90.0 - al) * DEG, E=E, speed=speed)
            if fps:
                best = min(fps, key=lambda f: f.stability.spectral_radius)
                rho[a, b] = best.stability.spectral_radius
                code[a, b] = 2 if best.stability.stable else 1
                if code[a, b] == 2:
                    stable[(a, b)] = best
            n_eval += P.n_evaluations
            P.n_evaluations = 0
    return code, rho, stable, n_eval


def max_leg_force(model, k, fp):
    """The largest leg force k (l0 − l) over the stance of the fixed point's stride [N] (dense output)."""
    P = ReturnMap(model, model.params_type(k=float(k)))
    tr = P.trajectory(fp.state, fp.touchdown, n=2001)
    return float(k * (P.params.l0 - tr.leg_length[:, 1].min()))


def _save(fig, path):
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    write_atomic(path, buf.getvalue())


def plot_region(path, alphas, ks, regions, labels):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, len(regions), figsize=(5.2 * len(regions), 4.2), sharey=True)
    for ax, (code, rho), title in zip(np.atleast_1d(axes), regions, labels):
        shown = np.where(code == 2, rho, np.nan)
        im = ax.pcolormesh(alphas, np.asarray(ks) / 1000, shown, shading="nearest", cmap="viridis", vmin=0, vmax=1)
        ax.contour(alphas, np.asarray(ks) / 1000, (code >= 1).astype(float), levels=[0.5], colors="0.4",
                   linewidths=0.8)
        ax.set_xlabel("angle of attack α0 [deg] (= 90° − γ_td)")
        ax.set_title(title, fontsize=10)
    np.atleast_1d(axes)[0].set_ylabel("leg stiffness k [kN/m]")
    fig.colorbar(im, ax=axes, label="spectral radius of the stable fixed point")
    _save(fig, path)
    plt.close(fig)


def capture(argv):
    """The text a command prints (stdout), with the command's exit status."""
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        code = cli_main(list(argv))
    return code, out.getvalue().rstrip()


def band(code, ks, b):
    """The stable stiffness range [N/m] of column b: (k_min, k_max, gaps) or None."""
    rows = np.flatnonzero(code[:, b] == 2)
    if rows.size == 0:
        return None
    gaps = int((np.diff(rows) > 1).sum())
    return ks[rows[0]], ks[rows[-1]], gaps


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "runner.md")
    ap.add_argument("--figures", type=Path, default=ROOT / "docs" / "figures" / "runner")
    ap.add_argument("--quick", action="store_true", help="a coarse grid (for the test)")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    model = get_model(MODEL)
    slip = get_model("slip")
    p = model.params_type()
    E_ref = p.m * p.g * Y_REF + 0.5 * p.m * V_REF ** 2
    if args.quick:
        alphas, ks = np.arange(64.0, 76.1, 3.0), np.arange(10000.0, 40001.0, 10000.0)
        alphas_s, ks_s, speeds = alphas, ks, (4.0, 6.0)
        alphas_f = np.arange(66.0, 70.01, 1.0)
    else:
        alphas, ks = np.arange(50.0, 80.01, 0.5), np.arange(2000.0, 60001.0, 1000.0)
        alphas_s, ks_s, speeds = np.arange(50.0, 80.01, 1.0), np.arange(2000.0, 60001.0, 4000.0), SPEEDS
        alphas_f = np.arange(64.0, 72.001, 0.1)
    code_e, rho_e, stable_e, n_e = region(model, alphas, ks, E=E_ref)
    code_v, rho_v, stable_v, n_v = region(model, alphas, ks, speed=V_REF)
    code_f = region(model, alphas_f, [K_FINE], E=E_ref)[0][0]
    fine = alphas_f[code_f == 2]
    t_region = time.perf_counter() - t0

    # the runner is the one-legged SLIP's map: each stable fixed point is the SLIP's, with its eigenvalues
    d_fix, d_rho = 0.0, 0.0
    for (a, b), fp in stable_e.items():
        P = ReturnMap(slip, slip.params_type(k=float(ks[a]), m=p.m, l0=p.l0))
        s = P.evaluate(fp.state, fp.touchdown)
        d_fix = max(d_fix, float(np.abs(s.next - fp.state).max()))
        lam = np.linalg.eigvals(s.A)
        other = lam[np.argmax(np.abs(lam - 1))]
        d_rho = max(d_rho, abs(abs(other) - fp.stability.spectral_radius))

    # every stable fixed point is symmetric in time: the lift-off angle is minus the touchdown angle
    sym = max([abs(fp.stride.liftoff[1] + fp.touchdown[0]) for fp in list(stable_e.values()) + list(stable_v.values())]
              or [math.nan])

    # the largest leg force along the stable band (energy-pinned), at each angle's k_min, middle and k_max
    forces = []
    for b, al in enumerate(alphas):
        bd = band(code_e, ks, b)
        if bd is None:
            continue
        rows = np.flatnonzero(code_e[:, b] == 2)
        for a in sorted({rows[0], rows[len(rows) // 2], rows[-1]}):
            forces.append((al, ks[a], max_leg_force(model, ks[a], stable_e[(a, b)])))
    F = np.array([f[2] for f in forces]) if forces else np.array([math.nan])

    # the speed study: stable cells on the energy level of each speed at y = 1 m (coarse grid)
    speed_rows = []
    for v in speeds:
        E_v = p.m * p.g * Y_REF + 0.5 * p.m * v ** 2
        c, r, st, _ = region(model, alphas_s, ks_s, E=E_v)
        cols = [b for b in range(len(alphas_s)) if (c[:, b] == 2).any()]
        speed_rows.append((v, E_v, int((c == 2).sum()), c.size,
                           (alphas_s[cols[0]], alphas_s[cols[-1]]) if cols else None))

    args.figures.mkdir(parents=True, exist_ok=True)
    plot_region(args.figures / "region.png", alphas, ks, [(code_e, rho_e), (code_v, rho_v)],
                [f"energy pinned: E = {E_ref:.1f} J (5 m/s at y = 1 m)", "speed pinned: ẋ = 5 m/s at the apex"])
    wall = time.perf_counter() - t0
    figrel = lambda name: Path(os.path.relpath(args.figures / name, args.out.parent))  # noqa: E731

    # the commands a new user runs
    derive_help = "stridemap derive examples/templates/biped_run.py --out examples/generated"
    code_s, solve_out = capture(["solve", str(MODEL), "--touchdown-deg", "22", "--guess", "1.0,5", "--pin",
                                 "xdot=5"])
    code_m, map_out = capture(["map", str(MODEL), "--state", "1,5", "--touchdown-deg", "22"])
    rel = lambda s: s.replace(str(ROOT) + os.sep, "")  # noqa: E731

    def stable_summary(code, name):
        cols = [b for b in range(len(alphas)) if (code[:, b] == 2).any()]
        if not cols:
            return f"* {name}: no stable cell on the grid."
        rows = np.flatnonzero((code == 2).any(axis=1))
        return (f"* {name}: {int((code == 2).sum())} stable cells of {code.size}; angles of attack "
                f"α0 = {alphas[cols[0]]:.1f}° to {alphas[cols[-1]]:.1f}°, stiffness k = {ks[rows[0]] / 1000:.0f} "
                f"to {ks[rows[-1]] / 1000:.0f} kN/m (over all angles).")

    lines = [
        "# The bipedal spring-mass runner and the SLIP's stable window at 5 m/s",
        "",
        "Generated by `docs/make_runner.py` (`make runner`); every number below is computed by it with the",
        "compiled map of the example template `examples/templates/biped_run.py` (registered as `biped_run`",
        "by the examples package) at m = 80 kg, l0 = 1 m, g = 9.81 m/s², b = 0.",
        "",
        "## The model",
        "",
        "Two massless spring legs on a point mass take turns. The section is the flight apex, written",
        "`Section(\"apex\", next_leg=\"right\")` with `cycle=True` and `relabel={\"left\": \"right\", \"right\": \"left\"}`:",
        "one stride is one step of the right leg (touchdown, stance, lift-off, the next apex), then the",
        "legs are swapped, so the left leg steps next. The left leg lifted off before the section; it",
        "waits until the right leg has touched down and then swings forward to its touchdown angle. One",
        "touchdown angle serves both legs (`shared_touchdown=True`); the angle of attack of Seyfarth et",
        "al. is α0 = 90° − γ_td. A fixed point of this map is a run in which both legs make the same step",
        "(period 1 in the relabelled sense); the apex state is (y, ẋ).",
        "",
        "A new user derives the template file and solves the generated module by path:",
        "",
        "```console",
        f"$ {derive_help}",
        "$ stridemap map examples/generated/biped_run.py --state 1,5 --touchdown-deg 22",
        rel(map_out),
        "$ stridemap solve examples/generated/biped_run.py --touchdown-deg 22 --guess 1.0,5 --pin xdot=5",
        rel(solve_out),
        "```",
        "",
        "One step of the runner is one stride of the built-in one-legged `slip` at the same parameters:",
        f"at each stable fixed point of the region below the SLIP's map returns the state to "
        f"{d_fix:.1e} and its",
        f"eigenvalue agrees to {d_rho:.1e}. The map, A and B agree with an independent scipy",
        "implementation (tests/oracles/test_runner_peer.py: the next apex to a few 1e-12, A and B to",
        "finite differences of it). Every stable fixed point below is symmetric in time: its lift-off",
        f"angle is minus its touchdown angle to {sym:.1e} rad.",
        "",
        "## The stable region at 5 m/s",
        "",
        f"Grid: α0 from {alphas[0]:.0f}° to {alphas[-1]:.0f}° in steps of {alphas[1] - alphas[0]:.1f}°, k from "
        f"{ks[0] / 1000:.0f} to {ks[-1] / 1000:.0f} kN/m in steps of {(ks[1] - ks[0]) / 1000:g} kN/m "
        f"({len(alphas) * len(ks)} cells, two pins, {n_e + n_v} map evaluations, {t_region:.0f} s).",
        "A cell is *stable running* if one of its running fixed points has spectral radius < 1 (the",
        "eigenvalue of A other than the energy eigenvalue 1; on the energy level the map is the",
        "one-dimensional apex-height map of the paper, and this eigenvalue is its slope).",
        "",
        "Two readings of \"at 5 m/s\":",
        "",
        f"* **energy pinned** (the paper's): the system energy of a runner at apex height y = {Y_REF:g} m and",
        f"  ẋ = {V_REF:g} m/s, E = m g y + ½ m ẋ² = {E_ref:.1f} J; the fixed points lie on this energy level",
        "  (their apex speed is near, not at, 5 m/s);",
        "* **speed pinned**: the fixed point's apex speed is ẋ = 5 m/s (its energy varies over the grid).",
        "",
        stable_summary(code_e, "energy pinned"),
        stable_summary(code_v, "speed pinned"),
        "",
        f"![stable running at 5 m/s]({figrel('region.png')})",
        "",
        "Colour: the spectral radius of the stable fixed point; grey line: the border of the cells that",
        "have a running fixed point at all (stable or not).",
        "",
        "The stable stiffness range at each angle of attack (energy pinned):",
        "",
        "| α0 [deg] | γ_td [deg] | k_min [kN/m] | k_max [kN/m] | smallest spectral radius | largest leg force "
        "[body weights] at k_min, middle, k_max |",
        "|---:|---:|---:|---:|---:|---|",
    ]
    by_angle = {}
    for al, k, f in forces:
        by_angle.setdefault(al, []).append(f / (p.m * p.g))
    for b, al in enumerate(alphas):
        bd = band(code_e, ks, b)
        if bd is None or (not args.quick and round(al * 2) % 2):   # whole degrees in the table
            continue
        note = f" ({bd[2]} gap{'s' if bd[2] > 1 else ''})" if bd[2] else ""
        lines.append(f"| {al:.1f} | {90 - al:.1f} | {bd[0] / 1000:g} | {bd[1] / 1000:g}{note} | "
                     f"{np.nanmin(np.where(code_e[:, b] == 2, rho_e[:, b], np.nan)):.4f} | "
                     f"{', '.join(f'{v:.2f}' for v in by_angle[al])} |")
    lines += [
        "",
        f"At k = {K_FINE / 1000:g} kN/m, in steps of {alphas_f[1] - alphas_f[0]:.1f}° (energy pinned): "
        + ("no stable angle." if fine.size == 0 else
           f"stable for α0 = {fine[0]:.1f}° to {fine[-1]:.1f}° ({fine.size} of {alphas_f.size} angles)."),
        "",
        f"The largest leg force over the stance of the stable fixed points (at each angle's k_min, middle and"
        f" k_max, {len(forces)} fixed points): {np.nanmin(F):.0f} N to {np.nanmax(F):.0f} N, i.e. "
        f"{np.nanmin(F) / (p.m * p.g):.2f} to {np.nanmax(F) / (p.m * p.g):.2f} body weights.",
        "",
        "## Speed",
        "",
        "Stable cells on the energy level of each speed at y = 1 m (coarse grid: α0 in steps of "
        f"{alphas_s[1] - alphas_s[0]:.0f}°, k in steps of {(ks_s[1] - ks_s[0]) / 1000:.1f} kN/m):",
        "",
        "| speed [m/s] | E [J] | stable cells | of | α0 range of stable cells [deg] |",
        "|---:|---:|---:|---:|---|",
    ]
    for v, E_v, n_st, n_all, rng in speed_rows:
        lines.append(f"| {v:g} | {E_v:.1f} | {n_st} | {n_all} | "
                     f"{'—' if rng is None else f'{rng[0]:.0f} to {rng[1]:.0f}'} |")
    lines += comparison(alphas, ks, code_e, F, by_angle, speed_rows, fine)
    lines += ["", f"(Computed in {wall:.0f} s of wall time.)", ""]
    write_atomic(args.out, "\n".join(lines).encode())
    print(f"wrote {rel(str(args.out))} and {rel(str(args.figures))}/ in {wall:.0f} s")
    return 0 if code_s == code_m == 0 else 1


def comparison(alphas, ks, code, F, by_angle, speed_rows, fine):
    """The comparison with the source: what its reachable text says, what this run gives, why they may differ."""
    cols = [b for b in range(len(alphas)) if band(code, ks, b) is not None]
    if cols:
        b0, b1 = cols[0], cols[-1]
        k0, k1 = band(code, ks, b0), band(code, ks, b1)
        shift = (f"at α0 = {alphas[b0]:.1f}° stable for k = {k0[0] / 1000:.1f}–{k0[1] / 1000:.1f} kN/m, at "
                 f"α0 = {alphas[b1]:.1f}° for k = {k1[0] / 1000:.1f}–{k1[1] / 1000:.1f} kN/m; no stable cell outside "
                 f"α0 = {alphas[b0]:.1f}°–{alphas[b1]:.1f}°")
    else:
        shift = "no stable cell on the grid"
    window = "no stable angle" if fine.size == 0 else f"α0 = {fine[0]:.1f}° to {fine[-1]:.1f}°"
    counts = [(v, n) for v, _, n, _, _ in speed_rows]
    none_at = [v for v, n in counts if n == 0]
    some_at = [v for v, n in counts if n > 0]
    if some_at and none_at and max(none_at) < min(some_at):
        minimum = f"no stable cell at {', '.join(f'{v:g}' for v in none_at)} m/s, stable cells from {min(some_at):g} m/s"
    elif some_at and not none_at:
        minimum = f"stable cells at every speed of the table (from {min(some_at):g} m/s): the minimum is below it"
    else:
        minimum = "stable cells at " + (", ".join(f"{v:g}" for v in some_at) or "no speed") + " m/s"
    grows = all(n1 <= n2 for (_, n1), (_, n2) in zip(counts, counts[1:]))
    trend = ", ".join(f"{n} at {v:g} m/s" for v, n in counts)
    def spread(values):
        v = np.asarray(values)
        return (f"{v.min():.2f} to {v.max():.2f} body weights (±{50 * (v.max() - v.min()) / v.mean():.0f}% about "
                f"their mean, {v.size} angles)")
    full = [f for f in by_angle.values() if len(f) == 3]
    if full:
        force = (f"at the middle of the stable k range {spread([f[1] for f in full])}; at its soft edge "
                 f"{spread([f[0] for f in full])}; at its stiff edge {spread([f[2] for f in full])}")
    else:
        force = "too few stable cells per angle to say"
    return [
        "",
        "## Compared with Seyfarth, Geyer, Günther & Blickhan (2002)",
        "",
        "*A movement criterion for running*, J. Biomech. 35:649–655: the spring-mass model with a fixed",
        "angle of attack, m = 80 kg, l0 = 1 m, stability from the one-dimensional map of the apex height.",
        "The reachable text is the abstract (PubMed 11955504; the journal's first page); the figures with",
        "the stable window are not. What the abstract states, against this run:",
        "",
        "| the source | we get | why it may differ |",
        "|---|---|---|",
        "| \"for certain angles of attack, the system becomes self-stabilized if the leg stiffness was properly "
        f"adjusted\" | at 5 m/s (energy pinned) {shift} | the grid's steps bound the edges; where the band "
        "meets the grid's border it goes on beyond it |",
        f"| \"a minimum running speed was exceeded\" | {minimum} | the speed table's grid is coarse; the "
        "threshold is not located more finely |",
        "| \"running techniques fulfilling a stable movement pattern are characterized by an almost constant maximum "
        f"leg force\" | the largest leg force over the stance, at the angles whose stable k range spans three grid "
        f"rows: {force} | the band is narrow: its edges are a grid step apart |",
        "| \"with increasing speed, the leg adjustment becomes less critical\" | stable cells: "
        f"{trend} ({'growing with the speed' if grows else 'not monotonic in the speed'}) | a coarse grid |",
        "",
        "Remembered from the paper's figures, *not* checked against its text (marked as such): the stable",
        "region in the (α0, k) plane is a narrow band, flatter angles with softer legs; at k = 20 kN/m and",
        "5 m/s it is a window of a few degrees around α0 ≈ 68°; stable running needs about 3 m/s or more.",
        f"This run: the band of the table above; at k = {K_FINE / 1000:g} kN/m the window {window}; the "
        "speed table for the minimum speed. Where the two differ the remembered values are the weaker",
        "evidence. The paper fixes the energy by the initial apex height and speed of a simulated run (as",
        "the energy pin here does, at y = 1 m) and judges stability by the slope of the apex-height map",
        "(the eigenvalue used here); the speed pin is the other reading of \"at 5 m/s\" and gives the",
        "region of the right-hand panel (its summary above).",
    ]


if __name__ == "__main__":
    sys.exit(main())
