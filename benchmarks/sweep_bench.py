#!/usr/bin/env python
"""Sweep throughput and scheduling overhead (issue 13, part 6): ``python benchmarks/sweep_bench.py``.

Measures, on this machine:

* the work per cell (symmetric fixed point, map evaluation) inside ``compute_chunk``;
* the dask round trip of one empty task on a 2-worker LocalCluster, and the client's
  write of one chunk (region of every variable + marker);
* the overhead fraction at the default chunk size: (round trip) / (work per chunk), and
  the client's write per chunk against the work a worker does meanwhile;
* cells per second of a symmetric sweep with 1 and 2 workers (cluster start-up excluded,
  reported separately) and the parallel efficiency rate_2 / (2 rate_1).

Writes ``benchmarks/sweep_results.json``. A benchmark, not a test: nothing here asserts a time.
"""
from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from stridemap import sweep
from stridemap.sweepspec import parse_spec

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


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cells", type=int, default=2000, help="cells of the throughput sweep")
    ap.add_argument("--out", default=str(HERE / "sweep_results.json"))
    args = ap.parse_args(argv)
    res = {"cpus_usable": len(os.sched_getaffinity(0)), "load_before": os.getloadavg()}

    # work per cell, in this process
    sym = parse_spec(SYM.format(nx=4, nt=64))
    sweep.compute_chunk(sym, 0)                          # build the ReturnMaps
    r = sweep.compute_chunk(sym, 0)
    res["symmetric_seconds_per_cell"] = r["seconds"] / r["cells"]
    mp = parse_spec(MAP.format(n=2048))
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
        arrays = {k: g[k] for k in sweep._schema(sym)}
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
    spec = parse_spec(SYM.format(nx=20, nt=nt) + "[options]\nchunk_cells = 100\n")
    res["throughput_cells"] = spec.ncells
    for n in (1, 2):
        cl, c, start = _cluster(n)
        try:
            c.run(_warm, spec)          # each worker builds its ReturnMaps before the clock starts
            with tempfile.TemporaryDirectory() as d:
                t = time.perf_counter()
                s = sweep.run_sweep(spec, Path(d) / "t.zarr", scheduler=cl.scheduler_address, progress=False)
                wall = time.perf_counter() - t
        finally:
            c.close()
            cl.close()
        res[f"workers_{n}"] = {"wall_s": wall, "cells_per_s": spec.ncells / wall, "failures": s.failures,
                               "cluster_start_s": start}
    res["speedup_2_over_1"] = res["workers_2"]["cells_per_s"] / res["workers_1"]["cells_per_s"]
    res["parallel_efficiency"] = res["speedup_2_over_1"] / 2
    res["load_after"] = os.getloadavg()
    Path(args.out).write_text(json.dumps(res, indent=1))
    for k, v in res.items():
        print(f"{k}: {v}")


if __name__ == "__main__":
    main()
