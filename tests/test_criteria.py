"""Variance criteria: the windowed variance oracle, invariances, normalisation, significance."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lfdpipe.config import CriteriaConfig
from lfdpipe.criteria import compute_criteria, noise_variance, windowed_variance
from lfdpipe.records import Demo, DemoSet, ObjectTrack

from conftest import rotation_about_z


def naive_windowed_variance(x, window):
    half = window // 2
    T = x.shape[-1]
    return np.stack([x[..., max(0, t - half):min(T, t + half + 1)].var(axis=-1) for t in range(T)], axis=-1)


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 40), st.integers(2, 120), st.floats(-1e3, 1e3))
def test_windowed_variance_equals_naive_loop(seed, window, T, offset):
    x = offset + np.random.default_rng(seed).normal(size=(3, T)) * 1e-3
    window = window | 1
    np.testing.assert_allclose(windowed_variance(x, window), naive_windowed_variance(x, window),
                               rtol=1e-6, atol=1e-12)


def test_noise_variance_of_white_noise_plus_slow_motion():
    rng = np.random.default_rng(0)
    t = np.linspace(0, 10, 1000)
    x = np.sin(0.5 * t)[None] + rng.normal(0, 0.1, (5, t.size))
    assert noise_variance(x) == pytest.approx(0.01, rel=0.1)


def synthetic_demos(n=6, T=400, rate=100.0, seed=0, shift=np.zeros(3)):
    """Demos pressing along z of a 'board' placed differently per demo; arm starts at random places."""
    rng = np.random.default_rng(seed)
    t = np.arange(T) / rate
    demos = []
    for i in range(n):
        board = rng.normal(0, 0.2, 3)
        start = rng.normal(0, 0.2, 3)
        s = np.clip(t / 2.0, 0, 1)[:, None]
        pos = start + s * (board - start)
        force = np.zeros((T, 3))
        force[t > 2.0, 2] = 10 * np.sin(np.pi * (t[t > 2.0] - 2.0)) ** 2
        force += rng.normal(0, 0.05, force.shape)
        q = rotation_about_z(np.zeros(T))
        demos.append(Demo(demo_id=f"d{i}", t=t, ee_pos=pos + shift, ee_quat=q, ee_force=force,
                          ee_torque=np.zeros((T, 3)),
                          objects={"board": ObjectTrack(pos=np.tile(board + shift, (T, 1)), quat=q)}))
    return DemoSet(tuple(demos))


def test_shapes_ranges_and_frames():
    crit = compute_criteria(synthetic_demos(), CriteriaConfig())
    assert crit.frames == ("base", "board") and crit.variables == ("position", "force")
    assert crit.criterion.shape == (2, 2, 3, 400)
    assert np.all(crit.criterion >= -1) and np.all(crit.criterion <= 1)
    assert crit.window == int(round(3.99 / 14 * 100)) | 1        # derived: ω = min(1 s, D / 14), D = 3.99 s
    assert compute_criteria(synthetic_demos(), CriteriaConfig(window_s=1.0)).window == 101  # set by hand


def test_criteria_invariant_to_a_common_translation_of_all_data():
    a = compute_criteria(synthetic_demos(), CriteriaConfig())
    b = compute_criteria(synthetic_demos(shift=np.array([3.0, -2.0, 1.0])), CriteriaConfig())
    np.testing.assert_allclose(a.criterion, b.criterion, atol=1e-9)
    np.testing.assert_allclose(a.var_trial, b.var_trial, atol=1e-12)


def test_board_frame_is_consistent_where_base_is_not_and_force_is_significant_only_in_contact():
    crit = compute_criteria(synthetic_demos(), CriteriaConfig())
    late = crit.t > 2.5
    # at the board the position is the same in its frame in every demo, not in the base frame
    assert crit.series("var_trial", "board", "position", "x")[late].max() < 1e-12
    assert crit.series("var_trial", "base", "position", "x")[late].min() > 1e-3
    sig = crit.series("significant", "board", "force", "z")
    assert not sig[crit.t < 1.4].any() and sig[(crit.t > 2.6) & (crit.t < 3.5)].all()


def test_unknown_variable_is_refused():
    with pytest.raises(ValueError, match="unknown variable 'speed'"):
        compute_criteria(synthetic_demos(), CriteriaConfig(variables=("position", "speed")))


def test_axis_ratio_rule_drops_a_weak_side_force_but_keeps_the_pressing_axis():
    demos = synthetic_demos()
    side = []
    for i, d in enumerate(demos):
        f = d.ee_force.copy()
        f[:, 1] += 0.1 * f[:, 2] * np.sin(np.arange(d.n_steps) / 7.0 + i)  # cross-talk, 10 % in amplitude
        side.append(Demo(demo_id=d.demo_id, t=d.t, ee_pos=d.ee_pos, ee_quat=d.ee_quat, ee_force=f,
                         ee_torque=d.ee_torque, objects=d.objects))
    demos = DemoSet(tuple(side))
    contact = (demos.demos[0].t > 2.6) & (demos.demos[0].t < 3.5)
    off = compute_criteria(demos, CriteriaConfig(min_axis_ratio=0.0, window_s=1.0))
    on = compute_criteria(demos, CriteriaConfig(window_s=1.0))          # ρ = 1/9: std ratio 1/3
    assert off.series("significant", "board", "force", "y")[contact].all()
    assert not on.series("significant", "board", "force", "y")[contact].any()
    assert on.series("significant", "board", "force", "z")[contact].all()
    np.testing.assert_array_equal(on.criterion, off.criterion)           # the rule only gates the votes
