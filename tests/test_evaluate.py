"""Segmentation metrics on cases worked out by hand."""

import numpy as np
import pytest

from lfdpipe.evaluate.segmentation import evaluate, label_metrics, match_boundaries, state_labels, to_markdown


def test_boundary_matching_is_one_to_one_within_tolerance():
    s = match_boundaries([1.0, 1.2, 5.0], [1.1, 9.0], tolerance_s=0.5)
    assert (s.hits, s.n_detected, s.n_true) == (1, 3, 2)
    assert s.precision == pytest.approx(1 / 3) and s.recall == pytest.approx(0.5)
    assert s.mean_abs_error_s == pytest.approx(0.1)
    assert match_boundaries([], [1.0], 1.0).recall == 0.0


def test_perfect_segmentation_scores_one():
    t = np.arange(0, 10, 0.01)
    labels = np.where(t < 3, "reach", np.where(t < 7, "grate", "trash"))
    ev = evaluate({"d": (t, labels, [3.0, 7.0])}, 1.0)
    p = ev.pooled
    assert p["f_measure"] == 1.0 and p["hamming"] == 0.0 and p["v_measure"] == pytest.approx(1.0)
    assert p["ari"] == pytest.approx(1.0) and p["purity"] == 1.0 and p["clustering_f"] == pytest.approx(1.0)
    assert "| pooled |" in to_markdown(ev, "t")


def test_label_metrics_by_hand():
    true = np.array(["a"] * 6 + ["b"] * 4)
    pred = np.array([0] * 4 + [1] * 6)          # 2 of a's samples go to the cluster of b
    m = label_metrics(true, pred)
    assert m["hamming"] == pytest.approx(0.2)    # best mapping 0→a, 1→b gets 8 of 10
    assert m["purity"] == pytest.approx((4 + 4) / 10)
    # F(a, 0) = 2·1·(4/6)/(1 + 4/6) = 0.8; F(b, 1) = 2·(4/6)·1/(4/6 + 1) = 0.8
    assert m["clustering_f"] == pytest.approx(0.6 * 0.8 + 0.4 * 0.8)


def test_pooled_counts_and_macro_average_differ():
    t = np.arange(0, 10, 0.1)
    lab = np.where(t < 5, "x", "y")
    ev = evaluate({"good": (t, lab, [5.0]), "bad": (t, lab, [1.0, 2.0, 8.0])}, 0.5)
    assert ev.pooled["precision"] == pytest.approx(1 / 4)
    assert ev.macro["precision"] == pytest.approx((1 + 0) / 2)
    np.testing.assert_array_equal(state_labels(np.array([0.0, 4.9, 5.0, 9.0]), [5.0]), [0, 0, 1, 1])
