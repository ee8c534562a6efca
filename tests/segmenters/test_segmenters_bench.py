"""``bench/segmenters_bench.py`` keeps running: its toy part on one seed (no real recordings needed)."""

from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


@pytest.mark.slow
def test_the_segmenters_bench_scores_the_toy_experiments(tmp_path):
    """bench.segmenters_bench's toy part (one seed, the change-point method: fast) writes a row per
    experiment, view and method, every score in [0, 1]; the regrouping's rows are there."""
    import sys

    sys.path.insert(0, str(REPO))
    from bench.segmenters_bench import TOY_VIEWS, bench_toy

    rows = bench_toy(tmp_path, [0], ["variance", "changepoint"], lambda s: None)
    assert len(rows) == 3 * len(TOY_VIEWS)  # variance needs criteria: the toy has none
    assert {(r[0], r[1]) for r in rows} == {(f"toy Exp {e}", v) for e in (1, 2, 3) for v, _, _ in TOY_VIEWS}
    for row in rows:
        assert row[2] == "changepoint" and not row[-1], row
        assert all(0.0 <= float(x) <= 1.0 for x in row[3:7]), row
