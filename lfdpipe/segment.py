"""Task constraints and segmentation from the criteria (Pais et al., Algorithm 1).

On the aligned clock the segmenter decides, at every sample, the reference
frame and, in that frame, the variable of interest per axis; a state boundary
is placed wherever either decision changes, short states are merged, and every
state gets its stiffness modulation factor ``λ_d = C(x_d) − C(F_d)`` (eq. 6).

Decisions, and where they differ from the letter of the paper
-------------------------------------------------------------
- **Frame score.** The paper takes, at each sample, the single largest
  criterion over all frames, variables and axes. That maximum depends on how a
  frame's axes happen to line up with the motion (the same contact force reads
  larger on an axis it is aligned with). Here a frame scores, summed over its
  variables, the criterion of each variable's whole 3-vector
  (:func:`frame_criterion`: traces of the across-trial and in-window covariance,
  normalised by the variable's scale and clipped to [0, 3]), counting only
  variables that change beyond noise in that frame (:func:`frame_significant`,
  also on traces). Traces do not change under a constant rotation, so a frame
  that is a constant rigid transform of another (a grater bolted to the table
  of a fixed robot) scores the same as it to float rounding; scores within
  ``TIE_TOL`` tie, and ties go to the earlier frame. Per-axis clipping and
  per-axis significance would break that tie and make the vote flip.
- **Rigidly attached frames.** A tracked object clamped to base is a constant
  transform of it only up to tracking noise, which breaks the tie at random
  samples. The criteria stage detects such classes (``crit.rigid_to``,
  :func:`lfdpipe.frames.rigid_classes`); every member takes the score and
  end-point spread of the class's earliest frame (an exact tie). Within a class,
  the member whose axes line up with the contact normal
  (:func:`normal_alignment`) takes the samples and states that control force;
  a position-only state takes the earliest member.
- **Votes.** The paper votes in disjoint blocks ``t = 1 : ω : T``, which puts
  every boundary on a block edge. Here every sample gets the majority of the
  per-sample winners over a centred sliding window (ω1 = ``frame_window_s`` for
  the frame, ω2 = ``variable_window_s`` for the variables), so boundaries fall
  where the evidence changes. Ties go to the earlier label: ``base`` before the
  objects (in configuration order), ``position`` before ``force``. At the ends
  the window is clipped. Unset windows are derived from the data
  (:mod:`lfdpipe.windows`).
- **Variable of interest.** In a frame and for each axis, the variable with the
  largest criterion among those that are significant at that sample (force also
  has to be eligible there: ``criteria.force_eligible``, the natural-constraint
  rule); when none is significant (nothing changes on that axis), position — the
  variable a compliant controller holds by default.
- **No over-segmentation.** Boundaries are the union of frame and variable
  changes of the per-sample votes. Then, while a state is shorter than
  ``min_state_s`` **in any demonstration's own seconds** (through the warping
  maps; so every demo's boundaries strictly increase, each state at least
  ``min_state_s`` long), the shortest one is merged into a neighbour: one it is
  not separated from by a rest point if joining would move that neighbour's end
  (a short approach after a reach joins what follows, not the reach whose
  attractor it would move), else the one with the same variables on every axis,
  else the one with more axes in common, else the longer one.
- **Handovers** (``join_handovers``). Neighbouring states with the same variables
  on every axis are one motion unless the end effector comes to rest between
  them: a reach that starts from the same arm pose in every demonstration is
  consistent in base at first and in its target's frame at the end, and the
  vote hands over half-way; the paper encodes a reach in its target's frame. A
  rest point is where the demonstrations' median speed (``criteria.speed``)
  falls below ``REST_SHARE`` of the task's typical fast speed (its 95th
  percentile) within half a criteria window of the boundary: an attractor was
  reached there (a grasp between two reaches), and the boundary stays.
- **A state's frame** (``frame_rule = "endpoint"``, the default) is the frame in
  which the demonstrations' end points of the state agree best: the least trace
  of the across-trial position covariance at the state's end point, which on the
  aligned clock is every demo's own end of the state; the end point is the rest
  near the state's end if there is one (a vote boundary can lag it). Each demo
  thus counts with its own evidence, however much the alignment compressed the
  state: a short final move to another object keeps that object's frame. The
  ``tool`` frame has no fixed origin, so it is chosen only when it wins the votes
  over most of the state (a force frame for an untracked surface). The state's
  variables are then the majority over the state of the votes in that frame.
  ``frame_rule = "vote"`` is the literal per-window decision: the frame voted
  over the state's last ω1, with the variables as voted.
- **λ** per axis is the mean over the state of ``C(x_d) − C(F_d)`` in the
  state's frame; the per-sample series stays in the criteria table for the
  stiffness model. When force is not among the criteria's variables
  (position-only data, or ``[criteria] variables`` without force) the force
  term counts as 0 (no force evidence), so λ is ``C(x_d)`` and never NaN.
"""

from __future__ import annotations

import functools

from dataclasses import dataclass, replace
from typing import Any, Callable, Mapping

import numpy as np
from scipy.ndimage import uniform_filter1d

from lfdpipe import windows
from lfdpipe.config import AXES, SegmentConfig
from lfdpipe.frames import TOOL
from lfdpipe.records import ARM_SEGMENTS_SCHEMA, SEGMENTS_SCHEMA, Alignment, Criteria, Segmentation, State



def sliding_majority(labels: np.ndarray, n_classes: int, window: int) -> np.ndarray:
    """Majority label over a centred window of ``window`` samples (made odd; ties → lower label).

    At the ends the window is padded with the end labels (``mode="nearest"``).
    """
    onehot = np.eye(n_classes)[labels]
    counts = uniform_filter1d(onehot, size=max(1, int(window)) | 1, axis=0, mode="nearest")
    # round away float noise of the running mean so that exact ties really tie
    return np.round(counts, 9).argmax(axis=1)


TIE_TOL = 1e-9                      # scores closer than this tie (float noise of equal sums)
REST_SHARE = 0.1                    # at rest: below this share of the task's typical fast speed


def frame_criterion(crit: Criteria) -> np.ndarray:
    """Per frame, variable and sample: the criterion of the variable's whole 3-vector, (F, V, T).

    ``clip(Σ_a var_win / s, 0, 3) − clip(Σ_a var_trial / s, 0, 3)`` with the variable's scale
    ``s``: traces of covariance matrices, so a frame that is a constant rigid transform of
    another gets the same value (to float rounding), which per-axis clipping does not give.
    """
    scale = crit.scale[None, :, None]
    return (np.clip(crit.var_win.sum(axis=2) / scale, 0.0, 3.0)
            - np.clip(crit.var_trial.sum(axis=2) / scale, 0.0, 3.0))


def frame_significant(crit: Criteria) -> np.ndarray:
    """Where a variable's 3-vector changes beyond noise in a frame, bool (F, V, T).

    ``Σ_a var_win > κ · noise_trace``: the trace analogue of the per-axis test, invariant to a
    constant rotation of the frame.
    """
    return crit.var_win.sum(axis=2) > crit.options.significance * crit.noise_trace[..., None]


def frame_scores(crit: Criteria) -> np.ndarray:
    """Per frame and sample: sum over its significant variables of :func:`frame_criterion`, (F, T).

    A frame rigidly attached to an earlier one (``crit.rigid_to``) gets that frame's score: the
    same evidence, so an exact tie, whatever its tracking noise.
    """
    scores = np.where(frame_significant(crit), frame_criterion(crit), 0.0).sum(axis=1)
    return scores[list(crit.rigid_to)]


def first_best(scores: np.ndarray, axis: int = 0, lower_is_better: bool = False) -> np.ndarray:
    """Index of the best score along ``axis``; scores within ``TIE_TOL`` of the best tie → the first."""
    s = -scores if lower_is_better else scores
    best = s.max(axis=axis, keepdims=True)
    return np.argmax(s >= best - TIE_TOL * np.maximum(1.0, np.abs(best)), axis=axis)


def normal_alignment(crit: Criteria) -> np.ndarray:
    """How well one axis of each frame lines up with the contact normal, per sample, (F, T) in [0, 1].

    ``max_a share_a · (1 − sliding_a)``: ``share_a`` is the axis's share of the force's in-window
    variance, ``sliding_a`` its share of the in-contact motion (``crit.sliding``). The contact
    normal is where the force changes and the tool does not slide (natural constraints, as in
    ``criteria.force_eligible``). Counted where force changes beyond noise in the frame; 0
    elsewhere and without force. Rigidly attached frames carry the same evidence, but only a
    frame with an axis along the normal lets a hybrid controller hold force on that axis alone:
    a grater clamped to base is pressed along the grater's normal, not along a base axis.
    """
    if "force" not in crit.variables:
        return np.zeros((len(crit.frames), crit.t.size))
    v = crit.variables.index("force")
    var = crit.var_win[:, v]                                           # (F, 3, T)
    total = var.sum(axis=1, keepdims=True)
    share = np.divide(var, total, out=np.zeros_like(var), where=total > 0)
    aligned = (share * (1.0 - crit.sliding)).max(axis=1)
    return np.where(frame_significant(crit)[:, v], aligned, 0.0)


def vote_frames(crit: Criteria, window: int) -> np.ndarray:
    """Voted frame index per sample, shape (T,).

    Rigidly attached frames (``crit.rigid_to``) tie; within such a class the member whose axes
    line up best with the contact normal over the window (:func:`normal_alignment`) takes the
    class's samples, ties (no force) → the earliest member.
    """
    label = sliding_majority(first_best(frame_scores(crit)), len(crit.frames), window)
    classes: dict[int, list[int]] = {}
    for f, r in enumerate(crit.rigid_to):
        classes.setdefault(r, []).append(f)
    if all(len(m) < 2 for m in classes.values()):
        return label
    aligned = uniform_filter1d(normal_alignment(crit), size=max(1, int(window)) | 1, axis=1, mode="nearest")
    for rep, members in classes.items():
        if len(members) > 1:
            best = np.asarray(members)[np.round(aligned[members], 9).argmax(axis=0)]
            label = np.where(label == rep, best, label)
    return label


def vote_variables(crit: Criteria, frame_label: np.ndarray, window: int) -> np.ndarray:
    """Voted variable index per axis and sample in the given frame per sample, shape (3, T)."""
    T = crit.t.size
    cols = np.arange(T)
    c = crit.criterion[frame_label, :, :, cols]          # (T, V, 3)
    sig = crit.significant[frame_label, :, :, cols].copy()  # (T, V, 3)
    if "force" in crit.variables:                        # natural constraints: no force along a sliding axis
        sig[:, crit.variables.index("force"), :] &= crit.force_eligible[frame_label, :, cols]
    masked = np.where(sig, c, -np.inf)
    any_sig = sig.any(axis=1)                            # (T, 3)
    winner = np.where(any_sig, masked.argmax(axis=1), crit.variables.index("position")
                      if "position" in crit.variables else 0)
    return np.stack([sliding_majority(winner[:, a], len(crit.variables), window) for a in range(3)])


def _runs(keys: list[tuple]) -> list[tuple[int, int]]:
    bounds = [0] + [i for i in range(1, len(keys)) if keys[i] != keys[i - 1]] + [len(keys)]
    return list(zip(bounds[:-1], bounds[1:]))


@dataclass
class _Span:
    start: int
    end: int
    variables: tuple[int, ...]  # variable index per axis


def merge_short(spans: list[_Span], min_len: float,
                duration: Callable[[int, int], float] | None = None,
                rest: Callable[[int], bool] | None = None) -> list[_Span]:
    """Merge spans shorter than ``min_len``, shortest first (see module docstring).

    ``duration(start, end)`` measures a span (default: its aligned samples; the segmenter passes
    the shortest duration in any demonstration's own seconds). ``rest(b)`` says whether the end
    effector is at rest at aligned sample ``b`` (default: never). A short span joins the
    neighbour it is not separated from by a rest, else the one with the same variables on every
    axis, else the one with more axes in common, else the longer one, else the later one; the
    merged span keeps that neighbour's variables.
    """
    measure = duration or (lambda a, b: float(b - a))
    at_rest = rest or (lambda b: False)
    spans = [_Span(s.start, s.end, s.variables) for s in spans]
    while len(spans) > 1:
        lengths = [measure(s.start, s.end) for s in spans]
        i = min(range(len(spans)), key=lambda k: (lengths[k], k))
        if lengths[i] >= min_len:
            break
        short = spans[i]

        def preference(j: int) -> tuple:
            other = spans[j]
            common = sum(p == q for p, q in zip(other.variables, short.variables))
            # joining the previous span moves its end (its attractor): not across a rest point
            keeps_attractor = j > i or not at_rest(short.start)
            return (keeps_attractor, other.variables == short.variables, common, lengths[j], j)

        j = max((k for k in (i - 1, i + 1) if 0 <= k < len(spans)), key=preference)
        lo, hi = min(i, j), max(i, j)
        spans[lo:hi + 1] = [_Span(spans[lo].start, spans[hi].end, spans[j].variables)]
    return spans


def rest_points(speed: np.ndarray, half_window: int, share: float = REST_SHARE) -> Callable[[int], bool]:
    """``rest(b)``: the end effector comes to rest within ``half_window`` samples of aligned sample ``b``.

    ``speed`` (T,) is the demonstrations' median EE speed on the aligned clock. At rest means
    below ``share`` of the task's typical fast speed, the 95th percentile of ``speed`` (an
    attractor was reached there: a grasp, a drop, the end of one reach before the next). The
    percentile, not the maximum, keeps one quick transfer from making every slow motion a rest.
    """
    peak = float(np.percentile(speed, 95)) if speed.size else 0.0

    def rest(b: int) -> bool:
        lo, hi = max(0, b - half_window), min(speed.size, b + half_window + 1)
        return peak > 0 and float(speed[lo:hi].min()) < share * peak

    return rest


def join_handovers(spans: list[_Span], rest: Callable[[int], bool]) -> list[_Span]:
    """Join neighbours with the same variables unless the end effector is at rest between them.

    A frame change with the same variables on every axis in the middle of a motion is one motion
    whose evidence hands over from where it starts to where it goes (a reach starting from the
    same arm pose in every demo is consistent in base, then in its target's frame): one state,
    encoded in its target's frame. It stays a boundary only at a rest point (``rest(b)``: an
    attractor was reached there, e.g. a grasp between two reaches).
    """
    out: list[_Span] = []
    for span in spans:
        prev = out[-1] if out else None
        if prev is not None and prev.variables == span.variables and not rest(span.start):
            prev.end = span.end
            continue
        out.append(_Span(span.start, span.end, span.variables))
    return out


def end_point(crit: Criteria, span: _Span, rest: Callable[[int], bool]) -> int:
    """The aligned sample of a state's end point: where it comes to rest near its end, else its last sample.

    A boundary found by the votes can lag the rest that ends a reach by a fraction of the vote
    window, when the end effector has already left for the next target; the attractor is the
    rest: the sample of least speed within half a criteria window before or after the end.
    """
    last = span.end - 1
    if not rest(span.end if span.end < crit.t.size else last):
        return last
    half = crit.window // 2
    lo, hi = max(span.start, span.end - half), min(crit.t.size, span.end + half)
    return lo + int(np.argmin(crit.speed[lo:hi]))


def endpoint_spread(crit: Criteria, sample: int) -> np.ndarray:
    """Per frame: Σ_a var_trial of position at aligned ``sample``, (F,), m².

    An aligned sample is the same moment of the task in every demonstration, so at a state's end
    point this is the spread across demonstrations of where the state ends (its attractor) in
    each frame: the trace of a covariance, unchanged by a constant rigid transform of the frame.
    """
    spread = crit.var_trial[:, crit.variables.index("position"), :, sample].sum(axis=1)
    return spread[list(crit.rigid_to)]  # rigidly attached frames: the same attractor, an exact tie


def state_frame(crit: Criteria, span: _Span, frame_label: np.ndarray, rule: str, vote_window: int,
                rest: Callable[[int], bool] = lambda b: False,
                controls_force: Callable[[int], bool] = lambda f: True) -> int:
    """The frame of a state (see the module docstring): ``"endpoint"`` or ``"vote"``.

    Among frames whose end-point spreads tie (rigidly attached ones): if the state controls force
    in some of them (``controls_force(f)``: force voted on an axis of ``f``), the one of those
    whose axes line up best with the contact normal (mean :func:`normal_alignment` over the
    state), then the earliest; else the earliest (a position-only state is the same in all).
    """
    if rule == "vote":
        tail = frame_label[max(span.start, span.end - vote_window):span.end]
        return int(np.bincount(tail, minlength=len(crit.frames)).argmax())
    counts = np.bincount(frame_label[span.start:span.end], minlength=len(crit.frames))
    if TOOL in crit.frames and counts.argmax() == crit.frames.index(TOOL):
        return crit.frames.index(TOOL)  # the tool frame has no fixed origin: it is a force frame only
    spread = endpoint_spread(crit, end_point(crit, span, rest))
    fixed = [f for f, name in enumerate(crit.frames) if name != TOOL]
    best = -spread[fixed].min()
    tied = [f for f in fixed if -spread[f] >= best - TIE_TOL * max(1.0, abs(best))]
    if len(tied) > 1:
        tied = [f for f in tied if controls_force(f)] or tied[:1]
    if len(tied) == 1:
        return tied[0]
    aligned = np.round(normal_alignment(crit)[tied, span.start:span.end].mean(axis=1), 9)
    return tied[int(np.argmax(aligned))]


def state_variables(votes: np.ndarray, span: _Span, n_variables: int) -> tuple[int, ...]:
    """Per axis, the variable voted on most of the state's samples (``votes`` (3, T)); ties → the lower index."""
    return tuple(int(np.bincount(votes[a, span.start:span.end], minlength=n_variables).argmax()) for a in range(3))


def resolve_options(options: SegmentConfig, crit: Criteria) -> SegmentConfig:
    """``options`` with every unset window derived from the data (:mod:`lfdpipe.windows`).

    ω is the criteria's own window (``crit.window`` samples), so the votes scale with the
    variances they vote on.
    """
    duration = float(crit.t[-1] - crit.t[0])
    omega = crit.window / crit.rate_hz
    return replace(options, **{
        key: windows.resolve(getattr(options, key), factor * omega, f"segment.{key}", duration)
        for key, factor in (("frame_window_s", windows.FRAME_FACTOR), ("variable_window_s", windows.VARIABLE_FACTOR),
                            ("min_state_s", windows.MIN_STATE_FACTOR))})


def segment(crit: Criteria, options: SegmentConfig = SegmentConfig(),
            alignment: Alignment | None = None) -> Segmentation:
    """Algorithm 1 on the criteria of aligned demonstrations (see module docstring).

    ``alignment`` (the warping maps of the same demonstrations) makes ``min_state_s`` hold in
    every demonstration's own seconds; without it, on the aligned clock.
    """
    rate = crit.rate_hz
    T = crit.t.size
    options, w1, w2, frame_label, var_label, rest = _votes(crit, options)
    keys = [(int(frame_label[t]), *map(int, var_label[:, t])) for t in range(T)]
    duration = _own_duration(alignment) if alignment is not None else (lambda a, b: (b - a) / rate)
    spans = merge_short([_Span(a, b, keys[a][1:]) for a, b in _runs(keys)], options.min_state_s, duration,
                        rest if options.join_handovers else None)
    if options.join_handovers:
        spans = join_handovers(spans, rest)
    states = states_of_spans(crit, spans, frame_label, options, w1, w2, rest)
    return Segmentation(frames=crit.frames, variables=crit.variables, states=states,
                        frame_label=frame_label, variable_label=var_label, options=options)


def _votes(crit: Criteria, options: SegmentConfig):
    """The options resolved for ``crit``, the vote windows ω1, ω2 (samples), the per-sample frame and
    variable votes, and the rest-point test: what every method's states are decided from."""
    options = resolve_options(options, crit)
    w1 = max(1, int(round(options.frame_window_s * crit.rate_hz)))
    w2 = max(1, int(round(options.variable_window_s * crit.rate_hz)))
    frame_label = vote_frames(crit, w1)
    return (options, w1, w2, frame_label, vote_variables(crit, frame_label, w2),
            rest_points(crit.speed, crit.window // 2))


def states_of_spans(crit: Criteria, spans: list[_Span], frame_label: np.ndarray, options: SegmentConfig,
                    w1: int, w2: int, rest: Callable[[int], bool]) -> tuple[State, ...]:
    """Every span's frame and variables decided (``frame_rule``), identical neighbours joined, λ per axis."""
    T = crit.t.size
    rate = crit.rate_hz
    votes_in: dict[int, np.ndarray] = {}

    force = crit.variables.index("force") if "force" in crit.variables else None

    def variables_in(f: int, span: _Span) -> tuple[int, ...]:
        if f not in votes_in:  # the state's variables as voted in the state's own frame
            votes_in[f] = vote_variables(crit, np.full(T, f), w2)
        return state_variables(votes_in[f], span, len(crit.variables))

    def decide(span: _Span) -> tuple[int, tuple[int, ...]]:
        f = state_frame(crit, span, frame_label, options.frame_rule, w1, rest,
                        lambda g: force is not None and force in variables_in(g, span))
        if options.frame_rule == "vote":
            return f, span.variables
        return f, variables_in(f, span)

    # decide every state's frame and variables; join neighbours that end up identical
    joined: list[tuple[_Span, int]] = []
    for span in spans:
        f, variables = decide(span)
        if joined and (joined[-1][1], joined[-1][0].variables) == (f, variables):
            prev = joined[-1][0]
            merged = _Span(prev.start, span.end, variables)
            joined[-1] = (merged, decide(merged)[0])
            continue
        joined.append((_Span(span.start, span.end, variables), f))

    pos = crit.variables.index("position") if "position" in crit.variables else None
    states = []
    for k, (span, f) in enumerate(joined):
        a, b = span.start, span.end
        variables = {ax: crit.variables[span.variables[i]] for i, ax in enumerate(AXES)}
        lam = {}
        for i, ax in enumerate(AXES):  # a variable that is not in the criteria counts as 0 (no evidence)
            c_x = crit.criterion[f, pos, i, a:b] if pos is not None else np.zeros(b - a)
            c_f = crit.criterion[f, force, i, a:b] if force is not None else np.zeros(b - a)
            lam[ax] = round(float((c_x - c_f).mean()), 6)
        states.append(State(index=k, start_index=a, end_index=b, start=round(a / rate, 6),
                            end=round(b / rate, 6), frame=crit.frames[f], variables=variables, lam=lam))
    return tuple(states)


def aligned_labels(sequences: Mapping[str, tuple[np.ndarray, np.ndarray]], index_maps: Mapping[str, np.ndarray],
                   rate_hz: float) -> np.ndarray:
    """Per demo, its own-clock labels carried onto the aligned clock: shape (N, T), int.

    ``sequences`` maps a demo id to ``(t, labels)``: seconds on its own clock, and the label
    per sample. ``index_maps`` (``Alignment.index_maps``) gives per demo its own fractional sample
    index at every aligned sample, at ``rate_hz``; aligned sample k takes the label of the demo's
    sample nearest to its own time ``index_maps[demo][k] / rate_hz``.
    """
    out = []
    for demo_id, (t, labels) in sequences.items():
        own = np.asarray(index_maps[demo_id], dtype=float) / rate_hz
        i = np.clip(np.searchsorted(t, own), 1, len(t) - 1)
        nearest = np.where(own - t[i - 1] <= t[i] - own, i - 1, i)
        out.append(np.asarray(labels)[nearest])
    return np.stack(out)


def consensus_labels(per_demo: np.ndarray, n_labels: int) -> np.ndarray:
    """The label most demos have at each aligned sample, shape (T,); a tie goes to the smaller label."""
    counts = np.stack([(per_demo == k).sum(axis=0) for k in range(max(n_labels, 1))])
    return counts.argmax(axis=0)


def segment_from_labels(crit: Criteria, options: SegmentConfig, alignment: Alignment,
                        sequences: Mapping[str, tuple[np.ndarray, np.ndarray]], n_labels: int) -> Segmentation:
    """The states of a segmenter's shared labels (``method`` other than ``variance``).

    The per-demo labels are carried onto the aligned clock (:func:`aligned_labels`) and each
    aligned sample takes the demos' majority (:func:`consensus_labels`); the runs of that
    consensus are the candidate states. Short ones merge as in :func:`segment` (``min_state_s``
    in every demo's own seconds), without ``join_handovers`` (a label change is the segmenter's
    evidence, not a vote handing over); then each state's frame, variables and λ come from the
    criteria exactly as for the variance method, and neighbours that end up with the same frame
    and variables are one state (a stroke and a return, two labels, are one passes state of the
    FSM). The per-demo label sequences are kept beside the states (``demo_sequences``).
    """
    from lfdpipe.segmenters import label_sequence, runs

    options, w1, w2, frame_label, var_label, rest = _votes(crit, options)
    consensus = consensus_labels(aligned_labels(sequences, alignment.index_maps, alignment.rate_hz), n_labels)
    spans = [_Span(a, b, tuple(int(np.bincount(var_label[i, a:b]).argmax()) for i in range(3)))
             for a, b in runs(consensus)]
    spans = merge_short(spans, options.min_state_s, _own_duration(alignment), rest)
    states = states_of_spans(crit, spans, frame_label, options, w1, w2, rest)
    return Segmentation(frames=crit.frames, variables=crit.variables, states=states, frame_label=frame_label,
                        variable_label=var_label, options=options, method=options.method,
                        demo_sequences={d: label_sequence(t, lab) for d, (t, lab) in sequences.items()},
                        n_labels=int(n_labels))


def _own_duration(alignment: Alignment) -> Callable[[int, int], float]:
    """``duration(a, b)``: the shortest duration, s, of aligned samples [a, b) in any demo's own clock."""
    maps = np.stack([np.asarray(m, dtype=np.float64) for m in alignment.index_maps.values()])  # (N, T)
    # the own index at aligned boundary k (k = T: one sample past the last mapped one)
    edges = np.concatenate([maps, maps[:, -1:] + 1.0], axis=1)
    rate = alignment.rate_hz

    def duration(a: int, b: int) -> float:
        return float((edges[:, b] - edges[:, a]).min() / rate)

    return duration


def label_runs(labels: np.ndarray, names: tuple[str, ...]) -> list[list]:
    """Run-length form of per-sample labels: ``[[first_sample, name], ...]`` (one entry per run)."""
    labels = np.asarray(labels)
    starts = [0, *(np.flatnonzero(np.diff(labels)) + 1).tolist()] if labels.size else []
    return [[int(a), names[int(labels[a])]] for a in starts]


def segments_document(seg: Segmentation, demo_boundaries_s: Mapping[str, list[float]] | None,
                      provenance: Mapping[str, Any]) -> dict[str, Any]:
    """The ``segments.json`` document (schema ``lfdpipe.segments/2``; read by ``io.load_segments``).

    ``demo_boundaries_s`` defaults to ``seg.demo_boundaries_s``. ``labels`` holds the per-sample
    votes run-length encoded (``n_samples`` aligned samples): the frame, and the variable per axis
    in the voted frame. ``method`` names the segmenter; for the methods other than ``variance``,
    every demo also has its ``sequence`` of shared labels, ``[[start_s, label], ...]`` in its own
    seconds, and ``n_labels`` counts the labels.
    """
    bounds = seg.demo_boundaries_s if demo_boundaries_s is None else demo_boundaries_s

    def demo_entry(d: str, bs) -> dict[str, Any]:
        entry: dict[str, Any] = {"boundaries_s": [round(float(b), 6) for b in bs]}
        if d in seg.demo_sequences:
            entry["sequence"] = [[round(float(s), 6), int(lab)] for s, lab in seg.demo_sequences[d]]
        return entry

    return {
        "schema": SEGMENTS_SCHEMA,
        "method": seg.method,
        "n_labels": int(seg.n_labels),
        "frames": list(seg.frames),
        "variables": list(seg.variables),
        "states": [s.to_dict() for s in seg.states],
        "demos": {d: demo_entry(d, bs) for d, bs in bounds.items()},
        "labels": {"n_samples": int(np.asarray(seg.frame_label).size),
                   "frame": label_runs(seg.frame_label, seg.frames),
                   **{ax: label_runs(seg.variable_label[i], seg.variables) for i, ax in enumerate(AXES)}},
        "provenance": dict(provenance),
    }


def demo_boundaries(seg: Segmentation, alignment: Alignment) -> dict[str, list[float]]:
    """Each demo's segmentation points (interior state changes) in its own seconds."""
    return {demo_id: [float(alignment.demo_time(demo_id, b)) for b in seg.boundaries]
            for demo_id in alignment.index_maps}


def arm_segments_document(segs: Mapping[str, Segmentation], provenance: Mapping[str, Any]) -> dict[str, Any]:
    """The ``segments.json`` of several arms (schema ``lfdpipe.arm-segments/1``; read by
    ``io.load_arm_segments``): ``arms`` in order, ``per_arm.<arm>`` that arm's :func:`segments_document`
    without its provenance, and the ``provenance`` once."""
    per_arm = {}
    for arm, seg in segs.items():
        doc = segments_document(seg, None, {})
        doc.pop("provenance")
        per_arm[arm] = doc
    return {"schema": ARM_SEGMENTS_SCHEMA, "arms": list(segs), "per_arm": per_arm, "provenance": dict(provenance)}


def _segment_one(crit: Criteria, options: SegmentConfig, alignment: Alignment, demos) -> Segmentation:
    """One arm's (or the one end effector's) segmentation with its demos' boundaries; ``demos()`` gives its
    recordings (read only by the methods other than ``variance``)."""
    if options.method == "variance":
        seg = segment(crit, options, alignment)
    else:
        from lfdpipe.segmenters.demos import label_demos

        sequences, labelling = label_demos(demos(), options)
        seg = segment_from_labels(crit, options, alignment, sequences, labelling.n_states)
    return replace(seg, demo_boundaries_s=demo_boundaries(seg, alignment))


def run_segment(cfg) -> Segmentation | dict[str, Segmentation]:
    """The ``segment`` stage: criteria and alignment (and, for the methods other than ``variance``, the
    demos) → ``<work>/segments.json`` (with provenance).

    The one path that segments with the warping maps (so ``min_state_s`` holds in every demo's own
    seconds) and stores every demo's boundaries. Several arms: every arm is segmented on its own, from
    its criteria and its view of the demos on the clock they share (:func:`arm_segments_document`).
    """
    from lfdpipe.io import (load_alignment, load_arm_criteria, load_criteria, load_dataset, load_demoset,
                            provenance, write_json)

    if cfg.ingest.multi_arm:
        crits = load_arm_criteria(cfg.pipeline.criteria_table)
        alignment = load_alignment(cfg.pipeline.aligned, cfg.pipeline.alignment_table)
        demos = functools.cache(lambda: load_dataset(cfg.pipeline.demos))  # read once, only if a method needs it
        segs = {arm: _segment_one(crits[arm], cfg.segment, alignment.arm(arm), lambda arm=arm: demos().arm(arm))
                for arm in alignment.arm_names}
        write_json(cfg.pipeline.segments, arm_segments_document(
            segs, provenance(cfg, cfg.segment.to_dict(), cfg.pipeline.criteria_table)))
        return segs
    crit = load_criteria(cfg.pipeline.criteria_table)
    alignment = load_alignment(cfg.pipeline.aligned, cfg.pipeline.alignment_table)
    seg = _segment_one(crit, cfg.segment, alignment, lambda: load_demoset(cfg.pipeline.demos, stage="segment"))
    write_json(cfg.pipeline.segments,
               segments_document(seg, None, provenance(cfg, seg.options.to_dict(), cfg.pipeline.criteria_table)))
    return seg
