"""The BP-HMM MCMC sampler (Fox et al. 2009; Hughes, Fox & Sudderth 2012).

Model (N series, K instantiated features, data dimension p)
-----------------------------------------------------------
* F ~ IBP(γ) (beta process with mass γ and concentration β = 1), F binary (N, K). The prior
  is evaluated on features up to relabelling (every column carries its own θ, so columns are
  distinguishable): log p(F) = K₊ log γ − γ H_N + Σ_k log[(N − m_k)! (m_k − 1)! / N!], with m_k
  the number of series with feature k and H_N the N-th harmonic number.
* η_i^{jk} ~ Gamma(α + κ δ_jk, 1) for every pair of features (the transition weights of
  series i); π_ij = η_i^{j·} restricted to the active features of i and normalised, so π_ij ~
  Dirichlet(α + κ δ_j·) over the active features. α is the transition concentration (γ_t in
  the brief), κ the sticky extra weight on self-transitions.
* z_i0 uniform over the active features of series i (a decision: the papers leave π_0 open),
  z_it | z_i,t−1 ~ π_i,z_{i,t−1}.
* θ_k = (M_k, Σ_k) ~ MNIW prior (:mod:`lfdpipe.segmenters.bphmm_emissions`), optionally with
  the shared Huang–Wand scales a.

One sweep (:func:`sweep`), in this order
----------------------------------------
1. Gibbs on the shared features f_ik (m_{−i,k} > 0) with z_i marginalised by the forward
   algorithm and η, θ fixed: p(f_ik = 1 | ·) ∝ (m_{−i,k}/N) p(y_i | f_i, η_i, θ). Pairs in
   different series and different features are conditionally independent (f_ik enters only
   row i's likelihood and column k's counts), so each forward pass updates one pair per series
   in a batch (a Latin-square schedule), which is exact Gibbs, only reordered.
2. Birth/death of unique features, one reversible-jump proposal per series (all series in one
   batch: they are conditionally independent). The birth proposes θ* from a defensive mixture,
   ½ prior + ½ posterior given a random window of the series (length uniform on
   ``birth_window``, position uniform); the window is an auxiliary variable drawn the same way
   for births and deaths, so both directions use the same mixture density. With the identity
   p(θ)/p(θ | W) = p(W)/p(W | θ), the density ratio needs only the window's marginal
   likelihood. The prior half keeps deaths of useless features possible (a pure data-driven
   density would make any feature that explains no window immortal). The η entries of the new
   feature come from their prior (they cancel). Acceptance ratio for a birth (U = number of
   unique features of the series, death picks one of them uniformly, a birth is proposed with
   probability 1 when U = 0 and ½ otherwise):
   (γ/N)/(U + 1) · p(θ*)/q(θ*) · p(y_i | f'_i)/p(y_i | f_i) · q_death/q_birth.
3. z_i for every series by backward filtering, forward sampling.
4. Split–merge with sequential allocation (Hughes et al. 2012; :mod:`.bphmm_splitmerge`), on
   (F, z) with θ of the split/merged features and η of the touched series integrated out
   (collapsed target: p(F) Π_i p(z_i | f_i) [Dirichlet-multinomial] Π_k p(Y_k) [MNIW
   marginal]). Two anchors, distinct (series, step) pairs, each a uniform sample of a uniformly
   drawn used feature (the ratio of the anchors' probabilities in the two states enters the MH
   ratio). Same feature k → split into a (anchor 1) and b (anchor 2); different → merge. The
   split visits the series having k in the order anchor 1, anchor 2, the rest at random; each
   chooses among {a}, {b}, {a, b} (anchors must keep theirs) in proportion to its marginal
   likelihood under a clamped HMM (steps not in k keep their state; steps in k may take the
   chosen new states; emissions are scored by the posterior predictive, a multivariate t,
   given the anchors' runs of k (≤ ±30 steps) plus the data allocated so far; transitions are
   the sticky prior mean), then draws its k-steps from that HMM by backward filtering, forward
   sampling, run by run. The merge's reverse probability replays this allocation on the merged
   state with the actual choices. Accepted by Metropolis–Hastings in log space; θ of the new
   features and η of the touched series are then drawn from their conditionals.
5. θ_k from the MNIW posterior given the data assigned to k.
6. η_i from its conditional: for active rows j, π_ij ~ Dir(α + κ δ_j + n_ij) and the row sum
   C_ij ~ Gamma(K_i α + κ) (independent of π_ij, and not informed by z), η_ij = C_ij π_ij;
   entries of inactive features from the prior.
7. Hyperparameters: the Huang–Wand scales a (Gibbs); optionally γ (conjugate Gibbs with a
   Gamma(1, 1) prior: γ | F ~ Gamma(1 + K₊, 1 + H_N)). α and κ stay fixed.

The whole sweep is checked against exact posteriors on problems small enough to enumerate
(tests/segmenters/test_bphmm.py): the frequencies of K, of shared features and of z_0 = z_1
agree within Monte Carlo error. Features that no step uses can stay active (in F) for a while:
they cost little likelihood, and a death needs the series to own them alone.
"""
from __future__ import annotations

import time

import numpy as np
from scipy.special import gammaln

from lfdpipe.segmenters import bphmm_emissions as em
from lfdpipe.segmenters.bphmm_messages import masked_log_params, path_log_prob, sample_states
from lfdpipe.segmenters.bphmm_splitmerge import SplitMergeProposal, propose_split_merge, split_merge
from lfdpipe.segmenters.bphmm_state import (Data, Hyper, State, _feature_stats, _loglik_all, _marginals, _masked,
                                            _point_theta, _prior_eta, _sample_eta, _set_theta, log_dm, log_ibp)

__all__ = ["Data", "Hyper", "SplitMergeProposal", "State", "initial_state", "log_collapsed", "log_dm", "log_ibp",
           "log_joint", "propose_split_merge", "split_merge", "sweep"]


# --------------------------------------------------------------------------- initial state

def initial_state(data: Data, hyp: Hyper, rng: np.random.Generator) -> State:
    """One feature shared by every series, z ≡ 0, θ and η drawn from their conditionals."""
    N = data.N
    F = np.ones((N, 1), dtype=bool)
    z = [np.zeros(n, dtype=int) for n in data.lengths]
    n, G = _feature_stats(data, z, 1)
    prior = hyp.base_prior
    a = None
    if hyp.covariance_prior == "huang_wand":
        _, Sig0 = _point_theta(prior, n, G)
        a = em.hw_sample_scale(Sig0, hyp.nu_hw, hyp.A_hw, rng)
        prior = em.hw_prior(hyp.base_prior, a, hyp.nu_hw)
    M, Sigma = em.sample_posterior(prior, n, G, rng)
    state = State(F=F, z=z, M=M, Sigma=Sigma, eta=_prior_eta(rng, N, 1, hyp.alpha, hyp.kappa), a=a,
                  gamma=float(hyp.gamma), prior=prior, ll=_loglik_all(data, M, Sigma),
                  stats={k: [0, 0] for k in ("gibbs_f", "birth", "death", "split", "merge")})
    _sample_eta(state, hyp, rng, range(N))
    return state


# --------------------------------------------------------------------------- 1. Gibbs on F

def gibbs_shared_features(state: State, data: Data, hyp: Hyper, rng: np.random.Generator) -> None:
    """Gibbs updates of every shared f_ik, z marginalised (batched over series, see module doc)."""
    N, K = state.F.shape
    logL = _marginals(state.ll, state.F, state.eta, data.lengths)
    for start in range(0, N, K):
        series = np.arange(start, min(N, start + K))
        for r in range(K):
            ks = (series + r) % K
            m_minus = state.F[:, ks].sum(axis=0) - state.F[series, ks]
            cur = state.F[series, ks]
            flip_rows = state.F[series].copy()
            flip_rows[np.arange(series.size), ks] = ~cur
            ok = (m_minus > 0) & (flip_rows.sum(axis=1) > 0)
            if not ok.any():
                continue
            sel, kk = series[ok], ks[ok]
            L_flip = _marginals(state.ll[sel], flip_rows[ok], state.eta[sel], data.lengths[sel])
            p1 = m_minus[ok] / N
            with np.errstate(divide="ignore"):
                lp_cur = np.where(cur[ok], np.log(p1), np.log1p(-p1)) + logL[sel]
                lp_flip = np.where(cur[ok], np.log1p(-p1), np.log(p1)) + L_flip
            # Gibbs: P(flip) = exp(lp_flip) / (exp(lp_cur) + exp(lp_flip))
            d = lp_flip - lp_cur
            p_flip = np.exp(-np.logaddexp(0.0, -d))
            flip = rng.random(sel.size) < p_flip
            state.stats["gibbs_f"][0] += sel.size
            state.stats["gibbs_f"][1] += int(flip.sum())
            state.F[sel[flip], kk[flip]] = ~state.F[sel[flip], kk[flip]]
            logL[sel[flip]] = L_flip[flip]


# --------------------------------------------------------------------------- 2. birth/death

def _window(rng, valid: np.ndarray, bounds: tuple[int, int]) -> np.ndarray:
    """Boolean mask of a random window of valid samples (length uniform on bounds, clipped)."""
    idx = np.flatnonzero(valid)
    lo = min(bounds[0], idx.size)
    hi = min(bounds[1], idx.size)
    length = int(rng.integers(lo, hi + 1))
    start = int(rng.integers(0, idx.size - length + 1))
    mask = np.zeros(valid.size, dtype=bool)
    mask[idx[start:start + length]] = True
    return mask


def birth_death(state: State, data: Data, hyp: Hyper, rng: np.random.Generator) -> None:
    """One reversible-jump birth or death of a unique feature per series (see module doc)."""
    N, K = state.F.shape
    D = data.phi[0].shape[1]
    m = state.F.sum(axis=0)
    unique = state.F & (m == 1)[None, :]
    U = unique.sum(axis=1)
    birth = (U == 0) | (rng.random(N) < 0.5)
    windows = [_window(rng, data.valid[i], hyp.birth_window) for i in range(N)]
    nW = np.empty(N)
    GW = np.empty((N, D, D))
    for i in range(N):
        nW[i], GW[i] = data.block_stats(i, windows[i])
    logML_W = em.log_marginal(state.prior, nW, GW)
    from_prior = rng.random(N) < 0.5
    Mp, Sp = em.sample_posterior(state.prior, np.where(from_prior, 0.0, nW), np.where(from_prior[:, None, None], 0.0, GW), rng)

    # batch over series: K + 1 states, the last one the proposed newborn
    ll = np.concatenate([state.ll, np.zeros((N, data.T_max, 1))], axis=2)
    active = np.concatenate([state.F, birth[:, None]], axis=1)
    dead = np.full(N, -1)
    log_pq = np.empty(N)                       # log p(θ)/q(θ) of the born or killed feature
    for i in range(N):
        T = data.lengths[i]
        if birth[i]:
            ll[i, :T, K] = em.loglik(data.phi[i], data.valid[i], Mp[i:i + 1], Sp[i:i + 1])[:, 0]
            lW = ll[i, :T, K][windows[i]].sum()
        else:
            dead[i] = rng.choice(np.flatnonzero(unique[i]))
            active[i, dead[i]] = False
            lW = state.ll[i, :T, dead[i]][windows[i]].sum()
        log_pq[i] = -np.logaddexp(np.log(0.5), np.log(0.5) + lW - logML_W[i])
    eta = np.zeros((N, K + 1, K + 1))
    eta[:, :K, :K] = state.eta
    new = _prior_eta(rng, N, K + 1, hyp.alpha, hyp.kappa)
    eta[:, K, :] = new[:, K, :]
    eta[:, :, K] = new[:, :, K]
    logL = _marginals(ll[:, :, :K], state.F, state.eta, data.lengths)
    logL_new = _marginals(ll, active, eta, data.lengths)
    lq_b = np.where(U == 0, 0.0, np.log(0.5))
    g = np.log(state.gamma / N)
    with np.errstate(invalid="ignore"):
        log_r_birth = g - np.log(U + 1) + log_pq + logL_new - logL + np.log(0.5) - lq_b
        lq_b_after = np.where(U - 1 == 0, 0.0, np.log(0.5))
        log_r_death = -g + np.log(np.maximum(U, 1)) - log_pq + logL_new - logL - np.log(0.5) + lq_b_after
    log_r = np.where(birth, log_r_birth, log_r_death)
    accept = np.log(rng.random(N)) < log_r
    for kind, mask in (("birth", birth), ("death", ~birth)):
        state.stats[kind][0] += int(mask.sum())
        state.stats[kind][1] += int((mask & accept).sum())

    born = np.flatnonzero(accept & birth)
    killed = dead[accept & ~birth]
    if born.size:
        Kb = born.size
        F = np.zeros((N, K + Kb), dtype=bool)
        F[:, :K] = state.F
        F[born, K + np.arange(Kb)] = True
        eta_all = np.zeros((N, K + Kb, K + Kb))
        eta_all[:, :K, :K] = state.eta
        fresh = _prior_eta(rng, N, K + Kb, hyp.alpha, hyp.kappa)
        eta_all[:, K:, :] = fresh[:, K:, :]
        eta_all[:, :, K:] = fresh[:, :, K:]
        for j, i in enumerate(born):           # the newborn's weights the acceptance used
            c = K + j
            eta_all[i, c, :K] = eta[i, K, :K]
            eta_all[i, :K, c] = eta[i, :K, K]
            eta_all[i, c, c] = eta[i, K, K]
        state.F, state.eta = F, eta_all
        _set_theta(state, data, np.concatenate([state.M, Mp[born]]), np.concatenate([state.Sigma, Sp[born]]))
    if killed.size:
        _remove_features(state, killed)


def _remove_features(state: State, ks) -> None:
    """Delete features ``ks`` (columns of F, rows/columns of η, θ, ll; z relabelled)."""
    K = state.K
    keep = np.setdiff1d(np.arange(K), np.asarray(ks))
    remap = np.full(K, -1)                                   # old index -> new (−1: removed)
    remap[keep] = np.arange(keep.size)
    state.F = state.F[:, keep]
    state.eta = state.eta[:, keep][:, :, keep]
    state.M, state.Sigma = state.M[keep], state.Sigma[keep]
    state.ll = state.ll[:, :, keep]
    state.z = [remap[z] for z in state.z]                    # stale labels of removed features: −1


# --------------------------------------------------------------------------- 3. z

def sample_z(state: State, data: Data, rng: np.random.Generator) -> None:
    """Every z_i by backward filtering, forward sampling (one batched pass)."""
    li, lt = masked_log_params(state.eta, state.F)
    z, _ = sample_states(_masked(state.ll, state.F), li, lt, rng, data.lengths)
    state.z = [z[i, :n].copy() for i, n in enumerate(data.lengths)]


# --------------------------------------------------------------------------- 5.-7.

def sample_theta(state: State, data: Data, rng: np.random.Generator) -> None:
    """θ_k from the MNIW posterior given the data assigned to k (prior draw if none)."""
    n, G = _feature_stats(data, state.z, state.K)
    M, Sigma = em.sample_posterior(state.prior, n, G, rng)
    _set_theta(state, data, M, Sigma)

def sample_hyper(state: State, data: Data, hyp: Hyper, rng: np.random.Generator) -> None:
    """Huang–Wand scales a (then the conditional prior of θ) and optionally γ."""
    if hyp.covariance_prior == "huang_wand":
        state.a = em.hw_sample_scale(state.Sigma, hyp.nu_hw, hyp.A_hw, rng)
        state.prior = em.hw_prior(hyp.base_prior, state.a, hyp.nu_hw)
    if hyp.sample_gamma:
        H = float(np.sum(1.0 / np.arange(1, data.N + 1)))
        state.gamma = float(rng.gamma(1.0 + state.K, 1.0 / (1.0 + H)))


def log_joint(state: State, data: Data, hyp: Hyper) -> float:
    """log p(F, η, z, θ, a, y) at the current state, nats (η through the normalised rows π_ij).

    The terms: IBP, Dirichlet densities of the active rows π_ij, the state paths and emissions
    (path probability under the current transitions), the MNIW prior of every θ_k and, with the
    Huang–Wand prior, log p(a) (and log p(γ) when γ is sampled).
    """
    lp = log_ibp(state.F, state.gamma)
    li, lt = masked_log_params(state.eta, state.F)
    zpad = np.zeros((data.N, data.T_max), dtype=int)
    for i, z in enumerate(state.z):
        zpad[i, :z.size] = z
    lp += float(path_log_prob(zpad, _masked(state.ll, state.F), li, lt, data.lengths).sum())
    for i in range(data.N):
        idx = np.flatnonzero(state.F[i])
        Aj = hyp.alpha + hyp.kappa * np.eye(idx.size)
        logpi = lt[i][np.ix_(idx, idx)]
        lp += float(np.sum(gammaln(Aj.sum(1)) - gammaln(Aj).sum(1) + ((Aj - 1) * logpi).sum(1)))
    lp += float(em.log_prior_density(state.prior, state.M, state.Sigma).sum())
    if state.a is not None:
        lp += em.hw_log_prior(state.a, hyp.A_hw)
    if hyp.sample_gamma:
        lp += -state.gamma                                # Gamma(1, 1)
    return lp


def log_collapsed(state: State, data: Data, hyp: Hyper) -> float:
    """log p(F, z, a, y) with θ and η integrated out, nats: the score that ranks samples.

    log p(F) + Σ_i log p(z_i | f_i) (Dirichlet-multinomial) + Σ_k log p(Y_k | a) (MNIW marginal
    of the data assigned to k) + log p(a) (Huang–Wand; and log p(γ) when γ is sampled). Unlike
    :func:`log_joint` it does not compare densities over parameter spaces of different
    dimension: with θ and η instantiated, a sample with more features can have the higher joint
    density only because each extra θ_k sits where the (data-adapted) prior density exceeds one,
    which on AR(1) data drawn from the model ranked an over-split sample (V-measure 0.75) above
    the true segmentation (0.99).
    """
    lp = log_ibp(state.F, state.gamma)
    lp += sum(log_dm(z, state.F[i], hyp.alpha, hyp.kappa) for i, z in enumerate(state.z))
    n, G = _feature_stats(data, state.z, state.K)
    lp += float(em.log_marginal(state.prior, n, G).sum())
    if state.a is not None:
        lp += em.hw_log_prior(state.a, hyp.A_hw)
    if hyp.sample_gamma:
        lp += -state.gamma
    return float(lp)


def sweep(state: State, data: Data, hyp: Hyper, rng: np.random.Generator) -> None:
    """One MCMC iteration: moves 1–7 of the module doc, in order (wall seconds per move are
    accumulated in ``state.seconds``)."""
    def timed(name, fn, *args):
        start = time.perf_counter()
        fn(*args)
        state.seconds[name] = state.seconds.get(name, 0.0) + time.perf_counter() - start

    timed("gibbs_f", gibbs_shared_features, state, data, hyp, rng)
    timed("birth_death", birth_death, state, data, hyp, rng)
    timed("z", sample_z, state, data, rng)
    for _ in range(hyp.n_split_merge):
        timed("split_merge", split_merge, state, data, hyp, rng)
    _drop_empty(state)
    timed("theta", sample_theta, state, data, rng)
    timed("eta", _sample_eta, state, hyp, rng, range(data.N))
    timed("hyper", sample_hyper, state, data, hyp, rng)


def _drop_empty(state: State) -> None:
    """Remove features no series has (cannot arise from the moves, kept as a guard)."""
    empty = np.flatnonzero(~state.F.any(axis=0))
    if empty.size:
        _remove_features(state, empty)
