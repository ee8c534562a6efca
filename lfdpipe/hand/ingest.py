"""The hand family's ingest: a hand recording's sensor topics → a :class:`~lfdpipe.hand.records.HandDemo`.

Reads only the sensor streams of the recording contract (:mod:`lfdpipe.sim.hand.recording`; topics from the
pipeline's ``[hand]`` section): the object pose, the fingertip force, point and normal of each finger of
``[hand] fingers``, and the joint states. Never the ``/lfd/*`` ground truth.

The uniform clock: ``t = 0`` at the first object-pose ``header.stamp``; samples every ``1 / rate_hz`` up to the
earliest last stamp of any stream. The object pose is interpolated (linear position, slerp orientation) at
those times; a tracking dropout longer than ``max_gap_s`` rejects the recording, shorter ones are filled and
counted (``meta["streams"]["object"]["gaps_filled"]``, gaps longer than 2.5 periods). The joint states are
interpolated linearly. The fingertip streams are held (zero-order hold: the latest message stamped at or before
the sample time, the first one before it): a contact point is never interpolated into a place the pad never
touched, nor a contact flag into a half contact.

:func:`ingest_hand_file` is the functional core; :func:`run_hand_ingest` is the ``hand ingest`` stage
(``<raw>/*.mcap`` → ``<work>/demos/<stem>.parquet`` and ``<work>/demos/hand_ingest.json``, the folder holding
exactly this run's demos).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from lfdpipe.errors import InputError
from lfdpipe.hand.records import HandDemo, save_hand_demo
from lfdpipe.ros2.names import NS_PER_S

__all__ = ["INGEST_REPORT", "HAND_INGEST_VERSION", "ingest_hand_file", "run_hand_ingest"]

HAND_INGEST_VERSION = 1
INGEST_REPORT = "hand_ingest.json"


def _sorted(path: Path, topic: str, stamps: np.ndarray, *arrays: np.ndarray) -> tuple[np.ndarray, ...]:
    if stamps.size < 2:
        raise InputError(path, f"topic {topic!r}: {stamps.size} message(s), expected at least 2")
    order = np.argsort(stamps, kind="stable")
    return (stamps[order], *(a[order] for a in arrays))


def _hold(stamps_s: np.ndarray, values: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Zero-order hold: the latest row stamped at or before each ``t`` (the first row before the first stamp)."""
    k = np.searchsorted(stamps_s, t + 1e-7, side="right") - 1
    return values[np.clip(k, 0, len(stamps_s) - 1)]


def ingest_hand_file(path: str | Path, hand, demo_id: str | None = None) -> HandDemo:
    """Read one hand recording onto the uniform clock (module docstring).

    Parameters
    ----------
    path : str or Path
        An ``.mcap`` of :func:`~lfdpipe.sim.hand.recording.record_hand_mcap` (or a rig with its topics).
    hand : HandConfig
        ``[hand]``: topics, fingers, ``rate_hz``, ``max_gap_s``, ``objects``. The object's name comes from
        the rig's file naming, ``<object>-<kind>-<k>.mcap`` (the stem up to the first ``-``; it must be one of
        ``[hand] objects``).
    demo_id : str, optional
        Defaults to the file stem.

    Raises
    ------
    InputError
        One line naming the file and the topic or field: a missing topic, a wrong message type, too few
        messages, non-finite poses, a dropout longer than ``max_gap_s``.
    """
    from lfdpipe.io import sha256_file
    from lfdpipe.ros2.decoded import read_decoded
    from lfdpipe.ros2.scan import decode_topic, scan_mcap

    path = Path(path)
    if not path.is_file():
        raise InputError(path, "no such file")
    tips = {f: {w: f"{hand.tip_prefix}/{f}/contact_{w}" for w in ("force", "point", "normal")} for f in hand.fingers}
    bulk = {hand.object_topic, *(t for d in tips.values() for t in d.values())}
    scan = scan_mcap(path, bulk)
    if not scan.complete:
        raise InputError(path, f"truncated or corrupt recording ({scan.stop_reason})")
    for topic in sorted(bulk | {hand.joint_topic}):
        if topic not in scan.types:
            shown = ", ".join(sorted(t for t in scan.types if not t.startswith("/lfd/")))
            raise InputError(path, f"topic {topic!r}: not in the recording (sensor topics: {shown})")

    obj = decode_topic(path, scan.topics[hand.object_topic])
    if not hasattr(obj, "quat_xyzw"):
        raise InputError(path, f"topic {hand.object_topic!r}: expected geometry_msgs/msg/PoseStamped")
    s_obj, pos, qxyzw = _sorted(path, hand.object_topic, np.asarray(obj.stamp_ns), np.asarray(obj.pos),
                                np.asarray(obj.quat_xyzw))
    if not (np.all(np.isfinite(pos)) and np.all(np.isfinite(qxyzw))):
        raise InputError(path, f"topic {hand.object_topic!r}: non-finite pose values")
    norms = np.linalg.norm(qxyzw, axis=1)
    if np.any(norms < 0.5):
        raise InputError(path, f"topic {hand.object_topic!r}: pose.orientation is not a unit quaternion "
                               f"(norm {norms.min():.3g})")
    t0_ns = int(s_obj[0])

    def secs(stamps: np.ndarray) -> np.ndarray:
        return (np.asarray(stamps, dtype=np.int64) - t0_ns) / NS_PER_S

    tip_data: dict[str, dict[str, tuple[np.ndarray, np.ndarray]]] = {}
    for f, topics in tips.items():
        tip_data[f] = {}
        for what, topic in topics.items():
            batch = decode_topic(path, scan.topics[topic])
            values = batch.force if what == "force" else getattr(batch, "vector", None)
            if values is None or (what == "force") != hasattr(batch, "force"):
                kind = "WrenchStamped" if what == "force" else "Vector3Stamped"
                raise InputError(path, f"topic {topic!r}: expected geometry_msgs/msg/{kind}")
            s, v = _sorted(path, topic, np.asarray(batch.stamp_ns), np.asarray(values, dtype=float))
            tip_data[f][what] = (secs(s), v)

    joints = read_decoded(path, [hand.joint_topic]).messages
    if len(joints) < 2:
        raise InputError(path, f"topic {hand.joint_topic!r}: {len(joints)} message(s), expected at least 2")
    names = tuple(joints[0].msg.name)
    j_stamp, j_rows = [], []
    for k, m in enumerate(joints):
        msg = m.msg
        if tuple(msg.name) != names:
            raise InputError(path, f"topic {hand.joint_topic!r}: message {k} names {list(msg.name)[:4]}…, "
                                   f"the first names {list(names)[:4]}…")
        row = [np.asarray(getattr(msg, a), dtype=float) for a in ("position", "velocity", "effort")]
        if any(r.size != len(names) for r in row):
            raise InputError(path, f"topic {hand.joint_topic!r}: message {k}: expected position, velocity and "
                                   f"effort for each of the {len(names)} joints")
        j_stamp.append(msg.header.stamp.sec * NS_PER_S + msg.header.stamp.nanosec)
        j_rows.append(np.stack(row))
    s_j, j_arr = _sorted(path, hand.joint_topic, np.asarray(j_stamp, dtype=np.int64), np.asarray(j_rows))

    t_obj = secs(s_obj)
    ends = [t_obj[-1], secs(s_j)[-1], *(d[w][0][-1] for d in tip_data.values() for w in d)]
    t_end = min(ends)
    n = int(np.floor(t_end * hand.rate_hz + 1e-9)) + 1
    if n < 2:
        raise InputError(path, f"the streams overlap for {t_end:.3f} s only (expected at least one sample period)")
    t = np.arange(n) / hand.rate_hz

    gaps = np.diff(t_obj)
    if gaps.max() > hand.max_gap_s:
        k = int(np.argmax(gaps))
        raise InputError(path, f"topic {hand.object_topic!r}: tracking dropout of {gaps[k]:.3f} s at "
                               f"t = {t_obj[k]:.3f} s, longer than [hand] max_gap_s = {hand.max_gap_s}")
    filled = int(np.sum(gaps > 2.5 / hand.rate_hz))
    keep = np.concatenate([[True], np.diff(t_obj) > 0])  # Slerp needs increasing times
    t_obj, pos, qxyzw = t_obj[keep], pos[keep], qxyzw[keep]
    obj_pos = np.column_stack([np.interp(t, t_obj, pos[:, i]) for i in range(3)])
    rot = Slerp(t_obj, Rotation.from_quat(qxyzw / np.linalg.norm(qxyzw, axis=1, keepdims=True)))(np.clip(t, t_obj[0],
                                                                                                     t_obj[-1]))
    from lfdpipe.rotations import rotation_to_wxyz, sign_continuous

    obj_quat = sign_continuous(rotation_to_wxyz(rot))

    nf = len(hand.fingers)
    tip = {w: np.empty((n, nf, 3)) for w in ("force", "point", "normal")}
    for k, f in enumerate(hand.fingers):
        for what in tip:
            st, v = tip_data[f][what]
            tip[what][:, k] = _hold(st, v, t)
    contact = np.all(np.isfinite(tip["point"]), axis=2)
    tip["point"][~contact] = np.nan
    tip["normal"][~contact] = np.nan
    t_j = secs(s_j)
    jv = np.stack([np.column_stack([np.interp(t, t_j, j_arr[:, a, i]) for i in range(j_arr.shape[2])])
                   for a in range(3)], axis=1)

    stem = path.stem
    object_name = stem.split("-")[0]
    if object_name not in hand.objects:
        raise InputError(path, f"file name: expected <object>-<kind>-<k>.mcap with an object of [hand] objects "
                               f"{list(hand.objects)}, got {path.name!r}")
    streams = {"object": {"topic": hand.object_topic, "messages": int(s_obj.size), "gaps_filled": filled},
               "joints": {"topic": hand.joint_topic, "messages": len(joints)}}
    for f, topics in tips.items():
        streams[f] = {w: {"topic": tp, "messages": int(tip_data[f][w][0].size)} for w, tp in topics.items()}
    frames = sorted(set(obj.frame_ids))
    meta: dict[str, Any] = {
        "source": {"file": path.name, "sha256": sha256_file(path)},
        "frame_id": frames[0] if len(frames) == 1 else frames,
        "streams": streams,
        "ingest": {"version": HAND_INGEST_VERSION, "rate_hz": hand.rate_hz, "max_gap_s": hand.max_gap_s,
                   "t0_stamp_ns": t0_ns},
        "units": {"length": "m", "angle": "rad", "force": "N", "torque": "N·m", "time": "s"},
    }
    from lfdpipe import __version__

    meta["lfdpipe_version"] = __version__
    return HandDemo(demo_id=demo_id or stem, object_name=object_name, t=t, object_pos=obj_pos, object_quat=obj_quat,
                    tip_point=tip["point"], tip_normal=tip["normal"], tip_force=tip["force"], tip_contact=contact,
                    joint_pos=jv[:, 0], joint_vel=jv[:, 1], joint_effort=jv[:, 2], finger_names=tuple(hand.fingers),
                    joint_names=names, rate_hz=float(hand.rate_hz), meta=meta)


def run_hand_ingest(cfg, raw: Path | None = None, out: Path | None = None, progress=None) -> list[Path]:
    """The ``hand ingest`` stage: every ``<raw>/*.mcap`` → ``<out>/<stem>.parquet`` (default ``<work>/demos``).

    The folder then holds exactly this run's demos and ``hand_ingest.json`` (one row per demo: file, object,
    samples). A bad recording fails the stage with its one-line error (the demonstrations are simulated:
    a bad one is a bug, not noise to skip).
    """
    from lfdpipe.io import provenance, write_json
    from lfdpipe.progress import SILENT

    progress = progress or SILENT
    raw = Path(raw or cfg.pipeline.raw)
    out = Path(out or cfg.pipeline.demos)
    files = sorted(raw.glob("*.mcap")) if raw.is_dir() else []
    if not files:
        raise InputError(raw, "no *.mcap recordings here (run `lfdpipe simulate hand` first)")
    progress.start("hand ingest", len(files))
    written, rows = [], []
    for f in files:
        demo = ingest_hand_file(f, cfg.hand)
        written.append(save_hand_demo(out / f"{demo.demo_id}.parquet", demo))
        rows.append({"demo_id": demo.demo_id, "file": f.name, "object": demo.object_name, "samples": demo.n})
        progress.advance()
    keep = {p.name for p in written}
    for old in out.glob("*.parquet"):
        if old.name not in keep:
            old.unlink()
    opts = {k: getattr(cfg.hand, k) for k in ("rate_hz", "max_gap_s", "fingers", "object_topic", "joint_topic",
                                             "tip_prefix")}
    write_json(out / INGEST_REPORT, {"schema": "lfdpipe.hand_ingest/1", "demos": rows,
                                     "provenance": provenance(cfg, opts, raw)})
    return written
