#!/usr/bin/env python
"""Why the controller-driven replica takes the steps it takes: ``python benchmarks/replica_steps.py``.

The compiled driver's counters (``benchmarks/replica_compiled.json``) say how many DOP853 steps a
stride of the Scout II replica takes driven by the bounding controller and its drive; this script
asks whether the physics or the driver sets that number. Independently of the driver, it

1. samples one stride from the template's example (``ReturnMap("scout2_replica", actuation=...)``,
   the interpreted path: CasADi's ``erk``) and cuts it at the changes of the states that only the
   transitions set (the legs' modes, the drive's regime and power-flow flags): the smooth
   segments between events;
2. integrates every segment again with scipy's ``DOP853`` (Hairer's step-size control, the same
   method as the driver's) from the sampled state at its start, at rtol = atol = 1e-12 (the map's
   tolerance), 1e-10 and 1e-8, checks that it ends on the sampled state, and counts its steps;
3. takes the eigenvalues of the field's Jacobian on the moving coordinates and velocities at the
   start of each segment: the fastest decay rate |λ| gives the time constant 1/|λ| and the step
   DOP853's stability allows there (its stability interval on the negative real axis, from the
   tableau, over |λ|);
4. on the segment with the most steps, integrates again with the error of one state at a
   time left uncontrolled (its atol 1e3): if one state (an energy integral, a timer) set the
   steps, its release would cut them.

Accuracy-limited steps shrink with the tolerance and lie far inside the stability limit; steps
set by stiffness would not move with the tolerance. Writes ``benchmarks/replica_steps.json``.
Takes about 15 s; not part of ``make bench``.
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import casadi as ca
import numpy as np
from scipy.integrate import solve_ivp
from scipy.integrate._ivp import dop853_coefficients as dop

HERE = Path(__file__).resolve().parent

from stridemap import ReturnMap, get_model  # noqa: E402
from stridemap.core.massivemap import erk_integrator  # noqa: E402
from stridemap.robot.config import build  # noqa: E402
from stridemap.util.atomic import write_atomic  # noqa: E402

TOLS = (1e-12, 1e-10, 1e-8)
#: samples of the stride (the segments' ends are known to within one sample spacing)
SAMPLES = 4001


def dop853_stability_interval() -> float:
    """The length r of DOP853's stability interval on the negative real axis: |R(z)| <= 1 on
    [-r, 0], R(z) = 1 + z bᵀ (I - z A)⁻¹ 1 its stability function (the 12 stages of the step)."""
    A, b = dop.A[:dop.N_STAGES, :dop.N_STAGES], dop.B
    one = np.ones(dop.N_STAGES)

    def R(z):
        return 1 + z * b @ np.linalg.solve(np.eye(dop.N_STAGES) - z * A, one)

    zs = np.linspace(0, -10, 100001)
    bad = next(i for i, z in enumerate(zs) if abs(R(z)) > 1 + 1e-12)
    lo, hi = zs[bad - 1], zs[bad]
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if abs(R(mid)) <= 1 + 1e-12 else (lo, mid)
    return -lo


def segments(P, x, u):
    """The stride's samples (t, Z) and its smooth segments: index ranges [i, j] of samples between
    which no piecewise-constant state changes (the first and last sample of each dropped, so that
    no event lies inside)."""
    hs = P.hs
    stride = P.evaluate(x, u, jacobian=False)
    grid = list(np.linspace(0.0, stride.stride_time, SAMPLES))
    F = erk_integrator("replica_steps_dense", hs, P.tol, grid, P.max_step)
    uf = P._full_inputs(np.asarray(u, float))
    z0 = hs.initial_vector(stride.state, P._pv, uf)
    p = np.concatenate([uf, P._pv])
    Z = np.asarray(F(x0=z0, p=p)["xf"])
    frozen = list(hs.piecewise_constant_states)
    key = [tuple(Z[frozen, k].round(9)) for k in range(Z.shape[1])]
    cuts = [0] + [k for k in range(1, len(key)) if key[k] != key[k - 1]] + [len(key)]
    segs = [(a + 1, b - 2) for a, b in zip(cuts[:-1], cuts[1:]) if b - 2 > a + 1]
    return np.array(grid), Z, p, segs, stride


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=HERE / "replica_steps.json")
    args = ap.parse_args(argv)
    m = get_model("scout2_replica")
    P = ReturnMap(m, m.params_type(), actuation=build({}).controller, compiled=False)
    hs = P.hs
    x = np.asarray(m.example[0], float)
    u = np.asarray(P.actuation.inputs(), float)
    t, Z, p, segs, stride = segments(P, x, u)
    names = sorted(hs.index, key=hs.index.get)
    nq = P.massive_model.nq
    f = ca.Function("f", [hs.dae["x"], hs.dae["p"]], [hs.dae["ode"]])
    Jf = ca.Function("J", [hs.dae["x"], hs.dae["p"]], [ca.jacobian(hs.dae["ode"], hs.dae["x"])])

    def fun(_, z):
        return np.asarray(f(z, p)).ravel()

    r_stab = dop853_stability_interval()
    rows, worst = [], None
    for a, b in segs:
        z0 = Z[:, a]
        moving = [k for k in range(2 * nq) if np.ptp(Z[k, a:b + 1]) > 0]
        J = np.asarray(Jf(z0, p))[np.ix_(moving, moving)]
        rate = float(np.max(-np.linalg.eigvals(J).real))
        row = {"t0": t[a], "t1": t[b], "modes": [int(Z[hs.index[f"mode{i}"], a]) for i in range(P.massive_model.nlegs)],
               "fastest_decay_rate_per_s": rate, "time_constant_ms": 1e3 / rate if rate > 0 else None,
               "stability_step_ms": 1e3 * r_stab / rate if rate > 0 else None, "steps": {}}
        for tol in TOLS:
            s = solve_ivp(fun, (t[a], t[b]), z0, method="DOP853", rtol=tol, atol=tol)
            n = s.t.size - 1
            row["steps"][f"{tol:.0e}"] = n
            if tol == TOLS[0]:
                row["mean_step_ms"] = 1e3 * (t[b] - t[a]) / n
                row["end_mismatch"] = float(np.max(np.abs(s.y[:2 * nq, -1] - Z[:2 * nq, b])))
        rows.append(row)
        if worst is None or row["steps"]["1e-12"] > worst[0]["steps"]["1e-12"]:
            worst = (row, a, b)
    row, a, b = worst
    released = {}
    for k in range(len(names)):
        if np.ptp(Z[k, a:b + 1]) > 0:
            atol = np.full(len(names), TOLS[0])
            atol[k] = 1e3
            s = solve_ivp(fun, (t[a], t[b]), Z[:, a], method="DOP853", rtol=TOLS[0], atol=atol)
            released[names[k]] = s.t.size - 1
    out = {"stride_time_s": stride.stride_time, "samples": SAMPLES, "dop853_stability_interval": r_stab,
           "segments": rows, "most_steps_segment": [row["t0"], row["t1"]],
           "steps_with_one_state_released": released,
           "total_steps": {k: sum(r["steps"][k] for r in rows) for k in rows[0]["steps"]}}
    write_atomic(args.out, json.dumps(out, indent=1) + "\n")
    print(f"DOP853 stability interval: [-{r_stab:.3f}, 0]")
    print(f"{'segment [ms]':>17s} {'modes':>7s} {'1/|λ| [ms]':>10s} {'stab. h':>8s} {'mean h':>7s}  steps at "
          + " ".join(f"{k:>6s}" for k in row["steps"]) + "  end mismatch")
    for r in rows:
        tc = "-" if r["time_constant_ms"] is None else f"{r['time_constant_ms']:.2f}"
        st = "-" if r["stability_step_ms"] is None else f"{r['stability_step_ms']:.1f}"
        print(f"{1e3 * r['t0']:7.1f} – {1e3 * r['t1']:6.1f} {str(r['modes']):>7s} {tc:>10s} {st:>8s} "
              f"{r['mean_step_ms']:7.2f}  {'':8s}" + " ".join(f"{n:6d}" for n in r["steps"].values())
              + f"  {r['end_mismatch']:.1e}")
    print("total steps:", out["total_steps"])
    print(f"segment {1e3 * row['t0']:.1f}–{1e3 * row['t1']:.1f} ms, steps with one state's error released "
          f"(all controlled: {row['steps']['1e-12']}):", released)


if __name__ == "__main__":
    main()
