"""Shared test helpers: small pipeline files and signal generators written to tmp_path."""

from __future__ import annotations

import os
import textwrap
from pathlib import Path

import numpy as np
import pytest

from lfdpipe.config import load_config

# The workplace's shared/ folder sits beside the repository; LFDPIPE_SHARED points elsewhere.
SHARED = Path(os.environ.get("LFDPIPE_SHARED", Path(__file__).resolve().parents[2] / "shared"))
WIPING_DIR = SHARED / "datasets" / "wiping"


def write_pipeline(tmp_path: Path, ingest_toml: str, name: str = "task") -> Path:
    """A pipeline file in tmp_path with folders under tmp_path and the given [ingest] text."""
    text = textwrap.dedent(f"""
        [pipeline]
        name = "{name}"
        raw = "{tmp_path / 'raw'}"
        work = "{tmp_path / 'work'}"
        processed = "{tmp_path / 'processed'}"
        reports = "{tmp_path / 'reports'}"
    """) + textwrap.dedent(ingest_toml)
    path = tmp_path / "pipeline.toml"
    path.write_text(text)
    return path


def grating_pipeline(tmp_path: Path) -> Path:
    """A pipeline file in tmp_path with the [ingest] and [replay] sections of pipelines/grating.toml (not
    its make-run-sized [evaluate.*] ones: a test appends its own)."""
    repo = Path(__file__).resolve().parents[1]
    ingest = (repo / "pipelines" / "grating.toml").read_text().split("[ingest]", 1)[1].split("\n[evaluate", 1)[0]
    return write_pipeline(tmp_path, "[ingest]" + ingest.rstrip() + "\n", name="grating")


MCAP_INGEST = """
    [ingest]
    rate_hz = 100
    time_source = "header"
    max_gap_s = 0.5

    [ingest.ee]
    pose_topic = "/lwr/ee_pose"
    wrench_topic = "/lwr/ee_wrench"
    wrench_frame = "base"

    [ingest.objects.grater]
    topic = "/optitrack/grater"
    [ingest.objects.bowl]
    topic = "/tf"
    child_frame = "bowl"
"""


@pytest.fixture
def mcap_config(tmp_path):
    """Parsed pipeline config with the MCAP [ingest] section ``MCAP_INGEST`` (grater PoseStamped, bowl via /tf)."""
    return load_config(write_pipeline(tmp_path, MCAP_INGEST))


def rotation_about_z(angle: np.ndarray) -> np.ndarray:
    """Quaternions (w, x, y, z) of rotations by ``angle`` (rad, shape (n,)) about z."""
    return np.column_stack([np.cos(angle / 2), np.zeros_like(angle), np.zeros_like(angle),
                            np.sin(angle / 2)])


# ---------------------------------------------------------------------------
# Golden files (pytest-regressions semantics): a missing golden fails; --force-regen rewrites the
# golden and fails (review the diff, then rerun); --regen-all rewrites and passes. A mismatch
# leaves <name>.obtained.json beside the golden for review.

GOLDEN_DIR = Path(__file__).resolve().parent / "golden"


def pytest_addoption(parser):
    parser.addoption("--force-regen", action="store_true", help="rewrite golden files, then fail")
    parser.addoption("--regen-all", action="store_true", help="rewrite golden files and pass")


def compare_json(expected, obtained, tolerances, path="$", tol=1e-9):
    """First difference between two JSON values as a message, or None.

    ``tolerances`` maps a key name to the float tolerance of everything below that key: an
    absolute tolerance, or ``(atol, rtol)`` for ``|e − o| ≤ atol + rtol·|e|``; key ``"*"`` sets
    the default (else 1e-9); integers, strings, booleans and structure compare exactly.
    """
    if path == "$" and "*" in tolerances:
        tol = tolerances["*"]
    if isinstance(expected, dict) and isinstance(obtained, dict):
        if sorted(expected) != sorted(obtained):
            return f"{path}: keys {sorted(obtained)} != {sorted(expected)}"
        for k in expected:
            msg = compare_json(expected[k], obtained[k], tolerances, f"{path}.{k}", tolerances.get(k, tol))
            if msg:
                return msg
        return None
    if isinstance(expected, list) and isinstance(obtained, list):
        if len(expected) != len(obtained):
            return f"{path}: length {len(obtained)} != {len(expected)}"
        for i, (e, o) in enumerate(zip(expected, obtained)):
            msg = compare_json(e, o, tolerances, f"{path}[{i}]", tol)
            if msg:
                return msg
        return None
    if isinstance(expected, float) or isinstance(obtained, float):
        atol, rtol = tol if isinstance(tol, tuple) else (tol, 0.0)
        if isinstance(obtained, bool) or not isinstance(obtained, (int, float)) \
                or abs(float(expected) - float(obtained)) > atol + rtol * abs(float(expected)):
            return f"{path}: {obtained!r} != {expected!r} (tolerance {tol})"
        return None
    return None if expected == obtained else f"{path}: {obtained!r} != {expected!r}"


@pytest.fixture
def golden(request):
    """``golden(name, obtained_json_value, tolerances={key: abs_tol})`` against tests/golden/<name>.json."""
    import json

    def check(name: str, obtained, tolerances: dict | None = None) -> None:
        path = GOLDEN_DIR / f"{name}.json"
        text = json.dumps(obtained, indent=2, sort_keys=True) + "\n"
        regen_all, force = request.config.getoption("--regen-all"), request.config.getoption("--force-regen")
        if regen_all or force:
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(text)
            if force:
                pytest.fail(f"golden {path} rewritten (--force-regen): review the diff and rerun")
            return
        if not path.exists():
            path.with_suffix(".obtained.json").write_text(text)
            pytest.fail(f"golden {path} missing; wrote {path.with_suffix('.obtained.json')} "
                        "(rerun with --regen-all to accept it)")
        msg = compare_json(json.loads(path.read_text()), json.loads(text), tolerances or {})
        if msg:
            path.with_suffix(".obtained.json").write_text(text)
            pytest.fail(f"{path.name} differs at {msg}; obtained result in {path.with_suffix('.obtained.json').name}")

    return check


# ---------------------------------------------------------------------------
# Sweeps: a Dask cluster and helpers to compare a resumed sweep with an uninterrupted one


@pytest.fixture(scope="session")
def dask_scheduler():
    """The address of a ``distributed.LocalCluster`` of 2 single-threaded worker processes, made once per
    session (≈ 1–5 s) and closed at its end. Its workers import lfdpipe by module name, from this
    process's ``sys.path``."""
    import logging

    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0",
                                  silence_logs=logging.ERROR) as cluster:
        yield cluster.scheduler_address


def without_keys(doc, keys=("wall_s", "jobs", "reused")):
    """A JSON value with every ``keys`` entry removed at any depth (what differs between a resumed or
    cluster run and an uninterrupted local one: wall times, worker counts, reused results)."""
    if isinstance(doc, dict):
        return {k: without_keys(v, keys) for k, v in doc.items() if k not in keys}
    if isinstance(doc, list):
        return [without_keys(v, keys) for v in doc]
    return doc


def free_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listens on (at the time of the call)."""
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]
