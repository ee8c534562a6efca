"""Passive-arm coupling (lfdpipe.models.coupling): known force couplings recovered by GMR, K by BIC, JSON, seeds."""

import json

import numpy as np
import pytest

from lfdpipe.config import CriteriaConfig
from lfdpipe.criteria import compute_criteria
from lfdpipe.models.coupling import (PassiveCoupling, bic, coupling_samples, fit_coupling, fit_mixture,
                                     passive_stiffness)
from lfdpipe.models.gmr import fit_gmm
from lfdpipe.records import Demo, DemoSet, ObjectTrack

A = np.array([[0.8, 0.1, 0.0], [0.0, 0.9, 0.05], [0.1, 0.0, 1.2]])
B = np.array([0.5, -1.0, 2.0])
NOISE_N = 0.2


def linear_case(rng, n):
    fa = rng.normal(0.0, 5.0, (n, 3))
    fp = -fa @ A.T + B + rng.normal(0.0, NOISE_N, (n, 3))
    kp = 0.3 + 0.02 * fa + rng.normal(0.0, 0.01, (n, 3))
    return fa, fp, kp


def piecewise(fa):
    """A switch on the sign of F_A,z: F_P = −0.5 F_A below, −1.5 F_A + (0, 0, 3) above (continuous at z = 0 only in z)."""
    return np.where(fa[:, 2:3] < 0, -0.5 * fa, -1.5 * fa + np.array([0.0, 0.0, 3.0]))


@pytest.fixture(scope="module")
def linear_model():
    fa, fp, kp = linear_case(np.random.default_rng(0), 1200)
    return fit_coupling(fa, fp, kp, "bowl", random_state=0)


def test_linear_force_coupling_is_reproduced_on_held_out_forces(linear_model):
    held_out = np.random.default_rng(1).normal(0.0, 5.0, (500, 3))
    truth = -held_out @ A.T + B
    pred, cov = linear_model.predict_force(held_out, return_covariance=True)
    assert pred.shape == (500, 3) and cov.shape == (500, 3, 3)
    assert np.sqrt(((pred - truth) ** 2).mean()) < 0.05        # N; the noise itself is 0.2 N
    assert linear_model.force.n_components == 1                 # BIC prefers the one linear component
    # the conditional covariance is the noise's (0.2 N)², not the spread of F_P
    np.testing.assert_allclose(np.diagonal(cov, axis1=1, axis2=2).mean(axis=0), NOISE_N ** 2, rtol=0.25)
    k = linear_model.predict_stiffness(held_out)
    assert k.shape == (500, 3) and np.abs(k - (0.3 + 0.02 * held_out)).max() < 0.01


def test_piecewise_coupling_needs_more_than_one_component():
    rng = np.random.default_rng(2)
    fa = rng.uniform(-10.0, 10.0, (1500, 3))
    fp = piecewise(fa) + rng.normal(0.0, NOISE_N, fa.shape)
    model = fit_coupling(fa, fp, np.zeros_like(fa) + rng.normal(0, 0.01, fa.shape), "bowl", random_state=0)
    assert model.force.n_components > 1
    assert min(model.force.bic, key=model.force.bic.get) == model.force.n_components
    held_out = rng.uniform(-10.0, 10.0, (600, 3))
    truth = piecewise(held_out)
    err = model.predict_force(held_out) - truth
    one = fit_gmm(np.hstack([fa, fp]), 1, random_state=0)
    from lfdpipe.models.gmr import gmr
    err_linear = gmr(held_out, *one, [0, 1, 2], [3, 4, 5]) - truth
    rmse, rmse_linear = np.sqrt((err ** 2).mean()), np.sqrt((err_linear ** 2).mean())
    assert rmse < 0.8 and rmse < 0.35 * rmse_linear             # N (linear: ≈ 2.4 N)
    away = np.abs(held_out[:, 2]) > 2.0                          # away from the switch
    assert np.sqrt((err[away] ** 2).mean()) < 0.4


def test_json_round_trip_is_exact(linear_model):
    text = json.dumps(linear_model.to_dict(), allow_nan=False)
    back = PassiveCoupling.from_dict(json.loads(text))
    assert back.frame == "bowl"
    for a, b in ((linear_model.force, back.force), (linear_model.stiffness, back.stiffness)):
        assert (a.inputs, a.outputs) == (b.inputs, b.outputs) and dict(a.bic) == dict(b.bic)
        for name in ("priors", "means", "covariances"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    q = np.random.default_rng(3).normal(0, 5, (50, 3))
    np.testing.assert_array_equal(back.predict_force(q), linear_model.predict_force(q))
    assert json.dumps(back.to_dict(), allow_nan=False) == text
    with pytest.raises(ValueError, match="schema"):
        PassiveCoupling.from_dict({**linear_model.to_dict(), "schema": "other/1"})


def test_seeded_fit_is_reproducible():
    rng = np.random.default_rng(4)
    fa = rng.uniform(-10.0, 10.0, (800, 3))
    fp = piecewise(fa) + rng.normal(0.0, NOISE_N, fa.shape)
    kp = rng.normal(0, 0.01, fa.shape)
    a = fit_coupling(fa, fp, kp, "bowl", random_state=7)
    b = fit_coupling(fa, fp, kp, "bowl", random_state=7)
    assert json.dumps(a.to_dict()) == json.dumps(b.to_dict())


def test_samples_beyond_max_samples_are_strided():
    rng = np.random.default_rng(6)
    fa, fp, _ = linear_case(rng, 3000)
    mix = fit_mixture(fa, fp, ["a", "b", "c"], ["d", "e", "f"], max_components=2, max_samples=40)
    assert set(mix.bic) == {1}                                  # 40 samples of D = 6: one component
    strided = fit_mixture(fa[::75], fp[::75], ["a", "b", "c"], ["d", "e", "f"], max_components=2)
    np.testing.assert_array_equal(mix.means, strided.means)


def test_k_is_capped_by_the_samples_and_bic_matches_its_formula():
    rng = np.random.default_rng(5)
    fa, fp, _ = linear_case(rng, 60)                            # 60 samples, D = 6: at most 2 components
    mix = fit_mixture(fa, fp, ["a", "b", "c"], ["d", "e", "f"], max_components=6)
    assert set(mix.bic) == {1, 2}
    J = np.hstack([fa, fp])
    from scipy.stats import multivariate_normal
    ll = np.log(sum(p * multivariate_normal(m, c).pdf(J) for p, m, c in zip(mix.priors, mix.means, mix.covariances))).sum()
    K = mix.n_components
    assert bic(J, mix.priors, mix.means, mix.covariances) == pytest.approx(-2 * ll + (K - 1 + 6 * K + 21 * K) * np.log(60))
    with pytest.raises(ValueError, match="too few"):
        fit_mixture(fa[:10], fp[:10], ["a", "b", "c"], ["d", "e", "f"])
    with pytest.raises(ValueError, match="expected shape"):
        fit_coupling(fa, fp[:, :2], fp, "bowl")


def two_arm_demos(n=5, T=300, rate=100.0, seed=0):
    """Active arm stirs (a circling force in the bowl frame); the passive arm holds the bowl against it."""
    rng = np.random.default_rng(seed)
    t = np.arange(T) / rate
    q = np.tile([1.0, 0.0, 0.0, 0.0], (T, 1))
    active, passive = [], []
    for i in range(n):
        bowl = np.tile(rng.normal(0, 0.2, 3), (T, 1))
        fa = np.column_stack([4 * np.cos(2 * np.pi * t), 4 * np.sin(2 * np.pi * t), -5 + 0 * t])
        fa += rng.normal(0, 0.05, fa.shape)
        sensed_p = -fa @ A.T + B + rng.normal(0, 0.05, fa.shape)
        pos_a = bowl + 0.05 * np.column_stack([np.cos(2 * np.pi * t), np.sin(2 * np.pi * t), 0 * t])
        pos_p = bowl + np.array([0.2, 0.0, 0.0]) + rng.normal(0, 1e-4, (T, 3))
        objects = {"bowl": ObjectTrack(pos=bowl, quat=q)}
        active.append(Demo(demo_id=f"d{i}", t=t, ee_pos=pos_a, ee_quat=q, ee_force=fa, ee_torque=None, objects=objects))
        passive.append(Demo(demo_id=f"d{i}", t=t, ee_pos=pos_p, ee_quat=q, ee_force=sensed_p, ee_torque=None,
                            objects=objects))
    return DemoSet(tuple(active)), DemoSet(tuple(passive))


def test_samples_from_two_arms_demos_give_the_applied_passive_force():
    active, passive = two_arm_demos()
    crit_p = compute_criteria(passive, CriteriaConfig(variables=("position", "force")))
    fa, fp, kp = coupling_samples(active, passive, crit_p, "bowl", 50, 250)
    assert fa.shape == fp.shape == kp.shape == (5 * 200, 3)
    lam = passive_stiffness(crit_p, "bowl", 50, 250)
    np.testing.assert_array_equal(kp[:200], lam)
    np.testing.assert_array_equal(kp[200:400], lam)
    f = crit_p.frames.index("bowl")
    np.testing.assert_allclose(lam[:, 2], crit_p.criterion[f, 0, 2, 50:250] - crit_p.criterion[f, 1, 2, 50:250])
    model = fit_coupling(fa, fp, kp, "bowl")
    q = np.column_stack([4 * np.cos([0.3, 1.1]), 4 * np.sin([0.3, 1.1]), [-5.0, -5.0]])
    np.testing.assert_allclose(model.predict_force(q), q @ A.T - B, atol=0.15)   # applied = − sensed
