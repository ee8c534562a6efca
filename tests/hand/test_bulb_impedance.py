"""Eq. 11–14: the windowed constrained least squares recovers a known piecewise K and x_r and respects eq. 14."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lfdpipe.hand.impedance import StiffnessSchedule, fit_schedule, fit_window, windowed_fits

TRUE = StiffnessSchedule(0.057, 0.229, 0.8)


def _synthetic(seed: int, noise_f: float = 0.0, noise_x: float = 0.0, hold: int = 60):
    """A screwing-like record: the reference steps by 5–15 deg and holds, the object relaxes towards it,
    ``K`` is the schedule at the hold's start (constant within a hold; ``phi`` per sample is that progress),
    ``f = K (x_r − x)``."""
    rng = np.random.default_rng(seed)
    xs, fs, xrs, ks, phis, segs = [], [], [], [], [], []
    x, xr, n = 0.0, 0.0, 0
    total = 2 * math.pi
    while x < total:
        phi = x / total
        k = TRUE(phi)
        xr = x + math.radians(rng.uniform(5, 15)) + 0.01 / k  # the lead of a spring holding 0.01 N m
        tau = rng.uniform(0.02, 0.05) * 240
        lag0 = xr - x
        seg0 = n
        for i in range(hold):
            xi = xr - lag0 * math.exp(-i / tau)
            xs.append(xi)
            fs.append(k * (xr - xi))
            xrs.append(xr)
            ks.append(k)
            phis.append(phi)  # the progress the stiffness was set at
            n += 1
        x = xs[-1] + 0.5 * (xr - xs[-1])
        segs.append((seg0, n))
    x = np.array(xs) + rng.normal(0, noise_x, n)
    f = np.array(fs) + rng.normal(0, noise_f, n)
    return x, f, np.array(xrs), np.array(ks), np.array(phis), segs


def test_recovers_a_known_piecewise_stiffness_and_reference():
    x, f, xr, k, phi, segs = _synthetic(0)
    fits = windowed_fits(x, f, None, segs, window=24, stride=12, k_lim=5.0, dx_lim=math.radians(60))
    assert len(fits) > 50
    c = np.array([i for i, _ in fits])
    kk = np.array([w.stiffness[0, 0] for _, w in fits])
    xx = np.array([w.reference[0] for _, w in fits])
    np.testing.assert_allclose(kk, k[c], rtol=1e-4)
    np.testing.assert_allclose(xx, xr[c], atol=1e-5)
    sch = fit_schedule(phi[c], kk)
    assert sch.phi_break == pytest.approx(0.8, abs=0.02)
    assert sch.k_start == pytest.approx(0.057, rel=0.02)
    assert sch.k_end == pytest.approx(0.229, rel=0.05)


def test_noise_costs_accuracy_but_not_the_shape():
    x, f, xr, k, phi, segs = _synthetic(1, noise_f=2e-4, noise_x=math.radians(0.05))
    fits = windowed_fits(x, f, None, segs, window=24, stride=12, k_lim=5.0, dx_lim=math.radians(60))
    c = np.array([i for i, _ in fits])
    kk = np.array([w.stiffness[0, 0] for _, w in fits])
    assert np.median(np.abs(kk - k[c]) / k[c]) < 0.1
    sch = fit_schedule(phi[c], kk)
    assert abs(sch.phi_break - 0.8) < 0.05
    g = np.linspace(0, 1, 101)
    assert np.sqrt(np.mean(((sch(g) - TRUE(g)) / TRUE(g)) ** 2)) < 0.15


def test_the_bounds_bind():
    """Data of a stiffness above k_lim: the fit stops at k_lim; a lead above dx_lim: x_r stops at the bound."""
    x = np.linspace(0.0, 0.1, 30)
    f = 2.0 * (0.5 - x)
    w = fit_window(x, f, k_lim=1.0, dx_lim=1.0)
    assert w.stiffness[0, 0] == pytest.approx(1.0, rel=1e-6)
    w = fit_window(x, f, k_lim=5.0, dx_lim=0.2)
    assert w.reference[0] <= x.min() + 0.2 + 1e-9
    assert w.reference[0] >= x.max() - 0.2 - 1e-9


def test_damping_is_recovered_with_eq12():
    t = np.arange(48) / 240
    x = 0.3 * (1 - np.exp(-t / 0.03))
    v = np.gradient(x, t)
    f = 0.1 * (0.35 - x) - 0.004 * v
    w = fit_window(x, f, v, k_lim=5.0, dx_lim=1.0)
    assert w.stiffness[0, 0] == pytest.approx(0.1, rel=1e-4)
    assert w.damping[0, 0] == pytest.approx(0.004, rel=1e-3)
    assert w.reference[0] == pytest.approx(0.35, abs=1e-5)


def test_a_full_matrix_in_three_dimensions():
    rng = np.random.default_rng(3)
    a = rng.normal(size=(3, 3))
    k_true = a @ a.T + 0.5 * np.eye(3)
    xr = np.array([0.1, -0.2, 0.05])
    x = xr + rng.normal(0, 0.1, (40, 3))
    f = (xr - x) @ k_true.T
    w = fit_window(x, f, k_lim=20.0, dx_lim=1.0)
    np.testing.assert_allclose(w.stiffness, k_true, atol=1e-4)
    np.testing.assert_allclose(w.reference, xr, atol=1e-4)


def _objective(x, f, k, xr):
    return float(np.sum((f - k * (xr - x)) ** 2))


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10_000), d=st.sampled_from([1, 2]), k_lim=st.floats(0.01, 10.0),
       dx_lim=st.floats(0.05, 2.0), damped=st.booleans())
def test_every_constraint_of_eq14_holds(seed, d, k_lim, dx_lim, damped):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(5, 40))
    x = rng.normal(0, dx_lim / 4, (n, d))
    f = rng.normal(0, 1.0, (n, d)) * rng.uniform(0.01, 10)
    v = rng.normal(0, 1.0, (n, d)) if damped else None
    w = fit_window(x, f, v, k_lim=k_lim, dx_lim=dx_lim, d_lim=2.0)
    k = w.stiffness
    np.testing.assert_allclose(k, k.T, atol=1e-12)
    assert np.linalg.eigvalsh(k).min() >= -1e-10 * max(1.0, k_lim)          # PSD
    assert k.max() <= k_lim * (1 + 1e-7)                                    # K_ij <= k_lim
    assert np.all(np.abs(w.reference - x) <= dx_lim * (1 + 1e-7))          # |x_r - x(i)| <= dx_lim
    assert np.linalg.eigvalsh(w.damping).min() >= -1e-10
    assert w.damping.max() <= 2.0 * (1 + 1e-7)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10_000))
def test_the_one_dimensional_solution_is_the_constrained_optimum(seed):
    """Oracle: no point of a fine grid over the feasible (K, x_r) does better than the solver."""
    rng = np.random.default_rng(seed)
    x = rng.normal(0, 0.1, 20)
    f = rng.uniform(0.1, 3.0) * (rng.normal(0, 0.3) - x) + rng.normal(0, 0.05, 20)
    k_lim, dx_lim = 2.0, 0.4
    w = fit_window(x, f, k_lim=k_lim, dx_lim=dx_lim)
    best = _objective(x, f, w.stiffness[0, 0], w.reference[0])
    ks = np.linspace(0, k_lim, 201)
    xrs = np.linspace(x.max() - dx_lim, x.min() + dx_lim, 201)
    res = f[None, None, :] - ks[:, None, None] * (xrs[None, :, None] - x[None, None, :])
    grid = float(np.min(np.sum(res**2, axis=2)))
    assert best <= grid * (1 + 1e-6) + 1e-12


def test_windows_never_cross_a_segment_and_leave_out_the_still_ones():
    x = np.r_[np.linspace(0, 0.2, 50), np.full(50, 0.2)]
    f = 0.1 * (0.3 - x)
    fits = windowed_fits(x, f, None, [(0, 50), (50, 100)], window=20, stride=10, k_lim=1.0, dx_lim=1.0,
                         min_excursion=1e-3)
    centres = [c for c, _ in fits]
    assert centres and all(c < 50 for c in centres)  # the second segment does not move: no window


@given(k0=st.floats(0.0, 1.0), k1=st.floats(0.0, 1.0), pb=st.floats(0.05, 0.95), phi=st.floats(-0.5, 1.5))
def test_schedule_shape(k0, k1, pb, phi):
    s = StiffnessSchedule(k0, k1, pb)
    v = s(phi)
    assert min(k0, k1) - 1e-12 <= v <= max(k0, k1) + 1e-12
    if phi <= pb:
        assert v == pytest.approx(k0)
    assert s(1.0) == pytest.approx(k1)
    assert StiffnessSchedule.from_dict(s.to_dict()) == s
