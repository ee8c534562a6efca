"""The replay executor on the MuJoCo arm: reach, contact, following a moved object, safety.

The spec is ``tests/fixtures/fsm_grating_mujoco_seed0.json``: what ``make run`` fits from the 18
default MuJoCo demonstrations (seed 0). Regenerate it deliberately after a change to the fit:
``make run && cp data/processed/grating/fsm.json tests/fixtures/fsm_grating_mujoco_seed0.json``.
The setups are drawn with seed 7, which no demonstration used.
"""

import json
from pathlib import Path

import numpy as np
import pytest

from lfdpipe.errors import InputError
from lfdpipe.fsm.validate import validate_document
from lfdpipe.replay.executor import ExecutorParams, SpecExecutor
from lfdpipe.replay.run import Setup, load_spec, mounted_tcp, parse_setups, run_amp
from lfdpipe.sim.scene import grater_quat, set_mocap_pose
from lfdpipe.sim.world import GratingWorld

FIXTURE = Path(__file__).parent / "fixtures" / "fsm_grating_mujoco_seed0.json"


@pytest.fixture(scope="module")
def spec():
    return load_spec(FIXTURE)


def run_until(world, executor, stop, max_s):
    n = int(max_s / world.dt)
    for _ in range(n):
        world.step(executor)
        if executor.done or stop():
            return True
    return False


def flange_error_in(world, frame_site, attractor):
    p, R = world.site_pose(frame_site)
    ee, _ = world.site_pose("ee")
    return np.abs(R.T @ (ee - p) - np.asarray(attractor))


def reach_end(spec, push_n):
    world = GratingWorld(Setup(7, 0).scenario())
    ex = SpecExecutor(spec, world, ExecutorParams(), np.random.default_rng(0), tcp_offset_m=mounted_tcp(world.scenario))
    flange = world.model.body("flange").id
    run_until(world, ex, lambda: world.time > 2.0, 3.0)
    world.data.xfrc_applied[flange, :3] = [0.0, push_n, 0.0]
    run_until(world, ex, lambda: world.time > 2.3, 1.0)
    world.data.xfrc_applied[flange, :3] = 0.0
    assert run_until(world, ex, lambda: ex.runner.state != 0, spec.states[0].exit.timeout_s)
    gp, gR = world.site_pose("grater_frame")  # the end effector as the spec sees it (the mounted tool's shift)
    return ex.runner.history[0], gR.T @ (ex.ee_position(world.data) - gp)


def test_a_reach_ends_by_its_own_condition_and_a_push_does_not_change_where(spec):
    """The first state (reach to the grater top) from an unseen start, with and without a 20 N push
    for 0.3 s half-way: both exit by the leg's own condition, at the same place (the DS pulls the
    arm back onto its way). The learned DS is slow within about 2.5 cm of its attractor across the
    grater (3.8 mm/s at 2.4 cm, below the leg's settle speed), so the leg ends by settling there:
    see docs/replay.md."""
    (how, free), (how_pushed, pushed) = reach_end(spec, 0.0), reach_end(spec, 20.0)
    assert how == how_pushed == (0, "attractor")
    assert np.linalg.norm(pushed - free) < 0.01, (free, pushed)
    leg = spec.states[0].legs[0]
    err = np.abs(free - np.asarray(leg.attractor.position))
    assert np.all(err < np.maximum(np.asarray(leg.tolerance_m), 0.03)), err


def test_the_force_state_presses_with_the_learned_force_while_sliding(spec):
    """First stroke of the passes state: after the touch the normal force follows the profile."""
    world = GratingWorld(Setup(7, 0).scenario())
    ex = SpecExecutor(spec, world, ExecutorParams(), np.random.default_rng(0), tcp_offset_m=mounted_tcp(world.scenario))
    assert run_until(world, ex, lambda: ex.runner.state == 1 and ex.last.get("contact", [0, 0, 0])[2], 25.0)
    errors, speeds = [], []
    gp, gR = world.site_pose("grater_frame")
    for _ in range(1500):  # 1.5 s of the stroke
        world.step(ex)
        if ex.runner.leg != 0:
            break
        applied = gR.T @ -world.contacts.force_on_tool
        errors.append(applied[2] - ex.cmd.force[2])
        speeds.append((gR.T @ (world.data.site_xpos[world.model.site("ee").id] - gp))[0])
    errors = np.asarray(errors[200:])  # after the touchdown transient
    assert len(errors) > 500
    assert abs(errors.mean()) < 1.0 and errors.std() < 2.0, (errors.mean(), errors.std())
    assert speeds[-1] - speeds[0] > 0.05  # it slides along the blade meanwhile


@pytest.mark.slow
def test_a_grater_moved_after_the_reach_is_followed(spec):
    """The grater is moved 3 cm sideways once the reach has ended: the strokes follow it and grate."""
    scenario = Setup(7, 0).scenario()
    world = GratingWorld(scenario)
    ex = SpecExecutor(spec, world, ExecutorParams(), np.random.default_rng(0), tcp_offset_m=mounted_tcp(world.scenario))
    assert run_until(world, ex, lambda: ex.runner.state == 1, 20.0)
    yaw = scenario.grater_yaw
    moved = np.asarray(scenario.grater_position) + 0.03 * np.array([-np.sin(yaw), np.cos(yaw), 0.0])
    set_mocap_pose(world.model, world.data, "grater", moved, grater_quat(yaw, scenario.grater_inclination))
    run_until(world, ex, lambda: len(world.process.passes) >= 2, 40.0)
    assert sum(p.outcome == "success" for p in world.process.passes) >= 1


def test_an_absurd_desired_force_stops_at_the_ceiling_with_that_reason(tmp_path):
    doc = json.loads(FIXTURE.read_text())
    force = doc["states"][1]["force"][0]["model"]
    for mean in force["means"]:
        mean[-1] *= 20.0  # about −200 N instead of −10 N
    spec, problems = validate_document(doc)
    assert not problems
    params = ExecutorParams()
    report = run_amp(spec, Setup(7, 0).scenario(), params)
    assert report["outcome"] == "stopped" and report["reason"].startswith("force ceiling:")
    assert report["contacts"]["peak_force_n"] > params.force_ceiling_n
    assert report["states"][-1]["exit"] == "stopped"


def test_a_tampered_spec_is_refused_before_any_simulation(tmp_path):
    doc = json.loads(FIXTURE.read_text())
    doc["states"][0]["legs"][0]["motion"]["position"]["covariances"][0][0][0] = -1.0
    path = tmp_path / "fsm.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(InputError, match=r"fsm.json: not a valid spec: "):
        load_spec(path)


def test_setup_ranges_parse():
    assert parse_setups("3") == [3] and parse_setups("0-2,7") == [0, 1, 2, 7]
    with pytest.raises(ValueError, match="expected setup indices"):
        parse_setups("a-b")


def tip_after_reach(spec, index, mounted=True):
    """How the first reach of seed-7 setup ``index`` ended, and the vegetable tip then (m, grater frame)."""
    from lfdpipe.replay.run import mounted_tcp

    scenario = Setup(7, index).scenario()
    world = GratingWorld(scenario)
    ex = SpecExecutor(spec, world, ExecutorParams(), np.random.default_rng(0),
                      tcp_offset_m=mounted_tcp(scenario) if mounted else None)
    assert run_until(world, ex, lambda: ex.runner.state != 0, spec.states[0].exit.timeout_s + 1)
    gp, gR = world.site_pose("grater_frame")
    return scenario.vegetable_length, ex.runner.history[0][1], gR.T @ (world.site_pose("vegetable_tip")[0] - gp)


def test_a_longer_or_shorter_vegetable_than_the_demonstrations_reaches_with_its_tip(spec):
    """The spec is learned on the flange, with vegetables of 0.22 ± 0.07 m (its ``tcp``). Given the
    mounted tool centre point, the executor brings a 0.12 m carrot's and a 0.31 m cucumber's tips
    to the grater's surface (z = 0 in its frame, where the demonstrations' reaches end); without it,
    the cucumber's tip ends 5 cm lower, beside the grater, and the reach times out."""
    short, how_short, tip_short = tip_after_reach(spec, 9)
    long_, how_long, tip_long = tip_after_reach(spec, 8)
    assert long_ - short > 0.15
    assert how_short == how_long == "attractor"
    assert abs(tip_short[2]) < 0.01 and abs(tip_long[2]) < 0.01, (tip_short, tip_long)
    _, how_unshifted, tip_unshifted = tip_after_reach(spec, 8, mounted=False)
    assert how_unshifted == "timeout" and tip_unshifted[2] < -0.03, tip_unshifted


@pytest.mark.slow
def test_the_learned_spec_grates_on_five_unseen_setups(spec):
    """The issue's bar: seed-7 setups 0-4 (carrots and zucchini of 0.13-0.26 m, none of them
    demonstrated), at least 4 successful passes per run on average (the spec asks for 4)."""
    reports = [run_amp(spec, Setup(7, index).scenario(), seed=index) for index in range(5)]
    passes = [r["successful_passes"] for r in reports]
    assert np.mean(passes) >= 4, [(r["vegetable"], r["reason"], r["passes"]) for r in reports]
    assert all(r["grated_g"] > 2.0 for r in reports), [r["grated_g"] for r in reports]


@pytest.mark.slow
def test_a_position_replay_of_a_demonstration_in_its_own_setup_grates(tmp_path):
    """``pos`` (stiff Cartesian replay of the recorded flange path, uncompensated) re-enacts a
    teacher demonstration in its own setup: its passes grate again."""
    from lfdpipe.config import load_config
    from lfdpipe.ingest import discover, ingest_files
    from lfdpipe.io import load_demo
    from lfdpipe.replay.run import recorded_setup, run_baseline
    from lfdpipe.sim.demos import simulate_demos

    cfg = load_config(Path(__file__).resolve().parents[1] / "pipelines" / "grating.toml")
    results = simulate_demos(cfg.ingest, n=1, seed=3, out_dir=tmp_path / "raw")
    assert ingest_files(discover([tmp_path / "raw"]), cfg.ingest, tmp_path / "demos", jobs=1).n_rejected == 0
    demo = load_demo(tmp_path / "demos" / "demo_00.parquet")
    scenario, loss = recorded_setup(tmp_path / "raw" / "demo_00.mcap")
    report = run_baseline(demo, scenario, "pos", compensate=False, demo_loss=loss)
    assert report["outcome"] == "completed"
    assert report["successful_passes"] >= results[0].successful_passes - 1 >= 1
