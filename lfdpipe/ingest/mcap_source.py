"""Read an MCAP recording (ROS 2 CDR or JSON messages) into a :class:`RawRecording`.

The configured topics are collected in one sequential pass (:func:`lfdpipe.ros2.scan.scan_mcap`,
which tolerates a truncated file) and decoded in bulk (:mod:`lfdpipe.ros2.cdr`); here they
are checked against their roles and put on one epoch.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from lfdpipe.config import IngestConfig
from lfdpipe.errors import InputError
from lfdpipe.ingest.streams import RawRecording, RawStream
from lfdpipe.ros2.names import POSE_STAMPED, TF_MESSAGE, TRANSFORM_STAMPED, WRENCH_STAMPED
from lfdpipe.ros2.scan import TopicData, decode_topic, scan_mcap
from lfdpipe.rotations import xyzw_to_wxyz

OBJECT_TYPES = (POSE_STAMPED, TRANSFORM_STAMPED, TF_MESSAGE)
EE_POSE_TYPES = (POSE_STAMPED, TRANSFORM_STAMPED)
WRENCH_TYPES = (WRENCH_STAMPED,)
TCP_TYPES = (TRANSFORM_STAMPED, TF_MESSAGE)


def _decode(path: Path, data: TopicData, child_frame: str | None, time_source: str,
            role_key: str, allowed: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
    """Decode one topic to (stamps_ns int64 (n,), values (n, 7 or 6))."""
    if data.schema_name not in allowed:
        raise InputError(path, f"topic {data.topic!r} ({role_key}) has type {data.schema_name or 'unknown'!r},"
                               f" expected {' or '.join(allowed)}")
    if data.encoding not in ("cdr", "json"):
        raise InputError(path, f"topic {data.topic!r} has message encoding {data.encoding!r},"
                               f" expected 'cdr' (ROS 2) or 'json'")
    frame_key = "ingest.ee.tcp_frame" if role_key == "ingest.ee.tcp_topic" else f"{role_key.rsplit('.', 1)[0]}.child_frame"
    if data.schema_name == TF_MESSAGE and child_frame is None:
        raise InputError(path, f"topic {data.topic!r} carries tf2_msgs/msg/TFMessage: set"
                               f" {frame_key} to pick the transforms")
    batch = decode_topic(path, data, child_frame)

    keep = None
    if data.schema_name == TRANSFORM_STAMPED:
        if child_frame is not None:
            keep = np.asarray(batch.child_frame_id) == child_frame
        elif len(batch.child_frame_ids) > 1:
            raise InputError(path, f"topic {data.topic!r} ({role_key}) carries transforms of several child"
                                   f" frames {list(batch.child_frame_ids)}: set"
                                   f" {frame_key} to pick one")
    if time_source == "log":
        log_ns = np.asarray(data.log_ns, dtype=np.int64)
        stamps = log_ns[np.asarray(batch.msg_index)] if data.schema_name == TF_MESSAGE else log_ns
    else:
        stamps = np.asarray(batch.stamp_ns, dtype=np.int64)
    if data.schema_name == WRENCH_STAMPED:
        values = np.column_stack([batch.force, batch.torque])
    else:
        values = np.column_stack([batch.pos, xyzw_to_wxyz(batch.quat_xyzw)])
    if keep is not None:
        stamps, values = stamps[keep], values[keep]
    if stamps.size == 0:
        what = f" with child_frame_id {child_frame!r}" if child_frame else ""
        raise InputError(path, f"topic {data.topic!r} ({role_key}) has no messages{what}")
    return stamps, values


def _static_tcp(path: Path, cfg: IngestConfig, decoded) -> dict[str, Any]:
    """The tool centre point of ``ingest.ee.tcp_topic``: one static transform from the end effector.

    Returns ``{"offset_m": [x, y, z], "quat_wxyz": [...], "origin": "<topic>[<child>]"}``, the
    translation in m in the end-effector frame. Refused when it changes during the recording (a
    tool that moves on the flange is not a tool centre point).
    """
    _stamps, values, _data = decoded
    spread = float(np.max(np.ptp(values, axis=0)))
    if spread > 1e-6:
        raise InputError(path, f"topic {cfg.ee.tcp_topic!r} (ingest.ee.tcp_topic): the tool transform changes"
                               f" during the recording (by {spread:.3g}), expected a static transform")
    origin = cfg.ee.tcp_topic if cfg.ee.tcp_frame is None else f"{cfg.ee.tcp_topic}[{cfg.ee.tcp_frame}]"
    return {"offset_m": [float(v) for v in values[0, :3]], "quat_wxyz": [float(v) for v in values[0, 3:]],
            "origin": origin}


def read_mcap(path: Path, cfg: IngestConfig, recover: bool = False) -> RawRecording:
    """Read the configured topics of one MCAP file.

    Parameters
    ----------
    path : Path
    cfg : IngestConfig
    recover : bool
        Ingest the complete chunks of a truncated file (marked partial) instead of rejecting it.

    Raises
    ------
    InputError
        Naming the file: not an MCAP file, a missing topic or config key, a wrong
        message type, undecodable messages, or a truncated file without ``recover``.
    """
    from lfdpipe.ingest import WRENCH_HINT

    roles: list[tuple[str, str, str | None, str, tuple[str, ...]]] = []
    if cfg.ee.pose_topic is None:
        raise InputError(path, "ingest.ee.pose_topic is not set (needed for MCAP recordings)")
    if cfg.ee.force and cfg.ee.wrench_topic is None:
        raise InputError(path, "ingest.ee.wrench_topic is not set (needed for MCAP recordings with force)"
                               + WRENCH_HINT)
    roles.append(("ee_pose", cfg.ee.pose_topic, None, "ingest.ee.pose_topic", EE_POSE_TYPES))
    if cfg.ee.force:  # position-only recordings (force = false): the wrench topic is not read
        roles.append(("ee_wrench", cfg.ee.wrench_topic, None, "ingest.ee.wrench_topic", WRENCH_TYPES))
    for obj in cfg.objects:
        if obj.topic is None:
            raise InputError(path,
                             f"ingest.objects.{obj.name}.topic is not set (needed for MCAP recordings)")
        roles.append((obj.name, obj.topic, obj.child_frame, f"ingest.objects.{obj.name}.topic", OBJECT_TYPES))
    if cfg.ee.tcp_topic is not None:
        roles.append(("tcp", cfg.ee.tcp_topic, cfg.ee.tcp_frame, "ingest.ee.tcp_topic", TCP_TYPES))

    scan = scan_mcap(path, {r[1] for r in roles})
    decoded: dict[str, tuple[np.ndarray, np.ndarray, TopicData]] = {}
    for role, topic, child, key, allowed in roles:
        data = scan.topics.get(topic)
        if data is None or not data.payloads:
            present = ", ".join(f"{t} ({ty or '?'})" for t, ty in sorted(scan.types.items())) or "none"
            state = "has no messages" if topic in scan.types else "not found"
            where = "" if scan.complete else f" before the file breaks off ({scan.stop_reason})"
            hint = WRENCH_HINT if role == "ee_wrench" else ""
            raise InputError(path, f"topic {topic!r} ({key}) {state}{where}; topics present: {present}{hint}")
        stamps, values = _decode(path, data, child, cfg.time_source, key, allowed)
        decoded[role] = (stamps, values, data)

    extra: dict[str, Any] = {}
    if "tcp" in decoded:
        extra["tcp"] = _static_tcp(path, cfg, decoded.pop("tcp"))
        roles = [r for r in roles if r[0] != "tcp"]

    pose_stamps = decoded["ee_pose"][0]
    epoch_ns = int(pose_stamps.min())
    notes: list[str] = []
    if not scan.complete:
        span = (int(pose_stamps.max()) - epoch_ns) / 1e9
        if not recover:
            raise InputError(path, f"{scan.stop_kind} MCAP ({scan.stop_reason}): {span:.1f} s of complete chunks"
                                   f" are recoverable; rerun with --recover to ingest them")
        notes.append(f"partial: recovered {span:.1f} s of complete chunks ({scan.stop_reason})")

    streams = {}
    for role, topic, child, _key, _allowed in roles:
        stamps, values, data = decoded[role]
        origin = topic if child is None else f"{topic}[{child}]"
        streams[role] = RawStream(role, origin, data.schema_name, (stamps - epoch_ns) / 1e9, values)
    extra["mcap"] = {"profile": scan.profile, "library": scan.library, "complete": scan.complete,
                     "stop_reason": scan.stop_reason, "time_source": cfg.time_source}
    encodings = {decoded[r][2].encoding for r in decoded}
    fmt = "mcap/" + ("+".join(sorted(encodings)))
    return RawRecording(path=path, format=fmt, epoch_s=epoch_ns / 1e9, streams=streams,
                        partial=not scan.complete, notes=tuple(notes), extra_meta=extra)

