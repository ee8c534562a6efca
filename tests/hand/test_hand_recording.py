"""The hand data layer: a hand-world run recorded as MCAP, ingested back into a HandDemo (sensor topics only),
the truth read separately; bad input gives one line naming the file and the field."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from lfdpipe.config import HandConfig
from lfdpipe.errors import InputError
from lfdpipe.hand.ingest import ingest_hand_file
from lfdpipe.hand.records import load_hand_demo, save_hand_demo
from lfdpipe.rotations import rotation_from_wxyz
from lfdpipe.sim.hand.controller import ObjectImpedanceController, grasp_gains
from lfdpipe.sim.hand.recording import HandRig, TruthLogger, read_hand_truth, record_hand_mcap
from lfdpipe.sim.hand.world import HandWorld

EPOCH = 1_700_000_000 * 10**9
K_TRANS = (150.0, 400.0, 250.0)


@pytest.fixture(scope="module")
def run():
    """A glass held 0.5 s under a constant push, with its trace and truth (one world run for the module)."""
    w = HandWorld("glass")
    c = ObjectImpedanceController(w.model, w.index, grasp_gains("glass", k_trans=K_TRANS))
    push = np.zeros(3)
    log = TruthLogger(c, series=lambda world: {"push_force": push, "angle": 0.1 * world.time})
    w.close_grasp(log)
    push[:] = (0.2, 0.0, 0.0)
    w.apply_object_wrench(force=push)
    w.run(log, 0.5)
    trace, truth = w.trace(), log.truth({"object": "glass", "task": "grasp"})
    return trace, truth


def _record(tmp_path, run, name="glass-perturb-000.mcap", seed=0, rig=HandRig(mocap_dropouts=(0, 0))):
    trace, truth = run
    return record_hand_mcap(tmp_path / name, trace, truth, np.random.default_rng(seed), rig=rig, epoch_ns=EPOCH)


def test_record_ingest_round_trip_gives_the_sensor_arrays_and_no_truth(tmp_path, run):
    trace, truth = run
    path = _record(tmp_path, run)
    demo = ingest_hand_file(path, HandConfig())
    assert demo.object_name == "glass" and demo.demo_id == "glass-perturb-000"
    # the clock ends at the earliest last stamp: the object pose's last sample may be jittered before the end
    n = demo.n
    assert demo.rate_hz == 240.0 and n in (trace.t.size - 1, trace.t.size) and np.allclose(demo.t, trace.t[:n])
    trace = dataclasses.replace(trace, **{f.name: getattr(trace, f.name)[:n] for f in dataclasses.fields(trace)
                                          if isinstance(getattr(trace, f.name), np.ndarray)})
    # the object pose: within the mocap noise (0.2 mm, 0.1 deg) of the simulated one
    assert np.abs(demo.object_pos - trace.object_pos).max() < 1.5e-3
    rel = rotation_from_wxyz(demo.object_quat) * rotation_from_wxyz(trace.object_quat).inv()
    assert np.degrees(rel.magnitude()).max() < 0.6
    # the fingertips: the same contact flags, points within noise, exact normals, forces within noise
    assert np.array_equal(demo.tip_contact, trace.tip_contact[:, :3])
    c = demo.tip_contact
    assert np.abs(demo.tip_point[c] - trace.tip_point[:, :3][c]).max() < 2e-3
    assert np.allclose(demo.tip_normal[c], trace.tip_normal[:, :3][c])
    assert np.isnan(demo.tip_point[~c]).all()
    fn_true = np.where(c, trace.tip_normal_force[:, :3], 0.0)
    assert np.abs(demo.normal_force() - fn_true).max() < 0.1
    # the joints: noise-free encoders, 16 of them in the trace's order, sampled with the rig's jitter
    assert demo.joint_names == trace.joint_names
    assert np.abs(demo.joint_pos - trace.joint_pos).max() < 2e-3
    assert np.abs(demo.joint_effort - trace.joint_torque).max() < 0.02
    # nothing of the truth in the demo: no stiffness, reference or series columns or metadata
    cols = demo.columns()
    assert not any(k.startswith(("k_", "ref_", "push", "angle")) for k in cols)
    assert "k_trans" not in str(demo.meta) and "scenario" not in demo.meta
    # the Parquet file round-trips exactly
    back = load_hand_demo(save_hand_demo(tmp_path / "demo.parquet", demo))
    for f in dataclasses.fields(demo):
        a, b = getattr(demo, f.name), getattr(back, f.name)
        if isinstance(a, np.ndarray):
            assert np.array_equal(a, b, equal_nan=True), f.name
    assert back.meta["source"]["file"] == path.name


def test_the_truth_is_read_back_separately(tmp_path, run):
    trace, truth = run
    t = read_hand_truth(_record(tmp_path, run))
    assert np.allclose(t.t, trace.t)
    assert np.array_equal(t.k_trans, truth.k_trans) and np.allclose(t.k_trans[-1], K_TRANS)
    assert np.allclose(t.ref_pos, truth.ref_pos) and np.allclose(t.ref_quat, truth.ref_quat)
    assert set(t.series) == {"push_force", "angle"}
    assert t.series["push_force"].shape == (trace.t.size, 3) and np.allclose(t.series["push_force"][-1], (0.2, 0, 0))
    assert np.allclose(t.series["angle"], truth.series["angle"])
    assert t.info == {"object": "glass", "task": "grasp"}


def test_same_inputs_and_seed_same_bytes(tmp_path, run):
    a = _record(tmp_path, run, "glass-a-0.mcap", seed=3)
    b = _record(tmp_path, run, "glass-b-0.mcap", seed=3)
    assert a.read_bytes() == b.read_bytes()
    c = _record(tmp_path, run, "glass-c-0.mcap", seed=4)
    assert c.read_bytes() != a.read_bytes()


def test_bad_input_is_one_line_naming_file_and_field(tmp_path, run):
    path = _record(tmp_path, run)
    with pytest.raises(InputError, match=r"glass-perturb-000.mcap: topic '/hand/ring/contact_force': not in the"):
        ingest_hand_file(path, HandConfig(fingers=("thumb", "ring")))
    with pytest.raises(InputError, match=r"topic '/optitrack/cup': not in the recording"):
        ingest_hand_file(path, HandConfig(object_topic="/optitrack/cup"))
    odd = tmp_path / "mug-perturb-000.mcap"
    odd.write_bytes(path.read_bytes())
    with pytest.raises(InputError, match=r"mug-perturb-000.mcap: file name: expected <object>-<kind>-<k>.mcap"):
        ingest_hand_file(odd, HandConfig())
    broken = tmp_path / "glass-broken-0.mcap"
    broken.write_bytes(path.read_bytes()[: len(path.read_bytes()) // 2])
    with pytest.raises(InputError, match=r"glass-broken-0.mcap: truncated or corrupt"):
        ingest_hand_file(broken, HandConfig())
    with pytest.raises(InputError, match=r"demo.parquet: metadata schema"):
        from lfdpipe.io import write_parquet

        write_parquet(tmp_path / "demo.parquet", {"t": np.zeros(2)}, {"schema": "other"})
        load_hand_demo(tmp_path / "demo.parquet")
    with pytest.raises(InputError, match=r"topic '/optitrack/object': tracking dropout of 0.0\d+ s at t = .* longer than "
                                         r"\[hand\] max_gap_s = 0.001"):
        ingest_hand_file(path, HandConfig(max_gap_s=0.001))


def test_the_rig_and_the_ingest_agree_on_the_topics():
    rig, hand = HandRig(), HandConfig()
    assert (rig.object_topic, rig.joint_topic, rig.tip_prefix, rig.fingers, rig.mocap_hz) == (
        hand.object_topic, hand.joint_topic, hand.tip_prefix, hand.fingers, hand.rate_hz)


def test_steps_run_without_the_logger_are_caught_up_as_no_truth(tmp_path):
    w = HandWorld("glass")
    c = ObjectImpedanceController(w.model, w.index, grasp_gains("glass"))
    log = TruthLogger(c, series=lambda world: {"angle": 0.5})
    w.close_grasp(log)
    before = w.samples
    w.run(c, 0.05)  # another controller (as open_to_pregrasp's joint moves): no logged truth
    assert log.catch_up(w) == w.samples - before == 12
    w.run(log, 0.05)
    truth = log.truth({"object": "glass"})
    trace = w.trace()
    assert truth.k_trans.shape[0] == trace.t.size
    gap = slice(before, before + 12)
    assert np.isnan(truth.k_trans[gap]).all() and np.isnan(truth.series["angle"][gap]).all()
    assert not np.isnan(truth.k_trans[before + 12:]).any()
    back = read_hand_truth(record_hand_mcap(tmp_path / "glass-x-0.mcap", trace, truth, np.random.default_rng(0),
                                            epoch_ns=EPOCH))
    assert np.isnan(back.k_trans[gap]).all() and np.isnan(back.series["angle"][gap]).all()
    assert np.allclose(back.k_trans[-1], truth.k_trans[-1])


@pytest.mark.parametrize("kw, field", [({"tip_force_noise_n": -0.1}, "tip_force_noise_n"),
                                       ({"tip_point_noise_m": float("nan")}, "tip_point_noise_m"),
                                       ({"mocap_hz": 0.0}, "mocap_hz"),
                                       ({"fingers": ("thumb", "thumb", "index")}, "fingers"),
                                       ({"tip_prefix": "hand/"}, "tip_prefix")])
def test_a_bad_hand_rig_is_refused_naming_the_field(kw, field):
    from lfdpipe.sim.record import RigConfigError

    with pytest.raises(RigConfigError, match=rf"^HandRig\.{field}: expected"):
        HandRig(**kw)
    HandRig(tip_prefix="/allegro/tips", tip_force_noise_n=0.0)  # the valid neighbours pass
