"""Record teacher demonstrations of the grating task as MCAP files (``lfdpipe simulate demos``).

Demo ``i`` of a run with seed ``s`` draws everything (layout, vegetable, teacher
tempo, force level, tremor, pass count, sensor noise) from the ``i``-th child of
``numpy.random.SeedSequence(s)``, so the files do not depend on how many worker
processes made them, and the same seed writes the same bytes.

Topics come from the pipeline's ``[ingest]`` section, so ``lfdpipe ingest`` reads
the files unchanged: the EE pose and wrench topics of ``[ingest.ee]`` and one
mocap ``PoseStamped`` topic per object of ``[ingest.objects]`` (``grater`` and
``bowl``, the frames of the simulated world).
"""

from __future__ import annotations

import json
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Callable

import numpy as np

from lfdpipe.config import IngestConfig
from lfdpipe.errors import ConfigError

from lfdpipe.sim.record import RECORDER_VERSION

WORLD_OBJECTS = ("grater", "bowl")
EPOCH_NS = 1_700_000_000_000_000_000
GENERATOR_VERSION = f"1.r{RECORDER_VERSION}"
"""Version of the bytes ``simulate demos`` writes for a pipeline and seed (caches of recordings key on it):
the world's and teacher's own number — bump it when a change to the scene, process model, controller,
teacher or draws changes the recordings — and the recorder's
:data:`~lfdpipe.sim.record.RECORDER_VERSION`."""


@dataclass(frozen=True)
class DemoResult:
    """One recorded demonstration: where it went and how the teacher did."""

    path: str
    index: int
    duration_s: float
    n_passes: int
    successful_passes: int
    outcomes: dict[str, int]
    vegetable: dict[str, Any]
    grated_g: float


def rig_for(ingest: IngestConfig, source: str | Path | None = None):
    """The simulated rig with the topics of ``ingest`` (a ConfigError names a key that cannot match)."""
    from lfdpipe.sim.record import RigConfig

    missing = [k for k, v in (("ingest.ee.pose_topic", ingest.ee.pose_topic),
                              ("ingest.ee.wrench_topic", ingest.ee.wrench_topic)) if v is None]
    if missing:
        raise ConfigError(source, f"{', '.join(missing)} not set (the simulator records MCAP)")
    objects = {o.name: o for o in ingest.objects}
    unknown = sorted(set(objects) - set(WORLD_OBJECTS))
    if unknown:
        raise ConfigError(source, f"ingest.objects: the grating world has objects {list(WORLD_OBJECTS)},"
                                  f" not {unknown}")
    for name, obj in objects.items():
        if obj.topic is None or obj.child_frame is not None:
            raise ConfigError(source, f"ingest.objects.{name}: the simulator publishes a PoseStamped topic per"
                                      f" object; set topic and no child_frame")
    return replace(RigConfig(), ee_pose_topic=ingest.ee.pose_topic, wrench_topic=ingest.ee.wrench_topic,
                   object_topics=tuple((n, objects[n].topic) for n in objects),
                   wrench_frame=ingest.ee.wrench_frame,
                   tcp_topic=ingest.ee.tcp_topic or RigConfig.tcp_topic,
                   tcp_frame=ingest.ee.tcp_frame or RigConfig.tcp_frame)


def demo_seeds(seed: int, n: int) -> list[np.random.SeedSequence]:
    """The seed of every demo ``0 … n-1`` of a run with ``seed`` (independent of the worker count)."""
    return np.random.SeedSequence(seed).spawn(n)


def drawn_setup(seed: int, index: int):
    """The scenario and teacher parameters of demo ``index`` of a run with ``seed`` (as ``simulate demos`` draws them)."""
    from lfdpipe.sim.variability import draw_setup

    return draw_setup(np.random.default_rng(demo_seeds(seed, index + 1)[index]), index)


def record_one(index: int, seed_seq: np.random.SeedSequence, out_dir: Path, rig, width: int) -> DemoResult:
    """Draw setup ``index``, run the teacher and record it (a worker; deterministic in ``seed_seq``)."""
    from lfdpipe.sim.record import record_mcap
    from lfdpipe.sim.teacher import run_teacher
    from lfdpipe.sim.variability import draw_setup

    rng = np.random.default_rng(seed_seq)
    scenario, params = draw_setup(rng, index)
    trace = run_teacher(scenario, params, rng)
    path = out_dir / f"demo_{index:0{width}d}.mcap"
    record_mcap(path, trace, rng, rig=rig, epoch_ns=EPOCH_NS + index * 1_000_000_000_000)
    outcomes: dict[str, int] = {}
    for p in trace.passes:
        outcomes[p.outcome] = outcomes.get(p.outcome, 0) + 1
    return DemoResult(path=str(path), index=index, duration_s=trace.duration_s,
                      n_passes=trace.metrics.n_passes, successful_passes=trace.metrics.successful_passes,
                      outcomes=outcomes, vegetable=dict(trace.vegetable), grated_g=trace.metrics.grated_g)


def simulate_demos(ingest: IngestConfig, n: int, seed: int, out_dir: str | Path, jobs: int = 1,
                   on_result: Callable[[DemoResult], None] | None = None,
                   source: str | Path | None = None) -> list[DemoResult]:
    """Record ``n`` teacher demonstrations into ``out_dir`` (``demo_00.mcap`` …) and a summary JSON.

    Returns the results in index order. ``simulation_report.json`` in ``out_dir`` lists
    every demo's passes and outcomes (the teacher's success, for the docs).
    """
    from lfdpipe.io import write_json

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    rig = rig_for(ingest, source)
    width = max(2, len(str(n - 1)))
    children = demo_seeds(seed, n)
    results: dict[int, DemoResult] = {}
    if jobs <= 1:
        for i, child in enumerate(children):
            results[i] = record_one(i, child, out_dir, rig, width)
            if on_result:
                on_result(results[i])
    else:
        with ProcessPoolExecutor(max_workers=jobs) as pool:
            futures = {pool.submit(record_one, i, c, out_dir, rig, width): i for i, c in enumerate(children)}
            for fut in as_completed(futures):
                r = fut.result()
                results[r.index] = r
                if on_result:
                    on_result(r)
    ordered = [results[i] for i in range(n)]
    total = sum(r.n_passes for r in ordered)
    ok = sum(r.successful_passes for r in ordered)
    write_json(out_dir / "simulation_report.json", {
        "schema": "lfdpipe.simulation_report/1", "seed": seed, "n": n,
        "passes": total, "successful_passes": ok,
        "demos": [json.loads(json.dumps(r.__dict__)) for r in ordered]})
    return ordered


def run_simulate_stage(cfg, n: int | None = None, seed: int | None = None, out=None, jobs: int | None = None,
                       progress=None) -> list[DemoResult]:
    """The ``simulate demos`` stage (``[source] generator = "simulate"``): ``n`` teacher demonstrations
    (default ``[source] n``, ``seed``) into ``out`` (default ``[pipeline] raw``), one process per core by
    default; ``progress`` counts the demonstrations. ``[source] world = "stirring"``: the two-arm world's
    (:func:`lfdpipe.sim.stirring.demos.simulate_stirring_demos`, ``[source] active_arm``)."""
    from lfdpipe.parallel import default_jobs
    from lfdpipe.progress import SILENT

    progress = progress or SILENT
    n = cfg.source.n if n is None else n
    if cfg.source.world == "stirring":
        from lfdpipe.sim.stirring.demos import check_stirring_topics, simulate_stirring_demos

        check_stirring_topics(cfg.ingest, cfg.path)
        return simulate_stirring_demos(n, cfg.source.seed if seed is None else seed, out or cfg.pipeline.raw,
                                       jobs=jobs or default_jobs(n), progress=progress, active=cfg.source.active_arm)
    progress.start("simulate", n)
    return simulate_demos(cfg.ingest, n=n, seed=cfg.source.seed if seed is None else seed,
                          out_dir=out or cfg.pipeline.raw, jobs=jobs or default_jobs(n),
                          on_result=lambda r: progress.advance(), source=cfg.path)
