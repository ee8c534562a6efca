"""The two kinds of carrier, one interface: the robot (admittance, eq. 1) and a simulated human (impedance).

A carrier holds one end of the table. Every control step the world hands it a :class:`CarrierObservation`
(the wrench the table exerts on its grip, the table pose, the camera's latest ball sample, the true ball
position) and reads back its **hand pose** (6-vector ``x, y, z, φ_x, φ_y, φ_z``: m, world frame, then the
ZYX Euler angles of ``R = R_z(φ_z) R_y(φ_y) R_x(φ_x)``), which the world couples to the table end
(:class:`lfdpipe.sim.transport.world.CouplingSpec`). Both kinds integrate the same mass-spring-damper
(:class:`~lfdpipe.transport.admittance.AdmittanceFrame`) around a reference pose, on the **tared** wrench:
the wrench at the end of the world's settling (the table held level at rest) is subtracted, so each
carrier keeps carrying the share of the weight it held then (an F/T sensor tared at grasp; a human who
has taken the load).

- :class:`RobotCarrier`: the reference comes from a :class:`Reference` (the FSM + vision controller of
  :mod:`lfdpipe.transport.control`, or :class:`HoldReference`); the admittance output is the position
  command, tracked by a first-order lag (``tracking_tau_s``: the position-controlled HRP-2 underneath), with
  a :class:`Gait` disturbance added (walking in place or walking).
- :class:`HumanCarrier`: the reference is the person's own walking plan, an :class:`Intention` (stand,
  forward, stop, turn), followed with limited acceleration, and optionally the person's own ball goal
  (:class:`BallGoal`: a PD on their end height and roll from the ball they see). A person does not pull
  harder than ``max_force_n``: their reference stalls when it is that far (in force) ahead of their hand.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from lfdpipe.transport.admittance import AdmittanceFrame, AdmittanceParams

__all__ = ["INTENTION_PHASES", "BallGoal", "CameraSample", "Carrier", "CarrierObservation", "Gait", "HoldReference",
           "HumanCarrier", "Intention", "IntentionPhase", "Reference", "RobotCarrier", "draw_intention",
           "to_walking", "HUMAN_IMPEDANCE"]

#: The partner's intention phases (``/lfd/phase`` of a recording): forward speed m/s and turn rate rad/s are
#: per phase of an :class:`Intention`; ``stand`` and ``stop`` have both zero (``stand`` before walking).
INTENTION_PHASES = ("stand", "forward", "turn_left", "turn_right", "stop")

#: A person holding a table end with both hands (M kg / kg·m², B N·s/m / N·m·s/rad, K N/m / N·m/rad;
#: x, y, z, φ_x, φ_y, φ_z): stiff in translation (their walking plan), compliant in the wrists' roll and pitch.
HUMAN_IMPEDANCE = AdmittanceParams(mass=np.array([10.0, 10.0, 6.0, 0.5, 0.5, 0.8]),
                                   damping=np.array([120.0, 120.0, 150.0, 4.0, 4.0, 8.0]),
                                   stiffness=np.array([600.0, 600.0, 1500.0, 15.0, 10.0, 30.0]))


def to_walking(w: np.ndarray, yaw: float) -> np.ndarray:
    """A 6-vector (wrench or twist) with world axes, rotated by ``-yaw`` about z into the walking frame."""
    c, s = math.cos(yaw), math.sin(yaw)
    out = np.array(w, dtype=float)
    out[0], out[1] = c * w[0] + s * w[1], -s * w[0] + c * w[1]
    out[3], out[4] = c * w[3] + s * w[4], -s * w[3] + c * w[4]
    return out


@dataclass(frozen=True)
class CameraSample:
    """One ball detection as it reaches the robot.

    ``t_capture`` s (simulation clock), ``t_arrival = t_capture + latency`` s; ``ball`` shape (3,), m, table
    frame (noisy); ``visible`` False when the ball was outside the field of view (``ball`` is then NaN).
    """

    t_capture: float
    t_arrival: float
    ball: np.ndarray
    visible: bool


@dataclass(frozen=True, eq=False)
class CarrierObservation:
    """What a carrier senses at one control step (simulation time ``t``, s).

    Attributes
    ----------
    wrench : ndarray, shape (6,)
        Force N and torque N·m the table exerts on the grip, about the grip point, world axes.
    table_pos : ndarray, shape (3,); table_quat : ndarray, shape (4,)
        Table frame, world frame, (w, x, y, z).
    camera : CameraSample or None
        The latest sample that has arrived (the rear end's camera), ``None`` before the first.
    ball_table : ndarray, shape (3,)
        True ball centre, m, table frame (what a person sees; a person's :class:`BallGoal` delays it).
    """

    t: float
    wrench: np.ndarray
    table_pos: np.ndarray
    table_quat: np.ndarray
    camera: CameraSample | None
    ball_table: np.ndarray


class Carrier(Protocol):
    """The interface of a table carrier (see the module docstring)."""

    name: str
    kind: str  # "robot" or "human"

    def start(self, pose: np.ndarray, wrench0: np.ndarray) -> None:
        """Take over at the end of the settling: hand ``pose`` (6,), the settled ``wrench0`` (6,) to tare."""

    def control(self, dt: float, obs: CarrierObservation) -> None:
        """Advance the carrier's controller by ``dt`` s."""

    def hand(self) -> np.ndarray:
        """The hand pose (6,), world frame, ZYX Euler; the world couples it to the table end."""

    def status(self) -> Mapping[str, float | str]:
        """Per-sample state to record (numbers and labels), same keys every call."""


class Reference(Protocol):
    """A source of the robot's admittance reference ``X_d, Ẋ_d, Ẍ_d`` (world coordinates)."""

    def start(self, pose: np.ndarray) -> None:
        """Start at the robot's grip pose (6,)."""

    def update(self, t: float, dt: float, wrench: np.ndarray, camera: CameraSample | None,
               pose: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``wrench`` (6,): the tared interaction wrench in the walking frame; ``pose``: the admittance
        state ``X``. Returns ``(X_d, Ẋ_d, Ẍ_d)``, shape (6,) each."""

    def status(self) -> Mapping[str, float | str]:
        """Per-sample state to record."""


class HoldReference:
    """The reference that holds the start pose (a robot that only complies)."""

    def start(self, pose: np.ndarray) -> None:
        self._x = np.array(pose, dtype=float)

    def update(self, t, dt, wrench, camera, pose):
        z = np.zeros(6)
        return self._x, z, z

    def status(self) -> Mapping[str, float | str]:
        return {}


@dataclass(frozen=True)
class Gait:
    """Periodic disturbance of walking on the hand: vertical at the step frequency, lateral sway and roll at half.

    ``step_hz`` Hz; ``vertical_m``, ``lateral_m`` m and ``roll_rad`` rad amplitudes; ``phase`` rad. Offsets are
    in the walking frame and are added to the hand's position command.
    """

    step_hz: float = 1.25
    vertical_m: float = 0.004
    lateral_m: float = 0.008
    roll_rad: float = 0.004
    phase: float = 0.0

    def offset(self, t: float) -> np.ndarray:
        """Offset ``(dx, dy, dz, dφ_x, dφ_y, dφ_z)`` at time ``t`` s, walking frame."""
        w = 2.0 * math.pi * self.step_hz
        half = 0.5 * w * t + self.phase
        return np.array([0.0, self.lateral_m * math.sin(half), self.vertical_m * math.sin(w * t + 2 * self.phase),
                         self.roll_rad * math.sin(half), 0.0, 0.0])


class _Impedance:
    """Shared by both kinds: the tared mass-spring-damper, the tracking lag, the gait."""

    def __init__(self, params: AdmittanceParams, gait: Gait | None, tracking_tau_s: float):
        self.params, self.gait, self.tau = params, gait, float(tracking_tau_s)
        self.t = 0.0

    def _start(self, pose: np.ndarray, wrench0: np.ndarray) -> None:
        self.adm = AdmittanceFrame(self.params, pose)
        self.tare = np.array(wrench0, dtype=float)
        self._hand = np.array(pose, dtype=float)
        self._x0 = np.array(pose, dtype=float)
        self._off0 = self.gait.offset(0.0) if self.gait is not None else None
        self._alpha = None
        self.t = 0.0

    def _move(self, dt: float, f_world: np.ndarray, xd, vd, ad) -> None:
        x = self.adm.step(dt, f_world, xd, vd, ad)
        cmd = x.copy()
        if self.gait is not None:
            off = self.gait.offset(self.t) - self._off0
            yaw = float(x[5])
            c, s = math.cos(yaw), math.sin(yaw)
            cmd[0] += c * off[0] - s * off[1]
            cmd[1] += s * off[0] + c * off[1]
            cmd[2:] += off[2:]
        if self.tau > 0:
            if self._alpha is None or self._alpha[0] != dt:
                self._alpha = (dt, 1.0 - math.exp(-dt / self.tau))
            self._hand += (cmd - self._hand) * self._alpha[1]
        else:
            self._hand = cmd
        self.t += dt

    def hand(self) -> np.ndarray:
        return self._hand


class RobotCarrier(_Impedance):
    """The robot's grip: admittance (eq. 1) around a :class:`Reference`, position-controlled underneath.

    Parameters
    ----------
    params : AdmittanceParams
        M, B, K of eq. 1.
    reference : Reference
    gait : Gait or None
        The walking disturbance (the HRP-2 walks in place from the start, as in the paper's experiment).
    tracking_tau_s : float
        Time constant of the position tracking of the admittance output, s.
    haptics : bool
        False: the robot ignores its F/T sensor (the admittance and the reference see a zero wrench): a
        stiff position-controlled robot, the vision-only baseline.
    """

    kind = "robot"

    def __init__(self, params: AdmittanceParams, reference: Reference, gait: Gait | None = Gait(),
                 tracking_tau_s: float = 0.03, name: str = "robot", haptics: bool = True):
        super().__init__(params, gait, tracking_tau_s)
        self.reference, self.name, self.haptics = reference, name, bool(haptics)

    def start(self, pose: np.ndarray, wrench0: np.ndarray) -> None:
        self._start(pose, wrench0)
        self.reference.start(pose)
        self._f = np.zeros(6)

    def control(self, dt: float, obs: CarrierObservation) -> None:
        f = obs.wrench - self.tare if self.haptics else np.zeros(6)
        self._f = to_walking(f, float(self.adm.x[5]))
        xd, vd, ad = self.reference.update(obs.t, dt, self._f, obs.camera, self.adm.x)
        self._move(dt, f, xd, vd, ad)

    def status(self) -> Mapping[str, float | str]:
        return dict(self.reference.status())


@dataclass(frozen=True)
class IntentionPhase:
    """One phase of a person's walking plan: from ``t_start`` s, walk at ``speed`` m/s (forward, along their
    heading) turning at ``turn`` rad/s."""

    name: str
    t_start: float
    speed: float
    turn: float

    def to_dict(self) -> dict:
        return {"name": self.name, "t_start": self.t_start, "speed": self.speed, "turn": self.turn}


def limit_lead(ref: np.ndarray, vd: np.ndarray, x: np.ndarray, limit_m: float) -> None:
    """A person does not drag the table harder than their force limit: in place, the reference ``ref``
    (shape (6,), world frame, m and rad) is pulled back to within ``limit_m`` m of the hands' pose ``x`` in
    the plane, and then the planar reference velocity ``vd[:2]`` (m/s) is zeroed."""
    lead = ref[:2] - x[:2]
    dist = float(np.hypot(*lead))
    if dist > limit_m:
        ref[:2] = x[:2] + lead * (limit_m / dist)
        vd[:2] = 0.0


def check_phases(owner: str, phase_kind: str, phases, names: tuple[str, ...]) -> None:
    """A walking plan's phases (objects with ``name`` and ``t_start``, s): the first at 0, ``t_start``
    increasing, every name one of ``names``; else a ``ValueError`` naming ``<owner>.phases`` or
    ``<phase_kind>.name`` and what was expected."""
    if not phases or phases[0].t_start != 0.0:
        raise ValueError(f"{owner}.phases: expected phases with the first at t_start = 0")
    if any(b.t_start <= a.t_start for a, b in zip(phases, phases[1:])):
        raise ValueError(f"{owner}.phases: expected increasing t_start")
    for p in phases:
        if p.name not in names:
            raise ValueError(f"{phase_kind}.name: expected one of {names}, got {p.name!r}")


def phase_at(phases, t: float):
    """The phase of ``phases`` (checked by :func:`check_phases`) in effect at ``t`` s: the last one started
    by ``t``, the first before it starts."""
    starts = [p.t_start for p in phases]
    return phases[max(0, int(np.searchsorted(starts, t, side="right")) - 1)]


@dataclass(frozen=True)
class Intention:
    """A person's walking plan: phases in time order, the first at ``t_start = 0``; accelerations limited."""

    phases: tuple[IntentionPhase, ...]
    accel: float = 0.5  # m/s²
    turn_accel: float = 0.6  # rad/s²

    def __post_init__(self) -> None:
        check_phases("Intention", "IntentionPhase", self.phases, INTENTION_PHASES)

    def at(self, t: float) -> IntentionPhase:
        """The phase in effect at ``t`` s."""
        return phase_at(self.phases, t)

    def to_dict(self) -> dict:
        return {"phases": [p.to_dict() for p in self.phases], "accel": self.accel, "turn_accel": self.turn_accel}


def draw_intention(rng: np.random.Generator, duration_s: float, *, turns: bool = True,
                   speed: tuple[float, float] = (0.25, 0.45)) -> Intention:
    """A random walking plan over ``duration_s``: stand 1.5–3.5 s, forward 3–6 s, optionally a turn (left or
    right, 0.2–0.35 rad/s, 2–4 s, at 70 % of the speed) followed by forward 1.5–3 s, then stop; repeated
    while time is left (a second leg starts after a stop of 1.5–3 s).
    """
    phases: list[IntentionPhase] = []
    t = 0.0
    phases.append(IntentionPhase("stand", 0.0, 0.0, 0.0))
    t += float(rng.uniform(1.5, 3.5))
    while t < duration_s - 2.0:
        v = float(rng.uniform(*speed))
        phases.append(IntentionPhase("forward", t, v, 0.0))
        t += float(rng.uniform(3.0, 6.0))
        if turns and rng.random() < 0.6 and t < duration_s - 3.0:
            left = bool(rng.random() < 0.5)
            rate = float(rng.uniform(0.2, 0.35))
            phases.append(IntentionPhase("turn_left" if left else "turn_right", t, 0.7 * v, rate if left else -rate))
            t += float(rng.uniform(2.0, 4.0))
            phases.append(IntentionPhase("forward", t, v, 0.0))
            t += float(rng.uniform(1.5, 3.0))
        phases.append(IntentionPhase("stop", t, 0.0, 0.0))
        t += float(rng.uniform(1.5, 3.0))
    return Intention(tuple(phases))


@dataclass(frozen=True)
class BallGoal:
    """A person's own notion of where the ball should be, and how they act on it (equal collaboration).

    A PD from the ball they see (true position, ``delay_s`` late) to their end's height and roll, with the
    thin-beam signs of their end: raising the front end rolls the ball towards −x, so
    ``z_ref = z0 − kp_x (x_goal − x) + kd_x ẋ``; the roll acts as the robot's, ``φ_x,ref = kp_y (y_goal − y) −
    kd_y ẏ`` with ``kp_y, kd_y < 0``. ``goal_m`` (2,) m, table frame. Only for a front-end carrier.
    """

    goal_m: tuple[float, float] = (0.0, 0.0)
    kp_x: float = 0.4
    kd_x: float = 0.3
    kp_y: float = -0.3
    kd_y: float = -0.25
    delay_s: float = 0.2


class HumanCarrier(_Impedance):
    """A simulated person at a table end: impedance around their walking plan.

    Parameters
    ----------
    intention : Intention
        Their walking plan (speeds along their heading, world frame; the heading starts at their hand's yaw).
    params : AdmittanceParams
        Their impedance (:data:`HUMAN_IMPEDANCE` by default; the equal-collaboration case keeps it).
    ball_goal : BallGoal or None
        Their own ball goal, or ``None`` (a person who leaves the ball to the robot, as instructed in the paper).
    max_force_n : float
        Their walking reference stalls once it is ``max_force_n / K_x`` ahead of their hand, N.
    gait : Gait or None
        Their own walking bounce.
    """

    kind = "human"

    def __init__(self, intention: Intention, params: AdmittanceParams = HUMAN_IMPEDANCE, *,
                 ball_goal: BallGoal | None = None, max_force_n: float = 40.0, gait: Gait | None = None,
                 name: str = "human"):
        super().__init__(params, gait, 0.0)
        self.intention, self.ball_goal, self.max_force_n, self.name = intention, ball_goal, float(max_force_n), name
        self._seen: list[tuple[float, np.ndarray]] = []

    def start(self, pose: np.ndarray, wrench0: np.ndarray) -> None:
        self._start(pose, wrench0)
        self._ref = np.array(pose, dtype=float)
        self._speed, self._turn = 0.0, 0.0
        self._prev_ball: tuple[float, np.ndarray] | None = None
        self._phase = self.intention.at(0.0).name

    def control(self, dt: float, obs: CarrierObservation) -> None:
        phase = self.intention.at(obs.t)
        self._phase = phase.name
        it = self.intention
        self._speed += float(np.clip(phase.speed - self._speed, -it.accel * dt, it.accel * dt))
        self._turn += float(np.clip(phase.turn - self._turn, -it.turn_accel * dt, it.turn_accel * dt))
        vd = np.zeros(6)
        yaw = float(self._ref[5])
        vd[0], vd[1], vd[5] = self._speed * math.cos(yaw), self._speed * math.sin(yaw), self._turn
        ref = self._ref + dt * vd
        limit_lead(ref, vd, self.adm.x, self.max_force_n / float(self.params.stiffness[0]))
        self._ref = ref
        xd = ref.copy()
        if self.ball_goal is not None:
            xd[2], xd[3] = self._ball_task(obs)
        self._move(dt, obs.wrench - self.tare, xd, vd, np.zeros(6))

    def _ball_task(self, obs: CarrierObservation) -> tuple[float, float]:
        g = self.ball_goal
        self._seen.append((obs.t, np.array(obs.ball_table[:2], dtype=float)))
        while len(self._seen) > 1 and self._seen[1][0] <= obs.t - g.delay_s:
            self._seen.pop(0)
        t_seen, ball = self._seen[0]
        vel = np.zeros(2)
        if self._prev_ball is not None and t_seen > self._prev_ball[0]:
            vel = (ball - self._prev_ball[1]) / (t_seen - self._prev_ball[0])
        self._prev_ball = (t_seen, ball)
        ex, ey = g.goal_m[0] - ball[0], g.goal_m[1] - ball[1]
        z = self._x0[2] - g.kp_x * ex + g.kd_x * vel[0]
        roll = g.kp_y * ey - g.kd_y * vel[1]
        return z, float(np.clip(roll, -0.15, 0.15))

    def status(self) -> Mapping[str, float | str]:
        return {"phase": self._phase, "speed": self._speed, "turn": self._turn}


