"""Smoke test of the benchmark script: it runs in its tiny mode and writes complete JSON.

Times are never asserted (performance is measured in benchmarks/, not tested); only that every
section is present and that the accuracy columns are sane.
"""
import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def test_benchmark_script_quick(tmp_path):
    out = tmp_path / "results.json"
    proc = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "run.py"), "--quick", "--interpreted-only",
                           "--out", str(out)], capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "Fig. 3.10 Newton solve" in proc.stdout
    res = json.loads(out.read_text())
    for key in ("machine", "settings", "points", "timings", "accuracy", "newton", "family", "overhead",
                "integrator_counts", "threads", "targets"):
        assert key in res, key
    assert res["machine"]["logical_cpus"] >= 1
    assert "cpu_model" in res["machine"]
    rows = {(r["point"], r["row"], r["impl"]) for r in res["timings"]}
    assert ("scout2_fig3_10", "map+A,B", "peer FD") in rows
    assert ("scout2_fig3_10", "map+A,B", "stridemap interpreted") in rows
    for r in res["timings"]:
        assert r["runs"] >= 2 and r["median_ms"] > 0
        if not r["impl"].startswith("peer"):
            assert r["ratio_peer_over"] > 0
    acc = res["accuracy"]["scout2_fig3_10"]["stridemap interpreted"]
    assert acc["P_err"] < 1e-9 and acc["A_rel_err"] < 1e-6 and acc["B_rel_err"] < 1e-6
    nw = res["newton"]
    assert nw["peer"]["converged"] and nw["stridemap"]["stridemap interpreted"]["converged"]
    assert nw["stridemap"]["stridemap interpreted"]["residual"] <= 1e-12
    assert res["family"]["family"]["points"] == 3
    th = res["threads"]
    assert {(r["variant"], r["threads"]) for r in th["rows"]} == {
        (v, n) for v in ("per-thread buffers", "one buffer set + lock") for n in (1, 2, 4)}
    assert all(r["ms_per_stride"] > 0 for r in th["rows"])


def test_sweep_benchmark_script_quick(tmp_path):
    """benchmarks/sweep_bench.py (part of `make bench`) runs in its tiny mode and writes every section."""
    out = tmp_path / "sweep.json"
    proc = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "sweep_bench.py"), "--quick", "--out", str(out)],
                          capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr[-3000:]
    res = json.loads(out.read_text())
    for key in ("load_before", "load_after", "workers_1", "workers_2", "atlas_workers_1", "atlas_workers_2",
                "parallel_efficiency", "atlas_parallel_efficiency", "atlas_10k_2_workers", "window_symmetric_cells"):
        assert key in res, key
    for key in ("workers_1", "workers_2", "atlas_workers_1", "atlas_workers_2"):
        r = res[key]
        assert r["cells"] > 0 and r["cells_per_s"] > 0 and r["others_cores"] >= 0 and r["failures"] == 0
    assert res["atlas_10k_2_workers"]["cells"] == res["atlas_workers_2"]["cells"]   # the same atlas spec


def test_robot_integrators_benchmark_quick(tmp_path):
    """benchmarks/robot_integrators.py runs in its tiny mode: every stride, both integrators, agreeing."""
    out = tmp_path / "robot_integrators.json"
    proc = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "robot_integrators.py"), "--quick", "--out",
                           str(out)], capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr[-3000:]
    rows = json.loads(out.read_text())["rows"]
    assert [r["stride"] for r in rows] == ["double_stance_saturated", "default_limit_cycle"]
    for r in rows:
        assert r["same_sequence"] and max(r["next"], r["A"], r["B"]) < 1e-7
        assert min(r["erk_ms"], r["cvodes_ms"], r["erk_jac_ms"], r["cvodes_jac_ms"]) > 0


def test_sweep_speed_script_quick(tmp_path):
    """benchmarks/sweep_speed.py (part of `make bench`) runs in its tiny mode and writes every section."""
    out = tmp_path / "speed.json"
    proc = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "sweep_speed.py"), "--quick", "--out", str(out)],
                          capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr[-3000:]
    res = json.loads(out.read_text())
    for key in ("loop", "loop_process", "task_loop", "command_workers_1", "command_default", "command_one_cell",
                "chunk", "big_workers_1", "big_workers_2", "command_over_loop", "big_speedup_2_over_1"):
        assert key in res, key


@pytest.mark.slow
def test_replica_steps_script_shows_accuracy_limited_steps(tmp_path):
    """benchmarks/replica_steps.py: scipy's DOP853 re-integrates every smooth segment of the
    controller-driven replica's stride onto the sampled state, and the steps of the segment that
    needs the most are set by accuracy (they grow with the tolerance, far inside the stability
    limit), the claim benchmarks/README.md makes."""
    out = tmp_path / "steps.json"
    proc = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "replica_steps.py"), "--out", str(out)],
                          capture_output=True, text=True, timeout=600, cwd=ROOT / "benchmarks")
    assert proc.returncode == 0, proc.stderr[-3000:]
    res = json.loads(out.read_text())
    assert 6.3 < res["dop853_stability_interval"] < 6.5       # (Hairer & Wanner: about 6.4)
    segs = res["segments"]
    assert len(segs) >= 10 and all(s["end_mismatch"] < 1e-10 for s in segs)
    worst = next(s for s in segs if [s["t0"], s["t1"]] == res["most_steps_segment"])
    n = worst["steps"]
    assert n["1e-12"] > n["1e-10"] > n["1e-08"]
    assert worst["mean_step_ms"] < worst["stability_step_ms"] / 5
    totals = res["total_steps"]
    assert totals["1e-12"] > totals["1e-10"] > totals["1e-08"]
    # no one state (an energy integral, a timer, a coordinate) sets the steps: releasing it cuts few
    assert min(res["steps_with_one_state_released"].values()) >= 0.8 * n["1e-12"]
