"""``lfdpipe evaluate generalization``: layouts, runs in parallel, failures reported, ablation specs.

The spec is ``tests/fixtures/fsm_grating_mujoco_seed0.json`` (what ``make run`` fits), with every
state's timeout cut to a second or two so that a run takes a few seconds: the tests check the
machinery (tables, figure, failures, the draw), not the skill (docs/generalization.md has the
measured results).
"""

from __future__ import annotations

import json
import math
from concurrent.futures import Executor, Future, ProcessPoolExecutor
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from lfdpipe.evaluate import generalization as G
from lfdpipe.fsm.validate import validate_document
from lfdpipe.replay.run import load_spec

FIXTURE = Path(__file__).parent / "fixtures" / "fsm_grating_mujoco_seed0.json"


def short_spec(spec, timeout_s: float = 1.5):
    """The spec with every state's timeout cut to ``timeout_s`` (a run of a few simulated seconds)."""
    return replace(spec, states=[replace(st, exit=replace(st.exit, timeout_s=timeout_s)) for st in spec.states])


@pytest.fixture(scope="module")
def spec():
    return load_spec(FIXTURE)


@pytest.fixture(scope="module")
def layouts():
    return G.draw_layouts(3, 12)


# --------------------------------------------------------------------------- the draw


def test_the_layout_draw_is_reproducible_and_independent_of_n():
    a, rej_a = G.draw_layouts(5, 3)
    b, rej_b = G.draw_layouts(5, 3)
    c, _ = G.draw_layouts(2, 3)
    assert [asdict(x.scenario) for x in a] == [asdict(x.scenario) for x in b]
    assert [x.noise_seed for x in a] == [x.noise_seed for x in b]
    assert rej_a == rej_b
    assert [asdict(x.scenario) for x in c] == [asdict(x.scenario) for x in a[:2]]  # layout i does not depend on n
    other, _ = G.draw_layouts(2, 4)
    assert asdict(other[0].scenario) != asdict(a[0].scenario)


def test_the_layout_distribution_is_wider_than_training_and_every_draw_is_valid():
    from lfdpipe.sim.scene import Scenario, VEGETABLE_LENGTH_RANGE

    tr, ev = G.training_distribution(), G.EVALUATION
    # the evaluation's support contains the training's on every drawn quantity
    assert ev.inclination_deg[0] < tr["inclination_deg"][0] and ev.inclination_deg[1] > tr["inclination_deg"][1]
    assert ev.clearance_m[0] < tr["clearance_m"][0] and ev.clearance_m[1] > tr["clearance_m"][1]
    assert ev.bowl_distance_m[0] < tr["bowl_distance_m"][0] and ev.bowl_distance_m[1] > tr["bowl_distance_m"][1]
    assert ev.grater_radius_m[0] < tr["grater_radius_m"][0] and ev.grater_radius_m[1] > tr["grater_radius_m"][1]
    assert ev.vegetable_length_m == VEGETABLE_LENGTH_RANGE
    assert ev.vegetable_mass_kg[0] < tr["vegetable_mass_kg"][0] and ev.vegetable_mass_kg[1] > tr["vegetable_mass_kg"][1]
    layouts, rejections = G.draw_layouts(16, 5)
    assert sum(rejections.values()) > 0 and all(not k.startswith("other") for k in rejections), rejections
    for lay in layouts:
        Scenario(**asdict(lay.scenario))  # the world's own checks accept every kept draw
    outside = [set(lay.outside_training()) for lay in layouts]
    assert any("inclination" in o for o in outside)
    assert any("flange distance" in o for o in outside)
    assert any("length for its type" in o for o in outside)
    feats = [lay.features() for lay in layouts]
    incl = [f["inclination_deg"] for f in feats]
    assert min(incl) < 25 or max(incl) > 55
    assert {f["vegetable"] for f in feats} == {"carrot", "zucchini", "cucumber"}
    # training ranges themselves: a layout inside every one of them reports nothing outside
    inside = G.Layout(0, layouts[0].scenario, 0, 0.05, layouts[0].start_flange_m, 1)
    assert "height" not in inside.outside_training()


# --------------------------------------------------------------------------- judging and statistics


def test_wilson_interval_matches_known_values():
    lo, hi = G.wilson_interval(0, 10)
    assert lo == 0.0 and hi == pytest.approx(0.2775, abs=1e-4)
    lo, hi = G.wilson_interval(50, 50)
    assert lo == pytest.approx(0.9287, abs=1e-4) and hi == 1.0
    lo, hi = G.wilson_interval(47, 50)
    assert lo == pytest.approx(0.8378, abs=1e-3) and hi == pytest.approx(0.9794, abs=1e-3)
    assert G.wilson_interval(0, 0) == (0.0, 1.0)


def _report(exits, n_passes=4, tip=(0.40, -0.40, 0.15), outcome="completed"):
    return {"outcome": outcome, "reason": "r", "n_passes": n_passes, "successful_passes": n_passes, "grated_g": 1.0,
            "states": [{"index": k, "exit": e} for k, e in enumerate(exits)], "end": {"tip_m": list(tip)}}


def test_completion_needs_the_passes_and_the_tip_above_the_bowl(spec, layouts):
    scenario = replace(layouts[0][0].scenario)
    bowl = scenario.bowl_position
    above = (bowl[0] + 0.02, bowl[1], bowl[2] + 0.05)
    ok = G.judge(_report(["attractor", "passes", "attractor"], tip=above), spec, scenario)
    assert ok["completed"] and ok["strict"] and ok["category"] == "completed"
    tolerated = G.judge(_report(["attractor", "passes", "timeout"], tip=above), spec, scenario)
    assert tolerated["completed"] and not tolerated["strict"] and "timed out" in tolerated["reason"]
    missed = G.judge(_report(["attractor", "passes", "attractor"], tip=(bowl[0] + 0.2, bowl[1], bowl[2] + 0.05)),
                     spec, scenario)
    assert not missed["completed"] and missed["category"] == "not above the bowl" and "20.0 cm" in missed["reason"]
    timeout = G.judge(_report(["attractor", "timeout", "attractor"], tip=above), spec, scenario)
    assert not timeout["completed"] and timeout["category"] == "passes incomplete"
    few = G.judge(_report(["attractor", "passes", "attractor"], n_passes=1, tip=above), spec, scenario)
    assert not few["completed"] and few["reason"] == "1 passes over the grater of 4"
    stopped = G.judge(_report(["attractor", "stopped"], outcome="stopped"), spec, scenario)
    assert stopped["category"] == "stopped" and stopped["reason"] == "stopped: r"
    error = G.judge(G.error_report("ValueError: boom"), spec, scenario)
    assert error["category"] == "error" and "boom" in error["reason"]


# --------------------------------------------------------------------------- runs


class _FlakyExecutor(Executor):
    """Runs tasks in this process, except that the future of the task with ``fail_seed`` fails."""

    def __init__(self, fail_seed):
        self.fail_seed = fail_seed

    def submit(self, fn, /, *args, **kwargs):
        fut = Future()
        if args[3] == self.fail_seed:
            fut.set_exception(RuntimeError("worker lost"))
        else:
            fut.set_result(fn(*args, **kwargs))
        return fut


def test_a_failing_layout_is_reported_with_its_reason_and_never_stops_the_others(spec, layouts):
    doc = short_spec(spec, 0.5).to_dict()
    good = layouts[0][0]
    tasks = [G.RunTask("amp", 0, doc, "not a scenario", None, 1),   # raises inside the worker
             G.RunTask("amp", 1, doc, good.scenario, None, 2),
             G.RunTask("amp", 2, {"schema": "broken"}, good.scenario, None, 3)]  # not a spec
    with ProcessPoolExecutor(max_workers=2) as pool:
        reports = G.evaluate_runs(tasks, pool)
    assert reports[0]["outcome"] == "error" and "AttributeError" in reports[0]["reason"]
    assert reports[1]["outcome"] in ("completed", "stopped") and reports[1]["duration_s"] > 0
    assert reports[2]["outcome"] == "error" and "ValueError" in reports[2]["reason"]
    flaky = G.evaluate_runs(tasks[1:2] + [replace(tasks[1], seed=9)], _FlakyExecutor(fail_seed=9))
    assert flaky[0]["outcome"] != "error"
    assert flaky[1]["outcome"] == "error" and flaky[1]["reason"] == "worker failed: RuntimeError: worker lost"


def test_three_layouts_produce_the_table_and_the_figure(spec, layouts, tmp_path, monkeypatch):
    import lfdpipe.replay.run as run_module
    from lfdpipe.sim.world import SimulationError

    short = short_spec(spec)
    lays, rejections = layouts
    real_run_amp = run_module.run_amp

    def run_amp(spec, scenario, params, seed=0, **kw):  # layout 2 fails in its worker (the pool forks after this)
        if seed == lays[2].noise_seed:
            raise SimulationError("forced failure while building the world")
        return real_run_amp(spec, scenario, params, seed=seed, **kw)

    monkeypatch.setattr(run_module, "run_amp", run_amp)
    specs = {"amp": short, "position_only": G.position_only_spec(short)}
    with ProcessPoolExecutor(max_workers=2) as pool:
        rows, reports, summary = G.evaluate_generalization(short, lays, ["amp", "position_only"], specs, pool)
    assert len(rows) == 6 and [r["variant"] for r in rows] == ["amp"] * 3 + ["position_only"] * 3
    for r in (rows[2], rows[5]):
        assert r["category"] == "error" and r["reason"] == "error: SimulationError: forced failure while building the world"
    assert all(r["category"] != "error" and r["duration_s"] > 0 for r in rows[:2] + rows[3:5])
    for v in ("amp", "position_only"):
        s = summary[v]
        assert s["n"] == 3 and s["passes_commanded"] == 12 and 0 <= s["ci95"][0] <= s["completion"] <= s["ci95"][1] <= 1
        assert s["failures"].get("error") == 1
    result = G.GeneralizationResult(lays, rejections, ["amp", "position_only"], rows, summary,
                                    {"spec": str(FIXTURE), "spec_behaviour_sha256": "0" * 64, "seed": 12, "n": 3,
                                     "lfdpipe_version": "t", "runs": 6, "wall_s": 1.0, "jobs": 2},
                                    reports, [(0.5, -0.2)])
    paths = G.write_outputs(result, tmp_path, "Generalisation test")
    md = paths["md"].read_text()
    assert "| amp (learned spec) | " in md and "| (c) no force control | " in md and "95 % CI" in md
    assert "error: SimulationError: forced failure" in md  # the failing layout's row names its reason
    assert md.count("\n| 0 | ") == 1 and md.count("\n| 2 | ") == 1
    csv = paths["csv"].read_text().splitlines()
    assert len(csv) == 7 and csv[0].startswith("variant,layout,")
    assert paths["figure"].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    doc = json.loads(paths["json"].read_text())
    assert doc["schema"] == G.GENERALIZATION_SCHEMA and len(doc["rows"]) == 6


def test_the_command_writes_the_report_with_provenance(spec, tmp_path):
    from lfdpipe.cli import app
    from lfdpipe.io import write_json

    from conftest import grating_pipeline

    cfg_path = grating_pipeline(tmp_path)
    write_json(tmp_path / "processed" / "fsm.json", short_spec(spec, 1.0).to_dict())
    res = CliRunner().invoke(app, ["-q", "evaluate", "generalization", "--config", str(cfg_path), "--n", "2",
                                   "--variants", "amp,fixed_stiffness", "--jobs", "2", "--seed", "3"])
    assert res.exit_code == 0, res.output
    md = (tmp_path / "reports" / "generalization.md").read_text()
    assert "2 unseen layouts (seed 3), 2 variant(s)" in md and "(b) λ fixed at 1" in md
    assert "wall" not in md and "worker" not in md  # the same runs write the same bytes on any machine
    assert (tmp_path / "reports" / "figures" / "generalization.png").exists()
    assert (tmp_path / "work" / "generalization" / "fsm_fixed_stiffness.json").exists()
    bad = CliRunner().invoke(app, ["evaluate", "generalization", "--config", str(cfg_path), "--variants", "ampp"])
    assert bad.exit_code == 1 and "--variants" in bad.output


# --------------------------------------------------------------------------- ablation specs


def test_fixed_stiffness_and_position_only_specs_are_valid(spec):
    from lfdpipe.fsm.runtime import SkillRunner, Observation

    fixed = G.fixed_stiffness_spec(spec)
    assert validate_document(fixed.to_dict())[1] == []
    for st in fixed.states:
        m = st.stiffness.map
        assert np.clip(m.offset + m.gain * np.array([-2.0, 0.0, 2.0]), m.min, m.max).tolist() == [1.0, 1.0, 1.0]
    runner = SkillRunner(fixed, 0.01)
    cmd = runner.command(Observation(np.array([0.5, 0.0, 0.5]), np.array([0.0, 1.0, 0.0, 0.0]),
                                     {"grater": (np.array([0.5, -0.1, 0.1]), np.array([1.0, 0, 0, 0])),
                                      "bowl": (np.array([0.4, -0.4, 0.07]), np.array([1.0, 0, 0, 0]))}))
    assert cmd.stiffness.tolist() == list(fixed.states[0].stiffness.base)
    assert fixed.provenance.options["ablation"] == "fixed_stiffness"

    pos = G.position_only_spec(spec)
    assert validate_document(pos.to_dict())[1] == []
    for st, orig in zip(pos.states, spec.states):
        assert "force" not in asdict(st.variables).values() and st.force == []
        assert [leg.motion for leg in st.legs] == [leg.motion for leg in orig.legs]  # the learned motions
        assert st.exit == orig.exit and st.stiffness == orig.stiffness
    assert any("force" in asdict(st.variables).values() for st in spec.states)
    assert pos.provenance.options["ablation"] == "position_only"


def test_the_base_frame_ablation_refits_every_state_and_leg_in_base(tmp_path):
    from lfdpipe.io import segmentation_from_document

    from test_fit import build_inputs

    cfg, demos, doc, aligned, crit = build_inputs(tmp_path)
    seg = segmentation_from_document(doc)
    assert any(st.frame != "base" for st in seg.states)
    spec = G.base_frame_spec(demos, seg, aligned, crit, cfg.fit, task="grating")
    assert validate_document(spec.to_dict())[1] == []
    assert [st.frame for st in spec.states] == ["base"] * len(seg.states)
    assert all(leg.orientation_frame == "base" for st in spec.states for leg in st.legs)
    # the variables are the segmentation's: force stays force, now along base z
    assert [asdict(st.variables) for st in spec.states] == [dict(st.variables) for st in seg.states]
    assert spec.provenance.options["ablation"] == "base_frame"
    base = G.base_frame_segmentation(seg, crit)
    assert all(math.isfinite(v) for st in base.states for v in st.lam.values())


# --------------------------------------------------------------------------- resuming and --scheduler

SWEEP = ["evaluate", "generalization", "--config", "pipeline.toml", "--n", "2", "--variants", "amp,fixed_stiffness",
         "--seed", "3"]


class Killed(Exception):
    """Stands for the sweep's process being killed."""


def _sweep_folder(tmp, spec):
    """A pipeline in ``tmp`` whose spec is the fixture's with 1 s timeouts; the commands run with ``tmp`` as
    the working directory, so that every path the Markdown shows is the same in every folder."""
    from conftest import grating_pipeline
    from lfdpipe.io import write_json

    grating_pipeline(tmp)
    write_json(tmp / "processed" / "fsm.json", short_spec(spec, 1.0).to_dict())
    return tmp


def _sweep(folder, *extra):
    import contextlib

    from lfdpipe.cli import app

    with contextlib.chdir(folder):
        res = CliRunner().invoke(app, [*SWEEP, *extra])
    out = {"res": res, "runs": folder / "work" / "generalization" / "runs"}
    if res.exit_code == 0:
        reports = folder / "reports"
        out.update(md=(reports / "generalization.md").read_bytes(),
                   doc=json.loads((reports / "generalization.json").read_text()))
    return out


@pytest.fixture(scope="module")
def uninterrupted(spec, tmp_path_factory):
    """The two-layout, two-variant sweep run in one go on a local pool."""
    whole = _sweep(_sweep_folder(tmp_path_factory.mktemp("whole"), spec), "--jobs", "2")
    assert whole["res"].exit_code == 0, whole["res"].output
    assert "4 runs, 0 reused from work/generalization/runs;" in whole["res"].stdout
    return whole


def test_a_killed_sweep_resumes_and_writes_the_uninterrupted_summary(spec, uninterrupted, tmp_path, monkeypatch):
    from conftest import without_keys
    from lfdpipe.sweep import ResultStore

    folder = _sweep_folder(tmp_path, spec)
    save, stored = ResultStore.save, []

    def save_then_die(self, name, identity, result):  # the process dies after its second stored run
        out = save(self, name, identity, result)
        stored.append(name)
        if len(stored) == 2:
            raise Killed
        return out

    with monkeypatch.context() as m:
        m.setattr(ResultStore, "save", save_then_die)
        killed = _sweep(folder, "--jobs", "1")
    assert isinstance(killed["res"].exception, Killed) and not (folder / "reports" / "generalization.md").exists()
    assert sorted(p.stem for p in killed["runs"].glob("*.json")) == sorted(stored)
    assert not list(killed["runs"].glob("*.tmp"))

    resumed = _sweep(folder)
    assert resumed["res"].exit_code == 0, resumed["res"].output
    assert "4 runs, 2 reused from work/generalization/runs;" in resumed["res"].stdout
    assert resumed["md"] == uninterrupted["md"]  # byte for byte
    assert without_keys(resumed["doc"]) == without_keys(uninterrupted["doc"])
    assert resumed["doc"]["provenance"]["reused"] == 2

    # a stored run of another spec, and one whose file is damaged, are run again; the others reused
    other = killed["runs"] / f"{stored[0]}.json"
    doc = json.loads(other.read_text())
    doc["identity"]["spec_behaviour_sha256"] = "0" * 64
    other.write_text(json.dumps(doc))
    (killed["runs"] / f"{stored[1]}.json").write_text('{"schema": "lfdpipe.sweep-resu')
    again = _sweep(folder)
    assert "4 runs, 2 reused from work/generalization/runs;" in again["res"].stdout
    assert again["md"] == uninterrupted["md"]
    assert json.loads(other.read_text())["identity"]["spec_behaviour_sha256"] == G.spec_sha(short_spec(spec, 1.0))

    fresh = _sweep(folder, "--fresh")
    assert "4 runs, 0 reused" in fresh["res"].stdout and fresh["md"] == uninterrupted["md"]


def test_the_run_identity_changes_with_whatever_changes_the_run(spec, layouts):
    lay = layouts[0][0]
    doc = short_spec(spec, 1.0).to_dict()
    task = G.RunTask("amp", 0, doc, lay.scenario, None, lay.noise_seed)
    same = G.run_identity(G.RunTask("amp", 0, short_spec(spec, 1.0).to_dict(), lay.scenario, None, lay.noise_seed))
    assert G.run_identity(task) == same and same["spec_behaviour_sha256"] == G.spec_sha(doc)
    from lfdpipe.replay.executor import ExecutorParams

    for changed in (replace(task, spec_doc=short_spec(spec, 1.1).to_dict()), replace(task, seed=task.seed + 1),
                    replace(task, scenario=replace(lay.scenario, vegetable_length=lay.scenario.vegetable_length + 1e-6)),
                    replace(task, params=ExecutorParams(ft_noise_n=0.2)), replace(task, variant="fixed_stiffness")):
        assert G.run_identity(changed) != same
    assert G.run_identity(replace(task, params=ExecutorParams())) == same  # None means the defaults


def test_the_sweep_on_a_dask_cluster_gives_the_local_pools_results(spec, uninterrupted, tmp_path, dask_scheduler):
    from conftest import without_keys

    on_cluster = _sweep(_sweep_folder(tmp_path, spec), "--scheduler", dask_scheduler)
    assert on_cluster["res"].exit_code == 0, on_cluster["res"].output
    assert f"on the Dask cluster at {dask_scheduler}" in on_cluster["res"].stdout
    assert "distributed" not in on_cluster["res"].stderr  # Dask's own log lines stay out of the CLI's
    assert on_cluster["md"] == uninterrupted["md"]
    assert without_keys(on_cluster["doc"]) == without_keys(uninterrupted["doc"])
    assert on_cluster["doc"]["provenance"]["jobs"] == "executor"
    assert len(list(on_cluster["runs"].glob("*.json"))) == 4  # stored on the client's side


def test_an_unreachable_scheduler_is_a_one_line_error(spec, tmp_path):
    import time

    from conftest import free_port

    address = f"tcp://127.0.0.1:{free_port()}"
    t0 = time.perf_counter()
    res = _sweep(_sweep_folder(tmp_path, spec), "--scheduler", address)["res"]
    assert res.exit_code == 1 and time.perf_counter() - t0 < 30
    assert res.stderr == f"Error: --scheduler {address}: no Dask scheduler answered within 5 s\n"
    assert "Traceback" not in res.output and not (tmp_path / "work" / "generalization" / "runs").exists()
    both = _sweep(tmp_path, "--scheduler", address, "--jobs", "2")["res"]
    assert both.exit_code == 1 and both.stderr.startswith(f"Error: --jobs 2 --scheduler {address}: give one")


class _CancellingExecutor(Executor):
    """Every future comes back cancelled (what a lost Dask scheduler does to the queued runs)."""

    def submit(self, fn, /, *args, **kwargs):
        fut = Future()
        fut.cancel()
        fut.set_running_or_notify_cancel()  # as an executor does for a cancelled future
        return fut


def test_cancelled_runs_stop_the_sweep_instead_of_becoming_error_rows(spec, layouts):
    from concurrent.futures import CancelledError

    lay = layouts[0][0]
    tasks = [G.RunTask("amp", 0, short_spec(spec, 0.5).to_dict(), lay.scenario, None, lay.noise_seed)]
    with pytest.raises(CancelledError):
        G.evaluate_runs(tasks, _CancellingExecutor())
