"""The task registry: every task declares a consistent schema; a new task is a subclass and a
registry entry, and then runs through the spec and the engine like the built-in ones."""
import numpy as np
import pytest

from stridemap.sweeps.engine import open_store, run_sweep, store_schema
from stridemap.sweeps.spec import SpecError, parse_spec
from stridemap.sweeps.tasks import TASK_TYPES, get_task, register_task, task_names
from stridemap.sweeps.tasks.base import ERROR_VARIABLES, Option, StoreVariable, SweepTask


def test_builtin_tasks_are_registered_under_their_names():
    assert task_names()[:5] == ("symmetric", "fixed_touchdown", "family", "map", "basin")
    for name in task_names():
        t = get_task(name)
        assert isinstance(t, SweepTask) and t.name == name and t.chunk_cells >= 1
        assert set(t.all_options()) >= {"tol", "chunk_cells", "maxiter"}


@pytest.mark.parametrize("name", ["symmetric", "fixed_touchdown", "family", "map", "basin"])
def test_schema_dims_are_known_and_errors_come_last(name):
    texts = {
        "symmetric": 'model = "scout2"\ntask = "symmetric"\n[fixed]\ny = 0.35\nxdot = 3.0\nthetadot = 1.0\n',
        "fixed_touchdown": 'model = "slip"\ntask = "fixed_touchdown"\n[fixed]\ny = 1.0\nxdot = 5.0\n'
                           'touchdown_angle = 0.4\n',
        "family": 'model = "scout2"\ntask = "family"\n[fixed]\ny = 0.35\nxdot = 3.0\n[options]\nmax_points = 7\n',
        "map": 'model = "slip"\ntask = "map"\n[fixed]\ny = 1.0\nxdot = 5.0\ntouchdown_angle = 0.4\n',
        "basin": 'model = "slip"\ntask = "basin"\n[target]\ny = 1.0\nxdot = 5.0\ntouchdown_angle = 0.4\n'
                 '[axes]\ny = [0.9, 1.0]\nxdot = [5.0, 5.1]\n[options]\nenergy_level = false\n',
    }
    spec = parse_spec(texts[name])
    t = get_task(name)
    schema = store_schema(spec)
    assert list(schema)[-2:] == list(ERROR_VARIABLES)
    sizes = t.dim_sizes(spec)
    assert all(d in sizes for v in schema.values() for d in v.dims)
    rec = t.empty_record(spec)
    assert set(rec) == set(t.variables(spec))
    for k, v in t.variables(spec).items():
        assert rec[k].shape == tuple(sizes[d] for d in v.dims) and rec[k].dtype == v.dtype
    if name == "family":
        assert sizes["point"] == 7 and rec["apex"].shape == (7, 4)


class StepTask(SweepTask):
    """A test task: the apex height after one stride and its ratio to a threshold option."""

    name = "step_height"
    chunk_cells = 3
    options = {"threshold": Option(1.0), "mode": Option("plain", "choice", ("plain", "scaled"))}
    tallies = {"verdicts": "label"}

    def variables(self, spec):
        return {"height": StoreVariable((), np.dtype("f8"), np.nan, {"units": "m"}),
                "label": StoreVariable((), np.dtype("<U8"), "", {})}

    def compute(self, cell):
        m = cell.map.model
        s = cell.map.evaluate([cell.inputs[n] for n in m.state_names], [cell.inputs[n] for n in m.input_names])
        h = s.next[0] * (1 / cell.spec.option("threshold") if cell.spec.option("mode") == "scaled" else 1.0)
        return {"height": h, "label": "high" if s.next[0] > cell.spec.option("threshold") else "low"}


@pytest.fixture
def step_task():
    register_task(StepTask)
    yield StepTask
    del TASK_TYPES[StepTask.name]


SLIP = ('model = "slip"\ntask = "step_height"\n[fixed]\ny = 1.0\ntouchdown_angle_deg = 25\n'
        '[axes]\nxdot = [3.0, 5.0, 7.0, 9.0]\n')


def test_a_new_task_runs_through_spec_and_engine(step_task, tmp_path):
    from stridemap import ReturnMap
    spec = parse_spec(SLIP + '[options]\nthreshold = 1.0\nmode = "scaled"\n')
    assert spec.option("mode") == "scaled" and spec.option("maxiter") == 40
    summary = run_sweep(spec, tmp_path / "s.zarr", local=True, progress=False)
    ds = open_store(tmp_path / "s.zarr").load()
    assert ds.attrs["task"] == "step_height" and ds.attrs["chunk_shape"] == [3]
    P = ReturnMap("slip")
    for k, xd in enumerate(ds.xdot.values):
        try:
            y1 = P.evaluate([1.0, xd], [np.radians(25)]).next[0]
        except Exception as exc:   # noqa: BLE001 - a failed stride is the cell's error
            assert str(ds.error.values[k]).startswith(type(exc).__name__)
            continue
        assert float(ds.height[k]) == y1
    assert sum(summary.verdicts.values()) == summary.cells - summary.failures


def test_a_new_task_gets_the_spec_errors(step_task):
    with pytest.raises(SpecError, match="mode must be one of plain, scaled, got 'fancy'") as info:
        parse_spec(SLIP + '[options]\nmode = "fancy"\n')
    assert info.value.line == 9
    with pytest.raises(SpecError, match="unknown option 'pin' for task 'step_height'; valid: chunk_cells, maxiter, "
                                        "mode, threshold, tol"):
        parse_spec(SLIP + '[options]\npin = "y"\n')
    with pytest.raises(SpecError, match="task 'step_height' needs touchdown_angle"):
        parse_spec(SLIP.replace("touchdown_angle_deg = 25\n", ""))
    with pytest.raises(SpecError, match=r"\[target\] belongs to task 'basin' or task 'robot_basin' only"):
        parse_spec(SLIP + "[target]\ny = 1.0\n")


def test_register_task_refuses_a_taken_name_or_an_abstract_class():
    class Other(StepTask):
        name = "map"
    with pytest.raises(ValueError, match="already registered"):
        register_task(Other)

    class Abstract(SweepTask):
        name = "abstract"
    with pytest.raises(ValueError, match="concrete subclass"):
        register_task(Abstract)
    assert "abstract" not in TASK_TYPES and TASK_TYPES["map"] is not Other
