"""The robot's controllers of Agravante et al.: the primitive FSM (x, y, φ_z), the vision PD (z, φ_x, eq. 11).

Both feed the admittance controller (eq. 1, :mod:`lfdpipe.transport.admittance`) through one
:class:`~lfdpipe.sim.transport.carriers.Reference`: :class:`TransportController` (the paper's system),
with switches for the evaluation's baselines (``vision=False``: the passive follower, haptics only;
``fsm=False``: the vision-only robot, which holds x, y, φ_z and is made stiff and force-blind by the caller,
:func:`robot_for_mode`). φ_y is compliant: ``φ_y,d`` is the start (level) value and its stiffness comes
from the spec (0 in the shipped specs).

Choices where the paper is open (``docs/joint-transport.md``):

- **FSM executor.** Haptic cues are read on the tared interaction wrench in the walking frame, low-passed
  with a first-order filter of ``cue_tau_s`` (0.05 s: the gait's oscillation would otherwise flicker
  across a threshold); a cue fires after its condition held ``hold_s`` continuously. A state's velocity
  ``v`` (walking frame) becomes the admittance reference ``Ẋ_d`` (world frame, rotated by the reference
  yaw), ``X_d`` its integral, ``Ẍ_d`` the ramp's slope. Ramps (accelerate/decelerate) start from the
  reference velocity on entry.
- **Vision PD (eq. 11).** The paper writes ``ż = K_p,x (x_d − x) − K_d,x ẋ`` but derives stability (eq. 9)
  for the plant ``X / Z_r = g / (l_t s²)`` in closed loop with ``Z_r = C(s) E(s)``, ``C = K_p + K_d s``: a
  position-level PD. We implement that one, which eq. 9–10 are about: ``z_d = z_0 + K_p,x (x_d − x̂) −
  K_d,x ẋ̂`` and ``φ_x,d = K_p,y (y_d − ŷ) − K_d,y ẏ̂``, with ``Ẋ_d`` their finite difference between camera
  updates and ``Ẍ_d = 0`` (as the paper). ``x̂, ẋ̂`` are the value and slope of a least-squares line
  through the last ``window`` (9, 0.27 s) visible camera samples: the paper's two-point difference amplifies the
  3 mm camera noise to ≈ 0.13 m/s at 30 Hz. Commands are clipped to ``|z_d − z_0| ≤ 0.12 m`` and
  ``|φ_x,d| ≤ 0.2 rad``. While the ball is not visible, the last command is held.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from lfdpipe.sim.transport.carriers import CameraSample
from lfdpipe.transport.spec import CUE_COMPONENTS, TransportSpec

__all__ = ["PrimitiveFsm", "TransportController", "VisionPd"]


class PrimitiveFsm:
    """Executes the spec's motion primitives: cue-driven transitions, the reference velocity of x, y, φ_z.

    Parameters
    ----------
    spec : TransportSpec
    cue_tau_s : float
        Time constant of the cue low-pass, s.
    """

    def __init__(self, spec: TransportSpec, cue_tau_s: float = 0.05):
        self.spec = spec
        self.cue_tau_s = float(cue_tau_s)
        self._out = {s.name: [t for t in spec.transitions if t.source == s.name] for s in spec.states}
        self._states = {s.name: s for s in spec.states}
        self.reset()

    def reset(self) -> None:
        self.state = self.spec.initial
        self.t_in = 0.0
        self.v = np.zeros(3)
        self._v_entry = np.zeros(3)
        self._filtered = np.zeros(6)
        self._held = {}
        self.transitions: list[tuple[float, str, str]] = []

    def update(self, t: float, dt: float, wrench: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Advance by ``dt`` s at time ``t`` s under the tared ``wrench`` (6,), walking frame.

        Returns the reference velocity ``(v_x m/s, v_y m/s, ω_z rad/s)`` and its rate of change (walking frame).
        """
        alpha = 1.0 - math.exp(-dt / self.cue_tau_s) if self.cue_tau_s > 0 else 1.0
        self._filtered += alpha * (np.asarray(wrench, dtype=float) - self._filtered)
        self.t_in += dt
        state = self._states[self.state]
        for k, tr in enumerate(self._out[self.state]):
            if tr.cue is None:
                fire = state.duration_s is not None and self.t_in >= state.duration_s
            else:
                value = self._filtered[CUE_COMPONENTS.index(tr.cue.component)]
                on = value > tr.cue.threshold if tr.cue.direction == "positive" else value < -tr.cue.threshold
                held = self._held.get(k, 0.0) + dt if on else 0.0
                self._held[k] = held
                fire = on and held >= tr.cue.hold_s
            if fire:
                self.transitions.append((t, self.state, tr.target))
                self.state, self.t_in, self._held = tr.target, 0.0, {}
                self._v_entry = self.v.copy()
                state = self._states[self.state]
                break
        target = np.array(state.velocity.as_tuple())
        if state.duration_s is not None and state.primitive in ("accelerate", "decelerate"):
            frac = min(self.t_in / state.duration_s, 1.0)
            v = self._v_entry + frac * (target - self._v_entry)
            acc = (target - self._v_entry) / state.duration_s if frac < 1.0 else np.zeros(3)
        else:
            v, acc = target, np.zeros(3)
        self.v = v
        return v, acc


class VisionPd:
    """The PD of eq. 11 (position-level, see the module docstring) from camera samples to ``z_d, φ_x,d``.

    Parameters
    ----------
    kp_x, kd_x, kp_y, kd_y : float
        Gains (eq. 10 signs: kp_x, kd_x > 0; kp_y, kd_y < 0).
    goal : (float, float)
        ``(x_d, y_d)``, m, table frame.
    z0 : float
        The grip height at the start, m.
    window : int
        Camera samples of the least-squares line.
    """

    Z_LIMIT_M = 0.12
    ROLL_LIMIT_RAD = 0.2

    def __init__(self, kp_x: float, kd_x: float, kp_y: float, kd_y: float, goal: tuple[float, float], z0: float,
                 window: int = 9):
        self.kp_x, self.kd_x, self.kp_y, self.kd_y = kp_x, kd_x, kp_y, kd_y
        self.goal = (float(goal[0]), float(goal[1]))
        self.z0 = float(z0)
        self.window = int(window)
        self._samples: list[tuple[float, float, float]] = []
        self._last: float | None = None
        self.z_d, self.roll_d = self.z0, 0.0
        self.vz_d, self.vroll_d = 0.0, 0.0
        self.ball = np.array([np.nan, np.nan])
        self.ball_vel = np.zeros(2)

    def update(self, sample: CameraSample | None) -> None:
        """Take the latest arrived camera sample (once per new sample; repeated ones are ignored)."""
        if sample is None or sample.t_capture == self._last:
            return
        self._last = sample.t_capture
        if not sample.visible:
            self.vz_d = self.vroll_d = 0.0
            return
        self._samples.append((sample.t_capture, float(sample.ball[0]), float(sample.ball[1])))
        self._samples = self._samples[-self.window:]
        arr = np.array(self._samples)
        if len(arr) >= 3:
            t = arr[:, 0] - arr[-1, 0]
            (sx, x0), (sy, y0) = np.polyfit(t, arr[:, 1], 1), np.polyfit(t, arr[:, 2], 1)
        else:
            sx = sy = 0.0
            x0, y0 = arr[-1, 1], arr[-1, 2]
        self.ball, self.ball_vel = np.array([x0, y0]), np.array([sx, sy])
        z = self.z0 + self.kp_x * (self.goal[0] - x0) - self.kd_x * sx
        roll = self.kp_y * (self.goal[1] - y0) - self.kd_y * sy
        z = float(np.clip(z, self.z0 - self.Z_LIMIT_M, self.z0 + self.Z_LIMIT_M))
        roll = float(np.clip(roll, -self.ROLL_LIMIT_RAD, self.ROLL_LIMIT_RAD))
        dt = (self._samples[-1][0] - self._samples[-2][0]) if len(self._samples) >= 2 else 0.0
        self.vz_d = (z - self.z_d) / dt if dt > 0 else 0.0
        self.vroll_d = (roll - self.roll_d) / dt if dt > 0 else 0.0
        self.z_d, self.roll_d = z, roll


class TransportController:
    """The reference of the robot's admittance: FSM on x, y, φ_z; vision PD on z, φ_x; φ_y level.

    Parameters
    ----------
    spec : TransportSpec
    fsm : bool
        False: x, y, φ_z hold the start pose (the vision-only baseline).
    vision : bool
        False: z and φ_x hold the start pose (the passive follower: haptics only).
    """

    def __init__(self, spec: TransportSpec, *, fsm: bool = True, vision: bool = True):
        self.spec, self.use_fsm, self.use_vision = spec, fsm, vision
        self.fsm = PrimitiveFsm(spec)

    def start(self, pose: np.ndarray) -> None:
        self.fsm.reset()
        self.x_d = np.array(pose, dtype=float)
        v = self.spec.vision
        self.pd = VisionPd(v.kp_x, v.kd_x, v.kp_y, v.kd_y, tuple(v.goal_m), z0=float(pose[2]))
        self._z0, self._roll0 = float(pose[2]), float(pose[3])

    def update(self, t: float, dt: float, wrench: np.ndarray, camera: CameraSample | None,
               pose: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        v_d, a_d = np.zeros(6), np.zeros(6)
        if self.use_fsm:
            v_w, a_w = self.fsm.update(t, dt, wrench)
            yaw = float(self.x_d[5])
            c, s = math.cos(yaw), math.sin(yaw)
            v_d[0], v_d[1], v_d[5] = c * v_w[0] - s * v_w[1], s * v_w[0] + c * v_w[1], v_w[2]
            a_d[0], a_d[1], a_d[5] = c * a_w[0] - s * a_w[1], s * a_w[0] + c * a_w[1], a_w[2]
            self.x_d[[0, 1, 5]] += dt * v_d[[0, 1, 5]]
        if self.use_vision:
            self.pd.update(camera)
            self.x_d[2], self.x_d[3] = self.pd.z_d, self._roll0 + self.pd.roll_d
            v_d[2], v_d[3] = self.pd.vz_d, self.pd.vroll_d
        return self.x_d.copy(), v_d, a_d

    def status(self) -> Mapping[str, float | str]:
        return {"fsm_state": self.fsm.state if self.use_fsm else "hold", "z_d": float(self.x_d[2]),
                "phi_x_d": float(self.x_d[3]), "ball_x_est": float(self.pd.ball[0]),
                "ball_y_est": float(self.pd.ball[1])}
