"""The virtual object frame of three fingertip contacts (Li et al., eq. 7–8): pure numpy, no simulator.

Shared by the controller (:mod:`lfdpipe.sim.hand.controller`) and the learning
(:mod:`lfdpipe.hand.grasp.learn`), so that learning from recorded contacts does not need MuJoCo.
"""

from __future__ import annotations

import numpy as np

__all__ = ["virtual_frame"]


def virtual_frame(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The virtual object frame of three contact points (eq. 7–8, with the paper's typo fixed).

    Parameters
    ----------
    points : array_like, shape (3, 3)
        Contact points ``p1, p2, p3`` (thumb, index, middle), any common frame, m.

    Returns
    -------
    origin : ndarray, shape (3,)
        ``p_o``, the centroid, same frame, m.
    rotation : ndarray, shape (3, 3)
        ``R_o = [r_x r_y r_z]`` (columns), ``r_x`` along ``p3 - p1``, ``r_z`` normal to the plane of
        the points, on the side of ``(p2 - p1) x (p3 - p1)``.

    Raises
    ------
    ValueError
        If the points are (nearly) collinear or coincident (no frame is defined).
    """
    p = np.asarray(points, dtype=float).reshape(3, 3)
    origin = p.mean(axis=0)
    d31 = p[2] - p[0]
    n31 = np.linalg.norm(d31)
    if n31 < 1e-9:
        raise ValueError("virtual_frame: p1 and p3 coincide")
    rx = d31 / n31
    z = np.cross(p[1] - p[0], rx)
    nz = np.linalg.norm(z)
    if nz < 1e-9 * max(1.0, n31):
        raise ValueError("virtual_frame: the three contact points are collinear")
    rz = z / nz
    ry = np.cross(rz, rx)
    return origin, np.column_stack([rx, ry, rz])
