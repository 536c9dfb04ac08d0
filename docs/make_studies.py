"""Write docs/studies.md and docs/figures/studies/: the stability atlas and the parameter studies.

Usage::

    make studies                                       # = python docs/make_studies.py (≈ 15 min of CPU)
    python docs/make_studies.py --quick --out /tmp/s.md --figures /tmp/fig --work /tmp/w   # tiny grids (the test)

Every study is a sweep spec in ``docs/studies/*.toml``, run by the sweep engine
(:func:`stridemap.sweeps.engine.run_sweep`, a dask LocalCluster with one worker per usable core) into a
zarr store ``WORK/<study>-<spec hash>.zarr`` (default WORK: ``build/studies``, gitignored). A run
that is interrupted resumes with the same command and recomputes only the unfinished chunks; a
finished store is read, not recomputed; a changed spec gets a new store. ``--quick`` replaces
the axes by a few values and the family steps by coarse ones (same code paths, computed in this
process without dask). Every number in the document is computed from the stores here.
"""
from __future__ import annotations

import argparse
import functools
import io
import dataclasses
import json
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

from stridemap.sweeps.atlas import families_from_store, onset_speed, stable_area  # noqa: E402
from stridemap.core.params import Scout2Params  # noqa: E402
from stridemap.sweeps.engine import ERROR_CODES, open_store, run_sweep  # noqa: E402
from stridemap.sweeps.spec import Axis, SweepSpec, load_spec  # noqa: E402
from stridemap.util.atomic import write_atomic as _write_atomic  # noqa: E402

write_atomic = functools.partial(_write_atomic, parents=True)

DEG = math.pi / 180
STUDIES = ("atlas", "stiffness", "inertia", "pronk", "length")
K0 = Scout2Params().k_b
L0 = Scout2Params().L
J0 = Scout2Params().j
#: --quick: a few axis values and coarse family steps (same code paths)
QUICK_AXES = {
    "atlas": {"y": [0.32, 0.35, 0.38], "xdot": [3.5, 4.5]},
    "stiffness": {"k": [7040.0, 28160.0], "xdot": [3.5, 4.5]},
    "inertia": {"j": [0.742, 1.4], "xdot": [3.5, 4.5]},
    "pronk": {"j": [0.742, 1.4], "xdot": [3.5, 4.5]},
    "length": {"L": [0.276, 0.31], "xdot": [3.5, 4.5]},
}
QUICK_FAMILY = {"step": 0.15, "step_max": 0.3, "max_points": 80}
KIND_STYLE = {"fold": ("^", "#1f77b4", "fold (real λ through +1)"),
              "flip": ("s", "#d62728", "flip (real λ through −1)"),
              "neimark_sacker": ("o", "#111111", "Neimark–Sacker (complex pair)"),
              "interpolated": ("x", "#888888", "not located (interpolated)")}


# -- helpers -----------------------------------------------------------------------------------------

def quick_spec(spec: SweepSpec, name: str) -> SweepSpec:
    axes = tuple(Axis(a.name, tuple(float(v) for v in QUICK_AXES[name][a.name]), a.kind, a.line) for a in spec.axes)
    opts = dict(spec.options)
    if spec.task == "family":
        opts.update(QUICK_FAMILY)
    return dataclasses.replace(spec, axes=axes, options=tuple(sorted(opts.items())))


def axis(ds, name):
    return np.asarray(ds[name].values, float)


def fmt(v, nd=3, unit=""):
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "—"
    return f"{v:.{nd}f}{unit}"


def plt_():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    plt.rcParams.update({"font.size": 9, "axes.grid": True, "grid.alpha": 0.3})
    return plt


def save(fig, figdir: Path, name: str, dpi: int, written: list):
    path = figdir / f"{name}.png"
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, bbox_inches="tight")
    figdir.mkdir(parents=True, exist_ok=True)
    write_atomic(path, buf.getvalue())
    fig.clf()
    written.append(path)
    return path


def chunk_seconds(store: Path) -> float:
    """Sum of the workers' compute times recorded in the chunk markers [s]."""
    return float(sum(json.loads(p.read_text())["seconds"] for p in (store / ".sweep").glob("chunk-*.json")))


# -- running the sweeps ---------------------------------------------------------------------------------
def run_studies(args) -> dict:
    work = Path(args.work) / ("quick" if args.quick else "")
    work.mkdir(parents=True, exist_ok=True)
    runs = {}
    for name in STUDIES:
        spec = load_spec(ROOT / "docs" / "studies" / f"{name}.toml")
        if args.quick:
            spec = quick_spec(spec, name)
        store = work / f"{name}-{spec.digest()[:12]}.zarr"
        t = time.perf_counter()
        summary = run_sweep(spec, store, workers=args.workers, local=args.quick, progress=not args.quiet)
        wall = time.perf_counter() - t
        print(summary.text(), file=sys.stderr)
        runs[name] = {"spec": spec, "store": store, "summary": summary, "wall": wall,
                      "worker_seconds": chunk_seconds(store), "ds": open_store(store).load()}
    return runs


# -- analysis -----------------------------------------------------------------------------------------------
def family_table(ds, fams, outer: str):
    """Per value of the outer axis: speeds, stable lengths [rad/s], rho_min, onset, area, counts."""
    xd = axis(ds, "xdot")
    out = []
    for i, val in enumerate(axis(ds, outer)):
        row = fams[i]
        lengths = np.array([f.stable_length if f is not None else 0.0 for f in row])
        rmin = np.array([f.rho_min if f is not None else np.nan for f in row])
        kinds = {}
        for f in row:
            for b in (f.boundaries if f is not None else ()):
                kinds[b.kind] = kinds.get(b.kind, 0) + 1
        stable_speeds = xd[lengths > 0]
        best = int(np.nanargmin(rmin)) if np.isfinite(rmin).any() else None
        out.append({
            "value": float(val), "xdot": xd, "lengths": lengths, "rho_min": rmin,
            "onset": onset_speed(xd, rmin), "area_rad": stable_area(xd, lengths),
            "area_deg": stable_area(xd, lengths) / DEG, "kinds": kinds,
            "failed": int(sum(f is None for f in row)), "folded": int(sum(f is not None and f.folded for f in row)),
            "unlocated": int(sum(f.unlocated for f in row if f is not None)),
            "stable_speeds": (float(stable_speeds.min()), float(stable_speeds.max())) if stable_speeds.size else None,
            "best": (float(xd[best]), float(rmin[best]), float(row[best].thetadot_rho_min)) if best is not None
            else None,
            "n": len(row),
        })
    return out


def small_pitch_max(ds, outer, low=15 * DEG, window=300 * DEG):
    """Per outer value: (families whose largest ρ over θ̇ ≤ ``window`` lies at θ̇ ≤ ``low``,
    families whose largest ρ over the whole main branch lies above ``window``, families) — the
    thesis's "largest eigenvalue at small pitch rates" (Figs. 4.6-4.8 show θ̇ up to ≈ 300 °/s)."""
    from stridemap.sweeps.atlas import main_branch
    th = ds.apex.sel(state="thetadot").transpose(outer, "xdot", "point").values
    rho = ds.spectral_radius.transpose(outer, "xdot", "point").values
    code = ds.error_code.transpose(outer, "xdot").values
    res = []
    for i in range(th.shape[0]):
        k = hi = tot = 0
        for j in range(th.shape[1]):
            if code[i, j] != 0:
                continue
            n = main_branch(th[i, j])
            t, r = th[i, j, :n], rho[i, j, :n]
            m = t <= window
            if m.sum() < 2:
                continue
            tot += 1
            k += int(t[m][np.argmax(r[m])] <= low)
            hi += int(t[np.argmax(r)] > window)
        res.append((k, hi, tot))
    return res


def errors_of(ds) -> dict:
    codes = ds.error_code.values.ravel()
    return {ERROR_CODES[c]: int((codes == c).sum()) for c in np.unique(codes) if c > 0}


# -- figures --------------------------------------------------------------------------------------------------
def atlas_figure(ds, fams, table, figdir, dpi, written, quick):
    plt = plt_()
    from matplotlib.colors import LogNorm
    ys, xd = axis(ds, "y"), axis(ds, "xdot")
    th = ds.apex.sel(state="thetadot").transpose("y", "xdot", "point").values
    rho = ds.spectral_radius.transpose("y", "xdot", "point").values
    grid = np.arange(0.0, 600.0 + 1e-9, 2.0 if quick else 0.5)
    fig, axs = plt.subplots(1, ys.size, figsize=(5.0 * ys.size, 4.4), sharey=True)
    axs = np.atleast_1d(axs)
    pc = None
    for a, (i, y) in zip(axs, enumerate(ys)):
        Z = np.full((grid.size, xd.size), np.nan)
        for k in range(xd.size):
            f = fams[i, k]
            if f is None or f.n_main < 2:
                continue
            t, r = th[i, k, :f.n_main] / DEG, rho[i, k, :f.n_main]
            m = (grid >= t[0]) & (grid <= t[-1])
            Z[m, k] = np.exp(np.interp(grid[m], t, np.log(r)))
        pc = a.pcolormesh(xd, grid, Z, shading="nearest", cmap="RdYlGn_r", norm=LogNorm(vmin=0.25, vmax=4),
                          rasterized=True)
        seen = set()
        for kind, (mk, col, label) in KIND_STYLE.items():
            pts = [(xd[k], b.thetadot / DEG) for k in range(xd.size) if fams[i, k] is not None
                   for b in fams[i, k].boundaries if b.kind == kind]
            if pts:
                p = np.array(pts)
                a.plot(p[:, 0], p[:, 1], mk, color=col, ms=3.2 if not quick else 5, mfc="none" if kind != "fold"
                       else col, mew=0.9, label=label if kind not in seen else None, ls="none")
                seen.add(kind)
        on = table[i]["onset"]
        if math.isfinite(on):
            a.axvline(on, color="k", ls=":", lw=1.0, label=f"onset ẋ = {on:.3f} m/s")
        a.set_title(f"y = {y:g} m: stable area {table[i]['area_deg']:.0f} (m/s)(°/s)")
        a.set_xlabel("forward speed ẋ [m/s]")
        a.set_xlim(xd[0] - 0.05, xd[-1] + 0.05)
        a.set_ylim(0, 600)
        a.legend(fontsize=6.5, loc="upper left", framealpha=0.85)
    axs[0].set_ylabel("apex pitch rate θ̇ [°/s]")
    fig.colorbar(pc, ax=list(axs), label="spectral radius ρ (log scale; green: ρ < 1, stable)", extend="both")
    fig.suptitle(f"Stability atlas of the symmetric bound: {xd.size} families per height, "
                 f"boundaries located exactly along each family")
    return save(fig, figdir, "atlas", dpi, written)


def param_figure(name, ds, fams, table, label, scale, unit, figdir, dpi, written):
    """(a) the stability boundaries in (ẋ, θ̇) per parameter value, (b) onset, (c) area."""
    plt = plt_()
    xd = axis(ds, "xdot")
    vals = np.array([r["value"] for r in table]) / scale
    fig, axs = plt.subplots(1, 3, figsize=(14, 4.0))
    cmap = plt.get_cmap("viridis")
    for i, r in enumerate(table):
        col = cmap(i / max(1, len(table) - 1))
        pts = [(xd[k], b.thetadot / DEG) for k in range(xd.size) if fams[i, k] is not None
               for b in fams[i, k].boundaries]
        if pts:
            p = np.array(pts)
            axs[0].plot(p[:, 0], p[:, 1], ".", color=col, ms=3)
        axs[0].plot([], [], "o", color=col, ms=4, label=f"{label} = {vals[i]:g}{unit}")
    axs[0].set(xlabel="forward speed ẋ [m/s]", ylabel="pitch rate θ̇ [°/s] of a boundary (ρ = 1)",
               title="stability boundaries (exact crossings)", ylim=(0, 600))
    axs[0].legend(fontsize=6, ncol=2, loc="upper left")
    on = np.array([r["onset"] for r in table])
    axs[1].plot(vals, on, "o-")
    axs[1].set(xlabel=f"{label}{unit}", ylabel="onset speed of passive stability [m/s]",
               title="lowest stable speed (nan: none ≤ 5 m/s)")
    area = np.array([r["area_deg"] for r in table])
    axs[2].plot(vals, area, "o-", color="C2")
    axs[2].set(xlabel=f"{label}{unit}", ylabel="stable area [(m/s)(°/s)]",
               title="area of {ρ < 1} in ẋ ∈ [1, 5] m/s × θ̇ ∈ [0, 600] °/s")
    fig.suptitle(f"{name}: y = 0.35 m")
    fig.tight_layout()
    return save(fig, figdir, name, dpi, written)


def pronk_figure(pr, table_j, figdir, dpi, written):
    plt = plt_()
    js, xd = pr["j"], pr["xdot"]
    fig, axs = plt.subplots(1, 2, figsize=(12, 4.2))
    picks = sorted({0, int(np.argmin(abs(js - J0))), int(np.argmin(abs(js - 1.0))), js.size - 1})
    for n, i in enumerate(picks):
        col = f"C{n}"
        axs[0].semilogy(xd, pr["rho_pronk"][i], "--", color=col, lw=1.4, label=f"pronk, j = {js[i]:g}")
        axs[0].semilogy(xd, pr["rho_bound"][i], "-", color=col, lw=1.6, label=f"best bound, j = {js[i]:g}")
    axs[0].axhline(1.0, color="k", lw=0.8)
    axs[0].set(xlabel="forward speed ẋ [m/s]", ylabel="spectral radius ρ",
               title="pronk (θ̇ = 0) against the most stable bound at each speed")
    axs[0].legend(fontsize=6.5, ncol=2)
    ratio = np.log10(pr["rho_pronk"] / pr["rho_bound"])
    lim = max(0.1, float(np.nanmax(np.abs(ratio))))
    pc = axs[1].pcolormesh(xd, js, ratio, shading="nearest", cmap="PuOr_r", vmin=-lim, vmax=lim)
    axs[1].axhline(1.0, color="w", ls=":", lw=1)
    axs[1].axhline(J0, color="w", ls="--", lw=0.8)
    fig.colorbar(pc, ax=axs[1], label="log10(ρ_pronk / ρ_best bound)  (> 0: the pronk is less stable)")
    axs[1].set(xlabel="forward speed ẋ [m/s]", ylabel="dimensionless inertia j = I/(m L²)",
               title="how much less stable the pronk is (dashed: Scout II, dotted: j = 1)")
    fig.tight_layout()
    return save(fig, figdir, "pronk_vs_bound", dpi, written)


def design_figure(studies, figdir, dpi, written):
    plt = plt_()
    fig, axs = plt.subplots(1, 3, figsize=(13, 3.8), sharey=True)
    for a, (key, label, scale, ref) in zip(axs, (("stiffness", "k / 7040 N/m", K0, 1.0),
                                                 ("inertia", "j = I/(m L²)", 1.0, J0),
                                                 ("length", "L / 0.276 m (j fixed)", L0, 1.0))):
        t = studies[key]
        v = np.array([r["value"] for r in t]) / scale
        area = np.array([r["area_deg"] for r in t])
        a.plot(v, area, "o-", color="C2")
        a.axvline(ref, color="k", ls=":", lw=1, label="Scout II")
        k = int(np.argmax(area))
        a.plot(v[k], area[k], "*", color="C3", ms=12, label=f"largest: {v[k]:g}")
        a.set(xlabel=label, title=key)
        a.legend(fontsize=7)
    axs[0].set_ylabel("stable area [(m/s)(°/s)], y = 0.35 m")
    fig.tight_layout()
    return save(fig, figdir, "design", dpi, written)


# -- the document -----------------------------------------------------------------------------------------------
def trend(vals, ys) -> str:
    d = np.diff(np.asarray(ys, float))
    if d.size == 0 or not np.isfinite(d).all():
        return "not monotone"
    if (d > 0).all():
        return "increases monotonically"
    if (d < 0).all():
        return "decreases monotonically"
    if (d >= 0).all():
        return "does not decrease"
    if (d <= 0).all():
        return "does not increase"
    return "is not monotone"


def kinds_text(kinds: dict) -> str:
    return ", ".join(f"{v} {k.replace('_', '–')}" for k, v in sorted(kinds.items())) or "none"


def build(args) -> str:
    runs = run_studies(args)
    figdir = Path(args.figures)
    figdir.mkdir(parents=True, exist_ok=True)
    dpi = 60 if args.quick else 110
    written: list = []
    rel = os.path.relpath(figdir, Path(args.out).parent)

    ds_a = runs["atlas"]["ds"]
    fams_a = families_from_store(ds_a)
    tab_a = family_table(ds_a, fams_a, "y")
    maxfirst_a = small_pitch_max(ds_a, "y")
    atlas_figure(ds_a, fams_a, tab_a, figdir, dpi, written, args.quick)

    studies, fams_p = {}, {}
    for key, outer in (("stiffness", "k"), ("inertia", "j"), ("length", "L")):
        ds = runs[key]["ds"]
        fams_p[key] = families_from_store(ds)
        studies[key] = family_table(ds, fams_p[key], outer)
    param_figure("stiffness", runs["stiffness"]["ds"], fams_p["stiffness"], studies["stiffness"], "k / k₀", K0, "",
                 figdir, dpi, written)
    param_figure("inertia", runs["inertia"]["ds"], fams_p["inertia"], studies["inertia"], "j", 1.0, "",
                 figdir, dpi, written)
    param_figure("length", runs["length"]["ds"], fams_p["length"], studies["length"], "L / L₀", L0, "",
                 figdir, dpi, written)
    design_figure(studies, figdir, dpi, written)

    # pronk against the best bound, per (j, xdot)
    dsp, dsi = runs["pronk"]["ds"], runs["inertia"]["ds"]
    js, xd = axis(dsp, "j"), axis(dsp, "xdot")
    if not (np.array_equal(js, axis(dsi, "j")) and np.array_equal(xd, axis(dsi, "xdot"))):
        raise SystemExit("pronk.toml and inertia.toml must have the same j and xdot axes")
    rho_p = dsp.spectral_radius.transpose("j", "xdot").values.astype(float)
    rho_p[dsp.error_code.transpose("j", "xdot").values != 0] = np.nan
    fi = fams_p["inertia"]
    rho_b = np.array([[f.rho_min if f is not None else np.nan for f in row] for row in fi])
    rho_first = np.array([[f.rho_first if f is not None else np.nan for f in row] for row in fi])
    th_first = np.array([[f.thetadot_range[0] if f is not None else np.nan for f in row] for row in fi])
    pr = {"j": js, "xdot": xd, "rho_pronk": rho_p, "rho_bound": rho_b}
    pronk_figure(pr, studies["inertia"], figdir, dpi, written)
    both = np.isfinite(rho_p) & np.isfinite(rho_b)
    pronk_worse = int((rho_p[both] > rho_b[both]).sum())
    pronk_stable = int((rho_p[np.isfinite(rho_p)] < 1).sum())
    cont = np.abs(rho_first - rho_p) / rho_p
    cont_max = float(np.nanmax(cont)) if np.isfinite(cont).any() else math.nan
    ratio = rho_p / rho_b
    j0i = int(np.argmin(abs(js - J0)))
    dpr = np.diff(rho_p[j0i])
    pronk_up = int((dpr[np.isfinite(dpr)] > 0).sum())

    # ---- text
    L = []
    w = L.append
    q = " (QUICK MODE: a few axis values and coarse steps; not the study)" if args.quick else ""
    w(f"# Stability atlas and parameter studies of the passive Scout II bound{q}\n")
    w("Generated by `make studies` (`python docs/make_studies.py`); do not edit by hand. Each study is a sweep "
      "spec in `docs/studies/`, run by the sweep engine (`stridemap.sweeps.engine.run_sweep`: one continuation family "
      "along θ̇ per dask task, exact stability boundaries along each family) into a resumable zarr store under "
      f"`{args.work}/`. Every number below is read from those stores. Model: the passive template (Table 2.3, "
      f"k_b = k_f = {K0:g} N/m per virtual leg, j = {J0:.4f}), families from the pronking limit "
      "(θ̇ = 0.05 rad/s = 2.9 °/s) up to θ̇ = 600 °/s; ρ is the spectral radius of the map on the energy level "
      "(Eqs. 4.10–4.11: the unit energy eigenvalue removed); ρ < 1 is passively stable.\n")
    w("**Definitions.** The *main branch* of a family is its leading run of points along which θ̇ increases "
      "(up to a fold of the family in θ̇; points beyond it are not used). Its *stable set* S(ẋ) is the union of "
      "the θ̇-intervals with ρ < 1, whose ends are the exact crossings of ρ through 1 located by "
      "`stridemap.solvers.boundaries` (Brent on the exact eigenvalues, 1e-10 rad/s) and classified by the critical "
      "eigenvalue: **fold** (real, through +1), **flip** (real, through −1), **Neimark–Sacker** (complex pair). "
      "The *stable area* is ∫ |S(ẋ)| dẋ over the grid speeds (trapezoidal rule) in (m/s)·(°/s), of a window of "
      "4 m/s × 600 °/s = 2400 (m/s)(°/s). The *onset speed* is the lowest ẋ with a stable interval: the root of "
      "log ρ_min(ẋ) = 0 (ρ_min = the smallest ρ on the main branch), interpolated between the first stable grid "
      "speed and the one before it; so its accuracy is a fraction of the grid spacing (stated per study). "
      "The code: `stridemap.sweeps.atlas`.\n")

    # atlas
    ra = runs["atlas"]
    nx = ds_a.sizes["xdot"]
    dx = float(np.diff(axis(ds_a, "xdot"))[0]) if nx > 1 else math.nan
    w("## The stability atlas\n")
    w(f"![stability atlas]({rel}/atlas.png)\n")
    w(f"Spec `docs/studies/atlas.toml`: {ds_a.sizes['y']} apex heights × {nx} speeds (Δẋ = {dx:g} m/s) = "
      f"{ra['spec'].ncells} families, continuation step {ra['spec'].option('step_max'):g} "
      f"(`figures/stability_map.png`, made by `make figures`, traces 17 speeds at Δẋ = 0.25 m/s with step 0.06: "
      f"four times finer in both). Colour: ρ interpolated along each family's main branch; markers: the exact "
      f"boundaries, by type; dotted: the onset speed.\n")
    w("| y [m] | onset speed [m/s] | stable area [(m/s)(°/s)] | share of the window | most stable point (ẋ, θ̇, ρ) | "
      "boundaries on the main branches | families folded / failed | verdict changes not located |")
    w("|---|---|---|---|---|---|---|---|")
    for r in tab_a:
        b = r["best"]
        w(f"| {r['value']:g} | {fmt(r['onset'])} | {r['area_deg']:.1f} | {r['area_deg'] / 2400:.1%} | "
          + (f"{b[0]:g} m/s, {b[2] / DEG:.1f} °/s, {b[1]:.4f}" if b else "—")
          + f" | {kinds_text(r['kinds'])} | {r['folded']} / {r['failed']} | {r['unlocated']} |")
    w("")
    old = old_map_onsets()
    w("Against the thesis (Section 4.3, Figs. 4.7–4.8):\n")
    t035 = next((r for r in tab_a if abs(r["value"] - 0.35) < 1e-9), None)
    t032 = next((r for r in tab_a if abs(r["value"] - 0.32) < 1e-9), None)
    w("| claim of the thesis | thesis | ours (this atlas) | agrees? |")
    w("|---|---|---|---|")
    def against(ours, thesis):
        if not math.isfinite(ours):
            return "no stable speed found"
        d = ours - thesis
        return "yes" if abs(d) < 0.05 else f"{'close' if abs(d) < 0.15 else 'no'}: ours {abs(d):.2f} m/s {'lower' if d < 0 else 'higher'}"

    if t035:
        w(f"| onset of passive stability at y = 0.35 m | ẋ > 3.5 m/s (Fig. 4.7, speeds 0.5 m/s apart) | "
          f"{fmt(t035['onset'])} m/s"
          + (f" (17-speed map of `make figures`: first stable grid speed {old.get(0.35, '—')} m/s)" if old else "")
          + f" | {against(t035['onset'], 3.5)} |")
    if t032:
        w(f"| onset at y = 0.32 m | ẋ > 2.8 m/s (Fig. 4.8 and text) | {fmt(t032['onset'])} m/s"
          + (f" (17-speed map: {old.get(0.32, '—')} m/s)" if old else "")
          + f" | {against(t032['onset'], 2.8)} |")
    ons = [r["onset"] for r in tab_a]
    areas = [r["area_deg"] for r in tab_a]
    ys_a = [r["value"] for r in tab_a]
    lower_helps = all(np.diff(np.nan_to_num(ons, nan=99.0)) > 0) and all(np.diff(areas) < 0)
    w(f"| lower apex height stabilises | yes (Fig. 4.8) | onset {', '.join(fmt(o) for o in ons)} m/s and area "
      f"{', '.join(f'{a:.0f}' for a in areas)} at y = {', '.join(f'{y:g}' for y in ys_a)} m | "
      f"{'yes' if lower_helps else 'not throughout'} |")
    mono = []
    for r in tab_a:
        d = np.diff(r["rho_min"])
        d = d[np.isfinite(d)]
        mono.append((int((d < 0).sum()), d.size))
    w(f"| higher speed stabilises (ρ_min falls with ẋ) | yes (Fig. 4.7) | ρ_min falls from one grid speed to the "
      f"next in {', '.join(f'{a} of {b}' for a, b in mono)} steps (y = {', '.join(f'{y:g}' for y in ys_a)} m) | "
      f"{'yes' if all(a == b for a, b in mono) else 'mostly' if sum(a for a, _ in mono) > 0.8 * sum(b for _, b in mono) else 'no'} |")
    k_mf = sum(a for a, _, _ in maxfirst_a)
    hi_mf = sum(b for _, b, _ in maxfirst_a)
    n_mf = sum(c for _, _, c in maxfirst_a)
    w(f"| ρ is largest at small pitch rates (pronking-like) | yes (Figs. 4.6–4.8, θ̇ up to ≈ 300 °/s) | over "
      f"θ̇ ≤ 300 °/s the largest ρ lies at θ̇ ≤ 15 °/s in {k_mf} of {n_mf} families "
      f"({', '.join(f'{a} of {c}' for a, _, c in maxfirst_a)} at y = {', '.join(f'{y:g}' for y in ys_a)} m); "
      f"over the whole window up to 600 °/s the largest ρ lies above 300 °/s in {hi_mf} families | "
      f"{'yes' if k_mf == n_mf else 'mostly' if k_mf > 0.8 * n_mf else 'no'} up to 300 °/s"
      f"{'; above it ρ grows again at high pitch rates' if hi_mf else ''} |")
    w("")
    unl = sum(r["unlocated"] for r in tab_a)
    w((f"Every stable interval is entered and left through an exact crossing (none interpolated). " if unl == 0 else
       f"{unl} verdict changes between family points had no located crossing and were interpolated. ")
      + f"Run: {ra['summary'].cells} families, {ra['summary'].failures} failed "
      f"({errors_of(ds_a) or 'none'}), {ra['worker_seconds']:.0f} s of worker time.\n")

    # parameter studies
    def study_section(key, title, outer_label, scale, unit, intro):
        t = studies[key]
        r0 = runs[key]
        ds = r0["ds"]
        nxp = ds.sizes["xdot"]
        dxp = float(np.diff(axis(ds, "xdot"))[0]) if nxp > 1 else math.nan
        w(f"## {title}\n")
        w(f"![{key}]({rel}/{key}.png)\n")
        w(f"{intro} Spec `docs/studies/{key}.toml`: {len(t)} values × {nxp} speeds (Δẋ = {dxp:g} m/s, "
          f"so the onset speed is interpolated over at most {dxp:g} m/s) = {r0['spec'].ncells} families at "
          f"y = 0.35 m, step {r0['spec'].option('step_max'):g}; {r0['summary'].failures} failed "
          f"({errors_of(ds) or 'none'}); {r0['worker_seconds']:.0f} s of worker time.\n")
        w(f"| {outer_label} | onset speed [m/s] | stable area [(m/s)(°/s)] | stable speeds on the grid [m/s] | "
          f"most stable point (ẋ, θ̇, ρ) | boundaries | folded / failed |")
        w("|---|---|---|---|---|---|---|")
        for r in t:
            b, ss = r["best"], r["stable_speeds"]
            w(f"| {r['value'] / scale:.3g}{unit} | {fmt(r['onset'])} | {r['area_deg']:.1f} | "
              + (f"{ss[0]:g} … {ss[1]:g}" if ss else "none")
              + " | " + (f"{b[0]:g}, {b[2] / DEG:.1f} °/s, {b[1]:.4f}" if b else "—")
              + f" | {kinds_text(r['kinds'])} | {r['folded']} / {r['failed']} |")
        w("")

    study_section("stiffness", "Leg stiffness", "k / 7040 N/m", K0, "",
                  "Both virtual legs, k_b = k_f = k, from 0.5× to 4× the default 7040 N/m (a derived sweep "
                  "parameter `k`).")
    study_section("inertia", "Inertia", "j = I/(m L²)", 1.0, "",
                  f"The dimensionless inertia j = I/(m L²) (Eq. 4.12) from 0.4 to 1.4 through I, at m = "
                  f"{Scout2Params().m:g} kg and L = {L0:g} m (Scout II: j = {J0:.3f}; sweep parameter `j`).")
    ti = studies["inertia"]
    w("### Bounding or pronking\n")
    w(f"![pronk against bound]({rel}/pronk_vs_bound.png)\n")
    w("The thesis (end of Section 4.3, Section 5.1) concludes from Figs. 4.6–4.8 that pronking-like motion (small "
      "θ̇) is less stable than bounding, which it gives as the reason why Scout II prefers to bound, and explains "
      "the tendency with Murphy's dimensionless inertia: j < 1 (Scout II: 0.742) favours the pitching motion of "
      "the bound (Eq. 4.14); Berkemeier found bounding unstable for j > 1. Spec `docs/studies/pronk.toml`: the "
      "pronk itself, the symmetric fixed point at θ̇ = 0 exactly (both legs touch down and lift off together; "
      "its Jacobian with each coinciding event at its own instant), at the j and speeds of the inertia study, "
      "against the most stable bound of the family at the same (j, ẋ), ρ_best = ρ_min.\n")
    n_both = int(both.sum())
    ci = np.unravel_index(int(np.nanargmax(cont)), cont.shape) if np.isfinite(cont).any() else None
    w(f"* Over all {n_both} (j, ẋ) cells the pronk is less stable than the best bound in **{pronk_worse}**; "
      f"ρ_pronk / ρ_best ranges from {np.nanmin(ratio):.3g} to {np.nanmax(ratio):.3g} (median "
      f"{np.nanmedian(ratio):.3g}). The pronk is passively stable in {pronk_stable} of "
      f"{int(np.isfinite(rho_p).sum())} cells (ρ_pronk from {np.nanmin(rho_p):.3g} to {np.nanmax(rho_p):.3g}).")
    w(f"* At Scout II's j = {js[j0i]:g}, ρ_pronk rises from one grid speed to the next in {pronk_up} of "
      f"{int(np.isfinite(dpr).sum())} steps ({fmt(rho_p[j0i][0], 3)} at {xd[0]:g} m/s, largest "
      f"{np.nanmax(rho_p[j0i]):.3f} at {xd[int(np.nanargmax(rho_p[j0i]))]:g} m/s, {fmt(rho_p[j0i][-1], 3)} at "
      f"{xd[-1]:g} m/s): the thesis's \"pronking becomes more unstable as the speed increases\" (Fig. 4.7) "
      f"{'holds' if pronk_up == int(np.isfinite(dpr).sum()) else 'holds only up to that speed' if pronk_up else 'does not hold'}.")
    if ci is not None:
        w(f"* The exact pronk (θ̇ = 0) and the family's first point (θ̇ = {np.nanmean(th_first) / DEG:.2f} °/s) "
          f"differ in ρ by at most {cont_max:.2%} (at j = {js[ci[0]]:g}, ẋ = {xd[ci[1]]:g} m/s): ρ changes "
          f"steeply near θ̇ = 0, where the two touchdowns (simultaneous in the pronk) separate.")
    w("")
    w("| j | speeds with ρ_pronk > ρ_best | speeds with a passively stable pronk | median ρ_pronk / ρ_best | "
      "stable bound area [(m/s)(°/s)] | pitch rate of the most stable bound [°/s] |")
    w("|---|---|---|---|---|---|")
    per_j = []
    for i, jv in enumerate(js):
        m = both[i]
        worse = int((rho_p[i][m] > rho_b[i][m]).sum())
        stab = int((rho_p[i][np.isfinite(rho_p[i])] < 1).sum())
        med = float(np.nanmedian(ratio[i])) if m.any() else math.nan
        bst = ti[i]["best"]
        per_j.append((float(jv), worse, int(m.sum()), stab, med))
        w(f"| {jv:g} | {worse} of {int(m.sum())} | {stab} | {fmt(med, 3)} | {ti[i]['area_deg']:.0f} | "
          + (f"{bst[2] / DEG:.1f} (at {bst[0]:g} m/s)" if bst else "—") + " |")
    w("")
    lo = [r for r in per_j if r[0] < 1 - 1e-9]
    hi = [r for r in per_j if r[0] > 1 + 1e-9]
    all_lo = bool(lo) and all(r[1] == r[2] for r in lo)
    stab_lo, stab_hi = sum(r[3] for r in lo), sum(r[3] for r in hi)
    med_lo = float(np.median([r[4] for r in lo])) if lo else math.nan
    med_hi = float(np.median([r[4] for r in hi])) if hi else math.nan
    a_lo = sum(r["area_deg"] for r in ti if r["value"] < 1 - 1e-9)
    a_hi = sum(r["area_deg"] for r in ti if r["value"] > 1 + 1e-9)
    n_lo, n_hi = max(1, len(lo)), max(1, len(hi))
    w("**Do our numbers support the thesis's explanation?** "
      + (f"For j < 1, yes: at every j < 1 studied ({', '.join(f'{r[0]:g}' for r in lo)}) and every speed the pronk "
         f"is less stable than the best bound (median ratio {med_lo:.3g})" if all_lo else
         f"For j < 1 only in part: the pronk is less stable than the best bound in "
         f"{sum(r[1] for r in lo)} of {sum(r[2] for r in lo)} cells (median ratio {fmt(med_lo, 3)})")
      + (f", and the pronk is never passively stable there" if stab_lo == 0 else
         f", although the pronk is passively stable in {stab_lo} of those cells")
      + ". " + (
          f"For j > 1 the picture changes: the median ratio falls to {med_hi:.3g}, the pronk is passively stable in "
          f"{stab_hi} cells, and the stable bounds shrink (mean area {a_hi / n_hi:.0f} against {a_lo / n_lo:.0f} "
          f"(m/s)(°/s) for j < 1) to pitch rates close to the pronk. "
          if hi else "")
      + ("So the preference for bounding over pronking is a property of j < 1, as Murphy's dimensionless-inertia "
         "argument (Eq. 4.14) says; the thesis's statement that pronking is less stable than bounding holds for "
         "Scout II but not for every mass distribution."
         if hi and all_lo and (med_hi < med_lo) and a_hi < a_lo else
         "The numbers therefore do not separate j < 1 from j > 1 the way Murphy's argument would predict.")
      + "\n")

    study_section("length", "Hip spacing", "L / 0.276 m", L0, "",
                  f"The half hip separation L at fixed j = {runs['length']['spec'].params[0][1]:g} (I = j m L² "
                  f"follows L), so that only the geometry changes, not the mass distribution.")

    # design guidelines
    def default_row(t, ref):
        return t[int(np.argmin([abs(r["value"] - ref) for r in t]))]

    a_atlas = t035["area_deg"] if t035 else math.nan
    res_err = {key: abs(default_row(studies[key], ref)["area_deg"] - a_atlas) / a_atlas
               for key, ref in (("stiffness", K0), ("inertia", J0), ("length", L0))}
    w("## Design guidelines\n")
    w(f"![design]({rel}/design.png)\n")
    w("Read off the figure above (stable area at y = 0.35 m in the window ẋ ∈ [1, 5] m/s, θ̇ ∈ [0, 600] °/s; "
      "the star marks the largest) and the tables of the studies. Resolution: Scout II's own region measures "
      + (f"{a_atlas:.1f} on the atlas grid (Δẋ = {dx:g} m/s), "
         f"{default_row(studies['stiffness'], K0)['area_deg']:.1f} on the stiffness grid and "
         f"{default_row(studies['length'], L0)['area_deg']:.1f} on the hip-spacing grid, so differences of area "
         f"below {max(res_err.values()):.1%} are not resolved."
         if t035 else "(no y = 0.35 m row in the atlas).")
      + "\n")
    gains = {}
    for key, name, scale, unit, ref in (("stiffness", "Leg stiffness k / 7040 N/m", K0, "×", K0),
                                        ("inertia", "Dimensionless inertia j", 1.0, "", J0),
                                        ("length", "Half hip spacing L / 0.276 m at fixed j", L0, "×", L0)):
        t = studies[key]
        vals = [r["value"] / scale for r in t]
        areas_k = [r["area_deg"] for r in t]
        ons_k = [r["onset"] for r in t]
        k = int(np.argmax(areas_k))
        d = int(np.argmin([abs(r["value"] - ref) for r in t]))
        gain = areas_k[k] / areas_k[d] - 1 if areas_k[d] > 0 else math.inf
        gains[key] = (gain, vals[k], unit)
        resolved = gain > max(res_err.values())
        tail = ""
        if k < len(t) - 1:
            ch = areas_k[-1] / areas_k[k] - 1 if areas_k[k] > 0 else math.nan
            tail = (f"; beyond it the area changes by {ch:+.1%} up to {vals[-1]:.3g}{unit}"
                    + (" (not resolved: the area saturates)" if abs(ch) < max(res_err.values()) else "")
                    if areas_k[k] > 0 else "")
        else:
            tail = "; the largest value is at the end of the range studied, the optimum may lie beyond it"
        w(f"* **{name}** ([figure]({rel}/{key}.png)): the stable area {trend(vals, areas_k)} over "
          f"{vals[0]:.3g}{unit} … {vals[-1]:.3g}{unit} ({areas_k[0]:.0f} … {areas_k[-1]:.0f}); it is largest at "
          f"{vals[k]:.3g}{unit} ("
          + (f"{areas_k[k]:.0f}: Scout II's own value is the largest" if k == d else
             f"{areas_k[k]:.0f}, {gain:+.1%} against Scout II's {areas_k[d]:.0f}"
             + ("" if resolved else ", not resolved by the grid"))
          + f"){tail}. The onset speed of passive "
          f"stability stays within {np.nanmin(ons_k):.2f} … {np.nanmax(ons_k):.2f} m/s over the range "
          f"(Scout II: {fmt(ons_k[d])} m/s).")
    order = sorted(gains, key=lambda kk: -gains[kk][0])
    w("\nRanked by the largest gain of stable area over Scout II's: "
      + "; ".join(f"{kk} ({gains[kk][0]:+.1%} at {gains[kk][1]:.3g}{gains[kk][2]})" for kk in order) + ".")
    w("\nThe studies vary one parameter at a time about Scout II at one apex height; they say which way to move "
      "each parameter, not what happens when several move together, and nothing about damping or actuation "
      "(the template is passive).\n")

    # commands and run
    w("## Commands\n")
    w("```sh")
    w("make studies                                   # this document: all sweeps (resumed if interrupted), figures")
    w("python docs/make_studies.py --quick --out /tmp/s.md --figures /tmp/f --work /tmp/w   # tiny grids, < 1 min")
    w("stridemap sweep docs/studies/atlas.toml --store build/studies/atlas.zarr --workers 2  # one study by hand")
    w("```\n")
    w("```python")
    w("from stridemap.sweeps.engine import open_store")
    w("from stridemap.sweeps.atlas import families_from_store, onset_speed, stable_area")
    w(f"ds = open_store({os.path.relpath(runs['atlas']['store'], Path.cwd())!r}).load()   # the atlas store of this run")
    w("fams = families_from_store(ds)        # FamilyStability per (y, xdot): intervals, boundaries, rho_min")
    w("```\n")
    w("| study | spec | cells | failed | worker time [s] | wall time of this run [s] |")
    w("|---|---|---|---|---|---|")
    for name in STUDIES:
        r = runs[name]
        w(f"| {name} | `docs/studies/{name}.toml` | {r['summary'].cells} | {r['summary'].failures} | "
          f"{r['worker_seconds']:.1f} | "
          + (f"{r['wall']:.1f}" if r["summary"].computed_chunks else "0 (finished store read)") + " |")
    load = os.getloadavg()
    w(f"\nMachine: {len(os.sched_getaffinity(0))} usable cores, load average {load[0]:.2f} / {load[1]:.2f} / "
      f"{load[2]:.2f} (1 / 5 / 15 min) when the document was written; the machine is shared, so the times are "
      "upper bounds.\n")
    text = "\n".join(L)
    for p in written:
        print(f"wrote {p}", file=sys.stderr)
    return text


def old_map_onsets() -> dict:
    """First grid speed with ρ < 1 in figures/stability_map.csv (the 17-speed map of `make figures`)."""
    path = ROOT / "figures" / "stability_map.csv"
    if not path.exists():
        return {}
    import csv
    first = {}
    with open(path) as fh:
        for row in csv.DictReader(fh):
            if row["rho"] and float(row["rho"]) < 1:
                y, v = float(row["y_m"]), float(row["xdot_mps"])
                first[y] = min(first.get(y, math.inf), v)
    return {k: f"{v:g}" for k, v in first.items()}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="tiny grids, computed in this process (the test)")
    ap.add_argument("--out", default=str(ROOT / "docs" / "studies.md"))
    ap.add_argument("--figures", default=str(ROOT / "docs" / "figures" / "studies"))
    ap.add_argument("--work", default="build/studies", help="directory of the zarr stores (default build/studies)")
    ap.add_argument("--workers", type=int, default=None, help="worker processes (default: usable cores)")
    ap.add_argument("--quiet", action="store_true", help="no progress bars")
    args = ap.parse_args(argv)
    if not Path(args.work).is_absolute():
        args.work = str(Path(args.work))
    text = build(args)
    write_atomic(Path(args.out), text)
    print(f"wrote {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
