"""The skill of several arms (Pais & Billard, HRI 2014): one state machine per arm, and the passive arm's
force and stiffness coupled to the active arm's force (``lfdpipe.fsm/3``, :class:`~lfdpipe.fsm.spec.ArmsSpec`).

Inputs: the ingested and aligned demonstrations of several arms, every arm's segmentation and criteria on
the clock they share, and the arm dominance (``lfdpipe dominance``). Output: an ``ArmsSpec``.

- **Every arm's skill** is the single-arm fit (:func:`lfdpipe.fit.fit_skill`) of its view: that arm as the
  end effector, the shared objects and the other arms' end effectors as frames (a frame named after an
  arm has that arm's pose topic as its source). It is a complete ``lfdpipe.fsm/2`` spec.
- **Couplings.** For every state of every arm, the dominance over the state's samples gives each arm's role
  (:func:`lfdpipe.dominance.state_roles`). Where another arm *leads* the state (it is active in some variable
  and passive in none) and this arm is active in none, this arm is *passive* there: its force and stiffness
  factor become GMR of the leader's sensed force, ``p(F_P, F_A)`` and ``p(λ_P, F_A)``
  (:func:`lfdpipe.models.coupling.fit_coupling`, the samples of every aligned demonstration over the state).
  Both arms need a force sensor (F_A is the input, F_P the output); a state without one keeps its own
  models only.
- **The coupling frame** is the passive state's frame when the active arm's force can be expressed in it
  too (``base`` or a shared object), else ``base``: it may be the active arm itself, whose view has no
  frame of its own end effector.
- **A stir** (``[cycle] enabled``, off by default; a choice beyond both papers, docs/bimanual.md "The stir"):
  before the skills are fitted, every arm is searched for a span where the force its tool applies along the
  radius of the shared object's axis, in the frame co-rotating with the tool point
  (:func:`lfdpipe.models.cycle.corotating_frame`), is steady and significant across the aligned
  demonstrations (:func:`~lfdpipe.models.cycle.steady_criterion` ≥ ``min_criterion``) while every
  demonstration's tool point sweeps at least ``min_rounds`` turns about the axis, all in one direction
  (:func:`find_stir`). Such a span becomes a state of its own (:func:`split_at_stir`: the state into it is
  put in the object's frame, the states around it are cut at its ends), and the spec's ``cycles`` hold its
  limit cycle (:class:`~lfdpipe.fsm.spec.LimitCycle`), which a runtime runs instead of the state's models.
  Its press waits for the other arm's first coupled state (``after_arm``, ``after_state``) when that state began
  before the stir's span on the aligned clock (the demonstrators held the bowl before they pressed on it).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Callable, Collection, Mapping

import numpy as np

from lfdpipe.config import CycleConfig, FitConfig
from lfdpipe.errors import InputError
from lfdpipe.fit import FitReport, fit_skill
from lfdpipe.fsm import spec as S
from lfdpipe.records import Alignment, Criteria, Dominance, MultiArmDemoSet, Segmentation, State

AXES3 = ("x", "y", "z")


@dataclass(frozen=True)
class StirFit:
    """A stir found in one arm (:func:`find_stir`).

    Attributes
    ----------
    arm, frame : str
        The arm and the object whose z axis the tool point circles.
    span : (int, int)
        The aligned samples where the steady criterion holds, end exclusive.
    own_spans : dict of demo id → (int, int)
        Each demonstration's stir on its own clock, samples, end exclusive: from the tool point's last descent to
        the stir's height (the last sample at least ``entry_height_m`` above its height at the touch) to the end of
        its tool's contact during the span (from the touch if the tool never was that high before it).
    cycle : dict
        The :class:`~lfdpipe.fsm.spec.LimitCycle` fields but ``state`` and ``timeout_s``.
    """

    arm: str
    frame: str
    span: tuple[int, int]
    own_spans: Mapping[str, tuple[int, int]]
    cycle: Mapping[str, Any]


def _tool_points(track, tcp: np.ndarray, obj) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The tool point in the object's frame (n, 3) m, its angle θ (n,) rad about the object's z, and the force the
    tool applies along the outward radius (n,) N (minus the sensed force, projected)."""
    from lfdpipe.models.cycle import corotating_frame, cylindrical
    from lfdpipe.rotations import rotation_from_wxyz

    r_obj = rotation_from_wxyz(obj.quat)
    tip = track.pos + rotation_from_wxyz(track.quat).apply(tcp)
    local = r_obj.inv().apply(tip - obj.pos)
    theta = cylindrical(local)[:, 1]
    frames = corotating_frame(r_obj.as_matrix(), theta)                   # (n, 3, 3), columns e_r, e_t, e_z
    radial = -np.einsum("nj,nj->n", frames[:, :, 0], np.asarray(track.force, dtype=float))
    return local, theta, radial


def _longest_run(mask: np.ndarray) -> tuple[int, int] | None:
    from lfdpipe.contact import contact_intervals

    runs = contact_intervals(mask)
    return max(runs, key=lambda r: (r[1] - r[0], -r[0])) if runs else None


def find_stir(demos: MultiArmDemoSet, alignment: Alignment, arm: str, window: int, options: CycleConfig,
              significance: float = 9.0, tolerance_rad: float = FitConfig().tolerance_rad) -> StirFit | None:
    """The stir of ``arm`` (module docstring), or ``None`` when it has none.

    The orientation is the mean of the EE's in the co-rotating frame over every stirring sample. Its twist about
    the tool axis (the direction from the EE to the tool point, :func:`lfdpipe.rotations.tool_axis`; EE z without a
    tool point) is free (``free_twist``) when the samples' twists about the mean's tool axis differ from it by more
    than ``tolerance_rad`` on average (the [fit] tolerance, as a leg's free twist, :func:`lfdpipe.fit.untwist`):
    each sample is then turned about its own tool axis by minus its twist before the mean, so the mean holds the
    axis's direction. A demonstrator who keeps the wrist's roll while the spoon circles has a twist that turns by a
    full turn per round in that frame; replayed, it would wind the wrist into its joint limit within half a round.
    The twist about that axis does not move the tool point.
    """
    from scipy.spatial.transform import Rotation

    from lfdpipe.contact import contact_intervals, contact_mask
    from lfdpipe.models.cycle import (approach_samples, convergence_rate, coordinate_velocity, corotating_frame,
                                      drag_force, steady_criterion, swept_rounds)
    from lfdpipe.rotations import rotation_from_wxyz, rotation_to_wxyz, tool_axis, twist_about

    aligned = alignment.aligned
    objects = list(aligned.demos[0].objects)
    name = options.object or (objects[0] if objects else "")
    if name not in objects:
        if options.object:
            raise InputError(demos.source, f"[cycle] object = {options.object!r}: not an object of the recordings "
                                           f"({objects})")
        return None
    if any(d.arms[arm].force is None for d in aligned.demos):
        return None

    def tcp_of(d) -> np.ndarray:
        return np.asarray(((d.meta.get("tcp") or {}).get(arm) or {}).get("offset_m", [0.0, 0.0, 0.0]), dtype=float)

    radial = np.stack([_tool_points(d.arms[arm], tcp_of(d), d.objects[name])[2] for d in aligned.demos])
    crit, sig = steady_criterion(radial, window, significance)
    span = _longest_run((crit >= options.min_criterion) & sig)
    if span is None or span[1] - span[0] < window:
        return None
    rate = demos.rate_hz
    own, rounds, forces, omegas, durations, pts, quats, entries = {}, [], [], [], [], [], [], []
    approach = {"r": ([], []), "z": ([], [])}  # per coordinate: the selected errors (m) and velocities (m/s)
    drags, drag_means = [], []
    for d in demos.demos:
        track, obj = d.arms[arm], d.objects[name]
        lo, hi = (float(alignment.demo_time(d.demo_id, i)) * rate for i in (span[0], span[1] - 1))
        contacts = contact_intervals(contact_mask(track.force, rate))
        overlap = [(min(e, hi) - max(s, lo), (s, e)) for s, e in contacts]
        overlap = [o for o in overlap if o[0] > 0]
        if not overlap:
            return None
        s, e = max(overlap)[1]
        local, theta, f_r = _tool_points(track, tcp_of(d), obj)
        above = np.flatnonzero(local[:s, 2] >= local[s, 2] + options.entry_height_m)
        entry = int(above[-1]) + 1 if above.size else int(s)  # the tool point's last descent (none: the touch)
        n_rounds = swept_rounds(theta[s:e])
        rounds.append(n_rounds)
        forces.append(float(f_r[s:e].mean()))
        omegas.append(float(np.median(np.gradient(np.unwrap(theta[s:e])) * rate)))
        durations.append((e - s) / rate)
        pts.append(local[s:e])
        frames = corotating_frame(rotation_from_wxyz(obj.quat[s:e]).as_matrix(), theta[s:e])
        quats.append(Rotation.from_matrix(frames).inv() * rotation_from_wxyz(track.quat[s:e]))
        own[d.demo_id] = (entry, int(e))
        entries.append(local[entry])
        for name_c, x in (("r", np.hypot(local[:, 0], local[:, 1])), ("z", local[:, 2])):
            err = x[entry:s + 1] - x[s]   # onto where this demo touched (its own circle's radius and height)
            vel = coordinate_velocity(x, rate)[entry:s + 1]
            keep = approach_samples(err, vel)
            approach[name_c][0].append(err[keep])
            approach[name_c][1].append(vel[keep])
        # the force the tool applied along its motion (the tangent in the direction it turned), N
        f_t = -math.copysign(1.0, n_rounds) * np.einsum("nj,nj->n", frames[:, :, 1], np.asarray(track.force[s:e]))
        drags.append(f_t)
        drag_means.append(float(f_t.mean()))
    signs = {math.copysign(1.0, r) for r in rounds}
    if len(signs) != 1 or min(abs(r) for r in rounds) < options.min_rounds:
        return None
    p = np.vstack(pts)
    f_all = np.concatenate([radial[i, span[0]:span[1]] for i in range(radial.shape[0])])
    all_q = Rotation.concatenate(quats)
    axis = tool_axis(tcp_of(demos.demos[0]))
    tau = twist_about(all_q.mean().inv() * all_q, axis)
    free_twist = bool(np.abs(tau).mean() > tolerance_rad)
    if free_twist:
        all_q = all_q * Rotation.from_rotvec(-tau[:, None] * axis[None, :])
    q = rotation_to_wxyz(all_q.mean())
    gains = {}
    for name_c, key_c, fallback in (("r", "k_radial", options.k_radial), ("z", "k_axial", options.k_axial)):
        k, fitted, r2 = (convergence_rate(np.concatenate(approach[name_c][0]), np.concatenate(approach[name_c][1]),
                                          fallback) if options.fit_gains else (float(fallback), False, None))
        gains[key_c], gains[f"{key_c}_source"] = round(k, 6), "demonstrations" if fitted else "config"
        gains[f"{key_c}_r2"] = None if r2 is None else round(r2, 4)
    drag = round(drag_force(np.concatenate(drags)), 6) if options.fit_lead else None
    cycle = {"arm": arm, "frame": name, "tcp_m": [round(float(v), 6) for v in tcp_of(demos.demos[0])],
             "radius_m": round(float(np.hypot(p[:, 0], p[:, 1]).mean()), 6), "height_m": round(float(p[:, 2].mean()), 6),
             "entry_radius_m": round(float(np.mean([math.hypot(q[0], q[1]) for q in entries])), 6),
             "entry_height_m": round(float(np.mean([q[2] for q in entries])), 6),
             "omega_rad_s": round(float(np.mean(omegas)), 6), **gains, "tangential_force_n": drag,
             "quaternion": [round(float(v), 9) for v in q],
             "force_n": round(float(np.mean(forces)), 6), "force_sd_n": round(float(f_all.std()), 6),
             "rounds": round(float(np.mean(np.abs(rounds))), 6), "free_twist": free_twist,
             "criterion": round(float(crit[span[0]:span[1]].mean()), 6),
             "demonstrated": {"rounds": [round(abs(r), 4) for r in rounds], "force_n": [round(f, 4) for f in forces],
                              "omega_rad_s": [round(w, 4) for w in omegas], "duration_s": [round(x, 4) for x in durations],
                              "tangential_force_n": [round(f, 4) for f in drag_means]}}
    return StirFit(arm=arm, frame=name, span=(int(span[0]), int(span[1])), own_spans=own, cycle=cycle)


def split_at_stir(seg: Segmentation, stir: StirFit, rate_hz: float, t_aligned: np.ndarray) -> tuple[Segmentation, int]:
    """``seg`` with the stir as a state of its own, and that state's index.

    The states before the stir's aligned span are cut at its start, those after it begin at its end; the one
    leading into it is put in the stir's object frame with position on every axis (it takes the tool to where the
    stir begins, on the object wherever the object is), as is the stir state itself (its models are what a
    runtime without cycles runs; one with them runs the limit cycle). λ of the stir state: that of the original
    state covering the span's middle. Each demonstration's boundaries: its own stir span, the original boundaries
    of the states kept (moved to lie outside the stir).
    """
    a, b = stir.span
    pos = {x: "position" for x in AXES3}
    middle = next(s for s in seg.states if s.start_index <= (a + b) // 2 < s.end_index)

    def state(k: int, s0: int, s1: int, frame: str, variables, lam) -> State:
        return State(index=k, start_index=int(s0), end_index=int(s1), start=float(t_aligned[s0]),
                     end=float(t_aligned[s1 - 1]) if s1 - 1 < len(t_aligned) else float(t_aligned[-1]),
                     frame=frame, variables=dict(variables), lam=dict(lam))

    pre = [s for s in seg.states if s.start_index < a]
    post = [s for s in seg.states if s.end_index > b]
    states: list[State] = []
    for i, s in enumerate(pre):
        last = i == len(pre) - 1
        states.append(state(len(states), s.start_index, min(s.end_index, a), stir.frame if last else s.frame,
                            pos if last else s.variables, s.lam))
    k_stir = len(states)
    states.append(state(k_stir, a, b, stir.frame, pos, middle.lam))
    for s in post:
        states.append(state(len(states), max(s.start_index, b), s.end_index, s.frame, s.variables, s.lam))
    bounds = {}
    orig_index = {s.index: i for i, s in enumerate(seg.states)}
    for demo_id, (s0, s1) in stir.own_spans.items():
        old = list(seg.demo_boundaries_s.get(demo_id, ()))
        t0, t1 = s0 / rate_hz, s1 / rate_hz
        step = 1.0 / rate_hz
        inner_pre = [min(old[orig_index[s.index] - 1], t0 - step * (len(pre) - j)) for j, s in enumerate(pre) if j > 0]
        inner_post = [max(old[orig_index[s.index] - 1], t1 + step * (j + 1)) for j, s in enumerate(post) if j > 0]
        bounds[demo_id] = tuple(inner_pre + ([t0] if pre else []) + [t1] * bool(post) + inner_post)
    return dataclasses.replace(seg, states=tuple(states), demo_boundaries_s=bounds), k_stir


def coupling_frame(state_frame: str, active: Criteria, passive: Criteria) -> str:
    """The frame a coupling's forces are expressed in (module docstring)."""
    return state_frame if state_frame in active.frames and state_frame in passive.frames else "base"


def _gmm(mixture) -> S.Gmm:
    d = mixture.to_dict()
    return S.Gmm(inputs=d["inputs"], outputs=d["outputs"], priors=d["priors"], means=d["means"],
                 covariances=d["covariances"])


def hold_frames(seg: Segmentation, coupled: set[int], frame: str = "base") -> Segmentation:
    """``seg`` of a passive arm with its coupled states (indices ``coupled``) in ``frame`` (``[dominance]
    passive_frames``, a choice beyond the paper). ``base`` (``hold``): while it holds the object it keeps it in
    place in space. A frame named after another arm would make it follow that arm (docs/bimanual.md). An object's
    frame (``object``), with position on every axis: the arm's motion in the state takes it onto the object
    wherever the object is (the demonstrations' last descent onto a bowl's rim lies in the holding arm's coupled
    state), and the runtime's hold law (:class:`~lfdpipe.fsm.runtime.SkillRunner`, ``passive_law = "hold"``) then
    holds the pose where the grasp closed, in place."""
    pos = {a: "position" for a in AXES3}
    return dataclasses.replace(seg, states=tuple(
        (dataclasses.replace(s, frame=frame) if frame == "base" else dataclasses.replace(s, frame=frame, variables=pos))
        if s.index in coupled else s for s in seg.states))


def fit_couplings(aligned: MultiArmDemoSet, segs: Mapping[str, Segmentation], crits: Mapping[str, Criteria],
                  dom: Dominance, min_share: float, seed: int = 0, frames_only: bool = False) -> list:
    """Every passive arm state's coupling to the state's leader (module docstring), in arm and state order
    (``frames_only``: only ``(passive, state)`` of each, nothing fitted)."""
    from lfdpipe.dominance import state_roles
    from lfdpipe.models.coupling import coupling_samples, fit_coupling

    out = []
    for passive in aligned.arm_names:
        for st in segs[passive].states:
            (roles,) = state_roles(dom, [(st.start_index, st.end_index)], min_share)
            active = roles.leader
            if active is None or active == passive or "active" in roles.roles[passive].values():
                continue
            if "force" not in crits[active].variables or "force" not in crits[passive].variables:
                continue
            if frames_only:
                out.append((passive, st.index))
                continue
            frame = coupling_frame(st.frame, crits[active], crits[passive])
            fa, fp, kp = coupling_samples(aligned.arm(active), aligned.arm(passive), crits[passive], frame,
                                          st.start_index, st.end_index)
            c = fit_coupling(fa, fp, kp, frame, random_state=seed)
            out.append(S.PassiveCoupling(active=active, passive=passive, state=st.index, frame=frame,
                                         force=_gmm(c.force), stiffness=_gmm(c.stiffness)))
    return out


def fit_arms(demos: MultiArmDemoSet, segs: Mapping[str, Segmentation], aligned: MultiArmDemoSet,
             crits: Mapping[str, Criteria], dom: Dominance, options: FitConfig = FitConfig(), *,
             min_share: float = 0.5, task: str = "task", frame_sources: Mapping[str, str] | None = None,
             cycle: CycleConfig = CycleConfig(), alignment: Alignment | None = None, passive_frames: str = "learned",
             axial_frames: Collection[str] = (), provenance: Mapping[str, Any] | None = None,
             progress: Callable[[str], None] | None = None) -> tuple[S.ArmsSpec, dict[str, FitReport]]:
    """Every arm's skill and the couplings (module docstring).

    Parameters
    ----------
    demos, aligned : MultiArmDemoSet
        The ingested demonstrations (own clocks) and the aligned ones (the shared clock).
    segs, crits : mapping arm → Segmentation, Criteria
        Every arm's segmentation and criteria (``io.load_arm_segments``, ``io.load_arm_criteria``).
    dom : Dominance
        The arm dominance on the shared clock (``lfdpipe dominance``).
    frame_sources : mapping, optional
        Where a runtime reads each frame's pose: the objects' topics and the arms' pose topics.
    axial_frames : collection of str
        The objects symmetric about their z axis (``[ingest.objects.<name>] symmetry = "axial"``): their frames are
        of kind ``axial`` in every arm's skill.
    passive_frames : {"learned", "hold", "object"}
        ``hold``: a passive arm's coupled states in ``base``; ``object``: in the shared object's frame (``cycle.object``,
        else the first), position on every axis (:func:`hold_frames`; ``[dominance] passive_frames``).
    cycle, alignment : CycleConfig, Alignment
        With ``cycle.enabled``, every arm's stir (:func:`find_stir`, which needs the alignment's maps) becomes a
        state of its own and a :class:`~lfdpipe.fsm.spec.LimitCycle` of the spec.
    """
    arms = list(demos.arm_names)
    if list(segs) != arms or list(crits) != arms or list(dom.arms) != arms:
        raise InputError(demos.source, f"the arms of the segments {list(segs)}, criteria {list(crits)} and dominance "
                                       f"{list(dom.arms)} differ from the demonstrations' {arms}: re-run from align")
    stirs: dict[str, tuple[StirFit, int]] = {}
    own_segs = dict(segs)
    if cycle.enabled:
        if alignment is None:
            raise ValueError("fit_arms: [cycle] enabled needs the alignment (its warping maps)")
        for arm in arms:
            stir = find_stir(demos, alignment, arm, crits[arm].window, cycle, crits[arm].options.significance,
                             options.tolerance_rad)
            if stir is not None:
                own_segs[arm], k = split_at_stir(segs[arm], stir, demos.rate_hz, crits[arm].t)
                stirs[arm] = (stir, k)
    if passive_frames in ("hold", "object"):
        objects = list(aligned.demos[0].objects)
        frame = "base" if passive_frames == "hold" else (cycle.object or (objects[0] if objects else "base"))
        held: dict[str, set[int]] = {}
        for arm, k in fit_couplings(aligned, own_segs, crits, dom, min_share, options.seed, frames_only=True):
            held.setdefault(arm, set()).add(k)
        for arm, states in held.items():
            own_segs[arm] = hold_frames(own_segs[arm], states, frame)
    skills, reports = [], {}
    for arm in arms:
        skill, reports[arm] = fit_skill(demos.arm(arm), own_segs[arm], aligned.arm(arm), crits[arm], options,
                                        task=task, frame_sources=frame_sources, axial_frames=axial_frames,
                                        provenance=provenance,
                                        progress=progress)
        skills.append(S.ArmSkill(name=arm, skill=skill))
    couplings = fit_couplings(aligned, own_segs, crits, dom, min_share, options.seed)
    cycles = []
    for arm, (stir, k) in stirs.items():
        skill = next(a.skill for a in skills if a.name == arm)
        timeout = round(options.timeout_factor * max(skill.states[k].demonstrated.duration_s), 6)
        # the press waits for the other arm's hold when every demonstration's hold began before it
        holds = [c for c in couplings if c.passive != arm and c.active == arm
                 and own_segs[c.passive].states[c.state].start_index <= stir.span[0]]
        after = min(holds, key=lambda c: c.state) if holds else None
        cycles.append(S.LimitCycle(state=k, timeout_s=timeout, stiffness=[float(v) for v in options.base_stiffness],
                                   after_arm=after.passive if after else "", after_state=after.state if after else 0,
                                   **stir.cycle))
    prov = skills[0].skill.provenance
    return S.ArmsSpec(schema=S.ARMS_SCHEMA, task=task, arms=skills, couplings=couplings, provenance=prov,
                      cycles=cycles), reports


def run_fit_arms(cfg, out=None, progress=None) -> tuple[S.ArmsSpec, dict[str, FitReport], Any]:
    """The ``fit`` stage of several arms: their segments, criteria and dominance, the demos and the aligned demos →
    ``<processed>/fsm.json`` (``lfdpipe.fsm/3``, checked before it is written) and ``<reports>/fsm.md``."""
    from lfdpipe.dominance import load_dominance
    from lfdpipe.fsm.show import states_table
    from lfdpipe.fsm.validate import arms_problems
    from lfdpipe.io import (atomic_write_bytes, load_alignment, load_arm_criteria, load_arm_segments, load_dataset,
                            sha256_file, shown_path, write_json)
    from lfdpipe.progress import SILENT

    progress = progress or SILENT
    paths = cfg.pipeline
    segs = load_arm_segments(paths.segments)
    crits = load_arm_criteria(paths.criteria_table)
    dom = load_dominance(paths.dominance_table)
    demos = load_dataset(paths.demos)
    alignment = load_alignment(paths.aligned, paths.alignment_table) if cfg.cycle.enabled else None
    aligned = alignment.aligned if alignment is not None else load_dataset(paths.aligned)
    if not isinstance(demos, MultiArmDemoSet) or not isinstance(aligned, MultiArmDemoSet):
        raise InputError(paths.demos, "expected the demonstrations of several arms (re-run ingest and align)")
    inputs = {shown_path(p): sha256_file(p) for p in [paths.segments, paths.criteria_table, paths.dominance_table,
                                                       *([paths.alignment_table] if cfg.cycle.enabled else []),
                                                       *sorted(paths.demos.glob("*.parquet"))]}
    sources = {o.name: o.topic or o.name for o in cfg.ingest.objects}
    sources.update({a.name: a.pose_topic or a.name for a in cfg.ingest.arms})
    progress.start("fit (arms)", sum(len(s.states) for s in segs.values()))
    spec, reports = fit_arms(demos, segs, aligned, crits, dom, cfg.fit, min_share=cfg.dominance.min_share,
                             task=paths.name, frame_sources=sources, cycle=cfg.cycle, alignment=alignment,
                             passive_frames=cfg.dominance.passive_frames, axial_frames=cfg.ingest.axial_objects,
                             provenance={"pipeline": str(cfg.path), "inputs": inputs},
                             progress=lambda label: progress.advance())
    problems = arms_problems(spec)
    if problems:
        raise InputError(paths.segments, "the fitted spec is not valid: " + "; ".join(problems[:3]))
    written = write_json(out or paths.fsm, spec.to_dict())
    if out is None:
        atomic_write_bytes(paths.reports / "fsm.md", states_table(spec).encode())
    return spec, reports, written
