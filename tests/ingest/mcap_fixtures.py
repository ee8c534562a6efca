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
