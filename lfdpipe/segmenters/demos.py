"""The segmenters on a pipeline's demonstrations: ``[segment]`` options → each demo's shared labels."""

from __future__ import annotations

import importlib
from typing import Any

import numpy as np

from lfdpipe.records import DemoSet
from lfdpipe.segmenters import Labelling
from lfdpipe.segmenters.features import demo_series


def method_params(options) -> dict[str, Any]:
    """The keyword arguments of the method's ``fit_labels`` from ``[segment]`` (a SegmentConfig)."""
    method = options.method
    if method == "bphmm":
        b = options.bphmm
        return {"emission": b.emission, "n_iter": b.n_iter, "n_chains": b.n_chains, "gamma": b.gamma,
                "kappa": b.kappa}
    if method == "hmm":
        h = options.hmm
        return {"n_states": h.n_states, "max_states": h.max_states, "covariance_type": h.covariance_type,
                "stickiness": h.stickiness}
    if method == "changepoint":
        c = options.changepoint
        return {"cost": c.cost, "penalty_factor": c.penalty_factor,
                "min_size": max(2, int(round(c.min_size_s * options.rate_hz))), "max_states": c.max_states}
    raise ValueError(f"method {method!r} has no segmenter module (the variance method is lfdpipe.segment)")


def label_demos(demos: DemoSet, options) -> tuple[dict[str, tuple[np.ndarray, np.ndarray]], Labelling]:
    """Every demo's shared labels under ``options`` (``[segment]``; ``method`` other than ``variance``).

    Returns per demo id ``(t, labels)`` (seconds on its own clock at ``options.rate_hz``, an int
    label per sample) and the segmenter's :class:`Labelling`.
    """
    series = {d.demo_id: demo_series(d, tuple(options.features), options.rate_hz) for d in demos.demos}
    module = importlib.import_module(f"lfdpipe.segmenters.{options.method}")
    labelling = module.fit_labels([x for _, x in series.values()], seed=options.seed, **method_params(options))
    return ({d: (t, lab) for (d, (t, _)), lab in zip(series.items(), labelling.labels)}, labelling)
