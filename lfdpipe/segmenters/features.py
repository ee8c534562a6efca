"""The series a segmenter sees: per demonstration, chosen features on its own clock, resampled.

Segmenters other than the variance criterion work on each demonstration's own clock (no
alignment needed). ``[segment] features`` chooses what they see, each a 3-column block:

- ``position`` : end-effector position, m, base frame;
- ``orientation`` : end-effector orientation as a rotation vector relative to the demo's
  first orientation, rad, base frame (continuous while the tool stays within π of its first
  orientation, where the rotation vector wraps; a quaternion's four correlated columns would
  weigh orientation twice);
- ``velocity`` : end-effector linear velocity, m/s, base frame (central differences);
- ``force`` : end-effector force, N, base frame (zeros when the recording has none);
- ``body_velocity`` : linear and angular velocity in the moving end-effector frame (6 columns,
  m/s and rad/s): invariant to where and how the task is placed in the world.

Every block is resampled to ``rate_hz`` by linear interpolation on the demo's own clock
(the BP-HMM's cost is linear in the number of samples; 10 Hz keeps a 20 s demo at 200 samples
while the phases of a manipulation task last seconds). The segmenters standardise the columns
themselves.
"""

from __future__ import annotations

import numpy as np

from lfdpipe.records import Demo

FEATURES = ("position", "orientation", "velocity", "force", "body_velocity")


def resample_times(demo: Demo, rate_hz: float) -> np.ndarray:
    """Sample times, s on the demo's own clock, at ``rate_hz`` from 0 to the demo's last sample."""
    duration = float(demo.t[-1] - demo.t[0])
    n = max(int(np.floor(duration * rate_hz + 1e-9)) + 1, 2)
    return np.minimum(demo.t[0] + np.arange(n) / rate_hz, demo.t[-1])


def _interp(t_new: np.ndarray, t: np.ndarray, values: np.ndarray) -> np.ndarray:
    return np.column_stack([np.interp(t_new, t, values[:, j]) for j in range(values.shape[1])])


def feature_block(demo: Demo, name: str) -> np.ndarray:
    """One feature block on the demo's own samples: shape (n, 3), or (n, 6) for ``body_velocity``."""
    from lfdpipe.rotations import rotation_from_wxyz

    if name == "position":
        return demo.ee_pos
    if name == "velocity":
        return np.gradient(demo.ee_pos, demo.t, axis=0)
    if name == "force":
        return demo.ee_force if demo.ee_force is not None else np.zeros_like(demo.ee_pos)
    rot = rotation_from_wxyz(demo.ee_quat)
    if name == "orientation":
        return (rot[0].inv() * rot).as_rotvec()
    if name == "body_velocity":
        v_base = np.gradient(demo.ee_pos, demo.t, axis=0)
        # angular velocity from the relative rotation between neighbours, in the body frame
        rel = rot[:-1].inv() * rot[1:]
        dt = np.diff(demo.t)[:, None]
        w_body = rel.as_rotvec() / dt
        w_body = np.vstack([w_body, w_body[-1:]])
        return np.hstack([rot.inv().apply(v_base), w_body])
    raise ValueError(f"unknown feature {name!r}; expected one of {', '.join(FEATURES)}")


def demo_series(demo: Demo, features: tuple[str, ...], rate_hz: float) -> tuple[np.ndarray, np.ndarray]:
    """The demo's segmenter input.

    Returns
    -------
    t : ndarray, shape (m,)
        Seconds on the demo's own clock, spacing ``1 / rate_hz``.
    series : ndarray, shape (m, d)
        The feature blocks side by side, in the order of ``features``.
    """
    if not features:
        raise ValueError("features: expected at least one of " + ", ".join(FEATURES))
    t_new = resample_times(demo, rate_hz)
    blocks = [_interp(t_new, demo.t, feature_block(demo, name)) for name in features]
    return t_new, np.hstack(blocks)
