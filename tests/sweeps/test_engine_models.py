"""Sweeps of any model (an entry-point template, a template file, a generated module), in this process
and on dask clusters (a LocalCluster and a scheduler started separately), the model's content hash in
the store, and stores that open without warnings."""
import json
import os
import pickle
import shutil
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path

import pytest

from stridemap.core.model import get_model
from stridemap.sweeps.engine import compute_chunk, open_store, run_sweep, runs_in_process
from stridemap.sweeps.model import install_shipped, local_model, shipped_model
from stridemap.sweeps.spec import SpecError, load_spec, parse_spec
from stridemap.sweeps.store import StoreError

ROOT = Path(__file__).resolve().parents[2]
BIN = Path(sys.executable).parent
TEMPLATE = ROOT / "examples" / "templates" / "damped_slip.py"

#: a 2 x 2 map sweep of the damped SLIP template, by the path (relative to the spec) of its file
TEMPLATE_SPEC = """\
model = "{model}"
task = "map"
[fixed]
y = 1.1
touchdown_angle_deg = 27
[axes]
xdot = [5.0, 6.0]
c = [0.0, 10.0]
[options]
chunk_cells = 1
"""
#: the entry-point walker (section: the stance leg's vertical orientation)
WALKER_SPEC = """\
model = "biped_walk"
task = "map"
[fixed]
y = 0.97
ydot = 0.0
touchdown_angle_deg = 21
[axes]
xdot = [1.05, 1.116]
[options]
chunk_cells = 1
"""


@pytest.fixture(scope="module")
def template_spec(tmp_path_factory):
    d = tmp_path_factory.mktemp("tpl")
    (d / "templates").mkdir()
    shutil.copy(TEMPLATE, d / "templates" / "my_slip.py")
    spec = d / "sweep.toml"
    spec.write_text(TEMPLATE_SPEC.format(model="templates/my_slip.py"))
    return spec


@pytest.fixture(scope="module")
def walker_spec(tmp_path_factory):
    spec = tmp_path_factory.mktemp("walker") / "walker.toml"
    spec.write_text(WALKER_SPEC)
    return spec


@pytest.fixture(scope="module")
def references(template_spec, walker_spec, tmp_path_factory):
    """Each sweep in this process (the reference of the cluster runs)."""
    d = tmp_path_factory.mktemp("ref")
    out = {}
    for name, spec in (("template", template_spec), ("walker", walker_spec)):
        run_sweep(spec, d / f"{name}.zarr", local=True, progress=False)
        out[name] = open_store(d / f"{name}.zarr").load()
    return out


# -- the model in a spec ------------------------------------------------------------------------------
def test_an_entry_point_template_is_a_model(walker_spec):
    spec = load_spec(walker_spec)
    assert spec.model == "biped_walk"
    assert spec.normalized()["model_sha256"] == get_model("biped_walk").digest


def test_a_template_path_is_relative_to_the_spec(template_spec, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)      # not the spec's directory
    spec = load_spec(template_spec)
    assert spec.model == str((template_spec.parent / "templates" / "my_slip.py").resolve())
    assert get_model(spec.model).name == "damped_slip"


def test_a_missing_template_names_the_spec_directory(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text(TEMPLATE_SPEC.format(model="nowhere/t.py"))
    with pytest.raises(SpecError, match=r"model file 'nowhere/t.py' does not exist \(.*: a path in a spec is "
                                        r"relative to the spec's directory") as info:
        load_spec(p)
    assert info.value.line == 1 and "\n" not in str(info.value)


def test_a_directory_and_an_unknown_name_are_refused_in_one_line(tmp_path):
    (tmp_path / "d").mkdir()
    p = tmp_path / "s.toml"
    p.write_text(TEMPLATE_SPEC.format(model="d/"))
    with pytest.raises(SpecError, match="is a directory"):
        load_spec(p)
    with pytest.raises(SpecError, match=r"unknown model 'slipp'; valid models: slip, scout2, .*biped_walk"):
        parse_spec(TEMPLATE_SPEC.format(model="slipp"))


def test_the_spec_hash_covers_the_content_not_the_path(template_spec, tmp_path):
    moved = tmp_path / "elsewhere.py"
    shutil.copy(TEMPLATE, moved)
    a = load_spec(template_spec)
    b = parse_spec(TEMPLATE_SPEC.format(model=str(moved)))
    assert a.digest() == b.digest()
    changed = tmp_path / "changed.py"
    changed.write_text(TEMPLATE.read_text().replace("Parameter(m, 80.0", "Parameter(m, 81.0", 1))
    c = parse_spec(TEMPLATE_SPEC.format(model=str(changed)))
    assert c.digest() != a.digest()


def test_a_builtin_spec_hash_is_unchanged():
    # the hash of a built-in model's spec does not cover the model's content (existing stores resume)
    spec = parse_spec(TEMPLATE_SPEC.format(model="slip").replace("c = [0.0, 10.0]", "b = [0.0, 10.0]"))
    assert "model_sha256" not in spec.normalized() and spec.normalized()["model"] == "slip"
    assert pickle.loads(pickle.dumps(spec)) == spec and shipped_model("slip") is None


# -- the model on the workers ---------------------------------------------------------------------------
def test_a_pickled_spec_carries_its_generated_module(template_spec, tmp_path, monkeypatch):
    spec = load_spec(template_spec)
    shipped = shipped_model(spec.model)
    assert shipped.name == "damped_slip" and shipped.digest == get_model(spec.model).digest
    same = pickle.loads(pickle.dumps(spec))
    assert same == spec                         # this process resolves the path to the same content
    monkeypatch.setenv("STRIDEMAP_CACHE", str(tmp_path / "cache"))
    path = install_shipped(shipped)
    assert Path(path).parent == tmp_path / "cache" / "sweep-models"
    assert get_model(path).digest == shipped.digest
    assert local_model(str(tmp_path / "gone.py"), shipped) == path     # no such file here: the shipped one


def test_a_worker_without_the_template_file_computes_the_same_chunk(template_spec, references, tmp_path):
    """A fresh process, in which the template's path does not exist, gets the model from the spec."""
    spec = load_spec(template_spec)
    blob = tmp_path / "spec.pickle"
    blob.write_bytes(pickle.dumps(spec))
    script = ("import pickle, sys, numpy as np\n"
              "from stridemap.sweeps.engine import compute_chunk\n"
              "spec = pickle.loads(open(sys.argv[1], 'rb').read())\n"
              "assert spec.model.endswith('.py') and 'sweep-models' in spec.model, spec.model\n"
              "r = compute_chunk(spec, 3)\n"
              "np.save(sys.argv[2], r['arrays']['next_apex'])\n")
    env = dict(os.environ, STRIDEMAP_CACHE=str(tmp_path / "worker-cache"))
    moved = template_spec.parent / "templates" / "my_slip.py"
    hidden = moved.with_suffix(".hidden")
    moved.rename(hidden)
    try:
        res = subprocess.run([sys.executable, "-c", script, str(blob), str(tmp_path / "n.npy")], env=env,
                             capture_output=True, text=True, timeout=300)
    finally:
        hidden.rename(moved)
    assert res.returncode == 0, res.stderr
    import numpy as np
    here = compute_chunk(spec, 3)["arrays"]["next_apex"]
    assert np.load(tmp_path / "n.npy").tobytes() == here.tobytes()


# -- the store's record of the model ----------------------------------------------------------------------
def test_the_store_records_the_model_and_refuses_other_content(template_spec, tmp_path):
    d = tmp_path / "w"
    shutil.copytree(template_spec.parent, d)
    store = tmp_path / "s.zarr"
    spec = load_spec(d / "sweep.toml")
    run_sweep(spec, store, local=True, progress=False)
    attrs = json.loads((store / ".zattrs").read_text())
    assert attrs["model"] == "damped_slip" and attrs["model_sha256"] == get_model(spec.model).digest
    tpl = d / "templates" / "my_slip.py"
    tpl.write_text(tpl.read_text().replace("Parameter(m, 80.0", "Parameter(m, 81.0", 1))
    with pytest.raises(StoreError, match=r"was made from model 'damped_slip' with content hash [0-9a-f]{12}…; "
                                         r"the spec's model 'damped_slip' .* has content hash [0-9a-f]{12}…"):
        run_sweep(load_spec(d / "sweep.toml"), store, local=True, progress=False)


def test_small_sweeps_run_in_this_process(template_spec):
    spec = load_spec(template_spec)
    assert runs_in_process(spec) and runs_in_process(spec, workers=1)
    assert not runs_in_process(spec, workers=2) and not runs_in_process(spec, scheduler="tcp://127.0.0.1:1")


# -- stores open without warnings ---------------------------------------------------------------------------
def _open_strictly(store):
    import xarray as xr
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        return xr.open_zarr(str(store)).load()


def test_stores_open_without_warnings_fresh_resumed_and_repaired(walker_spec, references, tmp_path):
    store = tmp_path / "w.zarr"
    run_sweep(walker_spec, store, local=True, progress=False)
    assert _open_strictly(store).identical(references["walker"])
    (store / ".sweep" / "chunk-000001.json").unlink()            # an interrupted sweep, resumed
    (store / ".sweep" / "complete.json").unlink()
    run_sweep(walker_spec, store, local=True, progress=False)
    assert _open_strictly(store).identical(references["walker"])
    (store / ".zmetadata").unlink()                              # the consolidated metadata lost, repaired
    run_sweep(walker_spec, store, local=True, progress=False)
    assert (store / ".zmetadata").exists()
    assert _open_strictly(store).identical(references["walker"])


# -- dask clusters ---------------------------------------------------------------------------------------
def _kill_group(proc):
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    proc.wait(timeout=30)


@pytest.fixture(scope="module")
def external_cluster(tmp_path_factory):
    """``dask scheduler`` and two ``dask worker`` processes on 127.0.0.1, with their own model cache."""
    d = tmp_path_factory.mktemp("cluster")
    sched_file = d / "scheduler.json"
    env = dict(os.environ, STRIDEMAP_CACHE=str(d / "worker-cache"))
    procs, logs = [], []
    try:
        log = open(d / "scheduler.log", "w")
        logs.append(log)
        procs.append(subprocess.Popen([str(BIN / "dask"), "scheduler", "--host", "127.0.0.1", "--port", "0",
                                       "--no-dashboard", "--scheduler-file", str(sched_file)],
                                      stdout=log, stderr=log, start_new_session=True, env=env))
        deadline = time.monotonic() + 60
        while not sched_file.exists() and time.monotonic() < deadline:
            time.sleep(0.1)
        assert sched_file.exists(), (d / "scheduler.log").read_text()
        for i in range(2):
            log = open(d / f"worker{i}.log", "w")
            logs.append(log)
            procs.append(subprocess.Popen([str(BIN / "dask"), "worker", "--scheduler-file", str(sched_file),
                                           "--host", "127.0.0.1", "--nthreads", "1", "--no-dashboard"],
                                          stdout=log, stderr=log, start_new_session=True, env=env, cwd=d))
        from distributed import Client
        address = json.loads(sched_file.read_text())["address"]
        with Client(address, timeout=60) as c:
            c.wait_for_workers(2, timeout=60)
        yield address
    finally:
        for p in reversed(procs):
            _kill_group(p)
        for log in logs:
            log.close()


@pytest.mark.slow
@pytest.mark.parametrize("name", ["template", "walker"])
def test_a_local_cluster_gives_the_same_store(name, template_spec, walker_spec, references, tmp_path):
    spec = {"template": template_spec, "walker": walker_spec}[name]
    run_sweep(spec, tmp_path / "c.zarr", workers=2, progress=False)
    assert _open_strictly(tmp_path / "c.zarr").identical(references[name])


@pytest.mark.slow
@pytest.mark.parametrize("name", ["template", "walker"])
def test_a_separate_scheduler_gives_the_same_store(name, template_spec, walker_spec, references, external_cluster,
                                                   tmp_path):
    spec = {"template": template_spec, "walker": walker_spec}[name]
    res = subprocess.run([sys.executable, "-m", "stridemap", "sweep", str(spec), "--store", str(tmp_path / "e.zarr"),
                          "--quiet", "--scheduler", external_cluster], capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    assert "0 failed" in res.stdout
    assert _open_strictly(tmp_path / "e.zarr").identical(references[name])


#: a fixed-point sweep of the hopper whose leg has mass over its stance torque and its servo setpoint
MASSIVE_SPEC = """\
model = "massive_hopper"
task = "fixed_touchdown"
[fixed]
y = 1.29
theta = -0.05
phi = 0.38
xdot = 3.2
thetadot = 0.14
phidot = -0.6
[axes]
tau_st = [-12.0, -11.0]
gamma_ref_deg = [18.0, 18.5]
"""


def test_a_fixed_point_sweep_over_a_template_with_massive_legs(tmp_path):
    """Every cell: the generic solver's fixed point at the cell's setpoint and stance torque, bit for bit
    (docs/massive.md's hopping cycle at tau_st = -12 N m, gamma_ref = 18 deg among them)."""
    import numpy as np
    from stridemap import ReturnMap
    from stridemap.solvers.fixedpoint import fixed_touchdown
    spec = parse_spec(MASSIVE_SPEC)
    store = tmp_path / "hop.zarr"
    summary = run_sweep(spec, store, local=True, progress=False)
    assert summary.failures == 0 and summary.cells == 4
    ds = open_store(store)
    assert ds.attrs["model"] == "massive_hopper" and ds.attrs["model_sha256"] == get_model("massive_hopper").digest
    assert (ds.status.values == "solved").all() and (ds.verdict.values == "unstable").all()
    m = get_model("massive_hopper")
    x0 = [1.29, -0.05, 0.38, 3.2, 0.14, -0.6]
    fp = fixed_touchdown(ReturnMap(m, m.params_type(tau_st=-12.0)), [np.radians(18.0)], x0)
    assert ds.apex.values[0, 0].tobytes() == fp.state.tobytes()
    assert abs(fp.state[0] - 1.288026726) < 1e-9 and abs(fp.stability.spectral_radius - 7.168929) < 1e-6
    assert ds.impact_loss.values[0, 0] == fp.stride.impact_loss and ds.hip_work.values[0, 0] == fp.stride.hip_work
    # the touchdown angle is the stride's result, not the setpoint
    assert ds.touchdown.values[0, 0].ravel()[0] == fp.touchdown[0] != np.radians(18.0)


@pytest.mark.parametrize("option, match", [('pin = "energy"', "no family member to pin"),
                                           ('guess = "scan"', "has none")])
def test_a_massive_sweep_refuses_a_pin_and_a_scan(option, match):
    with pytest.raises(SpecError, match=match):
        parse_spec(MASSIVE_SPEC + f"[options]\n{option}\n")
