"""The objects of the hand world, each an ``MjSpec`` piece added to the hand's spec.

Every object is a body with its own frame (the *object frame*, see each builder) placed in the world
by :func:`add_object`. The glass, the cup and the screwdriver are free bodies (a ``freejoint``
named ``object_free``); the bulb turns in a fixed socket (hinge ``bulb_turn``, see
:func:`_add_bulb`). Collision bits of every object geom: contype 1 / conaffinity 2
(they touch the fingertip pads only, see ``hand.xml``); the socket collides with nothing.

A :class:`Grasp` says where the three used fingertips (thumb, index, middle) touch the object: the
contact points and the object's outward surface normals there, in the object frame. The world
places the pads one pad radius (plus a gap) out along those normals and closes the grasp.

Units: metres, kilograms, radians, N·m; quaternions ``(w, x, y, z)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

__all__ = [
    "BULB_ARMATURE",
    "BULB_BREAK_PHI",
    "BULB_MASS",
    "BULB_RADIUS",
    "BULB_TORQUE_END",
    "BULB_TORQUE_START",
    "BULB_TURN",
    "CUP_MASS",
    "CUP_RADIUS",
    "GLASS_BOWL_RADII",
    "GLASS_MASS",
    "GRASPS",
    "GRASP_HEIGHT",
    "MASSES",
    "OBJECTS",
    "GRIP_TORSION",
    "SCREWDRIVER_COM_Z",
    "SCREWDRIVER_HANDLE_RADIUS",
    "SCREWDRIVER_MASS",
    "SEAT_SOLREF",
    "THREAD_PITCH",
    "THREAD_SOLIMP",
    "THREAD_SOLREF",
    "Grasp",
    "add_object",
    "bulb_depth",
    "bulb_resisting_torque",
    "object_orientation",
]

_OBJ = dict(contype=1, conaffinity=2, condim=3)

# --- wine glass: ellipsoid bowl on a stem and a foot ---
#: Semi-axes of the glass's bowl (an ellipsoid), m.
GLASS_BOWL_RADII: tuple[float, float, float] = (0.037, 0.037, 0.045)
_GLASS_STEM = (0.004, 0.040)   # radius, half-length, m
_GLASS_FOOT = (0.035, 0.002)   # radius, half-thickness, m
_GLASS_MASSES = (0.09, 0.02, 0.04)  # bowl, stem, foot, kg
GLASS_MASS: float = sum(_GLASS_MASSES)

# --- cup: a cylinder with a handle ---
CUP_RADIUS: float = 0.040
_CUP_HALF_HEIGHT = 0.045
_CUP_MASSES = (0.20, 0.03)  # body, handle
CUP_MASS: float = sum(_CUP_MASSES)
_CUP_HANDLE_HEADING = math.radians(60.0)  # between the thumb (0 deg) and the index (120 deg)

# --- screwdriver: handle and shaft along the object z ---
SCREWDRIVER_HANDLE_RADIUS: float = 0.014
_SD_HANDLE_HALF = 0.05
_SD_SHAFT = (0.003, 0.05)  # radius, half-length
_SD_MASSES = (0.06, 0.03)
SCREWDRIVER_MASS: float = sum(_SD_MASSES)
#: Torsional friction of the screwdriver's rubber grip, m (see ``_add_screwdriver``).
GRIP_TORSION: float = 0.01
#: The screwdriver's centre of mass on its axis, object frame z, m (-0.0333: the shaft pulls it down the handle).
SCREWDRIVER_COM_Z: float = _SD_MASSES[1] * (-_SD_HANDLE_HALF - _SD_SHAFT[1]) / SCREWDRIVER_MASS

# --- bulb in a socket ---
BULB_RADIUS: float = 0.030          # the glass sphere (an A60 bulb is 60 mm across)
BULB_MASS: float = 0.03
#: E27 thread: the bulb sinks this far per turn as it screws in, m.
THREAD_PITCH: float = 0.003629
#: Armature of ``bulb_turn``, kg·m² (the socket's contact; the bulb alone is 1.1e-5 kg·m² about its axis).
BULB_ARMATURE: float = 1e-5
#: Solver reference of the seat (the hinge's limits): 2.5 ms, critically damped. MuJoCo scales a
#: constraint's stiffness with the effective inertia; with the default 20 ms the light bulb sank
#: 0.12 rad into its seat under 0.1 N·m, with 2.5 ms about 2 mrad.
SEAT_SOLREF: tuple[float, float] = (0.0025, 1.0)
#: Solver reference and impedance of the thread's dry friction (``bulb_turn``'s ``frictionloss``): a hard
#: friction (2 ms, impedance 0.9999). MuJoCo's friction loss is a soft constraint that, below its limit,
#: acts as a viscous damper: with the defaults (20 ms, 0.9–0.95) the grasped bulb (its inertia coupled to the
#: fingers through the pads) crept at up to 30°/s under half the resisting torque and reached the seat from
#: φ = 0.97 under 0.03 N·m against 0.075–0.1 N·m; with these it creeps < 0.2° in 0.9 s under 0.057 N·m
#: against 0.075 N·m, and slides at the limit above it.
THREAD_SOLREF: tuple[float, float] = (0.002, 1.0)
THREAD_SOLIMP: tuple[float, float, float, float, float] = (0.9999, 0.9999, 0.001, 0.5, 2.0)
#: Turn from engaged (0) to seated (the hinge's upper limit), rad: one full turn.
BULB_TURN: float = 2.0 * math.pi
#: Resisting torque of the thread while turning before the break point, N·m.
BULB_TORQUE_START: float = 0.01
#: Resisting torque when seated (phi = 1), N·m.
BULB_TORQUE_END: float = 0.10
#: Task progress phi = angle / BULB_TURN where the resisting torque starts rising (the paper's 0.8).
BULB_BREAK_PHI: float = 0.8


def bulb_resisting_torque(angle: float | np.ndarray) -> float | np.ndarray:
    """Magnitude of the thread's resisting torque at a turn angle, N·m.

    ``tau(phi) = T0`` for ``phi <= phi_b`` and ``T0 + (T1 - T0) ((phi - phi_b) / (1 - phi_b))**2``
    beyond, with ``phi = clip(angle / BULB_TURN, 0, 1)``, ``T0 = BULB_TORQUE_START`` (0.01 N·m),
    ``T1 = BULB_TORQUE_END`` (0.10 N·m), ``phi_b = BULB_BREAK_PHI`` (0.8): constant over the first
    80 % of the turn, then rising quadratically tenfold as the base's contact presses into the
    socket. The world applies it as the bulb hinge's dry friction (``dof_frictionloss``, a
    generalised force on the ``bulb_turn`` dof that the constraint solver bounds by this value), so it
    resists turning either way and holds the bulb still below it.

    Parameters
    ----------
    angle : float or ndarray
        Turn angle of ``bulb_turn``, rad (0 engaged, ``BULB_TURN`` seated).
    """
    phi = np.clip(np.asarray(angle, dtype=float) / BULB_TURN, 0.0, 1.0)
    rise = np.clip((phi - BULB_BREAK_PHI) / (1.0 - BULB_BREAK_PHI), 0.0, 1.0)
    out = BULB_TORQUE_START + (BULB_TORQUE_END - BULB_TORQUE_START) * rise**2
    return float(out) if np.ndim(out) == 0 else out


@dataclass(frozen=True)
class Grasp:
    """Where the thumb, index and middle pads touch an object, object frame.

    Attributes
    ----------
    points : ndarray, shape (3, 3)
        Contact points (thumb, index, middle), m.
    normals : ndarray, shape (3, 3)
        Outward unit surface normals at those points.
    """

    points: np.ndarray
    normals: np.ndarray


def _ring_grasp(radius: float, z: float, headings_deg=(0.0, 120.0, 240.0), nz: float = 0.0) -> Grasp:
    pts, nrm = [], []
    for h in headings_deg:
        a = math.radians(h)
        pts.append([radius * math.cos(a), radius * math.sin(a), z])
        n = np.array([math.cos(a), math.sin(a), nz])
        nrm.append(n / np.linalg.norm(n))
    return Grasp(np.array(pts), np.array(nrm))


def _ellipsoid_grasp(radii, z: float) -> Grasp:
    """Tripod on the ellipsoid's ring at height ``z`` (below the equator: the pads sit under the bulge)."""
    a, _, c = radii
    r = a * math.sqrt(1.0 - (z / c) ** 2)
    pts, nrm = [], []
    for h in (0.0, 120.0, 240.0):
        u = math.radians(h)
        p = np.array([r * math.cos(u), r * math.sin(u), z])
        n = p / np.array(radii) ** 2  # gradient of the ellipsoid's implicit function
        pts.append(p)
        nrm.append(n / np.linalg.norm(n))
    return Grasp(np.array(pts), np.array(nrm))


def _side_grasp() -> Grasp:
    """The screwdriver lying along world y: the three pads in the handle's cross-section through its centre
    of mass (object z = ``SCREWDRIVER_COM_Z``, on the handle; held elsewhere the weight's moment tips it).

    Angles about the handle's axis, in the world x-z plane from +x towards +z: thumb -60 deg (under the
    handle, on the thumb's side), index 180 deg (the far side), middle 60 deg (over the top). The grasp
    springs of eq. 5 pull each pad towards the centroid of the contacts, which is then the handle's
    axis: along the surface normals. (A tripod spread along the handle, index and middle a few cm
    apart, makes those springs pull the pads along the handle, with more tangential than normal
    force: the pads slide.) In the object frame of the lying screwdriver (object x = world x,
    object y = world -z, object z = world y) the world x-z angle a is the point (rho cos a, -rho sin a, z).
    """
    rho = SCREWDRIVER_HANDLE_RADIUS
    angles = np.radians([-60.0, 180.0, 60.0])
    nrm = np.column_stack([np.cos(angles), -np.sin(angles), np.zeros(3)])
    return Grasp(rho * nrm + np.array([0.0, 0.0, SCREWDRIVER_COM_Z]), nrm)


#: Object frame to world rotation of each object's nominal pose, quaternion (w, x, y, z).
_UPRIGHT = (1.0, 0.0, 0.0, 0.0)
_LYING_Y = (math.cos(-math.pi / 4), math.sin(-math.pi / 4), 0.0, 0.0)  # object z -> world +y

#: The objects, by name.
OBJECTS = ("glass", "cup", "screwdriver_side", "screwdriver_top", "bulb")

#: The tripod of every object, object frame.
GRASPS: dict[str, Grasp] = {
    "glass": _ellipsoid_grasp(GLASS_BOWL_RADII, -0.010),
    "cup": _ring_grasp(CUP_RADIUS, 0.0),
    "screwdriver_side": _side_grasp(),
    "screwdriver_top": _ring_grasp(SCREWDRIVER_HANDLE_RADIUS, 0.02),
    "bulb": _ellipsoid_grasp((BULB_RADIUS,) * 3, -0.005),
}

#: Height of each object's grasp centre relative to the world's nominal ``GRASP_CENTRE``, m (the
#: side grasp reaches under the handle: it is held higher).
GRASP_HEIGHT: dict[str, float] = {"glass": 0.0, "cup": 0.0, "screwdriver_side": 0.03, "screwdriver_top": 0.0,
                                  "bulb": 0.0}
#: Mass of each object, kg (the bulb's is carried by its socket).
MASSES: dict[str, float] = {"glass": GLASS_MASS, "cup": CUP_MASS, "screwdriver_side": SCREWDRIVER_MASS,
                            "screwdriver_top": SCREWDRIVER_MASS, "bulb": BULB_MASS}

_ORIENTATION = {"glass": _UPRIGHT, "cup": _UPRIGHT, "screwdriver_side": _LYING_Y,
                "screwdriver_top": _UPRIGHT, "bulb": _UPRIGHT}


def object_orientation(name: str) -> tuple[float, float, float, float]:
    """Nominal object-to-world rotation of ``name``, quaternion (w, x, y, z)."""
    return _ORIENTATION[name]


def _add_glass(body: mujoco.MjsBody) -> None:
    """Object frame: centre of the bowl, z up the stem's axis."""
    a, b, c = GLASS_BOWL_RADII
    body.add_geom(name="glass_bowl", type=mujoco.mjtGeom.mjGEOM_ELLIPSOID, size=[a, b, c],
                  mass=_GLASS_MASSES[0], rgba=[0.75, 0.85, 0.95, 0.6], **_OBJ)
    r, h = _GLASS_STEM
    body.add_geom(name="glass_stem", type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[r, h, 0],
                  pos=[0, 0, -c - h + 0.002], mass=_GLASS_MASSES[1], rgba=[0.75, 0.85, 0.95, 0.6], **_OBJ)
    fr, fh = _GLASS_FOOT
    body.add_geom(name="glass_foot", type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[fr, fh, 0],
                  pos=[0, 0, -c - 2 * h + 0.002 - fh], mass=_GLASS_MASSES[2], rgba=[0.75, 0.85, 0.95, 0.6],
                  **_OBJ)


def _add_cup(body: mujoco.MjsBody) -> None:
    """Object frame: centre of the cup's cylinder, z up its axis, the handle at heading 60 deg."""
    body.add_geom(name="cup_body", type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[CUP_RADIUS, _CUP_HALF_HEIGHT, 0],
                  mass=_CUP_MASSES[0], rgba=[0.9, 0.9, 0.85, 1.0], **_OBJ)
    h = _CUP_HANDLE_HEADING
    r = CUP_RADIUS + 0.012
    body.add_geom(name="cup_handle", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.012, 0.004, 0.025],
                  pos=[r * math.cos(h), r * math.sin(h), 0.0], quat=[math.cos(h / 2), 0, 0, math.sin(h / 2)],
                  mass=_CUP_MASSES[1], rgba=[0.9, 0.9, 0.85, 1.0], **_OBJ)


def _add_screwdriver(body: mujoco.MjsBody) -> None:
    """Object frame: centre of the handle, z along the axis towards the handle's back (shaft along -z).

    The handle is a rubber grip: priority 2 (its contact parameters win over the pads'; solref and
    solimp are the pads'), condim 4 with
    torsional friction ``GRIP_TORSION`` = 0.01 m (the pads' 0.002 m let the side grasp, three contacts
    in one cross-section of a 14 mm handle, wobble 6 deg in 2 s; 0.01 m: about 1 deg).
    """
    body.add_geom(name="screwdriver_handle", type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                  size=[SCREWDRIVER_HANDLE_RADIUS, _SD_HANDLE_HALF, 0], mass=_SD_MASSES[0],
                  rgba=[0.85, 0.2, 0.15, 1.0], contype=1, conaffinity=2, condim=4, priority=2,
                  friction=[1.0, GRIP_TORSION, 0.0001], solref=[0.01, 1.0], solimp=[0.9, 0.95, 0.001, 0.5, 2.0])
    r, h = _SD_SHAFT
    body.add_geom(name="screwdriver_shaft", type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[r, h, 0],
                  pos=[0, 0, -_SD_HANDLE_HALF - h], mass=_SD_MASSES[1], rgba=[0.7, 0.7, 0.72, 1.0], **_OBJ)


def _add_bulb(spec: mujoco.MjSpec, pos, quat) -> mujoco.MjsBody:
    """The socket (fixed, no collisions) and the bulb on a hinge along the socket axis.

    Object frame of the bulb: centre of its glass sphere, z up the socket axis. Joint ``bulb_turn``
    (about the bulb's z at its origin, rad, positive = screwing in = counter-clockwise seen from above,
    range 0 (engaged) .. ``BULB_TURN`` (the upper limit: *seated*)). The thread's insertion along the
    axis, ``THREAD_PITCH / (2 pi)`` per radian (:func:`bulb_depth`, 3.6 mm over the whole turn), is
    kinematic bookkeeping and not simulated: a slide coupled to the hinge by MuJoCo's joint equality
    was tried and let the bulb sag 3–4 mm under its own 0.3 N weight whatever ``solref`` / ``solimp`` /
    armature (docs/hand-world.md), more than the whole insertion. The resisting torque of
    :func:`bulb_resisting_torque` is the world's business (it sets ``dof_frictionloss`` of ``bulb_turn``
    every step).
    """
    socket = spec.worldbody.add_body(name="socket", pos=list(pos), quat=list(quat))
    socket.add_geom(name="socket_shell", type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[0.02, 0.02, 0],
                    pos=[0, 0, -0.065], contype=0, conaffinity=0, rgba=[0.3, 0.3, 0.3, 1.0], mass=0.1)
    bulb = socket.add_body(name="object", pos=[0, 0, 0])
    bulb.add_joint(name="bulb_turn", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 0, 1],
                   range=[0.0, BULB_TURN], damping=0.0, armature=BULB_ARMATURE,
                   solref_limit=list(SEAT_SOLREF), solref_friction=list(THREAD_SOLREF),
                   solimp_friction=list(THREAD_SOLIMP))
    bulb.add_geom(name="bulb_glass", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[BULB_RADIUS, 0, 0],
                  mass=BULB_MASS * 0.6, rgba=[0.95, 0.95, 0.8, 0.7], **_OBJ)
    bulb.add_geom(name="bulb_neck", type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[0.014, 0.01, 0],
                  pos=[0, 0, -BULB_RADIUS - 0.005], mass=BULB_MASS * 0.2, contype=0, conaffinity=0,
                  rgba=[0.95, 0.95, 0.8, 0.7])
    bulb.add_geom(name="bulb_base", type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[0.0135, 0.0125, 0],
                  pos=[0, 0, -BULB_RADIUS - 0.0275], mass=BULB_MASS * 0.2, contype=0, conaffinity=0,
                  rgba=[0.7, 0.7, 0.65, 1.0])
    bulb.add_site(name="object_frame", size=[0.004, 0, 0], group=4)
    return bulb


def bulb_depth(angle: float | np.ndarray) -> float | np.ndarray:
    """How far the bulb has screwed into the socket at a turn angle, m: ``THREAD_PITCH * angle / (2 pi)``."""
    out = THREAD_PITCH * np.asarray(angle, dtype=float) / (2.0 * math.pi)
    return float(out) if np.ndim(out) == 0 else out


def add_object(spec: mujoco.MjSpec, name: str, pos, quat) -> mujoco.MjsBody:
    """Add object ``name`` (one of :data:`OBJECTS`) to ``spec`` with its frame at ``pos`` / ``quat``.

    Parameters
    ----------
    spec : mujoco.MjSpec
        The hand's spec (``hand.xml``).
    name : str
    pos : array_like, shape (3,)
        Object frame origin, world, m.
    quat : array_like, shape (4,)
        Object-to-world rotation (w, x, y, z).

    Returns
    -------
    mujoco.MjsBody
        The object's body, named ``object`` (with the site ``object_frame`` at its frame).
    """
    if name not in OBJECTS:
        raise ValueError(f"object must be one of {OBJECTS}, got {name!r}")
    if name == "bulb":
        return _add_bulb(spec, pos, quat)
    body = spec.worldbody.add_body(name="object", pos=list(pos), quat=list(quat))
    body.add_freejoint(name="object_free")
    body.add_site(name="object_frame", size=[0.004, 0, 0], group=4)
    {"glass": _add_glass, "cup": _add_cup, "screwdriver_side": _add_screwdriver,
     "screwdriver_top": _add_screwdriver}[name](body)
    return body
