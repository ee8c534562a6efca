"""bench.extraction_bench's per-stage section: the pipeline copy it runs, and the report table."""

from pathlib import Path

from bench.extraction_bench import STAGE_COMMANDS, stage_pipeline, stage_section
from lfdpipe.config import load_config

REPO = Path(__file__).resolve().parents[1]


def test_the_stage_pipeline_is_make_runs_without_replay_and_evaluations(tmp_path):
    raw = tmp_path / "recordings"
    path = stage_pipeline(tmp_path / "bench", REPO / "pipelines" / "grating.toml", raw)
    text = path.read_text()
    assert "[replay]" not in text and "[evaluate" not in text
    cfg = load_config(path)
    original = load_config(REPO / "pipelines" / "grating.toml", base_dir=REPO)
    assert cfg.pipeline.raw == raw and cfg.pipeline.work.is_relative_to(tmp_path / "bench")
    assert cfg.ingest == original.ingest and cfg.align == original.align and cfg.fit == original.fit
    assert cfg.replay.setups is None          # so the stage list ends at fit, as the bench runs it
    assert STAGE_COMMANDS == ("ingest", "align", "frames", "criteria", "segment", "fit")


def test_the_section_splits_each_stage_into_start_up_and_work():
    run = {"wall": 2.0, "cpu": 1.8, "others": 0.3}
    st = {"pipeline": "pipelines/grating.toml", "raw": "/data", "n_recordings": 18, "load_before": (1.0, 1.0, 1.0),
          "load_after": (1.5, 1.0, 1.0), "shell": [{"wall": 0.35}, {"wall": 0.3}],
          "stages": [{"command": "align", "cli": [run, dict(run, wall=2.5)],
                      "children": [{"calls_s": [1.9, 1.2], "calls_cpu_s": [1.7, 1.1]},
                                   {"calls_s": [2.0, 1.3], "calls_cpu_s": [1.6, 1.0]}],
                      "imports": [{"imports_s": 0.45}, {"imports_s": 0.4}]}],
          "backends": [{"backend": "dtaidistance", "runs": [{"import_s": 0.1, "first_s": 0.01, "second_s": 1e-4}]}]}
    text = stage_section(st)
    # wall 2.0 (fastest process), work 1.2 (fastest warm call), start-up 0.8; CPU 1.8 − 1.0
    # first call − warm 0.70, of which imports 0.40 (the fastest import process)
    assert "| `align` | 2.00 | 1.20 | **0.80** | 1.80 | 1.00 | **0.80** | 0.30 | 0.70 | 0.40 | 2.0 / 2.5 | 0.3 |" in text
    assert "| dtaidistance | 0.10 | 0.010 | 0.10 | **0.11** |" in text
