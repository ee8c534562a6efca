"""Record stirring demonstrations as MCAP files: :func:`simulate_stirring_demos`.

Demo ``i`` of a run with seed ``s`` draws everything (bowl pose, grasp, start poses, teacher, tremor,
sensor noise) from the ``i``-th child of ``numpy.random.SeedSequence(s)``, in this order: the setup
(:func:`~lfdpipe.sim.stirring.variability.draw_stirring_setup`), the teacher's tremor, the recorder's
draws. The files therefore do not depend on the number of worker processes, and the same seed writes
the same bytes. The role is not drawn: demo ``i`` of ``n`` has the right arm active for ``i < ceil(n /
2)`` and the left arm after (so a demo's role, not its draws, depends on ``n``).
"""

from __future__ import annotations

import json
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from lfdpipe.sim.record import RECORDER_VERSION

__all__ = ["EPOCH_NS", "STIRRING_GENERATOR_VERSION", "StirringDemoResult", "record_stirring_demo",
           "simulate_stirring_demos"]

EPOCH_NS = 1_700_000_000_000_000_000
STIRRING_GENERATOR_VERSION = f"1.r{RECORDER_VERSION}"
"""Version of the bytes :func:`simulate_stirring_demos` writes for a seed: the world's and teacher's own
number (bump it when the scene, process model, controller, teacher or draws change) and the recorder's."""


@dataclass(frozen=True)
class StirringDemoResult:
    """One recorded stirring demonstration.

    ``metrics`` is the :class:`~lfdpipe.sim.stirring.process.StirringMetrics` as a dict; ``wall_s`` the
    wall-clock time of simulating and recording it, s.
    """

    path: str
    index: int
    active_arm: str
    duration_s: float
    metrics: dict[str, Any]
    wall_s: float


def record_stirring_demo(index: int, n: int, seed_seq: np.random.SeedSequence, out_dir: Path,
                         width: int, active: str = "protocol") -> StirringDemoResult:
    """Draw setup ``index`` of ``n``, run the teacher and record it (a worker; deterministic in ``seed_seq``)."""
    import time

    from lfdpipe.sim.stirring.recording import record_stirring_mcap
    from lfdpipe.sim.stirring.teacher import run_stir_teacher
    from lfdpipe.sim.stirring.variability import draw_stirring_setup

    start = time.perf_counter()
    rng = np.random.default_rng(seed_seq)
    scenario, params = draw_stirring_setup(rng, index, n, active)
    traces, _teacher = run_stir_teacher(scenario, params, rng)
    path = Path(out_dir) / f"demo_{index:0{width}d}.mcap"
    record_stirring_mcap(path, traces, scenario.active, rng, epoch_ns=EPOCH_NS + index * 1_000_000_000_000)
    trace = traces[scenario.active]
    return StirringDemoResult(path=str(path), index=index, active_arm=scenario.active,
                              duration_s=trace.duration_s, metrics=trace.metrics.to_dict(),
                              wall_s=time.perf_counter() - start)


def simulate_stirring_demos(n: int, seed: int, out_dir: str | Path, jobs: int = 1,
                            progress=None, active: str = "protocol") -> list[StirringDemoResult]:
    """Record ``n`` stirring demonstrations into ``out_dir`` (``demo_000.mcap`` …) and a summary JSON.

    Parameters
    ----------
    n : int
        Number of demonstrations, >= 1.
    seed : int
        Run seed (demo ``i`` from the ``i``-th child of ``SeedSequence(seed)``).
    out_dir : path
        Created if missing; files are written atomically.
    jobs : int
        Worker processes (1: in this process); the bytes do not depend on it.
    progress : lfdpipe.progress.Progress, optional
        Counts the demonstrations (``start("simulate", n)``, ``advance()``).
    active : {"protocol", "right", "left"}
        Who stirs (:func:`lfdpipe.sim.stirring.variability.active_side`): the paper's protocol, or one arm
        in every demonstration.

    Returns
    -------
    list of StirringDemoResult
        In index order. ``simulation_report.json`` in ``out_dir`` lists them (without ``wall_s``, so
        that it, too, is the same bytes for the same seed).
    """
    from lfdpipe.io import write_json
    from lfdpipe.progress import SILENT

    if not (isinstance(n, int) and n >= 1):
        raise ValueError(f"simulate_stirring_demos: n must be an integer >= 1, got {n!r}")
    progress = progress or SILENT
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    width = max(3, len(str(n - 1)))
    children = np.random.SeedSequence(seed).spawn(n)
    progress.start("simulate", n)
    results: dict[int, StirringDemoResult] = {}
    if jobs <= 1:
        for i, child in enumerate(children):
            results[i] = record_stirring_demo(i, n, child, out_dir, width, active)
            progress.advance()
    else:
        with ProcessPoolExecutor(max_workers=jobs) as pool:
            futures = [pool.submit(record_stirring_demo, i, n, c, out_dir, width, active)
                       for i, c in enumerate(children)]
            for fut in as_completed(futures):
                r = fut.result()
                results[r.index] = r
                progress.advance()
    ordered = [results[i] for i in range(n)]
    write_json(out_dir / "simulation_report.json", {
        "schema": "lfdpipe.stirring_simulation_report/1", "seed": seed, "n": n, "active": active,
        "generator_version": STIRRING_GENERATOR_VERSION,
        "demos": [json.loads(json.dumps({k: v for k, v in r.__dict__.items() if k != "wall_s"})) for r in ordered]})
    return ordered


def check_stirring_topics(ingest, source=None) -> None:
    """Refuse a pipeline whose ``[ingest]`` would not read what the stirring world records
    (:data:`~lfdpipe.sim.stirring.recording.STIRRING_ARMS`, the bowl on ``/optitrack/bowl``): one
    :class:`~lfdpipe.errors.ConfigError` naming the first key that differs and the topic it must be."""
    from lfdpipe.errors import ConfigError
    from lfdpipe.sim.stirring.recording import STIRRING_ARMS, STIRRING_RIG

    if tuple(ingest.arm_names) != tuple(STIRRING_ARMS):
        raise ConfigError(source, f"[ingest.arms]: the stirring world records the arms {list(STIRRING_ARMS)}, "
                                  f"got {list(ingest.arm_names) or 'none (an [ingest.ee] pipeline)'}")
    for name, topics in STIRRING_ARMS.items():
        arm = ingest.arm(name)
        for key, want in (("pose_topic", topics.pose_topic), ("wrench_topic", topics.wrench_topic),
                          ("tcp_frame", topics.tcp_frame), ("wrench_frame", "base")):
            if getattr(arm, key) != want:
                raise ConfigError(source, f"ingest.arms.{name}.{key}: the stirring world records {want!r}, "
                                          f"got {getattr(arm, key)!r}")
        if not arm.force:
            raise ConfigError(source, f"ingest.arms.{name}.force: the stirring world records every arm's wrench")
    objects = dict(STIRRING_RIG.object_topics)
    for obj in ingest.objects:
        if obj.name not in objects or obj.topic != objects[obj.name]:
            raise ConfigError(source, f"ingest.objects.{obj.name}: the stirring world tracks only "
                                      f"{', '.join(f'{k} on {v!r}' for k, v in objects.items())}")
