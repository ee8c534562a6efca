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

Units: m, s, rad, N; ``(n, 3)`` arrays of points in the object's frame unless named otherwise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from lfdpipe.criteria import noise_variance, window_sum, windowed_variance

__all__ = ["LimitCycle", "corotating_frame", "cylindrical", "steady_criterion", "swept_rounds"]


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
