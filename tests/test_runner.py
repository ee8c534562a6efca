"""``lfdpipe run`` (lfdpipe/runner.py): stages in order, skipped when inputs, config and code are unchanged."""

import json
import re
import shutil

import pytest
from typer.testing import CliRunner

from conftest import grating_pipeline
from lfdpipe.cli import app
from lfdpipe.config import load_config
from lfdpipe.runner import fingerprint, load_manifest, manifest_path, plan, section_values, select
from lfdpipe.stages import stages_of

SOURCE = '\n[source]\ngenerator = "synthetic"\nn = 4\nseed = 3\n'
UNTIL = ["--until", "evaluate segmentation"]  # the chain up to the states and their scores


def _pipeline(tmp_path, extra=""):
    path = grating_pipeline(tmp_path)
    path.write_text(path.read_text() + SOURCE + extra)
    return path


def _run(path, *args):
    result = CliRunner().invoke(app, ["run", str(path), *args])
    return result.exit_code, result.stdout, result.stderr


def _dry(stdout):
    """``{stage: "run" | "skip"}`` from a dry run's lines."""
    out = {}
    for line in stdout.splitlines():
        m = re.match(r"^(run|skip)\s+(\S(?:.*?\S)?)\s{2,}", line)
        out[m.group(2)] = m.group(1)
    return out


def _ran(stdout):
    return [line[2:].split(":")[0] for line in stdout.splitlines() if line.startswith("▶ ")]


@pytest.fixture(scope="module")
def first(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("run")
    path = _pipeline(tmp)
    code, out, err = _run(path, *UNTIL)
    assert code == 0, out + err
    return tmp, path, out


def test_the_first_run_runs_every_stage_and_records_it(first):
    tmp, path, out = first
    assert _ran(out) == ["synthetic demos", "ingest", "align", "frames", "criteria", "segment",
                        "evaluate segmentation"]
    assert "▶ synthetic demos: the raw folder is empty" in out and "7 stage(s) run" in out
    cfg = load_config(path)
    stages = load_manifest(manifest_path(cfg))
    assert set(stages) == set(_ran(out)) and all(s["status"] == "done" for s in stages.values())
    assert stages["segment"]["outputs"] == [[str(cfg.pipeline.segments), fingerprint(cfg.pipeline.segments)]]
    assert len(list(cfg.pipeline.raw.glob("*.mcap"))) == 4


def test_a_second_run_does_nothing_and_says_so(first):
    tmp, path, _ = first
    code, out, _ = _run(path, *UNTIL)
    assert code == 0 and _ran(out) == []
    assert "everything is up to date (7 stages checked" in out
    assert out.count(": up to date") == 7


def test_a_changed_section_reruns_its_stage_and_the_ones_after_it_only(first, tmp_path):
    tmp, path, _ = first
    edited = tmp / "edited.toml"
    shutil.copy(path, edited)
    edited.write_text(edited.read_text() + "\n[segment]\njoin_handovers = false\n")
    code, out, _ = _run(edited, "--dry-run", *UNTIL)
    assert code == 0
    actions = _dry(out)
    assert actions["ingest"] == actions["criteria"] == "skip" and actions["segment"] == "run"
    assert "config changed: [segment]" in out and "may run: reads what segment writes" in out
    code, out, _ = _run(edited, *UNTIL)
    assert code == 0 and _ran(out)[0] == "segment" and set(_ran(out)) <= {"segment", "evaluate segmentation"}
    code, out, _ = _run(path, *UNTIL)  # back: the values of the last run differ again
    assert _ran(out)[0] == "segment" and "ingest" not in _ran(out)


def test_an_edit_that_changes_no_value_changes_nothing(first):
    tmp, path, _ = first
    same = tmp / "same.toml"
    same.write_text(path.read_text() + "\n[segment]\n# the defaults, written out\n")
    code, out, _ = _run(same, *UNTIL)
    assert code == 0 and _ran(out) == []


def test_a_changed_recording_reruns_from_ingest_and_the_raw_folder_is_kept(tmp_path):
    path = _pipeline(tmp_path)
    assert _run(path, "--until", "ingest")[0] == 0
    raw = load_config(path).pipeline.raw
    shutil.copy(raw / "demo_01.mcap", raw / "demo_00.mcap")  # the lab re-recorded demo 0
    code, out, _ = _run(path, "--until", "align")
    assert code == 0 and _ran(out) == ["ingest", "align"]
    assert "· synthetic demos: the raw folder holds recordings" in out and "kept" in out
    assert (raw / "demo_00.mcap").read_bytes() == (raw / "demo_01.mcap").read_bytes()  # never overwritten


def test_a_source_stage_never_touches_recordings_it_did_not_write(tmp_path):
    path = _pipeline(tmp_path)
    raw = load_config(path).pipeline.raw
    raw.mkdir(parents=True)
    (raw / "lab_session.mcap").write_bytes(b"the lab's own bytes")
    decisions = plan(load_config(path), select(stages_of(load_config(path)), until="ingest"))
    assert not decisions[0].run and "holds recordings (1 files): kept" in decisions[0].reason
    code, out, err = _run(path, "--until", "ingest")
    assert code == 1 and (raw / "lab_session.mcap").read_bytes() == b"the lab's own bytes"
    assert "Error: stage 'ingest' failed" in err and "lab_session.mcap" in out + err


def test_a_failing_stage_stops_the_run_and_runs_again_next_time(tmp_path):
    path = _pipeline(tmp_path)
    raw = load_config(path).pipeline.raw
    raw.mkdir(parents=True)
    (raw / "broken.mcap").write_bytes(b"not an MCAP file")
    code, out, err = _run(path, *UNTIL)
    assert code == 1 and _ran(out) == ["ingest"] and "Traceback" not in out + err
    assert "the 5 after it did not run" in err
    stages = load_manifest(manifest_path(load_config(path)))
    assert "ingest" not in stages  # not recorded: it runs again
    code, out, _ = _run(path, "--dry-run", *UNTIL)
    assert _dry(out)["ingest"] == "run" and "never run" in out


def test_force_from_and_until_choose_the_stages(first):
    tmp, path, _ = first
    code, out, _ = _run(path, "--from", "criteria", "--until", "segment", "--force", "--dry-run")
    assert code == 0 and list(_dry(out)) == ["criteria", "segment"]
    assert "forced (--force)" in out
    code, _, err = _run(path, "--from", "segmnt")
    assert code == 1 and "--from: unknown stage 'segmnt'" in err and "\n" not in err.strip()
    code, _, err = _run(path, "--from", "segment", "--until", "ingest")
    assert code == 1 and "comes before" in err


def test_a_sub_section_of_another_stage_is_not_part_of_its_parents_key(tmp_path):
    cfg = load_config(_pipeline(tmp_path))
    values = section_values(cfg, "evaluate")
    assert "tolerance_s" in values and "table2" not in values and "generalization" not in values
    assert section_values(cfg, "evaluate.table2")["repeats"] == 3


def test_the_manifest_is_plain_json_with_a_schema(first):
    tmp, path, _ = first
    doc = json.loads(manifest_path(load_config(path)).read_text())
    assert doc["schema"] == "lfdpipe.manifest/1"
    key = doc["stages"]["align"]["key"]
    assert set(key) == {"inputs", "config", "code", "version"} and len(key["code"]) == 64
