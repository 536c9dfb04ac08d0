"""Write docs/monopod.md and docs/figures/monopod/: the monopod example template.

Usage::

    python docs/make_monopod.py                                   # docs/monopod.md (a few seconds)
    python docs/make_monopod.py --out /tmp/m.md --figures /tmp/fig    # elsewhere (the test)

The template is ``examples/templates/monopod.py``, written with the public API only
(``stridemap.derive``) and registered by the ``stridemap-examples`` package, so every number
here comes through ``get_model("monopod")`` exactly as a user gets it. The ``stridemap``
commands quoted are run through the command-line interface and printed as they came.
Every output is written atomically (``stridemap.util.atomic.write_atomic``).
"""
from __future__ import annotations

import argparse
import contextlib
import functools
import io
import math
import shlex
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

from stridemap import ReturnMap, get_model  # noqa: E402
from stridemap.util.atomic import write_atomic as _write_atomic  # noqa: E402
from stridemap.cli.app import main as cli_main  # noqa: E402
from stridemap.errors import NoConvergenceError, StrideError  # noqa: E402
from stridemap.solvers.fixedpoint import fixed_touchdown, neutral_angle  # noqa: E402

write_atomic = functools.partial(_write_atomic, parents=True)

DEG = math.pi / 180
#: apex height of the fixed-point families [m] (the hip clears l0 cos(gamma) for every d below)
APEX = 1.1
#: touchdown angles of the families [deg]
ANGLES = tuple(range(12, 33, 2))
#: hip offsets of the families [m]: below the centre of mass (> 0), at it, above it (< 0)
OFFSETS = (0.1, 0.05, 0.0, -0.05, -0.1)
#: Section 3.3 of the thesis (docs/reproduction.md): the SLIP's neutral angle at (1 m, 7 m/s)
THESIS_NEUTRAL_DEG = 28.75
#: Hyon & Emura's page on the passive one-legged runner (the statement compared in Sec. 4.2)
HYON_URL = "https://bicr.atr.jp/~sangho/Passive/passive_en.htm"
CLI = {
    "map": "stridemap map monopod --state 1.1,0,5,0 --touchdown-deg 25",
    "solve": "stridemap solve monopod --touchdown-deg 22 --guess 1.1,0,4.5,0.07 --pin y=1.1",
    "path": "stridemap solve examples/templates/monopod.py --touchdown-deg 22 --guess 1.1,0,4.5,0.07 --pin y=1.1",
    "d0": "stridemap map monopod --state 1,0,7,0 --touchdown-deg 28.86783 --param d=0",
}


def run_cli(cmd: str) -> str:
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        rc = cli_main(shlex.split(cmd)[1:])
    if rc not in (0, None):
        raise RuntimeError(f"{cmd!r} exited with {rc}")
    return buf.getvalue().rstrip()


def family(model, d, y=APEX, angles=ANGLES):
    """Passive fixed points at apex height y (pinned) for each touchdown angle: (angle, FixedPoint)."""
    P = ReturnMap(model, model.params_type(d=d))
    guess = np.array([y, 0.0, 2.0, 0.0])
    out = []
    for a in angles:
        try:
            fp = fixed_touchdown(P, [a * DEG], guess, pin=("y", y))
        except (NoConvergenceError, StrideError):
            continue
        out.append((a, fp))
        guess = fp.state
    return out


def neutral_d0(model, y=1.0, xdot=7.0, guess_deg=28.0):
    """With the hip at the centre of mass (d = 0) and no pitch motion, the touchdown angle with
    P(x, γ) = x from apex (y, 0, ẋ, 0): Newton on ẋ' − ẋ with the exact column ∂ẋ'/∂γ of B."""
    P = ReturnMap(model, model.params_type(d=0.0))
    x = np.array([y, 0.0, xdot, 0.0])
    g = guess_deg * DEG
    for _ in range(20):
        s = P.evaluate(x, [g])
        r = s.next[2] - x[2]
        if abs(r) < 1e-12:
            break
        g -= r / s.B[2, 0]
    s = P.evaluate(x, [g])
    return g, s


def fmt_eigs(ev) -> str:
    parts = []
    for z in ev:
        if abs(z.imag) < 1e-9:
            parts.append(f"{z.real:.4f}")
        else:
            parts.append(f"{z.real:.4f}{'+' if z.imag >= 0 else '−'}{abs(z.imag):.4f}i")
    return ", ".join(parts)


def figure(path: Path, families: dict):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    for d, fam in families.items():
        v = [fp.state[2] for _, fp in fam]
        rho = [fp.stability.spectral_radius for _, fp in fam]
        ax.plot(v, rho, "o-", ms=3.5, label=f"d = {d:+.2f} m" if d else "d = 0 (the SLIP)")
    ax.axhline(1.0, color="k", lw=0.7)
    ax.set_xlabel("forward speed ẋ at the apex [m/s]")
    ax.set_ylabel("spectral radius (energy eigenvalue removed)")
    ax.set_title(f"Passive monopod fixed points at apex height {APEX} m (touchdown {ANGLES[0]}°–{ANGLES[-1]}°)",
                 fontsize=9)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    write_atomic(path, buf.getvalue())


def trend(speeds, rho) -> str:
    """How the spectral radius changes along rising speed, in words (computed, not assumed)."""
    d = np.diff(rho)
    if np.all(d > 0):
        return f"rises monotonically, {rho[0]:.4f} → {rho[-1]:.4f}"
    if np.all(d < 0):
        return f"falls monotonically, {rho[0]:.4f} → {rho[-1]:.4f}"
    i = int(np.argmin(rho))
    if np.all(d[i:] > 0) and np.all(d[:i] < 0):
        return (f"falls to {rho[i]:.4f} at {speeds[i]:.2f} m/s, then rises monotonically to {rho[-1]:.4f}")
    j = int(np.argmax(rho))
    if np.all(d[j:] < 0) and np.all(d[:j] > 0):
        return f"rises to {rho[j]:.4f} at {speeds[j]:.2f} m/s, then falls to {rho[-1]:.4f}"
    return "is not monotone"


def document(fig_rel: str, families: dict, model) -> str:
    desc = model.describe()
    schemes = ["fixed_touchdown"] + (["neutral"] if desc["neutral_angle"] else []) + (
        ["symmetric"] if desc["symmetric_scheme"] else [])
    lines = ["# The monopod: a pitching torso on one spring leg", "",
             "<!-- generated by docs/make_monopod.py (make monopod); do not edit -->", "",
             "The second example template, written only with the public API in",
             "[`examples/templates/monopod.py`](../examples/templates/monopod.py): a rigid torso of mass m and",
             "pitch inertia I on one massless spring leg whose hip sits a distance d below the centre of mass",
             "along the torso's axis (d < 0: above it) — the layout of the ARL Monopod (thesis Sec. 1.3,",
             "Fig. 1.5) reduced to a template. Its hip torque τ is 0 throughout this report: the hip is passive, so the leg force acts along the leg",
             "through the hip, and the moment of that force about the centre of mass (zero when d = 0) is\n",
             "all that pitches the torso;",
             "with d = 0 the torso's translation is exactly the SLIP of thesis Sec. 2.4. The vocabulary",
             "expressed it unchanged: a `RigidBody`, a hip `Point` located at `-d * B.y` and",
             "`SpringLeg(\"\", hip=..., angle=phi, gamma=phi + theta, ...)`; no change to `stridemap` was needed.",
             "", "```console",
             "$ stridemap derive examples/templates/monopod.py --out examples/generated",
             "$ pip install -e ./examples          # registers monopod (entry point stridemap.templates)",
             "```", "",
             "## 1. The template", "",
             f"States {', '.join(desc['states'])} at the flight apex; input {', '.join(desc['inputs'])} "
             f"(the absolute leg angle held in flight); schemes: {', '.join(schemes)}; pins: "
             f"{', '.join(desc['pins'])}. The defaults are the thesis's SLIP (Table 3.1) with a torso of",
             "radius of gyration 0.3 m and the hip 0.1 m below the centre of mass; they are illustrative,",
             "not the parameters of either ARL Monopod.", "",
             "| parameter | default | unit | range | meaning |", "|---|---|---|---|---|"]
    for p in desc["params"]:
        lines.append(f"| {p['name']} | {p['default']:g} | {p['unit']} | {p['interval']} | {p['description']} |")
    fps = [fp for fam in families.values() for _, fp in fam]
    theta_max = max(abs(fp.state[1]) for fp in fps)
    sym_max = max(abs(fp.liftoff[0] + fp.touchdown[0]) for fp in fps)
    lines += ["", "## 2. By name and by path", "", "```console"]
    for key in ("map", "solve"):
        lines += [f"$ {CLI[key]}", run_cli(CLI[key])]
    path_out = run_cli(CLI["path"])
    lines += [f"$ {CLI['path']}", path_out.splitlines()[0], "  ...", "```", ""]
    lines += ["The path of the template file gives the same fixed point as the registered name (the file is",
              "derived on the fly into the cache).", "",
              "## 3. Passive fixed points", "",
              "One leg on a pitching body: neither the SLIP's neutral-angle scheme (one leg, no pitch) nor",
              "the symmetric scheme of Eqs. (4.1)–(4.4) (two legs on a pitching body) applies, so",
              "`stridemap models` offers `fixed_touchdown`: the touchdown angle fixed, the apex state the",
              "unknown, one pin choosing the member of the energy family. Over every fixed point below",
              f"(all five offsets) |θ| at the apex is at most {theta_max:.1e} rad and |γ_lo + γ_td| at most",
              f"{sym_max:.1e} rad: the stance is symmetric in time, as for the Scout II bound (Eq. 3.26), and",
              "θ̇ ≠ 0 is what carries the torso from −θ_td at lift-off to +θ_td at the next touchdown.",
              f"Default parameters (d = 0.1 m), apex height pinned at y = {APEX} m:", "",
              "| touchdown [deg] | ẋ [m/s] | θ̇ [deg/s] | eigenvalues of A | spectral radius | verdict |",
              "|---|---|---|---|---|---|"]
    for a, fp in families[0.1]:
        st = fp.stability
        lines.append(f"| {a} | {fp.state[2]:.4f} | {fp.state[3] / DEG:.3f} | {fmt_eigs(st.eigenvalues)} | "
                     f"{st.spectral_radius:.4f} | {st.verdict} |")
    lines += ["", "One eigenvalue is 1 (energy conservation); the spectral radius excludes it. The figure shows",
              f"the spectral radius along the families for every d in {', '.join(f'{d:+g}' for d in OFFSETS)} m:",
              "", f"![spectral radius vs speed]({fig_rel})", ""]
    # --- comparison 1: d = 0 is the thesis's SLIP
    model_slip = get_model("slip")
    g0, s0 = neutral_d0(model)
    g_slip = float(neutral_angle(ReturnMap(model_slip), 1.0, 7.0).touchdown[0])
    blk = s0.A[np.ix_([1, 3], [1, 3])]
    fam0 = families[0.0]
    v_slip_unstable = max(fp.state[2] for _, fp in fam0 if fp.stability.spectral_radius > 1 + 1e-9)
    v_slip_stable = min(fp.state[2] for _, fp in fam0 if fp.stability.spectral_radius <= 1 + 1e-9)
    blk_err = float(np.max(np.abs(blk - np.array([[1.0, s0.stride_time], [0.0, 1.0]]))))
    lines += ["## 4. Compared with the sources", "",
              "### 4.1 Hip at the centre of mass: the thesis's SLIP (Sec. 2.4, Sec. 3.3)", "",
              "The thesis notes (Sec. 2.4) that a leg acting at the centre of mass of the torso makes its",
              "translation the SLIP's; with d = 0 the leg force passes through the centre of mass, so it has",
              "no moment, θ̇ is conserved and θ drifts by θ̇ T per stride. Sec. 3.3 gives the SLIP's",
              "neutral touchdown angle at the apex (1 m, 7 m/s) as 28.75°. The monopod with `--param d=0`,",
              "from (y, θ, ẋ, θ̇) = (1 m, 0, 7 m/s, 0), Newton on ẋ' − ẋ with the exact column of B:", "",
              "| quantity | thesis | built-in `slip` | monopod, d = 0 |", "|---|---|---|---|",
              f"| neutral angle at (1 m, 7 m/s) | {THESIS_NEUTRAL_DEG}° | {g_slip / DEG:.6f}° | {g0 / DEG:.6f}° |",
              f"| pitch block of A, rows/cols (θ, θ̇) | [[1, T], [0, 1]] (no moment) | — | "
              f"max deviation {blk_err:.1e} (T = {s0.stride_time:.6f} s) |", "",
              f"The monopod agrees with the built-in SLIP to {abs(g0 - g_slip) / DEG:.1e}° and differs from the",
              f"thesis by {(g0 / DEG - THESIS_NEUTRAL_DEG):+.3f}°, the difference `docs/reproduction.md` explains",
              "for the SLIP itself: every angle of Sec. 3.3 is a multiple of 0.25° (a search grid), and",
              "28.75° is the grid point nearest to the exact value. At d = 0 the family of the figure has",
              f"the SLIP's eigenvalue (above one up to {v_slip_unstable:.2f} m/s at this apex height, below one from",
              f"{v_slip_stable:.2f} m/s) plus the pitch pair (1, 1), so it is at best marginal: never",
              "asymptotically stable in pitch.", "",
              "```console", f"$ {CLI['d0']}", run_cli(CLI["d0"]), "```", ""]
    # --- comparison 2: Hyon & Emura's statement about passive one-legged running
    rho = {d: [fp.stability.spectral_radius for _, fp in fam] for d, fam in families.items()}
    speeds = {d: [fp.state[2] for _, fp in fam] for d, fam in families.items()}
    all_unstable = all(r > 1 for d in OFFSETS if d != 0 for r in rho[d])
    lines += ["### 4.2 Offset hip: passive one-legged running is unstable (Hyon & Emura)", "",
              f"Hyon and Emura's page on their planar one-legged passive runner ({HYON_URL}; Advanced",
              "Robotics 2004) reports, from Newton–Raphson fixed points of the exact hybrid map with",
              "variational equations, that its non-trivial passive running gaits are unstable period-one",
              "gaits (the linearised Poincaré map has an eigenvalue of modulus above one) and that the",
              "instability grows with forward speed. The page gives no parameters or eigenvalues, so what",
              "can be compared is the statement:", "",
              "| hip offset d [m] | fixed points | speeds [m/s] | spectral radius | along rising speed |",
              "|---|---|---|---|---|"]
    for d in OFFSETS:
        if not rho[d]:
            continue
        lines.append(f"| {d:+.2f} | {len(rho[d])} | {min(speeds[d]):.2f}–{max(speeds[d]):.2f} | "
                     f"{min(rho[d]):.4f}–{max(rho[d]):.4f} | {trend(speeds[d], rho[d])} |")
    lines += ["",
              f"* **Unstable: {'agrees' if all_unstable else 'DISAGREES'}.** Every passive fixed point found with the "
              "hip off the centre of mass (d ≠ 0) has an eigenvalue of modulus above one.",
              "* **Growing with speed: agrees for the hip below the centre of mass** (d > 0: at d = 0.05 m the",
              f"  spectral radius {trend(speeds[0.05], rho[0.05])}; at d = 0.1 m it {trend(speeds[0.1], rho[0.1])}),",
              f"  **not for the hip above it** (d < 0: at d = −0.05 m it {trend(speeds[-0.05], rho[-0.05])}, an",
              f"  oscillatory torso mode just outside the unit circle; at d = −0.1 m it {trend(speeds[-0.1], rho[-0.1])}).",
              "* **Why they can differ.** Their variational equations cross a discrete jump (an impact, so",
              "  their leg has mass) and their geometry is not on the page; here the leg is massless and the",
              "  energy conserved exactly. With the hip at the centre of mass (d = 0) the instability is the",
              "  SLIP's at low speed only, and the pitch is neutral — the offset is what makes the torso an",
              "  unstable mode, below the centre of mass like an inverted pendulum about the hip.", "",
              "## Reproduce", "", "```console", "$ make monopod            # this page and its figure",
              "$ .venv/bin/python -m pytest -q tests/examples/test_monopod.py", "```", ""]
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "monopod.md")
    ap.add_argument("--figures", type=Path, default=ROOT / "docs" / "figures" / "monopod")
    args = ap.parse_args(argv)
    model = get_model("monopod")
    families = {d: family(model, d) for d in OFFSETS}
    fig = args.figures / "spectral_radius.png"
    figure(fig, families)
    try:
        fig_rel = str(fig.resolve().relative_to(args.out.resolve().parent))
    except ValueError:
        fig_rel = str(fig.resolve())
    text = document(fig_rel, families, model)
    write_atomic(args.out, text)
    print(f"wrote {args.out} and {fig}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
