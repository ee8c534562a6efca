"""One simulated run of the hand world: stepping, the grasp, the 240 Hz trace.

:class:`HandWorld` owns a private ``MjModel`` / ``MjData`` of the hand and one object
(:func:`~lfdpipe.sim.hand.scene.build_hand_model`). It starts with the thumb, index and middle pads
``PREGRASP_GAP`` outside the object's grasp points (:func:`~lfdpipe.sim.hand.scene.solve_finger_ik`)
and the ring finger parked. Each :meth:`HandWorld.step`:

1. for the bulb: the hinge's dry friction is set to the thread's resisting torque at the current
   angle (:func:`~lfdpipe.sim.hand.objects.bulb_resisting_torque`, ``dof_frictionloss``);
2. ``mj_step1`` (kinematics, collisions of the current state);
3. ``tau = controller(world)``: joint torques (16,), N·m, finger-major in ``FINGERS`` order, clipped to
   ``±TORQUE_LIMIT``; the controller reads fresh kinematics (``world.data``) and the fingertip contacts
   of the previous step (``world.contacts``);
4. the sample of this state is taken if due (every ``1 / (trace_hz · timestep)`` steps);
5. ``mj_step2``; any MuJoCo warning raises :class:`~lfdpipe.sim.world.SimulationError`;
6. the fingertip contacts of the state are read (:func:`~lfdpipe.sim.hand.scene.read_fingertips`: the
   contacts ``mj_step1`` found, with the forces ``mj_step2`` solved); the sample gets them. (Contact
   points in the world are those of the state before the integration, like the sampled pose.)

:meth:`HandWorld.close_grasp` closes the three fingers on the object by the grasp springs alone with
gravity switched off (the object is being handed over), then calls the controller's ``set_grasp``
(SetGrasp() of the paper's Algorithm 1: the reference is the virtual frame there) and switches gravity
on.

Frames and units: world (= hand) frame, m, rad, N, N·m, s; quaternions ``(w, x, y, z)``, sign-continuous
along the trace.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Protocol

import mujoco
import numpy as np

from lfdpipe.rotations import sign_continuous
from lfdpipe.sim.hand.controller import ObjectImpedanceController, grasp_gains
from lfdpipe.sim.hand.objects import bulb_resisting_torque
from lfdpipe.sim.hand.scene import (
    FINGERS,
    RING_PARK,
    TORQUE_LIMIT,
    FingertipContacts,
    build_hand_model,
    grasp_pad_targets,
    hand_index,
    read_fingertips,
    solve_finger_ik,
    warning_counts,
)
from lfdpipe.sim.world import SimulationError, trace_decimation

__all__ = ["MOCAP_HZ", "PREGRASP_GAP", "HandController", "HandTrace", "HandWorld"]

#: The paper's OptiTrack rate, Hz: the trace's default.
MOCAP_HZ: float = 240.0
#: Distance of each pad from the object's surface before the grasp closes, m.
PREGRASP_GAP: float = 0.002
#: Initial guess of the finger joints for the grasp IK (j0 .. j3), rad.
_IK_GUESS = (0.0, 0.15, 0.2, 0.2)
_GRAVITY = (0.0, 0.0, -9.81)


class HandController(Protocol):
    """``controller(world) -> tau`` (16,), N·m, called between ``mj_step1`` and ``mj_step2``."""

    def __call__(self, world: HandWorld) -> np.ndarray: ...


@dataclass
class HandTrace:
    """The sampled ground truth of a hand-world run (the streams a recording is made of).

    Attributes
    ----------
    t : ndarray, shape (n,)
        Simulation time, s.
    object_pos : ndarray, shape (n, 3)
        Object frame origin (site ``object_frame``), world, m: what motion capture tracks.
    object_quat : ndarray, shape (n, 4)
        Object frame orientation (w, x, y, z), sign-continuous.
    joint_pos, joint_vel, joint_torque : ndarray, shape (n, 16)
        Hand joints (``joint_names`` order), rad, rad/s, commanded N·m (after clipping).
    tip_contact : ndarray of bool, shape (n, 4)
    tip_point : ndarray, shape (n, 4, 3)
        Contact point per fingertip, world, m (NaN without contact).
    tip_normal : ndarray, shape (n, 4, 3)
        Unit normal from the object into the pad (NaN without contact).
    tip_normal_force : ndarray, shape (n, 4)
        N, >= 0.
    tip_tangential_force : ndarray, shape (n, 4, 3)
        World, N.
    bulb_angle : ndarray, shape (n,)
        ``bulb_turn``, rad (NaN without a bulb).
    object_name : str
    finger_names, joint_names : tuple of str
    rate_hz : float
    """

    t: np.ndarray
    object_pos: np.ndarray
    object_quat: np.ndarray
    joint_pos: np.ndarray
    joint_vel: np.ndarray
    joint_torque: np.ndarray
    tip_contact: np.ndarray
    tip_point: np.ndarray
    tip_normal: np.ndarray
    tip_normal_force: np.ndarray
    tip_tangential_force: np.ndarray
    bulb_angle: np.ndarray
    object_name: str
    finger_names: tuple[str, ...] = FINGERS
    joint_names: tuple[str, ...] = tuple(f"{f}_j{j}" for f in FINGERS for j in range(4))
    rate_hz: float = MOCAP_HZ
    info: dict[str, Any] = field(default_factory=dict)


class _JointLine:
    """Joint PD along a straight line from ``start`` to ``goal`` (4, 4) in ``n`` steps, then holding ``goal``."""

    def __init__(self, index, start: np.ndarray, goal: np.ndarray, n: int, kp: float, kd: float):
        self.index, self.start, self.goal, self.n, self.kp, self.kd = index, start, goal, n, kp, kd
        self.k = 0

    def __call__(self, world: HandWorld) -> np.ndarray:
        s = min(1.0, (self.k + 1) / self.n)
        self.k += 1
        idx, d = self.index, world.data
        target = self.start + s * (self.goal - self.start)
        tau = self.kp * (target - d.qpos[idx.qpos]) - self.kd * d.qvel[idx.dof] + d.qfrc_bias[idx.dof]
        return tau.ravel()


class HandWorld:
    """The hand and one object being simulated, with the fingertip contacts and a trace.

    Parameters
    ----------
    object_name : str
        One of :data:`~lfdpipe.sim.hand.objects.OBJECTS`.
    offset : array_like, shape (3,)
        Shift of the object from its nominal place, world, m.
    yaw : float
        Rotation of the object about the world z axis through its grasp centre, rad.
    trace_hz : float
        Trace rate, Hz; ``1 / (trace_hz · timestep)`` must be an integer (240 Hz: every 4th step).

    Attributes
    ----------
    model, data : mujoco.MjModel, mujoco.MjData
    index : HandIndex
    contacts : FingertipContacts
        Of the last completed step.
    step_count : int
    """

    def __init__(self, object_name: str, *, offset=(0.0, 0.0, 0.0), yaw: float = 0.0,
                 trace_hz: float = MOCAP_HZ):
        self.object_name = object_name
        self.model = build_hand_model(object_name, offset, yaw)
        m = self.model
        self.data = mujoco.MjData(m)
        self.index = hand_index(m)
        self.dt = float(m.opt.timestep)
        self._every = trace_decimation(trace_hz, self.dt)
        self.trace_hz = float(trace_hz)
        d, idx = self.data, self.index
        for k in range(3):
            d.qpos[idx.qpos[k]] = _IK_GUESS
        d.qpos[idx.qpos[3]] = RING_PARK
        mujoco.mj_forward(m, d)
        targets = grasp_pad_targets(m, d, object_name, gap=PREGRASP_GAP)
        self.ik_error = max(solve_finger_ik(m, d, idx, k, targets[k]) for k in range(3))
        if self.ik_error > 1e-4:
            raise SimulationError(f"the {object_name} at offset {tuple(offset)}, yaw {yaw} rad is out of the "
                                  f"fingers' reach (IK error {self.ik_error * 1e3:.1f} mm)")
        #: The initial-grasp posture (InitialGrasp() of Algorithm 1): joints (4, 4), rad, FINGERS order.
        self.pregrasp_qpos = d.qpos[idx.qpos].copy()
        self._ctrl = idx.ctrl.ravel()
        self._turn_dof = idx.bulb_turn_dof
        self._turn_qpos = idx.bulb_turn_qpos
        self.contacts = FingertipContacts.empty()
        self.step_count = 0
        self._rows: dict[str, list] = {k: [] for k in (
            "pos", "mat", "qpos", "qvel", "tau", "contact", "point", "normal", "fn", "ft", "bulb")}
        self._warnings = d.warning.number
        self._hand_q = idx.qpos.ravel()
        self._hand_v = idx.dof.ravel()

    # ----------------------------------------------------------------- state --
    @property
    def samples(self) -> int:
        """Trace samples taken so far (rows of :meth:`trace`)."""
        return len(self._rows["pos"])

    @property
    def trace_every(self) -> int:
        """Steps per trace sample: a step is sampled when ``step_count % trace_every == 0``."""
        return self._every

    @property
    def time(self) -> float:
        """Time of the current state, s."""
        return self.step_count * self.dt

    def object_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Object frame origin (3,) and rotation matrix (3, 3), world (copies)."""
        s = self.index.object_site
        return self.data.site_xpos[s].copy(), self.data.site_xmat[s].reshape(3, 3).copy()

    @property
    def bulb_angle(self) -> float:
        """``bulb_turn`` angle, rad (NaN without a bulb)."""
        return float(self.data.qpos[self._turn_qpos]) if self._turn_qpos >= 0 else math.nan

    def set_gravity(self, on: bool) -> None:
        """Gravity on (-9.81 m/s² along world z) or off."""
        self.model.opt.gravity[:] = _GRAVITY if on else (0.0, 0.0, 0.0)

    def apply_object_wrench(self, force=(0.0, 0.0, 0.0), torque=(0.0, 0.0, 0.0), point=None) -> None:
        """A constant external wrench on the object until changed (``xfrc_applied``), world.

        Parameters
        ----------
        force : array_like, shape (3,)
            N, applied at ``point`` (default: the object's centre of mass).
        torque : array_like, shape (3,)
            N·m, added.
        point : array_like, shape (3,), optional
            World point the force acts at, m (its moment about the centre of mass is added to ``torque``
            with the current pose).
        """
        b = self.index.object_body
        f = np.asarray(force, dtype=float)
        t = np.asarray(torque, dtype=float).copy()
        if point is not None:
            t += np.cross(np.asarray(point, dtype=float) - self.data.xipos[b], f)
        self.data.xfrc_applied[b] = np.concatenate([f, t])

    # ------------------------------------------------------------------ step --
    def step(self, controller: HandController) -> None:
        """Advance one timestep under ``controller`` (see the module docstring)."""
        m, d = self.model, self.data
        if self._turn_dof >= 0:
            m.dof_frictionloss[self._turn_dof] = bulb_resisting_torque(d.qpos[self._turn_qpos])
        mujoco.mj_step1(m, d)
        tau = np.clip(np.asarray(controller(self), dtype=float), -TORQUE_LIMIT, TORQUE_LIMIT)
        d.ctrl[self._ctrl] = tau
        sample = self.step_count % self._every == 0
        if sample:
            r = self._rows
            s = self.index.object_site
            r["pos"].append(d.site_xpos[s].copy())
            r["mat"].append(d.site_xmat[s].copy())
            r["qpos"].append(d.qpos[self._hand_q].copy())
            r["qvel"].append(d.qvel[self._hand_v].copy())
            r["tau"].append(tau)
            r["bulb"].append(self.bulb_angle)
        mujoco.mj_step2(m, d)
        if np.count_nonzero(self._warnings):
            raise SimulationError(f"MuJoCo warning at t={self.time:.3f} s (step {self.step_count}): "
                                  f"{warning_counts(d)}; object {self.object_name}")
        # the contacts of the state sampled above: found by mj_step1's collision, forces from mj_step2
        self.contacts = c = read_fingertips(m, d, self.index)
        if sample:
            r["contact"].append(c.in_contact.copy())
            r["point"].append(c.point.copy())
            r["normal"].append(c.normal.copy())
            r["fn"].append(c.normal_force.copy())
            r["ft"].append(c.tangential_force.copy())
        self.step_count += 1

    def run(self, controller: HandController, duration: float) -> None:
        """Step for ``duration`` seconds of simulated time."""
        for _ in range(round(duration / self.dt)):
            self.step(controller)

    def open_to_pregrasp(self, duration: float = 0.3, *, opening: float = 0.3, kp: float = 1.0,
                         kd: float = 0.02) -> None:
        """Open the fingers and move them back to the initial-grasp posture (Algorithm 1's InitialGrasp()).

        Two straight joint-space moves tracked by a joint PD (``kp`` N·m/rad, ``kd`` N·m·s/rad, plus the
        fingers' gravity and Coriolis torque): first the thumb, index and middle uncurl their j2 and j3 by
        ``opening`` rad (clipped to the ranges) in 0.1 s, lifting the pads off the object; then the
        fingers go to :attr:`pregrasp_qpos` over ``duration`` seconds and hold it for 0.1 s. (Going back
        directly drags the object with the pads: the bulb turned back 20 deg of a 58 deg turn.) The bulb
        stays where its thread's friction holds it; a free object would fall (hold it first, e.g.
        ``set_gravity(False)``).
        """
        from lfdpipe.sim.hand.scene import JOINT_LIMITS

        idx = self.index
        lo = np.array([lim[0] for lim in JOINT_LIMITS])
        hi = np.array([lim[1] for lim in JOINT_LIMITS])
        q_now = self.data.qpos[idx.qpos].copy()
        q_open = q_now.copy()
        q_open[:3, 2:] -= opening
        q_open = np.clip(q_open, lo, hi)
        for start, goal, seconds in ((q_now, q_open, 0.1), (q_open, self.pregrasp_qpos, duration)):
            self.run(_JointLine(idx, start, goal, max(1, round(seconds / self.dt)), kp, kd), seconds)
        self.run(_JointLine(idx, self.pregrasp_qpos, self.pregrasp_qpos, 1, kp, kd), 0.1)

    def close_grasp(self, controller, *, squeeze: float = 0.5, timeout: float = 0.5, settle: float = 0.15) -> None:
        """Close the thumb, index and middle on the object, then SetGrasp() and gravity on.

        Parameters
        ----------
        controller : ObjectImpedanceController
        squeeze : float
            Rest length of the closing springs as a fraction of each pad's initial distance to the virtual
            frame's origin.
        timeout : float
            The three pads must touch within this time, s (:class:`SimulationError` otherwise).
        settle : float
            Time to settle after the last pad touched, s.
        """
        gravity = self.object_name == "bulb"  # the socket carries the bulb
        self.set_gravity(gravity)
        pts = controller.contact_points(self.data, self.contacts)
        dist = np.linalg.norm(pts - pts.mean(axis=0), axis=1)
        controller.start_closing(self.data, squeeze * dist)
        n_max = self.step_count + round(timeout / self.dt)
        while not self.contacts.in_contact[:3].all():
            if self.step_count >= n_max:
                raise SimulationError(f"the grasp on the {self.object_name} did not close within {timeout} s "
                                      f"(contacts {self.contacts.in_contact.tolist()})")
            self.step(controller)
        self.run(controller, settle)
        controller.set_grasp(self.data, self.contacts)
        self.set_gravity(True)

    # ----------------------------------------------------------------- trace --
    def trace(self, info: dict[str, Any] | None = None) -> HandTrace:
        """The run so far as a :class:`HandTrace`."""
        r = self._rows
        n = len(r["pos"])
        quat = np.empty((n, 4))
        for k, mat in enumerate(r["mat"]):
            mujoco.mju_mat2Quat(quat[k], mat)
        nf = len(FINGERS)
        return HandTrace(
            t=np.arange(n) / self.trace_hz,
            object_pos=np.array(r["pos"], dtype=float).reshape(n, 3),
            object_quat=sign_continuous(quat),
            joint_pos=np.array(r["qpos"], dtype=float).reshape(n, 16),
            joint_vel=np.array(r["qvel"], dtype=float).reshape(n, 16),
            joint_torque=np.array(r["tau"], dtype=float).reshape(n, 16),
            tip_contact=np.array(r["contact"], dtype=bool).reshape(n, nf),
            tip_point=np.array(r["point"], dtype=float).reshape(n, nf, 3),
            tip_normal=np.array(r["normal"], dtype=float).reshape(n, nf, 3),
            tip_normal_force=np.array(r["fn"], dtype=float).reshape(n, nf),
            tip_tangential_force=np.array(r["ft"], dtype=float).reshape(n, nf, 3),
            bulb_angle=np.array(r["bulb"], dtype=float).reshape(n),
            object_name=self.object_name,
            rate_hz=self.trace_hz,
            info=dict(info or {}),
        )


def push_displacements(object_name: str, k_trans, push_n: float = 0.3, settle_s: float = 0.2,
                       hold_s: float = 0.4) -> np.ndarray:
    """Static displacement of the virtual object frame under a push along each axis of the reference frame.

    The hand grasps ``object_name`` with the object-level controller at translational stiffness ``k_trans``
    (N/m per reference axis, :func:`~lfdpipe.sim.hand.controller.grasp_gains`), settles for ``settle_s``;
    then per axis x, y, z a force of ``push_n`` N along it at the reference point for ``hold_s``, and as
    long again released. Returns shape (3,), m, along each axis; ``push_n`` divided by it is the realised
    stiffness.
    """
    w = HandWorld(object_name)
    c = ObjectImpedanceController(w.model, w.index, grasp_gains(object_name, k_trans=k_trans))
    w.close_grasp(c)
    w.run(c, settle_s)
    rr = np.empty(9)
    mujoco.mju_quat2Mat(rr, c.ref_quat)
    rr = rr.reshape(3, 3)
    out = []
    for ax in range(3):
        v0 = c.state.origin.copy()
        w.apply_object_wrench(force=push_n * rr[:, ax], point=c.ref_pos)
        w.run(c, hold_s)
        out.append(float((c.state.origin - v0) @ rr[:, ax]))
        w.apply_object_wrench()
        w.run(c, hold_s)
    return np.array(out)

