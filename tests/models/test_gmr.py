"""GMR over plain arrays: analytic oracle, regression recovery, numerical safety, fit_gmm."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lfdpipe.models.gmr import (
    conditional_components,
    fit_gmm,
    gmr,
    log_responsibilities,
    responsibilities,
    sort_components,
)


def random_spd(rng, D, scale=1.0):
    M = rng.normal(size=(D, D))
    return scale * (M @ M.T + D * np.eye(D))


def gmr_oracle(x, priors, means, covariances, i, o):
    """Slow, obvious GMR: one query and one component at a time, with scipy densities."""
    from scipy.stats import multivariate_normal

    out_m, out_c = [], []
    for xq in x:
        dens = np.array([p * multivariate_normal(m[i], c[np.ix_(i, i)]).pdf(xq)
                         for p, m, c in zip(priors, means, covariances)])
        h = dens / dens.sum()
        mk, sk = [], []
        for m, c in zip(means, covariances):
            gain = c[np.ix_(o, i)] @ np.linalg.inv(c[np.ix_(i, i)])
            mk.append(m[o] + gain @ (xq - m[i]))
            sk.append(c[np.ix_(o, o)] - gain @ c[np.ix_(i, o)])
        mean = sum(hk * m for hk, m in zip(h, mk))
        cov = sum(hk * (s + np.outer(m, m)) for hk, s, m in zip(h, sk, mk)) - np.outer(mean, mean)
        out_m.append(mean)
        out_c.append(cov)
    return np.array(out_m), np.array(out_c)


def test_single_gaussian_equals_the_analytic_conditional():
    rng = np.random.default_rng(0)
    D, i, o = 5, [0, 3], [1, 2, 4]
    mu = rng.normal(size=D)
    S = random_spd(rng, D)
    x = rng.normal(size=(7, 2))
    mean, cov = gmr(x, np.ones(1), mu[None], S[None], i, o, return_covariance=True)
    Sii, Soi, Soo = S[np.ix_(i, i)], S[np.ix_(o, i)], S[np.ix_(o, o)]
    expected = mu[o] + (x - mu[i]) @ np.linalg.solve(Sii, Soi.T)
    np.testing.assert_allclose(mean, expected, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(cov, np.broadcast_to(Soo - Soi @ np.linalg.solve(Sii, Soi.T), (7, 3, 3)),
                               rtol=1e-12, atol=1e-12)


def test_mixture_equals_the_slow_oracle():
    rng = np.random.default_rng(1)
    K, D, i, o = 3, 4, [2, 0], [3, 1]
    priors = rng.dirichlet(np.ones(K))
    means = rng.normal(size=(K, D))
    covs = np.array([random_spd(rng, D, 0.3) for _ in range(K)])
    x = rng.normal(size=(11, 2))
    mean, cov = gmr(x, priors, means, covs, i, o, return_covariance=True)
    m_ref, c_ref = gmr_oracle(x, priors, means, covs, i, o)
    np.testing.assert_allclose(mean, m_ref, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(cov, c_ref, rtol=1e-9, atol=1e-12)
    # a single query keeps its 1-D shape
    m1, c1 = gmr(x[0], priors, means, covs, i, o, return_covariance=True)
    assert m1.shape == (2,) and c1.shape == (2, 2)
    np.testing.assert_allclose(m1, mean[0])


def test_conditional_components_reproduce_the_component_means():
    rng = np.random.default_rng(2)
    means = rng.normal(size=(2, 3))
    covs = np.array([random_spd(rng, 3) for _ in range(2)])
    A, b, S = conditional_components(means, covs, [0], [1, 2])
    np.testing.assert_allclose(np.einsum("koi,ki->ko", A, means[:, [0]]) + b, means[:, [1, 2]])
    assert np.all(np.linalg.eigvalsh(S) > 0)


def test_piecewise_linear_function_is_recovered():
    rng = np.random.default_rng(3)
    knots_x, knots_y = np.array([0.0, 1.0, 2.0, 3.0]), np.array([0.0, 2.0, 1.0, 1.5])
    def f(t):
        return np.interp(t, knots_x, knots_y)

    x = rng.uniform(0.0, 3.0, 3000)
    y = f(x) + rng.normal(scale=0.01, size=x.size)
    priors, means, covs = fit_gmm(np.column_stack([x, y]), 3, random_state=0)
    # one component per linear piece, sorted by x: slopes 2, −1, 0.5
    A, _, _ = conditional_components(means, covs, [0], [1])
    np.testing.assert_allclose(A[:, 0, 0], [2.0, -1.0, 0.5], atol=0.05)
    # inside each piece the regression is the line; the soft switch between pieces rounds the kinks
    q = np.concatenate([np.linspace(0.1, 0.6, 6), np.linspace(1.3, 1.7, 5), np.linspace(2.4, 2.9, 6)])
    np.testing.assert_allclose(gmr(q[:, None], priors, means, covs, [0], [1])[:, 0], f(q), atol=0.03)
    q = np.linspace(0.05, 2.95, 59)
    np.testing.assert_allclose(gmr(q[:, None], priors, means, covs, [0], [1])[:, 0], f(q), atol=0.15)


def test_responsibilities_are_finite_far_from_the_data():
    rng = np.random.default_rng(4)
    priors = np.array([0.2, 0.5, 0.3])
    means = rng.normal(size=(3, 2))
    covs = np.array([random_spd(rng, 2, s) for s in (0.01, 1.0, 0.1)])
    far = np.array([[1e6, -1e6], [-1e9, 3.0], [1e12, 1e12], [0.0, 0.0]])
    lh = log_responsibilities(far, priors, means, covs)
    h = responsibilities(far, priors, means, covs)
    assert np.all(np.isfinite(lh)) and np.all(np.isfinite(h))
    np.testing.assert_allclose(h.sum(axis=1), 1.0)
    # the densities themselves underflow to 0 there: plain normalisation would give 0/0
    from scipy.stats import multivariate_normal
    assert multivariate_normal(means[1], covs[1]).pdf(far[0]) == 0.0
    # far away the broadest component takes all the weight
    assert np.argmax(h[0]) == 1
    means3 = np.column_stack([means, rng.normal(size=3)])
    covs3 = np.array([random_spd(rng, 3, s) for s in (0.01, 1.0, 0.1)])
    y, c = gmr(far, priors, means3, covs3, [0, 1], [2], return_covariance=True)
    assert np.all(np.isfinite(y)) and np.all(np.isfinite(c))


def test_fit_gmm_is_deterministic_sorted_and_in_data_units():
    rng = np.random.default_rng(5)
    X = np.vstack([rng.normal([5.0, 100.0], [0.1, 10.0], size=(200, 2)),
                   rng.normal([1.0, -100.0], [0.1, 10.0], size=(200, 2))])
    a = fit_gmm(X, 2, random_state=7)
    b = fit_gmm(X, 2, random_state=7)
    for u, v in zip(a, b):
        np.testing.assert_array_equal(u, v)
    priors, means, covs = a
    assert np.all(np.diff(means[:, 0]) > 0)
    np.testing.assert_allclose(means[:, 0], [1.0, 5.0], atol=0.05)
    np.testing.assert_allclose(means[:, 1], [-100.0, 100.0], atol=2.0)
    np.testing.assert_allclose(np.sqrt(covs[:, [0, 1], [0, 1]]), [[0.1, 10.0]] * 2, rtol=0.15)
    np.testing.assert_allclose(priors.sum(), 1.0)


def test_sort_components_breaks_ties_on_the_next_coordinate():
    means = np.array([[1.0, 3.0], [0.0, 9.0], [1.0, -2.0]])
    p, m, _ = sort_components(np.array([0.1, 0.2, 0.7]), means, np.stack([np.eye(2)] * 3))
    np.testing.assert_array_equal(m, [[0.0, 9.0], [1.0, -2.0], [1.0, 3.0]])
    np.testing.assert_array_equal(p, [0.2, 0.7, 0.1])


def test_bad_indices_and_shapes_are_reported():
    with pytest.raises(ValueError, match="in_idx"):
        gmr(np.zeros((1, 1)), np.ones(1), np.zeros((1, 2)), np.eye(2)[None], [5], [1])
    with pytest.raises(ValueError, match="expected 1"):
        gmr(np.zeros((1, 2)), np.ones(1), np.zeros((1, 2)), np.eye(2)[None], [0], [1])
    with pytest.raises(ValueError, match="n_components=5"):
        fit_gmm(np.zeros((3, 2)), 5)


def test_min_scale_floors_the_covariances_of_a_constant_column():
    """A column constant up to 1e-13: standardised, its noise became unit variance and the covariances
    came back with eigenvalues 1e26 apart (numerically singular). The floor bounds them from below."""
    from lfdpipe.models.gmr import min_correlation_eigenvalue

    rng = np.random.default_rng(0)
    X = np.column_stack([rng.normal(size=400), 0.3 + 1e-13 * rng.normal(size=400)])
    _, _, raw = fit_gmm(X, 2, random_state=0)
    assert np.linalg.eigvalsh(raw).min() < 1e-25                     # the problem
    _, means, covs = fit_gmm(X, 2, random_state=0, min_scale=[0.0, 1e-3])
    assert np.linalg.eigvalsh(covs).min() >= 1e-4 * 1e-6 * (1 - 1e-6)   # reg_covar × floor²
    np.testing.assert_allclose(means[:, 1], 0.3, atol=1e-9)
    assert np.all(min_correlation_eigenvalue(covs) > 0)
    # without a degenerate column the floor changes nothing
    Y = rng.normal(size=(300, 2))
    for a, b in zip(fit_gmm(Y, 2, random_state=0), fit_gmm(Y, 2, random_state=0, min_scale=1e-3)):
        np.testing.assert_array_equal(a, b)


def test_correlation_eigenvalue_is_scale_free():
    from lfdpipe.models.gmr import min_correlation_eigenvalue

    C = np.array([[[1.0, 0.5], [0.5, 1.0]]])
    S = np.diag([1e-30, 1e10])
    np.testing.assert_allclose(min_correlation_eigenvalue(S @ C @ S), 0.5, rtol=1e-12)
    assert min_correlation_eigenvalue(np.array([[[1.0, 2.0], [2.0, 1.0]]]))[0] < 0
    assert min_correlation_eigenvalue(np.array([[[0.0, 0.0], [0.0, 1.0]]]))[0] == -np.inf


def test_the_precomputed_evaluator_equals_gmr_and_the_seds_prediction():
    from lfdpipe.models.gmr import GmrEvaluator, gmr
    from lfdpipe.models.seds import SEDS

    rng = np.random.default_rng(3)
    K, D = 4, 5
    means = rng.normal(size=(K, D))
    L = rng.normal(size=(K, D, D)) * 0.3
    covs = L @ np.swapaxes(L, 1, 2) + 0.2 * np.eye(D)
    priors = rng.dirichlet(np.ones(K))
    ev = GmrEvaluator(priors, means, covs, [0, 1, 2], [3, 4])
    for x in rng.normal(size=(20, 3)) * 2:
        np.testing.assert_allclose(ev(x), gmr(x, priors, means, covs, [0, 1, 2], [3, 4]), rtol=1e-9, atol=1e-12)
    far = np.array([40.0, -30.0, 25.0])  # far from every component: still finite, as gmr
    np.testing.assert_allclose(ev(far), gmr(far, priors, means, covs, [0, 1, 2], [3, 4]), rtol=1e-7, atol=1e-9)
    t = np.linspace(0, 1, 60)[:, None]
    x = np.concatenate([np.hstack([np.cos(3 * t + k), np.sin(2 * t + k), 1 - t]) for k in range(3)]) * (1 - t.repeat(3, 0))
    xdot = np.gradient(x, axis=0) * 60
    ds = SEDS(n_components=2, random_state=0, max_iter=40).fit(x, xdot)
    d = ds.n_features_in_
    fast = GmrEvaluator.linear(ds.priors_, ds.means_[:, :d], ds.covariances_[:, :d, :d], ds.A_, ds.b_)
    for q in x[::17]:
        np.testing.assert_allclose(fast(q), ds.predict(q), rtol=1e-9, atol=1e-12)


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1), st.sampled_from([(3, 3, 3), (4, 3, 1), (3, 1, 3), (2, 2, 2)]))
def test_the_evaluator_equals_gmr_to_rounding_within_the_data(seed, dims):
    """The stacked one-product form of a query: gmr to 1e-12 (relative to the output's size) within 5 σ."""
    from lfdpipe.models.gmr import GmrEvaluator, gmr

    K, n_in, n_out = dims
    rng = np.random.default_rng(seed)
    scale = rng.uniform(0.01, 10.0, size=n_in + n_out)  # mixed units, e.g. metres next to newtons
    means = rng.normal(size=(K, n_in + n_out)) * scale * 5.0 + rng.normal(size=n_in + n_out) * scale * 20.0
    L = rng.normal(size=(K, n_in + n_out, n_in + n_out)) * 0.3
    covs = (L @ np.swapaxes(L, 1, 2) + 0.2 * np.eye(n_in + n_out)) * np.outer(scale, scale)
    priors = rng.dirichlet(np.ones(K))
    ev = GmrEvaluator(priors, means, covs, list(range(n_in)), list(range(n_in, n_in + n_out)))
    for k in range(10):
        x = means[k % K, :n_in] + rng.normal(size=n_in) * scale[:n_in] * rng.uniform(0.0, 5.0)
        want = gmr(x, priors, means, covs, list(range(n_in)), list(range(n_in, n_in + n_out)))
        np.testing.assert_allclose(ev(x), want, rtol=0, atol=1e-12 * (np.abs(want).max() + np.abs(means[:, n_in:]).max()))
