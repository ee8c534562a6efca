"""Every segmenter on one pipeline's demonstrations, scored against the ground truth in one table.

``lfdpipe evaluate segmenters --config P.toml`` reads the pipeline's ingested demos, alignment and
criteria (run ``lfdpipe run P.toml --until criteria`` first) and runs each ``[segment] method``
on them with the pipeline's ``[segment]`` options:

- ``variance``: the paper's criterion on the aligned demos (:func:`lfdpipe.segment.segment`); its
  per-sample labels are the state indices (it has no notion of a recurring state);
- ``bphmm``, ``hmm``, ``changepoint``: each demo on its own clock with shared labels
  (:func:`lfdpipe.segmenters.demos.label_demos`); their boundaries are the changes of the shared
  label, their per-sample labels the shared labels.

Scores (:mod:`lfdpipe.evaluate.segmentation`): boundary precision / recall / F pooled over the
demos at ``[evaluate] tolerance_s``, V-measure (with homogeneity and completeness), Hamming
distance after the best one-to-one label-to-phase mapping, clustering F, all on the samples of
all demos pooled; the number of labels; the FSM states the segment stage would write; the
segmenter's wall time. A method that fails (e.g. a library error) is a row with its error, not
a lost table.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from typing import Any, Sequence

from lfdpipe.records import SEGMENT_METHODS


@dataclass(frozen=True)
class MethodScore:
    """One row: a method on one pipeline's demos."""

    method: str
    scores: dict[str, float]
    n_labels: int
    n_states: int
    seconds: float
    error: str | None = None


def score_method(cfg, method: str, demos, alignment=None, crit=None, truth=None) -> MethodScore:
    """Run ``method`` with the pipeline's ``[segment]`` options and score it (see module docstring).

    ``truth`` maps a demo id to its true label per sample (read from the recordings when not given;
    :func:`compare` reads them once for every method). Without ``alignment`` and ``crit`` (a pipeline that stops before them: recordings without force
    or objects, such as the primitives benchmark) the shared-label methods are scored alone
    (``n_states`` 0) and ``variance``, which needs them, raises ``ValueError``."""
    from lfdpipe.evaluate.labels import true_labels
    from lfdpipe.evaluate.segmentation import evaluate, sequence_boundaries, sequence_labels, state_labels
    from lfdpipe.segment import demo_boundaries, segment, segment_from_labels

    options = replace(cfg.segment, method=method)
    truth = truth if truth is not None else {d.demo_id: true_labels(d, cfg.evaluate) for d in demos}
    t0 = time.perf_counter()
    if method == "variance":
        if crit is None or alignment is None:
            raise ValueError("the variance method needs the aligned demos' criteria (run the pipeline to criteria)")
        seg = segment(crit, options, alignment)
        seconds = time.perf_counter() - t0
        bounds = demo_boundaries(seg, alignment)
        inputs = {d.demo_id: (d.t, truth[d.demo_id], bounds[d.demo_id]) for d in demos}
        predicted = {d.demo_id: state_labels(d.t, bounds[d.demo_id]) for d in demos}
        n_labels = n_states = len(seg.states)
    else:
        from lfdpipe.segmenters import label_sequence
        from lfdpipe.segmenters.demos import label_demos

        sequences, labelling = label_demos(demos, options)
        seconds = time.perf_counter() - t0
        runs = {d: label_sequence(t, lab) for d, (t, lab) in sequences.items()}
        n_states = (len(segment_from_labels(crit, options, alignment, sequences, labelling.n_states).states)
                    if crit is not None and alignment is not None else 0)
        inputs = {d.demo_id: (d.t, truth[d.demo_id], sequence_boundaries(runs[d.demo_id])) for d in demos}
        predicted = {d.demo_id: sequence_labels(d.t, runs[d.demo_id]) for d in demos}
        n_labels = labelling.n_states
    ev = evaluate(inputs, cfg.evaluate.tolerance_s, predicted)
    return MethodScore(method=method, scores=dict(ev.pooled), n_labels=n_labels, n_states=n_states,
                       seconds=seconds)


def compare(cfg, methods: Sequence[str] = SEGMENT_METHODS, progress=None) -> list[MethodScore]:
    """Every method of ``methods`` on the pipeline's demos (one :class:`MethodScore` each, failures kept)."""
    from lfdpipe.errors import ConfigError
    from lfdpipe.evaluate.labels import true_labels
    from lfdpipe.io import load_alignment, load_criteria, load_demoset

    unknown = [m for m in methods if m not in SEGMENT_METHODS]
    if unknown or not methods:
        raise ConfigError(None, f"--methods: expected some of {', '.join(SEGMENT_METHODS)}, got {list(methods)}")
    demos = load_demoset(cfg.pipeline.demos, stage="evaluate segmenters")
    have = cfg.pipeline.criteria_table.exists() and cfg.pipeline.alignment_table.exists()
    alignment = load_alignment(cfg.pipeline.aligned, cfg.pipeline.alignment_table) if have else None
    crit = load_criteria(cfg.pipeline.criteria_table) if have else None
    truth = {d.demo_id: true_labels(d, cfg.evaluate) for d in demos}
    rows = []
    for method in methods:
        try:
            rows.append(score_method(cfg, method, demos, alignment, crit, truth))
        except (ValueError, ArithmeticError, ImportError) as exc:  # a method's failure is a row of the table
            rows.append(MethodScore(method=method, scores={}, n_labels=0, n_states=0, seconds=float("nan"),
                                    error=f"{type(exc).__name__}: {exc}".splitlines()[0]))
        if progress:
            progress(method)
    return rows


COLUMNS = (("boundary P", "precision"), ("R", "recall"), ("F", "f_measure"), ("V-measure", "v_measure"),
           ("homogeneity", "homogeneity"), ("completeness", "completeness"), ("Hamming", "hamming"),
           ("clustering F", "clustering_f"))


def to_rows(task: str, rows: Sequence[MethodScore]) -> list[dict[str, Any]]:
    """Plain rows (CSV): task, method, every score, labels, states, seconds, error."""
    return [{"task": task, "method": r.method, **{key: r.scores.get(key, float("nan")) for _, key in COLUMNS},
             "labels": r.n_labels, "states": r.n_states, "seconds": round(r.seconds, 3), "error": r.error or ""}
            for r in rows]


def markdown_table(rows: Sequence[dict[str, Any]], with_task: bool = False) -> str:
    """The rows of :func:`to_rows` as a Markdown table."""
    def cell(x: Any) -> str:
        if isinstance(x, float):
            return "–" if x != x else f"{x:.3f}"
        return str(x)

    head = (["task"] if with_task else []) + ["method", *(name for name, _ in COLUMNS), "labels", "FSM states",
                                              "time [s]", "error"]
    keys = (["task"] if with_task else []) + ["method", *(key for _, key in COLUMNS), "labels", "states",
                                              "seconds", "error"]
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join("---" for _ in head) + "|"]
    lines += ["| " + " | ".join(cell(r[k]) for k in keys) + " |" for r in rows]
    return "\n".join(lines)


def run_evaluate_segmenters(cfg, methods: Sequence[str] = SEGMENT_METHODS, progress=None):
    """``lfdpipe evaluate segmenters``: writes ``<reports>/segmenters.md`` and ``.csv``; returns rows and path."""
    from lfdpipe.evaluate.segmentation import rows_to_csv
    from lfdpipe.io import atomic_write_bytes

    scores = compare(cfg, methods, progress)
    rows = to_rows(cfg.pipeline.name, scores)
    text = "\n".join([
        f"# Segmenters on {cfg.pipeline.name}", "",
        f"{len(rows)} method(s) on the pipeline's demos, scored against the ground truth at ±"
        f"{cfg.evaluate.tolerance_s:g} s (boundaries pooled over the demos; per-sample scores on all samples). "
        "`variance` is scored by its states, the others by their shared labels (their boundaries: every "
        "label change). `FSM states`: what the segment stage would write. Definitions: docs/segmenters.md.", "",
        markdown_table(rows), ""])
    out = cfg.pipeline.reports / "segmenters.md"
    atomic_write_bytes(out, text.encode())
    atomic_write_bytes(out.with_suffix(".csv"), rows_to_csv(rows).encode())
    return rows, out
