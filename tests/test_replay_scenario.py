"""Replay scenario files, `replay --record`, and object-tracking loss.

Runs use the fixture spec (``tests/fixtures/fsm_grating_mujoco_seed0.json``, see
tests/test_replay.py) with every state's timeout cut to 1 s, so a run is 3 s of simulated time.
"""

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from lfdpipe.cli import app
from lfdpipe.errors import ConfigError
from lfdpipe.fsm.validate import validate_document
from lfdpipe.replay.executor import ExecutorParams, SpecExecutor
from lfdpipe.replay.run import Setup, run_amp
from lfdpipe.replay.scenario import (Dropout, ReplayScenario, load_scenario, parse_scenario, scenario_toml,
                                     setup_seed)
from lfdpipe.replay.tracking import Tracker
from lfdpipe.sim.scene import grater_quat, set_mocap_pose
from lfdpipe.sim.world import GratingWorld

from conftest import grating_pipeline

FIXTURE = Path(__file__).parent / "fixtures" / "fsm_grating_mujoco_seed0.json"
TIMEOUT_S = 1.0


def short_doc() -> dict:
    doc = json.loads(FIXTURE.read_text())
    for st in doc["states"]:
        st["exit"]["timeout_s"] = TIMEOUT_S
    return doc


@pytest.fixture(scope="module")
def short_spec():
    spec, problems = validate_document(short_doc())
    assert not problems
    return spec


@pytest.fixture
def short_spec_file(tmp_path):
    path = tmp_path / "fsm_short.json"
    path.write_text(json.dumps(short_doc()))
    return path


@pytest.fixture(scope="module")
def template():
    """Setup 3 of seed 7 as a scenario file's text."""
    return scenario_toml(Setup(7, 3).replay_scenario())


def run(*args):
    return CliRunner().invoke(app, [str(a) for a in args])


def comparable(report: dict) -> dict:
    """A report without what differs between two identical runs named differently."""
    return {k: v for k, v in report.items() if k not in ("timing", "setup", "scenario_file", "recording")}


# ------------------------------------------------------------------ scenario files
def test_a_written_scenario_reads_back_exactly(tmp_path):
    result = run("simulate", "scenario", "--setup", "3", "--seed", "7", "-o", tmp_path / "s3.toml")
    assert result.exit_code == 0, result.output
    loaded = load_scenario(tmp_path / "s3.toml")
    drawn = Setup(7, 3).replay_scenario()
    assert loaded.scenario == drawn.scenario and loaded.scenario.q_init is not None
    assert loaded.seed == setup_seed(7, 3) and loaded.dropouts == ()
    with_dropouts = ReplayScenario(drawn.scenario, 5, (Dropout("grater", 1.25, 0.5), Dropout("bowl", 3.0, 2.0)))
    assert parse_scenario(scenario_toml(with_dropouts), "x.toml") == with_dropouts


def test_simulate_scenario_writes_a_folder_for_several_setups(tmp_path):
    result = run("simulate", "scenario", "--setup", "0-1", "-o", tmp_path / "scen")
    assert result.exit_code == 0, result.output
    assert sorted(p.name for p in (tmp_path / "scen").iterdir()) == ["seed007_setup000.toml",
                                                                       "seed007_setup001.toml"]
    result = run("simulate", "scenario", "--setup", "0-1", "-o", tmp_path / "one.toml")
    assert result.exit_code == 1 and "give a folder" in result.output


@pytest.mark.parametrize("old, new, message", [
    ("[grater]", "[grate]", r"s\.toml: unknown key 'grate' .*; did you mean 'grater'\?"),
    ('type = "zucchini"', 'type = "potato"', r"s\.toml: \[vegetable\] type: expected one of 'carrot', "),
    ("length = 0.258232", "length = 0.5", r"s\.toml: \[vegetable\] length=0\.5 m is outside \[0\.1, 0\.35\] m"),
    ("length = 0.258232", "", r"s\.toml: \[vegetable\] length: missing \(expected number, m\)"),
    ("position = [0.39196, -0.4531, 0.12811]", "position = [0.39, -0.45]",
     r"\[grater\] position: expected a list of 3 finite numbers \(m\), got \[0\.39, -0\.45\]"),
    ("position = [0.36793, -0.13464, 0.07]", "position = [0.39196, -0.4531, 0.12]",
     r"\[bowl\] position=.* overlaps the grater footprint \(\[grater\] position="),
    ("inclination = 0.770117", "inclination = true", r"\[grater\] inclination: expected a finite number \(rad\)"),
    ("seed = 700024", "seed = -1", r"s\.toml: seed: expected a non-negative integer, got -1"),
    ("seed = 700024", "seed = 1\n[[dropouts]]\nobject = 'grater'\nstart_s = 0\nduration_s = 1",
     r"\[\[dropouts\]\] #1 start_s: expected a positive number of seconds, got 0"),
    ("seed = 700024", "seed = 1\n[[dropouts]]\nobject = 'table'\nstart_s = 1\nduration_s = 1",
     r"\[\[dropouts\]\] #1 object: expected one of 'grater', 'bowl', got 'table'"),
    ("seed = 700024", "seed = [", r"s\.toml: not valid TOML: "),
])
def test_a_bad_scenario_file_names_the_file_and_the_field(template, old, new, message):
    assert old in template
    with pytest.raises(ConfigError, match=message):
        parse_scenario(template.replace(old, new, 1), "s.toml")


def test_a_scenario_file_runs_as_its_drawn_setup_and_a_bad_one_does_not_stop_the_folder(
        tmp_path, template, short_spec_file):
    """A folder of scenario files runs in parallel (--jobs 2): the template of setup 3 gives the
    same report as --setup 3 --seed 7, a bad file is reported in one line, the others still run,
    and the exit code is 1. With --record each good file gets its MCAP in the folder."""
    config = grating_pipeline(tmp_path)
    folder = tmp_path / "scenarios"
    folder.mkdir()
    (folder / "s3.toml").write_text(template)
    (folder / "bad.toml").write_text(template.replace("[grater]", "[grate]"))
    (folder / "s3_dropout.toml").write_text(
        template + '\n[[dropouts]]\nobject = "grater"\nstart_s = 0.5\nduration_s = 0.2\n')
    result = run("replay", "--config", config, "--spec", short_spec_file, "--scenario", folder, "--jobs", 2,
                 "--record", tmp_path / "rec")
    assert result.exit_code == 1, result.output
    assert f"Error: {folder / 'bad.toml'}: unknown key 'grate'" in result.output
    assert "Traceback" not in result.output
    reports = tmp_path / "reports" / "replay"
    assert sorted(p.name for p in reports.iterdir()) == ["s3_amp.json", "s3_dropout_amp.json"]
    assert sorted(p.name for p in (tmp_path / "rec").iterdir()) == ["s3_amp.mcap", "s3_dropout_amp.mcap"]
    by_file = json.loads((reports / "s3_amp.json").read_text())
    assert by_file["scenario_file"] == str(folder / "s3.toml") and by_file["tracking"]["holds"] == []
    assert by_file["recording"] == str(tmp_path / "rec" / "s3_amp.mcap")
    dropout = json.loads((reports / "s3_dropout_amp.json").read_text())
    assert [h["object"] for h in dropout["tracking"]["holds"]] == ["grater"]

    result = run("replay", "--config", config, "--spec", short_spec_file, "--setup", 3, "--seed", 7)
    assert result.exit_code == 0, result.output
    by_setup = json.loads((reports / "seed007_setup003_amp.json").read_text())
    assert by_setup["setup"] == {"seed": 7, "index": 3}
    assert comparable(by_file) == comparable(by_setup)


@pytest.mark.parametrize("args, message", [
    (["--scenario", "S", "--setup", "1"], "--scenario runs the files' worlds: leave out --setup and --seed"),
    (["--setup", "0-1", "--record", "one.mcap"], "2 runs write one MCAP each; give a folder"),
    (["--mode", "pos", "--demo", "demo_00", "--record", "r"], "--record: amp only"),
    (["--scenario", "missing.toml"], "missing.toml: scenario file not found"),
])
def test_replay_option_errors_are_one_line_before_any_simulation(tmp_path, args, message):
    config = grating_pipeline(tmp_path)
    (tmp_path / "S").mkdir()
    (tmp_path / "S" / "a.toml").write_text("")
    args = [str(tmp_path / a) if a in ("S", "missing.toml") else a for a in args]
    result = run("replay", "--config", config, *args)
    assert result.exit_code == 1
    assert message in result.output and "Traceback" not in result.output
    assert not (tmp_path / "reports").exists()


# ------------------------------------------------------------------ tracking loss
def test_the_tracker_holds_from_the_first_lost_observation_to_the_first_seen_one():
    tracker = Tracker([Dropout("grater", 1.0, 0.5), Dropout("grater", 1.4, 0.3)])  # overlapping: one loss
    pose = lambda x: (np.array([x, 0.0, 0.0]), np.array([1.0, 0, 0, 0]))  # noqa: E731
    seen = []
    for k, t in enumerate(np.arange(0.0, 2.0, 0.1)):
        seen.append(tracker.observe(float(t), {"grater": pose(k), "bowl": pose(-k)}))
    assert [round(s["grater"][0][0]) for s in seen[9:19]] == [9, 9, 9, 9, 9, 9, 9, 9, 17, 18]
    assert all(s["bowl"][0][0] == -k for k, s in enumerate(seen))
    assert tracker.report(2.0) == [{"object": "grater", "start_s": 1.0, "duration_s": 0.7, "ended": True}]
    assert tracker.lost_for("grater", 1.9) == 0.0


def test_a_short_dropout_holds_the_last_seen_grater_pose_and_the_run_goes_on(short_spec):
    """The grater is lost 0.5–0.9 s and moved (3 cm, 0.1 rad) at 0.55 s: until the tracker sees it
    again the commanded frame is the last seen pose, then the moved one; the hold is recorded."""
    scenario = Setup(7, 0).scenario()
    world = GratingWorld(scenario)
    ex = SpecExecutor(short_spec, world, ExecutorParams(), np.random.default_rng(0),
                      tracker=Tracker([Dropout("grater", 0.5, 0.4)]))
    seen_p, seen_R = world.site_pose("grater_frame")

    def step_until(t):
        while world.time < t:
            world.step(ex)

    step_until(0.55)
    yaw = scenario.grater_yaw + 0.1
    moved = np.asarray(scenario.grater_position) + 0.03 * np.array([-np.sin(yaw), np.cos(yaw), 0.0])
    set_mocap_pose(world.model, world.data, "grater", moved, grater_quat(yaw, scenario.grater_inclination))
    step_until(0.85)
    live_p, live_R = world.site_pose("grater_frame")
    assert np.linalg.norm(live_p - seen_p) > 0.02
    np.testing.assert_allclose(ex.runtime_command.origin, seen_p, atol=1e-12)
    np.testing.assert_allclose(ex.cmd.frame, seen_R, atol=1e-12)
    step_until(0.95)
    np.testing.assert_allclose(ex.runtime_command.origin, live_p, atol=1e-9)
    np.testing.assert_allclose(ex.cmd.frame, live_R, atol=1e-9)
    step_until(1.5)
    assert not ex.done and ex.runner.state == 1
    (hold,) = ex.tracker.report(world.time)
    assert hold["object"] == "grater" and hold["ended"]
    assert hold["start_s"] == pytest.approx(0.5, abs=0.011) and hold["duration_s"] == pytest.approx(0.4, abs=0.011)


def test_a_dropout_longer_than_the_limit_stops_the_run_with_that_reason(short_spec):
    params = ExecutorParams()
    report = run_amp(short_spec, Setup(7, 0).scenario(), params, dropouts=(Dropout("grater", 0.5, 2.0),))
    assert report["outcome"] == "stopped"
    assert report["reason"] == f"tracking of grater lost for more than {params.tracking_loss_s:g} s"
    assert report["duration_s"] == pytest.approx(0.5 + params.tracking_loss_s, abs=0.02)
    assert report["tracking"]["holds"] == [{"object": "grater", "start_s": 0.5,
                                            "duration_s": report["tracking"]["holds"][0]["duration_s"],
                                            "ended": False}]
    assert report["states"][-1]["exit"] == "stopped"


def test_losing_an_object_the_current_state_does_not_use_is_held_without_a_stop(short_spec):
    """The bowl is lost 0.2–1.7 s while the states in the grater's frame run: a hold, no stop."""
    report = run_amp(short_spec, Setup(7, 0).scenario(), dropouts=(Dropout("bowl", 0.2, 1.5),))
    assert report["outcome"] == "completed", report["reason"]
    (hold,) = report["tracking"]["holds"]
    assert hold["object"] == "bowl" and hold["duration_s"] == pytest.approx(1.5, abs=0.011)


# ------------------------------------------------------------------ --record
def test_a_recorded_run_is_ingested_and_its_executor_topics_read_back(tmp_path, template, short_spec_file):
    from lfdpipe.config import load_config
    from lfdpipe.ingest import discover, ingest_files
    from lfdpipe.io import load_demo
    from lfdpipe.ros2.decoded import read_decoded
    from lfdpipe.sim.record import read_ground_truth

    config = grating_pipeline(tmp_path)
    scenario = tmp_path / "s3.toml"
    scenario.write_text(template + '\n[[dropouts]]\nobject = "bowl"\nstart_s = 0.5\nduration_s = 0.3\n')
    out = tmp_path / "raw" / "s3.mcap"
    result = run("replay", "--config", config, "--spec", short_spec_file, "--scenario", scenario, "--record", out)
    assert result.exit_code == 0, result.output
    report = json.loads((tmp_path / "reports" / "replay" / "s3_amp.json").read_text())
    assert report["recording"] == str(out) and f"recorded → {out}" in result.output

    cfg = load_config(config)
    assert ingest_files(discover([tmp_path / "raw"]), cfg.ingest, tmp_path / "demos", jobs=1).n_rejected == 0
    demo = load_demo(tmp_path / "demos" / "s3.parquet")
    assert demo.t[-1] == pytest.approx(report["duration_s"], abs=0.02)
    truth = read_ground_truth(out)
    assert truth.scenario["replay"]["scenario_file"] == str(scenario)
    assert truth.scenario["scene"]["vegetable"] == "zucchini"

    topics = ["/replay/state", "/replay/leg", "/replay/desired_pose", "/replay/desired_force", "/replay/stiffness",
              "/replay/tracking"]
    msgs: dict[str, list] = {t: [] for t in topics}
    for m in read_decoded(out, topics).messages:
        msgs[m.topic].append(m)
    states = [json.loads(m.msg.data)["name"] for m in msgs["/replay/state"]]
    assert states == [s["name"] for s in report["states"]] == ["reach", "passes", "reach"]
    entered = [(m.log_time_ns - truth.epoch_ns) / 1e9 for m in msgs["/replay/state"]]
    # the topic carries the state of the command being executed: from the runtime tick after the switch
    assert entered == pytest.approx([s["entered_s"] for s in report["states"]], abs=0.011)
    assert json.loads(msgs["/replay/leg"][0].msg.data) == {"state": 0, "leg": 0, "cycle": 0}
    n = len(msgs["/replay/desired_pose"])
    assert n == len(msgs["/replay/desired_force"]) == len(msgs["/replay/stiffness"])
    assert n == pytest.approx(500 * report["duration_s"], abs=2)
    pose = msgs["/replay/desired_pose"][-1].msg.pose.position
    assert np.linalg.norm(np.array([pose.x, pose.y, pose.z]) - demo.ee_pos[-1]) < 0.1
    frames = {m.msg.header.frame_id for m in msgs["/replay/stiffness"]}
    assert frames == {"grater", "bowl"}
    factors = np.array([[m.msg.vector.x, m.msg.vector.y, m.msg.vector.z] for m in msgs["/replay/stiffness"]])
    assert np.all((factors >= 0) & (factors <= 1)) and factors.max() > 0
    (hold,) = [json.loads(m.msg.data) for m in msgs["/replay/tracking"]]
    assert hold["object"] == "bowl" and hold["duration_s"] == pytest.approx(0.3, abs=0.011)
