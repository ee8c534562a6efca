"""Tests of lfdpipe.ros2.writer: MCAP writers read back by mcap / mcap_ros2."""

from __future__ import annotations

import io
import json

import jsonschema
import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from mcap_ros2.writer import Writer as McapRos2Writer

from lfdpipe.errors import InputError
from lfdpipe.ros2 import names, writer
from lfdpipe.ros2.writer import JsonMcapWriter, Ros2McapWriter

MAGIC = b"\x89MCAP0\r\n"
FRAMES = ["", "a", "abc", "abcd", "abcdefg", "abcdefgh", "abcdefghijklm"]


def write_everything(w) -> None:
    """One message of every type and a series of each, on separate topics."""
    w.write_pose("/pose", 1_500_000_000, [0.1, -0.2, 0.3], [0.0, 0.0, 0.6, 0.8], frame_id="world")
    w.write_wrench("/wrench", 1_500_000_001, [1.0, 2.0, -3.0], [0.01, 0.02, 0.03], frame_id="ft")
    w.write_transform("/obj", 1_600_000_000, [1, 2, 3], [0.5, 0.5, 0.5, 0.5], "world", "cube")
    w.write_tf(
        "/tf",
        1_700_000_000,
        [([1, 2, 3], [0, 0, 0, 1], "world", "base"), ([4, 5, 6], [0, 1, 0, 0], "base", "tool")],
    )
    w.write_joint_state(
        "/joints", 1_800_000_000, ["j1", "j2", "j3"], [0.1, 0.2, 0.3], [], [1, 2, 3]
    )
    w.write_string("/note", 1_900_000_000, "grate — stroke 1")
    w.write_vector3("/vec", 1_950_000_000, [0.5, 1.0, 0.0], frame_id="grater")
    stamps = np.arange(5, dtype=np.int64) * 10_000_000 + 2_000_000_000
    w.write_pose_series(
        "/pose_series", stamps, np.arange(15.0).reshape(5, 3), np.tile([0.0, 0, 0, 1], (5, 1))
    )
    w.write_wrench_series(
        "/wrench_series", stamps, np.ones((5, 3)), np.arange(15.0).reshape(5, 3), frame_id="tool"
    )


def read_decoded(data: bytes) -> dict[str, list]:
    reader = make_reader(io.BytesIO(data), decoder_factories=[DecoderFactory()])
    out: dict[str, list] = {}
    for _, channel, message, decoded in reader.iter_decoded_messages(log_time_order=False):
        out.setdefault(channel.topic, []).append((message, decoded))
    return out


def read_raw(data: bytes):
    reader = make_reader(io.BytesIO(data))
    return reader, list(reader.iter_messages(log_time_order=False))


def test_ros2_writer_reads_back_with_mcap_ros2():
    buf = io.BytesIO()
    with Ros2McapWriter(buf) as w:
        write_everything(w)
    data = buf.getvalue()
    reader, _ = read_raw(data)
    assert reader.get_header().profile == "ros2"
    assert reader.get_header().library == writer.LIBRARY
    summary = reader.get_summary()
    assert {s.name for s in summary.schemas.values()} == set(writer.MSGDEFS)
    assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}
    assert {c.message_encoding for c in summary.channels.values()} == {"cdr"}

    msgs = read_decoded(data)
    ((m, pose),) = msgs["/pose"]
    assert m.log_time == 1_500_000_000 and m.publish_time == 1_500_000_000
    assert (pose.header.stamp.sec, pose.header.stamp.nanosec) == (1, 500_000_000)
    assert pose.header.frame_id == "world"
    p, q = pose.pose.position, pose.pose.orientation
    assert (p.x, p.y, p.z, q.x, q.y, q.z, q.w) == (0.1, -0.2, 0.3, 0.0, 0.0, 0.6, 0.8)

    ((_, wrench),) = msgs["/wrench"]
    f, t = wrench.wrench.force, wrench.wrench.torque
    assert (f.x, f.y, f.z, t.x, t.y, t.z) == (1.0, 2.0, -3.0, 0.01, 0.02, 0.03)
    assert wrench.header.frame_id == "ft"

    ((_, tr),) = msgs["/obj"]
    assert (tr.header.frame_id, tr.child_frame_id) == ("world", "cube")
    assert tr.transform.translation.z == 3.0 and tr.transform.rotation.w == 0.5

    ((_, tf),) = msgs["/tf"]
    assert [(x.header.frame_id, x.child_frame_id) for x in tf.transforms] == [
        ("world", "base"),
        ("base", "tool"),
    ]
    assert tf.transforms[1].transform.translation.x == 4.0
    assert tf.transforms[1].header.stamp.nanosec == 700_000_000

    ((_, js),) = msgs["/joints"]
    assert js.name == ["j1", "j2", "j3"]
    assert (js.position, js.velocity, js.effort) == ([0.1, 0.2, 0.3], [], [1.0, 2.0, 3.0])

    ((m, note),) = msgs["/note"]
    assert note.data == "grate — stroke 1" and m.log_time == 1_900_000_000

    ((_, vec),) = msgs["/vec"]
    assert (vec.vector.x, vec.vector.y, vec.vector.z) == (0.5, 1.0, 0.0)
    assert vec.header.frame_id == "grater" and vec.header.stamp.nanosec == 950_000_000

    series = msgs["/pose_series"]
    assert [m.sequence for m, _ in series] == [0, 1, 2, 3, 4]
    assert [d.pose.position.y for _, d in series] == [1.0, 4.0, 7.0, 10.0, 13.0]
    assert [d.wrench.torque.z for _, d in msgs["/wrench_series"]] == [2.0, 5.0, 8.0, 11.0, 14.0]


def _payloads_via_mcap_ros2(type_name: str, messages: list[dict]) -> list[bytes]:
    buf = io.BytesIO()
    with McapRos2Writer(buf) as w:
        schema = w.register_msgdef(type_name, writer.MSGDEFS[type_name])
        for k, msg in enumerate(messages):
            w.write_message("/t", schema, msg, log_time=k)
    return [m.data for _, _, m in make_reader(io.BytesIO(buf.getvalue())).iter_messages()]


def _header(stamp_ns: int, frame: str) -> dict:
    return {"stamp": {"sec": stamp_ns // 10**9, "nanosec": stamp_ns % 10**9}, "frame_id": frame}


def test_cdr_payloads_are_byte_identical_to_mcap_ros2_encoder():
    """An independent encoder (mcap_ros2's, driven by the same msgdef) gives the same bytes."""
    buf = io.BytesIO()
    with Ros2McapWriter(buf, compression="none") as w:
        for k, frame in enumerate(FRAMES):
            w.write_pose("/pose", 10 + k, [k, 2, 3], [0, 0, 0, 1], frame_id=frame)
            w.write_transform("/tr", 10 + k, [1, k, 3], [0, 1, 0, 0], frame, frame + "_child")
            w.write_joint_state("/js", 10 + k, ["a", frame], [1, 2], [], [3, 4], frame_id=frame)
            w.write_vector3("/v", 10 + k, [k, -1, 0.5], frame_id=frame)
        w.write_tf(
            "/tf",
            7,
            [([1, 2, 3], [0, 0, 0, 1], "w", "abc"), ([4, 5, 6], [0, 0, 1, 0], "abcde", "")],
        )
        w.write_tf("/tf", 8, [])
        w.write_string("/s", 9, "hello")
    _, raw = read_raw(buf.getvalue())
    ours: dict[str, list[bytes]] = {}
    for _, channel, message in raw:
        ours.setdefault(channel.topic, []).append(message.data)

    def xyz(v):
        return dict(zip("xyz", v))

    def xyzw(v):
        return dict(zip("xyzw", v))

    def tstamped(stamp, frame, child, t, r):
        return {
            "header": _header(stamp, frame),
            "child_frame_id": child,
            "transform": {"translation": xyz(t), "rotation": xyzw(r)},
        }

    poses = [
        {
            "header": _header(10 + k, f),
            "pose": {"position": xyz([k, 2, 3]), "orientation": xyzw([0, 0, 0, 1])},
        }
        for k, f in enumerate(FRAMES)
    ]
    transforms = [
        tstamped(10 + k, f, f + "_child", [1, k, 3], [0, 1, 0, 0]) for k, f in enumerate(FRAMES)
    ]
    joints = [
        {
            "header": _header(10 + k, f),
            "name": ["a", f],
            "position": [1.0, 2.0],
            "velocity": [],
            "effort": [3.0, 4.0],
        }
        for k, f in enumerate(FRAMES)
    ]
    tfs = [
        {
            "transforms": [
                tstamped(7, "w", "abc", [1, 2, 3], [0, 0, 0, 1]),
                tstamped(7, "abcde", "", [4, 5, 6], [0, 0, 1, 0]),
            ]
        },
        {"transforms": []},
    ]
    assert ours["/pose"] == _payloads_via_mcap_ros2(names.POSE_STAMPED, poses)
    assert ours["/tr"] == _payloads_via_mcap_ros2(names.TRANSFORM_STAMPED, transforms)
    assert ours["/js"] == _payloads_via_mcap_ros2(names.JOINT_STATE, joints)
    assert ours["/tf"] == _payloads_via_mcap_ros2(names.TF_MESSAGE, tfs)
    assert ours["/s"] == _payloads_via_mcap_ros2(names.STRING, [{"data": "hello"}])
    vectors = [{"header": _header(10 + k, f), "vector": xyz([k, -1, 0.5])} for k, f in enumerate(FRAMES)]
    assert ours["/v"] == _payloads_via_mcap_ros2(names.VECTOR3_STAMPED, vectors)


@pytest.mark.parametrize("writer_cls", [Ros2McapWriter, JsonMcapWriter])
@pytest.mark.parametrize("compression", ["zstd", "lz4", "none"])
def test_writing_is_deterministic(tmp_path, writer_cls, compression):
    files = []
    for k in range(2):
        path = tmp_path / f"rec{k}.mcap"
        with writer_cls(path, compression=compression, chunk_size=512) as w:  # several chunks
            write_everything(w)
        files.append(path.read_bytes())
    assert files[0] == files[1]
    reader, raw = read_raw(files[0])
    assert reader.get_summary().statistics.chunk_count > 1
    assert len(raw) == 17
    buf = io.BytesIO()
    with writer_cls(buf, compression=compression, chunk_size=512) as w:
        write_everything(w)
    assert buf.getvalue() == files[0]


def test_series_are_stable_sorted_by_log_time():
    buf = io.BytesIO()
    with Ros2McapWriter(buf) as w:
        w.write_pose_series(
            "/p",
            stamps_ns=[30, 10, 20, 40],
            pos=[[3, 0, 0], [1, 0, 0], [2, 0, 0], [4, 0, 0]],
            quat_xyzw=np.tile([0, 0, 0, 1], (4, 1)),
            log_times_ns=[300, 100, 100, 50],
        )
    got = [
        (m.log_time, d.header.stamp.nanosec, d.pose.position.x)
        for m, d in read_decoded(buf.getvalue())["/p"]
    ]
    assert got == [(50, 40, 4.0), (100, 10, 1.0), (100, 20, 2.0), (300, 30, 3.0)]


def test_negative_stamp_needs_explicit_log_time_and_decodes_signed():
    buf = io.BytesIO()
    with Ros2McapWriter(buf) as w:
        w.write_pose("/p", -1_250_000_000, [0, 0, 0], [0, 0, 0, 1], log_time_ns=0)
        with pytest.raises(InputError, match=r"stamp_ns: the log time must be in \[0, 2\*\*64\)"):
            w.write_pose("/p", -1, [0, 0, 0], [0, 0, 0, 1])
    ((_, pose),) = read_decoded(buf.getvalue())["/p"]
    # the msgdef spells out builtin_interfaces/Time (int32 sec); mcap_ros2's fallback is uint32
    assert (pose.header.stamp.sec, pose.header.stamp.nanosec) == (-2, 750_000_000)


def test_json_writer_channels_schemas_and_messages():
    buf = io.BytesIO()
    with JsonMcapWriter(buf) as w:
        write_everything(w)
    reader, raw = read_raw(buf.getvalue())
    assert reader.get_header().library == writer.LIBRARY
    summary = reader.get_summary()
    schemas = {s.name: s for s in summary.schemas.values()}
    assert set(schemas) == set(writer.JSON_SCHEMAS)
    for schema in schemas.values():
        assert schema.encoding == "jsonschema"
        jsonschema.Draft202012Validator.check_schema(json.loads(schema.data))
    assert {c.message_encoding for c in summary.channels.values()} == {"json"}

    by_topic = {}
    for schema, channel, message in raw:
        msg = json.loads(message.data)
        jsonschema.validate(msg, json.loads(schema.data))
        by_topic.setdefault(channel.topic, []).append(msg)
    assert by_topic["/pose"] == [
        {
            "header": {"stamp": {"sec": 1, "nanosec": 500_000_000}, "frame_id": "world"},
            "pose": {
                "position": {"x": 0.1, "y": -0.2, "z": 0.3},
                "orientation": {"x": 0.0, "y": 0.0, "z": 0.6, "w": 0.8},
            },
        }
    ]
    assert by_topic["/wrench"][0]["wrench"]["torque"] == {"x": 0.01, "y": 0.02, "z": 0.03}
    assert by_topic["/obj"][0]["child_frame_id"] == "cube"
    assert by_topic["/obj"][0]["transform"]["rotation"] == {"x": 0.5, "y": 0.5, "z": 0.5, "w": 0.5}
    tf = by_topic["/tf"][0]["transforms"]
    assert [t["child_frame_id"] for t in tf] == ["base", "tool"]
    assert tf[1]["transform"]["translation"] == {"x": 4.0, "y": 5.0, "z": 6.0}
    assert by_topic["/joints"][0]["name"] == ["j1", "j2", "j3"]
    assert by_topic["/joints"][0]["velocity"] == []
    assert by_topic["/note"] == [{"data": "grate — stroke 1"}]
    assert by_topic["/vec"][0]["vector"] == {"x": 0.5, "y": 1.0, "z": 0.0}
    assert len(by_topic["/pose_series"]) == 5


def test_json_schema_rejects_a_malformed_message():
    schema = writer.JSON_SCHEMAS[names.POSE_STAMPED]
    bad = {"header": {"stamp": {"sec": 1, "nanosec": -1}, "frame_id": "w"}, "pose": {}}
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate(bad, schema)


def test_writer_accepts_path_and_raw_stream(tmp_path):
    with Ros2McapWriter(tmp_path / "a.mcap") as w:
        w.write_string("/s", 1, "x")
    raw_path = tmp_path / "b.mcap"
    with open(raw_path, "wb", buffering=0) as f:  # RawIOBase: mcap alone would never flush it
        with Ros2McapWriter(f) as w:
            w.write_string("/s", 1, "x")
    assert raw_path.read_bytes() == (tmp_path / "a.mcap").read_bytes()


def test_error_inside_with_leaves_file_without_footer(tmp_path):
    path = tmp_path / "cut.mcap"
    with pytest.raises(RuntimeError):
        with Ros2McapWriter(path) as w:
            w.write_string("/s", 1, "x")
            raise RuntimeError("simulator crashed")
    data = path.read_bytes()
    assert data.startswith(MAGIC) and not data.endswith(MAGIC)


@pytest.mark.parametrize(
    "call, match",
    [
        (
            lambda w: w.write_pose("/p", 1, [0, 0], [0, 0, 0, 1]),
            r"pos: expected 3 values, got shape \(2,\)",
        ),
        (
            lambda w: w.write_pose("/p", 1.5, [0, 0, 0], [0, 0, 0, 1]),
            r"stamp_ns: expected an integer number of nanoseconds, got float",
        ),
        (
            lambda w: w.write_pose("/p", 2**31 * 10**9, [0, 0, 0], [0, 0, 0, 1]),
            r"stamp_ns: .* must fit int32",
        ),
        (lambda w: w.write_wrench("/w", 1, [0, 0, 0], "abc"), r"torque: expected numbers"),
        (
            lambda w: w.write_transform("/t", 1, [0, 0, 0], [0, 0, 0, 1], "w", 5),
            r"child_frame_id: expected a str, got int",
        ),
        (
            lambda w: w.write_pose("/p", 1, [0, 0, 0], [0, 0, 0, 1], frame_id="a\0b"),
            r"frame_id: must not contain NUL",
        ),
        (
            lambda w: w.write_tf("/tf", 1, [([0, 0, 0], [0, 0, 0, 1], "w")]),
            r"transforms\[0\]: expected \(pos, quat_xyzw, frame_id, child_frame_id\)",
        ),
        (
            lambda w: w.write_joint_state("/j", 1, ["a", "b"], [1.0]),
            r"position: expected 2 values \(one per name\) or none",
        ),
        (
            lambda w: w.write_pose_series("/p", [1, 2], np.zeros((2, 3)), np.zeros((3, 4))),
            r"quat_xyzw: expected shape \(2, 4\), got \(3, 4\)",
        ),
        (
            lambda w: w.write_pose_series("/p", [1.0, 2.0], np.zeros((2, 3)), np.zeros((2, 4))),
            r"stamps_ns: expected a 1-D array of integer nanoseconds",
        ),
        (
            lambda w: (
                w.write_string("/x", 1, "a"),
                w.write_pose("/x", 1, [0, 0, 0], [0, 0, 0, 1]),
            ),
            r"topic '/x': already carries std_msgs/msg/String, cannot write geometry_msgs/msg/PoseStamped",
        ),
    ],
)
def test_writer_errors(call, match):
    with Ros2McapWriter(io.BytesIO()) as w:
        with pytest.raises(InputError, match=match):
            call(w)


def test_json_writer_rejects_non_finite(tmp_path):
    with JsonMcapWriter(tmp_path / "j.mcap") as w:
        with pytest.raises(
            InputError, match=r"j\.mcap: force: JSON cannot represent NaN or infinity"
        ):
            w.write_wrench("/w", 1, [np.nan, 0, 0], [0, 0, 0])
    with Ros2McapWriter(io.BytesIO()) as w:  # CDR carries NaN as it is
        w.write_wrench("/w", 1, [np.nan, 0, 0], [0, 0, 0])


def test_bad_compression_and_closed_writer(tmp_path):
    with pytest.raises(
        InputError, match=r"compression: expected one of \['lz4', 'none', 'zstd'\], got 'gzip'"
    ):
        Ros2McapWriter(io.BytesIO(), compression="gzip")
    w = Ros2McapWriter(io.BytesIO())
    w.close()
    w.close()
    with pytest.raises(InputError, match="already closed"):
        w.write_string("/s", 1, "x")
