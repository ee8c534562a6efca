"""Read an MCAP recording (ROS 2 CDR or JSON messages) into a :class:`RawRecording`.

The file is read sequentially with mcap's streaming reader, chunks are
decompressed here and their records walked with :mod:`struct`, keeping only the
payloads of the configured topics; payloads are then decoded in bulk
(:mod:`lfdpipe.ingest.cdr`). Reading sequentially needs no summary section, so
a truncated file (a recorder that crashed) yields every message of its
complete chunks; the reader stops at the first incomplete or corrupt record.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field
from io import BytesIO
from pathlib import Path
from typing import Any

import numpy as np

from lfdpipe.config import IngestConfig
from lfdpipe.errors import InputError
from lfdpipe.ingest import cdr
from lfdpipe.ingest.streams import RawRecording, RawStream
from lfdpipe.rotations import xyzw_to_wxyz

POSE_STAMPED = "geometry_msgs/msg/PoseStamped"
WRENCH_STAMPED = "geometry_msgs/msg/WrenchStamped"
TRANSFORM_STAMPED = "geometry_msgs/msg/TransformStamped"
TF_MESSAGE = "tf2_msgs/msg/TFMessage"
OBJECT_TYPES = (POSE_STAMPED, TRANSFORM_STAMPED, TF_MESSAGE)
EE_POSE_TYPES = (POSE_STAMPED, TRANSFORM_STAMPED)
WRENCH_TYPES = (WRENCH_STAMPED,)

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


def _decode(path: Path, data: TopicData, child_frame: str | None, time_source: str,
            role_key: str, allowed: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
    """Decode one topic to (stamps_ns int64 (n,), values (n, 7 or 6))."""
    if data.schema_name not in allowed:
        raise InputError(path, f"topic {data.topic!r} ({role_key}) has type {data.schema_name or 'unknown'!r},"
                               f" expected {' or '.join(allowed)}")
    if data.encoding not in ("cdr", "json"):
        raise InputError(path, f"topic {data.topic!r} has message encoding {data.encoding!r},"
                               f" expected 'cdr' (ROS 2) or 'json'")
    if data.schema_name == TF_MESSAGE and child_frame is None:
        raise InputError(path, f"topic {data.topic!r} carries tf2_msgs/msg/TFMessage: set"
                               f" {role_key.rsplit('.', 1)[0]}.child_frame to pick the transforms")
    try:
        if data.encoding == "json":
            batch = cdr.decode_json(data.schema_name, data.payloads, child_frame=child_frame)
        elif data.schema_name == POSE_STAMPED:
            batch = cdr.decode_pose_stamped(data.payloads)
        elif data.schema_name == WRENCH_STAMPED:
            batch = cdr.decode_wrench_stamped(data.payloads)
        elif data.schema_name == TRANSFORM_STAMPED:
            batch = cdr.decode_transform_stamped(data.payloads)
        else:
            batch = cdr.decode_tf_message(data.payloads, child_frame)
    except InputError as exc:
        raise InputError(path, f"topic {data.topic!r}: {exc.message}") from None

    keep = None
    if data.schema_name == TRANSFORM_STAMPED:
        if child_frame is not None:
            keep = np.asarray(batch.child_frame_id) == child_frame
        elif len(batch.child_frame_ids) > 1:
            raise InputError(path, f"topic {data.topic!r} ({role_key}) carries transforms of several child"
                                   f" frames {list(batch.child_frame_ids)}: set"
                                   f" {role_key.rsplit('.', 1)[0]}.child_frame to pick one")
    if time_source == "log":
        log_ns = np.asarray(data.log_ns, dtype=np.int64)
        stamps = log_ns[np.asarray(batch.msg_index)] if data.schema_name == TF_MESSAGE else log_ns
    else:
        stamps = np.asarray(batch.stamp_ns, dtype=np.int64)
    if data.schema_name == WRENCH_STAMPED:
        values = np.column_stack([batch.force, batch.torque])
    else:
        values = np.column_stack([batch.pos, xyzw_to_wxyz(batch.quat_xyzw)])
    if keep is not None:
        stamps, values = stamps[keep], values[keep]
    if stamps.size == 0:
        what = f" with child_frame_id {child_frame!r}" if child_frame else ""
        raise InputError(path, f"topic {data.topic!r} ({role_key}) has no messages{what}")
    return stamps, values


def read_mcap(path: Path, cfg: IngestConfig, recover: bool = False) -> RawRecording:
    """Read the configured topics of one MCAP file.

    Parameters
    ----------
    path : Path
    cfg : IngestConfig
    recover : bool
        Ingest the complete chunks of a truncated file (marked partial) instead of rejecting it.

    Raises
    ------
    InputError
        Naming the file: not an MCAP file, a missing topic or config key, a wrong
        message type, undecodable messages, or a truncated file without ``recover``.
    """
    from lfdpipe.ingest import WRENCH_HINT

    roles: list[tuple[str, str, str | None, str, tuple[str, ...]]] = []
    if cfg.ee.pose_topic is None:
        raise InputError(path, "ingest.ee.pose_topic is not set (needed for MCAP recordings)")
    if cfg.ee.force and cfg.ee.wrench_topic is None:
        raise InputError(path, "ingest.ee.wrench_topic is not set (needed for MCAP recordings with force)"
                               + WRENCH_HINT)
    roles.append(("ee_pose", cfg.ee.pose_topic, None, "ingest.ee.pose_topic", EE_POSE_TYPES))
    if cfg.ee.force:  # position-only recordings (force = false): the wrench topic is not read
        roles.append(("ee_wrench", cfg.ee.wrench_topic, None, "ingest.ee.wrench_topic", WRENCH_TYPES))
    for obj in cfg.objects:
        if obj.topic is None:
            raise InputError(path,
                             f"ingest.objects.{obj.name}.topic is not set (needed for MCAP recordings)")
        roles.append((obj.name, obj.topic, obj.child_frame, f"ingest.objects.{obj.name}.topic", OBJECT_TYPES))

    scan = scan_mcap(path, {r[1] for r in roles})
    decoded: dict[str, tuple[np.ndarray, np.ndarray, TopicData]] = {}
    for role, topic, child, key, allowed in roles:
        data = scan.topics.get(topic)
        if data is None or not data.payloads:
            present = ", ".join(f"{t} ({ty or '?'})" for t, ty in sorted(scan.types.items())) or "none"
            state = "has no messages" if topic in scan.types else "not found"
            where = "" if scan.complete else f" before the file breaks off ({scan.stop_reason})"
            hint = WRENCH_HINT if role == "ee_wrench" else ""
            raise InputError(path, f"topic {topic!r} ({key}) {state}{where}; topics present: {present}{hint}")
        stamps, values = _decode(path, data, child, cfg.time_source, key, allowed)
        decoded[role] = (stamps, values, data)

    pose_stamps = decoded["ee_pose"][0]
    epoch_ns = int(pose_stamps.min())
    notes: list[str] = []
    if not scan.complete:
        span = (int(pose_stamps.max()) - epoch_ns) / 1e9
        if not recover:
            raise InputError(path, f"{scan.stop_kind} MCAP ({scan.stop_reason}): {span:.1f} s of complete chunks"
                                   f" are recoverable; rerun with --recover to ingest them")
        notes.append(f"partial: recovered {span:.1f} s of complete chunks ({scan.stop_reason})")

    streams = {}
    for role, topic, child, _key, _allowed in roles:
        stamps, values, data = decoded[role]
        origin = topic if child is None else f"{topic}[{child}]"
        streams[role] = RawStream(role, origin, data.schema_name, (stamps - epoch_ns) / 1e9, values)
    extra: dict[str, Any] = {"mcap": {"profile": scan.profile, "library": scan.library,
                                      "complete": scan.complete, "stop_reason": scan.stop_reason,
                                      "time_source": cfg.time_source}}
    encodings = {decoded[r][2].encoding for r in decoded}
    fmt = "mcap/" + ("+".join(sorted(encodings)))
    return RawRecording(path=path, format=fmt, epoch_s=epoch_ns / 1e9, streams=streams,
                        partial=not scan.complete, notes=tuple(notes), extra_meta=extra)

