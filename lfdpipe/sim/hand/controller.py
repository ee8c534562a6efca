"""The object-level impedance controller of Li, Yin, Tahara & Billard (ICRA 2014), eq. 1–8.

Pure numpy plus MuJoCo's Jacobians (``mj_jac``) and quaternion helpers (``mju_*``, in the per-step
loop). Everything is in the world (= hand) frame unless said otherwise; metres, radians, newtons,
N·m, seconds.

The virtual object frame (eq. 7–8)
----------------------------------
From the contact points ``p1, p2, p3`` of the thumb, index and middle (in that order)::

    p_o = (p1 + p2 + p3) / 3                                   (7)
    r_x = (p3 - p1) / |p3 - p1|
    r_z = ((p2 - p1) x r_x) / |(p2 - p1) x r_x|                (8)
    r_y = r_z x r_x,            R_o = [r_x r_y r_z]

The paper prints ``r_z = (p3 - p1) x r_x``, which is identically zero (``r_x`` is parallel to
``p3 - p1``); the second point has to enter, and ``(p2 - p1) x r_x`` is the choice that makes
``R_o`` a right-handed frame with ``r_z`` normal to the contact plane. See :func:`virtual_frame`.

Manipulation impedance (eq. 1–4) on that frame
----------------------------------------------
With the apparent inertia left unchanged (``M = M_0``, eq. 4) the object wrench commanded on the
virtual frame is::

    f   = K_t (p_r - p_o) + D_t (v_r - v_o) + f_ff                 (N)
    tau = K_r e_R        + D_r (w_r - w_o)                          (N·m, about p_o)

with ``K_t = R_r diag(k_t) R_r^T``, ``K_r = R_r diag(k_r) R_r^T`` (the diagonal stiffness of the
paper, expressed in the *reference* object frame ``R_r``; the same for the dampings), ``e_R`` the
rotation vector of ``R_r R_o^T`` (world frame, rad), ``v_o`` and ``w_o`` the virtual frame's velocity
and angular velocity, and ``f_ff`` an optional feed-forward force (the held object's weight; the
paper's controller has none: on a real hand the integral action of the arm or a stiff ``k_tz`` takes
it, here it is a documented choice).

The virtual frame's velocity is not differentiated: each contact point's velocity is
``v_i = J_i qdot`` (the finger's translational Jacobian at the contact point) and
``v_o = mean(v_i)``, ``w_o = A^-1 sum_i r_i x (v_i - v_o)`` with ``r_i = p_i - p_o`` and
``A = sum_i (|r_i|^2 I - r_i r_i^T)`` (the least-squares rigid motion of the three points).

The wrench is shared among the three fingertips by the minimum-norm solution of
``sum f_oi = f``, ``sum r_i x f_oi = tau``::

    f_oi = f / 3 + (A^-1 tau) x r_i                                  (N, on the object)

(no internal force: the grasp springs below make it).

Grasp springs (eq. 5) and torques (eq. 6)
-----------------------------------------
::

    f_gi  = K_g,i (|dp_i| - L_i) dp_i / |dp_i|,    dp_i = p_o - p_i         (5)
    tau_i = J_i^T (f_oi + f_gi) + g_i(q)                                    (6)

``L_i = rest_ratio * |dp_i|`` taken when the grasp is set (:meth:`ObjectImpedanceController.set_grasp`,
the paper's ``L_i = 0.5 |dp_i|``); ``g_i(q)`` is the finger's own gravity and Coriolis torque
(``qfrc_bias``; the paper leaves the finger dynamics uncompensated, but a real Allegro hand runs
gravity compensation under any controller). Torques are clipped to ``±TORQUE_LIMIT`` per joint. The
parked ring finger is held by a joint PD at :data:`~lfdpipe.sim.hand.scene.RING_PARK`.

Contact points: a finger in contact uses its sensed contact point (stored in its distal body's frame
and re-expressed with the current finger pose, so that it moves with the finger between contact
readings); a finger without contact uses the point of its pad sphere nearest the last virtual-frame
origin (the pad centre moved ``PAD_RADIUS`` towards it), which is where the contact will be made.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import mujoco
import numpy as np

from lfdpipe.hand.frame import virtual_frame  # eq. 7–8, pure (shared with the learning)
from lfdpipe.sim.hand.scene import (
    FINGERS,
    PAD_RADIUS,
    RING_PARK,
    TORQUE_LIMIT,
    FingertipContacts,
    HandIndex,
)

__all__ = ["GRASP_SQUEEZE", "ObjectImpedance", "ObjectImpedanceController", "distribute_wrench", "grasp_gains",
           "virtual_frame"]

#: Default grasp-spring force per fingertip at the grasp, N (see :func:`grasp_gains`).
GRASP_SQUEEZE: float = 3.0


def distribute_wrench(force: np.ndarray, torque: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """Minimum-norm fingertip forces (n, 3) whose sum is ``force`` and moment about the centroid ``torque``.

    Parameters
    ----------
    force : ndarray, shape (3,)
        N, world.
    torque : ndarray, shape (3,)
        N·m about the centroid of the contact points, world.
    offsets : ndarray, shape (n, 3)
        ``r_i = p_i - p_o``, m (centred: they sum to zero).

    Returns
    -------
    ndarray, shape (n, 3)
        ``f_i = force / n + (A^-1 torque) x r_i``, ``A = sum (|r_i|^2 I - r_i r_i^T)``, N.
    """
    r = np.asarray(offsets, dtype=float)
    a = np.eye(3) * np.einsum("ij,ij->", r, r) - r.T @ r
    mu = np.linalg.solve(a + 1e-12 * np.eye(3), torque)
    return force / len(r) + np.cross(mu, r)


@dataclass(frozen=True)
class ObjectImpedance:
    """Gains of the object-level impedance controller.

    Attributes
    ----------
    k_trans : tuple of 3 float
        Translational stiffness along the reference frame's x, y, z, N/m (diagonal of eq. 4's K).
    k_rot : tuple of 3 float
        Rotational stiffness about the reference frame's x, y, z, N·m/rad.
    d_trans : tuple of 3 float
        Translational damping, N·s/m.
    d_rot : tuple of 3 float
        Rotational damping, N·m·s/rad.
    k_grasp : float
        Grasp spring stiffness ``K_g`` of every fingertip, N/m (eq. 5).
    rest_ratio : float
        ``L_i = rest_ratio · |dp_i|`` at :meth:`ObjectImpedanceController.set_grasp` (the paper: 0.5).
    feedforward_force : tuple of 3 float
        Constant force added to the object wrench, world, N (e.g. the held object's weight ``-m g``).
    park_kp, park_kd : float
        Joint PD of the parked ring finger, N·m/rad and N·m·s/rad.

    The defaults are this world's (docs/hand-world.md): the paper's glass values
    (``K_g`` = 20 N/m, ``k_t`` = 20/240/30 N/m, ``k_r`` = 0.069/0.34/0.069 N·m/rad) scaled up so that
    the simulated hand holds a 0.15 kg glass under gravity with no arm behind it.
    """

    k_trans: tuple[float, float, float] = (300.0, 300.0, 300.0)
    k_rot: tuple[float, float, float] = (0.5, 0.5, 0.5)
    d_trans: tuple[float, float, float] = (3.0, 3.0, 3.0)
    d_rot: tuple[float, float, float] = (0.004, 0.004, 0.004)
    k_grasp: float = 150.0
    rest_ratio: float = 0.5
    feedforward_force: tuple[float, float, float] = (0.0, 0.0, 0.0)
    park_kp: float = 0.5
    park_kd: float = 0.01

    def with_(self, **changes) -> ObjectImpedance:
        """A copy with some fields changed."""
        return replace(self, **changes)


@dataclass
class ControllerState:
    """What one call of the controller computed (for logging and tests), world frame.

    Attributes
    ----------
    points : ndarray, shape (3, 3)
        Contact points used (thumb, index, middle), m.
    origin, rotation : ndarray, shapes (3,), (3, 3)
        The virtual frame (eq. 7–8).
    velocity, omega : ndarray, shape (3,)
        Its velocity (m/s) and angular velocity (rad/s).
    force, torque : ndarray, shape (3,)
        The commanded object wrench (N, N·m about ``origin``).
    finger_forces : ndarray, shape (3, 3)
        ``f_oi + f_gi`` per used finger, N.
    """

    points: np.ndarray = field(default_factory=lambda: np.zeros((3, 3)))
    origin: np.ndarray = field(default_factory=lambda: np.zeros(3))
    rotation: np.ndarray = field(default_factory=lambda: np.eye(3))
    velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))
    omega: np.ndarray = field(default_factory=lambda: np.zeros(3))
    force: np.ndarray = field(default_factory=lambda: np.zeros(3))
    torque: np.ndarray = field(default_factory=lambda: np.zeros(3))
    finger_forces: np.ndarray = field(default_factory=lambda: np.zeros((3, 3)))


def grasp_gains(object_name: str, *, squeeze: float = GRASP_SQUEEZE, weight_feedforward: bool = True,
                **changes) -> ObjectImpedance:
    """This world's default gains for holding ``object_name``.

    ``k_grasp = squeeze / (rest_ratio · d)`` with ``d`` the mean distance of the grasp's contact points
    from their centroid (:data:`~lfdpipe.sim.hand.objects.GRASPS`): every pad is squeezed with about
    ``squeeze`` newtons whatever the object's size (the paper's single ``K_g`` would squeeze a thin
    screwdriver handle 2.6 times less than the glass). Unless given, the rotational stiffness and damping
    are the translational ones (their means) at the grasp's radius, ``k_rot = k_t d²`` and ``d_rot = d_t d²``
    (per axis): the same compliance at the fingertips whatever the size. With the default 300 N/m, the
    glass gets 0.39 N·m/rad and the screwdriver's handle 0.059 N·m/rad (the paper's glass: 0.069 about
    x and z); a thin handle held with the glass's 0.5 N·m/rad tips over within 2 s (the pads roll on it
    and the virtual frame does not see the object turn, the paper's footnote 1). ``feedforward_force``
    carries the object's weight ``m g`` upwards (none for the bulb, which its socket carries). Other
    fields from ``changes``.

    Parameters
    ----------
    object_name : str
    squeeze : float
        Grasp-spring force per fingertip, N.
    weight_feedforward : bool
    **changes
        Any other :class:`ObjectImpedance` field.
    """
    from lfdpipe.sim.hand.objects import GRASPS, MASSES

    base = ObjectImpedance(**changes)
    pts = GRASPS[object_name].points
    d = float(np.linalg.norm(pts - pts.mean(axis=0), axis=1).mean())
    ff = (0.0, 0.0, 9.81 * MASSES[object_name]) if weight_feedforward and object_name != "bulb" else (0.0, 0.0, 0.0)
    fields: dict = {"k_grasp": squeeze / (base.rest_ratio * d)}
    if "k_rot" not in changes:
        fields["k_rot"] = (float(np.mean(base.k_trans)) * d**2,) * 3
    if "d_rot" not in changes:
        fields["d_rot"] = (float(np.mean(base.d_trans)) * d**2,) * 3
    if "feedforward_force" not in changes:
        fields["feedforward_force"] = ff
    return base.with_(**fields)


class ObjectImpedanceController:
    """Joint torques of the object-level impedance controller (module docstring), one call per step.

    Parameters
    ----------
    model : mujoco.MjModel
        A hand-world model (:func:`~lfdpipe.sim.hand.scene.build_hand_model`).
    index : HandIndex
    gains : ObjectImpedance

    Attributes
    ----------
    gains : ObjectImpedance
        May be replaced between steps (e.g. a stiffness schedule).
    ref_pos : ndarray, shape (3,)
        Reference position ``p_r`` of the virtual frame, world, m.
    ref_quat : ndarray, shape (4,)
        Reference orientation ``R_r`` (w, x, y, z).
    ref_vel, ref_omega : ndarray, shape (3,)
        Reference velocity (m/s) and angular velocity (rad/s), world.
    rest_lengths : ndarray, shape (3,)
        ``L_i``, m.
    manipulation : bool
        False: grasp springs only (the object wrench is zero), as while closing a grasp.
    state : ControllerState
        The last call's quantities.
    """

    def __init__(self, model: mujoco.MjModel, index: HandIndex, gains: ObjectImpedance | None = None):
        self.model = model
        self.index = index
        self.gains = ObjectImpedance() if gains is None else gains
        self.ref_pos = np.zeros(3)
        self.ref_quat = np.array([1.0, 0.0, 0.0, 0.0])
        self.ref_vel = np.zeros(3)
        self.ref_omega = np.zeros(3)
        self.rest_lengths = np.zeros(3)
        self.manipulation = False
        self.state = ControllerState()
        self._used = index.dof[:3]          # (3, 4) dofs of thumb, index, middle
        self._ring_q = index.qpos[3]
        self._ring_dof = index.dof[3]
        self._park = np.asarray(RING_PARK, dtype=float)
        self._jacp = np.zeros((3, model.nv))
        self._origin = None

    # ------------------------------------------------------------------ geometry --
    def contact_points(self, data: mujoco.MjData, contacts: FingertipContacts) -> np.ndarray:
        """The three contact points (thumb, index, middle) with the current finger poses, world, m (3, 3)."""
        idx = self.index
        pts = np.empty((3, 3))
        for k in range(3):
            b = idx.dist_body[k]
            if contacts.in_contact[k]:
                pts[k] = data.xpos[b] + data.xmat[b].reshape(3, 3) @ contacts.point_local[k]
            else:
                c = data.site_xpos[idx.tip_site[k]]
                toward = (self._origin if self._origin is not None else
                          data.site_xpos[idx.tip_site[:3]].mean(axis=0)) - c
                n = np.linalg.norm(toward)
                pts[k] = c + (PAD_RADIUS * toward / n if n > 1e-9 else 0.0)
        return pts

    def frame(self, data: mujoco.MjData, contacts: FingertipContacts) -> tuple[np.ndarray, np.ndarray]:
        """The current virtual frame: origin (3,) and rotation (3, 3), world."""
        return virtual_frame(self.contact_points(data, contacts))

    def set_grasp(self, data: mujoco.MjData, contacts: FingertipContacts) -> None:
        """SetGrasp(): the reference becomes the current virtual frame (at rest), ``L_i = rest_ratio |dp_i|``.

        Switches the manipulation impedance on.
        """
        pts = self.contact_points(data, contacts)
        origin, rot = virtual_frame(pts)
        self.ref_pos = origin.copy()
        q = np.empty(4)
        mujoco.mju_mat2Quat(q, rot.ravel())
        self.ref_quat = q
        self.ref_vel = np.zeros(3)
        self.ref_omega = np.zeros(3)
        self.rest_lengths = self.gains.rest_ratio * np.linalg.norm(origin - pts, axis=1)
        self._origin = origin
        self.manipulation = True

    def start_closing(self, data: mujoco.MjData, rest_lengths: np.ndarray | float) -> None:
        """Grasp springs only, with rest lengths ``L_i`` (m, scalar or (3,)): the fingers close on the object."""
        self.rest_lengths = np.broadcast_to(np.asarray(rest_lengths, dtype=float), (3,)).copy()
        self.manipulation = False
        self._origin = None

    # ------------------------------------------------------------------- control --
    def torques(self, data: mujoco.MjData, contacts: FingertipContacts) -> np.ndarray:
        """Joint torques (16,) for the current state (kinematics fresh: call between mj_step1 and mj_step2), N·m."""
        m, g, idx = self.model, self.gains, self.index
        pts = self.contact_points(data, contacts)
        origin, rot = virtual_frame(pts)
        self._origin = origin
        r = pts - origin
        jacs = []
        vel = np.empty((3, 3))
        qvel = data.qvel
        for k in range(3):
            mujoco.mj_jac(m, data, self._jacp, None, pts[k], int(idx.dist_body[k]))
            jk = self._jacp[:, self._used[k]].copy()
            jacs.append(jk)
            vel[k] = jk @ qvel[self._used[k]]
        v_o = vel.mean(axis=0)
        a = np.eye(3) * np.einsum("ij,ij->", r, r) - r.T @ r
        a_inv = np.linalg.inv(a + 1e-12 * np.eye(3))
        omega = a_inv @ np.cross(r, vel - v_o).sum(axis=0)

        force = np.asarray(g.feedforward_force, dtype=float).copy()
        torque = np.zeros(3)
        if self.manipulation:
            rr = np.empty(9)
            mujoco.mju_quat2Mat(rr, self.ref_quat)
            rr = rr.reshape(3, 3)
            q_o = np.empty(4)
            mujoco.mju_mat2Quat(q_o, rot.ravel())
            e_local = np.empty(3)
            mujoco.mju_subQuat(e_local, self.ref_quat, q_o)  # q_o * exp(e_local) = q_r
            e_rot = rot @ e_local
            kt = rr @ (np.asarray(g.k_trans)[:, None] * rr.T)
            kr = rr @ (np.asarray(g.k_rot)[:, None] * rr.T)
            dt = rr @ (np.asarray(g.d_trans)[:, None] * rr.T)
            dr = rr @ (np.asarray(g.d_rot)[:, None] * rr.T)
            force += kt @ (self.ref_pos - origin) + dt @ (self.ref_vel - v_o)
            torque += kr @ e_rot + dr @ (self.ref_omega - omega)
        f_o = force / 3.0 + np.cross(a_inv @ torque, r)
        dp = origin - pts
        dist = np.linalg.norm(dp, axis=1)
        f_g = (g.k_grasp * (dist - self.rest_lengths) / np.maximum(dist, 1e-9))[:, None] * dp
        f_fingers = f_o + f_g

        tau = np.zeros(len(FINGERS) * 4)
        bias = data.qfrc_bias
        for k in range(3):
            tau[4 * k:4 * k + 4] = jacs[k].T @ f_fingers[k] + bias[self._used[k]]
        tau[12:16] = (g.park_kp * (self._park - data.qpos[self._ring_q]) - g.park_kd * qvel[self._ring_dof]
                      + bias[self._ring_dof])
        st = self.state
        st.points, st.origin, st.rotation, st.velocity, st.omega = pts, origin, rot, v_o, omega
        st.force, st.torque, st.finger_forces = force, torque, f_fingers
        return np.clip(tau, -TORQUE_LIMIT, TORQUE_LIMIT)

    def __call__(self, world) -> np.ndarray:
        """The world's controller callback: ``torques(world.data, world.contacts)``."""
        return self.torques(world.data, world.contacts)
