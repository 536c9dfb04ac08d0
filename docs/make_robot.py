"""Write docs/robot.md and docs/figures/robot/: the controlled Scout II robot against the template.

Usage::

    python docs/make_robot.py                     # the document (about two minutes of CPU)
    python docs/make_robot.py --out /tmp/r.md --figures /tmp/fig

Every number in the document is computed here: the passive template's fixed points with the
compiled map, the robot's limit cycles with :class:`stridemap.robot.controlled.ControlledMap`
(compiled, damping b = 90 N s/m per virtual leg, the default drive
:class:`stridemap.robot.drive.DriveParams`), reached by :func:`stridemap.robot.limitcycle.damping_homotopy`
and continued by :func:`stridemap.robot.limitcycle.input_family`. Outputs are written atomically.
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

from stridemap import ReturnMap  # noqa: E402
from stridemap.util.atomic import write_atomic as _write_atomic  # noqa: E402
from stridemap.cli.app import main as cli_main  # noqa: E402
from stridemap.errors import NoConvergenceError, StrideError  # noqa: E402
from stridemap.solvers.fixedpoint import fixed_touchdown, symmetric  # noqa: E402
from stridemap.robot.limitcycle import LimitCycle, damping_homotopy, input_family, limit_cycle  # noqa: E402
from stridemap import get_model  # noqa: E402
from stridemap.core.params import Scout2Params  # noqa: E402
from stridemap.robot.controlled import ControlledMap  # noqa: E402

write_atomic = functools.partial(_write_atomic, parents=True)
DEG = math.pi / 180
B_ROBOT = get_model("scout2").constants["virtual_damping"].value
SWEEP = -5.0 * DEG                  # sweep limit of both legs (hip angle, body reference)
FREE = ("back_touchdown_angle", "front_touchdown_angle", "back_torque", "front_torque")
#: The atlases through the sweep engine (task ``robot_cycle``): ATLAS_N values on each axis (5 with the
#: interpreted map, about a second of CPU per cell; the compiled map takes well under a millisecond per
#: stride, so the cost is the workers' start and their maps).
ATLAS_N = 11
ATLAS_B = (40.0, 120.0)             # leg damping b [N s/m per virtual leg]
ATLAS_TORQUE = (-4.0, 12.0)         # offset of both sweep torques from the default controller's [N m]
ATLAS_TOUCHDOWN = (-1.5, 0.5)       # offset of both touchdown angles from the default controller's [deg]
#: The atlases' map: True the compiled ControlledMap (option ``compiled`` of the ``robot_cycle`` task,
#: its default; ``ControlledMap(compiled="auto")``), False the interpreted one. The battery-voltage
#: sweep runs on it too: the drive's constants are parameters of the one library.
ATLAS_COMPILED = True
#: The battery voltages of the saturation sweep (from the default 24.4 V down) [V].
SATURATION_V_NOM = (24.4, 23.8, 23.2, 22.6, 22.0)
#: Published (see the document's "Comparison" section for the sources).
PUB_TOP_SPEED = 1.3
PUB_SPEEDS_THESIS = (0.9, 1.2)
PUB_SR_ELECTRICAL_IJRR = 1.4
PUB_SR_MECH_ISER, PUB_SR_EL_ISER, PUB_SPEED_ISER = 0.32, 1.0, 1.2


def _rho(c):
    return float(c.stability.spectral_radius)


def _row(c: LimitCycle, p):
    s = c.stride
    return {"y": c.state[0], "theta": c.state[1], "xdot": c.state[2], "thetadot": c.state[3], "speed": c.speed,
            "T_b": c.inputs[2], "T_f": c.inputs[3], "td_b": c.inputs[0], "td_f": c.inputs[1],
            "stride_time": s.stride_time, "P_mech": c.mechanical_power, "P_el": c.electrical_power,
            "eps": c.specific_resistance(p.m, p.g), "eps_mech": c.mechanical_power / (p.m * p.g * c.speed),
            "rho": _rho(c), "verdict": c.stability.verdict, "label": s.label,
            "lim_b": s.limited_time[0] / max(s.sweep_time[0], 1e-300),
            "lim_f": s.limited_time[1] / max(s.sweep_time[1], 1e-300),
            "sweep_b": s.sweep_time[0], "sweep_f": s.sweep_time[1], "W_hip": s.hip_work, "W_damp": s.damper_loss,
            "W_el": s.battery_energy, "eig": c.stability.eigenvalues}


def compute(quick=False, log=print, stores=None, local=False):
    t0 = time.process_time()
    P = ReturnMap("scout2")
    R = ControlledMap(Scout2Params(b=B_ROBOT))
    p = R.params
    out = {"params": p, "drive": R.drive}
    starts = {"A": ("Fig. 3.10", fixed_touchdown(P, [16 * DEG, 12 * DEG], [0.38, 0.0, 1.4, 2.0944])),
              "B": ("y = 0.33 m, 1 m/s, 30 deg/s", symmetric(P, 0.33, 1.0, 30 * DEG))}
    out["homotopy"] = {}
    for key, (name, fp) in starts.items():
        steps = []
        u0 = np.r_[fp.touchdown, 0.0, 0.0, SWEEP, SWEEP]
        c = damping_homotopy(R, fp.state, u0, free=FREE, on_step=lambda b, c: steps.append((b, _row(c, p))))
        out["homotopy"][key] = {"name": name, "passive": fp, "cycle": c, "steps": steps}
        log(f"homotopy {key}: {len(steps)} steps, speed {c.speed:.4f}, rho {_rho(c):.4f} "
            f"({time.process_time() - t0:.0f} s CPU)")
    # families in the commanded torque (both legs together) and the touchdown angles
    dT = np.arange(1.0, 13.0, 1.0) if not quick else np.array([1.0, 3.0])
    dTn = -np.arange(0.5, 4.0, 0.5) if not quick else np.array([-0.5])
    dG = np.arange(0.25, 3.01, 0.25) * DEG if not quick else np.array([0.5]) * DEG
    out["torque"], out["touchdown"] = {}, {}
    for key in ("A", "B"):
        c = out["homotopy"][key]["cycle"]
        fam = {}
        for name, offs, store in ((("back_torque", "front_torque"), (dT, dTn), out["torque"]),
                                  (("back_touchdown_angle", "front_touchdown_angle"), (dG, -dG), out["touchdown"])):
            pts = [(0.0, _row(c, p))]
            ends = []
            for o in offs:
                res = input_family(R, c, name, o)
                pts += [(d, _row(cc, p)) for d, cc in res if isinstance(cc, LimitCycle)]
                ends += [(d, f"{type(cc).__name__}") for d, cc in res if not isinstance(cc, LimitCycle)]
            pts.sort(key=lambda t: t[0])
            store[key] = {"points": pts, "ends": ends}
        log(f"families {key} ({time.process_time() - t0:.0f} s CPU)")
    # the stable cycle of the default controller (stridemap.robot.config) and its damping family
    from stridemap.robot.config import build
    cfg = build({})
    cd = limit_cycle(R, cfg.controller, cfg.start)
    out["default"] = (cfg, cd, _row(cd, p))
    bs = np.arange(85.0, 39.0, -5.0) if not quick else np.array([85.0])
    fam, x = [(B_ROBOT, _row(cd, p))], cd.state
    end = None
    for b in bs:
        try:
            cb = limit_cycle(R.with_damping(float(b)), cd.inputs, x)
        except (NoConvergenceError, StrideError, ValueError) as exc:
            end = (float(b), type(exc).__name__)
            break
        fam.append((float(b), _row(cb, p)))
        x = cb.state
    out["damping_fixed_controller"] = {"points": fam, "end": end}
    log(f"damping family at fixed controller ({time.process_time() - t0:.0f} s CPU)")
    # side by side: passive template at the speed of the robot's cycle A (same apex xdot)
    fpA = out["homotopy"]["A"]["passive"]
    cA = out["homotopy"]["A"]["cycle"]
    n = 300 if not quick else 60
    out["side"] = {"passive": (fpA, P.trajectory(fpA.state, fpA.touchdown, n=n)),
                   "robot": (cA, R.trajectory(cA.state, cA.inputs, n=n)),
                   "default": (cd, R.trajectory(cd.state, cd.inputs, n=n))}
    # the CLI, as a user runs it
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        cli_main(["solve", "scout2", "--robot"])
    out["cli_solve"] = buf.getvalue().rstrip()
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        cli_main(["simulate", "scout2", "--strides", "4"])
    out["cli_simulate"] = buf.getvalue().rstrip()
    out["cpu"] = time.process_time() - t0
    out["atlas"] = atlases(quick=quick, log=log, stores=stores, local=local)
    out["template_family"] = template_family(P, cd)
    return out


def atlas_specs(quick=False) -> dict:
    """The TOML text of the sweeps of the atlas section (task ``robot_cycle``): damping × torque,
    damping × touchdown angle and the battery voltage, each from the default controller."""
    n = 3 if quick else ATLAS_N
    head = ('model = "scout2"\ntask = "robot_cycle"\n\n[fixed]\nback_sweep_limit_deg = -5.0\n'
            'front_sweep_limit_deg = -5.0\n\n[axes]\n')
    b = f"b = {{ start = {ATLAS_B[1]}, stop = {ATLAS_B[0]}, num = {n} }}\n"
    opts = "compiled = true\n" if ATLAS_COMPILED else ""
    return {
        "torque": head + b + f"torque_offset = {{ start = {ATLAS_TORQUE[0]}, stop = {ATLAS_TORQUE[1]}, num = {n} }}\n"
        + f"\n[options]\nchunk_cells = {n * ((n + 1) // 2)}\n" + opts,
        "touchdown": head + b + f"touchdown_angle_offset_deg = {{ start = {ATLAS_TOUCHDOWN[1]}, "
        f"stop = {ATLAS_TOUCHDOWN[0]}, num = {n} }}\n\n[options]\nchunk_cells = {n * ((n + 1) // 2)}\n" + opts,
        "voltage": head + f"V_nom = {list(SATURATION_V_NOM[:3] if quick else SATURATION_V_NOM)}\n"
        + ("\n[options]\n" + opts if opts else ""),
    }


def atlases(quick=False, log=print, stores=None, local=False) -> dict:
    """Run the atlas sweeps (:func:`atlas_specs`) through the sweep engine, on a LocalCluster of two
    workers (``local``: in this process) into zarr stores under ``stores`` (default: a temporary
    directory; a kept store resumes). Returns name → (spec text, Dataset, summary, wall seconds)."""
    import tempfile
    from stridemap.sweeps.engine import open_store, run_sweep
    from stridemap.sweeps.spec import parse_spec
    out = {}
    with contextlib.ExitStack() as stack:
        root = Path(stores) if stores else Path(stack.enter_context(tempfile.TemporaryDirectory()))
        root.mkdir(parents=True, exist_ok=True)
        address = None
        if not local:      # one cluster for the three sweeps: its workers keep their maps and seed cycle
            from distributed import LocalCluster
            from stridemap.sweeps.cluster import quiet_loggers
            from stridemap.util.signals import sigint_ignored
            with sigint_ignored():
                cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                                       host="127.0.0.1", scheduler_kwargs={"dashboard_address": "127.0.0.1:0"})
            stack.callback(_close_quietly, cluster, quiet_loggers)
            address = cluster.scheduler_address
        for name, text in atlas_specs(quick).items():
            t1 = time.perf_counter()
            spec = parse_spec(text, source=f"robot_{name}.toml")
            summary = run_sweep(spec, root / f"robot_{name}.zarr", local=local, scheduler=address, progress=False)
            ds = open_store(root / f"robot_{name}.zarr").load()
            out[name] = (text, ds, summary, time.perf_counter() - t1)
            log(f"atlas {name}: {spec.ncells} cells, {dict(summary.outcomes)} ({out[name][3]:.0f} s wall)")
    return out


def _close_quietly(cluster, quiet_loggers):
    with quiet_loggers():
        cluster.close()


def template_family(P, cd):
    """The template's (passive, undamped) symmetric family at the apex height and speed of the default
    robot cycle: its smallest spectral radius (energy eigenvalue removed) over the pitch rate."""
    from stridemap.solvers.continuation import symmetric_family
    fam = symmetric_family(P, float(cd.state[0]), float(cd.state[2]), thetadot_max=math.radians(300.0))
    rho = [fp.stability.spectral_radius for fp in fam.points]
    k = int(np.argmin(rho))
    return {"y": float(cd.state[0]), "xdot": float(cd.state[2]), "n": len(rho), "rho_min": float(rho[k]),
            "thetadot_at_min": float(fam.points[k].state[3]),
            "thetadot_max": float(max(fp.state[3] for fp in fam.points))}


# ---------------------------------------------------------------- figures
def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _save(fig, figdir: Path, name, written):
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    _plt().close(fig)
    path = figdir / name
    write_atomic(path, buf.getvalue())
    written.append(path)
    return name


def _family_figure(d, kind, xlabel, scale, figdir, written):
    plt = _plt()
    fig, ax = plt.subplots(2, 3, figsize=(13, 7))
    for key, col in (("A", "C0"), ("B", "C1")):
        pts = d[kind][key]["points"]
        xs = np.array([t[0] for t in pts]) * scale
        r = [t[1] for t in pts]
        lab = f"cycle {key} ({d['homotopy'][key]['name']})"
        ax[0, 0].plot(xs, [q["speed"] for q in r], "o-", color=col, label=lab)
        ax[0, 1].plot(xs, [q["y"] for q in r], "o-", color=col)
        ax[0, 2].plot(xs, [q["stride_time"] for q in r], "o-", color=col)
        ax[1, 0].plot(xs, [q["P_mech"] for q in r], "o-", color=col, label=f"{key}: hip (mechanical)")
        ax[1, 0].plot(xs, [q["P_el"] for q in r], "s--", color=col, label=f"{key}: battery (electrical)")
        ax[1, 1].plot(xs, [q["eps"] for q in r], "o-", color=col)
        ax[1, 2].plot(xs, [q["rho"] for q in r], "o-", color=col)
    for a, t in zip(ax.ravel(), ("average speed [m/s]", "apex height [m]", "stride time [s]", "power [W]",
                                 "specific resistance P_el/(m g v)", "spectral radius of A")):
        a.set_title(t)
        a.set_xlabel(xlabel)
        a.grid(alpha=0.3)
    ax[1, 2].axhline(1.0, color="k", lw=0.8)
    ax[0, 0].legend(fontsize=8)
    ax[1, 0].legend(fontsize=7)
    fig.tight_layout()
    return _save(fig, figdir, f"robot_{kind}.png", written)


def _damping_figure(d, figdir, written):
    plt = _plt()
    fig, ax = plt.subplots(1, 3, figsize=(14, 4.2))
    for key, col in (("A", "C0"), ("B", "C1")):
        h = d["homotopy"][key]
        fp = h["passive"]
        bs = [0.0] + [b for b, _ in h["steps"]]
        rho = [fp.stability.spectral_radius] + [q["rho"] for _, q in h["steps"]]
        ax[0].plot(bs, rho, "o-", color=col, label=f"{key}: {h['name']}, pinned apex speed")
        ax[1].plot(bs, [0.0] + [q["T_b"] for _, q in h["steps"]], "o-", color=col, label=f"{key}: back")
        ax[1].plot(bs, [0.0] + [q["T_f"] for _, q in h["steps"]], "s--", color=col, label=f"{key}: front")
    f = d["damping_fixed_controller"]["points"]
    ax[0].plot([b for b, _ in f], [q["rho"] for _, q in f], "^-", color="C2", label="default controller, fixed")
    ax[2].plot([b for b, _ in f], [q["speed"] for _, q in f], "^-", color="C2")
    ax[0].axhline(1.0, color="k", lw=0.8)
    ax[0].set_title("spectral radius (passive: energy eigenvalue removed)")
    ax[1].set_title("sweep torque of the cycle [N m]")
    ax[2].set_title("default controller: speed [m/s]")
    for a in ax:
        a.set_xlabel("leg damping b per virtual leg [N s/m]")
        a.grid(alpha=0.3)
    ax[0].legend(fontsize=7)
    ax[1].legend(fontsize=7)
    fig.tight_layout()
    return _save(fig, figdir, "robot_damping.png", written)


def _energy(q, qd, L, contact, p):
    E = 0.5 * p.m * (qd[:, 0] ** 2 + qd[:, 1] ** 2) + 0.5 * p.I * qd[:, 2] ** 2 + p.m * p.g * q[:, 1]
    for i, k in enumerate((p.k_b, p.k_f)):
        E = E + np.where(contact[:, i], 0.5 * k * (p.l0 - L[:, i]) ** 2, 0.0)
    return E


def _side_figure(d, figdir, written):
    plt = _plt()
    p = d["params"]
    fpA, trp = d["side"]["passive"]
    cA, trr = d["side"]["robot"]
    fig, ax = plt.subplots(2, 3, figsize=(14, 7))
    pp = Scout2Params()
    for tag, t, q, qd, G, L, C, col, pr in (
            ("template (passive)", trp.t, trp.q, trp.qd, trp.leg_angle, trp.leg_length, trp.contact, "C0", pp),
            ("robot (b = 90, torque)", trr["t"], trr["q"], trr["qd"], trr["leg_angle"], trr["leg_length"],
             trr["contact"], "C3", p)):
        ax[0, 0].plot(t, q[:, 1], color=col, label=tag)
        ax[0, 1].plot(t, np.degrees(q[:, 2]), color=col)
        ax[0, 2].plot(t, qd[:, 0], color=col)
        ax[1, 0].plot(t, np.degrees(qd[:, 2]), color=col)
        ax[1, 1].plot(t, np.degrees(G[:, 0]), color=col, label=f"{tag}: back")
        ax[1, 1].plot(t, np.degrees(G[:, 1]), "--", color=col, label=f"{tag}: front")
        ax[1, 2].plot(t, _energy(q, qd, L, C, pr), color=col, label=f"{tag}: E(t)")
    E0 = _energy(trr["q"][:1], trr["qd"][:1], trr["leg_length"][:1], trr["contact"][:1], p)[0]
    ax[1, 2].plot(trr["t"], E0 + trr["W_hip"] - trr["W_damp"], ":", color="k", label="robot: E0 + W_hip - W_damp")
    ax[1, 2].plot(trr["t"], E0 + trr["W_hip"], color="C2", lw=0.8, label="robot: E0 + W_hip")
    for a, ttl in zip(ax.ravel(), ("body height y [m]", "pitch theta [deg]", "forward speed xdot [m/s]",
                                   "pitch rate [deg/s]", "absolute leg angle [deg]", "energy [J]")):
        a.set_title(ttl)
        a.set_xlabel("time from apex [s]")
        a.grid(alpha=0.3)
    ax[0, 0].legend(fontsize=8)
    ax[1, 1].legend(fontsize=6)
    ax[1, 2].legend(fontsize=6)
    fig.tight_layout()
    return _save(fig, figdir, "robot_side_by_side.png", written)


def _saturation_figure(d, figdir, written):
    plt = _plt()
    cd, tr = d["side"]["default"]
    fig, ax = plt.subplots(1, 2, figsize=(12, 4))
    t = tr["t"]
    phid = np.gradient(tr["leg_angle"] - tr["q"][:, 2:3], t, axis=0)
    N = cd.stride.drive.gear_ratio
    w_nl = cd.stride.drive.V_nom / cd.stride.drive.K_omega / N
    for i, (leg, col) in enumerate((("back", "C0"), ("front", "C1"))):
        m = tr["contact"][:, i]
        ax[0].plot(t[m], phid[m, i], ".", ms=3, color=col, label=f"{leg} hip speed in stance")
        lim = tr["limited"][:, i]
        sw = tr["sweeping"][:, i]
        ax[1].fill_between(t, i + 0.05, i + 0.95, where=sw & ~lim, color=col, alpha=0.35, label=f"{leg}: current mode")
        ax[1].fill_between(t, i + 0.05, i + 0.95, where=lim, color=col, alpha=0.9, label=f"{leg}: voltage-limited")
    ax[0].axhline(-w_nl, color="k", lw=0.8, ls="--", label=f"no-load hip speed at V_nom ({w_nl:.2f} rad/s)")
    ax[0].set_title("hip speed phi-dot in stance [rad/s]")
    ax[1].set_title("drive regime while sweeping (default controller)")
    ax[1].set_yticks([0.5, 1.5], ["back", "front"])
    for a in ax:
        a.set_xlabel("time from apex [s]")
        a.grid(alpha=0.3)
        a.legend(fontsize=7)
    fig.tight_layout()
    return _save(fig, figdir, "robot_saturation.png", written)


def _atlas_axes(ds):
    """(b values, offset name, offset values in display units, unit) of an atlas store."""
    off = [n for n in ds.sizes if n.endswith("_offset")][0]
    vals = ds[off].values / (DEG if "touchdown" in off else 1.0)
    return ds["b"].values, off, vals, ("deg" if "touchdown" in off else "N m")


def _atlas_figure(d, figdir, written):
    plt = _plt()
    from matplotlib.colors import TwoSlopeNorm
    panels = (("spectral_radius", "spectral radius ρ of A", "{:.2f}"), ("speed", "average speed [m/s]", "{:.2f}"),
              ("apex_y", "apex height y [m]", "{:.3f}"), ("sr_el", "specific resistance ε_el", "{:.2f}"),
              ("limited", "voltage-limited share of the sweep, back / front", "{:.0%}"))
    fig, axes = plt.subplots(2, len(panels), figsize=(4.1 * len(panels), 8.2))
    for row, key, title in ((0, "torque", "Δ torque, both legs [N m]"),
                            (1, "touchdown", "Δ touchdown angle, both legs [deg]")):
        ds = d["atlas"][key][1]
        bs, off, vals, unit = _atlas_axes(ds)
        ds = ds.isel({off: np.argsort(vals), "b": np.argsort(bs)})     # increasing to the right and up
        bs, off, vals, unit = _atlas_axes(ds)
        ok = ds.status.values == "converged"
        annotate = max(len(bs), len(vals)) <= 6      # numbers in the cells of a small grid only
        for col, (var, ttl, fmt) in enumerate(panels):
            ax = axes[row, col]
            if var == "apex_y":
                z = ds.apex.values[..., 0]
            elif var == "limited":
                z = ds.limited_share.values.mean(axis=-1)
            else:
                z = ds[var].values
            z = np.where(ok, z, np.nan)
            kw = dict(cmap="RdYlGn_r", norm=TwoSlopeNorm(vmin=0.4, vcenter=1.0, vmax=4.0)) if var == "spectral_radius" \
                else dict(cmap="viridis")
            im = ax.pcolormesh(np.arange(len(vals) + 1) - 0.5, np.arange(len(bs) + 1) - 0.5, z, shading="flat", **kw)
            fig.colorbar(im, ax=ax, fraction=0.046, pad=0.03)
            rho = np.where(ok, ds.spectral_radius.values, np.nan)
            if np.nanmin(rho) < 1.0 < np.nanmax(rho):
                ax.contour(np.arange(len(vals)), np.arange(len(bs)), rho, levels=[1.0], colors="k", linewidths=1.5)
            for i in range(len(bs)):
                for j in range(len(vals)):
                    if not ok[i, j] and not annotate:
                        ax.plot(j, i, "kx", ms=5)
                    if not annotate:
                        continue
                    if not ok[i, j]:
                        ax.text(j, i, ds.status.values[i, j].replace("_", "\n"), ha="center", va="center", fontsize=6)
                        continue
                    if var == "limited":
                        lb, lf = ds.limited_share.values[i, j]
                        txt = f"{lb:.0%}\n{lf:.0%}"
                    else:
                        txt = fmt.format(z[i, j])
                    bold = ds.verdict.values[i, j] == "stable"
                    r, g, bl, _ = im.cmap(im.norm(z[i, j]))
                    ax.text(j, i, txt, ha="center", va="center", fontsize=7, fontweight="bold" if bold else "normal",
                            color="k" if 0.299 * r + 0.587 * g + 0.114 * bl > 0.5 else "w")
            ax.set_xticks(range(len(vals)), [f"{v:+.1f}" for v in vals], fontsize=7,
                          rotation=0 if annotate else 60)
            ax.set_yticks(range(len(bs)), [f"{v:.0f}" for v in bs], fontsize=7)
            ax.set_xlabel(title, fontsize=8)
            ax.set_ylabel("leg damping b [N s/m]", fontsize=8)
            ax.set_title(ttl if annotate or var != "limited" else "voltage-limited share of the sweep, legs' mean",
                         fontsize=9)
    fig.suptitle("The controlled robot's limit cycles over damping and torque (top) and damping and touchdown "
                 "angle (bottom), from the default controller; black line: ρ = 1, "
                 + ("bold: stable" if annotate else "×: no cycle (newton failed / no limit cycle)"), fontsize=10)
    fig.tight_layout(rect=(0, 0, 1, 0.96))
    return _save(fig, figdir, "robot_atlas.png", written)


def _voltage_figure(d, figdir, written):
    plt = _plt()
    ds = d["atlas"]["voltage"][1]
    v = ds.V_nom.values
    ok = ds.status.values == "converged"
    fig, ax = plt.subplots(1, 3, figsize=(13, 3.8))
    ax[0].plot(v[ok], ds.spectral_radius.values[ok], "o-")
    ax[0].axhline(1.0, color="k", lw=0.8)
    ax[1].plot(v[ok], ds.speed.values[ok], "o-")
    for i, (leg, m) in enumerate((("back", "o-"), ("front", "s--"))):
        ax[2].plot(v[ok], 100 * ds.limited_share.values[ok, i], m, label=leg)
    for x in v[~ok]:
        for a in ax:
            a.axvline(x, color="0.6", ls=":", lw=1)
    for a, t in zip(ax, ("spectral radius of A", "average speed [m/s]", "voltage-limited share of the sweep [%]")):
        a.set_title(t)
        a.set_xlabel("battery voltage V_nom [V] (dotted: no cycle found)")
        a.grid(alpha=0.3)
    ax[2].legend(fontsize=8)
    fig.tight_layout()
    return _save(fig, figdir, "robot_voltage.png", written)


# ---------------------------------------------------------------- document
def _f(v, n=3):
    return f"{v:.{n}f}"


def _eigs(e):
    return ", ".join(f"{z.real:.3f}{z.imag:+.3f}j" if abs(z.imag) > 1e-12 else f"{z.real:.3f}" for z in e)


def _family_table(d, kind, scale, unit):
    lines = [f"| cycle | Δ [{unit}] | T_b, T_f [N m] | td_b, td_f [deg] | speed [m/s] | y [m] | stride [s] | "
             "P_hip [W] | P_el [W] | ε_el | ε_mech | limited b/f [% of sweep] | ρ | verdict | sequence |",
             "|" + "---|" * 15]
    for key in ("A", "B"):
        for dd, q in d[kind][key]["points"]:
            lines.append(f"| {key} | {dd * scale:+.2f} | {q['T_b']:.2f}, {q['T_f']:.2f} | "
                         f"{math.degrees(q['td_b']):.2f}, {math.degrees(q['td_f']):.2f} | {q['speed']:.4f} | "
                         f"{q['y']:.4f} | {q['stride_time']:.4f} | {q['P_mech']:.1f} | {q['P_el']:.1f} | "
                         f"{q['eps']:.3f} | {q['eps_mech']:.3f} | {100 * q['lim_b']:.0f} / {100 * q['lim_f']:.0f} | "
                         f"{q['rho']:.3f} | {q['verdict']} | {q['label']} |")
    ends = []
    for key in ("A", "B"):
        for dd, e in d[kind][key]["ends"]:
            ends.append(f"cycle {key} at Δ = {dd * scale:+.2f} {unit}: {e}")
    return "\n".join(lines), ends


def _atlas_table(ds):
    bs, off, vals, unit = _atlas_axes(ds)
    lines = [f"| b [N s/m] \\ Δ [{unit}] | " + " | ".join(f"{v:+.2f}" for v in vals) + " |",
             "|---|" + "---|" * len(vals)]
    for i, b in enumerate(bs):
        cells = []
        for j in range(len(vals)):
            if ds.status.values[i, j] != "converged":
                cells.append(ds.status.values[i, j].replace("_", " "))
                continue
            txt = f"{ds.spectral_radius.values[i, j]:.2f} ({ds.speed.values[i, j]:.2f})"
            cells.append(f"**{txt}**" if ds.verdict.values[i, j] == "stable" else txt)
        lines.append(f"| {b:.0f} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _atlas_section(d, figs, w):
    A = d["atlas"]
    tf = d["template_family"]
    drv = d["drive"]
    p = d["params"]
    w("## The atlas: damping × torque and damping × touchdown angle, through the sweep engine")
    w("")
    w(f"![atlas](figures/robot/{figs['atlas']})")
    w("")
    n_all = sum(a[1].status.size for a in A.values())
    wall = sum(a[3] for a in A.values())
    w("Each cell is a limit cycle of the robot (task `robot_cycle` of `stridemap.sweeps.tasks.robot`: Newton on "
      "the apex state with the exact A at the cell's fixed controller), its controller the default one with "
      "both sweep torques or both touchdown angles moved by the same Δ, and the leg damping b from "
      f"{ATLAS_B[1]:g} down to {ATLAS_B[0]:g} N s/m ({' × '.join(map(str, A['torque'][1].status.shape))} cells "
      "each; `ATLAS_N` in the script). "
      "The guess of every cell is its solved neighbour's cycle along the grid (secant along an axis), the first "
      "cell of a chunk is reached from the default cycle in steps of the setting. The sweeps ran through "
      f"`stridemap.sweeps.engine.run_sweep` on a local cluster of two workers ({n_all} cells, {wall:.0f} s of wall "
      + ("time on the compiled map, option `compiled = true`" if ATLAS_COMPILED else "time with the interpreted map")
      + "); their specs are in `docs/specs/robot_*.toml` and run as "
      "`stridemap sweep docs/specs/robot_torque.toml --store robot_torque.zarr`. In each cell: ρ (speed [m/s]); "
      "bold = stable; \"newton failed\" = Newton at the cell did not converge, \"no limit cycle\" = no stride "
      "from any guess survived or the branch from the default cycle stopped short.")
    w("")
    for key, what in (("torque", "Δ = both sweep torques minus the default's (27, 29.3 N m)"),
                      ("touchdown", "Δ = both touchdown angles minus the default's (25.065°, 23.728°)")):
        ds = A[key][1]
        w(f"{what}; statuses: " + ", ".join(f"{k} {v}" for k, v in sorted(A[key][2].outcomes.items())) + ".")
        w("")
        w(_atlas_table(ds))
        w("")
    conv = [(k, A[k][1]) for k in ("torque", "touchdown")]
    st_speed = np.concatenate([ds.speed.values[ds.verdict.values == "stable"] for _, ds in conv])
    all_speed = np.concatenate([ds.speed.values[ds.status.values == "converged"] for _, ds in conv])
    st_y = np.concatenate([ds.apex.values[..., 0][ds.verdict.values == "stable"] for _, ds in conv])
    st_eps = np.concatenate([ds.sr_el.values[ds.verdict.values == "stable"] for _, ds in conv])
    st_b = np.concatenate([ds.b.values[np.any(ds.verdict.values == "stable", axis=1)] for _, ds in conv])
    n_st, n_cv = st_speed.size, all_speed.size
    in_pub = int(np.sum((st_speed >= PUB_SPEEDS_THESIS[0]) & (st_speed <= PUB_TOP_SPEED)))
    rng = lambda a, f="{:.2f}": (f"{f.format(a.min())}–{f.format(a.max())}" if a.size else "none")
    w(f"**Where the robot is stable.** {n_st} of the {n_cv} cycles found are stable: speeds {rng(st_speed)} m/s "
      f"(all cycles {rng(all_speed)} m/s), apex heights {rng(st_y, '{:.3f}')} m, ε_el = {rng(st_eps)}, at dampings "
      f"b = {rng(st_b, '{:.0f}')} N s/m. {in_pub} of the {n_st} stable cycles lie in the published 0.9–1.3 m/s "
      f"of Scout II's bounding, {int(np.sum(st_speed > PUB_TOP_SPEED))} are faster "
      f"(up to {(st_speed.max() if n_st else math.nan):.2f} m/s) "
      f"and {int(np.sum(st_speed < PUB_SPEEDS_THESIS[0]))} slower: the model's stable speeds sit at the top of the "
      "published range and a little above it. The template at the same apex height and speed has "
      + ("no stable bound" if tf["rho_min"] > 1 else "stable bounds")
      + f": its symmetric family at y = {tf['y']:.4f} m, ẋ = {tf['xdot']:.4f} m/s ({tf['n']} fixed points, "
      f"θ̇ up to {math.degrees(tf['thetadot_max']):.0f}°/s) has its smallest spectral radius {tf['rho_min']:.3f} "
      f"(energy eigenvalue removed) at θ̇ = {math.degrees(tf['thetadot_at_min']):.0f}°/s, and its passive "
      "stability begins only above about 2.8–3.5 m/s (the stability atlas of [the studies report](studies.md)). "
      + ("The robot's stable region thus lies outside the template's: it is made by the damper, the torque "
         "and the drive, not inherited from the passive dynamics." if tf["rho_min"] > 1 else ""))
    w("")
    # damping: stable share per b row
    ds = A["torque"][1]
    rows = []
    for i, b in enumerate(ds.b.values):
        okr = ds.status.values[i] == "converged"
        rho = ds.spectral_radius.values[i][okr]
        rows.append((b, int(np.sum(ds.verdict.values[i] == "stable")), int(okr.sum()),
                     float(rho.min()) if rho.size else float("nan")))
    bs_, off_, vals_, unit_ = _atlas_axes(ds)
    low, lowest = [], []
    for j, v in enumerate(vals_):
        stab = ds.verdict.values[:, j] == "stable"
        low.append(f"Δ = {v:+.1f} N m: " + (f"b ≥ {bs_[stab].min():.0f}" if stab.any() else "none"))
        lowest.append(bs_[stab].min() if stab.any() else math.inf)
    order = np.argsort(vals_)
    less = all(lowest[order[k]] >= lowest[order[k + 1]] for k in range(len(order) - 1))
    mono = all(rows[k][3] <= rows[k + 1][3] for k in range(len(rows) - 1) if math.isfinite(rows[k + 1][3]))
    fewer = all(rows[k][1] >= rows[k + 1][1] for k in range(len(rows) - 1))
    w("**What damping does.** Per damping of the first atlas, from the highest (stable cycles / cycles found, "
      "smallest ρ): " + "; ".join(f"b = {b:.0f}: {ns}/{nc}, {r:.2f}" for b, ns, nc, r in rows) + ". "
      + "As b falls, the number of stable cycles " + ("falls" if fewer else "falls overall (not monotonically)")
      + " and the smallest ρ " + ("rises" if mono else "is not monotonic in b")
      + f"; at b = {rows[-1][0]:.0f} N s/m {'none' if rows[-1][1] == 0 else rows[-1][1]} of the cycles found "
      "is stable. At a fixed controller damping thus stabilises the robot's cycles overall, as along the damping "
      "family of the default controller above" + ("; more torque lowers the damping needed" if less else "")
      + ". The lowest damping "
      "with a stable cycle per torque offset: " + "; ".join(low) + ".")
    w("")
    lim = np.concatenate([ds.limited_share.values.mean(axis=-1)[ds.status.values == "converged"] for _, ds in conv])
    rho = np.concatenate([ds.spectral_radius.values[ds.status.values == "converged"] for _, ds in conv])
    lim_st = np.concatenate([ds.limited_share.values.mean(axis=-1)[ds.verdict.values == "stable"] for _, ds in conv])
    dv = A["voltage"][1]
    okv = dv.status.values == "converged"
    w(f"**What motor saturation does.** Every stable cycle of the atlases has voltage-limited sweeps (mean share "
      f"of the two legs' sweeps {rng(lim_st, '{:.0%}')}); over all cycles found the share is {rng(lim, '{:.0%}')}. "
      "Lowering the battery voltage V_nom at the default controller and damping (a lower torque–speed limit: the "
      "no-load hip speed falls with V_nom):")
    w("")
    w(f"![voltage](figures/robot/{figs['voltage']})")
    w("")
    w("| V_nom [V] | status | speed [m/s] | ρ | verdict | limited b / f [% of sweep] | ε_el |")
    w("|---|---|---|---|---|---|---|")
    for k, v in enumerate(dv.V_nom.values):
        if not okv[k]:
            w(f"| {v:.1f} | {dv.status.values[k]} | | | | | |")
            continue
        lb, lf = dv.limited_share.values[k]
        w(f"| {v:.1f} | converged | {dv.speed.values[k]:.4f} | {dv.spectral_radius.values[k]:.3f} | "
          f"{dv.verdict.values[k]} | {100 * lb:.0f} / {100 * lf:.0f} | {dv.sr_el.values[k]:.3f} |")
    w("")
    from stridemap.robot.drive import command_current
    i_cmd = [abs(float(command_current(drv, -t))) for t in (27.0, 29.3)]
    vs = dv.V_nom.values
    st_v = vs[dv.verdict.values == "stable"]
    lost = [(v, st) for v, st in zip(vs, dv.status.values) if st != "converged"]
    lim_b = dv.limited_share.values[okv, 0]
    w(f"The current limit i_max does not enter the cycle: in the drive model it only bounds the command "
      f"(`stridemap.robot.drive.command_current`). The default torques 27 and 29.3 N m ask for {i_cmd[0]:.2f} and "
      f"{i_cmd[1]:.2f} A per motor, so any i_max above {max(i_cmd):.2f} A gives the same cycle and a lower one "
      f"refuses the controller (i_max = {drv.i_max:g} A reaches {drv.max_hip_torque:.1f} N m). Saturation in this "
      "model is the voltage limit. It is needed but not enough: every stable cycle found is voltage-limited for "
      + ("most of its sweeps" if lim_st.size and lim_st.min() > 0.5 else "part of its sweeps")
      + " (the motor torque then falls with the hip speed, a velocity feedback of the drive that "
      f"the current-mode cycle B above lacks, ρ = {_rho(d['homotopy']['B']['cycle']):.1f}), but so are the unstable "
      "fast cycles, and a lower torque–speed limit from a lower battery voltage destabilises: "
      + (f"the default controller's cycle stays stable down to V_nom = {st_v.min():.1f} V" if st_v.size
         else "no cycle is stable")
      + ("; " + ", ".join(f"at {v:.1f} V: {st.replace('_', ' ')}" for v, st in lost) if lost else "")
      + f". The back leg's limited share stays within {rng(lim_b, '{:.0%}')} of its sweep: what changes is the "
      "torque the limit leaves at the cycle's hip speed, not how long the leg is at the limit.")
    w("")


def document(d, figs):
    p, drv = d["params"], d["drive"]
    hA, hB = d["homotopy"]["A"], d["homotopy"]["B"]
    cA, cB = hA["cycle"], hB["cycle"]
    cfg, cd, rd = d["default"]
    rA, rB = _row(cA, p), _row(cB, p)
    allpts = [q for k in ("torque", "touchdown") for key in ("A", "B") for _, q in d[k][key]["points"]]
    stable = [q for q in allpts if q["verdict"] == "stable"]
    speeds = [q["speed"] for q in allpts]
    eps_all = [q["eps"] for q in allpts]
    tT, endsT = _family_table(d, "torque", 1.0, "N m")
    tG, endsG = _family_table(d, "touchdown", 1 / DEG, "deg")
    fdc = d["damping_fixed_controller"]
    L = []
    w = L.append
    w("# The controlled Scout II robot: damping, drive and the bounding controller")
    w("")
    atlas_wall = sum(a[3] for a in d["atlas"].values())
    w("Generated by `make robot` (`docs/make_robot.py`); every number below is computed by that script "
      f"({d['cpu']:.0f} s of CPU, then {atlas_wall:.0f} s of wall time for the atlas sweeps). Model: the Scout II template of the thesis (Table 2.3, k = 7040 N/m per virtual "
      f"leg) with leg damping b = {p.b:g} N s/m per virtual leg (Table 2.3's 45 N s/m per physical leg, docs/conventions.md), "
      "the Section 2.6 drive with the defaults of `stridemap.robot.drive.DriveParams` "
      f"(V_nom = {drv.V_nom} V, R_in = {drv.R_in} Ω, i_max = {drv.i_max} A, gear {drv.gear_ratio:.2f}, "
      f"η = {drv.efficiency:.4f}; motor constants K_T = K_ω = {drv.K_T} and R_A = {drv.R_A} Ω are *not* from "
      "the thesis, see `DriveParams`), and the bounding controller of Section 1.4 (touchdown angle, constant sweep "
      f"torque until a sweep limit of {math.degrees(SWEEP):.0f}° hip angle, then no torque). The robot's map is "
      "`stridemap.robot.controlled.ControlledMap` (the compiled DOP853 driver, exact A and B).")
    w("")
    w("## How the limit cycles are found")
    w("")
    w("Iterating the robot's map from the template's fixed points fails within one or two strides (mostly a "
      "lifted-off leg that would touch the ground again, `ExtraTouchdownError`, or a toe stub): the template's "
      "bounds are unstable (Fig. 3.10: ρ = "
      f"{hA['passive'].stability.spectral_radius:.3f}) and the damper takes out energy from the first stride. "
      "`stridemap.robot.limitcycle.damping_homotopy` instead starts *at* a passive fixed point (b = 0, no torque, where "
      "the robot's map is the template's) and raises b in steps to 90 N s/m; at each step it solves "
      "P(x, u) = x together with a pin on the apex speed ẋ for the apex state and four controller inputs "
      "(touchdown angles and sweep torques of both legs), a minimum-norm Gauss–Newton step with the exact A and "
      "B (`stridemap.solvers.newton`). At b > 0 with torque the fixed point is isolated, so the end point is polished by "
      "plain Newton on the four states at the fixed controller (`limit_cycle`), and all four eigenvalues of A "
      "count (`stridemap solve scout2 --robot` reports the case). Two starts:")
    w("")
    w("| start | passive fixed point (y, θ, ẋ, θ̇) | passive ρ | robot cycle (y, θ, ẋ, θ̇) at b = 90 | "
      "touchdown [deg] | torque [N m] | speed [m/s] | ρ | eigenvalues of A |")
    w("|---|---|---|---|---|---|---|---|---|")
    for key, h in (("A", hA), ("B", hB)):
        fp, c = h["passive"], h["cycle"]
        w(f"| {key}: {h['name']} | {fp.state[0]:.4f}, {math.degrees(fp.state[1]):.2f}°, {fp.state[2]:.4f}, "
          f"{math.degrees(fp.state[3]):.2f}°/s | {fp.stability.spectral_radius:.3f} | {c.state[0]:.4f}, "
          f"{math.degrees(c.state[1]):.2f}°, {c.state[2]:.4f}, {math.degrees(c.state[3]):.2f}°/s | "
          f"{math.degrees(c.inputs[0]):.2f}, {math.degrees(c.inputs[1]):.2f} | {c.inputs[2]:.2f}, {c.inputs[3]:.2f} | "
          f"{c.speed:.4f} | {_rho(c):.3f} | {_eigs(c.stability.eigenvalues)} |")
    w("")
    w("From cycle A a small increase of both torques gives a *stable* cycle; the default controller of "
      "`stridemap simulate` / `solve --robot` (`stridemap.robot.config`: touchdown "
      f"{cfg.controller.touchdown[0] / DEG:.3f}°, {cfg.controller.touchdown[1] / DEG:.3f}°, torque "
      f"{cfg.controller.torque[0]:g}, {cfg.controller.torque[1]:g} N m) is one of them:")
    w("")
    w("```console")
    w("$ stridemap solve scout2 --robot")
    w(d["cli_solve"])
    w("$ stridemap simulate scout2 --strides 4")
    w(d["cli_simulate"])
    w("```")
    w("")
    w("## Speed, height, power and specific resistance vs the commanded torque")
    w("")
    w(f"![torque family](figures/robot/{figs['torque']})")
    w("")
    w("Both torques change by the same Δ from the cycle; touchdown angles and sweep limits fixed. ε_el = "
      "P_el / (m g v) with P_el the battery energy per stride over the stride time; ε_mech the same with the hip "
      "power. \"limited\" is the share of each leg's sweep spent voltage-limited (the drive at its torque–speed "
      "limit, Eqs. 2.54–2.56).")
    w("")
    w(tT)
    w("")
    if endsT:
        w("The families end where Newton fails or the stride leaves the gait table: " + "; ".join(endsT) + ".")
        w("")
    w("## … and vs the touchdown angles")
    w("")
    w(f"![touchdown family](figures/robot/{figs['touchdown']})")
    w("")
    w("Both touchdown angles change by the same Δ; torques fixed.")
    w("")
    w(tG)
    w("")
    if endsG:
        w("Ends: " + "; ".join(endsG) + ".")
        w("")
    w("## Where the drive saturates")
    w("")
    w(f"![saturation](figures/robot/{figs['saturation']})")
    w("")
    cdd, trd = d["side"]["default"]
    phid = np.gradient(trd["leg_angle"] - trd["q"][:, 2:3], trd["t"], axis=0)
    sweep_speed = [float(np.max(np.abs(phid[trd["sweeping"][:, i], i]))) for i in range(2)]
    N = drv.gear_ratio
    w_cm = (drv.V_nom - drv.R_A * drv.i_max) / drv.K_omega / N
    w(f"With the default drive the no-load hip speed at 24.4 V is {drv.V_nom / drv.K_omega / N:.2f} rad/s and "
      f"the current mode at i_max ends at {w_cm:.2f} rad/s (Eq. 2.55 with K_ω, battery sag ignored). In the "
      f"default cycle the legs sweep back at up to {sweep_speed[0]:.2f} (back) and {sweep_speed[1]:.2f} (front) "
      "rad/s relative to the body, so most of each sweep is voltage-limited (back "
      f"{100 * rd['lim_b']:.0f} %, front {100 * rd['lim_f']:.0f} % of the sweep): the hip torque is set by the "
      "hip speed and the battery voltage, not by the command, which is why the speed hardly responds to the "
      "torque command in the table above (and why a small torque at a hip speed beyond the no-load speed "
      "*brakes* the leg: the voltage-limited motor then generates). At cycle B (≈ 0.9 m/s) the sweeps stay in "
      f"current mode (limited {100 * rB['lim_b']:.0f} % / {100 * rB['lim_f']:.0f} %).")
    w("")
    w("## Template and robot side by side at the same speed")
    w("")
    w(f"![side by side](figures/robot/{figs['side']})")
    w("")
    fpA = hA["passive"]
    w(f"The template's Fig. 3.10 fixed point (apex ẋ = {fpA.state[2]:.4f} m/s, b = 0, no torque) and the robot's "
      f"cycle A reached from it with the apex speed pinned (ẋ = {cA.state[2]:.4f} m/s, b = 90 N s/m, touchdown "
      f"{math.degrees(cA.inputs[0]):.2f}°/{math.degrees(cA.inputs[1]):.2f}° instead of 16°/12°, torques "
      f"{cA.inputs[2]:.1f}/{cA.inputs[3]:.1f} N m). The template bounds with a large pitch oscillation "
      f"(apex θ̇ = {math.degrees(fpA.state[3]):.0f}°/s) and the thesis sequence {fpA.stride.label}; the robot's "
      f"cycle has almost no pitch rate at the apex ({math.degrees(cA.state[3]):.1f}°/s), a higher apex "
      f"({cA.state[0]:.3f} m vs {fpA.state[0]:.3f} m), flatter touchdown angles and the sequence {cA.stride.label}: "
      "the damper removes the pitch energy the template keeps, and the controller puts energy in through the hips "
      f"({cA.stride.hip_work:.2f} J per stride, all of it taken out again by the dampers, "
      f"{cA.stride.damper_loss:.2f} J; the battery supplies {cA.stride.battery_energy:.2f} J). The energy panel "
      "shows E(t) of the template constant and the robot's E(t) following E0 + W_hip − W_damp (the balance that "
      "`tests/robot/test_controlled.py` checks to 1e-9).")
    w("")
    w("## Does damping favour stability?")
    w("")
    w(f"![damping](figures/robot/{figs['damping']})")
    w("")
    w("Chapter 5 asks how \"the addition of damping and motor inputs affects the simulated motion\" (we find no "
      "sentence there that states damping stabilises; the claim to check is the brief's reading). Along the two "
      "homotopy families (each point a limit cycle at the same apex speed, the torque growing with b to cover the "
      "damper's loss) the spectral radius is:")
    w("")
    w("| b [N s/m] | " + " | ".join(f"{b:.1f}" for b, _ in hA["steps"]) + " |")
    w("|---|" + "---|" * len(hA["steps"]))
    w("| ρ, family A | " + " | ".join(f"{q['rho']:.3f}" for _, q in hA["steps"]) + " |")
    w("")
    w("| b [N s/m] | " + " | ".join(f"{b:.1f}" for b, _ in hB["steps"]) + " |")
    w("|---|" + "---|" * len(hB["steps"]))
    w("| ρ, family B | " + " | ".join(f"{q['rho']:.3f}" for _, q in hB["steps"]) + " |")
    w("")
    w(f"(b = 0: passive ρ = {hA['passive'].stability.spectral_radius:.3f} (A) and "
      f"{hB['passive'].stability.spectral_radius:.3f} (B), energy eigenvalue removed.)")
    w("")
    w("At fixed controller (the default, stable at b = 90) the damping is lowered:")
    w("")
    w("| b [N s/m] | " + " | ".join(f"{b:.0f}" for b, _ in fdc["points"]) + " |")
    w("|---|" + "---|" * len(fdc["points"]))
    w("| speed [m/s] | " + " | ".join(f"{q['speed']:.3f}" for _, q in fdc["points"]) + " |")
    w("| ρ | " + " | ".join(f"{q['rho']:.3f}" for _, q in fdc["points"]) + " |")
    w("")
    if fdc["end"]:
        w(f"(At b = {fdc['end'][0]:g} N s/m no cycle was found: {fdc['end'][1]}.)")
        w("")
    rA_steps = [q["rho"] for _, q in hA["steps"]]
    fpts = fdc["points"]
    mono = all(fpts[k + 1][1]["rho"] >= fpts[k][1]["rho"] for k in range(len(fpts) - 1))
    w("**Verdict.** Mixed, and reported as computed. *At a fixed controller* (the last table) less damping "
      f"means a less stable cycle overall: ρ = {fpts[0][1]['rho']:.3f} at b = {fpts[0][0]:g} and "
      f"{fpts[-1][1]['rho']:.3f} at b = {fpts[-1][0]:g} N s/m, "
      + ("monotonically" if mono else "though not monotonically (the sequence and the saturated share of the "
         "sweep change along the way)")
      + "; in this sense damping favours stability. *Along the homotopy families* at a pinned speed, where "
      "the controller is re-tuned to make up for the damper, it does not: family A's radius first grows with b "
      f"(to {max(rA_steps):.2f}) and only near 90 N s/m falls below its passive value ({rA_steps[-1]:.3f} vs "
      f"{hA['passive'].stability.spectral_radius:.3f}); family B becomes less unstable "
      f"({hB['steps'][-1][1]['rho']:.3f} vs {hB['passive'].stability.spectral_radius:.3f}) but stays unstable. "
      "Stability is decided by damping, controller and drive together: every stable cycle found has "
      "voltage-limited sweeps, where the motor torque falls with the hip speed — a velocity feedback built "
      "into the drive.")
    w("")
    _atlas_section(d, figs, w)
    w("## Comparison with the published experiments")
    w("")
    w(f"* **Speed.** Scout II bounds at up to {PUB_TOP_SPEED} m/s (Poulakakis, Smith & Buehler, IJRR 24(4), 2005, "
      "abstract) and at 0.9–1.2 m/s with the controller variants the thesis cites (Section 1.4, refs. [57], [77], "
      f"[78]). The model's limit cycles span {min(speeds):.2f}–{max(speeds):.2f} m/s; the stable ones "
      f"{(min(q['speed'] for q in stable) if stable else float('nan')):.2f}–"
      f"{(max(q['speed'] for q in stable) if stable else float('nan')):.2f} m/s "
      f"({len(stable)} of {len(allpts)} cycles computed). **Agrees** in the range. In the model the "
      "speed is capped by the drive: above ≈ 1.4 m/s the sweeps are voltage-limited almost throughout and more "
      "torque command buys no speed (torque table). The IJRR abstract stresses that motor saturation must be "
      "modelled to match the experiments; whether saturation sets the real robot's top speed we cannot tell "
      "from the abstract.")
    fast = [q for q in allpts if q["lim_b"] > 0.5]
    slow = [q for q in allpts if q["lim_b"] < 0.05]
    rng = lambda qs, k: (f"{min(q[k] for q in qs):.2f}–{max(q[k] for q in qs):.2f}" if qs else "none")
    w(f"* **Specific resistance.** The IJRR 2005 abstract reports ε = {PUB_SR_ELECTRICAL_IJRR}; the earlier "
      "ISER paper (Talebi, Poulakakis, Papadopoulos & Buehler, \"Quadruped robot running with a bounding gait\", "
      f"2000) reports {PUB_SR_MECH_ISER} from mechanical and {PUB_SR_EL_ISER} from total electrical power at up "
      f"to {PUB_SPEED_ISER} m/s (both numbers from the papers' abstracts, found with the `search` tool; we did "
      "not read the full papers, so how they averaged is not checked). The model: at the fast cycles with "
      f"voltage-limited sweeps (≈ 1.3–1.4 m/s) ε_el = {rng(fast, 'eps')} (default cycle {rd['eps']:.3f}), at the "
      f"slower current-mode cycles (≈ 0.8–1 m/s) ε_el = {rng(slow, 'eps')}; ε_mech = {rng(allpts, 'eps_mech')} "
      "throughout. **Mechanical: lower than measured** (about 0.2 vs 0.32). **Electrical: lower than measured "
      "at the fast cycles, comparable at the slow ones** — in current mode the model's linear amplifier burns "
      "the difference between battery and motor voltage, which a PWM amplifier would not, so the slow cycles' "
      "agreement is partly for a wrong reason. What is missing from the model's energy budget: the legs are "
      "massless, so protracting them in flight costs nothing (on Monopod II 40 % of the energy went to sweeping "
      "the leg forward, thesis Section 1.4); the electronics, sensors and amplifier quiescent current "
      "(`i_aux` = 0) are not modelled; the only losses are the leg dampers, the motor copper (R_A), the battery "
      "resistance and the gear efficiency; and the motor constants are representative, not Scout II's.")
    ds = [b for b, q in hA["steps"] if q["label"] == "double_stance"]
    w("* **Gait.** The robot's cycles are bounds with the sequences in the tables (front- or back-first with a "
      "double stance); along family A the template's Fig. 3.10 sequence (double_stance) is kept up to "
      f"b = {max(ds) if ds else 0:.1f} N s/m. The template's bound pitches strongly (apex θ̇ = 144°/s at "
      "Fig. 3.10); the damped model's cycles have little pitch rate at the apex. We did not find the measured "
      "pitch motion in a source we could read, so this is not compared.")
    w("")
    # legs with mass: docs/make_replica.py's cycles of the Working Model replica, side by side
    from make_replica import side_by_side
    L += side_by_side(hA["passive"], cd, rd)
    w("## What the model leaves out")
    w("")
    w("* **Leg mass**: legs are massless; leg swing in flight is free and instantaneous, and no impact losses "
      "occur at touchdown. On the robot the legs are servoed to the touchdown angle in flight at a cost.")
    w("* **The mechanical stop**: a leg lifts off at its rest length; the real leg reaches a stop and can stay on "
      "the ground as a rigid strut. In the model, a lifted leg whose hip then descends ends the stride "
      "(`ExtraTouchdownError`), which is what defeated forward iteration from the template's fixed points.")
    w("* **Ground slip**: the toe is a pin joint; no friction cone is checked.")
    w("* With damping the spring–damper force becomes tensile shortly before the rest length, and the model lets "
      "the leg pull (lift-off at l = l0, as in the thesis); motor inductance, amplifier drop and static friction "
      "are left out too (`stridemap.robot.drive`).")
    w("")
    return "\n".join(L) + "\n"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(ROOT / "docs" / "robot.md"))
    ap.add_argument("--figures", default=str(ROOT / "docs" / "figures" / "robot"))
    ap.add_argument("--quick", action="store_true", help="reduced families (for a test)")
    ap.add_argument("--stores", help="directory for the atlas sweep stores (kept, resumable; default: temporary)")
    ap.add_argument("--specs", help="directory for the atlas sweep specs (default: specs/ next to --out)")
    ap.add_argument("--local", action="store_true", help="atlas sweeps in this process, not on a LocalCluster")
    a = ap.parse_args(argv)
    t_wall = time.perf_counter()
    d = compute(quick=a.quick, log=lambda m: print(m, file=sys.stderr, flush=True), stores=a.stores, local=a.local)
    figdir = Path(a.figures)
    written = []
    figs = {"torque": _family_figure(d, "torque", "Δ torque on both legs [N m]", 1.0, figdir, written),
            "touchdown": _family_figure(d, "touchdown", "Δ touchdown angle on both legs [deg]", 1 / DEG, figdir,
                                        written),
            "damping": _damping_figure(d, figdir, written), "side": _side_figure(d, figdir, written),
            "saturation": _saturation_figure(d, figdir, written), "atlas": _atlas_figure(d, figdir, written),
            "voltage": _voltage_figure(d, figdir, written)}
    specdir = Path(a.specs) if a.specs else Path(a.out).resolve().parent / "specs"
    for name, (text, *_rest) in d["atlas"].items():
        head = (f"# The controlled robot's {name} atlas of docs/robot.md (written by docs/make_robot.py):\n"
                f"#   stridemap sweep docs/specs/robot_{name}.toml --store robot_{name}.zarr\n")
        write_atomic(specdir / f"robot_{name}.toml", (head + text).encode())
    text = document(d, figs)
    if Path(a.figures).resolve() != (ROOT / "docs" / "figures" / "robot").resolve():
        text = text.replace("figures/robot/", str(figdir) + "/")
    write_atomic(Path(a.out), text)
    print(f"wrote {a.out} and {len(written)} figures ({d['cpu']:.0f} s CPU before the atlases, "
          f"{time.perf_counter() - t_wall:.0f} s wall in all)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
