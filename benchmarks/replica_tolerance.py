#!/usr/bin/env python
"""The controller-driven replica's map at looser tolerances against the massless robot's at the
default: ``python benchmarks/replica_tolerance.py``.

:mod:`replica_compiled` compares the two maps at the same tolerance, the default 1e-12. This asks
whether a looser tolerance for the legs with mass would bring the replica within 5× of the robot,
and what it would cost in accuracy. In one process, for each tolerance ``tol`` (default 1e-12,
1e-11, 1e-10, 1e-9, 1e-8), the median CPU time of one stride with A and B and without of

* the replica driven by the bounding controller and its drive (``robot.config``'s default
  controller, ``ReturnMap(model, params, actuation=controller, tol=tol)``) from its example apex;
* the massless controlled robot (:class:`~stridemap.robot.controlled.ControlledMap`) at ``tol``
  and at the default, at its default cycle (solved at the default tolerance);

all of them timed in turn in each round so that all see the same load; the driver's counters of each (steps,
event-search steps, right-hand-side evaluations), and the accuracy of each replica map: the largest
absolute difference of the next apex, of A and of B from the same map at 1e-13 (the reference).
Writes ``benchmarks/replica_tolerance.json``. Each tolerance is a library of its own (built on
first use and cached; about two minutes each on two cores).

A benchmark, not a test: nothing here asserts a time. ``--runs``: rounds per tolerance (default 25).
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent

from stridemap import ReturnMap, get_model  # noqa: E402
from stridemap.core.params import Scout2Params  # noqa: E402
from stridemap.robot.config import build  # noqa: E402
from stridemap.robot.controlled import ControlledMap  # noqa: E402
from stridemap.robot.limitcycle import limit_cycle  # noqa: E402
from stridemap.robot.presets import DEFAULT  # noqa: E402
from stridemap.util.atomic import write_atomic  # noqa: E402

#: the tolerances compared, and the reference of the replica's accuracy
TOLERANCES = (1e-12, 1e-11, 1e-10, 1e-9, 1e-8)
REFERENCE_TOL = 1e-13
#: the maps' default tolerance (the robot's baseline)
DEFAULT_TOL = 1e-12
#: the target of the replica's map + A, B against the massless controlled robot's
TARGET_RATIO = 5.0
#: stat counters reported
COUNTERS = ("steps", "rejected", "events", "event_search_steps", "rhs_evaluations")


def replica(tol):
    m = get_model("scout2_replica")
    return ReturnMap(m, m.params_type(), actuation=build({}).controller, compiled=True, tol=tol)


def robot(tol):
    return ControlledMap(Scout2Params(b=DEFAULT.damping), compiled=True, tol=tol)


def cpu_ms(f, n):
    """CPU time [ms] of one call of ``f``, from a batch of ``n`` calls."""
    c = time.process_time()
    for _ in range(n):
        f()
    return 1e3 * (time.process_time() - c) / n


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=25, help="rounds per tolerance (default 25)")
    ap.add_argument("--tolerances", type=float, nargs="+", default=list(TOLERANCES))
    ap.add_argument("--out", type=Path, default=HERE / "replica_tolerance.json")
    args = ap.parse_args(argv)
    if args.runs < 1:
        ap.error(f"--runs must be at least 1, got {args.runs}")
    bad = [t for t in args.tolerances if not 1e-15 <= t <= 1e-3]
    if bad:
        ap.error(f"--tolerances must lie in [1e-15, 1e-3] (the maps' range), got {bad}")
    load0 = os.getloadavg()
    R0 = robot(DEFAULT_TOL)
    cfg = build({})
    cyc = limit_cycle(R0, cfg.controller, cfg.start)
    xr, ur = np.asarray(cyc.state, float), np.asarray(cyc.inputs, float)
    ref = replica(REFERENCE_TOL)
    x = np.asarray(ref.model.example[0], float)
    u = np.asarray(ref.actuation.inputs(), float)
    s_ref = ref.evaluate(x, u)
    res = {"runs": args.runs, "load_average_start": [round(v, 2) for v in load0], "reference_tol": REFERENCE_TOL,
           "replica_point": {"state": x.tolist(), "inputs": u.tolist()},
           "robot_point": {"state": xr.tolist(), "inputs": ur.tolist()}, "rows": []}
    maps = {tol: (replica(tol), robot(tol)) for tol in args.tolerances}
    fs, n = {}, {}
    for tol, (P, R) in maps.items():
        fs[tol, "replica_map_AB"] = lambda P=P: P.evaluate(x, u)
        fs[tol, "replica_map"] = lambda P=P: P.evaluate(x, u, jacobian=False)
        fs[tol, "robot_map_AB"] = lambda R=R: R.evaluate(xr, ur)
        n.update({(tol, "replica_map_AB"): 2, (tol, "replica_map"): 2, (tol, "robot_map_AB"): 10})
    fs["robot_default_map_AB"] = lambda: R0.evaluate(xr, ur)
    n["robot_default_map_AB"] = 10
    for f in fs.values():
        f()
    samples = {k: [] for k in fs}
    for _ in range(args.runs):     # every map in turn in each round: the same load for all
        for k, f in fs.items():
            samples[k].append(cpu_ms(f, n[k]))
    med = {k: round(statistics.median(v), 4) for k, v in samples.items()}
    base = med["robot_default_map_AB"]
    res["robot_default_map_AB_cpu_ms"] = base
    for tol, (P, R) in maps.items():
        s = P.evaluate(x, u)
        t = {k: med[tol, k] for k in ("replica_map_AB", "replica_map", "robot_map_AB")}
        err = {"next": float(np.max(np.abs(np.asarray(s.next) - np.asarray(s_ref.next)))),
               "A": float(np.max(np.abs(np.asarray(s.A) - np.asarray(s_ref.A)))),
               "B": float(np.max(np.abs(np.asarray(s.B) - np.asarray(s_ref.B))))}
        st_p, st_r = P.integrator_stats(x, u), R.integrator_stats(xr, ur)
        row = {"tol": tol, "cpu_ms": t, "sequence": list(s.sequence),
               "replica_counters": {k: st_p[k] for k in COUNTERS}, "robot_counters": {k: st_r[k] for k in COUNTERS},
               "replica_error_vs_reference": err,
               "ratio_map_AB_over_robot_default": round(t["replica_map_AB"] / base, 2),
               "ratio_map_AB_over_robot_same_tol": round(t["replica_map_AB"] / t["robot_map_AB"], 2)}
        res["rows"].append(row)
        print(f"tol {tol:g}: replica map+A,B {t['replica_map_AB']:.3f} ms (map {t['replica_map']:.3f}), "
              f"{st_p['steps']} steps, {st_p['event_search_steps']} search, {st_p['rhs_evaluations']} rhs; "
              f"robot {t['robot_map_AB']:.3f} ms at tol ({st_r['steps']} steps), {base:.3f} at {DEFAULT_TOL:g}; "
              f"ratio {row['ratio_map_AB_over_robot_default']:.2f}× (same tol {row['ratio_map_AB_over_robot_same_tol']:.2f}×); "
              f"error next {err['next']:.1e}, A {err['A']:.1e}, B {err['B']:.1e}", flush=True)
    res["target_ratio"] = TARGET_RATIO
    res["load_average_end"] = [round(v, 2) for v in os.getloadavg()]
    write_atomic(args.out, json.dumps(res, indent=1) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
