"""Segmenter (Alg. 1): votes, tie-breaking, merging of short states, lambda, natural constraints."""

import numpy as np
import pytest

from lfdpipe.config import CriteriaConfig, SegmentConfig
from lfdpipe.records import Criteria
from lfdpipe.segment import _Span, merge_short, segment, sliding_majority

RATE = 100.0


def hand_criteria(T=1000, frames=("base", "a", "b")):
    """Criteria arrays built by hand: every variable significant, nothing sliding."""
    F, V = len(frames), 2
    shape = (F, V, 3, T)
    zeros = np.zeros(shape)
    return dict(t=np.arange(T) / RATE, frames=frames, variables=("position", "force"), var_trial=zeros,
                var_win=zeros, var_trial_n=zeros, var_win_n=zeros, criterion=np.full(shape, -0.5),
                significant=np.ones(shape, dtype=bool), scale=np.ones(V), noise_var=np.zeros((F, V, 3)),
                window=101, options=CriteriaConfig(), sliding=np.zeros((F, 3, T)),
                force_eligible=np.ones((F, 3, T), dtype=bool))


def make_criteria(c):
    """Criteria from a hand-made criterion: variances consistent with it (``var_win_n`` the
    positive part, ``var_trial_n`` the negative part; unit scale), for the frame-level scores."""
    crit = np.asarray(c["criterion"])
    return Criteria(**{**c, "var_win": np.maximum(crit, 0.0), "var_trial": np.maximum(-crit, 0.0),
                       "var_win_n": np.maximum(crit, 0.0), "var_trial_n": np.maximum(-crit, 0.0)})


def test_sliding_majority_and_ties():
    labels = np.array([0] * 10 + [1] * 3 + [0] * 10)
    np.testing.assert_array_equal(sliding_majority(labels, 2, 7), np.zeros(23, dtype=int))
    np.testing.assert_array_equal(sliding_majority(np.array([2, 1, 0, 0, 0]), 3, 3)[1], 0)  # a tie → the lower label


def test_merge_short_prefers_the_neighbour_with_the_same_variables():
    spans = [_Span(0, 300, (0, 0, 0)), _Span(300, 450, (0, 0, 0)), _Span(450, 800, (0, 0, 1))]
    merged = merge_short(spans, 200)
    assert [(s.start, s.end, s.variables) for s in merged] == [(0, 450, (0, 0, 0)), (450, 800, (0, 0, 1))]
    # no neighbour with the same variables: the one with more axes in common
    spans = [_Span(0, 300, (1, 1, 1)), _Span(300, 450, (0, 0, 0)), _Span(450, 800, (0, 0, 1))]
    assert [(s.start, s.end) for s in merge_short(spans, 200)] == [(0, 300), (300, 800)]


def test_frames_and_variables_give_three_states_with_lambda():
    c = hand_criteria()
    c["criterion"][1, 0, :, :600] = 0.4          # frame a: position consistent and changing, first 6 s
    c["criterion"][1, 1, 2, 300:600] = 0.6       # ... and force on z from 3 s to 6 s
    c["criterion"][2, 0, :, 600:] = 0.4          # frame b afterwards
    seg = segment(make_criteria(c), SegmentConfig())
    got = [(s.frame, s.variables["x"], s.variables["z"], s.start, s.end) for s in seg.states]
    assert got == [("a", "position", "position", 0.0, 3.0), ("a", "position", "force", 3.0, 6.0),
                   ("b", "position", "position", 6.0, 10.0)]
    # lambda_d = mean over the state of C(x_d) - C(F_d) in the state's frame
    assert seg.states[1].lam["z"] == pytest.approx(0.4 - 0.6)
    assert seg.states[1].lam["x"] == pytest.approx(0.4 - (-0.5))
    assert seg.states[1].lam["z"] < 0 < seg.states[0].lam["z"]
    assert seg.boundaries == [300, 600]


def test_insignificant_force_never_wins_and_default_is_position():
    c = hand_criteria()
    c["criterion"][1] = 0.3
    c["criterion"][1, 1] = 0.9                    # force looks best ...
    c["significant"][1, 1] = False               # ... but does not change beyond sensor noise
    seg = segment(make_criteria(c), SegmentConfig())
    assert len(seg.states) == 1 and set(seg.states[0].variables.values()) == {"position"}
    c["significant"][:] = False                  # nothing significant anywhere: position
    assert set(segment(make_criteria(c), SegmentConfig()).states[0].variables.values()) == {"position"}


def test_force_is_not_chosen_along_a_sliding_axis():
    c = hand_criteria()
    c["criterion"][1, 0] = 0.1
    c["criterion"][1, 1, 0] = 0.5                # friction along x: consistent and changing
    c["criterion"][1, 1, 2] = 0.5                # pressing along z
    c["force_eligible"][1, 0] = False            # but the tool slides along x
    (state,) = segment(make_criteria(c), SegmentConfig()).states
    assert state.frame == "a" and state.variables == {"x": "position", "y": "position", "z": "force"}


def test_short_excursions_do_not_create_states():
    c = hand_criteria()
    c["criterion"][1, 0] = 0.4
    c["criterion"][2, 0, :, 400:470] = 0.9       # 0.7 s of frame b: shorter than the frame window
    c["criterion"][1, 1, 1, 700:850] = 0.8       # 1.5 s of force on y: shorter than min_state_s
    seg = segment(make_criteria(c), SegmentConfig(min_state_s=2.0))
    assert len(seg.states) == 1 and seg.states[0].frame == "a"


def test_a_segmenters_labels_reach_the_aligned_clock_through_the_warping_and_the_majority_decides():
    from lfdpipe.segment import aligned_labels, consensus_labels

    T = 10
    maps = {"a": np.arange(T, dtype=float), "b": np.arange(T, dtype=float) * 2.0, "c": np.arange(T, dtype=float)}
    seqs = {"a": (np.arange(T) / 10.0, np.r_[[0] * 5, [1] * 5]),
            "b": (np.arange(2 * T) / 10.0, np.r_[[0] * 10, [1] * 10]),  # twice as slow: its change at 1.0 s own
            "c": (np.arange(T) / 10.0, np.r_[[0] * 3, [2] * 7])}
    per_demo = aligned_labels(seqs, maps, 10.0)
    assert per_demo.shape == (3, T) and per_demo[1].tolist() == [0] * 5 + [1] * 5  # … is aligned 0.5 s
    consensus = consensus_labels(per_demo, 3)
    assert consensus.tolist() == [0] * 5 + [1] * 5  # c's label 2 is outvoted
    assert consensus_labels(np.array([[0, 2], [2, 0]]), 3).tolist() == [0, 0]  # a tie: the smaller label
