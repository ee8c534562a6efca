"""The joint-transport world: a held table keeps a ball at rest; carriers move it; recordings read back."""

from __future__ import annotations

import numpy as np
import pytest

from lfdpipe.sim.transport import (BallPush, HoldReference, HumanCarrier, Intention, IntentionPhase, RobotCarrier,
                                   TransportWorld, WorldConfig)
from lfdpipe.sim.transport.recording import read_transport_ground_truth, record_transport_mcap
from lfdpipe.transport.admittance import AdmittanceParams

ROBOT = AdmittanceParams(np.array([10.0, 10, 8, 1, 1, 1]), np.array([80.0, 80, 300, 20, 8, 15]),
                         np.array([0.0, 0, 3000, 150, 0, 0]))
STAND = Intention((IntentionPhase("stand", 0.0, 0.0, 0.0),))


def _world(front_intention=STAND, ball=(0.15, 0.05), pushes=(), seed=0, gait=None):
    robot = RobotCarrier(ROBOT, HoldReference(), gait=gait)
    return TransportWorld(robot, HumanCarrier(front_intention), ball_xy=ball, pushes=pushes,
                          rng=np.random.default_rng(seed))


def test_stationary_table_holds_the_ball_at_rest():
    world = _world()
    tr = world.run(4.0)
    assert tr.ball_kept and tr.on_table.all()
    assert np.abs(tr.ball_table[:, :2] - tr.ball_table[0, :2]).max() < 0.005  # m
    assert np.abs(tr.table_pos - tr.table_pos[0]).max() < 0.002
    weight = (WorldConfig().table.mass_kg + WorldConfig().ball.mass_kg) * 9.81
    carried = -(tr.wrench["rear"][:, 2] + tr.wrench["front"][:, 2])  # the table presses down on both hands
    assert np.allclose(carried, weight, rtol=0.01)
    assert all(w.number == 0 for w in world.data.warning)
    assert tr.camera_visible.all()  # (0.15, 0.05) is in view
    assert abs(tr.camera_t.size - 4.0 * 30) <= 2


def test_partner_walking_forward_pulls_the_compliant_robot_along():
    walk = Intention((IntentionPhase("stand", 0.0, 0.0, 0.0), IntentionPhase("forward", 0.5, 0.3, 0.0)))
    tr = _world(walk).run(4.0)
    assert tr.table_pos[-1, 0] - tr.table_pos[0, 0] > 0.3  # m, forward
    assert tr.wrench_walking["rear"][-50:, 0].mean() > 5.0  # N: the robot is pulled (its damping resists)
    assert set(tr.status["front"]["phase"]) == {"stand", "forward"}


def test_a_push_rolls_the_ball_off_a_passive_table():
    push = BallPush(t=0.5, force_n=(0.0, 0.5), duration_s=0.1)  # Δv ≈ 0.9 m/s sideways
    tr = _world(pushes=[push]).run(3.0)
    assert not tr.ball_kept and 0.5 < tr.t_fell < 2.0
    assert abs(tr.ball_table[-1, 1]) > 0.29


def test_recording_round_trip(tmp_path):
    tr = _world(gait=None).run(1.0)
    path = record_transport_mcap(tmp_path / "run.mcap", tr, np.random.default_rng(3), epoch_ns=10**18)
    again = record_transport_mcap(tmp_path / "again.mcap", tr, np.random.default_rng(3), epoch_ns=10**18)
    assert path.read_bytes() == again.read_bytes()
    gt = read_transport_ground_truth(path)
    assert gt.outcome == {"ball_kept": True, "t_fell": None}
    assert set(gt.phase) == {"stand"} and gt.scenario["kinds"] == {"rear": "robot", "front": "human"}
    assert np.allclose(gt.ball, tr.ball_table, atol=1e-12)
    from lfdpipe.ros2.decoded import read_decoded

    cam = read_decoded(path, ["/camera/ball"]).messages
    assert len(cam) == int(tr.camera_visible[tr.camera_arrival_t <= tr.t[-1] + 1e-9].sum())
    lag = [m.log_time_ns - (m.msg.header.stamp.sec * 10**9 + m.msg.header.stamp.nanosec) for m in cam]
    assert np.allclose(lag, 0.06e9, atol=2)


def _intention(*phases):
    return Intention(tuple(IntentionPhase(name, t, 0.2, 0.0) for name, t in phases))


def _dyad_plan(*phases):
    from lfdpipe.sim.transport.dyad import DyadPhase, DyadPlan

    return DyadPlan(tuple(DyadPhase(name, t, (0.2, 0.0, 0.0)) for name, t in phases))


@pytest.mark.parametrize("make, owner, phase_kind", [(_intention, "Intention", "IntentionPhase"),
                                                     (_dyad_plan, "DyadPlan", "DyadPhase")])
def test_walking_plans_check_their_phases_and_look_them_up(make, owner, phase_kind):
    plan = make(("stand", 0.0), ("forward", 1.0), ("stop", 2.5))
    assert [plan.at(t).name for t in (0.0, 0.99, 1.0, 2.0, 2.5, 99.0)] == ["stand", "stand", "forward", "forward",
                                                                        "stop", "stop"]
    assert [p["name"] for p in plan.to_dict()["phases"]] == ["stand", "forward", "stop"]
    with pytest.raises(ValueError, match=rf"^{owner}\.phases: expected phases with the first at t_start = 0$"):
        make(("stand", 0.5))
    with pytest.raises(ValueError, match=rf"^{owner}\.phases: expected increasing t_start$"):
        make(("stand", 0.0), ("forward", 1.0), ("stop", 1.0))
    with pytest.raises(ValueError, match=rf"^{phase_kind}\.name: expected one of .*, got 'jump'$"):
        make(("stand", 0.0), ("jump", 1.0))


def test_a_person_does_not_lead_the_table_beyond_the_force_limit():
    from lfdpipe.sim.transport.carriers import limit_lead

    x = np.array([1.0, 2.0, 0.8, 0.0, 0.0, 0.3])
    ref, vd = x + [0.3, 0.4, 0.1, 0.0, 0.0, 0.2], np.array([0.5, 0.5, 0.0, 0.0, 0.0, 0.1])
    limit_lead(ref, vd, x, 0.1)  # 0.5 m ahead, 0.1 m allowed: pulled back along the lead
    np.testing.assert_allclose(ref, [1.06, 2.08, 0.9, 0.0, 0.0, 0.5], atol=1e-12)
    np.testing.assert_allclose(vd, [0.0, 0.0, 0.0, 0.0, 0.0, 0.1])
    near, v_near = x + [0.03, 0.04, 0, 0, 0, 0], np.array([0.5, 0.5, 0, 0, 0, 0])
    limit_lead(near, v_near, x, 0.1)  # within the limit: unchanged
    np.testing.assert_allclose(near, x + [0.03, 0.04, 0, 0, 0, 0])
    np.testing.assert_allclose(v_near[:2], 0.5)
