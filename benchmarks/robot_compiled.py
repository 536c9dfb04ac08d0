#!/usr/bin/env python
"""The controlled robot's map on the compiled DOP853 driver: ``python benchmarks/robot_compiled.py``.

At the default cycle (the limit cycle of :data:`stridemap.robot.presets.DEFAULT`, solved here on the
compiled map), in one process: the median time of one stride, without and with A, B, compiled and
on the interpreted ``erk`` path (their ratio), the passive Scout II template's compiled map + A, B
at its example point (the scale of the machine at the time), and the differences between the
compiled and interpreted strides (next apex, A, B relative to max(1, |entry|); event times [s]).
Then the cold build of the robot's library: ``ControlledMap(compiled=True)`` in a fresh process
with an empty compile cache (wall and CPU time, its children's compilers included), then a map of
another drive in that process (the drive's constants are runtime parameters: the same library, no
build), and the size of the generated C per sub-function. Writes ``benchmarks/robot_compiled.json``.

Times are wall-clock medians and CPU-time medians (``time.process_time``): on a machine shared
with other work the CPU times and the ratios are the comparable numbers, and the load average
is recorded. A benchmark, not a test: nothing here asserts a time.
``--quick``: few runs, no cold build (a smoke run).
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

from stridemap import ReturnMap  # noqa: E402
from stridemap.core.params import Scout2Params  # noqa: E402
from stridemap.robot.config import build  # noqa: E402
from stridemap.robot.controlled import ControlledMap  # noqa: E402
from stridemap.robot.limitcycle import limit_cycle  # noqa: E402
from stridemap.robot.presets import DEFAULT  # noqa: E402
from stridemap.util.atomic import write_atomic  # noqa: E402

from coldbuild import cold_run  # noqa: E402

#: Targets of the compiled robot map (docs/performance.md)
TARGET_MS, TARGET_RATIO, TARGET_BUILD_S = 1.0, 100.0, 30.0

_COLD = r"""
import json, os, resource, sys, time
t0, c0 = time.perf_counter(), time.process_time()
from stridemap.core.params import Scout2Params
from stridemap.robot.controlled import ControlledMap
from stridemap.robot.drive import DriveParams
t1 = time.perf_counter()
R = ControlledMap(Scout2Params(b=float(sys.argv[1])), compiled=True)
t2, c2 = time.perf_counter(), time.process_time()
ch = resource.getrusage(resource.RUSAGE_CHILDREN)
R2 = ControlledMap(Scout2Params(b=float(sys.argv[1])), drive=DriveParams(V_nom=22.0, R_in=0.2), compiled=True)
t3 = time.perf_counter()
ch2 = resource.getrusage(resource.RUSAGE_CHILDREN)
print(json.dumps({"import_s": t1 - t0, "build_s": t2 - t1, "python_cpu_s": c2 - c0,
                  "compiler_cpu_s": ch.ru_utime + ch.ru_stime, "compiled": R.compiled,
                  "other_drive_s": t3 - t2, "other_drive_compiler_cpu_s": round(ch2.ru_utime + ch2.ru_stime
                  - ch.ru_utime - ch.ru_stime, 3), "other_drive_compiled": R2.compiled}))
"""


def medians(f, runs, warmup=1):
    """(median wall ms, median CPU ms) of ``runs`` calls of f after ``warmup`` calls."""
    for _ in range(warmup):
        f()
    wall, cpu = [], []
    for _ in range(runs):
        t, c = time.perf_counter(), time.process_time()
        f()
        cpu.append(time.process_time() - c)
        wall.append(time.perf_counter() - t)
    return 1e3 * statistics.median(wall), 1e3 * statistics.median(cpu)


def batch_medians(f, runs, batch):
    """As :func:`medians` per call, for calls timed ``batch`` at a time (short calls)."""
    w, c = medians(lambda: [f() for _ in range(batch)], runs)
    return w / batch, c / batch


def rel(a, b):
    return float(np.abs(np.asarray(a) - np.asarray(b)).max() / max(1.0, np.abs(b).max()))


def code_sizes(R) -> dict:
    """Size [KB] of the generated C of each sub-function of the robot's driver (not compiled)."""
    import casadi as ca
    from stridemap.core import integrator as dop853
    from stridemap.core.hybrid import HybridSystem
    from stridemap.core.functions import actuated_outputs
    hs = HybridSystem(R.model, actuation=R.actuation)
    dirs = list(hs.input_position)
    init = dop853._init_function("bench", hs, dirs)
    subs, _ = dop853._sub_functions("bench", hs, actuated_outputs(hs), init, dirs, prune=True)
    out = {}
    for k, f in subs.items():
        cg = ca.CodeGenerator("bench.c", {"with_header": False})
        cg.add(f)
        out[k] = round(len(cg.dump()) / 1e3, 1)
    return out


def cold_build(b: float) -> dict:
    """``ControlledMap(compiled=True)`` in a fresh process on an empty compile cache."""
    return cold_run(_COLD, repr(b))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=None, help="runs per row (default 21, quick 3)")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--out", type=Path, default=HERE / "robot_compiled.json")
    args = ap.parse_args(argv)
    runs = args.runs or (3 if args.quick else 21)
    load0 = os.getloadavg()
    params = Scout2Params(b=DEFAULT.damping)
    Rc = ControlledMap(params, compiled=True)
    Ri = ControlledMap(params, compiled=False)
    cfg = build({})
    cyc = limit_cycle(Rc, cfg.controller, cfg.start)
    x, c = cyc.state, cyc.inputs
    a, b = Rc.evaluate(x, c), Ri.evaluate(x, c)
    agree = {"sequence": list(a.sequence), "same_sequence": a.sequence == b.sequence, "next": rel(a.next, b.next),
             "A": rel(a.A, b.A), "B": rel(a.B, b.B),
             "event_times_s": max(abs(a.event_times[k] - b.event_times[k]) for k in a.event_times),
             "battery_energy": abs(a.battery_energy - b.battery_energy) / abs(b.battery_energy),
             "power_balance": abs(a.energy_end - a.energy_start - (a.hip_work - a.damper_loss)) / a.energy_start}
    P = ReturnMap("scout2", compiled=True)
    xp, up = P.model.example
    t = {}
    t["compiled_map"] = batch_medians(lambda: Rc.evaluate(x, c, jacobian=False), runs, 20)
    t["compiled_map_AB"] = batch_medians(lambda: Rc.evaluate(x, c), runs, 20)
    t["template_compiled_map_AB"] = batch_medians(lambda: P.evaluate(xp, up), runs, 20)
    # another drive on the same library (its constants are runtime parameters)
    Ro = ControlledMap(params, drive=Rc.drive.replace(V_nom=22.0, R_in=0.2), compiled=True)
    t["compiled_map_AB_other_drive"] = batch_medians(lambda: Ro.evaluate(x, c), runs, 20)
    t["interpreted_map"] = medians(lambda: Ri.evaluate(x, c, jacobian=False), max(3, runs // 3))
    t["interpreted_map_AB"] = medians(lambda: Ri.evaluate(x, c), max(3, runs // 4))
    times = {k: {"wall_ms": round(w, 4), "cpu_ms": round(cp, 4)} for k, (w, cp) in t.items()}
    ratios = {
        "map": t["interpreted_map"][1] / t["compiled_map"][1],
        "map_AB": t["interpreted_map_AB"][1] / t["compiled_map_AB"][1],
        "map_AB_over_template": t["compiled_map_AB"][1] / t["template_compiled_map_AB"][1],
    }
    result = {"runs": runs, "quick": args.quick, "load_average_start": [round(v, 2) for v in load0],
              "default_cycle": {"state": list(map(float, x)), "inputs": list(map(float, np.asarray(c, float))),
                                "speed_m_s": a.speed},
              "times": times, "ratios_cpu": {k: round(v, 2) for k, v in ratios.items()}, "agreement": agree,
              "targets": {"map_AB_ms": TARGET_MS, "ratio": TARGET_RATIO, "cold_build_s": TARGET_BUILD_S}}
    print(f"default cycle {a.label}: compiled vs interpreted next {agree['next']:.1e} A {agree['A']:.1e} "
          f"B {agree['B']:.1e} t {agree['event_times_s']:.1e} s, power balance {agree['power_balance']:.1e}")
    for k, v in times.items():
        print(f"  {k:26s} {v['wall_ms']:9.3f} ms wall {v['cpu_ms']:9.3f} ms CPU")
    print("  ratios (CPU): " + ", ".join(f"{k} {v:.1f}" for k, v in ratios.items()))
    if not args.quick:
        result["code_kb"] = code_sizes(Rc)
        result["cold_build"] = cold_build(DEFAULT.damping)
        cb = result["cold_build"]
        print(f"  cold build {cb['build_s']:.1f} s wall (Python {cb['python_cpu_s']:.1f} s CPU, compilers "
              f"{cb['compiler_cpu_s']:.1f} s CPU, load {cb['load_average']}), library {cb['library_kb']} KB; "
              f"another drive {cb['other_drive_s']:.2f} s ({cb['libraries']} library in the cache)")
        print("  generated C [KB]: " + ", ".join(f"{k} {v}" for k, v in result["code_kb"].items()))
    write_atomic(args.out, json.dumps(result, indent=1) + "\n")


if __name__ == "__main__":
    main()
