"""The limit cycle of a periodic state, the co-rotating frame and the steady criterion (lfdpipe.models.cycle),
and the runtime's periodic state (lfdpipe.fsm.runtime.SkillRunner with cycles)."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lfdpipe.models.cycle import LimitCycle, corotating_frame, steady_criterion, swept_rounds

cycles = st.builds(LimitCycle, radius=st.floats(0.02, 0.3), height=st.floats(-0.2, 0.2),
                   omega=st.floats(-6.0, 6.0).filter(lambda w: abs(w) > 0.1), k_radial=st.floats(0.5, 20.0),
                   k_axial=st.floats(0.5, 20.0))
starts = st.tuples(st.floats(0.005, 0.5), st.floats(-math.pi, math.pi), st.floats(-0.5, 0.5))


@settings(max_examples=60, deadline=None)
@given(cycles, starts)
def test_every_start_off_the_axis_converges_to_the_cycle_at_its_rates(c, start):
    """Stability by construction: the distance to the circle never grows and decays at least as fast as
    exp(−min(k_r, k_z) t); the angle turns at ω; the flow is the DS's (its velocity is the flow's derivative)."""
    r0, th0, z0 = start
    p0 = np.array([r0 * math.cos(th0), r0 * math.sin(th0), z0])
    dt, n = 0.01, 400
    path = c.integrate(p0, dt, n)
    d = c.distance(path)
    assert np.all(np.diff(d) <= 1e-12)
    k = min(c.k_radial, c.k_axial)
    assert np.all(d <= d[0] * np.exp(-k * np.arange(n + 1) * dt) + 1e-9)
    theta = np.unwrap(np.arctan2(path[:, 1], path[:, 0]))
    assert np.allclose(np.diff(theta), c.omega * dt, atol=1e-9)
    h = 1e-6
    for p in path[::50]:
        fd = (c.integrate(p, h, 1)[1] - c.integrate(p, -h, 1)[1]) / (2 * h)
        assert np.allclose(fd, c.velocity(p), rtol=1e-5, atol=1e-6)


@settings(max_examples=40, deadline=None)
@given(st.floats(-math.pi, math.pi), st.floats(-math.pi, math.pi))
def test_the_corotating_frame_is_a_rotation_with_x_radial_and_z_the_axis(theta, yaw):
    from scipy.spatial.transform import Rotation

    r_obj = Rotation.from_euler("zyx", [yaw, 0.3, -0.2]).as_matrix()
    f = corotating_frame(r_obj, np.array([theta]))[0]
    assert np.allclose(f.T @ f, np.eye(3), atol=1e-12) and np.linalg.det(f) == pytest.approx(1.0)
    assert np.allclose(f[:, 2], r_obj[:, 2])
    assert np.allclose(f[:, 0], r_obj @ [math.cos(theta), math.sin(theta), 0.0])


def test_swept_rounds_counts_signed_turns():
    th = np.linspace(0, 2.5 * 2 * math.pi, 500)
    assert swept_rounds(np.angle(np.exp(1j * th))) == pytest.approx(2.5)
    assert swept_rounds(np.angle(np.exp(-1j * th))) == pytest.approx(-2.5)


def test_the_steady_criterion_finds_a_steady_press_that_eq5_scores_below_zero():
    """Six demos press 4–6 N for 3 s (each its own level, 0.1 N noise) between free motion: the steady criterion
    is high and significant over the press and insignificant outside; the T-RO criterion (eq. 5, change within ω
    minus across demos) scores the press's middle below zero."""
    rng = np.random.default_rng(0)
    t = np.arange(600) / 100.0
    levels = np.linspace(4.0, 6.0, 6)
    x = np.stack([np.where((t > 1.5) & (t < 4.5), lv, 0.0) + rng.normal(0, 0.1, t.size) for lv in levels])
    c, sig = steady_criterion(x, 51)
    mid = (t > 2.0) & (t < 4.0)
    assert c[mid].min() > 0.7 and sig[mid].all()
    assert not sig[(t < 1.0) | (t > 5.0)].any()
    from lfdpipe.criteria import windowed_variance

    eq5 = windowed_variance(x, 51).mean(0) - x.var(0)
    assert eq5[mid].max() < 0
    # a level as wide as itself across demos is no constraint
    wide = np.stack([np.full(t.size, lv) for lv in (-3.0, 0.0, 3.0, 6.0)]) + rng.normal(0, 0.1, (4, t.size))
    assert steady_criterion(wide, 51)[0].max() < 0.0


def test_steady_criterion_needs_two_demos():
    with pytest.raises(ValueError, match="N >= 2"):
        steady_criterion(np.zeros((1, 10)), 5)


def test_limit_cycle_refuses_a_bad_radius_or_gain():
    with pytest.raises(ValueError, match="radius"):
        LimitCycle(0.0, 0.0, 1.0, 1.0, 1.0)
    with pytest.raises(ValueError, match="gains"):
        LimitCycle(0.1, 0.0, 1.0, 0.0, 1.0)
