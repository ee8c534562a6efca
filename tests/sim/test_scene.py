"""The MuJoCo grating world: compilation, kinematics, frames, contacts.

All fast: about 2-3 s in total on the 2-core machine.
"""

from __future__ import annotations

import importlib.resources
import itertools
import math
import subprocess
import sys

import mujoco
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from lfdpipe.sim import (
    Scenario,
    ScenarioError,
    build_model,
    contact_normal_force,
    make_data,
    set_mocap_pose,
    site_jacobian,
    site_pose,
    solve_ik,
    warning_counts,
)
from lfdpipe.sim import scene as sc

G = 9.81


# ----------------------------------------------------------------- helpers --

def _mat(quat: np.ndarray) -> np.ndarray:
    return Rotation.from_quat(quat, scalar_first=True).as_matrix()


def _grater_axes(model, data):
    pos, quat = site_pose(model, data, "grater_frame")
    rot = _mat(quat)
    return pos, rot[:, 0], rot[:, 2]


def _can_collide(model, g1: int, g2: int) -> bool:
    ct, ca = model.geom_contype, model.geom_conaffinity
    return bool((ct[g1] & ca[g2]) or (ct[g2] & ca[g1]))


def _geoms_of_body_subtree(model, root: str) -> list[int]:
    root_id = model.body(root).id
    bodies = [b for b in range(model.nbody)
              if b == root_id or _is_descendant(model, b, root_id)]
    return [g for g in range(model.ngeom) if model.geom_bodyid[g] in bodies]


def _is_descendant(model, body: int, ancestor: int) -> bool:
    while body != 0:
        body = model.body_parentid[body]
        if body == ancestor:
            return True
    return False


def _press(model, data, *, target=10.0, duration=1.0, force_loop=True, gap=0.005,
           along=0.0):
    """Gravity-compensated Cartesian impedance + normal force control.

    Tangent plane: 1500 N/m, 60 N s/m towards the blade point ``along`` metres
    from the grater_frame origin along the cutting direction; normal: feed-
    forward ``target`` N into the surface plus (``force_loop``) PI on the
    mj_contactForce error (0.5, 20/s, integral clamped to +-5 N, active only in
    contact), and 60 N s/m normal damping; tool axis held along the inward
    normal (60 N m/rad, 3 N m s/rad).  Starts ``gap`` m above the surface.

    Returns the normal forces (N) and blade-contact counts of every step.
    """
    pos, x_cut, normal = _grater_axes(model, data)
    point = pos + along * x_cut
    ik = solve_ik(model, "vegetable_tip", point + gap * normal, target_axis=-normal)
    assert ik.converged, ik
    data.qpos[:] = ik.qpos
    data.qvel[:] = 0.0
    mujoco.mj_forward(model, data)
    lim = np.asarray(sc.TORQUE_LIMITS)
    tip = model.site("vegetable_tip").id
    dt = model.opt.timestep
    integral = 0.0
    forces, counts = [], []
    for _ in range(int(round(duration / dt))):
        mujoco.mj_step1(model, data)
        jac = site_jacobian(model, data, "vegetable_tip")
        vel, omega = jac[:3] @ data.qvel, jac[3:] @ data.qvel
        err = point - data.site_xpos[tip]
        err_t = err - (err @ normal) * normal
        v_n = vel @ normal
        f_meas, n_con = contact_normal_force(model, data, "vegetable", "grater_blade")
        f_n = target
        if force_loop and n_con:
            integral = float(np.clip(integral + 20.0 * (target - f_meas) * dt, -5.0, 5.0))
            f_n += 0.5 * (target - f_meas) + integral
        force = 1500.0 * err_t - 60.0 * (vel - v_n * normal) - (f_n + 60.0 * v_n) * normal
        z_tool = data.site_xmat[tip].reshape(3, 3)[:, 2]
        torque = 60.0 * np.cross(z_tool, -normal) - 3.0 * omega
        tau = jac.T @ np.concatenate([force, torque]) + data.qfrc_bias
        data.ctrl[:] = np.clip(tau, -lim, lim)
        mujoco.mj_step2(model, data)
        f, n = contact_normal_force(model, data, "vegetable", "grater_blade")
        forces.append(f)
        counts.append(n)
    return np.asarray(forces), np.asarray(counts)


@pytest.fixture(scope="module")
def default_model():
    return build_model(Scenario())


# ------------------------------------------------------------- compilation --

def test_scene_files_compile_standalone():
    with importlib.resources.as_file(sc.scene_path()) as scene:
        robot = scene.parent / "robot.xml"
        m_robot = mujoco.MjModel.from_xml_path(str(robot))
        m_scene = mujoco.MjModel.from_xml_path(str(scene))
    assert (m_robot.nq, m_robot.nv, m_robot.nu) == (7, 7, 7)
    assert (m_scene.nq, m_scene.nv, m_scene.nu, m_scene.nmocap) == (7, 7, 7, 2)
    for obj, names in {
        mujoco.mjtObj.mjOBJ_SITE: ["ee", "ft_sensor", "vegetable_tip", "grater_frame",
                                   "bowl_frame"],
        mujoco.mjtObj.mjOBJ_GEOM: ["vegetable", "grater_blade", "grater_board", "table"],
        mujoco.mjtObj.mjOBJ_BODY: ["flange", "tool", "vegetable", "grater", "bowl"],
        mujoco.mjtObj.mjOBJ_SENSOR: ["wrist_force", "wrist_torque"],
        mujoco.mjtObj.mjOBJ_KEY: ["home"],
    }.items():
        for name in names:
            assert mujoco.mj_name2id(m_scene, obj, name) >= 0, name
    assert m_scene.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
    assert m_scene.opt.timestep == pytest.approx(0.001)
    # mesh-free, capsules/cylinders on the arm
    assert m_scene.nmesh == 0
    for g in _geoms_of_body_subtree(m_scene, "link0"):
        if m_scene.geom(g).name != "vegetable":
            assert int(m_scene.geom_type[g]) in (int(mujoco.mjtGeom.mjGEOM_CAPSULE),
                                                 int(mujoco.mjtGeom.mjGEOM_CYLINDER))


def test_xml_matches_python_constants(default_model):
    m = default_model
    for name, limit, torque in zip(sc.ARM_JOINTS, sc.JOINT_LIMITS, sc.TORQUE_LIMITS):
        jnt = m.joint(name)
        np.testing.assert_allclose(jnt.range, [-limit, limit], atol=1e-6)
        assert m.dof_damping[jnt.dofadr[0]] > 0 and m.dof_armature[jnt.dofadr[0]] > 0
        act = m.actuator("a" + name[1:])
        assert act.trnid[0] == jnt.id
        assert m.actuator_ctrllimited[act.id]
        np.testing.assert_allclose(act.ctrlrange, [-torque, torque])
        assert act.gear[0] == 1.0 and m.actuator_biastype[act.id] == 0  # pure torque
    arm = ["link0", "link1", "link2", "link3", "link4", "link5", "link6", "link7"]
    assert sum(m.body(b).mass[0] for b in arm) == pytest.approx(16.0)
    assert m.body("vegetable").pos[2] == pytest.approx(sc.TOOL_LENGTH)
    # grater geometry: coplanar tops at frame z = 0, x extents, blade region
    x_lo, x_hi = [], []
    for g in ("grater_board", "grater_blade", "grater_board_lower"):
        geom = m.geom(g)
        assert geom.pos[2] + geom.size[2] == pytest.approx(0.0, abs=1e-12)
        assert 2 * geom.size[2] == pytest.approx(sc.GRATER_THICKNESS)
        assert geom.size[1] == pytest.approx(sc.GRATER_HALF_WIDTH)
        x_lo.append(geom.pos[0] - geom.size[0])
        x_hi.append(geom.pos[0] + geom.size[0])
    assert (min(x_lo), max(x_hi)) == pytest.approx(sc.GRATER_X_EXTENT)
    assert m.geom("grater_blade").size[0] == pytest.approx(sc.GRATER_BLADE_HALF_LENGTH)
    assert m.geom("grater_blade").pos[0] == pytest.approx(0.0)
    # bowl
    bottom = m.geom("bowl_bottom")
    assert bottom.size[0] == pytest.approx(sc.BOWL_RADIUS)
    assert bottom.pos[2] - bottom.size[1] == pytest.approx(-sc.BOWL_DEPTH)
    # table top and extent
    table = m.geom("table")
    assert table.pos[2] + table.size[2] == pytest.approx(sc.TABLE_TOP_Z)
    assert (table.pos[0] - table.size[0], table.pos[0] + table.size[0]) == pytest.approx(
        sc.TABLE_X_RANGE)
    assert (table.pos[1] - table.size[1], table.pos[1] + table.size[1]) == pytest.approx(
        sc.TABLE_Y_RANGE)


def test_importing_lfdpipe_does_not_import_mujoco():
    code = "import sys, lfdpipe; sys.exit('mujoco' in sys.modules)"
    assert subprocess.run([sys.executable, "-c", code]).returncode == 0


# ---------------------------------------------------------------- stepping --

def test_random_torques_with_gravity_compensation_raise_no_warning(default_model):
    m = default_model
    d = make_data(m, Scenario())
    rng = np.random.default_rng(0)
    lim = np.asarray(sc.TORQUE_LIMITS)
    noise = np.zeros(m.nu)
    for step in range(3000):  # 3 s at 1 ms
        if step % 50 == 0:  # piecewise-constant noise, 10 % of the limits
            noise = rng.uniform(-0.1, 0.1, m.nu) * lim
        mujoco.mj_step1(m, d)
        d.ctrl[:] = np.clip(d.qfrc_bias + noise, -lim, lim)
        mujoco.mj_step2(m, d)
    assert warning_counts(d) == {}
    for i in range(7):  # every warning type, not only the named ones
        assert d.warning[i].number == 0, i
    assert np.all(np.isfinite(d.qpos)) and np.all(np.abs(d.qvel) < 50.0)


# -------------------------------------------------------------- kinematics --

def test_forward_kinematics_at_zero_matches_link_lengths(default_model):
    m = default_model
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    d1, d3, d5, d7 = sc.LINK_OFFSETS
    assert sc.FLANGE_HEIGHT_AT_ZERO == pytest.approx(1.1785)
    np.testing.assert_allclose(d.body("link2").xpos, [0, 0, d1], atol=1e-6)  # shoulder
    np.testing.assert_allclose(d.body("link4").xpos, [0, 0, d1 + d3], atol=1e-6)  # elbow
    np.testing.assert_allclose(d.body("link6").xpos, [0, 0, d1 + d3 + d5], atol=1e-6)
    pos, quat = site_pose(m, d, "ee")
    np.testing.assert_allclose(pos, [0, 0, d1 + d3 + d5 + d7], atol=1e-6)
    np.testing.assert_allclose(quat, [1, 0, 0, 0], atol=1e-9)
    tip, _ = site_pose(m, d, "vegetable_tip")
    np.testing.assert_allclose(
        tip, [0, 0, sc.FLANGE_HEIGHT_AT_ZERO + sc.TOOL_LENGTH + Scenario().vegetable_length],
        atol=1e-6)
    # joint axes alternate z / y with the LWR 4+ signs
    axes = [m.joint(j).axis for j in sc.ARM_JOINTS]
    np.testing.assert_allclose(
        axes, [[0, 0, 1], [0, -1, 0], [0, 0, 1], [0, 1, 0], [0, 0, 1], [0, -1, 0], [0, 0, 1]])


def test_planar_forward_kinematics_matches_analytic(default_model):
    """Oracle: with q1 = q3 = q5 = 0 the arm is planar (x-z)."""
    m = default_model
    d = mujoco.MjData(m)
    rng = np.random.default_rng(1)
    d1, d3, d5, d7 = sc.LINK_OFFSETS
    for _ in range(20):
        q2, q4, q6 = rng.uniform(-2.0, 2.0, 3)
        d.qpos[:] = [0, q2, 0, q4, 0, q6, rng.uniform(-2, 2)]
        mujoco.mj_forward(m, d)
        a1, a2, a3 = -q2, -q2 + q4, -q2 + q4 - q6  # pitch about +y
        x = d3 * math.sin(a1) + d5 * math.sin(a2) + d7 * math.sin(a3)
        z = d1 + d3 * math.cos(a1) + d5 * math.cos(a2) + d7 * math.cos(a3)
        pos, quat = site_pose(m, d, "ee")
        np.testing.assert_allclose(pos, [x, 0, z], atol=1e-9)
        np.testing.assert_allclose(_mat(quat)[:, 2], [math.sin(a3), 0, math.cos(a3)],
                                   atol=1e-9)


def test_site_jacobian_matches_finite_differences(default_model):
    m = default_model
    d = make_data(m, Scenario())
    d.qpos[:] += np.random.default_rng(2).uniform(-0.3, 0.3, m.nq)
    mujoco.mj_forward(m, d)
    jac = site_jacobian(m, d, "vegetable_tip")
    assert jac.shape == (6, m.nv)
    p0, q0 = site_pose(m, d, "vegetable_tip")
    eps = 1e-7
    for i in range(m.nv):
        d2 = mujoco.MjData(m)
        d2.qpos[:] = d.qpos
        d2.qpos[i] += eps
        mujoco.mj_forward(m, d2)
        p1, q1 = site_pose(m, d2, "vegetable_tip")
        np.testing.assert_allclose((p1 - p0) / eps, jac[:3, i], atol=1e-5)
        rotvec = (Rotation.from_quat(q1, scalar_first=True)
                  * Rotation.from_quat(q0, scalar_first=True).inv()).as_rotvec()
        np.testing.assert_allclose(rotvec / eps, jac[3:, i], atol=1e-5)


@pytest.mark.parametrize("length", [0.10, 0.15, 0.25, 0.35])
def test_home_points_the_tool_down_above_the_table(length):
    scenario = Scenario(vegetable_length=length, vegetable_radius=0.02)
    m = build_model(scenario)
    d = make_data(m, scenario)
    np.testing.assert_allclose(d.qpos, m.key("home").qpos)
    ee, quat = site_pose(m, d, "ee")
    tool_z = _mat(quat)[:, 2]
    assert math.degrees(math.acos(-tool_z[2])) < 3.0
    tip, _ = site_pose(m, d, "vegetable_tip")
    np.testing.assert_allclose(tip, ee + (sc.TOOL_LENGTH + length) * tool_z, atol=1e-9)
    assert tip[2] - scenario.vegetable_radius > sc.TABLE_TOP_Z + 0.1
    # elbow up: the elbow lies above the shoulder-wrist line (in the arm plane)
    shoulder, elbow, wrist = (d.body(b).xpos[[0, 2]] for b in ("link2", "link4", "link6"))
    u = (wrist - shoulder) / np.linalg.norm(wrist - shoulder)
    assert u[0] * (elbow - shoulder)[1] - u[1] * (elbow - shoulder)[0] > 0.1
    assert d.ncon == 0  # nothing touches at home


@pytest.mark.parametrize(("length", "radius"), [(0.10, 0.01), (0.2, 0.015), (0.35, 0.02)])
def test_vegetable_size_and_mass(length, radius):
    scenario = Scenario(vegetable="cucumber", vegetable_length=length, vegetable_radius=radius)
    m = build_model(scenario)
    geom = m.geom("vegetable")
    assert geom.type[0] == mujoco.mjtGeom.mjGEOM_CAPSULE
    np.testing.assert_allclose(geom.size[:2], [radius, length / 2 - radius])
    np.testing.assert_allclose(geom.pos, [0, 0, length / 2])  # back end at the holder
    np.testing.assert_allclose(m.site("vegetable_tip").pos, [0, 0, length])
    volume = math.pi * radius**2 * (length - 2 * radius) + 4 / 3 * math.pi * radius**3
    assert m.body("vegetable").mass[0] == pytest.approx(sc.DENSITY_VEGETABLE * volume,
                                                        rel=1e-9)


# ------------------------------------------------------------------ frames --

@pytest.mark.parametrize(("yaw", "inclination"), list(itertools.product(
    [math.pi / 2, 0.3, -0.4], [math.radians(a) for a in (30, 45, 60)])))
def test_grater_frame_normal_and_cutting_direction(yaw, inclination):
    pos = (0.40, 0.0, 0.16) if abs(yaw) < 1 else (0.55, -0.1, 0.16)
    scenario = Scenario(grater_position=pos, grater_yaw=yaw, grater_inclination=inclination)
    m = build_model(scenario)
    d = make_data(m, scenario)
    origin, quat = site_pose(m, d, "grater_frame")
    np.testing.assert_allclose(origin, pos, atol=1e-12)
    expected = Rotation.from_euler("ZY", [yaw, inclination])
    assert (Rotation.from_quat(quat, scalar_first=True) * expected.inv()).magnitude() < 1e-9
    rot = _mat(quat)
    x_cut, normal = rot[:, 0], rot[:, 2]
    assert math.acos(normal[2]) == pytest.approx(inclination)  # tilted by the inclination
    assert normal[2] > 0  # out of the surface, upwards
    assert x_cut[2] == pytest.approx(-math.sin(inclination))  # descends
    assert math.atan2(x_cut[1], x_cut[0]) == pytest.approx(yaw)
    # z is the normal of the blade's top face, which contains the origin
    blade = m.geom("grater_blade").id
    np.testing.assert_allclose(d.geom_xmat[blade].reshape(3, 3)[:, 2], normal, atol=1e-12)
    top_centre = d.geom_xpos[blade] + m.geom_size[blade][2] * normal
    np.testing.assert_allclose(top_centre, origin, atol=1e-12)
    # the board above the blade is up-slope (-x), the lower board down-slope (+x)
    upper = d.geom("grater_board").xpos - origin
    lower = d.geom("grater_board_lower").xpos - origin
    assert upper @ x_cut < 0 < lower @ x_cut
    assert d.geom("grater_board").xpos[2] > d.geom("grater_board_lower").xpos[2]


def test_bowl_frame_at_rim_centre_z_up():
    scenario = Scenario(bowl_position=(0.3, 0.35, 0.09), bowl_yaw=0.7)
    m = build_model(scenario)
    d = make_data(m, scenario)
    origin, quat = site_pose(m, d, "bowl_frame")
    np.testing.assert_allclose(origin, scenario.bowl_position, atol=1e-12)
    rot = _mat(quat)
    np.testing.assert_allclose(rot[:, 2], [0, 0, 1], atol=1e-12)
    assert math.atan2(rot[1, 0], rot[0, 0]) == pytest.approx(0.7)
    walls = [g for g in range(m.ngeom) if m.geom(g).name.startswith("bowl_wall_")]
    assert len(walls) == 12
    for g in walls:  # wall tops at the rim height, on the rim circle
        top = d.geom_xpos[g][2] + m.geom_size[g][2]
        assert top == pytest.approx(origin[2], abs=1e-12)
        radial = np.linalg.norm(d.geom_xpos[g][:2] - origin[:2]) + m.geom_size[g][0]
        assert radial == pytest.approx(sc.BOWL_RADIUS, abs=1e-6)


def test_moving_the_grater_at_run_time_equals_recompiling():
    """Mocap moves keep bounding volumes valid (no stale-BV missed contacts)."""
    moved = Scenario(grater_position=(0.45, 0.25, 0.20), grater_yaw=0.2,
                     grater_inclination=math.radians(30))
    m_old = build_model(Scenario())  # compiled with the grater elsewhere
    m_new = build_model(moved)
    d_new = make_data(m_new, moved)
    pos, _, normal = _grater_axes(m_new, d_new)
    ik = solve_ik(m_new, "vegetable_tip", pos - 0.001 * normal, target_axis=-normal)
    assert ik.converged
    results = []
    for m in (m_old, m_new):
        d = make_data(m, moved)  # places the mocap bodies at run time
        d.qpos[:] = ik.qpos
        mujoco.mj_forward(m, d)
        blade = [d.contact[i] for i in range(d.ncon)
                 if {m.geom(d.contact[i].geom1).name, m.geom(d.contact[i].geom2).name}
                 == {"vegetable", "grater_blade"}]
        results.append(sorted(c.dist for c in blade))
    assert results[1] and results[0] == pytest.approx(results[1], abs=1e-12)
    assert results[1][0] == pytest.approx(-0.001, abs=2e-5)
    # and a run-time move back (set_mocap_pose) removes the contact again
    d = make_data(m_old, moved)
    d.qpos[:] = ik.qpos
    set_mocap_pose(m_old, d, "grater", Scenario().grater_position,
                   sc.grater_quat(Scenario().grater_yaw, Scenario().grater_inclination))
    mujoco.mj_forward(m_old, d)
    assert contact_normal_force(m_old, d, "vegetable", "grater_blade") == (0.0, 0)


# ---------------------------------------------------------------- scenario --

def test_scenario_defaults_and_presets():
    s = Scenario()
    assert s.grater_position == (0.55, -0.10, 0.12) and s.q_init is None
    c = Scenario.with_vegetable("cucumber", grater_yaw=math.pi / 2)
    assert (c.vegetable_length, c.vegetable_radius) == sc.VEGETABLE_PRESETS["cucumber"]
    a = Scenario(grater_position=np.array([0.55, -0.1, 0.12]))
    assert isinstance(a.grater_position, tuple) and a == s
    with pytest.raises(AttributeError):
        s.grater_yaw = 0.0  # frozen


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"vegetable_length": 0.4}, r"vegetable_length=0\.4 m is outside \[0\.1, 0\.35\]"),
    ({"vegetable_radius": 0.03}, r"vegetable_radius=0\.03 m is outside"),
    ({"vegetable": "potato"}, r"vegetable='potato' is not one of"),
    ({"grater_inclination": math.radians(80)}, r"grater_inclination=1\.396 rad \(80\.0 deg\)"),
    ({"grater_position": (0.55, -0.1)}, r"grater_position must have shape \(3,\)"),
    ({"grater_position": (0.55, -0.1, math.nan)}, r"grater_position must be finite"),
    ({"grater_position": (0.55, -0.1, 0.05)}, r"board reaches z=-0\.0\d+ m, below the table"),
    ({"grater_position": (1.2, 0.0, 0.12)}, r"footprint corner .* is off the table"),
    ({"grater_position": (0.9, 0.0, 0.12), "grater_yaw": 0.0},
     r"wrist centre \(1\.0\d+, .*\) m from the shoulder .* reachable is \[0\.4, 0\.78\]"),
    ({"grater_position": (0.12, 0.1, 0.12)}, r"from the robot base axis"),
    ({"bowl_position": (0.4, -0.4, 0.05)}, r"underside z=-0\.020 m is below the table"),
    ({"bowl_position": (0.4, -0.55, 0.07)}, r"not entirely on the table"),
    ({"bowl_position": (0.55, -0.15, 0.07)}, r"overlaps the grater footprint"),
    ({"bowl_position": (0.4, -0.4, 0.5), "vegetable_length": 0.35},
     r"bowl_position=\(0\.4, -0\.4, 0\.5\) m, vegetable_length=0\.35 m: .* reachable"),
    ({"q_init": (0, 0, 0, 2.2, 0, 0, 0)}, r"q_init\[j4\]=2\.2 rad is outside its joint limit"),
    ({"q_init": (0, 0, 0)}, r"q_init must have shape \(7,\)"),
    ({"grater_yaw": "north"}, r"grater_yaw must be a finite number, got 'north'"),
])
def test_scenario_validation_names_the_value(kwargs, match):
    with pytest.raises(ScenarioError, match=match):
        Scenario(**kwargs)
    with pytest.raises(ValueError):  # also a ValueError (and a ConfigError)
        Scenario(**kwargs)


def test_make_data_uses_q_init():
    q = (0.1, -0.5, 0.2, 1.3, -0.1, -1.2, 0.4)
    scenario = Scenario(q_init=q)
    m = build_model(scenario)
    d = make_data(m, scenario)
    np.testing.assert_allclose(d.qpos, q)
    np.testing.assert_allclose(d.qvel, 0.0)


@pytest.mark.parametrize("vegetable", sorted(sc.VEGETABLE_PRESETS))
def test_default_grater_is_reachable_along_the_whole_blade(vegetable):
    """The reach check of Scenario agrees with IK for the preset vegetables."""
    scenario = Scenario.with_vegetable(vegetable)
    m = build_model(scenario)
    d = make_data(m, scenario)
    pos, x_cut, normal = _grater_axes(m, d)
    for s in (-1.0, 0.0, 1.0):
        ik = solve_ik(m, "vegetable_tip", pos + s * sc.GRATER_BLADE_HALF_LENGTH * x_cut,
                      target_axis=-normal)
        assert ik.converged, (vegetable, s, ik)
        lo, hi = m.jnt_range[:, 0], m.jnt_range[:, 1]
        assert np.all(ik.qpos > lo + 0.05) and np.all(ik.qpos < hi - 0.05), ik.qpos


# ---------------------------------------------------------------- contacts --

def test_collision_filter(default_model):
    m = default_model
    arm = [g for g in _geoms_of_body_subtree(m, "link0") if m.geom(g).name != "vegetable"]
    veg = m.geom("vegetable").id
    env = [m.geom("table").id, m.geom("floor").id]
    objects = [g for g in range(m.ngeom)
               if m.geom_bodyid[g] in (m.body("grater").id, m.body("bowl").id)]
    for a in arm:
        assert not any(_can_collide(m, a, e) for e in env)  # arm-table excluded
        assert not any(_can_collide(m, a, b) for b in arm)  # no self-collision
        assert not _can_collide(m, a, veg)
        assert all(_can_collide(m, a, o) for o in objects)  # arm can hit the objects
    assert all(_can_collide(m, veg, g) for g in env + objects)
    assert not any(_can_collide(m, o, e) for o in objects for e in env)


def test_blade_contact_uses_recipe_a(default_model):
    m = default_model
    d = make_data(m, Scenario())
    pos, _, normal = _grater_axes(m, d)
    ik = solve_ik(m, "vegetable_tip", pos - 0.001 * normal, target_axis=-normal)
    d.qpos[:] = ik.qpos
    mujoco.mj_forward(m, d)
    (c,) = [d.contact[i] for i in range(d.ncon)]
    assert {m.geom(c.geom1).name, m.geom(c.geom2).name} == {"vegetable", "grater_blade"}
    assert c.dim == 3
    np.testing.assert_allclose(c.solref, [0.02, 1.0])
    np.testing.assert_allclose(c.solimp, [0.05, 0.5, 0.01, 0.5, 2.0])
    np.testing.assert_allclose(c.friction[:3], [0.5, 0.5, 0.005])
    np.testing.assert_allclose(c.frame[:3] * np.sign(c.frame[:3] @ normal), normal, atol=1e-9)


@pytest.mark.parametrize("force_loop", [True, False], ids=["pi-force-loop", "feedforward"])
def test_press_on_blade_reaches_10_newton(force_loop):
    scenario = Scenario()
    m = build_model(scenario)
    d = make_data(m, scenario)
    forces, counts = _press(m, d, target=10.0, duration=1.0, force_loop=force_loop)
    late = slice(len(forces) // 2, None)  # the last 0.5 s
    assert np.all(counts[late] > 0), "contact must hold"
    assert forces[late].mean() == pytest.approx(10.0, rel=0.15)
    assert np.all(np.abs(forces[late] - 10.0) < 1.5)
    assert warning_counts(d) == {}
    # wrist sensor = force of the flange on the tool (site frame):
    # -(contact force on the vegetable) - m_tool g, in quasi-statics
    on_veg = np.zeros(3)
    for i in range(d.ncon):
        c = d.contact[i]
        f6 = np.zeros(6)
        mujoco.mj_contactForce(m, d, i, f6)
        f_world = c.frame.reshape(3, 3).T @ f6[:3]  # on geom2
        on_veg += -f_world if m.geom(c.geom1).name == "vegetable" else f_world
    m_tool = m.body("tool").mass[0] + m.body("vegetable").mass[0]
    sensor_world = d.site("ft_sensor").xmat.reshape(3, 3) @ d.sensor("wrist_force").data
    np.testing.assert_allclose(sensor_world, -on_veg - m_tool * np.array([0, 0, -G]),
                               atol=0.2)


@pytest.mark.parametrize(("vegetable", "speed"), [("carrot", 0.15), ("cucumber", 0.05)])
def test_sliding_stroke_keeps_contact(vegetable, speed):
    """A 12 cm stroke over the blade with 10 N: contact on every step."""
    scenario = Scenario.with_vegetable(vegetable)
    m = build_model(scenario)
    d = make_data(m, scenario)
    # settle at the upper blade end, then slide (tangent target moves at `speed`)
    forces, counts = _press(m, d, target=10.0, duration=0.5, along=-0.06)
    assert np.all(counts[-100:] > 0)
    pos, x_cut, normal = _grater_axes(m, d)
    lim = np.asarray(sc.TORQUE_LIMITS)
    tip = m.site("vegetable_tip").id
    dt = m.opt.timestep
    integral, fs, cs = 0.0, [], []
    n_steps = int(round(0.12 / speed / dt))
    for k in range(n_steps):
        point = pos + (-0.06 + 0.12 * (k + 1) / n_steps) * x_cut
        mujoco.mj_step1(m, d)
        jac = site_jacobian(m, d, "vegetable_tip")
        vel, omega = jac[:3] @ d.qvel, jac[3:] @ d.qvel
        err = point - d.site_xpos[tip]
        v_n = vel @ normal
        f_meas, n_con = contact_normal_force(m, d, "vegetable", "grater_blade")
        if n_con:
            integral = float(np.clip(integral + 20.0 * (10.0 - f_meas) * dt, -5.0, 5.0))
        f_n = 10.0 + (0.5 * (10.0 - f_meas) + integral if n_con else 0.0)
        force = (1500.0 * (err - (err @ normal) * normal)
                 - 60.0 * (vel - v_n * normal - speed * x_cut) - (f_n + 60.0 * v_n) * normal)
        z_tool = d.site_xmat[tip].reshape(3, 3)[:, 2]
        torque = 60.0 * np.cross(z_tool, -normal) - 3.0 * omega
        d.ctrl[:] = np.clip(jac.T @ np.concatenate([force, torque]) + d.qfrc_bias, -lim, lim)
        mujoco.mj_step2(m, d)
        f, n = contact_normal_force(m, d, "vegetable", "grater_blade")
        fs.append(f)
        cs.append(n)
    fs = np.asarray(fs)
    assert np.all(np.asarray(cs) > 0)
    assert np.sqrt(np.mean((fs - 10.0) ** 2)) < 1.0  # RMS error < 10 %
    assert warning_counts(d) == {}
