"""The MuJoCo world of the vegetable-grating experiment (Pais et al., sec. IV).

A KUKA LWR 4+ (``robot.xml``) holds a vegetable along its tool axis above a
table carrying an inclined grater and a bowl (``scene.xml``); both files live
in ``lfdpipe/assets/mjcf/kuka_lwr4/``.  A :class:`Scenario` fixes what varies
between demonstrations (object poses, vegetable); :func:`build_model` edits the
scene with ``mujoco.MjSpec`` and compiles it, :func:`make_data` resets to the
``home`` keyframe and places the objects.

Frames and units
----------------
World frame = robot base frame: origin at the base of ``link0`` on the table
top (table top at z = ``TABLE_TOP_Z`` = 0), z up, x forward over the table.
Metres, radians, kilograms, newtons; quaternions ``(w, x, y, z)``.

``grater_frame``
    Origin at the centre of the blade region, on its surface; z along the
    surface normal, out of the surface; x along the cutting direction (down
    the inclined board).  Its orientation is ``Rz(grater_yaw) @
    Ry(grater_inclination)``: the yaw is the heading of the cutting direction
    (0 = world +x), the inclination the angle of the board from horizontal.
``bowl_frame``
    Origin at the centre of the bowl's rim, z up, x at heading ``bowl_yaw``.

The grater and the bowl are mocap bodies whose body frame *is* the object
frame, so :func:`place_objects` / :func:`set_mocap_pose` can move them at run
time (``data.mocap_pos`` / ``data.mocap_quat``) without recompiling: their
geoms never move relative to their body, so the compiled bounding volumes stay
valid (moving a geom *within* a body, or a static body, would not).
"""

from __future__ import annotations

import importlib.resources
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import mujoco
import numpy as np

from lfdpipe.errors import ConfigError

__all__ = [
    "ARM_JOINTS",
    "BOWL_DEPTH",
    "BOWL_RADIUS",
    "DENSITY_VEGETABLE",
    "FLANGE_HEIGHT_AT_ZERO",
    "GRATER_BLADE_HALF_LENGTH",
    "GRATER_HALF_WIDTH",
    "GRATER_THICKNESS",
    "GRATER_X_EXTENT",
    "INCLINATION_RANGE",
    "JOINT_LIMITS",
    "LINK_OFFSETS",
    "SHOULDER_HEIGHT",
    "TABLE_TOP_Z",
    "TABLE_X_RANGE",
    "TABLE_Y_RANGE",
    "TOOL_LENGTH",
    "TORQUE_LIMITS",
    "VEGETABLE_LENGTH_RANGE",
    "VEGETABLE_MASS_RANGE",
    "VEGETABLE_PRESETS",
    "VEGETABLE_RADIUS_RANGE",
    "VEGETABLE_SIZE_RANGES",
    "WRIST_REACH",
    "Scenario",
    "ScenarioError",
    "bowl_quat",
    "build_model",
    "contact_normal_force",
    "grated",
    "grater_quat",
    "load_spec",
    "make_data",
    "place_objects",
    "press_wrist_distances",
    "scene_path",
    "set_mocap_pose",
    "vegetable_mass",
    "warning_counts",
]

# --- robot (mirrors robot.xml; tests/sim/test_scene.py checks the mirror) ---
ARM_JOINTS: tuple[str, ...] = ("j1", "j2", "j3", "j4", "j5", "j6", "j7")
#: Base-to-shoulder, shoulder-to-elbow, elbow-to-wrist, wrist-to-flange, metres
#: (LWR 4+ d1, d3, d5, d7).
LINK_OFFSETS: tuple[float, float, float, float] = (0.3105, 0.4, 0.39, 0.078)
SHOULDER_HEIGHT: float = LINK_OFFSETS[0]
FLANGE_HEIGHT_AT_ZERO: float = sum(LINK_OFFSETS)  # 1.1785 m, arm straight up
#: Joint position limits, rad (+-170, 120, 170, 120, 170, 120, 170 deg).
JOINT_LIMITS: tuple[float, ...] = tuple(
    math.radians(a) for a in (170, 120, 170, 120, 170, 120, 170)
)
#: Joint torque limits, N*m (= actuator ctrlrange).
TORQUE_LIMITS: tuple[float, ...] = (176.0, 176.0, 100.0, 100.0, 100.0, 38.0, 38.0)
#: Flange face to the back end of the vegetable along the tool z axis, metres.
TOOL_LENGTH: float = 0.05
#: Distance from the shoulder (A2) to the wrist centre (A6) the arm can span,
#: metres: |d3 - d5| .. d3 + d5 is 0.01 .. 0.79, the elbow limit (|q4| <= 120
#: deg) raises the minimum to 0.395; a 5 mm / 10 mm margin is kept.
WRIST_REACH: tuple[float, float] = (0.40, 0.78)

# --- scene (mirrors scene.xml) ---
TABLE_TOP_Z: float = 0.0
TABLE_X_RANGE: tuple[float, float] = (-0.25, 1.05)
TABLE_Y_RANGE: tuple[float, float] = (-0.6, 0.6)
#: Grater board along the cutting direction (grater-frame x), metres: upper
#: board with handle, blade region (+-GRATER_BLADE_HALF_LENGTH), lower board.
GRATER_X_EXTENT: tuple[float, float] = (-0.16, 0.10)
GRATER_BLADE_HALF_LENGTH: float = 0.07
GRATER_HALF_WIDTH: float = 0.05
GRATER_THICKNESS: float = 0.006
BOWL_RADIUS: float = 0.09  # outer radius, metres
BOWL_DEPTH: float = 0.07  # rim to underside of the bottom, metres
#: Clear height of the vegetable tip above the rim in the nominal trash pose.
_BOWL_CLEARANCE: float = 0.05
#: No part of the grater footprint or the bowl may come closer to the base
#: axis than this (link0 radius 0.07 m plus the capsules of links 1-2).
_BASE_KEEPOUT: float = 0.15

# --- vegetables (paper: 10 cm carrots to 35 cm cucumbers, about 2 cm thick) ---
VEGETABLE_LENGTH_RANGE: tuple[float, float] = (0.10, 0.35)
VEGETABLE_RADIUS_RANGE: tuple[float, float] = (0.01, 0.02)
DENSITY_VEGETABLE: float = 1000.0  # kg/m^3
#: Default (length, radius) per vegetable type, metres.  Chosen so that every
#: preset weighs 50-110 g at DENSITY_VEGETABLE, the weights of the paper's
#: Table II (74-100 g): carrot 84.8 g, zucchini 86.9 g, cucumber 101.5 g.
VEGETABLE_PRESETS: dict[str, tuple[float, float]] = {
    "carrot": (0.13, 0.015),
    "zucchini": (0.20, 0.012),
    "cucumber": (0.30, 0.0105),
}
#: Per-type ((length_min, length_max), (radius_min, radius_max)), metres, from
#: which :mod:`lfdpipe.sim.variability` draws vegetables (then adjusts the
#: radius so that the mass stays in VEGETABLE_MASS_RANGE).  Short thick
#: carrots, middle zucchini, long thin cucumbers: the paper's 10-35 cm, about
#: 2 cm thick.
VEGETABLE_SIZE_RANGES: dict[str, tuple[tuple[float, float], tuple[float, float]]] = {
    "carrot": ((0.10, 0.17), (0.013, 0.016)),
    "zucchini": ((0.16, 0.26), (0.011, 0.0135)),
    "cucumber": ((0.24, 0.35), (0.010, 0.0115)),
}
#: Masses of the vegetables the variability draws, kg (paper: 74-100 g).
#: ``Scenario`` itself does not enforce it (geometry tests use heavier ones).
VEGETABLE_MASS_RANGE: tuple[float, float] = (0.050, 0.110)
INCLINATION_RANGE: tuple[float, float] = (math.radians(20.0), math.radians(70.0))

_SCENE_PACKAGE = "lfdpipe.assets"
_SCENE_PARTS = ("mjcf", "kuka_lwr4", "scene.xml")


class ScenarioError(ConfigError, ValueError):
    """A :class:`Scenario` field is out of range or unreachable."""

    def __init__(self, message: str):
        super().__init__(None, message)


def vegetable_mass(length: float, radius: float, density: float = DENSITY_VEGETABLE) -> float:
    """Mass of the capsule vegetable, kg (the compiler's value for the geom).

    Parameters
    ----------
    length : float
        Tip-to-back length, metres (>= 2 * radius).
    radius : float
        metres.
    density : float
        kg/m^3.
    """
    return density * (math.pi * radius**2 * (length - 2.0 * radius)
                      + 4.0 / 3.0 * math.pi * radius**3)


def _vec(value: Sequence[float] | np.ndarray, n: int, name: str) -> tuple[float, ...]:
    arr = np.asarray(value, dtype=float)
    if arr.shape != (n,):
        raise ScenarioError(f"Scenario.{name} must have shape ({n},), got {arr.shape}: {value!r}")
    if not np.all(np.isfinite(arr)):
        raise ScenarioError(f"Scenario.{name} must be finite, got {tuple(arr.tolist())}")
    return tuple(float(v) for v in arr)


def _fmt(v: Sequence[float]) -> str:
    return "(" + ", ".join(f"{x:.4g}" for x in v) + ")"


def grater_quat(yaw: float, inclination: float) -> np.ndarray:
    """Orientation of ``grater_frame``: ``Rz(yaw) @ Ry(inclination)``.

    Parameters
    ----------
    yaw : float
        Heading of the cutting direction about the world z axis, rad
        (0 = world +x).
    inclination : float
        Board angle from horizontal, rad; the cutting direction (frame x)
        descends, the normal (frame z) tilts towards the cutting direction.

    Returns
    -------
    quat : ndarray, shape (4,)
        ``(w, x, y, z)``, grater frame to world.
    """
    qz = np.array([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])
    qy = np.array([math.cos(inclination / 2), 0.0, math.sin(inclination / 2), 0.0])
    quat = np.empty(4)
    mujoco.mju_mulQuat(quat, qz, qy)
    return quat


def bowl_quat(yaw: float) -> np.ndarray:
    """Orientation of ``bowl_frame``: ``Rz(yaw)``, as ``(w, x, y, z)``, shape (4,)."""
    return np.array([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])


def _grater_axes(yaw: float, inclination: float) -> tuple[np.ndarray, np.ndarray]:
    """Cutting direction (x) and surface normal (z) of the grater, world, unit."""
    cy, sy = math.cos(yaw), math.sin(yaw)
    ci, si = math.cos(inclination), math.sin(inclination)
    x_axis = np.array([cy * ci, sy * ci, -si])
    z_axis = np.array([cy * si, sy * si, ci])
    return x_axis, z_axis


def press_wrist_distances(
    grater_position: Sequence[float],
    grater_yaw: float,
    grater_inclination: float,
    vegetable_length: float,
) -> np.ndarray:
    """Shoulder-to-wrist distances of the nominal grating poses.

    The nominal pose puts the vegetable tip on the blade surface with the
    vegetable (tool z) along the inward surface normal; it is evaluated at the
    blade centre and at both ends of the blade region along the cutting
    direction.  The wrist centre is then ``tip + (length + TOOL_LENGTH + d7) *
    normal``.

    Parameters
    ----------
    grater_position : array_like, shape (3,)
        ``grater_frame`` origin, metres, base frame.
    grater_yaw, grater_inclination : float
        rad, see :func:`grater_quat`.
    vegetable_length : float
        metres.

    Returns
    -------
    dist : ndarray, shape (3,)
        metres, for the upper blade end, the centre and the lower blade end.
    """
    x_axis, z_axis = _grater_axes(grater_yaw, grater_inclination)
    offset = vegetable_length + TOOL_LENGTH + LINK_OFFSETS[3]
    shoulder = np.array([0.0, 0.0, SHOULDER_HEIGHT])
    centre = np.asarray(grater_position, dtype=float)
    tips = [centre + s * GRATER_BLADE_HALF_LENGTH * x_axis for s in (-1.0, 0.0, 1.0)]
    return np.array([np.linalg.norm(t + offset * z_axis - shoulder) for t in tips])


def _point_rect_distance(p: np.ndarray, centre: np.ndarray, u: np.ndarray,
                         half: tuple[float, float]) -> float:
    """Distance (2-D) from p to the rectangle centred at centre with axes u, u_perp."""
    v = np.array([-u[1], u[0]])
    d = p - centre
    du = max(abs(float(d @ u)) - half[0], 0.0)
    dv = max(abs(float(d @ v)) - half[1], 0.0)
    return math.hypot(du, dv)


@dataclass(frozen=True)
class Scenario:
    """What varies between demonstrations of the grating task.

    Parameters
    ----------
    grater_position : tuple of 3 float
        ``grater_frame`` origin (centre of the blade surface), metres, base
        frame.
    grater_yaw : float
        Heading of the cutting direction about base z, rad (0 = base +x).
    grater_inclination : float
        Board angle from horizontal, rad, in ``INCLINATION_RANGE``
        (20-70 deg).
    bowl_position : tuple of 3 float
        ``bowl_frame`` origin (rim centre), metres, base frame; the bowl's
        underside (``BOWL_DEPTH`` below) must not be below the table top.
    bowl_yaw : float
        Heading of the bowl frame's x axis, rad (the bowl is round).
    vegetable : str
        Vegetable type, a key of ``VEGETABLE_PRESETS`` (label only: the size
        is ``vegetable_length`` / ``vegetable_radius``; use
        :meth:`with_vegetable` for the preset size).
    vegetable_length : float
        Tip-to-back length of the (capsule) vegetable, metres, in
        ``VEGETABLE_LENGTH_RANGE``.
    vegetable_radius : float
        metres, in ``VEGETABLE_RADIUS_RANGE``.
    q_init : tuple of 7 float or None
        Initial arm configuration, rad; ``None`` for the ``home`` keyframe.

    Notes
    -----
    Validation (``ScenarioError``, a ``ConfigError`` and ``ValueError``)
    checks ranges, that the objects lie on the table, clear of the robot base
    and of each other, and that the nominal grating and trashing poses keep
    the wrist centre within ``WRIST_REACH`` of the shoulder (see
    :func:`press_wrist_distances`).  Sequences are stored as float tuples.
    """

    grater_position: tuple[float, float, float] = (0.55, -0.10, 0.12)
    grater_yaw: float = math.pi / 2
    grater_inclination: float = math.radians(45.0)
    bowl_position: tuple[float, float, float] = (0.40, -0.40, 0.07)
    bowl_yaw: float = 0.0
    vegetable: str = "carrot"
    vegetable_length: float = VEGETABLE_PRESETS["carrot"][0]
    vegetable_radius: float = VEGETABLE_PRESETS["carrot"][1]
    q_init: tuple[float, ...] | None = field(default=None)

    @property
    def vegetable_mass(self) -> float:
        """Initial mass of the vegetable, kg (``DENSITY_VEGETABLE``)."""
        return vegetable_mass(self.vegetable_length, self.vegetable_radius)

    @classmethod
    def with_vegetable(cls, vegetable: str, **kwargs) -> Scenario:
        """Scenario with the preset length and radius of ``vegetable``."""
        if vegetable not in VEGETABLE_PRESETS:
            raise ScenarioError(
                f"Scenario.vegetable={vegetable!r} is not one of {sorted(VEGETABLE_PRESETS)}"
            )
        length, radius = VEGETABLE_PRESETS[vegetable]
        return cls(vegetable=vegetable, vegetable_length=length, vegetable_radius=radius,
                   **kwargs)

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "grater_position", _vec(self.grater_position, 3, "grater_position"))
        set_(self, "bowl_position", _vec(self.bowl_position, 3, "bowl_position"))
        for name in ("grater_yaw", "grater_inclination", "bowl_yaw",
                     "vegetable_length", "vegetable_radius"):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ScenarioError(f"Scenario.{name} must be a finite number, got {value!r}")
            set_(self, name, float(value))
        if self.q_init is not None:
            set_(self, "q_init", _vec(self.q_init, len(ARM_JOINTS), "q_init"))
        self._check_ranges()
        self._check_grater()
        self._check_bowl()

    def _check_ranges(self) -> None:
        if self.vegetable not in VEGETABLE_PRESETS:
            raise ScenarioError(
                f"Scenario.vegetable={self.vegetable!r} is not one of {sorted(VEGETABLE_PRESETS)}"
            )
        lo, hi = VEGETABLE_LENGTH_RANGE
        if not lo <= self.vegetable_length <= hi:
            raise ScenarioError(
                f"Scenario.vegetable_length={self.vegetable_length} m is outside [{lo}, {hi}] m"
            )
        lo, hi = VEGETABLE_RADIUS_RANGE
        if not lo <= self.vegetable_radius <= hi:
            raise ScenarioError(
                f"Scenario.vegetable_radius={self.vegetable_radius} m is outside [{lo}, {hi}] m"
            )
        lo, hi = INCLINATION_RANGE
        if not lo <= self.grater_inclination <= hi:
            raise ScenarioError(
                f"Scenario.grater_inclination={self.grater_inclination:.4g} rad "
                f"({math.degrees(self.grater_inclination):.1f} deg) is outside "
                f"[{math.degrees(lo):.0f}, {math.degrees(hi):.0f}] deg"
            )
        if self.q_init is not None:
            for name, q, limit in zip(ARM_JOINTS, self.q_init, JOINT_LIMITS):
                if abs(q) > limit:
                    raise ScenarioError(
                        f"Scenario.q_init[{name}]={q:.4g} rad is outside its joint limit "
                        f"+-{limit:.4g} rad ({math.degrees(limit):.0f} deg)"
                    )

    def _grater_footprint(self) -> tuple[np.ndarray, np.ndarray, tuple[float, float]]:
        """Centre (2,), x-axis heading (2,), half sizes of the grater's footprint."""
        ci = math.cos(self.grater_inclination)
        heading = np.array([math.cos(self.grater_yaw), math.sin(self.grater_yaw)])
        x_lo, x_hi = GRATER_X_EXTENT
        centre = np.asarray(self.grater_position[:2]) + 0.5 * (x_lo + x_hi) * ci * heading
        return centre, heading, (0.5 * (x_hi - x_lo) * ci, GRATER_HALF_WIDTH)

    def _check_grater(self) -> None:
        pos = np.asarray(self.grater_position)
        x_axis, z_axis = _grater_axes(self.grater_yaw, self.grater_inclination)
        # lowest point of the board: an end along x, on the underside
        lowest = (min(pos[2] + x * x_axis[2] for x in GRATER_X_EXTENT)
                  - GRATER_THICKNESS * z_axis[2])
        if lowest < TABLE_TOP_Z:
            raise ScenarioError(
                f"Scenario.grater_position={_fmt(pos)} m: at inclination "
                f"{math.degrees(self.grater_inclination):.1f} deg the board reaches "
                f"z={lowest:.3f} m, below the table top z={TABLE_TOP_Z} m"
            )
        centre, heading, half = self._grater_footprint()
        side = np.array([-heading[1], heading[0]])
        corners = [centre + sx * half[0] * heading + sy * half[1] * side
                   for sx in (-1, 1) for sy in (-1, 1)]
        for c in corners:
            if not (TABLE_X_RANGE[0] <= c[0] <= TABLE_X_RANGE[1]
                    and TABLE_Y_RANGE[0] <= c[1] <= TABLE_Y_RANGE[1]):
                raise ScenarioError(
                    f"Scenario.grater_position={_fmt(pos)} m, yaw={self.grater_yaw:.4g} rad: "
                    f"the grater footprint corner {_fmt(c)} m is off the table "
                    f"(x in {TABLE_X_RANGE}, y in {TABLE_Y_RANGE})"
                )
        clearance = _point_rect_distance(np.zeros(2), centre, heading, half)
        if clearance < _BASE_KEEPOUT:
            raise ScenarioError(
                f"Scenario.grater_position={_fmt(pos)} m: the grater footprint comes "
                f"{clearance:.3f} m from the robot base axis, less than {_BASE_KEEPOUT} m"
            )
        dist = press_wrist_distances(pos, self.grater_yaw, self.grater_inclination,
                                     self.vegetable_length)
        lo, hi = WRIST_REACH
        if np.any(dist < lo) or np.any(dist > hi):
            raise ScenarioError(
                f"Scenario.grater_position={_fmt(pos)} m, yaw={self.grater_yaw:.4g} rad, "
                f"inclination={self.grater_inclination:.4g} rad, "
                f"vegetable_length={self.vegetable_length} m: pressing the vegetable "
                f"along the blade normal puts the wrist centre {_fmt(dist)} m from the "
                f"shoulder (upper blade end, centre, lower end); reachable is "
                f"[{lo}, {hi}] m"
            )

    def _check_bowl(self) -> None:
        pos = np.asarray(self.bowl_position)
        bottom = pos[2] - BOWL_DEPTH
        if bottom < TABLE_TOP_Z - 1e-9:
            raise ScenarioError(
                f"Scenario.bowl_position={_fmt(pos)} m: the bowl's underside z={bottom:.3f} m "
                f"is below the table top z={TABLE_TOP_Z} m (rim must be >= "
                f"{TABLE_TOP_Z + BOWL_DEPTH} m)"
            )
        if not (TABLE_X_RANGE[0] + BOWL_RADIUS <= pos[0] <= TABLE_X_RANGE[1] - BOWL_RADIUS
                and TABLE_Y_RANGE[0] + BOWL_RADIUS <= pos[1] <= TABLE_Y_RANGE[1] - BOWL_RADIUS):
            raise ScenarioError(
                f"Scenario.bowl_position={_fmt(pos)} m: the bowl (radius {BOWL_RADIUS} m) "
                f"is not entirely on the table (x in {TABLE_X_RANGE}, y in {TABLE_Y_RANGE})"
            )
        if math.hypot(pos[0], pos[1]) < _BASE_KEEPOUT + BOWL_RADIUS:
            raise ScenarioError(
                f"Scenario.bowl_position={_fmt(pos)} m is {math.hypot(pos[0], pos[1]):.3f} m "
                f"from the robot base axis, less than {_BASE_KEEPOUT + BOWL_RADIUS} m"
            )
        centre, heading, half = self._grater_footprint()
        gap = _point_rect_distance(pos[:2], centre, heading, half) - BOWL_RADIUS
        if gap < 0.0:
            raise ScenarioError(
                f"Scenario.bowl_position={_fmt(pos)} m overlaps the grater footprint "
                f"(grater_position={_fmt(self.grater_position)} m) by {-gap:.3f} m"
            )
        wrist = pos + np.array(
            [0.0, 0.0, _BOWL_CLEARANCE + self.vegetable_length + TOOL_LENGTH + LINK_OFFSETS[3]]
        )
        dist = float(np.linalg.norm(wrist - np.array([0.0, 0.0, SHOULDER_HEIGHT])))
        lo, hi = WRIST_REACH
        if not lo <= dist <= hi:
            raise ScenarioError(
                f"Scenario.bowl_position={_fmt(pos)} m, vegetable_length="
                f"{self.vegetable_length} m: holding the vegetable upright "
                f"{_BOWL_CLEARANCE} m above the rim puts the wrist centre {dist:.3f} m "
                f"from the shoulder; reachable is [{lo}, {hi}] m"
            )


def grated(scenario: Scenario, length: float) -> Scenario:
    """``scenario`` with its vegetable grated down to ``length`` m: the same world, a shorter vegetable.

    :class:`Scenario` checks that a vegetable is one of the fresh ones the experiments use
    (``VEGETABLE_LENGTH_RANGE``, 0.10-0.35 m). A vegetable that has been grated (the rounds of the
    paper's Table II, on the same vegetable, :mod:`lfdpipe.evaluate.table2`) gets shorter than
    that, down to the 4 cm the holder grips (:data:`lfdpipe.sim.process.MIN_LENGTH`). Only the
    length changes; the layout was validated with the longer vegetable and is not checked again
    (whether the arm still reaches with the shorter one is what the run shows).

    Raises
    ------
    ScenarioError
        ``length`` not in ``[MIN_LENGTH, scenario.vegetable_length]``.
    """
    import copy

    from lfdpipe.sim.process import MIN_LENGTH

    length = float(length)
    if not (math.isfinite(length) and MIN_LENGTH <= length <= scenario.vegetable_length):
        raise ScenarioError(f"grated: vegetable length {length} m is outside [{MIN_LENGTH}, "
                            f"{scenario.vegetable_length}] m (the held part up to the vegetable's own length)")
    out = copy.copy(scenario)  # a frozen dataclass copied without __post_init__'s fresh-vegetable check
    object.__setattr__(out, "vegetable_length", length)
    return out


def scene_path():
    """Traversable of ``scene.xml`` inside the installed ``lfdpipe.assets``."""
    return importlib.resources.files(_SCENE_PACKAGE).joinpath(*_SCENE_PARTS)


def load_spec() -> mujoco.MjSpec:
    """The unmodified grating scene as an editable ``mujoco.MjSpec``.

    ``scene.xml`` includes ``robot.xml`` by a relative path, so the asset
    folder must exist on the file system (true for source trees, editable and
    wheel installs; ``as_file`` extracts only single files from zips).
    """
    with importlib.resources.as_file(scene_path()) as path:
        return mujoco.MjSpec.from_file(str(path))


def build_model(scenario: Scenario | None = None) -> mujoco.MjModel:
    """Compile the grating scene for ``scenario``.

    Edits, via ``MjSpec``: the vegetable capsule (radius, half-length,
    position so that its back end stays at the holder, density
    ``DENSITY_VEGETABLE`` so the compiler recomputes its mass and inertia),
    the ``vegetable_tip`` site (at the tip, vegetable-body z = length), and
    the default poses of the ``grater`` and ``bowl`` mocap bodies (which also
    become the ``home`` keyframe's mocap poses).

    Parameters
    ----------
    scenario : Scenario, optional
        ``Scenario()`` when ``None``.

    Returns
    -------
    mujoco.MjModel
        nq = nv = nu = 7 (arm joints ``j1``..``j7``, motors ``a1``..``a7``),
        2 mocap bodies.
    """
    scenario = Scenario() if scenario is None else scenario
    spec = load_spec()
    length, radius = scenario.vegetable_length, scenario.vegetable_radius
    geom = spec.geom("vegetable")
    geom.size = [radius, 0.5 * length - radius, 0.0]
    geom.pos = [0.0, 0.0, 0.5 * length]
    geom.density = DENSITY_VEGETABLE
    spec.site("vegetable_tip").pos = [0.0, 0.0, length]
    grater = spec.body("grater")
    grater.pos = list(scenario.grater_position)
    grater.quat = grater_quat(scenario.grater_yaw, scenario.grater_inclination).tolist()
    bowl = spec.body("bowl")
    bowl.pos = list(scenario.bowl_position)
    bowl.quat = bowl_quat(scenario.bowl_yaw).tolist()
    return spec.compile()


def set_mocap_pose(model: mujoco.MjModel, data: mujoco.MjData, body: str,
                   pos: Sequence[float], quat: Sequence[float]) -> None:
    """Move a mocap body at run time (no recompilation; call ``mj_forward`` after).

    Parameters
    ----------
    body : str
        ``"grater"`` or ``"bowl"``.
    pos : array_like, shape (3,)
        Body (= object frame) origin, metres, world frame.
    quat : array_like, shape (4,)
        ``(w, x, y, z)``, normalised here.
    """
    mocap_id = int(model.body(body).mocapid[0])
    if mocap_id < 0:
        raise ValueError(f"body {body!r} is not a mocap body")
    q = np.asarray(quat, dtype=float)
    data.mocap_pos[mocap_id] = np.asarray(pos, dtype=float)
    data.mocap_quat[mocap_id] = q / np.linalg.norm(q)


def place_objects(model: mujoco.MjModel, data: mujoco.MjData, scenario: Scenario) -> None:
    """Put the grater and the bowl at the poses of ``scenario`` (then ``mj_forward``)."""
    set_mocap_pose(model, data, "grater", scenario.grater_position,
                   grater_quat(scenario.grater_yaw, scenario.grater_inclination))
    set_mocap_pose(model, data, "bowl", scenario.bowl_position, bowl_quat(scenario.bowl_yaw))
    mujoco.mj_forward(model, data)


def make_data(model: mujoco.MjModel, scenario: Scenario | None = None) -> mujoco.MjData:
    """Fresh ``MjData`` at ``home`` (or ``scenario.q_init``), objects placed.

    The vegetable geometry is a compile-time property: ``model`` should come
    from ``build_model(scenario)``; the object poses are (re)applied here, so a
    model built for another object placement is fine.

    Returns
    -------
    mujoco.MjData
        qvel = 0, ctrl = 0, kinematics up to date (``mj_forward``).
    """
    scenario = Scenario() if scenario is None else scenario
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    if scenario.q_init is not None:
        for name, q in zip(ARM_JOINTS, scenario.q_init):
            data.qpos[model.joint(name).qposadr[0]] = q
    place_objects(model, data, scenario)
    return data


def contact_normal_force(model: mujoco.MjModel, data: mujoco.MjData,
                         geom1: str, geom2: str) -> tuple[float, int]:
    """Total normal force between two geoms, from ``mj_contactForce``.

    Read it after ``mj_step`` (or ``mj_step2``): after ``mj_step1`` the
    constraint forces are still those of the previous step.

    Returns
    -------
    force : float
        Sum of the contact-frame normal components, N (>= 0, pushing apart).
    n_contacts : int
        Number of active contacts between the two geoms.
    """
    g1, g2 = model.geom(geom1).id, model.geom(geom2).id
    total, count = 0.0, 0
    wrench = np.zeros(6)
    for i in range(data.ncon):
        c = data.contact[i]
        if {int(c.geom1), int(c.geom2)} == {g1, g2} and c.efc_address >= 0:
            mujoco.mj_contactForce(model, data, i, wrench)
            total += wrench[0]
            count += 1
    return total, count


def warning_counts(data: mujoco.MjData) -> dict[str, int]:
    """Non-zero MuJoCo warning counters of ``data``, by ``mjtWarning`` name.

    MuJoCo does not raise on instability: it counts, logs to ``MUJOCO_LOG.TXT``
    and carries on, so simulations should check this is empty.
    """
    out = {}
    for name in dir(mujoco.mjtWarning):
        if name.startswith("mjWARN_"):
            n = int(data.warning[int(getattr(mujoco.mjtWarning, name))].number)
            if n:
                out[name] = n
    return out
