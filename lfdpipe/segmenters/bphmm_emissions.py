"""Conjugate emission models of the BP-HMM: Gaussian and AR(1), both as one linear-Gaussian model.

Both emissions are the regression y_t = M x_t + e_t, e_t ~ N(0, Σ), with the matrix-normal
inverse-Wishart (MNIW) prior

    Σ ~ IW(ν, S),        M | Σ ~ MN(M_0, Σ, K_0⁻¹)      (row covariance Σ, column covariance K_0⁻¹),

and differ only in the regressor x_t:

* **Gaussian** (``"gaussian"``): x_t = 1 (q = 1), M = μ. The MNIW prior is then exactly the
  Normal-inverse-Wishart μ | Σ ~ N(m_0, Σ/κ_0) with M_0 = m_0 and K_0 = κ_0.
* **AR(1)** (``"ar1"``): x_t = y_{t−1} of the same series (q = p), M = A, M_0 = 0, K_0 = R_0
  (the chapter's precision matrix). The first sample of a series has no predecessor: it is
  **dropped from the likelihood** (its log-likelihood is 0 under every feature and it enters no
  sufficient statistic), so y_0 only conditions y_1. Its label is still sampled, from the
  transitions alone.

Shapes: p = data dimension, q = regressor dimension, K = number of features. Units are those of
the (standardised) data; log densities are in nats.

Sufficient statistics of a set of samples are the count n and the scatter matrix
G = Σ_t φ_t φ_tᵀ of φ_t = [x_t; y_t], shape (q + p, q + p), blocks G_xx, G_yx, G_yy. The
posterior is MNIW with

    K_n = K_0 + G_xx,  M_n = (G_yx + M_0 K_0) K_n⁻¹,  ν_n = ν + n,
    S_n = S + G_yy + M_0 K_0 M_0ᵀ − M_n K_n M_nᵀ,

and the marginal likelihood of the block is

    log p(Y | X) = −(n p/2) log π + log Γ_p(ν_n/2) − log Γ_p(ν/2) + (ν/2) log|S| − (ν_n/2) log|S_n|
                   + (p/2)(log|K_0| − log|K_n|).

The Huang–Wand (2013) hierarchical prior (chapter eqs. 2.3–2.4) replaces the fixed S by
Σ | a ~ IW(ν_HW + p − 1, 2 ν_HW diag(1/a_1 … 1/a_p)), a_j ~ IG(1/2, 1/A_j²). Here **one a is
shared by all features** (the covariances of all behaviours inform the common scale, and every
marginal likelihood needed by a birth or split–merge proposal is the plain MNIW one given the
current a); its Gibbs step given Σ_1 … Σ_K is

    a_j | Σ_{1:K} ~ IG((K (ν_HW + p − 1) + 1)/2,  ν_HW Σ_k (Σ_k⁻¹)_jj + 1/A_j²),

which for K = 1 is the chapter's IG((ν+p)/2, ν (Σ⁻¹)_jj + 1/A_j²).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from scipy import stats
from scipy.special import gammaln, multigammaln

from lfdpipe.records import BPHMM_EMISSIONS

__all__ = [
    "EMISSIONS",
    "MNIWPrior",
    "hw_prior",
    "hw_sample_scale",
    "hw_log_prior",
    "log_marginal",
    "log_prior_density",
    "loglik",
    "posterior",
    "predictive_loglik",
    "regressors",
    "sample_posterior",
    "sample_prior",
    "scatter",
]

EMISSIONS = BPHMM_EMISSIONS  # ("ar1", "gaussian"), the [segment.bphmm] emission choices
_LOG_PI = np.log(np.pi)
_LOG_2PI = np.log(2.0 * np.pi)


@dataclass(frozen=True)
class MNIWPrior:
    """Matrix-normal inverse-Wishart prior of (M, Σ) for y = M x + e.

    Attributes
    ----------
    M0 : ndarray, shape (p, q)
        Prior mean of M.
    K0 : ndarray, shape (q, q)
        Prior precision of M's columns (M | Σ ~ MN(M0, Σ, K0⁻¹)), positive definite.
    nu : float
        Inverse-Wishart degrees of freedom, > p − 1.
    S : ndarray, shape (p, p)
        Inverse-Wishart scale, positive definite (E[Σ] = S / (ν − p − 1) when ν > p + 1).
    """

    M0: np.ndarray
    K0: np.ndarray
    nu: float
    S: np.ndarray

    def __post_init__(self):
        p, q = np.shape(self.M0)
        if np.shape(self.K0) != (q, q) or np.shape(self.S) != (p, p):
            raise ValueError(f"MNIWPrior: M0 {np.shape(self.M0)}, K0 {np.shape(self.K0)}, S {np.shape(self.S)} "
                             "must be (p, q), (q, q), (p, p)")
        if not self.nu > p - 1:
            raise ValueError(f"MNIWPrior: nu={self.nu} must exceed p − 1 = {p - 1}")

    @property
    def p(self) -> int:
        return int(np.shape(self.M0)[0])

    @property
    def q(self) -> int:
        return int(np.shape(self.M0)[1])

    def with_scale(self, S: np.ndarray, nu: float | None = None) -> MNIWPrior:
        """The same prior with another inverse-Wishart scale (and optionally ν)."""
        return replace(self, S=np.asarray(S, dtype=float), nu=self.nu if nu is None else float(nu))


def regressors(y: np.ndarray, emission: str) -> tuple[np.ndarray, np.ndarray]:
    """Stacked φ_t = [x_t; y_t] of one series and the mask of samples in the likelihood.

    Parameters
    ----------
    y : ndarray, shape (T, p)
    emission : {"gaussian", "ar1"}

    Returns
    -------
    phi : ndarray, shape (T, q + p)
        x_t = 1 (Gaussian) or y_{t−1} (AR(1); x_0 = 0, unused).
    valid : ndarray of bool, shape (T,)
        All True for the Gaussian; False at t = 0 for the AR(1) (no predecessor).
    """
    y = np.asarray(y, dtype=float)
    T = y.shape[0]
    valid = np.ones(T, dtype=bool)
    if emission == "gaussian":
        x = np.ones((T, 1))
    elif emission == "ar1":
        x = np.vstack([np.zeros((1, y.shape[1])), y[:-1]])
        valid[0] = False
    else:
        raise ValueError(f"emission={emission!r}; expected one of {EMISSIONS}")
    return np.hstack([x, y]), valid


def scatter(phi: np.ndarray, weights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Weighted sufficient statistics of several features at once.

    Parameters
    ----------
    phi : ndarray, shape (T, q + p)
    weights : ndarray, shape (T, K)
        Per sample and feature, the weight (one-hot assignments, times the valid mask).

    Returns
    -------
    n : ndarray, shape (K,)
    G : ndarray, shape (K, q + p, q + p)
        Σ_t w_tk φ_t φ_tᵀ.
    """
    phi = np.asarray(phi, dtype=float)
    w = np.asarray(weights, dtype=float)
    D = phi.shape[1]
    outer = (phi[:, :, None] * phi[:, None, :]).reshape(phi.shape[0], D * D)
    return w.sum(axis=0), (w.T @ outer).reshape(w.shape[1], D, D)


def posterior(prior: MNIWPrior, n, G) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """MNIW posterior parameters from sufficient statistics (batched over features).

    Parameters
    ----------
    prior : MNIWPrior
    n : array_like, shape (K,)
    G : ndarray, shape (K, q + p, q + p)

    Returns
    -------
    Mn : ndarray, shape (K, p, q)
    Kn : ndarray, shape (K, q, q)
    nun : ndarray, shape (K,)
    Sn : ndarray, shape (K, p, p)
    """
    q = prior.q
    G = np.asarray(G, dtype=float)
    Gxx, Gyx, Gyy = G[:, :q, :q], G[:, q:, :q], G[:, q:, q:]
    Kn = prior.K0 + Gxx
    rhs = Gyx + prior.M0 @ prior.K0                               # (K, p, q)
    Mn = np.swapaxes(np.linalg.solve(Kn, np.swapaxes(rhs, 1, 2)), 1, 2)   # Kn symmetric
    Sn = prior.S + Gyy + prior.M0 @ prior.K0 @ prior.M0.T - Mn @ Kn @ np.swapaxes(Mn, 1, 2)
    Sn = 0.5 * (Sn + np.swapaxes(Sn, 1, 2))
    return Mn, Kn, prior.nu + np.asarray(n, dtype=float), Sn


def _logdet(A: np.ndarray) -> np.ndarray:
    sign, ld = np.linalg.slogdet(A)
    return np.where(sign > 0, ld, -np.inf)


def log_marginal(prior: MNIWPrior, n, G) -> np.ndarray:
    """log p(Y | X) of each feature's block of data with (M, Σ) integrated out, nats.

    Parameters
    ----------
    prior : MNIWPrior
    n : array_like, shape (K,)
    G : ndarray, shape (K, q + p, q + p)

    Returns
    -------
    ndarray, shape (K,)
        0 for an empty block.
    """
    p = prior.p
    n = np.asarray(n, dtype=float)
    _, Kn, nun, Sn = posterior(prior, n, G)
    return (-0.5 * n * p * _LOG_PI + multigammaln(0.5 * nun, p) - multigammaln(0.5 * prior.nu, p)
            + 0.5 * prior.nu * _logdet(prior.S) - 0.5 * nun * _logdet(Sn)
            + 0.5 * p * (_logdet(prior.K0) - _logdet(Kn)))


EIG_FLOOR = 1e-8  # of the largest eigenvalue: a draw stays positive definite to scipy's check (cond < 1e8)


def _floored(S: np.ndarray) -> np.ndarray:
    """``S`` (symmetric) with its eigenvalues floored at ``EIG_FLOOR`` × the largest; unchanged when it is
    already that well conditioned. An inverse-Wishart draw in 7-9 dimensions from a few samples of
    badly scaled features (heavy-tailed torsion, say) can come out numerically singular."""
    w, V = np.linalg.eigh(S)
    floor = EIG_FLOOR * max(float(w[-1]), np.finfo(float).tiny)
    if w[0] >= floor:
        return S
    return (V * np.maximum(w, floor)) @ V.T


def _draw(Mn, Kn, nun, Sn, rng) -> tuple[np.ndarray, np.ndarray]:
    K, p, q = Mn.shape
    M = np.empty((K, p, q))
    Sig = np.empty((K, p, p))
    for k in range(K):
        S = np.atleast_2d(stats.invwishart.rvs(df=nun[k], scale=Sn[k], random_state=rng))
        Sig[k] = _floored(0.5 * (S + S.T))
        colcov = np.linalg.inv(Kn[k])
        M[k] = stats.matrix_normal.rvs(mean=Mn[k], rowcov=Sig[k], colcov=0.5 * (colcov + colcov.T),
                                       random_state=rng).reshape(p, q)
    return M, Sig


def sample_posterior(prior: MNIWPrior, n, G, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Draw (M_k, Σ_k) from each feature's posterior.

    Returns
    -------
    M : ndarray, shape (K, p, q)
    Sigma : ndarray, shape (K, p, p)
    """
    return _draw(*posterior(prior, n, G), rng)


def sample_prior(prior: MNIWPrior, n_draws: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Draw (M, Σ) from the prior, shapes (n_draws, p, q) and (n_draws, p, p)."""
    D = prior.p + prior.q
    return sample_posterior(prior, np.zeros(n_draws), np.zeros((n_draws, D, D)), rng)


def loglik(phi: np.ndarray, valid: np.ndarray, M: np.ndarray, Sigma: np.ndarray) -> np.ndarray:
    """Per-sample log-likelihood under every feature, vectorised over samples and features.

    Parameters
    ----------
    phi : ndarray, shape (T, q + p)
    valid : ndarray of bool, shape (T,)
        Samples outside the likelihood get 0 (the AR(1)'s first sample).
    M : ndarray, shape (K, p, q)
    Sigma : ndarray, shape (K, p, p)

    Returns
    -------
    ndarray, shape (T, K)
        log N(y_t; M_k x_t, Σ_k), nats.
    """
    K, p, q = M.shape
    L = np.linalg.cholesky(Sigma)                                # (K, p, p)
    W = np.linalg.inv(L)                                         # L⁻¹, so ‖L⁻¹ r‖² = rᵀ Σ⁻¹ r
    Gm = np.concatenate([-W @ M, W], axis=2)                     # (K, p, q + p): W (y − M x)
    R = np.asarray(phi, dtype=float) @ np.swapaxes(Gm, 1, 2)     # (K, T, p)
    half_logdet = np.log(np.diagonal(L, axis1=1, axis2=2)).sum(axis=1)
    out = -0.5 * (R ** 2).sum(axis=2) - half_logdet[:, None] - 0.5 * p * _LOG_2PI
    return np.where(valid[None, :], out, 0.0).T


def predictive_loglik(prior: MNIWPrior, n, G, phi: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Posterior predictive log density of every sample under every feature's statistics.

    y_t | x_t, data ~ multivariate t with ν_n − p + 1 degrees of freedom, location M_n x_t and
    scale S_n (1 + x_tᵀ K_n⁻¹ x_t) / (ν_n − p + 1): the density of a new sample with (M, Σ)
    integrated out, which is what the split–merge allocation scores samples with (a point
    estimate from the few samples of a seed window is overconfident).

    Parameters
    ----------
    prior : MNIWPrior
    n : array_like, shape (K,)
    G : ndarray, shape (K, q + p, q + p)
    phi : ndarray, shape (T, q + p)
    valid : ndarray of bool, shape (T,)

    Returns
    -------
    ndarray, shape (T, K)
        nats; 0 where not valid.
    """
    p, q = prior.p, prior.q
    Mn, Kn, nun, Sn = posterior(prior, n, G)
    phi = np.asarray(phi, dtype=float)
    x, y = phi[:, :q], phi[:, q:]
    Ls = np.linalg.cholesky(Sn)
    Ws = np.linalg.inv(Ls)
    Wk = np.linalg.inv(np.linalg.cholesky(Kn))
    u = y @ np.swapaxes(Ws, 1, 2) - x @ np.swapaxes(Ws @ Mn, 1, 2)        # (K, T, p): Ls⁻¹ (y − M x)
    c = 1.0 + ((x @ np.swapaxes(Wk, 1, 2)) ** 2).sum(axis=2)             # (K, T)
    nu = nun - p + 1
    half_logdet = np.log(np.diagonal(Ls, axis1=1, axis2=2)).sum(axis=1)
    out = (gammaln(0.5 * (nu + p)) - gammaln(0.5 * nu) - 0.5 * p * _LOG_PI - half_logdet)[:, None] \
        - 0.5 * p * np.log(c) - 0.5 * (nu + p)[:, None] * np.log1p((u ** 2).sum(axis=2) / c)
    return np.where(valid[None, :], out, 0.0).T


def log_prior_density(prior: MNIWPrior, M: np.ndarray, Sigma: np.ndarray) -> np.ndarray:
    """log p(M_k, Σ_k) under the MNIW prior, nats, shape (K,)."""
    colcov = np.linalg.inv(prior.K0)
    out = np.empty(M.shape[0])
    for k in range(M.shape[0]):
        out[k] = (stats.invwishart.logpdf(Sigma[k], df=prior.nu, scale=prior.S)
                  + stats.matrix_normal.logpdf(M[k], mean=prior.M0, rowcov=Sigma[k], colcov=colcov))
    return out


def hw_prior(base: MNIWPrior, a: np.ndarray, nu_hw: float) -> MNIWPrior:
    """The conditional MNIW prior given the Huang–Wand scales a (shape (p,)).

    Σ | a ~ IW(ν_HW + p − 1, 2 ν_HW diag(1/a)); M | Σ as in ``base``.
    """
    p = base.p
    return base.with_scale(np.diag(2.0 * nu_hw / np.asarray(a, dtype=float)), nu=nu_hw + p - 1)


def hw_sample_scale(Sigma: np.ndarray, nu_hw: float, A: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Gibbs draw of the shared Huang–Wand scales a_j given every feature's Σ_k.

    Parameters
    ----------
    Sigma : ndarray, shape (K, p, p)
    nu_hw : float
        ν of the Huang–Wand prior (2 gives marginally uniform correlations).
    A : ndarray, shape (p,)
        Scales of the half-t priors on the standard deviations (data units).
    rng : numpy.random.Generator

    Returns
    -------
    a : ndarray, shape (p,)
        a_j ~ IG((K (ν + p − 1) + 1)/2, ν Σ_k (Σ_k⁻¹)_jj + 1/A_j²).
    """
    Sigma = np.asarray(Sigma, dtype=float)
    K, p, _ = Sigma.shape
    prec_diag = np.diagonal(np.linalg.inv(Sigma), axis1=1, axis2=2).sum(axis=0)
    shape = 0.5 * (K * (nu_hw + p - 1) + 1)
    rate = nu_hw * prec_diag + 1.0 / np.asarray(A, dtype=float) ** 2
    return np.atleast_1d(stats.invgamma.rvs(shape, scale=rate, size=rate.shape, random_state=rng))


def hw_log_prior(a: np.ndarray, A: np.ndarray) -> float:
    """Σ_j log IG(a_j; 1/2, 1/A_j²), nats."""
    return float(stats.invgamma.logpdf(a, 0.5, scale=1.0 / np.asarray(A, dtype=float) ** 2).sum())
