"""Input checks and the column scaling every segmenter applies."""

from __future__ import annotations

from typing import Sequence

import numpy as np

SD_FLOOR = 1e-9  # a constant column keeps scale 1 (it carries no information either way)


def check_series(series) -> list[np.ndarray]:
    """The series as float arrays of shape (n_i, d), checked.

    Raises
    ------
    ValueError
        Naming the series index: not 1-D/2-D, fewer than 2 samples, NaN or infinite values, or
        a dimension different from series 0's. A 1-D series is read as (n_i, 1).
    """
    if isinstance(series, np.ndarray) and series.ndim == 3:
        series = list(series)
    if isinstance(series, np.ndarray) or not isinstance(series, Sequence) or len(series) == 0:
        raise ValueError("series must be a non-empty sequence of arrays of shape (n_i, d)")
    out = []
    for i, y in enumerate(series):
        a = np.asarray(y, dtype=float)
        if a.ndim == 1:
            a = a[:, None]
        if a.ndim != 2:
            raise ValueError(f"series {i}: shape {a.shape}; expected (n_i, d)")
        if a.shape[0] < 2:
            raise ValueError(f"series {i}: {a.shape[0]} sample(s); a segmenter needs at least 2")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"series {i}: contains NaN or infinite values")
        if out and a.shape[1] != out[0].shape[1]:
            raise ValueError(f"series {i}: dimension {a.shape[1]}, series 0 has {out[0].shape[1]}")
        out.append(a)
    return out


def standardise(series: Sequence[np.ndarray]) -> list[np.ndarray]:
    """Each column minus its mean over all series, divided by its SD over all series (pooled)."""
    stacked = np.vstack(series)
    mean, sd = stacked.mean(axis=0), stacked.std(axis=0)
    sd = np.where(sd > SD_FLOOR, sd, 1.0)
    return [(s - mean) / sd for s in series]
