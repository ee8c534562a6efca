"""lfdpipe.parallel.run_all: the same results in call order wherever the calls run."""

from concurrent.futures import ThreadPoolExecutor

import pytest

from lfdpipe.parallel import run_all


def _square_or_fail(x):
    if x == 3:
        raise RuntimeError("three")
    return x * x


def test_results_come_back_in_call_order_in_process_and_on_an_executor():
    calls = [(x,) for x in (5, 1, 4, 2)]
    seen = []
    assert run_all(_square_or_fail, calls, label="t") == [25, 1, 16, 4]
    with ThreadPoolExecutor(2) as pool:
        assert run_all(_square_or_fail, calls, label="t", executor=pool,
                       on_result=lambda k, r: seen.append((k, r))) == [25, 1, 16, 4]
    assert sorted(seen) == [(0, 25), (1, 1), (2, 16), (3, 4)]
    assert run_all(_square_or_fail, calls, label="t", jobs=2) == [25, 1, 16, 4]


def test_a_failed_call_raises_or_gets_its_stand_in_and_the_others_still_run():
    calls = [(x,) for x in (2, 3, 4)]
    with pytest.raises(RuntimeError, match="three"):
        run_all(_square_or_fail, calls, label="t")
    with ThreadPoolExecutor(2) as pool:
        assert run_all(_square_or_fail, calls, label="t", executor=pool,
                       on_error=lambda k, exc: f"failed: {exc}") == [4, "failed: three", 16]


def test_the_default_worker_count_follows_lfdpipe_jobs_and_the_items(monkeypatch):
    import os

    from lfdpipe.parallel import default_jobs

    monkeypatch.delenv("LFDPIPE_JOBS", raising=False)
    assert default_jobs() == (os.cpu_count() or 1) and default_jobs(1) == 1
    monkeypatch.setenv("LFDPIPE_JOBS", "3")
    assert default_jobs(10) == 3 and default_jobs(2) == 2 and default_jobs() == 3
    monkeypatch.setenv("LFDPIPE_JOBS", "zero")  # not a positive integer: the cores
    assert default_jobs(64) == min(64, os.cpu_count() or 1)


def test_calls_start_in_the_given_order_and_the_results_stay_in_call_order():
    started = []

    def record(x):
        started.append(x)
        return -x

    assert run_all(record, [(x,) for x in (10, 20, 30)], label="t", order=[2, 0, 1]) == [-10, -20, -30]
    assert started == [30, 10, 20]
    with ThreadPoolExecutor(1) as pool:  # one worker: the submission order is the start order
        started.clear()
        assert run_all(record, [(x,) for x in (10, 20, 30)], label="t", executor=pool,
                       order=[1, 2, 0]) == [-10, -20, -30]
    assert started == [20, 30, 10]
    with pytest.raises(ValueError, match="permutation"):
        run_all(record, [(1,), (2,)], label="t", order=[0, 0])
