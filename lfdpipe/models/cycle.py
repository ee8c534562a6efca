"""A periodic motion about an object's axis: the limit-cycle DS, the co-rotating frame and the steady criterion.

A choice beyond both papers (docs/bimanual.md, "The stir"): stirring is a circle pressed on a bowl's wall. In
the bowl's frame no axis holds the press (sliding and pressing share the horizontal plane), and the T-RO
criterion (eq. 5) rewards a variable that *changes* within its window ω, so a press that is steady for many
windows scores below zero. Three pieces make the stir a state:

- :func:`corotating_frame`: the frame that turns with the tool point about the object's z axis (x radial
  outwards, y tangential, z the axis). In it the press is the radial force, sliding is tangential.
- :func:`steady_criterion`: a criterion for a variable that is *steady and significant*: consistent across
  demonstrations and within a window relative to its own size, ``1 − sqrt(var_trial + var_win) / |μ|``.
- :class:`LimitCycle`: ṙ = −k_r (r − r*), θ̇ = ω, ż = −k_z (z − z*) in cylindrical coordinates of the object's
  frame, whose circle r = r*, z = z* attracts every start off the axis, by construction.
- :func:`convergence_rate` (with :func:`approach_samples`, :func:`coordinate_velocity`): k_r, k_z of that law from
  the demonstrations' own approach onto the circle; :func:`drag_force`: the tangential force the tool applied
  along the motion, which the runtime's phase lead must supply through the tangential stiffness.

Units: m, s, rad, N; ``(n, 3)`` arrays of points in the object's frame unless named otherwise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from lfdpipe.criteria import noise_variance, window_sum, windowed_variance

__all__ = ["GAIN_RANGE", "LimitCycle", "RateFit", "approach_samples", "convergence_rate", "coordinate_velocity", "corotating_frame",
           "cylindrical", "drag_force", "steady_criterion", "swept_rounds"]

#: The range a fitted convergence rate is clipped to, 1/s. Below 0.5 /s (a 2 s time constant) the cycle would not
#: reach its circle within the demonstrations' 1–3 s approach; above 20 /s (50 ms) the runtime's explicit step at
#: 100 Hz (k·dt ≤ 0.2) and the impedance (its ≈ 0.05–0.1 s response) could not follow the law any more.
GAIN_RANGE = (0.5, 20.0)
#: Least pooled samples of a convergence-rate fit, and the least largest error (m) they must span: below it the
#: regression is on tracking noise (ill-conditioned: 5 mm is 50× the 0.1 mm noise), and the fit falls back.
MIN_GAIN_SAMPLES = 20
MIN_GAIN_ERROR_M = 0.005
#: Least share of the approach velocities' variance the fitted law must explain (R²): below 0 it describes them
#: worse than their mean (a constant-speed move is no first-order convergence), and the fit falls back.
MIN_GAIN_R2 = 0.0
#: A coordinate that never moves towards its target faster than this (m/s) does not approach it
#: (:func:`approach_samples`): 1 cm/s, well above the Savitzky–Golay velocity's noise on 0.1 mm tracking noise.
REST_M_S = 0.01
#: The quantile of the demonstrations' tangential drag the phase lead is sized for (:func:`drag_force`).
DRAG_QUANTILE = 95.0


@dataclass(frozen=True)
class LimitCycle:
    """ṙ = −k_radial (r − radius), θ̇ = omega, ż = −k_axial (z − height) about the z axis (module docstring).

    Attributes
    ----------
    radius : float
        r* > 0, m.
    height : float
        z*, m.
    omega : float
        Angular speed, rad/s (positive: counter-clockwise seen from +z).
    k_radial, k_axial : float
        Convergence rates, 1/s, > 0.
    """

    radius: float
    height: float
    omega: float
    k_radial: float
    k_axial: float

    def __post_init__(self) -> None:
        if not self.radius > 0:
            raise ValueError(f"LimitCycle.radius={self.radius} must be > 0 m")
        if not (self.k_radial > 0 and self.k_axial > 0):
            raise ValueError(f"LimitCycle gains k_radial={self.k_radial}, k_axial={self.k_axial} must be > 0 (1/s)")

    def velocity(self, p: np.ndarray) -> np.ndarray:
        """ṗ at points ``p`` (n, 3) or (3,), m, object frame → m/s, same shape. On the axis (r = 0) the
        radial direction is undefined; there ṗ is the axial part only."""
        p = np.asarray(p, dtype=float)
        x, y, z = p[..., 0], p[..., 1], p[..., 2]
        r = np.hypot(x, y)
        safe = np.where(r > 0, r, 1.0)
        cos, sin = np.where(r > 0, x / safe, 0.0), np.where(r > 0, y / safe, 0.0)
        rdot = -self.k_radial * (r - self.radius) * (r > 0)
        tang = self.omega * r
        return np.stack([rdot * cos - tang * sin, rdot * sin + tang * cos, -self.k_axial * (z - self.height)], -1)

    def distance(self, p: np.ndarray) -> np.ndarray:
        """Distance of ``p`` (n, 3) or (3,) from the cycle's circle, m."""
        p = np.asarray(p, dtype=float)
        return np.hypot(np.hypot(p[..., 0], p[..., 1]) - self.radius, p[..., 2] - self.height)

    def integrate(self, p0: np.ndarray, dt: float, n: int) -> np.ndarray:
        """The exact flow from ``p0`` (3,) with r > 0: ``n + 1`` points at ``k · dt`` s, shape (n + 1, 3)."""
        r0, th0, z0 = cylindrical(np.asarray(p0, dtype=float)[None])[0]
        t = np.arange(n + 1) * float(dt)
        r = self.radius + (r0 - self.radius) * np.exp(-self.k_radial * t)
        th = th0 + self.omega * t
        z = self.height + (z0 - self.height) * np.exp(-self.k_axial * t)
        return np.column_stack([r * np.cos(th), r * np.sin(th), z])


def cylindrical(p: np.ndarray) -> np.ndarray:
    """(r, θ, z) of points ``p`` (n, 3) about the z axis; θ in (−π, π], rad."""
    p = np.asarray(p, dtype=float)
    return np.column_stack([np.hypot(p[:, 0], p[:, 1]), np.arctan2(p[:, 1], p[:, 0]), p[:, 2]])


def corotating_frame(obj_rot: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """The co-rotating frame at angle(s) ``theta`` (n,) rad about the object's z axis: rotations (n, 3, 3) whose
    columns are the radial (outwards), tangential and axial unit vectors in the base frame.

    ``obj_rot`` (n, 3, 3) or (3, 3): the object's rotation (columns: its axes in base)."""
    theta = np.atleast_1d(np.asarray(theta, dtype=float))
    c, s = np.cos(theta), np.sin(theta)
    local = np.zeros((theta.size, 3, 3))
    local[:, 0, 0], local[:, 1, 0] = c, s
    local[:, 0, 1], local[:, 1, 1] = -s, c
    local[:, 2, 2] = 1.0
    return np.asarray(obj_rot, dtype=float) @ local


def swept_rounds(theta: np.ndarray) -> float:
    """Signed turns swept by angles ``theta`` (n,) rad sampled finely enough (|Δθ| < π per sample)."""
    theta = np.asarray(theta, dtype=float)
    return float((np.unwrap(theta)[-1] - np.unwrap(theta)[0]) / (2 * math.pi)) if theta.size else 0.0


def steady_criterion(x: np.ndarray, window: int, significance: float = 9.0) -> tuple[np.ndarray, np.ndarray]:
    """The steady criterion of a scalar variable of N aligned demonstrations ``x`` (N, T).

    With ``m_i(t)`` demo i's mean over the centred window of ``window`` samples, ``μ(t) = mean_i m_i(t)``,
    ``var_trial(t) = Var_i m_i(t)`` (across demos) and ``var_win(t) = mean_i Var_window x_i`` (within):

        C_s(t) = clip(1 − sqrt(var_trial + var_win) / |μ|, −1, 1)

    1 for a level that is the same in every demo and never changes; 0 where the spread equals the level; −1
    where the spread is at least twice the level. ``significant`` where ``μ² > κ σ²`` (σ² the noise variance
    of first differences, :func:`lfdpipe.criteria.noise_variance`; κ = ``significance``): the level stands
    out of the noise. Returns ``(C_s, significant)``, each shape (T,).
    """
    x = np.asarray(x, dtype=float)
    if x.ndim != 2 or x.shape[0] < 2:
        raise ValueError(f"steady_criterion needs (N >= 2, T) aligned demonstrations, got shape {x.shape}")
    n = window_sum(np.ones(x.shape[1]), window)
    m = window_sum(x, window) / n
    mu = m.mean(axis=0)
    spread = np.sqrt(m.var(axis=0) + windowed_variance(x, window).mean(axis=0))
    with np.errstate(divide="ignore", invalid="ignore"):
        c = np.where(np.abs(mu) > 0, 1.0 - spread / np.abs(mu), -1.0)
    sig = mu * mu > significance * noise_variance(x)
    return np.clip(c, -1.0, 1.0), sig


def coordinate_velocity(x: np.ndarray, rate_hz: float, window_s: float = 0.1) -> np.ndarray:
    """The time derivative of a sampled coordinate ``x`` (n,) (m → m/s) at ``rate_hz``: a Savitzky–Golay
    derivative (``scipy.signal.savgol_filter``, quadratic, over ``window_s``, ≥ 5 samples), so 0.1 mm of tracking
    noise at 100 Hz does not become 1 cm/s of velocity noise. Fewer samples than the window: ``np.gradient``."""
    from scipy.signal import savgol_filter

    x = np.asarray(x, dtype=float)
    n = max(5, int(round(window_s * rate_hz)) | 1)
    if x.size < n:
        return np.gradient(x) * rate_hz if x.size > 1 else np.zeros_like(x)
    return savgol_filter(x, n, 2, deriv=1, delta=1.0 / rate_hz)


def approach_samples(err: np.ndarray, vel: np.ndarray, far: float = 0.5, rest_m_s: float = REST_M_S) -> np.ndarray:
    """Which samples of one demonstration show its last approach onto the target: a boolean mask (n,).

    ``err`` (n,) is the coordinate minus its target (m), ``vel`` (n,) its velocity (m/s), over the span from
    where the approach may begin to the touch (the last sample). The approach *starts* at the last local minimum
    of the speed towards the target, ``−sign(err)·vel`` (at rest, turning from moving away, or slowing between two
    moves), while still at least ``far`` × its largest error over the span from the target (none such: the span's
    first sample). So an earlier move to another level (the demonstrators stop above the bowl before they come
    down, or hold the spoon 3 cm off the wall before they move out to it) is left out: its target is not the
    circle's. The mask holds the approach from its fastest sample towards the target to the
    end: the decelerating part, where the error shrinks with the speed, as in a first-order law ``ė = −k e``.
    The acceleration before it (speed growing while the error shrinks, a hand's bell-shaped speed profile) is no
    convergence, and would weigh the largest errors with near-zero speeds. Empty where it never approaches faster
    than ``rest_m_s``.
    """
    err, vel = np.asarray(err, dtype=float), np.asarray(vel, dtype=float)
    mask = np.zeros(err.shape, dtype=bool)
    if err.size == 0:
        return mask
    toward = -np.sign(err) * vel
    prev, nxt = np.r_[np.inf, toward[:-1]], np.r_[toward[1:], np.inf]
    waiting = np.flatnonzero((toward <= np.minimum(prev, nxt)) & (np.abs(err) >= far * np.max(np.abs(err))))
    start = int(waiting[-1]) if waiting.size else 0
    if not np.max(toward[start:]) > rest_m_s:
        return mask
    mask[start + int(np.argmax(toward[start:])):] = True
    return mask


class RateFit(NamedTuple):
    """A convergence rate (:func:`convergence_rate`): ``k`` 1/s; ``fitted`` (else the fallback); ``r2`` the share
    of the samples' velocity variance the law ``−k e`` explains, 1 − Σ(v + k e)² / Σ(v − v̄)² (``None`` when no
    slope was fitted; below 0 the law describes the velocities worse than their mean, e.g. a constant-speed approach;
    clipped at −1)."""

    k: float
    fitted: bool
    r2: float | None


def convergence_rate(err: np.ndarray, vel: np.ndarray, fallback: float, *, bounds: tuple[float, float] = GAIN_RANGE,
                     min_samples: int = MIN_GAIN_SAMPLES, min_error_m: float = MIN_GAIN_ERROR_M,
                     min_r2: float = MIN_GAIN_R2) -> RateFit:
    """The rate ``k`` (1/s) of ``ė = −k e`` from pooled samples: ``RateFit(k, fitted, r2)``.

    ``err`` (n,) m and ``vel`` (n,) m/s: the errors and velocities of the selected samples of every
    demonstration (:func:`approach_samples`), concatenated. ``k = −argmin_k ‖v + k e‖²`` (``np.linalg.lstsq``,
    through the origin: the law has no offset), clipped to ``bounds``. Falls back to ``(fallback, False, None)`` with
    fewer than ``min_samples`` samples, a largest error below ``min_error_m`` (the regressor spans no more than
    the tracking noise: the slope is ill-conditioned), or a slope that is not a convergence (k ≤ 0, not finite);
    to ``(fallback, False, r2)`` where the law explains less than ``min_r2`` of the velocities' variance (it does
    not describe the approach: its slope is no rate).
    """
    err, vel = np.asarray(err, dtype=float).ravel(), np.asarray(vel, dtype=float).ravel()
    ok = np.isfinite(err) & np.isfinite(vel)
    err, vel = err[ok], vel[ok]
    if err.size < min_samples or not np.max(np.abs(err)) >= min_error_m:
        return RateFit(float(fallback), False, None)
    (slope,), *_ = np.linalg.lstsq(err[:, None], vel, rcond=None)
    k = -float(slope)
    if not (math.isfinite(k) and k > 0):
        return RateFit(float(fallback), False, None)
    spread, residual = float(np.sum((vel - vel.mean()) ** 2)), float(np.sum((vel + k * err) ** 2))
    r2 = max(-1.0, 1.0 - residual / spread) if spread > 0 else (1.0 if residual == 0 else -1.0)  # of the slope
    return RateFit(float(np.clip(k, *bounds)), True, r2) if r2 >= min_r2 else RateFit(float(fallback), False, r2)


def drag_force(f_t: np.ndarray, quantile: float = DRAG_QUANTILE) -> float:
    """The tangential force the tool must supply to slide at the demonstrated speed, N (≥ 0): the ``quantile``
    percentile of ``f_t`` (n,), the force the tool applied along its direction of motion on the surface (in the
    co-rotating frame: ``sign(ω) · (−e_t · F_sensed)``) over the demonstrations' contact samples. A runtime's
    tangential spring of stiffness K_t supplies it at a lead of ``drag / K_t`` m; at the high quantile, it
    supplies the friction's peaks too, not only its mean. No samples: 0."""
    f_t = np.asarray(f_t, dtype=float).ravel()
    f_t = f_t[np.isfinite(f_t)]
    return max(0.0, float(np.percentile(f_t, quantile))) if f_t.size else 0.0
