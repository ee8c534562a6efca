"""Input checks and the column scaling every segmenter applies."""

from __future__ import annotations

from typing import Sequence

import numpy as np

SD_FLOOR = 1e-9  # a constant column keeps scale 1 (it carries no information either way)


def check_series(series: Sequence[np.ndarray], min_samples: int = 2) -> list[np.ndarray]:
    """The series as float arrays (n_i, d); ``ValueError`` naming the first bad one."""
    out = []
    if len(series) == 0:
        raise ValueError("series: expected at least one series")
    d = None
    for i, s in enumerate(series):
        a = np.asarray(s, dtype=float)
        if a.ndim == 1:
            a = a[:, None]
        if a.ndim != 2:
            raise ValueError(f"series {i}: expected shape (n, d), got {a.shape}")
        if a.shape[0] < min_samples:
            raise ValueError(f"series {i}: expected at least {min_samples} samples, got {a.shape[0]}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"series {i}: contains NaN or infinite values")
        if d is not None and a.shape[1] != d:
            raise ValueError(f"series {i}: has {a.shape[1]} columns, series 0 has {d}")
        d = a.shape[1]
        out.append(a)
    return out


def standardise(series: Sequence[np.ndarray]) -> list[np.ndarray]:
    """Each column minus its mean over all series, divided by its SD over all series (pooled)."""
    stacked = np.vstack(series)
    mean, sd = stacked.mean(axis=0), stacked.std(axis=0)
    sd = np.where(sd > SD_FLOOR, sd, 1.0)
    return [(s - mean) / sd for s in series]
