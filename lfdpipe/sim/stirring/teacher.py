"""The simulated bimanual demonstrator of the stirring task (Pais & Billard, HRI'14, sec. 3).

One arm is *active* (it stirs with the spoon), the other *passive* (it holds the bowl). Phases, as the
paper's taxonomy has them:

0. **reach** — the passive arm moves (minimum-jerk, arched) above the rim point it will grasp (on its
   own side of the bowl, its tool axis tilted ``GRIP_TILT_DEG`` with the flange outwards so that its
   wrist stays outside the rim), comes down onto it and grasps (the ``grasp`` weld is switched on); meanwhile the active arm moves above
   the bowl with the spoon tilted towards the bowl's axis, dips the spoon to the stirring height 2.5 cm
   inside the wall, waits for the grasp, and moves the tip radially outwards at ``approach_speed``
   until the wall pushes back with ``touch_force_n``.
1. **stir** — the active arm presses outwards with ``force_n`` (the radial task axis is force
   controlled: feed-forward + PI on the contact force, eq. 7 of the grating paper through
   :class:`~lfdpipe.sim.controller.HybridImpedanceController`) while its set-point circles along the
   wall, counter-clockwise seen from above (every demonstrator stirs that way here, so the demos agree),
   ``n_rounds`` rounds at ``round_time_s`` per round, the tip height drifting up and down the wall;
   the circle is centred on the bowl where the teacher currently sees it. The passive arm holds the
   grasp pose with a Cartesian impedance of ``hold_stiffness`` N/m: the stirring force pushes the
   bowl, the bowl the hand, and the hand answers with the reaction — its sensed force is the
   (opposite of the) active arm's force on the bowl, less what the table's friction takes.
2. **retract** — the spoon leaves the wall towards the axis, lifts out of the bowl and goes back to its
   start; once it is out, the passive arm lets go (weld off), lifts off the rim and goes back too. The
   run ends 0.3 s after both arms are back.

Human variability (:class:`StirTeacherParams`, drawn per demo by
:mod:`lfdpipe.sim.stirring.variability`): force, speed, rounds, tilt, height drift, hold stiffness,
tempo of the free moves, tremor amplitudes. :class:`StirTeacher` draws the tremor's frequencies and
phases and the height drift's phase from its ``rng``: position tremor is a sum of three slow (0.2-1.5
Hz, "wander", ``tremor_m``) and two fast (6-11 Hz, ``tremor_fast_m``) sinusoids per axis, independently
per arm; the pressing force wanders by ``force_tremor`` (relative) at 0.2-1 Hz.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

from lfdpipe.rotations import rotation_to_wxyz
from lfdpipe.sim.controller import CartesianCommand, HybridImpedanceController, ImpedanceGains
from lfdpipe.sim.stirring.scene import (
    ARM_Y,
    BOWL_HEIGHT,
    BOWL_INNER_RADIUS,
    BOWL_WALL,
    SPOON_RADIUS,
    activate_grasp,
    release_grasp,
)
from lfdpipe.sim.stirring.world import STIR_PHASES, StirringWorld
from lfdpipe.sim.paths import lifted_arc, min_jerk, quat_mul, shortest_arc, slerp, tool_z
from lfdpipe.sim.trace import SimTrace
from lfdpipe.sim.world import TRACE_HZ, SimulationError

__all__ = ["GRASP_DEPTH", "GRIP_TILT_DEG", "StirTeacher", "StirTeacherParams", "grasp_pose", "run_stir_teacher", "stir_quat"]

_EZ = np.array([0.0, 0.0, 1.0])
#: The grasp point is this far below the rim, on the wall's mid-surface, m.
GRASP_DEPTH: float = 0.012
#: Tilt of the gripper's tool axis from the bowl's axis, its flange outwards, degrees.
GRIP_TILT_DEG: float = 30.0
_DIP_INSET = 0.025  # the dip ends this far inside the wall contact radius, m
_REACH, _STIR, _RETRACT = (STIR_PHASES.index(p) for p in ("reach", "stir", "retract"))


@dataclass(frozen=True)
class StirTeacherParams:
    """How one demonstrator stirs (drawn per demo by ``draw_stirring_setup``).

    Parameters
    ----------
    force_n : float
        Outward pressing force of the spoon on the wall while stirring, N.
    n_rounds : int
        Rounds stirred, >= 1.
    round_time_s : float
        Time per round at cruise speed, s (tip speed ``2 pi (BOWL_INNER_RADIUS - SPOON_RADIUS) /
        round_time_s``).
    tempo : float
        Duration multiplier of the free moves (reach, dip, lift, back), > 1 slower.
    tilt_deg : float
        Tilt of the spoon from vertical, its upper end towards the bowl's axis, degrees.
    stir_height_m, height_drift_m, drift_rounds : float
        The tip sphere's height above the bowl's underside drifts as ``stir_height_m + height_drift_m
        sin(phi + swept angle / drift_rounds)``, m, m, rounds per drift cycle.
    hold_stiffness : float
        Translational stiffness of the passive arm's hold, N/m.
    hold_rot_stiffness : float
        Its rotational stiffness, N m/rad.
    reach_time_s, passive_reach_time_s, dip_time_s, grasp_time_s, back_time_s : float
        Durations at tempo 1 of the active reach, the passive reach, the dip, the passive descent onto
        the rim, the moves back to the start, s.
    approach_speed : float
        Radial speed of the guarded approach to the wall, m/s.
    touch_force_n : float
        Contact force that ends the approach (and the reach phase), N.
    force_ramp_s : float
        Time over which the pressing force ramps up from the touch, s.
    speed_ramp_s : float
        Time over which the stirring speed ramps up from rest and down to rest, s.
    tremor_m, tremor_fast_m : float
        Per-axis amplitudes of the slow and fast position tremor, m.
    force_tremor : float
        Relative amplitude of the force wander.
    """

    force_n: float = 5.0
    n_rounds: int = 3
    round_time_s: float = 2.6
    tempo: float = 1.0
    tilt_deg: float = 20.0
    stir_height_m: float = 0.042
    height_drift_m: float = 0.014
    drift_rounds: float = 1.5
    hold_stiffness: float = 1000.0
    hold_rot_stiffness: float = 40.0
    reach_time_s: float = 2.4
    passive_reach_time_s: float = 1.8
    dip_time_s: float = 0.9
    grasp_time_s: float = 0.6
    back_time_s: float = 1.8
    approach_speed: float = 0.025
    touch_force_n: float = 0.5
    force_ramp_s: float = 0.3
    speed_ramp_s: float = 0.5
    tremor_m: float = 0.001
    tremor_fast_m: float = 0.0002
    force_tremor: float = 0.05

    def __post_init__(self) -> None:
        if not (isinstance(self.n_rounds, int) and self.n_rounds >= 1):
            raise ValueError(f"StirTeacherParams.n_rounds must be an integer >= 1, got {self.n_rounds!r}")
        positive = ("force_n", "round_time_s", "tempo", "tilt_deg", "stir_height_m", "drift_rounds",
                    "hold_stiffness", "hold_rot_stiffness", "reach_time_s", "passive_reach_time_s",
                    "dip_time_s", "grasp_time_s", "back_time_s", "approach_speed", "touch_force_n",
                    "force_ramp_s", "speed_ramp_s")
        for name in positive:
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"StirTeacherParams.{name} must be a positive number, got {v!r}")
        for name in ("height_drift_m", "tremor_m", "tremor_fast_m", "force_tremor"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ValueError(f"StirTeacherParams.{name} must be >= 0, got {v!r}")
        lo = self.stir_height_m - self.height_drift_m
        hi = self.stir_height_m + self.height_drift_m
        if lo < 0.015 or hi > BOWL_HEIGHT - 0.012:
            raise ValueError(f"StirTeacherParams: the tip height {lo:.3f}-{hi:.3f} m leaves the wall's "
                             f"[0.015, {BOWL_HEIGHT - 0.012:.3f}] m")
        if not 5.0 <= self.tilt_deg <= 35.0:
            raise ValueError(f"StirTeacherParams.tilt_deg={self.tilt_deg} must be in [5, 35] deg")


def stir_quat(ref: np.ndarray, radial: np.ndarray, tilt: float) -> np.ndarray:
    """Spoon orientation at a point of the circle: ``ref`` (tool z down) swung so that the tool z axis
    (flange to tip) is ``sin(tilt) radial - cos(tilt) z``, (w, x, y, z)."""
    target = math.sin(tilt) * radial - math.cos(tilt) * _EZ
    return quat_mul(shortest_arc(tool_z(ref), target), ref)


def grasp_pose(bowl_pos: np.ndarray, bowl_rot: np.ndarray, heading: float) -> tuple[np.ndarray, np.ndarray]:
    """Grasp point (3,) and gripper orientation (4,) on the rim at base-frame ``heading``.

    The point is on the wall's mid-surface ``GRASP_DEPTH`` below the rim. The gripper comes from above
    and outside: its tool z axis (flange to grasp point) points down the bowl's axis tilted by
    ``GRIP_TILT_DEG`` towards the axis, so the wrist stays outside the rim, clear of the stirring arm;
    tool x points outwards (radial, orthogonal to tool z), which puts the gripper's finger outside the
    wall and its thumb pad on the rim.
    """
    radial = np.array([math.cos(heading), math.sin(heading), 0.0])
    axis = bowl_rot[:, 2]
    radial = radial - (radial @ axis) * axis
    radial /= np.linalg.norm(radial)
    point = bowl_pos + (BOWL_INNER_RADIUS + BOWL_WALL / 2) * radial + (BOWL_HEIGHT - GRASP_DEPTH) * axis
    tilt = math.radians(GRIP_TILT_DEG)
    z = -(math.cos(tilt) * axis + math.sin(tilt) * radial)
    x = radial - (radial @ z) * z
    x /= np.linalg.norm(x)
    mat = np.column_stack([x, np.cross(z, x), z])
    return point, rotation_to_wxyz(Rotation.from_matrix(mat))


@dataclass(frozen=True)
class _Tremor:
    freq_hz: tuple[float, ...]
    amp_m: tuple[float, ...]
    phase: tuple[tuple[float, float, float], ...]

    @classmethod
    def draw(cls, rng: np.random.Generator, slow: float, fast: float) -> _Tremor:
        freq = np.concatenate([rng.uniform(0.2, 1.5, 3), rng.uniform(6.0, 11.0, 2)])
        phase = rng.uniform(0.0, 2 * math.pi, (5, 3))
        return cls(tuple(float(f) for f in freq), (slow,) * 3 + (fast,) * 2,
                   tuple(tuple(float(v) for v in p) for p in phase))

    def at(self, t: float) -> np.ndarray:
        out = np.zeros(3)
        for f, a, ph in zip(self.freq_hz, self.amp_m, self.phase):
            out += a * np.sin(2 * math.pi * f * t + np.asarray(ph))
        return out


class _Move:
    """A minimum-jerk move of a control point and orientation, optionally arched (``lift`` m)."""

    def __init__(self, t0: float, duration: float, a: np.ndarray, b: np.ndarray, qa: np.ndarray,
                 qb: np.ndarray, lift: float = 0.0):
        self.t0, self.duration = t0, duration
        self.a, self.b, self.qa, self.qb, self.lift = a.copy(), b.copy(), qa.copy(), qb.copy(), lift

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, bool]:
        s, ds = min_jerk((t - self.t0) / self.duration)
        if self.lift > 0:
            pos, der = lifted_arc(self.a, self.b, self.lift, s)
        else:
            pos, der = self.a + s * (self.b - self.a), self.b - self.a
        return pos, der * ds / self.duration, slerp(self.qa, self.qb, s), t - self.t0 >= self.duration


class StirTeacher:
    """The bimanual demonstrator as a :class:`~lfdpipe.sim.stirring.world.StirringController`.

    Parameters
    ----------
    world : StirringWorld
        At its start state.
    params : StirTeacherParams
    rng : numpy.random.Generator
        Tremor and height-drift phase draws.
    gains : ImpedanceGains, optional
        Both arms' gains (default ``ImpedanceGains()``); the passive arm's rotational stiffness is
        ``params.hold_rot_stiffness``, its translational stiffness ``params.hold_stiffness``.

    Attributes
    ----------
    done : bool
    stages : dict of str to str
        Current stage per role (``"active"``, ``"passive"``).
    events : list of (float, str, str)
        Stage changes ``(time, role, stage)``.
    grasped : bool
    """

    def __init__(self, world: StirringWorld, params: StirTeacherParams, rng: np.random.Generator,
                 gains: ImpedanceGains | None = None):
        self.world, self.params = world, params
        sc = world.scenario
        self.active, self.passive = sc.active, sc.passive
        a_arm, p_arm = world.arms[self.active], world.arms[self.passive]
        m = world.model
        gains = ImpedanceGains() if gains is None else gains
        self.ctl = {
            "active": HybridImpedanceController(m, f"{self.active}_spoon_tip", gains,
                                                joints=(a_arm.qpos, a_arm.dof)),
            "passive": HybridImpedanceController(
                m, f"{self.passive}_grip", dataclasses.replace(gains, rot_stiffness=params.hold_rot_stiffness),
                joints=(p_arm.qpos, p_arm.dof)),
        }
        self._site = {"active": a_arm.tcp, "passive": p_arm.tcp}
        self.tremor = {"active": _Tremor.draw(rng, params.tremor_m, params.tremor_fast_m),
                       "passive": _Tremor.draw(rng, params.tremor_m, params.tremor_fast_m)}
        self.force_tremor = (tuple(float(f) for f in rng.uniform(0.2, 1.0, 2)),
                             tuple(float(p) for p in rng.uniform(0.0, 2 * math.pi, 2)))
        self.drift_phase = float(rng.uniform(0.0, 2 * math.pi))
        self.tilt = math.radians(params.tilt_deg)
        self.start = {role: self._pose(role) for role in ("active", "passive")}
        self.cmd = {role: CartesianCommand(pos=p.copy(), quat=q.copy()) for role, (p, q) in self.start.items()}
        self.ref_quat = quat_mul(shortest_arc(tool_z(self.start["active"][1]), -_EZ), self.start["active"][1])
        bowl_pos, bowl_rot = world.bowl_pose()
        base_y = ARM_Y if self.active == "left" else -ARM_Y
        self.theta0 = math.atan2(base_y - bowl_pos[1], -bowl_pos[0]) + math.pi  # the bowl's far side from the arm
        self.theta = self.theta0
        self.omega = 0.0
        self.total_angle = 2 * math.pi * params.n_rounds + math.pi / 6
        self.grasped = False
        self.done = False
        self.phase = _REACH
        self.stages = {"active": "", "passive": ""}
        self.events: list[tuple[float, str, str]] = []
        self._seg: dict[str, dict[str, Any]] = {"active": {}, "passive": {}}
        self._hold: tuple[np.ndarray, np.ndarray] | None = None
        self._force_level = 0.0
        # first moves
        tip, q = self.start["active"]
        above = self._circle_point(bowl_pos, bowl_rot, self.theta0, _DIP_INSET + 0.01, BOWL_HEIGHT + 0.05)
        q_stir = stir_quat(self.ref_quat, self._radial(bowl_rot, self.theta0), self.tilt)
        self._enter("active", "reach", 0.0, move=_Move(0.0, params.tempo * params.reach_time_s, tip, above,
                                                      q, q_stir, lift=0.05))
        grip, gq = self.start["passive"]
        point, quat = grasp_pose(bowl_pos, bowl_rot, sc.grasp_heading)
        self._grasp_target = (point, quat)
        self._enter("passive", "reach", 0.0, move=_Move(0.0, params.tempo * params.passive_reach_time_s, grip,
                                                       point + 0.06 * _EZ, gq, quat, lift=0.05))

    # ----------------------------------------------------------- helpers --
    def _pose(self, role: str) -> tuple[np.ndarray, np.ndarray]:
        d, sid = self.world.data, self._site[role]
        q = np.empty(4)
        mujoco.mju_mat2Quat(q, d.site_xmat[sid])
        return d.site_xpos[sid].copy(), q

    @staticmethod
    def _radial(bowl_rot: np.ndarray, theta: float) -> np.ndarray:
        """Unit radial direction at base-frame heading ``theta`` in the bowl's horizontal plane."""
        r = np.array([math.cos(theta), math.sin(theta), 0.0])
        axis = bowl_rot[:, 2]
        r = r - (r @ axis) * axis
        return r / np.linalg.norm(r)

    def _circle_point(self, bowl_pos, bowl_rot, theta: float, inset: float, height: float) -> np.ndarray:
        return (bowl_pos + (BOWL_INNER_RADIUS - SPOON_RADIUS - inset) * self._radial(bowl_rot, theta)
                + height * bowl_rot[:, 2])

    def _height(self, theta: float) -> float:
        p = self.params
        return p.stir_height_m + p.height_drift_m * math.sin(self.drift_phase + (theta - self.theta0) / p.drift_rounds)

    def _enter(self, role: str, stage: str, t: float, **seg: Any) -> None:
        self.stages[role] = stage
        self._seg[role] = {"t0": t, **seg}
        self.events.append((t, role, stage))

    def _force(self, t: float) -> float:
        (f1, f2), (p1, p2) = self.force_tremor
        wander = 0.5 * (math.sin(2 * math.pi * f1 * t + p1) + math.sin(2 * math.pi * f2 * t + p2))
        return self.params.force_n * (1.0 + self.params.force_tremor * wander)

    def _free(self, role: str, pos: np.ndarray, vel: np.ndarray, quat: np.ndarray, t: float,
              stiffness: float = 1.0) -> None:
        c = self.cmd[role]
        c.frame = np.eye(3)
        c.pos = pos + self.tremor[role].at(t)
        c.vel = vel
        c.quat = quat
        c.stiffness_factor = np.full(3, stiffness)
        c.force = np.zeros(3)
        c.force_axes = np.zeros(3, dtype=bool)

    # ------------------------------------------------------------ control --
    def __call__(self, world: StirringWorld) -> tuple[dict[str, np.ndarray], int]:
        t = world.time
        self._passive(t)
        self._active(t)
        d = world.data
        wall = world.wall
        taus = {
            self.active: self.ctl["active"].torques(d, self.cmd["active"], wall.force_on_spoon,
                                                    wall.force > 0.0, world.dt),
            self.passive: self.ctl["passive"].torques(d, self.cmd["passive"], np.zeros(3), False, world.dt),
        }
        return taus, self.phase

    def _passive(self, t: float) -> None:
        p, seg, stage = self.params, self._seg["passive"], self.stages["passive"]
        if stage in ("reach", "descend", "lift", "back"):
            pos, vel, quat, finished = seg["move"].at(t)
            self._free("passive", pos, vel, quat, t)
            if not finished:
                return
            if stage == "reach":
                point, quat = self._grasp_target
                self._enter("passive", "descend", t, move=_Move(t, p.tempo * p.grasp_time_s, pos, point,
                                                                quat, quat))
            elif stage == "descend":
                self._enter("passive", "settle", t)
            elif stage == "lift":
                grip, gq = self.start["passive"]
                self._enter("passive", "back", t, move=_Move(t, p.tempo * p.back_time_s, pos, grip, quat, gq,
                                                             lift=0.03))
            else:
                self._enter("passive", "home", t)
        elif stage == "settle":
            if t - seg["t0"] >= 0.15:
                activate_grasp(self.world.model, self.world.data)
                self.grasped = True
                self._hold = self._pose("passive")
                self._enter("passive", "hold", t)
        elif stage == "hold":
            pos, quat = self._hold
            self._free("passive", pos, np.zeros(3), quat, t, p.hold_stiffness / self.ctl["passive"].gains.stiffness[0])
            if self.stages["active"] in ("back", "home"):
                release_grasp(self.world.model, self.world.data)
                here, q = self._pose("passive")
                self._enter("passive", "lift", t, move=_Move(t, p.tempo * 0.7, here, here + 0.07 * _EZ, q, q))
        elif stage == "home":
            grip, gq = self.start["passive"]
            self._free("passive", grip, np.zeros(3), gq, t)

    def _active(self, t: float) -> None:
        p, seg, stage = self.params, self._seg["active"], self.stages["active"]
        bowl_pos, bowl_rot = self.world.bowl_pose()
        if stage in ("reach", "dip", "leave", "lift", "back"):
            pos, vel, quat, finished = seg["move"].at(t)
            self._free("active", pos, vel, quat, t)
            if not finished:
                return
            if stage == "reach":
                target = self._circle_point(bowl_pos, bowl_rot, self.theta0, _DIP_INSET, self._height(self.theta0))
                self._enter("active", "dip", t, move=_Move(t, p.tempo * p.dip_time_s, pos, target, quat, quat))
            elif stage == "dip":
                self._enter("active", "wait", t, pos=pos, quat=quat)
            elif stage == "leave":
                up = self._circle_point(bowl_pos, bowl_rot, self.theta, _DIP_INSET, BOWL_HEIGHT + 0.06)
                self._enter("active", "lift", t, move=_Move(t, p.tempo * 0.9, pos, up, quat, quat))
            elif stage == "lift":
                tip, q = self.start["active"]
                self._enter("active", "back", t, move=_Move(t, p.tempo * p.back_time_s, pos, tip, quat, q,
                                                            lift=0.03))
            else:
                self._enter("active", "home", t)
        elif stage == "wait":
            self._free("active", seg["pos"], np.zeros(3), seg["quat"], t)
            if self.grasped:
                self._enter("active", "approach", t, pos=seg["pos"], quat=seg["quat"])
        elif stage == "approach":
            radial = self._radial(bowl_rot, self.theta)
            pos = seg["pos"] + p.approach_speed * (t - seg["t0"]) * radial
            self._free("active", pos, p.approach_speed * radial, seg["quat"], t)
            if self.world.wall.force >= p.touch_force_n:
                self.phase = _STIR
                self._force_level = self.world.wall.force
                self._enter("active", "stir", t)
            elif t - seg["t0"] > 3.0 * _DIP_INSET / p.approach_speed:
                raise SimulationError(f"the spoon found no wall within {t - seg['t0']:.2f} s of approach")
        elif stage == "stir":
            self._stir(t, seg, bowl_pos, bowl_rot)
        elif stage == "home":
            tip, q = self.start["active"]
            self._free("active", tip, np.zeros(3), q, t)
            if self.stages["passive"] == "home":
                hold = max(self._seg["active"]["t0"], self._seg["passive"]["t0"])
                if t - hold >= 0.3:
                    self.done = True

    def _stir(self, t: float, seg: dict, bowl_pos: np.ndarray, bowl_rot: np.ndarray) -> None:
        p, dt = self.params, self.world.dt
        el = t - seg["t0"]
        swept = self.theta - self.theta0
        cruise = 2 * math.pi / p.round_time_s
        remaining = self.total_angle - swept
        # smooth speed ramps: up over speed_ramp_s from the touch, down over the last stretch
        brake = 0.5 * cruise * p.speed_ramp_s
        up = 0.5 * (1 - math.cos(math.pi * min(el / p.speed_ramp_s, 1.0)))
        down = 1.0 if remaining >= brake else max(math.sqrt(max(remaining, 0.0) / brake), 0.05)
        self.omega = cruise * min(up, down)
        self.theta += self.omega * dt
        radial = self._radial(bowl_rot, self.theta)
        axis = bowl_rot[:, 2]
        tangent = np.cross(axis, radial)
        pos = self._circle_point(bowl_pos, bowl_rot, self.theta, 0.0, self._height(self.theta))
        ramp = min(el / p.force_ramp_s, 1.0)
        force = self._force_level + (self._force(t) - self._force_level) * ramp
        c = self.cmd["active"]
        c.frame = np.column_stack([radial, tangent, axis])
        c.pos = pos + self.tremor["active"].at(t)
        c.vel = self.omega * (BOWL_INNER_RADIUS - SPOON_RADIUS) * tangent
        c.quat = stir_quat(self.ref_quat, radial, self.tilt)
        c.stiffness_factor = np.array([0.0, 1.0, 1.0])
        c.force = np.array([force, 0.0, 0.0])
        c.force_axes = np.array([True, False, False])
        if remaining <= 0.0:
            self.phase = _RETRACT
            here, q = self._pose("active")
            inward = here - (BOWL_INNER_RADIUS - SPOON_RADIUS) * 0.3 * radial
            self._enter("active", "leave", t, move=_Move(t, 0.4, here, inward, q, q))


def _budget(params: StirTeacherParams) -> float:
    """Simulated-time budget of a demonstration, s."""
    p = params
    free = p.tempo * (max(p.reach_time_s + p.dip_time_s, p.passive_reach_time_s + p.grasp_time_s) + 0.9
                      + 2 * p.back_time_s + 0.7)
    return free + (p.n_rounds + 0.2) * p.round_time_s + 4 * p.speed_ramp_s + 3 * _DIP_INSET / p.approach_speed + 10.0


def run_stir_teacher(scenario, params: StirTeacherParams, rng: np.random.Generator,
                     trace_hz: float = TRACE_HZ) -> tuple[dict[str, SimTrace], StirTeacher]:
    """Simulate one stirring demonstration.

    Returns
    -------
    traces : dict of str to SimTrace
        One per arm side (``right``, ``left``), see :meth:`StirringWorld.traces`; ``scenario`` holds
        ``scene``, ``teacher`` (``asdict(params)``), ``teacher_realised`` (tremor draws) and
        ``stage_events``.
    teacher : StirTeacher

    Raises
    ------
    SimulationError
        On a MuJoCo warning, a missed wall, or no finish within the budget.
    """
    world = StirringWorld(scenario, trace_hz=trace_hz)
    teacher = StirTeacher(world, params, rng)
    try:
        world.run(teacher, max_time=_budget(params))
    except SimulationError as exc:
        raise SimulationError(f"stirring teacher failed in stages {teacher.stages}: {exc}") from exc
    info = {
        "active_arm": scenario.active,
        "teacher": dataclasses.asdict(params),
        "teacher_realised": {"tremor": {r: dataclasses.asdict(tr) for r, tr in teacher.tremor.items()},
                             "force_tremor": [list(v) for v in teacher.force_tremor],
                             "drift_phase": teacher.drift_phase},
        "stage_events": [[round(t, 6), role, s] for t, role, s in teacher.events],
    }
    return world.traces(info), teacher
