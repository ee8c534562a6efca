"""Writing ROS 2 recordings as MCAP files (CDR or JSON encoded).

Used by the tests, the synthetic-demo generator and the simulator to produce
recordings that read like ``ros2 bag record -s mcap`` output.

Two writers share one API:

- :class:`Ros2McapWriter`: profile ``"ros2"``, message encoding ``"cdr"``
  (CDR_LE, as rmw writes it), schemas in the concatenated ``ros2msg`` text
  format (:data:`MSGDEFS`).
- :class:`JsonMcapWriter`: message encoding ``"json"``, schema encoding
  ``"jsonschema"`` (:data:`JSON_SCHEMAS`); field names exactly as in the ROS 2
  message (``header.stamp.sec``, ``pose.position.x``, ...).

Choices
-------
- **Times.** Every stamp is an integer number of nanoseconds. ``header.stamp``
  is split as ``sec = floor(stamp / 1e9)``, ``nanosec = stamp mod 1e9`` (ROS 2
  convention, so negative stamps keep ``0 <= nanosec < 1e9``); ``sec`` must fit
  int32. The MCAP log time (and publish time) defaults to the stamp and must
  be in ``[0, 2**64)``.
- **Order.** Each call writes its messages in non-decreasing log time (the
  series methods stable-sort by log time). Messages of different calls are
  written in call order: a caller interleaving topics is responsible for the
  global log-time order. MCAP readers do not require it (the indexed reader
  re-sorts by log time), but streaming consumers see call order.
- **Values** are written as given (quaternions are not normalised); the JSON
  writer rejects NaN and infinity, which JSON cannot represent.
- **Determinism.** Same calls, same bytes: the MCAP header holds a fixed
  library string (:data:`LIBRARY`, no version), nothing reads the wall clock,
  and no metadata record is written. Chunk compression uses the installed
  zstandard/lz4; identity across upgrades of those is only guaranteed with
  ``compression="none"``.
- **Errors.** If the ``with`` block raises, the file is closed without its
  summary and footer: readers see a truncated recording rather than a complete
  one.
"""

from __future__ import annotations

import io
import json
import os
import struct
from dataclasses import dataclass
from functools import lru_cache
from typing import IO, Any, Callable, Sequence

import numpy as np
from mcap.writer import CompressionType
from mcap.writer import Writer as McapWriter

from lfdpipe.errors import InputError
from lfdpipe.ros2.names import (
    CDR_LE_HEADER,
    JOINT_STATE,
    NS_PER_S,
    POSE_STAMPED,
    STRING,
    TF_MESSAGE,
    TRANSFORM_STAMPED,
    VECTOR3_STAMPED,
    WRENCH_STAMPED,
)

LIBRARY = "lfdpipe.ros2msg"
"""Library string of the MCAP header: fixed, so that files are reproducible (the name of
this module's former path, kept so that recordings stay byte-identical)."""

_INT32_MIN, _INT32_MAX = -(2**31), 2**31 - 1
_UINT64_MAX = 2**64 - 1

# ---------------------------------------------------------------------------
# ROS 2 message definitions

_SEPARATOR = "=" * 80

# Dependencies are named "pkg/Type" after "MSG:", as rosbag2 writes them;
# mcap_ros2 looks nested types up by that short name.
_PARTS = {
    "builtin_interfaces/Time": "int32 sec\nuint32 nanosec\n",
    "std_msgs/Header": "builtin_interfaces/Time stamp\nstring frame_id\n",
    "geometry_msgs/Point": "float64 x\nfloat64 y\nfloat64 z\n",
    "geometry_msgs/Vector3": "float64 x\nfloat64 y\nfloat64 z\n",
    "geometry_msgs/Quaternion": "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n",
    "geometry_msgs/Pose": "Point position\nQuaternion orientation\n",
    "geometry_msgs/Wrench": "Vector3 force\nVector3 torque\n",
    "geometry_msgs/Transform": "Vector3 translation\nQuaternion rotation\n",
    "geometry_msgs/TransformStamped": (
        "std_msgs/Header header\nstring child_frame_id\nTransform transform\n"
    ),
}

_HEADER_DEPS = ("std_msgs/Header", "builtin_interfaces/Time")
_TRANSFORM_DEPS = (
    "geometry_msgs/Transform",
    "geometry_msgs/Vector3",
    "geometry_msgs/Quaternion",
)


def _concatenate(top: str, deps: Sequence[str]) -> str:
    sections = [top] + [f"{_SEPARATOR}\nMSG: {dep}\n{_PARTS[dep]}" for dep in deps]
    return "\n".join(sections)


MSGDEFS: dict[str, str] = {
    POSE_STAMPED: _concatenate(
        "std_msgs/Header header\nPose pose\n",
        (*_HEADER_DEPS, "geometry_msgs/Pose", "geometry_msgs/Point", "geometry_msgs/Quaternion"),
    ),
    WRENCH_STAMPED: _concatenate(
        "std_msgs/Header header\nWrench wrench\n",
        (*_HEADER_DEPS, "geometry_msgs/Wrench", "geometry_msgs/Vector3"),
    ),
    TRANSFORM_STAMPED: _concatenate(
        _PARTS["geometry_msgs/TransformStamped"], (*_HEADER_DEPS, *_TRANSFORM_DEPS)
    ),
    TF_MESSAGE: _concatenate(
        "geometry_msgs/TransformStamped[] transforms\n",
        ("geometry_msgs/TransformStamped", *_HEADER_DEPS, *_TRANSFORM_DEPS),
    ),
    JOINT_STATE: _concatenate(
        "std_msgs/Header header\nstring[] name\nfloat64[] position\n"
        "float64[] velocity\nfloat64[] effort\n",
        _HEADER_DEPS,
    ),
    STRING: "string data\n",
    VECTOR3_STAMPED: _concatenate(
        "std_msgs/Header header\nVector3 vector\n",
        (*_HEADER_DEPS, "geometry_msgs/Vector3"),
    ),
}
"""Concatenated ``ros2msg`` definition text of each supported type, by type name.

``builtin_interfaces/Time`` is spelled out (``int32 sec``) because mcap_ros2's
built-in fallback reads ``sec`` as uint32.
"""

# ---------------------------------------------------------------------------
# JSON schemas (draft 2020-12) of the JSON encoding


def _obj(**props: dict) -> dict:
    return {"type": "object", "properties": props, "required": list(props)}


_NUMBER = {"type": "number"}
_TIME_SCHEMA = _obj(
    sec={"type": "integer", "minimum": _INT32_MIN, "maximum": _INT32_MAX},
    nanosec={"type": "integer", "minimum": 0, "maximum": 2**32 - 1},
)
_HEADER_SCHEMA = _obj(stamp=_TIME_SCHEMA, frame_id={"type": "string"})
_VEC3_SCHEMA = _obj(x=_NUMBER, y=_NUMBER, z=_NUMBER)
_QUAT_SCHEMA = _obj(x=_NUMBER, y=_NUMBER, z=_NUMBER, w=_NUMBER)
_TRANSFORM_STAMPED_SCHEMA = _obj(
    header=_HEADER_SCHEMA,
    child_frame_id={"type": "string"},
    transform=_obj(translation=_VEC3_SCHEMA, rotation=_QUAT_SCHEMA),
)
_NUMBERS = {"type": "array", "items": _NUMBER}


def _schema(type_name: str, body: dict) -> dict:
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": type_name,
        **body,
    }


JSON_SCHEMAS: dict[str, dict] = {
    POSE_STAMPED: _schema(
        POSE_STAMPED,
        _obj(header=_HEADER_SCHEMA, pose=_obj(position=_VEC3_SCHEMA, orientation=_QUAT_SCHEMA)),
    ),
    WRENCH_STAMPED: _schema(
        WRENCH_STAMPED,
        _obj(header=_HEADER_SCHEMA, wrench=_obj(force=_VEC3_SCHEMA, torque=_VEC3_SCHEMA)),
    ),
    TRANSFORM_STAMPED: _schema(TRANSFORM_STAMPED, _TRANSFORM_STAMPED_SCHEMA),
    TF_MESSAGE: _schema(
        TF_MESSAGE, _obj(transforms={"type": "array", "items": _TRANSFORM_STAMPED_SCHEMA})
    ),
    JOINT_STATE: _schema(
        JOINT_STATE,
        _obj(
            header=_HEADER_SCHEMA,
            name={"type": "array", "items": {"type": "string"}},
            position=_NUMBERS,
            velocity=_NUMBERS,
            effort=_NUMBERS,
        ),
    ),
    STRING: _schema(STRING, _obj(data={"type": "string"})),
    VECTOR3_STAMPED: _schema(VECTOR3_STAMPED, _obj(header=_HEADER_SCHEMA, vector=_VEC3_SCHEMA)),
}
"""JSON Schema of each supported type's JSON encoding, by type name."""

# ---------------------------------------------------------------------------
# CDR encoding (CDR_LE; alignment is relative to the byte after the 4-byte
# encapsulation header)

_ENCAPSULATION_LE = CDR_LE_HEADER
_STAMP = struct.Struct("<iI")
_U32 = struct.Struct("<I")
_F3 = struct.Struct("<3d")
_F6 = struct.Struct("<6d")
_F7 = struct.Struct("<7d")


def _pad(offset: int, size: int) -> bytes:
    return b"\0" * (-(offset - 4) % size)


@lru_cache(maxsize=256)
def _strings_block(strings: tuple[bytes, ...]) -> bytes:
    """CDR bytes of ``strings`` written at offset 12 (right after a header stamp),
    padded so that the next byte is 8-aligned (a float64 block follows)."""
    out = bytearray()
    offset = 12
    for s in strings:
        chunk = _pad(offset, 4) + _U32.pack(len(s) + 1) + s + b"\0"
        out += chunk
        offset += len(chunk)
    out += _pad(offset, 8)
    return bytes(out)


class _CdrBuilder:
    """Appends CDR_LE fields with their alignment padding."""

    __slots__ = ("parts", "offset")

    def __init__(self) -> None:
        self.parts: list[bytes] = [_ENCAPSULATION_LE]
        self.offset = 4

    def _add(self, data: bytes, align: int) -> None:
        pad = _pad(self.offset, align)
        self.parts.append(pad + data)
        self.offset += len(pad) + len(data)

    def stamp(self, sec: int, nanosec: int) -> None:
        self._add(_STAMP.pack(sec, nanosec), 4)

    def u32(self, value: int) -> None:
        self._add(_U32.pack(value), 4)

    def string(self, s: bytes) -> None:
        self._add(_U32.pack(len(s) + 1) + s + b"\0", 4)

    def float64s(self, values: Sequence[float]) -> None:
        if values:  # an empty sequence has no element to align
            self._add(struct.pack(f"<{len(values)}d", *values), 8)

    def getvalue(self) -> bytes:
        return b"".join(self.parts)


def _cdr_pose(sec: int, nanosec: int, frame: str, v7: Sequence[float]) -> bytes:
    return (
        _ENCAPSULATION_LE
        + _STAMP.pack(sec, nanosec)
        + _strings_block((frame.encode(),))
        + _F7.pack(*v7)
    )


def _cdr_wrench(sec: int, nanosec: int, frame: str, v6: Sequence[float]) -> bytes:
    return (
        _ENCAPSULATION_LE
        + _STAMP.pack(sec, nanosec)
        + _strings_block((frame.encode(),))
        + _F6.pack(*v6)
    )


def _cdr_vector3(sec: int, nanosec: int, frame: str, v3: Sequence[float]) -> bytes:
    return (
        _ENCAPSULATION_LE
        + _STAMP.pack(sec, nanosec)
        + _strings_block((frame.encode(),))
        + _F3.pack(*v3)
    )


def _cdr_transform(sec: int, nanosec: int, frame: str, child: str, v7: Sequence[float]) -> bytes:
    return (
        _ENCAPSULATION_LE
        + _STAMP.pack(sec, nanosec)
        + _strings_block((frame.encode(), child.encode()))
        + _F7.pack(*v7)
    )


def _cdr_tf(transforms: Sequence[tuple[int, int, str, str, Sequence[float]]]) -> bytes:
    b = _CdrBuilder()
    b.u32(len(transforms))
    for sec, nanosec, frame, child, v7 in transforms:
        b.stamp(sec, nanosec)
        b.string(frame.encode())
        b.string(child.encode())
        b.float64s(v7)
    return b.getvalue()


def _cdr_joint_state(
    sec: int,
    nanosec: int,
    frame: str,
    names: Sequence[str],
    arrays: Sequence[Sequence[float]],
) -> bytes:
    b = _CdrBuilder()
    b.stamp(sec, nanosec)
    b.string(frame.encode())
    b.u32(len(names))
    for name in names:
        b.string(name.encode())
    for values in arrays:
        b.u32(len(values))
        b.float64s(values)
    return b.getvalue()


def _cdr_string(text: str) -> bytes:
    b = _CdrBuilder()
    b.string(text.encode())
    return b.getvalue()


# ---------------------------------------------------------------------------
# JSON encoding


def _dumps(obj: Any) -> bytes:
    return json.dumps(obj, separators=(",", ":"), ensure_ascii=False, allow_nan=False).encode()


def _json_header(sec: int, nanosec: int, frame: str) -> dict:
    return {"stamp": {"sec": sec, "nanosec": nanosec}, "frame_id": frame}


def _xyz(v: Sequence[float]) -> dict:
    return {"x": v[0], "y": v[1], "z": v[2]}


def _xyzw(v: Sequence[float]) -> dict:
    return {"x": v[0], "y": v[1], "z": v[2], "w": v[3]}


def _json_transform_dict(sec: int, nanosec: int, frame: str, child: str, v7) -> dict:
    return {
        "header": _json_header(sec, nanosec, frame),
        "child_frame_id": child,
        "transform": {"translation": _xyz(v7[:3]), "rotation": _xyzw(v7[3:])},
    }


def _json_pose(sec, nanosec, frame, v7) -> bytes:
    return _dumps(
        {
            "header": _json_header(sec, nanosec, frame),
            "pose": {"position": _xyz(v7[:3]), "orientation": _xyzw(v7[3:])},
        }
    )


def _json_wrench(sec, nanosec, frame, v6) -> bytes:
    return _dumps(
        {
            "header": _json_header(sec, nanosec, frame),
            "wrench": {"force": _xyz(v6[:3]), "torque": _xyz(v6[3:])},
        }
    )


def _json_vector3(sec, nanosec, frame, v3) -> bytes:
    return _dumps({"header": _json_header(sec, nanosec, frame), "vector": _xyz(v3)})


def _json_transform(sec, nanosec, frame, child, v7) -> bytes:
    return _dumps(_json_transform_dict(sec, nanosec, frame, child, v7))


def _json_tf(transforms) -> bytes:
    return _dumps({"transforms": [_json_transform_dict(*t) for t in transforms]})


def _json_joint_state(sec, nanosec, frame, names, arrays) -> bytes:
    position, velocity, effort = arrays
    return _dumps(
        {
            "header": _json_header(sec, nanosec, frame),
            "name": list(names),
            "position": list(position),
            "velocity": list(velocity),
            "effort": list(effort),
        }
    )


def _json_string(text: str) -> bytes:
    return _dumps({"data": text})


@dataclass(frozen=True)
class _Codec:
    """How one writer encodes messages and schemas."""

    profile: str
    message_encoding: str
    schema_encoding: str
    schema_data: Callable[[str], bytes]
    finite: bool  # reject NaN / infinity
    pose: Callable[..., bytes]
    wrench: Callable[..., bytes]
    transform: Callable[..., bytes]
    tf: Callable[..., bytes]
    joint_state: Callable[..., bytes]
    string: Callable[..., bytes]
    vector3: Callable[..., bytes]


_CDR = _Codec(
    profile="ros2",
    message_encoding="cdr",
    schema_encoding="ros2msg",
    schema_data=lambda type_name: MSGDEFS[type_name].encode(),
    finite=False,
    pose=_cdr_pose,
    wrench=_cdr_wrench,
    transform=_cdr_transform,
    tf=_cdr_tf,
    joint_state=_cdr_joint_state,
    string=_cdr_string,
    vector3=_cdr_vector3,
)

_JSON = _Codec(
    profile="",
    message_encoding="json",
    schema_encoding="jsonschema",
    schema_data=lambda type_name: json.dumps(
        JSON_SCHEMAS[type_name], sort_keys=True, separators=(",", ":")
    ).encode(),
    finite=True,
    pose=_json_pose,
    wrench=_json_wrench,
    transform=_json_transform,
    tf=_json_tf,
    joint_state=_json_joint_state,
    string=_json_string,
    vector3=_json_vector3,
)

_COMPRESSION = {
    "zstd": CompressionType.ZSTD,
    "lz4": CompressionType.LZ4,
    "none": CompressionType.NONE,
}

# ---------------------------------------------------------------------------
# Writers


class _McapRecordingWriter:
    """Shared implementation of :class:`Ros2McapWriter` and :class:`JsonMcapWriter`."""

    _codec: _Codec

    def __init__(
        self,
        output: str | os.PathLike | IO[bytes],
        *,
        compression: str = "zstd",
        chunk_size: int = 1024 * 1024,
    ):
        if isinstance(output, (str, os.PathLike)):
            self._source: str = str(output)
        else:
            self._source = getattr(output, "name", None) or "<stream>"
        if compression not in _COMPRESSION:
            raise InputError(
                self._source,
                f"compression: expected one of {sorted(_COMPRESSION)}, got {compression!r}",
            )
        if not isinstance(chunk_size, int) or chunk_size <= 0:
            raise InputError(
                self._source, f"chunk_size: expected a positive number of bytes, got {chunk_size!r}"
            )
        if isinstance(output, (str, os.PathLike)):
            self._stream: IO[bytes] = open(output, "wb")
            self._owns_stream = True
        elif isinstance(output, io.RawIOBase):
            # mcap would wrap it in a BufferedWriter it never flushes.
            self._stream = io.BufferedWriter(output)
            self._owns_stream = False
        else:
            self._stream = output
            self._owns_stream = False
        try:
            self._writer = McapWriter(
                self._stream, chunk_size=chunk_size, compression=_COMPRESSION[compression]
            )
        except Exception:  # e.g. lz4 not installed
            if self._owns_stream:
                self._stream.close()
            raise
        self._writer.start(profile=self._codec.profile, library=LIBRARY)
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, list] = {}  # topic -> [channel id, type name, sequence]
        self._closed = False

    # -- context manager ----------------------------------------------------

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self._abandon()

    def close(self) -> None:
        """Write the summary and footer and close (or flush) the output. Idempotent."""
        if self._closed:
            return
        self._closed = True
        self._writer.finish()
        self._release()

    def _abandon(self) -> None:
        if not self._closed:
            self._closed = True
            self._release()

    def _release(self) -> None:
        if self._owns_stream:
            self._stream.close()
        else:
            self._stream.flush()

    # -- message methods ----------------------------------------------------

    def write_pose(
        self,
        topic: str,
        stamp_ns: int,
        pos,
        quat_xyzw,
        frame_id: str = "base",
        log_time_ns: int | None = None,
    ) -> None:
        """Write one ``geometry_msgs/msg/PoseStamped``.

        Parameters
        ----------
        topic : str
            Channel topic; bound to the message type on first use.
        stamp_ns : int
            ``header.stamp``, nanoseconds.
        pos : array_like, shape (3,), metres
            ``pose.position`` in ``frame_id``.
        quat_xyzw : array_like, shape (4,)
            ``pose.orientation`` as ``x, y, z, w`` (written as given, not normalised).
        frame_id : str
            ``header.frame_id``.
        log_time_ns : int, optional
            MCAP log time, nanoseconds; defaults to ``stamp_ns``.
        """
        channel = self._channel(topic, POSE_STAMPED)
        sec, nanosec = self._split_stamp(stamp_ns, "stamp_ns")
        v7 = self._vector(pos, 3, "pos") + self._vector(quat_xyzw, 4, "quat_xyzw")
        frame = self._frame(frame_id, "frame_id")
        payload = self._codec.pose(sec, nanosec, frame, v7)
        self._add(channel, self._log_time(log_time_ns, stamp_ns), payload)

    def write_wrench(
        self,
        topic: str,
        stamp_ns: int,
        force,
        torque,
        frame_id: str = "base",
        log_time_ns: int | None = None,
    ) -> None:
        """Write one ``geometry_msgs/msg/WrenchStamped``.

        Parameters
        ----------
        topic : str
            Channel topic; bound to the message type on first use.
        stamp_ns : int
            ``header.stamp``, nanoseconds.
        force : array_like, shape (3,), N
            ``wrench.force`` in ``frame_id``.
        torque : array_like, shape (3,), N·m
            ``wrench.torque`` in ``frame_id``.
        frame_id : str
            ``header.frame_id``.
        log_time_ns : int, optional
            MCAP log time, nanoseconds; defaults to ``stamp_ns``.
        """
        channel = self._channel(topic, WRENCH_STAMPED)
        sec, nanosec = self._split_stamp(stamp_ns, "stamp_ns")
        v6 = self._vector(force, 3, "force") + self._vector(torque, 3, "torque")
        frame = self._frame(frame_id, "frame_id")
        payload = self._codec.wrench(sec, nanosec, frame, v6)
        self._add(channel, self._log_time(log_time_ns, stamp_ns), payload)

    def write_vector3(
        self,
        topic: str,
        stamp_ns: int,
        vector,
        frame_id: str = "base",
        log_time_ns: int | None = None,
    ) -> None:
        """Write one ``geometry_msgs/msg/Vector3Stamped``.

        Parameters
        ----------
        topic : str
            Channel topic; bound to the message type on first use.
        stamp_ns : int
            ``header.stamp``, nanoseconds.
        vector : array_like, shape (3,)
            ``vector`` (x, y, z) in ``frame_id``, in the topic's unit.
        frame_id : str
            ``header.frame_id``.
        log_time_ns : int, optional
            MCAP log time, nanoseconds; defaults to ``stamp_ns``.
        """
        channel = self._channel(topic, VECTOR3_STAMPED)
        sec, nanosec = self._split_stamp(stamp_ns, "stamp_ns")
        v3 = self._vector(vector, 3, "vector")
        frame = self._frame(frame_id, "frame_id")
        payload = self._codec.vector3(sec, nanosec, frame, v3)
        self._add(channel, self._log_time(log_time_ns, stamp_ns), payload)

    def write_transform(
        self,
        topic: str,
        stamp_ns: int,
        pos,
        quat_xyzw,
        frame_id: str,
        child_frame_id: str,
        log_time_ns: int | None = None,
    ) -> None:
        """Write one ``geometry_msgs/msg/TransformStamped``.

        Parameters
        ----------
        topic : str
            Channel topic; bound to the message type on first use.
        stamp_ns : int
            ``header.stamp``, nanoseconds.
        pos : array_like, shape (3,), metres
            ``transform.translation``: origin of ``child_frame_id`` in ``frame_id``.
        quat_xyzw : array_like, shape (4,)
            ``transform.rotation`` as ``x, y, z, w`` (written as given).
        frame_id : str
            ``header.frame_id`` (parent frame).
        child_frame_id : str
            ``child_frame_id``.
        log_time_ns : int, optional
            MCAP log time, nanoseconds; defaults to ``stamp_ns``.
        """
        channel = self._channel(topic, TRANSFORM_STAMPED)
        sec, nanosec = self._split_stamp(stamp_ns, "stamp_ns")
        v7 = self._vector(pos, 3, "pos") + self._vector(quat_xyzw, 4, "quat_xyzw")
        frame = self._frame(frame_id, "frame_id")
        child = self._frame(child_frame_id, "child_frame_id")
        payload = self._codec.transform(sec, nanosec, frame, child, v7)
        self._add(channel, self._log_time(log_time_ns, stamp_ns), payload)

    def write_tf(
        self,
        topic: str,
        stamp_ns: int,
        transforms: Sequence[tuple[Any, Any, str, str]],
        log_time_ns: int | None = None,
    ) -> None:
        """Write one ``tf2_msgs/msg/TFMessage``.

        Parameters
        ----------
        topic : str
            Channel topic (usually ``/tf``); bound to the message type on first use.
        stamp_ns : int
            ``header.stamp`` of every transform in the message, nanoseconds.
        transforms : sequence of (pos, quat_xyzw, frame_id, child_frame_id)
            ``pos`` shape (3,) metres, ``quat_xyzw`` shape (4,); may be empty.
        log_time_ns : int, optional
            MCAP log time, nanoseconds; defaults to ``stamp_ns``.
        """
        channel = self._channel(topic, TF_MESSAGE)
        sec, nanosec = self._split_stamp(stamp_ns, "stamp_ns")
        items = []
        for k, item in enumerate(transforms):
            if len(item) != 4:
                raise InputError(
                    self._source,
                    f"transforms[{k}]: expected (pos, quat_xyzw, frame_id, child_frame_id), "
                    f"got {len(item)} items",
                )
            pos, quat, frame_id, child_frame_id = item
            v7 = self._vector(pos, 3, f"transforms[{k}].pos") + self._vector(
                quat, 4, f"transforms[{k}].quat_xyzw"
            )
            items.append(
                (
                    sec,
                    nanosec,
                    self._frame(frame_id, f"transforms[{k}].frame_id"),
                    self._frame(child_frame_id, f"transforms[{k}].child_frame_id"),
                    v7,
                )
            )
        self._add(channel, self._log_time(log_time_ns, stamp_ns), self._codec.tf(items))

    def write_joint_state(
        self,
        topic: str,
        stamp_ns: int,
        names: Sequence[str],
        position=(),
        velocity=(),
        effort=(),
        frame_id: str = "",
        log_time_ns: int | None = None,
    ) -> None:
        """Write one ``sensor_msgs/msg/JointState``.

        Parameters
        ----------
        topic : str
            Channel topic; bound to the message type on first use.
        stamp_ns : int
            ``header.stamp``, nanoseconds.
        names : sequence of str, length m
            Joint names.
        position, velocity, effort : array_like, shape (m,) or (0,)
            rad (or m), rad/s (or m/s), N·m (or N); each either one value per
            joint or empty, as ROS allows.
        frame_id : str
            ``header.frame_id`` (usually empty for joint states).
        log_time_ns : int, optional
            MCAP log time, nanoseconds; defaults to ``stamp_ns``.
        """
        channel = self._channel(topic, JOINT_STATE)
        sec, nanosec = self._split_stamp(stamp_ns, "stamp_ns")
        if isinstance(names, str):
            raise InputError(self._source, "names: expected a sequence of joint names, got one str")
        name_list = [self._frame(name, f"names[{k}]") for k, name in enumerate(names)]
        arrays = []
        for field, values in (("position", position), ("velocity", velocity), ("effort", effort)):
            arr = self._array(values, field)
            if arr.ndim != 1 or len(arr) not in (0, len(name_list)):
                raise InputError(
                    self._source,
                    f"{field}: expected {len(name_list)} values (one per name) or none, "
                    f"got shape {arr.shape}",
                )
            arrays.append(tuple(arr.tolist()))
        frame = self._frame(frame_id, "frame_id")
        payload = self._codec.joint_state(sec, nanosec, frame, name_list, arrays)
        self._add(channel, self._log_time(log_time_ns, stamp_ns), payload)

    def write_string(
        self, topic: str, stamp_ns: int, text: str, log_time_ns: int | None = None
    ) -> None:
        """Write one ``std_msgs/msg/String``.

        Parameters
        ----------
        topic : str
            Channel topic; bound to the message type on first use.
        stamp_ns : int
            Nanoseconds; the message has no header, so this is only the log time.
        text : str
            ``data``.
        log_time_ns : int, optional
            Overrides ``stamp_ns`` as the log time.
        """
        channel = self._channel(topic, STRING)
        if not isinstance(text, str):
            raise InputError(self._source, f"text: expected a str, got {type(text).__name__}")
        self._add(channel, self._log_time(log_time_ns, stamp_ns), self._codec.string(text))

    def write_pose_series(
        self,
        topic: str,
        stamps_ns,
        pos,
        quat_xyzw,
        frame_id: str = "base",
        log_times_ns=None,
    ) -> None:
        """Write n ``geometry_msgs/msg/PoseStamped``, stable-sorted by log time.

        Parameters
        ----------
        topic : str
            Channel topic; bound to the message type on first use.
        stamps_ns : array_like of int, shape (n,)
            ``header.stamp`` of each message, nanoseconds.
        pos : array_like, shape (n, 3), metres
            Positions in ``frame_id``.
        quat_xyzw : array_like, shape (n, 4)
            Orientations as ``x, y, z, w`` (written as given).
        frame_id : str
            ``header.frame_id`` of every message.
        log_times_ns : array_like of int, shape (n,), optional
            MCAP log times, nanoseconds; default ``stamps_ns``.
        """
        channel = self._channel(topic, POSE_STAMPED)
        self._write_series(
            channel,
            stamps_ns,
            log_times_ns,
            (("pos", pos, 3), ("quat_xyzw", quat_xyzw, 4)),
            self._frame(frame_id, "frame_id"),
            self._codec.pose,
        )

    def write_wrench_series(
        self,
        topic: str,
        stamps_ns,
        force,
        torque,
        frame_id: str = "base",
        log_times_ns=None,
    ) -> None:
        """Write n ``geometry_msgs/msg/WrenchStamped``, stable-sorted by log time.

        Parameters
        ----------
        topic : str
            Channel topic; bound to the message type on first use.
        stamps_ns : array_like of int, shape (n,)
            ``header.stamp`` of each message, nanoseconds.
        force : array_like, shape (n, 3), N
            Forces in ``frame_id``.
        torque : array_like, shape (n, 3), N·m
            Torques in ``frame_id``.
        frame_id : str
            ``header.frame_id`` of every message.
        log_times_ns : array_like of int, shape (n,), optional
            MCAP log times, nanoseconds; default ``stamps_ns``.
        """
        channel = self._channel(topic, WRENCH_STAMPED)
        self._write_series(
            channel,
            stamps_ns,
            log_times_ns,
            (("force", force, 3), ("torque", torque, 3)),
            self._frame(frame_id, "frame_id"),
            self._codec.wrench,
        )

    # -- internals ----------------------------------------------------------

    def _write_series(self, channel, stamps_ns, log_times_ns, blocks, frame, encode) -> None:
        stamps = self._int_array(stamps_ns, "stamps_ns")
        n = len(stamps)
        logs = stamps if log_times_ns is None else self._int_array(log_times_ns, "log_times_ns")
        if len(logs) != n:
            raise InputError(
                self._source, f"log_times_ns: expected {n} values (one per stamp), got {len(logs)}"
            )
        columns = []
        for field, values, width in blocks:
            arr = self._array(values, field)
            if arr.shape != (n, width):
                raise InputError(
                    self._source, f"{field}: expected shape ({n}, {width}), got {arr.shape}"
                )
            columns.append(arr)
        if n == 0:
            return
        sec, nanosec = np.divmod(stamps, NS_PER_S)
        if sec.min() < _INT32_MIN or sec.max() > _INT32_MAX:
            raise InputError(self._source, "stamps_ns: header.stamp.sec must fit int32")
        if logs.min() < 0:
            raise InputError(self._source, "log_times_ns: expected non-negative nanoseconds")
        order = np.argsort(logs, kind="stable")
        rows = np.hstack(columns)[order].tolist()
        for s, ns, log_time, row in zip(
            sec[order].tolist(), nanosec[order].tolist(), logs[order].tolist(), rows
        ):
            self._add(channel, log_time, encode(s, ns, frame, row))

    def _add(self, channel: list, log_time: int, payload: bytes) -> None:
        self._writer.add_message(
            channel_id=channel[0],
            log_time=log_time,
            data=payload,
            publish_time=log_time,
            sequence=channel[2],
        )
        channel[2] = (channel[2] + 1) & 0xFFFFFFFF

    def _channel(self, topic: str, type_name: str) -> list:
        if self._closed:
            raise InputError(self._source, f"topic {topic!r}: the writer is already closed")
        channel = self._channels.get(topic)
        if channel is None:
            if not isinstance(topic, str) or not topic:
                raise InputError(self._source, f"topic: expected a non-empty str, got {topic!r}")
            schema_id = self._schemas.get(type_name)
            if schema_id is None:
                schema_id = self._writer.register_schema(
                    type_name, self._codec.schema_encoding, self._codec.schema_data(type_name)
                )
                self._schemas[type_name] = schema_id
            channel_id = self._writer.register_channel(
                topic, self._codec.message_encoding, schema_id
            )
            channel = self._channels[topic] = [channel_id, type_name, 0]
        elif channel[1] != type_name:
            raise InputError(
                self._source,
                f"topic {topic!r}: already carries {channel[1]}, cannot write {type_name}",
            )
        return channel

    def _split_stamp(self, stamp_ns, field: str) -> tuple[int, int]:
        stamp = self._int(stamp_ns, field)
        sec, nanosec = divmod(stamp, NS_PER_S)
        if not _INT32_MIN <= sec <= _INT32_MAX:
            raise InputError(
                self._source,
                f"{field}: {stamp} ns is out of range (header.stamp.sec must fit int32)",
            )
        return sec, nanosec

    def _log_time(self, log_time_ns, stamp_ns) -> int:
        field = "stamp_ns" if log_time_ns is None else "log_time_ns"
        value = self._int(stamp_ns if log_time_ns is None else log_time_ns, field)
        if not 0 <= value <= _UINT64_MAX:
            raise InputError(
                self._source,
                f"{field}: the log time must be in [0, 2**64) ns, got {value} "
                "(pass log_time_ns for a negative stamp)",
            )
        return value

    def _int(self, value, field: str) -> int:
        if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
            raise InputError(
                self._source,
                f"{field}: expected an integer number of nanoseconds, got {type(value).__name__}",
            )
        return int(value)

    def _int_array(self, values, field: str) -> np.ndarray:
        arr = np.asarray(values)
        if arr.ndim != 1 or (arr.size and arr.dtype.kind not in "iu"):
            raise InputError(
                self._source,
                f"{field}: expected a 1-D array of integer nanoseconds, "
                f"got shape {arr.shape} dtype {arr.dtype}",
            )
        if arr.dtype.kind == "u" and arr.size and arr.max() > np.iinfo(np.int64).max:
            raise InputError(self._source, f"{field}: values must fit int64")
        return arr.astype(np.int64)

    def _array(self, values, field: str) -> np.ndarray:
        try:
            arr = np.asarray(values, dtype=np.float64)
        except (TypeError, ValueError):
            raise InputError(self._source, f"{field}: expected numbers") from None
        if self._codec.finite and not np.isfinite(arr).all():
            raise InputError(
                self._source,
                f"{field}: JSON cannot represent NaN or infinity; expected finite values",
            )
        return arr

    def _vector(self, values, width: int, field: str) -> tuple[float, ...]:
        arr = self._array(values, field)
        if arr.shape != (width,):
            raise InputError(
                self._source, f"{field}: expected {width} values, got shape {arr.shape}"
            )
        return tuple(arr.tolist())

    def _frame(self, value, field: str) -> str:
        if not isinstance(value, str):
            raise InputError(self._source, f"{field}: expected a str, got {type(value).__name__}")
        if "\0" in value:
            raise InputError(self._source, f"{field}: must not contain NUL characters")
        return value


class Ros2McapWriter(_McapRecordingWriter):
    """Write a ROS 2 MCAP recording: profile ``ros2``, CDR messages, ``ros2msg`` schemas.

    Parameters
    ----------
    output : str or PathLike or binary stream
        File to create (closed by :meth:`close`), or a writable binary stream
        (flushed, not closed).
    compression : {"zstd", "lz4", "none"}
        Chunk compression.
    chunk_size : int
        Uncompressed chunk size that triggers a new chunk, bytes.

    Notes
    -----
    Schema names are the ROS type names (``geometry_msgs/msg/PoseStamped``),
    schema data is :data:`MSGDEFS`; payloads are CDR_LE. Use as a context
    manager, or call :meth:`close`. See the module docstring for times,
    ordering and determinism.
    """

    _codec = _CDR


class JsonMcapWriter(_McapRecordingWriter):
    """Write an MCAP recording of JSON-encoded ROS 2 messages.

    Same parameters and methods as :class:`Ros2McapWriter`. Channels have
    message encoding ``json`` and schema encoding ``jsonschema``; the schema
    name is the ROS type name and its data :data:`JSON_SCHEMAS`. Messages are
    compact JSON objects with the ROS 2 field names; floats are written with
    Python's shortest round-trip repr, so they read back exactly.
    """

    _codec = _JSON


__all__ = [
    "JSON_SCHEMAS",
    "JsonMcapWriter",
    "LIBRARY",
    "MSGDEFS",
    "Ros2McapWriter",
]
