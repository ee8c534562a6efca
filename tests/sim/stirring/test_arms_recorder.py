"""record_arms_mcap, the per-arm layer under record_mcap, on hand-made traces (no simulation)."""

import dataclasses
import json

import numpy as np
import pytest

from lfdpipe.ros2.decoded import read_decoded
from lfdpipe.sim.record import ArmTopics, RecordError, RigConfig, RigConfigError, record_arms_mcap, record_mcap
from lfdpipe.sim.trace import SimTrace

EPOCH = 1_700_000_000_000_000_000
RIG = dataclasses.replace(RigConfig(), object_topics=(("bowl", "/optitrack/bowl"),))
ARMS = [ArmTopics("right", "/r/pose", "/r/wrench", "/r/joints", "right_ee", "right_tcp"),
        ArmTopics("left", "/l/pose", "/l/wrench", "/l/joints", "left_ee", "left_tcp")]


def _trace(offset: float, duration: float = 2.0, rate: float = 500.0) -> SimTrace:
    t = np.arange(round(duration * rate) + 1) / rate
    n = t.size
    quat = np.tile([0.0, 1.0, 0.0, 0.0], (n, 1))
    pos = np.column_stack([0.5 + 0.01 * t, np.full(n, offset), np.full(n, 0.4)])
    force = np.column_stack([np.sin(t), np.cos(t), np.zeros(n)]) * (1 + offset)
    joints = np.tile(np.linspace(-0.5, 0.5, 7), (n, 1)) + offset
    bowl = (np.tile([0.46, 0.0, 0.0], (n, 1)), np.tile([1.0, 0.0, 0.0, 0.0], (n, 1)))
    return SimTrace(t=t, ee_pos=pos, ee_quat=quat, ee_force=force, ee_torque=0.1 * force, joint_pos=joints,
                    joint_vel=np.zeros((n, 7)), joint_torque=np.ones((n, 7)), objects={"bowl": bowl},
                    phase=(t > 1.0).astype(int), phase_labels=("a", "b"), scenario={"k": 1}, rate_hz=rate,
                    tcp_offset_m=(0.0, 0.0, 0.1 + offset))


def test_two_arms_get_their_own_streams_and_one_tool_message(tmp_path):
    path = record_arms_mcap(tmp_path / "x.mcap", [(ARMS[0], _trace(-0.3)), (ARMS[1], _trace(0.3))],
                            np.random.default_rng(1), rig=RIG, epoch_ns=EPOCH)
    msgs = read_decoded(path, ["/r/pose", "/l/pose", "/l/wrench", "/r/joints", "/tf_static", "/lfd/recording"]).messages
    by = {}
    for m in msgs:
        by.setdefault(m.topic, []).append(m.msg)
    assert len(by["/r/pose"]) == len(by["/l/pose"]) == 201
    assert by["/r/pose"][0].pose.position.y == pytest.approx(-0.3) and by["/l/pose"][0].pose.position.y == pytest.approx(0.3)
    assert by["/l/wrench"][0].header.frame_id == "base"
    (tf,) = by["/tf_static"]
    assert [(t.header.frame_id, t.child_frame_id, round(t.transform.translation.z, 6)) for t in tf.transforms] == [
        ("right_ee", "right_tcp", -0.2), ("left_ee", "left_tcp", 0.4)]
    rec = json.loads(by["/lfd/recording"][0].data)
    assert set(rec["wrench_bias"]) == {"right", "left"} and rec["arms"]["left"]["pose_topic"] == "/l/pose"
    again = record_arms_mcap(tmp_path / "y.mcap", [(ARMS[0], _trace(-0.3)), (ARMS[1], _trace(0.3))],
                             np.random.default_rng(1), rig=RIG, epoch_ns=EPOCH)
    assert again.read_bytes() == path.read_bytes()


def test_one_arm_through_the_arm_layer_is_the_single_arm_recording(tmp_path):
    """record_mcap goes through the same per-arm code and keeps the single-arm topics and frames."""
    trace = _trace(0.0)
    single = record_mcap(tmp_path / "s.mcap", trace, np.random.default_rng(2), rig=RIG, epoch_ns=EPOCH)
    msgs = read_decoded(single, ["/lwr/ee_pose", "/tf_static"]).messages
    tf = next(m.msg for m in msgs if m.topic == "/tf_static")
    assert [(t.header.frame_id, t.child_frame_id) for t in tf.transforms] == [("ee", "tcp")]
    assert sum(m.topic == "/lwr/ee_pose" for m in msgs) == 201


def test_bad_arm_sets_are_refused(tmp_path):
    good = _trace(0.0)
    with pytest.raises(RecordError, match="no arm"):
        record_arms_mcap(tmp_path / "a.mcap", [], np.random.default_rng(0), rig=RIG, epoch_ns=EPOCH)
    with pytest.raises(RecordError, match="duplicate arm names"):
        record_arms_mcap(tmp_path / "a.mcap", [(ARMS[0], good), (dataclasses.replace(ARMS[1], name="right"), good)],
                         np.random.default_rng(0), rig=RIG, epoch_ns=EPOCH)
    with pytest.raises(RecordError, match="repeat or clash"):
        record_arms_mcap(tmp_path / "a.mcap", [(ARMS[0], good), (dataclasses.replace(ARMS[1], pose_topic="/r/pose"), good)],
                         np.random.default_rng(0), rig=RIG, epoch_ns=EPOCH)
    with pytest.raises(RecordError, match="differs"):
        record_arms_mcap(tmp_path / "a.mcap", [(ARMS[0], good), (ARMS[1], _trace(0.0, duration=1.0))],
                         np.random.default_rng(0), rig=RIG, epoch_ns=EPOCH)
    with pytest.raises(RigConfigError):
        ArmTopics("x", "no-slash", None, None, "x_ee", "x_tcp")
    assert not (tmp_path / "a.mcap").exists()
