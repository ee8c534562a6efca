"""Small statistics of evaluation results, one convention for the families that share it."""

from __future__ import annotations

import math
from typing import Iterable

import numpy as np


def finite_mean_sd(values: Iterable[float | None]) -> tuple[float, float, int]:
    """Mean, sample SD (ddof 1; 0 for a single value) and count of the finite values (None, NaN and ±inf
    left out); ``(nan, nan, 0)`` when there are none."""
    v = np.asarray([x for x in values if x is not None and np.isfinite(x)], dtype=float)
    if not v.size:
        return math.nan, math.nan, 0
    return float(v.mean()), float(v.std(ddof=1)) if v.size > 1 else 0.0, int(v.size)
