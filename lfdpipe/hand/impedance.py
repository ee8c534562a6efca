"""Windowed, constrained least squares for an object impedance and its reference (Li et al., eq. 11–14).

Within a short window of ``N_t`` samples the impedance and the reference are taken as constant, and the
manipulating wrench obeys (eq. 11)

    f(i) = D (ẋ_r − ẋ(i)) + K (x_r − x(i)),   i = 1 … N_t.

Constant over the window, the reference has ``ẋ_r = 0`` (this is the window's own assumption, which
eq. 12 leaves implicit: with ``ẋ_r`` free, ``K x_r + D ẋ_r`` is one constant and the two are not
identifiable apart). :func:`fit_window` minimises (eq. 12, or eq. 13 without damping)

    Σ_i ‖f(i) − K (x_r − x(i)) + D ẋ(i)‖²

subject to eq. 14: ``K`` positive semi-definite with ``K_ij <= k_lim``; ``‖x_r − x(i)‖ <= Δx_lim`` for
every sample; and ``‖ẋ_r − ẋ(i)‖ = ‖ẋ(i)‖ <= Δẋ_lim``, which with ``ẋ_r = 0`` involves no unknown: it
is the window's admissibility (:func:`windowed_fits` rejects a window that breaks it, the paper's
"only works for slow task"). Choices, documented in docs/object-impedance.md:

- **Solver**: ``scipy.optimize.minimize(method="SLSQP")`` over ``K = L Lᵀ`` (``L`` lower triangular, so
  ``K`` is PSD by construction), the same for ``D``, and ``x_r``. For a PSD matrix
  ``|K_ij| <= sqrt(K_ii K_jj)``, so ``K_ij <= k_lim`` for all ``i, j`` is the same as ``K_ii <= k_lim``:
  the constraints are ``‖row_i(L)‖² <= k_lim``. The start is the unconstrained linear least squares
  of ``f = c − K x − D ẋ`` (``numpy.linalg.lstsq``), ``K`` and ``D`` projected onto the PSD cone
  (symmetric part, eigenvalues clipped to ``[0, k_lim]``), ``x_r`` the pseudo-inverse solution clipped
  into its box.
- **Norm of the reference bound**: per component (the ∞-norm), so the feasible ``x_r`` is the box
  ``[max_i x(i) − Δx_lim, min_i x(i) + Δx_lim]`` (bounds of the solver); in one dimension, as for the
  bulb, it is the paper's bound exactly.
- **Objective scale**: divided by ``Σ‖f‖²`` (the solver's tolerances are absolute).

:class:`StiffnessSchedule` is the paper's model of Fig. 12b: constant up to a break point, then linear
to the end value. :func:`fit_schedule` fits it to windowed stiffness estimates (a grid over the break
point, ``numpy.linalg.lstsq`` for the two levels at each, the best refined by
``scipy.optimize.minimize_scalar``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["StiffnessSchedule", "WindowFit", "fit_schedule", "fit_window", "windowed_fits"]


@dataclass(frozen=True)
class StiffnessSchedule:
    """A stiffness constant up to a break point in task progress, then linear to its end value (Fig. 12b).

    ``K(φ) = k_start`` for ``φ <= phi_break``, ``k_start + (k_end − k_start) (φ − phi_break) / (1 − phi_break)``
    beyond; ``φ`` clipped to [0, 1].

    Attributes
    ----------
    k_start, k_end : float
        Stiffness before the break and at ``φ = 1``, in the unit of the data (N·m/rad for the bulb).
    phi_break : float
        Break point, in (0, 1).
    """

    k_start: float
    k_end: float
    phi_break: float

    def __post_init__(self):
        if not 0.0 < self.phi_break < 1.0:
            raise ValueError(f"StiffnessSchedule: phi_break must be in (0, 1), got {self.phi_break}")
        if self.k_start < 0 or self.k_end < 0:
            raise ValueError(f"StiffnessSchedule: stiffness must be >= 0, got {self.k_start}, {self.k_end}")

    def __call__(self, phi):
        """``K(φ)``, float or ndarray like ``phi``."""
        p = np.clip(np.asarray(phi, dtype=float), 0.0, 1.0)
        rise = np.clip((p - self.phi_break) / (1.0 - self.phi_break), 0.0, None)
        out = self.k_start + (self.k_end - self.k_start) * rise
        return float(out) if out.ndim == 0 else out

    def to_dict(self) -> dict:
        return {"k_start": float(self.k_start), "k_end": float(self.k_end), "phi_break": float(self.phi_break)}

    @classmethod
    def from_dict(cls, d) -> StiffnessSchedule:
        return cls(float(d["k_start"]), float(d["k_end"]), float(d["phi_break"]))


@dataclass(frozen=True)
class WindowFit:
    """The solution of eq. 12–14 on one window.

    Attributes
    ----------
    stiffness : ndarray, shape (d, d)
        ``K``, PSD, unit of ``f`` per unit of ``x``.
    damping : ndarray, shape (d, d)
        ``D`` (zeros when fitted without damping, eq. 13).
    reference : ndarray, shape (d,)
        ``x_r``, unit of ``x``.
    rms : float
        RMS of the residual ``f − model`` over the window's samples and components, unit of ``f``.
    r2 : float
        ``1 − Σ residual² / Σ (f − mean f)²`` (NaN for a constant ``f``).
    success : bool
        The solver converged.
    """

    stiffness: np.ndarray
    damping: np.ndarray
    reference: np.ndarray
    rms: float
    r2: float
    success: bool


def _tril(v: np.ndarray, d: int) -> np.ndarray:
    m = np.zeros((d, d))
    m[np.tril_indices(d)] = v
    return m


def _psd_project(m: np.ndarray, upper: float) -> np.ndarray:
    """Nearest symmetric matrix with eigenvalues in [0, upper] (Frobenius), then its diagonal <= upper."""
    s = 0.5 * (m + m.T)
    w, v = np.linalg.eigh(s)
    out = (v * np.clip(w, 0.0, upper)) @ v.T
    return 0.5 * (out + out.T)


def _chol_start(m: np.ndarray) -> np.ndarray:
    d = len(m)
    try:
        return np.linalg.cholesky(m + 1e-12 * np.eye(d))
    except np.linalg.LinAlgError:
        w, v = np.linalg.eigh(m)
        return np.linalg.cholesky((v * np.clip(w, 1e-12, None)) @ v.T + 1e-12 * np.eye(d))


def fit_window(x: np.ndarray, f: np.ndarray, xdot: np.ndarray | None = None, *, k_lim: float,
               dx_lim: float, d_lim: float | None = None) -> WindowFit:
    """Stiffness ``K``, damping ``D`` and reference ``x_r`` of one window (eq. 12–14, module docstring).

    Parameters
    ----------
    x : ndarray, shape (n, d) or (n,)
        Object pose coordinates, e.g. rad about the bulb's axis.
    f : ndarray, same shape
        Manipulating wrench on the object, e.g. N·m.
    xdot : ndarray, same shape, optional
        Velocities; given, the damping term of eq. 12 is fitted, else eq. 13 (``D = 0``).
    k_lim : float
        Bound on every element of ``K`` (eq. 14), > 0.
    dx_lim : float
        Bound on ``|x_r − x(i)|`` per component (eq. 14), > 0.
    d_lim : float, optional
        Bound on every element of ``D`` (default: no bound beyond PSD).
    """
    from scipy.optimize import minimize

    x2 = np.asarray(x, dtype=float)
    x2 = x2[:, None] if x2.ndim == 1 else x2
    f2 = np.asarray(f, dtype=float).reshape(x2.shape)
    n, d = x2.shape
    if n < 3:
        raise ValueError(f"fit_window: need >= 3 samples, got {n}")
    if not (k_lim > 0 and dx_lim > 0):
        raise ValueError(f"fit_window: k_lim and dx_lim must be > 0, got {k_lim}, {dx_lim}")
    damp = xdot is not None
    v2 = np.asarray(xdot, dtype=float).reshape(x2.shape) if damp else np.zeros_like(x2)
    lo = x2.max(axis=0) - dx_lim
    hi = x2.min(axis=0) + dx_lim
    if np.any(lo > hi):
        raise ValueError(f"fit_window: the window's x spans more than 2 dx_lim ({2 * dx_lim}): no reference "
                         "satisfies eq. 14")
    scale = float(np.sum(f2**2)) + 1e-300
    if d == 1:
        return _fit_window_1d(x2[:, 0], f2[:, 0], v2[:, 0] if damp else None, k_lim, dx_lim, d_lim, scale)
    ntri = d * (d + 1) // 2
    d_up = np.inf if d_lim is None else float(d_lim)

    # start: unconstrained f = c - K x - D xdot, projected
    cols = [np.ones((n, 1)), -x2] + ([-v2] if damp else [])
    a = np.hstack(cols)
    coef, *_ = np.linalg.lstsq(a, f2, rcond=None)
    c0 = coef[0]
    k0 = _psd_project(coef[1:1 + d].T, k_lim)
    dm0 = _psd_project(coef[1 + d:1 + 2 * d].T, min(d_up, 1e300)) if damp else np.zeros((d, d))
    xr0 = np.clip(np.linalg.pinv(k0) @ c0 if np.any(k0) else x2.mean(axis=0), lo, hi)
    p0 = [_chol_start(k0)[np.tril_indices(d)]]
    if damp:
        p0.append(_chol_start(dm0)[np.tril_indices(d)])
    p0.append(xr0)
    p0 = np.concatenate(p0)

    def unpack(p):
        kk = _tril(p[:ntri], d)
        dd = _tril(p[ntri:2 * ntri], d) if damp else np.zeros((d, d))
        return kk, dd, p[-d:]

    def resid(p):
        lk, ld, xr = unpack(p)
        km, dm = lk @ lk.T, ld @ ld.T
        return f2 - (xr - x2) @ km.T + v2 @ dm.T

    def obj(p):
        r = resid(p)
        return float(np.sum(r**2)) / scale

    cons = [{"type": "ineq", "fun": lambda p: k_lim - np.sum(_tril(p[:ntri], d) ** 2, axis=1)}]
    if damp and np.isfinite(d_up):
        cons.append({"type": "ineq", "fun": lambda p: d_up - np.sum(_tril(p[ntri:2 * ntri], d) ** 2, axis=1)})
    bounds = [(None, None)] * (len(p0) - d) + list(zip(lo, hi))
    res = minimize(obj, p0, method="SLSQP", bounds=bounds, constraints=cons,
                   options={"ftol": 1e-12, "maxiter": 200})
    p = res.x if np.all(np.isfinite(res.x)) else p0
    if obj(p0) < obj(p) or not _feasible(p, unpack, k_lim, d_up, lo, hi):
        p = p0 if _feasible(p0, unpack, k_lim, d_up, lo, hi) else p
    lk, ld, xr = unpack(p)
    km, dm = lk @ lk.T, ld @ ld.T
    r = resid(p)
    ss = float(np.sum((f2 - f2.mean(axis=0)) ** 2))
    return WindowFit(stiffness=km, damping=dm, reference=np.clip(xr, lo, hi).copy(),
                     rms=float(np.sqrt(np.mean(r**2))), r2=(1.0 - float(np.sum(r**2)) / ss) if ss > 0 else float("nan"),
                     success=bool(res.success))


def _fit_window_1d(x, f, v, k_lim, dx_lim, d_lim, scale) -> WindowFit:
    """One dimension: the convex form. With ``c = K x_r`` the model ``f = c − K x − D ẋ`` is linear in
    ``(c, K, D)`` and eq. 14 is linear too (``0 <= K <= k_lim``, ``0 <= D <= d_lim``,
    ``K (x(i) − Δx_lim) <= c <= K (x(i) + Δx_lim)``): a convex quadratic programme, solved by SLSQP from
    the unconstrained solution (its global minimum). ``x_r = c / K`` (the window's mean ``x`` when
    ``K = 0``: no spring, no reference)."""
    from scipy.optimize import minimize

    damp = v is not None
    cols = [np.ones_like(x), -x] + ([-v] if damp else [])
    a = np.column_stack(cols)
    x0, *_ = np.linalg.lstsq(a, f, rcond=None)
    x0[1] = min(max(x0[1], 0.0), k_lim)
    if damp:
        x0[2] = max(x0[2], 0.0) if d_lim is None else min(max(x0[2], 0.0), d_lim)
    x0[0] = float(np.clip(x0[0], x0[1] * (x.max() - dx_lim), x0[1] * (x.min() + dx_lim)))
    ata, atf = a.T @ a / scale, a.T @ f / scale
    ff = float(f @ f) / scale

    def obj(p):
        return float(p @ ata @ p - 2 * atf @ p + ff)

    def grad(p):
        return 2 * (ata @ p - atf)

    g_lo = np.column_stack([np.ones_like(x), -(x - dx_lim)] + ([np.zeros_like(x)] if damp else []))
    g_hi = np.column_stack([-np.ones_like(x), x + dx_lim] + ([np.zeros_like(x)] if damp else []))
    g = np.vstack([g_lo, g_hi])  # g @ p >= 0
    cons = [{"type": "ineq", "fun": lambda p: g @ p, "jac": lambda p: g}]
    bounds = [(None, None), (0.0, k_lim)] + ([(0.0, d_lim)] if damp else [])
    res = minimize(obj, x0, jac=grad, method="SLSQP", bounds=bounds, constraints=cons,
                   options={"ftol": 1e-14, "maxiter": 500})
    p = res.x if np.all(np.isfinite(res.x)) else x0
    k = float(np.clip(p[1], 0.0, k_lim))
    dd = float(max(p[2], 0.0)) if damp else 0.0
    xr = float(np.clip(p[0] / k, x.max() - dx_lim, x.min() + dx_lim)) if k > 1e-12 * k_lim else float(x.mean())
    r = f - (k * (xr - x) - dd * (v if damp else 0.0))
    ss = float(np.sum((f - f.mean()) ** 2))
    return WindowFit(stiffness=np.array([[k]]), damping=np.array([[dd]]), reference=np.array([xr]),
                     rms=float(np.sqrt(np.mean(r**2))), r2=(1.0 - float(np.sum(r**2)) / ss) if ss > 0 else float("nan"),
                     success=bool(res.success))


def _feasible(p, unpack, k_lim, d_up, lo, hi, tol=1e-9) -> bool:
    lk, ld, xr = unpack(p)
    ok = np.all(np.sum(lk**2, axis=1) <= k_lim * (1 + tol))
    if np.isfinite(d_up):
        ok = ok and np.all(np.sum(ld**2, axis=1) <= d_up * (1 + tol))
    return bool(ok and np.all(xr >= lo - tol) and np.all(xr <= hi + tol))


def windowed_fits(x: np.ndarray, f: np.ndarray, xdot: np.ndarray | None, segments, *, window: int, stride: int,
                  k_lim: float, dx_lim: float, dxdot_lim: float | None = None, d_lim: float | None = None,
                  min_excursion: float = 0.0):
    """Eq. 12–14 on sliding windows inside ``segments``, a window never crossing a segment's end.

    Parameters
    ----------
    x, f : ndarray, shape (n,) or (n, d)
        Pose coordinates and wrench (see :func:`fit_window`).
    xdot : ndarray or None
        Velocities (the damping term, and the velocity bound of eq. 14).
    segments : iterable of (start, stop)
        Sample ranges (stop exclusive) where the model holds (e.g. one grasp's manipulation).
    window, stride : int
        Window length ``N_t`` and step, samples.
    dxdot_lim : float, optional
        Eq. 14's ``Δẋ_lim``: a window with ``|ẋ(i)| > dxdot_lim`` for some sample (``ẋ_r = 0``) is not
        admissible and is left out.
    min_excursion : float
        A window whose ``x`` moves less than this (max − min, per component, all components) is left out:
        its ``K`` and ``x_r`` are not identifiable apart.

    Returns
    -------
    list of (centre, WindowFit)
        ``centre`` the window's middle sample index.
    """
    out = []
    x2 = np.asarray(x, dtype=float)
    for start, stop in segments:
        for s in range(int(start), int(stop) - window + 1, stride):
            sl = slice(s, s + window)
            xs = x2[sl]
            if np.all(np.ptp(xs.reshape(window, -1), axis=0) < min_excursion):
                continue
            vs = None if xdot is None else np.asarray(xdot, dtype=float)[sl]
            if dxdot_lim is not None and vs is not None and np.max(np.abs(vs)) > dxdot_lim:
                continue
            if np.any(np.ptp(xs.reshape(window, -1), axis=0) > 2 * dx_lim):
                continue
            fit = fit_window(xs, np.asarray(f, dtype=float)[sl], vs, k_lim=k_lim, dx_lim=dx_lim, d_lim=d_lim)
            out.append((s + window // 2, fit))
    return out


def fit_schedule(phi: np.ndarray, k: np.ndarray, *, weights: np.ndarray | None = None, k_lim: float | None = None,
                 phi_range: tuple[float, float] = (0.05, 0.98)) -> StiffnessSchedule:
    """The :class:`StiffnessSchedule` closest (weighted least squares) to stiffness estimates ``k`` at ``phi``.

    Parameters
    ----------
    phi : ndarray, shape (m,)
        Task progress of each estimate, [0, 1].
    k : ndarray, shape (m,)
        Stiffness estimates.
    weights : ndarray, shape (m,), optional
    k_lim : float, optional
        The end value is clipped to it.
    phi_range : (float, float)
        Where the break point is searched.
    """
    from scipy.optimize import minimize_scalar

    p = np.asarray(phi, dtype=float)
    y = np.asarray(k, dtype=float)
    w = np.ones_like(y) if weights is None else np.asarray(weights, dtype=float)
    ok = np.isfinite(p) & np.isfinite(y) & (w > 0)
    p, y, w = p[ok], y[ok], np.sqrt(w[ok])
    if len(p) < 3:
        raise ValueError(f"fit_schedule: need >= 3 estimates, got {len(p)}")

    def solve(pb):
        h = np.clip((p - pb) / (1.0 - pb), 0.0, None)
        a = np.column_stack([np.ones_like(p), h])
        coef, *_ = np.linalg.lstsq(a * w[:, None], y * w, rcond=None)
        return float(np.sum((w * (a @ coef - y)) ** 2)), coef

    grid = np.linspace(*phi_range, 187)
    sse = np.array([solve(g)[0] for g in grid])
    i = int(np.argmin(sse))
    lo, hi = grid[max(0, i - 1)], grid[min(len(grid) - 1, i + 1)]
    res = minimize_scalar(lambda g: solve(g)[0], bounds=(lo, hi), method="bounded", options={"xatol": 1e-5})
    pb = float(res.x) if res.fun <= sse[i] else float(grid[i])
    _, (k0, dk) = solve(pb)
    k0 = max(float(k0), 0.0)
    k1 = max(k0 + float(dk), 0.0)
    if k_lim is not None:
        k0, k1 = min(k0, k_lim), min(k1, k_lim)
    return StiffnessSchedule(k0, k1, pb)
