"""Quaternion conventions and small wrappers over :mod:`scipy.spatial.transform`.

One order everywhere after ingest: ``(w, x, y, z)``. ROS messages carry
``(x, y, z, w)``; convert at the boundary with :func:`xyzw_to_wxyz`.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial.transform import Rotation


def xyzw_to_wxyz(quat_xyzw: np.ndarray) -> np.ndarray:
    """Reorder quaternions ``(x, y, z, w)`` → ``(w, x, y, z)``; shape (..., 4)."""
    q = np.asarray(quat_xyzw, dtype=np.float64)
    return q[..., [3, 0, 1, 2]]


def wxyz_to_xyzw(quat_wxyz: np.ndarray) -> np.ndarray:
    """Reorder quaternions ``(w, x, y, z)`` → ``(x, y, z, w)``; shape (..., 4)."""
    q = np.asarray(quat_wxyz, dtype=np.float64)
    return q[..., [1, 2, 3, 0]]


def normalize(quat: np.ndarray) -> np.ndarray:
    """Unit quaternions, shape (n, 4); any component order."""
    q = np.asarray(quat, dtype=np.float64)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def sign_continuous(quat_wxyz: np.ndarray) -> np.ndarray:
    """Flip signs so consecutive quaternions have a non-negative dot product.

    ``q`` and ``-q`` are the same rotation; interpolation, filtering and
    variances need one continuous branch. The first sample is put in the
    ``w >= 0`` hemisphere, every later sign follows from continuity.

    Parameters
    ----------
    quat_wxyz : ndarray, shape (n, 4)

    Returns
    -------
    ndarray, shape (n, 4)
    """
    q = np.asarray(quat_wxyz, dtype=np.float64)
    if q.shape[0] == 0:
        return q.copy()
    dots = np.einsum("ij,ij->i", q[1:], q[:-1])
    steps = np.where(dots < 0.0, -1.0, 1.0)
    signs = np.concatenate([[1.0], np.cumprod(steps)])
    if q[0, 0] < 0.0:
        signs = -signs
    return q * signs[:, None]


def rotation_from_wxyz(quat_wxyz: np.ndarray) -> Rotation:
    """:class:`scipy.spatial.transform.Rotation` from ``(w, x, y, z)`` quaternions."""
    # A copy: scipy's Cython kernels reject read-only buffers, and Demo arrays are read-only.
    return Rotation.from_quat(np.array(quat_wxyz, dtype=np.float64), scalar_first=True)


def rotation_to_wxyz(rot: Rotation) -> np.ndarray:
    """``(w, x, y, z)`` quaternions of a :class:`Rotation` (not yet sign-continuous)."""
    return rot.as_quat(scalar_first=True)


def rotate_into_base(quat_wxyz: np.ndarray, vec_local: np.ndarray) -> np.ndarray:
    """Express vectors given in a moving frame in the base frame.

    Parameters
    ----------
    quat_wxyz : ndarray, shape (n, 4)
        Orientation of the moving frame in the base frame, per sample.
    vec_local : ndarray, shape (n, 3)
        Vectors in the moving frame (e.g. a wrist F/T reading).

    Returns
    -------
    ndarray, shape (n, 3)
        ``R(q_i) @ v_i`` for every sample.
    """
    return rotation_from_wxyz(quat_wxyz).apply(np.array(vec_local, dtype=np.float64))


def twist_about_z(rel: Rotation) -> np.ndarray:
    """Twist angle(s) about the body z axis of rotation(s) ``rel`` (swing-twist decomposition).

    ``rel = swing · Rz(τ)`` with ``swing`` leaving z's direction where ``rel`` puts it; returns
    τ, shape (n,), rad in (−π, π].
    """
    return twist_about(rel, _EZ)


_EZ = np.array([0.0, 0.0, 1.0])


def tool_axis(tcp_m) -> np.ndarray:
    """The unit direction from the end effector to its tool point, shape (3,), EE frame; EE z for a tool point
    at the flange (``tcp_m`` (3,) m, EE frame)."""
    v = np.asarray(tcp_m, dtype=np.float64)
    n = float(np.linalg.norm(v))
    return v / n if n > 1e-9 else np.array([0.0, 0.0, 1.0])


def twist_about(rel: Rotation, axis: np.ndarray) -> np.ndarray:
    """Twist angle(s) of rotation(s) ``rel`` about the unit body ``axis`` (swing-twist decomposition;
    :func:`twist_about_z` for ``axis`` = z), shape (n,), rad in (−π, π]."""
    q = np.atleast_2d(rel.as_quat())                       # scipy order x, y, z, w
    tau = 2.0 * np.arctan2(q[:, :3] @ np.asarray(axis, dtype=np.float64), q[:, 3])
    return (tau + np.pi) % (2 * np.pi) - np.pi


def without_initial_twist(quat_wxyz: np.ndarray) -> np.ndarray:
    """Orientations ``q(t) ⊗ Rz(−τ₀)``: the twist about their own z axis at the first sample removed from all.

    ``τ₀`` is :func:`twist_about_z` of ``q(0)``. The frame keeps its origin, its z axis and how it turns after
    the first sample; its heading at the first sample becomes that of its swing (base x for an upright frame).
    This is the frame of an object symmetric about its z axis (a bowl) whose placed yaw carries no information
    while its turning does (``[ingest.objects.<name>] symmetry = "axial"``).

    quat_wxyz : ndarray, shape (n, 4), ``(w, x, y, z)``, n ≥ 1; returns shape (n, 4), sign-continuous.
    """
    rot = rotation_from_wxyz(np.asarray(quat_wxyz, dtype=np.float64))
    tau0 = float(twist_about_z(rot[0])[0])
    return sign_continuous(rotation_to_wxyz(rot * Rotation.from_rotvec([0.0, 0.0, -tau0])))


# --------------------------------------------------------------------------------------------
# Single rotations on the hot path (the runtime of Alg. 3 at 100 Hz): plain-float arithmetic.
#
# A :class:`Rotation` costs 20-60 µs to build in scipy 1.17 (array-API dispatch), a dozen of
# them per runtime step made the runtime the largest cost of a replay. These functions take and
# return one quaternion as a tuple of 4 floats ``(w, x, y, z)`` (or a 3-vector / a 3 × 3 matrix
# as tuples) and repeat scipy's own formulas in scipy's order of operations, so they agree with
# :mod:`scipy.spatial.transform` to the last bit or two (``tests/test_rotations.py``: to 1e-12
# on random input). Everything off the hot path keeps using :class:`Rotation`.
# --------------------------------------------------------------------------------------------

#: The identity rotation, ``(w, x, y, z)``.
QUAT_IDENTITY: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)


def quat_normalized(q) -> tuple[float, float, float, float]:
    """``q / |q|`` for one quaternion ``(w, x, y, z)`` (what ``Rotation.from_quat`` stores)."""
    w, x, y, z = q.tolist() if isinstance(q, np.ndarray) else q
    return _normalized(float(w), float(x), float(y), float(z))


def _normalized(w: float, x: float, y: float, z: float) -> tuple[float, float, float, float]:
    n = math.sqrt(x * x + y * y + z * z + w * w)
    if n == 0.0:
        raise ValueError("zero-norm quaternion")
    return (w / n, x / n, y / n, z / n)


def quat_inverse(q) -> tuple[float, float, float, float]:
    """Inverse of a unit quaternion ``(w, x, y, z)`` (``Rotation.inv``: the vector part negated)."""
    w, x, y, z = q
    return (w, -x, -y, -z)


def quat_multiply(p, q) -> tuple[float, float, float, float]:
    """The rotation ``p ∘ q`` (``q`` first), normalised, as ``Rotation(p) * Rotation(q)``."""
    pw, px, py, pz = p
    qw, qx, qy, qz = q
    cx, cy, cz = py * qz - pz * qy, pz * qx - px * qz, px * qy - py * qx
    return _normalized(pw * qw - px * qx - py * qy - pz * qz,
                       pw * qx + qw * px + cx, pw * qy + qw * py + cy, pw * qz + qw * pz + cz)


def quat_to_matrix(q) -> tuple[tuple[float, float, float], ...]:
    """Rotation matrix (rows) of a unit quaternion ``(w, x, y, z)``, as ``Rotation.as_matrix``."""
    w, x, y, z = q
    x2, y2, z2, w2 = x * x, y * y, z * z, w * w
    xy, zw, xz, yw, yz, xw = x * y, z * w, x * z, y * w, y * z, x * w
    return ((x2 - y2 - z2 + w2, 2 * (xy - zw), 2 * (xz + yw)),
            (2 * (xy + zw), -x2 + y2 - z2 + w2, 2 * (yz - xw)),
            (2 * (xz - yw), 2 * (yz + xw), -x2 - y2 + z2 + w2))


def quat_to_rotvec(q) -> tuple[float, float, float]:
    """Rotation vector (axis · angle, angle in [0, π]) of a unit quaternion, as ``Rotation.as_rotvec``."""
    w, x, y, z = q
    if w < 0 or (w == 0 and (x < 0 or (x == 0 and (y < 0 or (y == 0 and z < 0))))):
        w, x, y, z = -w, -x, -y, -z
    angle = 2 * math.atan2(math.sqrt(x * x + y * y + z * z), w)
    if angle <= 1e-3:
        a2 = angle * angle
        scale = 2 + a2 / 12 + 7 * a2 * a2 / 2880
    else:
        scale = angle / math.sin(angle / 2)
    return (scale * x, scale * y, scale * z)


def rotvec_to_quat(r) -> tuple[float, float, float, float]:
    """Unit quaternion ``(w, x, y, z)`` of a rotation vector, as ``Rotation.from_rotvec``."""
    rx, ry, rz = r.tolist() if isinstance(r, np.ndarray) else r
    angle = math.sqrt(rx * rx + ry * ry + rz * rz)
    if angle <= 1e-3:
        a2 = angle * angle
        scale = 0.5 - a2 / 48 + a2 * a2 / 3840
    else:
        scale = math.sin(angle / 2) / angle
    return (math.cos(angle / 2), rx * scale, ry * scale, rz * scale)


def quat_angle(q) -> float:
    """Rotation angle in [0, π] of a unit quaternion, as ``Rotation.magnitude``."""
    w, x, y, z = q
    return 2 * math.atan2(math.sqrt(x * x + y * y + z * z), abs(w))


def quat_twist_about_z(q) -> float:
    """:func:`twist_about_z` of one rotation given as a quaternion ``(w, x, y, z)``, rad."""
    tau = 2.0 * float(np.arctan2(q[3], q[0]))  # numpy's arctan2, as twist_about_z (libm's differs in the last bit)
    return (tau + math.pi) % (2 * math.pi) - math.pi


def matrix_apply(m, v) -> tuple[float, float, float]:
    """``m @ v`` for a 3 × 3 matrix given by rows (e.g. :func:`quat_to_matrix`) and a 3-vector."""
    (a, b, c), (d, e, f), (g, h, i) = m
    x, y, z = v
    return (a * x + b * y + c * z, d * x + e * y + f * z, g * x + h * y + i * z)


def matrix_apply_transposed(m, v) -> tuple[float, float, float]:
    """``m.T @ v`` (the inverse rotation) for a 3 × 3 matrix given by rows and a 3-vector."""
    (a, b, c), (d, e, f), (g, h, i) = m
    x, y, z = v
    return (a * x + d * y + g * z, b * x + e * y + h * z, c * x + f * y + i * z)


def quat_shortest_arc(a, b) -> tuple[float, float, float, float]:
    """The rotation ``(w, x, y, z)`` of least angle that turns unit vector ``a`` onto unit vector ``b`` (both base
    frame): axis ``a × b``, angle ``acos(a · b)``; for opposite vectors a half turn about an axis normal to ``a``."""
    ax, ay, az = a
    bx, by, bz = b
    cx, cy, cz = ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx
    w = 1.0 + ax * bx + ay * by + az * bz
    if w < 1e-12:  # opposite: any normal axis
        nx, ny, nz = (0.0, -az, ay) if abs(ax) < 0.9 else (-ay, ax, 0.0)
        n = math.sqrt(nx * nx + ny * ny + nz * nz)
        return (0.0, nx / n, ny / n, nz / n)
    return _normalized(w, cx, cy, cz)
