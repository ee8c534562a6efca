"""Gaussian Mixture Regression (GMR) over a mixture given as plain arrays.

Notation (used throughout :mod:`lfdpipe.models`)
------------------------------------------------
K : number of Gaussian components.
D : dimension of the joint space; ``in_idx`` (length I) and ``out_idx`` (length O) pick the
    input and output coordinates of a joint vector ξ = (ξ_in, ξ_out).
priors : ndarray, shape (K,)
    Mixing weights π_k, positive, summing to one.
means : ndarray, shape (K, D)
    Component means μ_k, in the units of the joint vector (e.g. metres and m/s for SEDS,
    metres and newtons for a force profile F(x)).
covariances : ndarray, shape (K, D, D)
    Component covariances Σ_k, symmetric positive definite, in squared units.

For a query ξ_in = x the regression is the conditional distribution of the mixture,

    h_k(x)   = π_k N(x; μ_in,k, Σ_in,k) / Σ_j π_j N(x; μ_in,j, Σ_in,j)
    m_k(x)   = μ_out,k + Σ_out,in,k Σ_in,k⁻¹ (x − μ_in,k)
    E[y | x] = Σ_k h_k(x) m_k(x)
    Cov[y|x] = Σ_k h_k(x) (S_k + m_k mₖᵀ) − E[y|x] E[y|x]ᵀ,   S_k = Σ_out,k − Σ_out,in,k Σ_in,k⁻¹ Σ_in,out,k

The responsibilities h_k are computed from log densities with log-sum-exp, so they stay finite
far from the data (where every density underflows): there the component with the largest
log density takes the whole weight.

Everything is vectorised over query points; the functions are pure and take plain arrays so
that the same code serves the motion model (SEDS, ẋ = f(x)), the force profile F(x) and the
stiffness profile λ(x) of Alg. 3.
"""

from __future__ import annotations

import math
import operator
from collections.abc import Sequence

import numpy as np

__all__ = ["conditional_components", "fit_gmm", "gmr", "log_gaussian", "log_responsibilities",
           "min_correlation_eigenvalue", "responsibilities", "sort_components"]

_LOG_2PI = np.log(2.0 * np.pi)


def _as_index(idx: Sequence[int] | np.ndarray, D: int, name: str) -> np.ndarray:
    out = np.asarray(idx, dtype=int).reshape(-1)
    if out.size == 0 or out.min() < -D or out.max() >= D:
        raise ValueError(f"{name}={list(out)} must be non-empty indices into the {D} joint dimensions")
    return out % D


def log_gaussian(x: np.ndarray, means: np.ndarray, covariances: np.ndarray) -> np.ndarray:
    """Log density of every point under every component.

    Parameters
    ----------
    x : ndarray, shape (n, D)
        Query points.
    means : ndarray, shape (K, D)
    covariances : ndarray, shape (K, D, D)
        Symmetric positive definite.

    Returns
    -------
    ndarray, shape (n, K)
        log N(x_n; μ_k, Σ_k).
    """
    x = np.atleast_2d(np.asarray(x, dtype=float))
    means = np.asarray(means, dtype=float)
    chol = np.linalg.cholesky(np.asarray(covariances, dtype=float))          # (K, D, D)
    diff = x[None, :, :] - means[:, None, :]                                   # (K, n, D)
    # Solve L z = diff for every component (batched triangular solve via solve()).
    z = np.linalg.solve(chol, np.swapaxes(diff, 1, 2))                         # (K, D, n)
    maha = np.einsum("kdn,kdn->kn", z, z)
    logdet = 2.0 * np.log(np.diagonal(chol, axis1=1, axis2=2)).sum(axis=1)     # (K,)
    D = means.shape[1]
    return (-0.5 * (maha + logdet[:, None] + D * _LOG_2PI)).T


def min_correlation_eigenvalue(covariances: np.ndarray) -> np.ndarray:
    """Per component, the least eigenvalue of Σ_k scaled to a unit diagonal (its correlation matrix).

    Σ ≻ 0 exactly when its diagonal is positive and D Σ D ≻ 0 for D = diag(Σ_ii^-1/2), and the
    scaled matrix is free of units: on a covariance whose coordinates differ in scale by 10¹⁰
    (a near-constant axis, metres next to m/s), the eigenvalues of Σ itself are lost in
    rounding (−1e-74 for a matrix positive definite by construction), those of D Σ D are not.

    Parameters
    ----------
    covariances : ndarray, shape (K, D, D)

    Returns
    -------
    ndarray, shape (K,)
        Dimensionless; > 0 means positive definite. −inf where a diagonal entry is not positive.
    """
    cov = np.asarray(covariances, dtype=float)
    diag = np.diagonal(cov, axis1=1, axis2=2)
    out = np.full(cov.shape[0], -np.inf)
    good = np.all(diag > 0, axis=1) & np.all(np.isfinite(cov), axis=(1, 2))
    if np.any(good):
        inv = 1.0 / np.sqrt(diag[good])
        corr = cov[good] * inv[:, :, None] * inv[:, None, :]
        out[good] = np.linalg.eigvalsh(0.5 * (corr + np.swapaxes(corr, 1, 2))).min(axis=1)
    return out


def _logsumexp_rows(a: np.ndarray) -> np.ndarray:
    """log Σ_k exp(a_nk), shape (n, 1); plain numpy (scipy's version costs ≈ 0.3 ms a call)."""
    m = a.max(axis=1, keepdims=True)
    m = np.where(np.isfinite(m), m, 0.0)
    return m + np.log(np.exp(a - m).sum(axis=1, keepdims=True))


def log_responsibilities(x: np.ndarray, priors: np.ndarray, means: np.ndarray,
                         covariances: np.ndarray) -> np.ndarray:
    """log h_k(x): normalised log posterior of each component (log-sum-exp, never NaN).

    Parameters
    ----------
    x : ndarray, shape (n, I)
    priors : ndarray, shape (K,)
    means : ndarray, shape (K, I)
    covariances : ndarray, shape (K, I, I)
        The mixture's marginal over the I input dimensions.

    Returns
    -------
    ndarray, shape (n, K)
        Each row's exponentials sum to one.
    """
    with np.errstate(divide="ignore"):
        a = log_gaussian(x, means, covariances) + np.log(np.asarray(priors, dtype=float))[None, :]
    return a - _logsumexp_rows(a)


def responsibilities(x: np.ndarray, priors: np.ndarray, means: np.ndarray,
                     covariances: np.ndarray) -> np.ndarray:
    """h_k(x), shape (n, K); see :func:`log_responsibilities`."""
    return np.exp(log_responsibilities(x, priors, means, covariances))


def conditional_components(means: np.ndarray, covariances: np.ndarray, in_idx, out_idx
                           ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-component linear regressions of the outputs on the inputs.

    Returns
    -------
    A : ndarray, shape (K, O, I)
        Σ_out,in,k Σ_in,k⁻¹ (output units per input unit).
    b : ndarray, shape (K, O)
        μ_out,k − A_k μ_in,k, so that m_k(x) = A_k x + b_k.
    S : ndarray, shape (K, O, O)
        Conditional covariances Σ_out,k − A_k Σ_in,out,k.
    """
    means = np.asarray(means, dtype=float)
    covariances = np.asarray(covariances, dtype=float)
    D = means.shape[1]
    i, o = _as_index(in_idx, D, "in_idx"), _as_index(out_idx, D, "out_idx")
    s_ii = covariances[:, i[:, None], i[None, :]]
    s_oi = covariances[:, o[:, None], i[None, :]]
    s_oo = covariances[:, o[:, None], o[None, :]]
    # A = Σ_oi Σ_ii⁻¹  ⇔  Σ_ii Aᵀ = Σ_io (Σ_ii symmetric)
    A = np.swapaxes(np.linalg.solve(s_ii, np.swapaxes(s_oi, 1, 2)), 1, 2)
    b = means[:, o] - np.einsum("koi,ki->ko", A, means[:, i])
    S = s_oo - A @ np.swapaxes(s_oi, 1, 2)
    return A, b, 0.5 * (S + np.swapaxes(S, 1, 2))


def gmr(x: np.ndarray, priors: np.ndarray, means: np.ndarray, covariances: np.ndarray,
        in_idx, out_idx, return_covariance: bool = False):
    """Conditional mean (and optionally covariance) of the outputs given the inputs.

    Parameters
    ----------
    x : ndarray, shape (n, I) or (I,)
        Query inputs, in the units of ``means[:, in_idx]``.
    priors : ndarray, shape (K,)
    means : ndarray, shape (K, D)
    covariances : ndarray, shape (K, D, D)
    in_idx, out_idx : sequence of int
        Joint-space indices of the inputs (I) and outputs (O).
    return_covariance : bool
        Also return Cov[y | x].

    Returns
    -------
    mean : ndarray, shape (n, O)  (shape (O,) for a single query of shape (I,))
        E[y | x].
    covariance : ndarray, shape (n, O, O)  (only with ``return_covariance``)
        Cov[y | x] of the mixture (within- plus between-component spread).

    Examples
    --------
    >>> import numpy as np
    >>> mu = np.array([[0.0, 1.0]]); cov = np.array([[[2.0, 1.0], [1.0, 1.0]]])
    >>> gmr(np.array([[2.0]]), np.ones(1), mu, cov, [0], [1])
    array([[2.]])
    """
    priors = np.asarray(priors, dtype=float)
    means = np.asarray(means, dtype=float)
    covariances = np.asarray(covariances, dtype=float)
    D = means.shape[1]
    i, o = _as_index(in_idx, D, "in_idx"), _as_index(out_idx, D, "out_idx")
    x = np.asarray(x, dtype=float)
    single = x.ndim == 1
    x = np.atleast_2d(x)
    if x.shape[1] != i.size:
        raise ValueError(f"x has {x.shape[1]} columns, expected {i.size} (len(in_idx))")
    A, b, S = conditional_components(means, covariances, i, o)
    h = responsibilities(x, priors, means[:, i], covariances[:, i[:, None], i[None, :]])  # (n, K)
    m = np.einsum("koi,ni->nko", A, x) + b[None, :, :]                                      # (n, K, O)
    mean = np.einsum("nk,nko->no", h, m)
    if not return_covariance:
        return mean[0] if single else mean
    second = np.einsum("nk,kpq->npq", h, S) + np.einsum("nk,nkp,nkq->npq", h, m, m)
    cov = second - mean[:, :, None] * mean[:, None, :]
    cov = 0.5 * (cov + np.swapaxes(cov, 1, 2))
    return (mean[0], cov[0]) if single else (mean, cov)


def sort_components(priors: np.ndarray, means: np.ndarray, covariances: np.ndarray,
                    sort_by: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Canonical order: components sorted by ``means[:, sort_by]`` (stable, then by the other
    coordinates in order), so that mixtures fitted in different runs compare index by index."""
    means = np.asarray(means, dtype=float)
    keys = [means[:, j] for j in reversed(range(means.shape[1])) if j != sort_by] + [means[:, sort_by]]
    order = np.lexsort(keys)
    return (np.asarray(priors, dtype=float)[order], means[order].copy(),
            np.asarray(covariances, dtype=float)[order].copy())


def fit_gmm(X: np.ndarray, n_components: int, random_state: int | None = None, *,
            reg_covar: float = 1e-4, n_init: int = 1, max_iter: int = 500, tol: float = 1e-4,
            sort_by: int = 0, min_scale: float | Sequence[float] | np.ndarray = 0.0
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Fit a full-covariance Gaussian mixture by EM (scikit-learn) and return plain arrays.

    The data are standardised per column before EM, so ``reg_covar`` is relative: it adds
    ``reg_covar × s_j²`` to the diagonal of every covariance, with ``s_j`` the column's standard
    deviation (scale-free across columns in different units, e.g. metres and newtons).
    ``min_scale`` floors ``s_j`` (in the column's units): a column that is constant up to
    numerical noise would otherwise be blown up to unit variance, and the covariances mapped
    back to data units would have eigenvalues 10²⁰ apart (numerically singular: "Matrix is not
    positive definite" downstream). With the floor, every covariance has every eigenvalue
    ≥ ``reg_covar × min_j max(s_j, min_scale_j)²``. EM runs single-threaded
    (``threadpool_limits(1)``: 2× faster on 2 cores, see the dependency notes). The result is
    deterministic given ``random_state`` and sorted by :func:`sort_components`.

    Parameters
    ----------
    X : ndarray, shape (n, D)
        Joint samples, e.g. columns (x, ẋ) or (x, F).
    n_components : int
        K.
    random_state : int or None
        Seed of the k-means initialisation.
    min_scale : float or array of shape (D,), default 0
        Floor of each column's standardisation scale, in the column's units (0: none).

    Returns
    -------
    priors : ndarray, shape (K,)
    means : ndarray, shape (K, D)
    covariances : ndarray, shape (K, D, D)
        In the units of X.
    """
    from sklearn.mixture import GaussianMixture
    from threadpoolctl import threadpool_limits

    X = np.asarray(X, dtype=float)
    if X.ndim != 2 or X.shape[0] < n_components:
        raise ValueError(f"X must have shape (n, D) with n >= n_components={n_components}, got {X.shape}")
    if not np.all(np.isfinite(X)):
        raise ValueError("X contains NaN or infinite values")
    centre = X.mean(axis=0)
    floor = np.broadcast_to(np.asarray(min_scale, dtype=float), (X.shape[1],))
    scale = np.maximum(X.std(axis=0), floor)
    scale[scale <= 0] = 1.0
    Z = (X - centre) / scale
    gm = GaussianMixture(n_components=n_components, covariance_type="full", reg_covar=reg_covar,
                         n_init=n_init, max_iter=max_iter, tol=tol, random_state=random_state)
    with threadpool_limits(1):
        gm.fit(Z)
    means = centre + gm.means_ * scale
    covariances = gm.covariances_ * np.outer(scale, scale)[None, :, :]
    return sort_components(gm.weights_, means, covariances, sort_by=sort_by)


class GmrEvaluator:
    """:func:`gmr` (the conditional mean) with everything that does not depend on ``x`` computed once.

    For a runtime that evaluates the same mixture thousands of times a second: the Cholesky
    factors and log-determinants of the input marginals and the per-component regressions are
    kept, so a query costs two small batched products. Equal to :func:`gmr` to float rounding
    (``tests/models/test_gmr.py``).

    Parameters
    ----------
    priors : ndarray, shape (K,)
    means : ndarray, shape (K, D)
    covariances : ndarray, shape (K, D, D)
    in_idx, out_idx : sequence of int
    """

    def __init__(self, priors, means, covariances, in_idx, out_idx):
        means = np.asarray(means, dtype=float)
        covariances = np.asarray(covariances, dtype=float)
        D = means.shape[1]
        i, o = _as_index(in_idx, D, "in_idx"), _as_index(out_idx, D, "out_idx")
        A, b, _ = conditional_components(means, covariances, i, o)
        self._set(priors, means[:, i], covariances[:, i[:, None], i[None, :]], A, b)

    @classmethod
    def linear(cls, priors, means_in, covariances_in, A, b) -> "GmrEvaluator":
        """``Σ_k h_k(x) (A_k x + b_k)`` with ``h`` from the input marginal (a SEDS/CDS dynamical system)."""
        self = cls.__new__(cls)
        self._set(priors, np.asarray(means_in, dtype=float), np.asarray(covariances_in, dtype=float),
                  np.asarray(A, dtype=float), np.asarray(b, dtype=float))
        return self

    def _set(self, priors, mu, cov_in, A, b) -> None:
        self.n_inputs = mu.shape[1]
        self.A, self.b, self._mu = A, b, mu
        chol = np.linalg.cholesky(cov_in)
        self._inv_chol = np.linalg.inv(chol)                                   # (K, I, I)
        with np.errstate(divide="ignore"):
            self._log_weight = (np.log(np.asarray(priors, dtype=float))
                                - np.log(np.diagonal(chol, axis1=1, axis2=2)).sum(axis=1)
                                - 0.5 * self.n_inputs * _LOG_2PI)               # (K,)
        # One query is one product with the stacked rows [L_k⁻¹ ; A_k] (K·I + K·O, I): the whitened
        # offsets z_k = L_k⁻¹ (x − μ_k) and the regressions m_k = A_k x + b_k at once, about a point
        # x0 inside the data (so that subtracting L_k⁻¹ (μ_k − x0) cancels little).
        n_comp, n_in = mu.shape
        self._x0 = mu.mean(axis=0)
        self._stacked = np.vstack([self._inv_chol.reshape(n_comp * n_in, n_in), A.reshape(-1, n_in)])
        self._offset = np.concatenate([-np.einsum("kij,kj->ki", self._inv_chol, mu - self._x0).reshape(-1),
                                       (np.einsum("koi,i->ko", A, self._x0) + b).reshape(-1)])
        self._shape = (n_comp, n_in, b.shape[1])
        self._log_weight_list = self._log_weight.tolist()

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """E[y | x] for one query ``x`` of shape (I,), shape (O,)."""
        n_comp, n_in, n_out = self._shape
        v = (self._stacked @ (np.asarray(x, dtype=float) - self._x0) + self._offset).tolist()
        sq = [c * c for c in v[:n_comp * n_in]]
        a = [lw - 0.5 * sum(sq[k * n_in:(k + 1) * n_in]) for k, lw in enumerate(self._log_weight_list)]
        top = max(a)
        if not math.isfinite(top):
            top = 0.0
        h = [math.exp(ak - top) for ak in a]
        total = sum(h)
        if not total > 0.0:  # no component has any weight (as gmr: NaN)
            return np.full(n_out, np.nan)
        m = v[n_comp * n_in:]  # m[k * n_out + o]: output o of component k's regression
        return np.array([sum(map(operator.mul, h, m[o::n_out])) / total for o in range(n_out)])
