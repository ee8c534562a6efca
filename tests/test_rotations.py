"""The hot-path single-rotation helpers of lfdpipe.rotations against scipy.spatial.transform."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from lfdpipe import rotations as R

TOL = 1e-12


def _quat(seed: int) -> np.ndarray:
    """A random non-unit quaternion (w, x, y, z), from the seed."""
    rng = np.random.default_rng(seed)
    return rng.normal(size=4) * rng.uniform(0.1, 10.0)


def _rot(q) -> Rotation:
    return Rotation.from_quat(np.asarray(q, dtype=float), scalar_first=True)


seeds = st.integers(0, 2**32 - 1)


@settings(max_examples=200, deadline=None)
@given(seeds, seeds)
def test_normalise_invert_and_compose_as_scipy(s1, s2):
    p, q = _quat(s1), _quat(s2)
    np.testing.assert_allclose(R.quat_normalized(q), _rot(q).as_quat(scalar_first=True), rtol=0, atol=TOL)
    pu, qu = R.quat_normalized(p), R.quat_normalized(q)
    np.testing.assert_allclose(R.quat_inverse(qu), _rot(q).inv().as_quat(scalar_first=True), rtol=0, atol=TOL)
    np.testing.assert_allclose(R.quat_multiply(pu, qu), (_rot(p) * _rot(q)).as_quat(scalar_first=True),
                               rtol=0, atol=TOL)


@settings(max_examples=200, deadline=None)
@given(seeds)
def test_matrix_rotvec_angle_and_twist_as_scipy(s):
    q = _quat(s)
    qu = R.quat_normalized(q)
    rot = _rot(q)
    np.testing.assert_allclose(R.quat_to_matrix(qu), rot.as_matrix(), rtol=0, atol=TOL)
    np.testing.assert_allclose(R.quat_to_rotvec(qu), rot.as_rotvec(), rtol=0, atol=TOL)
    np.testing.assert_allclose(R.quat_angle(qu), rot.magnitude(), rtol=0, atol=TOL)
    assert R.quat_twist_about_z(qu) == pytest.approx(R.twist_about_z(rot)[0], abs=TOL)


@settings(max_examples=200, deadline=None)
@given(seeds, st.sampled_from([1e-9, 1e-4, 9e-4, 1.1e-3, 0.5, 3.0, 6.0]))
def test_rotvec_round_trip_as_scipy_on_both_sides_of_the_small_angle_branch(s, scale):
    rng = np.random.default_rng(s)
    r = rng.normal(size=3)
    r *= scale / np.linalg.norm(r)
    np.testing.assert_allclose(R.rotvec_to_quat(r), Rotation.from_rotvec(r).as_quat(scalar_first=True),
                               rtol=0, atol=TOL)
    if scale < math.pi:  # the rotation vector is the canonical one: it comes back
        np.testing.assert_allclose(R.quat_to_rotvec(R.rotvec_to_quat(r)), r, rtol=0, atol=1e-11)


def test_canonical_sign_on_the_w_zero_boundary():
    for q in ([0.0, -1.0, 0.0, 0.0], [0.0, 0.0, -1.0, 0.0], [0.0, 0.0, 0.0, -1.0], [0.0, 0.6, -0.8, 0.0]):
        np.testing.assert_allclose(R.quat_to_rotvec(q), _rot(q).as_rotvec(), rtol=0, atol=TOL)


def test_identity_and_a_known_rotation():
    assert R.quat_multiply(R.QUAT_IDENTITY, R.QUAT_IDENTITY) == R.QUAT_IDENTITY
    q = R.rotvec_to_quat((0.0, 0.0, math.pi / 2))  # 90° about z: x -> y
    np.testing.assert_allclose(np.array(R.quat_to_matrix(q)) @ [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], atol=1e-15)
    assert R.quat_angle(q) == pytest.approx(math.pi / 2, abs=1e-15)
    assert R.quat_twist_about_z(q) == pytest.approx(math.pi / 2, abs=1e-15)
    with pytest.raises(ValueError, match="zero-norm"):
        R.quat_normalized((0.0, 0.0, 0.0, 0.0))


@settings(max_examples=100, deadline=None)
@given(seeds)
def test_matrix_apply_and_its_transpose_as_numpy(s):
    rng = np.random.default_rng(s)
    m, v = rng.normal(size=(3, 3)), rng.normal(size=3)
    np.testing.assert_allclose(R.matrix_apply(m.tolist(), v.tolist()), m @ v, rtol=0, atol=TOL)
    np.testing.assert_allclose(R.matrix_apply_transposed(m.tolist(), v.tolist()), m.T @ v, rtol=0, atol=TOL)


@settings(max_examples=200, deadline=None)
@given(seeds, st.sampled_from([None, 1e-7, 1.0]))
def test_shortest_arc_turns_a_onto_b_by_the_least_angle(s, flip):
    """``quat_shortest_arc(a, b)`` maps a onto b with angle acos(a·b) (the least), about an axis normal to both;
    also for nearly and exactly opposite vectors (``flip``: b = −a, tilted by that much)."""
    rng = np.random.default_rng(s)
    a = rng.normal(size=3)
    a /= np.linalg.norm(a)
    b = rng.normal(size=3) if flip is None else -a + flip * np.cross(a, rng.normal(size=3))
    b /= np.linalg.norm(b)
    q = R.quat_shortest_arc(tuple(a), tuple(b))
    rot = _rot(q)
    np.testing.assert_allclose(rot.apply(a), b, atol=1e-6)
    assert rot.magnitude() == pytest.approx(math.acos(np.clip(a @ b, -1, 1)), abs=1e-6)
    assert abs(rot.as_rotvec() @ a) < 1e-6 * max(1.0, rot.magnitude()) or flip is not None
