"""Object tracking with dropouts, as the replay executor sees it.

A lab's motion-capture tracker loses an object now and then (occlusion by the arm, a marker out
of view). :class:`Tracker` models that from a list of :class:`~lfdpipe.replay.scenario.Dropout`
intervals: while an object is lost, the executor gets the **last pose it saw** (a hold), and
every hold is recorded (:class:`Hold`: object, start, duration). The executor stops the run when
the object its current state's frame depends on stays lost longer than
``ExecutorParams.tracking_loss_s`` (:meth:`Tracker.lost_for`).

Times are the executor's observation times (its runtime ticks, ``control_hz``): a hold starts at
the first tick inside a dropout and ends at the first tick after it, so a hold's start and
duration are the dropout's to within one tick.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass

import numpy as np

from lfdpipe.replay.scenario import Dropout

__all__ = ["Hold", "Tracker"]


@dataclass
class Hold:
    """One time the executor held an object's last seen pose: from ``start_s`` to ``end_s`` (s;
    ``None`` while it lasts)."""

    object: str
    start_s: float
    end_s: float | None = None

    def to_dict(self, t_end: float) -> dict:
        """``object``, ``start_s``, ``duration_s`` (an open hold lasts until ``t_end``), rounded to ms."""
        end = t_end if self.end_s is None else self.end_s
        return {"object": self.object, "start_s": round(self.start_s, 3),
                "duration_s": round(end - self.start_s, 3), "ended": self.end_s is not None}


class Tracker:
    """Object poses through a tracker that loses objects during ``dropouts``.

    Parameters
    ----------
    dropouts : iterable of Dropout
        When each object is invisible (overlapping dropouts of one object are one loss).

    Attributes
    ----------
    holds : list of Hold
        Every hold so far, in the order they began.
    """

    def __init__(self, dropouts: Iterable[Dropout] = ()):
        self.dropouts = tuple(dropouts)
        self._intervals: dict[str, list[tuple[float, float]]] = {}
        for d in self.dropouts:
            self._intervals.setdefault(d.object, []).append((d.start_s, d.end_s))
        self._seen: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        self._open: dict[str, Hold] = {}
        self.holds: list[Hold] = []

    def visible(self, name: str, t: float) -> bool:
        """Whether the tracker sees ``name`` at time ``t`` (s)."""
        return not any(a <= t < b for a, b in self._intervals.get(name, ()))

    def observe(self, t: float, objects: Mapping[str, tuple[np.ndarray, np.ndarray]]
                ) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """The poses the executor gets at ``t``: the live ones where visible, else the last seen.

        ``objects`` maps a name to its live (position (3,), quaternion (4,)). An object never
        seen before (lost at its first observation) passes through live: :class:`Dropout`
        requires ``start_s > 0`` and the executor observes at ``t = 0``.
        """
        out = {}
        for name, pose in objects.items():
            if self.visible(name, t) or name not in self._seen:
                hold = self._open.pop(name, None)
                if hold is not None:
                    hold.end_s = t
                self._seen[name] = pose
                out[name] = pose
            else:
                if name not in self._open:
                    self._open[name] = Hold(name, t)
                    self.holds.append(self._open[name])
                out[name] = self._seen[name]
        return out

    def lost_for(self, name: str, t: float) -> float:
        """How long ``name`` has been lost at ``t`` (s; 0 while it is seen)."""
        hold = self._open.get(name)
        return 0.0 if hold is None else t - hold.start_s

    def report(self, t_end: float) -> list[dict]:
        """Every hold as a report row (:meth:`Hold.to_dict`)."""
        return [h.to_dict(t_end) for h in self.holds]
