"""Read a CSV export (one file per demonstration) into a :class:`RawRecording`.

``[ingest.csv]`` maps each contract field to a column (a field not mapped is
looked up under its own name) and gives unit multipliers. The force columns are
read only with ``[ingest.ee] force = true``, the torque columns only with
``torque = true``. A multi-arm recording (``[ingest.arms.<name>]``) has the arm-prefixed
fields ``<arm>_ee_pos_x`` ... per arm, each arm with its own ``force`` / ``torque``. All streams share the
time column; quaternion columns are mapped one by one, so any component order
in the file works.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from lfdpipe.config import AXES, QUAT_COMPONENTS, IngestConfig
from lfdpipe.errors import InputError
from lfdpipe.ingest.streams import EndEffector, RawRecording, RawStream, end_effectors


def _fields(prefix: str, comps: tuple[str, ...]) -> list[str]:
    return [f"{prefix}_{c}" for c in comps]


def read_csv(path: Path, cfg: IngestConfig) -> RawRecording:
    """Read one CSV demonstration.

    Raises
    ------
    InputError
        Empty file, no data rows, a missing mapped column, or a non-numeric value,
        naming the column and the config key it was mapped from.
    """
    import pandas as pd

    csv = cfg.csv
    try:
        df = pd.read_csv(path, sep=csv.delimiter, skipinitialspace=True)
    except pd.errors.EmptyDataError:
        raise InputError(path, "empty file (expected a CSV with a header row and data rows)") from None
    except (pd.errors.ParserError, UnicodeDecodeError) as exc:
        first_line = str(exc).strip().splitlines()[0]
        raise InputError(path, f"not a readable CSV: {first_line}") from None
    if len(df) == 0:
        raise InputError(path, "no data rows after the header")

    present = ", ".join(map(str, df.columns))

    def column(name: str, scale: float, key: str) -> np.ndarray:
        if name not in df.columns:
            raise InputError(path, f"missing column '{name}' ({key}); columns present: {present}")
        raw = df[name]
        values = pd.to_numeric(raw, errors="coerce").to_numpy(dtype=np.float64)
        bad = np.flatnonzero(np.isnan(values) & raw.notna().to_numpy())
        if bad.size:
            raise InputError(path, f"column '{name}': non-numeric value {raw.iloc[bad[0]]!r}"
                                   f" in data row {bad[0] + 1}")
        return values * scale

    def field_column(field: str, scale: float, arm: EndEffector | None = None) -> np.ndarray:
        key = (f"mapped by ingest.csv.columns.{field}" if field in csv.columns
               else f"contract field {field}; map it with ingest.csv.columns.{field}")
        ee = "" if arm is None else f"{arm.prefix}ee"
        group = next((g for g in ("force", "torque") if arm is not None and field.startswith(f"{ee}_{g}_")), None)
        if group and not any(csv.columns.get(f, f) in df.columns for f in _fields(f"{ee}_{group}", AXES)):
            # none of the group's columns: a recording without that sensor (a partial group is just an error)
            key += (f", or declare a position-only recording with [{arm.table}] force = false" if group == "force"
                    else f", or declare a force-only recording with [{arm.table}] torque = false")
        return column(csv.columns.get(field, field), scale, key)

    t = column(csv.time_column, csv.time_scale, "ingest.csv.time_column")

    def block(prefix: str, comps: tuple[str, ...], scale: float, arm: EndEffector | None = None) -> np.ndarray:
        return np.column_stack([field_column(f, scale, arm) for f in _fields(prefix, comps)])

    def pose(prefix: str) -> np.ndarray:
        return np.column_stack([block(f"{prefix}_pos", AXES, csv.position_scale),
                                block(f"{prefix}_quat", QUAT_COMPONENTS, 1.0)])

    def origin(prefix_list: list[str]) -> str:
        cols = [csv.columns.get(f, f) for p in prefix_list for f in
                (_fields(p, AXES) if not p.endswith("quat") else _fields(p, QUAT_COMPONENTS))]
        return "columns " + ",".join(cols)

    epoch = float(np.nanmin(t)) if np.isfinite(t).any() else 0.0
    rel = t - epoch
    streams = {}
    for arm in end_effectors(cfg):
        ee = f"{arm.prefix}ee"  # the columns: ee_pos_x ... (one arm), <arm>_ee_pos_x ... (several)
        streams[arm.pose_role] = RawStream(arm.pose_role, origin([f"{ee}_pos", f"{ee}_quat"]), "csv", rel, pose(ee))
        if arm.cfg.force:  # the optional groups: force, and torque with it ([ingest.ee] force / torque)
            wrench = [f"{ee}_force", f"{ee}_torque"] if arm.cfg.torque else [f"{ee}_force"]
            scales = {f"{ee}_force": csv.force_scale, f"{ee}_torque": csv.torque_scale}
            streams[arm.wrench_role] = RawStream(arm.wrench_role, origin(wrench), "csv", rel,
                                                 np.column_stack([block(p, AXES, scales[p], arm) for p in wrench]))
    for name in cfg.object_names:
        streams[name] = RawStream(name, origin([f"{name}_pos", f"{name}_quat"]), "csv", rel, pose(name))
    return RawRecording(path=path, format="csv", epoch_s=epoch, streams=streams)
