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
4. Split–merge with sequential allocation (Hughes et al. 2012), on (F, z) with θ of the
   split/merged features and η of the touched series integrated out (collapsed target:
   p(F) Π_i p(z_i | f_i) [Dirichlet-multinomial] Π_k p(Y_k) [MNIW marginal]). Two anchors,
   distinct (series, step) pairs, each a uniform sample of a uniformly drawn used feature (the
   ratio of the anchors' probabilities in the two states enters the MH ratio, see
   :func:`_anchor_log_prob`). Same feature k → split into a
   (anchor 1) and b (anchor 2); different → merge. The split visits the series having k in the
   order anchor 1, anchor 2, the rest at random; each chooses among {a}, {b}, {a, b} (anchors
   must keep theirs) in proportion to its marginal likelihood under a clamped HMM (steps not in
   k keep their state; steps in k may take the chosen new states; emissions are scored by the
   posterior predictive (multivariate t) given windows around the anchors plus the data
   allocated so far; transitions are the sticky prior mean), then draws its k-steps from that HMM by backward filtering, forward
   sampling. The merge's reverse probability replays this allocation on the merged state with
   the actual choices. Accepted by Metropolis–Hastings in log space; θ of the new features and
   η of the touched series are then drawn from their conditionals.
5. θ_k from the MNIW posterior given the data assigned to k.
6. η_i from its conditional: for active rows j, π_ij ~ Dir(α + κ δ_j + n_ij) and the row sum
   C_ij ~ Gamma(K_i α + κ) (independent of π_ij, and not informed by z), η_ij = C_ij π_ij;
   entries of inactive features from the prior.
7. Hyperparameters: the Huang–Wand scales a (Gibbs); optionally γ (conjugate Gibbs with a
   Gamma(1, 1) prior: γ | F ~ Gamma(1 + K₊, 1 + H_N)). α and κ stay fixed.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from scipy.special import gammaln, logsumexp

from lfdpipe.segmenters import bphmm_emissions as em
from lfdpipe.segmenters.bphmm_messages import backward, forward, masked_log_params, path_log_prob, sample_states

__all__ = ["Data", "Hyper", "SplitMergeProposal", "State", "initial_state", "log_collapsed", "log_joint",
           "propose_split_merge", "sweep"]


# --------------------------------------------------------------------------- containers

@dataclass
class Data:
    """Regressors of the (standardised) series, padded into one batch.

    Attributes
    ----------
    phi : list of ndarray, shapes (T_i, q + p)
    valid : list of ndarray of bool, shapes (T_i,)
    lengths : ndarray of int, shape (N,)
    outer : ndarray, shape (Σ T_i, (q + p)²)
        φ_t φ_tᵀ of every sample, flattened, zero where not valid (for sufficient statistics).
    offsets : ndarray of int, shape (N + 1,)
        Series i occupies rows offsets[i]:offsets[i + 1] of ``outer``.
    valid_offsets : ndarray of int, shape (N + 1,)
        The same for the samples in the likelihood only.
    """

    phi: list
    valid: list
    lengths: np.ndarray
    outer: np.ndarray
    offsets: np.ndarray
    valid_offsets: np.ndarray

    @classmethod
    def from_series(cls, series, emission: str) -> Data:
        phi, valid = zip(*(em.regressors(y, emission) for y in series))
        cat = np.vstack(phi)
        D = cat.shape[1]
        outer = (cat[:, :, None] * cat[:, None, :]).reshape(-1, D * D) * np.concatenate(valid)[:, None]
        lengths = np.array([len(v) for v in valid])
        n_valid = np.array([v.sum() for v in valid])
        return cls(list(phi), list(valid), lengths, outer, np.concatenate([[0], np.cumsum(lengths)]),
                   np.concatenate([[0], np.cumsum(n_valid)]))

    @property
    def N(self) -> int:
        return len(self.phi)

    @property
    def T_max(self) -> int:
        return int(self.lengths.max())

    def block_stats(self, i: int, mask: np.ndarray) -> tuple[float, np.ndarray]:
        """n and G of the samples of series i selected by ``mask`` (shape (T_i,))."""
        D = self.phi[0].shape[1]
        rows = self.outer[self.offsets[i]:self.offsets[i + 1]][mask]
        return float(self.valid[i][mask].sum()), rows.sum(axis=0).reshape(D, D)


@dataclass(frozen=True)
class Hyper:
    """Fixed settings of one chain (see :class:`lfdpipe.segmenters.bphmm.BPHMM` for meanings)."""

    base_prior: em.MNIWPrior
    gamma: float = 2.0
    alpha: float = 1.0
    kappa: float = 50.0
    covariance_prior: str = "huang_wand"
    nu_hw: float = 2.0
    A_hw: np.ndarray | None = None
    sample_gamma: bool = False
    n_split_merge: int = 3
    birth_window: tuple[int, int] = (20, 60)
    seed_halfwidth: int = 30


@dataclass
class State:
    """The sampler's state; features are the columns 0 … K − 1.

    Attributes
    ----------
    F : ndarray of bool, shape (N, K)
    z : list of ndarray of int, shapes (T_i,)
    M : ndarray, shape (K, p, q)
    Sigma : ndarray, shape (K, p, p)
    eta : ndarray, shape (N, K, K)
    a : ndarray, shape (p,) or None
        Huang–Wand scales (None with the plain inverse-Wishart prior).
    gamma : float
    prior : MNIWPrior
        The current conditional prior of θ (depends on a).
    ll : ndarray, shape (N, T_max, K)
        Per-sample log-likelihoods under the current θ, 0 on padded and invalid steps.
    stats : dict
        Move counters (proposed/accepted), for reports.
    seconds : dict
        Wall seconds spent in each move, summed over sweeps.
    """

    F: np.ndarray
    z: list
    M: np.ndarray
    Sigma: np.ndarray
    eta: np.ndarray
    a: np.ndarray | None
    gamma: float
    prior: em.MNIWPrior
    ll: np.ndarray
    stats: dict = field(default_factory=dict)
    seconds: dict = field(default_factory=dict)

    @property
    def K(self) -> int:
        return int(self.F.shape[1])


# --------------------------------------------------------------------------- small pieces

def _loglik_all(data: Data, M: np.ndarray, Sigma: np.ndarray) -> np.ndarray:
    """(N, T_max, K) per-sample log-likelihoods, 0 on padded steps."""
    out = np.zeros((data.N, data.T_max, M.shape[0]))
    for i in range(data.N):
        out[i, :data.lengths[i]] = em.loglik(data.phi[i], data.valid[i], M, Sigma)
    return out


def _masked(ll: np.ndarray, active: np.ndarray) -> np.ndarray:
    """Emission log-likelihoods with inactive states at −inf (ll (B, T, K), active (B, K))."""
    return np.where(active[:, None, :], ll, -np.inf)


def _marginals(ll, F, eta, lengths) -> np.ndarray:
    """log p(y_i | f_i, η_i, θ) for a batch, z marginalised (forward algorithm)."""
    li, lt = masked_log_params(eta, F)
    return forward(_masked(ll, F), li, lt, lengths)[1]


def _prior_eta(rng, n: int, K: int, alpha: float, kappa: float) -> np.ndarray:
    """η ~ Gamma(α + κ δ_jk, 1), shape (n, K, K)."""
    shape = alpha + kappa * np.eye(K)
    return np.maximum(rng.gamma(np.broadcast_to(shape, (n, K, K))), 1e-300)


def log_ibp(F: np.ndarray, gamma: float) -> float:
    """log p(F) of the IBP(γ) on features up to relabelling (columns with m_k = 0 ignored)."""
    N = F.shape[0]
    m = F.sum(axis=0)
    m = m[m > 0]
    H = float(np.sum(1.0 / np.arange(1, N + 1)))
    return float(m.size * np.log(gamma) - gamma * H + np.sum(gammaln(N - m + 1) + gammaln(m) - gammaln(N + 1)))


def _transition_counts(z: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """Counts n_jk of transitions among the features ``idx`` (z must use only those)."""
    Ka = idx.size
    loc = np.searchsorted(idx, z)
    return np.bincount(loc[:-1] * Ka + loc[1:], minlength=Ka * Ka).reshape(Ka, Ka)


def log_dm(z: np.ndarray, active: np.ndarray, alpha: float, kappa: float) -> float:
    """log p(z_i | f_i) with η_i integrated out (uniform z_0, sticky Dirichlet rows), nats."""
    idx = np.flatnonzero(active)
    if not np.all(active[z]):
        return -np.inf
    n = _transition_counts(z, idx)
    A = alpha + kappa * np.eye(idx.size)
    return float(-np.log(idx.size) + np.sum(gammaln(A.sum(1)) - gammaln(A.sum(1) + n.sum(1)))
                 + np.sum(gammaln(A + n) - gammaln(A)))


def _feature_stats(data: Data, z: list, K: int) -> tuple[np.ndarray, np.ndarray]:
    """n (K,) and G (K, D, D) of the data assigned to each feature."""
    zc = np.concatenate(z)
    onehot = np.zeros((zc.size, K))
    onehot[np.arange(zc.size), zc] = 1.0
    D = data.phi[0].shape[1]
    valid = np.concatenate(data.valid)
    w = onehot * valid[:, None]
    return w.sum(axis=0), (w.T @ data.outer).reshape(K, D, D)


def _set_theta(state: State, data: Data, M: np.ndarray, Sigma: np.ndarray) -> None:
    state.M, state.Sigma = M, Sigma
    state.ll = _loglik_all(data, M, Sigma)


def _point_theta(prior: em.MNIWPrior, n: np.ndarray, G: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Posterior means M_n and Σ̂ = S_n / ν_n (the inverse of E[Σ⁻¹]), batched."""
    Mn, _, nun, Sn = em.posterior(prior, n, G)
    return Mn, Sn / nun[:, None, None]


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


# --------------------------------------------------------------------------- 4. split-merge

def _sticky_log_trans(active: np.ndarray, alpha: float, kappa: float) -> tuple[np.ndarray, np.ndarray]:
    """Uniform initial and prior-mean sticky transitions over the active states (batched (B, K))."""
    K = active.shape[-1]
    w = np.broadcast_to(alpha + kappa * np.eye(K), active.shape[:-1] + (K, K))
    return masked_log_params(w, active)


class _ClampedChain:
    """One series' proposal HMM in which only the ``free`` steps are uncertain, for several options.

    Steps outside ``free`` are clamped to ``z_clamped`` (their emission rows in ``base`` are 0 at
    that state and −inf elsewhere). Given them, the maximal runs of free steps are conditionally
    independent, so each run is handled as its own short chain, extended by its clamped
    neighbours (probability one) so that the transitions into and out of the run are inside it;
    the transitions between two clamped steps, and the initial probability of a clamped first
    step, are a constant computed without a loop. All runs and options share one batched pass
    whose length is the longest run, not T. The result equals the full T-step chain (tested).

    Parameters
    ----------
    base : ndarray, shape (T, K)
        Emission log-likelihoods (−inf: not allowed).
    free : ndarray of bool, shape (T,)
    z_clamped : ndarray of int, shape (T,)
    active : ndarray of bool, shape (n_opt, K)
        The active states of each option; transitions are the sticky prior mean over them.
    alpha, kappa : float
    """

    def __init__(self, base, free, z_clamped, active, alpha: float, kappa: float):
        T, K = base.shape
        self.z_clamped = np.asarray(z_clamped, dtype=int)
        n_opt = active.shape[0]
        li, lt = _sticky_log_trans(active, alpha, kappa)
        clamped = ~free
        pairs = np.flatnonzero(clamped[:-1] & clamped[1:]) + 1
        zc = self.z_clamped
        const = lt[:, zc[pairs - 1], zc[pairs]].sum(axis=1) + (li[:, zc[0]] if clamped[0] else 0.0)
        d = np.diff(np.concatenate([[0], free.astype(np.int8), [0]]))
        starts, ends = np.flatnonzero(d == 1), np.flatnonzero(d == -1)
        self.lo, self.hi = np.maximum(starts - 1, 0), np.minimum(ends + 1, T)
        R = starts.size
        self.R = R
        if R == 0:
            self.log_marginal = const
            return
        self.L = self.hi - self.lo
        Lmax = int(self.L.max())
        ll = np.zeros((n_opt, R, Lmax, K))
        for r in range(R):
            ll[:, r, :self.L[r]] = base[self.lo[r]:self.hi[r]]
        ll = np.where(active[:, None, None, :], ll, -np.inf)
        init = np.where((starts > 0)[None, :, None], 0.0, li[:, None, :])   # a clamped first row selects
        self.ll, self.init = ll, init
        self.trans = np.broadcast_to(lt[:, None], (n_opt, R, K, K))
        self.lengths = np.broadcast_to(self.L, (n_opt, R))
        self.lb = backward(ll, self.trans, self.lengths)
        self.log_Z = logsumexp(init + ll[:, :, 0] + self.lb[:, :, 0], axis=-1)    # (n_opt, R)
        self.log_marginal = self.log_Z.sum(axis=1) + const

    def sample(self, o: int, rng: np.random.Generator) -> np.ndarray:
        """A path of option ``o`` from its posterior (clamped steps unchanged), shape (T,)."""
        z = self.z_clamped.copy()
        if self.R == 0:
            return z
        zw, _ = sample_states(self.ll[o], self.init[o], self.trans[o], rng, self.L, log_beta=self.lb[o])
        for r in range(self.R):
            z[self.lo[r]:self.hi[r]] = zw[r, :self.L[r]]
        return z

    def path_log_prob(self, o: int, z: np.ndarray) -> float:
        """log p(z | clamped steps, y) under option ``o``, nats."""
        if self.R == 0:
            return 0.0 if np.array_equal(z, self.z_clamped) else -np.inf
        zw = np.zeros((self.R, self.ll.shape[2]), dtype=int)
        for r in range(self.R):
            zw[r, :self.L[r]] = z[self.lo[r]:self.hi[r]]
        lp = path_log_prob(zw, self.ll[o], self.init[o], self.trans[o], self.L) - self.log_Z[o]
        return float(lp.sum())


def _seed_window(in_k: np.ndarray, t: int, h: int) -> np.ndarray:
    """Mask of the run of merged-feature steps containing anchor step t, clipped to t ± h.

    A run (one segment of the merged feature) is usually one behaviour even when the feature
    mixes several, so its data estimate the anchor's behaviour; a plain window could straddle
    two segments of different behaviours.
    """
    T = in_k.size
    lo = t
    while lo > max(0, t - h) and in_k[lo - 1]:
        lo -= 1
    hi = t
    while hi < min(T - 1, t + h) and in_k[hi + 1]:
        hi += 1
    mask = np.zeros(T, dtype=bool)
    mask[lo:hi + 1] = True
    return mask


def _allocate(data: Data, hyp: Hyper, prior: em.MNIWPrior, order, anchors, in_k: dict, z_local: dict,
              others_active: dict, n_others: int, rng, target: dict | None = None):
    """Sequential allocation of the steps of merged feature k to new features a and b.

    Local state indices: 0 … n_others − 1 the features not involved, ``A = n_others`` and
    ``B = n_others + 1`` the two new ones.

    Parameters
    ----------
    order : sequence of int
        Series in allocation order (anchors first).
    anchors : ((i, t), (j, u))
        Anchor 1 must end in a, anchor 2 in b.
    in_k : dict series -> ndarray of bool, shape (T_s,)
        Steps currently in the merged feature.
    z_local : dict series -> ndarray of int
        Local states of the other steps (values at in_k steps are ignored).
    others_active : dict series -> ndarray of bool, shape (n_others,)
    target : dict series -> (choice, z) or None
        None: sample choices and paths. Otherwise: evaluate the probability of these choices
        (0 = {a}, 1 = {b}, 2 = {a, b}) and local paths.

    Returns
    -------
    log_q : float
        log probability of the allocation (choices and paths), nats.
    result : dict series -> (choice, z_local_new)
    """
    (i1, t1), (i2, t2) = anchors
    A, B = n_others, n_others + 1
    Kl = n_others + 2
    h = hyp.seed_halfwidth
    stats = []
    for (s, t) in anchors:
        stats.append(data.block_stats(s, _seed_window(in_k[s], t, h)))
    nab = np.array([stats[0][0], stats[1][0]])
    Gab = np.stack([stats[0][1], stats[1][1]])
    log_q = 0.0
    result = {}
    option_sets = np.array([[True, False], [False, True], [True, True]])
    for s in order:
        T = data.lengths[s]
        allowed = [0, 1, 2]
        if s == i1:
            allowed = [c for c in allowed if option_sets[c][0]]
        if s == i2:
            allowed = [c for c in allowed if option_sets[c][1]]
        ll_ab = em.predictive_loglik(prior, nab, Gab, data.phi[s], data.valid[s])   # (T, 2)
        ks = in_k[s]
        base = np.full((T, Kl), -np.inf)
        base[~ks, z_local[s][~ks]] = 0.0
        base[ks, A] = ll_ab[ks, 0]
        base[ks, B] = ll_ab[ks, 1]
        if s == i1:
            base[t1, B] = -np.inf
        if s == i2:
            base[t2, A] = -np.inf
        n_opt = len(allowed)
        act = np.zeros((n_opt, Kl), dtype=bool)
        act[:, :n_others] = others_active[s]
        for o, c in enumerate(allowed):
            act[o, A], act[o, B] = option_sets[c]
        chain = _ClampedChain(base, ks, np.where(ks, 0, z_local[s]), act, hyp.alpha, hyp.kappa)
        logml = chain.log_marginal
        log_p_opt = logml - logsumexp(logml)
        if target is None:
            o = int(rng.choice(n_opt, p=np.exp(log_p_opt - logsumexp(log_p_opt))))
            zs = chain.sample(o, rng)
        else:
            c, zs = target[s]
            if c not in allowed:
                return -np.inf, result
            o = allowed.index(c)
        log_q += float(log_p_opt[o] + chain.path_log_prob(o, zs))
        result[s] = (allowed[o], zs)
        for col, lab in ((0, A), (1, B)):
            n_add, G_add = data.block_stats(s, ks & (zs == lab))
            nab[col] += n_add
            Gab[col] += G_add
    return log_q, result


def _collapsed_terms(data: Data, hyp: Hyper, prior, F, z, series, features) -> float:
    """Σ_{i∈series} log p(z_i | f_i) + Σ_{k∈features} log p(Y_k) (θ, η integrated)."""
    out = sum(log_dm(z[i], F[i], hyp.alpha, hyp.kappa) for i in series)
    D = data.phi[0].shape[1]
    n = np.zeros(len(features))
    G = np.zeros((len(features), D, D))
    for i in range(data.N):
        for j, k in enumerate(features):
            nn, GG = data.block_stats(i, z[i] == k)
            n[j] += nn
            G[j] += GG
    return float(out + em.log_marginal(prior, n, G).sum())


@dataclass
class SplitMergeProposal:
    """A split or merge proposal before the accept step.

    Attributes
    ----------
    kind : {"split", "merge"}
    log_ratio : float
        log of the Metropolis–Hastings ratio, nats (−inf: impossible).
    log_q : float
        log probability of the split allocation (generated, or of the current split state).
    F, z : the proposed configuration (features: the untouched ones, then the new ones)
    others : ndarray of int
        Current indices of the untouched features, in their new order.
    series : ndarray of int
        The series that have an involved feature.
    """

    kind: str
    log_ratio: float
    log_q: float
    F: np.ndarray
    z: list
    others: np.ndarray
    series: np.ndarray


def _valid_labels(data: Data, z: list) -> np.ndarray:
    """Labels of the samples in the likelihood, all series concatenated, shape (n_valid,)."""
    return np.concatenate([zi[v] for zi, v in zip(z, data.valid)])


def _valid_position(data: Data, anchor: tuple[int, int]) -> int:
    i, t = anchor
    return int(data.valid_offsets[i] + np.count_nonzero(data.valid[i][:t]))


def _anchor_log_prob(data: Data, z: list, anchors) -> float:
    """log probability of drawing ``anchors`` under the anchor rule, given labels z.

    The rule: anchor 1 is a sample of a feature drawn uniformly among the used ones, uniform
    within it; anchor 2 likewise among the features that still have a sample other than anchor 1.
    Compared with uniform samples this proposes merges of small features as often as of large
    ones (uniform samples hit a pair of 50-sample features among 2 500 samples once in ~1 000
    proposals); the rule depends on the state, so the MH ratio carries
    P_proposed(anchors) / P_current(anchors) (anchors as an auxiliary variable redrawn each move).
    """
    lab = _valid_labels(data, z)
    g1, g2 = (_valid_position(data, a) for a in anchors)
    used, counts = np.unique(lab, return_counts=True)
    avail = counts - (used == lab[g1])
    n1 = counts[used == lab[g1]][0]
    n2 = avail[used == lab[g2]][0]
    return float(-np.log(used.size) - np.log(n1) - np.log(np.count_nonzero(avail)) - np.log(n2))


def _random_anchors(data: Data, z: list, rng) -> tuple[tuple[int, int], tuple[int, int]] | None:
    """Two distinct (series, step) pairs drawn by the anchor rule of :func:`_anchor_log_prob`."""
    lab = _valid_labels(data, z)
    if lab.size < 2:
        return None
    used, counts = np.unique(lab, return_counts=True)
    k1 = rng.choice(used)
    g1 = int(rng.choice(np.flatnonzero(lab == k1)))
    avail = counts - (used == k1)
    k2 = rng.choice(used[avail > 0])
    cand = np.flatnonzero(lab == k2)
    g2 = int(rng.choice(cand[cand != g1]))
    out = []
    for g in (g1, g2):
        i = int(np.searchsorted(data.valid_offsets, g, side="right") - 1)
        out.append((i, int(np.flatnonzero(data.valid[i])[g - data.valid_offsets[i]])))
    return out[0], out[1]


def split_merge(state: State, data: Data, hyp: Hyper, rng: np.random.Generator) -> bool:
    """One split–merge proposal with sequential allocation (see module doc); True if accepted."""
    anchors = _random_anchors(data, state.z, rng)
    if anchors is None:
        return False
    prop = propose_split_merge(state, data, hyp, rng, anchors)
    state.stats[prop.kind][0] += 1
    if not np.log(rng.random()) < prop.log_ratio:
        return False
    state.stats[prop.kind][1] += 1
    _commit(state, data, hyp, rng, prop.F, prop.z, prop.others, prop.series)
    return True


def propose_split_merge(state: State, data: Data, hyp: Hyper, rng: np.random.Generator,
                        anchors) -> SplitMergeProposal:
    """The split (anchors on one feature) or merge (on two) proposal and its log MH ratio.

    Parameters
    ----------
    anchors : ((i1, t1), (i2, t2))
        Distinct (series, step) pairs.
    """
    N, K = state.F.shape
    (i1, t1), (i2, t2) = anchors
    k1, k2 = int(state.z[i1][t1]), int(state.z[i2][t2])
    split = k1 == k2
    involved = [k1] if split else [k1, k2]
    others = np.setdiff1d(np.arange(K), involved)
    n_others = others.size
    loc = np.full(K, -1)
    loc[others] = np.arange(n_others)
    series = np.flatnonzero(state.F[:, involved].any(axis=1))
    rest = [s for s in rng.permutation(series) if s not in (i1, i2)]
    order = [i1] + ([i2] if i2 != i1 else []) + rest
    in_k = {s: np.isin(state.z[s], involved) for s in series}
    z_local = {s: np.where(in_k[s], 0, loc[state.z[s]]) for s in series}
    others_active = {s: state.F[s, others] for s in series}
    A, B = n_others, n_others + 1

    # the two configurations in a common local numbering: others, then a, b (split) or k (merged)
    def global_config(result):
        """F and z with a, b (or the merged k) appended after the others."""
        F_new = np.zeros((N, n_others + 2), dtype=bool)
        F_new[:, :n_others] = state.F[:, others]
        z_new = [loc[z] if z.size else z for z in state.z]
        for s in series:
            c, zs = result[s]
            F_new[s, A] = c in (0, 2)
            F_new[s, B] = c in (1, 2)
            z_new[s] = np.where(in_k[s], zs, z_local[s])
        return F_new, z_new

    merged_F = np.zeros((N, n_others + 1), dtype=bool)
    merged_F[:, :n_others] = state.F[:, others]
    merged_F[series, n_others] = True
    merged_z = [np.where(np.isin(z, involved), n_others, loc[z]) for z in state.z]

    if split:
        log_q, result = _allocate(data, hyp, state.prior, order, anchors, in_k, z_local, others_active,
                                  n_others, rng)
        split_F, split_z = global_config(result)
    else:
        split_F = np.zeros((N, n_others + 2), dtype=bool)
        split_F[:, :n_others] = state.F[:, others]
        split_F[:, A], split_F[:, B] = state.F[:, k1], state.F[:, k2]
        zl = {s: np.where(state.z[s] == k1, A, np.where(state.z[s] == k2, B, loc[state.z[s]])) for s in series}
        split_z = [zl[s] if s in zl else loc[state.z[s]] for s in range(N)]
        target = {s: ({(True, False): 0, (False, True): 1, (True, True): 2}[(bool(split_F[s, A]),
                                                                              bool(split_F[s, B]))], zl[s])
                  for s in series}
        log_q, _ = _allocate(data, hyp, state.prior, order, anchors, in_k, z_local, others_active,
                             n_others, rng, target=target)
    kind = "split" if split else "merge"
    if not np.isfinite(log_q):
        return SplitMergeProposal(kind, -np.inf, log_q, merged_F, merged_z, others, series)
    lp_split = log_ibp(split_F, state.gamma) + _collapsed_terms(data, hyp, state.prior, split_F, split_z,
                                                                 series, [A, B])
    lp_merged = log_ibp(merged_F, state.gamma) + _collapsed_terms(data, hyp, state.prior, merged_F, merged_z,
                                                                   series, [n_others])
    anchor_split = _anchor_log_prob(data, split_z, anchors)
    anchor_merged = _anchor_log_prob(data, merged_z, anchors)
    if split:
        return SplitMergeProposal(kind, lp_split - lp_merged - log_q + anchor_split - anchor_merged, log_q,
                                  split_F, split_z, others, series)
    return SplitMergeProposal(kind, lp_merged - lp_split + log_q + anchor_merged - anchor_split, log_q,
                              merged_F, merged_z, others, series)


def _commit(state: State, data: Data, hyp: Hyper, rng, F_new, z_new, others, series) -> None:
    """Install an accepted split or merge: others keep θ and η; new features get fresh draws."""
    N = data.N
    Kn = F_new.shape[1]
    n, G = _feature_stats(data, z_new, Kn)
    new = np.arange(others.size, Kn)
    Mn, Sn = em.sample_posterior(state.prior, n[new], G[new], rng)
    M = np.concatenate([state.M[others], Mn])
    Sigma = np.concatenate([state.Sigma[others], Sn])
    eta = _prior_eta(rng, N, Kn, hyp.alpha, hyp.kappa)
    eta[:, :others.size, :others.size] = state.eta[:, others][:, :, others]
    state.F, state.z, state.eta = F_new, z_new, eta
    _set_theta(state, data, M, Sigma)
    _sample_eta(state, hyp, rng, series)


# --------------------------------------------------------------------------- 5.-7.

def sample_theta(state: State, data: Data, rng: np.random.Generator) -> None:
    """θ_k from the MNIW posterior given the data assigned to k (prior draw if none)."""
    n, G = _feature_stats(data, state.z, state.K)
    M, Sigma = em.sample_posterior(state.prior, n, G, rng)
    _set_theta(state, data, M, Sigma)


def _sample_eta(state: State, hyp: Hyper, rng: np.random.Generator, series) -> None:
    """η_i from its conditional given z_i and f_i, for the given series (see module doc)."""
    K = state.K
    for i in series:
        eta = _prior_eta(rng, 1, K, hyp.alpha, hyp.kappa)[0]
        idx = np.flatnonzero(state.F[i])
        n = _transition_counts(state.z[i], idx)
        Aj = hyp.alpha + hyp.kappa * np.eye(idx.size)
        g = np.maximum(rng.gamma(Aj + n), 1e-300)
        pi = g / g.sum(axis=1, keepdims=True)
        C = rng.gamma(Aj.sum(axis=1))
        eta[np.ix_(idx, idx)] = np.maximum(C[:, None] * pi, 1e-300)
        state.eta[i] = eta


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
