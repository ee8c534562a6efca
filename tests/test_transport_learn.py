"""Learning the transport FSM (lfdpipe.transport.learn), the dyad follower (lfdpipe.sim.transport.dyad) and the
spec the fit writes."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from lfdpipe.transport.learn import (CueOptions, DemoPrimitives, cue_fire_time, learn_fsm, response, spec_primitive,
                                     state_name)
from lfdpipe.transport.primitives import (Phase, SegmentOptions, dyad_truth, profile, segment_primitives,
                                          velocity_knots)

ROOT = Path(__file__).resolve().parents[1]
RATE = 100.0
HOLD = 0.15


def _follower_force(t, boundaries, rng, truth_t=8.0, latency=0.45):
    """fx of a follower that commits once |fx| > truth_t has held ``latency`` s: at each (time, sign, slope) the
    force rises linearly from 0 until the response, then decays to 0 over 1 s; N(0, 0.2 N) noise."""
    f = np.zeros_like(t)
    responses = []
    for t_b, sign, slope in boundaries:
        t_r = t_b + truth_t / slope + latency
        peak = slope * (t_r - t_b)
        rise = (t >= t_b) & (t < t_r)
        fall = (t >= t_r) & (t < t_r + 1.0)
        f[rise] += sign * slope * (t[rise] - t_b)
        f[fall] += sign * peak * (1 - (t[fall] - t_r))
        responses.append((t_r, sign * slope))
    return f + rng.normal(0, 0.2, t.shape), responses


def _demo(seed):
    """A run: stand, walk forward 0.5 m/s, stop, walk again, stop — segments from the segmenter, and the
    follower's fx pulled at each start (+) and stop (−) with a drawn slope."""
    rng = np.random.default_rng(seed)
    phases = [Phase((0.5, 0.0, 0.0), 1.0, 3.0), Phase((0.0, 0.0, 0.0), 0.8, 2.5),
              Phase((0.5, 0.0, 0.0), 1.0, 3.0), Phase((0.0, 0.0, 0.0), 0.8, 2.5)]
    t, v, knots = profile(phases, RATE, lead_s=2.0)
    segs = tuple(segment_primitives(t, v + rng.normal(0, 0.005, v.shape)))
    starts = [s.start_s for s in segs if spec_primitive(s) in ("accelerate", "decelerate")]
    kinds = [spec_primitive(s) for s in segs if spec_primitive(s) in ("accelerate", "decelerate")]
    pulls = [(tb, 1.0 if k == "accelerate" else -1.0, float(rng.uniform(20, 45))) for tb, k in zip(starts, kinds)]
    fx, responses = _follower_force(t, pulls, rng)
    wrench = np.zeros((len(t), 6))
    wrench[:, 0] = fx
    return DemoPrimitives(f"demo_{seed}", t, segs, wrench), responses


def test_learns_the_primitive_states_and_cues_of_a_walk_and_stop_task():
    demos = [_demo(s)[0] for s in range(6)]
    fsm = learn_fsm(demos, CueOptions(hold_s=HOLD))
    names = {s.name: s for s in fsm.states}
    assert set(names) == {"stop", "accelerate(fwd+)", "constant(fwd+)", "decelerate(fwd+)"}
    assert fsm.initial == "stop"
    assert names["constant(fwd+)"].velocity == pytest.approx((0.5, 0.0, 0.0), abs=0.02)
    assert names["accelerate(fwd+)"].velocity == names["constant(fwd+)"].velocity  # the ramp lands on the walk
    assert names["accelerate(fwd+)"].duration_s == pytest.approx(1.0, abs=0.25)
    assert names["decelerate(fwd+)"].velocity == (0.0, 0.0, 0.0)
    edges = {(tr.source, tr.target): tr for tr in fsm.transitions}
    assert set(edges) == {("stop", "accelerate(fwd+)"), ("accelerate(fwd+)", "constant(fwd+)"),
                          ("constant(fwd+)", "decelerate(fwd+)"), ("decelerate(fwd+)", "stop")}
    go, halt = edges["stop", "accelerate(fwd+)"].cue, edges["constant(fwd+)", "decelerate(fwd+)"].cue
    assert (go.component, go.direction) == ("fx", "positive")
    assert (halt.component, halt.direction) == ("fx", "negative")
    assert edges["accelerate(fwd+)", "constant(fwd+)"].cue is None
    # the threshold is the force hold_s before the follower's response: T + s (L − hold) = 8 + s · 0.3 N
    for cue in (go, halt):
        assert cue.hold_s == HOLD
        assert 8.0 + 20 * 0.3 - 1.0 < cue.threshold < 8.0 + 45 * 0.3 + 1.0


def test_response_finds_the_onset_and_the_bend_of_a_pull():
    rng = np.random.default_rng(2)
    t = np.arange(0, 6, 1 / RATE)
    f, [(t_r, slope)] = _follower_force(t, [(2.0, 1.0, 30.0)], rng)
    wrench = np.zeros((len(t), 6))
    wrench[:, 0] = f
    r = response(t, wrench, 2.1, "fx", "positive", CueOptions())
    assert r is not None
    assert r.onset_s == pytest.approx(2.0, abs=0.05)
    assert r.response_s == pytest.approx(t_r, abs=0.05)
    assert r.slope == pytest.approx(30.0, rel=0.1)
    assert response(t, wrench, 2.1, "fx", "negative", CueOptions()) is None  # no rise the other way


def test_cue_fire_time_needs_the_hold():
    t = np.arange(0, 2, 0.01)
    f = np.where((t > 0.5) & (t < 0.6), 10.0, 0.0) + np.where(t > 1.0, 10.0, 0.0)
    assert cue_fire_time(t, f, 5.0, 0.2, 0.0, 2.0) == pytest.approx(1.2, abs=0.011)  # the 0.1 s jolt is ignored
    assert cue_fire_time(t, f, 5.0, 0.05, 0.0, 2.0) == pytest.approx(0.56, abs=0.011)
    assert cue_fire_time(t, f, 20.0, 0.0, 0.0, 2.0) is None


def test_velocity_knots_and_the_dyad_truth():
    t = np.arange(0, 10, 0.01)
    lead = np.interp(t, [0, 2, 3, 6, 7, 10], [0, 0, 0.5, 0.5, 0, 0])
    follow = np.interp(t, [0, 2.4, 3.4, 6.4, 7.4, 10], [0, 0, 0.5, 0.5, 0, 0])
    np.testing.assert_allclose(velocity_knots(t, lead[:, None]), [2, 3, 6, 7], atol=0.011)
    walked = [np.column_stack([v, 0 * v, 0 * v]) for v in (lead, follow)]
    truth = dyad_truth(t, walked, SegmentOptions(min_duration_s=0.3))
    changes = t[1:][truth[1:] != truth[:-1]]
    # the pair's plan: accelerating from the leader's start to the follower's end, walking, decelerating
    np.testing.assert_allclose(changes, [2.0, 3.4, 6.0, 7.4], atol=0.011)
    assert truth[int(4.5 * 100)] == "fwd+:constant lat:stop yaw:stop"


def test_the_fitted_spec_validates_against_its_schema():
    from lfdpipe.config import load_config
    from lfdpipe.transport.pipeline import to_spec
    from lfdpipe.transport.spec import validate_document

    cfg = load_config(ROOT / "pipelines" / "transport.toml")
    fsm = learn_fsm([_demo(s)[0] for s in range(4)], CueOptions(hold_s=HOLD))
    prov = {"lfdpipe_version": "0", "pipeline": "p.toml", "inputs": {}, "seed": 0, "options": {}}
    spec = to_spec(fsm, cfg, prov)
    validate_document(spec.to_dict(), Path("transport.json"))
    assert {s.name for s in spec.states} == {s.name for s in fsm.states}
    assert state_name(_demo(0)[0].segments[0]) == "stop"


# ---------------------------------------------------------------------------
# the dyad follower (no physics: fabricated observations)


def _observation(t, fx):
    from lfdpipe.sim.transport.carriers import CarrierObservation

    w = np.zeros(6)
    w[0] = fx
    return CarrierObservation(t=t, wrench=w, table_pos=np.zeros(3),
                              table_quat=np.array([1.0, 0, 0, 0]), camera=None, ball_table=np.zeros(3))


def test_the_follower_switches_after_its_threshold_held_and_its_reaction():
    from lfdpipe.sim.transport.dyad import DyadPhase, DyadPlan, FollowerCarrier, FollowerModel

    plan = DyadPlan((DyadPhase("stand", 0.0, (0.0, 0.0, 0.0)), DyadPhase("forward", 1.0, (0.4, 0.0, 0.0))))
    model = FollowerModel({"fx": 8.0, "fy": 3.0, "tz": 1.0}, hold_s=0.15, reaction_s=0.25, mismatch=0.0)
    f = FollowerCarrier(model, plan, -0.6, np.random.default_rng(0))
    f.start(np.zeros(6), np.zeros(6))
    dt = 0.002
    for k in range(int(3.0 / dt)):
        t = k * dt
        # a 20 N jolt before the plan changes is ignored (nothing new to do); then a pull of 20 N/s
        fx = 20.0 if 0.3 < t < 0.6 else 20.0 * max(0.0, t - 1.0)
        f.control(dt, _observation(t, fx))
    st = f.status()
    assert st["n_switches"] == 1 and st["cue"] == "fx"
    assert st["t_cross"] == pytest.approx(1.4, abs=0.005)
    assert st["t_switch"] == pytest.approx(1.4 + 0.15 + 0.25, abs=0.005)
    assert st["v_fwd"] > 0.3  # it walks the agreed speed after its ramp


def test_the_leader_plan_draw_is_seeded_and_alternates_moves_and_stops():
    from lfdpipe.sim.transport.dyad import draw_plan

    a, b = draw_plan(np.random.default_rng(5), 40.0), draw_plan(np.random.default_rng(5), 40.0)
    assert a == b
    names = [p.name for p in a.phases]
    assert names[0] == "stand" and names[-1] == "stop"
    assert all(n == "stop" for prev, n in zip(names, names[1:]) if prev in ("turn_left", "turn_right", "left", "right"))


@pytest.mark.slow
def test_the_learning_half_runs_from_dyad_runs_to_a_valid_spec(tmp_path):
    """simulate dyads → ingest → segment-primitives → learn transport → evaluate primitives on two short runs:
    the same seed writes the same bytes, every stage writes its artifact, the spec loads (schema, eq. 10)."""
    from lfdpipe.config import load_config
    from lfdpipe.ingest import run_ingest
    from lfdpipe.io import sha256_file
    from lfdpipe.sim.transport.dyad import run_simulate_dyads_stage, simulate_dyads
    from lfdpipe.transport.pipeline import run_evaluate_primitives, run_learn_transport, run_segment_primitives
    from lfdpipe.transport.spec import load_spec

    pipeline = tmp_path / "t.toml"
    pipeline.write_text(f"""
[pipeline]
extends = "{ROOT / 'pipelines' / 'transport.toml'}"
name = "transport"
raw = "{tmp_path / 'raw'}"
work = "{tmp_path / 'work'}"
processed = "{tmp_path / 'processed'}"
reports = "{tmp_path / 'reports'}"

[source]
generator = "dyads"
n = 2
seed = 3

[dyads]
duration_s = 20.0

[transport_fit]
min_count = 1
""")
    cfg = load_config(pipeline)
    paths = run_simulate_dyads_stage(cfg)
    again = simulate_dyads(1, 3, tmp_path / "again", 20.0)
    assert sha256_file(again[0]) == sha256_file(paths[0])
    run_ingest(cfg)
    run_segment_primitives(cfg)
    spec = load_spec(run_learn_transport(cfg))
    assert spec.initial == "stop" and len(spec.states) >= 3
    assert any(t.cue is not None and t.cue.component == "fx" and t.cue.direction == "positive"
               for t in spec.transitions if t.source == "stop")
    from lfdpipe.io import read_json
    from lfdpipe.transport.pipeline import cues_path

    cues = read_json(cues_path(cfg.pipeline))
    assert cues["provenance"]["inputs"] == spec.provenance.inputs and cues["provenance"]["options"]
    report = run_evaluate_primitives(cfg).read_text()
    assert "boundary F" in report and "Timing" in report


def test_transport_fit_refuses_vision_gains_that_violate_eq10(tmp_path):
    from lfdpipe.config import load_config
    from lfdpipe.errors import ConfigError

    bad = tmp_path / "bad.toml"
    bad.write_text(f'[pipeline]\nextends = "{ROOT / "pipelines" / "transport.toml"}"\nname = "transport"\n'
                   f'raw = "r"\nwork = "w"\nprocessed = "p"\nreports = "q"\n\n[transport_fit]\nkp_y = 0.5\n')
    with pytest.raises(ConfigError, match=r"eq\. 10.*K_p,y must be < 0, got 0.5"):
        load_config(bad)


def test_follower_wrench_is_in_the_walking_frame_and_tared():
    """A grip yawed +90° (walking forward = world +y): a world +y pull after the tare is +fx, a world +x pull is
    −fy; z and the yaw torque are unchanged; the mean over the first tare_s is removed."""
    from types import SimpleNamespace

    from lfdpipe.transport.pipeline import follower_wrench

    t = np.arange(0.0, 2.0, 0.01)
    yaw = np.pi / 2
    quat = np.tile([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)], (t.size, 1))  # (w, x, y, z)
    force = np.tile([0.0, 0.0, -9.0], (t.size, 1))  # the carried weight, tared away
    force[t >= 1.0] += [2.0, 5.0, 0.0]
    torque = np.zeros((t.size, 3))
    torque[t >= 1.0] = [0.0, 1.5, 0.7]
    demo = SimpleNamespace(t=t, meta={}, arms={"rear": SimpleNamespace(force=force, torque=torque, quat=quat)})
    w = follower_wrench(demo, "rear", tare_s=0.5)
    assert w.shape == (t.size, 6)
    np.testing.assert_allclose(w[t < 1.0], 0.0, atol=1e-12)
    np.testing.assert_allclose(w[-1], [5.0, -2.0, 0.0, 1.5, 0.0, 0.7], atol=1e-12)
