"""The joint-transport world: :class:`TransportWorld`, its camera, the coupling, and its trace type.

Two carriers (:mod:`lfdpipe.sim.transport.carriers`), ``rear`` (at x = −l/2 of the table, the robot's end in
the evaluation) and ``front`` (x = +l/2, the partner's), hold the table of :mod:`lfdpipe.sim.transport.scene`.

Coupling (:class:`CouplingSpec`): each carrier's hand pose is coupled to its table end by a 6-DOF
spring-damper (the grasp's compliance), whose wrench the world applies to the table at the grip site
(``xfrc_applied``) and whose reaction is what the carrier's F/T sensor measures: force
``K_lin (p_hand − p_end) + D_lin (v_hand − v_end)``, torque ``K_rot · rotvec(R_hand R_endᵀ) + D_rot (ω_hand −
ω_end)``, world axes (hand frames are aligned with the table frame when grasped). Applied wrenches, not a
mocap weld: the measured wrench is exactly the coupling's, with a documented stiffness.

Camera (:class:`CameraSpec`): on the rear carrier's head, 0.35 m behind and 0.55 m above its grip in its
walking frame (the levelled hand frame), looking at the table centre; an RGB-D sensor like the HRP-2's
Xtion: 30 Hz, 58° × 45° field of view, depth ≥ 0.5 m, 60 ms from capture to the controller, N(0, 3 mm)
noise per axis on the ball position in the table frame (the paper's eq. 3 output). A ball outside the
field of view, nearer than the minimum depth or off the table gives a sample with ``visible = False``.

Time: the world first settles 0.5 s with both hands held at their start poses (the table level, the ball
at rest on it), then starts the carriers (``Carrier.start``, which tares their wrench) at ``t = 0``.
Physics at ``timestep_s`` (4 ms; 2 ms gave the same evaluation figures); carriers are controlled every
physics step; a :class:`TransportTrace` is sampled at ``rate_hz`` (100 Hz).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

from lfdpipe.sim.transport.carriers import CameraSample, Carrier, CarrierObservation
from lfdpipe.sim.transport.scene import BallSpec, TableSpec, build_xml

__all__ = ["ENDS", "BallPush", "CameraSpec", "CouplingSpec", "TransportTrace", "TransportWorld", "WorldConfig",
           "euler_to_quat", "quat_to_euler"]

ENDS = ("rear", "front")


def euler_to_quat(pose6: np.ndarray) -> np.ndarray:
    """ZYX Euler (φ_x, φ_y, φ_z) of a pose 6-vector → quaternion (w, x, y, z) of ``R_z R_y R_x``."""
    q = np.zeros(4)
    mujoco.mju_euler2Quat(q, np.array([pose6[5], pose6[4], pose6[3]], dtype=float), "zyx")  # = scipy "ZYX"
    return q


def quat_to_euler(q_wxyz: np.ndarray) -> np.ndarray:
    """Quaternion(s) (w, x, y, z), shape (..., 4) → ZYX Euler ``(φ_x, φ_y, φ_z)``, shape (..., 3), rad."""
    q = np.asarray(q_wxyz, dtype=float)
    e = Rotation.from_quat(q[..., [1, 2, 3, 0]]).as_euler("ZYX")
    return e[..., ::-1]


@dataclass(frozen=True)
class CouplingSpec:
    """The grasp compliance between a hand and its table end: N/m, N·s/m, N·m/rad, N·m·s/rad."""

    k_lin: float = 8000.0
    d_lin: float = 200.0
    k_rot: float = 400.0
    d_rot: float = 6.0


@dataclass(frozen=True)
class CameraSpec:
    """The robot's camera (see the module docstring): rate Hz, latency s, noise m, field of view deg, mount m."""

    rate_hz: float = 30.0
    latency_s: float = 0.06
    noise_m: float = 0.003
    fov_deg: tuple[float, float] = (58.0, 45.0)
    min_depth_m: float = 0.5
    mount_m: tuple[float, float, float] = (-0.35, 0.0, 0.55)
    target_m: tuple[float, float, float] = (0.6, 0.0, 0.0)  # the point it looks at, in the rear walking frame


@dataclass(frozen=True)
class BallPush:
    """A push on the ball: a horizontal world-frame force ``force_n`` (2,) N for ``duration_s`` from ``t`` s."""

    t: float
    force_n: tuple[float, float]
    duration_s: float = 0.1

    def to_dict(self) -> dict:
        return {"t": self.t, "force_n": list(self.force_n), "duration_s": self.duration_s}


@dataclass(frozen=True)
class WorldConfig:
    """Everything fixed about the world."""

    table: TableSpec = TableSpec()
    ball: BallSpec = BallSpec()
    camera: CameraSpec = CameraSpec()
    coupling: CouplingSpec = CouplingSpec()
    timestep_s: float = 0.004
    settle_s: float = 0.5
    rate_hz: float = 100.0

    def to_dict(self) -> dict[str, Any]:
        from dataclasses import asdict

        return asdict(self)


@dataclass(frozen=True, eq=False, kw_only=True)
class TransportTrace:
    """Ground truth of one run, sampled at ``rate_hz`` from ``t = 0`` (the carriers' start).

    Attributes
    ----------
    t : ndarray, shape (n,)
        s.
    table_pos : ndarray, shape (n, 3); table_quat : ndarray, shape (n, 4)
        Table frame (centre of the top), world frame, m; (w, x, y, z).
    ball_world : ndarray, shape (n, 3)
        Ball centre, m, world frame.
    ball_table : ndarray, shape (n, 3)
        Ball centre, m, table frame.
    on_table : ndarray of bool, shape (n,)
        The ball's centre is over the table top (|x| ≤ l/2, |y| ≤ w/2, above the top).
    hand : dict end → ndarray (n, 6)
        Hand pose per end (``rear``, ``front``), world frame, ZYX Euler.
    wrench : dict end → ndarray (n, 6)
        Wrench the table exerts on each hand, N, N·m, world axes, about the grip point (untared).
    wrench_walking : dict end → ndarray (n, 6)
        The same, rotated into that hand's walking frame (yaw only).
    status : dict end → dict key → ndarray (n,)
        Each carrier's ``status()`` per sample (float arrays, or str arrays for labels).
    kinds : dict end → str
        ``robot`` or ``human``.
    camera_t, camera_arrival_t : ndarray, shape (m,)
        Capture and arrival time of each camera sample, s.
    camera_ball : ndarray, shape (m, 3)
        Measured ball position, m, table frame; NaN where not visible.
    camera_visible : ndarray of bool, shape (m,)
    t_fell : float or None
        First time the ball was off the table (the run ends then), s.
    pushes : tuple of BallPush
    scenario : dict
        The run's parameters (plain JSON) for provenance.
    rate_hz : float
    """

    t: np.ndarray
    table_pos: np.ndarray
    table_quat: np.ndarray
    ball_world: np.ndarray
    ball_table: np.ndarray
    on_table: np.ndarray
    hand: Mapping[str, np.ndarray]
    wrench: Mapping[str, np.ndarray]
    wrench_walking: Mapping[str, np.ndarray]
    status: Mapping[str, Mapping[str, np.ndarray]]
    kinds: Mapping[str, str]
    camera_t: np.ndarray
    camera_arrival_t: np.ndarray
    camera_ball: np.ndarray
    camera_visible: np.ndarray
    t_fell: float | None
    pushes: tuple[BallPush, ...] = ()
    scenario: Mapping[str, Any] = field(default_factory=dict)
    rate_hz: float = 100.0

    @property
    def ball_kept(self) -> bool:
        """The ball stayed on the table for the whole run."""
        return self.t_fell is None


class TransportWorld:
    """The table, the ball and two carriers; :meth:`step` advances one physics step.

    Parameters
    ----------
    rear, front : Carrier
        The carriers at x = −l/2 and x = +l/2 of the table.
    config : WorldConfig
    ball_xy : (float, float)
        Ball start, m, table frame.
    pushes : sequence of BallPush
    rng : numpy.random.Generator
        The camera noise's only source.
    scenario : mapping
        Copied into the trace.
    """

    def __init__(self, rear: Carrier, front: Carrier, *, config: WorldConfig = WorldConfig(),
                 ball_xy: tuple[float, float] = (0.0, 0.0), pushes: Sequence[BallPush] = (),
                 rng: np.random.Generator, scenario: Mapping[str, Any] | None = None):
        self.cfg, self.rng = config, rng
        tab = config.table
        if not (abs(ball_xy[0]) < tab.length_m / 2 and abs(ball_xy[1]) < tab.width_m / 2):
            raise ValueError(f"ball_xy: expected a point on the table top, got {ball_xy}")
        self.carriers: dict[str, Carrier] = {"rear": rear, "front": front}
        self.pushes = tuple(sorted(pushes, key=lambda p: p.t))
        self.scenario = dict(scenario or {})
        self.model = mujoco.MjModel.from_xml_string(build_xml(tab, config.ball, tuple(map(float, ball_xy)),
                                                              config.timestep_s))
        self.data = mujoco.MjData(self.model)
        m = self.model
        self._table = m.body("table").id
        self._ball = m.body("ball").id
        self._site = {e: m.site(f"{e}_grip").id for e in ENDS}
        self._ball_qvel = m.jnt_dofadr[m.joint("ball").id]
        mujoco.mj_forward(m, self.data)
        self.t = -float(config.settle_s)
        self._hand = {e: self._grip_pose(e) for e in ENDS}
        self._hand_prev = {e: self._hand[e].copy() for e in ENDS}
        self._wrench = {e: np.zeros(6) for e in ENDS}
        self._started = False
        self._camera: CameraSample | None = None
        self._pending: list[CameraSample] = []
        self._next_capture = 0.0
        self.camera_log: list[CameraSample] = []
        self.t_fell: float | None = None
        self._quat_prev: dict[str, np.ndarray] = {}
        self._quat_prev_of: dict[str, np.ndarray] = {}

    # ---------------------------------------------------------------- state read-outs
    def _grip_pose(self, end: str) -> np.ndarray:
        d = self.data
        pos = d.site_xpos[self._site[end]].copy()
        quat = d.xquat[self._table].copy()
        return np.concatenate([pos, quat_to_euler(quat)])

    @property
    def table_pos(self) -> np.ndarray:
        return self.data.xpos[self._table].copy()

    @property
    def table_quat(self) -> np.ndarray:
        return self.data.xquat[self._table].copy()

    def ball_in_table(self) -> np.ndarray:
        """True ball centre, m, table frame, shape (3,)."""
        d = self.data
        rmat = d.xmat[self._table].reshape(3, 3)
        return rmat.T @ (d.xpos[self._ball] - d.xpos[self._table])

    def ball_on_table(self) -> bool:
        b = self.ball_in_table()
        tab = self.cfg.table
        return bool(abs(b[0]) <= tab.length_m / 2 and abs(b[1]) <= tab.width_m / 2 and b[2] > 0.0)

    def wrench(self, end: str) -> np.ndarray:
        """The wrench the table exerts on ``end``'s hand at the last step, shape (6,), N, N·m, world axes."""
        return self._wrench[end].copy()

    # ---------------------------------------------------------------- physics
    def _couple(self) -> None:
        m, d, c = self.model, self.data, self.cfg.coupling
        dt = m.opt.timestep
        total_f, total_t = np.zeros(3), np.zeros(3)
        com = d.xipos[self._table]
        q_t = d.xquat[self._table]
        r_t = d.xmat[self._table].reshape(3, 3)
        vel, w_h, err, lever, rot_h = np.zeros(6), np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(9)
        for e in ENDS:
            sid = self._site[e]
            mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_SITE, sid, vel, 0)
            w_end, v_end = vel[:3], vel[3:]
            hand, prev = self._hand[e], self._hand_prev[e]
            q_h = euler_to_quat(hand)
            cached = e in self._quat_prev and np.array_equal(self._quat_prev_of[e], prev)
            q_p = self._quat_prev[e] if cached else euler_to_quat(prev)  # last step's hand quaternion
            self._quat_prev[e], self._quat_prev_of[e] = q_h, hand.copy()
            v_h = (hand[:3] - prev[:3]) / dt
            mujoco.mju_subQuat(w_h, q_h, q_p)  # body-frame rotation from prev to now
            mujoco.mju_quat2Mat(rot_h, q_h)
            w_world = rot_h.reshape(3, 3) @ (w_h / dt)
            mujoco.mju_subQuat(err, q_h, q_t)  # in the table frame: q_t * quat(err) = q_h
            p_end = d.site_xpos[sid]
            force = c.k_lin * (hand[:3] - p_end) + c.d_lin * (v_h - v_end)
            torque = c.k_rot * (r_t @ err) + c.d_rot * (w_world - w_end)
            wrench = self._wrench[e] = np.empty(6)
            wrench[:3], wrench[3:] = -force, -torque
            mujoco.mju_cross(lever, p_end - com, force)
            total_f += force
            total_t += torque + lever
        d.xfrc_applied[self._table, :3] = total_f
        d.xfrc_applied[self._table, 3:] = total_t
        push = np.zeros(3)
        for p in self.pushes:
            if p.t <= self.t < p.t + p.duration_s:
                push[:2] += p.force_n
        d.xfrc_applied[self._ball, :3] = push

    def _camera_step(self) -> None:
        cam = self.cfg.camera
        while self.t >= self._next_capture - 1e-12:
            t_c = self._next_capture
            self._next_capture += 1.0 / cam.rate_hz
            visible, ball = self._detect()
            sample = CameraSample(t_capture=t_c, t_arrival=t_c + cam.latency_s, ball=ball, visible=visible)
            self._pending.append(sample)
            self.camera_log.append(sample)
        while self._pending and self._pending[0].t_arrival <= self.t + 1e-12:
            self._camera = self._pending.pop(0)

    def _detect(self) -> tuple[bool, np.ndarray]:
        cam = self.cfg.camera
        noise = self.rng.normal(0.0, cam.noise_m, 3)
        if not self.ball_on_table():
            return False, np.full(3, np.nan)
        rear = self._hand["rear"]
        yaw = float(rear[5])
        c, s = math.cos(yaw), math.sin(yaw)
        rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        eye = rear[:3] + rot @ np.asarray(cam.mount_m)
        axis = rot @ np.asarray(cam.target_m) + rear[:3] - eye
        axis /= np.linalg.norm(axis)
        left = rot @ np.array([0.0, 1.0, 0.0])
        up = np.cross(axis, left)
        ray = self.data.xpos[self._ball] - eye
        depth = float(ray @ axis)
        if depth < cam.min_depth_m:
            return False, np.full(3, np.nan)
        h = math.degrees(math.atan2(abs(float(ray @ left)), depth))
        v = math.degrees(math.atan2(abs(float(ray @ up)), depth))
        if h > cam.fov_deg[0] / 2 or v > cam.fov_deg[1] / 2:
            return False, np.full(3, np.nan)
        return True, self.ball_in_table() + noise

    def observation(self, end: str, ball_table: np.ndarray | None = None, table_pos: np.ndarray | None = None,
                    table_quat: np.ndarray | None = None) -> CarrierObservation:
        return CarrierObservation(t=self.t, wrench=self._wrench[end].copy(),
                                  table_pos=self.table_pos if table_pos is None else table_pos,
                                  table_quat=self.table_quat if table_quat is None else table_quat,
                                  camera=self._camera,
                                  ball_table=self.ball_in_table() if ball_table is None else ball_table)

    def step(self) -> None:
        """One physics step: carriers' control (after the settling), coupling, ball pushes, camera, integrate."""
        m, d = self.model, self.data
        dt = m.opt.timestep
        mujoco.mj_step1(m, d)
        if not self._started and self.t >= -1e-12:
            self._start()
        if self._started:
            self._camera_step()
            for e in ENDS:
                self._hand_prev[e] = self._hand[e].copy()
            ball, pos, quat = self.ball_in_table(), self.table_pos, self.table_quat
            for e in ENDS:
                self.carriers[e].control(dt, self.observation(e, ball, pos, quat))
                self._hand[e] = np.array(self.carriers[e].hand(), dtype=float)
        else:
            for e in ENDS:
                self._hand_prev[e] = self._hand[e].copy()
        self._couple()
        mujoco.mj_step2(m, d)
        self.t += dt
        if self._started and self.t_fell is None and not self.ball_on_table():
            self.t_fell = self.t

    def _start(self) -> None:
        for e in ENDS:
            self.carriers[e].start(self._hand[e].copy(), self._wrench[e].copy())
        self._started = True

    def run(self, duration_s: float, *, stop_when_fallen: bool = True, progress=None) -> TransportTrace:
        """Settle, then run the carriers for ``duration_s`` s (or until the ball fell, with
        ``stop_when_fallen``); the trace at ``config.rate_hz``."""
        cfg = self.cfg
        dt = self.model.opt.timestep
        while self.t < -1e-9:
            self.step()
        if not self._started:
            self._start()
        every = max(1, round(1.0 / (cfg.rate_hz * dt)))
        n_steps = int(round(duration_s / dt))
        rows: list[dict[str, Any]] = []
        for k in range(n_steps + 1):
            if k % every == 0:
                rows.append(self._sample())
            if stop_when_fallen and self.t_fell is not None:
                break
            if k < n_steps:
                self.step()
        return self._trace(rows)

    def _sample(self) -> dict[str, Any]:
        out: dict[str, Any] = {"t": max(self.t, 0.0), "table_pos": self.table_pos, "table_quat": self.table_quat,
                               "ball_world": self.data.xpos[self._ball].copy(), "ball_table": self.ball_in_table(),
                               "on_table": self.ball_on_table()}
        for e in ENDS:
            out[f"hand:{e}"] = self._hand[e].copy()
            out[f"wrench:{e}"] = self._wrench[e].copy()
            status = self.carriers[e].status() if self._started else {}
            for key, value in status.items():
                out[f"status:{e}:{key}"] = value
        return out

    def _trace(self, rows: list[dict[str, Any]]) -> TransportTrace:
        from lfdpipe.sim.transport.carriers import to_walking

        col = {k: [r[k] for r in rows] for k in rows[0]}
        hand = {e: np.array(col[f"hand:{e}"]) for e in ENDS}
        wrench = {e: np.array(col[f"wrench:{e}"]) for e in ENDS}
        walking = {e: np.array([to_walking(w, h[5]) for w, h in zip(wrench[e], hand[e])]) for e in ENDS}
        status: dict[str, dict[str, np.ndarray]] = {e: {} for e in ENDS}
        for key, values in col.items():
            if key.startswith("status:"):
                _, e, name = key.split(":", 2)
                status[e][name] = np.array(values)
        log = self.camera_log
        return TransportTrace(
            t=np.array(col["t"], dtype=float), table_pos=np.array(col["table_pos"]),
            table_quat=np.array(col["table_quat"]), ball_world=np.array(col["ball_world"]),
            ball_table=np.array(col["ball_table"]), on_table=np.array(col["on_table"], dtype=bool),
            hand=hand, wrench=wrench, wrench_walking=walking, status=status,
            kinds={e: self.carriers[e].kind for e in ENDS},
            camera_t=np.array([s.t_capture for s in log], dtype=float),
            camera_arrival_t=np.array([s.t_arrival for s in log], dtype=float),
            camera_ball=np.array([s.ball for s in log], dtype=float).reshape(-1, 3),
            camera_visible=np.array([s.visible for s in log], dtype=bool),
            t_fell=self.t_fell, pushes=self.pushes,
            scenario={**self.scenario, "world": self.cfg.to_dict(), "pushes": [p.to_dict() for p in self.pushes]},
            rate_hz=self.cfg.rate_hz)
