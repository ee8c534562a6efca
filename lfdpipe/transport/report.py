"""The joint-transport report: the paper's Fig. 7–9 for one run and the tables over every run.

Figures (PNG, no timestamps: the same runs give the same bytes): Fig. 7, the ball's path in the table frame
with the table's border and the goal, for scenario 0 in the paper's mode and in the passive follower;
Fig. 8, the two vision-controlled DOF of the robot's grip (z relative to the start, φ_x); Fig. 9, the roll
torque τ_x and the vertical force F_z at the robot's grip (untared: F_z is the weight the robot carries).
"""

from __future__ import annotations

import io
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["figures", "rows_to_csv", "to_markdown"]

LABELS = {"vision_haptics": "vision + haptics (the paper's)", "passive_follower": "passive follower (haptics only)",
          "vision_only": "vision only (stiff)", "equal": "equal collaboration",
          "equal_compliant": "equal collaboration, compliant robot"}


def _save(fig, path: Path) -> Path:
    import matplotlib.pyplot as plt

    from lfdpipe.io import atomic_write_bytes

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100, metadata={"Software": None})
    plt.close(fig)
    return atomic_write_bytes(path, buf.getvalue())


def figures(traces: Mapping[tuple[int, str], Any], spec, folder: Path) -> dict[str, Path]:
    """Fig. 7, 8, 9 from the traces of scenario 0 (keys ``(0, mode)``) → ``folder``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from lfdpipe.sim.transport.world import WorldConfig

    tab = WorldConfig().table
    lx, ly = tab.length_m / 2, tab.width_m / 2
    goal = spec.vision.goal_m
    out = {}
    modes = [m for m in ("vision_haptics", "passive_follower") if (0, m) in traces]
    fig, axes = plt.subplots(1, len(modes), figsize=(5.2 * len(modes), 3.6), squeeze=False)
    for ax, mode in zip(axes[0], modes):
        tr = traces[(0, mode)]
        ok = tr.camera_visible
        ax.plot(tr.camera_ball[ok, 0], tr.camera_ball[ok, 1], ".", ms=2, color="tab:blue", label="camera")
        ax.plot(tr.ball_table[:, 0], tr.ball_table[:, 1], "-", lw=0.8, color="k", alpha=0.6, label="true")
        ax.plot([-lx, lx, lx, -lx, -lx], [-ly, -ly, ly, ly, -ly], "r-", lw=1.5, label="table border")
        ax.plot([goal[0]], [goal[1]], "g+", ms=12, mew=2, label="goal")
        ax.set_xlim(-lx - 0.1, lx + 0.1)
        ax.set_ylim(-ly - 0.1, ly + 0.1)
        ax.set_aspect("equal")
        ax.set_xlabel("x, table frame [m] (towards the partner)")
        ax.set_ylabel("y [m]")
        fell = "kept" if tr.ball_kept else f"fell at {tr.t_fell:.1f} s"
        ax.set_title(f"{LABELS[mode]}: ball {fell}", fontsize=9)
    axes[0][0].legend(fontsize=7, loc="lower left")
    fig.suptitle("Fig. 7: ball path in the table frame, scenario 0", fontsize=10)
    fig.tight_layout()
    out["fig7"] = _save(fig, folder / "fig7_ball_path.png")

    tr = traces.get((0, "vision_haptics"))
    if tr is not None:
        rear = "rear" if tr.kinds["rear"] == "robot" else "front"
        fig, ax = plt.subplots(2, 1, figsize=(8, 4.6), sharex=True)
        ax[0].plot(tr.t, tr.hand[rear][:, 2] - tr.hand[rear][0, 2], color="tab:blue", label="z (grip height)")
        ax[0].plot(tr.t, tr.status[rear]["z_d"] - tr.hand[rear][0, 2], color="tab:blue", lw=0.6, alpha=0.5,
                   label="z_d (vision PD)")
        ax[0].set_ylabel("z − z₀ [m]")
        ax[0].legend(fontsize=7)
        ax[1].plot(tr.t, tr.hand[rear][:, 3], color="tab:green", label="φ_x")
        ax[1].plot(tr.t, tr.status[rear]["phi_x_d"], color="tab:green", lw=0.6, alpha=0.5, label="φ_x,d")
        ax[1].set_ylabel("φ_x [rad]")
        ax[1].set_xlabel("t [s]")
        ax[1].legend(fontsize=7)
        fig.suptitle("Fig. 8: the vision-controlled DOF of the robot's grip, scenario 0", fontsize=10)
        fig.tight_layout()
        out["fig8"] = _save(fig, folder / "fig8_vision_dofs.png")

        fig, ax = plt.subplots(2, 1, figsize=(8, 4.6), sharex=True)
        w = tr.wrench_walking[rear]
        ax[0].plot(tr.t, w[:, 3], color="tab:purple")
        ax[0].axhline(float(w[:, 3].mean()), color="k", lw=0.8, ls="--", label=f"mean {w[:, 3].mean():.2f} N·m")
        ax[0].set_ylabel("τ_x [N·m]")
        ax[0].legend(fontsize=7)
        fz = -tr.wrench[rear][:, 2]
        ax[1].plot(tr.t, fz, color="tab:orange")
        ax[1].axhline(float(fz.mean()), color="k", lw=0.8, ls="--", label=f"mean {fz.mean():.1f} N")
        ax[1].set_ylabel("F_z [N] (carried)")
        ax[1].set_xlabel("t [s]")
        ax[1].legend(fontsize=7)
        fig.suptitle("Fig. 9: roll torque and vertical force at the robot's grip, scenario 0", fontsize=10)
        fig.tight_layout()
        out["fig9"] = _save(fig, folder / "fig9_wrench.png")
    return out


def _fmt(value: Any, digits: int = 3) -> str:
    if value is None or (isinstance(value, float) and not np.isfinite(value)):
        return ""
    if isinstance(value, bool):
        return "1" if value else "0"
    if isinstance(value, float):
        return f"{value:.{digits}f}"
    return str(value)


def rows_to_csv(rows: Sequence[dict]) -> str:
    """The per-run table as CSV (the :data:`~lfdpipe.transport.evaluate.COLUMNS`, fixed decimals)."""
    from lfdpipe.transport.evaluate import COLUMNS

    lines = [",".join(COLUMNS)]
    for r in rows:
        lines.append(",".join(_fmt(r[c], 4) for c in COLUMNS))
    return "\n".join(lines) + "\n"


def _ms(s: Mapping[str, float], digits: int = 3, scale: float = 1.0) -> str:
    if not s["n"]:
        return "–"
    return f"{s['mean'] * scale:.{digits}f} ± {s['sd'] * scale:.{digits}f}"


def to_markdown(summary: Mapping[str, Any], rows: Sequence[dict], prov: Mapping[str, Any], spec, traces,
                reports: Path) -> str:
    """The report (``report.md``): the spec used, the table over every run, the figures."""
    sp = prov["spec_provenance"]
    cfg = prov["config"]
    n = max(s["runs"] for s in summary.values())
    lines = ["# Joint transport with vision and haptics (Agravante et al., ICRA 2014)", "",
             f"`{prov['command']}`: {n} random runs × {len(summary)} modes, {cfg['duration_s']:g} s each "
             f"(seed {cfg['seed']}); the spec `{prov['spec']}` (written by {sp['lfdpipe_version']}, "
             f"{sp['pipeline']}). Method, choices and the world: `docs/joint-transport.md`.", "",
             f"Every run: a random partner plan (stand, forward, turns, stops), the ball's start in "
             f"x ∈ {cfg['ball_x_m']}, y ∈ {cfg['ball_y_m']} m (table frame), 0–{cfg['pushes']} pushes of "
             f"{cfg['push_speed_m_s'][0]:g}–{cfg['push_speed_m_s'][1]:g} m/s on the ball, the robot's walking "
             f"disturbance × {cfg['gait_scale'][0]:g}–{cfg['gait_scale'][1]:g}. The same scenarios in every mode. "
             f"Goal of the robot: {list(spec.vision.goal_m)} m; in the equal-collaboration modes the partner keeps "
             f"the ball at their own goal {cfg['partner_goal_offset_m']:g} m away (drawn direction); "
             f"`equal_compliant` scales the robot's z and φ_x stiffness and damping by {cfg['compliance']:g}.", "",
             "| mode | ball kept (95 % CI) | ball RMS to the robot's goal [m] | to the partner's goal [m] "
             "| partner mean force [N] | partner peak force [N] "
             "| robot's weight share | robot F_z [N] | robot τ_x [N·m] | progress of the partner's plan |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for mode, s in summary.items():
        k = s["ball_kept"]
        lines.append(f"| {LABELS.get(mode, mode)} | {100 * k['share']:.0f} % ({100 * k['low']:.0f}–"
                     f"{100 * k['high']:.0f} %) | {_ms(s['ball_rms_m'])} | {_ms(s['ball_rms_partner_goal_m'])} | "
                     f"{_ms(s['partner_mean_n'], 1)} | "
                     f"{_ms(s['partner_peak_n'], 1)} | {_ms(s['robot_weight_share'], 2)} | {_ms(s['robot_fz_n'], 1)}"
                     f" | {_ms(s['robot_tx_nm'], 2)} | {_ms(s['progress'], 2)} |")
    lines += ["", "Mean ± SD over runs. Ball RMS: while the ball is on the table (a run ends when it falls). "
              "Partner force: norm of the tared interaction force at the partner's hands. Weight share: the "
              "robot's mean vertical force over the weight of table and ball (the paper: F_z ≈ 12 N). Progress: "
              "the table's path over the distance the partner's plan would cover.", ""]
    by = {(r["scenario"], r["mode"]): r for r in rows}
    scen = sorted({r["scenario"] for r in rows})
    if "vision_haptics" in summary and "passive_follower" in summary:
        both = sum(by[(i, "vision_haptics")]["ball_kept"] and not by[(i, "passive_follower")]["ball_kept"]
                   for i in scen)
        worse = sum(by[(i, "passive_follower")]["ball_kept"] and not by[(i, "vision_haptics")]["ball_kept"]
                    for i in scen)
        lines += [f"Paired: the vision task keeps the ball where the passive follower drops it in {both} of "
                  f"{len(scen)} scenarios, and drops it where the follower keeps it in {worse}.", ""]
    rel = {k: Path("figures") / p.name for k, p in
           ((k, Path(v)) for k, v in {"fig7": "fig7_ball_path.png", "fig8": "fig8_vision_dofs.png",
                                     "fig9": "fig9_wrench.png"}.items())}
    lines += ["## Figures (scenario 0, one run of the distribution above)", "",
              f"![Fig. 7]({rel['fig7'].as_posix()})", "", f"![Fig. 8]({rel['fig8'].as_posix()})", "",
              f"![Fig. 9]({rel['fig9'].as_posix()})", "",
              "Per-run values: `runs.csv`; the summary, scenarios and provenance: `summary.json`."]
    learned = [name for name in ("transport_fsm.md", "primitives.md") if (reports / name).is_file()]
    if learned:
        lines += ["", "The learning half (the spec's origin): "
                  + ", ".join(f"[{name}]({name})" for name in learned) + "."]
    lines.append("")
    return "\n".join(lines)
