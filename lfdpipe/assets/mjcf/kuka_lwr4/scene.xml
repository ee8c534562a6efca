<!--
  World of the vegetable-grating experiment (Pais et al., section IV):
  KUKA LWR 4+ holding a vegetable, a table, an inclined grater and a bowl.

  Frames (all in the world frame = robot base frame: origin at the base of
  link0 on the table top, z up, x forward over the table):
    grater_frame  origin at the centre of the blade region, on its surface;
                  z along the surface normal, out of the surface; x along the
                  cutting direction (down the inclined board); y = z cross x.
    bowl_frame    origin at the centre of the bowl's rim, z up.
  The grater and the bowl are mocap bodies: their poses are set per scenario
  (lfdpipe.sim.scene) through data.mocap_pos / data.mocap_quat, so they can
  move at run time without recompiling.  Their geoms never move relative to
  their body, which keeps the compiled bounding volumes valid.

  The pose below is the default Scenario: grater blade centre at
  (0.62, 0, 0.12) m, yaw pi (cutting direction towards the robot),
  inclination 45 deg; bowl rim centre at (0.40, -0.35, 0.07) m.

  Contact parameters: see docs/grating-world.md.  The grater geoms carry
  "recipe A" of shared/dependency-notes.md (elliptic cone, condim 3,
  solref 0.02 1, solimp 0.05 0.5 0.01 0.5 2); every object geom has
  priority 1 so that its own parameters (not a mix with the vegetable's)
  define each contact with the vegetable.
-->
<mujoco model="kuka_lwr4_grating">
  <include file="robot.xml"/>

  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.001" integrator="implicitfast" cone="elliptic"/>

  <statistic center="0.4 0 0.3" extent="1.2"/>
  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
    <global azimuth="150" elevation="-25" offwidth="1280" offheight="960"/>
  </visual>

  <default>
    <default class="env">
      <geom contype="1" conaffinity="0" condim="3" priority="1" friction="0.6 0.005 0.0001"/>
    </default>
    <default class="decor">
      <geom contype="0" conaffinity="0" group="2" rgba="0.35 0.25 0.15 1"/>
    </default>
    <!-- recipe A (dependency notes: contact held on 100 % of blade steps) -->
    <default class="grater">
      <geom type="box" contype="8" conaffinity="0" condim="3" priority="1"
            friction="0.4 0.005 0.0001" solref="0.02 1" solimp="0.05 0.5 0.01 0.5 2"
            rgba="0.2 0.5 0.8 1"/>
      <default class="grater_blade">
        <geom friction="0.5 0.005 0.0001" rgba="0.8 0.8 0.85 1"/>
      </default>
    </default>
    <default class="bowl">
      <geom type="box" size="0.003 0.024115 0.035" contype="8" conaffinity="0" condim="3"
            priority="1" friction="0.5 0.005 0.0001" rgba="0.9 0.9 0.7 1"/>
    </default>
    <default class="frame_site">
      <site type="sphere" size="0.006" group="4" rgba="0 1 0 1"/>
    </default>
  </default>

  <worldbody>
    <light name="top" pos="0.4 0 2.0" dir="0 0 -1" diffuse="0.6 0.6 0.6"/>
    <camera name="overview" pos="1.6 -1.1 1.0" xyaxes="0.57 0.82 0 -0.35 0.24 0.9"/>

    <geom name="floor" class="env" type="plane" pos="0 0 -0.75" size="2 2 0.05"
          rgba="0.5 0.5 0.5 1"/>
    <!-- table top at z = 0 (the robot base stands on it), x in [-0.25, 1.05] m,
         y in [-0.6, 0.6] m -->
    <geom name="table" class="env" type="box" pos="0.4 0 -0.02" size="0.65 0.6 0.02"
          rgba="0.6 0.45 0.3 1"/>
    <geom name="table_leg_0" class="decor" type="cylinder" fromto="-0.2 -0.55 -0.04 -0.2 -0.55 -0.75" size="0.03"/>
    <geom name="table_leg_1" class="decor" type="cylinder" fromto="-0.2 0.55 -0.04 -0.2 0.55 -0.75" size="0.03"/>
    <geom name="table_leg_2" class="decor" type="cylinder" fromto="1.0 -0.55 -0.04 1.0 -0.55 -0.75" size="0.03"/>
    <geom name="table_leg_3" class="decor" type="cylinder" fromto="1.0 0.55 -0.04 1.0 0.55 -0.75" size="0.03"/>

    <!-- grater: body frame = grater_frame.  Along x (cutting direction):
         upper board with handle x in [-0.16, -0.07], blade region
         x in [-0.07, 0.07], lower board x in [0.07, 0.10]; width 0.10 m
         (y), thickness 0.006 m; the three top faces are coplanar at z = 0
         and do not overlap, so a contact on the blade region involves only
         the grater_blade geom. -->
    <body name="grater" mocap="true" pos="0.62 0 0.12" quat="0 -0.382683 0 0.92388">
      <site name="grater_frame" class="frame_site"/>
      <geom name="grater_board" class="grater" pos="-0.115 0 -0.003" size="0.045 0.05 0.003"/>
      <geom name="grater_blade" class="grater_blade" pos="0 0 -0.003" size="0.07 0.05 0.003"/>
      <geom name="grater_board_lower" class="grater" pos="0.085 0 -0.003" size="0.015 0.05 0.003"/>
    </body>

    <!-- bowl: body frame = bowl_frame (rim centre, z up); outer radius
         0.09 m, depth 0.07 m, 12 wall segments and a bottom disk. -->
    <body name="bowl" mocap="true" pos="0.40 -0.35 0.07">
      <site name="bowl_frame" class="frame_site"/>
      <geom name="bowl_bottom" class="bowl" type="cylinder" pos="0 0 -0.067" size="0.09 0.003"/>
      <geom name="bowl_wall_0" class="bowl" pos="0.087000 0.000000 -0.035" euler="0 0 0.000000"/>
      <geom name="bowl_wall_1" class="bowl" pos="0.075344 0.043500 -0.035" euler="0 0 0.523599"/>
      <geom name="bowl_wall_2" class="bowl" pos="0.043500 0.075344 -0.035" euler="0 0 1.047198"/>
      <geom name="bowl_wall_3" class="bowl" pos="0.000000 0.087000 -0.035" euler="0 0 1.570796"/>
      <geom name="bowl_wall_4" class="bowl" pos="-0.043500 0.075344 -0.035" euler="0 0 2.094395"/>
      <geom name="bowl_wall_5" class="bowl" pos="-0.075344 0.043500 -0.035" euler="0 0 2.617994"/>
      <geom name="bowl_wall_6" class="bowl" pos="-0.087000 0.000000 -0.035" euler="0 0 3.141593"/>
      <geom name="bowl_wall_7" class="bowl" pos="-0.075344 -0.043500 -0.035" euler="0 0 3.665191"/>
      <geom name="bowl_wall_8" class="bowl" pos="-0.043500 -0.075344 -0.035" euler="0 0 4.188790"/>
      <geom name="bowl_wall_9" class="bowl" pos="0.000000 -0.087000 -0.035" euler="0 0 4.712389"/>
      <geom name="bowl_wall_10" class="bowl" pos="0.043500 -0.075344 -0.035" euler="0 0 5.235988"/>
      <geom name="bowl_wall_11" class="bowl" pos="0.075344 -0.043500 -0.035" euler="0 0 5.759587"/>
    </body>
  </worldbody>
</mujoco>
