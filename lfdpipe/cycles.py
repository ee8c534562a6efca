"""Cycles from recurring shared labels: a run of segments whose labels repeat becomes one FSM state.

A segmenter with shared labels (``[segment] method`` other than ``variance``) writes, per demo, its
label sequence run-length encoded (``Segmentation.demo_sequences``: ``((start_s, label), ...)``, own
seconds). Where the labels of consecutive runs repeat a pattern (``A B A B A B`` …), :mod:`lfdpipe.fit`
makes that stretch one state whose legs are the pattern's label types, cycled ``passes`` times
(docs/segmenters.md, "Cycles from recurring labels"). The rules, all here:

- **Run form.** A sequence is its runs: adjacent equal labels are one run (a segment).
- **Pattern.** A period of ``p`` runs (2 ≤ p ≤ ``max_period``, default 4) with ``p`` *distinct*
  labels (a pattern that visits a label twice, ``A B A C``, is not one: the legs are label types).
- **Matching**, from a start run, run by run against the pattern in turn, with two kinds of
  error tolerated: a *missing* segment (the run is the pattern's next-but-one label: the expected
  one is skipped; with p = 2 a missing segment merges its neighbours into one run and only the
  count changes) and an *extra* segment (a run of a label that does not fit, followed by the
  expected label or by the label before it again, which then continues the same segment: it is
  skipped). Two errors in a row end the cycle; errors at its end are not part of it.
- **Repetitions.** The count of the pattern's first label in the matched stretch (a last,
  incomplete period counts: after the last stroke comes no return). A cycle needs at least
  ``min_repeats`` (default 3) of every label of the pattern minus one, and of the first label
  ``min_repeats``.
- **The best cycle** of a sequence covers the most runs; then fewer errors, a shorter period,
  an earlier start. Sequences without one have no cycle.
- **Ends.** A segmenter often gives the approach before the cycle the label of a return (both
  are free motions), and a moment of the approach that of a stroke: a run within the first period
  that lasts more than ``end_factor`` (2) × the median duration of that label's runs inside the
  cycle is dropped with every run before it (likewise within the last period and after it), until
  no such run is left.
- **Across demos.** Every demo must show a cycle, over the same set of labels in the same cyclic
  order (the patterns are rotations of one another), else there is no cycle (demonstrations that
  disagree keep today's behaviour, and the reason is logged). The pattern is the most common one,
  written from the label that most demos start their cycle with. With force data, :mod:`lfdpipe.fit`
  asks only for the same period (``same_labels=False``): it tells the legs apart by contact, so a
  stroke that one demo labels ``1`` and another ``2`` (a vegetable tilted otherwise) is still the
  stroke.

All durations in seconds on each demo's own clock.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np


@dataclass(frozen=True)
class Cycle:
    """A repeating stretch of one label sequence, in runs.

    pattern : tuple of int
        The labels of one period, as the stretch begins.
    first, stop : int
        The stretch is runs ``first … stop − 1`` (indices into the run list).
    repeats : int
        How often ``pattern[0]`` occurs in it (a last, incomplete period counts).
    errors : int
        Missing and extra segments tolerated inside it.
    runs : tuple of int
        The indices of the matched runs (extra segments left out).
    """

    pattern: tuple[int, ...]
    first: int
    stop: int
    repeats: int
    errors: int
    runs: tuple[int, ...]


def run_labels(labels: Sequence[int]) -> list[int]:
    """The labels of the runs of ``labels`` (adjacent equal labels are one run)."""
    from lfdpipe.segmenters import runs

    labels = np.asarray(labels).reshape(-1)
    return [int(labels[a]) for a, _ in runs(labels)]


def _match(r: list[int], s: int, pat: tuple[int, ...]) -> tuple[list[int], int]:
    """Runs matched from run ``s`` against ``pat`` (see the module docstring) and the errors among them."""
    p, m = len(pat), len(r)
    j, phase, errors, in_row = s, 0, 0, 0
    matched: list[int] = []
    good_errors = 0
    while j < m:
        want = pat[phase % p]
        if r[j] == want:
            matched.append(j)
            phase, j, in_row, good_errors = phase + 1, j + 1, 0, errors
            continue
        if in_row >= 1:
            break
        if p > 2 and r[j] == pat[(phase + 1) % p]:            # the expected segment is missing
            phase, errors, in_row = phase + 1, errors + 1, in_row + 1
        elif j + 1 < m and r[j + 1] == want:                  # an extra segment before the expected one
            j, errors, in_row = j + 1, errors + 1, in_row + 1
        elif matched and j + 1 < m and r[j + 1] == r[matched[-1]]:  # an extra segment inside the last one
            j, errors, in_row = j + 2, errors + 1, in_row + 1
        else:
            break
    return matched, good_errors


def find_cycle(labels: Sequence[int], durations: Sequence[float] | None = None, *, min_repeats: int = 3,
               max_period: int = 4, end_factor: float = 2.0) -> Cycle | None:
    """The best cycle of a run-label sequence (module docstring), or None.

    ``labels`` are the runs' labels (adjacent labels differ; :func:`run_labels`); ``durations``
    (s, one per run) enable the trimming of over-long end runs.
    """
    r = [int(v) for v in labels]
    if any(a == b for a, b in zip(r[:-1], r[1:])):
        raise ValueError("find_cycle: adjacent runs have the same label (pass run_labels(...))")
    best: tuple | None = None
    for p in range(2, max_period + 1):
        for s in range(0, len(r) - p + 1):
            pat = tuple(r[s:s + p])
            if len(set(pat)) != p:
                continue
            matched, errors = _match(r, s, pat)
            counts = [sum(r[j] == v for j in matched) for v in pat]
            if counts[0] < min_repeats or min(counts) < min_repeats - 1:
                continue
            key = (len(matched), -errors, -p, -s)
            if best is None or key > best[0]:
                best = (key, pat, matched, errors)
    if best is None:
        return None
    _, pat, matched, errors = best
    if durations is not None:
        d = np.asarray(durations, dtype=float)

        def median_of(label: int) -> float:
            return float(np.median([d[j] for j in matched if r[j] == label]))

        p = len(pat)
        trimmed = True
        while trimmed and len(matched) > p:
            trimmed = False
            for side in (1, -1):  # the first period, then the last: an over-long run and all before (after) it
                ends = matched[:p] if side == 1 else matched[::-1][:p]
                long_ = [i for i, j in enumerate(ends) if d[j] > end_factor * median_of(r[j])]
                if long_ and len(matched) > p:
                    cut = long_[-1] + 1
                    matched = matched[cut:] if side == 1 else matched[:len(matched) - cut]
                    trimmed = True
        k = pat.index(r[matched[0]])
        pat = pat[k:] + pat[:k]
        counts = [sum(r[j] == v for j in matched) for v in pat]
        if counts[0] < min_repeats or min(counts) < min_repeats - 1:
            return None
    return Cycle(pattern=pat, first=matched[0], stop=matched[-1] + 1,
                 repeats=sum(r[j] == pat[0] for j in matched), errors=errors, runs=tuple(matched))


@dataclass(frozen=True)
class DemoCycle:
    """One demo's cycle in time: its runs ``(start_s, end_s, label)`` in order (own seconds)."""

    runs: tuple[tuple[float, float, int], ...]
    repeats: int
    pattern: tuple[int, ...] = ()

    @property
    def start_s(self) -> float:
        return self.runs[0][0]

    @property
    def end_s(self) -> float:
        return self.runs[-1][1]


@dataclass(frozen=True)
class SharedCycle:
    """The cycle every demo shows: its pattern and, per demo id, the :class:`DemoCycle`."""

    pattern: tuple[int, ...]
    demos: Mapping[str, DemoCycle]


def _is_rotation(a: tuple[int, ...], b: tuple[int, ...]) -> bool:
    return len(a) == len(b) and any(a[k:] + a[:k] == b for k in range(len(a)))


def shared_cycle(sequences: Mapping[str, Sequence[tuple[float, int]]], durations_s: Mapping[str, float], *,
                 min_repeats: int = 3, max_period: int = 4, end_factor: float = 2.0, same_labels: bool = True
                 ) -> tuple[SharedCycle | None, str]:
    """The cycle of every demo's label sequence, or None and why not (module docstring).

    ``sequences[demo]`` is ``((start_s, label), ...)`` (``Segmentation.demo_sequences``);
    ``durations_s[demo]`` the demo's length, s (the end of its last run). With ``same_labels``
    false the demos need only agree on the period (a segmenter may give one primitive another label
    in another demo; the caller then tells the legs apart by other evidence, :mod:`lfdpipe.fit` by
    contact) and ``pattern`` is the most common demo pattern.
    """
    if not sequences:
        return None, "no shared labels"
    found: dict[str, tuple[Cycle, list[tuple[float, float, int]]]] = {}
    for demo_id, seq in sequences.items():
        runs = [(float(a), float(b), int(lab)) for (a, lab), (b, _) in
                zip(seq, [*seq[1:], (durations_s[demo_id], -1)])]
        merged: list[list] = []
        for a, b, lab in runs:  # the sequences are run-length already; be safe about equal neighbours
            if merged and merged[-1][2] == lab:
                merged[-1][1] = b
            else:
                merged.append([a, b, lab])
        cyc = find_cycle([m[2] for m in merged], [m[1] - m[0] for m in merged], min_repeats=min_repeats,
                         max_period=max_period, end_factor=end_factor)
        if cyc is None:
            return None, f"demo {demo_id}: its labels do not repeat (at least {min_repeats} times)"
        found[demo_id] = (cyc, [tuple(m) for m in merged])
    patterns = [c.pattern for c, _ in found.values()]
    canon = [min(p[k:] + p[:k] for k in range(len(p))) for p in patterns]
    ref = patterns[canon.index(min(set(canon), key=lambda c: (-canon.count(c), c)))]
    for demo_id, (c, _) in found.items():
        agree = _is_rotation(c.pattern, ref) if same_labels else len(c.pattern) == len(ref)
        if not agree:
            return None, f"the demos' cycles disagree: demo {demo_id} repeats {list(c.pattern)}, another {list(ref)}"
    starts = [p[0] for p in patterns if p[0] in ref]
    lead = min(set(starts), key=lambda v: (-starts.count(v), v))
    k = ref.index(lead)
    pattern = ref[k:] + ref[:k]
    demos = {}
    for demo_id, (c, merged) in found.items():
        runs = tuple((merged[j][0], merged[j][1], merged[j][2]) for j in range(c.first, c.stop)
                     if j in set(c.runs))
        # an extra segment inside the cycle is time of its neighbours: close the gaps
        closed = [list(runs[0])]
        for a, b, lab in runs[1:]:
            closed[-1][1] = a
            closed.append([a, b, lab])
        demos[demo_id] = DemoCycle(runs=tuple(tuple(x) for x in closed), repeats=c.repeats, pattern=c.pattern)
    return SharedCycle(pattern=pattern, demos=demos), ""


def cycle_state_edges(bounds_s: Mapping[str, Sequence[float]], cycle: SharedCycle, durations_s: Mapping[str, float]
                      ) -> tuple[int, int] | None:
    """Which states the cycle replaces: ``(k0, k1)``, states k0 … k1 inclusive, or None.

    ``bounds_s[demo]`` are the segmentation's interior boundaries (own seconds). A state is
    absorbed when, summed over the demos, more than half of its time lies inside the demos'
    cycles; the absorbed states must be consecutive (else None).
    """
    ids = list(cycle.demos)
    n_states = len(next(iter(bounds_s.values()))) + 1
    inside = np.zeros(n_states)
    total = np.zeros(n_states)
    for d in ids:
        edges = [0.0, *bounds_s[d], durations_s[d]]
        c = cycle.demos[d]
        for k in range(n_states):
            a, b = edges[k], edges[k + 1]
            total[k] += max(b - a, 0.0)
            inside[k] += max(0.0, min(b, c.end_s) - max(a, c.start_s))
    absorbed = [k for k in range(n_states) if total[k] > 0 and inside[k] > 0.5 * total[k]]
    if not absorbed or absorbed != list(range(absorbed[0], absorbed[-1] + 1)):
        return None
    return absorbed[0], absorbed[-1]


def merge_cycle_states(segments, cycle: SharedCycle, durations_s: Mapping[str, float], rate_hz: float):
    """``segments`` (a :class:`~lfdpipe.records.Segmentation`) with the states the cycle covers made one.

    Returns ``(segmentation, k)`` with ``k`` the cycle's state index, or None when the cycle does not
    cover consecutive states (:func:`cycle_state_edges`). The merged state spans the absorbed states on
    the aligned clock; its frame and variables are those of the absorbed state with a force axis that
    lasts longest (of the longest absorbed state when none has one), its λ their duration-weighted mean.
    Per demo, the boundaries before and after it move to the demo's own cycle start and end (each
    boundary kept at least one sample after the one before it).
    """
    from dataclasses import replace

    from lfdpipe.records import State

    bounds = {d: list(segments.demo_boundaries_s[d]) for d in cycle.demos}
    edges = cycle_state_edges(bounds, cycle, durations_s)
    if edges is None:
        return None
    k0, k1 = edges
    absorbed = segments.states[k0:k1 + 1]
    length = [s.end_index - s.start_index for s in absorbed]
    forced = [i for i, s in enumerate(absorbed) if "force" in s.variables.values()]
    pick = absorbed[max(forced or range(len(absorbed)), key=lambda i: (length[i], -i))]
    w = np.asarray(length, dtype=float) / max(sum(length), 1)
    lam = {a: float(sum(wi * s.lam[a] for wi, s in zip(w, absorbed))) for a in pick.lam}
    merged = State(index=k0, start_index=absorbed[0].start_index, end_index=absorbed[-1].end_index,
                   start=absorbed[0].start, end=absorbed[-1].end, frame=pick.frame, variables=dict(pick.variables),
                   lam=lam)
    states = [*segments.states[:k0], merged, *segments.states[k1 + 1:]]
    states = tuple(replace(s, index=i) for i, s in enumerate(states))
    step = 1.0 / rate_hz
    new_bounds = {}
    for d, b in segments.demo_boundaries_s.items():
        c = cycle.demos[d]
        nb = [*b[:max(k0 - 1, 0)], *([c.start_s] if k0 > 0 else []),
              *([c.end_s] if k1 < len(segments.states) - 1 else []), *b[k1 + 1:]]
        out: list[float] = []
        for x in nb:
            out.append(round(max(float(x), out[-1] + step) if out else max(float(x), step), 9))
        new_bounds[d] = tuple(out)
    return replace(segments, states=states, demo_boundaries_s=new_bounds), k0
