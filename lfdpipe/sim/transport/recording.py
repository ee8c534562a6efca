"""Joint-transport recordings: the topic contract, the recorder (through :mod:`lfdpipe.sim.record`) and the reader.

Topics
------
Sensor streams (the rig model of :mod:`lfdpipe.sim.record`: rates, jitter, latency, F/T noise and bias,
mocap noise and dropouts), one "arm" per table end ``E`` in (``rear``, ``front``):

==========================  ==================================  =============================================
topic                       type                                content
==========================  ==================================  =============================================
``/E/grip_pose``            ``geometry_msgs/msg/PoseStamped``   hand pose of the carrier at end E, ``world``
``/E/grip_wrench``          ``geometry_msgs/msg/WrenchStamped`` wrench the table exerts on that hand, ``world``
                                                                axes, torque about the grip point (untared)
``/mocap/table``            ``geometry_msgs/msg/PoseStamped``   table frame (centre of the top), 120 Hz
``/camera/ball``            ``geometry_msgs/msg/Vector3Stamped`` ball centre seen by the robot's camera, m,
                                                                frame ``table``; stamp = capture, log time =
                                                                arrival (capture + latency); no message while
                                                                the ball is not visible
==========================  ==================================  =============================================

The partner's state is its hand pose and wrench (``/front/*`` when the robot is at the rear).

Ground truth (never read by learning stages): ``/lfd/phase`` (100 Hz, ``std_msgs/msg/String``: the
partner's intention phase, :data:`~lfdpipe.sim.transport.carriers.INTENTION_PHASES`, of the front carrier if
it is a person, else of the rear one), ``/lfd/ball`` (100 Hz, ``Vector3Stamped``, the true ball centre, frame
``table``), ``/lfd/status`` (100 Hz, JSON: every carrier's ``status()``: a person's phase, speed and turn
rate; the robot's FSM state and vision commands), ``/lfd/scenario`` (once: the carriers' kinds, the
intention plans, pushes, world parameters), ``/lfd/outcome`` (JSON, the last message: ``t_fell``,
``ball_kept``), ``/lfd/recording`` (the recorder's provenance).
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from lfdpipe.errors import InputError
from lfdpipe.sim.record import ArmTopics, ExtraStream, GroundTruth, RigConfig, read_ground_truth, record_arms_mcap
from lfdpipe.sim.trace import SimTrace
from lfdpipe.sim.transport.carriers import INTENTION_PHASES
from lfdpipe.sim.transport.world import ENDS, TransportTrace, euler_to_quat

__all__ = ["BALL_TOPIC", "CAMERA_TOPIC", "OUTCOME_TOPIC", "STATUS_TOPIC", "TRANSPORT_ARMS", "TRANSPORT_RIG",
           "TransportGroundTruth", "read_transport_ground_truth", "record_transport_mcap"]

CAMERA_TOPIC = "/camera/ball"
BALL_TOPIC = "/lfd/ball"
STATUS_TOPIC = "/lfd/status"
OUTCOME_TOPIC = "/lfd/outcome"
#: The rig: :class:`RigConfig`'s rates and noise, the table on ``/mocap/table``, frame ``world``, no tools.
TRANSPORT_RIG = replace(RigConfig(), object_topics=(("table", "/mocap/table"),), wrench_frame="base",
                        frame_id="world", tcp_topic=None, joint_topic=None)
TRANSPORT_ARMS: dict[str, ArmTopics] = {
    e: ArmTopics(name=e, pose_topic=f"/{e}/grip_pose", wrench_topic=f"/{e}/grip_wrench", joint_topic=None,
                 ee_frame=f"{e}_grip", tcp_frame=f"{e}_grip")
    for e in ENDS
}


def _sim_trace(trace: TransportTrace, end: str, phase: np.ndarray, scenario: dict[str, Any]) -> SimTrace:
    hand = trace.hand[end]
    quat = np.array([euler_to_quat(h) for h in hand])
    return SimTrace(t=trace.t, ee_pos=hand[:, :3], ee_quat=quat, ee_force=trace.wrench[end][:, :3],
                    ee_torque=trace.wrench[end][:, 3:], objects={"table": (trace.table_pos, trace.table_quat)},
                    phase=phase, phase_labels=INTENTION_PHASES, scenario=scenario, rate_hz=trace.rate_hz)


def _partner_end(trace: TransportTrace) -> str | None:
    for e in ("front", "rear"):
        if trace.kinds[e] == "human" and "phase" in trace.status[e]:
            return e
    return None


def _plain(v: Any) -> Any:
    if isinstance(v, np.generic):
        return v.item()
    return v


def record_transport_mcap(path: str | os.PathLike, trace: TransportTrace, rng: np.random.Generator, *,
                          epoch_ns: int) -> Path:
    """Record one run as ROS 2 MCAP (topics: module docstring). Written atomically; the same trace,
    ``epoch_ns`` and generator state give the same bytes."""
    partner = _partner_end(trace)
    if partner is None:
        phase = np.zeros(trace.t.size, dtype=int)
    else:
        phase = np.array([INTENTION_PHASES.index(str(p)) for p in trace.status[partner]["phase"]], dtype=int)
    scenario = {**trace.scenario, "kinds": dict(trace.kinds), "partner_end": partner}
    arms = [(TRANSPORT_ARMS[e], _sim_trace(trace, e, phase, scenario)) for e in ENDS]
    t0 = float(trace.t[0])
    seen = np.flatnonzero(trace.camera_visible & (trace.camera_arrival_t <= trace.t[-1] + 1e-9))
    lat_ns = np.round((trace.camera_arrival_t - trace.camera_t) * 1e9).astype(np.int64)

    def camera(w, k: int, stamp: int) -> None:  # stamp: the arrival (log) time
        i = seen[k]
        w.write_vector3(CAMERA_TOPIC, stamp - int(lat_ns[i]), trace.camera_ball[i], "table", log_time_ns=stamp)

    def ball(w, k: int, stamp: int) -> None:
        w.write_vector3(BALL_TOPIC, stamp, trace.ball_table[k], "table")

    keys = {e: sorted(trace.status[e]) for e in ENDS}

    def status(w, k: int, stamp: int) -> None:
        doc = {e: {key: _plain(trace.status[e][key][k]) for key in keys[e]} for e in ENDS}
        w.write_string(STATUS_TOPIC, stamp, json.dumps(doc, sort_keys=True))

    def outcome(w, _k: int, stamp: int) -> None:
        w.write_string(OUTCOME_TOPIC, stamp, json.dumps({"t_fell": trace.t_fell, "ball_kept": trace.ball_kept},
                                                        sort_keys=True))

    extra = [ExtraStream(t=trace.camera_arrival_t[seen], write=camera), ExtraStream(t=trace.t, write=ball),
             ExtraStream(t=trace.t, write=status), ExtraStream(t=np.array([float(trace.t[-1])]), write=outcome)]
    del t0
    return record_arms_mcap(path, arms, rng, rig=TRANSPORT_RIG, epoch_ns=epoch_ns, extra=extra)


@dataclass(frozen=True, eq=False)
class TransportGroundTruth:
    """The ``/lfd/*`` topics of a transport recording.

    ``phase_t``/``phase``: the partner's intention phase labels (s since ``epoch_ns``); ``ball_t``/``ball``:
    true ball centre (n, 3), m, table frame; ``status``: one dict per ``/lfd/status`` message (times
    ``status_t``); ``scenario``, ``outcome``: decoded JSON; ``base``: the generic reading.
    """

    epoch_ns: int | None
    phase_t: np.ndarray
    phase: np.ndarray
    ball_t: np.ndarray
    ball: np.ndarray
    status_t: np.ndarray
    status: tuple[dict, ...]
    scenario: dict
    outcome: dict
    base: GroundTruth

    def segments(self) -> list[tuple[str, float, float]]:
        """Runs of equal intention phases ``(label, t_start, t_end)``, s."""
        return self.base.segments()


def read_transport_ground_truth(path: str | os.PathLike) -> TransportGroundTruth:
    """Read the ground truth of a :func:`record_transport_mcap` recording back.

    Raises
    ------
    InputError
        Not a readable recording, or one without ``/lfd/scenario`` or ``/lfd/outcome``.
    """
    from lfdpipe.ros2.decoded import read_decoded

    path = Path(path)
    base = read_ground_truth(path, TRANSPORT_RIG)
    if base.scenario is None:
        raise InputError(path, "not a transport recording: no /lfd/scenario")
    epoch = base.epoch_ns or 0
    ball_t, ball, status_t, status, outcome = [], [], [], [], None
    for m in read_decoded(path, [BALL_TOPIC, STATUS_TOPIC, OUTCOME_TOPIC]).messages:
        if m.topic == BALL_TOPIC:
            ball_t.append(m.log_time_ns)
            v = m.msg.vector
            ball.append((v.x, v.y, v.z))
        elif m.topic == STATUS_TOPIC:
            status_t.append(m.log_time_ns)
            status.append(json.loads(m.msg.data))
        else:
            outcome = json.loads(m.msg.data)
    if outcome is None:
        raise InputError(path, f"not a transport recording: no {OUTCOME_TOPIC}")
    return TransportGroundTruth(epoch_ns=base.epoch_ns, phase_t=base.phase_t, phase=base.phase,
                                ball_t=(np.asarray(ball_t, dtype=np.int64) - epoch) / 1e9,
                                ball=np.asarray(ball, dtype=float).reshape(-1, 3),
                                status_t=(np.asarray(status_t, dtype=np.int64) - epoch) / 1e9, status=tuple(status),
                                scenario=base.scenario, outcome=outcome, base=base)
