"""Stirring setups: the role protocol, seeding, reachability."""

import numpy as np
import pytest

from lfdpipe.sim.stirring.variability import active_side, draw_stirring_setup, reachable


def test_both_role_assignments_occur_for_four_demos():
    children = np.random.SeedSequence(4).spawn(4)
    setups = [draw_stirring_setup(np.random.default_rng(c), i, 4) for i, c in enumerate(children)]
    assert [s.active for s, _p in setups] == ["right", "right", "left", "left"]
    for scenario, params in setups:
        assert scenario.passive != scenario.active
        assert 2 <= params.n_rounds <= 4
        assert reachable(scenario, params)


@pytest.mark.parametrize("n, rights", [(1, 1), (5, 3), (12, 6)])
def test_the_first_half_is_right_active_the_second_left(n, rights):
    sides = [active_side(i, n) for i in range(n)]
    assert sides == ["right"] * rights + ["left"] * (n - rights)


def test_the_same_seed_draws_the_same_setup():
    a = draw_stirring_setup(np.random.default_rng(np.random.SeedSequence(9).spawn(3)[2]), 2, 3)
    b = draw_stirring_setup(np.random.default_rng(np.random.SeedSequence(9).spawn(3)[2]), 2, 3)
    c = draw_stirring_setup(np.random.default_rng(np.random.SeedSequence(9).spawn(3)[1]), 2, 3)
    assert a == b and a != c


def test_active_side_rejects_an_index_outside_the_run():
    with pytest.raises(ValueError):
        active_side(4, 4)
