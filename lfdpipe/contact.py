"""Contact with the environment, detected from the end-effector force of one demonstration.

Contact onset and release are the most robust landmarks a demonstration has: the
force rises from the free-motion level by an order of magnitude within a fraction
of a second, in every demonstration of a contact task. The alignment anchors on
them (:mod:`lfdpipe.align`), and the skill models count strokes with them.

Rule (choices the method leaves open, written down here)
---------------------------------------------------------
- **Free-motion level.** The median force over the first ``baseline_s`` seconds:
  a demonstration starts at rest, out of contact (the data contract). This takes
  out a sensor bias or a held weight.
- **Threshold.** A sample is in contact while the force magnitude above that
  level exceeds ``fraction`` of the demo's robust contact force (its 95th
  percentile), and at least ``min_force_n``. Relative, because pressing forces
  differ between tasks while a free-motion drift (a tool's weight turning with
  the wrist) must stay out (the figures: ``docs/constraint-extraction.md``,
  "Contact rule").
- **Debouncing.** Gaps out of contact shorter than ``min_gap_s`` are filled, then
  contacts shorter than ``min_contact_s`` are dropped, so the force dip of one
  stroke does not end the contact and a touchdown spike does not start one.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ContactRule:
    """Parameters of :func:`contact_mask` (see the module docstring).

    Attributes
    ----------
    fraction : float
        Share of the demo's 95th-percentile force (above free motion) that counts as contact.
    min_force_n : float
        Lower bound of the threshold, N.
    baseline_s : float
        Span at the start that gives the free-motion force level, s.
    min_gap_s, min_contact_s : float
        Shortest release and shortest contact kept, s.
    """

    fraction: float = 0.25
    min_force_n: float = 1.0
    baseline_s: float = 0.5
    min_gap_s: float = 0.1
    min_contact_s: float = 0.1


def _runs(mask: np.ndarray) -> np.ndarray:
    """Start and end (exclusive) of every run of True, shape (n_runs, 2)."""
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return np.column_stack([np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)])


def force_excess(force: np.ndarray, rate_hz: float, baseline_s: float = ContactRule.baseline_s) -> np.ndarray:
    """Magnitude of the force above the demo's free-motion level, shape (n,), N.

    ``force`` (n, 3), N, in any frame fixed to the demo; the free-motion level is the median over
    the first ``baseline_s`` seconds (see the module docstring).
    """
    force = np.asarray(force, dtype=np.float64)
    head = max(1, min(force.shape[0], int(round(baseline_s * rate_hz))))
    return np.linalg.norm(force - np.median(force[:head], axis=0), axis=1)


def contact_mask(force: np.ndarray, rate_hz: float, rule: ContactRule = ContactRule()) -> np.ndarray:
    """In-contact samples of one demonstration.

    Parameters
    ----------
    force : ndarray, shape (n, 3)
        EE force, N, any frame fixed to the demo (base or sensor).
    rate_hz : float

    Returns
    -------
    ndarray of bool, shape (n,)
    """
    excess = force_excess(force, rate_hz, rule.baseline_s)
    n = excess.size
    threshold = max(rule.min_force_n, rule.fraction * float(np.percentile(excess, 95)))
    mask = excess > threshold
    for start, end in _runs(~mask):               # fill short releases (not at the ends)
        if 0 < start and end < n and end - start < rule.min_gap_s * rate_hz:
            mask[start:end] = True
    for start, end in _runs(mask):                # drop short contacts
        if end - start < rule.min_contact_s * rate_hz:
            mask[start:end] = False
    return mask


def contact_intervals(mask: np.ndarray) -> list[tuple[int, int]]:
    """Contacts as ``(start, end)`` sample indices, end exclusive, in time order."""
    return [(int(a), int(b)) for a, b in _runs(np.asarray(mask, dtype=bool))]


def contact_span(force: np.ndarray, rate_hz: float, rule: ContactRule = ContactRule()) -> tuple[int, int] | None:
    """First contact onset and last release (exclusive end) in samples, or None without contact."""
    intervals = contact_intervals(contact_mask(force, rate_hz, rule))
    if not intervals:
        return None
    return intervals[0][0], intervals[-1][1]
