"""Slip detection from the fingertip friction cone (|f_t| > mu f_n, mu = 0.9) and Algorithm 1's DetectSlip()."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from lfdpipe.hand.slip import PAPER_MU, SlipDetector, friction_ratio, slipping


def test_a_synthetic_cone_crossing_is_detected_when_it_happens():
    """The thumb's tangential force ramps up at a constant 2 N normal force: the detector fires ``hold``
    samples after the ratio first exceeds 0.9, not before; the other pads stay inside."""
    n = 200
    ft = np.zeros((n, 3, 3))
    ft[:, 0, 0] = np.linspace(0.0, 2.4, n)          # thumb: ratio 0 -> 1.2
    ft[:, 1, 1] = 0.5                                # index: ratio 0.25
    fn = np.full((n, 3), 2.0)
    first_out = int(np.argmax(ft[:, 0, 0] > PAPER_MU * 2.0))
    det = SlipDetector(hold=3)
    fired = next(k for k in range(n) if det.update(ft[k], fn[k]))
    assert fired == first_out + 2
    assert det.finger == 0
    assert not slipping(ft[first_out - 1], fn[first_out - 1]).any()
    det.reset()
    assert not det.slipped and det.finger == -1


def test_a_single_sample_outside_does_not_fire():
    det = SlipDetector(hold=3)
    inside, outside = np.array([0.5, 0.0, 0.0]), np.array([3.0, 0.0, 0.0])
    seq = [inside, outside, inside, outside, outside, inside]
    assert not any(det.update(s[None, :], np.array([1.0])) for s in seq)
    assert det.update(outside[None, :], np.array([1.0])) is False  # 1st of a run
    assert det.update(outside[None, :], np.array([1.0])) is False  # 2nd
    assert det.update(outside[None, :], np.array([1.0])) is True   # 3rd: a slip


def test_no_contact_is_no_slip():
    assert not slipping(np.array([[1.0, 0, 0]]), np.array([0.0])).any()
    assert np.isnan(friction_ratio(np.array([[1.0, 0, 0]]), np.array([0.0]))[0])
    with pytest.raises(ValueError, match="mu"):
        slipping(np.zeros((1, 3)), np.ones(1), mu=0.0)


@given(ft=st.lists(st.floats(-10, 10), min_size=3, max_size=3), fn=st.floats(0.001, 10), mu=st.floats(0.1, 2))
def test_slipping_is_outside_the_cone(ft, fn, mu):
    t = np.array([ft])
    inside = np.linalg.norm(t) <= mu * fn
    assert bool(slipping(t, np.array([fn]), mu)[0]) == (not inside)


def test_a_hand_demo_reads_its_friction_ratio_from_the_recorded_contacts():
    """A recorded contact force tilted off the pad's normal: |f_t| / f_n from the demo's columns, NaN without
    contact, and the cone test on it agrees with the slip test on the raw forces."""
    from lfdpipe.hand.records import HandDemo

    n, tilt = 4, np.array([0.2, 0.9, 1.5, 0.0])          # tan of the force's angle off the normal
    normal = np.zeros((n, 3, 3))
    normal[..., 2] = 1.0
    force = np.zeros((n, 3, 3))
    force[:, :, 2], force[:, 0, 0] = 2.0, 2.0 * tilt      # thumb tilted in x, the others pressing straight
    contact = np.ones((n, 3), dtype=bool)
    contact[3, 1] = False
    z = np.zeros((n, 0))
    demo = HandDemo("d", "bulb", np.arange(n) / 240.0, np.zeros((n, 3)), np.tile([1.0, 0, 0, 0], (n, 1)),
                    np.zeros((n, 3, 3)), normal, force, contact, z, z, z, ("thumb", "index", "middle"), (), 240.0)
    r = demo.friction_ratio()
    assert np.allclose(r[:, 0], tilt) and np.allclose(r[:3, 1:], 0.0)
    assert np.isnan(r[3, 1]) and r[3, 2] == 0.0
    assert (np.nan_to_num(r, nan=0.0) > PAPER_MU).tolist() == slipping(demo.tangential_force(),
                                                                       demo.normal_force()).tolist()
