"""Ground-truth phase labels of a demonstration, on the demo's own clock.

Two sources, both for evaluation only (no learning stage reads them):

- an MCAP recording's phase topic (``std_msgs/msg/String``, one label per message;
  a message's log time is when its label starts), e.g. the simulator's ``/lfd/phase``;
- a CSV beside the recording with columns ``time_s,phase`` (the wiping dataset's
  ``wiping_NN_labels.csv``), on the recording's own time axis.

Either is put on the ingested demo's clock with the demo's ``t0_s`` (absolute
time of its first sample) and sampled at every demo sample: the label in force
at that time.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from lfdpipe.config import EvaluateConfig
from lfdpipe.errors import InputError
from lfdpipe.records import Demo


def _mcap_phase(path: Path, topic: str) -> tuple[np.ndarray, np.ndarray]:
    from lfdpipe.ros2.decoded import read_decoded

    try:
        messages = read_decoded(path, [topic]).messages
    except InputError as exc:
        raise InputError(path, f"cannot read phase topic {topic!r}: {exc.message}") from None
    if not messages:
        raise InputError(path, f"no ground-truth labels on topic {topic!r} (evaluate.phase_topic)")
    return (np.asarray([m.log_time_ns / 1e9 for m in messages]),
            np.asarray([str(m.msg.data) for m in messages]))


def _csv_phase(path: Path) -> tuple[np.ndarray, np.ndarray]:
    import pandas as pd

    if not path.is_file():
        raise InputError(path, "labels file not found (evaluate.labels)")
    df = pd.read_csv(path)
    for col in ("time_s", "phase"):
        if col not in df.columns:
            raise InputError(path, f"missing column '{col}' (expected columns time_s,phase)")
    return df["time_s"].to_numpy(np.float64), df["phase"].astype(str).to_numpy()


def true_labels(demo: Demo, cfg: EvaluateConfig) -> np.ndarray:
    """The true phase label at every sample of ``demo`` (an ingested demo), shape (n,), str.

    Raises
    ------
    InputError
        The recording named in the demo's metadata is gone, or has no labels.
    """
    source = Path(demo.meta.get("source", {}).get("path", ""))
    if not source.is_file():
        raise InputError(source, f"recording of demo {demo.demo_id!r} not found (needed for its labels)")
    if cfg.labels is not None:
        times, labels = _csv_phase(source.with_name(cfg.labels.format(stem=source.stem)))
    elif source.suffix.lower() == ".mcap":
        times, labels = _mcap_phase(source, cfg.phase_topic)
    else:
        raise InputError(source, "no ground truth: set evaluate.labels (e.g. '{stem}_labels.csv') for CSV recordings")
    order = np.argsort(times, kind="stable")
    times, labels = times[order] - float(demo.meta["t0_s"]), labels[order]
    idx = np.searchsorted(times, demo.t + 1e-9, side="right") - 1
    return labels[np.clip(idx, 0, labels.size - 1)]
