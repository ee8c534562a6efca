"""Ingest stage: recordings (MCAP, CSV) → a dataset of contract Parquet demos.

Functional core: :func:`ingest_file` reads one recording and returns a
:class:`~lfdpipe.records.Demo` (a :class:`~lfdpipe.records.MultiArmDemo` for a pipeline with
``[ingest.arms.<name>]``). :func:`ingest_files` runs it over a batch in
parallel processes, each worker writing its own demo atomically, so one bad
file never loses the others' results; it returns an :class:`IngestReport`.
:func:`run_ingest` is the stage: it finds the pipeline's recordings and ingests them.

The dataset folder is owned by ingest: after a run it holds exactly the demos
of that run (Parquet files left by an earlier run that this run did not write
are removed) and ``ingest_report.json``.
"""

from __future__ import annotations

import fnmatch
import logging
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable

from lfdpipe import __version__
from lfdpipe.config import IngestConfig
from lfdpipe.errors import ConfigError, InputError
from lfdpipe.records import Demo, MultiArmDemo

log = logging.getLogger(__name__)

RECORDING_SUFFIXES = (".mcap", ".csv")
REPORT_NAME = "ingest_report.json"
REPORT_SCHEMA = "lfdpipe.ingest_report/1"
# Appended to the error of an MCAP ingest without a wrench topic: how to declare a position-only recording.
WRENCH_HINT = ("; if the recordings have no force/torque sensor, declare them position-only with"
               " [ingest.ee] force = false")


def ingest_file(path: str | Path, cfg: IngestConfig, recover: bool = False,
                demo_id: str | None = None) -> Demo | MultiArmDemo:
    """Read one recording and put it on the uniform clock: a :class:`Demo`, or a :class:`MultiArmDemo` when the
    pipeline has several arms (``[ingest.arms.<name>]``, ``cfg.arms``).

    Parameters
    ----------
    path : str or Path
        An ``.mcap`` or ``.csv`` recording.
    cfg : IngestConfig
    recover : bool
        Ingest the complete chunks of a truncated MCAP (marked partial) instead of rejecting it.
    demo_id : str, optional
        Defaults to the file stem.

    Raises
    ------
    InputError
        One line naming the file and what is wrong with it.
    """
    from lfdpipe.io import sha256_file
    from lfdpipe.ingest.assemble import build_demo

    path = Path(path)
    if not path.is_file():
        raise InputError(path, "no such file")
    suffix = path.suffix.lower()
    if suffix == ".mcap":
        from lfdpipe.ingest.mcap_source import read_mcap

        recording = read_mcap(path, cfg, recover=recover)
    elif suffix == ".csv":
        from lfdpipe.ingest.csv_source import read_csv

        recording = read_csv(path, cfg)
    else:
        raise InputError(path, f"unsupported file type {path.suffix!r} (expected .mcap or .csv)")
    source = {"path": str(path.resolve()), "sha256": sha256_file(path), "size_bytes": path.stat().st_size}
    return build_demo(recording, cfg, demo_id or path.stem, source)


@dataclass(frozen=True)
class FileResult:
    """Outcome of one input file (a row of ``ingest_report.json``)."""

    path: str
    demo_id: str
    status: str  # "ok", "partial" or "rejected"
    reason: str | None = None
    output: str | None = None
    format: str | None = None
    n_samples: int | None = None
    duration_s: float | None = None
    gaps_filled: int | None = None
    streams: dict[str, Any] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return self.status != "rejected"

    def to_dict(self) -> dict[str, Any]:
        return {k: getattr(self, k) for k in ("path", "demo_id", "status", "reason", "output", "format",
                                               "n_samples", "duration_s", "gaps_filled", "streams")}


@dataclass(frozen=True)
class IngestReport:
    """Outcome of a batch, in input order."""

    out_dir: str
    rate_hz: float
    results: tuple[FileResult, ...]
    removed_stale: tuple[str, ...] = ()

    @property
    def n_rejected(self) -> int:
        return sum(not r.ok for r in self.results)

    def to_dict(self) -> dict[str, Any]:
        counts = {s: sum(r.status == s for r in self.results) for s in ("ok", "partial", "rejected")}
        return {
            "schema": REPORT_SCHEMA,
            "lfdpipe_version": __version__,
            "out_dir": self.out_dir,
            "rate_hz": self.rate_hz,
            "summary": {"inputs": len(self.results), **counts},
            "removed_stale": list(self.removed_stale),
            "inputs": [r.to_dict() for r in self.results],
        }


def _matches(path: Path, root: Path, patterns: Iterable[str]) -> bool:
    rel = path.relative_to(root).as_posix()
    return any(fnmatch.fnmatch(path.name, p) or fnmatch.fnmatch(rel, p) for p in patterns)


def discover(inputs: Iterable[str | Path], include: Iterable[str] = (),
             exclude: Iterable[str] = ()) -> list[Path]:
    """Recordings named by ``inputs``: files as given, folders searched recursively.

    In a folder, ``*.mcap`` and ``*.csv`` files are kept when they match an
    ``include`` pattern (all of them when there is none) and no ``exclude``
    pattern; patterns match the file name or the path relative to the folder.
    Files named explicitly are always kept. The result is sorted within each
    folder and free of repeats.

    Raises
    ------
    InputError
        An input that does not exist, or nothing found at all.
    """
    include, exclude = tuple(include), tuple(exclude)
    found: list[Path] = []
    for item in inputs:
        p = Path(item)
        if p.is_dir():
            for f in sorted(q for q in p.rglob("*") if q.is_file()
                            and q.suffix.lower() in RECORDING_SUFFIXES):
                if (not include or _matches(f, p, include)) and not _matches(f, p, exclude):
                    found.append(f)
        elif p.is_file():
            found.append(p)
        else:
            raise InputError(p, "no such file or folder")
    unique = list(dict.fromkeys(f.resolve() for f in found))
    if not unique:
        where = ", ".join(str(i) for i in inputs)
        raise InputError(where, "no *.mcap or *.csv recordings found")
    return unique


def check_config_for(paths: list[Path], cfg: IngestConfig, config_path: str | Path | None) -> None:
    """Config keys every input of the batch needs; a ConfigError names the pipeline file."""
    from lfdpipe.ingest.streams import end_effectors

    if any(p.suffix.lower() == ".mcap" for p in paths):
        missing, hint = [], ""
        for arm in end_effectors(cfg):
            ee = arm.cfg
            missing += [k for k, v in ((f"{ee.table}.pose_topic", ee.pose_topic),
                                       (f"{ee.table}.wrench_topic", ee.wrench_topic if ee.force else ""))
                        if v is None]
            if not hint and f"{ee.table}.wrench_topic" in missing:
                hint = WRENCH_HINT.replace("[ingest.ee]", f"[{ee.table}]")
        missing += [f"ingest.objects.{o.name}.topic" for o in cfg.objects if o.topic is None]
        if missing:
            raise ConfigError(config_path, f"{', '.join(missing)} not set (needed for MCAP recordings){hint}")


def _process(path: Path, demo_id: str, cfg: IngestConfig, out_dir: Path, recover: bool) -> FileResult:
    """Worker: ingest one file and write its demo; never raises for bad input."""
    from lfdpipe.io import save_demo

    try:
        demo = ingest_file(path, cfg, recover=recover, demo_id=demo_id)
    except InputError as exc:
        return FileResult(path=str(path), demo_id=demo_id, status="rejected", reason=exc.message)
    out = save_demo(out_dir / f"{demo_id}.parquet", demo)
    meta = demo.meta
    return FileResult(
        path=str(path), demo_id=demo_id, status="partial" if meta["partial"] else "ok",
        reason="; ".join(meta["notes"]) or None, output=str(out), format=meta["source"]["format"],
        n_samples=demo.n_steps, duration_s=round(demo.duration_s, 6),
        gaps_filled=meta["gaps_filled"], streams=meta["streams"],
    )


def ingest_files(paths: list[Path], cfg: IngestConfig, out_dir: str | Path, jobs: int | None = None,
                 recover: bool = False, on_result: Callable[[FileResult], None] | None = None) -> IngestReport:
    """Ingest a batch of recordings into ``out_dir``.

    Parameters
    ----------
    paths : list of Path
        Recordings, e.g. from :func:`discover`.
    cfg : IngestConfig
    out_dir : str or Path
        Dataset folder; gets ``<demo_id>.parquet`` per good input and ``ingest_report.json``.
    jobs : int, optional
        Worker processes; all cores by default; 1 runs in this process.
    recover : bool
        See :func:`ingest_file`.
    on_result : callable, optional
        Called with each :class:`FileResult` as it completes (progress display).
    """
    from lfdpipe.io import write_json

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    by_stem: dict[str, list[Path]] = {}
    for p in paths:
        by_stem.setdefault(p.stem, []).append(p)

    results: dict[Path, FileResult] = {}
    todo: list[tuple[Path, str]] = []
    for stem, group in by_stem.items():
        if len(group) > 1:
            for p in group:
                others = ", ".join(str(q) for q in group if q != p)
                results[p] = FileResult(str(p), stem, "rejected",
                                        reason=f"demo_id {stem!r} collides with {others} "
                                               f"(file stems must be unique within a dataset)")
                if on_result:
                    on_result(results[p])
        else:
            todo.append((group[0], stem))

    from lfdpipe.parallel import default_jobs

    jobs = max(1, min(jobs or default_jobs(), len(todo) or 1))
    if jobs == 1:
        for p, stem in todo:
            results[p] = _process(p, stem, cfg, out_dir, recover)
            if on_result:
                on_result(results[p])
    else:
        with ProcessPoolExecutor(max_workers=jobs) as pool:
            futures = {pool.submit(_process, p, stem, cfg, out_dir, recover): p for p, stem in todo}
            for fut in as_completed(futures):
                p = futures[fut]
                results[p] = fut.result()
                if on_result:
                    on_result(results[p])

    written = {Path(r.output).name for r in results.values() if r.output}
    stale = sorted(f.name for f in out_dir.glob("*.parquet") if f.name not in written)
    for name in stale:
        (out_dir / name).unlink()
        log.info("removed %s from an earlier run", out_dir / name)
    report = IngestReport(out_dir=str(out_dir), rate_hz=cfg.rate_hz,
                          results=tuple(results[p] for p in paths), removed_stale=tuple(stale))
    write_json(out_dir / REPORT_NAME, report.to_dict())
    return report


def run_ingest(cfg, inputs=None, out=None, jobs: int | None = None, recover: bool = False,
               progress=None) -> tuple[IngestReport, Path, list[Path]]:
    """The ``ingest`` stage: recordings (``inputs``, default ``[pipeline] raw``) → ``<work>/demos``.

    Finds the recordings (``[ingest] include/exclude``), checks the pipeline file fits them, and
    ingests them (:func:`ingest_files`); every rejected recording is reported through
    ``progress.message`` as ``Error: <file>: <reason>``. Returns the report, the dataset folder
    and the recordings found.
    """
    import logging

    from lfdpipe.progress import SILENT

    progress = progress or SILENT
    paths = discover(inputs or [cfg.pipeline.raw], cfg.ingest.include, cfg.ingest.exclude)
    check_config_for(paths, cfg.ingest, cfg.path)
    out_dir = Path(out or cfg.pipeline.demos)
    logging.getLogger(__name__).info("ingest %d recordings into %s with %s", len(paths), out_dir, cfg.ingest.to_dict())
    progress.start("ingest", len(paths))

    def on_result(result: FileResult) -> None:
        progress.advance()
        if not result.ok:
            progress.message(f"Error: {result.path}: {result.reason}")

    report = ingest_files(paths, cfg.ingest, out_dir, jobs=jobs, recover=recover, on_result=on_result)
    return report, out_dir, paths
