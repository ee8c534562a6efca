"""BP-HMM segmenter: shared behaviours across demonstrations (Fox et al. 2009; Hughes et al. 2012).

The beta-process HMM gives every series a subset f_i of an unbounded set of features
(behaviours); series i switches among its features as a sticky HMM, each feature k emitting
either a Gaussian N(μ_k, Σ_k) or an AR(1) process y_t = A_k y_{t−1} + e, e ~ N(0, Σ_k)
(RoboHow D5.2, chapter 2). Equal labels in different series are the same feature.

Pieces
------
* :mod:`lfdpipe.segmenters.bphmm_messages` — forward–backward and backward-filtering
  forward-sampling, log domain, vectorised over series and states;
* :mod:`lfdpipe.segmenters.bphmm_emissions` — the conjugate emission models (MNIW; NIW is its
  q = 1 case) and the Huang–Wand hierarchical covariance prior;
* :mod:`lfdpipe.segmenters.bphmm_sampler` — the MCMC sweep (Gibbs on shared features, data-driven
  birth/death, split–merge with sequential allocation, z, θ, η, hyperparameters), with
  :mod:`~lfdpipe.segmenters.bphmm_splitmerge` (the split–merge move) and
  :mod:`~lfdpipe.segmenters.bphmm_state` (the sampler's state and shared pieces);
* this module — input checks, scaling, data-derived hyperparameters, chains, the estimator
  :class:`BPHMM` and the segmenter entry point :func:`fit_labels`.

Decisions where the papers leave room
-------------------------------------
* **Scaling.** Every dimension is divided by its standard deviation over all series pooled (a
  constant dimension keeps scale 1), so the data-derived priors below are in units of the
  data's spread. The Gaussian's data are also centred on the pooled mean. The AR(1)'s are
  **not centred**: y_t = A_k y_{t−1} + e has no intercept, and centring on m would turn it into
  y_t = D⁻¹A_kD y_{t−1} + D⁻¹(A_k − I)m + e, a behaviour-dependent intercept the model cannot
  represent (on data drawn from the model this split one behaviour into several by position),
  while a diagonal scaling D maps A_k to D⁻¹A_kD exactly.
* **Gaussian prior (NIW).** m_0 = 0 (the pooled mean), κ_0 = 0.01: μ | Σ ~ N(0, 100 Σ), so for a
  within-behaviour spread of 0.1–0.3 standard deviations the prior on μ spans the data (1–3
  standard deviations) instead of pulling means to the centre.
* **AR(1) prior.** A | Σ ~ MN(0, Σ, R_0⁻¹) with R_0 = v̄ I, v̄ the mean over dimensions of the
  variance of the first differences y_t − y_{t−1}: with innovations as large as a random walk's,
  the prior standard deviation of each entry of A is then ≈ 1, so A ≈ I (smooth motion) is
  plausible a priori; R_0 = I would shrink A towards 0 at a prior cost of about 1/(2 v̄) nats per
  diagonal entry, hundreds of nats per feature for smooth motion, which suppresses new features.
* **Covariance prior.** ``"huang_wand"`` (default): ν_HW = 2 (marginally uniform correlations,
  Huang & Wand's recommendation), A_j = 1e5 (their non-informative choice), a shared by all
  features (see :mod:`~lfdpipe.segmenters.bphmm_emissions`). ``"iw"``: ν = p + 2, S_0 =
  diag(s) so E[Σ] = S_0, with s_j = 0.25 for the Gaussian (half a standard deviation) and the
  variance of the first differences of dimension j for the AR(1) — the user-specific S_0 the
  chapter warns about, kept for comparison.
* **First AR sample.** Dropped from the likelihood (see the emissions module).
* **Hyperparameters.** γ (IBP mass) = 2, α (transition concentration) = 1, κ (sticky) = 50 fixed
  by default; ``sample_gamma=True`` draws γ (Gamma(1, 1) prior). κ is not sampled.
* **Initialisation.** One feature shared by all series (z ≡ 0); births and splits grow the
  model (on the tests' data, split–merge separates two behaviours within a few proposals).
* **Chains and result.** ``n_chains`` chains with seeds spawned from one
  :class:`numpy.random.SeedSequence`; the labels are those of the sample with the highest joint
  log probability over all iterations of all chains (a MAP sample; averaging labels across
  samples is ill-posed under relabelling). The probability ranked is the *collapsed* joint
  log p(F, z, a, y), θ and η integrated out, not the density with θ and η instantiated: the
  latter compares densities over spaces of different dimension and preferred an over-split
  sample on AR(1) data (see :func:`~lfdpipe.segmenters.bphmm_sampler.log_collapsed`).

Cost
----
Measured (``reports/bench/bphmm.md``, ``python -m bench.bphmm_bench``; one core, shared machine):
with the defaults (60 iterations × 2 chains, 3 split–merge proposals per iteration) 5 series ×
500 samples × 7-D with 4 behaviours take ≈ 7 s (≈ 60 ms per iteration at K = 4 features, AR(1)
or Gaussian), 10 × 500 × 7 ≈ 11–12 s (≈ 95 ms), 5 × 250 × 7 ≈ 4 s. About 40–50 % of an
iteration is split–merge, 30 % the Gibbs pass on F (K batched forward passes), 10 % each the z
draws and births/deaths. Every move is a Python loop over time of a few small numpy operations
(≈ 4–5 µs per step and batch); the cost grows linearly in T and in the number of series, and
with K through the Gibbs pass. Numba would run the recursion ≈ 15× faster (0.3 µs per step) but
compiles for ≈ 0.6 s per function in every fresh process (or needs an on-disk cache); numpy meets
the target, so there is none. On the tests' data 30 iterations of one chain already recover the
segmentation for 10 of 10 seeds; the defaults double both for margin.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Sequence
from typing import Any

import numpy as np
from sklearn.base import BaseEstimator

from lfdpipe.records import BPHMM_COVARIANCE_PRIORS
from lfdpipe.segmenters import Labelling, relabel_in_order
from lfdpipe.segmenters import bphmm_emissions as em
from lfdpipe.segmenters.scaling import check_series
from lfdpipe.segmenters import bphmm_sampler as sm

__all__ = ["BPHMM", "check_series", "default_prior", "fit_labels", "simulate", "standardise"]

log = logging.getLogger(__name__)

COVARIANCE_PRIORS = BPHMM_COVARIANCE_PRIORS
NU_HW = 2.0
A_HW = 1e5
KAPPA0_GAUSSIAN = 0.01


def standardise(series: list[np.ndarray], centre: bool = True) -> tuple[list[np.ndarray], np.ndarray, np.ndarray]:
    """Per-dimension standardisation over all series pooled.

    Parameters
    ----------
    series : list of ndarray, shapes (n_i, d)
    centre : bool
        Subtract the pooled mean (False for the AR(1), see the module doc).

    Returns
    -------
    scaled : list of ndarray, shapes (n_i, d)
        (y − mean) / scale.
    mean, scale : ndarray, shape (d,)
        In the input's units (mean 0 when not centring); a dimension with zero spread gets
        scale 1.
    """
    cat = np.vstack(series)
    mean = cat.mean(axis=0) if centre else np.zeros(cat.shape[1])
    scale = cat.std(axis=0)            # about the mean in both cases
    scale = np.where(scale > 0, scale, 1.0)
    return [(y - mean) / scale for y in series], mean, scale


def default_prior(series: list[np.ndarray], emission: str, covariance_prior: str) -> tuple[em.MNIWPrior, np.ndarray]:
    """Data-derived MNIW prior (module doc) for standardised series, and the Huang–Wand A.

    Returns
    -------
    prior : MNIWPrior
        With ``"huang_wand"`` its ν and S are placeholders replaced by the conditional prior
        given a during sampling.
    A_hw : ndarray, shape (p,)
    """
    p = series[0].shape[1]
    if emission == "gaussian":
        M0, K0 = np.zeros((p, 1)), np.array([[KAPPA0_GAUSSIAN]])
        s = np.full(p, 0.25)
    elif emission == "ar1":
        diffs = np.vstack([np.diff(y, axis=0) for y in series])
        v_diff = np.maximum(np.mean(diffs ** 2, axis=0), 1e-12)           # mean square step
        M0, K0 = np.zeros((p, p)), float(v_diff.mean()) * np.eye(p)
        s = v_diff
    else:
        raise ValueError(f"emission={emission!r}; expected one of {em.EMISSIONS}")
    if covariance_prior not in COVARIANCE_PRIORS:
        raise ValueError(f"covariance_prior={covariance_prior!r}; expected one of {COVARIANCE_PRIORS}")
    nu = p + 2.0
    return em.MNIWPrior(M0=M0, K0=K0, nu=nu, S=np.diag(s) * (nu - p - 1)), np.full(p, A_HW)


class BPHMM(BaseEstimator):
    """Beta-process HMM segmenter with shared features.

    Parameters
    ----------
    emission : {"ar1", "gaussian"}
        Emission model of every feature.
    n_iter : int
        MCMC iterations (sweeps) per chain. Default 60 (see the recovery numbers in
        ``reports/bench/bphmm.md``).
    n_chains : int
        Independent chains; the best sample over all chains is kept.
    gamma : float
        IBP mass γ (expected features per series); the start value when ``sample_gamma``.
    alpha : float
        Transition concentration (γ_t of Fox et al.): η_i^{jk} ~ Gamma(α + κ δ_jk, 1).
    kappa : float
        Sticky self-transition weight κ.
    covariance_prior : {"huang_wand", "iw"}
    sample_gamma : bool
        Gibbs-sample γ (Gamma(1, 1) prior).
    n_split_merge : int
        Split–merge proposals per iteration.
    birth_window : (int, int)
        Length range, samples, of the data window of a birth proposal.
    random_state : int or None
        Seed of the chains (None: fresh entropy).

    Attributes
    ----------
    labels_ : tuple of ndarray, shapes (n_i,), int
        Per-series states relabelled 0, 1, … in order of first appearance.
    features_ : ndarray of bool, shape (N, n_features)
        F of the kept sample, columns in label order (columns of features no step uses last).
    log_prob_ : float
        Joint log probability log p(F, z, a, y) of the kept sample with θ and η integrated out
        (:func:`~lfdpipe.segmenters.bphmm_sampler.log_collapsed`), nats, standardised data.
    log_prob_trace_ : ndarray, shape (n_chains, n_iter)
        The same after every iteration of every chain.
    log_joint_trace_ : ndarray, shape (n_chains, n_iter)
        The full joint log density log p(F, η, z, θ, a, y) with everything instantiated
        (:func:`~lfdpipe.segmenters.bphmm_sampler.log_joint`), for diagnostics only.
    n_iter_ : int
        Iterations run per chain.
    fit_time_ : float
        Seconds (wall) for the whole fit.
    sec_per_iter_ : float
        Mean wall seconds per iteration.
    move_stats_ : dict
        Proposed and accepted counts per move type, in the best sample's chain up to that sample.
    move_seconds_ : dict
        Wall seconds per move type, summed over all chains.
    mean_, scale_ : ndarray, shape (d,)
        The standardisation (mean_ is 0 for the AR(1)).

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(0)
    >>> y = np.concatenate([rng.normal(0, 0.1, (40, 2)), rng.normal(3, 0.1, (40, 2))])
    >>> model = BPHMM(emission="gaussian", n_iter=10, n_chains=1, random_state=0).fit([y, y[::-1]])
    >>> [np.unique(lab).size for lab in model.labels_]
    [2, 2]
    """

    def __init__(self, emission: str = "ar1", n_iter: int = 60, n_chains: int = 2, gamma: float = 2.0,
                 alpha: float = 1.0, kappa: float = 50.0, covariance_prior: str = "huang_wand",
                 sample_gamma: bool = False, n_split_merge: int = 3, birth_window: tuple[int, int] = (20, 60),
                 random_state: int | None = None):
        self.emission = emission
        self.n_iter = n_iter
        self.n_chains = n_chains
        self.gamma = gamma
        self.alpha = alpha
        self.kappa = kappa
        self.covariance_prior = covariance_prior
        self.sample_gamma = sample_gamma
        self.n_split_merge = n_split_merge
        self.birth_window = birth_window
        self.random_state = random_state

    def _hyper(self, scaled: list[np.ndarray]) -> sm.Hyper:
        if self.emission not in em.EMISSIONS:
            raise ValueError(f"emission={self.emission!r}; expected one of {em.EMISSIONS}")
        for name in ("gamma", "alpha"):
            if not float(getattr(self, name)) > 0:
                raise ValueError(f"{name}={getattr(self, name)!r}; expected a positive number")
        if not float(self.kappa) >= 0:
            raise ValueError(f"kappa={self.kappa!r}; expected a number ≥ 0")
        lo, hi = (int(v) for v in self.birth_window)
        if not 1 <= lo <= hi:
            raise ValueError(f"birth_window={self.birth_window!r}; expected (lo, hi) with 1 ≤ lo ≤ hi")
        prior, A_hw = default_prior(scaled, self.emission, self.covariance_prior)
        return sm.Hyper(base_prior=prior, gamma=float(self.gamma), alpha=float(self.alpha),
                        kappa=float(self.kappa), covariance_prior=self.covariance_prior, nu_hw=NU_HW, A_hw=A_hw,
                        sample_gamma=bool(self.sample_gamma), n_split_merge=int(self.n_split_merge),
                        birth_window=(lo, hi))

    def fit(self, series, y=None) -> BPHMM:
        """Sample the BP-HMM posterior of ``series`` and keep the best sample.

        Parameters
        ----------
        series : sequence of ndarray, shapes (n_i, d)
            One array per demonstration, any units (standardised internally), n_i ≥ 2.
        y : ignored

        Returns
        -------
        self
        """
        start = time.perf_counter()
        data_in = check_series(series)
        n_iter, n_chains = int(self.n_iter), int(self.n_chains)
        if n_iter < 1 or n_chains < 1:
            raise ValueError(f"n_iter={self.n_iter!r}, n_chains={self.n_chains!r}; expected ≥ 1")
        scaled, self.mean_, self.scale_ = standardise(data_in, centre=self.emission != "ar1")
        hyp = self._hyper(scaled)
        data = sm.Data.from_series(scaled, self.emission)
        seeds = np.random.SeedSequence(self.random_state).spawn(n_chains)
        trace = np.empty((n_chains, n_iter))
        joint = np.empty((n_chains, n_iter))
        best = (-np.inf, None, None, None)
        seconds: dict[str, float] = {}
        from threadpoolctl import threadpool_limits

        # one BLAS thread: the matrices are tiny; a second thread only adds contention
        with threadpool_limits(1):
            for c, ss in enumerate(seeds):
                rng = np.random.default_rng(ss)
                state = sm.initial_state(data, hyp, rng)
                for it in range(n_iter):
                    sm.sweep(state, data, hyp, rng)
                    lp = sm.log_collapsed(state, data, hyp)
                    trace[c, it] = lp
                    joint[c, it] = sm.log_joint(state, data, hyp)
                    if lp > best[0]:
                        best = (lp, [z.copy() for z in state.z], state.F.copy(),
                                {k: tuple(v) for k, v in state.stats.items()})
                for k, v in state.seconds.items():
                    seconds[k] = seconds.get(k, 0.0) + v
                log.debug("BP-HMM chain %d: log p %.6g, %d features", c, trace[c, -1], state.K)
        lp, z, F, stats = best
        labels, n_states = relabel_in_order(tuple(z))
        used = []
        for zi in z:
            for k in zi:
                if int(k) not in used:
                    used.append(int(k))
        unused = [k for k in range(F.shape[1]) if k not in used]
        self.labels_ = labels
        self.n_states_ = n_states
        self.features_ = F[:, used + unused]
        self.log_prob_ = float(lp)
        self.log_prob_trace_ = trace
        self.log_joint_trace_ = joint
        self.n_iter_ = n_iter
        self.move_stats_ = stats
        self.move_seconds_ = seconds
        self.fit_time_ = time.perf_counter() - start
        self.sec_per_iter_ = self.fit_time_ / (n_iter * n_chains)
        return self


def fit_labels(series, *, seed: int = 0, **params: Any) -> Labelling:
    """Segment ``series`` with the BP-HMM (the segmenters' entry point).

    Parameters
    ----------
    series : sequence of ndarray, shapes (n_i, d)
        Any units; standardised per dimension over all series.
    seed : int
        ``random_state`` of :class:`BPHMM`.
    **params
        Other :class:`BPHMM` parameters (``emission``, ``n_iter``, ``n_chains``, …).

    Returns
    -------
    Labelling
        score = the kept sample's joint log probability (nats, standardised data); info:
        emission, n_iter, n_chains, seconds, n_features (features in F) and n_states.
    """
    model = BPHMM(random_state=seed, **params).fit(series)
    return Labelling(labels=model.labels_, n_states=model.n_states_, score=model.log_prob_,
                     info={"method": "bphmm", "emission": model.emission, "n_iter": model.n_iter_,
                           "n_chains": int(model.n_chains), "seconds": round(model.fit_time_, 3),
                           "n_features": int(model.features_.shape[1]), "n_states": int(model.n_states_)})


def _rotation(d: int, i: int, j: int, angle: float) -> np.ndarray:
    R = np.eye(d)
    c, s = np.cos(angle), np.sin(angle)
    R[i, i], R[i, j], R[j, i], R[j, j] = c, -s, s, c
    return R


def simulate(emission: str, subsets: Sequence[Sequence[int]] = ((0, 1), (1, 2), (0, 2), (0, 1, 2)),
             n_samples: int = 300, dim: int = 3, mean_duration: float = 50.0, noise: float | None = None,
             seed: int = 0) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Series drawn from a BP-HMM with known, well-separated behaviours (for tests and benchmarks).

    Behaviour k (k = 0 … max(subsets)): Gaussian μ_k = 3 e_{k mod d}·(−1)^{⌊k/d⌋}, Σ_k = 0.3² I;
    AR(1) A_k = the rotation by (−1)^k 0.25 (1 + k/2) rad per step in the plane of axes
    (k mod d, k + 1 mod d), Σ_k = 0.05² I, y_0 ~ N(0, I). Rotations keep the amplitude, so
    (A_j − A_k) y stays large against the noise and the behaviours are separable at every step.
    ``noise`` replaces the standard deviation of Σ_k (0.3 and 0.05) to make behaviours harder to
    tell apart. Series i switches among ``subsets[i]`` with self-transition probability
    1 − 1/mean_duration (otherwise uniformly to another of its behaviours), starting uniformly.

    Returns
    -------
    series : list of ndarray, shapes (n_samples, dim)
    labels : list of ndarray of int, shapes (n_samples,)
        The true behaviour of every sample.
    """
    rng = np.random.default_rng(seed)
    n_beh = 1 + max(max(s) for s in subsets)
    eye = np.eye(dim)
    if emission == "gaussian":
        mu = [3.0 * eye[k % dim] * (-1) ** (k // dim) for k in range(n_beh)]
        sd = 0.3 if noise is None else float(noise)
    elif emission == "ar1":
        A = [_rotation(dim, k % dim, (k + 1) % dim, (-1) ** k * 0.25 * (1 + k / 2)) for k in range(n_beh)]
        sd = 0.05 if noise is None else float(noise)
    else:
        raise ValueError(f"emission={emission!r}; expected one of {em.EMISSIONS}")
    stay = 1.0 - 1.0 / mean_duration
    series, labels = [], []
    for sub in subsets:
        sub = list(sub)
        z = np.empty(n_samples, dtype=int)
        z[0] = rng.choice(sub)
        for t in range(1, n_samples):
            if len(sub) > 1 and rng.random() > stay:
                z[t] = rng.choice([k for k in sub if k != z[t - 1]])
            else:
                z[t] = z[t - 1]
        y = np.empty((n_samples, dim))
        e = rng.normal(0.0, sd, (n_samples, dim))
        for t in range(n_samples):
            k = z[t]
            if emission == "gaussian":
                y[t] = mu[k] + e[t]
            else:
                y[t] = (A[k] @ y[t - 1] if t else rng.normal(0.0, 1.0, dim)) + e[t]
        series.append(y)
        labels.append(z)
    return series, labels
