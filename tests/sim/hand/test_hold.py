"""The hand holds objects under gravity with the object-level impedance controller alone, and the
controller's stiffness shapes how far a push moves the object."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from lfdpipe.sim.hand.controller import ObjectImpedanceController, grasp_gains
from lfdpipe.sim.hand.objects import GLASS_MASS, OBJECTS
from lfdpipe.sim.hand.world import HandWorld, push_displacements

#: Bounds on the object's motion over the 2 s hold after SetGrasp (measured 0.01–0.3 mm and
#: <= 1.3 deg over the objects, docs/hand-world.md).
HOLD_DISPLACEMENT_M = 1e-3
HOLD_ROTATION_DEG = 2.0


def _hold(name: str, seconds: float = 2.0):
    w = HandWorld(name)
    c = ObjectImpedanceController(w.model, w.index, grasp_gains(name))
    w.close_grasp(c)
    start = w.step_count
    p0, r0 = w.object_pose()
    w.run(c, seconds)
    p, r = w.object_pose()
    rot = np.degrees(np.linalg.norm(Rotation.from_matrix(r @ r0.T).as_rotvec()))
    return w, float(np.linalg.norm(p - p0)), float(rot), start


def test_the_hand_holds_the_glass_for_two_seconds():
    w, disp, rot, start = _hold("glass")
    assert disp < HOLD_DISPLACEMENT_M
    assert rot < HOLD_ROTATION_DEG
    tr = w.trace()
    held = tr.t >= start * w.dt
    # the three pads touched throughout, within the friction cone, the ring finger never
    assert tr.tip_contact[held, :3].all() and not tr.tip_contact[:, 3].any()
    assert np.nanmax(np.linalg.norm(tr.tip_tangential_force[held, :3], axis=2) / tr.tip_normal_force[held, :3]) < 0.9
    # the trace: 240 Hz, object pose, joints, contacts
    assert tr.rate_hz == 240.0 and np.allclose(np.diff(tr.t), 1 / 240)
    n = len(tr.t)
    assert n == pytest.approx(w.time * 240, abs=1)
    assert tr.object_pos.shape == (n, 3) and tr.object_quat.shape == (n, 4)
    assert tr.joint_pos.shape == (n, 16) and tr.tip_point.shape == (n, 4, 3)
    assert np.all(np.abs(tr.joint_torque) <= 0.7 + 1e-12)
    # the fingertip sensors carry the glass: the forces on the pads sum to its weight, pointing down
    on_pads = w.contacts.force[:3].sum(axis=0)
    np.testing.assert_allclose(on_pads, [0.0, 0.0, -9.81 * GLASS_MASS], atol=0.03 * 9.81 * GLASS_MASS)
    np.testing.assert_allclose(np.linalg.norm(tr.tip_normal[held, :3], axis=2), 1.0)


@pytest.mark.parametrize("name", [o for o in OBJECTS if o != "glass"])
def test_the_hand_holds_every_object(name):
    _, disp, rot, _ = _hold(name)
    assert disp < HOLD_DISPLACEMENT_M
    assert rot < HOLD_ROTATION_DEG


def test_a_push_moves_the_glass_less_along_the_stiffer_axis():
    # K = diag(100, 400, 300) N/m in the reference frame, then x and y swapped: measured realised
    # stiffness ~ (156, 416, 313) N/m (the grasp adds ~ 50 N/m), so a 0.3 N push moves the glass
    # ~ 2.7 times farther along the soft axis
    soft_x = push_displacements("glass", (100.0, 400.0, 300.0))
    soft_y = push_displacements("glass", (400.0, 100.0, 300.0))
    assert np.all(soft_x > 0) and np.all(soft_y > 0)
    assert soft_x[0] / soft_x[1] > 2.0
    assert soft_y[1] / soft_y[0] > 2.0
    # the commanded stiffness is realised within 60 % (the grasp only adds stiffness)
    for d, k in ((soft_x, (100.0, 400.0, 300.0)), (soft_y, (400.0, 100.0, 300.0))):
        realised = 0.3 / d
        assert np.all(realised > 0.9 * np.array(k)) and np.all(realised < 1.6 * np.array(k))
