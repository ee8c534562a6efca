"""GMR profiles y(x): the force profile F(x) and the stiffness profile λ(x) of a state.

Pais et al. III-B-2/3: a GMM on the joint (x, y), fitted by EM, read out by GMR as
E[y | x]. :class:`GMRProfile` is the estimator; it stores plain arrays, so the spec can
carry the model as lists (:meth:`GMRProfile.to_gmm`).
"""

from __future__ import annotations

import numpy as np
from sklearn.base import BaseEstimator, RegressorMixin

from lfdpipe.models.gmr import fit_gmm, gmr


class GMRProfile(RegressorMixin, BaseEstimator):
    """E[y | x] from a Gaussian mixture over (x, y).

    Parameters
    ----------
    n_components : int, default 3
        K requested; the fit may use fewer (see ``n_components_``).
    random_state : int or None
        Seed of the EM initialisation.
    reg_covar : float, default 1e-3
        Relative covariance floor (see :func:`~lfdpipe.models.gmr.fit_gmm`).
    max_samples : int, default 4000
        Fit on at most this many samples (evenly strided), which bounds the EM time.
    min_scale : float, default 1e-4
        Floor of each column's spread, in the column's units (0.1 mm of position, 0.1 mN of
        force, 1e-4 of λ; see :func:`~lfdpipe.models.gmr.fit_gmm`): a position axis held
        constant in a state (pressed flat) would otherwise give covariances that are
        numerically singular.

    Attributes
    ----------
    priors_ : ndarray, shape (K,)
    means_ : ndarray, shape (K, I + O)
        Inputs first, then outputs, in the units of x and y.
    covariances_ : ndarray, shape (K, I + O, I + O)
    n_inputs_, n_outputs_ : int
    n_components_ : int
        K actually used: ``n_components`` clipped to at least 1 and at most one component
        per 4·D fitted samples (D = I + O, after the ``max_samples`` striding), so a state
        with few samples gets fewer components than requested. Equals ``len(priors_)``.
    """

    def __init__(self, n_components: int = 3, random_state: int | None = None, reg_covar: float = 1e-3,
                 max_samples: int = 4000, min_scale: float = 1e-4):
        self.n_components = n_components
        self.random_state = random_state
        self.reg_covar = reg_covar
        self.max_samples = max_samples
        self.min_scale = min_scale

    def fit(self, X: np.ndarray, y: np.ndarray) -> GMRProfile:
        """Fit on inputs ``X`` (n, I) and outputs ``y`` (n,) or (n, O)."""
        X = np.atleast_2d(np.asarray(X, dtype=float))
        y = np.asarray(y, dtype=float)
        y = y[:, None] if y.ndim == 1 else y
        if X.shape[0] != y.shape[0]:
            raise ValueError(f"X has {X.shape[0]} samples and y {y.shape[0]}")
        step = max(1, int(np.ceil(X.shape[0] / self.max_samples)))
        J = np.hstack([X, y])[::step]
        K = min(int(self.n_components), max(1, J.shape[0] // (4 * J.shape[1])))
        self.priors_, self.means_, self.covariances_ = fit_gmm(J, K, random_state=self.random_state,
                                                               reg_covar=self.reg_covar, min_scale=self.min_scale)
        self.n_inputs_, self.n_outputs_ = X.shape[1], y.shape[1]
        self.n_components_ = int(self.priors_.shape[0])
        return self

    def predict(self, X: np.ndarray) -> np.ndarray:
        """E[y | x], shape (n, O) (or (n,) for one output)."""
        X = np.atleast_2d(np.asarray(X, dtype=float))
        n_in, n_out = self.n_inputs_, self.n_outputs_
        out = gmr(X, self.priors_, self.means_, self.covariances_, list(range(n_in)), list(range(n_in, n_in + n_out)))
        return out[:, 0] if n_out == 1 else out

    def to_gmm(self, inputs: list[str], outputs: list[str]) -> dict:
        """The mixture as the spec's ``Gmm`` fields (plain lists)."""
        if len(inputs) != self.n_inputs_ or len(outputs) != self.n_outputs_:
            raise ValueError(f"expected {self.n_inputs_} input and {self.n_outputs_} output names")
        return {"inputs": list(inputs), "outputs": list(outputs), "priors": self.priors_.tolist(),
                "means": self.means_.tolist(), "covariances": self.covariances_.tolist()}

    @classmethod
    def from_gmm(cls, gmm) -> GMRProfile:
        """A fitted profile from a spec ``Gmm`` (dataclass or dict)."""
        get = (lambda k: gmm[k]) if isinstance(gmm, dict) else (lambda k: getattr(gmm, k))
        model = cls(n_components=len(get("priors")))
        model.priors_ = np.asarray(get("priors"), dtype=float)
        model.means_ = np.asarray(get("means"), dtype=float)
        model.covariances_ = np.asarray(get("covariances"), dtype=float)
        model.n_inputs_, model.n_outputs_ = len(get("inputs")), len(get("outputs"))
        model.n_components_ = int(model.priors_.shape[0])
        return model
