"""Scaling out: ``lfdpipe batch`` over 8 folders and a 16-layout generalisation sweep, serial against Dask.

Side by side in one run on the same machine:

- **batch**: 8 folders of kinematic grating demonstrations (6 each, seeds 100–107), the
  pipeline ``pipelines/grating_kinematic.toml`` up to ``fit``. Two serial references: the same
  folder tasks one after another in this process (warm: it has imported and compiled everything
  on a folder first; the best a serial run can do), and a shell loop, ``lfdpipe run`` in a fresh
  process per folder (what a user writes without ``batch``: every process pays its imports and
  compilation). Then ``run_batch`` on a ``LocalCluster`` of 1 and of 2 workers (fresh worker
  processes, which pay their imports and compilation once each: that is part of what a batch
  costs). The machine's own limit for 2 workers: two fresh plain processes at once, each running
  half of the folders one after another (no Dask; the folders dealt largest first, as the batch
  starts them). Every run starts from empty work folders (each row has its own).
- **sweep**: ``evaluate generalization`` of the test fixture spec on 16 layouts, the spec only:
  serial, a process pool of 2 and a 2-worker ``LocalCluster`` (``executor=client.get_executor()``).
- **scheduler overhead**: 200 no-op tasks through the 2-worker cluster's executor, per task,
  against the mean task of the batch.

Run: ``python -m bench.batch_bench --out reports/bench/batch.md``.
"""

from __future__ import annotations

import argparse
import functools
import os
import shutil
import tempfile
import time
from pathlib import Path

from bench.common import machine, table, write_report

REPO = Path(__file__).resolve().parents[1]
SPEC = REPO / "tests" / "fixtures" / "fsm_grating_mujoco_seed0.json"
N_FOLDERS = 8
N_DEMOS = 6
N_LAYOUTS = 16
UNTIL = "fit"
SHELL = "serial, a fresh `lfdpipe run` per folder"
PLAIN = "two plain processes at once (no Dask: the limit)"


def _noop(x: int) -> int:
    return x


def _folders(tmp: Path) -> Path:
    from lfdpipe.config import load_config
    from lfdpipe.synthetic import GRATING_TASK, generate

    root = tmp / "sessions"
    ingest = load_config(REPO / "pipelines" / "grating_kinematic.toml").ingest
    for i in range(N_FOLDERS):
        generate(GRATING_TASK, ingest, n=N_DEMOS, seed=100 + i, out_dir=root / f"s{i}")
    return root


def _pipeline(tmp: Path, name: str) -> Path:
    path = tmp / f"{name}.toml"
    path.write_text(f'[pipeline]\nextends = "{REPO / "pipelines" / "grating_kinematic.toml"}"\n'
                    f'raw = "{tmp / "unused"}"\nwork = "{tmp / name / "work"}"\n'
                    f'processed = "{tmp / name / "processed"}"\nreports = "{tmp / name / "reports"}"\n')
    return path


def shell_loop(tmp: Path, root: Path) -> float:
    """Wall time of ``lfdpipe run`` in a fresh process per folder, one after another, s."""
    import subprocess
    import sys

    from lfdpipe.batch import folder_pipeline, folders
    from lfdpipe.config import load_config
    from lfdpipe.parallel import JOBS_ENV

    path = _pipeline(tmp, "shell")
    cfg = load_config(path)
    files = [folder_pipeline(cfg, path, f) for f in folders(root)]
    env = {**os.environ, JOBS_ENV: "1"}
    t0 = time.perf_counter()
    for f in files:
        subprocess.run([str(Path(sys.executable).parent / "lfdpipe"), "--quiet", "run", str(f), "--until", UNTIL],
                       check=True, env=env, cwd=REPO)
    return time.perf_counter() - t0


def serial_folders(pipeline: str, root: str) -> None:
    """Run every folder of ``root`` in this process, one after another (a plain worker of the limit row)."""
    from lfdpipe.batch import run_batch
    from lfdpipe.cli import batch_task
    from lfdpipe.config import load_config

    results = run_batch(load_config(Path(pipeline)), Path(pipeline), Path(root),
                        functools.partial(batch_task, until=UNTIL), None)
    assert all(r.status == "done" for r in results), [r.error for r in results]


def two_plain_processes(tmp: Path, root: Path) -> float:
    """Wall time of two fresh processes at once, each running half of the folders serially, s."""
    import subprocess
    import sys

    from lfdpipe.batch import folders, largest_first

    subs = folders(root)
    halves = [tmp / "halves" / str(h) for h in (0, 1)]
    for h in halves:
        h.mkdir(parents=True)
    for rank, k in enumerate(largest_first(subs)):  # dealt largest first: 0, 1, 0, 1, ...
        (halves[rank % 2] / subs[k].name).symlink_to(subs[k].resolve(), target_is_directory=True)
    path = _pipeline(tmp, "plain")
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
    code = "import sys; from bench.batch_bench import serial_folders; serial_folders(sys.argv[1], sys.argv[2])"
    t0 = time.perf_counter()
    procs = [subprocess.Popen([sys.executable, "-c", code, str(path), str(h)], env=env, cwd=REPO) for h in halves]
    if any(p.wait() for p in procs):
        raise RuntimeError("a plain process of the limit row failed")
    return time.perf_counter() - t0


def bench_batch(tmp: Path) -> tuple[list[list[object]], float, dict[str, float]]:
    from lfdpipe.batch import run_batch
    from lfdpipe.cli import batch_task
    from lfdpipe.cluster import dask_client
    from lfdpipe.config import load_config

    root = _folders(tmp)
    task = functools.partial(batch_task, until=UNTIL)
    warm = _pipeline(tmp, "warmup")
    run_batch(load_config(warm), warm, root, task, None)  # this process: imports and compilation, once
    rows, times = [], {}
    warm_label = "serial, one process (warm)"
    for label, workers in ((warm_label, None), (SHELL, "shell"), ("LocalCluster, 1 worker", 1),
                           (PLAIN, "plain"), ("LocalCluster, 2 workers", 2)):
        if workers == "shell":
            wall = times[label] = shell_loop(tmp, root)
            rows.append([label, f"{wall:.1f}", f"{wall / N_FOLDERS:.1f}", f"{times[warm_label] / wall:.2f}×", "1.00×"])
            continue
        if workers == "plain":
            wall = times[label] = two_plain_processes(tmp, root)
            rows.append([label, f"{wall:.1f}", f"{wall / N_FOLDERS:.1f}", f"{times[warm_label] / wall:.2f}×",
                         f"{times[SHELL] / wall:.2f}×"])
            continue
        path = _pipeline(tmp, f"run_{workers}")
        cfg = load_config(path)
        t0 = time.perf_counter()
        if workers is None:
            results = run_batch(cfg, path, root, task, None)
        else:
            with dask_client(None, n_workers=workers) as client:
                t0 = time.perf_counter()  # the cluster's start (≈ 1 s) is reported apart
                results = run_batch(cfg, path, root, task, client.get_executor())
        wall = time.perf_counter() - t0
        assert all(r.status == "done" for r in results), [r.error for r in results]
        times[label] = wall
        shell = times.get(SHELL)
        rows.append([label, f"{wall:.1f}", f"{wall / N_FOLDERS:.1f}", f"{times[warm_label] / wall:.2f}×",
                     "–" if shell is None else f"{shell / wall:.2f}×"])
    mean_task = times[warm_label] / N_FOLDERS
    return rows, mean_task, times


def bench_sweep(tmp: Path) -> list[list[object]]:
    from concurrent.futures import ProcessPoolExecutor

    from lfdpipe.cluster import dask_client
    from lfdpipe.evaluate.generalization import draw_layouts, evaluate_generalization
    from lfdpipe.replay.run import load_spec

    spec = load_spec(SPEC)
    layouts, _ = draw_layouts(N_LAYOUTS, 12)
    specs = {"amp": spec}
    rows, serial = [], None
    for label in ("serial, one process", "process pool, 2", "LocalCluster, 2 workers"):
        t0 = time.perf_counter()
        if label.startswith("serial"):
            out = evaluate_generalization(spec, layouts, ["amp"], specs, None)
        elif label.startswith("process"):
            with ProcessPoolExecutor(2) as pool:
                out = evaluate_generalization(spec, layouts, ["amp"], specs, pool)
        else:
            with dask_client(None, n_workers=2) as client:
                t0 = time.perf_counter()
                out = evaluate_generalization(spec, layouts, ["amp"], specs, client.get_executor())
        wall = time.perf_counter() - t0
        serial = serial or wall
        completed = sum(r["completed"] for r in out[0])
        rows.append([label, f"{wall:.1f}", f"{wall / N_LAYOUTS:.1f}", f"{serial / wall:.2f}×", f"{completed} / {N_LAYOUTS}"])
    return rows


def bench_overhead(mean_task_s: float) -> list[list[object]]:
    from lfdpipe.cluster import dask_client

    with dask_client(None, n_workers=2) as client:
        ex = client.get_executor()
        list(ex.map(_noop, range(20)))  # warm
        t0 = time.perf_counter()
        futures = [ex.submit(_noop, i) for i in range(200)]
        [f.result() for f in futures]
        per_task = (time.perf_counter() - t0) / 200
    return [["200 no-op tasks, 2 workers", f"{1000 * per_task:.2f} ms", f"{mean_task_s:.1f} s",
             f"{100 * per_task / mean_task_s:.3f} %"]]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=REPO / "reports" / "bench" / "batch.md")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        load0 = os.getloadavg()[0]
        batch_rows, mean_task, times = bench_batch(tmp)
        sweep_rows = bench_sweep(tmp)
        overhead_rows = bench_overhead(mean_task)
        load1 = os.getloadavg()[0]
        shutil.rmtree(tmp, ignore_errors=True)
    warm, shell, one, two, plain = (times["serial, one process (warm)"], times[SHELL], times["LocalCluster, 1 worker"],
                                    times["LocalCluster, 2 workers"], times[PLAIN])
    startup = max(one - warm, 0.0)  # what a fresh worker pays once: imports, numba and DTW compilation
    findings = (f"Against the warm serial run: {warm / two:.2f}× on 2 workers; against the shell loop: "
                f"{shell / two:.2f}×; against the 1-worker cluster "
                f"(the same start-up paid once): {one / two:.2f}×. A fresh worker's start-up, the 1-worker "
                f"cluster's wall less the warm serial one, is {startup:.1f} s; without it the 2 workers take "
                f"{max(two - startup, 1e-9):.1f} s for {warm:.1f} s of serial work, "
                f"{warm / max(two - startup, 1e-9):.2f}×. Two plain processes at once, the machine's limit for "
                f"2 workers with the same start-up, take {plain:.1f} s ({warm / plain:.2f}×): the 2-worker cluster "
                f"runs at {100 * plain / two:.0f} % of it.")
    text = "\n".join([
        "# Scaling out: batch and sweeps on Dask", "",
        machine(["dask", "distributed", "mujoco", "tslearn"]) + f" Load average {load0:.1f} at the start, "
        f"{load1:.1f} at the end.", "",
        __doc__.split("\n\n", 1)[1].rsplit("\n\nRun:", 1)[0], "",
        f"## `lfdpipe batch`: {N_FOLDERS} folders, up to `{UNTIL}`", "",
        table(["how", "wall [s]", "per folder [s]", "speed-up vs warm serial", "vs the shell loop"], batch_rows), "",
        f"Target ≥ 1.8× on 2 workers. {findings}", "",
        f"## A {N_LAYOUTS}-layout sweep (`evaluate generalization`, the spec only)", "",
        table(["how", "wall [s]", "per layout [s]", "speed-up vs serial", "completed"], sweep_rows), "",
        "## Scheduler overhead per task", "",
        table(["measured", "per task", "mean batch task", "overhead"], overhead_rows), "",
        "Target < 5 % of a task.", ""])
    write_report(args.out, text)


if __name__ == "__main__":
    main()
