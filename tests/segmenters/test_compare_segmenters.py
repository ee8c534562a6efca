"""``lfdpipe evaluate segmenters``: every method on one pipeline's demos in one table, a failure kept as a row."""

from pathlib import Path

import pytest
from typer.testing import CliRunner

from lfdpipe.cli import app

from conftest import WIPING_DIR

pytestmark = pytest.mark.skipif(not WIPING_DIR.is_dir(), reason=f"real wiping recordings not found at {WIPING_DIR}")
REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def wiping(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("wiping")
    pipeline = tmp / "wiping.toml"
    pipeline.write_text(f'[pipeline]\nextends = "{REPO / "pipelines" / "wiping.toml"}"\nwork = "{tmp / "w"}"\n'
                        f'processed = "{tmp / "p"}"\nreports = "{tmp / "r"}"\n')
    result = CliRunner().invoke(app, ["--quiet", "run", str(pipeline), "--until", "criteria"])
    assert result.exit_code == 0, result.output
    return pipeline, tmp


def test_the_table_holds_every_method_with_scores_and_a_failure_as_its_error(wiping, monkeypatch):
    from lfdpipe.segmenters import hmm

    pipeline, tmp = wiping

    def broken(series, **kwargs):
        raise ValueError("the Gaussian HMM failed on every restart")

    monkeypatch.setattr(hmm, "fit_labels", broken)
    result = CliRunner().invoke(app, ["evaluate", "segmenters", "--config", str(pipeline),
                                      "--methods", "variance,hmm,changepoint"])
    assert result.exit_code == 0, result.output
    text = (tmp / "r" / "segmenters.md").read_text()
    rows = {line.split(" | ")[0].strip("| "): line for line in text.splitlines() if line.startswith("| ")}
    assert set(rows) >= {"variance", "hmm", "changepoint"}
    assert "ValueError: the Gaussian HMM failed on every restart" in rows["hmm"]
    csv = (tmp / "r" / "segmenters.csv").read_text().splitlines()
    header = csv[0].split(",")
    for line in csv[1:]:
        cells = dict(zip(header, line.split(",")))
        if cells["method"] != "hmm":
            for key in ("precision", "recall", "f_measure", "v_measure", "clustering_f"):
                assert 0.0 <= float(cells[key]) <= 1.0
            assert int(cells["labels"]) >= 2 and int(cells["states"]) >= 1


def test_an_unknown_method_is_a_one_line_error(wiping):
    pipeline, _ = wiping
    result = CliRunner().invoke(app, ["evaluate", "segmenters", "--config", str(pipeline), "--methods", "kmeans"])
    assert result.exit_code != 0 and "--methods: expected some of variance, bphmm, hmm, changepoint" in result.output

