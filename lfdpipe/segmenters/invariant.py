"""Transform-invariant representations of end-effector motion, to feed a segmenter.

RoboHow D5.2 (chapter 2) found the BP-HMM segments and groups primitive motions perfectly when every
instance of a category is identical, and fails as soon as instances are rotated; its next step is "an
invariant representation of the primitive motion trajectories". Three are here, for a series given as
``pos`` (shape (T, 3), m, base frame), ``quat`` (shape (T, 4), ``(w, x, y, z)``, base frame) and the
sample period ``dt`` (s):

- :func:`body_velocities`, shape (T, 6): the linear and angular velocity of the end effector expressed
  in its own moving frame. Invariant to any constant rigid transform of the world (a translation and
  rotation of the whole motion, tool included). Not invariant to a change of the tool's mounting (a
  constant rotation on the right of ``quat`` rotates both vectors by its inverse), to a motion whose
  tool orientation relative to the path differs between instances
  (:mod:`lfdpipe.primitives`' ``orientation = "continuous"`` in Exp 3), nor to mirror images. With
  ``normalize``, both are divided by a robust speed scale of the series (a percentile of the linear
  speed), which makes them invariant to a uniform time scaling (the same motion performed faster or
  slower); the angular part is then in rad per metre travelled;
- :func:`differential_invariants`, shape (T, 3): speed, curvature and torsion of the position path.
  Invariant to any rigid transform of the path (proper: torsion changes sign in a mirror) and to the
  tool's orientation altogether; curvature and torsion are geometric, so also invariant to time
  scaling (speed is not, unless normalised); none is invariant to spatial scaling (κ and τ scale by
  1/a);
- :func:`segment_descriptor`, shape (6,): for clustering already-cut segments (:func:`group_segments`), the shape of the
  segment's position covariance (the square roots of its eigenvalues, normalised, after resampling by
  arc length) and the spread of its orientations (square roots of the eigenvalues of the covariance of
  the rotation vectors relative to its first orientation). Invariant to rigid transforms, to time
  scaling and reparametrisation (arc length), to uniform spatial scaling of the path (not of the
  rotations) and to the tool's mounting; :func:`spectral_distance` compares two covariance matrices of
  any size by their normalised spectra, the idea of the lab's later transform-invariant clustering of
  HMM emission covariances (two covariances are alike when their spectra are homothetic) in its
  simplest form, not that method's own similarity;
- :func:`tool_displacement`, shape (3,): a segment's net displacement in the tool's frame per metre
  of path, for tasks where the tool is held the same way in every instance (invariant to rigid
  transforms of the whole scene, tool included, not to the tool's mounting): it tells an approach
  from a retreat, which the shape of the path cannot.

Derivatives are Savitzky–Golay (:func:`scipy.signal.savgol_filter`, ``mode="interp"``: the edges are
fitted by the polynomial of the first and last window) with windows given in seconds, rounded to an
odd number of samples. The filters are linear and act per axis, so they commute with rotations: the
invariances above hold to rounding for the discrete features too (``tests/segmenters/test_invariant.py``).

:func:`invariant_features` stacks the per-sample features into the ``(n_i, d)`` series a segmenter's
``fit_labels`` takes (:mod:`lfdpipe.segmenters`).
"""

from __future__ import annotations

import numpy as np
from scipy.signal import savgol_filter
from scipy.spatial.transform import Slerp

from lfdpipe.errors import InputError
from lfdpipe.rotations import rotation_from_wxyz

FEATURE_KINDS = ("body", "differential")
"""The per-sample feature groups of :func:`invariant_features`."""


def _check_series(pos: np.ndarray, quat: np.ndarray | None, dt: float, min_len: int = 2) -> tuple:
    pos = np.asarray(pos, dtype=np.float64)
    if pos.ndim != 2 or pos.shape[1] != 3:
        raise InputError(None, f"pos: expected shape (T, 3), got {pos.shape}")
    if quat is not None:
        quat = np.asarray(quat, dtype=np.float64)
        if quat.shape != (pos.shape[0], 4):
            raise InputError(None, f"quat: expected shape ({pos.shape[0]}, 4) like pos, got {quat.shape}")
    if not (isinstance(dt, (int, float, np.floating)) and np.isfinite(dt) and dt > 0):
        raise InputError(None, f"dt: expected a positive sample period in s, got {dt!r}")
    if pos.shape[0] < min_len:
        raise InputError(None, f"pos: expected at least {min_len} samples, got {pos.shape[0]}")
    if not np.all(np.isfinite(pos)) or (quat is not None and not np.all(np.isfinite(quat))):
        raise InputError(None, "pos, quat: expected finite values")
    return pos, quat


def _window(window_s: float, dt: float, polyorder: int, n: int) -> int:
    """An odd window of about ``window_s`` seconds, longer than ``polyorder`` and at most ``n`` samples."""
    w = int(round(window_s / dt)) | 1
    w = max(w, polyorder + 1 + (polyorder % 2 == 0))
    if w > n:
        raise InputError(None, f"the series has {n} samples, fewer than the {w}-sample smoothing window"
                               f" ({window_s} s at dt = {dt} s)")
    return w


def speed_scale(pos: np.ndarray, dt: float, *, window_s: float = 0.1, percentile: float = 50.0) -> float:
    """A robust speed of a series: the ``percentile`` of its smoothed linear speed, m/s.

    Parameters
    ----------
    pos : ndarray, shape (T, 3)
        m.
    dt : float
        Sample period, s.
    window_s : float
        Savitzky–Golay window of the velocity (quadratic), s.
    percentile : float
        In (0, 100]; the median by default.

    Raises
    ------
    InputError
        The series does not move (a zero scale), or bad input.
    """
    pos, _ = _check_series(pos, None, dt)
    if not 0 < percentile <= 100:
        raise InputError(None, f"percentile: expected a number in (0, 100], got {percentile!r}")
    w = _window(window_s, dt, 2, pos.shape[0])
    v = savgol_filter(pos, w, 2, deriv=1, delta=dt, axis=0, mode="interp")
    scale = float(np.percentile(np.linalg.norm(v, axis=1), percentile))
    if not scale > 1e-9:
        raise InputError(None, "the series does not move: its speed scale is 0 (cannot normalise)")
    return scale


def body_velocities(pos: np.ndarray, quat: np.ndarray, dt: float, *, window_s: float = 0.1,
                    normalize: bool = False, percentile: float = 50.0) -> np.ndarray:
    """Linear and angular velocity of the end effector in its own moving frame.

    Parameters
    ----------
    pos : ndarray, shape (T, 3)
        Position, m, base frame.
    quat : ndarray, shape (T, 4)
        Orientation ``(w, x, y, z)``, base frame.
    dt : float
        Sample period, s.
    window_s : float
        Savitzky–Golay window (quadratic), s: the velocity is the window's derivative, the angular
        velocity the window's smoothing of the per-step body rotation rates.
    normalize : bool
        Divide both by :func:`speed_scale` (``percentile``): time-scale invariant.
    percentile : float
        The speed scale's percentile.

    Returns
    -------
    ndarray, shape (T, 6)
        ``[v_x, v_y, v_z, ω_x, ω_y, ω_z]`` in the end-effector frame: m/s and rad/s, or with
        ``normalize`` dimensionless and rad/m. ``v = R(q)ᵀ ṗ``; ``ω`` from ``log(R_kᵀ R_{k+1}) / dt``
        averaged over the two steps around each sample.

    Raises
    ------
    InputError
        Bad shapes or values, a series shorter than the window, or (``normalize``) one that does not
        move.
    """
    pos, quat = _check_series(pos, quat, dt)
    n = pos.shape[0]
    w = _window(window_s, dt, 2, n)
    rot = rotation_from_wxyz(quat)
    v_world = savgol_filter(pos, w, 2, deriv=1, delta=dt, axis=0, mode="interp")
    v_body = rot.inv().apply(v_world)
    steps = (rot[:-1].inv() * rot[1:]).as_rotvec() / dt           # body rates between samples, (T − 1, 3)
    omega = np.empty((n, 3))
    omega[0], omega[-1] = steps[0], steps[-1]
    omega[1:-1] = 0.5 * (steps[:-1] + steps[1:])
    omega = savgol_filter(omega, w, 2, axis=0, mode="interp")
    out = np.column_stack([v_body, omega])
    if normalize:
        out /= speed_scale(pos, dt, window_s=window_s, percentile=percentile)
    return out


def differential_invariants(pos: np.ndarray, dt: float, *, window_s: float = 0.5, polyorder: int = 3,
                            min_speed: float = 0.01, min_curvature: float = 10.0, normalize: bool = False,
                            percentile: float = 50.0) -> np.ndarray:
    """Speed, curvature and torsion of the position path (Frenet–Serret).

    Parameters
    ----------
    pos : ndarray, shape (T, 3)
        Position, m, any fixed frame.
    dt : float
        Sample period, s.
    window_s : float
        Savitzky–Golay window for the first three derivatives, s. The defaults suit 0.3 mm of
        position noise at 100 Hz (the primitives benchmark): a third derivative needs a long window
        (0.5 s biases the curvature of the benchmark's sine wave by about −8 %, 0.25 s makes the torsion's
        noise ten times larger).
    polyorder : int
        Its polynomial order, at least 3.
    min_speed : float
        Below this speed (m/s) the path's direction is undefined: curvature and torsion are 0 there.
    min_curvature : float
        Below this curvature (1/m; a radius above 10 cm by default) the osculating plane is not
        resolved above the noise (a straight path reads 2–10 1/m at the benchmark's noise, and its
        torsion hundreds): torsion is 0 there.
    normalize : bool
        Speed divided by :func:`speed_scale` (dimensionless; time-scale invariant).
    percentile : float
        The speed scale's percentile.

    Returns
    -------
    ndarray, shape (T, 3)
        ``[speed, curvature, torsion]``: m/s (or dimensionless), 1/m, 1/m.
        ``κ = |ṗ × p̈| / |ṗ|³``, ``τ = (ṗ × p̈) · p⃛ / |ṗ × p̈|²``.

    Raises
    ------
    InputError
        Bad shapes or values, a series shorter than the window, ``polyorder < 3``.
    """
    pos, _ = _check_series(pos, None, dt)
    if not isinstance(polyorder, (int, np.integer)) or polyorder < 3:
        raise InputError(None, f"polyorder: expected an integer >= 3 (torsion needs a third derivative), got"
                               f" {polyorder!r}")
    w = _window(window_s, dt, polyorder, pos.shape[0])
    d1, d2, d3 = (savgol_filter(pos, w, polyorder, deriv=k, delta=dt, axis=0, mode="interp") for k in (1, 2, 3))
    speed = np.linalg.norm(d1, axis=1)
    cross = np.cross(d1, d2)
    cross_norm = np.linalg.norm(cross, axis=1)
    moving = speed >= min_speed
    kappa = np.where(moving, cross_norm / np.where(moving, speed, 1.0) ** 3, 0.0)
    bent = moving & (kappa >= min_curvature)
    tau = np.where(bent, np.einsum("ij,ij->i", cross, d3) / np.where(bent, cross_norm, 1.0) ** 2, 0.0)
    if normalize:
        speed = speed / speed_scale(pos, dt, percentile=percentile)
    return np.column_stack([speed, kappa, tau])


def invariant_features(pos: np.ndarray, quat: np.ndarray, dt: float, *, kinds: tuple[str, ...] = FEATURE_KINDS,
                       normalize: bool = True) -> np.ndarray:
    """Per-sample invariant features of one series, for a segmenter's ``fit_labels``.

    Parameters
    ----------
    pos : ndarray, shape (T, 3)
        m, base frame.
    quat : ndarray, shape (T, 4)
        ``(w, x, y, z)``, base frame.
    dt : float
        Sample period, s.
    kinds : tuple of str
        Groups, in order, from :data:`FEATURE_KINDS`: ``"body"`` (:func:`body_velocities`, 6 columns),
        ``"differential"`` (:func:`differential_invariants`, 3 columns).
    normalize : bool
        Speeds and velocities divided by the series' speed scale (time-scale invariant).

    Returns
    -------
    ndarray, shape (T, d)
        The groups' columns side by side (d = 6 + 3 by default), in their units (unscaled).

    Raises
    ------
    InputError
        An unknown kind, none, or bad input.
    """
    if not kinds:
        raise InputError(None, f"kinds: expected some of {', '.join(FEATURE_KINDS)}, got none")
    cols = []
    for kind in kinds:
        if kind == "body":
            cols.append(body_velocities(pos, quat, dt, normalize=normalize))
        elif kind == "differential":
            _check_series(pos, quat, dt)
            cols.append(differential_invariants(pos, dt, normalize=normalize))
        else:
            raise InputError(None, f"kinds: unknown kind {kind!r} (expected some of {', '.join(FEATURE_KINDS)})")
    return np.column_stack(cols)


def covariance_spectrum(cov: np.ndarray, *, normalize: bool = True) -> np.ndarray:
    """Square roots of the eigenvalues of a covariance matrix, largest first.

    Parameters
    ----------
    cov : ndarray, shape (d, d)
        Symmetric positive semi-definite.
    normalize : bool
        Divide by their Euclidean norm (the square root of the trace): scale-invariant.

    Returns
    -------
    ndarray, shape (d,)
        Standard deviations along the principal axes (units of the data, or dimensionless).

    Raises
    ------
    InputError
        Not a square symmetric matrix, or (``normalize``) a zero one.
    """
    cov = np.asarray(cov, dtype=np.float64)
    if cov.ndim != 2 or cov.shape[0] != cov.shape[1] or not np.allclose(cov, cov.T, atol=1e-12, rtol=1e-9):
        raise InputError(None, f"cov: expected a symmetric (d, d) matrix, got shape {cov.shape}")
    sd = np.sqrt(np.clip(np.linalg.eigvalsh(cov)[::-1], 0.0, None))
    if normalize:
        norm = np.linalg.norm(sd)
        if not norm > 0:
            raise InputError(None, "cov: a zero covariance has no normalised spectrum")
        sd = sd / norm
    return sd


def spectral_distance(cov_a: np.ndarray, cov_b: np.ndarray) -> float:
    """Distance between two covariance matrices by their normalised spectra, in [0, √2].

    0 when the spectra are homothetic (the same shape of ellipsoid at any size and in any
    orientation): invariant to rotating either matrix (``R Σ Rᵀ``) and to scaling it.

    Parameters
    ----------
    cov_a, cov_b : ndarray, shape (d, d)
        Covariances of the same dimension.

    Returns
    -------
    float
        Euclidean distance of the :func:`covariance_spectrum` of each.
    """
    a, b = covariance_spectrum(cov_a), covariance_spectrum(cov_b)
    if a.shape != b.shape:
        raise InputError(None, f"cov_a, cov_b: expected the same dimension, got {a.size} and {b.size}")
    return float(np.linalg.norm(a - b))


def segment_descriptor(pos: np.ndarray, quat: np.ndarray, dt: float, *, n_points: int = 64,
                       window_s: float = 0.1) -> np.ndarray:
    """A descriptor of one segment, invariant to rigid transforms, time scaling and spatial scaling.

    The positions are smoothed (Savitzky–Golay, quadratic, ``window_s``; none for a segment shorter
    than the window) and resampled at ``n_points`` equal steps of arc length (of time, for a segment
    that does not move); the orientations are taken at the same instants (slerp).

    Parameters
    ----------
    pos : ndarray, shape (T, 3)
        m, base frame.
    quat : ndarray, shape (T, 4)
        ``(w, x, y, z)``, base frame.
    dt : float
        Sample period, s.
    n_points : int
        Resampled points, at least 3.
    window_s : float
        Smoothing window before the arc length is measured, s.

    Returns
    -------
    ndarray, shape (6,)
        ``[shape_1, shape_2, shape_3, spread_1, spread_2, spread_3]``: the normalised
        :func:`covariance_spectrum` of the resampled positions (dimensionless, norm 1), then the
        spectrum (rad, not normalised) of the covariance of the rotation vectors of ``R_0ᵀ R_k``,
        the orientations relative to the first.

    Raises
    ------
    InputError
        Bad shapes or values, ``n_points < 3``.
    """
    pos, quat = _check_series(pos, quat, dt)
    if not isinstance(n_points, (int, np.integer)) or n_points < 3:
        raise InputError(None, f"n_points: expected an integer >= 3, got {n_points!r}")
    n = pos.shape[0]
    w = int(round(window_s / dt)) | 1
    smooth = savgol_filter(pos, w, 2, axis=0, mode="interp") if 3 <= w <= n else pos
    t = np.arange(n) * dt
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(smooth, axis=0), axis=1))])
    if arc[-1] > 1e-9:
        at = np.interp(np.linspace(0.0, arc[-1], n_points), arc, t)
    else:
        at = np.linspace(0.0, t[-1], n_points)
    at = np.clip(at, 0.0, t[-1])  # interp can land a rounding error past the last sample, which Slerp refuses
    points = np.column_stack([np.interp(at, t, smooth[:, j]) for j in range(3)])
    if np.allclose(points, points[0], atol=1e-12):
        shape = np.zeros(3)
    else:
        shape = covariance_spectrum(np.cov(points.T, bias=True))
    rot = Slerp(t, rotation_from_wxyz(quat))(at)
    rel = (rot[0].inv() * rot).as_rotvec()
    spread = covariance_spectrum(np.cov(rel.T, bias=True), normalize=False)
    return np.concatenate([shape, spread])


def tool_displacement(pos: np.ndarray, quat: np.ndarray, dt: float, *, window_s: float = 0.1) -> np.ndarray:
    """The segment's net displacement in the tool's frame at its start, per metre of path.

    ``R_0ᵀ (p_end − p_0) / L`` with ``R_0`` the first orientation and ``L`` the length of the
    smoothed path (Savitzky–Golay, quadratic, ``window_s``, as :func:`segment_descriptor`): a
    vector of norm at most 1 (1 for a straight move, about 0 for a closed loop or a pause).
    Invariant to any rigid transform of the whole motion, tool included, to time scaling and to
    uniform spatial scaling; not to a change of how the tool is held (unlike
    :func:`segment_descriptor`). It tells apart what the path's shape cannot: a straight approach
    along the tool's axis from the retreat along it, a stroke from its return.

    Parameters
    ----------
    pos : ndarray, shape (T, 3)
        m, base frame.
    quat : ndarray, shape (T, 4)
        ``(w, x, y, z)``, base frame.
    dt : float
        Sample period, s.

    Returns
    -------
    ndarray, shape (3,)
        Dimensionless, tool frame at the first sample.
    """
    pos, quat = _check_series(pos, quat, dt)
    w = int(round(window_s / dt)) | 1
    smooth = savgol_filter(pos, w, 2, axis=0, mode="interp") if 3 <= w <= pos.shape[0] else pos
    length = float(np.linalg.norm(np.diff(smooth, axis=0), axis=1).sum())
    if not length > 1e-12:
        return np.zeros(3)
    return rotation_from_wxyz(quat[:1])[0].inv().apply(smooth[-1] - smooth[0]) / length


def group_segments(descriptors: np.ndarray, n_groups: int) -> np.ndarray:
    """Group already-cut segments by their descriptors: Ward's hierarchical clustering, cut at ``n_groups``.

    Parameters
    ----------
    descriptors : ndarray, shape (m, d)
        One row per segment, e.g. :func:`segment_descriptor` (d = 6).
    n_groups : int
        Number of groups, 1 … m.

    Returns
    -------
    ndarray of int, shape (m,)
        The group of every segment, 0 … n_groups − 1 in order of first appearance
        (:func:`lfdpipe.segmenters.relabel_in_order`).

    Raises
    ------
    InputError
        Not a finite 2-D array, or ``n_groups`` out of range.
    """
    from scipy.cluster.hierarchy import fcluster, linkage

    from lfdpipe.segmenters import relabel_in_order

    x = np.asarray(descriptors, dtype=np.float64)
    if x.ndim != 2 or x.shape[0] < 1 or not np.all(np.isfinite(x)):
        raise InputError(None, f"descriptors: expected a finite (m, d) array, got shape {x.shape}")
    if not isinstance(n_groups, (int, np.integer)) or not 1 <= n_groups <= x.shape[0]:
        raise InputError(None, f"n_groups: expected an integer from 1 to {x.shape[0]}, got {n_groups!r}")
    if x.shape[0] == 1:
        return np.zeros(1, dtype=int)
    raw = fcluster(linkage(x, method="ward"), int(n_groups), criterion="maxclust")
    (labels,), _n = relabel_in_order((raw,))
    return labels
