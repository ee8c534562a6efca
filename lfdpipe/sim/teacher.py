"""The simulated human demonstrator ("gcp" rows of the paper's Table II).

The teacher guides the arm through the whole task at once, as the paper's
demonstrator does in gravity-compensation mode:

0. **reach**: from the start pose, the vegetable tip moves (minimum-jerk,
   arched over obstacles) to a point above the *grater top* (the stroke start
   on the upper board, just before the blade), turning the vegetable onto the
   inward grater normal; then it comes down to a hover height.
1. **grate**: ``n_passes`` passes, each: a quick descent to 1 cm above the
   surface, a guarded descent at ``approach_speed`` until the contact force
   exceeds ``touch_force_n``, a press that ramps the normal force to the
   pass's level (the normal axis switches from position to force control with
   its own PI loop), a slide over the blade in +x at ``stroke_speed``, a lift
   of ``lift_height_m``, and, except after the last pass, a return above the
   grater top (with a new lateral offset).
2. **trash**: the tip backs off along the grater normal, then moves (arched) to ``bowl_clearance_m`` above the bowl's
   rim centre with the vegetable upright, and stops: the run ends once the tip
   has been within 1.5 cm of that point and slower than 5 cm/s for 0.3 s.

Human variability: :class:`TeacherParams` holds the demonstrator's level
(force, tempo, pass count, tremor amplitudes); :func:`run_teacher` draws the
per-pass details (lateral offset, force and speed factors) and the tremor's
frequencies and phases from its ``rng``.  Tremor is a sum of sinusoids: three
slow components (0.2-1.5 Hz, "wander") of ``tremor_m`` and two fast ones
(6-11 Hz, physiological tremor) of ``tremor_fast_m`` per axis on the position
set-point, and two slow ones of relative amplitude ``force_tremor`` on the
force set-point.

The teacher controls the vegetable tip with
:class:`~lfdpipe.sim.controller.HybridImpedanceController` in the grater frame
(reach and grate) and in the world frame (trash).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from lfdpipe.sim.controller import (
    CartesianCommand,
    HybridImpedanceController,
    ImpedanceGains,
)
from lfdpipe.sim.process import MATERIALS
from lfdpipe.sim.scene import BOWL_RADIUS, GRATER_HALF_WIDTH, GRATER_X_EXTENT, Scenario
from lfdpipe.sim.paths import lifted_arc, min_jerk, quat_mul, shortest_arc, slerp, tool_z
from lfdpipe.sim.trace import SimTrace
from lfdpipe.sim.world import TRACE_HZ, GratingWorld, SimulationError

__all__ = ["TEACHER_FORCE_N", "Teacher", "TeacherParams", "run_teacher"]

#: The run ends once the tip has been within _SETTLE_DIST (m) of the point above
#: the bowl and slower than _SETTLE_SPEED (m/s; the fast tremor alone moves it
#: at up to ~2 cm/s) for _SETTLE_TIME (s).
_SETTLE_DIST, _SETTLE_SPEED, _SETTLE_TIME = 0.015, 0.05, 0.3

#: Free moves (reach, trash) keep the tip _CLEAR_HEIGHT (m) above the grater
#: board plane and the bowl rim wherever it is within _CLEAR_MARGIN (m) of them.
_CLEAR_HEIGHT, _CLEAR_MARGIN = 0.05, 0.05

#: Nominal normal force of the teacher per vegetable type, N (a real
#: demonstrator presses 8-15 N; harder for the hard carrot).
TEACHER_FORCE_N: dict[str, float] = {"carrot": 12.0, "zucchini": 9.0, "cucumber": 10.0}


@dataclass(frozen=True)
class TeacherParams:
    """How one demonstrator performs the task (drawn per setup by ``draw_setup``).

    Parameters
    ----------
    force_n : float
        Normal force while grating, N.
    n_passes : int
        Number of grating passes, >= 1.
    tempo : float
        Duration multiplier (> 1 slower): every duration is multiplied by it,
        every speed divided by it.
    stroke_speed : float
        Cruise speed of the tip along the blade at tempo 1, m/s.
    reach_time_s, approach_time_s, return_time_s, trash_time_s : float
        Durations at tempo 1 of the reach to above the grater top, the descent
        to the hover height, the return after a pass, the move to the bowl, s.
    press_time_s : float
        Time from touch-down to the start of the slide (the force ramps to
        ``force_n`` in its first ``force_ramp_s``), s.
    force_ramp_s : float
        s.
    lift_time_s : float
        s.
    hover_height_m : float
        Height of the tip above the grater top at the end of the reach, m.
    reach_arch_m : float
        Least extra height (world z) of the middle of the reach and trash
        moves above the straight line, m; raised as needed to clear the grater
        and the bowl.
    lift_height_m : float
        Height above the surface after a pass, m.
    approach_speed : float
        Guarded descent speed, m/s.
    touch_force_n : float
        Contact force that ends the guarded descent, N.
    stroke_start_x, stroke_end_x : float
        Grater-frame x of the stroke's start (on the upper board, near the
        handle: the paper's *grater top*) and end (past the blade: *grater
        bottom*), m.
    lateral_spread_m : float
        Standard deviation of the per-pass lateral (grater y) offset, m.
    force_jitter, speed_jitter : float
        Half-width of the uniform per-pass factors on force and speed.
    tremor_m, tremor_fast_m : float
        Amplitudes per axis of the slow wander and of the fast tremor of the
        position set-point, m.
    force_tremor : float
        Relative amplitude of the force set-point wander.
    bowl_clearance_m : float
        Height of the tip above the bowl's rim centre at the end, m.
    retreat_m, retreat_time_s : float
        After the last pass the tip first backs off along the grater normal by
        ``retreat_m`` in ``retreat_time_s`` (at tempo 1), then turns to the
        bowl, m and s.
    """

    force_n: float = 10.0
    n_passes: int = 5
    tempo: float = 1.0
    stroke_speed: float = 0.10
    reach_time_s: float = 3.5
    approach_time_s: float = 0.6
    return_time_s: float = 0.9
    trash_time_s: float = 2.0
    press_time_s: float = 0.4
    force_ramp_s: float = 0.25
    lift_time_s: float = 0.4
    hover_height_m: float = 0.03
    reach_arch_m: float = 0.05
    lift_height_m: float = 0.04
    approach_speed: float = 0.03
    touch_force_n: float = 1.0
    stroke_start_x: float = -0.085
    stroke_end_x: float = 0.08
    lateral_spread_m: float = 0.008
    force_jitter: float = 0.05
    speed_jitter: float = 0.10
    tremor_m: float = 0.001
    tremor_fast_m: float = 0.0002
    force_tremor: float = 0.03
    bowl_clearance_m: float = 0.05
    retreat_m: float = 0.06
    retreat_time_s: float = 0.5

    def __post_init__(self) -> None:
        if not (isinstance(self.n_passes, int) and self.n_passes >= 1):
            raise ValueError(f"TeacherParams.n_passes must be an integer >= 1, got {self.n_passes!r}")
        positive = ("force_n", "tempo", "stroke_speed", "reach_time_s", "approach_time_s",
                    "return_time_s", "trash_time_s", "press_time_s", "force_ramp_s",
                    "lift_time_s", "hover_height_m", "lift_height_m", "approach_speed",
                    "touch_force_n", "bowl_clearance_m", "retreat_m", "retreat_time_s")
        for name in positive:
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"TeacherParams.{name} must be a positive number, got {v!r}")
        for name in ("reach_arch_m", "lateral_spread_m", "force_jitter", "speed_jitter",
                     "tremor_m", "tremor_fast_m", "force_tremor"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ValueError(f"TeacherParams.{name} must be >= 0, got {v!r}")
        if self.force_ramp_s > self.press_time_s:
            raise ValueError(f"TeacherParams.force_ramp_s={self.force_ramp_s} s exceeds "
                             f"press_time_s={self.press_time_s} s")
        lo, hi = GRATER_X_EXTENT
        if not lo < self.stroke_start_x < -0.07 < 0.07 < self.stroke_end_x < hi:
            raise ValueError(
                f"TeacherParams: the stroke x in [{self.stroke_start_x}, {self.stroke_end_x}] m "
                f"must start on the upper board and end on the lower board "
                f"(board x in [{lo}, {hi}] m, blade [-0.07, 0.07] m)")
        if self.force_jitter >= 0.5 or self.speed_jitter >= 0.5:
            raise ValueError("TeacherParams.force_jitter and speed_jitter must be < 0.5")


# --------------------------------------------------------------- helpers --

@dataclass(frozen=True)
class _Realised:
    """Per-run draws of the teacher (recorded in the trace for provenance)."""

    lateral_m: tuple[float, ...]
    force_factor: tuple[float, ...]
    speed_factor: tuple[float, ...]
    tremor_freq_hz: tuple[float, ...]
    tremor_amp_m: tuple[float, ...]
    tremor_phase: tuple[tuple[float, float, float], ...]
    force_tremor_freq_hz: tuple[float, ...]
    force_tremor_phase: tuple[float, ...]


def _draw_realised(params: TeacherParams, rng: np.random.Generator, radius: float) -> _Realised:
    n = params.n_passes
    lat_max = GRATER_HALF_WIDTH - radius - 0.005
    lateral = np.clip(rng.normal(0.0, params.lateral_spread_m, n), -lat_max, lat_max)
    ff = 1.0 + rng.uniform(-params.force_jitter, params.force_jitter, n)
    sf = 1.0 + rng.uniform(-params.speed_jitter, params.speed_jitter, n)
    slow = rng.uniform(0.2, 1.5, 3)
    fast = rng.uniform(6.0, 11.0, 2)
    freq = np.concatenate([slow, fast])
    amp = np.array([params.tremor_m] * 3 + [params.tremor_fast_m] * 2)
    phase = rng.uniform(0.0, 2 * math.pi, (5, 3))
    f_freq = rng.uniform(0.2, 1.0, 2)
    f_phase = rng.uniform(0.0, 2 * math.pi, 2)

    def tup(a):
        return tuple(float(x) for x in a)

    return _Realised(tup(lateral), tup(ff), tup(sf), tup(freq), tup(amp),
                     tuple(tup(p) for p in phase), tup(f_freq), tup(f_phase))


class Teacher:
    """The demonstrator as a :class:`~lfdpipe.sim.world.Controller`.

    Parameters
    ----------
    world : GratingWorld
        At its start state (reads the start pose and the object frames).
    params : TeacherParams
    rng : numpy.random.Generator
        Per-pass variability and tremor (see the module docstring).
    gains : ImpedanceGains, optional

    Attributes
    ----------
    done : bool
    phase : int
        0 reach, 1 grate, 2 trash.
    stage : str
        Current stage of the state machine.
    events : list of (float, str)
        Stage changes ``(time, stage)``.
    """

    def __init__(self, world: GratingWorld, params: TeacherParams,
                 rng: np.random.Generator, gains: ImpedanceGains | None = None):
        self.params = params
        self.world = world
        self.ctl = HybridImpedanceController(world.model, "vegetable_tip", gains)
        self.realised = _draw_realised(params, rng, world.scenario.vegetable_radius)
        self._freq = 2 * math.pi * np.asarray(self.realised.tremor_freq_hz)
        self._amp = np.asarray(self.realised.tremor_amp_m)
        self._phi = np.asarray(self.realised.tremor_phase)
        self._ffreq = 2 * math.pi * np.asarray(self.realised.force_tremor_freq_hz)
        self._fphi = np.asarray(self.realised.force_tremor_phase)
        o, rot = world.site_pose("grater_frame")
        self.origin, self.frame = o, rot
        self.normal = rot[:, 2]
        bowl, _ = world.site_pose("bowl_frame")
        self.bowl_target = bowl + np.array([0.0, 0.0, params.bowl_clearance_m])
        tip, _ = world.site_pose("vegetable_tip")
        quat = np.empty(4)
        mujoco.mju_mat2Quat(quat, world.data.site_xmat[self.ctl.site_id])
        self.start_pos, self.start_quat = tip, quat
        self.grate_quat = quat_mul(shortest_arc(tool_z(quat), -self.normal), quat)
        self.cmd = CartesianCommand(frame=rot.copy(), quat=quat.copy(), pos=tip.copy())
        self.done = False
        self.phase = 0
        self.pass_index = 0
        self.events: list[tuple[float, str]] = []
        self._stage = ""
        self._t0 = 0.0
        self._seg: dict[str, Any] = {}
        self._hold_since: float | None = None
        via = self._top(0, params.hover_height_m + 0.05)
        self._enter("reach", 0.0, a=tip, b=via, lift=self._clear_lift(tip, via))

    # --------------------------------------------------------- geometry --
    def grater_point(self, x: float, y: float, z: float) -> np.ndarray:
        """World point at grater-frame coordinates (x, y, z), m."""
        return self.origin + self.frame @ np.array([x, y, z])

    def _top(self, i: int, z: float) -> np.ndarray:
        return self.grater_point(self.params.stroke_start_x, self.realised.lateral_m[i], z)

    def _tremor(self, t: float) -> np.ndarray:
        s = np.sin(self._freq[:, None] * t + self._phi)  # (5, 3)
        return self._amp @ s

    def _force(self, t: float) -> float:
        p = self.params
        wander = p.force_tremor * float(np.mean(np.sin(self._ffreq * t + self._fphi)))
        return p.force_n * self.realised.force_factor[self.pass_index] * (1.0 + wander)

    @property
    def stage(self) -> str:
        return self._stage

    def _enter(self, stage: str, t: float, **seg: Any) -> None:
        self._stage, self._t0, self._seg = stage, t, seg
        self.events.append((t, stage))

    def _tip(self) -> tuple[np.ndarray, np.ndarray]:
        w = self.world
        sid = self.ctl.site_id
        pos = w.data.site_xpos[sid].copy()
        jac = np.zeros((3, w.model.nv))
        mujoco.mj_jacSite(w.model, w.data, jac, None, sid)
        return pos, jac @ w.data.qvel

    def _height(self, pos: np.ndarray) -> float:
        return float((pos - self.origin) @ self.normal)

    def _clear_lift(self, a: np.ndarray, b: np.ndarray) -> float:
        """Lift of the :func:`_arc` from ``a`` to ``b`` that clears grater and bowl.

        Every sampled point of the arc whose grater-frame position is within
        ``_CLEAR_MARGIN`` of the board's footprint must be ``_CLEAR_HEIGHT``
        above the board plane; every point within the bowl's radius +
        ``_CLEAR_MARGIN`` must be ``_CLEAR_HEIGHT`` above the rim (except
        near ``b``, the end point above the bowl).  The lift grows from
        ``reach_arch_m / 0.75`` in 1 cm steps up to 0.4 m.
        """
        bowl = self.bowl_target - np.array([0.0, 0.0, self.params.bowl_clearance_m])
        s = np.linspace(0.0, 1.0, 41)[1:-1]
        lo, hi = GRATER_X_EXTENT
        lift = self.params.reach_arch_m / 0.75
        while lift < 0.4:
            pts = np.array([lifted_arc(a, b, lift, x)[0] for x in s])
            g = (pts - self.origin) @ self.frame  # grater-frame coordinates
            over_grater = ((g[:, 0] > lo - _CLEAR_MARGIN) & (g[:, 0] < hi + _CLEAR_MARGIN)
                           & (np.abs(g[:, 1]) < GRATER_HALF_WIDTH + _CLEAR_MARGIN))
            near_end = np.linalg.norm(pts - b, axis=1) < 0.03
            over_bowl = (np.hypot(pts[:, 0] - bowl[0], pts[:, 1] - bowl[1])
                         < BOWL_RADIUS + _CLEAR_MARGIN) & ~near_end
            ok = (np.all(g[over_grater, 2] > _CLEAR_HEIGHT)
                  and np.all(pts[over_bowl, 2] > bowl[2] + _CLEAR_HEIGHT))
            if ok:
                return lift
            lift += 0.01
        return lift

    # ------------------------------------------------------------- step --
    def __call__(self, world: GratingWorld) -> tuple[np.ndarray, int]:
        p, cmd = self.params, self.cmd
        t = world.time
        tempo = p.tempo
        el = t - self._t0
        stage = self._stage
        cmd.vel = np.zeros(3)
        cmd.force = np.zeros(3)
        cmd.force_axes = np.zeros(3, dtype=bool)
        cmd.stiffness_factor = np.ones(3)
        cmd.frame = self.frame

        if stage == "reach":
            a, b, lift = self._seg["a"], self._seg["b"], self._seg["lift"]
            dur = p.reach_time_s * tempo
            s, ds = min_jerk(el / dur)
            cmd.pos, dpos = lifted_arc(a, b, lift, s)
            cmd.vel = dpos * ds / dur
            cmd.quat = slerp(self.start_quat, self.grate_quat, s)
            if el >= dur:
                self._enter("approach", t, a=b)
        elif stage == "approach":
            a = self._seg["a"]
            b = self._top(0, p.hover_height_m)
            dur = p.approach_time_s * tempo
            s, ds = min_jerk(el / dur)
            cmd.pos, cmd.vel = a + s * (b - a), ds * (b - a) / dur
            cmd.quat = self.grate_quat
            if el >= dur + 0.1 * tempo:
                self.phase = 1
                self._start_descent(t)
        elif stage == "descend":  # quick descent to 1 cm above the surface
            a = self._seg["a"]
            b = self._top(self.pass_index, 0.01)
            dur = self._seg["dur"]
            s, ds = min_jerk(el / dur)
            cmd.pos, cmd.vel = a + s * (b - a), ds * (b - a) / dur
            cmd.quat = self.grate_quat
            if el >= dur:
                self._enter("guarded", t)
        elif stage == "guarded":  # slow descent until the contact force is felt
            z = 0.01 - p.approach_speed * el
            cmd.pos = self._top(self.pass_index, z)
            cmd.vel = -p.approach_speed * self.normal
            cmd.quat = self.grate_quat
            f_n = float(world.contacts.force_on_tool @ self.normal)
            if f_n > p.touch_force_n:
                self._enter("press", t, f0=f_n)
            elif z < -0.03:
                raise SimulationError(
                    f"teacher: no contact with the grater after descending to 3 cm below its "
                    f"surface (pass {self.pass_index}, t={t:.2f} s); scenario {world.scenario}")
        elif stage == "press":
            f_target = self._force(t)
            r = min(el / p.force_ramp_s, 1.0)
            r = 0.5 - 0.5 * math.cos(math.pi * r)
            f = self._seg["f0"] + r * (f_target - self._seg["f0"])
            self._grate_cmd(self.grater_point(p.stroke_start_x,
                                              self.realised.lateral_m[self.pass_index], 0.0),
                            np.zeros(3), f)
            if el >= p.press_time_s * tempo:
                self._enter("slide", t)
        elif stage == "slide":
            x, v, finished = self._stroke(el)
            y = self.realised.lateral_m[self.pass_index]
            self._grate_cmd(self.grater_point(x, y, 0.0), v * self.frame[:, 0], self._force(t))
            if finished:
                tip, _ = self._tip()
                self._enter("lift", t, h0=self._height(tip), f0=self._force(t))
        elif stage == "lift":
            dur = p.lift_time_s * tempo
            s, ds = min_jerk(el / dur)
            h0 = self._seg["h0"]
            h = h0 + s * (p.lift_height_m - h0)
            y = self.realised.lateral_m[self.pass_index]
            cmd.pos = self.grater_point(p.stroke_end_x, y, h)
            cmd.vel = ds * (p.lift_height_m - h0) / dur * self.normal
            cmd.quat = self.grate_quat
            # let the pressing force go over the first 0.1 s of the lift
            cmd.force = np.array([0.0, 0.0, -self._seg["f0"] * max(0.0, 1.0 - el / 0.1)])
            if el >= dur:
                if self.pass_index + 1 < p.n_passes:
                    self._enter("return", t)
                else:
                    self.phase = 2
                    trash_quat = quat_mul(shortest_arc(tool_z(self.grate_quat),
                                                  np.array([0.0, 0.0, -1.0])), self.grate_quat)
                    a = self.grater_point(p.stroke_end_x, y, p.lift_height_m)
                    self._enter("retreat", t, a=a, q1=trash_quat)
        elif stage == "return":
            dur = p.return_time_s * tempo
            s, ds = min_jerk(el / dur)
            i = self.pass_index
            a = self.grater_point(p.stroke_end_x, self.realised.lateral_m[i], p.lift_height_m)
            b = self._top(i + 1, p.lift_height_m)
            cmd.pos, cmd.vel = a + s * (b - a), ds * (b - a) / dur
            cmd.quat = self.grate_quat
            if el >= dur:
                self.pass_index += 1
                self._start_descent(t)
        elif stage == "retreat":  # straight off the grater before turning to the bowl
            a = self._seg["a"]
            b = a + p.retreat_m * self.normal
            dur = p.retreat_time_s * tempo
            s, ds = min_jerk(el / dur)
            cmd.pos, cmd.vel = a + s * (b - a), ds * (b - a) / dur
            cmd.quat = self.grate_quat
            if el >= dur:
                self._enter("trash", t, a=b, q0=self.grate_quat, q1=self._seg["q1"],
                            lift=self._clear_lift(b, self.bowl_target))
        elif stage == "trash":
            a, b, lift = self._seg["a"], self.bowl_target, self._seg["lift"]
            dur = p.trash_time_s * tempo
            s, ds = min_jerk(el / dur)
            cmd.frame = np.eye(3)
            cmd.pos, dpos = lifted_arc(a, b, lift, s)
            cmd.vel = dpos * ds / dur
            cmd.quat = slerp(self._seg["q0"], self._seg["q1"], s)
            if el >= dur:
                tip, vel = self._tip()
                near = np.linalg.norm(tip - b) < _SETTLE_DIST and np.linalg.norm(vel) < _SETTLE_SPEED
                if not near:
                    self._hold_since = None
                elif self._hold_since is None:
                    self._hold_since = t
                elif t - self._hold_since >= _SETTLE_TIME:
                    self.done = True
                if el >= dur + 3.0:
                    raise SimulationError(
                        f"teacher: the vegetable tip did not settle above the bowl within 3 s "
                        f"(t={t:.2f} s, tip {np.round(tip, 3)}, target {np.round(b, 3)}); "
                        f"scenario {world.scenario}")
        else:  # pragma: no cover
            raise AssertionError(stage)

        cmd.pos = cmd.pos + self._tremor(t)
        tau = self.ctl.torques(world.data, cmd, world.contacts.force_on_tool,
                               world.in_contact, world.dt)
        return tau, self.phase

    def _start_descent(self, t: float) -> None:
        tip, _ = self._tip()
        h = self._height(tip)
        self._enter("descend", t, a=self._top(self.pass_index, max(h, 0.01)),
                    dur=0.35 * self.params.tempo)

    def _grate_cmd(self, point: np.ndarray, vel: np.ndarray, force: float) -> None:
        """Tangent-plane impedance to ``point``, force control along the normal."""
        cmd = self.cmd
        cmd.pos, cmd.vel = point, vel
        cmd.quat = self.grate_quat
        cmd.stiffness_factor = np.array([1.0, 1.0, 0.0])
        cmd.force = np.array([0.0, 0.0, -force])
        cmd.force_axes = np.array([False, False, True])

    def _stroke(self, el: float) -> tuple[float, float, bool]:
        """Grater-frame x (m), speed (m/s) and whether the slide is over, at ``el`` s."""
        p = self.params
        v = p.stroke_speed * self.realised.speed_factor[self.pass_index] / p.tempo
        ramp = 0.15 * p.tempo
        length = p.stroke_end_x - p.stroke_start_x
        cruise = length / v - ramp  # cruise time: the two half-cosine ramps cover v * ramp
        x0 = p.stroke_start_x
        if el < ramp:
            s = el / ramp
            return x0 + v * ramp * (s - math.sin(math.pi * s) / math.pi) / 2, \
                v * (1 - math.cos(math.pi * s)) / 2, False
        if el < ramp + cruise:
            return x0 + v * ramp / 2 + v * (el - ramp), v, False
        s = min((el - ramp - cruise) / ramp, 1.0)
        x = x0 + v * ramp / 2 + v * cruise + v * ramp * (s + math.sin(math.pi * s) / math.pi) / 2
        return x, v * (1 + math.cos(math.pi * s)) / 2, s >= 1.0


def _estimated_duration(params: TeacherParams) -> float:
    p = params
    stroke = (p.stroke_end_x - p.stroke_start_x) / (p.stroke_speed * (1 - p.speed_jitter))
    per_pass = (0.35 + 0.01 / p.approach_speed + p.press_time_s + stroke + p.lift_time_s
                + p.return_time_s)
    return p.tempo * (p.reach_time_s + p.approach_time_s + 0.1 + p.n_passes * per_pass
                      + p.retreat_time_s + p.trash_time_s) + 0.3


def run_teacher(scenario: Scenario, params: TeacherParams, rng: np.random.Generator,
                trace_hz: float = TRACE_HZ) -> SimTrace:
    """Simulate one full demonstration and return its trace.

    Parameters
    ----------
    scenario : Scenario
    params : TeacherParams
    rng : numpy.random.Generator
        Per-pass variability and tremor; same state -> identical trace.
    trace_hz : float
        Trace rate, Hz.

    Returns
    -------
    SimTrace
        ``scenario`` holds ``scene`` (``dataclasses.asdict(scenario)``),
        ``teacher`` (``asdict(params)``), ``teacher_realised`` (the per-pass
        draws), ``material``, ``process``, ``stage_events``.

    Raises
    ------
    SimulationError
        On a MuJoCo warning, a failed touch-down, or if the demonstration has
        not stopped above the bowl within its expected duration + 20 s.
    """
    if scenario.vegetable not in MATERIALS:  # pragma: no cover - Scenario checks it
        raise ValueError(f"no material for vegetable {scenario.vegetable!r}")
    world = GratingWorld(scenario, trace_hz=trace_hz)
    teacher = Teacher(world, params, rng)
    budget = _estimated_duration(params) + 20.0
    try:
        world.run(teacher, max_time=budget)
    except SimulationError as exc:
        if teacher.done:  # pragma: no cover
            raise
        raise SimulationError(f"teacher run failed in stage {teacher.stage!r} "
                              f"(pass {teacher.pass_index}): {exc}") from exc
    info = {
        "teacher": dataclasses.asdict(params),
        "teacher_realised": dataclasses.asdict(teacher.realised),
        "stage_events": [[round(t, 6), s] for t, s in teacher.events],
    }
    return world.trace(info)
