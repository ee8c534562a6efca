"""Process model of grating: material removal, shrinking, breaking, passes.

The physics engine only knows rigid capsules; this module turns the contact
state MuJoCo computes into the grating outcome of the paper's Table II.
:class:`GratingProcess` is updated once per simulation step, after
``mj_step2`` (when the constraint forces of the step are final), by
:class:`lfdpipe.sim.world.GratingWorld`.

Model
-----
Removal (Archard-style wear)
    While the vegetable touches the blade region (geom ``grater_blade``) and
    its contact point slides in the cutting direction (+x of ``grater_frame``),
    mass is removed at the rate

    ``dm/dt = k_w * max(F_n - F_min, 0) * max(v_x, 0)``

    with ``F_n`` the blade normal force from ``mj_contactForce`` (summed over
    the blade contacts), ``v_x`` the force-weighted velocity of the contact
    points on the vegetable along the cutting direction, ``F_min`` the force
    below which the teeth only scratch, and ``k_w`` the wear coefficient of the
    vegetable type.  Sliding backwards or pressing below ``F_min`` removes
    nothing.
Shrinking
    The removed mass comes off the tip: the length drops by ``dm / (rho pi
    r^2)`` (a capsule keeps its shape, so this is exact).  The capsule geom
    (``geom_size``, ``geom_pos``; its back end stays at the holder), the
    ``vegetable_tip`` site and the body's mass, centre of mass, inertia and
    the subtree masses of its ancestors are rewritten in the ``MjModel`` at
    run time, so gravity compensation and the wrist sensor see the lighter
    vegetable.  Shrinking a geom is safe for collision (the compiled bounding
    volumes only become conservative); the model is private to its world.
Breaking
    When the low-passed (``force_filter_tau_s``) total normal contact force on
    the vegetable exceeds the type's ``break_force_n``, a piece of
    ``break_fraction`` of the remaining grate-able length snaps off.  Its
    mass is lost, not grated, so ``w_init - grated != w_fin``.  A refractory
    time stops one overload from breaking twice.
Passes
    See :class:`PassDetector`.

Frames and units: base (world) frame, metres, kilograms internally (grams in
the reported records), newtons, seconds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import mujoco
import numpy as np

from lfdpipe.sim.scene import (
    DENSITY_VEGETABLE,
    GRATER_BLADE_HALF_LENGTH,
    GRATER_HALF_WIDTH,
    GRATER_X_EXTENT,
    VEGETABLE_PRESETS,
    vegetable_mass,
)
from lfdpipe.sim.trace import PassEvent, RunMetrics

__all__ = [
    "MATERIALS",
    "MIN_LENGTH",
    "ContactReading",
    "GratingProcess",
    "PassDetector",
    "ProcessParams",
    "VegetableMaterial",
    "capsule_inertia",
    "read_contacts",
]

#: Shortest vegetable, metres: the holder grips the last 4 cm, which are never
#: grated or broken off (and keep the capsule valid: length >= 2 * radius).
MIN_LENGTH: float = 0.04


@dataclass(frozen=True)
class VegetableMaterial:
    """Grating properties of one vegetable type.

    Parameters
    ----------
    name : str
        Vegetable type (a key of ``VEGETABLE_PRESETS``).
    f_min_n : float
        Normal force below which the blade removes nothing, N.
    wear_g_per_nm : float
        Wear coefficient ``k_w``: grams removed per newton of normal force
        above ``f_min_n`` per metre slid forward over the blade, g/(N m).
    break_force_n : float
        Low-passed total normal contact force that snaps a piece off, N.
    too_high_force_n : float
        Low-passed force above which a pass counts as ``force_too_high``
        (the vegetable bends), N; below ``break_force_n``.
    break_fraction : float
        Fraction of the grate-able length (length - ``MIN_LENGTH``) lost in a
        break, in (0, 1].
    friction : float
        Sliding friction coefficient vegetable-blade (set on ``grater_blade``,
        which has contact priority).
    density : float
        kg/m^3 (informative: the scene compiles every vegetable at
        ``DENSITY_VEGETABLE``).
    """

    name: str
    f_min_n: float
    wear_g_per_nm: float
    break_force_n: float
    too_high_force_n: float
    break_fraction: float
    friction: float
    density: float = DENSITY_VEGETABLE

    def __post_init__(self) -> None:
        if self.name not in VEGETABLE_PRESETS:
            raise ValueError(f"VegetableMaterial.name={self.name!r} is not one of "
                             f"{sorted(VEGETABLE_PRESETS)}")
        for attr in ("f_min_n", "wear_g_per_nm", "break_force_n", "too_high_force_n",
                     "friction", "density"):
            v = getattr(self, attr)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"VegetableMaterial.{attr} must be a positive number, got {v!r}")
        if not self.f_min_n < self.too_high_force_n < self.break_force_n:
            raise ValueError(
                f"VegetableMaterial({self.name}): need f_min_n < too_high_force_n < "
                f"break_force_n, got {self.f_min_n}, {self.too_high_force_n}, "
                f"{self.break_force_n} N")
        if not 0.0 < self.break_fraction <= 1.0:
            raise ValueError(f"VegetableMaterial.break_fraction must be in (0, 1], "
                             f"got {self.break_fraction}")
        if self.density != DENSITY_VEGETABLE:
            raise ValueError(f"VegetableMaterial.density={self.density} kg/m^3: the scene "
                             f"compiles vegetables at {DENSITY_VEGETABLE} kg/m^3")


#: Per-type grating properties; docs/grating-world.md gives the reasons.
MATERIALS: dict[str, VegetableMaterial] = {
    "carrot": VegetableMaterial("carrot", f_min_n=4.0, wear_g_per_nm=1.5, break_force_n=45.0,
                                too_high_force_n=28.0, break_fraction=0.35, friction=0.55),
    "zucchini": VegetableMaterial("zucchini", f_min_n=2.0, wear_g_per_nm=2.2, break_force_n=32.0,
                                  too_high_force_n=21.0, break_fraction=0.30, friction=0.45),
    "cucumber": VegetableMaterial("cucumber", f_min_n=2.5, wear_g_per_nm=2.0, break_force_n=36.0,
                                  too_high_force_n=24.0, break_fraction=0.30, friction=0.40),
}


@dataclass(frozen=True)
class ProcessParams:
    """Type-independent constants of the process model and the pass detector.

    Parameters
    ----------
    coverage_success : float
        Fraction of the blade length that must be swept while pressing with at
        least ``f_min_n`` for a pass to succeed.
    min_grated_g : float
        Grams a successful pass must remove.
    sweep_min : float
        Fraction of the blade length the tip must travel over (in +x, inside
        the pass zone, contact or not) for a zone visit to count as a pass.
    zone_height_m : float
        Pass zone: the tip at most this far above the grater surface, m.
    zone_margin_m : float
        Pass zone: lateral (y) margin beyond the blade width, and margin past
        the lower end of the board along x, m.
    back_travel_m : float
        Travel along -x inside the zone that ends a pass (a stroke back
        without lifting starts a new candidate), m.
    force_filter_tau_s : float
        Time constant of the first-order low-pass on the total normal contact
        force used by the breaking and force-too-high tests, s.
    break_refractory_s : float
        No second break within this time of a break, s.
    resize_tol_m : float
        The geometry is rewritten once the length has changed by this much, m.
    """

    coverage_success: float = 0.6
    min_grated_g: float = 0.05
    sweep_min: float = 0.5
    zone_height_m: float = 0.02
    zone_margin_m: float = 0.02
    back_travel_m: float = 0.02
    force_filter_tau_s: float = 0.01
    break_refractory_s: float = 0.2
    resize_tol_m: float = 1e-6

    def __post_init__(self) -> None:
        for attr in ("coverage_success", "sweep_min"):
            v = getattr(self, attr)
            if not 0.0 < v <= 1.0:
                raise ValueError(f"ProcessParams.{attr} must be in (0, 1], got {v}")
        for attr in ("min_grated_g", "zone_height_m", "zone_margin_m", "back_travel_m",
                     "force_filter_tau_s", "break_refractory_s", "resize_tol_m"):
            v = getattr(self, attr)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"ProcessParams.{attr} must be positive, got {v}")


def capsule_inertia(length: float, radius: float,
                    density: float = DENSITY_VEGETABLE) -> tuple[float, np.ndarray]:
    """Mass and principal inertia of a solid capsule along z (MuJoCo's formula).

    Parameters
    ----------
    length : float
        Tip-to-tip length, m (>= 2 * radius).
    radius : float
        m.
    density : float
        kg/m^3.

    Returns
    -------
    mass : float
        kg.
    inertia : ndarray, shape (3,)
        ``(Ixx, Iyy, Izz)`` about the centre, kg m^2.
    """
    h = length - 2.0 * radius  # cylinder height
    m_cyl = density * math.pi * radius**2 * h
    m_sph = density * 4.0 / 3.0 * math.pi * radius**3
    i_side = (m_cyl * (3.0 * radius**2 + h**2) / 12.0
              + m_sph * (2.0 * radius**2 / 5.0 + h**2 / 4.0 + 3.0 * h * radius / 8.0))
    i_axis = m_cyl * radius**2 / 2.0 + m_sph * 2.0 * radius**2 / 5.0
    return m_cyl + m_sph, np.array([i_side, i_side, i_axis])


@dataclass
class ContactReading:
    """Contact state of the tool after one ``mj_step2`` (all in the world frame).

    Attributes
    ----------
    n_contacts : int
        Active contacts of the tool (holder or vegetable) with anything.
    force_on_tool : ndarray, shape (3,)
        Total force the environment exerts on the tool, N.
    torque_on_tool : ndarray, shape (3,)
        Its moment about the ``ee`` site, N m.
    normal_total : float
        Sum of the normal contact forces on the vegetable, N.
    blade_normal : float
        Sum of the normal forces between the vegetable and ``grater_blade``, N.
    blade_point : ndarray, shape (3,)
        Force-weighted blade contact position, m (zeros without contact).
    blade_velocity : ndarray, shape (3,)
        Force-weighted velocity of the vegetable's material at the blade
        contacts, m/s (the grater is static).
    grater_normal : float
        Sum of the normal forces between the vegetable and any grater geom, N.
    """

    n_contacts: int = 0
    force_on_tool: np.ndarray = field(default_factory=lambda: np.zeros(3))
    torque_on_tool: np.ndarray = field(default_factory=lambda: np.zeros(3))
    normal_total: float = 0.0
    blade_normal: float = 0.0
    blade_point: np.ndarray = field(default_factory=lambda: np.zeros(3))
    blade_velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))
    grater_normal: float = 0.0


class _ContactIds:
    """Geom/body/site ids :func:`read_contacts` needs (looked up once), and its buffers."""

    def __init__(self, model: mujoco.MjModel):
        self.vegetable = model.geom("vegetable").id
        self.holder = model.geom("tool_holder").id
        self.blade = model.geom("grater_blade").id
        grater_body = model.body("grater").id
        self.grater = frozenset(int(g) for g in np.flatnonzero(model.geom_bodyid == grater_body))
        self.vegetable_body = model.body("vegetable").id
        self.ee_site = model.site("ee").id
        self.f6 = np.zeros(6)
        self.jacp = np.empty((3, model.nv))


def read_contacts(model: mujoco.MjModel, data: mujoco.MjData, ids: _ContactIds,
                  qvel: np.ndarray) -> ContactReading:
    """Contact forces on the tool from ``mj_contactForce``; call after ``mj_step2``.

    Parameters
    ----------
    ids : _ContactIds
        From ``_ContactIds(model)``.
    qvel : ndarray, shape (nv,)
        Joint velocities of the step's state (``data.qvel`` *before*
        ``mj_step2`` integrated them), rad/s.

    Called every physics step: the arithmetic on 3-vectors is plain floats.
    """
    ncon = data.ncon
    if ncon == 0:
        return ContactReading()
    contact = data.contact
    geoms = contact.geom.tolist()
    efc = contact.efc_address.tolist()
    veg, holder = ids.vegetable, ids.holder
    f6 = ids.f6
    frames = positions = None
    ee_x, ee_y, ee_z = data.site_xpos[ids.ee_site].tolist()
    fx = fy = fz = tx = ty = tz = 0.0
    n_contacts = 0
    normal_total = grater_normal = blade_normal = 0.0
    blade_w = bx = by = bz = 0.0
    for i in range(ncon):
        g1, g2 = geoms[i]
        if efc[i] < 0:
            continue
        if g1 == veg or g1 == holder:
            sign, tool_geom, other = -1.0, g1, g2
        elif g2 == veg or g2 == holder:
            sign, tool_geom, other = 1.0, g2, g1
        else:
            continue
        if positions is None:
            positions, frames = contact.pos.tolist(), contact.frame.tolist()
        mujoco.mj_contactForce(model, data, i, f6)
        # force on geom2 in the world frame (the contact normal points 1 -> 2): the contact
        # frame's rows are its normal and tangents in world
        fn, ft1, ft2 = f6[:3].tolist()
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = frames[i]
        wx = sign * (fn * r00 + ft1 * r10 + ft2 * r20)
        wy = sign * (fn * r01 + ft1 * r11 + ft2 * r21)
        wz = sign * (fn * r02 + ft1 * r12 + ft2 * r22)
        fx += wx
        fy += wy
        fz += wz
        px, py, pz = positions[i]
        rx, ry, rz = px - ee_x, py - ee_y, pz - ee_z
        tx += ry * wz - rz * wy
        ty += rz * wx - rx * wz
        tz += rx * wy - ry * wx
        n_contacts += 1
        if tool_geom != veg:
            continue
        normal_total += fn
        if other in ids.grater:
            grater_normal += fn
        if other == ids.blade:
            blade_normal += fn
            w = max(fn, 1e-9)
            bx += w * px
            by += w * py
            bz += w * pz
            blade_w += w
    if blade_w > 0.0:
        blade_point = np.array([bx / blade_w, by / blade_w, bz / blade_w])
        # the velocity field of a rigid body is affine in the point: the
        # velocity at the force-weighted mean point is the weighted mean
        mujoco.mj_jac(model, data, ids.jacp, None, blade_point, ids.vegetable_body)
        blade_velocity = ids.jacp @ qvel
    else:
        blade_point, blade_velocity = np.zeros(3), np.zeros(3)
    return ContactReading(n_contacts, np.array([fx, fy, fz]), np.array([tx, ty, tz]), normal_total, blade_normal,
                          blade_point, blade_velocity, grater_normal)


class PassDetector:
    """Cuts the tip's motion over the grater into passes and judges them.

    Definition
    ----------
    In grater-frame coordinates ``(x, y, z)`` of the vegetable tip (site
    ``vegetable_tip``), the *pass zone* is ``GRATER_X_EXTENT[0] <= x <=
    GRATER_X_EXTENT[1] + zone_margin``, ``|y| <= GRATER_HALF_WIDTH +
    zone_margin`` and ``z <= zone_height`` (in or within 2 cm of contact).

    * A candidate starts when the tip enters the zone, and ends when it leaves
      it, or when it has travelled ``back_travel_m`` along -x since it last
      moved forward (a stroke back on the surface), or at the end of the run.
    * The blade ``|x| <= GRATER_BLADE_HALF_LENGTH`` is cut into 1 mm bins.
      A bin is *swept* when the tip passes over it moving in +x, and
      *covered* when that happens while the blade normal force is at least
      ``F_min``.  A candidate whose swept fraction reaches ``sweep_min`` is a
      **pass**; others (touching without a stroke) are dropped.
    * ``coverage`` = covered fraction.  Outcome, first match: ``broke`` (a
      piece broke off during the pass); ``force_too_high`` (the low-passed
      force exceeded ``too_high_force_n``); ``missed_target`` (the vegetable
      never touched the blade); ``contact_lost`` (coverage below
      ``coverage_success`` or less than ``min_grated_g`` removed);
      ``success``.
    """

    _BIN = 0.001  # m

    def __init__(self, material: VegetableMaterial, params: ProcessParams):
        self.material = material
        self.params = params
        self._n_bins = round(2 * GRATER_BLADE_HALF_LENGTH / self._BIN)
        self._swept = np.zeros(self._n_bins, dtype=bool)
        self._covered = np.zeros(self._n_bins, dtype=bool)
        self.passes: list[PassEvent] = []
        self._active = False
        self._t_start = 0.0
        self._x_prev = 0.0
        self._back = 0.0
        self._grated_start_g = 0.0
        self._max_force = 0.0
        self._max_filtered = 0.0
        self._touched = False
        self._broke = False

    @property
    def active(self) -> bool:
        """Whether a pass candidate is open."""
        return self._active

    def _in_zone(self, p: np.ndarray) -> bool:
        m = self.params.zone_margin_m
        return (GRATER_X_EXTENT[0] <= p[0] <= GRATER_X_EXTENT[1] + m
                and abs(p[1]) <= GRATER_HALF_WIDTH + m
                and p[2] <= self.params.zone_height_m)

    def _bins(self, x0: float, x1: float) -> slice:
        lo = math.floor((x0 + GRATER_BLADE_HALF_LENGTH) / self._BIN)
        hi = math.ceil((x1 + GRATER_BLADE_HALF_LENGTH) / self._BIN)
        n = self._n_bins
        return slice(min(max(lo, 0), n), min(max(hi, 0), n))

    def _open(self, t: float, x: float, grated_g: float) -> None:
        self._active = True
        self._t_start = t
        self._x_prev = x
        self._back = 0.0
        self._grated_start_g = grated_g
        self._max_force = 0.0
        self._max_filtered = 0.0
        self._touched = False
        self._broke = False
        self._swept[:] = False
        self._covered[:] = False

    def close(self, t: float, grated_g: float) -> PassEvent | None:
        """End the open candidate at time ``t``; the pass, if it is one."""
        if not self._active:
            return None
        self._active = False
        swept = float(self._swept.mean())
        if swept < self.params.sweep_min:
            return None
        coverage = float(self._covered.mean())
        grated = grated_g - self._grated_start_g
        if self._broke:
            outcome = "broke"
        elif self._max_filtered > self.material.too_high_force_n:
            outcome = "force_too_high"
        elif not self._touched:
            outcome = "missed_target"
        elif coverage < self.params.coverage_success or grated < self.params.min_grated_g:
            outcome = "contact_lost"
        else:
            outcome = "success"
        event = PassEvent(index=len(self.passes), t_start=self._t_start, t_end=t,
                          outcome=outcome, coverage=coverage, grated_g=grated,
                          max_force_n=self._max_force)
        self.passes.append(event)
        return event

    def update(self, t: float, tip: np.ndarray, blade_normal: float, grater_normal: float,
               filtered_force: float, grated_g: float, broke: bool) -> None:
        """Advance by one step.

        Parameters
        ----------
        t : float
            Time of the step's state, s.
        tip : ndarray, shape (3,)
            Vegetable tip in grater-frame coordinates, m.
        blade_normal, grater_normal : float
            Normal force on the blade / on any grater geom, N.
        filtered_force : float
            Low-passed total normal force, N.
        grated_g : float
            Total grated mass so far, g.
        broke : bool
            A piece broke off in this step.
        """
        tip = tip.tolist() if isinstance(tip, np.ndarray) else tip
        in_zone = self._in_zone(tip)
        if not self._active:
            if in_zone:
                self._open(t, float(tip[0]), grated_g)
            else:
                return
        elif not in_zone:
            self.close(t, grated_g)
            return
        x = float(tip[0])
        dx = x - self._x_prev
        if dx > 0.0:
            self._back = 0.0
            sl = self._bins(self._x_prev, x)
            self._swept[sl] = True
            if blade_normal >= self.material.f_min_n:
                self._covered[sl] = True
        elif dx < 0.0:
            self._back -= dx
            if self._back > self.params.back_travel_m:
                self.close(t, grated_g)
                self._open(t, x, grated_g)
        self._x_prev = x
        if blade_normal > 0.0:
            self._touched = True
        self._max_force = max(self._max_force, grater_normal)
        self._max_filtered = max(self._max_filtered, filtered_force)
        if broke:
            self._broke = True


class GratingProcess:
    """Material removal, shrinking and breaking of the held vegetable.

    Owns the vegetable's state and writes its geometry into ``model`` (which
    must be private to one simulation).

    Parameters
    ----------
    model : mujoco.MjModel
        Built by ``build_model`` for the vegetable ``length`` x ``radius``.
    material : VegetableMaterial
    params : ProcessParams
    length, radius : float
        Initial size, m.

    Attributes
    ----------
    length : float
        Current length, m.
    grated_kg, broken_kg : float
        Mass removed by grating / lost in breaks so far, kg.
    passes : list of PassEvent
    """

    def __init__(self, model: mujoco.MjModel, material: VegetableMaterial,
                 params: ProcessParams, length: float, radius: float):
        if length < MIN_LENGTH:
            raise ValueError(f"vegetable length {length} m is below MIN_LENGTH={MIN_LENGTH} m")
        self.model = model
        self.material = material
        self.params = params
        self.radius = float(radius)
        self.length0 = float(length)
        self.length = float(length)
        self.mass0 = vegetable_mass(length, radius)
        self.grated_kg = 0.0
        self.broken_kg = 0.0
        self.filtered_force = 0.0
        self.breaks: list[float] = []
        self._last_break = -math.inf
        self._applied_length = float(length)
        self._kg_per_m = DENSITY_VEGETABLE * math.pi * radius**2
        self._geom = model.geom("vegetable").id
        self._site = model.site("vegetable_tip").id
        self._body = model.body("vegetable").id
        self._grater_site = model.site("grater_frame").id
        chain, b = [], self._body
        while b != 0:
            chain.append(b)
            b = int(model.body_parentid[b])
        chain.append(0)
        self._chain = np.array(chain)
        m = model  # views of the model fields the shrinking rewrites (row views stay valid: the model is private)
        self._views = (m.geom_size[self._geom], m.geom_pos[self._geom], m.site_pos[self._site],
                       m.body_mass[self._body:self._body + 1], m.body_inertia[self._body], m.body_ipos[self._body],
                       m.body_subtreemass)
        self.detector = PassDetector(material, params)
        self._data: mujoco.MjData | None = None

    @property
    def passes(self) -> list[PassEvent]:
        return self.detector.passes

    @property
    def mass_kg(self) -> float:
        """Current mass, kg."""
        return vegetable_mass(self.length, self.radius)

    def _remove_length(self, dl: float) -> float:
        """Shorten by up to ``dl`` m (never below MIN_LENGTH); the length removed."""
        dl = min(dl, self.length - MIN_LENGTH)
        if dl <= 0.0:
            return 0.0
        self.length -= dl
        return dl

    def apply_geometry(self) -> None:
        """Write the current length into the model (geom, site, mass, inertia)."""
        length, r = self.length, self.radius
        geom_size, geom_pos, site_pos, body_mass, body_inertia, body_ipos, subtree = self._views
        geom_size[1] = 0.5 * length - r
        geom_pos[2] = 0.5 * length
        site_pos[2] = length
        mass, inertia = capsule_inertia(length, r)
        dm = mass - float(body_mass[0])
        body_mass[0] = mass
        body_inertia[:] = inertia
        body_ipos[2] = 0.5 * length
        subtree[self._chain] += dm
        self._applied_length = length

    def update(self, t: float, dt: float, reading: ContactReading, data: mujoco.MjData) -> None:
        """One step of the process; call after ``mj_step2`` with that step's contacts.

        Parameters
        ----------
        t : float
            Time of the step's state (before integration), s.
        dt : float
            Step, s.
        reading : ContactReading
            From :func:`read_contacts` for the same step.
        data : mujoco.MjData
            Kinematics (site poses) of the same state.
        """
        mat = self.material
        if data is not self._data:  # live views of the site poses this model reads every step
            self._data = data
            self._g_pos = data.site_xpos[self._grater_site]
            self._g_mat = data.site_xmat[self._grater_site]
            self._tip_pos = data.site_xpos[self._site]
        # removal
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = self._g_mat.tolist()  # grater_frame's axes are columns
        if reading.blade_normal > mat.f_min_n:
            vx, vy, vz = reading.blade_velocity.tolist()
            v_fwd = vx * r00 + vy * r10 + vz * r20  # along the cutting direction (+x)
            if v_fwd > 0.0:
                dm = mat.wear_g_per_nm * 1e-3 * (reading.blade_normal - mat.f_min_n) * v_fwd * dt
                dl = self._remove_length(dm / self._kg_per_m)
                self.grated_kg += dl * self._kg_per_m
        # breaking
        alpha = dt / (self.params.force_filter_tau_s + dt)
        self.filtered_force += alpha * (reading.normal_total - self.filtered_force)
        broke = False
        if (self.filtered_force > mat.break_force_n
                and t - self._last_break >= self.params.break_refractory_s):
            dl = self._remove_length(mat.break_fraction * (self.length - MIN_LENGTH))
            if dl > 0.0:
                self.broken_kg += dl * self._kg_per_m
                self.breaks.append(t)
                self._last_break = t
                broke = True
        if abs(self._applied_length - self.length) >= self.params.resize_tol_m:
            self.apply_geometry()
        # passes: the tip in grater-frame coordinates
        gx, gy, gz = self._g_pos.tolist()
        tx, ty, tz = self._tip_pos.tolist()
        tx, ty, tz = tx - gx, ty - gy, tz - gz
        tip = (r00 * tx + r10 * ty + r20 * tz, r01 * tx + r11 * ty + r21 * tz, r02 * tx + r12 * ty + r22 * tz)
        self.detector.update(t, tip, reading.blade_normal, reading.grater_normal,
                             self.filtered_force, 1e3 * self.grated_kg, broke)

    def finish(self, t: float) -> RunMetrics:
        """Close an open pass at time ``t`` and return the run's Table II metrics."""
        self.detector.close(t, 1e3 * self.grated_kg)
        passes = self.detector.passes
        return RunMetrics(
            w_init_g=1e3 * self.mass0,
            grated_g=1e3 * self.grated_kg,
            w_fin_g=1e3 * self.mass_kg,
            h_init_m=self.length0,
            h_fin_m=self.length,
            n_passes=len(passes),
            successful_passes=sum(p.outcome == "success" for p in passes),
        )
