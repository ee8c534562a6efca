"""Baseline: change points per series (ruptures' PELT), then segments clustered into shared labels.

Change-point detection cuts each series where its statistics change; it does not say which
segments are the same primitive. Here the segments of all series are then clustered, so that
recurring primitives share a label. Decisions:

- **Scaling**: columns standardised over all series.
- **Cost**: ruptures' ``"normal"`` (a change of mean and covariance; cost of a segment
  n·log det Σ̂) by default; ``"l2"`` (mean shifts) and ``"rbf"`` (kernel) are the other choices.
- **Penalty**: BIC-like, ``penalty_factor · p · log n`` with p = d + d(d+1)/2 the parameters of
  a Gaussian segment (``"normal"``), p = d for ``"l2"``, and p = 1 for ``"rbf"`` (its cost is
  bounded by the segment length); n the series' length. ``penalty`` overrides it.
- **Minimum segment**: ``min_size`` samples (at least 2·d + 1 for ``"normal"``, whose covariance
  needs them); the grid is every sample (``jump = 1``).
- **Shared labels**: every segment is described by the mean and SD of its standardised columns
  (2d numbers); a Gaussian mixture on the descriptors of all segments, K chosen by BIC in
  1 … ``max_states`` (no more than the segments), gives each segment its label. Neighbouring
  segments that get the same label are one run.
"""

from __future__ import annotations

import time
from typing import Sequence

import numpy as np

from lfdpipe.records import CHANGEPOINT_COSTS
from lfdpipe.segmenters import Labelling, relabel_in_order
from lfdpipe.segmenters.scaling import check_series, standardise

COSTS = CHANGEPOINT_COSTS  # ("normal", "l2", "rbf"), the [segment.changepoint] cost choices


def change_points(x: np.ndarray, cost: str = "normal", penalty: float | None = None, penalty_factor: float = 1.0,
                  min_size: int = 10) -> list[int]:
    """Segment ends of one standardised series, shape (n, d): sorted sample indices, the last = n."""
    import ruptures

    if cost not in COSTS:
        raise ValueError(f"cost={cost!r}; expected one of {', '.join(COSTS)}")
    n, d = x.shape
    p = d + d * (d + 1) / 2 if cost == "normal" else d if cost == "l2" else 1
    pen = float(penalty) if penalty is not None else penalty_factor * p * np.log(n)
    size = max(int(min_size), 2 * d + 1 if cost == "normal" else 2)
    if n < 2 * size:
        return [n]
    import warnings

    with warnings.catch_warnings():  # ruptures >= 1.1.5 announces its covariance bias on every fit
        warnings.simplefilter("ignore", UserWarning)
        algo = ruptures.Pelt(model=cost, min_size=size, jump=1).fit(x)
        return [int(b) for b in algo.predict(pen=pen)]


def _descriptor(seg: np.ndarray) -> np.ndarray:
    return np.concatenate([seg.mean(axis=0), seg.std(axis=0)])


def cluster_segments(descriptors: np.ndarray, max_states: int, seed: int, reg_covar: float = 1e-3) -> np.ndarray:
    """A label per segment: the BIC-best Gaussian mixture (diagonal) on the descriptors.

    ``reg_covar`` is added to every component's variances (in the descriptors' units): the
    resolution below which two segments are not told apart. Without such a floor a component
    on one segment has a likelihood without bound, and BIC, whose penalty is finite, favours
    as many components as there are outlying segments.
    """
    from sklearn.mixture import GaussianMixture

    m = descriptors.shape[0]
    if m == 1:
        return np.zeros(1, dtype=int)
    best, best_bic = None, np.inf
    for K in range(1, min(int(max_states), m) + 1):
        gmm = GaussianMixture(K, covariance_type="diag", reg_covar=reg_covar, n_init=2, random_state=seed).fit(descriptors)
        bic = gmm.bic(descriptors)
        if bic < best_bic - 1e-9:
            best, best_bic = gmm, bic
    return best.predict(descriptors)


def fit_labels(series: Sequence[np.ndarray], *, seed: int = 0, cost: str = "normal", penalty: float | None = None,
               penalty_factor: float = 1.0, min_size: int = 10, max_states: int = 8) -> Labelling:
    """Shared labels of ``series`` from PELT change points and clustered segments (see module docstring).

    Parameters
    ----------
    series : sequence of ndarray, shapes (n_i, d)
    seed : int
        Seed of the clustering's EM.
    cost : {"normal", "l2", "rbf"}
    penalty : float or None
        PELT's penalty; None: ``penalty_factor · p · log n``.
    min_size : int
        Shortest segment, samples.
    max_states : int
        Most labels the clustering may use.
    """
    start = time.perf_counter()
    data = standardise(check_series(series))
    ends = [change_points(x, cost, penalty, penalty_factor, min_size) for x in data]
    spans = [(i, a, b) for i, e in enumerate(ends) for a, b in zip([0, *e[:-1]], e)]
    labels_of = cluster_segments(np.array([_descriptor(data[i][a:b]) for i, a, b in spans]), max_states, seed)
    out = [np.zeros(len(x), dtype=int) for x in data]
    for (i, a, b), lab in zip(spans, labels_of):
        out[i][a:b] = lab
    labels, n = relabel_in_order(tuple(out))
    return Labelling(labels=labels, n_states=n, score=None,
                     info={"method": "changepoint", "cost": cost, "segments": len(spans),
                           "seconds": round(time.perf_counter() - start, 3)},
                     cuts=tuple(np.asarray(e, dtype=int) for e in ends))
