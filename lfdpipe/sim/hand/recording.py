"""Record a hand-world run (:class:`~lfdpipe.sim.hand.world.HandTrace`) as a ROS 2 MCAP file, and read its truth back.

The hand family's recording contract (docs/object-impedance.md, docs/data-contract.md). One file per
demonstration, written through the project's one recorder (:func:`lfdpipe.sim.record.record_mcap`: its
clocks, jitter, latency, motion-capture noise and dropouts, its determinism) with the fingertip sensors
and the ground truth added as :class:`~lfdpipe.sim.record.ExtraStream` s.

Topics (defaults of :class:`HandRig`; every frame is ``palm``, the hand frame = the MuJoCo world: origin at
the palm's centre, z up, the palm fixed)
-----------------------------------------------------------------------------------------------------------

Sensor streams, what :mod:`lfdpipe.hand.ingest` reads:

================================  ====================================  =======  ====================================
topic                             type                                  rate     content
================================  ====================================  =======  ====================================
``/optitrack/object``             ``geometry_msgs/msg/PoseStamped``     240 Hz   object frame (site ``object_frame``),
                                                                                 m; mocap noise, jitter, latency,
                                                                                 dropouts (the recorder's)
``/hand/joint_states``            ``sensor_msgs/msg/JointState``        240 Hz   the 16 joints (``thumb_j0`` …
                                                                                 ``ring_j3``): rad, rad/s, commanded
                                                                                 N·m
``/hand/palm_pose``               ``geometry_msgs/msg/PoseStamped``     10 Hz    the palm (fixed: identity)
``/hand/<finger>/contact_force``  ``geometry_msgs/msg/WrenchStamped``   240 Hz   force the object exerts on the pad,
                                                                                 N (``wrench.force``; ``torque`` 0)
``/hand/<finger>/contact_point``  ``geometry_msgs/msg/Vector3Stamped``  240 Hz   contact point, m; NaN without contact
``/hand/<finger>/contact_normal`` ``geometry_msgs/msg/Vector3Stamped``  240 Hz   unit normal, object → pad; NaN
                                                                                 without contact
================================  ====================================  =======  ====================================

for ``<finger>`` in ``HandRig.fingers`` (thumb, index, middle: the three the experiments use). The message
choice for a fingertip (a SynTouch-like sensor reports a contact point, a normal and a force): the force as a
``WrenchStamped`` (what a force sensor publishes) and the point and normal as two ``Vector3Stamped`` (ROS has
no standard contact message; ``PointStamped`` has no bulk decoder here and carries the same three numbers).
The three messages of a finger share their stamp: the simulation time of the trace sample, no jitter and no
latency (the tactile sensors are read in the hand's control loop). Sensor noise: white Gaussian
``tip_force_noise_n`` per force axis on every sample, ``tip_point_noise_m`` per point axis while in contact;
the normal is noise-free. Contact is "the point is finite".

Ground truth, evaluation only (no learning stage reads it):

==========================  ================================  =================================================
topic                       type                              content
==========================  ================================  =================================================
``/lfd/scenario``           ``std_msgs/msg/String``           JSON, once at the start: ``HandTruth.info`` (the
                                                              object, the task, the gains, the demonstrator's
                                                              parameters and seed)
``/lfd/reference``          ``geometry_msgs/msg/PoseStamped`` x_r per trace sample: the controller's reference
                                                              (``ref_pos``, ``ref_quat``), m
``/lfd/stiffness``          ``std_msgs/msg/String``           JSON per trace sample: ``{"k_trans": [3], "k_rot":
                                                              [3]}``, the commanded diagonal stiffness in the
                                                              reference frame, N/m and N·m/rad
``/lfd/series/<name>``      ``std_msgs/msg/String``           JSON per trace sample: a number or a list, for
                                                              every task series of ``HandTruth.series`` (the
                                                              grasp: the perturbation wrench; the bulb: its angle,
                                                              τ(φ) …)
``/lfd/phase``              ``std_msgs/msg/String``           the phase label (``phases``), 240 Hz
``/lfd/recording``          ``std_msgs/msg/String``           the recorder's provenance
==========================  ================================  =================================================

Determinism: the fingertip noise is drawn first (per finger in order: force (n, 3), then point (n, 3)),
then the recorder's draws; the same trace, truth, rig, ``epoch_ns`` and generator state give the same bytes.
"""

from __future__ import annotations

import json
import math
import os
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from lfdpipe.errors import InputError
from lfdpipe.ros2.names import NS_PER_S
from lfdpipe.rotations import wxyz_to_xyzw, xyzw_to_wxyz
from lfdpipe.sim.record import (ExtraStream, RecordError, RigConfig, RigConfigError, dumps_compact, record_mcap,
                                to_plain)
from lfdpipe.sim.trace import SimTrace

__all__ = ["HAND_RECORDER_VERSION", "HandRig", "HandTruth", "HandTruthRecord", "TruthLogger",
           "read_hand_truth", "record_hand_mcap"]

#: Version of the mapping from (trace, truth, rig, epoch, generator state) to bytes.
HAND_RECORDER_VERSION = 1

_SERIES_NAME = re.compile(r"^[a-z][a-z0-9_]*$")


@dataclass(frozen=True)
class HandRig:
    """Topics, rates and noise of the simulated hand rig.

    Attributes
    ----------
    frame_id : str
        ``header.frame_id`` of every pose, point, normal and force: the palm (= world) frame.
    object_topic, joint_topic, palm_topic : str
    tip_prefix : str
        Fingertip topics are ``<tip_prefix>/<finger>/contact_force|contact_point|contact_normal``.
    fingers : tuple of str
        The fingertips recorded (names of ``HandTrace.finger_names``).
    mocap_hz, joint_hz, palm_hz : float
        Rates of the object pose, the joint states and the palm pose, Hz.
    mocap_pos_noise_m, mocap_rot_noise_deg : float
        Motion-capture noise (the recorder's model), m and degrees RMS.
    mocap_dropouts : (int, int)
        Dropouts per recording (the recorder's; 0.05–0.3 s each).
    jitter : float
        Sample-time jitter of the object pose and joint streams, sample periods.
    latency_s : (float, float)
        Transport latency of those streams, s.
    tip_force_noise_n, tip_point_noise_m : float
        σ of the fingertip force noise (N, every sample) and contact-point noise (m, in contact), per axis.
    compression : str
        MCAP chunk compression.

    Raises
    ------
    RigConfigError
        A negative noise, a rate <= 0, repeated fingertip names or a malformed ``tip_prefix`` (the rest is
        checked by :class:`~lfdpipe.sim.record.RigConfig` when recording).
    """

    frame_id: str = "palm"
    object_topic: str = "/optitrack/object"
    joint_topic: str = "/hand/joint_states"
    palm_topic: str = "/hand/palm_pose"
    tip_prefix: str = "/hand"
    fingers: tuple[str, ...] = ("thumb", "index", "middle")
    mocap_hz: float = 240.0
    joint_hz: float = 240.0
    palm_hz: float = 10.0
    mocap_pos_noise_m: float = 0.0002
    mocap_rot_noise_deg: float = 0.1
    mocap_dropouts: tuple[int, int] = (0, 1)
    jitter: float = 0.02
    latency_s: tuple[float, float] = (0.001, 0.004)
    tip_force_noise_n: float = 0.01
    tip_point_noise_m: float = 0.0002
    compression: str = "zstd"

    def __post_init__(self) -> None:
        for name in ("tip_force_noise_n", "tip_point_noise_m", "mocap_pos_noise_m", "mocap_rot_noise_deg"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise RigConfigError(f"HandRig.{name}: expected a finite number >= 0, got {v!r}")
        for name in ("mocap_hz", "joint_hz", "palm_hz"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise RigConfigError(f"HandRig.{name}: expected a rate > 0 Hz, got {v!r}")
        if not self.fingers or len(set(self.fingers)) != len(self.fingers):
            raise RigConfigError(f"HandRig.fingers: expected distinct fingertip names, got {self.fingers!r}")
        if not re.fullmatch(r"(/[A-Za-z_][A-Za-z0-9_]*)+", self.tip_prefix):
            raise RigConfigError(f"HandRig.tip_prefix: expected a ROS 2 topic prefix such as '/hand', "
                                 f"got {self.tip_prefix!r}")

    def tip_topic(self, finger: str, what: str) -> str:
        """``<tip_prefix>/<finger>/contact_<what>``, ``what`` in force, point, normal."""
        return f"{self.tip_prefix}/{finger}/contact_{what}"

    def rig_config(self, joint_names: Sequence[str]) -> RigConfig:
        """The :class:`~lfdpipe.sim.record.RigConfig` of the recorder's part (palm, joints, object, truth)."""
        return RigConfig(pose_hz=self.palm_hz, joint_hz=self.joint_hz, mocap_hz=self.mocap_hz, phase_hz=self.mocap_hz,
                         jitter=self.jitter, latency_s=self.latency_s, mocap_pos_noise_m=self.mocap_pos_noise_m,
                         mocap_rot_noise_deg=self.mocap_rot_noise_deg, mocap_dropouts=self.mocap_dropouts,
                         frame_id=self.frame_id, joint_names=tuple(joint_names), ee_pose_topic=self.palm_topic,
                         tcp_topic=None, wrench_topic=None, joint_topic=self.joint_topic,
                         object_topics=(("object", self.object_topic),), compression=self.compression)

    def to_dict(self) -> dict[str, Any]:
        return to_plain({k: getattr(self, k) for k in self.__dataclass_fields__})


@dataclass(frozen=True, eq=False)
class HandTruth:
    """Ground truth of a hand-world run, sampled at the trace's times (what goes on ``/lfd/*``).

    Attributes
    ----------
    k_trans : ndarray, shape (n, 3)
        Commanded translational stiffness along the reference frame's axes, N/m.
    k_rot : ndarray, shape (n, 3)
        Commanded rotational stiffness about them, N·m/rad.
    ref_pos : ndarray, shape (n, 3)
        Reference position x_r of the virtual frame, palm frame, m.
    ref_quat : ndarray, shape (n, 4)
        Reference orientation (w, x, y, z).
    series : Mapping[str, ndarray]
        Task series, name (lower-case letters, digits, ``_``) → shape (n,) or (n, m); NaN allowed.
    info : Mapping[str, Any]
        JSON-able scenario: object, task, gains, demonstrator parameters, seed.
    """

    k_trans: np.ndarray
    k_rot: np.ndarray
    ref_pos: np.ndarray
    ref_quat: np.ndarray
    series: Mapping[str, np.ndarray] = field(default_factory=dict)
    info: Mapping[str, Any] = field(default_factory=dict)

    def check(self, n: int, source: Path | None = None) -> None:
        """Raise :class:`RecordError` unless every array has ``n`` rows and the right width."""
        for name, width in (("k_trans", 3), ("k_rot", 3), ("ref_pos", 3), ("ref_quat", 4)):
            a = np.asarray(getattr(self, name))
            if a.shape != (n, width):
                raise RecordError(source, f"HandTruth.{name}: expected shape ({n}, {width}), got {a.shape}")
        for name, a in self.series.items():
            if not _SERIES_NAME.match(name):
                raise RecordError(source, f"HandTruth.series: name {name!r} is not lower-case letters, digits, '_'")
            a = np.asarray(a, dtype=float)
            if a.ndim not in (1, 2) or a.shape[0] != n:
                raise RecordError(source, f"HandTruth.series[{name!r}]: expected shape ({n},) or ({n}, m), "
                                          f"got {a.shape}")


class TruthLogger:
    """A controller wrapper that samples the ground truth at the world's trace samples.

    ``TruthLogger(controller, series=fn)`` is called by :meth:`HandWorld.step` like the controller; at every
    step the world samples (``world.step_count % world.trace_every == 0``) it records the controller's
    ``gains.k_trans``, ``gains.k_rot``, ``ref_pos``, ``ref_quat`` and ``series(world)`` (a mapping name →
    value), so :meth:`truth` lines up with :meth:`HandWorld.trace` row by row. Use it for every step of the
    run whose trace is recorded (a different controller may be wrapped later with :meth:`wrap`); other
    attributes are the wrapped controller's, so ``world.close_grasp(logger)`` works.
    """

    def __init__(self, controller, series=None):
        self.controller = controller
        self.series_fn = series
        self._rows: dict[str, list] = {"k_trans": [], "k_rot": [], "ref_pos": [], "ref_quat": []}
        self._series: dict[str, list] = {}

    def __getattr__(self, name: str):
        # the wrapped controller's API (``contact_points``, ``set_grasp`` …, what ``close_grasp`` calls)
        if name in ("controller", "series_fn", "_rows", "_series"):
            raise AttributeError(name)
        return getattr(self.controller, name)

    def wrap(self, controller) -> TruthLogger:
        """Log with ``controller`` from now on (same rows)."""
        self.controller = controller
        return self

    def __call__(self, world) -> np.ndarray:
        tau = self.controller(world)
        if world.step_count % world.trace_every == 0:
            c, r = self.controller, self._rows
            gains = getattr(c, "gains", None)
            r["k_trans"].append(np.asarray(gains.k_trans if gains is not None else (np.nan,) * 3, dtype=float))
            r["k_rot"].append(np.asarray(gains.k_rot if gains is not None else (np.nan,) * 3, dtype=float))
            r["ref_pos"].append(np.asarray(getattr(c, "ref_pos", np.full(3, np.nan)), dtype=float).copy())
            r["ref_quat"].append(np.asarray(getattr(c, "ref_quat", np.full(4, np.nan)), dtype=float).copy())
            if self.series_fn is not None:
                for k, v in self.series_fn(world).items():
                    self._series.setdefault(k, []).append(np.asarray(v, dtype=float).copy())
        return tau

    def catch_up(self, world) -> int:
        """Append NaN rows (stiffness, reference, every series) until there is one per trace sample of ``world``.

        For steps the world ran with another controller (e.g. :meth:`HandWorld.open_to_pregrasp`, a joint-space
        move with no object-level impedance): the truth says "none" there. Returns the rows added.
        """
        r = self._rows
        added = 0
        while len(r["k_trans"]) < world.samples:
            for k, w in (("k_trans", 3), ("k_rot", 3), ("ref_pos", 3), ("ref_quat", 4)):
                r[k].append(np.full(w, np.nan))
            for v in self._series.values():
                v.append(np.full_like(v[-1], np.nan))
            added += 1
        return added

    def truth(self, info: Mapping[str, Any] | None = None) -> HandTruth:
        """The rows so far as a :class:`HandTruth`."""
        r = self._rows
        return HandTruth(k_trans=np.array(r["k_trans"]).reshape(-1, 3), k_rot=np.array(r["k_rot"]).reshape(-1, 3),
                         ref_pos=np.array(r["ref_pos"]).reshape(-1, 3), ref_quat=np.array(r["ref_quat"]).reshape(-1, 4),
                         series={k: np.array(v) for k, v in self._series.items()}, info=dict(info or {}))


def _sim_trace(trace, truth: HandTruth, phases: tuple[tuple[str, ...], np.ndarray] | None) -> SimTrace:
    n = trace.t.shape[0]
    labels, phase = phases if phases is not None else (("hold",), np.zeros(n, dtype=int))
    return SimTrace(
        t=np.asarray(trace.t, dtype=float),
        ee_pos=np.zeros((n, 3)), ee_quat=np.tile([1.0, 0.0, 0.0, 0.0], (n, 1)),
        ee_force=np.zeros((n, 3)), ee_torque=np.zeros((n, 3)),
        objects={"object": (trace.object_pos, trace.object_quat)},
        phase=np.asarray(phase, dtype=int), phase_labels=tuple(labels),
        joint_pos=trace.joint_pos, joint_vel=trace.joint_vel, joint_torque=trace.joint_torque,
        scenario=to_plain(dict(truth.info)), rate_hz=float(trace.rate_hz))


def record_hand_mcap(path: str | os.PathLike, trace, truth: HandTruth, rng: np.random.Generator, *,
                     rig: HandRig = HandRig(), epoch_ns: int,
                     phases: tuple[tuple[str, ...], np.ndarray] | None = None) -> Path:
    """Write one hand-world run as a ROS 2 MCAP file (module docstring: topics, noise, determinism).

    Parameters
    ----------
    path : str or PathLike
        Output ``.mcap``; written atomically (the recorder's temporary file and ``os.replace``).
    trace : HandTrace
        The run (palm frame, m, rad, N; quaternions w, x, y, z).
    truth : HandTruth
        Its ground truth at the trace's times (:class:`TruthLogger`).
    rng : numpy.random.Generator
        Every noise draw.
    rig : HandRig
    epoch_ns : int
        Absolute time of simulation time 0, ns.
    phases : (labels, indices), optional
        Phase names and the index per trace sample, shape (n,) (``/lfd/phase``); default one phase ``hold``.

    Raises
    ------
    RecordError
        Truth arrays not matching the trace, an unknown finger, a bad series name.
    """
    path = Path(path)
    n = trace.t.shape[0]
    truth.check(n, path)
    fingers = list(trace.finger_names)
    for f in rig.fingers:
        if f not in fingers:
            raise RecordError(path, f"HandRig.fingers: {f!r} is not a finger of the trace ({fingers})")
    t = np.asarray(trace.t, dtype=float)
    extra: list[ExtraStream] = []
    frame = rig.frame_id
    for f in rig.fingers:
        k = fingers.index(f)
        contact = np.asarray(trace.tip_contact[:, k], dtype=bool)
        normal = np.asarray(trace.tip_normal[:, k], dtype=float)
        force = normal * np.asarray(trace.tip_normal_force[:, k], dtype=float)[:, None]
        force = np.where(contact[:, None], force + np.asarray(trace.tip_tangential_force[:, k]), 0.0)
        force = force + rng.normal(0.0, rig.tip_force_noise_n, (n, 3))
        point = np.asarray(trace.tip_point[:, k], dtype=float) + rng.normal(0.0, rig.tip_point_noise_m, (n, 3))
        point = np.where(contact[:, None], point, np.nan)
        normal = np.where(contact[:, None], normal, np.nan)
        extra.append(_vector_stream(t, rig.tip_topic(f, "force"), force, frame, wrench=True))
        extra.append(_vector_stream(t, rig.tip_topic(f, "point"), point, frame))
        extra.append(_vector_stream(t, rig.tip_topic(f, "normal"), normal, frame))
    ref_xyzw = wxyz_to_xyzw(np.asarray(truth.ref_quat, dtype=float))
    ref_pos = np.asarray(truth.ref_pos, dtype=float)
    extra.append(ExtraStream(t, lambda w, i, s: w.write_pose("/lfd/reference", s, ref_pos[i], ref_xyzw[i], frame)))
    kt, kr = np.asarray(truth.k_trans, dtype=float), np.asarray(truth.k_rot, dtype=float)
    extra.append(ExtraStream(t, lambda w, i, s: w.write_string(
        "/lfd/stiffness", s, dumps_compact({"k_trans": kt[i], "k_rot": kr[i]}))))
    for name in sorted(truth.series):
        values = np.asarray(truth.series[name], dtype=float)
        extra.append(ExtraStream(t, lambda w, i, s, v=values, topic=f"/lfd/series/{name}":
                                 w.write_string(topic, s, _series_json(v[i]))))
    sim = _sim_trace(trace, truth, phases)
    return record_mcap(path, sim, rng, rig=rig.rig_config(trace.joint_names), epoch_ns=epoch_ns, extra=extra)


def _series_json(value: np.ndarray) -> str:
    """A series value as JSON: a number or a list; NaN as ``null``."""
    v = np.asarray(value, dtype=float)
    return json.dumps(to_plain(v.tolist() if v.ndim else float(v)), separators=(",", ":"), allow_nan=False)


def _vector_stream(t: np.ndarray, topic: str, values: np.ndarray, frame: str, wrench: bool = False) -> ExtraStream:
    if wrench:
        zero = (0.0, 0.0, 0.0)
        return ExtraStream(t, lambda w, i, s: w.write_wrench(topic, s, values[i], zero, frame))
    return ExtraStream(t, lambda w, i, s: w.write_vector3(topic, s, values[i], frame))


# ---------------------------------------------------------------------------
# the truth, read back


@dataclass(frozen=True, eq=False)
class HandTruthRecord:
    """The ground-truth topics of one hand recording (for evaluation only).

    Attributes
    ----------
    t : ndarray, shape (n,)
        s, simulation time = the ingested demo's clock (its ``t = 0`` is the first object-pose stamp, which the
        recorder puts at simulation time 0).
    k_trans, k_rot : ndarray, shape (n, 3)
        N/m, N·m/rad (reference-frame axes).
    ref_pos : ndarray, shape (n, 3)
        m, palm frame.
    ref_quat : ndarray, shape (n, 4)
        (w, x, y, z).
    series : dict of str to ndarray
        ``/lfd/series/<name>``, shape (n,) or (n, m); ``null`` read as NaN.
    info : dict
        ``/lfd/scenario``.
    """

    t: np.ndarray
    k_trans: np.ndarray
    k_rot: np.ndarray
    ref_pos: np.ndarray
    ref_quat: np.ndarray
    series: dict[str, np.ndarray]
    info: dict[str, Any]


def read_hand_truth(path: str | os.PathLike) -> HandTruthRecord:
    """Read the ``/lfd/*`` ground truth of a :func:`record_hand_mcap` recording.

    Raises
    ------
    InputError
        Not a readable recording, a missing ``/lfd/scenario`` or ``/lfd/stiffness``, or a message that is
        not the documented JSON (naming the file and topic).
    """
    from lfdpipe.ros2.decoded import read_decoded
    from lfdpipe.ros2.scan import scan_mcap

    path = Path(path)
    if not path.is_file():
        raise InputError(path, "no such file")
    scan = scan_mcap(path, set())
    series_topics = sorted(t for t in scan.types if t.startswith("/lfd/series/"))
    read = read_decoded(path, ["/lfd/scenario", "/lfd/reference", "/lfd/stiffness", *series_topics])
    info = None
    epoch = None
    ref_t, ref_pos, ref_q, stiff_t, kt, kr = [], [], [], [], [], []
    series: dict[str, list] = {t: [] for t in series_topics}
    for m in read.messages:
        if m.topic == "/lfd/scenario":
            if info is None:
                info, epoch = _json(path, m.topic, m.msg.data), m.log_time_ns
        elif m.topic == "/lfd/reference":
            st = m.msg.header.stamp
            ref_t.append(st.sec * NS_PER_S + st.nanosec)
            p, q = m.msg.pose.position, m.msg.pose.orientation
            ref_pos.append((p.x, p.y, p.z))
            ref_q.append((q.x, q.y, q.z, q.w))
        elif m.topic == "/lfd/stiffness":
            d = _json(path, m.topic, m.msg.data)
            try:
                kt.append([np.nan if v is None else float(v) for v in d["k_trans"]])
                kr.append([np.nan if v is None else float(v) for v in d["k_rot"]])
            except (KeyError, TypeError, ValueError):
                raise InputError(path, f"topic '/lfd/stiffness': expected {{'k_trans': [3], 'k_rot': [3]}}, "
                                       f"got {m.msg.data[:80]!r}") from None
            stiff_t.append(m.log_time_ns)
        else:
            v = _json(path, m.topic, m.msg.data)
            series[m.topic].append(np.nan if v is None else [np.nan if x is None else x for x in v]
                                   if isinstance(v, list) else v)
    if info is None or epoch is None:
        raise InputError(path, "topic '/lfd/scenario': missing (not a hand-world recording?)")
    if not kt:
        raise InputError(path, "topic '/lfd/stiffness': missing (not a hand-world recording?)")
    n = len(kt)
    if len(ref_pos) != n or any(len(v) != n for v in series.values()):
        raise InputError(path, f"/lfd/*: the truth topics have different lengths ({n} stiffness, {len(ref_pos)} "
                               f"reference, {[len(v) for v in series.values()]} series)")
    try:
        arr = {t.removeprefix("/lfd/series/"): np.asarray(v, dtype=float) for t, v in series.items()}
    except ValueError:
        raise InputError(path, "/lfd/series/*: expected numbers or equal-length lists") from None
    return HandTruthRecord(
        t=(np.asarray(stiff_t, dtype=np.int64) - epoch) / NS_PER_S,
        k_trans=np.asarray(kt, dtype=float).reshape(n, 3), k_rot=np.asarray(kr, dtype=float).reshape(n, 3),
        ref_pos=np.asarray(ref_pos, dtype=float).reshape(n, 3),
        ref_quat=xyzw_to_wxyz(np.asarray(ref_q, dtype=float).reshape(n, 4)),
        series=arr, info=info)


def _json(path: Path, topic: str, text: str) -> Any:
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(path, f"topic {topic!r}: not JSON ({exc})") from None

