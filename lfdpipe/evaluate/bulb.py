"""``evaluate bulb``: the learned bulb skill measured against the ground truth and run by Algorithm 1.

Two parts (docs/object-impedance.md, *The bulb*):

**Recovery** (the demonstrations' ``/lfd/*`` truth, :func:`lfdpipe.sim.hand.recording.read_hand_truth`): per
demonstration, the learned curve (``per_demo`` of the spec, Fig. 12b) against (a) the stiffness the
demonstrator commanded at each turning sample, at that sample's true progress (RMS of the relative error);
(b) the demonstration's ground-truth schedule on a grid of φ in [0, 1] (RMS relative error; includes the
lag of a stiffness set at the start of each sub-turn); the break point's error in φ; and the window
estimates against the commanded stiffness at their centres (median relative error, the solver's own
accuracy), and their reference x_r against the controller's (the heading of ``/lfd/reference`` about the
axis; median absolute error, deg). Mean ± SD over the demonstrations; the pooled schedule against the
nominal one.

**Trials** (:func:`lfdpipe.sim.hand.bulb.run_bulb_trial`): ``[bulb] eval_n`` seeded placements and starts no
demonstration used (:func:`~lfdpipe.sim.hand.bulb.draw_bulb_trial`), each run with Algorithm 1 and the
learned K(φ̂) (the default strategy), and with the constant baselines of ``[bulb] baselines`` (the learned
schedule's start value, its mean over φ, its maximum; the same Algorithm 1, slip detection and regrasps).
Per strategy: success rate (seated without losing the grasp), grasps, regrasps, slips detected, peak
commanded torque, the largest friction ratio of the pads, the final progress.

Writes ``<reports>/bulb.json`` (every number), ``bulb.md`` (the tables), ``bulb_trials.csv`` and
``figures/bulb_stiffness.png`` (Fig. 12: (a) one demonstration's windows and its learned curve, (b) every
demonstration's learned curve, the pooled one and the truth), and the run's report ``report.md``
(:mod:`lfdpipe.report.bulb_report`). No timings: the same inputs give the same bytes.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["evaluation_provenance", "recovery", "strategies_from_spec", "summarise_trials", "run_evaluate_bulb",
           "to_markdown"]

_GRID = np.linspace(0.0, 1.0, 201)


def _ms(values) -> dict[str, float]:
    """:func:`~lfdpipe.evaluate.stats.finite_mean_sd` as ``{"mean", "sd", "n"}``."""
    from lfdpipe.evaluate.stats import finite_mean_sd

    mean, sd, n = finite_mean_sd(values)
    return {"mean": mean, "sd": sd, "n": n}


def recovery(spec: Mapping[str, Any], truths: Mapping[str, Any], windows: Mapping[str, np.ndarray] | None = None
             ) -> dict[str, Any]:
    """The recovery figures (module docstring).

    Parameters
    ----------
    spec : dict
        A ``lfdpipe.bulb/1`` spec.
    truths : dict
        demo_id → :class:`~lfdpipe.sim.hand.recording.HandTruthRecord` of its recording.
    windows : dict of ndarray, optional
        The ``bulb_windows.parquet`` columns (``demo_id``, ``sample``, ``stiffness``).
    """
    from lfdpipe.hand.impedance import StiffnessSchedule
    from lfdpipe.rotations import rotation_from_wxyz
    from lfdpipe.sim.hand.objects import BULB_TURN

    rows = []
    for pd in spec["per_demo"]:
        tr = truths.get(pd["demo_id"])
        if tr is None or pd["k_start"] is None:
            continue
        learned = StiffnessSchedule(pd["k_start"], pd["k_end"], pd["phi_break"])
        true = StiffnessSchedule.from_dict(tr.info["schedule"])
        k_cmd = tr.k_rot[:, 2]
        phi = np.clip(tr.series["bulb_angle"] / BULB_TURN, 0.0, 1.0)
        on = k_cmd > 0
        row = {"demo_id": pd["demo_id"], "windows": pd["windows"],
               "rms_rel_commanded": float(np.sqrt(np.mean(((learned(phi[on]) - k_cmd[on]) / k_cmd[on]) ** 2))),
               "rms_rel_schedule": float(np.sqrt(np.mean(((learned(_GRID) - true(_GRID)) / true(_GRID)) ** 2))),
               "break_error": float(pd["phi_break"] - true.phi_break), "true_break": true.phi_break,
               "learned_break": pd["phi_break"], "k_start_rel": float(pd["k_start"] / true.k_start - 1.0),
               "k_end_rel": float(pd["k_end"] / true.k_end - 1.0)}
        if windows is not None:
            sel = windows["demo_id"] == pd["demo_id"]
            idx = np.minimum(windows["sample"][sel], len(k_cmd) - 1)
            kc = k_cmd[idx]
            ok = kc > 0
            row["window_rel_median"] = float(np.median(np.abs(windows["stiffness"][sel][ok] / kc[ok] - 1.0))) \
                if ok.any() else float("nan")
            rx = rotation_from_wxyz(tr.ref_quat[idx]).apply([1.0, 0.0, 0.0])  # the reference frame's x axis
            heading = np.arctan2(rx[:, 1], rx[:, 0])  # its heading about world z, rad
            err = (windows["reference"][sel] - heading + np.pi) % (2 * np.pi) - np.pi
            row["reference_error_deg"] = float(np.degrees(np.median(np.abs(err[ok])))) if ok.any() else float("nan")
        rows.append(row)
    nominal = next(iter(truths.values())).info.get("nominal_schedule") if truths else None
    pooled = StiffnessSchedule.from_dict(spec["stiffness"])
    out = {"rows": rows, "summary": {k: _ms(r[k] for r in rows) for k in (
        "rms_rel_commanded", "rms_rel_schedule", "break_error", "k_start_rel", "k_end_rel", "window_rel_median",
        "reference_error_deg")
        if rows and k in rows[0]}}
    out["summary"]["abs_break_error"] = _ms(abs(r["break_error"]) for r in rows)
    if nominal:
        nom = StiffnessSchedule.from_dict(nominal)
        out["pooled"] = {"learned": pooled.to_dict(), "nominal": nom.to_dict(),
                         "rms_rel": float(np.sqrt(np.mean(((pooled(_GRID) - nom(_GRID)) / nom(_GRID)) ** 2))),
                         "break_error": float(pooled.phi_break - nom.phi_break)}
    return out


def strategies_from_spec(spec: Mapping[str, Any], bulb) -> list:
    """The learned strategy (Algorithm 1 with K(φ̂)) and the constant baselines of ``[bulb] baselines``."""
    from lfdpipe.hand.impedance import StiffnessSchedule
    from lfdpipe.sim.hand.bulb import BulbStrategy

    sch = StiffnessSchedule.from_dict(spec["stiffness"])
    ex = spec["executor"]
    common = dict(cycle_turn=ex["cycle_turn"], rolling_ratio=ex["rolling_ratio"], mu=ex["mu"],
                  damping=spec["damping"], squeeze=bulb.squeeze, squeeze_step=bulb.squeeze_step,
                  max_cycles=bulb.max_cycles)
    out = [BulbStrategy("learned K(φ)", sch, slip_phase=ex["slip_phase"], **common)]
    values = {"start": sch.k_start, "mean": float(np.mean(sch(_GRID))), "max": max(sch.k_start, sch.k_end)}
    for name in bulb.baselines:
        k = values[name]
        out.append(BulbStrategy(f"constant {name} ({k:.3f} N·m/rad)", StiffnessSchedule(k, k, 0.5), **common))
    return out


def summarise_trials(rows: Sequence[Mapping[str, Any]]) -> dict[str, dict[str, Any]]:
    """Per strategy: success share and mean ± SD of the counts and measures."""
    out: dict[str, dict[str, Any]] = {}
    for name in dict.fromkeys(r["strategy"] for r in rows):
        rs = [r for r in rows if r["strategy"] == name]
        out[name] = {"trials": len(rs), "success": float(np.mean([r["success"] for r in rs])),
                     "seated": float(np.mean([r["seated"] for r in rs])),
                     "lost_grasp": float(np.mean([r["lost_grasp"] for r in rs])),
                     **{k: _ms(r[k] for r in rs) for k in ("grasps", "regrasps", "slips", "peak_torque",
                                                           "max_friction_ratio", "phi_end")}}
    return out


def _f(s: Mapping[str, float], fmt: str = ".3f", scale: float = 1.0) -> str:
    if not s or not s.get("n"):
        return "—"
    return f"{s['mean'] * scale:{fmt}} ± {s['sd'] * scale:{fmt.replace('+', '')}}"


def to_markdown(result: Mapping[str, Any]) -> str:
    """The evaluation's tables (recovery, trials, the strategies' constants)."""
    rec, summ, prov = result["recovery"], result["summary"], result["provenance"]
    rs = rec["summary"]
    lines = ["# Bulb screwing: recovery and Algorithm 1", "",
             f"{len(rec['rows'])} demonstrations; {prov['n']} trials per strategy from seed {prov['seed']} "
             f"(placements ±3 mm, ±15°; start φ = {prov['phi_known']} ± 0.03, told {prov['phi_known']}).", "",
             "## Recovery of K(φ) (each demonstration's learned curve against its ground truth)", "",
             "| measure | mean ± SD |", "|---|---|",
             f"| RMS relative error vs the commanded K at the turning samples | {_f(rs['rms_rel_commanded'])} |",
             f"| RMS relative error vs the demonstrator's schedule on φ ∈ [0, 1] | {_f(rs['rms_rel_schedule'])} |",
             f"| break point error (learned − true), φ | {_f(rs['break_error'], '+.3f')} |",
             f"| break point, absolute error, φ | {_f(rs['abs_break_error'])} |",
             f"| k before the break, relative error | {_f(rs['k_start_rel'], '+.3f')} |",
             f"| k at φ = 1, relative error | {_f(rs['k_end_rel'], '+.3f')} |"]
    if "window_rel_median" in rs:
        lines.append(f"| windows: median relative error vs the commanded K | {_f(rs['window_rel_median'], '.4f')} |")
    if "reference_error_deg" in rs:
        lines.append(f"| windows: median error of x_r vs the commanded reference, deg | "
                     f"{_f(rs['reference_error_deg'], '.2f')} |")
    if "pooled" in rec:
        p = rec["pooled"]
        lines += ["", f"Pooled schedule (the spec): k = {p['learned']['k_start']:.4f} → {p['learned']['k_end']:.4f} "
                      f"N·m/rad, break φ = {p['learned']['phi_break']:.3f}; the nominal truth "
                      f"{p['nominal']['k_start']:.4f} → {p['nominal']['k_end']:.4f}, break {p['nominal']['phi_break']:.3f} "
                      f"(RMS relative error {p['rms_rel']:.3f}, break error {p['break_error']:+.3f})."]
    lines += ["", "## Algorithm 1 with the learned K(φ̂) and with constant stiffness", "",
              "| strategy | success | seated | grasp lost | grasps | regrasps | slips detected | peak torque, N·m | "
              "max f_t/f_n | final φ |", "|---|---|---|---|---|---|---|---|---|---|"]
    for name, s in summ.items():
        lines.append(f"| {name} | {s['success']:.0%} | {s['seated']:.0%} | {s['lost_grasp']:.0%} | "
                     f"{_f(s['grasps'], '.1f')} | {_f(s['regrasps'], '.1f')} | {_f(s['slips'], '.1f')} | "
                     f"{_f(s['peak_torque'])} | {_f(s['max_friction_ratio'], '.2f')} | {_f(s['phi_end'])} |")
    lines += ["", "Success: seated (within 1° of the seat) and no pad off the bulb while turning. A slip is declared "
                  "when a pad's |f_t| / f_n exceeds μ = 0.9 for 3 samples at 240 Hz; it ends the grasp (regrasp, "
                  f"squeeze + {prov['squeeze_step']} N; the learned strategy also raises φ̂ to the learned break). "
                  f"First squeeze {prov['squeeze']} N per pad.", ""]
    return "\n".join(lines)


def plot_stiffness(spec: Mapping[str, Any], windows: Mapping[str, np.ndarray], truths: Mapping[str, Any],
                   demo_id: str | None = None):
    """Fig. 12: (a) one demonstration's window estimates, its learned curve and its truth; (b) every
    demonstration's learned curve, the pooled one and the nominal truth. N·m/rad over φ."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from lfdpipe.hand.impedance import StiffnessSchedule

    per = [p for p in spec["per_demo"] if p["k_start"] is not None]
    demo_id = demo_id or per[min(4, len(per) - 1)]["demo_id"]
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4.2), sharey=True)
    sel = windows["demo_id"] == demo_id
    a.plot(windows["phi"][sel], windows["stiffness"][sel], ".", ms=4, color="0.45", label="windows (eq. 13–14)")
    pd = next(p for p in per if p["demo_id"] == demo_id)
    a.plot(_GRID, StiffnessSchedule(pd["k_start"], pd["k_end"], pd["phi_break"])(_GRID), "C0", lw=2,
           label="learned (constant, then linear)")
    if demo_id in truths:
        a.plot(_GRID, StiffnessSchedule.from_dict(truths[demo_id].info["schedule"])(_GRID), "k--", lw=1,
               label="ground truth")
    a.set_title(f"(a) {demo_id}")
    a.set_xlabel("task progress φ")
    a.set_ylabel("stiffness about the socket axis, N·m/rad")
    a.legend(fontsize=8, loc="upper left")
    for i, p in enumerate(per):
        b.plot(_GRID, StiffnessSchedule(p["k_start"], p["k_end"], p["phi_break"])(_GRID), color=f"C{i % 10}",
               lw=1, alpha=0.8)
    b.plot(_GRID, StiffnessSchedule.from_dict(spec["stiffness"])(_GRID), "k", lw=2.5, label="pooled (the spec)")
    nom = next(iter(truths.values())).info.get("nominal_schedule") if truths else None
    if nom:
        b.plot(_GRID, StiffnessSchedule.from_dict(nom)(_GRID), "k--", lw=1, label="nominal truth")
    b.set_title(f"(b) the learned curves of {len(per)} demonstrations")
    b.set_xlabel("task progress φ")
    b.legend(fontsize=8, loc="upper left")
    for ax in (a, b):
        ax.grid(alpha=0.3)
        ax.set_xlim(0, 1)
    fig.tight_layout()
    return fig


def evaluation_provenance(cfg, n: int, seed: int, spec_file: Path, strategies: Sequence) -> dict[str, Any]:
    """What produced an ``evaluate bulb`` result: :func:`lfdpipe.io.provenance` (lfdpipe version, pipeline file,
    options, the spec as ``input``), the options again at the top level (the tables read them), the strategies'
    constants."""
    from lfdpipe.io import provenance, shown_path

    options = {"n": int(n), "seed": int(seed), "phi_known": cfg.bulb.eval_phi, "squeeze": cfg.bulb.squeeze,
               "squeeze_step": cfg.bulb.squeeze_step}
    return {**provenance(cfg, options, spec_file), **options, "task": cfg.pipeline.name,
            "command": "lfdpipe evaluate bulb", "spec": shown_path(spec_file),
            "strategies": [s.to_dict() for s in strategies]}


def run_evaluate_bulb(cfg, n: int | None = None, seed: int | None = None, spec_file: Path | None = None,
                      out: Path | None = None, progress=None) -> tuple[dict[str, Any], dict[str, Path]]:
    """The ``evaluate bulb`` stage (module docstring). Returns the result document and the written paths."""
    from lfdpipe.errors import InputError
    from lfdpipe.hand.bulb import load_bulb_spec, load_windows, spec_path, windows_path
    from lfdpipe.io import atomic_write_bytes, finite_json, write_json
    from lfdpipe.progress import SILENT
    from lfdpipe.report.figures import save_figure
    from lfdpipe.sim.hand.bulb import draw_bulb_trial, run_bulb_trial
    from lfdpipe.sim.hand.recording import read_hand_truth

    progress = progress or SILENT
    bulb = cfg.bulb
    n = bulb.eval_n if n is None else int(n)
    seed = bulb.eval_seed if seed is None else int(seed)
    path = Path(spec_file) if spec_file is not None else spec_path(cfg)
    spec, _ = load_bulb_spec(path)
    wins = load_windows(windows_path(cfg))
    raw = Path(cfg.pipeline.raw)
    files = sorted(raw.glob("bulb-*.mcap"))
    if not files:
        raise InputError(raw, "no bulb-*.mcap recordings (the ground truth of the recovery)")
    truths = {f.stem: read_hand_truth(f) for f in files}
    rec = recovery(spec, truths, wins)

    strategies = strategies_from_spec(spec, bulb)
    trials = [draw_bulb_trial(seed, k, phi_known=bulb.eval_phi) for k in range(n)]
    progress.start("bulb trials", len(strategies) * n)
    rows = []
    for st in strategies:
        for tr in trials:
            o = run_bulb_trial(st, tr)
            rows.append({"strategy": st.name, "trial": tr.seed, "phi_start": tr.phi_start, "offset_m": list(tr.offset),
                         "yaw_rad": tr.yaw, **{k: v for k, v in o.to_dict().items() if k != "cycles"},
                         "cycles": o.cycles})
            progress.advance()
    summary = summarise_trials(rows)
    prov = evaluation_provenance(cfg, n, seed, path, strategies)
    result = {"schema": "lfdpipe.evaluate-bulb/1", "recovery": rec, "summary": summary, "rows": rows,
              "provenance": prov}
    reports = Path(out) if out is not None else cfg.pipeline.reports
    paths = {"md": reports / "bulb.md", "json": reports / "bulb.json", "csv": reports / "bulb_trials.csv",
             "figure": reports / "figures" / "bulb_stiffness.png"}
    atomic_write_bytes(paths["md"], to_markdown(result).encode())
    write_json(paths["json"], finite_json(result))
    atomic_write_bytes(paths["csv"], _csv(rows).encode())
    save_figure(plot_stiffness(spec, wins, truths), paths["figure"])
    if out is None:  # the run's report, at the pipeline's own place
        from lfdpipe.hand.ingest import INGEST_REPORT
        from lfdpipe.io import read_json
        from lfdpipe.report.bulb_report import bulb_report

        ing = Path(cfg.pipeline.demos) / INGEST_REPORT
        paths["report"] = reports / "report.md"
        atomic_write_bytes(paths["report"], bulb_report(cfg, spec, read_json(ing) if ing.is_file() else None,
                                                        to_markdown(result)).encode())
    return result, paths


def _csv(rows: Sequence[Mapping[str, Any]]) -> str:
    cols = ["strategy", "trial", "phi_start", "success", "seated", "lost_grasp", "grasps", "regrasps", "slips",
            "peak_torque", "max_friction_ratio", "phi_end", "phi_estimate"]
    out = [",".join(cols)]
    for r in rows:
        out.append(",".join(f"{r[c]:.6g}" if isinstance(r[c], float) else str(r[c]) for c in cols))
    return "\n".join(out) + "\n"

