"""Raw payloads of chosen topics from one sequential pass over an MCAP file, and their bulk decoding.

Chunks are decompressed here and their records walked with :mod:`struct`, keeping only
the payloads of the wanted topics. Reading sequentially needs no summary section, so a
truncated file (a recorder that crashed) yields every message of its complete chunks;
the scan stops at the first incomplete or corrupt record. :func:`decode_topic` turns one
topic's payloads into a :mod:`lfdpipe.ros2.cdr` batch.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field
from io import BytesIO
from pathlib import Path

from lfdpipe.errors import InputError
from lfdpipe.ros2 import cdr
from lfdpipe.ros2.names import POSE_STAMPED, TF_MESSAGE, TRANSFORM_STAMPED, VECTOR3_STAMPED, WRENCH_STAMPED

_OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE = 0x03, 0x04, 0x05
_RECORD_HEADER = struct.Struct("<BQ")
_MESSAGE_HEADER = struct.Struct("<HIQQ")
_MESSAGE_HEADER_SIZE = _MESSAGE_HEADER.size  # 22 bytes: channel, sequence, log and publish time


@dataclass
class TopicData:
    """Raw payloads of one topic (all its channels), in file order."""

    topic: str
    schema_name: str
    encoding: str
    payloads: list[bytes] = field(default_factory=list)
    log_ns: list[int] = field(default_factory=list)


@dataclass
class McapScan:
    """What a sequential pass over an MCAP file found.

    ``complete`` is False when the file ended (or broke) before its footer;
    ``stop_reason`` then says why and ``stop_kind`` is ``"truncated"`` (the file
    ends early) or ``"corrupt"`` (a chunk fails its CRC or does not decompress).
    """

    topics: dict[str, TopicData]
    types: dict[str, str]
    complete: bool
    stop_reason: str | None
    stop_kind: str | None
    profile: str | None
    library: str | None


def _read_errors() -> tuple[type[BaseException], ...]:
    from mcap.exceptions import McapError

    errors: list[type[BaseException]] = [McapError, struct.error, OSError, EOFError, ValueError,
                                         RuntimeError]
    try:
        import zstandard

        errors.append(zstandard.ZstdError)
    except ImportError:  # pragma: no cover - zstandard is a dependency of mcap
        pass
    return tuple(errors)


def scan_mcap(path: Path, topics: set[str]) -> McapScan:
    """One sequential pass over ``path`` collecting the payloads of ``topics``.

    Raises
    ------
    InputError
        Empty file or not an MCAP file. A file that breaks off later is *not* an
        error here: the scan reports it as incomplete.
    """
    from mcap.data_stream import ReadDataStream
    from mcap.exceptions import InvalidMagic
    from mcap.records import Channel, Chunk, Footer, Header, Message, Schema
    from mcap.stream_reader import CRCValidationError, StreamReader, get_chunk_data_stream

    size = path.stat().st_size
    if size == 0:
        raise InputError(path, "empty file (expected an MCAP recording)")

    schemas: dict[int, Schema] = {}
    channel_topic: dict[int, str] = {}
    wanted: dict[int, TopicData] = {}
    found: dict[str, TopicData] = {}
    types: dict[str, str] = {}
    profile = library = None

    def add_channel(ch: Channel) -> None:
        schema = schemas.get(ch.schema_id)
        type_name = schema.name if schema is not None else ""
        channel_topic[ch.id] = ch.topic
        types.setdefault(ch.topic, type_name)
        if ch.topic in topics:
            data = found.setdefault(ch.topic, TopicData(ch.topic, type_name, ch.message_encoding))
            if (data.schema_name, data.encoding) != (type_name, ch.message_encoding):
                raise InputError(path, f"topic {ch.topic!r} is published with two types "
                                       f"({data.schema_name}/{data.encoding} and "
                                       f"{type_name}/{ch.message_encoding})")
            wanted[ch.id] = data

    def walk_chunk(buf: bytes) -> None:
        pos, end_all = 0, len(buf)
        unpack_record, unpack_message = _RECORD_HEADER.unpack_from, _MESSAGE_HEADER.unpack_from
        while pos < end_all:
            op, length = unpack_record(buf, pos)
            body = pos + 9
            end = body + length
            if end > end_all:
                raise struct.error("record runs past the end of its chunk")
            if op == _OP_MESSAGE:
                ch_id, _seq, log_time, _pub = unpack_message(buf, body)
                data = wanted.get(ch_id)
                if data is not None:
                    data.payloads.append(buf[body + _MESSAGE_HEADER_SIZE:end])
                    data.log_ns.append(log_time)
            elif op == _OP_CHANNEL:
                add_channel(Channel.read(ReadDataStream(BytesIO(buf[body:end]))))
            elif op == _OP_SCHEMA:
                s = Schema.read(ReadDataStream(BytesIO(buf[body:end])))
                schemas[s.id] = s
            pos = end

    complete, stop_reason, stop_kind = False, None, None
    with open(path, "rb") as fh:
        reader = StreamReader(fh, emit_chunks=True, record_size_limit=size)
        try:
            for record in reader.records:
                if isinstance(record, Chunk):
                    # CRCs are checked: a damaged zstd block can decompress into wrong values silently.
                    chunk_start = fh.tell()
                    try:
                        stream, n_bytes = get_chunk_data_stream(record, validate_crc=True)
                    except CRCValidationError:
                        stop_kind, stop_reason = "corrupt", f"chunk CRC mismatch before byte {chunk_start} of {size}"
                        break
                    except Exception as exc:  # the compression libraries raise their own types
                        stop_kind = "corrupt"
                        stop_reason = f"chunk does not decompress before byte {chunk_start} of {size} ({exc})"
                        break
                    walk_chunk(stream.read(n_bytes))
                elif isinstance(record, Message):
                    data = wanted.get(record.channel_id)
                    if data is not None:
                        data.payloads.append(record.data)
                        data.log_ns.append(record.log_time)
                elif isinstance(record, Channel):
                    if record.id not in channel_topic:
                        add_channel(record)
                elif isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Header):
                    profile, library = record.profile, record.library
                elif isinstance(record, Footer):
                    complete = True
        except InvalidMagic:
            if profile is None:
                raise InputError(path, "not an MCAP file (bad magic bytes)") from None
            stop_kind, stop_reason = "corrupt", "bad magic bytes at the end of the file"
        except _read_errors() as exc:
            if profile is None and not channel_topic:
                raise InputError(path, f"not a readable MCAP file ({type(exc).__name__}: {exc})") from None
            stop_kind, stop_reason = "truncated", f"{type(exc).__name__} after byte {fh.tell()} of {size}"
    return McapScan(found, types, complete, stop_reason, stop_kind, profile, library)


def decode_topic(path: Path, data: TopicData,
                 child_frame: str | None = None
                 ) -> cdr.PoseBatch | cdr.WrenchBatch | cdr.TransformBatch | cdr.Vector3Batch:
    """Decode the payloads of one scanned topic in bulk (CDR or JSON, by its encoding).

    ``child_frame`` selects the transforms of a ``TFMessage`` topic (required there) and
    of a JSON ``TransformStamped`` topic; a CDR ``TransformStamped`` batch keeps every row.

    Raises
    ------
    InputError
        Naming ``path`` and the topic: a type other than PoseStamped, WrenchStamped,
        TransformStamped or TFMessage (or CDR Vector3Stamped), or undecodable payloads.
    """
    try:
        if data.encoding == "json":
            return cdr.decode_json(data.schema_name, data.payloads, child_frame=child_frame)
        if data.schema_name == POSE_STAMPED:
            return cdr.decode_pose_stamped(data.payloads)
        if data.schema_name == WRENCH_STAMPED:
            return cdr.decode_wrench_stamped(data.payloads)
        if data.schema_name == TRANSFORM_STAMPED:
            return cdr.decode_transform_stamped(data.payloads)
        if data.schema_name == TF_MESSAGE:
            return cdr.decode_tf_message(data.payloads, child_frame)
        if data.schema_name == VECTOR3_STAMPED:
            return cdr.decode_vector3_stamped(data.payloads)
        raise InputError(None, f"type {data.schema_name or 'unknown'!r} has no bulk decoder")
    except InputError as exc:
        raise InputError(path, f"topic {data.topic!r}: {exc.message}") from None


__all__ = ["McapScan", "TopicData", "decode_topic", "scan_mcap"]
