"""The joint-transport scene: a table carried at its two ends, a ball rolling freely on it (MJCF built here).

Documented values (:class:`TableSpec`, :class:`BallSpec`; ``docs/joint-transport.md``):

- Table: a rigid box 1.2 m (x, between the carriers) × 0.6 m (y) × 0.02 m, 6 kg, top at 0.8 m. Its body frame
  is the **table frame** ``t``: origin at the centre of the top surface, x from the rear end (the robot's in
  the evaluation) towards the front end (the partner's), z up. The grip sites ``rear_grip`` and
  ``front_grip`` are at the centres of the two end faces (x = ∓0.6 m, z = −0.01 m), axes of the table frame.
- Ball: a tennis ball, radius 33 mm, 57 g, MuJoCo contact with ``condim = 6`` (sliding, torsional and rolling
  friction) and friction ``(0.8, 0.005, 5e-4 m)``: the rolling coefficient 5e-4 m is a rolling resistance
  C_rr ≈ 0.015 times the radius (a felt ball on wood), so the ball starts rolling on slopes above ≈ 0.9°
  and rolls 5/7 as fast as the thin-beam model's sliding mass (eq. 5–6).
- No rim: the ball falls off the table when its centre leaves the top's footprint.
- The table is held only through the carriers' coupling wrenches (applied at the grip sites by the world,
  :mod:`lfdpipe.sim.transport.world`): there is no joint or equality constraint to a carrier.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["BallSpec", "TableSpec", "build_xml"]


@dataclass(frozen=True)
class TableSpec:
    """The carried table. Lengths m, mass kg."""

    length_m: float = 1.2
    width_m: float = 0.6
    thickness_m: float = 0.02
    mass_kg: float = 6.0
    height_m: float = 0.8

    def __post_init__(self) -> None:
        for name in ("length_m", "width_m", "thickness_m", "mass_kg", "height_m"):
            if not getattr(self, name) > 0:
                raise ValueError(f"TableSpec.{name}: expected > 0, got {getattr(self, name)!r}")


@dataclass(frozen=True)
class BallSpec:
    """The ball: radius m, mass kg, MuJoCo friction (sliding –, torsional m, rolling m)."""

    radius_m: float = 0.033
    mass_kg: float = 0.057
    sliding: float = 0.8
    torsional_m: float = 0.005
    rolling_m: float = 5e-4

    def __post_init__(self) -> None:
        for name in ("radius_m", "mass_kg", "sliding"):
            if not getattr(self, name) > 0:
                raise ValueError(f"BallSpec.{name}: expected > 0, got {getattr(self, name)!r}")
        for name in ("torsional_m", "rolling_m"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"BallSpec.{name}: expected >= 0, got {getattr(self, name)!r}")


def build_xml(table: TableSpec, ball: BallSpec, ball_xy: tuple[float, float], timestep_s: float) -> str:
    """MJCF of the scene with the ball resting at ``ball_xy`` (m, table frame) on the level table."""
    lx, ly, lz = table.length_m / 2, table.width_m / 2, table.thickness_m / 2
    h, r = table.height_m, ball.radius_m
    return f"""<mujoco model="transport">
  <option timestep="{timestep_s!r}" integrator="implicitfast" gravity="0 0 -9.81" cone="elliptic"/>
  <worldbody>
    <geom name="floor" type="plane" size="30 30 0.1" rgba="0.8 0.8 0.8 1"/>
    <body name="table" pos="0 0 {h!r}">
      <freejoint name="table"/>
      <geom name="top" type="box" size="{lx!r} {ly!r} {lz!r}" pos="0 0 {-lz!r}" mass="{table.mass_kg!r}"
            rgba="0.95 0.95 0.92 1"/>
      <site name="table_frame" pos="0 0 0" size="0.01"/>
      <site name="rear_grip" pos="{-lx!r} 0 {-lz!r}" size="0.01"/>
      <site name="front_grip" pos="{lx!r} 0 {-lz!r}" size="0.01"/>
    </body>
    <body name="ball" pos="{ball_xy[0]!r} {ball_xy[1]!r} {h + r!r}">
      <freejoint name="ball"/>
      <geom name="ball" type="sphere" size="{r!r}" mass="{ball.mass_kg!r}" condim="6" priority="1"
            friction="{ball.sliding!r} {ball.torsional_m!r} {ball.rolling_m!r}" rgba="0.9 0.9 0.1 1"/>
    </body>
  </worldbody>
</mujoco>
"""
