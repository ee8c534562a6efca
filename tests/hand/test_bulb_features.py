"""The bulb's heading about the socket axis from its tracked orientation."""

import numpy as np
from scipy.spatial.transform import Rotation

from lfdpipe.hand.bulb_features import twist_angle


def test_twist_angle_recovers_a_multi_turn_heading_under_a_small_wobble():
    rng = np.random.default_rng(3)
    tau = np.linspace(-0.4, 2.5 * np.pi, 400)  # more than a full turn: unwrapped, not wrapped
    wobble = Rotation.from_rotvec(np.c_[rng.normal(0, 0.02, (400, 2)), np.zeros(400)])
    rot = Rotation.from_euler("z", tau[:, None]) * wobble  # body-frame wobble (a tilt), then the turn
    q = rot.as_quat(scalar_first=True)
    q[::2] *= -1  # the sign of a quaternion is not its rotation
    psi = twist_angle(q)
    assert np.allclose(psi - psi[0], tau - tau[0], atol=1e-3)
    assert abs(psi[0] - tau[0]) < 1e-3


def test_the_learning_s_socket_turn_is_the_world_s():
    """φ of the learning (``SOCKET_TURN``) and of the world and its truth (``BULB_TURN``) use one turn."""
    from lfdpipe.hand.bulb_features import SOCKET_TURN
    from lfdpipe.sim.hand.objects import BULB_TURN

    assert SOCKET_TURN == BULB_TURN
