"""Algorithm 1 on short simulated cases: the learned-like schedule seats the bulb, a slip is detected at the
seat and ends the grasp, a constant low stiffness stalls (slow: ≈ 20 s)."""

import math

import pytest

from lfdpipe.hand.impedance import StiffnessSchedule
from lfdpipe.sim.hand.bulb import BulbStrategy, BulbTrial, run_bulb_trial

pytestmark = pytest.mark.slow

SCHEDULE = StiffnessSchedule(0.057, 0.229, 0.8)
TRIAL = BulbTrial(seed=0, offset=(0.001, -0.001, 0.0), yaw=math.radians(5.0), phi_start=0.9, phi_known=0.9)


def test_algorithm1_seats_the_bulb_and_regrasps_on_a_slip():
    o = run_bulb_trial(BulbStrategy("learned", SCHEDULE, rolling_ratio=1.4, slip_phase=0.8), TRIAL)
    assert o.success and o.seated and not o.lost_grasp
    assert o.grasps >= 2 and o.regrasps == o.grasps - 1
    assert o.slips >= 1                       # at the seat the torque rises until a pad leaves the cone
    assert o.max_friction_ratio > 0.9
    assert o.cycles[0]["turned_deg"] > 10     # the first grasp turns it on
    slipped = [c for c in o.cycles if c["slip"]]
    assert all(c["turned_deg"] < 60 for c in slipped)  # a slip ends the grasp before the full reference turn
    assert o.phi_estimate > 0.95              # odometry (and the slip) carried the estimate


def test_a_constant_low_stiffness_stalls_before_the_seat():
    o = run_bulb_trial(BulbStrategy("constant", StiffnessSchedule(0.057, 0.057, 0.5), rolling_ratio=1.4), TRIAL)
    assert not o.seated and not o.success
    assert 0.9 < o.phi_end < 0.97            # τ(φ) = 0.06 N m, what 0.057 N m/rad x 60° gives, at φ ≈ 0.95
    assert o.slips == 0
    assert o.cycles[-1]["turned_deg"] < 2.0  # the last grasp made no progress: the executor stopped
