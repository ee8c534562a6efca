"""The hand family's typed demo: :class:`HandDemo`, and its Parquet file (schema ``lfdpipe.hand_demo/1``).

What the hand ingest (:mod:`lfdpipe.hand.ingest`) makes of one recording and every hand learning stage reads.
Only sensor streams: no ground truth (that stays on the recording's ``/lfd/*`` topics, read by
:func:`lfdpipe.sim.hand.recording.read_hand_truth` for evaluation).

Frames and units: the palm frame (``frame_id`` of the recording, = the hand world's frame: origin at the palm's
centre, z up, the palm fixed), metres, radians, newtons, seconds; quaternions ``(w, x, y, z)``, sign-continuous.

Parquet columns (one row per sample of the uniform clock)::

    t                                               s, from 0
    object_pos_{x,y,z}, object_quat_{w,x,y,z}       the tracked object frame
    <finger>_point_{x,y,z}                          contact point, m (NaN without contact)
    <finger>_normal_{x,y,z}                         unit normal, object → pad (NaN without contact)
    <finger>_force_{x,y,z}                          force of the object on the pad, N
    <finger>_contact                                bool
    <joint>_pos, <joint>_vel, <joint>_effort        rad, rad/s, N·m (commanded)

Metadata (key ``lfdpipe``): ``schema``, ``demo_id``, ``object``, ``fingers``, ``joints``, ``frame_id``,
``rate_hz``, ``source`` (file, sha256), ``streams`` (per stream: messages, gaps filled), ``ingest`` options,
``lfdpipe_version``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from lfdpipe.errors import InputError

__all__ = ["HAND_DEMO_SCHEMA", "HandDemo", "load_hand_demo", "load_hand_demos", "save_hand_demo"]

HAND_DEMO_SCHEMA = "lfdpipe.hand_demo/1"
_XYZ, _WXYZ = ("x", "y", "z"), ("w", "x", "y", "z")


@dataclass(frozen=True, eq=False)
class HandDemo:
    """One hand demonstration on a uniform clock (palm frame; module docstring).

    Attributes
    ----------
    demo_id : str
    object_name : str
    t : ndarray, shape (n,)
        s, ``t[k] = k / rate_hz``.
    object_pos : ndarray, shape (n, 3)
        m.
    object_quat : ndarray, shape (n, 4)
        (w, x, y, z), sign-continuous.
    tip_point, tip_normal, tip_force : ndarray, shape (n, F, 3)
        Per fingertip of ``finger_names``: contact point (m), unit normal object → pad, force on the pad (N);
        point and normal NaN without contact.
    tip_contact : ndarray of bool, shape (n, F)
    joint_pos, joint_vel, joint_effort : ndarray, shape (n, J)
        ``joint_names`` order; rad, rad/s, N·m.
    finger_names, joint_names : tuple of str
    rate_hz : float
    meta : dict
        Provenance (module docstring).
    """

    demo_id: str
    object_name: str
    t: np.ndarray
    object_pos: np.ndarray
    object_quat: np.ndarray
    tip_point: np.ndarray
    tip_normal: np.ndarray
    tip_force: np.ndarray
    tip_contact: np.ndarray
    joint_pos: np.ndarray
    joint_vel: np.ndarray
    joint_effort: np.ndarray
    finger_names: tuple[str, ...]
    joint_names: tuple[str, ...]
    rate_hz: float
    meta: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        n, nf, nj = self.t.shape[0], len(self.finger_names), len(self.joint_names)
        shapes = {"object_pos": (n, 3), "object_quat": (n, 4), "tip_point": (n, nf, 3), "tip_normal": (n, nf, 3),
                  "tip_force": (n, nf, 3), "tip_contact": (n, nf), "joint_pos": (n, nj), "joint_vel": (n, nj),
                  "joint_effort": (n, nj)}
        for name, shape in shapes.items():
            if getattr(self, name).shape != shape:
                raise ValueError(f"HandDemo.{name}: expected shape {shape}, got {getattr(self, name).shape}")

    @property
    def n(self) -> int:
        return int(self.t.shape[0])

    def normal_force(self) -> np.ndarray:
        """``f · n`` per fingertip, N, shape (n, F); 0 without contact."""
        fn = np.einsum("kfi,kfi->kf", self.tip_force, np.nan_to_num(self.tip_normal))
        return np.where(self.tip_contact, fn, 0.0)

    def tangential_force(self) -> np.ndarray:
        """The force's part in the contact's tangent plane, N, shape (n, F, 3); 0 without contact."""
        ft = self.tip_force - self.normal_force()[..., None] * np.nan_to_num(self.tip_normal)
        return np.where(self.tip_contact[..., None], ft, 0.0)

    def friction_ratio(self) -> np.ndarray:
        """``|f_t| / f_n`` per fingertip, shape (n, F) (NaN without contact or pressure): slip where it exceeds μ
        (:func:`lfdpipe.hand.slip.friction_ratio` of :meth:`tangential_force` and :meth:`normal_force`)."""
        from lfdpipe.hand.slip import friction_ratio

        return friction_ratio(self.tangential_force(), self.normal_force())

    def columns(self) -> dict[str, np.ndarray]:
        """The Parquet columns (module docstring)."""
        cols: dict[str, np.ndarray] = {"t": self.t}
        cols.update({f"object_pos_{a}": self.object_pos[:, i] for i, a in enumerate(_XYZ)})
        cols.update({f"object_quat_{a}": self.object_quat[:, i] for i, a in enumerate(_WXYZ)})
        for k, f in enumerate(self.finger_names):
            for what, arr in (("point", self.tip_point), ("normal", self.tip_normal), ("force", self.tip_force)):
                cols.update({f"{f}_{what}_{a}": arr[:, k, i] for i, a in enumerate(_XYZ)})
            cols[f"{f}_contact"] = self.tip_contact[:, k]
        for j, name in enumerate(self.joint_names):
            cols[f"{name}_pos"] = self.joint_pos[:, j]
            cols[f"{name}_vel"] = self.joint_vel[:, j]
            cols[f"{name}_effort"] = self.joint_effort[:, j]
        return cols


def save_hand_demo(path: str | Path, demo: HandDemo) -> Path:
    """Write ``demo`` as Parquet (columns and metadata of the module docstring), atomically."""
    from lfdpipe.io import write_parquet

    meta = dict(demo.meta)
    meta.update(schema=HAND_DEMO_SCHEMA, demo_id=demo.demo_id, object=demo.object_name,
                fingers=list(demo.finger_names), joints=list(demo.joint_names), rate_hz=demo.rate_hz)
    return write_parquet(path, demo.columns(), meta)


def load_hand_demo(path: str | Path) -> HandDemo:
    """Read a :func:`save_hand_demo` file.

    Raises
    ------
    InputError
        Not such a file: the schema, a missing column or metadata field (named).
    """
    from lfdpipe.io import read_parquet

    path = Path(path)
    cols, meta = read_parquet(path)
    if meta.get("schema") != HAND_DEMO_SCHEMA:
        raise InputError(path, f"metadata schema is {meta.get('schema')!r}, expected {HAND_DEMO_SCHEMA!r}")
    for key in ("demo_id", "object", "fingers", "joints", "rate_hz"):
        if key not in meta:
            raise InputError(path, f"metadata {key!r}: missing (expected in a {HAND_DEMO_SCHEMA} file)")
    fingers, joints = tuple(meta["fingers"]), tuple(meta["joints"])

    def col(name: str) -> np.ndarray:
        if name not in cols:
            raise InputError(path, f"column {name!r}: missing (expected in a {HAND_DEMO_SCHEMA} file)")
        return np.asarray(cols[name])

    def block(prefix: str, comps) -> np.ndarray:
        return np.column_stack([col(f"{prefix}_{a}").astype(float) for a in comps])

    n = col("t").shape[0]
    tips = {what: np.stack([block(f"{f}_{what}", _XYZ) for f in fingers], axis=1) if fingers
            else np.zeros((n, 0, 3)) for what in ("point", "normal", "force")}
    contact = (np.column_stack([col(f"{f}_contact").astype(bool) for f in fingers]) if fingers
               else np.zeros((n, 0), dtype=bool))

    def joint(what: str) -> np.ndarray:
        return np.column_stack([col(f"{j}_{what}").astype(float) for j in joints]) if joints else np.zeros((n, 0))

    return HandDemo(demo_id=str(meta["demo_id"]), object_name=str(meta["object"]), t=col("t").astype(float),
                    object_pos=block("object_pos", _XYZ), object_quat=block("object_quat", _WXYZ),
                    tip_point=tips["point"], tip_normal=tips["normal"], tip_force=tips["force"], tip_contact=contact,
                    joint_pos=joint("pos"), joint_vel=joint("vel"), joint_effort=joint("effort"),
                    finger_names=fingers, joint_names=joints, rate_hz=float(meta["rate_hz"]), meta=meta)


def load_hand_demos(folder: str | Path) -> list[HandDemo]:
    """Every ``*.parquet`` hand demo of a folder, by file name.

    Raises
    ------
    InputError
        An empty or missing folder, or a file that is not a hand demo.
    """
    folder = Path(folder)
    files = sorted(folder.glob("*.parquet")) if folder.is_dir() else []
    if not files:
        raise InputError(folder, "no hand demos (*.parquet) here; run `lfdpipe hand ingest` first")
    return [load_hand_demo(p) for p in files]
