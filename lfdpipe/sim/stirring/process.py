"""The outcome of stirring, measured in simulation: coverage, rounds, bowl motion, peak forces.

:class:`StirringProcess` is advanced once per physics step (after ``mj_step2``) with the spoon-wall
contacts, the bowl pose, the arms' sensed wrenches and the teacher's phase; :meth:`StirringProcess.finish`
returns the :class:`StirringMetrics` recorded on ``/lfd/metrics``.

Definitions
-----------
Spoon-wall contact
    The contacts between the active arm's ``spoon`` geom and the bowl's wall segments
    (``bowl_wall_*``); the *normal force* is the sum of their normal components (``mj_contactForce``),
    N; the *contact point* is their force-weighted mean position, expressed in the bowl frame (origin
    at the bowl's underside centre, z up its axis).
Coverage
    The inner wall is divided into ``ANGLE_BINS`` = 36 angular bins (10 deg, from the bowl frame's x
    axis, counter-clockwise about z) x ``HEIGHT_BANDS`` = 4 height bands, equal slices of the wall
    between ``WALL_Z_RANGE`` = (0.015, 0.070) m above the bowl's underside (the band of wall a spoon
    can sweep without scraping the bottom or crossing the rim). A cell is *covered* once the contact
    point has been in it at some step of the ``stir`` phase with a normal force of at least
    ``COVER_FORCE_N`` = 1 N. ``coverage`` is the covered share of the 144 cells, in [0, 1];
    ``angular_coverage`` the share of the 36 angular bins covered in any band.
Rounds
    ``rounds`` = the angle, about the bowl axis, the contact point has advanced (signed, counter-
    clockwise positive, unwrapped) over the steps of the ``stir`` phase in which the normal force is at
    least ``COVER_FORCE_N``, divided by 2 pi; ``rounds_completed`` = ``floor(|rounds|)``.
Bowl motion
    Relative to the bowl's pose at the first step of the ``stir`` phase: ``bowl_displacement_m`` the
    largest horizontal distance its origin moved during ``stir``, ``bowl_displacement_end_m`` the
    distance at the end of ``stir``; ``bowl_rotation_deg`` the largest rotation angle of its
    orientation (any axis; the yaw about z dominates), ``bowl_rotation_end_deg`` at the end.
Forces
    ``peak_wall_force_n``: the largest spoon-wall normal force of the run; ``mean_wall_force_n``: its
    mean over the ``stir`` steps in contact; ``contact_share``: the share of ``stir`` steps with a
    normal force of at least ``COVER_FORCE_N``; ``peak_force_<side>_n``: the largest norm of each arm's
    sensed (load-compensated) wrist force over the run, N.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import mujoco
import numpy as np

__all__ = ["ANGLE_BINS", "COVER_FORCE_N", "HEIGHT_BANDS", "WALL_Z_RANGE", "StirringMetrics",
           "StirringProcess", "WallContact", "read_wall_contact"]

ANGLE_BINS: int = 36
HEIGHT_BANDS: int = 4
WALL_Z_RANGE: tuple[float, float] = (0.015, 0.070)
COVER_FORCE_N: float = 1.0


@dataclass(frozen=True)
class StirringMetrics:
    """The process outcome of one demonstration (see the module docstring for the definitions).

    Forces in N, distances in m, angles in degrees, durations in s.
    """

    coverage: float
    angular_coverage: float
    rounds: float
    rounds_completed: int
    bowl_displacement_m: float
    bowl_displacement_end_m: float
    bowl_rotation_deg: float
    bowl_rotation_end_deg: float
    peak_wall_force_n: float
    mean_wall_force_n: float
    contact_share: float
    peak_force_right_n: float
    peak_force_left_n: float
    stir_duration_s: float
    active_arm: str

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True)
class WallContact:
    """Spoon-wall contact of one step: normal force (N) and contact point (3,), world, m (NaN if none)."""

    force: float
    point: np.ndarray
    force_on_spoon: np.ndarray  # (3,), N, world: total contact force of the bowl on the spoon


_NO_POINT = np.full(3, np.nan)


def read_wall_contact(model: mujoco.MjModel, data: mujoco.MjData, spoon: int, walls: frozenset[int]) -> WallContact:
    """Sum the contacts between geom ``spoon`` and the geoms ``walls`` (read after ``mj_step2``)."""
    total, weighted = 0.0, np.zeros(3)
    on_spoon = np.zeros(3)
    wrench = np.zeros(6)
    for i in range(data.ncon):
        c = data.contact[i]
        g1, g2 = int(c.geom1), int(c.geom2)
        if c.efc_address < 0 or not ((g1 == spoon and g2 in walls) or (g2 == spoon and g1 in walls)):
            continue
        mujoco.mj_contactForce(model, data, i, wrench)
        fn = float(wrench[0])
        frame = c.frame.reshape(3, 3)  # rows: normal (geom1 -> geom2), tangents
        f_world = frame.T @ wrench[:3]  # force of geom1 on geom2, world
        on_spoon += f_world if g2 == spoon else -f_world
        total += fn
        weighted += fn * c.pos
    if total <= 0.0:
        return WallContact(0.0, _NO_POINT, on_spoon)
    return WallContact(total, weighted / total, on_spoon)


def _angle_deg(q: np.ndarray) -> float:
    """Rotation angle of unit quaternion ``q`` (w, x, y, z), degrees."""
    return math.degrees(2.0 * math.atan2(float(np.linalg.norm(q[1:])), abs(float(q[0]))))


class StirringProcess:
    """Accumulates :class:`StirringMetrics` step by step.

    Parameters
    ----------
    active : {"right", "left"}
    stir_phase : int
        Index of the ``stir`` phase label.
    """

    def __init__(self, active: str, stir_phase: int):
        self.active = active
        self.stir_phase = int(stir_phase)
        self.covered = np.zeros((HEIGHT_BANDS, ANGLE_BINS), dtype=bool)
        self._angle = 0.0
        self._prev_angle: float | None = None
        self._bowl0: tuple[np.ndarray, np.ndarray] | None = None
        self._disp = self._disp_end = self._rot = self._rot_end = 0.0
        self._peak_wall = 0.0
        self._sum_wall = 0.0
        self._n_contact = self._n_stir = 0
        self._peak = {"right": 0.0, "left": 0.0}
        self._stir_t = [math.nan, math.nan]

    def update(self, t: float, phase: int, contact: WallContact, bowl_pos: np.ndarray, bowl_quat: np.ndarray,
               sensed_force: dict[str, np.ndarray]) -> None:
        """Advance by one step (time ``t``, s; bowl pose world, quaternion w, x, y, z; forces N, world)."""
        for side, f in sensed_force.items():
            self._peak[side] = max(self._peak[side], math.sqrt(float(f @ f)))
        self._peak_wall = max(self._peak_wall, contact.force)
        if phase != self.stir_phase:
            self._prev_angle = None
            return
        if self._bowl0 is None:
            self._bowl0 = (bowl_pos.copy(), bowl_quat.copy())
            self._stir_t[0] = t
        self._stir_t[1] = t
        self._n_stir += 1
        p0, q0 = self._bowl0
        self._disp_end = math.hypot(bowl_pos[0] - p0[0], bowl_pos[1] - p0[1])
        self._disp = max(self._disp, self._disp_end)
        rel = np.empty(4)
        inv0 = np.empty(4)
        mujoco.mju_negQuat(inv0, q0)
        mujoco.mju_mulQuat(rel, inv0, bowl_quat)
        self._rot_end = _angle_deg(rel)
        self._rot = max(self._rot, self._rot_end)
        if contact.force < COVER_FORCE_N:
            self._prev_angle = None
            return
        self._n_contact += 1
        self._sum_wall += contact.force
        # contact point in the bowl frame
        mat = np.empty(9)
        mujoco.mju_quat2Mat(mat, bowl_quat)
        local = mat.reshape(3, 3).T @ (contact.point - bowl_pos)
        angle = math.atan2(local[1], local[0])
        if self._prev_angle is not None:
            self._angle += (angle - self._prev_angle + math.pi) % (2 * math.pi) - math.pi
        self._prev_angle = angle
        lo, hi = WALL_Z_RANGE
        if lo <= local[2] < hi:
            band = int((local[2] - lo) / (hi - lo) * HEIGHT_BANDS)
            k = int((angle % (2 * math.pi)) / (2 * math.pi) * ANGLE_BINS) % ANGLE_BINS
            self.covered[min(band, HEIGHT_BANDS - 1), k] = True

    def finish(self) -> StirringMetrics:
        """The metrics of the run so far."""
        rounds = self._angle / (2 * math.pi)
        duration = (self._stir_t[1] - self._stir_t[0]) if self._n_stir else 0.0
        return StirringMetrics(
            coverage=float(self.covered.mean()),
            angular_coverage=float(self.covered.any(axis=0).mean()),
            rounds=float(rounds),
            rounds_completed=int(math.floor(abs(rounds) + 1e-9)),
            bowl_displacement_m=float(self._disp),
            bowl_displacement_end_m=float(self._disp_end),
            bowl_rotation_deg=float(self._rot),
            bowl_rotation_end_deg=float(self._rot_end),
            peak_wall_force_n=float(self._peak_wall),
            mean_wall_force_n=float(self._sum_wall / self._n_contact) if self._n_contact else 0.0,
            contact_share=float(self._n_contact / self._n_stir) if self._n_stir else 0.0,
            peak_force_right_n=float(self._peak["right"]),
            peak_force_left_n=float(self._peak["left"]),
            stir_duration_s=float(duration),
            active_arm=self.active,
        )
