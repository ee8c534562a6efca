"""The bulb in its socket: the documented resisting-torque profile, applied as the hinge's dry friction."""

import math

import numpy as np
import pytest

from lfdpipe.sim.hand.objects import (
    BULB_BREAK_PHI,
    BULB_TORQUE_END,
    BULB_TORQUE_START,
    BULB_TURN,
    THREAD_PITCH,
    bulb_depth,
    bulb_resisting_torque,
)
from lfdpipe.sim.hand.world import HandWorld


def test_the_profile_is_constant_then_rises_quadratically():
    assert bulb_resisting_torque(0.0) == pytest.approx(BULB_TORQUE_START)
    assert bulb_resisting_torque(0.5 * BULB_TURN) == pytest.approx(BULB_TORQUE_START)
    assert bulb_resisting_torque(BULB_BREAK_PHI * BULB_TURN) == pytest.approx(BULB_TORQUE_START)
    mid = (BULB_BREAK_PHI + 1.0) / 2 * BULB_TURN
    assert bulb_resisting_torque(mid) == pytest.approx(BULB_TORQUE_START + 0.25 * (BULB_TORQUE_END - BULB_TORQUE_START))
    assert bulb_resisting_torque(BULB_TURN) == pytest.approx(BULB_TORQUE_END)
    assert bulb_resisting_torque(2 * BULB_TURN) == pytest.approx(BULB_TORQUE_END)  # clipped
    a = np.linspace(0, BULB_TURN, 200)
    assert np.all(np.diff(bulb_resisting_torque(a)) >= 0)
    assert bulb_depth(BULB_TURN) == pytest.approx(THREAD_PITCH)


def _turned(angle: float, torque: float, seconds: float = 0.2) -> float:
    """How far (rad) a constant torque about the socket axis turns the free bulb from ``angle``."""
    w = HandWorld("bulb")  # pads 2 mm off the bulb: nothing touches it
    w.data.qpos[w.index.bulb_turn_qpos] = angle
    w.apply_object_wrench(torque=(0.0, 0.0, torque))
    idx = w.index

    def gravity_only(world):
        tau = np.zeros(16)
        tau[:] = world.data.qfrc_bias[idx.dof.ravel()]
        return tau

    w.run(gravity_only, seconds)
    assert not w.contacts.in_contact.any()
    return w.bulb_angle - angle


@pytest.mark.parametrize("phi", [0.3, 0.85, 0.95])
def test_the_bulb_turns_only_above_the_resisting_torque(phi):
    angle = phi * BULB_TURN
    tau = bulb_resisting_torque(angle)
    assert abs(_turned(angle, 0.9 * tau)) < 1e-4
    assert abs(_turned(angle, -0.9 * tau)) < 1e-4  # it resists either way
    moved = _turned(angle, 1.3 * tau, seconds=0.02)
    assert moved > 1e-3
    # the seat stops it: a joint limit, soft like every MuJoCo constraint (the free bulb, 1.7e-5 kg m^2,
    # hits it at up to ~ 30 rad/s here and sinks < 0.01 rad into it)
    assert angle + moved <= BULB_TURN + 0.01


def test_the_seat_stops_the_bulb():
    moved = _turned(0.99 * BULB_TURN, 2 * BULB_TORQUE_END, seconds=0.3)
    assert 0.99 * BULB_TURN + moved == pytest.approx(BULB_TURN, abs=5e-3)
    assert moved == pytest.approx(0.01 * BULB_TURN, abs=5e-3)
    assert math.isfinite(moved)
