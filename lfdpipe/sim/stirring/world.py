"""One simulated run of the stirring world: stepping both arms, the process model, the per-arm traces.

:class:`StirringWorld` owns a private ``MjModel`` / ``MjData`` built for one
:class:`~lfdpipe.sim.stirring.layout.StirringScenario`. Each :meth:`StirringWorld.step`:

1. ``mj_step1`` (kinematics, collisions of the current state);
2. ``taus, phase = controller(world)``: a torque vector (7,) per arm side, N m, clipped to
   ``TORQUE_LIMITS``; the phase index into :data:`STIR_PHASES`;
3. the sample of this state is taken if due (flange poses, joints, torques, bowl pose, phase);
4. ``mj_step2``; any MuJoCo warning raises :class:`~lfdpipe.sim.world.SimulationError`;
5. the spoon-wall contact and both arms' wrist wrenches of the state are read and the process model
   is advanced; the sample gets its wrenches.

Wrist wrench (``ee_force`` / ``ee_torque`` of each arm's trace): the arm's wrist force/torque sensor
(site ``<side>_ft_sensor``, at the flange, reading the tool subtree) with the tool's static weight
removed, i.e. what a wrist sensor tared with the tool mounted reports, rotated into the base frame,
torque about the ``ee`` site: the force the environment (bowl wall, or the grasped bowl through the
weld) exerts on the tool. The tool's inertial forces while it accelerates stay in it, as on a real
rig; the grating world's trace omits them (it sums contact forces). In free motion the readings stay
below 1.5 N (docs/stirring-world.md).

Frames and units: base (= world) frame, m, rad, N, N m, s; quaternions ``(w, x, y, z)``, their sign
kept continuous along the trace.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any, Protocol

import mujoco
import numpy as np

from lfdpipe.rotations import sign_continuous
from lfdpipe.sim.scene import TORQUE_LIMITS, warning_counts
from lfdpipe.sim.stirring.layout import SIDES, StirringScenario
from lfdpipe.sim.stirring.process import StirringMetrics, StirringProcess, WallContact, read_wall_contact
from lfdpipe.sim.stirring.scene import ArmIndex, arm_index, build_stirring_model, tcp_offset
from lfdpipe.sim.trace import SimTrace
from lfdpipe.sim.world import SimulationError, TRACE_HZ, trace_decimation

__all__ = ["STIR_PHASES", "StirringController", "StirringWorld"]

STIR_PHASES: tuple[str, str, str] = ("reach", "stir", "retract")
_GRAVITY = np.array([0.0, 0.0, -9.81])


class StirringController(Protocol):
    """``controller(world) -> ({side: tau (7,)}, phase)``, called between ``mj_step1`` and ``mj_step2``.

    An optional boolean attribute ``done`` ends :meth:`StirringWorld.run`.
    """

    def __call__(self, world: StirringWorld) -> tuple[Mapping[str, np.ndarray], int]: ...


def _mats_to_quats(mats: np.ndarray) -> np.ndarray:
    q = np.empty((len(mats), 4))
    for k, m in enumerate(mats):
        mujoco.mju_mat2Quat(q[k], m)
    return sign_continuous(q)


class StirringWorld:
    """A stirring scene being simulated, with its process model and per-arm traces.

    Parameters
    ----------
    scenario : StirringScenario
    trace_hz : float
        Trace rate, Hz; ``1 / (trace_hz * timestep)`` must be an integer.

    Attributes
    ----------
    model, data : mujoco.MjModel, mujoco.MjData
    arms : dict of str to ArmIndex
        By side.
    wall : WallContact
        Spoon-wall contact of the last completed step.
    sensed : dict of str to ndarray, shape (6,)
        Each arm's load-compensated wrist wrench (force, torque about ``ee``) of the last step, world.
    process : StirringProcess
    """

    def __init__(self, scenario: StirringScenario, *, trace_hz: float = TRACE_HZ):
        self.scenario = scenario
        self.model = build_stirring_model(scenario)
        m = self.model
        self.data = mujoco.MjData(m)
        self.dt = float(m.opt.timestep)
        self._every = trace_decimation(trace_hz, self.dt)
        self.trace_hz = float(trace_hz)
        self.arms: dict[str, ArmIndex] = {s: arm_index(m, s, scenario.role(s)) for s in SIDES}
        for side, arm in self.arms.items():
            self.data.qpos[arm.qpos] = scenario.q_init(side)
        mujoco.mj_forward(m, self.data)
        self.bowl_site = m.site("bowl_frame").id
        self.bowl_body = m.body("bowl").id
        self._spoon = m.geom(f"{scenario.active}_spoon").id
        self._walls = frozenset(i for i in range(m.ngeom) if m.geom(i).name.startswith("bowl_wall_"))
        self._tool_mass = {s: float(m.body_subtreemass[a.tool_body]) for s, a in self.arms.items()}
        self._lim = np.asarray(TORQUE_LIMITS)
        self.process = StirringProcess(scenario.active, STIR_PHASES.index("stir"))
        self.wall = WallContact(0.0, np.full(3, np.nan), np.zeros(3))
        self.sensed = {s: np.zeros(6) for s in SIDES}
        self.step_count = 0
        self.phase = 0
        self._ee_rows: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {s: [] for s in SIDES}
        self._rows: dict[str, dict[str, list[np.ndarray]]] = {
            s: {k: [] for k in ("joint_pos", "joint_vel", "joint_torque", "wrench")} for s in SIDES}
        self._bowl_rows: list[tuple[np.ndarray, np.ndarray]] = []
        self._phase_rows: list[int] = []
        self._warnings = self.data.warning.number

    @property
    def time(self) -> float:
        """Time of the current state, s."""
        return self.step_count * self.dt

    def bowl_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Bowl frame origin (3,) and rotation matrix (3, 3), world (copies)."""
        return (self.data.site_xpos[self.bowl_site].copy(),
                self.data.site_xmat[self.bowl_site].reshape(3, 3).copy())

    def _wrench(self, side: str) -> np.ndarray:
        """Load-compensated wrist wrench of ``side`` (force, torque about ``ee``), world, shape (6,)."""
        d, arm = self.data, self.arms[side]
        rot = d.site_xmat[arm.ee].reshape(3, 3)
        weight = self._tool_mass[side] * _GRAVITY
        force = -(rot @ d.sensordata[arm.force_adr:arm.force_adr + 3]) - weight
        lever = d.subtree_com[arm.tool_body] - d.site_xpos[arm.ee]
        torque = -(rot @ d.sensordata[arm.torque_adr:arm.torque_adr + 3]) - np.cross(lever, weight)
        return np.concatenate([force, torque])

    def step(self, controller: StirringController) -> None:
        """Advance one timestep under ``controller`` (see the module docstring)."""
        m, d = self.model, self.data
        mujoco.mj_step1(m, d)
        taus, phase = controller(self)
        self.phase = int(phase)
        sample = self.step_count % self._every == 0
        for side, arm in self.arms.items():
            tau = np.clip(np.asarray(taus[side], dtype=float), -self._lim, self._lim)
            d.ctrl[arm.ctrl] = tau
            if sample:
                self._ee_rows[side].append((d.site_xpos[arm.ee].copy(), d.site_xmat[arm.ee].copy()))
                r = self._rows[side]
                r["joint_pos"].append(d.qpos[arm.qpos].copy())
                r["joint_vel"].append(d.qvel[arm.dof].copy())
                r["joint_torque"].append(tau)
        if sample:
            self._bowl_rows.append((d.site_xpos[self.bowl_site].copy(), d.site_xmat[self.bowl_site].copy()))
            self._phase_rows.append(self.phase)
        mujoco.mj_step2(m, d)
        if np.count_nonzero(self._warnings):
            raise SimulationError(f"MuJoCo warning at t={self.time:.3f} s (step {self.step_count}): "
                                  f"{warning_counts(d)}; scenario {self.scenario}")
        self.wall = read_wall_contact(m, d, self._spoon, self._walls)
        self.sensed = {side: self._wrench(side) for side in self.arms}
        self.process.update(self.time, self.phase, self.wall, d.xpos[self.bowl_body], d.xquat[self.bowl_body],
                            {s: w[:3] for s, w in self.sensed.items()})
        if sample:
            for side in self.arms:
                self._rows[side]["wrench"].append(self.sensed[side])
        self.step_count += 1

    def run(self, controller: StirringController, *, max_time: float) -> None:
        """Step until ``controller.done``; :class:`SimulationError` if not within ``max_time`` s."""
        n_max = self.step_count + math.ceil(max_time / self.dt)
        while self.step_count < n_max:
            self.step(controller)
            if getattr(controller, "done", False):
                return
        raise SimulationError(f"stirring run did not finish within {max_time:.1f} s of simulated time "
                              f"(t={self.time:.2f} s, phase {STIR_PHASES[self.phase]!r}); scenario {self.scenario}")

    def metrics(self) -> StirringMetrics:
        return self.process.finish()

    def traces(self, scenario_info: Mapping[str, Any] | None = None) -> dict[str, SimTrace]:
        """The run so far as one :class:`SimTrace` per arm side (shared clock, bowl, phase, scenario, metrics).

        Each trace's ``tcp_offset_m`` is its tool's point (:func:`~lfdpipe.sim.stirring.scene.tcp_offset`),
        ``objects`` holds ``bowl`` (site ``bowl_frame``), ``metrics`` the :class:`StirringMetrics`.
        """
        n = len(self._phase_rows)
        t = np.arange(n) / self.trace_hz
        bowl_pos = np.array([p for p, _ in self._bowl_rows], dtype=float).reshape(n, 3)
        bowl_quat = _mats_to_quats(np.array([q for _, q in self._bowl_rows]).reshape(n, 9))
        phase = np.array(self._phase_rows, dtype=int)
        info: dict[str, Any] = {"scene": dataclasses.asdict(self.scenario)}
        if scenario_info:
            info.update(scenario_info)
        metrics = self.metrics()
        out = {}
        for side in SIDES:
            rows = self._rows[side]
            wrench = np.array(rows["wrench"], dtype=float).reshape(n, 6)
            out[side] = SimTrace(
                t=t,
                ee_pos=np.array([p for p, _ in self._ee_rows[side]], dtype=float).reshape(n, 3),
                ee_quat=_mats_to_quats(np.array([q for _, q in self._ee_rows[side]]).reshape(n, 9)),
                ee_force=np.ascontiguousarray(wrench[:, :3]),
                ee_torque=np.ascontiguousarray(wrench[:, 3:]),
                joint_pos=np.array(rows["joint_pos"], dtype=float).reshape(n, 7),
                joint_vel=np.array(rows["joint_vel"], dtype=float).reshape(n, 7),
                joint_torque=np.array(rows["joint_torque"], dtype=float).reshape(n, 7),
                objects={"bowl": (bowl_pos, bowl_quat)},
                phase=phase,
                phase_labels=STIR_PHASES,
                metrics=metrics,
                scenario=info,
                rate_hz=self.trace_hz,
                tcp_offset_m=tcp_offset(self.scenario.role(side)),
            )
        return out
