"""A skill of several arms (``lfdpipe.fsm/3``, :class:`~lfdpipe.fsm.spec.ArmsSpec`) on both arms of the stirring world.

:class:`ArmsExecutor` is a :class:`~lfdpipe.sim.stirring.world.StirringController`: it runs one
:class:`ArmExecutor` per arm at once — a :class:`~lfdpipe.replay.executor.SpecExecutor` (the single-arm
Alg. 3 with the hybrid impedance law ``τ = Jᵀ·RF·(λK(x − x_d) + F)``, its contact logic and safety
checks) on that arm's joints and flange. What each arm reads is what a lab's executor reads:

- its own flange pose (site ``<side>_ee``, the pose the spec was learned on) and its wrist F/T (the
  world's load-compensated wrist force, :attr:`StirringWorld.sensed`, with white noise of
  ``ft_noise_n`` per axis);
- the tracked bowl (site ``bowl_frame``) for the frame ``bowl``, and the other arm's flange pose
  (site ``<other>_ee``, its pose topic) for the frame named after that arm;
- the other arm's sensed wrist force (``Observation.forces``), the input of a coupling.

**The coupling** (``couplings`` of the spec): while the passive arm is in a coupled state, its runtime
(:class:`~lfdpipe.fsm.runtime.SkillRunner`) commands ``E[F_P | F_A]`` of the active arm's force measured
at this runtime tick (100 Hz), expressed in the coupling frame, and the stiffness factor ``E[λ_P | F_A]``
mapped by the state's ``stiffness.map``, in place of the state's own force profiles and λ model. By the
HRI paper's passive law (``ArmsParams.passive_law = "hold"``): once the gripper is closed, the pose where it
closed held on every axis with that stiffness and that force as a feed-forward on every axis; before, the
state's motion. (``"hybrid"``: the force on the state's force axes under the force loop, the grasp counting
as their contact.)

**The grasp** (as the teacher makes it: the weld ``grasp`` switched on at the current relative pose,
:func:`~lfdpipe.sim.stirring.scene.activate_grasp`): the gripper closes once its grasp point (site
``<passive>_grip``, the tool calibration) has stayed within ``grasp_tolerance_m`` of the rim's grasp
circle, slower than ``grasp_speed_m_s``, for ``grasp_settle_s`` — the circle of the wall's mid-surface ``GRASP_DEPTH`` below the rim, in
the tracked bowl's frame (the bowl's geometry is the lab's CAD) — at any time before the passive arm
leaves its last coupled state (a spec without a coupling: its last state); it opens when the passive arm
leaves that state. A grasp never made is
recorded (``grasped = False``), not forced.

**Phase** given to the world (its process model counts coverage and bowl motion in ``stir``, relative to
the bowl's pose when ``stir`` begins): ``reach`` until the passive arm enters its first coupled state (where
the demonstrations began to hold the bowl while the other arm worked) or the active arm enters its periodic
state (a :class:`~lfdpipe.fsm.spec.LimitCycle`, the stir), whichever comes first (a spec without a coupling:
the cycle, or the grasp's closing), ``stir`` from then to the end of the run. The window is the same kind in every mode: the time the passive arm spends in its coupled state is
the state machine's (its exit), which differs between the modes, so a window ending with that state
would compare different spans; what the spoon does to the bowl after the passive arm let go counts too.
``retract`` is not used.

**Periodic states** (the spec's ``cycles``, :class:`~lfdpipe.fsm.spec.LimitCycle`): the arm's runtime runs the
limit cycle in that state. Its press begins only once the cycle's ``after_arm`` has entered ``after_state`` (the
holding arm's coupled state: the demonstrators held the bowl before they pressed on it) and, for the holding
arm, closed the gripper; that state of the other arm does not end while the cycle runs (``SkillRunner.exit_held``:
the hold lasts the stir, as in the demonstrations) and ends when it has (``SkillRunner.released``). The grasp
orders the holding arm's machine too (:meth:`ArmsExecutor._grasp_rules`).

**Modes** (the passive arm in its coupled states; everything else as the spec says):

- ``"coupled"``: the spec, with the coupling above;
- ``"stiff_hold"``: the passive arm holds the flange pose it had when it began to hold in the state (the gripper
  closed: before, the state's motion, as in every mode) with a stiff
  isotropic impedance ``stiff_hold_n_per_m``, no force;
- ``"fixed_impedance"``: it holds that pose with the constant impedance of the state's mean λ
  (``lambda_mean`` through ``stiffness.map`` times ``stiffness.base``, per axis of the state's frame),
  no force.

In both baselines the state machine still runs (its exits, the timeout), only the command changes.

Units: m, s, N, rad; frames: base (= world); quaternions ``(w, x, y, z)``.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from lfdpipe.fsm import spec as S
from lfdpipe.fsm.runtime import Observation
from lfdpipe.replay.executor import ExecutorParams, SpecExecutor

__all__ = ["ARMS_MODES", "ArmExecutor", "ArmsExecutor", "ArmsParams", "replay_arms", "run_budget_s"]

ARMS_MODES: tuple[str, ...] = ("coupled", "stiff_hold", "fixed_impedance")
_PHASES = {"reach": 0, "stir": 1}  # indices into lfdpipe.sim.stirring.world.STIR_PHASES


@dataclass(frozen=True)
class ArmsParams:
    """Parameters of :class:`ArmsExecutor` (none specific to a setup).

    Attributes
    ----------
    executor : ExecutorParams
        Every arm's single-arm executor parameters (rates, F/T noise, force loop, safety).
    grasp_tolerance_m : float
        The gripper closes when its grasp point is this close to the rim's grasp circle, m.
    grasp_settle_s : float
        ... and has stayed that close this long, s (the teacher settles 0.15 s before closing).
    grasp_speed_m_s : float
        ... moving slower than this all the while, m/s: the hand has arrived, not passing the rim on its way
        (a gripper closed in passing at 0.1 m/s dragged the bowl along the rest of the reach).
    passive_law : {"hold", "hybrid"}
        How mode ``coupled`` runs a coupled state (:class:`~lfdpipe.fsm.runtime.SkillRunner`): ``hold``, the HRI
        paper's passive arm (the pose where the gripper closed, ``E[λ_P | F_A]`` and ``E[F_P | F_A]`` on every
        axis: the baselines hold the same pose, only λ and F differ); ``hybrid``, the state as segmented.
    stiff_hold_n_per_m : float
        Translational stiffness of the ``stiff_hold`` baseline, N/m (isotropic; a position hold stiffer
        than any impedance the spec commands, ``stiffness.base`` × ``map.max`` = 1500 N/m on the
        stirring specs, and than the demonstrators' 600–1400 N/m).
    extra_time_s : float
        Simulated time allowed beyond the longest arm's sum of state timeouts, s.
    """

    executor: ExecutorParams = ExecutorParams()
    grasp_tolerance_m: float = 0.02
    grasp_settle_s: float = 0.15
    grasp_speed_m_s: float = 0.02
    passive_law: str = "hold"
    stiff_hold_n_per_m: float = 4000.0
    extra_time_s: float = 5.0


class ArmExecutor(SpecExecutor):
    """One arm of :class:`ArmsExecutor`: a :class:`SpecExecutor` on ``side``'s joints, flange and wrist sensor.

    Parameters
    ----------
    spec : FsmSpec
        The arm's skill (frames ``base``, ``bowl`` and the other arm's name).
    world : StirringWorld
    side : {"right", "left"}
    params : ArmsParams
    rng : numpy.random.Generator
        Its F/T noise (own and the other arm's reading).
    couplings : sequence of PassiveCoupling
        Its couplings (``passive == side``); run only in mode ``"coupled"``.
    cycles : sequence of LimitCycle
        Its periodic states (``arm == side``), in every mode.
    mode : str
        One of :data:`ARMS_MODES`.
    """

    def __init__(self, spec: S.FsmSpec, world, side: str, params: ArmsParams, rng: np.random.Generator,
                 couplings=(), mode: str = "coupled", cycles=()):
        from lfdpipe.sim.stirring.layout import other_side

        if mode not in ARMS_MODES:
            raise ValueError(f"mode must be one of {list(ARMS_MODES)}, got {mode!r}")
        arm = world.arms[side]
        self.side, self.other = side, other_side(side)
        self.mode = mode
        self.coupled_states = frozenset(int(c.state) for c in couplings)
        sites = {"bowl": "bowl_frame", self.other: f"{self.other}_ee"}
        super().__init__(spec, world, params.executor, rng, ee_site=f"{side}_ee", frame_sites=sites,
                         joints=(arm.qpos, arm.dof), couplings=couplings if mode == "coupled" else (),
                         cycles=cycles, passive_law=params.passive_law)
        self.arms_params = params
        self.grasped = False
        self._baseline_hold: tuple[int, np.ndarray, np.ndarray] | None = None  # (state, flange pos, quat) of a baseline hold

    def contact_force(self, world) -> np.ndarray:
        """The wrist sensor's force: the environment's force on the tool (load-compensated), base, N."""
        return world.sensed[self.side][:3]

    def touching(self, world) -> bool:
        f = self.contact_force(world)
        return self.grasped or math.sqrt(float(f @ f)) > self.params.contact_force_n

    def grasping(self, world) -> bool:
        return self.grasped

    def observe(self, world) -> Observation:
        """:meth:`SpecExecutor.observe` plus the other arm's sensed wrist force (base, N, with noise)."""
        obs = super().observe(world)
        sensed = world.sensed[self.other][:3] + self.rng.normal(0.0, self.params.ft_noise_n, 3)
        return dataclasses.replace(obs, forces={self.other: sensed})

    def next_command(self, world, obs: Observation):
        rc = self.runner.command(obs)
        if self.mode == "coupled" or rc.state not in self.coupled_states or not self.grasped:
            self._baseline_hold = None
            return rc
        if self._baseline_hold is None or self._baseline_hold[0] != rc.state:  # where it began to hold in the state
            self._baseline_hold = (rc.state, np.asarray(obs.ee_pos, dtype=float).copy(), np.asarray(obs.ee_quat, float).copy())
        st = self.spec.states[rc.state]
        if self.mode == "stiff_hold":
            factor = np.ones(3)
            stiffness = np.full(3, self.arms_params.stiff_hold_n_per_m)
        else:  # fixed_impedance: the state's mean λ
            lam = np.array([st.lambda_mean.x, st.lambda_mean.y, st.lambda_mean.z])
            mp = st.stiffness.map
            factor = np.minimum(np.maximum(mp.offset + mp.gain * lam, mp.min), mp.max)
            stiffness = np.asarray(st.stiffness.base, dtype=float) * factor
        return dataclasses.replace(rc, pos=self._baseline_hold[1].copy(), vel=np.zeros(3), quat=self._baseline_hold[2].copy(),
                                   stiffness=stiffness, stiffness_factor=factor, force=np.zeros(3),
                                   force_axes=np.zeros(3, dtype=bool))


def run_budget_s(spec: S.ArmsSpec, extra_s: float) -> float:
    """Simulated time a run may take: the longest arm's sum of state timeouts plus ``extra_s``, s."""
    return max(sum(st.exit.timeout_s for st in a.skill.states) for a in spec.arms) + extra_s


@dataclass
class GraspLog:
    """When the gripper closed and opened (s; ``None``: never) and how far from the rim it closed (m)."""

    closed_at: float | None = None
    opened_at: float | None = None
    distance_m: float | None = None


class ArmsExecutor:
    """Every arm's skill at once on a :class:`~lfdpipe.sim.stirring.world.StirringWorld` (module docstring).

    Parameters
    ----------
    spec : ArmsSpec
        Arms named ``right`` and ``left``; its couplings name the passive arm, which must be the world's
        (the arm carrying the gripper).
    world : StirringWorld
        At its start state.
    mode : str
        One of :data:`ARMS_MODES`.
    params : ArmsParams
    rng : numpy.random.Generator
        The F/T noise (one child generator per arm).

    Attributes
    ----------
    arms : dict of str to ArmExecutor
    done : bool
        Every arm's run ended (completed or stopped).
    grasp : GraspLog
    """

    def __init__(self, spec: S.ArmsSpec, world, mode: str = "coupled", params: ArmsParams = ArmsParams(),
                 rng: np.random.Generator | None = None):
        from lfdpipe.sim.stirring.layout import SIDES

        names = sorted(a.name for a in spec.arms)
        if names != sorted(SIDES):
            raise ValueError(f"the stirring world has the arms {list(SIDES)}; the spec has {names}")
        passive = {c.passive for c in spec.couplings}
        if spec.couplings and passive != {world.scenario.passive}:
            raise ValueError(f"the spec's passive arm {sorted(passive)} is not the world's ({world.scenario.passive}, "
                             f"the arm with the gripper)")
        rng = rng if rng is not None else np.random.default_rng(0)
        self.world, self.mode, self.params = world, mode, params
        self.passive = world.scenario.passive
        self.arms: dict[str, ArmExecutor] = {}
        for side, child in zip(SIDES, rng.spawn(len(SIDES))):
            couplings = [c for c in spec.couplings if c.passive == side]
            cycles = [c for c in getattr(spec, "cycles", ()) if c.arm == side]
            self.arms[side] = ArmExecutor(spec.arm(side), world, side, params, child, couplings, mode, cycles)
        p = self.arms[self.passive]
        self._coupled = p.coupled_states
        # without a coupling the grasp may close until the passive arm's last state ends
        self._last_coupled = max(self._coupled) if self._coupled else len(p.spec.states) - 1
        self._cycle_states = self.arms[world.scenario.active].runner.cycles.keys()
        self._cycles = [c for c in getattr(spec, "cycles", ()) if c.after_arm in self.arms]
        self._grip = world.model.site(f"{self.passive}_grip").id
        self._near_since: float | None = None
        self._grip_last: tuple[float, np.ndarray] | None = None  # (time s, grasp point m base) at the last step
        self.grasp = GraspLog()
        self.phase = _PHASES["reach"]
        self.done = False

    # ------------------------------------------------------------------ the grasp
    def rim_distance(self) -> float:
        """Distance of the gripper's grasp point from the rim's grasp circle, in the tracked bowl's frame, m."""
        from lfdpipe.sim.stirring.scene import BOWL_HEIGHT, BOWL_INNER_RADIUS, BOWL_WALL
        from lfdpipe.sim.stirring.teacher import GRASP_DEPTH

        d = self.world.data
        pos, rot = self.world.bowl_pose()
        local = rot.T @ (d.site_xpos[self._grip] - pos)
        radial = math.hypot(local[0], local[1]) - (BOWL_INNER_RADIUS + BOWL_WALL / 2)
        return math.hypot(radial, local[2] - (BOWL_HEIGHT - GRASP_DEPTH))

    def _update_grasp(self, t: float) -> None:
        from lfdpipe.sim.stirring.scene import activate_grasp, release_grasp

        p = self.arms[self.passive]
        state = p.runner.state
        past = p.runner.done or state > self._last_coupled
        if p.grasped:
            if past:
                release_grasp(self.world.model, self.world.data)
                p.grasped = False
                self.grasp.opened_at = t
            return
        if past or self.grasp.closed_at is not None:  # one grasp per run
            return
        dist = self.rim_distance()
        grip = self.world.data.site_xpos[self._grip].copy()
        last, self._grip_last = self._grip_last, (t, grip)
        speed = (math.inf if last is None or t <= last[0]
                 else float(np.linalg.norm(grip - last[1])) / (t - last[0]))
        if dist > self.params.grasp_tolerance_m or speed > self.params.grasp_speed_m_s:
            self._near_since = None
            return
        if self._near_since is None:
            self._near_since = t
        if t - self._near_since >= self.params.grasp_settle_s:
            activate_grasp(self.world.model, self.world.data)
            p.grasped = True
            self.grasp.closed_at, self.grasp.distance_m = t, dist

    def _grasp_rules(self) -> None:
        """The grasp in the passive arm's state machine. Its runtime holds (``holding``) once the gripper is closed.
        The state before its first coupled state, its reach, ends when the gripper closes (released): reaching on
        towards an attractor in the bowl's frame with the bowl held drags the bowl along (445 mm on one setup).
        It does not end by settling (``may_settle``), only at its attractor, by the grasp or by its timeout: started
        8 cm beyond the demonstrations' starts (where they began at rest), its DS moved the hand at 2 cm/s and the
        reach "settled" after 1 s, half a metre from the rim; on demo seed 0 it settled 2.5 cm above the rim.
        The first coupled state does not end before the gripper closes unless by its timeout (held): the
        demonstrations' last descent onto the rim lies in it on some seeds (their reach ends 2.5–5 cm above)."""
        p = self.arms[self.passive]
        run = p.runner
        run.holding = p.grasped
        if not self._coupled:
            return
        first = min(self._coupled)
        run.may_settle = run.state != first - 1
        if run.state == first - 1:
            run.released |= p.grasped
        elif run.state == first and not p.grasped:
            run.exit_held |= run.time_in_state < p.spec.states[first].exit.timeout_s

    # ------------------------------------------------------------------ one step
    def __call__(self, world) -> tuple[dict[str, np.ndarray], int]:
        self._update_grasp(world.time)
        for ex in self.arms.values():  # the coordination below is decided afresh every step
            ex.runner.exit_held = ex.runner.released = False
        for c in self._cycles:  # a periodic state's press waits for the other arm's hold (LimitCycle.after_arm),
            other, own = self.arms[c.after_arm].runner, self.arms[c.arm].runner  # which lasts while it runs
            own.press_released = (other.done or other.state > c.after_state or (
                other.state == c.after_state and (self.arms[c.after_arm].grasped or c.after_arm != self.passive)))
            other.exit_held |= own.state == c.state and other.state == c.after_state
            other.released |= other.state == c.after_state and (own.done or own.state > c.state)
        self._grasp_rules()
        taus = {side: ex(world)[0] for side, ex in self.arms.items()}
        p = self.arms[self.passive].runner
        a = self.arms[self.world.scenario.active].runner
        if (p.done or p.state in self._coupled or (self._coupled and p.state > self._last_coupled)
                or a.state in self._cycle_states or (not self._coupled and self.grasp.closed_at is not None)):
            self.phase = _PHASES["stir"]
        self.done = all(ex.done for ex in self.arms.values())
        return taus, self.phase


def _arm_report(ex: ArmExecutor) -> dict[str, Any]:
    return {"outcome": ex.outcome, "reason": ex.reason, "states_visited": len(ex.log.states),
            "timeouts": sum(1 for _, how in ex.runner.history if how == "timeout"),
            "states": [{"name": s.name, "index": s.index, "t_enter": s.t_enter, "t_exit": s.t_exit, "exit": s.exit}
                       for s in ex.log.states],
            "peak_force_n": ex.log.peak_force_n, "contacts": ex.log.contacts, "contact_losses": ex.log.contact_losses}


def replay_arms(spec: S.ArmsSpec | Mapping[str, Any], scenario, seed: int, mode: str = "coupled",
                params: ArmsParams = ArmsParams(), record=None, info: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Run ``spec`` on both arms of the stirring world of ``scenario``; the process metrics and what each arm did.

    Parameters
    ----------
    spec : ArmsSpec or its JSON document
    scenario : StirringScenario
        The setup (bowl pose, grasp side, start joints); only the world is built from it, the executor
        reads the tracked bowl.
    seed : int
        Seeds the F/T noise.
    mode : str
        One of :data:`ARMS_MODES`.
    record : path, optional
        Also write the run as MCAP there, with the stirring world's topics (the demonstrations' recorder,
        :func:`~lfdpipe.sim.stirring.recording.record_stirring_mcap`; ground truth on ``/lfd/*``, ``info`` in its
        ``/lfd/scenario``, the rig's noise seeded by ``seed``); the result's ``recording`` names it.

    Returns
    -------
    dict
        ``mode``; ``completed`` (every arm's state machine finished, no stop, no simulation error);
        ``error`` (a :class:`~lfdpipe.sim.world.SimulationError`'s message, else ``""``); the world's
        :class:`~lfdpipe.sim.stirring.process.StirringMetrics` fields (coverage, rounds, bowl displacement
        m and rotation deg, peak forces N, ...); ``peak_force_active_n`` / ``peak_force_passive_n``;
        ``hold_s`` (the passive arm's time in its coupled states, s); ``grasped``, ``grasp_closed_s``,
        ``grasp_opened_s``, ``grasp_distance_m``; ``duration_s`` simulated and ``wall_s``;
        ``arms``: per side its outcome, reason, states and timeouts.
    """
    from lfdpipe.sim.stirring.world import StirringWorld
    from lfdpipe.sim.world import SimulationError

    if not isinstance(spec, S.ArmsSpec):
        spec = S.ArmsSpec.from_dict(spec)
    start = time.perf_counter()
    world = StirringWorld(scenario)
    ex = ArmsExecutor(spec, world, mode, params, np.random.default_rng(seed))
    error = ""
    try:
        world.run(ex, max_time=run_budget_s(spec, params.extra_time_s))
    except SimulationError as exc:  # an exploding or endless run is a failed run, never a crash
        error = str(exc).split("; scenario")[0]
    m = world.metrics().to_dict()
    active = scenario.active
    out: dict[str, Any] = {"mode": mode, "completed": not error and all(a.outcome == "completed" for a in ex.arms.values()),
                           "error": error}
    out.update(m)
    out.update({"peak_force_active_n": m[f"peak_force_{active}_n"],
                "peak_force_passive_n": m[f"peak_force_{scenario.passive}_n"],
                "hold_s": sum((st.t_exit if st.t_exit is not None else world.time) - st.t_enter
                              for st in ex.arms[scenario.passive].log.states
                              if st.index in ex.arms[scenario.passive].coupled_states),
                "grasped": ex.grasp.closed_at is not None, "grasp_closed_s": ex.grasp.closed_at,
                "grasp_opened_s": ex.grasp.opened_at, "grasp_distance_m": ex.grasp.distance_m,
                "duration_s": world.time, "wall_s": time.perf_counter() - start,
                "arms": {side: _arm_report(a) for side, a in ex.arms.items()}})
    if record is not None:
        from lfdpipe.sim.stirring.demos import EPOCH_NS
        from lfdpipe.sim.stirring.recording import record_stirring_mcap

        traces = world.traces({"replay": {"mode": mode, "ft_noise_seed": seed, **dict(info or {})}})
        out["recording"] = str(record_stirring_mcap(record, traces, active, np.random.default_rng(seed),
                                                    epoch_ns=EPOCH_NS))
    return out

