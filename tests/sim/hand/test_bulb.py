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
    # the seat is a soft limit (SEAT_SOLREF): the free bulb, driven by 0.2 N m against the hard thread
    # friction (THREAD_SOLREF / THREAD_SOLIMP), sits 5.3 mrad into it
    assert 0.99 * BULB_TURN + moved == pytest.approx(BULB_TURN, abs=7e-3)
    assert moved == pytest.approx(0.01 * BULB_TURN, abs=7e-3)
    assert math.isfinite(moved)


def _turn_with_constant_stiffness(phi: float, k_rot: float = 0.057, target_deg: float = 60.0) -> float:
    """Degrees the bulb turns when the controller's reference turns ``target_deg`` about the socket axis
    over 1 s (then held 0.3 s), from progress ``phi``, with the paper's k_ry = 1e-3 N m/deg = 0.057 N m/rad
    about the axis and no other object stiffness (Algorithm 1's parameters)."""
    import mujoco

    from lfdpipe.sim.hand.controller import ObjectImpedanceController, grasp_gains

    w = HandWorld("bulb")
    w.data.qpos[w.index.bulb_turn_qpos] = phi * BULB_TURN
    mujoco.mj_forward(w.model, w.data)
    gains = grasp_gains("bulb", k_trans=(0.0, 0.0, 0.0), d_trans=(1.0, 1.0, 1.0), k_rot=(0.0, 0.0, k_rot),
                        d_rot=(0.0, 0.0, 0.004))
    c = ObjectImpedanceController(w.model, w.index, gains)
    w.close_grasp(c)
    a0, q0 = w.bulb_angle, c.ref_quat.copy()
    n = round(1.0 / w.dt)
    target = math.radians(target_deg)
    for i in range(n + round(0.3 / w.dt)):
        th = target * min(1.0, (i + 1) / n)  # about world +z, the screwing direction
        mujoco.mju_mulQuat(c.ref_quat, np.array([math.cos(th / 2), 0.0, 0.0, math.sin(th / 2)]), q0)
        w.step(c)
    assert w.contacts.in_contact[:3].all()
    return math.degrees(w.bulb_angle - a0)


def test_a_constant_stiffness_turns_the_bulb_early_and_stalls_late():
    early = _turn_with_constant_stiffness(0.1)   # resisting 0.01 N m
    late = _turn_with_constant_stiffness(0.97)   # resisting 0.075 N m
    assert early > 45.0
    assert late < 0.3 * early


def test_regrasping_turns_the_bulb_step_by_step():
    """Algorithm 1's loop body twice: SetGrasp, turn the reference 60 deg, open, back to InitialGrasp()."""
    import mujoco

    from lfdpipe.sim.hand.controller import ObjectImpedanceController, grasp_gains

    w = HandWorld("bulb")
    c = ObjectImpedanceController(w.model, w.index, grasp_gains(
        "bulb", k_trans=(0.0, 0.0, 0.0), d_trans=(1.0, 1.0, 1.0), k_rot=(0.0, 0.0, 0.057), d_rot=(0.0, 0.0, 0.004)))
    turns = []
    for _ in range(2):
        w.close_grasp(c)
        a0, q0 = w.bulb_angle, c.ref_quat.copy()
        n = round(1.0 / w.dt)
        for i in range(n + round(0.3 / w.dt)):
            th = math.radians(60.0) * min(1.0, (i + 1) / n)
            mujoco.mju_mulQuat(c.ref_quat, np.array([math.cos(th / 2), 0.0, 0.0, math.sin(th / 2)]), q0)
            w.step(c)
        a1 = w.bulb_angle
        w.open_to_pregrasp()
        assert not w.contacts.in_contact.any()
        assert abs(w.bulb_angle - a1) < math.radians(1.0)  # opening leaves the bulb where it is
        turns.append(math.degrees(w.bulb_angle - a0))
        np.testing.assert_allclose(w.data.qpos[w.index.qpos], w.pregrasp_qpos, atol=0.02)
    assert all(t > 45.0 for t in turns)
