"""docs/pipeline-files.md is generated from the config's field metadata
(regenerate: python -m lfdpipe.configdoc > docs/pipeline-files.md, or make docs)."""

from pathlib import Path

from lfdpipe import config
from lfdpipe.configdoc import render_pipeline_reference

DOC = Path(__file__).resolve().parents[1] / "docs" / "pipeline-files.md"


def test_pipeline_reference_is_current():
    assert DOC.read_text() == render_pipeline_reference(), (
        "docs/pipeline-files.md is out of date: run `python -m lfdpipe.configdoc > docs/pipeline-files.md`")


def test_every_section_and_key_is_documented():
    text = DOC.read_text()
    for name in config.KNOWN_SECTIONS:
        assert f"## `[{name}]`" in text
    for sub in ("ingest.ee", "ingest.arms.<name>", "ingest.objects.<name>", "ingest.csv", "evaluate.table2", "evaluate.generalization",
                "evaluate.bimanual", "grasp.demo", "bulb.demo", "evaluate.transport"):
        assert f"### `[{sub}]`" in text
    for cls in (*config.SECTIONS.values(), config.EeConfig, config.ObjectConfig, config.CsvConfig,
                config.Table2Config, config.GeneralizationConfig, config.BimanualConfig, config.GraspDemoConfig,
                config.BulbDemoConfig, config.TransportEvalConfig):
        for f in config.keys(cls):
            if f.name not in ("ee", "arms", "objects", "csv", "columns", "table2", "generalization", "bimanual", "transport",
                              "bphmm", "hmm", "changepoint", "demo"):  # tables of their own
                assert f"| `{f.name}` |" in text, f"{cls.__name__}.{f.name} has no row"
    assert "| `[ingest.csv.columns]` |" in text


def test_the_scenario_file_example_parses():
    """The example of *Replay scenario files* is a valid scenario file."""
    from lfdpipe.replay.scenario import parse_scenario

    text = DOC.read_text().split("## Replay scenario files", 1)[1]
    example = text.split("```toml\n", 1)[1].split("```", 1)[0]
    run = parse_scenario(example, "example.toml")
    assert run.scenario.vegetable == "zucchini" and len(run.dropouts) == 1
