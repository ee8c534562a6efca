"""Record a simulated run (:class:`~lfdpipe.sim.trace.SimTrace`) as a lab-rig ROS 2 MCAP file.

:func:`record_mcap` turns the ground-truth time series of one run into the
streams a KUKA LWR + OptiTrack rig would log — each at its own rate, with
sample-time jitter, transport latency, F/T sensor noise and bias, motion-capture
noise and short tracking dropouts — and writes them as one ROS 2 (CDR) MCAP
file that ``lfdpipe ingest`` reads with the pipeline's ``[ingest]`` section
unchanged. :func:`read_ground_truth` reads the evaluation-only ``/lfd/*``
topics back.

This is the one recorder, and the one noise model, of both simulated sources:
the MuJoCo grating world (:mod:`lfdpipe.sim.demos`, with :class:`RigConfig`'s
defaults and the ``[ingest]`` topics) and the kinematic generator
(:mod:`lfdpipe.synthetic`, whose rig — no joint states, 500 Hz F/T, no F/T bias
or mocap rotation noise, optional wrench, ``/tf`` objects — is made by
:func:`lfdpipe.synthetic.rig_for`).

Topics (defaults of :class:`RigConfig`)
--------------------------------------
Sensor streams, what learning stages read:

============================  ==================================  ==========
topic                         type                                rate
============================  ==================================  ==========
``/lwr/ee_pose``              ``geometry_msgs/msg/PoseStamped``   100 Hz
``/lwr/ee_wrench``            ``geometry_msgs/msg/WrenchStamped`` 100 Hz
``/lwr/joint_states``         ``sensor_msgs/msg/JointState``      100 Hz
``/optitrack/grater``         ``geometry_msgs/msg/PoseStamped``   120 Hz
``/optitrack/bowl``           ``geometry_msgs/msg/PoseStamped``   120 Hz
``/tf_static``                ``tf2_msgs/msg/TFMessage``          once
============================  ==================================  ==========

``/tf_static`` (``tcp_topic``) holds one transform, from the end-effector frame ``ee`` to the
mounted tool's centre point ``tcp_frame`` (``tcp``; ``trace.tcp_offset_m``, identity rotation),
at the recording's start, as a lab's rig publishes its tool calibration: the grating world's
vegetable tip when it is mounted. A trace without a tool, or ``tcp_topic = None``, gets none.

``wrench_topic = None`` (a rig without a force sensor) and ``joint_topic = None``
(a source without joints) leave those streams out. An object listed in
``object_frames`` is published as ``tf2_msgs/msg/TFMessage`` (one transform from
``frame_id`` to its child frame per message; several such objects may share a
topic such as ``/tf``) instead of ``PoseStamped``.

Ground truth, for evaluation only (``std_msgs/msg/String``; no learning stage
reads them): ``/lfd/phase`` (100 Hz, the teacher's phase label, a name of
``trace.phase_labels``), ``/lfd/passes`` (one JSON
:class:`~lfdpipe.sim.trace.PassEvent` per pass, at its ``t_end``),
``/lfd/vegetable`` and ``/lfd/scenario`` (one JSON message each at the start),
``/lfd/metrics`` (one JSON :class:`~lfdpipe.sim.trace.RunMetrics` as the last
message of the file) and ``/lfd/recording`` (one JSON message at the start:
epoch, the rig configuration, the drawn F/T bias and the mocap dropout
intervals — provenance of the recording itself). A trace without passes,
vegetable or metrics gets no message on those topics; ``recording_topic =
None`` leaves ``/lfd/recording`` out.

Clocks
------
Simulation time ``t`` (s, from ``trace.t``) maps to ``header.stamp = epoch_ns +
round(t · 1e9)``. Each sensor stream is sampled at ``k / rate`` plus a uniform
jitter of ±``jitter`` periods (the first sample exactly at ``trace.t[0]``, so
the ingested demo's ``t = 0`` is simulation time ``trace.t[0]``); the values are
those of the trace at the jittered time (linear interpolation, slerp for
orientations). The MCAP log time is ``stamp + latency``, the latency drawn
per message from ``latency_s``. Ground-truth messages carry no latency: their
log time *is* their simulation time on the stamp clock (``/lfd/phase`` at exact
multiples of ``1 / phase_hz``, no jitter), so ``(log_time - epoch_ns) / 1e9`` is
the simulation time, the clock of the ingested demo. With ``phase_with_pose``
the labeller instead tags every EE pose message: one label per pose sample (the
label at its stamp), logged at that pose message's log time, so 1–4 ms late.

Noise
-----
- F/T: per recording a constant bias ~ N(0, ``force_bias_n``) per force axis and
  N(0, ``torque_bias_nm``) per torque axis, plus white Gaussian noise
  ``force_noise_n`` / ``torque_noise_nm`` per sample and axis, in the sensor's
  reporting frame (``wrench_frame``).
- Mocap: position noise N(0, ``mocap_pos_noise_m``) per axis; orientation noise
  a rotation vector, applied in the world frame, N(0, σ) per axis with
  σ = ``mocap_rot_noise_deg`` / √3, so that its RMS angle is ``mocap_rot_noise_deg``. Per object, 0–2 (``mocap_dropouts``) interior dropouts of
  0.05–0.3 s (``dropout_s``), at least ``dropout_margin_s`` from either end,
  never overlapping (each in its own equal slot of the recording), during
  which no message is written — shorter than the ingest ``max_gap_s`` of 0.5 s,
  so ingest fills and counts them (``demo.meta["streams"][name]["gaps_filled"]``).
- Robot pose and joint states: noise-free (encoder-based, as the LWR reports).

Determinism: the same trace, configuration, ``epoch_ns`` and generator state
give the same bytes (the draws happen in a fixed order — bias, pose, wrench,
joints, objects, a stream the rig lacks drawing nothing; JSON is written with
sorted keys; see :mod:`lfdpipe.ros2.writer` for the writer's guarantees).
:data:`RECORDER_VERSION` changes whenever that mapping from inputs to bytes does.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, fields, replace
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from lfdpipe.errors import ConfigError, InputError, LfdpipeError
from lfdpipe.io import atomic_path
from lfdpipe.ros2.names import NS_PER_S
from lfdpipe.rotations import (
    rotation_from_wxyz,
    rotation_to_wxyz,
    sign_continuous,
    wxyz_to_xyzw,
)
from lfdpipe.sim.trace import PassEvent, RunMetrics, SimTrace

__all__ = [
    "RECORDER_VERSION",
    "ArmTopics",
    "ExtraStream",
    "GroundTruth",
    "RecordError",
    "RigConfig",
    "RigConfigError",
    "dumps_compact",
    "read_ground_truth",
    "record_arms_mcap",
    "record_mcap",
    "to_plain",
]

RECORDER_VERSION = 2
"""Version of :func:`record_mcap`'s bytes for given inputs: bumped whenever a change to the recorder
changes what it writes for the same trace, rig, epoch and generator state (caches of recordings key on it).
Version 1: the recorder as the MuJoCo world has always used it (the generalisation to the kinematic
generator's rig left those recordings byte-identical). Version 2: the tool's static transform
(``tcp_topic``) and the two rig fields it adds to ``/lfd/recording``."""

_JOINT_NAMES = ("j1", "j2", "j3", "j4", "j5", "j6", "j7")  # = lfdpipe.sim.scene.ARM_JOINTS
_WRENCH_FRAMES = ("base", "ee")
_COMPRESSIONS = ("zstd", "lz4", "none")


class RigConfigError(ConfigError, ValueError):
    """A :class:`RigConfig` field is out of range (the message names it and its value)."""

    def __init__(self, message: str):
        super().__init__(None, message)


class RecordError(LfdpipeError, ValueError):
    """A trace cannot be recorded with the given rig (e.g. an object it lacks)."""


def _pair(value: Any, name: str, kind: type = float) -> tuple:
    try:
        lo, hi = value
        lo, hi = kind(lo), kind(hi)
    except (TypeError, ValueError):
        raise RigConfigError(f"RigConfig.{name}: expected a pair (low, high), got {value!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi)) or lo > hi:
        raise RigConfigError(f"RigConfig.{name}: expected finite low <= high, got {value!r}")
    return lo, hi


def _name_pairs(value: Any, name: str, what: str) -> tuple[tuple[str, Any], ...]:
    """``(object name, value)`` pairs from pairs or a mapping, names distinct."""
    items = list(value.items()) if isinstance(value, Mapping) else list(value)
    try:
        pairs = tuple((str(n), v) for n, v in items)
    except (TypeError, ValueError):
        raise RigConfigError(f"RigConfig.{name}: expected (name, {what}) pairs, got {value!r}") from None
    if len({n for n, _v in pairs}) != len(pairs):
        raise RigConfigError(f"RigConfig.{name}: duplicate object name in {pairs!r}")
    return pairs


@dataclass(frozen=True)
class RigConfig:
    """Rates, noise levels, timing and topic names of the simulated lab rig.

    Parameters
    ----------
    pose_hz, wrench_hz, joint_hz, mocap_hz : float
        Rates of the EE pose, F/T, joint-state and motion-capture streams, Hz.
    phase_hz : float
        Rate of the ``/lfd/phase`` ground-truth labels, Hz.
    jitter : float
        Sample-time jitter, uniform in ±``jitter`` sample periods, in [0, 0.25].
    latency_s : (float, float)
        Transport latency range (uniform per message), s: log time - header stamp.
    force_noise_n, torque_noise_nm : float
        σ of the white F/T noise per axis, N and N·m.
    force_bias_n, torque_bias_nm : float
        σ of the constant per-recording F/T bias per axis, N and N·m.
    wrench_frame : {"base", "ee"}
        Frame the wrench is reported in (``header.frame_id``): the base frame, or
        the flange frame ``ee`` (a wrist sensor; the pipeline's
        ``ingest.ee.wrench_frame`` must then be ``"ee"``).
    mocap_pos_noise_m : float
        σ of the mocap position noise per axis, m.
    mocap_rot_noise_deg : float
        RMS angle of the mocap orientation noise, degrees (a Gaussian rotation
        vector with σ = this / √3 per axis).
    mocap_dropouts : (int, int)
        Inclusive range of the number of dropouts per object and recording.
    dropout_s : (float, float)
        Range of a dropout's length, s (keep it below the ingest ``max_gap_s``).
    dropout_margin_s : float
        No dropout starts within this time of either end of the recording, s.
    frame_id : str
        ``header.frame_id`` of poses and base-frame wrenches.
    joint_names : tuple of str
        ``JointState.name``, one per column of ``trace.joint_pos``.
    ee_pose_topic : str
    tcp_topic : str or None
        Static transform ``ee`` → ``tcp_frame`` (``tf2_msgs/msg/TFMessage``, once); ``None``: none.
    tcp_frame : str
        Its ``child_frame_id``.
    wrench_topic : str or None
        ``None``: a rig without a force sensor, no wrench stream (and no F/T draws).
    joint_topic : str or None
        ``None``: no joint-state stream (a trace without joints needs this).
    object_topics : tuple of (name, topic)
        Mocap topic per object of ``trace.objects``; a mapping is accepted.
        Objects of the trace not listed here are not recorded.
    object_frames : tuple of (name, child_frame)
        Objects published as ``tf2_msgs/msg/TFMessage`` with this ``child_frame_id``
        (parent ``frame_id``) instead of ``PoseStamped``; a mapping is accepted. Such
        objects may share a topic (e.g. ``/tf``), with distinct child frames.
    phase_with_pose : bool
        ``/lfd/phase`` tags every EE pose message (one label per pose sample, logged
        with it) instead of exact multiples of ``1 / phase_hz`` without latency.
    phase_topic, passes_topic, vegetable_topic, metrics_topic, scenario_topic : str
        Ground-truth topics.
    recording_topic : str or None
        The recording's own provenance; ``None`` writes none.
    compression : {"zstd", "lz4", "none"}
        MCAP chunk compression.

    Raises
    ------
    RigConfigError
        A value out of range, a duplicate or malformed topic name.
    """

    pose_hz: float = 100.0
    wrench_hz: float = 100.0
    joint_hz: float = 100.0
    mocap_hz: float = 120.0
    phase_hz: float = 100.0
    jitter: float = 0.02
    latency_s: tuple[float, float] = (0.001, 0.004)
    force_noise_n: float = 0.1
    torque_noise_nm: float = 0.005
    force_bias_n: float = 0.1
    torque_bias_nm: float = 0.005
    wrench_frame: str = "base"
    mocap_pos_noise_m: float = 0.0003
    mocap_rot_noise_deg: float = 0.1
    mocap_dropouts: tuple[int, int] = (0, 2)
    dropout_s: tuple[float, float] = (0.05, 0.3)
    dropout_margin_s: float = 0.5
    frame_id: str = "base"
    joint_names: tuple[str, ...] = _JOINT_NAMES
    ee_pose_topic: str = "/lwr/ee_pose"
    tcp_topic: str | None = "/tf_static"
    tcp_frame: str = "tcp"
    wrench_topic: str | None = "/lwr/ee_wrench"
    joint_topic: str | None = "/lwr/joint_states"
    object_topics: tuple[tuple[str, str], ...] = (("grater", "/optitrack/grater"),
                                                  ("bowl", "/optitrack/bowl"))
    phase_topic: str = "/lfd/phase"
    passes_topic: str = "/lfd/passes"
    vegetable_topic: str = "/lfd/vegetable"
    metrics_topic: str = "/lfd/metrics"
    scenario_topic: str = "/lfd/scenario"
    recording_topic: str | None = "/lfd/recording"
    compression: str = "zstd"
    object_frames: tuple[tuple[str, str], ...] = ()
    phase_with_pose: bool = False

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        for name in ("pose_hz", "wrench_hz", "joint_hz", "mocap_hz", "phase_hz"):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
                raise RigConfigError(f"RigConfig.{name}: expected a positive rate in Hz, got {value!r}")
            set_(self, name, float(value))
        for name in ("jitter", "force_noise_n", "torque_noise_nm", "force_bias_n", "torque_bias_nm",
                     "mocap_pos_noise_m", "mocap_rot_noise_deg", "dropout_margin_s"):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
                raise RigConfigError(f"RigConfig.{name}: expected a non-negative number, got {value!r}")
            set_(self, name, float(value))
        if self.jitter > 0.25:
            raise RigConfigError(f"RigConfig.jitter: expected at most 0.25 sample periods, got {self.jitter}")
        set_(self, "latency_s", _pair(self.latency_s, "latency_s"))
        if self.latency_s[0] < 0:
            raise RigConfigError(f"RigConfig.latency_s: expected non-negative seconds, got {self.latency_s}")
        set_(self, "dropout_s", _pair(self.dropout_s, "dropout_s"))
        if self.dropout_s[0] <= 0:
            raise RigConfigError(f"RigConfig.dropout_s: expected positive seconds, got {self.dropout_s}")
        counts = self.mocap_dropouts
        if not (isinstance(counts, (tuple, list)) and len(counts) == 2
                and all(isinstance(v, (int, np.integer)) and not isinstance(v, bool) for v in counts)):
            raise RigConfigError(f"RigConfig.mocap_dropouts: expected two integers (low, high), got {counts!r}")
        set_(self, "mocap_dropouts", _pair(counts, "mocap_dropouts", int))
        if self.mocap_dropouts[0] < 0:
            raise RigConfigError(f"RigConfig.mocap_dropouts: expected counts >= 0, got {self.mocap_dropouts}")
        if self.wrench_frame not in _WRENCH_FRAMES:
            raise RigConfigError(f"RigConfig.wrench_frame: expected one of {_WRENCH_FRAMES},"
                                 f" got {self.wrench_frame!r}")
        if self.compression not in _COMPRESSIONS:
            raise RigConfigError(f"RigConfig.compression: expected one of {_COMPRESSIONS},"
                                 f" got {self.compression!r}")
        if not isinstance(self.frame_id, str) or "\0" in self.frame_id:
            raise RigConfigError(f"RigConfig.frame_id: expected a str, got {self.frame_id!r}")
        names = tuple(self.joint_names) if not isinstance(self.joint_names, str) else ()
        if not names or not all(isinstance(n, str) and n for n in names) or len(set(names)) != len(names):
            raise RigConfigError(f"RigConfig.joint_names: expected distinct non-empty names,"
                                 f" got {self.joint_names!r}")
        set_(self, "joint_names", names)
        pairs = _name_pairs(self.object_topics, "object_topics", "topic")
        set_(self, "object_topics", pairs)
        child = _name_pairs(self.object_frames, "object_frames", "child_frame")
        for n, c in child:
            if n not in dict(pairs):
                raise RigConfigError(f"RigConfig.object_frames: object {n!r} is not in object_topics")
            if not isinstance(c, str) or not c or "\0" in c:
                raise RigConfigError(f"RigConfig.object_frames[{n!r}]: expected a frame name, got {c!r}")
        set_(self, "object_frames", child)
        if not isinstance(self.phase_with_pose, bool):
            raise RigConfigError(f"RigConfig.phase_with_pose: expected a bool, got {self.phase_with_pose!r}")
        if not isinstance(self.tcp_frame, str) or not self.tcp_frame or "\0" in self.tcp_frame:
            raise RigConfigError(f"RigConfig.tcp_frame: expected a frame name, got {self.tcp_frame!r}")
        optional = ("wrench_topic", "joint_topic", "recording_topic", "tcp_topic")
        topics = [(f.name, getattr(self, f.name)) for f in fields(self) if f.name.endswith("_topic")
                  and not (f.name in optional and getattr(self, f.name) is None)]
        tf_objects = dict(child)
        topics += [(f"object_topics[{n!r}]", t) for n, t in pairs if n not in tf_objects]
        tf_topics = [(f"object_topics[{n!r}]", t) for n, t in pairs if n in tf_objects]
        for name, topic in topics + tf_topics:
            if not isinstance(topic, str) or not topic.startswith("/") or len(topic) < 2:
                raise RigConfigError(f"RigConfig.{name}: expected a topic name starting with '/', got {topic!r}")
        seen: dict[str, str] = {}
        for name, topic in topics:
            if topic in seen:
                raise RigConfigError(f"RigConfig.{name}: topic {topic!r} is already used by {seen[topic]}")
            seen[topic] = name
        shared: dict[tuple[str, str], str] = {}  # TFMessage objects may share a topic, not a child frame
        for (name, topic), (obj, _t) in zip(tf_topics, [(n, t) for n, t in pairs if n in tf_objects]):
            if topic in seen:
                raise RigConfigError(f"RigConfig.{name}: topic {topic!r} is already used by {seen[topic]}")
            key = (topic, tf_objects[obj])
            if key in shared:
                raise RigConfigError(f"RigConfig.object_frames[{obj!r}]: child frame {key[1]!r} on {topic!r} is"
                                     f" already used by {shared[key]}")
            shared[key] = name

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-able dict (tuples as lists, ``object_topics`` and ``object_frames`` as dicts).

        The fields added for the kinematic generator's rig are left out at their defaults, so the
        ``/lfd/recording`` message of a MuJoCo recording reads as before they existed.
        """
        d = asdict(self)
        d["object_topics"] = dict(self.object_topics)
        d["object_frames"] = dict(self.object_frames)
        for name, default in _LATER_FIELDS.items():
            if getattr(self, name) == default:
                del d[name]
        return to_plain(d)


_LATER_FIELDS = {"object_frames": (), "phase_with_pose": False}  # to_dict omits them at these values


# ---------------------------------------------------------------------------
# helpers


def to_plain(obj: Any) -> Any:
    """JSON-able copy: numpy → Python, tuples → lists, non-finite floats → ``None``."""
    if isinstance(obj, Mapping):
        return {str(k): to_plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_plain(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_plain(obj.tolist())
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        value = float(obj)
        return value if math.isfinite(value) else None
    if obj is None or isinstance(obj, str):
        return obj
    if hasattr(obj, "to_dict"):
        return to_plain(obj.to_dict())
    return str(obj)


def dumps_compact(obj: Any) -> str:
    """Compact, key-sorted JSON text of :func:`to_plain` ``(obj)`` (the ``/lfd/*`` truth messages' payload)."""
    return json.dumps(to_plain(obj), sort_keys=True, separators=(",", ":"), ensure_ascii=False,
                      allow_nan=False)


def _sample_times(t0: float, t1: float, rate: float, jitter: float, rng: np.random.Generator) -> np.ndarray:
    """Sample times at ``rate`` over [t0, t1] with ±``jitter`` periods of uniform jitter; first at t0, s."""
    n = math.floor((t1 - t0) * rate + 1e-9) + 1
    t = t0 + (np.arange(n) + rng.uniform(-jitter, jitter, n)) / rate
    t[0] = t0
    return np.clip(t, t0, t1)


def _interp(t_src: np.ndarray, x: np.ndarray, t: np.ndarray) -> np.ndarray:
    return np.column_stack([np.interp(t, t_src, x[:, j]) for j in range(x.shape[1])])


def _slerp(t_src: np.ndarray, quat_wxyz: np.ndarray, t: np.ndarray) -> Rotation:
    return Slerp(t_src, rotation_from_wxyz(quat_wxyz))(t)


def _stamps(epoch_ns: int, t: np.ndarray) -> np.ndarray:
    return epoch_ns + np.round(t * NS_PER_S).astype(np.int64)


def _latency(rng: np.random.Generator, n: int, rig: RigConfig) -> np.ndarray:
    return np.round(rng.uniform(rig.latency_s[0], rig.latency_s[1], n) * NS_PER_S).astype(np.int64)


def _dropouts(t0: float, t1: float, rig: RigConfig, rng: np.random.Generator) -> list[tuple[float, float]]:
    """Non-overlapping dropout intervals (start, end), s: one per equal slot of the interior.

    Always draws the same number of values for a given count, so that the
    generator state after this call does not depend on the trace length.
    """
    lo, hi = rig.mocap_dropouts
    count = int(rng.integers(lo, hi + 1))
    lengths = rng.uniform(rig.dropout_s[0], rig.dropout_s[1], count)
    offsets = rng.uniform(0.0, 1.0, count)
    if count == 0:
        return []
    a, b = t0 + rig.dropout_margin_s, t1 - rig.dropout_margin_s
    slot = (b - a) / count
    separation = max(0.1, 4.0 / rig.mocap_hz)  # keeps neighbouring dropouts apart
    out = []
    for k in range(count):
        room = slot - lengths[k] - separation
        if room < 0:  # recording too short for this dropout
            continue
        start = a + k * slot + offsets[k] * room
        out.append((float(start), float(start + lengths[k])))
    return out


# ---------------------------------------------------------------------------
# recorder


def _check_trace(trace: SimTrace, rig: RigConfig, path: Path) -> None:
    t = np.asarray(trace.t, dtype=float)
    if t.ndim != 1 or t.size < 2 or not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
        raise RecordError(path, "trace.t: expected at least 2 finite, strictly increasing times")
    if rig.joint_topic is not None:
        if trace.joint_pos is None:
            raise RecordError(path, "the trace has no joint states but RigConfig.joint_topic is set"
                                    " (set joint_topic=None)")
        if trace.joint_pos.shape[1] != len(rig.joint_names):
            raise RecordError(path, f"trace.joint_pos has {trace.joint_pos.shape[1]} columns but"
                                    f" RigConfig.joint_names has {len(rig.joint_names)}")
    for name, _topic in rig.object_topics:
        if name not in trace.objects:
            raise RecordError(path, f"RigConfig.object_topics names object {name!r}, the trace has"
                                    f" {sorted(trace.objects)}")
    labels = trace.phase_labels
    bad = np.setdiff1d(np.unique(trace.phase), np.arange(len(labels)))
    if bad.size:
        raise RecordError(path, f"trace.phase: indices {bad.tolist()} are not in the phase labels {labels}")


@dataclass(frozen=True, eq=False)
class ExtraStream:
    """Messages a caller adds to a recording beside the rig's (e.g. the replay executor's topics).

    Attributes
    ----------
    t : ndarray, shape (n,)
        Simulation time of each message, s (the trace's clock): ``header.stamp = epoch_ns +
        round(t · 1e9)``, and the log time is the stamp (no latency, like the ground truth).
    write : callable ``(writer, k, stamp_ns) -> None``
        Writes message ``k`` with a :class:`lfdpipe.ros2.writer.Ros2McapWriter` method.
    """

    t: np.ndarray
    write: Callable[[Any, int, int], None]


@dataclass(frozen=True)
class ArmTopics:
    """Topics and frames of one arm's streams in a multi-arm recording (:func:`record_arms_mcap`).

    Parameters
    ----------
    name : str
        The arm's name (e.g. ``"right"``), the key of its entry in ``/lfd/recording``.
    pose_topic : str
        Its EE pose (``geometry_msgs/msg/PoseStamped``, ``RigConfig.frame_id``).
    wrench_topic : str or None
        Its wrist wrench (``geometry_msgs/msg/WrenchStamped``); ``None``: no F/T sensor (no draws).
    joint_topic : str or None
        Its joint states (``sensor_msgs/msg/JointState``); ``None``: none.
    ee_frame : str
        Its end-effector frame: the parent of its tool transform on ``RigConfig.tcp_topic``, and the
        wrench's ``frame_id`` when ``RigConfig.wrench_frame`` is ``"ee"``.
    tcp_frame : str
        The child frame of its tool transform.
    joint_names : tuple of str
        ``JointState.name``.
    """

    name: str
    pose_topic: str
    wrench_topic: str | None
    joint_topic: str | None
    ee_frame: str
    tcp_frame: str
    joint_names: tuple[str, ...] = _JOINT_NAMES

    def __post_init__(self) -> None:
        for field_name in ("name", "ee_frame", "tcp_frame"):
            v = getattr(self, field_name)
            if not isinstance(v, str) or not v or "\0" in v:
                raise RigConfigError(f"ArmTopics.{field_name}: expected a non-empty name, got {v!r}")
        for field_name in ("pose_topic", "wrench_topic", "joint_topic"):
            v = getattr(self, field_name)
            if v is None and field_name != "pose_topic":
                continue
            if not isinstance(v, str) or not v.startswith("/") or len(v) < 2:
                raise RigConfigError(f"ArmTopics.{field_name}: expected a topic name starting with '/', got {v!r}")
        object.__setattr__(self, "joint_names", tuple(self.joint_names))


def _rig_arm(rig: RigConfig) -> ArmTopics:
    """The one arm of a single-arm rig."""
    return ArmTopics(name="ee", pose_topic=rig.ee_pose_topic, wrench_topic=rig.wrench_topic,
                     joint_topic=rig.joint_topic, ee_frame="ee", tcp_frame=rig.tcp_frame,
                     joint_names=rig.joint_names)


def record_mcap(path: str | os.PathLike, trace: SimTrace, rng: np.random.Generator, *,
                rig: RigConfig = RigConfig(), epoch_ns: int, extra: Sequence[ExtraStream] = ()) -> Path:
    """Write one demonstration as a ROS 2 MCAP file, the way the lab rig would log it.

    Parameters
    ----------
    path : str or PathLike
        Output ``.mcap`` file; its folder is created. Written atomically: to a
        temporary file in the same folder, then ``os.replace``.
    trace : SimTrace
        Ground truth of the run (base frame, m, N, N·m, rad; quaternions w, x, y, z).
    rng : numpy.random.Generator
        Every random draw (jitter, latency, noise, bias, dropouts) comes from it.
    rig : RigConfig
        Rates, noise, timing, topic names.
    epoch_ns : int
        Absolute time of simulation time 0, ns (``header.stamp`` clock).
    extra : sequence of ExtraStream
        More messages, merged into the log-time order (ties: after the rig's streams); they draw
        nothing from ``rng``, so the rig's streams are the same bytes with or without them.

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    RecordError
        The trace lacks an object of ``rig.object_topics``, joint states the rig records,
        or has unusable times or phase indices.
    InputError
        The writer rejects a value (e.g. stamps not fitting int32 seconds).

    Notes
    -----
    See the module docstring for the topics, clocks and noise model. Messages
    are written in log-time order (ties: ground truth first, then by stream);
    the same inputs and generator state give the same bytes.
    """
    path = Path(path)
    epoch_ns = _epoch(epoch_ns, path)
    _check_trace(trace, rig, path)
    return _record(path, [(_rig_arm(rig), trace)], rng, rig, epoch_ns, extra, multi=False)


def record_arms_mcap(path: str | os.PathLike, arms: Sequence[tuple[ArmTopics, SimTrace]],
                     rng: np.random.Generator, *, rig: RigConfig = RigConfig(), epoch_ns: int,
                     extra: Sequence[ExtraStream] = ()) -> Path:
    """Write a demonstration of several arms as one ROS 2 MCAP file (the rig model of :func:`record_mcap`).

    Every arm gets its own EE pose, wrench and joint-state streams (``ArmTopics``; rates, noise and an
    own F/T bias from ``rig``), and its tool transform ``ee_frame`` → ``tcp_frame`` goes into the one
    ``/tf_static`` message (``rig.tcp_topic``). The shared parts — clock ``t``, objects, phase,
    passes, vegetable, scenario, metrics — are taken from the first arm's trace; all traces must have
    the same ``t``. ``rig.ee_pose_topic``, ``wrench_topic``, ``joint_topic``, ``tcp_frame`` and
    ``joint_names`` are not used. ``/lfd/recording`` holds the F/T bias per arm name
    (``wrench_bias``) and the arms' topics (``arms``).

    Draw order: for each arm in order its F/T bias, pose, wrench and joint draws, then the objects.
    Same inputs and generator state → same bytes.

    Raises
    ------
    RecordError
        No arm, duplicate arm names or topics, differing clocks, or what :func:`record_mcap` rejects.
    """
    path = Path(path)
    epoch_ns = _epoch(epoch_ns, path)
    if not arms:
        raise RecordError(path, "record_arms_mcap: no arm")
    names = [a.name for a, _t in arms]
    if len(set(names)) != len(names):
        raise RecordError(path, f"record_arms_mcap: duplicate arm names {names}")
    topics = [tp for a, _t in arms for tp in (a.pose_topic, a.wrench_topic, a.joint_topic) if tp is not None]
    shared = {rig.phase_topic, rig.passes_topic, rig.vegetable_topic, rig.metrics_topic, rig.scenario_topic,
              rig.recording_topic, rig.tcp_topic, *dict(rig.object_topics).values()}
    if len(set(topics)) != len(topics) or shared & set(topics):
        raise RecordError(path, f"record_arms_mcap: the arms' topics {topics} repeat or clash with the rig's")
    first = arms[0][1]
    _check_trace(first, replace(rig, joint_topic=None), path)
    for arm, trace in arms:
        if trace.t.shape != first.t.shape or not np.array_equal(trace.t, first.t):
            raise RecordError(path, f"arm {arm.name!r}: its trace.t differs from arm {arms[0][0].name!r}'s")
        if arm.joint_topic is not None:
            if trace.joint_pos is None:
                raise RecordError(path, f"arm {arm.name!r}: the trace has no joint states but joint_topic is set")
            if trace.joint_pos.shape[1] != len(arm.joint_names):
                raise RecordError(path, f"arm {arm.name!r}: trace.joint_pos has {trace.joint_pos.shape[1]} columns"
                                        f" but joint_names has {len(arm.joint_names)}")
    return _record(path, list(arms), rng, rig, epoch_ns, extra, multi=True)


def _epoch(epoch_ns: Any, path: Path) -> int:
    if isinstance(epoch_ns, bool) or not isinstance(epoch_ns, (int, np.integer)):
        raise RecordError(path, f"epoch_ns: expected an integer number of nanoseconds, got {epoch_ns!r}")
    return int(epoch_ns)


def _record(path: Path, arms: list[tuple[ArmTopics, SimTrace]], rng: np.random.Generator, rig: RigConfig,
            epoch_ns: int, extra: Sequence[ExtraStream], multi: bool) -> Path:
    """The recorder behind :func:`record_mcap` (one arm, ``multi=False``) and :func:`record_arms_mcap`."""
    from lfdpipe.ros2.writer import Ros2McapWriter

    trace = arms[0][1]
    t_src = np.asarray(trace.t, dtype=float)
    t0, t1 = float(t_src[0]), float(t_src[-1])

    # Draw order is part of the determinism contract: per arm bias, pose, wrench, joints; then objects; a
    # stream the rig lacks (no wrench_topic / joint_topic) draws nothing.
    streams: list[tuple[str, np.ndarray, np.ndarray, list]] = []  # (kind, stamps, logs, rows)
    biases: dict[str, dict[str, Any]] = {}
    pose_times: list[np.ndarray] = []  # the pose sample times of each arm, s
    for k, (arm, arm_trace) in enumerate(arms):
        streams += _arm_streams(k, arm, arm_trace, t_src, t0, t1, rng, rig, epoch_ns, biases, pose_times)

    # motion capture
    dropouts: dict[str, list[tuple[float, float]]] = {}
    for name, _topic in rig.object_topics:
        obj_pos, obj_quat = trace.objects[name]
        t_m = _sample_times(t0, t1, rig.mocap_hz, rig.jitter, rng)
        latency = _latency(rng, t_m.size, rig)
        gaps = _dropouts(t0, t1, rig, rng)
        pos_noise = rng.normal(0.0, rig.mocap_pos_noise_m, (t_m.size, 3))
        rot_noise = rng.normal(0.0, math.radians(rig.mocap_rot_noise_deg) / math.sqrt(3.0), (t_m.size, 3))
        keep = np.ones(t_m.size, dtype=bool)
        for a, b in gaps:
            keep &= ~((t_m > a) & (t_m < b))
        dropouts[name] = gaps
        p = _interp(t_src, np.asarray(obj_pos, dtype=float), t_m) + pos_noise
        r = Rotation.from_rotvec(rot_noise) * _slerp(t_src, np.asarray(obj_quat, dtype=float), t_m)
        qm = sign_continuous(rotation_to_wxyz(r))
        s_m = _stamps(epoch_ns, t_m)
        rows = np.column_stack([p, wxyz_to_xyzw(qm)])[keep].tolist()
        streams.append((f"object:{name}", s_m[keep], (s_m + latency)[keep], rows))

    # ground truth (no latency: log time = simulation time on the stamp clock; or with each pose)
    if rig.phase_with_pose:  # the labels go with the (first) arm's pose messages
        t_ph, (_kind, s_ph, l_ph, _rows) = pose_times[0], streams[0]
    else:
        n_phase = math.floor((t1 - t0) * rig.phase_hz + 1e-9) + 1
        t_ph = t0 + np.arange(n_phase) / rig.phase_hz
        s_ph = l_ph = _stamps(epoch_ns, t_ph)
    idx = np.clip(np.searchsorted(t_src, t_ph + 1e-12, side="right") - 1, 0, t_src.size - 1)
    labels = [trace.phase_labels[int(k)] for k in np.asarray(trace.phase)[idx]]
    streams.append(("phase", s_ph, l_ph, labels))
    passes = sorted(trace.passes, key=lambda e: (e.t_end, e.index))
    s_pa = np.array([epoch_ns + round(min(max(e.t_end, t0), t1) * NS_PER_S) for e in passes], dtype=np.int64)
    streams.append(("passes", s_pa, s_pa, [dumps_compact(e.to_dict()) for e in passes]))
    for j, stream in enumerate(extra):
        s_x = _stamps(epoch_ns, np.asarray(stream.t, dtype=float))
        streams.append((f"extra:{j}", s_x, s_x, stream))

    # Global log-time order; ties by stream order, then by sample order.
    logs = np.concatenate([s[2] for s in streams])
    which = np.concatenate([np.full(s[2].size, k) for k, s in enumerate(streams)])
    within = np.concatenate([np.arange(s[2].size) for s in streams])
    order = np.lexsort((within, which, logs))
    start_ns = epoch_ns + round(t0 * NS_PER_S)
    end_ns = int(max(logs.max(), start_ns))

    objects = {name: topic for name, topic in rig.object_topics}
    child_frames = dict(rig.object_frames)
    recording = {
        "epoch_ns": epoch_ns,
        "t0_s": t0,
        "duration_s": t1 - t0,
        "rig": rig.to_dict(),
        "wrench_bias": (biases if multi else biases.get(arms[0][0].name)),
        "mocap_dropouts_s": {k: [list(g) for g in v] for k, v in dropouts.items()},
        "trace_rate_hz": trace.rate_hz,
    }
    if multi:
        recording["arms"] = {a.name: to_plain(asdict(a)) for a, _t in arms}
    tools = [(tr.tcp_offset_m, (0.0, 0.0, 0.0, 1.0), a.ee_frame, a.tcp_frame) for a, tr in arms
             if tr.tcp_offset_m is not None]

    with atomic_path(path) as tmp:
        with Ros2McapWriter(tmp, compression=rig.compression) as w:
            if rig.recording_topic is not None:
                w.write_string(rig.recording_topic, start_ns, dumps_compact(recording))
            w.write_string(rig.scenario_topic, start_ns, dumps_compact(trace.scenario))
            if trace.vegetable is not None:
                w.write_string(rig.vegetable_topic, start_ns, dumps_compact(trace.vegetable))
            if tools and rig.tcp_topic is not None:
                w.write_tf(rig.tcp_topic, start_ns, tools, log_time_ns=start_ns)
            for k in order.tolist():
                kind, stamps, logs_k, rows = streams[which[k]]
                i = within[k]
                stamp, log_ns = int(stamps[i]), int(logs_k[i])
                if kind.startswith("arm:"):
                    _, a, what = kind.split(":")
                    arm = arms[int(a)][0]
                    if what == "ee_pose":
                        row = rows[i]
                        w.write_pose(arm.pose_topic, stamp, row[:3], row[3:], rig.frame_id, log_ns)
                    elif what == "ee_wrench":
                        row = rows[i]
                        frame = rig.frame_id if rig.wrench_frame == "base" else arm.ee_frame
                        w.write_wrench(arm.wrench_topic, stamp, row[:3], row[3:], frame, log_ns)
                    else:
                        qi, qdi, taui = rows[i]
                        w.write_joint_state(arm.joint_topic, stamp, arm.joint_names, qi, qdi, taui,
                                            log_time_ns=log_ns)
                elif kind == "phase":
                    w.write_string(rig.phase_topic, log_ns, rows[i])
                elif kind == "passes":
                    w.write_string(rig.passes_topic, log_ns, rows[i])
                elif kind.startswith("extra:"):
                    rows.write(w, int(i), stamp)
                else:
                    row, name = rows[i], kind.split(":", 1)[1]
                    if name in child_frames:
                        w.write_tf(objects[name], stamp, [(row[:3], row[3:], rig.frame_id, child_frames[name])],
                                   log_time_ns=log_ns)
                    else:
                        w.write_pose(objects[name], stamp, row[:3], row[3:], rig.frame_id, log_ns)
            if trace.metrics is not None:
                w.write_string(rig.metrics_topic, end_ns, dumps_compact(trace.metrics.to_dict()))
    return path


def _arm_streams(k: int, arm: ArmTopics, trace: SimTrace, t_src: np.ndarray, t0: float, t1: float,
                 rng: np.random.Generator, rig: RigConfig, epoch_ns: int,
                 biases: dict[str, dict[str, Any]],
                 pose_times: list[np.ndarray]) -> list[tuple[str, np.ndarray, np.ndarray, list]]:
    """Arm ``k``'s pose, wrench and joint-state streams (draws: bias, pose, wrench, joints), its pose stream
    first; its F/T bias goes into ``biases[arm.name]``, its pose sample times are appended to ``pose_times``."""
    has_wrench = arm.wrench_topic is not None
    if has_wrench:
        bias_f = rng.normal(0.0, rig.force_bias_n, 3)
        bias_t = rng.normal(0.0, rig.torque_bias_nm, 3)
        biases[arm.name] = {"force_n": bias_f, "torque_nm": bias_t, "frame": rig.wrench_frame}
    streams: list[tuple[str, np.ndarray, np.ndarray, list]] = []

    # EE pose
    t_p = _sample_times(t0, t1, rig.pose_hz, rig.jitter, rng)
    s_p = _stamps(epoch_ns, t_p)
    pos = _interp(t_src, trace.ee_pos, t_p)
    quat = sign_continuous(rotation_to_wxyz(_slerp(t_src, trace.ee_quat, t_p)))
    l_p = s_p + _latency(rng, t_p.size, rig)
    pose_times.append(t_p)
    streams.append((f"arm:{k}:ee_pose", s_p, l_p, np.column_stack([pos, wxyz_to_xyzw(quat)]).tolist()))

    # F/T
    if has_wrench:
        t_w = _sample_times(t0, t1, rig.wrench_hz, rig.jitter, rng)
        s_w = _stamps(epoch_ns, t_w)
        l_w = s_w + _latency(rng, t_w.size, rig)
        force = _interp(t_src, trace.ee_force, t_w)
        torque = _interp(t_src, trace.ee_torque, t_w)
        if rig.wrench_frame == "ee":
            rot = _slerp(t_src, trace.ee_quat, t_w)
            force, torque = rot.inv().apply(force), rot.inv().apply(torque)
        force = force + bias_f + rng.normal(0.0, rig.force_noise_n, force.shape)
        torque = torque + bias_t + rng.normal(0.0, rig.torque_noise_nm, torque.shape)
        streams.append((f"arm:{k}:ee_wrench", s_w, l_w, np.column_stack([force, torque]).tolist()))

    # joint states
    if arm.joint_topic is not None:
        t_j = _sample_times(t0, t1, rig.joint_hz, rig.jitter, rng)
        s_j = _stamps(epoch_ns, t_j)
        l_j = s_j + _latency(rng, t_j.size, rig)
        q = _interp(t_src, trace.joint_pos, t_j).tolist()
        qd = _interp(t_src, trace.joint_vel, t_j).tolist()
        tau = _interp(t_src, trace.joint_torque, t_j).tolist()
        streams.append((f"arm:{k}:joints", s_j, l_j, list(zip(q, qd, tau))))
    return streams


# ---------------------------------------------------------------------------
# ground truth


@dataclass(frozen=True, eq=False)
class GroundTruth:
    """The evaluation-only ``/lfd/*`` topics of one recording.

    Attributes
    ----------
    epoch_ns : int or None
        Log time of simulation time 0 (the ``/lfd/scenario`` message, written at
        the start; else ``/lfd/recording``; else the file's first message), ns.
        The ingested demo's ``t = 0`` is the first EE pose stamp, which both
        :func:`record_mcap` and :mod:`lfdpipe.synthetic` put at this time.
    phase_t : ndarray of float, shape (n,)
        Times of the ``/lfd/phase`` labels, s since ``epoch_ns`` (log time; for
        :func:`record_mcap` recordings exactly the simulation time, for
        :mod:`lfdpipe.synthetic` recordings 1–4 ms late, their latency).
    phase : ndarray of str, shape (n,)
        Phase label at each ``phase_t``.
    passes : tuple of PassEvent
        In log-time order; empty when the topic is absent.
    vegetable, metrics, scenario, recording : dict or None
        Decoded JSON of ``/lfd/vegetable``, ``/lfd/metrics``, ``/lfd/scenario``
        and ``/lfd/recording``; ``None`` when the topic is absent.
    """

    epoch_ns: int | None
    phase_t: np.ndarray
    phase: np.ndarray
    passes: tuple[PassEvent, ...] = ()
    vegetable: dict | None = None
    metrics: dict | None = None
    scenario: dict | None = None
    recording: dict | None = None

    @property
    def run_metrics(self) -> RunMetrics | None:
        """:attr:`metrics` as a :class:`RunMetrics` (``None`` if absent)."""
        if self.metrics is None:
            return None
        return RunMetrics(**{f.name: self.metrics[f.name] for f in fields(RunMetrics)})

    def phase_at(self, t: np.ndarray) -> np.ndarray:
        """Label in effect at times ``t`` (s since ``epoch_ns``): the latest label at or before ``t``.

        Times before the first label get the first label. Shape of ``t``; str.
        """
        if self.phase.size == 0:
            raise ValueError("the recording has no /lfd/phase labels")
        k = np.searchsorted(self.phase_t, np.asarray(t, dtype=float), side="right") - 1
        return self.phase[np.clip(k, 0, self.phase.size - 1)]

    def segments(self) -> list[tuple[str, float, float]]:
        """Runs of equal labels as ``(label, t_start, t_end)``, s; ``t_end`` is the next run's start
        (the last run ends at the last label time)."""
        if self.phase.size == 0:
            return []
        change = np.flatnonzero(self.phase[1:] != self.phase[:-1]) + 1
        starts = np.concatenate([[0], change])
        ends = np.concatenate([change, [self.phase.size - 1]])
        return [(str(self.phase[a]), float(self.phase_t[a]), float(self.phase_t[b]))
                for a, b in zip(starts, ends)]


def read_ground_truth(path: str | os.PathLike, rig: RigConfig = RigConfig()) -> GroundTruth:
    """Read the ground-truth topics of a recording back.

    Works on :func:`record_mcap` recordings and on :mod:`lfdpipe.synthetic`
    ones (which only have ``/lfd/phase`` and ``/lfd/scenario``): missing topics
    give empty or ``None`` fields.

    Parameters
    ----------
    path : str or PathLike
        An MCAP recording.
    rig : RigConfig
        Only its ground-truth topic names are used.

    Returns
    -------
    GroundTruth

    Raises
    ------
    InputError
        Not a readable MCAP file, or a ground-truth message that is not valid JSON.
    """
    from lfdpipe.ros2.decoded import read_decoded

    path = Path(path)
    if not path.is_file():
        raise InputError(path, "no such file")
    single = {topic: key for topic, key in ((rig.vegetable_topic, "vegetable"), (rig.metrics_topic, "metrics"),
                                            (rig.scenario_topic, "scenario"), (rig.recording_topic, "recording"))
              if topic is not None}
    read = read_decoded(path, [rig.phase_topic, rig.passes_topic, *single])
    first_ns = read.start_ns
    phase_ns: list[int] = []
    labels: list[str] = []
    passes: list[PassEvent] = []
    found: dict[str, tuple[int, Any]] = {}
    for m in read.messages:
        topic, text = m.topic, m.msg.data
        if topic == rig.phase_topic:
            phase_ns.append(m.log_time_ns)
            labels.append(text)
            continue
        try:
            value = json.loads(text)
        except json.JSONDecodeError as exc:
            raise InputError(path, f"topic {topic!r}: not JSON ({exc})") from None
        if topic == rig.passes_topic:
            try:
                passes.append(PassEvent(**{f.name: value[f.name] for f in fields(PassEvent)}))
            except (KeyError, TypeError, ValueError) as exc:
                raise InputError(path, f"topic {topic!r}: not a pass event ({type(exc).__name__}:"
                                       f" {exc})") from None
        elif topic not in found:  # single messages: keep the first
            found[topic] = (m.log_time_ns, value)
    epoch_ns = None
    for topic in (rig.scenario_topic, rig.recording_topic):
        if topic in found:
            epoch_ns = found[topic][0]
            break
    if epoch_ns is None:
        epoch_ns = first_ns if first_ns is not None else (phase_ns[0] if phase_ns else None)
    base = 0 if epoch_ns is None else epoch_ns
    values = {key: found[topic][1] if topic in found else None for topic, key in single.items()}
    values.update({key: None for key in ("vegetable", "metrics", "scenario", "recording") if key not in values})
    return GroundTruth(
        epoch_ns=epoch_ns,
        phase_t=(np.asarray(phase_ns, dtype=np.int64) - base) / NS_PER_S,
        phase=np.asarray(labels, dtype=str),
        passes=tuple(passes),
        **values,
    )
