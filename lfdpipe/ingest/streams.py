"""Recorded streams and their resampling onto one uniform clock.

A source reader (MCAP, CSV) produces a :class:`RawRecording`: one
:class:`RawStream` per role (EE pose, EE wrench, each object pose), with times
in seconds on the recording's own clock. :func:`resample_stream` cleans a
stream and puts it on the demo's grid.

Choices the data contract relies on
-----------------------------------
- **Cleaning.** Samples with any non-finite value are dropped (a tracker that
  lost the object), then samples are stable-sorted by time. Exact duplicates
  (same time, same values) are dropped; samples sharing a time with different
  values keep the first in arrival order. Times that went backwards in arrival
  order are counted as ``non_monotonic``.
- **Gaps.** The nominal period is the median sample spacing. A dropout is an
  interval between consecutive samples longer than 1.5 nominal periods; the
  interval before the first and after the last sample (against the grid's span)
  counts the same way. Dropouts up to ``max_gap_s`` are interpolated (linearly,
  slerp for orientations; end values are held at the edges) and counted; a
  longer one rejects the demo.
- **Anti-aliasing.** A stream whose nominal rate exceeds the output rate by
  more than 5 % is first put on a uniform grid at its own rate, low-passed with
  a zero-phase Butterworth filter (``sosfiltfilt``) at
  ``lowpass_cutoff_ratio × rate_hz``, then interpolated onto the output grid.
  Orientations are filtered component-wise on their sign-continuous branch and
  renormalised (exact for the small angular noise of trackers, a documented
  approximation otherwise).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np
from scipy.signal import butter, sosfiltfilt
from scipy.spatial.transform import Slerp

from lfdpipe.config import EeConfig, IngestConfig
from lfdpipe.rotations import normalize, rotation_from_wxyz, rotation_to_wxyz, sign_continuous

GAP_FACTOR = 1.5
LOWPASS_TRIGGER = 1.05


@dataclass(frozen=True)
class EndEffector:
    """One end effector an ingest reads: the one of ``[ingest.ee]`` (``name`` None) or an arm of
    ``[ingest.arms.<name>]``. Its streams' roles and its contract columns carry :attr:`prefix`."""

    name: str | None
    cfg: EeConfig

    @property
    def prefix(self) -> str:
        """``""`` for ``[ingest.ee]``, ``"<arm>_"`` for an arm: the roles are ``<prefix>ee_pose`` ..."""
        return "" if self.name is None else f"{self.name}_"

    @property
    def pose_role(self) -> str:
        return f"{self.prefix}ee_pose"

    @property
    def wrench_role(self) -> str:
        return f"{self.prefix}ee_wrench"

    @property
    def table(self) -> str:
        """The pipeline-file table, ``ingest.ee`` or ``ingest.arms.<name>``."""
        return self.cfg.table


def end_effectors(cfg: IngestConfig) -> tuple[EndEffector, ...]:
    """The end effectors of a pipeline's recordings: every ``[ingest.arms.<name>]`` in file order, else ``[ingest.ee]``."""
    if cfg.arms:
        return tuple(EndEffector(arm.name, arm) for arm in cfg.arms)
    return (EndEffector(None, cfg.ee),)


@dataclass(frozen=True, eq=False)
class RawStream:
    """One recorded stream, as read from a source, before cleaning.

    Attributes
    ----------
    role : str
        ``"ee_pose"``, ``"ee_wrench"`` (``"<arm>_ee_pose"``, ``"<arm>_ee_wrench"`` for an arm of a multi-arm
        recording) or an object name.
    origin : str
        Where it came from (a topic, or CSV columns), for reports.
    msg_type : str
        Message type (e.g. ``geometry_msgs/msg/PoseStamped``) or ``"csv"``.
    t : ndarray, shape (n,)
        Seconds on the recording's clock relative to ``RawRecording.epoch_s``,
        in arrival order.
    values : ndarray, shape (n, 7), (n, 6) or (n, 3)
        Poses as ``pos_x, pos_y, pos_z, q_w, q_x, q_y, q_z`` (metres, unit quaternion);
        wrenches as ``f_x, f_y, f_z, tau_x, tau_y, tau_z`` (N, N·m), or the force alone
        (a force-only CSV, ``[ingest.ee] torque = false``).
    """

    role: str
    origin: str
    msg_type: str
    t: np.ndarray
    values: np.ndarray

    @property
    def is_pose(self) -> bool:
        return self.values.shape[1] == 7


@dataclass(frozen=True, eq=False)
class RawRecording:
    """Everything one source file holds for the roles the config asks for.

    ``epoch_s`` is the absolute time (source clock, s) that stream times are relative to.
    ``partial`` marks a truncated recording ingested with ``--recover``.
    """

    path: Path
    format: str
    epoch_s: float
    streams: Mapping[str, RawStream]
    partial: bool = False
    notes: tuple[str, ...] = ()
    extra_meta: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class StreamStats:
    """What cleaning and resampling did to one stream (reported in metadata)."""

    origin: str
    msg_type: str
    n_messages: int
    rate_hz: float
    non_monotonic: int
    duplicates_dropped: int
    stamp_conflicts: int
    nonfinite_dropped: int
    gaps_filled: int
    gap_s_filled: float
    longest_gap_s: float
    lowpass_hz: float | None

    def to_dict(self) -> dict[str, Any]:
        return {
            "origin": self.origin,
            "msg_type": self.msg_type,
            "n_messages": self.n_messages,
            "rate_hz": round(self.rate_hz, 6),
            "non_monotonic": self.non_monotonic,
            "duplicates_dropped": self.duplicates_dropped,
            "stamp_conflicts": self.stamp_conflicts,
            "nonfinite_dropped": self.nonfinite_dropped,
            "gaps_filled": self.gaps_filled,
            "gap_s_filled": round(self.gap_s_filled, 9),
            "longest_gap_s": round(self.longest_gap_s, 9),
            "lowpass_hz": self.lowpass_hz,
        }


class StreamRejected(Exception):
    """A stream cannot be put on the grid (message says why, without the file name)."""


@dataclass(frozen=True, eq=False)
class CleanStream:
    t: np.ndarray
    values: np.ndarray
    non_monotonic: int
    duplicates_dropped: int
    stamp_conflicts: int
    nonfinite_dropped: int


def clean(t: np.ndarray, values: np.ndarray) -> CleanStream:
    """Drop non-finite samples, sort by time, drop duplicates (see module docstring)."""
    t = np.asarray(t, dtype=np.float64)
    values = np.asarray(values, dtype=np.float64)
    non_monotonic = int(np.count_nonzero(np.diff(t) < 0))
    finite = np.isfinite(t) & np.isfinite(values).all(axis=1)
    nonfinite = int(t.size - np.count_nonzero(finite))
    t, values = t[finite], values[finite]
    order = np.argsort(t, kind="stable")
    t, values = t[order], values[order]
    if t.size == 0:
        return CleanStream(t, values, non_monotonic, 0, 0, nonfinite)
    same_t = np.concatenate([[False], t[1:] == t[:-1]])
    same_v = np.concatenate([[False], (values[1:] == values[:-1]).all(axis=1)])
    duplicates = int(np.count_nonzero(same_t & same_v))
    conflicts = int(np.count_nonzero(same_t & ~same_v))
    keep = ~same_t
    return CleanStream(t[keep], values[keep], non_monotonic, duplicates, conflicts, nonfinite)


def nominal_period(t: np.ndarray) -> float:
    """Median sample spacing, s (``inf`` for fewer than two samples)."""
    return float(np.median(np.diff(t))) if t.size >= 2 else float("inf")


def find_gaps(t: np.ndarray, span: tuple[float, float], period: float) -> np.ndarray:
    """Dropouts of a cleaned stream over ``span`` as rows ``(start_s, end_s)``.

    Interior: consecutive samples more than ``GAP_FACTOR × period`` apart.
    Edges: the stream starting after ``span[0]`` or ending before ``span[1]``
    by more than that.
    """
    limit = GAP_FACTOR * period
    starts = np.concatenate([[span[0]], t])
    ends = np.concatenate([t, [span[1]]])
    is_gap = (ends - starts) > limit
    return np.column_stack([starts[is_gap], ends[is_gap]])


def _uniform_native(t: np.ndarray, x: np.ndarray, period: float) -> tuple[np.ndarray, np.ndarray]:
    n = int(np.floor((t[-1] - t[0]) / period + 1e-9)) + 1
    u = t[0] + np.arange(n) * period
    xu = np.column_stack([np.interp(u, t, x[:, j]) for j in range(x.shape[1])])
    return u, xu


def lowpass(t: np.ndarray, x: np.ndarray, period: float, cutoff_hz: float,
            order: int) -> tuple[np.ndarray, np.ndarray]:
    """Zero-phase Butterworth low-pass of a (possibly irregular) stream.

    The stream is first linearly interpolated onto a uniform grid at its own
    nominal rate; returns that grid and the filtered values.

    Parameters
    ----------
    t : ndarray, shape (n,), s
    x : ndarray, shape (n, k)
    period : float
        Nominal sample period, s.
    cutoff_hz : float
        -3 dB frequency (of each pass; ``sosfiltfilt`` squares the magnitude response).
    order : int
    """
    u, xu = _uniform_native(t, x, period)
    sos = butter(order, cutoff_hz, fs=1.0 / period, output="sos")
    padlen = min(3 * (2 * len(sos) + 1), u.size - 1)
    return u, sosfiltfilt(sos, xu, axis=0, padlen=padlen)


def _interp_linear(t: np.ndarray, x: np.ndarray, grid: np.ndarray) -> np.ndarray:
    return np.column_stack([np.interp(grid, t, x[:, j]) for j in range(x.shape[1])])


def _interp_quat(t: np.ndarray, q_wxyz: np.ndarray, grid: np.ndarray) -> np.ndarray:
    if t.size == 1:
        return np.repeat(q_wxyz, grid.size, axis=0)
    slerp = Slerp(t, rotation_from_wxyz(q_wxyz))
    return rotation_to_wxyz(slerp(np.clip(grid, t[0], t[-1])))


def resample_stream(stream: RawStream, grid: np.ndarray, max_gap_s: float, rate_hz: float,
                    cutoff_ratio: float, order: int) -> tuple[np.ndarray, StreamStats]:
    """Clean a stream and put it on ``grid``.

    Parameters
    ----------
    stream : RawStream
    grid : ndarray, shape (m,)
        Output times, s, same clock as ``stream.t``.
    max_gap_s : float
        Longest dropout that is interpolated, s.
    rate_hz : float
        Output rate (sets the anti-aliasing cut-off).
    cutoff_ratio, order : float, int
        Low-pass cut-off as a fraction of ``rate_hz``; Butterworth order.

    Returns
    -------
    values : ndarray, shape (m, k)
        Poses with sign-continuous unit ``(w, x, y, z)`` quaternions, or wrenches.
    stats : StreamStats

    Raises
    ------
    StreamRejected
        No finite sample, or a dropout longer than ``max_gap_s``.
    """
    c = clean(stream.t, stream.values)
    if c.t.size == 0:
        raise StreamRejected(f"{stream.origin}: no finite samples")
    period = nominal_period(c.t)
    if not np.isfinite(period):
        period = 1.0 / rate_hz
    gaps = find_gaps(c.t, (float(grid[0]), float(grid[-1])), period)
    lengths = gaps[:, 1] - gaps[:, 0]
    if lengths.size and lengths.max() > max_gap_s:
        i = int(lengths.argmax())
        raise StreamRejected(
            f"{stream.origin}: dropout of {lengths[i]:.3f} s at t={gaps[i, 0] - grid[0]:.3f} s"
            f" is longer than max_gap_s={max_gap_s:g} s"
        )

    values = c.values.copy()
    if stream.is_pose:
        values[:, 3:] = sign_continuous(normalize(values[:, 3:]))
    native_rate = 1.0 / period
    lowpass_hz = None
    t_src = c.t
    if native_rate > LOWPASS_TRIGGER * rate_hz and c.t.size > 3:
        lowpass_hz = cutoff_ratio * rate_hz
        t_src, values = lowpass(c.t, values, period, lowpass_hz, order)

    if stream.is_pose:
        out = np.empty((grid.size, 7))
        out[:, :3] = _interp_linear(t_src, values[:, :3], grid)
        out[:, 3:] = sign_continuous(_interp_quat(t_src, normalize(values[:, 3:]), grid))
    else:
        out = _interp_linear(t_src, values, grid)

    stats = StreamStats(
        origin=stream.origin,
        msg_type=stream.msg_type,
        n_messages=int(stream.t.size),
        rate_hz=native_rate,
        non_monotonic=c.non_monotonic,
        duplicates_dropped=c.duplicates_dropped,
        stamp_conflicts=c.stamp_conflicts,
        nonfinite_dropped=c.nonfinite_dropped,
        gaps_filled=int(lengths.size),
        gap_s_filled=float(lengths.sum()),
        longest_gap_s=float(lengths.max()) if lengths.size else 0.0,
        lowpass_hz=lowpass_hz,
    )
    return out, stats
