"""Fit stage on a small synthetic grating dataset: a complete, valid spec, deterministic."""

import json

import numpy as np
import pytest

from lfdpipe.align import align_demos
from lfdpipe.config import FitConfig, load_config
from lfdpipe.criteria import compute_criteria
from lfdpipe.fit import fit_skill, orientation_frame
from lfdpipe.fsm.spec import FsmSpec
from lfdpipe.fsm.validate import semantic_problems, validate_document
from lfdpipe.ingest import discover, ingest_files
from lfdpipe.io import load_demoset, segmentation_from_document
from lfdpipe.models.gmr import gmr
from lfdpipe.segment import demo_boundaries, segment, segments_document
from lfdpipe.synthetic import GRATING_TASK, generate

from conftest import grating_pipeline


def build_inputs(tmp_path, n=6, seed=11):
    """Ingested demos, segments document, aligned demos and criteria of a synthetic grating dataset."""
    cfg = load_config(grating_pipeline(tmp_path))
    generate(GRATING_TASK, cfg.ingest, n=n, seed=seed, out_dir=cfg.pipeline.raw)
    assert ingest_files(discover([cfg.pipeline.raw]), cfg.ingest, cfg.pipeline.demos, jobs=1).n_rejected == 0
    demos = load_demoset(cfg.pipeline.demos)
    alignment = align_demos(demos, cfg.align)
    crit = compute_criteria(alignment.aligned, cfg.criteria)
    seg = segment(crit, cfg.segment, alignment)
    doc = segments_document(seg, demo_boundaries(seg, alignment), provenance={})
    return cfg, demos, json.loads(json.dumps(doc)), alignment.aligned, crit


@pytest.fixture(scope="module")
def fitted(tmp_path_factory):
    cfg, demos, doc, aligned, crit = build_inputs(tmp_path_factory.mktemp("fit"))
    spec, report = fit_skill(demos, segmentation_from_document(doc), aligned, crit, cfg.fit, task="grating",
                             frame_sources={"grater": "/optitrack/grater"}, provenance={"pipeline": "p.toml"})
    return cfg, demos, doc, aligned, crit, spec, report


def test_three_states_with_force_on_the_grater_normal_and_two_stroke_attractors(fitted):
    cfg, demos, doc, *_, spec, report = fitted
    assert [s.frame for s in spec.states] == ["grater", "grater", "bowl"]
    assert [s.name for s in spec.states] == ["reach", "passes", "reach"]
    grate = spec.states[1]
    assert (grate.variables.x, grate.variables.y, grate.variables.z) == ("position", "position", "force")
    assert [fp.axis for fp in grate.force] == ["z"]
    assert [leg.name for leg in grate.legs] == ["stroke", "return"]
    assert [leg.force_control for leg in grate.legs] == [True, False]  # the returns were out of contact
    top, bottom = (np.array(leg.attractor.position) for leg in (grate.legs[1], grate.legs[0]))
    # the grater's top and bottom: apart along the stroke, not across it or in height
    assert np.linalg.norm(top - bottom) > 0.05
    assert abs((top - bottom)[0]) > 5 * max(abs((top - bottom)[1]), abs((top - bottom)[2]))
    # the reach ends just above the top, where the first pass starts
    reach_end = np.array(spec.states[0].legs[0].attractor.position)
    np.testing.assert_allclose(reach_end[:2], top[:2], atol=0.01)
    assert 0.0 <= reach_end[2] - top[2] < 0.05
    assert grate.exit.kind == "passes"
    assert grate.exit.passes == int(round(np.median(grate.demonstrated.passes)))
    assert all(p >= 2 for p in grate.demonstrated.passes)
    assert [s.exit.kind for s in (spec.states[0], spec.states[2])] == ["attractor", "attractor"]
    assert [(t.source, t.target) for t in spec.transitions] == [(0, 1), (1, 2), (2, None)]
    assert spec.frames[1].source == "/optitrack/grater" and spec.frames[0].kind == "base"
    assert semantic_problems(spec) == []
    assert all(v >= 0 for v in report.seconds.values()) and len(report.seconds) >= 8


def test_the_force_profile_presses_like_the_demonstrations(fitted):
    *_, spec, _ = fitted
    fp = spec.states[1].force[0]
    mu = np.asarray(fp.model.means)
    pri, cov = np.asarray(fp.model.priors), np.asarray(fp.model.covariances)
    stroke = spec.states[1].legs[0].attractor.position
    applied = gmr(np.array([stroke]), pri, mu, cov, [0, 1, 2], [3])[0, 0]
    # the generator presses 8–12 N into the grater: the applied force is positive along -normal... i.e.
    # the negative of the measured (upward) reaction force on z
    assert 3.0 < -applied or 3.0 < applied
    assert abs(applied) < 20.0


def test_motion_models_are_stable_and_reach_their_attractors(fitted):
    *_, spec, _ = fitted
    for st in spec.states:
        for leg in st.legs:
            m = leg.motion.position
            model = m.to_model()
            start = np.asarray(m.attractor) + np.array([0.05, -0.04, 0.03])
            path = model.integrate(start, dt=0.01, n_steps=3000)
            assert np.linalg.norm(path[-1] - m.attractor) < 1e-3, (st.index, leg.name)


def test_stiffness_profile_stays_in_the_lambda_range(fitted):
    *_, aligned, crit, spec, _ = fitted
    for st in spec.states:
        g = st.stiffness.model
        X = np.asarray(g.means)[:, :3]
        lam = gmr(X, np.asarray(g.priors), np.asarray(g.means), np.asarray(g.covariances), [0, 1, 2], [3, 4, 5])
        assert np.all(lam >= -2.0) and np.all(lam <= 2.0)
        # on average over the state it is the segmentation's λ
        means = np.asarray(g.means)[:, 3:]
        lam_mean = np.average(means, axis=0, weights=np.asarray(g.priors))
        np.testing.assert_allclose(lam_mean, [st.lambda_mean.x, st.lambda_mean.y, st.lambda_mean.z], atol=0.05)


def test_same_inputs_and_seed_give_the_same_spec(fitted):
    cfg, demos, doc, aligned, crit, spec, _ = fitted
    again, _ = fit_skill(demos, segmentation_from_document(doc), aligned, crit, cfg.fit, task="grating",
                         frame_sources={"grater": "/optitrack/grater"}, provenance={"pipeline": "p.toml"})
    assert json.dumps(again.to_dict()) == json.dumps(spec.to_dict())
    other, _ = fit_skill(demos, segmentation_from_document(doc), aligned, crit, FitConfig(seed=5), task="grating")
    assert json.dumps(other.to_dict()) != json.dumps(spec.to_dict())


def test_spec_round_trips_through_json_and_the_schema(fitted):
    *_, spec, _ = fitted
    data = json.loads(json.dumps(spec.to_dict()))
    parsed, problems = validate_document(data)
    assert problems == [] and parsed == spec
    assert FsmSpec.from_dict(data).to_dict() == data


def test_a_leg_whose_fit_fails_gets_the_linear_fallback_with_the_reason(fitted, monkeypatch, caplog):
    import lfdpipe.fit as fit_module

    cfg, demos, doc, aligned, crit, *_ = fitted

    def broken(*args, **kwargs):
        raise ValueError("demo 5, sample 145: orientation is 3.099 rad from the attractor orientation")

    monkeypatch.setattr(fit_module, "_motion", broken)
    with caplog.at_level("WARNING", logger="lfdpipe.fit"):
        spec, _ = fit_skill(demos, segmentation_from_document(doc), aligned, crit, cfg.fit)
    assert semantic_problems(spec) == []
    reasons = [leg.fallback for st in spec.states for leg in st.legs]
    assert all(r == "position and orientation: linear DS (the CDS fit failed: demo 5, sample 145: orientation "
                    "is 3.099 rad from the attractor orientation)" for r in reasons)
    assert "states[0] (grater frame), reach leg: position and orientation: linear DS" in caplog.text
    leg = spec.states[0].legs[0]
    assert len(leg.motion.position.priors) == 1
    A = np.asarray(leg.motion.position.A[0])
    np.testing.assert_allclose(A, A[0, 0] * np.eye(3))
    # k = 3 / the median demonstrated duration of the leg
    assert -A[0, 0] == pytest.approx(3.0 / np.median(spec.states[0].demonstrated.duration_s), rel=0.02)


def test_names_follow_the_variables_not_the_force_reading(fitted):
    """A tool whose weight reads as a steady force in free air is in contact everywhere; the states
    without a force variable are still reaches, and a state with force axes is never a reach."""
    import dataclasses

    from lfdpipe.records import DemoSet

    cfg, demos, doc, aligned, crit, *_ = fitted
    heavy = DemoSet(tuple(dataclasses.replace(d, ee_force=d.ee_force + [0.0, 0.0, -6.0]) for d in demos),
                    source=demos.source)
    spec, _ = fit_skill(heavy, segmentation_from_document(doc), aligned, crit, cfg.fit)
    assert semantic_problems(spec) == []
    assert [spec.states[0].name, spec.states[2].name] == ["reach", "reach"]
    assert [[leg.name for leg in spec.states[k].legs] for k in (0, 2)] == [["reach"], ["reach"]]
    assert spec.states[1].name in ("contact", "passes")
    # a state with a force variable and a single leg is a contact state with a press leg
    pressed = json.loads(json.dumps(doc))
    pressed["states"][0]["variables"]["z"] = "force"
    spec, _ = fit_skill(demos, segmentation_from_document(pressed), aligned, crit, cfg.fit)
    assert semantic_problems(spec) == []
    assert spec.states[0].name == "contact" and [leg.name for leg in spec.states[0].legs] == ["press"]
    assert spec.states[0].legs[0].force_control and [fp.axis for fp in spec.states[0].force] == ["z"]


def test_a_single_jump_does_not_inflate_the_settle_speed():
    from lfdpipe.fit import peak_speed

    t = np.linspace(0.0, 2.0, 201)                       # 100 Hz
    s = 0.1 * (t - np.sin(np.pi * t) / np.pi)            # a smooth 20 cm reach, peak 0.2 m/s
    clean = [np.column_stack([s + 0.01 * i, np.zeros_like(s), np.zeros_like(s)]) for i in range(4)]
    jumped = [p.copy() for p in clean]
    for p in jumped:
        p[120:] += [0.0, 0.0, 0.15]                      # one tracking jump of 15 cm in one sample
    spiked = [p.copy() for p in clean]
    for p in spiked:
        p[80, 2] += 0.15                                 # a one-sample spike
    ref = peak_speed(clean, 100.0)
    assert ref == pytest.approx(0.2, rel=0.05)
    assert peak_speed(jumped, 100.0) == pytest.approx(ref, rel=0.05)      # the maximum read 7.5 m/s
    assert peak_speed(spiked, 100.0) == pytest.approx(ref, rel=0.05)
    assert peak_speed([p[:2] for p in clean], 100.0) > 0 and peak_speed([p[:1] for p in clean], 100.0) == 0.0


def test_segmentation_that_does_not_match_the_demos_is_refused(fitted):
    from lfdpipe.errors import InputError

    cfg, demos, doc, aligned, crit, *_ = fitted
    bad = json.loads(json.dumps(doc))
    bad["demos"][demos.ids[0]]["boundaries_s"] = [1.0]
    with pytest.raises(InputError, match=rf"demos.{demos.ids[0]}.boundaries_s: expected 2 boundaries for 3 states"):
        fit_skill(demos, segmentation_from_document(bad), aligned, crit, cfg.fit)
    bad = json.loads(json.dumps(doc))
    del bad["demos"][demos.ids[1]]
    with pytest.raises(InputError, match=rf"no boundaries for demo '{demos.ids[1]}'"):
        fit_skill(demos, segmentation_from_document(bad), aligned, crit, cfg.fit)


def test_orientation_frame_is_where_the_tool_axes_agree():
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(0)
    tilt = Rotation.from_rotvec(np.column_stack([rng.uniform(-0.6, 0.6, 8), np.zeros(8), np.zeros(8)]))
    twist = Rotation.from_rotvec(np.column_stack([np.zeros(8), np.zeros(8), rng.uniform(-2.5, 2.5, 8)]))

    def wxyz(R):
        return list(np.roll(R.as_quat(), 1, axis=1))

    # the tool points along each (tilted) object's normal, with a free twist about it
    assert orientation_frame({"base": wxyz(tilt * twist), "grater": wxyz(twist)}, prefer="base") == "grater"
    # the tool keeps pointing down in base while the object tilts
    assert orientation_frame({"base": wxyz(twist), "grater": wxyz(tilt.inv() * twist)}, prefer="grater") == "base"
    # a twist alone does not decide: the state's frame wins the tie
    assert orientation_frame({"base": wxyz(twist), "grater": wxyz(twist)}, prefer="grater") == "grater"
    # level objects: the tool axes agree nearly equally in every frame; another state's frame must not
    # win by a fraction of a degree (the bowl state showed the fruit frame)
    wobble = Rotation.from_rotvec(np.column_stack([rng.normal(0, 0.01, 8), rng.normal(0, 0.01, 8), np.zeros(8)]))
    ends = {"base": wxyz(wobble * twist), "fruit": wxyz(twist), "bowl": wxyz(wobble * twist)}
    assert orientation_frame(ends, prefer="bowl") == "bowl"
    # ... but a frame better by more than the margin (0.05 rad) wins
    tilt_bowl = Rotation.from_rotvec(np.column_stack([rng.uniform(-0.3, 0.3, 8), np.zeros(8), np.zeros(8)]))
    ends = {"base": wxyz(twist), "bowl": wxyz(tilt_bowl * twist)}
    assert orientation_frame(ends, prefer="bowl") == "base"
    assert orientation_frame(ends, prefer="bowl", margin_rad=1.0) == "bowl"


def test_free_twist_is_taken_out_only_when_the_end_twists_disagree():
    from scipy.spatial.transform import Rotation

    from lfdpipe.fit import untwist
    from lfdpipe.rotations import twist_about_z

    rng = np.random.default_rng(1)
    tilt = Rotation.from_rotvec([0.3, 0.0, 0.0])
    demos = []
    for yaw in rng.uniform(-2.5, 2.5, 6):           # each demo ends with its own yaw about the tool axis
        path = Rotation.from_rotvec(np.outer(np.linspace(1, 0, 20), [0.0, 0.4, 0.0]))
        demos.append(np.roll((tilt * path * Rotation.from_rotvec([0.0, 0.0, yaw])).as_quat(), 1, axis=1))
    out, free = untwist(demos, tolerance_rad=0.1)
    assert free
    ends = Rotation.from_quat(np.array([np.roll(q[-1], -1) for q in out]))
    assert np.abs(twist_about_z(ends.mean().inv() * ends)).max() < 1e-6      # the end twists agree now
    np.testing.assert_allclose(ends.apply([0, 0, 1.0]), np.tile(tilt.apply([0, 0, 1.0]), (6, 1)), atol=1e-9)
    same, free = untwist([out[0], out[0]], tolerance_rad=0.1)
    assert not free and same[0] is out[0]

def canonical(value):
    """Mixture components in canonical order (lexicographic on their means) wherever they appear."""
    if isinstance(value, list):
        return [canonical(v) for v in value]
    if not isinstance(value, dict):
        return value
    out = {k: canonical(v) for k, v in value.items()}
    if "priors" in out and "means" in out:
        order = sorted(range(len(out["priors"])), key=lambda k: out["means"][k])
        for key in ("priors", "means", "covariances", "A", "b"):
            if key in out:
                out[key] = [out[key][k] for k in order]
    return out


def test_fsm_json_matches_golden(fitted, golden):
    """Golden: fsm.json of 6 synthetic demos (seed 11), fit seed 0.

    Structure, integers and strings exactly; model parameters to 1e-5 relative (plus 1e-9
    absolute), after sorting mixture components canonically; the input hashes are left out
    (they name temporary paths). Regenerate deliberately with
    ``pytest tests/test_fit.py -k golden --regen-all`` and review the diff of tests/golden/.
    """
    *_, spec, _ = fitted
    doc = spec.to_dict()
    doc["provenance"]["inputs"] = {}
    doc["provenance"]["lfdpipe_version"] = "*"
    golden("fsm_grating_seed11", canonical(doc), tolerances={"*": (1e-9, 1e-5)})


def test_the_spec_executes_to_the_end_on_an_ideal_arm(fitted):
    """Alg. 3 on an arm that tracks every set-point exactly: every state exits as it should, in order."""
    from lfdpipe.fsm.runtime import Observation, SkillRunner

    cfg, demos, *_, spec, _ = fitted
    demo = demos.demos[0]
    objects = {name: (track.pos[0], track.quat[0]) for name, track in demo.objects.items()}
    runner = SkillRunner(spec, dt=0.01)
    pos, quat = demo.ee_pos[0].copy(), demo.ee_quat[0].copy()
    visited, forces = [], []
    for _ in range(20000):
        cmd = runner.command(Observation(ee_pos=pos, ee_quat=quat, objects=objects))
        visited.append((cmd.state, cmd.leg))
        assert cmd.force_axes.any() == (cmd.state == 1 and cmd.leg == 0)  # force control on strokes only
        assert np.allclose((cmd.frame.T @ cmd.vel)[cmd.force_axes], 0.0)  # no velocity reference there
        if cmd.force_axes.any():
            forces.append(cmd.force[cmd.force_axes])
        pos, quat = cmd.pos, cmd.quat
        if runner.done:
            break
    assert runner.done
    assert runner.history == [(0, "attractor"), (1, "passes"), (2, "attractor")]
    assert sorted(set(visited)) == [(0, 0), (1, 0), (1, 1), (2, 0)]
    # the passes alternate stroke and return legs exit.passes times
    legs_in_passes = [leg for state, leg in visited if state == 1]
    changes = sum(a != b for a, b in zip(legs_in_passes[:-1], legs_in_passes[1:]))
    assert changes == 2 * spec.states[1].exit.passes - 1
    # the arm ends at the bowl attractor, in the bowl's frame
    bowl_pos, bowl_quat = objects["bowl"]
    from lfdpipe.rotations import rotation_from_wxyz
    end = rotation_from_wxyz(bowl_quat).inv().apply(pos - bowl_pos)
    leg = spec.states[2].legs[0]
    # reached within its tolerance, or settled (speed below settle_speed) within a couple of cm
    assert np.all(np.abs(end - leg.attractor.position) < np.asarray(leg.tolerance_m) + 0.02)
    assert len(forces) > 0 and np.median(np.abs(forces)) > 3.0   # the passes press
