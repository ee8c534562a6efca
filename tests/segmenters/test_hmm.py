"""The Gaussian HMM baseline leaves the process's logging as it found it."""

import numpy as np


def test_the_hmmlearn_logger_level_is_restored_after_the_fit():
    import logging

    from lfdpipe.segmenters.hmm import fit_labels

    log = logging.getLogger("hmmlearn")
    log.setLevel(logging.DEBUG)
    rng = np.random.default_rng(0)
    series = [np.vstack([rng.normal(0, 1, (40, 2)), rng.normal(5, 1, (40, 2))]) for _ in range(2)]
    fit_labels(series, seed=0, max_states=2)
    assert log.level == logging.DEBUG
