"""GMR profiles: a known force field is recovered, the spec form round-trips."""

import numpy as np
import pytest

from lfdpipe.models.profile import GMRProfile


def pressing_field(n=3000, seed=0):
    """Force that grows along a 20 cm stroke (8 → 12 N), plus sensor noise; positions in m."""
    rng = np.random.default_rng(seed)
    x = np.column_stack([rng.uniform(-0.1, 0.1, n), rng.normal(0, 0.005, n), rng.normal(0, 0.002, n)])
    return x, 10.0 + 20.0 * x[:, 0] + rng.normal(0, 0.2, n)


def test_recovers_a_force_that_changes_along_the_stroke():
    x, f = pressing_field()
    model = GMRProfile(n_components=3, random_state=0).fit(x, f)
    q = np.column_stack([np.linspace(-0.09, 0.09, 7), np.zeros(7), np.zeros(7)])
    np.testing.assert_allclose(model.predict(q), 10.0 + 20.0 * q[:, 0], atol=0.3)


def test_several_outputs_and_the_spec_round_trip():
    x, f = pressing_field()
    y = np.column_stack([f, -f, 0.5 * f])
    model = GMRProfile(n_components=2, random_state=1, max_samples=500).fit(x, y)
    gmm = model.to_gmm(["x", "y", "z"], ["a", "b", "c"])
    assert len(gmm["means"][0]) == 6 and len(gmm["priors"]) == 2
    same = GMRProfile.from_gmm(gmm)
    np.testing.assert_array_equal(same.predict(x[:50]), model.predict(x[:50]))
    assert model.predict(x[:5]).shape == (5, 3)
    with pytest.raises(ValueError, match="expected 3 input and 3 output names"):
        model.to_gmm(["x"], ["a"])


def test_deterministic_given_the_seed_and_bounded_by_the_data():
    x, f = pressing_field(n=200)
    a = GMRProfile(n_components=8, random_state=3).fit(x, f)
    b = GMRProfile(n_components=8, random_state=3).fit(x, f)
    np.testing.assert_array_equal(a.means_, b.means_)
    assert a.priors_.size <= 200 // (4 * 4)          # K shrinks when there are few samples per parameter
    with pytest.raises(ValueError, match="X has 200 samples and y 199"):
        GMRProfile().fit(x, f[:-1])


def test_a_position_axis_held_constant_gives_well_conditioned_covariances():
    """z constant up to 1e-13 m (a tool pressed flat): the covariances stay positive definite with a
    bounded spread in metres, and the profile still follows x."""
    rng = np.random.default_rng(0)
    x = np.column_stack([np.linspace(0, 0.2, 400), np.zeros(400), 0.05 + 1e-13 * rng.normal(size=400)])
    y = 5.0 + 20.0 * x[:, 0]
    model = GMRProfile(n_components=3, random_state=0).fit(x, y)
    assert np.linalg.eigvalsh(model.covariances_).min() >= 1e-3 * 1e-8 * (1 - 1e-6)   # reg × (0.1 mm)²
    np.testing.assert_allclose(model.predict(x[::50]), y[::50], atol=0.1)


def test_records_the_number_of_components_it_used_when_fewer_samples_than_requested():
    x, f = pressing_field(n=40)                   # 40 samples of (x, y, z, F): room for 40 // 16 = 2
    model = GMRProfile(n_components=5, random_state=0).fit(x, f)
    assert model.n_components == 5                # the parameter is left as given
    assert model.n_components_ == 2 == len(model.priors_) == model.means_.shape[0]
    same = GMRProfile.from_gmm(model.to_gmm(["x", "y", "z"], ["force"]))
    assert same.n_components_ == 2


def test_records_the_requested_number_of_components_when_the_samples_allow_it():
    x, f = pressing_field(n=500)
    assert GMRProfile(n_components=3, random_state=0).fit(x, f).n_components_ == 3
