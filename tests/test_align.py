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
