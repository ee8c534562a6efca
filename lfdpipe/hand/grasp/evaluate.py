"""``lfdpipe evaluate grasp``: the learned spec under random perturbations, and eq. 9's recovery of the truth.

Robustness (per object and condition, ``[grasp] eval_n`` perturbations)
    The hand grasps the object at its nominal place with the object-level controller, SetGrasp, settles
    ``SETTLE_S``; that state is saved, and every trial starts from it (``mj_copyData``: the same grasp, a
    different perturbation; a fresh grasp per trial would cost as much again as the trials). A trial applies a
    constant force of ``eval_force_n`` in a uniformly random direction at a uniformly random point of the ball
    of radius d (the grasp radius) around the reference point, for ``eval_s``. Measured on the simulated
    object: the largest displacement of the object-fixed reference point (mm) and the largest rotation (deg)
    from the saved state; a *drop* when the displacement exceeds ``drop_m`` or a fingertip of the three is out
    of contact for more than ``DROP_CONTACT_S`` (the trial then counts with its values so far). The same
    perturbations (seeded by ``eval_seed`` and the object) for every condition:

    - ``learned``: the spec's diagonal stiffness (k_trans, k_rot) in the reference frame;
    - ``isotropic``: the same mean, every axis (trace(K_t) / 3 and trace(K_r) / 3);
    - each with the workspace-boundary stiffening ``off`` and ``on``: every 12th step (80 Hz) the virtual
      frame's pose relative to the reference is scored by the workspace GMM; below L_thresh the stiffness is
      scaled by ``s = 1 + boundary_gain · min(1, (L_thresh − log p) / boundary_width)`` and the damping by √s
      (the damping ratio kept) — the paper's "increase α when approaching the boundary".

Recovery (per object, over its perturbed demonstrations, one at a time: a 10-seed distribution)
    Eq. 9 on each demonstration alone against the commanded ground truth (``/lfd/stiffness``, read by
    :func:`~lfdpipe.sim.hand.recording.read_hand_truth`): the stiffness ratios k_j / mean(k) of the learned
    diagonal and the truth per axis, and the principal directions: for the truth's axes sorted by stiffness,
    the angle between the reference axis and the learned eigenvector of the same rank (deg). Mean ± SD. Beside
    the commanded truth, the stiffness the simulated grasp *realises* for it (:func:`realised_stiffness`, a static
    push and twist along each reference axis): the pads roll and twist on the object, which the virtual frame
    of the contact points does not see (the paper's footnote 1), so the realised ratios differ from the
    commanded ones, most about the axis of a thin handle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["CONDITIONS", "DROP_CONTACT_S", "SETTLE_S", "TrialResult", "mean_sd", "recovery", "run_evaluate_grasp", "robustness"]

#: (stiffness, boundary stiffening) of every condition, in report order.
CONDITIONS: tuple[tuple[str, str], ...] = (("learned", "on"), ("learned", "off"), ("isotropic", "on"),
                                           ("isotropic", "off"))
#: Settling after SetGrasp before the state is saved, s.
SETTLE_S: float = 0.2
#: The workspace is scored every this many steps (80 Hz): GaussianMixture.score_samples costs about a
#: millisecond per call.
SCORE_EVERY: int = 12
#: A fingertip out of contact this long is a drop, s.
DROP_CONTACT_S: float = 0.05


@dataclass(frozen=True)
class TrialResult:
    """One perturbation under one condition."""

    object: str
    stiffness: str
    boundary: str
    trial: int
    displacement_mm: float
    rotation_deg: float
    dropped: bool
    stiffened_share: float


class _Stiffening:
    """The workspace-boundary stiffening around an :class:`ObjectImpedanceController` (module docstring)."""

    def __init__(self, ctrl, workspace, gain: float, width: float):
        self.ctrl, self.base, self.gain, self.width = ctrl, ctrl.gains, gain, width
        self.gmm = workspace.model()
        self.thresh = workspace.log_threshold
        self.k = 0
        self.stiffened = 0
        self.scored = 0

    def reset(self) -> None:
        self.ctrl.gains = self.base
        self.k = self.stiffened = self.scored = 0

    def __getattr__(self, name):
        return getattr(self.ctrl, name)

    def __call__(self, world) -> np.ndarray:
        if self.k % SCORE_EVERY == 0 and self.k > 0:
            from scipy.spatial.transform import Rotation

            st, ctrl = self.ctrl.state, self.ctrl
            r_ref = Rotation.from_quat(ctrl.ref_quat, scalar_first=True)
            r_t = r_ref.as_matrix().T
            x = np.concatenate([1e3 * (r_t @ (st.origin - ctrl.ref_pos)),
                                np.degrees(r_t @ (Rotation.from_matrix(st.rotation) * r_ref.inv()).as_rotvec())])
            logp = float(self.gmm.score_samples(x[None])[0])
            s = 1.0 + self.gain * min(1.0, max(0.0, (self.thresh - logp) / self.width))
            self.scored += 1
            self.stiffened += s > 1.0
            b = self.base
            root = math.sqrt(s)
            ctrl.gains = b.with_(k_trans=tuple(s * v for v in b.k_trans), k_rot=tuple(s * v for v in b.k_rot),
                                 d_trans=tuple(root * v for v in b.d_trans), d_rot=tuple(root * v for v in b.d_rot))
        self.k += 1
        return self.ctrl(world)


def _gains(object_name: str, og, stiffness: str):
    from lfdpipe.sim.hand.controller import grasp_gains

    kt, kr = np.asarray(og.stiffness.k_trans), np.asarray(og.stiffness.k_rot)
    if stiffness == "isotropic":
        kt = np.full(3, np.trace(np.asarray(og.stiffness.K_trans)) / 3.0)
        kr = np.full(3, np.trace(np.asarray(og.stiffness.K_rot)) / 3.0)
    return grasp_gains(object_name, k_trans=tuple(kt.tolist()), k_rot=tuple(kr.tolist()))


def _perturbations(n: int, seed: int, object_index: int, radius: float) -> list[tuple[np.ndarray, np.ndarray]]:
    """(unit direction, offset from the reference point in m) of every trial: the same for every condition."""
    rng = np.random.default_rng(np.random.SeedSequence(seed).spawn(object_index + 1)[object_index])
    out = []
    for _ in range(n):
        u = rng.normal(size=3)
        v = rng.normal(size=3)
        r = radius * rng.uniform() ** (1.0 / 3.0)
        out.append((u / np.linalg.norm(u), r * v / np.linalg.norm(v)))
    return out


def robustness(object_name: str, og, stiffness: str, boundary: str, grasp, trials, progress=None) -> list[TrialResult]:
    """Run ``trials`` (:func:`_perturbations`) on one object under one condition (module docstring)."""
    import mujoco
    from scipy.spatial.transform import Rotation

    from lfdpipe.progress import SILENT
    from lfdpipe.sim.hand.controller import ObjectImpedanceController
    from lfdpipe.sim.hand.world import HandWorld

    progress = progress or SILENT
    world = HandWorld(object_name)
    ctrl = ObjectImpedanceController(world.model, world.index, _gains(object_name, og, stiffness))
    world.close_grasp(ctrl)
    world.run(ctrl, SETTLE_S)
    control = _Stiffening(ctrl, og.workspace, grasp.boundary_gain if boundary == "on" else 0.0,
                          grasp.boundary_width)
    m = world.model
    saved = mujoco.MjData(m)
    mujoco.mj_copyData(saved, m, world.data)
    contacts0, count0 = world.contacts, world.step_count
    p0, r0 = world.object_pose()
    lever = r0.T @ (ctrl.ref_pos - p0)
    ref_point = ctrl.ref_pos.copy()
    steps = round(grasp.eval_s / world.dt)
    off_limit = round(DROP_CONTACT_S / world.dt)
    out = []
    for i, (direction, offset) in enumerate(trials):
        mujoco.mj_copyData(world.data, m, saved)
        world.contacts, world.step_count = contacts0, count0
        control.reset()
        world.apply_object_wrench(force=grasp.eval_force_n * direction, point=ref_point + offset)
        disp = rot = 0.0
        off = 0
        dropped = False
        for k in range(steps):
            world.step(control)
            off = off + 1 if not world.contacts.in_contact[:3].all() else 0
            if k % 4 == 3:
                p, r = world.object_pose()
                d = float(np.linalg.norm(p + r @ lever - ref_point))
                disp = max(disp, d)
                rot = max(rot, float(np.linalg.norm(Rotation.from_matrix(r @ r0.T).as_rotvec())))
                if d > grasp.drop_m:
                    dropped = True
            if off > off_limit:
                dropped = True
            if dropped:
                break
        world.apply_object_wrench()
        out.append(TrialResult(object_name, stiffness, boundary, i, 1e3 * disp, math.degrees(rot), dropped,
                               control.stiffened / max(1, control.scored)))
        progress.advance()
    return out


def _angle_errors(k_learned: np.ndarray, k_true: np.ndarray) -> np.ndarray:
    """Per truth axis sorted by stiffness (soft → stiff): the angle (deg) between that reference axis and the
    learned eigenvector of the same rank."""
    vals, vecs = np.linalg.eigh(k_learned)
    order = np.argsort(k_true)
    cos = np.abs(vecs[order, np.arange(3)])  # the truth axis j's component of learned eigenvector (rank)
    return np.degrees(np.arccos(np.clip(cos, 0.0, 1.0)))


def recovery(demos, raw: Path, objects, grasp) -> list[dict[str, Any]]:
    """Eq. 9 per single demonstration against its recorded truth (module docstring): one row per demo."""
    from lfdpipe.hand.grasp.learn import demo_kind, displacements, relative_stiffness, sensed_reference
    from lfdpipe.sim.hand.recording import read_hand_truth

    rows = []
    realised: dict[str, np.ndarray] = {}
    for d in demos:
        if d.object_name not in objects or demo_kind(d) != "perturb":
            continue
        ref = sensed_reference(d)
        s = relative_stiffness(displacements(d, ref), grasp.base_stiffness, ref.radius)
        truth = read_hand_truth(raw / d.meta["source"]["file"])
        kt_true, kr_true = truth.k_trans[-1], truth.k_rot[-1]
        if d.object_name not in realised:
            realised[d.object_name] = realised_stiffness(d.object_name, kt_true, kr_true)
        row: dict[str, Any] = {"object": d.object_name, "demo": d.demo_id}
        for block, learned, true, full, real in (("trans", s.k_trans, kt_true, s.K_trans, realised[d.object_name][:3]),
                                                 ("rot", s.k_rot, kr_true, s.K_rot, realised[d.object_name][3:])):
            learned, true = np.asarray(learned), np.asarray(true)
            ratio_l, ratio_t, ratio_r = learned / learned.mean(), true / true.mean(), real / real.mean()
            errs = _angle_errors(np.asarray(full), true)
            for j, axis in enumerate("xyz"):
                row[f"{block}_ratio_{axis}"] = float(ratio_l[j])
                row[f"{block}_true_ratio_{axis}"] = float(ratio_t[j])
                row[f"{block}_realised_ratio_{axis}"] = float(ratio_r[j])
                row[f"{block}_realised_{axis}"] = float(real[j])
            for j, rank in enumerate(("soft", "mid", "stiff")):
                row[f"{block}_angle_{rank}_deg"] = float(errs[j])
            row[f"{block}_order_ok"] = bool(np.array_equal(np.argsort(learned), np.argsort(true)))
        rows.append(row)
    return rows


def realised_stiffness(object_name: str, k_trans, k_rot, push_n: float = 0.3, hold_s: float = 0.4) -> np.ndarray:
    """The static stiffness the simulated grasp realises for commanded ``k_trans`` (N/m) and ``k_rot``
    (N·m/rad), shape (6,): per reference axis a force of ``push_n`` at the reference point (then a torque of
    ``push_n · d``) held ``hold_s``, divided by the object's mean displacement along (rotation about) that
    axis over the last quarter of the hold; released as long again before the next axis."""
    import mujoco
    from scipy.spatial.transform import Rotation

    from lfdpipe.hand.grasp.demos import grasp_radius
    from lfdpipe.sim.hand.controller import ObjectImpedanceController, grasp_gains
    from lfdpipe.sim.hand.world import HandWorld

    world = HandWorld(object_name)
    ctrl = ObjectImpedanceController(world.model, world.index, grasp_gains(object_name, k_trans=tuple(k_trans),
                                                                           k_rot=tuple(k_rot)))
    world.close_grasp(ctrl)
    world.run(ctrl, SETTLE_S)
    rr = np.empty(9)
    mujoco.mju_quat2Mat(rr, ctrl.ref_quat)
    rr = rr.reshape(3, 3)
    d = grasp_radius(object_name)
    p0, r0 = world.object_pose()
    lever = r0.T @ (ctrl.ref_pos - p0)
    steps = round(hold_s / world.dt)
    out = np.empty(6)
    for j in range(6):
        axis = rr[:, j % 3]
        wrench = push_n * axis if j < 3 else push_n * d * axis
        world.apply_object_wrench(force=wrench if j < 3 else np.zeros(3), torque=np.zeros(3) if j < 3 else wrench,
                                  point=ctrl.ref_pos)
        vals = []
        for k in range(steps):
            world.step(ctrl)
            if k >= 3 * steps // 4:
                p, r = world.object_pose()
                if j < 3:
                    vals.append(float((p + r @ lever - ctrl.ref_pos) @ axis))
                else:
                    vals.append(float(Rotation.from_matrix(r @ r0.T).as_rotvec() @ axis))
        out[j] = np.linalg.norm(wrench) / max(abs(float(np.mean(vals))), 1e-12)
        world.apply_object_wrench()
        world.run(ctrl, hold_s)
    return out


def mean_sd(values) -> tuple[float, float]:
    """Mean and sample SD (ddof 1; 0 for one value) of ``values``, the family's mean ± SD."""
    v = np.asarray(list(values), dtype=float)
    return float(v.mean()), float(v.std(ddof=1)) if v.size > 1 else 0.0


def summarise(trials: list[TrialResult]) -> list[dict[str, Any]]:
    """Per object and condition: displacement and rotation mean ± SD, max, drop rate, stiffened share."""
    rows = []
    for name in dict.fromkeys(t.object for t in trials):
        for stiff, bound in CONDITIONS:
            ts = [t for t in trials if t.object == name and t.stiffness == stiff and t.boundary == bound]
            if not ts:
                continue
            dm, ds = mean_sd(t.displacement_mm for t in ts)
            rm, rs = mean_sd(t.rotation_deg for t in ts)
            rows.append({"object": name, "stiffness": stiff, "boundary": bound, "n": len(ts),
                         "displacement_mm_mean": dm, "displacement_mm_sd": ds,
                         "displacement_mm_max": max(t.displacement_mm for t in ts),
                         "rotation_deg_mean": rm, "rotation_deg_sd": rs,
                         "drop_rate": float(np.mean([t.dropped for t in ts])),
                         "stiffened_share": float(np.mean([t.stiffened_share for t in ts]))})
    return rows


def run_evaluate_grasp(cfg, n: int | None = None, seed: int | None = None, spec_path: Path | None = None,
                       out: Path | None = None, progress=None) -> tuple[dict[str, Any], dict[str, Path]]:
    """The ``evaluate grasp`` stage: recovery and robustness → ``<reports>/report.md``, ``grasp.csv``,
    ``grasp.json``, ``recovery.csv`` and the figures (:mod:`lfdpipe.hand.grasp.report`)."""
    from lfdpipe.hand.grasp.report import write_report
    from lfdpipe.hand.grasp.spec import load_grasp_spec
    from lfdpipe.hand.records import load_hand_demos
    from lfdpipe.io import provenance
    from lfdpipe.progress import SILENT

    progress = progress or SILENT
    g = cfg.grasp
    n = g.eval_n if n is None else n
    seed = g.eval_seed if seed is None else seed
    spec_path = Path(spec_path or cfg.pipeline.processed / "grasp.json")
    spec = load_grasp_spec(spec_path)
    demos = load_hand_demos(cfg.pipeline.demos)
    objects = [o.object for o in spec.objects]
    rec = recovery(demos, cfg.pipeline.raw, objects, g)
    progress.start("evaluate grasp", n * len(objects) * len(CONDITIONS))
    trials: list[TrialResult] = []
    for i, name in enumerate(objects):
        og = spec.object(name)
        perts = _perturbations(n, seed, i, og.stiffness.grasp_radius_m)
        for stiff, bound in CONDITIONS:
            trials += robustness(name, og, stiff, bound, g, perts, progress)
    opts = {"n": n, "seed": seed, **{k: getattr(g, k) for k in ("eval_force_n", "eval_s", "drop_m", "boundary_gain",
                                                                 "boundary_width", "base_stiffness")}}
    result = {"schema": "lfdpipe.grasp_evaluation/1", "summary": summarise(trials),
              "trials": [t.__dict__ for t in trials], "recovery": rec,
              "provenance": provenance(cfg, opts, spec_path)}
    paths = write_report(result, spec, Path(out or cfg.pipeline.reports))
    return result, paths
