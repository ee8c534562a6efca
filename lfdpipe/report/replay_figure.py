"""The figure of one replayed (``amp``) run, drawn from its recording (``lfdpipe replay --record``).

:func:`replay_series` reads the recording into arrays on one uniform clock (a pure function of
the file; tested on its own), :func:`plot_replay` draws them and :func:`replay_figure` does both
and writes the PNG atomically. Panels, on a shared time axis (s, simulation time):

1. the normal force in the grater frame (``F_z``, the force the tool applies on the grater:
   ``/lwr/ee_wrench`` negated; < 0 presses into the grater) against the executor's desired force
   (``/replay/desired_force``, drawn where the executed state has a force axis), N;
2. the tool tip's height above the grater surface (grater-frame ``z``) and its position along the
   grater (``x``, the stroke), m; the tip is the end effector ⊕ the tool centre point of
   ``/tf_static`` (``ee → tcp``) when the recording has one, else the flange;
3. the stiffness factor per axis of the state's frame (``/replay/stiffness``; none on force axes).

The background is shaded by the executed FSM state (``/replay/state``), each pass of the
process model (``/lfd/passes``, evaluation-only ground truth) is marked (green successful, red
failed with its outcome) with its grams, and the title gives the vegetable, its length before and
after, the passes and grams (``/lfd/vegetable``, ``/lfd/metrics``). The rig's topic names are read
from the recording's ``/lfd/recording`` (:class:`~lfdpipe.sim.record.RigConfig` defaults without it);
the measured streams are put on the uniform clock by ingest (:func:`lfdpipe.ingest.ingest_file`,
100 Hz, dropouts filled), the executor's 500 Hz topics are sampled onto it (the latest message at
or before each sample).

Notation: ``n`` samples of the uniform clock; grater frame: origin at the centre of the blade
surface, ``x`` the cutting direction, ``z`` the surface normal (:mod:`lfdpipe.sim.scene`).
"""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from lfdpipe.errors import InputError

log = logging.getLogger(__name__)

__all__ = ["ReplaySeries", "StateSpan", "plot_replay", "replay_figure", "replay_series"]

GRATER = "grater"
STATE_TOPIC = "/replay/state"


@dataclass(frozen=True)
class StateSpan:
    """One visit of an FSM state: its index in the spec, name, frame and time span (s)."""

    index: int
    name: str
    frame: str
    start_s: float
    end_s: float


@dataclass(frozen=True)
class LegChange:
    """A change of the executed leg (``/replay/leg``): time (s), state index, leg index, cycle, leg name."""

    t_s: float
    state: int
    leg: int
    cycle: int
    name: str


@dataclass(frozen=True, eq=False)
class ReplaySeries:
    """What the replay figure draws, read from one recording (:func:`replay_series`).

    Attributes
    ----------
    name : str
        The recording's file stem.
    t : ndarray, shape (n,), s
        Simulation time, uniform (the ingest clock).
    force_n : ndarray, shape (n,), N
        Measured ``F_z`` in the grater frame, the force the tool applies (``-/lwr/ee_wrench``).
    desired_force_n : ndarray, shape (n,), N
        The executor's desired ``F_z`` in the grater frame; NaN where the executed state has no
        force axis (every stiffness factor > 0).
    tip_height_m, stroke_m : ndarray, shape (n,), m
        The tool tip's ``z`` (height above the blade surface) and ``x`` (along the grater) in the
        grater frame.
    tcp_offset_m : ndarray, shape (3,), m, or None
        The ``ee → tcp`` offset of ``/tf_static`` (end-effector frame); ``None``: the tip is the flange.
        It is the vegetable's tip when it was mounted: as the vegetable wears, the real tip is
        higher by the length grated off.
    tip_height_worn_m : ndarray, shape (n,), m, or None
        ``tip_height_m`` plus the length grated off so far (``/lfd/passes`` grams spread over each
        pass, the ``/lfd/vegetable`` radius; :func:`lfdpipe.replay.baselines.loss_over_time`):
        the worn vegetable's tip. ``None`` without a vegetable radius.
    spec : str or None
        The spec that ran, as the recording names it (``/lfd/scenario``), else ``spec_path``.
    stiffness : ndarray, shape (n, 3)
        Stiffness factor per axis (x, y, z) of the state's frame; NaN on force axes.
    state_index : ndarray of int, shape (n,)
        Index (in the spec) of the state executed at each sample.
    states : tuple of StateSpan
        The state visits in order, from ``/replay/state``.
    legs : tuple of LegChange
    passes : tuple of PassEvent
        ``/lfd/passes``, times on ``t``'s clock.
    holds : tuple of dict
        ``/replay/tracking`` (``object``, ``start_s``, ``duration_s``).
    vegetable, metrics, scenario : dict or None
        ``/lfd/vegetable``, ``/lfd/metrics``, ``/lfd/scenario``.
    """

    name: str
    t: np.ndarray
    force_n: np.ndarray
    desired_force_n: np.ndarray
    tip_height_m: np.ndarray
    stroke_m: np.ndarray
    tcp_offset_m: np.ndarray | None
    stiffness: np.ndarray
    state_index: np.ndarray
    states: tuple[StateSpan, ...]
    legs: tuple[LegChange, ...] = ()
    passes: tuple = ()
    holds: tuple[dict, ...] = ()
    vegetable: dict | None = None
    metrics: dict | None = None
    scenario: dict | None = None
    tip_height_worn_m: np.ndarray | None = None
    spec: str | None = None


_RIG_TOPIC_FIELDS = ("ee_pose_topic", "wrench_topic", "wrench_frame", "tcp_topic", "tcp_frame", "object_topics",
                     "object_frames")


def _rig(recording_info: dict | None):
    """The topics of the :class:`RigConfig` the recording was written with (its ``/lfd/recording``), else
    the defaults."""
    from lfdpipe.errors import LfdpipeError
    from lfdpipe.sim.record import RigConfig

    rig = (recording_info or {}).get("rig")
    if not isinstance(rig, dict):
        return RigConfig()
    try:
        return replace(RigConfig(), **{k: rig[k] for k in _RIG_TOPIC_FIELDS if k in rig})
    except (LfdpipeError, TypeError, ValueError):  # a foreign rig record: the defaults' topics
        return RigConfig()


def _ingest_config(rig, with_tcp: bool):
    from lfdpipe.config import EeConfig, IngestConfig, ObjectConfig

    ee = EeConfig(pose_topic=rig.ee_pose_topic, wrench_topic=rig.wrench_topic,
                  tcp_topic=rig.tcp_topic if with_tcp else None, tcp_frame=rig.tcp_frame if with_tcp else None,
                  wrench_frame=rig.wrench_frame, force=True, torque=False)
    objects = tuple(ObjectConfig(name=n, topic=t) for n, t in rig.object_topics)
    return IngestConfig(ee=ee, objects=objects)


def _hold(times: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Per sample of ``t``, the index of the latest of ``times`` at or before it (0 before the first)."""
    return np.clip(np.searchsorted(times, t + 1e-9, side="right") - 1, 0, max(times.size - 1, 0))


def _leg_names(spec) -> dict[tuple[int, int], str]:
    """``(state index, leg index) → leg name`` of ``spec`` (empty without one)."""
    if spec is None:
        return {}
    return {(st.index, k): leg.name for st in spec.states for k, leg in enumerate(st.legs)}


def _strings(path: Path, data) -> list[str]:
    """``data`` of a scanned ``std_msgs/msg/String`` topic (CDR or JSON)."""
    from lfdpipe.ros2 import cdr

    if data.encoding == "json":
        try:
            return [str(json.loads(bytes(p))["data"]) for p in data.payloads]
        except (ValueError, KeyError, TypeError) as exc:
            raise InputError(path, f"topic {data.topic!r}: not std_msgs/msg/String JSON ({exc})") from None
    return cdr.decode_string(data.payloads, source=f"{path}: topic {data.topic!r}")


def _json_events(path: Path, data) -> list[dict]:
    out = []
    for text in _strings(path, data):
        try:
            value = json.loads(text)
        except json.JSONDecodeError as exc:
            raise InputError(path, f"topic {data.topic!r}: not JSON ({exc})") from None
        if not isinstance(value, dict):
            raise InputError(path, f"topic {data.topic!r}: expected a JSON object, got {text[:40]!r}")
        out.append(value)
    return out


def replay_series(recording: str | Path, spec_path: str | Path | None = None) -> ReplaySeries:
    """Read one replay recording into the arrays of the replay figure (see :class:`ReplaySeries`).

    ``spec_path``: the spec that ran (``fsm.json``), for the legs' names; by default the one the
    recording names in ``/lfd/scenario`` if that file exists, else none (legs are numbered).

    Raises
    ------
    InputError
        Naming the file: not a readable MCAP, not a replay recording (no ``/replay/state``, or
        another executor topic missing), no grater track, or a spec whose states are not the run's.
    """
    from lfdpipe.ingest import ingest_file
    from lfdpipe.replay.baselines import loss_over_time
    from lfdpipe.replay.recording import EXECUTOR_TOPICS
    from lfdpipe.rotations import rotation_from_wxyz
    from lfdpipe.ros2.names import VECTOR3_STAMPED, WRENCH_STAMPED
    from lfdpipe.ros2.scan import decode_topic, scan_mcap
    from lfdpipe.sim.record import RigConfig, read_ground_truth

    path = Path(recording)
    if not path.is_file():
        raise InputError(path, "no such file")
    truth = read_ground_truth(path)  # also: a readable MCAP, else one line naming it
    rig = _rig(truth.recording)
    tcp_topic = rig.tcp_topic or RigConfig.tcp_topic
    topic = {k: EXECUTOR_TOPICS[k] for k in ("state", "leg", "desired_force", "stiffness", "tracking")}
    scan = scan_mcap(path, {*topic.values(), tcp_topic})
    data = {k: scan.topics.get(v) for k, v in topic.items()}
    if data["state"] is None or not data["state"].payloads:
        raise InputError(path, f"no {topic['state']} topic: not a replay recording (write one with"
                               " `lfdpipe replay --record`)")
    for key, kind in (("desired_force", WRENCH_STAMPED), ("stiffness", VECTOR3_STAMPED)):
        if data[key] is None or not data[key].payloads:
            raise InputError(path, f"no {topic[key]} topic: not a complete replay recording")
        if data[key].schema_name != kind:
            raise InputError(path, f"topic {topic[key]!r} has type {data[key].schema_name!r}, expected {kind}")
    if GRATER not in dict(rig.object_topics):
        raise InputError(path, f"no {GRATER!r} object in the recording's rig (objects:"
                               f" {[n for n, _t in rig.object_topics]})")
    epoch_ns = truth.epoch_ns if truth.epoch_ns is not None else int(data["state"].log_ns[0])

    def secs(d) -> np.ndarray:
        return (np.asarray([] if d is None else d.log_ns, dtype=np.int64) - epoch_ns) / 1e9

    # the tool centre point: a static ee -> tcp transform
    tcp = None
    if tcp_topic in scan.topics and scan.topics[tcp_topic].payloads:
        tf = decode_topic(path, scan.topics[tcp_topic], rig.tcp_frame)
        if len(tf):
            tcp = np.array(tf.pos[0], dtype=float)

    demo = ingest_file(path, _ingest_config(rig, tcp is not None))
    t = demo.t + (demo.meta["t0_s"] - epoch_ns / 1e9)
    grater = demo.objects[GRATER]
    inv_g = rotation_from_wxyz(grater.quat).inv()
    tip = demo.ee_pos if tcp is None else demo.ee_pos + rotation_from_wxyz(demo.ee_quat).apply(tcp)
    tip_g = inv_g.apply(tip - grater.pos)
    force_g = inv_g.apply(-np.asarray(demo.ee_force))  # the force the tool applies

    # executor topics (log time = stamp, simulation clock), sampled onto t
    k = _hold(secs(data["desired_force"]), t)
    desired = inv_g.apply(np.asarray(decode_topic(path, data["desired_force"]).force)[k])[:, 2]
    sb = decode_topic(path, data["stiffness"])
    k = _hold(secs(data["stiffness"]), t)
    stiffness, stiff_frame = np.array(sb.vector)[k], sb.frame_id[k]
    force_axis = stiffness <= 0.0  # 0 on force axes (the recording's contract)
    desired = np.where(force_axis.any(axis=1), desired, np.nan)
    stiffness = np.where(force_axis, np.nan, stiffness)

    state_t = secs(data["state"])
    state_doc = _json_events(path, data["state"])
    state_index = np.array([int(d["index"]) for d in state_doc], dtype=int)[_hold(state_t, t)]
    end = float(max(t[-1], state_t[-1]))
    spans = []
    for j, d in enumerate(state_doc):
        start, stop = float(state_t[j]), float(state_t[j + 1]) if j + 1 < len(state_doc) else end
        inside = (t >= start) & (t < stop)
        frame = str(stiff_frame[inside][0]) if inside.any() else ""
        spans.append(StateSpan(int(d["index"]), str(d["name"]), frame, start, stop))

    names = _leg_names(_spec_for(path, spec_path, truth.scenario, spans))
    legs = []
    if data["leg"] is not None:
        for s, d in zip(secs(data["leg"]), _json_events(path, data["leg"])):
            state, leg = int(d["state"]), int(d["leg"])
            legs.append(LegChange(float(s), state, leg, int(d["cycle"]), names.get((state, leg), f"leg {leg}")))
    holds = tuple(_json_events(path, data["tracking"])) if data["tracking"] is not None else ()
    t0 = float((truth.recording or {}).get("t0_s", 0.0))  # pass times are on the simulation clock
    passes = tuple(replace(p, t_start=p.t_start - t0, t_end=p.t_end - t0) for p in truth.passes)
    worn = None
    radius = (truth.vegetable or {}).get("radius_m")
    if radius:
        lost = loss_over_time(passes, float(radius))
        worn = tip_g[:, 2] + np.array([lost(x) for x in t])
    return ReplaySeries(
        name=path.stem, t=t, force_n=force_g[:, 2], desired_force_n=desired, tip_height_m=tip_g[:, 2],
        stroke_m=tip_g[:, 0], tcp_offset_m=tcp, stiffness=stiffness, state_index=state_index,
        states=tuple(spans), legs=tuple(legs), passes=passes, holds=holds, vegetable=truth.vegetable,
        metrics=truth.metrics, scenario=truth.scenario, tip_height_worn_m=worn,
        spec=((truth.scenario or {}).get("replay") or {}).get("spec") or (None if spec_path is None else str(spec_path)))


def _spec_for(path: Path, spec_path, scenario: dict | None, spans: list[StateSpan]):
    """The spec that ran: ``spec_path``, else the recorded one if it exists; its states must be the run's."""
    from lfdpipe.replay.run import load_spec

    explicit = spec_path is not None
    if not explicit:
        spec_path = ((scenario or {}).get("replay") or {}).get("spec")
        if not spec_path or not Path(spec_path).is_file():
            return None
    spec = load_spec(spec_path)
    names = {st.index: st.name for st in spec.states}
    wrong = [s for s in spans if s.index >= 0 and names.get(s.index) != s.name]
    if wrong:
        if not explicit:
            log.warning("%s: the spec it names (%s) has other states than the run; legs are numbered", path,
                        spec_path)
            return None
        raise InputError(spec_path, f"state {wrong[0].index} is {names.get(wrong[0].index)!r}, but {path} ran"
                                    f" {wrong[0].name!r} there: not the spec of this run")
    return spec


# ---------------------------------------------------------------------------
# drawing

AXIS_COLOURS = {"x": "tab:red", "y": "tab:green", "z": "tab:blue"}
STATE_COLOURS = ("#dbe9f6", "#fde7cf", "#e3f1dc", "#eadcf0", "#f6dcdc", "#e8e8e8")


def _title(s: ReplaySeries) -> str:
    veg, met = s.vegetable or {}, s.metrics or {}
    kind = veg.get("type", "vegetable")
    before = met.get("h_init_m", veg.get("length_m"))
    after = met.get("h_fin_m")
    n = met.get("n_passes", len(s.passes))
    ok = met.get("successful_passes", sum(p.outcome == "success" for p in s.passes))
    grams = met.get("grated_g", sum(p.grated_g for p in s.passes))
    length = "" if before is None else f", length {100 * before:.1f} → " + ("?" if after is None else
                                                                          f"{100 * after:.1f} cm")
    replay = (s.scenario or {}).get("replay") or {}
    where, scenario_file = replay.get("setup"), replay.get("scenario_file")
    run = (f"setup {where['index']} of seed {where['seed']}" if isinstance(where, dict) else
           f"scenario {Path(scenario_file).name}" if scenario_file else s.name)
    return (f"Replay (amp) of {run}: {kind}{length}; {ok} of {n} passes successful, {grams:.2f} g grated")


def plot_replay(s: ReplaySeries):
    """The replay figure of ``s`` (see the module docstring); a matplotlib ``Figure``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    fig, axes = plt.subplots(3, 1, figsize=(12, 8.2), sharex=True, gridspec_kw={"height_ratios": [1.2, 1.2, 0.8]})
    ax_f, ax_p, ax_k = axes

    colour = {}
    for span in s.states:
        key = (span.index, span.name)
        colour.setdefault(key, STATE_COLOURS[len(colour) % len(STATE_COLOURS)])
        for ax in axes:
            ax.axvspan(span.start_s, span.end_s, color=colour[key], lw=0, zorder=0)
    for span in s.states[1:]:
        for ax in axes:
            ax.axvline(span.start_s, color="0.45", lw=0.8, zorder=1)
    changes = [g for j, g in enumerate(s.legs) if j and g.state == s.legs[j - 1].state]  # within a state
    for g in changes:
        for ax in axes:
            ax.axvline(g.t_s, color="0.55", lw=0.6, ls=":", zorder=1)
    for h in s.holds:
        for ax in axes:
            ax.axvspan(h["start_s"], h["start_s"] + h["duration_s"], facecolor="none", edgecolor="0.5",
                       hatch="///", lw=0, zorder=1)

    # 1: normal force, drawn as the pressing force (−F_z: > 0 presses into the grater)
    ax_f.axhline(0.0, color="0.6", lw=0.6, zorder=1)
    ax_f.plot(s.t, -s.force_n, color="tab:blue", lw=0.8, label="measured (−/lwr/ee_wrench)", zorder=3)
    ax_f.plot(s.t, -s.desired_force_n, color="k", lw=1.3, ls="--", label="desired (/replay/desired_force)",
              zorder=4)
    ax_f.set_ylabel("pressing force −F_z\n(grater frame) [N]")
    hi = float(np.nanmax(-s.force_n)) if s.force_n.size else 1.0
    ax_f.set_ylim(min(-0.05 * hi, -0.5), max(hi * 1.45, 1.0))
    for p in s.passes:
        good = p.outcome == "success"
        c = "tab:green" if good else "tab:red"
        for ax in axes:
            ax.axvspan(p.t_start, p.t_end, ymin=0.0, ymax=0.03, color=c, alpha=0.9, lw=0, zorder=2)
        label = f"pass {p.index + 1}: {p.grated_g:.2f} g" + ("" if good else f"\n{p.outcome.replace('_', ' ')}")
        ax_f.annotate(label, ((p.t_start + p.t_end) / 2, 0.97), xycoords=("data", "axes fraction"), ha="center",
                      va="top", fontsize=8, color=c, weight="bold")

    # 2: tip height and stroke
    what = "tool tip" if s.tcp_offset_m is not None else "flange"
    ax_p.axhline(0.0, color="0.6", lw=0.6, zorder=1)
    ax_p.plot(s.t, s.tip_height_m, color="tab:purple", lw=1.1, label="height above the blade surface (z)",
              zorder=3)
    if s.tip_height_worn_m is not None and s.passes:
        ax_p.plot(s.t, s.tip_height_worn_m, color="#c9a3e0", lw=1.0, ls="--", zorder=3,
                  label="… of the worn tip (+ length grated off)")
    ax_p.plot(s.t, s.stroke_m, color="tab:orange", lw=1.1, label="along the grater (x, the stroke)", zorder=3)
    ax_p.set_ylabel(f"{what}\nin the grater frame [m]")
    ax_p.legend(loc="upper center", fontsize=8, ncol=3, framealpha=0.9,
                title="tool tip: EE ⊕ the /tf_static tcp (mounted length)" if s.tcp_offset_m is not None
                else "flange (the recording has no /tf_static tcp)", title_fontsize=8)

    # 3: stiffness factor
    for a, axis in enumerate("xyz"):
        ax_k.plot(s.t, s.stiffness[:, a], color=AXIS_COLOURS[axis], lw=1.1, label=axis, zorder=3)
    ax_k.set_ylim(-0.05, 1.1)
    ax_k.set_ylabel("stiffness factor\n(axes of the state's frame)")
    ax_k.set_xlabel("time [s]")
    ax_k.set_xlim(float(s.t[0]), float(max(s.t[-1], s.states[-1].end_s if s.states else s.t[-1])))

    ax_f.legend(loc="upper left", bbox_to_anchor=(0.0, 0.9), fontsize=8, framealpha=0.9)
    ax_k.legend(loc="upper center", fontsize=8, ncol=3, framealpha=0.9,
                title="axis (no line: force-controlled)", title_fontsize=8)
    handles = [Patch(color=c, label=f"ψ{i + 1} {name}" + (f" ({frame})" if frame else ""))
               for (i, name), c, frame in ((k, c, next((sp.frame for sp in s.states if (sp.index, sp.name) == k), ""))
                                           for k, c in colour.items())]
    handles += [Line2D([], [], color="tab:green", lw=5, label="pass (successful)"),
                Line2D([], [], color="tab:red", lw=5, label="pass (failed)")]
    if changes:
        legs: dict[int, list[str]] = {}
        for g in s.legs:
            if g.name not in legs.setdefault(g.state, []):
                legs[g.state].append(g.name)
        text = "; ".join(f"ψ{k + 1}: {', '.join(v)}" for k, v in legs.items() if len(v) > 1)
        handles.append(Line2D([], [], color="0.55", lw=0.8, ls=":", label=f"leg change ({text})"))
    if s.holds:
        handles.append(Patch(facecolor="none", edgecolor="0.5", hatch="///", label="tracking hold"))
    fig.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, 0.945), ncol=len(handles), fontsize=8,
               frameon=False)
    fig.suptitle(_title(s), fontsize=11, y=0.995)
    source = f"{s.name}.mcap" + (f", spec {s.spec}" if s.spec else "")
    fig.text(0.5, 0.962, source, ha="center", va="top", fontsize=8, color="0.35")
    fig.tight_layout(rect=(0, 0, 1, 0.915))
    return fig


def replay_figure(recording: Path, out: Path, spec_path: Path | None = None, dpi: int = 110) -> Path:
    """Draw the replay figure of ``recording`` (``lfdpipe replay --record``) to the PNG ``out``, atomically.

    Raises :class:`~lfdpipe.errors.InputError` naming the file when it is not a replay recording
    (see :func:`replay_series`).
    """
    from lfdpipe.report.figures import save_figure

    return save_figure(plot_replay(replay_series(recording, spec_path)), out, dpi=dpi)
