"""Per-step path primitives of the simulated teachers (the grating and stirring worlds): a minimum-jerk
profile, a lifted Bezier arc, and scalar quaternion helpers on MuJoCo's C functions (one quaternion at a
time inside the control loop, where a ``scipy.spatial.transform.Rotation`` per call costs more than the
arithmetic). Quaternions ``(w, x, y, z)``, positions in metres, ``s`` a normalised time in [0, 1].
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

__all__ = ["lifted_arc", "min_jerk", "quat_mul", "shortest_arc", "slerp", "tool_z"]


def min_jerk(s: float) -> tuple[float, float]:
    """Minimum-jerk profile and its derivative at normalised time s in [0, 1]."""
    if s <= 0.0:
        return 0.0, 0.0
    if s >= 1.0:
        return 1.0, 0.0
    return s**3 * (10 - 15 * s + 6 * s * s), 30 * s * s * (1 - s) ** 2


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The Hamilton product ``a ⊗ b``."""
    out = np.empty(4)
    mujoco.mju_mulQuat(out, a, b)
    return out


def shortest_arc(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Shortest-arc quaternion rotating unit vector ``a`` onto ``b``."""
    c = float(a @ b)
    if c < -1.0 + 1e-9:
        perp = np.cross(a, [1.0, 0.0, 0.0])
        if np.linalg.norm(perp) < 1e-6:
            perp = np.cross(a, [0.0, 1.0, 0.0])
        perp /= np.linalg.norm(perp)
        return np.array([0.0, *perp])
    q = np.array([1.0 + c, *np.cross(a, b)])
    return q / np.linalg.norm(q)


def slerp(q0: np.ndarray, q1: np.ndarray, s: float) -> np.ndarray:
    """Spherical interpolation from ``q0`` (s = 0) to ``q1`` (s = 1) along the shorter arc."""
    dot = float(q0 @ q1)
    if dot < 0.0:
        q1, dot = -q1, -dot
    if dot > 0.9995:
        q = q0 + s * (q1 - q0)
        return q / np.linalg.norm(q)
    theta = math.acos(dot)
    return (math.sin((1 - s) * theta) * q0 + math.sin(s * theta) * q1) / math.sin(theta)


def lifted_arc(a: np.ndarray, b: np.ndarray, lift: float, s: float) -> tuple[np.ndarray, np.ndarray]:
    """Point and derivative (d/ds) of the cubic Bezier ``a, a + lift z, b + lift z, b``.

    The curve leaves ``a`` and arrives at ``b`` vertically; its horizontal
    progress is ``3 s^2 - 2 s^3`` and its height above the straight line
    ``3 lift s (1 - s)`` (0.75 ``lift`` at the middle).
    """
    up = np.array([0.0, 0.0, lift])
    c, d = a + up, b + up
    u = 1.0 - s
    pos = u**3 * a + 3 * u * u * s * c + 3 * u * s * s * d + s**3 * b
    der = 3 * u * u * (c - a) + 6 * u * s * (d - c) + 3 * s * s * (b - d)
    return pos, der


def tool_z(quat: np.ndarray) -> np.ndarray:
    """The tool axis: the z axis of the frame with orientation ``quat``, in its parent's frame."""
    mat = np.empty(9)
    mujoco.mju_quat2Mat(mat, quat)
    return mat.reshape(3, 3)[:, 2]
