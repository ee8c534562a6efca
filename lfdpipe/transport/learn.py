"""Learning the joint-transport FSM from segmented dyad demonstrations (pure functions).

Input per demonstration: its primitive segments (:mod:`lfdpipe.transport.primitives`) and the
**follower's** interaction wrench — the wrench the table exerts on the follower's grip, in the
table frame, tared (minus its mean over the first ``tare_s``), shape (n, 6): fx, fy, fz (N), tx,
ty, tz (N·m). The follower stands where the robot will: the learned FSM replaces it.

Decisions (docs/joint-transport.md, "Learning the primitives")
--------------------------------------------------------------
- **States**: one per primitive type seen in at least ``min_count`` segments over all demos.
  A type whose axes are all stopped is ``stop``; one with no ramping axis is ``constant``; a
  type with a ramping axis is ``decelerate`` when it ends stopped on every axis, else
  ``accelerate``. A held state's velocity is the median of its segments' mean velocities (0 on
  stopped axes); a ramp's velocity is that of the held state that most often follows it (so the
  ramp lands on it), its ``duration_s`` the median of its segments' durations.
- **Transitions**: every pair of consecutive types seen at least ``min_count`` times. A ramp
  leaves on its duration (no cue) to its most frequent successor; a held state leaves on a
  haptic cue learned from the occurrences of that pair.
- **Cue component and direction**: for each occurrence, the extremum of each wrench component
  in ``[t_b − pre_s, t_b + post_s]`` around the boundary ``t_b``, relative to its value at
  ``t_b − pre_s``, divided by the component's noise SD during held segments (away from
  boundaries). The component and sign with the largest median normalised extremum is the cue's.
- **Response** of one occurrence (:func:`response`): the signed force up to its peak in the window,
  cut into three least-squares lines: the baseline, the rise (the leader's pull reaching a follower
  that has not yet gone along) and what follows the bend (the follower going along). The rise's start
  is the onset, its end the response, its slope ``s``, its value at the onset ``f0``.
- **Threshold and hold**: the follower's response time is observable, its decision is not: a
  follower that commits once the force has exceeded T for a latency L (its hold plus its reaction)
  responds ``L`` after the crossing, and T and L are confounded in one recording (a lower threshold
  with a longer latency responds at the same moment). The robot's hold is therefore a design value
  (``hold_s``, 0.15 s: long enough to ignore a jolt, short beside a person's reaction), and the
  threshold of a transition is the ``quantile`` (median by default) over its occurrences of the
  force ``hold_s`` before the follower's response: a robot with that cue switches when the human
  follower did. With the follower's true latency L the learned threshold is ``T + s (L − hold_s)``
  for a force rising at ``s``; ``evaluate primitives`` reports both and the timing of the cue against
  the follower's switches. A threshold is at least half the median peak excursion of its occurrences
  (from the window's start) and at least 3 noise SDs of the component: a cue near the noise would fire
  on it; a transition without a clean rise gets that floor.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from typing import Mapping, Sequence

import numpy as np

from lfdpipe.transport.primitives import Segment

WRENCH_COMPONENTS = ("fx", "fy", "fz", "tx", "ty", "tz")


@dataclass(frozen=True)
class CueOptions:
    """Parameters of the cue learning (module docstring). Times in s.

    pre_s, post_s : window around a boundary. hold_s : the cues' hold (a design value, see the module docstring).
    quantile : the threshold's statistic over occurrences. min_count : fewest occurrences of a type or
    transition kept. components : the wrench components a cue may use (planar cues by default).
    """

    pre_s: float = 0.6
    post_s: float = 2.0
    hold_s: float = 0.15
    quantile: float = 0.5
    min_count: int = 3
    components: tuple[str, ...] = ("fx", "fy", "tz")


@dataclass(frozen=True)
class DemoPrimitives:
    """One demonstration for learning: its clock (s, shape (n,)), segments and the follower's tared
    wrench in its walking frame (shape (n, 6), fx fy fz N, tx ty tz N·m;
    :func:`lfdpipe.transport.pipeline.follower_wrench`)."""

    demo_id: str
    t: np.ndarray
    segments: tuple[Segment, ...]
    wrench: np.ndarray


@dataclass(frozen=True)
class LearnedCue:
    """A learned cue with the evidence behind it (for the report).

    thresholds_n : the occurrences' force ``hold_s`` before the response; peaks : their peak values;
    slopes : their rise slopes (N/s or N·m/s).
    """

    component: str
    direction: str
    threshold: float
    hold_s: float
    n: int
    thresholds_n: tuple[float, ...] = field(default=())
    peaks: tuple[float, ...] = field(default=())
    slopes: tuple[float, ...] = field(default=())


@dataclass(frozen=True)
class LearnedState:
    """A learned primitive state.

    name : the state name (:func:`state_name`); primitive : its spec primitive (``stop``, ``constant``,
    ``accelerate``, ``decelerate``); velocity : (forward m/s, lateral m/s, turning rad/s), walking frame, the
    velocity held (or, for a ramp, reached at its end); duration_s : a ramp's time, s (median over its
    segments), None for a held state; type : the segments' primitive type label; n_segments : segments of
    this state over all runs.
    """

    name: str
    primitive: str
    velocity: tuple[float, float, float]
    duration_s: float | None
    type: str
    n_segments: int


@dataclass(frozen=True)
class LearnedTransition:
    """A learned transition: ``source`` → ``target`` state names, its haptic cue (None: at the end of the
    source's ramp) and ``count``, its occurrences over all runs."""

    source: str
    target: str
    cue: LearnedCue | None
    count: int


@dataclass(frozen=True)
class LearnedFsm:
    """The learned FSM before it is written as a ``lfdpipe.transport/1`` spec."""

    initial: str
    states: tuple[LearnedState, ...]
    transitions: tuple[LearnedTransition, ...]
    noise_sd: Mapping[str, float]


# ---------------------------------------------------------------------------
# states


def spec_primitive(seg: Segment) -> str:
    """The spec primitive of a segment's type (module docstring)."""
    kinds = set(seg.kinds)
    if kinds == {"stop"}:
        return "stop"
    if not kinds & {"accelerate", "decelerate"}:
        return "constant"
    ends_stopped = all(k in ("stop", "decelerate") for k in seg.kinds)
    return "decelerate" if ends_stopped else "accelerate"


def state_name(seg: Segment) -> str:
    """A readable state name from a segment's type: ``stop``, ``constant(fwd+)``, ``accelerate(fwd+,yaw-)``."""
    prim = spec_primitive(seg)
    if prim == "stop":
        return "stop"
    parts = [item.split(":")[0] for item in seg.type.split() if not item.endswith(":stop")]
    return f"{prim}({','.join(parts)})"


def _held(prim: str) -> bool:
    return prim in ("stop", "constant")


def learn_states(demos: Sequence[DemoPrimitives], min_count: int = 2) -> tuple[list[LearnedState], Counter]:
    """States from the segments' types, and the counts of consecutive (source, target) state names."""
    by_name: dict[str, list[Segment]] = {}
    pairs: Counter = Counter()
    for d in demos:
        names = [state_name(s) for s in d.segments]
        for s, name in zip(d.segments, names):
            by_name.setdefault(name, []).append(s)
        pairs.update((a, b) for a, b in zip(names[:-1], names[1:]) if a != b)
    kept = {n: segs for n, segs in by_name.items() if len(segs) >= min_count or n == "stop"}
    successors: dict[str, Counter] = {}
    for (a, b), c in pairs.items():
        if a in kept and b in kept:
            successors.setdefault(a, Counter())[b] += c
    held_velocity: dict[str, tuple[float, float, float]] = {}
    for name, segs in kept.items():
        prim = spec_primitive(segs[0])
        if _held(prim):
            v = np.median([s.mean_velocity for s in segs], axis=0)
            stopped = np.array([k == "stop" for k in segs[0].kinds])
            v[stopped] = 0.0
            held_velocity[name] = tuple(float(x) for x in (np.zeros(3) if prim == "stop" else v))
    states = []
    for name, segs in sorted(kept.items(), key=lambda kv: (kv[0] != "stop", kv[0])):
        prim = spec_primitive(segs[0])
        if _held(prim):
            states.append(LearnedState(name, prim, held_velocity[name], None, segs[0].type, len(segs)))
            continue
        nxt = [b for b, _ in successors.get(name, Counter()).most_common() if b in held_velocity]
        if prim == "decelerate":
            vel = (0.0, 0.0, 0.0)
        elif nxt:
            vel = held_velocity[nxt[0]]
        else:
            vel = tuple(float(x) for x in np.median([s.v1 for s in segs], axis=0))
        duration = float(np.median([s.end_s - s.start_s for s in segs]))
        states.append(LearnedState(name, prim, vel, duration, segs[0].type, len(segs)))
    return states, pairs


# ---------------------------------------------------------------------------
# cues


def held_noise_sd(demos: Sequence[DemoPrimitives], margin_s: float = 1.0) -> np.ndarray:
    """Per wrench component, the robust SD (1.4826 · MAD about the segment's median) of the follower's
    wrench inside held segments, more than ``margin_s`` from their ends; shape (6,)."""
    resid = []
    for d in demos:
        for s in d.segments:
            if _held(spec_primitive(s)):
                m = (d.t > s.start_s + margin_s) & (d.t < s.end_s - margin_s)
                if m.sum() > 5:
                    w = d.wrench[m]
                    resid.append(w - np.median(w, axis=0))
    if not resid:
        return np.ones(6)
    r = np.concatenate(resid)
    return np.maximum(1.4826 * np.median(np.abs(r), axis=0), 1e-6)


def _window(t: np.ndarray, t_b: float, pre: float, post: float) -> np.ndarray:
    return np.flatnonzero((t >= t_b - pre) & (t <= t_b + post))


def occurrence_extrema(t: np.ndarray, wrench: np.ndarray, t_b: float, opts: CueOptions
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Around one boundary: per component the largest positive and negative excursion from the window's
    first value (shape (6,) each, N / N·m) and the window's sample indices."""
    idx = _window(t, t_b, opts.pre_s, opts.post_s)
    if idx.size < 3:
        return np.zeros(6), np.zeros(6), idx
    w = wrench[idx] - wrench[idx[0]]
    return w.max(axis=0), w.min(axis=0), idx


def choose_component(extrema: Sequence[tuple[np.ndarray, np.ndarray]], sd: np.ndarray,
                     components: Sequence[str]) -> tuple[str, str]:
    """The component and direction with the largest median normalised excursion over occurrences."""
    best, best_score = ("fx", "positive"), -np.inf
    for c in components:
        j = WRENCH_COMPONENTS.index(c)
        pos = np.median([hi[j] for hi, _ in extrema]) / sd[j]
        neg = -np.median([lo[j] for _, lo in extrema]) / sd[j]
        for direction, score in (("positive", pos), ("negative", neg)):
            if score > best_score:
                best, best_score = (c, direction), score
    return best


@dataclass(frozen=True)
class Response:
    """One occurrence of a cue: the signed force (positive in the cue's direction) around a boundary.

    t, f : ndarray, shapes (m,), s and N (N·m): the window up to the force's peak. onset_s : where the force
    starts rising (the leader's pull reaching the follower); response_s : where its rise bends (the
    follower goes along); slope : the rise's slope, N/s (N·m/s); f0 : the fitted force at the onset.
    """

    t: np.ndarray
    f: np.ndarray
    onset_s: float
    response_s: float
    slope: float
    f0: float


def response(t: np.ndarray, wrench: np.ndarray, t_b: float, component: str, direction: str,
             opts: CueOptions) -> Response | None:
    """The :class:`Response` of one occurrence: the signed force in ``[t_b − pre_s, t_b + post_s]``, up to 0.5 s
    past its peak, cut into lines (the primitives' piecewise-linear PELT, penalty in units of the force's noise
    variance, shortest piece 50 ms); the steepest piece that starts before the peak is the rise, its end the
    response. None when there is no rise (the peak at the window's start or end, or no rising piece)."""
    from lfdpipe.transport.primitives import change_points, fit_line, noise_sd

    idx = np.flatnonzero((t >= t_b - opts.pre_s) & (t <= t_b + opts.post_s))
    if idx.size < 12:
        return None
    f_all = wrench[idx, WRENCH_COMPONENTS.index(component)] * (1.0 if direction == "positive" else -1.0)
    k = int(np.argmax(f_all))
    if k < 5 or k >= idx.size - 1:
        return None
    rate = 1.0 / float(np.median(np.diff(t)))
    end = min(idx.size, k + int(0.5 * rate) + 1)
    tt, f = t[idx[:end]], f_all[:end]
    sd = float(noise_sd(f[:, None], rate, 1e-3)[0])
    ends = change_points((f / sd)[:, None], 1.0, max(3, int(0.05 * rate)))
    best = None
    for a, b in zip([0, *ends[:-1]], ends):
        if a > k:
            break
        v0, v1 = fit_line(tt[a:b], f[a:b, None])
        slope = float((v1[0] - v0[0]) / max(tt[b - 1] - tt[a], 1e-9))
        if slope > 0 and (best is None or slope > best[0]):
            best = (slope, a, b, float(v0[0]))
    if best is None:
        return None
    slope, a, b, f0 = best
    return Response(tt, f, float(tt[a]), float(tt[min(b, len(tt) - 1)]), slope, f0)


def learn_fsm(demos: Sequence[DemoPrimitives], opts: CueOptions = CueOptions()) -> LearnedFsm:
    """The FSM of the module docstring from the demonstrations."""
    states, pairs = learn_states(demos, opts.min_count)
    by_name = {s.name: s for s in states}
    sd = held_noise_sd(demos)
    occurrences: dict[tuple[str, str], list[tuple[DemoPrimitives, float]]] = {}
    for d in demos:
        names = [state_name(s) for s in d.segments]
        for k in range(1, len(names)):
            if names[k - 1] != names[k]:
                occurrences.setdefault((names[k - 1], names[k]), []).append((d, d.segments[k].start_s))
    cue_pairs = {}
    ramp_next: dict[str, tuple[str, int]] = {}
    for (a, b), count in pairs.most_common():
        if a not in by_name or b not in by_name or count < opts.min_count:
            continue
        if _held(by_name[a].primitive):
            cue_pairs[(a, b)] = count
        elif a not in ramp_next:
            ramp_next[a] = (b, count)
    # component and direction per cue transition, then one latency per (component, direction)
    chosen, responses = {}, {}
    for pair in cue_pairs:
        occ = occurrences[pair]
        ext = [occurrence_extrema(d.t, d.wrench, tb, opts)[:2] for d, tb in occ]
        chosen[pair] = choose_component(ext, sd, opts.components)
        responses[pair] = [((d, tb), r) for d, tb in occ if (r := response(d.t, d.wrench, tb, *chosen[pair], opts))]
    lag = opts.hold_s
    responses = {pair: [r for _, r in rs] for pair, rs in responses.items()}
    transitions = []
    for pair, count in cue_pairs.items():
        comp, direction = chosen[pair]
        vals = np.array([np.interp(r.response_s - lag, r.t, r.f) for r in responses[pair]])
        peaks = tuple(float(r.f.max()) for r in responses[pair])
        j = WRENCH_COMPONENTS.index(comp)
        half_peak = 0.5 * float(np.median([hi[j] if direction == "positive" else -lo[j]
                                           for hi, lo in (occurrence_extrema(d.t, d.wrench, tb, opts)[:2]
                                                          for d, tb in occurrences[pair])]))
        threshold = float(np.quantile(vals, opts.quantile)) if vals.size else half_peak
        # never inside the noise, nor below half the pull the occurrences show (a cue at the noise would fire on it)
        threshold = max(threshold, half_peak, 3 * float(sd[j]))
        cue = LearnedCue(comp, direction, threshold, lag, len(vals), tuple(float(v) for v in vals), peaks,
                         tuple(float(r.slope) for r in responses[pair]))
        transitions.append(LearnedTransition(pair[0], pair[1], cue, count))
    for a, (b, count) in ramp_next.items():
        transitions.append(LearnedTransition(a, b, None, count))
    transitions.sort(key=lambda tr: (tr.source, -tr.count, tr.target))
    first = [d.segments[0] for d in demos if d.segments]
    initial = Counter(state_name(s) for s in first).most_common(1)[0][0] if first else "stop"
    if initial not in by_name:
        initial = states[0].name
    return LearnedFsm(initial, tuple(states), tuple(transitions),
                      {c: float(v) for c, v in zip(WRENCH_COMPONENTS, sd)})


def cue_fire_time(t: np.ndarray, f: np.ndarray, threshold: float, hold_s: float, t_from: float,
                  t_to: float) -> float | None:
    """When a cue fires on a signed force (positive in its direction; shape (n,), on the clock ``t`` s): the
    first time in ``[t_from, t_to]`` at which ``f > threshold`` has held continuously for ``hold_s``; None if
    it does not fire there."""
    idx = np.flatnonzero((t >= t_from) & (t <= t_to))
    since = None
    for i in idx:
        if f[i] > threshold:
            since = t[i] if since is None else since
            if t[i] - since >= hold_s - 1e-9:
                return float(t[i])
        else:
            since = None
    return None
