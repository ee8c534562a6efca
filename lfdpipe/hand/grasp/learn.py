"""Learning robust grasping (issue 16 a): the relative stiffness of eq. 9 and the workspace GMM of eq. 10.

Everything is computed from the sensor streams of the ingested demos (:class:`~lfdpipe.hand.records.HandDemo`),
never from the ground truth.

The reference (sensed)
    A recording starts at SetGrasp and the grasp is held at rest for its first ``REST_S`` (the demonstrator's
    protocol, :data:`lfdpipe.hand.grasp.demos.REST_S`). Over that window: the mean contact point of each of
    the three fingertips; their virtual frame (eq. 7–8, :func:`~lfdpipe.hand.frame.virtual_frame`)
    is the *reference frame* (origin p_r, axes R_r: the controller's reference at SetGrasp); the mean object
    pose is the rest pose x_r; ``d`` = the mean distance of the contact points from p_r.

Eq. 9, displacements
    Per sample after the rest window: the object-fixed point that sat at p_r at rest, p(t) = p_o(t) +
    R_o(t) R_o,rᵀ (p_r − p_o,r), and the object's rotation R_o(t) R_o,rᵀ as a rotation vector, both on the
    reference axes: x(t) = [R_rᵀ (p(t) − p_r), R_rᵀ rotvec] (m, rad). The paper tracks the object and turns
    orientations into RPY angles; the rotation vector equals RPY to first order and has no gimbal order to
    choose. Tracking the point at p_r rather than the object frame's origin keeps a rotation about p_r from
    showing up as a translation (the controller's stiffness acts at p_r). All demonstrations of an object are
    pooled: Σ = (1/N) Σ_i x_i x_iᵀ (about x_r, as eq. 9 writes it, not about the sample mean).

Eq. 9, stiffness
    K₆ = Σ⁻¹ (6 × 6). Translation and rotation have different units, so one α cannot relate them: each block
    gets its own, K_t = α_t (K₆)_tt and K_r = α_r (K₆)_rr (the blocks of the full inverse: the conditional
    precisions, what eq. 9 gives for x ∈ R⁶), with α_t so that trace(K_t) / 3 = ``[grasp] base_stiffness``
    (300 N/m, the world's default stiffness) and α_r so that trace(K_r) / 3 = base · d² (the world's rule
    k_rot = k_t d²). The controller runs the diagonals of K_t and K_r in the reference frame, as the paper
    does; the spec keeps the full blocks and their principal directions.

Eq. 10, workspace
    The sweep recordings (object stiffness zero, the demonstrator's hand moving the object around): per sample
    with three contacts, the virtual frame of the sensed contact points relative to the sweep's reference:
    position R_rᵀ (p_o − p_r) in mm and rotation vector R_rᵀ rotvec(R_o R_rᵀ) in degrees (mm and degrees keep
    the features' variances near 1–100, where GaussianMixture's ``reg_covar`` is negligible). A full-
    covariance :class:`sklearn.mixture.GaussianMixture` for K = 1 … ``gmm_max_components``, the K of least
    BIC (seeded, 3 initialisations); L_thresh = the (1 − ``coverage``) quantile of the training samples' log-
    likelihoods, so that ``coverage`` (95.45 %, the paper's 2 σ) of the demonstrated poses are inside.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from lfdpipe.errors import InputError
from lfdpipe.hand.grasp.spec import WORKSPACE_FEATURES, GraspSpec, ObjectGrasp, RelativeStiffness, Workspace
from lfdpipe.hand.records import HandDemo

log = logging.getLogger(__name__)

__all__ = ["REST_S", "SensedReference", "demo_kind", "displacements", "fit_workspace", "learn_grasp", "relative_stiffness",
           "run_learn_grasp", "sensed_reference", "workspace_features"]

#: The rest window at the start of every recording, s (the demonstrator's protocol).
REST_S: float = 0.25


class SensedReference:
    """The reference of one recording from its sensors (module docstring).

    Attributes
    ----------
    origin : ndarray, shape (3,)
        p_r, palm frame, m.
    rotation : ndarray, shape (3, 3)
        R_r (columns: the reference axes in the palm frame).
    object_pos : ndarray, shape (3,)
        The object's rest position, m.
    object_rot : Rotation
        Its rest orientation.
    radius : float
        d, m.
    rest : int
        Samples in the rest window.
    """

    def __init__(self, origin, rotation, object_pos, object_rot, radius, rest):
        self.origin, self.rotation, self.object_pos = origin, rotation, object_pos
        self.object_rot, self.radius, self.rest = object_rot, radius, rest


def _frame(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    from lfdpipe.hand.frame import virtual_frame

    return virtual_frame(points)


def sensed_reference(demo: HandDemo, rest_s: float = REST_S) -> SensedReference:
    """The reference of ``demo`` over its first ``rest_s`` (module docstring).

    Raises
    ------
    InputError
        Fewer than three fingertips, or a fingertip without contact in the rest window.
    """
    from lfdpipe.rotations import rotation_from_wxyz

    rest = max(1, int(round(rest_s * demo.rate_hz)))
    where = f"demo {demo.demo_id!r}"
    if len(demo.finger_names) < 3:
        raise InputError(where, f"fingers: the virtual frame needs three fingertips, got {demo.finger_names}")
    if demo.n <= rest or not demo.tip_contact[:rest, :3].all():
        raise InputError(where, f"tip_contact: expected the three fingertips in contact over the first {rest_s} s "
                                "(the grasp held at rest)")
    pts = demo.tip_point[:rest, :3].mean(axis=0)
    origin, rot = _frame(pts)
    rots = rotation_from_wxyz(demo.object_quat[:rest])
    return SensedReference(origin, rot, demo.object_pos[:rest].mean(axis=0), rots.mean(),
                           float(np.linalg.norm(pts - origin, axis=1).mean()), rest)


def displacements(demo: HandDemo, ref: SensedReference | None = None) -> np.ndarray:
    """Eq. 9's x_i − x_r of every sample after the rest window, shape (N, 6): m (reference axes), rad."""
    from lfdpipe.rotations import rotation_from_wxyz

    ref = ref or sensed_reference(demo)
    rots = rotation_from_wxyz(demo.object_quat[ref.rest:])
    rel = rots * ref.object_rot.inv()
    lever = ref.origin - ref.object_pos
    point = demo.object_pos[ref.rest:] + rel.apply(lever)
    r_t = ref.rotation.T
    return np.column_stack([(point - ref.origin) @ r_t.T, rel.as_rotvec() @ r_t.T])


def _principal(k: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    vals, vecs = np.linalg.eigh(k)
    rows = vecs.T.copy()
    for r in rows:  # a deterministic sign: the largest component positive
        if r[np.argmax(np.abs(r))] < 0:
            r *= -1
    return vals, rows


def relative_stiffness(x: np.ndarray, base_stiffness: float, radius: float) -> RelativeStiffness:
    """Eq. 9 on displacements ``x`` (N, 6), m and rad, about x_r (module docstring: the blocks and their α).

    Parameters
    ----------
    x : ndarray, shape (N, 6)
    base_stiffness : float
        trace(K_t) / 3, N/m.
    radius : float
        d, m: trace(K_r) / 3 = base_stiffness · d², N·m/rad.

    Raises
    ------
    ValueError
        Fewer than 7 samples, or a singular covariance.
    """
    x = np.asarray(x, dtype=float)
    if x.ndim != 2 or x.shape[1] != 6 or x.shape[0] < 7:
        raise ValueError(f"relative_stiffness: expected displacements of shape (N >= 7, 6), got {x.shape}")
    cov = x.T @ x / x.shape[0]
    try:
        k6 = np.linalg.inv(cov)
    except np.linalg.LinAlgError:
        raise ValueError("relative_stiffness: the displacement covariance is singular") from None
    k6 = 0.5 * (k6 + k6.T)
    kt_raw, kr_raw = k6[:3, :3], k6[3:, 3:]
    a_t = base_stiffness / (np.trace(kt_raw) / 3.0)
    a_r = base_stiffness * radius**2 / (np.trace(kr_raw) / 3.0)
    kt, kr = a_t * kt_raw, a_r * kr_raw
    pt, dt = _principal(kt)
    pr, dr = _principal(kr)
    return RelativeStiffness(
        k_trans=np.diag(kt).tolist(), k_rot=np.diag(kr).tolist(), K_trans=kt.tolist(), K_rot=kr.tolist(),
        alpha_trans=float(a_t), alpha_rot=float(a_r), principal_trans=pt.tolist(), principal_rot=pr.tolist(),
        directions_trans=dt.tolist(), directions_rot=dr.tolist(), covariance=cov.tolist(), samples=int(x.shape[0]),
        grasp_radius_m=float(radius))


def workspace_features(demo: HandDemo, ref: SensedReference | None = None) -> np.ndarray:
    """Eq. 10's features of every sample with three contacts, shape (M, 6): mm and degrees (module docstring)."""
    ref = ref or sensed_reference(demo)
    ok = np.flatnonzero(demo.tip_contact[:, :3].all(axis=1))
    out = np.empty((ok.size, 6))
    r_t = ref.rotation.T
    r_ref = Rotation.from_matrix(ref.rotation)
    for j, k in enumerate(ok):
        origin, rot = _frame(demo.tip_point[k, :3])
        out[j, :3] = 1e3 * (r_t @ (origin - ref.origin))
        out[j, 3:] = np.degrees(r_t @ (Rotation.from_matrix(rot) * r_ref.inv()).as_rotvec())
    return out


def fit_workspace(features: np.ndarray, max_components: int, coverage: float, seed: int = 0) -> Workspace:
    """The workspace GMM (BIC over 1 … ``max_components``) and L_thresh at ``coverage`` (module docstring)."""
    from sklearn.mixture import GaussianMixture
    from threadpoolctl import threadpool_limits

    x = np.asarray(features, dtype=float)
    if x.ndim != 2 or x.shape[1] != 6 or x.shape[0] < 10 * 6:
        raise ValueError(f"fit_workspace: expected at least 60 samples of 6 features, got {x.shape}")
    fits, bics = [], []
    with threadpool_limits(1):
        for k in range(1, max_components + 1):
            if x.shape[0] < 10 * k:
                break
            g = GaussianMixture(n_components=k, covariance_type="full", n_init=3, random_state=seed,
                                reg_covar=1e-6).fit(x)
            fits.append(g)
            bics.append(float(g.bic(x)))
    best = fits[int(np.argmin(bics))]
    order = np.lexsort(best.means_.T[::-1])  # canonical component order (by mean, x first)
    scores = best.score_samples(x)
    thresh = float(np.quantile(scores, 1.0 - coverage))
    return Workspace(features=list(WORKSPACE_FEATURES), weights=best.weights_[order].tolist(),
                     means=best.means_[order].tolist(), covariances=best.covariances_[order].tolist(),
                     log_threshold=thresh, coverage=float(coverage), n_components=int(best.n_components),
                     bic=bics, samples=int(x.shape[0]))


def demo_kind(demo: HandDemo) -> str:
    """The kind of a grasp demo from its id ``<object>-<kind>-<k>`` (``"perturb"``, ``"sweep"``), else ``""``."""
    parts = demo.demo_id.split("-")
    return parts[1] if len(parts) >= 3 else ""


def learn_grasp(demos: list[HandDemo], objects, grasp, provenance: dict) -> GraspSpec:
    """The spec of every object of ``objects`` from its ``perturb`` and ``sweep`` demos (``[grasp]`` options).

    Raises
    ------
    InputError
        An object without perturbed demonstrations or without sweeps.
    """
    out = []
    for name in objects:
        mine = [d for d in demos if d.object_name == name]
        perturbed = [d for d in mine if demo_kind(d) == "perturb"]
        sweeps = [d for d in mine if demo_kind(d) == "sweep"]
        if not perturbed or not sweeps:
            raise InputError(None, f"object {name!r}: {len(perturbed)} perturbed demonstration(s) and {len(sweeps)} "
                                   "sweep(s) among the demos; eq. 9 and 10 need at least one of each")
        refs = [sensed_reference(d) for d in perturbed]
        x = np.concatenate([displacements(d, r) for d, r in zip(perturbed, refs)])
        radius = float(np.mean([r.radius for r in refs]))
        stiffness = relative_stiffness(x, grasp.base_stiffness, radius)
        feats = np.concatenate([workspace_features(d) for d in sweeps])
        workspace = fit_workspace(feats, grasp.gmm_max_components, grasp.coverage, seed=0)
        out.append(ObjectGrasp(object=name, stiffness=stiffness, workspace=workspace,
                               demos=[d.demo_id for d in perturbed], sweeps=[d.demo_id for d in sweeps]))
        log.info("%s: k_trans %s N/m, k_rot %s N·m/rad, workspace K = %d", name,
                 np.round(stiffness.k_trans, 1), np.round(stiffness.k_rot, 4), workspace.n_components)
    return GraspSpec(objects=out, provenance=provenance)


def run_learn_grasp(cfg, out: Path | None = None, progress=None) -> tuple[GraspSpec, Path]:
    """The ``learn grasp`` stage: ``<work>/demos`` → ``<processed>/grasp.json`` (``lfdpipe.grasp/1``, validated)."""
    from lfdpipe.hand.grasp.spec import write_grasp_spec
    from lfdpipe.hand.records import load_hand_demos
    from lfdpipe.io import provenance
    from lfdpipe.progress import SILENT

    progress = progress or SILENT
    demos = load_hand_demos(cfg.pipeline.demos)
    progress.start("learn grasp", len(cfg.hand.objects))
    opts = {k: getattr(cfg.grasp, k) for k in ("base_stiffness", "gmm_max_components", "coverage")}
    opts["rest_s"] = REST_S
    spec = learn_grasp(demos, cfg.hand.objects, cfg.grasp, provenance(cfg, opts, cfg.pipeline.demos))
    progress.advance(len(cfg.hand.objects))
    path = Path(out or cfg.pipeline.processed / "grasp.json")
    write_grasp_spec(path, spec)
    return spec, path
