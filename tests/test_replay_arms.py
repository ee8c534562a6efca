"""Replaying a skill of several arms: the coupling at run time, the two-arm executor, the baselines, the evaluation."""

import json
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from lfdpipe.fsm import spec as S
from lfdpipe.fsm.runtime import Observation, SkillRunner

GOLDEN = Path(__file__).resolve().parent / "golden"


def _linear_gmm(inputs, outputs, A, b, in_sd=5.0, noise=1e-3) -> S.Gmm:
    """One Gaussian whose conditional mean is exactly ``A x + b`` (x ~ N(0, in_sd² I))."""
    A = np.asarray(A, float)
    S_in = in_sd**2 * np.eye(3)
    cov = np.block([[S_in, S_in @ A.T], [A @ S_in, A @ S_in @ A.T + noise * np.eye(3)]])
    mean = np.concatenate([np.zeros(3), np.asarray(b, float)])
    return S.Gmm(inputs=inputs, outputs=outputs, priors=[1.0], means=[mean.tolist()], covariances=[cov.tolist()])


@pytest.fixture
def grating_spec():
    return S.FsmSpec.from_dict(json.loads((GOLDEN / "fsm_grating_seed11.json").read_text()))


@pytest.fixture(scope="module")
def stirring_spec():
    """The ArmsSpec `make stirring` fitted (phase 1: the right arm stirs, the left holds the bowl)."""
    return S.ArmsSpec.from_dict(json.loads((GOLDEN / "fsm_stirring_right.json").read_text()))


def test_a_coupled_state_commands_the_gmr_of_the_measured_active_force(grating_spec):
    """A known linear coupling F_P = A F_A (in the bowl's frame, the state's frame is the grater's, both
    rotated): the command's force on the state's force axis is exactly that, turned into the state's frame,
    and the stiffness factor the mapped λ_P = B F_A + c, turned into the state's frame; the state's own
    force profile and λ model are not used."""
    spec = grating_spec
    k = next(st.index for st in spec.states if st.force)  # the passes state (force on z, frame grater)
    rng = np.random.default_rng(3)
    A = rng.normal(0.0, 0.7, (3, 3))
    B, c = rng.normal(0.0, 0.05, (3, 3)), np.array([0.2, -0.4, 0.9])
    coupling = S.PassiveCoupling(active="other", passive="me", state=k, frame="bowl",
                                 force=_linear_gmm(["F_A_x", "F_A_y", "F_A_z"], ["F_P_x", "F_P_y", "F_P_z"], A, [0, 0, 0]),
                                 stiffness=_linear_gmm(["F_A_x", "F_A_y", "F_A_z"], ["K_P_x", "K_P_y", "K_P_z"], B, c))
    q_g = Rotation.from_euler("xyz", [0.2, -0.1, 0.7])
    q_b = Rotation.from_euler("xyz", [-0.3, 0.25, 2.0])
    wxyz = lambda r: np.roll(r.as_quat(), 1)  # noqa: E731
    objects = {"grater": (np.array([0.5, 0.0, 0.1]), wxyz(q_g)), "bowl": (np.array([0.4, 0.2, 0.0]), wxyz(q_b))}
    f_a = np.array([3.0, -4.0, 1.5])  # sensed on the active arm, base
    obs = Observation(ee_pos=np.array([0.52, 0.01, 0.14]), ee_quat=np.array([0.0, 1.0, 0.0, 0.0]), objects=objects,
                      forces={"other": f_a})
    coupled, plain = (SkillRunner(spec, 0.01, couplings=cs, passive_law="hybrid") for cs in ([coupling], []))
    for r in (coupled, plain):
        r.state = k
    cmd, own = coupled.command(obs), plain.command(obs)
    R_g, R_b = q_g.as_matrix(), q_b.as_matrix()
    f_p_base = R_b @ (A @ (R_b.T @ f_a))
    want_force = np.where(cmd.force_axes, R_g.T @ f_p_base, 0.0)
    assert cmd.force_axes.tolist() == [False, False, True]
    np.testing.assert_allclose(cmd.force, want_force, rtol=1e-9, atol=1e-9)
    assert abs(cmd.force[2] - own.force[2]) > 0.1  # not the state's own profile
    mp = spec.states[k].stiffness.map
    lam = B @ (R_b.T @ f_a) + c
    factor_b = np.clip(mp.offset + mp.gain * lam, mp.min, mp.max)
    M = R_g.T @ R_b
    np.testing.assert_allclose(cmd.stiffness_factor, (M * M) @ factor_b, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(cmd.stiffness, np.asarray(spec.states[k].stiffness.base) * cmd.stiffness_factor)
    # the motion is the spec's either way
    np.testing.assert_allclose(cmd.pos, own.pos)
    blind = SkillRunner(spec, 0.01, couplings=[coupling])
    blind.state = k
    with pytest.raises(KeyError, match="sensed force of arm 'other'"):
        blind.command(Observation(ee_pos=obs.ee_pos, ee_quat=obs.ee_quat, objects=objects))
    # the HRI paper's passive law (the default): the pose where the state began held on every axis, the same
    # stiffness factor, the coupling's whole force as feed-forward (no force axis); ends when released
    hold = SkillRunner(spec, 0.01, couplings=[coupling])
    hold.state = k
    first = hold.command(obs)
    assert first.force_axes.tolist() == [False, False, False]
    np.testing.assert_allclose(first.force, R_g.T @ f_p_base, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(first.stiffness_factor, cmd.stiffness_factor, rtol=1e-12)
    np.testing.assert_allclose(first.pos, obs.ee_pos)
    moved = Observation(ee_pos=obs.ee_pos + 0.03, ee_quat=obs.ee_quat, objects=objects, forces={"other": -f_a})
    later = hold.command(moved)
    np.testing.assert_allclose(later.pos, obs.ee_pos)                       # still where the state began
    np.testing.assert_allclose(later.force, -first.force, rtol=1e-9, atol=1e-9)   # F_P follows F_A (linear, b = 0)
    hold.exit_held = hold.released = True
    hold.command(moved)
    assert hold.state == k                                                   # held: the release waits
    hold.exit_held = False
    hold.command(moved)
    assert hold.history[-1] == (k, "released") and hold.state != k
    with pytest.raises(ValueError, match="passive_law"):
        SkillRunner(spec, 0.01, passive_law="stiff")


def _setup(index: int):
    from lfdpipe.evaluate.bimanual import draw_setups

    return draw_setups(index + 1, 1015, "right")[index]


def test_both_arms_run_the_spec_on_an_unseen_setup_the_gripper_closes_on_the_rim_and_the_coupling_runs(stirring_spec):
    """Setup 2 of the evaluation's draws: the passive arm's reach ends at the rim, the gripper closes
    there (weld on), its coupled state runs with the grasp as contact, both machines finish, no MuJoCo
    warning (a warning raises in the world, reported as ``error``)."""
    from lfdpipe.replay.arms import replay_arms

    r = replay_arms(stirring_spec, _setup(2), seed=0, mode="coupled")
    assert r["error"] == ""
    assert r["grasped"] and r["grasp_distance_m"] < 0.02 and r["grasp_opened_s"] > r["grasp_closed_s"]
    assert r["completed"], r["arms"]
    left = r["arms"]["left"]["states"]
    assert [s["name"] for s in left] == ["contact" if i == 1 else "reach" for i in range(3)]
    assert left[1]["t_enter"] <= r["grasp_opened_s"] <= left[1]["t_exit"] + 0.01  # opened as it left the state
    assert r["hold_s"] == pytest.approx(left[1]["t_exit"] - left[1]["t_enter"], abs=1e-9)
    assert r["stir_duration_s"] == pytest.approx(r["duration_s"] - left[1]["t_enter"], abs=0.01)  # to the end
    assert r["peak_force_passive_n"] > 3.0  # it holds the 0.5 kg bowl


def test_the_spec_of_one_arm_or_the_wrong_passive_arm_is_refused(stirring_spec):
    import dataclasses

    from lfdpipe.replay.arms import ArmsExecutor
    from lfdpipe.sim.stirring.world import StirringWorld

    world = StirringWorld(dataclasses.replace(_setup(0), active="left", grasp_heading=-_setup(0).grasp_heading))
    with pytest.raises(ValueError, match="passive arm"):
        ArmsExecutor(stirring_spec, world)
    with pytest.raises(ValueError, match="mode"):
        ArmsExecutor(stirring_spec, StirringWorld(_setup(0)), mode="rigid")


def test_the_evaluation_refuses_a_spec_the_world_cannot_run(stirring_spec):

    from lfdpipe.errors import InputError
    from lfdpipe.evaluate.bimanual import check_runnable

    check_runnable(stirring_spec, "right")
    with pytest.raises(InputError, match="passive arm is \\['left'\\]"):
        check_runnable(stirring_spec, "left")



def test_a_spec_without_coupling_is_evaluated_as_learned_in_one_mode(stirring_spec):
    """No passive-arm state was found (demo seed 1 today): the spec is runnable, only `coupled` runs (the
    baselines replace a coupled state and would equal it), and the report says why."""
    import dataclasses

    from lfdpipe.evaluate.bimanual import check_runnable, modes_for, to_markdown
    from lfdpipe.replay.arms import ARMS_MODES, ArmsExecutor
    from lfdpipe.sim.stirring.world import StirringWorld

    bare = dataclasses.replace(stirring_spec, couplings=[])
    check_runnable(bare, "right")
    assert modes_for(bare) == ("coupled",) and modes_for(stirring_spec) == ARMS_MODES
    ex = ArmsExecutor(bare, StirringWorld(_setup(0)))  # the grasp may close until the passive arm's last state
    assert ex._last_coupled == len(bare.arm("left").states) - 1 and not ex.arms["left"].coupled_states
    prov = {"task": "stirring", "command": "test", "n": 1, "seed": 1015, "active_arm": "right", "spec": "golden",
            "spec_sha256": "0" * 64, "coupled": False, "cycles": []}
    md = to_markdown({}, [], prov)
    assert "no coupling" in md and "were not run" in md


@pytest.mark.slow
def test_the_three_modes_produce_their_metrics_and_the_report(stirring_spec, tmp_path):
    """One setup in every mode (the baselines hold the entry pose: no force on the passive arm's axes),
    then the report's three files."""
    from lfdpipe.evaluate.bimanual import COLUMNS, run_one, rows_to_csv, summarise, to_markdown
    from lfdpipe.replay.arms import ARMS_MODES

    doc = stirring_spec.to_dict()
    rows = [run_one(doc, _setup(2), 2, m) for m in ARMS_MODES]
    for row in rows:
        assert set(COLUMNS) <= set(row) and row["error"] == ""
        assert 0.0 <= row["coverage"] <= 1.0 and row["bowl_displacement_mm"] >= 0 and row["peak_force_passive_n"] > 0
    assert len({round(r["peak_force_passive_n"], 6) for r in rows}) == 3  # three different passive arms
    summary = summarise(rows)
    assert list(summary) == list(ARMS_MODES) and summary["coupled"]["n"] == 1
    prov = {"task": "stirring", "command": "test", "n": 1, "seed": 1015, "active_arm": "right", "spec": "golden",
            "spec_sha256": S.behaviour_sha256(doc)}
    md = to_markdown(summary, rows, prov)
    assert "| coupled |" in md and "| stiff_hold |" in md and "| fixed_impedance |" in md
    assert rows_to_csv(rows).count("\n") == 4


@pytest.mark.slow
def test_lfdpipe_replay_runs_a_spec_of_several_arms_with_a_report_a_recording_and_the_summary(tmp_path):
    """The `replay` stage of a pipeline of several arms: one drawn setup, both arms, the report
    (lfdpipe.replay-arms/1), an MCAP recording the multi-arm ingest contract can read (the stirring world's
    topics), and replay.md."""
    import dataclasses
    import shutil

    from lfdpipe.config import load_config
    from lfdpipe.replay.run import ARMS_REPLAY_SCHEMA, run_replay_arms_stage
    from lfdpipe.sim.stirring.recording import STIRRING_TOPICS, read_stirring_ground_truth

    root = Path(__file__).resolve().parents[1]
    cfg = load_config(root / "pipelines" / "stirring.toml")
    paths = dataclasses.replace(cfg.pipeline, work=tmp_path / "work", processed=tmp_path / "processed",
                                reports=tmp_path / "reports")
    cfg = dataclasses.replace(cfg, pipeline=paths, replay=dataclasses.replace(cfg.replay, setups="0", seed=7))
    paths.processed.mkdir(parents=True)
    shutil.copy(GOLDEN / "fsm_stirring_right.json", paths.fsm)
    results, summary = run_replay_arms_stage(cfg, jobs=1)
    ((path, r),) = results
    assert Path(path).name == "seed007_setup000_arms.json"
    doc = json.loads(Path(path).read_text())
    assert doc["schema"] == ARMS_REPLAY_SCHEMA and doc["setup"] == {"seed": 7, "index": 0}
    assert set(doc["arms"]) == {"right", "left"} and doc["error"] == "" and 0.0 <= doc["coverage"] <= 1.0
    rec = Path(r["recording"])
    assert rec.name == "seed007_setup000_arms.mcap" and rec.stat().st_size > 0
    truth = read_stirring_ground_truth(rec)
    assert truth.active_arm == "right" and truth.metrics["coverage"] == pytest.approx(r["coverage"])
    from mcap.reader import make_reader

    with rec.open("rb") as f:
        topics = {c.topic for c in make_reader(f).get_summary().channels.values()}
    assert topics == set(STIRRING_TOPICS)
    text = summary.read_text()
    assert "| seed007_setup000 |" in text and "Coverage" in text and "wall" not in text


@pytest.mark.slow
@pytest.mark.parametrize("draw_seed, index", [(1015, 4), (7, 0)])
def test_the_learned_stir_is_replayed_with_the_bowl_held_still(draw_seed, index):
    """The spec `make stirring` fits (demo seed 0, right arm stirring, `tests/golden/fsm_stirring_cycle.json`) on
    two unseen setups: setup 4 of the evaluation's draws, where the holding hand reaches the rim fast and early, and
    setup 0 of the replay stage's (seed 7), where it starts 8 cm beyond the demonstrations' starts and its reach's
    DS is slow (it must not end by settling). The gripper closes on the rim and ends that reach, the hold law keeps
    the bowl in place (a few mm), the stir runs its rounds pressing about what the demonstrators pressed, and the
    hold is released when the stir ends. Bounds from 20 setups × 2 phases (rounds 2.9–3.2, displacement 4–25 mm,
    peak active wrist force 9–14 N)."""
    from lfdpipe.evaluate.bimanual import draw_setups
    from lfdpipe.replay.arms import replay_arms

    spec = S.ArmsSpec.from_dict(json.loads((GOLDEN / "fsm_stirring_cycle.json").read_text()))
    (cycle,) = spec.cycles
    assert cycle.free_twist and [f.kind for f in spec.arm("left").frames if f.name == "bowl"] == ["axial"]
    r = replay_arms(spec, draw_setups(index + 1, draw_seed, "right")[index], seed=index, mode="coupled")
    assert r["error"] == "" and r["completed"], r["arms"]
    assert r["grasped"] and r["grasp_distance_m"] < 0.02
    left = r["arms"]["left"]["states"]
    first = min(c.state for c in spec.couplings)
    assert left[first - 1]["exit"] == "released" and left[first]["exit"] == "released"
    assert r["rounds"] >= 0.9 * cycle.rounds
    assert r["bowl_displacement_m"] < 0.03
    assert r["peak_force_active_n"] < 20.0
