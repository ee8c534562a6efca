"""Rests merged before regrouping (lfdpipe.segmenters.demos.absorb_rest)."""

import numpy as np

from lfdpipe.segmenters.demos import absorb_rest


def test_a_rest_at_either_end_joins_its_only_neighbour_and_one_inside_the_one_before():
    labels = np.array([0, 0, 1, 1, 1, 2, 2, 3, 3, 4, 4])
    step = np.array([0.0, 0.0, 0.05, 0.05, 0.05, 0.0, 0.0, 0.05, 0.05, 0.001])  # m per sample, (n - 1,)
    # run 0 (samples 0-1) and run 2 (5-6) are still; the last run (9-10) travels 1 mm
    out = absorb_rest(labels, step, 0.02)
    assert out.tolist() == [1, 1, 1, 1, 1, 1, 1, 3, 3, 3, 3]


def test_no_rest_or_threshold_zero_leaves_the_labels():
    labels = np.array([0, 0, 1, 1])
    step = np.full(3, 0.05)
    assert absorb_rest(labels, step, 0.02).tolist() == labels.tolist()
    assert absorb_rest(labels, np.zeros(3), 0.0).tolist() == labels.tolist()
    assert absorb_rest(np.array([0, 0, 0]), np.zeros(2), 1.0).tolist() == [0, 0, 0]  # one run stays
