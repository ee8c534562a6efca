"""``lfdpipe evaluate bimanual``: a skill of several arms on unseen stirring setups, against two baselines.

Setups (``[evaluate.bimanual]`` ``n``, ``seed``): ``n`` draws of the stirring world's own :func:`~lfdpipe.sim.stirring.variability.draw_stirring_setup`
(setup ``i`` from the ``i``-th child of ``numpy.random.SeedSequence(seed)``, active arm the pipeline's
``[source] active_arm``), on a ``seed`` other than the pipeline's ``[source] seed`` (the demonstrations'),
so no setup is one a demonstration used. Only the scenario (bowl pose, grasp side, start joints) of a
draw is used; its teacher parameters are not.

Every setup runs in every mode of :data:`~lfdpipe.replay.arms.ARMS_MODES` (``coupled``, ``stiff_hold``,
``fixed_impedance``; :func:`~lfdpipe.replay.arms.replay_arms`), the F/T noise seeded by the setup's index.
Runs are spread over worker processes (:func:`lfdpipe.parallel.run_all`); the results do not depend on
their number.

Writes ``<reports>/bimanual.md`` (mean ± SD per mode), ``bimanual.csv`` (one row per setup and mode) and
``bimanual.json`` (rows, summary, provenance).
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from lfdpipe.replay.arms import ARMS_MODES

#: Per-run columns of the CSV (and of the summary, where numeric): name, unit / meaning.
COLUMNS: dict[str, str] = {
    "setup": "setup index",
    "mode": "coupled | stiff_hold | fixed_impedance",
    "completed": "every arm's state machine finished (1/0)",
    "grasped": "the passive gripper closed on the rim (1/0)",
    "coverage": "share of the wall's 144 cells swept with ≥ 1 N",
    "angular_coverage": "share of the 36 angular bins swept",
    "rounds": "rounds stirred (signed)",
    "bowl_displacement_mm": "largest horizontal bowl displacement during stir, mm",
    "bowl_rotation_deg": "largest bowl rotation during stir, deg",
    "peak_force_passive_n": "largest wrist force of the passive arm, N",
    "peak_force_active_n": "largest wrist force of the active arm, N",
    "peak_wall_force_n": "largest spoon-wall normal force, N",
    "hold_s": "time the passive arm spent in its coupled state, s",
    "stir_duration_s": "the metrics' window: from the passive arm's coupled state to the run's end, s",
    "duration_s": "simulated time of the run, s",
    "error": "simulation error, if any",
}
_SUMMARY = ("completed", "grasped", "coverage", "angular_coverage", "rounds", "bowl_displacement_mm",
            "bowl_rotation_deg", "peak_force_passive_n", "peak_force_active_n", "peak_wall_force_n",
            "hold_s", "stir_duration_s")


def draw_setups(n: int, seed: int, active: str) -> list:
    """``n`` stirring scenarios (module docstring), in index order."""
    from lfdpipe.sim.stirring.variability import draw_stirring_setup

    out = []
    for i, ss in enumerate(np.random.SeedSequence(seed).spawn(n)):
        scenario, _teacher = draw_stirring_setup(np.random.default_rng(ss), i, n, active)
        out.append(scenario)
    return out


def run_one(spec_doc: Mapping[str, Any], scenario, setup: int, mode: str) -> dict[str, Any]:
    """One setup in one mode (a worker): :func:`replay_arms` flattened to a row."""
    from lfdpipe.replay.arms import replay_arms

    r = replay_arms(spec_doc, scenario, setup, mode)
    row = {"setup": setup, "mode": mode, "completed": int(r["completed"]), "grasped": int(r["grasped"])}
    for k in ("coverage", "angular_coverage", "rounds", "bowl_rotation_deg", "peak_force_passive_n",
              "peak_force_active_n", "peak_wall_force_n", "hold_s", "stir_duration_s", "duration_s"):
        row[k] = float(r[k])
    row["bowl_displacement_mm"] = 1000.0 * float(r["bowl_displacement_m"])
    row["error"] = r["error"]
    row["arms"] = {side: {k: a[k] for k in ("outcome", "reason", "timeouts", "states_visited")}
                   for side, a in r["arms"].items()}
    return row


def summarise(rows: Sequence[Mapping[str, Any]]) -> dict[str, dict[str, Any]]:
    """Per mode: ``n`` and, per numeric column, ``mean`` and ``sd`` (sample SD, ddof 1; 0 for one run)."""
    out: dict[str, dict[str, Any]] = {}
    for mode in ARMS_MODES:
        sel = [r for r in rows if r["mode"] == mode]
        if not sel:
            continue
        s: dict[str, Any] = {"n": len(sel)}
        for k in _SUMMARY:
            v = np.array([float(r[k]) for r in sel])
            s[k] = {"mean": float(v.mean()), "sd": float(v.std(ddof=1)) if len(v) > 1 else 0.0}
        out[mode] = s
    return out


def _ms(s: Mapping[str, float], fmt: str, scale: float = 1.0) -> str:
    return f"{s['mean'] * scale:{fmt}} ± {s['sd'] * scale:{fmt}}"


def to_markdown(summary: Mapping[str, Mapping[str, Any]], rows: Sequence[Mapping[str, Any]],
                prov: Mapping[str, Any]) -> str:
    """The report: the mean ± SD table per mode, then one line per run."""
    lines = [f"# Bimanual replay: {prov['task']}", "",
             f"`{prov['command']}`: {prov['n']} unseen setups (draw_stirring_setup, seed {prov['seed']}, active "
             f"arm {prov['active_arm']}) × {len(summary)} modes; spec `{prov['spec']}` (sha256 "
             f"{prov['spec_sha256'][:12]}, its behaviour hash).", "",
             "Mean ± SD over the setups (docs/bimanual.md, \"Replaying both arms\").", "",
             *([] if prov.get("coupled", True) else [
                 "**The passive arm has no coupling** (the fit found no passive-arm state): the spec ran as learned, "
                 "every arm on its own state machine (`coupled` here is that), the gripper free to close until the "
                 "passive arm's last state ends. The baselines replace a coupled state, so they would run the same "
                 "and were not run.", ""]),
             *([f"Periodic states (limit cycles, docs/bimanual.md \"The stir\"): {', '.join(prov['cycles'])}.", ""]
               if prov.get("cycles") else []),
             "| mode | completed | grasped | coverage | rounds | bowl displacement (mm) | bowl rotation (deg) "
             "| peak passive force (N) | peak active force (N) | passive hold (s) |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for mode, s in summary.items():
        lines.append(f"| {mode} | {_ms(s['completed'], '.0%')} | {_ms(s['grasped'], '.0%')} | "
                     f"{_ms(s['coverage'], '.3f')} | {_ms(s['rounds'], '.2f')} | "
                     f"{_ms(s['bowl_displacement_mm'], '.1f')} | {_ms(s['bowl_rotation_deg'], '.1f')} | "
                     f"{_ms(s['peak_force_passive_n'], '.1f')} | {_ms(s['peak_force_active_n'], '.1f')} | "
                     f"{_ms(s['hold_s'], '.2f')} |")
    lines += ["", "## Runs", "",
              "| setup | mode | completed | grasped | coverage | disp. (mm) | rot. (deg) | passive F (N) | "
              "active F (N) | active arm | passive arm |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        arms = r.get("arms", {})
        act = arms.get(prov["active_arm"], {})
        pas = next((a for side, a in arms.items() if side != prov["active_arm"]), {})

        def how(a):
            return (f"{a.get('outcome', '?')}" + (f" ({a['reason']})" if a.get("outcome") == "stopped" else "")
                    + (f", {a['timeouts']} timeout(s)" if a.get("timeouts") else ""))

        lines.append(f"| {r['setup']} | {r['mode']} | {r['completed']} | {r['grasped']} | {r['coverage']:.3f} | "
                     f"{r['bowl_displacement_mm']:.1f} | {r['bowl_rotation_deg']:.1f} | "
                     f"{r['peak_force_passive_n']:.1f} | {r['peak_force_active_n']:.1f} | {how(act)} | "
                     f"{how(pas)}{'; error: ' + r['error'] if r['error'] else ''} |")
    return "\n".join(lines) + "\n"


def rows_to_csv(rows: Sequence[Mapping[str, Any]]) -> str:
    import csv
    import io

    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(COLUMNS), extrasaction="ignore", lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow(r)
    return buf.getvalue()


def evaluate_bimanual(spec_doc: Mapping[str, Any], scenarios: Sequence, modes: Sequence[str] = ARMS_MODES,
                      jobs: int = 1, progress=None) -> list[dict[str, Any]]:
    """Every scenario in every mode; rows in (setup, mode) order."""
    from lfdpipe.parallel import run_all

    calls = [(spec_doc, sc, i, m) for i, sc in enumerate(scenarios) for m in modes]
    return run_all(run_one, calls, label="bimanual", jobs=jobs, progress=progress)


def modes_for(spec) -> tuple[str, ...]:
    """The modes a spec is evaluated in: all of :data:`ARMS_MODES`; only ``coupled`` when it has no coupling.

    The baselines replace the passive arm's *coupled* states. Without one, ``stiff_hold`` and ``fixed_impedance``
    would run exactly what ``coupled`` runs, the spec as learned (every arm's own state machine; the gripper may
    close until the passive arm's last state ends), so only that is run, and the report says so."""
    return ARMS_MODES if spec.couplings else ("coupled",)


def check_runnable(spec, active: str, source=None) -> None:
    """Refuse (:class:`~lfdpipe.errors.InputError`) a spec the stirring world's two arms cannot run with ``active``
    stirring: arms other than ``right`` and ``left``, or a coupled passive arm other than the one with the gripper.
    A spec without a coupling is runnable (:func:`modes_for`)."""
    from lfdpipe.errors import InputError
    from lfdpipe.sim.stirring.layout import SIDES, other_side

    names = sorted(a.name for a in spec.arms)
    if names != sorted(SIDES):
        raise InputError(source, f"the spec's arms are {names}; the stirring world has {list(SIDES)}")
    passive = sorted({c.passive for c in spec.couplings})
    if spec.couplings and passive != [other_side(active)]:
        raise InputError(source, f"the spec's passive arm is {passive}; with [source] active_arm = {active!r} the "
                                 f"{other_side(active)} arm holds the bowl")


def run_evaluate_bimanual(cfg, n: int | None = None, seed: int | None = None, jobs: int | None = None,
                          spec_path: Path | None = None, out: Path | None = None, progress=None,
                          command: str = "lfdpipe evaluate bimanual") -> tuple[dict[str, Any], dict[str, Path]]:
    """The evaluation of a pipeline of several arms on the stirring world (module docstring).

    Returns the result document (``rows``, ``summary``, ``provenance``) and the written paths by kind.
    """
    from lfdpipe.errors import ConfigError, InputError
    from lfdpipe.fsm import spec as S
    from lfdpipe.fsm.validate import validate_document
    from lfdpipe.io import atomic_write_bytes, finite_json, read_json, shown_path, write_json
    from lfdpipe.parallel import default_jobs

    if cfg.source.world != "stirring":
        raise ConfigError(cfg.path, f"[source] world = {cfg.source.world!r}: evaluate bimanual runs the stirring "
                                    f"world's two arms (world = \"stirring\")")
    if cfg.source.active_arm not in ("right", "left"):
        raise ConfigError(cfg.path, f"[source] active_arm = {cfg.source.active_arm!r}: the evaluation needs the one "
                                    f"arm that stirs (\"right\" or \"left\"), as the spec was learned")
    n = cfg.evaluate.bimanual.n if n is None else int(n)
    seed = cfg.evaluate.bimanual.seed if seed is None else int(seed)
    if seed == cfg.source.seed:
        raise ConfigError(cfg.path, f"--seed {seed} is the demonstrations' [source] seed: the setups would be theirs")
    path = Path(spec_path) if spec_path is not None else cfg.pipeline.fsm
    doc = read_json(path)
    spec, problems = validate_document(doc)
    if problems or spec is None:
        raise InputError(path, "not a valid spec: " + "; ".join(problems[:3]) + " (see `lfdpipe fsm validate`)")
    if not isinstance(spec, S.ArmsSpec):
        raise InputError(path, "a spec of one arm (lfdpipe.fsm/2): evaluate bimanual needs one of several arms")
    check_runnable(spec, cfg.source.active_arm, path)
    start = time.perf_counter()
    scenarios = draw_setups(n, seed, cfg.source.active_arm)
    modes = modes_for(spec)
    jobs = jobs or default_jobs(n * len(modes))
    rows = evaluate_bimanual(doc, scenarios, modes, jobs, progress)
    summary = summarise(rows)
    prov = {"task": cfg.pipeline.name, "command": command, "n": n, "seed": seed, "active_arm": cfg.source.active_arm,
            "spec": shown_path(path), "spec_sha256": S.behaviour_sha256(doc), "modes": list(modes),
            "coupled": bool(spec.couplings), "cycles": [f"{c.arm} ψ{c.state + 1}" for c in spec.cycles],
            "columns": COLUMNS}
    # the written reports hold no timings or worker counts: the same spec and seed give the same bytes
    result = {"schema": "lfdpipe.evaluate-bimanual/1", "summary": summary, "rows": rows, "provenance": prov,
              "setups": [s.__dict__ for s in scenarios]}
    reports = Path(out) if out is not None else cfg.pipeline.reports
    reports.mkdir(parents=True, exist_ok=True)
    paths = {"md": reports / "bimanual.md", "csv": reports / "bimanual.csv", "json": reports / "bimanual.json"}
    atomic_write_bytes(paths["md"], to_markdown(summary, rows, prov).encode())
    atomic_write_bytes(paths["csv"], rows_to_csv(rows).encode())
    write_json(paths["json"], finite_json(result))
    return {**result, "timing": {"wall_s": time.perf_counter() - start, "jobs": jobs}}, paths

