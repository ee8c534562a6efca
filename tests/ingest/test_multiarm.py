"""Multi-arm ingest: a two-arm MCAP on the bimanual world's topic contract, and a two-arm CSV fixture
through the CLI, to lfdpipe.demo/2 Parquet and back."""

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from lfdpipe.cli import app
from lfdpipe.config import load_config
from lfdpipe.errors import InputError
from lfdpipe.ingest import ingest_file
from lfdpipe.io import load_any_demo, load_dataset, load_demoset, save_demo
from lfdpipe.records import Demo, MultiArmDemo, MultiArmDemoSet

from conftest import write_pipeline
from ingest.mcap_fixtures import (BIMANUAL_INGEST, BOWL_POS, EPOCH_NS, LEFT_START_S, TCP_OFFSETS, left_arm, right_arm,
                                  write_bimanual_recording)

FIXTURE = Path(__file__).resolve().parents[1] / "fixtures" / "bimanual_csv"


@pytest.fixture
def bimanual_cfg(tmp_path):
    def make(text=BIMANUAL_INGEST):
        return load_config(write_pipeline(tmp_path, text)).ingest
    return make


def test_two_arm_mcap_round_trips_through_ingest(tmp_path, bimanual_cfg):
    path = write_bimanual_recording(tmp_path / "stir.mcap")
    demo = ingest_file(path, bimanual_cfg())
    assert isinstance(demo, MultiArmDemo)
    assert demo.arm_names == ("right", "left") and demo.object_names == ("bowl",)
    assert dict(demo.variable_groups) == {"right": ("pose", "force", "torque"), "left": ("pose", "force", "torque")}
    # the clock spans what both arms' poses share: from the left arm's first sample to the right arm's last
    assert demo.n_steps == 290 and demo.rate_hz == pytest.approx(100.0)
    assert demo.meta["t0_s"] == pytest.approx(EPOCH_NS / 1e9 + LEFT_START_S, abs=1e-9)
    t = LEFT_START_S + demo.t
    for name, signals, force_tol in (("right", right_arm, 2e-3), ("left", left_arm, 1e-9)):
        pos, quat, force, torque = signals(t)
        arm = demo.arms[name]
        np.testing.assert_allclose(arm.pos, pos, atol=1e-5)
        np.testing.assert_allclose(arm.quat, quat, atol=1e-6)
        np.testing.assert_allclose(arm.force, force, atol=force_tol)  # right: 500 Hz, low-passed first
        np.testing.assert_allclose(arm.torque, torque, atol=force_tol)
    np.testing.assert_allclose(demo.objects["bowl"].pos, np.tile(BOWL_POS, (demo.n_steps, 1)))
    # every arm's tool centre point, from its own child frame of /tf_static
    for name in ("right", "left"):
        assert demo.meta["tcp"][name] == {"offset_m": TCP_OFFSETS[name], "quat_wxyz": [1.0, 0.0, 0.0, 0.0],
                                          "origin": f"/tf_static[{name}_tcp]"}
    assert demo.meta["wrench_frame_recorded"] == {"right": "base", "left": "base"}
    assert set(demo.meta["streams"]) == {"right_ee_pose", "right_ee_wrench", "left_ee_pose", "left_ee_wrench", "bowl"}
    assert demo.meta["streams"]["right_ee_wrench"]["lowpass_hz"] == pytest.approx(40.0)
    assert demo.meta["streams"]["left_ee_pose"]["origin"] == "/lwr_left/ee_pose"
    assert "ee" not in demo.meta["ingest_config"] and set(demo.meta["ingest_config"]["arms"]) == {"right", "left"}

    # to Parquet (lfdpipe.demo/2, arm-prefixed columns) and back
    out = save_demo(tmp_path / "demos" / "stir.parquet", demo)
    meta = json.loads(pq.read_schema(out).metadata[b"lfdpipe"])
    assert meta["schema"] == "lfdpipe.demo/2" and meta["arms"] == ["right", "left"]
    assert meta["variable_groups"] == {"right": ["pose", "force", "torque"], "left": ["pose", "force", "torque"]}
    columns = pq.read_schema(out).names
    assert columns[:5] == ["t", "right_ee_pos_x", "right_ee_pos_y", "right_ee_pos_z", "right_ee_quat_w"]
    assert columns[14:18] == ["left_ee_pos_x", "left_ee_pos_y", "left_ee_pos_z", "left_ee_quat_w"]
    assert columns[-7:] == ["bowl_pos_x", "bowl_pos_y", "bowl_pos_z", "bowl_quat_w", "bowl_quat_x", "bowl_quat_y",
                            "bowl_quat_z"]
    back = load_any_demo(out)
    assert isinstance(back, MultiArmDemo) and back.arm_names == ("right", "left")
    for name in ("right", "left"):
        for field in ("pos", "quat", "force", "torque"):
            np.testing.assert_array_equal(getattr(back.arms[name], field), getattr(demo.arms[name], field))
    assert back.meta["tcp"] == demo.meta["tcp"]
    dataset = load_dataset(out.parent)
    assert isinstance(dataset, MultiArmDemoSet) and dataset.ids == ("stir",)


def test_an_arm_without_force_needs_no_wrench_topic(tmp_path, bimanual_cfg):
    text = BIMANUAL_INGEST.replace('wrench_topic = "/lwr_left/ee_wrench"', "force = false")
    demo = ingest_file(write_bimanual_recording(tmp_path / "stir.mcap", skip=("/lwr_left/ee_wrench",)),
                       bimanual_cfg(text))
    assert dict(demo.variable_groups) == {"right": ("pose", "force", "torque"), "left": ("pose",)}
    assert demo.arms["left"].force is None and demo.arms["left"].torque is None
    assert demo.meta["wrench_frame_recorded"] == {"right": "base", "left": None}
    assert "left_ee_force_x" not in demo.columns() and "right_ee_force_x" in demo.columns()


@pytest.mark.parametrize("skip, tcp_frames, message", [
    (("/lwr_left/ee_wrench",), None,
     "topic '/lwr_left/ee_wrench' (ingest.arms.left.wrench_topic) not found; topics present:"),
    ((), {"left": "left_tool"},
     "topic '/tf_static' (ingest.arms.left.tcp_topic) has no messages with child_frame_id 'left_tcp'"),
])
def test_a_missing_arm_topic_names_the_file_and_the_arms_key(tmp_path, bimanual_cfg, skip, tcp_frames, message):
    path = write_bimanual_recording(tmp_path / "stir.mcap", skip=skip, tcp_frames=tcp_frames)
    with pytest.raises(InputError) as exc:
        ingest_file(path, bimanual_cfg())
    text = str(exc.value)
    assert "\n" not in text and text.startswith(str(path)) and message in text
    if "wrench" in message:  # how to declare that arm without a force sensor
        assert "[ingest.arms.left] force = false" in text


def test_arms_that_share_no_time_are_refused(tmp_path, bimanual_cfg):
    text = BIMANUAL_INGEST.replace("/lwr_left/ee_pose", "/lwr_right/ee_pose")  # sanity: one topic twice is fine
    assert ingest_file(write_bimanual_recording(tmp_path / "a.mcap"), bimanual_cfg(text)).n_steps == 301
    path = tmp_path / "b.mcap"
    from lfdpipe.ros2.writer import Ros2McapWriter
    with Ros2McapWriter(path) as w:  # the left arm records after the right arm stopped
        for k in range(100):
            w.write_pose("/lwr_right/ee_pose", EPOCH_NS + k * 10_000_000, [0, 0, 0], [0, 0, 0, 1])
            w.write_pose("/lwr_left/ee_pose", EPOCH_NS + (200 + k) * 10_000_000, [0, 0, 0], [0, 0, 0, 1])
    text = BIMANUAL_INGEST.replace('wrench_topic = "/lwr_right/ee_wrench"', "force = false").replace(
        'wrench_topic = "/lwr_left/ee_wrench"', "force = false").replace('tcp_topic = "/tf_static"', "")
    text = text.replace('tcp_frame = "right_tcp"', "").replace('tcp_frame = "left_tcp"', "").split("[ingest.objects")[0]
    with pytest.raises(InputError, match=r"the arms' EE pose streams share 0\.000 s \(/lwr_right/ee_pose 0\.000–0\.990 s,"
                                         r" /lwr_left/ee_pose 2\.000–2\.990 s\)"):
        ingest_file(path, bimanual_cfg(text))


# ---------------------------------------------------------------------------
# The two-arm CSV fixture (tests/fixtures/bimanual_csv): the right arm with a 3-axis load cell (force,
# no torque), the left arm without a force sensor, no tracked object; times in ms, positions in mm.


def _expected(csv_path: Path) -> dict[str, np.ndarray]:
    """The contract columns the fixture's pipeline file maps, straight from the CSV (in SI units)."""
    df = pd.read_csv(csv_path)
    cols = {"t": (df["time_ms"] - df["time_ms"].iloc[0]).to_numpy() / 1000.0}
    for a in "xyz":
        cols[f"right_ee_pos_{a}"] = df[f"r_{a}_mm"].to_numpy() / 1000.0
        cols[f"right_ee_force_{a}"] = df[f"r_f{a}"].to_numpy()
        cols[f"left_ee_pos_{a}"] = df[f"left_ee_pos_{a}"].to_numpy() / 1000.0
    for c in "wxyz":
        cols[f"right_ee_quat_{c}"] = df[f"r_q{c}"].to_numpy()
        cols[f"left_ee_quat_{c}"] = df[f"left_ee_quat_{c}"].to_numpy()
    return cols


def test_the_two_arm_csv_fixture_ingests_through_the_cli(tmp_path):
    out = tmp_path / "demos"
    result = CliRunner().invoke(app, ["ingest", str(FIXTURE / "raw"), "--config", str(FIXTURE / "pipeline.toml"),
                                      "--out", str(out), "--jobs", "1"])
    assert result.exit_code == 0, result.output
    assert "ingested 2 of 2 recordings" in result.output
    report = json.loads((out / "ingest_report.json").read_text())
    assert [r["status"] for r in report["inputs"]] == ["ok", "ok"]

    dataset = load_dataset(out)
    assert isinstance(dataset, MultiArmDemoSet)
    assert dataset.ids == ("bimanual_00", "bimanual_01") and dataset.arm_names == ("right", "left")
    assert dataset.object_names == ()
    assert dict(dataset.variable_groups) == {"right": ("pose", "force"), "left": ("pose",)}
    for demo in dataset:
        expected = _expected(FIXTURE / "raw" / f"{demo.demo_id}.csv")
        columns = demo.columns()
        assert list(columns) == (["t"] + [f"right_ee_{p}_{c}" for p, cs in (("pos", "xyz"), ("quat", "wxyz"),
                                                                           ("force", "xyz")) for c in cs]
                                 + [f"left_ee_{p}_{c}" for p, cs in (("pos", "xyz"), ("quat", "wxyz")) for c in cs])
        assert demo.n_steps == expected["t"].size
        for name, values in expected.items():  # rows at exactly 100 Hz: the clock is the CSV's own
            np.testing.assert_allclose(columns[name], values, atol=1e-9, err_msg=f"{demo.demo_id} {name}")
        assert demo.meta["source"]["format"] == "csv"
        assert demo.meta["wrench_frame_recorded"] == {"right": "base", "left": None}
        assert demo.meta["streams"]["right_ee_wrench"]["origin"] == "columns r_fx,r_fy,r_fz"
    meta = json.loads(pq.read_schema(out / "bimanual_00.parquet").metadata[b"lfdpipe"])
    assert meta["schema"] == "lfdpipe.demo/2" and meta["variable_groups"] == {"right": ["pose", "force"],
                                                                              "left": ["pose"]}

    # the single-arm view of the right hand: the left hand as its only object (no object is tracked)
    right = dataset.arm("right")
    assert right.object_names == ("left",) and right.variable_groups == ("pose", "force")
    demo = dataset["bimanual_01"]
    np.testing.assert_array_equal(right["bimanual_01"].objects["left"].pos, demo.arms["left"].pos)
    left = dataset.arm("left", with_other_arms=False)
    assert left.object_names == () and left.variable_groups == ("pose",)


def test_downstream_stages_refuse_a_multi_arm_dataset_in_one_line(tmp_path):
    demos = tmp_path / "work" / "demos"
    ingest = "[ingest]" + (FIXTURE / "pipeline.toml").read_text().split("[ingest]", 1)[1]
    pipeline = write_pipeline(tmp_path, ingest)  # the fixture's [ingest], folders under tmp_path
    runner = CliRunner()
    assert runner.invoke(app, ["ingest", str(FIXTURE / "raw"), "--config", str(pipeline), "--jobs", "1"]).exit_code == 0
    assert runner.invoke(app, ["align", "--config", str(pipeline)]).exit_code == 0  # align takes several arms
    result = runner.invoke(app, ["frames", "--config", str(pipeline)])
    assert result.exit_code == 1
    lines = result.output.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in result.output
    assert lines[0].startswith(f"Error: {demos.parent / 'aligned'}") and lines[0].endswith(
        "multi-arm recordings are ingested, but `lfdpipe frames` does not support them yet")
    with pytest.raises(InputError, match="but `lfdpipe segment` does not support them yet"):
        load_demoset(demos, stage="segment")


def test_a_folder_mixing_single_and_multi_arm_demos_is_refused(tmp_path):
    t = np.arange(3) / 100.0
    pose = (np.zeros((3, 3)), np.tile([1.0, 0, 0, 0], (3, 1)))
    save_demo(tmp_path / "one.parquet", Demo("one", t, *pose, None, None))
    from lfdpipe.records import ArmTrack
    save_demo(tmp_path / "two.parquet", MultiArmDemo("two", t, {"right": ArmTrack(*pose), "left": ArmTrack(*pose)}))
    with pytest.raises(InputError) as exc:
        load_dataset(tmp_path)
    assert "\n" not in str(exc.value)
    assert "mixes single-arm and multi-arm demonstrations (one.parquet has one end effector, two.parquet arms" \
           " right, left)" in str(exc.value)


def test_a_multi_arm_mcap_batch_needs_every_arms_topics(tmp_path):
    (tmp_path / "raw").mkdir()
    write_bimanual_recording(tmp_path / "raw" / "stir.mcap")
    text = BIMANUAL_INGEST.replace('pose_topic = "/lwr_left/ee_pose"\n', "").replace(
        'wrench_topic = "/lwr_right/ee_wrench"\n', "")
    pipeline = write_pipeline(tmp_path, text)
    result = CliRunner().invoke(app, ["ingest", "--config", str(pipeline), "--jobs", "1"])
    assert result.exit_code == 1
    assert result.output.strip() == (f"Error: {pipeline}: ingest.arms.right.wrench_topic, ingest.arms.left.pose_topic"
                                     " not set (needed for MCAP recordings); if the recordings have no force/torque"
                                     " sensor, declare them position-only with [ingest.arms.right] force = false")
