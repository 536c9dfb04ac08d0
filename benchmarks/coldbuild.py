"""A cold build for the benchmarks: a script run in a fresh process on an empty compile cache."""
from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path


def cold_run(code: str, arg: str) -> dict:
    """Run ``python -c code arg`` with ``STRIDEMAP_CACHE`` an empty temporary directory; returns the
    JSON object of the script's last output line, plus the load average before and after, the number
    of libraries built and their size [kB]."""
    with tempfile.TemporaryDirectory(prefix="stridemap-cold-") as cache:
        env = dict(os.environ, STRIDEMAP_CACHE=cache)
        load0 = os.getloadavg()[0]
        res = subprocess.run([sys.executable, "-c", code, arg], env=env, capture_output=True, text=True, check=True)
        out = json.loads(res.stdout.strip().splitlines()[-1])
        out["load_average"] = [round(load0, 2), round(os.getloadavg()[0], 2)]
        libs = list(Path(cache).glob("*.so"))
        out["libraries"] = len(libs)
        out["library_kb"] = round(sum(p.stat().st_size for p in libs) / 1e3, 1)
        return out
