"""The ``lfdpipe`` command: a thin typer shell over the stage modules.

Each stage command parses its options and calls the stage's entry point
(``run_<stage>(cfg, ...)``, listed in :mod:`lfdpipe.stages`), which reads the
inputs, writes the artifacts with provenance and reports progress through
:class:`lfdpipe.progress.Progress` (rich bars here); the command prints the
summary. User errors (:class:`~lfdpipe.errors.LfdpipeError`)
print one line ``Error: <file>: <what was wrong>`` and exit 1; the traceback is
shown only with ``-v/--verbose``. Heavy modules are imported inside the commands
so that ``lfdpipe --help`` stays fast.

Streams: a command's result and summary lines go to **stdout** (``-q`` silences them);
errors, warnings, log records and progress bars go to **stderr**. Python warnings of
the libraries (e.g. tslearn's "h5py not installed") are routed through logging
(``logging.captureWarnings``), so ``-q`` silences them and ``-v`` shows them.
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
    """A result or summary line: stdout, unless ``-q``."""
    if not OPTIONS.quiet:
        typer.echo(line)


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
    quiet: bool = typer.Option(False, "--quiet", "-q",
                               help="No progress bars, summaries or warnings; errors only."),
    version: bool = typer.Option(False, "--version", callback=_version, is_eager=True,
                                 help="Print the version and exit."),
) -> None:
    """Global options, set once for every command."""
    OPTIONS.verbose, OPTIONS.quiet = verbose, quiet
    level = logging.DEBUG if verbose else (logging.ERROR if quiet else logging.WARNING)
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s", force=True)
    logging.captureWarnings(True)  # warnings.warn → the "py.warnings" logger (WARNING): -q silences them
    if not verbose:
        for handler in logging.getLogger().handlers:
            handler.addFilter(_not_dask)


def _not_dask(record: logging.LogRecord) -> bool:
    """Drop Dask's own log records (below CRITICAL) unless -v: imported after this callback, ``distributed``
    logs through the root handler at INFO (connections, scheduler events); what matters reaches the
    command through its futures (:mod:`lfdpipe.cluster`)."""
    from lfdpipe.cluster import DASK_LOGGERS

    return record.name.split(".")[0] not in DASK_LOGGERS or record.levelno >= logging.CRITICAL


def _rich_progress():
    """Rich progress bars on stderr (disabled by --quiet)."""
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    return Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                    TimeElapsedColumn(), console=Console(stderr=True), disable=OPTIONS.quiet, transient=True)


class _Bars:
    """:class:`lfdpipe.progress.Progress` on rich bars (stderr; none with --quiet); a context manager.

    The live display starts with the first bar: a stage that fails before any work (bad input) leaves
    its one error line alone, without the blank line a stopped empty display writes."""

    def __init__(self) -> None:
        self._progress = _rich_progress()
        self._task = None
        self._live = False

    def __enter__(self) -> "_Bars":
        return self

    def __exit__(self, *exc) -> None:
        if self._live:
            self._progress.__exit__(*exc)

    def start(self, description: str, total: int) -> None:
        if not self._live:
            self._progress.__enter__()
            self._live = True
        self._task = self._progress.add_task(description, total=total)

    def advance(self, n: int = 1) -> None:
        if self._task is not None:
            self._progress.advance(self._task, n)

    def message(self, line: str) -> None:  # through the bar's console so lines do not interleave
        self._progress.console.print(line, markup=False, highlight=False, soft_wrap=True)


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
    from lfdpipe.ingest import REPORT_NAME, run_ingest

    cfg = load_config(config)
    with _Bars() as bars:
        report, out_dir, paths = run_ingest(cfg, inputs, out, jobs=jobs, recover=recover, progress=bars)
    n_bad = report.n_rejected
    n_partial = sum(r.status == "partial" for r in report.results)
    _info(f"ingested {len(paths) - n_bad} of {len(paths)} recordings into {out_dir}"
          + (f" ({n_partial} partial)" if n_partial else "")
          + (f"; {n_bad} rejected" if n_bad else "")
          + f"; report: {out_dir / REPORT_NAME}")
    if n_bad and not keep_going:
        raise typer.Exit(1)


CONFIG_OPTION = typer.Option(..., "--config", "-c", help="Pipeline file (TOML).")


@app.command()
@user_errors
def align(
    config: Path = CONFIG_OPTION,
    demos: Optional[Path] = typer.Option(None, "--in", help="Dataset folder. Default: <work>/demos."),
    out: Optional[Path] = typer.Option(None, "--out", "-o", help="Aligned folder. Default: <work>/aligned."),
) -> None:
    """DTW-align the demonstrations onto a common clock (writes aligned/ and alignment.parquet)."""
    from lfdpipe.align import run_align
    from lfdpipe.config import load_config

    cfg = load_config(config)
    with _Bars() as bars:
        alignment, out_dir = run_align(cfg, demos, out, progress=bars)
    _info(f"aligned {len(alignment.index_maps)} demonstrations onto {alignment.reference} ({alignment.n_steps} samples,"
          f" {alignment.n_steps / alignment.rate_hz:.1f} s) → {out_dir}")


@app.command()
@user_errors
def frames(config: Path = CONFIG_OPTION) -> None:
    """Aligned EE position, orientation and force in the base frame and every object frame (frames.parquet)."""
    from lfdpipe.config import load_config
    from lfdpipe.frames import run_frames

    _info(f"wrote {run_frames(load_config(config))}")


@app.command()
@user_errors
def criteria(config: Path = CONFIG_OPTION) -> None:
    """Variances across trials and within a window, and the criterion (eqs. 3–5) → criteria.parquet."""
    from lfdpipe.config import load_config
    from lfdpipe.criteria import run_criteria

    cfg = load_config(config)
    result = run_criteria(cfg)
    if not isinstance(result, dict):
        result = {None: result}
    for arm, crit in result.items():
        _info(f"{'' if arm is None else f'arm {arm}: '}criteria for frames {', '.join(crit.frames)} × "
              f"{', '.join(crit.variables)}" + (f" → {cfg.pipeline.criteria_table}" if arm is None else ""))
    if None not in result:
        _info(f"→ {cfg.pipeline.criteria_table}")


@app.command()
@user_errors
def segment(config: Path = CONFIG_OPTION) -> None:
    """Reference frame, variable of interest per axis and λ per state (Alg. 1) → segments.json."""
    from lfdpipe.config import load_config
    from lfdpipe.segment import run_segment

    cfg = load_config(config)
    result = run_segment(cfg)
    for arm, seg in (result.items() if isinstance(result, dict) else [(None, result)]):
        for s in seg.states:
            axes = " ".join(f"{a}:{v[0].upper()}" for a, v in s.variables.items())
            _info(f"{'' if arm is None else f'arm {arm}: '}state {s.index}: {s.start:7.2f}–{s.end:7.2f} s  "
                  f"frame {s.frame:<10} {axes}")
    _info(f"→ {cfg.pipeline.segments}")


@app.command()
@user_errors
def dominance(config: Path = CONFIG_OPTION) -> None:
    """Several arms: which arm dominates in position and force, per sample and joint state (HRI'14) → dominance.parquet."""
    from lfdpipe.config import load_config
    from lfdpipe.dominance import run_dominance

    cfg = load_config(config)
    dom, roles = run_dominance(cfg)
    for r in roles:
        shown = ", ".join(f"{v} {r.dominant[v] or 'none'}" for v in dom.variables)
        _info(f"joint state {r.index}: {dom.t[r.start_index]:7.2f} s  dominant: {shown}; leader {r.leader or 'none'}")
    _info(f"→ {cfg.pipeline.dominance_table}, {cfg.pipeline.reports / 'dominance.md'}")


@app.command()
@user_errors
def figures(config: Path = CONFIG_OPTION) -> None:
    """Figures of the extraction (aligned data, criteria, decisions) → <reports>/figures/."""
    from lfdpipe.config import load_config
    from lfdpipe.report.figures import run_figures

    _info("wrote " + ", ".join(str(p) for p in run_figures(load_config(config))))


@app.command()
@user_errors
def report(config: Path = CONFIG_OPTION) -> None:
    """The run's report in one place (data, constraints, figures, replay, Table II, generalisation) → <reports>/report.md."""
    from lfdpipe.config import load_config
    from lfdpipe.report.task_report import run_report

    _info(f"wrote {run_report(load_config(config))}")


def _invoke(words: list[str]) -> int:
    """Run ``lfdpipe WORDS…`` in this process with this call's global options; its exit code (an
    unexpected exception: one ``Error:`` line, the traceback only with --verbose, code 1)."""
    from typer.main import get_command

    args = (["--verbose"] if OPTIONS.verbose else []) + (["--quiet"] if OPTIONS.quiet else []) + words
    verbose, quiet = OPTIONS.verbose, OPTIONS.quiet
    try:
        code = get_command(app).main(args=args, prog_name="lfdpipe", standalone_mode=False)
    except typer.Exit as exc:
        code = exc.exit_code
    except typer.TyperException as exc:  # a usage error (click's ClickException)
        exc.show()
        code = getattr(exc, "exit_code", 2)
    except Exception as exc:  # a bug in a stage: one line, as the CLI promises
        if OPTIONS.verbose:
            traceback.print_exc(file=sys.stderr)
        _err(f"Error: lfdpipe {' '.join(words)}: {type(exc).__name__}: {exc}")
        code = 1
    finally:
        OPTIONS.verbose, OPTIONS.quiet = verbose, quiet
    return code if isinstance(code, int) else 0


def _stage_executor(cfg, pipeline: Path):
    """``execute(stage) -> exit code`` for :func:`lfdpipe.runner.run_pipeline`: the stage's command on
    ``pipeline`` in this process, then its ``then`` commands (quiet)."""

    def execute(stage) -> int:
        code = _invoke([*stage.command.split(), "--config", str(pipeline)])
        output = stage.outputs(cfg.pipeline)[0]
        for extra in stage.then if code == 0 else ():
            code = _invoke(["--quiet", *extra.format(output=output).split()])
            if code:
                break
        return code

    return execute


def batch_task(pipeline_file: str, force: bool = False, start: str | None = None, until: str | None = None) -> dict:
    """One folder of ``lfdpipe batch``, in a worker process: ``lfdpipe run FILE [--from START] [--until
    UNTIL] [--force]`` quietly; its outcome ``{"status", "stages_run", "seconds", "error"}`` (the first
    ``Error:`` line of a failure)."""
    import contextlib
    import io
    import os
    import time

    from lfdpipe.config import load_config
    from lfdpipe.errors import ConfigError
    from lfdpipe.runner import run_pipeline, select
    from lfdpipe.stages import stages_of

    from lfdpipe.parallel import JOBS_ENV

    err = io.StringIO()
    t0 = time.perf_counter()
    quiet, jobs = OPTIONS.quiet, os.environ.get(JOBS_ENV)
    OPTIONS.quiet = True
    os.environ[JOBS_ENV] = "1"  # the folders are the parallelism: each stage in this worker alone
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            try:
                cfg = load_config(pipeline_file)
                try:
                    chosen = select(stages_of(cfg), start, until)
                except ValueError as exc:
                    raise ConfigError(None, str(exc)) from None
                decisions = run_pipeline(cfg, _stage_executor(cfg, Path(pipeline_file)), chosen, force=force)
            except LfdpipeError as exc:
                typer.echo(f"Error: {exc}", err=True)
                decisions = None
    finally:
        OPTIONS.quiet = quiet
        if jobs is None:
            os.environ.pop(JOBS_ENV, None)
        else:
            os.environ[JOBS_ENV] = jobs
    errors = [line for line in err.getvalue().splitlines() if line.startswith("Error:")]
    ran = 0 if decisions is None else sum(d.status == "done" for d in decisions)
    failed = decisions is None or any(d.status == "failed" for d in decisions)
    if failed:
        stage = next((d.stage.command for d in decisions or () if d.status == "failed"), None)
        message = errors[0] if errors else "Error: failed"
        error = f"{stage}: {message}" if stage else message
    return {"status": "failed" if failed else ("done" if ran else "up to date"), "stages_run": ran,
            "seconds": time.perf_counter() - t0, "error": error if failed else None}


@app.command("batch")
@user_errors
def batch_command(
    pipeline: Path = typer.Argument(..., help="The pipeline file, run once per subfolder of ROOT."),
    root: Path = typer.Argument(..., help="A folder of folders of recordings (one task or session each)."),
    workers: Optional[int] = typer.Option(None, "--workers", "-w", min=1,
                                          help="Worker processes of the local cluster. Default: one per core"
                                               " (at most one per folder)."),
    scheduler: Optional[str] = typer.Option(None, "--scheduler", help="An existing Dask cluster's scheduler,"
                                                                      " tcp://HOST:PORT, instead of a local one."),
    start: Optional[str] = typer.Option(None, "--from", help="Begin every folder's run at this stage."),
    until: Optional[str] = typer.Option(None, "--until", help="End every folder's run after this stage."),
    force: bool = typer.Option(False, "--force", help="Rerun every chosen stage of every folder."),
) -> None:
    """The pipeline on every subfolder of ROOT on a Dask cluster → ROOT_summary.{md,csv} beside ROOT."""
    import os

    from lfdpipe.batch import folders, run_batch, write_summary
    from lfdpipe.config import load_config
    from lfdpipe.errors import ConfigError, InputError

    from lfdpipe.runner import select
    from lfdpipe.stages import stages_of

    cfg = load_config(pipeline)
    try:
        select(stages_of(cfg), start, until)  # a typo fails here, once, not in every folder
    except ValueError as exc:
        raise ConfigError(None, str(exc)) from None
    if not root.is_dir():
        raise InputError(root, "not a folder (expected a folder whose subfolders hold recordings)")
    subs = folders(root)
    if not subs:
        raise InputError(root, "no subfolders to run (expected one folder of recordings per task or session)")
    counts = {"done": 0, "failed": 0}

    def show(r) -> None:
        counts["failed" if r.status == "failed" else "done"] += 1
        running = len(subs) - counts["done"] - counts["failed"]
        mark = "✗" if r.status == "failed" else "✓"
        detail = r.error if r.status == "failed" else (f"{r.stages_run} stage(s) run" if r.stages_run else "up to date")
        if not OPTIONS.quiet:
            bars.message(f"{mark} {r.folder}: {detail} ({r.seconds:.0f} s) — {counts['done']} done,"
                         f" {counts['failed']} failed, {running} to go")

    from lfdpipe.cluster import dask_client

    n_workers = workers or max(1, min(len(subs), os.cpu_count() or 1))
    with dask_client(scheduler, n_workers=n_workers, verbose=OPTIONS.verbose) as client, _Bars() as bars:
        results = run_batch(cfg, pipeline, root, functools.partial(batch_task, start=start, until=until),
                            client.get_executor(pure=False), force, progress=bars, on_result=show)
    md, _ = write_summary(results, pipeline, root)
    failed = [r for r in results if r.status == "failed"]
    _info(f"{len(results) - len(failed)} of {len(results)} folder(s) succeeded, {len(failed)} failed → {md}")
    if failed:
        raise typer.Exit(1)


@app.command("run")
@user_errors
def run_command(
    pipeline: Path = typer.Argument(..., help="The pipeline file."),
    start: Optional[str] = typer.Option(None, "--from", help="Begin at this stage (the ones before are not"
                                                             " checked)."),
    until: Optional[str] = typer.Option(None, "--until", help="Stop after this stage."),
    force: bool = typer.Option(False, "--force", help="Run the chosen stages even when up to date."),
    dry_run: bool = typer.Option(False, "--dry-run", help="Print what would run and why; run nothing."),
) -> None:
    """Run the pipeline's stages in order, skipping those whose inputs, config and code are unchanged."""
    import time

    from lfdpipe.config import load_config
    from lfdpipe.errors import ConfigError
    from lfdpipe.runner import plan, run_pipeline, select
    from lfdpipe.stages import stages_of

    cfg = load_config(pipeline)
    try:
        chosen = select(stages_of(cfg), start, until)
    except ValueError as exc:
        raise ConfigError(None, str(exc)) from None
    width = max(len(s.command) for s in chosen)
    if dry_run:
        for d in plan(cfg, chosen, force):
            typer.echo(f"{'run ' if d.run else 'skip'}  {d.stage.command:<{width}}  {d.reason}")
        return

    def announce(d) -> None:
        if d.run:
            _info(f"▶ {d.stage.command}: {d.reason}")
        else:
            _info(f"· {d.stage.command}: {d.reason}")

    def finished(d) -> None:
        if d.status == "done":
            _info(f"  {d.stage.command} done in {d.seconds:.1f} s")

    t0 = time.perf_counter()
    decisions = run_pipeline(cfg, _stage_executor(cfg, pipeline), chosen, force, on_decision=announce,
                             on_done=finished)
    ran = [d for d in decisions if d.status == "done"]
    failed = [d for d in decisions if d.status == "failed"]
    took = time.perf_counter() - t0
    if failed:
        _err(f"Error: stage {failed[0].stage.command!r} failed (above); {len(ran)} stage(s) ran before it,"
             f" the {sum(d.status == 'not run' for d in decisions)} after it did not run")
        raise typer.Exit(1)
    if ran:
        _info(f"{len(ran)} stage(s) run, {len(decisions) - len(ran)} up to date or kept, in {took:.1f} s")
    else:
        _info(f"everything is up to date ({len(decisions)} stages checked in {took:.1f} s)")


@app.command()
@user_errors
def stages(config: Path = CONFIG_OPTION) -> None:
    """The stages in run order with their config sections, inputs and outputs (declared in lfdpipe/stages.py)."""
    from lfdpipe.config import load_config
    from lfdpipe.stages import stages_of

    cfg = load_config(config)
    stages = stages_of(cfg)
    width = max(len(s.command) for s in stages)
    for stage in stages:
        ins = ", ".join(str(p) for p in stage.inputs(cfg.pipeline)) or "–"
        outs = ", ".join(str(p) for p in stage.outputs(cfg.pipeline))
        sections = ", ".join(stage.sections) or "-"
        _info(f"{stage.command:<{width}} [{sections}]  {ins} → {outs}")


@app.command()
@user_errors
def replay(
    config: Path = CONFIG_OPTION,
    spec: Optional[Path] = typer.Option(None, "--spec", help="Spec to run. Default: <processed>/fsm.json."),
    mode: str = typer.Option("amp", "--mode", help="amp (the learned spec), pos or imp (a recorded demo replayed)."),
    setups: Optional[str] = typer.Option(None, "--setup",
                                         help="amp: setup indices of --seed, e.g. 3, 0-4 or 0-2,7. Default: [replay] setups."),
    seed: Optional[int] = typer.Option(None, "--seed",
                                       help="amp: seed of the drawn setups. Default: [replay] seed (7; the default demos use 0)."),
    scenario: Optional[Path] = typer.Option(
        None, "--scenario", help="amp: a scenario file (TOML; `simulate scenario` writes one) or a folder of them,"
                                 " instead of --setup/--seed."),
    record: Optional[Path] = typer.Option(
        None, "--record", help="amp: also write each run as MCAP (the teacher's topics plus /replay/*): a .mcap"
                               " file for one run, else a folder (<run>_amp.mcap each)."),
    demo: Optional[list[str]] = typer.Option(None, "--demo", help="pos/imp: demo id(s) to replay, e.g. demo_00."),
    compensate: bool = typer.Option(True, "--compensate/--no-compensate",
                                    help="pos/imp: follow the vegetable's shortening (the paper's replays)."),
    jobs: Optional[int] = typer.Option(None, "--jobs", "-j", min=1,
                                       help="amp: worker processes over setups or scenario files. Default: one per"
                                            " core (at most one per run)."),
) -> None:
    """Run the learned spec (amp) or a recorded demonstration (pos, imp) on the simulated arm → <reports>/replay/.

    Without --setup, --seed, --scenario and --record this is the pipeline's stage: the [replay] setups, then
    the summary <reports>/replay.md. A pipeline of several arms (amp only) runs both arms of the stirring
    world on drawn setups (<run>_arms.json, .mcap; docs/bimanual.md)."""
    from lfdpipe.config import load_config
    from lfdpipe.errors import ConfigError
    from lfdpipe.replay.run import Setup, parse_setups, run_baseline_replay, run_replay, scenario_runs

    cfg = load_config(config)
    if mode not in ("amp", "pos", "imp"):
        raise ConfigError(None, f"--mode: expected amp, pos or imp, got {mode!r}")
    if cfg.ingest.multi_arm:  # several arms: both arms of the stirring world (docs/bimanual.md)
        from lfdpipe.replay.run import run_arms_replay_command

        with _Bars() as bars:
            for path, r in run_arms_replay_command(cfg, mode, setups, seed, scenario, demo, spec, record, jobs, bars):
                _info(f"{Path(path).stem}: completed {r['completed']}, grasped {r['grasped']}, coverage "
                      f"{r['coverage']:.3f}, {r['rounds']:.2f} rounds, bowl moved {1000 * r['bowl_displacement_m']:.1f}"
                      f" mm → {path}" + (f"; recorded → {r['recording']}" if r.get("recording") else ""))
        return
    bad: list[LfdpipeError] = []
    if mode != "amp":
        given = [name for name, value in (("--setup", setups), ("--seed", seed), ("--scenario", scenario),
                                          ("--record", record)) if value is not None]
        if given:
            raise ConfigError(None, f"{', '.join(given)}: amp only (--mode {mode} replays --demo in its own setup)")
        if not demo:
            raise ConfigError(None, f"--mode {mode}: name the demonstration(s) to replay with --demo (e.g. demo_00)")
        with _Bars() as bars:
            results = run_baseline_replay(cfg, list(demo), mode, compensate, progress=bars)
    else:
        if scenario is None and setups is None and seed is None and record is None:
            from lfdpipe.replay.run import run_replay_stage

            with _Bars() as bars:
                results, summary = run_replay_stage(cfg, jobs, progress=bars, spec_path=spec)
            _print_replays(results)
            _info(f"summary → {summary}")
            return
        if scenario is not None:
            if setups is not None or seed is not None:
                raise ConfigError(None, "--scenario runs the files' worlds: leave out --setup and --seed")
            runs, bad = scenario_runs(scenario)
            for exc in bad:  # a bad file is reported; the folder's other files still run
                _err(f"Error: {exc}")
        else:
            try:
                indices = parse_setups((cfg.replay.setups or "0") if setups is None else setups)
            except ValueError as exc:
                raise ConfigError(None, f"--setup: {exc}") from None
            runs = [Setup(cfg.replay.seed if seed is None else seed, i) for i in indices]
        results = []
        if runs:
            from lfdpipe.parallel import default_jobs

            with _Bars() as bars:
                results = run_replay(cfg, runs, spec, jobs=jobs or default_jobs(len(runs)),
                                     progress=bars, record=record)
    _print_replays(results)
    if bad:
        _err(f"Error: {len(bad)} scenario file(s) not run (above)")
        raise typer.Exit(1)


def _print_replays(results) -> None:
    for path, r in results:
        _info(f"{Path(path).stem}: {r['outcome']} ({r['reason']}); {r['successful_passes']} of {r['n_passes']}"
              f" passes successful, {r['grated_g']:.2f} g grated, {r['duration_s']:.1f} s → {path}"
              + (f"; recorded → {r['recording']}" if r.get("recording") else ""))


@app.command("replay-figure")
@user_errors
def replay_figure(
    recording: Path = typer.Option(..., "--recording", help="An MCAP written by `replay --record`."),
    out: Path = typer.Option(..., "--out", "-o", help="The PNG to write."),
    spec: Optional[Path] = typer.Option(None, "--spec", help="The spec that ran, for its legs' names. Default:"
                                                              " the one the recording names, if it exists."),
) -> None:
    """The figure of one replayed (amp) run from its recording: force, tool tip, stiffness, states and passes."""
    from lfdpipe.report.replay_figure import replay_figure as draw

    _info(f"wrote {draw(recording, out, spec)}")


evaluate_app = typer.Typer(help="Compare results against ground truth.", no_args_is_help=True)

SCHEDULER_HELP = ("Address of a running Dask scheduler (tcp://HOST:PORT): the simulations run on its workers"
                  " instead of local processes ({doc}, running at scale).")


def _sweep_executor(scheduler: Optional[str], jobs: Optional[int]):
    """The executor of a sweep command: the Dask cluster at ``--scheduler`` (a context manager
    yielding None without it: the command's local process pool of ``--jobs``)."""
    from lfdpipe.cluster import executor_for
    from lfdpipe.errors import ConfigError

    if scheduler is not None and jobs is not None:
        raise ConfigError(None, f"--jobs {jobs} --scheduler {scheduler}: give one (--jobs sets the local worker"
                                " processes; with --scheduler the cluster's workers run the simulations)")
    return executor_for(scheduler, quiet=not OPTIONS.verbose)


def _workers(prov: dict, scheduler: Optional[str]) -> str:
    return f"on the Dask cluster at {scheduler}" if scheduler else f"over {prov['jobs']} worker(s)"
app.add_typer(evaluate_app, name="evaluate")


@evaluate_app.command("segmentation")
@user_errors
def evaluate_segmentation(
    config: Path = CONFIG_OPTION,
    tolerance: Optional[float] = typer.Option(None, "--tolerance", help="Boundary tolerance, s. Default: [evaluate]."),
) -> None:
    """Segmentation points vs ground-truth phases: boundary P/R/F, V-measure, Hamming, ARI, purity, clustering F."""
    from lfdpipe.config import load_config
    from lfdpipe.evaluate.segmentation import run_evaluate_segmentation

    cfg = load_config(config)
    ev, out_md = run_evaluate_segmentation(cfg, tolerance)
    tolerance_s = cfg.evaluate.tolerance_s if tolerance is None else tolerance
    p = ev.pooled
    _info(f"boundaries: P {p['precision']:.3f} R {p['recall']:.3f} F {p['f_measure']:.3f}"
          f" (±{tolerance_s:g} s, pooled), mean |error| {p['mean_abs_error_s']:.3f} s;"
          f" V-measure {p['v_measure']:.3f}, Hamming {p['hamming']:.3f}, clustering F {p['clustering_f']:.3f}"
          f" → {out_md}")


@evaluate_app.command("segmenters")
@user_errors
def evaluate_segmenters(
    config: Path = CONFIG_OPTION,
    methods: str = typer.Option("variance,bphmm,hmm,changepoint", "--methods",
                                help="Comma-separated methods to compare."),
) -> None:
    """Every segmenter on the pipeline's demos against the ground truth → <reports>/segmenters.md (needs the
    stages up to criteria, `lfdpipe run P.toml --until criteria`; without criteria, variance is left out)."""
    from lfdpipe.config import load_config
    from lfdpipe.evaluate.segmenters import run_evaluate_segmenters

    cfg = load_config(config)
    chosen = [m.strip() for m in methods.split(",") if m.strip()]
    rows, out = run_evaluate_segmenters(cfg, chosen, progress=lambda m: _info(f"{m} done"))
    for r in rows:
        _info(f"{r['method']}: " + (f"boundary F {r['f_measure']:.3f}, V-measure {r['v_measure']:.3f}, clustering F "
                                    f"{r['clustering_f']:.3f}, {r['labels']} labels, {r['seconds']:.1f} s"
                                    if not r["error"] else f"failed: {r['error']}"))
    _info(f"→ {out}")


@evaluate_app.command("table2")
@user_errors
def evaluate_table2(
    config: Path = CONFIG_OPTION,
    repeats: Optional[int] = typer.Option(None, "--repeats", min=1,
                                          help="Repeats of the whole protocol (independent seeds). Default: "
                                               "[evaluate.table2] repeats (3)."),
    seed: Optional[int] = typer.Option(None, "--seed", min=0, help="Seed of the protocol. Default: [evaluate.table2]."),
    jobs: Optional[int] = typer.Option(None, "--jobs", "-j", min=1,
                                       help="Worker processes over the trials. Default: one per core."),
    spec: Optional[Path] = typer.Option(None, "--spec", help="Spec of the amp rounds. Default: <processed>/fsm.json."),
    out: Optional[Path] = typer.Option(None, "--out", "-o", help="Folder of the reports (figures in its"
                                                                  " figures/). Default: the pipeline's reports."),
    scheduler: Optional[str] = typer.Option(None, "--scheduler", help=SCHEDULER_HELP.format(doc="docs/evaluation.md")),
    fresh: bool = typer.Option(False, "--fresh", help="Run every trial again, ignoring the records stored in"
                                                      " <work>/table2/trials/ (by default a trial stored by an"
                                                      " earlier run of the same plan, spec and code is reused)."),
) -> None:
    """The paper's Table II: teacher demos, pos/imp replays and amp rounds on shrinking vegetables → <reports>/table2.md.

    Every trial's record is stored as it ends; a rerun reuses those of exactly the same trials, so an
    interrupted protocol resumes where it stopped."""
    from lfdpipe.config import load_config
    from lfdpipe.evaluate.table2 import run_evaluate_table2
    from lfdpipe.io import shown_path

    cfg = load_config(config)
    command = " ".join(["lfdpipe evaluate table2 --config", str(config)]
                       + [f"{flag} {value}" for flag, value in (("--repeats", repeats), ("--seed", seed),
                                                                ("--spec", None if spec is None else shown_path(spec)),
                                                                ("--out", None if out is None else shown_path(out)))
                          if value is not None])
    with _sweep_executor(scheduler, jobs) as executor, _Bars() as bars:
        doc, paths = run_evaluate_table2(cfg, repeats, seed, jobs, spec, progress=bars, command=command, out=out,
                                         executor=executor, fresh=fresh)
    summary = doc["summary"]
    for mode in summary["modes"]:
        a = summary["across_repeats"][mode]
        sd = a["sp_ratio"]["sd"]
        _info(f"{mode}: SP_ratio {a['sp_ratio']['mean']:.1f} %" + (f" ± {sd:.1f}" if sd is not None else "")
              + f" (paper {doc['paper'][mode]['sp_ratio']['mean']:.1f} %), {a['grams']['mean']:.2f} g per row")
    prov = doc["provenance"]
    _info(f"{len(doc['trials'])} trials, {prov['reused']} reused from {shown_path(cfg.pipeline.work / 'table2' / 'trials')}"
          f"; {prov['wall_s'] / 60:.1f} min wall {_workers(prov, scheduler)}; wrote " + ", ".join(str(p) for p in paths))


@evaluate_app.command("generalization")
@user_errors
def evaluate_generalization(
    config: Path = CONFIG_OPTION,
    n: Optional[int] = typer.Option(None, "--n", min=1, help="Unseen layouts. Default: [evaluate.generalization] n (50)."),
    seed: Optional[int] = typer.Option(None, "--seed", min=0,
                                       help="Seed of the layout draws. Default: [evaluate.generalization] seed (12)."),
    variants: Optional[str] = typer.Option(
        None, "--variants", help="Comma-separated: amp, base_frame, fixed_stiffness, position_only."
                                 " Default: [evaluate.generalization] variants (all four)."),
    spec: Optional[Path] = typer.Option(None, "--spec", help="Spec to run. Default: <processed>/fsm.json."),
    jobs: Optional[int] = typer.Option(None, "--jobs", "-j", min=1, help="Worker processes over the layout ×"
                                                                         " variant runs. Default: one per core."),
    out: Optional[Path] = typer.Option(None, "--out", "-o", help="Folder of the reports (figures in its"
                                                                  " figures/). Default: the pipeline's reports."),
    scheduler: Optional[str] = typer.Option(None, "--scheduler",
                                            help=SCHEDULER_HELP.format(doc="docs/generalization.md")),
    fresh: bool = typer.Option(False, "--fresh", help="Run every layout × variant again, ignoring the reports"
                                                      " stored in <work>/generalization/runs/ (by default a run"
                                                      " stored by an earlier sweep of the same spec, layout and"
                                                      " code is reused)."),
) -> None:
    """The learned spec and its ablations on unseen layouts → <reports>/generalization.md, .csv, figure.

    Every run's report is stored as it ends; a rerun reuses those of exactly the same runs, so an
    interrupted sweep resumes where it stopped."""
    from lfdpipe.config import load_config
    from lfdpipe.evaluate.generalization import VARIANT_LABELS, run_evaluate_generalization

    cfg = load_config(config)
    chosen = None if variants is None else [v.strip() for v in variants.split(",") if v.strip()]
    with _sweep_executor(scheduler, jobs) as executor, _Bars() as bars:
        result, paths = run_evaluate_generalization(cfg, n, seed, jobs, chosen, spec, progress=bars, out=out,
                                                    executor=executor, fresh=fresh)
    for v in result.variants:
        s = result.summary[v]
        lo, hi = s["ci95"]
        _info(f"{VARIANT_LABELS.get(v, v)}: {s['completed']} of {s['n']} layouts completed ({100 * s['completion']:.0f} %,"
              f" 95 % CI {100 * lo:.0f}–{100 * hi:.0f} %), SP_ratio {100 * s['sp_ratio']:.0f} %"
              + (f", {s['grams_per_pass']:.2f} g per pass" if s["passes_made"] else ", no pass made"))
    prov = result.provenance
    from lfdpipe.io import shown_path

    _info(f"{prov['runs']} runs, {prov['reused']} reused from {shown_path(cfg.pipeline.work / 'generalization' / 'runs')};"
          f" {prov['wall_s']:.0f} s wall {_workers(prov, scheduler)} → {paths['md']}, {paths['csv'].name},"
          f" {paths['figure']}")


@evaluate_app.command("bimanual")
@user_errors
def evaluate_bimanual(
    config: Path = CONFIG_OPTION,
    n: Optional[int] = typer.Option(None, "--n", min=1, help="Unseen stirring setups. Default: [evaluate.bimanual]"
                                                             " n (20)."),
    seed: Optional[int] = typer.Option(None, "--seed", min=0, help="Seed of the setup draws, not the demonstrations'"
                                                                   " [source] seed. Default: [evaluate.bimanual]"
                                                                   " seed (1015)."),
    spec: Optional[Path] = typer.Option(None, "--spec", help="Spec to run (lfdpipe.fsm/3). Default: <processed>/fsm.json."),
    jobs: Optional[int] = typer.Option(None, "--jobs", "-j", min=1, help="Worker processes over the setup × mode"
                                                                         " runs. Default: one per core."),
    out: Optional[Path] = typer.Option(None, "--out", "-o", help="Folder of the reports. Default: the pipeline's"
                                                                  " reports."),
) -> None:
    """A skill of several arms on both arms of the stirring world, unseen setups, against a stiff position
    hold and a fixed impedance of the passive arm → <reports>/bimanual.md, .csv, .json (docs/bimanual.md)."""
    from lfdpipe.config import load_config
    from lfdpipe.evaluate.bimanual import run_evaluate_bimanual

    cfg = load_config(config)
    command = " ".join(["lfdpipe evaluate bimanual --config", str(config)]
                       + ([f"--n {n}"] if n is not None else []) + ([f"--seed {seed}"] if seed is not None else [])
                       + ([f"--spec {spec}"] if spec is not None else []) + ([f"--out {out}"] if out is not None else []))
    with _Bars() as bars:
        result, paths = run_evaluate_bimanual(cfg, n, seed, jobs, spec, out, progress=bars, command=command)
    for mode, s in result["summary"].items():
        _info(f"{mode}: completed {100 * s['completed']['mean']:.0f} %, grasped {100 * s['grasped']['mean']:.0f} %,"
              f" coverage {s['coverage']['mean']:.3f}, bowl {s['bowl_displacement_mm']['mean']:.1f} mm /"
              f" {s['bowl_rotation_deg']['mean']:.1f} deg, passive peak {s['peak_force_passive_n']['mean']:.1f} N")
    timing = result["timing"]
    _info(f"{len(result['rows'])} runs, {timing['wall_s']:.0f} s wall over {timing['jobs']} worker(s) → {paths['md']},"
          f" {paths['csv'].name}, {paths['json'].name}")


@evaluate_app.command("transport")
@user_errors
def evaluate_transport(
    config: Path = CONFIG_OPTION,
    n: Optional[int] = typer.Option(None, "--n", min=1, help="Random runs, each in every mode. Default: "
                                                             "[evaluate.transport] n (50)."),
    seed: Optional[int] = typer.Option(None, "--seed", min=0, help="Seed of the scenarios. Default: "
                                                                   "[evaluate.transport] seed (1017)."),
    spec: Optional[Path] = typer.Option(None, "--spec", help="Spec to run (lfdpipe.transport/1). Default: "
                                                             "[evaluate.transport] spec, else <processed>/transport.json."),
    out: Optional[Path] = typer.Option(None, "--out", "-o", help="Folder of the report. Default: the pipeline's"
                                                                  " reports."),
) -> None:
    """The joint-transport skill (FSM + admittance + vision PD) over random runs, against the passive follower
    and vision only, and equal collaboration → <reports>/report.md, runs.csv, summary.json, figures/
    (docs/joint-transport.md)."""
    from lfdpipe.config import load_config
    from lfdpipe.transport.evaluate import run_evaluate_transport

    cfg = load_config(config)
    command = " ".join(["lfdpipe evaluate transport --config", str(config)]
                       + ([f"--n {n}"] if n is not None else []) + ([f"--seed {seed}"] if seed is not None else [])
                       + ([f"--spec {spec}"] if spec is not None else []) + ([f"--out {out}"] if out is not None else []))
    with _Bars() as bars:
        result, paths = run_evaluate_transport(cfg, n, seed, spec, out, progress=bars, command=command)
    for mode, s in result["summary"].items():
        _info(f"{mode}: ball kept {100 * s['ball_kept']['share']:.0f} %, RMS {s['ball_rms_m']['mean']:.3f} m, partner"
              f" {s['partner_mean_n']['mean']:.1f} N mean / {s['partner_peak_n']['mean']:.1f} N peak, robot carries"
              f" {100 * s['robot_weight_share']['mean']:.0f} %")
    _info(f"{len(result['rows'])} runs → {paths['md']}, {paths['csv'].name}, {paths['json'].name}")


@app.command()
@user_errors
def fit(
    config: Path = CONFIG_OPTION,
    out: Optional[Path] = typer.Option(None, "--out", "-o", help="Spec file. Default: <processed>/fsm.json."),
) -> None:
    """Per state: CDS motion, force and stiffness GMR, exit → the FSM spec (fsm.json, validated)."""
    from lfdpipe.config import load_config
    from lfdpipe.fit import run_fit

    cfg = load_config(config)
    with _Bars() as bars:
        spec, report, path = run_fit(cfg, out, progress=bars)
    if isinstance(report, dict):  # several arms
        arms = ", ".join(f"{a.name} {len(a.skill.states)}" for a in spec.arms)
        seconds = sum(sum(r.seconds.values()) for r in report.values())
        _info(f"fitted arms {arms} states and {len(spec.couplings)} couplings in {seconds:.1f} s → {path}")
    else:
        _info(f"fitted {len(spec.states)} states in {sum(report.seconds.values()):.1f} s → {path}")


fsm_app = typer.Typer(help="Check and read FSM specs (fsm.json).", no_args_is_help=True)
app.add_typer(fsm_app, name="fsm")


@fsm_app.command("validate")
@user_errors
def fsm_validate(file: Path = typer.Argument(..., help="An fsm.json.")) -> None:
    """Schema and semantic checks (stability, positive-definite covariances, frames, transitions)."""
    from lfdpipe.fsm.validate import validate_document
    from lfdpipe.io import read_json

    spec, problems = validate_document(read_json(file))
    for line in problems:
        _err(f"Error: {file}: {line}")
    if problems:
        raise typer.Exit(1)
    from lfdpipe.fsm.spec import ArmsSpec

    if isinstance(spec, ArmsSpec):
        states = ", ".join(f"{a.name} {len(a.skill.states)}" for a in spec.arms)
        _info(f"{file}: valid {spec.schema} spec, arms {states} states, {len(spec.couplings)} couplings")
    else:
        _info(f"{file}: valid {spec.schema} spec, {len(spec.states)} states")


@fsm_app.command("show")
@user_errors
def fsm_show(
    file: Path = typer.Argument(..., help="An fsm.json."),
    out: Optional[Path] = typer.Option(None, "--out", "-o", help="Also write the table (Markdown) here."),
) -> None:
    """The states as a table (frame, variable of interest per axis, λ, models, exit), like the paper's Table I."""
    from lfdpipe.errors import InputError
    from lfdpipe.fsm.show import states_table
    from lfdpipe.fsm.validate import validate_document
    from lfdpipe.io import atomic_write_bytes, read_json

    spec, problems = validate_document(read_json(file))
    if spec is None:
        raise InputError(file, f"not a valid spec: {problems[0]} (see `lfdpipe fsm validate`)")
    table = states_table(spec)
    typer.echo(table, nl=False)
    if out is not None:
        atomic_write_bytes(out, table.encode())


simulate_app = typer.Typer(help="The MuJoCo grating world: teacher demonstrations and pictures.",
                           no_args_is_help=True)
app.add_typer(simulate_app, name="simulate")


@simulate_app.command("demos")
@user_errors
def simulate_demos(
    config: Path = CONFIG_OPTION,
    n: Optional[int] = typer.Option(None, "--n", min=1, help="Number of demonstrations. Default: [source] n (18)."),
    seed: Optional[int] = typer.Option(None, "--seed", min=0, help="Seed; the same seed writes the same bytes."
                                                                   " Default: [source] seed (0)."),
    out: Optional[Path] = typer.Option(None, "--out", "-o", help="Folder. Default: [pipeline] raw."),
    jobs: Optional[int] = typer.Option(None, "--jobs", "-j", min=1, help="Worker processes. Default: all cores."),
) -> None:
    """Teacher demonstrations in the MuJoCo world of [source] world (grating; stirring: two arms), as ROS 2 MCAP (ground truth on /lfd/*)."""
    from lfdpipe.config import load_config
    from lfdpipe.sim.demos import run_simulate_stage

    cfg = load_config(config)
    out_dir = out or cfg.pipeline.raw
    with _Bars() as bars:
        results = run_simulate_stage(cfg, n, seed, out_dir, jobs, progress=bars)
    if cfg.source.world == "stirring":
        active = ", ".join(f"{side} {sum(r.active_arm == side for r in results)}" for side in ("right", "left"))
        rounds = sum(r.metrics.get("rounds_completed", 0) for r in results)
        _info(f"wrote {len(results)} stirring demonstrations to {out_dir} (active arm: {active}; {rounds} rounds)")
        return
    total = sum(r.n_passes for r in results)
    ok = sum(r.successful_passes for r in results)
    _info(f"wrote {len(results)} demonstrations to {out_dir}: {ok} of {total} passes successful"
          f" ({100 * ok / max(total, 1):.0f} %)")


@simulate_app.command("render")
@user_errors
def simulate_render(
    out: Path = typer.Option(..., "--out", "-o", help="PNG for a scenario; video (MP4, else WebP) for a recording."),
    recording: Optional[Path] = typer.Option(None, "--recording", help="An MCAP written by `simulate demos`."),
    setup: Optional[int] = typer.Option(None, "--setup", help="Render the scenario of demo INDEX of --seed."),
    seed: int = typer.Option(0, "--seed", help="Seed of --setup."),
) -> None:
    """A picture of the scene (default scenario, or a drawn setup), or a video of a recorded demonstration."""
    from lfdpipe.sim.render import render_recording, render_scenario

    if recording is not None:
        path = render_recording(recording, out)
    else:
        from lfdpipe.sim.scene import Scenario

        scenario = Scenario()
        if setup is not None:
            from lfdpipe.sim.demos import drawn_setup

            scenario, _params = drawn_setup(seed, setup)
        path = render_scenario(scenario, out)
    _info(f"wrote {path}")


@simulate_app.command("scenario")
@user_errors
def simulate_scenario(
    out: Path = typer.Option(..., "--out", "-o", help="A .toml file for one setup, else a folder (<setup>.toml each)."),
    setups: str = typer.Option("0", "--setup", help="Setup indices of --seed, e.g. 3, 0-4 or 0-2,7."),
    seed: int = typer.Option(7, "--seed", help="Seed of the drawn setups (replay's default: 7)."),
) -> None:
    """Write drawn setups as replay scenario files (templates for `replay --scenario`; the same run as --setup)."""
    from lfdpipe.errors import ConfigError
    from lfdpipe.replay.run import Setup, parse_setups
    from lfdpipe.replay.scenario import write_scenario

    try:
        indices = parse_setups(setups)
    except ValueError as exc:
        raise ConfigError(None, f"--setup: {exc}") from None
    if out.suffix.lower() == ".toml" and len(indices) != 1:
        raise ConfigError(None, f"--out {out}: {len(indices)} setups write one file each; give a folder")
    for i in indices:
        setup = Setup(seed, i)
        path = out if out.suffix.lower() == ".toml" else out / f"{setup.name}.toml"
        write_scenario(path, setup.replay_scenario(),
                       f"Setup {i} of seed {seed}: demo {i} of `lfdpipe simulate demos --seed {seed}`; run as a\n"
                       f"scenario it is the same run as `lfdpipe replay --setup {i} --seed {seed}`.")
        _info(f"wrote {path}")


# --- the hand family (docs/object-impedance.md) ----------------------------------------------------------


@simulate_app.command("hand")
@user_errors
def simulate_hand(
    config: Path = CONFIG_OPTION,
    n: Optional[int] = typer.Option(None, "--n", min=1, help="Demonstrations per object. Default: [hand] n (10)."),
    seed: Optional[int] = typer.Option(None, "--seed", min=0, help="Seed; the same seed writes the same bytes."
                                                                   " Default: [hand] seed (0)."),
    out: Optional[Path] = typer.Option(None, "--out", "-o", help="Folder. Default: [pipeline] raw."),
) -> None:
    """The hand world's demonstrations of [hand] task (grasp: perturbed grasps and workspace sweeps) as ROS 2 MCAP (ground truth on /lfd/*)."""
    from lfdpipe.config import load_config
    from lfdpipe.hand.simulate import run_simulate_hand

    cfg = load_config(config)
    with _Bars() as bars:
        results = run_simulate_hand(cfg, n, seed, out, progress=bars)
    _info(f"wrote {len(results)} {cfg.hand.task} recordings to {out or cfg.pipeline.raw}")


hand_app = typer.Typer(help="The hand world's data layer (docs/object-impedance.md).", no_args_is_help=True)
app.add_typer(hand_app, name="hand")


@hand_app.command("ingest")
@user_errors
def hand_ingest(
    config: Path = CONFIG_OPTION,
    raw: Optional[Path] = typer.Option(None, "--raw", help="Folder of the recordings. Default: [pipeline] raw."),
    out: Optional[Path] = typer.Option(None, "--out", "-o", help="Dataset folder. Default: <work>/demos."),
) -> None:
    """Hand recordings (the sensor topics of [hand]) → one HandDemo Parquet file each (never the /lfd/* truth)."""
    from lfdpipe.config import load_config
    from lfdpipe.hand.ingest import run_hand_ingest

    cfg = load_config(config)
    with _Bars() as bars:
        paths = run_hand_ingest(cfg, raw, out, progress=bars)
    _info(f"ingested {len(paths)} hand recordings into {out or cfg.pipeline.demos}")


learn_app = typer.Typer(help="Skills learned from demonstrations: the hand's object-level impedance (docs/object-impedance.md), the joint-transport FSM (docs/joint-transport.md).",
                        no_args_is_help=True)
app.add_typer(learn_app, name="learn")


@learn_app.command("grasp")
@user_errors
def learn_grasp(
    config: Path = CONFIG_OPTION,
    out: Optional[Path] = typer.Option(None, "--out", "-o", help="Spec file. Default: <processed>/grasp.json."),
) -> None:
    """Relative stiffness K = α Σ⁻¹ (eq. 9) and the workspace GMM (eq. 10) per object → grasp.json (lfdpipe.grasp/1, validated)."""
    from lfdpipe.config import load_config
    from lfdpipe.hand.grasp.learn import run_learn_grasp

    cfg = load_config(config)
    with _Bars() as bars:
        spec, path = run_learn_grasp(cfg, out, progress=bars)
    for o in spec.objects:
        kt = ", ".join(f"{v:.0f}" for v in o.stiffness.k_trans)
        kr = ", ".join(f"{v:.3g}" for v in o.stiffness.k_rot)
        _info(f"{o.object}: k_t {kt} N/m, k_r {kr} N·m/rad, workspace {o.workspace.n_components} components")
    _info(f"→ {path}")


@evaluate_app.command("grasp")
@user_errors
def evaluate_grasp(
    config: Path = CONFIG_OPTION,
    n: Optional[int] = typer.Option(None, "--n", min=1, help="Perturbations per object and condition. Default:"
                                                             " [grasp] eval_n (50)."),
    seed: Optional[int] = typer.Option(None, "--seed", min=0, help="Seed of the perturbations. Default: [grasp]"
                                                                   " eval_seed (16)."),
    spec: Optional[Path] = typer.Option(None, "--spec", help="Spec to run. Default: <processed>/grasp.json."),
    out: Optional[Path] = typer.Option(None, "--out", "-o", help="Folder of the report. Default: the pipeline's"
                                                                  " reports."),
) -> None:
    """The grasp spec against the truth (eq. 9 recovery) and under random perturbations (learned vs isotropic stiffness, boundary stiffening on/off) → <reports>/report.md."""
    from lfdpipe.config import load_config
    from lfdpipe.hand.grasp.evaluate import run_evaluate_grasp

    cfg = load_config(config)
    with _Bars() as bars:
        result, paths = run_evaluate_grasp(cfg, n, seed, spec, out, progress=bars)
    for r in result["summary"]:
        _info(f"{r['object']}, {r['stiffness']}, boundary {r['boundary']}: {r['displacement_mm_mean']:.1f} mm,"
              f" {r['rotation_deg_mean']:.1f} deg, dropped {100 * r['drop_rate']:.0f} %")
    _info(f"→ {paths['md']}")


# --- the bulb (issue 16 b; docs/object-impedance.md#the-bulb) ------------------------------------------------

@learn_app.command("bulb")
@user_errors
def learn_bulb(config: Path = CONFIG_OPTION) -> None:
    """Bulb demos → K(φ) and x_r from windowed least squares with eq. 14's constraints → <processed>/bulb.json (lfdpipe.bulb/1, validated) and <work>/bulb_windows.parquet."""
    from lfdpipe.config import load_config
    from lfdpipe.hand.bulb import run_learn_bulb

    cfg = load_config(config)
    with _Bars() as bars:
        spec, paths = run_learn_bulb(cfg, progress=bars)
    st = spec["stiffness"]
    _info(f"K(φ) = {st['k_start']:.4f} N·m/rad up to φ = {st['phi_break']:.3f}, then to {st['k_end']:.4f} at φ = 1 "
          f"({spec['learning']['windows']} windows); wrote {', '.join(str(p) for p in paths)}")


@evaluate_app.command("bulb")
@user_errors
def evaluate_bulb(
    config: Path = CONFIG_OPTION,
    n: Optional[int] = typer.Option(None, "--n", min=1, help="Trials per strategy. Default: [bulb] eval_n (20)."),
    seed: Optional[int] = typer.Option(None, "--seed", min=0, help="Seed of the trials. Default: [bulb] eval_seed."),
    spec: Optional[Path] = typer.Option(None, "--spec", help="A bulb spec. Default: <processed>/bulb.json."),
    out: Optional[Path] = typer.Option(None, "--out", "-o", help="Folder. Default: [pipeline] reports (and then "
                                                                 "report.md too)."),
) -> None:
    """The learned bulb skill: recovery against the demonstrations' truth, and Algorithm 1 (learned K(φ) vs constant stiffness) on unseen starts → <reports>/bulb.{md,json}, bulb_trials.csv, figures/bulb_stiffness.png, report.md."""
    from lfdpipe.config import load_config
    from lfdpipe.evaluate.bulb import run_evaluate_bulb

    cfg = load_config(config)
    with _Bars() as bars:
        result, paths = run_evaluate_bulb(cfg, n, seed, spec, out, progress=bars)
    for name, s in result["summary"].items():
        _info(f"{name}: success {s['success']:.0%}, regrasps {s['regrasps']['mean']:.1f}, "
              f"slips {s['slips']['mean']:.1f}")
    _info(f"wrote {', '.join(str(p) for p in paths.values())}")


# --- joint transport, the learning half (docs/joint-transport.md): dyad runs → primitives → the transport FSM


@simulate_app.command("dyads")
@user_errors
def simulate_dyads(
    config: Path = CONFIG_OPTION,
    n: Optional[int] = typer.Option(None, "--n", min=1, help="Number of runs. Default: [source] n (20)."),
    seed: Optional[int] = typer.Option(None, "--seed", min=0, help="Seed; the same seed writes the same bytes."
                                                                   " Default: [source] seed (0)."),
    out: Optional[Path] = typer.Option(None, "--out", "-o", help="Folder. Default: [pipeline] raw."),
) -> None:
    """Two simulated people carry the table of the joint-transport world (a leader with its own plan, a follower answering its pulls), as ROS 2 MCAP (truth on /lfd/*)."""
    from lfdpipe.config import load_config
    from lfdpipe.sim.transport.dyad import run_simulate_dyads_stage

    cfg = load_config(config)
    with _Bars() as bars:
        paths = run_simulate_dyads_stage(cfg, n, seed, out, progress=bars)
    _info(f"wrote {len(paths)} dyad runs to {out or cfg.pipeline.raw}")


@app.command("segment-primitives")
@user_errors
def segment_primitives(config: Path = CONFIG_OPTION) -> None:
    """The carried table's velocity cut into constant-velocity primitives, per run → <work>/primitives.parquet."""
    from lfdpipe.config import load_config
    from lfdpipe.transport.pipeline import run_segment_primitives

    cfg = load_config(config)
    with _Bars() as bars:
        out = run_segment_primitives(cfg, progress=bars)
    _info(f"→ {out}")


@learn_app.command("transport")
@user_errors
def learn_transport(config: Path = CONFIG_OPTION) -> None:
    """The transport FSM (primitive states, haptic cues) from the primitives and the follower's wrench → <processed>/transport.json."""
    from lfdpipe.config import load_config
    from lfdpipe.transport.pipeline import run_learn_transport

    cfg = load_config(config)
    with _Bars() as bars:
        out = run_learn_transport(cfg, progress=bars)
    _info(f"→ {out}, {cfg.pipeline.reports / 'transport_fsm.md'}")


@evaluate_app.command("primitives")
@user_errors
def evaluate_primitives(config: Path = CONFIG_OPTION) -> None:
    """Primitive boundaries and types against the dyad runs' truth, learned cues against the partner model → <reports>/primitives.md."""
    from lfdpipe.config import load_config
    from lfdpipe.transport.pipeline import run_evaluate_primitives

    cfg = load_config(config)
    with _Bars() as bars:
        out = run_evaluate_primitives(cfg, progress=bars)
    _info(f"→ {out}")


synthetic_app = typer.Typer(help="Seeded kinematic demonstrations recorded as MCAP (fast, physics-free).",
                            no_args_is_help=True)
app.add_typer(synthetic_app, name="synthetic")


@synthetic_app.command("demos")
@user_errors
def synthetic_demos(
    config: Path = typer.Option(..., "--config", "-c", help="Pipeline file; its [ingest] names the topics."),
    n: Optional[int] = typer.Option(None, "--n", min=1, help="Number of demonstrations. Default: [source] n (18)."),
    seed: Optional[int] = typer.Option(None, "--seed", min=0, help="Seed; the same seed writes the same bytes."
                                                                   " Default: [source] seed (0)."),
    out: Optional[Path] = typer.Option(None, "--out", "-o", help="Folder. Default: [pipeline] raw."),
    task: Optional[str] = typer.Option(None, "--task", help="Built-in task: grating, grating_fixed, polish_rack or"
                                                            " scoop. Default: [source] task (grating)."),
) -> None:
    """Write N demonstrations of a built-in task with the pipeline's topics (ground truth on /lfd/*)."""
    from lfdpipe.config import load_config
    from lfdpipe.synthetic import run_synthetic_stage

    cfg = load_config(config)
    out_dir = out or cfg.pipeline.raw
    paths = run_synthetic_stage(cfg, n, seed, out_dir, task)
    _info(f"wrote {len(paths)} demonstrations to {out_dir}")


@synthetic_app.command("primitives")
@user_errors
def synthetic_primitives(
    config: Optional[Path] = typer.Option(None, "--config", "-c",
                                          help="Pipeline file; its [ingest.ee] pose_topic names the topic and its"
                                               " [source] the defaults. Default: none (topic /lwr/ee_pose)."),
    exp: Optional[int] = typer.Option(None, "--exp", min=1, max=3,
                                      help="1 invariant, 2 translated, 3 translated and rotated. Default:"
                                           " [source] exp (3)."),
    n: Optional[int] = typer.Option(None, "--n", min=1, help="Number of series. Default: [source] n (18)."),
    seed: Optional[int] = typer.Option(None, "--seed", min=0, help="Seed; the same seed writes the same bytes."
                                                                   " Default: [source] seed (0)."),
    out: Optional[Path] = typer.Option(None, "--out", "-o", help="Folder. Default: [pipeline] raw (required"
                                                                 " without --config)."),
    primitives: Optional[int] = typer.Option(None, "--primitives", min=1,
                                             help="Instances per series. Default: [source] primitives (6)."),
    scale: Optional[bool] = typer.Option(None, "--scale/--no-scale",
                                         help="Scale durations and sizes (Exp 2, 3). Default: [source] scale"
                                              " (no)."),
    orientation: Optional[str] = typer.Option(None, "--orientation",
                                              help="continuous or rigid: how a rotated instance carries the tool."
                                                   " Default: [source] orientation (continuous)."),
) -> None:
    """Write N series of the primitive-motion benchmark (RoboHow D5.2 Table 2.1) as MCAP (ground truth on /lfd/*)."""
    from lfdpipe.config import load_config
    from lfdpipe.primitives import run_primitives_stage

    cfg = load_config(config) if config is not None else None
    paths = run_primitives_stage(cfg, n, seed, out, exp, primitives=primitives, scale=scale, orientation=orientation)
    _info(f"wrote {len(paths)} series to {paths[0].parent if paths else out}")


def main() -> None:
    """Console-script entry point."""
    app()


if __name__ == "__main__":  # pragma: no cover
    main()
