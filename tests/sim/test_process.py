"""Process model of grating (removal, shrink, break, passes), the world and the controllers.

Fast tests (a few seconds in all) plus one slow test: the fixed-path replay that
loses contact as the vegetable shortens while the force loop keeps grating.
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import math

import mujoco
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from lfdpipe.sim import Scenario, build_model, solve_ik
from lfdpipe.sim import scene as sc
from lfdpipe.sim.controller import (
    CartesianCommand,
    HybridImpedanceController,
    ImpedanceGains,
    JointTrajectoryController,
    quat_error,
)
from lfdpipe.sim.process import (
    MATERIALS,
    MIN_LENGTH,
    ContactReading,
    PassDetector,
    ProcessParams,
    VegetableMaterial,
    capsule_inertia,
)
from lfdpipe.sim.teacher import Teacher, TeacherParams
from lfdpipe.sim.trace import PASS_OUTCOMES
from lfdpipe.sim.world import GratingWorld, SimulationError

CARROT = MATERIALS["carrot"]


# ----------------------------------------------------------------- helpers --

class _Stroke:
    """Press on the blade with a force ramp, slide ``distance`` in +x (or -x), stop.

    Hybrid control in the grater frame: tangent impedance (1500 N/m), force
    loop along the normal (feed-forward + PI); the force ramps from 0 so the
    tip comes down at about F / 60 N s/m.
    """

    def __init__(self, world: GratingWorld, force: float, distance: float, *, x0: float = -0.06,
                 speed: float = 0.08, settle: float = 0.7, hold: float = 0.3):
        self.world = world
        self.origin, self.frame = world.site_pose("grater_frame")
        self.ctl = HybridImpedanceController(world.model, "vegetable_tip")
        self.force, self.distance, self.x0, self.speed = force, distance, x0, speed
        self.settle, self.hold = settle, hold
        self.quat = np.empty(4)
        mujoco.mju_mat2Quat(self.quat, world.data.site_xmat[self.ctl.site_id])
        self.done = False
        self.cmd = CartesianCommand(frame=self.frame, quat=self.quat,
                                    stiffness_factor=np.array([1.0, 1.0, 0.0]),
                                    force_axes=np.array([False, False, True]))

    def __call__(self, world):
        t = world.time
        dur = abs(self.distance) / self.speed
        sign = math.copysign(1.0, self.distance)
        if t < self.settle:
            x, v = self.x0, 0.0
        elif t < self.settle + dur:
            x, v = self.x0 + sign * self.speed * (t - self.settle), sign * self.speed
        else:
            x, v = self.x0 + self.distance, 0.0
            self.done = t > self.settle + dur + self.hold
        cmd = self.cmd
        cmd.pos = self.origin + self.frame @ np.array([x, 0.0, 0.0])
        cmd.vel = v * self.frame[:, 0]
        cmd.force = np.array([0.0, 0.0, -self.force * min(t / 0.4, 1.0)])
        return self.ctl.torques(world.data, cmd, world.contacts.force_on_tool,
                                world.in_contact, world.dt), 1


def _world_at(scenario: Scenario, x: float, gap: float = 0.003, **kwargs) -> GratingWorld:
    """A world whose vegetable tip is ``gap`` above grater-frame x, on the inward normal."""
    model = build_model(scenario)
    pos = np.asarray(scenario.grater_position)
    rot = Rotation.from_quat(sc.grater_quat(scenario.grater_yaw, scenario.grater_inclination),
                             scalar_first=True).as_matrix()
    ik = solve_ik(model, "vegetable_tip", pos + x * rot[:, 0] + gap * rot[:, 2],
                  target_axis=-rot[:, 2])
    assert ik.converged, ik
    return GratingWorld(dataclasses.replace(scenario, q_init=tuple(ik.qpos)), **kwargs)


def _run_stroke(force, distance, *, vegetable="carrot", x0=-0.06):
    """Run one stroke; return (world, mean blade force while sliding, forward distance slid
    in blade contact, N and m)."""
    world = _world_at(Scenario.with_vegetable(vegetable), x0)
    ctl = _Stroke(world, force, distance, x0=x0)
    g_id = world.model.site("grater_frame").id
    tip_id = world.model.site("vegetable_tip").id
    forces, slid, x_prev = [], 0.0, None
    world.grated_sliding_kg = 0.0  # grated while the set-point moves (test bookkeeping)
    while not ctl.done:
        before = world.process.grated_kg
        world.step(ctl)
        if ctl.settle < world.time <= ctl.settle + abs(distance) / ctl.speed:
            world.grated_sliding_kg += world.process.grated_kg - before
        rot = world.data.site_xmat[g_id].reshape(3, 3)
        x = float(rot[:, 0] @ (world.data.site_xpos[tip_id] - world.data.site_xpos[g_id]))
        c = world.contacts
        if c.blade_normal > 0 and x_prev is not None:
            forces.append(c.blade_normal)
            if world.time > ctl.settle:
                slid += max(x - x_prev, 0.0)
        x_prev = x
    return world, float(np.mean(forces[-int(abs(distance) / ctl.speed / world.dt):])), slid


def _reading(normal: float, v_x: float, world: GratingWorld) -> ContactReading:
    """A synthetic blade contact with normal force ``normal`` sliding at ``v_x`` along +x."""
    _, rot = world.site_pose("grater_frame")
    return ContactReading(n_contacts=1, normal_total=normal, blade_normal=normal,
                          grater_normal=normal, blade_velocity=v_x * rot[:, 0])


# ------------------------------------------------------- removal (oracle) --

@pytest.mark.parametrize(("force", "speed", "duration"), [(8.0, 0.1, 1.0), (14.0, 0.05, 2.0),
                                                          (10.0, 0.2, 0.3)])
def test_removal_rate_is_archard(force, speed, duration):
    """Synthetic contact: removed mass = k_w (F - F_min) v T exactly."""
    world = GratingWorld(Scenario())
    proc = world.process
    reading = _reading(force, speed, world)
    n = round(duration / world.dt)
    for k in range(n):
        proc.update(k * world.dt, world.dt, reading, world.data)
    expected_g = CARROT.wear_g_per_nm * (force - CARROT.f_min_n) * speed * duration
    assert 1e3 * proc.grated_kg == pytest.approx(expected_g, rel=1e-9)
    assert proc.broken_kg == 0.0
    assert proc.length == pytest.approx(Scenario().vegetable_length - proc.grated_kg
                                        / (sc.DENSITY_VEGETABLE * math.pi * proc.radius**2))


@pytest.mark.parametrize(("force", "speed"), [(CARROT.f_min_n - 0.5, 0.1), (CARROT.f_min_n, 0.1),
                                              (12.0, -0.1), (12.0, 0.0)])
def test_nothing_removed_below_f_min_or_backwards_synthetic(force, speed):
    world = GratingWorld(Scenario())
    reading = _reading(force, speed, world)
    for k in range(500):
        world.process.update(k * world.dt, world.dt, reading, world.data)
    assert world.process.grated_kg == 0.0
    assert world.process.length == Scenario().vegetable_length


def test_removal_stops_at_the_holder():
    world = GratingWorld(Scenario())
    reading = _reading(30.0, 5.0, world)  # absurd rate: eat the whole carrot quickly
    for k in range(5000):
        world.process.update(k * world.dt, world.dt, reading, world.data)
    assert world.process.length == pytest.approx(MIN_LENGTH)
    assert world.process.mass_kg == pytest.approx(sc.vegetable_mass(MIN_LENGTH, 0.015))


# ------------------------------------------------- removal in the physics --

def test_removed_mass_grows_with_excess_force_times_distance():
    """Simulated strokes at 2 forces x 2 distances: grated = k_w (F - F_min) d within 6 %.

    F is the measured mean blade normal force while sliding and d the forward
    distance the tip slid in blade contact; the commanded values are 8 / 14 N
    and 4 / 9 cm.  The ratio grated / ((F - F_min) d) must be k_w in every case.
    """
    ratios = {}
    for force in (8.0, 14.0):
        for distance in (0.04, 0.09):
            world, f_mean, slid = _run_stroke(force, distance)
            assert f_mean == pytest.approx(force, rel=0.05)
            assert slid == pytest.approx(distance, abs=0.006)
            grated = 1e3 * world.process.grated_kg
            ratios[force, distance] = grated / ((f_mean - CARROT.f_min_n) * slid)
            assert world.process.broken_kg == 0.0
    for key, r in ratios.items():
        assert r == pytest.approx(CARROT.wear_g_per_nm, rel=0.06), (key, ratios)
    # twice the excess force x distance, about twice the mass
    assert ratios[14.0, 0.09] / ratios[8.0, 0.04] == pytest.approx(1.0, rel=0.08)


@pytest.mark.parametrize(("force", "distance"), [(2.5, 0.08), (12.0, -0.08)],
                         ids=["below-f-min", "backwards"])
def test_no_removal_below_f_min_or_sliding_backwards(force, distance):
    """Nothing at all while the stroke moves; the stick-slip settling at the ends
    (the tip springs back a little in +x) may grate micrograms."""
    x0 = -0.06 if distance > 0 else 0.06
    world, f_mean, _ = _run_stroke(force, distance, x0=x0)
    assert world.grated_sliding_kg == 0.0
    assert 1e3 * world.process.grated_kg < 0.005
    assert f_mean == pytest.approx(force, rel=0.1)  # the stroke did press


# ----------------------------------------------------------------- shrink --

def test_tip_retreats_as_mass_is_removed():
    """After a stroke the capsule, the tip site and the mass properties are those
    of a vegetable compiled at the new length."""
    world, _, _ = _run_stroke(14.0, 0.09)
    proc, m = world.process, world.model
    length = proc.length
    assert Scenario().vegetable_length - length > 0.001  # over 1 mm grated
    ref = build_model(Scenario(vegetable_length=length))
    g = m.geom("vegetable").id
    np.testing.assert_allclose(m.geom_size[g], ref.geom("vegetable").size, atol=1e-6)
    np.testing.assert_allclose(m.geom_pos[g], ref.geom("vegetable").pos, atol=1e-6)
    np.testing.assert_allclose(m.site("vegetable_tip").pos, [0, 0, length], atol=1e-6)
    b = m.body("vegetable").id
    np.testing.assert_allclose(m.body_mass[b], ref.body("vegetable").mass, rtol=1e-4)
    np.testing.assert_allclose(m.body_inertia[b], ref.body("vegetable").inertia, rtol=1e-3)
    np.testing.assert_allclose(m.body_ipos[b], ref.body("vegetable").ipos, atol=1e-6)
    np.testing.assert_allclose(m.body_subtreemass, ref.body_subtreemass, rtol=1e-5)
    # the tip really moved: in world coordinates it is (TOOL_LENGTH + length) down the tool axis
    mujoco.mj_kinematics(m, world.data)
    ee = world.data.site("ee")
    tip = world.data.site("vegetable_tip").xpos
    np.testing.assert_allclose(
        tip, ee.xpos + (sc.TOOL_LENGTH + length) * ee.xmat.reshape(3, 3)[:, 2], atol=1e-6)
    # bookkeeping: everything lost was grated
    metrics = world.process.finish(world.time)
    assert metrics.w_init_g - metrics.grated_g == pytest.approx(metrics.w_fin_g, abs=1e-9)
    assert metrics.h_fin_m == pytest.approx(length)


def test_capsule_inertia_matches_the_compiler():
    for length, radius in [(0.10, 0.01), (0.13, 0.015), (0.35, 0.02)]:
        m = build_model(Scenario(vegetable_length=length, vegetable_radius=radius))
        mass, inertia = capsule_inertia(length, radius)
        assert mass == pytest.approx(m.body("vegetable").mass[0], rel=1e-9)
        np.testing.assert_allclose(inertia, m.body("vegetable").inertia, rtol=1e-9)


# --------------------------------------------------------------- breaking --

def test_force_above_the_limit_breaks_the_vegetable():
    """Pressing a carrot with 55 N (limit 45 N): pieces break off; lost, not grated."""
    world = _world_at(Scenario(), -0.02)
    ctl = _Stroke(world, 55.0, 0.0, x0=-0.02, settle=1.0, hold=0.0)
    world.run(ctl, max_time=2.0)
    proc = world.process
    assert proc.breaks, "the vegetable must break"
    piece = CARROT.break_fraction * (Scenario().vegetable_length - MIN_LENGTH)
    kg_per_m = sc.DENSITY_VEGETABLE * math.pi * 0.015**2
    assert proc.broken_kg >= 0.9 * piece * kg_per_m
    # pressing without a stroke grates (almost) nothing: only the re-contacts
    # after each break slip a little
    assert proc.grated_kg < 0.05 * proc.broken_kg
    m = proc.finish(world.time)
    assert m.w_init_g - m.grated_g - m.w_fin_g == pytest.approx(1e3 * proc.broken_kg)
    assert m.w_init_g - m.grated_g > m.w_fin_g + 5.0  # grams lost to breakage
    assert m.h_fin_m < Scenario().vegetable_length - 0.9 * piece


def test_break_synthetic_once_per_overload():
    world = GratingWorld(Scenario())
    proc = world.process
    over = ContactReading(n_contacts=1, normal_total=60.0)
    for k in range(50):  # 50 ms above the limit: one break (refractory 0.2 s)
        proc.update(k * world.dt, world.dt, over, world.data)
    assert len(proc.breaks) == 1
    assert proc.grated_kg == 0.0
    lost = CARROT.break_fraction * (0.13 - MIN_LENGTH)
    assert proc.length == pytest.approx(0.13 - lost)
    # a short spike above the limit is filtered out
    world2 = GratingWorld(Scenario())
    for k in range(3):
        world2.process.update(k * world.dt, world.dt, over, world2.data)
    assert world2.process.breaks == []


def test_too_high_force_pass_is_flagged():
    """A zucchini stroke at 24 N: over its 21 N bending threshold, under 32 N breaking."""
    world, _, _ = _run_stroke(24.0, 0.12, vegetable="zucchini", x0=-0.06)
    metrics = world.process.finish(world.time)
    (event,) = world.process.passes
    assert event.outcome == "force_too_high"
    assert event.max_force_n > MATERIALS["zucchini"].too_high_force_n
    assert not world.process.breaks and metrics.successful_passes == 0


def test_successful_stroke_is_a_pass():
    world, _, _ = _run_stroke(12.0, 0.16, x0=-0.085)
    metrics = world.process.finish(world.time)
    (event,) = world.process.passes
    assert event.outcome == "success" and event.coverage > 0.95 and event.grated_g > 0.5
    assert metrics.n_passes == metrics.successful_passes == 1
    assert event.grated_g == pytest.approx(metrics.grated_g)


# ---------------------------------------------------------- pass detector --

def _detect(path, force, material=CARROT):
    """Feed grater-frame tip positions (n, 3) with blade forces (n,) to a detector."""
    det = PassDetector(material, ProcessParams())
    grated = 0.0
    for k, (p, f) in enumerate(zip(path, force)):
        grated += 0.001 * max(f - material.f_min_n, 0.0)
        det.update(k * 0.001, np.asarray(p), f, f, f, grated, False)
    det.close(len(path) * 0.001, grated)
    return det.passes


def _line(x0, x1, z, n):
    return np.column_stack([np.linspace(x0, x1, n), np.zeros(n), np.full(n, z)])


def test_pass_detector_outcomes():
    above = _line(-0.085, 0.08, 0.05, 50)  # well above the zone: not a pass
    stroke = _line(-0.085, 0.08, -0.004, 1000)
    hover = _line(-0.085, 0.08, 0.01, 1000)
    ok = _detect(np.vstack([above, stroke, above]), np.r_[np.zeros(50), np.full(1000, 10.0),
                                                          np.zeros(50)])
    assert [p.outcome for p in ok] == ["success"] and ok[0].coverage == pytest.approx(1.0)
    assert ok[0].max_force_n == 10.0
    missed = _detect(hover, np.zeros(1000))
    assert [p.outcome for p in missed] == ["missed_target"]
    part = np.full(1000, 10.0)
    part[300:] = 1.0  # under F_min after 30 % of the stroke
    lost = _detect(stroke, part)
    assert [p.outcome for p in lost] == ["contact_lost"] and lost[0].coverage < 0.6
    high = _detect(stroke, np.full(1000, CARROT.too_high_force_n + 1))
    assert [p.outcome for p in high] == ["force_too_high"]
    short = _detect(_line(-0.085, -0.03, -0.004, 300), np.full(300, 10.0))
    assert short == []  # sweeps under half of the blade: no pass


def test_back_and_forth_on_the_surface_gives_two_passes():
    there = _line(-0.085, 0.08, -0.004, 1000)
    back = _line(0.08, -0.085, -0.004, 1000)
    passes = _detect(np.vstack([there, back, there]), np.full(3000, 10.0))
    assert [p.outcome for p in passes] == ["success", "success"]
    assert all(p.outcome in PASS_OUTCOMES for p in passes)


# ------------------------------------------------------------- validation --

def test_material_and_params_validation():
    with pytest.raises(ValueError, match="f_min_n < too_high_force_n < break_force_n"):
        dataclasses.replace(CARROT, too_high_force_n=50.0)
    with pytest.raises(ValueError, match="not one of"):
        VegetableMaterial("potato", 1, 1, 3, 2, 0.5, 0.5)
    with pytest.raises(ValueError, match="coverage_success"):
        ProcessParams(coverage_success=1.5)
    with pytest.raises(ValueError, match="stiffness"):
        ImpedanceGains(stiffness=(1.0, 2.0))
    with pytest.raises(ValueError, match="frame must be orthonormal"):
        CartesianCommand(frame=2 * np.eye(3)).validate()
    with pytest.raises(ValueError, match="trace_hz"):
        GratingWorld(Scenario(), trace_hz=300.0)
    with pytest.raises(ValueError, match="does not match"):
        GratingWorld(Scenario(), material=MATERIALS["cucumber"])
    with pytest.raises(ValueError, match="strictly increasing"):
        JointTrajectoryController(np.zeros(3), np.zeros((3, 7)))


def test_quat_error_matches_scipy():
    rng = np.random.default_rng(3)
    for _ in range(20):
        a, b = Rotation.random(2, random_state=rng.integers(1 << 31))
        qa, qb = a.as_quat(scalar_first=True), b.as_quat(scalar_first=True)
        expected = (a * b.inv()).as_rotvec()
        np.testing.assert_allclose(quat_error(qa, qb), expected, atol=1e-9)


def test_material_table_is_complete():
    assert set(MATERIALS) == set(sc.VEGETABLE_PRESETS)
    for name, (length, radius) in sc.VEGETABLE_PRESETS.items():
        mass = sc.vegetable_mass(length, radius)
        assert sc.VEGETABLE_MASS_RANGE[0] <= mass <= sc.VEGETABLE_MASS_RANGE[1], name


# ------------------------------------------------------------------ world --

def test_world_trace_provenance_round_trips():
    world = _world_at(Scenario.with_vegetable("zucchini"), -0.06)
    ctl = _Stroke(world, 9.0, 0.05)
    world.run(ctl, max_time=3.0)
    trace = world.trace({"note": "x"})
    d = json.loads(json.dumps(trace.scenario))
    assert Scenario(**d["scene"]) == world.scenario
    assert d["material"]["name"] == "zucchini" and d["note"] == "x"
    n = trace.t.size
    np.testing.assert_allclose(trace.t, np.arange(n) / 500.0)
    assert n == pytest.approx(world.step_count / 2, abs=1)
    # quaternions unit and continuous; the grater does not move
    np.testing.assert_allclose(np.linalg.norm(trace.ee_quat, axis=1), 1.0, atol=1e-9)
    assert np.all(np.sum(trace.ee_quat[1:] * trace.ee_quat[:-1], axis=1) > 0)
    gpos, _gquat = trace.objects["grater"]
    np.testing.assert_allclose(gpos, np.tile(world.scenario.grater_position, (n, 1)), atol=1e-12)
    # the wrench: the environment pushes the tool out of the grater with about 9 N
    _, rot = world.site_pose("grater_frame")
    late = trace.ee_force[-100:] @ rot[:, 2]
    assert late.mean() == pytest.approx(9.0, rel=0.1)
    assert np.all(trace.ee_force[0] == 0.0)
    assert trace.vegetable["mass_g"] == pytest.approx(86.86, abs=0.01)


def test_world_fails_loudly_on_a_mujoco_warning(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # MuJoCo appends the warning to ./MUJOCO_LOG.TXT
    world = GratingWorld(Scenario())

    def wild(w):
        return np.full(7, 1e9), 0  # clipped to the limits; still flings the arm

    world.model.opt.timestep = 0.05  # and a step too long for that
    world.dt = 0.05
    with pytest.raises(SimulationError, match="MuJoCo warning"):
        for _ in range(2000):
            world.step(wild)


def test_run_raises_on_timeout():
    world = GratingWorld(Scenario())
    with pytest.raises(SimulationError, match="did not finish within 0.5 s"):
        world.run(_Never(), max_time=0.5)


class _Never:
    """Gravity compensation only; never done."""

    done = False

    def __call__(self, world):
        return world.data.qfrc_bias.copy(), 0


# ------------------------------------------------------- the key effect --

@pytest.mark.slow
def test_fixed_path_replay_loses_contact_while_force_loop_keeps_grating():
    """The paper's position replay (Table II, *pos*; Fig. 12) in simulation.

    A teacher with the force loop grates 6 passes; every one succeeds although
    the carrot shortens by about 2.5 mm per pass.  One of its stroke cycles
    (pass 2, top -> press -> slide -> lift -> back to the top), recorded in
    joint space, is then replayed five times in a row by a stiff joint PD on a
    carrot of the length it had when that cycle was recorded: the first replay
    grates like the teacher, the later ones press less and less as the carrot
    shortens (the soft contact of recipe A makes it a decay over a few strokes,
    not a cliff) and lose contact over most of the blade.
    """
    scenario = Scenario()
    params = TeacherParams(force_n=12.0, n_passes=6, lateral_spread_m=0.0, tremor_m=0.0,
                           tremor_fast_m=0.0, force_tremor=0.0, force_jitter=0.0,
                           speed_jitter=0.0)
    world = GratingWorld(scenario, trace_hz=1000.0)
    teacher = Teacher(world, params, np.random.default_rng(0))
    lengths = []
    stage = None
    while not teacher.done:
        world.step(teacher)
        if teacher.stage != stage:
            stage = teacher.stage
            if stage == "descend":
                lengths.append((world.time, world.process.length))
    trace = world.trace()
    assert [p.outcome for p in trace.passes] == ["success"] * 6
    assert all(p.grated_g > 1.0 for p in trace.passes)

    (t_a, length_a), (t_b, _) = lengths[1], lengths[2]
    k_a, k_b = round(t_a * 1000), round(t_b * 1000)
    q = trace.joint_pos[k_a:k_b + 1]
    qd = trace.joint_vel[k_a:k_b + 1]
    cycle = t_b - t_a
    n_rep = 5
    t_rep = np.concatenate([np.arange(q.shape[0] - 1) * 0.001 + r * cycle for r in range(n_rep)]
                           + [np.array([n_rep * cycle])])
    q_rep = np.vstack([q[:-1]] * n_rep + [q[-1:]])
    qd_rep = np.vstack([qd[:-1]] * n_rep + [qd[-1:]])
    replay_scenario = dataclasses.replace(scenario, vegetable_length=round(length_a, 6),
                                          q_init=tuple(q[0]))
    replay = GratingWorld(replay_scenario)
    replay.data.qvel[:] = qd[0]
    mujoco.mj_forward(replay.model, replay.data)
    ctl = JointTrajectoryController(t_rep, q_rep, qd_rep)
    replay.run(ctl, max_time=n_rep * cycle + 1.0)
    rtrace = replay.trace()
    outcomes = [p.outcome for p in rtrace.passes]
    grated = [p.grated_g for p in rtrace.passes]
    print("replay outcomes", outcomes, "grated g", np.round(grated, 3),
          "coverage", [round(p.coverage, 2) for p in rtrace.passes])
    assert len(outcomes) == n_rep, outcomes
    assert outcomes[0] == "success" and grated[0] > 0.5, (outcomes, grated)
    assert all(o in ("missed_target", "contact_lost") for o in outcomes[-2:]), outcomes
    assert all(a > b for a, b in itertools.pairwise(grated)), grated  # decays stroke by stroke
    assert grated[-1] < 0.1 * grated[0], grated
    assert rtrace.metrics.successful_passes <= 2
    # the force loop on the same kind of stroke: every pass grates about as much as the first
    assert min(p.grated_g for p in trace.passes) > 0.8 * trace.passes[0].grated_g
