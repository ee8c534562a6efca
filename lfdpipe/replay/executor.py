"""The learned skill on the simulated arm: Alg. 3 with the hybrid impedance law (the ``amp`` mode).

:class:`SpecExecutor` is a :class:`lfdpipe.sim.world.Controller`: every physics step it reads
what a lab's executor reads — the flange pose (site ``ee``), the F/T sensor (the contact
wrench on the tool with white noise of ``ft_noise_n``) and the live poses of the spec's object
frames (sites ``<name>_frame``) — never the scenario's layout or any ground truth. It asks
:class:`lfdpipe.fsm.runtime.SkillRunner` for the set-point of Alg. 3 and turns it into a
:class:`~lfdpipe.sim.controller.CartesianCommand` for
:class:`~lfdpipe.sim.controller.HybridImpedanceController` on the flange (the site the spec was
learned on). See docs/replay.md for every parameter and why.

Contact on force axes (instead of the lab's hand-coded search state): on a force axis of the
current leg, while the force the tool applies along that axis is below ``contact_force_n`` in
the desired direction, the axis has no stiffness and is driven at ``approach_speed`` along the
desired force's direction through the damping term, and the leg's motion on the other axes
waits where the demonstrations began the leg (the previous leg's attractor in the same frame,
else where the end effector is: a force-controlled leg is a motion *in contact*, and sliding
before the tool touches would skip the start of the stroke); once the force exceeds the threshold the
axis switches to the spec's force (feed-forward + PI) and the leg's motion starts from the
measured pose. Contact is forgotten when the force
falls below half the threshold for ``contact_loss_s``, and at every leg change. The vegetable's
shortening is then followed by construction: the tool descends until it touches.

Units: m, s, N, rad; frames: base (= world).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import mujoco
import numpy as np

from lfdpipe.fsm import spec as S
from lfdpipe.fsm.runtime import Observation, SkillRunner
from lfdpipe.rotations import matrix_apply, matrix_apply_transposed
from lfdpipe.sim.controller import CartesianCommand, HybridImpedanceController, ImpedanceGains
from lfdpipe.sim.scene import TORQUE_LIMITS

PHASE_OF_STATE = {"reach": 0, "passes": 1, "contact": 1}  # index into sim.trace.PHASE_LABELS (reach, grate, trash)


@dataclass(frozen=True)
class ExecutorParams:
    """Generic executor parameters (none is specific to a task; docs/replay.md gives the reasons).

    Attributes
    ----------
    control_hz : float
        Rate of Alg. 3 (the spec's runtime: DS, λ, force profile, exits), Hz.
    law_hz : float
        Rate of the impedance law, the force loop, the contact logic and the safety checks, Hz
        (the lab's arm took torques at 500 Hz); the torque is held between two updates.
    approach_speed : float
        Speed along a force axis before contact, m/s.
    contact_force_n : float
        Force along a force axis above which contact is established, N (the lab's executor: 2 N).
    contact_loss_s : float
        Contact is lost after the force stays below half the threshold this long, s.
    force_ceiling_n : float
        The run stops when the measured contact force exceeds this, N.
    torque_limit_s : float
        The run stops when a joint torque stays saturated (at ``TORQUE_LIMITS``) this long, s.
    ft_noise_n : float
        σ of the F/T sensor's white noise per axis, N.
    force_kp, force_ki : float
        PI gains on the force error along force axes (N/N, 1/s).
    damping : float
        Translational damping per axis, N·s/m.
    max_lead_m, max_lead_rad : float
        How far the desired pose may lead the measured one (:class:`SkillRunner`).
    tracking_loss_s : float
        While the tracker has lost an object, the executor holds its last seen pose
        (:class:`lfdpipe.replay.tracking.Tracker`); the run stops when the object of the current
        state's frame stays lost longer than this, s.
    """

    control_hz: float = 100.0
    law_hz: float = 500.0
    approach_speed: float = 0.03
    contact_force_n: float = 2.0
    contact_loss_s: float = 0.02
    force_ceiling_n: float = 60.0
    torque_limit_s: float = 0.5
    ft_noise_n: float = 0.1
    force_kp: float = 0.5
    force_ki: float = 20.0
    damping: float = 60.0
    max_lead_m: float = 0.05
    max_lead_rad: float = 0.3
    tracking_loss_s: float = 1.0


@dataclass
class StateLog:
    """One state visit: index, name, entry and exit time (s), how it ended."""

    index: int
    name: str
    t_enter: float
    t_exit: float | None = None
    exit: str | None = None


@dataclass
class ExecutorLog:
    """What the executor did (for the run report)."""

    states: list[StateLog] = field(default_factory=list)
    contacts: int = 0
    contact_losses: int = 0
    peak_force_n: float = 0.0


class SpecExecutor:
    """Run an FSM spec on a :class:`~lfdpipe.sim.world.GratingWorld` (a world ``Controller``).

    Parameters
    ----------
    spec : FsmSpec
        A validated spec.
    world : GratingWorld
        The world it runs in (for the model and the timestep).
    params : ExecutorParams
    rng : numpy.random.Generator
        The F/T noise.
    tcp_offset_m : array_like, shape (3,), optional
        The mounted tool's centre point in the end-effector frame, m (a lab's tool calibration; the
        grating world: ``(0, 0, TOOL_LENGTH + vegetable length)``). With the spec's ``tcp`` (the
        demonstrations' mean) the skill runs for the same tool-point poses: the runtime sees the end
        effector where the demonstrations' tool would put it with its tip where this tool's tip is,
        and its set-points are moved back by the difference. ``None``, or a spec without ``tcp``:
        the poses are executed as learned.
    tracker : lfdpipe.replay.tracking.Tracker, optional
        The object tracker with its dropouts; ``None``: every object is always seen.
    ee_site : str
        The flange site the spec was learned on (``"ee"``; ``"<side>_ee"`` in the stirring world).
    frame_sites : mapping frame name → site name, optional
        Where each object frame's pose is read; default ``<name>_frame`` for every object frame.
    joints : (qpos addresses, dof addresses), optional
        The arm's joints in a model with more degrees of freedom (``HybridImpedanceController``).
    couplings : sequence of PassiveCoupling, optional
        This arm's couplings to another arm (:class:`~lfdpipe.fsm.runtime.SkillRunner`).
    passive_law : {"hold", "hybrid"}
        How its coupled states run (:class:`~lfdpipe.fsm.runtime.SkillRunner`).
    cycles : sequence of LimitCycle, optional
        This arm's periodic states (:class:`~lfdpipe.fsm.runtime.SkillRunner`); their contact search starts
        where the end effector is (their task frame turns with it), and their position axes follow the cycle's
        own motion during it (it holds the cycle's phase and descends to its height) instead of holding.

    Subclasses for another world override :meth:`contact_force` and :meth:`touching` (what the wrist
    sensor reads), :meth:`grasping` (a grasp closes every force axis's contact) and
    :meth:`next_command` (the runtime's command, e.g. replaced by a baseline).

    Attributes
    ----------
    done : bool
        The spec finished, or the run stopped (``outcome``, ``reason``).
    outcome, reason : str
        ``"completed"`` / ``"stopped"`` and why.
    """

    def __init__(self, spec: S.FsmSpec, world, params: ExecutorParams = ExecutorParams(),
                 rng: np.random.Generator | None = None, tcp_offset_m=None, tracker=None, *,
                 ee_site: str = "ee", frame_sites=None, joints=None, couplings=(), cycles=(), passive_law: str = "hold"):
        self.spec = spec
        self.tracker = tracker
        #: mounted tool centre point minus the demonstrations' mean, m, end-effector frame
        self.tcp_shift = np.zeros(3)
        if spec.tcp is not None and tcp_offset_m is not None:
            self.tcp_shift = np.asarray(tcp_offset_m, dtype=float) - np.asarray(spec.tcp.offset_m, dtype=float)
        self._shifted = bool(np.any(self.tcp_shift))
        self._rot = np.empty(9)
        self._set_point_shift = np.zeros(3)  # R(desired orientation) · tcp_shift, base frame, per runtime tick
        self.params = params
        self.dt = float(world.dt)
        self.law_every = max(1, int(round(1.0 / (params.law_hz * self.dt))))
        self.every = max(1, int(round(1.0 / (params.control_hz * self.dt * self.law_every))))
        self.rng = rng if rng is not None else np.random.default_rng(0)
        self.law_dt = self.dt * self.law_every
        self.runner = SkillRunner(spec, self.law_dt * self.every, params.max_lead_m, params.max_lead_rad,
                                  couplings=couplings, cycles=cycles, passive_law=passive_law)
        self._tau = np.zeros(world.model.nu)
        self._phase = 0
        self._calls = 0
        self._rc = None
        self._steps = 0
        rot = float(spec.states[0].stiffness.rotational)
        self.law = HybridImpedanceController(
            world.model, site=ee_site, gains=ImpedanceGains(
                stiffness=(1.0, 1.0, 1.0), damping=(params.damping,) * 3, rot_stiffness=rot,
                rot_damping=2.0 * math.sqrt(rot * 0.05), force_kp=params.force_kp, force_ki=params.force_ki),
            joints=joints)
        self._ee = world.model.site(ee_site).id
        sites = {} if frame_sites is None else dict(frame_sites)
        self._sites = {f.name: world.model.site(sites.get(f.name, f"{f.name}_frame")).id for f in spec.frames
                       if f.kind in S.OBJECT_KINDS}
        self._quat = np.empty(4)
        self._contact = np.zeros(3, dtype=bool)
        self._low_since = [math.nan] * 3  # per task axis: since when the force has been low, s
        self._torque_limits = tuple(float(v) for v in TORQUE_LIMITS)
        self._no_axes = np.zeros(3, dtype=bool)
        self._no_axes.setflags(write=False)
        self._leg_key: tuple[int, int, int] | None = None
        self._hold = np.zeros(3)
        self._saturated_since: float | None = None
        self.cmd = CartesianCommand()
        self.log = ExecutorLog()
        self.done = False
        self.outcome = "running"
        self.reason = ""
        self.last: dict = {}

    # ----------------------------------------------------------------- reading the robot
    def _pose(self, data, sid: int) -> tuple[np.ndarray, np.ndarray]:
        mujoco.mju_mat2Quat(self._quat, data.site_xmat[sid])
        return data.site_xpos[sid].copy(), self._quat.copy()

    def ee_position(self, data) -> np.ndarray:
        """Where the end effector of the demonstrations' tool would be with its tip at this tool's (m, base)."""
        pos = data.site_xpos[self._ee]
        if not self._shifted:
            return pos.copy()
        return pos + data.site_xmat[self._ee].reshape(3, 3) @ self.tcp_shift

    def observe(self, world) -> Observation:
        """The EE pose (see ``tcp_offset_m``) and the live pose of every object frame the spec names (base frame)."""
        d = world.data
        _, ee_quat = self._pose(d, self._ee)
        ee_pos = self.ee_position(d)
        objects = {name: self._pose(d, sid) for name, sid in self._sites.items()}
        if self.tracker is not None:
            objects = self._tracked(world, objects)
        return Observation(ee_pos=ee_pos, ee_quat=ee_quat, objects=objects)

    def _tracked(self, world, objects):
        """The poses through the tracker (last seen ones while lost); stops the run when the current
        state's object stays lost longer than ``tracking_loss_s``."""
        objects = self.tracker.observe(world.time, objects)
        frame = self.spec.states[self.runner.state].frame if self.runner.state >= 0 else None
        limit = self.params.tracking_loss_s
        if frame in objects and not self.done and self.tracker.lost_for(frame, world.time) > limit:
            self.stop(world, f"tracking of {frame} lost for more than {limit:g} s")
        return objects

    @property
    def runtime_command(self):
        """The runtime's last :class:`~lfdpipe.fsm.runtime.Command` (``None`` before the first step)."""
        return self._rc

    def contact_force(self, world) -> np.ndarray:
        """The environment's force on the tool, base, N, without noise (the grating world: its contacts)."""
        return world.contacts.force_on_tool

    def touching(self, world) -> bool:
        """Whether the tool touches anything (the force law's integral runs only then)."""
        return bool(world.in_contact)

    def grasping(self, world) -> bool:
        """Whether the tool holds its object (a closed grasp): every force axis is then in contact."""
        return False

    def next_command(self, world, obs: Observation):
        """The runtime's command for this tick (``SkillRunner.command``; a subclass may replace it)."""
        return self.runner.command(obs)

    def measured_force(self, world) -> np.ndarray:
        """The force the tool applies to its environment as the F/T sensor reads it (base, N, with noise)."""
        return -(self.contact_force(world) + self.rng.normal(0.0, self.params.ft_noise_n, 3))

    def stop(self, world, reason: str) -> None:
        """End the run now: outcome ``stopped`` with ``reason`` (the open state visit ends here)."""
        self.done, self.outcome, self.reason = True, "stopped", reason
        if self.log.states and self.log.states[-1].t_exit is None:
            self.log.states[-1].t_exit, self.log.states[-1].exit = world.time, "stopped"

    def _leg_start(self, rc, ee_pos: np.ndarray) -> np.ndarray:
        """Where a leg waits for its touch, in the state's frame (m).

        The demonstrations began the leg where the one before it ended: the previous leg's
        attractor when that leg is in the same frame (the previous leg of the state, the last one
        of the previous cycle, or the last leg of the state this one came from); otherwise where
        the end effector is. In the state's frame, so a moved object is followed.
        """
        here = rc.frame.T @ (ee_pos - rc.origin)
        if rc.state in self.runner.cycles:  # a co-rotating frame: only where the tool is now means anything
            return here
        st = self.spec.states[rc.state]
        if rc.leg > 0 or rc.cycle > 0:
            prev_state, prev_leg = st, st.legs[rc.leg - 1]
        else:
            sources = [t.source for t in self.spec.transitions if t.target == rc.state]
            if not sources:
                return here
            prev_state = self.spec.states[sources[0]]
            prev_leg = prev_state.legs[-1]
        if prev_state.frame != st.frame:
            return here
        return np.asarray(prev_leg.attractor.position, dtype=float)

    # ----------------------------------------------------------------- one step
    def __call__(self, world) -> tuple[np.ndarray, int]:
        self._calls += 1
        if (self._calls - 1) % self.law_every:  # between law updates the torque is held
            return self._tau, self._phase
        self._tau, self._phase = self._update(world)
        return self._tau, self._phase

    def _on_command(self, rc) -> None:
        """What stays fixed from one runtime tick to the next, derived once from the new command.

        Between ticks the law update works on plain floats: the task frame by rows
        (``F[j][i]``: world component j of task axis i), the desired position (integrated with the
        desired velocity), the frame's origin.
        """
        self._F = rc.frame.tolist()
        self._origin = rc.origin.tolist()
        if self._shifted:
            mujoco.mju_quat2Mat(self._rot, rc.quat)
            self._set_point_shift = self._rot.reshape(3, 3) @ self.tcp_shift
        self._pos = rc.pos.tolist()
        self._vel = rc.vel.tolist()
        self._want = rc.force.tolist()
        self._force_idx = [i for i, f in enumerate(rc.force_axes.tolist()) if f]
        self._vel_task = list(matrix_apply_transposed(self._F, self._vel))
        k = rc.stiffness.copy()
        k[rc.force_axes] = 0.0  # no spring along a force axis
        self._k = k
        name = self.spec.states[rc.state].name
        self._phase_of_rc = (2 if rc.state == len(self.spec.states) - 1 and name == "reach" and rc.state > 0
                             else PHASE_OF_STATE.get(name, 0))

    def _update(self, world) -> tuple[np.ndarray, int]:
        p = self.params
        data = world.data
        if self.done:  # hold still where the run ended
            self.cmd.vel = np.zeros(3)
            return self.law.torques(data, self.cmd, self.contact_force(world), self.touching(world), self.law_dt), 2
        state_before = self.runner.state
        if not self.log.states or self.log.states[-1].index != state_before:
            self.log.states.append(StateLog(state_before, self.spec.states[state_before].name, world.time))
        applied = self.measured_force(world).tolist()
        if self._rc is None or self._steps % self.every == 0:  # a runtime tick: the full observation
            self._rc = self.next_command(world, self.observe(world))
            self._on_command(self._rc)
        else:  # between runtime ticks the desired position moves on with the desired velocity
            dt = self.law_dt
            self._pos = [c + v * dt for c, v in zip(self._pos, self._vel)]
        ee_pos = self.ee_position(data)
        self._steps += 1
        rc = self._rc
        key = (rc.state, rc.leg, rc.cycle)
        if key != self._leg_key:  # a new leg: contact is searched anew, from where the leg begins
            self._leg_key = key
            self._contact[:] = False
            self._low_since = [math.nan] * 3
            self._hold = self._leg_start(rc, ee_pos).tolist()
        contact = self._contact
        force_idx = self._force_idx
        touched_before = all(contact[i] for i in force_idx)
        if self.runner.state != state_before:
            st = self.log.states[-1]
            st.t_exit, st.exit = world.time, self.runner.history[-1][1]
        cmd = self.cmd
        if force_idx:  # contact along the force axes
            F, origin = self._F, self._origin
            f_task = matrix_apply_transposed(F, applied)
            vel_task = list(self._vel_task)
            force = [0.0, 0.0, 0.0]
            closed = [False, False, False]
            now = world.time
            held = self.grasping(world)
            for i in force_idx:
                want = self._want[i]
                direction = 1.0 if want >= 0 else -1.0
                along = direction * f_task[i]
                if held:  # the grasp is the contact
                    if not contact[i]:
                        contact[i] = True
                        self.log.contacts += 1
                elif not contact[i] and along > p.contact_force_n:
                    contact[i] = True
                    self.log.contacts += 1
                elif contact[i]:
                    if along < 0.5 * p.contact_force_n:
                        if math.isnan(self._low_since[i]):
                            self._low_since[i] = now
                        elif now - self._low_since[i] > p.contact_loss_s:
                            contact[i] = False
                            self.log.contact_losses += 1
                    else:
                        self._low_since[i] = math.nan
                if contact[i]:
                    force[i], closed[i], vel_task[i] = want, True, 0.0
                else:
                    vel_task[i] = direction * p.approach_speed
            pos_task = list(matrix_apply_transposed(F, [a - o for a, o in zip(self._pos, origin)]))
            if not all(contact[i] for i in force_idx):  # no slide before the touch: the position axes hold
                if rc.state not in self.runner.cycles:  # (a periodic state's own motion holds its phase)
                    for i in range(3):
                        if i not in force_idx:
                            pos_task[i], vel_task[i] = self._hold[i], 0.0
                self.runner.restart_motion()
            elif not touched_before:
                self.runner.restart_motion()
            ee_task = matrix_apply_transposed(F, [a - o for a, o in zip(ee_pos.tolist(), origin)])
            for i in force_idx:  # no spring along a force axis
                pos_task[i] = ee_task[i]
            cmd.pos = np.array([o + w for o, w in zip(origin, matrix_apply(F, pos_task))])
            cmd.vel = np.array(matrix_apply(F, vel_task))
            cmd.force, cmd.force_axes = np.array(force), np.array(closed)
        else:  # the desired pose as it is (its task-frame components are those of the command)
            cmd.pos = np.array(self._pos)
            cmd.vel = rc.vel
            # the runtime's feed-forward force (a passive arm's coupled hold; zero on every other position-only leg)
            cmd.force, cmd.force_axes = rc.force, self._no_axes
        cmd.frame = rc.frame
        if self._shifted:  # the set-point of this tool's end effector
            cmd.pos = cmd.pos - self._set_point_shift
        cmd.quat = rc.quat
        cmd.stiffness_factor = self._k
        tau = self.law.torques(data, cmd, self.contact_force(world), self.touching(world), self.law_dt)
        # safety
        measured = math.sqrt(applied[0] * applied[0] + applied[1] * applied[1] + applied[2] * applied[2])
        self.log.peak_force_n = max(self.log.peak_force_n, measured)
        values = tau.tolist()
        finite = all(map(math.isfinite, values))
        if not finite:
            self.stop(world, "non-finite joint torque")
        elif measured > p.force_ceiling_n:
            self.stop(world, f"force ceiling: {measured:.1f} N > {p.force_ceiling_n:g} N")
        elif any(abs(v) >= lim for v, lim in zip(values, self._torque_limits)):
            if self._saturated_since is None:
                self._saturated_since = world.time
            elif world.time - self._saturated_since > p.torque_limit_s:
                self.stop(world, f"joint torque limit for more than {p.torque_limit_s:g} s")
        else:
            self._saturated_since = None
        if self.runner.done and not self.done:
            self.done, self.outcome = True, "completed"
            self.reason = "the last state exited by its condition" if all(
                h[1] != "timeout" for h in self.runner.history) else "finished, a state timed out"
        self.last = {"state": rc.state, "leg": rc.leg, "cycle": rc.cycle, "force": cmd.force,
                     "contact": contact.copy()}
        return (tau if finite else np.where(np.isfinite(tau), tau, 0.0)), self._phase_of_rc
