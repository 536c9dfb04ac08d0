"""The integrity of a sweep store: a ledger of every finished chunk's files, and its verification.

A sweep store (:mod:`stridemap.sweeps.engine`) is a zarr group (zarr format 2) whose data
variables are chunked along the sweep's axes, one zarr chunk per sweep chunk, plus a metadata
group ``OUT.zarr/.sweep/``. When the client has written a sweep chunk's region of every variable
it writes that chunk's completion marker ``.sweep/chunk-NNNNNN.json`` (atomically: temporary file,
then rename) holding, besides the chunk's statistics, its **ledger**: for every chunk file the
chunk wrote (``"energy/3.0"``: array, then zarr chunk key) its size in bytes and the CRC-32 of its
bytes, as ``[size, crc32]``, or ``null`` for a chunk whose values are all the fill value, which
zarr does not write at all.

The files written when the store is made (zarr metadata, the coordinates, ``.sweep/spec.json``)
have a ledger of their own, ``.sweep/store.json`` (:func:`store_ledger`), written before the new
store is renamed into place; a resume repairs them from a fresh copy (same spec, same bytes).

Verification (:func:`verify_store`) compares the ledgers with the files: a missing, emptied,
truncated, changed or unexpected chunk file, a marker that cannot be read, a ledger without an
entry for one of the chunk's files, and (in a completed store, ``.sweep/complete.json``) a
missing marker are each a :class:`Damage`, named by sweep chunk, array and chunk key. It reads
every finished chunk file once (CRC-32 runs at GB/s) and decompresses nothing.

Why a ledger, and not zarr format 3's ``crc32c`` codec: a codec checks the bytes of a chunk that
is there, but a deleted chunk file reads as the fill value without any error, in both formats;
the ledger catches both, and keeps the stores in the format existing ones have. A store written
before the ledger (``attrs["store_version"]`` 1) has markers without one: they are trusted as
before (read and resumed unchecked), and :func:`verify_store` says it cannot check them
(:attr:`StoreReport.legacy`).

Example
-------
>>> import json, tempfile
>>> from pathlib import Path
>>> d = Path(tempfile.mkdtemp())
>>> (d / "f").write_bytes(b"stride")
6
>>> file_record(d / "f"), file_record(d / "g")
([6, 2321496847], None)
"""
from __future__ import annotations

import contextlib
import json
import math
from collections import Counter
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = ["StoreError", "Damage", "StoreReport", "ChunkLayout", "META_DIR", "LEDGER_VERSION",
           "meta_dir", "marker_path", "complete_path", "store_ledger_path", "store_ledger", "check_store_files", "read_json", "read_complete", "read_layout", "file_record", "chunk_ledger",
           "check_chunk", "verify_store"]

#: Name of the store's metadata group (markers, the spec, the lock).
META_DIR = ".sweep"
#: The first ``attrs["store_version"]`` whose markers carry a ledger.
LEDGER_VERSION = 2


class StoreError(RuntimeError):
    """A store that cannot be used: another spec, locked, not a sweep store, or damaged (the message
    names the array and the chunk)."""


def meta_dir(store) -> Path:
    """The store's metadata group ``OUT.zarr/.sweep``."""
    return Path(store) / META_DIR


def marker_path(store, chunk: int) -> Path:
    """The completion marker (with the ledger) of sweep chunk ``chunk``."""
    return meta_dir(store) / f"chunk-{chunk:06d}.json"


def store_ledger_path(store) -> Path:
    """The ledger of the files written with the store (metadata, coordinates)."""
    return meta_dir(store) / "store.json"


def store_ledger(store) -> dict:
    """:func:`file_record` of every file of a just-made store (relative path → record), except its
    ledgers and its lock: the zarr metadata, the coordinates, ``.sweep/spec.json``."""
    store = Path(store)
    skip = {store_ledger_path(store), meta_dir(store) / "lock"}
    return {str(p.relative_to(store)): file_record(p) for p in sorted(store.rglob("*"))
            if p.is_file() and p not in skip and not p.name.startswith("chunk-") and p.name != "complete.json"}


def complete_path(store) -> Path:
    """The completion record of the whole store, written after its last chunk."""
    return meta_dir(store) / "complete.json"


def read_json(path):
    """The JSON object in ``path``, or None if it is missing or cannot be read as a JSON object."""
    try:
        obj = json.loads(Path(path).read_bytes())
    except (OSError, ValueError):
        return None
    return obj if isinstance(obj, dict) else None


def read_complete(store) -> dict | None:
    """The store's completion record (``complete.json``: failures, failures by error, verdicts,
    outcomes), or None if it is missing or not a readable record (the store is then not complete)."""
    info = read_json(complete_path(store))
    if info is None or not isinstance(info.get("failures"), int) or not all(
            isinstance(info.get(k), dict) for k in ("failures_by_error", "verdicts")):
        return None
    return info


@dataclass(frozen=True)
class ChunkLayout:
    """Where the files of each sweep chunk are: the data arrays (name, zarr dimension separator,
    number of dimensions after the axes, which are never cut) and the chunk grid along the axes
    (chunks per axis; a sweep chunk's id is its C-order index in that grid)."""

    arrays: tuple[tuple[str, str, int], ...]
    grid: tuple[int, ...]

    @property
    def chunks(self) -> int:
        """Number of sweep chunks."""
        return int(np.prod(self.grid, dtype=np.int64))

    def keys(self, chunk: int) -> tuple[str, ...]:
        """The store-relative path of every chunk file of sweep chunk ``chunk``, e.g. ``energy/3.0``
        (zarr format 2: the chunk's grid index joined by the separator; ``0`` for a 0-d chunk).

        >>> ChunkLayout((("energy", ".", 0), ("apex", ".", 1)), (6, 1)).keys(3)
        ('energy/3.0', 'apex/3.0.0')
        """
        index = tuple(int(i) for i in np.unravel_index(chunk, self.grid)) if self.grid else ()
        return tuple(f"{name}/{sep.join(map(str, index + (0,) * trailing)) or '0'}"
                     for name, sep, trailing in self.arrays)


def read_layout(store) -> ChunkLayout:
    """The :class:`ChunkLayout` of a sweep store, from its own metadata: the axes are the first
    ``len(attrs["chunk_shape"])`` dimensions most data arrays share; the data arrays are the arrays over
    those axes that are not themselves coordinates (an array with unreadable metadata is left out: the
    store's ledger reports it). Raises :class:`StoreError` if the root's attributes cannot be read."""
    store = Path(store)
    attrs = read_json(store / ".zattrs")
    try:
        cs = [int(c) for c in attrs["chunk_shape"]]
    except (TypeError, KeyError, ValueError):
        raise StoreError(f"{store}: the sweep metadata (.zattrs) cannot be read; it is not a sweep store, or "
                         f"its metadata is damaged: recompute it into a new store") from None
    found = []
    for sub in sorted(p for p in store.iterdir() if p.is_dir() and not p.name.startswith(".")):
        meta, zattrs = read_json(sub / ".zarray"), read_json(sub / ".zattrs")
        dims = (zattrs or {}).get("_ARRAY_DIMENSIONS")
        if meta is None or not isinstance(meta.get("shape"), list) or not isinstance(dims, list) \
                or len(dims) < len(cs) or sub.name in dims:
            continue    # unreadable, or a coordinate (an axis, state, leg, ...) written with the store
        found.append((sub.name, meta, [str(d) for d in dims]))
    # the axes and the grid most arrays agree on (one array's damaged metadata moves neither)
    axes = Counter(tuple(d[:len(cs)]) for _, _, d in found).most_common(1)
    axes = list(axes[0][0]) if axes else []
    arrays, grids = [], []
    for name, meta, dims in found:
        if dims[:len(cs)] != axes:
            continue
        sep = meta.get("dimension_separator")
        arrays.append((name, sep if sep in (".", "/") else ".", len(dims) - len(axes)))
        with contextlib.suppress(TypeError, ValueError, ZeroDivisionError):
            grids.append(tuple(math.ceil(int(n) / c) for n, c in zip(meta["shape"][:len(cs)], cs)))
    grid = Counter(grids).most_common(1)[0][0] if grids else tuple(1 for _ in cs)
    return ChunkLayout(tuple(arrays), grid)


def file_record(path) -> list | None:
    """``[size, crc32]`` of the file's bytes (zlib's CRC-32), or None if there is no such file."""
    try:
        data = Path(path).read_bytes()
    except FileNotFoundError:
        return None
    return [len(data), zlib.crc32(data)]


def chunk_ledger(store, layout: ChunkLayout, chunk: int) -> dict:
    """The ledger of sweep chunk ``chunk`` as it is on disk now: key → :func:`file_record`."""
    return {k: file_record(Path(store) / k) for k in layout.keys(chunk)}


@dataclass(frozen=True)
class Damage:
    """One problem of a finished sweep chunk: the chunk id, the file (``array/key``, or the marker's
    name) and what is wrong with it."""

    chunk: int
    key: str
    problem: str

    @property
    def array(self) -> str:
        """The array the damaged file belongs to (``.sweep`` for a marker)."""
        return self.key.split("/", 1)[0]

    def line(self) -> str:
        """One line: ``chunk 3: energy/3.0: file missing (ledger: 1234 bytes)``; chunk -1 is the store's
        own metadata and coordinates: ``store metadata: xdot/0: ...``."""
        return f"{'store metadata' if self.chunk < 0 else f'chunk {self.chunk}'}: {self.key}: {self.problem}"


def _compare(key: str, expected, found) -> str | None:
    if expected is not None and (not isinstance(expected, list) or len(expected) != 2):
        return "unreadable ledger entry"
    if expected == found:
        return None
    if expected is None:
        return f"unexpected file ({found[0]} bytes; the ledger records an all-fill chunk, which has no file)"
    if found is None:
        return f"file missing (ledger: {expected[0]} bytes)"
    if found[0] == 0:
        return f"file empty (ledger: {expected[0]} bytes)"
    if found[0] != expected[0]:
        return f"file has {found[0]} bytes, the ledger {expected[0]} (truncated or overwritten)"
    return "checksum mismatch (the bytes changed)"


def check_chunk(store, layout: ChunkLayout, chunk: int, info: dict, *, legacy: bool = False) -> tuple:
    """The :class:`Damage` of finished chunk ``chunk`` whose marker holds ``info`` (empty: intact).

    A marker without a ledger is damage, except in a ``legacy`` store (written before ledgers).
    """
    ledger = info.get("ledger")
    if ledger is None and legacy:
        return ()
    name = marker_path(store, chunk).name
    if not isinstance(ledger, dict):
        return (Damage(chunk, f"{META_DIR}/{name}", "marker has no ledger"),)
    out = []
    keys = layout.keys(chunk)
    for key in keys + tuple(sorted(set(ledger) - set(keys))):   # also the files of an array that has gone
        if key not in ledger:
            out.append(Damage(chunk, key, f"no ledger entry in {META_DIR}/{name}"))
            continue
        if not isinstance(key, str) or ".." in key.split("/") or key.startswith("/"):
            out.append(Damage(chunk, str(key), f"ledger entry outside the store in {META_DIR}/{name}"))
            continue
        problem = _compare(key, ledger[key], file_record(Path(store) / key))
        if problem:
            out.append(Damage(chunk, key, problem))
    return tuple(out)


def check_store_files(store) -> tuple:
    """The :class:`Damage` (chunk -1) of the files written with the store, against ``.sweep/store.json``."""
    store = Path(store)
    ledger = read_json(store_ledger_path(store))
    if ledger is None:
        return (Damage(-1, f"{META_DIR}/store.json", "store ledger missing or unreadable"),)
    out = []
    for key, expected in sorted(ledger.items()):
        if ".." in key.split("/") or key.startswith("/"):
            out.append(Damage(-1, key, "ledger entry outside the store"))
            continue
        problem = _compare(key, expected, file_record(store / key))
        if problem:
            out.append(Damage(-1, key, problem))
    return tuple(out)


@dataclass(frozen=True)
class StoreReport:
    """What :func:`verify_store` found: chunks in the grid, finished and intact chunks, chunks not
    computed yet (no marker, in a store that is not complete), the damage (by chunk), whether the
    store is marked complete and whether it predates ledgers (its markers cannot be checked)."""

    store: str
    chunks: int
    intact: tuple[int, ...]
    pending: tuple[int, ...]
    damage: tuple[Damage, ...]
    complete: bool
    legacy: bool = False

    @property
    def damaged(self) -> tuple[int, ...]:
        """The chunks with damage, sorted (without -1, the store's metadata)."""
        return tuple(sorted({d.chunk for d in self.damage if d.chunk >= 0}))

    @property
    def ok(self) -> bool:
        """Complete, every chunk checked and intact."""
        return self.complete and not self.damage and not self.pending and not self.legacy

    def lines(self) -> list[str]:
        """The report as lines: the verdict first, then one line per damaged file."""
        s = self.store
        if self.ok:
            return [f"{s}: {self.chunks} chunks, all intact"]
        head = []
        if self.damaged:
            head.append(f"{s}: {len(self.damaged)} of {self.chunks} chunks damaged or missing; running the "
                        f"same sweep again (same spec, --store {s}) recomputes them")
        if any(d.chunk < 0 for d in self.damage):
            head.append(f"{s}: the store's metadata or coordinates are damaged; running the same sweep again "
                        f"(same spec, --store {s}) rewrites them")
        if self.pending:
            head.append(f"{s}: {len(self.pending)} of {self.chunks} chunks not computed yet (an interrupted "
                        f"or running sweep; the same sweep command finishes it)")
        if self.legacy:
            head.append(f"{s}: written by an older stridemap without chunk checksums (store version 1): its "
                        f"chunks cannot be checked; run the sweep into a new --store for a checked store")
        if not head:
            head.append(f"{s}: all {self.chunks} chunks intact, but the store is not marked complete; the "
                        f"same sweep command completes it")
        return head + [f"{s}: {d.line()}" for d in self.damage]


def verify_store(store) -> StoreReport:
    """Check every finished chunk of a sweep store against its ledger (nothing is computed or written).

    A chunk with a readable marker is checked (:func:`check_chunk`); a chunk with an unreadable
    marker is damaged; a chunk without a marker is pending, or damaged if the store is complete.
    Raises :class:`StoreError` if ``store`` is not a sweep store.
    """
    store = Path(store)
    if not store.exists():
        raise StoreError(f"{store} does not exist")
    if not meta_dir(store).is_dir():
        raise StoreError(f"{store} is not a stridemap sweep store (no {META_DIR}/ directory)")
    layout = read_layout(store)
    attrs = read_json(store / ".zattrs") or {}
    legacy = int(attrs.get("store_version", 1)) < LEDGER_VERSION
    complete = read_complete(store) is not None    # an unreadable record: not complete
    intact, pending = [], []
    damage = [] if legacy else list(check_store_files(store))
    for c in range(layout.chunks):
        path = marker_path(store, c)
        if not path.exists():
            if complete:
                damage.append(Damage(c, f"{META_DIR}/{path.name}", "marker missing in a complete store"))
            else:
                pending.append(c)
            continue
        info = read_json(path)
        found = (Damage(c, f"{META_DIR}/{path.name}", "marker unreadable"),) if info is None else \
            check_chunk(store, layout, c, info, legacy=legacy)
        if found:
            damage.extend(found)
        else:
            intact.append(c)
    return StoreReport(str(store), layout.chunks, tuple(intact), tuple(pending), tuple(damage), complete, legacy)
