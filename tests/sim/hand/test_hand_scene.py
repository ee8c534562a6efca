"""The hand world's model: it compiles with the documented numbers for every object; the fingertip reading."""

import math

import mujoco
import numpy as np
import pytest

from lfdpipe.sim.hand.objects import GRASPS, MASSES, OBJECTS
from lfdpipe.sim.hand.scene import (
    FINGER_HEADINGS_DEG,
    FINGERS,
    GRASP_CENTRE,
    JOINT_LIMITS,
    LINK_LENGTHS,
    PAD_RADIUS,
    PALM_RADIUS,
    TIMESTEP,
    TORQUE_LIMIT,
    build_hand_model,
    hand_index,
    read_fingertips,
)
from lfdpipe.sim.hand.world import HandWorld
from lfdpipe.sim.world import SimulationError


@pytest.mark.parametrize("name", OBJECTS)
def test_the_model_compiles_with_the_documented_limits(name):
    m = build_hand_model(name)
    idx = hand_index(m)
    n_obj = 7 if name != "bulb" else 1
    assert (m.nq, m.nu) == (16 + n_obj, 16)
    assert m.opt.timestep == pytest.approx(TIMESTEP)
    assert m.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
    for k, f in enumerate(FINGERS):
        for j in range(4):
            jid = m.joint(f"{f}_j{j}").id
            assert bool(m.jnt_limited[jid])
            np.testing.assert_allclose(m.jnt_range[jid], JOINT_LIMITS[j])
            a = m.actuator(f"{f}_a{j}")
            assert int(a.trnid[0]) == jid
            np.testing.assert_allclose(m.actuator_ctrlrange[a.id], (-TORQUE_LIMIT, TORQUE_LIMIT))
        # link lengths: the bodies' offsets along the finger
        for body, length in zip(("prox", "mid", "dist"), LINK_LENGTHS[:3]):
            np.testing.assert_allclose(m.body(f"{f}_{body}").pos, (0, 0, length), atol=1e-12)
        np.testing.assert_allclose(m.site(f"{f}_tip").pos, (0, 0, LINK_LENGTHS[3]), atol=1e-12)
        assert m.geom_size[idx.pad_geom[k], 0] == pytest.approx(PAD_RADIUS)
        base = m.body(f"{f}_base").pos
        a = math.radians(FINGER_HEADINGS_DEG[k])
        np.testing.assert_allclose(base[:2], (PALM_RADIUS * math.cos(a), PALM_RADIUS * math.sin(a)), atol=1e-6)
    assert m.body_subtreemass[idx.object_body] == pytest.approx(MASSES[name])
    # the straight finger's pad centre is sum(LINK_LENGTHS) below its base
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    np.testing.assert_allclose(d.site_xpos[idx.tip_site[0]][2], -0.01 - sum(LINK_LENGTHS), atol=1e-9)


@pytest.mark.parametrize("name", OBJECTS)
def test_the_world_places_the_pads_just_off_the_grasp_points(name):
    w = HandWorld(name)
    assert w.ik_error < 1e-4
    pos, rot = w.object_pose()
    g = GRASPS[name]
    np.testing.assert_allclose(pos + rot @ g.points.mean(axis=0), np.asarray(GRASP_CENTRE) + [0, 0, 0.03 * (name == "screwdriver_side")],
                               atol=1e-9)
    c = read_fingertips(w.model, w.data, w.index)
    assert not c.in_contact.any()  # 2 mm gap
    assert w._every == 4  # 240 Hz of 960 Hz steps


def test_a_mujoco_warning_raises():
    w = HandWorld("glass")
    w.data.qvel[0] = np.nan  # mjWARN_BADQVEL
    with pytest.raises(SimulationError, match="warning"):
        w.step(lambda world: np.zeros(16))
