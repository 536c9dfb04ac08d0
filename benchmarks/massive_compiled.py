#!/usr/bin/env python
"""The massive-leg hopper's map + A, B on the compiled path against the massless monopod's:
``python benchmarks/massive_compiled.py``.

In one process, at the hopper's example point (the leg at rest at γ_ref = 22°, apex 1.3 m, 4.5 m/s)
and at the monopod's from the same torso apex (touchdown angle 22°): the median wall and CPU time of
one stride with A and B on the compiled DOP853 driver, their ratio (the target: within 5×), the
driver's counters (steps, events, right-hand-side and tangent evaluations) of each, and the same
ratio without the Jacobians. Writes ``benchmarks/massive_compiled.json``. A benchmark, not a test:
nothing here asserts a time. ``--quick``: few runs.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent

from stridemap import ReturnMap  # noqa: E402
from stridemap.util.atomic import write_atomic  # noqa: E402

#: the target of the hopper's compiled map + A, B against the massless monopod's
TARGET_RATIO = 5.0


def timed(f, n):
    f()   # warm
    wall, cpu = [], []
    for _ in range(n):
        t0, c0 = time.perf_counter(), time.process_time()
        f()
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return statistics.median(wall), statistics.median(cpu)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--out", type=Path, default=HERE / "massive_compiled.json")
    args = ap.parse_args(argv)
    n = 20 if args.quick else 300
    g = math.radians(22.0)
    hopper = ReturnMap("massive_hopper", compiled=True)
    mono = ReturnMap("monopod")
    assert mono.compiled, "the monopod's compiled map needs a C compiler"
    x, u = hopper.model.example
    xm, um = np.array([x[0], x[1], x[3], x[4]]), np.array([g])
    res = {"n": n, "load_average": os.getloadavg()[0], "hopper_state": x.tolist(), "monopod_state": xm.tolist()}
    for jac in (True, False):
        tag = "jac" if jac else "map"
        h_w, h_c = timed(lambda: hopper.evaluate(x, u, jacobian=jac), n)
        m_w, m_c = timed(lambda: mono.evaluate(xm, um, jacobian=jac), n)
        res[tag] = {"hopper_ms": 1e3 * h_w, "hopper_cpu_ms": 1e3 * h_c, "monopod_ms": 1e3 * m_w,
                    "monopod_cpu_ms": 1e3 * m_c, "ratio_cpu": h_c / m_c, "ratio_wall": h_w / m_w}
    res["hopper_counters"] = hopper.stats(x, u)   # (integrator_stats without its "method")
    res["monopod_counters"] = mono.integrator_stats(xm, um)
    res["target_ratio"] = TARGET_RATIO
    res["within_target"] = res["jac"]["ratio_cpu"] <= TARGET_RATIO
    write_atomic(args.out, json.dumps(res, indent=1) + "\n")
    for tag in ("jac", "map"):
        r = res[tag]
        print(f"{tag}: hopper {r['hopper_ms']:.3f} ms, monopod {r['monopod_ms']:.3f} ms, "
              f"ratio {r['ratio_cpu']:.2f} (CPU) {r['ratio_wall']:.2f} (wall)")
    print("hopper:", res["hopper_counters"])
    print("monopod:", res["monopod_counters"])
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
