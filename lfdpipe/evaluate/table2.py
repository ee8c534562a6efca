"""The paper's Table II in the simulated world (``lfdpipe evaluate table2``; Pais et al. 2015, sec. IV-D).

Protocol
--------
A **trial** takes a fresh vegetable, drawn as the teacher's demonstrations draw one
(:func:`lfdpipe.sim.variability.draw_setup`: type, length, radius and a layout of grater and bowl),
and a new teacher demonstration ``D_i`` of ``demo_passes`` passes on it (the ``gcp`` row: the
teacher guides the arm, :mod:`lfdpipe.sim.teacher`), recorded as MCAP with the pipeline's rig and
ingested (:func:`lfdpipe.ingest.ingest_file`) as any recording is. Then the **rounds**, in the
schedule's modes, all on the same vegetable in ``D_i``'s setup, each starting with the vegetable
as the previous one left it (its scenario is ``D_i``'s with the current length,
:func:`lfdpipe.sim.scene.grated`):

- ``pos`` / ``imp``: ``D_i``'s ingested flange trajectory replayed by a stiff / a compliant
  Cartesian impedance (:mod:`lfdpipe.replay.baselines`), compensated for how much shorter the
  vegetable is than ``D_i``'s was at the same moment of the recording (``demo_length0_m``: it has
  lost ``D_i``'s and the earlier rounds' length before the round begins, and loses more during it);
- ``amp``: the learned spec (:func:`lfdpipe.replay.run.run_amp`) with the tool centre point of the
  vegetable as it is mounted at the round's start (:func:`lfdpipe.replay.run.mounted_tcp`), its
  repeated-pass state set to ``amp_passes`` passes.

The paper's schedule (:data:`lfdpipe.config.TABLE2_PAPER_TRIALS`): trials 1-5 ``pos`` then ``imp``
four times; trial 6 ``amp`` four times. A round runs only on a vegetable at least ``min_length_m``
long; the trial's later rounds are then not run (the paper's trials 2 and 3 end after R3).

Columns (the paper's)
---------------------
Per row (``D_i`` and every round): ``Δw`` the grams grated in it (the process model's, never a
broken-off piece), ``SP`` its successful passes (:class:`lfdpipe.sim.process.PassDetector`, the
definition the teacher is judged by) and ``SP_ratio = SP / passes performed``, where the passes
performed are the passes the row was to make (``demo_passes`` for ``D_i``, ``pos`` and ``imp``:
the strokes of the replayed recording; ``amp_passes`` for ``amp``), or the passes detected if
more. Per trial (on the ``D_i`` row): ``w_init`` / ``h_init`` the fresh vegetable's mass and
length, ``w_fin`` / ``h_fin`` after the last round, ``w_ratio = Σ Δw / w_init`` (``D_i`` and every
round: the grated weight only, so a broken-off piece lowers ``w_fin`` but not ``Σ Δw``) and
``h_ratio = (h_init − h_fin) / h_init``.

Summary
-------
Per mode (``gcp`` is the demonstrations): mean and SD over a repeat's rows of ``SP_ratio`` and of
``Δw`` (grams per round), as the paper's text gives them; then mean ± SD of those means across
``repeats`` independent repeats of the whole protocol. Unsuccessful passes per mode by the
categories of the paper's Fig. 12, plus the passes to be performed that the process model never
saw (no pass detected).

Seeds: repeat ``k``, trial ``i`` draws everything from ``SeedSequence(seed, spawn_key=(k, i))``,
i.e. child ``i`` of child ``k`` of ``SeedSequence(seed)`` (``spawn``), so a repeat's results do not
depend on how many repeats or workers there are.

:func:`run_trial` is a pure top-level function of a picklable :class:`TrialPlan`: the trials of
all repeats run in a ``concurrent.futures`` executor (processes, ``jobs``), or any executor given
(e.g. a Dask cluster's, ``--scheduler``: :mod:`lfdpipe.cluster`). Every trial's record is stored as
it ends (``<work>/table2/trials/``, with :func:`trial_identity`) and reused by a later run of
exactly the same plan (:mod:`lfdpipe.sweep`), so a stopped protocol resumes. Units: grams, centimetres and percent in the table (the paper's), metres
and seconds elsewhere.
"""

from __future__ import annotations

import logging
import tempfile
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Iterable, Sequence

import numpy as np

from lfdpipe.io import shown_path

log = logging.getLogger(__name__)

TABLE2_SCHEMA = "lfdpipe.table2/1"
#: The modes of the rows, in the order the reports list them; ``gcp`` is the teacher's demonstrations.
ROW_MODES = ("gcp", "pos", "imp", "amp")
#: Unsuccessful passes by the categories of the paper's Fig. 12 (the replay reports' ``failure``),
#: then the passes to be performed that the process model never detected.
NOT_DETECTED = "no pass detected"
FAILURE_COLUMNS = ("missed the target", "incomplete slicing", "excessive force", "vegetable bent or broken",
                   NOT_DETECTED)
#: Teacher demonstrations tried per trial (a new draw each) before the trial fails.
DEMO_ATTEMPTS = 3

# The paper's Table II as printed: per trial w_init [g], Δw of D_i [g], w_fin [g], w_ratio [%],
# h_init [cm], h_fin [cm], h_ratio [%], then the rounds (mode, Δw [g], SP) in order. Every D_i made
# 5 passes with SP 5, and SP_ratio = SP / 5.
PAPER_PASSES = 5
PAPER_TRIALS: tuple[dict[str, Any], ...] = (
    {"w_init": 100, "delta_w": 4, "w_fin": 60, "w_ratio": 21.00, "h_init": 14.5, "h_fin": 8.4, "h_ratio": 42.06,
     "rounds": (("pos", 1, 1), ("imp", 2, 3), ("imp", 3, 2), ("imp", 4, 4), ("imp", 7, 4))},
    {"w_init": 74, "delta_w": 7, "w_fin": 48, "w_ratio": 21.62, "h_init": 11.5, "h_fin": 7.4, "h_ratio": 35.65,
     "rounds": (("pos", 2, 1), ("imp", 2, 2), ("imp", 5, 3))},
    {"w_init": 74, "delta_w": 9, "w_fin": 43, "w_ratio": 31.08, "h_init": 10.0, "h_fin": 6.5, "h_ratio": 35.00,
     "rounds": (("pos", 1, 1), ("imp", 7, 4), ("imp", 6, 4))},
    {"w_init": 90, "delta_w": 6, "w_fin": 55, "w_ratio": 17.78, "h_init": 13.0, "h_fin": 7.5, "h_ratio": 42.30,
     "rounds": (("pos", 0, 0), ("imp", 5, 2), ("imp", 3, 2), ("imp", 1, 1), ("imp", 1, 1))},
    {"w_init": 83, "delta_w": 6, "w_fin": 52, "w_ratio": 18.07, "h_init": 13.2, "h_fin": 9.7, "h_ratio": 26.92,
     "rounds": (("pos", 0, 0), ("imp", 2, 1), ("imp", 1, 1), ("imp", 1, 1), ("imp", 5, 4))},
    {"w_init": 92, "delta_w": 7, "w_fin": 56, "w_ratio": 35.86, "h_init": 13.5, "h_fin": 7.0, "h_ratio": 48.15,
     "rounds": (("amp", 4, 4), ("amp", 5, 4), ("amp", 8, 5), ("amp", 9, 5))},
)
#: The summary in the paper's text (sec. IV-D): mode → quantity → (M, SD). "Using a standard position
#: controller … M = 12% and SD = 10.95 successful passes, … below one gram per trial (M = 0.80g,
#: SD = 0.83). … an impedance controller … (M = 52.5%, SD = 25.16)." The rest comes from the rows.
PAPER_TEXT: dict[str, dict[str, tuple[float, float]]] = {
    "pos": {"sp_ratio": (12.0, 10.95), "grams": (0.80, 0.83)},
    "imp": {"sp_ratio": (52.5, 25.16)},
}


# ---------------------------------------------------------------------------
# Small statistics (sample SD, as the paper's: ddof = 1; None where undefined, JSON-safe)


def mean_sd(values: Iterable[float]) -> tuple[float | None, float | None, int]:
    """Mean, sample SD (ddof 1) and count; None for a mean of nothing or an SD of fewer than 2."""
    v = np.asarray([x for x in values if x is not None], dtype=float)
    if v.size == 0:
        return None, None, 0
    return float(v.mean()), (float(v.std(ddof=1)) if v.size > 1 else None), int(v.size)


def paper_summary() -> dict[str, dict[str, Any]]:
    """Per mode the paper's SP_ratio (%) and grams per round: mean, SD and count over the printed rows,
    and the text's values where the text gives them (``source``: ``"text"`` or ``"Table II rows"``)."""
    rows: dict[str, dict[str, list[float]]] = {m: {"sp_ratio": [], "grams": []} for m in ROW_MODES}
    for trial in PAPER_TRIALS:
        rows["gcp"]["sp_ratio"].append(100.0)
        rows["gcp"]["grams"].append(trial["delta_w"])
        for mode, dw, sp in trial["rounds"]:
            rows[mode]["sp_ratio"].append(100.0 * sp / PAPER_PASSES)
            rows[mode]["grams"].append(dw)
    out: dict[str, dict[str, Any]] = {}
    for mode in ROW_MODES:
        out[mode] = {}
        for q in ("sp_ratio", "grams"):
            m, sd, n = mean_sd(rows[mode][q])
            entry = {"rows_mean": m, "rows_sd": sd, "n": n}
            if q in PAPER_TEXT.get(mode, {}):
                entry.update(mean=PAPER_TEXT[mode][q][0], sd=PAPER_TEXT[mode][q][1], source="text")
            else:
                entry.update(mean=m, sd=sd, source="Table II rows")
            out[mode][q] = entry
    trials = {q: mean_sd(t[q] for t in PAPER_TRIALS) for q in ("w_ratio", "h_ratio")}
    out["trials"] = {q: {"mean": m, "sd": sd, "n": n} for q, (m, sd, n) in trials.items()}
    return out


# ---------------------------------------------------------------------------
# One trial: a pure function of a picklable plan


@dataclass(frozen=True)
class TrialPlan:
    """Everything one trial needs (picklable: it crosses to worker processes or a Dask cluster).

    Attributes
    ----------
    repeat, trial : int
        0-based numbers of the repeat and of the trial in it.
    seed : numpy.random.SeedSequence
        The trial's own (``spawn_key`` ``(repeat, trial)`` below the protocol's seed).
    modes : tuple of str
        The rounds' modes, ``pos``, ``imp`` or ``amp``.
    ingest : IngestConfig
        How the demonstration's recording is ingested (the pipeline's ``[ingest]``).
    rig : RigConfig
        How it is recorded (:func:`lfdpipe.sim.demos.rig_for` of the same ``[ingest]``).
    spec : FsmSpec or None
        For ``amp`` rounds: the validated spec with ``amp_passes`` applied (:func:`with_passes`).
    demo_passes, compensate, min_length_m, vegetable
        See ``[evaluate.table2]``.
    """

    repeat: int
    trial: int
    seed: np.random.SeedSequence
    modes: tuple[str, ...]
    ingest: Any
    rig: Any
    spec: Any = None
    demo_passes: int = 5
    compensate: bool = True
    min_length_m: float = 0.07
    vegetable: str | None = None

    @property
    def amp_passes(self) -> int | None:
        if self.spec is None:
            return None
        return next((st.exit.passes for st in self.spec.states if st.exit.kind == "passes"), None)


def child_seed(seed: np.random.SeedSequence, *keys: int) -> np.random.SeedSequence:
    """The descendant of ``seed`` that ``spawn`` calls would give at ``keys`` (without mutating ``seed``)."""
    return np.random.SeedSequence(seed.entropy, spawn_key=tuple(seed.spawn_key) + tuple(keys),
                                  pool_size=seed.pool_size)


def with_passes(spec, passes: int):
    """``spec`` with its repeated-pass state exiting after ``passes`` passes (0: unchanged).

    A state's timeout is scaled up by ``passes`` over the most passes any demonstration made
    there, if that is more, so the extra passes have the time the demonstrated ones had.
    """
    if not passes:
        return spec
    states = []
    for st in spec.states:
        if st.exit.kind == "passes":
            most = max(st.demonstrated.passes or [st.exit.passes])
            timeout = st.exit.timeout_s * max(1.0, passes / max(most, 1))
            st = replace(st, exit=replace(st.exit, passes=int(passes), timeout_s=float(timeout)))
        states.append(st)
    return replace(spec, states=states)


def _row(label: str, mode: str, passes: Sequence[dict[str, Any]], grated_g: float, commanded: int,
         before_m: float, after_m: float, radius_m: float, outcome: str, reason: str, duration_s: float,
         wall_s: float) -> dict[str, Any]:
    """One row of the table (a demonstration or a round) with its pass details and failures."""
    from lfdpipe.sim.scene import vegetable_mass

    sp = sum(bool(p["successful"]) for p in passes)
    performed = max(commanded, len(passes))
    failures = {c: 0 for c in FAILURE_COLUMNS}
    for p in passes:
        if not p["successful"]:
            failures[p["failure"]] += 1
    failures[NOT_DETECTED] = max(commanded - len(passes), 0)
    return {
        "label": label, "mode": mode, "delta_w_g": round(float(grated_g), 4), "sp": int(sp),
        "passes_performed": int(performed), "passes_detected": len(passes),
        "sp_ratio_pct": round(100.0 * sp / performed, 4) if performed else 0.0,
        "failures": failures, "outcome": outcome, "reason": reason,
        "length_before_m": round(float(before_m), 6), "length_after_m": round(float(after_m), 6),
        "mass_before_g": round(1e3 * vegetable_mass(before_m, radius_m), 4),
        "mass_after_g": round(1e3 * vegetable_mass(after_m, radius_m), 4),
        "duration_s": round(float(duration_s), 3), "wall_s": round(float(wall_s), 3), "passes": list(passes),
    }


def _teacher_demo(plan: TrialPlan, folder: Path):
    """Draw the trial's vegetable and setup, let the teacher demonstrate it, record and ingest it.

    Returns (demo, scenario, loss, trace, index, attempt, wall_s). A teacher run that fails (a
    simulation error) is drawn anew, up to :data:`DEMO_ATTEMPTS` times.
    """
    from lfdpipe.ingest import ingest_file
    from lfdpipe.replay.run import recorded_setup
    from lfdpipe.sim.demos import EPOCH_NS
    from lfdpipe.sim.record import record_mcap
    from lfdpipe.sim.teacher import run_teacher
    from lfdpipe.sim.variability import VEGETABLE_TYPES, draw_setup
    from lfdpipe.sim.world import SimulationError

    errors = []
    for attempt in range(DEMO_ATTEMPTS):
        wall = time.perf_counter()
        rng = np.random.default_rng(child_seed(plan.seed, 0, attempt))
        kind = VEGETABLE_TYPES.index(plan.vegetable) if plan.vegetable else int(rng.integers(3))
        index = 3 * kind + int(rng.integers(3))  # draw_setup: type (index // 3) % 3, layout index % 3
        scenario, params = draw_setup(rng, index)
        params = replace(params, n_passes=plan.demo_passes)
        try:
            trace = run_teacher(scenario, params, np.random.default_rng(child_seed(plan.seed, 1, attempt)))
        except SimulationError as exc:
            errors.append(str(exc).split("; scenario")[0])
            log.warning("trial %d.%d: teacher attempt %d failed: %s", plan.repeat + 1, plan.trial + 1, attempt,
                        errors[-1])
            continue
        path = folder / f"table2_r{plan.repeat}_t{plan.trial}.mcap"
        record_mcap(path, trace, np.random.default_rng(child_seed(plan.seed, 2, attempt)), rig=plan.rig,
                    epoch_ns=EPOCH_NS)
        demo = ingest_file(path, plan.ingest, demo_id=f"table2_r{plan.repeat + 1}_D{plan.trial + 1}")
        recorded, loss = recorded_setup(path)
        return demo, recorded, loss, trace, index, attempt, time.perf_counter() - wall
    raise RuntimeError(f"trial {plan.trial + 1} of repeat {plan.repeat + 1}: {DEMO_ATTEMPTS} teacher"
                       f" demonstrations failed: {'; '.join(errors)}")


def run_trial(plan: TrialPlan) -> dict[str, Any]:
    """One trial of the protocol (module docstring): ``D_i``, then its rounds; the trial's record.

    Pure in ``plan`` (the same plan gives the same record, timings aside); its recording is made
    in a temporary folder and deleted.
    """
    import dataclasses

    from lfdpipe.replay.run import FAILURE_CATEGORY, run_amp, run_baseline
    from lfdpipe.sim.scene import grated

    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="lfdpipe-table2-") as tmp:
        demo, scenario, loss, trace, index, attempt, demo_wall = _teacher_demo(plan, Path(tmp))
    radius = scenario.vegetable_radius
    label = "D_N" if all(m == "amp" for m in plan.modes) else f"D{plan.trial + 1}"
    teacher_passes = [{"index": p.index, "successful": p.outcome == "success", "outcome": p.outcome,
                       "failure": FAILURE_CATEGORY[p.outcome], "coverage": round(p.coverage, 4),
                       "grated_g": round(p.grated_g, 4), "peak_force_n": round(p.max_force_n, 3)}
                      for p in trace.passes]
    m = trace.metrics
    rows = [_row(label, "gcp", teacher_passes, m.grated_g, plan.demo_passes, m.h_init_m, m.h_fin_m, radius,
                 "completed", "the teacher's demonstration", trace.duration_s, demo_wall)]
    length = float(m.h_fin_m)
    not_run = []
    for r, mode in enumerate(plan.modes):
        name = f"R{r + 1}"
        if length < plan.min_length_m:
            not_run.append({"label": name, "mode": mode, "reason": f"the vegetable is {100 * length:.1f} cm, shorter"
                                                                   f" than min_length_m = {100 * plan.min_length_m:g} cm"})
            continue
        world = grated(scenario, length)
        if mode == "amp":
            if plan.spec is None:
                raise ValueError("an amp round needs the plan's spec")
            noise_seed = int(child_seed(plan.seed, 3, r).generate_state(1)[0])
            report = run_amp(plan.spec, world, seed=noise_seed)
            commanded = plan.amp_passes or 0
        else:
            report = run_baseline(demo, world, mode, plan.compensate, loss,
                                  demo_length0_m=scenario.vegetable_length)
            commanded = plan.demo_passes
        after = min(float(report["vegetable"]["length_after_m"]), length)
        rows.append(_row(name, mode, report["passes"], report["grated_g"], commanded, length, after, radius,
                         report["outcome"], report["reason"], report["duration_s"], report["timing"]["wall_s"]))
        if mode != "amp":
            rows[-1]["start_shortfall_m"] = report["baseline"]["start_shortfall_m"]
        length = after
    grated_total = sum(row["delta_w_g"] for row in rows)
    from lfdpipe.sim.scene import vegetable_mass

    w_init, w_fin = 1e3 * vegetable_mass(m.h_init_m, radius), 1e3 * vegetable_mass(length, radius)
    summary = {
        "w_init_g": round(w_init, 4), "w_fin_g": round(w_fin, 4), "grated_g": round(grated_total, 4),
        "broken_g": round(max(w_init - w_fin - grated_total, 0.0), 2),
        "w_ratio_pct": round(100.0 * grated_total / w_init, 4),
        "h_init_cm": round(100.0 * m.h_init_m, 4), "h_fin_cm": round(100.0 * length, 4),
        "h_ratio_pct": round(100.0 * (m.h_init_m - length) / m.h_init_m, 4),
    }
    return {
        "repeat": plan.repeat + 1, "trial": plan.trial + 1, "label": label, "modes": list(plan.modes),
        "seed": {"entropy": int(plan.seed.entropy), "spawn_key": [int(k) for k in plan.seed.spawn_key]},
        "teacher_attempt": attempt, "setup_index": index,
        "vegetable": {"type": scenario.vegetable, "length_m": scenario.vegetable_length, "radius_m": radius,
                      "mass_g": round(w_init, 4)},
        "scene": {k: (list(v) if isinstance(v, tuple) else v) for k, v in dataclasses.asdict(scenario).items()},
        "rows": rows, "not_run": not_run, "summary": summary, "wall_s": round(time.perf_counter() - t0, 3),
    }


# ---------------------------------------------------------------------------
# The protocol: plans, the executor, the summary


def plan_protocol(cfg, t2=None, spec=None, repeats: int | None = None, seed: int | None = None) -> list[TrialPlan]:
    """The trials of every repeat, in order (repeat-major), from ``[evaluate.table2]`` (``t2``)."""
    from lfdpipe.sim.demos import rig_for

    t2 = t2 or cfg.evaluate.table2
    repeats = t2.repeats if repeats is None else repeats
    seed = t2.seed if seed is None else seed
    rig = rig_for(cfg.ingest, cfg.path)
    root = np.random.SeedSequence(seed)
    return [TrialPlan(repeat=k, trial=i, seed=child_seed(root, k, i), modes=tuple(modes), ingest=cfg.ingest,
                      rig=rig, spec=spec if "amp" in modes else None, demo_passes=t2.demo_passes,
                      compensate=t2.compensate, min_length_m=t2.min_length_m, vegetable=t2.vegetable)
            for k in range(repeats) for i, modes in enumerate(t2.trials)]


def trial_name(plan: TrialPlan) -> str:
    """The stored trial's file name (without ``.json``): ``r<repeat>_t<trial>``, 1-based as in the report
    (repeat 3 digits, trial 2)."""
    return f"r{plan.repeat + 1:03d}_t{plan.trial + 1:02d}"


def trial_identity(plan: TrialPlan) -> dict[str, Any]:
    """Everything a trial's record depends on (plain JSON): its seed (entropy and spawn key), the
    rounds' modes, the options, the spec's hash (with ``amp_passes`` applied; None without amp
    rounds), the recording rig and ``[ingest]``, and the code and package versions
    (:func:`lfdpipe.sweep.environment`). A stored trial is reused only when this is equal."""
    import dataclasses

    from lfdpipe.fsm.spec import behaviour_sha256
    from lfdpipe.sweep import environment

    spec_sha = None if plan.spec is None else behaviour_sha256(plan.spec)
    return {"kind": "table2 trial", "repeat": plan.repeat + 1, "trial": plan.trial + 1,
            "seed": {"entropy": int(plan.seed.entropy), "spawn_key": [int(k) for k in plan.seed.spawn_key],
                     "pool_size": int(plan.seed.pool_size)},
            "modes": list(plan.modes), "spec_behaviour_sha256": spec_sha,
            "options": {"demo_passes": plan.demo_passes, "compensate": plan.compensate,
                        "min_length_m": plan.min_length_m, "vegetable": plan.vegetable},
            "ingest": plan.ingest.to_dict(), "rig": dataclasses.asdict(plan.rig),
            "environment": environment("lfdpipe.evaluate.table2")}


def run_protocol(plans: Sequence[TrialPlan], jobs: int = 1, progress=None, executor=None,
                 store=None) -> list[dict[str, Any]]:
    """Run every plan's trial; records in plan order. ``executor``: any ``concurrent.futures``-style
    executor to submit :func:`run_trial` to (e.g. a Dask client's ``get_executor()``); else ``jobs``
    processes (1: in this process). ``store`` (a :class:`lfdpipe.sweep.ResultStore`): every trial's
    record is stored as it ends (:func:`trial_name`, :func:`trial_identity`) and a stored record of
    exactly the same trial is reused instead of running it. A trial that raises ends the protocol
    (the trials stored so far stay)."""
    from lfdpipe.sweep import run_resumable

    def done(k: int, record: dict[str, Any]) -> None:
        log.info("repeat %d trial %d (%s): %s; w_ratio %.1f %%, %.0f s", record["repeat"], record["trial"],
                 record["vegetable"]["type"], ", ".join(f"{r['label']} {r['mode']} {r['sp']}/{r['passes_performed']}"
                                                         f" {r['delta_w_g']:.1f} g" for r in record["rows"]),
                 record["summary"]["w_ratio_pct"], record["wall_s"])

    keys = None if store is None else [(trial_name(p), trial_identity(p)) for p in plans]
    return run_resumable(run_trial, [(plan,) for plan in plans], label="table2 trials", store=store, keys=keys,
                         jobs=jobs, executor=executor, progress=progress, on_result=done)


def _stats(rows: Sequence[dict[str, Any]]) -> dict[str, Any]:
    sp_m, sp_sd, n = mean_sd(r["sp_ratio_pct"] for r in rows)
    g_m, g_sd, _ = mean_sd(r["delta_w_g"] for r in rows)
    return {"rounds": n, "sp_ratio_mean": sp_m, "sp_ratio_sd": sp_sd, "grams_mean": g_m, "grams_sd": g_sd,
            "sp": sum(r["sp"] for r in rows), "passes_performed": sum(r["passes_performed"] for r in rows)}


def summarize(trials: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Per repeat and mode the rows' statistics; across repeats mean ± SD of them; pooled over all rows;
    failures per mode; per trial w_ratio and h_ratio. JSON-safe (None where undefined)."""
    repeats = sorted({t["repeat"] for t in trials})
    modes = [m for m in ROW_MODES if any(r["mode"] == m for t in trials for r in t["rows"])]
    per_repeat = {}
    for k in repeats:
        rows = [r for t in trials if t["repeat"] == k for r in t["rows"]]
        per_repeat[str(k)] = {m: _stats([r for r in rows if r["mode"] == m]) for m in modes}
    across, pooled, failures = {}, {}, {}
    for m in modes:
        across[m] = {}
        for q in ("sp_ratio", "grams"):
            mean, sd, n = mean_sd(per_repeat[str(k)][m][f"{q}_mean"] for k in repeats)
            across[m][q] = {"mean": mean, "sd": sd, "repeats": n}
        rows = [r for t in trials for r in t["rows"] if r["mode"] == m]
        pooled[m] = _stats(rows)
        counts = {c: sum(r["failures"][c] for r in rows) for c in FAILURE_COLUMNS}
        failures[m] = {"passes_performed": sum(r["passes_performed"] for r in rows),
                       "successful": sum(r["sp"] for r in rows), **counts,
                       "runs_stopped": sum(r["outcome"] == "stopped" for r in rows)}
    trial_stats = {}
    for q in ("w_ratio_pct", "h_ratio_pct"):
        per = [mean_sd(t["summary"][q] for t in trials if t["repeat"] == k)[0] for k in repeats]
        mean, sd, n = mean_sd(per)
        trial_stats[q] = {"mean": mean, "sd": sd, "repeats": n}
    order = [m for m in ("amp", "imp", "pos") if m in across and across[m]["sp_ratio"]["mean"] is not None]
    values = [across[m]["sp_ratio"]["mean"] for m in order]
    return {"modes": modes, "per_repeat": per_repeat, "across_repeats": across, "pooled": pooled,
            "failures": failures, "trials": trial_stats,
            "ordering": {"modes": order, "sp_ratio": values,
                         "amp>imp>pos": (len(order) == 3 and values[0] > values[1] > values[2])}}


# ---------------------------------------------------------------------------
# The paper's layout: rows, CSV, Markdown, figures

TABLE_COLUMNS = ("Type", "Control", "w_init [g]", "Δw [g]", "w_fin [g]", "w_ratio [%]", "h_init [cm]",
                 "h_fin [cm]", "h_ratio [%]", "SP", "SP_ratio [%]")
CSV_COLUMNS = ("repeat", "trial", "type", "control", "w_init_g", "delta_w_g", "w_fin_g", "w_ratio_pct",
               "h_init_cm", "h_fin_cm", "h_ratio_pct", "sp", "sp_ratio_pct", "passes_performed",
               "passes_detected", "outcome", "reason", "vegetable", "length_before_cm", "length_after_cm",
               *(c.replace(" ", "_") for c in FAILURE_COLUMNS))


def table_rows(trials: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """The paper's rows (``D_i`` with the trial's columns, then its rounds) for every trial, with the
    CSV's extra columns; numbers unrounded beyond the records'."""
    out = []
    for t in trials:
        s = t["summary"]
        for j, r in enumerate(t["rows"]):
            first = j == 0
            out.append({
                "repeat": t["repeat"], "trial": t["trial"], "type": r["label"], "control": r["mode"],
                "w_init_g": s["w_init_g"] if first else None, "delta_w_g": r["delta_w_g"],
                "w_fin_g": s["w_fin_g"] if first else None, "w_ratio_pct": s["w_ratio_pct"] if first else None,
                "h_init_cm": s["h_init_cm"] if first else None, "h_fin_cm": s["h_fin_cm"] if first else None,
                "h_ratio_pct": s["h_ratio_pct"] if first else None, "sp": r["sp"], "sp_ratio_pct": r["sp_ratio_pct"],
                "passes_performed": r["passes_performed"], "passes_detected": r["passes_detected"],
                "outcome": r["outcome"], "reason": r["reason"], "vegetable": t["vegetable"]["type"],
                "length_before_cm": round(100 * r["length_before_m"], 4),
                "length_after_cm": round(100 * r["length_after_m"], 4),
                **{c.replace(" ", "_"): r["failures"][c] for c in FAILURE_COLUMNS},
            })
    return out


def rows_to_csv(rows: Sequence[dict[str, Any]]) -> str:
    import csv
    import io

    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(CSV_COLUMNS), lineterminator="\n")
    writer.writeheader()
    writer.writerows({k: ("" if row[k] is None else row[k]) for k in CSV_COLUMNS} for row in rows)
    return buf.getvalue()


def _f(x: float | None, digits: int = 1) -> str:
    return "–" if x is None else f"{x:.{digits}f}"


def _pm(mean: float | None, sd: float | None, digits: int = 1) -> str:
    if mean is None:
        return "–"
    return _f(mean, digits) + ("" if sd is None else f" ± {_f(sd, digits)}")


def _paper_cell(entry: dict[str, Any], digits: int = 1) -> str:
    text = _f(entry["mean"], digits) + ("" if entry["sd"] is None else f" (SD {_f(entry['sd'], 2)})")
    return text + ("" if entry["source"] == "text" else " †")


def to_markdown(doc: dict[str, Any]) -> str:
    """The report: command and provenance, the per-mode summary beside the paper's, the failure table,
    the figures, then every repeat's Table II in the paper's layout."""
    prov, summ, paper = doc["provenance"], doc["summary"], doc["paper"]
    k = len(summ["per_repeat"])
    lines = [f"# Table II: evaluation of the control modes ({prov['task']})", "",
             f"`{prov['command']}` — {k} repeat(s) of {len(prov['schedule'])} trials "
             f"(seed {prov['seed']}; repeat k, trial i: `SeedSequence({prov['seed']}, spawn_key=(k-1, i-1))`), "
             f"spec `{prov['spec'] or '–'}` (behaviour sha256 `{(prov['spec_behaviour_sha256'] or '–')[:16]}`). Schedule: "
             + "; ".join(f"trial {i + 1}: D, " + ", ".join(m) for i, m in enumerate(prov['schedule']))
             + f". Demonstrations of {prov['options']['demo_passes']} passes; amp runs "
             f"{prov['amp_passes'] if prov['amp_passes'] is not None else '–'} passes; compensation "
             f"{'on' if prov['options']['compensate'] else 'off'}; rounds on a vegetable of at least "
             f"{100 * prov['options']['min_length_m']:g} cm. Definitions: docs/evaluation.md.", "",
             f"## Per mode: mean ± SD across {k} repeat(s) of each repeat's mean over its rows", "",
             "The paper's values: its text where it gives them, else (†) the mean (SD) of its Table II rows. "
             "Pooled: all rows of every repeat, mean (SD, n).", "",
             "| mode | rows per repeat | SP_ratio [%] | paper | pooled | Δw per row [g] | paper | pooled |",
             "|---|---|---|---|---|---|---|---|"]
    for m in summ["modes"]:
        a, p, pool = summ["across_repeats"][m], paper[m], summ["pooled"][m]
        lines.append(f"| {m} | {pool['rounds'] / k:g} | {_pm(a['sp_ratio']['mean'], a['sp_ratio']['sd'])} | "
                     f"{_paper_cell(p['sp_ratio'])} | {_f(pool['sp_ratio_mean'])} ({_f(pool['sp_ratio_sd'])}, "
                     f"{pool['rounds']}) | {_pm(a['grams']['mean'], a['grams']['sd'], 2)} | "
                     f"{_paper_cell(p['grams'], 2)} | {_f(pool['grams_mean'], 2)} ({_f(pool['grams_sd'], 2)}, "
                     f"{pool['rounds']}) |")
    t, pt = summ["trials"], paper["trials"]
    lines += ["", f"Per trial: w_ratio {_pm(t['w_ratio_pct']['mean'], t['w_ratio_pct']['sd'])} % (paper "
              f"{_pm(pt['w_ratio']['mean'], pt['w_ratio']['sd'])} %), h_ratio "
              f"{_pm(t['h_ratio_pct']['mean'], t['h_ratio_pct']['sd'])} % (paper "
              f"{_pm(pt['h_ratio']['mean'], pt['h_ratio']['sd'])} %): mean ± SD across repeats of the "
              "repeat's mean over its trials (the paper's: over its six trials)."]
    o = summ["ordering"]
    if len(o["modes"]) == 3:
        lines += ["", f"The paper's ordering amp > imp > pos by SP_ratio: "
                      f"{'reproduced' if o['amp>imp>pos'] else 'not reproduced'} ("
                  + ", ".join(f"{m} {_f(v)} %" for m, v in zip(o["modes"], o["sp_ratio"])) + ")."]
    lines += ["", "## Unsuccessful passes per mode (the paper's Fig. 12 categories)", "",
              "Pooled over every repeat. *no pass detected*: passes to be performed the process model never "
              "saw (the stroke missed the pass zone). *runs stopped*: rows that ended on a safety stop.", "",
              "| mode | passes performed | successful | " + " | ".join(FAILURE_COLUMNS) + " | runs stopped |",
              "|---" * (len(FAILURE_COLUMNS) + 4) + "|"]
    for m in summ["modes"]:
        f = summ["failures"][m]
        lines.append(f"| {m} | {f['passes_performed']} | {f['successful']} | "
                     + " | ".join(str(f[c]) for c in FAILURE_COLUMNS) + f" | {f['runs_stopped']} |")
    lines += ["", "![SP_ratio per mode](figures/table2.png)", "",
              "![Unsuccessful passes per mode](figures/table2_failures.png)", ""]
    for rep in sorted({t["repeat"] for t in doc["trials"]}):
        lines += [f"## Table II, repeat {rep}", "", "| " + " | ".join(TABLE_COLUMNS) + " |",
                  "|" + "---|" * len(TABLE_COLUMNS)]
        notes = []
        for tr in (t for t in doc["trials"] if t["repeat"] == rep):
            v = tr["vegetable"]
            lines.append(f"| **Trial {tr['trial']}** ({v['type']}, r {100 * v['radius_m']:.2f} cm) |"
                         + " |" * (len(TABLE_COLUMNS) - 1))
            s = tr["summary"]
            for j, r in enumerate(tr["rows"]):
                trial_cols = ([_f(s["w_init_g"]), _f(r["delta_w_g"]), _f(s["w_fin_g"]), _f(s["w_ratio_pct"], 2),
                               _f(s["h_init_cm"]), _f(s["h_fin_cm"]), _f(s["h_ratio_pct"], 2)] if j == 0 else
                              ["", _f(r["delta_w_g"]), "", "", "", "", ""])
                lines.append("| " + " | ".join([r["label"], r["mode"], *trial_cols, str(r["sp"]),
                                                _f(r["sp_ratio_pct"], 0)]) + " |")
                if r["outcome"] == "stopped":
                    notes.append(f"trial {tr['trial']} {r['label']} ({r['mode']}) stopped: {r['reason']}")
            notes += [f"trial {tr['trial']} {n['label']} ({n['mode']}) not run: {n['reason']}" for n in tr["not_run"]]
        if notes:
            lines += [""] + [f"- {n}" for n in notes]
        lines.append("")
    return "\n".join(lines)


def figure_sp_ratio(summary: dict[str, Any], paper: dict[str, Any]):
    """SP_ratio per mode: ours (bar: mean across repeats, error bar: SD, dots: each repeat), the paper's
    marked (diamond with its SD)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    modes = summary["modes"]
    fig, ax = plt.subplots(figsize=(6.0, 3.8))
    x = np.arange(len(modes))
    means = [summary["across_repeats"][m]["sp_ratio"]["mean"] or 0.0 for m in modes]
    sds = [summary["across_repeats"][m]["sp_ratio"]["sd"] or 0.0 for m in modes]
    ax.bar(x, means, 0.55, yerr=sds, capsize=4, color="#8fb3d9", edgecolor="#2b5d8f",
           label=f"lfdpipe (mean ± SD over {len(summary['per_repeat'])} repeats)")
    for i, m in enumerate(modes):
        reps = [summary["per_repeat"][k][m]["sp_ratio_mean"] for k in summary["per_repeat"]]
        ax.plot(np.full(len(reps), x[i] - 0.12), reps, "o", ms=3.5, color="#2b5d8f", alpha=0.8,
                label="one repeat" if i == 0 else None)
        p = paper[m]["sp_ratio"]
        ax.errorbar(x[i] + 0.18, p["mean"], yerr=p["sd"] or 0.0, fmt="D", color="#c0392b", capsize=3, ms=6,
                    label="Pais et al. 2015, Table II" if i == 0 else None)
    ax.set_xticks(x, modes)
    ax.set_ylim(0, 135)
    ax.set_yticks(np.arange(0, 101, 20))
    ax.set_ylabel("SP_ratio [%] (successful / performed passes)")
    ax.set_title("Table II: successful passes per mode")
    ax.legend(fontsize=7.5, loc="upper center", ncol=3, frameon=False)
    ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    return fig


def figure_failures(summary: dict[str, Any]):
    """Share of the passes performed per mode: successful, then each failure category (stacked)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    modes = summary["modes"]
    fig, ax = plt.subplots(figsize=(6.0, 3.8))
    colours = ["#4caf50", "#ff9800", "#9c27b0", "#e53935", "#795548", "#9e9e9e"]
    bottom = np.zeros(len(modes))
    for name, colour in zip(("successful", *FAILURE_COLUMNS), colours):
        share = np.array([100.0 * summary["failures"][m][name] / max(summary["failures"][m]["passes_performed"], 1)
                          for m in modes])
        ax.bar(modes, share, 0.6, bottom=bottom, color=colour, label=name)
        bottom += share
    ax.set_ylabel("share of passes performed [%]")
    ax.set_ylim(0, 100)
    ax.set_title("Outcome of every pass per mode (Fig. 12 categories)")
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    fig.tight_layout()
    return fig


# ---------------------------------------------------------------------------
# The stage


def run_evaluate_table2(cfg, repeats: int | None = None, seed: int | None = None, jobs: int | None = None,
                        spec_path=None, progress=None, executor=None, command: str | None = None, out=None,
                        fresh: bool = False):
    """The ``evaluate table2`` stage: run the protocol of ``[evaluate.table2]`` and write the reports.

    Writes ``<out>/table2.md``, ``table2.csv`` (the paper's rows of every repeat), ``table2.json``
    (every trial's record, the summary, the paper's values and provenance) and
    ``<out>/figures/table2.png``, ``table2_failures.png``, each atomically; ``out`` defaults to the
    pipeline's reports folder. ``repeats`` and ``seed`` override the section's; ``jobs`` defaults to
    one process per core (at most one per trial); the spec (default ``<processed>/fsm.json``) is
    validated before any simulation, and only read when the schedule has an ``amp`` round. The
    Markdown holds no wall time or worker count, so the same inputs and seed write the same bytes on
    any machine (both are in the JSON's provenance). Returns (document, paths).

    Every trial's record is stored in ``<work>/table2/trials/`` as it ends, and a trial whose stored
    record is of exactly the same plan (:func:`trial_identity`) is not run again, unless ``fresh``:
    a protocol that was stopped resumes and writes what an uninterrupted one would (repeat k's
    trials are the same whatever ``repeats`` is, so a longer protocol reuses a shorter one's). The
    provenance's ``reused`` counts them.
    """
    from lfdpipe import __version__
    from lfdpipe.fsm.spec import behaviour_sha256
    from lfdpipe.io import atomic_write_bytes, write_json
    from lfdpipe.replay.run import load_spec
    from lfdpipe.sweep import ResultStore

    t2 = cfg.evaluate.table2
    repeats = t2.repeats if repeats is None else repeats
    seed = t2.seed if seed is None else seed
    spec = spec_file = spec_sha = None
    if any("amp" in modes for modes in t2.trials):
        spec_file = Path(spec_path or cfg.pipeline.fsm)
        learned = load_spec(spec_file)  # validated before any simulation
        spec, spec_sha = with_passes(learned, t2.amp_passes), behaviour_sha256(learned)
    plans = plan_protocol(cfg, t2, spec, repeats, seed)
    from lfdpipe.parallel import default_jobs

    jobs = jobs or default_jobs(len(plans))
    log.info("evaluate table2: %d repeat(s) × %d trials, seed %d, %s", repeats, len(t2.trials), seed, t2.to_dict())
    wall = time.perf_counter()
    store = ResultStore(cfg.pipeline.work / "table2" / "trials", fresh=fresh)
    trials = run_protocol(plans, jobs, progress, executor, store)
    wall = time.perf_counter() - wall
    summary = summarize(trials)
    amp_passes = next((p.amp_passes for p in plans if p.spec is not None), None)
    doc = {
        "schema": TABLE2_SCHEMA,
        "provenance": {
            "lfdpipe_version": __version__, "pipeline": str(cfg.path), "task": cfg.pipeline.name,
            "command": command or f"lfdpipe evaluate table2 --config {cfg.path} --repeats {repeats} --seed {seed}",
            "options": t2.to_dict(), "repeats": repeats, "seed": seed,
            "jobs": jobs if executor is None else "executor", "reused": store.reused,
            "schedule": [list(m) for m in t2.trials],
            "spec": None if spec_file is None else shown_path(spec_file),
            "spec_behaviour_sha256": spec_sha,
            "amp_passes": amp_passes, "wall_s": round(wall, 1),
        },
        "summary": summary,
        "paper": paper_summary(),
        "trials": trials,
    }
    reports = Path(out) if out is not None else cfg.pipeline.reports
    paths = [write_json(reports / "table2.json", doc),
             atomic_write_bytes(reports / "table2.csv", rows_to_csv(table_rows(trials)).encode()),
             atomic_write_bytes(reports / "table2.md", to_markdown(doc).encode())]
    from lfdpipe.report.figures import save_figure

    paths.append(save_figure(figure_sp_ratio(summary, doc["paper"]), reports / "figures" / "table2.png"))
    paths.append(save_figure(figure_failures(summary), reports / "figures" / "table2_failures.png"))
    return doc, paths
