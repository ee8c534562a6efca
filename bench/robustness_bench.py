"""Robustness benchmark: does the extraction find the task's states on every random draw?

One run of the extraction measures one draw of the demonstrations. This benchmark repeats the
chain over many seeds of each source and reports how often the states found are exactly the
task's, and how good the segmentation points are:

- ``mujoco``: the MuJoCo grating world and its teacher (``lfdpipe simulate demos --config
  pipelines/grating.toml``), seeds 0–19, 18 demos each;
- ``grating``: the kinematic generator's grating task (pipelines/grating_kinematic.toml), 0–19;
- ``polish_rack``, ``scoop``, ``grating_fixed``: the other built-in kinematic tasks
  (pipelines/<task>.toml), seeds 0–9.

Per seed the stages run through the ``lfdpipe`` command itself (in-process, the same argument
lists a user types): ``ingest`` → ``align`` → ``criteria`` → ``segment`` → ``evaluate
segmentation``, in a throw-away work folder, with a copy of the source's pipeline file whose
``[pipeline]`` folders point there. Recorded per seed: the states found (frame and variable of
interest per axis x y z, ``P`` position / ``F`` force, e.g. ``grater PPP | grater PPF | bowl
PPP``), whether they are exactly the expected states, boundary precision / recall / F (pooled over
the demos, ± the pipeline's ``[evaluate] tolerance_s``, 1 s by default), mean absolute boundary
error (s), V-measure, and the wall-clock time of the five stages (s).

Raw recordings are cached in ``<cache>/<source>/seed_XX/raw`` (``--cache``, else the environment
variable ``LFDPIPE_BENCH_CACHE``, else ``data/bench/robustness``) and re-used when their marker
file ``.complete`` is there, names the generator version the source has now
(:meth:`Source.generator_version`: ``lfdpipe.synthetic.GENERATOR_VERSION`` or
``lfdpipe.sim.demos.GENERATOR_VERSION``, both including the recorder's
``lfdpipe.sim.record.RECORDER_VERSION``) and every recording it lists is present with its size (else
the seed is generated again, under a lock that a second run on the same cache waits for); a run with
a non-default ``--n-demos`` uses ``<source>_n<N>``. Recordings of an older generator or recorder, or
under a marker that names no version (runs before the version was recorded), are never re-used; a
change to the MuJoCo world or teacher that changes the recordings must bump
``lfdpipe.sim.demos.GENERATOR_VERSION``. Stage outputs are always recomputed, since the point is to
measure the current code.

Run: ``python -m bench.robustness_bench --out reports/bench/robustness.md`` (the MuJoCo
recordings take ≈ 1 min of CPU per seed the first time, the kinematic ones a few seconds; the
extraction ≈ 5–10 s per seed of 18 demos).
``--prepare`` only fills the cache.
"""

from __future__ import annotations

import argparse
import csv
import fcntl
import io
import json
import os
import shutil
import statistics
import sys
import tempfile
import time
from collections import Counter
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Sequence

REPO = Path(__file__).resolve().parents[1]
DEFAULT_CACHE = Path("data/bench/robustness")
CACHE_ENV = "LFDPIPE_BENCH_CACHE"
MARKER = ".complete"
VARIABLE_LETTER = {"position": "P", "force": "F", "orientation": "O"}
# The paper's three states of the grating task (section IV), which the MuJoCo world demonstrates.
GRATING_STATES = ("grater PPP", "grater PPF", "bowl PPP")


@dataclass(frozen=True)
class Source:
    """Where one benchmark source's demonstrations come from.

    Attributes
    ----------
    name : str
        Source name (report rows, cache folder).
    pipeline : str
        Pipeline file, relative to the repository root.
    command : str
        ``"simulate"`` (MuJoCo world) or ``"synthetic"`` (kinematic generator).
    task : str or None
        The built-in kinematic task (``lfdpipe synthetic demos --task``); None for ``simulate``.
    seeds : tuple of int
        Default seeds.
    n_demos : int
        Default demonstrations per seed.
    """

    name: str
    pipeline: str
    command: str
    task: str | None
    seeds: tuple[int, ...]
    n_demos: int = 18

    def generator_version(self) -> str:
        """The version of the recordings this source's generator writes now (the cache's key)."""
        if self.command == "simulate":
            from lfdpipe.sim.demos import GENERATOR_VERSION
        else:
            from lfdpipe.synthetic import GENERATOR_VERSION
        return GENERATOR_VERSION

    def expected(self) -> tuple[str, ...]:
        """The states the extraction should find, as ``"<frame> <XYZ letters>"`` strings."""
        if self.task is None:
            return GRATING_STATES
        from lfdpipe.synthetic import TASKS

        return expected_states(TASKS[self.task])


SOURCES: dict[str, Source] = {s.name: s for s in (
    Source("mujoco", "pipelines/grating.toml", "simulate", None, tuple(range(20))),
    Source("grating", "pipelines/grating_kinematic.toml", "synthetic", "grating", tuple(range(20))),
    Source("polish_rack", "pipelines/polish_rack.toml", "synthetic", "polish_rack", tuple(range(10))),
    Source("scoop", "pipelines/scoop.toml", "synthetic", "scoop", tuple(range(10))),
    Source("grating_fixed", "pipelines/grating_fixed.toml", "synthetic", "grating_fixed", tuple(range(10))),
)}

ROW_FIELDS = ("source", "seed", "n_demos", "demos_used", "states", "n_states", "expected", "exact", "precision", "recall",
              "f_measure", "mean_abs_error_s", "v_measure", "stages_s", "generated_s", "error")


# ------------------------------------------------------------------------------ expected states

def expected_states(task) -> tuple[str, ...]:
    """The constraint states a kinematic task's phases imply.

    A :class:`~lfdpipe.synthetic.Reach` is its frame with position on every axis (``PPP``); a
    :class:`~lfdpipe.synthetic.Press` is its frame with position on x and y and force on z, the
    press normal (``PPF``). Consecutive phases with the same frame and variables are one state,
    since the segmenter joins them. A reach to a ``fixed`` object (clamped to the robot's base) is
    expected in ``base``: the two frames are one constant transform apart, they tie, and a tie of
    position-only states goes to the earlier frame; a press on it stays in the object's frame,
    whose normal is an axis.

    Parameters
    ----------
    task : lfdpipe.synthetic.SyntheticTask

    Returns
    -------
    tuple of str
        ``"<frame> <letters x y z>"`` per state, in order.
    """
    from lfdpipe.synthetic import Press

    states: list[str] = []
    for phase in task.phases:
        press = isinstance(phase, Press)
        layout = task.objects.get(phase.frame)
        frame = "base" if layout is not None and layout.fixed and not press else phase.frame
        s = f"{frame} {'PPF' if press else 'PPP'}"
        if not states or states[-1] != s:
            states.append(s)
    return tuple(states)


def state_strings(segments: dict[str, Any]) -> tuple[str, ...]:
    """The states of a ``segments.json`` document as ``"<frame> <letters x y z>"`` strings."""
    out = []
    for s in segments["states"]:
        letters = "".join(VARIABLE_LETTER.get(s["variables"][a], s["variables"][a][:1].upper()) for a in "xyz")
        out.append(f"{s['frame']} {letters}")
    return tuple(out)


def is_exact(found: Sequence[str], expected: Sequence[str]) -> bool:
    """True when the states found are the expected ones: same count, order, frames and variables."""
    return tuple(found) == tuple(expected)


# ----------------------------------------------------------------------------------- the cache

def cache_root(arg: str | Path | None) -> Path:
    """``--cache``, else ``$LFDPIPE_BENCH_CACHE``, else ``data/bench/robustness`` (relative to the cwd)."""
    if arg is not None:
        return Path(arg)
    return Path(os.environ.get(CACHE_ENV) or DEFAULT_CACHE)


def raw_dir(cache: Path, source: Source, seed: int, n_demos: int) -> Path:
    """``<cache>/<source>[_n<N>]/seed_XX/raw``: the suffix only for a non-default demo count."""
    key = source.name if n_demos == source.n_demos else f"{source.name}_n{n_demos}"
    return cache / key / f"seed_{seed:02d}" / "raw"


def _lfdpipe(args: list[str]) -> None:
    """Run one ``lfdpipe`` command in this process; raise RuntimeError with its output on failure."""
    from typer.testing import CliRunner

    from lfdpipe.cli import app

    result = CliRunner().invoke(app, ["-q", *args])
    if result.exit_code != 0:
        tail = (result.output or "").strip().splitlines()[-3:]
        if result.exception is not None and not isinstance(result.exception, SystemExit):
            tail.append(f"{type(result.exception).__name__}: {result.exception}")
        raise RuntimeError(f"lfdpipe {args[0]} {args[1] if args[1][:1] != '-' else ''}".rstrip()
                           + " failed: " + " / ".join(tail))


def is_complete(raw: Path, n_demos: int) -> bool:
    """True when ``raw`` holds a finished generation of ``n_demos`` recordings by the current generator.

    The marker must be there, name a source of :data:`SOURCES` and the generator version that source
    has now (``generator_version``; a marker without one is from a run before versions were recorded,
    so stale), and list ``n_demos`` files, each present with the size it was written with. A folder
    that fails this (e.g. files deleted after the marker was written, or recordings of an older
    generator) is generated again.
    """
    try:
        marker = json.loads((raw / MARKER).read_text())
    except (OSError, ValueError):
        return False
    source = SOURCES.get(marker.get("source")) if isinstance(marker, dict) else None
    if source is None or marker.get("generator_version") != source.generator_version():
        return False
    files = marker.get("files")
    if not isinstance(files, dict):
        return False
    return len(files) == n_demos and all((raw / f).is_file() and (raw / f).stat().st_size == size
                                         for f, size in files.items())


def ensure_raw(cache: Path, source: Source, seed: int, n_demos: int) -> tuple[Path, float | None]:
    """The cached recordings of ``source`` and ``seed``, generated first when not complete.

    Generation writes into ``raw.partial`` and renames it to ``raw`` once the marker (with the
    name and size of every recording) is written, so an interrupted run leaves nothing that looks
    complete (see :func:`is_complete`). It holds an exclusive lock on ``seed_XX/.lock`` meanwhile,
    so a second benchmark on the same cache waits for the seed and then re-uses it instead of
    generating it again.

    Returns
    -------
    (Path, float or None)
        The raw folder, and the generation time (s) or None when the cache was used.

    Raises
    ------
    RuntimeError
        The generator failed, or did not leave ``n_demos`` recordings.
    """
    raw = raw_dir(cache, source, seed, n_demos)
    if is_complete(raw, n_demos):
        return raw, None
    raw.parent.mkdir(parents=True, exist_ok=True)
    with open(raw.parent / ".lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if is_complete(raw, n_demos):  # made by another run while this one waited
            return raw, None
        return raw, _generate(raw, source, seed, n_demos)


def _generate(raw: Path, source: Source, seed: int, n_demos: int) -> float:
    """Write the recordings into ``raw`` (see :func:`ensure_raw`); returns the time taken (s)."""
    from lfdpipe import __version__

    partial = raw.with_name("raw.partial")
    shutil.rmtree(partial, ignore_errors=True)
    partial.mkdir(parents=True)
    args = [source.command, "demos", "--config", str(REPO / source.pipeline), "--n", str(n_demos),
            "--seed", str(seed), "--out", str(partial)]
    if source.command == "simulate":
        args += ["--jobs", "1"]
    else:
        args += ["--task", str(source.task)]
    start = time.perf_counter()
    _lfdpipe(args)
    seconds = time.perf_counter() - start
    files = {p.name: p.stat().st_size for p in sorted(partial.glob("demo_*.mcap"))}
    if len(files) != n_demos:
        raise RuntimeError(f"{partial}: {len(files)} recordings after generating {n_demos}")
    (partial / MARKER).write_text(json.dumps({
        "source": source.name, "generator_version": source.generator_version(), "seed": seed, "n_demos": n_demos,
        "command": "lfdpipe " + " ".join(a for a in args if a not in ("--out", str(partial))),
        "lfdpipe_version": __version__, "seconds": round(seconds, 1), "files": files}, indent=1) + "\n")
    shutil.rmtree(raw, ignore_errors=True)
    partial.rename(raw)
    return seconds


# ---------------------------------------------------------------------------------- one seed

def _pipeline_body(text: str) -> str:
    """A pipeline file's text without its ``[pipeline]`` table (every other section kept as written)."""
    out, skipping = [], False
    for line in text.splitlines(keepends=True):
        head = line.strip()
        if head.startswith("["):
            skipping = head == "[pipeline]"
        if not skipping:
            out.append(line)
    return "".join(out)


def run_stages(work: Path, pipeline: Path, raw: Path):
    """``ingest`` → ``align`` → ``criteria`` → ``segment`` → ``evaluate segmentation`` on ``raw``.

    The stages run with a copy of ``pipeline`` in ``work`` whose folders all lie in ``work``
    (recordings: ``raw``). Returns the copy's parsed :class:`~lfdpipe.config.PipelineConfig`.
    """
    from bench.common import write_pipeline_file
    from lfdpipe.config import load_config

    name = load_config(pipeline).pipeline.name
    config = write_pipeline_file(work, name, _pipeline_body(pipeline.read_text()), raw=raw.resolve())
    for stage in (["ingest", "--jobs", "1"], ["align"], ["criteria"], ["segment"], ["evaluate", "segmentation"]):
        _lfdpipe([*stage, "--config", str(config)])
    return load_config(config)


_WARM = False


def warm_up() -> None:
    """Run the stages once per process on 3 small kinematic grating demos, untimed.

    The first call of the extraction in a process compiles its numba kernels (≈ 15 s on this
    machine); without this, the first seed of every worker would carry that cost in its time.
    """
    global _WARM
    if _WARM:
        return
    _WARM = True
    source = SOURCES["grating"]
    with tempfile.TemporaryDirectory(prefix="robustness_warmup_") as tmp:
        raw = Path(tmp) / "raw"
        try:
            _lfdpipe(["synthetic", "demos", "--config", str(REPO / source.pipeline), "--task", "grating",
                      "--n", "3", "--seed", "0", "--out", str(raw)])
            run_stages(Path(tmp), REPO / source.pipeline, raw)
        except RuntimeError:  # a stage that fails here fails again, and is reported, in the seed itself
            pass


def run_seed(source_name: str, seed: int, n_demos: int, cache: str, keep_work: str | None = None,
             prepare_only: bool = False) -> dict[str, Any]:
    """Generate (or re-use) one seed's recordings and run the extraction on them.

    Parameters
    ----------
    source_name : str
        A key of :data:`SOURCES`.
    seed : int
        Seed of the recordings.
    n_demos : int
        Demonstrations per seed.
    cache : str
        Cache root (see :func:`cache_root`).
    keep_work : str, optional
        Keep the stage outputs in ``<keep_work>/<source>/seed_XX`` instead of a temporary folder.
    prepare_only : bool
        Only fill the cache; no stages.

    Returns
    -------
    dict
        One report row (keys :data:`ROW_FIELDS`); a stage that fails leaves its message in
        ``error`` and the metrics empty.
    """
    source = SOURCES[source_name]
    expected = source.expected()
    row: dict[str, Any] = {k: "" for k in ROW_FIELDS}
    row.update(source=source.name, seed=seed, n_demos=n_demos, expected=" | ".join(expected), exact=False)
    try:
        raw, generated = ensure_raw(Path(cache), source, seed, n_demos)
    except Exception as exc:  # a failed draw is a result of the benchmark, not its end
        row["error"] = f"generate: {exc}"
        return row
    row["generated_s"] = "" if generated is None else round(generated, 1)
    if prepare_only:
        return row

    warm_up()
    pipeline = REPO / source.pipeline
    tmp = None
    if keep_work is None:
        tmp = tempfile.TemporaryDirectory(prefix=f"robustness_{source.name}_{seed:02d}_")
        work = Path(tmp.name)
    else:
        work = Path(keep_work) / source.name / f"seed_{seed:02d}"
        shutil.rmtree(work, ignore_errors=True)
        work.mkdir(parents=True)
    try:
        start = time.perf_counter()
        cfg = run_stages(work, pipeline, raw)
        row["stages_s"] = round(time.perf_counter() - start, 1)
        doc = json.loads(cfg.pipeline.segments.read_text())
        found = state_strings(doc)
        row.update(states=" | ".join(found), n_states=len(found), demos_used=len(doc["demos"]),
                   exact=is_exact(found, expected) and len(doc["demos"]) == n_demos)
        if row["demos_used"] != n_demos:  # a draw measured on fewer demos than it has is not this draw
            row["error"] = f"{row['demos_used']} of {n_demos} demonstrations segmented"
        with open(cfg.pipeline.reports / "segmentation.csv", newline="") as fh:
            pooled = next(r for r in csv.DictReader(fh) if r["demo"] == "pooled")
        for k in ("precision", "recall", "f_measure", "mean_abs_error_s", "v_measure"):
            row[k] = float(pooled[k])
    except Exception as exc:
        row["error"] = row["error"] or str(exc)
    finally:
        if tmp is not None:
            tmp.cleanup()
    return row


def run_all(jobs: list[tuple[str, int]], n_demos: dict[str, int], cache: Path, workers: int = 1,
            keep_work: str | None = None, prepare_only: bool = False, log=print) -> list[dict[str, Any]]:
    """Run :func:`run_seed` for every ``(source, seed)``, on ``workers`` processes; rows in job order."""
    args = [(s, seed, n_demos[s], str(cache), keep_work, prepare_only) for s, seed in jobs]
    rows: list[dict[str, Any]] = []

    def note(r: dict[str, Any]) -> None:
        what = ("cached" if r["generated_s"] == "" else f"generated in {r['generated_s']} s") if prepare_only else (
            f"{r['states'] or '-'} exact={r['exact']} F={_fmt(r['f_measure'])} in {r['stages_s'] or '-'} s")
        log(f"{r['source']} seed {r['seed']:>2}: {what}" + (f"  ERROR {r['error']}" if r["error"] else ""))

    if workers <= 1:
        for a in args:
            rows.append(run_seed(*a))
            note(rows[-1])
    else:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            for r in pool.map(run_seed, *zip(*args)):
                rows.append(r)
                note(r)
    return rows


# ------------------------------------------------------------------------------------ report

def _fmt(x: Any, digits: int = 3) -> str:
    if isinstance(x, float):
        return "–" if x != x else f"{x:.{digits}f}"  # NaN: no boundary detected, or none matched
    return str(x)


def _cell(text: str) -> str:
    """A Markdown table cell: pipes escaped (GFM renders ``\\|`` as ``|``, also in code spans)."""
    return text.replace("|", "\\|")


def _mean_sd(xs: list[float]) -> str:
    if not xs:
        return "–"
    sd = statistics.stdev(xs) if len(xs) > 1 else 0.0
    return f"{statistics.fmean(xs):.3f} ± {sd:.3f}"


def summary_rows(rows: list[dict[str, Any]]) -> list[list[str]]:
    """One summary row per source: seeds, share exactly right, F mean ± SD and min, MAE, state counts."""
    out = []
    for name in dict.fromkeys(r["source"] for r in rows):
        rs = [r for r in rows if r["source"] == name]
        ok = [r for r in rs if not r["error"]]
        f = [r["f_measure"] for r in ok]
        mae = [r["mean_abs_error_s"] for r in ok if r["mean_abs_error_s"] == r["mean_abs_error_s"]]  # drop NaN
        exact = sum(bool(r["exact"]) for r in rs)
        counts = Counter(r["n_states"] for r in ok)
        dist = ", ".join(f"{k}: {counts[k]}" for k in sorted(counts))
        out.append([name, str(len(rs)), f"{exact}/{len(rs)} ({100 * exact / len(rs):.0f} %)", _mean_sd(f),
                    f"{min(f):.3f}" if f else "–", _mean_sd(mae), dist or "–", str(len(rs) - len(ok)),
                    _cell(rs[0]["expected"])])
    return out


def to_markdown(rows: list[dict[str, Any]], header: str) -> str:
    """The report: a summary per source, then every seed."""
    from bench.common import table

    summary = table(["source", "seeds", "exactly right", "boundary F (mean ± SD)", "min F",
                     "MAE s (mean ± SD)", "states: seeds", "failed", "expected states"], summary_rows(rows))
    per_seed = table(["source", "seed", "demos", "states found", "exact", "P", "R", "F", "MAE (s)", "V",
                      "time (s)", "error"],
                     [[r["source"], r["seed"], r["demos_used"] if r["demos_used"] != "" else f"({r['n_demos']})", _cell(f"`{r['states']}`") if r["states"] else "–",
                       "yes" if r["exact"] else "no", _fmt(r["precision"]), _fmt(r["recall"]), _fmt(r["f_measure"]),
                       _fmt(r["mean_abs_error_s"], 2), _fmt(r["v_measure"]), r["stages_s"],
                       _cell(r["error"])] for r in rows])
    return f"{header}\n\n## Per source\n\n{summary}\n\n## Per seed\n\n{per_seed}\n"


def to_csv(rows: list[dict[str, Any]]) -> str:
    """The per-seed rows as CSV (columns :data:`ROW_FIELDS`)."""
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(ROW_FIELDS))
    writer.writeheader()
    writer.writerows(rows)
    return buf.getvalue()


def parse_seeds(text: str) -> tuple[int, ...]:
    """``"0-4,7,9"`` → (0, 1, 2, 3, 4, 7, 9)."""
    seeds: list[int] = []
    for part in text.split(","):
        part = part.strip()
        if "-" in part:
            lo, hi = part.split("-", 1)
            seeds.extend(range(int(lo), int(hi) + 1))
        elif part:
            seeds.append(int(part))
    return tuple(dict.fromkeys(seeds))


def main(argv: Iterable[str] | None = None) -> int:
    from bench.common import machine, write_report
    from lfdpipe.io import atomic_write_bytes

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default="reports/bench/robustness.md", help="Markdown report; the CSV goes beside it.")
    ap.add_argument("--sources", default=",".join(SOURCES), help=f"Comma-separated, of: {', '.join(SOURCES)}.")
    ap.add_argument("--seeds", default=None, help="Seeds for every source, e.g. 0-4,7 (default: each source's).")
    ap.add_argument("--n-demos", type=int, default=None, help="Demonstrations per seed (default: 18).")
    ap.add_argument("--cache", default=None, help=f"Raw cache (default: ${CACHE_ENV} or {DEFAULT_CACHE}).")
    ap.add_argument("--jobs", type=int, default=1, help="Worker processes over seeds (default 1).")
    ap.add_argument("--keep-work", default=None, help="Keep each seed's stage outputs under this folder.")
    ap.add_argument("--prepare", action="store_true", help="Only generate the missing raw recordings.")
    a = ap.parse_args(list(argv) if argv is not None else None)

    names = [s.strip() for s in a.sources.split(",") if s.strip()]
    unknown = [s for s in names if s not in SOURCES]
    if unknown:
        ap.error(f"--sources: unknown {unknown} (expected some of: {', '.join(SOURCES)})")
    seeds = parse_seeds(a.seeds) if a.seeds else None
    jobs = [(s, seed) for s in names for seed in (seeds if seeds is not None else SOURCES[s].seeds)]
    n_demos = {s: a.n_demos or SOURCES[s].n_demos for s in names}
    cache = cache_root(a.cache)
    start = time.perf_counter()
    rows = run_all(jobs, n_demos, cache, workers=a.jobs, keep_work=a.keep_work, prepare_only=a.prepare)
    if a.prepare:
        return int(any(r["error"] for r in rows))
    wall = time.perf_counter() - start

    header = "\n\n".join([
        "# Robustness of the extraction over random draws",
        machine(["numpy", "scipy", "mujoco"]),
        f"Every seed is a fresh draw of {', '.join(sorted({str(v) for v in n_demos.values()}))} demonstrations "
        "(layouts, tempo, force, tremor, pass counts, noise), run through `lfdpipe ingest`, `align`, `criteria`, "
        "`segment` and `evaluate segmentation` with the source's pipeline file. Sources: "
        + "; ".join(f"`{s}` ({SOURCES[s].pipeline}"
                    + (f", `synthetic demos --task {SOURCES[s].task}`)" if SOURCES[s].task else ", `simulate demos`)")
                    for s in names) + ".",
        "States are written `<frame> <variable of interest on x y z>` (P position, F force) and are "
        "*exactly right* when count, order, frames and variables all equal the expected states, on all of the "
        "seed's demonstrations (demos: the number segmented). P, R, F: "
        "boundary precision, recall and F-measure pooled over the demos of the seed (a detected boundary within "
        "the pipeline's tolerance, 1 s, of a true phase change is a hit); MAE: mean absolute error of the "
        "matched boundaries (s); V: V-measure of the per-sample state labels against the phases; time: the "
        "five stages' wall-clock time in one process (s), after an untimed warm-up that compiles the numba "
        "kernels. "
        "States: seeds counts the seeds by the number of states found, e.g. `3: 17, 4: 3`. "
        "Failed: seeds where a stage stopped with an error (listed in the per-seed table; not exactly right). "
        f"{len(rows)} seeds in {wall:.0f} s with {a.jobs} worker(s); raw recordings from the cache `{cache}`. "
        f"Per-seed CSV: `{Path(a.out).with_suffix('.csv').name}` beside this file.",
    ])
    write_report(a.out, to_markdown(rows, header))
    atomic_write_bytes(Path(a.out).with_suffix(".csv"), to_csv(rows).encode())
    return 0


if __name__ == "__main__":
    sys.exit(main())
