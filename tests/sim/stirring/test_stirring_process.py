"""The stirring process model on constructed contacts, and a short stir run of the teacher."""

import math

import numpy as np
import pytest

from lfdpipe.sim.stirring.layout import StirringScenario
from lfdpipe.sim.stirring.process import ANGLE_BINS, HEIGHT_BANDS, StirringProcess, WallContact
from lfdpipe.sim.stirring.scene import BOWL_INNER_RADIUS
from lfdpipe.sim.stirring.teacher import StirTeacherParams, run_stir_teacher

_ID = np.array([1.0, 0.0, 0.0, 0.0])
_NONE = {"right": np.zeros(3), "left": np.zeros(3)}


def _contact(angle: float, z: float, force: float = 5.0) -> WallContact:
    point = np.array([BOWL_INNER_RADIUS * math.cos(angle), BOWL_INNER_RADIUS * math.sin(angle), z])
    return WallContact(force, point, np.zeros(3))


def test_one_round_at_one_height_covers_one_band_and_counts_one_round():
    p = StirringProcess("right", stir_phase=1)
    angles = np.linspace(0.0, 2 * math.pi * 1.05, 800)
    for k, a in enumerate(angles):
        p.update(0.001 * k, 1, _contact(a, 0.03), np.zeros(3), _ID, _NONE)
    m = p.finish()
    assert m.rounds == pytest.approx(1.05, abs=1e-6) and m.rounds_completed == 1
    assert m.angular_coverage == 1.0
    assert m.coverage == pytest.approx(1.0 / HEIGHT_BANDS)
    assert m.contact_share == 1.0 and m.mean_wall_force_n == pytest.approx(5.0)
    assert m.bowl_displacement_m == 0.0 and m.bowl_rotation_deg == 0.0


def test_weak_contact_outside_stir_and_clockwise_motion():
    p = StirringProcess("left", stir_phase=1)
    for k, a in enumerate(np.linspace(0.0, -math.pi, 200)):  # clockwise half round
        p.update(0.001 * k, 1, _contact(a, 0.05), np.zeros(3), _ID, _NONE)
    for k, a in enumerate(np.linspace(0.0, math.pi, 200)):  # too weak: not counted
        p.update(0.2 + 0.001 * k, 1, _contact(a, 0.05, force=0.5), np.zeros(3), _ID, _NONE)
    for a in np.linspace(0.0, 2 * math.pi, 50):  # reach phase: not counted
        p.update(1.0, 0, _contact(a, 0.02), np.zeros(3), _ID, {"right": np.array([3.0, 4.0, 0.0]),
                                                               "left": np.zeros(3)})
    m = p.finish()
    assert m.rounds == pytest.approx(-0.5, abs=1e-6) and m.rounds_completed == 0
    assert m.angular_coverage == pytest.approx(0.5 + 1 / ANGLE_BINS, abs=1 / ANGLE_BINS)
    assert m.contact_share == pytest.approx(0.5)
    assert m.peak_force_right_n == pytest.approx(5.0) and m.peak_wall_force_n == pytest.approx(5.0)


def test_the_bowl_motion_is_measured_from_the_start_of_stirring():
    p = StirringProcess("right", stir_phase=1)
    p.update(0.0, 0, _contact(0.0, 0.03), np.array([0.5, 0.5, 0.0]), _ID, _NONE)  # before: ignored
    yaw = math.radians(4.0)
    quat = np.array([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])
    p.update(0.1, 1, _contact(0.0, 0.03), np.zeros(3), _ID, _NONE)
    p.update(0.2, 1, _contact(0.1, 0.03), np.array([0.006, 0.008, 0.0]), quat, _NONE)
    p.update(0.3, 1, _contact(0.2, 0.03), np.array([0.003, 0.0, 0.0]), _ID, _NONE)
    m = p.finish()
    assert m.bowl_displacement_m == pytest.approx(0.010) and m.bowl_displacement_end_m == pytest.approx(0.003)
    assert m.bowl_rotation_deg == pytest.approx(4.0) and m.bowl_rotation_end_deg == pytest.approx(0.0, abs=1e-6)
    assert m.stir_duration_s == pytest.approx(0.2)


def test_a_short_stir_keeps_contact_covers_the_wall_and_holds_the_bowl():
    params = StirTeacherParams(n_rounds=1, round_time_s=2.2, tempo=0.85, back_time_s=1.2)
    traces, teacher = run_stir_teacher(StirringScenario(), params, np.random.default_rng(3))
    m = traces["right"].metrics
    assert m.active_arm == "right" and m.rounds_completed == 1
    assert m.contact_share > 0.95
    assert 0.1 < m.coverage <= 1.0 and m.angular_coverage == 1.0
    assert m.bowl_displacement_m < 0.03 and m.bowl_rotation_deg < 10.0
    assert m.mean_wall_force_n == pytest.approx(params.force_n, rel=0.25)
    assert max(m.peak_force_right_n, m.peak_force_left_n, m.peak_wall_force_n) < 30.0
    # the passive (left) hand senses the reaction of the spoon's push on the bowl
    tr_a, tr_p = traces["right"], traces["left"]
    stir = tr_a.phase == 1
    fa, fp = tr_a.ee_force[stir][:, :2], tr_p.ee_force[stir][:, :2]
    assert np.corrcoef(-fa[:, 0], fp[:, 0])[0, 1] > 0.8 and np.corrcoef(-fa[:, 1], fp[:, 1])[0, 1] > 0.8
    assert [s for _t, role, s in teacher.events if role == "passive"][:4] == ["reach", "descend", "settle", "hold"]
    phases = tr_a.phase
    assert phases[0] == 0 and phases[-1] == 2 and np.all(np.diff(phases) >= 0)


def test_the_arms_stay_clear_of_each_other_and_of_the_bowl():
    """Arm-arm and arm-bowl collisions are not simulated: the layout and the teacher keep them apart."""
    import mujoco

    from lfdpipe.sim.stirring.teacher import StirTeacher
    from lfdpipe.sim.stirring.world import StirringWorld

    world = StirringWorld(StirringScenario(active="left", grasp_heading=-1.3))
    teacher = StirTeacher(world, StirTeacherParams(n_rounds=1, round_time_s=2.2, tempo=0.85, back_time_s=1.2),
                          np.random.default_rng(8))
    m = world.model
    names = [m.geom(g).name for g in range(m.ngeom)]
    right = [g for g, n in enumerate(names) if n.startswith("right_")]
    left = [g for g, n in enumerate(names) if n.startswith("left_")]
    bowl = [g for g, n in enumerate(names) if n.startswith("bowl_")]
    links = [g for g in right + left if not any(k in names[g] for k in ("spoon", "finger", "thumb"))]
    fromto = np.zeros(6)
    closest_arms = closest_bowl = 1.0
    k = 0
    while not teacher.done:
        world.step(teacher)
        k += 1
        if k % 100 == 0:
            d = world.data
            closest_arms = min([closest_arms] + [mujoco.mj_geomDistance(m, d, a, b, 0.1, fromto)
                                                 for a in right for b in left])
            closest_bowl = min([closest_bowl] + [mujoco.mj_geomDistance(m, d, a, b, 0.1, fromto)
                                                 for a in links for b in bowl])
    assert closest_arms > 0.0 and closest_bowl > 0.005
