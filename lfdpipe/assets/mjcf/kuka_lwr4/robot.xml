<!--
  KUKA LWR 4+ (7-DOF, torque controlled) with a vegetable holder, for the
  vegetable-grating experiment of Pais et al. (lfdpipe).

  Mesh-free: every link is one capsule (or cylinder) that is both the visual
  and the collision geom.  Units: metres, kilograms, seconds, radians, N*m.

  Kinematics (frames of the bodies below, all joints at their body origin):
    base (link0) -> A1          0.1020 m  (z)
    A1  -> A2  (shoulder)       0.2085 m  (d1 = 0.1020 + 0.2085 = 0.3105 m)
    A2  -> A3                   0.1915 m
    A3  -> A4  (elbow)          0.2085 m  (d3 = 0.4000 m)
    A4  -> A5                   0.1915 m
    A5  -> A6  (wrist centre)   0.1985 m  (d5 = 0.3900 m)
    A6  -> flange               0.0780 m  (d7 = 0.0780 m)
  Joint axes: A1 +z, A2 -y, A3 +z, A4 +y, A5 +z, A6 -y, A7 +z (sign
  convention of the kuka-isir/rtt_lwr lwr_description URDF, which drives
  real LWR 4+ arms through FRI).  At q = 0 the arm is the straight "candle"
  and the flange is at (0, 0, 1.1785) with its z axis up.

  Masses (kg, total 16.0 = data-sheet weight of the LWR 4+): base 1.4,
  links 1-4 2.7 each, link 5 1.9, link 6 1.75, link 7 0.15; inertia from the
  geom shapes (solid capsules).  The proportions follow the CAD-derived
  masses of the same URDF (2.30/2.30/2.30/2.30/1.60/1.49/0.11 kg, 13.6 kg
  with its 1.21 kg base), scaled to the 16 kg data-sheet weight.
  See docs/grating-world.md for the table and the sources.

  Collision bits (contype / conaffinity), shared with scene.xml:
    1 environment (table, floor)   1 / 0
    2 arm links and tool holder    2 / 8
    4 vegetable                    4 / 9
    8 objects (grater, bowl)       8 / 0
  so: arm-table no, arm-arm no, arm-vegetable no, arm-objects yes,
  vegetable-table yes, vegetable-objects yes.
-->
<mujoco model="kuka_lwr4">
  <compiler angle="radian" autolimits="true"/>

  <default>
    <default class="lwr">
      <joint type="hinge" limited="true"/>
      <geom contype="2" conaffinity="8" condim="3" group="0"
            rgba="0.95 0.45 0.05 1"/>
      <site group="4" rgba="1 0 0 1" size="0.005"/>
      <!-- joint groups: large (A1, A2), middle (A3, A4, A5), wrist (A6, A7) -->
      <default class="j_large">
        <joint damping="0.5" armature="0.1"/>
      </default>
      <default class="j_middle">
        <joint damping="0.3" armature="0.1"/>
      </default>
      <default class="j_wrist">
        <joint damping="0.1" armature="0.05"/>
      </default>
      <default class="link_grey">
        <geom rgba="0.75 0.75 0.78 1"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="link0" childclass="lwr">
      <geom name="link0" class="link_grey" type="cylinder"
            fromto="0 0 0 0 0 0.102" size="0.07" mass="1.4"/>
      <body name="link1" pos="0 0 0.102">
        <joint name="j1" class="j_large" axis="0 0 1" range="-2.967060 2.967060"/>
        <geom name="link1" type="capsule" fromto="0 0 0 0 0 0.2085" size="0.06" mass="2.7"/>
        <body name="link2" pos="0 0 0.2085">
          <joint name="j2" class="j_large" axis="0 -1 0" range="-2.094395 2.094395"/>
          <geom name="link2" class="link_grey" type="capsule" fromto="0 0 0 0 0 0.1915" size="0.06" mass="2.7"/>
          <body name="link3" pos="0 0 0.1915">
            <joint name="j3" class="j_middle" axis="0 0 1" range="-2.967060 2.967060"/>
            <geom name="link3" type="capsule" fromto="0 0 0 0 0 0.2085" size="0.06" mass="2.7"/>
            <body name="link4" pos="0 0 0.2085">
              <joint name="j4" class="j_middle" axis="0 1 0" range="-2.094395 2.094395"/>
              <geom name="link4" class="link_grey" type="capsule" fromto="0 0 0 0 0 0.1915" size="0.055" mass="2.7"/>
              <body name="link5" pos="0 0 0.1915">
                <joint name="j5" class="j_middle" axis="0 0 1" range="-2.967060 2.967060"/>
                <geom name="link5" type="capsule" fromto="0 0 0 0 0 0.1985" size="0.05" mass="1.9"/>
                <body name="link6" pos="0 0 0.1985">
                  <joint name="j6" class="j_wrist" axis="0 -1 0" range="-2.094395 2.094395"/>
                  <geom name="link6" class="link_grey" type="capsule" fromto="0 0 0 0 0 0.05" size="0.045" mass="1.75"/>
                  <body name="link7" pos="0 0 0.078">
                    <joint name="j7" class="j_wrist" axis="0 0 1" range="-2.967060 2.967060"/>
                    <geom name="link7" type="cylinder" fromto="0 0 -0.015 0 0 0" size="0.035" mass="0.15"/>
                    <!-- flange face: z along the tool axis (A7), out of the arm -->
                    <body name="flange">
                      <site name="ee" size="0.01"/>
                      <!-- tool (force/torque sensor + vegetable holder), a child of
                           the flange so that the force/torque sensors on the site
                           ft_sensor read the flange-to-tool interaction wrench -->
                      <body name="tool">
                        <site name="ft_sensor" size="0.008"/>
                        <geom name="tool_holder" class="link_grey" type="cylinder"
                              fromto="0 0 0 0 0 0.05" size="0.03" mass="0.3"/>
                        <!-- vegetable: its back end at the holder end (tool z =
                             0.05 m), its tip along +z.  Length and radius are set
                             per scenario by lfdpipe.sim.scene.build_model; these
                             values are the carrot preset (0.13 m, 0.015 m). -->
                        <body name="vegetable" pos="0 0 0.05">
                          <geom name="vegetable" type="capsule" pos="0 0 0.065"
                                size="0.015 0.05" density="1000"
                                contype="4" conaffinity="9" priority="0"
                                rgba="0.93 0.49 0.13 1"/>
                          <site name="vegetable_tip" pos="0 0 0.13" size="0.004"/>
                        </body>
                      </body>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <!-- torque control: ctrl is the joint torque in N*m, ctrlrange = LWR 4+ limits -->
  <actuator>
    <motor name="a1" joint="j1" ctrlrange="-176 176"/>
    <motor name="a2" joint="j2" ctrlrange="-176 176"/>
    <motor name="a3" joint="j3" ctrlrange="-100 100"/>
    <motor name="a4" joint="j4" ctrlrange="-100 100"/>
    <motor name="a5" joint="j5" ctrlrange="-100 100"/>
    <motor name="a6" joint="j6" ctrlrange="-38 38"/>
    <motor name="a7" joint="j7" ctrlrange="-38 38"/>
  </actuator>

  <sensor>
    <!-- wrench of the tool (holder + vegetable) on the flange, in the ft_sensor
         site frame; force points from the tool towards the flange -->
    <force name="wrist_force" site="ft_sensor"/>
    <torque name="wrist_torque" site="ft_sensor"/>
  </sensor>

  <keyframe>
    <!-- elbow up, tool pointing straight down over the table:
         q = (0, -20, 0, 70, 0, -90, 0) degrees; flange at (0.5268, 0, 0.6084) m -->
    <key name="home" qpos="0 -0.349066 0 1.221730 0 -1.570796 0"/>
  </keyframe>
</mujoco>
