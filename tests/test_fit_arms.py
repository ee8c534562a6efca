"""The skill of several arms: every arm's spec, and the passive arm's force coupled to the active arm's force
(lfdpipe.fsm/3), from align through criteria, segment and dominance on a synthetic stirring task."""

import dataclasses
import json

import numpy as np
from scipy.spatial.transform import Rotation
import pytest

from lfdpipe.align import align_demos
from lfdpipe.config import AlignConfig, CriteriaConfig, DominanceConfig, FitConfig, SegmentConfig
from lfdpipe.criteria import arm_criteria
from lfdpipe.dominance import arm_dominance
from lfdpipe.fit_arms import find_stir, fit_arms
from lfdpipe.fsm.show import states_table
from lfdpipe.fsm.spec import ARMS_SCHEMA, ArmsSpec, spec_from_dict
from lfdpipe.fsm.validate import validate_document
from lfdpipe.models.coupling import Mixture
from lfdpipe.records import ArmTrack, MultiArmDemoSet, MultiArmDemo, ObjectTrack
from lfdpipe.segment import demo_boundaries, segment

RATE, T, STIR = 100.0, 500, (0.5, 4.5)


def stirring(n=6, seed=0, turning_wrist: bool = False) -> MultiArmDemoSet:
    """The right arm stirs a 5 cm circle in the bowl (the same in every demo, the bowl placed differently) and
    presses on the wall with a circling force; the left arm holds the bowl still and senses the reaction
    (−F_A + noise), so the force it applies is F_P = F_A. The right hand keeps its orientation (a demonstrator's
    wrist), or with ``turning_wrist`` turns it about its z with the circle's phase over the stir."""
    rng = np.random.default_rng(seed)
    t = np.arange(T) / RATE
    q = np.tile([1.0, 0.0, 0.0, 0.0], (T, 1))
    stir = np.clip(np.minimum(t - STIR[0], STIR[1] - t) / 0.3, 0.0, 1.0)[:, None]   # ramps in and out
    phase = 2 * np.pi * (t - STIR[0]) / 1.0
    turned = np.roll(Rotation.from_rotvec(np.column_stack([0 * t, 0 * t, np.where(
        (t > STIR[0]) & (t < STIR[1]), phase, 0.0)])).as_quat(), 1, axis=1)
    circle = np.column_stack([np.cos(phase), np.sin(phase), 0 * t])
    demos = []
    for i in range(n):
        bowl = np.array([0.6, 0.0, 0.1]) + rng.normal(0, 0.1, 3)
        f_a = stir * (4.0 * circle + np.array([0.0, 0.0, -3.0])) + rng.normal(0, 0.05, (T, 3))
        right = ArmTrack(pos=bowl + np.array([0.0, 0.0, 0.1]) + 0.05 * stir * circle + rng.normal(0, 1e-4, (T, 3)),
                         quat=turned if turning_wrist else q, force=f_a)
        left = ArmTrack(pos=bowl + np.array([0.0, 0.25, 0.05]) + rng.normal(0, 1e-4, (T, 3)), quat=q,
                        force=-f_a + rng.normal(0, 0.05, (T, 3)))
        demos.append(MultiArmDemo(demo_id=f"d{i}", t=t, arms={"right": right, "left": left},
                                  objects={"bowl": ObjectTrack(pos=np.tile(bowl, (T, 1)), quat=q)}))
    return MultiArmDemoSet(tuple(demos))


@pytest.fixture(scope="module")
def fitted():
    demos = stirring()
    alignment = align_demos(demos, AlignConfig(anchors="none"))
    crits = arm_criteria(alignment.aligned, CriteriaConfig(variables=("position", "force")))
    segs = {}
    for arm in demos.arm_names:
        seg = segment(crits[arm], SegmentConfig(), alignment.arm(arm))
        segs[arm] = dataclasses.replace(seg, demo_boundaries_s=demo_boundaries(seg, alignment))
    dom = arm_dominance(crits, DominanceConfig())
    spec, reports = fit_arms(demos, segs, alignment.aligned, crits, dom, FitConfig(), task="stirring",
                             frame_sources={"bowl": "/optitrack/bowl", "right": "/lwr_right/ee_pose",
                                            "left": "/lwr_left/ee_pose"})
    return demos, alignment, segs, spec


def test_every_arm_has_its_own_skill_and_the_held_arm_follows_the_stirring_arms_force(fitted):
    demos, alignment, segs, spec = fitted
    assert spec.schema == ARMS_SCHEMA and [a.name for a in spec.arms] == ["right", "left"]
    assert [f.name for f in spec.arm("right").frames] == ["base", "bowl", "left"]
    assert {f.name: f.source for f in spec.arm("left").frames}["right"] == "/lwr_right/ee_pose"
    couplings = [c for c in spec.couplings if c.passive == "left"]
    assert couplings and all(c.active == "right" for c in couplings)
    assert not [c for c in spec.couplings if c.passive == "right"]           # the stirring arm leads: never passive
    c = max(couplings, key=lambda c: segs["left"].states[c.state].end_index - segs["left"].states[c.state].start_index)
    st = segs["left"].states[c.state]
    assert st.start_index <= int(2.5 * RATE) < st.end_index                 # the state holding the bowl mid-stir
    # the passive arm applies what the active arm senses (F_P = F_A): GMR reproduces it on the stirring samples
    force = Mixture.from_dict(dataclasses.asdict(c.force))
    view = alignment.aligned.arm("right")
    fa = np.concatenate([d.ee_force[int(1.0 * RATE):int(4.0 * RATE)] for d in view])
    assert c.frame in ("bowl", "base")
    err = force.predict(fa) - fa
    assert np.sqrt((err ** 2).mean()) < 0.3                                  # N, against a 4 N circling force


def test_the_spec_of_several_arms_is_valid_round_trips_and_shows(fitted):
    *_, spec = fitted
    doc = json.loads(json.dumps(spec.to_dict()))
    checked, problems = validate_document(doc)
    assert problems == [] and isinstance(checked, ArmsSpec)
    assert spec_from_dict(doc).to_dict() == spec.to_dict()
    table = states_table(spec)
    assert "## Arm right:" in table and "## Arm left:" in table and "| left | ψ" in table
    broken = json.loads(json.dumps(doc))
    broken["couplings"][0]["state"] = 99
    broken["couplings"][0]["frame"] = "nowhere"
    _, problems = validate_document(broken)
    assert any("couplings[0].state: 99 is not a state of arm 'left'" in p for p in problems)
    assert any("couplings[0].frame: 'nowhere' is not a frame of arm 'left'" in p for p in problems)
    broken = json.loads(json.dumps(doc))
    broken["arms"][1]["skill"]["states"][0]["index"] = 5
    _, problems = validate_document(broken)
    assert any(p.startswith("$.arms[1].skill.states[0].index") for p in problems)


def test_the_behaviour_hash_of_several_arms_ignores_every_provenance(fitted):
    from lfdpipe.fsm.spec import behaviour_sha256

    *_, spec = fitted
    doc = json.loads(json.dumps(spec.to_dict()))
    moved = json.loads(json.dumps(doc))
    moved["provenance"]["pipeline"] = "elsewhere.toml"
    moved["arms"][0]["skill"]["provenance"]["inputs"] = {"other/demo.parquet": "0" * 64}
    assert behaviour_sha256(moved) == behaviour_sha256(doc) == behaviour_sha256(spec)
    changed = json.loads(json.dumps(doc))
    changed["couplings"][0]["frame"] = "base" if changed["couplings"][0]["frame"] != "base" else "bowl"
    assert behaviour_sha256(changed) != behaviour_sha256(doc)
    assert moved["arms"][0]["skill"]["provenance"]["inputs"] == {"other/demo.parquet": "0" * 64}  # not modified


def test_the_stir_becomes_a_limit_cycle_state_of_the_stirring_arm_only(fitted):
    """[cycle] enabled: the right arm's steady 4 N radial press while its tool circles the bowl 4 times is found
    (the steady criterion of the radial force in the co-rotating frame), cut out as a state of its own in the
    bowl's frame, with a limit cycle of the demonstrated radius, speed and rounds; the holding arm, which does not
    circle, has none. With `passive_frames = "hold"` the holding arm's coupled states are in base, and the press
    waits for the hold (the holding arm's coupled state began before the stir). Off (the
    default), the spec has no cycles."""
    from lfdpipe.config import CycleConfig

    demos, alignment, segs, spec = fitted
    assert spec.cycles == []
    crits = arm_criteria(alignment.aligned, CriteriaConfig(variables=("position", "force")))
    dom = arm_dominance(crits, DominanceConfig())
    on, _ = fit_arms(demos, segs, alignment.aligned, crits, dom, FitConfig(), task="stirring",
                     cycle=CycleConfig(enabled=True), alignment=alignment, passive_frames="hold")
    (c,) = on.cycles
    assert c.arm == "right" and c.frame == "bowl"
    assert c.radius_m == pytest.approx(0.05, abs=0.003)
    assert abs(c.force_n) == pytest.approx(4.0, abs=0.4)
    assert c.omega_rad_s == pytest.approx(2 * np.pi, rel=0.05)
    assert c.rounds == pytest.approx(4.0, abs=0.4) and c.criterion >= 0.5
    # the press is radial only (0.05 N noise): no drag to supply; the stir starts at the touch (no descent, no
    # approach to the wall), so neither gain can be fitted: both are the [cycle] values, and the spec says so
    assert 0.0 <= c.tangential_force_n < 0.2
    assert (c.k_radial, c.k_radial_source, c.k_axial, c.k_axial_source) == (5.0, "config", 5.0, "config")
    assert c.k_radial_r2 is None and c.k_axial_r2 is None
    off = find_stir(demos, alignment, "right", crits["right"].window,
                    CycleConfig(enabled=True, fit_gains=False, fit_lead=False, k_radial=3.0, k_axial=7.0))
    assert (off.cycle["k_radial"], off.cycle["k_axial"], off.cycle["tangential_force_n"]) == (3.0, 7.0, None)
    st = on.arm("right").states[c.state]
    assert st.frame == "bowl" and len(on.arm("right").states) >= 2
    assert on.couplings and all(on.arm("left").states[k.state].frame == "base" for k in on.couplings)
    assert c.after_arm == "left" and c.after_state in [k.state for k in on.couplings]
    # the hand kept its orientation while circling: in the co-rotating frame its twist turned a full turn per
    # round, so it is free, and the cycle's orientation holds the tool axis (EE z along the bowl's axis here)
    assert c.free_twist
    z_rel = Rotation.from_quat(c.quaternion, scalar_first=True).apply([0.0, 0.0, 1.0])
    np.testing.assert_allclose(z_rel, [0.0, 0.0, 1.0], atol=0.02)
    _, problems = validate_document(json.loads(json.dumps(on.to_dict())))
    assert problems == []


def test_a_wrist_that_turns_with_the_stir_keeps_its_twist():
    """The same stir with the hand turned about its z with the circle's phase: constant in the co-rotating frame,
    so the twist is not free and the cycle's orientation is that constant (the identity here)."""
    from lfdpipe.config import CycleConfig
    from lfdpipe.fit_arms import find_stir

    demos = stirring(turning_wrist=True)
    alignment = align_demos(demos, AlignConfig(anchors="none"))
    crits = arm_criteria(alignment.aligned, CriteriaConfig(variables=("position", "force")))
    stir = find_stir(demos, alignment, "right", crits["right"].window, CycleConfig(enabled=True),
                     crits["right"].options.significance)
    assert stir is not None and stir.cycle["free_twist"] is False
    angle = Rotation.from_quat(stir.cycle["quaternion"], scalar_first=True).magnitude()
    assert angle < 0.1
