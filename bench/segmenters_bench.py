"""Every segmenter on every benchmark data set, in one table: ``reports/bench/segmenters.md``.

Data sets (each made afresh in a temporary folder; the learning stages never read the labels):

- **toy Exp 1, 2, 3**: the primitive-motion benchmark of RoboHow D5.2 chapter 2
  (``pipelines/primitives.toml``, 10 series of 6 PMC instances, seeds 0, 1, 2: mean ± SD over the
  seeds), seen as 7-D poses (``position`` + ``orientation``, as the chapter) and through the
  transform-invariant features (``body_velocity_scaled`` + ``differential``), each with and without
  the invariant regrouping of the segments;
- **kinematic grating** (``pipelines/grating_kinematic.toml``, 6 demos, seeds 0, 1, 2), **MuJoCo
  grating** (``pipelines/grating.toml``, its 18 demos, seed 7) and the **real wiping recordings**
  (``pipelines/wiping.toml`` and ``wiping_tool.toml``, when ``../shared/datasets/wiping`` is there),
  with their pipelines' own ``[segment]`` options; the wiping recordings also with the body-frame
  velocities and the force, regrouped (``regroup_descriptor`` ``"path"``, and ``"path+tool"``: the
  tool is held the same way throughout), over the segmenters' seeds 0–4.

Methods: ``variance`` (where the pipeline has criteria), ``bphmm`` (when installed), ``hmm``,
``changepoint``. Scores as ``lfdpipe evaluate segmenters`` (``lfdpipe/evaluate/segmenters.py``).
Anchors: Table 2.1 of the chapter (its BP-HMM, VAR and Gaussian emissions, on its own toy data) and
the lab's published per-sample clustering F on the wiping data (0.60 IBP-HMM, 0.66 with
transform-invariant clustering; Hamming 0.45–0.47).

Run: ``python -m bench.segmenters_bench --out reports/bench/segmenters.md`` (``--quick``: one seed).
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib.util
import statistics
import tempfile
import time
from pathlib import Path

from bench.common import machine, table, write_report

REPO = Path(__file__).resolve().parents[1]
WIPING = REPO.parent / "shared" / "datasets" / "wiping"
TOY_VIEWS = (("pose", ("position", "orientation"), "none"), ("pose + regroup", ("position", "orientation"), "invariant"),
             ("invariant", ("body_velocity_scaled", "differential"), "none"),
             ("invariant + regroup", ("body_velocity_scaled", "differential"), "invariant"))
# Table 2.1 of the chapter: (P, R, F, homogeneity, completeness, V) of its BP-HMM
PAPER_TOY = {1: {"VAR": (1.0, 1.0, 1.0, 1.0, 0.747, 0.855), "Gau": (1.0, 1.0, 1.0, 1.0, 1.0, 1.0)},
             2: {"VAR": (1.0, 1.0, 1.0, 0.959, 0.619, 0.753), "Gau": (1.0, 1.0, 1.0, 0.959, 0.603, 0.7404)},
             3: {"VAR": (0.928, 0.765, 0.839, 0.609, 0.479, 0.536), "Gau": (0.9, 0.563, 0.692, 0.701, 0.436, 0.538)}}
KEYS = ("f_measure", "v_measure", "clustering_f", "hamming")


def _methods() -> list[str]:
    have_bphmm = importlib.util.find_spec("lfdpipe.segmenters.bphmm") is not None
    return ["variance", *(["bphmm"] if have_bphmm else []), "hmm", "changepoint"]


def _pipeline(tmp: Path, name: str, base: Path, extra: str = "", raw: Path | None = None) -> Path:
    path = tmp / f"{name}.toml"
    lines = ["[pipeline]", f'extends = "{base}"', f'work = "{tmp / name / "work"}"',
             f'processed = "{tmp / name / "processed"}"', f'reports = "{tmp / name / "reports"}"']
    if raw is not None:
        lines.append(f'raw = "{raw}"')
    path.write_text("\n".join(lines) + "\n" + extra)
    return path


def _prepare(path: Path, until: str) -> None:
    from typer.testing import CliRunner

    from lfdpipe.cli import app

    result = CliRunner().invoke(app, ["--quiet", "run", str(path), "--until", until])
    if result.exit_code != 0:
        raise RuntimeError(f"{path}: {result.output.strip().splitlines()[-1:]}")


def _score(path: Path, methods: list[str], features=None, regroup=None, seed=None, **segment) -> dict[str, dict]:
    from lfdpipe.config import load_config
    from lfdpipe.evaluate.segmenters import compare

    cfg = load_config(path)
    seg = cfg.segment
    if features is not None:
        seg = dataclasses.replace(seg, features=features)
    if regroup is not None:
        seg = dataclasses.replace(seg, regroup=regroup)
    if seed is not None:
        seg = dataclasses.replace(seg, seed=seed)
    seg = dataclasses.replace(seg, **segment)
    rows = compare(dataclasses.replace(cfg, segment=seg), methods)
    return {r.method: {**{k: r.scores.get(k, float("nan")) for k in KEYS}, "labels": r.n_labels,
                       "seconds": r.seconds, "error": r.error} for r in rows}


def _cell(values: list[float], digits: int = 3) -> str:
    values = [v for v in values if v == v]
    if not values:
        return "–"
    if len(values) == 1:
        return f"{values[0]:.{digits}f}"
    return f"{statistics.mean(values):.{digits}f} ± {statistics.stdev(values):.{digits}f}"


def _rows(dataset: str, view: str, runs: list[dict[str, dict]]) -> list[list[object]]:
    out = []
    for method in runs[0]:
        per = [r[method] for r in runs]
        errors = {p["error"] for p in per if p["error"]}
        if errors:
            out.append([dataset, view, method, *["–"] * 6, "; ".join(sorted(errors))[:80]])
            continue
        out.append([dataset, view, method, *(_cell([p[k] for p in per]) for k in KEYS),
                    _cell([float(p["labels"]) for p in per], 1), _cell([p["seconds"] for p in per], 1), ""])
    return out


def bench_toy(tmp: Path, seeds: list[int], methods: list[str], progress) -> list[list[object]]:
    rows = []
    toy_methods = [m for m in methods if m != "variance"]  # poses only: no criteria
    for exp in (1, 2, 3):
        runs_by_view: dict[str, list] = {v: [] for v, _, _ in TOY_VIEWS}
        for seed in seeds:
            name = f"toy{exp}_{seed}"
            path = _pipeline(tmp, name, REPO / "pipelines" / "primitives.toml",
                             f"\n[source]\ngenerator = \"primitives\"\nexp = {exp}\nseed = {seed}\n",
                             raw=tmp / name / "raw")
            _prepare(path, "ingest")
            for view, features, regroup in TOY_VIEWS:
                runs_by_view[view].append(_score(path, toy_methods, features, regroup))
                progress(f"toy Exp {exp} seed {seed} {view}")
        for view, _, _ in TOY_VIEWS:
            rows += _rows(f"toy Exp {exp}", view, runs_by_view[view])
    return rows


def bench_tasks(tmp: Path, seeds: list[int], methods: list[str], progress) -> list[list[object]]:
    rows = []
    kin = []
    for seed in seeds:
        path = _pipeline(tmp, f"kin_{seed}", REPO / "pipelines" / "grating_kinematic.toml",
                         f"\n[source]\ngenerator = \"synthetic\"\nn = 6\nseed = {seed}\n", raw=tmp / f"kin_{seed}" / "raw")
        _prepare(path, "criteria")
        kin.append(_score(path, methods))
        progress(f"kinematic grating seed {seed}")
    rows += _rows("kinematic grating", "pipeline", kin)
    path = _pipeline(tmp, "mujoco", REPO / "pipelines" / "grating.toml", raw=tmp / "mujoco" / "raw")
    _prepare(path, "criteria")
    rows += _rows("MuJoCo grating", "pipeline", [_score(path, methods)])
    progress("MuJoCo grating")
    if WIPING.is_dir():
        for name in ("wiping", "wiping_tool"):
            path = _pipeline(tmp, name, REPO / "pipelines" / f"{name}.toml")
            _prepare(path, "criteria")
            rows += _rows(f"real {name.replace('_', ' ')}", "pipeline", [_score(path, methods)])
            progress(name)
        # the view that does best on the real recordings: motion in the tool's frame and force, regrouped
        path = tmp / "wiping.toml"
        shared = [m for m in methods if m != "variance"]
        runs = [_score(path, shared, ("body_velocity", "force"), "invariant", seed) for seed in range(5)]
        rows += _rows("real wiping", "body velocity + force + regroup, segment seeds 0-4", runs)
        # the same, the segments also described by their displacement in the tool's frame (the tool is
        # held the same way throughout: an approach and a retreat are then told apart)
        runs = [_score(path, shared, ("body_velocity", "force"), "invariant", seed, regroup_descriptor="path+tool")
                for seed in range(5)]
        rows += _rows("real wiping", "body velocity + force + regroup (path+tool), segment seeds 0-4", runs)
        progress("wiping, invariant view")
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=REPO / "reports" / "bench" / "segmenters.md")
    ap.add_argument("--quick", action="store_true", help="one seed per data set")
    ap.add_argument("--methods", default=None, help="comma-separated; default: every installed method")
    args = ap.parse_args(argv)
    methods = args.methods.split(",") if args.methods else _methods()
    seeds = [0] if args.quick else [0, 1, 2]
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        toy = bench_toy(tmp, seeds, methods, lambda s: print(s, flush=True))
        tasks = bench_tasks(tmp, seeds, methods, lambda s: print(s, flush=True))
    wall = time.perf_counter() - t0
    head = ["data set", "view", "method", "boundary F", "V-measure", "clustering F", "Hamming", "labels", "time [s]",
            "error"]
    paper = [[f"toy Exp {e}", f"Table 2.1, BP-HMM {k}", "", f"{v[2]:.3f}", f"{v[5]:.3f}", "", "", "", "", ""]
             for e, d in PAPER_TOY.items() for k, v in d.items()]
    text = "\n".join([
        "# Segmenters on every benchmark data set", "",
        machine(["numpy", "scikit-learn", "hmmlearn", "ruptures"]) + f" Wall time {wall / 60:.1f} min.", "",
        __doc__.split("\n\n", 1)[1].rsplit("\n\nRun:", 1)[0], "",
        f"Seeds: {seeds} (toy and kinematic: mean ± SD over them). Boundary F at each pipeline's "
        "`[evaluate] tolerance_s` (1 s); per-sample scores on all samples pooled. `variance` is scored by its "
        "states, the others by their shared labels.", "",
        "## The toy benchmark (Table 2.1)", "",
        table(head, toy + paper), "",
        "## Tasks", "",
        table(head, tasks), "",
        "Anchors on the wiping recordings (the lab's ICSC-HMM work): per-sample clustering F 0.60 (IBP-HMM) to "
        "0.66 (IBP-HMM + transform-invariant clustering), Hamming 0.45–0.47.", "",
        "Targets (issue 14): toy Exp 3 boundary F ≥ 0.95 and V-measure ≥ 0.8; wiping clustering F ≥ 0.9 with a "
        "method that needs no aligned demos.", ""])
    write_report(args.out, text)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
