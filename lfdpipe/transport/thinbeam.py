"""The thin-beam model of Agravante et al. (eq. 5–9) in closed loop with the vision PD: poles and stability.

Plant (eq. 8): ``X / Z_r = g / (l_t s²)`` along the table, ``Y / Φ = −g / s²`` across it (a rolling solid ball
accelerates 5/7 as much: ``g_eff = (5/7) g``; the signs, and so eq. 10, do not change). With ``Z_r = (K_p,x +
K_d,x s)(X_d − X)`` (derivative on the measurement, eq. 11, the same denominator) the closed loops have the
characteristic polynomials of eq. 9::

    D_x(s) = l_t s² + g K_d,x s + g K_p,x        D_y(s) = s² − g K_d,y s − g K_p,y

:func:`closed_loop_matrix` builds the state-space matrices of both loops; their eigenvalues are the roots.
"""

from __future__ import annotations

import numpy as np

__all__ = ["G", "closed_loop_matrix", "is_stable", "poles"]

G = 9.81


def closed_loop_matrix(kp_x: float, kd_x: float, kp_y: float, kd_y: float, table_length_m: float,
                       g: float = G) -> np.ndarray:
    """State matrix (4, 4) of the two closed loops, state ``(x, ẋ, y, ẏ)`` (errors from the goal).

    ``ẍ = (g / l_t) z_r``, ``z_r = −K_p,x x − K_d,x ẋ``; ``ÿ = −g φ_x``, ``φ_x = −K_p,y y − K_d,y ẏ``.
    """
    a = np.zeros((4, 4))
    a[0, 1] = a[2, 3] = 1.0
    a[1, 0], a[1, 1] = -g * kp_x / table_length_m, -g * kd_x / table_length_m
    a[3, 2], a[3, 3] = g * kp_y, g * kd_y
    return a


def poles(kp_x: float, kd_x: float, kp_y: float, kd_y: float, table_length_m: float, g: float = G) -> np.ndarray:
    """Eigenvalues of :func:`closed_loop_matrix`: the roots of D_x and D_y of eq. 9, shape (4,), complex."""
    return np.linalg.eigvals(closed_loop_matrix(kp_x, kd_x, kp_y, kd_y, table_length_m, g))


def is_stable(kp_x: float, kd_x: float, kp_y: float, kd_y: float, table_length_m: float, g: float = G) -> bool:
    """All closed-loop poles strictly in the left half-plane (asymptotic stability)."""
    return bool(np.all(poles(kp_x, kd_x, kp_y, kd_y, table_length_m, g).real < 0))
