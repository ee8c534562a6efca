"""Arm dominance and the learned two-arm skill over seeds: does the pipeline find the arm that stirs, in both of
the paper's phases, and does the spec it learns stir on unseen setups?

For every seed and both phases (``[source] active_arm`` right, then left), ``lfdpipe run --until fit`` of
``pipelines/stirring.toml`` with that seed and phase, in a temporary folder: the stirring world records
6 demonstrations, and the chain runs to the spec of both arms. The learning stages never read the
ground truth (who stirs); this benchmark compares with it:

- **leader**: the arm that leads the most joint states (by aligned duration) — right, left or none;
- **correct**: the true stirring arm leads some joint states and the other arm none, and every coupling
  of the spec makes the holding arm follow the stirring arm;
- **led share**: the share of the aligned clock in joint states the stirring arm leads;
- **states** per arm and the **couplings** of the spec;
- then the spec as learned (mode ``coupled``) on the first ``--setups`` unseen setups of ``lfdpipe evaluate
  bimanual`` (``draw_setups(n, 1015, phase)``): the share of setups where the gripper closed on the rim and
  where both machines completed, the rounds stirred (the cycle asks the demonstrations' mean), the wall
  coverage, the bowl's displacement during the stir and the peak force on the stirring arm's wrist, each the
  mean over that run's setups.

Run: ``python -m bench.dominance_bench --out reports/bench/dominance.md`` (default seeds 0-4: 10 runs,
8 setups each).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from bench.common import machine, table, write_report

REPO = Path(__file__).resolve().parents[1]
OTHER = {"right": "left", "left": "right"}


def run_one(tmp: Path, seed: int, active: str, setups: int = 8) -> dict:
    """One pipeline run; its leader, correctness, led share, states and couplings."""
    from lfdpipe.io import read_parquet

    folder = tmp / f"s{seed}_{active}"
    folder.mkdir(parents=True)
    pipeline = folder / "stirring.toml"
    pipeline.write_text(f'[pipeline]\nextends = "{REPO / "pipelines" / "stirring.toml"}"\n'
                        + "".join(f'{k} = "{folder / k}"\n' for k in ("raw", "work", "processed", "reports"))
                        + f'[source]\nseed = {seed}\nactive_arm = "{active}"\n')
    start = time.perf_counter()
    proc = subprocess.run([str(Path(sys.executable).parent / "lfdpipe"), "--quiet", "run", str(pipeline),
                           "--until", "fit"], cwd=REPO, capture_output=True, text=True)
    if proc.returncode != 0:
        return {"seed": seed, "active": active, "error": (proc.stdout + proc.stderr).strip().splitlines()[-1]}
    _, meta = read_parquet(folder / "work" / "dominance.parquet")
    joint = meta["joint_states"]
    total = max(s["end_index"] for s in joint)
    led = {arm: sum(s["end_index"] - s["start_index"] for s in joint if s["leader"] == arm) / total
           for arm in ("right", "left")}
    spec = json.loads((folder / "processed" / "fsm.json").read_text())
    couplings = [(c["active"], c["passive"]) for c in spec["couplings"]]
    leader = max(led, key=led.get) if max(led.values()) > 0 else "none"
    correct = led[active] > 0 and led[OTHER[active]] == 0 and bool(couplings) and all(
        c == (active, OTHER[active]) for c in couplings)
    return {"seed": seed, "active": active, "leader": leader, "correct": correct, "led_share": led[active],
            "states": {a["name"]: len(a["skill"]["states"]) for a in spec["arms"]}, "couplings": couplings,
            "cycles": len(spec.get("cycles", [])), "replay": replay_summary(spec, active, setups),
            "seconds": time.perf_counter() - start, "error": None}


REPLAY_KEYS = ("grasped", "completed", "rounds", "coverage", "bowl_displacement_mm", "peak_force_active_n")


def replay_summary(spec: dict, active: str, setups: int) -> dict | None:
    """The spec as learned (mode ``coupled``) on the first ``setups`` unseen setups: the mean of each of
    :data:`REPLAY_KEYS` over them (None for ``setups`` = 0)."""
    from lfdpipe.evaluate.bimanual import draw_setups, evaluate_bimanual

    if setups <= 0:
        return None
    rows = evaluate_bimanual(spec, draw_setups(setups, 1015, active), modes=("coupled",))
    return {k: float(np.mean([r[k] for r in rows])) for k in REPLAY_KEYS}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=REPO / "reports" / "bench" / "dominance.md")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    parser.add_argument("--setups", type=int, default=8, help="unseen setups the learned spec is replayed on (0: none)")
    args = parser.parse_args()
    start = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="lfdpipe-dominance-bench-") as tmp:
        runs = [run_one(Path(tmp), seed, active, args.setups) for seed in args.seeds for active in ("right", "left")]
        for r in runs:
            print(f"  seed {r['seed']} {r['active']}: {r.get('leader', r['error'])}", file=sys.stderr, flush=True)
    ok = [r for r in runs if not r["error"]]
    rows = [[r["seed"], r["active"], r.get("leader", "–"), "yes" if r.get("correct") else "no",
             f"{r['led_share']:.2f}" if not r["error"] else "–",
             " / ".join(f"{k} {v}" for k, v in r.get("states", {}).items()) or "–",
             ", ".join(f"{a}→{p}" for a, p in r.get("couplings", [])) or "none",
             f"{r.get('seconds', 0):.0f}", r["error"] or ""] for r in runs]
    n_correct = sum(bool(r.get("correct")) for r in ok)
    n_wrong = sum(r.get("leader") == OTHER[r["active"]] for r in ok)
    n_none = sum(r.get("leader") == "none" for r in ok)
    shares = np.array([r["led_share"] for r in ok]) if ok else np.zeros(1)
    summary = (f"Correct in **{n_correct} of {len(runs)}** runs (the stirring arm leads and the holding arm is "
               f"coupled to it); the holding arm led in {n_wrong}, no arm led in {n_none}"
               f"{'' if len(ok) == len(runs) else f', {len(runs) - len(ok)} failed'}. The stirring arm leads "
               f"{shares.mean():.2f} ± {shares.std():.2f} of the aligned clock (mean ± SD over the runs).")
    replayed = [r for r in ok if r.get("replay")]
    replay_lines = []
    if replayed:
        def over_runs(key: str, scale: float = 1.0, fmt: str = ".2f") -> str:
            v = np.array([r["replay"][key] for r in replayed]) * scale
            return f"{v.mean():{fmt}} ± {v.std():{fmt}}"

        replay_lines = [
            f"The spec as learned, mode `coupled`, on {args.setups} unseen setups per run (mean ± SD over the "
            f"{len(replayed)} runs of each run's mean): gripper closed on {over_runs('grasped', 100, '.0f')} % of the "
            f"setups, completed {over_runs('completed', 100, '.0f')} %, rounds {over_runs('rounds')}, coverage "
            f"{over_runs('coverage', 1, '.3f')}, bowl displacement {over_runs('bowl_displacement_mm', 1, '.1f')} mm, "
            f"peak force on the stirring wrist {over_runs('peak_force_active_n', 1, '.1f')} N.", "",
            table(["seed", "stirring arm", "cycles", "grasped", "completed", "rounds", "coverage",
                   "bowl displacement [mm]", "peak active force [N]"],
                  [[r["seed"], r["active"], r["cycles"], f"{100 * r['replay']['grasped']:.0f} %",
                    f"{100 * r['replay']['completed']:.0f} %", f"{r['replay']['rounds']:.2f}",
                    f"{r['replay']['coverage']:.3f}", f"{r['replay']['bowl_displacement_mm']:.1f}",
                    f"{r['replay']['peak_force_active_n']:.1f}"] for r in replayed]), ""]
    text = "\n".join([
        "# Arm dominance over seeds (the stirring world, both phases)", "",
        machine(["mujoco", "numpy", "scikit-learn"]) + f" Wall time {(time.perf_counter() - start) / 60:.1f} min.", "",
        __doc__.split("\n\n", 1)[1].rsplit("\n\nRun:", 1)[0], "",
        summary, "",
        table(["seed", "stirring arm", "leader", "correct", "led share", "states", "couplings (active→passive)",
               "time [s]", "error"], rows), "", *replay_lines])
    write_report(args.out, text)


if __name__ == "__main__":
    main()
