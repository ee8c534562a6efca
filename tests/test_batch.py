"""``lfdpipe batch`` (lfdpipe/batch.py) on a 2-worker LocalCluster, and pipeline files that extend another."""

import csv
import functools
import textwrap
from pathlib import Path

import pytest
from typer.testing import CliRunner

from lfdpipe.batch import folder_pipeline, folders
from lfdpipe.cli import app
from lfdpipe.config import load_config
from lfdpipe.errors import ConfigError

REPO = Path(__file__).resolve().parents[1]
UNTIL = ["--until", "evaluate segmentation"]


def _pipeline(tmp: Path) -> Path:
    path = tmp / "batch.toml"
    path.write_text(textwrap.dedent(f"""
        [pipeline]
        extends = "{REPO / 'pipelines' / 'grating_kinematic.toml'}"
        raw = "{tmp / 'unused'}"
        work = "{tmp / 'work'}"
        processed = "{tmp / 'processed'}"
        reports = "{tmp / 'reports'}"
    """))
    return path


def _root(tmp: Path, n_good: int) -> Path:
    from lfdpipe.synthetic import GRATING_TASK, generate

    root = tmp / "sessions"
    cfg = load_config(REPO / "pipelines" / "grating_kinematic.toml")
    for i in range(n_good):
        generate(GRATING_TASK, cfg.ingest, n=2, seed=20 + i, out_dir=root / f"s{i}")
    (root / "s_corrupt").mkdir()
    (root / "s_corrupt" / "demo_00.mcap").write_bytes(b"not an MCAP file")
    (root / ".hidden").mkdir()
    return root


@pytest.fixture(scope="module")
def batch(tmp_path_factory):
    """The issue's case on the cluster path: 5 folders (one of corrupt recordings), 2 local workers.
    Slow: each fresh worker process pays the imports and tslearn's compilation once."""
    tmp = tmp_path_factory.mktemp("batch")
    root = _root(tmp, 4)
    path = _pipeline(tmp)
    first = CliRunner().invoke(app, ["batch", str(path), str(root), "--workers", "2", *UNTIL])
    return tmp, root, path, first


def test_in_this_process_a_failing_folder_never_stops_the_others_and_done_ones_are_skipped(tmp_path):
    from lfdpipe.batch import run_batch, write_summary
    from lfdpipe.cli import batch_task

    root = _root(tmp_path, 2)
    path = _pipeline(tmp_path)
    cfg = load_config(path)
    task = functools.partial(batch_task, until="segment")
    seen = []
    results = run_batch(cfg, path, root, task, None, on_result=seen.append)
    assert [(r.folder, r.status, r.stages_run, r.states) for r in results] == [
        ("s0", "done", 5, 3), ("s1", "done", 5, 3), ("s_corrupt", "failed", 0, None)]
    assert results[2].error.startswith("ingest: Error: ") and "demo_00.mcap" in results[2].error
    assert sorted(r.folder for r in seen) == ["s0", "s1", "s_corrupt"]
    again = run_batch(cfg, path, root, task, None)
    assert [r.status for r in again] == ["up to date", "up to date", "failed"]
    md, csv_path = write_summary(again, path, root)
    assert md == root.parent / "sessions_summary.md" and csv_path.read_text().startswith(
        "folder,status,stages_run,states,boundary_f,seconds,error\ns0,up to date,0,3,")


def _rows(root: Path) -> dict[str, dict]:
    with open(root.parent / f"{root.name}_summary.csv", newline="") as f:
        return {row["folder"]: row for row in csv.DictReader(f)}


@pytest.mark.slow
def test_four_results_and_one_clear_failure_in_the_summary(batch):
    tmp, root, path, first = batch
    assert first.exit_code == 1, first.output  # a failed folder: non-zero, the others' results kept
    assert "4 of 5 folder(s) succeeded, 1 failed" in first.stdout and "Traceback" not in first.output
    rows = _rows(root)
    assert list(rows) == ["s0", "s1", "s2", "s3", "s_corrupt"]  # folder order; the hidden one left out
    for name in ("s0", "s1", "s2", "s3"):
        r = rows[name]
        assert r["status"] == "done" and int(r["stages_run"]) == 6 and r["error"] == ""
        assert int(r["states"]) == 3 and 0.0 <= float(r["boundary_f"]) <= 1.0
        assert (tmp / "work" / name / "segments.json").exists() and (tmp / "reports" / name / "segmentation.md").exists()
    bad = rows["s_corrupt"]
    assert bad["status"] == "failed" and bad["states"] == "" and bad["error"].startswith("ingest: Error: ")
    assert "s_corrupt/demo_00.mcap" in bad["error"] and "\n" not in bad["error"]
    md = (root.parent / "sessions_summary.md").read_text()
    assert "| s_corrupt | failed | 0 | – | – |" in md and "5 folder(s): 4 succeeded" in md


@pytest.mark.slow
def test_a_second_run_skips_the_folders_already_done(batch):
    tmp, root, path, _ = batch
    again = CliRunner().invoke(app, ["-q", "batch", str(path), str(root), "--workers", "2", *UNTIL])
    assert again.exit_code == 1
    rows = _rows(root)
    assert [rows[f"s{i}"]["status"] for i in range(4)] == ["up to date"] * 4
    assert all(rows[f"s{i}"]["stages_run"] == "0" for i in range(4)) and rows["s_corrupt"]["status"] == "failed"
    assert again.stdout.strip() == ""  # -q: nothing but errors


@pytest.mark.slow
def test_each_folder_runs_a_pipeline_that_extends_the_batch_pipeline(batch, tmp_path):
    tmp, root, path, _ = batch
    cfg = load_config(tmp / "work" / "s0" / "pipeline.toml")
    assert cfg.pipeline.raw == (root / "s0").resolve() and cfg.pipeline.work == (tmp / "work" / "s0").resolve()
    assert cfg.pipeline.reports == (tmp / "reports" / "s0").resolve() and cfg.pipeline.name == "grating_kinematic"
    assert cfg.ingest == load_config(path).ingest and cfg.source.generator == "synthetic"
    assert [p.name for p in folders(root)] == ["s0", "s1", "s2", "s3", "s_corrupt"]
    again = folder_pipeline(load_config(path), path, root / "s0")
    assert again.read_bytes() == (tmp / "work" / "s0" / "pipeline.toml").read_bytes()  # the same file each run


def test_bad_batch_arguments_are_one_line_errors(tmp_path):
    path = _pipeline(tmp_path)
    for args, expected in ((["batch", str(path), str(tmp_path / "nowhere")], "not a folder"),
                           (["batch", str(path), str(tmp_path)], "no subfolders"),
                           (["batch", str(path), str(tmp_path), "--until", "segmnt"], "--until: unknown stage")):
        if "no subfolders" in expected:
            (tmp_path / "empty_root").mkdir(exist_ok=True)
            args[2] = str(tmp_path / "empty_root")
        result = CliRunner().invoke(app, args)
        assert result.exit_code == 1 and expected in result.stderr, (args, result.output)
        assert len(result.stderr.strip().splitlines()) == 1


def test_a_bad_scheduler_address_is_a_one_line_error(tmp_path):
    root = tmp_path / "root"
    (root / "a").mkdir(parents=True)
    result = CliRunner().invoke(app, ["batch", str(_pipeline(tmp_path)), str(root), "--scheduler",
                                      "tcp://127.0.0.1:9"])
    assert result.exit_code == 1 and "--scheduler tcp://127.0.0.1:9: no Dask scheduler answered" in result.stderr
    assert "Traceback" not in result.output and len(result.stderr.strip().splitlines()) == 1


def test_a_pipeline_file_extends_another_key_by_key(tmp_path):
    base = tmp_path / "base.toml"
    base.write_text(textwrap.dedent("""
        [pipeline]
        name = "base"
        raw = "r"
        work = "w"
        processed = "p"
        reports = "rep"
        [ingest]
        rate_hz = 50
        [segment]
        join_handovers = false
    """))
    (tmp_path / "sub").mkdir()
    over = tmp_path / "sub" / "over.toml"
    over.write_text('[pipeline]\nextends = "../base.toml"\nname = "over"\n[ingest]\nmax_gap_s = 0.2\n')
    cfg = load_config(over, base_dir=tmp_path)
    assert (cfg.pipeline.name, cfg.pipeline.raw, cfg.ingest.rate_hz, cfg.ingest.max_gap_s) == (
        "over", tmp_path / "r", 50, 0.2)
    assert cfg.segment.join_handovers is False
    loop = tmp_path / "loop.toml"
    loop.write_text('[pipeline]\nextends = "loop2.toml"\n')
    (tmp_path / "loop2.toml").write_text('[pipeline]\nextends = "loop.toml"\n')
    with pytest.raises(ConfigError, match="extends itself"):
        load_config(loop)
    missing = tmp_path / "missing.toml"
    missing.write_text('[pipeline]\nextends = "nope.toml"\n')
    with pytest.raises(ConfigError, match=r"missing\.toml: pipeline\.extends: the base pipeline file .*nope\.toml not found"):
        load_config(missing)


def test_the_folders_with_the_most_recording_bytes_start_first(tmp_path):
    from lfdpipe.batch import folders, largest_first, recording_bytes

    for name, sizes in (("a", [10]), ("b", [300, 5]), ("c", [100]), ("d", [100])):
        (tmp_path / name / "sub").mkdir(parents=True)
        for i, size in enumerate(sizes):
            (tmp_path / name / "sub" / f"demo_{i}.mcap").write_bytes(b"x" * size)
    subs = folders(tmp_path)
    assert [recording_bytes(s) for s in subs] == [10, 305, 100, 100]
    assert largest_first(subs) == [1, 2, 3, 0]  # b, then c and d (a tie: folder order), then a
