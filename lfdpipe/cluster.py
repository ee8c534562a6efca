"""Dask for ``lfdpipe batch`` (and the sweeps): a client of an existing cluster, or of a local one.

The same code path runs on the local cores and on a lab's cluster: without an address a
``distributed.LocalCluster`` of ``n_workers`` processes (one thread each: the stages are CPU-bound
and some hold the GIL) is started for the call and shut down after it; with ``tcp://HOST:PORT`` the
work goes to that cluster's scheduler. The local workers are not daemonic, so a stage may still
start its own process pool inside one (the simulator's stages do). Dask's own logging is kept to
errors unless ``verbose``.
"""

from __future__ import annotations

import contextlib
import logging
from collections.abc import Iterator

__all__ = ["dask_client"]


@contextlib.contextmanager
def dask_client(address: str | None = None, n_workers: int | None = None, verbose: bool = False,
                timeout_s: float = 10.0) -> Iterator["distributed.Client"]:  # noqa: F821
    """A ``distributed.Client``: of the scheduler at ``address``, or of a ``LocalCluster`` of
    ``n_workers`` single-threaded worker processes (default: one per core) made for the block.

    Raises ``OSError`` when ``address`` cannot be reached within ``timeout_s`` seconds.
    """
    import dask
    from distributed import Client, LocalCluster

    level = "info" if verbose else "error"
    for name in ("distributed", "tornado", "asyncio"):
        logging.getLogger(name).setLevel(logging.INFO if verbose else logging.ERROR)
    settings = {"logging": {"distributed": level, "distributed.worker": level, "distributed.nanny": level},
                "distributed.worker.daemon": False, "distributed.comm.timeouts.connect": f"{timeout_s}s"}
    with dask.config.set(settings):
        if address:
            try:
                client = Client(address, timeout=f"{timeout_s}s")
            except (OSError, TimeoutError) as exc:
                raise OSError(str(exc).splitlines()[0] if str(exc) else type(exc).__name__) from None
            with client:
                yield client
            return
        with LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True, dashboard_address=None,
                          silence_logs=logging.INFO if verbose else logging.ERROR) as cluster, Client(cluster) as client:
            yield client
