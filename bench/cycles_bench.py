"""Recurring states to FSM cycles on the peeling task: ``reports/bench/cycles.md``.

For every seed, 6 demonstrations of ``pipelines/peeling.toml`` (the kinematic generator's
``peeling`` task: reach, 12–24 strokes and returns, retract) are made afresh in a temporary folder
and run to ``criteria``. Then, per segmenter (``variance`` and the shared-label methods with the
pipeline's ``[segment]`` options):

- the segmenter's scores against the ground-truth labels (``lfdpipe evaluate segmenters``:
  boundary F at the pipeline's ±0.2 s, V-measure, the number of labels, the FSM states the segment
  stage writes);
- ``fit`` on that segmentation (``[fit] cycles = "labels"``, the default): the spec's states, whether
  it has one cycling (``passes``) state, its learned pass count against the truth (the median of the
  demos' true stroke counts), and the share of demos whose stroke count the spec's
  ``demonstrated.passes`` gets exactly; and where the cycle came from: the shared labels, or
  contact counting (``variance`` has no shared labels; a shared-label segmentation whose labels do
  not recur alike in every demo falls back to it).

Run: ``python -m bench.cycles_bench --out reports/bench/cycles.md`` (``--seeds N``, default 10).
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from bench.common import machine, table, write_report
from bench.segmenters_bench import _cell as _ms, _pipeline, _prepare

REPO = Path(__file__).resolve().parents[1]
METHODS = ("variance", "hmm", "changepoint")


def _fit_one(cfg, method: str, demos, alignment, crit, truth: dict[str, int]) -> dict:
    import logging

    from lfdpipe.fit import _label_cycle, fit_skill
    from lfdpipe.segment import demo_boundaries, segment, segment_from_labels
    from lfdpipe.segmenters.demos import label_demos

    options = dataclasses.replace(cfg.segment, method=method)
    if method == "variance":
        seg = segment(crit, options, alignment)
    else:
        sequences, labelling = label_demos(demos, options)
        seg = segment_from_labels(crit, options, alignment, sequences, labelling.n_states)
    seg = dataclasses.replace(seg, demo_boundaries_s=demo_boundaries(seg, alignment))
    from_labels = _label_cycle(seg, demos, cfg.fit)[1] is not None
    logging.disable(logging.WARNING)
    spec, _ = fit_skill(demos, seg, alignment.aligned, crit, cfg.fit, task="peeling")
    logging.disable(logging.NOTSET)
    cycles = [s for s in spec.states if s.exit.kind == "passes"]
    true = [truth[d] for d in demos.ids]
    out = {"states": len(spec.states), "names": " ".join(s.name for s in spec.states), "cycle": len(cycles) == 1,
           "source": "labels" if from_labels else ("contacts" if cycles else "–"),
           "true_passes": float(np.median(true))}
    if len(cycles) == 1:
        out["passes"] = cycles[0].exit.passes
        out["exact"] = float(np.mean([a == b for a, b in zip(cycles[0].demonstrated.passes, true)]))
    return out


def bench(tmp: Path, seeds: list[int], progress, methods=METHODS) -> dict[str, list[dict]]:
    from lfdpipe.config import load_config
    from lfdpipe.evaluate.labels import true_labels
    from lfdpipe.evaluate.segmenters import compare
    from lfdpipe.io import load_alignment, load_criteria, load_demoset

    runs: dict[str, list[dict]] = {m: [] for m in methods}
    for seed in seeds:
        name = f"peeling_{seed}"
        path = _pipeline(tmp, name, REPO / "pipelines" / "peeling.toml",
                         f"\n[source]\ngenerator = \"synthetic\"\ntask = \"peeling\"\nn = 6\nseed = {seed}\n",
                         raw=tmp / name / "raw")
        _prepare(path, "criteria")
        cfg = load_config(path)
        demos = load_demoset(cfg.pipeline.demos, stage="bench")
        alignment = load_alignment(cfg.pipeline.aligned, cfg.pipeline.alignment_table)
        crit = load_criteria(cfg.pipeline.criteria_table)
        truth = {}
        for d in demos:
            lab = true_labels(d, cfg.evaluate)
            truth[d.demo_id] = int(np.sum((lab[1:] == "stroke") & (lab[:-1] != "stroke")) + (lab[0] == "stroke"))
        scores = {r.method: r for r in compare(cfg, methods)}
        for m in methods:
            r = scores[m]
            row = {"f": r.scores.get("f_measure", float("nan")), "v": r.scores.get("v_measure", float("nan")),
                   "labels": r.n_labels, "seg_states": r.n_states, "error": r.error, "seconds": r.seconds}
            if r.error is None:
                row.update(_fit_one(cfg, m, demos, alignment, crit, truth))
            runs[m].append(row)
        progress(f"seed {seed}")
    return runs


def rows(runs: dict[str, list[dict]]) -> list[list[object]]:
    out = []
    for m, per in runs.items():
        ok = [p for p in per if p["error"] is None]
        if not ok:
            out.append([m, *["–"] * 10, "; ".join(sorted({p["error"] for p in per}))[:60]])
            continue
        with_cycle = [p for p in ok if p.get("cycle")]
        names = statistics.mode([p["names"] for p in ok])
        sources = {s: sum(p["source"] == s for p in ok) for s in ("labels", "contacts")}
        out.append([m, _ms([p["f"] for p in ok]), _ms([p["v"] for p in ok]), _ms([float(p["labels"]) for p in ok], 1),
                    _ms([float(p["seg_states"]) for p in ok], 1), _ms([float(p["states"]) for p in ok], 1),
                    f"{len(with_cycle)}/{len(ok)}", f"{sources['labels']} / {sources['contacts']}",
                    _ms([p["passes"] - p["true_passes"] for p in with_cycle], 2),
                    _ms([p["exact"] for p in with_cycle], 2), f"`{names}`", ""])
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=REPO / "reports" / "bench" / "cycles.md")
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--methods", default=",".join(METHODS), help="comma-separated segmenters (bphmm: about 1 min a seed)")
    args = ap.parse_args(argv)
    seeds = list(range(args.seeds))
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        runs = bench(Path(tmp), seeds, lambda s: print(s, flush=True), tuple(args.methods.split(",")))
    wall = time.perf_counter() - t0
    head = ["segmenter", "boundary F", "V-measure", "labels", "segment states", "spec states", "spec has a cycle",
            "cycle from labels / contacts", "passes − true", "demos' passes exact", "most common spec", "error"]
    text = "\n".join([
        "# Recurring states to FSM cycles (peeling)", "",
        machine(["numpy", "scikit-learn", "hmmlearn", "ruptures"]) + f" Wall time {wall / 60:.1f} min.", "",
        __doc__.split("\n\n", 1)[1].rsplit("\n\nRun:", 1)[0], "",
        f"Seeds {seeds[0]}–{seeds[-1]} ({len(seeds)}), mean ± SD over them; boundary F at ±0.2 s.", "",
        table(head, rows(runs)), ""])
    write_report(args.out, text)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
