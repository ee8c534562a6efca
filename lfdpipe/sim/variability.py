"""Random demonstration setups: what changes between the paper's 18 demonstrations.

:func:`draw_setup` draws, from a passed ``numpy.random.Generator``:

* the **vegetable**: type ``VEGETABLE_TYPES[(index // 3) % 3]`` (so nine
  consecutive indices cover every type x layout pair, like the paper's 6
  demonstrations per type over 3 layouts), length and radius from the type's
  ``VEGETABLE_SIZE_RANGES``, the radius then moved so that the mass stays in
  ``VEGETABLE_MASS_RANGE`` (50-110 g);
* the **start pose**: ``home`` plus uniform joint offsets (``START_JITTER``),
  kept if the tip is at least 12 cm above the table, nothing touches, and every
  joint is 0.15 rad inside its limits;
* the **object layout** ``index % 3``: the grater origin at a horizontal
  distance of ``LAYOUT_DISTANCES`` (30, 45, 65 cm, paper sec. IV-A) +- 3 cm
  from the start flange, in a random direction, with random yaw,
  inclination (25-55 deg) and height; the bowl 22-40 cm from the grater; all
  validated by :class:`~lfdpipe.sim.scene.Scenario`, plus an IK check that the
  stroke's ends and the hover point are reachable with the vegetable on the
  inward normal, 0.1 rad inside every joint limit;
* the **teacher**: force level ``TEACHER_FORCE_N[type]`` +- 20 %, tempo
  0.85-1.2, stroke speed 8-12 cm/s, reach time growing with the layout
  distance, 3-6 passes, tremor amplitudes.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from lfdpipe.sim.kinematics import solve_ik
from lfdpipe.sim.scene import (
    BOWL_DEPTH,
    GRATER_THICKNESS,
    JOINT_LIMITS,
    TABLE_TOP_Z,
    VEGETABLE_MASS_RANGE,
    VEGETABLE_RADIUS_RANGE,
    VEGETABLE_SIZE_RANGES,
    Scenario,
    ScenarioError,
    build_model,
    make_data,
    vegetable_mass,
)
from lfdpipe.sim.teacher import TEACHER_FORCE_N, TeacherParams

__all__ = [
    "LAYOUT_DISTANCES",
    "START_JITTER",
    "VEGETABLE_TYPES",
    "SetupError",
    "draw_setup",
    "draw_vegetable",
    "radius_for_mass",
]

VEGETABLE_TYPES: tuple[str, ...] = ("carrot", "zucchini", "cucumber")
#: Horizontal distance start flange -> grater origin per layout, m (paper: 30, 45, 65 cm).
LAYOUT_DISTANCES: tuple[float, float, float] = (0.30, 0.45, 0.65)
#: Half-width of the uniform offsets added to ``home`` for the start pose, rad.
START_JITTER: tuple[float, ...] = (0.25, 0.15, 0.25, 0.15, 0.25, 0.15, 0.4)
_HOME = np.array([0.0, -0.349066, 0.0, 1.221730, 0.0, -1.570796, 0.0])
#: Attempts (Scenario + IK checks) per setup, and raw direction draws.
_MAX_TRIES = 3000
_MAX_DRAWS = 200_000
#: Pre-filter of the grater origin before building a Scenario: horizontal
#: distance from the base axis, |y| and x, m (looser than Scenario's checks).
_PRE_RADIUS = (0.25, 0.72)
_PRE_Y = 0.48
_PRE_X = (-0.10, 0.90)


class SetupError(RuntimeError):
    """No valid setup found within the attempt budget (a bug in the ranges)."""


def radius_for_mass(length: float, mass: float) -> float:
    """Radius of the capsule of ``length`` (m) weighing ``mass`` (kg), m.

    Solves ``rho (pi r^2 (L - 2r) + 4/3 pi r^3) = mass`` (increasing in r for
    r < L / 2) by bisection.
    """
    lo, hi = 1e-4, length / 2
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if vegetable_mass(length, mid) < mass:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def draw_vegetable(rng: np.random.Generator, vegetable: str) -> tuple[float, float]:
    """(length, radius) in metres of a random vegetable of type ``vegetable``.

    Length and radius are uniform in the type's ``VEGETABLE_SIZE_RANGES``;
    the radius is then moved (within ``VEGETABLE_RADIUS_RANGE``) so that the
    mass lies in ``VEGETABLE_MASS_RANGE``.
    """
    (l_lo, l_hi), (r_lo, r_hi) = VEGETABLE_SIZE_RANGES[vegetable]
    length = float(rng.uniform(l_lo, l_hi))
    radius = float(rng.uniform(r_lo, r_hi))
    m_lo, m_hi = VEGETABLE_MASS_RANGE
    mass = vegetable_mass(length, radius)
    if not m_lo <= mass <= m_hi:
        target = min(max(mass, m_lo * 1.02), m_hi * 0.98)
        radius = radius_for_mass(length, target)
    radius = min(max(radius, VEGETABLE_RADIUS_RANGE[0]), VEGETABLE_RADIUS_RANGE[1])
    return length, round(radius, 6)


def _grater_axes(yaw: float, incl: float) -> tuple[np.ndarray, np.ndarray]:
    cy, sy, ci, si = math.cos(yaw), math.sin(yaw), math.cos(incl), math.sin(incl)
    return np.array([cy * ci, sy * ci, -si]), np.array([cy * si, sy * si, ci])


def _start_pose(rng: np.random.Generator, model: mujoco.MjModel) -> tuple[np.ndarray, np.ndarray]:
    """A start configuration near home and its flange position."""
    data = mujoco.MjData(model)
    limits = np.asarray(JOINT_LIMITS)
    for _ in range(_MAX_TRIES):
        q = _HOME + rng.uniform(-1.0, 1.0, 7) * np.asarray(START_JITTER)
        if np.any(np.abs(q) > limits - 0.15):
            continue
        data.qpos[:] = q
        mujoco.mj_forward(model, data)
        tip = data.site("vegetable_tip").xpos
        if tip[2] < TABLE_TOP_Z + 0.12 or data.ncon:
            continue
        return q, data.site("ee").xpos.copy()
    raise SetupError("no start pose near home found")


def _reachable(scenario: Scenario, params: TeacherParams) -> bool:
    """IK check of the stroke ends and the hover point, 0.1 rad inside the limits."""
    model = build_model(scenario)
    data = make_data(model, scenario)
    o = data.site("grater_frame").xpos.copy()
    rot = data.site("grater_frame").xmat.reshape(3, 3)
    n = rot[:, 2]
    limits = np.asarray(JOINT_LIMITS) - 0.1
    q0 = np.asarray(scenario.q_init)
    points = [(params.stroke_start_x, params.hover_height_m + 0.05),
              (params.stroke_start_x, 0.0), (params.stroke_end_x, 0.0),
              (params.stroke_end_x, params.lift_height_m + params.retreat_m)]
    for x, z in points:
        for y in (-0.02, 0.02):
            target = o + rot @ np.array([x, y, z])
            ik = solve_ik(model, "vegetable_tip", target, target_axis=-n, q0=q0)
            if not ik.converged or np.any(np.abs(ik.qpos) > limits):
                return False
            q0 = ik.qpos
    bowl = data.site("bowl_frame").xpos + np.array([0.0, 0.0, params.bowl_clearance_m])
    ik = solve_ik(model, "vegetable_tip", bowl, target_axis=np.array([0.0, 0.0, -1.0]), q0=q0)
    return bool(ik.converged and np.all(np.abs(ik.qpos) <= limits))


def draw_setup(rng: np.random.Generator, index: int) -> tuple[Scenario, TeacherParams]:
    """One random demonstration setup.

    Parameters
    ----------
    rng : numpy.random.Generator
        Every random choice comes from it.
    index : int
        Demonstration number: ``index % 3`` selects the object layout (30, 45
        or 65 cm from the start), ``(index // 3) % 3`` the vegetable type.

    Returns
    -------
    scenario : Scenario
        With ``q_init`` set.
    params : TeacherParams

    Raises
    ------
    SetupError
        If no valid setup is found in the attempt budget.
    """
    if index < 0:
        raise ValueError(f"draw_setup: index must be >= 0, got {index}")
    vegetable = VEGETABLE_TYPES[(index // 3) % 3]
    layout = index % 3
    length, radius = draw_vegetable(rng, vegetable)
    base = Scenario.with_vegetable(vegetable)
    model = build_model(Scenario(vegetable=vegetable, vegetable_length=length,
                                 vegetable_radius=radius,
                                 grater_position=base.grater_position))
    q_init, flange = _start_pose(rng, model)
    dist = LAYOUT_DISTANCES[layout] + float(rng.uniform(-0.03, 0.03))
    params = TeacherParams(
        force_n=round(TEACHER_FORCE_N[vegetable] * float(rng.uniform(0.8, 1.2)), 4),
        n_passes=int(rng.integers(3, 7)),
        tempo=round(float(rng.uniform(0.85, 1.2)), 4),
        stroke_speed=round(float(rng.uniform(0.08, 0.12)), 4),
        reach_time_s=round(2.5 + 3.0 * dist, 4),
        tremor_m=round(float(rng.uniform(0.0005, 0.0015)), 6),
        tremor_fast_m=round(float(rng.uniform(0.0001, 0.0003)), 6),
    )
    tries = 0
    for _ in range(_MAX_DRAWS):
        beta = float(rng.uniform(-math.pi, math.pi))
        xy = flange[:2] + dist * np.array([math.cos(beta), math.sin(beta)])
        # cheap pre-filter (directions off the table or out of reach)
        if not (_PRE_RADIUS[0] <= math.hypot(xy[0], xy[1]) <= _PRE_RADIUS[1]
                and abs(xy[1]) <= _PRE_Y and _PRE_X[0] <= xy[0] <= _PRE_X[1]):
            continue
        tries += 1
        if tries > _MAX_TRIES:
            break
        yaw = float(rng.uniform(-math.pi, math.pi))
        incl = math.radians(float(rng.uniform(25.0, 55.0)))
        # board's lower end (x = +0.10) above the table, plus 1-8 cm of clearance
        z = 0.10 * math.sin(incl) + GRATER_THICKNESS + float(rng.uniform(0.01, 0.08))
        gb = float(rng.uniform(-math.pi, math.pi))
        bowl_xy = xy + float(rng.uniform(0.22, 0.40)) * np.array([math.cos(gb), math.sin(gb)])
        try:
            scenario = Scenario(
                grater_position=(round(float(xy[0]), 5), round(float(xy[1]), 5), round(z, 5)),
                grater_yaw=round(yaw, 6), grater_inclination=round(incl, 6),
                bowl_position=(round(float(bowl_xy[0]), 5), round(float(bowl_xy[1]), 5),
                               TABLE_TOP_Z + BOWL_DEPTH),
                bowl_yaw=round(float(rng.uniform(-math.pi, math.pi)), 6),
                vegetable=vegetable, vegetable_length=round(length, 6), vegetable_radius=radius,
                q_init=tuple(round(float(v), 6) for v in q_init),
            )
        except ScenarioError:
            continue
        if _reachable(scenario, params):
            return scenario, params
    raise SetupError(f"draw_setup(index={index}): no valid layout {layout} for a "
                     f"{length:.3f} m {vegetable} in {min(tries, _MAX_TRIES)} attempts")
