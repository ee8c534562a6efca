"""The lfdpipe command: batch ingest of mixed good and bad recordings, errors, exit codes."""

import json
import subprocess
import sys

import pytest
from typer.testing import CliRunner

from lfdpipe.cli import app

from conftest import MCAP_INGEST, write_pipeline
from ingest.mcap_fixtures import write_recording

LFDPIPE = [sys.executable, "-m", "lfdpipe.cli"]


@pytest.fixture
def batch(tmp_path):
    """raw/ with 2 good MCAPs (ROS 2 and JSON), one in a subfolder, and 4 bad recordings."""
    raw = tmp_path / "raw"
    (raw / "session2").mkdir(parents=True)
    write_recording(raw / "good_a.mcap")
    write_recording(raw / "session2" / "good_b.mcap", encoding="json")
    (raw / "empty.mcap").write_bytes(b"")
    write_recording(raw / "no_wrench.mcap", skip=("wrench",))
    data = write_recording(tmp_path / "full.mcap", duration=6.0, chunk_size=64 * 1024).read_bytes()
    (raw / "cut.mcap").write_bytes(data[: len(data) // 2])
    (raw / "notes.csv").write_text("a,b\n1,2\n")
    return write_pipeline(tmp_path, MCAP_INGEST)


def run(*args):
    return CliRunner().invoke(app, [str(a) for a in args])


def test_batch_writes_good_reports_bad_and_exits_nonzero(tmp_path, batch):
    result = run("ingest", "--config", batch, "--jobs", "2")
    assert result.exit_code == 1
    demos = tmp_path / "work" / "demos"
    assert sorted(p.name for p in demos.glob("*.parquet")) == ["good_a.parquet", "good_b.parquet"]
    errors = [line for line in result.stderr.splitlines() if line.startswith("Error: ")]
    assert len(errors) == 4
    assert any(str(tmp_path / "raw" / "empty.mcap") + ": empty file" in e for e in errors)
    assert any("no_wrench.mcap: topic '/lwr/ee_wrench' (ingest.ee.wrench_topic) not found" in e for e in errors)
    assert any("cut.mcap: truncated MCAP" in e and "--recover" in e for e in errors)
    assert any("notes.csv: missing column" in e for e in errors)
    assert "Traceback" not in result.output + result.stderr
    report = json.loads((demos / "ingest_report.json").read_text())
    assert report["summary"] == {"inputs": 6, "ok": 2, "partial": 0, "rejected": 4}
    by_id = {r["demo_id"]: r for r in report["inputs"]}
    assert by_id["good_a"]["status"] == "ok" and by_id["good_a"]["n_samples"] == 301
    assert by_id["good_b"]["format"] == "mcap/json"
    assert by_id["good_a"]["streams"]["ee_wrench"]["rate_hz"] == pytest.approx(1000, rel=1e-3)
    assert by_id["cut"]["status"] == "rejected" and "recoverable" in by_id["cut"]["reason"]
    assert not list(demos.glob(".*tmp"))  # no temporary files left behind


def test_keep_going_and_recover(tmp_path, batch):
    result = run("ingest", "--config", batch, "--keep-going", "--recover", "-j", "1")
    assert result.exit_code == 0
    report = json.loads((tmp_path / "work" / "demos" / "ingest_report.json").read_text())
    assert report["summary"]["partial"] == 1 and report["summary"]["rejected"] == 3
    cut = next(r for r in report["inputs"] if r["demo_id"] == "cut")
    assert cut["status"] == "partial" and cut["reason"].startswith("partial: recovered")


def test_exclude_patterns_and_explicit_out(tmp_path, batch):
    text = batch.read_text().replace("max_gap_s = 0.5",
                                     'max_gap_s = 0.5\nexclude = ["notes.csv", "empty*", "cut*", "no_*"]')
    batch.write_text(text)
    out = tmp_path / "elsewhere"
    result = run("ingest", tmp_path / "raw", "--config", batch, "--out", out)
    assert result.exit_code == 0, result.stderr
    assert sorted(p.name for p in out.glob("*.parquet")) == ["good_a.parquet", "good_b.parquet"]


def test_stale_demos_from_an_earlier_run_are_removed(tmp_path, batch):
    out = tmp_path / "work" / "demos"
    run("ingest", "--config", batch, "--keep-going")
    (tmp_path / "raw" / "good_a.mcap").unlink()
    run("ingest", "--config", batch, "--keep-going")
    assert sorted(p.name for p in out.glob("*.parquet")) == ["good_b.parquet"]
    assert json.loads((out / "ingest_report.json").read_text())["removed_stale"] == ["good_a.parquet"]


def test_demo_id_collision_names_both_files(tmp_path):
    cfg = write_pipeline(tmp_path, MCAP_INGEST)
    (tmp_path / "raw" / "x").mkdir(parents=True)
    write_recording(tmp_path / "raw" / "demo.mcap")
    write_recording(tmp_path / "raw" / "x" / "demo.mcap")
    result = run("ingest", "--config", cfg)
    assert result.exit_code == 1
    assert f"demo_id 'demo' collides with {tmp_path / 'raw' / 'x' / 'demo.mcap'}" in result.stderr


def test_inputs_are_never_modified(tmp_path, batch):
    before = {p: p.read_bytes() for p in (tmp_path / "raw").rglob("*") if p.is_file()}
    run("ingest", "--config", batch, "--keep-going")
    after = {p: p.read_bytes() for p in (tmp_path / "raw").rglob("*") if p.is_file()}
    assert before == after


@pytest.mark.parametrize("args, message", [
    (["ingest", "--config", "missing.toml"], "Error: missing.toml: pipeline file not found"),
    (["ingest", "nowhere", "--config", "{cfg}"], "Error: nowhere: no such file or folder"),
])
def test_user_errors_are_one_line_without_traceback(tmp_path, args, message):
    cfg = write_pipeline(tmp_path, MCAP_INGEST)
    result = run(*[a.format(cfg=cfg) for a in args])
    assert result.exit_code == 1
    assert result.stderr.strip() == message


def test_mcap_config_keys_checked_before_any_file(tmp_path):
    cfg = write_pipeline(tmp_path, "[ingest]\nrate_hz = 100\n")
    (tmp_path / "raw").mkdir()
    write_recording(tmp_path / "raw" / "a.mcap")
    result = run("ingest", "--config", cfg)
    assert result.exit_code == 1
    assert result.stderr.strip() == (f"Error: {cfg}: ingest.ee.pose_topic, ingest.ee.wrench_topic not set"
                                     " (needed for MCAP recordings); if the recordings have no force/torque"
                                     " sensor, declare them position-only with [ingest.ee] force = false")


def test_verbose_shows_traceback_and_quiet_silences_summary(tmp_path):
    cfg = write_pipeline(tmp_path, MCAP_INGEST)
    (tmp_path / "raw").mkdir()
    write_recording(tmp_path / "raw" / "a.mcap")
    verbose = subprocess.run([*LFDPIPE, "-v", "ingest", "nowhere", "--config", str(cfg)],
                             capture_output=True, text=True)
    assert verbose.returncode == 1 and "Traceback" in verbose.stderr
    assert verbose.stderr.strip().endswith("Error: nowhere: no such file or folder")
    quiet = subprocess.run([*LFDPIPE, "-q", "ingest", "--config", str(cfg)], capture_output=True, text=True)
    assert quiet.returncode == 0 and quiet.stderr == "" and quiet.stdout == ""


def test_summaries_go_to_stdout_and_errors_to_stderr(tmp_path):
    cfg = write_pipeline(tmp_path, MCAP_INGEST)
    (tmp_path / "raw").mkdir()
    write_recording(tmp_path / "raw" / "a.mcap")
    (tmp_path / "raw" / "notes.csv").write_text("a,b\n1,2\n")
    result = run("ingest", "--config", cfg, "--keep-going", "-j", "1")
    assert result.exit_code == 0
    assert result.stdout.startswith("ingested 1 of 2 recordings into ") and "1 rejected" in result.stdout
    assert "Error: " not in result.stdout
    assert [line for line in result.stderr.splitlines() if line.strip() and not line.startswith("WARNING ")] == [
        line for line in result.stderr.splitlines() if line.startswith("Error: ") and "notes.csv" in line]
    quiet = run("-q", "ingest", "--config", cfg, "--keep-going", "-j", "1")
    assert quiet.stdout == "" and "notes.csv: missing column" in quiet.stderr


def test_help_lists_stages_and_is_fast_to_import():
    result = run("--help")
    assert result.exit_code == 0 and "ingest" in result.output and "synthetic" in result.output
    # `lfdpipe --help` must not import the heavy stage dependencies.
    code = ("import sys, lfdpipe.cli; heavy = {'mcap', 'pandas', 'pyarrow', 'scipy', 'mujoco', 'sklearn'};"
            " print(sorted(heavy & set(sys.modules)))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
