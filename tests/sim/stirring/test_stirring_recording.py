"""Stirring recordings: the topic contract, the ground truth read back, same seed -> same bytes."""

import json

import numpy as np
import pytest

from lfdpipe.ros2.decoded import read_decoded
from lfdpipe.sim.stirring.demos import simulate_stirring_demos
from lfdpipe.sim.stirring.layout import StirringScenario
from lfdpipe.sim.stirring.recording import (
    STIRRING_TOPICS,
    read_stirring_ground_truth,
    record_stirring_mcap,
)
from lfdpipe.sim.stirring.scene import tcp_offset
from lfdpipe.sim.stirring.teacher import StirTeacherParams, run_stir_teacher

CONTRACT = {
    "/lwr_right/ee_pose": "geometry_msgs/msg/PoseStamped",
    "/lwr_right/ee_wrench": "geometry_msgs/msg/WrenchStamped",
    "/lwr_right/joint_states": "sensor_msgs/msg/JointState",
    "/lwr_left/ee_pose": "geometry_msgs/msg/PoseStamped",
    "/lwr_left/ee_wrench": "geometry_msgs/msg/WrenchStamped",
    "/lwr_left/joint_states": "sensor_msgs/msg/JointState",
    "/tf_static": "tf2_msgs/msg/TFMessage",
    "/optitrack/bowl": "geometry_msgs/msg/PoseStamped",
    "/lfd/phase": "std_msgs/msg/String",
    "/lfd/active_arm": "std_msgs/msg/String",
    "/lfd/scenario": "std_msgs/msg/String",
    "/lfd/metrics": "std_msgs/msg/String",
    "/lfd/recording": "std_msgs/msg/String",
}


def _short_demo(tmp_path, name: str, seed: int = 5):
    sc = StirringScenario(active="left", grasp_heading=-2.0)
    params = StirTeacherParams(n_rounds=1, round_time_s=2.2, tempo=0.85, back_time_s=1.2)
    rng = np.random.default_rng(seed)
    traces, _teacher = run_stir_teacher(sc, params, rng)
    return record_stirring_mcap(tmp_path / name, traces, sc.active, rng, epoch_ns=1_700_000_000_000_000_000), traces


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    return _short_demo(tmp_path_factory.mktemp("stir"), "demo.mcap")


def _channels(path):
    from mcap.reader import make_reader

    with open(path, "rb") as fh:
        summary = make_reader(fh).get_summary()
    counts = summary.statistics.channel_message_counts
    return {c.topic: (summary.schemas[c.schema_id].name, counts[cid]) for cid, c in summary.channels.items()}


def test_a_demo_records_exactly_the_contract_topics(demo):
    path, traces = demo
    channels = _channels(path)
    assert {t: ty for t, (ty, _n) in channels.items()} == CONTRACT
    assert set(CONTRACT) == STIRRING_TOPICS
    for once in ("/tf_static", "/lfd/active_arm", "/lfd/scenario", "/lfd/metrics", "/lfd/recording"):
        assert channels[once][1] == 1, once
    duration = traces["right"].duration_s
    for side in ("right", "left"):
        assert channels[f"/lwr_{side}/ee_pose"][1] == pytest.approx(100 * duration, abs=2)
    msgs = read_decoded(path, ["/tf_static", "/lwr_right/ee_pose", "/lwr_left/ee_wrench", "/optitrack/bowl",
                               "/lwr_left/joint_states"]).messages
    tf = next(m.msg for m in msgs if m.topic == "/tf_static")
    frames = {(t.header.frame_id, t.child_frame_id): t.transform.translation for t in tf.transforms}
    assert set(frames) == {("right_ee", "right_tcp"), ("left_ee", "left_tcp")}
    assert frames[("right_ee", "right_tcp")].z == pytest.approx(tcp_offset("passive")[2])
    assert frames[("left_ee", "left_tcp")].z == pytest.approx(tcp_offset("active")[2])
    first = {m.topic: m.msg for m in reversed(msgs)}
    for topic in ("/lwr_right/ee_pose", "/lwr_left/ee_wrench", "/optitrack/bowl"):
        assert first[topic].header.frame_id == "base"
    assert list(first["/lwr_left/joint_states"].name) == [f"j{k}" for k in range(1, 8)]
    assert abs(first["/optitrack/bowl"].pose.position.z) < 0.002  # the bowl frame is its underside


def test_the_ground_truth_reads_back(demo):
    path, traces = demo
    gt = read_stirring_ground_truth(path)
    assert gt.active_arm == "left"
    assert [s[0] for s in gt.segments()] == ["reach", "stir", "retract"]
    assert gt.metrics == json.loads(json.dumps(traces["left"].metrics.to_dict()))
    assert gt.metrics["active_arm"] == "left" and gt.metrics["rounds_completed"] == 1
    assert gt.scenario["scene"]["active"] == "left" and gt.scenario["teacher"]["n_rounds"] == 1
    assert set(gt.recording["wrench_bias"]) == {"right", "left"}
    assert gt.recording["arms"]["right"]["pose_topic"] == "/lwr_right/ee_pose"
    stir = [s for s in gt.segments() if s[0] == "stir"][0]
    assert stir[2] - stir[1] == pytest.approx(gt.metrics["stir_duration_s"], abs=0.02)


def test_the_same_seed_writes_the_same_bytes(tmp_path, demo):
    again, _traces = _short_demo(tmp_path, "again.mcap")
    other, _traces = _short_demo(tmp_path, "other.mcap", seed=6)
    assert again.read_bytes() == demo[0].read_bytes()
    assert other.read_bytes() != demo[0].read_bytes()


@pytest.mark.slow
def test_simulate_stirring_demos_is_deterministic_whatever_the_worker_count(tmp_path):
    one = simulate_stirring_demos(2, 21, tmp_path / "a")
    two = simulate_stirring_demos(2, 21, tmp_path / "b", jobs=2)
    assert [r.active_arm for r in one] == ["right", "left"]
    for a, b in zip(one, two):
        assert a.path.endswith(f"demo_{a.index:03d}.mcap")
        assert open(a.path, "rb").read() == open(b.path, "rb").read()
    reports = [json.loads((tmp_path / d / "simulation_report.json").read_text()) for d in "ab"]
    for report in reports:
        for entry in report["demos"]:
            entry["path"] = entry["path"].rsplit("/", 1)[1]
    assert reports[0] == reports[1]
    assert read_stirring_ground_truth(one[1].path).active_arm == "left"
