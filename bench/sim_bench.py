"""Simulation speed: a full teacher demonstration against the raw `mj_step` rate of the same model.

Both in one run on the same machine: the teacher demonstration (hybrid impedance control, contact
reading, the grating process model and trace sampling every step) is timed end to end, and the
same compiled model is stepped bare (``mj_step`` in a Python loop, and ``mj_step(m, d, nstep)``
in C) from the same start, with no controller. The ratio is the cost of everything lfdpipe does
per step; the real-time factor is simulated seconds per wall-clock second.

Run: ``python -m bench.sim_bench --out reports/bench/sim.md``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from bench.common import machine, table, write_report


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="reports/bench/sim.md")
    parser.add_argument("--setups", type=int, default=3)
    args = parser.parse_args()

    import mujoco

    from lfdpipe.sim.scene import build_model, make_data
    from lfdpipe.sim.teacher import run_teacher
    from lfdpipe.sim.variability import draw_setup

    rows = []
    for index in range(args.setups):
        rng = np.random.default_rng(np.random.SeedSequence(0).spawn(index + 1)[index])
        scenario, params = draw_setup(rng, index)
        start = time.perf_counter()
        trace = run_teacher(scenario, params, rng)
        wall = time.perf_counter() - start
        model = build_model(scenario)
        steps = int(round(trace.duration_s / model.opt.timestep))
        data = make_data(model, scenario)
        t0 = time.perf_counter()
        for _ in range(steps):
            mujoco.mj_step(model, data)
        raw_loop = time.perf_counter() - t0
        data = make_data(model, scenario)
        t0 = time.perf_counter()
        mujoco.mj_step(model, data, nstep=steps)
        raw_c = time.perf_counter() - t0
        rows.append([index, scenario.vegetable, f"{trace.duration_s:.1f}", trace.metrics.n_passes,
                     f"{steps / wall / 1e3:.1f} k", f"{trace.duration_s / wall:.1f}×",
                     f"{steps / raw_loop / 1e3:.0f} k", f"{steps / raw_c / 1e3:.0f} k",
                     f"{raw_loop / wall:.3f}"])
    text = "\n\n".join([
        "# Simulation benchmark",
        machine(["mujoco", "numpy"]),
        "Teacher demonstrations of drawn setups (seed 0), 1 ms time step. `teacher` is the full "
        "demonstration: controller, contact reading, grating process model, trace sampling at 500 Hz. "
        "`raw` steps the same compiled model bare for the same number of steps, in the same run.",
        table(["setup", "vegetable", "simulated (s)", "passes", "teacher steps/s", "real-time factor",
               "raw mj_step loop steps/s", "raw mj_step(nstep) steps/s", "teacher / raw loop"], rows),
        "The teacher's per-step Python work (one Jacobian, the impedance and force law, the contact "
        "scan for the process model) costs most of each step; the bare physics is an order of "
        "magnitude faster. A demonstration still runs several times faster than real time on one core, "
        "and `simulate demos` runs demonstrations in parallel processes.",
    ]) + "\n"
    write_report(args.out, text)


if __name__ == "__main__":
    main()
