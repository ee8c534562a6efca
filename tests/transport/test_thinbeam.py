"""Eq. 9–10: the thin-beam closed loop is asymptotically stable exactly when the gains satisfy eq. 10."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lfdpipe.transport.spec import eq10_violations
from lfdpipe.transport.thinbeam import G, closed_loop_matrix, is_stable, poles

L_T = 1.2
magnitude = st.floats(min_value=1e-3, max_value=50.0, allow_nan=False)
sign = st.sampled_from([-1.0, 1.0])


@settings(max_examples=300, deadline=None)
@given(kpx=magnitude, kdx=magnitude, kpy=magnitude, kdy=magnitude, s=st.tuples(sign, sign, sign, sign),
       length=st.floats(min_value=0.3, max_value=3.0), g_scale=st.sampled_from([1.0, 5.0 / 7.0]))
def test_stable_exactly_when_eq10_holds(kpx, kdx, kpy, kdy, s, length, g_scale):
    gains = (s[0] * kpx, s[1] * kdx, s[2] * kpy, s[3] * kdy)
    assert is_stable(*gains, length, G * g_scale) == (not eq10_violations(*gains))


@pytest.mark.parametrize("index", range(4))
def test_both_sides_of_each_boundary(index):
    base = np.array([0.6, 0.45, -0.5, -0.35])  # inside eq. 10
    assert is_stable(*base, L_T)
    for eps in (1e-3, 1e-1):
        inside, outside = base.copy(), base.copy()
        inside[index] = np.sign(base[index]) * eps
        outside[index] = -np.sign(base[index]) * eps
        assert is_stable(*inside, L_T) and not eq10_violations(*inside)
        assert not is_stable(*outside, L_T) and eq10_violations(*outside)
    on = base.copy()
    on[index] = 0.0  # on the boundary: a pole on the imaginary axis, not asymptotically stable
    assert not is_stable(*on, L_T) and eq10_violations(*on)


def test_poles_are_the_roots_of_eq9():
    kpx, kdx, kpy, kdy = 0.7, 0.3, -0.4, -0.2
    expected = np.concatenate([np.roots([L_T, G * kdx, G * kpx]), np.roots([1.0, -G * kdy, -G * kpy])])
    got = poles(kpx, kdx, kpy, kdy, L_T)
    assert np.allclose(np.sort_complex(got), np.sort_complex(expected))


def test_closed_loop_simulation_converges_inside_and_diverges_outside():
    from scipy.linalg import expm

    x0 = np.array([0.1, 0.0, -0.05, 0.0])
    good = expm(closed_loop_matrix(0.6, 0.45, -0.5, -0.35, L_T) * 20.0) @ x0
    bad = expm(closed_loop_matrix(0.6, 0.45, 0.5, -0.35, L_T) * 20.0) @ x0
    assert np.abs(good).max() < 1e-4 and np.abs(bad).max() > 1.0
