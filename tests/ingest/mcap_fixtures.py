"""Small MCAP recordings with known signals, written with lfdpipe's own writers."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from lfdpipe.ros2.writer import JsonMcapWriter, Ros2McapWriter
from lfdpipe.rotations import wxyz_to_xyzw

from conftest import rotation_about_z

EPOCH_NS = 1_700_000_000_123_456_789


def ee_signals(t):
    """Known EE signals: pos (n,3), quat wxyz (n,4) rotating about z at 0.5 rad/s."""
    pos = np.column_stack([0.5 + 0.1 * np.sin(2 * np.pi * 0.5 * t), 0.05 * t, 0.3 + 0 * t])
    return pos, rotation_about_z(0.5 * t)


def force_signal(t):
    """2 Hz sinusoid on x, constant 3 N on z (N)."""
    return np.column_stack([np.sin(2 * np.pi * 2 * t), 0 * t, 3.0 + 0 * t])


def write_recording(path: Path, duration=3.0, encoding="cdr", wrench_hz=1000.0, wrench_frame="base",
                    log_offset_s=0.0, bowl_via="tf", chunk_size=1 << 20, pose_nan=None, skip=(), tcp=()):
    """Write one demonstration: EE pose 100 Hz, wrench at ``wrench_hz``, grater PoseStamped 120 Hz,
    bowl on /tf (TFMessage with a decoy transform) or as TransformStamped.

    The wrench carries a 2 Hz sinusoid plus a 300 Hz component that must not alias. ``tcp``: (t, offset)
    pairs written on ``/tf_static`` as the ``ee`` → ``tcp`` transform (the mounted tool's centre point).
    """
    writer_cls = Ros2McapWriter if encoding == "cdr" else JsonMcapWriter
    msgs = []
    t_pose = np.arange(0, duration + 1e-9, 0.01)
    pos, quat = ee_signals(t_pose)
    for i, ti in enumerate(t_pose):
        p = pos[i].copy()
        if pose_nan is not None and pose_nan[0] <= ti < pose_nan[1]:
            p[:] = np.nan
        msgs.append((ti, "pose", ("/lwr/ee_pose", p, wxyz_to_xyzw(quat[i]))))
    t_w = np.arange(0, duration + 1e-9, 1 / wrench_hz)
    f = force_signal(t_w) + np.column_stack([0.5 * np.cos(2 * np.pi * 300 * t_w), 0 * t_w, 0 * t_w])
    torque = np.column_stack([0 * t_w, 0 * t_w, 0.2 + 0 * t_w])
    if wrench_frame == "ee":  # express the known base-frame wrench in the rotating EE frame
        from lfdpipe.rotations import rotation_from_wxyz
        rot = rotation_from_wxyz(ee_signals(t_w)[1])
        f, torque = rot.inv().apply(f), rot.inv().apply(torque)
    for i, ti in enumerate(t_w):
        msgs.append((ti, "wrench", ("/lwr/ee_wrench", f[i], torque[i])))
    for ti in np.arange(0, duration + 1e-9, 1 / 120):
        msgs.append((ti, "grater", ("/optitrack/grater", [1.0, 2.0, 0.1], [0.0, 0.0, 0.0, 1.0])))
    for ti in np.arange(0, duration + 1e-9, 1 / 50):
        msgs.append((ti, "bowl", None))
    for ti, offset in tcp:
        msgs.append((ti, "tcp", offset))
    msgs.sort(key=lambda m: m[0])
    with writer_cls(path, chunk_size=chunk_size) as w:
        for ti, kind, payload in msgs:
            if kind in skip:
                continue
            stamp = EPOCH_NS + int(round(ti * 1e9))
            log = stamp + int(round(log_offset_s * 1e9))
            if kind == "pose":
                w.write_pose(payload[0], stamp, payload[1], payload[2], log_time_ns=log)
            elif kind == "wrench":
                w.write_wrench(payload[0], stamp, payload[1], payload[2],
                               frame_id="ee" if wrench_frame == "ee" else "base", log_time_ns=log)
            elif kind == "tcp":
                w.write_tf("/tf_static", stamp, [(payload, [0, 0, 0, 1], "ee", "tcp")], log_time_ns=log)
            elif kind == "grater":
                w.write_pose(payload[0], stamp, payload[1], payload[2], frame_id="world", log_time_ns=log)
            elif bowl_via == "tf":
                w.write_tf("/tf", stamp, [([9.0, 9.0, 9.0], [0, 0, 0, 1], "world", "decoy"),
                                          ([0.2, -0.3, 0.0], [0, 0, np.sin(0.25), np.cos(0.25)], "world", "bowl")],
                           log_time_ns=log)
            else:
                w.write_transform("/tf", stamp, [0.2, -0.3, 0.0], [0, 0, np.sin(0.25), np.cos(0.25)],
                                  "world", "bowl", log_time_ns=log)
    return path


# The two-arm world's topic contract (the simulated bimanual world writes exactly these): per arm A in
# (right, left) /lwr_A/ee_pose (PoseStamped, base frame) and /lwr_A/ee_wrench (WrenchStamped, base
# frame); /tf_static (TFMessage) with child frames right_tcp and left_tcp (parents right_ee, left_ee);
# /optitrack/bowl (PoseStamped).
BIMANUAL_INGEST = """
    [ingest]
    rate_hz = 100
    max_gap_s = 0.5

    [ingest.arms.right]
    pose_topic = "/lwr_right/ee_pose"
    wrench_topic = "/lwr_right/ee_wrench"
    tcp_topic = "/tf_static"
    tcp_frame = "right_tcp"
    wrench_frame = "base"

    [ingest.arms.left]
    pose_topic = "/lwr_left/ee_pose"
    wrench_topic = "/lwr_left/ee_wrench"
    tcp_topic = "/tf_static"
    tcp_frame = "left_tcp"
    wrench_frame = "base"

    [ingest.objects.bowl]
    topic = "/optitrack/bowl"
"""
BOWL_POS = np.array([0.5, 0.0, 0.1])
TCP_OFFSETS = {"right": [0.0, 0.0, 0.15], "left": [0.0, 0.0, 0.10]}
LEFT_START_S = 0.105  # the left arm's first pose sample (s after the right arm's): the shared span starts here


def right_arm(t):
    """The stirring hand: pos (n,3) m on a 5 cm circle above the bowl, quat (n,4) about z at 0.5 rad/s,
    force (n,3) N (1 Hz on z), torque (n,3) N·m (1 Hz on x), base frame."""
    w = 2 * np.pi * 0.5 * t
    pos = np.column_stack([BOWL_POS[0] + 0.05 * np.cos(w), BOWL_POS[1] + 0.05 * np.sin(w), 0.15 + 0.01 * t])
    force = np.column_stack([0 * t, 0 * t, -2.0 + 0.5 * np.sin(2 * np.pi * t)])
    torque = np.column_stack([0.1 * np.sin(2 * np.pi * t), 0 * t, 0 * t])
    return pos, rotation_about_z(0.5 * t), force, torque


def left_arm(t):
    """The holding hand: pos (n,3) m drifting linearly along y, a constant quat (n,4), a force (n,3) N rising
    linearly on x and a torque (n,3) N·m rising on z, base frame (linear: interpolation is exact)."""
    pos = np.column_stack([0.4 + 0 * t, 0.3 + 0.01 * t, 0.2 + 0 * t])
    force = np.column_stack([1.0 + 0.2 * t, 0 * t, 0 * t])
    torque = np.column_stack([0 * t, 0 * t, 0.05 * t])
    return pos, rotation_about_z(0.3 + 0 * t), force, torque


def write_bimanual_recording(path: Path, duration=3.0, skip=(), right_wrench_hz=500.0, tcp_frames=None):
    """Write one two-arm demonstration on the topic contract above (CDR): the right arm's pose at 100 Hz from
    0 s and its wrench at ``right_wrench_hz``; the left arm's pose and wrench at 100 Hz from
    :data:`LEFT_START_S`; one ``/tf_static`` message with both tool transforms (:data:`TCP_OFFSETS`, or the
    child frames ``tcp_frames`` {arm: frame}); the bowl at 120 Hz. ``skip``: topics not written."""
    frames = {"right": "right_tcp", "left": "left_tcp", **(tcp_frames or {})}
    msgs = []
    t_r = np.arange(0, duration + 1e-9, 0.01)
    t_l = LEFT_START_S + np.arange(0, duration - LEFT_START_S + 0.005 + 1e-9, 0.01)
    for arm, times, signals in (("right", t_r, right_arm), ("left", t_l, left_arm)):
        pos, quat, _f, _tau = signals(times)
        msgs += [(ti, f"/lwr_{arm}/ee_pose", "pose", (pos[i], wxyz_to_xyzw(quat[i]))) for i, ti in enumerate(times)]
    t_rw = np.arange(0, duration + 1e-9, 1 / right_wrench_hz)
    for arm, times, signals in (("right", t_rw, right_arm), ("left", t_l, left_arm)):
        _p, _q, force, torque = signals(times)
        msgs += [(ti, f"/lwr_{arm}/ee_wrench", "wrench", (force[i], torque[i])) for i, ti in enumerate(times)]
    msgs += [(ti, "/optitrack/bowl", "pose", (BOWL_POS, [0.0, 0.0, 0.0, 1.0]))
             for ti in np.arange(0, duration + 1e-9, 1 / 120)]
    msgs.append((0.0, "/tf_static", "tf", [(TCP_OFFSETS[a], [0, 0, 0, 1], f"{a}_ee", frames[a]) for a in ("right", "left")]))
    msgs.sort(key=lambda m: m[0])
    with Ros2McapWriter(path) as w:
        for ti, topic, kind, payload in msgs:
            if topic in skip:
                continue
            stamp = EPOCH_NS + int(round(ti * 1e9))
            if kind == "pose":
                w.write_pose(topic, stamp, payload[0], payload[1], frame_id="base")
            elif kind == "wrench":
                w.write_wrench(topic, stamp, payload[0], payload[1], frame_id="base")
            else:
                w.write_tf(topic, stamp, payload)
    return path
