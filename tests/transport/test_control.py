"""The FSM executor (haptic cues → primitives) and the vision PD (eq. 11 signs) on synthetic inputs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from lfdpipe.sim.transport.carriers import CameraSample
from lfdpipe.transport.control import PrimitiveFsm, VisionPd
from lfdpipe.transport.spec import load_spec

SPEC = load_spec(Path(__file__).resolve().parents[1] / "fixtures" / "transport" / "hand_spec.json")


def _drive(fx_of_t, duration, dt=0.002, tz_of_t=lambda t: 0.0):
    fsm = PrimitiveFsm(SPEC)
    vs = []
    for k in range(int(round(duration / dt))):
        t = k * dt
        v, _a = fsm.update(t, dt, np.array([fx_of_t(t), 0, 0, 0, 0, tz_of_t(t)]))
        vs.append(v.copy())
    return fsm, np.array(vs)


def test_a_pull_held_long_enough_starts_the_walk_and_a_push_stops_it():
    fsm, v = _drive(lambda t: 10.0 if 1.0 <= t < 1.5 else (-10.0 if 4.0 <= t < 4.5 else 0.0), 7.0)
    names = [(round(t, 2), a, b) for t, a, b in fsm.transitions]
    assert [n[1:] for n in names] == [("stop", "accelerate"), ("accelerate", "walk"), ("walk", "decelerate"),
                                      ("decelerate", "stop")]
    t_start = names[0][0]
    assert 1.15 < t_start < 1.3  # hold 0.15 s, plus the 0.05 s cue filter
    assert v[int(3.0 / 0.002), 0] == pytest.approx(0.3)  # constant after the 0.8 s ramp
    mid = int((t_start + 0.4) / 0.002)
    assert 0.1 < v[mid, 0] < 0.2  # half-way up the ramp
    assert v[-1, 0] == 0.0


def test_a_short_pull_does_not_fire():
    fsm, v = _drive(lambda t: 10.0 if 1.0 <= t < 1.08 else 0.0, 3.0)
    assert fsm.transitions == [] and np.all(v == 0.0)


def test_a_yaw_torque_while_walking_turns():
    fsm, v = _drive(lambda t: 10.0 if 0.5 <= t < 1.0 else 0.0, 5.0, tz_of_t=lambda t: 6.0 if 3.0 <= t < 3.5 else 0.0)
    assert ("walk", "turn_left") in [(a, b) for _t, a, b in fsm.transitions]
    assert v[-1, 2] == pytest.approx(0.25)


def _pd_after(ball_xy, vel=(0.0, 0.0)):
    pd = VisionPd(0.6, 0.45, -0.5, -0.35, (0.15, 0.0), z0=0.8)
    for k in range(6):
        t = k / 30
        pd.update(CameraSample(t, t + 0.06, np.array([ball_xy[0] + vel[0] * t, ball_xy[1] + vel[1] * t, 0.03]), True))
    return pd


def test_vision_pd_signs_follow_eq11():
    near = _pd_after((0.05, 0.0))  # ball short of the goal (towards the robot): raise the robot's end
    assert near.z_d > 0.8 and near.z_d == pytest.approx(0.8 + 0.6 * 0.10, abs=1e-9)
    left = _pd_after((0.15, 0.08))  # ball at +y: lift the +y edge (φ_x > 0) so it rolls back to y = 0
    assert left.roll_d == pytest.approx(-0.5 * (0.0 - 0.08), abs=1e-9) and left.roll_d > 0
    moving = _pd_after((0.15, 0.0), vel=(0.2, 0.0))  # rolling towards the partner: the derivative brakes it
    assert moving.ball_vel[0] == pytest.approx(0.2, abs=1e-9) and moving.z_d < 0.8


def test_lost_ball_holds_the_last_command():
    pd = _pd_after((0.05, 0.0))
    z = pd.z_d
    pd.update(CameraSample(1.0, 1.06, np.full(3, np.nan), False))
    assert pd.z_d == z and pd.vz_d == 0.0
