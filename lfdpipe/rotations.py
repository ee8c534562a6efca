"""Quaternion conventions and small wrappers over :mod:`scipy.spatial.transform`.

One order everywhere after ingest: ``(w, x, y, z)``. ROS messages carry
``(x, y, z, w)``; convert at the boundary with :func:`xyzw_to_wxyz`.
"""

from __future__ import annotations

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
    q = np.atleast_2d(rel.as_quat())                       # scipy order x, y, z, w
    tau = 2.0 * np.arctan2(q[:, 2], q[:, 3])
    return (tau + np.pi) % (2 * np.pi) - np.pi
