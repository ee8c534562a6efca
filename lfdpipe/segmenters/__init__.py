"""Segmenters behind ``[segment] method``: per-series state sequences with **shared** labels.

The variance criterion (:mod:`lfdpipe.segment`, ``method = "variance"``) segments the aligned
demonstrations of one task and gives every segment a new state. The methods here segment each
demonstration on its own clock and label recurring primitives alike, within and across
demonstrations: the same label is the same primitive (a stroke and a return repeated a dozen
times are two labels, not two dozen states).

Every method is one module with one entry point of the same form::

    fit_labels(series, *, seed=0, **params) -> Labelling

``series`` is a sequence of arrays, shape (n_i, d), one per demonstration, in the features the
caller chose (units as given; each method documents the scaling it applies). The result holds,
per series, an integer label per sample.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np


@dataclass(frozen=True)
class Labelling:
    """The output of a segmenter.

    labels : tuple of ndarray, shapes (n_i,), int
        Per series and sample, the state label, 0 … n_states − 1; equal labels are the same
        primitive in every series.
    n_states : int
        Number of distinct labels used.
    score : float or None
        The method's own objective at the result (e.g. the BP-HMM's joint log probability), or
        None for methods without one.
    info : mapping
        Method-specific facts for reports (iterations, chains, seconds), plain JSON values.
    cuts : tuple of ndarray or None
        Per series, the method's own segment ends (sorted sample indices, the last = n_i) when
        they are finer than the runs of ``labels`` (a change-point method cuts first and labels
        after, so that two neighbouring segments may share a label and be one run); None: the
        runs of ``labels`` are the segments. :func:`lfdpipe.segmenters.demos.regroup_invariant`
        relabels these segments, not the runs.
    """

    labels: tuple[np.ndarray, ...]
    n_states: int
    score: float | None = None
    info: Mapping[str, Any] = field(default_factory=dict)
    cuts: tuple[np.ndarray, ...] | None = None

    def segments(self) -> tuple[np.ndarray, ...]:
        """Per series, a segment index per sample (0, 1, … in time): ``cuts`` when given, else the runs."""
        if self.cuts is None:
            return tuple(np.cumsum(np.r_[0, np.diff(np.asarray(lab).reshape(-1)) != 0]) for lab in self.labels)
        return tuple(np.repeat(np.arange(len(e)), np.diff(np.r_[0, np.asarray(e, dtype=int)]))
                     for e in self.cuts)


def runs(labels) -> list[tuple[int, int]]:
    """``[start, end)`` sample ranges of the runs of equal labels, in order (none for no samples)."""
    labels = np.asarray(labels).reshape(-1)
    if not labels.size:
        return []
    starts = [0, *(np.flatnonzero(labels[1:] != labels[:-1]) + 1).tolist(), labels.size]
    return list(zip(starts[:-1], starts[1:]))


def label_sequence(t: np.ndarray, labels) -> tuple[tuple[float, int], ...]:
    """Run-length form of per-sample labels: ``((start_s, label), ...)`` with ``t`` the samples' seconds."""
    labels = np.asarray(labels).reshape(-1)
    return tuple((float(t[a]), int(labels[a])) for a, _ in runs(labels))


def relabel_in_order(labels: tuple[np.ndarray, ...]) -> tuple[tuple[np.ndarray, ...], int]:
    """Labels renumbered 0, 1, … in order of first appearance (series in order, then time).

    A segmenter's raw labels are arbitrary integers (feature indices, cluster ids); this makes
    equal results compare equal. Returns the relabelled series and the number of labels.
    """
    order: dict[int, int] = {}
    flat = [np.asarray(lab, dtype=int).reshape(-1) for lab in labels]
    for lab in flat:
        _, first = np.unique(lab, return_index=True)
        for v in lab[np.sort(first)]:
            order.setdefault(int(v), len(order))
    if not order:
        return tuple(flat), 0
    keys = np.array(sorted(order))
    values = np.array([order[int(k)] for k in keys])
    return tuple(values[np.searchsorted(keys, lab)] for lab in flat), len(order)
