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
  m/s and rad/s; :func:`lfdpipe.segmenters.invariant.body_velocities`, Savitzky–Golay over 0.1 s):
  invariant to where and how the task is placed in the world;
- ``body_velocity_scaled`` : the same divided by the demo's median speed (m/m and rad/m): also
  invariant to performing the motion faster or slower;
- ``differential`` : speed (divided by the demo's median speed), curvature (1/m) and torsion (1/m)
  of the position path (:func:`lfdpipe.segmenters.invariant.differential_invariants`): invariant
  to any rigid transform of the path and to the tool's orientation altogether.

The last three are the transform-invariant representations of docs/primitives.md.

Every block is resampled to ``rate_hz`` by linear interpolation on the demo's own clock
(the BP-HMM's cost is linear in the number of samples; 10 Hz keeps a 20 s demo at 200 samples
while the phases of a manipulation task last seconds). The segmenters standardise the columns
themselves.
"""

from __future__ import annotations

import numpy as np

from lfdpipe.records import SEGMENTER_FEATURES, Demo



def resample_times(demo: Demo, rate_hz: float) -> np.ndarray:
    """Sample times, s on the demo's own clock, at ``rate_hz`` from 0 to the demo's last sample."""
    duration = float(demo.t[-1] - demo.t[0])
    n = max(int(np.floor(duration * rate_hz + 1e-9)) + 1, 2)
    return np.minimum(demo.t[0] + np.arange(n) / rate_hz, demo.t[-1])


def _interp(t_new: np.ndarray, t: np.ndarray, values: np.ndarray) -> np.ndarray:
    return np.column_stack([np.interp(t_new, t, values[:, j]) for j in range(values.shape[1])])


def feature_block(demo: Demo, name: str) -> np.ndarray:
    """One feature block on the demo's own samples: shape (n, 3), or (n, 6) for the body velocities."""
    from lfdpipe.rotations import rotation_from_wxyz
    from lfdpipe.segmenters import invariant

    if name == "position":
        return demo.ee_pos
    if name == "velocity":
        return np.gradient(demo.ee_pos, demo.t, axis=0)
    if name == "force":
        return demo.ee_force if demo.ee_force is not None else np.zeros_like(demo.ee_pos)
    rot = rotation_from_wxyz(demo.ee_quat)
    if name == "orientation":
        return (rot[0].inv() * rot).as_rotvec()
    dt = float(demo.t[1] - demo.t[0])  # the demo contract's clock is uniform
    if name in ("body_velocity", "body_velocity_scaled"):
        return invariant.body_velocities(demo.ee_pos, demo.ee_quat, dt, normalize=name == "body_velocity_scaled")
    if name == "differential":
        return invariant.differential_invariants(demo.ee_pos, dt, normalize=True)
    raise ValueError(f"unknown feature {name!r}; expected one of {', '.join(SEGMENTER_FEATURES)}")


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
        raise ValueError("features: expected at least one of " + ", ".join(SEGMENTER_FEATURES))
    t_new = resample_times(demo, rate_hz)
    blocks = [_interp(t_new, demo.t, feature_block(demo, name)) for name in features]
    return t_new, np.hstack(blocks)
