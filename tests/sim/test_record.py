"""Recording a SimTrace as a lab-rig MCAP: ingestible unchanged, noisy as documented, deterministic,
ground truth on separate topics that round-trip."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation, Slerp

from lfdpipe.config import load_config
from lfdpipe.ingest import ingest_file
from lfdpipe.rotations import rotation_from_wxyz, rotation_to_wxyz
from lfdpipe.sim.record import (
    GroundTruth,
    RecordError,
    RigConfig,
    RigConfigError,
    read_ground_truth,
    record_mcap,
)
from lfdpipe.sim.trace import PHASE_LABELS, PassEvent, RunMetrics, SimTrace

PIPELINE = Path(__file__).resolve().parents[2] / "pipelines" / "grating.toml"
EPOCH_NS = 1_760_000_000_000_000_000
HOME = np.array([0.0, -0.349066, 0.0, 1.221730, 0.0, -1.570796, 0.0])
DEFAULT_SCENE = {  # dataclasses.asdict(Scenario()), written out so this file needs no MuJoCo model
    "grater_position": [0.55, -0.10, 0.12], "grater_yaw": math.pi / 2,
    "grater_inclination": math.radians(45.0), "bowl_position": [0.40, -0.40, 0.07],
    "bowl_yaw": 0.0, "vegetable": "carrot", "vegetable_length": 0.15, "vegetable_radius": 0.0125,
    "q_init": None,
}


def make_trace(duration_s: float = 4.0, rate_hz: float = 500.0, joint_amplitude: float = 0.3) -> SimTrace:
    """A hand-made trace: smooth EE motion, a moving bowl, a static grater, three phases, two passes."""
    t = np.arange(round(duration_s * rate_hz) + 1) / rate_hz
    s = t / duration_s
    ee_pos = np.column_stack([0.5 + 0.05 * np.sin(2 * np.pi * s), -0.1 * s, 0.6 - 0.1 * np.sin(np.pi * s)])
    down = Rotation.from_euler("x", np.pi)
    ee_rot = down * Rotation.from_euler("z", 0.6 * np.sin(np.pi * s)[:, None])
    ee_quat = rotation_to_wxyz(ee_rot)
    grate = (t >= 1.5) & (t < 3.0)
    press = np.where(grate, np.sin(np.pi * (t - 1.5) / 1.5) ** 2, 0.0)
    ee_force = np.column_stack([2.0 * press, -1.0 * press, 10.0 * press])
    ee_torque = np.column_stack([0.1 * press, 0.05 * np.sin(3 * t), np.zeros_like(t)])
    wave = np.sin(2 * np.pi * s[:, None] * np.arange(1, 8)[None] / 4.0)
    joint_pos = HOME + joint_amplitude * wave
    joint_vel = np.gradient(joint_pos, t, axis=0)
    joint_torque = 5.0 * np.cos(t)[:, None] * np.ones(7)
    grater_q = Rotation.from_euler("zy", [math.pi / 2, math.radians(45.0)])
    objects = {
        "grater": (np.tile([0.55, -0.10, 0.12], (t.size, 1)), np.tile(rotation_to_wxyz(grater_q), (t.size, 1))),
        "bowl": (np.column_stack([0.40 + 0.02 * s, -0.40 + 0.01 * np.sin(np.pi * s), np.full_like(t, 0.07)]),
                 rotation_to_wxyz(Rotation.from_euler("z", 0.3 * s[:, None]))),
    }
    phase = np.where(t < 1.5, 0, np.where(t < 3.0, 1, 2))
    passes = (
        PassEvent(0, 1.6, 2.2, "success", 0.93, 1.25, 11.2),
        PassEvent(1, 2.3, 2.9, "contact_lost", 0.41, 0.375, 8.7),
    )
    metrics = RunMetrics(w_init_g=69.5, grated_g=1.625, w_fin_g=67.875, h_init_m=0.15, h_fin_m=0.1465,
                         n_passes=2, successful_passes=1)
    return SimTrace(t=t, ee_pos=ee_pos, ee_quat=ee_quat, ee_force=ee_force, ee_torque=ee_torque,
                    joint_pos=joint_pos, joint_vel=joint_vel, joint_torque=joint_torque, objects=objects,
                    phase=phase, passes=passes, metrics=metrics,
                    vegetable={"type": "carrot", "length_m": 0.15, "radius_m": 0.0125, "mass_g": 69.5},
                    scenario={"scene": DEFAULT_SCENE, "teacher": {"force_n": 10.0, "seed": 3}},
                    rate_hz=rate_hz, tcp_offset_m=(0.0, 0.0, 0.2))


def record(path: Path, seed: int = 1, trace: SimTrace | None = None, **kwargs) -> Path:
    return record_mcap(path, trace or make_trace(), np.random.default_rng(seed), epoch_ns=EPOCH_NS, **kwargs)


def read_messages(path: Path):
    from mcap.reader import make_reader

    with open(path, "rb") as fh:
        reader = make_reader(fh)
        return [(c.topic, m.log_time, m.data) for _s, c, m in reader.iter_messages(log_time_order=False)]


def read_decoded(path: Path, topic: str):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    with open(path, "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        return [(m.log_time, msg) for _s, _c, m, msg in reader.iter_decoded_messages(topics=[topic])]


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    trace = make_trace()
    path = record(tmp_path_factory.mktemp("rec") / "demo_00.mcap", seed=11, trace=trace)
    cfg = load_config(PIPELINE)
    return trace, path, ingest_file(path, cfg.ingest), read_ground_truth(path)


def _at(trace_t, x, t):
    return np.column_stack([np.interp(t, trace_t, x[:, j]) for j in range(x.shape[1])])


def _angle(q1, q2):
    return (rotation_from_wxyz(q1).inv() * rotation_from_wxyz(q2)).magnitude()


# ----------------------------------------------------------------- ingest --

def test_ingests_with_the_pipeline_file_unchanged_and_ee_pose_matches(recorded):
    trace, _path, demo, _gt = recorded
    assert demo.object_names == ("grater", "bowl")
    assert demo.duration_s == pytest.approx(trace.duration_s, abs=0.011)
    assert demo.meta["t0_s"] == pytest.approx(EPOCH_NS / 1e9)
    streams = demo.meta["streams"]
    assert streams["ee_pose"]["rate_hz"] == pytest.approx(100.0, rel=0.01)
    assert streams["ee_wrench"]["rate_hz"] == pytest.approx(100.0, rel=0.01)
    assert streams["grater"]["rate_hz"] == pytest.approx(120.0, rel=0.01)
    # pose is noise-free: only the resampling of jittered samples separates it from the trace
    assert np.abs(demo.ee_pos - _at(trace.t, trace.ee_pos, demo.t)).max() < 2e-4
    truth_q = rotation_to_wxyz(Slerp(trace.t, rotation_from_wxyz(trace.ee_quat))(demo.t))
    assert _angle(demo.ee_quat, truth_q).max() < 1e-3
    # the mounted tool's centre point, published once on /tf_static, exactly
    assert demo.meta["tcp"]["offset_m"] == list(trace.tcp_offset_m)


def test_wrench_is_truth_plus_bias_plus_documented_noise(recorded):
    trace, _path, demo, gt = recorded
    rig = RigConfig()
    bias = gt.recording["wrench_bias"]
    for got, x, b, sigma in ((demo.ee_force, trace.ee_force, bias["force_n"], rig.force_noise_n),
                             (demo.ee_torque, trace.ee_torque, bias["torque_nm"], rig.torque_noise_nm)):
        err = got - _at(trace.t, x, demo.t)
        n = err.shape[0]
        assert np.abs(err - b).max() < 6 * sigma
        assert np.abs(err.mean(axis=0) - b).max() < 5 * sigma / np.sqrt(n) + 0.01 * sigma
        # linear resampling of white noise at jittered times barely changes its spread
        assert err.std(axis=0) == pytest.approx(np.full(3, sigma), rel=0.25)
    assert np.abs(bias["force_n"]).max() < 5 * rig.force_bias_n


def test_mocap_noise_and_dropouts_filled_and_counted(recorded):
    trace, _path, demo, gt = recorded
    rig = RigConfig()
    dropouts = gt.recording["mocap_dropouts_s"]
    for name in ("grater", "bowl"):
        track = demo.objects[name]
        truth_p = _at(trace.t, trace.objects[name][0], demo.t)
        err = track.pos - truth_p
        assert np.abs(err).max() < 6 * rig.mocap_pos_noise_m
        assert 0.1e-3 < err.std() < 0.35e-3  # 0.3 mm raw, ≈ 0.2 mm after the 40 Hz anti-aliasing filter
        truth_q = rotation_to_wxyz(Slerp(trace.t, rotation_from_wxyz(trace.objects[name][1]))(demo.t))
        angle = np.degrees(_angle(track.quat, truth_q))
        assert angle.max() < 4 * rig.mocap_rot_noise_deg
        assert 0.3 * rig.mocap_rot_noise_deg < np.sqrt((angle**2).mean()) < 1.2 * rig.mocap_rot_noise_deg
        stats = demo.meta["streams"][name]
        gaps = dropouts[name]
        assert 0 <= len(gaps) <= 2 and stats["gaps_filled"] == len(gaps)
        for a, b in gaps:
            assert 0.05 <= b - a <= 0.3 and 0.5 <= a and b <= trace.duration_s - 0.5
        if gaps:
            assert stats["longest_gap_s"] == pytest.approx(max(b - a for a, b in gaps), abs=2.5 / 120)
    assert demo.meta["streams"]["ee_pose"]["gaps_filled"] == 0


def test_dropout_counts_cover_the_configured_range(tmp_path):
    seen = set()
    for seed in range(12):
        gt = read_ground_truth(record(tmp_path / f"d{seed}.mcap", seed=seed, trace=make_trace(2.0, 200.0)))
        seen |= {len(v) for v in gt.recording["mocap_dropouts_s"].values()}
    assert seen == {0, 1, 2}


def test_wrench_in_the_flange_frame_ingests_to_the_same_base_frame_force(tmp_path):
    trace = make_trace()
    path = record(tmp_path / "ee.mcap", trace=trace, rig=RigConfig(wrench_frame="ee"))
    frames = {msg.header.frame_id for _t, msg in read_decoded(path, "/lwr/ee_wrench")}
    assert frames == {"ee"}
    cfg = load_config(PIPELINE).ingest
    cfg = dataclasses.replace(cfg, ee=dataclasses.replace(cfg.ee, wrench_frame="ee"))
    demo = ingest_file(path, cfg)
    err = demo.ee_force - _at(trace.t, trace.ee_force, demo.t)
    assert np.abs(err).max() < 1.0  # bias (sensor frame) + noise, rotated into the base frame


# --------------------------------------------------------- file contract --

def test_clocks_order_types_and_joint_states(recorded):
    trace, path, _demo, _gt = recorded
    messages = read_messages(path)
    logs = [m[1] for m in messages]
    assert logs == sorted(logs)  # written in log-time order
    topics = {m[0] for m in messages}
    assert topics == {"/lwr/ee_pose", "/lwr/ee_wrench", "/lwr/joint_states", "/optitrack/grater",
                      "/optitrack/bowl", "/lfd/phase", "/lfd/passes", "/lfd/vegetable", "/lfd/metrics",
                      "/lfd/scenario", "/lfd/recording", "/tf_static"}
    assert messages[-1][0] == "/lfd/metrics"
    poses = read_decoded(path, "/lwr/ee_pose")
    assert len(poses) == int(trace.duration_s * 100) + 1
    stamps = np.array([m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for _l, m in poses])
    latency = np.array([log for log, _m in poses]) - stamps
    assert latency.min() >= 1_000_000 and latency.max() <= 4_000_000 and np.unique(latency).size > 10
    assert stamps[0] == EPOCH_NS
    period = np.diff(stamps) / 1e9
    assert period.min() > 0.0095 and period.max() < 0.0105 and np.std(period) > 1e-5  # jittered
    assert {m.header.frame_id for _l, m in poses} == {"base"}
    joints = read_decoded(path, "/lwr/joint_states")
    assert len(joints) == int(trace.duration_s * 100) + 1
    js = joints[len(joints) // 2][1]
    assert list(js.name) == ["j1", "j2", "j3", "j4", "j5", "j6", "j7"]
    t = (js.header.stamp.sec * 10**9 + js.header.stamp.nanosec - EPOCH_NS) / 1e9
    np.testing.assert_allclose(js.position, _at(trace.t, trace.joint_pos, np.array([t]))[0], atol=1e-5)
    np.testing.assert_allclose(js.velocity, _at(trace.t, trace.joint_vel, np.array([t]))[0], atol=1e-4)
    np.testing.assert_allclose(js.effort, _at(trace.t, trace.joint_torque, np.array([t]))[0], atol=1e-4)
    quats = np.array([[m.pose.orientation.x, m.pose.orientation.y, m.pose.orientation.z,
                       m.pose.orientation.w] for _l, m in read_decoded(path, "/optitrack/grater")])
    np.testing.assert_allclose(np.linalg.norm(quats, axis=1), 1.0, atol=1e-12)


def test_same_seed_same_bytes_other_seed_differs(tmp_path):
    a = record(tmp_path / "a.mcap", seed=5)
    b = record(tmp_path / "b.mcap", seed=5)
    c = record(tmp_path / "c.mcap", seed=6)
    assert a.read_bytes() == b.read_bytes()
    assert a.read_bytes() != c.read_bytes()


def test_extra_streams_are_merged_in_log_time_order_and_leave_the_rig_streams_unchanged(tmp_path):
    from lfdpipe.sim.record import ExtraStream

    plain = record(tmp_path / "plain.mcap", seed=5)
    t = np.array([0.0, 1.25, 3.5])
    extra = [ExtraStream(t, lambda w, k, stamp: w.write_string("/extra", stamp, f"m{k}")),
             ExtraStream(np.zeros(0), lambda w, k, stamp: None)]
    merged = record(tmp_path / "extra.mcap", seed=5, extra=extra)
    rows = read_messages(merged)
    assert [r for r in rows if r[0] != "/extra"] == read_messages(plain)
    logs = [r[1] for r in rows]
    assert logs == sorted(logs)
    assert [(r[1], r[2][8:-1].decode()) for r in rows if r[0] == "/extra"] == [
        (EPOCH_NS + round(x * 1e9), f"m{k}") for k, x in enumerate(t)]


def test_atomic_write_leaves_no_temp_file(tmp_path, monkeypatch):
    out = tmp_path / "sub" / "demo.mcap"
    record(out)
    assert sorted(p.name for p in out.parent.iterdir()) == ["demo.mcap"]
    before = out.read_bytes()

    from lfdpipe.ros2 import writer

    def boom(self, *args, **kwargs):
        raise RuntimeError("disk full")

    monkeypatch.setattr(writer.Ros2McapWriter, "write_joint_state", boom)
    with pytest.raises(RuntimeError, match="disk full"):
        record(out, seed=9)
    assert sorted(p.name for p in out.parent.iterdir()) == ["demo.mcap"]  # old file intact, no temp
    assert out.read_bytes() == before


# ----------------------------------------------------------- ground truth --

def test_ground_truth_round_trips(recorded):
    trace, _path, demo, gt = recorded
    assert isinstance(gt, GroundTruth) and gt.epoch_ns == EPOCH_NS
    assert gt.phase.size == int(trace.duration_s * 100) + 1
    np.testing.assert_allclose(gt.phase_t, np.arange(gt.phase.size) / 100.0, atol=1e-9)
    expected = np.array(PHASE_LABELS)[trace.phase[np.searchsorted(trace.t, gt.phase_t + 1e-12, "right") - 1]]
    assert (gt.phase == expected).all()
    assert [s[0] for s in gt.segments()] == ["reach", "grate", "trash"]
    assert gt.segments()[1][1] == pytest.approx(1.5)
    assert (gt.phase_at(demo.t) == expected[: demo.n_steps]).mean() > 0.99
    assert gt.passes == trace.passes
    assert gt.run_metrics == trace.metrics
    assert gt.metrics["height_ratio"] == pytest.approx(trace.metrics.height_ratio)
    assert gt.vegetable == dict(trace.vegetable)
    assert gt.scenario == json.loads(json.dumps(dict(trace.scenario)))
    assert gt.recording["rig"]["object_topics"] == {"grater": "/optitrack/grater", "bowl": "/optitrack/bowl"}


def test_passes_are_logged_at_their_end(recorded):
    trace, path, _demo, _gt = recorded
    logs = [log for log, _m in read_decoded(path, "/lfd/passes")]
    assert logs == [EPOCH_NS + round(e.t_end * 1e9) for e in trace.passes]


def test_ground_truth_of_a_synthetic_recording(tmp_path):
    from lfdpipe.synthetic import GRATING_TASK, generate

    cfg = load_config(PIPELINE)
    path = generate(GRATING_TASK, cfg.ingest, n=1, seed=3, out_dir=tmp_path)[0]
    gt = read_ground_truth(path)
    assert gt.passes == () and gt.metrics is None and gt.vegetable is None and gt.recording is None
    assert gt.run_metrics is None
    assert gt.scenario["layout_index"] == 0
    assert gt.epoch_ns == 1_700_000_000_000_000_000
    assert [s[0] for s in gt.segments()] == ["reach", "grate", "trash"]
    assert 0.001 <= gt.phase_t[0] <= 0.004  # synthetic labels carry the pose latency


def test_read_ground_truth_rejects_a_non_mcap_file(tmp_path):
    from lfdpipe.errors import InputError

    bad = tmp_path / "x.mcap"
    bad.write_bytes(b"not an mcap file at all")
    with pytest.raises(InputError, match="x.mcap"):
        read_ground_truth(bad)


# ------------------------------------------------------------- validation --

@pytest.mark.parametrize("kwargs, match", [
    ({"pose_hz": 0}, "pose_hz"),
    ({"jitter": 0.4}, "jitter"),
    ({"latency_s": (0.004, 0.001)}, "latency_s"),
    ({"force_noise_n": -1.0}, "force_noise_n"),
    ({"mocap_dropouts": (0, 1.5)}, "mocap_dropouts"),
    ({"dropout_s": (0.0, 0.3)}, "dropout_s"),
    ({"wrench_frame": "tool"}, "wrench_frame"),
    ({"phase_topic": "lfd/phase"}, "phase_topic"),
    ({"object_topics": (("grater", "/lwr/ee_pose"),)}, "already used"),
    ({"compression": "gzip"}, "compression"),
])
def test_rig_config_is_validated(kwargs, match):
    with pytest.raises(RigConfigError, match=match):
        RigConfig(**kwargs)


def test_rig_config_accepts_a_mapping_of_object_topics():
    rig = RigConfig(object_topics={"grater": "/mocap/grater"})
    assert rig.object_topics == (("grater", "/mocap/grater"),)
    assert json.dumps(rig.to_dict())


def test_missing_object_is_a_clear_error(tmp_path):
    rig = RigConfig(object_topics={"grater": "/optitrack/grater", "knife": "/optitrack/knife"})
    with pytest.raises(RecordError, match="knife"):
        record(tmp_path / "k.mcap", rig=rig)
    assert list(tmp_path.iterdir()) == []


# ------------------------------------------------ the kinematic generator's rig --

def bare_trace(labels=("approach", "wipe", "leave")) -> SimTrace:
    """make_trace's motion without joints, passes, vegetable or metrics, with other phase labels."""
    full = make_trace()
    return SimTrace(t=full.t, ee_pos=full.ee_pos, ee_quat=full.ee_quat, ee_force=full.ee_force,
                    ee_torque=full.ee_torque, objects=full.objects, phase=full.phase, phase_labels=labels,
                    scenario={"task": "t"}, rate_hz=full.rate_hz)


def test_default_rig_dict_has_no_kinematic_only_fields():
    # the /lfd/recording message of MuJoCo recordings must read as before those fields existed
    d = RigConfig().to_dict()
    assert "object_frames" not in d and "phase_with_pose" not in d
    assert RigConfig(object_frames={"bowl": "bowl"}, phase_with_pose=True).to_dict()["object_frames"] == {"bowl": "bowl"}


def test_a_rig_without_joints_force_sensor_or_recording_topic(tmp_path):
    rig = RigConfig(joint_topic=None, wrench_topic=None, recording_topic=None)
    path = record(tmp_path / "bare.mcap", trace=bare_trace(), rig=rig)  # no tool: no /tf_static
    topics = {m[0] for m in read_messages(path)}
    assert topics == {"/lwr/ee_pose", "/optitrack/grater", "/optitrack/bowl", "/lfd/phase", "/lfd/scenario"}
    gt = read_ground_truth(path)
    assert [s[0] for s in gt.segments()] == ["approach", "wipe", "leave"]
    assert gt.recording is None and gt.metrics is None and gt.vegetable is None and gt.passes == ()
    cfg = load_config(PIPELINE).ingest
    demo = ingest_file(path, dataclasses.replace(cfg, ee=dataclasses.replace(cfg.ee, force=False, torque=False,
                                                                             tcp_topic=None, tcp_frame=None)))
    assert demo.ee_force is None and demo.object_names == ("grater", "bowl")


def test_joint_states_the_trace_lacks_are_a_clear_error(tmp_path):
    with pytest.raises(RecordError, match="joint_topic"):
        record(tmp_path / "j.mcap", trace=bare_trace())
    with pytest.raises(RecordError, match="phase labels"):
        record(tmp_path / "p.mcap", trace=bare_trace(("one", "two")), rig=RigConfig(joint_topic=None))


def test_objects_as_tf_messages_sharing_a_topic(tmp_path):
    rig = RigConfig(joint_topic=None, object_topics={"grater": "/tf", "bowl": "/tf"},
                    object_frames={"grater": "grater_link", "bowl": "bowl_link"})
    path = record(tmp_path / "tf.mcap", trace=bare_trace(), rig=rig)
    children = {msg.transforms[0].child_frame_id for _t, msg in read_decoded(path, "/tf")}
    assert children == {"grater_link", "bowl_link"}
    text = PIPELINE.read_text().split("[ingest.objects.grater]")[0].replace('tcp_topic = "/tf_static"', "") + (
        '[ingest.objects.grater]\ntopic = "/tf"\nchild_frame = "grater_link"\n'
        '[ingest.objects.bowl]\ntopic = "/tf"\nchild_frame = "bowl_link"\n')
    (tmp_path / "p.toml").write_text(text)
    demo = ingest_file(path, load_config(tmp_path / "p.toml").ingest)
    assert demo.meta["streams"]["bowl"]["msg_type"] == "tf2_msgs/msg/TFMessage"
    assert np.abs(demo.objects["grater"].pos - [0.55, -0.10, 0.12]).max() < 2e-3


@pytest.mark.parametrize("kwargs, match", [
    ({"object_frames": {"knife": "knife"}}, "not in object_topics"),
    ({"object_topics": {"grater": "/tf", "bowl": "/tf"}, "object_frames": {"grater": "g", "bowl": "g"}},
     "child frame 'g'"),
    ({"object_topics": {"grater": "/tf", "bowl": "/tf"}, "object_frames": {"grater": "g"}}, "already used"),
])
def test_tf_objects_are_validated(kwargs, match):
    with pytest.raises(RigConfigError, match=match):
        RigConfig(**kwargs)


def test_phase_labels_tagged_on_the_pose_messages(tmp_path):
    rig = RigConfig(joint_topic=None, phase_with_pose=True)
    path = record(tmp_path / "pp.mcap", trace=bare_trace(), rig=rig)
    poses = read_decoded(path, "/lwr/ee_pose")
    phases = read_decoded(path, "/lfd/phase")
    assert [t for t, _m in phases] == [t for t, _m in poses]  # logged with each pose, so 1-4 ms late
    stamps = np.array([m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for _t, m in poses])
    assert np.all((np.array([t for t, _m in poses]) - stamps >= 1_000_000))
    assert phases[0][1].data == "approach" and phases[-1][1].data == "leave"
