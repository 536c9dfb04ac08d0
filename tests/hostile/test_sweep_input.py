"""Hostile input to ``stridemap sweep``: bounds known before the work starts, refused parameter
conflicts, Ctrl-C, a closed stderr, unreadable files of a store, warning-free stores.

Every refused case is a row of :data:`CASES` (spec text, extra arguments, exit status, a regex of
the one-line message) run in-process through ``stridemap.cli.app.main``; a refused sweep makes no
store. The cases that need a real process (a signal, a closed file descriptor) run by subprocess
and are marked slow.

The property-based tests draw random specs (axes with huge, negative and degenerate ranges,
random ``[params]``, options and ``[limits]``); each is accepted within its bounds or refused with
one line (a SpecError), never another exception, and a refused one allocates next to nothing. They
run a few dozen examples, derandomized; a longer search::

    STRIDEMAP_HYPOTHESIS_EXAMPLES=5000 pytest tests/hostile/test_sweep_input.py -k hypothesis
"""
import math
import os
import re
import signal
import subprocess
import sys
import time
import tracemalloc
import warnings
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from stridemap.cli.app import main
from stridemap.sweeps.engine import open_store, run_sweep
from stridemap.sweeps.limits import Limits, estimate
from stridemap.sweeps.spec import TASKS, SpecError, param_names, parse_spec, task_inputs
from stridemap.sweeps.tasks import get_task

EXAMPLES = int(os.environ.get("STRIDEMAP_HYPOTHESIS_EXAMPLES", "40"))

SYM = 'model = "scout2"\ntask = "symmetric"\n'
FAM = 'model = "scout2"\ntask = "family"\n[fixed]\ny = 0.35\n[axes]\nxdot = [3.0]\n'
MAP = ('model = "scout2"\ntask = "map"\n[fixed]\ny = 0.35\ntheta = 0.0\nthetadot = 1.0\n'
       'back_touchdown_angle_deg = 25\nfront_touchdown_angle_deg = 20\n')
#: A small valid spec (3 cells, one chunk).
SMALL = MAP + "[axes]\nxdot = [2.5, 3.0, 3.5]\n"

#: (id, spec text, extra arguments, exit status, regex of the message)
CASES = [
    ("axis-of-a-billion", SYM + "[fixed]\ny = 0.35\nthetadot = 1.0\n[axes]\nxdot = {start = 1, stop = 2, num = 1000000000}\n",
     [], 2, r"line 7: axis xdot has 1000000000 values: more than the 1000000 cells .* \[limits\] max_cells"),
    ("two-axes-of-1e5", SYM + "[fixed]\ny = 0.35\n[axes]\nxdot = {start = 1, stop = 2, num = 100000}\n"
     "thetadot = {start = 1, stop = 2, num = 100000}\n",
     [], 2, r"with axis thetadot \(100000 values\) the grid has 10000000000 cells: .*\[limits\] max_cells"),
    ("list-axes-beyond-a-raised-limit", SYM + "[limits]\nmax_cells = 4\n[fixed]\ny = 0.35\n[axes]\n"
     "xdot = [1, 2, 3]\nthetadot = [1, 2]\n", [], 2, r"the grid has 6 cells: more than the 4"),
    ("store-beyond-max-store-bytes", MAP.replace("thetadot = 1.0\n", "") + "[limits]\nmax_cells = 5000000\n[axes]\n"
     "xdot = {start = 1, stop = 3, num = 2000}\nthetadot = {start = 0, stop = 1, num = 2000}\n",
     [], 2, r"the store would take 5\.61 GiB \(4000000 cells x \d+ B, uncompressed\): more than the 4 GiB of "
            r"\[limits\] max_store_bytes"),
    ("chunk-beyond-max-worker-bytes", MAP.replace("thetadot = 1.0\n", "") + "[axes]\n"
     "xdot = {start = 1, stop = 3, num = 1000}\nthetadot = {start = 0, stop = 1, num = 1000}\n"
     "[options]\nchunk_cells = 1000000\n",
     [], 2, r"a chunk of 1000000 cells takes .* GiB on a worker: .*\[limits\] max_worker_bytes; lower \[options\] "
            r"chunk_cells"),
    ("workers-100000", SMALL, ["--workers", "100000"], 2,
     r"--workers 100000 is more than the \d+ local worker processes allowed \(2 x the \d+ CPUs.*"
     r"\[limits\] max_workers.*--scheduler"),
    ("workers-beyond-the-specs-bound", SMALL + "[limits]\nmax_workers = 2\n", ["--workers", "3"], 2,
     r"--workers 3 is more than the 2 local worker processes allowed \(\[limits\] max_workers\)"),
    ("workers-0", SMALL, ["--workers", "0"], 2, r"--workers must be >= 1, got 0"),
    ("workers-not-a-number", SMALL, ["--workers", "1e5"], 2, r"--workers: invalid int value: '1e5'"),
    ("workers-and-scheduler", SMALL, ["--workers", "2", "--scheduler", "tcp://127.0.0.1:1"], 2,
     r"--workers .* --scheduler .*give one of them"),
    ("family-max-points", FAM + "[options]\nmax_points = 100000000\n", [], 2,
     r"line 8: max_points = 100000000 is more than the 10000 points a family may have; .*\[limits\] max_points"),
    ("family-tiny-step", FAM + "[options]\nstep = 1e-12\nmax_points = 100000000\n", [], 2,
     r"max_points = 100000000 is more than"),
    ("family-step-1e-12", FAM + "[options]\nstep = 1e-12\n", [], 2,
     r"line 8: step = 1e-12 is below the smallest step 0\.0001; .*\[limits\] min_step"),
    ("family-step-above-step-max", FAM + "[options]\nstep = 0.5\nstep_max = 0.1\n", [], 2,
     r"need 0 < step <= step_max, got step = 0\.5, step_max = 0\.1"),
    ("params-k_b-and-axis-k", SYM + "[params]\nk_b = 5000\n[fixed]\ny = 0.35\nthetadot = 1.0\n[axes]\n"
     "k = [6000, 7000]\nxdot = [3.0]\n", [], 2,
     r"line 9: \[params\] k_b and axis k both set k_b \(k sets k_b = k_f = k.*\): keep one of them"),
    ("params-j-and-axis-I", SYM + "[params]\nj = 1.0\n[fixed]\ny = 0.35\nthetadot = 1.0\n[axes]\n"
     "I = [1.0, 1.2]\nxdot = [3.0]\n", [], 2, r"\[params\] j and axis I both set I \(j sets I = j m L\^2"),
    ("params-k-and-params-k_f", SYM + "[params]\nk = 6000\nk_f = 5000\n[fixed]\ny = 0.35\nthetadot = 1.0\n"
     "[axes]\nxdot = [3.0]\n", [], 2, r"line 5: \[params\] k and \[params\] k_f both set k_f"),
    ("axis-k-and-axis-k_b", SYM + "[fixed]\ny = 0.35\nthetadot = 1.0\n[axes]\nk_b = [6000, 7000]\n"
     "k = [5000, 8000]\nxdot = [3.0]\n", [], 2, r"axis k_b and axis k both set k_b"),
    ("limits-unknown", SMALL + "[limits]\nmax_memory = 5\n", [], 2,
     r"unknown limit 'max_memory' in \[limits\]; valid: max_cells, max_store_bytes"),
    ("limits-negative", SMALL + "[limits]\nmax_cells = -1\n", [], 2,
     r"\[limits\] max_cells must be a positive integer, got -1"),
    ("limits-text", SMALL + "[limits]\nmax_cells = \"many\"\n", [], 2,
     r"\[limits\] max_cells must be a positive integer, got 'many'"),
    ("limits-not-a-table", SMALL.replace('task = "map"\n', 'task = "map"\nlimits = 5\n'), [], 2,
     r"limits must be a table"),
    ("range-overflows", SYM + "[fixed]\ny = 0.35\nthetadot = 1.0\n[axes]\nxdot = {start = -1e308, stop = 1e308, num = 3}\n",
     [], 2, r"axis xdot: stop - start overflows"),
]


def _run(argv):
    """``main(argv)`` with stdout and stderr captured: (status, stdout, stderr)."""
    import contextlib
    import io
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    return code, out.getvalue(), err.getvalue()


@pytest.mark.parametrize("text, extra, status, message", [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_refused_in_one_line_before_any_store(tmp_path, text, extra, status, message):
    spec = tmp_path / "spec.toml"
    spec.write_text(text)
    store = tmp_path / "out.zarr"
    t0 = time.perf_counter()
    code, out, err = _run(["sweep", str(spec), "--store", str(store), "--quiet", *extra])
    assert code == status, err
    assert "Traceback" not in err and out == ""
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    assert re.search(message, lines[0]), lines[0]
    assert not store.exists()                   # nothing made
    assert time.perf_counter() - t0 < 10        # nothing computed


def _finished_store(tmp_path):
    spec = tmp_path / "spec.toml"
    spec.write_text(SMALL)
    store = tmp_path / "s.zarr"
    run_sweep(parse_spec(SMALL), store, local=True, progress=False)
    return spec, store


@pytest.mark.parametrize("name", ["chunk-000000.json", "complete.json"])
def test_a_corrupt_file_of_the_store_is_named_and_resumed(tmp_path, name):
    """An unreadable marker or completion record: ``--verify`` names the file (exit 1), and the same
    sweep recomputes what it no longer vouches for (no JSON error, no traceback)."""
    spec, store = _finished_store(tmp_path)
    (store / ".sweep" / name).write_text("")
    code, out, err = _run(["sweep", "--verify", str(store)])
    assert code == 1 and "Traceback" not in err
    if name != "complete.json":
        assert re.search(rf"{re.escape(str(store))}: chunk 0: \.sweep/{name}: .*", out), out
    else:
        assert "not marked complete" in out, out
    summary = run_sweep(parse_spec(SMALL), store, local=True, progress=False)
    assert (summary.computed_chunks, summary.cells, summary.failures) == (name != "complete.json", 3, 0)
    code, out, err = _run(["sweep", "--verify", str(store)])
    assert code == 0 and out.strip() == f"{store}: 1 chunks, all intact"


def test_raising_a_limit_accepts_and_keeps_the_hash():
    text = SYM + "[fixed]\ny = 0.35\n[axes]\nxdot = [1, 2, 3]\nthetadot = [1, 2]\n"
    with pytest.raises(SpecError, match="more than the 4"):
        parse_spec(text + "[limits]\nmax_cells = 4\n")
    raised = parse_spec(text + "[limits]\nmax_cells = 6\nmax_store_bytes = 1e9\n")
    assert raised.limits == Limits(max_cells=6, max_store_bytes=10 ** 9)
    assert raised.digest() == parse_spec(text).digest()     # the limits are not the spec's hash
    fam = parse_spec(FAM + "[options]\nstep = 1e-6\nmax_points = 20000\n[limits]\nmin_step = 1e-6\nmax_points = 20000\n")
    assert fam.option("max_points") == 20000


def test_resources_are_the_store_schema_and_the_chunk():
    spec = parse_spec(SYM + "[fixed]\ny = 0.35\n[axes]\nxdot = {start = 2, stop = 3, num = 10}\nthetadot = [1, 2]\n"
                      "[options]\nchunk_cells = 4\n")
    r = estimate(spec)
    task = get_task("symmetric")
    sizes = task.dim_sizes(spec)
    per_cell = sum(v.dtype.itemsize * math.prod(sizes[d] for d in v.dims) for v in task.store_variables(spec).values())
    assert (r.cells, r.chunk_cells, r.chunks, r.bytes_per_cell) == (20, 4, 5, per_cell)
    assert (r.store_bytes, r.worker_bytes) == (20 * per_cell, 2 * 4 * per_cell)


def test_a_closed_stderr_is_no_progress_bar(tmp_path, monkeypatch):
    monkeypatch.setattr(sys, "stderr", None)        # what Python makes of ``2>&-``
    summary = run_sweep(parse_spec(SMALL), tmp_path / "s.zarr", local=True, progress=True)
    assert summary.cells == 3 and summary.failures == 0


def test_the_store_opens_without_warnings(tmp_path):
    import xarray as xr
    _, store = _finished_store(tmp_path)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ds = xr.open_zarr(store)
        assert ds.load().identical(open_store(store).load())


# -- signals and streams, in real processes --------------------------------------------------------
#: 200 symmetric fixed points in 100 chunks of 2: many chunks, so an interrupt comes mid-sweep.
SIGNAL_SPEC = SYM + """[fixed]
y = 0.35
[axes]
xdot = { start = 2.5, stop = 4.0, num = 10 }
thetadot_deg = { start = 30, stop = 300, num = 20 }
[options]
chunk_cells = 2
"""


def _sweep_cmd(spec, store, *extra):
    return [sys.executable, "-m", "stridemap", "sweep", str(spec), "--store", str(store), *extra]


def _markers(store):
    return list((Path(store) / ".sweep").glob("chunk-*.json"))


def _kill_group(proc):
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    proc.wait(timeout=30)


@pytest.mark.slow
def test_ctrl_c_is_one_line_130_and_the_store_resumes(tmp_path):
    """SIGINT to the whole process group (what a terminal's Ctrl-C does: the workers get it too)."""
    spec = tmp_path / "spec.toml"
    spec.write_text(SIGNAL_SPEC)
    store = tmp_path / "s.zarr"
    proc = subprocess.Popen(_sweep_cmd(spec, store, "--workers", "2"), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        deadline = time.monotonic() + 180
        while len(_markers(store)) < 3 and time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.01)
        os.killpg(proc.pid, signal.SIGINT)
        out, err = proc.communicate(timeout=120)
    finally:
        _kill_group(proc)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "Error" not in err, err
    lines = [s.strip() for s in re.split(r"[\r\n]", err) if s.strip() and not s.startswith("sweep:")]
    assert lines == ["interrupted"], err
    done = len(_markers(store))
    assert 3 <= done < 100
    res = subprocess.run(_sweep_cmd(spec, store, "--workers", "2", "--quiet"), capture_output=True, text=True,
                         timeout=300)
    assert res.returncode == 0, res.stderr
    assert f"{100 - done} chunks computed, {done} already done" in res.stdout
    reference = tmp_path / "ref.zarr"
    run_sweep(parse_spec(SIGNAL_SPEC), reference, local=True, progress=False)
    assert open_store(store).load().identical(open_store(reference).load())


@pytest.mark.slow
def test_a_closed_stderr_runs_to_completion(tmp_path):
    spec = tmp_path / "spec.toml"
    spec.write_text(SMALL)
    store = tmp_path / "s.zarr"
    cmd = " ".join(f"'{a}'" for a in _sweep_cmd(spec, store, "--workers", "1")) + " 2>&-"
    res = subprocess.run(["sh", "-c", cmd], capture_output=False, stdout=subprocess.PIPE, text=True, timeout=300)
    assert res.returncode == 0
    assert "3 cells, 0 failed" in res.stdout
    assert (store / ".sweep" / "complete.json").exists()
    assert (store / ".sweep" / "lock").read_bytes() == b""       # no worker wrote into a file of the store
    reference = tmp_path / "ref.zarr"
    run_sweep(parse_spec(SMALL), reference, local=True, progress=False)
    assert open_store(store).load().identical(open_store(reference).load())


# -- property-based: random specs through the parser and the bounds -------------------------------
NUMS = st.one_of(st.integers(-3, 40), st.sampled_from([0, 10 ** 6 + 1, 10 ** 9, 2 ** 62, 10 ** 5]))
FLOATS = st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                   st.sampled_from([0.0, -0.0, 1e-12, 0.35, 3.0, 1e308, -1e308, 5e-324]))


def _toml_value(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, int):
        return str(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k} = {_toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(v)


def _toml(tables: dict, model: str, task: str) -> str:
    lines = [f'model = "{model}"', f'task = "{task}"']
    for name, table in tables.items():
        if table:
            lines.append(f"[{name}]")
            lines += [f"{k} = {_toml_value(v)}" for k, v in table.items()]
    return "\n".join(lines) + "\n"


def _sometimes(draw, strategy, empty):
    """``strategy`` drawn half of the time, else ``empty`` (a hostile value now and then, a plausible
    spec often enough that some are accepted)."""
    return draw(strategy) if draw(st.booleans()) else empty


@st.composite
def specs(draw):
    """The TOML text of a random spec: mostly plausible, with hostile values mixed in."""
    from stridemap.core.model import get_model
    model = draw(st.sampled_from(["scout2", "slip"]))
    task = draw(st.sampled_from(TASKS))
    try:
        inputs = list(task_inputs(model, task))
    except ValueError:
        inputs = ["y", "xdot"]
    pnames = list(param_names(model))
    defaults = get_model(model).default_params().as_dict()
    sane = {"y": (0.3, 1.0), "xdot": (1.0, 5.0), "theta": (-0.1, 0.1), "thetadot": (0.5, 3.0)}
    hostile = st.one_of(FLOATS, st.integers(-10, 10 ** 6))

    def good(name):
        if name in sane:
            return st.floats(*sane[name])
        if name in defaults:
            return st.floats(0.5, 2.0).map(lambda f, d=defaults[name]: f * d if d else f)
        return st.floats(0.1, 0.5)            # touchdown angles [rad], k, j

    def axis(name):
        return st.one_of(
            st.builds(lambda a, b, n: {"start": a, "stop": b, "num": n}, good(name), good(name), st.integers(1, 6)),
            st.lists(good(name), min_size=1, max_size=4, unique=True),
            st.fixed_dictionaries({"start": FLOATS, "stop": FLOATS, "num": NUMS}),
            st.lists(FLOATS, min_size=0, max_size=4))

    fixed = {n: draw(st.one_of(good(n), good(n), good(n), hostile)) for n in inputs if draw(st.integers(0, 9)) > 0}
    axis_names = draw(st.lists(st.sampled_from(inputs + pnames + ["k_z", "thetadot_deg"]), max_size=3, unique=True))
    axes = {n: draw(axis(n)) for n in axis_names}
    for n in axes:
        fixed.pop(n, None)
    params = _sometimes(draw, st.dictionaries(st.sampled_from(pnames + ["k_z"]), hostile, max_size=2), {})
    params.update({n: draw(good(n)) for n in _sometimes(draw, st.lists(st.sampled_from(pnames), max_size=2), [])})
    option_names = list(get_task(task).all_options()) + ["bogus"]
    option_value = st.one_of(hostile, st.booleans(), st.sampled_from(["lqr", "xdot", "passive", ""]),
                             st.lists(st.floats(-5, 5), max_size=3), st.integers(1, 50))
    options = _sometimes(draw, st.dictionaries(st.sampled_from(option_names), option_value, max_size=2), {})
    limit_names = [f for f in Limits.__dataclass_fields__] + ["x"]
    limits = _sometimes(draw, st.dictionaries(st.sampled_from(limit_names),
                                              st.one_of(st.integers(1, 10 ** 7), st.integers(-2, 2), FLOATS),
                                              max_size=2), {})
    target = {}
    if task == "basin":
        target = {"y": 0.38, "theta": 0.0, "xdot": 1.4, "thetadot_deg": 120,
                  "back_touchdown_angle_deg": 16, "front_touchdown_angle_deg": 12} if model == "scout2" else {
                  "y": 1.0, "xdot": 5.0, "touchdown_angle_deg": 22}
        fixed = {}
    return _toml({"params": params, "fixed": fixed, "axes": axes, "options": options, "target": target,
                  "limits": limits}, model, task)


@settings(derandomize=True, max_examples=EXAMPLES, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(specs())
def test_hypothesis_random_specs_are_accepted_within_bounds_or_refused_in_one_line(text):
    tracemalloc.start()
    try:
        try:
            spec = parse_spec(text, source="random.toml")
        except SpecError as exc:
            msg = str(exc)
            assert msg.startswith("random.toml") and "\n" not in msg and len(msg) < 2000, msg
            _, peak = tracemalloc.get_traced_memory()
            assert peak < 64 * 2 ** 20, f"{peak} bytes allocated to refuse: {msg}"
            return
    finally:
        tracemalloc.stop()
    r = estimate(spec)
    lim = spec.limits
    assert r.cells == spec.ncells <= lim.max_cells
    assert r.store_bytes <= lim.max_store_bytes and r.worker_bytes <= lim.max_worker_bytes
    assert all(math.isfinite(v) for a in spec.axes for v in a.values)
