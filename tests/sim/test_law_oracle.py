"""Oracle: the hybrid impedance law (plain-float arithmetic, one stacked product) equals its
equation written with numpy on the same states, to rounding."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from lfdpipe.sim import Scenario, build_model
from lfdpipe.sim.controller import CartesianCommand, HybridImpedanceController, ImpedanceGains
from lfdpipe.sim.scene import make_data


def reference_torques(model, data, site, gains: ImpedanceGains, cmd: CartesianCommand, force_on_tool,
                      in_contact, dt, integral, posture):
    """``tau = J^T [F; T] + qfrc_bias + N (K_q (q_0 - q) - D_q qdot)`` term by term (the class docstring)."""
    sid = model.site(site).id
    jacp, jacr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
    mujoco.mj_jacSite(model, data, jacp, jacr, sid)
    jac = np.vstack([jacp, jacr])
    twist = jac @ data.qvel
    R = cmd.frame
    e_pos = R.T @ (cmd.pos - data.site_xpos[sid])
    e_vel = R.T @ (cmd.vel - twist[:3])
    f = cmd.stiffness_factor * np.asarray(gains.stiffness) * e_pos + np.asarray(gains.damping) * e_vel + cmd.force
    f_err = cmd.force + R.T @ force_on_tool
    for i in range(3):
        if cmd.force_axes[i]:
            if in_contact:
                integral[i] = np.clip(integral[i] + gains.force_ki * f_err[i] * dt, -gains.force_integral_limit,
                                      gains.force_integral_limit)
            f[i] += gains.force_kp * f_err[i] + integral[i]
    q = np.empty(4)
    mujoco.mju_mat2Quat(q, data.site_xmat[sid])
    site_rot = Rotation.from_quat(q, scalar_first=True)
    err_world = (Rotation.from_quat(cmd.quat, scalar_first=True) * site_rot.inv()).as_rotvec()
    torque = gains.rot_stiffness * err_world - gains.rot_damping * twist[3:]
    null = np.eye(model.nv) - jac.T @ np.linalg.solve(jac @ jac.T + 1e-4 * np.eye(6), jac)
    posture_term = gains.posture_stiffness * (posture - data.qpos) - gains.posture_damping * data.qvel
    return jac.T @ np.concatenate([R @ f, torque]) + data.qfrc_bias + null @ posture_term


@pytest.fixture(scope="module")
def arm():
    scenario = Scenario()
    model = build_model(scenario)
    return model, scenario


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1), st.booleans(), st.booleans())
def test_the_law_equals_its_equation(arm, seed, force_z, in_contact):
    model, scenario = arm
    rng = np.random.default_rng(seed)
    data = make_data(model, scenario)
    data.qpos[:] += rng.normal(size=model.nq) * 0.2
    data.qvel[:] = rng.normal(size=model.nv) * 0.5
    mujoco.mj_forward(model, data)
    gains = ImpedanceGains(stiffness=tuple(rng.uniform(100, 2000, 3)), damping=tuple(rng.uniform(5, 80, 3)))
    frame = Rotation.random(random_state=rng).as_matrix()
    small = Rotation.from_rotvec(rng.normal(size=3) * 0.3)
    site = "vegetable_tip"
    sid = model.site(site).id
    q_site = np.empty(4)
    mujoco.mju_mat2Quat(q_site, data.site_xmat[sid])
    cmd = CartesianCommand(frame=frame, pos=data.site_xpos[sid] + rng.normal(size=3) * 0.02,
                           vel=rng.normal(size=3) * 0.05,
                           quat=(small * Rotation.from_quat(q_site, scalar_first=True)).as_quat(scalar_first=True),
                           stiffness_factor=rng.uniform(0, 1, 3), force=np.array([0.0, 0.0, -rng.uniform(2, 15)]),
                           force_axes=np.array([False, False, force_z])).validate()
    force_on_tool = rng.normal(size=3) * 5
    posture = data.qpos.copy() + rng.normal(size=model.nq) * 0.1
    law = HybridImpedanceController(model, site, gains, posture=posture)
    integral = np.zeros(3)
    for step in range(3):  # the integral carries over
        got = law.torques(data, cmd, force_on_tool, in_contact, 0.002)
        want = reference_torques(model, data, site, gains, cmd, force_on_tool, in_contact, 0.002, integral, posture)
        np.testing.assert_allclose(got, want, rtol=1e-10, atol=1e-9)
        np.testing.assert_allclose(law.force_integral, integral, rtol=0, atol=1e-12)
