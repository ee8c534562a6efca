"""The bulb pipeline's report in one place, ``<reports>/report.md`` (written by ``evaluate bulb``).

The data (the demonstrations and their ingest), the learned spec (``<processed>/bulb.json``: the schedule,
the executor's parameters), Fig. 12 (``figures/bulb_stiffness.png``) and the tables of ``evaluate bulb``
(``<reports>/bulb.md``). Paths are relative to the report; no timings.
"""

from __future__ import annotations

import math
from pathlib import Path

__all__ = ["bulb_report"]


def bulb_report(cfg, spec: dict, ingest: dict | None, evaluation_md: str) -> str:
    """The report's Markdown (module docstring)."""
    from lfdpipe.io import shown_path

    st, ex, le = spec["stiffness"], spec["executor"], spec["learning"]
    demos = ingest["demos"] if ingest else []
    lines = [f"# {cfg.pipeline.name}: screwing a bulb in with a learned, progress-dependent stiffness", "",
             "Li, Yin, Tahara & Billard (ICRA 2014), V-C: the stiffness about the socket axis and the reference of "
             "the object-level impedance controller learned from demonstrations as functions of the task's progress "
             "φ (windowed least squares with the constraints of eq. 13–14), executed by the paper's Algorithm 1 "
             "with slip detection (μ = 0.9). Method and choices: docs/object-impedance.md.", "",
             "## Data", "",
             f"{len(demos)} simulated demonstrations (`{shown_path(cfg.pipeline.raw)}`), each from engaged to seated in grasp "
             f"cycles, with a ground-truth stiffness schedule constant to φ ≈ {cfg.bulb.demo.true_break} then rising "
             f"linearly ({cfg.bulb.demo.true_k_start:.4f} → {cfg.bulb.demo.true_k_end:.4f} N·m/rad nominal, each "
             "demonstration ±10 % and ±0.03 in the break); ingested at "
             f"{cfg.hand.rate_hz:g} Hz ({sum(d['samples'] for d in demos)} samples).", "",
             "## The learned spec", "",
             f"`{shown_path(Path(cfg.pipeline.processed) / 'bulb.json')}` (`{spec['schema']}`): K(φ) = {st['k_start']:.4f} N·m/rad "
             f"up to φ = {st['phi_break']:.3f}, then linear to {st['k_end']:.4f} N·m/rad at φ = 1; from "
             f"{le['windows']} windows of {le['window_s']} s (R² ≥ {le['min_r2']}, k_lim = {le['k_lim']} N·m/rad, "
             f"Δx_lim = {le['dx_lim_deg']}°). Executor: reference turn {math.degrees(ex['cycle_turn']):.1f}° per "
             f"grasp, rolling ratio {ex['rolling_ratio']:.3f} (bulb turn per virtual-frame turn), a slip raises φ̂ "
             f"to {ex['slip_phase']:.3f}.", "",
             "![K(φ) like the paper's Fig. 12](figures/bulb_stiffness.png)", "",
             "*(a) One demonstration's window estimates with its learned curve and its ground truth; (b) every "
             "demonstration's learned curve, the pooled schedule of the spec and the nominal truth.*", ""]
    body = evaluation_md.split("\n", 1)[1] if evaluation_md.startswith("# ") else evaluation_md
    lines += [ln.replace("## ", "## ", 1) for ln in body.strip().splitlines()]
    return "\n".join(lines) + "\n"
