<!--
  An Allegro-like four-finger torque-controlled hand, palm fixed and facing down (lfdpipe, the
  object-level impedance world of Li, Yin, Tahara & Billard, ICRA 2014). Mesh-free: capsules, boxes
  and sphere pads. Units: metres, kilograms, seconds, radians, N*m. Not the Allegro hand: its joint
  set, link lengths, joint ranges and torque scale, laid out for a palm-down three-finger tripod.

  World frame = hand frame: origin at the centre of the palm, z up (the palm's back), the fingers
  hang down (-z); the palm is a disc of radius 0.095 m, 0.02 m thick (underside at z = -0.01).

  Fingers (base of each on the palm's underside, on a circle of radius PALM_RADIUS = 0.08 m):
    thumb   0 deg   (base at (+0.08, 0, -0.01))
    index   120 deg
    middle  240 deg
    ring    180 deg (the fourth finger, parked: the experiments use thumb, index and middle)
  Each finger's base frame: z down along the straight finger, x radially inward (towards the palm
  axis), y = z cross x.

  Kinematics of every finger (frames of the bodies below, joints at their body origin):
    j0  abduction about the base x axis (radial): moves the tip sideways (tangentially)
    base -> j1      0.0164 m  (knuckle)
    j1  -> j2       0.0540 m  (proximal link)
    j2  -> j3       0.0384 m  (middle link)
    j3  -> pad      0.0300 m  (distal link, to the centre of the pad sphere)
    j1, j2, j3  flexion about the link's +y: positive angles curl the tip inwards (+x)
  Straight finger: pad centre 0.1388 m below the base (z = -0.1488 in the world).

  Joint limits, rad (the Allegro hand's):
    j0  -0.47 .. 0.47     j1  -0.196 .. 1.61     j2  -0.174 .. 1.709     j3  -0.227 .. 1.618
  Torque limits: 0.7 N*m on every joint (motor ctrlrange; the controllers clip to it too).
  Joint damping 0.01 N*m*s/rad, armature 2e-4 kg*m^2 (reflected rotor inertia), no friction loss.
  Masses, kg: knuckle 0.02, proximal 0.03, middle 0.02, distal 0.015 (0.085 per finger + pad).

  Fingertip pads (the SynTouch sensors): spheres of radius PAD_RADIUS = 0.012 m, mass 0.005 kg,
  site <finger>_tip at their centre. Contact: condim 4 (sliding friction 1.0 in an elliptic cone set
  in the world's option, plus torsional friction 0.002 m: a soft fingertip's contact patch of a few
  mm resists twisting; 0.01 m kept the fingers from turning the bulb, whose abduction spins the pads
  about the contact normal; rolling friction is off: it stiffened the grasp beyond the controller's
  K, see docs/hand-world.md), priority 1 (the pad's parameters win), solref 0.01 1, solimp 0.9 0.95 0.001
  0.5 2 (MuJoCo's default impedance, 10 ms time constant). The contact point and the contact force
  of a pad are read from MuJoCo's contacts (lfdpipe.sim.hand.scene.read_fingertips).

  Collision bits (contype / conaffinity): pads 2 / 1; every other hand geom 0 / 0 (only the pads
  touch anything); objects 1 / 2 (objects touch the pads, not each other nor the other links).
-->
<mujoco model="lfd_hand">
  <compiler angle="radian" autolimits="true"/>

  <default>
    <default class="finger">
      <joint type="hinge" damping="0.01" armature="0.0002" limited="true"/>
      <geom contype="0" conaffinity="0" group="0" rgba="0.2 0.2 0.22 1"/>
      <site group="4" size="0.003" rgba="1 0 0 1"/>
      <default class="j_abd">
        <joint axis="1 0 0" range="-0.47 0.47"/>
      </default>
      <default class="j_flex1">
        <joint axis="0 1 0" range="-0.196 1.61"/>
      </default>
      <default class="j_flex2">
        <joint axis="0 1 0" range="-0.174 1.709"/>
      </default>
      <default class="j_flex3">
        <joint axis="0 1 0" range="-0.227 1.618"/>
      </default>
      <default class="pad">
        <geom type="sphere" size="0.012" mass="0.005" contype="2" conaffinity="1" condim="4"
              priority="1" friction="1.0 0.002 0.0001" solref="0.01 1" solimp="0.9 0.95 0.001 0.5 2"
              rgba="0.9 0.8 0.6 1"/>
      </default>
    </default>
    <default class="finger_motor">
      <motor ctrlrange="-0.7 0.7" ctrllimited="true" gear="1"/>
    </default>
  </default>

  <worldbody>
    <light name="top" pos="0 0 0.8" dir="0 0 -1" diffuse="0.7 0.7 0.7"/>
    <camera name="side" pos="0.45 -0.45 -0.05" xyaxes="0.707 0.707 0 -0.1 0.1 0.99"/>
    <body name="palm" pos="0 0 0">
      <geom name="palm" type="cylinder" size="0.095 0.01" mass="0.4" contype="0" conaffinity="0"
            rgba="0.25 0.25 0.28 1"/>
      <site name="palm_frame" size="0.005" group="4"/>
      <!-- thumb: base at 0 deg on the palm circle -->
      <body name="thumb_base" pos="0.08 0 -0.01" xyaxes="-1 0 0 0 1 0" childclass="finger">
        <joint name="thumb_j0" class="j_abd"/>
        <geom name="thumb_knuckle" type="box" size="0.012 0.012 0.0082" pos="0 0 0.0082" mass="0.02"/>
        <body name="thumb_prox" pos="0 0 0.0164">
          <joint name="thumb_j1" class="j_flex1"/>
          <geom name="thumb_prox" type="capsule" fromto="0 0 0 0 0 0.054" size="0.0095" mass="0.03"/>
          <body name="thumb_mid" pos="0 0 0.054">
            <joint name="thumb_j2" class="j_flex2"/>
            <geom name="thumb_mid" type="capsule" fromto="0 0 0 0 0 0.0384" size="0.0095" mass="0.02"/>
            <body name="thumb_dist" pos="0 0 0.0384">
              <joint name="thumb_j3" class="j_flex3"/>
              <geom name="thumb_dist" type="capsule" fromto="0 0 0 0 0 0.030" size="0.0095" mass="0.015"/>
              <geom name="thumb_pad" class="pad" pos="0 0 0.030"/>
              <site name="thumb_tip" pos="0 0 0.030"/>
            </body>
          </body>
        </body>
      </body>
      <!-- index: base at 120 deg on the palm circle -->
      <body name="index_base" pos="-0.04 0.069282 -0.01" xyaxes="0.5 -0.866025 0 -0.866025 -0.5 0" childclass="finger">
        <joint name="index_j0" class="j_abd"/>
        <geom name="index_knuckle" type="box" size="0.012 0.012 0.0082" pos="0 0 0.0082" mass="0.02"/>
        <body name="index_prox" pos="0 0 0.0164">
          <joint name="index_j1" class="j_flex1"/>
          <geom name="index_prox" type="capsule" fromto="0 0 0 0 0 0.054" size="0.0095" mass="0.03"/>
          <body name="index_mid" pos="0 0 0.054">
            <joint name="index_j2" class="j_flex2"/>
            <geom name="index_mid" type="capsule" fromto="0 0 0 0 0 0.0384" size="0.0095" mass="0.02"/>
            <body name="index_dist" pos="0 0 0.0384">
              <joint name="index_j3" class="j_flex3"/>
              <geom name="index_dist" type="capsule" fromto="0 0 0 0 0 0.030" size="0.0095" mass="0.015"/>
              <geom name="index_pad" class="pad" pos="0 0 0.030"/>
              <site name="index_tip" pos="0 0 0.030"/>
            </body>
          </body>
        </body>
      </body>
      <!-- middle: base at 240 deg on the palm circle -->
      <body name="middle_base" pos="-0.04 -0.069282 -0.01" xyaxes="0.5 0.866025 0 0.866025 -0.5 0" childclass="finger">
        <joint name="middle_j0" class="j_abd"/>
        <geom name="middle_knuckle" type="box" size="0.012 0.012 0.0082" pos="0 0 0.0082" mass="0.02"/>
        <body name="middle_prox" pos="0 0 0.0164">
          <joint name="middle_j1" class="j_flex1"/>
          <geom name="middle_prox" type="capsule" fromto="0 0 0 0 0 0.054" size="0.0095" mass="0.03"/>
          <body name="middle_mid" pos="0 0 0.054">
            <joint name="middle_j2" class="j_flex2"/>
            <geom name="middle_mid" type="capsule" fromto="0 0 0 0 0 0.0384" size="0.0095" mass="0.02"/>
            <body name="middle_dist" pos="0 0 0.0384">
              <joint name="middle_j3" class="j_flex3"/>
              <geom name="middle_dist" type="capsule" fromto="0 0 0 0 0 0.030" size="0.0095" mass="0.015"/>
              <geom name="middle_pad" class="pad" pos="0 0 0.030"/>
              <site name="middle_tip" pos="0 0 0.030"/>
            </body>
          </body>
        </body>
      </body>
      <!-- ring: base at 180 deg on the palm circle (parked by the controllers: not used in the experiments) -->
      <body name="ring_base" pos="-0.08 0 -0.01" xyaxes="1 0 0 0 -1 0" childclass="finger">
        <joint name="ring_j0" class="j_abd"/>
        <geom name="ring_knuckle" type="box" size="0.012 0.012 0.0082" pos="0 0 0.0082" mass="0.02"/>
        <body name="ring_prox" pos="0 0 0.0164">
          <joint name="ring_j1" class="j_flex1"/>
          <geom name="ring_prox" type="capsule" fromto="0 0 0 0 0 0.054" size="0.0095" mass="0.03"/>
          <body name="ring_mid" pos="0 0 0.054">
            <joint name="ring_j2" class="j_flex2"/>
            <geom name="ring_mid" type="capsule" fromto="0 0 0 0 0 0.0384" size="0.0095" mass="0.02"/>
            <body name="ring_dist" pos="0 0 0.0384">
              <joint name="ring_j3" class="j_flex3"/>
              <geom name="ring_dist" type="capsule" fromto="0 0 0 0 0 0.030" size="0.0095" mass="0.015"/>
              <geom name="ring_pad" class="pad" pos="0 0 0.030"/>
              <site name="ring_tip" pos="0 0 0.030"/>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor name="thumb_a0" joint="thumb_j0" class="finger_motor"/>
    <motor name="thumb_a1" joint="thumb_j1" class="finger_motor"/>
    <motor name="thumb_a2" joint="thumb_j2" class="finger_motor"/>
    <motor name="thumb_a3" joint="thumb_j3" class="finger_motor"/>
    <motor name="index_a0" joint="index_j0" class="finger_motor"/>
    <motor name="index_a1" joint="index_j1" class="finger_motor"/>
    <motor name="index_a2" joint="index_j2" class="finger_motor"/>
    <motor name="index_a3" joint="index_j3" class="finger_motor"/>
    <motor name="middle_a0" joint="middle_j0" class="finger_motor"/>
    <motor name="middle_a1" joint="middle_j1" class="finger_motor"/>
    <motor name="middle_a2" joint="middle_j2" class="finger_motor"/>
    <motor name="middle_a3" joint="middle_j3" class="finger_motor"/>
    <motor name="ring_a0" joint="ring_j0" class="finger_motor"/>
    <motor name="ring_a1" joint="ring_j1" class="finger_motor"/>
    <motor name="ring_a2" joint="ring_j2" class="finger_motor"/>
    <motor name="ring_a3" joint="ring_j3" class="finger_motor"/>
  </actuator>
</mujoco>
