"""SEDS: Stable Estimator of Dynamical Systems (Khansari-Zadeh & Billard, T-RO 2011).

A first-order autonomous dynamical system ẋ = f(x) encoded by a Gaussian mixture over (x, ẋ)
and read out by Gaussian Mixture Regression,

    f(x) = Σ_k h_k(x) (A_k x + b_k),      A_k = Σ_ẋx,k Σ_x,k⁻¹,   b_k = μ_ẋ,k − A_k μ_x,k,

with h_k(x) the posterior of component k under the x-marginal (see :mod:`lfdpipe.models.gmr`).
f is globally asymptotically stable at the attractor x* when (SEDS Theorem 1)

    b_k = −A_k x*,    A_k + A_kᵀ ≺ 0,    Σ_k ≻ 0     for every k,

because V(x) = ‖x − x*‖² then has V̇ = Σ_k h_k (x − x*)ᵀ A_k (x − x*) < 0 for all x ≠ x*.

Parametrisation (constraints hold by construction)
--------------------------------------------------
The fit works in normalised coordinates z = (x − x*)/s_x, v = ẋ/s_v with scalar s_x, s_v (RMS
spread of the positions and velocities). Scaling by positive scalars and moving the attractor
to 0 maps the SEDS constraint set onto itself (A_z = A s_x/s_v). Per component k, with
unconstrained vectors w, μ, L, B, S, M:

* π = softmax(w);
* μ_z,k = μ (free);
* Σ_z,k = L_k L_kᵀ + r I, L_k lower triangular with exp() on its diagonal (r = ``reg_covar``);
* A_k = −(B_k B_kᵀ + δ I) + (S_k − S_kᵀ), B_k full, S_k strictly lower (δ = ``stability_margin``):
  symmetric part −(B Bᵀ + δI) ≼ −δI ≺ 0, skew part free. Conversely every A with symmetric
  part ≼ −δI is of this form (B = any square root of −sym(A) − δI, S = strict lower triangle of
  the skew part), so this is exactly the SEDS set A + Aᵀ ≺ 0 shrunk by the margin δ;
* Σ_vz,k = A_k Σ_z,k (⇔ A_k = Σ_vz Σ_z⁻¹, the GMR regression matrix);
* Σ_v,k = A_k Σ_z,k A_kᵀ + D_k, D_k = M_k M_kᵀ + r I: the Schur complement of Σ_z in the joint
  covariance is D_k ≻ 0 and Σ_z ≻ 0, so the joint Σ_k ≻ 0; every joint PD covariance with
  regression matrix A_k has this form (D_k = its Schur complement);
* μ_v,k = A_k μ_z,k, hence b_k = μ_v,k − A_k μ_z,k = 0 = −A_k z* (z* = 0).

With this parametrisation the joint density factorises exactly as
N(z; μ_k, Σ_z,k) · N(v; A_k z, D_k), which is what the likelihood objective evaluates.

Objectives (both minimised with L-BFGS-B and analytic gradients)
-----------------------------------------------------------------
``"likelihood"``: −(1/N) Σ_n log Σ_k π_k N(z_n; μ_k, Σ_z,k) N(v_n; A_k z_n, D_k).
``"mse"``: (1/2N) Σ_n ‖f(z_n) − v_n‖² in normalised units (D_k does not enter; it keeps its EM
initial value).

Initialisation: EM (scikit-learn ``GaussianMixture`` on the normalised (z, v), via
:func:`lfdpipe.models.gmr.fit_gmm`), then projected onto the constraint set: priors, μ_z, Σ_z
kept; A_k = Σ_vz Σ_z⁻¹ of the EM mixture with the eigenvalues of its symmetric part clipped to
≤ −2δ, its skew part kept; D_k = the EM-responsibility-weighted covariance of the residuals
v − A_k z.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.optimize import minimize
from sklearn.base import BaseEstimator, RegressorMixin

from lfdpipe.errors import LfdpipeError
from lfdpipe.models.gmr import fit_gmm, log_responsibilities, min_correlation_eigenvalue

__all__ = ["SCHEMA", "SEDS", "StabilityError", "StabilityReport"]

log = logging.getLogger(__name__)

SCHEMA = "lfdpipe.models.seds/1"
MIN_SCALE = 1e-3   # floor of a column's spread in the EM initialisation, normalised units (see fit_gmm)
_LOG_2PI = np.log(2.0 * np.pi)


class StabilityError(LfdpipeError):
    """A SEDS model violates the stability conditions (or is inconsistent with its own GMM)."""

    def __init__(self, message: str, source: str | None = None):
        super().__init__(source, message)


@dataclass(frozen=True)
class StabilityReport:
    """Numerical check of the SEDS conditions; every margin is worst over the components.

    Attributes
    ----------
    max_eig_sym_A : float
        max_k λ_max(A_k + A_kᵀ), 1/s; must be < 0.
    min_eig_cov : float
        min_k λ_min of the joint (x, ẋ) covariances scaled to a unit diagonal (their correlation
        matrices, dimensionless: see :func:`~lfdpipe.models.gmr.min_correlation_eigenvalue`);
        must be > 0.
    max_b_residual : float
        max_k ‖b_k + A_k x*‖, m/s, relative to the velocity scale; must be ≈ 0.
    max_gmr_residual : float
        Largest relative mismatch between (A_k, b_k) and the GMM (Σ_ẋx Σ_x⁻¹, μ_ẋ − A μ_x).
    ok : bool
    """

    max_eig_sym_A: float
    min_eig_cov: float
    max_b_residual: float
    max_gmr_residual: float
    ok: bool


def _split_demos(x, xdot) -> tuple[list[np.ndarray], list[np.ndarray]]:
    if isinstance(x, np.ndarray) and x.ndim == 3:      # (n_demos, n, d): equal-length demos
        x, xdot = list(x), list(np.asarray(xdot))
    if isinstance(x, np.ndarray) or not isinstance(x, Sequence):
        xs, vs = [np.asarray(x, dtype=float)], [np.asarray(xdot, dtype=float)]
    else:
        xs = [np.asarray(a, dtype=float) for a in x]
        vs = [np.asarray(a, dtype=float) for a in xdot]
    if len(xs) != len(vs) or len(xs) == 0:
        raise ValueError(f"x and xdot must hold the same number of demos (got {len(xs)} and {len(vs)})")
    for i, (a, b) in enumerate(zip(xs, vs)):
        if a.ndim != 2 or a.shape != b.shape:
            raise ValueError(f"demo {i}: x {a.shape} and xdot {b.shape} must both have shape (n, d)")
        if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
            raise ValueError(f"demo {i}: x or xdot contains NaN or infinite values")
    d = xs[0].shape[1]
    if any(a.shape[1] != d for a in xs):
        raise ValueError("all demos must have the same dimension d")
    return xs, vs


# ------------------------------------------------------------------------- parametrisation

class _Layout:
    """Slices of the flat parameter vector θ (normalised units)."""

    def __init__(self, K: int, d: int):
        self.K, self.d = K, d
        self.tril = np.tril_indices(d)
        self.stril = np.tril_indices(d, -1)
        self.diag_in_tril = np.flatnonzero(self.tril[0] == self.tril[1])
        nt, ns = len(self.tril[0]), len(self.stril[0])
        sizes = dict(w=K, mu=K * d, L=K * nt, B=K * d * d, S=K * ns, M=K * nt)
        self.sl, start = {}, 0
        for name, n in sizes.items():
            self.sl[name] = slice(start, start + n)
            start += n
        self.size = start
        self.nt, self.ns = nt, ns

    def _tri(self, flat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Lower-triangular factor with exp() diagonal; also returns the diagonal values."""
        K, d = self.K, self.d
        t = flat.reshape(K, self.nt).copy()
        t[:, self.diag_in_tril] = np.exp(t[:, self.diag_in_tril])
        Lm = np.zeros((K, d, d))
        Lm[:, self.tril[0], self.tril[1]] = t
        return Lm, t[:, self.diag_in_tril]

    def unpack(self, theta: np.ndarray, reg: float, margin: float) -> dict[str, np.ndarray]:
        K, d = self.K, self.d
        eye = np.eye(d)
        w = theta[self.sl["w"]]
        logpi = w - _lse0(w[:, None])[0]
        mu = theta[self.sl["mu"]].reshape(K, d)
        L, _ = self._tri(theta[self.sl["L"]])
        B = theta[self.sl["B"]].reshape(K, d, d)
        S = np.zeros((K, d, d))
        S[:, self.stril[0], self.stril[1]] = theta[self.sl["S"]].reshape(K, self.ns)
        M, _ = self._tri(theta[self.sl["M"]])
        A = -(B @ np.swapaxes(B, 1, 2) + margin * eye) + (S - np.swapaxes(S, 1, 2))
        Sx = L @ np.swapaxes(L, 1, 2) + reg * eye
        Dv = M @ np.swapaxes(M, 1, 2) + reg * eye
        return dict(logpi=logpi, mu=mu, L=L, B=B, A=A, Sx=Sx, Dv=Dv, M=M)

    def pack(self, logpi, mu, Sx, A, Dv, reg: float, margin: float) -> np.ndarray:
        """Inverse map from constrained values (A must have sym(A) ≼ −δI, Σ − rI ≻ 0)."""
        d = self.d
        theta = np.empty(self.size)
        theta[self.sl["w"]] = logpi - logpi.mean()
        theta[self.sl["mu"]] = mu.ravel()
        eye = np.eye(d)
        for name, C in (("L", Sx), ("M", Dv)):
            Lc = np.linalg.cholesky(C - reg * eye)
            t = Lc[:, self.tril[0], self.tril[1]]
            t[:, self.diag_in_tril] = np.log(t[:, self.diag_in_tril])
            theta[self.sl[name]] = t.ravel()
        sym = 0.5 * (A + np.swapaxes(A, 1, 2))
        skew = 0.5 * (A - np.swapaxes(A, 1, 2))
        lam, V = np.linalg.eigh(-sym - margin * eye)
        B = V * np.sqrt(np.clip(lam, 0.0, None))[:, None, :]
        theta[self.sl["B"]] = B.ravel()
        theta[self.sl["S"]] = skew[:, self.stril[0], self.stril[1]].ravel()
        return theta

    def grad_tri(self, G: np.ndarray, Lm: np.ndarray) -> np.ndarray:
        """dℓ/dθ for Σ = L Lᵀ + rI given the symmetric gradient G = dℓ/dΣ, shape (K, d, d)."""
        GL = 2.0 * G @ Lm
        t = GL[:, self.tril[0], self.tril[1]]
        diag = Lm[:, self.tril[0][self.diag_in_tril], self.tril[1][self.diag_in_tril]]
        t[:, self.diag_in_tril] *= diag
        return t.ravel()


def _lse0(a: np.ndarray) -> np.ndarray:
    """log Σ_k exp(a_kn) over axis 0 (cheaper than scipy's general logsumexp)."""
    m = a.max(axis=0)
    return m + np.log(np.exp(a - m[None, :]).sum(axis=0))


def _log_normal_terms(diff: np.ndarray, C: np.ndarray):
    """log N(diff; 0, C_k) for diff (K, n, d); also P = C⁻¹ and P·diff (K, n, d)."""
    chol = np.linalg.cholesky(C)
    P = np.linalg.inv(C)
    P = 0.5 * (P + np.swapaxes(P, 1, 2))
    Pd = diff @ P                                   # P symmetric: (P diff_n)ᵀ = diff_nᵀ P
    maha = (diff * Pd).sum(axis=2)
    logdet = 2.0 * np.log(np.diagonal(chol, axis1=1, axis2=2)).sum(axis=1)
    d = diff.shape[2]
    return -0.5 * (maha + logdet[:, None] + d * _LOG_2PI), P, Pd


def _wouter(g: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Σ_n g_kn u_kn v_knᵀ, shape (K, d, d), for g (K, n) and u, v (K or 1, n, d)."""
    return np.swapaxes(u * g[:, :, None], 1, 2) @ v


def _objective(theta: np.ndarray, lay: _Layout, Z: np.ndarray, V: np.ndarray, objective: str,
               reg: float, margin: float) -> tuple[float, np.ndarray]:
    """Loss and its gradient with respect to θ (normalised coordinates, attractor at 0)."""
    p = lay.unpack(theta, reg, margin)
    N = Z.shape[0]
    rz = Z[None, :, :] - p["mu"][:, None, :]                      # (K, N, d)
    lx, Px, Pr = _log_normal_terms(rz, p["Sx"])                  # (K, N)
    a = p["logpi"][:, None] + lx                                  # gating log-weights (K, N)
    AZ = Z[None, :, :] @ np.swapaxes(p["A"], 1, 2)                # A_k z_n, (K, N, d)
    Zb = Z[None, :, :]

    if objective == "likelihood":
        e = V[None, :, :] - AZ
        lv, Pv, Pe = _log_normal_terms(e, p["Dv"])
        ell = a + lv
        lse = _lse0(ell)
        loss = -lse.mean()
        g = -np.exp(ell - lse[None, :]) / N                       # dloss/dell, (K, N)
        gsum_v = g.sum(axis=1)
        gA = _wouter(g, Pe, Zb)                                   # via N(v; A z, D)
        GD = 0.5 * (_wouter(g, Pe, Pe) - gsum_v[:, None, None] * Pv)
        gM = lay.grad_tri(GD, p["M"])
        ga = g
    elif objective == "mse":
        h = np.exp(a - _lse0(a)[None, :])                         # (K, N)
        f = (h[:, :, None] * AZ).sum(axis=0)
        eps = f - V
        loss = 0.5 * np.mean(np.sum(eps * eps, axis=1))
        gA = _wouter(h / N, np.broadcast_to(eps, AZ.shape), Zb)
        ga = h * ((AZ * eps[None, :, :]).sum(axis=2) - np.sum(eps * f, axis=1)[None, :]) / N
        gM = np.zeros(lay.sl["M"].stop - lay.sl["M"].start)
    else:  # pragma: no cover - validated in fit
        raise ValueError(objective)

    # gating terms a_nk = log π_k + log N(z_n; μ_k, Σ_k), weights ga (K, N)
    gsum = ga.sum(axis=1)
    gw = gsum - np.exp(p["logpi"]) * gsum.sum()
    gmu = (ga[:, :, None] * Pr).sum(axis=1)
    GS = 0.5 * (_wouter(ga, Pr, Pr) - gsum[:, None, None] * Px)
    gL = lay.grad_tri(GS, p["L"])
    gB = -((gA + np.swapaxes(gA, 1, 2)) @ p["B"])
    gS = (gA - np.swapaxes(gA, 1, 2))[:, lay.stril[0], lay.stril[1]]

    grad = np.empty(lay.size)
    grad[lay.sl["w"]] = gw
    grad[lay.sl["mu"]] = gmu.ravel()
    grad[lay.sl["L"]] = gL
    grad[lay.sl["B"]] = gB.ravel()
    grad[lay.sl["S"]] = gS.ravel()
    grad[lay.sl["M"]] = gM
    return float(loss), grad


# ------------------------------------------------------------------------------- estimator

class _Plateau:
    """L-BFGS-B callback: stop once the loss fell by at most ``tol · max(|loss|, 1)`` over the
    last ``window`` iterations (SEDS's ``stall_tol`` and ``n_iter_no_change``)."""

    def __init__(self, tol: float, window: int):
        self.tol, self.window = tol, max(int(window), 1)
        self.losses: list[float] = []
        self.stalled = False

    def __call__(self, intermediate_result) -> None:  # this parameter name makes SciPy pass the OptimizeResult
        self.losses.append(float(intermediate_result.fun))
        if self.tol <= 0 or len(self.losses) <= self.window:
            return
        loss = self.losses[-1]
        if self.losses[-1 - self.window] - loss <= self.tol * max(abs(loss), 1.0):
            self.stalled = True
            raise StopIteration


class SEDS(RegressorMixin, BaseEstimator):
    """Globally asymptotically stable DS ẋ = f(x) learned from demonstrations (SEDS).

    Parameters
    ----------
    n_components : int, default 5
        K, number of Gaussians.
    objective : {"likelihood", "mse"}, default "likelihood"
        Negative log-likelihood of (x, ẋ) under the constrained GMM (SEDS-likelihood), or mean
        squared error of the GMR velocities (SEDS-MSE).
    max_iter : int, default 1000
        L-BFGS-B iterations, at most.
    tol : float, default 1e-9
        L-BFGS-B ``ftol`` (relative decrease of the loss over one iteration at which it stops).
    stall_tol : float, default 1e-6
        Convergence on a plateau: the fit stops once the loss fell by at most
        ``stall_tol · max(|loss|, 1)`` over the last ``n_iter_no_change`` iterations (the
        window's total decrease, not one step's, so a slow steady descent goes on). 0 turns it off.
    n_iter_no_change : int, default 10
        The window of that criterion, in L-BFGS-B iterations.
    random_state : int or None, default None
        Seed of the EM (k-means) initialisation; the optimisation itself is deterministic.
    reg_covar : float, default 1e-4
        Floor r added to Σ_x and D in normalised units (fraction of the data's variance).
    stability_margin : float, default 1e-3
        δ: A_k + A_kᵀ ≼ −2δ I in normalised units (δ·s_v/s_x in 1/s).
    subsample : int, default 1
        Use every ``subsample``-th sample of each demo for fitting (speed).

    Attributes
    ----------
    attractor_ : ndarray, shape (d,)
        x*, metres (the units of x).
    priors_ : ndarray, shape (K,)
    means_ : ndarray, shape (K, 2d)
        Rows (μ_x, μ_ẋ): metres, m/s.
    covariances_ : ndarray, shape (K, 2d, 2d)
        Joint covariances of (x, ẋ).
    A_ : ndarray, shape (K, d, d)
        1/s.
    b_ : ndarray, shape (K, d)
        m/s, equal to −A_k x*.
    n_features_in_ : int
        d.
    loss_, init_loss_ : float
        Final and initial objective value (normalised units).
    n_iter_ : int
        L-BFGS-B iterations used.
    stopped_ : str
        Why the optimisation stopped: ``"stalled"`` (the plateau criterion), ``"converged"``
        (L-BFGS-B's own ``ftol``/``gtol``), ``"max_iter"`` or ``"failed"`` (the initial point kept).
    fit_time_ : float
        Seconds spent in ``fit``.
    stability_ : StabilityReport

    Examples
    --------
    >>> import numpy as np
    >>> t = np.linspace(0, 5, 200)[:, None]
    >>> x = np.hstack([np.exp(-t), 2 * np.exp(-t)])          # a straight line into 0
    >>> model = SEDS(n_components=1, random_state=0).fit(x, -x)
    >>> bool(np.allclose(model.predict(np.array([[1.0, 2.0]])), [[-1.0, -2.0]], atol=0.05))
    True
    """

    def __init__(self, n_components: int = 5, objective: str = "likelihood", max_iter: int = 1000,
                 tol: float = 1e-9, random_state: int | None = None, reg_covar: float = 1e-4,
                 stability_margin: float = 1e-3, subsample: int = 1, stall_tol: float = 1e-6,
                 n_iter_no_change: int = 10):
        self.n_components = n_components
        self.objective = objective
        self.max_iter = max_iter
        self.tol = tol
        self.stall_tol = stall_tol
        self.n_iter_no_change = n_iter_no_change
        self.random_state = random_state
        self.reg_covar = reg_covar
        self.stability_margin = stability_margin
        self.subsample = subsample

    # --------------------------------------------------------------------------- fitting
    def fit(self, x, xdot, attractor: np.ndarray | None = None) -> SEDS:
        """Fit the model.

        Parameters
        ----------
        x : ndarray, shape (n, d), or list of ndarray, shapes (n_i, d)
            Positions (metres), one demonstration or a list of demonstrations.
        xdot : same structure as ``x``
            Velocities (m/s) at those positions.
        attractor : ndarray, shape (d,), optional
            x*. Default: the mean of the demos' last samples (a single array counts as one
            demo, so pass a list, or ``attractor``, when the array stacks several demos).

        Returns
        -------
        self
        """
        start = time.perf_counter()
        if self.objective not in ("likelihood", "mse"):
            raise ValueError(f"objective={self.objective!r}; expected 'likelihood' or 'mse'")
        K = int(self.n_components)
        if K < 1:
            raise ValueError(f"n_components={self.n_components}; expected an integer >= 1")
        xs, vs = _split_demos(x, xdot)
        d = xs[0].shape[1]
        if attractor is None:
            attractor = np.mean([a[-1] for a in xs], axis=0)
        attractor = np.asarray(attractor, dtype=float).reshape(-1)
        if attractor.shape != (d,):
            raise ValueError(f"attractor has shape {attractor.shape}, expected ({d},)")
        step = max(int(self.subsample), 1)
        X = np.vstack([a[::step] for a in xs])
        Xd = np.vstack([a[::step] for a in vs])
        if X.shape[0] < 2 * K:
            raise ValueError(f"{X.shape[0]} samples is too few for n_components={K}")

        s_x = float(np.sqrt(np.mean((X - attractor) ** 2))) or 1.0
        s_v = float(np.sqrt(np.mean(Xd ** 2))) or 1.0
        Z, Vn = (X - attractor) / s_x, Xd / s_v
        reg, margin = float(self.reg_covar), float(self.stability_margin)
        lay = _Layout(K, d)

        theta0 = self._initial_theta(lay, Z, Vn, reg, margin)
        init_loss, _ = _objective(theta0, lay, Z, Vn, self.objective, reg, margin)
        from threadpoolctl import threadpool_limits

        # one BLAS thread: the objective's matrices are small; with two threads a busy second core
        # made whole fits 8-10x slower, and a quiet one gives no speed-up (reports/bench/fit.md)
        plateau = _Plateau(float(self.stall_tol), int(self.n_iter_no_change))
        with threadpool_limits(1):
            res = minimize(_objective, theta0, args=(lay, Z, Vn, self.objective, reg, margin),
                           jac=True, method="L-BFGS-B", callback=plateau,
                           options=dict(maxiter=int(self.max_iter), ftol=float(self.tol), gtol=1e-9,
                                        maxcor=20))
        usable = bool(np.all(np.isfinite(res.x)) and res.fun <= init_loss)
        theta = res.x if usable else theta0
        p = lay.unpack(theta, reg, margin)

        # back to physical units
        A = p["A"] * (s_v / s_x)
        Sx = p["Sx"] * s_x ** 2
        mu_x = attractor + p["mu"] * s_x
        mu_v = np.einsum("kij,kj->ki", A, mu_x - attractor)
        Svx = A @ Sx
        Sv = A @ Sx @ np.swapaxes(A, 1, 2) + p["Dv"] * s_v ** 2
        cov = np.block([[Sx, np.swapaxes(Svx, 1, 2)], [Svx, Sv]])
        self.attractor_ = attractor
        self.priors_ = np.exp(p["logpi"])
        self.means_ = np.hstack([mu_x, mu_v])
        self.covariances_ = 0.5 * (cov + np.swapaxes(cov, 1, 2))
        self.A_ = A
        self.b_ = -A @ attractor
        self.n_features_in_ = d
        self.scale_ = np.array([s_x, s_v])
        self.loss_ = float(min(res.fun, init_loss))
        self.init_loss_ = float(init_loss)
        self.n_iter_ = int(res.nit)
        self.stopped_ = ("failed" if not usable else "stalled" if plateau.stalled
                         else "max_iter" if res.nit >= int(self.max_iter) else "converged")
        self.optimizer_message_ = str(res.message)
        self.stability_ = self.check_stability()
        self.fit_time_ = time.perf_counter() - start
        log.debug("SEDS K=%d %s: loss %.4g → %.4g in %d iterations, %.2f s", K, self.objective,
                  init_loss, self.loss_, self.n_iter_, self.fit_time_)
        return self

    def _initial_theta(self, lay: _Layout, Z, Vn, reg, margin) -> np.ndarray:
        K, d = lay.K, lay.d
        J = np.hstack([Z, Vn])
        # fit_gmm standardises per column; its reg is relative: 2r keeps Σ_z − rI ≻ 0. A column
        # that spreads less than MIN_SCALE (normalised units) is standardised at MIN_SCALE: numerical
        # noise on an axis the leg does not move along (a motion along one axis of the frame) was
        # blown up to unit variance, Σ_z came back with eigenvalues 1e20 apart, A = Σ_vz Σ_z⁻¹ with
        # entries of 1e10, and the Cholesky factor of the residual covariance failed in pack()
        # ("Matrix is not positive definite").
        pri, mu, cov = fit_gmm(J, K, random_state=self.random_state, reg_covar=2 * reg, min_scale=MIN_SCALE)
        Sx = cov[:, :d, :d]
        Svx = cov[:, d:, :d]
        A = np.swapaxes(np.linalg.solve(Sx, np.swapaxes(Svx, 1, 2)), 1, 2)
        sym = 0.5 * (A + np.swapaxes(A, 1, 2))
        lam, Vec = np.linalg.eigh(sym)
        lam = np.minimum(lam, -2.0 * margin)
        A = (Vec * lam[:, None, :]) @ np.swapaxes(Vec, 1, 2) + 0.5 * (A - np.swapaxes(A, 1, 2))
        # EM responsibilities on the joint data → residual covariances of v − A z
        from lfdpipe.models.gmr import log_gaussian
        lg = log_gaussian(J, mu, cov) + np.log(pri)[None, :]
        resp = np.exp(lg - _lse0(lg.T)[:, None])                    # (N, K)
        e = Vn[None, :, :] - np.einsum("kij,nj->kni", A, Z)
        wsum = resp.sum(axis=0) + 1e-12
        Dv = np.einsum("nk,kni,knj->kij", resp, e, e) / wsum[:, None, None] + 2 * reg * np.eye(d)
        lam_s, Vs = np.linalg.eigh(Sx)                 # keep Σ_z − rI ≻ 0 for the Cholesky in pack()
        Sx = (Vs * np.maximum(lam_s, 2 * reg)[:, None, :]) @ np.swapaxes(Vs, 1, 2)
        return lay.pack(np.log(pri), mu[:, :d], Sx, A, Dv, reg, margin)

    @classmethod
    def linear(cls, attractor: np.ndarray, gain: float, spread: float) -> SEDS:
        """The linear DS ẋ = −k (x − x*) as a fitted one-component SEDS (a fallback model).

        Parameters
        ----------
        attractor : ndarray, shape (d,)
            x*, units of x.
        gain : float
            k > 0, 1/s: every coordinate converges as exp(−k t).
        spread : float
            σ > 0, units of x: Σ_x = σ² I. With one component it does not change f; it only
            makes the stored GMM a proper one (Σ_ẋx = A Σ_x, Σ_ẋ = A Σ_x Aᵀ + (k σ)² r I).

        Returns
        -------
        SEDS
            Fitted (``n_components=1``), with A = −k I, b = k x*, μ = (x*, 0); its stability is
            checked like any fit (A + Aᵀ = −2k I ≺ 0).
        """
        x_star = np.asarray(attractor, dtype=float).reshape(-1)
        k, sigma = float(gain), float(spread)
        if not (np.isfinite(k) and k > 0 and np.isfinite(sigma) and sigma > 0):
            raise ValueError(f"gain={gain!r} and spread={spread!r}; expected positive numbers")
        d = x_star.shape[0]
        model = cls(n_components=1)
        eye = np.eye(d)
        A = -k * eye
        Sx = sigma ** 2 * eye
        Svx = A @ Sx
        Sv = A @ Sx @ A.T + (k * sigma) ** 2 * float(model.reg_covar) * eye
        model.attractor_ = x_star
        model.priors_ = np.ones(1)
        model.means_ = np.concatenate([x_star, np.zeros(d)])[None, :]
        model.covariances_ = np.block([[Sx, Svx.T], [Svx, Sv]])[None, :, :]
        model.A_ = A[None, :, :]
        model.b_ = (-A @ x_star)[None, :]
        model.n_features_in_ = d
        model.scale_ = np.array([sigma, k * sigma])
        model.loss_ = model.init_loss_ = float("nan")
        model.n_iter_ = 0
        model.optimizer_message_ = "linear DS, not fitted"
        model.stability_ = model.check_stability()
        model.fit_time_ = 0.0
        return model

    # ------------------------------------------------------------------------- inference
    def _check_fitted(self):
        if not hasattr(self, "A_"):
            from sklearn.exceptions import NotFittedError
            raise NotFittedError("This SEDS instance is not fitted yet; call fit() or from_dict() first")

    def responsibilities(self, x: np.ndarray) -> np.ndarray:
        """h_k(x), shape (n, K), for x of shape (n, d) (metres)."""
        self._check_fitted()
        d = self.n_features_in_
        x = np.atleast_2d(np.asarray(x, dtype=float))
        return np.exp(log_responsibilities(x, self.priors_, self.means_[:, :d],
                                           self.covariances_[:, :d, :d]))

    def predict(self, x: np.ndarray) -> np.ndarray:
        """Velocities f(x).

        Parameters
        ----------
        x : ndarray, shape (n, d) or (d,)
            Positions, metres.

        Returns
        -------
        ndarray, same shape as x
            ẋ, m/s.
        """
        self._check_fitted()
        x = np.asarray(x, dtype=float)
        single = x.ndim == 1
        x2 = np.atleast_2d(x)
        if x2.shape[1] != self.n_features_in_:
            raise ValueError(f"x has {x2.shape[1]} columns, the model was fitted with {self.n_features_in_}")
        h = self.responsibilities(x2)
        y = np.einsum("nk,kij,nj->ni", h, self.A_, x2) + h @ self.b_
        return y[0] if single else y

    def integrate(self, x0: np.ndarray, dt: float, n_steps: int, method: str = "euler") -> np.ndarray:
        """Roll the DS out from ``x0``.

        Parameters
        ----------
        x0 : ndarray, shape (d,) or (m, d)
            Start position(s), metres.
        dt : float
            Step, seconds.
        n_steps : int
        method : {"euler", "rk4"}
            Explicit Euler, x_{t+1} = x_t + f(x_t) dt (Alg. 2 of the paper), or classical RK4.

        Returns
        -------
        ndarray, shape (n_steps + 1, d) or (n_steps + 1, m, d)
            Positions, metres; row 0 is ``x0``.
        """
        self._check_fitted()
        x = np.atleast_2d(np.asarray(x0, dtype=float)).copy()
        out = np.empty((int(n_steps) + 1,) + x.shape)
        out[0] = x
        f = self.predict
        for t in range(int(n_steps)):
            if method == "euler":
                x = x + dt * f(x)
            elif method == "rk4":
                k1 = f(x)
                k2 = f(x + 0.5 * dt * k1)
                k3 = f(x + 0.5 * dt * k2)
                k4 = f(x + dt * k3)
                x = x + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
            else:
                raise ValueError(f"method={method!r}; expected 'euler' or 'rk4'")
            out[t + 1] = x
        return out[:, 0, :] if np.asarray(x0).ndim == 1 else out

    # ------------------------------------------------------------------------- stability
    def check_stability(self, raise_error: bool = True, rtol: float = 1e-8) -> StabilityReport:
        """Verify the SEDS conditions numerically on the fitted parameters.

        Checks, for every k: λ_max(A_k + A_kᵀ) < 0; the joint covariance Σ_k is positive
        definite; ‖b_k + A_k x*‖ ≤ rtol·scale; and that (A_k, b_k) are the GMR regression of the
        stored GMM (A_k Σ_x,k = Σ_ẋx,k, μ_ẋ,k = A_k μ_x,k + b_k), so the DS is the GMM's GMR.

        Raises
        ------
        StabilityError
            If a condition is violated and ``raise_error``; the message names the component.
        """
        self._check_fitted()
        d = self.n_features_in_
        A, b, xs = self.A_, self.b_, self.attractor_
        eig_sym = np.linalg.eigvalsh(A + np.swapaxes(A, 1, 2)).max(axis=1)
        eig_cov = min_correlation_eigenvalue(self.covariances_)
        v_scale = max(float(np.abs(self.means_[:, d:]).max()), float(np.abs(b).max()),
                      float(np.abs(A @ xs).max()), 1e-300)
        b_res = np.linalg.norm(b + A @ xs, axis=1) / v_scale
        Sx = self.covariances_[:, :d, :d]
        Svx = self.covariances_[:, d:, :d]
        gmr_res = np.maximum(
            np.abs(A @ Sx - Svx).max(axis=(1, 2)) / max(float(np.abs(Svx).max()), 1e-300),
            np.abs(self.means_[:, d:] - np.einsum("kij,kj->ki", A, self.means_[:, :d]) - b).max(axis=1) / v_scale)
        problems = []
        for k in range(A.shape[0]):
            if not eig_sym[k] < 0:
                problems.append(f"component {k}: max eigenvalue of A_k + A_kᵀ is {eig_sym[k]:.3g} (must be < 0)")
            if not eig_cov[k] > 0:
                problems.append(f"component {k}: covariance not positive definite (min eigenvalue {eig_cov[k]:.3g})")
            if not b_res[k] <= rtol:
                problems.append(f"component {k}: ‖b_k + A_k x*‖ is {b_res[k]:.3g} of the velocity scale (must be ≤ {rtol:g})")
            if not gmr_res[k] <= 1e-6:
                problems.append(f"component {k}: A_k, b_k disagree with the GMM by {gmr_res[k]:.3g} (relative)")
        pri = np.asarray(self.priors_)
        if not (np.all(pri > 0) and abs(pri.sum() - 1.0) < 1e-9):
            problems.append(f"priors must be positive and sum to 1, got sum {pri.sum():.12g}, min {pri.min():.3g}")
        report = StabilityReport(float(eig_sym.max()), float(eig_cov.min()), float(b_res.max()),
                                 float(gmr_res.max()), not problems)
        if problems and raise_error:
            raise StabilityError("SEDS model is not provably stable at the attractor: " + "; ".join(problems))
        return report

    # ------------------------------------------------------------------------ exchange
    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON description (lists of floats; no pickles) of the parameters and fit."""
        self._check_fitted()
        return {
            "schema": SCHEMA,
            "params": self.get_params(),
            "attractor": self.attractor_.tolist(),
            "priors": self.priors_.tolist(),
            "means": self.means_.tolist(),
            "covariances": self.covariances_.tolist(),
            "A": self.A_.tolist(),
            "b": self.b_.tolist(),
            "scale": self.scale_.tolist(),
            "fit": {"loss": self.loss_, "init_loss": self.init_loss_, "n_iter": self.n_iter_},
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any], source: str | None = None) -> SEDS:
        """Rebuild a fitted model from :meth:`to_dict` output; the stability is re-checked.

        Raises
        ------
        StabilityError, LfdpipeError
            On a wrong schema, inconsistent shapes, or a model that is not stable.
        """
        if data.get("schema") != SCHEMA:
            raise LfdpipeError(source, f"schema is {data.get('schema')!r}, expected {SCHEMA!r}")
        try:
            model = cls(**data.get("params", {}))
            model.attractor_ = np.asarray(data["attractor"], dtype=float)
            model.priors_ = np.asarray(data["priors"], dtype=float)
            model.means_ = np.asarray(data["means"], dtype=float)
            model.covariances_ = np.asarray(data["covariances"], dtype=float)
            model.A_ = np.asarray(data["A"], dtype=float)
            model.b_ = np.asarray(data["b"], dtype=float)
            model.scale_ = np.asarray(data.get("scale", [1.0, 1.0]), dtype=float)
        except (KeyError, TypeError, ValueError) as exc:
            raise LfdpipeError(source, f"SEDS model is missing or has a malformed field: {exc}") from None
        d = model.attractor_.shape[0] if model.attractor_.ndim == 1 else -1
        K = model.priors_.shape[0] if model.priors_.ndim == 1 else -1
        expected = {"attractor": (d,), "priors": (K,), "means": (K, 2 * d), "covariances": (K, 2 * d, 2 * d),
                    "A": (K, d, d), "b": (K, d)}
        for name, shape in expected.items():
            got = getattr(model, "attractor_" if name == "attractor" else f"{name}_").shape
            if d < 1 or K < 1 or got != shape:
                raise LfdpipeError(source, f"field {name!r} has shape {got}, expected {shape}")
        model.n_features_in_ = d
        fit = data.get("fit", {})
        model.loss_ = float(fit.get("loss", np.nan))
        model.init_loss_ = float(fit.get("init_loss", np.nan))
        model.n_iter_ = int(fit.get("n_iter", 0))
        model.stability_ = model.check_stability()
        return model
