"""Extraction benchmark: the per-process cost of `make run`'s stages, and `align_demos` and
`compute_criteria` over N demos × T samples, with tslearn's DTW and dtaidistance's C DTW on the same
data as the speed reference.

Stages (first section): every stage of ``make run`` up to ``fit`` (ingest, align, frames, criteria,
segment, fit) on make run's recordings (``--pipeline``, default ``pipelines/grating.toml``, its
``[pipeline] raw`` folder or ``--recordings``; only read) in a temporary work folder, each as fresh
``lfdpipe <stage>`` processes (wall and CPU), interleaved with processes that call the stage's entry
point twice (the second call is the work; the difference is the start-up: interpreter, imports,
compilation); and the start-up of the DTW back-ends (tslearn, tslearn with numba's cache, dtaidistance)
in fresh processes. ``--no-stages`` leaves it out.

Data: N synthetic demonstrations built directly as :class:`lfdpipe.records.Demo` (no MCAP, no
ingest), 100 Hz, lengths T ± 10 % (seeded), two static objects, five smooth min-jerk phases
(reach, press-and-slide with a force bump, transfer, place with a small force bump, retreat),
sensor noise. Every measured case runs in a fresh Python subprocess (`--child`), which imports,
warms up numba on tiny inputs (the one-time compile is timed and reported apart), builds its
data, then times the call. Peak memory: the child's kernel high-water mark of resident memory
(``VmHWM``, /proc/self/status), reset before each measured call by writing ``5`` to
/proc/self/clear_refs, minus the resident memory just before the call. RSS, not tracemalloc:
tslearn's cost matrix is allocated by numba's runtime and dtaidistance's by C ``malloc``,
neither of which tracemalloc sees.

Run: ``python -m bench.extraction_bench --out reports/bench/extraction.md`` (≈ 7–10 min on
2 cores, after ``make run``); ``--quick`` runs a small grid for a smoke test.
"""

from __future__ import annotations

import argparse
import ctypes
import inspect
import json
import math
import os
import re
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

RATE_HZ = 100.0
REF_N = 18                # the speed references and the full-rate runs use the N = 18 sets
BAND = 0.10               # Sakoe–Chiba radius, fraction of the longer series
MIB = 2.0 ** 20
TSLEARN_DEFAULT_BE = "tslearn, be=None (its default)"
TSLEARN_BYTES_PER_CELL = 9  # float64 accumulated cost + bool mask, both (n, m)


# ----------------------------------------------------------------------------------- data

def demo_lengths(n_demos: int, n_samples: int, seed: int) -> list[int]:
    """Per-demo sample counts: ``n_samples`` jittered uniformly by ±10 %."""
    rng = np.random.default_rng([seed, n_demos, n_samples])
    return [round(n_samples * f) for f in rng.uniform(0.9, 1.1, n_demos)]


def _min_jerk(s: np.ndarray) -> np.ndarray:
    return 10 * s**3 - 15 * s**4 + 6 * s**5


def _yaw_quat(yaw: np.ndarray) -> np.ndarray:
    yaw = np.atleast_1d(yaw)
    return np.column_stack([np.cos(yaw / 2), np.zeros_like(yaw), np.zeros_like(yaw), np.sin(yaw / 2)])


def make_demos(n_demos: int, n_samples: int, seed: int):
    """The benchmark DemoSet: N demos of ≈ ``n_samples`` samples at 100 Hz, two objects."""
    from lfdpipe.records import Demo, DemoSet, ObjectTrack

    rng = np.random.default_rng([seed, n_demos, n_samples, 1])
    demos = []
    for i, n in enumerate(demo_lengths(n_demos, n_samples, seed)):
        start = np.array([0.45, 0.0, 0.55]) + rng.normal(0, 0.02, 3)
        pos_a = np.array([0.60, -0.25, 0.20]) + rng.normal(0, 0.03, 3)
        pos_b = np.array([0.50, 0.30, 0.15]) + rng.normal(0, 0.03, 3)
        yaw_a, yaw_b = rng.uniform(-0.4, 0.4, 2)
        slide = 0.12 * np.array([np.cos(yaw_a), np.sin(yaw_a), 0.0])
        waypoints = np.array([start, pos_a + [0, 0, 0.05], pos_a + slide, pos_b + [0, 0, 0.10],
                              pos_b + [0, 0, 0.01], start + rng.normal(0, 0.02, 3)])
        shares = np.array([0.20, 0.30, 0.20, 0.15, 0.15]) * rng.uniform(0.8, 1.2, 5)
        edges = np.round(np.concatenate([[0], np.cumsum(shares) / shares.sum()]) * (n - 1)).astype(int)
        pos = np.empty((n, 3))
        force = np.zeros((n, 3))
        for k in range(5):
            a, b = edges[k], edges[k + 1]
            s = np.linspace(0.0, 1.0, b - a + 1)
            pos[a:b + 1] = waypoints[k] + _min_jerk(s)[:, None] * (waypoints[k + 1] - waypoints[k])
            if k in (1, 3):  # press and slide on A (≈ 10 N), place on B (≈ 3 N)
                level = rng.uniform(8.0, 12.0) if k == 1 else rng.uniform(2.0, 4.0)
                bump = level * np.sin(np.pi * s) ** 2
                force[a:b + 1, 2] = bump
                if k == 1:
                    force[a:b + 1, :2] = -0.4 * bump[:, None] * slide[:2] / np.linalg.norm(slide[:2])
        progress = np.arange(n) / (n - 1)
        demos.append(Demo(
            demo_id=f"demo_{i:03d}", t=np.arange(n) / RATE_HZ,
            ee_pos=pos + rng.normal(0, 3e-4, (n, 3)),
            ee_quat=_yaw_quat(0.3 * np.sin(np.pi * progress)),
            ee_force=force + rng.normal(0, 0.15, (n, 3)),
            ee_torque=rng.normal(0, 0.01, (n, 3)),
            objects={"grater": ObjectTrack(pos=np.tile(pos_a, (n, 1)), quat=np.repeat(_yaw_quat(yaw_a), n, 0)),
                     "bowl": ObjectTrack(pos=np.tile(pos_b, (n, 1)), quat=np.repeat(_yaw_quat(yaw_b), n, 0))},
        ))
    return DemoSet(tuple(demos), source="bench")


def demoset_bytes(demos) -> int:
    return sum(arr.nbytes for d in demos for arr in d.columns().values())


# ----------------------------------------------------------------------------------- memory

def _status(key: str) -> int:
    """A /proc/self/status field, bytes."""
    text = Path("/proc/self/status").read_text()
    return int(re.search(rf"^{key}:\s+(\d+) kB", text, re.MULTILINE).group(1)) * 1024


_LIBC = ctypes.CDLL("libc.so.6")


class PeakMemory:
    """Peak resident memory of a block, over the resident memory at its start (bytes)."""

    def __enter__(self):
        _LIBC.malloc_trim(0)  # hand freed heap pages back, so the block's own allocations raise VmHWM
        Path("/proc/self/clear_refs").write_text("5")  # resets VmHWM to the current VmRSS
        self.before = _status("VmRSS")
        return self

    def __exit__(self, *exc):
        self.peak = _status("VmHWM") - self.before
        return False


def timed(fn, max_runs: int = 3, budget_s: float = 3.0) -> dict:
    """Run ``fn`` once under :class:`PeakMemory`; repeat (≤ max_runs) while the runs are short."""
    times = []
    with PeakMemory() as mem:
        start = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - start)
    del result
    while len(times) < max_runs and sum(times) < budget_s:
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return {"best": min(times), "median": statistics.median(times), "runs": len(times), "peak": mem.peak,
            "best_run": int(np.argmin(times))}


def best_of_call(fn, calls: int = 20) -> float:
    """Mean seconds per call over ``calls`` back-to-back calls."""
    start = time.perf_counter()
    for _ in range(calls):
        fn()
    return (time.perf_counter() - start) / calls


def warm_up_tslearn() -> dict:
    """Import tslearn and compile its DTW (unconstrained and Sakoe–Chiba) on tiny inputs."""
    start = time.perf_counter()
    from tslearn.metrics import dtw_path
    imported = time.perf_counter()
    a, b = np.random.default_rng(0).normal(size=(2, 12, 9))
    dtw_path(a, b)
    compiled = time.perf_counter()
    dtw_path(a, b, global_constraint="sakoe_chiba", sakoe_chiba_radius=2)
    compiled_band = time.perf_counter()
    return {"import_s": imported - start, "compile_s": compiled - imported,
            "compile_band_s": compiled_band - compiled}


# ----------------------------------------------------------------------------------- DTW

def band_radius(n: int, m: int, band: float) -> int:
    """lfdpipe's Sakoe–Chiba radius (``lfdpipe.align._dtw``)."""
    return max(max(1, math.ceil(band * max(n, m))), abs(n - m) + 1)


def band_cells(n: int, m: int, radius: int) -> int:
    """Cells inside tslearn's Sakoe–Chiba band (= dtaidistance's with window = radius + 1)."""
    if n > m:
        n, m = m, n
    i = np.arange(n)
    lo = np.maximum(0, i - radius)
    hi = np.minimum(m - 1, i + (m - n) + radius)
    return int((hi - lo + 1).sum())


def dtw_cells(pairs: list[tuple[np.ndarray, np.ndarray]], band: float) -> int:
    if band <= 0:
        return sum(a.shape[0] * b.shape[0] for a, b in pairs)
    return sum(band_cells(a.shape[0], b.shape[0], band_radius(a.shape[0], b.shape[0], band)) for a, b in pairs)


def run_tslearn(pairs, band: float, be: str | None = "numpy") -> list[float]:
    """tslearn ``dtw_path`` with lfdpipe's band; ``be=None`` is tslearn's default (backend found via ``str()``)."""
    from tslearn.metrics import dtw_path

    out = []
    for a, b in pairs:
        if band > 0:
            r = band_radius(a.shape[0], b.shape[0], band)
            out.append(dtw_path(a, b, global_constraint="sakoe_chiba", sakoe_chiba_radius=r, be=be)[1])
        else:
            out.append(dtw_path(a, b, be=be)[1])
    return out


def run_dtai(pairs, band: float) -> list[float]:
    from dtaidistance import dtw_ndim

    out = []
    for a, b in pairs:
        kw = {"window": band_radius(a.shape[0], b.shape[0], band) + 1} if band > 0 else {}
        # use_c=True is essential: dtaidistance's default is its pure-Python loop.
        out.append(dtw_ndim.warping_path(a, b, use_c=True, include_distance=True, **kw)[1])
    return out


def align_features(demos, options) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """The (full-rate, decimated) standardised DTW features exactly as ``align_demos`` builds them."""
    from lfdpipe.align import decimate, demo_features, scale_groups

    factor = max(1, round(demos.rate_hz / options.dtw_rate_hz))
    full = scale_groups([demo_features(d, options.features) for d in demos])
    return full, [np.ascontiguousarray(decimate(f, factor)) for f in full]


def medoid_workload(feats: list[np.ndarray]) -> tuple[list, int]:
    """The DTW calls of ``align_demos`` with the medoid reference: all pairs, then N − 1 to the medoid."""
    from tslearn.metrics import dtw_path

    n = len(feats)
    index = [(i, j) for i in range(n) for j in range(i + 1, n)]
    pairs = [(feats[i], feats[j]) for i, j in index]
    dist = np.zeros((n, n))
    for (i, j), (a, b) in zip(index, pairs):
        dist[i, j] = dist[j, i] = dtw_path(a, b)[1]
    ref = int(np.argmin(dist.sum(axis=1)))
    return pairs + [(feats[ref], f) for k, f in enumerate(feats) if k != ref], ref


# ----------------------------------------------------------------------------------- children

def child_pipeline(n_demos: int, n_samples: int, seed: int) -> dict:
    """align_demos (default AlignConfig) and compute_criteria on one (N, T) set."""
    import lfdpipe.align as align_mod
    from lfdpipe.align import align_demos
    from lfdpipe.config import AlignConfig, CriteriaConfig
    from lfdpipe.criteria import compute_criteria

    tiny = make_demos(3, 300, seed)  # warm lfdpipe/scipy code paths (not timed)
    compute_criteria(align_demos(tiny, AlignConfig()).aligned, CriteriaConfig())

    stats = {"calls": 0, "cells": 0, "seconds": 0.0}
    inner = align_mod._dtw
    dtw_library = "dtaidistance" if "dtaidistance" in inspect.getsource(inner) else "tslearn"

    def counting_dtw(ref, other, band):
        start = time.perf_counter()
        out = inner(ref, other, band)
        stats["seconds"] += time.perf_counter() - start
        stats["calls"] += 1
        stats["cells"] += ref.shape[0] * other.shape[0]
        return out

    align_mod._dtw = counting_dtw
    demos = make_demos(n_demos, n_samples, seed)
    holder = {}

    dtw_runs = []

    def do_align():
        stats.update(calls=0, cells=0, seconds=0.0)
        holder["alignment"] = align_demos(demos, AlignConfig())
        dtw_runs.append(dict(stats))
        return holder["alignment"]

    align = timed(do_align, max_runs=3, budget_s=8.0)
    holder["dtw"] = dtw_runs[align["best_run"]]  # DTW time of the run whose total is reported
    aligned = holder["alignment"].aligned
    criteria = timed(lambda: compute_criteria(aligned, CriteriaConfig()), max_runs=3, budget_s=8.0)
    lengths = [d.n_steps for d in demos]
    return {"kind": "pipeline", "N": n_demos, "T": n_samples, "align": align, "dtw_library": dtw_library,
            "criteria": criteria, "dtw": holder["dtw"], "samples": sum(lengths),
            "max_len": max(lengths), "aligned_len": aligned.demos[0].n_steps,
            "input_bytes": demoset_bytes(demos), "aligned_bytes": demoset_bytes(aligned)}


def child_reference(n_demos: int, n_samples: int, seed: int, resolution: str) -> dict:
    """tslearn vs dtaidistance on align_demos' own features (decimated: the medoid workload;
    full rate: N − 1 DTWs to the decimated medoid)."""
    warm = warm_up_tslearn()
    from dtaidistance import dtw_ndim

    from lfdpipe.config import AlignConfig

    a, b = np.random.default_rng(0).normal(size=(2, 12, 9))
    dtw_ndim.warping_path(a, b, use_c=True, include_distance=True)
    demos = make_demos(n_demos, n_samples, seed)
    full, dec = align_features(demos, AlignConfig())
    pairs, ref = medoid_workload(dec)
    if resolution == "full":
        pairs = [(full[ref], f) for k, f in enumerate(full) if k != ref]
    results = []
    check = {}
    variants = [("tslearn", run_tslearn, (0.0, BAND)), ("dtaidistance", run_dtai, (0.0, BAND))]
    if resolution == "decimated":  # tslearn's per-call overhead (see the report)
        variants.insert(1, (TSLEARN_DEFAULT_BE, lambda p, band: run_tslearn(p, band, be=None), (0.0,)))
    for lib, fn, bands in variants:
        for band in bands:
            holder: dict = {}

            def work(fn=fn, band=band, holder=holder):
                holder["d"] = fn(pairs, band)
                return holder["d"]

            # the decimated workloads are short: more runs against the machine's noise
            short = resolution == "decimated"
            r = timed(work, max_runs=5 if short else 3, budget_s=6.0 if short else 3.0)
            check[(lib, band)] = np.asarray(holder["d"])
            r.update(lib=lib, band=band, cells=dtw_cells(pairs, band), pairs=len(pairs),
                     max_pair_cells=max(x.shape[0] * y.shape[0] for x, y in pairs))
            results.append(r)
    small = {}
    if resolution == "decimated":  # per-call cost on a short series (100 × 9 values: printed in full by str())
        from tslearn.metrics import dtw_path

        x, y = np.random.default_rng(1).normal(size=(2, 100, 9))
        for be in (None, "numpy"):
            small[str(be)] = min(best_of_call(lambda be=be: dtw_path(x, y, be=be)) for _ in range(3))
    agree = {str(band): float(np.max(np.abs(check[("tslearn", band)] - check[("dtaidistance", band)])
                                     / np.maximum(check[("tslearn", band)], 1e-12)))
             for band in (0.0, BAND)}
    return {"kind": "reference", "N": n_demos, "T": n_samples, "resolution": resolution, "warm": warm,
            "results": results, "rel_distance_diff": agree, "small_call_s": small}


# ------------------------------------------------------------------ make run's stages, per process

STAGE_COMMANDS = ("ingest", "align", "frames", "criteria", "segment", "fit")  # make run's extraction and fit
STAGE_RUNS = 3     # fresh `lfdpipe <stage>` processes per stage (the fastest is reported)
STAGE_CALLS = 2    # calls of the stage's entry point in one process: the first pays the start-up
DTW_BACKENDS = ("tslearn", "tslearn, numba cache", "dtaidistance")


def stage_pipeline(folder: Path, pipeline: Path, raw: Path) -> Path:
    """A copy of ``pipeline`` whose folders are under ``folder`` (its recordings: ``raw``, only read),
    without the [replay] and [evaluate.*] sections: make run's stages up to ``fit``."""
    import tomllib

    from bench.common import write_pipeline_file

    text = pipeline.read_text()
    name = tomllib.loads(text)["pipeline"]["name"]
    sections = re.split(r"(?m)^(?=\[)", text)
    keep = [sec for sec in sections
            if sec.startswith("[") and not re.match(r"\[(pipeline|replay|evaluate)[\].]", sec)]
    folder.mkdir(parents=True, exist_ok=True)
    return write_pipeline_file(folder, name, "".join(keep), raw=raw)


def child_stage(config: str, command: str, calls: int) -> dict:
    """``calls`` calls of a stage's entry point (what its CLI command runs) in this one process: wall and
    CPU seconds of each (CPU: this process and the worker processes it waited for)."""
    import resource

    def cpu() -> float:
        kids = resource.getrusage(resource.RUSAGE_CHILDREN)
        return time.process_time() + kids.ru_utime + kids.ru_stime

    start = time.perf_counter()
    import lfdpipe.cli  # noqa: F401  (the CLI shell, which every command imports first)
    cli_import = time.perf_counter() - start
    from lfdpipe.config import load_config
    from lfdpipe.stages import STAGES, entry_point

    stage = next(s for s in STAGES if s.command == command)
    times, cpus, loaded = [], [], []
    for k in range(calls):
        before = set(sys.modules)
        start, cpu0 = time.perf_counter(), cpu()
        entry_point(stage)(load_config(config))
        times.append(time.perf_counter() - start)
        cpus.append(cpu() - cpu0)
        if k == 0:  # the modules the first call imported, in load order
            loaded = [name for name in sys.modules if name not in before]
    return {"cli_import_s": cli_import, "calls_s": times, "calls_cpu_s": cpus, "first_call_modules": loaded}


def child_imports(modules: list[str]) -> dict:
    """Seconds to import ``modules`` (in this order) in a fresh process that has imported ``lfdpipe.cli``:
    the import part of a stage's first call (its other part is compilation and first use)."""
    import importlib

    import lfdpipe.cli  # noqa: F401

    start = time.perf_counter()
    for name in modules:
        if name not in sys.modules:
            try:
                importlib.import_module(name)
            except Exception:  # e.g. a module made at run time, or one that only imports as a submodule
                pass
    return {"imports_s": time.perf_counter() - start}


def child_startup(backend: str) -> dict:
    """Start-up of one DTW back-end in a fresh process: import, first call (12 × 9 pair), second call.

    ``"tslearn, numba cache"`` switches numba's on-disk cache on for tslearn's compiled functions
    (``Dispatcher.enable_caching``; the cache folder comes from ``NUMBA_CACHE_DIR``) before the first call.
    """
    a, b = np.random.default_rng(0).normal(size=(2, 12, 9))
    start = time.perf_counter()
    if backend.startswith("tslearn"):
        from tslearn.metrics import dtw_path

        if backend == "tslearn, numba cache":
            from numba.core.registry import CPUDispatcher
            import tslearn.metrics._dtw
            import tslearn.metrics._masks
            import tslearn.metrics.utils

            for mod in (tslearn.metrics._dtw, tslearn.metrics._masks, tslearn.metrics.utils):
                for value in vars(mod).values():
                    if isinstance(value, CPUDispatcher):
                        value.enable_caching()

        def call():
            return dtw_path(a, b, be="numpy")
    else:
        from lfdpipe.align import _dtw

        def call():
            return _dtw(a, b, 0.0)
    imported = time.perf_counter()
    call()
    first = time.perf_counter()
    call()
    second = time.perf_counter()
    return {"backend": backend, "import_s": imported - start, "first_s": first - imported, "second_s": second - first}


def run_process(argv: list[str], env: dict | None = None) -> dict:
    """Wall time of one fresh process (fails loudly), the others' CPU during it and the load average."""
    from bench.common import busy_cpu_s, load_average

    root = Path(__file__).resolve().parents[1]
    usage0 = os.times()
    busy0, start = busy_cpu_s(), time.perf_counter()
    proc = subprocess.run(argv, cwd=root, capture_output=True, text=True, check=False, env=env)
    wall = time.perf_counter() - start
    usage1 = os.times()
    own = (usage1.children_user - usage0.children_user) + (usage1.children_system - usage0.children_system)
    if proc.returncode != 0:
        sys.stderr.write(proc.stdout + proc.stderr)
        raise SystemExit(f"benchmark process failed: {argv}")
    return {"wall": wall, "cpu": own, "others": max(0.0, busy_cpu_s() - busy0 - own) / wall,
            "load": load_average()[0], "stdout": proc.stdout}


def measure_stages(pipeline: Path, raw: Path, runs: int = STAGE_RUNS) -> dict:
    """make run's stages in fresh processes on a copy of ``pipeline`` (see :func:`stage_pipeline`)."""
    import tempfile

    from bench.common import load_average

    root = Path(__file__).resolve().parents[1]
    shown = pipeline.relative_to(root) if pipeline.is_relative_to(root) else pipeline
    out: dict = {"pipeline": shown.as_posix(), "raw": str(raw), "n_recordings": len(list(raw.glob("*.mcap"))),
                 "load_before": load_average(), "stages": [], "backends": []}
    py = sys.executable
    with tempfile.TemporaryDirectory(prefix="lfdpipe-stage-bench-") as tmp:
        cfg = stage_pipeline(Path(tmp), pipeline, raw)
        out["shell"] = [run_process([py, "-c", "import lfdpipe.cli"]) for _ in range(runs)]
        for command in STAGE_COMMANDS:
            cli, children = [], []
            for _ in range(runs):  # interleaved, so that both see the same load
                cli.append(run_process([py, "-m", "lfdpipe.cli", "-q", command, "--config", str(cfg)]))
                spec = {"kind": "stage", "config": str(cfg), "command": command, "calls": STAGE_CALLS}
                children.append(json.loads(run_process([py, "-m", "bench.extraction_bench", "--child",
                                                        json.dumps(spec)])["stdout"].strip().splitlines()[-1]))
            imports = [json.loads(run_process([py, "-m", "bench.extraction_bench", "--child", json.dumps(
                {"kind": "imports", "modules": children[0]["first_call_modules"]})])["stdout"].strip().splitlines()[-1])
                for _ in range(runs)]
            for c in children:
                c.pop("first_call_modules", None)
            out["stages"].append({"command": command, "cli": cli, "children": children, "imports": imports})
            print(f"  {command}: CLI " + ", ".join(f"{r['wall']:.2f}" for r in cli) + " s; calls "
                  + "; ".join(", ".join(f"{t:.2f}" for t in c["calls_s"]) for c in children) + " s",
                  file=sys.stderr, flush=True)
        cache = Path(tmp) / "numba-cache"
        for backend in DTW_BACKENDS:
            env = dict(os.environ, NUMBA_CACHE_DIR=str(cache)) if "cache" in backend else None
            rows = []
            for _ in range(runs + ("cache" in backend)):  # the numba cache's first process fills it
                spec = {"kind": "startup", "backend": backend}
                rows.append(json.loads(run_process([py, "-m", "bench.extraction_bench", "--child", json.dumps(spec)],
                                                   env=env)["stdout"].strip().splitlines()[-1]))
            out["backends"].append({"backend": backend, "runs": rows})
    out["load_after"] = load_average()
    return out


def run_child(spec: dict) -> dict:
    """Run one case in a fresh interpreter; its result is the last stdout line (JSON)."""
    root = Path(__file__).resolve().parents[1]
    start = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "bench.extraction_bench", "--child", json.dumps(spec)],
                          cwd=root, capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        sys.stderr.write(proc.stderr)
        raise SystemExit(f"benchmark child failed: {spec}")
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    out["wall_s"] = time.perf_counter() - start
    print(f"  {spec} — {out['wall_s']:.1f} s", file=sys.stderr, flush=True)
    return out


# ----------------------------------------------------------------------------------- report

def mib(x: float) -> str:
    return f"{x / MIB:,.0f}" if x >= 10 * MIB else f"{x / MIB:,.1f}"


def secs(x: float) -> str:
    return f"{x:,.2f}" if x < 100 else f"{x:,.0f}"


def all_pairs_cells(lengths: list[int], ref: int) -> tuple[int, int]:
    """(DTW calls, cells) of the medoid workload for these lengths, reference index ``ref``."""
    n = len(lengths)
    cells = sum(lengths[i] * lengths[j] for i in range(n) for j in range(i + 1, n))
    cells += sum(lengths[ref] * lengths[k] for k in range(n) if k != ref)
    return n * (n - 1) // 2 + n - 1, cells


def stage_section(st: dict) -> str:
    """The report's first section: make run's stages, wall time per fresh process = start-up + work."""
    from bench.common import table

    shell = min(r["wall"] for r in st["shell"])
    rows, totals = [], {"wall": 0.0, "work": 0.0, "cpu": 0.0, "work_cpu": 0.0}
    for r in st["stages"]:
        kids = r["children"]
        wall, cpu = min(c["wall"] for c in r["cli"]), min(c["cpu"] for c in r["cli"])
        warm, warm_cpu = min(min(c["calls_s"][1:]) for c in kids), min(min(c["calls_cpu_s"][1:]) for c in kids)
        first = min(c["calls_s"][0] - min(c["calls_s"][1:]) for c in kids)
        imports = min(i["imports_s"] for i in r["imports"]) if r.get("imports") else None
        for k, v in (("wall", wall), ("work", warm), ("cpu", cpu), ("work_cpu", warm_cpu)):
            totals[k] += v
        rows.append([f"`{r['command']}`", f"{wall:.2f}", f"{warm:.2f}", f"**{wall - warm:.2f}**", f"{cpu:.2f}",
                     f"{warm_cpu:.2f}", f"**{cpu - warm_cpu:.2f}**", f"{shell:.2f}", f"{first:.2f}",
                     "–" if imports is None else f"{imports:.2f}",
                     " / ".join(f"{c['wall']:.1f}" for c in r["cli"]), f"{max(c['others'] for c in r['cli']):.1f}"])
    rows.append(["**sum**", f"**{totals['wall']:.2f}**", f"**{totals['work']:.2f}**",
                 f"**{totals['wall'] - totals['work']:.2f}**", f"**{totals['cpu']:.2f}**", f"**{totals['work_cpu']:.2f}**",
                 f"**{totals['cpu'] - totals['work_cpu']:.2f}**", "", "", "", "", ""])
    t_stage = table(["stage", "wall (s)", "work (s)", "start-up (s)", "CPU (s)", "work CPU (s)", "start-up CPU (s)",
                     "interpreter + `import lfdpipe.cli` (s)", "first call − warm call (s)",
                     "of which imports (s)", "wall, each process (s)", "others' CPU (cores, worst)"], rows)
    brows = []
    for b in st["backends"]:
        runs = b["runs"][1:] if "cache" in b["backend"] else b["runs"]
        imp, first, second = (min(r[k] for r in runs) for k in ("import_s", "first_s", "second_s"))
        label = b["backend"] + (" (warm cache; the process that filled it: "
                                f"{b['runs'][0]['import_s'] + b['runs'][0]['first_s']:.1f} s)" if "cache" in b["backend"] else "")
        brows.append([label, f"{imp:.2f}", f"{first:.3f}", f"{second * 1e3:.2f}", f"**{imp + first - second:.2f}**"])
    t_backend = table(["DTW back-end", "import (s)", "first call (s)", "second call (ms)",
                       "start-up: import + first call − second (s)"], brows)
    lb, la = st["load_before"], st["load_after"]
    return "\n\n".join([
        "## `make run`'s stages: start-up and work per process",
        (f"Every stage of `make run` up to the spec (`{st['pipeline']}` without its [replay] and "
         f"[evaluate.*] sections, on the {st['n_recordings']} recordings of `{st['raw']}`, its folders in a temporary "
         f"directory) is a fresh `lfdpipe <stage> --config …` process. **Wall**: the fastest of {len(st['stages'][0]['cli'])} "
         f"such processes (`python -m lfdpipe.cli -q <stage>`, as `make` runs the console script), in stage order, each "
         f"on the previous stage's artifacts. **Work**: the fastest second call of the stage's entry point "
         f"(`lfdpipe.stages`, the function the command runs) in a process whose first call paid the imports and any "
         f"compilation ({len(st['stages'][0]['children'])} such processes, interleaved with the CLI runs). "
         f"**Start-up** = wall − work: interpreter start, imports, compilation, reading the pipeline file and the "
         f"command line. The same in CPU seconds (the process and the worker processes it waited for), which the "
         f"machine's other load disturbs less. Parts of the start-up: the interpreter with `import lfdpipe.cli` "
         f"(the fastest of {len(st['shell'])} `python -c \"import lfdpipe.cli\"`), and the stage's first call "
         f"minus its second (its lazy imports, numba compilation, first use of the code), of which imports: the "
         f"modules that first call loaded, imported in the same order in a fresh process that has imported "
         f"`lfdpipe.cli` (the fastest of {len(st['stages'][0].get('imports', [])) or '–'}). Import and compilation "
         f"overhead of a stage = interpreter + `import lfdpipe.cli` + the first call's imports + its compilation. `ingest` reads the recordings in worker processes (one per core), so its work "
         f"includes starting and importing those. \"Others' CPU\": what the rest of the machine used "
         f"during the process (/proc/stat busy time minus the process's own CPU), in cores out of "
         f"{os.cpu_count()}; load average {lb[0]:.2f} / {lb[1]:.2f} / {lb[2]:.2f} (1 / 5 / 15 min) before "
         f"and {la[0]:.2f} / {la[1]:.2f} / {la[2]:.2f} after this section: the machine was shared, so the "
         f"walls are upper bounds."),
        t_stage,
        ("DTW back-ends, each in fresh processes (the fastest of 3; 12 × 9 features). tslearn compiles its DTW "
         "with numba on the first call of every process; with numba's on-disk cache switched on for its compiled "
         "functions (`Dispatcher.enable_caching`, which tslearn does not do) part of that compilation is still "
         "paid, and the import stays. `lfdpipe.align._dtw` (dtaidistance's C library) compiles nothing."),
        t_backend,
    ])


def build_report(pipe: list[dict], refs: list[dict], args, total_s: float, stages: dict | None = None) -> str:
    from bench.common import machine, table

    warm = [r["warm"] for r in refs]
    compile_s = [w["compile_s"] for w in warm]
    compile_band_s = [w["compile_band_s"] for w in warm]
    import_s = [w["import_s"] for w in warm]
    ref_n = refs[0]["N"]
    lf_library = {r.get("dtw_library", "tslearn") for r in pipe}
    lf_library = lf_library.pop() if len(lf_library) == 1 else "/".join(sorted(lf_library))

    def rng_txt(xs, fmt="{:.1f}"):
        lo, hi = fmt.format(min(xs)), fmt.format(max(xs))
        return lo if lo == hi else f"{lo}–{hi}"

    rows = []
    for r in pipe:
        a, c, d = r["align"], r["criteria"], r["dtw"]
        rows.append([r["N"], f"{r['T']:,}", f"{r['samples']:,}", f"{d['calls']:,}", f"{d['cells'] / 1e6:,.1f}",
                     secs(a["best"]), secs(a["median"]), a["runs"], f"{d['seconds']:.2f}",
                     mib(a["peak"]), secs(c["best"]), c["runs"], mib(c["peak"]),
                     mib(r["input_bytes"]), mib(r["aligned_bytes"])])
    t1 = table(["N", "T", "samples", "DTWs", "DTW cells (M)", "align best (s)", "align median (s)", "runs",
                "of which DTW (s)", "align peak (MiB)", "criteria best (s)", "runs", "criteria peak (MiB)",
                "input set (MiB)", "aligned set (MiB)"], rows)

    pipe_by = {(r["N"], r["T"]): r for r in pipe}

    def find(res, t, lib, band):
        for ref in refs:
            if ref["resolution"] == res and ref["T"] == t:
                return next((x for x in ref["results"] if x["lib"] == lib and x["band"] == band), None)
        return None

    rows2, rows3 = [], []
    for ref in refs:
        base = pipe_by.get((ref["N"], ref["T"]))
        dtai0 = find(ref["resolution"], ref["T"], "dtaidistance", 0.0)
        for x in ref["results"]:
            row = [f"{ref['T']:,}", x["lib"], "10 %" if x["band"] else "none", x["pairs"],
                   f"{x['cells'] / 1e6:,.1f}", secs(x["best"]), x["runs"], f"{x['cells'] / x['best'] / 1e6:,.0f}",
                   mib(x["peak"])]
            if ref["resolution"] == "decimated":
                row.append(f"{base['align']['best'] / x['best']:.2f}×" if base else "—")
                row.append(f"{base['dtw']['seconds'] / x['best']:.2f}×" if base else "—")
                rows2.append(row)
            else:
                row.append(f"{x['best'] / x['pairs']:.3f}")
                row.append(f"{dtai0['best'] / x['best']:.2f}×")
                rows3.append(row)
    t2 = table(["T", "library", "band", "DTWs", "cells (M)", "best (s)", "runs", "M cells/s", "peak (MiB)",
                "lfdpipe align / this", "lfdpipe's DTW time / this"], rows2)
    t3 = table(["T", "library", "band", "DTWs", "cells (M)", "best (s)", "runs", "M cells/s", "peak (MiB)",
                "s per DTW", "speed vs dtaidistance unconstrained"], rows3)

    # What align_demos would cost at dtw_rate_hz = 100 (no decimation), from the measured full-rate rate.
    full_ts = {ref["T"]: find("full", ref["T"], "tslearn", 0.0) for ref in refs if ref["resolution"] == "full"}
    t_big = max(full_ts)
    rate = full_ts[t_big]["cells"] / full_ts[t_big]["best"]
    rows4, est_s = [], []
    for r in pipe:
        if r["T"] != t_big:
            continue
        lengths = demo_lengths(r["N"], r["T"], args.seed)
        calls, cells = all_pairs_cells(lengths, int(np.argmax(lengths)))  # the longest demo as reference
        worst_pair = max(lengths) * sorted(lengths)[-2]
        dec_pair = max(math.ceil(n / 10) + 1 for n in lengths) ** 2
        est = cells / rate
        est_s.append(est)
        rows4.append([r["N"], f"{t_big:,}", "100 Hz (none)", f"{calls:,}", f"{cells / 1e9:,.1f} G",
                      f"≈ {est / 60:,.0f} min (estimated)" if est > 120 else f"≈ {est:.0f} s (estimated)",
                      f"{worst_pair * TSLEARN_BYTES_PER_CELL / MIB:,.0f}", f"{r['N'] * worst_pair * 8 / 2**30:,.1f}"])
        rows4.append([r["N"], f"{t_big:,}", "10 Hz (default)", f"{r['dtw']['calls']:,}",
                      f"{r['dtw']['cells'] / 1e9:,.2f} G", f"{r['dtw']['seconds']:.1f} s (measured)",
                      f"{dec_pair * TSLEARN_BYTES_PER_CELL / MIB:,.1f}", f"{r['N'] * dec_pair * 8 / 2**30:,.2f}"])
    t4 = table(["N", "T", "DTW rate", "DTWs", "cells", "DTW time, tslearn", "cost matrix, largest pair (MiB)",
                "all N matrices at once (GiB)"], rows4)

    # Numbers for the conclusion.
    t_full = sorted(full_ts)
    t_dec = sorted(ref["T"] for ref in refs if ref["resolution"] == "decimated")
    ratio = lambda res, ts, a, b: [find(res, t, *a)["best"] / find(res, t, *b)["best"] for t in ts]
    dt_vs_ts_full = ratio("full", t_full, ("tslearn", 0.0), ("dtaidistance", 0.0))
    dt_vs_ts_band = ratio("full", t_full, ("tslearn", BAND), ("dtaidistance", BAND))
    ts_band_gain = ratio("full", t_full, ("tslearn", 0.0), ("tslearn", BAND))
    dt_band_gain = ratio("full", t_full, ("dtaidistance", 0.0), ("dtaidistance", BAND))
    dt_vs_ts_dec = ratio("decimated", t_dec, ("tslearn", 0.0), ("dtaidistance", 0.0))
    be_gain = ratio("decimated", t_dec, (TSLEARN_DEFAULT_BE, 0.0), ("tslearn", 0.0))
    band_cells = [find("full", t, "tslearn", BAND)["cells"] / find("full", t, "tslearn", 0.0)["cells"] for t in t_full]
    ts_mem = (find("full", t_big, "tslearn", 0.0)["peak"], find("full", t_big, "tslearn", BAND)["peak"])
    dt_mem = (find("full", t_big, "dtaidistance", 0.0)["peak"], find("full", t_big, "dtaidistance", BAND)["peak"])
    ref_rows = [r for r in pipe if r["N"] == ref_n and r["T"] in t_dec]
    lf_vs_dt = [r["align"]["best"] / find("decimated", r["T"], "dtaidistance", 0.0)["best"] for r in ref_rows]
    share = [r["dtw"]["seconds"] / r["align"]["best"] for r in pipe]
    biggest = max(pipe, key=lambda r: (r["N"], r["T"]))
    max_dec = max(r["max_len"] for r in pipe) // 10 + 2
    agree = max(max(ref["rel_distance_diff"].values()) for ref in refs)

    method = (
        f"{len(pipe)} data sets of N synthetic demonstrations built directly as `Demo` records (no ingest): "
        f"100 Hz, lengths T ± 10 % (uniform, seeded), two static objects, five smooth min-jerk phases with a "
        f"≈ 10 N press-and-slide force bump and a ≈ 3 N placing bump, sensor noise. `align_demos` runs with the "
        f"default `AlignConfig` (medoid, 10 Hz decimated DTW, no band; its features are force + EE position in "
        f"both object frames, 9 columns), `compute_criteria` with the default `CriteriaConfig` on the aligned set. "
        f"`lfdpipe.align` computes its DTW with {lf_library}. "
        f"Each row of the first table, and each T of each reference table, ran in its own fresh Python process, "
        f"which first ran `align_demos` and `compute_criteria` on 3 tiny demos (first table) or imported tslearn "
        f"and compiled its DTW on tiny inputs (reference tables), so the one-time cost is excluded (it is measured "
        f"above): tslearn import {rng_txt(import_s)} s, numba compile "
        f"of `dtw_path` {rng_txt(compile_s)} s, {rng_txt(compile_band_s)} s more for the Sakoe–Chiba variant "
        f"(range over {len(warm)} processes). Times: best of up to 3 runs, repeated only while their sum "
        f"stays under 8 s (full-rate references: 3 s; decimated references: up to 5 runs, 6 s); see runs. The machine is shared and noisy "
        f"(runs vary by up to ≈ 1.5×): read ratios near 1 as level. Peak memory: the kernel's resident high-water mark (`VmHWM`), reset just "
        f"before the measured call's first run (`malloc_trim`, then `/proc/self/clear_refs`), minus the resident "
        f"size at that moment; it counts the call's result (the aligned set for `align_demos`). RSS, not "
        f"tracemalloc, because tslearn's cost matrix comes from numba's allocator and dtaidistance's from C "
        f"`malloc`, which tracemalloc does not see. \"of which DTW\": time inside `lfdpipe.align._dtw` (wrapped "
        f"by the benchmark); the rest is feature extraction, decimation and warping every signal at full rate.\n\n"
        f"References: tslearn `dtw_path(..., be=\"numpy\")` (what `lfdpipe.align` called before it moved to "
        f"dtaidistance)"
        + f", tslearn with its default `be=None` (decimated only), and dtaidistance "
        f"`dtw_ndim.warping_path(a, b, use_c=True, include_distance=True)` (its default `use_c=False` is a "
        f"pure-Python loop; `lfdpipe.align._dtw` makes this call with the series swapped, which gives tslearn's "
        f"paths also where steps tie); distances agree to {agree:.0e} relative on every workload. Cells: n × m per DTW, or "
        f"the cells inside the band — radius ⌈0.1 × longer length⌉, at least the length difference + 1, as in "
        f"`lfdpipe.align`; dtaidistance `window = radius + 1` is the identical band. The full {len(pipe)}-case "
        f"grid ran; nothing was cut."
    )

    def duration(x: float) -> str:
        return f"{x / 60:,.0f} min" if x > 120 else f"{x:.0f} s"

    peak_vs_aligned = [r["align"]["peak"] / r["aligned_bytes"] for r in pipe]
    min_dec = min(min(demo_lengths(r["N"], r["T"], args.seed)) for r in pipe) // 10 + 1
    small = [ref["small_call_s"] for ref in refs if ref.get("small_call_s")]
    small_default = statistics.median(x["None"] for x in small) * 1e3
    small_numpy = statistics.median(x["numpy"] for x in small) * 1e3
    conclusion = (
        f"Speed: without a band the two libraries are level at full rate (dtaidistance at "
        f"{rng_txt(dt_vs_ts_full, '{:.2f}')}× tslearn's speed), and dtaidistance runs at "
        f"{rng_txt(dt_vs_ts_dec, '{:.2f}')}× on the decimated workload (tslearn with `be=\"numpy\"`; see below "
        f"for its default); with the 10 % band dtaidistance is {rng_txt(dt_vs_ts_band)}× faster than "
        f"tslearn, because it computes and allocates only the band ({rng_txt(dt_band_gain)}× faster than its "
        f"own unconstrained DTW, {mib(dt_mem[1])} vs {mib(dt_mem[0])} MiB per T = {t_big:,} pair) while "
        f"tslearn still allocates and scans the full matrix ({rng_txt(ts_band_gain)}× for "
        f"{rng_txt(band_cells, '{:.0%}')} of the cells, {mib(ts_mem[1])} vs {mib(ts_mem[0])} MiB). "
        f"Memory grows linearly in N × T, not with T²: `align_demos` peaks at {rng_txt(peak_vs_aligned)}× the "
        f"aligned set it returns ({mib(biggest['align']['peak'])} MiB at N = {biggest['N']}, "
        f"T = {biggest['T']:,}) and `compute_criteria` at "
        f"{rng_txt([r['criteria']['peak'] / r['aligned_bytes'] for r in pipe])}× "
        f"({mib(biggest['criteria']['peak'])} MiB), the larger of the two; the whole `align_demos` takes "
        f"{rng_txt(lf_vs_dt)}× the bare dtaidistance DTW calls at N = {ref_n}, because DTW is only "
        f"{rng_txt([100 * x for x in share], '{:.0f}')} % of its time. "
        f"The decimation bound holds — the largest decimated cost matrix is ≈ "
        f"{mib(max_dec ** 2 * TSLEARN_BYTES_PER_CELL)} MiB, one at a time — so no band is needed for memory; "
        f"without decimation one T = {t_big:,} pair takes {mib(ts_mem[0])} MiB and the medoid search "
        f"≈ {duration(min(est_s))}–{duration(max(est_s))} of DTW for N = {min(p['N'] for p in pipe)}–"
        f"{max(p['N'] for p in pipe)}, and should full-rate DTW ever be needed, dtaidistance with a band is the "
        f"route, not tslearn's band."
    )
    notes = (
        f"tslearn's per-call overhead: without `be`, tslearn 0.10 picks its backend by formatting the input "
        f"arrays with `str()` (`tslearn.backend.instantiate_backend`); numpy prints arrays of up to 1,000 values "
        f"in full, so a call on a 100 × 9 pair (a ≈ 10 s demo at 10 Hz) costs {small_default:.1f} ms instead of "
        f"{small_numpy:.2f} ms with `be=\"numpy\"`"
        + ("; `lfdpipe.align._dtw` no longer calls tslearn. " if lf_library == "dtaidistance"
           else "; `lfdpipe.align._dtw` passes `be=\"numpy\"`. ")
        + f"On this grid (series of ≥ {min_dec} decimated samples; longer arrays are printed summarised) the "
        f"default costs the decimated workload {rng_txt(be_gain, '{:.2f}')}× the time of `be=\"numpy\"` (row \"{TSLEARN_DEFAULT_BE}\")."
    )

    return "\n\n".join([
        "# Extraction benchmark (make run's stages; align + criteria)",
        machine(["numpy", "scipy", "scikit-learn", "tslearn", "numba", "dtaidistance"]),
        *([stage_section(stages)] if stages else []),
        "## DTW and criteria on synthetic sets",
        method,
        "### `align_demos` and `compute_criteria` (default configs)",
        t1,
        f"### Speed reference on the same decimated features (N = {ref_n})",
        ("The DTW calls `align_demos` makes, on its own features: N(N − 1)/2 pairs for the medoid, then "
        "N − 1 to it. Last two columns: lfdpipe's whole `align_demos`, and its time inside DTW, over this row."),
        t2,
        f"### Speed reference on the full-rate features (100 Hz, N = {ref_n}): N − 1 DTWs to the medoid",
        t3,
        "### What decimation buys: `dtw_rate_hz = 100` (no decimation) vs the default 10 Hz",
        (f"The 100 Hz rows are not run: DTW calls and cells of the medoid workload for the seeded lengths "
        f"(longest demo as reference), time = cells ÷ tslearn's measured full-rate throughput at T = {t_big:,} "
        f"({rate / 1e6:,.0f} M cells/s), cost matrix of the largest pair at tslearn's 9 B/cell (float64 "
        f"accumulated cost + bool mask). Last column: what a method holding all N cost matrices at once would "
        f"need (8 B/cell). 10 Hz rows: measured, from the first table."),
        t4,
        "### Conclusion",
        conclusion,
        notes,
        (f"Run time: `python -m bench.extraction_bench` (the `make bench` step) took {total_s / 60:.1f} min, "
        f"{len(pipe) + len(refs)} subprocesses."),
    ]) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="reports/bench/extraction.md")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--quick", action="store_true", help="small grid (smoke test)")
    parser.add_argument("--raw", help="also save the raw child results to this JSON file")
    parser.add_argument("--from-raw", help="rebuild the report from a --raw file without measuring")
    parser.add_argument("--pipeline", default="pipelines/grating.toml",
                        help="pipeline file of the per-stage section (make run's)")
    parser.add_argument("--recordings", help="its recordings (default: the pipeline's raw folder; make run "
                                             "writes them); only read")
    parser.add_argument("--no-stages", action="store_true", help="leave out the per-stage section")
    parser.add_argument("--child", help=argparse.SUPPRESS)
    args = parser.parse_args()
    from bench.common import write_report

    if args.from_raw:
        raw = json.loads(Path(args.from_raw).read_text())
        write_report(args.out, build_report(raw["pipe"], raw["refs"], args, raw["total_s"], raw.get("stages")))
        return

    if args.child:
        spec = json.loads(args.child)
        kind = spec.pop("kind")
        children = {"pipeline": child_pipeline, "reference": child_reference, "stage": child_stage,
                    "startup": child_startup, "imports": child_imports}
        print(json.dumps(children[kind](**spec)))
        return

    try:
        import dtaidistance  # noqa: F401
    except ImportError:
        raise SystemExit("bench.extraction_bench needs dtaidistance (a dependency of lfdpipe): "
                         "pip install -c constraints.txt -e .") from None
    start = time.perf_counter()
    stages = None
    if not args.no_stages:
        root = Path(__file__).resolve().parents[1]
        pipeline = (root / args.pipeline).resolve()
        if args.recordings:
            recordings = Path(args.recordings).resolve()
        else:
            from lfdpipe.config import load_config

            recordings = load_config(pipeline, base_dir=root).pipeline.raw
        if not any(Path(recordings).glob("*.mcap")):
            raise SystemExit(f"no recordings in {recordings}: run `make run` first, pass --recordings, "
                             "or leave the section out with --no-stages")
        print(f"extraction bench: make run's stages on {recordings}", file=sys.stderr, flush=True)
        stages = measure_stages(pipeline, Path(recordings))
    if args.quick:
        grid_n, grid_t, ref_t, full_t = (6, 12), (1000, 2000), (2000,), (2000,)
    else:
        grid_n, grid_t, ref_t, full_t = (18, 36, 72), (2000, 5000, 10000), (2000, 5000, 10000), (2000, 5000, 10000)
    print("extraction bench: align + criteria grid", file=sys.stderr, flush=True)
    pipe = [run_child({"kind": "pipeline", "n_demos": n, "n_samples": t, "seed": args.seed})
            for t in grid_t for n in grid_n]
    print("extraction bench: DTW references", file=sys.stderr, flush=True)
    refs = [run_child({"kind": "reference", "n_demos": REF_N if not args.quick else grid_n[0], "n_samples": t,
                       "seed": args.seed, "resolution": "decimated"}) for t in ref_t]
    refs += [run_child({"kind": "reference", "n_demos": REF_N if not args.quick else grid_n[0], "n_samples": t,
                        "seed": args.seed, "resolution": "full"}) for t in full_t]
    total = time.perf_counter() - start
    if args.raw:
        Path(args.raw).write_text(json.dumps({"pipe": pipe, "refs": refs, "total_s": total, "stages": stages}))
    write_report(args.out, build_report(pipe, refs, args, total, stages))


if __name__ == "__main__":
    main()
