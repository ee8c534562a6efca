"""``lfdpipe report``: one Markdown report of a pipeline run, ``<reports>/report.md``.

It gathers what the run's stages wrote, in one place, and never pastes a number: the data (the
demonstrations, their vegetables and layouts), the extracted constraints (the state table of
``fsm show`` and the segmentation's scores against the ground truth), the extraction figures, the
learned skill on the simulated arm (``replay.md`` and a contact sheet rendered from the first
replay's recording), Table II (``table2.md``), the generalisation and its ablations
(``generalization.md``), the summaries of the full protocol's reports when ``make evaluate-full``
has written them (``<reports>/full/``, marked stale when made with another spec) and the scene
picture. A part whose stage did not run (a pipeline without a
replay, a real dataset without a simulator) says so and names the command that makes it.

Ground truth (the recordings' ``/lfd/*`` topics) is read here for the description of the data
only; nothing learned reads it. The report holds no timings or absolute paths, so the same run
gives the same bytes.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["build_report", "run_report"]


def _rel(path: Path, base: Path) -> str:
    """``path`` relative to the report's folder (Markdown links), POSIX separators."""
    import os

    return Path(os.path.relpath(Path(path).resolve(), Path(base).resolve())).as_posix()


def _body(markdown: str, demote: bool = True) -> str:
    """Markdown without its title line; with ``demote``, its headings one level down."""
    lines = markdown.splitlines()
    if lines and lines[0].startswith("# "):
        lines = lines[1:]
    return "\n".join(("#" + ln) if demote and ln.startswith("#") else ln for ln in lines).strip() + "\n"


def _mean_sd(values) -> str:
    a = np.asarray(values, dtype=float)
    sd = float(a.std(ddof=1)) if a.size > 1 else 0.0
    return f"{a.mean():.3f} ± {sd:.3f}"


def data_section(cfg) -> list[str]:
    """The demonstrations: count, vegetables and teacher passes (``simulation_report.json`` of ``simulate
    demos``), the layouts (each recording's ``/lfd/scenario``), or the ingest report's count for other data."""
    raw = cfg.pipeline.raw
    sim = raw / "simulation_report.json"
    ingest = cfg.pipeline.demos / "ingest_report.json"
    out = ["## The data", ""]
    if not sim.exists():
        if ingest.exists():
            summary = json.loads(ingest.read_text(encoding="utf-8"))["summary"]
            out += [f"{summary['inputs']} recordings ingested: {summary['ok']} complete, {summary['partial']} "
                    f"partial, {summary['rejected']} rejected (the ingest report, `ingest_report.json`); no "
                    "simulation report, so no vegetables or layouts to describe.", ""]
        else:
            out += ["No recordings have been ingested yet (`lfdpipe ingest`).", ""]
        return out
    rep = json.loads(sim.read_text(encoding="utf-8"))
    demos = rep["demos"]
    if rep.get("schema") == "lfdpipe.stirring_simulation_report/1":
        return out + stirring_data(rep)
    by_type: dict[str, list[dict]] = {}
    for d in demos:
        by_type.setdefault(d["vegetable"]["type"], []).append(d)
    out += [f"{len(demos)} teacher demonstrations in the MuJoCo grating world (`simulate demos --seed "
            f"{rep['seed']}`): {rep['successful_passes']} of {rep['passes']} passes successful by the process "
            "model's definition.", "",
            "| vegetable | demos | length (m) | mass (g) | passes per demo | grams per demo |",
            "|---|---|---|---|---|---|"]
    for kind in sorted(by_type):
        ds = by_type[kind]
        lengths = [d["vegetable"]["length_m"] for d in ds]
        out.append(f"| {kind} | {len(ds)} | {_mean_sd(lengths)} ({min(lengths):.3f}–{max(lengths):.3f}) | "
                   f"{_mean_sd([d['vegetable']['mass_g'] for d in ds])} | "
                   f"{_mean_sd([d['n_passes'] for d in ds])} | {_mean_sd([d['grated_g'] for d in ds])} |")
    layouts = _layouts(raw, demos)
    if layouts:
        g = np.array([lay["grater_position"] for lay in layouts])
        b = np.array([lay["bowl_position"] for lay in layouts])
        yaw = np.degrees([lay["grater_yaw"] for lay in layouts])
        out += ["", "Layouts (base frame, m; from each recording's ground truth): grater x "
                f"{g[:, 0].min():.2f}–{g[:, 0].max():.2f}, y {g[:, 1].min():.2f}–{g[:, 1].max():.2f}, yaw "
                f"{yaw.min():.0f}–{yaw.max():.0f}°; bowl x {b[:, 0].min():.2f}–{b[:, 0].max():.2f}, y "
                f"{b[:, 1].min():.2f}–{b[:, 1].max():.2f}."]
    return out + [""]


def stirring_data(rep: dict) -> list[str]:
    """The stirring world's demonstrations (its ``simulation_report.json``): who stirred, and the teacher's
    outcome by the process model (docs/stirring-world.md), mean ± SD over the demonstrations."""
    demos = rep["demos"]
    arms = {d["active_arm"] for d in demos}
    m = [d["metrics"] for d in demos]
    rows = [("wall coverage", [x["coverage"] for x in m], 1.0), ("rounds completed", [x["rounds_completed"] for x in m], 1.0),
            ("bowl displacement during the stir (mm)", [x["bowl_displacement_m"] for x in m], 1000.0),
            ("bowl rotation during the stir (°)", [x["bowl_rotation_deg"] for x in m], 1.0),
            ("mean wall force (N)", [x["mean_wall_force_n"] for x in m], 1.0),
            ("stir duration (s)", [x["stir_duration_s"] for x in m], 1.0)]
    out = [f"{len(demos)} teacher demonstrations in the two-arm stirring world (`simulate demos --seed {rep['seed']}`, "
           f"`[source] active_arm = \"{rep.get('active', 'protocol')}\"`): the {' and the '.join(sorted(arms))} arm "
           "stirs, the other holds the bowl. By the process model:", "", "| quantity | mean ± SD |", "|---|---|"]
    out += [f"| {name} | {_mean_sd(np.asarray(v, dtype=float) * scale)} |" for name, v, scale in rows]
    return out + [""]


def dominance_section(cfg) -> list[str]:
    """Several arms: ``dominance.md`` (each arm's role per joint state, and its figure)."""
    path = cfg.pipeline.reports / "dominance.md"
    return _included(path, "Arm dominance", "Not run (`lfdpipe dominance`).")


def _layouts(raw: Path, demos: list[dict]) -> list[dict[str, Any]]:
    from lfdpipe.errors import LfdpipeError
    from lfdpipe.sim.record import read_ground_truth

    out = []
    for d in demos:
        path = raw / Path(d["path"]).name
        try:
            scene = (read_ground_truth(path).scenario or {}).get("scene")
        except (LfdpipeError, OSError):
            return []
        if not isinstance(scene, dict):
            return []
        out.append(scene)
    return out


def constraints_section(cfg) -> list[str]:
    """The state table of the spec and the segmentation's scores, with the extraction figures."""
    from lfdpipe.fsm.show import states_table
    from lfdpipe.replay.run import load_spec

    reports = cfg.pipeline.reports
    out = ["## The extracted constraints", ""]
    if cfg.pipeline.fsm.exists():
        table = states_table(load_spec(cfg.pipeline.fsm))
        out += [_body(table, demote=cfg.ingest.multi_arm)]
    else:
        out += ["No spec yet (`lfdpipe fit`).", ""]
    seg = reports / "segmentation.md"
    if seg.exists():
        pooled = [ln for ln in seg.read_text(encoding="utf-8").splitlines() if ln.startswith(("| demo |", "|---",
                                                                                              "| pooled", "| mean"))]
        out += ["Segmentation against the ground-truth phases (`evaluate segmentation`; per demo in "
                f"[segmentation.md]({_rel(seg, reports)})):", "", *pooled, ""]
    figures = [f for f in ("aligned_frames.png", "criteria.png", "decisions.png") if (cfg.pipeline.figures / f).exists()]
    for name in figures:
        out += [f"![{name.removesuffix('.png').replace('_', ' ')}]({_rel(cfg.pipeline.figures / name, reports)})", ""]
    return out


def _included(path: Path, title: str, missing: str) -> list[str]:
    """A stage's Markdown report under ``title``, or ``missing`` when the stage has not run."""
    out = [f"## {title}", ""]
    if path.exists():
        return out + [_body(path.read_text(encoding="utf-8"))]
    return out + [missing, ""]


def _until(markdown: str, heading: str) -> str:
    """``markdown`` up to (without) its first line starting with ``heading``."""
    lines = markdown.splitlines()
    cut = next((i for i, ln in enumerate(lines) if ln.startswith(heading)), len(lines))
    return "\n".join(lines[:cut])


def _rebase_links(markdown: str, folder: str) -> str:
    """Relative Markdown links and images of a report in ``folder`` (relative to the report's folder)
    made relative to the report's folder instead; absolute, web and anchor links unchanged."""
    import re

    return re.sub(r"\]\((?![a-z]+:|/|#)([^)\s]+)\)", lambda m: f"]({folder}/{m.group(1)})", markdown)


#: The full protocol's reports (``make evaluate-full``, ``<reports>/full/``) and the heading their
#: summary ends at: the report shows the summaries and links the rest.
FULL_PARTS = (("table2.md", "## Table II, repeat", "Table II"),
              ("generalization.md", "## Layouts", "Generalisation and ablations"))


def full_protocol_section(cfg) -> list[str]:
    """The summaries of the full protocol's reports in ``<reports>/full/`` (``make evaluate-full``), each
    marked stale when its header does not name the current spec's behaviour sha256
    (:func:`lfdpipe.fsm.spec.behaviour_sha256`, the same in every checkout); a pointer when absent."""
    from lfdpipe.fsm.spec import behaviour_sha256
    from lfdpipe.io import read_json, shown_path

    reports = cfg.pipeline.reports
    full = reports / "full"
    out = ["## The full protocol", ""]
    present = [(full / name, stop, title) for name, stop, title in FULL_PARTS if (full / name).exists()]
    if not present and cfg.replay.setups is None:  # a pipeline without the simulated evaluation
        return []
    if not present:
        return out + ["Not run here: `make evaluate-full` runs Table II with 3 repeats and the generalisation on "
                      "50 layouts into `full/`; the sections above are the short protocol of `make run`.", ""]
    current = behaviour_sha256(read_json(cfg.pipeline.fsm))[:16] if cfg.pipeline.fsm.exists() else None
    out += ["`make evaluate-full` (the protocol at full size; the sections above are `make run`'s short one). "
            "Summaries; the full reports are linked.", ""]
    for path, stop, title in present:
        text = path.read_text(encoding="utf-8")
        out += [f"### {title} ([{_rel(path, reports)}]({_rel(path, reports)}))", ""]
        if current is not None and current not in text:
            out += [f"**Stale**: made with another spec than the current `{shown_path(cfg.pipeline.fsm)}` "
                    f"(behaviour sha256 `{current}`); rerun `make evaluate-full`.", ""]
        out += [_rebase_links(_body(_body(_until(text, stop))), _rel(path.parent, reports))]
    return out


def replay_section(cfg, sheet: Path | None) -> list[str]:
    """``replay.md`` and the contact sheet of its first run."""
    reports = cfg.pipeline.reports
    out = _included(reports / "replay.md", "The learned skill on the simulated arm",
                    "No replay (the pipeline has no `[replay]` setups, or `lfdpipe replay` has not run).")
    if sheet is not None and sheet.exists():
        out += [f"![the first replayed run]({_rel(sheet, reports)})", ""]
    amp = cfg.pipeline.figures / "replay_amp.png"
    if amp.exists():
        out += [f"![a replayed run: force, tool tip, stiffness]({_rel(amp, reports)})", ""]
    return out


def build_report(cfg, sheet: Path | None = None) -> str:
    """The report's Markdown (see the module docstring); ``sheet``: the contact sheet of a replay."""
    reports = cfg.pipeline.reports
    name = cfg.pipeline.name
    out = [f"# {name}: the report of a pipeline run", "",
           f"Written by `lfdpipe report --config {Path(cfg.path).name}` from what this run's stages wrote "
           f"under `{_rel(reports, Path.cwd()) if reports.resolve().is_relative_to(Path.cwd()) else reports}`; "
           "every number below comes from those artifacts.", ""]
    out += data_section(cfg)
    out += constraints_section(cfg)
    if cfg.ingest.multi_arm:
        out += dominance_section(cfg)
        out += _included(reports / "bimanual.md", "Both arms on the simulated robots",
                         "Not run (`lfdpipe evaluate bimanual`: the replay of both arms against a stiff and a "
                         "fixed-impedance holding arm, docs/bimanual.md).")
        out += _included(reports / "replay.md", "The learned skill of both arms, replayed",
                         "No replay (the pipeline has no `[replay]` setups, or `lfdpipe replay` has not run).")
        return "\n".join(out).rstrip() + "\n"
    out += replay_section(cfg, sheet)
    out += _included(reports / "table2.md", "Table II: the paper's protocol",
                     "Not run (`lfdpipe evaluate table2`).")
    out += _included(reports / "generalization.md", "Generalisation and ablations",
                     "Not run (`lfdpipe evaluate generalization`).")
    out += full_protocol_section(cfg)
    scene = cfg.pipeline.figures / "scene.png"
    if scene.exists():
        out += ["## The scene", "", f"![the grating world]({_rel(scene, reports)})", ""]
    return "\n".join(out).rstrip() + "\n"


def contact_sheet(cfg) -> Path | None:
    """Render the contact sheet of the first replay recording in ``<reports>/replay/`` into
    ``<reports>/figures/replay_sheet.png`` (6 frames; None when there is no recording or no OpenGL)."""
    recordings = sorted((cfg.pipeline.reports / "replay").glob("*_amp.mcap"))
    if not recordings:
        return None
    import tempfile

    from lfdpipe.io import atomic_path
    from lfdpipe.sim.render import RenderError, render_recording

    out = cfg.pipeline.figures / "replay_sheet.png"
    out.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        try:
            video = render_recording(recordings[0], Path(tmp) / "replay.gif", fps=1.0, speed=1.0, format="gif",
                                     width=480, height=360, contact_sheet=6)
        except RenderError:
            return None
        sheet = video.with_name(f"{video.stem}_sheet.png")
        with atomic_path(out) as dest:
            dest.write_bytes(sheet.read_bytes())
    return out


def run_report(cfg, progress=None) -> Path:
    """The ``report`` stage: ``<reports>/report.md`` (and the replay's contact sheet, when there is a replay)."""
    from lfdpipe.io import atomic_path

    sheet = contact_sheet(cfg)
    out = cfg.pipeline.reports / "report.md"
    out.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(out) as tmp:
        tmp.write_text(build_report(cfg, sheet), encoding="utf-8")
    return out
