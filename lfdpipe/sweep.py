"""Resumable sweeps: every result stored as it comes in, and reused only for exactly the same call.

A sweep (``evaluate generalization``'s layout × variant runs, ``evaluate table2``'s trials) is many
independent calls of one function. :func:`run_resumable` runs them through
:func:`lfdpipe.parallel.run_all` (in this process, a local process pool or any executor, e.g. a
Dask cluster's: :mod:`lfdpipe.cluster`) and, with a :class:`ResultStore`, writes each call's result
to its own JSON file the moment it arrives, beside the **identity** of the call: a plain-JSON
document of everything the result depends on (the inputs, their hashes, the code and package
versions: :func:`environment`). A later sweep reuses a stored result only when its identity equals
the new call's exactly; a file that is missing, unreadable, of another schema or of another
identity is run again (and overwritten). So a sweep killed half-way resumes where it stopped, and
gives the same results as one that never stopped.

Stored files (``<name>.json``, written atomically by :func:`lfdpipe.io.write_json`)::

    {"schema": "lfdpipe.sweep-result/1", "identity": {...}, "result": {...}}

Results must be plain JSON. A result is used in the form it has after a JSON round trip (as a
reused one is), so a resumed sweep computes its summary from exactly the values an uninterrupted
one does.
"""

from __future__ import annotations

import functools
import json
import logging
from collections.abc import Callable, Sequence
from concurrent.futures import Executor
from pathlib import Path
from typing import Any

__all__ = ["RESULT_SCHEMA", "ResultStore", "environment", "plain", "run_resumable"]

log = logging.getLogger(__name__)

RESULT_SCHEMA = "lfdpipe.sweep-result/1"


def plain(obj: Any) -> Any:
    """``obj`` after a round trip through canonical JSON (:func:`lfdpipe.io.dumps_json`): tuples become
    lists, keys strings; a NaN or a non-JSON value raises ``ValueError`` / ``TypeError``."""
    from lfdpipe.io import dumps_json

    return json.loads(dumps_json(obj))


def environment(*modules: str, packages: tuple[str, ...] = ("numpy", "mujoco")) -> dict[str, Any]:
    """What the results of code in ``modules`` depend on besides their inputs: the lfdpipe version,
    :func:`lfdpipe.stages.code_hash` of the modules (any edit of the package code they import
    changes it) and the versions of ``packages`` (None when not installed). Computed once per process."""
    return json.loads(_environment(modules, tuple(packages)))


@functools.lru_cache(maxsize=None)
def _environment(modules: tuple[str, ...], packages: tuple[str, ...]) -> str:
    from importlib.metadata import PackageNotFoundError, version

    from lfdpipe import __version__
    from lfdpipe.stages import code_hash

    def installed(name: str) -> str | None:
        try:
            return version(name)
        except PackageNotFoundError:
            return None

    return json.dumps({"lfdpipe": __version__, "code_sha256": code_hash(*modules),
                       "packages": {name: installed(name) for name in packages}})


class ResultStore:
    """A folder of stored results, one ``<name>.json`` per call (see the module docstring).

    Parameters
    ----------
    folder : path
        Where the files go (made when the first one is written).
    fresh : bool
        Ignore what is stored (every call runs; its result overwrites the file).

    Attributes
    ----------
    reused, stale : int
        Results taken from the folder, and stored files that were there but not reused (another
        identity, unreadable), since the store was made.
    """

    def __init__(self, folder: str | Path, fresh: bool = False):
        self.folder = Path(folder)
        self.fresh = fresh
        self.reused = 0
        self.stale = 0

    def path(self, name: str) -> Path:
        return self.folder / f"{name}.json"

    def load(self, name: str, identity: Any) -> Any | None:
        """The result stored under ``name`` when its identity is ``identity`` exactly (compared as
        plain JSON), else None."""
        path = self.path(name)
        if self.fresh or not path.is_file():
            return None
        try:
            doc = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:  # ValueError: not JSON, not UTF-8
            log.warning("%s: not a readable stored result (%s); running it again", path, exc)
            self.stale += 1
            return None
        if not (isinstance(doc, dict) and doc.get("schema") == RESULT_SCHEMA and "result" in doc):
            log.warning("%s: not a %s file; running it again", path, RESULT_SCHEMA)
            self.stale += 1
            return None
        want, have = plain(identity), doc.get("identity")
        if have != want:
            differ = sorted(k for k in want if not isinstance(have, dict) or have.get(k) != want[k]) \
                if isinstance(want, dict) else []
            log.info("%s: stored for another %s; running it again", path, ", ".join(differ) or "identity")
            self.stale += 1
            return None
        self.reused += 1
        return doc["result"]

    def save(self, name: str, identity: Any, result: Any) -> Any:
        """Store ``result`` under ``name`` with ``identity``, atomically; returns ``plain(result)``."""
        from lfdpipe.io import write_json

        doc = plain({"schema": RESULT_SCHEMA, "identity": identity, "result": result})
        write_json(self.path(name), doc)
        return doc["result"]


def run_resumable(fn: Callable[..., Any], calls: Sequence[tuple], *, label: str,
                  store: ResultStore | None = None, keys: Sequence[tuple[str, Any]] | None = None,
                  keep: Callable[[Any], bool] | None = None, jobs: int = 1, executor: Executor | None = None,
                  progress=None, on_result: Callable[[int, Any], None] | None = None,
                  on_error: Callable[[int, BaseException], Any] | None = None) -> list[Any]:
    """:func:`lfdpipe.parallel.run_all` of ``fn`` over ``calls``, reusing and storing results in ``store``.

    Parameters
    ----------
    store : ResultStore, optional
        Without it this is ``run_all`` (nothing read or written).
    keys : sequence of (name, identity)
        Per call: the file name in ``store`` and the call's identity (plain JSON).
    keep : callable, optional
        ``keep(result) -> bool``: whether a result is stored (default: all). One not stored (e.g. an
        error that may be transient) runs again next time.
    on_result : callable, optional
        ``on_result(k, result)`` after call ``k``'s result is stored (in completion order); not called
        for reused results.
    on_error : callable, optional
        As ``run_all``'s: the stand-in result of a call that raised or whose future failed. Stand-ins
        are never stored.
    label, jobs, executor, progress
        As ``run_all``'s; the progress bar counts the calls that run.

    Returns
    -------
    list
        The results in call order; with ``store``, in their plain-JSON form (:func:`plain`).
    """
    from lfdpipe.parallel import run_all

    if store is None:
        return run_all(fn, calls, label=label, jobs=jobs, executor=executor, progress=progress,
                       on_result=on_result, on_error=on_error)
    if keys is None or len(keys) != len(calls):
        raise ValueError("run_resumable: give one (name, identity) key per call with a store")
    results: dict[int, Any] = {}
    pending: list[int] = []
    for k, (name, identity) in enumerate(keys):
        stored = store.load(name, identity)
        if stored is None:
            pending.append(k)
        else:
            results[k] = stored
    if results:
        log.info("%s: %d of %d results reused from %s", label, len(results), len(calls), store.folder)
    stand_ins: set[int] = set()

    def done(j: int, result: Any) -> None:
        k = pending[j]
        if j in stand_ins or (keep is not None and not keep(result)):
            result = plain(result)
        else:
            result = store.save(*keys[k], result)
        results[k] = result
        if on_result is not None:
            on_result(k, result)

    def failed(j: int, exc: BaseException) -> Any:
        stand_ins.add(j)
        return on_error(pending[j], exc)

    run_all(fn, [calls[k] for k in pending], label=label, jobs=jobs, executor=executor, progress=progress,
            on_result=done, on_error=None if on_error is None else failed)
    return [results[k] for k in range(len(calls))]
