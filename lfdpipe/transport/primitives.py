"""Constant-velocity motion primitives of a carried object (Bussy et al. 2012; Agravante et al. 2014).

Two people carrying a beam move it in phases of constant velocity joined by ramps. This module
cuts the beam's planar velocity into those phases and names them. Pure functions over arrays.

Notation
--------
``vel`` : ndarray, shape (n, 3): the beam's planar velocity **in its own frame** — forward
(m/s, along the table's x axis), lateral (m/s, along its y axis) and turning (rad/s, about the
world z axis). The table frame and not the world frame, so that a constant turn is constant on
every axis (in the world frame its x and y velocities rotate); on a straight walk the two are
the same up to the heading.

Decisions (the paper segments by eye; docs/joint-transport.md, "Learning the primitives")
------------------------------------------------------------------------------------------
- **Velocity**: a Savitzky–Golay derivative (quadratic, ``window_s``) of the table's position
  and unwrapped yaw; the planar velocity is rotated into the table frame by the yaw.
- **Model**: each axis is a linear function of time on each segment (a constant velocity is a
  zero slope; a ramp is accelerating or decelerating). The cost of a segment is the summed
  squared residual of the per-axis least-squares line (:class:`PiecewiseLinearCost`, O(1) per
  segment from cumulative sums), after each axis is divided by its noise SD.
- **Rate**: the smoothed velocity is decimated to ``seg_rate_hz`` (10 Hz) before the search:
  the smoothing correlates neighbouring samples, and a likelihood cost on correlated samples
  overstates the evidence for a cut. At 10 Hz with a 0.25 s window neighbours are nearly
  independent.
- **Noise SD** per axis: 1.4826 · MAD of the residual from a local quadratic fit over
  ``1 s`` (robust to the few samples at kinks); floored at ``noise_floor`` (units of the axis).
- **Search**: ruptures' PELT with that cost, ``jump = 1`` on the decimated grid, shortest segment
  ``min_duration_s``, BIC-like penalty ``penalty_factor · 2d · log n`` (2d: slope and intercept
  of d axes) in units of the noise variance.
- **Kind per axis** (:func:`axis_kind`), from the fitted line's start and end velocities v0, v1
  of the segment: ``|v1 − v0| < dv_tol`` → ``constant`` if ``max(|v0|, |v1|) ≥ v_stop`` else
  ``stop``; otherwise ``accelerate`` when ``|v1| > |v0|``, else ``decelerate`` (a ramp through
  zero that ends faster than ``v_stop`` the other way is a reversal, counted as ``accelerate``
  in its new direction).
- **Primitive type** (the clustering): a segment's type is its tuple of per-axis (kind, sign)
  — e.g. ``fwd+:constant lat:stop yaw:stop`` — a partition of the segments by their
  quantised descriptors; neighbouring segments of one type are one primitive. A type is the
  same primitive in every demonstration.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

AXIS_NAMES = ("fwd", "lat", "yaw")
#: Per-axis kinds, in the order used for labels.
KINDS = ("stop", "accelerate", "constant", "decelerate")


@dataclass(frozen=True)
class SegmentOptions:
    """Parameters of :func:`segment_primitives` (defaults documented in the module docstring).

    window_s : float, s — Savitzky–Golay window of the velocity.
    seg_rate_hz : float, Hz — rate of the change-point search.
    penalty_factor : float — multiplier of the BIC-like penalty.
    min_duration_s : float, s — shortest segment.
    noise_floor : float — lowest noise SD per axis (m/s, m/s, rad/s).
    v_stop : tuple of 3 floats — speed below which an axis is stopped (m/s, m/s, rad/s).
    dv_tol : tuple of 3 floats — velocity change over a segment below which it is constant.
    """

    window_s: float = 0.25
    seg_rate_hz: float = 10.0
    penalty_factor: float = 3.0
    min_duration_s: float = 0.4
    noise_floor: float = 2e-3
    v_stop: tuple[float, float, float] = (0.08, 0.1, 0.08)
    dv_tol: tuple[float, float, float] = (0.1, 0.12, 0.1)


# ---------------------------------------------------------------------------
# velocity


def planar_velocity(t: np.ndarray, pos: np.ndarray, quat: np.ndarray, window_s: float = 0.25) -> np.ndarray:
    """The table's velocity in its own frame.

    Parameters
    ----------
    t : ndarray, shape (n,), s, uniform clock
    pos : ndarray, shape (n, 3), m, world frame
    quat : ndarray, shape (n, 4), (w, x, y, z), table orientation in the world frame

    Returns
    -------
    ndarray, shape (n, 3): forward (m/s), lateral (m/s), yaw rate (rad/s).
    """
    from scipy.signal import savgol_filter
    from scipy.spatial.transform import Rotation

    t = np.asarray(t, dtype=float)
    dt = float(np.median(np.diff(t)))
    yaw = np.unwrap(Rotation.from_quat(np.asarray(quat)[:, [1, 2, 3, 0]]).as_euler("ZYX")[:, 0])
    window = max(5, int(round(window_s / dt)) | 1)
    window = min(window, (len(t) - 1) | 1 if len(t) % 2 == 0 else len(t))
    d = savgol_filter(np.column_stack([pos[:, 0], pos[:, 1], yaw]), window, 2, deriv=1, delta=dt, axis=0)
    c, s = np.cos(yaw), np.sin(yaw)
    return np.column_stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1], d[:, 2]])


def noise_sd(x: np.ndarray, rate_hz: float, floor: float) -> np.ndarray:
    """Robust per-column noise SD of ``x`` (shape (n, d)): 1.4826 · MAD of the residual from a local
    quadratic fit over 1 s (units of ``x``), at least ``floor``."""
    from scipy.signal import savgol_filter

    n = len(x)
    window = min(max(5, int(round(rate_hz)) | 1), n if n % 2 else n - 1)
    if window < 5:
        return np.full(x.shape[1], float(floor))
    resid = x - savgol_filter(x, window, 2, axis=0)
    mad = np.median(np.abs(resid - np.median(resid, axis=0)), axis=0)
    return np.maximum(1.4826 * mad, floor)


# ---------------------------------------------------------------------------
# cost and search


def _cost_class():
    from ruptures.base import BaseCost

    class PiecewiseLinearCost(BaseCost):
        """ruptures cost: summed squared residual of a least-squares line per column on ``[start, end)``."""

        model = "piecewise_linear"
        min_size = 3

        def fit(self, signal):
            x = np.asarray(signal, dtype=float)
            x = x.reshape(-1, 1) if x.ndim == 1 else x
            self.signal = x
            k = np.arange(len(x), dtype=float)
            k = k - k.mean()
            xc = x - x.mean(axis=0)

            def cums(a):
                return np.concatenate([np.zeros((1,) + a.shape[1:]), np.cumsum(a, axis=0)])

            self._n = cums(np.ones(len(x)))
            self._k, self._kk = cums(k), cums(k * k)
            self._y, self._yy, self._ky = cums(xc), cums(xc * xc), cums(xc * k[:, None])
            return self

        def error(self, start, end):
            from ruptures.exceptions import NotEnoughPoints

            if end - start < self.min_size:
                raise NotEnoughPoints
            n = self._n[end] - self._n[start]
            sk, skk = self._k[end] - self._k[start], self._kk[end] - self._kk[start]
            sy, syy, sky = self._y[end] - self._y[start], self._yy[end] - self._yy[start], self._ky[end] - self._ky[start]
            vkk = skk - sk * sk / n
            cyy = syy - sy * sy / n
            cky = sky - sk * sy / n
            return float(np.sum(np.maximum(cyy - cky * cky / vkk, 0.0)))

    return PiecewiseLinearCost


def piecewise_linear_cost():
    """A fresh instance of the ruptures cost of the module docstring (ruptures imported on demand)."""
    return _cost_class()()


def change_points(x: np.ndarray, penalty_factor: float, min_size: int) -> list[int]:
    """Segment ends of one noise-scaled series, shape (n, d) (sorted indices, the last = n): PELT with
    :func:`piecewise_linear_cost` and the penalty ``penalty_factor · 2d · log n``."""
    import ruptures

    n, d = x.shape
    size = max(int(min_size), 3)
    if n < 2 * size:
        return [n]
    algo = ruptures.Pelt(custom_cost=piecewise_linear_cost(), min_size=size, jump=1).fit(x)
    return [int(b) for b in algo.predict(pen=float(penalty_factor) * 2 * d * np.log(n))]


# ---------------------------------------------------------------------------
# segments and their kinds


@dataclass(frozen=True)
class Segment:
    """One segment of a demonstration: ``[start_s, end_s)`` and the fitted line's velocities.

    v0, v1 : tuple of 3 floats — fitted velocity at the segment's start and end (fwd m/s, lat m/s,
    yaw rad/s). kinds : per-axis kind (:data:`KINDS`). type : the primitive type label.
    """

    start_s: float
    end_s: float
    v0: tuple[float, float, float]
    v1: tuple[float, float, float]
    kinds: tuple[str, str, str]
    type: str

    @property
    def mean_velocity(self) -> np.ndarray:
        """Mean of the fitted start and end velocities, shape (3,): forward m/s, lateral m/s, turning rad/s."""
        return (np.asarray(self.v0) + np.asarray(self.v1)) / 2


def axis_kind(v0: float, v1: float, v_stop: float, dv_tol: float) -> str:
    """The kind of one axis on one segment from its fitted start and end velocities (module docstring)."""
    if abs(v1 - v0) < dv_tol:
        return "constant" if max(abs(v0), abs(v1)) >= v_stop else "stop"
    if v0 * v1 < 0 and min(abs(v0), abs(v1)) >= v_stop:
        return "accelerate"  # a reversal: a ramp that ends moving the other way
    return "accelerate" if abs(v1) > abs(v0) else "decelerate"


def _sign(v0: float, v1: float, kind: str) -> str:
    if kind == "stop":
        return ""
    v = v1 if kind in ("accelerate", "constant") else v0
    return "+" if v >= 0 else "-"


def type_label(v0: Sequence[float], v1: Sequence[float], opts: SegmentOptions) -> tuple[tuple[str, ...], str]:
    """Per-axis kinds and the primitive type label, e.g. ``"fwd+:constant lat:stop yaw:stop"``."""
    kinds = tuple(axis_kind(a, b, s, tol) for a, b, s, tol in zip(v0, v1, opts.v_stop, opts.dv_tol))
    label = " ".join(f"{name}{_sign(a, b, k)}:{k}" for name, a, b, k in zip(AXIS_NAMES, v0, v1, kinds))
    return kinds, label


def fit_line(t: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares line per column of ``v`` (shape (m, d)) over ``t`` (s): values at ``t[0]`` and
    ``t[-1]``."""
    A = np.column_stack([np.ones_like(t), t - t[0]])
    coef, *_ = np.linalg.lstsq(A, v, rcond=None)
    return coef[0], coef[0] + coef[1] * (t[-1] - t[0])


def segment_primitives(t: np.ndarray, vel: np.ndarray, opts: SegmentOptions = SegmentOptions()) -> list[Segment]:
    """Constant-velocity primitives of one demonstration.

    Parameters
    ----------
    t : ndarray, shape (n,), s, uniform clock
    vel : ndarray, shape (n, 3), table-frame velocity (:func:`planar_velocity`)

    Returns
    -------
    list of Segment, in time order, covering ``[t[0], t[-1]]``; neighbours of one type merged.
    """
    t = np.asarray(t, dtype=float)
    vel = np.asarray(vel, dtype=float)
    dt = float(np.median(np.diff(t)))
    step = max(1, int(round(1.0 / (opts.seg_rate_hz * dt))))
    ts, vs = t[::step], vel[::step]
    rate = 1.0 / (dt * step)
    scaled = vs / noise_sd(vs, rate, opts.noise_floor)
    ends = change_points(scaled, opts.penalty_factor, int(np.ceil(opts.min_duration_s * rate)))
    segs: list[Segment] = []
    for a, b in zip([0, *ends[:-1]], ends):
        v0, v1 = fit_line(ts[a:b], vs[a:b])
        kinds, label = type_label(v0, v1, opts)
        start = float(ts[a]) if a else float(t[0])
        end = float(ts[b]) if b < len(ts) else float(t[-1])
        if segs and segs[-1].type == label:
            prev = segs[-1]
            segs[-1] = Segment(prev.start_s, end, prev.v0, tuple(float(x) for x in v1), prev.kinds, label)
        else:
            segs.append(Segment(start, end, tuple(float(x) for x in v0), tuple(float(x) for x in v1), kinds, label))
    return segs


def boundaries(segments: Sequence[Segment]) -> list[float]:
    """Interior boundaries (s) of a segmentation."""
    return [s.start_s for s in segments[1:]]


def labels_at(t: np.ndarray, segments: Sequence[Segment]) -> np.ndarray:
    """The primitive type label at every time of ``t`` (s), shape (n,), str."""
    starts = np.array([s.start_s for s in segments])
    idx = np.clip(np.searchsorted(starts, np.asarray(t) + 1e-9, side="right") - 1, 0, len(segments) - 1)
    return np.array([segments[i].type for i in idx], dtype=object)


# ---------------------------------------------------------------------------
# ground truth of a piecewise-linear velocity profile, and a seeded synthetic generator


@dataclass(frozen=True)
class Phase:
    """One phase of a planned velocity profile: the velocity ramps linearly from the previous phase's
    to ``velocity`` (fwd m/s, lat m/s, yaw rad/s) over ``ramp_s``, then holds for ``hold_s``."""

    velocity: tuple[float, float, float]
    ramp_s: float
    hold_s: float


def profile(phases: Sequence[Phase], rate_hz: float, start=(0.0, 0.0, 0.0),
            lead_s: float = 1.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The planned velocity of ``phases`` on a uniform clock, with its truth.

    Starts with ``lead_s`` at ``start``. Returns ``t`` (n,) s, ``vel`` (n, 3), and the knot times
    (s): every start and end of a ramp (ramps of zero length count once).
    """
    knots_t, knots_v = [0.0, lead_s], [np.asarray(start, float)] * 2
    for ph in phases:
        t_ramp = knots_t[-1] + ph.ramp_s
        knots_t += [t_ramp, t_ramp + ph.hold_s]
        knots_v += [np.asarray(ph.velocity, float)] * 2
    t = np.arange(0.0, knots_t[-1], 1.0 / rate_hz)
    vel = np.column_stack([np.interp(t, knots_t, [v[i] for v in knots_v]) for i in range(3)])
    return t, vel, np.array(knots_t[1:-1])


def truth_labels(t: np.ndarray, vel: np.ndarray, knots_s: Sequence[float], opts: SegmentOptions = SegmentOptions()
                 ) -> np.ndarray:
    """True primitive type per sample of a piecewise-linear profile with the given knots (s): every
    piece between knots labelled by :func:`type_label` of its end velocities, an axis ramping when it
    changes by ``dv_tol`` in all or per second (a short piece of a slow ramp is still a ramp; equal
    neighbours are one primitive)."""
    edges = [float(t[0]), *[k for k in knots_s if t[0] < k < t[-1]], float(t[-1]) + 1e-9]
    out = np.empty(len(t), dtype=object)
    for a, b in zip(edges[:-1], edges[1:]):
        m = (t >= a) & (t < b)
        if not m.any():
            continue
        v0 = np.array([np.interp(a, t, vel[:, i]) for i in range(3)])
        v1 = np.array([np.interp(min(b, t[-1]), t, vel[:, i]) for i in range(3)])
        # a planned piece ramps when it changes by dv_tol per second or more, however short it is
        dv = np.maximum(np.abs(v1 - v0) / max(min(b, t[-1]) - a, 1e-9), np.abs(v1 - v0))
        tol = tuple(0.0 if d >= tol else np.inf for d, tol in zip(dv, opts.dv_tol))
        out[m] = type_label(v0, v1, SegmentOptions(**{**opts.__dict__, "dv_tol": tol}))[1]
    return out


def synthetic_phases(rng: np.random.Generator, n_phases: int = 6) -> list[Phase]:
    """Random leader-like phases: walk forward, stop, turn, step sideways, with drawn speeds and ramps."""
    moves = [(0.5, 0.0, 0.0), (0.0, 0.0, 0.0), (0.3, 0.0, 0.35), (0.0, 0.25, 0.0), (0.0, -0.25, 0.0),
             (0.7, 0.0, 0.0), (0.0, 0.0, -0.35)]
    out, prev = [], -1
    for _ in range(n_phases):
        i = int(rng.integers(len(moves)))
        while i == prev:
            i = int(rng.integers(len(moves)))
        prev = i
        v = np.asarray(moves[i]) * rng.uniform(0.8, 1.2)
        out.append(Phase(tuple(float(x) for x in v), float(rng.uniform(0.6, 1.2)), float(rng.uniform(1.5, 3.0))))
    return out


def velocity_knots(t: np.ndarray, v: np.ndarray, tol: float = 1e-5, merge_s: float = 0.05) -> np.ndarray:
    """Where a piecewise-linear velocity (shape (n, d), sampled at ``t`` s) changes slope: the times of the
    samples whose second difference exceeds ``tol`` on any axis, those within ``merge_s`` of the previous
    one merged into it (s)."""
    v = np.asarray(v, dtype=float).reshape(len(t), -1)
    if len(t) < 3:
        return np.array([])
    d2 = np.abs(np.diff(v, n=2, axis=0)).max(axis=1)
    idx = np.flatnonzero(d2 > tol) + 1
    out: list[float] = []
    for k in idx:
        if not out or t[k] - out[-1] > merge_s:
            out.append(float(t[k]))
    return np.array(out)


def dyad_truth(t: np.ndarray, walked: Sequence[np.ndarray], opts: SegmentOptions = SegmentOptions(),
               accel_tol: float = 0.15, weights: Sequence[Sequence[float]] | None = None) -> np.ndarray:
    """True primitive type per sample of a dyad run from its carriers' walked velocities (each shape (n, 3),
    the table centre's velocity a carrier walks, heading frame).

    The pair's plan is their mean, weighted per axis by ``weights`` (one 3-vector per carrier: the
    carriers' stiffness, as the table sits between two springs; None: equal). Per sample and axis it ramps where its rate of change exceeds
    ``accel_tol`` (m/s², rad/s²) — ``accelerate`` when the speed grows, else ``decelerate`` — and is
    otherwise ``constant`` at a speed of at least ``opts.v_stop``, else ``stop``; the labels are those of
    :func:`type_label`. A run of one label shorter than ``opts.min_duration_s`` (no segmenter resolves it)
    takes the label before it.
    """
    w = np.ones((len(walked), 3)) if weights is None else np.asarray(weights, float).reshape(len(walked), 3)
    mean = sum(wi * np.asarray(v, float) for wi, v in zip(w, walked)) / w.sum(axis=0)
    rate = np.gradient(mean, t, axis=0)
    labels = []
    for v, a in zip(mean, rate):
        parts = []
        for name, vi, ai, stop in zip(AXIS_NAMES, v, a, opts.v_stop):
            if abs(ai) > accel_tol:
                kind = "accelerate" if vi * ai > 0 or abs(vi) < 1e-9 else "decelerate"
                sign = "+" if (vi if abs(vi) > 1e-9 else ai) >= 0 else "-"
            elif abs(vi) >= stop:
                kind, sign = "constant", "+" if vi >= 0 else "-"
            else:
                kind, sign = "stop", ""
            parts.append(f"{name}{sign}:{kind}")
        labels.append(" ".join(parts))
    out = np.array(labels, dtype=object)
    starts = [0, *(np.flatnonzero(out[1:] != out[:-1]) + 1).tolist(), len(out)]
    for a, b in zip(starts[:-1], starts[1:]):
        if a > 0 and t[b - 1] - t[a] < opts.min_duration_s:
            out[a:b] = out[a - 1]
    return out
