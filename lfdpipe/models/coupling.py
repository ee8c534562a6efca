"""The passive arm: its force and stiffness as functions of the active arm's force (Pais & Billard 2014).

"For the passive arm the motion is insignificant, while the forces sensed on the arm are
reaction forces responsible for keeping the object in place. Therefore we choose to encode
using a GMM model its force p(F_P, F_A), and stiffness profiles p(K_P, F_A) as dependent on the
forces sensed on the active arm." Here, two Gaussian mixtures over 6-D joint vectors,

    p(F_A, F_P) = Σ_k π_k N((F_A, F_P); μ_k, Σ_k),   p(F_A, K_P) likewise,

fitted by EM (scikit-learn ``GaussianMixture`` through :func:`lfdpipe.models.gmr.fit_gmm`:
standardised columns, seeded k-means initialisation, canonical component order), and read
out by GMR (:func:`lfdpipe.models.gmr.gmr`): ``F_P = E[F_P | F_A]``, ``K_P = E[K_P | F_A]``,
with the conditional covariances.

Quantities and frames
---------------------
- ``F_A`` (n, 3), N: the force **sensed** on the active arm's end effector (what its sensor
  reads at run time), in the coupling's frame.
- ``F_P`` (n, 3), N: the force the passive arm **applies**, the negative of the contact force
  sensed on it (the convention of the single-arm force profiles of :mod:`lfdpipe.fit`: the
  controller's feed-forward term F of ``τ = Jᵀ RF (λ K (x − x_d) + F)``), same frame.
- ``K_P`` (n, 3), dimensionless: the passive arm's stiffness modulation factor λ per axis of
  the same frame. The paper learns "stiffness profiles" without saying how the passive
  stiffness was measured; its setup had the passive hand in a data glove (grasp and hand
  configuration), which lfdpipe's recordings do not have. The estimate here is the T-RO
  paper's factor (eq. 6) for the passive arm, ``λ_d(t) = C(x_d) − C(F_d)`` from the passive
  arm's own criteria in the coupling frame (:func:`passive_stiffness`): high where its position
  is consistent and its force is not, low where its force is the constraint. It is the
  quantity the single-arm stiffness profile λ(x) holds, so the spec's stiffness map
  ``clip(offset + gain · λ, min, max) · K`` turns it into a stiffness in N/m for both arms alike.
  λ is a per-sample value of the aligned clock (the same for every demonstration), so it is
  paired with every demonstration's F_A at that sample (as :mod:`lfdpipe.fit` pairs it with
  the positions).
- The frame is the shared object's (the bowl's), where both arms' forces are comparable.

Number of components
--------------------
K is chosen by BIC (``−2 log L + p log n``, p = K − 1 + K·D + K·D(D + 1)/2 for full
covariances in D = 6 dimensions) among 1 … ``max_components`` (default 6), the least BIC
winning and a tie (within 1e-9) going to the smaller K, as the change-point segmenter chooses
its clusters (:mod:`lfdpipe.segmenters.changepoint`). K is also capped at one component per
4·D samples, as in :class:`lfdpipe.models.profile.GMRProfile`. The log-likelihood is that of
the fitted mixture in data units (computed with :func:`lfdpipe.models.gmr.log_gaussian`); the
standardisation before EM changes it by the same constant for every K.

Exchange format
---------------
:meth:`PassiveCoupling.to_dict` gives plain JSON (``"schema": "lfdpipe.models.coupling/1"``):
the frame and, per model, the spec's ``Gmm`` fields (``inputs``, ``outputs``, ``priors``,
``means``, ``covariances``) plus the BIC per K tried. Python floats print and parse exactly, so
:meth:`PassiveCoupling.from_dict` of the JSON text gives the same arrays bit for bit.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

import numpy as np

from lfdpipe.config import AXES
from lfdpipe.models.gmr import fit_gmm, gmr, log_gaussian

COUPLING_SCHEMA = "lfdpipe.models.coupling/1"
DEFAULT_MAX_COMPONENTS = 6
SAMPLES_PER_COMPONENT_PER_DIM = 4       # K ≤ n / (4 D), as GMRProfile
BIC_TIE = 1e-9
MAX_SAMPLES = 4000                      # fit on at most this many samples (evenly strided), as GMRProfile
FORCE_INPUTS = [f"F_A_{a}" for a in AXES]
FORCE_OUTPUTS = [f"F_P_{a}" for a in AXES]
STIFFNESS_OUTPUTS = [f"K_P_{a}" for a in AXES]


@dataclass(frozen=True, eq=False)
class Mixture:
    """A Gaussian mixture over (inputs, outputs) for GMR; arrays in the units of the joint vector.

    Attributes
    ----------
    inputs, outputs : tuple of str
        Names of the joint vector's first I and last O coordinates.
    priors : ndarray, shape (K,)
    means : ndarray, shape (K, I + O)
    covariances : ndarray, shape (K, I + O, I + O)
    bic : Mapping[int, float]
        BIC of every K tried (empty when not chosen by BIC).
    """

    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    priors: np.ndarray
    means: np.ndarray
    covariances: np.ndarray
    bic: Mapping[int, float] = field(default_factory=dict)

    @property
    def n_components(self) -> int:
        return int(self.priors.shape[0])

    def predict(self, x: np.ndarray, return_covariance: bool = False):
        """E[y | x] for x (n, I) → (n, O); with ``return_covariance`` also Cov[y | x] (n, O, O)."""
        x = np.atleast_2d(np.asarray(x, dtype=float))
        n_in, n_out = len(self.inputs), len(self.outputs)
        if x.shape[1] != n_in:
            raise ValueError(f"expected inputs of shape (n, {n_in}), got {x.shape}")
        return gmr(x, self.priors, self.means, self.covariances, list(range(n_in)), list(range(n_in, n_in + n_out)),
                   return_covariance=return_covariance)

    def to_dict(self) -> dict[str, Any]:
        return {"inputs": list(self.inputs), "outputs": list(self.outputs), "priors": self.priors.tolist(),
                "means": self.means.tolist(), "covariances": self.covariances.tolist(),
                "bic": {str(k): float(v) for k, v in self.bic.items()}}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "Mixture":
        dim = len(d["inputs"]) + len(d["outputs"])
        priors = np.asarray(d["priors"], dtype=float)
        means = np.asarray(d["means"], dtype=float).reshape(priors.size, dim)
        covs = np.asarray(d["covariances"], dtype=float).reshape(priors.size, dim, dim)
        return cls(tuple(d["inputs"]), tuple(d["outputs"]), priors, means, covs,
                   {int(k): float(v) for k, v in d.get("bic", {}).items()})


def log_likelihood(X: np.ndarray, priors: np.ndarray, means: np.ndarray, covariances: np.ndarray) -> float:
    """Σ_n log Σ_k π_k N(x_n; μ_k, Σ_k) of samples X (n, D) (log-sum-exp)."""
    a = log_gaussian(X, means, covariances) + np.log(priors)[None, :]
    m = a.max(axis=1, keepdims=True)
    return float((m[:, 0] + np.log(np.exp(a - m).sum(axis=1))).sum())


def bic(X: np.ndarray, priors: np.ndarray, means: np.ndarray, covariances: np.ndarray) -> float:
    """``−2 log L + p log n`` with p = K − 1 + K·D + K·D(D+1)/2 (full covariances)."""
    n, D = X.shape
    K = priors.shape[0]
    p = (K - 1) + K * D + K * D * (D + 1) // 2
    return -2.0 * log_likelihood(X, priors, means, covariances) + p * np.log(n)


def fit_mixture(x: np.ndarray, y: np.ndarray, inputs: Sequence[str], outputs: Sequence[str], *,
                max_components: int = DEFAULT_MAX_COMPONENTS, random_state: int = 0,
                reg_covar: float = 1e-4, n_init: int = 2, min_scale: float = 1e-4,
                max_samples: int = MAX_SAMPLES) -> Mixture:
    """A GMM over (x, y), K chosen by BIC in 1 … ``max_components`` (see the module docstring).

    Parameters
    ----------
    x : ndarray, shape (n, I)
    y : ndarray, shape (n, O)
    inputs, outputs : names of the columns of x and y
    max_components : int
        The largest K tried (further capped at n / (4 (I + O)), n after the striding).
    random_state : int
        Seed of every EM run (the same seed for every K).
    reg_covar, n_init, min_scale
        Passed to :func:`~lfdpipe.models.gmr.fit_gmm` (``min_scale`` in the columns' units:
        0.1 mN of force, 1e-4 of λ). ``reg_covar`` is relative to each column's variance, and it
        inflates the conditional covariance by about ``reg_covar`` × (var(y) + A var(x) Aᵀ): the
        default 1e-4 (GMRProfile uses 1e-3) keeps that below 1 % of a coupling's spread, since
        here Cov[F_P | F_A] is an output, not only a by-product.
    max_samples : int
        Fit (and score the BIC) on at most this many samples, evenly strided (as
        :class:`~lfdpipe.models.profile.GMRProfile`): it bounds the EM time of the K sweep.
    """
    x = np.atleast_2d(np.asarray(x, dtype=float))
    y = np.atleast_2d(np.asarray(y, dtype=float))
    if x.shape[0] != y.shape[0]:
        raise ValueError(f"x has {x.shape[0]} samples and y {y.shape[0]}")
    if x.shape[1] != len(inputs) or y.shape[1] != len(outputs):
        raise ValueError(f"expected {len(inputs)} input and {len(outputs)} output columns, got {x.shape[1]}, "
                         f"{y.shape[1]}")
    J = np.hstack([x, y])
    J = J[::max(1, int(np.ceil(J.shape[0] / max_samples)))]
    if not np.all(np.isfinite(J)):
        raise ValueError("the coupling samples contain NaN or infinite values")
    k_max = min(int(max_components), J.shape[0] // (SAMPLES_PER_COMPONENT_PER_DIM * J.shape[1]))
    if k_max < 1:
        raise ValueError(f"{J.shape[0]} samples are too few for a {J.shape[1]}-D mixture "
                         f"(at least {SAMPLES_PER_COMPONENT_PER_DIM * J.shape[1]})")
    best, best_bic, bics = None, np.inf, {}
    for K in range(1, k_max + 1):
        fitted = fit_gmm(J, K, random_state=random_state, reg_covar=reg_covar, n_init=n_init, min_scale=min_scale)
        bics[K] = float(bic(J, *fitted))
        if bics[K] < best_bic - BIC_TIE * max(1.0, abs(best_bic) if np.isfinite(best_bic) else 1.0):
            best, best_bic = fitted, bics[K]
    assert best is not None
    return Mixture(tuple(inputs), tuple(outputs), *best, bic=bics)


@dataclass(frozen=True, eq=False)
class PassiveCoupling:
    """The passive arm's applied force and stiffness factor given the active arm's sensed force.

    Attributes
    ----------
    frame : str
        The frame of F_A, F_P and the axes of K_P (the shared object's).
    force : Mixture
        p(F_A, F_P): inputs ``F_A_x, F_A_y, F_A_z`` (N), outputs ``F_P_x, F_P_y, F_P_z`` (N).
    stiffness : Mixture
        p(F_A, K_P): inputs ``F_A_*`` (N), outputs ``K_P_x, K_P_y, K_P_z`` (dimensionless λ).
    """

    frame: str
    force: Mixture
    stiffness: Mixture

    def predict_force(self, force_active: np.ndarray, return_covariance: bool = False):
        """F_P = E[F_P | F_A]: (n, 3) N → (n, 3) N; with the flag also Cov[F_P | F_A] (n, 3, 3) N²."""
        return self.force.predict(force_active, return_covariance)

    def predict_stiffness(self, force_active: np.ndarray, return_covariance: bool = False):
        """K_P = E[K_P | F_A]: (n, 3) N → (n, 3) λ; with the flag also Cov[K_P | F_A] (n, 3, 3)."""
        return self.stiffness.predict(force_active, return_covariance)

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON values (see the module docstring, "Exchange format")."""
        return {"schema": COUPLING_SCHEMA, "frame": self.frame, "force": self.force.to_dict(),
                "stiffness": self.stiffness.to_dict()}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "PassiveCoupling":
        if d.get("schema") != COUPLING_SCHEMA:
            raise ValueError(f"schema is {d.get('schema')!r}, expected {COUPLING_SCHEMA!r}")
        return cls(frame=str(d["frame"]), force=Mixture.from_dict(d["force"]),
                   stiffness=Mixture.from_dict(d["stiffness"]))


def fit_coupling(force_active: np.ndarray, force_passive: np.ndarray, stiffness_passive: np.ndarray,
                 frame: str, *, max_components: int = DEFAULT_MAX_COMPONENTS, random_state: int = 0
                 ) -> PassiveCoupling:
    """Fit p(F_A, F_P) and p(F_A, K_P) (module docstring).

    Parameters
    ----------
    force_active : ndarray, shape (n, 3)
        F_A, N, sensed on the active arm, in ``frame``.
    force_passive : ndarray, shape (n, 3)
        F_P, N, applied by the passive arm (minus the force sensed on it), in ``frame``.
    stiffness_passive : ndarray, shape (n, 3)
        K_P, the passive arm's λ per axis of ``frame`` (:func:`passive_stiffness`), at the same samples.
    frame : str
    max_components : int
        The largest K the BIC may choose, for each mixture.
    random_state : int
        Seed of the EM initialisations; the fit is deterministic given it.
    """
    fa = np.asarray(force_active, dtype=float)
    for name, arr in (("force_active", fa), ("force_passive", force_passive), ("stiffness_passive", stiffness_passive)):
        if np.asarray(arr).ndim != 2 or np.asarray(arr).shape[1] != 3 or np.asarray(arr).shape[0] != fa.shape[0]:
            raise ValueError(f"{name}: expected shape ({fa.shape[0]}, 3), got {np.asarray(arr).shape}")
    force = fit_mixture(fa, force_passive, FORCE_INPUTS, FORCE_OUTPUTS, max_components=max_components,
                        random_state=random_state)
    stiffness = fit_mixture(fa, stiffness_passive, FORCE_INPUTS, STIFFNESS_OUTPUTS,
                            max_components=max_components, random_state=random_state)
    return PassiveCoupling(frame=frame, force=force, stiffness=stiffness)


def passive_stiffness(crit, frame: str, start: int = 0, end: int | None = None) -> np.ndarray:
    """The passive arm's λ per axis of ``frame`` over aligned samples [start, end), shape (n, 3).

    ``λ_d(t) = C(x_d) − C(F_d)`` (T-RO eq. 6) from the passive arm's criteria (``crit``, a
    :class:`~lfdpipe.records.Criteria`), dimensionless in [−2, 2]; the force term counts as 0
    when force is not among its variables (as in :mod:`lfdpipe.segment`).
    """
    f = crit.frames.index(frame)
    end = crit.t.size if end is None else end
    pos = crit.criterion[f, crit.variables.index("position"), :, start:end]
    force = crit.criterion[f, crit.variables.index("force"), :, start:end] if "force" in crit.variables else 0.0
    return np.ascontiguousarray((pos - force).T)


def coupling_samples(active, passive, crit_passive, frame: str, start: int = 0, end: int | None = None
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(F_A, F_P, K_P), each (N·n, 3), from the two arms' aligned demonstrations over samples [start, end).

    ``active`` and ``passive`` are the arms' aligned :class:`~lfdpipe.records.DemoSet` (the same
    demonstrations, in the same order, on the shared clock); forces are taken in ``frame``
    (:func:`lfdpipe.frames.demo_in_frames`): F_A as sensed, F_P = − sensed (applied); K_P is
    :func:`passive_stiffness` tiled over the demonstrations.
    """
    from lfdpipe.frames import demo_in_frames

    if len(active) != len(passive):
        raise ValueError(f"{len(active)} active and {len(passive)} passive demonstrations: expected the same")
    end = active.demos[0].n_steps if end is None else end
    fa = np.concatenate([demo_in_frames(d)[frame].variable("force")[start:end] for d in active])
    fp = -np.concatenate([demo_in_frames(d)[frame].variable("force")[start:end] for d in passive])
    kp = np.tile(passive_stiffness(crit_passive, frame, start, end), (len(passive), 1))
    return fa, fp, kp
