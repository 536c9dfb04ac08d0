"""Damaged sweep stores: ``stridemap sweep --verify`` names the damage, a resume recomputes it, reading
names the array and the chunk.

One small finished store (a SLIP ``map`` sweep: 30 cells in 6 chunks of 5) is computed once per module;
every case damages a copy. The table rows are (damage, command line, exit status, regex of the
message); the library rows are (damage, call, exception, regex). A property-based search (hypothesis)
applies random damage and checks that ``--verify`` never calls a store intact whose data differ and
that a resume always ends with a store equal to the undamaged one.

The search runs ``STRIDEMAP_HYPOTHESIS_EXAMPLES`` examples (default 12, about ten seconds); for a longer
search: ``STRIDEMAP_HYPOTHESIS_EXAMPLES=2000 pytest tests/hostile/test_store_damage.py -k random``.
"""
from __future__ import annotations

import contextlib
import io
import json
import os
import re
import shutil
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from stridemap.cli.app import main
from stridemap.sweeps.engine import StoreError, open_store, run_sweep
from stridemap.sweeps.spec import parse_spec
from stridemap.sweeps.store import marker_path, verify_store

SPEC = """\
model = "slip"
task = "map"
[fixed]
y = 1.0
[axes]
xdot = [3.0, 4.0, 5.0, 6.0, 7.0, 8.0]
touchdown_angle_deg = [10, 20, 25, 30, 35]
[options]
chunk_cells = 5
"""
EXAMPLES = int(os.environ.get("STRIDEMAP_HYPOTHESIS_EXAMPLES", "12"))
KEY = "energy/2.0"      # a chunk file of chunk 2 (its cells all have an energy, so the file exists)


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    """(spec file, the finished store, its data) — the undamaged reference, never modified."""
    root = tmp_path_factory.mktemp("finished")
    spec_file = root / "slip.toml"
    spec_file.write_text(SPEC)
    store = root / "ref.zarr"
    run_sweep(parse_spec(SPEC), store, local=True, progress=False)
    assert (store / KEY).stat().st_size > 0
    return spec_file, store, open_store(store).load()


def _copy(store: Path, root: Path) -> Path:
    out = root / "s.zarr"
    shutil.copytree(store, out)
    return out


def _edit_marker(store, chunk, edit):
    p = marker_path(store, chunk)
    info = json.loads(p.read_text())
    edit(info)
    p.write_text(json.dumps(info))


# -- the damage of the table rows -------------------------------------------------------------------
def intact(s):
    pass


def delete_chunk(s):
    (s / KEY).unlink()


def empty_chunk(s):
    (s / KEY).write_bytes(b"")


def empty_chunk_not_complete(s):
    empty_chunk(s)
    (s / ".sweep" / "complete.json").unlink()


def truncate_chunk(s):
    p = s / KEY
    p.write_bytes(p.read_bytes()[:7])


def flip_byte(s):
    p = s / KEY
    b = bytearray(p.read_bytes())
    b[-1] ^= 0x10
    p.write_bytes(bytes(b))


def remove_marker(s):
    marker_path(s, 2).unlink()


def remove_marker_and_record(s):
    remove_marker(s)
    (s / ".sweep" / "complete.json").unlink()


def remove_ledger_entry(s):
    _edit_marker(s, 2, lambda info: info["ledger"].pop(KEY))


def remove_ledger(s):
    _edit_marker(s, 2, lambda info: info.pop("ledger"))


def garbage_marker(s):
    marker_path(s, 2).write_bytes(b"\x00{not json")


def garbage_record(s):
    (s / ".sweep" / "complete.json").write_text("[1, 2")


def unexpected_file(s):
    # residual is NaN in every cell of a map sweep: zarr writes no file for it, the ledger says null
    (s / "residual" / "2.0").write_bytes((s / KEY).read_bytes())


def older_store(s):
    p = s / ".zattrs"
    attrs = json.loads(p.read_text())
    attrs["store_version"] = 1
    p.write_text(json.dumps(attrs))


def delete_array(s):
    shutil.rmtree(s / "energy")


VERIFY = [
    (intact, 0, r"^STORE: 6 chunks, all intact$"),
    (delete_chunk, 1, r"1 of 6 chunks damaged or missing.*\nSTORE: chunk 2: energy/2\.0: file missing \(ledger: \d+ bytes\)"),
    (empty_chunk, 1, r"chunk 2: energy/2\.0: file empty \(ledger: \d+ bytes\)"),
    (truncate_chunk, 1, r"chunk 2: energy/2\.0: file has 7 bytes, the ledger \d+ \(truncated or overwritten\)"),
    (flip_byte, 1, r"chunk 2: energy/2\.0: checksum mismatch"),
    (remove_marker, 1, r"chunk 2: \.sweep/chunk-000002\.json: marker missing in a complete store"),
    (remove_marker_and_record, 1, r"1 of 6 chunks not computed yet"),
    (remove_ledger_entry, 1, r"chunk 2: energy/2\.0: no ledger entry in \.sweep/chunk-000002\.json"),
    (remove_ledger, 1, r"chunk 2: \.sweep/chunk-000002\.json: marker has no ledger"),
    (garbage_marker, 1, r"chunk 2: \.sweep/chunk-000002\.json: marker unreadable"),
    (garbage_record, 1, r"all 6 chunks intact, but the store is not marked complete"),
    (unexpected_file, 1, r"chunk 2: residual/2\.0: unexpected file"),
    (older_store, 1, r"older stridemap without chunk checksums \(store version 1\)"),
]


def _run(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    return code, out.getvalue(), err.getvalue()


@pytest.mark.parametrize("damage, code, pattern", VERIFY, ids=[r[0].__name__ for r in VERIFY])
def test_verify_reports_the_damage(finished, tmp_path, damage, code, pattern):
    _, ref, _ = finished
    s = _copy(ref, tmp_path)
    damage(s)
    rc, out, err = _run(["sweep", "--verify", str(s)])
    assert "Traceback" not in err and rc == code, (out, err)
    assert re.search(pattern.replace("STORE", re.escape(str(s))), out, re.M), out


USAGE = [
    (["sweep", "--verify", "NOWHERE"], r"^error: .*NOWHERE does not exist$"),
    (["sweep", "--verify", "TMP"], r"^error: .*TMP is not a stridemap sweep store \(no \.sweep/ directory\)$"),
    (["sweep", "--verify", "STORE", "--store", "x.zarr"], r"--verify checks a store without computing: give it "
                                                          r"alone, without --store$"),
    (["sweep", "SPEC", "--verify", "STORE"], r"give it alone, without SPEC$"),
    (["sweep", "--verify", "STORE", "--workers", "2"], r"without --workers$"),
    (["sweep", "SPEC"], r"--store OUT\.zarr is required"),
    (["sweep", "--store", "x.zarr"], r"give the sweep spec"),
]


@pytest.mark.parametrize("argv, pattern", USAGE, ids=[" ".join(r[0][1:]) for r in USAGE])
def test_verify_usage_errors_are_one_line(finished, tmp_path, argv, pattern):
    spec_file, ref, _ = finished
    subs = {"NOWHERE": str(tmp_path / "nowhere.zarr"), "TMP": str(tmp_path), "STORE": str(ref),
            "SPEC": str(spec_file)}
    rc, out, err = _run([subs.get(a, a) for a in argv])
    assert rc == 2 and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1
    pattern = pattern.replace("NOWHERE", re.escape(subs["NOWHERE"])).replace("TMP", re.escape(subs["TMP"]))
    assert re.search(pattern, err.strip()), err


#: the cases as reported: a resume through the command line (a LocalCluster of one worker)
RESUME = [
    (delete_chunk, 0, r"1 chunks computed, 5 already done, .*, 5 cells redone \(1 damaged or missing chunks\)"),
    (empty_chunk_not_complete, 0, r"1 chunks computed, 5 already done, .*, 5 cells redone \(1 damaged or missing"),
    (remove_marker, 0, r"1 chunks computed, 5 already done, .*, 5 cells redone"),
]


@pytest.mark.parametrize("damage, code, pattern", RESUME, ids=[r[0].__name__ for r in RESUME])
def test_resume_through_the_cli_recomputes_the_damage(finished, tmp_path, damage, code, pattern):
    spec_file, ref, data = finished
    s = _copy(ref, tmp_path)
    damage(s)
    rc, out, err = _run(["sweep", str(spec_file), "--store", str(s), "--workers", "1", "--quiet"])
    assert rc == code and "Traceback" not in err, err
    assert re.search(pattern, out), out
    assert verify_store(s).ok and open_store(s).load().identical(data)
    rc, out, _ = _run(["sweep", str(spec_file), "--store", str(s), "--workers", "1", "--quiet"])
    assert rc == 0 and "already complete, nothing recomputed" in out and "redone" not in out


LIBRARY = [
    (empty_chunk, lambda s: open_store(s), StoreError,
     r"damaged sweep store: array energy, chunk 2: energy/2\.0: file empty .*stridemap sweep --verify"),
    (delete_chunk, lambda s: open_store(s), StoreError, r"array energy, chunk 2: energy/2\.0: file missing"),
    (garbage_marker, lambda s: open_store(s), StoreError, r"array \.sweep, chunk 2: .*marker unreadable"),
    (delete_array, lambda s: open_store(s), StoreError, r"array energy, store metadata: energy/\.zarray: file missing"),
    (lambda s: (older_store(s), delete_array(s)), lambda s: run_sweep(parse_spec(SPEC), s, local=True, progress=False),
     StoreError, r"the arrays energy are missing \(deleted\?\); the store cannot be resumed"),
]


@pytest.mark.parametrize("damage, call, exc, pattern", LIBRARY,
                         ids=["empty_chunk", "delete_chunk", "garbage_marker", "delete_array", "older_store_delete_array"])
def test_library_names_the_damaged_array_and_chunk(finished, tmp_path, damage, call, exc, pattern):
    _, ref, _ = finished
    s = _copy(ref, tmp_path)
    damage(s)
    with pytest.raises(exc, match=pattern):
        call(s)


@pytest.mark.parametrize("damage", [delete_array, lambda s: (s / "xdot" / "0").unlink(),
                                    lambda s: (s / "apex" / ".zarray").write_text("{}"),
                                    lambda s: (s / ".sweep" / "store.json").unlink(),
                                    lambda s: (s / "error_code" / ".zattrs").write_bytes(b"")],
                         ids=["delete_array", "delete_coordinate", "garbage_zarray", "delete_store_ledger",
                              "empty_zattrs"])
def test_resume_rewrites_damaged_metadata_and_coordinates(finished, tmp_path, damage):
    _, ref, data = finished
    s = _copy(ref, tmp_path)
    damage(s)
    report = verify_store(s)
    assert any(d.chunk < 0 for d in report.damage) and "metadata or coordinates are damaged" in "\n".join(
        report.lines())
    run_sweep(parse_spec(SPEC), s, local=True, progress=False)
    assert verify_store(s).ok and open_store(s).load().identical(data)


def test_open_store_without_verification_reads_the_undamaged_store(finished):
    _, ref, data = finished
    assert open_store(ref, verify=False).load().identical(data)


# -- random damage ------------------------------------------------------------------------------------
def _arrays(store) -> dict:
    """Every array of the store read with zarr (faster than xarray for the search), and the attributes."""
    import zarr
    g = zarr.open_group(str(store), mode="r", zarr_format=2)
    return {"attrs": dict(g.attrs), **{k: a[...] for k, a in g.arrays()}}


def _equal(a: dict, b: dict) -> bool:
    return a.keys() == b.keys() and a["attrs"] == b["attrs"] and all(
        k == "attrs" or (a[k].dtype == b[k].dtype and np.array_equal(a[k], b[k], equal_nan=a[k].dtype.kind == "f"))
        for k in a)


@pytest.fixture(scope="module")
def reference_arrays(finished):
    return _arrays(finished[1])


KINDS = ("delete", "empty", "truncate", "flip", "ledger_entry", "garbage_append")


def info_ok(b: bytes) -> bool:
    try:
        return isinstance(json.loads(b), dict)
    except ValueError:
        return False


def _damage(s: Path, data) -> None:
    files = sorted(str(p.relative_to(s)) for p in s.rglob("*") if p.is_file()
                   and p.name != "lock" and p.parent != s)    # all but the root's metadata (which names the spec)
    for _ in range(data.draw(st.integers(1, 2), label="damages")):
        rel = data.draw(st.sampled_from(files), label="file")
        kind = data.draw(st.sampled_from(KINDS), label="kind")
        p = s / rel
        if not p.exists():
            continue
        b = p.read_bytes()
        if kind == "delete":
            p.unlink()
        elif kind == "empty":
            p.write_bytes(b"")
        elif kind == "truncate" and b:
            p.write_bytes(b[:data.draw(st.integers(0, len(b) - 1), label="length")])
        elif kind == "flip" and b:
            i = data.draw(st.integers(0, len(b) - 1), label="offset")
            bit = data.draw(st.sampled_from([1, 2, 4, 8, 16, 32, 64, 128]), label="bit")
            p.write_bytes(b[:i] + bytes([b[i] ^ bit]) + b[i + 1:])
        elif kind == "ledger_entry" and rel.startswith(".sweep/chunk-") and info_ok(b):
            info = json.loads(b)
            if info.get("ledger"):
                info["ledger"].pop(data.draw(st.sampled_from(sorted(info["ledger"])), label="entry"))
                p.write_text(json.dumps(info))
        elif kind == "garbage_append":
            p.write_bytes(b + b"\x00garbage")


@settings(derandomize=True, max_examples=EXAMPLES, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(data=st.data())
def test_random_damage_is_reported_and_repaired(finished, reference_arrays, data):
    """Random damage (1-2 of: delete, empty, truncate, flip a bit, drop a ledger entry, append bytes;
    on any file but the root's ``.zattrs``/``.zgroup`` and the lock: chunk files, coordinates, array
    metadata, markers, the ledgers, the completion record): ``--verify`` reports it, or the data are
    equal; a resume always ends with a verified store equal to the undamaged one."""
    spec_file, ref, want = finished
    with tempfile.TemporaryDirectory() as root:
        s = _copy(ref, Path(root))
        _damage(s, data)
        report = verify_store(s)
        if report.ok:
            assert _equal(_arrays(s), reference_arrays), "verified intact, but the data differ"
        rc, out, err = _run(["sweep", "--verify", str(s)])
        assert rc == (0 if report.ok else 1) and "Traceback" not in err
        summary = run_sweep(parse_spec(SPEC), s, local=True, progress=False)
        assert verify_store(s).ok
        assert _equal(_arrays(s), reference_arrays)
        assert summary.already_complete == report.ok
        assert summary.failures == int((want.error_code > 0).sum())
