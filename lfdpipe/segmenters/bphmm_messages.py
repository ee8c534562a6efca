"""HMM message passing for the BP-HMM: forward, backward, marginals, and sampling of state paths.

Notation (one series, or a batch of series stacked on leading axes ``...``)
--------------------------------------------------------------------------
``loglik`` : ndarray, shape (..., T, K)
    log p(y_t | z_t = k), nats. ``-inf`` marks a state that is not allowed at step t (a feature
    the series does not have, or a state clamped away by a proposal).
``log_init`` : ndarray, shape (..., K)
    log p(z_0 = k); ``-inf`` for inactive states.
``log_trans`` : ndarray, shape (..., K, K)
    log p(z_t = k | z_{t-1} = j) in row j, column k; rows of active states sum to one in
    probability, rows and columns of inactive states are ``-inf``.
``lengths`` : ndarray of int, shape (...,), optional
    For a padded batch: series b uses steps 0 … lengths[b] − 1 only. Padded steps must have
    ``loglik`` 0 for every active state (they then carry probability one and change nothing).

Restricting a series to its active features is done by the caller with ``-inf`` entries
(:func:`masked_log_params`), so all series of a batch share one K and one code path; the
messages on the masked K-state chain equal those on the sub-chain of the active states.

Numerics. Inputs and outputs are logarithms; inside, the recursions are the scaled
(Rabiner 1989) ones: at each step the emission terms are shifted by their maximum over states
before exponentiating and the message is renormalised, the normalisers being summed in log
space. This is exact (the test compares it with enumeration to 1e-10) and costs one small
matrix product per step instead of a K×K log-sum-exp; it would underflow only if every allowed
transition into the best state had probability below ~1e-300, which the sampler's matrices
never have (their weights are Gamma draws with shape ≥ the transition concentration, floored
at 1e-300). Only time is looped over; batch and state axes are vectorised.
"""

from __future__ import annotations

import numpy as np
from scipy.special import logsumexp

__all__ = [
    "backward",
    "forward",
    "forward_backward",
    "masked_log_params",
    "path_log_prob",
    "sample_states",
]


def _as_batch(loglik, log_init, log_trans, lengths):
    ll = np.asarray(loglik, dtype=float)
    lead = ll.shape[:-2]
    T, K = ll.shape[-2:]
    ll = ll.reshape((-1, T, K))
    B = ll.shape[0]
    li = np.broadcast_to(np.asarray(log_init, dtype=float), lead + (K,)).reshape(B, K)
    lt = np.broadcast_to(np.asarray(log_trans, dtype=float), lead + (K, K)).reshape(B, K, K)
    if lengths is None:
        n = np.full(B, T, dtype=int)
    else:
        n = np.broadcast_to(np.asarray(lengths, dtype=int), lead).reshape(B)
        if np.any(n < 1) or np.any(n > T):
            raise ValueError(f"lengths must lie in 1 … {T}, got {n.min()} … {n.max()}")
    return ll, li, lt, n, lead


def _shifted(ll: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """exp(ll − max_k ll) and the shifts, shapes (B, T, K) and (B, T); all −inf rows give 0, 0."""
    m = ll.max(axis=-1)
    m = np.where(np.isfinite(m), m, 0.0)
    return np.exp(ll - m[..., None]), m


def forward(loglik, log_init, log_trans, lengths=None) -> tuple[np.ndarray, np.ndarray]:
    """Forward messages and log marginal likelihood.

    Parameters
    ----------
    loglik, log_init, log_trans, lengths
        See the module notation; leading batch axes ``...`` broadcast.

    Returns
    -------
    log_alpha : ndarray, shape (..., T, K)
        log p(y_0 … y_t, z_t = k), nats (padded steps hold the last real value's continuation).
    log_marginal : ndarray, shape (...)
        log p(y_0 … y_{n−1}), nats; −inf if no path has positive probability.
    """
    ll, li, lt, n, lead = _as_batch(loglik, log_init, log_trans, lengths)
    B, T, K = ll.shape
    lik, shift = _shifted(ll)
    P = np.exp(lt)
    alpha = np.empty((B, T, K))
    c = np.empty((B, T))
    a = np.exp(li) * lik[:, 0]
    for t in range(T):
        if t:
            a = np.matmul(a[:, None, :], P)[:, 0, :] * lik[:, t]
        ct = a.sum(axis=1)
        c[:, t] = ct
        a = a / np.maximum(ct, 1e-300)[:, None]
        alpha[:, t] = a
    with np.errstate(divide="ignore", invalid="ignore"):
        cum = np.cumsum(np.log(c) + shift, axis=1)
        log_alpha = np.log(alpha) + cum[:, :, None]
    log_marg = cum[np.arange(B), n - 1]
    log_marg = np.where(np.isnan(log_marg), -np.inf, log_marg)
    return log_alpha.reshape(lead + (T, K)), log_marg.reshape(lead)


def backward(loglik, log_trans, lengths=None) -> np.ndarray:
    """Backward messages log β_t(j) = log p(y_{t+1} … y_{n−1} | z_t = j), nats.

    Parameters
    ----------
    loglik, log_trans, lengths
        See the module notation.

    Returns
    -------
    log_beta : ndarray, shape (..., T, K)
        0 at the last real step of each series (and on padded steps).
    """
    K = np.shape(loglik)[-1]
    ll, _, lt, n, lead = _as_batch(loglik, np.zeros(K), log_trans, lengths)
    B, T, _ = ll.shape
    lik, shift = _shifted(ll)
    P = np.exp(lt)
    beta = np.ones((B, T, K))
    s = np.ones((B, T))
    b = np.ones((B, K))
    t_reset = int(n.min()) - 1                  # from here down no series has ended
    for t in range(T - 2, -1, -1):
        b = np.matmul(P, (lik[:, t + 1] * b)[:, :, None])[:, :, 0]
        st = np.maximum(b.sum(axis=1), 1e-300)
        b = b / st[:, None]
        s[:, t] = st
        if t >= t_reset:                         # rows at or beyond their last step restart at 1
            b[t >= n - 1] = 1.0
        beta[:, t] = b
    with np.errstate(divide="ignore", invalid="ignore"):
        logs = np.log(s)
        logs[:, :-1] += shift[:, 1:]
        logs[np.arange(T)[None, :] >= (n - 1)[:, None]] = 0.0
        cum = np.cumsum(logs[:, ::-1], axis=1)[:, ::-1]
        log_beta = np.log(beta) + cum[:, :, None]
    return log_beta.reshape(lead + (T, K))


def forward_backward(loglik, log_init, log_trans, lengths=None) -> tuple[np.ndarray, np.ndarray]:
    """Log marginal likelihood and posterior state marginals.

    Returns
    -------
    log_marginal : ndarray, shape (...)
        log p(y), nats.
    marginals : ndarray, shape (..., T, K)
        p(z_t = k | y); each row sums to one (rows of padded steps are not meaningful).
    """
    log_alpha, log_marg = forward(loglik, log_init, log_trans, lengths)
    log_beta = backward(loglik, log_trans, lengths)
    with np.errstate(invalid="ignore"):
        lg = log_alpha + log_beta - np.asarray(log_marg)[..., None, None]
    return log_marg, np.exp(lg)


def sample_states(loglik, log_init, log_trans, rng: np.random.Generator, lengths=None,
                  log_beta: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Exact draws of z from p(z | y) by backward filtering, forward sampling.

    The backward messages β_t are computed first; then z_0 ∝ π_0 p(y_0 | ·) β_0 and
    z_t | z_{t−1} ∝ P[z_{t−1}, ·] p(y_t | ·) β_t, one categorical draw per step and series.

    Parameters
    ----------
    loglik, log_init, log_trans, lengths
        See the module notation.
    rng : numpy.random.Generator
        Source of the T uniforms per series (drawn up front, in one call).
    log_beta : ndarray, optional
        Precomputed :func:`backward` output.

    Returns
    -------
    z : ndarray of int, shape (..., T)
        Sampled states (values on padded steps are arbitrary allowed states).
    log_marginal : ndarray, shape (...)
        log p(y), nats, from the same messages.
    """
    ll, li, lt, n, lead = _as_batch(loglik, log_init, log_trans, lengths)
    B, T, K = ll.shape
    lb = backward(ll, lt, n) if log_beta is None else np.asarray(log_beta, dtype=float).reshape(B, T, K)
    w = ll + lb                                   # log p(y_t | k) β_t(k)
    with np.errstate(invalid="ignore", divide="ignore"):
        log_marg = logsumexp(li + w[:, 0], axis=1)
        wmax = w.max(axis=2, keepdims=True)
        E = np.exp(w - np.where(np.isfinite(wmax), wmax, 0.0))     # (B, T, K), max 1 per step
        P = np.exp(lt)
    u = rng.random((T, B))
    z = np.empty((B, T), dtype=int)
    rows = np.arange(B)
    p = np.exp(li) * E[:, 0]
    prev = np.zeros(B, dtype=int)
    for t in range(T):
        if t:
            p = P[rows, prev] * E[:, t]
        c = np.cumsum(p, axis=1)
        tot = c[:, -1]
        if not np.all(tot > 0):                   # underflow in probability space: redo in logs
            bad = ~(tot > 0)
            with np.errstate(divide="ignore", invalid="ignore"):
                g = (li[bad] if t == 0 else lt[rows[bad], prev[bad]]) + w[bad, t]
                c[bad] = np.cumsum(np.exp(g - g.max(axis=1, keepdims=True)), axis=1)
            tot = c[:, -1]
        prev = np.minimum((c < (u[t] * tot)[:, None]).sum(axis=1), K - 1)
        z[:, t] = prev
    return z.reshape(lead + (T,)), np.where(np.isnan(log_marg), -np.inf, log_marg).reshape(lead)


def path_log_prob(z, loglik, log_init, log_trans, lengths=None) -> np.ndarray:
    """log p(z, y) of given paths, nats (no loop; the first n steps of each series).

    Parameters
    ----------
    z : ndarray of int, shape (..., T)
    loglik, log_init, log_trans, lengths
        See the module notation.

    Returns
    -------
    ndarray, shape (...)
        log p(z_0) + Σ_t log P[z_{t−1}, z_t] + Σ_t log p(y_t | z_t); subtract the log marginal
        for log p(z | y).
    """
    zz = np.asarray(z, dtype=int)
    ll = np.asarray(loglik, dtype=float)
    ll = np.broadcast_to(ll, zz.shape[:-1] + ll.shape[-2:])
    ll, li, lt, n, lead = _as_batch(ll, log_init, log_trans, lengths)
    B, T, K = ll.shape
    zz = zz.reshape(B, T)
    rows = np.arange(B)[:, None]
    steps = np.arange(T)[None, :]
    valid = steps < n[:, None]
    with np.errstate(invalid="ignore"):
        emit = np.where(valid, ll[rows, steps, zz], 0.0).sum(axis=1)
        tr = np.where(valid[:, 1:], lt[rows, zz[:, :-1], zz[:, 1:]], 0.0).sum(axis=1)
        out = li[np.arange(B), zz[:, 0]] + tr + emit
    return out.reshape(lead)


def masked_log_params(weights: np.ndarray, active: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Uniform initial and normalised transition log-probabilities over the active states.

    Parameters
    ----------
    weights : ndarray, shape (..., K, K)
        Positive un-normalised transition weights (the BP-HMM's η_i); entries of inactive
        states are ignored.
    active : ndarray of bool, shape (..., K)
        The series' active features f_i.

    Returns
    -------
    log_init : ndarray, shape (..., K)
        −log(#active) on active states, −inf elsewhere.
    log_trans : ndarray, shape (..., K, K)
        log(η_jk / Σ_{l active} η_jl) for active j, k; −inf elsewhere.
    """
    act = np.asarray(active, dtype=bool)
    w = np.where(act[..., None, :] & act[..., :, None], np.maximum(weights, 1e-300), 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        log_trans = np.log(w) - np.log(w.sum(axis=-1, keepdims=True))
        log_trans = np.where(act[..., None, :] & act[..., :, None], log_trans, -np.inf)
        n_act = act.sum(axis=-1, keepdims=True)
        log_init = np.where(act, -np.log(np.maximum(n_act, 1)), -np.inf)
    return log_init, log_trans
