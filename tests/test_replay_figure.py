"""The replay figure (``lfdpipe replay-figure``) of a short recorded amp run.

One simulation per module (seed-7 setup 3, the fixture spec with its states cut to 5, 2.5 and
0.5 s: the reach ends just above the grater, the passes state touches it and strokes for 2 s,
8 s simulated in all), recorded twice: with the default rig, and with a wrist-frame wrench and no
``/tf_static`` (the tip is then the flange). The extraction (:func:`replay_series`) is checked on
its own against the run's report and against the raw topics; the drawing on the PNG it writes.
"""

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from lfdpipe.cli import app
from lfdpipe.errors import InputError
from lfdpipe.fsm.validate import validate_document
from lfdpipe.replay.executor import ExecutorParams, SpecExecutor
from lfdpipe.replay.recording import ExecutorSampler, record_run
from lfdpipe.replay.run import Setup, mounted_tcp
from lfdpipe.report.replay_figure import replay_figure, replay_series
from lfdpipe.sim.record import RigConfig
from lfdpipe.sim.world import GratingWorld

from ingest.mcap_fixtures import write_recording

FIXTURE = Path(__file__).parent / "fixtures" / "fsm_grating_mujoco_seed0.json"
TIMEOUTS_S = (5.0, 2.5, 0.5)


def short_doc() -> dict:
    doc = json.loads(FIXTURE.read_text())
    for st, timeout in zip(doc["states"], TIMEOUTS_S):
        st["exit"]["timeout_s"] = timeout
    return doc


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """The short run: (folder, recording, recording without tcp and with an ``ee`` wrench, spec file, world)."""
    folder = tmp_path_factory.mktemp("replayfig")
    spec_file = folder / "fsm_short.json"
    spec_file.write_text(json.dumps(short_doc()))
    spec, problems = validate_document(short_doc())
    assert not problems
    scenario = Setup(7, 3).scenario()
    world = GratingWorld(scenario)
    executor = SpecExecutor(spec, world, ExecutorParams(), np.random.default_rng(1),
                            tcp_offset_m=mounted_tcp(scenario))
    sampler = ExecutorSampler(world, executor)
    while not executor.done and world.time < sum(TIMEOUTS_S) + 1.0:
        world.step(executor)
        sampler(world, executor)
    assert executor.done
    info = {"mode": "amp", "setup": {"seed": 7, "index": 3}, "spec": str(spec_file)}
    rec = record_run(folder / "short_amp.mcap", world, sampler, None, 1, info=info)
    bare = record_run(folder / "bare_amp.mcap", world, sampler,
                      replace(RigConfig(), tcp_topic=None, wrench_frame="ee"), 1, info=info)
    return folder, rec, bare, spec_file, world, executor


@pytest.fixture(scope="module")
def series(run):
    return replay_series(run[1])


def test_the_series_has_the_run_states_on_one_clock(run, series):
    _folder, _rec, _bare, _spec, world, executor = run
    n = series.t.size
    assert n == pytest.approx(100 * world.time, abs=2) and np.allclose(np.diff(series.t), 0.01)
    for name in ("force_n", "desired_force_n", "tip_height_m", "stroke_m", "state_index", "tip_height_worn_m"):
        assert getattr(series, name).shape == (n,), name
    assert series.stiffness.shape == (n, 3)
    assert [(s.index, s.name, s.frame) for s in series.states] == [(0, "reach", "grater"), (1, "passes", "grater"),
                                                                   (2, "reach", "bowl")]
    visits = executor.log.states
    assert [s.start_s for s in series.states] == pytest.approx([v.t_enter for v in visits], abs=0.011)
    assert all(a.end_s == b.start_s for a, b in zip(series.states, series.states[1:]))
    # the state index per sample runs 0, 1, 2 in order, each from its span's start
    assert np.all(np.diff(series.state_index) >= 0) and set(series.state_index) == {0, 1, 2}
    assert series.t[np.argmax(series.state_index == 1)] == pytest.approx(series.states[1].start_s, abs=0.011)
    # the legs' names come from the spec the recording names
    assert [(g.state, g.name) for g in series.legs][:2] == [(0, "reach"), (1, "stroke")]
    assert series.spec.endswith("fsm_short.json")


def test_forces_press_into_the_grater_as_desired(series):
    """F_z in the grater frame is the force the tool applies: < 0 (into the surface) while it grates,
    and it follows the desired force there; the desired force exists only in the force state."""
    passes = series.state_index == 1
    assert np.all(np.isnan(series.desired_force_n[~passes]))
    touch = passes & (series.desired_force_n < -1.0)
    assert touch.sum() > 150  # 1.5 s of the 2.5 s state at 100 Hz
    assert np.median(series.force_n[touch]) < -5.0
    assert np.median(np.abs(series.force_n[touch] - series.desired_force_n[touch])) < 1.0
    assert np.all(np.abs(series.force_n[series.t < 3.0]) < 1.0)  # nothing touched before
    # stiffness: a factor in (0, 1] on position axes; none on the force axis (z in the grater) while grating
    assert np.all(np.isnan(series.stiffness[touch, 2])) and not np.isnan(series.stiffness[touch, :2]).any()
    k = series.stiffness[~np.isnan(series.stiffness)]
    assert np.all((k > 0) & (k <= 1))


def test_the_tip_is_on_the_surface_while_grating_and_the_pass_is_marked(run, series):
    touch = (series.state_index == 1) & (series.desired_force_n < -1.0)
    assert np.all(np.abs(series.tip_height_m[touch]) < 0.02)
    assert series.tip_height_m[0] > 0.2  # the start: well above the grater
    assert np.ptp(series.stroke_m[touch]) > 0.03  # the stroke moves along the grater's x
    assert series.tcp_offset_m == pytest.approx(mounted_tcp(Setup(7, 3).scenario()))
    world = run[4]
    assert [(p.index, p.outcome) for p in series.passes] == [(p.index, p.outcome) for p in world.process.passes]
    assert len(series.passes) >= 1
    # the worn tip is higher by the length grated off: 0 before the first pass, growing through it
    lift = series.tip_height_worn_m - series.tip_height_m
    assert np.all(lift[series.t < series.passes[0].t_start] == 0) and lift[-1] > 0.001
    assert series.vegetable["type"] == "zucchini" and series.metrics["n_passes"] == len(series.passes)


def test_a_wrist_frame_wrench_gives_the_same_force_and_no_tcp_the_flange(run, series):
    bare = replay_series(run[2])
    assert bare.tcp_offset_m is None
    assert np.median(np.abs(bare.force_n - series.force_n)) < 0.3  # the same force, other noise draws
    np.testing.assert_allclose(bare.desired_force_n, series.desired_force_n, atol=1e-3)  # mocap noise only
    touch = (series.state_index == 1) & (series.desired_force_n < -1.0)
    assert np.all(bare.tip_height_m[touch] - series.tip_height_m[touch] > 0.1)


def test_replay_figure_writes_a_png(run, tmp_path):
    from PIL import Image

    out = replay_figure(run[1], tmp_path / "fig" / "replay.png")
    assert out == tmp_path / "fig" / "replay.png"
    assert 30_000 < out.stat().st_size < 400_000
    with Image.open(out) as im:
        assert im.format == "PNG" and im.size == (1320, 902)
    assert list(out.parent.iterdir()) == [out]  # written atomically: no temporary file left


def test_the_cli_draws_the_figure_and_refuses_a_teacher_recording_in_one_line(run, tmp_path):
    folder, rec, _bare, spec_file, *_ = run
    result = CliRunner().invoke(app, ["replay-figure", "--recording", str(rec), "--out", str(tmp_path / "f.png"),
                                      "--spec", str(spec_file)])
    assert result.exit_code == 0, result.output
    assert result.output.strip() == f"wrote {tmp_path / 'f.png'}"
    demo = write_recording(tmp_path / "demo.mcap")
    result = CliRunner().invoke(app, ["replay-figure", "--recording", str(demo), "--out", str(tmp_path / "g.png")])
    assert result.exit_code == 1
    assert result.output.strip() == (f"Error: {demo}: no /replay/state topic: not a replay recording (write one"
                                     " with `lfdpipe replay --record`)")
    assert "Traceback" not in result.output and not (tmp_path / "g.png").exists()
    (tmp_path / "text.mcap").write_text("hi\n")
    result = CliRunner().invoke(app, ["replay-figure", "--recording", str(tmp_path / "text.mcap"), "-o",
                                      str(tmp_path / "h.png")])
    assert result.exit_code == 1 and len(result.output.strip().splitlines()) == 1
    assert result.output.startswith(f"Error: {tmp_path / 'text.mcap'}: not a readable MCAP recording")


def test_a_spec_of_another_run_is_refused(run, tmp_path):
    doc = short_doc()
    doc["states"][1], doc["states"][2] = doc["states"][2], doc["states"][1]
    for k, st in enumerate(doc["states"]):
        st["index"] = k
    assert not validate_document(doc)[1]
    other = tmp_path / "other.json"
    other.write_text(json.dumps(doc))
    with pytest.raises(InputError, match=r"other\.json: state 1 is 'reach', but .*short_amp\.mcap ran 'passes'"
                                         r" there: not the spec of this run"):
        replay_series(run[1], other)
