"""Cleaning, gap handling and resampling onto the uniform clock."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy.spatial.transform import Rotation

from lfdpipe.ingest.streams import RawStream, StreamRejected, clean, find_gaps, resample_stream
from lfdpipe.rotations import rotation_from_wxyz, sign_continuous

from conftest import rotation_about_z


def wrench_stream(t, values):
    return RawStream("ee_wrench", "/w", "geometry_msgs/msg/WrenchStamped", np.asarray(t), np.asarray(values))


def pose_stream(t, pos, quat):
    return RawStream("grater", "/g", "geometry_msgs/msg/PoseStamped", np.asarray(t),
                     np.column_stack([pos, quat]))


def resample(stream, grid, max_gap_s=0.5, rate_hz=100.0):
    return resample_stream(stream, grid, max_gap_s, rate_hz, 0.4, 4)


def test_clean_counts_duplicates_conflicts_backwards_and_nonfinite():
    t = np.array([0.0, 0.01, 0.01, 0.03, 0.02, 0.04, 0.04, 0.05])
    v = np.array([[0], [1], [1], [3], [2], [4], [9], [np.nan]], dtype=float)
    c = clean(t, v)
    assert c.non_monotonic == 1  # 0.03 -> 0.02 in arrival order
    assert c.duplicates_dropped == 1 and c.stamp_conflicts == 1 and c.nonfinite_dropped == 1
    np.testing.assert_array_equal(c.t, [0.0, 0.01, 0.02, 0.03, 0.04])
    np.testing.assert_array_equal(c.values[:, 0], [0, 1, 2, 3, 4])  # first of a conflicting pair kept


def test_find_gaps_interior_and_edges():
    t = np.array([0.2, 0.3, 0.4, 0.9, 1.0])
    gaps = find_gaps(t, (0.0, 1.3), period=0.1)
    np.testing.assert_allclose(gaps, [[0.0, 0.2], [0.4, 0.9], [1.0, 1.3]])


def test_1khz_sinusoid_resampled_to_100hz_keeps_signal_and_does_not_alias():
    # 2 Hz signal of amplitude 1 plus a 300 Hz component; naive decimation to 100 Hz would alias
    # the 300 Hz component onto 0 Hz (a constant offset of 0.5 at these phases).
    t = np.arange(0, 10, 0.001)
    signal = np.sin(2 * np.pi * 2 * t)
    noisy = signal + 0.5 * np.cos(2 * np.pi * 300 * t)
    grid = np.arange(0, 10, 0.01)
    values = np.column_stack([noisy, np.zeros((t.size, 5))])
    out, stats = resample(wrench_stream(t, values), grid)
    assert stats.lowpass_hz == pytest.approx(40.0) and stats.rate_hz == pytest.approx(1000.0)
    inner = slice(100, -100)  # away from the filter's edge transients
    err = out[inner, 0] - np.sin(2 * np.pi * 2 * grid[inner])
    assert np.max(np.abs(err)) < 0.01
    naive = np.interp(grid, t, noisy)
    assert np.max(np.abs(naive[inner] - np.sin(2 * np.pi * 2 * grid[inner]))) > 0.4  # what we avoid


def test_slower_stream_is_interpolated_exactly_without_filter():
    t = np.arange(0, 2, 1 / 30)
    grid = np.arange(0, 1.9, 0.01)
    pos = np.column_stack([2 * t, -t, 0.5 + 0 * t])  # linear: exact under linear interpolation
    angle = 0.8 * t
    out, stats = resample(pose_stream(t, pos, rotation_about_z(angle)), grid)
    assert stats.lowpass_hz is None
    np.testing.assert_allclose(out[:, 0], 2 * grid, atol=1e-12)
    # slerp of a constant-rate rotation is exact
    np.testing.assert_allclose(out[:, 3:], rotation_about_z(0.8 * grid), atol=1e-12)


def test_quaternion_sign_flips_in_input_give_continuous_output():
    t = np.arange(0, 1, 0.01)
    q = rotation_about_z(np.linspace(0, 0.5, t.size))
    q[::3] *= -1  # the same rotations, alternating hemispheres as some trackers report them
    out, _ = resample(pose_stream(t, np.zeros((t.size, 3)), q), t)
    assert np.all(np.einsum("ij,ij->i", out[1:, 3:], out[:-1, 3:]) > 0)
    assert out[0, 3] >= 0
    np.testing.assert_allclose(np.abs(np.einsum("ij,ij->i", out[:, 3:], q)), 1.0, atol=1e-12)


def test_short_dropout_is_filled_and_counted_long_one_rejected():
    t = np.arange(0, 3, 0.01)
    keep = (t < 1.0) | (t > 1.3)
    values = np.column_stack([t, np.zeros((t.size, 5))])
    out, stats = resample(wrench_stream(t[keep], values[keep]), t, max_gap_s=0.5)
    assert stats.gaps_filled == 1 and stats.longest_gap_s == pytest.approx(0.32)  # 0.99 s to 1.31 s
    np.testing.assert_allclose(out[:, 0], t, atol=1e-9)  # linear data: filled exactly
    with pytest.raises(StreamRejected, match=r"/w: dropout of 0.320 s at t=0.990 s is longer than max_gap_s=0.2 s"):
        resample(wrench_stream(t[keep], values[keep]), t, max_gap_s=0.2)


def test_nan_samples_are_dropouts():
    t = np.arange(0, 2, 0.01)
    values = np.column_stack([t, np.zeros((t.size, 5))])
    values[50:55, 2] = np.nan
    out, stats = resample(wrench_stream(t, values), t)
    assert stats.nonfinite_dropped == 5 and stats.gaps_filled == 1
    assert np.all(np.isfinite(out))
    values[:, 0] = np.nan
    with pytest.raises(StreamRejected, match="no finite samples"):
        resample(wrench_stream(t, values), t)


def test_stream_starting_late_is_an_edge_gap():
    t = np.arange(0.3, 2, 0.01)
    grid = np.arange(0, 2, 0.01)
    values = np.column_stack([t, np.zeros((t.size, 5))])
    out, stats = resample(wrench_stream(t, values), grid, max_gap_s=0.5)
    assert stats.gaps_filled == 1 and out[0, 0] == pytest.approx(0.3)  # first value held
    with pytest.raises(StreamRejected, match="dropout of 0.300 s at t=0.000 s"):
        resample(wrench_stream(t, values), grid, max_gap_s=0.25)


unit_quats = arrays(np.float64, (20, 4), elements=st.floats(-1, 1)).filter(
    lambda q: np.all(np.linalg.norm(q, axis=1) > 0.1)).map(lambda q: q / np.linalg.norm(q, axis=1)[:, None])


@settings(max_examples=50, deadline=None)
@given(unit_quats, st.lists(st.booleans(), min_size=20, max_size=20))
def test_sign_continuous_keeps_rotations_and_is_continuous(q, flips):
    q = q * np.where(flips, -1.0, 1.0)[:, None]
    out = sign_continuous(q)
    assert np.all(np.einsum("ij,ij->i", out[1:], out[:-1]) >= 0)
    assert out[0, 0] >= 0
    angle = (rotation_from_wxyz(out) * rotation_from_wxyz(q).inv()).magnitude()
    np.testing.assert_allclose(angle, 0, atol=1e-6)


def test_rotate_into_base_matches_scipy():
    from lfdpipe.rotations import rotate_into_base
    rng = np.random.default_rng(0)
    rot = Rotation.random(10, random_state=rng)
    v = rng.normal(size=(10, 3))
    np.testing.assert_allclose(rotate_into_base(rot.as_quat(scalar_first=True), v), rot.apply(v))
    q, v_ro = rot.as_quat(scalar_first=True), v.copy()
    q.setflags(write=False)
    v_ro.setflags(write=False)  # Demo arrays are read-only; scipy's kernels reject such buffers
    np.testing.assert_allclose(rotate_into_base(q, v_ro), rot.apply(v))
