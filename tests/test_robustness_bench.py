"""The robustness benchmark's harness: cache, per-seed chain, exactness of the states, report."""

import csv
import json

import pytest

from bench import robustness_bench as rb
from lfdpipe.synthetic import ObjectLayout, Press, Reach, SyntheticTask


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("robustness")
    out = tmp / "report" / "robustness.md"
    argv = ["--sources", "grating", "--seeds", "0,1", "--n-demos", "3", "--cache", str(tmp / "cache"),
            "--out", str(out)]
    assert rb.main(argv) == 0
    return tmp, out, argv


def test_report_has_a_summary_per_source_and_a_row_per_seed(run):
    tmp, out, _argv = run
    text = out.read_text()
    summary = text.split("## Per source")[1].split("## Per seed")[0]
    per_seed = text.split("## Per seed")[1]
    assert [line.split(" | ")[0] for line in summary.strip().splitlines()[2:]] == ["| grating"]
    assert summary.splitlines()[4].split(" | ")[1] == "2"  # seeds
    seed_rows = [line for line in per_seed.strip().splitlines()[2:]]
    assert [r.split(" | ")[:3] for r in seed_rows] == [["| grating", "0", "3"], ["| grating", "1", "3"]]
    assert r"grater PPP \| grater PPF \| bowl PPP" in summary  # pipes escaped inside the table

    rows = list(csv.DictReader(out.with_suffix(".csv").open()))
    assert [r["seed"] for r in rows] == ["0", "1"] and list(rows[0]) == list(rb.ROW_FIELDS)
    for r in rows:
        assert r["error"] == ""
        found = tuple(r["states"].split(" | "))
        assert r["exact"] == str(rb.is_exact(found, rb.GRATING_STATES))
        assert int(r["n_states"]) == len(found) and r["demos_used"] == "3"
        assert 0.0 <= float(r["f_measure"]) <= 1.0 and float(r["stages_s"]) > 0


def test_raw_recordings_are_cached_and_reused(run):
    tmp, out, argv = run
    raw = rb.raw_dir(tmp / "cache", rb.SOURCES["grating"], 0, 3)
    assert raw == tmp / "cache" / "grating_n3" / "seed_00" / "raw"  # non-default demo count: its own folder
    marker = json.loads((raw / rb.MARKER).read_text())
    assert marker["seed"] == 0 and marker["n_demos"] == 3 and len(list(raw.glob("*.mcap"))) == 3
    assert marker["files"] == {p.name: p.stat().st_size for p in raw.glob("*.mcap")}
    assert not raw.with_name("raw.partial").exists()
    before = {p.name: p.stat().st_mtime_ns for p in raw.glob("*.mcap")}
    assert rb.main(argv) == 0
    assert {p.name: p.stat().st_mtime_ns for p in raw.glob("*.mcap")} == before
    rows = list(csv.DictReader(out.with_suffix(".csv").open()))
    assert [r["generated_s"] for r in rows] == ["", ""]  # nothing generated the second time


def test_a_cached_seed_with_a_missing_recording_is_generated_again(run):
    tmp, _out, _argv = run
    raw = rb.raw_dir(tmp / "cache", rb.SOURCES["grating"], 1, 3)
    intact = (raw / "demo_01.mcap").read_bytes()
    (raw / "demo_01.mcap").unlink()  # e.g. deleted by hand after the marker was written
    assert not rb.is_complete(raw, 3)
    again, seconds = rb.ensure_raw(tmp / "cache", rb.SOURCES["grating"], 1, 3)
    assert again == raw and seconds is not None and rb.is_complete(raw, 3)
    assert (raw / "demo_01.mcap").read_bytes() == intact  # same seed, same bytes


def test_recordings_of_another_generator_version_are_never_reused(run):
    tmp, _out, _argv = run
    raw = rb.raw_dir(tmp / "cache", rb.SOURCES["grating"], 0, 3)
    marker = json.loads((raw / rb.MARKER).read_text())
    from lfdpipe.synthetic import GENERATOR_VERSION

    assert marker["generator_version"] == GENERATOR_VERSION == rb.SOURCES["grating"].generator_version()
    assert rb.is_complete(raw, 3)
    for stale in ({**marker, "generator_version": "1"}, {k: v for k, v in marker.items() if k != "generator_version"}):
        (raw / rb.MARKER).write_text(json.dumps(stale))  # an older generator's, or a run before versions
        assert not rb.is_complete(raw, 3)
    (raw / rb.MARKER).write_text(json.dumps(marker))
    assert rb.is_complete(raw, 3)


def test_exactly_right_needs_same_count_order_frames_and_variables():
    right = ["grater PPP", "grater PPF", "bowl PPP"]
    assert rb.is_exact(right, rb.GRATING_STATES)
    assert not rb.is_exact(["grater PPP", "grater PPF"], rb.GRATING_STATES)                   # a state missing
    assert not rb.is_exact([*right, "bowl PPP"], rb.GRATING_STATES)                           # one too many
    assert not rb.is_exact(["grater PPF", "grater PPP", "bowl PPP"], rb.GRATING_STATES)       # order
    assert not rb.is_exact(["base PPP", "grater PPF", "bowl PPP"], rb.GRATING_STATES)         # frame
    assert not rb.is_exact(["grater PPP", "grater PFF", "bowl PPP"], rb.GRATING_STATES)       # a variable


def test_states_are_read_from_segments_json():
    doc = {"states": [{"frame": "grater", "variables": {"x": "position", "y": "position", "z": "position"}},
                      {"frame": "grater", "variables": {"x": "position", "y": "position", "z": "force"}},
                      {"frame": "bowl", "variables": {"x": "force", "y": "position", "z": "position"}}]}
    assert rb.state_strings(doc) == ("grater PPP", "grater PPF", "bowl FPP")


def test_expected_states_follow_the_task_definition():
    lay = ObjectLayout()
    task = SyntheticTask(name="t", objects={"a": lay, "b": lay}, phases=(
        Reach("r1", "a", (0, 0, 0.1)), Reach("r2", "a", (0, 0, 0.05)), Press("p", "a", (0, 0, 0)),
        Reach("r3", "b", (0, 0, 0.1))))
    assert rb.expected_states(task) == ("a PPP", "a PPF", "b PPP")  # the two reaches in a are one state
    assert rb.SOURCES["polish_rack"].expected() == ("plate PPP", "plate PPF", "rack PPP")
    assert rb.SOURCES["scoop"].expected() == ("fruit PPP", "fruit PPF", "bowl PPP")
    # a reach to a grater clamped to base ties with base (the earlier frame); the press keeps the grater's normal
    assert rb.SOURCES["grating_fixed"].expected() == ("base PPP", "grater PPF", "bowl PPP")
    assert rb.SOURCES["mujoco"].expected() == rb.SOURCES["grating"].expected() == rb.GRATING_STATES


def test_a_failing_seed_is_a_row_with_its_error(tmp_path):
    raw = rb.raw_dir(tmp_path, rb.SOURCES["grating"], 5, 1)
    raw.mkdir(parents=True)
    (raw / "demo_00.mcap").write_bytes(b"not an MCAP file")
    (raw / rb.MARKER).write_text(json.dumps({"source": "grating", "files": {"demo_00.mcap": 16},  # cached, but unreadable
                                             "generator_version": rb.SOURCES["grating"].generator_version()}))
    row = rb.run_seed("grating", 5, 1, str(tmp_path))
    assert row["generated_s"] == ""
    assert row["exact"] is False and row["states"] == "" and "lfdpipe ingest failed" in row["error"]
    assert "| 1/1" not in rb.to_markdown([row], "# t")  # counted as not right
    assert rb.summary_rows([row])[0][7] == "1"  # failed


def test_seed_lists():
    assert rb.parse_seeds("0-3,7, 9,3") == (0, 1, 2, 3, 7, 9)


def test_a_seed_measured_on_fewer_demos_than_drawn_is_flagged(run, tmp_path, monkeypatch):
    tmp, _out, _argv = run
    full = rb.raw_dir(tmp / "cache", rb.SOURCES["grating"], 0, 3)
    short = rb.raw_dir(tmp_path, rb.SOURCES["grating"], 0, 3)
    short.mkdir(parents=True)
    for name in ("demo_00.mcap", "demo_01.mcap"):  # one recording lost, as a damaged cache would have it
        (short / name).write_bytes((full / name).read_bytes())
    monkeypatch.setattr(rb, "is_complete", lambda raw, n: True)
    row = rb.run_seed("grating", 0, 3, str(tmp_path))
    assert row["demos_used"] == 2 and row["exact"] is False
    assert row["error"] == "2 of 3 demonstrations segmented"
