"""``lfdpipe batch PIPELINE.toml ROOT``: the pipeline once per subfolder of ROOT, in parallel on Dask.

Every subfolder of ROOT (sorted; names starting with ``.`` or ``_`` left out) is one task's or one
session's recordings. For each, :func:`folder_pipeline` writes a pipeline file
``<work>/<folder>/pipeline.toml`` that ``extends`` PIPELINE.toml and re-roots its folders::

    raw       = ROOT/<folder>
    work      = <work of PIPELINE>/<folder>       (processed and reports likewise)

and ``lfdpipe run`` runs it (:mod:`lfdpipe.runner`): the same stages, the same skipping, so a
second batch only checks the folders already done. The folders run as independent tasks of an
executor (a ``distributed.Client``'s, on a ``LocalCluster`` of the local cores by default or on an
existing cluster); one folder's failure is its own row of the summary and never stops or loses the
others. The summary, ``ROOT_summary.md`` and ``ROOT_summary.csv`` beside ROOT, has per folder: the
status, the stages run, the states found, the pooled boundary F against the ground truth where the
recordings carry labels, the time taken and the error line of a failure.
"""

from __future__ import annotations

import csv
import io
import json
from concurrent.futures import Executor
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Callable, Sequence

__all__ = ["FolderResult", "folders", "folder_pipeline", "run_batch", "summary_markdown", "write_summary"]

SUMMARY_COLUMNS = ("folder", "status", "stages_run", "states", "boundary_f", "seconds", "error")


@dataclass
class FolderResult:
    """One folder of a batch.

    Attributes
    ----------
    folder : str
        The subfolder's name.
    status : str
        ``"done"`` (some stage ran), ``"up to date"`` (nothing to do) or ``"failed"``.
    stages_run : int
        Stages that ran (0 when up to date).
    states : int or None
        States the segmentation found (``<work>/segments.json``), None when it did not get there.
    boundary_f : float or None
        Pooled boundary F of ``evaluate segmentation`` (``<reports>/segmentation.csv``), None without labels.
    seconds : float
        Wall time of the folder's run, s.
    error : str or None
        The failure's one-line message (``Error: …``), None otherwise.
    """

    folder: str
    status: str
    stages_run: int
    states: int | None
    boundary_f: float | None
    seconds: float
    error: str | None


def folders(root: Path) -> list[Path]:
    """The subfolders of ``root`` a batch runs (sorted; hidden and ``_``-prefixed ones left out)."""
    root = Path(root)
    return sorted(p for p in root.iterdir() if p.is_dir() and not p.name.startswith((".", "_")))


def recording_bytes(folder: Path) -> int:
    """Total size of the files under ``folder``, bytes: the batch's estimate of a folder's cost."""
    total = 0
    for path in Path(folder).rglob("*"):
        try:
            if path.is_file():
                total += path.stat().st_size
        except OSError:  # a file removed meanwhile, a broken link: the folder's own run reports it
            pass
    return total


def largest_first(subs: list[Path]) -> list[int]:
    """The order a batch starts its folders in: most recording bytes first, ties in folder order.

    Longest-processing-time-first: with more folders than workers, starting the longest ones first
    keeps the last worker from starting a long folder while the others sit idle. A folder's run time
    grows with its demonstrations' length and number, which its bytes track.
    """
    sizes = [recording_bytes(sub) for sub in subs]
    return sorted(range(len(subs)), key=lambda k: (-sizes[k], k))


def _toml_string(value: str) -> str:
    return json.dumps(value, ensure_ascii=False)  # a TOML basic string: the same escapes as JSON's


def folder_pipeline(cfg, pipeline_file: Path, folder: Path) -> Path:
    """Write (atomically) and return ``<work>/<folder>/pipeline.toml``: PIPELINE.toml with its folders
    re-rooted at ``folder`` (module docstring); absolute paths, so it runs from any directory."""
    from lfdpipe.io import atomic_write_bytes

    name = folder.name
    p = cfg.pipeline
    lines = ["# Written by lfdpipe batch: the pipeline of one folder (do not edit; rerun the batch).", "",
             "[pipeline]", f"extends = {_toml_string(str(Path(pipeline_file).resolve()))}",
             f"raw = {_toml_string(str(folder.resolve()))}"]
    lines += [f"{key} = {_toml_string(str((getattr(p, key) / name).resolve()))}"
              for key in ("work", "processed", "reports")]
    out = p.work / name / "pipeline.toml"
    atomic_write_bytes(out, ("\n".join(lines) + "\n").encode())
    return out


def folder_metrics(cfg) -> tuple[int | None, float | None]:
    """(states found, pooled boundary F) from a folder's artifacts; None where absent."""
    states = f_measure = None
    try:
        states = len(json.loads(cfg.pipeline.segments.read_text(encoding="utf-8"))["states"])
    except (OSError, ValueError, KeyError, TypeError):
        pass
    try:
        with open(cfg.pipeline.reports / "segmentation.csv", newline="", encoding="utf-8") as f:
            pooled = next((row for row in csv.DictReader(f) if row.get("demo") == "pooled"), None)
        if pooled and pooled.get("f_measure") not in (None, ""):
            f_measure = float(pooled["f_measure"])
    except (OSError, ValueError):
        pass
    return states, f_measure


def run_batch(cfg, pipeline_file: Path, root: Path, task: Callable[[str, bool], dict[str, Any]],
              executor: Executor | None, force: bool = False, progress=None,
              on_result: Callable[[FolderResult], None] | None = None) -> list[FolderResult]:
    """Run every folder of ``root`` (:func:`folders`) as ``task(folder_pipeline_file, force)`` on
    ``executor`` (this process when None), the largest folders first (:func:`largest_first`), in folder
    order in the result.

    ``task`` returns ``{"status", "stages_run", "seconds", "error"}`` (the CLI's runs ``lfdpipe run``);
    a task that raises, or a worker lost, is that folder's failure with the exception's one line.
    """
    from lfdpipe.config import load_config
    from lfdpipe.parallel import run_all

    subs = folders(root)
    files = [folder_pipeline(cfg, pipeline_file, sub) for sub in subs]

    def result_of(k: int, outcome: dict[str, Any]) -> FolderResult:
        states = boundary = None
        try:
            states, boundary = folder_metrics(load_config(files[k]))
        except Exception:  # the folder's pipeline itself did not load: the error says why
            pass
        return FolderResult(subs[k].name, outcome["status"], int(outcome.get("stages_run", 0)), states, boundary,
                            round(float(outcome.get("seconds", 0.0)), 2), outcome.get("error"))

    def lost(k: int, exc: BaseException) -> dict[str, Any]:
        return {"status": "failed", "stages_run": 0, "seconds": 0.0,
                "error": f"Error: {type(exc).__name__}: {exc}".splitlines()[0]}

    def finished(k: int, outcome: dict[str, Any]) -> None:
        if on_result is not None:
            on_result(result_of(k, outcome))

    outcomes = run_all(task, [(str(f), force) for f in files], label="batch (folders)", executor=executor,
                       progress=progress, on_result=finished, on_error=lost, order=largest_first(subs))
    return [result_of(k, o) for k, o in enumerate(outcomes)]


def _cell(value: Any) -> str:
    if value is None:
        return "–"
    if isinstance(value, float):
        return f"{value:.3f}"
    return str(value).replace("|", "\\|")


def summary_markdown(results: Sequence[FolderResult], pipeline_file: Path, root: Path) -> str:
    """``ROOT_summary.md``: one row per folder, then the counts."""
    from lfdpipe.io import shown_path

    failed = sum(r.status == "failed" for r in results)
    lines = [f"# Batch: {shown_path(pipeline_file)} over {shown_path(root)}", "",
             f"{len(results)} folder(s): {len(results) - failed} succeeded "
             f"({sum(r.status == 'up to date' for r in results)} already up to date), {failed} failed. "
             "Boundary F: pooled over the folder's demonstrations, ±[evaluate] tolerance_s, where the recordings "
             "carry ground-truth phases.", "",
             "| folder | status | stages run | states | boundary F | time [s] | error |",
             "|---|---|---|---|---|---|---|"]
    lines += [f"| {_cell(r.folder)} | {r.status} | {r.stages_run} | {_cell(r.states)} | {_cell(r.boundary_f)} | "
              f"{r.seconds:.1f} | {_cell(r.error)} |" for r in results]
    return "\n".join(lines) + "\n"


def write_summary(results: Sequence[FolderResult], pipeline_file: Path, root: Path) -> tuple[Path, Path]:
    """Write ``ROOT_summary.md`` and ``ROOT_summary.csv`` beside ``root`` (atomically)."""
    from lfdpipe.io import atomic_write_bytes

    root = Path(root).resolve()
    base = root.parent / f"{root.name}_summary"
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=SUMMARY_COLUMNS, lineterminator="\n")
    writer.writeheader()
    for r in results:
        writer.writerow({k: ("" if v is None else v) for k, v in asdict(r).items()})
    md = atomic_write_bytes(base.with_suffix(".md"), summary_markdown(results, pipeline_file, root).encode())
    return md, atomic_write_bytes(base.with_suffix(".csv"), buf.getvalue().encode())
