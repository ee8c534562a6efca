"""The robust-grasping demonstrator (issue 16 a): perturbed grasps with a known stiffness, and workspace sweeps.

Two kinds of recording per object (``<object>-<kind>-<k>.mcap``, :mod:`lfdpipe.sim.hand.recording`):

``perturb``
    The paper's "grasped by a human demonstrator, perturbed by another person randomly". The hand closes on
    the object (placed with a seeded offset, uniform ±3 mm per axis, and yaw, ±10°), SetGrasp, then holds it
    with the object-level impedance controller at the object's ground-truth anisotropic stiffness
    (:data:`TRUE_STIFFNESS`: diagonal in the reference frame) for ``REST_S`` at rest, then for ``[grasp.demo]
    demo_s`` under random wrenches: a force N(0, ``perturb_force_n``² I) at the reference point (the virtual
    frame's origin at SetGrasp) and a torque N(0, ``perturb_torque_nm``² I), each held ``perturb_hold_s``,
    then a fresh one (a broadband perturbation: the hold is a fraction of the grasp's natural period, so
    the displacement variance along a reference axis is ∝ 1 / (k d) with the damping d the same along
    every axis, and eq. 9's Σ⁻¹ is ∝ K; with slow, quasi-static pushes it would be ∝ K²).
``sweep``
    The kinaesthetic workspace demonstration of eq. 10 (the paper's Fig. 3): object stiffness zero in every
    direction (damping and the grasp springs kept), the demonstrator's hand drags the object around: a
    spring-damper (``SWEEP_K`` N/m, ``SWEEP_D`` N·s/m; rotational ``SWEEP_K d²``) from the object-fixed
    reference point to a target moving on a seeded Lissajous path of ``[grasp.demo] sweep_m`` amplitude per axis
    and ``sweep_deg`` about every axis.

The recording starts at SetGrasp (``t = 0``). Ground truth: ``/lfd/stiffness`` (the commanded K), ``/lfd/reference``
(x_r), ``/lfd/series/perturb_force`` and ``perturb_torque`` (N, N·m, world), ``/lfd/scenario`` (object, kind,
seed, placement, the gains). Seeds: object i, demonstration k of kind j draw from child ``(i, j, k)`` of
``SeedSequence([hand] seed)``; the recorder draws from the same child after the demonstrator.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["REST_S", "SWEEP_D", "SWEEP_K", "TRUE_ROT_RATIOS", "TRUE_STIFFNESS", "true_gains",
           "simulate_grasp_demo", "simulate_grasp_demos"]

#: The demonstrator's ground-truth translational stiffness per object along the reference frame's x, y, z,
#: N/m (mean 300 N/m, the world's default; the glass ordered like the paper's k_tx < k_tz < k_ty).
TRUE_STIFFNESS: dict[str, tuple[float, float, float]] = {
    "glass": (150.0, 450.0, 300.0),
    "cup": (400.0, 200.0, 300.0),
    "screwdriver_side": (200.0, 300.0, 400.0),
    "screwdriver_top": (300.0, 450.0, 150.0),
}
#: Ground-truth rotational stiffness about x, y, z as multiples of k̄ d² (k̄ = 300 N/m, d the grasp radius; the
#: world's default rotational stiffness): the screwdriver's top grasp much softer about y than its side grasp,
#: as the paper found (its Figs. 8–9).
TRUE_ROT_RATIOS: dict[str, tuple[float, float, float]] = {
    "glass": (0.6, 1.8, 0.6),
    "cup": (1.5, 0.5, 1.0),
    "screwdriver_side": (1.0, 1.6, 0.4),
    "screwdriver_top": (1.2, 0.4, 1.4),
}
#: Time held at rest after SetGrasp before the perturbations start, s.
REST_S: float = 0.3
#: The sweeping hand's spring and damper, N/m and N·s/m.
SWEEP_K: float = 100.0
SWEEP_D: float = 2.0
_EPOCH_NS = 1_750_000_000 * 10**9
_KINDS = ("perturb", "sweep")


def grasp_radius(object_name: str) -> float:
    """Mean distance of the grasp's contact points from their centroid, m (``d`` of ``k_rot = k d²``)."""
    from lfdpipe.sim.hand.objects import GRASPS

    pts = GRASPS[object_name].points
    return float(np.linalg.norm(pts - pts.mean(axis=0), axis=1).mean())


def true_gains(object_name: str):
    """The demonstrator's :class:`~lfdpipe.sim.hand.controller.ObjectImpedance` for ``object_name``."""
    from lfdpipe.sim.hand.controller import grasp_gains

    kt = TRUE_STIFFNESS[object_name]
    d = grasp_radius(object_name)
    kr = tuple(float(np.mean(kt)) * d * d * r for r in TRUE_ROT_RATIOS[object_name])
    return grasp_gains(object_name, k_trans=kt, k_rot=kr)


@dataclass(frozen=True)
class DemoResult:
    """One written demonstration: its file, object, kind and index."""

    path: Path
    object_name: str
    kind: str
    index: int


def _rng(seed: int, i: int, j: int, k: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence(seed).spawn(i + 1)[i].spawn(j + 1)[j].spawn(k + 1)[k])


def _trimmed(trace, truth, start: int):
    """Trace and truth from sample ``start`` on, the clock re-zeroed there."""
    import dataclasses

    from lfdpipe.sim.hand.recording import HandTruth

    n = trace.t.shape[0]
    cut = {f.name: getattr(trace, f.name)[start:] for f in dataclasses.fields(trace)
           if isinstance(getattr(trace, f.name), np.ndarray) and getattr(trace, f.name).shape[:1] == (n,)}
    cut["t"] = trace.t[start:] - trace.t[start]
    tr = dataclasses.replace(trace, **cut)
    tt = HandTruth(k_trans=truth.k_trans[start:], k_rot=truth.k_rot[start:], ref_pos=truth.ref_pos[start:],
                   ref_quat=truth.ref_quat[start:], series={k: v[start:] for k, v in truth.series.items()},
                   info=truth.info)
    return tr, tt


def simulate_grasp_demo(object_name: str, kind: str, rng: np.random.Generator, grasp, path: Path,
                        hand_seed: int, index: int) -> DemoResult:
    """Run and record one demonstration (module docstring) into ``path``.

    Parameters
    ----------
    object_name : str
    kind : {"perturb", "sweep"}
    rng : numpy.random.Generator
        The placement, the perturbations (or the sweep's phases), then the recorder's noise.
    grasp : GraspDemoConfig
        ``[grasp.demo]``.
    path : Path
        The ``.mcap`` written.
    """
    import mujoco

    from lfdpipe.sim.hand.controller import ObjectImpedanceController
    from lfdpipe.sim.hand.recording import TruthLogger, record_hand_mcap
    from lfdpipe.sim.hand.world import HandWorld

    offset = rng.uniform(-0.003, 0.003, 3)
    yaw = math.radians(rng.uniform(-10.0, 10.0))
    world = HandWorld(object_name, offset=offset, yaw=yaw)
    gains = true_gains(object_name)
    if kind == "sweep":
        gains = gains.with_(k_trans=(0.0, 0.0, 0.0), k_rot=(0.0, 0.0, 0.0))
    ctrl = ObjectImpedanceController(world.model, world.index, gains)
    wrench = {"perturb_force": np.zeros(3), "perturb_torque": np.zeros(3)}
    log = TruthLogger(ctrl, series=lambda w: wrench)
    world.close_grasp(log)
    start = -(-world.step_count // world.trace_every)  # the first trace sample at or after SetGrasp
    world.run(log, REST_S)
    d = grasp_radius(object_name)
    rr = np.empty(9)
    mujoco.mju_quat2Mat(rr, ctrl.ref_quat)
    ref_point = ctrl.ref_pos.copy()
    info: dict[str, Any] = {"object": object_name, "task": "grasp", "kind": kind, "index": index, "seed": hand_seed,
                            "offset_m": offset, "yaw_rad": yaw, "rest_s": REST_S,
                            "gains": {k: getattr(gains, k) for k in ("k_trans", "k_rot", "d_trans", "d_rot", "k_grasp",
                                                                     "feedforward_force")}}
    if kind == "perturb":
        steps = max(1, round(grasp.perturb_hold_s / world.dt))
        for _ in range(max(1, round(grasp.demo_s / grasp.perturb_hold_s))):
            wrench["perturb_force"] = rng.normal(0.0, grasp.perturb_force_n, 3)
            wrench["perturb_torque"] = rng.normal(0.0, grasp.perturb_torque_nm, 3)
            world.apply_object_wrench(wrench["perturb_force"], wrench["perturb_torque"], point=ref_point)
            for _ in range(steps):
                world.step(log)
        info.update(perturb_force_n=grasp.perturb_force_n, perturb_torque_nm=grasp.perturb_torque_nm,
                    perturb_hold_s=grasp.perturb_hold_s, demo_s=grasp.demo_s)
    else:
        freqs = np.array([0.31, 0.47, 0.59, 0.37, 0.53, 0.43])  # Hz, incommensurate: a dense Lissajous
        phases = rng.uniform(0.0, 2 * math.pi, 6)
        amp = np.array([grasp.sweep_m] * 3 + [math.radians(grasp.sweep_deg)] * 3)
        p_obj0, r_obj0 = world.object_pose()
        lever = r_obj0.T @ (ref_point - p_obj0)  # the reference point in the object's frame
        t0 = world.time
        kr, dr = SWEEP_K * d * d, SWEEP_D * d * d
        r_ref = rr.reshape(3, 3)
        from scipy.spatial.transform import Rotation

        b = world.index.object_body
        n_steps = round(grasp.sweep_s / world.dt)
        for _ in range(n_steps):
            s = world.time - t0
            ramp = min(1.0, s / 1.0)  # the hand's path fades in over the first second (no jump at the start)
            target = ramp * amp * np.sin(2 * math.pi * freqs * s + phases)
            p_obj, r_obj = world.object_pose()
            point = p_obj + r_obj @ lever
            vel = np.empty(6)
            mujoco.mj_objectVelocity(world.model, world.data, mujoco.mjtObj.mjOBJ_BODY, b, vel, 0)
            omega, v_com = vel[:3], vel[3:]
            v_point = v_com + np.cross(omega, point - world.data.xipos[b])
            e_rot = (Rotation.from_rotvec(r_ref @ target[3:]) * Rotation.from_matrix(r_obj0 @ r_obj.T)).as_rotvec()
            force = SWEEP_K * (ref_point + r_ref @ target[:3] - point) - SWEEP_D * v_point
            torque = kr * e_rot - dr * omega
            wrench["perturb_force"], wrench["perturb_torque"] = force, torque
            world.apply_object_wrench(force, torque, point=point)
            world.step(log)
        info.update(sweep_s=grasp.sweep_s, sweep_m=grasp.sweep_m, sweep_deg=grasp.sweep_deg,
                    sweep_k=SWEEP_K, sweep_d=SWEEP_D)
    trace, truth = _trimmed(world.trace(), log.truth(info), int(start))
    record_hand_mcap(path, trace, truth, rng, epoch_ns=_EPOCH_NS)
    return DemoResult(path, object_name, kind, index)


def simulate_grasp_demos(hand, grasp, out_dir: Path, n: int | None = None, seed: int | None = None,
                         progress=None) -> list[DemoResult]:
    """Every object of ``[hand] objects``: ``n`` perturbed grasps and ``[grasp.demo] sweeps`` workspace sweeps.

    Files ``<out_dir>/<object>-perturb-<k>.mcap`` and ``<object>-sweep-<k>.mcap`` (k from 000); one process
    (the machine's other sessions share its cores).
    """
    from lfdpipe.progress import SILENT

    progress = progress or SILENT
    n = hand.n if n is None else n
    seed = hand.seed if seed is None else seed
    jobs = [(i, name, j, kind, k) for i, name in enumerate(hand.objects) for j, kind in enumerate(_KINDS)
            for k in range(n if kind == "perturb" else grasp.sweeps)]
    progress.start("simulate grasp", len(jobs))
    out = []
    for i, name, j, kind, k in jobs:
        path = Path(out_dir) / f"{name}-{kind}-{k:03d}.mcap"
        out.append(simulate_grasp_demo(name, kind, _rng(seed, i, j, k), grasp, path, seed, k))
        progress.advance()
    return out
