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
  larger on an axis it is aligned with). Here a frame scores the *sum* of the
  criteria of its significant variables over all axes, which for a static frame
  does not depend on its orientation: the frame is chosen for how consistent
  across trials the task's variables are in it. Insignificant variables
  (``criteria.significant``) add nothing.
- **Votes.** The paper votes in disjoint blocks ``t = 1 : ω : T``, which puts
  every boundary on a block edge. Here every sample gets the majority of the
  per-sample winners over a centred sliding window (ω1 = ``frame_window_s`` for
  the frame, ω2 = ``variable_window_s`` for the variables), so boundaries fall
  where the evidence changes. Ties go to the earlier label: ``base`` before the
  objects (in configuration order), ``position`` before ``force``. At the ends
  the window is clipped.
- **Variable of interest.** In the voted frame and for each axis, the variable
  with the largest criterion among those that are significant at that sample
  (force also has to be eligible there: ``criteria.force_eligible``, the
  natural-constraint rule);
  when none is significant (nothing changes on that axis), position — the
  variable a compliant controller holds by default.
- **No over-segmentation.** Boundaries are the union of frame and variable
  changes. Then, while a state is shorter than ``min_state_s``, the shortest one
  is merged into a neighbour: the one with the same variables on every axis if
  there is one (the same motion continuing, e.g. a reach whose source frame
  hands over to its target frame half-way), else the one with more axes in
  common, else the longer one. States with identical constraints that end up
  adjacent are joined.
- **A state's frame** is the frame voted over its last ω1 seconds: the frame in
  which its end point — the attractor the controller will aim at — is most
  consistent (the paper encodes a motion in "the attractor's reference frame").
- **λ** per axis is the mean over the state of ``C(x_d) − C(F_d)`` in the
  state's frame; the per-sample series stays in the criteria table for the
  stiffness model. When force is not among the criteria's variables
  (position-only data, or ``[criteria] variables`` without force) the force
  term counts as 0 (no force evidence), so λ is ``C(x_d)`` and never NaN.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np
from scipy.ndimage import uniform_filter1d

from lfdpipe.config import AXES, SegmentConfig
from lfdpipe.records import SEGMENTS_SCHEMA, Alignment, Criteria, Segmentation, State



def sliding_majority(labels: np.ndarray, n_classes: int, window: int) -> np.ndarray:
    """Majority label over a centred window of ``window`` samples (made odd; ties → lower label).

    At the ends the window is padded with the end labels (``mode="nearest"``).
    """
    onehot = np.eye(n_classes)[labels]
    counts = uniform_filter1d(onehot, size=max(1, int(window)) | 1, axis=0, mode="nearest")
    # round away float noise of the running mean so that exact ties really tie
    return np.round(counts, 9).argmax(axis=1)


def frame_scores(crit: Criteria) -> np.ndarray:
    """Per frame and sample: sum of the criteria of its significant variables over all axes, (F, T)."""
    return np.where(crit.significant, crit.criterion, 0.0).sum(axis=(1, 2))


def vote_frames(crit: Criteria, window: int) -> np.ndarray:
    """Voted frame index per sample, shape (T,)."""
    return sliding_majority(frame_scores(crit).argmax(axis=0), len(crit.frames), window)


def vote_variables(crit: Criteria, frame_label: np.ndarray, window: int) -> np.ndarray:
    """Voted variable index per axis and sample in the voted frame, shape (3, T)."""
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

    @property
    def length(self) -> int:
        return self.end - self.start


def merge_short(spans: list[_Span], min_len: int) -> list[_Span]:
    """Merge spans shorter than ``min_len`` samples, shortest first (see module docstring).

    A short span joins the neighbour with the same variables on every axis, else
    the one with more axes in common, else the longer one, else the later one;
    the merged span keeps that neighbour's variables.
    """
    spans = [_Span(s.start, s.end, s.variables) for s in spans]
    while len(spans) > 1:
        i = min(range(len(spans)), key=lambda k: (spans[k].length, k))
        if spans[i].length >= min_len:
            break
        short = spans[i]

        def preference(j: int) -> tuple:
            other = spans[j]
            common = sum(p == q for p, q in zip(other.variables, short.variables))
            return (other.variables == short.variables, common, other.length, j)

        j = max((k for k in (i - 1, i + 1) if 0 <= k < len(spans)), key=preference)
        lo, hi = min(i, j), max(i, j)
        spans[lo:hi + 1] = [_Span(spans[lo].start, spans[hi].end, spans[j].variables)]
    return spans


def segment(crit: Criteria, options: SegmentConfig = SegmentConfig()) -> Segmentation:
    """Algorithm 1 on the criteria of aligned demonstrations (see module docstring)."""
    rate = crit.rate_hz
    T = crit.t.size
    w1 = max(1, int(round(options.frame_window_s * rate)))
    w2 = max(1, int(round(options.variable_window_s * rate)))
    frame_label = vote_frames(crit, w1)
    var_label = vote_variables(crit, frame_label, w2)
    keys = [(int(frame_label[t]), *map(int, var_label[:, t])) for t in range(T)]
    spans = merge_short([_Span(a, b, keys[a][1:]) for a, b in _runs(keys)],
                        max(1, int(round(options.min_state_s * rate))))

    def frame_of(span: _Span) -> int:
        tail = frame_label[max(span.start, span.end - w1):span.end]
        return int(np.bincount(tail, minlength=len(crit.frames)).argmax())

    # join neighbours that ended up with identical constraints
    joined: list[_Span] = []
    for span in spans:
        if joined and (frame_of(joined[-1]), joined[-1].variables) == (frame_of(span), span.variables):
            joined[-1].end = span.end
        else:
            joined.append(span)

    pos = crit.variables.index("position") if "position" in crit.variables else None
    force = crit.variables.index("force") if "force" in crit.variables else None
    states = []
    for k, span in enumerate(joined):
        a, b, f = span.start, span.end, frame_of(span)
        variables = {ax: crit.variables[span.variables[i]] for i, ax in enumerate(AXES)}
        lam = {}
        for i, ax in enumerate(AXES):  # a variable that is not in the criteria counts as 0 (no evidence)
            c_x = crit.criterion[f, pos, i, a:b] if pos is not None else np.zeros(b - a)
            c_f = crit.criterion[f, force, i, a:b] if force is not None else np.zeros(b - a)
            lam[ax] = round(float((c_x - c_f).mean()), 6)
        states.append(State(index=k, start_index=a, end_index=b, start=round(a / rate, 6),
                            end=round(b / rate, 6), frame=crit.frames[f], variables=variables, lam=lam))
    return Segmentation(frames=crit.frames, variables=crit.variables, states=tuple(states),
                        frame_label=frame_label, variable_label=var_label, options=options)


def segments_document(seg: Segmentation, demo_boundaries_s: Mapping[str, list[float]],
                      provenance: Mapping[str, Any]) -> dict[str, Any]:
    """The ``segments.json`` document (schema ``lfdpipe.segments/1``)."""
    return {
        "schema": SEGMENTS_SCHEMA,
        "frames": list(seg.frames),
        "states": [s.to_dict() for s in seg.states],
        "demos": {d: {"boundaries_s": [round(float(b), 6) for b in bs]} for d, bs in demo_boundaries_s.items()},
        "provenance": dict(provenance),
    }


def demo_boundaries(seg: Segmentation, alignment: Alignment) -> dict[str, list[float]]:
    """Each demo's segmentation points (interior state changes) in its own seconds."""
    return {demo_id: [float(alignment.demo_time(demo_id, b)) for b in seg.boundaries]
            for demo_id in alignment.index_maps}
