#!/usr/bin/env python
"""Sweeps at the speed of the map: ``python benchmarks/sweep_speed.py``.

Measures, side by side on this machine, a SLIP ``map`` sweep of the apex grid 40 heights × 40 speeds ×
20 touchdown angles (32,000 cells) against the same strides in a plain loop:

* ``loop``: ``ReturnMap.evaluate(x, u, jacobian=True)`` (the map with A and B) over the grid, in this
  process, the map built beforehand (the loop alone, and its process with imports: ``loop_process``);
* ``task_loop``: the ``map`` task's own work per cell (the stride, the eigenvalues of A and of A on
  the energy level, the record) in a loop, without the engine: what the engine adds is the rest;
* ``command_workers_1``: the whole ``stridemap sweep SPEC --store OUT --workers 1`` (a new process:
  start-up, spec, store, every chunk written and checksummed, the summary), which runs in this process;
  ``command_default``: the same without ``--workers`` (the default: usable cores; small sweeps in process);
* the overhead per sweep (the whole command of a one-cell sweep) and per chunk (the write of one
  chunk: its region of every variable, the ledger and the marker; the dask round trip of an empty task);
* 10⁵ cells (50 × 50 × 40) with ``--workers 1`` and ``--workers 2`` (a LocalCluster, start-up included):
  the speed-up.

Every timed run records its CPU time and the CPU time the other processes on the machine took meanwhile
(``others_cores``, from /proc/stat; see ``sweep_bench.Contention``): on a shared machine the wall times
move with the load, the CPU times much less. Writes ``benchmarks/sweep_speed.json``. A benchmark, not a
test: nothing here asserts a time. ``--quick``: tiny sizes (a smoke run, numbers meaningless).
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from sweep_bench import Contention  # noqa: E402

GRID = """model = "slip"
task = "map"
[axes]
y = {{ start = 1.0, stop = 1.2, num = {ny} }}
xdot = {{ start = 3.0, stop = 7.0, num = {nx} }}
touchdown_angle_deg = {{ start = 20, stop = 32, num = {na} }}
"""
LOOP = """import sys, time, numpy as np
from stridemap.core.returnmap import ReturnMap
from stridemap.errors import StrideError
ny, nx, na = map(int, sys.argv[1:4])
P = ReturnMap("slip")
P.evaluate([1.0, 5.0], [0.4], jacobian=True)
t = time.perf_counter()
for y in np.linspace(1.0, 1.2, ny):
    for v in np.linspace(3.0, 7.0, nx):
        for a in np.radians(np.linspace(20, 32, na)):
            try:
                P.evaluate([y, v], [a], jacobian=True)
            except StrideError:
                pass
print(time.perf_counter() - t)
"""


def _run(cmd, **kw):
    with Contention() as c:
        res = subprocess.run(cmd, capture_output=True, text=True, **kw)
    if res.returncode != 0:
        raise RuntimeError(f"{cmd}: {res.stderr}")
    return {"wall_s": c.wall, "cpu_s": c.own, "others_cores": c.others_cores}, res.stdout


def _command(spec_text, d, name, *extra):
    spec = Path(d) / f"{name}.toml"
    spec.write_text(spec_text)
    r, out = _run([sys.executable, "-m", "stridemap", "sweep", str(spec), "--store", str(Path(d) / f"{name}.zarr"),
                   "--quiet", *extra])
    r["summary"] = out.strip().splitlines()[0]
    return r


def _task_loop(ny, nx, na):
    """The map task's work per cell, in a loop (no engine)."""
    from stridemap.core.returnmap import ReturnMap
    from stridemap.sweeps.spec import parse_spec
    from stridemap.sweeps.tasks import get_task
    from stridemap.sweeps.tasks.base import Cell
    from stridemap.errors import StrideError
    spec = parse_spec(GRID.format(ny=ny, nx=nx, na=na))
    P, task = ReturnMap("slip"), get_task("map")
    task.compute(Cell(spec, (0, 0, 0), {"y": 1.0, "xdot": 5.0, "touchdown_angle": 0.4}, P))
    with Contention() as c:
        for y in np.linspace(1.0, 1.2, ny):
            for v in np.linspace(3.0, 7.0, nx):
                for a in np.radians(np.linspace(20, 32, na)):
                    try:
                        task.compute(Cell(spec, (0, 0, 0), {"y": y, "xdot": v, "touchdown_angle": a}, P))
                    except StrideError:
                        pass
    return {"wall_s": c.wall, "cpu_s": c.own, "others_cores": c.others_cores}


def _chunk_write(ny, nx, na):
    """Seconds to write one default chunk (1600 cells) of the grid's store, and its compute time."""
    import zarr
    from concurrent.futures import ThreadPoolExecutor
    from stridemap.sweeps import engine
    from stridemap.sweeps.spec import parse_spec
    spec = parse_spec(GRID.format(ny=ny, nx=nx, na=na))
    with tempfile.TemporaryDirectory() as d:
        out = Path(d) / "w.zarr"
        engine.run_sweep(spec, out, local=True, progress=False)        # a store, and the map built
        g = zarr.open_group(str(out), mode="r+", zarr_format=2, use_consolidated=False)
        arrays = {k: g[k] for k in engine.store_schema(spec)}
        t = time.perf_counter()
        r = engine.compute_chunk(spec, 0)
        compute = time.perf_counter() - t
        with ThreadPoolExecutor(8) as pool:
            t = time.perf_counter()
            for _ in range(10):
                engine._write_chunk(out, spec, r, arrays, pool)
            write = (time.perf_counter() - t) / 10
    return {"cells": r["cells"], "compute_s": compute, "write_s": write}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default=str(HERE / "sweep_speed.json"))
    ap.add_argument("--quick", action="store_true", help="tiny sizes: a smoke run of the script")
    args = ap.parse_args(argv)
    g = (8, 8, 4) if args.quick else (40, 40, 20)
    big = (10, 10, 10) if args.quick else (50, 50, 40)
    res = {"cpus_usable": len(os.sched_getaffinity(0)), "load_before": os.getloadavg(),
           "grid": {"y": g[0], "xdot": g[1], "touchdown_angle": g[2], "cells": int(np.prod(g))}}
    with tempfile.TemporaryDirectory() as d:
        loop = Path(d) / "loop.py"
        loop.write_text(LOOP)
        r, out = _run([sys.executable, str(loop), *map(str, g)])
        res["loop_process"] = r
        res["loop"] = {"wall_s": float(out.strip())}
        res["task_loop"] = _task_loop(*g)
        res["command_workers_1"] = _command(GRID.format(ny=g[0], nx=g[1], na=g[2]), d, "w1", "--workers", "1")
        res["command_default"] = _command(GRID.format(ny=g[0], nx=g[1], na=g[2]), d, "auto")
        res["command_one_cell"] = _command(GRID.format(ny=1, nx=1, na=1), d, "one", "--workers", "1")
        res["chunk"] = _chunk_write(*g)
        res["big_cells"] = int(np.prod(big))
        text = GRID.format(ny=big[0], nx=big[1], na=big[2])
        res["big_workers_1"] = _command(text, d, "b1", "--workers", "1")
        res["big_workers_2"] = _command(text, d, "b2", "--workers", "2")
    w1 = res["command_workers_1"]["wall_s"]
    res["command_over_loop"] = w1 / res["loop"]["wall_s"]
    res["command_over_loop_process"] = w1 / res["loop_process"]["wall_s"]
    res["command_over_task_loop"] = w1 / res["task_loop"]["wall_s"]
    res["task_loop_over_loop"] = res["task_loop"]["wall_s"] / res["loop"]["wall_s"]
    res["cpu_command_over_loop_process"] = res["command_workers_1"]["cpu_s"] / res["loop_process"]["cpu_s"]
    res["per_sweep_overhead_s"] = res["command_one_cell"]["wall_s"]
    res["per_chunk_write_fraction"] = res["chunk"]["write_s"] / res["chunk"]["compute_s"]
    res["big_speedup_2_over_1"] = res["big_workers_1"]["wall_s"] / res["big_workers_2"]["wall_s"]
    res["load_after"] = os.getloadavg()
    Path(args.out).write_text(json.dumps(res, indent=1))
    for k, v in res.items():
        print(f"{k}: {v}")


if __name__ == "__main__":
    main()
