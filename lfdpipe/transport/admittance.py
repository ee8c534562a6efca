"""The admittance controller of eq. 1 (Agravante et al.): a virtual mass-spring-damper per DOF.

Eq. 1 reads ``f = M(Ẍ_d − Ẍ) + B(Ẋ_d − Ẋ) + K(X_d − X)`` with ``f`` the force the robot exerts on the
object. Here ``f_ext = −f`` is what the F/T sensor reports, the wrench the object exerts on the grip, so

    M (Ẍ − Ẍ_d) + B (Ẋ − Ẋ_d) + K (X − X_d) = f_ext,

solved for ``Ẍ`` and integrated (semi-implicit Euler: velocity first, then position with the new velocity);
``X, Ẋ`` are then the position commands of the robot (position-controlled underneath, as the HRP-2's
Stack-of-Tasks). ``M, B, K`` are diagonal, per DOF in the order x, y, z, φ_x, φ_y, φ_z
(:data:`lfdpipe.transport.spec.AXES`). The x, y block is expressed in the walking frame: the frame rotated
by the yaw ``φ_z`` about the vertical, so a forward damping differing from the lateral one turns with the
robot; so are the torques about x and y of ``f_ext``. Orientations are the ZYX Euler angles of the grip, ``R = R_z(φ_z) R_y(φ_y) R_x(φ_x)``; torques about
the walking frame's axes act on ``φ_x, φ_y, φ_z`` directly (small roll and pitch, documented in
``docs/joint-transport.md``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["AdmittanceFrame", "AdmittanceParams", "step_response"]


@dataclass(frozen=True, eq=False)
class AdmittanceParams:
    """Diagonal M, B, K of eq. 1.

    Attributes
    ----------
    mass, damping, stiffness : ndarray, shape (6,)
        kg / kg·m², N·s/m / N·m·s/rad, N/m / N·m/rad, order x, y, z, φ_x, φ_y, φ_z; M, B > 0, K >= 0.
    """

    mass: np.ndarray
    damping: np.ndarray
    stiffness: np.ndarray

    def __post_init__(self) -> None:
        for name, strict in (("mass", True), ("damping", True), ("stiffness", False)):
            v = np.asarray(getattr(self, name), dtype=float)
            if v.shape != (6,) or not np.all(np.isfinite(v)) or not np.all(v > 0 if strict else v >= 0):
                raise ValueError(f"AdmittanceParams.{name}: expected 6 finite values {'> 0' if strict else '>= 0'},"
                                 f" got {getattr(self, name)!r}")
            object.__setattr__(self, name, v)

    @classmethod
    def from_spec(cls, adm) -> AdmittanceParams:
        """From a :class:`lfdpipe.transport.spec.Admittance`."""
        return cls(np.asarray(adm.mass, float), np.asarray(adm.damping, float), np.asarray(adm.stiffness, float))

    def replace(self, **axes: tuple[float, float, float]) -> AdmittanceParams:
        """A copy with DOF ``name=(M, B, K)`` replaced, e.g. ``replace(z=(8, 200, 3000))``."""
        from lfdpipe.transport.spec import AXES

        m, b, k = self.mass.copy(), self.damping.copy(), self.stiffness.copy()
        for name, (mi, bi, ki) in axes.items():
            j = AXES.index(name)
            m[j], b[j], k[j] = mi, bi, ki
        return AdmittanceParams(m, b, k)


def _rot(v: np.ndarray, c: float, s: float, pairs: tuple[int, ...]) -> np.ndarray:
    """``v`` with each pair ``(j, j + 1)`` rotated by ``-yaw`` about z (``c, s = cos, sin yaw``): world → walking."""
    out = np.array(v, dtype=float)
    for j in pairs:
        out[j], out[j + 1] = c * v[j] + s * v[j + 1], -s * v[j] + c * v[j + 1]
    return out


class AdmittanceFrame:
    """The integrated state ``X, Ẋ`` of eq. 1 for one grip (world coordinates, x-y block walking frame).

    Parameters
    ----------
    params : AdmittanceParams
    pose : ndarray, shape (6,)
        Initial ``X`` (m, rad; x, y, z world frame, then ZYX Euler φ_x, φ_y, φ_z); ``Ẋ = 0``.
    """

    def __init__(self, params: AdmittanceParams, pose: np.ndarray):
        self.params = params
        self.x = np.array(pose, dtype=float)
        self.v = np.zeros(6)
        self.a = np.zeros(6)

    def step(self, dt: float, f_ext: np.ndarray, x_d: np.ndarray, v_d: np.ndarray, a_d: np.ndarray) -> np.ndarray:
        """Advance by ``dt`` s under ``f_ext`` (shape (6,), N and N·m, world axes, the wrench the object exerts
        on the grip) towards the reference ``x_d, v_d, a_d`` (shape (6,) each, world coordinates).

        Returns the new ``X`` (a view of the state; copy to keep).
        """
        yaw = float(self.x[5])
        c, s = math.cos(yaw), math.sin(yaw)
        p = self.params
        f = np.asarray(f_ext, dtype=float)
        fw = _rot(f, c, s, (0, 3))  # forces and torques about x, y into the walking frame
        acc_rel = (fw - p.damping * _rot(self.v - v_d, c, s, (0,))
                   - p.stiffness * _rot(self.x - x_d, c, s, (0,))) / p.mass
        self.a = np.asarray(a_d, dtype=float) + _rot(acc_rel, c, -s, (0,))
        self.v = self.v + dt * self.a
        self.x = self.x + dt * self.v
        return self.x


def step_response(mass: float, damping: float, stiffness: float, force: float, t: np.ndarray) -> np.ndarray:
    """Analytic displacement of ``M ẍ + B ẋ + K x = F`` from rest for a constant ``F`` applied at ``t = 0``.

    Parameters
    ----------
    mass, damping, stiffness : float
        M > 0, B > 0, K >= 0 (K = 0: a damped mass, the displacement grows without bound).
    force : float
    t : ndarray
        s, >= 0.

    Returns
    -------
    ndarray, shape of ``t``: m (or rad).
    """
    t = np.asarray(t, dtype=float)
    m, b, k = float(mass), float(damping), float(stiffness)
    if k == 0.0:
        tau = m / b
        return force / b * (t - tau * (1.0 - np.exp(-t / tau)))
    wn = math.sqrt(k / m)
    zeta = b / (2.0 * math.sqrt(k * m))
    xs = force / k
    if math.isclose(zeta, 1.0, rel_tol=1e-9):
        return xs * (1.0 - np.exp(-wn * t) * (1.0 + wn * t))
    if zeta < 1.0:
        wd = wn * math.sqrt(1.0 - zeta * zeta)
        return xs * (1.0 - np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta * wn / wd * np.sin(wd * t)))
    r = wn * math.sqrt(zeta * zeta - 1.0)
    s1, s2 = -zeta * wn + r, -zeta * wn - r
    return xs * (1.0 + (s2 * np.exp(s1 * t) - s1 * np.exp(s2 * t)) / (s1 - s2))
