import math

import numpy as np

from lfdpipe.evaluate.stats import finite_mean_sd


def test_finite_mean_sd_leaves_out_what_is_not_a_finite_number():
    mean, sd, n = finite_mean_sd([1.0, None, 3.0, math.nan, math.inf, np.float32(5.0)])
    assert (mean, n) == (3.0, 3) and sd == 2.0


def test_finite_mean_sd_of_one_value_has_sd_zero_and_of_none_is_nan():
    assert finite_mean_sd([2.5]) == (2.5, 0.0, 1)
    mean, sd, n = finite_mean_sd(x for x in [None, math.nan])
    assert math.isnan(mean) and math.isnan(sd) and n == 0
