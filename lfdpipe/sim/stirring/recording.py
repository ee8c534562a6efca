"""The stirring world's recordings: the fixed topic contract, the recorder and the ground-truth reader.

Topics (the contract the multi-arm ingest reads; do not rename)
---------------------------------------------------------------
Per arm ``A`` in (``right``, ``left``), each with the rig model of :mod:`lfdpipe.sim.record` (rates,
jitter, latency, its own F/T bias and noise):

=========================  ==================================  ===============================
topic                      type                                content
=========================  ==================================  ===============================
``/lwr_A/ee_pose``         ``geometry_msgs/msg/PoseStamped``   flange ``A_ee``, frame ``base``
``/lwr_A/ee_wrench``       ``geometry_msgs/msg/WrenchStamped`` load-compensated wrist wrench,
                                                               frame ``base``, torque about the
                                                               flange
``/lwr_A/joint_states``    ``sensor_msgs/msg/JointState``      ``j1`` .. ``j7``
``/tf_static``             ``tf2_msgs/msg/TFMessage``          once: ``right_ee`` -> ``right_tcp``
                                                               and ``left_ee`` -> ``left_tcp``
``/optitrack/bowl``        ``geometry_msgs/msg/PoseStamped``   bowl frame (underside centre, z up
                                                               its axis), frame ``base``, 120 Hz
=========================  ==================================  ===============================

``base`` is the world frame of :mod:`lfdpipe.sim.stirring.scene` (between the two arm bases), shared
by both arms. The TCP of the active arm is the centre of the spoon's tip sphere, that of the passive
arm its grasp point (:func:`~lfdpipe.sim.stirring.scene.tcp_offset`, identity rotation).

Ground truth (``std_msgs/msg/String``, never read by learning stages): ``/lfd/phase`` (100 Hz:
``reach``, ``stir``, ``retract``), ``/lfd/active_arm`` (once, at the start: ``right`` or ``left``),
``/lfd/scenario`` (once: the drawn setup and teacher as JSON), ``/lfd/metrics`` (the
:class:`~lfdpipe.sim.stirring.process.StirringMetrics` as JSON, the file's last message),
``/lfd/recording`` (once: epoch, rig, the F/T bias per arm, mocap dropouts, the arms' topics).
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from lfdpipe.errors import InputError
from lfdpipe.sim.record import ArmTopics, ExtraStream, GroundTruth, RigConfig, read_ground_truth, record_arms_mcap
from lfdpipe.sim.stirring.layout import SIDES
from lfdpipe.sim.trace import SimTrace

__all__ = ["ACTIVE_ARM_TOPIC", "STIRRING_ARMS", "STIRRING_RIG", "STIRRING_TOPICS", "StirringGroundTruth",
           "read_stirring_ground_truth", "record_stirring_mcap"]

ACTIVE_ARM_TOPIC = "/lfd/active_arm"
#: The rig: :class:`RigConfig`'s rates and noise, the bowl on ``/optitrack/bowl``, the tools on ``/tf_static``.
STIRRING_RIG = replace(RigConfig(), object_topics=(("bowl", "/optitrack/bowl"),), wrench_frame="base")
STIRRING_ARMS: dict[str, ArmTopics] = {
    side: ArmTopics(name=side, pose_topic=f"/lwr_{side}/ee_pose", wrench_topic=f"/lwr_{side}/ee_wrench",
                    joint_topic=f"/lwr_{side}/joint_states", ee_frame=f"{side}_ee", tcp_frame=f"{side}_tcp")
    for side in SIDES
}
#: Every topic of a stirring recording.
STIRRING_TOPICS: frozenset[str] = frozenset(
    [t for a in STIRRING_ARMS.values() for t in (a.pose_topic, a.wrench_topic, a.joint_topic)]
    + ["/tf_static", "/optitrack/bowl", "/lfd/phase", ACTIVE_ARM_TOPIC, "/lfd/scenario", "/lfd/metrics",
       "/lfd/recording"])


def record_stirring_mcap(path: str | os.PathLike, traces: Mapping[str, SimTrace], active: str,
                         rng: np.random.Generator, *, epoch_ns: int) -> Path:
    """Record one stirring demonstration (``traces`` by side, from :meth:`StirringWorld.traces`).

    Written atomically; the same traces, ``epoch_ns`` and generator state give the same bytes.
    """
    if active not in SIDES:
        raise ValueError(f"active must be one of {SIDES}, got {active!r}")
    t0 = float(traces[SIDES[0]].t[0])

    def write(w, _k: int, stamp: int) -> None:
        w.write_string(ACTIVE_ARM_TOPIC, stamp, active)

    return record_arms_mcap(path, [(STIRRING_ARMS[s], traces[s]) for s in SIDES], rng, rig=STIRRING_RIG,
                            epoch_ns=epoch_ns, extra=[ExtraStream(t=np.array([t0]), write=write)])


@dataclass(frozen=True, eq=False)
class StirringGroundTruth:
    """The ``/lfd/*`` topics of a stirring recording.

    Attributes
    ----------
    active_arm : str
        ``right`` or ``left``.
    phase_t, phase
        Label times (s since ``epoch_ns``) and labels, as :class:`~lfdpipe.sim.record.GroundTruth`.
    metrics, scenario, recording : dict
        Decoded JSON.
    base : GroundTruth
        The generic reading (``phase_at``, ``segments``).
    """

    active_arm: str
    epoch_ns: int | None
    phase_t: np.ndarray
    phase: np.ndarray
    metrics: dict
    scenario: dict
    recording: dict
    base: GroundTruth

    def segments(self) -> list[tuple[str, float, float]]:
        """Runs of equal phase labels ``(label, t_start, t_end)``, s."""
        return self.base.segments()


def read_stirring_ground_truth(path: str | os.PathLike) -> StirringGroundTruth:
    """Read the ground truth of a :func:`record_stirring_mcap` recording back.

    Raises
    ------
    InputError
        Not a readable recording, or one without ``/lfd/active_arm``, ``/lfd/metrics`` or ``/lfd/scenario``.
    """
    from lfdpipe.ros2.decoded import read_decoded

    base = read_ground_truth(path, STIRRING_RIG)
    active = [m.msg.data for m in read_decoded(path, [ACTIVE_ARM_TOPIC]).messages]
    if not active or active[0] not in SIDES:
        raise InputError(Path(path), f"{ACTIVE_ARM_TOPIC}: expected one of {SIDES}, got {active[:1]}")
    missing = [k for k in ("metrics", "scenario", "recording") if getattr(base, k) is None]
    if missing:
        raise InputError(Path(path), f"not a stirring recording: no {', '.join('/lfd/' + k for k in missing)}")
    return StirringGroundTruth(active_arm=active[0], epoch_ns=base.epoch_ns, phase_t=base.phase_t,
                               phase=base.phase, metrics=base.metrics, scenario=base.scenario,
                               recording=base.recording, base=base)
