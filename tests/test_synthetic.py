"""Seeded kinematic recordings: deterministic, ingestible unchanged, ground truth on separate topics."""

import json
from pathlib import Path

import numpy as np
import pytest

from lfdpipe.config import load_config
from lfdpipe.ingest import ingest_file
from lfdpipe.rotations import rotation_from_wxyz
from lfdpipe.synthetic import (GRATING_TASK, PHASE_TOPIC, SCENARIO_TOPIC, TASKS, Press, Reach, SyntheticTask,
                               generate)

PIPELINE = Path(__file__).resolve().parents[1] / "pipelines" / "grating.toml"


@pytest.fixture(scope="module")
def grating(tmp_path_factory):
    cfg = load_config(PIPELINE)
    out = tmp_path_factory.mktemp("raw")
    return cfg, generate(GRATING_TASK, cfg.ingest, n=3, seed=7, out_dir=out)


def read_strings(path, topic):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    with open(path, "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        return [(m.log_time, msg.data) for _s, _c, m, msg in reader.iter_decoded_messages(topics=[topic])]


def test_same_seed_same_bytes_other_seed_differs(grating, tmp_path):
    cfg, paths = grating
    again = generate(GRATING_TASK, cfg.ingest, n=3, seed=7, out_dir=tmp_path / "a")
    assert [p.read_bytes() for p in again] == [p.read_bytes() for p in paths]
    other = generate(GRATING_TASK, cfg.ingest, n=1, seed=8, out_dir=tmp_path / "b")
    assert other[0].read_bytes() != paths[0].read_bytes()


def test_recordings_ingest_with_the_pipeline_file_unchanged(grating):
    cfg, paths = grating
    for path in paths:
        demo = ingest_file(path, cfg.ingest)
        assert demo.object_names == ("grater", "bowl") and 10 < demo.duration_s < 40
        streams = demo.meta["streams"]
        assert streams["ee_wrench"]["lowpass_hz"] == pytest.approx(40.0)  # 500 Hz F/T decimated
        assert streams["grater"]["rate_hz"] == pytest.approx(120.0, rel=0.01)


def test_force_is_on_the_grater_normal_only_while_grating(grating):
    cfg, paths = grating
    for path in paths:
        demo = ingest_file(path, cfg.ingest)
        labels = [text for _t, text in read_strings(path, PHASE_TOPIC)]
        scenario = json.loads(read_strings(path, SCENARIO_TOPIC)[0][1])
        phase = np.array(labels[: demo.n_steps] + [labels[-1]] * max(0, demo.n_steps - len(labels)))
        grater = demo.objects["grater"]
        f_local = rotation_from_wxyz(grater.quat).inv().apply(demo.ee_force)
        target = scenario["phases"][1]["force_n"]
        assert 0.8 * target < f_local[phase == "grate", 2].max() < 1.2 * target
        assert np.abs(demo.ee_force[phase != "grate"]).max() < 1.5  # sensor noise only
        assert set(labels) == {"reach", "grate", "trash"}
        assert labels[0] == "reach" and labels[-1] == "trash"


def test_ground_truth_topics_are_separate_from_the_ingested_ones(grating):
    cfg, paths = grating
    from mcap.reader import make_reader

    with open(paths[0], "rb") as fh:
        topics = {c.topic for c in make_reader(fh).get_summary().channels.values()}
    ingested = {cfg.ingest.ee.pose_topic, cfg.ingest.ee.wrench_topic, *(o.topic for o in cfg.ingest.objects),
                "/tf_static"}  # the tool's static transform: rig calibration, read when [ingest.ee] tcp_topic names it
    assert topics - ingested == {PHASE_TOPIC, SCENARIO_TOPIC}


def test_a_task_with_other_objects(tmp_path):
    task = SyntheticTask(
        name="shelf",
        objects={"cup": GRATING_TASK.objects["bowl"], "board": GRATING_TASK.objects["grater"],
                 "shelf": GRATING_TASK.objects["bowl"]},
        phases=(Reach("pick", "cup", (0, 0, 0.05)), Press("wipe", "board", (0, 0, 0), passes=(2, 2)),
                Reach("place", "shelf", (0, 0, 0.1))),
    )
    cfg_text = PIPELINE.read_text().split("[ingest.objects.grater]")[0] + "".join(
        f'[ingest.objects.{o}]\ntopic = "/mocap/{o}"\n' for o in ("cup", "board")) + (
        '[ingest.objects.shelf]\ntopic = "/tf"\nchild_frame = "shelf"\n')
    (tmp_path / "p.toml").write_text(cfg_text)
    cfg = load_config(tmp_path / "p.toml")
    (path,) = generate(task, cfg.ingest, n=1, seed=0, out_dir=tmp_path / "raw")
    demo = ingest_file(path, cfg.ingest)
    assert demo.object_names == ("cup", "board", "shelf")
    assert demo.meta["streams"]["shelf"]["msg_type"] == "tf2_msgs/msg/TFMessage"


def test_a_phase_in_an_unknown_frame_is_refused():
    with pytest.raises(ValueError, match="phase 'x' uses frame 'nowhere'"):
        SyntheticTask(name="t", objects={"a": GRATING_TASK.objects["bowl"]}, phases=(Reach("x", "nowhere", (0, 0, 0)),))


# ---------------------------------------------------------------- the built-in task variants

REPO = Path(__file__).resolve().parents[1]


def phase_runs(path):
    """The /lfd/phase labels as runs: [(label, seconds)], from the pose-rate stamps."""
    stamps = read_strings(path, PHASE_TOPIC)
    runs: list[list] = []
    for (t, label), (t_next, _l) in zip(stamps, stamps[1:] + [stamps[-1]]):
        if not runs or runs[-1][0] != label:
            runs.append([label, 0.0])
        runs[-1][1] += (t_next - t) * 1e-9
    return [(label, secs) for label, secs in runs]


@pytest.fixture(scope="module")
def variants(tmp_path_factory):
    """Four demos of every new built-in task, written with its own pipeline file."""
    out = {}
    for name in ("polish_rack", "scoop", "grating_fixed"):
        cfg = load_config(REPO / "pipelines" / f"{name}.toml")
        out[name] = cfg, generate(TASKS[name], cfg.ingest, n=4, seed=3, out_dir=tmp_path_factory.mktemp(name))
    return out


def test_every_built_in_task_is_registered_with_a_pipeline_file():
    assert set(TASKS) == {"grating", "grating_fixed", "polish_rack", "scoop", "peeling"}
    assert TASKS["grating"] is GRATING_TASK
    for name, task in TASKS.items():
        pipeline = "grating_kinematic" if name == "grating" else name
        cfg = load_config(REPO / "pipelines" / f"{pipeline}.toml")
        assert set(cfg.ingest.object_names) == set(task.objects)


@pytest.mark.parametrize("name", ["polish_rack", "scoop", "grating_fixed"])
def test_variant_phases_come_in_order_and_ingest_unchanged(variants, name):
    cfg, paths = variants[name]
    for path in paths:
        assert [label for label, _s in phase_runs(path)] == [p.label for p in TASKS[name].phases]
        demo = ingest_file(path, cfg.ingest)
        assert demo.object_names == tuple(TASKS[name].objects)


@pytest.mark.parametrize("name", ["polish_rack", "scoop", "grating_fixed"])
def test_variant_same_seed_same_bytes(variants, name, tmp_path):
    cfg, paths = variants[name]
    again = generate(TASKS[name], cfg.ingest, n=2, seed=3, out_dir=tmp_path)
    assert [p.read_bytes() for p in again] == [p.read_bytes() for p in paths[:2]]


def test_polish_rack_ends_with_a_short_carry_to_an_independently_placed_rack(variants):
    cfg, paths = variants["polish_rack"]
    rack_in_plate = []
    for path in paths:
        (_a, approach), (_p, polish), (_c, carry) = phase_runs(path)
        assert 1.5 <= carry <= 3.0 and carry < approach and carry < polish
        scenario = json.loads(read_strings(path, SCENARIO_TOPIC)[0][1])
        assert 2 <= scenario["phases"][1]["passes"] <= 4
        plate, rack = scenario["objects"]["plate"], scenario["objects"]["rack"]
        plate_rot = rotation_from_wxyz(np.array(plate["quat_wxyz"]))
        rack_in_plate.append(plate_rot.inv().apply(np.subtract(rack["pos"], plate["pos"])))
        assert plate_rot.apply([0.0, 0.0, 1.0])[2] < np.cos(0.1)  # a tilted plate: its normal is not base z
    spread = np.ptp(np.array(rack_in_plate), axis=0)
    assert np.linalg.norm(spread[:2]) > 0.2  # tens of cm between demos


def test_polish_presses_along_the_plate_normal(variants):
    cfg, paths = variants["polish_rack"]
    demo = ingest_file(paths[0], cfg.ingest)
    runs = phase_runs(paths[0])
    n_approach = int(round(runs[0][1] * cfg.ingest.rate_hz))
    n_polish = int(round(runs[1][1] * cfg.ingest.rate_hz))
    polish = slice(n_approach + 5, n_approach + n_polish - 5)
    plate_quat = json.loads(read_strings(paths[0], SCENARIO_TOPIC)[0][1])["objects"]["plate"]["quat_wxyz"]
    f_plate = rotation_from_wxyz(np.array(plate_quat)).inv().apply(demo.ee_force[polish])
    target = json.loads(read_strings(paths[0], SCENARIO_TOPIC)[0][1])["phases"][1]["force_n"]
    assert f_plate[:, 2].max() == pytest.approx(target, rel=0.15)
    assert np.abs(f_plate[:, 1]).max() < 1.0  # nothing across the stroke


def test_scoop_demos_are_short_with_a_rest_in_the_carry(variants):
    _cfg, paths = variants["scoop"]
    for path in paths:
        runs = dict(phase_runs(path))
        assert 3.0 <= sum(runs.values()) <= 4.0
        assert 0.7 <= runs["reach"] <= 1.3 and 0.7 <= runs["scoop"] <= 1.3
        rest = json.loads(read_strings(path, SCENARIO_TOPIC)[0][1])["phases"][2]["hold_s"]
        assert 0.5 <= rest <= 1.0
        assert runs["carry"] == pytest.approx(0.9 * 1.0 + rest, abs=0.1)  # 0.9 s × tempo 0.95–1.05, then rest


def test_scoop_tool_weight_reads_as_a_constant_force_in_free_air(variants):
    cfg, paths = variants["scoop"]
    weight = TASKS["scoop"].tool_weight_n
    assert weight > 0
    for path in paths:
        demo = ingest_file(path, cfg.ingest)
        rest = demo.ee_force[-int(0.4 * cfg.ingest.rate_hz):]  # the tool is still at the end
        assert np.abs(rest - [0.0, 0.0, -weight]).max() < 0.6
        assert np.linalg.norm(demo.ee_pos[-40:] - demo.ee_pos[-1], axis=1).max() < 0.002
        first = demo.ee_force[: int(0.3 * cfg.ingest.rate_hz)]  # free air, before the fruit
        assert first[:, 2].mean() == pytest.approx(-weight, abs=0.1)


def test_a_wrist_sensor_reads_the_weight_in_the_tool_frame(tmp_path):
    text = (REPO / "pipelines" / "scoop.toml").read_text().replace('wrench_frame = "base"', 'wrench_frame = "ee"')
    (tmp_path / "p.toml").write_text(text)
    cfg = load_config(tmp_path / "p.toml")
    (path,) = generate(TASKS["scoop"], cfg.ingest, n=1, seed=0, out_dir=tmp_path / "raw")
    demo = ingest_file(path, cfg.ingest)
    f = demo.ee_force[:20]  # ingest turns the tool-frame reading back into base: the weight along base -z
    assert f[:, 2].mean() == pytest.approx(-TASKS["scoop"].tool_weight_n, abs=0.15)


def test_fixed_grater_has_the_same_base_pose_in_every_demo(variants):
    cfg, paths = variants["grating_fixed"]
    poses = [json.loads(read_strings(p, SCENARIO_TOPIC)[0][1])["objects"] for p in paths]
    grater = [o["grater"]["pos"] + o["grater"]["quat_wxyz"] for o in poses]
    assert all(g == grater[0] for g in grater)
    bowls = np.array([o["bowl"]["pos"] for o in poses])
    assert np.ptp(bowls, axis=0).max() > 0.05  # the bowl still moves
    means = np.array([ingest_file(p, cfg.ingest).objects["grater"].pos.mean(axis=0) for p in paths])
    assert np.ptp(means, axis=0).max() < 1e-3  # mocap noise only


def test_fixed_grater_leaves_the_rest_of_the_draw_as_in_grating():
    from lfdpipe.synthetic import simulate_demo

    child = np.random.SeedSequence(4).spawn(2)[1]
    free = simulate_demo(GRATING_TASK, np.random.default_rng(child), 1)
    fixed = simulate_demo(TASKS["grating_fixed"], np.random.default_rng(child), 1)
    assert fixed.scenario["tempo"] == free.scenario["tempo"]
    assert fixed.scenario["phases"] == free.scenario["phases"]
    np.testing.assert_array_equal(fixed.objects["bowl"][0], free.objects["bowl"][0])
    assert not np.allclose(fixed.objects["grater"][0], free.objects["grater"][0])


def test_cli_writes_a_built_in_task(tmp_path):
    from typer.testing import CliRunner

    from lfdpipe.cli import app

    result = CliRunner().invoke(app, ["-q", "synthetic", "demos", "--config", str(REPO / "pipelines" / "scoop.toml"),
                                      "--task", "scoop", "--n", "2", "--seed", "1", "--out", str(tmp_path)])
    assert result.exit_code == 0, result.output
    assert sorted(p.name for p in tmp_path.glob("*.mcap")) == ["demo_00.mcap", "demo_01.mcap"]
    bad = CliRunner().invoke(app, ["synthetic", "demos", "--config", str(REPO / "pipelines" / "scoop.toml"),
                                   "--task", "wipe", "--out", str(tmp_path / "x")])
    assert bad.exit_code == 1 and "grating_fixed, polish_rack, scoop" in bad.output


def test_peeling_alternates_labelled_strokes_and_returns_with_force_only_in_the_strokes():
    from lfdpipe.synthetic import PEELING_TASK, simulate_demo

    for i, child in enumerate(np.random.SeedSequence(4).spawn(3)):
        trace = simulate_demo(PEELING_TASK, np.random.default_rng(child), layout_index=i)
        labels = [trace.phase_labels[k] for k in trace.phase]
        runs = [lab for j, lab in enumerate(labels) if j == 0 or lab != labels[j - 1]]
        n = trace.scenario["phases"][1]["passes"]
        assert 12 <= n <= 24
        assert runs == ["reach"] + ["stroke", "return"] * n + ["retract"]
        force = np.linalg.norm(trace.ee_force, axis=1)
        stroke = np.array([lab == "stroke" for lab in labels])
        assert force[~stroke].max() < 1e-9 and force[stroke].max() > 3.0
