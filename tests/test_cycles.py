"""Cycles from recurring shared labels (lfdpipe.cycles) and fit's cycle state built from them."""

from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lfdpipe.cycles import find_cycle, run_labels, shared_cycle


# --- pattern detection: exact cases -------------------------------------------------------------------------

def test_alternation_between_an_approach_and_a_retreat():
    c = find_cycle([9, 0, 1, 0, 1, 0, 1, 0, 8])
    assert (c.pattern, c.first, c.stop, c.repeats, c.errors) == ((0, 1), 1, 8, 4, 0)


def test_a_missing_segment_is_tolerated_and_counted():
    # period 3 (descend, stroke, lift); the 3rd pass has no stroke segment: 0 2 instead of 0 1 2
    c = find_cycle([9, 0, 1, 2, 0, 1, 2, 0, 2, 0, 1, 2, 8])
    assert (c.pattern, c.first, c.stop, c.repeats, c.errors) == ((0, 1, 2), 1, 12, 4, 1)


def test_an_extra_segment_is_skipped():
    c = find_cycle([9, 0, 1, 0, 5, 1, 0, 1, 0, 8])
    assert (c.pattern, c.repeats, c.errors) == ((0, 1), 4, 1)
    assert 4 not in c.runs and c.stop == 9


def test_an_extra_segment_inside_a_segment_joins_it():
    # 0 5 0: one stroke cut in two by a spurious label; three strokes, not four
    c = find_cycle([9, 0, 1, 0, 5, 0, 1, 0, 1, 8])
    assert (c.pattern, c.repeats, c.errors) == ((0, 1), 3, 1)


def test_two_errors_in_a_row_end_the_cycle():
    c = find_cycle([0, 1, 0, 1, 0, 1, 7, 8, 0, 1, 0])
    assert (c.first, c.stop, c.repeats) == (0, 6, 3)


def test_too_few_repetitions_and_repeated_labels_in_a_period_are_no_cycle():
    assert find_cycle([0, 1, 0, 1, 2]) is None          # two repetitions < min_repeats 3
    assert find_cycle([3, 4, 5, 6]) is None
    assert find_cycle([]) is None


def test_an_overlong_first_run_is_the_approach_not_a_return():
    c = find_cycle([0, 1, 0, 1, 0, 1, 2], [10.0, 1, 1, 1, 1, 1, 5])
    assert (c.pattern, c.first, c.repeats) == ((1, 0), 1, 3)


def test_run_labels_and_the_run_form_check():
    assert run_labels([0, 0, 1, 1, 1, 0]) == [0, 1, 0]
    with pytest.raises(ValueError, match="run_labels"):
        find_cycle([0, 0, 1])


# --- pattern detection: a sequence built as k repetitions of a pattern gives that pattern and k ----------

@settings(max_examples=150, deadline=None)
@given(p=st.integers(2, 4), k=st.integers(3, 30), tail=st.integers(0, 3), pre=st.integers(0, 2),
       post=st.integers(0, 2), data=st.data())
def test_k_repetitions_of_a_pattern_give_the_pattern_and_k(p, k, tail, pre, post, data):
    pattern = tuple(data.draw(st.permutations(range(p))))
    tail = min(tail, p - 1)                         # an incomplete last period: after the last stroke, no return
    body = list(pattern) * k + list(pattern[:tail])
    prefix = [10 + i for i in range(pre)]           # approach / retract labels outside the pattern
    suffix = [20 + i for i in range(post)]
    c = find_cycle(prefix + body + suffix)
    assert c is not None
    assert c.pattern == pattern
    assert c.repeats == k + (1 if tail else 0)
    assert (c.first, c.stop, c.errors) == (pre, pre + len(body), 0)


@settings(max_examples=60, deadline=None)
@given(k=st.integers(4, 20), drop=st.integers(1, 100))
def test_one_missing_segment_changes_the_count_by_one_at_most(k, drop):
    body = [0, 1, 2] * k
    j = 3 + drop % (len(body) - 6)                  # not at the ends
    if body[j] == 0:
        j += 1
    seq = body[:j] + body[j + 1:]
    c = find_cycle(seq)
    assert c is not None and c.pattern == (0, 1, 2)
    assert c.repeats == k and c.errors == 1


# --- across demonstrations -----------------------------------------------------------------------------------

def _seq(labels, d=1.0):
    return tuple((i * d, lab) for i, lab in enumerate(labels))


def test_demos_agree_up_to_rotation_and_disagreement_means_no_cycle():
    seqs = {"a": _seq([5, 0, 1, 0, 1, 0, 1, 6]), "b": _seq([5, 1, 0, 1, 0, 1, 0, 1, 6])}
    cyc, why = shared_cycle(seqs, {"a": 8.0, "b": 9.0})
    assert why == "" and set(cyc.pattern) == {0, 1}
    assert [cyc.demos[d].repeats for d in "ab"] == [3, 4]
    assert (cyc.demos["a"].start_s, cyc.demos["a"].end_s) == (1.0, 7.0)
    other = {"a": seqs["a"], "b": _seq([5, 2, 0, 2, 0, 2, 0, 6])}
    assert shared_cycle(other, {"a": 8.0, "b": 8.0})[0] is None
    cyc2, _ = shared_cycle(other, {"a": 8.0, "b": 8.0}, same_labels=False)  # same period: the caller matches legs
    assert cyc2 is not None
    flat = {"a": seqs["a"], "b": _seq([5, 6, 7])}
    none, why = shared_cycle(flat, {"a": 8.0, "b": 3.0})
    assert none is None and "demo b" in why


# --- fit: a small recurring case yields the cycle state and a valid spec ------------------------------------

@pytest.fixture(scope="module")
def peeling_inputs(tmp_path_factory):
    """Three short peeling demos (4-6 passes), their variance segmentation, and the true labels as shared
    labels (stroke, return, and the rest), as a segmenter with shared labels would write them."""
    from lfdpipe.align import align_demos
    from lfdpipe.config import load_config
    from lfdpipe.criteria import compute_criteria
    from lfdpipe.evaluate.labels import true_labels
    from lfdpipe.ingest import discover, ingest_files
    from lfdpipe.io import load_demoset
    from lfdpipe.segment import demo_boundaries, segment
    from lfdpipe.segmenters import label_sequence
    from lfdpipe.synthetic import PEELING_TASK, Press, generate

    from conftest import write_pipeline

    tmp = tmp_path_factory.mktemp("peel")
    body = open("pipelines/peeling.toml").read().split("[ingest]", 1)[1].split("\n[segment]", 1)[0]
    cfg = load_config(write_pipeline(tmp, "[ingest]" + body, name="peeling"))
    phases = tuple(replace(p, passes=(4, 6)) if isinstance(p, Press) else p for p in PEELING_TASK.phases)
    task = replace(PEELING_TASK, phases=phases)
    generate(task, cfg.ingest, n=3, seed=5, out_dir=cfg.pipeline.raw)
    assert ingest_files(discover([cfg.pipeline.raw]), cfg.ingest, cfg.pipeline.demos, jobs=1).n_rejected == 0
    demos = load_demoset(cfg.pipeline.demos)
    alignment = align_demos(demos, cfg.align)
    crit = compute_criteria(alignment.aligned, cfg.criteria)
    seg = segment(crit, cfg.segment, alignment)
    seg = replace(seg, demo_boundaries_s=demo_boundaries(seg, alignment))
    names = {"reach": 0, "stroke": 1, "return": 2, "retract": 3}
    seqs = {d.demo_id: label_sequence(d.t, np.array([names[s] for s in true_labels(d, cfg.evaluate)]))
            for d in demos}
    return cfg, demos, seg, seqs, alignment, crit


def _fit(peeling_inputs, sequences, **fit):
    from lfdpipe.fit import fit_skill

    cfg, demos, seg, _, alignment, crit = peeling_inputs
    seg = replace(seg, demo_sequences=sequences, n_labels=4, method="hmm")
    spec, _ = fit_skill(demos, seg, alignment.aligned, crit, replace(cfg.fit, **fit), task="peeling")
    return spec


def test_fit_makes_the_recurring_labels_one_cycling_state_with_the_true_pass_counts(peeling_inputs):
    from lfdpipe.fsm.validate import semantic_problems, validate_document

    cfg, demos, seg, seqs, *_ = peeling_inputs
    spec = _fit(peeling_inputs, seqs)
    assert not semantic_problems(spec)
    assert validate_document(spec.to_dict())[1] == []
    passes = [s for s in spec.states if s.exit.kind == "passes"]
    assert len(passes) == 1 and 2 <= len(spec.states) <= 3
    st_ = passes[0]
    assert [leg.name for leg in st_.legs] == ["stroke", "return"]
    assert [leg.force_control for leg in st_.legs] == [True, False]
    truth = [sum(1 for a, lab in seqs[d] if lab == 1) for d in demos.ids]
    assert st_.demonstrated.passes == truth
    assert st_.exit.passes == int(round(float(np.median(truth))))
    # the stroke ends further along the vegetable's x than the return (which goes back to the start)
    assert st_.legs[0].attractor.position[0] - st_.legs[1].attractor.position[0] > 0.04


def test_labels_that_do_not_recur_and_cycles_contacts_leave_fit_as_before(peeling_inputs):
    cfg, demos, seg, seqs, *_ = peeling_inputs
    before = _fit(peeling_inputs, {}).to_dict()              # no shared labels: contact counting
    flat = {d: ((0.0, 0),) for d in seqs}                   # one label per demo: nothing recurs
    assert _fit(peeling_inputs, flat).to_dict() == before
    assert _fit(peeling_inputs, seqs, cycles="contacts").to_dict()["states"] == before["states"]

