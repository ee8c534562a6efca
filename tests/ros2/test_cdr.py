"""Tests of lfdpipe.ros2.cdr against mcap_ros2's generic decoder."""

from __future__ import annotations

import io
import struct

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from mcap.reader import make_reader
from mcap.records import Schema
from mcap_ros2.decoder import DecoderFactory

from lfdpipe.errors import InputError
from lfdpipe.ros2 import cdr, names, writer
from lfdpipe.ros2.writer import JsonMcapWriter, Ros2McapWriter

FRAMES = ["", "a", "abc", "abcd", "abcdefg", "abcdefgh", "abcdefghijklm"]  # alignment cases
# values whose bits must survive: signed zero, subnormal, extremes
SPECIAL = [-0.0, 5e-324, 1.7976931348623157e308, -1e-300, 0.1, np.pi]


def generic_decoder(type_name: str):
    schema = Schema(
        id=1, name=type_name, encoding="ros2msg", data=writer.MSGDEFS[type_name].encode()
    )
    return DecoderFactory().decoder_for("cdr", schema)


def read_topics(data: bytes) -> dict[str, tuple[list[bytes], list]]:
    """Raw payloads and mcap_ros2-decoded messages of each topic."""
    reader = make_reader(io.BytesIO(data), decoder_factories=[DecoderFactory()])
    out: dict[str, tuple[list, list]] = {}
    for _, channel, message, decoded in reader.iter_decoded_messages(log_time_order=False):
        raw, dec = out.setdefault(channel.topic, ([], []))
        raw.append(message.data)
        dec.append(decoded)
    return out


def stamp_of(header) -> int:
    return header.stamp.sec * 1_000_000_000 + header.stamp.nanosec


def xyz(v) -> list[float]:
    return [v.x, v.y, v.z]


def xyzw(q) -> list[float]:
    return [q.x, q.y, q.z, q.w]


def assert_bits_equal(a: np.ndarray, b) -> None:
    b = np.asarray(b, dtype=np.float64).reshape(a.shape)
    assert a.dtype == np.float64 and a.shape == b.shape
    assert np.array_equal(a.view(np.uint64), b.view(np.uint64))


def check_pose(batch: cdr.PoseBatch, msgs: list) -> None:
    assert batch.stamp_ns.dtype == np.int64
    assert batch.stamp_ns.tolist() == [stamp_of(m.header) for m in msgs]
    assert_bits_equal(batch.pos, [xyz(m.pose.position) for m in msgs])
    assert_bits_equal(batch.quat_xyzw, [xyzw(m.pose.orientation) for m in msgs])
    assert batch.frame_id.tolist() == [m.header.frame_id for m in msgs]


def check_wrench(batch: cdr.WrenchBatch, msgs: list) -> None:
    assert batch.stamp_ns.tolist() == [stamp_of(m.header) for m in msgs]
    assert_bits_equal(batch.force, [xyz(m.wrench.force) for m in msgs])
    assert_bits_equal(batch.torque, [xyz(m.wrench.torque) for m in msgs])
    assert batch.frame_id.tolist() == [m.header.frame_id for m in msgs]


def check_transforms(batch: cdr.TransformBatch, transforms: list) -> None:
    assert batch.stamp_ns.tolist() == [stamp_of(t.header) for t in transforms]
    assert_bits_equal(batch.pos, [xyz(t.transform.translation) for t in transforms])
    assert_bits_equal(batch.quat_xyzw, [xyzw(t.transform.rotation) for t in transforms])
    assert batch.frame_id.tolist() == [t.header.frame_id for t in transforms]
    assert batch.child_frame_id.tolist() == [t.child_frame_id for t in transforms]


@pytest.fixture(scope="module")
def recording(tmp_path_factory) -> dict:
    path = tmp_path_factory.mktemp("cdr") / "rec.mcap"
    rng = np.random.default_rng(7)
    with Ros2McapWriter(path) as w:
        for k, frame in enumerate(FRAMES * 2):
            v = rng.normal(size=7)
            v[k % 7] = SPECIAL[k % len(SPECIAL)]
            stamp = 1_700_000_000_123_456_789 + k * 1_000_003
            w.write_pose("/pose", stamp, v[:3], v[3:], frame_id=frame)
            w.write_wrench("/wrench", stamp, v[:3], v[3:6], frame_id=frame)
            w.write_transform("/obj", stamp, v[:3], v[3:], frame, FRAMES[-1 - k % 7])
            # the wanted child "cube" at position k % 4 (3: absent), another frame around it
            others = [
                (rng.normal(size=3), rng.normal(size=4), frame, f"o{j}" * j) for j in range(3)
            ]
            cube = (v[:3], v[3:], FRAMES[k % 7], "cube")
            items = others[: k % 4] + ([cube] if k % 4 < 3 else []) + others[k % 4 :]
            w.write_tf("/tf", stamp, items)
    return read_topics(path.read_bytes())


def test_pose_wrench_transform_match_generic_decoder(recording):
    raw, msgs = recording["/pose"]
    batch = cdr.decode_pose_stamped(raw)
    check_pose(batch, msgs)
    assert batch.frame_ids == tuple(sorted(FRAMES))
    assert len(batch) == len(FRAMES) * 2
    check_wrench(cdr.decode_wrench_stamped(recording["/wrench"][0]), recording["/wrench"][1])
    raw, msgs = recording["/obj"]
    tb = cdr.decode_transform_stamped(raw)
    check_transforms(tb, msgs)
    assert tb.msg_index.tolist() == list(range(len(raw)))


def test_tf_selects_the_child_wherever_it_is(recording):
    raw, msgs = recording["/tf"]
    batch = cdr.decode_tf_message(raw, "cube")
    expected = [
        (i, t) for i, m in enumerate(msgs) for t in m.transforms if t.child_frame_id == "cube"
    ]
    assert len(expected) == 11  # absent from 3 of the 14 messages
    check_transforms(batch, [t for _, t in expected])
    assert batch.msg_index.tolist() == [i for i, _ in expected]
    assert batch.child_frame_ids == ("cube",)
    # a child that occurs in several messages with varying parents; and an empty child id
    sub = cdr.decode_tf_message(raw, "o2o2")
    check_transforms(sub, [t for m in msgs for t in m.transforms if t.child_frame_id == "o2o2"])
    assert len(cdr.decode_tf_message(raw, "")) == len(msgs)
    none = cdr.decode_tf_message(raw, "nothing")
    assert len(none) == 0 and none.pos.shape == (0, 3) and none.child_frame_ids == ()


class HandCdr:
    """Minimal independent CDR encoder, either endianness."""

    def __init__(self, big: bool):
        self.e = ">" if big else "<"
        self.b = bytearray(b"\x00\x00\x00\x00" if big else b"\x00\x01\x00\x00")

    def align(self, n: int) -> "HandCdr":
        while (len(self.b) - 4) % n:
            self.b.append(0)
        return self

    def u32(self, v: int) -> "HandCdr":
        self.align(4).b += struct.pack(self.e + "I", v)
        return self

    def stamp(self, sec: int, nanosec: int) -> "HandCdr":
        self.align(4).b += struct.pack(self.e + "iI", sec, nanosec)
        return self

    def string(self, s: str) -> "HandCdr":
        raw = s.encode()
        self.u32(len(raw) + 1).b += raw + b"\0"
        return self

    def f64(self, *values: float) -> "HandCdr":
        self.align(8).b += struct.pack(self.e + f"{len(values)}d", *values)
        return self

    def bytes(self) -> bytes:
        return bytes(self.b)


def hand_pose(big, sec, nanosec, frame, v):
    return HandCdr(big).stamp(sec, nanosec).string(frame).f64(*v).bytes()


def hand_transform(big, sec, nanosec, frame, child, v):
    return HandCdr(big).stamp(sec, nanosec).string(frame).string(child).f64(*v).bytes()


def hand_tf(big, items):
    h = HandCdr(big).u32(len(items))
    for sec, nanosec, frame, child, v in items:
        h.stamp(sec, nanosec).string(frame).string(child).f64(*v)
    return h.bytes()


def test_big_endian_and_mixed_endianness():
    v = [1.5, -2.25, 3e-310, -0.0, 0.5, 0.5, 0.5]
    cases = [
        (k % 2 == 0, k - 3, 999_999_999 - k, f, [x + k for x in v]) for k, f in enumerate(FRAMES)
    ]
    poses = [hand_pose(*c) for c in cases]
    assert poses[0][:2] == b"\x00\x00"
    dec = generic_decoder(names.POSE_STAMPED)
    check_pose(cdr.decode_pose_stamped(poses), [dec(p) for p in poses])
    dec = generic_decoder(names.WRENCH_STAMPED)
    wrenches = [hand_pose(big, s, ns, f, vals[:6]) for big, s, ns, f, vals in cases]
    check_wrench(cdr.decode_wrench_stamped(wrenches), [dec(p) for p in wrenches])
    dec = generic_decoder(names.TRANSFORM_STAMPED)
    trs = [hand_transform(big, s, ns, f, f[:2], vals) for big, s, ns, f, vals in cases]
    check_transforms(cdr.decode_transform_stamped(trs), [dec(p) for p in trs])
    dec = generic_decoder(names.TF_MESSAGE)
    tfs = [
        hand_tf(big, [(s, ns, "w", "x" * k, vals), (s + 1, ns, f, "tool", vals[::-1])])
        for k, (big, s, ns, f, vals) in enumerate(cases)
    ]
    expected = [t for p in tfs for t in dec(p).transforms if t.child_frame_id == "tool"]
    check_transforms(cdr.decode_tf_message(tfs, "tool"), expected)


def test_negative_seconds_and_trailing_padding():
    payloads = [
        hand_pose(False, -5, 250_000_000, "w", range(7)) + b"\0\0\0",
        hand_pose(True, -1, 0, "w", range(7)),
    ]
    batch = cdr.decode_pose_stamped(payloads)
    assert batch.stamp_ns.tolist() == [-4_750_000_000, -1_000_000_000]


def test_utf8_and_long_frame_ids():
    frames = ["wörld", "x" * 300, "x" * 300, "base"]  # > 256 bytes takes the non-gathered path
    payloads = [hand_pose(False, 1, k, f, range(7)) for k, f in enumerate(frames)]
    batch = cdr.decode_pose_stamped(payloads)
    assert batch.frame_id.tolist() == frames
    assert batch.frame_ids == ("base", "wörld", "x" * 300)
    assert batch.frame_index.tolist() == [1, 2, 2, 0]


def test_nul_inside_strings_read_as_mcap_ros2_reads_them():
    frames = ["a\0", "a", "a\0b", "a"]
    payloads = [hand_transform(False, 1, k, f, f, range(7)) for k, f in enumerate(frames)]
    dec = generic_decoder(names.TRANSFORM_STAMPED)
    check_transforms(cdr.decode_transform_stamped(payloads), [dec(p) for p in payloads])


def test_empty_batches():
    p = cdr.decode_pose_stamped([])
    assert p.pos.shape == (0, 3) and p.quat_xyzw.shape == (0, 4) and p.frame_ids == ()
    assert cdr.decode_wrench_stamped([]).torque.shape == (0, 3)
    assert cdr.decode_transform_stamped([]).child_frame_id.shape == (0,)
    assert cdr.decode_tf_message([], "a").stamp_ns.dtype == np.int64


def test_batches_are_frozen_and_read_only():
    batch = cdr.decode_pose_stamped([hand_pose(False, 1, 2, "w", range(7))])
    with pytest.raises(AttributeError):
        batch.pos = None
    with pytest.raises(ValueError, match="read-only"):
        batch.pos[0, 0] = 1.0


@settings(max_examples=60, deadline=None)
@given(
    st.lists(
        st.tuples(
            st.booleans(),
            st.integers(-(2**31), 2**31 - 1),
            st.integers(0, 2**32 - 1),
            st.text(max_size=20),
            st.text(max_size=20),
            st.lists(st.floats(allow_nan=False, width=64), min_size=7, max_size=7),
        ),
        max_size=8,
    )
)
def test_transform_stamped_property(cases):
    payloads = [hand_transform(*c) for c in cases]
    dec = generic_decoder(names.TRANSFORM_STAMPED)
    check_transforms(cdr.decode_transform_stamped(payloads), [dec(p) for p in payloads])


_transform = st.tuples(
    st.integers(-(2**31), 2**31 - 1),
    st.integers(0, 2**32 - 1),
    st.text(max_size=9),
    st.sampled_from(["", "c", "cube", "cubes", "xcube"]),
    st.lists(st.floats(width=64), min_size=7, max_size=7),  # NaN too: bits must survive
)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.booleans(), st.lists(_transform, max_size=4)), max_size=6))
def test_tf_message_property(messages):
    payloads = [hand_tf(big, items) for big, items in messages]
    dec = generic_decoder(names.TF_MESSAGE)
    for child in ("cube", ""):
        expected = [t for p in payloads for t in dec(p).transforms if t.child_frame_id == child]
        check_transforms(cdr.decode_tf_message(payloads, child), expected)


# --- errors ------------------------------------------------------------------


GOOD = hand_pose(False, 1, 2, "abc", range(7))


@pytest.mark.parametrize(
    "bad, match",
    [
        (
            b"\x00\x01",
            r"message 2: payload of 2 bytes is shorter than the 4-byte CDR encapsulation header",
        ),
        (
            b"\x00\x03\x00\x00" + GOOD[4:],
            r"message 2: encapsulation 0x00 0x03 \(PL_CDR_LE\) is not supported; expected CDR_LE \(0x00 0x01\) or CDR_BE \(0x00 0x00\)",
        ),
        (
            b"\x00\x07\x00\x00" + GOOD[4:],
            r"message 2: encapsulation 0x00 0x07 \(CDR2_LE\) is not supported",
        ),
        (
            GOOD[:14],
            r"message 2: payload of 14 bytes is truncated in header \(the layout needs 16 bytes\)",
        ),
        (
            GOOD[:18],
            r"message 2: payload of 18 bytes is truncated in header.frame_id \(the layout needs 20 bytes\)",
        ),
        (
            GOOD[:-1],
            r"message 2: payload of 75 bytes is truncated in pose \(the layout needs 76 bytes\)",
        ),
        (
            GOOD[:12] + b"\xff\xff\xff\xff" + GOOD[16:],
            r"message 2: .* truncated in header.frame_id \(the layout needs 4294967311 bytes\)",
        ),
    ],
    ids=["short", "pl_cdr", "cdr2", "header", "frame_id", "pose", "huge_length"],
)
def test_pose_errors_name_first_bad_message(bad, match):
    payloads = [GOOD, GOOD, bad, GOOD[:3]]  # message 3 is bad too: the first one is reported
    with pytest.raises(InputError, match=r"^rec\.mcap: geometry_msgs/msg/PoseStamped " + match):
        cdr.decode_pose_stamped(payloads, source="rec.mcap")


def test_transform_and_wrench_truncation():
    tr = hand_transform(True, 1, 2, "abc", "child", range(7))
    with pytest.raises(
        InputError,
        match=r"TransformStamped message 1: payload of 22 bytes is truncated in child_frame_id \(the layout needs 24 bytes\)",
    ):
        cdr.decode_transform_stamped([tr, tr[:22]])
    with pytest.raises(InputError, match=r"TransformStamped message 0: .* truncated in transform"):
        cdr.decode_transform_stamped([tr[:-8], tr])
    wr = HandCdr(False).stamp(1, 2).string("w").f64(*range(6)).bytes()
    with pytest.raises(
        InputError,
        match=r"WrenchStamped message 0: payload of 67 bytes is truncated in wrench \(the layout needs 68 bytes\)",
    ):
        cdr.decode_wrench_stamped([wr[:-1]])


def test_vector3_and_string_match_generic_decoder(tmp_path):
    path = tmp_path / "v.mcap"
    rng = np.random.default_rng(3)
    texts = ["", "a", '{"index":1,"name":"passes"}', "ψ₂ … ü", "abcdefgh" * 40]
    with Ros2McapWriter(path) as w:
        for k, frame in enumerate(FRAMES * 2):
            v = rng.normal(size=3)
            v[k % 3] = SPECIAL[k % len(SPECIAL)]
            w.write_vector3("/vec", 1_700_000_000_123_456_789 + k * 1_000_003, v, frame_id=frame)
        for k, text in enumerate(texts):
            w.write_string("/str", 1_700_000_000 + k, text)
    topics = read_topics(path.read_bytes())
    raw, msgs = topics["/vec"]
    batch = cdr.decode_vector3_stamped(raw)
    assert batch.stamp_ns.tolist() == [stamp_of(m.header) for m in msgs]
    assert_bits_equal(batch.vector, [xyz(m.vector) for m in msgs])
    assert batch.frame_id.tolist() == [m.header.frame_id for m in msgs]
    assert not batch.vector.flags.writeable
    raw, msgs = topics["/str"]
    assert cdr.decode_string(raw) == [m.data for m in msgs] == texts
    big = HandCdr(True).string("big-endian").bytes()
    assert cdr.decode_string([big]) == ["big-endian"]
    assert_bits_equal(cdr.decode_vector3_stamped([HandCdr(True).stamp(1, 2).string("f").f64(1, 2, 3).bytes()]).vector,
                      [1.0, 2.0, 3.0])


def test_vector3_and_string_errors():
    vec = HandCdr(False).stamp(1, 2).string("f").f64(1, 2, 3).bytes()
    with pytest.raises(InputError, match=r"^r\.mcap: geometry_msgs/msg/Vector3Stamped message 1: payload of 43 bytes"
                                         r" is truncated in vector \(the layout needs 44 bytes\)"):
        cdr.decode_vector3_stamped([vec, vec[:-1]], source="r.mcap")
    text = HandCdr(False).string("hello").bytes()
    with pytest.raises(InputError, match=r"std_msgs/msg/String message 1: payload of 12 bytes is truncated in data"):
        cdr.decode_string([text, text[:-2]])
    with pytest.raises(InputError, match=r"String message 0: encapsulation 0x00 0x03 \(PL_CDR_LE\)"):
        cdr.decode_string([b"\x00\x03" + text[2:]])
    with pytest.raises(InputError, match=r"String message 0: data is not valid UTF-8"):
        cdr.decode_string([HandCdr(False).u32(3).bytes() + b"\xff\xfe\0"])


def test_tf_errors():
    tf = hand_tf(False, [(1, 2, "w", "a", range(7)), (1, 2, "w", "cube", range(7))])
    with pytest.raises(
        InputError,
        match=r"TFMessage message 1: payload of \d+ bytes is truncated in transforms\[1\]",
    ):
        cdr.decode_tf_message([tf, tf[:-1]], "cube")
    with pytest.raises(
        InputError, match=r"TFMessage message 0: payload of 6 bytes is truncated in transforms$"
    ):
        cdr.decode_tf_message([tf[:6]], "cube")
    with pytest.raises(
        InputError, match=r"TFMessage message 0: encapsulation 0x00 0x02 \(PL_CDR_BE\)"
    ):
        cdr.decode_tf_message([b"\x00\x02" + tf[2:]], "cube")
    bad_utf8 = hand_pose(False, 1, 2, "w", range(7)).replace(b"w\0", b"\xff\0")
    with pytest.raises(
        InputError, match=r"PoseStamped message 1: header.frame_id is not valid UTF-8"
    ):
        cdr.decode_pose_stamped([GOOD, bad_utf8])


# --- JSON --------------------------------------------------------------------


def test_json_decoding_matches_cdr_decoding(tmp_path):
    rng = np.random.default_rng(3)
    files = {}
    for cls in (Ros2McapWriter, JsonMcapWriter):
        path = tmp_path / f"{cls.__name__}.mcap"
        rng = np.random.default_rng(3)
        with cls(path) as w:
            for k, frame in enumerate(FRAMES):
                v = rng.normal(size=7)
                v[k % 7] = SPECIAL[k % len(SPECIAL)]
                stamp = 1_000_000_000 * k + 17
                w.write_pose("/pose", stamp, v[:3], v[3:], frame_id=frame)
                w.write_wrench("/wrench", stamp, v[:3], v[3:6], frame_id=frame)
                w.write_transform("/obj", stamp, v[:3], v[3:], frame, "cube")
                w.write_tf(
                    "/tf",
                    stamp,
                    [(v[3:6], v[:4], "w", "a"), (v[:3], v[3:], frame, "cube")][: 1 + k % 2],
                )
        with open(path, "rb") as f:
            raw: dict[str, list[bytes]] = {}
            for _, channel, message in make_reader(f).iter_messages(log_time_order=False):
                raw.setdefault(channel.topic, []).append(message.data)
        files[cls] = raw
    c, j = files[Ros2McapWriter], files[JsonMcapWriter]
    pairs = [
        (
            cdr.decode_pose_stamped(c["/pose"]),
            cdr.decode_json(names.POSE_STAMPED, j["/pose"]),
            ("pos", "quat_xyzw"),
        ),
        (
            cdr.decode_wrench_stamped(c["/wrench"]),
            cdr.decode_json("geometry_msgs/WrenchStamped", j["/wrench"]),
            ("force", "torque"),
        ),
        (
            cdr.decode_transform_stamped(c["/obj"]),
            cdr.decode_json(names.TRANSFORM_STAMPED, j["/obj"]),
            ("pos", "quat_xyzw"),
        ),
        (
            cdr.decode_tf_message(c["/tf"], "cube"),
            cdr.decode_json(names.TF_MESSAGE, j["/tf"], "cube"),
            ("pos", "quat_xyzw"),
        ),
    ]
    for a, b, fields in pairs:
        assert type(a) is type(b) and len(a) == len(b) > 0
        assert np.array_equal(a.stamp_ns, b.stamp_ns)
        for name in fields:
            assert_bits_equal(getattr(b, name), getattr(a, name))
        assert a.frame_ids == b.frame_ids and np.array_equal(a.frame_index, b.frame_index)
        if isinstance(a, cdr.TransformBatch):
            assert a.child_frame_ids == b.child_frame_ids
            assert np.array_equal(a.msg_index, b.msg_index)
    assert cdr.decode_json(names.TF_MESSAGE, j["/tf"], "cube").msg_index.tolist() == [1, 3, 5]
    assert len(cdr.decode_json(names.TRANSFORM_STAMPED, j["/obj"], child_frame="other")) == 0


@pytest.mark.parametrize(
    "type_name, payload, child, match",
    [
        (
            names.POSE_STAMPED,
            b"{not json",
            None,
            r"PoseStamped message 1: payload is not valid JSON",
        ),
        (
            names.POSE_STAMPED,
            b'{"header": {"stamp": {"sec": 1, "nanosec": 0}, "frame_id": "w"}}',
            None,
            r"PoseStamped message 1: field pose.position.x is missing",
        ),
        (
            names.WRENCH_STAMPED,
            b'{"header": {"stamp": {"sec": 1.5, "nanosec": 0}, "frame_id": "w"}}',
            None,
            r"WrenchStamped message 1: field header.stamp.sec: expected an integer, got 1.5",
        ),
        (
            names.TF_MESSAGE,
            b'{"transforms": [{"child_frame_id": "c", "header": {"stamp": {"sec": 1, "nanosec": 0}, "frame_id": 3}}]}',
            "c",
            r"TFMessage message 1: field transforms\[0\].header.frame_id: expected a string, got 3",
        ),
        (names.TF_MESSAGE, b'{"transforms": {}}', "c", r"field transforms: expected an array"),
        (
            names.TF_MESSAGE,
            b"{}",
            None,
            r"child_frame: required to select transforms from tf2_msgs/msg/TFMessage",
        ),
        (
            names.POSE_STAMPED,
            b"{}",
            "c",
            r"child_frame: does not apply to geometry_msgs/msg/PoseStamped",
        ),
        (
            "sensor_msgs/msg/Imu",
            b"{}",
            None,
            r"type_name: expected one of \[.*\], got 'sensor_msgs/msg/Imu'",
        ),
    ],
)
def test_json_errors(type_name, payload, child, match):
    good = {
        names.POSE_STAMPED: b'{"header":{"stamp":{"sec":1,"nanosec":0},"frame_id":"w"},"pose":{"position":{"x":0,"y":0,"z":0},"orientation":{"x":0,"y":0,"z":0,"w":1}}}',
        names.WRENCH_STAMPED: b'{"header":{"stamp":{"sec":1,"nanosec":0},"frame_id":"w"},"wrench":{"force":{"x":0,"y":0,"z":0},"torque":{"x":0,"y":0,"z":0}}}',
        names.TF_MESSAGE: b'{"transforms":[]}',
    }.get(type_name, b"{}")
    with pytest.raises(InputError, match=match):
        cdr.decode_json(type_name, [good, payload], child)
