"""Guess strategies of the fixed-point tasks: continuation, the repair pass, scans, pins, statuses."""
import math

import numpy as np
import pytest

from stridemap import ReturnMap
from stridemap.errors import NoConvergenceError, StrideError
from stridemap.solvers.fixedpoint import fixed_touchdown
from stridemap.sweeps.guesses import CellPlan, nearest_solved, neighbours, repair_seeds
from stridemap.sweeps.engine import compute_chunk, open_store, run_sweep, store_schema
from stridemap.sweeps.spec import SpecError, parse_spec
from stridemap.sweeps.tasks import TASK_TYPES, register_task
from stridemap.sweeps.tasks.base import StoreVariable, SweepTask, parse_pin

FT = 'model = "slip"\ntask = "fixed_touchdown"\n[fixed]\ny = 1.0\nxdot = 5.0\n'


def test_nearest_and_neighbours():
    solved = {(0, 0): "a", (3, 3): "b", (2, 2): "c"}
    assert nearest_solved((1, 1), solved) == "a"          # (0,0) and (2,2) both 2 steps: the first index
    assert nearest_solved((2, 3), solved) == "c" and nearest_solved((3, 2), {(3, 3): "b", (0, 0): "a"}) == "b"
    assert sorted(neighbours((0, 1), (2, 3))) == [(0, 0), (0, 2), (1, 0), (1, 1), (1, 2)]


def test_plan_retries_only_after_a_new_neighbour():
    plan = CellPlan([(0,), (1,), (2,), (3,)], {})
    for i in plan:
        if i in [(0,), (3,)] and plan.tries.count(i) == 1:
            plan.failed(i, retry=i == (0,))      # (3,) failed for good (e.g. no fixed point)
        else:
            plan.done(i, i)
    assert plan.tries == [(0,), (1,), (2,), (3,), (0,)]
    assert set(plan.solved) == {(0,), (1,), (2,)}


def test_repair_seeds_cross_chunks_only():
    solved = np.array([[1, 1, 0, 0], [1, 0, 0, 0]], bool)
    retry = ~solved
    regions = [(slice(0, 2), slice(0, 2)), (slice(0, 2), slice(2, 4))]
    assert repair_seeds(regions, solved, retry) == {1: [(0, 1)]}
    fresh = np.zeros_like(solved)
    assert repair_seeds(regions, solved, retry, fresh) == {}


def test_pin_syntax():
    assert parse_pin("slip", "energy") == "energy" and parse_pin("slip", {"xdot": 5}) == ("xdot", 5.0)
    assert parse_pin("scout2", {"thetadot_deg": 90}) == ("thetadot", pytest.approx(math.pi / 2))
    spec = parse_spec(FT + "[axes]\ntouchdown_angle_deg = [22, 24]\n[options]\npin = {energy = 1784.8}\n")
    assert spec.option("pin") == ("energy", 1784.8) and spec.option("guess") == "continue"
    assert spec.normalized()["options"]["pin"] == ["energy", 1784.8]
    for bad, msg in (('pin = {energy = -1.0}', "must be > 0"), ('pin = {energy = 1, y = 1}', "pin must be"),
                     ('pin = {y_deg = 1}', "only angles"), ('guess = "scan"\nscan_points = 1', "at least 2")):
        with pytest.raises(SpecError, match=msg):
            parse_spec(FT + "[fixed]\n" * 0 + "touchdown_angle_deg = 22\n[options]\n" + bad + "\n")
    with pytest.raises(SpecError, match="guess must be one of continue, fixed"):
        parse_spec('model = "scout2"\ntask = "symmetric"\n[fixed]\ny = 0.35\nxdot = 3.0\nthetadot = 1.0\n'
                   '[options]\nguess = "scan"\n')


def test_guess_fixed_is_the_newton_from_the_cell_state():
    spec = parse_spec(FT + "[axes]\ntouchdown_angle_deg = [18, 21, 24]\n[options]\npin = \"xdot\"\n"
                      "guess = \"fixed\"\n")
    out = compute_chunk(spec, 0)["arrays"]
    P = ReturnMap("slip")
    for k, deg in enumerate((18, 21, 24)):
        try:
            fp = fixed_touchdown(P, [math.radians(deg)], [1.0, 5.0], pin=("xdot", 5.0))
        except (NoConvergenceError, StrideError):
            assert out["status"][k] in ("newton_failed", "stride_failed") and out["error_code"][k] > 0
            continue
        assert out["apex"][k].tobytes() == fp.state.tobytes() and out["status"][k] == "solved"


def test_energy_pin_from_the_cell_and_the_scan_statuses():
    spec = parse_spec(FT + "[axes]\ntouchdown_angle_deg = [22, 26]\n[options]\npin = \"energy\"\nguess = \"scan\"\n")
    out = compute_chunk(spec, 0)["arrays"]
    E = ReturnMap("slip").energy([1.0, 5.0])
    assert out["status"].tolist() == ["solved", "no_fixed_point"]
    assert out["energy"][0] == pytest.approx(E, rel=1e-12) and out["n_fixed_points"].tolist() == [2, -1]
    assert out["error"][1].startswith("NoFixedPointError: no fixed point: on the level energy = 1784.8 J")
    assert "status" in store_schema(spec) and "no_fixed_point" in store_schema(spec)["status"].attrs["description"]


@pytest.fixture
def toy_task():
    """A task whose cell converges only from a solved neighbour (or at the grid's first cell)."""
    @register_task
    class Toy(SweepTask):
        name = "toy_continue"
        chunk_cells = 1
        seed_variables = ("value",)

        def inputs(self, model_name):
            return ("y",)

        def variables(self, spec):
            return {"value": StoreVariable((), np.dtype("f8"), np.nan), "status": StoreVariable((), np.dtype("<U16"), "")}

        def continues(self, spec):
            return True

        def retryable(self, exc):
            return True

        def failure_record(self, exc):
            return {"status": "newton_failed"}

        def compute(self, cell):
            near = nearest_solved(cell.index, cell.solved)
            if cell.index != (0,) and near is None:
                raise NoConvergenceError("no guess", 1, [1.0], None)
            return {"value": cell.inputs["y"] + (0.0 if near is None else float(near["value"])), "status": "solved"}
    yield Toy
    del TASK_TYPES["toy_continue"]


def test_repair_pass_solves_across_chunks_and_on_resume(toy_task, tmp_path):
    spec = parse_spec('model = "slip"\ntask = "toy_continue"\n[axes]\ny = [1.0, 2.0, 3.0, 4.0]\n')
    assert compute_chunk(spec, 1)["failures"] == 1                  # alone, a chunk has no neighbour
    s = run_sweep(spec, tmp_path / "t.zarr", local=True, progress=False)
    assert s.failures == 0 and s.cells_repaired == 3
    ds = open_store(tmp_path / "t.zarr").load()
    assert ds.value.values.tolist() == [1.0, 3.0, 6.0, 10.0] and set(ds.error.values.tolist()) == {""}
    assert run_sweep(spec, tmp_path / "t.zarr", local=True, progress=False).already_complete


def dense_has_fixed_point(P, angle, xdot=5.0, n=400):
    """Independent check: y' − y changes sign on a dense grid of heights at the pinned speed with the
    stride going forward (then, energy being kept, ẋ' = ẋ: a fixed point)."""
    ys = np.linspace(P.params.l0 * math.cos(angle) + 1e-9, 3.0, n)
    prev = None
    for y in ys:
        try:
            s = P.evaluate([y, xdot], [angle], jacobian=False)
            f = s.next[0] - y if s.next[1] > 0 else None
        except StrideError:
            f = None
        if f is not None and prev is not None and f * prev < 0:
            return True
        prev = f
    return False


@pytest.mark.slow
@pytest.mark.parametrize("model", ["slip", "biped_run"])
def test_pinned_speed_sweep_fails_only_where_no_fixed_point_exists(tmp_path, model):
    """55 cells at a pinned speed of 5 m/s over angle × stiffness (Seyfarth et al. 2002), of the SLIP
    and of the bipedal runner at the apex: every failed cell is a scan's no_fixed_point, confirmed by
    a dense scan here; the solved ones are fixed points at 5 m/s."""
    text = (f'model = "{model}"\ntask = "fixed_touchdown"\n[fixed]\ny = 1.0\nxdot = 5.0\n[axes]\n'
            'k = [10000.0, 15000.0, 20000.0, 25000.0, 30000.0]\n'
            'touchdown_angle_deg = { start = 14.0, stop = 34.0, num = 11 }\n[options]\npin = "xdot"\nchunk_cells = 11\n')
    spec = parse_spec(text)     # (biped_run: registered by the examples package, which make test installs)
    s = run_sweep(spec, tmp_path / "pin.zarr", local=True, progress=False)
    ds = open_store(tmp_path / "pin.zarr").load()
    fixed = run_sweep(parse_spec(text + 'guess = "fixed"\n'), tmp_path / "fixed.zarr", local=True, progress=False)
    assert s.cells == 55 and s.failures <= fixed.failures
    # the fixed guess cannot tell a missing fixed point from a bad guess; the continuation's scan can
    assert set(fixed.statuses) <= {"solved", "newton_failed"} and s.statuses.get("no_fixed_point") == s.failures
    status = ds.status.values
    assert set(status.ravel()) <= {"solved", "no_fixed_point"}
    for i, k in enumerate(ds.k.values):
        P = ReturnMap(model, params=ReturnMap(model).params.replace(k=float(k)))
        for j, a in enumerate(ds.touchdown_angle.values):
            if status[i, j] == "solved":
                assert ds.apex.values[i, j, 1] == pytest.approx(5.0, abs=1e-10)
                assert ds.full_residual.values[i, j] < 1e-9
            else:
                assert not dense_has_fixed_point(P, float(a)), (k, math.degrees(a))


@pytest.mark.slow
def test_continue_solves_cells_the_fixed_guess_misses(tmp_path):
    """Scout II's touchdown angles at the energy of the Fig. 3.10 apex (the numbers of docs/sweeps.md):
    the continuation solves every cell the fixed guess solves, and more."""
    text = ('model = "scout2"\ntask = "fixed_touchdown"\n[fixed]\ny = 0.38\ntheta = 0.0\nxdot = 1.4\n'
            'thetadot_deg = 120\n[axes]\nback_touchdown_angle_deg = {start = 10, stop = 22, num = 7}\n'
            'front_touchdown_angle_deg = {start = 6, stop = 18, num = 7}\n[options]\npin = "energy"\n'
            'chunk_cells = 49\n')
    s = {g: run_sweep(parse_spec(text + f'guess = "{g}"\n'), tmp_path / f"{g}.zarr", local=True, progress=False)
         for g in ("fixed", "continue")}
    assert s["fixed"].statuses == {"newton_failed": 23, "solved": 26}
    assert s["continue"].statuses == {"newton_failed": 2, "no_fixed_point": 12, "solved": 35}
    a, b = (open_store(tmp_path / f"{g}.zarr").load() for g in ("fixed", "continue"))
    both = (a.status.values == "solved") & (b.status.values == "solved")
    assert (both == (a.status.values == "solved")).all()
    assert np.abs(a.energy.values[both] - b.energy.values[both]).max() < 1e-9


def test_symmetric_and_family_fall_back_on_the_nearest_solved_cell(monkeypatch):
    """Where the scheme's own start fails (here: made to fail for the second cell), a continuing cell
    starts from its solved neighbour and reaches the same fixed point; with guess = "fixed" it fails."""
    from stridemap.solvers import continuation, fixedpoint
    sym, fam = fixedpoint.symmetric, continuation.symmetric_family

    def own_start_fails(f, key):
        def wrapped(P, y, xdot, *a, **kw):
            if xdot == 3.0 and kw.get(key) is None and not a[1:]:
                raise NoConvergenceError("made to fail", 1, [1.0], None)
            return f(P, y, xdot, *a, **kw)
        return wrapped
    sym_text = ('model = "scout2"\ntask = "symmetric"\n[fixed]\ny = 0.35\nthetadot_deg = 60\n'
                '[axes]\nxdot = [2.9, 3.0]\n[options]\n')
    fam_text = ('model = "scout2"\ntask = "family"\n[fixed]\ny = 0.35\n[axes]\nxdot = [2.9, 3.0]\n'
                '[options]\nmax_points = 4\nchunk_cells = 2\n')
    ref = {t: compute_chunk(parse_spec(t), 0)["arrays"] for t in (sym_text, fam_text)}
    monkeypatch.setattr(fixedpoint, "symmetric", own_start_fails(sym, "guess"))
    monkeypatch.setattr(continuation, "symmetric_family", own_start_fails(fam, "start"))
    for text in (sym_text, fam_text):
        out = compute_chunk(parse_spec(text), 0)["arrays"]
        assert out["error_code"].tolist() == [0, 0]
        assert np.abs(out["apex"][1] - ref[text]["apex"][1])[..., :1].max() < 1e-9
        fixed = compute_chunk(parse_spec(text + 'guess = "fixed"\n'), 0)["arrays"]
        assert fixed["error_code"].tolist()[1] > 0


PINNED = ('model = "slip"\ntask = "fixed_touchdown"\n[fixed]\ny = 1.0\nxdot = 5.0\n[axes]\n'
          'k = [10000.0, 20000.0, 30000.0]\ntouchdown_angle_deg = { start = 14.0, stop = 34.0, num = 6 }\n'
          '[options]\npin = {xdot = 5.0}\nchunk_cells = 6\n')


@pytest.mark.slow
def test_stridemap_sweep_end_to_end_on_a_cluster(tmp_path):
    """The command on a two-worker LocalCluster: the statuses in the summary and the store; a resume
    of the finished store recomputes nothing."""
    import subprocess
    import sys
    spec = tmp_path / "pinned.toml"
    spec.write_text(PINNED)
    cmd = [sys.executable, "-m", "stridemap", "sweep", str(spec), "--store", str(tmp_path / "p.zarr"), "--workers", "2"]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr[-2000:]
    ds = open_store(tmp_path / "p.zarr").load()
    solved = int((ds.status.values == "solved").sum())
    assert f"statuses: no_fixed_point: {18 - solved}, solved: {solved}" in p.stdout + p.stderr
    assert set(ds.status.values.ravel()) == {"solved", "no_fixed_point"} and solved > 0
    assert (ds.apex.values[..., 1][ds.status.values == "solved"] == pytest.approx(5.0, abs=1e-10))
    p2 = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert p2.returncode == 0 and "already complete" in p2.stdout + p2.stderr
