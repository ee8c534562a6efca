"""The stage list (lfdpipe/stages.py) and the Make rules generated from it."""

from pathlib import Path

from typer.main import get_command

from lfdpipe.cli import app
from lfdpipe.config import load_config
from lfdpipe.stages import STAGES, code_files, make_rules

REPO = Path(__file__).resolve().parents[1]


def test_every_stage_is_a_command_of_the_cli():
    root = get_command(app)
    for stage in STAGES:
        group = root
        for word in stage.command.split():
            assert word in group.commands, stage.command
            group = group.commands[word]


def test_code_files_follow_imports_transitively_and_inside_functions():
    files = {p.relative_to(REPO).as_posix() for p in code_files("lfdpipe.align")}
    # align imports contact (its anchors) and frames; the hand-kept Makefile rule missed contact.py
    assert {"lfdpipe/align.py", "lfdpipe/contact.py", "lfdpipe/frames.py", "lfdpipe/config.py"} <= files
    assert not any(f.startswith("lfdpipe/sim/") for f in files)
    fit = {p.relative_to(REPO).as_posix() for p in code_files("lfdpipe.fit")}
    assert {"lfdpipe/models/cds.py", "lfdpipe/fsm/spec.py", "lfdpipe/contact.py"} <= fit


def test_make_rules_chain_every_stage_through_the_pipeline_folders():
    cfg = load_config(REPO / "pipelines" / "grating.toml")
    rules = make_rules(cfg.pipeline, "pipelines/grating.toml", REPO)
    targets = [line.split(":")[0] for line in rules.splitlines() if line and not line.startswith(("#", "\t", "STAGE"))]
    assert targets == [str(s.outputs(cfg.pipeline)[0].resolve().relative_to(REPO)) for s in STAGES]
    declared = next(line for line in rules.splitlines() if line.startswith("STAGE_TARGETS := "))
    assert declared.split(" := ")[1].split() == targets
    align = next(line for line in rules.splitlines() if line.startswith("data/interim/grating/alignment.parquet:"))
    assert "data/interim/grating/demos/ingest_report.json" in align and "lfdpipe/contact.py" in align
    fit_block = rules.split("data/processed/grating/fsm.json:")[1]
    assert "\t$(LFDPIPE) fit --config pipelines/grating.toml\n\t$(LFDPIPE) fsm validate $@" in fit_block
    assert "$(RAW_MARKER)" in rules.split("\n\n")[2]  # ingest waits for complete recordings
