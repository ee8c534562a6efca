"""The stirring scene: both arms and the bowl compile; the grasp weld holds the bowl under a push."""

import math

import mujoco
import numpy as np
import pytest

from lfdpipe.sim.controller import CartesianCommand, HybridImpedanceController
from lfdpipe.sim.kinematics import solve_ik
from lfdpipe.sim.scene import ARM_JOINTS
from lfdpipe.sim.stirring.layout import StirringScenario
from lfdpipe.sim.stirring.scene import (
    BOWL_MASS,
    activate_grasp,
    arm_index,
    build_arm_model,
    build_stirring_model,
)
from lfdpipe.sim.stirring.teacher import grasp_pose


@pytest.mark.parametrize("active", ["right", "left"])
def test_the_scene_has_both_arms_the_bowl_and_an_inactive_grasp(active):
    passive = "left" if active == "right" else "right"
    grasp = math.pi / 2 if passive == "left" else -math.pi / 2
    m = build_stirring_model(StirringScenario(active=active, grasp_heading=grasp))
    assert (m.nq, m.nv, m.nu) == (7 + 7 + 7, 7 + 7 + 6, 14)
    for side in ("right", "left"):
        for j in ARM_JOINTS:
            m.joint(f"{side}_{j}")
        m.sensor(f"{side}_wrist_force")
    m.geom(f"{active}_spoon")
    m.site(f"{passive}_grip")
    with pytest.raises(KeyError):
        m.geom(f"{passive}_spoon")
    assert m.body_subtreemass[m.body("bowl").id] == pytest.approx(BOWL_MASS)
    eq = m.equality("grasp")
    assert m.eq_type[eq.id] == mujoco.mjtEq.mjEQ_WELD and not m.eq_active0[eq.id]
    assert m.body(int(eq.obj1id[0])).name == f"{passive}_gripper"


def test_the_bowl_stands_still_on_the_table():
    m = build_stirring_model(StirringScenario())
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    bowl = m.body("bowl").id
    p0 = d.xpos[bowl].copy()
    for _ in range(500):
        mujoco.mj_step(m, d)  # the arms fall (no torque): they touch nothing
    assert np.linalg.norm(d.xpos[bowl] - p0) < 5e-4
    assert not any(w.number for w in d.warning)


def _held_bowl(grasp: bool, push_n: float) -> float:
    """Horizontal displacement of the bowl (m) after 0.6 s of a ``push_n`` push, held by the left arm."""
    sc = StirringScenario(active="right", grasp_heading=math.pi / 2)
    m = build_stirring_model(sc)
    d = mujoco.MjData(m)
    arms = {s: arm_index(m, s, sc.role(s)) for s in ("right", "left")}
    d.qpos[arms["right"].qpos] = sc.q_right
    # the left gripper on the rim, found by IK on the arm alone
    m_arm = build_arm_model("left", "passive")
    rot = np.eye(3)
    point, quat = grasp_pose(np.asarray(sc.bowl_position), rot, sc.grasp_heading)
    ik = solve_ik(m_arm, "left_grip", point, quat, np.asarray(sc.q_left))
    assert ik.converged
    d.qpos[arms["left"].qpos] = ik.qpos
    mujoco.mj_forward(m, d)
    law = HybridImpedanceController(m, "left_grip", joints=(arms["left"].qpos, arms["left"].dof))
    cmd = CartesianCommand(pos=d.site_xpos[arms["left"].tcp].copy(), quat=quat / np.linalg.norm(quat),
                           stiffness_factor=np.full(3, 1000.0 / 1500.0))
    q_right = np.asarray(sc.q_right)
    bowl = m.body("bowl").id
    if grasp:
        activate_grasp(m, d)
    p0 = None
    for k in range(900):
        mujoco.mj_step1(m, d)
        r = arms["right"]
        d.ctrl[r.ctrl] = d.qfrc_bias[r.dof] + 400 * (q_right - d.qpos[r.qpos]) - 20 * d.qvel[r.dof]
        d.ctrl[arms["left"].ctrl] = law.torques(d, cmd, np.zeros(3), False, m.opt.timestep)
        if k == 300:  # settled: push along +x (away from the arms)
            p0 = d.xpos[bowl].copy()
            d.xfrc_applied[bowl, :3] = [push_n, 0.0, 0.0]
        mujoco.mj_step2(m, d)
    assert not any(w.number for w in d.warning)
    return float(np.hypot(*(d.xpos[bowl] - p0)[:2]))


def test_the_grasp_holds_the_bowl_under_a_modest_push():
    held = _held_bowl(grasp=True, push_n=5.0)
    free = _held_bowl(grasp=False, push_n=5.0)
    assert held < 0.01  # 5 N into a ~1000 N/m hand: ~5 mm
    assert free > 0.1   # 5 N against ~2 N of table friction: the bowl slides away
