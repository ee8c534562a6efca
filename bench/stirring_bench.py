"""Stirring world: teacher demonstrations per seed, their process metrics and the passive arm's reaction.

For each seed, ``simulate_stirring_demos(n, seed)`` records ``n`` demonstrations (one process); every
recording is then read back: its ground truth (``/lfd/metrics``, the phases) and both arms' wrench
streams, from which the passive arm's horizontal sensed force during ``stir`` (0.5 s inside either end)
is compared with minus the active arm's: the ratio of their mean magnitudes and the correlation of
their x and y components. Mean ± SD over all demonstrations, and per active arm.

Run: ``python -m bench.stirring_bench --out reports/bench/stirring.md`` (defaults: seed 0 with n = 12,
seeds 1 and 2 with n = 6: 24 demos, 12 per role).
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np

from bench.common import machine, table, write_report

_COLUMNS = [("wall_s", "wall-clock per demo, s"), ("duration_s", "simulated duration, s"),
            ("stir_s", "stir phase, s"), ("coverage", "coverage"), ("angular", "angular coverage"),
            ("rounds", "rounds"), ("disp_mm", "bowl displacement (max, stir), mm"),
            ("rot_deg", "bowl rotation (max, stir), deg"), ("mean_wall", "mean wall force, N"),
            ("force_ratio", "mean wall force / set-point"), ("peak_wall", "peak wall force, N"),
            ("contact", "contact share of stir steps"), ("peak_active", "peak sensed force, active arm, N"),
            ("peak_passive", "peak sensed force, passive arm, N"),
            ("react_ratio", "passive / active horizontal sensed force"),
            ("react_corr", "correlation passive vs. minus active (x, y mean)")]


def _horizontal_forces(path: str, epoch_ns: int) -> dict[str, np.ndarray]:
    from lfdpipe.ros2.decoded import read_decoded

    out: dict[str, list] = {"right": [], "left": []}
    for m in read_decoded(path, ["/lwr_right/ee_wrench", "/lwr_left/ee_wrench"]).messages:
        stamp = m.msg.header.stamp
        t = (stamp.sec * 1_000_000_000 + stamp.nanosec - epoch_ns) / 1e9
        out[m.topic.split("/")[1][len("lwr_"):]].append((t, m.msg.wrench.force.x, m.msg.wrench.force.y))
    return {k: np.array(v) for k, v in out.items()}


def measure(n: int, seed: int, out_dir: Path) -> list[dict]:
    from lfdpipe.sim.stirring.demos import simulate_stirring_demos
    from lfdpipe.sim.stirring.recording import read_stirring_ground_truth

    rows = []
    for r in simulate_stirring_demos(n, seed, out_dir):
        gt = read_stirring_ground_truth(r.path)
        s0, s1 = next((a, b) for label, a, b in gt.segments() if label == "stir")
        forces = _horizontal_forces(r.path, gt.epoch_ns)
        passive = "left" if r.active_arm == "right" else "right"
        ts = np.linspace(s0 + 0.5, s1 - 0.5, 500)
        fa, fp = ([np.interp(ts, forces[s][:, 0], forces[s][:, k]) for k in (1, 2)] for s in (r.active_arm, passive))
        ratio = np.mean(np.hypot(*fp)) / np.mean(np.hypot(*fa))
        corr = np.mean([np.corrcoef(-fa[k], fp[k])[0, 1] for k in (0, 1)])
        m = r.metrics
        rows.append({"seed": seed, "index": r.index, "active": r.active_arm, "wall_s": r.wall_s,
                     "duration_s": r.duration_s, "stir_s": m["stir_duration_s"], "coverage": m["coverage"],
                     "angular": m["angular_coverage"], "rounds": m["rounds"],
                     "rounds_ok": m["rounds_completed"] == gt.scenario["teacher"]["n_rounds"],
                     "disp_mm": 1e3 * m["bowl_displacement_m"], "rot_deg": m["bowl_rotation_deg"],
                     "mean_wall": m["mean_wall_force_n"],
                     "force_ratio": m["mean_wall_force_n"] / gt.scenario["teacher"]["force_n"],
                     "peak_wall": m["peak_wall_force_n"], "contact": m["contact_share"],
                     "peak_active": m[f"peak_force_{r.active_arm}_n"], "peak_passive": m[f"peak_force_{passive}_n"],
                     "react_ratio": float(ratio), "react_corr": float(corr)})
    return rows


def _stat(rows: list[dict], key: str) -> str:
    v = np.array([r[key] for r in rows], dtype=float)
    return f"{v.mean():.3g} ± {v.std(ddof=1):.2g}" if v.size > 1 else f"{v.mean():.3g}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="reports/bench/stirring.md")
    parser.add_argument("--runs", default="0:12,1:6,2:6", help="seed:n pairs, comma-separated")
    args = parser.parse_args()
    rows: list[dict] = []
    with tempfile.TemporaryDirectory() as tmp:
        for pair in args.runs.split(","):
            seed, n = (int(v) for v in pair.split(":"))
            rows += measure(n, seed, Path(tmp) / f"seed{seed}")
    groups = [("all", rows)] + [(f"{s} active", [r for r in rows if r["active"] == s]) for s in ("right", "left")]
    body = [[label] + [_stat(g, key) for _label, g in groups] for key, label in _COLUMNS]
    per_demo = [[r["seed"], r["index"], r["active"], f"{r['wall_s']:.2f}", f"{r['duration_s']:.1f}",
                 f"{r['coverage']:.3f}", f"{r['rounds']:.2f}", f"{r['disp_mm']:.1f}", f"{r['rot_deg']:.2f}",
                 f"{r['mean_wall']:.2f}", f"{r['react_ratio']:.3f}"] for r in rows]
    text = "\n\n".join([
        "# Stirring world benchmark",
        machine(["mujoco", "numpy"]),
        f"Runs (seed:n) {args.runs}: {len(rows)} demonstrations, one process. Every demo completed its drawn "
        f"number of rounds: {all(r['rounds_ok'] for r in rows)}.",
        table(["quantity"] + [f"{label} (n = {len(g)})" for label, g in groups], body),
        table(["seed", "demo", "active", "wall s", "sim s", "coverage", "rounds", "disp mm", "rot deg",
               "wall force N", "reaction ratio"], per_demo),
    ])
    write_report(args.out, text)
    print(text)


if __name__ == "__main__":
    main()
