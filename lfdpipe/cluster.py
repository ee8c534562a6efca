"""A Dask cluster as a :class:`concurrent.futures.Executor` (``--scheduler tcp://HOST:PORT``).

Every command that runs many independent simulations hands them to
:func:`lfdpipe.parallel.run_all`, which takes any executor. :func:`executor_for` turns the address
of a running Dask scheduler into one (``distributed.Client(address).get_executor()``) for the
duration of a ``with`` block, and ``None`` into ``None`` (the caller's local process pool)::

    with executor_for(scheduler) as executor:  # scheduler: "tcp://10.0.0.5:8786" or None
        run_evaluate_generalization(cfg, executor=executor)

:func:`connect` gives the client itself (e.g. for a ``LocalCluster``'s address, or to ask how many
workers there are). Both are small on purpose: the address in, a client or an executor out, the
client closed at the end (which cancels what is still queued). A scheduler that cannot be reached
within ``timeout_s`` (default :data:`CONNECT_TIMEOUT_S`), a malformed address, and a cluster that
cancels the block's tasks (the scheduler was lost) are a :class:`~lfdpipe.errors.ClusterError` of
one line naming the option and the address.

Dask facts that matter here (measured with distributed 2026.11, see also
``/work/shared/dependency-notes.md``):

* ``distributed`` is imported only by these functions (≈ 0.4–1.5 s), so commands that do not use
  a cluster, and ``lfdpipe --help``, do not pay for it.
* Tasks are submitted with ``pure=False``: every call is its own task (no hashing of the arguments,
  no merging of equal calls).
* Importing ``distributed`` sets its loggers' levels (``distributed`` INFO) and, unless the root
  logger already has a handler (as under the CLI, whose records then carry Dask's too), gives them
  a stderr handler of their own. ``quiet=True`` raises them to CRITICAL for the block and restores
  them afterwards (the CLI passes ``quiet=not --verbose``, and its root handler also drops Dask's
  records below CRITICAL, which covers what an in-process scheduler logs after the block): what
  matters reaches the caller through the futures (a lost scheduler, for one, logs a traceback at
  ERROR while it cancels every task, which :func:`executor_for` turns into one ``ClusterError``).
* A failed ``Client(...)`` can leave a half-made client whose ``__del__`` waits twice the timeout
  at exit and prints a traceback: :func:`connect` closes it.
* The workers import the functions they run by module name: they need the same lfdpipe (and
  MuJoCo, numpy) as the client. The simulations hold the GIL, so start workers with one thread
  each (``dask worker ADDRESS --nworkers N --nthreads 1``).
"""

from __future__ import annotations

import contextlib
import logging
from collections.abc import Iterator
from concurrent.futures import Executor
from typing import Any

__all__ = ["CONNECT_TIMEOUT_S", "DASK_LOGGERS", "connect", "dask_client", "executor_for", "quiet_dask_logs"]

log = logging.getLogger(__name__)

#: Seconds to wait for the scheduler to answer before giving up.
CONNECT_TIMEOUT_S = 5.0
#: The loggers ``distributed`` configures at import (its own handlers) and :func:`quiet_dask_logs` quiets.
DASK_LOGGERS = ("distributed", "tornado", "bokeh")


@contextlib.contextmanager
def quiet_dask_logs(level: int = logging.CRITICAL) -> Iterator[None]:
    """Raise Dask's loggers (:data:`DASK_LOGGERS` and every logger below them that has a level of its
    own, such as ``distributed.client``) to at least ``level`` inside the block; restore them after."""
    names = sorted({*DASK_LOGGERS, *(name for name in logging.root.manager.loggerDict
                                     if name.split(".")[0] in DASK_LOGGERS)})
    loggers = [logging.getLogger(name) for name in names]
    before = [lg.level for lg in loggers]
    for lg in loggers:
        if lg.level != logging.NOTSET or lg.name in DASK_LOGGERS:
            lg.setLevel(max(level, lg.level))
    try:
        yield
    finally:
        for lg, lvl in zip(loggers, before):
            lg.setLevel(lvl)


def connect(address: str, *, timeout_s: float = CONNECT_TIMEOUT_S, option: str = "--scheduler") -> Any:
    """A ``distributed.Client`` connected to the scheduler at ``address`` (``tcp://HOST:PORT``; a bare
    ``HOST:PORT`` means tcp). Not made the default Dask scheduler of the process. Close it when done.

    Raises
    ------
    ClusterError
        ``address`` is malformed or nothing answers there within ``timeout_s``; the message names
        ``option`` and the address.
    """
    import distributed
    from distributed.comm import parse_address
    from distributed.comm.registry import get_backend

    from lfdpipe.errors import ClusterError

    where = f"{option} {address}"
    try:
        scheme, location = parse_address(address)
        backend = get_backend(scheme)  # an unknown scheme would otherwise fail only after a long wait
        try:
            backend.get_address_host_port(location)  # the port is there and a number
        except NotImplementedError:  # inproc:// has no host and port
            pass
    except (ValueError, TypeError) as exc:
        raise ClusterError(None, f"{where}: not a Dask scheduler address ({exc}); expected tcp://HOST:PORT") from None
    try:
        client = distributed.Client(address, timeout=timeout_s, set_as_default=False)
    except Exception as exc:
        _close_half_made(exc)
        if isinstance(exc, (OSError, TimeoutError)):
            raise ClusterError(None, f"{where}: no Dask scheduler answered within {timeout_s:g} s") from None
        reason = " ".join(f"{type(exc).__name__}: {exc}".split())  # e.g. something that is not a Dask scheduler
        raise ClusterError(None, f"{where}: cannot connect to a Dask scheduler ({reason[:200]})") from None
    workers = len(client.scheduler_info().get("workers", {}))
    log.info("connected to the Dask scheduler at %s (%d worker(s))", address, workers)
    if not workers:
        log.warning("the Dask scheduler at %s has no workers yet: the runs wait until some join", address)
    return client


def _close_half_made(exc: BaseException) -> None:
    """Close the client a failed ``Client(...)`` left behind. On most failures other than a timeout its
    constructor leaves it "connecting"; garbage-collected at exit, it would then wait twice the
    timeout in ``Client.__del__`` and print a traceback."""
    import distributed

    tb = exc.__traceback__
    while tb is not None:
        client = tb.tb_frame.f_locals.get("self")
        if isinstance(client, distributed.Client):
            with contextlib.suppress(Exception):
                client.close(timeout=2)
            return
        tb = tb.tb_next


@contextlib.contextmanager
def executor_for(scheduler: str | None, *, timeout_s: float = CONNECT_TIMEOUT_S, option: str = "--scheduler",
                 quiet: bool = True) -> Iterator[Executor | None]:
    """An executor on the Dask scheduler at ``scheduler`` for the block, or ``None`` for ``None``.

    ``quiet``: Dask's own log lines are silenced inside the block (:func:`quiet_dask_logs`). The
    client is closed when the block ends, also on an error or an interrupt (the scheduler then drops
    the tasks still queued).

    Raises
    ------
    ClusterError
        As :func:`connect`; also when a task's future is cancelled by the cluster inside the block (a
        ``concurrent.futures.CancelledError`` escaping it: the scheduler was lost or shut down).
    """
    if scheduler is None:
        yield None
        return
    import distributed  # noqa: F401  (first: its import sets its loggers' levels, which quiet_dask_logs then raises)

    from concurrent.futures import CancelledError

    from lfdpipe.errors import ClusterError

    with quiet_dask_logs() if quiet else contextlib.nullcontext():
        client = connect(scheduler, timeout_s=timeout_s, option=option)
        try:
            yield client.get_executor(pure=False)
        except CancelledError:
            raise ClusterError(None, f"{option} {scheduler}: the Dask cluster cancelled the tasks (the scheduler"
                                     " was lost or shut down)") from None
        finally:
            client.close()


# The local workers run GIL-bound Python stages; the worker's statistical profiler samples the task
# thread's stack every 10 ms and its event loop checks its health every 20 ms, both in the same
# process. The nanny also starts each worker with MALLOC_TRIM_THRESHOLD_=65536, which makes glibc hand
# freed memory back to the system at once: the stages' many large, short-lived numpy arrays then pay
# fresh page faults on every allocation (a folder task ran 12 % slower, in a worker or in a plain
# process with the variable set). The local workers keep the single-threaded BLAS of Dask's default
# and glibc's own trimming (reports/bench/batch.md measures the difference). A remote cluster keeps its
# own config.
LOCAL_WORKER_SETTINGS = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "200ms",
    "distributed.nanny.pre-spawn-environ": {"OMP_NUM_THREADS": 1, "MKL_NUM_THREADS": 1, "OPENBLAS_NUM_THREADS": 1},
}


@contextlib.contextmanager
def dask_client(address: str | None = None, n_workers: int | None = None, verbose: bool = False,
                timeout_s: float = CONNECT_TIMEOUT_S) -> Iterator[Any]:
    """A ``distributed.Client`` for the block (``lfdpipe batch``): of the scheduler at ``address``
    (:func:`connect`), or of a ``LocalCluster`` of ``n_workers`` single-threaded worker processes
    (default: one per core) made for the block and shut down after it. The local workers are not
    daemonic, so a stage may still start a process pool inside one. Dask's log lines are silenced
    unless ``verbose``.

    Raises
    ------
    ClusterError
        As :func:`connect`.
    """
    import dask
    import distributed

    settings = {"distributed.worker.daemon": False, "logging": {"distributed": "info" if verbose else "critical"},
                **LOCAL_WORKER_SETTINGS}
    with dask.config.set(settings), (contextlib.nullcontext() if verbose else quiet_dask_logs()):
        if address:
            client = connect(address, timeout_s=timeout_s)
            with client:
                yield client
            return
        with distributed.LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True,
                                      dashboard_address=None,
                                      silence_logs=logging.INFO if verbose else logging.CRITICAL) as cluster, \
                distributed.Client(cluster, set_as_default=False) as client:
            yield client
