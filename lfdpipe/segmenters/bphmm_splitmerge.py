"""Split–merge moves with sequential allocation for the BP-HMM (Hughes, Fox & Sudderth 2012).

The move is described in :mod:`lfdpipe.segmenters.bphmm_sampler` (item 4 of the sweep). Here:
the anchor rule and its probability, the proposal chains (:class:`_ClampedChain`, clamped HMMs
solved run by run), the sequential allocation (:func:`_allocate`, which samples a split or
evaluates the probability of an existing one), the collapsed target terms, and the proposal /
accept / commit steps.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.special import logsumexp

from lfdpipe.segmenters import bphmm_emissions as em
from lfdpipe.segmenters.bphmm_messages import backward, masked_log_params, path_log_prob, sample_states
from lfdpipe.segmenters.bphmm_state import (Data, Hyper, State, _feature_stats, _prior_eta, _sample_eta,
                                            _set_theta, log_dm, log_ibp)

__all__ = ["SplitMergeProposal", "propose_split_merge", "split_merge"]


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
