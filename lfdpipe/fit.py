"""Skill models per state and the FSM spec (Pais et al. III-B, Alg. 3).

Inputs: the ingested demonstrations (each on its own clock), the segmentation
(``segments.json``: states, and every demo's boundaries in its own seconds), the aligned
demonstrations and the criteria (for λ). Output: :class:`~lfdpipe.fsm.spec.FsmSpec`.

Per state, with every demo cut at its own boundaries and expressed in the state's frame:

- **Legs.** A state whose variables include force and in which every demonstration makes
  two or more separate contacts (:mod:`lfdpipe.contact`) is a *repeated-pass* state (the
  grating strokes, the paper's section IV-C): it has a ``stroke`` leg (contact onset →
  release, attractor the mean release point: the grater *bottom*) and a ``return`` leg
  (release → the next onset, attractor the mean onset point: the *top*), cycled ``passes``
  times (default the demonstrations' median contact count). The return legs were made out of
  contact in every demonstration, so on them the state's force axes are position axes
  (``Leg.force_control`` false): the return DS lifts the tool, where a force profile fitted in
  contact would keep pressing it onto the blade. Any other state has one leg over the whole
  state, whose attractor is the mean end point.
- **Cycles from recurring labels** (``[fit] cycles = "labels"``, the default; docs/segmenters.md,
  "Cycles from recurring labels"). When the segmentation has shared labels (a segmenter other than
  ``variance``) and every demo repeats a pattern of them at least ``cycle_min_repeats`` times
  (:mod:`lfdpipe.cycles`), the states that stretch covers become one repeated-pass state, its span in
  each demo the demo's own cycle. Its legs are the recurring label types: the labels whose samples
  are mostly in contact are the ``stroke``, the others the ``return`` (one of each per period, or
  no label cycle), each leg instance a run of them; ``passes`` is the median of the demos' stroke
  counts and the force profiles are fitted on the strokes' in-contact samples. With force data, at
  least 80 % (``CYCLE_LEG_AGREEMENT``) of each demo's stroke instances must be mostly in contact and
  of its returns mostly out of it (a label that splits a pass in two would double the count). Without shared
  labels, or when they do not recur alike, contact counting decides as above (``cycles =
  "contacts"``: always).
- **Names** say what a state is from its variables and exit, never from the force reading (a
  tool whose weight reads as a steady force in free air is "in contact" everywhere):

  ========  ==================================  ======================  ==========
  state     variables                           legs                    exit
  ========  ==================================  ======================  ==========
  reach     no force axis                       ``reach``               attractor
  contact   a force axis, not repeated passes   ``press``               attractor
  passes    a force axis, repeated passes,      ``stroke``, ``return``  passes
            or a cycle of shared labels
  ========  ==================================  ======================  ==========

  The schema lists exactly these names, and ``fsm validate`` checks that they agree with the
  variables and the exit.
- **Orientation frame.** Attractor orientations are the ``Rotation.mean`` of the leg ends, in
  the leg's *orientation frame*: the state's own frame, unless another frame's tool axes (EE z)
  at those ends agree better by more than ``ORIENTATION_FRAME_MARGIN_RAD`` (0.05 rad, ≈ 3°;
  agreement = the mean angle to their mean direction). With level objects the tool axis agrees
  equally well in every frame up to noise, and without the margin the frame of another state
  won by a negligible difference. The position frame comes from the criteria, but orientation
  has no criterion in the paper, and the whole rotation is the wrong measure: on graters
  inclined differently per setup, the tool axis agrees in the grater frame while the teacher's
  yaw about it makes the whole rotations agree better in base (the measurements are in
  ``docs/fsm.md``, "Orientation frame and free twist"). When the demos' end twists about the
  tool axis still disagree by more than ``tolerance_rad`` on average, the twist is *free*
  (``Leg.free_twist``): each demo is turned about its own tool axis by minus its end twist
  before the fit, and a runtime keeps the current twist (a capsule-shaped vegetable is symmetric about it).
- **Motion.** Per leg, a coupled dynamical system (:class:`~lfdpipe.models.cds.CDS`): SEDS on
  the position, SEDS on the orientation (fitted on (r, ṙ), applied at r − r_d) and the
  coupling GMM, with velocities from each demo's own clock (not the warped one) and samples at
  ``fit_rate_hz``. A short leg keeps at least 3 samples per demo and at most one component per
  24 samples (16 for the coupling): :func:`fit_sizes`.
- **Fallback.** Valid demonstrations always give a spec. A leg whose demos all stay within its
  tolerance of the attractor (the tool held still), whose demos are all shorter than 3 samples,
  or whose CDS fit fails, gets the linear CDS (:meth:`~lfdpipe.models.cds.CDS.linear`:
  ẋ = −k (x − x*), ṙ = −α k r, no coupling; k = 3 / the median leg duration, so 95 % of the way
  in that time), a stable one-component SEDS that ``fsm validate`` checks like any other. When
  no demo turns the tool, only the orientation is linear (the CDS does that itself). Which part
  and why is written to ``Leg.fallback`` (null when fitted), logged as a warning and shown by
  ``fsm show``. The covariance floors that keep collinear or constant legs from singular
  matrices are in :mod:`lfdpipe.models` (``fit_gmm(min_scale=...)``). At least 2
  demonstrations are needed.
- **Force.** Per force axis, a GMR profile of the applied force (the negative of the
  measured contact force) on that axis from the position; in a repeated-pass state it is fitted
  on the in-contact samples only, since the return legs carry no contact.
- **Stiffness.** λ(t) = C(x_d) − C(F_d) per axis of the state's frame on the aligned clock
  (eq. 6; the criteria), paired with every aligned demo's position at t; a GMR profile λ(x).
  The factor is ``clip(offset + gain · λ, min, max)`` (defaults 0.5, 0.25, 0.1, 1: λ spans
  [−2, 2], so λ = 2 is full stiffness and λ ≤ −1.6 the floor; a negative factor would push the
  arm away from its attractor). Eq. 7 multiplies K by λ itself, which is negative wherever
  force matters and at the start of every reach: the map keeps its order and makes it a
  stiffness.
- **Position-only data** (no force group, :mod:`lfdpipe.records`). There is no contact
  information: contact detection is skipped, every state is one ``reach`` leg, and no state
  has a force profile (the segmenter cannot choose force without it). λ is ``C(x_d)`` (the
  force term counts as 0, as in :mod:`lfdpipe.segment`).
- **Exit.** ``passes`` for a repeated-pass state, else ``attractor``; a timeout of
  ``timeout_factor`` times the longest demonstrated duration.
- **Leg done.** A leg's attractor counts as reached within ``tolerance_m`` (per axis) and
  ``tolerance_rad``, or within the demonstrations' own spread of leg ends around it where that
  is larger (mean absolute error per axis, mean angle): the demonstrations themselves agree no
  more closely than that (``docs/fsm.md``, "Leg tolerances", has the MuJoCo figures). A leg
  also ends when its DS has *settled*: the demonstrations show no lateral corrections, so SEDS
  learns near-neutral dynamics across the motion and a lateral offset closes very slowly.
  ``settle_speed`` is ``settle_fraction`` (2 %) of the legs' median robust peak speed
  (:func:`peak_speed`: the 95th percentile of a 0.1 s running median of the speed; the maximum
  of the finite difference is set by single tracking jumps; ``docs/fsm.md``, "Settling").
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Collection, Mapping

import numpy as np
from scipy.spatial.transform import Rotation

from lfdpipe import __version__
from lfdpipe.config import AXES, FitConfig
from lfdpipe.contact import contact_intervals, contact_mask
from lfdpipe.errors import InputError, LfdpipeError
from lfdpipe.fsm import spec as S
from lfdpipe.frames import BASE, TOOL, demo_in_frames
from lfdpipe.models.profile import GMRProfile
from lfdpipe.records import Criteria, DemoSet, Segmentation
from lfdpipe.rotations import rotation_from_wxyz, rotation_to_wxyz, twist_about_z

log = logging.getLogger(__name__)

@dataclass
class FitReport:
    """Timings of a fit, s, per state and model (for the benchmark; not part of the spec)."""

    seconds: dict[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class _Piece:
    """One demo's samples of a leg: position in the state's frame, orientation in every frame."""

    pos: np.ndarray                 # (n, 3) m
    quats: Mapping[str, np.ndarray]  # frame → (n, 4) w, x, y, z


ORIENTATION_FRAME_MARGIN_RAD = 0.05
"""Another frame replaces the state's own as a leg's orientation frame only when its tool axes
agree better by more than this (rad, ≈ 2.9°)."""


def orientation_frame(ends: Mapping[str, list[np.ndarray]], prefer: str,
                      margin_rad: float = ORIENTATION_FRAME_MARGIN_RAD) -> str:
    """The frame in which the demos' end *tool axes* agree best, preferring ``prefer``.

    ``ends[frame]`` lists one (4,) quaternion per demonstration. The spread is the mean angle
    (rad) of the tool's z axis (the EE's approach axis) to its mean direction: a contact task
    constrains where the tool points, while the twist about that axis is often free and
    differs from demo to demo, and would otherwise decide. ``prefer`` (the state's frame) is
    kept unless another frame's spread is smaller by more than ``margin_rad``: when the objects
    stand level, the tool axis agrees equally well in every frame up to noise, and the frame of
    another state must not win by a hundredth of a degree. Among the other frames the least
    spread wins (exact ties: by name).
    """
    spread = {}
    for frame, qs in ends.items():
        axes = Rotation.concatenate([rotation_from_wxyz(q) for q in qs]).apply([0.0, 0.0, 1.0])
        mean = axes.mean(axis=0)
        mean /= max(float(np.linalg.norm(mean)), 1e-12)
        spread[frame] = float(np.arccos(np.clip(axes @ mean, -1.0, 1.0)).mean())
    best = min(spread, key=lambda f: (spread[f], f))
    if prefer in spread and spread[prefer] <= spread[best] + margin_rad:
        return prefer
    return best


def untwist(quats: list[np.ndarray], tolerance_rad: float) -> tuple[list[np.ndarray], bool]:
    """Remove each demo's end twist about the tool axis if the twists disagree (a free twist).

    Returns the orientations, each demo turned about its own tool axis by minus its end twist
    relative to the mean end orientation when the mean absolute end twist exceeds
    ``tolerance_rad`` (then True), else unchanged (False).
    """
    ends = Rotation.concatenate([rotation_from_wxyz(q[-1]) for q in quats])
    tau = twist_about_z(ends.mean().inv() * ends)
    if float(np.abs(tau).mean()) <= tolerance_rad:
        return quats, False
    out = [rotation_to_wxyz(rotation_from_wxyz(q) * Rotation.from_rotvec([0.0, 0.0, -t])) for q, t in zip(quats, tau)]
    return out, True


def _state_spans(segments: Segmentation, demos: DemoSet) -> dict[str, list[tuple[int, int]]]:
    """Per demo: each state's samples ``(start, end)`` on the demo's own clock."""
    n_states = len(segments.states)
    spans = {}
    for demo in demos:
        bounds = segments.demo_boundaries_s.get(demo.demo_id)
        if bounds is None:
            raise InputError("segments.json", f"demos: no boundaries for demo {demo.demo_id!r} (re-run segment)")
        if len(bounds) != n_states - 1:
            raise InputError("segments.json", f"demos.{demo.demo_id}.boundaries_s: expected {n_states - 1}"
                                              f" boundaries for {n_states} states, got {len(bounds)}")
        edges = [0] + [int(round(b * demos.rate_hz)) for b in bounds] + [demo.n_steps]
        spans[demo.demo_id] = list(zip(edges[:-1], edges[1:]))
    return spans


def end_spread(ends: list[np.ndarray], quats: list[np.ndarray], attractor: S.Pose) -> tuple[np.ndarray, float]:
    """How far the demos' leg ends lie from the attractor: mean absolute error per axis (m, (3,))
    and mean angle (rad). The demonstrations do not agree more closely than that themselves."""
    err = np.abs(np.asarray(ends) - np.asarray(attractor.position)).mean(axis=0)
    R = Rotation.concatenate([rotation_from_wxyz(q) for q in quats])
    angle = np.linalg.norm((rotation_from_wxyz(np.asarray(attractor.quaternion)).inv() * R).as_rotvec(), axis=1)
    return err, float(angle.mean())


PEAK_WINDOW_S = 0.1
PEAK_PERCENTILE = 95.0


def peak_speed(positions: list[np.ndarray], rate_hz: float) -> float:
    """Median over the demos' legs of their robust peak speed, m/s.

    ``positions`` lists (n_i, 3) paths in metres sampled at ``rate_hz``. A leg's peak is the
    ``PEAK_PERCENTILE`` (95th) percentile of its finite-difference speed after a running median
    over ``PEAK_WINDOW_S`` (0.1 s, at least 3 samples): the plain maximum of the finite
    difference is set by a single tracking jump (a 15 cm jump at 100 Hz reads as 7.5 m/s),
    while the median removes bursts up to half its window and the percentile ignores the rest.
    Legs of fewer than 2 samples are left out (0 when none is left).
    """
    from scipy.ndimage import median_filter

    peaks = []
    for p in positions:
        if p.shape[0] < 2:
            continue
        speed = np.linalg.norm(np.gradient(p, 1.0 / rate_hz, axis=0), axis=1)
        width = max(3, int(round(PEAK_WINDOW_S * rate_hz)) | 1)
        width = min(width, speed.size if speed.size % 2 else speed.size - 1)
        peaks.append(float(np.percentile(median_filter(speed, size=max(width, 1), mode="nearest"), PEAK_PERCENTILE)))
    return float(np.median(peaks)) if peaks else 0.0


def _mean_pose(positions: list[np.ndarray], quats: list[np.ndarray]) -> S.Pose:
    q = rotation_to_wxyz(Rotation.concatenate([rotation_from_wxyz(q) for q in quats]).mean())
    return S.Pose(position=np.mean(positions, axis=0).round(9).tolist(), quaternion=np.round(q, 12).tolist())


def fit_sizes(lengths: list[int], rate_hz: float, options: FitConfig) -> tuple[int, int, int, int]:
    """Subsampling step and (K position, K orientation, K coupling) a leg's samples support.

    ``lengths`` are the demos' leg lengths in samples. The step brings the samples to
    ``fit_rate_hz`` but keeps at least 3 samples of the shortest leg; each mixture keeps at
    least 4 samples per dimension of its joint space per component (SEDS: 2d = 6, so 24;
    coupling (γ, r): 16), and at least one component. A long leg gets the ``[fit]`` sizes.
    """
    step = max(1, min(int(round(rate_hz / options.fit_rate_hz)), min(lengths) // 3))
    n = sum(len(range(0, m, step)) for m in lengths)
    return (step, max(1, min(options.motion_components, n // 24)), max(1, min(options.orientation_components, n // 24)),
            max(1, min(options.coupling_components, n // 16)))


def _motion(positions: list[np.ndarray], quats: list[np.ndarray], attractor: S.Pose, rate_hz: float,
            options: FitConfig):
    from lfdpipe.models.cds import CDS

    step, k_pos, k_ori, k_coupling = fit_sizes([p.shape[0] for p in positions], rate_hz, options)
    cds = CDS(n_components=k_pos, n_components_orientation=k_ori,
              n_components_coupling=k_coupling, objective=options.objective,
              random_state=options.seed, subsample=step, alpha=options.orientation_alpha,
              stall_tol=options.seds_stall_tol, n_iter_no_change=options.seds_n_iter_no_change)
    cds.fit(positions, quats, 1.0 / rate_hz,
            attractor=np.asarray(attractor.position), attractor_quat=np.asarray(attractor.quaternion))
    return cds


def _fallback_motion(positions: list[np.ndarray], quats: list[np.ndarray], attractor: S.Pose, rate_hz: float,
                     options: FitConfig):
    """The linear CDS of a degenerate leg (:meth:`~lfdpipe.models.cds.CDS.linear`).

    Gain k = 3 / T (1/s) with T the demos' median leg duration (s): 95 % of the way in T.
    Spreads: the RMS distance (m, at least 1 mm) and angle (rad, at least 0.01) of the leg's
    samples to the attractor.
    """
    from lfdpipe.models.cds import CDS, linear_gain

    x_star = np.asarray(attractor.position)
    R_star = rotation_from_wxyz(np.asarray(attractor.quaternion))
    dist = np.concatenate([np.linalg.norm(p - x_star, axis=1) for p in positions])
    ang = np.concatenate([np.linalg.norm((R_star.inv() * rotation_from_wxyz(q)).as_rotvec(), axis=1) for q in quats])
    duration = float(np.median([p.shape[0] / rate_hz for p in positions]))
    return CDS.linear(x_star, np.asarray(attractor.quaternion), linear_gain(duration),
                      spread_m=max(float(np.sqrt(np.mean(dist ** 2))), 1e-3),
                      spread_rad=max(float(np.sqrt(np.mean(ang ** 2))), 0.01), alpha=options.orientation_alpha)


def motion_spec(cds) -> S.Motion:
    """The spec's :class:`~lfdpipe.fsm.spec.Motion` of a fitted CDS."""
    d = cds.to_dict()

    def seds(m: Mapping[str, Any]) -> S.Seds:
        return S.Seds(attractor=m["attractor"], priors=m["priors"], means=m["means"],
                      covariances=m["covariances"], A=m["A"], b=m["b"])

    coupling = d["coupling"]
    gmm = S.Gmm(inputs=["gamma"], outputs=["r_x", "r_y", "r_z"], priors=coupling["priors"],
                means=coupling["means"], covariances=coupling["covariances"])
    return S.Motion(position=seds(d["position"]), orientation=seds(d["orientation"]), coupling=gmm,
                    alpha=float(d["alpha"]), beta=float(d["beta"]))


def _stiffness_samples(crit: Criteria, aligned_views: list[dict], frame: str, a: int, b: int
                       ) -> tuple[np.ndarray, np.ndarray]:
    """Aligned positions in ``frame`` (N·n, 3) and λ (N·n, 3) over aligned samples [a, b).

    ``aligned_views[i]`` is :func:`~lfdpipe.frames.demo_in_frames` of aligned demo ``i``.
    λ = C(x_d) − C(F_d), the force term 0 when force is not among the criteria's variables
    (the rule of :func:`lfdpipe.segment.segment`).
    """
    f = crit.frames.index(frame)
    pos_c = crit.criterion[f, crit.variables.index("position"), :, a:b]
    lam = pos_c - (crit.criterion[f, crit.variables.index("force"), :, a:b] if "force" in crit.variables else 0.0)
    X = np.vstack([v[frame].pos[a:b] for v in aligned_views])
    return X, np.tile(lam.T, (len(aligned_views), 1))


def tool_centre_point(demos: DemoSet) -> S.ToolCentrePoint | None:
    """The demonstrations' tool centre point (``meta["tcp"]``, ingest's ``[ingest.ee] tcp_topic``): mean and
    SD per axis of its offset, m, end-effector frame; None when no demonstration recorded one.

    Raises
    ------
    InputError
        Some demonstrations recorded a tool centre point and others did not (a mixed set cannot say which
        tool its poses belong to).
    """
    offsets = {d.demo_id: (d.meta.get("tcp") or {}).get("offset_m") for d in demos}
    missing = sorted(k for k, v in offsets.items() if v is None)
    if len(missing) == len(offsets):
        return None
    if missing:
        raise InputError(demos.source, f"demo {missing[0]}: no tool centre point (meta.tcp), while"
                                       f" {len(offsets) - len(missing)} other demonstrations have one;"
                                       f" record [ingest.ee] tcp_topic in every recording or in none")
    values = np.array(list(offsets.values()), dtype=float)
    return S.ToolCentrePoint(offset_m=[round(float(v), 6) for v in values.mean(axis=0)],
                             sd_m=[round(float(v), 6) for v in values.std(axis=0)], n_demos=len(values))


def fit_skill(demos: DemoSet, segments: Segmentation, aligned: DemoSet, crit: Criteria,
              options: FitConfig = FitConfig(), *, task: str = "task", frame_sources: Mapping[str, str] | None = None,
              axial_frames: Collection[str] = (), provenance: Mapping[str, Any] | None = None,
              progress: Callable[[str], None] | None = None) -> tuple[S.FsmSpec, FitReport]:
    """Fit every state's models and assemble the FSM spec (see the module docstring).

    Parameters
    ----------
    demos : DemoSet
        The ingested demonstrations, each on its own clock (``<work>/demos``).
    segments : Segmentation
        The states with every demo's boundaries (``io.load_segments`` of ``segments.json``).
    aligned, crit : DemoSet, Criteria
        The aligned demonstrations and their criteria (for the λ profile).
    frame_sources : mapping, optional
        Where a runtime reads each object frame's pose (the pipeline's topic), by frame name.
    axial_frames : collection of str
        The objects symmetric about their z axis (``[ingest.objects.<name>] symmetry = "axial"``; their tracks are
        ingested without their initial yaw): their frames get kind ``axial``, so a runtime removes it too.
    progress : callable, optional
        Called with a label after each state.

    Raises
    ------
    InputError
        The segmentation does not match the demonstrations, or a state's frame is unknown.
    """
    if len(demos) < 2:
        raise InputError(demos.source, f"fitting needs at least 2 demonstrations, got {len(demos)}")
    report = FitReport()
    rate = demos.rate_hz
    segments, label_cycle = _label_cycle(segments, demos, options)
    spans = _state_spans(segments, demos)
    tool = TOOL in crit.frames
    views = {d.demo_id: demo_in_frames(d, tool) for d in demos}
    aligned_views = [demo_in_frames(d, tool) for d in aligned]
    # contact needs force: position-only demonstrations have no contacts (every state a reach)
    contacts_all = {d.demo_id: contact_intervals(contact_mask(d.ee_force, rate)) if d.has_force else []
                    for d in demos}
    states: list[S.State] = []
    for k, st in enumerate(segments.states):
        frame = st.frame
        if frame not in crit.frames:
            raise InputError("segments.json", f"states[{k}].frame: {frame!r} is not one of {list(crit.frames)}")
        variables = S.AxisVariables(**{a: st.variables[a] for a in AXES})
        force_axes = [a for a in AXES if st.variables[a] == "force"]
        if force_axes and not demos.has_force:
            raise InputError("segments.json", f"states[{k}].variables: force on {', '.join(force_axes)}, but the"
                                              f" demonstrations have no force (re-run criteria and segment)")
        spans_k = {i: spans[i][k] for i in demos.ids}
        contacts = [[(max(s, a), min(e, b)) for s, e in contacts_all[i] if s < b and e > a]
                    for i, (a, b) in spans_k.items()]
        cyc = label_cycle if label_cycle is not None and label_cycle[0] == k else None
        repeated = cyc is not None or (bool(force_axes) and all(len(c) >= 2 for c in contacts))  # passes
        single = "press" if force_axes else "reach"      # the leg of a state that is not repeated passes
        pieces: dict[str, list[_Piece]] = {"stroke": [], "return": []} if repeated else {single: []}
        contact_pos = []
        force_control = {"stroke": True, "return": False, single: True}
        if cyc is not None:
            _, legs_of, force_control["return"] = cyc
            contacts = [[] for _ in contacts]
        for (i, (a, b)), cs in zip(spans_k.items(), contacts):
            v = views[i][frame]
            def piece(s: int, e: int) -> _Piece:
                return _Piece(v.pos[s:e], {f: w.quat[s:e] for f, w in views[i].items() if f != TOOL})

            if cyc is not None:   # the legs are the recurring label types (lfdpipe.cycles)
                for leg, s0, e0 in legs_of[i]:
                    pieces[leg].append(piece(s0, e0))
                    if leg == "stroke":
                        contacts[list(spans_k).index(i)].append((s0, e0))
                        if force_axes:
                            touching = contact_mask(demos[i].ee_force[s0:e0], rate) if demos.has_force else None
                            sel = slice(s0, e0) if touching is None or not touching.any() else \
                                np.arange(s0, e0)[touching]
                            contact_pos.append(np.column_stack([v.pos[sel], v.force[sel]]))
            elif repeated:
                pieces["stroke"] += [piece(s, e) for s, e in cs]
                pieces["return"] += [piece(e0, s1) for (_, e0), (s1, _) in zip(cs[:-1], cs[1:])]
                contact_pos += [np.column_stack([v.pos[s:e], v.force[s:e]]) for s, e in cs]
            else:
                pieces[single].append(piece(a, b))
                if force_axes:
                    contact_pos.append(np.column_stack([v.pos[a:b], v.force[a:b]]))
        legs = []
        for name, ps in pieces.items():
            long_enough = [p for p in ps if p.pos.shape[0] >= 3]
            ps = long_enough or [p for p in ps if p.pos.shape[0] >= 1]
            if not ps:
                raise InputError("segments.json", f"states[{k}] ({frame} frame), {name} leg: no samples in any "
                                                  "demonstration (re-run segment)")
            start = time.perf_counter()
            oframe = orientation_frame({f: [p.quats[f][-1] for p in ps] for f in ps[0].quats}, prefer=frame)
            quats, free_twist = untwist([p.quats[oframe] for p in ps], options.tolerance_rad)
            attractor = _mean_pose([p.pos[-1] for p in ps], [q[-1] for q in quats])
            tol_m, tol_rad = end_spread([p.pos[-1] for p in ps], [q[-1] for q in quats], attractor)
            tolerance_m = np.maximum(options.tolerance_m, tol_m)
            extent = np.max([np.abs(p.pos - np.asarray(attractor.position)).max(axis=0) for p in ps], axis=0)
            fallback = None
            if not long_enough:
                fallback = "every demonstration's leg is shorter than 3 samples"
            elif np.all(extent <= tolerance_m):
                fallback = (f"the demonstrations stay within the leg's tolerance of the attractor (at most "
                            f"{1000 * extent.max():.1f} mm away)")
            else:
                try:
                    cds = _motion([p.pos for p in ps], quats, attractor, rate, options)
                    fallback = cds.orientation_fallback_
                except (ValueError, LfdpipeError) as exc:  # regularised fits should not fail: never a crash
                    fallback = f"the CDS fit failed: {exc}"
            if fallback is not None and not fallback.startswith("orientation:"):
                fallback = f"position and orientation: linear DS ({fallback})"
                cds = _fallback_motion([p.pos for p in ps], quats, attractor, rate, options)
            if fallback is not None:  # a linear position DS deserves a warning; a held orientation is common
                log.log(logging.INFO if fallback.startswith("orientation:") else logging.WARNING,
                        "fit: states[%d] (%s frame), %s leg: %s", k, frame, name, fallback)
            attractor = S.Pose(position=attractor.position, quaternion=np.round(cds.attractor_quat_, 12).tolist())
            legs.append(S.Leg(name=name, attractor=attractor, orientation_frame=oframe, free_twist=free_twist,
                              motion=motion_spec(cds),
                              force_control=force_control[name],
                              tolerance_m=np.round(tolerance_m, 6).tolist(),
                              tolerance_rad=round(max(options.tolerance_rad, tol_rad), 6),
                              settle_speed=round(options.settle_fraction * peak_speed([p.pos for p in ps], rate), 6),
                              fallback=fallback))
            report.seconds[f"state {k} {name} motion"] = time.perf_counter() - start
        samples = np.vstack(contact_pos) if force_axes else np.zeros((0, 6))
        forces = []
        for a in force_axes:
            start = time.perf_counter()
            j = AXES.index(a)
            model = GMRProfile(options.force_components, random_state=options.seed).fit(samples[:, :3], -samples[:, 3 + j])
            forces.append(S.ForceProfile(axis=a, model=S.Gmm(**model.to_gmm(["x", "y", "z"], [f"force_{a}"]))))
            report.seconds[f"state {k} force {a}"] = time.perf_counter() - start
        start = time.perf_counter()
        X, lam = _stiffness_samples(crit, aligned_views, frame, st.start_index, st.end_index)
        lam_model = GMRProfile(options.stiffness_components, random_state=options.seed).fit(X, lam)
        report.seconds[f"state {k} stiffness"] = time.perf_counter() - start
        stiffness = S.Stiffness(base=list(options.base_stiffness), rotational=options.rotational_stiffness,
                                map=S.StiffnessMap(offset=options.stiffness_offset, gain=options.stiffness_gain,
                                                   min=options.stiffness_min, max=options.stiffness_max),
                                model=S.Gmm(**lam_model.to_gmm(["x", "y", "z"], [f"lambda_{a}" for a in AXES])))
        durations = [(b - a) / rate for a, b in spans_k.values()]
        n_passes = [len(c) for c in contacts]
        passes = (options.passes or int(round(float(np.median(n_passes))))) if repeated else 1
        exit_ = S.Exit(kind="passes" if repeated else "attractor", passes=passes,
                       timeout_s=round(options.timeout_factor * max(durations), 6))
        name = "passes" if repeated else ("contact" if force_axes else "reach")   # see the module docstring
        states.append(S.State(index=k, name=name, frame=frame, variables=variables,
                              lambda_mean=S.AxisValues(**{a: float(st.lam[a]) for a in AXES}),
                              legs=legs, force=forces, stiffness=stiffness, exit=exit_,
                              demonstrated=S.Demonstrated(n_demos=len(demos), duration_s=[round(x, 6) for x in durations],
                                                          passes=n_passes)))
        if progress:
            progress(f"state {k} {name}")
    sources = dict(frame_sources or {})
    frames = [S.Frame(name=f, kind="base" if f == BASE else "tool" if f == TOOL else "axial" if f in axial_frames
                      else "object", source=sources.get(f, "")) for f in crit.frames]
    transitions = [S.Transition(source=k, target=k + 1 if k + 1 < len(states) else None, condition="exit")
                   for k in range(len(states))]
    prov = dict(provenance or {})
    spec = S.FsmSpec(schema=S.FSM_SCHEMA, task=task, rate_hz=float(rate), frames=frames, states=states,
                     transitions=transitions, tcp=tool_centre_point(demos),
                     provenance=S.Provenance(lfdpipe_version=__version__, pipeline=str(prov.get("pipeline", "")),
                                             inputs=dict(prov.get("inputs", {})), seed=options.seed,
                                             options=options.to_dict()))
    return spec, report


CYCLE_LEG_AGREEMENT = 0.8
"""With force data, a label cycle needs at least this share of each demo's stroke instances mostly in contact,
and of its return instances mostly out of it (:func:`_label_cycle`)."""


def _label_cycle(segments: Segmentation, demos: DemoSet, options: FitConfig
                 ) -> tuple[Segmentation, tuple[int, dict, bool] | None]:
    """The segmentation with the states a shared-label cycle covers made one, and ``(k, legs, return
    force control)`` (:func:`_cycle_legs`).

    Only with ``[fit] cycles = "labels"`` and a segmentation with shared labels (``demo_sequences``);
    otherwise, or when the labels do not recur in every demo alike (:func:`lfdpipe.cycles.shared_cycle`),
    the segmentation unchanged and None (contact counting decides, as before).
    """
    from lfdpipe.cycles import merge_cycle_states, shared_cycle

    if options.cycles != "labels" or not segments.demo_sequences:
        return segments, None
    durations = {d.demo_id: d.n_steps / demos.rate_hz for d in demos}
    sequences = {d: segments.demo_sequences[d] for d in demos.ids if d in segments.demo_sequences}
    if len(sequences) != len(durations):
        return segments, None
    cycle, why = shared_cycle(sequences, durations, min_repeats=options.cycle_min_repeats,
                              same_labels=not demos.has_force)
    if cycle is None:
        log.info("fit: no cycle from the shared labels (%s): contact counting decides", why)
        return segments, None
    legs_of, stroke, return_force = _cycle_legs(cycle, demos, demos.rate_hz)
    for d, c in cycle.demos.items():  # one period: one stroke, then one return (cyclically)
        legs = [lab in stroke for lab in c.pattern]
        if sum(a != b for a, b in zip(legs, legs[1:] + legs[:1])) != 2:
            log.info("fit: demo %s's cycle %s is not one stroke and one return per period: contact counting"
                     " decides", d, list(c.pattern))
            return segments, None
    if demos.has_force and not return_force:  # each leg instance must be what its leg is: in contact, or not
        for d in demos:
            touching = contact_mask(d.ee_force, demos.rate_hz)
            for name in ("stroke", "return"):
                shares = [touching[a:b].mean() >= 0.5 for n, a, b in legs_of[d.demo_id] if n == name]
                agree = float(np.mean(shares)) if name == "stroke" else 1.0 - float(np.mean(shares))
                if agree < CYCLE_LEG_AGREEMENT:
                    log.info("fit: in demo %s only %.0f %% of the %s legs are %s contact: contact counting decides",
                             d.demo_id, 100 * agree, name, "in" if name == "stroke" else "out of")
                    return segments, None
    merged = merge_cycle_states(segments, cycle, durations, demos.rate_hz)
    if merged is None:
        log.info("fit: the shared labels' cycle does not cover consecutive states: contact counting decides")
        return segments, None
    log.info("fit: state %d cycles labels %s (%s repetitions per demo)", merged[1], list(cycle.pattern),
             [c.repeats for c in cycle.demos.values()])
    return merged[0], (merged[1], legs_of, return_force)


def _cycle_legs(cycle, demos: DemoSet, rate: float) -> tuple[dict[str, list[tuple[str, int, int]]], set[int], bool]:
    """Per demo, its cycle's legs ``(name, start, end)`` in samples of its own clock; the stroke's labels;
    whether the return leg is force-controlled.

    A label of the pattern belongs to the ``stroke`` leg when at least half of its samples, over all
    demos, are in contact (:func:`lfdpipe.contact.contact_mask`), else to ``return``; consecutive
    runs of one leg are one leg instance. Without force, or when no label or every label is in
    contact, the pattern's first label is the stroke and the others the return; the return leg is
    force-controlled only when its labels are in contact too.
    """
    touching = {d.demo_id: contact_mask(d.ee_force, rate) if d.has_force else np.zeros(d.n_steps, bool)
                for d in demos}
    share = {}
    labels = sorted({lab for c in cycle.demos.values() for _, _, lab in c.runs})
    for label in labels:
        hits = total = 0
        for d, c in cycle.demos.items():
            for a, b, lab in c.runs:
                if lab == label:
                    s0, e0 = int(round(a * rate)), int(round(b * rate))
                    hits += int(touching[d][s0:e0].sum())
                    total += max(e0 - s0, 0)
        share[label] = hits / max(total, 1)
    stroke = {lab for lab in labels if share[lab] >= 0.5}
    return_force = False
    if not stroke or len(stroke) == len(labels):
        return_force = bool(stroke)
        stroke = {cycle.pattern[0]}
    out: dict[str, list[tuple[str, int, int]]] = {}
    for d, c in cycle.demos.items():
        legs: list[list] = []
        for a, b, lab in c.runs:
            name = "stroke" if lab in stroke else "return"
            s0, e0 = int(round(a * rate)), min(int(round(b * rate)), demos[d].n_steps)
            if legs and legs[-1][0] == name:
                legs[-1][2] = e0
            else:
                legs.append([name, s0, e0])
        out[d] = [tuple(x) for x in legs if x[2] > x[1]]
    return out, stroke, return_force


def fit_inputs(cfg) -> tuple[DemoSet, Segmentation, DemoSet, Criteria, dict[str, Any]]:
    """What the ``fit`` stage reads: demos, segmentation, aligned demos, criteria, and :func:`fit_skill`'s
    keyword arguments (task, frame sources, provenance with the inputs' SHA-256)."""
    from lfdpipe.io import load_criteria, load_demoset, load_segments, sha256_file, shown_path

    paths = cfg.pipeline
    segments = load_segments(paths.segments)
    demos = load_demoset(paths.demos, stage="fit")
    aligned = load_demoset(paths.aligned, stage="fit")
    crit = load_criteria(paths.criteria_table)
    inputs = {shown_path(p): sha256_file(p) for p in [paths.segments, paths.criteria_table, *sorted(paths.demos.glob("*.parquet"))]}
    kwargs = {"task": paths.name, "frame_sources": {o.name: o.topic or o.name for o in cfg.ingest.objects},
              "axial_frames": cfg.ingest.axial_objects,
              "provenance": {"pipeline": str(cfg.path), "inputs": inputs}}
    return demos, segments, aligned, crit, kwargs


def run_fit(cfg, out=None, progress=None) -> tuple[S.FsmSpec, FitReport, Path]:
    """The ``fit`` stage: segments.json, criteria, demos and aligned demos → ``<processed>/fsm.json``
    (several arms: :func:`lfdpipe.fit_arms.run_fit_arms`, an ``lfdpipe.fsm/3`` spec).

    The spec is checked (``fsm.validate.semantic_problems``) before it is written: a fit that
    cannot be executed is refused with the first problems. At the pipeline's own location (no
    ``out``) the states' table of ``fsm show`` goes to ``<reports>/fsm.md`` as well. Returns the
    spec, the timings and the path written (``out`` overrides the pipeline's).
    """
    from lfdpipe.fsm.show import states_table
    from lfdpipe.fsm.validate import semantic_problems
    from lfdpipe.io import atomic_write_bytes, write_json
    from lfdpipe.progress import SILENT

    if cfg.ingest.multi_arm:  # several arms: lfdpipe.fsm/3
        from lfdpipe.fit_arms import run_fit_arms

        return run_fit_arms(cfg, out, progress)
    progress = progress or SILENT
    paths = cfg.pipeline
    demos, segments, aligned, crit, kwargs = fit_inputs(cfg)
    progress.start("fit", len(segments.states))
    spec, report = fit_skill(demos, segments, aligned, crit, cfg.fit, **kwargs,
                             progress=lambda label: progress.advance())
    problems = semantic_problems(spec)
    if problems:  # a fit that cannot be executed is a bug or degenerate data: say where
        raise InputError(paths.segments, "the fitted spec is not valid: " + "; ".join(problems[:3]))
    written = write_json(out or paths.fsm, spec.to_dict())
    if out is None:
        atomic_write_bytes(paths.reports / "fsm.md", states_table(spec).encode())
    return spec, report, written
