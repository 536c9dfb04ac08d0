"""``make figures``: the thesis figures regenerated with stridemap, data as CSV next to each PNG.

Usage::

    python -m stridemap.thesis.figures --out figures            # everything (a few minutes on 2 cores)
    python -m stridemap.thesis.figures --out /tmp/f --quick     # the same plots on reduced data (seconds)

Figures (thesis numbering; ``figN_M_*.png`` + ``.csv``):

* 3.4 / 3.5 — SLIP passive convergence from (7 m/s, 1 m) at 26°: apex states per stride,
  leg angle and length over the first strides.
* 3.7 — SLIP speed at convergence vs touchdown angle, apex 1 m, initial speeds 5–7 m/s: the
  fixed points on each energy level (stable solid, unstable dashed) and the thesis's own
  procedure (iterate from the initial apex) as markers.
* 3.10 / 3.11 — states, leg lengths and angles over one cycle of the Fig. 3.10 fixed point.
* 4.1 / 4.2 — the symmetric family at 1 m/s, 0.35 m (both branches, joined by a fold at high
  pitch rate; grid-search solutions as markers) and stick-figure snapshots of two members.
* 4.3 / 4.4 — families at y = 0.35 m for ẋ = 1.5 … 4 m/s; 4.5 — constant-energy ellipses.
* 4.6 — root locus along the 1 m/s family; 4.7 / 4.8 — largest non-unit |λ| vs pitch rate.
* stability_map — spectral radius over (ẋ, θ̇) at y = 0.35 m and 0.32 m, built from families.
* bound_stable.gif — one stride of the most stable member of the y = 0.32 m family at the
  highest speed computed (4 m/s).

Every family plot marks where the event sequence changes (◆). Parameters: the package
defaults (one set for everything, see :mod:`stridemap.thesis.reproduction`).

Example
-------
``--quick`` computes the same figures on shorter loops (:class:`Config`):

>>> from stridemap.thesis.figures import Config
>>> Config().slip_speeds, Config(quick=True).slip_speeds           # Fig. 3.7 initial speeds [m/s]
((5.0, 5.5, 6.0, 6.5, 7.0), (5.0, 7.0))
>>> Config(quick=True).map_speeds, Config(quick=True).map_heights   # the stability map's grid
((1.0, 3.0, 3.5), (0.35, 0.32))
"""
from __future__ import annotations

import argparse
import math
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import reproduction as R
from .reproduction import DEG, write_csv

__all__ = ["main", "Config", "compute", "make_all"]

# labels of the event sequences in legends
SEQ_NAMES = {"double_stance": "double stance", "mid_flight": "mid-stride flight", "front_first": "front leg first"}


@dataclass(frozen=True)
class Config:
    """Sizes of the computation (``quick`` shrinks every loop, same code paths)."""

    quick: bool = False

    @property
    def slip_speeds(self):
        return (5.0, 7.0) if self.quick else (5.0, 5.5, 6.0, 6.5, 7.0)

    @property
    def slip_dv(self):
        return 0.05 if self.quick else 0.01

    @property
    def slip_sim_grid(self):
        return np.arange(18.0, 32.0 + 1e-9, 1.0 if self.quick else 0.25)

    @property
    def conv_strides(self):
        return (20, 3) if self.quick else (60, 6)

    @property
    def map_speeds(self):
        return (1.0, 3.0, 3.5) if self.quick else tuple(float(v) for v in np.arange(1.0, 5.0 + 1e-9, 0.25))

    map_heights = (0.35, 0.32)

    @property
    def dense(self):  # thetadot_max [deg/s], step_max, max_points
        return (400.0, 0.3, 40) if self.quick else (600.0, 0.06, 400)

    @property
    def fig43_speeds(self):
        return (3.0, 3.5) if self.quick else (1.5, 2.0, 2.5, 3.0, 3.5, 4.0)

    @property
    def fig48_heights(self):
        return (0.32, 0.35) if self.quick else (0.32, 0.33, 0.34, 0.35, 0.36, 0.37)

    @property
    def full(self):  # whole branches through the fold
        return (2000.0, 0.3, 60) if self.quick else (2000.0, 0.1, 1500)

    @property
    def full_speeds(self):
        return (1.0, 3.0) if self.quick else (1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0)

    @property
    def search_thetadots_deg(self):
        return (120.0,) if self.quick else (30.0, 90.0, 150.0, 210.0, 270.0)

    @property
    def search_step_deg(self):
        return 10.0 if self.quick else 2.5

    @property
    def ext_scan_thetadots_deg(self):  # searches for external branches at the Fig. 4.3 speeds
        return (210.0,) if self.quick else (150.0, 210.0)

    @property
    def gif_frames(self):
        return 8 if self.quick else 60

    @property
    def dpi(self):
        return 60 if self.quick else 110


# ---------------------------------------------------------------------------------------------
# computation
# ---------------------------------------------------------------------------------------------
def compute(cfg: Config, jobs=2, progress=True):
    """Run every computation; returns a dict of results (see :func:`make_all`)."""
    from .. import ReturnMap

    dense_keys = [(y, v) for y in cfg.map_heights for v in cfg.map_speeds]
    dense_keys += [(y, 3.0) for y in cfg.fig48_heights if (y, 3.0) not in dense_keys]
    for v in cfg.fig43_speeds:
        if (0.35, v) not in dense_keys:
            dense_keys.append((0.35, v))
    calls = [("family", (y, v, *cfg.dense)) for y, v in dense_keys]
    calls += [("family", (0.35, v, *cfg.full)) for v in cfg.full_speeds]
    calls += [("scan", (0.35, 1.0, w * DEG, cfg.search_step_deg)) for w in cfg.search_thetadots_deg]
    calls += [("slip_curve", (v, cfg.slip_dv)) for v in cfg.slip_speeds]
    calls += [("slip_sim", (v, tuple(cfg.slip_sim_grid))) for v in cfg.slip_speeds]
    ext_keys = [(v, w) for v in cfg.fig43_speeds if v in cfg.full_speeds for w in cfg.ext_scan_thetadots_deg]
    calls += [("scan", (0.35, v, w * DEG, min(cfg.search_step_deg, 5.0))) for v, w in ext_keys]
    res = R.run_calls(calls, jobs=jobs, desc="figures: families, searches, SLIP", progress=progress)
    nd, nf, ns, nc = len(dense_keys), len(cfg.full_speeds), len(cfg.search_thetadots_deg), len(cfg.slip_speeds)
    out = dict(cfg=cfg)
    out["dense"] = dict(zip(dense_keys, res[:nd]))
    out["full"] = dict(zip(cfg.full_speeds, res[nd:nd + nf]))
    scans = res[nd + nf:nd + nf + ns]
    out["slip_curves"] = dict(zip(cfg.slip_speeds, res[nd + nf + ns:nd + nf + ns + nc]))
    out["slip_sims"] = dict(zip(cfg.slip_speeds, res[nd + nf + ns + nc:nd + nf + ns + 2 * nc]))
    ext_scans = dict(zip(ext_keys, res[nd + nf + ns + 2 * nc:]))
    P = ReturnMap("scout2")
    S = ReturnMap("slip")
    out["params"] = P.params
    for sc in scans:
        R.classify_solutions(P, out["full"][1.0], sc)
    out["scans"] = scans
    # external branches at the Fig. 4.3 speeds: solutions off the traced family, traced both ways
    seeds = {}
    for (v, w), sc in ext_scans.items():
        R.classify_solutions(P, out["full"][v], sc)
        for s in sc["solutions"]:
            if s["branch"] is None and v not in seeds:
                seeds[v] = (0.35, v, sc["thetadot"], (s["theta"], s["gamma_b"], s["gamma_f"]), *cfg.full[1:])
    parts = R.run_calls([("branch", a) for a in seeds.values()], jobs=jobs, desc="figures: external branches",
                        progress=progress) if seeds else []
    out["external"] = dict(zip(seeds, parts))
    n, dense = cfg.conv_strides
    out["slip_conv"] = R.slip_convergence(S, strides=n, dense=dense)
    fp = R.fig310_fixed_point(P)
    out["fig310"] = (fp, P.trajectory(fp.state, fp.touchdown, n=600))
    # Fig. 4.2: one member of each branch at the same pitch rate
    fd1 = out["full"][1.0]
    members = []
    for w in (120.0 * DEG,):
        for seg in fd1.segments():
            fpm = R.member_at(P, fd1, seg, w)
            if fpm is not None:
                members.append(fpm)
    out["fig42"] = [(m, P.trajectory(m.state, m.touchdown, n=400)) for m in members[:2]]
    # the animated stride: most stable member of the y = 0.32 family at the highest speed
    vmax = max(v for (y, v) in out["dense"] if y == 0.32 and v <= 4.0)
    fdg = out["dense"][(0.32, vmax)]
    k = int(np.argmin(fdg.rho))
    fpg = R.symmetric(P, fdg.y, fdg.xdot, fdg.thetadot[k], guess=[fdg.theta[k], fdg.gamma_b[k], fdg.gamma_f[k]])
    out["gif"] = (fpg, P.trajectory(fpg.state, fpg.touchdown, n=cfg.gif_frames))
    return out


# ---------------------------------------------------------------------------------------------
# plotting helpers
# ---------------------------------------------------------------------------------------------
def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    plt.rcParams.update({"figure.autolayout": False, "axes.grid": True, "grid.alpha": 0.3,
                         "font.size": 9, "legend.fontsize": 7.5, "axes.titlesize": 9.5})
    return plt


def _save(fig, out: Path, stem, dpi, written):
    p = out / f"{stem}.png"
    fig.savefig(p, dpi=dpi, bbox_inches="tight")
    import matplotlib.pyplot as plt
    plt.close(fig)
    written.append(p)


def _csv(out: Path, stem, header, rows, written):
    p = out / f"{stem}.csv"
    write_csv(p, header, rows)
    written.append(p)


def _family_csv(out, stem, sets, written):
    rows = []
    for name, fd in sets:
        rows += [[name, *r] for r in fd.csv_rows()]
    _csv(out, stem, ["set", *R.FamilyData.CSV_HEADER], rows, written)


def _mark_switches(ax, fd, what, mask=None, label=True, color="k"):
    """◆ where the event sequence changes. ``what``: 'gb', 'gf', 'rho' or 'xy' (ẋ, θ̇)."""
    first = True
    for sw in fd.switches:
        if mask is not None and not mask[sw["index"]]:
            continue
        x = sw["thetadot"] / DEG
        yv = {"gb": sw["gamma_b"] / DEG, "gf": sw["gamma_f"] / DEG, "rho": sw["rho"]}[what]
        ax.plot([x], [yv], marker="D", ms=5, mfc="none", mec=color, mew=1.2, ls="none",
                label=("sequence changes" if (label and first) else None), zorder=5)
        first = False


def _colors(n, cmap="viridis"):
    plt = _plt()
    cm = plt.get_cmap(cmap)
    return [cm(x) for x in np.linspace(0.05, 0.9, max(n, 1))]


# ---------------------------------------------------------------------------------------------
# figures
# ---------------------------------------------------------------------------------------------
def fig3_4_3_5(d, out, dpi, written):
    plt = _plt()
    c = d["slip_conv"]
    st = c.states
    n = np.arange(st.shape[0])
    fig, ax = plt.subplots(2, 1, figsize=(6, 4.6), sharex=True)
    ax[0].plot(n, st[:, 1], "o-", ms=3, lw=1)
    ax[0].axhline(st[-1, 1], color="C3", ls="--", lw=0.8, label=f"converged: {st[-1, 1]:.4f} m/s")
    ax[0].set_ylabel("forward speed ẋ at apex [m/s]")
    ax[0].legend()
    ax[1].plot(n, st[:, 0], "o-", ms=3, lw=1, color="C2")
    ax[1].axhline(st[-1, 0], color="C3", ls="--", lw=0.8, label=f"converged: {st[-1, 0]:.4f} m")
    ax[1].set_ylabel("apex height y [m]")
    ax[1].set_xlabel("stride n")
    ax[1].legend()
    fig.suptitle(f"Fig. 3.4 — SLIP passive convergence from (7 m/s, 1 m), γ_td = {c.gamma / DEG:.0f}° "
                 f"(open loop, {st.shape[0] - 1} strides)")
    _save(fig, out, "fig3_4_slip_convergence", dpi, written)
    _csv(out, "fig3_4_slip_convergence", ["stride", "y_m", "xdot_mps"],
         [[int(i), s[0], s[1]] for i, s in zip(n, st)], written)

    fig, ax = plt.subplots(3, 1, figsize=(6.5, 5.6), sharex=True)
    for a in ax:
        on = c.contact.astype(bool)
        edges = np.flatnonzero(np.diff(np.r_[0, on.astype(int), 0]))
        for s0, s1 in zip(edges[::2], edges[1::2]):
            a.axvspan(c.t[s0], c.t[min(s1, c.t.size - 1)], color="0.85", lw=0)
    ax[0].plot(c.t, c.leg_angle / DEG)
    ax[0].axhline(c.gamma / DEG, color="C3", ls=":", lw=0.8, label="touchdown angle 26°")
    ax[0].set_ylabel("leg angle γ [deg]")
    ax[0].legend(loc="upper right")
    ax[1].plot(c.t, c.leg_length)
    ax[1].set_ylabel("leg length l [m]")
    ax[2].plot(c.t, c.y, color="C2")
    ax[2].set_ylabel("height y [m]")
    ax[2].set_xlabel("time [s]  (stance shaded)")
    fig.suptitle(f"Fig. 3.5 — SLIP leg angle and length, first {c.stride_start.size} strides of Fig. 3.4")
    _save(fig, out, "fig3_5_slip_leg", dpi, written)
    _csv(out, "fig3_5_slip_leg", ["t_s", "x_m", "y_m", "leg_length_m", "leg_angle_deg", "stance"],
         zip(c.t, c.x, c.y, c.leg_length, c.leg_angle / DEG, c.contact.astype(bool)), written)


def fig3_7(d, out, dpi, written):
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4.8))
    cols = _colors(len(d["slip_curves"]), "plasma")
    rows, srows = [], []
    for col, (v0, c) in zip(cols, d["slip_curves"].items()):
        g, v = c.gamma / DEG, c.xdot
        st = c.stable
        # draw stable / unstable runs
        for mask, ls, lw in ((st, "-", 2.2), (~st, "--", 0.9)):
            gg, vv = np.where(mask, g, np.nan), np.where(mask, v, np.nan)
            ax.plot(gg, vv, ls=ls, lw=lw, color=col,
                    label=(f"v₀ = {v0:g} m/s, E = {c.energy:.0f} J: stable {c.stable_range[0] / DEG:.2f}–"
                           f"{c.stable_range[1] / DEG:.2f}°" if ls == "-" else None))
        ax.plot([c.fold[0] / DEG], [c.fold[1]], "^", color=col, ms=5)
        ax.plot([c.turn[0] / DEG], [c.turn[1]], "v", color=col, ms=5)
        gs, vs, ns, why = d["slip_sims"][v0]
        ok = np.isfinite(vs)
        ax.plot(gs[ok] / DEG, vs[ok], "o", mfc="none", mec=col, ms=4, mew=0.8)
        rows += [[v0, c.energy, gi, vi, yi, li, bool(si)] for gi, vi, yi, li, si in zip(g, v, c.y, c.lam, st)]
        srows += [[v0, gi / DEG, vi, int(ni), wi] for gi, vi, ni, wi in zip(gs, vs, ns, why)]
    ax.plot([], [], "k-", lw=2.2, label="fixed points, stable (|λ| < 1 on the energy level)")
    ax.plot([], [], "k--", lw=0.9, label="fixed points, unstable")
    ax.plot([], [], "ko", mfc="none", ms=4, label="iterating the map from (v₀, 1 m) (thesis procedure)")
    ax.plot([], [], "k^", ms=5, label="largest angle (λ = +1)")
    ax.plot([], [], "kv", ms=5, label="largest speed (λ = −1)")
    ax.set_xlabel("touchdown angle γ_td [deg]")
    ax.set_ylabel("forward speed at convergence [m/s]")
    ax.set_title("Fig. 3.7 — SLIP fixed points at constant energy, apex 1 m, initial speeds v₀")
    ax.legend(loc="upper left", fontsize=6.5)
    _save(fig, out, "fig3_7_slip_speed_vs_angle", dpi, written)
    _csv(out, "fig3_7_slip_speed_vs_angle", ["v0_mps", "energy_J", "gamma_td_deg", "xdot_mps", "y_m",
                                            "lambda_energy_level", "stable"], rows, written)
    _csv(out, "fig3_7_slip_speed_vs_angle_simulated", ["v0_mps", "gamma_td_deg", "xdot_converged_mps",
                                                      "strides", "outcome"], srows, written)


def _event_lines(ax, times, labels=False):
    names = {"back_touchdown": "back TD", "front_touchdown": "front TD", "back_liftoff": "back LO",
             "front_liftoff": "front LO"}
    for i, (ev, t) in enumerate(sorted(((e, t) for e, t in times.items() if e in names), key=lambda z: z[1])):
        ax.axvline(t, color=f"C{i + 3}", ls="--", lw=0.8, label=names[ev] if labels else None)


def fig3_10_3_11(d, out, dpi, written):
    plt = _plt()
    fp, tr = d["fig310"]
    ev = fp.stride.event_times
    q, qd, t = tr.q, tr.qd, tr.t
    panels = [(q[:, 0], "x [m]"), (q[:, 1], "y [m]"), (q[:, 2] / DEG, "θ [deg]"),
              (qd[:, 0], "ẋ [m/s]"), (qd[:, 1], "ẏ [m/s]"), (qd[:, 2] / DEG, "θ̇ [deg/s]")]
    fig, axs = plt.subplots(2, 3, figsize=(9.5, 5), sharex=True)
    for k, (a, (v, lab)) in enumerate(zip(axs.flat, panels)):
        a.plot(t, v, lw=1.3)
        _event_lines(a, ev, labels=(k == 0))
        a.set_ylabel(lab)
    for a in axs[1]:
        a.set_xlabel("time [s]")
    axs[0, 0].legend(fontsize=6.5)
    x = fp.state
    fig.suptitle("Fig. 3.10 — one cycle of the fixed point at (γ_b, γ_f) = (16°, 12°): "
                 f"(y, θ, ẋ, θ̇) = ({x[0]:.4f} m, {x[1]:.1e}, {x[2]:.4f} m/s, {x[3] / DEG:.2f}°/s)")
    _save(fig, out, "fig3_10_states", dpi, written)
    _csv(out, "fig3_10_states", ["t_s", "x_m", "y_m", "theta_rad", "xdot_mps", "ydot_mps", "thetadot_radps"],
         np.column_stack([t, q, qd]), written)

    fig, axs = plt.subplots(2, 2, figsize=(8.5, 5), sharex=True)
    for j, leg in enumerate(("back", "front")):
        axs[0, j].plot(t, tr.leg_length[:, j])
        axs[0, j].set_ylabel(f"{leg} leg length [m]")
        axs[1, j].plot(t, tr.leg_angle[:, j] / DEG)
        axs[1, j].set_ylabel(f"{leg} leg angle γ [deg]")
        axs[1, j].axhline(fp.touchdown[j] / DEG, color="0.4", ls=":", lw=0.8)
        axs[1, j].axhline(-fp.touchdown[1 - j] / DEG, color="0.4", ls="-.", lw=0.8)
        axs[1, j].set_xlabel("time [s]")
        for i in range(2):
            _event_lines(axs[i, j], ev, labels=(i == 0 and j == 0))
    axs[0, 0].legend(fontsize=6.5)
    lo = fp.liftoff / DEG
    fig.suptitle(f"Fig. 3.11 — leg lengths and angles: touchdown (16°, 12°), lift-off ({lo[0]:.6f}°, "
                 f"{lo[1]:.6f}°) = −(γ_f^td, γ_b^td)")
    _save(fig, out, "fig3_11_legs", dpi, written)
    _csv(out, "fig3_11_legs", ["t_s", "l_back_m", "l_front_m", "gamma_back_deg", "gamma_front_deg",
                               "contact_back", "contact_front"],
         np.column_stack([t, tr.leg_length, tr.leg_angle / DEG, tr.contact.astype(int)]), written)


def _plot_family_angles(ax, fd, color, mask=None, label=None, lw=1.4, switches=True, both_styles=True):
    br = fd.branch()
    m_all = np.ones(fd.n, bool) if mask is None else mask
    for b in sorted(set(br)):
        m = m_all & (br == b)
        if m.sum() < 1:
            continue
        ls_b, ls_f = ("-", "--") if b == 0 else ("-", "--")
        alpha = 1.0 if b == 0 else 0.55
        th = np.where(m, fd.thetadot / DEG, np.nan)
        ax.plot(th, np.where(m, fd.gamma_b / DEG, np.nan), ls=ls_b, color=color, lw=lw, alpha=alpha,
                label=label if b == 0 else None)
        ax.plot(th, np.where(m, fd.gamma_f / DEG, np.nan), ls=ls_f, color=color, lw=lw, alpha=alpha)
    if switches:
        _mark_switches(ax, fd, "gb", mask=m_all, label=False, color=color)
        _mark_switches(ax, fd, "gf", mask=m_all, label=False, color=color)


def fig4_1_4_2(d, out, dpi, written):
    plt = _plt()
    fd = d["full"][1.0]
    br = fd.branch()
    fig, axs = plt.subplots(1, 2, figsize=(10, 4.3))
    for a, wmax in zip(axs, (400.0, None)):
        for b, name, col in ((0, "branch from the pronk (internal)", "C0"),
                             (1, "after the fold (external)", "C1")):
            m = br == b
            if wmax is not None:
                m &= fd.thetadot <= wmax * DEG
            if not m.any():
                continue
            th = np.where(m, fd.thetadot / DEG, np.nan)
            a.plot(th, np.where(m, fd.gamma_b / DEG, np.nan), "-", color=col, lw=1.5, label=f"γ_b^td, {name}")
            a.plot(th, np.where(m, fd.gamma_f / DEG, np.nan), "--", color=col, lw=1.5, label=f"γ_f^td, {name}")
        mask = np.ones(fd.n, bool) if wmax is None else fd.thetadot <= wmax * DEG
        _mark_switches(a, fd, "gb", mask=mask)
        _mark_switches(a, fd, "gf", mask=mask, label=False)
        first = True
        for sc in d["scans"]:
            for s in sc["solutions"]:
                a.plot([sc["thetadot"] / DEG] * 2, [s["gamma_b"] / DEG, s["gamma_f"] / DEG], "kx", ms=6,
                       label="grid search (Newton from residual minima)" if first else None)
                first = False
        for k in fd.folds:
            a.axvline(fd.thetadot[k] / DEG, color="0.5", ls=":", lw=0.8)
            a.annotate(f"fold {fd.thetadot[k] / DEG:.0f}°/s", (fd.thetadot[k] / DEG, a.get_ylim()[0]),
                       fontsize=7, ha="right", va="bottom", rotation=90)
        a.set_xlabel("apex pitch rate θ̇ [deg/s]")
        a.set_ylabel("touchdown angle [deg]")
        if wmax is not None:
            a.set_xlim(0, wmax)
    axs[0].set_title("θ̇ ≤ 400°/s: the \"eye\" and the external branch")
    axs[1].set_title("the whole traced family: one curve, folding back at high θ̇")
    axs[0].legend(fontsize=6.5, loc="upper right")
    fig.suptitle("Fig. 4.1 — symmetric fixed points at ẋ = 1 m/s, y = 0.35 m "
                 f"(energy {fd.energy.min():.1f}–{fd.energy.max():.1f} J)")
    _save(fig, out, "fig4_1_family_1mps", dpi, written)
    _family_csv(out, "fig4_1_family_1mps", [("traced", fd)], written)
    srows = []
    for sc in d["scans"]:
        for s in sc["solutions"]:
            srows.append([sc["thetadot"] / DEG, s["gamma_b"] / DEG, s["gamma_f"] / DEG, s["theta"], s["label"],
                          s["rho"], s["full_residual"], "" if s["branch"] is None else s["branch"]])
    _csv(out, "fig4_1_search", ["thetadot_degps", "gamma_b_td_deg", "gamma_f_td_deg", "theta_rad", "sequence",
                                "rho", "full_residual", "branch_of_traced_family"], srows, written)

    # Fig. 4.2: stick figures
    mem = d["fig42"]
    fig = plt.figure(figsize=(12.5, 4.0))
    gsp = fig.add_gridspec(1, 1 + max(1, len(mem)), width_ratios=[1] + [2.2] * max(1, len(mem)), wspace=0.3)
    a0 = fig.add_subplot(gsp[0])
    m = fd.thetadot <= 400 * DEG
    for b, col in ((0, "C0"), (1, "C1")):
        mm = m & (br == b)
        a0.plot(np.where(mm, fd.thetadot / DEG, np.nan), np.where(mm, fd.gamma_b / DEG, np.nan), "-", color=col)
        a0.plot(np.where(mm, fd.thetadot / DEG, np.nan), np.where(mm, fd.gamma_f / DEG, np.nan), "--", color=col)
    rows = []
    names = ["internal", "external"]
    for i, (fpm, tr) in enumerate(mem):
        col = "C0" if i == 0 else "C1"
        a0.plot([fpm.state[3] / DEG] * 2, fpm.touchdown / DEG, "o", color=col, ms=6)
        a = fig.add_subplot(gsp[i + 1])
        rows += _stick_figure(a, tr, d["params"], col, n=9, tag=names[i])
        a.set_title(f"{names[i]} branch: γ^td = ({fpm.touchdown[0] / DEG:.2f}°, {fpm.touchdown[1] / DEG:.2f}°)\n"
                    f"{SEQ_NAMES.get(fpm.stride.label, fpm.stride.label)}, ρ = {fpm.stability.spectral_radius:.3f}")
    a0.set_xlabel("θ̇ [deg/s]")
    a0.set_ylabel("touchdown angle [deg]")
    a0.set_title("Fig. 4.1 (small)")
    fig.suptitle("Fig. 4.2 — Scout II bounding at ẋ = 1 m/s, y = 0.35 m, θ̇ = 120°/s: two fixed points "
                 "(snapshots over one stride, light → dark; dotted legs in flight)", y=1.02)
    _save(fig, out, "fig4_2_snapshots", dpi, written)
    _csv(out, "fig4_2_snapshots", ["branch", "t_s", "x_m", "y_m", "theta_rad", "hip_b_x", "hip_b_y", "toe_b_x",
                                   "toe_b_y", "hip_f_x", "hip_f_y", "toe_f_x", "toe_f_y"], rows, written)


def _body(tr, params, k):
    x, y, th = tr.q[k]
    L = params.L
    hb = np.array([x - L * math.cos(th), y - L * math.sin(th)])
    hf = np.array([x + L * math.cos(th), y + L * math.sin(th)])
    out = [hb, hf]
    for j, h in enumerate((hb, hf)):
        l, g = tr.leg_length[k, j], tr.leg_angle[k, j]
        out.append(h + l * np.array([math.sin(g), -math.cos(g)]))
    return out  # hb, hf, toe_b, toe_f


def _stick_figure(ax, tr, params, color, n=9, tag=""):
    import matplotlib.colors as mcolors
    ks = np.linspace(0, tr.t.size - 1, n).astype(int)
    base = np.array(mcolors.to_rgb(color))
    rows = []
    for i, k in enumerate(ks):
        f = 0.25 + 0.75 * i / max(1, n - 1)
        c = tuple(1 - f * (1 - base))
        hb, hf, tb, tf = _body(tr, params, k)
        ax.plot([hb[0], hf[0]], [hb[1], hf[1]], "-", color=c, lw=3, solid_capstyle="round")
        for j, (h, t) in enumerate(((hb, tb), (hf, tf))):
            ax.plot([h[0], t[0]], [h[1], t[1]], color=c, lw=1.4 if tr.contact[k, j] else 0.9,
                    ls="-" if tr.contact[k, j] else (0, (2, 1)))
        ax.plot(tr.q[k, 0], tr.q[k, 1], "o", color=c, ms=3)
        rows.append([tag, tr.t[k], *tr.q[k], *hb, *tb, *hf, *tf])
    ax.axhline(0, color="k", lw=1)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_ylim(-0.03, 0.5)
    return rows


def fig4_3_4_4(d, out, dpi, written):
    plt = _plt()
    cfg = d["cfg"]
    speeds = cfg.fig43_speeds
    cols = _colors(len(speeds))
    fig, axs = plt.subplots(1, 2, figsize=(11, 4.6))
    for col, v in zip(cols, speeds):
        fd = d["dense"][(0.35, v)]
        m = fd.branch() == 0
        e = fd.energy[m]
        _plot_family_angles(axs[0], fd, col, mask=m, label=f"{v:g} m/s: E ∈ [{e.min():.1f}, {e.max():.1f}] J")
        if v in d["full"]:
            ff = d["full"][v]
            _plot_family_angles(axs[1], ff, col, label=f"{v:g} m/s: E ∈ [{ff.energy.min():.1f}, "
                                f"{ff.energy.max():.1f}] J, θ̇ ≤ {ff.thetadot.max() / DEG:.0f}°/s")
            for k in ff.folds:
                axs[1].plot([ff.thetadot[k] / DEG], [ff.gamma_b[k] / DEG], "s", color=col, ms=4)
        for fe in d["external"].get(v, []):
            for g in (fe.gamma_b, fe.gamma_f):
                axs[1].plot(fe.thetadot / DEG, g / DEG, ":", color=col, lw=1.3)
    axs[0].plot([], [], "k-", label="γ_b^td")
    axs[0].plot([], [], "k--", label="γ_f^td")
    axs[0].plot([], [], "kD", mfc="none", label="sequence changes")
    axs[0].set_title(f"branch from the pronk, θ̇ ≤ {cfg.dense[0]:.0f}°/s")
    if any(d["full"][v].folds for v in speeds if v in d["full"]):
        axs[1].plot([], [], "ks", ms=4, label="fold")
    if d["external"]:
        axs[1].plot([], [], "k:", lw=1.3, label="separate external branch (grid search, traced both ways)")
    axs[1].set_title("whole traced families (faint: after a fold) and external branches")
    for a in axs:
        a.set_xlabel("apex pitch rate θ̇ [deg/s]")
        a.set_ylabel("touchdown angle [deg]")
        a.legend(fontsize=6, loc="best")
    fig.suptitle("Fig. 4.3 — symmetric fixed points at y = 0.35 m for ẋ = "
                 f"{speeds[0]:g} … {speeds[-1]:g} m/s ([E_min, E_max] in the legend)")
    _save(fig, out, "fig4_3_families", dpi, written)
    sets = [(f"dense_{v:g}", d["dense"][(0.35, v)]) for v in speeds]
    sets += [(f"full_{v:g}", d["full"][v]) for v in speeds if v in d["full"]]
    sets += [(f"external_{v:g}_{'up' if i == 0 else 'down'}", fe) for v in speeds
             for i, fe in enumerate(d["external"].get(v, []))]
    _family_csv(out, "fig4_3_families", sets, written)

    fig, ax = plt.subplots(figsize=(6.2, 5.2))
    for col, v in zip(cols, speeds):
        fd = d["dense"][(0.35, v)]
        m = fd.branch() == 0
        ax.plot(fd.gamma_b[m] / DEG, fd.gamma_f[m] / DEG, "-", color=col, lw=1.5, label=f"{v:g} m/s")
        ax.plot([fd.gamma_b[0] / DEG], [fd.gamma_f[0] / DEG], "o", color=col, ms=4)
        for sw in fd.switches:
            if m[sw["index"]]:
                ax.plot([sw["gamma_b"] / DEG], [sw["gamma_f"] / DEG], "D", mfc="none", mec=col, ms=5)
    lim = [min(ax.get_xlim()[0], ax.get_ylim()[0]), max(ax.get_xlim()[1], ax.get_ylim()[1])]
    ax.plot(lim, lim, color="0.5", lw=0.8, ls=":", label="γ_b = γ_f (pronking)")
    ax.plot([], [], "ko", ms=4, label="θ̇ → 0 end")
    ax.plot([], [], "kD", mfc="none", label="sequence changes")
    ax.set_xlabel("back touchdown angle γ_b^td [deg]")
    ax.set_ylabel("front touchdown angle γ_f^td [deg]")
    ax.set_title(f"Fig. 4.4 — the families of Fig. 4.3 in the (γ_b, γ_f) plane, θ̇ ≤ {cfg.dense[0]:.0f}°/s")
    ax.legend(fontsize=7)
    _save(fig, out, "fig4_4_families_angles", dpi, written)
    _family_csv(out, "fig4_4_families_angles", [(f"dense_{v:g}", d["dense"][(0.35, v)]) for v in speeds], written)


def fig4_5(d, out, dpi, written):
    plt = _plt()
    p = d["params"]
    y = 0.35
    fig, ax = plt.subplots(figsize=(7, 5))
    rows = []
    xi = np.linspace(0, 2 * np.pi, 361)
    levels = np.arange(70.0, 200.0 + 1e-9, 10.0)
    cm = plt.get_cmap("coolwarm")
    for E in levels:
        r = 2 * (E - p.m * p.g * y)
        if r <= 0:
            continue
        xd = np.sqrt(r / p.m) * np.cos(xi)
        thd = np.sqrt(r / p.I) * np.sin(xi)
        ax.plot(xd, thd / DEG, color=cm((E - 70) / 130), lw=0.9)
        ax.annotate(f"{E:.0f} J", (xd[135], thd[135] / DEG), fontsize=6, color=cm((E - 70) / 130), ha="right")
        rows += [["ellipse", E, a, b / DEG, E] for a, b in zip(xd[::4], thd[::4])]
    speeds = [v for v in d["cfg"].fig43_speeds if v <= 3.5]
    marks = "os^vD<>"
    for i, v in enumerate(speeds):
        fd = d["dense"][(0.35, v)]
        m = (fd.branch() == 0) & (fd.energy <= levels[-1] + 1e-9)
        show = m & (np.arange(fd.n) % 3 == 0)
        sc = ax.scatter(np.full(show.sum(), v), fd.thetadot[show] / DEG, c=fd.energy[show], cmap="coolwarm", vmin=70,
                        vmax=200, marker=marks[i % len(marks)], s=16, edgecolors="k", linewidths=0.3,
                        label=f"fixed points, {v:g} m/s", zorder=4)
        rows += [["fixed_point", np.nan, v, t / DEG, e] for t, e in zip(fd.thetadot[m], fd.energy[m])]
    ax.axhline(0, color="k", lw=0.5)
    ax.axvline(0, color="k", lw=0.5)
    ax.set_xlabel("forward speed ẋ [m/s]")
    ax.set_ylabel("pitch rate θ̇ [deg/s]")
    ax.set_title("Fig. 4.5 — apex energy E = ½mẋ² + ½Iθ̇² + mgy, levels 70–200 J at y = 0.35 m, "
                 "with the fixed points (colour = E, every third point)", fontsize=8.5)
    fig.colorbar(sc, ax=ax, label="fixed-point energy [J]")
    ax.legend(fontsize=6.5, loc="lower left")
    _save(fig, out, "fig4_5_energy_ellipses", dpi, written)
    _csv(out, "fig4_5_energy_ellipses", ["kind", "E_level_J", "xdot_mps", "thetadot_degps", "energy_J"], rows,
         written)


def fig4_6(d, out, dpi, written):
    plt = _plt()
    fd = d["dense"][(0.35, 1.0)]
    m = fd.branch() == 0
    fig, axs = plt.subplots(1, 2, figsize=(12, 4.6), gridspec_kw=dict(width_ratios=[1.6, 1]))
    t = np.linspace(0, 2 * np.pi, 400)
    rows = []
    for a, zoom in zip(axs, (False, True)):
        a.plot(np.cos(t), np.sin(t), "k-", lw=0.8, label="unit circle")
        for k in np.where(m)[0]:
            ev = fd.eig[k]
            u = np.argmin(np.abs(ev - fd.unit[k])) if np.isfinite(fd.unit[k]) else -1
            others = np.delete(ev, u) if u >= 0 else ev
            sc = a.scatter(others.real, others.imag, c=np.full(others.size, fd.thetadot[k] / DEG), cmap="jet",
                           vmin=0, vmax=fd.thetadot[m].max() / DEG, s=7)
            if u >= 0:
                a.plot(ev[u].real, ev[u].imag, "kx", ms=4, label="energy eigenvalue (= 1)" if k == 0 else None)
            if not zoom:
                rows.append([fd.thetadot[k] / DEG, *[v for z in ev for v in (z.real, z.imag)], int(u)])
        a.set_aspect("equal")
        a.set_xlabel("Re λ")
        a.set_ylabel("Im λ")
        if zoom:
            a.set_xlim(-1.6, 1.6)
            a.set_ylim(-1.3, 1.3)
            a.set_title("zoom on the unit circle")
        else:
            re = fd.eig[m].real
            a.set_xlim(min(-1.6, re.min() - 0.3), re.max() + 0.3)
            a.set_ylim(-1.8, 1.8)
            a.set_title(f"eigenvalues of A, ρ ≥ {fd.rho[m].min():.3f} for every θ̇ (unstable)")
    axs[0].legend(fontsize=7, loc="upper left")
    fig.colorbar(sc, ax=list(axs), label="pitch rate θ̇ [deg/s] (blue → red)")
    fig.suptitle(f"Fig. 4.6 — root locus along the family at ẋ = 1 m/s, y = 0.35 m, "
                 f"θ̇ = {fd.thetadot[m].min() / DEG:.0f}…{fd.thetadot[m].max() / DEG:.0f}°/s")
    _save(fig, out, "fig4_6_root_locus", dpi, written)
    _csv(out, "fig4_6_root_locus", ["thetadot_degps", "eig1_re", "eig1_im", "eig2_re", "eig2_im", "eig3_re",
                                    "eig3_im", "eig4_re", "eig4_im", "energy_eig_index"], rows, written)


def _rho_plot(ax, fd, col, label):
    m = fd.branch() == 0
    ax.semilogy(np.where(m, fd.thetadot / DEG, np.nan), np.where(m, fd.rho, np.nan), "-", color=col, lw=1.4,
                label=label)
    st = m & fd.stable
    if st.any():
        ax.semilogy(np.where(st, fd.thetadot / DEG, np.nan), np.where(st, fd.rho, np.nan), "-", color=col, lw=3.5,
                    alpha=0.5)
    _mark_switches(ax, fd, "rho", mask=m, label=False, color=col)


def _rho_figure(plt, curves, title, out, name, dpi, written):
    """Largest non-unit |λ| vs pitch rate for several families (Figs. 4.7, 4.8)."""
    fig, ax = plt.subplots(figsize=(7, 4.6))
    for col, fd, label in curves:
        m = fd.branch() == 0
        _rho_plot(ax, fd, col, f"{label} (min {fd.rho[m].min():.3f})")
    ax.axhline(1, color="k", lw=1, ls=":")
    ax.plot([], [], "kD", mfc="none", label="sequence changes")
    ax.plot([], [], "k-", lw=3.5, alpha=0.5, label="stable (ρ < 1)")
    ax.set_xlabel("apex pitch rate θ̇ [deg/s]")
    ax.set_ylabel("largest non-unit |λ| of A")
    ax.set_title(title)
    ax.legend(fontsize=7)
    _save(fig, out, name, dpi, written)


def fig4_7_4_8(d, out, dpi, written):
    plt = _plt()
    cfg = d["cfg"]
    speeds = cfg.fig43_speeds
    _rho_figure(plt, [(c, d["dense"][(0.35, v)], f"{v:g} m/s") for c, v in zip(_colors(len(speeds)), speeds)],
                "Fig. 4.7 — largest non-unit eigenvalue, y = 0.35 m (the thesis caption's \"1 m\" is a typo)",
                out, "fig4_7_eigenvalue_vs_speed", dpi, written)
    _family_csv(out, "fig4_7_eigenvalue_vs_speed", [(f"{v:g}", d["dense"][(0.35, v)]) for v in speeds], written)

    hs = cfg.fig48_heights
    _rho_figure(plt, [(c, d["dense"][(y, 3.0)], f"y = {y:g} m") for c, y in zip(_colors(len(hs), "cividis"), hs)],
                f"Fig. 4.8 — largest non-unit eigenvalue at ẋ = 3 m/s for apex heights {hs[0]:g} … {hs[-1]:g} m",
                out, "fig4_8_eigenvalue_vs_height", dpi, written)

    _family_csv(out, "fig4_8_eigenvalue_vs_height", [(f"{y:g}", d["dense"][(y, 3.0)]) for y in hs], written)


def stability_map(d, out, dpi, written):
    plt = _plt()
    from matplotlib.colors import LogNorm
    cfg = d["cfg"]
    speeds = np.array(cfg.map_speeds)
    thd_grid = np.arange(0.0, cfg.dense[0] + 1e-9, 2.0)
    fig, axs = plt.subplots(1, len(cfg.map_heights), figsize=(5.2 * len(cfg.map_heights), 4.4), sharey=True)
    axs = np.atleast_1d(axs)
    rows = []
    for a, y in zip(axs, cfg.map_heights):
        Z = np.full((thd_grid.size, speeds.size), np.nan)
        sw_x, sw_t = [], []
        for j, v in enumerate(speeds):
            fd = d["dense"][(y, v)]
            m = fd.branch() == 0
            th, rh = fd.thetadot[m] / DEG, fd.rho[m]
            inside = (thd_grid >= th.min()) & (thd_grid <= th.max())
            Z[inside, j] = np.exp(np.interp(thd_grid[inside], th, np.log(rh)))
            for sw in fd.switches:
                if m[sw["index"]] and sw["frm"] == "double_stance" and sw["to"] == "mid_flight":
                    sw_x.append(v)
                    sw_t.append(sw["thetadot"] / DEG)
                    break
            rows += [[y, v, t, z] for t, z in zip(thd_grid, Z[:, j])]
        pc = a.pcolormesh(speeds, thd_grid, Z, shading="nearest", cmap="RdYlGn_r",
                          norm=LogNorm(vmin=0.5, vmax=20), rasterized=True)
        if np.nanmin(Z) < 1 < np.nanmax(Z) and speeds.size > 1:
            a.contour(speeds, thd_grid, np.nan_to_num(Z, nan=1e3), levels=[1.0], colors="k", linewidths=1.6)
        if sw_x:
            a.plot(sw_x, sw_t, "w--", lw=1.2, label="double stance → mid-stride flight")
        a.plot([], [], "k-", lw=1.6, label="ρ = 1 (stable inside)")
        a.set_title(f"y = {y:g} m")
        a.set_xlabel("forward speed ẋ [m/s]")
        a.legend(fontsize=6.5, loc="upper right")
    axs[0].set_ylabel("apex pitch rate θ̇ [deg/s]")
    fig.colorbar(pc, ax=list(axs), label="largest non-unit |λ| of A (log scale)")
    fig.suptitle(f"Stability map of the symmetric bound (families traced at {speeds.size} speeds, "
                 f"ẋ = {speeds[0]:g} … {speeds[-1]:g} m/s)")
    _save(fig, out, "stability_map", dpi, written)
    _csv(out, "stability_map", ["y_m", "xdot_mps", "thetadot_degps", "rho"], rows, written)


def animation(d, out, written):
    plt = _plt()
    from matplotlib.animation import FuncAnimation, PillowWriter
    fp, tr = d["gif"]
    p = d["params"]
    st = fp.stability
    fig, ax = plt.subplots(figsize=(7, 2.8))
    x0, x1 = tr.q[0, 0] - 0.45, tr.q[-1, 0] + 0.45
    ax.set_xlim(x0, x1)
    ax.set_ylim(-0.02, 0.5)
    ax.set_aspect("equal")
    ax.axhline(0, color="k", lw=1)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    word = "stable" if st.stable else "least unstable member found (no stable member)"
    ax.set_title(f"{word} bound (slow motion): y = {fp.state[0]:.2f} m, ẋ = {fp.state[2]:g} m/s, "
                 f"θ̇ = {fp.state[3] / DEG:.1f}°/s, "
                 f"γ = ({fp.touchdown[0] / DEG:.2f}°, {fp.touchdown[1] / DEG:.2f}°), ρ = {st.spectral_radius:.3f}",
                 fontsize=7.5)
    torso, = ax.plot([], [], "-", color="C0", lw=5, solid_capstyle="round")
    legb, = ax.plot([], [], "-", color="C3", lw=2)
    legf, = ax.plot([], [], "-", color="C2", lw=2)
    com, = ax.plot([], [], "ko", ms=4)
    trail, = ax.plot([], [], "k:", lw=0.8)
    txt = ax.text(0.01, 0.92, "", transform=ax.transAxes, fontsize=7)
    rows = []

    def draw(k):
        hb, hf, tb, tf = _body(tr, p, k)
        torso.set_data([hb[0], hf[0]], [hb[1], hf[1]])
        legb.set_data([hb[0], tb[0]], [hb[1], tb[1]])
        legf.set_data([hf[0], tf[0]], [hf[1], tf[1]])
        legb.set_linestyle("-" if tr.contact[k, 0] else ":")
        legf.set_linestyle("-" if tr.contact[k, 1] else ":")
        com.set_data([tr.q[k, 0]], [tr.q[k, 1]])
        trail.set_data(tr.q[:k + 1, 0], tr.q[:k + 1, 1])
        phase = {(0, 0): "double flight", (1, 0): "back stance", (1, 1): "double stance", (0, 1): "front stance"}
        txt.set_text(f"t = {tr.t[k]:.3f} s   {phase[tuple(int(c) for c in tr.contact[k])]}")
        return torso, legb, legf, com, trail, txt

    for k in range(tr.t.size):
        hb, hf, tb, tf = _body(tr, p, k)
        rows.append([tr.t[k], *tr.q[k], *tr.qd[k], *hb, *tb, *hf, *tf, *tr.contact[k].astype(int)])
    anim = FuncAnimation(fig, draw, frames=tr.t.size, blit=True)
    path = out / "bound_stable.gif"
    anim.save(path, writer=PillowWriter(fps=20), dpi=80)
    plt.close(fig)
    written.append(path)
    _csv(out, "bound_stable", ["t_s", "x_m", "y_m", "theta_rad", "xdot_mps", "ydot_mps", "thetadot_radps",
                               "hip_b_x", "hip_b_y", "toe_b_x", "toe_b_y", "hip_f_x", "hip_f_y", "toe_f_x",
                               "toe_f_y", "contact_b", "contact_f"], rows, written)


def make_all(d, out: Path):
    """Write every figure of :func:`compute`'s results to ``out``; returns the files written."""
    from ..core.params import Scout2Params
    if "params" not in d:
        d["params"] = Scout2Params()
    dpi = d["cfg"].dpi
    written = []
    fig3_4_3_5(d, out, dpi, written)
    fig3_7(d, out, dpi, written)
    fig3_10_3_11(d, out, dpi, written)
    fig4_1_4_2(d, out, dpi, written)
    fig4_3_4_4(d, out, dpi, written)
    fig4_5(d, out, dpi, written)
    fig4_6(d, out, dpi, written)
    fig4_7_4_8(d, out, dpi, written)
    stability_map(d, out, dpi, written)
    animation(d, out, written)
    return written


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m stridemap.thesis.figures",
                                 description="Regenerate the thesis figures (PNG + CSV) with stridemap.")
    ap.add_argument("--out", default="figures", help="output directory (created)")
    ap.add_argument("--quick", action="store_true", help="reduced data, same plots (for tests)")
    ap.add_argument("--jobs", type=int, default=min(2, os.cpu_count() or 1),
                    help="worker processes (default: 2 or the CPU count)")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    args = ap.parse_args(argv)
    try:
        import matplotlib  # noqa: F401
        import PIL  # noqa: F401
    except ImportError as exc:
        print(f"error: the figures need the plot extra ({exc.name} is missing): pip install 'stridemap[plot]'",
              file=sys.stderr)
        return 2
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    cfg = Config(quick=args.quick)
    d = compute(cfg, jobs=args.jobs, progress=not args.no_progress)
    t1 = time.perf_counter()
    files = make_all(d, out)
    t2 = time.perf_counter()
    size = sum(f.stat().st_size for f in files)
    print(f"wrote {len(files)} files to {out}/ ({size / 1e6:.2f} MB): computation {t1 - t0:.1f} s, "
          f"plots {t2 - t1:.1f} s, total {t2 - t0:.1f} s")
    for f in files:
        print(f"  {f.name}  ({f.stat().st_size / 1e3:.0f} kB)")
    return 0


if __name__ == "__main__":
    # run through the importable module so that worker processes can unpickle its functions
    from stridemap.thesis.figures import main as _main
    sys.exit(_main())
