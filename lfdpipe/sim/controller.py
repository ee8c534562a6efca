"""Torque controllers for the grating world.

Every controller follows the :class:`lfdpipe.sim.world.Controller` protocol:
``controller(world) -> (tau, phase)`` is called between ``mj_step1`` and
``mj_step2`` (kinematics of the current state are fresh, contact forces are
those of the previous step), returns the 7 joint torques (N m, before the
actuator limits are applied) and an index into ``PHASE_LABELS``.

:class:`HybridImpedanceController`
    Gravity-compensated Cartesian impedance at a control site from one 6x7
    Jacobian (``mj_jacSite``), in a task frame whose axes are selected one by
    one between position (impedance with a stiffness factor) and force
    (feed-forward + PI on the measured contact force), i.e. the paper's
    eq. (7) ``tau = J^T RF (lambda K (x* - x) + F)`` plus damping, an
    orientation impedance and an optional null-space posture term.  It is a
    *law*, not a controller: a teacher or a learned skill gives it a
    :class:`CartesianCommand` every step.
:class:`JointTrajectoryController`
    Stiff joint-space PD with gravity compensation replaying a recorded joint
    trajectory (the "position replay" of the paper's Table II).

Frames and units: world = base frame, m, rad, N, N m, s; quaternions
``(w, x, y, z)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import mujoco
import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    from lfdpipe.sim.world import GratingWorld

__all__ = [
    "CartesianCommand",
    "HybridImpedanceController",
    "ImpedanceGains",
    "JointTrajectoryController",
    "quat_error",
]


def quat_error(target: np.ndarray, current: np.ndarray) -> np.ndarray:
    """Rotation vector taking ``current`` to ``target``, world frame, rad.

    Parameters
    ----------
    target, current : ndarray, shape (4,)
        Unit quaternions ``(w, x, y, z)``, frame to world.

    Returns
    -------
    ndarray, shape (3,)
        ``axis * angle`` with ``R(target) = Rot(axis, angle) @ R(current)``,
        angle in [0, pi].
    """
    # q_err = target * conj(current), world frame
    w1, x1, y1, z1 = target
    w2, x2, y2, z2 = current
    w = w1 * w2 + x1 * x2 + y1 * y2 + z1 * z2
    x = -w1 * x2 + x1 * w2 - y1 * z2 + z1 * y2
    y = -w1 * y2 + x1 * z2 + y1 * w2 - z1 * x2
    z = -w1 * z2 - x1 * y2 + y1 * x2 + z1 * w2
    if w < 0.0:
        w, x, y, z = -w, -x, -y, -z
    s = math.sqrt(x * x + y * y + z * z)
    if s < 1e-12:
        return np.array([2.0 * x, 2.0 * y, 2.0 * z])
    angle = 2.0 * math.atan2(s, w)
    k = angle / s
    return np.array([k * x, k * y, k * z])


@dataclass(frozen=True)
class ImpedanceGains:
    """Gains of :class:`HybridImpedanceController` (defaults: the dependency notes' recipe).

    Parameters
    ----------
    stiffness : tuple of 3 float
        Translational stiffness per task axis at stiffness factor 1, N/m.
    damping : tuple of 3 float
        Translational damping per task axis (also on force axes: the normal
        damping that cuts the touchdown spike), N s/m.
    rot_stiffness, rot_damping : float
        Orientation impedance, N m/rad and N m s/rad.
    force_kp : float
        Proportional gain on the force error, N/N.
    force_ki : float
        Integral gain on the force error, 1/s.
    force_integral_limit : float
        Clamp of the integral term, N.
    posture_stiffness, posture_damping : float
        Null-space joint posture term towards ``posture``, N m/rad and
        N m s/rad; 0 disables it.
    posture_every : int
        Steps between recomputations of the null-space projector (it costs a
        6x6 solve).
    """

    stiffness: tuple[float, float, float] = (1500.0, 1500.0, 1500.0)
    damping: tuple[float, float, float] = (60.0, 60.0, 60.0)
    rot_stiffness: float = 60.0
    rot_damping: float = 3.0
    force_kp: float = 0.5
    force_ki: float = 20.0
    force_integral_limit: float = 5.0
    posture_stiffness: float = 5.0
    posture_damping: float = 1.0
    posture_every: int = 10

    def __post_init__(self) -> None:
        for name in ("stiffness", "damping"):
            v = np.asarray(getattr(self, name), dtype=float)
            if v.shape != (3,) or not np.all(np.isfinite(v)) or np.any(v < 0):
                raise ValueError(f"ImpedanceGains.{name} must be 3 non-negative numbers, "
                                 f"got {getattr(self, name)!r}")
            object.__setattr__(self, name, tuple(float(x) for x in v))
        for name in ("rot_stiffness", "rot_damping", "force_kp", "force_ki",
                     "force_integral_limit", "posture_stiffness", "posture_damping"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"ImpedanceGains.{name} must be >= 0, got {v!r}")
        if self.posture_every < 1:
            raise ValueError(f"ImpedanceGains.posture_every must be >= 1, got {self.posture_every}")


@dataclass
class CartesianCommand:
    """Set-point of :class:`HybridImpedanceController` for one step.

    Mutable and unvalidated (built every millisecond); :meth:`validate`
    checks it once.

    Attributes
    ----------
    frame : ndarray, shape (3, 3)
        Task frame: columns are the task axes in the world frame
        (orthonormal); e.g. ``grater_frame``'s rotation matrix.
    pos : ndarray, shape (3,)
        Target position of the control site, m, world.
    vel : ndarray, shape (3,)
        Target velocity of the control site, m/s, world (damping reference).
    quat : ndarray, shape (4,)
        Target orientation of the control site ``(w, x, y, z)``.
    stiffness_factor : ndarray, shape (3,)
        Paper's lambda per task axis, multiplies ``ImpedanceGains.stiffness``
        (0 = no position stiffness on that axis).
    force : ndarray, shape (3,)
        Feed-forward force the tool applies on the environment, task-frame
        components, N (pressing into the grater along -normal = negative z).
    force_axes : ndarray of bool, shape (3,)
        Task axes whose force is closed-loop (PI on the contact force error,
        integral active only in contact).
    """

    frame: np.ndarray = field(default_factory=lambda: np.eye(3))
    pos: np.ndarray = field(default_factory=lambda: np.zeros(3))
    vel: np.ndarray = field(default_factory=lambda: np.zeros(3))
    quat: np.ndarray = field(default_factory=lambda: np.array([1.0, 0.0, 0.0, 0.0]))
    stiffness_factor: np.ndarray = field(default_factory=lambda: np.ones(3))
    force: np.ndarray = field(default_factory=lambda: np.zeros(3))
    force_axes: np.ndarray = field(default_factory=lambda: np.zeros(3, dtype=bool))

    def validate(self) -> CartesianCommand:
        """Raise ``ValueError`` naming the field if a shape or value is wrong."""
        shapes = {"frame": (3, 3), "pos": (3,), "vel": (3,), "quat": (4,),
                  "stiffness_factor": (3,), "force": (3,), "force_axes": (3,)}
        for name, shape in shapes.items():
            v = np.asarray(getattr(self, name))
            if v.shape != shape:
                raise ValueError(f"CartesianCommand.{name}: expected shape {shape}, got {v.shape}")
            if v.dtype != bool and not np.all(np.isfinite(v)):
                raise ValueError(f"CartesianCommand.{name} must be finite, got {v}")
        if not np.allclose(self.frame.T @ self.frame, np.eye(3), atol=1e-6):
            raise ValueError("CartesianCommand.frame must be orthonormal")
        if abs(np.linalg.norm(self.quat) - 1.0) > 1e-6:
            raise ValueError(f"CartesianCommand.quat must be a unit quaternion, got {self.quat}")
        if np.any(self.stiffness_factor < 0):
            raise ValueError(f"CartesianCommand.stiffness_factor must be >= 0, "
                             f"got {self.stiffness_factor}")
        return self


class HybridImpedanceController:
    """Hybrid position/force Cartesian impedance law with gravity compensation.

    ``tau = J^T [F; T] + qfrc_bias + N (K_q (q_0 - q) - D_q qdot)`` with, for
    every task axis ``a_i`` (column i of ``cmd.frame``),

    ``F = sum_i a_i (lambda_i K_i a_i.(x* - x) + D_i a_i.(v* - v) + u_i)``,
    ``u_i = f_i + [axis i force-controlled] (k_p e_i + I_i)``,
    ``e_i = f_i - f_meas_i``, ``I_i = clamp(I_i + k_i e_i dt)`` while in contact,

    where ``f_meas`` is the force the tool applies on its environment
    (minus the contact force on the tool from :func:`read_contacts`), and the
    orientation torque is ``T = K_r rotvec(q* q^-1) - D_r omega``.  ``N =
    I - J^T (J J^T + eps I)^-1 J`` projects the posture term into the null
    space (refreshed every ``posture_every`` steps).

    Parameters
    ----------
    model : mujoco.MjModel
    site : str
        Control site (``"vegetable_tip"`` for the teacher, ``"ee"`` for a skill
        learned on flange poses).
    gains : ImpedanceGains
    posture : array_like, shape (7,), optional
        Null-space target, rad; ``None`` for the first state seen.
    joints : (qpos addresses, dof addresses), optional
        The arm's joints in a model with more degrees of freedom (e.g. two arms and a free bowl): the
        law then works on these columns of the site Jacobian, ``qpos``, ``qvel`` and ``qfrc_bias``
        only and returns one torque per joint (both integer sequences of equal length, hinge
        joints). ``None``: the model is the arm (``nq == nv == 7``, the grating world).
    """

    def __init__(self, model: mujoco.MjModel, site: str = "vegetable_tip",
                 gains: ImpedanceGains | None = None, posture: np.ndarray | None = None,
                 joints: tuple[np.ndarray, np.ndarray] | None = None):
        self.model = model
        self.site = site
        self.site_id = model.site(site).id
        self.gains = ImpedanceGains() if gains is None else gains
        self._k = np.asarray(self.gains.stiffness)
        self._d = np.asarray(self.gains.damping)
        self._posture_on = self.gains.posture_stiffness > 0.0 or self.gains.posture_damping > 0.0
        if joints is None:
            self._qadr = self._dofs = None
            nv = model.nv
        else:
            self._qadr = np.asarray(joints[0], dtype=int).copy()
            self._dofs = np.asarray(joints[1], dtype=int).copy()
            if self._qadr.shape != self._dofs.shape or self._dofs.ndim != 1 or not self._dofs.size:
                raise ValueError(f"HybridImpedanceController.joints: expected two equal-length index arrays, "
                                 f"got shapes {self._qadr.shape} and {self._dofs.shape}")
            nv = self._dofs.size
            self._full_jac = np.zeros((6, model.nv))  # mj_jacSite's output; the arm's columns go to _jac
        # tau = u @ H + qfrc_bias, one product: u = [wrench (6); q_0 - q (nv); qdot (nv)] and
        # H = [J; K_q Nᵀ; -D_q Nᵀ] (mj_jacSite writes the Jacobian into rows 0-5 in place; the
        # null-space rows are refreshed with N)
        self._H = np.zeros((6 + 2 * nv if self._posture_on else 6, nv))
        self._jac = self._H[:6]
        self._jacp, self._jacr = self._H[:3], self._H[3:6]
        self._u = np.zeros(self._H.shape[0])
        self._reg = 1e-4 * np.eye(6)
        self._integral = [0.0, 0.0, 0.0]
        self._count = 0
        self.posture = None if posture is None else np.asarray(posture, dtype=float).copy()
        self._quat = np.empty(4)
        self._rot_local = np.empty(3)
        self._eye = np.eye(nv)
        self._k = [float(v) for v in self.gains.stiffness]
        self._d = [float(v) for v in self.gains.damping]

    def reset(self) -> None:
        """Forget the force integral and the null-space projector."""
        self._integral = [0.0, 0.0, 0.0]
        self._count = 0

    @property
    def force_integral(self) -> np.ndarray:
        """Integral terms per task axis, N (copy)."""
        return np.array(self._integral)

    def site_state(self, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Position (3,), orientation (4,), linear (3,) and angular (3,) velocity of the site.

        Computes the site Jacobian (kept for :meth:`torques` in the same step).
        """
        jac = self._jac
        qvel = self._jacobian(data)
        twist = jac @ qvel
        mujoco.mju_mat2Quat(self._quat, data.site_xmat[self.site_id])
        return data.site_xpos[self.site_id].copy(), self._quat.copy(), twist[:3], twist[3:]

    def torques(self, data: mujoco.MjData, cmd: CartesianCommand,
                force_on_tool: np.ndarray, in_contact: bool, dt: float) -> np.ndarray:
        """Joint torques for ``cmd`` (call between ``mj_step1`` and ``mj_step2``).

        Parameters
        ----------
        data : mujoco.MjData
        cmd : CartesianCommand
        force_on_tool : ndarray, shape (3,)
            Contact force of the environment on the tool, N, world (previous step).
        in_contact : bool
            Whether the tool touches anything (enables the integral).
        dt : float
            Control period, s.

        Returns
        -------
        ndarray, shape (7,)
            N m, not clipped to the actuator limits.
        """
        g = self.gains
        sid = self.site_id
        jac = self._jac
        qvel = self._jacobian(data)
        vx, vy, vz, wx, wy, wz = (jac @ qvel).tolist()  # site twist
        px, py, pz = data.site_xpos[sid].tolist()
        xmat = data.site_xmat[sid]
        # the task frame by rows: F[j][i] is world component j of task axis i
        (f00, f01, f02), (f10, f11, f12), (f20, f21, f22) = _floats(cmd.frame)
        tx, ty, tz = _floats(cmd.pos)
        ux, uy, uz = _floats(cmd.vel)
        # task-frame position and velocity errors (Fᵀ e)
        ex, ey, ez = tx - px, ty - py, tz - pz
        ep = (f00 * ex + f10 * ey + f20 * ez, f01 * ex + f11 * ey + f21 * ez, f02 * ex + f12 * ey + f22 * ez)
        ex, ey, ez = ux - vx, uy - vy, uz - vz
        ev = (f00 * ex + f10 * ey + f20 * ez, f01 * ex + f11 * ey + f21 * ez, f02 * ex + f12 * ey + f22 * ez)
        sf, force, axes = _floats(cmd.stiffness_factor), _floats(cmd.force), _floats(cmd.force_axes)
        k, d = self._k, self._d
        f_task = [sf[i] * k[i] * ep[i] + d[i] * ev[i] + force[i] for i in range(3)]
        integral = self._integral
        if axes[0] or axes[1] or axes[2]:
            ox, oy, oz = _floats(force_on_tool)
            f_err = (force[0] + (f00 * ox + f10 * oy + f20 * oz), force[1] + (f01 * ox + f11 * oy + f21 * oz),
                     force[2] + (f02 * ox + f12 * oy + f22 * oz))  # set-point minus applied force
            lim = g.force_integral_limit
            for i in range(3):
                if axes[i]:
                    e = f_err[i]
                    if in_contact:
                        integral[i] = min(max(integral[i] + g.force_ki * e * dt, -lim), lim)
                    f_task[i] += g.force_kp * e + integral[i]
                else:
                    integral[i] = 0.0
        elif integral[0] or integral[1] or integral[2]:
            integral[:] = [0.0, 0.0, 0.0]
        a, b, c = f_task
        # orientation error: mju_subQuat gives it in the site frame, the site's matrix turns it to world
        mujoco.mju_mat2Quat(self._quat, xmat)
        mujoco.mju_subQuat(self._rot_local, cmd.quat, self._quat)
        lx, ly, lz = self._rot_local.tolist()
        m00, m01, m02, m10, m11, m12, m20, m21, m22 = xmat.tolist()
        kr, dr = g.rot_stiffness, g.rot_damping
        wrench = [f00 * a + f01 * b + f02 * c, f10 * a + f11 * b + f12 * c, f20 * a + f21 * b + f22 * c,
                  kr * (m00 * lx + m01 * ly + m02 * lz) - dr * wx,
                  kr * (m10 * lx + m11 * ly + m12 * lz) - dr * wy,
                  kr * (m20 * lx + m21 * ly + m22 * lz) - dr * wz]
        u = self._u
        u[:6] = wrench
        if self._posture_on:
            qpos = data.qpos if self._qadr is None else data.qpos[self._qadr]
            if self.posture is None:
                self.posture = qpos.copy()
            nv = self._eye.shape[0]
            if self._count % g.posture_every == 0:
                null_t = (self._eye - jac.T @ np.linalg.solve(jac @ jac.T + self._reg, jac)).T
                self._H[6:6 + nv] = g.posture_stiffness * null_t
                self._H[6 + nv:] = -g.posture_damping * null_t
            self._count += 1
            np.subtract(self.posture, qpos, out=u[6:6 + nv])
            u[6 + nv:] = qvel
        if self._dofs is None:
            return u @ self._H + data.qfrc_bias
        return u @ self._H + data.qfrc_bias[self._dofs]

    def _jacobian(self, data: mujoco.MjData) -> np.ndarray:
        """Fill the site Jacobian (rows 0-5 of ``_H``, the arm's columns) and return the arm's ``qvel``."""
        if self._dofs is None:
            mujoco.mj_jacSite(self.model, data, self._jacp, self._jacr, self.site_id)
            return data.qvel
        full = self._full_jac
        mujoco.mj_jacSite(self.model, data, full[:3], full[3:], self.site_id)
        np.take(full, self._dofs, axis=1, out=self._jac)
        return data.qvel[self._dofs]


def _floats(a) -> list:
    """``a`` as (nested) Python floats/bools: the law's arithmetic on 3-vectors is plain floats."""
    return a.tolist() if isinstance(a, np.ndarray) else np.asarray(a).tolist()


class JointTrajectoryController:
    """Stiff joint-space PD with gravity compensation replaying ``q(t)``.

    ``tau = qfrc_bias + M(q) (omega^2 (q*(t) - q) + 2 zeta omega (qd*(t) - qd))``
    (computed-torque PD: every joint behaves as a critically damped
    second-order system of natural frequency ``omega``, whatever its inertia,
    which keeps the explicit control loop stable at 1 ms), with ``q*`` and
    ``qd*`` linearly interpolated in time and held at the ends.  This is the
    paper's *pos* replay: the recorded path is followed whatever the
    vegetable does.  At ``omega = 150`` rad/s the tip stiffness is of the
    order of the task-space inertia times ``omega^2`` (tens of kN/m, cf. the
    notes' 93 kN/m); a plain PD of that stiffness on the wrist joints would
    diverge at 1 ms (notes: Kp 1e5 with armature 0.1).

    Parameters
    ----------
    t : ndarray, shape (n,)
        Sample times, s, strictly increasing; ``t[0]`` is replayed at world
        time ``t0``.
    q : ndarray, shape (n, 7)
        Joint positions, rad.
    qd : ndarray, shape (n, 7), optional
        Joint velocities, rad/s; finite differences of ``q`` if omitted.
    phase : ndarray of int, shape (n,), optional
        Phase index per sample (0 if omitted).
    omega : float
        Natural frequency, rad/s (``omega * dt`` must stay well below 1).
    zeta : float
        Damping ratio.
    t0 : float
        World time at which ``t[0]`` is replayed, s.

    Attributes
    ----------
    done : bool
        Set once the end of the trajectory has been reached.
    """

    def __init__(self, t: np.ndarray, q: np.ndarray, qd: np.ndarray | None = None,
                 phase: np.ndarray | None = None, *, omega: float = 150.0, zeta: float = 1.0,
                 t0: float = 0.0):
        t = np.asarray(t, dtype=float)
        q = np.asarray(q, dtype=float)
        if t.ndim != 1 or t.size < 2 or np.any(np.diff(t) <= 0):
            raise ValueError("JointTrajectoryController.t must be 1-D, strictly increasing, "
                             f">= 2 samples, got shape {t.shape}")
        if q.shape != (t.size, 7):
            raise ValueError(f"JointTrajectoryController.q: expected shape ({t.size}, 7), "
                             f"got {q.shape}")
        if qd is None:
            qd = np.gradient(q, t, axis=0)
        qd = np.asarray(qd, dtype=float)
        if qd.shape != q.shape:
            raise ValueError(f"JointTrajectoryController.qd: expected shape {q.shape}, "
                             f"got {qd.shape}")
        if not (omega > 0 and zeta >= 0):
            raise ValueError(f"JointTrajectoryController: need omega > 0 and zeta >= 0, "
                             f"got {omega}, {zeta}")
        self.t, self.q, self.qd = t, q, qd
        self.phase = np.zeros(t.size, dtype=int) if phase is None else np.asarray(phase, int)
        self.kp, self.kd, self.t0 = float(omega) ** 2, 2.0 * zeta * float(omega), float(t0)
        self.done = False
        self._mass = np.zeros((7, 7))

    @property
    def duration(self) -> float:
        """Length of the replayed trajectory, s."""
        return float(self.t[-1] - self.t[0])

    def reference(self, time: float) -> tuple[np.ndarray, np.ndarray, int]:
        """``q*`` (7,), ``qd*`` (7,) and the phase at world time ``time``."""
        s = time - self.t0 + self.t[0]
        k = int(np.searchsorted(self.t, s, side="right")) - 1
        if k < 0:
            return self.q[0].copy(), np.zeros(7), int(self.phase[0])
        if k >= self.t.size - 1:
            self.done = True
            return self.q[-1].copy(), np.zeros(7), int(self.phase[-1])
        a = (s - self.t[k]) / (self.t[k + 1] - self.t[k])
        return ((1 - a) * self.q[k] + a * self.q[k + 1],
                (1 - a) * self.qd[k] + a * self.qd[k + 1], int(self.phase[k]))

    def __call__(self, world: GratingWorld) -> tuple[np.ndarray, int]:
        q_ref, qd_ref, ph = self.reference(world.time)
        data = world.data
        mujoco.mj_fullM(world.model, data, self._mass)
        acc = self.kp * (q_ref - data.qpos) + self.kd * (qd_ref - data.qvel)
        return data.qfrc_bias + self._mass @ acc, ph
