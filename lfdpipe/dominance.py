"""Arm dominance from the two arms' criteria (Pais & Billard, HRI 2014, "Bi-manual coordination").

The paper: "Comparing the obtained criteria between the two arms allows us to determine at
each time step which arm is dominating in either position or force applied in the task." The
dominant (active) arm's motion and force are encoded as for one arm; the passive arm's force and
stiffness are encoded as functions of the active arm's force (:mod:`lfdpipe.models.coupling`).

Input: per arm a :class:`~lfdpipe.records.Criteria` (eqs. 3–5 of the T-RO paper) on **one
shared aligned clock** (same ``t``; the shared objects are frames of every arm, while ``base``
and ``tool`` are each arm's own). Output: a :class:`~lfdpipe.records.Dominance` (per variable
and sample, the dominant arm or none, and the margin) and, per state, each arm's role
(:func:`state_roles`).

What the paper leaves open, and what is done here
-------------------------------------------------
- **One scale for both arms.** Each arm's ``Criteria`` is normalised by its own per-variable
  scale (the 99th percentile of its ``var_win``), so a passive arm whose force barely changes
  would reach criteria as large as the active arm's. Here the criteria are recomputed from the
  raw variances with one scale per variable shared by the arms: the ``scale_percentile`` of the
  pooled ``var_win`` of every arm, frame, axis and sample (the T-RO normalisation applied to the
  two arms as one data set). Without that the comparison is meaningless.
- **How axes combine.** A variable's evidence in a frame is the criterion of its whole
  3-vector, the mean over axes of the normalised traces:
  ``c = (clip(Σ_a var_win / s, 0, 3) − clip(Σ_a var_trial / s, 0, 3)) / 3`` in [−1, 1]
  (:func:`lfdpipe.segment.frame_criterion` divided by 3, on the shared scale). Traces do not
  change under a rotation of the frame, and the two arms' base frames are rotated against each
  other: a per-axis maximum would favour the arm whose force happens to line up with its axes.
- **Which frame counts.** By default the best frame: an arm's score is the largest ``c`` over
  the frames considered (``options.frames``; default :func:`common_frames`, the frames every arm
  has: base and the shared objects, not the frames named after another arm, where the motion is
  relative and both arms score alike) in which the
  variable changes beyond noise (the trace test of :func:`lfdpipe.segment.frame_significant`,
  with the arm's own noise); NaN where it changes in none (no evidence). ``frame_labels``
  (per arm, a frame index per sample, e.g. its ``Segmentation.frame_label``) restricts each arm
  to the frame its state selects instead.
- **Floor, ties, none.** A score counts only above ``min_score`` (default 0: the variable
  changes within a demonstration more than it differs across them, the T-RO postulate of a
  constraint); below it, or without evidence, the arm's score is floored to ``min_score``. The
  margin is the best floored score minus the runner-up's (≥ 0). An arm dominates at a sample
  when the margin exceeds ``min_margin`` (default 0.1 in criterion units, a twentieth of its
  range [−1, 1]): near-equal evidence is symmetric coordination, and both arms at the floor
  (neither holds a constraint in that variable) is none. Exact ties are therefore none, never "the first arm",
  so swapping the arms swaps the answer exactly.
- **The arm that moves** (``activity``, on by default; position only). Where the criteria decide
  nothing, the one arm whose position changes beyond noise relative to the task (:func:`moving`:
  in a shared object's frame, base without objects) dominates while the other holds still: the
  paper's passive arm, "whose motion is insignificant". The criteria alone miss it on a periodic
  motion done a different number of times per demonstration (stirring 2-4 rounds): aligned, the
  demos' phases differ, so the stirring arm's position varies across demos as much as within a
  window (criterion ≈ 0), and the reaction force mirrors the active force, so force decides
  nothing either (measured on the simulated stirring world: no dominance anywhere without it; the
  stirring arm over the whole stir with it). Swapping the arms still swaps the answer. "Holds
  still" is relative (``activity_ratio``, default 10): the mover's position variance within the
  window is at least ten times the other arm's in the same frame. The significance test alone
  (above the tracking noise) is not enough: a grasp's compliance moves the holding hand by about a
  millimetre relative to the bowl (var_win ≈ 1e-6 m², at the noise threshold 0.8–1.2e-6 m², against
  the stirring hand's 1e-4–3e-4 m² on the stirring world), so the holding hand flickered between
  still and moving and the stir went undecided in the bowl's frame once its placed yaw was removed.
- **Against flicker.** The per-sample decisions (``Dominance.raw``) are voted over a centred
  window of ``vote_window_s`` (default 3ω, as the segmenter's variable vote ω2,
  :data:`lfdpipe.windows.VARIABLE_FACTOR`) with the labels none / arm 0 / arm 1 …, a tie of
  the counts giving none; then a dominance run shorter than ``min_duration_s`` (default ω,
  as ``min_state_s``) becomes none. The vote also bridges the plateau of a sustained press:
  the criterion measures change within ω, so a force held constant for longer than ω scores
  about 0 in its middle (eq. 5 as written), while the ramps on either side score high. The
  margin is reported per sample, unsmoothed.
- **Roles per state** (:func:`state_roles`). An arm is *active* in a variable over a state when
  it dominates on at least ``min_share`` (default ½) of the state's samples and more than any
  other arm; the others are then *passive*. Otherwise every arm is *independent* (the paper's
  uncoordinated phases: each arm is encoded on its own). The state's *leader* is the one arm
  active in some variable and passive in none. A reaction force mirrors the active force
  (``F_P ≈ −F_A``), so both arms' force criteria are about equal and force is usually
  independent; the leader is then the arm that dominates in position (the one that moves
  consistently while the other holds still), and the other arm is the passive one whose force
  and stiffness are encoded on the leader's force (:mod:`lfdpipe.models.coupling`).

The variance criteria do not see the demonstrator's hand configuration (the glove of the paper's
setup); that information is not in lfdpipe's recordings.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np
from scipy.ndimage import uniform_filter1d

from lfdpipe import windows
from lfdpipe.config import DominanceConfig
from lfdpipe.errors import InputError
from lfdpipe.records import DOMINANCE_VARIABLES, NO_ARM, Criteria, Dominance, Segmentation, State, StateRoles

TIE_TOL = 1e-9  # margins at or below this are ties (float noise of equal sums)


@dataclass(frozen=True)
class _Resolved:
    variables: tuple[str, ...]
    vote_window: int   # samples
    min_duration: int  # samples


def check_clock(criteria: Mapping[str, Criteria]) -> np.ndarray:
    """The shared clock of every arm's criteria, shape (T,), s; ``ValueError`` unless ≥ 2 arms share it."""
    if len(criteria) < 2:
        raise ValueError(f"arm dominance needs at least two arms, got {list(criteria)}")
    arms = list(criteria)
    t = np.asarray(criteria[arms[0]].t, dtype=np.float64)
    for arm in arms[1:]:
        other = np.asarray(criteria[arm].t, dtype=np.float64)
        if other.shape != t.shape or not np.allclose(other, t, rtol=0.0, atol=1e-9):
            raise ValueError(f"arms {arms[0]!r} and {arm!r} are not on one aligned clock "
                             f"({t.size} and {other.size} samples): align them together first")
    return t


def shared_scale(criteria: Mapping[str, Criteria], variable: str) -> float:
    """One normalisation scale of ``variable`` for every arm, unit².

    The ``scale_percentile`` (every arm's criteria options must agree on it) of the pooled raw
    ``var_win`` of all arms, frames, axes and samples; 1 where that is 0 (nothing changes).
    """
    pcts = {float(c.options.scale_percentile) for c in criteria.values()}
    if len(pcts) != 1:
        raise ValueError(f"the arms' criteria use different scale percentiles {sorted(pcts)}")
    pooled = np.concatenate([c.var_win[:, c.variables.index(variable)].ravel() for c in criteria.values()])
    s = float(np.percentile(pooled, pcts.pop()))
    return s if s > 0 else 1.0


def vector_criterion(crit: Criteria, variable: str, scale: float) -> tuple[np.ndarray, np.ndarray]:
    """One arm's 3-vector criterion of ``variable`` on ``scale`` and where it is significant, (F, T) each.

    ``c = (clip(Σ_a var_win / s, 0, 3) − clip(Σ_a var_trial / s, 0, 3)) / 3`` ∈ [−1, 1]
    (dimensionless); significant where ``Σ_a var_win > κ · noise_trace`` (the arm's own noise
    and κ = ``crit.options.significance``).
    """
    v = crit.variables.index(variable)
    win, trial = crit.var_win[:, v].sum(axis=1), crit.var_trial[:, v].sum(axis=1)      # (F, T)
    c = (np.clip(win / scale, 0.0, 3.0) - np.clip(trial / scale, 0.0, 3.0)) / 3.0
    sig = win > crit.options.significance * np.asarray(crit.noise_trace)[:, v, None]
    return c, sig


def common_frames(criteria: Mapping[str, Criteria]) -> tuple[str, ...]:
    """The frames every arm's criteria have (in the first arm's order): ``base`` and the shared objects.

    Not the frames an arm's view names after another arm (:meth:`lfdpipe.records.MultiArmDemo.arm`): in
    them the motion is relative, and the relative motion of the holding arm in the stirring arm's frame is
    as consistent as that of the stirring arm in the holding arm's, so both arms would score alike
    (measured: 0.37 each on the stirring case of ``tests/test_fit_arms.py``, no dominance at all). Nor
    ``tool``, each arm's own axes.
    """
    arms = list(criteria)
    first = criteria[arms[0]].frames
    return tuple(f for f in first if f not in arms and all(f in c.frames for c in criteria.values()))


def arm_scores(criteria: Mapping[str, Criteria], variable: str, frames: Sequence[str] = (),
               frame_labels: Mapping[str, np.ndarray] | None = None) -> np.ndarray:
    """Each arm's evidence for ``variable`` per sample, shape (A, T), in [−1, 1]; NaN: none.

    The best :func:`vector_criterion` (on :func:`shared_scale`) over the frames considered where
    it is significant: ``frames`` (names each arm has; empty: :func:`common_frames`, the frames every
    arm has), or, with ``frame_labels[arm]`` (T,) (frame indices into that arm's ``crit.frames``), the
    labelled frame.
    """
    scale = shared_scale(criteria, variable)
    frames = tuple(frames) or common_frames(criteria)
    out = []
    for arm, crit in criteria.items():
        c, sig = vector_criterion(crit, variable, scale)
        masked = np.where(sig, c, np.nan)                                     # (F, T)
        if frame_labels is not None and arm in frame_labels:
            label = np.asarray(frame_labels[arm], dtype=int)
            if label.shape != (c.shape[1],) or label.min() < 0 or label.max() >= c.shape[0]:
                raise ValueError(f"frame_labels[{arm!r}]: expected {c.shape[1]} frame indices < {c.shape[0]}")
            out.append(masked[label, np.arange(c.shape[1])])
            continue
        if frames:
            missing = [f for f in frames if f not in crit.frames]
            if missing:
                raise ValueError(f"frame {missing[0]!r} is not a frame of arm {arm!r} (frames {list(crit.frames)})")
            masked = masked[[crit.frames.index(f) for f in frames]]
        best = np.where(np.isnan(masked), -np.inf, masked).max(axis=0)
        out.append(np.where(np.isneginf(best), np.nan, best))
    return np.stack(out)


def decide(scores: np.ndarray, min_score: float = 0.0, min_margin: float = 0.1) -> tuple[np.ndarray, np.ndarray]:
    """Per-sample dominance from the arms' scores (A, T): (arm index or ``NO_ARM``, margin), each (T,).

    Scores are floored to ``min_score`` (NaN too); the margin is the best floored score minus the
    runner-up's; the best arm dominates where the margin exceeds ``max(min_margin, TIE_TOL)``.
    """
    floored = np.where(np.isnan(scores) | (scores < min_score), min_score, scores)
    order = np.sort(floored, axis=0)
    margin = order[-1] - order[-2]
    best = floored.argmax(axis=0)
    return np.where(margin > max(min_margin, TIE_TOL), best, NO_ARM), margin


def vote(labels: np.ndarray, n_arms: int, window: int) -> np.ndarray:
    """Majority of ``labels`` (T,) (arm indices and ``NO_ARM``) over a centred window (made odd).

    A tie between the most frequent labels gives ``NO_ARM`` (no arm is preferred: the vote is
    symmetric in the arms). At the ends the window is padded with the end labels.
    """
    onehot = np.eye(n_arms + 1)[np.asarray(labels) + 1]                       # column 0: none
    counts = np.round(uniform_filter1d(onehot, size=max(1, int(window)) | 1, axis=0, mode="nearest"), 9)
    top = counts.max(axis=1, keepdims=True)
    unique = (counts == top).sum(axis=1) == 1
    return np.where(unique, counts.argmax(axis=1) - 1, NO_ARM)


def drop_short(labels: np.ndarray, min_len: int) -> np.ndarray:
    """``labels`` (T,) with every run of an arm shorter than ``min_len`` samples set to ``NO_ARM``."""
    out = np.asarray(labels).copy()
    if out.size == 0:
        return out
    starts = np.flatnonzero(np.concatenate([[True], out[1:] != out[:-1]]))
    ends = np.append(starts[1:], out.size)
    for a, b in zip(starts, ends):
        if out[a] != NO_ARM and b - a < min_len:
            out[a:b] = NO_ARM
    return out


def resolve(criteria: Mapping[str, Criteria], options: DominanceConfig) -> _Resolved:
    """The variables every arm has, and the vote window and minimum run in samples."""
    for v in options.variables:
        if v not in DOMINANCE_VARIABLES:
            raise ValueError(f"dominance variable {v!r}: expected some of {DOMINANCE_VARIABLES}")
    variables = tuple(v for v in options.variables if all(v in c.variables for c in criteria.values()))
    if not variables:
        raise ValueError(f"no variable among {list(options.variables)} is in every arm's criteria")
    first = next(iter(criteria.values()))
    rate = first.rate_hz
    omega = max(c.window for c in criteria.values()) / rate

    def samples(value: float | None, factor: float) -> int:
        return max(1, int(round((factor * omega if value is None else float(value)) * rate)))

    return _Resolved(variables, samples(options.vote_window_s, windows.VARIABLE_FACTOR),
                     samples(options.min_duration_s, windows.MIN_STATE_FACTOR))


def arm_dominance(criteria: Mapping[str, Criteria], options: DominanceConfig = DominanceConfig(),
                  frame_labels: Mapping[str, np.ndarray] | None = None) -> Dominance:
    """Which arm dominates each variable at each sample of the shared aligned clock.

    Parameters
    ----------
    criteria : Mapping[str, Criteria]
        Arm name → that arm's criteria, all on one aligned clock (``t`` equal); at least two.
        The order of the mapping is the order of ``Dominance.arms``.
    options : DominanceConfig
    frame_labels : Mapping[str, ndarray of int, shape (T,)], optional
        Per arm, the frame (index into its ``crit.frames``) whose criterion counts at each
        sample, e.g. its ``Segmentation.frame_label``; default: the best frame (module docstring).

    Returns
    -------
    Dominance
        ``score`` (A, V, T), ``raw`` and ``dominant`` (V, T) arm indices or ``NO_ARM``, ``margin``
        (V, T); see :class:`~lfdpipe.records.Dominance`.
    """
    t = check_clock(criteria)
    res = resolve(criteria, options)
    arms = tuple(criteria)
    scores, raws, doms, margins = [], [], [], []
    for v in res.variables:
        s = arm_scores(criteria, v, options.frames, frame_labels)
        raw, margin = decide(s, options.min_score, options.min_margin)
        if v == "position" and options.activity:
            raw = the_only_mover(raw, moving(criteria, options.activity_ratio))
        scores.append(s)
        raws.append(raw)
        margins.append(margin)
        doms.append(drop_short(vote(raw, len(arms), res.vote_window), res.min_duration))
    return Dominance(t=t.copy(), arms=arms, variables=res.variables, score=np.stack(scores, axis=1),
                     raw=np.stack(raws), dominant=np.stack(doms), margin=np.stack(margins),
                     options={**options.to_dict(), "vote_window": res.vote_window,
                              "min_duration": res.min_duration})


def object_frames(criteria: Mapping[str, Criteria]) -> tuple[str, ...]:
    """The frames an arm's motion *relative to the task* is read in: the shared objects (:func:`common_frames`
    without ``base`` and ``tool``), or ``base`` when no object is tracked."""
    shared = tuple(f for f in common_frames(criteria) if f not in ("base", "tool"))
    return shared or ("base",)


def moving(criteria: Mapping[str, Criteria], ratio: float = 1.0) -> np.ndarray:
    """Per arm and sample, whether its position changes beyond noise relative to the task and beyond the other
    arms (A, T) bool: in some :func:`object_frames` frame, the trace of its position's ``var_win`` exceeds
    ``κ · noise_trace`` (its criteria's significance test) and is at least ``ratio`` times every other arm's
    there. ``ratio`` = 1 is the significance test alone."""
    frames = object_frames(criteria)
    wins, sigs = [], []
    for crit in criteria.values():
        _, sig = vector_criterion(crit, "position", 1.0)
        idx = [crit.frames.index(f) for f in frames]
        v = crit.variables.index("position")
        wins.append(crit.var_win[idx, v].sum(axis=1))          # (frames, T), m²
        sigs.append(sig[idx])
    win, sig = np.stack(wins), np.stack(sigs)                    # (A, frames, T)
    if ratio <= 1.0 or len(criteria) < 2:
        return sig.any(axis=1)
    others = np.stack([np.delete(win, a, axis=0).max(axis=0) for a in range(win.shape[0])])
    return (sig & (win >= ratio * others)).any(axis=1)


def the_only_mover(raw: np.ndarray, moves: np.ndarray) -> np.ndarray:
    """``raw`` (T,) with every undecided sample (``NO_ARM``) given to the one arm that moves there, if exactly
    one does (``moves``, (A, T) bool): the paper's passive arm, whose "motion is insignificant"."""
    only = moves.sum(axis=0) == 1
    return np.where((raw == NO_ARM) & only, moves.argmax(axis=0), raw)


def _span(state: State | tuple[int, int]) -> tuple[int, int]:
    if isinstance(state, State):
        return state.start_index, state.end_index
    a, b = state
    return int(a), int(b)


def state_roles(dom: Dominance, states: Sequence[State] | Sequence[tuple[int, int]],
                min_share: float | None = None) -> tuple[StateRoles, ...]:
    """Each arm's role per state and variable (``"active"``, ``"passive"`` or ``"independent"``), and the leader.

    Parameters
    ----------
    dom : Dominance
    states : sequence of State, or of (start_index, end_index)
        Spans of the shared aligned clock (start inclusive, end exclusive), e.g. the states of a
        segmentation on that clock.
    min_share : float, optional
        Share of the state's samples on which an arm must dominate (and more than any other arm)
        to be active; default ``dom.options["min_share"]`` (½).
    """
    share_min = float(dom.options.get("min_share", 0.5) if min_share is None else min_share)
    T = dom.t.size
    out = []
    for k, state in enumerate(states):
        a, b = _span(state)
        if not 0 <= a < b <= T:
            raise ValueError(f"state {k}: span [{a}, {b}) is not inside the {T} aligned samples")
        roles: dict[str, dict[str, str]] = {arm: {} for arm in dom.arms}
        dominant: dict[str, str | None] = {}
        share: dict[str, float] = {}
        for v, var in enumerate(dom.variables):
            counts = np.array([(dom.dominant[v, a:b] == i).sum() for i in range(len(dom.arms))]) / (b - a)
            best = int(counts.argmax())
            unique = (counts == counts[best]).sum() == 1
            share[var] = round(float(counts[best]), 6)
            if unique and counts[best] >= share_min - 1e-12 and counts[best] > 0:
                dominant[var] = dom.arms[best]
                for i, arm in enumerate(dom.arms):
                    roles[arm][var] = "active" if i == best else "passive"
            else:
                dominant[var] = None
                for arm in dom.arms:
                    roles[arm][var] = "independent"
        leaders = [arm for arm in dom.arms if "active" in roles[arm].values() and "passive" not in roles[arm].values()]
        out.append(StateRoles(index=k, start_index=a, end_index=b, roles=roles, dominant=dominant, share=share,
                              leader=leaders[0] if len(leaders) == 1 else None))
    return tuple(out)


def save_dominance(path: str | Path, dom: Dominance, provenance: Mapping[str, Any] | None = None) -> Path:
    """Write ``dom`` as a Parquet long table (:meth:`Dominance.to_columns`, metadata with provenance)."""
    from lfdpipe.io import write_parquet

    return write_parquet(path, dom.to_columns(), {**dom.metadata(), **dict(provenance or {})})


def load_dominance(path: str | Path) -> Dominance:
    """Read what :func:`save_dominance` wrote."""
    from lfdpipe.errors import InputError
    from lfdpipe.io import read_parquet

    cols, meta = read_parquet(path)
    try:
        return Dominance.from_columns(cols, meta)
    except ValueError as exc:
        raise InputError(path, str(exc)) from None


def joint_spans(segs: Mapping[str, Segmentation]) -> list[tuple[int, int, dict[str, int]]]:
    """The joint states of several arms' segmentations on their shared clock: the spans between every state
    boundary of any arm, ``(start_index, end_index, {arm: that arm's state index})`` (start inclusive, end
    exclusive), in order. Within a joint state no arm changes state: the unit over which the arms'
    coupling is read (the HRI'14 paper's Fig. 2 draws each arm's segments and their coupling)."""
    arms = list(segs)
    ends = {arm: [st.end_index for st in segs[arm].states] for arm in arms}
    T = max(e[-1] for e in ends.values())
    cuts = sorted({0, T, *(b for arm in arms for st in segs[arm].states for b in (st.start_index, st.end_index))})
    out = []
    for a, b in zip(cuts[:-1], cuts[1:]):
        owners = {arm: next(k for k, st in enumerate(segs[arm].states) if st.start_index <= a < st.end_index)
                  for arm in arms if any(st.start_index <= a < st.end_index for st in segs[arm].states)}
        if b > a and len(owners) == len(arms):
            out.append((a, b, owners))
    return out


def roles_markdown(dom: Dominance, spans: Sequence[tuple[int, int, Mapping[str, int]]],
                   roles: Sequence[StateRoles]) -> str:
    """The per-joint-state table of ``reports/dominance.md``: the span (aligned seconds), each arm's state,
    each arm's role per variable (A active, P passive, – independent), the dominant arm's share, the leader."""
    letters = {"active": "A", "passive": "P", "independent": "–"}
    head = (["joint state", "aligned span [s]"] + [f"{arm} state" for arm in dom.arms]
            + [f"{arm} ({'/'.join(dom.variables)})" for arm in dom.arms]
            + [f"dominant {v} (share)" for v in dom.variables] + ["leader"])
    dt = float(dom.t[1] - dom.t[0]) if dom.t.size > 1 else 0.0
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for k, ((a, b, owners), r) in enumerate(zip(spans, roles)):
        cells = [str(k), f"{dom.t[a]:.2f}–{dom.t[a] + (b - a) * dt:.2f}"]
        cells += [str(owners[arm]) for arm in dom.arms]
        cells += ["/".join(letters[r.roles[arm][v]] for v in dom.variables) for arm in dom.arms]
        cells += [f"{r.dominant[v] or 'none'} ({r.share[v]:.0%})" for v in dom.variables]
        cells.append(r.leader or "none")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def run_dominance(cfg) -> tuple[Dominance, tuple[StateRoles, ...]]:
    """The ``dominance`` stage (several arms): the arms' criteria and segments → ``<work>/dominance.parquet``
    (the per-sample dominance, and in its metadata the arms' roles per joint state, :func:`joint_spans`),
    ``<reports>/dominance.md`` and ``<reports>/figures/dominance.png`` (the paper's Fig. 2)."""
    from lfdpipe.io import atomic_write_bytes, load_arm_criteria, load_arm_segments, provenance, shown_path
    from lfdpipe.report.dominance_figure import plot_dominance
    from lfdpipe.report.figures import save_figure

    paths = cfg.pipeline
    crits = load_arm_criteria(paths.criteria_table)
    segs = load_arm_segments(paths.segments)
    if list(segs) != list(crits):
        raise InputError(paths.segments, f"arms {list(segs)} differ from the criteria's {list(crits)}"
                                         " (run `lfdpipe segment` again)")
    dom = arm_dominance(crits, cfg.dominance)
    spans = joint_spans(segs)
    roles = state_roles(dom, [(a, b) for a, b, _ in spans], cfg.dominance.min_share)
    prov = provenance(cfg, cfg.dominance.to_dict(), paths.criteria_table)
    prov["joint_states"] = [{**r.to_dict(), "arm_states": dict(owners)} for r, (_, _, owners) in zip(roles, spans)]
    save_dominance(paths.dominance_table, dom, prov)
    figure = save_figure(plot_dominance(dom, roles), paths.figures / "dominance.png")
    text = "\n\n".join([
        f"# Arm dominance: {cfg.pipeline.name}",
        (f"Which arm dominates, per aligned sample, in {' and '.join(dom.variables)} (Pais & Billard, HRI 2014; "
         f"`lfdpipe dominance`, docs/bimanual.md), from the arms' criteria in `{shown_path(paths.criteria_table)}`, "
         f"and each arm's role in every joint state (the spans where no arm changes state, from "
         f"`{shown_path(paths.segments)}`): A active, P passive, – independent. The leader is the arm active "
         f"in some variable and passive in none."),
        roles_markdown(dom, spans, roles),
        f"![dominance](figures/{figure.name})", ""])
    atomic_write_bytes(paths.reports / "dominance.md", text.encode())
    return dom, roles
