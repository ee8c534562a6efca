"""What the bulb learning reads of a hand demonstration: progress, the virtual frame's turn, the torque.

:func:`bulb_series` turns one demonstration's sensor streams (a :class:`~lfdpipe.hand.records.HandDemo`, or
any object with the same fields) into a :class:`~lfdpipe.hand.bulb.BulbSeries`:

- **progress** φ from the tracked bulb (object frame): its heading about the socket axis (world z) is the
  twist angle ``2 atan2(q_z, q_w)``, unwrapped; ``φ = 1 − (ψ_end − ψ) / turn`` (the paper's distance to
  the goal; the demonstration ends seated);
- **the virtual frame's heading** about the axis: the heading of eq. 8's ``r_x = p3 − p1`` (middle minus
  thumb contact point), unwrapped inside each grasp (a grasp: a run of samples with all three pads in
  contact, at least ``min_grasp_s`` long);
- the contact points inside a grasp are smoothed first (Savitzky–Golay, 2nd order over 60 ms,
  :func:`smooth_points`): the recorder's contact-point noise (0.2 mm per axis) made the heading jitter
  0.5° from sample to sample and the torque estimate 2 % off (0.8 % smoothed);
- **the manipulating torque** about the axis, from the commanded joint torques: per finger
  ``f_i = (J_iᵀ)⁺ (τ_i − b_i)`` (``J_i`` the 3×4 Jacobian of the contact point, ``b_i`` the finger's bias
  torque, gravity and Coriolis, MuJoCo's ``mj_rne`` at the recorded joint positions and velocities), then
  ``Σ ((p_i − p_o) × f_i)_z`` about the contact points' centroid. This is what the hand's joint-torque
  force estimation gives (the Allegro's own); the pads' force sensors are not used for it because they
  report forces only, while the pads also carry torsional moments (torsional friction 0.002 m), which
  made the sum of their force moments 30 % short of the torque while the bulb was held still, and
  because while the bulb slides it reads the thread's friction, not the hand's impedance. The grasp
  springs (eq. 5) point at the centroid and add no torque about it; measured against the controller's
  commanded torque on a simulated demonstration, the estimate's RMS error was 0.3 % of the torque's RMS.

Units: s, rad, N·m; the palm (= world) frame.
"""

from __future__ import annotations

import numpy as np

from lfdpipe.hand.bulb import BulbSeries

__all__ = ["bulb_series", "grasp_segments", "manipulating_torque", "smooth_points", "twist_angle"]

#: The socket's full turn from engaged to seated, rad (lfdpipe.sim.hand.objects.BULB_TURN).
SOCKET_TURN: float = 2.0 * np.pi


def twist_angle(quat: np.ndarray) -> np.ndarray:
    """Rotation about world z of each orientation (its twist, :func:`lfdpipe.rotations.twist_about_z`), unwrapped,
    rad.

    Parameters
    ----------
    quat : ndarray, shape (n, 4)
        (w, x, y, z).
    """
    from lfdpipe.rotations import rotation_from_wxyz, twist_about_z

    return np.unwrap(twist_about_z(rotation_from_wxyz(quat)))


def grasp_segments(contact: np.ndarray, min_len: int) -> tuple[tuple[int, int], ...]:
    """Runs of samples with every listed pad in contact, ``(start, stop)`` with ``stop − start >= min_len``.

    Parameters
    ----------
    contact : ndarray of bool, shape (n, F)
    """
    on = np.asarray(contact, dtype=bool).all(axis=1).astype(int)
    edges = np.flatnonzero(np.diff(np.r_[0, on, 0]))
    return tuple((int(a), int(b)) for a, b in zip(edges[::2], edges[1::2]) if b - a >= min_len)


def manipulating_torque(joint_pos: np.ndarray, joint_vel: np.ndarray, joint_effort: np.ndarray,
                        tip_point: np.ndarray, in_grasp: np.ndarray) -> np.ndarray:
    """Torque about world z through the contact points' centroid of the thumb, index and middle, N·m.

    Parameters
    ----------
    joint_pos, joint_vel, joint_effort : ndarray, shape (n, 16)
        The hand's joints in :data:`lfdpipe.sim.hand.scene.FINGERS` order (rad, rad/s, N·m commanded).
    tip_point : ndarray, shape (n, 3, 3)
        Contact points of thumb, index, middle, world, m.
    in_grasp : ndarray of bool, shape (n,)
        Samples to compute (NaN elsewhere).
    """
    import mujoco

    from lfdpipe.sim.hand.scene import build_hand_model, hand_index

    m = build_hand_model("bulb", (0.0, 0.0, 0.0), 0.0)  # the fingers' dynamics do not depend on the object
    d = mujoco.MjData(m)
    idx = hand_index(m)
    q_adr, v_adr = idx.qpos.ravel(), idx.dof.ravel()
    jac = np.zeros((3, m.nv))
    out = np.full(len(joint_pos), np.nan)
    for k in np.flatnonzero(in_grasp):
        d.qpos[q_adr] = joint_pos[k]
        d.qvel[:] = 0.0
        d.qvel[v_adr] = joint_vel[k]
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_rne(m, d, 0, d.qfrc_bias)
        pts = tip_point[k]
        o = pts.mean(axis=0)
        tz = 0.0
        for i in range(3):
            mujoco.mj_jac(m, d, jac, None, pts[i], int(idx.dist_body[i]))
            j = jac[:, idx.dof[i]]
            f, *_ = np.linalg.lstsq(j.T, joint_effort[k, 4 * i:4 * i + 4] - d.qfrc_bias[idx.dof[i]], rcond=None)
            r = pts[i] - o
            tz += r[0] * f[1] - r[1] * f[0]
        out[k] = tz
    return out


def smooth_points(points: np.ndarray, segments, window: int, order: int = 2) -> np.ndarray:
    """Savitzky–Golay smoothing (``scipy.signal.savgol_filter``) of contact points inside each segment.

    Parameters
    ----------
    points : ndarray, shape (n, F, 3)
        m.
    segments : iterable of (start, stop)
    window : int
        Odd number of samples; a segment shorter than it is left as it is.
    """
    from scipy.signal import savgol_filter

    out = np.array(points, dtype=float, copy=True)
    for a, b in segments:
        if b - a > window:
            out[a:b] = savgol_filter(out[a:b], window, order, axis=0)
    return out


def bulb_series(demo, *, min_grasp_s: float = 0.1, smooth_s: float = 0.06, trim: int = 2) -> BulbSeries:
    """A demonstration's :class:`~lfdpipe.hand.bulb.BulbSeries` (module docstring).

    ``demo`` has ``demo_id``, ``t``, ``object_quat`` (n, 4), ``tip_point`` (n, F, 3), ``tip_contact`` (n, F),
    ``joint_pos``, ``joint_vel``, ``joint_effort`` (n, 16), ``finger_names`` (thumb, index, middle first)
    and ``rate_hz``. A grasp loses ``trim`` samples at either end (contact being made or broken); its contact
    points are smoothed over ``smooth_s`` (:func:`smooth_points`, odd samples) before the heading and the
    torque are computed from them.
    """
    names = list(demo.finger_names)
    used = [names.index(f) for f in ("thumb", "index", "middle")]
    pts = np.asarray(demo.tip_point, dtype=float)[:, used]
    contact = np.asarray(demo.tip_contact, dtype=bool)[:, used] & np.isfinite(pts).all(axis=2)
    segs = tuple((a + trim, b - trim) for a, b in grasp_segments(contact, max(3, round(min_grasp_s * demo.rate_hz))
                                                                     + 2 * trim))
    win = max(3, 2 * round(smooth_s * demo.rate_hz / 2) + 1)
    pts = smooth_points(pts, segs, win)
    psi = twist_angle(demo.object_quat)
    phi = 1.0 - (psi[-1] - psi) / SOCKET_TURN
    n = len(psi)
    x = np.full(n, np.nan)
    rx = pts[:, 2] - pts[:, 0]
    heading = np.arctan2(rx[:, 1], rx[:, 0])
    in_grasp = np.zeros(n, dtype=bool)
    for a, b in segs:
        x[a:b] = np.unwrap(heading[a:b])
        in_grasp[a:b] = True
    f = manipulating_torque(np.asarray(demo.joint_pos, dtype=float), np.asarray(demo.joint_vel, dtype=float),
                            np.asarray(demo.joint_effort, dtype=float), pts, in_grasp)
    return BulbSeries(demo_id=str(demo.demo_id), t=np.asarray(demo.t, dtype=float), phi=phi, x=x, f=f, bulb=psi,
                      segments=segs, rate_hz=float(demo.rate_hz))
