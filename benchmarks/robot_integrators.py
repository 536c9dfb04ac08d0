#!/usr/bin/env python
"""The controlled robot's map on its two integrators: ``python benchmarks/robot_integrators.py``.

For the strides of ``tests/robot/test_robot_integrators.py`` and the default limit cycle, the median
wall time of one stride (without and with A, B) on CasADi's ``erk`` and on ``cvodes``, their
ratio, and the largest differences between the two (next apex, A, B relative to max(1, |entry|);
event times in s). Writes ``benchmarks/robot_integrators.json``. A benchmark, not a test:
nothing here asserts a time; on a shared machine compare the ratios, not the milliseconds.
``--quick``: one run per row, no warm-up, two strides only (a smoke run).
"""
from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "tests" / "robot"))

from stridemap.util.atomic import write_atomic  # noqa: E402
from stridemap.robot.limitcycle import limit_cycle  # noqa: E402
from stridemap.robot.controlled import ControlledMap  # noqa: E402
from stridemap.robot.config import build  # noqa: E402
from test_robot_integrators import ROBOT, STRIDES, controller  # noqa: E402


def median_ms(f, runs, warmup=True):
    if warmup:
        f()
    out = []
    for _ in range(runs):
        t = time.perf_counter()
        f()
        out.append(time.perf_counter() - t)
    return 1e3 * statistics.median(out)


def rel(a, b):
    return float(np.abs(np.asarray(a) - np.asarray(b)).max() / max(1.0, np.abs(b).max()))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=None, help="runs per row (default 7, quick 1)")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--out", type=Path, default=HERE / "robot_integrators.json")
    args = ap.parse_args(argv)
    runs = args.runs or (1 if args.quick else 7)
    erk, cv = ControlledMap(ROBOT, compiled=False), ControlledMap(ROBOT, integrator="cvodes")
    cfg = build({})
    cyc = limit_cycle(erk, cfg.controller, cfg.start)
    points = {name: (x0, controller(T, td, sw)) for name, (x0, T, td, sw) in STRIDES.items()}
    points["default_limit_cycle"] = (cyc.state, cyc.inputs)
    if args.quick:
        points = {k: points[k] for k in ("double_stance_saturated", "default_limit_cycle")}
    rows = []
    for name, (x, c) in points.items():
        a, b = erk.evaluate(x, c), cv.evaluate(x, c)
        row = {"stride": name, "sequence": list(a.sequence), "same_sequence": a.sequence == b.sequence,
               "next": rel(b.next, a.next), "A": rel(b.A, a.A), "B": rel(b.B, a.B),
               "event_times_s": max(abs(a.event_times[k] - b.event_times[k]) for k in a.event_times)}
        for tag, R in (("erk", erk), ("cvodes", cv)):
            row[f"{tag}_ms"] = median_ms(lambda: R.evaluate(x, c, jacobian=False), runs, not args.quick)
            row[f"{tag}_jac_ms"] = median_ms(lambda: R.evaluate(x, c), runs, not args.quick)
        row["ratio"] = row["cvodes_ms"] / row["erk_ms"]
        row["ratio_jac"] = row["cvodes_jac_ms"] / row["erk_jac_ms"]
        rows.append(row)
        print(f"{name:24s} next {row['next']:.1e} A {row['A']:.1e} B {row['B']:.1e} t {row['event_times_s']:.1e} s | "
              f"erk {row['erk_ms']:.0f}/{row['erk_jac_ms']:.0f} ms  cvodes {row['cvodes_ms']:.0f}/"
              f"{row['cvodes_jac_ms']:.0f} ms  ratio {row['ratio']:.1f}/{row['ratio_jac']:.1f} (map/with A, B)")
    write_atomic(args.out, json.dumps({"runs": runs, "quick": args.quick, "rows": rows}, indent=1) + "\n")


if __name__ == "__main__":
    main()
