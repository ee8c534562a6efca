"""The MuJoCo world of the bimanual stirring task (Pais & Billard, HRI'14).

Two KUKA LWR 4+ arms (the grating world's ``robot.xml``, attached twice with ``mujoco.MjSpec.attach``
under the name prefixes ``right_`` and ``left_``) stand side by side behind a table, both facing +x,
mirrored about the x-z plane. A bowl stands on the table between them. For a demonstration one arm is
*active* and carries a spoon (a capsule), the other is *passive* and carries a gripper that grasps the
bowl's rim by a weld equality constraint, switched on when the grasp is made.

Frames and units
----------------
World frame = ``base`` (the frame every recorded pose is in): origin on the table top midway between
the two arm bases, z up, x forward over the table, y to the left. The right arm's base is at
``(0, -ARM_Y, 0)``, the left arm's at ``(0, +ARM_Y, 0)``, both with the identity orientation. Metres,
radians, kilograms, newtons; quaternions ``(w, x, y, z)``.

``bowl`` (body and site ``bowl_frame``)
    Origin at the centre of the bowl's underside (on the table top when the bowl stands), z up the
    bowl's axis, x at heading ``bowl_yaw``. A free body.
``<side>_ee``
    The flange site of each arm (as in the grating world).
``<side>_spoon_tip`` (active arm)
    Centre of the spoon's tip sphere, on the tool axis ``SPOON_LENGTH - SPOON_RADIUS`` beyond the
    holder; it is ``SPOON_RADIUS`` from the wall when the spoon touches it.
``<side>_grip`` (passive arm)
    The gripper's grasp point, ``GRIP_DEPTH`` beyond the holder on the tool axis; the gripper (visual
    only) is a finger that ends outside the bowl's wall and a thumb pad on the rim's top when the
    teacher holds the grasp point on the wall's mid-surface with tool x pointing outwards.

Bowl
----
Inner radius ``BOWL_INNER_RADIUS`` = 0.08 m, outer height ``BOWL_HEIGHT`` = 0.08 m (underside to rim),
wall ``BOWL_WALL`` = 4 mm thick, bottom ``BOWL_BOTTOM`` = 5 mm; the wall is ``BOWL_SEGMENTS`` = 24
boxes whose inner faces are tangent to the inner circle (a 24-gon: the inner surface deviates
<= 0.7 mm from the circle) and overlap at the corners so there is no seam to catch the spoon. Mass
``BOWL_MASS`` = 0.5 kg (0.2 kg bottom, the rest spread over the wall segments).

Contacts
--------
Collision bits (contype / conaffinity): table 1 / 0; bowl 0 / 5 (touched by the table and the spoon);
spoon 4 / 0; arm links, holders and the gripper collide with nothing (the passive arm holds the bowl
through the weld, and the arms are kept apart by the teacher's layout, not by contacts). The wall
segments carry recipe A of ``shared/dependency-notes.md`` (elliptic cone, condim 3, solref 0.02 1,
solimp 0.05 0.5 0.01 0.5 2, priority 1), the recipe that held a sliding pressing contact on every
step; spoon-wall friction ``SPOON_FRICTION`` = 0.3. The bowl-table contact uses MuJoCo's default
solver parameters with friction ``TABLE_FRICTION`` = 0.4 (bottom geom priority 2): with 0.5 kg that
is about 2 N of sliding friction, less than the stirring force, so an unheld or weakly held bowl is
pushed round by the spoon.

Grasp
-----
``grasp`` is a weld equality between the passive arm's ``<side>_gripper`` body and the bowl, inactive
in the compiled model; :func:`activate_grasp` writes the current relative pose into it and switches it
on. Its softness ``GRASP_SOLREF`` = (0.02, 1) (20 ms time constant, critically damped) and
``GRASP_SOLIMP`` = (0.9, 0.95, 0.001, 0.5, 2) (MuJoCo's default impedance) makes the hand a stiff but
not rigid hold; the compliance the stirring forces meet is mostly that of the passive arm's impedance
(:mod:`lfdpipe.sim.stirring.teacher`).
"""

from __future__ import annotations

import importlib.resources
import math
from dataclasses import dataclass

import mujoco
import numpy as np

from lfdpipe.rotations import rotation_from_wxyz, rotation_to_wxyz
from lfdpipe.sim.scene import ARM_JOINTS, TOOL_LENGTH
from lfdpipe.sim.stirring.layout import SIDES, StirringScenario

__all__ = [
    "ARM_Y",
    "BOWL_BOTTOM",
    "BOWL_HEIGHT",
    "BOWL_INNER_RADIUS",
    "BOWL_MASS",
    "BOWL_SEGMENTS",
    "BOWL_WALL",
    "GRASP_SOLIMP",
    "GRASP_SOLREF",
    "GRIP_DEPTH",
    "SPOON_FRICTION",
    "SPOON_LENGTH",
    "SPOON_RADIUS",
    "TABLE_FRICTION",
    "ArmIndex",
    "activate_grasp",
    "arm_index",
    "build_arm_model",
    "build_stirring_model",
    "release_grasp",
    "tcp_offset",
]

ARM_Y: float = 0.30
BOWL_INNER_RADIUS: float = 0.08
BOWL_HEIGHT: float = 0.08
BOWL_WALL: float = 0.004
BOWL_BOTTOM: float = 0.005
BOWL_SEGMENTS: int = 24
BOWL_MASS: float = 0.5
_BOWL_BOTTOM_MASS: float = 0.2
SPOON_LENGTH: float = 0.22  # holder end to the spoon's far end, m
SPOON_RADIUS: float = 0.008
SPOON_MASS: float = 0.05
SPOON_FRICTION: float = 0.3
TABLE_FRICTION: float = 0.4
GRIP_DEPTH: float = 0.04  # holder end to the grasp point, m
GRASP_SOLREF: tuple[float, float] = (0.02, 1.0)
GRASP_SOLIMP: tuple[float, float, float, float, float] = (0.9, 0.95, 0.001, 0.5, 2.0)
_RECIPE_A_SOLREF = (0.02, 1.0)
_RECIPE_A_SOLIMP = (0.05, 0.5, 0.01, 0.5, 2.0)


def _robot_path():
    return importlib.resources.files("lfdpipe.assets").joinpath("mjcf", "kuka_lwr4", "robot.xml")


def tcp_offset(role: str) -> tuple[float, float, float]:
    """The tool centre point of a role's tool in the ``ee`` (flange) frame, m.

    ``"active"``: the spoon tip sphere's centre; ``"passive"``: the grasp point.
    """
    if role == "active":
        return (0.0, 0.0, TOOL_LENGTH + SPOON_LENGTH - SPOON_RADIUS)
    if role == "passive":
        return (0.0, 0.0, TOOL_LENGTH + GRIP_DEPTH)
    raise ValueError(f"role must be 'active' or 'passive', got {role!r}")


def _arm_spec(role: str) -> mujoco.MjSpec:
    """``robot.xml`` with the vegetable replaced by the role's tool, without its keyframe."""
    with importlib.resources.as_file(_robot_path()) as path:
        spec = mujoco.MjSpec.from_file(str(path))
    spec.delete(spec.body("vegetable"))
    spec.delete(spec.key("home"))
    tool = spec.body("tool")
    if role == "active":
        spoon = tool.add_body(name="spoon", pos=[0.0, 0.0, TOOL_LENGTH])
        spoon.add_geom(name="spoon", type=mujoco.mjtGeom.mjGEOM_CAPSULE,
                       fromto=[0, 0, SPOON_RADIUS, 0, 0, SPOON_LENGTH - SPOON_RADIUS],
                       size=[SPOON_RADIUS, 0, 0], mass=SPOON_MASS, contype=4, conaffinity=0,
                       condim=3, priority=0, friction=[SPOON_FRICTION, 0.005, 0.0001],
                       rgba=[0.8, 0.8, 0.85, 1.0])
        spoon.add_site(name="spoon_tip", pos=[0.0, 0.0, SPOON_LENGTH - SPOON_RADIUS], size=[0.004, 0, 0])
    elif role == "passive":
        # a hand on the rim, seen from the bowl: the finger outside the wall (tool +x, which the teacher
        # turns outwards), the thumb pad on the rim's top; nothing inside the bowl, where the spoon sweeps
        grip = tool.add_body(name="gripper", pos=[0.0, 0.0, TOOL_LENGTH])
        reach = GRIP_DEPTH + 0.005  # the finger ends just past the grasp point (the tilt would take it inside)
        grip.add_geom(name="finger", type=mujoco.mjtGeom.mjGEOM_BOX, pos=[0.012, 0.0, reach / 2],
                      size=[0.003, 0.012, reach / 2], mass=0.1, contype=0, conaffinity=0,
                      rgba=[0.3, 0.3, 0.3, 1.0])
        pad = GRIP_DEPTH - 0.014  # the pad ends on the rim's top
        grip.add_geom(name="thumb", type=mujoco.mjtGeom.mjGEOM_BOX, pos=[0.003, 0.0, pad / 2],
                      size=[0.006, 0.012, pad / 2], mass=0.1, contype=0, conaffinity=0, rgba=[0.3, 0.3, 0.3, 1.0])
        grip.add_site(name="grip", pos=[0.0, 0.0, GRIP_DEPTH], size=[0.006, 0, 0])
    else:
        raise ValueError(f"role must be 'active' or 'passive', got {role!r}")
    for g in spec.geoms:  # the arm links and the holder touch nothing here
        if g.name not in ("spoon",):
            g.contype, g.conaffinity = 0, 0
    return spec


def _add_bowl(spec: mujoco.MjSpec, scenario: StirringScenario) -> None:
    body = spec.worldbody.add_body(name="bowl", pos=list(scenario.bowl_position),
                                   quat=[math.cos(scenario.bowl_yaw / 2), 0, 0, math.sin(scenario.bowl_yaw / 2)])
    body.add_freejoint(name="bowl_free")
    body.add_site(name="bowl_frame", size=[0.006, 0, 0], group=4)
    common = dict(contype=0, conaffinity=5, condim=3, rgba=[0.9, 0.9, 0.7, 1.0])
    body.add_geom(name="bowl_bottom", type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                  pos=[0, 0, BOWL_BOTTOM / 2], size=[BOWL_INNER_RADIUS + BOWL_WALL, BOWL_BOTTOM / 2, 0],
                  mass=_BOWL_BOTTOM_MASS, priority=2, friction=[TABLE_FRICTION, 0.005, 0.0001], **common)
    n = BOWL_SEGMENTS
    half_len = BOWL_INNER_RADIUS * math.tan(math.pi / n) + BOWL_WALL  # overlaps the neighbours
    half_h = (BOWL_HEIGHT - BOWL_BOTTOM) / 2
    r = BOWL_INNER_RADIUS + BOWL_WALL / 2
    for i in range(n):
        a = 2 * math.pi * i / n
        body.add_geom(name=f"bowl_wall_{i}", type=mujoco.mjtGeom.mjGEOM_BOX,
                      pos=[r * math.cos(a), r * math.sin(a), BOWL_BOTTOM + half_h],
                      quat=[math.cos(a / 2), 0, 0, math.sin(a / 2)],
                      size=[BOWL_WALL / 2, half_len, half_h], mass=(BOWL_MASS - _BOWL_BOTTOM_MASS) / n,
                      priority=1, friction=[SPOON_FRICTION, 0.005, 0.0001],
                      solref=list(_RECIPE_A_SOLREF), solimp=list(_RECIPE_A_SOLIMP), **common)


def build_stirring_model(scenario: StirringScenario) -> mujoco.MjModel:
    """Compile the stirring world of ``scenario`` (both arms, table, bowl, tools, grasp weld).

    Returns
    -------
    mujoco.MjModel
        Joints ``right_j1`` .. ``right_j7``, ``left_j1`` .. ``left_j7`` (hinges) and ``bowl_free``;
        motors ``<side>_a1`` .. ``<side>_a7``; sensors ``<side>_wrist_force`` / ``_torque``; equality
        ``grasp`` (inactive); timestep 1 ms, implicitfast, elliptic cones.
    """
    spec = mujoco.MjSpec()
    spec.modelname = "kuka_lwr4_stirring"
    spec.compiler.autolimits = True
    spec.option.timestep = 0.001
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.stat.center = [0.4, 0.0, 0.3]
    spec.stat.extent = 1.2
    spec.visual.global_.offwidth, spec.visual.global_.offheight = 1280, 960
    wb = spec.worldbody
    wb.add_light(name="top", pos=[0.4, 0, 2.0], dir=[0, 0, -1], diffuse=[0.6, 0.6, 0.6])
    wb.add_camera(name="overview", pos=[1.5, -0.9, 0.9], xyaxes=[0.52, 0.85, 0, -0.35, 0.21, 0.91])
    wb.add_geom(name="table", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0.65, 0.8, 0.05], pos=[0.4, 0, 0],
                contype=1, conaffinity=0, condim=3, priority=1, friction=[TABLE_FRICTION, 0.005, 0.0001],
                rgba=[0.6, 0.45, 0.3, 1.0])
    for side in SIDES:
        role = "active" if side == scenario.active else "passive"
        frame = wb.add_frame(pos=[0.0, ARM_Y if side == "left" else -ARM_Y, 0.0])
        spec.attach(_arm_spec(role), prefix=f"{side}_", frame=frame)
    _add_bowl(spec, scenario)
    passive = scenario.passive
    spec.add_equality(name="grasp", type=mujoco.mjtEq.mjEQ_WELD, objtype=mujoco.mjtObj.mjOBJ_BODY,
                      name1=f"{passive}_gripper", name2="bowl", active=False,
                      solref=list(GRASP_SOLREF), solimp=list(GRASP_SOLIMP))
    return spec.compile()


def build_arm_model(side: str, role: str) -> mujoco.MjModel:
    """One arm alone at its base pose in the world frame, with its role's tool (for IK: nq = nv = 7)."""
    spec = mujoco.MjSpec()
    spec.option.timestep = 0.001
    frame = spec.worldbody.add_frame(pos=[0.0, ARM_Y if side == "left" else -ARM_Y, 0.0])
    spec.attach(_arm_spec(role), prefix=f"{side}_", frame=frame)
    return spec.compile()


@dataclass(frozen=True)
class ArmIndex:
    """Where one arm lives in the stirring model.

    Attributes
    ----------
    side : str
    qpos, dof : ndarray of int, shape (7,)
        ``qpos`` and ``qvel`` addresses of its joints ``j1`` .. ``j7``.
    ctrl : ndarray of int, shape (7,)
        Its motors.
    ee, tcp : int
        Site ids of its flange ``ee`` and of its tool's point (``spoon_tip`` or ``grip``).
    force_adr, torque_adr : int
        ``sensordata`` addresses of its wrist force and torque sensors (3 values each).
    tool_body : int
        Body id of its ``tool`` (the subtree the wrist sensor weighs).
    """

    side: str
    qpos: np.ndarray
    dof: np.ndarray
    ctrl: np.ndarray
    ee: int
    tcp: int
    force_adr: int
    torque_adr: int
    tool_body: int


def arm_index(model: mujoco.MjModel, side: str, role: str) -> ArmIndex:
    """The :class:`ArmIndex` of ``side`` in a model of :func:`build_stirring_model`."""
    joints = [model.joint(f"{side}_{j}") for j in ARM_JOINTS]
    ctrl = [model.actuator(f"{side}_a{k}").id for k in range(1, 8)]
    tcp = f"{side}_spoon_tip" if role == "active" else f"{side}_grip"
    return ArmIndex(side=side, qpos=np.array([int(j.qposadr[0]) for j in joints]),
                    dof=np.array([int(j.dofadr[0]) for j in joints]), ctrl=np.array(ctrl),
                    ee=model.site(f"{side}_ee").id, tcp=model.site(tcp).id,
                    force_adr=int(model.sensor(f"{side}_wrist_force").adr[0]),
                    torque_adr=int(model.sensor(f"{side}_wrist_torque").adr[0]),
                    tool_body=model.body(f"{side}_tool").id)


def activate_grasp(model: mujoco.MjModel, data: mujoco.MjData) -> None:
    """Weld the passive gripper to the bowl at their current relative pose (kinematics must be fresh)."""
    eq = model.equality("grasp")
    b1, b2 = int(eq.obj1id[0]), int(eq.obj2id[0])
    # eq_data of a weld: anchor (3, body2 frame), relpose pos (3), quat (4), torquescale (1): the
    # pose of body2 in body1's frame
    inv1 = rotation_from_wxyz(data.xquat[b1]).inv()
    model.eq_data[eq.id, 0:3] = 0.0
    model.eq_data[eq.id, 3:6] = inv1.apply(data.xpos[b2] - data.xpos[b1])
    model.eq_data[eq.id, 6:10] = rotation_to_wxyz(inv1 * rotation_from_wxyz(data.xquat[b2]))
    data.eq_active[eq.id] = 1


def release_grasp(model: mujoco.MjModel, data: mujoco.MjData) -> None:
    """Switch the grasp weld off."""
    data.eq_active[model.equality("grasp").id] = 0
