"""Put a :class:`RawRecording` on one uniform clock and build the contract :class:`Demo`.

The clock is the EE pose stream's span: from its first to its last (cleaned)
sample, every ``1 / rate_hz`` seconds; ``t = 0`` is the first pose sample.
A wrench recorded in the sensor frame (``wrench_frame = "ee"``) is rotated
into the base frame with the resampled EE orientation at each grid sample;
the torque keeps the sensor origin as its reference point.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from lfdpipe import __version__
from lfdpipe.config import IngestConfig
from lfdpipe.errors import InputError
from lfdpipe.records import Demo, ObjectTrack
from lfdpipe.rotations import rotate_into_base
from lfdpipe.ingest.streams import RawRecording, StreamRejected, clean, resample_stream


def make_grid(pose_t: np.ndarray, rate_hz: float) -> np.ndarray:
    """Uniform times over the span of the (cleaned) EE pose samples, s."""
    t0, t1 = float(pose_t[0]), float(pose_t[-1])
    n = int(np.floor((t1 - t0) * rate_hz + 1e-6)) + 1
    return t0 + np.arange(n) / rate_hz


def build_demo(recording: RawRecording, cfg: IngestConfig, demo_id: str,
               source_meta: dict[str, Any]) -> Demo:
    """Resample every stream of ``recording`` and assemble the demo.

    Parameters
    ----------
    recording : RawRecording
        Must hold streams ``ee_pose``, ``ee_wrench`` and one per configured object.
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

    resampled: dict[str, np.ndarray] = {}
    stats: dict[str, Any] = {}
    for role in ["ee_pose", "ee_wrench", *cfg.object_names]:
        stream = recording.streams[role]
        try:
            values, st = resample_stream(stream, grid, cfg.max_gap_s, cfg.rate_hz,
                                         cfg.lowpass_cutoff_ratio, cfg.lowpass_order)
        except StreamRejected as exc:
            raise InputError(path, str(exc)) from None
        resampled[role] = values
        stats[role] = st.to_dict()

    ee = resampled["ee_pose"]
    wrench = resampled["ee_wrench"]
    force, torque = wrench[:, :3], wrench[:, 3:]
    if cfg.ee.wrench_frame == "ee":
        force = rotate_into_base(ee[:, 3:], force)
        torque = rotate_into_base(ee[:, 3:], torque)

    meta = {
        "lfdpipe_version": __version__,
        "source": {**source_meta, "format": recording.format},
        "t0_s": recording.epoch_s + float(grid[0]),
        "rate_hz": cfg.rate_hz,
        "n_steps": int(grid.size),
        "streams": stats,
        "gaps_filled": int(sum(s["gaps_filled"] for s in stats.values())),
        "wrench_frame_recorded": cfg.ee.wrench_frame,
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
