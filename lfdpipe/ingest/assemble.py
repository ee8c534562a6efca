"""Put a :class:`RawRecording` on one uniform clock and build the contract :class:`Demo`.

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
from lfdpipe.config import IngestConfig
from lfdpipe.errors import InputError
from lfdpipe.records import Demo, ObjectTrack
from lfdpipe.rotations import rotate_into_base
from lfdpipe.ingest.streams import RawRecording, RawStream, StreamRejected, clean, resample_stream

log = logging.getLogger(__name__)

CONSTANT_FLOOR = 1e-6  # N or N·m: largest per-axis peak-to-peak of a wrench group that counts as constant


def make_grid(pose_t: np.ndarray, rate_hz: float) -> np.ndarray:
    """Uniform times over the span of the (cleaned) EE pose samples, s."""
    t0, t1 = float(pose_t[0]), float(pose_t[-1])
    n = int(np.floor((t1 - t0) * rate_hz + 1e-6)) + 1
    return t0 + np.arange(n) / rate_hz


def constant_group_warnings(recording: RawRecording, cfg: IngestConfig) -> list[str]:
    """Warnings for a force or torque that is constant (or all zero) over the whole recording.

    See the module docstring for the rule. One message, naming the file and what to set: about
    the force if it is constant (whatever the torque), else about the torque if that is.
    """
    stream: RawStream | None = recording.streams.get("ee_wrench")
    if stream is None or stream.values.size == 0:
        return []
    values = stream.values[np.isfinite(stream.values).all(axis=1)]
    if values.shape[0] == 0:
        return []
    out = []
    groups = [("force", "N", values[:, :3])]
    if cfg.ee.torque and values.shape[1] >= 6:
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
            todo = ("if the rig has no force sensor, set [ingest.ee] force = false to ingest the recording"
                    " position-only; else check the sensor and its export")
        else:
            todo = ("if the sensor measures no torque (a 3-axis load cell), set [ingest.ee] torque = false"
                    " to ingest the recording force-only; else check the sensor and its export")
        out.append(f"{recording.path}: {group} ({stream.origin}) {what}: the recording holds no {group}"
                   f" information; {todo}")
        break  # a constant force says it all: the torque of the same sensor is not reported separately
    return out


def build_demo(recording: RawRecording, cfg: IngestConfig, demo_id: str,
               source_meta: dict[str, Any]) -> Demo:
    """Resample every stream of ``recording`` and assemble the demo.

    Parameters
    ----------
    recording : RawRecording
        Must hold streams ``ee_pose``, ``ee_wrench`` (only with ``cfg.ee.force``) and one per
        configured object.
    cfg : IngestConfig
    demo_id : str
    source_meta : dict
        Source description (path, sha256, size) for the demo's metadata.

    Raises
    ------
    InputError
        Naming the recording's file: a stream with no usable samples, a dropout
        longer than ``max_gap_s``, or a recording shorter than two samples.
    """
    path = recording.path
    pose = recording.streams["ee_pose"]
    pose_t = clean(pose.t, pose.values).t
    if pose_t.size < 2 or pose_t[-1] - pose_t[0] < 1.0 / cfg.rate_hz:
        raise InputError(path, f"{pose.origin}: EE pose stream spans {pose_t.size} finite sample(s),"
                               f" expected at least 2 samples {1.0 / cfg.rate_hz:g} s apart")
    grid = make_grid(pose_t, cfg.rate_hz)

    for message in constant_group_warnings(recording, cfg) if cfg.ee.force else ():
        log.warning("%s", message)
    resampled: dict[str, np.ndarray] = {}
    stats: dict[str, Any] = {}
    for role in ["ee_pose", *(["ee_wrench"] if cfg.ee.force else []), *cfg.object_names]:
        stream = recording.streams[role]
        try:
            values, st = resample_stream(stream, grid, cfg.max_gap_s, cfg.rate_hz,
                                         cfg.lowpass_cutoff_ratio, cfg.lowpass_order)
        except StreamRejected as exc:
            raise InputError(path, str(exc)) from None
        resampled[role] = values
        stats[role] = st.to_dict()

    ee = resampled["ee_pose"]
    force = torque = None  # absent variable groups stay None (never zero-filled)
    if cfg.ee.force:
        wrench = resampled["ee_wrench"]
        force = wrench[:, :3]
        torque = wrench[:, 3:6] if cfg.ee.torque else None
        if cfg.ee.wrench_frame == "ee":
            force = rotate_into_base(ee[:, 3:], force)
            torque = None if torque is None else rotate_into_base(ee[:, 3:], torque)

    meta = {
        "lfdpipe_version": __version__,
        "source": {**source_meta, "format": recording.format},
        "t0_s": recording.epoch_s + float(grid[0]),
        "rate_hz": cfg.rate_hz,
        "n_steps": int(grid.size),
        "streams": stats,
        "gaps_filled": int(sum(s["gaps_filled"] for s in stats.values())),
        "wrench_frame_recorded": cfg.ee.wrench_frame if cfg.ee.force else None,
        "partial": recording.partial,
        "notes": list(recording.notes),
        "ingest_config": cfg.to_dict(),
        **recording.extra_meta,
    }
    return Demo(
        demo_id=demo_id,
        t=np.arange(grid.size) / cfg.rate_hz,
        ee_pos=ee[:, :3],
        ee_quat=ee[:, 3:],
        ee_force=force,
        ee_torque=torque,
        objects={name: ObjectTrack(pos=resampled[name][:, :3], quat=resampled[name][:, 3:])
                 for name in cfg.object_names},
        meta=meta,
    )
