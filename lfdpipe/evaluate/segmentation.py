"""Segmentation points and per-sample state labels against ground-truth phases.

Boundary metrics
----------------
A true boundary is a change of the true label between consecutive samples; a
detected one is a state change found by ``lfdpipe segment``, both in the demo's
own seconds. Detected and true boundaries are matched one-to-one, minimising the
summed time error (``scipy.optimize.linear_sum_assignment``), and a match counts
as a hit only within ``tolerance_s``. Precision, recall and F-measure are given
**pooled** (hits, detections and true boundaries summed over all demos, then the
ratios) — the headline numbers — and also averaged over demos. The mean absolute
error is over the hits.

Per-sample metrics (detected state index vs true phase label per sample)
-----------------------------------------------------------------------
Homogeneity, completeness and V-measure (scikit-learn); adjusted Rand index;
Hamming distance ``1 − accuracy`` after the optimal one-to-one mapping of states
to phases (``linear_sum_assignment`` on the contingency table); purity
``Σ_k max_c n_kc / n``; and the clustering F-measure of the segmentation
literature, ``Σ_c (n_c / n) max_k F(c, k)`` with ``F`` the harmonic mean of
precision ``n_kc / n_k`` and recall ``n_kc / n_c``. Each is computed per demo
and on all samples pooled.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np


@dataclass(frozen=True)
class BoundaryScore:
    n_true: int
    n_detected: int
    hits: int
    abs_errors_s: tuple[float, ...]

    @property
    def precision(self) -> float:
        return self.hits / self.n_detected if self.n_detected else float("nan")

    @property
    def recall(self) -> float:
        return self.hits / self.n_true if self.n_true else float("nan")

    @property
    def f_measure(self) -> float:
        p, r = self.precision, self.recall
        return 2 * p * r / (p + r) if p + r > 0 else 0.0

    @property
    def mean_abs_error_s(self) -> float:
        return float(np.mean(self.abs_errors_s)) if self.abs_errors_s else float("nan")


def true_boundaries(t: np.ndarray, labels: np.ndarray) -> np.ndarray:
    """Times (s) of the samples where the label differs from the previous sample's."""
    change = np.flatnonzero(labels[1:] != labels[:-1]) + 1
    return t[change]


def distinct_boundaries(detected: Sequence[float], resolution_s: float = 1e-6) -> np.ndarray:
    """Sorted detected boundaries with repeats removed (s).

    A boundary repeated within ``resolution_s`` is a zero-length state between two detections;
    it is one state change, not several (a segmentation of another tool can map several aligned
    boundaries onto the same instant of one demo).
    """
    d = np.sort(np.asarray(detected, dtype=float))
    return d[np.concatenate([[True], np.diff(d) > resolution_s])] if d.size else d


def _nanmean(values: Sequence[float]) -> float:
    """Mean of the finite values; NaN, without numpy's empty-slice warning, when there are none."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    return float(v.mean()) if v.size else float("nan")


def match_boundaries(detected: Sequence[float], truth: Sequence[float], tolerance_s: float) -> BoundaryScore:
    """One-to-one matching of detected to true boundaries within a tolerance (see module docstring)."""
    from scipy.optimize import linear_sum_assignment

    d, g = distinct_boundaries(detected), np.asarray(truth, dtype=float)
    if d.size == 0 or g.size == 0:
        return BoundaryScore(int(g.size), int(d.size), 0, ())
    cost = np.abs(d[:, None] - g[None, :])
    big = 1e6
    rows, cols = linear_sum_assignment(np.where(cost <= tolerance_s, cost, big))
    ok = cost[rows, cols] <= tolerance_s
    return BoundaryScore(int(g.size), int(d.size), int(ok.sum()), tuple(float(e) for e in cost[rows, cols][ok]))


def pool(scores: Sequence[BoundaryScore]) -> BoundaryScore:
    return BoundaryScore(sum(s.n_true for s in scores), sum(s.n_detected for s in scores),
                         sum(s.hits for s in scores), tuple(e for s in scores for e in s.abs_errors_s))


def label_metrics(true: np.ndarray, pred: np.ndarray) -> dict[str, float]:
    """Per-sample agreement between true labels and detected state indices (see module docstring)."""
    from scipy.optimize import linear_sum_assignment
    from sklearn.metrics import adjusted_rand_score, homogeneity_completeness_v_measure
    from sklearn.metrics.cluster import contingency_matrix

    true, pred = np.asarray(true), np.asarray(pred)
    h, c, v = homogeneity_completeness_v_measure(true, pred)
    m = contingency_matrix(true, pred)  # classes × clusters
    n = m.sum()
    rows, cols = linear_sum_assignment(-m)
    hamming = 1.0 - m[rows, cols].sum() / n
    purity = m.max(axis=0).sum() / n
    n_c, n_k = m.sum(axis=1, keepdims=True), m.sum(axis=0, keepdims=True)
    prec, rec = m / n_k, m / n_c
    with np.errstate(invalid="ignore", divide="ignore"):
        f = np.where(prec + rec > 0, 2 * prec * rec / (prec + rec), 0.0)
    cluster_f = float((n_c[:, 0] / n * f.max(axis=1)).sum())
    return {"homogeneity": float(h), "completeness": float(c), "v_measure": float(v),
            "ari": float(adjusted_rand_score(true, pred)), "hamming": float(hamming),
            "purity": float(purity), "clustering_f": cluster_f}


def state_labels(t: np.ndarray, boundaries_s: Sequence[float]) -> np.ndarray:
    """State index per sample from interior boundaries (demo seconds)."""
    return np.searchsorted(np.asarray(boundaries_s, dtype=float), t, side="right")


def sequence_labels(t: np.ndarray, sequence: Sequence[tuple[float, int]]) -> np.ndarray:
    """Shared label per sample from a run-length sequence ``((start_s, label), ...)`` (demo seconds)."""
    starts = np.array([s for s, _ in sequence], dtype=float)
    labels = np.array([lab for _, lab in sequence], dtype=int)
    return labels[np.clip(np.searchsorted(starts, t, side="right") - 1, 0, len(labels) - 1)]


def sequence_boundaries(sequence: Sequence[tuple[float, int]]) -> list[float]:
    """The interior label changes of a run-length sequence, s."""
    return [float(s) for s, _ in sequence[1:]]


@dataclass(frozen=True)
class SegmentationEvaluation:
    """Per-demo and pooled scores."""

    tolerance_s: float
    per_demo: Mapping[str, dict[str, Any]]
    pooled: dict[str, Any]
    macro: dict[str, Any]


def evaluate(demos: Mapping[str, tuple[np.ndarray, np.ndarray, Sequence[float]]],
             tolerance_s: float = 1.0, predicted: Mapping[str, np.ndarray] | None = None) -> SegmentationEvaluation:
    """Score segmentations.

    Parameters
    ----------
    demos : Mapping[str, (t, true_labels, detected_boundaries_s)]
        Per demo: its sample times (s, shape (n,)), the true label per sample, and the
        detected interior boundaries (s, demo clock).
    tolerance_s : float
    predicted : Mapping[str, ndarray], optional
        Per demo, the detected label per sample (shared labels of a segmenter: equal labels are
        the same primitive in every demo). Default: the state index from the boundaries.
    """
    per_demo, scores, all_true, all_pred = {}, [], [], []
    for demo_id, (t, labels, detected) in demos.items():
        score = match_boundaries(detected, true_boundaries(t, labels), tolerance_s)
        pred = predicted[demo_id] if predicted is not None else state_labels(t, distinct_boundaries(detected))
        scores.append(score)
        # pooled label metrics need state ids that do not collide across demos' phases: the state
        # index is the same state of the same task in every demo, so it is kept as it is
        all_true.append(labels)
        all_pred.append(pred)
        per_demo[demo_id] = {"n_true": score.n_true, "n_detected": score.n_detected, "hits": score.hits,
                             "precision": score.precision, "recall": score.recall, "f_measure": score.f_measure,
                             "mean_abs_error_s": score.mean_abs_error_s, **label_metrics(labels, pred)}
    p = pool(scores)
    pooled = {"n_true": p.n_true, "n_detected": p.n_detected, "hits": p.hits, "precision": p.precision,
              "recall": p.recall, "f_measure": p.f_measure, "mean_abs_error_s": p.mean_abs_error_s,
              **label_metrics(np.concatenate(all_true), np.concatenate(all_pred))}
    keys = [k for k in pooled if k not in ("n_true", "n_detected", "hits")]
    macro = {k: _nanmean([d[k] for d in per_demo.values()]) for k in keys}
    return SegmentationEvaluation(tolerance_s=tolerance_s, per_demo=per_demo, pooled=pooled, macro=macro)


_COLUMNS = ("precision", "recall", "f_measure", "mean_abs_error_s", "v_measure", "homogeneity",
            "completeness", "ari", "hamming", "purity", "clustering_f")


def to_rows(ev: SegmentationEvaluation) -> list[dict[str, Any]]:
    """Table rows: every demo, then ``pooled`` and ``mean over demos``."""
    rows = [{"demo": d, **{k: v[k] for k in ("n_true", "n_detected", "hits", *_COLUMNS)}}
            for d, v in ev.per_demo.items()]
    rows.append({"demo": "pooled", **{k: ev.pooled[k] for k in ("n_true", "n_detected", "hits", *_COLUMNS)}})
    rows.append({"demo": "mean over demos", "n_true": "", "n_detected": "", "hits": "",
                 **{k: ev.macro[k] for k in _COLUMNS}})
    return rows


def to_markdown(ev: SegmentationEvaluation, title: str) -> str:
    """A Markdown report: pooled headline, then the per-demo table."""
    def fmt(x: Any) -> str:
        return f"{x:.3f}" if isinstance(x, float) else str(x)

    rows = to_rows(ev)
    header = ["demo", "n_true", "n_detected", "hits", *_COLUMNS]
    lines = [f"# {title}", "",
             f"Boundary tolerance ±{ev.tolerance_s:g} s. Boundary P/R/F pooled over demos (hits, detections and "
             "true boundaries summed); per-sample metrics on all samples pooled; `mean over demos` averages "
             "the per-demo values. Hamming is 1 − accuracy after the best one-to-one state-to-phase mapping.", "",
             "| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(fmt(r[h]) for h in header) + " |" for r in rows]
    return "\n".join(lines) + "\n"


def rows_to_csv(rows: list[dict[str, Any]]) -> str:
    """The rows of :func:`to_rows` as CSV text (header from the first row)."""
    import csv
    import io

    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(rows[0]))
    writer.writeheader()
    writer.writerows(rows)
    return buf.getvalue()


def run_evaluate_segmentation(cfg, tolerance_s: float | None = None) -> tuple[SegmentationEvaluation, Any]:
    """The ``evaluate segmentation`` stage: segments.json against the demos' ground truth.

    Writes ``<reports>/segmentation.md`` and ``.csv``; ``tolerance_s`` overrides ``[evaluate]``.
    Returns the evaluation and the Markdown path.
    """
    from dataclasses import replace

    from lfdpipe.evaluate.labels import true_labels
    from lfdpipe.io import atomic_write_bytes, load_demoset, load_segments

    ecfg = cfg.evaluate if tolerance_s is None else replace(cfg.evaluate, tolerance_s=tolerance_s)
    seg = load_segments(cfg.pipeline.segments)
    demos = load_demoset(cfg.pipeline.demos, stage="evaluate segmentation")
    inputs = {d.demo_id: (d.t, true_labels(d, ecfg), list(seg.demo_boundaries_s[d.demo_id]))
              for d in demos if d.demo_id in seg.demo_boundaries_s}
    ev = evaluate(inputs, ecfg.tolerance_s)
    text = to_markdown(ev, f"Segmentation of {cfg.pipeline.name}: {len(seg.states)} states")
    rows = to_rows(ev)
    if seg.demo_sequences:  # a segmenter's shared labels: its own boundaries and primitives, scored too
        shared = shared_label_evaluation(seg, demos, ecfg)
        text += "\n" + to_markdown(shared, f"Shared labels of `{seg.method}`: {seg.n_labels} labels").replace(
            "# Shared", "## Shared", 1).replace(
            "state-to-phase mapping.", "label-to-phase mapping. Boundaries: every change of the shared label.")
        rows += [{**r, "demo": f"{r['demo']} (shared labels)"} for r in to_rows(shared)]
    out_md = cfg.pipeline.reports / "segmentation.md"
    atomic_write_bytes(out_md, text.encode())
    atomic_write_bytes(out_md.with_suffix(".csv"), rows_to_csv(rows).encode())
    return ev, out_md


def shared_label_evaluation(seg, demos, ecfg) -> SegmentationEvaluation:
    """A segmenter's per-demo label sequences (``seg.demo_sequences``) against the ground truth: its
    boundaries are the label changes, its per-sample labels the shared ones."""
    from lfdpipe.evaluate.labels import true_labels

    inputs, predicted = {}, {}
    for d in demos:
        if d.demo_id in seg.demo_sequences:
            sequence = seg.demo_sequences[d.demo_id]
            inputs[d.demo_id] = (d.t, true_labels(d, ecfg), sequence_boundaries(sequence))
            predicted[d.demo_id] = sequence_labels(d.t, sequence)
    return evaluate(inputs, ecfg.tolerance_s, predicted)
