"""DTW alignment: known warps are recovered, maps go back to each demo's clock."""

import numpy as np
import pytest

from lfdpipe.align import align_demos, path_to_index_map, upsample_index_map
from lfdpipe.config import AlignConfig
from lfdpipe.errors import InputError
from lfdpipe.records import Demo, DemoSet

from conftest import rotation_about_z

RATE = 100.0


def warped_demo(demo_id, speed_profile, seed):
    """A bump in force and a reach in position, played back with a time warp."""
    rng = np.random.default_rng(seed)
    u = np.concatenate([[0.0], np.cumsum(speed_profile)])  # task phase per sample
    u = u / u[-1] * 10.0                                     # 10 s of task time
    n = u.size
    force = np.column_stack([0 * u, 0 * u, 10 * np.exp(-((u - 6.0) ** 2) / 0.5)]) + rng.normal(0, 0.01, (n, 3))
    pos = np.column_stack([np.tanh(u - 3.0), 0 * u, 0.1 * u])
    return Demo(demo_id=demo_id, t=np.arange(n) / RATE, ee_pos=pos, ee_quat=rotation_about_z(0 * u),
                ee_force=force, ee_torque=np.zeros((n, 3))), u


def test_time_warps_are_recovered():
    demos, phases = [], {}
    for k, (n, bend) in enumerate([(1000, 0.0), (1300, 0.4), (800, -0.3), (1100, 0.2), (950, 0.0)]):
        s = np.linspace(0, 1, n - 1)
        d, u = warped_demo(f"d{k}", 1 + bend * np.sin(2 * np.pi * s), seed=k)
        demos.append(d)
        phases[d.demo_id] = u
    al = align_demos(DemoSet(tuple(demos)), AlignConfig(features=("force", "position"), dtw_rate_hz=20))
    ref_u = phases[al.reference]
    assert al.n_steps == ref_u.size
    for demo_id, m in al.index_maps.items():
        assert np.all(np.diff(m) >= 0) and m[0] == 0 and m[-1] == phases[demo_id].size - 1
        # the task phase of the demo at its mapped index matches the reference's phase
        mapped_u = np.interp(m, np.arange(phases[demo_id].size), phases[demo_id])
        assert np.median(np.abs(mapped_u - ref_u)) < 0.1, demo_id
        assert np.abs(mapped_u - ref_u)[100:-100].max() < 0.5, demo_id  # DTW is ambiguous where signals are flat
    # every aligned demo is on the reference clock and the force peak lines up within 0.1 s
    peaks = [al.aligned[i].ee_force[:, 2].argmax() for i in al.aligned.ids]
    assert max(peaks) - min(peaks) <= 10
    np.testing.assert_allclose(al.aligned[al.reference].ee_pos, demos[int(al.reference[1])].ee_pos)
    assert al.demo_time(al.reference, 250) == pytest.approx(2.5)


def test_dba_and_explicit_reference():
    demos = DemoSet(tuple(warped_demo(f"d{k}", 1 + 0.2 * k * np.ones(600 + 100 * k), k)[0] for k in range(3)))
    explicit = align_demos(demos, AlignConfig(reference="d2"))
    assert explicit.reference == "d2" and explicit.n_steps == demos["d2"].n_steps
    dba = align_demos(demos, AlignConfig(reference="dba", dba_iterations=3))
    assert dba.reference == "dba" and dba.n_steps == demos["d1"].n_steps  # the median length
    with pytest.raises(InputError, match="align.reference: 'd9' is not 'medoid', 'dba' or one of the demo ids"):
        align_demos(demos, AlignConfig(reference="d9"))


def test_band_and_index_map_helpers():
    path = [(0, 0), (1, 0), (1, 1), (2, 2), (2, 3), (3, 4)]
    np.testing.assert_allclose(path_to_index_map(path, 4), [0, 0.5, 2.5, 4])
    full = upsample_index_map(np.array([0.0, 1.0, 2.0]), np.array([0, 5, 9]), np.array([0, 10, 19]), 10, 20)
    assert full[0] == 0 and full[-1] == 19 and np.all(np.diff(full) >= 0)
    demos = DemoSet(tuple(warped_demo(f"d{k}", np.ones(500 + 50 * k), k)[0] for k in range(3)))
    banded = align_demos(demos, AlignConfig(band=0.1))
    assert set(banded.index_maps) == {"d0", "d1", "d2"}


def test_needs_two_demos():
    with pytest.raises(InputError, match="at least 2 demonstrations"):
        align_demos(DemoSet((warped_demo("a", np.ones(100), 0)[0],)))


def pressing_demo(demo_id, n_passes, seed, reach_s=2.0, leave_s=1.5):
    """A reach, ``n_passes`` presses along z of random force and length with lifts between, a leave along x.

    Returns the demo, its contact onset and its last release (samples).
    """
    rng = np.random.default_rng(seed)
    reach, leave = int(reach_s * RATE), int(leave_s * RATE)
    parts = [np.zeros(reach)]
    for _ in range(n_passes):
        amplitude, duration, lift = rng.uniform(4, 14), int(rng.uniform(80, 160)), int(rng.uniform(30, 60))
        parts += [amplitude * np.sin(np.linspace(0, np.pi, duration)) ** 0.5, np.zeros(lift)]
    parts.append(np.zeros(leave))
    fz = np.concatenate(parts)
    n = fz.size
    x = np.concatenate([np.linspace(-0.3, 0.0, reach), np.zeros(n - reach - leave), np.linspace(0, 0.4, leave)])
    pos = np.column_stack([x, 0 * x, 0.05 * (fz > 0)])
    force = np.column_stack([0 * fz, 0 * fz, fz]) + rng.normal(0, 0.05, (n, 3))
    demo = Demo(demo_id=demo_id, t=np.arange(n) / RATE, ee_pos=pos, ee_quat=rotation_about_z(0 * fz),
                ee_force=force, ee_torque=np.zeros((n, 3)))
    return demo, reach, n - leave - lift


def test_contact_anchors_line_up_onset_and_last_release_whatever_the_pass_count():
    made = [pressing_demo(f"d{k}", n_passes, 10 + k) for k, n_passes in enumerate([3, 6, 4, 5, 3, 6])]
    demos = DemoSet(tuple(d for d, _, _ in made))
    anchored = align_demos(demos, AlignConfig(features=("force",)))
    plain = align_demos(demos, AlignConfig(features=("force",), anchors="none", reference=anchored.reference))
    assert plain.anchors == {} and set(anchored.anchors) == set(demos.ids)
    ref_on, ref_off = anchored.anchors[anchored.reference]
    plain_errors = []
    for d, on, off in made:
        got_on, got_off = anchored.anchors[d.demo_id]
        assert abs(got_on - on) <= 15 and abs(got_off - off) <= 15, d.demo_id
        # the reference's anchors map exactly onto this demo's anchors
        assert anchored.demo_time(d.demo_id, ref_on) == pytest.approx(got_on / RATE, abs=1e-9)
        assert anchored.demo_time(d.demo_id, ref_off) == pytest.approx(got_off / RATE, abs=1e-9)
        plain_errors.append(abs(plain.demo_time(d.demo_id, ref_off) - got_off / RATE))
    assert max(plain_errors) > 0.5   # one DTW over the whole demo misplaces a release by over 0.5 s here


def test_the_missing_anchor_warning_names_every_demo_and_the_remedy(caplog):
    demos = DemoSet(tuple(warped_demo(f"d{k}", np.ones(600 + 10 * k), k)[0] for k in range(8)))
    free = DemoSet(tuple(Demo(demo_id=d.demo_id, t=d.t, ee_pos=d.ee_pos, ee_quat=d.ee_quat,
                              ee_force=d.ee_force if k % 4 else 0 * d.ee_force, ee_torque=d.ee_torque)
                         for k, d in enumerate(demos)))
    with caplog.at_level("WARNING", logger="lfdpipe.align"):
        align_demos(free, AlignConfig(features=("position",), contact_fraction=0.5))
    [record] = [r for r in caplog.records if "no contact anchors" in r.getMessage()]
    message = record.getMessage()
    assert "2 of 8 demos without a usable contact: demos 'd0', 'd4' have no contact;" in message
    assert "contact_fraction (0.5)" in message and 'anchors = "none"' in message
    many = DemoSet(tuple(Demo(demo_id=d.demo_id, t=d.t, ee_pos=d.ee_pos, ee_quat=d.ee_quat,
                              ee_force=0 * d.ee_force, ee_torque=d.ee_torque) for d in demos))
    caplog.clear()
    with caplog.at_level("WARNING", logger="lfdpipe.align"):
        align_demos(many, AlignConfig(features=("position",)))
    assert "demos 'd0', 'd1', 'd2', 'd3', 'd4' and 3 more have no contact" in caplog.text


def test_without_contact_alignment_falls_back_to_one_dtw(caplog):
    demos = DemoSet(tuple(warped_demo(f"d{k}", np.ones(600 + 50 * k), k)[0] for k in range(3)))
    free = DemoSet(tuple(Demo(demo_id=d.demo_id, t=d.t, ee_pos=d.ee_pos, ee_quat=d.ee_quat,
                              ee_force=0 * d.ee_force, ee_torque=d.ee_torque) for d in demos))
    with caplog.at_level("WARNING"):
        al = align_demos(free, AlignConfig(features=("position",)))
    assert al.anchors == {}
    assert ("no contact anchors (3 of 3 demos without a usable contact: demos 'd0', 'd1', 'd2' have no contact; "
            "check their wrench and [align] contact_fraction") in caplog.text
    assert '[align] anchors = "none" to align without contact anchors); one DTW over every whole demo' in caplog.text
    same = align_demos(free, AlignConfig(features=("position",), anchors="none"))
    for demo_id in free.ids:
        np.testing.assert_array_equal(al.index_maps[demo_id], same.index_maps[demo_id])
