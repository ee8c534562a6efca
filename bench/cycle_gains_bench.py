"""The stir's learned gains and phase lead over seeds: what the fit learns, and what it changes in a replay.

For every (seed, stirring arm), ``lfdpipe run`` of ``pipelines/stirring.toml`` (right) or
``stirring_left.toml`` (left) with that seed up to ``fit``, in a temporary folder; then ``fit`` again with
``[cycle] fit_gains = false`` and ``fit_lead = false`` (the spec as before the gains were learned: the
``[cycle]`` gains, the lead of 0.1 s of travel). Per run: the fitted k_r, k_z (source, pooled R²), the drag
(``tangential_force_n``), the lead it asks for and the one used (``lfdpipe.fsm.runtime.cycle_lead_m``).
With ``--setups N``, both specs replayed on setups 0..N−1 (``draw_setups(20, 1015, side)[i]``, ``seed=i``,
mode ``stiff_hold``): coverage, rounds, the stirring arm's timeouts, mean ± SD over the setups.

Run: ``python -m bench.cycle_gains_bench --out reports/bench/cycle_gains.md`` (default seeds 0–2 right and 0
left, 5 setups: ≈ 40 replays, ≈ 20 min on 2 shared cores).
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
PIPELINE = {"right": "stirring.toml", "left": "stirring_left.toml"}


def fit_pair(tmp: Path, seed: int, side: str) -> tuple[dict, dict]:
    """The learned spec and the one with the config's gains and lead, of one seed and stirring arm."""
    folder = tmp / f"s{seed}_{side}"
    folder.mkdir(parents=True)
    learned, before = folder / "learned.toml", folder / "before.toml"
    learned.write_text(f'[pipeline]\nextends = "{REPO / "pipelines" / PIPELINE[side]}"\n'
                       + "".join(f'{k} = "{folder / k}"\n' for k in ("raw", "work", "processed", "reports"))
                       + f"[source]\nseed = {seed}\n")
    before.write_text(f'[pipeline]\nextends = "{learned}"\nprocessed = "{folder / "before"}"\n'
                      f'reports = "{folder / "reports_before"}"\n[cycle]\nfit_gains = false\nfit_lead = false\n')
    exe = str(Path(sys.executable).parent / "lfdpipe")
    for args in (["run", str(learned), "--until", "fit"], ["run", str(before), "--from", "fit", "--until", "fit"]):
        proc = subprocess.run([exe, "--quiet", *args], cwd=REPO, capture_output=True, text=True)
        if proc.returncode != 0:
            raise RuntimeError((proc.stdout + proc.stderr).strip().splitlines()[-1])
    return (json.loads((folder / "processed" / "fsm.json").read_text()),
            json.loads((folder / "before" / "fsm.json").read_text()))


def gains_row(seed: int, side: str, doc: dict) -> tuple[list, dict]:
    from lfdpipe.fsm.runtime import CYCLE_LEAD_S, cycle_lead_m
    from lfdpipe.fsm.spec import ArmsSpec

    spec = ArmsSpec.from_dict(doc)
    (c,) = spec.cycles
    rot = float(spec.arm(c.arm).states[c.state].stiffness.rotational)
    drag_lead = c.tangential_force_n * (1 / c.stiffness[1] + sum(v * v for v in c.tcp_m) / rot)
    v = {"k_r": c.k_radial, "k_z": c.k_axial, "drag": c.tangential_force_n, "drag_lead_mm": 1e3 * drag_lead,
         "travel_mm": 1e3 * CYCLE_LEAD_S * abs(c.omega_rad_s) * c.radius_m, "lead_mm": 1e3 * cycle_lead_m(c, rot)}
    r2 = lambda x: "–" if x is None else f"{x:.2f}"  # noqa: E731
    return [seed, side, f"{c.k_radial:.2f} ({c.k_radial_source}, R² {r2(c.k_radial_r2)})",
            f"{c.k_axial:.2f} ({c.k_axial_source}, R² {r2(c.k_axial_r2)})", f"{c.tangential_force_n:.2f}",
            f"{v['drag_lead_mm']:.1f}", f"{v['travel_mm']:.1f}", f"{v['lead_mm']:.1f}"], v


def replays(doc: dict, side: str, n: int) -> list[dict]:
    from lfdpipe.evaluate.bimanual import draw_setups
    from lfdpipe.fsm.spec import ArmsSpec
    from lfdpipe.replay.arms import replay_arms

    spec, setups = ArmsSpec.from_dict(doc), draw_setups(20, 1015, side)
    out = []
    for i in range(n):
        r = replay_arms(spec, setups[i], seed=i, mode="stiff_hold")
        out.append({"coverage": r["coverage"], "rounds": r["rounds"], "timeouts": r["arms"][side]["timeouts"]})
    return out


def _msd(values) -> str:
    a = np.asarray(values, dtype=float)
    return f"{a.mean():.2f} ± {a.std(ddof=1) if a.size > 1 else 0.0:.2f}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=REPO / "reports" / "bench" / "cycle_gains.md")
    parser.add_argument("--right", type=int, nargs="*", default=[0, 1, 2], help="seeds, right arm stirring")
    parser.add_argument("--left", type=int, nargs="*", default=[0], help="seeds, left arm stirring")
    parser.add_argument("--setups", type=int, default=5, help="replays per spec (0: none)")
    args = parser.parse_args()
    start = time.perf_counter()
    rows, values, replay_rows = [], [], []
    with tempfile.TemporaryDirectory(prefix="lfdpipe-cycle-gains-bench-") as tmp:
        for side, seeds in (("right", args.right), ("left", args.left)):
            for seed in seeds:
                learned, before = fit_pair(Path(tmp), seed, side)
                row, v = gains_row(seed, side, learned)
                rows.append(row)
                values.append((side, v))
                print(f"  seed {seed} {side}: {row[2:]}", file=sys.stderr, flush=True)
                for name, doc in (("before", before), ("learned", learned)):
                    if args.setups:
                        rs = replays(doc, side, args.setups)
                        replay_rows.append([seed, side, name, _msd([r["coverage"] for r in rs]),
                                            _msd([r["rounds"] for r in rs]), _msd([r["timeouts"] for r in rs])])
    right = [v for s, v in values if s == "right"]
    summary = ("Right arm, mean ± SD over the seeds: " + ", ".join(
        f"{k} {_msd([v[k] for v in right])}" for k in ("k_r", "k_z", "drag", "drag_lead_mm", "travel_mm", "lead_mm"))
        if len(right) > 1 else "")
    parts = ["# The stir's learned gains and phase lead over seeds", "",
             machine(["mujoco", "numpy", "scipy"]) + f" Wall time {(time.perf_counter() - start) / 60:.1f} min.", "",
             __doc__.split("\n\n", 1)[1].rsplit("\n\nRun:", 1)[0], "",
             table(["seed", "stirring arm", "k_r [1/s]", "k_z [1/s]", "drag [N]", "drag's lead [mm]",
                    "0.1 s travel [mm]", "lead used [mm]"], rows), "", summary, ""]
    if replay_rows:
        parts += [table(["seed", "stirring arm", "spec", "coverage", "rounds", "timeouts"], replay_rows), ""]
    write_report(args.out, "\n".join(parts))


if __name__ == "__main__":
    main()
