"""Eq. 9 (relative stiffness) and eq. 10 (workspace GMM and its threshold) on synthetic data with known truth,
and the lfdpipe.grasp/1 spec: round trip, and an invalid spec refused with one line."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from lfdpipe.errors import InputError
from lfdpipe.hand.grasp.learn import displacements, fit_workspace, relative_stiffness, sensed_reference
from lfdpipe.hand.grasp.spec import (
    GraspSpec,
    ObjectGrasp,
    load_grasp_spec,
    spec_from_document,
    write_grasp_spec,
)
from lfdpipe.hand.records import HandDemo


def _spd(rng: np.random.Generator, n: int, cond: float) -> np.ndarray:
    q = Rotation.random(random_state=rng).as_matrix() if n == 3 else np.linalg.qr(rng.normal(size=(n, n)))[0]
    return q @ np.diag(np.exp(rng.uniform(0.0, np.log(cond), n))) @ q.T


def _exact_samples(rng: np.random.Generator, cov: np.ndarray, n: int = 400) -> np.ndarray:
    """Samples whose second moment (about 0) is exactly ``cov``."""
    z = rng.normal(size=(n, cov.shape[0]))
    z = z @ np.linalg.inv(np.linalg.cholesky(z.T @ z / n)).T
    return z @ np.linalg.cholesky(cov).T


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), cond=st.floats(1.5, 20.0), base=st.floats(50.0, 800.0),
       radius=st.floats(0.01, 0.05), scale=st.floats(1e-8, 1e-4))
def test_eq9_recovers_a_known_spd_stiffness_up_to_alpha(seed, cond, base, radius, scale):
    """Displacements with covariance c K⁻¹ (a broadband perturbation of a damped spring): K = α Σ⁻¹ gives K's
    blocks back, each normalised to its documented mean eigenvalue, with K's principal directions."""
    rng = np.random.default_rng(seed)
    k6 = np.zeros((6, 6))
    k6[:3, :3] = _spd(rng, 3, cond)
    k6[3:, 3:] = _spd(rng, 3, cond)
    coupling = 0.1 * rng.normal(size=(3, 3))
    k6[:3, 3:], k6[3:, :3] = coupling, coupling.T
    k6 = k6 + 0.5 * np.eye(6)  # SPD whatever the coupling
    x = _exact_samples(rng, scale * np.linalg.inv(k6))
    s = relative_stiffness(x, base, radius)
    kt, kr = np.asarray(s.K_trans), np.asarray(s.K_rot)
    assert np.trace(kt) / 3 == pytest.approx(base, rel=1e-9)
    assert np.trace(kr) / 3 == pytest.approx(base * radius**2, rel=1e-9)
    assert np.allclose(kt / np.trace(kt), k6[:3, :3] / np.trace(k6[:3, :3]), atol=1e-7)
    assert np.allclose(kr / np.trace(kr), k6[3:, 3:] / np.trace(k6[3:, 3:]), atol=1e-7)
    assert np.allclose(s.k_trans, np.diag(kt)) and np.allclose(s.k_rot, np.diag(kr))
    vals, vecs = np.linalg.eigh(k6[:3, :3])
    gaps = np.diff(vals) / vals.max()
    if gaps.min() > 1e-3:  # distinct eigenvalues: the directions are defined
        for j in range(3):
            assert abs(np.dot(s.directions_trans[j], vecs[:, j])) == pytest.approx(1.0, abs=1e-6)
    assert np.all(np.diff(s.principal_trans) >= 0)


def test_eq9_the_soft_axis_of_a_diagonal_stiffness_moves_most():
    rng = np.random.default_rng(0)
    k = np.diag([100.0, 400.0, 250.0, 0.1, 0.4, 0.2])
    x = rng.multivariate_normal(np.zeros(6), 1e-4 * np.linalg.inv(k), size=20000)
    s = relative_stiffness(x, 250.0, 0.03)
    assert np.allclose(np.asarray(s.k_trans) / np.mean(s.k_trans), [0.4, 1.6, 1.0], atol=0.05)
    assert np.allclose(np.asarray(s.k_rot) / np.mean(s.k_rot), [3 / 7, 12 / 7, 6 / 7], atol=0.05)
    with pytest.raises(ValueError, match=r"shape \(N >= 7, 6\)"):
        relative_stiffness(x[:3], 250.0, 0.03)


def _demo(object_pos, object_quat, points, rate=240.0) -> HandDemo:
    n = object_pos.shape[0]
    pts = np.broadcast_to(points, (n, 3, 3)).copy()
    return HandDemo(demo_id="glass-perturb-000", object_name="glass", t=np.arange(n) / rate, object_pos=object_pos,
                    object_quat=object_quat, tip_point=pts, tip_normal=np.zeros((n, 3, 3)), tip_force=np.zeros((n, 3, 3)),
                    tip_contact=np.ones((n, 3), dtype=bool), joint_pos=np.zeros((n, 0)), joint_vel=np.zeros((n, 0)),
                    joint_effort=np.zeros((n, 0)), finger_names=("thumb", "index", "middle"), joint_names=(),
                    rate_hz=rate)


def test_displacements_track_the_object_point_at_the_reference_not_the_object_origin():
    """An object turning about the virtual frame's origin has rotation and no translation, on the reference
    axes; the object frame's own origin (2 cm away) would have shown a translation."""
    points = np.array([[0.03, 0.0, -0.13], [-0.015, 0.026, -0.13], [-0.015, -0.026, -0.13]])
    p_r = points.mean(axis=0)
    n_rest, n = 60, 200
    angles = np.concatenate([np.zeros(n_rest), np.linspace(0.0, 0.2, n - n_rest)])
    rot = Rotation.from_rotvec(np.outer(angles, [1.0, 0.0, 0.0]))
    obj0 = p_r + np.array([0.0, 0.0, 0.02])
    pos = p_r + rot.apply(obj0 - p_r)
    demo = _demo(pos, rot.as_quat(scalar_first=True), points)
    ref = sensed_reference(demo)
    x = displacements(demo, ref)
    assert x.shape == (n - ref.rest, 6)
    assert np.abs(x[:, :3]).max() < 1e-12
    axis_ref = ref.rotation.T @ np.array([1.0, 0.0, 0.0])
    assert np.allclose(x[-1, 3:], 0.2 * axis_ref)


def test_the_workspace_threshold_covers_the_documented_share():
    rng = np.random.default_rng(1)
    a = rng.normal([0, 0, 0, 0, 0, 0], [3, 2, 2, 5, 5, 5], size=(1500, 6))
    b = rng.normal([25, 0, 0, 20, 0, 0], [2, 2, 3, 5, 5, 5], size=(1500, 6))
    x = np.concatenate([a, b])
    ws = fit_workspace(x, max_components=4, coverage=0.9545, seed=0)
    assert ws.n_components == 2 and len(ws.bic) == 4 and np.argmin(ws.bic) == 1
    g = ws.model()
    inside = g.score_samples(x) >= ws.log_threshold
    assert inside.mean() == pytest.approx(0.9545, abs=1.0 / x.shape[0])
    # the blobs' centres are inside; a pose between or beyond them is outside
    assert (g.score_samples(np.array([[0, 0, 0, 0, 0, 0], [25, 0, 0, 20, 0, 0]])) > ws.log_threshold).all()
    assert (g.score_samples(np.array([[12, 0, 0, 10, 0, 0], [0, 15, 0, 0, 0, 0], [0, 0, 0, 0, 0, 40]]))
            < ws.log_threshold).all()
    assert np.isclose(sum(ws.weights), 1.0)


def _spec() -> GraspSpec:
    rng = np.random.default_rng(2)
    k = np.diag([150.0, 450.0, 300.0, 0.2, 0.6, 0.3])
    s = relative_stiffness(rng.multivariate_normal(np.zeros(6), 1e-5 * np.linalg.inv(k), 5000), 300.0, 0.037)
    ws = fit_workspace(rng.normal(size=(600, 6)) * [5, 5, 5, 8, 8, 8], 2, 0.9545)
    return GraspSpec(objects=[ObjectGrasp("glass", s, ws, ["glass-perturb-000"], ["glass-sweep-000"])],
                     provenance={"lfdpipe_version": "test"})


def test_the_spec_round_trips_and_an_invalid_one_is_refused_with_one_line(tmp_path):
    spec = _spec()
    path = write_grasp_spec(tmp_path / "grasp.json", spec)
    back = load_grasp_spec(path)
    assert back == spec
    assert back.object("glass").stiffness.k_trans == spec.objects[0].stiffness.k_trans
    doc = json.loads(path.read_text())
    assert doc["schema"] == "lfdpipe.grasp/1"

    def refused(edit, message):
        bad = json.loads(path.read_text())
        edit(bad)
        with pytest.raises(InputError, match=message) as err:
            spec_from_document(bad, tmp_path / "bad.json")
        assert "\n" not in str(err.value) and "bad.json" in str(err.value)

    refused(lambda d: d.update(schema="lfdpipe.grasp/0"), r"\$\.schema: 'lfdpipe.grasp/1' was expected")
    refused(lambda d: d["objects"][0]["stiffness"]["k_trans"].__setitem__(1, -5.0),
            r"\$\.objects\[0\]\.stiffness\.k_trans\[1\]: -5.0 is less than or equal to the minimum of 0")
    refused(lambda d: d["objects"][0]["stiffness"].pop("K_rot"), r"'K_rot' is a required property")
    refused(lambda d: d["objects"][0]["stiffness"]["K_trans"].__setitem__(0, [1.0, 2.0, 0.0]),
            r"\$\.objects\[0\]\.stiffness\.K_trans: expected a symmetric positive-definite matrix")
    refused(lambda d: d["objects"][0]["workspace"]["weights"].__setitem__(0, 0.9),
            r"workspace\.weights: expected weights summing to 1")
    refused(lambda d: d["objects"][0].update(object="mug"), r"\$\.objects\[0\]\.object: 'mug' is not one of")
    with pytest.raises(InputError, match=r"missing.json: file not found"):
        load_grasp_spec(tmp_path / "missing.json")


def test_the_learning_needs_no_simulator():
    """eq. 9–10 from recorded contacts: the virtual frame (eq. 7–8) is pure numpy (lfdpipe.hand.frame), so the
    learning imports no MuJoCo; the controller uses the same function."""
    import subprocess
    import sys

    code = ("import sys, numpy as np\n"
            "from lfdpipe.hand.grasp.learn import relative_stiffness, sensed_reference\n"
            "from lfdpipe.hand.frame import virtual_frame\n"
            "o, r = virtual_frame(np.array([[0, 0, 0], [0.02, 0.03, 0], [0.04, 0, 0.0]]))\n"
            "assert np.allclose(r[:, 0], [1, 0, 0]) and np.allclose(r[:, 2], [0, 0, -1])\n"
            "assert 'mujoco' not in sys.modules, 'mujoco imported'\n")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    from lfdpipe.hand.frame import virtual_frame
    from lfdpipe.sim.hand import controller

    assert controller.virtual_frame is virtual_frame


def test_recovery_skips_a_demo_whose_id_names_no_kind(tmp_path):
    """evaluate grasp's recovery takes only ``<object>-perturb-<k>`` demos; an id without the pattern is skipped
    (it raised an IndexError), not read."""
    from types import SimpleNamespace

    from lfdpipe.hand.grasp.evaluate import recovery
    from lfdpipe.hand.grasp.learn import demo_kind

    demos = [SimpleNamespace(demo_id=i, object_name="glass") for i in ("glass", "glass-sweep-000", "x-y")]
    assert [demo_kind(d) for d in demos] == ["", "sweep", ""]
    assert demo_kind(SimpleNamespace(demo_id="cup-perturb-003")) == "perturb"
    assert recovery(demos, tmp_path, ("glass",), None) == []
