"""MuJoCo simulation of the vegetable-grating experiment.

The only subpackage that imports ``mujoco``; import it lazily from CLI commands
so that ``lfdpipe --help`` stays fast.

Modules
-------
scene
    :class:`~lfdpipe.sim.scene.Scenario`, :func:`~lfdpipe.sim.scene.build_model`,
    :func:`~lfdpipe.sim.scene.make_data` and the scene constants.
kinematics
    :func:`~lfdpipe.sim.kinematics.site_pose`,
    :func:`~lfdpipe.sim.kinematics.site_jacobian`,
    :func:`~lfdpipe.sim.kinematics.solve_ik`.
process, world, controller
    The grating process model, the stepping loop with a controller callback, and the hybrid
    impedance controller (eq. 7 per axis) that the teacher uses.
teacher, variability, demos
    The demonstrator, the seeded draw of setups, and ``lfdpipe simulate demos``.
trace, record, render
    The ground truth of a run, its recording as ROS 2 MCAP, and pictures and videos.
stirring
    The two-arm stirring world (Pais & Billard, HRI'14): its own scene, process model, teacher,
    setups and recordings, on the pieces above (docs/stirring-world.md).
hand
    The hand world (Li, Yin, Tahara & Billard, ICRA'14): an Allegro-like four-finger hand with a fixed
    palm, the glass, cup, screwdriver and bulb, the object-level impedance controller and its stepping
    loop (docs/hand-world.md).
"""

from lfdpipe.sim.kinematics import IKResult, site_jacobian, site_pose, solve_ik
from lfdpipe.sim.scene import (
    Scenario,
    ScenarioError,
    build_model,
    contact_normal_force,
    make_data,
    place_objects,
    set_mocap_pose,
    warning_counts,
)

__all__ = [
    "IKResult",
    "Scenario",
    "ScenarioError",
    "build_model",
    "contact_normal_force",
    "make_data",
    "place_objects",
    "set_mocap_pose",
    "site_jacobian",
    "site_pose",
    "solve_ik",
    "warning_counts",
]
