"""The robust-grasping spec, ``lfdpipe.grasp/1``: per object the relative stiffness (eq. 9) and the workspace
model (eq. 10), JSON with a shipped JSON Schema (``grasp.schema.json``), validated on load.

Frames and units: every stiffness and direction is in the *reference frame*, the virtual object frame of the
three contact points at SetGrasp (eq. 7–8: x along thumb → middle, z normal to the contact plane), which is
also the frame the object-level controller takes its diagonal stiffness in. N/m, N·m/rad; the workspace
features are the virtual frame's pose relative to the reference: position in mm, rotation vector in degrees,
both on the reference frame's axes.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from lfdpipe.errors import InputError

__all__ = ["GRASP_SCHEMA", "WORKSPACE_FEATURES", "GraspSpec", "ObjectGrasp", "RelativeStiffness", "Workspace",
           "load_grasp_spec", "schema", "spec_from_document", "write_grasp_spec"]

GRASP_SCHEMA = "lfdpipe.grasp/1"
WORKSPACE_FEATURES = ("x_mm", "y_mm", "z_mm", "rx_deg", "ry_deg", "rz_deg")


@dataclass(frozen=True)
class RelativeStiffness:
    """Eq. 9 for one object: ``K = α Σ⁻¹`` per block (module docstring for frames and units).

    Attributes
    ----------
    k_trans, k_rot : list of 3 float
        The diagonal the controller runs (reference-frame axes), N/m and N·m/rad.
    K_trans, K_rot : 3 × 3 lists
        The full blocks α_t (Σ⁻¹)_tt and α_r (Σ⁻¹)_rr.
    alpha_trans, alpha_rot : float
        α of each block: trace(K_trans) / 3 = the base stiffness, trace(K_rot) / 3 = base · d².
    principal_trans, principal_rot : list of 3 float
        Eigenvalues of K_trans and K_rot, ascending.
    directions_trans, directions_rot : 3 × 3 lists
        The matching unit eigenvectors as rows (sign: largest component positive).
    covariance : 6 × 6 list
        Σ of eq. 9 (m², m·rad, rad²): displacements of the object-fixed reference point and the object's
        rotation vector, about the rest pose x_r.
    samples : int
    grasp_radius_m : float
        d: mean distance of the sensed contact points from their centroid at rest.
    """

    k_trans: list[float]
    k_rot: list[float]
    K_trans: list[list[float]]
    K_rot: list[list[float]]
    alpha_trans: float
    alpha_rot: float
    principal_trans: list[float]
    principal_rot: list[float]
    directions_trans: list[list[float]]
    directions_rot: list[list[float]]
    covariance: list[list[float]]
    samples: int
    grasp_radius_m: float


@dataclass(frozen=True)
class Workspace:
    """The workspace GMM of eq. 10 over :data:`WORKSPACE_FEATURES`, and its likelihood threshold.

    A virtual-frame pose lies in the workspace when ``log p(x) >= log_threshold``.
    """

    features: list[str]
    weights: list[float]
    means: list[list[float]]
    covariances: list[list[list[float]]]
    log_threshold: float
    coverage: float
    n_components: int
    bic: list[float]
    samples: int

    def model(self):
        """The mixture as a fitted :class:`sklearn.mixture.GaussianMixture` (for ``score_samples``)."""
        from sklearn.mixture import GaussianMixture

        cov = np.asarray(self.covariances, dtype=float)
        g = GaussianMixture(n_components=len(self.weights), covariance_type="full")
        g.weights_ = np.asarray(self.weights, dtype=float)
        g.means_ = np.asarray(self.means, dtype=float)
        g.covariances_ = cov
        g.precisions_cholesky_ = np.linalg.cholesky(np.linalg.inv(cov)).astype(float)
        return g


@dataclass(frozen=True)
class ObjectGrasp:
    """One object's (grasp's) learned parameters."""

    object: str
    stiffness: RelativeStiffness
    workspace: Workspace
    demos: list[str]
    sweeps: list[str]


@dataclass(frozen=True)
class GraspSpec:
    """The ``lfdpipe.grasp/1`` document: objects in ``[hand] objects`` order, and the provenance."""

    objects: list[ObjectGrasp]
    provenance: dict[str, Any]
    schema: str = GRASP_SCHEMA

    def object(self, name: str) -> ObjectGrasp:
        for o in self.objects:
            if o.object == name:
                return o
        raise KeyError(f"the spec has no object {name!r} (it has {[o.object for o in self.objects]})")

    def to_dict(self) -> dict[str, Any]:
        return {"schema": self.schema, "objects": [asdict(o) for o in self.objects], "provenance": self.provenance}


def schema() -> dict[str, Any]:
    """The shipped JSON Schema of ``lfdpipe.grasp/1``."""
    text = resources.files("lfdpipe.hand.grasp").joinpath("grasp.schema.json").read_text(encoding="utf-8")
    return json.loads(text)


def _problems(doc: Any) -> list[str]:
    from lfdpipe.io import json_schema_problems

    out = json_schema_problems(schema(), doc, limit=5)
    if out:
        return out
    for i, o in enumerate(doc["objects"]):  # what a schema cannot say
        for name in ("K_trans", "K_rot"):
            m = np.asarray(o["stiffness"][name], dtype=float)
            if not np.allclose(m, m.T, atol=1e-9 * max(1.0, np.abs(m).max())) or np.linalg.eigvalsh(m).min() <= 0:
                out.append(f"$.objects[{i}].stiffness.{name}: expected a symmetric positive-definite matrix")
        for k, c in enumerate(o["workspace"]["covariances"]):
            c = np.asarray(c, dtype=float)
            if not np.allclose(c, c.T) or np.linalg.eigvalsh(c).min() <= 0:
                out.append(f"$.objects[{i}].workspace.covariances[{k}]: expected a symmetric positive-definite "
                           "matrix")
        w = o["workspace"]["weights"]
        if abs(sum(w) - 1.0) > 1e-6:
            out.append(f"$.objects[{i}].workspace.weights: expected weights summing to 1, got {sum(w):.6g}")
    return out


def spec_from_document(doc: Any, source: str | Path | None = None) -> GraspSpec:
    """A :class:`GraspSpec` from its JSON document, validated (schema, then SPD matrices and weights).

    Raises
    ------
    InputError
        One line naming ``source`` and the first problem's JSON path.
    """
    problems = _problems(doc)
    if problems:
        more = f" (and {len(problems) - 1} more)" if len(problems) > 1 else ""
        raise InputError(source, f"not a valid {GRASP_SCHEMA} spec: {problems[0]}{more}")
    objects = [ObjectGrasp(object=o["object"], stiffness=RelativeStiffness(**o["stiffness"]),
                           workspace=Workspace(**o["workspace"]), demos=list(o["demos"]), sweeps=list(o["sweeps"]))
               for o in doc["objects"]]
    return GraspSpec(objects=objects, provenance=dict(doc["provenance"]), schema=doc["schema"])


def write_grasp_spec(path: str | Path, spec: GraspSpec) -> Path:
    """Validate and write ``spec`` as canonical JSON, atomically."""
    from lfdpipe.io import write_json

    doc = json.loads(json.dumps(spec.to_dict()))
    spec_from_document(doc, path)
    return write_json(path, doc)


def load_grasp_spec(path: str | Path) -> GraspSpec:
    """Read and validate a ``lfdpipe.grasp/1`` file (:class:`~lfdpipe.errors.InputError` when invalid)."""
    from lfdpipe.io import read_json

    return spec_from_document(read_json(path), path)
