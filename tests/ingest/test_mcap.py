"""MCAP ingest: ROS 2 CDR and JSON messages, TF lookup, time sources, truncation, bad files."""

import numpy as np
import pytest

from lfdpipe.errors import InputError
from lfdpipe.ingest import ingest_file

from conftest import rotation_about_z
from ingest.mcap_fixtures import EPOCH_NS, ee_signals, force_signal, write_recording


@pytest.mark.parametrize("encoding", ["cdr", "json"])
def test_known_signals_survive_ingest(tmp_path, mcap_config, encoding):
    path = write_recording(tmp_path / f"rec_{encoding}.mcap", encoding=encoding)
    demo = ingest_file(path, mcap_config.ingest)
    assert demo.demo_id == f"rec_{encoding}" and demo.n_steps == 301
    assert demo.meta["source"]["format"] == f"mcap/{encoding}"
    assert demo.meta["t0_s"] == pytest.approx(EPOCH_NS / 1e9)
    pos, quat = ee_signals(demo.t)
    np.testing.assert_allclose(demo.ee_pos, pos, atol=1e-12)
    np.testing.assert_allclose(demo.ee_quat, quat, atol=1e-12)  # (w, x, y, z) after ingest
    inner = slice(20, -20)
    # 1 kHz wrench → 100 Hz: the 2 Hz sinusoid kept, the 300 Hz component filtered, not aliased.
    np.testing.assert_allclose(demo.ee_force[inner], force_signal(demo.t)[inner], atol=0.02)
    assert demo.meta["streams"]["ee_wrench"]["lowpass_hz"] == pytest.approx(40.0)
    np.testing.assert_allclose(demo.objects["grater"].pos, [[1.0, 2.0, 0.1]] * demo.n_steps)
    # bowl picked from /tf by child_frame_id among other transforms
    np.testing.assert_allclose(demo.objects["bowl"].pos, [[0.2, -0.3, 0.0]] * demo.n_steps)
    np.testing.assert_allclose(demo.objects["bowl"].quat, rotation_about_z(np.full(demo.n_steps, 0.5)),
                               atol=1e-12)
    streams = demo.meta["streams"]
    assert streams["bowl"]["origin"] == "/tf[bowl]" and streams["bowl"]["msg_type"] == "tf2_msgs/msg/TFMessage"
    assert streams["ee_wrench"]["rate_hz"] == pytest.approx(1000.0, rel=1e-3)
    assert streams["grater"]["rate_hz"] == pytest.approx(120.0, rel=1e-3)


def test_transform_stamped_object_topic(tmp_path, mcap_config):
    path = write_recording(tmp_path / "rec.mcap", bowl_via="transform")
    demo = ingest_file(path, mcap_config.ingest)
    assert demo.meta["streams"]["bowl"]["msg_type"] == "geometry_msgs/msg/TransformStamped"
    np.testing.assert_allclose(demo.objects["bowl"].pos, [[0.2, -0.3, 0.0]] * demo.n_steps)


def test_transform_topic_with_several_children_needs_child_frame(tmp_path, mcap_config):
    from dataclasses import replace
    from lfdpipe.ros2.writer import Ros2McapWriter
    # Two child frames on one TransformStamped topic.
    mixed = tmp_path / "mixed.mcap"
    with Ros2McapWriter(mixed) as w:
        for i in range(301):
            stamp = EPOCH_NS + i * 10_000_000
            w.write_pose("/lwr/ee_pose", stamp, [0.5, 0, 0.3], [0, 0, 0, 1])
            w.write_wrench("/lwr/ee_wrench", stamp, [0, 0, 1], [0, 0, 0])
            w.write_pose("/optitrack/grater", stamp, [1, 2, 0.1], [0, 0, 0, 1])
            w.write_transform("/tf", stamp, [0.2, -0.3, 0], [0, 0, 0, 1], "world", "bowl")
            w.write_transform("/tf", stamp, [5.0, 5.0, 5], [0, 0, 0, 1], "world", "cup")
    objects = tuple(replace(o, child_frame=None) if o.name == "bowl" else o for o in mcap_config.ingest.objects)
    with pytest.raises(InputError, match=r"topic '/tf' \(ingest.objects.bowl.topic\) carries transforms of several"
                                         r" child frames \['bowl', 'cup'\]: set ingest.objects.bowl.child_frame"):
        ingest_file(mixed, replace(mcap_config.ingest, objects=objects))
    demo = ingest_file(mixed, mcap_config.ingest)  # child_frame = "bowl" picks it
    np.testing.assert_allclose(demo.objects["bowl"].pos, [[0.2, -0.3, 0.0]] * demo.n_steps)


def test_ee_pose_topic_must_be_pose_or_transform(tmp_path, mcap_config):
    from dataclasses import replace
    cfg = replace(mcap_config.ingest, ee=replace(mcap_config.ingest.ee, pose_topic="/tf"))
    with pytest.raises(InputError, match=r"topic '/tf' \(ingest.ee.pose_topic\) has type 'tf2_msgs/msg/TFMessage',"
                                         r" expected geometry_msgs/msg/PoseStamped or geometry_msgs/msg/TransformStamped"):
        ingest_file(write_recording(tmp_path / "rec.mcap"), cfg)


def test_tool_frame_wrench_rotated_into_base(tmp_path, mcap_config):
    from dataclasses import replace
    cfg = mcap_config.ingest
    cfg = replace(cfg, ee=replace(cfg.ee, wrench_frame="ee"))
    demo = ingest_file(write_recording(tmp_path / "rec.mcap", wrench_frame="ee"), cfg)
    inner = slice(20, -20)
    np.testing.assert_allclose(demo.ee_force[inner], force_signal(demo.t)[inner], atol=0.03)
    np.testing.assert_allclose(demo.ee_torque[inner], [[0, 0, 0.2]] * (demo.n_steps - 40), atol=1e-3)


def test_log_time_source(tmp_path, mcap_config):
    from dataclasses import replace
    path = write_recording(tmp_path / "rec.mcap", log_offset_s=0.25)
    header = ingest_file(path, mcap_config.ingest)
    log = ingest_file(path, replace(mcap_config.ingest, time_source="log"))
    assert log.meta["t0_s"] - header.meta["t0_s"] == pytest.approx(0.25, abs=1e-6)
    np.testing.assert_allclose(log.ee_pos, header.ee_pos, atol=1e-12)
    assert log.meta["mcap"]["time_source"] == "log"


def test_truncated_mcap_rejected_with_recoverable_span_then_recovered(tmp_path, mcap_config):
    full = write_recording(tmp_path / "full.mcap", duration=6.0, chunk_size=64 * 1024)
    data = full.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: int(len(data) * 0.6)])
    with pytest.raises(InputError, match=r"cut.mcap: truncated MCAP \(.*\): \d+\.\d s of complete chunks"
                                         r" are recoverable; rerun with --recover to ingest them"):
        ingest_file(cut, mcap_config.ingest)
    demo = ingest_file(cut, mcap_config.ingest, recover=True)
    assert demo.meta["partial"] is True and not demo.meta["mcap"]["complete"]
    assert 2.0 < demo.duration_s < 5.0
    pos, _ = ee_signals(demo.t)
    np.testing.assert_allclose(demo.ee_pos, pos, atol=1e-12)  # what is recovered is right


def test_missing_topic_lists_what_is_there(tmp_path, mcap_config):
    path = write_recording(tmp_path / "rec.mcap", skip=("wrench",))
    with pytest.raises(InputError, match=r"rec.mcap: topic '/lwr/ee_wrench' \(ingest.ee.wrench_topic\) not found;"
                                         r" topics present: /lwr/ee_pose \(geometry_msgs/msg/PoseStamped\)"):
        ingest_file(path, mcap_config.ingest)


def test_wrong_message_type(tmp_path, mcap_config):
    from dataclasses import replace
    cfg = replace(mcap_config.ingest, ee=replace(mcap_config.ingest.ee, wrench_topic="/optitrack/grater"))
    with pytest.raises(InputError, match=r"topic '/optitrack/grater' \(ingest.ee.wrench_topic\) has type "
                                         r"'geometry_msgs/msg/PoseStamped', expected geometry_msgs/msg/WrenchStamped"):
        ingest_file(write_recording(tmp_path / "rec.mcap"), cfg)


def test_missing_child_frame_on_tf(tmp_path, mcap_config):
    from dataclasses import replace
    objects = tuple(replace(o, child_frame="cup") if o.name == "bowl" else o for o in mcap_config.ingest.objects)
    with pytest.raises(InputError, match=r"topic '/tf' \(ingest.objects.bowl.topic\) has no messages with"
                                         r" child_frame_id 'cup'"):
        ingest_file(write_recording(tmp_path / "rec.mcap"), replace(mcap_config.ingest, objects=objects))


@pytest.mark.parametrize("content, message", [
    (b"", r"empty file \(expected an MCAP recording\)"),
    (b"time_s,pos_x\n0,1\n", r"not an MCAP file \(bad magic bytes\)"),
    (b"\x89MCAP0\r\n\x01", r"not a readable MCAP file"),
])
def test_not_an_mcap(tmp_path, mcap_config, content, message):
    path = tmp_path / "bad.mcap"
    path.write_bytes(content)
    with pytest.raises(InputError, match=message):
        ingest_file(path, mcap_config.ingest)


def test_corrupt_chunk_stops_like_truncation(tmp_path, mcap_config):
    full = write_recording(tmp_path / "full.mcap", duration=6.0, chunk_size=64 * 1024)
    from mcap.reader import make_reader
    with open(full, "rb") as fh:
        chunk = make_reader(fh).get_summary().chunk_indexes[3]
    data = bytearray(full.read_bytes())
    middle = chunk.chunk_start_offset + chunk.chunk_length // 2
    data[middle:middle + 64] = b"\xff" * 64  # garbage inside the 4th chunk's compressed data
    bad = tmp_path / "corrupt.mcap"
    bad.write_bytes(bytes(data))
    with pytest.raises(InputError, match=r"corrupt.mcap: corrupt MCAP \(chunk CRC mismatch before byte \d+ of"
                                         r" \d+\): \d\.\d s of complete chunks are recoverable"):
        ingest_file(bad, mcap_config.ingest)
    demo = ingest_file(bad, mcap_config.ingest, recover=True)
    pos, _ = ee_signals(demo.t)
    np.testing.assert_allclose(demo.ee_pos, pos, atol=1e-12)  # nothing of the damaged chunk got in


def test_long_nan_stretch_rejects_short_one_is_filled(tmp_path, mcap_config):
    ok = ingest_file(write_recording(tmp_path / "a.mcap", pose_nan=(1.0, 1.2)), mcap_config.ingest)
    assert ok.meta["streams"]["ee_pose"]["nonfinite_dropped"] == 20
    assert ok.meta["streams"]["ee_pose"]["gaps_filled"] == 1
    with pytest.raises(InputError, match=r"b.mcap: /lwr/ee_pose: dropout of 1.010 s at t=0.990 s is longer"
                                         r" than max_gap_s=0.5 s"):
        ingest_file(write_recording(tmp_path / "b.mcap", pose_nan=(1.0, 2.0)), mcap_config.ingest)


def test_input_file_is_never_modified(tmp_path, mcap_config):
    path = write_recording(tmp_path / "rec.mcap")
    before = path.read_bytes()
    ingest_file(path, mcap_config.ingest)
    assert path.read_bytes() == before


def _with_tcp(cfg):
    from dataclasses import replace
    return replace(cfg, ee=replace(cfg.ee, tcp_topic="/tf_static", tcp_frame="tcp"))


def test_the_tool_centre_point_is_read_from_its_static_transform(tmp_path, mcap_config):
    path = write_recording(tmp_path / "rec.mcap", tcp=[(0.0, [0.0, 0.01, 0.2])])
    assert "tcp" not in ingest_file(path, mcap_config.ingest).meta  # not configured: not read
    demo = ingest_file(path, _with_tcp(mcap_config.ingest))
    assert demo.meta["tcp"] == {"offset_m": [0.0, 0.01, 0.2], "quat_wxyz": [1.0, 0.0, 0.0, 0.0],
                                "origin": "/tf_static[tcp]"}


def test_a_tool_transform_that_changes_or_is_missing_is_refused(tmp_path, mcap_config):
    cfg = _with_tcp(mcap_config.ingest)
    moving = write_recording(tmp_path / "moving.mcap", tcp=[(0.0, [0.0, 0.0, 0.2]), (1.0, [0.0, 0.0, 0.25])])
    with pytest.raises(InputError, match=r"moving.mcap: topic '/tf_static' \(ingest.ee.tcp_topic\): the tool"
                                         r" transform changes during the recording \(by 0.05\), expected a static"):
        ingest_file(moving, cfg)
    with pytest.raises(InputError, match=r"rec.mcap: topic '/tf_static' \(ingest.ee.tcp_topic\) not found"):
        ingest_file(write_recording(tmp_path / "rec.mcap"), cfg)
