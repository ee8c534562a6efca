"""Constant-velocity primitive segmentation of the carried table (lfdpipe.transport.primitives)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from lfdpipe.evaluate.segmentation import match_boundaries, pool, true_boundaries
from lfdpipe.transport.primitives import (Phase, SegmentOptions, axis_kind, boundaries, labels_at, noise_sd,
                                          piecewise_linear_cost, planar_velocity, profile, segment_primitives,
                                          synthetic_phases, truth_labels)

RATE = 100.0
# well-separated moves: each phase changes at least one axis by >= 0.2 (m/s or rad/s)
MOVES = [(0.0, 0.0, 0.0), (0.5, 0.0, 0.0), (0.8, 0.0, 0.0), (0.0, 0.3, 0.0), (0.0, -0.3, 0.0),
         (0.0, 0.0, 0.4), (0.3, 0.0, -0.4)]


@st.composite
def phase_sequences(draw):
    idx = draw(st.lists(st.integers(0, len(MOVES) - 1), min_size=2, max_size=6))
    idx = [i for k, i in enumerate(idx) if k == 0 or i != idx[k - 1]]
    if idx[0] == 0:
        idx = idx[1:] or [1]
    return [Phase(MOVES[i], draw(st.floats(0.6, 1.2)), draw(st.floats(1.5, 3.0))) for i in idx]


@settings(max_examples=25, deadline=None)
@given(phases=phase_sequences(), seed=st.integers(0, 2**16))
def test_recovers_known_constant_velocity_phases(phases, seed):
    """Every true primitive boundary is found within 0.3 s, nothing else is, and the primitive type is
    right on nearly all samples, for any sequence of well-separated phases with small noise."""
    t, v, knots = profile(phases, RATE)
    truth = truth_labels(t, v, knots)
    noisy = v + np.random.default_rng(seed).normal(0, 0.005, v.shape)
    segs = segment_primitives(t, noisy)
    score = match_boundaries(boundaries(segs), true_boundaries(t, truth), 0.3)
    assert score.hits == score.n_true == score.n_detected
    assert np.mean(labels_at(t, segs) == truth) > 0.9
    # the constant phases' fitted velocities are the planned ones
    for seg in segs:
        if all(k in ("stop", "constant") for k in seg.kinds) and seg.end_s - seg.start_s > 1.0:
            mid = (seg.start_s + seg.end_s) / 2
            np.testing.assert_allclose(seg.mean_velocity, [np.interp(mid, t, v[:, i]) for i in range(3)], atol=0.03)


def test_noisy_synthetic_boundary_prf():
    """On noisier data (0.02 m/s per sample) over 20 seeded profiles, pooled boundary F ≥ 0.9."""
    scores = []
    for s in range(20):
        rng = np.random.default_rng(s)
        t, v, knots = profile(synthetic_phases(rng, 6), RATE)
        truth = truth_labels(t, v, knots)
        segs = segment_primitives(t, v + rng.normal(0, 0.02, v.shape))
        scores.append(match_boundaries(boundaries(segs), true_boundaries(t, truth), 0.5))
    p = pool(scores)
    assert p.precision > 0.9 and p.recall > 0.9 and p.f_measure > 0.9


def test_cost_equals_least_squares_oracle():
    """The O(1) cumulative-sum cost equals the residual of numpy's least-squares line on every segment."""
    rng = np.random.default_rng(3)
    x = np.cumsum(rng.normal(size=(60, 3)), axis=0) + 100.0
    cost = piecewise_linear_cost().fit(x)
    for a, b in [(0, 10), (5, 60), (17, 21), (40, 59)]:
        k = np.arange(a, b, dtype=float)
        A = np.column_stack([np.ones_like(k), k])
        resid = x[a:b] - A @ np.linalg.lstsq(A, x[a:b], rcond=None)[0]
        assert cost.error(a, b) == pytest.approx(float((resid ** 2).sum()), rel=1e-8, abs=1e-8)


@pytest.mark.parametrize("v0,v1,kind", [(0.0, 0.01, "stop"), (0.5, 0.52, "constant"), (-0.5, -0.5, "constant"),
                                        (0.0, 0.5, "accelerate"), (0.0, -0.5, "accelerate"), (0.5, 0.1, "decelerate"),
                                        (-0.6, 0.0, "decelerate"), (0.4, -0.4, "accelerate")])
def test_axis_kind(v0, v1, kind):
    assert axis_kind(v0, v1, v_stop=0.05, dv_tol=0.06) == kind


def test_planar_velocity_is_in_the_table_frame():
    """A table turning at a constant rate while walking forward at a constant speed has constant
    forward speed, no lateral speed and a constant yaw rate in its own frame."""
    t = np.arange(0, 5, 1 / RATE)
    omega, speed = 0.3, 0.4
    yaw = omega * t
    pos = np.column_stack([speed / omega * np.sin(yaw), speed / omega * (1 - np.cos(yaw)), np.full_like(t, 0.75)])
    quat = Rotation.from_euler("z", yaw[:, None]).as_quat()[:, [3, 0, 1, 2]]
    v = planar_velocity(t, pos, quat)
    np.testing.assert_allclose(v[10:-10], np.tile([speed, 0.0, omega], (len(t) - 20, 1)), atol=1e-3)


def test_noise_sd_is_robust_to_kinks():
    """The noise SD of a piecewise-linear signal with white noise is the noise's, kinks aside."""
    rng = np.random.default_rng(1)
    t, v, _ = profile(synthetic_phases(rng, 5), 10.0)
    sd = noise_sd(v + rng.normal(0, 0.02, v.shape), 10.0, 1e-4)
    np.testing.assert_allclose(sd, 0.02, rtol=0.35)


def test_stricter_penalty_finds_fewer_boundaries():
    rng = np.random.default_rng(4)
    t, v, _ = profile(synthetic_phases(rng, 6), RATE)
    noisy = v + rng.normal(0, 0.03, v.shape)
    loose = segment_primitives(t, noisy, SegmentOptions(penalty_factor=0.3))
    strict = segment_primitives(t, noisy, SegmentOptions(penalty_factor=10.0))
    assert len(strict) < len(loose)
