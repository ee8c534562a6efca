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
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from lfdpipe.errors import InputError
from lfdpipe.records import DEMO_SCHEMA, Demo, DemoSet

METADATA_KEY = b"lfdpipe"


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (temp file in the same folder + rename)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def dumps_json(obj: Any) -> str:
    """Canonical JSON text: sorted keys, 2-space indent, trailing newline."""
    return json.dumps(obj, indent=2, sort_keys=True, allow_nan=False) + "\n"


def write_json(path: str | Path, obj: Any) -> Path:
    """Write ``obj`` as canonical JSON (see :func:`dumps_json`), atomically."""
    return atomic_write_bytes(path, dumps_json(obj).encode("utf-8"))


def read_json(path: str | Path) -> Any:
    """Read a JSON file; a missing or malformed file is an :class:`InputError`."""
    path = Path(path)
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError(path, "file not found") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise InputError(path, f"not valid JSON: {exc}") from None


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


def read_parquet(path: str | Path) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Read a Parquet table written by :func:`write_parquet`: (columns, metadata)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    path = Path(path)
    try:
        table = pq.read_table(path)
    except FileNotFoundError:
        raise InputError(path, "file not found") from None
    except (pa.ArrowInvalid, OSError) as exc:
        raise InputError(path, f"not a readable Parquet file: {exc}") from None
    raw = (table.schema.metadata or {}).get(METADATA_KEY)
    if raw is None:
        raise InputError(path, "no lfdpipe metadata in the Parquet schema (not written by lfdpipe?)")
    meta = json.loads(raw)
    cols = {name: table.column(name).to_numpy() for name in table.column_names}
    return cols, meta


def save_demo(path: str | Path, demo: Demo) -> Path:
    """Write one demo as ``<path>`` (Parquet, contract columns, metadata under ``lfdpipe``)."""
    meta = dict(demo.meta)
    meta["schema"] = DEMO_SCHEMA
    meta["demo_id"] = demo.demo_id
    meta["objects"] = list(demo.object_names)
    return write_parquet(path, demo.columns(), meta)


def load_demo(path: str | Path) -> Demo:
    """Read one demo written by :func:`save_demo`; contract violations name the file."""
    path = Path(path)
    cols, meta = read_parquet(path)
    if meta.get("schema") != DEMO_SCHEMA:
        raise InputError(path, f"metadata schema is {meta.get('schema')!r}, expected {DEMO_SCHEMA!r}")
    try:
        return Demo.from_columns(meta["demo_id"], cols, meta.get("objects", []), meta)
    except InputError as exc:
        raise InputError(path, exc.message) from None


def save_demoset(folder: str | Path, demos: DemoSet) -> list[Path]:
    """Write every demo as ``<folder>/<demo_id>.parquet``."""
    folder = Path(folder)
    return [save_demo(folder / f"{d.demo_id}.parquet", d) for d in demos]


def load_demoset(folder: str | Path) -> DemoSet:
    """Read every ``*.parquet`` demo in ``folder`` (sorted by demo id)."""
    folder = Path(folder)
    if not folder.is_dir():
        raise InputError(folder, "dataset folder not found (run `lfdpipe ingest` first)")
    paths = sorted(folder.glob("*.parquet"))
    if not paths:
        raise InputError(folder, "no *.parquet demonstrations in the dataset folder")
    return DemoSet(tuple(load_demo(p) for p in paths), source=str(folder))
