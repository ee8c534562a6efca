"""The extraction stages chained through the pipeline folders, and their artifacts' round trips."""

import json

import numpy as np
import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from lfdpipe.cli import app
from lfdpipe.config import load_config
from lfdpipe.io import load_alignment, load_criteria
from lfdpipe.synthetic import GRATING_TASK, generate

from conftest import grating_pipeline, write_pipeline


@pytest.fixture(scope="module")
def chained(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("chain")
    path = grating_pipeline(tmp)
    cfg = load_config(path)
    generate(GRATING_TASK, cfg.ingest, n=6, seed=2, out_dir=cfg.pipeline.raw)
    runner = CliRunner()
    for args in (["ingest"], ["align"], ["frames"], ["criteria"], ["segment"], ["evaluate", "segmentation"],
                 ["figures"]):
        result = runner.invoke(app, ["-q", *args, "--config", str(path)])
        assert result.exit_code == 0, (args, result.stderr)
        assert result.stdout == "", args            # -q: no summaries
    return cfg


def test_stage_summaries_go_to_stdout(chained):
    result = CliRunner().invoke(app, ["segment", "--config", str(chained.path)])
    assert result.exit_code == 0, result.stderr
    lines = result.stdout.splitlines()
    assert [line.split(":")[0] for line in lines[:3]] == ["state 0", "state 1", "state 2"]
    assert lines[-1] == f"→ {chained.pipeline.segments}" and result.stderr == ""


def test_quiet_silences_third_party_warnings_and_verbose_shows_them(chained, tmp_path):
    """tslearn warns "h5py not installed" (Python warnings) when its barycenters are imported
    (reference = "dba"); the warnings go through logging, so -q silences them."""
    import subprocess
    import sys

    path = tmp_path / "dba.toml"
    path.write_text(chained.path.read_text() + '\n[align]\nreference = "dba"\ndba_iterations = 1\n')
    out = tmp_path / "aligned"
    cmd = [sys.executable, "-m", "lfdpipe.cli"]
    quiet = subprocess.run([*cmd, "-q", "align", "--config", str(path), "--out", str(out)],
                           capture_output=True, text=True)
    assert quiet.returncode == 0, quiet.stderr
    assert "h5py" not in quiet.stderr and quiet.stdout == ""
    loud = subprocess.run([*cmd, "-v", "align", "--config", str(path), "--out", str(out)],
                          capture_output=True, text=True)
    assert loud.returncode == 0, loud.stderr
    import importlib.util

    if importlib.util.find_spec("h5py") is None:   # tslearn warns only without h5py
        h5py = [line for line in loud.stderr.splitlines() if "h5py not installed" in line]
        assert h5py and h5py[0].startswith("WARNING py.warnings:")
    assert loud.stdout.startswith("aligned 6 demonstrations onto ")


def test_segments_json_has_the_documented_shape(chained):
    doc = json.loads(chained.pipeline.segments.read_text())
    assert doc["schema"] == "lfdpipe.segments/2" and doc["frames"] == ["base", "grater", "bowl"]
    assert [s["frame"] for s in doc["states"]] == ["grater", "grater", "bowl"]
    assert doc["states"][1]["variables"] == {"x": "position", "y": "position", "z": "force"}
    assert set(doc["states"][0]["lambda"]) == {"x", "y", "z"}
    assert len(doc["demos"]) == 6
    for demo in doc["demos"].values():
        assert len(demo["boundaries_s"]) == 2 and demo["boundaries_s"][0] < demo["boundaries_s"][1]


def test_segments_json_loads_as_the_segmentation_the_stage_computed(chained):
    from lfdpipe.io import load_segments
    from lfdpipe.segment import demo_boundaries, segment

    saved = load_segments(chained.pipeline.segments)
    alignment = load_alignment(chained.pipeline.aligned, chained.pipeline.alignment_table)
    again = segment(load_criteria(chained.pipeline.criteria_table), chained.segment, alignment)
    assert saved.states == again.states and saved.options == again.options
    np.testing.assert_array_equal(saved.frame_label, again.frame_label)
    np.testing.assert_array_equal(saved.variable_label, again.variable_label)
    bounds = demo_boundaries(again, alignment)
    assert {d: list(b) for d, b in saved.demo_boundaries_s.items()} == \
        {d: [round(x, 6) for x in b] for d, b in bounds.items()}


def test_figures_draw_the_saved_segmentation_not_a_new_one(chained, tmp_path):
    """figures reads segments.json: without it there is nothing to draw (it used to re-run segment)."""
    import shutil

    path = grating_pipeline(tmp_path)
    cfg = load_config(path)
    shutil.copytree(chained.pipeline.work, cfg.pipeline.work, dirs_exist_ok=True)
    (cfg.pipeline.work / "segments.json").unlink()
    result = CliRunner().invoke(app, ["figures", "--config", str(path)])
    assert result.exit_code == 1 and result.stderr.strip().endswith(
        "segments.json: file not found (run `lfdpipe segment` first)")


def test_alignment_and_criteria_round_trip(chained):
    al = load_alignment(chained.pipeline.aligned, chained.pipeline.alignment_table)
    assert len(al.index_maps) == 6 and all(m.size == al.n_steps for m in al.index_maps.values())
    table = pq.read_table(chained.pipeline.alignment_table)
    assert table.column_names == ["demo_id", "aligned_index", "t", "demo_index", "demo_time_s"]
    crit = load_criteria(chained.pipeline.criteria_table)
    assert crit.criterion.shape == (3, 2, 3, al.n_steps)
    from lfdpipe.criteria import compute_criteria
    again = compute_criteria(al.aligned, chained.criteria)
    np.testing.assert_allclose(crit.criterion, again.criterion, atol=1e-12)
    np.testing.assert_array_equal(crit.force_eligible, again.force_eligible)


def test_reports_and_figures_written(chained):
    md = (chained.pipeline.reports / "segmentation.md").read_text()
    assert "| pooled |" in md
    csv = (chained.pipeline.reports / "segmentation.csv").read_text().splitlines()
    assert csv[0].startswith("demo,n_true,n_detected,hits,precision")
    for name in ("aligned_frames.png", "criteria.png", "decisions.png"):
        assert (chained.pipeline.figures / name).stat().st_size > 10_000


def test_missing_upstream_artifact_is_a_clear_error(tmp_path):
    path = write_pipeline(tmp_path, "")
    result = CliRunner().invoke(app, ["segment", "--config", str(path)])
    assert result.exit_code == 1
    assert result.stderr.strip().endswith("criteria.parquet: file not found (run `lfdpipe criteria` first)")
