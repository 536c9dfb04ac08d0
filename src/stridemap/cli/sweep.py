"""``stridemap sweep SPEC.toml --store OUT.zarr``: run, or resume, a parameter sweep
(:mod:`stridemap.sweeps.spec` for the spec, :mod:`stridemap.sweeps.engine` for the run) in this
process (a small sweep, or ``--workers 1``), on a local dask cluster or on a running scheduler,
into a zarr store; prints the sweep's summary. The spec's model is any MODEL of the other commands:
a registered name or the path of a template file or of a generated module, relative to the spec's
directory (:mod:`stridemap.sweeps.model`); the workers get its generated module with the spec. A store
that cannot be used for the sweep (another spec, locked, not a sweep store), a spec beyond its
bounds (:mod:`stridemap.sweeps.limits`: cells, store and worker bytes, ``--workers``, a family's
points and step; raised in the spec's ``[limits]``) or ``--workers`` with ``--scheduler`` is one
line on stderr and exit status 2, before any store is made or any cluster started. Ctrl-C is one
line (``interrupted``) and exit status 130; the chunks finished before it are kept and the same
command resumes the store. With stderr closed (``2>&-``) the sweep runs without a progress bar.

``stridemap sweep --verify OUT.zarr`` checks a store without computing anything: every finished
chunk's files against the ledger in its marker (:mod:`stridemap.sweeps.store`). Exit status 0 and
``OUT.zarr: N chunks, all intact`` for a complete, intact store; 1 and one line per damaged or
missing file (chunk, array/chunk key, what is wrong) for a damaged, unfinished or unverifiable
(older) store; 2 if it is not a sweep store. Running the same sweep again recomputes the damage.

Example
-------
A spec that names an unknown parameter is refused in one line, before any store is made:

>>> import os, tempfile
>>> from stridemap.cli import main
>>> d = tempfile.mkdtemp()
>>> spec = os.path.join(d, "bad.toml")
>>> _ = open(spec, "w").write('model = "slip"\\ntask = "map"\\n[axes]\\nk_z = [1, 2]\\n')
>>> main(["sweep", spec, "--store", os.path.join(d, "out.zarr")])   # doctest: +ELLIPSIS
2
>>> os.path.exists(os.path.join(d, "out.zarr"))
False
"""
from __future__ import annotations

import argparse

from .parsing import UsageError

__all__ = ["add_parser", "cmd_sweep", "cmd_verify"]


def add_parser(sub, common):
    """Add ``sweep`` to the subparsers ``sub`` (it takes no model: ``common`` is not used)."""
    pw = sub.add_parser("sweep", help="run or resume a parameter sweep (dask) into a zarr store",
                        epilog="examples:\n  stridemap sweep examples/specs/slip_speeds.toml --store slip_speeds.zarr\n"
                               "  stridemap sweep docs/studies/atlas.toml --store atlas.zarr --workers 2   # minutes",
                        formatter_class=argparse.RawDescriptionHelpFormatter)
    pw.add_argument("spec", nargs="?", help="sweep spec (TOML; see stridemap.sweeps.spec)")
    pw.add_argument("--store", metavar="OUT.zarr", help="zarr store (created, or resumed; required)")
    pw.add_argument("--scheduler", metavar="ADDRESS", help="use a running dask scheduler (tcp://host:port)")
    from ..sweeps.limits import WORKERS_PER_CPU
    pw.add_argument("--workers", type=int, help=f"worker processes (default: usable cores; a small sweep, and "
                    f"--workers 1, run in this process without a cluster; more than one is a local dask "
                    f"cluster, at most {WORKERS_PER_CPU} per CPU unless the spec's [limits] max_workers says "
                    f"otherwise)")
    pw.add_argument("--quiet", action="store_true", help="no progress bar")
    pw.add_argument("--verify", metavar="STORE", help="check STORE's finished chunks against their checksums, "
                    "compute nothing: exit 0 if complete and intact, 1 with one line per damaged or missing "
                    "chunk file, 2 if not a sweep store (give it alone, without SPEC or --store)")
    pw.set_defaults(func=cmd_sweep, model=None)


def cmd_sweep(args):
    """``stridemap sweep SPEC.toml --store OUT.zarr``: a parameter sweep (stridemap.sweeps.engine)."""
    from ..sweeps.engine import StoreError, run_sweep
    from ..sweeps.spec import load_spec
    if args.verify is not None:
        return cmd_verify(args)
    if args.store is None:
        raise UsageError("--store OUT.zarr is required (the zarr store to create or resume; "
                         "--verify STORE checks a store)")
    if args.spec is None:
        raise UsageError("give the sweep spec: stridemap sweep SPEC.toml --store OUT.zarr")
    spec = load_spec(args.spec)
    if args.workers is not None and args.workers < 1:
        raise UsageError(f"--workers must be >= 1, got {args.workers}")
    try:
        summary = run_sweep(spec, args.store, scheduler=args.scheduler, workers=args.workers,
                            progress=not args.quiet)
    except StoreError as exc:
        raise UsageError(str(exc)) from None
    print(summary.text())
    return 0


def cmd_verify(args):
    """``stridemap sweep --verify STORE``: check a sweep store's chunks (stridemap.sweeps.store), compute
    nothing; exit 0 if complete and intact, 1 otherwise, 2 if ``STORE`` is not a sweep store."""
    from ..sweeps.store import StoreError, verify_store
    for name, value in (("SPEC", args.spec), ("--store", args.store), ("--scheduler", args.scheduler),
                        ("--workers", args.workers)):
        if value is not None:
            raise UsageError(f"--verify checks a store without computing: give it alone, without {name}")
    try:
        report = verify_store(args.verify)
    except StoreError as exc:
        raise UsageError(str(exc)) from None
    print("\n".join(report.lines()))
    return 0 if report.ok else 1
