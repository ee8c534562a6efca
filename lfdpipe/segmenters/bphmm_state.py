"""Containers and shared pieces of the BP-HMM sampler (see :mod:`lfdpipe.segmenters.bphmm_sampler`).

Data (the regressors, padded), Hyper (fixed settings), State (F, z, θ, η, a, γ and the
per-sample log-likelihoods), the IBP and Dirichlet-multinomial probabilities, sufficient
statistics by feature, and the conditional draw of η.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.special import gammaln

from lfdpipe.segmenters import bphmm_emissions as em
from lfdpipe.segmenters.bphmm_messages import forward, masked_log_params

__all__ = ["Data", "Hyper", "State", "log_dm", "log_ibp"]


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
