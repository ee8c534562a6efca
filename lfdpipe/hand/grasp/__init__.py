"""Robust grasping (issue 16 a; Li et al. eq. 9–10): the perturbation demonstrator, the relative stiffness and
workspace model, the ``lfdpipe.grasp/1`` spec and its evaluation (docs/object-impedance.md)."""
