"""Random stirring setups: what changes between demonstrations (seeded, from a passed generator).

:func:`draw_stirring_setup` draws, in this order, from a ``numpy.random.Generator``:

* the **role assignment** is not drawn: demo ``index`` of a run of ``n`` has the right arm active for
  the first half (``index < ceil(n / 2)``) and the left arm for the second half — the paper's protocol
  (phase 1 right active, phase 2 left active, N = 6 demonstrations each for n = 12) — or, with
  ``active = "right"`` or ``"left"``, that arm in every demonstration (one phase: one role's data set);
* the **bowl**: underside centre uniform in ``BOWL_X_RANGE`` x ``BOWL_Y_RANGE`` (0.40-0.52 m,
  +-6 cm), yaw uniform in [0, 2 pi); the **grasp**: the rim point facing the passive arm's base, +-25
  deg;
* the **start poses**: each arm at ``START_HOME`` (the grating world's home, elbow up, tool down, 0.53
  m in front of its base) plus uniform joint offsets ``START_JITTER``;
* the **teacher** (:class:`~lfdpipe.sim.stirring.teacher.StirTeacherParams`): force 3.5-7 N, 2.2-3.2 s
  per round, 2-4 rounds, tempo 0.85-1.2, spoon tilt 15-25 deg, stirring height 3.6-4.6 cm with a
  drift of 0.8-1.6 cm every 1.2-2 rounds, hold stiffness 600-1400 N/m (25-50 N m/rad), durations of
  the free moves, approach speed 2-3 cm/s, slow tremor 0.5-1.5 mm, force wander 3-8 %;

then checks with inverse kinematics on the arm alone (:func:`~lfdpipe.sim.stirring.scene.build_arm_model`)
that the active arm reaches 8 points of the stirring circle at the lowest and highest tip height with
the spoon tilted, and the passive arm the grasp pose, every joint 0.1 rad inside its limit; a failed
check redraws the bowl, grasp, start poses and teacher (up to ``_MAX_TRIES`` times).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from lfdpipe.sim.kinematics import solve_ik
from lfdpipe.sim.scene import JOINT_LIMITS
from lfdpipe.sim.stirring.layout import BOWL_X_RANGE, BOWL_Y_RANGE, SIDES, StirringScenario
from lfdpipe.sim.stirring.scene import BOWL_INNER_RADIUS, SPOON_RADIUS, build_arm_model
from lfdpipe.sim.stirring.teacher import StirTeacherParams, grasp_pose, stir_quat
from lfdpipe.sim.paths import quat_mul, shortest_arc, tool_z
from lfdpipe.sim.variability import SetupError

__all__ = ["ACTIVE_ARMS", "GRASP_SPREAD_DEG", "START_HOME", "START_JITTER", "active_side", "draw_stirring_setup", "reachable"]

START_HOME: tuple[float, ...] = (0.0, -0.349066, 0.0, 1.221730, 0.0, -1.570796, 0.0)
START_JITTER: tuple[float, ...] = (0.15, 0.10, 0.15, 0.10, 0.15, 0.10, 0.3)
#: The grasp point's heading: the passive arm's side of the bowl (+y for the left arm) +- this, degrees.
GRASP_SPREAD_DEG: float = 25.0
_MAX_TRIES = 50
_LIMIT_MARGIN = 0.1  # rad


#: Who stirs (``[source] active_arm``): the paper's protocol (right for the first half of a run, then left),
#: or one arm in every demonstration (one phase of the protocol: the data set of one role).
ACTIVE_ARMS = ("protocol", "right", "left")


def active_side(index: int, n: int, active: str = "protocol") -> str:
    """The active arm of demo ``index`` of a run of ``n``: with ``active = "protocol"`` the paper's protocol,
    ``"right"`` for the first half (``index < ceil(n/2)``) and ``"left"`` after; else ``active`` itself."""
    if not (isinstance(n, int) and n >= 1 and 0 <= index < n):
        raise ValueError(f"active_side: need 0 <= index < n, got index={index!r}, n={n!r}")
    if active not in ACTIVE_ARMS:
        raise ValueError(f"active_side: active must be one of {list(ACTIVE_ARMS)}, got {active!r}")
    if active != "protocol":
        return active
    return "right" if index < (n + 1) // 2 else "left"


def _draw_params(rng: np.random.Generator) -> StirTeacherParams:
    u = rng.uniform
    return StirTeacherParams(
        force_n=float(u(3.5, 7.0)), round_time_s=float(u(2.2, 3.2)), n_rounds=int(rng.integers(2, 5)),
        tempo=float(u(0.85, 1.2)), tilt_deg=float(u(15.0, 25.0)), stir_height_m=float(u(0.036, 0.046)),
        height_drift_m=float(u(0.008, 0.016)), drift_rounds=float(u(1.2, 2.0)),
        hold_stiffness=float(u(600.0, 1400.0)), hold_rot_stiffness=float(u(25.0, 50.0)),
        reach_time_s=float(u(2.0, 2.8)), passive_reach_time_s=float(u(1.5, 2.1)), dip_time_s=float(u(0.8, 1.1)),
        grasp_time_s=float(u(0.5, 0.8)), back_time_s=float(u(1.5, 2.1)), approach_speed=float(u(0.02, 0.03)),
        tremor_m=float(u(0.0005, 0.0015)), force_tremor=float(u(0.03, 0.08)))


def _site_quat(model: mujoco.MjModel, q: np.ndarray, site: str) -> np.ndarray:
    data = mujoco.MjData(model)
    data.qpos[:] = q
    mujoco.mj_kinematics(model, data)
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, data.site(site).xmat)
    return quat


def _ik_ok(model: mujoco.MjModel, site: str, pos: np.ndarray, quat: np.ndarray, q0: np.ndarray) -> np.ndarray | None:
    res = solve_ik(model, site, pos, quat, q0, tol_pos=1e-4, tol_rot=1e-3)
    if not res.converged or np.any(np.abs(res.qpos) > np.asarray(JOINT_LIMITS) - _LIMIT_MARGIN):
        return None
    return res.qpos


def reachable(scenario: StirringScenario, params: StirTeacherParams) -> bool:
    """Whether both arms reach their task poses (see the module docstring)."""
    rot = np.eye(3)
    c, s = math.cos(scenario.bowl_yaw), math.sin(scenario.bowl_yaw)
    rot[:2, :2] = [[c, -s], [s, c]]
    bowl = np.asarray(scenario.bowl_position)
    active, passive = scenario.active, scenario.passive
    m_a = build_arm_model(active, "active")
    site_a = f"{active}_spoon_tip"
    q = scenario.q_init(active)
    start_quat = _site_quat(m_a, q, site_a)
    ref = quat_mul(shortest_arc(tool_z(start_quat), np.array([0.0, 0.0, -1.0])), start_quat)
    tilt = math.radians(params.tilt_deg)
    for height in (params.stir_height_m - params.height_drift_m, params.stir_height_m + params.height_drift_m):
        for k in range(8):
            theta = 2 * math.pi * k / 8
            radial = np.array([math.cos(theta), math.sin(theta), 0.0])
            target = bowl + (BOWL_INNER_RADIUS - SPOON_RADIUS) * radial + height * rot[:, 2]
            q_k = _ik_ok(m_a, site_a, target, stir_quat(ref, radial, tilt), q)
            if q_k is None:
                return False
            q = q_k
    m_p = build_arm_model(passive, "passive")
    site_p = f"{passive}_grip"
    q_p = scenario.q_init(passive)
    point, quat = grasp_pose(bowl, rot, scenario.grasp_heading)
    return (_ik_ok(m_p, site_p, point + np.array([0.0, 0.0, 0.06]), quat, q_p) is not None
            and _ik_ok(m_p, site_p, point, quat, q_p) is not None)


def draw_stirring_setup(rng: np.random.Generator, index: int, n: int,
                        active: str = "protocol") -> tuple[StirringScenario, StirTeacherParams]:
    """The scenario and teacher of demo ``index`` of a run of ``n`` (see the module docstring); ``active``:
    who stirs (:func:`active_side`).

    Raises
    ------
    SetupError
        No reachable setup within ``_MAX_TRIES`` draws.
    """
    active = active_side(index, n, active)
    passive = SIDES[1 - SIDES.index(active)]
    home = np.asarray(START_HOME)
    for _ in range(_MAX_TRIES):
        x, y = float(rng.uniform(*BOWL_X_RANGE)), float(rng.uniform(*BOWL_Y_RANGE))
        yaw = float(rng.uniform(0.0, 2 * math.pi))
        side = math.pi / 2 if passive == "left" else -math.pi / 2  # the passive arm's side of the bowl
        heading = side + math.radians(float(rng.uniform(-GRASP_SPREAD_DEG, GRASP_SPREAD_DEG)))
        starts = {side: home + rng.uniform(-1.0, 1.0, 7) * np.asarray(START_JITTER) for side in SIDES}
        params = _draw_params(rng)
        scenario = StirringScenario(active=active, bowl_position=(x, y, 0.0), bowl_yaw=yaw, grasp_heading=heading,
                                    q_right=tuple(starts["right"]), q_left=tuple(starts["left"]))
        if reachable(scenario, params):
            return scenario, params
    raise SetupError(f"no reachable stirring setup in {_MAX_TRIES} draws (index {index})")


