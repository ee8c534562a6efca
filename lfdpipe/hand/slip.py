"""Slip detection from the fingertip friction cone (Li et al., ICRA 2014, V-C).

A fingertip slips when its contact force leaves the friction cone, ``sqrt(f_cx² + f_cy²) > μ f_cz``
(tangential over normal force; the paper sets μ = 0.9 by hand). :func:`slipping` is that test per sample
and fingertip; :class:`SlipDetector` is Algorithm 1's ``DetectSlip()``: the test on the live stream,
debounced (a slip is declared when one fingertip is outside the cone for ``hold`` consecutive samples;
the paper does not say how it filtered its Fig. 14 signal; one sample of a contact solver's force is
noisy enough to cross once, so the default asks for 3 samples, 12.5 ms at 240 Hz).

Units: N. Shapes: ``(..., k)`` for ``k`` fingertips; forces in any common frame.
"""

from __future__ import annotations

import numpy as np

__all__ = ["PAPER_MU", "SlipDetector", "friction_ratio", "slipping"]

#: The paper's friction coefficient for the slip test.
PAPER_MU: float = 0.9


def friction_ratio(tangential: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """``|f_t| / f_n`` per fingertip; NaN where the normal force is not positive (no contact).

    Parameters
    ----------
    tangential : ndarray, shape (..., k, 3) or (..., k)
        Tangential contact force vectors, N, or their magnitudes.
    normal : ndarray, shape (..., k)
        Normal force (pressing > 0), N.
    """
    t = np.asarray(tangential, dtype=float)
    n = np.asarray(normal, dtype=float)
    mag = np.linalg.norm(t, axis=-1) if t.ndim == n.ndim + 1 else np.abs(t)
    with np.errstate(divide="ignore", invalid="ignore"):
        r = mag / n
    return np.where(n > 0, r, np.nan)


def slipping(tangential: np.ndarray, normal: np.ndarray, mu: float = PAPER_MU) -> np.ndarray:
    """Bool per fingertip: the force is outside the friction cone, ``|f_t| > μ f_n`` (with ``f_n > 0``).

    A fingertip without contact (``f_n <= 0``) does not slip.
    """
    if not mu > 0:
        raise ValueError(f"slipping: mu must be > 0, got {mu}")
    r = friction_ratio(tangential, normal)
    return np.nan_to_num(r, nan=0.0) > mu


class SlipDetector:
    """Algorithm 1's ``DetectSlip()`` on a stream of fingertip forces.

    Parameters
    ----------
    mu : float
        Friction coefficient of the test (the paper: 0.9).
    hold : int
        Consecutive samples one fingertip must be outside the cone, >= 1.

    Attributes
    ----------
    slipped : bool
        A slip has been declared since the last :meth:`reset`.
    finger : int
        The fingertip that slipped first (-1 before).
    count : ndarray of int, shape (k,)
        The current run of outside-the-cone samples per fingertip.
    """

    def __init__(self, mu: float = PAPER_MU, hold: int = 3):
        if hold < 1:
            raise ValueError(f"SlipDetector: hold must be >= 1, got {hold}")
        self.mu = float(mu)
        self.hold = int(hold)
        self.count: np.ndarray | None = None
        self.slipped = False
        self.finger = -1

    def reset(self) -> None:
        """Forget the history (a new grasp)."""
        self.count = None
        self.slipped = False
        self.finger = -1

    def update(self, tangential: np.ndarray, normal: np.ndarray) -> bool:
        """Take one sample (``(k, 3)`` or ``(k,)`` tangential, ``(k,)`` normal, N); True once a slip is declared."""
        out = slipping(tangential, normal, self.mu)
        if self.count is None:
            self.count = np.zeros(out.shape, dtype=int)
        self.count = np.where(out, self.count + 1, 0)
        if not self.slipped and (self.count >= self.hold).any():
            self.slipped = True
            self.finger = int(np.argmax(self.count >= self.hold))
        return self.slipped
