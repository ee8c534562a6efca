"""docs/cli.md is the commands' own --help (regenerate: python -m lfdpipe.clidoc > docs/cli.md)."""

from pathlib import Path

from lfdpipe.clidoc import render_cli_reference

DOC = Path(__file__).resolve().parents[1] / "docs" / "cli.md"


def test_cli_reference_is_current():
    assert DOC.read_text() == render_cli_reference(), (
        "docs/cli.md is out of date: run `python -m lfdpipe.clidoc > docs/cli.md`")


def test_every_stage_is_documented():
    text = DOC.read_text()
    for cmd in ("ingest", "align", "frames", "criteria", "segment", "figures", "evaluate segmentation",
                "simulate demos", "simulate render", "simulate scenario", "replay", "synthetic demos"):
        assert f"## `lfdpipe {cmd}`" in text
