"""BP-HMM segmenter: message-passing oracles (enumeration), exact sampling of paths, conjugate
emission identities, the Huang–Wand Gibbs step, the split–merge move's reversibility, posterior
recovery on data drawn from the model, determinism and input checks."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import stats
from scipy.special import gammaln, logsumexp
from sklearn.metrics import v_measure_score

from lfdpipe.segmenters import Labelling
from lfdpipe.segmenters import bphmm as bp
from lfdpipe.segmenters import bphmm_emissions as em
from lfdpipe.segmenters import bphmm_sampler as sm
from lfdpipe.segmenters import bphmm_splitmerge as smm
from lfdpipe.segmenters.bphmm_messages import (backward, forward, forward_backward, masked_log_params,
                                               path_log_prob, sample_states)


# --------------------------------------------------------------------------- helpers

def random_chain(rng, T, K):
    ll = rng.normal(scale=3.0, size=(T, K))
    li = np.log(rng.dirichlet(np.ones(K)))
    lt = np.log(rng.dirichlet(np.ones(K), size=K))
    return ll, li, lt


def enumerate_paths(ll, li, lt):
    """All K^T paths, their log joint with y, the log marginal and the state marginals."""
    T, K = ll.shape
    paths = np.array(list(itertools.product(range(K), repeat=T)))
    lp = np.array([li[p[0]] + ll[0, p[0]] + sum(lt[p[t - 1], p[t]] + ll[t, p[t]] for t in range(1, T))
                   for p in paths])
    Z = logsumexp(lp)
    post = np.exp(lp - Z)
    marg = np.stack([np.bincount(paths[:, t], weights=post, minlength=K) for t in range(T)])
    return paths, lp, Z, marg


def model_state(emission, seed=0, **sim):
    ys, zs = bp.simulate(emission, seed=seed, **sim)
    scaled, _, _ = bp.standardise(ys, centre=emission != "ar1")
    hyp = bp.BPHMM(emission=emission)._hyper(scaled)
    return sm.Data.from_series(scaled, emission), hyp, zs


# --------------------------------------------------------------------------- forward-backward

def test_forward_backward_equals_enumeration():
    rng = np.random.default_rng(0)
    ll, li, lt = random_chain(rng, 6, 3)
    _, _, Z, marg = enumerate_paths(ll, li, lt)
    lm, g = forward_backward(ll, li, lt)
    assert abs(lm - Z) < 1e-10
    np.testing.assert_allclose(g, marg, atol=1e-10)
    assert abs(forward(ll, li, lt)[1] - Z) < 1e-10
    # β_0 combined with the initial step gives the same marginal likelihood
    assert abs(logsumexp(li + ll[0] + backward(ll, lt)[0]) - Z) < 1e-10


def test_forward_backward_restricted_to_active_features():
    """A 5-wide chain with features 1 and 3 inactive equals the 3-state chain of the others."""
    rng = np.random.default_rng(1)
    ll3, _, _ = random_chain(rng, 6, 3)
    active = np.array([True, False, True, False, True])
    eta = rng.gamma(1.0, size=(5, 5)) + 5 * np.eye(5)
    li5, lt5 = masked_log_params(eta, active)
    ll5 = np.zeros((6, 5))
    ll5[:, active] = ll3
    ll5[:, ~active] = 50.0                      # inactive states must not leak in, however likely
    ll5 = np.where(active, ll5, -np.inf)
    sub = eta[np.ix_(active, active)]
    lt3 = np.log(sub / sub.sum(axis=1, keepdims=True))
    li3 = np.full(3, -np.log(3))
    np.testing.assert_allclose(lt5[np.ix_(active, active)], lt3, atol=1e-14)
    _, _, Z, marg = enumerate_paths(ll3, li3, lt3)
    lm, g = forward_backward(ll5, li5, lt5)
    assert abs(lm - Z) < 1e-10
    np.testing.assert_allclose(g[:, active], marg, atol=1e-10)
    assert np.all(g[:, ~active] == 0)


def test_padded_batch_equals_separate_series():
    rng = np.random.default_rng(2)
    chains = [random_chain(rng, T, 3) for T in (6, 4, 1)]
    T_max = 6
    ll = np.zeros((3, T_max, 3))
    for b, (c, _, _) in enumerate(chains):
        ll[b, :c.shape[0]] = c
    li = np.stack([c[1] for c in chains])
    lt = np.stack([c[2] for c in chains])
    lengths = np.array([6, 4, 1])
    lm, g = forward_backward(ll, li, lt, lengths)
    for b, (c, i, t) in enumerate(chains):
        Z = enumerate_paths(c, i, t)[2]
        assert abs(lm[b] - Z) < 1e-10
        np.testing.assert_allclose(g[b, :lengths[b]], enumerate_paths(c, i, t)[3], atol=1e-10)


@settings(max_examples=40, deadline=None)
@given(T=st.integers(1, 5), K=st.integers(1, 3), seed=st.integers(0, 2**32 - 1),
       scale=st.floats(0.1, 30.0))
def test_forward_backward_property(T, K, seed, scale):
    """On random small chains (including very peaked emissions) the marginals are distributions
    and equal enumeration; the log marginal equals enumeration."""
    rng = np.random.default_rng(seed)
    ll = rng.normal(scale=scale, size=(T, K))
    li = np.log(rng.dirichlet(np.ones(K)))
    lt = np.log(rng.dirichlet(np.ones(K), size=K))
    lm, g = forward_backward(ll, li, lt)
    _, _, Z, marg = enumerate_paths(ll, li, lt)
    np.testing.assert_allclose(g.sum(axis=1), 1.0, atol=1e-10)
    np.testing.assert_allclose(g, marg, atol=1e-9)
    assert abs(lm - Z) <= 1e-9 * max(1.0, abs(Z))


def test_path_log_prob_is_log_joint():
    rng = np.random.default_rng(3)
    ll, li, lt = random_chain(rng, 5, 3)
    paths, lp, _, _ = enumerate_paths(ll, li, lt)
    np.testing.assert_allclose(path_log_prob(paths, ll, li, lt), lp, atol=1e-12)


def test_backward_filtering_forward_sampling_is_exact():
    """Empirical path frequencies over 40 000 draws match the exact posterior (chi-square)."""
    rng = np.random.default_rng(4)
    ll, li, lt = random_chain(rng, 4, 3)
    ll = ll / 3.0                               # a posterior spread over many of the 81 paths
    paths, lp, Z, _ = enumerate_paths(ll, li, lt)
    post = np.exp(lp - Z)
    n = 40_000
    z, lm = sample_states(np.broadcast_to(ll, (n, 4, 3)), li, lt, np.random.default_rng(5))
    assert np.allclose(lm, Z)
    counts = np.bincount((z * 3 ** np.arange(3, -1, -1)).sum(axis=1), minlength=81)
    expected = n * post
    big = expected >= 5                         # pool the rare paths into one cell
    obs = np.append(counts[big], counts[~big].sum())
    exp = np.append(expected[big], expected[~big].sum())
    assert stats.chisquare(obs, exp).pvalue > 1e-3
    assert 0.5 * np.abs(counts / n - post).sum() < 0.02


# --------------------------------------------------------------------------- emissions

def _prior(emission, p, rng):
    q = 1 if emission == "gaussian" else p
    B = rng.normal(size=(p, p))
    S = B @ B.T + p * np.eye(p)
    M0 = rng.normal(size=(p, q)) if emission == "gaussian" else np.zeros((p, q))
    C = rng.normal(size=(q, q))
    return em.MNIWPrior(M0=M0, K0=C @ C.T + q * np.eye(q) * 0.5, nu=p + 1.5, S=S)


@pytest.mark.parametrize("emission", ["gaussian", "ar1"])
def test_marginal_likelihood_is_product_of_predictives(emission):
    """log p(Y) from the MNIW formula = Σ_t log p(y_t | y_<t) with multivariate-t predictives."""
    rng = np.random.default_rng(6)
    p = 2
    prior = _prior(emission, p, rng)
    y = np.cumsum(rng.normal(size=(9, p)), axis=0) * 0.5
    phi, valid = em.regressors(y, emission)
    D = phi.shape[1]
    q = prior.q
    total = 0.0
    n, G = 0.0, np.zeros((D, D))
    for t in np.flatnonzero(valid):
        Mn, Kn, nun, Sn = (a[0] for a in em.posterior(prior, [n], G[None]))
        x = phi[t, :q]
        df = nun - p + 1
        shape = Sn * (1.0 + x @ np.linalg.solve(Kn, x)) / df
        total += stats.multivariate_t.logpdf(phi[t, q:], loc=Mn @ x, shape=shape, df=df)
        n += 1
        G += np.outer(phi[t], phi[t])
    ns, Gs = em.scatter(phi, valid[:, None].astype(float))
    assert abs(em.log_marginal(prior, ns, Gs)[0] - total) < 1e-9
    assert ns[0] == valid.sum()


@pytest.mark.parametrize("emission", ["gaussian", "ar1"])
def test_posterior_draws_match_analytic_means(emission):
    rng = np.random.default_rng(7)
    p = 2
    prior = _prior(emission, p, rng)
    y = rng.normal(size=(30, p)) + 1.0
    phi, valid = em.regressors(y, emission)
    n, G = em.scatter(phi, valid[:, None].astype(float))
    Mn, Kn, nun, Sn = (a[0] for a in em.posterior(prior, n, G))
    draws = 4000
    M, Sig = em.sample_posterior(prior, np.repeat(n, draws), np.repeat(G, draws, axis=0), rng)
    E_Sig = Sn / (nun - p - 1)
    # Monte Carlo standard errors from the draws themselves, 5 σ bounds
    assert np.all(np.abs(M.mean(0) - Mn) < 5 * M.std(0) / np.sqrt(draws))
    assert np.all(np.abs(Sig.mean(0) - E_Sig) < 5 * Sig.std(0) / np.sqrt(draws))


def test_gaussian_emission_is_niw():
    """With x ≡ 1 the MNIW posterior is the NIW one: κ_n = κ_0 + n, m_n = (κ_0 m_0 + Σy)/κ_n."""
    rng = np.random.default_rng(8)
    prior = _prior("gaussian", 3, rng)
    y = rng.normal(size=(12, 3))
    phi, valid = em.regressors(y, "gaussian")
    n, G = em.scatter(phi, valid[:, None].astype(float))
    Mn, Kn, nun, Sn = (a[0] for a in em.posterior(prior, n, G))
    k0, m0 = prior.K0[0, 0], prior.M0[:, 0]
    kn = k0 + 12
    mn = (k0 * m0 + y.sum(0)) / kn
    np.testing.assert_allclose(Kn[0, 0], kn)
    np.testing.assert_allclose(Mn[:, 0], mn)
    scatter = (y - y.mean(0)).T @ (y - y.mean(0))
    d = y.mean(0) - m0
    np.testing.assert_allclose(Sn, prior.S + scatter + k0 * 12 / kn * np.outer(d, d), atol=1e-10)


@pytest.mark.parametrize("emission", ["gaussian", "ar1"])
def test_predictive_loglik_matches_scipy_t(emission):
    rng = np.random.default_rng(13)
    p = 3
    prior = _prior(emission, p, rng)
    y = rng.normal(size=(8, p))
    phi, valid = em.regressors(y, emission)
    n, G = em.scatter(phi[:5], valid[:5, None].astype(float))
    pred = em.predictive_loglik(prior, n, G, phi, valid)
    Mn, Kn, nun, Sn = (a[0] for a in em.posterior(prior, n, G))
    q = prior.q
    for t in np.flatnonzero(valid):
        x = phi[t, :q]
        df = nun - p + 1
        ref = stats.multivariate_t.logpdf(y[t], loc=Mn @ x, shape=Sn * (1 + x @ np.linalg.solve(Kn, x)) / df, df=df)
        assert abs(pred[t, 0] - ref) < 1e-10


def test_loglik_matches_scipy():
    rng = np.random.default_rng(9)
    y = rng.normal(size=(7, 3))
    phi, valid = em.regressors(y, "ar1")
    M = rng.normal(size=(2, 3, 3)) * 0.3
    B = rng.normal(size=(2, 3, 3))
    Sig = B @ np.swapaxes(B, 1, 2) + np.eye(3)
    ll = em.loglik(phi, valid, M, Sig)
    assert np.all(ll[0] == 0)
    for k in range(2):
        for t in range(1, 7):
            ref = stats.multivariate_normal.logpdf(y[t], mean=M[k] @ y[t - 1], cov=Sig[k])
            assert abs(ll[t, k] - ref) < 1e-10


def test_huang_wand_gibbs_mean_and_invariance():
    rng = np.random.default_rng(10)
    p, nu = 3, 2.0
    A = np.array([1.0, 2.0, 0.5])
    # (i) fixed Σ: the draws' mean is the inverse-gamma mean rate / (shape − 1)
    B = rng.normal(size=(p, p))
    Sig = B @ B.T + np.eye(p)
    draws = np.array([em.hw_sample_scale(Sig[None], nu, A, rng) for _ in range(20_000)])
    shape = (nu + p) / 2
    rate = nu * np.diag(np.linalg.inv(Sig)) + 1 / A ** 2
    mean = rate / (shape - 1)
    sd = mean / np.sqrt(shape - 2)
    assert np.all(np.abs(draws.mean(0) - mean) < 5 * sd / np.sqrt(len(draws)))
    # (ii) invariance: a ~ prior, Σ | a ~ IW, a' | Σ ~ Gibbs  =>  a' ~ prior
    n = 4000
    a = stats.invgamma.rvs(0.5, scale=1 / A ** 2, size=(n, p), random_state=rng)
    a2 = np.empty_like(a)
    for m in range(n):
        S = stats.invwishart.rvs(df=nu + p - 1, scale=np.diag(2 * nu / a[m]), random_state=rng)
        a2[m] = em.hw_sample_scale(S[None], nu, A, rng)
    for j in range(p):
        assert stats.ks_2samp(np.log(a[:, j]), np.log(a2[:, j])).pvalue > 1e-3


# --------------------------------------------------------------------------- sampler pieces

def test_ibp_prior_gives_gibbs_odds():
    """p(f_ik = 1 | F_−ik) / p(f_ik = 0 | F_−ik) = m_−ik / (N − m_−ik) from the IBP formula."""
    F = np.array([[1, 0, 1], [1, 1, 0], [0, 1, 1], [1, 0, 0]], dtype=bool)
    N = 4
    for i, k in [(0, 1), (3, 2), (2, 0)]:
        on, off = F.copy(), F.copy()
        on[i, k], off[i, k] = True, False
        m = F[:, k].sum() - F[i, k]
        ratio = np.exp(sm.log_ibp(on, 2.0) - sm.log_ibp(off, 2.0))
        assert abs(ratio - m / (N - m)) < 1e-12


def test_dirichlet_multinomial_equals_polya_urn():
    """log p(z | f) with η integrated equals the sequential Pólya-urn predictive product."""
    rng = np.random.default_rng(11)
    active = np.array([True, False, True, True])
    idx = np.flatnonzero(active)
    z = rng.choice(idx, size=25)
    alpha, kappa = 0.7, 3.0
    Aw = alpha + kappa * np.eye(3)
    counts = np.zeros((3, 3))
    loc = np.searchsorted(idx, z)
    lp = -np.log(3)
    for t in range(1, z.size):
        j, k = loc[t - 1], loc[t]
        lp += np.log((Aw[j, k] + counts[j, k]) / (Aw[j].sum() + counts[j].sum()))
        counts[j, k] += 1
    assert abs(sm.log_dm(z, active, alpha, kappa) - lp) < 1e-10
    assert sm.log_dm(np.array([1, 0]), active, alpha, kappa) == -np.inf


def test_clamped_chain_equals_full_chain():
    """The run-by-run proposal chain of split–merge equals the full T-step clamped chain."""
    rng = np.random.default_rng(12)
    T, K = 40, 5
    for trial in range(5):
        free = rng.random(T) < 0.5
        free[:3] = trial % 2 == 0                # runs touching the start, or a clamped start
        z_cl = rng.integers(0, 3, T)             # clamped states among the 3 "other" features
        base = np.full((T, K), -np.inf)
        base[~free, z_cl[~free]] = 0.0
        base[free, 3:] = rng.normal(scale=2.0, size=(free.sum(), 2))
        active = np.array([[1, 1, 1, 1, 0], [1, 1, 1, 0, 1], [1, 1, 1, 1, 1]], dtype=bool)
        chain = smm._ClampedChain(base, free, np.where(free, 0, z_cl), active, 1.0, 5.0)
        li, lt = smm._sticky_log_trans(active, 1.0, 5.0)
        full = np.where(active[:, None, :], base[None], -np.inf)
        np.testing.assert_allclose(chain.log_marginal, forward(full, li, lt)[1], atol=1e-9)
        for o in range(3):
            z = chain.sample(o, rng)
            assert np.array_equal(z[~free], z_cl[~free]) and active[o, z].all()
            full_lp = path_log_prob(z, full[o], li[o], lt[o]) - forward(full[o], li[o], lt[o])[1]
            assert abs(chain.path_log_prob(o, z) - full_lp) < 1e-9


def test_anchor_rule_probabilities():
    """_anchor_log_prob is a distribution over ordered pairs of distinct samples and matches the
    frequencies of _random_anchors (AR data: the first sample of each series is never an anchor)."""
    ys = [np.random.default_rng(0).normal(size=(6, 2)), np.random.default_rng(1).normal(size=(5, 2))]
    data = sm.Data.from_series(ys, "ar1")
    z = [np.array([0, 0, 0, 1, 1, 2]), np.array([2, 2, 0, 0, 0])]
    samples = [(i, t) for i, v in enumerate(data.valid) for t in np.flatnonzero(v)]
    pairs = [(a, b) for a in samples for b in samples if a != b]
    p = np.exp([smm._anchor_log_prob(data, z, pair) for pair in pairs])
    assert abs(p.sum() - 1.0) < 1e-12
    rng = np.random.default_rng(2)
    index = {pair: n for n, pair in enumerate(pairs)}
    n = 20_000
    counts = np.bincount([index[smm._random_anchors(data, z, rng)] for _ in range(n)], minlength=len(pairs))
    assert 0.5 * np.abs(counts / n - p).sum() < 0.03


def _merged_state(data, hyp, seed):
    """The sampler's initial state: every sample in one feature."""
    return sm.initial_state(data, hyp, np.random.default_rng(seed))


def test_split_merge_detailed_balance():
    """For fixed anchors, the merge back from a proposed split has exactly the negated log ratio
    (the reverse allocation reproduces the forward proposal probability)."""
    data, hyp, zs = model_state("gaussian", seed=1, n_samples=80, subsets=((0, 1), (0, 1)))
    state = _merged_state(data, hyp, 0)
    for anchors in [((0, 3), (1, 60)), ((0, 10), (0, 70)), ((1, 5), (0, 40))]:
        prop = sm.propose_split_merge(state, data, hyp, np.random.default_rng(3), anchors)
        assert prop.kind == "split" and np.isfinite(prop.log_ratio)
        split_state = sm.State(F=prop.F, z=prop.z, M=np.repeat(state.M, 2, 0), Sigma=np.repeat(state.Sigma, 2, 0),
                               eta=np.ones((2, 2, 2)), a=state.a, gamma=state.gamma, prior=state.prior,
                               ll=np.zeros((2, 80, 2)))
        back = sm.propose_split_merge(split_state, data, hyp, np.random.default_rng(3), anchors)
        assert back.kind == "merge"
        assert abs(back.log_q - prop.log_q) < 1e-8
        assert abs(back.log_ratio + prop.log_ratio) < 1e-8
        # merging restores the original configuration
        assert all(np.array_equal(a, b) for a, b in zip(back.z, state.z))
        assert np.array_equal(back.F, state.F)


def test_split_merge_splits_two_distinct_states():
    """Started with both behaviours in one feature, split–merge alone separates them in ≤ 10 proposals."""
    data, hyp, zs = model_state("gaussian", seed=2, n_samples=120, subsets=((0, 1), (0, 1), (0, 1)))
    state = _merged_state(data, hyp, 0)
    # anchors in different true behaviours: a decisive split (a ratio of about e^600, from log densities in the thousands)
    first = [next((i, int(np.flatnonzero(z == k)[0])) for i, z in enumerate(zs) if (z == k).any()) for k in (0, 1)]
    prop = sm.propose_split_merge(state, data, hyp, np.random.default_rng(0), tuple(first))
    assert prop.kind == "split" and prop.log_ratio > 300
    rng = np.random.default_rng(0)
    for _ in range(10):
        sm.split_merge(state, data, hyp, rng)
        if state.K == 2:
            break
    assert state.K == 2
    assert v_measure_score(np.concatenate(zs), np.concatenate(state.z)) > 0.95


def test_sweep_keeps_state_consistent():
    data, hyp, _ = model_state("ar1", seed=3, n_samples=60)
    state = _merged_state(data, hyp, 0)
    rng = np.random.default_rng(1)
    for _ in range(3):
        sm.sweep(state, data, hyp, rng)
        K = state.K
        assert state.F.shape == (data.N, K) and state.eta.shape == (data.N, K, K)
        assert state.M.shape[0] == K == state.Sigma.shape[0] == state.ll.shape[2]
        assert state.F.any(axis=0).all()
        for i, z in enumerate(state.z):
            assert z.shape == (data.lengths[i],) and state.F[i, z].all()
        assert np.isfinite(sm.log_joint(state, data, hyp))


def _mcmc(data, hyp, n_sweeps, record):
    rng = np.random.default_rng(0)
    state = sm.initial_state(data, hyp, rng)
    out = []
    for it in range(n_sweeps):
        sm.sweep(state, data, hyp, rng)
        if it >= 100:
            out.append(record(state))
    return np.array(out, dtype=float)


@pytest.mark.slow
def test_sampler_matches_exact_posterior_one_series():
    """N = 1, two 1-D samples: the exact posterior over (K, z) with θ, η integrated is a sum over
    K of Poisson(γ)/K! weights (labelled features) times K ways for z_0 = z_1 or K(K − 1) for
    z_0 ≠ z_1; every move but the Gibbs pass on F (no shared features) must leave it invariant."""
    gamma, alpha, kappa = 2.0, 1.0, 5.0
    y = [np.array([[-0.7], [0.7]])]
    hyp = bp.BPHMM(emission="gaussian", covariance_prior="iw", gamma=gamma, alpha=alpha, kappa=kappa)._hyper(y)
    data = sm.Data.from_series(y, "gaussian")
    phi = data.phi[0]
    ml_same = em.log_marginal(hyp.base_prior, *em.scatter(phi, np.ones((2, 1))))[0]
    ml_diff = sum(em.log_marginal(hyp.base_prior, *em.scatter(phi[t:t + 1], np.ones((1, 1))))[0] for t in (0, 1))
    K = np.arange(1, 40)
    lpK = K * np.log(gamma) - gamma - gammaln(K + 1)
    same = lpK + np.log((alpha + kappa) / (K * alpha + kappa)) + ml_same
    diff = lpK + np.log(np.maximum(K - 1, 1e-300)) + np.log(alpha / (K * alpha + kappa)) + ml_diff
    Z = logsumexp(np.r_[same, diff])
    p_same = np.exp(logsumexp(same) - Z)
    EK = float((K * np.exp(np.logaddexp(same, diff) - Z)).sum())
    rec = _mcmc(data, hyp, 2500, lambda s: (s.K, s.z[0][0] == s.z[0][1]))
    assert 0.2 < p_same < 0.8
    assert abs(rec[:, 1].mean() - p_same) < 0.05, (rec[:, 1].mean(), p_same)
    assert abs(rec[:, 0].mean() - EK) < 0.2, (rec[:, 0].mean(), EK)


@pytest.mark.slow
def test_sampler_matches_exact_posterior_two_series():
    """N = 2 series of one 1-D sample each: enumeration over K ≤ 8 features and their column
    patterns ({series 0}, {series 1}, {both}); exercises the Gibbs pass on shared features too."""
    gamma = 1.0
    ys = [np.array([[-0.3]]), np.array([[0.3]])]
    hyp = bp.BPHMM(emission="gaussian", covariance_prior="iw", gamma=gamma)._hyper(ys)
    data = sm.Data.from_series(ys, "gaussian")
    phis = np.vstack(data.phi)
    ml_same = em.log_marginal(hyp.base_prior, *em.scatter(phis, np.ones((2, 1))))[0]
    ml_diff = sum(em.log_marginal(hyp.base_prior, *em.scatter(phis[i:i + 1], np.ones((1, 1))))[0] for i in (0, 1))
    rows = []
    for K in range(1, 9):
        # labelled-feature IBP for N = 2: γ^K / K! e^{−γ H_2} Π_k (2 − m_k)! (m_k − 1)! / 2!
        base = K * np.log(gamma) - gammaln(K + 1) - 1.5 * gamma + K * np.log(0.5)
        for pattern in itertools.product(range(3), repeat=K):
            pat = np.array(pattern)
            n0, n1, shared = np.sum(pat != 1), np.sum(pat != 0), np.sum(pat == 2)
            if n0 and n1:
                ps = shared / (n0 * n1)                   # z uniform over each series' features
                rows.append((K, shared, base + np.log(ps) + ml_same if ps else -np.inf,
                             base + np.log1p(-ps) + ml_diff if ps < 1 else -np.inf))
    rows = np.array(rows)
    Z = logsumexp(np.r_[rows[:, 2], rows[:, 3]])
    w = np.exp(np.logaddexp(rows[:, 2], rows[:, 3]) - Z)
    p_same = np.exp(logsumexp(rows[:, 2]) - Z)
    rec = _mcmc(data, hyp, 2500, lambda s: (s.K, s.z[0][0] == s.z[1][0], s.F.all(axis=0).sum()))
    assert 0.1 < p_same < 0.9
    assert abs(rec[:, 1].mean() - p_same) < 0.05, (rec[:, 1].mean(), p_same)
    assert abs(rec[:, 0].mean() - (w * rows[:, 0]).sum()) < 0.2
    assert abs(rec[:, 2].mean() - (w * rows[:, 1]).sum()) < 0.1


# --------------------------------------------------------------------------- recovery

def _v(emission, seed, **params):
    ys, zs = bp.simulate(emission, seed=seed)
    lab = bp.fit_labels(ys, seed=seed, emission=emission, **params)
    return v_measure_score(np.concatenate(zs), np.concatenate(lab.labels))


@pytest.mark.parametrize("emission", ["gaussian", "ar1"])
def test_recovers_segmentation_fixed_seed(emission):
    """4 series, 3 behaviours shared in overlapping subsets, data drawn from the model."""
    assert _v(emission, 0, n_iter=30, n_chains=1) >= 0.9


@pytest.mark.slow
@pytest.mark.parametrize("emission", ["gaussian", "ar1"])
def test_recovers_segmentation_over_seeds(emission):
    scores = [_v(emission, seed, n_iter=30, n_chains=1) for seed in range(1, 6)]
    assert sum(s >= 0.9 for s in scores) >= 4, scores


# --------------------------------------------------------------------------- estimator

def test_deterministic_given_seed():
    ys, _ = bp.simulate("gaussian", seed=4, n_samples=80)
    a = bp.fit_labels(ys, seed=3, emission="gaussian", n_iter=5, n_chains=2)
    b = bp.fit_labels(ys, seed=3, emission="gaussian", n_iter=5, n_chains=2)
    assert all(np.array_equal(x, y) for x, y in zip(a.labels, b.labels)) and a.score == b.score
    m1 = bp.BPHMM(emission="gaussian", n_iter=5, n_chains=1, random_state=1).fit(ys)
    m2 = bp.BPHMM(emission="gaussian", n_iter=5, n_chains=1, random_state=2).fit(ys)
    assert not np.array_equal(m1.log_prob_trace_, m2.log_prob_trace_)


def test_fit_labels_result():
    ys, _ = bp.simulate("ar1", seed=5, n_samples=60)
    lab = bp.fit_labels(ys, seed=0, n_iter=4, n_chains=2)
    assert isinstance(lab, Labelling)
    assert [x.shape for x in lab.labels] == [(60,)] * 4
    assert lab.n_states == len(np.unique(np.concatenate(lab.labels)))
    assert set(np.concatenate(lab.labels)) == set(range(lab.n_states))
    assert lab.info["emission"] == "ar1" and lab.info["n_iter"] == 4 and lab.info["n_chains"] == 2
    assert lab.info["n_features"] >= lab.n_states and lab.info["seconds"] > 0
    model = bp.BPHMM(n_iter=4, n_chains=2, random_state=0).fit(ys)
    assert model.log_prob_trace_.shape == (2, 4)
    assert model.log_prob_ == pytest.approx(model.log_prob_trace_.max())
    assert model.features_.dtype == bool and model.features_.shape[0] == 4
    # the features_ columns in label order: series i has every label it uses
    for i, labels in enumerate(model.labels_):
        assert model.features_[i, np.unique(labels)].all()


@pytest.mark.parametrize("covariance_prior", ["iw", "huang_wand"])
def test_covariance_prior_option(covariance_prior):
    ys, zs = bp.simulate("gaussian", seed=6, n_samples=100)
    lab = bp.fit_labels(ys, seed=0, emission="gaussian", covariance_prior=covariance_prior, n_iter=15, n_chains=1)
    assert v_measure_score(np.concatenate(zs), np.concatenate(lab.labels)) > 0.8


@pytest.mark.parametrize("emission", ["gaussian", "ar1"])
def test_edge_shapes(emission):
    """One 1-D series, series of 2 and 3 samples (shorter than the birth window), constant data."""
    rng = np.random.default_rng(14)
    for series in ([rng.normal(size=50)], [rng.normal(size=(3, 2)), rng.normal(size=(2, 2))], [np.zeros((10, 2))]):
        lab = bp.fit_labels(series, emission=emission, n_iter=3, n_chains=2)
        assert [x.shape for x in lab.labels] == [(len(y),) for y in series]
        assert np.isfinite(lab.score)


def test_bad_input_names_the_series():
    good = np.zeros((10, 2))
    bad = good.copy()
    bad[3, 1] = np.nan
    with pytest.raises(ValueError, match="series 1: contains NaN"):
        bp.fit_labels([good, bad])
    with pytest.raises(ValueError, match="series 2: 1 sample"):
        bp.fit_labels([good, good, np.zeros((1, 2))])
    with pytest.raises(ValueError, match="series 1: dimension 3"):
        bp.fit_labels([good, np.zeros((10, 3))])
    with pytest.raises(ValueError, match="emission"):
        bp.fit_labels([good], emission="hmm")
    with pytest.raises(ValueError, match="covariance_prior"):
        bp.fit_labels([good], covariance_prior="wishart")


def test_nearly_collinear_badly_scaled_columns_do_not_break_the_sampler():
    """Regression: a posterior draw of Σ in 9-D from such data came out numerically singular and the
    joint's matrix-normal density refused it (the invariant features of the primitives benchmark)."""
    from lfdpipe.segmenters.bphmm import fit_labels

    rng = np.random.default_rng(0)
    series = []
    for i in range(3):
        x = np.cumsum(rng.normal(size=(120, 1)), axis=0)
        tails = rng.standard_t(1.5, size=(120, 2)) * 30.0  # torsion-like heavy tails
        cols = [x, 1e3 * x + 1e-6 * rng.normal(size=(120, 1)), tails, rng.normal(size=(120, 5)) * 1e-3]
        series.append(np.hstack(cols))
    for emission in ("ar1", "gaussian"):
        result = fit_labels(series, seed=1, emission=emission, n_iter=8, n_chains=1)
        assert [len(x) for x in result.labels] == [120] * 3 and np.isfinite(result.score)
