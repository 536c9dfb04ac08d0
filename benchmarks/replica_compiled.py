#!/usr/bin/env python
"""The Scout II replica's map on the compiled DOP853 driver against the massless robot's:
``python benchmarks/replica_compiled.py``.

In one process, the median wall and CPU time of one stride with A and B and without, on the
compiled driver (every map timed in turn in each round, so that all see the same load), of

* ``replica``: the Working Model replica (``ReturnMap("scout2_replica")``, legs with mass) under
  its template's own laws, at its example (the legs at their setpoints (22°, 17°));
* ``replica_controlled``: the replica driven by the bounding controller and its drive
  (``robot.config``'s default controller, ``ReturnMap(model, params, actuation=controller)``)
  from the same apex;
* ``robot``: the massless controlled robot (:class:`~stridemap.robot.controlled.ControlledMap`)
  at its default cycle (the limit cycle of :data:`stridemap.robot.presets.DEFAULT`, solved here);
* ``scout2``: the massless passive template (``ReturnMap("scout2")``) at its example;

their ratios to the massless robot (CPU; the target of the replica's map + A, B: within 5×), the
driver's counters of each (steps, rejected steps, events, event-search steps, right-hand-side
and stage-Jacobian evaluations), and the cold build of each library: the map built in a fresh
process on an empty compile cache (wall time, and the CPU time of the Python side and of the
compilers). Writes ``benchmarks/replica_compiled.json``.

On a machine shared with other work the CPU times and the ratios are the comparable numbers;
the load average is recorded. A benchmark, not a test: nothing here asserts a time.
``--quick``: few runs, no cold builds; ``--cold NAME ...``: the cold builds of those maps only.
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

from coldbuild import cold_run  # noqa: E402

#: the target of the replica's compiled map + A, B against the massless controlled robot's
TARGET_RATIO = 5.0
#: the target of the controller-driven replica's cold build [s]
TARGET_BUILD_S = 40.0
#: the maps of the benchmark, in order
NAMES = ("replica", "replica_controlled", "robot", "scout2")

#: the map ``name``, built in this process (the cold build runs this in a fresh one)
_MAKE = r"""
import numpy as np
from stridemap import ReturnMap, get_model
from stridemap.core.params import Scout2Params
from stridemap.robot.config import build
from stridemap.robot.controlled import ControlledMap
from stridemap.robot.presets import DEFAULT

def make(name):
    if name == "replica":
        return ReturnMap("scout2_replica", compiled=True)
    if name == "replica_controlled":
        m = get_model("scout2_replica")
        return ReturnMap(m, m.params_type(), actuation=build({}).controller, compiled=True)
    if name == "robot":
        return ControlledMap(Scout2Params(b=DEFAULT.damping), compiled=True)
    return ReturnMap("scout2", compiled=True)
"""

_COLD = _MAKE + r"""
import json, resource, sys, time
t0, c0 = time.perf_counter(), time.process_time()
P = make(sys.argv[1])
t1, c1 = time.perf_counter(), time.process_time()
ch = resource.getrusage(resource.RUSAGE_CHILDREN)
print(json.dumps({"build_s": t1 - t0, "python_cpu_s": c1 - c0, "compiler_cpu_s": ch.ru_utime + ch.ru_stime,
                  "compiled": bool(P.compiled)}))
"""

exec(_MAKE)   # defines make(name)


def medians(fs: dict, runs, batches: dict) -> dict:
    """name → (median wall ms, median CPU ms) per call of ``fs[name]``: ``runs`` rounds, each timing
    one batch of ``batches[name]`` calls of every function in turn (after one warm call each), so
    that every map is timed under the same load and a change of the load moves all alike."""
    for f in fs.values():
        f()
    wall, cpu = {k: [] for k in fs}, {k: [] for k in fs}
    for _ in range(runs):
        for k, f in fs.items():
            t, c = time.perf_counter(), time.process_time()
            for _ in range(batches[k]):
                f()
            cpu[k].append(time.process_time() - c)
            wall[k].append(time.perf_counter() - t)
    return {k: (1e3 * statistics.median(wall[k]) / batches[k], 1e3 * statistics.median(cpu[k]) / batches[k])
            for k in fs}


def cold_build(name: str) -> dict:
    """``make(name)`` in a fresh process on an empty compile cache."""
    return cold_run(_COLD, name)


def points() -> dict:
    """name → (map, x, u) of the benchmark (the robot's default cycle solved on its compiled map)."""
    pts = {}
    for name in ("replica", "replica_controlled"):
        P = make(name)
        x, u = P.model.example
        pts[name] = (P, np.asarray(x, float),
                     np.asarray(u if P.actuation is None else P.actuation.inputs(), float))
    R = make("robot")
    cfg = build({})
    cyc = limit_cycle(R, cfg.controller, cfg.start)
    pts["robot"] = (R, np.asarray(cyc.state, float), np.asarray(cyc.inputs, float))
    S = make("scout2")
    pts["scout2"] = (S, *(np.asarray(v, float) for v in S.model.example))
    return pts


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=None, help="batches per row (default 15, quick 3)")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--cold", nargs="*", choices=NAMES, default=None,
                    help="the cold builds to measure (default all; none with --quick)")
    ap.add_argument("--out", type=Path, default=HERE / "replica_compiled.json")
    args = ap.parse_args(argv)
    runs = args.runs or (3 if args.quick else 15)
    load0 = os.getloadavg()
    pts = points()
    res = {"runs": runs, "quick": args.quick, "load_average_start": [round(v, 2) for v in load0], "points": {},
           "times": {}, "counters": {}}
    fs, batches = {}, {}
    for name, (P, x, u) in pts.items():
        s = P.evaluate(x, u)
        res["points"][name] = {"state": x.tolist(), "inputs": u.tolist(), "sequence": list(s.sequence),
                               "stride_time_s": s.stride_time}
        batches[name] = batches[name + "/map"] = 2 if name.startswith("replica") else 20
        fs[name] = lambda P=P, x=x, u=u: P.evaluate(x, u)
        fs[name + "/map"] = lambda P=P, x=x, u=u: P.evaluate(x, u, jacobian=False)
        res["counters"][name] = {k: v for k, v in P.integrator_stats(x, u).items() if k != "method"}
    med = medians(fs, runs, batches)
    for name in pts:
        (jw, jc), (mw, mc) = med[name], med[name + "/map"]
        res["times"][name] = {"map_AB_ms": round(jw, 4), "map_AB_cpu_ms": round(jc, 4),
                              "map_ms": round(mw, 4), "map_cpu_ms": round(mc, 4)}
    t = res["times"]
    res["ratios_cpu_over_robot"] = {
        name: {"map_AB": round(t[name]["map_AB_cpu_ms"] / t["robot"]["map_AB_cpu_ms"], 2),
               "map": round(t[name]["map_cpu_ms"] / t["robot"]["map_cpu_ms"], 2)} for name in NAMES}
    res["targets"] = {"replica_map_AB_over_robot": TARGET_RATIO, "replica_controlled_cold_build_s": TARGET_BUILD_S}
    for name in NAMES:
        tn, r, c = t[name], res["ratios_cpu_over_robot"][name], res["counters"][name]
        print(f"{name:20s} map+A,B {tn['map_AB_ms']:8.3f} ms ({tn['map_AB_cpu_ms']:8.3f} CPU, {r['map_AB']:5.2f}× robot)"
              f"   map {tn['map_ms']:8.3f} ms ({tn['map_cpu_ms']:8.3f} CPU, {r['map']:5.2f}×)")
        print(f"{'':20s} " + ", ".join(f"{k} {v}" for k, v in c.items()))
    cold = [] if (args.quick and args.cold is None) else (NAMES if args.cold is None else args.cold)
    if cold:
        res["cold_build"] = {}
        for name in cold:
            cb = res["cold_build"][name] = cold_build(name)
            print(f"cold build {name:20s} {cb['build_s']:6.1f} s wall (Python {cb['python_cpu_s']:.1f} s CPU, "
                  f"compilers {cb['compiler_cpu_s']:.1f} s CPU, load {cb['load_average']}), {cb['library_kb']} KB")
    write_atomic(args.out, json.dumps(res, indent=1) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
