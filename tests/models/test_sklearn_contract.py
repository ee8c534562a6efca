"""The scikit-learn estimator contract, for every estimator in :mod:`lfdpipe.models`.

The estimators are enumerated from the package (every public ``BaseEstimator`` subclass
defined in one of its modules), so one added later is checked without editing this file:
``parametrize_with_checks`` runs all of scikit-learn's checks on it with default parameters
(``random_state=0`` where it has one, smaller ones from ``FAST_PARAMS`` to keep it quick).

A check that cannot apply to an estimator is listed in ``EXPECTED_FAILED_CHECKS`` with the
reason (scikit-learn's ``expected_failed_checks``; strict, so a check that starts passing must
be taken off the list). SEDS and CDS do not take scikit-learn's (X, y): SEDS fits velocities of
x's own shape, CDS positions, orientations and a sample period. For them the properties those
checks test (fit returns self and leaves the parameters alone, refits are identical, pickling,
unfitted errors, input validation) are checked below on data of their own form (``DEMOS``).
"""

from __future__ import annotations

import importlib
import inspect
import pickle
import pkgutil

import numpy as np
import pytest
from sklearn.base import BaseEstimator, clone
from sklearn.exceptions import NotFittedError
from sklearn.utils.estimator_checks import parametrize_with_checks

import lfdpipe.models


def model_estimators() -> list[type[BaseEstimator]]:
    """Every public BaseEstimator subclass defined in a module of :mod:`lfdpipe.models`."""
    found: dict[str, type[BaseEstimator]] = {}
    for info in pkgutil.iter_modules(lfdpipe.models.__path__, lfdpipe.models.__name__ + "."):
        module = importlib.import_module(info.name)
        for name, cls in inspect.getmembers(module, inspect.isclass):
            if issubclass(cls, BaseEstimator) and cls.__module__ == module.__name__ and not name.startswith("_"):
                found[name] = cls
    return [found[name] for name in sorted(found)]


ESTIMATORS = model_estimators()

# smaller models than the defaults, only for speed
FAST_PARAMS = {
    "SEDS": dict(n_components=2, max_iter=50),
    "CDS": dict(n_components=1, n_components_orientation=1, n_components_coupling=1, max_iter=20),
}


def make_estimator(cls: type[BaseEstimator]) -> BaseEstimator:
    params = {"random_state": 0} if "random_state" in inspect.signature(cls).parameters else {}
    return cls(**params, **FAST_PARAMS.get(cls.__name__, {}))


_SEDS_Y = "fit(x, xdot) takes velocities of x's own shape (n, d) as the target, the check passes a 1-D y"
_CDS_FIT = "fit(x, q, dt) takes positions (n, 3), unit quaternions (n, 4) and a sample period, not (X, y)"
_CDS_PREDICT = "predict(x, q) takes positions and orientations, the check calls predict(X)"
_SPARSE = "input is converted with np.asarray (dense only); the error on sparse input does not say so"

EXPECTED_FAILED_CHECKS: dict[str, dict[str, str]] = {
    "GMRProfile": {
        "check_estimators_unfitted": "predict before fit raises AttributeError (no fitted arrays), not NotFittedError",
        "check_n_features_in": "the number of inputs is recorded as n_inputs_, not n_features_in_",
        "check_n_features_in_after_fitting": "the number of inputs is recorded as n_inputs_, not n_features_in_",
        "check_complex_data": "complex inputs are cast to float (np.asarray(dtype=float)), not rejected",
        "check_estimators_empty_data_messages": "an X with no columns is accepted: the mixture is fitted on y alone",
        "check_estimators_nan_inf": "fit rejects NaN and inf (fit_gmm); predict does not check its input",
        "check_estimator_sparse_tag": _SPARSE,
        "check_estimator_sparse_array": _SPARSE,
        "check_estimator_sparse_matrix": _SPARSE,
        "check_supervised_y_2d": "a column y of shape (n, 1) is one output, by design: no DataConversionWarning",
        "check_fit2d_predict1d": "predict takes a 1-D x as one sample (np.atleast_2d), not as an error",
        "check_requires_y_none": "fit(X, None) fails with an IndexError, not scikit-learn's 'requires y' ValueError",
    },
    "SEDS": {name: _SEDS_Y for name in (
        "check_fit_score_takes_y", "check_estimators_overwrite_params", "check_dont_overwrite_parameters",
        "check_estimators_fit_returns_self", "check_readonly_memmap_input", "check_n_features_in_after_fitting",
        "check_positive_only_tag_during_fit", "check_estimators_dtypes", "check_complex_data",
        "check_dtype_object", "check_estimators_empty_data_messages", "check_pipeline_consistency",
        "check_estimators_nan_inf", "check_estimators_pickle", "check_f_contiguous_array_estimator",
        "check_regressors_train", "check_regressor_data_not_an_array", "check_regressors_no_decision_function",
        "check_supervised_y_2d", "check_regressors_int", "check_non_transformer_estimators_n_iter",
        "check_methods_sample_order_invariance", "check_methods_subset_invariance", "check_fit2d_1sample",
        "check_fit2d_1feature", "check_dict_unchanged", "check_fit_idempotent", "check_fit_check_is_fitted",
        "check_n_features_in", "check_fit2d_predict1d")}
    | {"check_requires_y_none": "fit(x, None) fails on the shape of xdot, not with scikit-learn's 'requires y' wording",
       "check_estimator_sparse_tag": _SPARSE, "check_estimator_sparse_array": _SPARSE,
       "check_estimator_sparse_matrix": _SPARSE},
    "CDS": {name: _CDS_FIT for name in (
        "check_fit_score_takes_y", "check_estimators_overwrite_params", "check_dont_overwrite_parameters",
        "check_estimators_fit_returns_self", "check_readonly_memmap_input", "check_n_features_in_after_fitting",
        "check_positive_only_tag_during_fit", "check_estimators_dtypes", "check_complex_data",
        "check_dtype_object", "check_estimators_empty_data_messages", "check_pipeline_consistency",
        "check_estimators_nan_inf", "check_estimator_sparse_tag", "check_estimator_sparse_array",
        "check_estimator_sparse_matrix", "check_estimators_pickle", "check_f_contiguous_array_estimator",
        "check_methods_sample_order_invariance", "check_methods_subset_invariance", "check_fit2d_1sample",
        "check_fit2d_1feature", "check_dict_unchanged", "check_fit_idempotent", "check_fit_check_is_fitted",
        "check_n_features_in", "check_fit1d", "check_fit2d_predict1d")}
    | {"check_estimators_unfitted": _CDS_PREDICT},
}


def expected_failed_checks(estimator: BaseEstimator) -> dict[str, str]:
    return EXPECTED_FAILED_CHECKS.get(type(estimator).__name__, {})


def test_the_enumeration_finds_every_known_estimator_and_each_is_exported():
    names = {cls.__name__ for cls in ESTIMATORS}
    assert {"CDS", "GMRProfile", "SEDS"} <= names
    assert names <= set(lfdpipe.models.__all__)
    assert set(EXPECTED_FAILED_CHECKS) | set(FAST_PARAMS) <= names       # no stale entries


@pytest.mark.filterwarnings("ignore::numpy.exceptions.ComplexWarning",
                            "ignore::sklearn.exceptions.ConvergenceWarning")
@parametrize_with_checks([make_estimator(cls) for cls in ESTIMATORS],
                         expected_failed_checks=expected_failed_checks, xfail_strict=True)
def test_sklearn_estimator_checks(estimator, check):
    check(estimator)


# ------------------------------------------- the same properties for SEDS and CDS, on their own data

def _decay(n_demos: int, n: int, d: int, dt: float, seed: int) -> list[np.ndarray]:
    """Curved exponential reaches into the origin, positions (n, d)."""
    rng = np.random.default_rng(seed)
    t = np.arange(n)[:, None] * dt
    out = []
    for _ in range(n_demos):
        x0 = rng.uniform(0.1, 0.3, d) * rng.choice([-1, 1], d)
        out.append(x0 * np.exp(-t) + 0.05 * np.sin(3 * t) * np.exp(-t) * np.roll(x0, 1))
    return out


def _seds_demos():
    xs = _decay(2, 80, 2, 0.05, seed=0)
    return (xs, [np.gradient(x, 0.05, axis=0) for x in xs]), {}, (xs[0][::7],)


def _cds_demos():
    from scipy.spatial.transform import Rotation
    dt = 0.05
    xs = _decay(2, 80, 3, dt, seed=1)
    qs = [Rotation.from_rotvec(np.column_stack([2 * np.linalg.norm(x, axis=1), np.zeros(len(x)),
                                                np.linalg.norm(x, axis=1) ** 2])).as_quat(scalar_first=True)
          for x in xs]
    return (xs, qs, dt), {}, (xs[0][::7], qs[0][::7])


# name -> () -> (fit args, fit kwargs, predict args)
DEMOS = {"SEDS": _seds_demos, "CDS": _cds_demos}
OWN_DATA = [cls for cls in ESTIMATORS if cls.__name__ in DEMOS]


def _predict(model, args) -> np.ndarray:
    out = model.predict(*args)
    return np.hstack(out) if isinstance(out, tuple) else np.asarray(out)


def _fitted(cls):
    fit_args, fit_kw, predict_args = DEMOS[cls.__name__]()
    model = make_estimator(cls)
    return model, model.fit(*fit_args, **fit_kw), fit_args, fit_kw, predict_args


def test_every_estimator_that_fails_the_data_checks_has_its_own_data():
    assert {cls.__name__ for cls in OWN_DATA} == {"CDS", "SEDS"}


@pytest.mark.parametrize("cls", OWN_DATA, ids=lambda c: c.__name__)
def test_fit_returns_self_and_sets_only_fitted_attributes(cls):
    model = make_estimator(cls)
    params, public = model.get_params(), {k for k in vars(model) if not k.startswith("_")}
    fit_args, fit_kw, predict_args = DEMOS[cls.__name__]()
    assert model.fit(*fit_args, **fit_kw) is model
    assert model.get_params() == params
    added = {k for k in vars(model) if not k.startswith("_")} - public
    assert added and all(k.endswith("_") for k in added), added
    assert np.all(np.isfinite(_predict(model, predict_args)))


@pytest.mark.parametrize("cls", OWN_DATA, ids=lambda c: c.__name__)
def test_refit_with_the_same_random_state_is_identical(cls):
    model, _, fit_args, fit_kw, predict_args = _fitted(cls)
    first = _predict(model, predict_args)
    np.testing.assert_array_equal(_predict(model.fit(*fit_args, **fit_kw), predict_args), first)
    np.testing.assert_array_equal(_predict(clone(model).fit(*fit_args, **fit_kw), predict_args), first)


@pytest.mark.parametrize("cls", OWN_DATA, ids=lambda c: c.__name__)
def test_pickle_round_trip_and_predict_leave_the_model_unchanged(cls):
    model, _, _, _, predict_args = _fitted(cls)
    before = pickle.dumps(model)
    first = _predict(model, predict_args)
    assert pickle.dumps(model) == before                              # predict changes nothing
    np.testing.assert_array_equal(_predict(pickle.loads(before), predict_args), first)


@pytest.mark.parametrize("cls", OWN_DATA, ids=lambda c: c.__name__)
def test_read_only_input_fits(cls):
    fit_args, fit_kw, predict_args = DEMOS[cls.__name__]()

    def frozen(a):
        if isinstance(a, list):
            return [frozen(b) for b in a]
        if isinstance(a, np.ndarray):
            a = a.copy()
            a.flags.writeable = False
        return a

    model = make_estimator(cls).fit(*frozen(list(fit_args)), **fit_kw)
    assert np.all(np.isfinite(_predict(model, frozen(list(predict_args)))))


@pytest.mark.parametrize("cls", OWN_DATA, ids=lambda c: c.__name__)
def test_unfitted_predict_raises_not_fitted_error(cls):
    _, _, predict_args = DEMOS[cls.__name__]()
    with pytest.raises(NotFittedError):
        make_estimator(cls).predict(*predict_args)


@pytest.mark.parametrize("cls", OWN_DATA, ids=lambda c: c.__name__)
def test_nan_in_the_demonstrations_is_rejected(cls):
    fit_args, fit_kw, _ = DEMOS[cls.__name__]()
    x = fit_args[0][0].copy()
    x[len(x) // 2, 0] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        make_estimator(cls).fit(*([[x, *fit_args[0][1:]]] + list(fit_args[1:])), **fit_kw)


@pytest.mark.parametrize("cls", OWN_DATA, ids=lambda c: c.__name__)
def test_predict_rejects_a_different_number_of_features(cls):
    model, _, _, _, predict_args = _fitted(cls)
    with pytest.raises(ValueError):
        model.predict(predict_args[0][:, :-1], *predict_args[1:])
