"""The pipeline's stages, declared once: command, config sections, inputs, outputs, code.

Every stage is a ``lfdpipe <command> --config P.toml`` that reads the artifacts of earlier
stages from the folders of the pipeline file and writes its own (docs/constraint-extraction.md,
docs/fsm.md, docs/running.md). :data:`STAGES` lists them in run order; ``lfdpipe run``
(:mod:`lfdpipe.runner`) runs them and skips a stage whose inputs, config sections, package
version and code (every package module the stage imports, :func:`code_files`, read from the import
statements, lazy ones included) are unchanged since its last successful run.
"""

from __future__ import annotations

import ast
import functools
import hashlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from lfdpipe.config import PipelinePaths

PACKAGE_DIR = Path(__file__).resolve().parent


@dataclass(frozen=True)
class Stage:
    """One stage.

    Attributes
    ----------
    command : str
        The CLI words, e.g. ``"evaluate segmentation"``.
    section : str or None
        The pipeline-file section holding its options (dotted for a sub-section, e.g.
        ``"evaluate.table2"``).
    run : str
        ``"module:function"`` of the stage's entry point, ``function(cfg, ...)``: it reads the
        inputs, writes the outputs with provenance and reports progress; the CLI command only
        parses its options and calls it (:func:`entry_point`).
    extra_modules : tuple of str
        Modules the stage's code uses besides its entry point's (the roots of :func:`code_files`
        are the entry point's module and these: :attr:`modules`).
    inputs, outputs : callable
        ``paths -> tuple of Path``, files or folders (a folder stands for every file below it).
        The outputs are what the stage writes and nothing else does.
    then : tuple of str
        Commands run after the stage, formatted with ``{output}`` (the first output), e.g. the
        spec check.
    applies : callable
        ``cfg -> bool``: whether a pipeline has the stage (default: every pipeline).
    reads : tuple of str
        Other sections whose values the stage's results depend on.
    optional : callable
        ``paths -> tuple of Path``: the inputs that may be absent, because a stage that writes them is not
        part of every pipeline (or not run by ``lfdpipe run``, as ``make evaluate-full``'s reports); an
        absent input is a state like any other (its fingerprint is None). Every other input is the raw
        folder or an output of an earlier stage of the pipeline.
    """

    command: str
    section: str | None
    run: str
    extra_modules: tuple[str, ...]
    inputs: Callable[[PipelinePaths], tuple]
    outputs: Callable[[PipelinePaths], tuple]
    then: tuple[str, ...] = ()
    applies: Callable[[Any], bool] = lambda cfg: True
    reads: tuple[str, ...] = ()
    optional: Callable[[PipelinePaths], tuple] = lambda p: ()

    @property
    def modules(self) -> tuple[str, ...]:
        """The roots of the stage's code: its entry point's module, then :attr:`extra_modules`."""
        return (self.run.partition(":")[0], *self.extra_modules)

    @property
    def sections(self) -> tuple[str, ...]:
        """Every section the stage's results depend on: :attr:`section`, then :attr:`reads`."""
        return ((self.section,) if self.section else ()) + self.reads

    @property
    def generates(self) -> bool:
        """A source stage: it writes the recordings into the raw folder (only when that is empty)."""
        return self.section == "source"


IO = "lfdpipe.io"
# imported by name (``[segment] method``), so the import scan cannot see them
SEGMENTERS = tuple(f"lfdpipe.segmenters.{m}" for m in ("demos", "bphmm", "hmm", "changepoint"))


def _replays(cfg) -> bool:
    """Whether a pipeline runs its spec in the simulated world (``[replay] setups``): the replay and
    the evaluation stages."""
    return cfg.replay.setups is not None


def _several_arms(cfg) -> bool:
    """Whether a pipeline's recordings hold several arms (``[ingest.arms.<name>]``): the dominance stage."""
    return cfg.ingest.multi_arm


def _one_arm(cfg) -> bool:
    """The stages that read one end effector's artifacts (the frames table, the figures, the segmentation's
    evaluation, and what runs a spec): a pipeline of several arms runs up to `fit` and the report."""
    return not cfg.ingest.multi_arm


def _one_arm_replays(cfg) -> bool:
    return _one_arm(cfg) and _replays(cfg)


def _stirring_replays(cfg) -> bool:
    """A pipeline of several arms on the stirring world with one arm stirring (``[source] active_arm``): its
    spec runs on both arms of that world (``evaluate bimanual``)."""
    return (cfg.ingest.multi_arm and cfg.source.generator == "simulate" and cfg.source.world == "stirring"
            and cfg.source.active_arm in ("right", "left"))


def _generator(name: str) -> Callable[[Any], bool]:
    return lambda cfg: cfg.source.generator == name


def _hand(cfg) -> bool:
    """A pipeline of the hand world (``[source] world = "hand"``, docs/object-impedance.md)."""
    return cfg.source.generator == "simulate" and cfg.source.world == "hand"


def _hand_task(task: str) -> Callable[[Any], bool]:
    return lambda cfg: _hand(cfg) and cfg.hand.task == task


def _not_hand(cfg) -> bool:
    return not _hand(cfg)


def _none(p: PipelinePaths) -> tuple:
    return ()


def _reported(p: PipelinePaths) -> tuple:
    """The stage reports the run's report shows when they are there (each stage applies to some pipelines;
    ``full/`` is ``make evaluate-full``'s)."""
    return (p.reports / "segmentation.md", p.reports / "dominance.md", p.reports / "bimanual.md",
            p.reports / "replay.md", p.reports / "table2.md", p.reports / "generalization.md",
            p.reports / "full" / "table2.md", p.reports / "full" / "generalization.md")


STAGES: tuple[Stage, ...] = (
    Stage("simulate demos", "source", "lfdpipe.sim.demos:run_simulate_stage", (IO,), _none,
          lambda p: (p.raw,), applies=lambda cfg: _generator("simulate")(cfg) and _not_hand(cfg), reads=("ingest",)),
    Stage("simulate hand", "source", "lfdpipe.hand.simulate:run_simulate_hand", (IO,), _none,
          lambda p: (p.raw,), applies=_hand, reads=("hand", "grasp.demo", "bulb.demo")),
    Stage("synthetic demos", "source", "lfdpipe.synthetic:run_synthetic_stage", (IO,), _none,
          lambda p: (p.raw,), applies=_generator("synthetic"), reads=("ingest",)),
    Stage("synthetic primitives", "source", "lfdpipe.primitives:run_primitives_stage", (IO,), _none,
          lambda p: (p.raw,), applies=_generator("primitives"), reads=("ingest",)),
    Stage("simulate dyads", "source", "lfdpipe.sim.transport.dyad:run_simulate_dyads_stage", (IO,), _none,
          lambda p: (p.raw,), applies=_generator("dyads"), reads=("dyads",)),
    Stage("ingest", "ingest", "lfdpipe.ingest:run_ingest", (IO,), lambda p: (p.raw,), lambda p: (p.demos,)),
    Stage("hand ingest", "hand", "lfdpipe.hand.ingest:run_hand_ingest", (IO,), lambda p: (p.raw,),
          lambda p: (p.demos,), applies=_hand),
    Stage("align", "align", "lfdpipe.align:run_align", (IO,), lambda p: (p.demos,),
          lambda p: (p.alignment_table, p.aligned)),
    Stage("frames", "criteria", "lfdpipe.frames:run_frames", (IO,), lambda p: (p.alignment_table, p.aligned),
          lambda p: (p.frames_table,), applies=_one_arm),
    Stage("criteria", "criteria", "lfdpipe.criteria:run_criteria", (IO,), lambda p: (p.alignment_table, p.aligned),
          lambda p: (p.criteria_table,)),
    Stage("segment", "segment", "lfdpipe.segment:run_segment", SEGMENTERS + (IO,),
          lambda p: (p.criteria_table, p.alignment_table, p.demos), lambda p: (p.segments,)),
    Stage("dominance", "dominance", "lfdpipe.dominance:run_dominance", (IO, "lfdpipe.report.dominance_figure",
                                                                       "lfdpipe.report.figures"),
          lambda p: (p.criteria_table, p.segments),
          lambda p: (p.dominance_table, p.reports / "dominance.md", p.figures / "dominance.png"),
          applies=_several_arms),
    Stage("evaluate segmentation", "evaluate", "lfdpipe.evaluate.segmentation:run_evaluate_segmentation",
          ("lfdpipe.evaluate.labels", IO), lambda p: (p.segments, p.demos),
          lambda p: (p.reports / "segmentation.md", p.reports / "segmentation.csv"), applies=_one_arm),
    Stage("figures", None, "lfdpipe.report.figures:run_figures", (IO,),
          lambda p: (p.segments, p.frames_table, p.criteria_table),
          lambda p: (p.figures / "decisions.png", p.figures / "aligned_frames.png", p.figures / "criteria.png"),
          applies=_one_arm),
    Stage("fit", "fit", "lfdpipe.fit:run_fit", ("lfdpipe.fsm.validate", "lfdpipe.fit_arms", IO),
          lambda p: (p.segments, p.criteria_table, p.alignment_table, p.aligned, p.demos, p.dominance_table),
          lambda p: (p.fsm, p.reports / "fsm.md"),
          then=("fsm validate {output}",), reads=("dominance", "cycle"), optional=lambda p: (p.dominance_table,)),
    Stage("evaluate bimanual", "evaluate.bimanual", "lfdpipe.evaluate.bimanual:run_evaluate_bimanual", (IO,),
          lambda p: (p.fsm,),
          lambda p: (p.reports / "bimanual.md", p.reports / "bimanual.csv", p.reports / "bimanual.json"),
          applies=_stirring_replays, reads=("source",)),
    Stage("replay", "replay", "lfdpipe.replay.run:run_replay_stage", (IO,), lambda p: (p.fsm,),
          lambda p: (p.reports / "replay.md", p.reports / "replay"),
          applies=lambda cfg: _one_arm_replays(cfg) or (_stirring_replays(cfg) and _replays(cfg))),
    Stage("evaluate table2", "evaluate.table2", "lfdpipe.evaluate.table2:run_evaluate_table2", (IO,),
          lambda p: (p.fsm,), lambda p: (p.reports / "table2.md", p.reports / "table2.csv", p.reports / "table2.json"),
          applies=_one_arm_replays),
    Stage("evaluate generalization", "evaluate.generalization",
          "lfdpipe.evaluate.generalization:run_evaluate_generalization", ("lfdpipe.fit", IO),
          lambda p: (p.fsm, p.segments, p.criteria_table, p.alignment_table, p.aligned, p.demos),
          lambda p: (p.reports / "generalization.md", p.reports / "generalization.csv",
                     p.reports / "generalization.json"), applies=_one_arm_replays, reads=("fit",)),
    Stage("learn grasp", "grasp", "lfdpipe.hand.grasp.learn:run_learn_grasp", (IO,), lambda p: (p.demos,),
          lambda p: (p.processed / "grasp.json",), applies=_hand_task("grasp"), reads=("hand",)),
    Stage("evaluate grasp", "grasp", "lfdpipe.hand.grasp.evaluate:run_evaluate_grasp", (IO,),
          lambda p: (p.processed / "grasp.json", p.demos, p.raw),
          lambda p: (p.reports / "report.md", p.reports / "grasp.csv", p.reports / "recovery.csv",
                     p.reports / "grasp.json", p.reports / "figures" / "relative_stiffness.png",
                     p.reports / "figures" / "robustness.png"), applies=_hand_task("grasp"), reads=("hand",)),
    Stage("learn bulb", "bulb", "lfdpipe.hand.bulb:run_learn_bulb", ("lfdpipe.hand.bulb_features", IO),
          lambda p: (p.demos,), lambda p: (p.processed / "bulb.json", p.work / "bulb_windows.parquet"),
          applies=_hand_task("bulb")),
    Stage("evaluate bulb", "bulb", "lfdpipe.evaluate.bulb:run_evaluate_bulb", ("lfdpipe.sim.hand.bulb",
                                                                              "lfdpipe.report.bulb_report", IO),
          lambda p: (p.processed / "bulb.json", p.work / "bulb_windows.parquet", p.raw),
          lambda p: (p.reports / "bulb.md", p.reports / "bulb.json", p.reports / "bulb_trials.csv",
                     p.figures / "bulb_stiffness.png", p.reports / "report.md"), applies=_hand_task("bulb"),
          reads=("hand",)),
    # joint transport, the learning half (docs/joint-transport.md): dyad runs → primitives → the transport FSM
    Stage("segment-primitives", "transport_primitives", "lfdpipe.transport.pipeline:run_segment_primitives", (IO,),
          lambda p: (p.demos,), lambda p: (p.work / "primitives.parquet",), applies=_generator("dyads")),
    Stage("learn transport", "transport_fit", "lfdpipe.transport.pipeline:run_learn_transport", (IO,),
          lambda p: (p.work / "primitives.parquet", p.demos, p.raw),
          lambda p: (p.processed / "transport.json", p.reports / "transport_fsm.md", p.work / "transport_cues.json"),
          applies=_generator("dyads"), reads=("transport_primitives",)),
    Stage("evaluate primitives", "transport_primitives", "lfdpipe.transport.pipeline:run_evaluate_primitives", (IO,),
          lambda p: (p.work / "primitives.parquet", p.processed / "transport.json", p.work / "transport_cues.json",
                     p.demos, p.raw),
          lambda p: (p.reports / "primitives.md", p.reports / "primitives.csv", p.reports / "primitive_cues.csv"),
          applies=_generator("dyads"), reads=("transport_fit",)),
    Stage("report", None, "lfdpipe.report.task_report:run_report", ("lfdpipe.fsm.show", IO),
          lambda p: (p.fsm, p.raw, *_reported(p)), lambda p: (p.reports / "report.md",), optional=lambda p: _reported(p)),
    # joint transport, the evaluation (docs/joint-transport.md): the learned transport spec on the robot, many runs
    Stage("evaluate transport", "evaluate.transport", "lfdpipe.transport.evaluate:run_evaluate_transport",
          ("lfdpipe.transport.report", IO), lambda p: (p.processed / "transport.json",),
          lambda p: (p.reports / "report.md", p.reports / "runs.csv", p.reports / "summary.json",
                     *(p.reports / "figures" / f for f in ("fig7_ball_path.png", "fig8_vision_dofs.png",
                                                          "fig9_wrench.png"))),
          applies=_generator("dyads")),
)


def entry_point(stage: Stage) -> Callable:
    """The stage's entry-point function (imported on demand)."""
    import importlib

    module, _, name = stage.run.partition(":")
    return getattr(importlib.import_module(module), name)


def module_file(module: str) -> Path | None:
    """The source file of a package module (``lfdpipe.x.y``), or None outside the package."""
    parts = module.split(".")
    if parts[0] != "lfdpipe":
        return None
    base = PACKAGE_DIR.joinpath(*parts[1:])
    for candidate in (base.with_suffix(".py"), base / "__init__.py"):
        if candidate.is_file():
            return candidate
    return None


@functools.lru_cache(maxsize=None)
def _imports(path: Path, module: str) -> frozenset[str]:
    """Package modules named by the import statements of one file (function-level ones too); parsed
    once per process (``lfdpipe run`` asks for every stage's files)."""
    names: set[str] = set()
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join(anchor + ([node.module] if node.module else []))
            else:
                base = node.module or ""
            names.add(base)
            names.update(f"{base}.{a.name}" for a in node.names)  # `from pkg import module`
    return frozenset(n for n in names if n.split(".")[0] == "lfdpipe" and module_file(n) is not None)


def code_files(*modules: str) -> list[Path]:
    """Every package source file ``modules`` import, transitively, themselves and parent packages included."""
    seen: dict[str, Path] = {}
    todo = list(modules)
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        path = module_file(name)
        if path is None:
            continue
        seen[name] = path
        parents = [".".join(name.split(".")[:k]) for k in range(1, name.count(".") + 1)]
        todo.extend(parents + sorted(_imports(path, name)))
    return sorted(set(seen.values()))


def code_hash(*modules: str) -> str:
    """SHA-256 over the package files ``modules`` import (:func:`code_files`: relative path and content
    hash of each), plus the MuJoCo assets when the simulator is among them: it changes with any change
    of the code those modules run."""
    files = list(code_files(*modules))
    if any("sim" in f.relative_to(PACKAGE_DIR).parts[:1] for f in files):
        files += sorted(p for p in (PACKAGE_DIR / "assets").rglob("*") if p.is_file())
    h = hashlib.sha256()
    for f in files:
        h.update(f.relative_to(PACKAGE_DIR).as_posix().encode() + b"\0" + hashlib.sha256(f.read_bytes()).hexdigest().encode()
                 + b"\n")
    return h.hexdigest()


#: The stages of a pipeline whose source is the primitives benchmark (``[source] generator = "primitives"``,
#: :mod:`lfdpipe.primitives`): its series and their ingest. The constraint-extraction stages need a task
#: (force, objects, one phase order), which the benchmark's toy series of shuffled motions are not.
PRIMITIVES_STAGES = ("synthetic primitives", "ingest")
#: The stages of a joint-transport pipeline (``[source] generator = "dyads"``, docs/joint-transport.md): the dyad
#: runs, their ingest, the learning half's stages and the evaluation of the learned spec on the robot; the
#: constraint-extraction stages do not apply to a carried table.
TRANSPORT_STAGES = ("simulate dyads", "ingest", "segment-primitives", "learn transport", "evaluate primitives",
                    "evaluate transport")


#: The stages of a hand-world pipeline (``[source] world = "hand"``): its own source, ingest, learning and
#: evaluation stages (each with its ``applies``); the constraint-extraction chain reads an arm's end effector.
HAND_STAGES = ("simulate hand", "hand ingest", "learn grasp", "evaluate grasp", "learn bulb", "evaluate bulb")


def stages_of(cfg) -> tuple[Stage, ...]:
    """The stages a parsed pipeline file has (:attr:`Stage.applies`; for the primitives benchmark only
    :data:`PRIMITIVES_STAGES`, for the hand world only :data:`HAND_STAGES`, for the joint-transport dyads only
    :data:`TRANSPORT_STAGES`), in run order."""
    chosen = tuple(s for s in STAGES if s.applies(cfg))
    if cfg.source.generator == "primitives":
        chosen = tuple(s for s in chosen if s.command in PRIMITIVES_STAGES)
    if _hand(cfg):
        chosen = tuple(s for s in chosen if s.command in HAND_STAGES)
    if cfg.source.generator == "dyads":
        chosen = tuple(s for s in chosen if s.command in TRANSPORT_STAGES)
    return chosen
