"""The bulb demonstrator recorded, ingested and read back: the truth it records, what the learning reads of
the sensor streams (progress, torque from the joint torques), and the windows' stiffness (slow: ≈ 15 s)."""

import math

import numpy as np
import pytest

from lfdpipe.config import BulbConfig, HandConfig
from lfdpipe.hand.bulb import BulbLearnParams, learn_bulb
from lfdpipe.hand.bulb_demos import BULB_PHASES, simulate_bulb_demo
from lfdpipe.hand.bulb_features import bulb_series
from lfdpipe.hand.impedance import StiffnessSchedule
from lfdpipe.hand.ingest import ingest_hand_file
from lfdpipe.sim.hand.bulb import BulbDemoSetup
from lfdpipe.sim.hand.objects import BULB_TURN
from lfdpipe.sim.hand.recording import read_hand_truth

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    path = tmp_path_factory.mktemp("bulb") / "bulb-screw-000.mcap"
    setup = BulbDemoSetup(seed=0, schedule=StiffnessSchedule(0.06, 0.22, 0.8), damping=0.0,
                          offset=(0.001, 0.0, -0.001), yaw=0.05, phi_start=0.72)
    res = simulate_bulb_demo(0, np.random.default_rng(5), BulbConfig().demo, path, 0, setup=setup)
    hand = HandConfig(task="bulb", objects=("bulb",))
    return res, ingest_hand_file(path, hand), read_hand_truth(path), setup


def test_the_demonstrator_seats_the_bulb_and_records_its_schedule(recorded):
    res, demo, truth, setup = recorded
    assert res.seated and truth.info["seated"]
    k = truth.k_rot[:, 2]
    on = k > 0
    phi = truth.series["bulb_angle"] / BULB_TURN
    # the commanded stiffness is the schedule a little ahead of the bulb (set per sub-turn, anticipated)
    ahead = setup.schedule(np.clip(phi[on] + np.linspace(-0.05, 0.05, 21)[:, None], 0, 1))
    assert np.all((k[on] >= ahead.min(axis=0) - 1e-9) & (k[on] <= ahead.max(axis=0) + 1e-9))
    assert len(np.unique(np.round(k[on], 9))) >= 5           # it changes with progress, stepwise
    assert set(truth.info) >= {"schedule", "nominal_schedule", "phi_start"}
    assert len(BULB_PHASES) == 3


def test_progress_and_torque_from_the_sensor_streams(recorded):
    _, demo, truth, _ = recorded
    s = bulb_series(demo)
    n = min(len(s.t), len(truth.t))
    phi_true = truth.series["bulb_angle"][:n] / BULB_TURN
    err = np.abs(s.phi[:n] - phi_true)                        # φ from the tracked bulb, seated at the end
    assert np.median(err) < 0.002 and np.percentile(err, 90) < 0.005  # (one dropout of up to 0.3 s)
    assert err.max() < 0.03                                   # a motion-capture dropout is interpolated
    ct = truth.series["commanded_torque"][:n]
    ok = np.isfinite(s.f[:n]) & (np.abs(ct) > 0.005)
    assert ok.sum() > 300
    assert np.median(np.abs(s.f[:n][ok] / ct[ok] - 1)) < 0.03  # the torque from the joint torques
    fits = learn_bulb([s], BulbLearnParams())[1]
    kc = truth.k_rot[fits.sample, 2]
    good = kc > 0
    assert good.sum() >= 10
    assert np.median(np.abs(fits.stiffness[good] / kc[good] - 1)) < 0.12
    assert math.isfinite(float(np.median(fits.lead)))
