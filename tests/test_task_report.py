"""The pipeline's replay stage summary and the task report (``lfdpipe report``)."""

import json
from pathlib import Path

from lfdpipe.config import load_config
from lfdpipe.replay.run import replay_summary
from lfdpipe.report.task_report import build_report, run_report
from lfdpipe.stages import stages_of

from conftest import MCAP_INGEST, grating_pipeline, write_pipeline


def _report(successful, n, grams, shift=0.05, timed_out=False):
    states = [{"index": 0, "name": "reach", "exit": "attractor"},
              {"index": 2, "name": "reach", "exit": "timeout" if timed_out else "attractor"}]
    return {"vegetable": {"type": "carrot", "length_before_m": 0.15}, "tcp": {"shift_m": [0.0, 0.0, shift]},
            "outcome": "completed", "reason": "the last state exited by its condition", "states": states,
            "successful_passes": successful, "n_passes": n, "grated_g": grams}


def test_the_replay_summary_has_a_row_per_run_and_the_spread_over_runs(tmp_path):
    results = [(str(tmp_path / "seed007_setup000_amp.json"), _report(4, 4, 3.0)),
               (str(tmp_path / "seed007_setup001_amp.json"), _report(2, 4, 5.0, shift=-0.02, timed_out=True))]
    text = replay_summary(results, tmp_path / "fsm.json", 7, "0-1")
    assert "| seed007_setup000 | carrot | 0.150 | +5.0 | completed: the last state exited by its condition | – | 4 / 4 | 3.00 |" in text
    assert "| seed007_setup001 | carrot | 0.150 | -2.0 |" in text and "| reach (ψ3) | 2 / 4 | 5.00 |" in text
    assert "Successful passes per run 3.00 ± 1.41 (6 of 8 passes); grated per run 4.00 ± 1.41 g" in text
    assert "wall" not in text and "real_time" not in text  # the same runs, the same bytes


def test_only_a_pipeline_with_replay_setups_has_the_replay_stage(tmp_path):
    (tmp_path / "g").mkdir()
    grating = load_config(grating_pipeline(tmp_path / "g"))
    other = load_config(write_pipeline(tmp_path, MCAP_INGEST))
    assert "replay" in [s.command for s in stages_of(grating)]
    assert "replay" not in [s.command for s in stages_of(other)] and "report" in [s.command for s in stages_of(other)]


def test_the_report_says_what_has_not_run_and_includes_what_has(tmp_path):
    cfg = load_config(grating_pipeline(tmp_path))
    text = build_report(cfg)
    assert text.startswith("# grating: the report of a pipeline run")
    for missing in ("No recordings have been ingested yet", "No spec yet (`lfdpipe fit`)",
                    "Not run (`lfdpipe evaluate table2`)", "Not run (`lfdpipe evaluate generalization`)"):
        assert missing in text
    reports = cfg.pipeline.reports
    reports.mkdir(parents=True)
    (reports / "table2.md").write_text("# Table II\n\n## Per mode\n\n| mode | SP_ratio |\n|---|---|\n| amp | 90 % |\n")
    out = run_report(cfg)
    assert out == reports / "report.md"
    text = out.read_text()
    assert "## Table II: the paper's protocol\n\n### Per mode\n\n| mode | SP_ratio |" in text
    assert "# Table II\n" not in text and str(Path.cwd()) not in text


def test_the_report_shows_the_full_protocols_summaries_and_marks_them_stale_for_another_spec(tmp_path):
    from lfdpipe.fsm.spec import behaviour_sha256

    cfg = load_config(grating_pipeline(tmp_path))
    reports = cfg.pipeline.reports
    assert "`make evaluate-full` runs Table II with 3 repeats" in build_report(cfg)  # not run: says how
    cfg.pipeline.fsm.parent.mkdir(parents=True)
    cfg.pipeline.fsm.write_bytes((Path(__file__).parent / "fixtures" / "fsm_grating_mujoco_seed0.json").read_bytes())
    sha = behaviour_sha256(json.loads(cfg.pipeline.fsm.read_text()))[:16]
    (reports / "full").mkdir(parents=True)
    (reports / "full" / "table2.md").write_text(
        f"# Table II\n\nspec (behaviour sha256 `{sha}`).\n\n## Per mode\n\n| amp | 100 % |\n\n![SP](figures/table2.png) "
        "[docs](https://example.org/x.md)\n\n## Table II, repeat 1\n\n| R1 |\n")
    (reports / "full" / "generalization.md").write_text(
        "# Generalisation\n\nspec (behaviour sha256 `0123456789abcdef…`).\n\n## Results\n\n| amp | 49 / 50 |\n\n"
        "## Layouts\n\n| every layout |\n")
    text = build_report(cfg)
    full = text.split("## The full protocol\n", 1)[1]
    table2, general = full.split("### Generalisation and ablations", 1)
    assert "### Table II ([full/table2.md](full/table2.md))" in table2 and "#### Per mode\n\n| amp | 100 % |" in table2
    assert "| R1 |" not in table2 and "Stale" not in table2  # the summary only; made with this spec
    assert "![SP](full/figures/table2.png) [docs](https://example.org/x.md)" in table2  # links from report.md
    assert "#### Results\n\n| amp | 49 / 50 |" in general and "| every layout |" not in general
    assert "**Stale**: made with another spec than the current" in general and f"`{sha}`" in general
