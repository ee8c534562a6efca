"""What varies between stirring demonstrations: :class:`StirringScenario` (role, bowl pose, grasp, start).

Frames and units: the world frame ``base`` of :mod:`lfdpipe.sim.stirring.scene` (origin on the table
top midway between the arm bases, z up, x over the table), metres, radians.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from lfdpipe.sim.scene import ARM_JOINTS, JOINT_LIMITS, ScenarioError

__all__ = ["BOWL_X_RANGE", "BOWL_Y_RANGE", "SIDES", "StirringScenario", "other_side"]

SIDES: tuple[str, str] = ("right", "left")
#: Where the bowl's underside centre may be, m (whether both arms reach their task poses for a given
#: bowl, grasp and start is checked per draw by :func:`lfdpipe.sim.stirring.variability.reachable`).
BOWL_X_RANGE: tuple[float, float] = (0.40, 0.52)
BOWL_Y_RANGE: tuple[float, float] = (-0.06, 0.06)


def other_side(side: str) -> str:
    """``"left"`` for ``"right"`` and back."""
    if side not in SIDES:
        raise ValueError(f"side must be one of {SIDES}, got {side!r}")
    return SIDES[1 - SIDES.index(side)]


def _joints(value, name: str) -> tuple[float, ...]:
    q = tuple(float(v) for v in value)
    if len(q) != len(ARM_JOINTS) or not all(math.isfinite(v) for v in q):
        raise ScenarioError(f"StirringScenario.{name}: expected {len(ARM_JOINTS)} finite angles (rad), got {value!r}")
    for j, (v, lim) in enumerate(zip(q, JOINT_LIMITS)):
        if abs(v) > lim:
            raise ScenarioError(f"StirringScenario.{name}[j{j + 1}]={v:.4g} rad is outside +-{lim:.4g} rad")
    return q


@dataclass(frozen=True)
class StirringScenario:
    """The setup of one stirring demonstration.

    Parameters
    ----------
    active : {"right", "left"}
        The arm that stirs; the other holds the bowl.
    bowl_position : tuple of 3 float
        Bowl frame origin (underside centre), m, base frame; z = 0 (standing on the table), x in
        ``BOWL_X_RANGE``, y in ``BOWL_Y_RANGE``.
    bowl_yaw : float
        Heading of the bowl frame's x axis about base z, rad (the bowl is round: it only names the
        angular bins of the coverage map).
    grasp_heading : float
        Heading (base frame, about z, from the bowl's axis) of the rim point the passive arm grasps,
        rad; it must face the passive arm's side (within 90 deg of +y for the left arm, -y for the right).
    q_right, q_left : tuple of 7 float
        Start joint angles of each arm, rad; default the grating world's ``home`` (elbow up, tool down,
        the flange 0.53 m in front of the arm's base: the two tools start 0.6 m apart).
    """

    active: str = "right"
    bowl_position: tuple[float, float, float] = (0.46, 0.0, 0.0)
    bowl_yaw: float = 0.0
    grasp_heading: float = math.pi / 2
    q_right: tuple[float, ...] = (0.0, -0.349066, 0.0, 1.221730, 0.0, -1.570796, 0.0)
    q_left: tuple[float, ...] = (0.0, -0.349066, 0.0, 1.221730, 0.0, -1.570796, 0.0)

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        if self.active not in SIDES:
            raise ScenarioError(f"StirringScenario.active must be one of {SIDES}, got {self.active!r}")
        pos = tuple(float(v) for v in self.bowl_position)
        if len(pos) != 3 or not all(math.isfinite(v) for v in pos):
            raise ScenarioError(f"StirringScenario.bowl_position: expected 3 finite numbers (m), got {pos!r}")
        if abs(pos[2]) > 1e-9:
            raise ScenarioError(f"StirringScenario.bowl_position z={pos[2]} m: the bowl stands on the table (z = 0)")
        for value, (lo, hi), axis in ((pos[0], BOWL_X_RANGE, "x"), (pos[1], BOWL_Y_RANGE, "y")):
            if not lo - 1e-9 <= value <= hi + 1e-9:
                raise ScenarioError(f"StirringScenario.bowl_position {axis}={value:.4g} m is outside [{lo}, {hi}] m")
        set_(self, "bowl_position", pos)
        for name in ("bowl_yaw", "grasp_heading"):
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ScenarioError(f"StirringScenario.{name} must be a finite number (rad), got {v!r}")
            set_(self, name, float(v))
        facing = math.pi / 2 if self.passive == "left" else -math.pi / 2
        off = (self.grasp_heading - facing + math.pi) % (2 * math.pi) - math.pi
        if abs(off) > math.radians(90):
            raise ScenarioError(f"StirringScenario.grasp_heading={self.grasp_heading:.4g} rad is "
                                f"{math.degrees(off):.0f} deg from the {self.passive} arm's side (max 90 deg)")
        set_(self, "q_right", _joints(self.q_right, "q_right"))
        set_(self, "q_left", _joints(self.q_left, "q_left"))

    @property
    def passive(self) -> str:
        """The holding arm."""
        return other_side(self.active)

    def q_init(self, side: str) -> np.ndarray:
        """Start joint angles of ``side``, rad, shape (7,)."""
        return np.array(self.q_right if side == "right" else self.q_left)

    def role(self, side: str) -> str:
        """``"active"`` or ``"passive"``."""
        other_side(side)
        return "active" if side == self.active else "passive"
