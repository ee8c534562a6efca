"""CDS: coupled roll-outs converge, orientation follows position, exchange format, validation."""

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from lfdpipe.errors import LfdpipeError
from lfdpipe.models.cds import CDS
from lfdpipe.models.seds import StabilityError

DT = 0.01                                       # s, demo sample period
X_STAR = np.array([0.4, 0.1, 0.2])              # m, task frame
Q_STAR = Rotation.from_euler("xyz", [10, -20, 30], degrees=True)
GAMMA0 = [0.15, 0.2, 0.25, 0.3]                 # m, start distances of the 4 demos
FIT = {"n_components": 3, "n_components_orientation": 3, "n_components_coupling": 3,
       "max_iter": 300, "subsample": 4, "random_state": 0}


def r_of_gamma(g):
    """Demonstrated coupling: rotation vector (rad) of q*⁻¹ ⊗ q as a function of γ (m), 37°–85° at the starts."""
    g = np.asarray(g, dtype=float)
    return np.column_stack([4 * g, 8 * g ** 2, g - 12 * g ** 3])


def make_demos(duration=4.0):
    """4 curved reaches into X_STAR (γ = γ0 e^{−t}, turning about z by 4γ0(1 − e^{−t}) rad) whose
    orientation is r_of_gamma(γ): orientation is a function of the remaining distance."""
    t = np.arange(0.0, duration, DT)
    dirs = np.array([[1, 0, 0.3], [0, 1, -0.2], [-1, 0.2, 0.1], [0.3, -1, 0.4]])
    xs, qs = [], []
    for d, g0 in zip(dirs, GAMMA0):
        turn = Rotation.from_rotvec(np.outer(4 * g0 * (1 - np.exp(-t)), [0, 0, 1]))
        xs.append(X_STAR + turn.apply(g0 * d / np.linalg.norm(d)) * np.exp(-t)[:, None])
        qs.append((Q_STAR * Rotation.from_rotvec(r_of_gamma(g0 * np.exp(-t)))).as_quat(scalar_first=True))
    return xs, qs


def angle(qa, qb):
    """Angle (rad) between (w, x, y, z) quaternions, shapes (n, 4) or (4,)."""
    return (Rotation.from_quat(qa, scalar_first=True).inv() * Rotation.from_quat(qb, scalar_first=True)).magnitude()


@pytest.fixture(scope="module")
def fitted():
    xs, qs = make_demos()
    return CDS(**FIT).fit(xs, qs, DT), xs, qs


# ------------------------------------------------------------------------ contract

def test_fitted_attributes_defaults_and_fixed_point(fitted):
    model, xs, qs = fitted
    np.testing.assert_allclose(model.attractor_, np.mean([x[-1] for x in xs], axis=0))
    mean_end = Rotation.from_quat(np.array([q[-1] for q in qs]), scalar_first=True).mean()
    assert angle(model.attractor_quat_, mean_end.as_quat(scalar_first=True)) < 1e-9
    assert model.attractor_quat_[0] >= 0 and model.fit_time_ > 0
    assert model.coupling_means_.shape == (3, 4) and model.coupling_covariances_.shape == (3, 4, 4)
    np.testing.assert_array_equal(model.desired_orientation(model.attractor_), 0.0)    # r_d(0) = 0
    xd, rd = model.predict(model.attractor_, model.attractor_quat_)
    assert xd.shape == rd.shape == (3,) and np.abs(xd).max() < 1e-12 and np.abs(rd).max() < 1e-12
    xd, rd = model.predict(xs[0][:5], qs[0][:5])
    assert xd.shape == rd.shape == (5, 3)
    x1, q1 = model.step(xs[0][:5], qs[0][:5], 0.02)
    np.testing.assert_allclose(x1, xs[0][:5] + 0.02 * xd)
    np.testing.assert_allclose(model.to_r(q1), model.to_r(qs[0][:5]) + 0.02 * rd, atol=1e-12)
    report = model.check_stability()
    assert report["position"].ok and report["orientation"].ok and report["coupling_min_eig"] > 0


# ------------------------------------------------------------------------ behaviour

@settings(max_examples=15, deadline=None, derandomize=True)
@given(box=st.tuples(*[st.floats(-1.0, 1.0)] * 3), axis=st.tuples(*[st.floats(-1.0, 1.0)] * 3),
       deg=st.floats(0.0, 100.0))
def test_rollouts_from_random_starts_converge_to_both_attractors(fitted, box, axis, deg):
    model, _, _ = fitted
    axis = np.asarray(axis)
    axis = axis / np.linalg.norm(axis) if np.linalg.norm(axis) > 1e-3 else np.array([1.0, 0, 0])
    x0 = model.attractor_ + 0.35 * np.asarray(box)          # box 1.2 × the data's reach (0.3 m)
    q0 = (Rotation.from_quat(model.attractor_quat_, scalar_first=True)
          * Rotation.from_rotvec(np.radians(deg) * axis)).as_quat(scalar_first=True)
    xs, qs = model.integrate(x0, q0, 0.02, 500)                # 10 s
    assert xs.shape == (501, 3) and qs.shape == (501, 4)
    assert np.linalg.norm(xs[-1] - model.attractor_) < 1e-3
    assert np.degrees(angle(qs[-1], model.attractor_quat_)) < 1.0
    assert np.all(np.einsum("ij,ij->i", qs[1:], qs[:-1]) > 0)   # sign-continuous output


def test_orientation_follows_position_at_matched_distance(fitted):
    """From each demo's start the reproduced orientation at remaining distance γ stays within
    10° (median) of the demo's orientation at that γ. α = 3 (speed of the slave): with α = 1
    the slave lags the coupling by ≈ 11–20°, which the second assertion documents."""
    model, xs, qs = fitted
    fast = CDS.from_dict(model.to_dict()).set_params(alpha=3.0)
    for x, q in zip(xs, qs):
        g_demo = np.linalg.norm(x - model.attractor_, axis=1)          # decreasing
        errs = {}
        for name, m in (("fast", fast), ("default", model)):
            xr, qr = m.integrate(x[0], q[0], DT, 400)
            g_rep = np.linalg.norm(xr - model.attractor_, axis=1)
            keep = g_rep > 0.01
            idx = np.clip(np.searchsorted(-g_demo, -g_rep[keep]), 0, len(g_demo) - 1)
            errs[name] = np.degrees(np.median(angle(qr[keep], q[idx])))
        assert errs["fast"] < 10.0, errs
        assert errs["fast"] < errs["default"] < 30.0, errs


def test_coupling_holds_orientation_while_position_is_held(fitted):
    """x held at the farthest demo start: the orientation goes from q* to q* ⊗ exp(r_d(γ0)), the
    demo's start orientation, not to q*; with the coupling switched off (β = 0) it stays at q*."""
    model, xs, qs = fitted
    x0 = xs[3][0]
    rd0 = model.desired_orientation(x0)[0]
    assert np.degrees(angle(model.from_r(rd0)[0], qs[3][0])) < 8.0          # coupling learned
    uncoupled = CDS.from_dict(model.to_dict()).set_params(beta=0.0)
    for m, target in ((model, rd0), (uncoupled, np.zeros(3))):
        q = model.attractor_quat_.copy()
        for _ in range(600):
            _, q = m.step(x0, q, 0.02)                                    # x0 reset every step
        np.testing.assert_allclose(model.to_r(q)[0], target, atol=np.radians(1.0))
    assert np.degrees(np.linalg.norm(rd0)) > 60.0


# ------------------------------------------------------------------------ exchange

def test_json_round_trip_gives_identical_predictions(fitted):
    model, xs, qs = fitted
    data = model.to_dict()
    assert data["schema"] == "lfdpipe.models.cds/1" and "alpha" not in data["params"]
    again = CDS.from_dict(json.loads(json.dumps(data)))
    for a, b in zip(model.predict(xs[1], qs[1]), again.predict(xs[1], qs[1])):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)
    for a, b in zip(model.integrate(xs[2][0], qs[2][0], 0.02, 50), again.integrate(xs[2][0], qs[2][0], 0.02, 50)):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)


@pytest.mark.parametrize("path, value, match", [
    (("coupling", "means"), lambda v: np.asarray(v)[:, :3].tolist(), r"'coupling\.means' has shape \(3, 3\), expected \(3, 4\)"),
    (("attractor_quat",), lambda v: v[:3], r"'attractor_quat' has shape \(3,\), expected \(4,\)"),
    (("orientation", "A"), lambda v: np.asarray(v)[:, :2].tolist(), r"'orientation'.*'A' has shape"),
    (("coupling",), None, r"'coupling\.priors' is missing"),
])
def test_from_dict_names_the_corrupted_field(fitted, path, value, match):
    data = json.loads(json.dumps(fitted[0].to_dict()))
    node = data
    for key in path[:-1]:
        node = node[key]
    if value is None:
        del node[path[-1]]
    else:
        node[path[-1]] = value(node[path[-1]])
    with pytest.raises(LfdpipeError, match=match):
        CDS.from_dict(data, source="skill.json")


def test_from_dict_refuses_unstable_slave_and_bad_coupling(fitted):
    model = fitted[0]
    data = model.to_dict()
    data["orientation"]["A"] = (-np.asarray(data["orientation"]["A"])).tolist()
    with pytest.raises(StabilityError, match=r"orientation model: .*A_k \+ A_kᵀ"):
        CDS.from_dict(data)
    data = model.to_dict()
    data["coupling"]["covariances"] = (-np.asarray(data["coupling"]["covariances"])).tolist()
    with pytest.raises(StabilityError, match="coupling component 0: covariance not positive definite"):
        CDS.from_dict(data)
    data = model.to_dict()
    data["alpha"] = -1.0
    with pytest.raises(StabilityError, match="alpha=-1.0, must be > 0"):
        CDS.from_dict(data)


# ------------------------------------------------------------------------ fitting

def test_random_state_makes_to_dict_identical():
    xs, qs = make_demos(duration=3.0)
    kw = dict(FIT, max_iter=40, random_state=7)
    assert CDS(**kw).fit(xs, qs, DT).to_dict() == CDS(**kw).fit(xs, qs, DT).to_dict()


def test_invalid_orientations_are_reported(fitted):
    model, xs, qs = fitted
    bad = [q.copy() for q in qs]
    bad[2][10] *= 1.01
    with pytest.raises(ValueError, match=r"demo 2: q must hold finite unit quaternions"):
        CDS(**FIT).fit(xs, bad, DT)
    far = [q.copy() for q in qs]
    far[1][0] = (Q_STAR * Rotation.from_rotvec([0, 0, np.pi - 0.02])).as_quat(scalar_first=True)
    with pytest.raises(ValueError, match=r"demo 1, sample 0: orientation is 3\.122 rad .* within π − 0\.05"):
        CDS(**FIT).fit(xs, far, DT, attractor_quat=Q_STAR.as_quat(scalar_first=True))
    with pytest.raises(ValueError, match="unit quaternions"):
        model.predict(xs[0][:2], 2 * qs[0][:2])
    with pytest.raises(ValueError, match="slave_input='x'"):
        CDS(slave_input="x").fit(xs, qs, DT)


def test_error_slave_input_fits_a_stable_coupled_system(fitted):
    """The alternative slave fit (on r − r_d) is still a stable CDS with the same coupling."""
    _, xs, qs = fitted
    model = CDS(**dict(FIT, max_iter=100, slave_input="error")).fit(xs, qs, DT)
    assert model.check_stability()["orientation"].ok
    assert model.orientation_.predict(np.zeros(3)) == pytest.approx(np.zeros(3), abs=1e-12)


def test_an_orientation_held_constant_gets_the_linear_slave():
    """The tool held at one orientation (rounding noise only): before, the coupling covariances were
    rejected as not positive definite (min eigenvalue −3e-39) and the slave was fitted on noise."""
    rng = np.random.default_rng(0)
    xs, _ = make_demos()
    held = Q_STAR.as_quat(scalar_first=True)
    qs = []
    for x in xs:
        q = np.tile(held, (len(x), 1)) + 1e-13 * rng.normal(size=(len(x), 4))
        qs.append(q / np.linalg.norm(q, axis=1, keepdims=True))
    model = CDS(**FIT).fit(xs, qs, DT)
    assert model.orientation_fallback_.startswith("orientation: linear DS")
    assert len(model.orientation_.priors_) == 1 and model.check_stability()["coupling_min_eig"] > 0
    q0 = (Q_STAR * Rotation.from_rotvec([0.3, 0.0, 0.0])).as_quat(scalar_first=True)
    x1, q1 = model.integrate(xs[0][0], q0, dt=0.02, n_steps=1000)
    assert np.linalg.norm(x1[-1] - X_STAR) < 1e-3
    assert (Rotation.from_quat(q1[-1], scalar_first=True) * Q_STAR.inv()).magnitude() < np.radians(1)
    fitted = CDS(**FIT).fit(*make_demos(), DT)
    assert fitted.orientation_fallback_ is None


def test_the_linear_cds_converges_and_round_trips():
    model = CDS.linear(X_STAR, Q_STAR.as_quat(scalar_first=True), gain=1.5, spread_m=0.05, alpha=3.0)
    x0, q0 = X_STAR + [0.1, -0.1, 0.05], (Q_STAR * Rotation.from_rotvec([0.0, 0.8, 0.0])).as_quat(scalar_first=True)
    xs, qs = model.integrate(x0, q0, dt=0.02, n_steps=500)
    assert np.linalg.norm(xs[-1] - X_STAR) < 1e-4
    assert (Rotation.from_quat(qs[-1], scalar_first=True) * Q_STAR.inv()).magnitude() < 1e-4
    np.testing.assert_allclose(model.desired_orientation(xs[:50]), 0.0, atol=1e-12)   # no coupling
    again = CDS.from_dict(json.loads(json.dumps(model.to_dict())))
    np.testing.assert_allclose(again.predict(x0, q0)[0], model.predict(x0, q0)[0], atol=1e-15)
