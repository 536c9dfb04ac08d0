"""Write docs/control.md and its figures: stride-to-stride control of the Scout II bound.

Usage::

    python docs/make_control.py                       # the document (a few minutes on 2 cores)
    python docs/make_control.py --quick --out /tmp/c.md --figures /tmp/fig   # reduced grids (the test)
    python docs/make_control.py --stores build/basins # keep the basin sweep stores (resumable)

The basins run through the sweep engine (``stridemap.sweeps.engine.run_sweep``, task ``basin``): on a
dask LocalCluster of ``--workers`` processes by default, in this process with ``--quick`` (or
``--local``). Their specs are written next to the document (``docs/specs/basin_*.toml``).

Every number in the document is computed here with the package defaults (Table 2.3,
k = 7040 N/m per virtual leg, passive, compiled map). The ``stridemap control`` commands
quoted are run through the command-line interface and their output is printed as it came.
Finite differences appear here only as the independent check of the closed-loop eigenvalues.
"""
from __future__ import annotations

import argparse
import functools
import contextlib
import io
import itertools
import math
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

from stridemap import ReturnMap  # noqa: E402
from stridemap.control.basin import CellResult, summarise  # noqa: E402
from stridemap.cli.app import main as cli_main  # noqa: E402
from stridemap.control import (DeadbeatController, PassiveController, TerrainDeadbeatController,  # noqa: E402
                               lqr, place, project_to_energy_level, simulate)
from stridemap.sweeps.engine import basin_spec, open_store, run_sweep  # noqa: E402
from stridemap.sweeps.spec import load_spec  # noqa: E402
from stridemap.control import terrain  # noqa: E402
from stridemap.solvers.fixedpoint import fixed_touchdown, symmetric  # noqa: E402
from stridemap.util.atomic import write_atomic as _write_atomic  # noqa: E402

write_atomic = functools.partial(_write_atomic, parents=True)

DEG = math.pi / 180
FIG310 = ([16 * DEG, 12 * DEG], [0.38, 0.0, 1.4, 2.0944])
Q310 = np.diag([1 / 0.02 ** 2, 1 / 0.05 ** 2, 1 / 0.2 ** 2])   # Bryson: 0.02 rad, 0.05 m/s, 0.2 rad/s
R310 = np.eye(2) / (5 * DEG) ** 2                               # 5 deg per touchdown angle
CLI = {
    "lqr": "stridemap control scout2 --touchdown-deg 16 12 --guess 0.38,0,1.4,2.0944 --design lqr "
           "--q 2500,400,25 --r 131.3,131.3",
    "place": "stridemap control scout2 --apex-height 0.35 --speed 1 --pitch-rate-deg 120 --design place "
             "--poles 0.3,0.2,0.1",
    "steps": "stridemap control scout2 --touchdown-deg 16 12 --guess 0.38,0,1.4,2.0944 --design lqr "
             "--q 2500,400,25 --r 131.3,131.3 --step-limits 20",
}
OUTCOME_COLOURS = {"converged": "#2b8cbe", "survived": "#a6bddb", "no_state": "#ffffff",
                   "ToeStubError": "#e34a33", "ExtraTouchdownError": "#fdbb84", "NoApexError": "#756bb1",
                   "PitchOverError": "#31a354", "GroundContactError": "#636363", "InadmissibleState": "#000000"}

def run_cli(cmd: str) -> str:
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        rc = cli_main(cmd.split()[1:])
    if rc != 0:
        raise SystemExit(f"{cmd} failed with status {rc}")
    return buf.getvalue().rstrip()


def fmt_eigs(w):
    return ", ".join(f"{z.real:.4f}{z.imag:+.4f}j" if abs(z.imag) > 1e-12 else f"{z.real:.4f}" for z in w)


def fd_closed_loop_eigs(P, c, h=1e-6):
    """Eigenvalues of the finite-difference Jacobian of x ↦ P(x, u* − K(x − x*)) on the energy level."""
    x = c.state_ref
    J = np.zeros((x.size, x.size))
    for i in range(x.size):
        e = np.zeros(x.size)
        e[i] = h
        J[:, i] = (P(x + e, c.linear_input(x + e)) - P(x - e, c.linear_input(x - e))) / (2 * h)
    w = np.linalg.eigvals(c.coordinate_map @ J @ c.basis)
    return w[np.argsort(-np.abs(w))]


def outcome_str(run, target):
    if run.converged_at is not None:
        return f"converged in {run.converged_at}"
    if run.failure:
        return f"{run.failure} at stride {run.failure_stride}"
    err = np.max(np.abs(run.states[-1] - target) / np.maximum(np.abs(target), 0.1))
    return f"survived {len(run.inputs)}, not converged (rel. error {err:.2g})"


def perturbations(P, fp, corners):
    """±5 % of each state (θ, zero at x*, by ±0.05 rad), projected back onto the energy level."""
    x, E = fp.state, fp.energy
    out = []
    if corners:
        for sy, sth, sthd in itertools.product((-1, 1), repeat=3):
            d = np.array([sy * 0.05 * x[0], sth * 0.05, 0.0, sthd * 0.05 * x[3]])
            lab = f"y{'+-'[sy < 0]}5%, θ{'+-'[sth < 0]}0.05 rad, θ̇{'+-'[sthd < 0]}5%"
            out.append((lab, project_to_energy_level(P, x + d, E, "xdot")))
    else:
        names = ("y", "θ", "ẋ", "θ̇")
        for i, sg in itertools.product(range(4), (-1, 1)):
            d = np.zeros(4)
            d[i] = sg * (0.05 if i == 1 else 0.05 * abs(x[i]))
            lab = f"{names[i]} {'+-'[sg < 0]}{'0.05 rad' if i == 1 else '5%'}"
            out.append((lab, project_to_energy_level(P, x + d, E, "y" if i == 2 else "xdot")))
    return out


def basin_figure(b, path: Path, title: str):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch

    kinds = [k for k in OUTCOME_COLOURS if k in b.counts] + sorted(set(b.counts) - set(OUTCOME_COLOURS))
    idx = {k: n for n, k in enumerate(kinds)}
    grid = np.vectorize(idx.get)(b.outcomes).astype(float)
    cmap = ListedColormap([OUTCOME_COLOURS.get(k, "#cccccc") for k in kinds])
    fig, axes = plt.subplots(1, 2, figsize=(10, 4), constrained_layout=True)
    ext = [b.b_values[0], b.b_values[-1], np.degrees(b.a_values[0]), np.degrees(b.a_values[-1])]
    axes[0].imshow(grid, origin="lower", aspect="auto", extent=ext, cmap=cmap, vmin=-0.5, vmax=len(kinds) - 0.5,
                   interpolation="nearest")
    axes[0].legend(handles=[Patch(color=OUTCOME_COLOURS.get(k, "#cccccc"), label=f"{k} ({b.counts[k]})")
                            for k in kinds], fontsize=7, loc="upper right")
    strides = np.where(b.outcomes == "converged", b.strides, np.nan)
    im = axes[1].imshow(strides, origin="lower", aspect="auto", extent=ext, cmap="viridis", interpolation="nearest")
    fig.colorbar(im, ax=axes[1], label="strides to converge")
    for ax in axes:
        ax.plot(b.spec.state[0], np.degrees(b.spec.state[3]), "k+", ms=12)
        ax.set_xlabel("apex height y [m]")
        ax.set_ylabel("apex pitch rate θ̇ [deg/s]")
    axes[0].set_title(f"{title}: outcome (area {b.area_fraction:.1%})", fontsize=9)
    axes[1].set_title("strides to converge (rel. 1e-6)", fontsize=9)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    write_atomic(path, buf.getvalue())


def eig_figure(rows, path: Path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(5, 5), constrained_layout=True)
    t = np.linspace(0, 2 * np.pi, 400)
    ax.plot(np.cos(t), np.sin(t), "k-", lw=0.8)
    for (label, open_w, closed_w), col in zip(rows, plt.rcParams["axes.prop_cycle"].by_key()["color"]):
        ax.plot(open_w.real, open_w.imag, "x", color=col, ms=8, label=f"{label}: passive")
        ax.plot(closed_w.real, closed_w.imag, "o", color=col, mfc="none", ms=8, label=f"{label}: LQR")
    ax.set_aspect("equal")
    ax.set_xlabel("Re λ")
    ax.set_ylabel("Im λ")
    ax.set_title("eigenvalues on the energy level (energy eigenvalue 1 omitted)", fontsize=9)
    ax.legend(fontsize=6, loc="lower left")
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    write_atomic(path, buf.getvalue())


def basin_toml(P, f, opts, n, nmax) -> str:
    """The sweep spec (task ``basin``) of one basin: θ̇ × y around the fixed point f."""
    m = P.model
    L = [f'model = "{m.name}"', 'task = "basin"', "", "[target]   # the fixed point (Newton restarts from it)"]
    L += [f"{k} = {float(v)!r}" for k, v in zip(m.state_names, f.state)]
    L += [f"{k} = {float(v)!r}" for k, v in zip(m.input_names, f.touchdown)]
    L += ["", "[axes]", f"thetadot = {{ start = {float(0.5 * f.state[3])!r}, stop = {float(1.5 * f.state[3])!r}, num = {n} }}",
          f"y = {{ start = {float(0.92 * f.state[0])!r}, stop = {float(1.08 * f.state[0])!r}, num = {n} }}", "", "[options]"]
    for k, v in opts.items():
        L.append(f'{k} = "{v}"' if isinstance(v, str) else f"{k} = [{', '.join(repr(float(z)) for z in v)}]")
    L += [f"max_strides = {nmax}", "converge_tol = 1e-6", ""]
    return "\n".join(L)


def basin_from_store(spec, store):
    """The :class:`stridemap.control.basin.Basin` of a finished basin sweep store."""
    ds = open_store(store).load()
    if (ds.error_code.values != 0).any():
        raise SystemExit(f"basin sweep {store}: {int((ds.error_code.values != 0).sum())} cells failed: "
                         f"{ds.error.values.ravel()[0]}")
    bs = basin_spec(spec)
    a, b = ds[bs.axes[0]].values, ds[bs.axes[1]].values
    res = [CellResult(i, j, str(ds.outcome.values[i, j]), int(ds.strides.values[i, j]),
                      None if np.isnan(ds.start.values[i, j]).any() else tuple(ds.start.values[i, j]))
           for i in range(a.size) for j in range(b.size)]
    return summarise(bs, a, b, res)


def _png(fig, path):
    import matplotlib.pyplot as plt
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    write_atomic(path, buf.getvalue())


def rough_ground(w, P, fp, f_fast, c_lqr, c_pl, q, figdir, figrel, workers):
    """The rough-ground section: step limits by bisection, survival vs step, random terrain."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor
    K = 10 if q else 20
    N, NS = (4, 30) if q else (16, 100)
    sigmas = [1.0, 5.0] if q else [2.0, 3.0, 5.0, 8.0, 12.0]
    deltas = np.linspace(-0.08, 0.05, 9 if q else 53)
    rows = [
        ("Fig. 3.10", "passive", PassiveController(fp.touchdown), fp),
        ("Fig. 3.10", "LQR", c_lqr, fp),
        ("Fig. 3.10", "pole placement", c_pl, fp),
        ("Fig. 3.10", "deadbeat (blind)", DeadbeatController(fp.state, fp.touchdown), fp),
        ("Fig. 3.10", "deadbeat (terrain preview)", TerrainDeadbeatController(fp.state, fp.touchdown), fp),
        ("4 m/s", "passive", PassiveController(f_fast.touchdown), f_fast),
        ("4 m/s", "LQR (defaults)", lqr(P, f_fast.state, f_fast.touchdown), f_fast),
    ]
    m_total = P.params.m
    w("## Rough ground\n")
    w("The ground height under each leg at its next touchdown is an input of the map "
      "(`ReturnMap.evaluate(x, u, ground=[h_back, h_front])`, with its exact column B_h = ∂P/∂h; "
      "`tests/core/test_ground.py` checks it against finite differences in both integrators, and flat ground "
      "against the stored maps of before to the last digit). `control.simulate(..., ground=...)` runs the "
      "closed loop over a sequence of heights (one row per stride) or a callable `ground(n, x_n)`; "
      "heights and y share one vertical reference (the old flat ground at 0).\n")
    w("**Definitions.** *Step of Δ*: the terrain level changes by Δ under both legs at stride 0 and stays "
      "there (Δ < 0 down, Δ > 0 up), starting from the fixed point's apex x*. *Survives k strides*: k strides "
      "with no `StrideError` (toe stub, re-touch, no apex, pitch-over …), no inadmissible apex or input and "
      "no failed deadbeat solve — no further bound on the state, for the reason below. *Limit*: the largest "
      "|Δ| that survives k strides, found by doubling |Δ| from 2 mm (to at most 160 mm) until a run fails and "
      "then bisecting between the last survivor and the first failure to 0.25 mm (`terrain.step_limit`; "
      "survival need not be monotone in Δ, so this is the edge of the surviving interval that the doubling "
      f"sequence sees). Here k = {K}. *Random terrain*: every touchdown's ground height i.i.d. normal "
      "N(0, σ²) around the level 0, per leg and per stride; run r draws from "
      "`numpy.random.default_rng([0, r])` (seed 0), so the counts are reproducible run by run "
      f"(`terrain.RandomTerrain`, `terrain.random_survival`); {N} runs of {NS} strides per σ and controller.\n")
    w(f"**What the controllers target after a step.** The template conserves energy over any terrain "
      f"(heights are absolute), so a step down of |Δ| leaves the gait m g |Δ| = {m_total * P.params.g:.1f} J/m · |Δ| "
      "more energy relative to the new ground, a step up takes as much away, and no touchdown-angle law can "
      "change it (Eq. 4.11). No controller can therefore return to x* (shifted to the new level); "
      "each settles, if it survives, on a gait of the new relative energy: "
      "(i) LQR and pole placement keep their law (their gain has no y column: they act on θ, ẋ, θ̇), and "
      "the closed loop settles on its own fixed point of the new energy level — no re-design, the table "
      "says where it went; (ii) the blind deadbeat keeps aiming at x* in absolute coordinates, a state of "
      "the same absolute energy, so it holds the apex at its old absolute height — |Δ| higher above the new "
      "ground after a step down, lower after a step up; (iii) the deadbeat with a terrain preview "
      "(`TerrainDeadbeatController`, told the ground height under each leg's coming touchdown — what a "
      "height map or vision would give the real robot) re-solves its target on the new level: apex height y* "
      "above the new ground, θ*, θ̇*, and ẋ from the conserved energy (it runs faster after a step down, "
      "slower after a step up), and solves over that ground with its exact B and toe clearance. The blind "
      "controllers place the toe for flat ground (the clearance limit assumes ground at 0). On the real "
      "robot the energy-pumping controller (hip torques) would restore the speed; it is not modelled here, "
      "and every limit below is a property of the massless-leg template.\n")
    w(f"### Step limits (k = {K} strides)\n")
    w("| fixed point | controller | largest step down [mm] | first failure beyond it | largest step up [mm] "
      "| first failure beyond it | apex k strides after the largest step down: y above ground [m], ẋ [m/s], θ̇ [°/s] |")
    w("|---|---|---|---|---|---|---|")
    t0 = time.perf_counter()
    limits = {}
    for fpname, cname, c, f in rows:
        dn = terrain.step_limit(P, c, f.state, K, "down")
        up = terrain.step_limit(P, c, f.state, K, "up")
        limits[(fpname, cname)] = (dn, up)

        def then(sl):
            if sl.failed is None:
                return "none up to 160 mm"
            return f"{sl.failure} at stride {sl.failure_stride} ({1000 * sl.failed:.2f} mm)"
        st = dn.settled
        w(f"| {fpname} | {cname} | {1000 * dn.limit:.2f} | {then(dn)} | {1000 * up.limit:.2f} | {then(up)} | "
          f"{st[0] + dn.limit:.4f}, {st[2]:.4f}, {np.degrees(st[3]):.1f} (x*: {f.state[0]:.4f}, {f.state[2]:.4f}, "
          f"{np.degrees(f.state[3]):.1f}) |")
    w("")
    pdn, pup = limits[("Fig. 3.10", "passive")]
    w(f"`{CLI['steps']}` prints the LQR row (add `--design passive | place | deadbeat | terrain-deadbeat` for the "
      f"others). The passive Fig. 3.10 bound (ρ = {fp.stability.spectral_radius:.3f}) has step limits of "
      f"{1000 * pdn.limit:.2f} mm down and {1000 * pup.limit:.2f} mm up over {K} strides (it fails after steps of "
      f"{1000 * pdn.failed:.2f} and {1000 * pup.failed:.2f} mm): any step grows by ρ per stride into a failure. "
      f"The last column is the apex after the {K} strides that followed the "
      f"largest surviving step down — not necessarily a settled gait. "
      f"Step limits computed in {time.perf_counter() - t0:.1f} s.\n")

    # survival vs step height
    t0 = time.perf_counter()

    def strides_survived(arg):
        c, f, d = arg
        return terrain.step_survival(P, c, f.state, K, float(d)).strides
    with ThreadPoolExecutor(max_workers=workers) as ex:
        surv = {(a, b): list(ex.map(strides_survived, [(c, f, d) for d in deltas])) for a, b, c, f in rows}
    fig, ax = plt.subplots(figsize=(10, 4.5), constrained_layout=True)
    for n, (a, b, c, f) in enumerate(rows):
        ax.plot(1000 * deltas, np.array(surv[(a, b)]) + 0.12 * (n - 3), "o-" if a == "4 m/s" else ".-", ms=4,
                label=f"{a}, {b}")
    ax.axvline(0, color="k", lw=0.6)
    ax.set_xlabel("step height Δ [mm] (the level changes by Δ at stride 0 and stays)")
    ax.set_ylabel(f"strides survived (of {K}; curves offset by ±0.4)")
    ax.set_title("survival vs step height", fontsize=9)
    ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.01, 0.5))
    _png(fig, figdir / "rough_steps.png")
    w(f"![survival vs step height]({figrel}/rough_steps.png)\n")
    islands = []
    for a, b, c, f in rows:
        dn, up = limits[(a, b)]
        far = [d for d, n in zip(deltas, surv[(a, b)]) if n == K and (d < -dn.limit - 1e-12 or d > up.limit + 1e-12)]
        if far:
            islands.append(f"{a}, {b} (e.g. Δ = {1000 * far[0]:+.1f} mm)")
    w(f"Strides survived after a step of Δ on a grid of {deltas.size} heights from {1000 * deltas[0]:.0f} to "
      f"{1000 * deltas[-1]:.0f} mm ({time.perf_counter() - t0:.1f} s; made by `make control`). "
      + ("Survival is not monotone in Δ: beyond the bisected limit these survive k strides again on the grid: "
         + "; ".join(islands) + " — the limits above are the edges of the surviving interval around Δ = 0."
         if islands else "On this grid every controller survives exactly inside its bisected limits.") + "\n")

    # random terrain
    t0 = time.perf_counter()
    frac = {}
    with ProcessPoolExecutor(max_workers=workers) as pool:
        for a, b, c, f in rows:
            frac[(a, b)] = [terrain.random_survival(P, c, f.state, terrain.RandomTerrain(sg / 1000, seed=0), N, NS,
                                                    workers=workers, executor=pool) for sg in sigmas]
    w(f"### Random terrain ({N} runs of {NS} strides per σ, seed 0)\n")
    w("Fraction of runs that survive; last column: the failures over all σ, by class.\n")
    w("| fixed point | controller | " + " | ".join(f"σ = {sg:g} mm" for sg in sigmas) + " | failures |")
    w("|---|---|" + "---|" * (len(sigmas) + 1))
    for a, b, c, f in rows:
        tot = {}
        for r in frac[(a, b)]:
            for k, v in r.failures.items():
                tot[k] = tot.get(k, 0) + v
        w(f"| {a} | {b} | " + " | ".join(f"{r.fraction:.0%}" for r in frac[(a, b)]) + " | "
          + (", ".join(f"{k} {v}" for k, v in sorted(tot.items())) or "none") + " |")
    w("")
    fig, ax = plt.subplots(figsize=(9, 4.2), constrained_layout=True)
    for a, b, c, f in rows:
        ax.plot(sigmas, [r.fraction for r in frac[(a, b)]], "o-" if a == "4 m/s" else ".-", label=f"{a}, {b}")
    ax.set_xscale("log")
    ax.set_xlabel("σ of the touchdown ground heights [mm] (i.i.d. normal per leg and stride)")
    ax.set_ylabel(f"fraction of {N} runs surviving {NS} strides")
    ax.set_title("random terrain", fontsize=9)
    ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.01, 0.5))
    _png(fig, figdir / "rough_random.png")
    w(f"![random terrain]({figrel}/rough_random.png)\n")
    w(f"Random terrain computed in {time.perf_counter() - t0:.1f} s ({workers} worker processes).\n")

    # linear prediction from B_h
    w("### Linear prediction from B_h\n")
    w("For a blind linear law the apex deviation obeys Δx_{n+1} = (A − BK) Δx_n + B_h h_n to first order; with "
      "i.i.d. heights of variance σ² its stationary covariance solves a discrete Lyapunov equation on the "
      "energy level (`terrain.terrain_covariance`, exact B_h). RMS per millimetre of σ, predicted and "
      "measured (10 runs × 110 strides at σ = 0.2 mm, first 10 strides dropped):\n")
    w("| fixed point | controller | RMS y [mm/mm] | RMS θ [°/mm] | RMS ẋ [(m/s)/mm] | RMS θ̇ [(°/s)/mm] |")
    w("|---|---|---|---|---|---|")
    scale = np.array([1000.0, np.degrees(1.0), 1.0, np.degrees(1.0)])
    for a, b, c, f in rows:
        if not hasattr(c, "gain"):
            continue
        pred = np.sqrt(np.diag(terrain.terrain_covariance(P, c, 0.001))) * scale
        t = terrain.RandomTerrain(2e-4, seed=1)
        dev = np.concatenate([simulate(P, c, f.state, 110, ground=t.heights(r, 110, P.nu)).states[10:] - f.state
                              for r in range(10)])
        meas = dev.std(axis=0) / 0.2 * scale
        w(f"| {a} | {b} | " + " | ".join(f"{p_:.3g} (sim. {m_:.3g})" for p_, m_ in zip(pred, meas)) + " |")
    w("")
    w("Read with the toe clearance of the gait: at the Fig. 3.10 point the hips are only "
      f"{fp.state[0] - P.params.l0 * np.cos(fp.touchdown[0]):.3f} m (back) and "
      f"{fp.state[0] - P.params.l0 * np.cos(fp.touchdown[1]):.3f} m (front) above the touchdown height, so a "
      "blind controller stubs its toe on a bump of that size however well it regulates the pitch.\n")



# -- energy control on the controlled robot ------------------------------------------------------------
ROBOT_Q = np.diag(1 / np.array([0.01, 0.02, 0.05, 0.2]) ** 2)     # 1 cm, 0.02 rad, 5 cm/s, 0.2 rad/s
ROBOT_R_TD, ROBOT_R_T = 1 / (5 * DEG) ** 2, 1 / 5.0 ** 2           # 5 deg per angle, 5 N m per torque
TD = ("back_touchdown_angle", "front_touchdown_angle")
TQ = ("back_torque", "front_torque")
ROBOT_SX = np.array([0.01, 0.02, 0.05, 0.2])


def robot_cycles(R, q):
    """The robot's limit cycles of docs/robot.md: the default stable controller and cycles A, B (homotopy)."""
    from stridemap.robot.limitcycle import damping_homotopy, limit_cycle
    from stridemap.robot.config import build
    P = ReturnMap("scout2")
    cfg = build({})
    out = {"default": ("default controller (stable)", limit_cycle(R, cfg.controller, cfg.start))}
    starts = [("B", "cycle B (unstable, ≈ 0.9 m/s)", lambda: symmetric(P, 0.33, 1.0, 30 * DEG))]
    if not q:
        starts.insert(0, ("A", "cycle A (unstable)", lambda: fixed_touchdown(P, *FIG310)))
    for key, title, fp_of in starts:
        fp = fp_of()
        u0 = np.r_[fp.touchdown, 0.0, 0.0, -5 * DEG, -5 * DEG]
        out[key] = (title, damping_homotopy(R, fp.state, u0, free=TD + TQ))
    return out


def _robot_designs(R, cyc):
    x, u = cyc.state, cyc.inputs
    return {
        "fixed": ("fixed controller", PassiveController(u)),
        "td": ("LQR, touchdown angles", lqr(R, x, u, Q=ROBOT_Q, R=np.eye(2) * ROBOT_R_TD, inputs=TD)),
        "tq": ("LQR, torques", lqr(R, x, u, Q=ROBOT_Q, R=np.eye(2) * ROBOT_R_T, inputs=TQ)),
        "both": ("LQR, angles + torques", lqr(R, x, u, Q=ROBOT_Q, R=np.diag([ROBOT_R_TD] * 2 + [ROBOT_R_T] * 2),
                                              inputs=TD + TQ)),
        "place": ("placement, angles + torques", place(R, x, u, [0.3, 0.2, 0.1, 0.05], inputs=TD + TQ)),
    }


def _saturated(R, c, run):
    """Strides whose torque the limits changed (clipped to 0 or to the drive's reach)."""
    if not hasattr(c, "linear_input"):
        return 0
    n = 0
    for k in range(run.strides):
        lin = c.linear_input(run.states[k])[2:4]
        n += bool(np.any(np.abs(run.inputs[k][2:4] - lin) > 1e-12))
    return n


#: The robot basins' designs as options of the ``robot_basin`` sweep task (its LQR weights given as
#: the ones the document states: ROBOT_Q, ROBOT_R_TD per angle, ROBOT_R_T per torque).
ROBOT_BASIN_OPTIONS = {
    "fixed": {"controller": "fixed"},
    "td": {"controller": "lqr", "lqr_inputs": "touchdown", "q": np.diag(ROBOT_Q).tolist(), "r": [ROBOT_R_TD] * 2},
    "both": {"controller": "lqr", "lqr_inputs": "both", "q": np.diag(ROBOT_Q).tolist(),
             "r": [ROBOT_R_TD] * 2 + [ROBOT_R_T] * 2},
}


def robot_basin_toml(R, cyc, opts, ys, thds, nmax) -> str:
    """The sweep spec (task ``robot_basin``, compiled map) of one robot basin: y × θ̇ around the cycle
    ``cyc`` (its apex and controller as the target, taken as x* without a new Newton solve)."""
    m = R.model
    L = [f'model = "{m.name}"', 'task = "robot_basin"', "", "[params]", f"b = {float(R.params.b)!r}", "",
         "[target]   # the limit cycle: its apex (x*) and its controller"]
    L += [f"{k} = {float(v)!r}" for k, v in zip(m.state_names, cyc.state)]
    L += [f"{k} = {float(v)!r}" for k, v in zip(R.input_names, cyc.inputs)]
    L += ["", "[axes]", "y = [" + ", ".join(repr(float(v)) for v in ys) + "]",
          "thetadot = [" + ", ".join(repr(float(v)) for v in thds) + "]", "", "[options]"]
    for k, v in opts.items():
        L.append(f'{k} = "{v}"' if isinstance(v, str) else f"{k} = [{', '.join(repr(float(z)) for z in v)}]")
    L += [f"max_strides = {nmax}", "converge_tol = 1e-6", "solve_target = false", "compiled = true", ""]
    return "\n".join(L)


def robot_basin(R, cyc, dk, ys, thds, nmax, spec_path, store, local, workers):
    """Outcome per cell of the y × θ̇ slice (θ, ẋ at x*): 'converged' (strides) / 'survived' / failure
    class, through the sweep engine (task ``robot_basin``, its spec written to ``spec_path``)."""
    write_atomic(spec_path, robot_basin_toml(R, cyc, ROBOT_BASIN_OPTIONS[dk], ys, thds, nmax))
    spec = load_spec(spec_path)
    run_sweep(spec, store, local=local, workers=None if local else workers, progress=False)
    ds = open_store(store).load()
    if (ds.error_code.values != 0).any():
        raise SystemExit(f"robot basin sweep {store}: {int((ds.error_code.values != 0).sum())} cells failed: "
                         f"{ds.error.values.ravel()[0]}")
    return ds.outcome.values.astype(str).astype(object), ds.strides.values


def robot_basin_figure(panels, path: Path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap
    classes = sorted({o for _, o, *_ in panels for o in o.ravel()})
    col = {k: OUTCOME_COLOURS.get(k, "#cccccc") for k in classes}
    fig, axes = plt.subplots(1, len(panels), figsize=(3.2 * len(panels), 3.2), squeeze=False)
    for ax, (title, o, ys, thds, xs) in zip(axes[0], panels):
        idx = np.vectorize(classes.index)(o)
        ax.imshow(idx, origin="lower", cmap=ListedColormap([col[k] for k in classes]), vmin=-0.5,
                  vmax=len(classes) - 0.5, aspect="auto",
                  extent=[np.degrees(thds[0]), np.degrees(thds[-1]), ys[0], ys[-1]])
        ax.plot(np.degrees(xs[3]), xs[0], "k+", ms=10)
        ax.set_title(title, fontsize=8)
        ax.set_xlabel("apex θ̇ [deg/s]")
        ax.set_ylabel("apex y [m]")
    handles = [plt.Rectangle((0, 0), 1, 1, color=col[k]) for k in classes]
    fig.legend(handles, classes, loc="lower center", ncol=len(classes), fontsize=7)
    fig.tight_layout(rect=(0, 0.08, 1, 1))
    _png(fig, path)


def robot_energy(w, q, figdir, figrel, sweeps):
    from stridemap.control import controllability
    from stridemap.core.params import Scout2Params
    from stridemap.robot.controlled import ControlledMap
    from stridemap.solvers.stability import energy_gradient
    t0 = time.process_time()
    R = ControlledMap(Scout2Params(b=90.0))
    P = ReturnMap("scout2")
    cycles = robot_cycles(R, q)
    tmax = R.drive.max_hip_torque
    w("## Energy control with the robot's hip torques\n")
    w("The controlled robot of `docs/robot.md` (`stridemap.robot.controlled.ControlledMap`: damped legs, b = 90 N s/m per "
      "virtual leg, the bounding controller through the Section 2.6 drive) has the input vector "
      "u = (γ_td, T, γ_sweep) per leg and exact A = ∂P/∂x (4 × 4), B = ∂P/∂u (4 × 6). Its energy is not "
      "conserved, so the designs of `stridemap.control` run on the **full** four states (no energy level; "
      "`lqr(R, x*, u*, Q, R, inputs=...)`, the same functions as above through the stride-map protocol) and all "
      "four closed-loop eigenvalues count. The design inputs are the touchdown angles and/or the sweep torques; "
      "the **sweep limits are held** at their cycle values (−5° hip angle; zero rows of K). Weights: "
      "Q = diag(1/0.01², 1/0.02², 1/0.05², 1/0.2²) on (y, θ, ẋ, θ̇), R = 1/(5°)² per angle and 1/(5 N m)² per "
      f"torque. Input limits (`RobotInputLimits`): touchdown angles as above (box, toe clearance), torques clipped "
      f"to [0, {tmax:.2f} N m] — the drive's reach at i_max, beyond which the controller validation refuses a "
      "command (the voltage limit is not a command limit: the drive delivers less by itself).\n")
    w("| cycle | state (y, θ, ẋ, θ̇) | touchdown [deg] | torque [N m] | speed [m/s] | ρ (fixed controller) |")
    w("|---|---|---|---|---|---|")
    for key, (title, c) in cycles.items():
        x, u = c.state, c.inputs
        w(f"| {title} | {x[0]:.4f}, {np.degrees(x[1]):.2f}°, {x[2]:.4f}, {np.degrees(x[3]):.2f}°/s | "
          f"{np.degrees(u[0]):.3f}, {np.degrees(u[1]):.3f} | {u[2]:.3f}, {u[3]:.3f} | {c.speed:.4f} | "
          f"{c.stability.spectral_radius:.4f} |")
    w("")
    # controllability
    fp = fixed_touchdown(P, *FIG310)
    s = P.evaluate(fp.state, fp.touchdown)
    w("### Controllability\n")
    w("Rank of the controllability matrix [B, AB, A²B, A³B] (scaled: states by (1 cm, 0.02 rad, 5 cm/s, "
      "0.2 rad/s), inputs by 5° and 5 N m; rank = singular values above 1e-8 of the largest), the smallest "
      "PBH margin min_λ σ_min[A − λI, B] (0 for a mode no input moves), and the energy authority ∇Eᵀ B "
      "(J per rad and J per N m: how much one stride's energy changes with each input).\n")
    w("| map | inputs | rank | min PBH margin | ∇Eᵀ B |")
    w("|---|---|---|---|---|")
    ct = controllability(s.A, s.B, state_scale=ROBOT_SX, input_scale=[5 * DEG] * 2)
    gE = energy_gradient(P.model, P.params, fp.state) @ s.B
    w(f"| template, Fig. 3.10 (passive) | touchdown angles | {ct.rank} | {ct.pbh.min():.2e} | "
      f"{gE[0]:.2e}, {gE[1]:.2e} J/rad |")
    auth = {}
    for key, (title, c) in cycles.items():
        A, B = c.stride.A, c.stride.B
        g = energy_gradient(R.model, R.params, c.state) @ B
        auth[key] = np.abs(g[2:4]).max()
        for lab, cols, sc in (("touchdown angles", [0, 1], [5 * DEG] * 2), ("torques", [2, 3], [5.0] * 2),
                              ("angles + torques", [0, 1, 2, 3], [5 * DEG] * 2 + [5.0] * 2)):
            cc = controllability(A, B[:, cols], state_scale=ROBOT_SX, input_scale=sc)
            ga = ", ".join(f"{g[i]:.3g} J/{'rad' if i < 2 else 'N m'}" for i in cols)
            w(f"| robot, {title} | {lab} | {cc.rank} | {cc.pbh.min():.3g} | {ga} |")
    w("")
    auth_ratio = auth["B"] / auth["default"]
    w("On the template the energy eigenvalue 1 has PBH margin 0 and rank 3: no touchdown angle changes the "
      "energy (Eq. 4.11), so the designs above work on the level and cannot restore a lost energy. On the robot "
      "the rank is 4 with the torques alone, and — unlike the template — also with the touchdown angles alone: "
      "the damper loss and the hip work of a stance depend on its geometry, so ∇Eᵀ B is not zero for the "
      "angles either. The limitation of an angle-only design is therefore not the rank but the mechanism: the "
      "angles change the energy only through how much the damper and the drive take out and put in, and at the "
      "fast cycles the drive is voltage-limited for most of the sweep, so the torque command itself has little "
      f"authority there (its ∇Eᵀ B at the default cycle is {auth_ratio:.0f} times smaller than at cycle B, whose "
      "sweeps are in current mode).\n")
    # designs
    w("### Designs and closed-loop eigenvalues\n")
    w("| cycle | design | closed-loop eigenvalues | ρ | finite differences of the closed-loop map | max gain on ẋ [N m per m/s] |")
    w("|---|---|---|---|---|---|")
    designs = {}
    for key, (title, c) in cycles.items():
        d = designs[key] = _robot_designs(R, c)
        for dk in ("td", "tq", "both", "place"):
            name, lc = d[dk]
            kt = np.abs(lc.gain[2:4, 2]).max()
            w(f"| {title} | {name} | {fmt_eigs(lc.closed_loop_eigenvalues)} | {lc.spectral_radius:.4f} | "
              f"{fmt_eigs(fd_closed_loop_eigs(R, lc))} | {kt:.3g} |")
    w("")
    w("The finite-difference column is the independent check (central differences, h = 1e-6, of "
      "x ↦ P(x, u* − K(x − x*)) on the ControlledMap; `tests/control/test_linear_robot.py` does the same and checks the "
      "LQR gain against python-control's `dlqr`). The torques alone stabilise both cycles, but more slowly "
      f"(ρ = {designs['default']['tq'][1].spectral_radius:.2f} at the default cycle, "
      f"{designs['B']['tq'][1].spectral_radius:.2f} at cycle B, with the same weights) and with large torque "
      "gains (last column). Pole placement with four inputs does not fix K (scipy's `place_poles` picks the most "
      "robust eigenvector assignment in the state units), and the gain it picks has torque rows of "
      f"{np.abs(designs['default']['place'][1].gain[2:4]).max():.3g} N m per state unit at the default cycle and "
      f"{np.abs(designs['B']['place'][1].gain[2:4]).max():.3g} at cycle B — far outside the drive's reach at the "
      "fast cycles, so it is shown for its eigenvalues only (at such gains a state step of 1e-6 is a torque step "
      "of a tenth of a N m, and the finite differences may cross drive-regime switches); the convergence runs "
      "use the LQR laws.\n")
    # convergence runs
    ns = 30
    w(f"### Closed loop on the ControlledMap from perturbed states ({ns} strides)\n")
    E = R.template_map.energy
    cB = cycles["B"][1]
    dE5, dE10 = (E(cB.state) - E(cB.state * [1, 1, f, 1]) for f in (0.95, 0.90))
    w("Converged = ‖(x_n − x*)/max(|x*|, 0.1)‖∞ ≤ 1e-8; in brackets the strides with a torque clipped by the "
      f"limits. At cycle B a −5 % apex speed is an energy loss of {dE5:.2f} J (−10 %: {dE10:.2f} J), a "
      "perturbation the passive template's controllers cannot restore: they keep the energy level they are on.\n")
    starts = [("ẋ −5 %", 2, -0.05), ("ẋ −10 %", 2, -0.10), ("ẋ +5 %", 2, 0.05), ("y +5 %", 0, 0.05),
              ("y −5 %", 0, -0.05), ("θ +0.05 rad", 1, 0.05), ("θ̇ −0.2 rad/s", 3, -0.2)]
    order = ("fixed", "td", "tq", "both")
    w("| cycle | start | " + " | ".join(designs["default"][k][0] for k in order) + " |")
    w("|---|---|" + "---|" * len(order))
    runs = {}
    for key, (title, c) in cycles.items():
        for lab, i, f in starts:
            x0 = c.state.copy()
            x0[i] += f if i in (1, 3) else f * abs(x0[i])
            cells = []
            for dk in order:
                lc = designs[key][dk][1]
                r = simulate(R, lc, x0, ns, target=c.state, tol=1e-8, stop_when_converged=True)
                runs[(key, lab, dk)] = r
                sat = _saturated(R, lc, r)
                cells.append(outcome_str(r, c.state) + (f" [{sat}]" if sat else ""))
            w(f"| {title} | {lab} | " + " | ".join(cells) + " |")
    w("")
    rb = runs[("B", "ẋ −5 %", "both")]
    w(f"At cycle B (≈ 0.92 m/s, passively ρ = {cycles['B'][1].stability.spectral_radius:.2f}) the angles + torques "
      f"LQR brings the robot back from −5 % speed in {rb.converged_at} strides with torques between "
      f"{rb.inputs[:, 2:4].min():.2f} and {rb.inputs[:, 2:4].max():.2f} N m. From y −5 % (1.7 cm lower) the first "
      "stride's back leg re-touches the ground before the apex with every law (the passive gait's failure "
      "too): the state is outside what one stride of these inputs can save."
      + _minus10(designs, runs, order, dE10))
    _robot_tail(w, R, q, cycles, designs, figdir, figrel, t0, sweeps)


def _minus10(designs, runs, order, dE10):
    r10 = {dk: runs[("B", "ẋ −10 %", dk)] for dk in order}
    ok10 = [f"*{designs['B'][dk][0]}*" for dk in order if r10[dk].converged_at is not None]
    bad10 = [f"*{designs['B'][dk][0]}* ({outcome_str(r10[dk], runs[('B', 'ẋ −10 %', dk)].states[0])})"
             for dk in order if r10[dk].converged_at is None]
    return (f" From ẋ −10 % at cycle B ({dE10:.2f} J less) these converge: {'; '.join(ok10) or 'none'}; these "
            f"fail: {'; '.join(bad10) or 'none'}. Where the torques-only law converges and the laws that move the "
            "touchdown angles fail, the torque law puts the energy back through the hips at the cycle's stance "
            "geometry, while the angle laws change the geometry to change the energy. That is where an angle-only "
            "design is limited on the robot: in the size of the energy error it takes, not in its rank.\n")


def _robot_tail(w, R, q, cycles, designs, figdir, figrel, t0, sweeps):
    """The robot basins (through the sweep engine, ``sweeps``: local, workers, specdir, stores) and the
    section's closing text."""
    # basins
    na, nmax = (5, 10) if q else (11, 30)
    w(f"### Basins (θ̇ × y, θ and ẋ at x*; {na} × {na} cells, at most {nmax} strides)\n")
    specrel = os.path.relpath(sweeps["specdir"], ROOT)
    w("Each basin is a sweep of the task `robot_basin` through the sweep engine (`stridemap.sweeps.engine`, on the "
      "compiled ControlledMap, as the template's basins above: each cell's start iterated with `control.simulate`, "
      f"outcome / strides / start apex per cell in a resumable zarr store); its spec is written to `{specrel}/`, "
      f"e.g. `stridemap sweep {specrel}/robot_basin_default_both.toml --store robot_basin.zarr`. Converged = "
      "relative error ≤ 1e-6. Area = the fraction of cells that converge. y within ±10 % of y*, θ̇ within "
      "±1.5 rad/s of θ̇*. Time = wall-clock time of the sweep (the workers' start and their maps included).\n")
    w("| cycle | controller | area | outcomes | time [s] |")
    w("|---|---|---|---|---|")
    panels, areas = [], {}
    stores = Path(sweeps["stores"]) if sweeps["stores"] else Path(tempfile.mkdtemp(prefix="control-robot-basins-"))
    for key, dks in (("B", ("fixed", "td", "both")), ("default", ("fixed", "both"))):
        title, c = cycles[key]
        ys = c.state[0] * np.linspace(0.9, 1.1, na)
        thds = c.state[3] + np.linspace(-1.5, 1.5, na)
        for dk in dks:
            t1 = time.perf_counter()
            name = designs[key][dk][0]
            o, _ = robot_basin(R, c, dk, ys, thds, nmax, sweeps["specdir"] / f"robot_basin_{key}_{dk}.toml",
                               stores / f"robot_basin_{key}_{dk}.zarr", sweeps["local"], sweeps["workers"])
            vals, cnt = np.unique(o.astype(str), return_counts=True)
            area = areas[(key, dk)] = float(np.mean(o == "converged"))
            w(f"| {title} | {name} | {area:.1%} | " + ", ".join(f"{v} {n}" for v, n in zip(vals, cnt)) +
              f" | {time.perf_counter() - t1:.1f} |")
            panels.append((f"{title}\n{name}", o, ys, thds, c.state))
    if not sweeps["stores"]:
        shutil.rmtree(stores, ignore_errors=True)
    w("")
    robot_basin_figure(panels, figdir / "robot_basins.png")
    w(f"![robot basins]({figrel}/robot_basins.png)\n")
    w(f"With the fixed controller only x*'s own cell converges at cycle B ({areas[('B', 'fixed')]:.1%}) and — "
      f"though the cycle is stable (ρ = {cycles['default'][1].stability.spectral_radius:.3f}) — at the default "
      f"cycle too ({areas[('default', 'fixed')]:.1%}): its basin is narrower than one grid step in this slice. "
      f"The LQR laws converge from {areas[('B', 'td')]:.1%} (angles) and {areas[('B', 'both')]:.1%} "
      f"(angles + torques) of the slice at cycle B and from {areas[('default', 'both')]:.1%} at the default "
      "cycle; the failures are mostly re-touches of a lifted leg (`ExtraTouchdownError`) where the start is far from x*. "
      "These runs are at most the strides stated, one start apex per cell.\n")
    w("### What holds only for the massless-leg template, and what the robot model adds\n")
    w("Only for the template: the energy-level designs, the uncontrollable energy eigenvalue and the rule that a "
      "touchdown-angle law cannot restore speed after an energy loss (Eq. 4.11). On the controlled robot the "
      "energy moves with every input and a 4-state design restores it. The robot model is still the massless-leg "
      "model: the touchdown angle is placed instantly in flight (no swing dynamics, no actuator bandwidth), the "
      "drive is the Section 2.6 model with stated motor constants (docs/robot.md), there is no mechanical stop, "
      "ground slip or sensor noise, and the controller sees the exact apex state. The sweep limits stay fixed "
      "here; rough ground is not an input of the ControlledMap.\n")
    w(f"Section computed in {time.process_time() - t0:.0f} s of CPU.\n")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="reduced grids (for the test suite)")
    ap.add_argument("--out", default=str(ROOT / "docs" / "control.md"))
    ap.add_argument("--figures", default=str(ROOT / "docs" / "figures" / "control"))
    ap.add_argument("--workers", type=int, default=2, help="worker processes (LocalCluster, random terrain)")
    ap.add_argument("--local", action="store_true", help="basin sweeps in this process, not on a LocalCluster")
    ap.add_argument("--stores", help="directory for the basin sweep stores (kept, resumable; default: temporary)")
    ap.add_argument("--specs", help="directory for the basin sweep specs (default: specs/ next to --out)")
    args = ap.parse_args(argv)
    t_start = time.perf_counter()
    out, figdir = Path(args.out), Path(args.figures)
    figrel = os.path.relpath(figdir, out.parent)
    specdir = Path(args.specs) if args.specs else out.parent / "specs"
    q = args.quick
    P = ReturnMap("scout2")
    L = []
    w = L.append
    w("# Stride-to-stride control of the Scout II bound\n")
    w("Generated by `make control` (`python docs/make_control.py`); do not edit by hand.\n")
    if q:
        w("**QUICK MODE: reduced grids; the numbers below are not the published document.**\n")
    w("Controllers act once per stride: at each apex n they choose the touchdown angles u_n = κ(x_n) "
      "(`stridemap.control`), so the closed loop is x_{n+1} = P(x_n, κ(x_n)) with the exact return map. "
      "Linear designs use the exact A = ∂P/∂x, B = ∂P/∂u of Eq. (4.8).\n")
    w("## What holds only for the massless-leg template\n")
    w("Everything here is a property of the passive, conservative, massless-leg template of the thesis "
      "(Table 2.3, b = τ = 0). In particular: (i) the leg is placed instantly at its touchdown angle during "
      "flight — no swing dynamics, no leg mass, no actuator bandwidth or delay; (ii) the energy is conserved, "
      "so no touchdown-angle law can change it (Eq. 4.11: the energy row of B is zero, an uncontrollable "
      "eigenvalue 1) and every design below works on the energy level only — speed and height are traded "
      "against each other, never restored together after an energy loss; the real robot loses energy at "
      "every touchdown and needs the thesis's second, energy-pumping controller (hip torques), which the "
      "template does not have (the controlled robot has it: the section on energy control with the hip torques); (iii) the toe-clearance limit uses the massless leg's touchdown condition "
      "y_hip > l0 cos γ (Eq. 2.48); (iv) the ground is flat except in the rough-ground section, where each "
      "leg touches down on its own level ground (no step edge during stance, no slope, no ground compliance). Basins and convergence numbers are for this "
      "model and would shrink with the unmodelled effects.\n")

    # -- Fig. 3.10 ----------------------------------------------------------------------------
    fp = fixed_touchdown(P, *FIG310)
    c_lqr = lqr(P, fp.state, fp.touchdown, Q=Q310, R=R310)
    c_pl = place(P, fp.state, fp.touchdown, [0.3, 0.2, 0.1])
    c_def = lqr(P, fp.state, fp.touchdown)
    w("## The Fig. 3.10 fixed point, passively unstable\n")
    w(f"Touchdown (16°, 12°), Newton from the thesis's guess: x* = (y, θ, ẋ, θ̇) = "
      f"({fp.state[0]:.6f} m, {fp.state[1]:.1e} rad, {fp.state[2]:.6f} m/s, {fp.state[3]:.6f} rad/s), "
      f"E = {fp.energy:.4f} J. Passive eigenvalues of A: {fmt_eigs(fp.stability.eigenvalues)}; "
      f"spectral radius without the energy eigenvalue **ρ = {fp.stability.spectral_radius:.4f}** (unstable).\n")
    w("The design is on the energy level (Eq. 4.11): y is solved from E, the coordinates are "
      f"z = ({', '.join(c_lqr.coordinates)}), Ā = T A V, B̄ = T B with the tangent basis V (∇Eᵀ V = 0). "
      "The law in full coordinates is u = u* − K (x − x*) with K = K̄ T (no y column). The closed-loop "
      "map then has the eigenvalue 1 (energy, uncontrollable) and eig(Ā − B̄K̄):\n")
    w("| design | weights / poles | closed-loop eigenvalues on the level | ρ | finite differences of the closed-loop map |")
    w("|---|---|---|---|---|")
    for name, c, how in (("LQR", c_lqr, "Q = diag(1/0.02², 1/0.05², 1/0.2²), R = I/(5°)²"),
                         ("LQR (defaults)", c_def, "Q = diag(1/(0.05·max(|z*|, 0.5))²), R = I/(5°)²"),
                         ("pole placement", c_pl, "poles 0.3, 0.2, 0.1")):
        w(f"| {name} | {how} | {fmt_eigs(c.closed_loop_eigenvalues)} | {c.spectral_radius:.4f} | "
          f"{fmt_eigs(fd_closed_loop_eigs(P, c))} |")
    w("\nThe last column is an independent check: eigenvalues of the central-difference Jacobian "
      "(h = 1e-6) of x ↦ P(x, u* − K(x − x*)), restricted to the level (`tests/control/test_linear.py` does "
      "the same, and checks the LQR gain against python-control's `dlqr`). Gain of the first LQR "
      "[rad per unit of y, θ, ẋ, θ̇]: " + "; ".join("(" + ", ".join(f"{v:.4g}" for v in row) + ")"
                                                 for row in c_lqr.gain) + ".\n")
    w("```console\n$ " + CLI["lqr"] + "\n" + run_cli(CLI["lqr"]) + "\n```\n")

    w("### Perturbations of 5 % on the energy level\n")
    w("Each state perturbed by ±5 % of its fixed-point value (θ, zero at x*, by ±0.05 rad = 2.9°), "
      "then put back on the energy level by adjusting ẋ (y for a perturbation of ẋ); 40 strides, "
      "converged = ‖(x_n − x*)/max(|x*|, 0.1)‖∞ ≤ 1e-8. Deadbeat = one-step weighted least squares "
      "towards x* (`DeadbeatController`, Gauss-Newton with the exact B; two inputs cannot hit three "
      "coordinates, so it moves to the nearest reachable state each stride).\n")
    c_db = DeadbeatController(fp.state, fp.touchdown)
    from stridemap.control import PassiveController
    passive = PassiveController(fp.touchdown)
    for title, corners in (("one state at a time", False), ("all corners (y, θ, θ̇ together)", True)):
        w(f"**{title}**\n")
        w("| start | passive | LQR | deadbeat |")
        w("|---|---|---|---|")
        for lab, x0 in perturbations(P, fp, corners):
            r = [simulate(P, c, x0, 40, target=fp.state, tol=1e-8) for c in (passive, c_lqr, c_db)]
            w(f"| {lab} | " + " | ".join(outcome_str(v, fp.state) for v in r) + " |")
        w("")
    w("The LQR law converges from every single-state 5 % perturbation within "
      "about ten strides. At the two corners with y − 5 % and θ − 0.05 rad the hip starts below the "
      "leg length: the clearance limit opens the front leg by about 10°, and the linear law's back angle then "
      "makes the front leg re-touch before the apex (`ExtraTouchdownError`); the deadbeat controller, which "
      "evaluates the map, finds an admissible pair there and keeps the gait alive.\n")

    # -- 1 m/s family --------------------------------------------------------------------------
    w("## The 1 m/s family (y = 0.35 m), passively unstable at every pitch rate\n")
    w("| θ̇* [deg/s] | sequence | touchdown [deg] | passive ρ | LQR (defaults) ρ | closed loop from θ̇ + 5 %, θ + 0.01 rad |")
    w("|---|---|---|---|---|---|")
    eig_rows = [("Fig. 3.10", fp.stability.eigenvalues_energy_level, c_lqr.closed_loop_eigenvalues)]
    fam = {}
    for thd in ((60.0, 180.0) if q else (60.0, 120.0, 180.0, 240.0)):
        f = symmetric(P, 0.35, 1.0, thd * DEG)
        c = lqr(P, f.state, f.touchdown)
        fam[thd] = (f, c)
        x0 = project_to_energy_level(P, f.state + [0, 0.01, 0, 0.05 * f.state[3]], f.energy)
        r = simulate(P, c, x0, 60, tol=1e-8)
        w(f"| {thd:.0f} | {f.stride.label} | {np.degrees(f.touchdown[0]):.3f}, {np.degrees(f.touchdown[1]):.3f} | "
          f"{f.stability.spectral_radius:.4f} | {c.spectral_radius:.4f} | {outcome_str(r, f.state)} |")
        eig_rows.append((f"1 m/s, {thd:.0f}°/s", f.stability.eigenvalues_energy_level, c.closed_loop_eigenvalues))
    w("")
    w("```console\n$ " + CLI["place"] + "\n" + run_cli(CLI["place"]) + "\n```\n")
    eig_figure(eig_rows, figdir / "eigenvalues.png")
    w(f"![eigenvalues]({figrel}/eigenvalues.png)\n")

    # -- basins ----------------------------------------------------------------------------------
    w("## Basins of attraction\n")
    na = 9 if q else 41
    ndb = 5 if q else 11
    nmax = 15 if q else 60
    local = q or args.local
    how = ("in this process (`run_sweep(..., local=True)`, quick mode)" if local else
           f"on a dask LocalCluster of {args.workers} single-threaded worker processes")
    w(f"Slices θ̇ × y on the fixed point's energy level (ẋ solved from E, θ = θ*), {na} × {na} cells "
      f"(deadbeat {ndb} × {ndb}), at most {nmax} strides, converged = relative error ≤ 1e-6 "
      "(`stridemap.control.basin`). Area = fraction of cells with a state on the level that converge; reach = the "
      "largest r such that every cell with |Δθ̇/θ̇*| ≤ r and |Δy/y*| ≤ r converges (the half-width of the "
      "largest relative square around x* inside the basin, limited by the grid). Failure classes are the "
      "map's `StrideError`s at the stride where they happened.\n")
    w(f"Every basin is a sweep of the task `basin` through the sweep engine (`stridemap.sweeps.engine`, one "
      f"`basin.run_cell` per cell, outcome / strides / start apex per cell in a resumable zarr store), run "
      f"here {how}. The spec of each is written to `{os.path.relpath(specdir, out.parent)}/`; e.g. "
      f"`stridemap sweep {os.path.relpath(specdir, ROOT)}/basin_fig310_lqr.toml --store fig310_lqr.zarr` "
      "recomputes one (and resumes it if interrupted).\n")
    f1, c1 = fam[60.0] if 60.0 in fam else next(iter(fam.values()))
    f_fast = symmetric(P, 0.32, 4.0, 1.6587469749)
    lqr310 = {"controller": "lqr", "q": np.diag(Q310).tolist(), "r": np.diag(R310).tolist()}
    cases = [
        ("fig310_passive", "Fig. 3.10, passive", fp, {"controller": "passive"}, na),
        ("fig310_lqr", "Fig. 3.10, LQR", fp, lqr310, na),
        ("fig310_deadbeat", "Fig. 3.10, deadbeat", fp, {"controller": "deadbeat"}, ndb),
        ("fast_passive", "y = 0.32 m, 4 m/s, passive (stable)", f_fast, {"controller": "passive"}, na),
        ("slow_passive", f"y = 0.35 m, 1 m/s, {np.degrees(f1.state[3]):.0f}°/s, passive", f1,
         {"controller": "passive"}, na),
        ("slow_lqr", f"y = 0.35 m, 1 m/s, {np.degrees(f1.state[3]):.0f}°/s, LQR", f1, {"controller": "lqr"}, na),
    ]
    results = {}
    w("| case | passive ρ | closed-loop ρ | area | reach | outcomes | figure |")
    w("|---|---|---|---|---|---|---|")
    stores = Path(args.stores) if args.stores else Path(tempfile.mkdtemp(prefix="control-basins-"))
    for key, title, f, opts, n in cases:
        spec_path = specdir / f"basin_{key}.toml"
        write_atomic(spec_path, basin_toml(P, f, opts, n, nmax))
        spec = load_spec(spec_path)
        t0 = time.perf_counter()
        run_sweep(spec, stores / f"basin_{key}.zarr", local=local, workers=None if local else args.workers,
                  progress=False)
        bs = results[key] = basin_from_store(spec, stores / f"basin_{key}.zarr")
        dt = time.perf_counter() - t0
        c = bs.spec.controller
        basin_figure(bs, figdir / f"basin_{key}.png", title)
        rho_c = "—" if c is None else (f"{c.spectral_radius:.3f}" if hasattr(c, "spectral_radius") else "(nonlinear)")
        counts = ", ".join(f"{k} {v}" for k, v in bs.counts.items())
        w(f"| {title} | {f.stability.spectral_radius:.3f} | {rho_c} | {bs.area_fraction:.1%} | {bs.reach:.3f} | "
          f"{counts} | [png]({figrel}/basin_{key}.png) ({dt:.1f} s) |")
    if not args.stores:
        shutil.rmtree(stores, ignore_errors=True)
    w("")
    for key, title, *_ in cases:
        w(f"**{title}**\n\n![{key}]({figrel}/basin_{key}.png)\n")
    res = {k: v for k, v in results.items()}
    w(f"In numbers: passively, the Fig. 3.10 bound converges from {res['fig310_passive'].area_fraction:.1%} "
      f"of the slice and the 1 m/s bound from {res['slow_passive'].area_fraction:.1%} (in practice only the "
      f"fixed point's own cell), while the passively stable 4 m/s bound (ρ = {f_fast.stability.spectral_radius:.3f}) "
      f"converges from {res['fast_passive'].area_fraction:.1%} (reach {res['fast_passive'].reach:.3f}). With the "
      f"LQR law the Fig. 3.10 bound converges from {res['fig310_lqr'].area_fraction:.1%} (reach "
      f"{res['fig310_lqr'].reach:.3f}) and the 1 m/s bound from {res['slow_lqr'].area_fraction:.1%} (reach "
      f"{res['slow_lqr'].reach:.3f}). The deadbeat law, whose one-step target is not reachable with two "
      f"inputs, converges from {res['fig310_deadbeat'].area_fraction:.1%} and survives without converging in "
      f"{res['fig310_deadbeat'].counts.get('survived', 0)} of {res['fig310_deadbeat'].outcomes.size} cells within "
      f"{nmax} strides.\n")

    rough_ground(w, P, fp, f_fast, c_lqr, c_pl, q, figdir, figrel, args.workers)
    robot_energy(w, q, figdir, figrel, {"local": local, "workers": args.workers, "specdir": specdir,
                                         "stores": args.stores})

    w("## Commands\n")
    w("- this document and its figures: `make control` (`python docs/make_control.py`)")
    for k in CLI.values():
        w(f"- `{k}`")
    w("- library: `stridemap.control.lqr / place / DeadbeatController / TerrainDeadbeatController / simulate(..., "
      "ground=...)`, `stridemap.control.terrain.step_limit / random_survival / terrain_covariance`, "
      "`stridemap.control.basin.BasinSpec / basin / run_cell`, `stridemap.sweeps.engine.run_sweep` (task `basin`); on the "
      "controlled robot `lqr / place(ControlledMap(...), x*, u*, Q, R, inputs=...)`, `RobotInputLimits`, "
      "`controllability`\n")
    w(f"Generated in {time.perf_counter() - t_start:.0f} s.\n")
    text = "\n".join(L)
    if re_nan(text):
        raise SystemExit("the document contains nan")
    write_atomic(out, text)
    print(f"wrote {out} ({time.perf_counter() - t_start:.1f} s)")
    return 0


def re_nan(text):
    import re
    return re.search(r"\bnan\b", text, re.IGNORECASE) is not None


if __name__ == "__main__":
    sys.exit(main())
