"""The segmenters on a pipeline's demonstrations: ``[segment]`` options → each demo's shared labels."""

from __future__ import annotations

import importlib
from typing import Any

import numpy as np

from lfdpipe.records import DemoSet
from lfdpipe.segmenters import Labelling, runs
from lfdpipe.segmenters.features import demo_series

REGROUP_DESCRIPTORS = ("path", "path+tool", "path+tool+contact")
"""``[segment] regroup_descriptor`` choices (:func:`regroup_invariant`)."""


def method_params(options) -> dict[str, Any]:
    """The keyword arguments of the method's ``fit_labels`` from ``[segment]`` (a SegmentConfig)."""
    method = options.method
    if method == "bphmm":
        b = options.bphmm
        return {"emission": b.emission, "n_iter": b.n_iter, "n_chains": b.n_chains, "gamma": b.gamma,
                "kappa": b.kappa, "covariance_prior": b.covariance_prior}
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

    With ``regroup = "invariant"`` the method's segments are then relabelled by
    :func:`regroup_invariant`. Returns per demo id ``(t, labels)`` (seconds on its own clock at
    ``options.rate_hz``, an int label per sample) and the :class:`Labelling` (its labels the final ones).
    """
    series = {d.demo_id: demo_series(d, tuple(options.features), options.rate_hz) for d in demos.demos}
    module = importlib.import_module(f"lfdpipe.segmenters.{options.method}")
    labelling = module.fit_labels([x for _, x in series.values()], seed=options.seed, **method_params(options))
    if options.regroup == "invariant":
        labelling = regroup_invariant(demos, [t for t, _ in series.values()], labelling,
                                      min_segment_s=options.regroup_min_s, max_groups=options.regroup_max_groups,
                                      reg_covar=options.regroup_reg_covar, descriptor=options.regroup_descriptor,
                                      series=[x for _, x in series.values()] if options.regroup_absorb == "likelihood"
                                      else None, seed=options.seed, rest_m=options.regroup_rest_m)
    return ({d: (t, lab) for (d, (t, _)), lab in zip(series.items(), labelling.labels)}, labelling)


def absorb_short(labels: np.ndarray, min_len: int, x: np.ndarray | None = None, var_floor: float = 1e-2) -> np.ndarray:
    """Runs shorter than ``min_len`` samples join a neighbouring run, shortest first, until none is
    left or one run remains (a duration floor, as a semi-Markov model's minimum duration).

    Which neighbour: the first run joins the one after it, the last the one before it; a run between
    two joins, with ``x`` (the series the labels are of, shape (n, d), standardised), the neighbour
    under whose diagonal Gaussian (the neighbour's own mean and variances, each at least
    ``var_floor``) its samples have the higher likelihood: the one it resembles, as a segmenter
    with a duration floor would have labelled it. Without ``x``, or on a tie, the one before it.
    """
    labels = np.asarray(labels).copy()
    while True:
        spans = runs(labels)
        if len(spans) <= 1:
            return labels
        k = min(range(len(spans)), key=lambda i: (spans[i][1] - spans[i][0], i))
        a, b = spans[k]
        if b - a >= min_len:
            return labels
        if k == 0:
            into = 1
        elif k == len(spans) - 1 or x is None:
            into = k - 1
        else:
            into = max((k - 1, k + 1), key=lambda j: (_loglik(x[a:b], x[spans[j][0]:spans[j][1]], var_floor), -j))
        labels[a:b] = labels[spans[into][0]]


def absorb_rest(labels: np.ndarray, travel_m: np.ndarray, min_travel_m: float) -> np.ndarray:
    """Runs along which the tool travels less than ``min_travel_m`` (a rest) join a neighbour.

    ``travel_m[k]`` is the path length, m, from sample k to k + 1 (shape (n − 1,)). The first run joins
    the one after it, any other the one before it (a demonstration's pauses belong to the motion they
    end or begin: the rest before the reach is part of the reach, the one after the retract part of
    it); restful runs are taken first to last, until none is left or one run remains.
    """
    labels = np.asarray(labels).copy()
    if min_travel_m <= 0:
        return labels
    while True:
        spans = runs(labels)
        if len(spans) <= 1:
            return labels
        rest = [k for k, (a, b) in enumerate(spans) if float(travel_m[a:max(a, b - 1)].sum()) < min_travel_m]
        if not rest:
            return labels
        k = rest[0]
        a, b = spans[k]
        into = 1 if k == 0 else k - 1
        labels[a:b] = labels[spans[into][0]]


def _loglik(samples: np.ndarray, of: np.ndarray, var_floor: float) -> float:
    """Log-likelihood of ``samples`` under the diagonal Gaussian of the samples ``of``."""
    mean, var = of.mean(axis=0), np.maximum(of.var(axis=0), var_floor)
    return float(-0.5 * np.sum((samples - mean) ** 2 / var + np.log(2 * np.pi * var)))


def regroup_invariant(demos: DemoSet, times: list[np.ndarray], labelling: Labelling, *, min_segment_s: float = 0.5,
                      max_groups: int = 8, reg_covar: float = 1e-2, descriptor: str = "path",
                      series: list[np.ndarray] | None = None, seed: int = 0, rest_m: float = 0.0) -> Labelling:
    """Transform-invariant clustering of a segmenter's segments (the chapter's next step; docs/segmenters.md).

    A segmenter fed with poses cuts well but labels a primitive performed at another position or
    orientation as another primitive. Here its cuts are kept and its labels replaced: its segments
    (:meth:`Labelling.segments`: a change-point method's own cuts, so that two neighbouring
    segments it labelled alike are still two; else the runs of its labels) shorter than
    ``min_segment_s`` join their predecessor, every remaining segment of every demo (its samples
    at the demo's own rate) is described by :func:`lfdpipe.segmenters.invariant.segment_descriptor`
    (shape of the arc-length-resampled path and spread of the orientations: invariant to rigid
    transforms and time scaling), and a diagonal Gaussian mixture on all descriptors, its size by
    BIC in 1 … ``max_groups`` (:func:`lfdpipe.segmenters.changepoint.cluster_segments`), gives each
    run its label. The descriptors are standardised over the runs first (the six numbers have
    different units); ``reg_covar`` is the mixture's variance floor in those standardised units
    (:func:`~lfdpipe.segmenters.changepoint.cluster_segments`). ``descriptor = "path+tool"`` appends
    :func:`~lfdpipe.segmenters.invariant.tool_displacement` (3 numbers) to the six: for a task whose
    tool is held the same way throughout, it separates an approach from a retreat.
    ``"path+tool+contact"`` appends the share of the segment's samples in contact
    (:func:`lfdpipe.contact.contact_mask`, 0 without force): it tells a motion made pressing on a
    surface from the same motion in free air. With ``rest_m`` > 0 a segment along which the tool
    travels less than that (m) joins a neighbour first (:func:`absorb_rest`).
    """
    from lfdpipe.contact import contact_mask
    from lfdpipe.segmenters import relabel_in_order
    from lfdpipe.segmenters.changepoint import cluster_segments
    from lfdpipe.segmenters.invariant import segment_descriptor, tool_displacement
    from lfdpipe.segmenters.scaling import check_series, standardise

    if descriptor not in REGROUP_DESCRIPTORS:
        raise ValueError(f"descriptor={descriptor!r}; expected one of {', '.join(REGROUP_DESCRIPTORS)}")
    x_std = standardise(check_series(series)) if series is not None else None
    spans, descriptors, out = [], [], []
    for i, (demo, t, lab) in enumerate(zip(demos.demos, times, labelling.segments())):
        rate = 1.0 / float(t[1] - t[0]) if len(t) > 1 else 1.0
        if rest_m > 0:
            pos_t = np.column_stack([np.interp(t, demo.t, demo.ee_pos[:, j]) for j in range(3)])
            lab = absorb_rest(lab, np.linalg.norm(np.diff(pos_t, axis=0), axis=1), rest_m)
        lab = absorb_short(lab, max(1, int(round(min_segment_s * rate))), None if x_std is None else x_std[i],
                           reg_covar)
        out.append(lab)
        dt = float(demo.t[1] - demo.t[0])
        touching = (contact_mask(demo.ee_force, 1.0 / dt) if demo.has_force else np.zeros(demo.n_steps, bool)) \
            if descriptor == "path+tool+contact" else None
        for a, b in runs(lab):
            lo = int(np.searchsorted(demo.t, t[a] - 1e-9))
            hi = int(np.searchsorted(demo.t, t[b - 1] + 1e-9, side="right"))
            hi = max(hi, lo + 3)
            pos, quat = demo.ee_pos[lo:hi], demo.ee_quat[lo:hi]
            parts = [segment_descriptor(pos, quat, dt)]
            if descriptor in ("path+tool", "path+tool+contact"):
                parts.append(tool_displacement(pos, quat, dt))
            if touching is not None:
                parts.append([float(touching[lo:hi].mean())])
            descriptors.append(np.concatenate(parts))
            spans.append((i, a, b))
    x = np.asarray(descriptors)
    sd = x.std(axis=0)
    x = (x - x.mean(axis=0)) / np.where(sd > 1e-12, sd, 1.0)
    groups = cluster_segments(x, max_groups, seed, reg_covar)
    for (i, a, b), g in zip(spans, groups):
        out[i][a:b] = g
    labels, n = relabel_in_order(tuple(out))
    return Labelling(labels=labels, n_states=n, score=labelling.score,
                     info={**labelling.info, "regroup": "invariant", "segments": len(spans),
                           "labels_before_regroup": labelling.n_states})
