"""Executing an FSM spec (Pais et al., Alg. 3), with no simulator: observation in, command out.

:class:`SkillRunner` holds the spec's models as arrays and, at every control step, turns the
robot's and objects' poses into the hybrid controller's set-point (:class:`Command`, the
fields of eq. 7), following only the formulas written in the spec (``docs/fsm.md``): a runtime
in another language does exactly this. Frames: the observation and the command are in the
base frame; the models work in the state's frame (position, force) and the leg's orientation
frame (orientation). Units: m, s, N, rad; quaternions ``(w, x, y, z)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping

import math

import numpy as np

from lfdpipe.config import AXES
from lfdpipe.fsm import spec as S
from lfdpipe.models.gmr import GmrEvaluator
from lfdpipe.models.seds import SEDS
from lfdpipe.rotations import (
    QUAT_IDENTITY,
    matrix_apply,
    matrix_apply_transposed,
    quat_angle,
    quat_inverse,
    quat_multiply,
    quat_normalized,
    quat_shortest_arc,
    quat_to_matrix,
    quat_to_rotvec,
    quat_twist_about_z,
    rotvec_to_quat,
    tool_axis,
)

PASSIVE_LAWS = ("hold", "hybrid")  # SkillRunner(passive_law=...): how a coupled state of a passive arm is run
SETTLE_AFTER_S = 0.2  # a leg may end by settling only after this long (its start can be at rest)
CYCLE_LEAD_S = 0.1  # a periodic state's phase leads the tool by at most what the cycle travels in this long


def cycle_lead_m(c: S.LimitCycle, rotational_stiffness: float = math.inf) -> float:
    """How far a periodic state's phase may lead the tool point along the circle, m (before the ``max_lead_m``
    cap): at least what the cycle travels in ``CYCLE_LEAD_S`` (``CYCLE_LEAD_S · |ω| · r*``), and at least the
    lead at which the impedance supplies the demonstrations' tangential drag at the tool point,
    ``tangential_force_n · (1 / stiffness[1] + |tcp|² / rotational_stiffness)``: the tangential spring (N/m) in
    series with the orientation spring (N·m/rad) seen through the tool's lever (the tool point's offset, m; its
    whole length, as for a tool tilted in the radial plane). A spec without the drag (``None``: files written
    before it, or ``[cycle] fit_lead`` off) or without a tangential spring: the travel alone, the behaviour
    before the drag was learned."""
    travel = CYCLE_LEAD_S * abs(c.omega_rad_s) * c.radius_m
    k_t = float(c.stiffness[1])
    if c.tangential_force_n is None or not k_t > 0:
        return travel
    lever2 = sum(float(v) * float(v) for v in c.tcp_m)
    compliance = 1.0 / k_t + (lever2 / rotational_stiffness if lever2 > 0 else 0.0)
    return max(travel, float(c.tangential_force_n) * compliance)


@dataclass(frozen=True)
class Observation:
    """What the runtime reads at one step, base frame.

    Attributes
    ----------
    ee_pos : ndarray, shape (3,), m
    ee_quat : ndarray, shape (4,), (w, x, y, z)
    objects : mapping name → (position (3,) m, quaternion (4,))
        The pose of every object frame the spec names.
    forces : mapping arm name → ndarray, shape (3,), N
        The force *sensed* on another arm's end effector (what its wrist sensor reads: the force the
        environment exerts on its tool), base frame: the input of a coupling (:class:`ArmCoupling`)
        whose active arm that is. Empty for a single arm.
    """

    ee_pos: np.ndarray
    ee_quat: np.ndarray
    objects: Mapping[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)
    forces: Mapping[str, np.ndarray] = field(default_factory=dict)


@dataclass(frozen=True)
class Command:
    """The controller's set-point for one step (eq. 7), base frame unless named otherwise.

    Attributes
    ----------
    frame : ndarray, shape (3, 3)
        Task frame: columns are the state frame's axes in base.
    origin : ndarray, shape (3,)
        The state frame's origin in base, m (with ``frame``, where the state's frame is now).
    pos, vel : ndarray, shape (3,)
        Desired position (m) and velocity (m/s).
    quat : ndarray, shape (4,)
        Desired orientation.
    stiffness : ndarray, shape (3,)
        K per task axis, N/m (``base · factor``).
    stiffness_factor : ndarray, shape (3,)
        The factor from λ(x), dimensionless.
    force : ndarray, shape (3,)
        Force the EE applies to the environment along the task axes, N (0 off the force axes).
    force_axes : ndarray of bool, shape (3,)
    state, leg, cycle : int
        Where the machine is (``state == -1`` once the task is done).
    """

    frame: np.ndarray
    origin: np.ndarray
    pos: np.ndarray
    vel: np.ndarray
    quat: np.ndarray
    stiffness: np.ndarray
    stiffness_factor: np.ndarray
    force: np.ndarray
    force_axes: np.ndarray
    state: int
    leg: int
    cycle: int


def _evaluator(g: S.Gmm) -> GmrEvaluator:
    """The spec's GMR of ``g`` (inputs, then outputs), precomputed (equal to ``models.gmr.gmr``)."""
    n_in = len(g.inputs)
    return GmrEvaluator(g.priors, g.means, g.covariances, list(range(n_in)), list(range(n_in, n_in + len(g.outputs))))


def _ds(model: SEDS) -> GmrEvaluator:
    """A fitted DS's ``predict`` for one query, precomputed."""
    d = model.n_features_in_
    return GmrEvaluator.linear(model.priors_, model.means_[:, :d], model.covariances_[:, :d, :d], model.A_, model.b_)


def _constant(a, dtype=float) -> np.ndarray:
    """A read-only array (shared by every :class:`Command` of a leg, so nobody may write it)."""
    out = np.array(a, dtype=dtype)
    out.setflags(write=False)
    return out


@dataclass
class _Leg:
    """A leg's models and everything about it that does not change while it runs."""

    spec: S.Leg
    position: GmrEvaluator      # f_x (the position DS)
    orientation: GmrEvaluator   # f_r (the orientation DS)
    coupling: GmrEvaluator      # Ψ
    q_star: tuple               # the attractor's orientation (w, x, y, z), unit
    q_star_inv: tuple
    psi0: np.ndarray
    force_axes: np.ndarray      # bool (3,): the state's force variables, if the leg is force-controlled
    held_axes: tuple            # per axis: the position DS's attractor coordinate on a force axis, else None
    x_star_list: list           # the position DS's attractor, m
    target: tuple               # the leg's attractor position (exit check), m
    tolerance: tuple            # per axis, m


@dataclass(frozen=True)
class ArmCoupling:
    """A passive-arm state's coupling (:class:`~lfdpipe.fsm.spec.PassiveCoupling`) as the runtime evaluates it.

    At a step in ``state``, with ``R_c`` the coupling frame's rotation (columns: its axes in base) and
    ``F_A`` the force sensed on arm ``active`` (base, N): ``F_P = R_c E[F_P | R_cᵀ F_A]`` (base, N, the force
    the passive arm applies) and ``λ_P = E[λ_P | R_cᵀ F_A]`` (per axis of the coupling frame).
    """

    state: int
    active: str
    frame: str
    force: GmrEvaluator      # F_A (3,) N → F_P (3,) N, coupling frame
    stiffness: GmrEvaluator  # F_A (3,) N → λ_P (3,), coupling frame

    @classmethod
    def from_spec(cls, c: S.PassiveCoupling) -> ArmCoupling:
        return cls(int(c.state), c.active, c.frame, _evaluator(c.force), _evaluator(c.stiffness))


@dataclass(frozen=True)
class ArmCycle:
    """A periodic state (:class:`~lfdpipe.fsm.spec.LimitCycle`) as the runtime evaluates it (:meth:`SkillRunner.command`)."""

    spec: S.LimitCycle
    tcp: tuple        # the tool point in the EE frame, m
    q_rel: tuple      # EE orientation in the co-rotating frame (w, x, y, z)
    free_twist: bool  # only the direction of the tool axis of q_rel is prescribed (LimitCycle.free_twist)
    axis: tuple       # the tool axis, unit, EE frame (lfdpipe.rotations.tool_axis)

    @classmethod
    def from_spec(cls, c: S.LimitCycle) -> ArmCycle:
        return cls(c, tuple(float(v) for v in c.tcp_m), quat_normalized(c.quaternion), bool(c.free_twist),
                   tuple(float(v) for v in tool_axis(c.tcp_m)))


def _leg_models(st: S.State, leg: S.Leg) -> _Leg:
    coupling = _evaluator(leg.motion.coupling)
    q_star = quat_normalized(leg.attractor.quaternion)
    force_axes = _constant([getattr(st.variables, a) == "force" for a in AXES], bool) & leg.force_control
    force_axes.setflags(write=False)
    x_star = [float(c) for c in leg.motion.position.attractor]
    return _Leg(leg, _ds(leg.motion.position.to_model()), _ds(leg.motion.orientation.to_model()), coupling,
                q_star, quat_inverse(q_star), coupling(np.zeros(1)), force_axes,
                tuple(c if f else None for c, f in zip(x_star, force_axes.tolist())), x_star,
                tuple(float(c) for c in leg.attractor.position), tuple(float(c) for c in leg.tolerance_m))


class SkillRunner:
    """Step through an FSM spec: :meth:`command` per control step; :attr:`done` at the end.

    Parameters
    ----------
    spec : FsmSpec
    dt : float
        Control period, s (the step of the DS integration and of the timeouts).
    max_lead_m : float
        How far the desired position may run ahead of the measured one, m.
    max_lead_rad : float
        How far the desired orientation may run ahead of the measured one, rad.
    couplings : sequence of PassiveCoupling, optional
        This arm's couplings to an active arm (those of an :class:`~lfdpipe.fsm.spec.ArmsSpec` whose
        ``passive`` is this arm; at most one per state). While the machine is in a coupled state, the
        command's force is ``E[F_P | F_A]`` of the active arm's force in ``Observation.forces`` (its
        components along the state's force axes, on a force-controlled leg) and its stiffness factor is
        ``E[λ_P | F_A]`` mapped by the state's ``stiffness.map``, in place of the state's own force
        profiles and λ model. The factor per coupling axis becomes one per axis of the state's frame
        through the squared direction cosines (``factor_i = Σ_j M_ij² factor_j``, ``M = R_fᵀ R_c``: the
        diagonal of the stiffness matrix rotated into the state's frame; ``M = I`` when the frames agree).

    passive_law : {"hold", "hybrid"}
        How a coupled state is run. ``"hold"`` (the HRI paper's passive arm, ``τ = Jᵀ·RF·(λK(x − x_d) + F)``):
        every axis an impedance about the pose the arm had when it began to hold in the state (:attr:`holding`;
        its motion is insignificant), stiffness factor ``E[λ_P | F_A]`` and feed-forward force ``E[F_P | F_A]`` on
        every axis, no force loop; before it holds, the state's own motion.
        ``"hybrid"``: the state as the segmenter made it (its DS on position axes, the coupling's force on its
        force axes under the executor's force loop).

    cycles : sequence of LimitCycle, optional
        This arm's periodic states (those of an :class:`~lfdpipe.fsm.spec.ArmsSpec` whose ``arm`` is this arm;
        at most one per state). In such a state the limit cycle replaces the state's motion, force and exit
        (:meth:`_cycle_command`).

    The desired position is integrated on the leg's position DS from its own previous value
    (started at the measured position when a leg begins), so the impedance spring builds up
    against friction and contact; the lead over the measured position is capped at
    ``max_lead_m``, which keeps the DS's robustness to perturbations (a held arm is not
    pulled towards a far-away set-point). The desired orientation runs on its DS in the same
    way (coupled to the desired position), capped at ``max_lead_rad``. The exit checks use the
    measured pose.
    """

    def __init__(self, spec: S.FsmSpec, dt: float, max_lead_m: float = 0.05, max_lead_rad: float = 0.3,
                 couplings=(), cycles=(), passive_law: str = "hold"):
        self.spec = spec
        self._axial = tuple(f.name for f in spec.frames if f.kind == "axial")
        #: per ``axial`` frame, ``Rz(−τ₀)`` as ``(w, x, y, z)``: τ₀ its observed twist about z at the first command
        #: (:func:`lfdpipe.rotations.without_initial_twist`, which ingest applied to the demonstrations)
        self.axial_untwist: dict[str, tuple[float, float, float, float]] = {}
        self.cycles: dict[int, ArmCycle] = {}
        for c in cycles:
            if not 0 <= int(c.state) < len(spec.states) or int(c.state) in self.cycles:
                raise ValueError(f"cycle of state {c.state}: the spec has {len(spec.states)} states, one cycle each")
            self.cycles[int(c.state)] = ArmCycle.from_spec(c)
        self.swept_rad = 0.0          # angle the tool point swept about the cycle's axis in the current state
        self._theta: float | None = None
        self._cycle_phase: float | None = None  # θ_d of the current periodic state, rad
        self._cycle_stage = 0  # of the current periodic state: 0 entry, 1 descent, 2 the press
        self._cycle_pressed = False  # the press has run (the tool touched) in the current periodic state
        #: a periodic state's press may begin (its ``after_arm`` reached ``after_state``); set by a runtime of
        #: several arms every tick, True for an arm alone
        self.press_released = True
        #: the current state may not end (its legs hold at their attractor, its timeout waits): set by a runtime
        #: of several arms while another arm's periodic state needs this one (``after_arm``); False alone
        self.exit_held = False
        #: the current state ends at this command (exit ``"released"``): set by a runtime of several arms once the
        #: periodic state that held this one (``after_arm``) has ended, or the grasp a reach went for has closed;
        #: False alone
        self.released = False
        #: the current leg may end by settling (its DS slow at the measured point) besides reaching its attractor:
        #: cleared by a runtime of several arms for a reach that must arrive (a passive arm's reach to its grasp; far
        #: outside the demonstrations' starts, where they began at rest, the DS is slow too); True alone
        self.may_settle = True
        if passive_law not in PASSIVE_LAWS:
            raise ValueError(f"passive_law {passive_law!r}: expected one of {PASSIVE_LAWS}")
        self.passive_law = passive_law
        #: the arm holds the object (its gripper closed): set by a runtime that knows (the two-arm executor), True
        #: otherwise. Under ``passive_law = "hold"`` a coupled state runs its motion until then, and holds after
        self.holding = True
        self._hold_pose: tuple[list, tuple] | None = None  # (position m, quaternion) where it began to hold in a coupled state
        self.couplings: dict[int, ArmCoupling] = {}
        for c in couplings:
            if not 0 <= int(c.state) < len(spec.states):
                raise ValueError(f"coupling of state {c.state}: the spec has {len(spec.states)} states")
            if int(c.state) in self.couplings:
                raise ValueError(f"two couplings of state {c.state}")
            self.couplings[int(c.state)] = ArmCoupling.from_spec(c)
        self.dt = float(dt)
        self.max_lead_m = float(max_lead_m)
        self.max_lead_rad = float(max_lead_rad)
        self._xd: np.ndarray | None = None
        self._rdes: np.ndarray | None = None
        self._legs = [[_leg_models(st, leg) for leg in st.legs] for st in spec.states]
        self._stiffness = [_evaluator(st.stiffness.model) for st in spec.states]
        self._force = [[(AXES.index(fp.axis), _evaluator(fp.model)) for fp in st.force] for st in spec.states]
        self._base_stiffness = [_constant(st.stiffness.base) for st in spec.states]
        self.state, self.leg, self.cycle = 0, 0, 0
        self.time_in_state = self.time_in_leg = 0.0
        self.history: list[tuple[int, str]] = []  # (state, "attractor" | "passes" | "timeout") per exit

    @property
    def done(self) -> bool:
        return self.state < 0

    def _frame_pose(self, name: str, obs: Observation) -> tuple[list, tuple]:
        """Origin ``[x, y, z]`` and orientation ``(w, x, y, z)`` (normalised) of frame ``name`` in base; of an
        ``axial`` frame (:class:`~lfdpipe.fsm.spec.Frame`) the observed one without the twist about its z it had at
        the first command (:attr:`axial_untwist`)."""
        if name == "base":
            return [0.0, 0.0, 0.0], QUAT_IDENTITY
        if name == "tool":
            return [0.0, 0.0, 0.0], quat_normalized(obs.ee_quat)
        if name not in obs.objects:
            raise KeyError(f"observation has no pose of frame {name!r} (needed by state {self.state})")
        pos, quat = obs.objects[name]
        untwist = self.axial_untwist.get(name)
        if untwist is not None:  # a symmetric object's placed yaw means nothing: removed, as at ingest
            return np.asarray(pos, dtype=float).tolist(), quat_multiply(quat_normalized(quat), untwist)
        return np.asarray(pos, dtype=float).tolist(), quat_normalized(quat)

    def _latch_axial(self, obs: Observation) -> None:
        """Record ``Rz(−τ₀)`` of every ``axial`` frame observed for the first time (see :attr:`axial_untwist`)."""
        for name in self._axial:
            if name not in self.axial_untwist and name in obs.objects:
                half = -0.5 * quat_twist_about_z(quat_normalized(obs.objects[name][1]))
                self.axial_untwist[name] = (math.cos(half), 0.0, 0.0, math.sin(half))

    def command(self, obs: Observation) -> Command:
        """The set-point for this step; advances legs, cycles and states (see ``docs/fsm.md``).

        Runs 100 times a second for every simulated replay: 3-vectors are plain floats and
        rotations single quaternions ``(w, x, y, z)`` (the hot-path helpers of
        :mod:`lfdpipe.rotations`; a scipy ``Rotation`` per operation cost most of a replay); only
        the :class:`Command` holds arrays.
        """
        if self.done:
            raise RuntimeError("the task is done")
        if len(self.axial_untwist) < len(self._axial):
            self._latch_axial(obs)
        st = self.spec.states[self.state]
        cyc = self.cycles.get(self.state)
        if cyc is not None:
            return self._cycle_command(cyc, st, obs)
        coupling = self.couplings.get(self.state)
        if coupling is not None and self.passive_law == "hold" and self.holding:
            return self._hold_command(coupling, st, obs)
        leg = self._legs[self.state][self.leg]
        p_f, q_f = self._frame_pose(st.frame, obs)
        q_o = q_f if leg.spec.orientation_frame == st.frame else self._frame_pose(leg.spec.orientation_frame, obs)[1]
        q_ee = quat_normalized(obs.ee_quat)
        frame = quat_to_matrix(q_f)  # R_f by rows; its columns are the state frame's axes in base
        ex, ey, ez = np.asarray(obs.ee_pos, dtype=float).tolist()
        x = matrix_apply_transposed(frame, (ex - p_f[0], ey - p_f[1], ez - p_f[2]))
        m = leg.spec.motion
        force_axes = leg.force_axes
        held = leg.held_axes  # per axis: the attractor's coordinate on a force axis, else None
        dt = self.dt

        def on_position_axes(p):
            # a force axis is no state of the motion: the force, not the DS, sets it, so the DS is
            # evaluated as if that coordinate were at the attractor's (else, held off its
            # demonstrated height by a different contact, the DS would never converge)
            return [c if h is None else h for c, h in zip(p, held)]

        xdot = leg.position(on_position_axes(x)).tolist()
        # the desired position runs on the DS by itself (so that the impedance spring builds up
        # against friction and contact), from the measured position at the leg's start, and never
        # leads the measured position by more than max_lead_m
        xd_prev = x if self._xd is None else self._xd
        xd_dot = leg.position(on_position_axes(xd_prev)).tolist()
        xd = [c + v * dt for c, v in zip(xd_prev, xd_dot)]
        lead = [a - b for a, b in zip(xd, x)]
        n = math.sqrt(lead[0] * lead[0] + lead[1] * lead[1] + lead[2] * lead[2])
        if n > self.max_lead_m:
            s = self.max_lead_m / n
            xd = [a + b * s for a, b in zip(x, lead)]
        self._xd = xd
        q_rel = quat_multiply(quat_inverse(q_o), q_ee)
        twist = QUAT_IDENTITY
        if leg.spec.free_twist:  # keep the current twist about the tool axis; the DS sees none
            twist = rotvec_to_quat((0.0, 0.0, quat_twist_about_z(quat_multiply(leg.q_star_inv, q_rel))))
            q_rel = quat_multiply(q_rel, quat_inverse(twist))
        r = quat_to_rotvec(quat_multiply(leg.q_star_inv, q_rel))
        # the desired orientation also runs on its DS by itself (coupled to the desired position),
        # leading the measured one by at most max_lead_rad
        rdes_prev = r if self._rdes is None else self._rdes
        d = [a - b for a, b in zip(on_position_axes(xd), leg.x_star_list)]
        gamma_d = math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
        r_d = (leg.coupling(np.array([m.beta * gamma_d])) - leg.psi0).tolist()
        f_r = leg.orientation([a - b for a, b in zip(rdes_prev, r_d)]).tolist()
        rdes = [a + m.alpha * v * dt for a, v in zip(rdes_prev, f_r)]
        q_r = rotvec_to_quat(r)
        ahead = quat_multiply(quat_inverse(q_r), rotvec_to_quat(rdes))
        angle = quat_angle(ahead)
        if angle > self.max_lead_rad:
            capped = [c * self.max_lead_rad / angle for c in quat_to_rotvec(ahead)]
            rdes = list(quat_to_rotvec(quat_multiply(q_r, rotvec_to_quat(capped))))
        self._rdes = rdes
        q_next = quat_multiply(quat_multiply(quat_multiply(q_o, leg.q_star), rotvec_to_quat(rdes)), twist)

        x_arr = np.array(x)
        force = np.zeros(3)
        if leg.spec.force_control:
            for axis, profile in self._force[self.state]:
                force[axis] = float(profile(x_arr)[0])
        mp = st.stiffness.map
        if coupling is None:
            lam = self._stiffness[self.state](x_arr)
            factor = np.minimum(np.maximum(mp.offset + mp.gain * lam, mp.min), mp.max)
        else:
            force, factor = self._coupled(coupling, obs, frame, leg, mp)
        # along a force axis the DS's velocity is no reference: damping towards it would fight the force
        vel_task = [0.0 if h is not None else v for v, h in zip(xd_dot, held)]
        pos = matrix_apply(frame, xd)
        cmd = Command(frame=np.array(frame), origin=np.array(p_f),
                      pos=np.array([p_f[0] + pos[0], p_f[1] + pos[1], p_f[2] + pos[2]]),
                      vel=np.array(matrix_apply(frame, vel_task)), quat=np.array(q_next),
                      stiffness=self._base_stiffness[self.state] * factor, stiffness_factor=factor, force=force,
                      force_axes=force_axes, state=self.state, leg=self.leg, cycle=self.cycle)

        # leg done: attractor reached on the position axes and in orientation, or the DS settled
        within = all(h is not None or abs(c - t) < tol for c, t, tol, h in zip(x, leg.target, leg.tolerance, held))
        reached = within and math.sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2]) < leg.spec.tolerance_rad
        self.time_in_state += dt
        self.time_in_leg += dt
        settled = (self.may_settle and self.time_in_leg >= SETTLE_AFTER_S
                   and math.sqrt(sum(v * v for v, h in zip(xdot, held) if h is None)) < leg.spec.settle_speed)
        if self.exit_held:  # another arm needs this state to go on (a runtime of several arms sets it)
            return cmd
        if self.released:
            self._exit("released")
        elif reached or settled:
            self._next_leg(st)
        elif self.time_in_state >= st.exit.timeout_s:
            self._exit("timeout")
        return cmd

    def _cycle_command(self, c: ArmCycle, st: S.State, obs: Observation) -> Command:
        """The command of a periodic state (:class:`~lfdpipe.fsm.spec.LimitCycle`).

        The tool point ``p = x_EE + R_EE tcp`` in the object's frame, (r, θ, z) about its z axis. The desired
        point runs on the cycle from its own previous value, in cylindrical coordinates: r_d += −k_r (r_d − r*) dt,
        θ_d += ω dt, z_d += −k_z (z_d − z*) dt; when the state begins or the executor restarts the motion (before
        the tool touches along the force axis) r_d and z_d start again from the measured point and θ_d holds
        (the tool descends to the cycle's height and the executor searches the wall along the radius), and once
        the press has run the phase moves on through a lost contact; its lead over the measured point capped at ``max_lead_m`` along
        the circle (and by :func:`cycle_lead_m`: what the cycle travels in ``CYCLE_LEAD_S``, or more where the
        demonstrated drag needs more through the impedance at the tool point) and radially/axially. The task frame is the co-rotating frame at the measured θ (x radial
        outwards: force ``force_n`` on a force axis; y tangential, z axial: impedance ``stiffness``). The desired
        orientation is ``q_obj ⊗ Rz(θ) ⊗ q_rel`` (at the tool's angle), its lead over the measured one capped at ``max_lead_rad``; the
        EE set-point is the desired point moved back by the tool: ``x_d = p_d − R(q_d) tcp``. The state ends
        when the measured θ has swept ``rounds`` turns in the cycle's direction (counted where the tool point is at
        least half the cycle's radius from the axis), or by its timeout.
        """
        cs = c.spec
        p_o, q_o = self._frame_pose(cs.frame, obs)
        ro = quat_to_matrix(q_o)
        q_ee = quat_normalized(obs.ee_quat)
        off = matrix_apply(quat_to_matrix(q_ee), c.tcp)
        tip = [float(e) + o for e, o in zip(np.asarray(obs.ee_pos, dtype=float).tolist(), off)]
        lx, ly, lz = matrix_apply_transposed(ro, (tip[0] - p_o[0], tip[1] - p_o[1], tip[2] - p_o[2]))
        r, th = math.hypot(lx, ly), math.atan2(ly, lx)
        if self._theta is not None and r > 0.5 * cs.radius_m:  # near the axis the angle means nothing
            self.swept_rad += (th - self._theta + math.pi) % (2 * math.pi) - math.pi
        self._theta = th
        dt = self.dt
        if self._cycle_phase is None:  # the state begins: the cycle's phase starts at the tool's angle
            self._cycle_phase = th
        if self._cycle_stage < 2:  # the entry (0) and the descent (1): position only, the phase held
            return self._cycle_entry(c, st, obs, p_o, q_o, ro, q_ee, r, lz)
        if self._xd is None:  # started, or restarted by the executor (no contact): r, z from the tool; the phase
            rd, thd, zd = r, self._cycle_phase, lz  # holds until the first touch, then moves on through a lost one
            if self._cycle_pressed:
                thd += cs.omega_rad_s * dt
        else:
            rd, thd, zd = self._xd
            thd += cs.omega_rad_s * dt
            self._cycle_pressed = True
        rd += -cs.k_radial * (rd - cs.radius_m) * dt
        zd += -cs.k_axial * (zd - cs.height_m) * dt
        lead = self.max_lead_m
        ahead = min(lead, cycle_lead_m(cs, float(st.stiffness.rotational) or math.inf)) / max(r, 1e-3)  # rad
        thd = th + max(-ahead, min(ahead, thd - th))
        rd = r + max(-lead, min(lead, rd - r))
        zd = lz + max(-lead, min(lead, zd - lz))
        self._xd = [rd, thd, zd]
        self._cycle_phase = thd
        cos_d, sin_d = math.cos(thd), math.sin(thd)
        tip_d = matrix_apply(ro, (rd * cos_d, rd * sin_d, zd))
        # the desired orientation: the demonstrations' orientation in the frame co-rotating at the tool's θ (at the
        # phase θ_d the turn of a long tool would drag the tool point along by its orientation)
        pos, q_d, back = self._cycle_flange(c, p_o, q_o, q_ee, th, tip_d)
        # the co-rotating task frame at the measured angle (rows: base components; columns: e_r, e_t, e_z)
        e_r = matrix_apply(ro, (math.cos(th), math.sin(th), 0.0))
        e_t = matrix_apply(ro, (-math.sin(th), math.cos(th), 0.0))
        e_z = matrix_apply(ro, (0.0, 0.0, 1.0))
        frame = np.column_stack([e_r, e_t, e_z])
        # the cycle's velocity at the desired point (tangential r ω, axial), and the flange's from the turning tool
        v_tan, v_ax = rd * cs.omega_rad_s, -cs.k_axial * (zd - cs.height_m)
        w = [cs.omega_rad_s * v for v in e_z]
        lever = [-v for v in back]                                         # flange minus tip, base
        spin = [w[1] * lever[2] - w[2] * lever[1], w[2] * lever[0] - w[0] * lever[2], w[0] * lever[1] - w[1] * lever[0]]
        vel = [v_tan * a + v_ax * b + s_ for a, b, s_ in zip(e_t, e_z, spin)]
        v_task = list(matrix_apply_transposed(frame, vel))
        v_task[0] = 0.0                                                    # no velocity reference on the force axis
        force_axes = np.array([True, False, False])
        cmd = Command(frame=frame, origin=np.array(p_o), pos=np.array(pos), vel=frame @ np.array(v_task),
                      quat=np.array(q_d), stiffness=np.asarray(cs.stiffness, dtype=float), stiffness_factor=np.ones(3),
                      force=np.array([cs.force_n, 0.0, 0.0]), force_axes=force_axes, state=self.state, leg=2, cycle=0)
        self.time_in_state += dt
        self.time_in_leg += dt
        if self.swept_rad * math.copysign(1.0, cs.omega_rad_s) >= 2 * math.pi * cs.rounds:
            self._exit("passes")
        elif self.time_in_state >= cs.timeout_s:
            self._exit("timeout")
        return cmd

    def _cycle_flange(self, c: ArmCycle, p_o, q_o, q_ee, angle_rad: float, tip_d):
        """Where the flange goes for the tool point at ``tip_d`` (m, base frame), held with the demonstrations'
        orientation ``c.q_rel`` in the frame co-rotating at ``angle_rad`` (rad, about the object's z axis), the
        orientation's lead over the measured ``q_ee`` capped at ``max_lead_rad``: ``(pos, q_d, back)``, the
        flange position (m, base), its orientation ``(w, x, y, z)`` and the tool point's offset from the flange
        (m, base)."""
        q_d = quat_multiply(quat_multiply(q_o, rotvec_to_quat((0.0, 0.0, angle_rad))), c.q_rel)
        if c.free_twist:  # the tool axis where the demonstrations held it, the twist about it as it is
            a_ee = matrix_apply(quat_to_matrix(q_ee), c.axis)
            a_d = matrix_apply(quat_to_matrix(q_d), c.axis)
            q_d = quat_multiply(quat_shortest_arc(a_ee, a_d), q_ee)
        ahead = quat_multiply(quat_inverse(q_ee), q_d)
        angle = quat_angle(ahead)
        if angle > self.max_lead_rad:
            q_d = quat_multiply(q_ee, rotvec_to_quat([v * self.max_lead_rad / angle for v in quat_to_rotvec(ahead)]))
        back = matrix_apply(quat_to_matrix(q_d), c.tcp)
        return [p_o[i] + tip_d[i] - back[i] for i in range(3)], q_d, back

    ENTRY_TOLERANCE_M = 0.01  # the entry point, and the cycle's height, count as reached within this

    def _cycle_entry(self, c: ArmCycle, st: S.State, obs: Observation, p_o, q_o, ro, q_ee, r: float,
                     lz: float) -> Command:
        """The entry of a periodic state: the tool point to (``entry_radius_m``, θ_d, ``entry_height_m``), then
        down to ``height_m``, by the cycle's first-order law on r and z integrated from the desired point's previous
        value (from the measured one when a stage begins; its lead capped at ``max_lead_m``), the law's velocity the
        command's velocity reference, at the held phase θ_d, with the cycle's orientation; no force axis. Leg 0 and 1
        of the command (the executor searches the wall anew at leg 2, the press). (A desired point put a fixed
        0.1 s of the law ahead of the measured one, with no velocity reference, led by the whole 5 cm cap from
        16 cm up: the spoon came down at 0.6 m/s and struck the bowl's bottom at 37 N.)"""
        cs = c.spec
        r_t, z_t = (cs.entry_radius_m, cs.entry_height_m) if self._cycle_stage == 0 else (cs.entry_radius_m, cs.height_m)
        dt, lead, thd = self.dt, self.max_lead_m, self._cycle_phase
        rd, zd = (r, lz) if self._xd is None else (self._xd[0], self._xd[2])
        rd += -cs.k_radial * (rd - r_t) * dt
        zd += -cs.k_axial * (zd - z_t) * dt
        rd = r + max(-lead, min(lead, rd - r))
        zd = lz + max(-lead, min(lead, zd - lz))
        self._xd = [rd, thd, zd]
        v_r, v_z = -cs.k_radial * (rd - r_t), -cs.k_axial * (zd - z_t)
        cos_d, sin_d = math.cos(thd), math.sin(thd)
        tip_d = matrix_apply(ro, (rd * cos_d, rd * sin_d, zd))
        pos, q_d, _ = self._cycle_flange(c, p_o, q_o, q_ee, thd, tip_d)
        e_r = matrix_apply(ro, (cos_d, sin_d, 0.0))
        e_t = matrix_apply(ro, (-sin_d, cos_d, 0.0))
        e_z = matrix_apply(ro, (0.0, 0.0, 1.0))
        frame = np.column_stack([e_r, e_t, e_z])
        vel = [v_r * a + v_z * b for a, b in zip(e_r, e_z)]
        cmd = Command(frame=frame, origin=np.array(p_o), pos=np.array(pos), vel=np.array(vel), quat=np.array(q_d),
                      stiffness=np.asarray(cs.stiffness, dtype=float), stiffness_factor=np.ones(3), force=np.zeros(3),
                      force_axes=np.zeros(3, dtype=bool), state=self.state, leg=self._cycle_stage, cycle=0)
        self.time_in_state += dt
        if (abs(r - r_t) < self.ENTRY_TOLERANCE_M and abs(lz - z_t) < self.ENTRY_TOLERANCE_M
                and (self._cycle_stage == 0 or self.press_released)):
            self._cycle_stage += 1
            self._xd = None
        if self.time_in_state >= cs.timeout_s:
            self._exit("timeout")
        return cmd

    def _hold_command(self, c: ArmCoupling, st: S.State, obs: Observation) -> Command:
        """A coupled state by the HRI paper's passive law (``passive_law = "hold"``): the pose where the arm began to
        hold in the state (its first command while :attr:`holding`) held on every axis with the stiffness factor ``E[λ_P | F_A]`` (per axis of the state's frame) and the
        feed-forward force ``E[F_P | F_A]`` on every axis; no force axis. The state ends when released (the
        periodic state it served has ended), else by its timeout (never while ``exit_held``)."""
        p_f, q_f = self._frame_pose(st.frame, obs)
        frame = quat_to_matrix(q_f)
        if self._hold_pose is None:
            self._hold_pose = (np.asarray(obs.ee_pos, dtype=float).tolist(), quat_normalized(obs.ee_quat))
        f_p, factor = self._coupled(c, obs, frame, None, st.stiffness.map)
        cmd = Command(frame=np.array(frame), origin=np.array(p_f), pos=np.array(self._hold_pose[0]), vel=np.zeros(3),
                      quat=np.array(self._hold_pose[1]), stiffness=self._base_stiffness[self.state] * factor,
                      stiffness_factor=factor, force=f_p, force_axes=np.zeros(3, dtype=bool), state=self.state,
                      leg=self.leg, cycle=self.cycle)
        self.time_in_state += self.dt
        self.time_in_leg += self.dt
        if self.exit_held:
            return cmd
        if self.released:
            self._exit("released")
        elif self.time_in_state >= st.exit.timeout_s:
            self._exit("timeout")
        return cmd

    def _coupled(self, c: ArmCoupling, obs: Observation, frame, leg: _Leg | None, mp) -> tuple[np.ndarray, np.ndarray]:
        """The coupled state's force (N, state frame: on the leg's force axes; with no leg, the hold law, on every
        axis) and stiffness factor (per state axis)."""
        if c.active not in obs.forces:
            raise KeyError(f"observation has no sensed force of arm {c.active!r} (the coupling of state {self.state})")
        rc = quat_to_matrix(self._frame_pose(c.frame, obs)[1])  # the coupling frame's rotation, by rows
        f_a = matrix_apply_transposed(rc, np.asarray(obs.forces[c.active], dtype=float).tolist())
        f_a_arr = np.array(f_a)
        f_p = matrix_apply(rc, c.force(f_a_arr).tolist())  # base
        force = np.zeros(3)
        if leg is None:
            force[:] = matrix_apply_transposed(frame, f_p)
        elif leg.spec.force_control:
            f_task = matrix_apply_transposed(frame, f_p)
            for i, on in enumerate(leg.force_axes.tolist()):
                if on:
                    force[i] = f_task[i]
        lam = c.stiffness(f_a_arr)
        f_c = np.minimum(np.maximum(mp.offset + mp.gain * lam, mp.min), mp.max)
        m = np.asarray(frame, dtype=float).T @ np.asarray(rc, dtype=float)  # R_fᵀ R_c
        return force, (m * m) @ f_c

    def restart_motion(self) -> None:
        """Restart the current leg's desired pose from the measured one at the next step.

        For an executor that held the leg's motion (e.g. until contact was made on a force
        axis): the desired pose then does not start a full lead ahead of the robot.
        """
        self._xd = self._rdes = None

    def _next_leg(self, st: S.State) -> None:
        self.leg += 1
        self.time_in_leg = 0.0
        self._xd = self._rdes = None
        if self.leg < len(st.legs):
            return
        self.leg, self.cycle = 0, self.cycle + 1
        if st.exit.kind == "attractor" or self.cycle >= st.exit.passes:
            self._exit(st.exit.kind)

    def _exit(self, how: str) -> None:
        self.history.append((self.state, how))
        target = next(t.target for t in self.spec.transitions if t.source == self.state)
        self.state = -1 if target is None else target
        self.leg, self.cycle, self.time_in_state, self.time_in_leg = 0, 0, 0.0, 0.0
        self._xd = self._rdes = None
        self._hold_pose = None
        self.released = False
        self.swept_rad, self._theta, self._cycle_phase, self._cycle_stage = 0.0, None, None, 0
        self._cycle_pressed = False
