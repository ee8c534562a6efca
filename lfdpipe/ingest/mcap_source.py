"""Read an MCAP recording (ROS 2 CDR or JSON messages) into a :class:`RawRecording`.

The configured topics are collected in one sequential pass (:func:`lfdpipe.ros2.scan.scan_mcap`,
which tolerates a truncated file) and decoded in bulk (:mod:`lfdpipe.ros2.cdr`); here they
are checked against their roles and put on one epoch.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from lfdpipe.config import EeConfig, IngestConfig
from lfdpipe.errors import InputError
from lfdpipe.ingest.streams import EndEffector, RawRecording, RawStream, end_effectors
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
    table, _, topic_key = role_key.rpartition(".")
    frame_key = f"{table}.tcp_frame" if topic_key == "tcp_topic" else f"{table}.child_frame"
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


def _static_tcp(path: Path, ee: EeConfig, decoded) -> dict[str, Any]:
    """The tool centre point of ``<table>.tcp_topic`` (``ingest.ee`` or ``ingest.arms.<name>``): one static
    transform from that end effector.

    Returns ``{"offset_m": [x, y, z], "quat_wxyz": [...], "origin": "<topic>[<child>]"}``, the
    translation in m in the end-effector frame. Refused when it changes during the recording (a
    tool that moves on the flange is not a tool centre point).
    """
    _stamps, values, _data = decoded
    spread = float(np.max(np.ptp(values, axis=0)))
    if spread > 1e-6:
        raise InputError(path, f"topic {ee.tcp_topic!r} ({ee.table}.tcp_topic): the tool transform changes"
                               f" during the recording (by {spread:.3g}), expected a static transform")
    origin = ee.tcp_topic if ee.tcp_frame is None else f"{ee.tcp_topic}[{ee.tcp_frame}]"
    return {"offset_m": [float(v) for v in values[0, :3]], "quat_wxyz": [float(v) for v in values[0, 3:]],
            "origin": origin}


Role = tuple[str, str, "str | None", str, tuple[str, ...]]  # (role, topic, child frame, config key, allowed types)


def _arm_roles(path: Path, arm: EndEffector) -> list[Role]:
    """The pose and (with force) wrench roles of one end effector; InputError for a topic key not set."""
    from lfdpipe.ingest import WRENCH_HINT

    ee, key = arm.cfg, arm.table
    if ee.pose_topic is None:
        raise InputError(path, f"{key}.pose_topic is not set (needed for MCAP recordings)")
    if ee.force and ee.wrench_topic is None:
        raise InputError(path, f"{key}.wrench_topic is not set (needed for MCAP recordings with force)"
                               + WRENCH_HINT.replace("[ingest.ee]", f"[{key}]"))
    roles: list[Role] = [(arm.pose_role, ee.pose_topic, None, f"{key}.pose_topic", EE_POSE_TYPES)]
    if ee.force:  # position-only recordings (force = false): the wrench topic is not read
        roles.append((arm.wrench_role, ee.wrench_topic, None, f"{key}.wrench_topic", WRENCH_TYPES))
    return roles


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

    arms = end_effectors(cfg)
    roles: list[Role] = [r for arm in arms for r in _arm_roles(path, arm)]
    for obj in cfg.objects:
        if obj.topic is None:
            raise InputError(path,
                             f"ingest.objects.{obj.name}.topic is not set (needed for MCAP recordings)")
        roles.append((obj.name, obj.topic, obj.child_frame, f"ingest.objects.{obj.name}.topic", OBJECT_TYPES))
    # the tool centre points: static transforms, kept apart from the streams (their roles are by arm index)
    tcps: list[tuple[EndEffector, Role]] = [(arm, (str(k), arm.cfg.tcp_topic, arm.cfg.tcp_frame,
                                                   f"{arm.table}.tcp_topic", TCP_TYPES))
                                            for k, arm in enumerate(arms) if arm.cfg.tcp_topic is not None]

    scan = scan_mcap(path, {r[1] for r in roles} | {r[1] for _arm, r in tcps})

    def decoded_topic(role: Role, wrench: bool) -> tuple[np.ndarray, np.ndarray, TopicData]:
        _role, topic, child, key, allowed = role
        data = scan.topics.get(topic)
        if data is None or not data.payloads:
            present = ", ".join(f"{t} ({ty or '?'})" for t, ty in sorted(scan.types.items())) or "none"
            state = "has no messages" if topic in scan.types else "not found"
            where = "" if scan.complete else f" before the file breaks off ({scan.stop_reason})"
            hint = WRENCH_HINT.replace("[ingest.ee]", f"[{key.rpartition('.')[0]}]") if wrench else ""
            raise InputError(path, f"topic {topic!r} ({key}) {state}{where}; topics present: {present}{hint}")
        stamps, values = _decode(path, data, child, cfg.time_source, key, allowed)
        return stamps, values, data

    wrench_roles = {arm.wrench_role for arm in arms}
    decoded = {role[0]: decoded_topic(role, role[0] in wrench_roles) for role in roles}
    tcp = {arm.name: _static_tcp(path, arm.cfg, decoded_topic(role, False)) for arm, role in tcps}

    extra: dict[str, Any] = {}
    if tcp:  # one arm: its transform; several: {arm: transform} for the arms that have one
        extra["tcp"] = tcp[None] if None in tcp else tcp

    first_ns = [int(decoded[arm.pose_role][0].min()) for arm in arms]
    epoch_ns = min(first_ns)
    notes: list[str] = []
    if not scan.complete:
        span = (min(int(decoded[arm.pose_role][0].max()) for arm in arms) - max(first_ns)) / 1e9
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

