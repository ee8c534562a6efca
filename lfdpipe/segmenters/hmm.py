"""Baseline: a Gaussian HMM shared by all series (hmmlearn), its size chosen by BIC.

One ``hmmlearn.hmm.GaussianHMM`` is fitted by EM (Baum–Welch) on all series at once
(``lengths``), so its states are shared across demonstrations; the labels are each series'
Viterbi path. Decisions:

- **Scaling**: columns standardised over all series (:func:`lfdpipe.segmenters.scaling.standardise`).
- **Number of states**: ``n_states`` when given; otherwise every K in 1 … ``max_states`` is
  fitted and the least BIC (hmmlearn's ``bic``: −2 log L + p log N) wins. A tie goes to the
  smaller K.
- **Sticky transitions**: a Dirichlet prior on every row of the transition matrix, 1 off the
  diagonal and ``1 + stickiness`` on it (MAP M-step), the HMM counterpart of the BP-HMM's κ:
  without it a Gaussian HMM switches state on noise.
- **Restarts**: ``n_init`` EM runs per K from seeds spawned from ``seed``; the best
  log-likelihood is kept. A restart whose covariances stop being positive definite is dropped;
  the covariance prior (``COVARS_PRIOR`` = 0.05 of the standardised unit variance, hmmlearn's
  ``covars_prior``) makes that rare.
"""

from __future__ import annotations

import time
from typing import Sequence

import numpy as np

from lfdpipe.segmenters import Labelling, relabel_in_order
from lfdpipe.segmenters.scaling import check_series, standardise

COVARS_PRIOR = 0.05  # prior covariance scale, standardised units: keeps a state with few samples PD


def _fit_one(X: np.ndarray, lengths: list[int], K: int, covariance_type: str, n_iter: int, stickiness: float,
             seed: int):
    from hmmlearn.hmm import GaussianHMM

    model = GaussianHMM(n_components=K, covariance_type=covariance_type, n_iter=n_iter, tol=1e-3,
                        random_state=seed, transmat_prior=1.0 + stickiness * np.eye(K), min_covar=1e-3,
                        covars_prior=COVARS_PRIOR, implementation="scaling")
    try:
        model.fit(X, lengths)
        return model, float(model.score(X, lengths))
    except (ValueError, np.linalg.LinAlgError):  # a state emptied by EM: this restart is lost
        return None, -np.inf


def fit_labels(series: Sequence[np.ndarray], *, seed: int = 0, n_states: int | None = None, max_states: int = 8,
               covariance_type: str = "full", n_iter: int = 100, stickiness: float = 10.0,
               n_init: int = 2) -> Labelling:
    """Shared-state labels of ``series`` from a Gaussian HMM (see module docstring).

    Parameters
    ----------
    series : sequence of ndarray, shapes (n_i, d)
    seed : int
    n_states : int or None
        K; None chooses it by BIC in 1 … ``max_states``.
    covariance_type : {"full", "diag"}
    n_iter : int
        EM iterations at most, per fit.
    stickiness : float
        Extra Dirichlet pseudo-count on the diagonal of the transition matrix (≥ 0).
    n_init : int
        EM restarts per K.
    """
    import logging
    import warnings

    start = time.perf_counter()
    data = standardise(check_series(series))
    X, lengths = np.vstack(data), [len(s) for s in data]
    candidates = [int(n_states)] if n_states is not None else list(range(1, int(max_states) + 1))
    seeds = np.random.SeedSequence(seed).generate_state(len(candidates) * max(int(n_init), 1))
    best, bics = None, {}
    hmm_log = logging.getLogger("hmmlearn")
    level = hmm_log.level
    hmm_log.setLevel(logging.ERROR)  # "model is not converging" on every restart; restored after the fits
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            for i, K in enumerate(candidates):
                if K > X.shape[0] // 2:
                    break
                runs = [_fit_one(X, lengths, K, covariance_type, n_iter, stickiness, int(s))
                        for s in seeds[i * n_init:(i + 1) * n_init]]
                model, _ = max(runs, key=lambda r: r[1])
                if model is None:
                    continue
                bics[K] = float(model.bic(X, lengths))
                if best is None or bics[K] < bics[best[0]]:
                    best = (K, model)
    finally:
        hmm_log.setLevel(level)
    if best is None:
        raise ValueError("the Gaussian HMM failed on every restart (covariances not positive definite)")
    K, model = best
    path = model.predict(X, lengths)
    cuts = np.cumsum(lengths)[:-1]
    labels, n = relabel_in_order(tuple(np.split(path, cuts)))
    return Labelling(labels=labels, n_states=n, score=float(model.score(X, lengths)),
                     info={"method": "hmm", "n_components": K, "bic": {str(k): round(v, 3) for k, v in bics.items()},
                           "covariance_type": covariance_type, "seconds": round(time.perf_counter() - start, 3)})
