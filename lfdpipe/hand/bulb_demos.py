"""The bulb demonstrations (issue 16 b) recorded as MCAP: ``bulb-screw-<k>.mcap``.

Each runs :func:`lfdpipe.sim.hand.bulb.demonstrate_bulb` (the demonstrator: Fig. 12's ground-truth schedule
``[bulb.demo] true_*`` varied per demonstration, regrasp cycles, human-like variability) and records it with the
hand family's recorder (:func:`lfdpipe.sim.hand.recording.record_hand_mcap`), from the first sample (the
fingers at the initial grasp) to the last (seated, fingers back). Ground truth: ``/lfd/stiffness`` (the
commanded stiffness, ``k_rot`` about the reference frame's z = the socket axis; 0 while not turning),
``/lfd/reference`` (x_r), ``/lfd/phase`` (``free``, ``closing``, ``turning``), ``/lfd/scenario`` (the drawn
schedule, placement, start) and ``/lfd/series/<name>`` for ``bulb_angle`` (rad; the true progress is
``φ = bulb_angle / 2π``), ``resisting_torque`` (τ(φ), N·m) and ``commanded_torque`` (the controller's torque
about the axis, N·m: what :mod:`lfdpipe.hand.bulb_features` estimates from the joint torques).

Seeds: demonstration k draws from child ``(0, k)`` of ``SeedSequence([hand] seed)`` (the bulb is object 0):
its conditions, its sub-turns, then the recorder's noise.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = ["BULB_PHASES", "simulate_bulb_demo", "simulate_bulb_demos"]

#: ``/lfd/phase`` labels, indexed by the demonstrator's modes (lfdpipe.sim.hand.bulb.MODE_*).
BULB_PHASES = ("free", "closing", "turning")
_EPOCH_NS = 1_750_000_000 * 10**9


@dataclass(frozen=True)
class BulbDemoResult:
    """One written demonstration: its file, index and whether the demonstrator seated the bulb."""

    path: Path
    index: int
    seated: bool


def _rng(seed: int, k: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence(seed).spawn(1)[0].spawn(k + 1)[k])


def simulate_bulb_demo(k: int, rng: np.random.Generator, demo, path: Path, hand_seed: int,
                       setup=None) -> BulbDemoResult:
    """Run and record demonstration ``k`` (module docstring) into ``path``; ``setup`` (a
    :class:`~lfdpipe.sim.hand.bulb.BulbDemoSetup`) replaces the drawn conditions (tests: a short demonstration)."""
    from lfdpipe.hand.impedance import StiffnessSchedule
    from lfdpipe.sim.hand.bulb import demonstrate_bulb, draw_bulb_demo
    from lfdpipe.sim.hand.recording import HandTruth, record_hand_mcap

    nominal = StiffnessSchedule(demo.true_k_start, demo.true_k_end, demo.true_break)
    setup = draw_bulb_demo(rng, seed=k, schedule=nominal) if setup is None else setup
    trace, truth = demonstrate_bulb(setup, rng)
    n = len(trace.t)
    k_rot = np.zeros((n, 3))
    k_rot[:, 2] = truth["stiffness"]
    info = {"object": "bulb", "task": "bulb", "kind": "screw", "index": k, "seed": hand_seed,
            "schedule": setup.schedule.to_dict(), "nominal_schedule": nominal.to_dict(), "damping": setup.damping,
            "offset_m": list(setup.offset), "yaw_rad": setup.yaw, "phi_start": setup.phi_start,
            "squeeze_n": setup.squeeze, "seated": bool(trace.info["seated"])}
    series = {"bulb_angle": trace.bulb_angle, "resisting_torque": truth["resisting_torque"],
              "commanded_torque": truth["torque"]}
    ht = HandTruth(k_trans=np.zeros((n, 3)), k_rot=k_rot, ref_pos=truth["ref_pos"], ref_quat=truth["ref_quat"],
                   series=series, info=info)
    record_hand_mcap(path, trace, ht, rng, epoch_ns=_EPOCH_NS, phases=(BULB_PHASES, truth["mode"]))
    return BulbDemoResult(path, k, bool(trace.info["seated"]))


def simulate_bulb_demos(hand, demo, out_dir: Path, n: int | None = None, seed: int | None = None,
                        progress=None) -> list[BulbDemoResult]:
    """``n`` demonstrations (default ``[hand] n``) into ``<out_dir>/bulb-screw-<k>.mcap`` (k from 000), one process."""
    from lfdpipe.progress import SILENT

    progress = progress or SILENT
    n = hand.n if n is None else n
    seed = hand.seed if seed is None else seed
    progress.start("simulate bulb", n)
    out = []
    for k in range(n):
        out.append(simulate_bulb_demo(k, _rng(seed, k), demo, Path(out_dir) / f"bulb-screw-{k:03d}.mcap", seed))
        progress.advance()
    return out
