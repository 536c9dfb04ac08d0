#!/usr/bin/env python
"""Sweep throughput and scheduling overhead ``python benchmarks/sweep_bench.py``.

Measures, on this machine:

* the work per cell (symmetric fixed point, map evaluation) inside ``compute_chunk``;
* the dask round trip of one empty task on a 2-worker LocalCluster, and the client's
  write of one chunk (region of every variable + marker);
* the overhead fraction at the default chunk size: (round trip) / (work per chunk), and
  the client's write per chunk against the work a worker does meanwhile;
* cells per second of a symmetric sweep with 1 and 2 workers (cluster start-up excluded,
  reported separately) and the parallel efficiency rate_2 / (2 rate_1);
* the same for an atlas of families (one continuation family along θ̇ per task; a cell of the
  atlas is a fixed point of a family, with its eigenvalues), and the wall time of a 10⁴-cell
  atlas (100 speeds × 100 points along θ̇ ∈ [0, 600] °/s, y = 0.35 m) on 2 workers, cluster
  start-up included — what ``stridemap sweep`` costs a user;
* the cost per independent symmetric cell over the same window (each cell solved from the
  pronking guess), which is why the atlas is made of families;
* the contention: the load average before and after, and for every timed run the CPU time the
  other processes on the machine took meanwhile (/proc/stat minus this process tree), in cores,
  and this process tree's own CPU time: cells per CPU second do not depend on the other jobs, so
  ``cpu_efficiency_2_workers`` (cells per CPU second with 2 workers / with 1) is the parallel
  overhead without contention, and half the atlas's CPU time its wall time on an idle machine.

Writes ``benchmarks/sweep_results.json``. A benchmark, not a test: nothing here asserts a time.
``--quick``: tiny sizes (a smoke run of the script, numbers meaningless).
"""
from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from stridemap.sweeps import engine as sweep
from stridemap.sweeps.spec import parse_spec

HERE = Path(__file__).resolve().parent

SYM = """model = "scout2"
task = "symmetric"
[fixed]
y = 0.35
[axes]
xdot = {{ start = 2.0, stop = 5.0, num = {nx} }}
thetadot_deg = {{ start = 10, stop = 300, num = {nt} }}
"""
MAP = """model = "scout2"
task = "map"
[fixed]
y = 0.35
theta = 0.0
thetadot = 1.0
back_touchdown_angle_deg = 27
front_touchdown_angle_deg = 22
[axes]
xdot = {{ start = 2.5, stop = 3.5, num = {n} }}
"""


FAM = """model = "scout2"
task = "family"
[fixed]
y = 0.35
[axes]
xdot = {{ start = 1.0, stop = 5.0, num = {nx} }}
[options]
thetadot_max_deg = 600
step = {step}
step_max = {step}
max_points = {npts}
"""
WINDOW = """model = "scout2"
task = "symmetric"
[fixed]
y = 0.35
[axes]
xdot = {{ start = 1.0, stop = 5.0, num = {n} }}
thetadot_deg = {{ start = 0, stop = 600, num = {n} }}
[options]
chunk_cells = {cells}
"""


class Contention:
    """CPU time the rest of the machine used while a block ran: /proc/stat busy time minus the
    CPU time of this process and its children (dask workers), in cores (0: idle machine)."""

    def __enter__(self):
        import psutil
        self._me = psutil.Process()
        self.t0, self.busy0, self.own0 = time.perf_counter(), self._busy(), self._own()
        return self

    @staticmethod
    def _busy():
        with open("/proc/stat") as fh:
            v = [int(x) for x in fh.readline().split()[1:]]
        idle = v[3] + v[4]
        return (sum(v[:8]) - idle) / os.sysconf("SC_CLK_TCK")

    def _own(self):
        """CPU time [s] of this process, its live descendants and its reaped children."""
        import resource

        import psutil
        t = 0.0
        for p in [self._me, *self._me.children(recursive=True)]:
            try:
                c = p.cpu_times()
                t += c.user + c.system
            except psutil.Error:
                pass
        r = resource.getrusage(resource.RUSAGE_CHILDREN)
        return t + r.ru_utime + r.ru_stime

    def __exit__(self, *exc):
        self.wall = time.perf_counter() - self.t0
        self.own = self._own() - self.own0
        self.others_cores = max(0.0, (self._busy() - self.busy0 - self.own)) / self.wall
        return False


def _noop(x):
    return x


def _warm(spec):
    sweep.compute_chunk(spec, 0)


def _cluster(n):
    from distributed import Client, LocalCluster
    t = time.perf_counter()
    cl = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None, host="127.0.0.1")
    c = Client(cl)
    return cl, c, time.perf_counter() - t


def _cells(store):
    return sweep.open_store(store).error_code.size


def _points(store):
    """Fixed points computed in a family store (the atlas's cells)."""
    ds = sweep.open_store(store)
    return int(np.maximum(ds.n_points.values, 0).sum())


def _throughput(spec, n, cells=_cells):
    """Wall time and cells/s of ``spec`` on an n-worker cluster started beforehand (start-up apart)."""
    cl, c, start = _cluster(n)
    try:
        c.run(_warm, spec)          # each worker builds its ReturnMaps before the clock starts
        with tempfile.TemporaryDirectory() as d, Contention() as ct:
            s = sweep.run_sweep(spec, Path(d) / "t.zarr", scheduler=cl.scheduler_address, progress=False)
            ncell = cells(Path(d) / "t.zarr")
    finally:
        c.close()
        cl.close()
    return {"wall_s": ct.wall, "cells": ncell, "cells_per_s": ncell / ct.wall, "failures": s.failures,
            "cluster_start_s": start, "others_cores": ct.others_cores, "own_cpu_s": ct.own,
            "cells_per_cpu_s": ncell / ct.own if ct.own > 0 else float("nan")}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cells", type=int, default=2000, help="cells of the throughput sweep")
    ap.add_argument("--out", default=str(HERE / "sweep_results.json"))
    ap.add_argument("--quick", action="store_true", help="tiny sizes: a smoke run of the script")
    args = ap.parse_args(argv)
    res = {"cpus_usable": len(os.sched_getaffinity(0)), "load_before": os.getloadavg()}

    # work per cell, in this process
    if args.quick:
        args.cells = 40
    sym = parse_spec(SYM.format(nx=4, nt=8 if args.quick else 64))
    sweep.compute_chunk(sym, 0)                          # build the ReturnMaps
    r = sweep.compute_chunk(sym, 0)
    res["symmetric_seconds_per_cell"] = r["seconds"] / r["cells"]
    mp = parse_spec(MAP.format(n=64 if args.quick else 2048))
    sweep.compute_chunk(mp, 0)
    r = sweep.compute_chunk(mp, 0)
    res["map_seconds_per_cell"] = r["seconds"] / r["cells"]
    res["default_chunk_cells"] = dict(sweep.DEFAULT_CHUNK_CELLS)

    # dask round trip of an empty task, and the client's write of one chunk
    cl, c, start = _cluster(2)
    try:
        c.gather(c.map(_noop, range(50), pure=False))
        t = time.perf_counter()
        for i in range(200):
            c.submit(_noop, i, pure=False).result()
        res["dask_round_trip_s"] = (time.perf_counter() - t) / 200
    finally:
        c.close()
        cl.close()
    res["cluster_start_2_workers_s"] = start
    with tempfile.TemporaryDirectory() as d:
        out = Path(d) / "w.zarr"
        sweep._create_store(sym, out)
        import zarr
        from concurrent.futures import ThreadPoolExecutor
        g = zarr.open_group(str(out), mode="r+", zarr_format=2)
        arrays = {k: g[k] for k in sweep.store_schema(sym)}
        r = sweep.compute_chunk(sym, 0)
        with ThreadPoolExecutor(8) as pool:
            t = time.perf_counter()
            for _ in range(20):
                sweep._write_chunk(out, sym, r, arrays, pool)
            res["client_write_per_chunk_s"] = (time.perf_counter() - t) / 20
    work = {k: res[f"{k}_seconds_per_cell"] * sweep.DEFAULT_CHUNK_CELLS[k] for k in ("symmetric", "map")}
    res["overhead_fraction_default_chunk"] = {k: res["dask_round_trip_s"] / w for k, w in work.items()}
    res["client_write_over_chunk_work"] = {k: res["client_write_per_chunk_s"] / w for k, w in work.items()}

    # throughput with 1 and 2 workers (the same sweep; start-up of the cluster excluded)
    nt = max(1, args.cells // 20)
    # (the engine's default chunks: 256 cells, ≈ 0.7 s of work each; 100-cell
    # chunks, as measured before, are ≈ 0.27 s now, and a chunk's scheduling and write ≈ 35 ms)
    spec = parse_spec(SYM.format(nx=20, nt=nt))
    res["throughput_cells"] = spec.ncells
    nx, npts = (4, 10) if args.quick else (100, 100)
    fam = parse_spec(FAM.format(nx=nx, npts=npts, step=0.3 if args.quick else 0.105))
    res["atlas_spec"] = {"families": fam.ncells, "max_points": npts, "step": fam.option("step")}
    for n in (1, 2):
        res[f"workers_{n}"] = _throughput(spec, n)
        res[f"atlas_workers_{n}"] = _throughput(fam, n, cells=_points)
    res["speedup_2_over_1"] = res["workers_2"]["cells_per_s"] / res["workers_1"]["cells_per_s"]
    res["parallel_efficiency"] = res["speedup_2_over_1"] / 2
    res["atlas_speedup_2_over_1"] = res["atlas_workers_2"]["cells_per_s"] / res["atlas_workers_1"]["cells_per_s"]
    res["atlas_parallel_efficiency"] = res["atlas_speedup_2_over_1"] / 2

    # the user's view: `stridemap sweep` of the 10^4-cell atlas on 2 workers, cluster start-up included
    with tempfile.TemporaryDirectory() as d, Contention() as c:
        s = sweep.run_sweep(fam, Path(d) / "a.zarr", workers=2, progress=False)
        cells = _points(Path(d) / "a.zarr")
    res["atlas_10k_2_workers"] = {"wall_s": c.wall, "cells": cells, "families": fam.ncells, "failures": s.failures,
                                  "others_cores": c.others_cores, "own_cpu_s": c.own}
    # contention-free projections from CPU time: the work per cell does not depend on the load, the
    # wall time does. 2-worker CPU per cell against 1-worker CPU per cell = the parallel overhead.
    for key in ("", "atlas_"):
        r1, r2 = res[f"{key}workers_1"], res[f"{key}workers_2"]
        res[f"{key}cpu_efficiency_2_workers"] = r2["cells_per_cpu_s"] / r1["cells_per_cpu_s"]
    res["atlas_10k_idle_projection_s"] = res["atlas_10k_2_workers"]["own_cpu_s"] / 2

    # independent symmetric cells over the same window: cost per cell, in this process
    ncell = 4 if args.quick else 12
    win = parse_spec(WINDOW.format(n=ncell, cells=ncell * ncell))
    sweep.compute_chunk(win, 0)
    with Contention() as c:
        r = sweep.compute_chunk(win, 0)
    res["window_symmetric_cells"] = {"cells": r["cells"], "failures": r["failures"],
                                     "seconds_per_cell": r["seconds"] / r["cells"],
                                     "evaluations_per_cell": float(np.mean(np.maximum(
                                         r["arrays"]["evaluations"], 0))), "others_cores": c.others_cores}
    res["load_after"] = os.getloadavg()
    Path(args.out).write_text(json.dumps(res, indent=1))
    for k, v in res.items():
        print(f"{k}: {v}")


if __name__ == "__main__":
    main()
