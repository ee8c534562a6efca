"""The learning half's stages (docs/joint-transport.md, "Learning the primitives"): I/O around the pure
functions of :mod:`lfdpipe.transport.primitives` and :mod:`lfdpipe.transport.learn`.

- ``segment-primitives``: the ingested dyad runs (``<work>/demos/``, several arms, the table an object)
  → ``<work>/primitives.parquet``, one row per primitive segment (:func:`save_primitives`).
- ``learn transport``: segments + the follower's wrench → ``<processed>/transport.json`` (``lfdpipe.transport/1``,
  validated against its JSON Schema) and ``<reports>/transport_fsm.md``.
- ``evaluate primitives``: boundaries and types against the recordings' truth (``/lfd/status``: both
  carriers' walked velocities), and the learned cues against the partner model's (``/lfd/scenario``) →
  ``<reports>/primitives.md`` and ``.csv``.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from lfdpipe.errors import InputError
from lfdpipe.evaluate.stats import finite_mean_sd as _mean_sd
from lfdpipe.transport.primitives import AXIS_NAMES, Segment, SegmentOptions

PRIMITIVES_SCHEMA = "lfdpipe.transport_primitives/1"


def primitives_path(paths) -> Path:
    """``<work>/primitives.parquet``."""
    return paths.work / "primitives.parquet"


def spec_path(paths) -> Path:
    """``<processed>/transport.json``."""
    return paths.processed / "transport.json"


def cues_path(paths) -> Path:
    """``<work>/transport_cues.json``: the per-run latency and threshold fits behind the spec's cues."""
    return paths.work / "transport_cues.json"


def segment_options(cfg) -> SegmentOptions:
    """The :class:`~lfdpipe.transport.primitives.SegmentOptions` of ``[transport_primitives]``."""
    p = cfg.transport_primitives
    return SegmentOptions(window_s=p.window_s, seg_rate_hz=p.seg_rate_hz, penalty_factor=p.penalty_factor,
                          min_duration_s=p.min_duration_s, noise_floor=p.noise_floor, v_stop=tuple(p.v_stop),
                          dv_tol=tuple(p.dv_tol))


# ---------------------------------------------------------------------------
# reading the dyad runs


def _yaw(quat: np.ndarray) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    return np.unwrap(Rotation.from_quat(np.asarray(quat)[:, [1, 2, 3, 0]]).as_euler("ZYX")[:, 0])


def follower_wrench(demo, follower: str, tare_s: float) -> np.ndarray:
    """The follower's tared wrench in its walking frame, shape (n, 6), N and N·m: the recorded wrench the
    table exerts on its grip (world axes) rotated by the grip's yaw, minus its mean over the first
    ``tare_s`` (the F/T sensor tared at rest: bias and carried weight removed)."""
    arm = demo.arms[follower]
    if arm.force is None or arm.torque is None:
        raise InputError(demo.meta.get("source", {}).get("path"),
                         f"arm {follower!r} has no force/torque: the cues need the follower's wrench")
    from scipy.spatial.transform import Rotation

    world_to_walking = Rotation.from_euler("z", _yaw(arm.quat)[:, None]).inv()
    out = np.column_stack([world_to_walking.apply(arm.force), world_to_walking.apply(arm.torque)])
    n0 = max(1, int(np.searchsorted(demo.t, tare_s)))
    return out - out[:n0].mean(axis=0)


def _dataset(cfg, stage: str):
    from lfdpipe.io import load_dataset
    from lfdpipe.records import MultiArmDemoSet

    demos = load_dataset(cfg.pipeline.demos)
    p = cfg.transport_primitives
    if not isinstance(demos, MultiArmDemoSet):
        raise InputError(cfg.pipeline.demos, f"{stage}: expected dyad runs with several arms ([ingest.arms]),"
                                             " got single-arm demonstrations")
    if p.follower not in demos.arm_names:
        raise InputError(cfg.path, f"transport_primitives.follower: {p.follower!r} is not an arm of the runs"
                                   f" (arms: {', '.join(demos.arm_names)})")
    if p.table not in demos.object_names:
        raise InputError(cfg.path, f"transport_primitives.table: {p.table!r} is not an object of the runs"
                                   f" (objects: {', '.join(demos.object_names) or 'none'})")
    return demos


# ---------------------------------------------------------------------------
# the primitives table


_AX = AXIS_NAMES


def save_primitives(path: Path, segments: Mapping[str, Sequence[Segment]], metadata: Mapping[str, Any]) -> Path:
    """Write the segments of every demo as one Parquet table: ``demo_id``, ``index``, ``start_s``, ``end_s``
    (s, demo clock), ``v0_<axis>``, ``v1_<axis>`` (fitted velocity at start and end; fwd, lat m/s, yaw rad/s,
    table frame), ``kind_<axis>``, ``type``."""
    from lfdpipe.io import write_parquet

    rows = [(d, k, s) for d, segs in segments.items() for k, s in enumerate(segs)]
    cols: dict[str, Any] = {"demo_id": np.array([d for d, _, _ in rows], dtype=str),
                            "index": np.array([k for _, k, _ in rows], dtype=np.int64),
                            "start_s": np.array([s.start_s for *_, s in rows]),
                            "end_s": np.array([s.end_s for *_, s in rows])}
    for j, a in enumerate(_AX):
        cols[f"v0_{a}"] = np.array([s.v0[j] for *_, s in rows])
        cols[f"v1_{a}"] = np.array([s.v1[j] for *_, s in rows])
    for j, a in enumerate(_AX):
        cols[f"kind_{a}"] = np.array([s.kinds[j] for *_, s in rows], dtype=str)
    cols["type"] = np.array([s.type for *_, s in rows], dtype=str)
    return write_parquet(path, cols, {"schema": PRIMITIVES_SCHEMA, **metadata})


def load_primitives(path: Path) -> tuple[dict[str, list[Segment]], dict[str, Any]]:
    """Read :func:`save_primitives`' table back: segments per demo id (in order), metadata."""
    from lfdpipe.io import read_parquet

    cols, meta = read_parquet(path, " (run `lfdpipe segment-primitives` first)")
    if meta.get("schema") != PRIMITIVES_SCHEMA:
        raise InputError(path, f"schema: expected {PRIMITIVES_SCHEMA!r}, got {meta.get('schema')!r}")
    need = ["demo_id", "index", "start_s", "end_s", "type", *[f"{p}_{a}" for p in ("v0", "v1", "kind") for a in _AX]]
    for c in need:
        if c not in cols:
            raise InputError(path, f"missing column {c!r}")
    out: dict[str, list[Segment]] = {}
    order = np.lexsort((cols["index"], cols["demo_id"]))
    for i in order:
        seg = Segment(float(cols["start_s"][i]), float(cols["end_s"][i]),
                      tuple(float(cols[f"v0_{a}"][i]) for a in _AX), tuple(float(cols[f"v1_{a}"][i]) for a in _AX),
                      tuple(str(cols[f"kind_{a}"][i]) for a in _AX), str(cols["type"][i]))
        out.setdefault(str(cols["demo_id"][i]), []).append(seg)
    return out, meta


# ---------------------------------------------------------------------------
# stage: segment-primitives


def run_segment_primitives(cfg, progress=None) -> Path:
    """The ``segment-primitives`` stage: every run's table velocity cut into primitives."""
    from lfdpipe.io import provenance
    from lfdpipe.progress import SILENT
    from lfdpipe.transport.primitives import planar_velocity, segment_primitives

    progress = progress or SILENT
    demos = _dataset(cfg, "segment-primitives")
    opts = segment_options(cfg)
    progress.start("segment-primitives", len(demos))
    segments = {}
    for d in demos:
        table = d.objects[cfg.transport_primitives.table]
        segments[d.demo_id] = segment_primitives(d.t, planar_velocity(d.t, table.pos, table.quat, opts.window_s), opts)
        progress.advance()
    out = primitives_path(cfg.pipeline)
    return save_primitives(out, segments, {"provenance": provenance(cfg, cfg.transport_primitives.to_dict(), cfg.pipeline.demos),
                                           "n_demos": len(demos)})


# ---------------------------------------------------------------------------
# stage: learn transport


def learn_inputs(cfg) -> list:
    """The :class:`~lfdpipe.transport.learn.DemoPrimitives` of every run (segments + the follower's wrench)."""
    from lfdpipe.transport.learn import DemoPrimitives

    segments, _ = load_primitives(primitives_path(cfg.pipeline))
    demos = _dataset(cfg, "learn transport")
    out = []
    for d in demos:
        if d.demo_id not in segments:
            raise InputError(primitives_path(cfg.pipeline), f"no primitives of demo {d.demo_id!r}"
                                                            " (re-run `lfdpipe segment-primitives`)")
        out.append(DemoPrimitives(d.demo_id, d.t, tuple(segments[d.demo_id]),
                                  follower_wrench(d, cfg.transport_primitives.follower, cfg.transport_primitives.tare_s)))
    return out


def cue_options(cfg):
    """The :class:`~lfdpipe.transport.learn.CueOptions` of ``[transport_fit]``."""
    from lfdpipe.transport.learn import CueOptions

    f = cfg.transport_fit
    return CueOptions(pre_s=f.pre_s, post_s=f.post_s, hold_s=f.hold_s, quantile=f.quantile,
                      min_count=f.min_count, components=tuple(f.components))


def to_spec(learned, cfg, provenance: Mapping[str, Any]):
    """The ``lfdpipe.transport/1`` spec of a :class:`~lfdpipe.transport.learn.LearnedFsm`, with the admittance
    and vision gains of ``[transport_fit]``."""
    from lfdpipe.fsm.spec import Provenance
    from lfdpipe.transport.spec import (TRANSPORT_SCHEMA, Admittance, HapticCue, PrimitiveState, TransportSpec,
                                        Transition, Velocity, VisionGains)

    f = cfg.transport_fit
    states = [PrimitiveState(s.name, s.primitive, Velocity(*s.velocity), s.duration_s) for s in learned.states]
    transitions = [Transition(t.source, t.target,
                              None if t.cue is None else HapticCue(t.cue.component, t.cue.direction,
                                                                   round(t.cue.threshold, 4), round(t.cue.hold_s, 4)))
                   for t in learned.transitions]
    return TransportSpec(schema=TRANSPORT_SCHEMA, task=cfg.pipeline.name, frame="walking", initial=learned.initial,
                         states=states, transitions=transitions,
                         admittance=Admittance(list(f.admittance_mass), list(f.admittance_damping),
                                               list(f.admittance_stiffness)),
                         vision=VisionGains(f.kp_x, f.kd_x, f.kp_y, f.kd_y, list(f.goal_m)),
                         provenance=Provenance(**provenance))


def _provenance_fields(cfg) -> dict[str, Any]:
    """The spec's provenance: version, pipeline file, the SHA-256 of the primitives table and of every recording
    (the runs' MCAP files, not their ingested Parquet files, whose metadata holds absolute paths: the same
    recordings give the same spec in any folder)."""
    from lfdpipe import __version__
    from lfdpipe.io import sha256_file, shown_path

    files = [primitives_path(cfg.pipeline), *sorted(Path(cfg.pipeline.raw).glob("*.mcap"))]
    return {"lfdpipe_version": __version__, "pipeline": str(cfg.path),
            "inputs": {shown_path(f): sha256_file(f) for f in files}, "seed": 0,
            "options": {"transport_primitives": cfg.transport_primitives.to_dict(), "transport_fit": cfg.transport_fit.to_dict()}}


def fsm_markdown(learned, title: str) -> str:
    """The learned states and transitions as Markdown tables, with each cue's evidence."""
    lines = [f"# {title}", "", "Velocities in the robot's walking frame (forward m/s, lateral m/s, turning rad/s). "
             "A cue fires when the follower's tared wrench component passes ±threshold for `hold_s`; "
             "the threshold is the median over the transition's occurrences of the force at the follower's "
             "commitment (the lag `hold_s` before its response, docs/joint-transport.md).", "",
             f"Initial state: `{learned.initial}`.", "",
             "| state | primitive | velocity | ramp [s] | segments |", "|---|---|---|---|---|"]
    for s in learned.states:
        ramp = "–" if s.duration_s is None else f"{s.duration_s:.2f}"
        v = ", ".join(f"{x:+.3f}" for x in s.velocity)
        lines.append(f"| `{s.name}` | {s.primitive} | ({v}) | {ramp} | {s.n_segments} |")
    lines += ["", "| from | to | cue | threshold | hold [s] | seen | force at commitment (median, IQR) |",
              "|---|---|---|---|---|---|---|"]
    for t in learned.transitions:
        if t.cue is None:
            lines.append(f"| `{t.source}` | `{t.target}` | end of ramp | – | – | {t.count} | – |")
            continue
        c = t.cue
        q = np.quantile(c.thresholds_n, [0.25, 0.5, 0.75]) if c.thresholds_n else [math.nan] * 3
        sign = "+" if c.direction == "positive" else "−"
        lines.append(f"| `{t.source}` | `{t.target}` | {sign}{c.component} | {c.threshold:.2f} | {c.hold_s:.2f} | "
                     f"{t.count} | {q[1]:.2f} ({q[0]:.2f}–{q[2]:.2f}) |")
    return "\n".join(lines) + "\n"


def run_learn_transport(cfg, progress=None) -> Path:
    """The ``learn transport`` stage: the learned FSM as ``<processed>/transport.json`` (validated against the
    shipped JSON Schema) and ``<reports>/transport_fsm.md``."""
    from lfdpipe.io import atomic_write_bytes, write_json
    from lfdpipe.progress import SILENT
    from lfdpipe.transport.learn import learn_fsm
    from lfdpipe.transport.spec import save_spec, validate_document

    progress = progress or SILENT
    progress.start("learn transport", 1)
    inputs = learn_inputs(cfg)
    learned = learn_fsm(inputs, cue_options(cfg))
    prov = _provenance_fields(cfg)
    spec = to_spec(learned, cfg, prov)
    validate_document(spec.to_dict(), spec_path(cfg.pipeline))
    out = save_spec(spec_path(cfg.pipeline), spec)
    write_json(cues_path(cfg.pipeline), {
        "schema": "lfdpipe.transport_cues/1", "provenance": prov, "hold_s": cfg.transport_fit.hold_s,
        "cues": [{"source": t.source, "target": t.target, "component": t.cue.component, "direction": t.cue.direction,
                  "threshold": round(t.cue.threshold, 6), "at_commitment": [round(v, 6) for v in t.cue.thresholds_n],
                  "peaks": [round(v, 6) for v in t.cue.peaks], "slopes": [round(v, 6) for v in t.cue.slopes]}
                 for t in learned.transitions if t.cue is not None],
        "noise_sd": {k: round(v, 6) for k, v in learned.noise_sd.items()}})
    atomic_write_bytes(cfg.pipeline.reports / "transport_fsm.md",
                       fsm_markdown(learned, f"Learned transport FSM of {cfg.pipeline.name}: {len(learned.states)} "
                                             f"states from {len(inputs)} runs").encode())
    progress.advance()
    return out


# ---------------------------------------------------------------------------
# stage: evaluate primitives


def _recording(demo) -> Path:
    path = Path(demo.meta.get("source", {}).get("path", ""))
    if not path.is_file():
        raise InputError(path, f"recording of demo {demo.demo_id!r} not found (needed for its ground truth)")
    return path


def run_truth(demo, opts: SegmentOptions, follower: str = "rear") -> tuple[np.ndarray, dict[str, Any], list[dict[str, Any]]]:
    """The ground truth of one dyad run, from its recording: the true primitive type per sample (demo clock),
    the follower model (``/lfd/scenario``: thresholds, hold, reaction) and the follower's switches (from
    ``/lfd/status``: cue component, force at the threshold crossing, crossing and ramp-start times, s)."""
    from lfdpipe.sim.transport.recording import read_transport_ground_truth
    from lfdpipe.transport.primitives import dyad_truth

    path = _recording(demo)
    gt = read_transport_ground_truth(path)
    dyad = gt.scenario.get("dyad") if isinstance(gt.scenario, dict) else None
    if not dyad or not gt.status:
        raise InputError(path, "not a dyad recording: no 'dyad' in /lfd/scenario or no /lfd/status")
    t_abs = gt.status_t + (gt.epoch_ns or 0) / 1e9 - float(demo.meta["t0_s"])
    ends = [e for e in gt.status[0] if all(f"v_{a}" in gt.status[0][e] for a in AXIS_NAMES)]
    if len(ends) < 2:
        raise InputError(path, "/lfd/status: expected the walked velocities v_fwd, v_lat, v_yaw of both carriers")
    walked = [np.column_stack([np.interp(demo.t, t_abs, [s[e][f"v_{a}"] for s in gt.status]) for a in AXIS_NAMES])
              for e in ends]
    stiffness = dyad.get("stiffness")
    weights = [stiffness[e] for e in ends] if isinstance(stiffness, dict) and all(e in stiffness for e in ends) else None
    truth = dyad_truth(demo.t, walked, opts, weights=weights)
    switches, last = [], None
    for s in gt.status:
        f = s.get(follower, {})
        n = f.get("n_switches")
        if n is not None and n != last and n and n > 0:
            switches.append({"cue": f.get("cue"), "f_cross": f.get("f_cross"), "t_cross": f.get("t_cross"),
                             "t_switch": f.get("t_switch")})
        last = n
    return truth, dyad["follower"], switches


def cue_timing(demo, segs: Sequence[Segment], switches: Sequence[Mapping[str, Any]], cues: Mapping, cfg
               ) -> list[dict[str, Any]]:
    """Per detected transition of one run that has a learned cue and a follower switch near it (whose
    threshold crossing lies in the cue's window): the time the cue fires on the recorded wrench minus the
    switch's ramp start, s (None: the cue does not fire in the window)."""
    from lfdpipe.transport.learn import WRENCH_COMPONENTS, cue_fire_time, state_name

    f = cfg.transport_fit
    wrench = follower_wrench(demo, cfg.transport_primitives.follower, cfg.transport_primitives.tare_s)
    names = [state_name(s) for s in segs]
    out = []
    for k in range(1, len(segs)):
        cue = cues.get((names[k - 1], names[k]))
        if cue is None:
            continue
        t_b = segs[k].start_s
        near = [s for s in switches if s.get("t_cross") is not None and np.isfinite(s["t_cross"])
                and t_b - f.pre_s - 0.5 <= s["t_cross"] <= t_b + f.post_s]
        if not near:
            continue
        truth = min(near, key=lambda s: abs(s["t_cross"] - t_b))
        sign = 1.0 if cue.direction == "positive" else -1.0
        fired = cue_fire_time(demo.t, sign * wrench[:, WRENCH_COMPONENTS.index(cue.component)], cue.threshold,
                              cue.hold_s, t_b - f.pre_s, t_b + f.post_s)
        out.append({"demo": demo.demo_id, "boundary_s": t_b, "transition": f"{names[k - 1]} -> {names[k]}",
                    "error_s": None if fired is None else fired - float(truth["t_switch"])})
    return out


def _fmt(m: float, s: float) -> str:
    return "–" if not np.isfinite(m) else f"{m:.3f} ± {s:.3f}"


def run_evaluate_primitives(cfg, progress=None) -> Path:
    """The ``evaluate primitives`` stage: boundary P/R/F of the primitives per run (mean ± SD over runs, and
    pooled), type accuracy, and the learned cues against the follower model's truth → ``<reports>/primitives.md``
    and ``.csv``."""
    from lfdpipe.evaluate.segmentation import evaluate, rows_to_csv
    from lfdpipe.io import atomic_write_bytes
    from lfdpipe.progress import SILENT
    from lfdpipe.transport.primitives import boundaries, labels_at
    from lfdpipe.transport.spec import load_spec

    progress = progress or SILENT
    opts = segment_options(cfg)
    tol = cfg.transport_primitives.tolerance_s
    segments, _ = load_primitives(primitives_path(cfg.pipeline))
    spec = load_spec(spec_path(cfg.pipeline))
    demos = _dataset(cfg, "evaluate primitives")
    progress.start("evaluate primitives", len(demos))
    inputs, predicted, models, switches, type_acc, timing = {}, {}, [], [], {}, []
    cues = {(tr.source, tr.target): tr.cue for tr in spec.transitions if tr.cue is not None}
    for d in demos:
        if d.demo_id not in segments:
            raise InputError(primitives_path(cfg.pipeline), f"no primitives of demo {d.demo_id!r}")
        truth, model, sw = run_truth(d, opts, cfg.transport_primitives.follower)
        segs = segments[d.demo_id]
        pred = labels_at(d.t, segs)
        inputs[d.demo_id] = (d.t, truth, boundaries(segs))
        predicted[d.demo_id] = pred
        type_acc[d.demo_id] = float(np.mean(pred == truth))
        models.append(model)
        switches += sw
        timing += cue_timing(d, segs, sw, cues, cfg)
        progress.advance()
    ev = evaluate(inputs, tol, predicted)
    rows = [{"demo": k, **{c: v[c] for c in ("n_true", "n_detected", "hits", "precision", "recall", "f_measure",
                                             "mean_abs_error_s", "v_measure")}, "type_accuracy": type_acc[k]}
            for k, v in ev.per_demo.items()]
    stats = {c: _mean_sd([r[c] for r in rows]) for c in ("precision", "recall", "f_measure", "mean_abs_error_s",
                                                          "type_accuracy", "v_measure")}
    p = ev.pooled
    lines = [f"# Primitives of {cfg.pipeline.name}: {len(rows)} dyad runs", "",
             f"Boundary tolerance ±{tol:g} s. The truth of a run is the pair's joint plan: the two carriers' walked "
             "velocities averaged with their stiffness as weights, ramping where it changes faster than 0.15 "
             "m/s² (rad/s²), pieces shorter than a primitive merged (docs/joint-transport.md). "
             "Type accuracy: share of samples whose detected primitive type equals the true one.", "",
             "| metric | mean ± SD over runs | pooled |", "|---|---|---|"]
    for c, name in (("precision", "boundary precision"), ("recall", "boundary recall"), ("f_measure", "boundary F"),
                    ("mean_abs_error_s", "mean abs. boundary error [s]"), ("type_accuracy", "type accuracy"),
                    ("v_measure", "V-measure")):
        pooled = f"{p[c]:.3f}" if c in p else "–"
        lines.append(f"| {name} | {_fmt(*stats[c][:2])} | {pooled} |")
    # cues against the follower model's truth
    hold_truth = _mean_sd([m["hold_s"] + m["reaction_s"] for m in models])
    lines += ["", "## Learned haptic cues vs the follower model", "",
              "Truth: the follower of each run drew its thresholds, hold and reaction delay (the partner model, "
              "`/lfd/scenario`); *at its switches* is the follower's own force at the threshold crossings that made "
              "it switch (`/lfd/status`). The learned hold is a design value (`[transport_fit] hold_s`): the "
              "follower's threshold and latency are confounded in the recordings, so the learned threshold is "
              "the force `hold_s` before the follower's response, above its threshold by the rise over the "
              "rest of its latency (docs/joint-transport.md).", "",
              "| component | truth threshold (runs) | at its switches | learned transitions (threshold) | "
              "learned hold [s] | truth hold + reaction [s] |", "|---|---|---|---|---|---|"]
    cue_rows = []
    for comp in sorted({c for m in models for c in m["thresholds"]}):
        truth_t = _mean_sd([m["thresholds"][comp] for m in models])
        at_sw = _mean_sd([abs(s["f_cross"]) for s in switches if s["cue"] == comp])
        learned = [(tr, tr.cue) for tr in spec.transitions if tr.cue is not None and tr.cue.component == comp]
        shown = "; ".join(f"`{tr.source}`→`{tr.target}` {'+' if c.direction == 'positive' else '−'}{c.threshold:.2f}"
                          for tr, c in learned) or "–"
        holds = sorted({round(c.hold_s, 3) for _, c in learned})
        lines.append(f"| {comp} | {_fmt(*truth_t[:2])} | {_fmt(*at_sw[:2])} (n = {at_sw[2]}) | {shown} | "
                     f"{', '.join(f'{h:.2f}' for h in holds) or '–'} | {_fmt(*hold_truth[:2])} |")
        for tr, c in learned:
            cue_rows.append({"demo": f"cue {tr.source} -> {tr.target}", "component": comp, "direction": c.direction,
                             "threshold": c.threshold, "hold_s": c.hold_s, "truth_threshold_mean": truth_t[0],
                             "truth_threshold_sd": truth_t[1], "truth_latency_mean": hold_truth[0]})
    err = [e["error_s"] for e in timing if e["error_s"] is not None]
    m_err = _mean_sd(err)
    fired = sum(e["error_s"] is not None for e in timing)
    lines += ["", "Timing: on every detected transition that has a learned cue and a switch of the follower near it, "
              "the time the learned cue fires on the recorded wrench minus the time the follower started its ramp "
              f"(truth): {_fmt(*m_err[:2])} s over {m_err[2]} transitions; |error| median "
              f"{np.median(np.abs(err)) if err else math.nan:.3f} s, within 0.25 s: "
              f"{np.mean(np.abs(err) <= 0.25) if err else math.nan:.2f}; the cue did not fire on "
              f"{len(timing) - fired} of {len(timing)}."]
    from lfdpipe.io import read_json

    evidence = read_json(cues_path(cfg.pipeline))
    latency = _mean_sd([m["hold_s"] + m["reaction_s"] for m in models])[0]
    lines += ["", f"Consistency: with the followers' mean latency ({latency:.3f} s) and each occurrence's rise slope s, "
              f"the learned force {evidence['hold_s']:g} s before the response implies the follower's threshold "
              "T ≈ f − s (L − hold):", ""]
    for c in evidence["cues"]:
        implied = [f - s_ * (latency - evidence["hold_s"]) for f, s_ in zip(c["at_commitment"], c["slopes"])]
        truth_c = _mean_sd([m["thresholds"][c["component"]] for m in models if c["component"] in m["thresholds"]])
        lines.append(f"- `{c['source']}`→`{c['target']}` ({'+' if c['direction'] == 'positive' else '−'}"
                     f"{c['component']}): implied {_fmt(*_mean_sd(implied)[:2])} (n = {len(implied)}), truth "
                     f"{_fmt(*truth_c[:2])}")
    lines += ["", "## Per run", "", "| run | n_true | n_detected | hits | P | R | F | mean abs. error [s] | "
              "type accuracy |", "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['demo']} | {r['n_true']} | {r['n_detected']} | {r['hits']} | {r['precision']:.3f} | "
                     f"{r['recall']:.3f} | {r['f_measure']:.3f} | {r['mean_abs_error_s']:.3f} | "
                     f"{r['type_accuracy']:.3f} |")
    out = cfg.pipeline.reports / "primitives.md"
    atomic_write_bytes(out, ("\n".join(lines) + "\n").encode())
    csv_rows = [{k: (round(v, 6) if isinstance(v, float) else v) for k, v in r.items()} for r in rows]
    atomic_write_bytes(out.with_suffix(".csv"), rows_to_csv(csv_rows).encode())
    if cue_rows:
        atomic_write_bytes(cfg.pipeline.reports / "primitive_cues.csv", rows_to_csv(cue_rows).encode())
    return out
