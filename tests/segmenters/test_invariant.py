"""Transform-invariant features (lfdpipe.segmenters.invariant): invariance under random rigid transforms,
time rescaling and spatial scaling (hypothesis), and what they are not invariant to."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.interpolate import CubicSpline
from scipy.spatial.transform import Rotation, Slerp

from lfdpipe.errors import InputError
from lfdpipe.primitives import generate_series
from lfdpipe.rotations import rotation_from_wxyz, rotation_to_wxyz
from lfdpipe.evaluate.segmentation import label_metrics
from lfdpipe.segmenters.invariant import (body_velocities, covariance_spectrum, differential_invariants,
                                          group_segments, invariant_features, segment_descriptor, spectral_distance,
                                          speed_scale, tool_displacement)

DT = 0.01
SERIES = generate_series(3, 1, 21, orientation="rigid")[0]   # noisy, 6 instances, 17-20 s
POS, QUAT = SERIES.pos, SERIES.quat

unit_quat = st.lists(st.floats(-1, 1), min_size=4, max_size=4).filter(lambda q: np.linalg.norm(q) > 0.2)
translation = st.lists(st.floats(-2, 2), min_size=3, max_size=3)


def transformed(pos, quat, q_g, t_g):
    """The motion under the world transform (R_g, t_g): ``p → R_g p + t_g``, ``q → R_g q``."""
    g = Rotation.from_quat(q_g)
    return g.apply(pos) + np.asarray(t_g), rotation_to_wxyz(g * rotation_from_wxyz(quat))


def curve(u):
    """A smooth test motion by path parameter u (rad): a wobbling helix (curvature 17-21 1/m), the tool
    nodding and turning."""
    pos = np.column_stack([0.05 * np.cos(u), 0.05 * np.sin(u), 0.01 * u + 0.005 * np.sin(2 * u)])
    rot = Rotation.from_rotvec(np.column_stack([0.3 * np.sin(u), np.zeros_like(u), 0.5 * u]))
    return pos, rotation_to_wxyz(rot)


# ------------------------------------------------------------------ rigid transforms


@settings(max_examples=25, deadline=None)
@given(q_g=unit_quat, t_g=translation, normalize=st.booleans())
def test_body_velocities_are_invariant_to_a_rigid_transform_of_the_world(q_g, t_g, normalize):
    pos2, quat2 = transformed(POS, QUAT, q_g, t_g)
    a = body_velocities(POS, QUAT, DT, normalize=normalize)
    b = body_velocities(pos2, quat2, DT, normalize=normalize)
    assert a.shape == (POS.shape[0], 6)
    assert np.allclose(a, b, atol=1e-8, rtol=1e-8)


@settings(max_examples=25, deadline=None)
@given(q_g=unit_quat, t_g=translation)
def test_differential_invariants_are_invariant_to_a_rigid_transform(q_g, t_g):
    pos2, _ = transformed(POS, QUAT, q_g, t_g)
    a, b = differential_invariants(POS, DT), differential_invariants(pos2, DT)
    assert a.shape == (POS.shape[0], 3)
    # torsion is set to 0 below min_curvature, both below min_speed: a sample at a threshold may fall either side
    near = (np.abs(a[:, 1] - 10.0) < 1e-6) | (np.abs(a[:, 0] - 0.01) < 1e-9)
    assert np.allclose(a[~near], b[~near], atol=1e-6, rtol=1e-7)


def test_a_mirror_flips_the_torsion_only():
    mirrored = POS * [1.0, 1.0, -1.0]
    a, b = differential_invariants(POS, DT), differential_invariants(mirrored, DT)
    assert np.allclose(a[:, :2], b[:, :2], atol=1e-6) and np.allclose(a[:, 2], -b[:, 2], atol=1e-6)


@settings(max_examples=10, deadline=None)
@given(q_m=unit_quat)
def test_body_velocities_turn_with_the_tools_mounting_and_their_norms_do_not(q_m):
    m = Rotation.from_quat(q_m)
    mounted = rotation_to_wxyz(rotation_from_wxyz(QUAT) * m)
    a, b = body_velocities(POS, QUAT, DT), body_velocities(POS, mounted, DT)
    assert np.allclose(m.inv().apply(a[:, :3]), b[:, :3], atol=1e-9)
    assert np.allclose(np.linalg.norm(a[:, 3:], axis=1), np.linalg.norm(b[:, 3:], axis=1), atol=1e-7)


# ------------------------------------------------------------------ time rescaling


def resampled_features(c, fn):
    """Features of the curve performed at speed factor c, on the c = 1 run's path parameter: (a, b), interior."""
    u_end = 4 * np.pi
    t_a = np.arange(0, u_end, DT)
    t_b = np.arange(0, u_end / c, DT)
    a, b = fn(*curve(t_a)), fn(*curve(c * t_b))
    u_b = c * t_b
    inner = (u_b > 0.6 * max(c, 1)) & (u_b < u_end - 0.6 * max(c, 1))
    a_at_b = np.column_stack([np.interp(u_b[inner], t_a, a[:, j]) for j in range(a.shape[1])])
    return a_at_b, b[inner]


@settings(max_examples=10, deadline=None)
@given(c=st.floats(0.5, 2.0))
def test_speed_normalised_body_velocities_are_equal_under_a_time_rescaling(c):
    a, b = resampled_features(c, lambda p, q: body_velocities(p, q, DT, normalize=True))
    assert np.abs(a - b).max() < 0.01 * np.abs(a).max()
    raw_a, raw_b = resampled_features(c, lambda p, q: body_velocities(p, q, DT))
    if abs(c - 1) > 0.1:   # unnormalised, they scale with the speed
        assert np.median(np.linalg.norm(raw_b[:, :3], axis=1) / np.linalg.norm(raw_a[:, :3], axis=1)) == (
            pytest.approx(c, rel=1e-3))


@settings(max_examples=10, deadline=None)
@given(c=st.floats(0.5, 2.0))
def test_curvature_torsion_and_normalised_speed_are_equal_under_a_time_rescaling(c):
    # noise-free: a short window, so that its smoothing bias (which does depend on the speed) stays small
    a, b = resampled_features(c, lambda p, q: differential_invariants(p, DT, window_s=0.2, normalize=True))
    assert np.allclose(a, b, rtol=0.01, atol=0.01 * np.abs(a).max(axis=0))


# ------------------------------------------------------------------ segment descriptor


def instance(series, j):
    sl = series.instance_slice(j)
    return series.pos[sl], series.quat[sl]


def rescaled(pos, quat, c, a, q_g, t_g):
    """The segment performed at speed factor c (resampled), its path scaled by a about its start, then
    moved by (R_g, t_g)."""
    t = np.arange(pos.shape[0]) * DT
    t_new = np.minimum(np.arange(0, t[-1] / c, DT) * c, t[-1])  # rounding may pass the last sample
    p = CubicSpline(t, pos)(t_new)
    q = rotation_to_wxyz(Slerp(t, rotation_from_wxyz(quat))(t_new))
    p = p[0] + a * (p - p[0])
    return transformed(p, q, q_g, t_g)


CLEAN = generate_series(2, 3, 2)
BY_PMC = {}        # one measured (noisy) instance per PMC
NOISE_FREE = {}    # the same instances without the measurement noise
for _s in CLEAN:
    for _j, _inst in enumerate(_s.instances):
        BY_PMC.setdefault(_inst.pmc, instance(_s, _j))
        NOISE_FREE.setdefault(_inst.pmc, (_s.clean_pos[_s.instance_slice(_j)], _s.clean_quat[_s.instance_slice(_j)]))


@settings(max_examples=20, deadline=None)
@given(q_g=unit_quat, t_g=translation, c=st.floats(0.6, 1.6), a=st.floats(0.5, 2.0),
       pmc=st.sampled_from(sorted(BY_PMC)))
def test_the_segment_descriptor_is_invariant_to_rigid_transforms_and_scaling_in_space_and_time(q_g, t_g, c, a, pmc):
    pos, quat = BY_PMC[pmc]
    d = segment_descriptor(pos, quat, DT)
    d2 = segment_descriptor(*rescaled(pos, quat, c, a, q_g, t_g), DT)
    assert d.shape == (6,)
    assert np.abs(d - d2).max() < 0.02


@settings(max_examples=20, deadline=None)
@given(q_g=unit_quat, t_g=translation, c=st.floats(0.6, 1.6), a=st.floats(0.5, 2.0),
       pmc=st.sampled_from(sorted(BY_PMC)))
def test_the_tool_displacement_is_invariant_to_moving_the_whole_scene_and_to_scaling(q_g, t_g, c, a, pmc):
    # noise-free: the measurement noise's share of the path length changes with the resampling (on the
    # noisy pure screw, whose path is short, by up to 0.055 over c in [0.6, 1.6]), which is no property
    # of the descriptor; the smoothing's bias stays below 0.006
    pos, quat = NOISE_FREE[pmc]
    d = tool_displacement(pos, quat, DT)
    d2 = tool_displacement(*rescaled(pos, quat, c, a, q_g, t_g), DT)
    assert d.shape == (3,) and np.linalg.norm(d) <= 1 + 1e-9
    assert np.abs(d - d2).max() < 0.01


def test_the_tool_displacement_tells_an_approach_from_its_retreat_and_is_zero_at_rest():
    """A straight move along the tool's axis and the same move back: the path descriptor cannot
    tell them apart (same line), the displacement in the tool's frame can (+1 and -1 along it)."""
    u = np.linspace(0.0, 1.0, 200)[:, None]
    tool = Rotation.from_rotvec([0.3, -0.2, 1.0])
    axis = tool.apply([0.0, 0.0, 1.0])
    quat = np.repeat(rotation_to_wxyz(tool)[None], 200, axis=0)
    go = 0.2 * u * axis
    back = go[::-1]
    assert np.abs(segment_descriptor(go, quat, DT) - segment_descriptor(back, quat, DT)).max() < 1e-6
    assert np.allclose(tool_displacement(go, quat, DT), [0, 0, 1], atol=1e-6)
    assert np.allclose(tool_displacement(back, quat, DT), [0, 0, -1], atol=1e-6)
    assert np.allclose(tool_displacement(np.zeros((200, 3)), quat, DT), 0)


def test_the_segment_descriptor_tells_the_pmcs_apart():
    d = {name: segment_descriptor(*seg, DT) for name, seg in BY_PMC.items()}
    assert set(d) == {"hyperbolic_paraboloid", "line", "sine_wave", "helix", "pure_screw"}
    names = sorted(d)
    gaps = [np.linalg.norm(d[x] - d[y]) for i, x in enumerate(names) for y in names[i + 1:]]
    assert min(gaps) > 0.15
    assert np.linalg.norm(d["line"] - d["helix"]) > 0.5
    assert np.allclose(d["line"][:3], [1, 0, 0], atol=0.02) and np.allclose(d["pure_screw"][:3], [1, 0, 0], atol=0.02)
    assert d["line"][3] < 0.01 < 1.0 < d["pure_screw"][3]     # told apart by the orientation's spread only


def test_instances_of_one_pmc_in_exp3_look_alike_in_the_invariant_features_and_not_in_the_raw_pose():
    s = generate_series(3, 2, 3)
    found = [(x, j) for x in s for j, i in enumerate(x.instances) if i.pmc == "helix"][:2]
    assert len(found) == 2
    feats = [differential_invariants(x.clean_pos, DT)[x.instance_slice(j)][60:-60] for x, j in found]
    raw = [x.clean_pos[x.instance_slice(j)][60:-60] for x, j in found]
    n = min(f.shape[0] for f in feats)
    assert np.allclose(feats[0][:n], feats[1][:n], rtol=1e-6, atol=1e-6)
    assert np.abs(raw[0][:n] - raw[0][0] - (raw[1][:n] - raw[1][0])).max() > 0.01


def grouping_scores(exp, **options):
    """V-measure (per sample) of grouping the true segments of 10 series into 5 groups by the descriptor, and
    by the mean and covariance of the raw 7-D pose (a Gaussian emission's parameters)."""
    truth, sizes, desc, raw = [], [], [], []
    for s in generate_series(exp, 10, 0, **options):
        for j, inst in enumerate(s.instances):
            sl = s.instance_slice(j)
            pose = s.pose[sl]
            truth.append(inst.pmc)
            sizes.append(sl.stop - sl.start)
            desc.append(segment_descriptor(s.pos[sl], s.quat[sl], DT))
            raw.append(np.concatenate([pose.mean(axis=0), np.cov(pose.T)[np.triu_indices(7)]]))
    per_sample = np.repeat(truth, sizes)
    return tuple(label_metrics(per_sample, np.repeat(group_segments(np.array(x), 5), sizes))["v_measure"]
                 for x in (desc, raw))


@pytest.mark.parametrize("exp, options", [(1, {}), (2, {}), (3, {}), (3, {"orientation": "rigid"}),
                                          (3, {"scale": True})])
def test_grouping_true_segments_by_the_descriptor_is_perfect_where_the_raw_pose_fails(exp, options):
    v_desc, v_raw = grouping_scores(exp, **options)
    assert v_desc == pytest.approx(1.0)
    if exp == 1:
        assert v_raw == pytest.approx(1.0)   # identical instances: the raw pose groups them too (Table 2.1)
    else:
        assert v_raw < 0.7


def test_group_segments_numbers_groups_in_order_and_checks_its_input():
    x = np.array([[0.0, 0.0], [5.0, 5.0], [0.1, 0.0], [5.0, 5.1], [9.0, 0.0]])
    assert group_segments(x, 3).tolist() == [0, 1, 0, 1, 2]
    assert group_segments(x[:1], 1).tolist() == [0]
    with pytest.raises(InputError, match="n_groups: expected an integer from 1 to 5, got 6"):
        group_segments(x, 6)


@settings(max_examples=25, deadline=None)
@given(q_g=unit_quat, scale=st.floats(0.01, 100.0), seed=st.integers(0, 1000))
def test_spectral_distance_is_zero_for_homothetic_covariances_and_invariant_to_rotation(q_g, scale, seed):
    rng = np.random.default_rng(seed)
    x = rng.normal(size=(4, 3))
    cov = x.T @ x + 0.1 * np.eye(3)
    r = Rotation.from_quat(q_g).as_matrix()
    assert spectral_distance(cov, scale * r @ cov @ r.T) < 1e-9
    other = np.diag([1.0, 1e-3, 1e-3])
    assert spectral_distance(cov, other) == pytest.approx(spectral_distance(r @ cov @ r.T, other), abs=1e-9)
    assert covariance_spectrum(cov).shape == (3,) and np.linalg.norm(covariance_spectrum(cov)) == pytest.approx(1.0)


def test_spectral_distance_separates_a_line_from_a_disc():
    assert spectral_distance(np.diag([1.0, 0.0, 0.0]), np.diag([1.0, 1.0, 0.0])) > 0.5


# ------------------------------------------------------------------ shapes and errors


def test_invariant_features_stack_the_groups():
    f = invariant_features(POS, QUAT, DT)
    assert f.shape == (POS.shape[0], 9)
    assert np.array_equal(f[:, :6], body_velocities(POS, QUAT, DT, normalize=True))
    assert invariant_features(POS, QUAT, DT, kinds=("differential",)).shape == (POS.shape[0], 3)
    assert speed_scale(POS, DT) > 0


@pytest.mark.parametrize("call, match", [
    (lambda: body_velocities(POS[:, :2], QUAT, DT), r"pos: expected shape \(T, 3\)"),
    (lambda: body_velocities(POS, QUAT[:10], DT), r"quat: expected shape"),
    (lambda: body_velocities(POS, QUAT, 0.0), "dt: expected a positive sample period"),
    (lambda: body_velocities(POS[:5], QUAT[:5], DT), "fewer than the 11-sample smoothing window"),
    (lambda: body_velocities(np.zeros((50, 3)), QUAT[:50], DT, normalize=True), "does not move"),
    (lambda: differential_invariants(POS, DT, polyorder=2), "polyorder: expected an integer >= 3"),
    (lambda: invariant_features(POS, QUAT, DT, kinds=("jerk",)), "unknown kind 'jerk'"),
    (lambda: segment_descriptor(POS, QUAT, DT, n_points=2), "n_points: expected an integer >= 3"),
    (lambda: spectral_distance(np.eye(3), np.eye(2)), "the same dimension"),
])
def test_bad_input_is_one_line_naming_it(call, match):
    with pytest.raises(InputError, match=match) as info:
        call()
    assert "\n" not in str(info.value)
