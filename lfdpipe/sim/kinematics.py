"""Kinematic helpers on a compiled MuJoCo model: site poses, Jacobians, IK.

Notation
--------
All positions are in metres and expressed in the world frame, which in the
grating scene is the robot base frame (origin at the base of ``link0`` on the
table top, z up).  Quaternions are ``(w, x, y, z)`` (MuJoCo's order) and map
site coordinates to world coordinates.  Jacobians are ``(6, nv)`` with the
translational rows first (m/rad) and the rotational rows last (rad/rad), both
in the world frame, as returned by ``mj_jacSite``.

The functions read ``data.site_xpos`` / ``data.site_xmat`` and the kinematic
quantities of ``data``: call ``mujoco.mj_forward`` (or at least
``mj_kinematics`` and ``mj_comPos``) after changing ``data.qpos``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

__all__ = ["IKResult", "site_jacobian", "site_pose", "solve_ik"]


def _site_id(model: mujoco.MjModel, name: str) -> int:
    site_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, name)
    if site_id < 0:
        raise KeyError(f"the model has no site named {name!r}")
    return site_id


def site_pose(
    model: mujoco.MjModel, data: mujoco.MjData, name: str
) -> tuple[np.ndarray, np.ndarray]:
    """Pose of a site in the world frame.

    Parameters
    ----------
    model, data : mujoco.MjModel, mujoco.MjData
        ``data`` must hold up-to-date kinematics (``mj_forward``).
    name : str
        Site name, e.g. ``"ee"``, ``"vegetable_tip"``, ``"grater_frame"``.

    Returns
    -------
    pos : ndarray, shape (3,)
        Site origin, metres, world frame (a copy).
    quat : ndarray, shape (4,)
        Site orientation ``(w, x, y, z)``, site-to-world, unit norm, ``w >= 0``.
    """
    site_id = _site_id(model, name)
    pos = np.array(data.site_xpos[site_id], dtype=float)
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, data.site_xmat[site_id])
    if quat[0] < 0.0:
        quat = -quat
    return pos, quat


def site_jacobian(model: mujoco.MjModel, data: mujoco.MjData, name: str) -> np.ndarray:
    """Geometric Jacobian of a site (``mj_jacSite``).

    Parameters
    ----------
    model, data : mujoco.MjModel, mujoco.MjData
        ``data`` must hold up-to-date kinematics (``mj_forward``).
    name : str
        Site name.

    Returns
    -------
    jac : ndarray, shape (6, nv)
        Rows 0-2: linear velocity of the site origin per unit ``qvel`` (m/rad),
        rows 3-5: angular velocity of the site (rad/s per rad/s); world frame.
    """
    site_id = _site_id(model, name)
    jac = np.zeros((6, model.nv))
    mujoco.mj_jacSite(model, data, jac[:3], jac[3:], site_id)
    return jac


@dataclass(frozen=True)
class IKResult:
    """Outcome of :func:`solve_ik`.

    Attributes
    ----------
    qpos : ndarray, shape (nq,)
        Joint configuration found (rad), within the joint ranges.
    pos_error : float
        Remaining position error of the site, metres.
    rot_error : float
        Remaining orientation (or axis) error of the site, rad (0 when no
        target orientation was given).
    converged : bool
        Whether both errors are below the requested tolerances.
    iterations : int
        Number of damped least-squares iterations performed.
    """

    qpos: np.ndarray
    pos_error: float
    rot_error: float
    converged: bool
    iterations: int

    def __post_init__(self) -> None:
        if self.pos_error < 0 or self.rot_error < 0:
            raise ValueError(
                f"IKResult errors must be >= 0, got pos_error={self.pos_error}, "
                f"rot_error={self.rot_error}"
            )


def solve_ik(
    model: mujoco.MjModel,
    site: str,
    target_pos: np.ndarray,
    target_quat: np.ndarray | None = None,
    q0: np.ndarray | None = None,
    *,
    target_axis: np.ndarray | None = None,
    tol_pos: float = 1e-5,
    tol_rot: float = 1e-4,
    max_iter: int = 500,
    damping: float = 1e-3,
) -> IKResult:
    """Damped least-squares inverse kinematics of one site, on a scratch copy.

    The model's joints must all be hinges or slides (``nq == nv``), as in the
    grating scene.  Mocap bodies stay at their model defaults; the caller's
    ``MjData`` is never touched.

    Parameters
    ----------
    model : mujoco.MjModel
        Compiled model.
    site : str
        Site to place, e.g. ``"vegetable_tip"``.
    target_pos : array_like, shape (3,)
        Desired site origin, metres, world frame.
    target_quat : array_like, shape (4,), optional
        Desired site orientation ``(w, x, y, z)``.
    target_axis : array_like, shape (3,), optional
        Desired direction of the site's z axis (world frame), the rotation
        about it left free, e.g. the tool axis of a symmetric held object.
        At most one of ``target_quat`` and ``target_axis``; position only when
        both are ``None``.
    q0 : array_like, shape (nq,), optional
        Start configuration (rad); the ``home`` keyframe when ``None``.
    tol_pos, tol_rot : float
        Convergence tolerances, metres and rad.
    max_iter : int
        Iteration cap.
    damping : float
        Levenberg-Marquardt damping (added to ``J J^T``), in (m or rad)^2.

    Returns
    -------
    IKResult
        Configuration and residuals; check ``converged``.
    """
    if model.nq != model.nv:
        raise ValueError(f"solve_ik needs nq == nv, got nq={model.nq}, nv={model.nv}")
    target_pos = np.asarray(target_pos, dtype=float).reshape(3)
    if target_quat is not None and target_axis is not None:
        raise ValueError("give at most one of target_quat and target_axis")
    if target_quat is not None:
        target_quat = np.asarray(target_quat, dtype=float).reshape(4)
        target_quat = target_quat / np.linalg.norm(target_quat)
    if target_axis is not None:
        target_axis = np.asarray(target_axis, dtype=float).reshape(3)
        target_axis = target_axis / np.linalg.norm(target_axis)
    data = mujoco.MjData(model)
    if q0 is None:
        key = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, "home")
        if key >= 0:
            mujoco.mj_resetDataKeyframe(model, data, key)
    else:
        data.qpos[:] = np.asarray(q0, dtype=float).reshape(model.nq)
    lo = np.full(model.nq, -np.inf)
    hi = np.full(model.nq, np.inf)
    limited = model.jnt_limited.astype(bool)
    lo[model.jnt_qposadr[limited]] = model.jnt_range[limited, 0]
    hi[model.jnt_qposadr[limited]] = model.jnt_range[limited, 1]
    site_id = _site_id(model, site)
    jac = np.zeros((6, model.nv))
    quat = np.empty(4)
    err_rot = np.zeros(3)
    pos_err = rot_err = np.inf
    it = 0
    for it in range(1, max_iter + 1):
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        err_pos = target_pos - data.site_xpos[site_id]
        pos_err = float(np.linalg.norm(err_pos))
        if target_quat is not None:
            mujoco.mju_mat2Quat(quat, data.site_xmat[site_id])
            # rotation vector taking the current orientation to the target,
            # in the world frame (mju_subQuat gives it in the current frame)
            local = np.zeros(3)
            mujoco.mju_subQuat(local, target_quat, quat)
            err_rot = data.site_xmat[site_id].reshape(3, 3) @ local
            rot_err = float(np.linalg.norm(err_rot))
        elif target_axis is not None:
            z_axis = data.site_xmat[site_id].reshape(3, 3)[:, 2]
            cross = np.cross(z_axis, target_axis)
            angle = math.atan2(np.linalg.norm(cross), float(z_axis @ target_axis))
            norm = np.linalg.norm(cross)
            if norm > 1e-12:
                err_rot = cross / norm * angle
            else:  # aligned, or exactly opposite: any perpendicular axis
                err_rot = np.zeros(3) if angle < 1.0 else np.cross(z_axis, [1.0, 0.0, 0.0])
            rot_err = float(angle)
        else:
            rot_err = 0.0
        if pos_err < tol_pos and rot_err < tol_rot:
            break
        mujoco.mj_jacSite(model, data, jac[:3], jac[3:], site_id)
        if target_quat is not None:
            j, e = jac, np.concatenate([err_pos, err_rot])
        elif target_axis is not None:
            # only the rotation perpendicular to the site z axis is constrained
            z_axis = data.site_xmat[site_id].reshape(3, 3)[:, 2]
            perp = np.eye(3) - np.outer(z_axis, z_axis)
            j, e = np.vstack([jac[:3], perp @ jac[3:]]), np.concatenate([err_pos, err_rot])
        else:
            j, e = jac[:3], err_pos
        dq = j.T @ np.linalg.solve(j @ j.T + damping * np.eye(j.shape[0]), e)
        step = np.max(np.abs(dq))
        if step > 0.2:  # rad; keeps the linearisation honest far from the goal
            dq *= 0.2 / step
        data.qpos[:] = np.clip(data.qpos + dq, lo, hi)
    converged = bool(pos_err < tol_pos and rot_err < tol_rot)
    return IKResult(
        qpos=np.array(data.qpos), pos_error=pos_err, rot_error=rot_err,
        converged=converged, iterations=it,
    )
