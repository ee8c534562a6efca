"""``lfdpipe evaluate transport``: a spec violating eq. 10 is refused; a short evaluation writes its report."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from lfdpipe.cli import app

from conftest import write_pipeline

HAND_SPEC = Path(__file__).resolve().parents[1] / "fixtures" / "transport" / "hand_spec.json"


def _pipeline(tmp_path, extra=""):
    return write_pipeline(tmp_path, "[ingest]\nrate_hz = 100\n\n[evaluate.transport]\nn = 2\nduration_s = 6\n"
                          + extra, name="transport")


def test_a_run_with_an_impossible_gain_set_is_refused(tmp_path):
    doc = json.loads(HAND_SPEC.read_text())
    doc["vision"]["kp_y"] = 0.4  # eq. 10 wants K_p,y < 0
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(doc))
    result = CliRunner().invoke(app, ["evaluate", "transport", "--config", str(_pipeline(tmp_path)),
                                      "--spec", str(bad)])
    assert result.exit_code == 1
    lines = [ln for ln in result.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and "bad.json" in lines[0] and "violate eq. 10" in lines[0] and "K_p,y must be < 0" in lines[0]
    assert not (tmp_path / "reports" / "report.md").exists()


def test_missing_learned_spec_names_the_file(tmp_path):
    result = CliRunner().invoke(app, ["evaluate", "transport", "--config", str(_pipeline(tmp_path))])
    assert result.exit_code == 1 and "transport.json" in result.output and "not found" in result.output


@pytest.mark.slow
def test_short_evaluation_writes_the_report(tmp_path):
    cfg = _pipeline(tmp_path)
    result = CliRunner().invoke(app, ["evaluate", "transport", "--config", str(cfg), "--spec", str(HAND_SPEC)])
    assert result.exit_code == 0, result.output
    reports = tmp_path / "reports"
    csv = (reports / "runs.csv").read_text().splitlines()
    assert len(csv) == 1 + 2 * 5
    summary = json.loads((reports / "summary.json").read_text())["summary"]
    assert set(summary) == {"vision_haptics", "passive_follower", "vision_only", "equal", "equal_compliant"}
    assert summary["vision_only"]["partner_mean_n"]["mean"] > summary["vision_haptics"]["partner_mean_n"]["mean"]
    for name in ("fig7_ball_path.png", "fig8_vision_dofs.png", "fig9_wrench.png"):
        assert (reports / "figures" / name).stat().st_size > 10_000
    text = (reports / "report.md").read_text()
    assert "| vision + haptics (the paper's) |" in text and str(tmp_path) not in text.replace(str(cfg), "")


def test_the_demonstrations_seed_is_refused(tmp_path):
    cfg = write_pipeline(tmp_path, "[source]\ngenerator = \"simulate\"\nseed = 5\n\n[ingest]\nrate_hz = 100\n\n"
                                   "[evaluate.transport]\nseed = 5\n", name="transport")
    result = CliRunner().invoke(app, ["evaluate", "transport", "--config", str(cfg), "--spec", str(HAND_SPEC)])
    assert result.exit_code == 1 and "is the demonstrations' [source] seed" in result.output
