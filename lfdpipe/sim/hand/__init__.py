"""The hand world (Li, Yin, Tahara & Billard, ICRA 2014): object-level impedance with a three-finger grasp.

An Allegro-like four-finger torque-controlled hand, palm fixed and facing down
(``lfdpipe/assets/mjcf/hand/hand.xml``), holds one object between the thumb, index and middle pads;
the ring finger is parked. docs/hand-world.md has the numbers and what was measured.

Modules
-------
objects
    The objects as ``MjSpec`` pieces (wine glass, cup, screwdriver for side and top grasps, bulb in a
    socket with its resisting-torque profile) and their tripod grasps.
scene
    :func:`~lfdpipe.sim.hand.scene.build_hand_model`, :class:`~lfdpipe.sim.hand.scene.HandIndex`, the
    fingertip contact reading (:func:`~lfdpipe.sim.hand.scene.read_fingertips`) and the grasp IK.
controller
    The object-level impedance controller (eq. 1–8): :func:`~lfdpipe.sim.hand.controller.virtual_frame`,
    :class:`~lfdpipe.sim.hand.controller.ObjectImpedanceController`,
    :func:`~lfdpipe.sim.hand.controller.grasp_gains`.
world
    :class:`~lfdpipe.sim.hand.world.HandWorld` (stepping with a controller callback, MuJoCo warnings
    raise, closing the grasp) and its 240 Hz :class:`~lfdpipe.sim.hand.world.HandTrace`.
"""
