"""Generic decoding of a few topics of an MCAP recording (mcap_ros2 message objects).

For small or variable-layout topics (``std_msgs/msg/String``, ``sensor_msgs/msg/JointState``)
where the bulk decoders of :mod:`lfdpipe.ros2.cdr` do not apply.
"""

from __future__ import annotations

import os
import struct
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable

from lfdpipe.errors import InputError


@dataclass(frozen=True)
class DecodedMessage:
    """One message: its topic, MCAP log time (ns) and the decoded object (``msg.data``, ``msg.header`` ...)."""

    topic: str
    log_time_ns: int
    msg: Any


@dataclass(frozen=True)
class DecodedTopics:
    """What :func:`read_decoded` read.

    Attributes
    ----------
    messages : list of DecodedMessage
        Messages of the requested topics, in log-time order.
    start_ns : int or None
        Log time of the file's first message (any topic) per its summary statistics;
        ``None`` without statistics or messages.
    """

    messages: list[DecodedMessage]
    start_ns: int | None


def read_decoded(path: str | os.PathLike, topics: Iterable[str]) -> DecodedTopics:
    """Read and decode every message of ``topics`` with mcap_ros2.

    Raises
    ------
    InputError
        Naming ``path``: not a readable MCAP recording, or an undecodable message.
    """
    from mcap.exceptions import McapError
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    path = Path(path)
    messages: list[DecodedMessage] = []
    start_ns = None
    try:
        with open(path, "rb") as fh:
            reader = make_reader(fh, decoder_factories=[DecoderFactory()])
            summary = reader.get_summary()
            if summary is not None and summary.statistics is not None and summary.statistics.message_count:
                start_ns = int(summary.statistics.message_start_time)
            for _schema, channel, message, decoded in reader.iter_decoded_messages(topics=list(topics)):
                messages.append(DecodedMessage(channel.topic, int(message.log_time), decoded))
    except (McapError, OSError, ValueError, EOFError, struct.error) as exc:  # struct.error: shorter than the magic
        raise InputError(path, f"not a readable MCAP recording ({type(exc).__name__}: {exc})") from None
    return DecodedTopics(messages, start_ns)


__all__ = ["DecodedMessage", "DecodedTopics", "read_decoded"]
