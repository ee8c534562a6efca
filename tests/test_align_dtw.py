"""The DTW of lfdpipe.align (dtaidistance's C code) is tslearn's dtw_path, bit for bit: oracle tests."""

import numpy as np
import pytest

import lfdpipe.align as align_mod
from lfdpipe.align import _dtw, _dtw_pieces, align_demos, sakoe_chiba_radius
from lfdpipe.config import AlignConfig
from lfdpipe.records import DemoSet

from test_align import pressing_demo, warped_demo


def tslearn_dtw(ref: np.ndarray, other: np.ndarray, band: float):
    """The oracle: tslearn's dtw_path with lfdpipe's band (what lfdpipe.align called before)."""
    from tslearn.metrics import dtw_path

    if band > 0:
        radius = sakoe_chiba_radius(len(ref), len(other), band)
        path, dist = dtw_path(ref, other, global_constraint="sakoe_chiba", sakoe_chiba_radius=radius, be="numpy")
    else:
        path, dist = dtw_path(ref, other, be="numpy")
    return [(int(i), int(j)) for i, j in path], float(dist)


@pytest.mark.parametrize("band", [0.0, 0.05, 0.1, 0.3, 1.0])
@pytest.mark.parametrize("values", ["continuous", "ties"])
def test_path_and_distance_equal_tslearn(band, values):
    """Random pairs of every shape lfdpipe can pass (1 to 9 columns, equal or unequal lengths, one
    sample to 80); "ties": values from {0, 1, 2}, so that predecessors tie on most cells."""
    rng = np.random.default_rng([7, int(band * 100), values == "ties"])
    for _ in range(60):
        n, m = rng.integers(1, 81, 2)
        k = int(rng.choice([1, 2, 3, 6, 9]))
        if values == "ties":
            a, b = rng.integers(0, 3, (n, k)).astype(float), rng.integers(0, 3, (m, k)).astype(float)
        else:
            a, b = rng.normal(size=(n, k)), rng.normal(size=(m, k))
        path, dist = _dtw(a, b, band)
        want_path, want_dist = tslearn_dtw(a, b, band)
        assert path == want_path, (n, m, k)
        assert dist == want_dist, (n, m, k)  # exact: the same sums in the same order


def test_the_band_constrains_the_path():
    """The window is tslearn's Sakoe–Chiba band: no pair leaves it, and a band that binds changes the path."""
    rng = np.random.default_rng(3)
    a = np.cumsum(rng.normal(size=(70, 3)), axis=0)
    b = np.concatenate([np.repeat(a[:10], 4, axis=0), a[10:]])[:75]   # a long early stall
    free, _ = _dtw(a, b, 0.0)
    banded, _ = _dtw(a, b, 0.05)
    radius = sakoe_chiba_radius(len(a), len(b), 0.05)
    assert radius == 6
    assert all(-radius <= j - i <= len(b) - len(a) + radius for i, j in banded)
    assert banded != free and banded == tslearn_dtw(a, b, 0.05)[0]


def test_inputs_that_are_not_contiguous_float64():
    rng = np.random.default_rng(4)
    a = np.asfortranarray(rng.normal(size=(30, 4)))
    b = rng.normal(size=(40, 8))[:, ::2]            # a strided view
    assert _dtw(a, b, 0.0) == tslearn_dtw(np.ascontiguousarray(a), np.ascontiguousarray(b), 0.0)
    assert _dtw(a.astype(np.float32), b, 0.0)[0] == _dtw(a.astype(np.float32).astype(float), b, 0.0)[0]


def test_pieces_equal_tslearn_piece_by_piece():
    rng = np.random.default_rng(5)
    ref, other = rng.normal(size=(90, 6)), rng.normal(size=(110, 6))
    paths, dist = _dtw_pieces(ref, (20, 70), other, (25, 80), 0.0)
    pieces = [tslearn_dtw(ref[r0:r1], other[o0:o1], 0.0)
              for (r0, r1), (o0, o1) in zip([(0, 20), (20, 70), (70, 90)], [(0, 25), (25, 80), (80, 110)])]
    assert paths == [p for p, _ in pieces]
    assert dist == float(np.sqrt(sum(d * d for _, d in pieces)))


@pytest.mark.parametrize("options", [
    AlignConfig(features=("force", "position")),                       # contact anchors: three pieces
    AlignConfig(features=("force", "position"), band=0.1),
    AlignConfig(features=("force", "position"), anchors="none"),        # one DTW per demo
])
def test_alignment_unchanged_from_tslearn(monkeypatch, options):
    """align_demos on the dtaidistance DTW gives the alignment the tslearn DTW gave: the same
    reference, anchors, distances and full-rate index maps, exactly."""
    made = [pressing_demo(f"d{k}", n_passes, 20 + k) for k, n_passes in enumerate([3, 5, 4, 6])]
    demos = DemoSet(tuple(d for d, _, _ in made))
    got = align_demos(demos, options)
    monkeypatch.setattr(align_mod, "_dtw", tslearn_dtw)
    want = align_demos(demos, options)
    assert got.reference == want.reference and got.anchors == want.anchors
    assert (options.anchors == "contact") == bool(got.anchors)
    assert got.distances == want.distances
    for demo_id, m in want.index_maps.items():
        np.testing.assert_array_equal(got.index_maps[demo_id], m)


def test_warped_demos_unchanged_from_tslearn(monkeypatch):
    """The same on demos without contact (one DTW each) and unequal lengths."""
    demos = DemoSet(tuple(warped_demo(f"w{k}", 1 + 0.15 * k * np.sin(np.linspace(0, 6, 500 + 90 * k)), k)[0]
                          for k in range(4)))
    options = AlignConfig(features=("force", "position"), dtw_rate_hz=20, anchors="none")
    got = align_demos(demos, options)
    monkeypatch.setattr(align_mod, "_dtw", tslearn_dtw)
    want = align_demos(demos, options)
    assert got.reference == want.reference and got.distances == want.distances
    for demo_id, m in want.index_maps.items():
        np.testing.assert_array_equal(got.index_maps[demo_id], m)
