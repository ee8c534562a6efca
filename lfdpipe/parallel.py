"""Independent calls of one function, in this process or on an executor, results in call order.

The replay, Table II and the generalisation each run many independent simulations. They all go
through :func:`run_all`: in this process, on a process pool it makes, or on any
:class:`concurrent.futures.Executor` passed in (a Dask ``distributed.Client.get_executor()`` too),
so scaling out changes where the calls run, never what they return.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from concurrent.futures import Executor
from typing import Any

__all__ = ["run_all", "default_jobs"]

#: Environment variable that sets the default number of worker processes of every command (one per
#: core when unset); ``lfdpipe batch`` sets it to 1 in its workers, whose folders are the parallelism.
JOBS_ENV = "LFDPIPE_JOBS"


def default_jobs(n_items: int | None = None) -> int:
    """The default worker processes for ``n_items`` independent items: ``$LFDPIPE_JOBS`` when set (a
    positive integer), else one per core; never more than ``n_items``, never fewer than 1."""
    import os

    value = os.environ.get(JOBS_ENV, "").strip()
    jobs = int(value) if value.isdigit() and int(value) > 0 else (os.cpu_count() or 1)
    return max(1, min(jobs, n_items)) if n_items is not None else max(1, jobs)


def run_all(fn: Callable[..., Any], calls: Sequence[tuple], *, label: str, jobs: int = 1,
            executor: Executor | None = None, progress=None,
            on_result: Callable[[int, Any], None] | None = None,
            on_error: Callable[[int, BaseException], Any] | None = None,
            order: Sequence[int] | None = None) -> list[Any]:
    """``fn(*calls[k])`` for every k; the results in call order.

    Parameters
    ----------
    fn : callable
        A top-level function of picklable arguments (it may run in another process).
    calls : sequence of tuple
        The positional arguments of each call.
    label : str
        The progress bar's label (:mod:`lfdpipe.progress`); one step per call.
    jobs, executor
        ``executor`` when given; else ``jobs`` worker processes (a pool made and shut down here),
        or this process for ``jobs <= 1``.
    on_result : callable, optional
        ``on_result(k, result)`` as each call ends (in completion order).
    on_error : callable, optional
        ``on_error(k, exc) -> result``: the stand-in result of a call that raised or could not be
        submitted; without it the exception propagates.
    order : sequence of int, optional
        The order the calls start in (a permutation of their indices; default: call order), e.g. the
        longest first so that parallel workers finish together. The results stay in call order.
    """
    from concurrent.futures import ProcessPoolExecutor, as_completed

    from lfdpipe.progress import SILENT

    progress = progress or SILENT
    order = list(range(len(calls))) if order is None else [int(k) for k in order]
    if sorted(order) != list(range(len(calls))):
        raise ValueError(f"order must be a permutation of 0..{len(calls) - 1}, got {order}")
    progress.start(label, len(calls))
    results: dict[int, Any] = {}

    def done(k: int, result: Any) -> None:
        results[k] = result
        if on_result is not None:
            on_result(k, result)
        progress.advance()

    def failed(k: int, exc: BaseException) -> None:
        if on_error is None:
            raise exc
        done(k, on_error(k, exc))

    if executor is None and jobs <= 1:
        for k in order:
            try:
                result = fn(*calls[k])
            except Exception as exc:
                failed(k, exc)
            else:
                done(k, result)
        return [results[k] for k in range(len(calls))]
    pool = executor or ProcessPoolExecutor(max_workers=jobs)
    try:
        futures = {}
        for k in order:
            try:
                futures[pool.submit(fn, *calls[k])] = k
            except Exception as exc:  # e.g. a shut-down or broken pool
                failed(k, exc)
        for fut in as_completed(futures):
            try:
                result = fut.result()
            except Exception as exc:
                failed(futures[fut], exc)
            else:
                done(futures[fut], result)
    finally:
        if executor is None:
            pool.shutdown(cancel_futures=True)
    return [results[k] for k in range(len(calls))]
