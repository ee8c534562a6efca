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
    """Parsed pipeline config with the issue's [ingest] section (grater PoseStamped, bowl via /tf)."""
    return load_config(write_pipeline(tmp_path, MCAP_INGEST))


def rotation_about_z(angle: np.ndarray) -> np.ndarray:
    """Quaternions (w, x, y, z) of rotations by ``angle`` (rad, shape (n,)) about z."""
    return np.column_stack([np.cos(angle / 2), np.zeros_like(angle), np.zeros_like(angle),
                            np.sin(angle / 2)])
