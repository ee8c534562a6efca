"""Arm dominance (lfdpipe.dominance): the consistent arm dominates, swap symmetry, ties and none, roles, I/O."""

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lfdpipe.config import CriteriaConfig, DominanceConfig
from lfdpipe.criteria import compute_criteria
from lfdpipe.dominance import (arm_dominance, arm_scores, decide, drop_short, load_dominance,
                               save_dominance, state_roles, vote)
from lfdpipe.records import NO_ARM, Criteria, Demo, DemoSet, Dominance, ObjectTrack, StateRoles

RATE, T = 100.0, 400
PRESS = (1.5, 3.0)  # s: the consistent press of the active arm


def arm_demos(force: str, n=6, seed=0, amplitude=10.0):
    """One arm's aligned demos around a 'bowl' placed differently per demo.

    Position: a slow oscillation of random phase along a random direction per demo (inconsistent
    in every frame). ``force``: ``"press"`` — the same press along z in every demo during PRESS
    (the only consistent variable), ``"random"`` — a 5 N oscillation of random phase per demo and
    axis (changing, but inconsistent), ``"none"`` — sensor noise only.
    """
    rng = np.random.default_rng(seed)
    t = np.arange(T) / RATE
    q = np.tile([1.0, 0.0, 0.0, 0.0], (T, 1))
    demos = []
    for i in range(n):
        bowl = rng.normal(0, 0.2, 3)
        start = rng.normal(0, 0.2, 3)
        pos = start + 0.05 * np.outer(np.sin(2 * np.pi * t / 4.0 + rng.uniform(0, 2 * np.pi)), rng.normal(0, 1, 3))
        f = np.zeros((T, 3))
        if force == "press":
            on = (t > PRESS[0]) & (t < PRESS[1])
            f[on, 2] = amplitude * np.sin(np.pi * (t[on] - PRESS[0]) / (PRESS[1] - PRESS[0])) ** 2
        elif force == "random":
            f += 5.0 * np.sin(2 * np.pi * t[:, None] / 2.0 + rng.uniform(0, 2 * np.pi, 3))
        f += rng.normal(0, 0.05, f.shape)
        demos.append(Demo(demo_id=f"d{i}", t=t, ee_pos=pos, ee_quat=q, ee_force=f, ee_torque=None,
                          objects={"bowl": ObjectTrack(pos=np.tile(bowl, (T, 1)), quat=q)}))
    return DemoSet(tuple(demos))


def arm_criteria(force: str, seed=0, **kw) -> Criteria:
    return compute_criteria(arm_demos(force, seed=seed, **kw), CriteriaConfig(variables=("position", "force")))


@pytest.fixture(scope="module")
def press_vs_random():
    return arm_criteria("press", seed=1), arm_criteria("random", seed=2)


def test_the_arm_whose_force_alone_is_consistent_dominates_in_force_there_and_nowhere_else(press_vs_random):
    left, right = press_vs_random
    dom = arm_dominance({"left": left, "right": right})
    assert dom.arms == ("left", "right") and dom.variables == ("position", "force")
    force, pos = dom.series("force"), dom.series("position")
    omega = left.window / RATE
    inner = (dom.t > PRESS[0] + omega) & (dom.t < PRESS[1] - omega)
    outer = (dom.t < PRESS[0]) | (dom.t > PRESS[1])
    assert (force[inner] == 0).all()                         # left dominates force inside the press
    assert (force[outer] == NO_ARM).all()                    # and nowhere outside it
    assert not (force == 1).any()                            # the inconsistent arm never dominates
    assert (pos == NO_ARM).all()                             # position is consistent in neither arm
    # the criterion measures change: high on the ramps, about 0 on the plateau (bridged by the vote)
    ramps = inner & (np.abs(dom.t - sum(PRESS) / 2) > 0.25)
    plateau = np.abs(dom.t - sum(PRESS) / 2) < 0.05
    assert dom.margin[1][ramps].min() > 0.1 and dom.margin[1][plateau].max() < 0.1
    assert (dom.raw[1][plateau] == NO_ARM).all()
    assert dom.dominant_names("force")[int(np.flatnonzero(inner)[0])] == "left"


def test_swapping_the_arms_swaps_the_answer_on_real_criteria(press_vs_random):
    left, right = press_vs_random
    a = arm_dominance({"left": left, "right": right})
    b = arm_dominance({"right": right, "left": left})
    swap = np.array([NO_ARM, 1, 0])                           # index −1, 0, 1 → −1, 1, 0
    np.testing.assert_array_equal(b.dominant, swap[a.dominant + 1])
    np.testing.assert_array_equal(b.margin, a.margin)
    assert b.dominant_names("force") == a.dominant_names("force")


def random_criteria(rng: np.random.Generator, T: int, frames=("base", "bowl")) -> Criteria:
    """A Criteria record with random raw variances (the fields dominance reads are consistent)."""
    F, V = len(frames), 2
    var_win = rng.gamma(0.5, 1.0, (F, V, 3, T)) * rng.choice([0.0, 1.0, 10.0], (F, V, 1, 1))
    var_trial = rng.gamma(0.5, 1.0, (F, V, 3, T))
    scale = np.array([np.percentile(var_win[:, v], 99) or 1.0 for v in range(V)])
    vw = np.clip(var_win / scale[None, :, None, None], 0, 1)
    vt = np.clip(var_trial / scale[None, :, None, None], 0, 1)
    noise = rng.uniform(0.01, 0.5, (F, V, 3))
    return Criteria(t=np.arange(T) / RATE, frames=tuple(frames), variables=("position", "force"),
                    var_trial=var_trial, var_win=var_win, var_trial_n=vt, var_win_n=vw, criterion=vw - vt,
                    significant=var_win > 9 * noise[..., None], scale=scale, noise_var=noise,
                    window=int(rng.integers(1, 8)) * 2 + 1, options=CriteriaConfig(), sliding=np.zeros((F, 3, T)),
                    force_eligible=np.ones((F, 3, T), bool), noise_trace=noise.sum(axis=-1))


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(5, 80), st.floats(0.0, 0.3), st.floats(-0.2, 0.2),
       st.sampled_from([None, 0.03, 0.11]), st.sampled_from([None, 0.01, 0.07]))
def test_swap_symmetry_property(seed, T, min_margin, min_score, vote_s, min_s):
    rng = np.random.default_rng(seed)
    a, b = random_criteria(rng, T), random_criteria(rng, T)
    if rng.random() < 0.3:   # identical arms: every sample is a tie
        b = a
    opts = DominanceConfig(min_margin=min_margin, min_score=min_score, vote_window_s=vote_s, min_duration_s=min_s)
    ab = arm_dominance({"a": a, "b": b}, opts)
    ba = arm_dominance({"b": b, "a": a}, opts)
    swap = np.array([NO_ARM, 1, 0])
    np.testing.assert_array_equal(ba.raw, swap[ab.raw + 1])
    np.testing.assert_array_equal(ba.dominant, swap[ab.dominant + 1])
    np.testing.assert_array_equal(ba.margin, ab.margin)
    np.testing.assert_array_equal(ba.score, ab.score[::-1])
    assert (ab.margin >= 0).all()
    if b is a:
        assert (ab.dominant == NO_ARM).all() and (ab.margin == 0).all()


def test_equal_evidence_is_symmetric_coordination_so_neither_arm_dominates():
    dom = arm_dominance({"left": arm_criteria("press", seed=1), "right": arm_criteria("press", seed=3)})
    assert (dom.series("force") == NO_ARM).all()
    ramps = ((dom.t > 1.7) & (dom.t < 2.0)) | ((dom.t > 2.5) & (dom.t < 2.8))
    assert (dom.score[:, 1, ramps] > 0.1).all()              # both have evidence, nearly equal
    assert dom.margin[1][ramps].max() < 0.1


def test_one_scale_for_both_arms_a_weak_consistent_press_does_not_match_a_strong_one():
    strong, weak = arm_criteria("press", seed=1), arm_criteria("press", seed=3, amplitude=4.0)
    # each arm's own normalisation makes the two presses look alike ...
    pressing = ((strong.t > 1.7) & (strong.t < 2.0)) | ((strong.t > 2.5) & (strong.t < 2.8))
    own = [c.series("criterion", "bowl", "force", "z")[pressing].mean() for c in (strong, weak)]
    assert abs(own[0] - own[1]) < 0.15
    # ... the shared scale does not: both presses are evidence, the strong arm's is stronger and dominates
    dom = arm_dominance({"weak": weak, "strong": strong})
    assert np.isfinite(dom.score[:, 1, pressing]).all() and (dom.score[0, 1, pressing] > 0).all()
    inner = (dom.t > 1.8) & (dom.t < 2.7)
    assert (dom.series("force")[inner] == 1).all() and not (dom.series("force") == 0).any()


def test_neither_dominates_where_both_arms_force_is_noise():
    dom = arm_dominance({"l": arm_criteria("none", seed=1), "r": arm_criteria("none", seed=2)})
    assert np.isnan(dom.score[:, 1]).mean() > 0.9             # no significant change: no evidence
    assert (dom.series("force") == NO_ARM).all() and (dom.raw[1] == NO_ARM).all()


def test_decide_floor_margin_and_ties():
    s = np.array([[0.5, 0.3, np.nan, -0.4, 0.2, 0.25],
                  [0.1, 0.3, np.nan, 0.05, np.nan, 0.2]])
    label, margin = decide(s, min_score=0.0, min_margin=0.1)
    np.testing.assert_allclose(margin, [0.4, 0.0, 0.0, 0.05, 0.2, 0.05])
    np.testing.assert_array_equal(label, [0, NO_ARM, NO_ARM, NO_ARM, 0, NO_ARM])
    label, _ = decide(s, min_score=0.0, min_margin=0.0)
    np.testing.assert_array_equal(label, [0, NO_ARM, NO_ARM, 1, 0, 0])


def test_vote_ties_are_none_and_short_runs_are_dropped():
    np.testing.assert_array_equal(vote(np.array([0, 0, 1, 1]), 2, 1), [0, 0, 1, 1])
    # window 3 at sample 2 sees (0, 1, NO_ARM): a three-way tie → none
    np.testing.assert_array_equal(vote(np.array([0, 0, 1, NO_ARM, NO_ARM]), 2, 3), [0, 0, NO_ARM, NO_ARM, NO_ARM])
    np.testing.assert_array_equal(vote(np.array([1, 1, 0, 1, 1]), 2, 3), [1, 1, 1, 1, 1])   # a flicker voted away
    np.testing.assert_array_equal(drop_short(np.array([0, 0, 1, 0, 0, 0, NO_ARM]), 2),
                                  [0, 0, NO_ARM, 0, 0, 0, NO_ARM])


def test_frame_choice_best_frame_or_the_labelled_frame():
    left, right = stirring_demos()                                   # the stirring is consistent in the bowl only
    crits = {"left": left, "right": right}
    best = arm_scores(crits, "position")
    per_frame = [arm_scores(crits, "position", frames=(f,)) for f in left.frames]
    assert np.nanmax(np.abs(per_frame[0] - per_frame[1])) > 0.5    # base and bowl differ (the bowl moves)
    np.testing.assert_array_equal(np.fmax(*per_frame), best)
    label = (np.arange(T) % 2)                                       # alternate base / bowl
    labelled = arm_scores(crits, "position", frame_labels={"left": label, "right": 1 - label})
    np.testing.assert_array_equal(labelled[0], np.where(label == 0, per_frame[0][0], per_frame[1][0]))
    np.testing.assert_array_equal(labelled[1], np.where(label == 1, per_frame[0][1], per_frame[1][1]))
    with pytest.raises(ValueError, match="not a frame of arm"):
        arm_scores(crits, "force", frames=("grater",))


def test_inputs_are_checked(press_vs_random):
    left, right = press_vs_random
    with pytest.raises(ValueError, match="at least two arms"):
        arm_dominance({"left": left})
    cut = DemoSet(tuple(Demo(demo_id=d.demo_id, t=d.t[:300], ee_pos=d.ee_pos[:300], ee_quat=d.ee_quat[:300],
                             ee_force=d.ee_force[:300], ee_torque=None,
                             objects={"bowl": ObjectTrack(d.objects["bowl"].pos[:300], d.objects["bowl"].quat[:300])})
                        for d in arm_demos("press", seed=4)))
    short = compute_criteria(cut, CriteriaConfig(variables=("position", "force")))
    with pytest.raises(ValueError, match="not on one aligned clock"):
        arm_dominance({"left": left, "right": short})
    with pytest.raises(ValueError, match="dominance variable"):
        arm_dominance({"left": left, "right": right}, DominanceConfig(variables=("speed",)))
    pos_only = compute_criteria(arm_demos("press", seed=5), CriteriaConfig(variables=("position",)))
    assert arm_dominance({"left": left, "right": pos_only}).variables == ("position",)


def test_state_roles_active_passive_independent(press_vs_random):
    left, right = press_vs_random
    dom = arm_dominance({"left": left, "right": right})
    roles = state_roles(dom, [(0, 150), (150, 300), (300, 400)])
    assert [r.dominant["force"] for r in roles] == [None, "left", None]
    assert roles[1].roles == {"left": {"position": "independent", "force": "active"},
                              "right": {"position": "independent", "force": "passive"}}
    assert roles[0].roles["left"]["force"] == roles[0].roles["right"]["force"] == "independent"
    assert 0.5 <= roles[1].share["force"] <= 1.0
    assert state_roles(dom, [(150, 300)], min_share=0.95)[0].dominant["force"] is None
    assert [r.leader for r in roles] == [None, "left", None]
    assert StateRoles.from_dict(json.loads(json.dumps(roles[1].to_dict()))) == roles[1]
    with pytest.raises(ValueError, match="not inside"):
        state_roles(dom, [(300, 500)])


def stirring_demos(n=6, seed=0):
    """Two arms around a bowl placed differently per demo, on one clock: during STIR the active arm
    stirs (a circle of 5 cm in the bowl frame, the same in every demo, and a circling force); the
    passive arm holds its place at the bowl and senses the reaction, F_P = −F_A (+ noise)."""
    rng = np.random.default_rng(seed)
    t = np.arange(T) / RATE
    q = np.tile([1.0, 0.0, 0.0, 0.0], (T, 1))
    stir = ((t > STIR[0]) & (t < STIR[1])).astype(float)[:, None]
    phase = 2 * np.pi * (t - STIR[0]) / 0.8
    circle = np.column_stack([np.cos(phase), np.sin(phase), 0 * t])
    active, passive = [], []
    for i in range(n):
        bowl = rng.normal(0, 0.2, 3)
        track = {"bowl": ObjectTrack(pos=np.tile(bowl, (T, 1)), quat=q)}
        pos_a = bowl + np.array([0.0, 0.0, 0.1]) + 0.05 * stir * circle + rng.normal(0, 1e-4, (T, 3))
        f_a = stir * (4.0 * circle + np.array([0.0, 0.0, -3.0])) + rng.normal(0, 0.05, (T, 3))
        pos_p = bowl + np.array([0.25, 0.0, 0.0]) + rng.normal(0, 1e-4, (T, 3))
        f_p = -f_a + rng.normal(0, 0.05, (T, 3))
        active.append(Demo(demo_id=f"d{i}", t=t, ee_pos=pos_a, ee_quat=q, ee_force=f_a, ee_torque=None, objects=track))
        passive.append(Demo(demo_id=f"d{i}", t=t, ee_pos=pos_p, ee_quat=q, ee_force=f_p, ee_torque=None,
                            objects=track))
    cfg = CriteriaConfig(variables=("position", "force"))
    return compute_criteria(DemoSet(tuple(active)), cfg), compute_criteria(DemoSet(tuple(passive)), cfg)


STIR = (1.0, 3.0)


def test_stirring_the_moving_arm_leads_and_the_mirrored_reaction_force_is_shared():
    active, passive = stirring_demos()
    dom = arm_dominance({"passive": passive, "active": active})
    inner = (dom.t > STIR[0] + 0.3) & (dom.t < STIR[1] - 0.3)
    assert (dom.series("position")[inner] == 1).mean() > 0.95   # the stirring arm dominates in position
    assert not (dom.series("position") == 0).any()            # the still arm never does
    assert (dom.series("force") == NO_ARM).all()              # a reaction mirrors the force: no dominance
    roles = state_roles(dom, [(0, 100), (100, 300), (300, 400)])
    assert [r.leader for r in roles] == [None, "active", None]
    assert roles[1].roles == {"passive": {"position": "passive", "force": "independent"},
                              "active": {"position": "active", "force": "independent"}}


def test_parquet_and_json_round_trips(tmp_path, press_vs_random):
    left, right = press_vs_random
    dom = arm_dominance({"left": left, "right": right})
    assert np.isnan(dom.score).any()                         # the NaN "no evidence" survives both forms
    back = load_dominance(save_dominance(tmp_path / "dominance.parquet", dom, {"source": "test"}))
    again = Dominance.from_dict(json.loads(json.dumps(dom.to_dict(), allow_nan=False)))
    for other in (back, again):
        assert (other.arms, other.variables) == (dom.arms, dom.variables)
        assert dict(other.options) == dict(dom.options)
        for name in ("t", "score", "raw", "dominant", "margin"):
            np.testing.assert_array_equal(getattr(other, name), getattr(dom, name))
    assert DominanceConfig.from_dict(dict(dom.options)) == DominanceConfig()


def test_record_checks_shapes_and_indices():
    with pytest.raises(ValueError, match="expected shape"):
        Dominance(t=np.arange(3.0), arms=("a", "b"), variables=("force",), score=np.zeros((2, 1, 4)),
                  raw=np.zeros((1, 3)), dominant=np.zeros((1, 3)), margin=np.zeros((1, 3)))
    with pytest.raises(ValueError, match="arm index"):
        Dominance(t=np.arange(3.0), arms=("a", "b"), variables=("force",), score=np.zeros((2, 1, 3)),
                  raw=np.full((1, 3), 2), dominant=np.zeros((1, 3)), margin=np.zeros((1, 3)))


def test_dominance_figure_renders_both_variables_with_bands_and_roles(tmp_path, press_vs_random):
    from lfdpipe.report.dominance_figure import plot_dominance
    from lfdpipe.report.figures import save_figure

    left, right = press_vs_random
    dom = arm_dominance({"left": left, "right": right})
    roles = state_roles(dom, [(0, 150), (150, 300), (300, 400)])
    fig = plot_dominance(dom, roles)
    axes = fig.get_axes()
    assert len(axes) == 4                                    # per variable: scores, then the band
    assert [line.get_label() for line in axes[2].get_lines()[:2]] == ["left", "right"]
    assert len(axes[3].patches) >= 1 and len(axes[1].patches) == 0   # force band has left's span; position none
    assert "left: A right: P" in [t.get_text() for t in axes[2].texts]
    path = save_figure(fig, tmp_path / "dominance.png")
    assert path.stat().st_size > 10_000


def _stirring_criteria(wobble_m: float = 0.0, seed: int = 4):
    """Six stirring demos whose phase differs in every demo, and a holding arm whose hand moves relative to the
    bowl by a compliant wobble of ``wobble_m`` (m, a 1.5 Hz sway of random phase; 0: still): the criteria of
    ``passive`` and ``active`` (in that order) and the stir's interior (T,) bool."""
    rng = np.random.default_rng(seed)
    t = np.arange(T) / RATE
    q = np.tile([1.0, 0.0, 0.0, 0.0], (T, 1))
    stir = ((t > STIR[0]) & (t < STIR[1])).astype(float)[:, None]
    active, passive = [], []
    for i in range(6):
        bowl = rng.normal(0, 0.2, 3)
        phase = 2 * np.pi * (t - STIR[0]) / rng.uniform(0.6, 1.1) + rng.uniform(0, 2 * np.pi)
        circle = np.column_stack([np.cos(phase), np.sin(phase), 0 * t])
        track = {"bowl": ObjectTrack(pos=np.tile(bowl, (T, 1)), quat=q)}
        f_a = stir * 4.0 * circle + rng.normal(0, 0.05, (T, 3))
        sway = wobble_m * stir * np.sin(2 * np.pi * 1.5 * t + rng.uniform(0, 2 * np.pi))[:, None] * np.array([1.0, 0.5, 0.0])
        active.append(Demo(demo_id=f"d{i}", t=t, ee_pos=bowl + 0.05 * stir * circle + rng.normal(0, 1e-4, (T, 3)),
                           ee_quat=q, ee_force=f_a, ee_torque=None, objects=track))
        passive.append(Demo(demo_id=f"d{i}", t=t, ee_pos=bowl + np.array([0.25, 0.0, 0.0]) + sway
                            + rng.normal(0, 1e-4, (T, 3)),
                            ee_quat=q, ee_force=-f_a + rng.normal(0, 0.05, (T, 3)), ee_torque=None, objects=track))
    cfg = CriteriaConfig(variables=("position", "force"))
    crits = {"passive": compute_criteria(DemoSet(tuple(passive)), cfg), "active": compute_criteria(DemoSet(tuple(active)), cfg)}
    return crits, (t > STIR[0] + 0.3) & (t < STIR[1] - 0.3)


def test_a_holding_hand_that_sways_a_millimetre_still_holds_still_beside_the_stirring_hand():
    """A grasp's compliance: the holding hand sways 1.5 mm relative to the bowl, above the tracking noise. By the
    significance test alone (``activity_ratio`` = 1) it moves too, so the stir is mostly undecided; as a tenth of
    the stirring hand's variance or less (the default ratio 10) it holds still and the stirring arm dominates."""
    crits, inner = _stirring_criteria(wobble_m=0.0015)
    from lfdpipe.dominance import moving

    assert moving(crits)[0][inner].mean() > 0.5                             # the sway is beyond noise
    alone = arm_dominance(crits, DominanceConfig(activity_ratio=1.0))
    assert (alone.series("position")[inner] == 1).mean() < 0.5
    dom = arm_dominance(crits, DominanceConfig())
    assert (dom.series("position")[inner] == 1).mean() > 0.9
    assert not (dom.series("position") == 0).any()
    big, _ = _stirring_criteria(wobble_m=0.04)                               # both hands move: nobody holds still
    assert (arm_dominance(big, DominanceConfig()).series("position")[inner] == 1).mean() < 0.5


def test_the_only_arm_that_moves_relative_to_the_bowl_dominates_where_the_criteria_decide_nothing():
    """Stirring whose phase differs in every demo (another number of rounds, another start): the stirring arm's
    position is no constraint by the criterion (as inconsistent across demos as within them), and the
    reaction force is shared; but only the stirring arm moves relative to the bowl: with ``activity`` it
    dominates in position over the stirring, without it nothing is decided."""
    crits, inner = _stirring_criteria()
    plain = arm_dominance(crits, DominanceConfig(activity=False))
    assert (plain.series("position")[inner] == NO_ARM).mean() > 0.9            # the criteria alone: no decision
    dom = arm_dominance(crits, DominanceConfig())
    assert (dom.series("position")[inner] == 1).mean() > 0.9                  # the mover dominates
    assert not (dom.series("position") == 0).any()                            # the still arm never does
    swapped = arm_dominance({"active": crits["active"], "passive": crits["passive"]}, DominanceConfig())
    np.testing.assert_array_equal(swapped.series("position"), np.where(dom.series("position") == 1, 0,
                                                                       dom.series("position")))
