"""``lfdpipe evaluate table2``: the paper's Table II protocol (lfdpipe/evaluate/table2.py).

The protocol test runs a tiny schedule (one trial: a 2-pass teacher demonstration, then a ``pos``
round replaying it and a 1-pass ``amp`` round, on the same vegetable) through the CLI, once per
module; the layout, types and golden tests read its outputs. The spec is
``tests/fixtures/fsm_grating_mujoco_seed0.json`` (what ``make run`` fits).
"""

import csv
import io
import json
import pickle
import shutil
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from conftest import grating_pipeline
from lfdpipe.cli import app
from lfdpipe.config import load_config
from lfdpipe.errors import ConfigError
from lfdpipe.evaluate import table2 as T

FIXTURE = Path(__file__).parent / "fixtures" / "fsm_grating_mujoco_seed0.json"

TINY = """
[evaluate.table2]
trials = [["pos", "amp"]]
repeats = 1
seed = 3
demo_passes = 2
amp_passes = 1
"""


def pipeline(tmp_path, table2=TINY):
    path = grating_pipeline(tmp_path)
    path.write_text(path.read_text() + table2)
    (tmp_path / "processed").mkdir(exist_ok=True)
    shutil.copy(FIXTURE, tmp_path / "processed" / "fsm.json")
    return path


# ---------------------------------------------------------------------------
# Configuration


@pytest.mark.parametrize(("text", "match"), [
    ("[evaluate.table2]\nrepeat = 2\n", r"\[evaluate\.table2\] unknown key 'repeat' .*did you mean 'repeats'\?"),
    ("[evaluate.table2]\ntrials = [[\"pos\", \"imq\"]]\n", r"evaluate\.table2\.trials\[0\]: unknown mode 'imq'"),
    ("[evaluate.table2]\ntrials = [[]]\n", r"evaluate\.table2\.trials\[0\]: expected a non-empty list of modes"),
    ("[evaluate.table2]\nrepeats = 0\n", r"evaluate\.table2\.repeats: expected an integer >= 1, got 0"),
    ("[evaluate.table2]\nvegetable = \"potato\"\n", r"evaluate\.table2\.vegetable: expected 'carrot', 'zucchini'"),
])
def test_a_bad_table2_key_is_a_one_line_config_error(tmp_path, text, match):
    path = pipeline(tmp_path, text)
    with pytest.raises(ConfigError, match=match) as exc:
        load_config(path)
    assert "\n" not in str(exc.value)
    result = CliRunner().invoke(app, ["evaluate", "table2", "--config", str(path)])
    assert result.exit_code == 1
    assert result.stderr.strip().count("\n") == 0 and result.stderr.startswith(f"Error: {path}: ")


def test_the_default_schedule_is_the_papers_and_make_run_runs_it_once():
    import re

    from lfdpipe.config import GeneralizationConfig, Table2Config

    full = Table2Config()
    assert full.trials == (("pos", "imp", "imp", "imp", "imp"),) * 5 + (("amp",) * 4,)
    assert (full.repeats, full.demo_passes, full.amp_passes, full.compensate) == (3, 5, 5, True)
    assert type(full).from_dict(json.loads(json.dumps(full.to_dict()))) == full
    grating = load_config(_default_config()).evaluate
    assert grating.table2 == replace(full, repeats=1)  # make run: one repeat of the paper's six trials
    assert grating.generalization.n < GeneralizationConfig().n
    # make evaluate-full: the sections' defaults at full size
    makefile = (_default_config().parents[1] / "Makefile").read_text()
    assert re.search(r"^FULL_REPEATS \?= (\d+)$", makefile, re.M).group(1) == str(full.repeats)
    assert re.search(r"^FULL_LAYOUTS \?= (\d+)$", makefile, re.M).group(1) == str(GeneralizationConfig().n)


def _default_config():
    return Path(__file__).resolve().parents[1] / "pipelines" / "grating.toml"


# ---------------------------------------------------------------------------
# The compensation of a replayed vegetable that starts shorter than the demonstration's


def _replay(demo_length0_m=None, demo_loss=None, length=0.12):
    from lfdpipe.replay.baselines import TrajectoryReplay
    from lfdpipe.sim.scene import Scenario, grated
    from lfdpipe.sim.world import GratingWorld

    world = GratingWorld(grated(Scenario(vegetable_length=0.13), length))
    t = np.linspace(0.0, 5.0, 501)
    pos = np.tile(world.site_pose("ee")[0], (t.size, 1))
    quat = np.tile([1.0, 0.0, 0.0, 0.0], (t.size, 1))
    return world, TrajectoryReplay(world, t, pos, quat, "pos", True, demo_loss, demo_length0_m)


def test_compensation_makes_up_the_start_shortfall_after_its_ramp():
    """c(t) = L_demo(t) − L_replay(t): the demonstration's vegetable (0.13 m at its start, losing
    1 mm/s) against a replayed one 1 cm shorter at the start that has lost ``lost``."""
    demo_loss = lambda t: 0.001 * t  # noqa: E731
    _, replay = _replay(0.13, demo_loss, 0.12)
    assert replay.shortfall_m == pytest.approx(0.01)
    assert replay.compensation(0.0, 0.0) == pytest.approx(0.0)  # at rest where the recording starts
    for t, lost in ((1.0, 0.0), (2.5, 0.004), (4.0, 0.001)):
        l_demo, l_replay = 0.13 - demo_loss(t), 0.12 - lost
        assert replay.compensation(t, lost) == pytest.approx(l_demo - l_replay)
    mid = replay.compensation(0.5, 0.0) + demo_loss(0.5)
    assert 0.0 < mid < 0.01 and mid == pytest.approx(0.005)  # minimum jerk: half-way at half the ramp


def test_without_a_demonstration_length_the_compensation_is_as_before():
    demo_loss = lambda t: 0.002 * t  # noqa: E731
    _, replay = _replay(None, demo_loss, 0.12)
    assert replay.shortfall_m == 0.0
    assert replay.compensation(3.0, 0.01) == pytest.approx(0.01 - 0.006)


def test_the_compensated_target_moves_down_the_grater_normal():
    world, replay = _replay(0.13, None, 0.12)
    seen = []
    replay.law.torques = lambda data, cmd, *args: (seen.append(cmd.pos.copy()), np.zeros(7))[1]
    world.step_count = int(round(2.0 / world.dt))  # t = 2 s: past the ramp
    replay(world)
    normal = world.site_pose("grater_frame")[1][:, 2]
    np.testing.assert_allclose(seen[0], replay.target(2.0)[0] - 0.01 * normal, atol=1e-12)


def test_a_grated_scenario_is_the_same_world_with_a_shorter_vegetable():
    import dataclasses

    from lfdpipe.sim.process import MIN_LENGTH
    from lfdpipe.sim.scene import Scenario, ScenarioError, grated
    from lfdpipe.sim.world import GratingWorld

    fresh = Scenario(vegetable_length=0.13)
    short = grated(fresh, 0.06)  # below the fresh vegetables' 0.10 m
    assert short.vegetable_length == 0.06
    assert dataclasses.replace(fresh, vegetable_length=0.1) != short
    assert {f.name: getattr(short, f.name) for f in dataclasses.fields(short) if f.name != "vegetable_length"} == \
        {f.name: getattr(fresh, f.name) for f in dataclasses.fields(fresh) if f.name != "vegetable_length"}
    assert GratingWorld(short).process.length0 == 0.06
    with pytest.raises(ScenarioError, match=r"grated: vegetable length 0\.03 m is outside \[0\.04, 0\.13\] m"):
        grated(fresh, MIN_LENGTH - 0.01)
    with pytest.raises(ScenarioError, match="outside"):
        grated(fresh, 0.14)


# ---------------------------------------------------------------------------
# Pieces without simulation


def test_the_papers_summary_is_its_text_and_its_rows():
    p = T.paper_summary()
    assert (p["pos"]["sp_ratio"]["mean"], p["pos"]["sp_ratio"]["sd"], p["pos"]["sp_ratio"]["source"]) == \
        (12.0, 10.95, "text")
    assert p["pos"]["sp_ratio"]["rows_mean"] == pytest.approx(12.0)  # the rows agree with the text
    assert p["pos"]["sp_ratio"]["rows_sd"] == pytest.approx(10.954, abs=1e-3)
    assert p["pos"]["grams"]["rows_mean"] == pytest.approx(0.80) and p["pos"]["grams"]["mean"] == 0.80
    assert (p["imp"]["sp_ratio"]["mean"], p["imp"]["sp_ratio"]["sd"]) == (52.5, 25.16)
    assert p["imp"]["sp_ratio"]["rows_mean"] == pytest.approx(48.75)  # 16 printed imp rounds
    assert p["amp"]["sp_ratio"]["mean"] == pytest.approx(90.0) and p["amp"]["sp_ratio"]["source"] == "Table II rows"
    assert p["gcp"]["sp_ratio"]["mean"] == 100.0
    for trial in T.PAPER_TRIALS:  # the transcription: w_ratio is Σ Δw (D_i and rounds) over w_init
        grated = trial["delta_w"] + sum(dw for _, dw, _ in trial["rounds"])
        assert 100 * grated / trial["w_init"] == pytest.approx(trial["w_ratio"], abs=0.01)
        h = 100 * (trial["h_init"] - trial["h_fin"]) / trial["h_init"]
        if trial is T.PAPER_TRIALS[4]:  # as printed: 13.2 → 9.7 cm is 26.52 %, the paper says 26.92 %
            assert h == pytest.approx(26.52, abs=0.01)
        else:
            assert h == pytest.approx(trial["h_ratio"], abs=0.05)


def _fake_trial(repeat, sp_pos, grams_pos, sp_amp):
    def row(label, mode, sp, grams, n=5):
        return {"label": label, "mode": mode, "sp": sp, "passes_performed": n, "sp_ratio_pct": 100 * sp / n,
                "delta_w_g": grams, "outcome": "completed", "failures": {
                    **{c: 0 for c in T.FAILURE_COLUMNS}, "incomplete slicing": n - sp}}
    rows = [row("D1", "gcp", 5, 6.0), row("R1", "pos", sp_pos, grams_pos), row("R2", "amp", sp_amp, 4.0)]
    return {"repeat": repeat, "rows": rows, "summary": {"w_ratio_pct": 20.0 + repeat, "h_ratio_pct": 30.0}}


def test_the_summary_is_the_mean_and_sd_across_repeats_of_each_repeats_mean():
    trials = [_fake_trial(1, 1, 0.5, 5), _fake_trial(1, 3, 1.5, 4), _fake_trial(2, 0, 0.0, 5)]
    s = T.summarize(trials)
    assert s["modes"] == ["gcp", "pos", "amp"]
    assert s["per_repeat"]["1"]["pos"]["sp_ratio_mean"] == pytest.approx(40.0)
    assert s["per_repeat"]["1"]["pos"]["sp_ratio_sd"] == pytest.approx(np.std([20, 60], ddof=1))
    assert s["across_repeats"]["pos"]["sp_ratio"] == {"mean": pytest.approx(20.0),
                                                      "sd": pytest.approx(np.std([40, 0], ddof=1)), "repeats": 2}
    assert s["pooled"]["pos"]["rounds"] == 3 and s["pooled"]["pos"]["sp_ratio_mean"] == pytest.approx(80 / 3)
    assert s["failures"]["pos"]["incomplete slicing"] == 4 + 2 + 5 and s["failures"]["pos"]["successful"] == 4
    assert s["trials"]["w_ratio_pct"]["mean"] == pytest.approx(21.5)
    assert s["ordering"]["modes"] == ["amp", "pos"] and s["ordering"]["amp>imp>pos"] is False
    json.dumps(s, allow_nan=False)  # JSON-safe: None, never NaN, for an SD of one value


def test_repeats_and_trials_draw_from_independent_seeds(tmp_path):
    cfg = load_config(_default_config())
    one = T.plan_protocol(cfg, repeats=1, seed=5)
    three = T.plan_protocol(cfg, repeats=3, seed=5)
    assert [p.seed.spawn_key for p in one] == [p.seed.spawn_key for p in three[:6]]  # repeat 1 is repeat 1
    assert len({p.seed.spawn_key for p in three}) == 18
    root = np.random.SeedSequence(5)
    assert three[7].seed.generate_state(4).tolist() == root.spawn(2)[1].spawn(2)[1].generate_state(4).tolist()
    assert all(p.spec is None for p in three)  # no spec given: the amp trial would refuse to run
    plan = pickle.loads(pickle.dumps(three[7]))  # a trial crosses to a worker process (or a Dask worker)
    assert plan.seed.spawn_key == (1, 1) and plan.modes == ("pos", "imp", "imp", "imp", "imp")


def test_amp_runs_the_evaluation_pass_count():
    from lfdpipe.replay.run import load_spec

    spec = load_spec(FIXTURE)
    passes = next(s for s in spec.states if s.exit.kind == "passes")
    five = next(s for s in T.with_passes(spec, 5).states if s.exit.kind == "passes")
    assert (five.exit.passes, five.exit.timeout_s) == (5, passes.exit.timeout_s)  # demonstrated up to 6
    ten = next(s for s in T.with_passes(spec, 10).states if s.exit.kind == "passes")
    assert ten.exit.timeout_s == pytest.approx(passes.exit.timeout_s * 10 / max(passes.demonstrated.passes))
    assert T.with_passes(spec, 0) is spec


# ---------------------------------------------------------------------------
# The protocol on a tiny schedule


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("table2")
    path = pipeline(tmp)
    result = CliRunner().invoke(app, ["evaluate", "table2", "--config", str(path), "--out", str(tmp / "full")])
    assert result.exit_code == 0, result.stderr + result.stdout
    assert not (tmp / "reports").exists()  # --out: beside the pipeline's reports, never over them
    reports = tmp / "full"
    return {"stdout": result.stdout, "reports": reports, "doc": json.loads((reports / "table2.json").read_text())}


def test_the_tiny_protocol_writes_every_output(tiny):
    r = tiny["reports"]
    for name in ("table2.md", "table2.csv", "table2.json", "figures/table2.png", "figures/table2_failures.png"):
        assert (r / name).stat().st_size > 0, name
    assert not list(r.rglob("*.tmp")) and not list(r.rglob("*.mcap"))
    for mode in ("gcp", "pos", "amp"):
        assert any(line.startswith(f"{mode}: SP_ratio ") for line in tiny["stdout"].splitlines())
    prov = tiny["doc"]["provenance"]
    assert prov["schedule"] == [["pos", "amp"]] and prov["seed"] == 3 and prov["repeats"] == 1
    assert len(prov["spec_behaviour_sha256"]) == 64 and prov["amp_passes"] == 1
    assert tiny["doc"]["trials"][0]["seed"] == {"entropy": 3, "spawn_key": [0, 0]}
    assert prov["wall_s"] > 0 and prov["jobs"] == 1  # one trial: one worker, whatever the cores
    md = (r / "table2.md").read_text()
    assert "wall" not in md and "job" not in md and "--out" in md  # the same inputs, the same bytes anywhere


def test_the_tiny_protocol_has_the_papers_columns_and_layout(tiny):
    md = (tiny["reports"] / "table2.md").read_text()
    table = md.split("## Table II, repeat 1\n\n", 1)[1].split("\n\n", 1)[0].splitlines()
    assert table[0] == "| " + " | ".join(T.TABLE_COLUMNS) + " |"
    assert table[0] == ("| Type | Control | w_init [g] | Δw [g] | w_fin [g] | w_ratio [%] | h_init [cm] | "
                        "h_fin [cm] | h_ratio [%] | SP | SP_ratio [%] |")
    cells = [[c.strip() for c in line.strip("|").split("|")] for line in table[2:]]
    assert cells[0][0].startswith("**Trial 1**") and all(c == "" for c in cells[0][1:])
    assert [c[:2] for c in cells[1:]] == [["D1", "gcp"], ["R1", "pos"], ["R2", "amp"]]
    d, rounds = cells[1], cells[2:]
    assert all(float(x) >= 0 for x in d[2:9]) and int(d[9]) <= 2 and 0 <= float(d[10]) <= 100
    for r in rounds:  # a round has only Δw, SP and SP_ratio, as in the paper
        assert r[2] == r[4] == r[5] == r[6] == r[7] == r[8] == ""
        float(r[3]), int(r[9]), float(r[10])

    rows = list(csv.DictReader(io.StringIO((tiny["reports"] / "table2.csv").read_text())))
    assert tuple(rows[0]) == T.CSV_COLUMNS and [r["type"] for r in rows] == ["D1", "R1", "R2"]
    d = rows[0]
    w_init, w_fin, dw = float(d["w_init_g"]), float(d["w_fin_g"]), [float(r["delta_w_g"]) for r in rows]
    assert 40 < w_init < 120 and w_fin < w_init
    assert float(d["w_ratio_pct"]) == pytest.approx(100 * sum(dw) / w_init, abs=1e-3)  # Σ Δw over w_init
    h_init, h_fin = float(d["h_init_cm"]), float(d["h_fin_cm"])
    assert float(d["h_ratio_pct"]) == pytest.approx(100 * (h_init - h_fin) / h_init, abs=1e-3)
    assert h_fin == pytest.approx(float(rows[-1]["length_after_cm"]))
    for r, performed in zip(rows, (2, 2, 1)):
        assert int(r["passes_performed"]) == performed
        assert float(r["sp_ratio_pct"]) == pytest.approx(100 * int(r["sp"]) / performed)
        assert r["w_init_g"] == "" or r is d
    # every round starts on the vegetable the previous one left
    assert [r["length_before_cm"] for r in rows[1:]] == [r["length_after_cm"] for r in rows[:-1]]

    trial = tiny["doc"]["trials"][0]
    for row in trial["rows"]:
        assert isinstance(row["sp"], int) and isinstance(row["delta_w_g"], float)
        assert isinstance(row["passes_performed"], int) and set(row["failures"]) == set(T.FAILURE_COLUMNS)
    assert trial["rows"][1]["start_shortfall_m"] == pytest.approx(
        trial["rows"][0]["length_before_m"] - trial["rows"][0]["length_after_m"], abs=1e-5)


def test_golden_summary_of_the_tiny_protocol(tiny, golden):
    """Integers exact; grams within 0.1 g, ratios within 0.5 %-points, lengths within 0.1 cm (the
    simulation is deterministic; the tolerances allow another CPU's floating point)."""
    doc = tiny["doc"]
    trial = doc["trials"][0]
    obtained = {
        "vegetable": trial["vegetable"]["type"], "setup_index": trial["setup_index"],
        "rows": [{"label": r["label"], "mode": r["mode"], "sp": r["sp"], "passes_performed": r["passes_performed"],
                  "passes_detected": r["passes_detected"], "outcome": r["outcome"],
                  "delta_w_g": round(r["delta_w_g"], 3)} for r in trial["rows"]],
        "trial": {k: round(v, 3) for k, v in trial["summary"].items()},
        "modes": {m: {"sp_ratio": round(doc["summary"]["across_repeats"][m]["sp_ratio"]["mean"], 3),
                      "grams": round(doc["summary"]["across_repeats"][m]["grams"]["mean"], 3)}
                  for m in doc["summary"]["modes"]},
    }
    golden("table2_tiny", obtained, {"delta_w_g": 0.1, "grams": 0.1, "grated_g": 0.1, "broken_g": 0.1,
                                     "w_init_g": 0.1, "w_fin_g": 0.1, "w_ratio_pct": 0.5, "h_ratio_pct": 0.5,
                                     "h_init_cm": 0.1, "h_fin_cm": 0.1, "sp_ratio": 1e-9})


# ---------------------------------------------------------------------------
# Resuming a stopped protocol, and running it on a Dask cluster (two 1-pass trials with a pos round)

TWO = """
[evaluate.table2]
trials = [["pos"], ["pos"]]
repeats = 1
seed = 3
demo_passes = 1
amp_passes = 1
"""
PROTOCOL = ["evaluate", "table2", "--config", "pipeline.toml", "--out", "out"]


class Killed(Exception):
    """Stands for the protocol's process being killed."""


def _protocol(folder, *extra):
    """The command run with ``folder`` as the working directory (every path the Markdown shows is then
    the same in every folder)."""
    import contextlib

    with contextlib.chdir(folder):
        res = CliRunner().invoke(app, [*PROTOCOL, *extra])
    out = {"res": res, "trials": folder / "work" / "table2" / "trials"}
    if res.exit_code == 0:
        out.update(md=(folder / "out" / "table2.md").read_bytes(),
                   doc=json.loads((folder / "out" / "table2.json").read_text()))
    return out


@pytest.fixture(scope="module")
def two_trials(tmp_path_factory):
    """The two-trial protocol run in one go on a local pool."""
    folder = tmp_path_factory.mktemp("whole")
    pipeline(folder, TWO)
    whole = _protocol(folder, "--jobs", "2")
    assert whole["res"].exit_code == 0, whole["res"].output
    assert "2 trials, 0 reused from work/table2/trials;" in whole["res"].stdout
    assert sorted(p.name for p in whole["trials"].iterdir()) == ["r001_t01.json", "r001_t02.json"]
    return whole


def test_a_killed_protocol_resumes_and_writes_the_uninterrupted_table(two_trials, tmp_path, monkeypatch):
    from conftest import without_keys
    from lfdpipe.sweep import ResultStore

    pipeline(tmp_path, TWO)
    save = ResultStore.save

    def save_then_die(self, name, identity, result):  # the process dies after its first stored trial
        save(self, name, identity, result)
        raise Killed

    with monkeypatch.context() as m:
        m.setattr(ResultStore, "save", save_then_die)
        killed = _protocol(tmp_path, "--jobs", "1")
    assert isinstance(killed["res"].exception, Killed) and not (tmp_path / "out" / "table2.md").exists()
    assert [p.name for p in killed["trials"].iterdir()] == ["r001_t01.json"]

    resumed = _protocol(tmp_path)
    assert resumed["res"].exit_code == 0, resumed["res"].output
    assert "2 trials, 1 reused from work/table2/trials;" in resumed["res"].stdout
    assert resumed["md"] == two_trials["md"]  # byte for byte
    assert without_keys(resumed["doc"]) == without_keys(two_trials["doc"])
    assert resumed["doc"]["provenance"]["reused"] == 1

    (killed["trials"] / "r001_t02.json").write_text("{\"schema\": ")  # a damaged file is run again
    again = _protocol(tmp_path)
    assert "2 trials, 1 reused" in again["res"].stdout and again["md"] == two_trials["md"]


def test_a_trials_identity_is_its_plan_whatever_the_number_of_repeats():
    from lfdpipe.replay.run import load_spec

    cfg = load_config(_default_config())
    spec = T.with_passes(load_spec(FIXTURE), 5)
    one, three = T.plan_protocol(cfg, spec=spec, repeats=1), T.plan_protocol(cfg, spec=spec, repeats=3)
    assert [T.trial_identity(p) for p in one] == [T.trial_identity(p) for p in three[:6]]  # a longer run reuses
    assert [T.trial_name(p) for p in three[5:7]] == ["r001_t06", "r002_t01"]
    ids = [T.trial_identity(p) for p in three]
    assert len({json.dumps(i, sort_keys=True) for i in ids}) == 18
    amp = three[5]
    assert T.trial_identity(amp)["spec_behaviour_sha256"] and T.trial_identity(three[0])["spec_behaviour_sha256"] is None
    for changed in (replace(amp, spec=T.with_passes(load_spec(FIXTURE), 4)), replace(amp, compensate=False),
                    replace(amp, seed=T.child_seed(np.random.SeedSequence(4), 0, 5)), replace(amp, demo_passes=4),
                    replace(amp, ingest=replace(amp.ingest, rate_hz=50.0))):
        assert T.trial_identity(changed) != T.trial_identity(amp)


def test_the_protocol_on_a_dask_cluster_gives_the_local_pools_table(two_trials, tmp_path, dask_scheduler):
    from conftest import without_keys

    pipeline(tmp_path, TWO)
    stored = tmp_path / "work" / "table2" / "trials"
    stored.mkdir(parents=True)  # trial 1 as the local pool left it (in another folder): the cluster runs trial 2
    shutil.copy(two_trials["trials"] / "r001_t01.json", stored)
    on_cluster = _protocol(tmp_path, "--scheduler", dask_scheduler)
    assert on_cluster["res"].exit_code == 0, on_cluster["res"].output
    assert "2 trials, 1 reused from work/table2/trials; " in on_cluster["res"].stdout
    assert f"on the Dask cluster at {dask_scheduler}" in on_cluster["res"].stdout
    assert on_cluster["md"] == two_trials["md"]
    assert without_keys(on_cluster["doc"]) == without_keys(two_trials["doc"])
    assert on_cluster["doc"]["provenance"]["jobs"] == "executor" and len(list(on_cluster["trials"].iterdir())) == 2


def test_a_malformed_scheduler_address_is_a_one_line_error(tmp_path):
    pipeline(tmp_path, TWO)
    res = _protocol(tmp_path, "--scheduler", "nope://host:1")["res"]
    assert res.exit_code == 1 and "Traceback" not in res.output
    assert res.stderr.startswith("Error: --scheduler nope://host:1: not a Dask scheduler address (unknown address"
                                 " scheme 'nope'") and res.stderr.count("\n") == 1
