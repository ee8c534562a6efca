"""The MuJoCo model of the hand world: ``hand.xml`` plus one object, the fingertip contacts, the grasp IK.

The hand (``lfdpipe/assets/mjcf/hand/hand.xml``, an Allegro-like four-finger hand with its palm fixed
and facing down) is loaded into an ``MjSpec``, one object of :mod:`lfdpipe.sim.hand.objects` is added
with its grasp centre at :data:`GRASP_CENTRE`, and the spec is compiled with a timestep of
:data:`TIMESTEP` (1/960 s, so that the 240 Hz motion-capture rate of the paper is every 4th step),
the implicitfast integrator and elliptic friction cones.

Frames and units
----------------
World frame = hand frame: origin at the palm's centre, z up (the back of the hand), the fingers hang
down. Metres, radians, kilograms, newtons, N·m; quaternions ``(w, x, y, z)``. Finger order everywhere:
:data:`FINGERS` = thumb, index, middle, ring; the first three (:data:`USED_FINGERS`) are the paper's.
"""

from __future__ import annotations

import importlib.resources
import math
from dataclasses import dataclass

import mujoco
import numpy as np

from lfdpipe.sim.hand.objects import GRASP_HEIGHT, GRASPS, OBJECTS, add_object, object_orientation
from lfdpipe.sim.scene import warning_counts

__all__ = [
    "FINGERS",
    "FINGER_HEADINGS_DEG",
    "GRASP_CENTRE",
    "JOINT_LIMITS",
    "LINK_LENGTHS",
    "NOSLIP_ITERATIONS",
    "PAD_RADIUS",
    "PALM_RADIUS",
    "RING_PARK",
    "TIMESTEP",
    "TORQUE_LIMIT",
    "USED_FINGERS",
    "FingertipContacts",
    "HandIndex",
    "build_hand_model",
    "grasp_pad_targets",
    "hand_index",
    "hand_path",
    "object_pose",
    "read_fingertips",
    "solve_finger_ik",
    "warning_counts",
]

# --- mirrors hand.xml (tests/sim/hand/test_hand_scene.py checks the mirror) ---
FINGERS: tuple[str, str, str, str] = ("thumb", "index", "middle", "ring")
USED_FINGERS: tuple[str, str, str] = ("thumb", "index", "middle")
#: Heading of each finger's base on the palm circle, deg (world, about z from +x).
FINGER_HEADINGS_DEG: tuple[float, ...] = (0.0, 120.0, 240.0, 180.0)
PALM_RADIUS: float = 0.08  # radius of the circle of finger bases, m
#: base -> j1 (knuckle), j1 -> j2 (proximal), j2 -> j3 (middle), j3 -> pad centre (distal), m.
LINK_LENGTHS: tuple[float, float, float, float] = (0.0164, 0.054, 0.0384, 0.030)
#: Joint ranges (j0 .. j3) of every finger, rad (the Allegro hand's).
JOINT_LIMITS: tuple[tuple[float, float], ...] = ((-0.47, 0.47), (-0.196, 1.61), (-0.174, 1.709), (-0.227, 1.618))
TORQUE_LIMIT: float = 0.7  # every joint, N·m
PAD_RADIUS: float = 0.012
TIMESTEP: float = 1.0 / 960.0
#: Where the objects' grasp centre (the centroid of the tripod's contact points) is placed, world, m.
GRASP_CENTRE: tuple[float, float, float] = (0.0, 0.0, -0.13)
#: Iterations of MuJoCo's noslip post-solver: without it the soft friction constraints let a held object
#: creep through the pads (≈ 0.8 mm/s upwards for the glass, docs/hand-world.md).
NOSLIP_ITERATIONS: int = 3
#: Ring finger's parked joint angles (j0 .. j3), rad: extended outwards, away from every object.
RING_PARK: tuple[float, float, float, float] = (0.0, -0.15, 0.0, 0.0)


def hand_path():
    """``hand.xml`` as an ``importlib.resources`` traversable."""
    return importlib.resources.files("lfdpipe.assets").joinpath("mjcf", "hand", "hand.xml")


def _hand_spec() -> mujoco.MjSpec:
    with importlib.resources.as_file(hand_path()) as path:
        return mujoco.MjSpec.from_file(str(path))


def object_pose(name: str, offset=(0.0, 0.0, 0.0), yaw: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """World pose of object ``name`` with its grasp centre at ``GRASP_CENTRE + offset`` (raised by the
    object's ``GRASP_HEIGHT``).

    Parameters
    ----------
    name : str
        One of :data:`~lfdpipe.sim.hand.objects.OBJECTS`.
    offset : array_like, shape (3,)
        Shift of the object from its nominal place, world, m.
    yaw : float
        Extra rotation of the object about the world z axis through its grasp centre, rad.

    Returns
    -------
    pos : ndarray, shape (3,)
        Object frame origin, world, m.
    quat : ndarray, shape (4,)
        Object-to-world rotation (w, x, y, z).
    """
    q0 = np.array(object_orientation(name), dtype=float)
    qyaw = np.array([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])
    quat = np.empty(4)
    mujoco.mju_mulQuat(quat, qyaw, q0)
    rot = np.empty(9)
    mujoco.mju_quat2Mat(rot, quat)
    centre_obj = GRASPS[name].points.mean(axis=0)
    centre = np.asarray(GRASP_CENTRE) + np.array([0.0, 0.0, GRASP_HEIGHT[name]])
    pos = centre + np.asarray(offset, dtype=float) - rot.reshape(3, 3) @ centre_obj
    return pos, quat


def build_hand_model(name: str, offset=(0.0, 0.0, 0.0), yaw: float = 0.0) -> mujoco.MjModel:
    """Compile the hand with object ``name`` placed by :func:`object_pose`.

    Returns
    -------
    mujoco.MjModel
        Joints ``<finger>_j0`` .. ``_j3`` (the first 16 qpos / dofs, finger-major in :data:`FINGERS`
        order), motors ``<finger>_a0`` .. ``_a3`` (ctrl 0 .. 15, ±``TORQUE_LIMIT``), then the object's
        joint (``object_free``, or the bulb's hinge ``bulb_turn``);
        site ``object_frame``; timestep :data:`TIMESTEP`, implicitfast, elliptic cones.
    """
    if name not in OBJECTS:
        raise ValueError(f"object must be one of {OBJECTS}, got {name!r}")
    spec = _hand_spec()
    spec.modelname = f"lfd_hand_{name}"
    spec.option.timestep = TIMESTEP
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.option.noslip_iterations = NOSLIP_ITERATIONS
    spec.stat.center = [0.0, 0.0, -0.1]
    spec.stat.extent = 0.4
    pos, quat = object_pose(name, offset, yaw)
    add_object(spec, name, pos, quat)
    return spec.compile()


@dataclass(frozen=True)
class HandIndex:
    """Where the hand lives in a model of :func:`build_hand_model`.

    Attributes
    ----------
    qpos, dof, ctrl : ndarray of int, shape (4, 4)
        Addresses of each finger's joints j0 .. j3 (rows in :data:`FINGERS` order).
    tip_site, pad_geom, dist_body : ndarray of int, shape (4,)
        Each finger's pad-centre site, pad geom and distal body.
    object_body, object_site : int
    object_geoms : frozenset of int
        Geoms of the object (what a pad can touch).
    bulb_turn_dof : int
        ``qvel`` address of ``bulb_turn`` (-1 without a bulb); ``bulb_turn_qpos`` likewise.
    """

    qpos: np.ndarray
    dof: np.ndarray
    ctrl: np.ndarray
    tip_site: np.ndarray
    pad_geom: np.ndarray
    dist_body: np.ndarray
    object_body: int
    object_site: int
    object_geoms: frozenset
    bulb_turn_dof: int
    bulb_turn_qpos: int


def hand_index(model: mujoco.MjModel) -> HandIndex:
    """The :class:`HandIndex` of a model of :func:`build_hand_model`."""
    qpos = np.array([[model.joint(f"{f}_j{j}").qposadr[0] for j in range(4)] for f in FINGERS], dtype=int)
    dof = np.array([[model.joint(f"{f}_j{j}").dofadr[0] for j in range(4)] for f in FINGERS], dtype=int)
    ctrl = np.array([[model.actuator(f"{f}_a{j}").id for j in range(4)] for f in FINGERS], dtype=int)
    obj = model.body("object").id
    geoms = frozenset(int(g) for g in range(model.ngeom) if int(model.geom_bodyid[g]) == obj)
    try:
        turn = model.joint("bulb_turn")
        turn_dof, turn_qpos = int(turn.dofadr[0]), int(turn.qposadr[0])
    except KeyError:
        turn_dof = turn_qpos = -1
    return HandIndex(qpos=qpos, dof=dof, ctrl=ctrl,
                     tip_site=np.array([model.site(f"{f}_tip").id for f in FINGERS]),
                     pad_geom=np.array([model.geom(f"{f}_pad").id for f in FINGERS]),
                     dist_body=np.array([model.body(f"{f}_dist").id for f in FINGERS]),
                     object_body=obj, object_site=model.site("object_frame").id, object_geoms=geoms,
                     bulb_turn_dof=turn_dof, bulb_turn_qpos=turn_qpos)


@dataclass
class FingertipContacts:
    """What the four fingertip sensors report for one state (the SynTouch sensors' contact and force).

    All arrays have one row per finger in :data:`FINGERS` order; world frame.

    Attributes
    ----------
    in_contact : ndarray of bool, shape (4,)
        The pad touches the object.
    point : ndarray, shape (4, 3)
        Contact point, m (the force-weighted mean of the pad's contacts; NaN without contact).
    point_local : ndarray, shape (4, 3)
        The same point in the finger's distal body frame, m (NaN without contact): the controller
        re-expresses it with the current finger pose.
    normal : ndarray, shape (4, 3)
        Unit contact normal pointing from the object into the pad (NaN without contact).
    force : ndarray, shape (4, 3)
        Total force the object exerts on the pad, N.
    normal_force : ndarray, shape (4,)
        Its component along ``normal``, N (>= 0: pressing).
    tangential_force : ndarray, shape (4, 3)
        Its part in the contact's tangent plane, N.
    """

    in_contact: np.ndarray
    point: np.ndarray
    point_local: np.ndarray
    normal: np.ndarray
    force: np.ndarray
    normal_force: np.ndarray
    tangential_force: np.ndarray

    @classmethod
    def empty(cls) -> FingertipContacts:
        n = len(FINGERS)
        nan3 = np.full((n, 3), np.nan)
        return cls(np.zeros(n, dtype=bool), nan3.copy(), nan3.copy(), nan3.copy(), np.zeros((n, 3)),
                   np.zeros(n), np.zeros((n, 3)))

    def friction_ratio(self) -> np.ndarray:
        """``|f_t| / f_n`` per finger (NaN without contact): a slip occurs where it exceeds μ (paper, V-C)."""
        with np.errstate(divide="ignore", invalid="ignore"):
            r = np.linalg.norm(self.tangential_force, axis=1) / self.normal_force
        return np.where(self.in_contact & (self.normal_force > 0), r, np.nan)


def read_fingertips(model: mujoco.MjModel, data: mujoco.MjData, index: HandIndex) -> FingertipContacts:
    """The fingertip contacts of the current state, from ``mj_contactForce`` (read after ``mj_step2``).

    Every active contact between a pad and an object geom contributes; its force (contact frame:
    normal along ``contact.frame[0:3]``, from geom1 to geom2) is rotated into the world and signed as
    the force *on the pad*.
    """
    out = FingertipContacts.empty()
    pads = {int(g): k for k, g in enumerate(index.pad_geom)}
    wsum = np.zeros(len(FINGERS))
    psum = np.zeros((len(FINGERS), 3))
    nsum = np.zeros((len(FINGERS), 3))
    cf = np.zeros(6)
    for i in range(data.ncon):
        c = data.contact[i]
        g1, g2 = int(c.geom1), int(c.geom2)
        if g1 in pads and g2 in index.object_geoms:
            k, sign = pads[g1], -1.0  # normal points from the pad to the object: force on the pad is -F
        elif g2 in pads and g1 in index.object_geoms:
            k, sign = pads[g2], 1.0
        else:
            continue
        if c.efc_address < 0:
            continue
        mujoco.mj_contactForce(model, data, i, cf)
        frame = c.frame.reshape(3, 3)
        f_world = sign * (frame.T @ cf[:3])
        n_into_pad = sign * frame[0]
        out.force[k] += f_world
        w = max(cf[0], 1e-9)
        wsum[k] += w
        psum[k] += w * c.pos
        nsum[k] += w * n_into_pad
        out.in_contact[k] = True
    for k in np.flatnonzero(out.in_contact):
        p = psum[k] / wsum[k]
        n = nsum[k] / np.linalg.norm(nsum[k])
        out.point[k] = p
        b = index.dist_body[k]
        out.point_local[k] = data.xmat[b].reshape(3, 3).T @ (p - data.xpos[b])
        out.normal[k] = n
        fn = float(out.force[k] @ n)
        out.normal_force[k] = max(fn, 0.0)
        out.tangential_force[k] = out.force[k] - fn * n
    return out


def grasp_pad_targets(model: mujoco.MjModel, data: mujoco.MjData, name: str, gap: float = 0.0) -> np.ndarray:
    """Pad-centre targets (3, 3) of the thumb, index and middle for object ``name`` at its current pose.

    Each is the grasp's contact point moved ``PAD_RADIUS + gap`` out along the surface normal, world, m.
    """
    sid = model.site("object_frame").id
    rot = data.site_xmat[sid].reshape(3, 3)
    g = GRASPS[name]
    return data.site_xpos[sid] + (g.points + (PAD_RADIUS + gap) * g.normals) @ rot.T


def solve_finger_ik(model: mujoco.MjModel, data: mujoco.MjData, index: HandIndex, finger: int,
                    target: np.ndarray, *, iters: int = 200, tol: float = 1e-5, damping: float = 1e-3) -> float:
    """Move one finger's joints (in ``data.qpos``) so its pad centre reaches ``target`` (3,), world, m.

    Damped least squares on the pad site's translational Jacobian, the joints clipped to their
    ranges; the abduction j0 is weighted down (x4 cost) so the flexion joints do most of the work.

    Returns
    -------
    float
        Remaining distance to the target, m.
    """
    qadr, dadr = index.qpos[finger], index.dof[finger]
    lo = np.array([lim[0] for lim in JOINT_LIMITS])
    hi = np.array([lim[1] for lim in JOINT_LIMITS])
    jacp = np.zeros((3, model.nv))
    w = np.array([0.25, 1.0, 1.0, 1.0])
    err = np.inf
    for _ in range(iters):
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        e = target - data.site_xpos[index.tip_site[finger]]
        err = float(np.linalg.norm(e))
        if err < tol:
            break
        mujoco.mj_jacSite(model, data, jacp, None, int(index.tip_site[finger]))
        j = jacp[:, dadr] * w
        dq = w * (j.T @ np.linalg.solve(j @ j.T + damping**2 * np.eye(3), e))
        data.qpos[qadr] = np.clip(data.qpos[qadr] + dq, lo, hi)
    mujoco.mj_forward(model, data)
    return err
