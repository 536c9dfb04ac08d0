"""Running the chunks of a sweep on a dask cluster, and stopping it quietly.

:func:`run_chunks` submits one dask task per chunk to a running scheduler or to a LocalCluster
it starts and closes. The local cluster's worker processes are started with SIGINT ignored (a
disposition a child process inherits): a Ctrl-C at the terminal, which reaches the whole process
group, interrupts only the client, which then closes the cluster with the dask loggers silenced
(:func:`quiet_loggers` here, :func:`silence_logging` on the workers) — one line, ``interrupted``, on
the command line, instead of the workers' tracebacks. A Ctrl-C while the local cluster starts (a
second or two) is ignored.

Example
-------
>>> import logging
>>> log = logging.getLogger("distributed.scheduler")
>>> with quiet_loggers(("distributed",)):
...     log.disabled
True
>>> log.disabled
False
"""
from __future__ import annotations

import contextlib
import logging

from ..util.signals import sigint_ignored

__all__ = ["run_chunks", "quiet_loggers", "silence_logging", "close_cluster", "DASK_LOGGERS"]


#: The loggers of a dask cluster, silenced while an interrupted or failed sweep closes it.
DASK_LOGGERS = ("distributed", "tornado", "asyncio")


@contextlib.contextmanager
def quiet_loggers(names=DASK_LOGGERS):
    """The loggers ``names`` (and their children) disabled meanwhile; restored afterwards."""
    saved = {n: logging.getLogger(n).disabled for n in names}
    children = [lg for n, lg in logging.Logger.manager.loggerDict.items()
                if isinstance(lg, logging.Logger) and n.split(".")[0] in names]
    saved_children = {lg: lg.disabled for lg in children}
    for n in names:
        logging.getLogger(n).disabled = True
    for lg in children:
        lg.disabled = True
    try:
        yield
    finally:
        for n, d in saved.items():
            logging.getLogger(n).disabled = d
        for lg, d in saved_children.items():
            lg.disabled = d


def run_chunks(compute, spec, chunks, finished, *, scheduler: str | None = None, workers: int = 1):
    """Compute ``compute(spec, c)`` for every chunk ``c`` of ``chunks`` on dask and pass each result to
    ``finished`` (in this thread, in order of completion).

    ``scheduler``: the address of a running scheduler, used unchanged; else a LocalCluster of
    ``workers`` single-threaded worker processes on 127.0.0.1 (no dashboard), started with SIGINT
    ignored, so that they ignore it, and closed at the end. An exception here (KeyboardInterrupt
    included) closes the client and the local cluster with dask's loggers silenced, here and in
    the local workers, and propagates.
    """
    from distributed import Client, LocalCluster, as_completed
    cluster = client = None
    try:
        if scheduler is None:
            with sigint_ignored():      # the workers ignore Ctrl-C: only the client handles it
                cluster = LocalCluster(n_workers=workers, threads_per_worker=1,
                                       processes=True, dashboard_address=None, host="127.0.0.1",
                                       # no dashboard; the scheduler's HTTP routes on a free port
                                       scheduler_kwargs={"dashboard_address": "127.0.0.1:0"})
            client = Client(cluster)
        else:
            client = Client(scheduler)
        key = spec.digest()[:16]
        # the spec (with the generated module of a model that is not built in) goes to every worker
        # once, not with every task
        shared = client.scatter(spec, broadcast=True, hash=False)
        futures = [client.submit(compute, shared, c, key=f"stridemap-sweep-{key}-{c}") for c in chunks]
        for fut in as_completed(futures):
            finished(fut.result())
            fut.release()
    except BaseException:
        # interrupted (or failed): close the cluster without dask's messages about it, here and
        # (a local cluster's, on our stderr) in the workers
        with quiet_loggers(), sigint_ignored():
            if cluster is not None and client is not None:
                with contextlib.suppress(Exception):
                    client.run(silence_logging)
            close_cluster(client, cluster)
        raise
    close_cluster(client, cluster)


def silence_logging():
    """Disable logging in this process (run on the workers of an interrupted local cluster)."""
    logging.disable(logging.CRITICAL)


def close_cluster(client, cluster):
    """Close the client, then the local cluster (None: nothing to close)."""
    try:
        if client is not None:
            client.close()
    finally:
        if cluster is not None:
            cluster.close()
