"""A periodic state's orientation with a free twist (``LimitCycle.free_twist``): the runtime commands the direction of
the tool axis the demonstrations held in the co-rotating frame and leaves the twist about it where the arm has it.

No physics: the runtime is put in the press of a limit cycle and given observations by hand.
"""

import json
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from lfdpipe.fsm import spec as S
from lfdpipe.fsm.runtime import Observation, SkillRunner
from lfdpipe.rotations import tool_axis, twist_about, twist_about_z

GOLDEN = Path(__file__).resolve().parent / "golden"
TCP = np.array([0.0, 0.0, 0.262])


def _cycle(free_twist: bool, tcp=TCP) -> S.LimitCycle:
    """A stir like the stirring spec's (r* 77 mm, ω 2.3 rad/s, a 26 cm spoon), on state 1 of the right arm."""
    return S.LimitCycle(arm="right", state=1, frame="bowl", tcp_m=list(map(float, tcp)), radius_m=0.077,
                        height_m=0.042, entry_radius_m=0.045, entry_height_m=0.19, omega_rad_s=2.3, k_radial=5.0,
                        k_axial=5.0, quaternion=[-0.165, -0.428, -0.887, -0.052], force_n=5.0, force_sd_n=1.0,
                        stiffness=[1500.0, 1500.0, 1500.0], rounds=3.0, timeout_s=30.0, after_arm="left",
                        after_state=1, criterion=0.78, demonstrated={"rounds": [3.0], "force_n": [5.0]},
                        free_twist=free_twist)


@pytest.fixture(scope="module")
def right_arm() -> S.FsmSpec:
    return S.ArmsSpec.from_dict(json.loads((GOLDEN / "fsm_stirring_right.json").read_text())).arm("right")


def _press_command(spec, cycle, obs):
    runner = SkillRunner(spec, 0.01, max_lead_rad=math.pi, cycles=[cycle])
    runner.state, runner._cycle_stage = 1, 2  # in the press
    return runner.command(obs)


@pytest.mark.parametrize("tcp", [TCP, np.array([0.05, 0.0, 0.2])])
def test_a_free_twist_commands_the_tool_axis_of_the_cycle_and_leaves_the_twist_where_the_arm_has_it(right_arm, tcp):
    """On random angles about the bowl, twists about the tool axis and small swings: the free command's tool axis is
    the cycle's at θ, it turns the measured orientation by a swing only (no twist about the tool axis), and the tool
    point's set-point is the full orientation's (the twist does not move it); the full command twists back."""
    rng = np.random.default_rng(3)
    bowl = (np.array([0.6, 0.1, 0.0]), np.array([1.0, 0.0, 0.0, 0.0]))
    u = tcp / np.linalg.norm(tcp)
    free_c, full_c = _cycle(True, tcp), _cycle(False, tcp)
    q_rel = Rotation.from_quat(free_c.quaternion, scalar_first=True)
    for _ in range(20):
        theta, roll = rng.uniform(-np.pi, np.pi, 2)
        swing = Rotation.from_rotvec(np.cross(u, rng.normal(size=3)) * 0.05)
        q = Rotation.from_rotvec([0, 0, theta]) * q_rel * swing * Rotation.from_rotvec(u * roll)
        tip = bowl[0] + [0.07 * np.cos(theta), 0.07 * np.sin(theta), 0.04]
        obs = Observation(ee_pos=tip - q.apply(tcp), ee_quat=q.as_quat(scalar_first=True),
                          objects={"bowl": bowl, "left": bowl})
        free, full = _press_command(right_arm, free_c, obs), _press_command(right_arm, full_c, obs)
        r_free, r_full = (Rotation.from_quat(c.quat, scalar_first=True) for c in (free, full))
        desired = (Rotation.from_rotvec([0, 0, theta]) * q_rel).apply(u)          # the cycle's tool axis at θ
        np.testing.assert_allclose(r_free.apply(u), desired, atol=1e-6)
        np.testing.assert_allclose(free.pos + r_free.apply(tcp), full.pos + r_full.apply(tcp), atol=1e-9)
        assert abs((q.inv() * r_free).as_rotvec() @ u) < 1e-6                    # a swing, no twist
        assert abs((q.inv() * r_full).as_rotvec() @ u) > 0.01 or abs(roll) < 0.02  # the full one twists back


def test_the_tool_axis_is_the_tool_point_direction_or_ee_z():
    np.testing.assert_allclose(tool_axis([0.0, 0.0, 0.262]), [0.0, 0.0, 1.0])
    np.testing.assert_allclose(tool_axis([0.0, 0.0, 0.0]), [0.0, 0.0, 1.0])
    np.testing.assert_allclose(tool_axis([0.3, 0.0, 0.4]), [0.6, 0.0, 0.8])


@settings(max_examples=80, deadline=None)
@given(st.integers(0, 2**32 - 1), st.floats(-3.0, 3.0))
def test_the_twist_about_an_axis_is_the_angle_turned_about_it_after_any_swing(seed, tau):
    """``twist_about(swing · R_u(τ), u) = τ`` for a swing whose axis is normal to u; about z it is ``twist_about_z``."""
    rng = np.random.default_rng(seed)
    u = rng.normal(size=3)
    u /= np.linalg.norm(u)
    swing = Rotation.from_rotvec(np.cross(u, rng.normal(size=3)) * rng.uniform(0, 0.5))
    rel = swing * Rotation.from_rotvec(u * tau)
    assert twist_about(rel, u)[0] == pytest.approx(tau, abs=1e-9)
    r = Rotation.from_rotvec(rng.normal(size=3))
    assert twist_about(r, np.array([0.0, 0.0, 1.0]))[0] == pytest.approx(twist_about_z(r)[0], abs=1e-12)
