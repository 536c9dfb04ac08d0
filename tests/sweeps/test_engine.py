"""The sweep engine and store without a cluster (``local=True``): cells, failures as data,
resumption, refusal of a foreign store, a completed store left alone."""
import json
import os
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from stridemap import ReturnMap
from stridemap.cli.app import main
from stridemap.errors import ToeStubError
from stridemap.solvers.stability import analyse, energy_gradient
from stridemap.sweeps.engine import (ERROR_CODES, StoreError, chunk_regions, chunk_shape, compute_chunk, open_store,
                             run_sweep, verdict)
from stridemap.sweeps.spec import parse_spec

DEG = np.pi / 180

MAP_SPEC = """\
model = "scout2"
task = "map"
[fixed]
theta = 0.0
thetadot = 1.0
back_touchdown_angle_deg = 25
front_touchdown_angle_deg = 20
[axes]
y = [0.25, 0.35]
xdot = [2.5, 3.0, 3.5]
[options]
chunk_cells = 2
"""


def _files(root: Path) -> dict:
    return {p: (p.stat().st_mtime_ns, p.read_bytes()) for p in root.rglob("*") if p.is_file()}


@pytest.mark.parametrize("shape, cells", [((7,), 3), ((3, 5), 4), ((2, 3, 4), 5), ((4, 4), 100), ((5,), 1)])
def test_chunks_partition_the_grid(shape, cells):
    axes = "\n".join(f"{name} = {list(range(1000, 1000 + n))}" for name, n in zip(("k_b", "k_f"), shape))
    text = (f'model = "scout2"\ntask = "map"\n[fixed]\ny = 0.35\ntheta = 0.0\nxdot = 3.0\nthetadot = 1.0\n'
            f'back_touchdown_angle = 0.4\nfront_touchdown_angle = 0.35\n[axes]\n{axes}\n'
            + (f"m = {np.linspace(10, 20, shape[2]).tolist()}\n" if len(shape) > 2 else "")
            + f"[options]\nchunk_cells = {cells}\n")
    spec = parse_spec(text)
    assert spec.shape == shape
    count = np.zeros(shape, int)
    for region in chunk_regions(spec):
        count[region] += 1
        assert np.prod([s.stop - s.start for s in region]) <= max(cells, 1)
    assert (count == 1).all()
    assert np.prod(chunk_shape(spec)) <= cells


def test_map_cells_equal_direct_calls_and_failures_are_data(tmp_path):
    spec = parse_spec(MAP_SPEC)
    out = tmp_path / "m.zarr"
    summary = run_sweep(spec, out, local=True, progress=False)
    ds = open_store(out).load()
    P = ReturnMap("scout2")
    u = [25 * DEG, 20 * DEG]
    assert summary.cells == 6 and summary.failures == 3
    assert summary.failures_by_error == {"ToeStubError": 3}
    for i, y in enumerate(ds.y.values):
        for k, xd in enumerate(ds.xdot.values):
            cell = ds.isel(y=i, xdot=k)
            x = [y, 0.0, xd, 1.0]
            if y < 0.3:   # l0 cos(25 deg) = 0.293 m: the back hip starts below touchdown height
                with pytest.raises(ToeStubError):
                    P.evaluate(x, u)
                assert ERROR_CODES[int(cell.error_code)] == "ToeStubError"
                assert str(cell.error.values).startswith("ToeStubError: toe stub")
                assert np.isnan(cell.next_apex.values).all() and np.isnan(cell.energy)
                continue
            s = P.evaluate(x, u)
            st = analyse(s.A, energy_gradient("scout2", P.params, s.state))
            assert int(cell.error_code) == 0 and str(cell.error.values) == ""
            np.testing.assert_array_equal(cell.next_apex.values, s.next)
            np.testing.assert_array_equal(cell.liftoff.values, s.liftoff)
            assert float(cell.stride_time) == s.stride_time and str(cell.sequence.values) == s.label
            np.testing.assert_array_equal(cell.eig_real.values + 1j * cell.eig_imag.values, st.eigenvalues)
            assert float(cell.spectral_radius) == st.spectral_radius


def test_resume_recomputes_only_chunks_without_marker(tmp_path):
    spec = parse_spec(MAP_SPEC)
    out = tmp_path / "m.zarr"
    run_sweep(spec, out, local=True, progress=False)
    ref = open_store(out).load()
    meta = out / ".sweep"
    (meta / "complete.json").unlink()
    lost = meta / "chunk-000001.json"
    lost.unlink()
    # the lost chunk's data is garbage (as after a kill while it was being written)
    import zarr
    g = zarr.open_group(str(out), mode="r+", zarr_format=2)
    region = chunk_regions(spec)[1]
    g["energy"][region] = -1.0
    g["sequence"][region] = "garbage"
    before = {p: b for p, b in _files(meta).items() if p.name.startswith("chunk-")}
    summary = run_sweep(spec, out, local=True, progress=False)
    assert (summary.computed_chunks, summary.resumed_chunks) == (1, len(chunk_regions(spec)) - 1)
    assert open_store(out).load().identical(ref)
    after = _files(meta)
    for p, b in before.items():     # the other markers were not rewritten
        assert after[p] == b
    assert lost.exists()


def test_completed_store_is_never_rewritten(tmp_path):
    spec = parse_spec(MAP_SPEC)
    out = tmp_path / "m.zarr"
    run_sweep(spec, out, local=True, progress=False)
    before = _files(out)
    summary = run_sweep(spec, out, local=True, progress=False)
    assert summary.already_complete and summary.computed_chunks == 0 and summary.failures == 3
    assert _files(out) == before
    assert "already complete" in summary.text()


def test_store_of_another_spec_or_not_a_store_is_refused(tmp_path):
    out = tmp_path / "m.zarr"
    run_sweep(parse_spec(MAP_SPEC), out, local=True, progress=False)
    before = _files(out)
    other = parse_spec(MAP_SPEC.replace("3.5]", "3.6]"))
    with pytest.raises(StoreError, match="made from another spec"):
        run_sweep(other, out, local=True, progress=False)
    assert _files(out) == before
    junk = tmp_path / "junk"
    junk.mkdir()
    (junk / "notes.txt").write_text("mine")
    with pytest.raises(StoreError, match="not a stridemap sweep store"):
        run_sweep(other, junk, local=True, progress=False)
    assert (junk / "notes.txt").read_text() == "mine" and len(list(junk.iterdir())) == 1


def test_compute_chunk_reuses_one_returnmap_per_worker():
    from stridemap.core.mapcache import SHARED_MAPS, shared_map
    from stridemap.core.returnmap import DEFAULT_TOL
    spec = parse_spec(MAP_SPEC)
    SHARED_MAPS.clear()
    compute_chunk(spec, 0)
    compute_chunk(spec, 1)
    assert len(SHARED_MAPS) == 1
    assert shared_map("scout2", spec.cell_params((0, 0)), tol=DEFAULT_TOL) is shared_map(
        "scout2", spec.cell_params((1, 2)), tol=DEFAULT_TOL)
    assert len(SHARED_MAPS) == 1


def test_verdict_from_radius_or_the_reports_own():
    assert verdict(SimpleNamespace(spectral_radius=0.5)) == "stable"
    assert verdict(SimpleNamespace(spectral_radius=1.0 + 5e-10)) == "marginal"
    assert verdict(SimpleNamespace(spectral_radius=1.0 + 2e-9)) == "unstable"
    assert verdict(SimpleNamespace(spectral_radius=0.5, verdict="marginal")) == "marginal"


def test_cli_rejects_a_bad_spec_with_its_line(tmp_path, capsys):
    p = tmp_path / "bad.toml"
    p.write_text(MAP_SPEC.replace("y = [0.25, 0.35]", "y = [0.0, 0.35]"))
    assert main(["sweep", str(p), "--store", str(tmp_path / "o.zarr")]) == 2
    err = capsys.readouterr().err
    assert f"{p} line 9: axis y: apex height y must be > 0" in err
    assert not (tmp_path / "o.zarr").exists()
    assert main(["sweep", str(p)]) == 2
    assert "--store" in capsys.readouterr().err


def test_family_cells_store_the_family_and_its_boundaries(tmp_path, scout2):
    from stridemap.solvers.boundaries import stability_crossings
    from stridemap.solvers.continuation import symmetric_family
    spec = parse_spec('model = "scout2"\ntask = "family"\n[fixed]\ny = 0.35\n[axes]\nxdot = [3.5]\n'
                      '[options]\nthetadot_max_deg = 300\nmax_points = 40\n')
    out = tmp_path / "f.zarr"
    run_sweep(spec, out, local=True, progress=False)
    c = open_store(out).load().isel(xdot=0)
    fam = symmetric_family(scout2, 0.35, 3.5, thetadot_max=np.radians(300), max_points=40)
    cr = stability_crossings(scout2, fam)
    n = len(fam.points)
    assert int(c.n_points) == n and str(c.stop_reason.values) == fam.stop_reason
    np.testing.assert_array_equal(c.apex.values[:n], [p.state for p in fam.points])
    assert np.isnan(c.apex.values[n:]).all()
    assert int(c.n_crossings) == len(cr) == 2
    np.testing.assert_array_equal(c.crossing_thetadot.values[:2], [x.thetadot for x in cr])
    assert c.crossing_kind.values[:2].tolist() == ["fold", "neimark_sacker"]


BASIN_SPEC = """\
model = "scout2"
task = "basin"
[target]
y = 0.38
theta = 0.0
xdot = 1.4
thetadot_deg = 120
back_touchdown_angle_deg = 16
front_touchdown_angle_deg = 12
[axes]
thetadot = { start = 1.5, stop = 3.5, num = 4 }
y = { start = 0.31, stop = 0.345, num = 3 }
[options]
controller = "lqr"
q = [2500, 400, 25]
r = [131.3, 131.3]
max_strides = 15
chunk_cells = 5
"""


def test_basin_through_the_sweep_equals_run_cells_locally(tmp_path, scout2):
    """The basin task stores run_cell's outcome, strides and start apex per cell; resumable."""
    from stridemap.control.basin import BasinSpec, grid_cells, run_cells
    from stridemap.control import lqr
    from stridemap.solvers.fixedpoint import fixed_touchdown
    spec = parse_spec(BASIN_SPEC)
    out = tmp_path / "b.zarr"
    summary = run_sweep(spec, out, local=True, progress=False)
    ds = open_store(out).load()
    # the same basin built here, independently of the sweep
    fp = fixed_touchdown(scout2, [16 * DEG, 12 * DEG], [0.38, 0, 1.4, 120 * DEG])
    c = lqr(scout2, fp.state, fp.touchdown, Q=np.diag([2500, 400, 25]), R=np.diag([131.3, 131.3]))
    # the energy level as the sweep's basin_spec takes it, P.energy(x*) (the model's expression;
    # fp.energy, the compiled stride's energy at its start, may differ from it in the last bit)
    bs = BasinSpec("scout2", None, fp.state, fp.touchdown, axes=("thetadot", "y"), controller=c,
                   energy=scout2.energy(fp.state), max_strides=15, tol=1e-6)
    a, b = ds.thetadot.values, ds.y.values
    local = run_cells(bs, grid_cells(a, b))
    assert {r.outcome for r in local} >= {"converged", "ExtraTouchdownError"}   # both kinds of cell
    for r in local:
        cell = ds.isel(thetadot=r.i, y=r.j)
        assert str(cell.outcome.values) == r.outcome and int(cell.strides) == r.strides
        np.testing.assert_array_equal(cell.start.values, r.start)
        assert int(cell.error_code) == 0
    assert summary.outcomes == {k: sum(r.outcome == k for r in local) for k in {r.outcome for r in local}}
    assert "outcomes:" in summary.text()
    # resumable like the other tasks: a lost chunk is recomputed to the same data
    ref = ds
    (out / ".sweep" / "complete.json").unlink()
    (out / ".sweep" / "chunk-000001.json").unlink()
    again = run_sweep(spec, out, local=True, progress=False)
    assert again.computed_chunks == 1 and open_store(out).load().identical(ref)


def test_basin_task_design_failure_is_data(tmp_path):
    """Poles outside the reach of the design make every cell an error, not a crash."""
    text = BASIN_SPEC.replace('controller = "lqr"\nq = [2500, 400, 25]\nr = [131.3, 131.3]\n',
                              'controller = "place"\npoles = [0.3, 0.3, 0.3]\n')
    summary = run_sweep(parse_spec(text), tmp_path / "p.zarr", local=True, progress=False)
    assert summary.failures == 12 and summary.failures_by_error == {"ValueError": 12}


def test_markers_carry_a_ledger_of_the_chunk_files(tmp_path):
    """Every marker lists every chunk file of its chunk with its size and CRC-32 (null: all fill, no file)."""
    import zlib
    from stridemap.sweeps.store import read_layout, verify_store
    spec = parse_spec(MAP_SPEC)
    out = tmp_path / "m.zarr"
    run_sweep(spec, out, local=True, progress=False)
    layout = read_layout(out)
    assert layout.chunks == len(chunk_regions(spec)) and {a for a, _, _ in layout.arrays} == set(
        open_store(out).data_vars)
    for c in range(layout.chunks):
        ledger = json.loads((out / ".sweep" / f"chunk-{c:06d}.json").read_text())["ledger"]
        assert set(ledger) == set(layout.keys(c))
        for key, rec in ledger.items():
            p = out / key
            assert (rec is None and not p.exists()) or rec == [p.stat().st_size, zlib.crc32(p.read_bytes())]
    assert verify_store(out).ok and open_store(out).attrs["store_version"] == 2


def test_interrupted_repair_resumes_to_the_uninterrupted_store(tmp_path, monkeypatch):
    """A complete store with a deleted chunk file and a lost marker; the repair is interrupted after
    its first chunk (as by a kill); the next run finishes it, equal to the uninterrupted store."""
    import stridemap.sweeps.engine as engine
    from stridemap.sweeps.store import verify_store
    spec = parse_spec(MAP_SPEC)
    out = tmp_path / "m.zarr"
    run_sweep(spec, out, local=True, progress=False)
    ref = open_store(out).load()
    (out / "energy" / "1.0").unlink()     # chunk 2: y = 0.35, xdot = 2.5, 3.0
    (out / ".sweep" / "chunk-000000.json").unlink()
    assert {d.chunk for d in verify_store(out).damage} == {0, 2}
    real, calls = engine.compute_chunk, []

    def dies_on_second(spec, c):
        calls.append(c)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real(spec, c)
    monkeypatch.setattr(engine, "compute_chunk", dies_on_second)
    with pytest.raises(KeyboardInterrupt):
        run_sweep(spec, out, local=True, progress=False)
    monkeypatch.undo()
    assert not (out / ".sweep" / "complete.json").exists()
    report = verify_store(out)
    assert not report.ok and len(report.pending) + len(report.damaged) == 1
    summary = run_sweep(spec, out, local=True, progress=False)
    assert summary.computed_chunks == 1 and not summary.already_complete
    assert verify_store(out).ok and open_store(out).load().identical(ref)


def test_a_store_without_ledgers_is_read_and_resumed_unchecked(tmp_path):
    """A store written before ledgers (store version 1): its markers are trusted as before."""
    from stridemap.sweeps.store import verify_store
    spec = parse_spec(MAP_SPEC)
    out = tmp_path / "m.zarr"
    run_sweep(spec, out, local=True, progress=False)
    ref = open_store(out).load()
    attrs = json.loads((out / ".zattrs").read_text())
    attrs["store_version"] = 1
    (out / ".zattrs").write_text(json.dumps(attrs))
    for m in (out / ".sweep").glob("chunk-*.json"):
        info = json.loads(m.read_text())
        del info["ledger"]
        m.write_text(json.dumps(info))
    report = verify_store(out)
    assert report.legacy and not report.ok and not report.damage
    assert "cannot be checked" in report.lines()[0]
    assert run_sweep(spec, out, local=True, progress=False).already_complete
    assert open_store(out).load().drop_attrs().identical(ref.drop_attrs())
