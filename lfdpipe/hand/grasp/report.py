"""The robust-grasping report: ``<reports>/report.md`` with its tables, CSVs, JSON and figures.

Machine-independent (no timings, no absolute paths): a fresh run writes the same files.
"""

from __future__ import annotations

import csv
import io
from pathlib import Path
from typing import Any

import numpy as np

from lfdpipe.hand.grasp.evaluate import mean_sd

__all__ = ["stiffness_figure", "robustness_figure", "write_report"]

_AXES = ("tx", "ty", "tz", "rx", "ry", "rz")
_LABEL = {"glass": "glass", "cup": "cup", "screwdriver_side": "screwdriver (side)",
          "screwdriver_top": "screwdriver (top)"}


def _fmt(m: float, s: float, digits: int = 2) -> str:
    return f"{m:.{digits}f} ± {s:.{digits}f}"


def stiffness_figure(spec, recovery: list[dict[str, Any]]):
    """Relative stiffness per object and direction (the paper's Figs. 6–9): the pooled spec's k / mean(k) per
    block (bars), the per-demonstration spread (error bars: ± SD) and the commanded truth (markers)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    objs = [o.object for o in spec.objects]
    fig, axes = plt.subplots(1, len(objs), figsize=(3.2 * len(objs), 3.2), sharey=True, squeeze=False)
    for ax, o in zip(axes[0], spec.objects):
        s = o.stiffness
        kt, kr = np.asarray(s.k_trans), np.asarray(s.k_rot)
        pooled = np.concatenate([kt / kt.mean(), kr / kr.mean()])
        rows = [r for r in recovery if r["object"] == o.object]
        per = np.array([[r[f"{b}_ratio_{a}"] for b in ("trans", "rot") for a in "xyz"] for r in rows])
        true = np.array([rows[0][f"{b}_true_ratio_{a}"] for b in ("trans", "rot") for a in "xyz"]) if rows else None
        real = np.array([rows[0][f"{b}_realised_ratio_{a}"] for b in ("trans", "rot") for a in "xyz"]) if rows else None
        x = np.arange(6)
        sd = per.std(axis=0, ddof=1) if len(per) > 1 else np.zeros(6)
        ax.bar(x, pooled, yerr=sd, color=["#4c72b0"] * 3 + ["#dd8452"] * 3, capsize=3, label="learned (eq. 9)")
        if true is not None:
            ax.plot(x, true, "k_", markersize=18, markeredgewidth=2, label="commanded truth")
            ax.plot(x, real, "o", color="#55a868", markersize=5, label="realised (static probe)")
        ax.set_xticks(x, _AXES)
        ax.set_title(_LABEL.get(o.object, o.object), fontsize=10)
        ax.axhline(1.0, color="0.7", lw=0.8, zorder=0)
    axes[0][0].set_ylabel("relative stiffness k / mean(k)")
    axes[0][0].legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    return fig


def robustness_figure(summary: list[dict[str, Any]]):
    """Displacement (mean ± SD) and drop rate per object and condition."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    objs = list(dict.fromkeys(r["object"] for r in summary))
    conds = list(dict.fromkeys((r["stiffness"], r["boundary"]) for r in summary))
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 3.4))
    w = 0.8 / len(conds)
    colors = ["#4c72b0", "#9db4d8", "#dd8452", "#f0c09e"]
    for j, (st, b) in enumerate(conds):
        rows = [next(r for r in summary if r["object"] == o and r["stiffness"] == st and r["boundary"] == b)
                for o in objs]
        x = np.arange(len(objs)) + (j - (len(conds) - 1) / 2) * w
        label = f"{st}, boundary {b}"
        a1.bar(x, [r["displacement_mm_mean"] for r in rows], w, yerr=[r["displacement_mm_sd"] for r in rows],
               capsize=2, color=colors[j % 4], label=label)
        a2.bar(x, [100 * r["drop_rate"] for r in rows], w, color=colors[j % 4], label=label)
    for ax in (a1, a2):
        ax.set_xticks(np.arange(len(objs)), [_LABEL.get(o, o) for o in objs], fontsize=8)
    a1.set_ylabel("largest displacement [mm]")
    a2.set_ylabel("dropped [%]")
    a1.legend(fontsize=7)
    fig.tight_layout()
    return fig


def _csv(rows: list[dict[str, Any]]) -> bytes:
    buf = io.StringIO()
    if rows:
        w = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
        w.writeheader()
        for r in rows:
            w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})
    return buf.getvalue().encode()


def _recovery_tables(spec, recovery: list[dict[str, Any]]) -> list[str]:
    lines = ["| object | block | ratio x (commanded; realised) | ratio y | ratio z | order right | angle soft, deg "
             "| angle mid, deg | angle stiff, deg |", "|---|---|---|---|---|---|---|---|---|"]
    for o in spec.objects:
        rows = [r for r in recovery if r["object"] == o.object]
        if not rows:
            continue
        for block in ("trans", "rot"):
            cells = []
            for a in "xyz":
                m, s = mean_sd(r[f"{block}_ratio_{a}"] for r in rows)
                cells.append(f"{_fmt(m, s)} ({rows[0][f'{block}_true_ratio_{a}']:.2f}; "
                             f"{rows[0][f'{block}_realised_ratio_{a}']:.2f})")
            order = np.mean([r[f"{block}_order_ok"] for r in rows])
            angles = [_fmt(*mean_sd(r[f"{block}_angle_{k}_deg"] for r in rows), digits=1) for k in ("soft", "mid", "stiff")]
            lines.append(f"| {_LABEL.get(o.object, o.object)} | {'translation' if block == 'trans' else 'rotation'} | "
                         + " | ".join(cells) + f" | {100 * order:.0f} % of {len(rows)} | " + " | ".join(angles) + " |")
    return lines


def _spec_table(spec) -> list[str]:
    lines = ["| object | k_t x, y, z [N/m] | k_r x, y, z [N·m/rad] | workspace: K (BIC), L_thresh | samples (eq. 9 / eq. 10) |",
             "|---|---|---|---|---|"]
    for o in spec.objects:
        s, w = o.stiffness, o.workspace
        lines.append(f"| {_LABEL.get(o.object, o.object)} | {', '.join(f'{v:.0f}' for v in s.k_trans)} | "
                     f"{', '.join(f'{v:.4f}' for v in s.k_rot)} | {w.n_components}, {w.log_threshold:.2f} | "
                     f"{s.samples} / {w.samples} |")
    return lines


def _robustness_table(summary: list[dict[str, Any]]) -> list[str]:
    lines = ["| object | stiffness | boundary stiffening | largest displacement, mm | largest rotation, deg | dropped "
             "| time stiffened |", "|---|---|---|---|---|---|---|"]
    for r in summary:
        lines.append(f"| {_LABEL.get(r['object'], r['object'])} | {r['stiffness']} | {r['boundary']} | "
                     f"{_fmt(r['displacement_mm_mean'], r['displacement_mm_sd'], 1)} | "
                     f"{_fmt(r['rotation_deg_mean'], r['rotation_deg_sd'], 1)} | {100 * r['drop_rate']:.0f} % of {r['n']} | "
                     f"{100 * r['stiffened_share']:.0f} % |")
    return lines


def write_report(result: dict[str, Any], spec, out: Path) -> dict[str, Path]:
    """Write ``report.md``, ``grasp.csv`` (per trial), ``recovery.csv`` (per demo), ``grasp.json`` and the figures."""
    from lfdpipe.io import atomic_write_bytes, write_json
    from lfdpipe.report.figures import save_figure

    out = Path(out)
    paths = {"md": out / "report.md", "csv": out / "grasp.csv", "recovery": out / "recovery.csv",
             "json": out / "grasp.json", "stiffness_figure": out / "figures" / "relative_stiffness.png",
             "robustness_figure": out / "figures" / "robustness.png"}
    save_figure(stiffness_figure(spec, result["recovery"]), paths["stiffness_figure"])
    save_figure(robustness_figure(result["summary"]), paths["robustness_figure"])
    atomic_write_bytes(paths["csv"], _csv(result["trials"]))
    atomic_write_bytes(paths["recovery"], _csv(result["recovery"]))
    write_json(paths["json"], {k: v for k, v in result.items() if k != "trials"})
    p = result["provenance"]["options"]
    n_demos = len(result["recovery"])
    md = [
        "# Robust grasping: relative stiffness (eq. 9) and workspace (eq. 10)",
        "",
        "Li, Yin, Tahara & Billard (ICRA 2014), issue 16 (a), on the simulated three-finger hand "
        "(docs/hand-world.md); method and choices in docs/object-impedance.md. Written by "
        "`lfdpipe evaluate grasp` (`make grasp`).",
        "",
        "## The learned spec (`lfdpipe.grasp/1`)",
        "",
        *_spec_table(spec),
        "",
        "![relative stiffness](figures/relative_stiffness.png)",
        "",
        "*Relative stiffness per object and direction (the paper's Figs. 6–9): bars, eq. 9 on all of an object's "
        "perturbed demonstrations (k / mean(k) per block, reference frame); error bars, ± SD of eq. 9 on each "
        "demonstration alone; black marks, the demonstrator's commanded stiffness; green dots, the stiffness the "
        "simulated grasp realises for it (a static push and twist per axis).*",
        "",
        f"## Recovery of the commanded stiffness (eq. 9 per demonstration, {n_demos} demonstrations)",
        "",
        "Ratios k / mean(k) of the learned diagonal, mean ± SD over the demonstrations (the commanded ratio in "
        "parentheses, then the ratio the simulated grasp realises for it); *order right*: the three axes ranked as "
        "the commanded truth ranks them; *angle*: between the truth's soft / middle / stiff reference axis and the "
        "learned eigenvector of the same rank.",
        "",
        *_recovery_tables(spec, result["recovery"]),
        "",
        f"## Robustness ({p['n']} random perturbations per object and condition)",
        "",
        f"A constant force of {p['eval_force_n']:g} N in a random direction at a random point within the grasp "
        f"radius of the reference point, held {p['eval_s']:g} s, from the same settled grasp (seed {p['seed']}); "
        f"*dropped*: displaced more than {1e3 * p['drop_m']:.0f} mm or a fingertip off for more than 50 ms. "
        f"*isotropic*: every axis at the mean of the learned diagonal. Boundary stiffening: below the workspace "
        f"GMM's L_thresh the stiffness is scaled up to {1 + p['boundary_gain']:g}× over "
        f"{p['boundary_width']:g} of log-likelihood (damping by the square root). Mean ± SD over the trials.",
        "",
        *_robustness_table(result["summary"]),
        "",
        "![robustness](figures/robustness.png)",
        "",
        "Per trial: `grasp.csv`; per demonstration: `recovery.csv`; everything: `grasp.json`.",
        "",
    ]
    atomic_write_bytes(paths["md"], "\n".join(md).encode())
    return paths
