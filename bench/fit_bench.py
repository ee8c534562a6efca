"""Fit benchmark: `lfdpipe.fit.fit_skill` per state and model, with scikit-learn's EM as the reference.

Data: N synthetic grating demonstrations (``lfdpipe.synthetic.generate(GRATING_TASK, ...)``,
seed 0; N = 6, 18, 36), written as MCAP into a temporary directory with the ``[ingest]`` section of
``pipelines/grating.toml`` and taken through the pipeline as ``tests/test_fit.py`` does:
``ingest_files`` (1 job), ``align_demos``, ``compute_criteria``, ``segment``, ``segments_document``
(default configs). That preparation is timed apart and is not part of any fit number. The fit runs
with the default ``FitConfig`` (seed 0; K = 4 position, 2 orientation, 3 coupling, 3 force, 3 λ;
SEDS on every 5th sample, i.e. 20 Hz).

Protocol: one untimed warm-up ``fit_skill`` on the N = 6 inputs (imports, first calls), then per N
``fit_skill`` is run once and repeated (≤ 3 runs) while the runs' sum stays under ``BUDGET_S``.
The measured configuration has OpenBLAS limited to one thread (``threadpool_limits(1)`` around the
call), the way ``lfdpipe.models.gmr.fit_gmm`` already runs scikit-learn's EM: with its default two
threads, SEDS's objective (many small numpy matrix products) gains nothing and slows down many-fold
whenever another process is busy on this 2-core machine, so the per-model numbers would measure the
neighbours. ``SEDS.fit`` now runs its optimisation under ``threadpool_limits(1)`` itself, a change this
benchmark led to; the call with OpenBLAS left at its default (what ``lfdpipe fit`` runs) is timed as well, whole call
only, by the same repeat rule; both give the identical spec (checked). Whole-call times: best (min)
and median wall clock; per-model times: the minimum over the runs of each ``FitReport.seconds``
entry. Wall and CPU time (``time.process_time``, all threads) are both recorded, and so is the CPU
time the *other* processes on the machine used during each run (``/proc/stat`` busy time minus
ours), since the machine is shared. The benchmark wraps ``lfdpipe.fit._motion`` and
``lfdpipe.fit.GMRProfile`` to keep each model's inputs and the fitted CDS (for sample counts,
L-BFGS iterations and the reference); the wrappers only store references.

Reference: scikit-learn ``GaussianMixture`` (full covariance), run in the same process on the
samples the models were fitted on. Per CDS leg: the (x, ẋ) samples SEDS fits (every 5th sample
of each demo, velocities by ``np.gradient``), same K and ``random_state``, with the settings of
SEDS's own initial EM (columns standardised, ``reg_covar = 2e-4``, ``max_iter = 500``,
``tol = 1e-4``, single-threaded as ``lfdpipe.models.gmr.fit_gmm`` runs it). This is exactly the
EM that SEDS starts from; SEDS then adds a constrained L-BFGS optimisation, and a CDS has two more
fits (the coupling GMM on (γ, r) and the orientation SEDS on (r, ṙ)), so a second reference sums
the three EMs a CDS runs. Neither reference does what SEDS is for (stability constraints); the
ratio says what that costs over plain EM. Per GMR profile: ``GaussianMixture`` on the same joint
(x, y) samples (after ``GMRProfile``'s stride to ≤ 4000 samples, same K, ``reg_covar = 1e-3``)
beside ``GMRProfile.fit`` on the same inputs, best of 3 each.

Peak memory: the kernel's resident high-water mark (``VmHWM``, /proc/self/status), reset just
before the first measured ``fit_skill`` of each N (``malloc_trim``, then ``5`` into
/proc/self/clear_refs, via ``bench.extraction_bench.PeakMemory``), minus the resident size at
that moment: what the call adds to the process, all allocators included (numpy, OpenBLAS, the
L-BFGS Fortran code). At N = 6, one more call under ``tracemalloc`` gives the Python/numpy-level
peak for comparison (untimed).

Run: ``python -m bench.fit_bench --out reports/bench/fit.md`` (≈ 3–4 min on 2 idle cores; the
default-thread runs take much longer on a busy machine); ``--quick`` runs N = 6 only, without the
references (< 1 min).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

import numpy as np

from bench.common import busy_cpu_s as _busy_s

REPO = Path(__file__).resolve().parents[1]
BUDGET_S = 20.0          # repeat fit_skill while the runs' sum stays under this (at most MAX_RUNS)
MAX_RUNS = 3
REF_REPEAT = 3           # best of 3 for every reference / GMRProfile fit
SEDS_EM_REG = 2e-4       # SEDS's initial EM: fit_gmm(..., reg_covar=2 * reg_covar), reg_covar = 1e-4
COUPLING_REG = 1e-4      # CDS's coupling GMM: fit_gmm(..., reg_covar=reg_covar)
PROFILE_REG = 1e-3       # GMRProfile's default
MIB = 2.0 ** 20


# ----------------------------------------------------------------------------------- inputs

def write_pipeline(folder: Path) -> Path:
    """A pipeline file in ``folder`` with the [ingest] section of pipelines/grating.toml."""
    ingest = (REPO / "pipelines" / "grating.toml").read_text().split("[ingest]", 1)[1]
    from bench.common import write_pipeline_file

    return write_pipeline_file(folder, "grating", "[ingest]" + ingest)


def build_inputs(folder: Path, n: int, seed: int) -> dict:
    """Ingested demos, segments document, aligned demos, criteria of N synthetic grating demos."""
    from lfdpipe.align import align_demos
    from lfdpipe.config import load_config
    from lfdpipe.criteria import compute_criteria
    from lfdpipe.ingest import discover, ingest_files
    from lfdpipe.io import load_demoset, segmentation_from_document
    from lfdpipe.segment import demo_boundaries, segment, segments_document
    from lfdpipe.synthetic import GRATING_TASK, generate

    start = time.perf_counter()
    cfg = load_config(write_pipeline(folder))
    generate(GRATING_TASK, cfg.ingest, n=n, seed=seed, out_dir=cfg.pipeline.raw)
    result = ingest_files(discover([cfg.pipeline.raw]), cfg.ingest, cfg.pipeline.demos, jobs=1)
    if result.n_rejected:
        raise RuntimeError(f"N = {n}: ingest rejected {result.n_rejected} synthetic demos")
    demos = load_demoset(cfg.pipeline.demos)
    alignment = align_demos(demos, cfg.align)
    crit = compute_criteria(alignment.aligned, cfg.criteria)
    seg = segment(crit, cfg.segment, alignment)
    doc = segmentation_from_document(json.loads(json.dumps(segments_document(seg, demo_boundaries(seg, alignment),
                                                                             provenance={}))))
    return {"cfg": cfg, "demos": demos, "doc": doc, "aligned": alignment.aligned, "crit": crit,
            "prepare_s": time.perf_counter() - start}


# ----------------------------------------------------------------------------------- recording

class Recorder:
    """Wraps ``lfdpipe.fit._motion`` and ``lfdpipe.fit.GMRProfile`` to keep each model's inputs."""

    def __init__(self):
        import lfdpipe.fit as fit_mod
        from lfdpipe.models.profile import GMRProfile

        self.motion: list[dict] = []
        self.profiles: list[dict] = []
        self._fit_mod, self._orig_motion, self._orig_profile = fit_mod, fit_mod._motion, fit_mod.GMRProfile
        recorder = self

        def motion(positions, quats, attractor, rate_hz, options):
            cds = recorder._orig_motion(positions, quats, attractor, rate_hz, options)
            recorder.motion.append({"positions": positions, "quats": quats, "rate_hz": rate_hz, "cds": cds})
            return cds

        class RecordedProfile(GMRProfile):
            def fit(self, X, y):
                out = super().fit(X, y)
                recorder.profiles.append({"X": X, "y": y, "model": out})
                return out

        fit_mod._motion, fit_mod.GMRProfile = motion, RecordedProfile

    def reset(self):
        self.motion, self.profiles = [], []

    def close(self):
        self._fit_mod._motion, self._fit_mod.GMRProfile = self._orig_motion, self._orig_profile


def run_fit(inputs: dict, recorder: Recorder, one_thread: bool) -> dict:
    """One timed ``fit_skill`` call: wall, CPU, others' CPU, the report and the recorded models."""
    from contextlib import nullcontext

    from threadpoolctl import threadpool_limits

    from lfdpipe.fit import fit_skill

    recorder.reset()
    with threadpool_limits(1) if one_thread else nullcontext():
        busy0, cpu0, wall0 = _busy_s(), time.process_time(), time.perf_counter()
        spec, report = fit_skill(inputs["demos"], inputs["doc"], inputs["aligned"], inputs["crit"],
                                 inputs["cfg"].fit)
        wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
        others = max(0.0, _busy_s() - busy0 - cpu)
    return {"wall": wall, "cpu": cpu, "others_cpu": others, "seconds": dict(report.seconds),
            "motion": recorder.motion, "profiles": recorder.profiles, "spec": json.dumps(spec.to_dict())}


def repeat_fit(inputs: dict, recorder: Recorder, one_thread: bool, memory: bool = False) -> tuple[list, float]:
    """fit_skill runs per the protocol; with ``memory`` the first runs under PeakMemory."""
    from bench.extraction_bench import PeakMemory

    if memory:
        with PeakMemory() as mem:
            runs = [run_fit(inputs, recorder, one_thread)]
    else:
        runs = [run_fit(inputs, recorder, one_thread)]
    while len(runs) < MAX_RUNS and sum(r["wall"] for r in runs) < BUDGET_S:
        runs.append(run_fit(inputs, recorder, one_thread))
    return runs, (mem.peak if memory else float("nan"))


def measure_fit(inputs: dict, recorder: Recorder) -> dict:
    """The one-thread runs (per-model numbers, memory) and the default-thread runs (whole call)."""
    from threadpoolctl import threadpool_info

    runs, peak = repeat_fit(inputs, recorder, one_thread=True, memory=True)
    best = min(runs, key=lambda r: r["wall"])
    labels = list(runs[0]["seconds"])
    per_model = {k: min(r["seconds"][k] for r in runs) for k in labels}
    motion_labels = [k for k in labels if k.endswith(" motion")]
    profile_labels = [k for k in labels if not k.endswith(" motion")]
    assert len(motion_labels) == len(best["motion"]) and len(profile_labels) == len(best["profiles"])
    # per leg, the fastest CDS.fit over the runs (the runs fit identical models; only times differ)
    cds_s = {k: min(r["motion"][i]["cds"].fit_time_ for r in runs) for i, k in enumerate(motion_labels)}
    out = {"runs": runs, "best": best, "peak": peak, "per_model": per_model, "cds_s": cds_s,
           "motion": dict(zip(motion_labels, best["motion"])),
           "profiles": dict(zip(profile_labels, best["profiles"]))}
    default_runs, _ = repeat_fit(inputs, recorder, one_thread=False)
    out["same_spec"] = all(r["spec"] == runs[0]["spec"] for r in runs + default_runs)
    out["default_threads"] = max((p.get("num_threads", 1) for p in threadpool_info() if p.get("user_api") == "blas"),
                                 default=1)
    for r in runs + default_runs:
        del r["spec"], r["motion"], r["profiles"]
    out["default_runs"] = default_runs
    return out


# ----------------------------------------------------------------------------------- references

def _standardise(J: np.ndarray) -> np.ndarray:
    scale = J.std(axis=0)
    scale[scale <= 0] = 1.0
    return (J - J.mean(axis=0)) / scale


def _em(J: np.ndarray, k: int, reg: float, seed: int) -> dict:
    """Best-of-REF_REPEAT seconds of scikit-learn GaussianMixture.fit on standardised J."""
    from sklearn.mixture import GaussianMixture
    from threadpoolctl import threadpool_limits

    Z = _standardise(np.asarray(J, dtype=float))
    times = []
    with threadpool_limits(1):
        for _ in range(REF_REPEAT):
            gm = GaussianMixture(n_components=k, covariance_type="full", reg_covar=reg, max_iter=500,
                                 tol=1e-4, random_state=seed)
            start = time.perf_counter()
            gm.fit(Z)
            times.append(time.perf_counter() - start)
    return {"s": min(times), "n_iter": int(gm.n_iter_), "converged": bool(gm.converged_), "samples": Z.shape[0]}


def leg_reference(rec: dict, options) -> dict:
    """The three EMs of one CDS leg on the samples the CDS was fitted on."""
    cds, dt = rec["cds"], 1.0 / rec["rate_hz"]
    step = max(int(cds.subsample), 1)
    xs = [np.asarray(x, dtype=float) for x in rec["positions"]]
    rs = [cds.to_r(q) for q in rec["quats"]]
    stack = lambda cols: np.vstack([np.column_stack(c)[::step] for c in cols])
    J_pos = stack([(x, np.gradient(x, dt, axis=0)) for x in xs])
    J_cpl = stack([(np.linalg.norm(x - cds.attractor_, axis=1), r) for x, r in zip(xs, rs)])
    J_ori = stack([(r, np.gradient(r, dt, axis=0)) for r in rs])
    pos = _em(J_pos, options.motion_components, SEDS_EM_REG, options.seed)
    cpl = _em(J_cpl, options.coupling_components, COUPLING_REG, options.seed)
    ori = _em(J_ori, options.orientation_components, SEDS_EM_REG, options.seed)
    return {"pos": pos, "coupling": cpl, "ori": ori, "samples": J_pos.shape[0],
            "seds_pos_s": cds.position_.fit_time_, "seds_ori_s": cds.orientation_.fit_time_,
            "lbfgs": (cds.position_.n_iter_, cds.orientation_.n_iter_), "max_iter": int(cds.max_iter)}


def profile_reference(rec: dict, options) -> dict:
    """GMRProfile.fit vs GaussianMixture on the same joint samples, best of REF_REPEAT each."""
    from lfdpipe.models.profile import GMRProfile

    model, X = rec["model"], np.asarray(rec["X"], dtype=float)
    y = np.asarray(rec["y"], dtype=float)
    y = y[:, None] if y.ndim == 1 else y
    stride = max(1, int(np.ceil(X.shape[0] / model.max_samples)))
    J = np.hstack([X, y])[::stride]
    k = len(model.priors_)
    times = []
    for _ in range(REF_REPEAT):
        start = time.perf_counter()
        GMRProfile(model.n_components, random_state=options.seed).fit(X, y)
        times.append(time.perf_counter() - start)
    return {"ours": min(times), "ref": _em(J, k, PROFILE_REG, options.seed), "k": k, "samples": J.shape[0],
            "total": X.shape[0], "dims": J.shape[1]}


def traced_peak(inputs: dict) -> float:
    """tracemalloc peak (bytes) of one fit_skill call (untimed)."""
    from threadpoolctl import threadpool_limits

    from lfdpipe.fit import fit_skill

    tracemalloc.start()
    tracemalloc.reset_peak()
    base = tracemalloc.get_traced_memory()[0]
    with threadpool_limits(1):
        fit_skill(inputs["demos"], inputs["doc"], inputs["aligned"], inputs["crit"], inputs["cfg"].fit)
    peak = tracemalloc.get_traced_memory()[1] - base
    tracemalloc.stop()
    return peak


# ----------------------------------------------------------------------------------- report

def rng_txt(xs, fmt: str = "{:.0f}") -> str:
    """"a–b" of a list of numbers, or "a" if both ends print the same."""
    lo, hi = fmt.format(min(xs)), fmt.format(max(xs))
    return lo if lo == hi else f"{lo}–{hi}"


def _model_name(label: str) -> tuple[str, str]:
    """(state, model) columns of a FitReport label."""
    words = label.split()
    state = words[1]
    if label.endswith(" motion"):
        return state, f"{words[2]} leg: CDS (position + orientation SEDS, coupling GMM)"
    if words[2] == "force":
        return state, f"force {words[3]}: GMR profile F(x)"
    return state, "stiffness: GMR profile λ(x)"


def build_report(cases: list[dict], args, extras: dict, total_s: float) -> str:
    from bench.common import machine, table

    ns = [c["N"] for c in cases]
    secs = lambda x: f"{x:.3f}" if x < 1 else f"{x:.2f}" if x < 10 else f"{x:.1f}"
    labels = list(dict.fromkeys(k for c in cases for k in c["fit"]["per_model"]))

    def samples(c: dict, label: str) -> str:
        fit = c["fit"]
        if label in fit["motion"]:
            rec = fit["motion"][label]
            step = max(int(rec["cds"].subsample), 1)
            used = sum(len(p[::step]) for p in rec["positions"])
            return f"{used:,} ({len(rec['positions'])} pieces)"
        rec = fit["profiles"][label]
        n = np.asarray(rec["X"]).shape[0]
        stride = max(1, int(np.ceil(n / rec["model"].max_samples)))
        return f"{len(range(0, n, stride)):,}" + (f" of {n:,}" if stride > 1 else "")

    rows = []
    for label in labels:
        state, model = _model_name(label)
        row = [state, model]
        for c in cases:
            pm = c["fit"]["per_model"]
            row += [samples(c, label), secs(pm[label])] if label in pm else ["—", "—"]
        rows.append(row)
    total_row, call_row = ["", "**sum of the models**"], ["", "**`fit_skill`, best run (median)**"]
    for c in cases:
        median = statistics.median(r["wall"] for r in c["fit"]["runs"])
        total_row += ["", f"**{secs(sum(c['fit']['per_model'].values()))}**"]
        call_row += ["", f"**{secs(c['fit']['best']['wall'])}** ({secs(median)})"]
    rows += [total_row, call_row]
    header = ["state", "model"] + [h for n in ns for h in (f"N = {n}: samples", f"N = {n}: s")]
    t_models = table(header, rows)

    run_rows = []
    for c in cases:
        fit = c["fit"]
        lengths = [d.n_steps for d in c["inputs"]["demos"]]
        others = lambda runs: f"{max(r['others_cpu'] / r['wall'] for r in runs):.2f}"
        walls = lambda runs: " / ".join(secs(r["wall"]) for r in runs)
        dbest = min(fit["default_runs"], key=lambda r: r["wall"])
        run_rows.append([c["N"], f"{sum(lengths):,}", f"{statistics.mean(lengths) / c['rate']:.1f}",
                         secs(c["inputs"]["prepare_s"]), walls(fit["runs"]), secs(fit["best"]["cpu"]),
                         others(fit["runs"]), f"{fit['peak'] / MIB:,.0f}", walls(fit["default_runs"]),
                         secs(dbest["cpu"]), others(fit["default_runs"]),
                         f"{dbest['wall'] / fit['best']['wall']:.1f}×"])
    threads = cases[0]["fit"]["default_threads"]
    t_runs = table(["N", "samples (100 Hz)", "mean demo (s)", "preparation (s)",
                    "1 thread: wall per run (s)", "CPU, best run (s)", "others (cores)", "peak memory (MiB)",
                    f"default ({threads} threads): wall per run (s)", "CPU, best run (s)", "others (cores)",
                    "default / 1 thread (best runs)"], run_rows)
    same = all(c["fit"]["same_spec"] for c in cases)
    d_ratio = [min(r["wall"] for r in c["fit"]["default_runs"]) / c["fit"]["best"]["wall"] for c in cases]
    d_others = [max(r["others_cpu"] / r["wall"] for r in c["fit"]["default_runs"]) for c in cases]

    parts = [
        "# Fit benchmark (`fit_skill`)",
        machine(["numpy", "scipy", "scikit-learn"]),
        (f"Synthetic grating demonstrations (`lfdpipe.synthetic`, seed {args.seed}), ingested, aligned, "
         f"segmented and fitted with the default configs (fit seed 0; K = 4 position, 2 orientation, "
         f"3 coupling, 3 force, 3 λ; SEDS and the coupling on every 5th sample, 20 Hz). Every N gives the "
         f"same 3 states: reach (grater frame), passes (grater frame, stroke and return legs, force on z), "
         f"reach (bowl frame). Preparation (generate, ingest, align, criteria, segment) is not part of any fit "
         f"time. One untimed warm-up fit precedes the measurements; `fit_skill` is then run once per N and "
         f"repeated (≤ {MAX_RUNS} runs) while the runs' sum stays under {BUDGET_S:.0f} s.\n\n"
         f"**Threads.** The per-model numbers, the memory and the references are measured with OpenBLAS limited "
         f"to one thread (`threadpool_limits(1)` around `fit_skill`; scikit-learn's EM inside `fit_gmm` already "
         f"runs so, and so does the reference). Outside `SEDS.fit`, whose optimisation runs on one thread since "
         f"this benchmark measured the cost of two, `lfdpipe fit` leaves OpenBLAS at its default "
         f"{threads} threads; that configuration is timed too (whole call, second table) and gives "
         f"{'the identical spec' if same else 'a DIFFERENT spec (a bug to look at)'}, in "
         f"{rng_txt(d_ratio, '{:.1f}')}× the one-thread wall time in this run. Why not measure it per model: "
         f"on 2 cores the second thread buys nothing (on a quiet machine, N = 6: 3.0 s wall and 5.9 s CPU "
         f"with two threads, 2.9 s and 2.9 s with one) and, whenever another process holds a core, OpenBLAS's two threads wait on each other at "
         f"every one of SEDS's small matrix products; while this benchmark was written (2026-12-13, a test "
         f"suite running on both cores) N = 6 took 27–32 s with the default threads against 3.0–3.3 s with "
         f"one, the same spec. Per-model numbers with two threads would measure the neighbours.\n\n"
         f"Per-model times are `FitReport.seconds`, the minimum over the one-thread runs; a CDS entry includes "
         f"choosing the orientation frame and building the spec's motion (≈ ms). Samples: what each model was "
         f"fitted on — for a CDS the (x, ẋ) samples of its position SEDS (the orientation SEDS and coupling "
         f"use the same count), over the demos' pieces of that leg; for a GMR profile the samples after its "
         f"stride to ≤ 4,000, of the total."),
        "## Fit time per state and model (one BLAS thread)",
        t_models,
        "## Runs, CPU, memory, and the default threads",
        t_runs,
        ("\"Others\": CPU time the rest of the machine used during the run (/proc/stat busy time minus this "
         "process), in cores, worst run; on 2 cores a one-thread fit competes only with more than ≈ 1 core of "
         "others, the default two threads with any. CPU above "
         "wall means OpenBLAS's second thread was running (it busy-waits between the many small matrix "
         "products of SEDS's objective). Peak memory: the kernel's resident high-water mark (`VmHWM`) over the "
         "first one-thread call of each N, reset just before it (`malloc_trim`, `/proc/self/clear_refs`), minus "
         "the resident size then — what the call adds to a process that already holds its inputs, all "
         "allocators included."),
    ]
    if "tracemalloc" in extras:
        parts.append(f"Cross-check at N = {ns[0]}: the `tracemalloc` peak of one more (untimed) call is "
                     f"{extras['tracemalloc'] / MIB:,.1f} MiB (Python and numpy allocations only), against "
                     f"{cases[0]['fit']['peak'] / MIB:,.0f} MiB resident (the resident figure misses memory the "
                     f"allocator reuses from pages the process already holds, so it can come out lower).")
    if max(d_ratio) > 1.3:
        parts.append(
            f"In this run the default threads cost {rng_txt(d_ratio, '{:.1f}')}× the wall time of one thread for "
            f"the same spec, with other processes using {rng_txt(d_others, '{:.1f}')} cores meanwhile. "
            f"`SEDS.fit` runs its optimisation under `threadpool_limits(1)` for this reason; what remains is "
            f"outside it.")

    if cases and "refs" in cases[0]:
        leg_rows, prof_rows = [], []
        leg_ratio, leg_ratio3, prof_ratio = [], [], []
        for c in cases:
            for label, ref in c["refs"]["legs"].items():
                cds_s = c["fit"]["cds_s"][label]
                em3 = ref["pos"]["s"] + ref["coupling"]["s"] + ref["ori"]["s"]
                leg_ratio.append(cds_s / ref["pos"]["s"])
                leg_ratio3.append(cds_s / em3)
                leg_rows.append([c["N"], label.replace(" motion", ""), f"{ref['samples']:,}", secs(cds_s),
                                 f"{secs(ref['seds_pos_s'])} / {secs(ref['seds_ori_s'])}",
                                 f"{ref['lbfgs'][0]} / {ref['lbfgs'][1]}",
                                 secs(ref["pos"]["s"]), ref["pos"]["n_iter"], f"{cds_s / ref['pos']['s']:.0f}×",
                                 secs(em3), f"{cds_s / em3:.0f}×"])
            for label, ref in c["refs"]["profiles"].items():
                prof_ratio.append(ref["ours"] / ref["ref"]["s"])
                prof_rows.append([c["N"], label, f"{ref['samples']:,}", ref["dims"], ref["k"], secs(ref["ours"]),
                                  secs(ref["ref"]["s"]), ref["ref"]["n_iter"],
                                  f"{ref['ours'] / ref['ref']['s']:.2f}×"])
        parts += [
            "## Reference: scikit-learn `GaussianMixture` on the same samples",
            ("Per leg, `GaussianMixture(K, covariance_type=\"full\", random_state=0)` with the settings of SEDS's "
             "own initial EM (columns standardised, `reg_covar = 2e-4`, `max_iter = 500`, `tol = 1e-4`, one "
             "thread) on the leg's (x, ẋ) samples — the EM that SEDS starts from, best of "
             f"{REF_REPEAT}. SEDS then runs a constrained L-BFGS optimisation of all the mixture's parameters "
             "(A_k with negative definite symmetric part, b_k = −A_k x*) from that EM solution, and a CDS fits "
             "two more models: the coupling GMM on (γ, r) (K = 3, plain EM) and the orientation SEDS on (r, ṙ) "
             "(K = 2, EM + L-BFGS). \"3 EMs\" sums the three plain EMs of a CDS on its own samples. The "
             "reference therefore measures the library EM only: it yields no stable dynamical system, and the "
             "ratio is the cost of the stability-constrained optimisation on top of it, not a like-for-like "
             "speed comparison. CDS fit: `CDS.fit_time_`, fastest over the runs; \"SEDS pos / ori\": its two "
             "SEDS fits (`fit_time_`, EM included) in the best run."),
            table(["N", "leg", "(x, ẋ) samples", "CDS fit (s)", "SEDS pos / ori (s)", "L-BFGS iterations pos / ori",
                   "GM on (x, ẋ) (s)", "EM iterations", "CDS / GM", "3 EMs (s)", "CDS / 3 EMs"], leg_rows),
            ("Per GMR profile: `GMRProfile.fit` on the inputs `fit_skill` gave it, and `GaussianMixture` (same K, "
             "`reg_covar = 1e-3`, standardised, one thread) on the same joint samples after the profile's stride, "
             "best of 3 each. Here the reference is the same algorithm: the ratio is `GMRProfile`'s own overhead "
             "(stacking, striding, standardising, sorting the components)."),
            table(["N", "model", "joint samples", "dims", "K", "GMRProfile.fit (s)", "GaussianMixture (s)",
                   "EM iterations", "ours / reference"], prof_rows),
        ]
        extras["ratios"] = (leg_ratio, leg_ratio3, prof_ratio)

    # summary
    motion_share = [sum(v for k, v in c["fit"]["per_model"].items() if k.endswith(" motion"))
                    / sum(c["fit"]["per_model"].values()) for c in cases]
    rng = rng_txt
    times = ", ".join(f"{secs(c['fit']['best']['wall'])} s" for c in cases)
    summary = (f"`fit_skill` takes {times} for "
               f"N = {', '.join(str(n) for n in ns)} (best run); the motion models (CDS) are "
               f"{rng([100 * s for s in motion_share])} % of it, the GMR profiles the rest. ")
    if "ratios" in extras:
        leg_ratio, leg_ratio3, prof_ratio = extras["ratios"]
        summary += (f"A CDS leg costs {rng(leg_ratio)}× the plain scikit-learn EM on its (x, ẋ) samples and "
                    f"{rng(leg_ratio3)}× the three EMs a CDS runs, i.e. {rng([100 * (1 - 1 / r) for r in leg_ratio3])} "
                    f"% of a leg's time is what SEDS adds to EM (the constrained L-BFGS, and the stability "
                    f"checks); the GMR profiles are plain EM and run at {rng(prof_ratio, '{:.2f}')}× the "
                    f"reference. ")
    if "ratios" in extras:
        legs = [ref for c in cases for ref in c["refs"]["legs"].values()]
        capped = [sum(ref["lbfgs"][j] >= ref["max_iter"] for ref in legs) for j in (0, 1)]
        summary += (f"The position SEDS stopped at the L-BFGS iteration cap (`max_iter` = {legs[0]['max_iter']}) "
                    f"in {capped[0]} of {len(legs)} legs, the orientation SEDS in {capped[1]}"
                    + (": a leg's time is set by that cap times the cost of an iteration (which grows with the "
                       "samples), not by convergence. " if capped[0] == len(legs) else ". "))
    d_best = [min(r["wall"] for r in c["fit"]["default_runs"]) for c in cases]
    summary += (f"With OpenBLAS's default threads outside `SEDS.fit` (as `lfdpipe fit` runs) the call took "
                f"{', '.join(f'{secs(x)} s' for x in d_best)} ({rng_txt(d_ratio, '{:.1f}')}× one thread). ")
    summary += (f"Peak memory: {rng([c['fit']['peak'] / MIB for c in cases])} MiB added per call"
                + (f" (N = {ns[0]}–{ns[-1]})." if len(ns) > 1 else "."))
    noise = max(r["others_cpu"] / r["wall"] for c in cases for r in c["fit"]["runs"])
    spread = max(max(r["wall"] for r in c["fit"]["runs"]) / c["fit"]["best"]["wall"] - 1 for c in cases)
    if noise > 0.2:
        summary += (f" The machine was shared: other processes used up to {noise:.1f} cores of the 2 during the "
                    f"one-thread runs, whose repeats agree within {100 * spread:.0f} %"
                    + ("; read differences under ≈ 1.5× as level." if spread > 0.15 else "."))
    parts += ["## Summary", summary,
              (f"Run time: `python -m bench.fit_bench{' --quick' if args.quick else ''}` took "
               f"{total_s / 60:.1f} min, preparation included.")]
    return "\n\n".join(parts) + "\n"


# ----------------------------------------------------------------------------------- main

def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="reports/bench/fit.md")
    parser.add_argument("--seed", type=int, default=0, help="seed of the synthetic demonstrations")
    parser.add_argument("--ns", type=int, nargs="+", default=None, help="demo counts (default 6 18 36)")
    parser.add_argument("--quick", action="store_true", help="N = 6 only, no references (smoke test)")
    args = parser.parse_args()
    # imports before any measurement (fit_gmm and SEDS import these lazily)
    import scipy.optimize  # noqa: F401
    import sklearn.mixture  # noqa: F401
    import threadpoolctl  # noqa: F401

    import lfdpipe.models.cds  # noqa: F401
    from bench.common import write_report

    ns = args.ns or ([6] if args.quick else [6, 18, 36])
    start = time.perf_counter()
    recorder = Recorder()
    cases, extras = [], {}
    try:
        with tempfile.TemporaryDirectory(prefix="lfdpipe_fit_bench_") as tmp:
            for i, n in enumerate(ns):
                print(f"fit bench: N = {n}: preparing inputs", file=sys.stderr, flush=True)
                folder = Path(tmp) / f"n{n}"
                folder.mkdir()
                inputs = build_inputs(folder, n, args.seed)
                if i == 0:
                    print("fit bench: warm-up fit", file=sys.stderr, flush=True)
                    run_fit(inputs, recorder, one_thread=True)
                print(f"fit bench: N = {n}: fit_skill", file=sys.stderr, flush=True)
                case = {"N": n, "inputs": inputs, "rate": inputs["demos"].rate_hz, "fit": measure_fit(inputs, recorder)}
                if not args.quick:
                    print(f"fit bench: N = {n}: references", file=sys.stderr, flush=True)
                    opts = inputs["cfg"].fit
                    case["refs"] = {"legs": {k: leg_reference(r, opts) for k, r in case["fit"]["motion"].items()},
                                    "profiles": {k: profile_reference(r, opts)
                                                 for k, r in case["fit"]["profiles"].items()}}
                    if i == 0:
                        print("fit bench: tracemalloc", file=sys.stderr, flush=True)
                        extras["tracemalloc"] = traced_peak(inputs)
                cases.append(case)
    finally:
        recorder.close()
    write_report(args.out, build_report(cases, args, extras, time.perf_counter() - start))


if __name__ == "__main__":
    main()
