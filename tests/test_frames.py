"""Frame transforms: round trips and known cases."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from lfdpipe.frames import FrameView, from_frame, to_frame


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_to_frame_and_back_is_identity(seed):
    rng = np.random.default_rng(seed)
    n = 7
    obj_pos, ee_pos = rng.normal(size=(n, 3)), rng.normal(size=(n, 3))
    obj_q = Rotation.random(n, random_state=rng).as_quat(scalar_first=True)
    ee_q = Rotation.random(n, random_state=rng).as_quat(scalar_first=True)
    force, torque = rng.normal(size=(n, 3)), rng.normal(size=(n, 3))
    view = to_frame(obj_pos, obj_q, ee_pos, ee_q, force, torque)
    back = from_frame(obj_pos, obj_q, view)
    np.testing.assert_allclose(back.pos, ee_pos, atol=1e-12)
    np.testing.assert_allclose(back.force, force, atol=1e-12)
    np.testing.assert_allclose(back.torque, torque, atol=1e-12)
    angle = (Rotation.from_quat(back.quat, scalar_first=True) * Rotation.from_quat(ee_q, scalar_first=True).inv())
    np.testing.assert_allclose(angle.magnitude(), 0, atol=1e-9)


def test_known_case_object_rotated_90_degrees_about_z():
    obj_pos = np.array([[1.0, 0.0, 0.0]])
    obj_q = Rotation.from_euler("z", 90, degrees=True).as_quat(scalar_first=True)[None]
    view = to_frame(obj_pos, obj_q, np.array([[1.0, 1.0, 0.0]]), np.array([[1.0, 0, 0, 0]]),
                    np.array([[0.0, 5.0, 0.0]]), np.zeros((1, 3)))
    # the EE is 1 m along base y = the object's x axis; a force along base y is along object x
    np.testing.assert_allclose(view.pos, [[1.0, 0.0, 0.0]], atol=1e-12)
    np.testing.assert_allclose(view.force, [[5.0, 0.0, 0.0]], atol=1e-12)
    assert isinstance(view, FrameView)


def test_twist_about_z_recovers_the_twist_of_a_swing_twist_product():
    from lfdpipe.rotations import twist_about_z

    rng = np.random.default_rng(3)
    tau = rng.uniform(-3.0, 3.0, 50)
    swing = Rotation.from_rotvec(np.column_stack([rng.uniform(-1, 1, 50), rng.uniform(-1, 1, 50), np.zeros(50)]))
    rel = swing * Rotation.from_rotvec(np.column_stack([np.zeros(50), np.zeros(50), tau]))
    got = twist_about_z(rel)
    # taking the twist out leaves a pure swing: the same z direction, no twist left
    untwisted = rel * Rotation.from_rotvec(np.column_stack([np.zeros(50), np.zeros(50), -got]))
    np.testing.assert_allclose(twist_about_z(untwisted), 0.0, atol=1e-9)
    np.testing.assert_allclose(untwisted.apply([0, 0, 1.0]), rel.apply([0, 0, 1.0]), atol=1e-12)
    np.testing.assert_allclose(twist_about_z(Rotation.from_rotvec(np.outer(tau, [0, 0, 1.0]))), tau, atol=1e-12)
