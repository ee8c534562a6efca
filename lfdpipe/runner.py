"""``lfdpipe run``: a pipeline's stages in order, each skipped when nothing it depends on changed.

A stage (:data:`lfdpipe.stages.STAGES`) is *up to date* when its last successful run recorded, in
the task's manifest (``<work>/manifest.json``, :data:`MANIFEST_SCHEMA`), the same

- **inputs**: the content hash of every input (a file's SHA-256; a folder's over its files' relative
  paths and hashes, names starting with ``.`` and ``*.tmp`` left out; an absent input is a state of
  its own),
- **config**: the resolved values of the stage's sections (:attr:`Stage.sections`; a section's own
  sub-sections that belong to other stages, e.g. ``[evaluate.table2]`` for ``evaluate
  segmentation``, are left out), defaults included, so an edit that changes no value changes nothing,
- **code**: the package version and the hash of every package module the stage imports
  (:func:`lfdpipe.stages.code_files`; with the MuJoCo assets when that code is the simulator's),

and its outputs are still what that run wrote. Hashes are of content, never of times: a stage that
reruns and writes the same bytes leaves the stages after it up to date.

The source stages (``simulate demos``, ``synthetic demos``) write into the raw folder, which
otherwise holds the lab's recordings and is never modified: they run only when the raw folder is
empty, or holds exactly what their own last run wrote (then, when their key changed, those files
are replaced). A folder with anything else in it is kept as it is, and the stage says so.

The runner does not import a stage's code to decide; it calls ``execute(stage)`` for the stages
that run (the CLI runs the stage's command in-process, so its messages, progress and errors are
the command's own) and records each success at once, atomically: an interrupted run resumes at the
stage it was in.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence

from lfdpipe.stages import STAGES, Stage, stages_of
from lfdpipe.stages import code_hash as stages_code_hash

MANIFEST_SCHEMA = "lfdpipe.manifest/1"

__all__ = ["Decision", "fingerprint", "stage_key", "plan", "run_pipeline", "select", "manifest_path"]


def _ignored(path: Path) -> bool:
    return path.name.startswith(".") or path.name.endswith(".tmp")


def _sha_file(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def fingerprint(path: Path) -> str | None:
    """SHA-256 of a file's bytes, or of a folder's files (relative POSIX path and hash of each, sorted;
    dot-names and ``*.tmp`` left out); None when the path does not exist."""
    path = Path(path)
    if path.is_file():
        return _sha_file(path)
    if not path.is_dir():
        return None
    h = hashlib.sha256(b"folder\0")
    for f in sorted(p for p in path.rglob("*") if p.is_file()):
        rel = f.relative_to(path)
        if any(_ignored(Path(part)) for part in rel.parts):
            continue
        h.update(rel.as_posix().encode() + b"\0" + _sha_file(f).encode() + b"\n")
    return h.hexdigest()


def section_values(cfg, name: str) -> dict[str, Any]:
    """The resolved values of section ``name`` (dotted for a sub-section) as plain JSON, without the
    sub-sections that are other stages' sections."""
    value: Any = cfg
    for part in name.split("."):
        value = getattr(value, part)
    owned = {s.section for s in STAGES if s.section and s.section.startswith(name + ".")}
    out = value.to_dict() if hasattr(value, "to_dict") else dataclasses.asdict(value)
    return {k: v for k, v in out.items() if f"{name}.{k}" not in owned}


def code_hash(stage: Stage) -> str:
    """SHA-256 over the stage's code files (and the MuJoCo assets, when the simulator is among them):
    :func:`lfdpipe.stages.code_hash` of :attr:`Stage.modules`."""
    return stages_code_hash(*stage.modules)


def _canonical(obj: Any) -> str:
    return hashlib.sha256(json.dumps(obj, sort_keys=True, default=str).encode()).hexdigest()


def stage_key(cfg, stage: Stage) -> dict[str, Any]:
    """What a stage's results depend on: ``inputs`` (``[path, hash]`` per input), ``config`` (hash of
    its sections' values), ``code`` (hash) and ``version``."""
    from lfdpipe import __version__

    return {"inputs": [[str(p), fingerprint(p)] for p in stage.inputs(cfg.pipeline)],
            "config": _canonical({name: section_values(cfg, name) for name in stage.sections}),
            "code": code_hash(stage), "version": __version__}


def outputs_state(cfg, stage: Stage) -> list[list]:
    """``[path, hash]`` of every output of the stage (None for an absent one)."""
    return [[str(p), fingerprint(p)] for p in stage.outputs(cfg.pipeline)]


# ---------------------------------------------------------------------------
# The manifest


def manifest_path(cfg) -> Path:
    """``<work>/manifest.json``: one task's record of its stages' last successful runs."""
    return cfg.pipeline.work / "manifest.json"


def load_manifest(path: Path) -> dict[str, Any]:
    """The manifest's stage records (``{}`` when absent, unreadable or of another schema: every stage
    then counts as never run)."""
    try:
        doc = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}
    if not isinstance(doc, dict) or doc.get("schema") != MANIFEST_SCHEMA or not isinstance(doc.get("stages"), dict):
        return {}
    return doc["stages"]


def save_manifest(path: Path, stages: dict[str, Any]) -> None:
    from lfdpipe.io import write_json

    write_json(path, {"schema": MANIFEST_SCHEMA, "stages": stages})


# ---------------------------------------------------------------------------
# Deciding


@dataclass
class Decision:
    """Whether a stage runs, and why (``reason``, one line)."""

    stage: Stage
    run: bool
    reason: str
    key: dict[str, Any] = field(default_factory=dict, repr=False)
    seconds: float | None = None
    status: str = "pending"  # "up to date", "kept", "done", "failed", "not run"


def _recordings(raw: Path) -> list[Path]:
    return [p for p in sorted(raw.iterdir()) if not _ignored(p)] if raw.is_dir() else []


def _why(stage: Stage, key: dict, outputs: list, record: dict | None, force: bool) -> str | None:
    """The reason a (non-source) stage must run, or None when it is up to date."""
    if force:
        return "forced (--force)"
    if record is None or record.get("status") != "done":
        return "never run" if record is None else "its last run did not finish"
    old = record.get("key", {})
    if old.get("version") != key["version"]:
        return f"package version {old.get('version')} → {key['version']}"
    if old.get("code") != key["code"]:
        return "its code changed"
    if old.get("config") != key["config"]:
        return "config changed: " + ", ".join(f"[{s}]" for s in stage.sections)
    before = dict(map(tuple, old.get("inputs", [])))
    changed = [p for p, h in key["inputs"] if before.get(p, "never") != h]
    if changed:
        return "inputs changed: " + ", ".join(Path(p).name for p in changed)
    recorded = dict(map(tuple, record.get("outputs", [])))
    for p, h in outputs:
        if h is None:
            return f"output missing: {Path(p).name}"
        if recorded.get(p) != h:
            return f"output changed since its run: {Path(p).name}"
    return None


def _decide(cfg, stage: Stage, record: dict | None, force: bool) -> Decision:
    key = stage_key(cfg, stage)
    outputs = outputs_state(cfg, stage)
    reason = _why(stage, key, outputs, record, force)
    if not stage.generates:
        return Decision(stage, reason is not None, reason or "up to date", key)
    raw = cfg.pipeline.raw
    present = _recordings(raw)
    ours = record is not None and (record.get("status") == "running"
                                   or dict(map(tuple, record.get("outputs", []))).get(str(raw)) == outputs[0][1])
    if not present:
        return Decision(stage, True, "the raw folder is empty", key)
    if not ours:
        return Decision(stage, False, f"the raw folder holds recordings ({len(present)} files): kept", key)
    if reason is None:
        return Decision(stage, False, "up to date", key)
    return Decision(stage, True, reason + f" (replacing its {len(present)} files)", key)


def select(stages: Sequence[Stage], start: str | None = None, until: str | None = None) -> tuple[Stage, ...]:
    """``stages`` from ``start`` to ``until`` (commands, inclusive); ``ValueError`` naming the choices
    for an unknown one."""
    names = [s.command for s in stages]
    for what, name in (("--from", start), ("--until", until)):
        if name is not None and name not in names:
            raise ValueError(f"{what}: unknown stage {name!r} (expected one of: {', '.join(names)})")
    lo = names.index(start) if start else 0
    hi = names.index(until) + 1 if until else len(names)
    if hi <= lo:
        raise ValueError(f"--until {until!r} comes before --from {start!r}")
    return tuple(stages[lo:hi])


def plan(cfg, stages: Sequence[Stage] | None = None, force: bool = False) -> list[Decision]:
    """The decisions of a dry run: each stage as the manifest stands, and a stage after one that runs
    marked as running after it when it reads that one's outputs (whether it will depends on the bytes
    that stage writes)."""
    stages = tuple(stages_of(cfg) if stages is None else stages)
    manifest = load_manifest(manifest_path(cfg))
    out: list[Decision] = []
    produced: dict[str, str] = {}
    for stage in stages:
        d = _decide(cfg, stage, manifest.get(stage.command), force)
        if not d.run and not stage.generates:
            upstream = [produced[str(p)] for p in stage.inputs(cfg.pipeline) if str(p) in produced]
            if upstream:
                d = Decision(stage, True, f"may run: reads what {upstream[0]} writes", d.key)
        if d.run:
            produced.update({str(p): stage.command for p in stage.outputs(cfg.pipeline)})
        out.append(d)
    return out


def _clear_raw(raw: Path) -> None:
    """Remove the files a source stage wrote (the raw folder's non-hidden files: it held nothing else)."""
    import shutil

    for p in _recordings(raw):
        shutil.rmtree(p) if p.is_dir() else p.unlink()


def run_pipeline(cfg, execute: Callable[[Stage], int], stages: Sequence[Stage] | None = None, force: bool = False,
                 on_decision: Callable[[Decision], None] | None = None,
                 on_done: Callable[[Decision], None] | None = None) -> list[Decision]:
    """Run ``stages`` (default: every stage of the pipeline) in order, deciding each just before it
    runs (so a rerun that wrote the same bytes leaves the next stages up to date).

    ``execute(stage)`` runs one stage and returns its exit code (0: success). A success is recorded
    in the manifest at once; the first failure stops the run (the stage's record is dropped, so it
    runs again next time) and the stages after it are ``"not run"``. Returns every decision, with
    ``status`` and ``seconds``.
    """
    stages = tuple(stages_of(cfg) if stages is None else stages)
    path = manifest_path(cfg)
    manifest = load_manifest(path)
    decisions: list[Decision] = []
    failed = False
    for stage in stages:
        if failed:
            decisions.append(Decision(stage, False, "not run (an earlier stage failed)", status="not run"))
            continue
        d = _decide(cfg, stage, manifest.get(stage.command), force)
        if on_decision:
            on_decision(d)
        if not d.run:
            d.status = "up to date" if d.reason == "up to date" else "kept"
            decisions.append(d)
            continue
        if stage.generates:
            if manifest.get(stage.command) is not None:
                _clear_raw(cfg.pipeline.raw)
            manifest[stage.command] = {"status": "running"}
            save_manifest(path, manifest)
        else:
            manifest.pop(stage.command, None)
            save_manifest(path, manifest)
        t0 = time.perf_counter()
        code = execute(stage)
        d.seconds = time.perf_counter() - t0
        if code != 0:
            d.status = "failed"
            manifest.pop(stage.command, None)
            failed = True
        else:
            d.status = "done"
            manifest[stage.command] = {"status": "done", "key": stage_key(cfg, stage) if stage.generates else d.key,
                                       "outputs": outputs_state(cfg, stage), "seconds": round(d.seconds, 2)}
        save_manifest(path, manifest)
        if on_done:
            on_done(d)
        decisions.append(d)
    return decisions
