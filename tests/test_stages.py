"""The stage list (lfdpipe/stages.py) and the Make rules generated from it."""

from pathlib import Path

from typer.main import get_command

from lfdpipe.cli import app
from lfdpipe.config import load_config
from lfdpipe.stages import HAND_STAGES, STAGES, code_files, stages_of

REPO = Path(__file__).resolve().parents[1]


def test_every_stage_is_a_command_of_the_cli():
    root = get_command(app)
    for stage in STAGES:
        group = root
        for word in stage.command.split():
            assert word in group.commands, stage.command
            group = group.commands[word]


def test_every_stage_has_an_entry_point_taking_the_pipeline_config_first():
    import inspect

    from lfdpipe.stages import entry_point

    for stage in STAGES:
        fn = entry_point(stage)
        assert list(inspect.signature(fn).parameters)[0] == "cfg", stage.command
        assert stage.run.split(":")[0] in stage.modules  # its module is a root of the stage's code


def test_code_files_follow_imports_transitively_and_inside_functions():
    files = {p.relative_to(REPO).as_posix() for p in code_files("lfdpipe.align")}
    # align imports contact (its anchors) and frames; the hand-kept Makefile rule missed contact.py
    assert {"lfdpipe/align.py", "lfdpipe/contact.py", "lfdpipe/frames.py", "lfdpipe/config.py"} <= files
    assert not any(f.startswith("lfdpipe/sim/") for f in files)
    fit = {p.relative_to(REPO).as_posix() for p in code_files("lfdpipe.fit")}
    assert {"lfdpipe/models/cds.py", "lfdpipe/fsm/spec.py", "lfdpipe/contact.py"} <= fit


def test_every_input_is_an_earlier_stages_output_or_the_recordings():
    """The declared graph is closed: a stage reads the raw folder, what a stage before it writes, or
    the full protocol's reports (``make evaluate-full``, optional: an absent input is a state)."""
    for name in ("grating.toml", "grating_kinematic.toml", "wiping.toml", "stirring.toml", "grasp.toml",
                 "transport.toml"):
        cfg = load_config(REPO / "pipelines" / name)
        produced: set = set()
        ours = {p for s in stages_of(cfg) for p in s.outputs(cfg.pipeline)}
        for stage in stages_of(cfg):
            for p in stage.inputs(cfg.pipeline):
                # the report shows what there is (the full protocol's reports, a stage this pipeline lacks);
                # fit reads the dominance where the pipeline has several arms (absent: a stable state)
                optional = p in stage.optional(cfg.pipeline)
                assert p == cfg.pipeline.raw or p in produced or optional, (name, stage.command, p)
                if optional:  # written by a stage this pipeline lacks, or by no stage (make evaluate-full)
                    assert p not in ours or p in produced, (name, stage.command, p)
            produced |= set(stage.outputs(cfg.pipeline))
        generators = [s.command for s in stages_of(cfg) if s.generates]
        assert generators == {"grating.toml": ["simulate demos"], "grating_kinematic.toml": ["synthetic demos"],
                              "wiping.toml": [], "stirring.toml": ["simulate demos"],
                              "grasp.toml": ["simulate hand"], "transport.toml": ["simulate dyads"]}[name]


#: The evaluation stages at their smallest: one trial of one round each, one layout, the spec alone.
TINY_EVALUATION = """
[evaluate.table2]
trials = [["pos", "amp"]]
repeats = 1
demo_passes = 2
amp_passes = 1

[evaluate.generalization]
n = 1
variants = ["amp"]
"""


def test_the_entry_points_chain_the_pipeline_and_every_artifact_records_its_provenance(tmp_path):
    """The library path (no CLI): each stage reads its inputs and writes its outputs with provenance."""
    import json

    import pyarrow.parquet as pq

    from lfdpipe import __version__
    from lfdpipe.stages import entry_point
    from lfdpipe.synthetic import GRATING_TASK, generate

    from conftest import grating_pipeline

    path = grating_pipeline(tmp_path)
    path.write_text(path.read_text().replace('setups = "0-4"', 'setups = "0"') + TINY_EVALUATION)
    cfg = load_config(path)
    assert [s.command for s in stages_of(cfg)] == [s.command for s in STAGES if not s.generates and s.command not in ("dominance", "evaluate bimanual", *HAND_STAGES, "evaluate transport", "segment-primitives", "learn transport", "evaluate primitives")]  # all but a source, the stages of several arms, the hand's and the joint transport's
    generate(GRATING_TASK, cfg.ingest, n=4, seed=3, out_dir=cfg.pipeline.raw)
    messages, done = [], {}

    class Recorder:
        phase = None

        def start(self, description, total):
            messages.append(("start", description, total))
            Recorder.phase = description

        def advance(self, n=1):
            done[Recorder.phase] = done.get(Recorder.phase, 0) + n

        def message(self, line):
            messages.append(("message", line))

    (cfg.pipeline.raw / "broken.mcap").write_bytes(b"not an MCAP file")
    for stage in stages_of(cfg):
        fn = entry_point(stage)
        fn(cfg, progress=Recorder()) if stage.command in ("ingest", "align", "fit") else fn(cfg)
        for out in stage.outputs(cfg.pipeline):
            assert out.exists(), (stage.command, out)
    assert ("start", "ingest", 5) in messages
    totals = {m[1]: m[2] for m in messages if m[0] == "start"}
    assert done == totals  # every bar ends full: the stages count their own work
    assert any(m[0] == "message" and "broken.mcap" in m[1] for m in messages)  # the bad file, the others kept
    for table in (cfg.pipeline.alignment_table, cfg.pipeline.criteria_table, cfg.pipeline.frames_table):
        meta = json.loads(pq.read_schema(table).metadata[b"lfdpipe"])
        assert meta["lfdpipe_version"] == __version__ and meta["pipeline"] == str(path), table
    seg = json.loads(cfg.pipeline.segments.read_text())
    assert seg["provenance"]["pipeline"] == str(path) and seg["provenance"]["options"]["frame_rule"] == "endpoint"
    spec = json.loads(cfg.pipeline.fsm.read_text())
    assert spec["provenance"]["pipeline"] == str(path)
    from lfdpipe.fsm.spec import behaviour_sha256

    table2 = json.loads((cfg.pipeline.reports / "table2.json").read_text())["provenance"]
    general = json.loads((cfg.pipeline.reports / "generalization.json").read_text())["provenance"]
    assert table2["pipeline"] == str(path) and table2["schedule"] == [["pos", "amp"]]
    assert table2["spec_behaviour_sha256"] == general["spec_behaviour_sha256"] == behaviour_sha256(spec)  # the stages' own spec
    report = (cfg.pipeline.reports / "report.md").read_text()
    assert "## Table II: the paper's protocol\n\n" in report and "Not run (`lfdpipe evaluate" not in report
