"""Seeded kinematic recordings: deterministic, ingestible unchanged, ground truth on separate topics."""

import json
from pathlib import Path

import numpy as np
import pytest

from lfdpipe.config import load_config
from lfdpipe.ingest import ingest_file
from lfdpipe.rotations import rotation_from_wxyz
from lfdpipe.synthetic import GRATING_TASK, PHASE_TOPIC, SCENARIO_TOPIC, Press, Reach, SyntheticTask, generate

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
    ingested = {cfg.ingest.ee.pose_topic, cfg.ingest.ee.wrench_topic, *(o.topic for o in cfg.ingest.objects)}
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
