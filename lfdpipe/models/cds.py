"""CDS: Coupled Dynamical Systems for position and orientation (Shukla & Billard 2012).

As used by Pais et al., Alg. 2: a master DS drives the position, a coupling function maps the
master's distance to its attractor onto a desired orientation, and a slave DS drives the
orientation towards that desired orientation,

    ẋ   = f_x(x)                               master, SEDS on (x, ẋ) with attractor x*
    r_d = Ψ(β γ(x)) − Ψ(0),  γ(x) = ‖x − x*‖   coupling, GMR of a GMM over (γ, r)
    ṙ   = α f_r(r − r_d)                       slave, SEDS with attractor 0

Conventions and choices
-----------------------
* Positions x (n, 3) in metres, orientations q (n, 4) unit quaternions (w, x, y, z), both in one
  task frame; velocities by ``np.gradient`` with the sample period ``dt`` (seconds).
* x* defaults to the mean of the demos' last positions, q* to ``Rotation.mean`` of the demos'
  last orientations.
* Orientation coordinate r = rotation vector of q*⁻¹ ⊗ q (rad, 3-vector, in the attractor's
  frame), so the orientation attractor is r = 0 and q = q* ⊗ exp(r). The rotation vector wraps
  around at |r| = π, so every demo orientation must lie within π of q*: ``fit`` raises
  ValueError if any |r| > π − 0.05. ṙ (rad/s) is the derivative of this coordinate; it equals
  the angular velocity (attractor frame) only near q*.
* Ψ(0) is subtracted so that r_d(0) = 0 exactly: Ψ(0) is the GMR at γ = 0, which is close to
  but not exactly 0 (the demos' ends scatter about q*); without the shift the coupled system
  would settle at q* ⊗ exp(Ψ(0)) instead of q*. The shift is a constant, the coupling's shape is
  unchanged (Shukla's reference code applies the same correction).
* What the slave is fitted on (``slave_input``): ``"orientation"`` (default) fits f_r on the
  demos' own (r, ṙ), as in Pais et al. ("P(r, ṙ | θ_r)") and Shukla & Billard, and evaluates
  it at r − r_d. ``"error"`` fits f_r on (r − r_d(γ(x)), ṙ) with Ψ at β = 1. The latter is
  ill-posed when the demos follow the coupling closely: r − r_d is then only the coupling's
  fitting error while ṙ is not, so the slave's gains depend strongly on ``random_state``
  (stiff components need a tiny Euler step; the measured range is in ``docs/models.md``,
  "Slave data").
* α (speed of the slave) and β (amplitude: how early the orientation is pulled in) are scalar
  execution-time parameters, default 1.0; they do not change the fitted parameters. Pais et al.
  suggest estimating them from the demos' variance; that is not done here. With the default
  ``slave_input`` the orientation lags the coupling by the e that solves α f_r(e) = ṙ_d, so
  α > 1 (Shukla & Billard use up to 5) gives tighter synchronisation.
* Convergence: the master is globally asymptotically stable at x* (SEDS), so γ → 0 and
  r_d → 0; with e = r − r_d, eᵀ f_r(e) ≤ −c ‖e‖² (SEDS conditions) makes ė = α f_r(e) − ṙ_d
  input-to-state stable, so e → 0 and r → 0, i.e. q → q*, for α > 0.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation
from sklearn.base import BaseEstimator

from lfdpipe.errors import LfdpipeError
from lfdpipe.models.gmr import fit_gmm, gmr, min_correlation_eigenvalue
from lfdpipe.models.seds import SEDS, StabilityError
from lfdpipe.rotations import rotation_from_wxyz, rotation_to_wxyz, sign_continuous

__all__ = ["CDS", "SCHEMA"]

SCHEMA = "lfdpipe.models.cds/1"
MAX_ANGLE = np.pi - 0.05     # rad, largest |r| accepted in the demos
ORIENTATION_FLOOR_RAD = 1e-3  # rad, floor of the spread of r in the coupling GMM (see fit_gmm)
_UNIT_TOL = 1e-6


def linear_gain(duration_s: float) -> float:
    """k (1/s) of a linear fallback DS: exp(−k T) = 5 % after the demos' duration T (k = 3/T, T ≥ 0.1 s)."""
    return 3.0 / max(float(duration_s), 0.1)


def _as_quat(q, name: str) -> np.ndarray:
    q = np.asarray(q, dtype=float)
    if q.ndim == 0 or q.shape[-1] != 4:
        raise ValueError(f"{name} has shape {q.shape}, expected (..., 4) quaternions (w, x, y, z)")
    err = np.abs(np.linalg.norm(q, axis=-1) - 1.0)
    if not np.all(np.isfinite(q)) or np.any(err > _UNIT_TOL):
        raise ValueError(f"{name} must hold finite unit quaternions (w, x, y, z); largest | ‖q‖ − 1 | "
                         f"is {np.nanmax(np.where(np.isfinite(err), err, np.inf)):.3g} (tolerance {_UNIT_TOL:g})")
    return q


def _demo_list(a) -> list[np.ndarray]:
    if isinstance(a, np.ndarray) and a.ndim == 3:
        return list(a)
    if isinstance(a, np.ndarray) or not isinstance(a, Sequence):
        return [np.asarray(a, dtype=float)]
    return [np.asarray(b, dtype=float) for b in a]


class CDS(BaseEstimator):
    """Coupled position/orientation DS (master SEDS, GMR coupling, slave SEDS).

    Parameters
    ----------
    n_components : int, default 5
        Gaussians of the master SEDS on (x, ẋ).
    n_components_orientation : int, default 5
        Gaussians of the slave SEDS f_r.
    n_components_coupling : int, default 3
        Gaussians of the coupling GMM on (γ, r).
    objective, max_iter, tol, stall_tol, n_iter_no_change, reg_covar, stability_margin, subsample
        Passed to both :class:`~lfdpipe.models.seds.SEDS` models; ``reg_covar`` and
        ``subsample`` also apply to the coupling GMM.
    random_state : int or None, default None
        Seed of every EM initialisation; a fixed value makes ``fit`` deterministic.
    alpha : float, default 1.0
        Slave speed α > 0 (ṙ = α f_r(r − r_d)); execution time only.
    beta : float, default 1.0
        Coupling amplitude β ≥ 0 (r_d = Ψ(βγ) − Ψ(0)); execution time only.
    slave_input : {"orientation", "error"}, default "orientation"
        Fit the slave on (r, ṙ) or on (r − r_d, ṙ); see the module docstring.

    Attributes
    ----------
    attractor_ : ndarray, shape (3,)
        x*, metres, task frame.
    attractor_quat_ : ndarray, shape (4,)
        q*, unit quaternion (w, x, y, z) with w ≥ 0, task frame.
    position_ : SEDS
        Master, on (x, ẋ), metres and m/s.
    orientation_ : SEDS
        Slave f_r, rad → rad/s, attractor 0 (fitted as ``slave_input`` says).
    coupling_priors_ : ndarray, shape (Kc,)
    coupling_means_ : ndarray, shape (Kc, 4)
        Rows (γ in metres, r in rad).
    coupling_covariances_ : ndarray, shape (Kc, 4, 4)
    orientation_fallback_ : str or None
        Why the slave is the linear DS ṙ = −k r (:meth:`SEDS.linear`) rather than fitted: no
        demonstration turns the tool by ``ORIENTATION_FLOOR_RAD`` (1e-3 rad) or more. None
        when it was fitted.
    fit_time_ : float
        Seconds spent in ``fit``.
    """

    def __init__(self, n_components: int = 5, n_components_orientation: int = 5,
                 n_components_coupling: int = 3, objective: str = "likelihood", max_iter: int = 1000,
                 tol: float = 1e-9, random_state: int | None = None, reg_covar: float = 1e-4,
                 stability_margin: float = 1e-3, subsample: int = 1, alpha: float = 1.0,
                 beta: float = 1.0, slave_input: str = "orientation", stall_tol: float = 1e-6,
                 n_iter_no_change: int = 10):
        self.n_components = n_components
        self.n_components_orientation = n_components_orientation
        self.n_components_coupling = n_components_coupling
        self.objective = objective
        self.max_iter = max_iter
        self.tol = tol
        self.random_state = random_state
        self.reg_covar = reg_covar
        self.stability_margin = stability_margin
        self.subsample = subsample
        self.alpha = alpha
        self.beta = beta
        self.slave_input = slave_input
        self.stall_tol = stall_tol
        self.n_iter_no_change = n_iter_no_change

    def _seds(self, n_components: int) -> SEDS:
        return SEDS(n_components=n_components, objective=self.objective, max_iter=self.max_iter,
                    tol=self.tol, random_state=self.random_state, reg_covar=self.reg_covar,
                    stability_margin=self.stability_margin, subsample=self.subsample,
                    stall_tol=self.stall_tol, n_iter_no_change=self.n_iter_no_change)

    # --------------------------------------------------------------------------- fitting
    def fit(self, x, q, dt: float, attractor=None, attractor_quat=None) -> CDS:
        """Fit master, coupling and slave.

        Parameters
        ----------
        x : list of ndarray, shapes (n_i, 3)
            Positions, metres, task frame (one array counts as one demo).
        q : list of ndarray, shapes (n_i, 4)
            Orientations, unit quaternions (w, x, y, z), task frame, within π − 0.05 rad of q*.
        dt : float
            Sample period, seconds.
        attractor : ndarray, shape (3,), optional
            x*, metres. Default: mean of the demos' last positions.
        attractor_quat : ndarray, shape (4,), optional
            q*, (w, x, y, z). Default: ``Rotation.mean`` of the demos' last orientations.

        Returns
        -------
        self
        """
        start = time.perf_counter()
        if self.slave_input not in ("orientation", "error"):
            raise ValueError(f"slave_input={self.slave_input!r}; expected 'orientation' or 'error'")
        xs, qs = _demo_list(x), _demo_list(q)
        if len(xs) != len(qs) or not xs:
            raise ValueError(f"x and q must hold the same number of demos (got {len(xs)} and {len(qs)})")
        if not (np.isfinite(dt) and dt > 0):
            raise ValueError(f"dt={dt!r}; expected a positive number of seconds")
        for i, (a, b) in enumerate(zip(xs, qs)):
            if a.ndim != 2 or a.shape[1] != 3 or b.shape != (a.shape[0], 4) or a.shape[0] < 2:
                raise ValueError(f"demo {i}: x {a.shape} and q {b.shape} must have shapes (n, 3) and (n, 4), n ≥ 2")
            _as_quat(b, f"demo {i}: q")
        if attractor is None:
            attractor = np.mean([a[-1] for a in xs], axis=0)
        attractor = np.asarray(attractor, dtype=float).reshape(-1)
        if attractor.shape != (3,):
            raise ValueError(f"attractor has shape {attractor.shape}, expected (3,)")
        if attractor_quat is None:
            q_star = rotation_to_wxyz(rotation_from_wxyz(np.array([b[-1] for b in qs])).mean())
        else:
            q_star = _as_quat(np.asarray(attractor_quat, dtype=float).reshape(-1), "attractor_quat")
            if q_star.shape != (4,):
                raise ValueError(f"attractor_quat has shape {np.shape(attractor_quat)}, expected (4,)")
        self.attractor_ = attractor
        self.attractor_quat_ = q_star if q_star[0] >= 0 else -q_star
        self._r_star = rotation_from_wxyz(self.attractor_quat_)

        rs = []
        for i, b in enumerate(qs):
            r = (self._r_star.inv() * rotation_from_wxyz(b)).as_rotvec()
            ang = np.linalg.norm(r, axis=1)
            if ang.max() > MAX_ANGLE:
                j = int(ang.argmax())
                raise ValueError(f"demo {i}, sample {j}: orientation is {ang[j]:.3f} rad from the attractor "
                                 f"orientation; CDS needs every demo orientation within π − 0.05 rad of q* "
                                 f"(the rotation vector wraps around at π)")
            rs.append(r)
        vs = [np.gradient(a, dt, axis=0) for a in xs]
        rdots = [np.gradient(r, dt, axis=0) for r in rs]

        self.position_ = self._seds(self.n_components).fit(xs, vs, attractor=attractor)
        step = max(int(self.subsample), 1)
        gam = [np.linalg.norm(a - attractor, axis=1) for a in xs]
        J = np.vstack([np.column_stack([g, r])[::step] for g, r in zip(gam, rs)])
        # floors of the columns' spread (see fit_gmm): 1e-3 of the RMS distance γ (at least
        # 1 µm) and 1e-3 rad on r; an orientation held constant up to noise would otherwise
        # give coupling covariances that are numerically singular
        gamma_floor = max(1e-3 * float(np.sqrt(np.mean(J[:, 0] ** 2))), 1e-6)
        self.coupling_priors_, self.coupling_means_, self.coupling_covariances_ = fit_gmm(
            J, int(self.n_components_coupling), random_state=self.random_state, reg_covar=self.reg_covar,
            min_scale=[gamma_floor, ORIENTATION_FLOOR_RAD, ORIENTATION_FLOOR_RAD, ORIENTATION_FLOOR_RAD])
        turn = max(float(np.linalg.norm(r - r[0], axis=1).max()) for r in rs)
        if turn < ORIENTATION_FLOOR_RAD:
            # no demo turns the tool: the slave would be fitted on rounding noise (1e-16 rad),
            # with arbitrary gains; the linear slave holds q* instead, at the rate that covers
            # 95 % of the way in the demos' median duration
            duration = float(np.median([a.shape[0] * dt for a in xs]))
            spread = max(float(np.sqrt(np.mean(np.vstack(rs) ** 2))), ORIENTATION_FLOOR_RAD)
            self.orientation_ = SEDS.linear(np.zeros(3), linear_gain(duration), spread)
            self.orientation_fallback_ = (f"orientation: linear DS (no demonstration turns the tool by "
                                          f"{ORIENTATION_FLOOR_RAD:g} rad or more)")
        else:
            es = rs if self.slave_input == "orientation" else [r - self._desired(g, 1.0) for g, r in zip(gam, rs)]
            self.orientation_ = self._seds(self.n_components_orientation).fit(es, rdots, attractor=np.zeros(3))
            self.orientation_fallback_ = None
        self.check_stability()
        self.fit_time_ = time.perf_counter() - start
        return self

    @classmethod
    def linear(cls, attractor: np.ndarray, attractor_quat: np.ndarray, gain: float, spread_m: float,
               spread_rad: float = 0.1, alpha: float = 1.0, beta: float = 1.0) -> CDS:
        """A fallback CDS: ẋ = −k (x − x*), ṙ = −α k (r − r_d) with r_d ≡ 0 (no coupling).

        Every part is a one-component model, so it is exchanged, executed and checked like a
        fitted CDS: the master and the slave are :meth:`SEDS.linear`, and the coupling is one
        Gaussian over (γ, r) with no covariance between them, whose GMR is the constant 0.

        Parameters
        ----------
        attractor : ndarray, shape (3,)
            x*, metres.
        attractor_quat : ndarray, shape (4,)
            q*, unit quaternion (w, x, y, z).
        gain : float
            k > 0, 1/s, of both the position and the orientation.
        spread_m, spread_rad : float
            Σ of the position (m) and orientation (rad) components (see :meth:`SEDS.linear`).
        alpha, beta : float
            As in the constructor.
        """
        model = cls(n_components=1, n_components_orientation=1, n_components_coupling=1, alpha=alpha, beta=beta)
        x_star = np.asarray(attractor, dtype=float).reshape(3)
        q = _as_quat(np.asarray(attractor_quat, dtype=float).reshape(4), "attractor_quat")
        model.attractor_ = x_star
        model.attractor_quat_ = q if q[0] >= 0 else -q
        model._r_star = rotation_from_wxyz(model.attractor_quat_)
        model.position_ = SEDS.linear(x_star, gain, spread_m)
        model.orientation_ = SEDS.linear(np.zeros(3), gain, spread_rad)
        model.coupling_priors_ = np.ones(1)
        model.coupling_means_ = np.array([[float(spread_m), 0.0, 0.0, 0.0]])
        model.coupling_covariances_ = np.diag([float(spread_m) ** 2] + [float(spread_rad) ** 2] * 3)[None, :, :]
        model.check_stability()
        model.orientation_fallback_ = None
        model.fit_time_ = 0.0
        return model

    # ------------------------------------------------------------------------- inference
    def _check_fitted(self):
        if not hasattr(self, "orientation_"):
            from sklearn.exceptions import NotFittedError
            raise NotFittedError("This CDS instance is not fitted yet; call fit() or from_dict() first")

    def _desired(self, gamma: np.ndarray, beta: float | None = None) -> np.ndarray:
        """r_d = Ψ(βγ) − Ψ(0), shape (n, 3) rad, for γ of shape (n,) metres."""
        b = float(self.beta if beta is None else beta)
        g = np.append(b * np.asarray(gamma, dtype=float).reshape(-1), 0.0)[:, None]
        psi = gmr(g, self.coupling_priors_, self.coupling_means_, self.coupling_covariances_, [0], [1, 2, 3])
        return psi[:-1] - psi[-1]

    def desired_orientation(self, x: np.ndarray) -> np.ndarray:
        """r_d(γ(x)), shape (n, 3) rad (attractor frame), for x of shape (n, 3) metres."""
        self._check_fitted()
        x = np.atleast_2d(np.asarray(x, dtype=float))
        return self._desired(np.linalg.norm(x - self.attractor_, axis=1))

    def to_r(self, q: np.ndarray) -> np.ndarray:
        """Rotation vector of q*⁻¹ ⊗ q, shape (n, 3) rad, for q of shape (n, 4) (w, x, y, z)."""
        self._check_fitted()
        q = np.atleast_2d(_as_quat(q, "q"))
        return (self._r_star.inv() * rotation_from_wxyz(q)).as_rotvec()

    def from_r(self, r: np.ndarray) -> np.ndarray:
        """q* ⊗ exp(r), shape (n, 4) (w, x, y, z), for r of shape (n, 3) rad."""
        self._check_fitted()
        return rotation_to_wxyz(self._r_star * Rotation.from_rotvec(np.atleast_2d(r)))

    def predict(self, x: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Rates of the coupled system.

        Parameters
        ----------
        x : ndarray, shape (n, 3) or (3,)
            Positions, metres, task frame.
        q : ndarray, shape (n, 4) or (4,)
            Orientations, unit quaternions (w, x, y, z), task frame.

        Returns
        -------
        xdot : ndarray, same shape as x
            m/s, task frame.
        rdot : ndarray, same shape as x
            ṙ, rad/s, derivative of the rotation vector r (attractor frame).
        """
        self._check_fitted()
        single = np.ndim(x) == 1
        x2 = np.atleast_2d(np.asarray(x, dtype=float))
        r = self.to_r(q)
        if x2.shape[1] != 3 or r.shape[0] != x2.shape[0]:
            raise ValueError(f"x {np.shape(x)} and q {np.shape(q)} must have shapes (n, 3) and (n, 4)")
        xd = self.position_.predict(x2)
        rd = float(self.alpha) * self.orientation_.predict(r - self._desired(np.linalg.norm(x2 - self.attractor_, axis=1)))
        return (xd[0], rd[0]) if single else (xd, rd)

    def step(self, x: np.ndarray, q: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """One explicit Euler step (Alg. 2): x + ẋ dt and q* ⊗ exp(r + ṙ dt), both from (x, q).

        Shapes as :meth:`predict`; ``dt`` in seconds.
        """
        xd, rd = self.predict(x, q)
        r = self.to_r(q).reshape(np.shape(xd)) + dt * rd
        return np.asarray(x, dtype=float) + dt * xd, self.from_r(r).reshape(np.shape(q))

    def integrate(self, x0: np.ndarray, q0: np.ndarray, dt: float, n_steps: int) -> tuple[np.ndarray, np.ndarray]:
        """Euler roll-out of the coupled system.

        Parameters
        ----------
        x0 : ndarray, shape (3,) or (m, 3)
            Start position(s), metres, task frame.
        q0 : ndarray, shape (4,) or (m, 4)
            Start orientation(s), (w, x, y, z), task frame.
        dt : float
            Step, seconds.
        n_steps : int

        Returns
        -------
        xs : ndarray, shape (n_steps + 1, 3) or (n_steps + 1, m, 3)
            Metres; row 0 is x0.
        qs : ndarray, shape (n_steps + 1, 4) or (n_steps + 1, m, 4)
            (w, x, y, z), sign-continuous in time, row 0 is q0.
        """
        self._check_fitted()
        x = np.atleast_2d(np.asarray(x0, dtype=float)).copy()
        q = np.atleast_2d(_as_quat(q0, "q0")).copy()
        xs, qs = np.empty((int(n_steps) + 1,) + x.shape), np.empty((int(n_steps) + 1,) + q.shape)
        xs[0], qs[0] = x, q
        for t in range(int(n_steps)):
            x, q = self.step(x, q, dt)
            xs[t + 1], qs[t + 1] = x, q
        for j in range(q.shape[0]):
            c = sign_continuous(qs[:, j])
            qs[:, j] = c if c[0] @ qs[0, j] > 0 else -c
        return (xs[:, 0], qs[:, 0]) if np.ndim(x0) == 1 else (xs, qs)

    # ------------------------------------------------------------------------- stability
    def check_stability(self) -> dict[str, Any]:
        """Re-check both SEDS models, the coupling GMM and α, β.

        Returns
        -------
        dict
            ``position`` and ``orientation``: :class:`~lfdpipe.models.seds.StabilityReport`;
            ``coupling_min_eig``: smallest eigenvalue of the coupling covariances scaled to a unit
            diagonal (dimensionless, > 0).

        Raises
        ------
        StabilityError
            A SEDS condition fails, the slave's attractor is not 0, a coupling covariance is not
            positive definite, the coupling priors are not a distribution, or α ≤ 0, β < 0.
        """
        self._check_fitted()
        reports = {}
        for name in ("position", "orientation"):
            try:
                reports[name] = getattr(self, f"{name}_").check_stability()
            except StabilityError as exc:
                raise StabilityError(f"{name} model: {exc.message}") from None
        problems = []
        if np.abs(self.orientation_.attractor_).max() > 0:
            problems.append(f"orientation model attractor is {self.orientation_.attractor_.tolist()}, must be 0")
        eig = min_correlation_eigenvalue(self.coupling_covariances_)
        problems += [f"coupling component {k}: covariance not positive definite (min eigenvalue {e:.3g})"
                     for k, e in enumerate(eig) if not e > 0]
        pri = self.coupling_priors_
        if not (np.all(pri > 0) and abs(pri.sum() - 1.0) < 1e-9):
            problems.append(f"coupling priors must be positive and sum to 1, got sum {pri.sum():.12g}")
        if not (np.isfinite(self.alpha) and self.alpha > 0):
            problems.append(f"alpha={self.alpha!r}, must be > 0")
        if not (np.isfinite(self.beta) and self.beta >= 0):
            problems.append(f"beta={self.beta!r}, must be ≥ 0")
        if problems:
            raise StabilityError("CDS model is not provably stable: " + "; ".join(problems))
        reports["coupling_min_eig"] = float(eig.min())
        return reports

    # ------------------------------------------------------------------------ exchange
    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON description: the two nested SEDS dicts, the coupling GMM, x*, q*, α, β."""
        self._check_fitted()
        params = {k: v for k, v in self.get_params().items() if k not in ("alpha", "beta")}
        return {
            "schema": SCHEMA,
            "params": params,
            "attractor": self.attractor_.tolist(),
            "attractor_quat": self.attractor_quat_.tolist(),
            "alpha": float(self.alpha),
            "beta": float(self.beta),
            "position": self.position_.to_dict(),
            "orientation": self.orientation_.to_dict(),
            "coupling": {"priors": self.coupling_priors_.tolist(), "means": self.coupling_means_.tolist(),
                         "covariances": self.coupling_covariances_.tolist()},
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any], source: str | None = None) -> CDS:
        """Rebuild a fitted model from :meth:`to_dict` output; shapes and stability are re-checked.

        Raises
        ------
        StabilityError, LfdpipeError
            On a wrong schema, a missing or malformed field (named in the message), or a model
            that is not stable.
        """
        if not isinstance(data, dict) or data.get("schema") != SCHEMA:
            got = data.get("schema") if isinstance(data, dict) else type(data).__name__
            raise LfdpipeError(source, f"schema is {got!r}, expected {SCHEMA!r}")

        def field(path: str, shape: tuple[int, ...] | None = None):
            node: Any = data
            try:
                for key in path.split("."):
                    node = node[key]
                arr = np.asarray(node, dtype=float)
            except (KeyError, TypeError, ValueError) as exc:
                raise LfdpipeError(source, f"CDS field {path!r} is missing or malformed: {exc}") from None
            if shape is not None and (arr.shape != shape or not np.all(np.isfinite(arr))):
                raise LfdpipeError(source, f"CDS field {path!r} has shape {arr.shape}, expected {shape} finite values")
            return arr

        try:
            model = cls(**data.get("params", {}))
        except TypeError as exc:
            raise LfdpipeError(source, f"CDS field 'params' is malformed: {exc}") from None
        model.alpha, model.beta = float(field("alpha", ())), float(field("beta", ()))
        model.attractor_ = field("attractor", (3,))
        q = field("attractor_quat", (4,))
        if abs(np.linalg.norm(q) - 1.0) > _UNIT_TOL:
            raise LfdpipeError(source, f"CDS field 'attractor_quat' must be a unit quaternion, norm is {np.linalg.norm(q):.6g}")
        model.attractor_quat_ = q
        model._r_star = rotation_from_wxyz(q)
        K = field("coupling.priors").reshape(-1).shape[0]
        model.coupling_priors_ = field("coupling.priors", (K,))
        model.coupling_means_ = field("coupling.means", (K, 4))
        model.coupling_covariances_ = field("coupling.covariances", (K, 4, 4))
        for name in ("position", "orientation"):
            if not isinstance(data.get(name), dict):
                raise LfdpipeError(source, f"CDS field {name!r} is missing or not a SEDS dict")
            try:
                seds = SEDS.from_dict(data[name], source)
            except StabilityError as exc:
                raise StabilityError(f"{name} model: {exc.message}", source) from None
            except LfdpipeError as exc:
                raise LfdpipeError(source, f"CDS field {name!r}: {exc.message}") from None
            if seds.n_features_in_ != 3:
                raise LfdpipeError(source, f"CDS field {name!r}: SEDS dimension is {seds.n_features_in_}, expected 3")
            setattr(model, f"{name}_", seds)
        if not np.allclose(model.position_.attractor_, model.attractor_, rtol=0, atol=1e-12):
            raise LfdpipeError(source, "CDS field 'attractor' differs from the position model's attractor")
        try:
            model.check_stability()
        except StabilityError as exc:
            raise StabilityError(exc.message, source) from None
        return model
