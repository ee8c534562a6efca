"""Artifact I/O in one place: atomic writes, Parquet with metadata, JSON, datasets.

Every write goes to a temporary file in the destination folder and is moved
into place with :func:`os.replace`, so a crash never leaves a half-written
artifact and readers see either the old or the new file.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any, Iterator, Mapping

import numpy as np

from lfdpipe.errors import InputError
from lfdpipe.config import AXES, QUAT_COMPONENTS, AlignConfig, CriteriaConfig, SegmentConfig
from lfdpipe.records import (ALIGNMENT_SCHEMA, ARM_CRITERIA_SCHEMA, ARM_SEGMENTS_SCHEMA, CRITERIA_SCHEMA, DEMO_SCHEMA, DEMO_SCHEMAS_READ, FRAMES_SCHEMA,
                             MULTIARM_DEMO_SCHEMA, SEGMENT_METHODS, SEGMENTS_SCHEMA, SEGMENTS_SCHEMAS_READ, Alignment,
                             Criteria, Demo, DemoSet, MultiArmDemo, MultiArmDemoSet, Segmentation, State)

if TYPE_CHECKING:
    from lfdpipe.frames import FramesTable

METADATA_KEY = b"lfdpipe"


def file_mode() -> int:
    """Permissions of a newly created file under the current umask (``0o666 & ~umask``)."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


@contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Write a file atomically through a temporary path beside it.

    Yields the path of a new empty temporary file in ``path``'s folder (the folder is
    created), with the umask's permissions (``mkstemp`` alone makes it 0600). When the
    ``with`` block succeeds, the temporary file is moved onto ``path`` with
    :func:`os.replace` (replacing an existing file); when it raises, the temporary
    file is deleted and the exception propagates. ``path`` is never left half-written.

    Example::

        with atomic_path(out) as tmp:
            image.save(tmp, format="PNG")
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    tmp = Path(name)
    try:
        os.chmod(tmp, file_mode())
        yield tmp
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically and durably (:func:`atomic_path`, fsynced before the rename)."""
    path = Path(path)
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        fh.write(data)
        fh.flush()
        os.fsync(fh.fileno())
    return path


def dumps_json(obj: Any) -> str:
    """Canonical JSON text: sorted keys, 2-space indent, trailing newline."""
    return json.dumps(obj, indent=2, sort_keys=True, allow_nan=False) + "\n"


def write_json(path: str | Path, obj: Any) -> Path:
    """Write ``obj`` as canonical JSON (see :func:`dumps_json`), atomically."""
    return atomic_write_bytes(path, dumps_json(obj).encode("utf-8"))


def finite_json(x: Any) -> Any:
    """``x`` with every non-finite float (NaN, ±inf) replaced by ``None``, for strict JSON (:func:`dumps_json`).

    Recurses into dicts, lists and tuples (tuples become lists); numpy scalars become Python scalars.
    """
    if isinstance(x, np.generic):
        x = x.item()
    if isinstance(x, float):
        return x if np.isfinite(x) else None
    if isinstance(x, dict):
        return {k: finite_json(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [finite_json(v) for v in x]
    return x


def json_schema_problems(schema: Mapping[str, Any], doc: Any, limit: int = 20) -> list[str]:
    """Violations of the JSON Schema ``schema`` (draft 2020-12) by ``doc``, as ``"$.path: message"``.

    Sorted by JSON path, at most ``limit``; ``[]`` when ``doc`` is valid.
    """
    import jsonschema

    validator = jsonschema.Draft202012Validator(schema)
    out = []
    for err in sorted(validator.iter_errors(doc), key=lambda e: list(map(str, e.absolute_path)))[:limit]:
        path = "$" + "".join(f"[{p}]" if isinstance(p, int) else f".{p}" for p in err.absolute_path)
        out.append(f"{path}: {err.message}")
    return out


def read_json(path: str | Path) -> Any:
    """Read a JSON file; a missing or malformed file is an :class:`InputError`."""
    path = Path(path)
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError(path, "file not found") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise InputError(path, f"not JSON: {exc}") from None


def sha256_file(path: str | Path, chunk_size: int = 1 << 20) -> str:
    """Hex SHA-256 of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        while chunk := fh.read(chunk_size):
            h.update(chunk)
    return h.hexdigest()


def write_parquet(path: str | Path, columns: Mapping[str, np.ndarray],
                  metadata: Mapping[str, Any]) -> Path:
    """Write float/int/str columns as one Parquet table, atomically.

    ``metadata`` (plain JSON values) is stored as the schema's key-value metadata
    under the key ``lfdpipe``.
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pa.table({k: pa.array(v) for k, v in columns.items()})
    table = table.replace_schema_metadata({METADATA_KEY: json.dumps(metadata, sort_keys=True,
                                                                    allow_nan=False)})
    sink = pa.BufferOutputStream()
    pq.write_table(table, sink, compression="zstd")
    return atomic_write_bytes(path, sink.getvalue().to_pybytes())


def read_parquet(path: str | Path, missing_hint: str = "") -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Read a Parquet table written by :func:`write_parquet`: (columns, metadata).

    ``missing_hint`` is appended to the error when the file does not exist.
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    path = Path(path)
    try:
        table = pq.read_table(path)
    except FileNotFoundError:
        raise InputError(path, "file not found" + missing_hint) from None
    except (pa.ArrowInvalid, OSError) as exc:
        raise InputError(path, f"not a readable Parquet file: {exc}") from None
    raw = (table.schema.metadata or {}).get(METADATA_KEY)
    if raw is None:
        raise InputError(path, "no lfdpipe metadata in the Parquet schema (not written by lfdpipe?)")
    meta = json.loads(raw)
    cols = {name: table.column(name).to_numpy() for name in table.column_names}
    return cols, meta


def save_demo(path: str | Path, demo: Demo | MultiArmDemo) -> Path:
    """Write one demo as ``<path>`` (Parquet, contract columns, metadata under ``lfdpipe``).

    A :class:`Demo` is written with schema ``lfdpipe.demo/1``; a :class:`MultiArmDemo` with
    ``lfdpipe.demo/2``, its arm-prefixed columns, ``arms`` (in order) and ``variable_groups`` per arm.
    """
    meta = dict(demo.meta)
    meta["demo_id"] = demo.demo_id
    meta["objects"] = list(demo.object_names)
    if isinstance(demo, MultiArmDemo):
        meta["schema"] = MULTIARM_DEMO_SCHEMA
        meta["arms"] = list(demo.arm_names)
        meta["variable_groups"] = {arm: list(groups) for arm, groups in demo.variable_groups.items()}
    else:
        meta["schema"] = DEMO_SCHEMA
        meta["variable_groups"] = list(demo.variable_groups)
    return write_parquet(path, demo.columns(), meta)


def _demo_from_file(path: Path, cols: dict[str, np.ndarray], meta: dict[str, Any]) -> Demo | MultiArmDemo:
    schema = meta.get("schema")
    if schema not in DEMO_SCHEMAS_READ:
        raise InputError(path, f"metadata schema is {schema!r}, expected one of {list(DEMO_SCHEMAS_READ)}")
    try:
        if schema == DEMO_SCHEMA:
            return Demo.from_columns(meta["demo_id"], cols, meta.get("objects", []), meta,
                                     groups=meta.get("variable_groups"))
        arms, groups = meta.get("arms"), meta.get("variable_groups")
        if not isinstance(arms, list) or not all(isinstance(a, str) for a in arms):
            raise InputError(path, f"metadata arms: expected the list of arm names of a {schema} file, got {arms!r}")
        if groups is not None and not isinstance(groups, dict):
            raise InputError(path, f"metadata variable_groups: expected {{arm: [groups]}} in a {schema} file,"
                                   f" got {groups!r}")
        return MultiArmDemo.from_columns(meta["demo_id"], cols, arms, meta.get("objects", []), meta, groups=groups)
    except InputError as exc:
        raise InputError(path, exc.message) from None


def _multiarm_refused(path: Path, meta: Mapping[str, Any], stage: str | None) -> InputError:
    who = f"`lfdpipe {stage}`" if stage else "this reader"
    arms = ", ".join(map(str, meta.get("arms") or []))
    return InputError(path, f"a multi-arm demonstration (arms {arms}; {MULTIARM_DEMO_SCHEMA}): multi-arm recordings"
                            f" are ingested, but {who} does not support them yet")


def load_demo(path: str | Path, stage: str | None = None) -> Demo:
    """Read one single-arm demo written by :func:`save_demo`; contract violations name the file.

    The variable groups come from the metadata (``variable_groups``); a file without that key
    (written before the groups were optional) is read with the groups its columns hold. A multi-arm
    file is refused (one line naming ``stage``, the command reading it); read it with :func:`load_any_demo`.
    """
    path = Path(path)
    cols, meta = read_parquet(path)
    if meta.get("schema") == MULTIARM_DEMO_SCHEMA:
        raise _multiarm_refused(path, meta, stage)
    demo = _demo_from_file(path, cols, meta)
    assert isinstance(demo, Demo)
    return demo


def load_any_demo(path: str | Path) -> Demo | MultiArmDemo:
    """Read one demo written by :func:`save_demo`, single-arm (``lfdpipe.demo/1``) or multi-arm (``/2``)."""
    path = Path(path)
    cols, meta = read_parquet(path)
    return _demo_from_file(path, cols, meta)


def save_demoset(folder: str | Path, demos: DemoSet | MultiArmDemoSet) -> list[Path]:
    """Write every demo as ``<folder>/<demo_id>.parquet``."""
    folder = Path(folder)
    return [save_demo(folder / f"{d.demo_id}.parquet", d) for d in demos]


def _dataset_paths(folder: Path) -> list[Path]:
    if not folder.is_dir():
        raise InputError(folder, "dataset folder not found (run `lfdpipe ingest`, or `lfdpipe align` for"
                                 " the aligned one, first)")
    paths = sorted(folder.glob("*.parquet"))
    if not paths:
        raise InputError(folder, "no *.parquet demonstrations in the dataset folder")
    return paths


def load_dataset(folder: str | Path) -> DemoSet | MultiArmDemoSet:
    """Read every ``*.parquet`` demo in ``folder`` (sorted by demo id): a :class:`DemoSet` of single-arm
    files, or a :class:`MultiArmDemoSet` of multi-arm ones. A folder holding both kinds is an
    :class:`InputError` naming one file of each."""
    folder = Path(folder)
    demos = [load_any_demo(p) for p in _dataset_paths(folder)]
    multi = [d for d in demos if isinstance(d, MultiArmDemo)]
    if multi and len(multi) < len(demos):
        single = next(d for d in demos if not isinstance(d, MultiArmDemo))
        raise InputError(folder, f"mixes single-arm and multi-arm demonstrations ({single.demo_id}.parquet has one"
                                 f" end effector, {multi[0].demo_id}.parquet arms {', '.join(multi[0].arm_names)});"
                                 f" a dataset is one or the other (re-run `lfdpipe ingest`)")
    if multi:
        return MultiArmDemoSet(tuple(multi), source=str(folder))
    return DemoSet(tuple(demos), source=str(folder))  # type: ignore[arg-type]


def load_demoset(folder: str | Path, stage: str | None = None) -> DemoSet:
    """Read every ``*.parquet`` single-arm demo in ``folder`` (sorted by demo id).

    ``stage`` is the command reading them (``"align"``): a multi-arm file is refused with one line saying that
    ``lfdpipe <stage>`` does not support multi-arm recordings yet (read those with :func:`load_dataset`).
    """
    folder = Path(folder)
    return DemoSet(tuple(load_demo(p, stage) for p in _dataset_paths(folder)), source=str(folder))


# ---------------------------------------------------------------------------
# Stage artifacts


def save_alignment(aligned_dir: str | Path, table_path: str | Path, alignment: Alignment,
                   provenance: Mapping[str, Any]) -> None:
    """Write the aligned demos (``aligned_dir``, demo contract) and the warping maps (``table_path``).

    The table has one row per demo and aligned sample: ``demo_id``, ``aligned_index``,
    ``t`` (aligned clock, s), ``demo_index`` (the demo's own fractional sample index)
    and ``demo_time_s`` (the demo's own seconds).
    """
    aligned_dir = Path(aligned_dir)
    written = {p.name for p in save_demoset(aligned_dir, alignment.aligned)}
    for stale in aligned_dir.glob("*.parquet"):
        if stale.name not in written:
            stale.unlink()
    ids, idx, t, demo_idx = [], [], [], []
    for demo_id, m in alignment.index_maps.items():
        ids += [demo_id] * m.size
        idx.append(np.arange(m.size, dtype=np.int64))
        demo_idx.append(m)
    idx_all = np.concatenate(idx)
    demo_all = np.concatenate(demo_idx)
    t = idx_all / alignment.rate_hz
    meta = {"schema": ALIGNMENT_SCHEMA, "reference": alignment.reference,
            "distances": dict(alignment.distances), "rate_hz": alignment.rate_hz,
            "options": alignment.options.to_dict(), "n_steps": alignment.n_steps,
            "anchors": {k: list(v) for k, v in alignment.anchors.items()}, **provenance}
    write_parquet(table_path, {"demo_id": np.array(ids, dtype=object), "aligned_index": idx_all, "t": t,
                               "demo_index": demo_all, "demo_time_s": demo_all / alignment.rate_hz}, meta)


def load_alignment(aligned_dir: str | Path, table_path: str | Path) -> Alignment:
    """Read what :func:`save_alignment` wrote."""
    cols, meta = read_parquet(table_path, " (run `lfdpipe align` first)")
    if meta.get("schema") != ALIGNMENT_SCHEMA:
        raise InputError(table_path, f"metadata schema is {meta.get('schema')!r}, expected {ALIGNMENT_SCHEMA!r}")
    aligned = load_dataset(aligned_dir)
    ids = cols["demo_id"].astype(str)
    maps = {}
    for demo_id in aligned.ids:
        rows = ids == demo_id
        if not rows.any():
            raise InputError(table_path, f"no warping map for demo {demo_id!r} of {aligned_dir}")
        order = np.argsort(cols["aligned_index"][rows])
        maps[demo_id] = cols["demo_index"][rows][order]
    options = AlignConfig.from_dict(meta["options"])
    anchors = {k: (int(v[0]), int(v[1])) for k, v in meta.get("anchors", {}).items()}
    return Alignment(aligned=aligned, index_maps=maps, reference=meta["reference"],
                     distances=meta["distances"], options=options, rate_hz=meta["rate_hz"], anchors=anchors)


def save_frames_table(path: str | Path, demos: DemoSet, provenance: Mapping[str, Any],
                      tool: bool = False) -> Path:
    """Aligned EE variables in every frame, one row per demo, frame and sample.

    Columns: ``demo_id``, ``frame``, ``t``, ``pos_{x,y,z}`` (m), ``quat_{w,x,y,z}``,
    ``force_{x,y,z}`` (N), ``torque_{x,y,z}`` (N·m), all in that frame; ``tool`` adds the tool frame.
    The force and torque columns are left out when the demos lack those variable groups.
    """
    from lfdpipe.frames import demo_in_frames

    parts: dict[str, list[np.ndarray]] = {}
    for demo in demos:
        for frame, view in demo_in_frames(demo, tool).items():
            block = {"demo_id": np.full(demo.n_steps, demo.demo_id, dtype=object),
                     "frame": np.full(demo.n_steps, frame, dtype=object), "t": demo.t}
            for name, arr, comps in (("pos", view.pos, AXES), ("quat", view.quat, QUAT_COMPONENTS),
                                     ("force", view.force, AXES), ("torque", view.torque, AXES)):
                if arr is None:  # an absent variable group (position-only or force-only data)
                    continue
                for j, c in enumerate(comps):
                    block[f"{name}_{c}"] = arr[:, j]
            for k, v in block.items():
                parts.setdefault(k, []).append(v)
    columns = {k: np.concatenate(v) for k, v in parts.items()}
    return write_parquet(path, columns, {"schema": FRAMES_SCHEMA, "variable_groups": list(demos.variable_groups),
                                         **provenance})


def load_frames_table(path: str | Path) -> FramesTable:
    """Read what :func:`save_frames_table` wrote: every demo's EE variables in every frame."""
    from lfdpipe.frames import FrameView, FramesTable

    cols, meta = read_parquet(path, " (run `lfdpipe frames` first)")
    if meta.get("schema") != FRAMES_SCHEMA:
        raise InputError(path, f"metadata schema is {meta.get('schema')!r}, expected {FRAMES_SCHEMA!r}")
    for name in ("demo_id", "frame", "t", *(f"pos_{a}" for a in AXES), *(f"quat_{c}" for c in QUAT_COMPONENTS)):
        if name not in cols:
            raise InputError(path, f"missing column {name!r}")
    demo_ids = list(dict.fromkeys(cols["demo_id"].tolist()))
    frames = tuple(dict.fromkeys(cols["frame"].tolist()))
    views: dict[str, dict[str, FrameView]] = {}
    t = None
    for demo_id in demo_ids:
        rows = cols["demo_id"] == demo_id
        views[demo_id] = {}
        for frame in frames:
            sel = rows & (cols["frame"] == frame)

            def block(prefix: str, comps) -> np.ndarray | None:
                names = [f"{prefix}_{c}" for c in comps]
                return np.column_stack([cols[n][sel] for n in names]) if all(n in cols for n in names) else None

            views[demo_id][frame] = FrameView(pos=block("pos", AXES), quat=block("quat", QUAT_COMPONENTS),
                                              force=block("force", AXES), torque=block("torque", AXES))
            if t is None:
                t = cols["t"][sel].copy()
    return FramesTable(t=t if t is not None else np.zeros(0), frames=frames, views=views,
                       variable_groups=tuple(meta.get("variable_groups", ())))


def _criteria_columns(crit: Criteria) -> dict[str, np.ndarray]:
    F, V, A, T = crit.criterion.shape
    grid = np.indices((F, V, A, T)).reshape(4, -1)
    columns = {
        "t": crit.t[grid[3]],
        "frame": np.array(crit.frames, dtype=object)[grid[0]],
        "variable": np.array(crit.variables, dtype=object)[grid[1]],
        "axis": np.array(AXES, dtype=object)[grid[2]],
    }
    for name in ("var_trial", "var_win", "var_trial_n", "var_win_n", "criterion", "significant"):
        columns[name] = getattr(crit, name).reshape(-1)
    # sliding share and force eligibility depend on frame and axis only; repeated per variable
    columns["sliding"] = np.broadcast_to(crit.sliding[:, None], (F, V, A, T)).reshape(-1)
    columns["force_eligible"] = np.broadcast_to(crit.force_eligible[:, None], (F, V, A, T)).reshape(-1)
    columns["ee_speed"] = np.broadcast_to(crit.speed, (F, V, A, T)).reshape(-1)
    return columns


def _criteria_meta(crit: Criteria) -> dict[str, Any]:
    return {"frames": list(crit.frames), "variables": list(crit.variables),
            "scale": dict(zip(crit.variables, crit.scale.tolist())),
            "noise_var": crit.noise_var.tolist(), "noise_trace": crit.noise_trace.tolist(), "window": crit.window,
            "rigid_to": {crit.frames[f]: crit.frames[r] for f, r in enumerate(crit.rigid_to)},
            "options": crit.options.to_dict()}


def _criteria_from(cols: Mapping[str, np.ndarray], meta: Mapping[str, Any]) -> Criteria:
    frames, variables = tuple(meta["frames"]), tuple(meta["variables"])
    F, V = len(frames), len(variables)
    T = cols["t"].size // (F * V * 3)
    cube = {name: cols[name].reshape(F, V, 3, T) for name in
            ("var_trial", "var_win", "var_trial_n", "var_win_n", "criterion", "significant")}
    sliding = cols["sliding"].reshape(F, V, 3, T)[:, 0]
    eligible = cols["force_eligible"].reshape(F, V, 3, T)[:, 0]
    return Criteria(t=cols["t"][:T].copy(), frames=frames, variables=variables,
                    sliding=sliding, force_eligible=eligible,
                    scale=np.array([meta["scale"][v] for v in variables]),
                    noise_var=np.array(meta["noise_var"]), window=meta["window"],
                    noise_trace=np.array(meta["noise_trace"]) if "noise_trace" in meta else None,
                    speed=cols["ee_speed"][:T].copy() if "ee_speed" in cols else None,
                    rigid_to=tuple(frames.index(meta["rigid_to"][f]) for f in frames) if "rigid_to" in meta else None,
                    options=CriteriaConfig.from_dict(meta["options"]),
                    **cube)


def save_criteria(path: str | Path, crit: Criteria, provenance: Mapping[str, Any]) -> Path:
    """The criteria as a long table: ``t, frame, variable, axis, var_trial, var_win,
    var_trial_n, var_win_n, criterion, significant, sliding, force_eligible, ee_speed`` (variances
    in unit² of the variable; ``sliding`` and ``force_eligible`` depend on frame and axis only,
    ``ee_speed`` (m/s) on ``t`` only; the per-frame noise traces are in the metadata)."""
    return write_parquet(path, _criteria_columns(crit), {"schema": CRITERIA_SCHEMA, **_criteria_meta(crit), **provenance})


def save_arm_criteria(path: str | Path, crits: Mapping[str, Criteria], provenance: Mapping[str, Any]) -> Path:
    """Several arms' criteria in one table (schema :data:`~lfdpipe.records.ARM_CRITERIA_SCHEMA`): each arm's
    rows of :func:`save_criteria`'s table after the other's, with an ``arm`` column first; the metadata
    has ``arms`` (in order) and per arm (``per_arm``) what a single-arm file has at its top level (the arms
    have their own frames: each its own base and tool, the shared objects and the other arms)."""
    parts = {arm: _criteria_columns(crit) for arm, crit in crits.items()}
    names = list(next(iter(parts.values())))
    columns = {"arm": np.concatenate([np.full(part["t"].size, arm, dtype=object) for arm, part in parts.items()])}
    columns.update({name: np.concatenate([part[name] for part in parts.values()]) for name in names})
    meta = {"schema": ARM_CRITERIA_SCHEMA, "arms": list(crits),
            "per_arm": {arm: _criteria_meta(crit) for arm, crit in crits.items()}, **provenance}
    return write_parquet(path, columns, meta)


def load_criteria(path: str | Path) -> Criteria:
    """Read what :func:`save_criteria` wrote (a multi-arm file is refused: :func:`load_arm_criteria`)."""
    cols, meta = read_parquet(path, " (run `lfdpipe criteria` first)")
    if meta.get("schema") == ARM_CRITERIA_SCHEMA:
        raise InputError(path, f"the criteria of several arms ({', '.join(meta.get('arms', []))}; {ARM_CRITERIA_SCHEMA}):"
                               " this stage reads one arm's (a pipeline of several arms runs up to `lfdpipe dominance`)")
    if meta.get("schema") != CRITERIA_SCHEMA:
        raise InputError(path, f"metadata schema is {meta.get('schema')!r}, expected {CRITERIA_SCHEMA!r}")
    return _criteria_from(cols, meta)


def load_arm_criteria(path: str | Path) -> dict[str, Criteria]:
    """Read what :func:`save_arm_criteria` wrote: per arm (in order) its :class:`Criteria`."""
    cols, meta = read_parquet(path, " (run `lfdpipe criteria` first)")
    if meta.get("schema") != ARM_CRITERIA_SCHEMA:
        raise InputError(path, f"metadata schema is {meta.get('schema')!r}, expected {ARM_CRITERIA_SCHEMA!r}"
                               " (the criteria of several arms)")
    arm_col = cols["arm"].astype(str)
    out = {}
    for arm in meta["arms"]:
        rows = arm_col == arm
        out[arm] = _criteria_from({k: v[rows] for k, v in cols.items() if k != "arm"}, meta["per_arm"][arm])
    return out


def _expand_runs(runs: Any, names: tuple[str, ...], n: int, where: str, source: str | Path) -> np.ndarray:
    """Per-sample label indices from ``[[first_sample, name], ...]`` (see ``segment.label_runs``)."""
    out = np.zeros(n, dtype=np.int64)
    if not isinstance(runs, list) or not runs or any(not isinstance(r, list) or len(r) != 2 for r in runs):
        raise InputError(source, f"{where}: expected a non-empty list of [first_sample, name] runs")
    starts = [r[0] for r in runs]
    if starts[0] != 0 or any(not isinstance(a, int) or not 0 <= a < n for a in starts) or starts != sorted(set(starts)):
        raise InputError(source, f"{where}: run starts must increase from 0 and stay below n_samples = {n}")
    for (a, name), b in zip(runs, [*starts[1:], n]):
        if name not in names:
            raise InputError(source, f"{where}: {name!r} is not one of {list(names)}")
        out[a:b] = names.index(name)
    return out


def segmentation_from_document(doc: Any, source: str | Path = "segments.json") -> Segmentation:
    """A schema-checked :class:`~lfdpipe.records.Segmentation` from a ``segments.json`` document.

    Every problem is an :class:`InputError` naming ``source`` and the field. Documents written
    before the per-sample labels were saved (no ``labels``) load with empty label arrays.
    """
    if not isinstance(doc, Mapping):
        raise InputError(source, "expected a JSON object")
    if doc.get("schema") not in SEGMENTS_SCHEMAS_READ:
        raise InputError(source, f"schema is {doc.get('schema')!r}, expected {SEGMENTS_SCHEMA!r}")
    frames = doc.get("frames")
    if not isinstance(frames, list) or not frames or not all(isinstance(f, str) for f in frames):
        raise InputError(source, "frames: expected a non-empty list of frame names")
    frames = tuple(frames)
    states_doc = doc.get("states")
    if not isinstance(states_doc, list) or not states_doc:
        raise InputError(source, "states: expected a non-empty list")
    states = []
    for k, st in enumerate(states_doc):
        try:
            state = State(index=int(st["index"]), start_index=int(st["start_index"]), end_index=int(st["end_index"]),
                          start=float(st["start"]), end=float(st["end"]), frame=str(st["frame"]),
                          variables={a: str(st["variables"][a]) for a in AXES},
                          lam={a: float(st["lambda"][a]) for a in AXES})
        except (KeyError, TypeError, ValueError) as exc:
            raise InputError(source, f"states[{k}]: missing or malformed field {exc}") from None
        if state.frame not in frames:
            raise InputError(source, f"states[{k}].frame: {state.frame!r} is not one of {list(frames)}")
        states.append(state)
    variables = tuple(doc.get("variables") or sorted({v for s in states for v in s.variables.values()}))
    demos = doc.get("demos")
    if not isinstance(demos, Mapping):
        raise InputError(source, "demos: expected an object of demo id → {boundaries_s: [...]}")
    bounds, sequences = {}, {}
    method = doc.get("method", "variance")
    if method not in SEGMENT_METHODS:
        raise InputError(source, f"method: expected one of {list(SEGMENT_METHODS)}, got {method!r}")
    n_labels = doc.get("n_labels", 0)
    if not isinstance(n_labels, int) or n_labels < 0:
        raise InputError(source, f"n_labels: expected a non-negative integer, got {n_labels!r}")
    for demo_id, entry in demos.items():
        values = entry.get("boundaries_s") if isinstance(entry, Mapping) else None
        if not isinstance(values, list) or not all(isinstance(b, (int, float)) for b in values):
            raise InputError(source, f"demos.{demo_id}.boundaries_s: expected a list of seconds")
        bounds[str(demo_id)] = tuple(float(b) for b in values)
        seq = entry.get("sequence")
        if seq is None:
            continue
        ok = (isinstance(seq, list) and seq and all(
            isinstance(r, list) and len(r) == 2 and isinstance(r[0], (int, float)) and isinstance(r[1], int)
            and 0 <= r[1] < max(n_labels, 1) for r in seq) and [r[0] for r in seq] == sorted({r[0] for r in seq}))
        if not ok:
            raise InputError(source, f"demos.{demo_id}.sequence: expected [[start_s, label], ...] with increasing "
                                     f"starts and labels in 0 … n_labels − 1 ({n_labels})")
        sequences[str(demo_id)] = tuple((float(s), int(lab)) for s, lab in seq)
    labels = doc.get("labels")
    if labels is None:
        frame_label, variable_label = np.zeros(0, dtype=np.int64), np.zeros((3, 0), dtype=np.int64)
    else:
        n = labels.get("n_samples") if isinstance(labels, Mapping) else None
        if not isinstance(n, int) or n <= 0:
            raise InputError(source, "labels.n_samples: expected a positive integer")
        frame_label = _expand_runs(labels.get("frame"), frames, n, "labels.frame", source)
        variable_label = np.stack([_expand_runs(labels.get(a), variables, n, f"labels.{a}", source) for a in AXES])
    options = (doc.get("provenance") or {}).get("options")
    return Segmentation(frames=frames, variables=variables, states=tuple(states), frame_label=frame_label,
                        variable_label=variable_label,
                        options=SegmentConfig.from_dict(options) if isinstance(options, Mapping) else SegmentConfig(),
                        demo_boundaries_s=bounds, method=method, demo_sequences=sequences, n_labels=n_labels)


def load_segments(path: str | Path) -> Segmentation:
    """Read and check a ``segments.json`` (see :func:`segmentation_from_document`); the segments of several
    arms are refused (:func:`load_arm_segments`)."""
    path = Path(path)
    if not path.exists():
        raise InputError(path, "file not found (run `lfdpipe segment` first)")
    doc = read_json(path)
    if isinstance(doc, Mapping) and doc.get("schema") == ARM_SEGMENTS_SCHEMA:
        raise InputError(path, f"the segments of several arms ({', '.join(doc.get('arms', []))}; {ARM_SEGMENTS_SCHEMA}):"
                               " this stage reads one arm's (a pipeline of several arms runs up to `lfdpipe dominance`)")
    return segmentation_from_document(doc, path)


def load_arm_segments(path: str | Path) -> dict[str, Segmentation]:
    """Read and check the ``segments.json`` of several arms (schema :data:`~lfdpipe.records.ARM_SEGMENTS_SCHEMA`:
    ``arms`` in order, ``per_arm.<arm>`` a single-arm document without its provenance, and the
    ``provenance``): per arm its :class:`Segmentation`."""
    path = Path(path)
    if not path.exists():
        raise InputError(path, "file not found (run `lfdpipe segment` first)")
    doc = read_json(path)
    if not isinstance(doc, Mapping) or doc.get("schema") != ARM_SEGMENTS_SCHEMA:
        found = doc.get("schema") if isinstance(doc, Mapping) else None
        raise InputError(path, f"schema is {found!r}, expected {ARM_SEGMENTS_SCHEMA!r} (the segments of several arms)")
    arms, per_arm = doc.get("arms"), doc.get("per_arm")
    if not isinstance(arms, list) or len(arms) < 2 or not isinstance(per_arm, Mapping) or set(per_arm) != set(arms):
        raise InputError(path, "arms / per_arm: expected the list of arms and one segments document per arm")
    return {arm: segmentation_from_document({**per_arm[arm], "provenance": doc.get("provenance")}, f"{path} [{arm}]")
            for arm in arms}


def provenance(cfg: Any, options: Mapping[str, Any], inputs: str | Path) -> dict[str, Any]:
    """What produced a stage artifact: lfdpipe version, pipeline file, the stage's options, its input.

    ``cfg`` is the :class:`~lfdpipe.config.PipelineConfig` the stage ran with (its ``path`` as given);
    the input is shown relative to the working directory when it lies below it (:func:`shown_path`).
    """
    from lfdpipe import __version__

    return {"lfdpipe_version": __version__, "pipeline": str(cfg.path), "options": dict(options),
            "input": shown_path(inputs)}


def shown_path(path) -> str:
    """``path`` relative to the working directory when it lies below it (reports read the same on every machine)."""
    path = Path(path)
    try:
        return str(path.resolve().relative_to(Path.cwd().resolve()))
    except ValueError:
        return str(path)
