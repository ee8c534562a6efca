"""Objects symmetric about their axis (``[ingest.objects.<name>] symmetry = "axial"``): the placed yaw is
removed at ingest and, the same way, at run time (kind ``axial`` frames of the spec)."""

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from lfdpipe.config import ObjectConfig
from lfdpipe.fsm.runtime import Observation, SkillRunner
from lfdpipe.fsm.spec import FsmSpec
from lfdpipe.ingest.assemble import object_orientation
from lfdpipe.rotations import rotation_from_wxyz, rotation_to_wxyz, twist_about_z, without_initial_twist

GOLDEN_FSM = Path(__file__).resolve().parent / "golden" / "fsm_grating_seed11.json"


def _track(seed: int, n: int = 50) -> np.ndarray:
    """A tilted object turning and wobbling a little over ``n`` samples, (n, 4) wxyz, random from the seed."""
    rng = np.random.default_rng(seed)
    tilt = Rotation.from_rotvec(np.append(rng.normal(0, 0.4, 2), 0.0))
    yaw = rng.uniform(-math.pi, math.pi) + np.cumsum(rng.normal(0, 0.02, n))
    wobble = Rotation.from_rotvec(rng.normal(0, 0.01, (n, 3)))
    return rotation_to_wxyz(wobble * tilt * Rotation.from_rotvec(np.column_stack([0 * yaw, 0 * yaw, yaw])))


seeds = st.integers(0, 2**32 - 1)


@settings(max_examples=60, deadline=None)
@given(seeds, st.floats(-math.pi, math.pi))
def test_the_placed_yaw_about_the_own_axis_does_not_change_the_frame(seed, psi):
    """The same motion with the object placed turned by ψ about its own z gives the same frame (to 1e-9); the
    frame's z axis is the tracked one at every sample; its first sample has no twist; its turning is kept."""
    q = _track(seed)
    placed = rotation_to_wxyz(rotation_from_wxyz(q) * Rotation.from_rotvec([0.0, 0.0, psi]))
    a, b = without_initial_twist(q), without_initial_twist(placed)
    assert np.allclose(rotation_from_wxyz(a).as_matrix(), rotation_from_wxyz(b).as_matrix(), atol=1e-9)
    ez = np.array([0.0, 0.0, 1.0])
    np.testing.assert_allclose(rotation_from_wxyz(a).apply(ez), rotation_from_wxyz(q).apply(ez), atol=1e-9)
    assert abs(twist_about_z(rotation_from_wxyz(a[:1]))[0]) < 1e-9
    turned = twist_about_z(rotation_from_wxyz(a[:1]).inv() * rotation_from_wxyz(a[-1:]))[0]
    assert turned == pytest.approx(twist_about_z(rotation_from_wxyz(q[:1]).inv() * rotation_from_wxyz(q[-1:]))[0],
                                   abs=1e-9)


def test_an_upright_bowl_gets_the_base_heading_at_its_first_sample_and_keeps_turning():
    yaw = np.linspace(1.3, 1.5, 20)               # placed at 1.3 rad, dragged 0.2 rad by the stirring
    q = rotation_to_wxyz(Rotation.from_rotvec(np.column_stack([0 * yaw, 0 * yaw, yaw])))
    out = without_initial_twist(q)
    np.testing.assert_allclose(out[0], [1.0, 0.0, 0.0, 0.0], atol=1e-12)
    assert 2 * math.atan2(out[-1, 3], out[-1, 0]) == pytest.approx(0.2, abs=1e-12)


def test_ingest_applies_the_symmetry_only_where_declared():
    q = _track(3)
    np.testing.assert_array_equal(object_orientation(q, ObjectConfig(name="grater")), q)
    np.testing.assert_allclose(object_orientation(q, ObjectConfig(name="bowl", symmetry="axial")),
                               without_initial_twist(q), atol=0)


def _with_axial(doc: dict, name: str) -> FsmSpec:
    spec = FsmSpec.from_dict(doc)
    frames = [dataclasses.replace(f, kind="axial") if f.name == name else f for f in spec.frames]
    return dataclasses.replace(spec, frames=frames)


def test_the_runtime_removes_the_yaw_the_object_had_at_its_first_command_as_ingest_does():
    """A runner whose frame ``grater`` is ``axial``, fed the tracked (turning) pose, commands exactly what a runner
    whose frame is a plain object commands when fed the ingest's transform of the same track."""
    doc = json.loads(GOLDEN_FSM.read_text())
    axial, plain = _with_axial(doc, "grater"), FsmSpec.from_dict(doc)
    assert [f.kind for f in axial.frames if f.name == "grater"] == ["axial"]
    track = _track(11, n=120)
    untwisted = without_initial_twist(track)
    pos = np.array([0.55, 0.05, 0.02])
    a, b = SkillRunner(axial, dt=0.01), SkillRunner(plain, dt=0.01)
    ee_quat = np.array([0.0, 1.0, 0.0, 0.0])
    for k in range(len(track)):
        ee = pos + np.array([0.0, 0.0, 0.2 - 0.001 * k])
        bowl = (np.array([0.3, -0.2, 0.0]), np.array([1.0, 0.0, 0.0, 0.0]))
        ca = a.command(Observation(ee_pos=ee, ee_quat=ee_quat, objects={"grater": (pos, track[k]), "bowl": bowl}))
        cb = b.command(Observation(ee_pos=ee, ee_quat=ee_quat, objects={"grater": (pos, untwisted[k]), "bowl": bowl}))
        np.testing.assert_allclose(ca.pos, cb.pos, atol=1e-9)
        np.testing.assert_allclose(ca.frame, cb.frame, atol=1e-9)
        np.testing.assert_allclose(ca.quat, cb.quat, atol=1e-9)
    assert set(a.axial_untwist) == {"grater"} and not b.axial_untwist
