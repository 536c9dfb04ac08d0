#!/usr/bin/env python
"""stridemap benchmarks: stridemap against the thesis's method, in one process.

The yardstick is ``tests/oracles/peer.py``: the same passive SLIP / Scout II models
integrated with ``scipy.integrate.solve_ivp`` (DOP853, rtol = atol = 1e-12,
terminal events, restart at every event, numpy right-hand side), Jacobians by
central finite differences (dx = 1e-6), the same minimum-norm Newton iteration
(Section 3.4.2 of the thesis does this with MATLAB ode45).

What is measured (``make bench`` runs ``python benchmarks/run.py``, then ``benchmarks/sweep_bench.py``):

* per test point (SLIP neutral stride; Scout II Fig. 3.10 fixed point; Scout II at
  3.5 m/s in the double-stance and in the mid-flight sequence): median and spread
  over ``--runs`` (>= 20) runs of one map, and of the map with A = dP/dx and
  B = dP/du (stridemap interpreted and compiled: exact AD; peer: central FD);
  the implementations are called round-robin in the same process, so the ratios
  peer / stridemap see the same machine load;
* accuracy next to speed: |P - P_ref|, |A - A_ref|, |B - B_ref| against the peer
  at rtol = atol = 1e-13 with a 4th-order central-difference Jacobian;
* the Fig. 3.10 Newton solve from the thesis's guess (16 deg, 12 deg;
  (0.38 m, 0, 1.4 m/s, 120 deg/s)): wall time, iterations, map evaluations and
  final residual, stridemap against the peer;
* a 200-point symmetric family (continuation) at y = 0.35 m, xdot = 1 m/s;
* where the time goes: Python overhead of ``ReturnMap.evaluate`` over the bare
  CasADi call, the Fig. 3.10 Newton solve split into its evaluations (bare C and
  ``evaluate``'s Python) and the solver's Python, integrator steps and RHS calls of
  stridemap and of the peer;
* one ReturnMap shared by 1, 2 and 4 threads: its per-thread buffers
  against the alternative of one buffer set behind a lock (``--threads-only`` runs
  just this section and writes nothing).

The table goes to stdout and everything to ``benchmarks/results.json``.
``--quick`` is a tiny mode for the smoke test (2 runs, SLIP and Fig. 3.10 only, a 3-point family);
``--interpreted-only`` skips the C compilation.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import platform
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "tests" / "oracles"))  # the scipy peer, the independent oracle

import casadi  # noqa: E402
import scipy  # noqa: E402

import peer  # noqa: E402
import stridemap  # noqa: E402
import stridemap.core.returnmap as _rm  # noqa: E402
from stridemap import ReturnMap  # noqa: E402
from stridemap.solvers.continuation import symmetric_family  # noqa: E402
from stridemap.errors import NoConvergenceError  # noqa: E402
from stridemap.solvers.fixedpoint import fixed_touchdown, neutral_angle, symmetric  # noqa: E402
from stridemap.solvers.stability import energy_gradient  # noqa: E402

DEG = math.pi / 180.0
FIG310_TOUCHDOWN = (16 * DEG, 12 * DEG)
FIG310_GUESS = (0.38, 0.0, 1.4, 120 * DEG)
FIG310_POINT = (0.328325, 0.0, 1.411, 2.50576)
PEER_TOL = 1e-12
REF_TOL = 1e-13
REF_TOL_CHECK = 3e-14  # scipy clips rtol below 2.2e-14
FD_DX = 1e-6
REF_H = (2e-4, 1e-4)  # 4th-order central differences of the reference; the second step estimates its error
# (h = 1e-3 is too coarse: the flight time to touchdown goes like sqrt(y - l0 cos gamma), 18 mm above
# touchdown at Fig. 3.10, so the 5th derivative in y is ~1e8 and h^4 truncation reaches 1e-5)
FAMILY = dict(y=0.35, xdot=1.0, max_points=200, step=0.025, step_max=0.025)
TARGETS = {"scout2_map_jac_compiled_ms": 0.5, "newton_speedup": 100.0, "family_s": 2.0,
           # map + A, B against the peer's bare map, and the Newton solve against the peer's
           "map_jac_vs_peer_map": 50.0, "newton_speedup_vs_peer": 250.0}


# ---------------------------------------------------------------------------------------------
# machine and timing helpers
# ---------------------------------------------------------------------------------------------

def machine_info() -> dict:
    info = {"cpu_model": None, "logical_cpus": os.cpu_count(), "platform": platform.platform(),
            "python": platform.python_version(), "numpy": np.__version__, "scipy": scipy.__version__,
            "casadi": casadi.__version__, "stridemap": getattr(stridemap, "__version__", None)}
    try:
        info["usable_cpus"] = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        info["usable_cpus"] = None
    try:
        text = Path("/proc/cpuinfo").read_text()
        fields = {}
        for line in text.splitlines():
            if ":" in line:
                k, v = (s.strip() for s in line.split(":", 1))
                fields.setdefault(k, v)
        info["cpu_model"] = fields.get("model name")
        info["cpu_cores_per_socket"] = int(fields["cpu cores"]) if "cpu cores" in fields else None
        info["cpu_mhz"] = float(fields["cpu MHz"]) if "cpu MHz" in fields else None
        info["cache_size"] = fields.get("cache size")
        info["cpu_flags_avx2"] = "avx2" in fields.get("flags", "").split()
    except OSError:
        pass
    for cc in (os.environ.get("CC"), "gcc", "cc"):
        if not cc:
            continue
        try:
            out = subprocess.run([cc, "--version"], capture_output=True, text=True, timeout=10)
            if out.returncode == 0:
                info["c_compiler"] = out.stdout.splitlines()[0]
                break
        except (OSError, subprocess.TimeoutExpired):
            continue
    return info


def load_average():
    try:
        return [round(v, 2) for v in os.getloadavg()]
    except OSError:
        return None


def stats_ms(samples_s) -> dict:
    a = np.asarray(samples_s, float) * 1e3
    return {"median_ms": float(np.median(a)), "q1_ms": float(np.percentile(a, 25)),
            "q3_ms": float(np.percentile(a, 75)), "min_ms": float(a.min()), "max_ms": float(a.max()),
            "runs": int(a.size)}


def round_robin(fns: dict, runs: int) -> dict:
    """Time every callable ``runs`` times, one call of each per round (same load for all)."""
    for f in fns.values():  # warm-up: compilation, caches, first-call allocations
        f()
    samples = {k: [] for k in fns}
    for _ in range(runs):
        for k, f in fns.items():
            t0 = time.perf_counter()
            f()
            samples[k].append(time.perf_counter() - t0)
    return {k: stats_ms(v) for k, v in samples.items()}


def timed(f, runs: int, warmup: bool = True):
    """Run ``f`` ``runs`` times (after one warm-up call); returns (stats, last result)."""
    out = f() if warmup else None
    ts = []
    for _ in range(runs):
        t0 = time.perf_counter()
        out = f()
        ts.append(time.perf_counter() - t0)
    return stats_ms(ts), out


# ---------------------------------------------------------------------------------------------
# the peer (scipy) wrapped with the same signature
# ---------------------------------------------------------------------------------------------

def peer_map(model, x, u, tol=PEER_TOL):
    if model == "slip":
        return np.array(peer.slip_map(tuple(x), float(u[0]), rtol=tol, atol=tol)["next"])
    return np.array(peer.scout2_map(tuple(x), tuple(u), rtol=tol, atol=tol)["next"])


def peer_full(model, x, u, tol=PEER_TOL):
    if model == "slip":
        return peer.slip_map(tuple(x), float(u[0]), rtol=tol, atol=tol)
    return peer.scout2_map(tuple(x), tuple(u), rtol=tol, atol=tol)


def peer_map_fd(model, x, u, with_b=True, tol=PEER_TOL, dx=FD_DX):
    """Map + central-difference A (and B): 1 + 2 nx (+ 2 nu) maps, the thesis's Eq. 3.25."""
    x, u = np.asarray(x, float), np.asarray(u, float)
    p = peer_map(model, x, u, tol)
    A = peer.fd_jacobian(lambda xx: peer_map(model, xx, u, tol), x, dx)
    B = peer.fd_jacobian(lambda uu: peer_map(model, x, uu, tol), u, dx) if with_b else None
    return p, A, B


def fd4(fun, z, h):
    """4th-order central differences, columns of d fun / d z."""
    z = np.asarray(z, float)
    cols = []
    for i in range(z.size):
        e = np.zeros_like(z)
        e[i] = h
        cols.append((8 * (fun(z + e) - fun(z - e)) - (fun(z + 2 * e) - fun(z - 2 * e))) / (12 * h))
    return np.column_stack(cols)


def reference(model, x, u):
    """P_ref, A_ref, B_ref from the peer at rtol = atol = 1e-13 (FD4, two steps for an error estimate)."""
    x, u = np.asarray(x, float), np.asarray(u, float)
    P = peer_map(model, x, u, REF_TOL)
    A = [fd4(lambda xx: peer_map(model, xx, u, REF_TOL), x, h) for h in REF_H]
    B = [fd4(lambda uu: peer_map(model, x, uu, REF_TOL), u, h) for h in REF_H]
    P14 = peer_map(model, x, u, REF_TOL_CHECK)
    return {"P": P, "A": A[0], "B": B[0],
            "P_uncertainty": float(np.max(np.abs(P - P14))),
            "A_uncertainty": float(np.max(np.abs(A[0] - A[1]))),
            "B_uncertainty": float(np.max(np.abs(B[0] - B[1])))}


def errors(ref, P, A=None, B=None) -> dict:
    out = {"P_err": float(np.max(np.abs(np.asarray(P) - ref["P"])))}
    if A is not None:
        out["A_err"] = float(np.max(np.abs(A - ref["A"])))
        out["A_rel_err"] = out["A_err"] / float(np.max(np.abs(ref["A"])))
    if B is not None:
        out["B_err"] = float(np.max(np.abs(B - ref["B"])))
        out["B_rel_err"] = out["B_err"] / float(np.max(np.abs(ref["B"])))
    return out


# ---------------------------------------------------------------------------------------------
# benchmark sections
# ---------------------------------------------------------------------------------------------

def test_points(maps, quick=False) -> list:
    """The benchmark strides: SLIP neutral, Fig. 3.10, and 3.5 m/s in each Scout II sequence."""
    slip, scout = maps["slip"]["default"], maps["scout2"]["default"]
    pts = []
    fp = neutral_angle(slip, 1.0, 7.0)
    pts.append(dict(name="slip_neutral_1m_7mps", model="slip", x=list(fp.state), u=list(fp.touchdown),
                    origin="neutral_angle(y=1 m, xdot=7 m/s)"))
    pts.append(dict(name="scout2_fig3_10", model="scout2", x=list(FIG310_POINT), u=list(FIG310_TOUCHDOWN),
                    origin="Fig. 3.10 fixed point (16 deg, 12 deg)"))
    for thd, name in (() if quick else ((1.0, "scout2_3p5mps_double_stance"), (4.0, "scout2_3p5mps_mid_flight"))):
        fp = symmetric(scout, 0.35, 3.5, thd)
        pts.append(dict(name=name, model="scout2", x=list(fp.state), u=list(fp.touchdown),
                        origin=f"symmetric(y=0.35 m, xdot=3.5 m/s, thetadot={thd} rad/s)"))
    for p in pts:
        s = maps[p["model"]]["default"].evaluate(p["x"], p["u"], jacobian=False)
        p["label"] = s.label
        p["sequence"] = list(s.sequence)
        p["peer_sequence"] = list(peer_full(p["model"], p["x"], p["u"])["sequence"])
    return pts


def bench_point(pt, maps, runs, variants):
    model, x, u = pt["model"], np.asarray(pt["x"]), np.asarray(pt["u"])
    fns = {("map", "peer"): lambda: peer_map(model, x, u),
           ("map+A,B", "peer FD"): lambda: peer_map_fd(model, x, u, with_b=True),
           ("map+A", "peer FD (thesis)"): lambda: peer_map_fd(model, x, u, with_b=False)}
    for v in variants:
        P = maps[model][v]
        fns[("map", v)] = lambda P=P: P.evaluate(x, u, jacobian=False)
        fns[("map+A,B", v)] = lambda P=P: P.evaluate(x, u)
    t = round_robin(fns, runs)
    rows = []
    for (kind, impl), st in t.items():
        rows.append(dict(point=pt["name"], model=model, row=kind, impl=impl, **st))
    # ratios peer / stridemap (same process, same rounds)
    for r in rows:
        if r["impl"].startswith("peer"):
            continue
        peer_key = ("map", "peer") if r["row"] == "map" else ("map+A,B", "peer FD")
        r["ratio_peer_over"] = t[peer_key]["median_ms"] / r["median_ms"]
        if r["row"] == "map+A,B":
            r["ratio_peer_thesis_A_only_over"] = t[("map+A", "peer FD (thesis)")]["median_ms"] / r["median_ms"]
            # map + A, B against the peer's bare map (no Jacobian), same rounds
            r["ratio_peer_map_over"] = t[("map", "peer")]["median_ms"] / r["median_ms"]
        r["n_maps_peer"] = 1 if r["row"] == "map" else 1 + 2 * (len(x) + len(u))
    return rows


#: Calls of stridemap per round in ``bench_batched``: about one peer map's time of them.
BATCH = 20


def bench_batched(pt, maps, runs, variant, batch=BATCH):
    """The peer's bare map against stridemap's map + A, B called ``batch`` times in a row.

    ``round_robin`` times one call of each implementation per round, so every stridemap call
    starts with caches that the peer's 5 ms of scipy and numpy have just filled with its own
    code and data: it measures a call that is always cold. A Newton solve, a continuation or a
    sweep calls the map many times in a row. Here each round runs the peer once and then
    stridemap ``batch`` times at the same point (the first call of the batch pays the cold
    start, as in real use); the row is the batch's time per call. Both sit in the same rounds,
    so they see the same load.
    """
    model, x, u = pt["model"], np.asarray(pt["x"]), np.asarray(pt["u"])
    P = maps[model][variant]
    peer_f = lambda: peer_map(model, x, u)
    ours = {"map": lambda: P.evaluate(x, u, jacobian=False), "map+A,B": lambda: P.evaluate(x, u)}
    peer_f()
    for f in ours.values():
        f()
    t_peer, t_ours = [], {k: [] for k in ours}
    for _ in range(runs):
        t0 = time.perf_counter()
        peer_f()
        t_peer.append(time.perf_counter() - t0)
        for k, f in ours.items():
            t0 = time.perf_counter()
            for _ in range(batch):
                f()
            t_ours[k].append((time.perf_counter() - t0) / batch)
            peer_f()   # (untimed) the caches as the peer leaves them, before the next batch too
    peer_st = stats_ms(t_peer)
    rows = [dict(point=pt["name"], model=model, impl=variant, row=k, batch=batch, **stats_ms(v),
                 ratio_peer_map_over=peer_st["median_ms"] / stats_ms(v)["median_ms"]) for k, v in t_ours.items()]
    return {"peer_map": peer_st, "rows": rows}


def accuracy_point(pt, maps, variants, ref):
    model, x, u = pt["model"], np.asarray(pt["x"]), np.asarray(pt["u"])
    acc = {"reference": {"rtol_atol": REF_TOL, "jacobian": f"4th-order central differences, h = {REF_H[0]}",
                         "P_uncertainty_vs_3e-14": ref["P_uncertainty"],
                         "A_uncertainty_h_vs_h/2": ref["A_uncertainty"],
                         "B_uncertainty_h_vs_h/2": ref["B_uncertainty"]}}
    for v in variants:
        s = maps[model][v].evaluate(x, u)
        acc[v] = errors(ref, s.next, s.A, s.B)
        acc[v]["energy_drift"] = s.energy_drift
    p, A, B = peer_map_fd(model, x, u)
    acc["peer FD"] = errors(ref, p, A, B)
    acc["peer FD"]["energy_drift"] = float(peer_full(model, x, u)["energy_drift"])
    return acc


def bench_newton(maps, variants, runs, quick=False):
    """The Fig. 3.10 solve, stridemap variants and both peers timed round-robin (same load for all)."""
    u, g = np.array(FIG310_TOUCHDOWN), np.array(FIG310_GUESS)
    out = {"touchdown_deg": [16.0, 12.0], "guess": list(g), "stridemap": {}}
    fns, results = {}, {}
    for v in variants:
        P = maps["scout2"][v]
        try:
            results[v] = fixed_touchdown(P, u, g)
        except NoConvergenceError as exc:
            out["stridemap"][v] = {"converged": False, "error": str(exc), "history": [float(r) for r in exc.residuals]}
            continue
        fns[v] = (lambda P=P: fixed_touchdown(P, u, g))
    for key, method in (("peer", "minnorm"), ("peer_plain", "plain")):
        results[key] = peer.newton_fixed_touchdown(g, u, method=method)
        fns[key] = (lambda method=method: peer.newton_fixed_touchdown(g, u, method=method))
    n = 1 if quick else max(5, runs // 2)
    timing = round_robin(fns, n)
    for v in fns:
        if v.startswith("peer"):
            continue
        fp, P = results[v], maps["scout2"][v]
        lam = np.linalg.eigvals(fp.stride.A)
        # the residual left by the minimum-norm steps lies along grad E: the integrator's energy drift
        gE = energy_gradient("scout2", P.params, fp.state)
        r = fp.stride.next - fp.state
        out["stridemap"][v] = dict(converged=True, **timing[v], iterations=fp.iterations, evaluations=fp.evaluations,
                                   residual_along_gradE=float(abs(r @ gE) / np.linalg.norm(gE)),
                                   energy_drift=fp.stride.energy_drift,
                                   residual=fp.residual, full_residual=fp.full_residual, x=list(fp.state),
                                   history=list(fp.history),
                                   unit_eigenvalue_err=float(np.min(np.abs(lam - 1.0))),
                                   peer_residual_at_x=float(np.max(np.abs(
                                       peer_map("scout2", fp.state, u) - fp.state))))
    for key, method in (("peer", "minnorm"), ("peer_plain", "plain")):
        r = results[key]
        out[key] = dict(method=method, converged=bool(r["converged"]), **timing[key], iterations=int(r["iterations"]),
                        evaluations=int(r["nfev"]), residual=float(r["residual"]), x=list(r["x"]),
                        history=[float(h[1]) for h in r["history"]])
    out["peer"]["description"] = "peer.newton_fixed_touchdown, min-norm (drops 1 singular value), FD Jacobian"
    out["peer_plain"]["description"] = "peer.newton_fixed_touchdown(method='plain'), the thesis's Eq. 3.24"
    out["timing"] = f"round-robin, {n} rounds after a warm-up call of each"
    for v, s in out["stridemap"].items():
        if s.get("converged"):
            s["ratio_peer_over"] = out["peer"]["median_ms"] / s["median_ms"]
            s["ratio_peer_plain_over"] = out["peer_plain"]["median_ms"] / s["median_ms"]
            s["x_diff_vs_peer"] = float(np.max(np.abs(np.array(s["x"]) - np.array(out["peer"]["x"]))))
            s["x_diff_vs_peer_plain"] = float(np.max(np.abs(np.array(s["x"]) - np.array(out["peer_plain"]["x"]))))
    return out


def bench_family(P, quick):
    kw = dict(FAMILY)
    if quick:
        kw["max_points"] = 3
    out = {}
    runs = [("family", kw)]
    if not quick:
        runs.append(("default_step", dict(y=kw["y"], xdot=kw["xdot"], max_points=kw["max_points"])))
    for name, k in runs:
        t0 = time.perf_counter()
        fam = symmetric_family(P, k["y"], k["xdot"], **{a: b for a, b in k.items() if a not in ("y", "xdot")})
        dt = time.perf_counter() - t0
        thd = np.degrees(fam.thetadot)
        out[name] = dict(settings=k, wall_s=dt, points=len(fam.points), evaluations=fam.evaluations,
                         ms_per_point=dt / max(1, len(fam.points)) * 1e3,
                         ms_per_evaluation=dt / max(1, fam.evaluations) * 1e3,
                         thetadot_deg=[float(thd.min()), float(thd.max())] if thd.size else None,
                         stop_reason=fam.stop_reason,
                         events=[(e.index, e.kind, e.detail) for e in fam.events])
    return out


def integrator_counts(pt, P, tol):
    """Integrator work per stride: stridemap's compiled DOP853 driver (map + A, B), its erk path
    (nominal map) and the peer's solve_ivp (nominal map)."""
    x, u = np.asarray(pt["x"]), np.asarray(pt["u"])
    counts = {}
    if P.compiled:
        Pc = P if P.tol == tol else ReturnMap(pt["model"], tol=tol, compiled=True)
        counts.update({f"dop853_{k}": v for k, v in Pc.integrator_stats(x, u).items() if k != "method"})
    Pi = ReturnMap(pt["model"], tol=tol, compiled=False)
    counts.update({f"erk_{k}": v for k, v in Pi.integrator_stats(x, u).items() if k != "method"})
    calls = {"nfev": 0, "segments": 0}
    orig = peer.solve_ivp

    def counting(*a, **k):
        sol = orig(*a, **k)
        calls["nfev"] += int(sol.nfev)
        calls["segments"] += 1
        return sol

    peer.solve_ivp = counting
    try:
        peer_map(pt["model"], x, u)
    finally:
        peer.solve_ivp = orig
    counts["peer_rhs"] = calls["nfev"]
    counts["peer_segments"] = calls["segments"]
    return counts


def overhead(pt, P, runs):
    """Python overhead of ReturnMap.evaluate over the bare compiled CasADi calls (same arguments).

    ``evaluate`` calls the compiled Functions through ``casadi.FunctionBuffer`` (``P._call_*``); the
    bare C call is the buffer's eval with the arguments already in place. The generic
    ``Function.__call__`` with numpy arguments is timed too, for comparison.
    """
    x, u = np.asarray(pt["x"]), np.asarray(pt["u"])
    pv = P._pv
    u = np.concatenate([u, np.zeros(P.nu)])  # the Functions' u: touchdown angles, then flat ground
    call_stride, call_jac, call_start = P._calls()   # this thread's buffers (evaluate uses them too)
    for c in (call_stride, call_jac, call_start):
        c(x, u, pv)  # the buffers now hold (x, u, p); evaluate below writes the same values
    fns = {"evaluate(jacobian=False)": lambda: P.evaluate(x, u[:P.nu], jacobian=False),
           "bare stride FunctionBuffer": call_stride.run,
           "bare stride Function": lambda: P._stride(x, u, pv),
           "evaluate(jacobian=True)": lambda: P.evaluate(x, u[:P.nu]),
           "bare stride_jac FunctionBuffer": call_jac.run,
           "bare stride_jac Function": lambda: P._jac(x, u, pv),
           "start-apex check FunctionBuffer": call_start.run,
           "start-apex check Function": lambda: P._start(x, u, pv),
           "_check (input validation)": lambda: P.check_inputs(x, u[:P.nu])}
    t = round_robin(fns, runs)
    med = {k: v["median_ms"] for k, v in t.items()}
    return {"calls": t,
            "python_overhead_map_ms": med["evaluate(jacobian=False)"] - med["bare stride FunctionBuffer"],
            "python_overhead_jac_ms": med["evaluate(jacobian=True)"] - med["bare stride_jac FunctionBuffer"],
            "generic_call_extra_map_ms": med["bare stride Function"] - med["bare stride FunctionBuffer"],
            "generic_call_extra_jac_ms": med["bare stride_jac Function"] - med["bare stride_jac FunctionBuffer"]}


def newton_overhead(P, runs):
    """Where the Fig. 3.10 Newton solve's time goes: ``fixed_touchdown`` from the thesis's guess, split.

    Timed round-robin: the solve (``total``); its map evaluations alone (the same
    ``P.evaluate`` calls, recorded from one solve, replayed back to back: ``evaluations``);
    the bare compiled calls of those evaluations (the ``stride_jac`` FunctionBuffer eval,
    arguments written in place: ``bare_calls``); and the solve with each evaluation replaced by
    a lookup of its recorded stride (``python_alone``: the solver's own Python, measured
    directly). ``python_rest_ms`` = total − evaluations (the solver's Python, as the solve sees
    it: it includes the evaluations' cache misses); ``evaluate_python_ms`` = evaluations − bare calls.
    """
    u, g = np.array(FIG310_TOUCHDOWN), np.array(FIG310_GUESS)
    calls, strides = [], {}
    evaluate = P.evaluate

    def key(x, uu, kw):
        return np.asarray(x, float).tobytes(), np.asarray(uu, float).tobytes(), kw.get("jacobian", True)

    def recording(x, uu, **kw):
        s = evaluate(x, uu, **kw)
        calls.append((np.array(x, float), np.array(uu, float), kw))
        strides[key(x, uu, kw)] = s
        return s

    def solve_with(ev):
        P.evaluate = ev   # the instance attribute shadows the method
        try:
            return fixed_touchdown(P, u, g)
        finally:
            del P.evaluate

    fp = solve_with(recording)
    call_jac = P._calls()[1]
    flat = np.zeros(P.nu)

    def replay():
        for x, uu, kw in calls:
            evaluate(x, uu, **kw)

    def bare():
        for x, uu, kw in calls:
            call_jac.args[0][:] = x
            call_jac.args[1][:] = np.concatenate([uu, flat])
            call_jac.args[2][:] = P._pv
            call_jac.run()

    fns = {"total": lambda: fixed_touchdown(P, u, g), "evaluations": replay, "bare_calls": bare,
           "python_alone": lambda: solve_with(lambda x, uu, **kw: strides[key(x, uu, kw)])}
    t = round_robin(fns, runs)
    med = {k: v["median_ms"] for k, v in t.items()}
    return {"calls": t, "evaluations": len(calls), "iterations": fp.iterations,
            "total_ms": med["total"], "evaluations_ms": med["evaluations"], "bare_calls_ms": med["bare_calls"],
            "python_rest_ms": med["total"] - med["evaluations"], "python_alone_ms": med["python_alone"],
            "evaluate_python_ms": med["evaluations"] - med["bare_calls"]}


def _locked_map(P):
    """A copy of ``P`` whose threads all evaluate through one set of buffers, serialised by a lock.

    ``evaluate``'s fast path writes a stride's arguments into the buffers and reads its results
    from them, so the lock is held over the whole call (the per-thread buffers of ``P`` need none).
    """
    Q = ReturnMap(P.model, P.params, tol=P.tol, t_max=P.t_max, compiled=P.compiled)
    lock = threading.Lock()
    shared = Q._calls()   # the buffers of this thread, used by every thread
    Q._calls = lambda: shared   # the instance attribute shadows ReturnMap._calls
    evaluate = Q.evaluate

    def locked(*args, **kwargs):
        with lock:
            return evaluate(*args, **kwargs)
    Q.evaluate = locked
    return Q


def _threaded_wall(P, x, u, nthreads, strides):
    """Wall time of ``strides`` evaluations (map + A, B) of one shared map split over ``nthreads``."""
    per = strides // nthreads
    barrier = threading.Barrier(nthreads + 1)

    def work():
        barrier.wait()
        for _ in range(per):
            P.evaluate(x, u)

    threads = [threading.Thread(target=work) for _ in range(nthreads)]
    for t in threads:
        t.start()
    barrier.wait()
    t0 = time.perf_counter()
    for t in threads:
        t.join()
    return time.perf_counter() - t0


def bench_threads(P, runs, quick=False):
    """One ReturnMap shared by 1, 2, 4 threads: per-thread FunctionBuffers (ReturnMap) vs one locked set.

    Each row: the wall time of a fixed batch of Scout II map + A, B evaluations at the Fig. 3.10
    point, split evenly over the threads, per stride (median over ``runs`` rounds; the variants
    and thread counts alternate within each round, so they see the same load). ``speedup`` is
    the 1-thread per-thread-buffer median over the row's; ``speedup_min`` the same for the
    fastest round (the least disturbed by other load on a shared machine).
    """
    x, u = np.array(FIG310_POINT), np.array(FIG310_TOUCHDOWN)
    variants = {"per-thread buffers": P, "one buffer set + lock": _locked_map(P)}
    strides = (40 if quick else 400) if P.compiled else (8 if quick else 40)
    counts = (1, 2, 4)
    ref = P.evaluate(x, u)
    for Q in variants.values():   # warm-up; and both variants give the same stride
        assert np.array_equal(Q.evaluate(x, u).A, ref.A)
    samples = {(v, n): [] for v in variants for n in counts}
    for _ in range(max(3, runs)):
        for v, Q in variants.items():
            for n in counts:
                samples[(v, n)].append(_threaded_wall(Q, x, u, n, strides) / (strides // n * n))
    base = float(np.median(samples[("per-thread buffers", 1)]))
    base_min = float(np.min(samples[("per-thread buffers", 1)])) * 1e3
    rows = []
    for (v, n), ts in samples.items():
        st = stats_ms(ts)
        rows.append(dict(variant=v, threads=n, ms_per_stride=st["median_ms"], q1_ms=st["q1_ms"],
                         q3_ms=st["q3_ms"], min_ms=st["min_ms"], rounds=st["runs"],
                         speedup=base / (st["median_ms"] * 1e-3), speedup_min=base_min / st["min_ms"]))
    return {"map": "compiled" if P.compiled else "interpreted", "strides_per_batch": strides,
            "usable_cpus": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count(),
            "gil_released": "casadi is built with SWIG -threads (CASADI_WITH_PYTHON_GIL_RELEASE)"
                            if "-threads" in casadi.CasadiMeta.swig_flags() else "no",
            "rows": rows}


def print_threads(th, out=print):
    out(f"one shared ReturnMap ({th['map']}, Scout II map + A, B at Fig. 3.10), {th['usable_cpus']} usable CPUs; "
        f"GIL released by CasADi: {th['gil_released']}")
    out(f"  {'variant':24s} {'threads':>7s} {'median [q1, q3] ms/stride':>29s} {'speed-up':>9s} "
        f"{'min ms':>8s} {'speed-up':>9s}")
    for r in th["rows"]:
        out(f"  {r['variant']:24s} {r['threads']:7d} {r['ms_per_stride']:12.4f} [{r['q1_ms']:.4f}, {r['q3_ms']:.4f}]"
            f" {r['speedup']:9.2f} {r['min_ms']:8.4f} {r['speedup_min']:9.2f}")
    out("  (median: typical under the machine's load; min: the least disturbed round)")


# ---------------------------------------------------------------------------------------------
# output
# ---------------------------------------------------------------------------------------------

def _fmt_ms(r):
    return f"{r['median_ms']:9.3f} [{r['q1_ms']:.3f}, {r['q3_ms']:.3f}]"


def print_table(res, out=print):
    m = res["machine"]
    out(f"stridemap benchmarks — {m['cpu_model']}, {m['logical_cpus']} logical CPUs, casadi {m['casadi']}, "
        f"scipy {m['scipy']}; load average {res['load_average_start']} -> {res['load_average_end']}")
    out(f"{res['settings']['runs']} round-robin runs per row; times: median [q1, q3] ms; "
        "ratio = peer / row, same process (map+A,B rows: peer FD; last column: the peer's bare map / row)")
    out("")
    hdr = f"{'point':30s} {'row':8s} {'implementation':26s} {'median [q1, q3] ms':>30s} {'ratio':>8s} " \
          f"{'|P-Pref|':>9s} {'|A-Aref|':>9s} {'|B-Bref|':>9s} {'peer map/row':>12s}"
    out(hdr)
    out("-" * len(hdr))
    for r in res["timings"]:
        acc = res["accuracy"][r["point"]]
        key = "peer FD" if r["impl"].startswith("peer") else r["impl"]
        a = acc.get(key, {})
        pe = f"{a.get('P_err', float('nan')):9.1e}"
        ae = f"{a.get('A_err', float('nan')):9.1e}" if r["row"] != "map" else " " * 9
        be = f"{a.get('B_err', float('nan')):9.1e}" if r["row"] == "map+A,B" else " " * 9
        ratio = f"{r['ratio_peer_over']:8.1f}" if "ratio_peer_over" in r else " " * 8
        pm = f"{r['ratio_peer_map_over']:12.1f}" if "ratio_peer_map_over" in r else ""
        out(f"{r['point']:30s} {r['row']:8s} {r['impl']:26s} {_fmt_ms(r):>30s} {ratio} {pe} {ae} {be} {pm}")
    out("")
    if res.get("batched"):
        out(f"the same side by side, stridemap called {BATCH} times in a row per round (after the peer's map; "
            "ms per call; ratio = peer's bare map / row):")
        for name, b in res["batched"].items():
            out(f"  {name:30s} peer map {_fmt_ms(b['peer_map'])}   " + "   ".join(
                f"{r['row']} {_fmt_ms(r)} ({r['ratio_peer_map_over']:.1f}x)" for r in b["rows"]))
        out("")
    out(f"reference: peer at rtol = atol = 1e-13, 4th-order central differences (h = {REF_H[0]:g}); "
        f"its own error (h vs {REF_H[1]:g}, 1e-13 vs 3e-14):")
    for name, a in res["accuracy"].items():
        r = a["reference"]
        out(f"  {name:30s} P {r['P_uncertainty_vs_3e-14']:.1e}   A {r['A_uncertainty_h_vs_h/2']:.1e}   "
            f"B {r['B_uncertainty_h_vs_h/2']:.1e}")
    out("")
    nw = res["newton"]
    out("Fig. 3.10 Newton solve from the thesis's guess (16, 12 deg; 0.38 m, 0, 1.4 m/s, 120 deg/s):")
    out(f"  {'implementation':26s} {'median [q1, q3] ms':>30s} {'iter':>5s} {'maps':>5s} {'residual':>9s} "
        f"{'ratio':>7s}  x*")
    for key, label in (("peer", "peer FD, min-norm"), ("peer_plain", "peer FD, plain (Eq. 3.24)")):
        p = nw[key]
        out(f"  {label:26s} {_fmt_ms(p):>30s} {p['iterations']:5d} {p['evaluations']:5d} "
            f"{p['residual']:9.1e} {'':>7s}  {np.round(p['x'], 7).tolist()}")
    for v, s in nw["stridemap"].items():
        if not s.get("converged"):
            out(f"  {v:26s} did not converge: {s['error'][:90]}")
            continue
        out(f"  {v:26s} {_fmt_ms(s):>30s} {s['iterations']:5d} {s['evaluations']:5d} {s['residual']:9.1e} "
            f"{s['ratio_peer_over']:7.1f}  {np.round(s['x'], 7).tolist()}  (vs plain: {s['ratio_peer_plain_over']:.1f}x; "
            f"residual along grad E {s['residual_along_gradE']:.1e}, energy drift {s['energy_drift']:.1e})")
    out("  ratio = peer min-norm / row; both peers converge from the same guess, the min-norm one to another "
        "family member (thetadot ~120 deg/s), the plain one to stridemap's (~143.6 deg/s)")
    out("")
    for name, f in res["family"].items():
        out(f"family ({name}): {f['points']} points in {f['wall_s']:.2f} s ({f['ms_per_point']:.1f} ms/point, "
            f"{f['evaluations']} map+Jacobian evaluations, {f['ms_per_evaluation']:.2f} ms each), settings "
            f"{f['settings']}, thetadot {f['thetadot_deg']} deg/s, stop: {f['stop_reason']}")
    out("")
    out(f"where the time goes ({res['settings']['main_variant']}, tol 1e-12):")
    for name, o in res["overhead"].items():
        c = o["calls"]
        out(f"  {name}: evaluate map {c['evaluate(jacobian=False)']['median_ms']:.3f} ms vs bare C "
            f"{c['bare stride FunctionBuffer']['median_ms']:.3f} (generic call {c['bare stride Function']['median_ms']:.3f}); "
            f"evaluate map+A,B {c['evaluate(jacobian=True)']['median_ms']:.3f} vs bare C "
            f"{c['bare stride_jac FunctionBuffer']['median_ms']:.3f} (generic {c['bare stride_jac Function']['median_ms']:.3f}); "
            f"start-apex check {c['start-apex check FunctionBuffer']['median_ms'] * 1e3:.0f} us, "
            f"_check {c['_check (input validation)']['median_ms'] * 1e3:.0f} us")
    if "overhead_newton" in res:
        o = res["overhead_newton"]
        out(f"  Fig. 3.10 Newton solve: {o['total_ms']:.3f} ms = {o['evaluations']} evaluations "
            f"{o['evaluations_ms']:.3f} ms (bare C {o['bare_calls_ms']:.3f}, evaluate's Python "
            f"{o['evaluate_python_ms']:.3f}) + solver Python {o['python_rest_ms']:.3f} ms "
            f"(alone, evaluations looked up: {o['python_alone_ms']:.3f} ms)")
    for name, c in res["integrator_counts"].items():
        out(f"  {name}: " + ", ".join(f"{k} {v}" for k, v in c.items()))
    out("")
    if "threads" in res:
        out("")
        print_threads(res["threads"], out)
    if "compile" in res:
        out("cold compile (fresh cache, child process): " + "; ".join(
            f"{m} {c['build_s']:.1f} s ({c['library_bytes'] // 1024} KB)" for m, c in res["compile"].items()
            if isinstance(c, dict) and "build_s" in c) + f"; load {res['compile']['load_average']}")
    out("targets: " + "; ".join(f"{k}: {v['value']:.3g} vs {v['target']} -> {'met' if v['met'] else 'NOT met'}"
                                 for k, v in res["targets"].items()))


_COMPILE_SCRIPT = """
import sys, time
t0 = time.perf_counter()
from stridemap import ReturnMap
t1 = time.perf_counter()
P = ReturnMap(sys.argv[1], compiled=True)
t2 = time.perf_counter()
print(t1 - t0, t2 - t1)
"""


def compile_time(models=("scout2", "slip")) -> dict:
    """Wall time of a cold build of each model's compiled library (a fresh cache directory, a child
    process): what a user's first ``ReturnMap(model)`` costs. Machine load inflates it."""
    import tempfile
    out = {}
    for m in models:
        with tempfile.TemporaryDirectory(prefix="stridemap-bench-cache-") as d:
            env = dict(os.environ, STRIDEMAP_CACHE=d)
            t0 = time.perf_counter()
            r = subprocess.run([sys.executable, "-c", _COMPILE_SCRIPT, m], env=env, capture_output=True, text=True)
            wall = time.perf_counter() - t0
            if r.returncode != 0:
                out[m] = {"error": r.stderr.strip().splitlines()[-1:]}
                continue
            imp, build = (float(v) for v in r.stdout.split())
            libs = [os.path.getsize(os.path.join(d, f)) for f in os.listdir(d) if f.endswith(".so")]
            out[m] = {"build_s": build, "import_s": imp, "process_wall_s": wall, "library_bytes": sum(libs)}
    out["load_average"] = load_average()
    return out


def _jsonable(o):
    if isinstance(o, dict):
        return {str(k): _jsonable(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_jsonable(v) for v in o]
    if isinstance(o, np.ndarray):
        return _jsonable(o.tolist())
    if isinstance(o, (np.floating, float)):
        v = float(o)
        return v if math.isfinite(v) else str(v)
    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, np.bool_):
        return bool(o)
    return o


# ---------------------------------------------------------------------------------------------

def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=None, help="runs per timing row (default 20, quick 2)")
    ap.add_argument("--quick", action="store_true", help="tiny mode for the smoke test")
    ap.add_argument("--interpreted-only", action="store_true",
                    help="skip compiled evaluation (no C compiler needed)")
    ap.add_argument("--out", type=Path, default=HERE / "results.json")
    ap.add_argument("--threads-only", action="store_true",
                    help="only the shared-map thread benchmark; print it and write nothing")
    args = ap.parse_args(argv)
    runs = args.runs if args.runs is not None else (2 if args.quick else 20)
    if args.threads_only:
        th = bench_threads(ReturnMap("scout2", compiled=False if args.interpreted_only else "auto"), runs, args.quick)
        print_threads(th)
        return th
    t_start = time.perf_counter()
    res = {"machine": machine_info(), "load_average_start": load_average()}

    # ReturnMaps: the interpreted and the compiled one at the default tolerance, and the compiled
    # one at tol 1e-10 (a lever of speed, reported next to its accuracy)
    maps = {}
    for model in ("slip", "scout2"):
        maps[model] = {"stridemap interpreted": ReturnMap(model, compiled=False)}
        if not args.interpreted_only:
            maps[model]["stridemap compiled"] = ReturnMap(model, compiled=True)
            if not args.quick:
                maps[model]["stridemap compiled tol=1e-10"] = ReturnMap(model, tol=1e-10, compiled=True)
        maps[model]["default"] = maps[model].get("stridemap compiled", maps[model]["stridemap interpreted"])
    variants = [v for v in maps["scout2"] if v != "default"]
    main_variant = "stridemap compiled" if "stridemap compiled" in variants else "stridemap interpreted"
    res["settings"] = {"runs": runs, "quick": args.quick, "stridemap_tol": _rm.DEFAULT_TOL,
                       "peer": f"solve_ivp DOP853 rtol = atol = {PEER_TOL}, FD central dx = {FD_DX}",
                       "reference": f"peer rtol = atol = {REF_TOL}, 4th-order central differences h = {REF_H}",
                       "variants": variants, "main_variant": main_variant, "family": FAMILY}
    t0 = time.perf_counter()
    pts = test_points(maps, quick=args.quick)
    res["points"] = pts
    res["setup_s"] = time.perf_counter() - t_start
    print(f"setup (ReturnMaps, test points) {res['setup_s']:.1f} s", file=sys.stderr)

    res["timings"], res["accuracy"] = [], {}
    for pt in pts:
        t0 = time.perf_counter()
        res["timings"] += bench_point(pt, maps, runs, variants)
        ref = reference(pt["model"], pt["x"], pt["u"])
        res["accuracy"][pt["name"]] = accuracy_point(pt, maps, variants, ref)
        print(f"{pt['name']}: {time.perf_counter() - t0:.1f} s", file=sys.stderr)

    t0 = time.perf_counter()
    res["newton"] = bench_newton(maps, variants, runs, quick=args.quick)
    print(f"newton: {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    t0 = time.perf_counter()
    res["family"] = bench_family(maps["scout2"][main_variant], args.quick)
    print(f"family: {time.perf_counter() - t0:.1f} s", file=sys.stderr)

    res["overhead"], res["integrator_counts"] = {}, {}
    for pt in pts:
        P = maps[pt["model"]][main_variant]
        res["overhead"][pt["name"]] = overhead(pt, P, max(runs, 50) if not args.quick else runs)
        for tol in ((1e-12,) if args.quick else (1e-12, 1e-10)):
            res["integrator_counts"][f"{pt['name']} tol={tol:g}"] = integrator_counts(pt, P, tol)
    res["overhead_newton"] = newton_overhead(maps["scout2"][main_variant], max(runs, 20) if not args.quick else runs)
    t0 = time.perf_counter()
    res["threads"] = bench_threads(maps["scout2"][main_variant], runs, args.quick)
    print(f"threads: {time.perf_counter() - t0:.1f} s", file=sys.stderr)

    # the targets
    jac = [r for r in res["timings"] if r["model"] == "scout2" and r["row"] == "map+A,B" and r["impl"] == main_variant]
    worst_jac = max(r["median_ms"] for r in jac)
    nw = res["newton"]["stridemap"].get(main_variant, {})
    res["targets"] = {
        "scout2 map+A,B compiled median (worst point) [ms]": dict(
            value=worst_jac, target=f"<= {TARGETS['scout2_map_jac_compiled_ms']}",
            met=worst_jac <= TARGETS["scout2_map_jac_compiled_ms"]),
        "Fig. 3.10 Newton speed-up peer/stridemap": dict(
            value=nw.get("ratio_peer_over", float("nan")), target=f">= {TARGETS['newton_speedup']}",
            met=bool(nw.get("converged")) and nw["ratio_peer_over"] >= TARGETS["newton_speedup"]
            and nw["residual"] <= res["newton"]["peer"]["residual"]),
        "200-point family wall time [s]": dict(
            value=res["family"]["family"]["wall_s"], target=f"< {TARGETS['family_s']}",
            met=res["family"]["family"]["points"] >= FAMILY["max_points"]
            and res["family"]["family"]["wall_s"] < TARGETS["family_s"]),
    }
    if not args.quick and not args.interpreted_only:
        t0 = time.perf_counter()
        res["compile"] = compile_time()
        print(f"compile: {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    t0 = time.perf_counter()
    res["batched"] = {pt["name"]: bench_batched(pt, maps, runs, main_variant)
                      for pt in res["points"] if pt["model"] == "scout2"}
    print(f"batched: {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    peer_map_ratio = [r["ratio_peer_map_over"] for r in jac]
    res["targets"]["scout2 map+A,B compiled vs peer bare map (worst point) [x]"] = dict(
        value=min(peer_map_ratio), target=f">= {TARGETS['map_jac_vs_peer_map']}",
        met=min(peer_map_ratio) >= TARGETS["map_jac_vs_peer_map"])
    batched = [r["ratio_peer_map_over"] for b in res["batched"].values() for r in b["rows"] if r["row"] == "map+A,B"]
    res["targets"][f"same, stridemap called {BATCH} times in a row per round (worst point) [x]"] = dict(
        value=min(batched), target=f">= {TARGETS['map_jac_vs_peer_map']}",
        met=min(batched) >= TARGETS["map_jac_vs_peer_map"])
    res["targets"]["Fig. 3.10 Newton speed-up peer/stridemap, against the peer's FD Newton"] = dict(
        value=nw.get("ratio_peer_over", float("nan")), target=f">= {TARGETS['newton_speedup_vs_peer']}",
        met=bool(nw.get("converged")) and nw["ratio_peer_over"] >= TARGETS["newton_speedup_vs_peer"]
        and nw["residual"] <= res["newton"]["peer"]["residual"])
    res["load_average_end"] = load_average()
    res["total_s"] = time.perf_counter() - t_start
    print_table(res)
    print(f"\ntotal {res['total_s']:.1f} s; results in {args.out}")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(_jsonable(res), indent=1) + "\n")
    return res


if __name__ == "__main__":
    main()
