"""Window sizes derived from the demonstrations (the paper leaves them to the experimenter).

Pais et al. call the window size an open problem and set it by hand for 20–40 s grating
demonstrations. lfdpipe derives every default from the length ``D`` of the aligned timeline
(seconds; the reference demonstration's duration), so a 3 s scooping task and a 30 s grating
task both get windows a fraction of their phases:

- ``ω = min(1 s, D / 14)``: the criteria window ``[criteria] window_s`` (eq. 4);
- ``ω1 = 2ω``: ``[segment] frame_window_s``, the frame vote;
- ``ω2 = 3ω``: ``[segment] variable_window_s``, the variable vote;
- ``ω``: ``[segment] min_state_s``, the shortest state in every demonstration's own seconds.

The cap of 1 s and the factors are the values that the grating tasks were developed with
(kinematic grating, D ≈ 14 s: ω = 1 s); past D = 14 s the windows stay at 1, 2 and 3 s,
because a constraint of a longer task changes over seconds, not over a share of the task.
Every window can still be set in seconds; a window set by hand that spans more than
:data:`MAX_SHARE` of the timeline gets a warning, since states shorter than it cannot be told apart.
"""

from __future__ import annotations

import logging

log = logging.getLogger(__name__)

CAP_S = 1.0            # s: ω never exceeds this
TIMELINE_FRACTION = 1.0 / 14.0
FRAME_FACTOR = 2.0
VARIABLE_FACTOR = 3.0
MIN_STATE_FACTOR = 1.0
MAX_SHARE = 0.25       # a window longer than this share of the timeline is warned about


def base_window_s(duration_s: float) -> float:
    """ω for an aligned timeline of ``duration_s`` seconds (see the module docstring), s."""
    return min(CAP_S, max(float(duration_s), 0.0) * TIMELINE_FRACTION)


def resolve(value: float | None, derived: float, key: str, duration_s: float) -> float:
    """``value`` if set (warning when it spans more than ``MAX_SHARE`` of the timeline), else ``derived``, s."""
    if value is None:
        return derived
    if duration_s > 0 and value > MAX_SHARE * duration_s:
        log.warning("%s = %g s spans %.0f %% of the %.2f s aligned timeline: states shorter than that cannot be "
                    "told apart; set a smaller value or leave the key out (derived from the data: %.3g s)",
                    key, value, 100.0 * value / duration_s, duration_s, derived)
    return float(value)
