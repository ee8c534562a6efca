"""The pipeline's stages, declared once: command, config section, inputs, outputs, code.

Every stage is a ``lfdpipe <command> --config P.toml`` that reads the artifacts of earlier
stages from the folders of the pipeline file and writes its own (docs/constraint-extraction.md,
docs/fsm.md). :data:`STAGES` lists them in run order; the Makefile's stage rules are generated
from it (``lfdpipe stages --make``), so a rule's prerequisites are the stage's inputs, the
pipeline file and every package module the stage's code imports (:func:`code_files`, read from
the import statements, lazy ones included), never a hand-kept list.
"""

from __future__ import annotations

import ast
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from lfdpipe.config import PipelinePaths

PACKAGE_DIR = Path(__file__).resolve().parent
RAW_MARKER = "$(RAW_MARKER)"  # the Makefile's "recordings complete" marker (a make variable, not a path)


@dataclass(frozen=True)
class Stage:
    """One stage.

    Attributes
    ----------
    command : str
        The CLI words, e.g. ``"evaluate segmentation"``.
    section : str or None
        The pipeline-file section holding its options.
    run : str
        ``"module:function"`` of the stage's entry point, ``function(cfg, ...)``: it reads the
        inputs, writes the outputs with provenance and reports progress; the CLI command only
        parses its options and calls it (:func:`entry_point`).
    extra_modules : tuple of str
        Modules the stage's code uses besides its entry point's (the roots of :func:`code_files`
        are the entry point's module and these: :attr:`modules`).
    inputs, outputs : callable
        ``paths -> tuple of Path`` (and :data:`RAW_MARKER` for the recordings); the first output is
        the one a build tool tracks.
    then : tuple of str
        Extra commands after the stage (``{output}`` is the first output), e.g. the spec check.
    applies : callable
        ``cfg -> bool``: whether a pipeline has the stage (default: every pipeline).
    """

    command: str
    section: str | None
    run: str
    extra_modules: tuple[str, ...]
    inputs: Callable[[PipelinePaths], tuple]
    outputs: Callable[[PipelinePaths], tuple]
    then: tuple[str, ...] = ()
    applies: Callable[[Any], bool] = lambda cfg: True

    @property
    def modules(self) -> tuple[str, ...]:
        """The roots of the stage's code: its entry point's module, then :attr:`extra_modules`."""
        return (self.run.partition(":")[0], *self.extra_modules)


IO = "lfdpipe.io"


def _replays(cfg) -> bool:
    """Whether a pipeline runs its spec in the simulated world (``[replay] setups``): the replay and
    the evaluation stages."""
    return cfg.replay.setups is not None


STAGES: tuple[Stage, ...] = (
    Stage("ingest", "ingest", "lfdpipe.ingest:run_ingest", (IO,), lambda p: (RAW_MARKER,),
          lambda p: (p.demos / "ingest_report.json",)),
    Stage("align", "align", "lfdpipe.align:run_align", (IO,), lambda p: (p.demos / "ingest_report.json",),
          lambda p: (p.alignment_table, p.aligned)),
    Stage("frames", "criteria", "lfdpipe.frames:run_frames", (IO,), lambda p: (p.alignment_table,),
          lambda p: (p.frames_table,)),
    Stage("criteria", "criteria", "lfdpipe.criteria:run_criteria", (IO,), lambda p: (p.alignment_table,),
          lambda p: (p.criteria_table,)),
    Stage("segment", "segment", "lfdpipe.segment:run_segment", (IO,),
          lambda p: (p.criteria_table, p.alignment_table), lambda p: (p.segments,)),
    Stage("evaluate segmentation", "evaluate", "lfdpipe.evaluate.segmentation:run_evaluate_segmentation",
          ("lfdpipe.evaluate.labels", IO), lambda p: (p.segments, p.demos / "ingest_report.json"),
          lambda p: (p.reports / "segmentation.md",)),
    Stage("figures", None, "lfdpipe.report.figures:run_figures", (IO,),
          lambda p: (p.segments, p.frames_table, p.criteria_table), lambda p: (p.figures / "decisions.png",)),
    Stage("fit", "fit", "lfdpipe.fit:run_fit", ("lfdpipe.fsm.validate", IO),
          lambda p: (p.segments, p.criteria_table, p.alignment_table), lambda p: (p.fsm,),
          then=("fsm validate {output}",)),
    Stage("replay", "replay", "lfdpipe.replay.run:run_replay_stage", (IO,), lambda p: (p.fsm,),
          lambda p: (p.reports / "replay.md",), applies=_replays),
    Stage("evaluate table2", "evaluate.table2", "lfdpipe.evaluate.table2:run_evaluate_table2", (IO,), lambda p: (p.fsm,),
          lambda p: (p.reports / "table2.md",), applies=_replays),
    Stage("evaluate generalization", "evaluate.generalization", "lfdpipe.evaluate.generalization:run_evaluate_generalization",
          ("lfdpipe.fit", IO), lambda p: (p.fsm, p.segments, p.criteria_table, p.alignment_table),
          lambda p: (p.reports / "generalization.md",), applies=_replays),
    Stage("report", None, "lfdpipe.report.task_report:run_report", ("lfdpipe.fsm.show", IO),
          lambda p: (p.fsm, p.reports / "segmentation.md", p.reports / "replay.md", p.reports / "table2.md",
                     p.reports / "generalization.md"),
          lambda p: (p.reports / "report.md",)),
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


def _imports(path: Path, module: str) -> set[str]:
    """Package modules named by the import statements of one file (function-level ones too)."""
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
    return {n for n in names if n.split(".")[0] == "lfdpipe" and module_file(n) is not None}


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


def stages_of(cfg) -> tuple[Stage, ...]:
    """The stages a parsed pipeline file has (:attr:`Stage.applies`), in run order."""
    return tuple(s for s in STAGES if s.applies(cfg))


def make_rules(paths: PipelinePaths, pipeline: str, repo: Path, stages: tuple[Stage, ...] = STAGES) -> str:
    """Make rules for ``stages`` (see the module docstring), paths relative to ``repo``."""

    def rel(p) -> str:
        if isinstance(p, str):
            return p
        p = Path(p).resolve()
        return str(p.relative_to(repo)) if p.is_relative_to(repo) else str(p)

    lines = ["# Generated by `lfdpipe stages --make` from lfdpipe/stages.py: do not edit.", "",
             "STAGE_TARGETS := " + " ".join(rel(s.outputs(paths)[0]) for s in stages), ""]
    # an input that only a stage this pipeline lacks would write is not a prerequisite
    absent = {str(Path(o).resolve()) for s in STAGES if s not in stages for o in s.outputs(paths)}
    for stage in stages:
        target = rel(stage.outputs(paths)[0])
        code = [rel(f) for f in code_files(*stage.modules)]
        prereqs = [rel(p) for p in stage.inputs(paths) if not (isinstance(p, Path) and p.suffix == "")
                   and not (isinstance(p, Path) and str(p.resolve()) in absent)]
        lines.append(f"{target}: {' '.join([*prereqs, pipeline, *code])}")
        lines.append(f"\t$(LFDPIPE) {stage.command} --config {pipeline}")
        lines.extend(f"\t$(LFDPIPE) {extra.format(output='$@')}" for extra in stage.then)
        lines.append("")
    return "\n".join(lines)
