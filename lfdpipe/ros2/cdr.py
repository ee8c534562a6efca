"""Bulk decoding of fixed-layout ROS 2 messages (CDR or JSON) into numpy arrays.

Generic decoding (mcap_ros2) builds Python objects per message (its cost:
``docs/data-contract.md``, "Decoding").
For the stamped geometry types the layout is fixed up to the string lengths,
so all payloads of one type are joined into one buffer and every field is
gathered with one fancy-indexing operation (no Python loop per message).

Layout (offsets from the payload start; CDR alignment is relative to the byte
after the 4-byte encapsulation header, i.e. an 8-aligned float64 sits at
``4 + 8k``)::

    0   encapsulation  0x00 0x01 (CDR_LE) or 0x00 0x00 (CDR_BE), 2 option bytes
    4   int32  header.stamp.sec
    8   uint32 header.stamp.nanosec
    12  uint32 len(frame_id) + 1, then the bytes and a NUL
        [TransformStamped: pad to 4, uint32 length + bytes of child_frame_id]
        pad to 8, then 3, 6 or 7 float64 (Vector3Stamped, WrenchStamped, the poses)

Choices
-------
- **Frames** are returned categorically: ``frame_ids`` is the sorted tuple of
  distinct ids and ``frame_index`` the int64 index of each row's id in it
  (``batch.frame_id`` gives the per-row strings). Strings are read as
  mcap_ros2 reads them: ``length - 1`` bytes of UTF-8 (a length of 0 or 1 is
  the empty string).
- **Endianness** may differ between payloads; each is decoded per its header.
  The option bytes (2–3) are ignored; PL_CDR and XCDR2 encapsulations are
  rejected.
- **Trailing bytes** after the layout (rmw pads payloads to 4 bytes) are ignored.
- **Times.** ``stamp_ns = sec * 1e9 + nanosec`` in int64, with ``sec`` signed
  (int32, as ``builtin_interfaces/Time`` defines it).
- Batch arrays are read-only.
"""

from __future__ import annotations

import json
import struct
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from lfdpipe.errors import InputError
from lfdpipe.ros2.names import (NS_PER_S, POSE_STAMPED, STRING, TF_MESSAGE, TRANSFORM_STAMPED, VECTOR3_STAMPED,
                                WRENCH_STAMPED)

_PAD = 64  # zero bytes after the joined payloads: fixed-size reads never run off the end
_MAX_GATHERED_STRING = 256  # longer strings are sliced in Python, not via a (n, width) matrix

Payloads = Sequence[bytes | bytearray | memoryview]


# ---------------------------------------------------------------------------
# Batches


def _freeze(*arrays: np.ndarray) -> None:
    for a in arrays:
        a.flags.writeable = False


class _StampedRows:
    """What every batch has: one row per message, ``stamp_ns`` and the header frame ids."""

    stamp_ns: np.ndarray
    frame_ids: tuple[str, ...]
    frame_index: np.ndarray

    def __len__(self) -> int:
        return len(self.stamp_ns)

    @property
    def frame_id(self) -> np.ndarray:
        """``header.frame_id`` (the parent frame for transforms) of each row, ndarray of object (str), shape (n,)."""
        return _per_row(self.frame_ids, self.frame_index)


@dataclass(frozen=True, eq=False)
class PoseBatch(_StampedRows):
    """Decoded ``geometry_msgs/msg/PoseStamped`` messages.

    Attributes
    ----------
    stamp_ns : ndarray of int64, shape (n,)
        ``header.stamp``, nanoseconds.
    pos : ndarray of float64, shape (n, 3), metres
        ``pose.position`` in the row's frame.
    quat_xyzw : ndarray of float64, shape (n, 4)
        ``pose.orientation`` as ``x, y, z, w`` (as recorded, not normalised).
    frame_ids : tuple of str
        Distinct ``header.frame_id`` values, sorted.
    frame_index : ndarray of int64, shape (n,)
        Index of each row's frame id in ``frame_ids``.
    """

    stamp_ns: np.ndarray
    pos: np.ndarray
    quat_xyzw: np.ndarray
    frame_ids: tuple[str, ...]
    frame_index: np.ndarray

    def __post_init__(self) -> None:
        _freeze(self.stamp_ns, self.pos, self.quat_xyzw, self.frame_index)


@dataclass(frozen=True, eq=False)
class WrenchBatch(_StampedRows):
    """Decoded ``geometry_msgs/msg/WrenchStamped`` messages.

    Attributes
    ----------
    stamp_ns : ndarray of int64, shape (n,)
        ``header.stamp``, nanoseconds.
    force : ndarray of float64, shape (n, 3), N
        ``wrench.force`` in the row's frame.
    torque : ndarray of float64, shape (n, 3), N·m
        ``wrench.torque`` in the row's frame.
    frame_ids : tuple of str
        Distinct ``header.frame_id`` values, sorted.
    frame_index : ndarray of int64, shape (n,)
        Index of each row's frame id in ``frame_ids``.
    """

    stamp_ns: np.ndarray
    force: np.ndarray
    torque: np.ndarray
    frame_ids: tuple[str, ...]
    frame_index: np.ndarray

    def __post_init__(self) -> None:
        _freeze(self.stamp_ns, self.force, self.torque, self.frame_index)


@dataclass(frozen=True, eq=False)
class Vector3Batch(_StampedRows):
    """Decoded ``geometry_msgs/msg/Vector3Stamped`` messages.

    Attributes
    ----------
    stamp_ns : ndarray of int64, shape (n,)
        ``header.stamp``, nanoseconds.
    vector : ndarray of float64, shape (n, 3)
        ``vector`` (x, y, z) in the row's frame, in the topic's unit.
    frame_ids : tuple of str
        Distinct ``header.frame_id`` values, sorted.
    frame_index : ndarray of int64, shape (n,)
        Index of each row's frame id in ``frame_ids``.
    """

    stamp_ns: np.ndarray
    vector: np.ndarray
    frame_ids: tuple[str, ...]
    frame_index: np.ndarray

    def __post_init__(self) -> None:
        _freeze(self.stamp_ns, self.vector, self.frame_index)


@dataclass(frozen=True, eq=False)
class TransformBatch(_StampedRows):
    """Decoded transforms (``TransformStamped``, or selected from ``TFMessage``).

    Attributes
    ----------
    stamp_ns : ndarray of int64, shape (n,)
        ``header.stamp`` of each transform, nanoseconds.
    pos : ndarray of float64, shape (n, 3), metres
        ``transform.translation``: child origin in the parent frame.
    quat_xyzw : ndarray of float64, shape (n, 4)
        ``transform.rotation`` as ``x, y, z, w`` (as recorded).
    frame_ids, child_frame_ids : tuple of str
        Distinct parent (``header.frame_id``) and child frame ids, sorted.
    frame_index, child_index : ndarray of int64, shape (n,)
        Index of each row's parent / child id in those tuples.
    msg_index : ndarray of int64, shape (n,)
        Index of the payload each row came from (a TFMessage payload may give
        zero, one or several rows).
    """

    stamp_ns: np.ndarray
    pos: np.ndarray
    quat_xyzw: np.ndarray
    frame_ids: tuple[str, ...]
    frame_index: np.ndarray
    child_frame_ids: tuple[str, ...]
    child_index: np.ndarray
    msg_index: np.ndarray

    def __post_init__(self) -> None:
        _freeze(
            self.stamp_ns,
            self.pos,
            self.quat_xyzw,
            self.frame_index,
            self.child_index,
            self.msg_index,
        )

    @property
    def child_frame_id(self) -> np.ndarray:
        """``child_frame_id`` of each row, ndarray of object (str), shape (n,)."""
        return _per_row(self.child_frame_ids, self.child_index)


def _per_row(ids: tuple[str, ...], index: np.ndarray) -> np.ndarray:
    # object, not a numpy str dtype: those drop trailing NULs
    table = np.empty(len(ids), dtype=object)
    table[:] = ids
    return table[index]


# ---------------------------------------------------------------------------
# Vectorised CDR reading


class _Joined:
    """All payloads in one zero-padded uint8 buffer, with per-payload start and length."""

    def __init__(self, payloads: Payloads):
        n = len(payloads)
        self.lens = np.fromiter(map(len, payloads), dtype=np.int64, count=n)
        self.starts = np.zeros(n, dtype=np.int64)
        np.cumsum(self.lens[:-1], out=self.starts[1:])
        self.buf = np.frombuffer(b"".join([*payloads, bytes(_PAD)]), dtype=np.uint8)

    def rows(self, pos: np.ndarray, width: int) -> np.ndarray:
        """Copy ``width`` bytes at each absolute offset ``pos``: uint8 (n, width)."""
        return sliding_window_view(self.buf, width)[pos]

    def words(self, pos: np.ndarray, count: int, size: int, big: np.ndarray) -> np.ndarray:
        """``count`` unsigned ints of ``size`` bytes at each offset, in native order.

        Offsets need no alignment: the bytes are copied out first.
        """
        raw = self.rows(pos, count * size).view(f"<u{size}")
        if big.any():
            raw[big] = raw[big].byteswap()
        return raw


def _align(offset: np.ndarray, size: int) -> np.ndarray:
    return ((offset - 4 + size - 1) // size) * size + 4


class _Layout:
    """Records, stage by stage, how many bytes each payload needs.

    A payload failing a stage has its read offsets replaced by a safe dummy
    (its own start) so that later gathers stay in bounds; the first failing
    payload is reported with the first stage it fails.
    """

    def __init__(self, type_name: str, joined: _Joined, payloads: Payloads, source):
        self.type_name = type_name
        self.j = joined
        self.payloads = payloads
        self.source = source
        self.stages: list[tuple[str, np.ndarray]] = []
        self.bad = joined.lens < 4
        b0 = joined.buf[joined.starts]
        b1 = joined.buf[joined.starts + 1]
        self.bad |= (b0 != 0) | (b1 > 1)
        self.big = b1 == 0

    def need(self, field: str, end: np.ndarray) -> None:
        """Payloads must hold ``end`` bytes to contain ``field``."""
        self.stages.append((field, end))
        self.bad |= end > self.j.lens

    def safe(self, rel: np.ndarray) -> np.ndarray:
        """Absolute offsets of relative offsets ``rel``, dummy where already bad."""
        return self.j.starts + np.where(self.bad, 0, rel)

    def check(self) -> None:
        if not self.bad.any():
            return
        i = int(np.argmax(self.bad))
        n = int(self.j.lens[i])
        p = bytes(self.payloads[i][:4])
        if n < 4:
            msg = f"payload of {n} bytes is shorter than the 4-byte CDR encapsulation header"
        elif p[0] != 0 or p[1] > 1:
            msg = _encapsulation_message(p)
        else:
            field, end = next((f, int(e[i])) for f, e in self.stages if e[i] > n)
            msg = f"payload of {n} bytes is truncated in {field} (the layout needs {end} bytes)"
        raise InputError(self.source, f"{self.type_name} message {i}: {msg}")


_ENCAPSULATIONS = {
    0x00: "CDR_BE",
    0x01: "CDR_LE",
    0x02: "PL_CDR_BE",
    0x03: "PL_CDR_LE",
    0x06: "CDR2_BE",
    0x07: "CDR2_LE",
    0x08: "PL_CDR2_BE",
    0x09: "PL_CDR2_LE",
    0x0A: "D_CDR2_BE",
    0x0B: "D_CDR2_LE",
}


def _encapsulation_message(p: bytes) -> str:
    name = _ENCAPSULATIONS.get(p[1], "unknown") if p[0] == 0 else "unknown"
    return (
        f"encapsulation 0x{p[0]:02x} 0x{p[1]:02x} ({name}) is not supported; "
        "expected CDR_LE (0x00 0x01) or CDR_BE (0x00 0x00)"
    )


def _header(layout: _Layout) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Stamp and frame_id position of every payload: (stamp_ns, string start, string len)."""
    layout.need("header", np.full(len(layout.j.lens), 16, dtype=np.int64))
    w = layout.j.words(layout.safe(4), 3, 4, layout.big)
    sec = w[:, 0].view("<i4").astype(np.int64)
    stamp_ns = sec * NS_PER_S + w[:, 1].astype(np.int64)
    length = w[:, 2].astype(np.int64)
    layout.need("header.frame_id", 16 + length)
    return stamp_ns, np.full_like(length, 16), length


def _string(layout: _Layout, field: str, rel_start: np.ndarray):
    """A uint32-length-prefixed string at 4-aligned ``rel_start``: (start, len, end)."""
    layout.need(field, rel_start + 4)
    length = layout.j.words(layout.safe(rel_start), 1, 4, layout.big)[:, 0].astype(np.int64)
    layout.need(field, rel_start + 4 + length)
    return rel_start + 4, length, rel_start + 4 + length


def _float64s(layout: _Layout, field: str, rel_start: np.ndarray, count: int) -> np.ndarray:
    layout.need(field, rel_start + 8 * count)
    layout.check()
    return layout.j.words(layout.j.starts + rel_start, count, 8, layout.big).view("<f8")


def _categorise(
    layout: _Layout, field: str, rel_start: np.ndarray, length: np.ndarray
) -> tuple[tuple[str, ...], np.ndarray]:
    """Distinct strings (sorted) and each payload's index among them."""
    j = layout.j
    n = len(j.lens)
    if n == 0:
        return (), np.zeros(0, dtype=np.int64)
    size = np.maximum(length - 1, 0)  # drop the NUL, as mcap_ros2 does
    width = int(size.max())
    if width == 0:
        return ("",), np.zeros(n, dtype=np.int64)
    starts = j.starts + rel_start
    distinct = index = None
    if width <= _MAX_GATHERED_STRING:
        mat = j.rows(starts, width)
        pad = np.arange(width) >= size[:, None]
        # Keys are NUL-padded, so a NUL inside a string would make them ambiguous.
        if not ((mat == 0) & ~pad).any():
            mat[pad] = 0
            if (size == size[0]).all() and (mat == mat[0]).all():
                distinct, index = [bytes(mat[0, : size[0]])], np.zeros(n, dtype=np.int64)
            else:
                keys = np.ascontiguousarray(mat).view(f"S{width}").ravel()
                unique, inverse = np.unique(keys, return_inverse=True)
                distinct, index = [bytes(u) for u in unique], inverse.astype(np.int64).ravel()
    if distinct is None:
        keys = [bytes(j.buf[s : s + k]) for s, k in zip(starts.tolist(), size.tolist())]
        distinct = sorted(set(keys))
        lookup = {k: i for i, k in enumerate(distinct)}
        index = np.fromiter((lookup[k] for k in keys), dtype=np.int64, count=n)
    return _decode_utf8(layout.type_name, layout.source, field, distinct, index), index


def _decode_utf8(
    type_name: str, source, field: str, distinct, index, msg_of_row=None
) -> tuple[str, ...]:
    out = []
    for k, raw in enumerate(distinct):
        try:
            out.append(raw.decode("utf-8"))
        except UnicodeDecodeError:
            i = int(np.argmax(index == k))
            i = i if msg_of_row is None else int(msg_of_row[i])
            message = f"{type_name} message {i}: {field} is not valid UTF-8"
            raise InputError(source, message) from None
    return tuple(out)


# ---------------------------------------------------------------------------
# Public CDR decoders


def _stamped_float64s(payloads: Payloads, type_name: str, field: str, count: int, source):
    """A ``std_msgs/Header`` followed by ``count`` float64 (``field``): (stamp_ns, values (n, count),
    frame ids, per-row index into them)."""
    j = _Joined(payloads)
    layout = _Layout(type_name, j, payloads, source)
    stamp_ns, f_start, f_len = _header(layout)
    v = _float64s(layout, field, _align(f_start + f_len, 8), count)
    ids, index = _categorise(layout, "header.frame_id", f_start, f_len)
    return stamp_ns, v, ids, index


def decode_pose_stamped(payloads: Payloads, *, source: str | Path | None = None) -> PoseBatch:
    """Decode CDR ``geometry_msgs/msg/PoseStamped`` payloads in bulk.

    Parameters
    ----------
    payloads : sequence of bytes, length n
        Raw message data, each starting with the 4-byte encapsulation header.
    source : str or Path, optional
        File the payloads came from, for error messages.

    Returns
    -------
    PoseBatch
        One row per payload, in input order.

    Raises
    ------
    InputError
        Unsupported encapsulation, or a payload too short for the layout; names
        the first bad payload's index.
    """
    stamp_ns, v, ids, index = _stamped_float64s(payloads, POSE_STAMPED, "pose", 7, source)
    return PoseBatch(stamp_ns, v[:, :3], v[:, 3:], ids, index)


def decode_wrench_stamped(payloads: Payloads, *, source: str | Path | None = None) -> WrenchBatch:
    """Decode CDR ``geometry_msgs/msg/WrenchStamped`` payloads in bulk.

    Parameters
    ----------
    payloads : sequence of bytes, length n
        Raw message data, each starting with the 4-byte encapsulation header.
    source : str or Path, optional
        File the payloads came from, for error messages.

    Returns
    -------
    WrenchBatch
        One row per payload, in input order.

    Raises
    ------
    InputError
        As :func:`decode_pose_stamped`.
    """
    stamp_ns, v, ids, index = _stamped_float64s(payloads, WRENCH_STAMPED, "wrench", 6, source)
    return WrenchBatch(stamp_ns, v[:, :3], v[:, 3:], ids, index)


def decode_vector3_stamped(payloads: Payloads, *, source: str | Path | None = None) -> Vector3Batch:
    """Decode CDR ``geometry_msgs/msg/Vector3Stamped`` payloads in bulk.

    Parameters
    ----------
    payloads : sequence of bytes, length n
        Raw message data, each starting with the 4-byte encapsulation header.
    source : str or Path, optional
        File the payloads came from, for error messages.

    Returns
    -------
    Vector3Batch
        One row per payload, in input order.

    Raises
    ------
    InputError
        As :func:`decode_pose_stamped`.
    """
    stamp_ns, v, ids, index = _stamped_float64s(payloads, VECTOR3_STAMPED, "vector", 3, source)
    return Vector3Batch(stamp_ns, v, ids, index)


def decode_string(payloads: Payloads, *, source: str | Path | None = None) -> list[str]:
    """Decode CDR ``std_msgs/msg/String`` payloads: their ``data``, in input order.

    A Python loop per message: for the few messages of event topics (states, pass events),
    not for sample streams.

    Raises
    ------
    InputError
        Unsupported encapsulation, a truncated payload or invalid UTF-8; names the message.
    """
    out = []
    for i, p in enumerate(payloads):
        p = bytes(p)
        if len(p) < 8:
            raise InputError(source, f"{STRING} message {i}: payload of {len(p)} bytes is shorter than"
                                     " the 8 bytes of the header and the string length")
        if p[0] != 0 or p[1] > 1:
            raise InputError(source, f"{STRING} message {i}: {_encapsulation_message(p[:4])}")
        (length,) = struct.unpack_from("<I" if p[1] == 1 else ">I", p, 4)
        if len(p) < 8 + length:
            raise InputError(source, f"{STRING} message {i}: payload of {len(p)} bytes is truncated in data"
                                     f" (the layout needs {8 + length} bytes)")
        try:
            out.append(p[8:8 + max(length - 1, 0)].decode("utf-8"))
        except UnicodeDecodeError:
            raise InputError(source, f"{STRING} message {i}: data is not valid UTF-8") from None
    return out


def decode_transform_stamped(
    payloads: Payloads, *, source: str | Path | None = None
) -> TransformBatch:
    """Decode CDR ``geometry_msgs/msg/TransformStamped`` payloads in bulk.

    Parameters
    ----------
    payloads : sequence of bytes, length n
        Raw message data, each starting with the 4-byte encapsulation header.
    source : str or Path, optional
        File the payloads came from, for error messages.

    Returns
    -------
    TransformBatch
        One row per payload, in input order (``msg_index = arange(n)``).

    Raises
    ------
    InputError
        As :func:`decode_pose_stamped`.
    """
    j = _Joined(payloads)
    layout = _Layout(TRANSFORM_STAMPED, j, payloads, source)
    stamp_ns, f_start, f_len = _header(layout)
    c_start, c_len, c_end = _string(layout, "child_frame_id", _align(f_start + f_len, 4))
    v = _float64s(layout, "transform", _align(c_end, 8), 7)
    ids, index = _categorise(layout, "header.frame_id", f_start, f_len)
    child_ids, child_index = _categorise(layout, "child_frame_id", c_start, c_len)
    return TransformBatch(
        stamp_ns,
        v[:, :3],
        v[:, 3:],
        ids,
        index,
        child_ids,
        child_index,
        np.arange(len(payloads), dtype=np.int64),
    )


_LE, _BE = (
    tuple(struct.Struct(order + fmt).unpack_from for fmt in ("I", "iI", "7d")) for order in "<>"
)


def decode_tf_message(
    payloads: Payloads, child_frame: str, *, source: str | Path | None = None
) -> TransformBatch:
    """Decode the transforms to ``child_frame`` from CDR ``tf2_msgs/msg/TFMessage`` payloads.

    Parameters
    ----------
    payloads : sequence of bytes, length n
        Raw message data, each starting with the 4-byte encapsulation header.
    child_frame : str
        Keep only transforms whose ``child_frame_id`` equals this.
    source : str or Path, optional
        File the payloads came from, for error messages.

    Returns
    -------
    TransformBatch
        One row per matching transform, in payload order then sequence order;
        ``msg_index`` gives each row's payload. Payloads without a match give
        no row; ``child_frame_ids`` is ``(child_frame,)`` when there are rows.

    Raises
    ------
    InputError
        Unsupported encapsulation, or a payload too short for its transforms.
    """
    # The sequence makes offsets data-dependent transform by transform: one
    # tight Python loop per payload, with precompiled struct readers.
    wanted = child_frame.encode()
    wanted_len = len(wanted) + 1  # CDR length counts the NUL
    rows: list[tuple[float, ...]] = []
    stamps: list[int] = []
    parents: list[bytes] = []
    msg_index: list[int] = []
    for i, p in enumerate(payloads):
        if not isinstance(p, (bytes, bytearray)):
            p = bytes(p)
        n = len(p)
        if n < 4:
            raise InputError(
                source,
                f"{TF_MESSAGE} message {i}: payload of {n} bytes is shorter than the 4-byte "
                "CDR encapsulation header",
            )
        if p[0] != 0 or p[1] > 1:
            raise InputError(source, f"{TF_MESSAGE} message {i}: {_encapsulation_message(p)}")
        u32, stamp, f7 = _LE if p[1] == 1 else _BE
        k = -1
        try:
            (count,) = u32(p, 4)
            o = 8
            for k in range(count):
                sec, nanosec = stamp(p, o)
                (l1,) = u32(p, o + 8)
                fs = o + 12
                o = (fs + l1 + 3) & ~3
                (l2,) = u32(p, o)
                cs = o + 4
                o = ((cs + l2 + 3) & ~7) + 4  # 8-aligned relative to byte 4
                if o + 56 > n:
                    raise struct.error
                if (l2 == wanted_len and p.startswith(wanted, cs)) or (l2 <= 1 and not wanted):
                    rows.append(f7(p, o))
                    stamps.append(sec * NS_PER_S + nanosec)
                    parents.append(bytes(p[fs : fs + l1 - 1]) if l1 > 1 else b"")
                    msg_index.append(i)
                o += 56
        except struct.error:
            where = "transforms" if k < 0 else f"transforms[{k}]"
            raise InputError(
                source, f"{TF_MESSAGE} message {i}: payload of {n} bytes is truncated in {where}"
            ) from None
    m = len(rows)
    v = np.array(rows, dtype=np.float64).reshape(m, 7)
    distinct = sorted(set(parents))
    lookup = {raw: k for k, raw in enumerate(distinct)}
    index = np.fromiter((lookup[raw] for raw in parents), dtype=np.int64, count=m)
    msg_of_row = np.array(msg_index, dtype=np.int64).reshape(m)
    ids = _decode_utf8(TF_MESSAGE, source, "header.frame_id", distinct, index, msg_of_row)
    return TransformBatch(
        np.array(stamps, dtype=np.int64).reshape(m),
        v[:, :3],
        v[:, 3:],
        ids,
        index,
        (child_frame,) if m else (),
        np.zeros(m, dtype=np.int64),
        msg_of_row,
    )


# ---------------------------------------------------------------------------
# JSON


_TYPE_ALIASES = {
    name.replace("/msg/", "/"): name
    for name in (POSE_STAMPED, WRENCH_STAMPED, TRANSFORM_STAMPED, TF_MESSAGE)
}


class _JsonReader:
    """Field access on one decoded JSON message; errors name the field path."""

    def __init__(self, type_name: str, index: int, source, prefix: str = ""):
        self.type_name = type_name
        self.index = index
        self.source = source
        self.prefix = prefix  # e.g. "transforms[2]." inside a TFMessage

    def fail(self, message: str) -> InputError:
        return InputError(self.source, f"{self.type_name} message {self.index}: {message}")

    def get(self, obj: Any, path: str) -> Any:
        for key in path.split("."):
            if not isinstance(obj, dict) or key not in obj:
                raise self.fail(f"field {self.prefix}{path} is missing")
            obj = obj[key]
        return obj

    def _typed(self, obj: Any, path: str, ok, expected: str) -> Any:
        value = self.get(obj, path)
        if isinstance(value, bool) or not ok(value):
            raise self.fail(
                f"field {self.prefix}{path}: expected {expected}, got {json.dumps(value)[:40]}"
            )
        return value

    def number(self, obj: Any, path: str) -> float:
        return float(self._typed(obj, path, lambda v: isinstance(v, (int, float)), "a number"))

    def integer(self, obj: Any, path: str) -> int:
        return self._typed(obj, path, lambda v: isinstance(v, int), "an integer")

    def string(self, obj: Any, path: str) -> str:
        return self._typed(obj, path, lambda v: isinstance(v, str), "a string")


_JSON_BLOCKS = {
    POSE_STAMPED: (("pose.position", "xyz"), ("pose.orientation", "xyzw")),
    WRENCH_STAMPED: (("wrench.force", "xyz"), ("wrench.torque", "xyz")),
    TRANSFORM_STAMPED: (("transform.translation", "xyz"), ("transform.rotation", "xyzw")),
    TF_MESSAGE: (("transform.translation", "xyz"), ("transform.rotation", "xyzw")),
}


def _categorise_strings(values: list[str]) -> tuple[tuple[str, ...], np.ndarray]:
    distinct = sorted(set(values))
    lookup = {v: k for k, v in enumerate(distinct)}
    index = np.fromiter((lookup[v] for v in values), dtype=np.int64, count=len(values))
    return tuple(distinct), index


def decode_json(
    type_name: str,
    payloads: Payloads,
    child_frame: str | None = None,
    *,
    source: str | Path | None = None,
) -> PoseBatch | WrenchBatch | TransformBatch:
    """Decode JSON-encoded messages (ROS 2 field names) into the same batches.

    Parameters
    ----------
    type_name : str
        ``geometry_msgs/msg/PoseStamped``, ``…/WrenchStamped``,
        ``…/TransformStamped`` or ``tf2_msgs/msg/TFMessage`` (the ``/msg/`` may
        be omitted).
    payloads : sequence of bytes, length n
        UTF-8 JSON objects, one per message, as :class:`lfdpipe.ros2.writer.JsonMcapWriter`
        writes them (``header.stamp.sec``, ``pose.position.x``, ...).
    child_frame : str, optional
        Required for TFMessage, optional for TransformStamped: keep only
        transforms with this ``child_frame_id``. Not allowed for other types.
    source : str or Path, optional
        File the payloads came from, for error messages.

    Returns
    -------
    PoseBatch, WrenchBatch or TransformBatch
        As the CDR decoders return for the type.

    Raises
    ------
    InputError
        Unknown type, invalid JSON, or a missing or mistyped field (named by
        its path, e.g. ``pose.position.x``) in the first bad message.
    """
    name = _TYPE_ALIASES.get(type_name, type_name)
    if name not in _JSON_BLOCKS:
        raise InputError(
            source, f"type_name: expected one of {sorted(_JSON_BLOCKS)}, got {type_name!r}"
        )
    is_transform = name in (TRANSFORM_STAMPED, TF_MESSAGE)
    if name == TF_MESSAGE and child_frame is None:
        raise InputError(source, f"child_frame: required to select transforms from {TF_MESSAGE}")
    if not is_transform and child_frame is not None:
        raise InputError(source, f"child_frame: does not apply to {name}")
    blocks = _JSON_BLOCKS[name]

    stamps: list[int] = []
    values: list[list[float]] = []
    frames: list[str] = []
    children: list[str] = []
    msg_index: list[int] = []
    for i, payload in enumerate(payloads):
        r = _JsonReader(name, i, source)
        try:
            msg = json.loads(bytes(payload))
        except (UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise r.fail(f"payload is not valid JSON ({exc})") from None
        if name == TF_MESSAGE:
            transforms = r.get(msg, "transforms")
            if not isinstance(transforms, list):
                raise r.fail("field transforms: expected an array")
            items = [
                (_JsonReader(name, i, source, f"transforms[{k}]."), t)
                for k, t in enumerate(transforms)
            ]
        else:
            items = [(r, msg)]
        for rr, obj in items:
            if is_transform:
                child = rr.string(obj, "child_frame_id")
                if child_frame is not None and child != child_frame:
                    continue
                children.append(child)
            sec = rr.integer(obj, "header.stamp.sec")
            nanosec = rr.integer(obj, "header.stamp.nanosec")
            stamps.append(sec * NS_PER_S + nanosec)
            frames.append(rr.string(obj, "header.frame_id"))
            values.append([rr.number(obj, f"{path}.{k}") for path, keys in blocks for k in keys])
            msg_index.append(i)

    m = len(stamps)
    v = np.array(values, dtype=np.float64).reshape(m, 6 if name == WRENCH_STAMPED else 7)
    stamp_ns = np.array(stamps, dtype=np.int64).reshape(m)
    ids, index = _categorise_strings(frames)
    if name == POSE_STAMPED:
        return PoseBatch(stamp_ns, v[:, :3], v[:, 3:], ids, index)
    if name == WRENCH_STAMPED:
        return WrenchBatch(stamp_ns, v[:, :3], v[:, 3:], ids, index)
    child_ids, child_index = _categorise_strings(children)
    return TransformBatch(
        stamp_ns,
        v[:, :3],
        v[:, 3:],
        ids,
        index,
        child_ids,
        child_index,
        np.array(msg_index, dtype=np.int64).reshape(m),
    )


__all__ = [
    "PoseBatch",
    "TransformBatch",
    "Vector3Batch",
    "WrenchBatch",
    "decode_json",
    "decode_pose_stamped",
    "decode_string",
    "decode_tf_message",
    "decode_transform_stamped",
    "decode_vector3_stamped",
    "decode_wrench_stamped",
]
