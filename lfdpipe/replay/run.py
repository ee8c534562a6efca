"""One replay: a spec (``amp``) on a drawn setup or a scenario file of the grating world, and its report.

The report (``<reports>/replay/<run>.json``, schema ``lfdpipe.replay/1``) holds the run's outcome
and reason, every state visit (entered, exited by what, duration), every pass as the process
model judged it (the teacher's definition: :class:`lfdpipe.sim.process.PassDetector`) with its
failure category in the terms of the paper's Fig. 12, the grams grated and the vegetable's length
before and after, and where the flange and the vegetable's tip are at the end (``end``). Nothing here
reads ground truth while the run goes on: the executor sees only
sensors (:mod:`lfdpipe.replay.executor`); the process model's record is read after the run.

An ``amp`` run is named for what it runs on: a drawn setup (:class:`Setup`, ``seed007_setup003``)
or a scenario file (:class:`ScenarioRun`, the file's stem; :mod:`lfdpipe.replay.scenario`); its
report is ``<reports>/replay/<name>_amp.json`` and, with ``record``, its recording
``<name>_amp.mcap`` (:mod:`lfdpipe.replay.recording`).
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from lfdpipe.config import parse_setups
from lfdpipe.fsm import spec as S
from lfdpipe.replay.executor import ExecutorParams, SpecExecutor
from lfdpipe.replay.scenario import ReplayScenario, setup_seed

REPLAY_SCHEMA = "lfdpipe.replay/1"

#: The process model's pass outcomes in the words of the paper's Fig. 12.
FAILURE_CATEGORY = {
    "success": None,
    "missed_target": "missed the target",
    "contact_lost": "incomplete slicing",
    "force_too_high": "excessive force",
    "broke": "vegetable bent or broken",
}

MARGIN_S = 5.0  # s beyond the spec's summed state timeouts before a run is cut (it never should be)


@dataclass(frozen=True)
class Setup:
    """Which scenario a replay runs on: demo ``index`` of ``simulate demos --seed seed`` (a drawn setup)."""

    seed: int
    index: int

    @property
    def name(self) -> str:
        return f"seed{self.seed:03d}_setup{self.index:03d}"

    def scenario(self):
        from lfdpipe.sim.demos import drawn_setup

        return drawn_setup(self.seed, self.index)[0]

    def replay_scenario(self) -> ReplayScenario:
        """The drawn world with its F/T noise seed (:func:`~lfdpipe.replay.scenario.setup_seed`), no dropouts."""
        return ReplayScenario(self.scenario(), setup_seed(self.seed, self.index))

    def provenance(self) -> dict[str, Any]:
        return {"setup": {"seed": self.seed, "index": self.index}}


@dataclass(frozen=True)
class ScenarioRun:
    """A replay of a scenario file (``path``, parsed into ``scenario``), named for the file's stem."""

    path: str
    scenario: ReplayScenario

    @property
    def name(self) -> str:
        return Path(self.path).stem

    def replay_scenario(self) -> ReplayScenario:
        return self.scenario

    def provenance(self) -> dict[str, Any]:
        return {"scenario_file": self.path}


def scenario_runs(path) -> tuple[list[ScenarioRun], list[Exception]]:
    """The runs of a scenario file, or of every ``*.toml`` of a folder, and the files' errors.

    A single file's error is raised; in a folder every file is read, the good ones become runs
    and the bad ones' :class:`~lfdpipe.errors.ConfigError` are returned, so one bad file does
    not lose the others' runs.
    """
    from lfdpipe.errors import LfdpipeError
    from lfdpipe.replay.scenario import load_scenario, scenario_files

    path = Path(path)
    files = scenario_files(path)
    if not path.is_dir():
        return [ScenarioRun(str(files[0]), load_scenario(files[0]))], []
    runs, errors = [], []
    for f in files:
        try:
            runs.append(ScenarioRun(str(f), load_scenario(f)))
        except LfdpipeError as exc:
            errors.append(exc)
    return runs, errors


def max_time_s(spec: S.FsmSpec) -> float:
    """Simulated time after which a run is cut: every state's timeout (passes included) plus a margin."""
    return float(sum(st.exit.timeout_s for st in spec.states)) + MARGIN_S


def mounted_tcp(scenario) -> tuple[float, float, float]:
    """The tool centre point a lab would calibrate for the scenario's vegetable when it mounts it: its tip,
    ``TOOL_LENGTH`` + its length along the flange's z axis (m, end-effector frame); what the grating
    world's rig publishes on ``/tf_static``."""
    from lfdpipe.sim.scene import TOOL_LENGTH

    return (0.0, 0.0, TOOL_LENGTH + float(scenario.vegetable_length))


def run_amp(spec: S.FsmSpec, scenario, params: ExecutorParams = ExecutorParams(), seed: int = 0,
            dropouts=(), record=None, rig=None, info: dict | None = None) -> dict[str, Any]:
    """Run ``spec`` on ``scenario`` with the executor; the report document (see the module docstring).

    ``seed`` seeds the F/T sensor noise. ``dropouts`` (:class:`~lfdpipe.replay.scenario.Dropout`)
    are the tracker's: the executor holds an object's last seen pose while it is lost, and the
    report's ``tracking.holds`` lists every hold. ``record``: also write the run as MCAP there
    (:func:`lfdpipe.replay.recording.record_run`, with the :class:`~lfdpipe.sim.record.RigConfig`
    ``rig``; ``info`` goes into its ``/lfd/scenario``); the report's ``recording`` names it. The
    executor is given the mounted tool centre point (:func:`mounted_tcp`: the vegetable's length
    measured when it is mounted, as the paper's Table II records it), never its length while it
    shortens.
    """
    from lfdpipe.replay.tracking import Tracker
    from lfdpipe.sim.world import GratingWorld, SimulationError

    world = GratingWorld(scenario)
    tracker = Tracker(dropouts) if dropouts else None
    tcp = mounted_tcp(scenario)
    executor = SpecExecutor(spec, world, params, np.random.default_rng(seed), tcp_offset_m=tcp, tracker=tracker)
    sampler = None
    if record is not None:
        from lfdpipe.replay.recording import ExecutorSampler

        sampler = ExecutorSampler(world, executor)
    n_max = int(np.ceil(max_time_s(spec) / world.dt))
    wall = time.perf_counter()
    try:
        while not executor.done and world.step_count < n_max:
            world.step(executor)
            if sampler is not None:
                sampler(world, executor)
        if not executor.done:
            executor.stop(world, f"no end within {max_time_s(spec):.0f} s of simulated time")
    except SimulationError as exc:  # an exploding simulation is a stopped run, never a crash
        executor.stop(world, f"simulation error: {exc}".split("; scenario")[0])
    wall = time.perf_counter() - wall
    report = run_report(world, "amp", executor.outcome, executor.reason, wall)
    report["states"] = [{"index": s.index, "name": s.name, "entered_s": round(s.t_enter, 3),
                         "exited_s": None if s.t_exit is None else round(s.t_exit, 3), "exit": s.exit,
                         "duration_s": None if s.t_exit is None else round(s.t_exit - s.t_enter, 3)}
                        for s in executor.log.states]
    report["contacts"] = {"established": executor.log.contacts, "lost": executor.log.contact_losses,
                          "peak_force_n": round(executor.log.peak_force_n, 3)}
    report["tracking"] = {"holds": tracker.report(world.time) if tracker else [],
                          "dropouts": [d.to_dict() for d in dropouts]}
    report["executor"] = asdict(params)
    report["end"] = {"ee_m": [round(float(v), 5) for v in world.data.site("ee").xpos],
                     "tip_m": [round(float(v), 5) for v in world.data.site("vegetable_tip").xpos]}
    report["tcp"] = {"mounted_m": list(tcp), "demonstrated_m": None if spec.tcp is None else list(spec.tcp.offset_m),
                     "shift_m": [round(float(v), 6) for v in executor.tcp_shift]}
    if record is not None:
        from lfdpipe.replay.recording import record_run

        holds = tracker.holds if tracker else ()
        report["recording"] = str(record_run(record, world, sampler, rig, seed, holds,
                                             info={"mode": "amp", "ft_noise_seed": seed, **(info or {})}))
    return report


def run_report(world, mode: str, outcome: str, reason: str, wall: float) -> dict[str, Any]:
    """The mode-independent part of a report: passes, grams, vegetable, timing (see the module docstring)."""
    metrics = world.process.finish(world.time)
    passes = [{"index": p.index, "t_start_s": round(p.t_start, 3), "t_end_s": round(p.t_end, 3),
               "successful": p.outcome == "success", "outcome": p.outcome,
               "failure": FAILURE_CATEGORY[p.outcome], "coverage": round(p.coverage, 4),
               "grated_g": round(p.grated_g, 4), "peak_force_n": round(p.max_force_n, 3)}
              for p in world.process.passes]
    scenario = world.scenario
    return {
        "schema": REPLAY_SCHEMA,
        "mode": mode,
        "outcome": outcome,
        "reason": reason,
        "duration_s": round(world.time, 3),
        "states": [],
        "passes": passes,
        "n_passes": len(passes),
        "successful_passes": sum(p["successful"] for p in passes),
        "grated_g": round(metrics.grated_g, 4),
        "vegetable": {"type": scenario.vegetable, "length_before_m": round(metrics.h_init_m, 5),
                      "length_after_m": round(metrics.h_fin_m, 5), "mass_before_g": round(metrics.w_init_g, 4),
                      "mass_after_g": round(metrics.w_fin_g, 4)},
        "timing": {"wall_s": round(wall, 3), "real_time_factor": round(world.time / wall, 2) if wall > 0 else None},
    }


def recorded_setup(recording) -> tuple[Any, Any]:
    """The scenario a simulated demonstration was recorded in (its ``/lfd/scenario`` topic), and its
    vegetable's length loss over time (:func:`lfdpipe.replay.baselines.loss_over_time`)."""
    from lfdpipe.replay.baselines import loss_over_time

    from lfdpipe.errors import InputError
    from lfdpipe.sim.record import read_ground_truth
    from lfdpipe.sim.scene import Scenario

    truth = read_ground_truth(recording)
    scene = (truth.scenario or {}).get("scene")
    if not isinstance(scene, dict):
        raise InputError(recording, "/lfd/scenario: no 'scene' (not a recording of `lfdpipe simulate demos`)")
    scenario = Scenario(**{k: tuple(v) if isinstance(v, list) else v for k, v in scene.items()})
    return scenario, loss_over_time(truth.passes, scenario.vegetable_radius)


def run_baseline(demo, scenario, mode: str, compensate: bool = True, demo_loss=None,
                 demo_length0_m: float | None = None) -> dict[str, Any]:
    """Replay ``demo``'s flange trajectory in ``scenario`` with ``mode`` ``pos`` or ``imp`` (see
    :mod:`lfdpipe.replay.baselines`); the report document. ``demo_length0_m``: the length of the
    demonstration's vegetable at its start, when the scenario's vegetable is shorter (a later round
    on the same vegetable); the compensation then also makes up that shortfall."""
    from lfdpipe.replay.baselines import TrajectoryReplay
    from lfdpipe.sim.world import GratingWorld, SimulationError

    world = GratingWorld(scenario)
    replay = TrajectoryReplay(world, demo.t - demo.t[0], demo.ee_pos, demo.ee_quat, mode, compensate, demo_loss,
                              demo_length0_m)
    n_max = int(np.ceil((demo.t[-1] - demo.t[0] + MARGIN_S) / world.dt))
    outcome, reason = "completed", "the recorded trajectory ended"
    wall = time.perf_counter()
    try:
        while not replay.done and world.step_count < n_max:
            world.step(replay)
            force = float(np.linalg.norm(world.contacts.force_on_tool))
            if force > ExecutorParams.force_ceiling_n:
                outcome, reason = "stopped", f"force ceiling: {force:.1f} N > {ExecutorParams.force_ceiling_n:g} N"
                break
    except SimulationError as exc:
        outcome, reason = "stopped", f"simulation error: {exc}".split("; scenario")[0]
    report = run_report(world, mode, outcome, reason, time.perf_counter() - wall)
    report["baseline"] = {"demo": demo.demo_id, "compensated": compensate,
                          "start_shortfall_m": round(replay.shortfall_m, 6)}
    return report


def load_spec(path) -> S.FsmSpec | S.ArmsSpec:
    """A spec checked by ``fsm validate`` (schema and semantics) before any simulation step (one arm:
    ``FsmSpec``; several: ``ArmsSpec``)."""
    from lfdpipe.errors import InputError
    from lfdpipe.fsm.validate import validate_document
    from lfdpipe.io import read_json

    spec, problems = validate_document(read_json(path))
    if problems or spec is None:
        raise InputError(path, "not a valid spec: " + "; ".join(problems[:3]) + " (see `lfdpipe fsm validate`)")
    return spec


def _replay_one(spec: S.FsmSpec, spec_path: str, run: Setup | ScenarioRun, params: ExecutorParams,
                out_dir: str, record: str | None = None, rig=None) -> tuple[str, dict[str, Any]]:
    """A worker: one run, its report written atomically; returns (path, report)."""
    from lfdpipe.io import write_json

    world = run.replay_scenario()
    report = run_amp(spec, world.scenario, params, seed=world.seed, dropouts=world.dropouts, record=record,
                     rig=rig, info={**run.provenance(), "spec": str(spec_path)})
    report.update(run.provenance())
    report["ft_noise_seed"] = world.seed
    report["spec"] = str(spec_path)
    path = write_json(Path(out_dir) / f"{run.name}_amp.json", report)
    return str(path), report


def recording_paths(record, runs) -> list[str | None]:
    """Where each run's recording goes: ``record`` itself (a ``.mcap``) for one run, else
    ``<record>/<name>_amp.mcap``; ``None`` each without ``record``."""
    from lfdpipe.errors import ConfigError

    if record is None:
        return [None] * len(runs)
    record = Path(record)
    if record.suffix.lower() == ".mcap":
        if len(runs) != 1:
            raise ConfigError(None, f"--record {record}: {len(runs)} runs write one MCAP each; give a folder"
                                    " (not a .mcap file)")
        return [str(record)]
    if record.exists() and not record.is_dir():
        raise ConfigError(None, f"--record {record}: expected a .mcap file (one run) or a folder")
    return [str(record / f"{run.name}_amp.mcap") for run in runs]


def run_replay(cfg, setups: list[Setup | ScenarioRun], spec_path=None, params: ExecutorParams = ExecutorParams(),
               jobs: int = 1, progress=None, record=None) -> list[tuple[str, dict[str, Any]]]:
    """The ``replay`` stage (``amp``): the spec (default ``<processed>/fsm.json``) on every run.

    A run is a drawn :class:`Setup` or a :class:`ScenarioRun`. Reports go to
    ``<reports>/replay/<name>_amp.json``; runs go in ``jobs`` processes. The spec is validated once
    before any simulation. ``record`` (a ``.mcap`` for one run, else a folder,
    :func:`recording_paths`) also writes every run as MCAP with the topics of the pipeline's
    ``[ingest]`` (:func:`lfdpipe.sim.demos.rig_for`). Returns (path, report) per run, in order.
    """
    from lfdpipe.parallel import run_all

    spec_path = spec_path or cfg.pipeline.fsm
    records = recording_paths(record, setups)
    rig = None
    if record is not None:
        from lfdpipe.sim.demos import rig_for

        rig = rig_for(cfg.ingest, cfg.path)
    spec = load_spec(spec_path)  # validated once, before any simulation
    out_dir = cfg.pipeline.reports / "replay"
    calls = [(spec, str(spec_path), s, params, str(out_dir), records[k], rig) for k, s in enumerate(setups)]
    return run_all(_replay_one, calls, label="replay", jobs=jobs, progress=progress)


def run_baseline_replay(cfg, demo_ids: list[str], mode: str, compensate: bool = True,
                        progress=None) -> list[tuple[str, dict[str, Any]]]:
    """The ``replay`` stage in ``pos`` or ``imp`` mode: each demo's recorded flange trajectory in its own setup.

    Reads ``<work>/demos/<id>.parquet`` (the ingested trajectory) and ``<raw>/<id>.mcap`` (its
    setup); writes ``<reports>/replay/<id>_<mode>[_uncompensated].json``.
    """
    from lfdpipe.errors import InputError
    from lfdpipe.io import load_demo, write_json
    from lfdpipe.progress import SILENT

    progress = progress or SILENT
    progress.start(f"replay {mode}", len(demo_ids))
    out = []
    for demo_id in demo_ids:
        recording = cfg.pipeline.raw / f"{demo_id}.mcap"
        if not recording.exists():
            raise InputError(recording, f"--demo {demo_id}: no such recording (the setup of a {mode} replay)")
        demo = load_demo(cfg.pipeline.demos / f"{demo_id}.parquet", stage="replay")
        scenario, loss = recorded_setup(recording)
        report = run_baseline(demo, scenario, mode, compensate, loss)
        name = f"{demo_id}_{mode}" + ("" if compensate else "_uncompensated")
        out.append((str(write_json(cfg.pipeline.reports / "replay" / f"{name}.json", report)), report))
        progress.advance()
    return out


def replay_summary(results: list[tuple[str, dict[str, Any]]], spec_path, seed: int, setups: str) -> str:
    """Markdown: one row per amp run (vegetable, tool shift, outcome, states that timed out, passes,
    grams), then successful passes and grams per run as mean ± SD over the runs. No timings, so the
    same runs give the same bytes."""
    rows = ["| run | vegetable | length (m) | TCP shift (cm) | outcome | timed out | successful passes | grated (g) |",
            "|---|---|---|---|---|---|---|---|"]
    for path, r in results:
        veg = r["vegetable"]
        late = ", ".join(f"{s['name']} (ψ{s['index'] + 1})" for s in r["states"] if s["exit"] == "timeout") or "–"
        shift = r.get("tcp", {}).get("shift_m") or [0.0, 0.0, 0.0]
        rows.append(f"| {Path(path).stem.removesuffix('_amp')} | {veg['type']} | {veg['length_before_m']:.3f} | "
                    f"{100 * shift[2]:+.1f} | {r['outcome']}: {r['reason']} | {late} | "
                    f"{r['successful_passes']} / {r['n_passes']} | {r['grated_g']:.2f} |")
    sp = np.array([r["successful_passes"] for _, r in results], dtype=float)
    grams = np.array([r["grated_g"] for _, r in results], dtype=float)

    def sd(a: np.ndarray) -> float:
        return float(a.std(ddof=1)) if a.size > 1 else 0.0

    total = sum(r["n_passes"] for _, r in results)
    spec_path = Path(spec_path).resolve()
    shown = spec_path.relative_to(Path.cwd()) if spec_path.is_relative_to(Path.cwd()) else spec_path
    lines = [f"# Replay of the learned spec: {len(results)} unseen setups", "",
             f"`lfdpipe replay` of `{shown}` on setups {setups} of seed {seed} (the `[replay]` section); "
             f"one report per run in `replay/`. See docs/replay.md.", "", *rows, "",
             f"Successful passes per run {sp.mean():.2f} ± {sd(sp):.2f} ({int(sp.sum())} of {total} passes); "
             f"grated per run {grams.mean():.2f} ± {sd(grams):.2f} g (mean ± SD over the runs)."]
    return "\n".join(lines) + "\n"


def run_replay_stage(cfg, jobs: int | None = None, progress=None,
                     spec_path=None) -> tuple[list[tuple[str, dict[str, Any]]], Path]:
    """The ``replay`` stage of the pipeline: the spec (default ``<processed>/fsm.json``) on the ``[replay]``
    setups, each run's report and recording in ``<reports>/replay/`` (``<run>_amp.json``, ``<run>_amp.mcap``),
    then ``<reports>/replay.md`` (:func:`replay_summary`). ``jobs`` defaults to one process per core (at
    most one per run; ``$LFDPIPE_JOBS``). A pipeline of several arms runs :func:`run_replay_arms_stage`."""
    from lfdpipe.io import atomic_path
    from lfdpipe.parallel import default_jobs

    if cfg.ingest.multi_arm:  # several arms: the stirring world's replay of both arms
        return run_replay_arms_stage(cfg, jobs, progress, spec_path)
    runs = [Setup(cfg.replay.seed, i) for i in parse_setups(cfg.replay.setups or "0")]
    jobs = jobs or default_jobs(len(runs))
    spec_path = spec_path or cfg.pipeline.fsm
    results = run_replay(cfg, runs, spec_path, jobs=jobs, progress=progress, record=cfg.pipeline.reports / "replay")
    out = cfg.pipeline.reports / "replay.md"
    out.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(out) as tmp:
        tmp.write_text(replay_summary(results, spec_path, cfg.replay.seed, cfg.replay.setups or "0"), encoding="utf-8")
    return results, out


# ---------------------------------------------------------------------------------------------- several arms
ARMS_REPLAY_SCHEMA = "lfdpipe.replay-arms/1"


def _replay_arms_one(spec_doc: dict, spec_path: str, seed: int, index: int, scenario, out_dir: str,
                     record: str | None) -> tuple[str, dict[str, Any]]:
    """A worker: one drawn stirring setup with the spec of several arms (mode ``coupled``), its report written."""
    from lfdpipe.io import finite_json, write_json
    from lfdpipe.replay.arms import replay_arms

    name = f"seed{seed:03d}_setup{index:03d}"
    r = replay_arms(spec_doc, scenario, index, "coupled", record=record,
                    info={"setup": {"seed": seed, "index": index}, "spec": spec_path})
    r.pop("wall_s", None)
    report = {"schema": ARMS_REPLAY_SCHEMA, "setup": {"seed": seed, "index": index}, "ft_noise_seed": index,
              "spec": spec_path, "scene": asdict(scenario), **r}
    path = write_json(Path(out_dir) / f"{name}_arms.json", finite_json(report))
    return str(path), report


def run_replay_arms(cfg, indices: list[int], seed: int, spec_path=None, jobs: int = 1, progress=None,
                    record=None) -> list[tuple[str, dict[str, Any]]]:
    """``lfdpipe replay`` of a spec of several arms (``lfdpipe.fsm/3``) on the stirring world.

    Setup ``i`` is :func:`lfdpipe.evaluate.bimanual.draw_setups` of ``seed`` (the ``i``-th child of
    ``SeedSequence(seed)``, the pipeline's ``[source] active_arm``); the spec runs as learned (mode ``coupled``:
    one impedance controller per arm, the passive arm's force set from the active arm's measured force at every
    runtime tick, every periodic state by its limit cycle; :func:`lfdpipe.replay.arms.replay_arms`), F/T noise
    seeded by ``i``. Reports ``<reports>/replay/seed<S>_setup<I>_arms.json`` (schema ``lfdpipe.replay-arms/1``:
    the run's outcome per arm, states, the process metrics, the grasp); ``record`` (a ``.mcap`` for one run,
    else a folder) also writes each run as MCAP with the stirring world's topics. Returns (path, report) per run.
    """
    from lfdpipe.errors import ConfigError
    from lfdpipe.evaluate.bimanual import check_runnable, draw_setups
    from lfdpipe.io import read_json
    from lfdpipe.parallel import run_all

    if cfg.source.world != "stirring" or cfg.source.active_arm not in ("right", "left"):
        raise ConfigError(cfg.path, "[source] world / active_arm: the replay of several arms runs the stirring world "
                                    "with one arm stirring (world = \"stirring\", active_arm = \"right\" | \"left\")")
    spec_path = Path(spec_path or cfg.pipeline.fsm)
    spec = load_spec(spec_path)
    if not isinstance(spec, S.ArmsSpec):
        raise ConfigError(cfg.path, f"{spec_path}: a spec of one arm; this pipeline's recordings hold several arms")
    check_runnable(spec, cfg.source.active_arm, spec_path)
    scenarios = draw_setups(max(indices) + 1, seed, cfg.source.active_arm)
    names = [Setup(seed, i) for i in indices]
    records = recording_paths(record, names)
    records = [None if r is None else r.replace("_amp.mcap", "_arms.mcap") for r in records]
    out_dir = cfg.pipeline.reports / "replay"
    doc = read_json(spec_path)
    from lfdpipe.io import shown_path

    calls = [(doc, shown_path(spec_path), seed, i, scenarios[i], str(out_dir), records[k])
             for k, i in enumerate(indices)]
    return run_all(_replay_arms_one, calls, label="replay (arms)", jobs=jobs, progress=progress)


def arms_replay_summary(results: list[tuple[str, dict[str, Any]]], spec_path, seed: int, setups: str) -> str:
    """Markdown: one row per run of a spec of several arms, then the process metrics as mean ± SD over the runs.
    No timings, so the same runs give the same bytes."""
    rows = ["| run | completed | grasped | coverage | rounds | bowl displacement (mm) | bowl rotation (deg) | "
            "peak passive force (N) | peak active force (N) | arms |", "|---|---|---|---|---|---|---|---|---|---|"]
    for path, r in results:
        arms = "; ".join(f"{side}: {a['outcome']}" + (f" ({a['reason']})" if a["outcome"] == "stopped" else "")
                         for side, a in r["arms"].items())
        rows.append(f"| {Path(path).stem.removesuffix('_arms')} | {int(r['completed'])} | {int(r['grasped'])} | "
                    f"{r['coverage']:.3f} | {r['rounds']:.2f} | {1000 * r['bowl_displacement_m']:.1f} | "
                    f"{r['bowl_rotation_deg']:.1f} | {r['peak_force_passive_n']:.1f} | {r['peak_force_active_n']:.1f} | "
                    f"{arms} |")

    def ms(key: str, scale: float = 1.0, fmt: str = ".3f") -> str:
        v = np.array([float(r[key]) * scale for _, r in results])
        sd = float(v.std(ddof=1)) if v.size > 1 else 0.0
        return f"{v.mean():{fmt}} ± {sd:{fmt}}"

    shown = Path(spec_path)
    lines = [f"# Replay of the learned spec of several arms: {len(results)} unseen setups", "",
             f"`lfdpipe replay` of `{shown}` on stirring setups {setups} of seed {seed} (the `[replay]` section; "
             f"the spec as learned, mode `coupled`); one report and one recording per run in `replay/`. See "
             f"docs/bimanual.md, \"Replaying both arms\".", "", *rows, "",
             f"Coverage {ms('coverage')}, rounds {ms('rounds', fmt='.2f')}, bowl displacement "
             f"{ms('bowl_displacement_m', 1000.0, '.1f')} mm, rotation {ms('bowl_rotation_deg', fmt='.1f')} deg "
             f"(mean ± SD over the runs)."]
    return "\n".join(lines) + "\n"


def run_replay_arms_stage(cfg, jobs: int | None = None, progress=None,
                          spec_path=None) -> tuple[list[tuple[str, dict[str, Any]]], Path]:
    """The ``replay`` stage of a pipeline of several arms: the ``[replay]`` setups of the stirring world, each run's
    report and recording in ``<reports>/replay/`` (``<run>_arms.json``, ``<run>_arms.mcap``), then
    ``<reports>/replay.md`` (:func:`arms_replay_summary`)."""
    from lfdpipe.io import atomic_path
    from lfdpipe.parallel import default_jobs

    indices = parse_setups(cfg.replay.setups or "0")
    spec_path = spec_path or cfg.pipeline.fsm
    results = run_replay_arms(cfg, indices, cfg.replay.seed, spec_path, jobs=jobs or default_jobs(len(indices)),
                              progress=progress, record=cfg.pipeline.reports / "replay")
    out = cfg.pipeline.reports / "replay.md"
    out.parent.mkdir(parents=True, exist_ok=True)
    from lfdpipe.io import shown_path

    with atomic_path(out) as tmp:
        tmp.write_text(arms_replay_summary(results, shown_path(Path(spec_path)), cfg.replay.seed,
                                           cfg.replay.setups or "0"), encoding="utf-8")
    return results, out


def run_arms_replay_command(cfg, mode: str, setups: str | None, seed: int | None, scenario, demo, spec_path,
                            record, jobs: int | None, progress) -> list[tuple[str, dict[str, Any]]]:
    """``lfdpipe replay`` on a pipeline of several arms: the stage without options, else the drawn ``--setup`` of
    ``--seed`` (:func:`run_replay_arms`). Scenario files and the demonstration baselines are one-arm only."""
    from lfdpipe.errors import ConfigError
    from lfdpipe.parallel import default_jobs

    if mode != "amp" or scenario is not None or demo:
        raise ConfigError(None, "--mode pos|imp, --scenario and --demo: one arm only (a pipeline of several arms "
                                "replays its spec on drawn stirring setups: --setup, --seed, --record)")
    if setups is None and seed is None and record is None:
        return run_replay_arms_stage(cfg, jobs, progress, spec_path)[0]
    try:
        indices = parse_setups((cfg.replay.setups or "0") if setups is None else setups)
    except ValueError as exc:
        raise ConfigError(None, f"--setup: {exc}") from None
    return run_replay_arms(cfg, indices, cfg.replay.seed if seed is None else seed, spec_path,
                           jobs=jobs or default_jobs(len(indices)), progress=progress, record=record)
