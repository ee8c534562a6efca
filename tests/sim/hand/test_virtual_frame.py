"""Eq. 7–8: the virtual object frame of three contact points, and the wrench distribution."""

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from lfdpipe.sim.hand.controller import distribute_wrench, virtual_frame


def test_known_points():
    p = np.array([[0.0, 0.0, 0.0], [0.5, 1.0, 0.0], [1.0, 0.0, 0.0]])
    origin, rot = virtual_frame(p)
    np.testing.assert_allclose(origin, [0.5, 1 / 3, 0.0])
    np.testing.assert_allclose(rot[:, 0], [1, 0, 0])     # r_x along p3 - p1
    np.testing.assert_allclose(rot[:, 2], [0, 0, -1])    # r_z along (p2 - p1) x r_x
    np.testing.assert_allclose(rot[:, 1], [0, -1, 0])    # r_y = r_z x r_x
    assert np.linalg.det(rot) == pytest.approx(1.0)


def test_equilateral_tripod_centre():
    a = np.radians([0.0, 120.0, 240.0])
    p = np.column_stack([0.04 * np.cos(a), 0.04 * np.sin(a), np.full(3, -0.1)])
    origin, rot = virtual_frame(p)
    np.testing.assert_allclose(origin, [0, 0, -0.1], atol=1e-15)
    np.testing.assert_allclose(np.abs(rot[:, 2]), [0, 0, 1], atol=1e-12)  # normal to the contact plane


def test_degenerate_points_raise():
    with pytest.raises(ValueError, match="collinear"):
        virtual_frame([[0, 0, 0], [1, 1, 1], [2, 2, 2]])
    with pytest.raises(ValueError, match="coincide"):
        virtual_frame([[0, 0, 0], [1, 0, 0], [0, 0, 0]])


coord = st.floats(-0.1, 0.1, allow_nan=False)
point = st.tuples(coord, coord, coord)


def _well_shaped(p: np.ndarray) -> bool:
    sides = [np.linalg.norm(p[i] - p[j]) for i, j in ((0, 1), (1, 2), (0, 2))]
    area = 0.5 * np.linalg.norm(np.cross(p[1] - p[0], p[2] - p[0]))
    return min(sides) > 1e-3 and area > 1e-2 * max(sides) ** 2


@settings(max_examples=60, deadline=None)
@given(pts=st.tuples(point, point, point), quat=st.tuples(*[st.floats(-1, 1)] * 4),
       shift=st.tuples(coord, coord, coord))
def test_the_frame_moves_with_a_rigid_transform(pts, quat, shift):
    p = np.array(pts)
    q = np.array(quat)
    assume(_well_shaped(p) and np.linalg.norm(q) > 0.1)
    rigid = Rotation.from_quat(q / np.linalg.norm(q))
    t = np.array(shift)
    o, r = virtual_frame(p)
    o2, r2 = virtual_frame(rigid.apply(p) + t)
    np.testing.assert_allclose(o2, rigid.apply(o) + t, atol=1e-12)
    np.testing.assert_allclose(r2, rigid.as_matrix() @ r, atol=1e-9)
    np.testing.assert_allclose(r.T @ r, np.eye(3), atol=1e-12)
    assert np.linalg.det(r) == pytest.approx(1.0)


@settings(max_examples=40, deadline=None)
@given(pts=st.tuples(point, point, point), f=st.tuples(coord, coord, coord), tau=st.tuples(coord, coord, coord))
def test_the_distributed_forces_make_the_wrench(pts, f, tau):
    p = np.array(pts)
    assume(_well_shaped(p))
    r = p - p.mean(axis=0)
    forces = distribute_wrench(np.array(f), 1e-2 * np.array(tau), r)
    np.testing.assert_allclose(forces.sum(axis=0), f, atol=1e-12)
    np.testing.assert_allclose(np.cross(r, forces).sum(axis=0), 1e-2 * np.array(tau), atol=1e-9)
