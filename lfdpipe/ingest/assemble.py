"""Put a :class:`RawRecording` on one uniform clock and build the contract :class:`Demo` (or, for a
pipeline with several arms, the :class:`MultiArmDemo`; every arm goes through the same code, and the
clock spans what all arms' pose streams share).

The clock is the EE pose stream's span: from its first to its last (cleaned)
sample, every ``1 / rate_hz`` seconds; ``t = 0`` is the first pose sample.
A wrench recorded in the sensor frame (``wrench_frame = "ee"``) is rotated
into the base frame with the resampled EE orientation at each grid sample;
the torque keeps the sensor origin as its reference point.

The force and torque groups are optional (``[ingest.ee] force`` / ``torque``): without
force there is no wrench stream and the demo's ``ee_force``/``ee_torque`` are None; without
torque the wrench's torque is dropped. A force (or torque) that is constant over the whole
recording, all zero included, carries no information, and is most likely a rig without that
sensor exported with zero-filled columns: it is ingested, with a warning that names the file
and says how to declare the recording without that group. *Constant* means that on every axis
the peak-to-peak of the recorded (finite) samples is at most :data:`CONSTANT_FLOOR` (1e-6 N,
or N·m): far below the noise of any real sensor (10⁻³–10⁻¹ N), far above float rounding.
"""

from __future__ import annotations

import logging
from typing import Any

import numpy as np

from lfdpipe import __version__
from lfdpipe.config import IngestConfig, ObjectConfig
from lfdpipe.errors import InputError
from lfdpipe.records import ArmTrack, Demo, MultiArmDemo, ObjectTrack
from lfdpipe.rotations import rotate_into_base, without_initial_twist
from lfdpipe.ingest.streams import (EndEffector, RawRecording, RawStream, StreamRejected, clean, end_effectors,
                                    resample_stream)

log = logging.getLogger(__name__)

CONSTANT_FLOOR = 1e-6  # N or N·m: largest per-axis peak-to-peak of a wrench group that counts as constant


def make_grid(pose_t: np.ndarray, rate_hz: float) -> np.ndarray:
    """Uniform times over the span of the (cleaned) EE pose samples, s."""
    t0, t1 = float(pose_t[0]), float(pose_t[-1])
    n = int(np.floor((t1 - t0) * rate_hz + 1e-6)) + 1
    return t0 + np.arange(n) / rate_hz


def constant_group_warnings(recording: RawRecording, cfg: IngestConfig, arm: EndEffector | None = None) -> list[str]:
    """Warnings for a force or torque of one end effector (``arm``; the ``[ingest.ee]`` one by default) that
    is constant (or all zero) over the whole recording.

    See the module docstring for the rule. One message, naming the file and what to set: about
    the force if it is constant (whatever the torque), else about the torque if that is.
    """
    arm = arm or EndEffector(None, cfg.ee)
    stream: RawStream | None = recording.streams.get(arm.wrench_role)
    if stream is None or stream.values.size == 0:
        return []
    values = stream.values[np.isfinite(stream.values).all(axis=1)]
    if values.shape[0] == 0:
        return []
    out = []
    groups = [("force", "N", values[:, :3])]
    if arm.cfg.torque and values.shape[1] >= 6:
        groups.append(("torque", "N·m", values[:, 3:6]))
    for group, unit, x in groups:
        ptp = x.max(axis=0) - x.min(axis=0)
        if not np.all(ptp <= CONSTANT_FLOOR):
            continue
        if np.all(np.abs(x) <= CONSTANT_FLOOR):
            what = f"is zero in all {x.shape[0]} samples"
        else:
            what = (f"is constant over all {x.shape[0]} samples ({', '.join(f'{v:.6g}' for v in x[0])} {unit};"
                    f" per-axis peak-to-peak <= {CONSTANT_FLOOR:g} {unit})")
        if group == "force":
            todo = (f"if the rig has no force sensor, set [{arm.table}] force = false to ingest the recording"
                    " position-only; else check the sensor and its export")
        else:
            todo = (f"if the sensor measures no torque (a 3-axis load cell), set [{arm.table}] torque = false"
                    " to ingest the recording force-only; else check the sensor and its export")
        out.append(f"{recording.path}: {group} ({stream.origin}) {what}: the recording holds no {group}"
                   f" information; {todo}")
        break  # a constant force says it all: the torque of the same sensor is not reported separately
    return out


def clock(recording: RawRecording, cfg: IngestConfig) -> np.ndarray:
    """The demo's uniform clock on the recording's times, s: the span of the (cleaned) EE pose stream, or for
    several arms the span all arms' pose streams share (the latest first sample to the earliest last one)."""
    path = recording.path
    spans = []
    for arm in end_effectors(cfg):
        pose = recording.streams[arm.pose_role]
        pose_t = clean(pose.t, pose.values).t
        if pose_t.size < 2 or pose_t[-1] - pose_t[0] < 1.0 / cfg.rate_hz:
            raise InputError(path, f"{pose.origin}: EE pose stream spans {pose_t.size} finite sample(s),"
                                   f" expected at least 2 samples {1.0 / cfg.rate_hz:g} s apart")
        spans.append((arm, pose.origin, float(pose_t[0]), float(pose_t[-1])))
    t0, t1 = max(s[2] for s in spans), min(s[3] for s in spans)
    if t1 - t0 < 1.0 / cfg.rate_hz:
        shown = ", ".join(f"{origin} {a:.3f}–{b:.3f} s" for _arm, origin, a, b in spans)
        raise InputError(path, f"the arms' EE pose streams share {max(t1 - t0, 0.0):.3f} s ({shown}), expected at"
                               f" least 2 common samples {1.0 / cfg.rate_hz:g} s apart")
    return make_grid(np.array([t0, t1]), cfg.rate_hz)


def _wrench(arm: EndEffector, resampled: dict[str, np.ndarray]) -> tuple[np.ndarray | None, np.ndarray | None]:
    """One end effector's (force (n, 3) N, torque (n, 3) N·m) in the base frame on the clock; None for an absent
    group (never zero-filled). A wrench recorded in the EE frame is rotated with the resampled EE orientation."""
    if not arm.cfg.force:
        return None, None
    wrench, quat = resampled[arm.wrench_role], resampled[arm.pose_role][:, 3:]
    force = wrench[:, :3]
    torque = wrench[:, 3:6] if arm.cfg.torque else None
    if arm.cfg.wrench_frame == "ee":
        force = rotate_into_base(quat, force)
        torque = None if torque is None else rotate_into_base(quat, torque)
    return force, torque


def object_orientation(quat_wxyz: np.ndarray, obj: ObjectConfig) -> np.ndarray:
    """The orientation of object ``obj``'s frame from its tracked one, shape (n, 4), ``(w, x, y, z)``, base frame:
    as tracked, or with ``symmetry = "axial"`` without the twist about its own z it had at the demonstration's
    first sample (:func:`lfdpipe.rotations.without_initial_twist`: the placed yaw of a symmetric object dropped,
    its turning during the demonstration kept)."""
    return without_initial_twist(quat_wxyz) if obj.symmetry == "axial" else quat_wxyz


def build_demo(recording: RawRecording, cfg: IngestConfig, demo_id: str,
               source_meta: dict[str, Any]) -> Demo | MultiArmDemo:
    """Resample every stream of ``recording`` and assemble the demo.

    Parameters
    ----------
    recording : RawRecording
        Must hold streams ``ee_pose``, ``ee_wrench`` (only with ``cfg.ee.force``) and one per
        configured object; for a multi-arm pipeline (``cfg.arms``) ``<arm>_ee_pose`` and, with the
        arm's force, ``<arm>_ee_wrench`` per arm instead of the first two.
    cfg : IngestConfig
    demo_id : str
    source_meta : dict
        Source description (path, sha256, size) for the demo's metadata.

    Returns
    -------
    Demo, or MultiArmDemo for a multi-arm pipeline
        In a multi-arm demo's meta, ``wrench_frame_recorded`` (and ``tcp``, when read) are ``{arm: value}``.

    Raises
    ------
    InputError
        Naming the recording's file: a stream with no usable samples, a dropout
        longer than ``max_gap_s``, or a recording shorter than two samples.
    """
    path = recording.path
    arms = end_effectors(cfg)
    grid = clock(recording, cfg)

    for arm in arms:
        for message in constant_group_warnings(recording, cfg, arm) if arm.cfg.force else ():
            log.warning("%s", message)
    resampled: dict[str, np.ndarray] = {}
    stats: dict[str, Any] = {}
    roles = [r for arm in arms for r in [arm.pose_role, *([arm.wrench_role] if arm.cfg.force else [])]]
    for role in [*roles, *cfg.object_names]:
        stream = recording.streams[role]
        try:
            values, st = resample_stream(stream, grid, cfg.max_gap_s, cfg.rate_hz,
                                         cfg.lowpass_cutoff_ratio, cfg.lowpass_order)
        except StreamRejected as exc:
            raise InputError(path, str(exc)) from None
        resampled[role] = values
        stats[role] = st.to_dict()

    frames = {arm.name: arm.cfg.wrench_frame if arm.cfg.force else None for arm in arms}
    meta = {
        "lfdpipe_version": __version__,
        "source": {**source_meta, "format": recording.format},
        "t0_s": recording.epoch_s + float(grid[0]),
        "rate_hz": cfg.rate_hz,
        "n_steps": int(grid.size),
        "streams": stats,
        "gaps_filled": int(sum(s["gaps_filled"] for s in stats.values())),
        "wrench_frame_recorded": frames if cfg.arms else frames[None],
        "partial": recording.partial,
        "notes": list(recording.notes),
        "ingest_config": cfg.to_dict(),
        **recording.extra_meta,
    }
    t = np.arange(grid.size) / cfg.rate_hz
    objects = {o.name: ObjectTrack(pos=resampled[o.name][:, :3], quat=object_orientation(resampled[o.name][:, 3:], o))
               for o in cfg.objects}
    tracks = {arm.name: ArmTrack(resampled[arm.pose_role][:, :3], resampled[arm.pose_role][:, 3:], *_wrench(arm, resampled))
              for arm in arms}
    if cfg.arms:
        return MultiArmDemo(demo_id=demo_id, t=t, arms=tracks, objects=objects, meta=meta)
    ee = tracks[None]
    return Demo(demo_id=demo_id, t=t, ee_pos=ee.pos, ee_quat=ee.quat, ee_force=ee.force, ee_torque=ee.torque,
                objects=objects, meta=meta)
