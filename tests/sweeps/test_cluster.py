"""Sweeps on real dask clusters: LocalCluster against direct calls, a scheduler started
separately (``dask scheduler`` + ``dask worker`` on 127.0.0.1), and SIGKILL of the client and
of a worker followed by a restart. Every process a test starts is stopped in a ``finally``."""
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from stridemap import ReturnMap
from stridemap.solvers.fixedpoint import symmetric
from stridemap.sweeps.engine import chunk_regions, open_store, run_sweep
from stridemap.sweeps.spec import load_spec
from stridemap.sweeps.store import verify_store

pytestmark = pytest.mark.slow

BIN = Path(sys.executable).parent
#: 200 symmetric fixed points in 100 chunks of 2: a few seconds on 2 workers.
SPEC = """\
model = "scout2"
task = "symmetric"
[fixed]
y = 0.35
[axes]
xdot = { start = 2.5, stop = 4.0, num = 10 }
thetadot_deg = { start = 30, stop = 300, num = 20 }
[options]
chunk_cells = 2
"""


def _kill_group(proc):
    """SIGKILL the process group of a test-started process (it and the workers it spawned)."""
    try:   # even if the leader has exited, its children may still be running
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    proc.wait(timeout=30)


def _sweep_cmd(spec, store, *extra):
    return [sys.executable, "-m", "stridemap", "sweep", str(spec), "--store", str(store), "--quiet", *extra]


def _markers(store):
    return sorted((Path(store) / ".sweep").glob("chunk-*.json"))


@pytest.fixture(scope="module")
def spec_file(tmp_path_factory):
    p = tmp_path_factory.mktemp("spec") / "sweep.toml"
    p.write_text(SPEC)
    return p


@pytest.fixture(scope="module")
def reference(spec_file, tmp_path_factory):
    """An uninterrupted run on a LocalCluster of 2 workers (started and closed by run_sweep)."""
    out = tmp_path_factory.mktemp("ref") / "ref.zarr"
    summary = run_sweep(spec_file, out, workers=2, progress=False)
    assert summary.computed_chunks == len(chunk_regions(load_spec(spec_file)))
    return open_store(out).load()


@pytest.fixture(scope="module")
def external_cluster(tmp_path_factory):
    """``dask scheduler --port 0`` and two ``dask worker`` processes on 127.0.0.1."""
    d = tmp_path_factory.mktemp("cluster")
    sched_file = d / "scheduler.json"
    procs = []
    logs = []
    try:
        log = open(d / "scheduler.log", "w")
        logs.append(log)
        procs.append(subprocess.Popen([str(BIN / "dask"), "scheduler", "--host", "127.0.0.1", "--port", "0",
                                       "--no-dashboard", "--scheduler-file", str(sched_file)],
                                      stdout=log, stderr=log, start_new_session=True))
        deadline = time.monotonic() + 60
        while not sched_file.exists() and time.monotonic() < deadline:
            time.sleep(0.1)
        assert sched_file.exists(), (d / "scheduler.log").read_text()
        for i in range(2):
            log = open(d / f"worker{i}.log", "w")
            logs.append(log)
            procs.append(subprocess.Popen([str(BIN / "dask"), "worker", "--scheduler-file", str(sched_file),
                                           "--host", "127.0.0.1", "--nthreads", "1", "--no-dashboard"],
                                          stdout=log, stderr=log, start_new_session=True))
        from distributed import Client
        address = json.loads(sched_file.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        with Client(address, timeout=60) as c:
            c.wait_for_workers(2, timeout=60)
        yield address
    finally:
        for p in reversed(procs):
            _kill_group(p)
        for log in logs:
            log.close()


def test_localcluster_cells_equal_direct_symmetric_solves(reference):
    P = ReturnMap("scout2")
    ds = reference
    assert (ds.error_code.values == 0).all()
    for i in (0, 5):
        for k in (0, 7, 19):
            c = ds.isel(xdot=i, thetadot=k)
            fp = symmetric(P, 0.35, float(c.xdot), float(c.thetadot))
            np.testing.assert_array_equal(c.apex.values, fp.state)
            np.testing.assert_array_equal(c.touchdown.values, fp.touchdown)
            np.testing.assert_array_equal(c.liftoff.values, fp.liftoff)
            assert float(c.energy) == fp.energy and float(c.residual) == fp.residual
            assert float(c.spectral_radius) == fp.stability.spectral_radius
            assert str(c.verdict.values) == ("stable" if fp.stability.stable else "unstable")
            np.testing.assert_array_equal(c.eig_real.values + 1j * c.eig_imag.values, fp.stability.eigenvalues)
            assert int(c.iterations) == fp.iterations and str(c.sequence.values) == fp.stride.label
    # both kinds of cells are in the grid (so the comparison covers both verdicts)
    assert set(np.unique(ds.verdict.values)) == {"stable", "unstable"}


def test_separate_scheduler_gives_the_same_store(reference, external_cluster, spec_file, tmp_path):
    out = tmp_path / "ext.zarr"
    res = subprocess.run(_sweep_cmd(spec_file, out, "--scheduler", external_cluster), capture_output=True,
                         text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    assert "100 chunks computed" in res.stdout
    assert open_store(out).load().identical(reference)


def test_client_sigkill_then_restart_equals_uninterrupted(reference, spec_file, tmp_path):
    out = tmp_path / "killed.zarr"
    n = len(chunk_regions(load_spec(spec_file)))
    proc = subprocess.Popen(_sweep_cmd(spec_file, out, "--workers", "2"), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while len(_markers(out)) < 3 and time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.005)
        os.killpg(proc.pid, signal.SIGKILL)     # the client and its LocalCluster, at once
    finally:
        _kill_group(proc)
    done = len(_markers(out))
    assert 3 <= done < n, f"{done} of {n} chunks were done at the kill: the kill came too late"
    assert not (out / ".sweep" / "complete.json").exists()
    before = {p: p.read_bytes() for p in _markers(out)}
    killed = verify_store(out)
    assert len(killed.intact) == done and len(killed.pending) == n - done
    res = subprocess.run(_sweep_cmd(spec_file, out, "--workers", "2"), capture_output=True, text=True,
                         timeout=300)
    assert res.returncode == 0, res.stderr
    assert f"{n - done} chunks computed, {done} already done" in res.stdout
    assert all(p.read_bytes() == b for p, b in before.items())     # finished chunks were not redone
    assert open_store(out).load().identical(reference)
    assert verify_store(out).ok and not killed.damage     # the kill left unfinished chunks, never damage


def test_worker_sigkill_then_restart_equals_uninterrupted(reference, external_cluster, spec_file, tmp_path):
    from distributed import Client
    out = tmp_path / "worker-killed.zarr"
    with Client(external_cluster, timeout=60) as c:
        pids = c.run(os.getpid)      # worker address -> pid of the worker process
    assert len(pids) == 2
    proc = subprocess.Popen(_sweep_cmd(spec_file, out, "--scheduler", external_cluster), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while len(_markers(out)) < 3 and time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.005)
        assert len(_markers(out)) < len(chunk_regions(load_spec(spec_file)))
        victim = sorted(pids.values())[0]
        os.kill(victim, signal.SIGKILL)
        proc.wait(timeout=300)     # dask reschedules the lost tasks (or the client gives up)
    finally:
        _kill_group(proc)
    res = subprocess.run(_sweep_cmd(spec_file, out, "--scheduler", external_cluster), capture_output=True,
                         text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    assert open_store(out).load().identical(reference)
    with Client(external_cluster, timeout=60) as c:      # the nanny replaced the killed worker
        c.wait_for_workers(2, timeout=60)
        assert victim not in c.run(os.getpid).values()
