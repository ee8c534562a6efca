"""Contact detection: free-motion drift stays out, stroke dips do not split a contact."""

import numpy as np
import pytest

from lfdpipe.contact import ContactRule, contact_intervals, contact_mask, contact_span

RATE = 100.0


def strokes(n_strokes, rng, bias=(0.5, -0.3, 2.0), drift_n=1.5, press_n=12.0):
    """Free motion with a slow weight drift, then ``n_strokes`` presses separated by 0.6 s lifts."""
    pieces = [np.zeros(300)]
    for _ in range(n_strokes):
        pieces += [press_n * np.sin(np.linspace(0, np.pi, 150)) ** 0.3, np.zeros(60)]
    pieces.append(np.zeros(250))
    z = np.concatenate(pieces)
    n = z.size
    t = np.arange(n) / RATE
    force = np.column_stack([drift_n * np.sin(0.3 * t), 0 * t, z]) + np.asarray(bias)
    return force + rng.normal(0, 0.1, (n, 3))


@pytest.mark.parametrize("n_strokes", [1, 3, 6])
def test_one_interval_per_press_despite_bias_and_drift(n_strokes):
    force = strokes(n_strokes, np.random.default_rng(n_strokes))
    intervals = contact_intervals(contact_mask(force, RATE))
    assert len(intervals) == n_strokes
    first, last = contact_span(force, RATE)
    assert 300 <= first <= 320                       # the press starts at sample 300
    end = 300 + n_strokes * 210 - 60
    assert end - 20 <= last <= end


def test_short_dips_are_filled_and_spikes_dropped():
    force = np.zeros((1000, 3))
    force[200:600, 2] = 10.0
    force[400:405, 2] = 0.0                          # a 50 ms dip within the contact
    force[800:803, 2] = 10.0                         # a 30 ms spike
    assert contact_intervals(contact_mask(force, RATE)) == [(200, 600)]


def test_free_motion_only_has_no_contact():
    rng = np.random.default_rng(0)
    force = np.column_stack([0.5 * np.sin(np.linspace(0, 6, 800)), np.zeros(800), np.zeros(800)])
    assert contact_span(force + rng.normal(0, 0.1, force.shape), RATE) is None


def test_threshold_follows_the_task_force_level():
    force = np.zeros((1000, 3))
    force[300:700, 2] = 40.0
    force[100:200, 2] = 5.0                          # 5 N: noise next to 40 N presses, contact next to nothing
    assert contact_intervals(contact_mask(force, RATE)) == [(300, 700)]
    assert contact_intervals(contact_mask(force, RATE, ContactRule(fraction=0.1))) == [(100, 200), (300, 700)]
