"""The simulated demonstrator and the setup variability.

Fast: one short demonstration, determinism, the setup draws.  Slow: the
teacher over 30 random setups (the expert reference: nearly every pass
successful).
"""

from __future__ import annotations

import collections
import dataclasses
import json
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from lfdpipe.sim import Scenario, build_model, make_data
from lfdpipe.sim import scene as sc
from lfdpipe.sim.teacher import TEACHER_FORCE_N, TeacherParams, run_teacher
from lfdpipe.sim.trace import PHASE_LABELS
from lfdpipe.sim.variability import (
    LAYOUT_DISTANCES,
    VEGETABLE_TYPES,
    draw_setup,
    draw_vegetable,
    radius_for_mass,
)

SHORT = {"n_passes": 2, "reach_time_s": 2.5, "trash_time_s": 1.5}


@pytest.fixture(scope="module")
def short_run():
    scenario = Scenario()
    params = TeacherParams(force_n=12.0, **SHORT)
    return scenario, params, run_teacher(scenario, params, np.random.default_rng(7))


def _grater_axes(trace):
    rot = Rotation.from_quat(trace.objects["grater"][1][0], scalar_first=True).as_matrix()
    return rot[:, 0], rot[:, 2]


def test_teacher_run_completes_in_phase_order(short_run):
    _scenario, params, trace = short_run
    phase = trace.phase
    assert phase[0] == 0 and phase[-1] == 2
    assert np.all(np.diff(phase) >= 0), "phases must come in the order reach, grate, trash"
    assert set(phase.tolist()) == {0, 1, 2} and len(PHASE_LABELS) == 3
    stages = [s for _, s in trace.scenario["stage_events"]]
    assert stages[:2] == ["reach", "approach"] and stages[-2:] == ["retreat", "trash"]
    assert stages.count("slide") == params.n_passes
    # reach takes its time; the whole run stops shortly after reaching the bowl
    t_grate = trace.t[np.argmax(phase == 1)]
    assert params.reach_time_s <= t_grate <= params.reach_time_s + 1.5
    t_trash = trace.t[np.argmax(phase == 2)]
    assert trace.duration_s - t_trash < params.retreat_time_s + params.trash_time_s + 1.0


def test_teacher_passes_succeed_and_metrics_add_up(short_run):
    scenario, params, trace = short_run
    assert [p.outcome for p in trace.passes] == ["success"] * params.n_passes
    m = trace.metrics
    assert m.n_passes == m.successful_passes == params.n_passes
    assert m.grated_g == pytest.approx(sum(p.grated_g for p in trace.passes), rel=1e-3)
    assert 1.0 < m.grated_g / m.n_passes < 4.0  # a few grams per pass
    assert m.w_init_g == pytest.approx(trace.vegetable["mass_g"])
    assert m.w_init_g - m.grated_g == pytest.approx(m.w_fin_g)  # nothing broke
    assert m.h_fin_m < m.h_init_m == scenario.vegetable_length
    for p in trace.passes:
        assert p.coverage > 0.95 and p.max_force_n < 25.0
        assert np.all(trace.phase[(trace.t >= p.t_start) & (trace.t <= p.t_end)] == 1)


def test_teacher_presses_at_its_force_and_touches_nothing_else(short_run):
    _scenario, params, trace = short_run
    _, normal = _grater_axes(trace)
    f_n = trace.ee_force @ normal
    # mid-stroke (the middle third of every pass): the force level +- 15 %
    for p in trace.passes:
        a = p.t_start + (p.t_end - p.t_start) * 0.4
        b = p.t_start + (p.t_end - p.t_start) * 0.6
        mid = f_n[(trace.t >= a) & (trace.t <= b)]
        assert mid.mean() == pytest.approx(params.force_n, rel=0.15)
    free = trace.phase != 1
    assert np.all(trace.ee_force[free] == 0.0), "reach and trash must not touch anything"
    # joint torques within the actuator limits; quaternions unit
    assert np.all(np.abs(trace.joint_torque) <= np.asarray(sc.TORQUE_LIMITS) + 1e-9)
    np.testing.assert_allclose(np.linalg.norm(trace.ee_quat, axis=1), 1.0, atol=1e-9)


def test_teacher_stops_above_the_bowl(short_run):
    scenario, params, trace = short_run
    ee = trace.ee_pos[-1]
    z_tool = Rotation.from_quat(trace.ee_quat[-1], scalar_first=True).as_matrix()[:, 2]
    tip = ee + (sc.TOOL_LENGTH + trace.metrics.h_fin_m) * z_tool
    target = np.asarray(scenario.bowl_position) + [0.0, 0.0, params.bowl_clearance_m]
    assert np.linalg.norm(tip - target) < 0.02
    assert z_tool[2] < -math.cos(math.radians(10))  # vegetable upright, tip down


def test_teacher_trace_provenance(short_run):
    scenario, params, trace = short_run
    d = json.loads(json.dumps(trace.scenario))
    assert Scenario(**d["scene"]) == scenario
    assert TeacherParams(**d["teacher"]) == params
    assert len(d["teacher_realised"]["lateral_m"]) == params.n_passes
    assert trace.rate_hz == 500.0
    np.testing.assert_allclose(trace.t, np.arange(trace.t.size) / 500.0)


def test_teacher_is_deterministic():
    scenario = Scenario.with_vegetable("cucumber")
    params = TeacherParams(force_n=10.0, n_passes=1, reach_time_s=2.0, trash_time_s=1.2)
    a = run_teacher(scenario, params, np.random.default_rng(11), trace_hz=250.0)
    b = run_teacher(scenario, params, np.random.default_rng(11), trace_hz=250.0)
    for name in ("t", "ee_pos", "ee_quat", "ee_force", "ee_torque", "joint_pos", "joint_vel",
                 "joint_torque", "phase"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert a.passes == b.passes and a.metrics == b.metrics
    c = run_teacher(scenario, params, np.random.default_rng(12), trace_hz=250.0)
    assert not np.array_equal(a.ee_pos, c.ee_pos)  # the tremor differs


def test_teacher_params_validation():
    with pytest.raises(ValueError, match="n_passes must be an integer >= 1"):
        TeacherParams(n_passes=0)
    with pytest.raises(ValueError, match="force_n must be a positive number"):
        TeacherParams(force_n=-1.0)
    with pytest.raises(ValueError, match="must start on the upper board"):
        TeacherParams(stroke_start_x=-0.05)
    with pytest.raises(ValueError, match="force_ramp_s"):
        TeacherParams(force_ramp_s=1.0)


# ------------------------------------------------------------ variability --

def test_draw_vegetable_stays_in_the_mass_range():
    rng = np.random.default_rng(0)
    for vegetable in VEGETABLE_TYPES:
        (l_lo, l_hi), _ = sc.VEGETABLE_SIZE_RANGES[vegetable]
        for _ in range(200):
            length, radius = draw_vegetable(rng, vegetable)
            assert l_lo <= length <= l_hi
            assert sc.VEGETABLE_RADIUS_RANGE[0] <= radius <= sc.VEGETABLE_RADIUS_RANGE[1]
            mass = sc.vegetable_mass(length, radius)
            assert sc.VEGETABLE_MASS_RANGE[0] <= mass <= sc.VEGETABLE_MASS_RANGE[1], (
                vegetable, length, radius, mass)
    assert sc.vegetable_mass(0.2, radius_for_mass(0.2, 0.08)) == pytest.approx(0.08)


def test_draw_setup_layouts_types_and_teacher():
    rng = np.random.default_rng(42)
    for index in range(6):
        scenario, params = draw_setup(rng, index)
        assert scenario.vegetable == VEGETABLE_TYPES[(index // 3) % 3]
        assert scenario.q_init is not None
        model = build_model(scenario)
        data = make_data(model, scenario)
        flange = data.site("ee").xpos
        grater = np.asarray(scenario.grater_position)
        dist = math.hypot(*(grater[:2] - flange[:2]))
        assert abs(dist - LAYOUT_DISTANCES[index % 3]) <= 0.03 + 1e-9, (index, dist)
        assert data.ncon == 0
        assert 0.8 <= params.force_n / TEACHER_FORCE_N[scenario.vegetable] <= 1.2
        assert 3 <= params.n_passes <= 6 and 0.85 <= params.tempo <= 1.2
        mass = scenario.vegetable_mass
        assert sc.VEGETABLE_MASS_RANGE[0] <= mass <= sc.VEGETABLE_MASS_RANGE[1]
        # JSON round trip of the provenance convention
        assert Scenario(**json.loads(json.dumps(dataclasses.asdict(scenario)))) == scenario


def test_draw_setup_is_deterministic():
    a = [draw_setup(np.random.default_rng(5), i) for i in (0, 2)]
    b = [draw_setup(np.random.default_rng(5), i) for i in (0, 2)]
    assert a == b
    assert draw_setup(np.random.default_rng(6), 0) != a[0]
    with pytest.raises(ValueError, match="index must be >= 0"):
        draw_setup(np.random.default_rng(0), -1)


# ---------------------------------------------------------- the expert --

@pytest.mark.slow
def test_teacher_over_30_random_setups():
    """The expert reference: every demonstration completes, >= 97 % of passes succeed."""
    rng = np.random.default_rng(2024)
    outcomes: collections.Counter[str] = collections.Counter()
    for index in range(30):
        scenario, params = draw_setup(rng, index)
        trace = run_teacher(scenario, params, rng)
        outcomes.update(p.outcome for p in trace.passes)
        assert trace.metrics.n_passes == params.n_passes, (index, trace.passes)
        assert np.all(trace.ee_force[trace.phase != 1] == 0.0), index
    total = sum(outcomes.values())
    print("teacher over 30 setups:", dict(outcomes), f"{outcomes['success'] / total:.1%}")
    assert outcomes["success"] >= 0.97 * total, outcomes
