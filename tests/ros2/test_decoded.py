"""lfdpipe.ros2.decoded.read_decoded and lfdpipe.ros2.scan.decode_topic on small written recordings."""

from __future__ import annotations

import numpy as np
import pytest

from lfdpipe.errors import InputError
from lfdpipe.ros2.decoded import read_decoded
from lfdpipe.ros2.names import NS_PER_S, POSE_STAMPED, STRING
from lfdpipe.ros2.scan import TopicData, decode_topic, scan_mcap
from lfdpipe.ros2.writer import Ros2McapWriter

T0 = 5 * NS_PER_S


def _write(path):
    with Ros2McapWriter(path) as w:
        w.write_string("/other", T0 - 10, "first of the file")
        w.write_joint_state("/js", T0 + 7, ["a", "b"], [0.1, 0.2], log_time_ns=T0 + 9)
        w.write_string("/phase", T0 + 20, "reach")
        w.write_string("/phase", T0 + 30, "press")
        w.write_pose_series("/pose", np.array([T0, T0 + 1]), np.zeros((2, 3)), np.tile([0, 0, 0, 1.0], (2, 1)))
    return path


def test_read_decoded_selected_topics_in_log_time_order(tmp_path):
    read = read_decoded(_write(tmp_path / "r.mcap"), ["/phase", "/js"])
    assert [(m.topic, m.log_time_ns) for m in read.messages] == [("/js", T0 + 9), ("/phase", T0 + 20),
                                                                  ("/phase", T0 + 30)]
    js = read.messages[0].msg
    assert list(js.name) == ["a", "b"] and list(js.position) == [0.1, 0.2]
    assert js.header.stamp.sec * NS_PER_S + js.header.stamp.nanosec == T0 + 7
    assert [m.msg.data for m in read.messages[1:]] == ["reach", "press"]
    assert read.start_ns == T0 - 10  # the file's first message, of any topic


@pytest.mark.parametrize("content", [b"not an mcap file at all", b"hi\n", b""])
def test_read_decoded_of_a_non_mcap_file_names_it(tmp_path, content):
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(content)  # also shorter than the 8 magic bytes
    with pytest.raises(InputError, match="not a readable MCAP recording") as info:
        read_decoded(bad, ["/phase"])
    assert info.value.source == str(bad)


def test_decode_topic_dispatches_by_type_and_names_the_topic(tmp_path):
    path = _write(tmp_path / "r.mcap")
    scan = scan_mcap(path, {"/pose", "/phase"})
    assert scan.complete and scan.types["/pose"] == POSE_STAMPED
    batch = decode_topic(path, scan.topics["/pose"])
    assert batch.stamp_ns.tolist() == [T0, T0 + 1]
    with pytest.raises(InputError, match=r"topic '/phase': type 'std_msgs/msg/String' has no bulk decoder"):
        decode_topic(path, scan.topics["/phase"])
    assert scan.topics["/phase"].schema_name == STRING
    with pytest.raises(InputError, match=r"topic '/t': .*truncated"):
        decode_topic(path, TopicData("/t", POSE_STAMPED, "cdr", [b"\x00\x01\x00\x00\x01"], [0]))
