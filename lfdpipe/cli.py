"""The ``lfdpipe`` command: a thin typer shell over the stage modules.

Each command parses options, loads its inputs, calls the stage's pure
functions and saves the result. User errors (:class:`~lfdpipe.errors.LfdpipeError`)
print one line ``Error: <file>: <what was wrong>`` and exit 1; the traceback is
shown only with ``-v/--verbose``. Heavy modules are imported inside the commands
so that ``lfdpipe --help`` stays fast.
"""

from __future__ import annotations

import functools
import logging
import sys
import traceback
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Optional, TypeVar

import typer

from lfdpipe import __version__
from lfdpipe.errors import LfdpipeError

app = typer.Typer(
    help="Kinesthetic demonstrations → constraints → a finite-state-machine skill spec.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
)


@dataclass
class _Options:
    verbose: bool = False
    quiet: bool = False


OPTIONS = _Options()
F = TypeVar("F", bound=Callable[..., object])


def _err(line: str) -> None:
    typer.echo(line, err=True)


def _info(line: str) -> None:
    if not OPTIONS.quiet:
        typer.echo(line, err=True)


def user_errors(fn: F) -> F:
    """Turn an :class:`LfdpipeError` into ``Error: …`` and exit code 1."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except LfdpipeError as exc:
            if OPTIONS.verbose:
                traceback.print_exc(file=sys.stderr)
            _err(f"Error: {exc}")
            raise typer.Exit(1) from None

    return wrapper  # type: ignore[return-value]


def _version(value: bool) -> None:
    if value:
        typer.echo(f"lfdpipe {__version__}")
        raise typer.Exit()


@app.callback()
def main_options(
    verbose: bool = typer.Option(False, "--verbose", "-v", help="Debug logging; tracebacks on errors."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress bars or summaries; errors only."),
    version: bool = typer.Option(False, "--version", callback=_version, is_eager=True,
                                 help="Print the version and exit."),
) -> None:
    """Global options, set once for every command."""
    OPTIONS.verbose, OPTIONS.quiet = verbose, quiet
    level = logging.DEBUG if verbose else (logging.ERROR if quiet else logging.WARNING)
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s", force=True)


def _progress(total: int, description: str):
    """A rich progress bar on stderr (disabled by --quiet)."""
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    progress = Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                        TimeElapsedColumn(), console=Console(stderr=True), disable=OPTIONS.quiet,
                        transient=True)
    task = progress.add_task(description, total=total)
    return progress, task


@app.command()
@user_errors
def ingest(
    inputs: Optional[list[Path]] = typer.Argument(
        None, help="Recordings or folders (searched recursively). Default: [pipeline] raw."),
    config: Path = typer.Option(..., "--config", "-c", help="Pipeline file (TOML) with an [ingest] section."),
    out: Optional[Path] = typer.Option(None, "--out", "-o", help="Dataset folder. Default: <work>/demos."),
    jobs: Optional[int] = typer.Option(None, "--jobs", "-j", min=1, help="Worker processes. Default: all cores."),
    recover: bool = typer.Option(False, "--recover",
                                 help="Ingest the complete chunks of truncated MCAP files (marked partial)."),
    keep_going: bool = typer.Option(False, "--keep-going",
                                    help="Exit 0 even when some recordings were rejected."),
) -> None:
    """Recordings (ROS 2 MCAP, JSON MCAP, CSV) → one contract Parquet file per demonstration."""
    from lfdpipe.config import load_config
    from lfdpipe.ingest import REPORT_NAME, check_config_for, discover, run_ingest

    cfg = load_config(config)
    sources = inputs or [cfg.pipeline.raw]
    paths = discover(sources, cfg.ingest.include, cfg.ingest.exclude)
    check_config_for(paths, cfg.ingest, config)
    out_dir = out or cfg.pipeline.demos
    logging.getLogger(__name__).info("ingest %d recordings into %s with %s", len(paths), out_dir,
                                     cfg.ingest.to_dict())

    progress, task = _progress(len(paths), "ingest")

    def on_result(result) -> None:
        progress.advance(task)
        if not result.ok:  # printed through the bar's console so lines do not interleave
            progress.console.print(f"Error: {result.path}: {result.reason}", markup=False,
                                   highlight=False, soft_wrap=True)

    with progress:
        report = run_ingest(paths, cfg.ingest, out_dir, jobs=jobs, recover=recover, on_result=on_result)
    n_bad = report.n_rejected
    n_partial = sum(r.status == "partial" for r in report.results)
    _info(f"ingested {len(paths) - n_bad} of {len(paths)} recordings into {out_dir}"
          + (f" ({n_partial} partial)" if n_partial else "")
          + (f"; {n_bad} rejected" if n_bad else "")
          + f"; report: {out_dir / REPORT_NAME}")
    if n_bad and not keep_going:
        raise typer.Exit(1)


synthetic_app = typer.Typer(help="Seeded kinematic demonstrations recorded as MCAP (fast, physics-free).",
                            no_args_is_help=True)
app.add_typer(synthetic_app, name="synthetic")


@synthetic_app.command("demos")
@user_errors
def synthetic_demos(
    config: Path = typer.Option(..., "--config", "-c", help="Pipeline file; its [ingest] names the topics."),
    n: int = typer.Option(18, "--n", min=1, help="Number of demonstrations."),
    seed: int = typer.Option(0, "--seed", help="Seed; the same seed writes the same bytes."),
    out: Optional[Path] = typer.Option(None, "--out", "-o", help="Folder. Default: [pipeline] raw."),
    task: str = typer.Option("grating", "--task", help="Built-in task (grating)."),
) -> None:
    """Write N demonstrations of a built-in task with the pipeline's topics (ground truth on /lfd/*)."""
    from lfdpipe.config import load_config
    from lfdpipe.errors import ConfigError
    from lfdpipe.synthetic import GRATING_TASK, generate

    tasks = {"grating": GRATING_TASK}
    if task not in tasks:
        raise ConfigError(None, f"--task: unknown task {task!r} (expected one of: {', '.join(tasks)})")
    cfg = load_config(config)
    out_dir = out or cfg.pipeline.raw
    paths = generate(tasks[task], cfg.ingest, n=n, seed=seed, out_dir=out_dir)
    _info(f"wrote {len(paths)} demonstrations to {out_dir}")


def main() -> None:
    """Console-script entry point."""
    app()


if __name__ == "__main__":  # pragma: no cover
    main()
