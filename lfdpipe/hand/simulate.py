"""The ``simulate hand`` stage: the hand world's demonstrations of ``[hand] task`` into the raw folder.

One entry point for the family; each task's demonstrator is its own module (``grasp``:
:mod:`lfdpipe.hand.grasp.demos`).
"""

from __future__ import annotations

from pathlib import Path

from lfdpipe.errors import ConfigError


def run_simulate_hand(cfg, n: int | None = None, seed: int | None = None, out: Path | None = None,
                      progress=None) -> list:
    """Write the demonstrations of ``[hand] task`` (``n`` per object, default ``[hand] n``; ``seed``, default
    ``[hand] seed``) into ``out`` (default ``[pipeline] raw``) as MCAP; returns one result per file."""
    out = Path(out or cfg.pipeline.raw)
    if cfg.hand.task == "grasp":
        from lfdpipe.hand.grasp.demos import simulate_grasp_demos

        return simulate_grasp_demos(cfg.hand, cfg.grasp.demo, out, n=n, seed=seed, progress=progress)
    if cfg.hand.task == "bulb":
        from lfdpipe.hand.bulb_demos import simulate_bulb_demos

        return simulate_bulb_demos(cfg.hand, cfg.bulb.demo, out, n=n, seed=seed, progress=progress)
    raise ConfigError(cfg.path, f"hand.task: no demonstrator for {cfg.hand.task!r} in this build")
