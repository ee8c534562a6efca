"""End-effector variables expressed in the base frame and in every object's frame.

For an object ``o`` with pose ``(p_o, R_o)`` in the base frame (per sample),
the EE variables in the object frame are

- position ``p^o = R_oᵀ (p_ee − p_o)`` (m),
- force ``F^o = R_oᵀ F`` and torque ``τ^o = R_oᵀ τ`` (N, N·m; directions only:
  a wrench's reference point does not move with the frame),
- orientation ``q^o = q_o⁻¹ ⊗ q_ee`` (``w, x, y, z``, sign-continuous).

The base frame ``RF_0`` is named ``"base"``; its variables are the recorded ones.

A variable group the demonstration lacks (force in a position-only recording, torque in a
position-only or force-only one; :mod:`lfdpipe.records`) is ``None`` in every frame.

The optional ``"tool"`` frame (an extension, for tasks on an untracked surface)
has the end effector's own orientation at each sample and the base origin:
``F^tool = R_eeᵀ F`` is the wrench as the wrist sensor sees it, the same pressing
axis in every demonstration however the surface was oriented; ``p^tool = R_eeᵀ
p_ee``; the orientation is the identity.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lfdpipe.records import Demo
from lfdpipe.rotations import rotation_from_wxyz, rotation_to_wxyz, sign_continuous

BASE = "base"
TOOL = "tool"


@dataclass(frozen=True, eq=False)
class FrameView:
    """EE variables of one demo in one frame.

    Attributes
    ----------
    pos : ndarray, shape (n, 3), m
    quat : ndarray, shape (n, 4), (w, x, y, z)
    force : ndarray, shape (n, 3), N, or None when the demo has no force
    torque : ndarray, shape (n, 3), N·m, or None when the demo has no torque
    """

    pos: np.ndarray
    quat: np.ndarray
    force: np.ndarray | None
    torque: np.ndarray | None

    def variable(self, name: str) -> np.ndarray:
        """``"position"``, ``"force"`` or ``"torque"``, shape (n, 3).

        Raises ``KeyError`` for an unknown name or a variable the demo does not have.
        """
        value = {"position": self.pos, "force": self.force, "torque": self.torque}.get(name)
        if value is None:
            raise KeyError(f"{name!r} is not a variable of this demonstration (an absent variable group?)")
        return value


@dataclass(frozen=True, eq=False)
class FramesTable:
    """Every demo's EE variables in every frame (``frames.parquet``, read by ``io.load_frames_table``).

    Attributes
    ----------
    t : ndarray, shape (T,), s on the aligned clock (the demos are aligned: one clock)
    frames : tuple of str
        ``base``, the objects, then ``tool`` if it was written.
    views : mapping of demo id to (mapping of frame name to FrameView)
    variable_groups : tuple of str
    """

    t: np.ndarray
    frames: tuple[str, ...]
    views: dict
    variable_groups: tuple[str, ...]

    @property
    def has_force(self) -> bool:
        return "force" in self.variable_groups


def _apply(rot, x: np.ndarray | None) -> np.ndarray | None:
    """``rot.apply(x)`` for a present variable, None for an absent one."""
    return None if x is None else rot.apply(np.array(x, dtype=np.float64))


def to_frame(obj_pos: np.ndarray, obj_quat: np.ndarray, ee_pos: np.ndarray, ee_quat: np.ndarray,
             force: np.ndarray | None, torque: np.ndarray | None) -> FrameView:
    """Express EE pose and wrench (base frame) in an object frame (see module docstring).

    All inputs have shape (n, 3) or (n, 4) and are per-sample; ``force`` and ``torque`` may be
    None (absent variable groups), and are then None in the view.
    """
    rot_o = rotation_from_wxyz(obj_quat)
    inv = rot_o.inv()
    pos = inv.apply(np.asarray(ee_pos, dtype=np.float64) - obj_pos)
    quat = sign_continuous(rotation_to_wxyz(inv * rotation_from_wxyz(ee_quat)))
    return FrameView(pos=pos, quat=quat, force=_apply(inv, force), torque=_apply(inv, torque))


def from_frame(obj_pos: np.ndarray, obj_quat: np.ndarray, view: FrameView) -> FrameView:
    """The inverse of :func:`to_frame`: object-frame variables back to the base frame."""
    rot_o = rotation_from_wxyz(obj_quat)
    pos = rot_o.apply(np.array(view.pos, dtype=np.float64)) + obj_pos
    quat = sign_continuous(rotation_to_wxyz(rot_o * rotation_from_wxyz(view.quat)))
    return FrameView(pos=pos, quat=quat, force=_apply(rot_o, view.force), torque=_apply(rot_o, view.torque))


def frame_names(object_names: tuple[str, ...] | list[str], tool: bool = False) -> tuple[str, ...]:
    """Candidate frames of a task: ``"base"``, the objects in configuration order, then ``"tool"`` if asked."""
    return (BASE, *object_names, *((TOOL,) if tool else ()))


def tool_view(demo: Demo) -> FrameView:
    """EE variables in the tool frame (see module docstring)."""
    inv = rotation_from_wxyz(demo.ee_quat).inv()
    return FrameView(pos=inv.apply(np.array(demo.ee_pos)), quat=np.tile([1.0, 0.0, 0.0, 0.0], (demo.n_steps, 1)),
                     force=_apply(inv, demo.ee_force), torque=_apply(inv, demo.ee_torque))


def demo_in_frames(demo: Demo, tool: bool = False) -> dict[str, FrameView]:
    """The demo's EE variables in ``"base"``, every object frame, and the tool frame if asked."""
    views = {BASE: FrameView(pos=demo.ee_pos, quat=demo.ee_quat, force=demo.ee_force, torque=demo.ee_torque)}
    for name, track in demo.objects.items():
        views[name] = to_frame(track.pos, track.quat, demo.ee_pos, demo.ee_quat, demo.ee_force, demo.ee_torque)
    if tool:
        views[TOOL] = tool_view(demo)
    return views


RIGID_TOL_M = 0.005     # m: a rigidly attached frame's relative position stays this close to its median
RIGID_TOL_RAD = 0.035   # rad (2°): ... and its relative orientation this close to its mean
RIGID_QUANTILE = 95.0   # percentile of the deviations over all samples of all demos (a dropout's glitch is not motion)


def frame_poses(demo: Demo, frame: str) -> tuple[np.ndarray, np.ndarray] | None:
    """A fixed-origin frame's pose in base per sample, ``(pos (n, 3) m, quat (n, 4) wxyz)``; None for ``tool``."""
    if frame == TOOL:
        return None
    if frame == BASE:
        return np.zeros((demo.n_steps, 3)), np.tile([1.0, 0.0, 0.0, 0.0], (demo.n_steps, 1))
    track = demo.objects[frame]
    return np.asarray(track.pos, dtype=np.float64), np.asarray(track.quat, dtype=np.float64)


def is_rigidly_attached(demos, a: str, b: str, tol_m: float = RIGID_TOL_M, tol_rad: float = RIGID_TOL_RAD) -> bool:
    """Whether frame ``b`` is one constant rigid transform of frame ``a`` in every demonstration.

    The pose of ``b`` in ``a`` over all samples of all demos (one pooled set: the *same* transform
    in every demo, not one per demo) stays within ``tol_m`` of its median position and ``tol_rad``
    of its mean orientation at the ``RIGID_QUANTILE`` percentile: a tracking jitter of a few tenths
    of a millimetre passes, an object placed anew in each demo does not. ``tool`` is never attached
    (its frame turns with the end effector).
    """
    rel_pos, rel_rot = [], []
    for demo in demos:
        pa, pb = frame_poses(demo, a), frame_poses(demo, b)
        if pa is None or pb is None:
            return False
        inv_a = rotation_from_wxyz(pa[1]).inv()
        rel_pos.append(inv_a.apply(pb[0] - pa[0]))
        rel_rot.append(rotation_to_wxyz(inv_a * rotation_from_wxyz(pb[1])))
    pos = np.concatenate(rel_pos)
    rot = rotation_from_wxyz(np.concatenate(rel_rot))
    pos_dev = np.linalg.norm(pos - np.median(pos, axis=0), axis=1)
    rot_dev = (rot.mean().inv() * rot).magnitude()
    return bool(np.percentile(pos_dev, RIGID_QUANTILE) <= tol_m and np.percentile(rot_dev, RIGID_QUANTILE) <= tol_rad)


def rigid_classes(demos, frames: tuple[str, ...]) -> tuple[int, ...]:
    """Per frame, the index of the earliest frame it is rigidly attached to (itself if none).

    A grater clamped to the table of a fixed robot is base up to one constant transform: the two
    frames carry the same evidence, and the segmenter scores them as one (:mod:`lfdpipe.segment`).
    Attachment is tested against the class representatives in order, so every class is named by
    its earliest member (``base`` first).
    """
    rep = list(range(len(frames)))
    for g, name in enumerate(frames):
        for f in range(g):
            if rep[f] == f and is_rigidly_attached(demos, frames[f], name):
                rep[g] = f
                break
    return tuple(rep)


def run_frames(cfg) -> Path:
    """The ``frames`` stage: ``<work>/aligned/`` → ``<work>/frames.parquet`` (with provenance)."""
    from lfdpipe.io import load_demoset, provenance, save_frames_table

    aligned = load_demoset(cfg.pipeline.aligned, stage="frames")
    return save_frames_table(cfg.pipeline.frames_table, aligned, provenance(cfg, {}, cfg.pipeline.aligned),
                             tool=cfg.criteria.tool_frame)
