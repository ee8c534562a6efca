"""Resumable sweeps (lfdpipe/sweep.py) and Dask executors (lfdpipe/cluster.py), without simulation.

The commands' own resume and ``--scheduler`` tests are in test_generalization.py and test_table2.py.
"""

from __future__ import annotations

import json
import math
import operator

import pytest

from lfdpipe.cluster import executor_for
from lfdpipe.errors import ClusterError
from lfdpipe.parallel import run_all
from lfdpipe.sweep import RESULT_SCHEMA, ResultStore, environment, run_resumable


class Killed(Exception):
    """Stands for the process being killed after some results were stored."""


def _calls(n=6):
    return [(k, k + 1) for k in range(n)]


def _keys(n=6, spec="a" * 64):
    return [(f"call_{k:02d}", {"spec_sha256": spec, "k": k, "environment": environment("lfdpipe.parallel")})
            for k in range(n)]


def test_a_stored_result_is_reused_only_for_exactly_the_same_identity(tmp_path):
    store = ResultStore(tmp_path / "runs")
    identity = {"spec_sha256": "a" * 64, "seed": (1, 2), "x": 0.1}
    out = store.save("run", identity, {"value": (1, 2.5), "n": 3})
    assert out == {"value": [1, 2.5], "n": 3}  # the plain-JSON form, as a reused one
    doc = json.loads((tmp_path / "runs" / "run.json").read_text())
    assert doc["schema"] == RESULT_SCHEMA and doc["identity"] == {"spec_sha256": "a" * 64, "seed": [1, 2], "x": 0.1}
    assert ResultStore(tmp_path / "runs").load("run", identity) == out
    again = ResultStore(tmp_path / "runs")
    assert again.load("run", {**identity, "spec_sha256": "b" * 64}) is None  # another spec
    assert again.load("run", {**identity, "x": 0.1 + 1e-15}) is None  # exactly, not nearly
    assert again.load("run", {k: v for k, v in identity.items() if k != "x"}) is None
    assert again.load("missing", identity) is None
    assert (again.reused, again.stale) == (0, 3)
    assert ResultStore(tmp_path / "runs", fresh=True).load("run", identity) is None  # --fresh


@pytest.mark.parametrize("text", ["{\"schema\": \"lfdpipe.sweep-result/1\", \"identity\":", "[1, 2]", "\xff\xfe",
                                  "{\"schema\": \"other/1\", \"identity\": {}, \"result\": 1}"])
def test_a_corrupted_or_foreign_file_is_not_reused(tmp_path, text, caplog):
    path = tmp_path / "run.json"
    path.write_bytes(text.encode("latin-1"))
    store = ResultStore(tmp_path)
    assert store.load("run", {}) is None and store.stale == 1
    assert str(path) in caplog.text


def test_a_killed_sweep_resumes_with_the_results_of_an_uninterrupted_one(tmp_path):
    whole = run_resumable(operator.mul, _calls(), label="t", store=ResultStore(tmp_path / "whole"), keys=_keys())
    assert whole == [k * (k + 1) for k in range(6)]

    seen = []

    def kill_after_3(k, result):
        seen.append(k)
        if len(seen) == 3:
            raise Killed

    with pytest.raises(Killed):
        run_resumable(operator.mul, _calls(), label="t", store=ResultStore(tmp_path / "cut"), keys=_keys(),
                      on_result=kill_after_3)
    assert len(list((tmp_path / "cut").glob("*.json"))) == 3 and not list((tmp_path / "cut").glob("*.tmp"))
    store = ResultStore(tmp_path / "cut")
    resumed = []
    assert run_resumable(operator.mul, _calls(), label="t", store=store, keys=_keys(), jobs=2,
                         on_result=lambda k, r: resumed.append(k)) == whole
    assert store.reused == 3 and sorted(resumed) == sorted(set(range(6)) - set(seen))
    other = ResultStore(tmp_path / "cut")  # the same calls of another spec: nothing reused
    assert run_resumable(operator.mul, _calls(), label="t", store=other, keys=_keys(spec="b" * 64)) == whole
    assert (other.reused, other.stale) == (0, 6)


def _maybe_fail(k: int) -> int:
    if k == 1:
        raise ValueError("boom")
    return k


def test_stand_ins_and_unkept_results_are_not_stored(tmp_path):
    store = ResultStore(tmp_path)
    out = run_resumable(_maybe_fail, [(k,) for k in range(4)], label="t", store=store, keys=_keys(4),
                        keep=lambda r: r != 2, on_error=lambda k, exc: f"failed: {exc}")
    assert out == [0, "failed: boom", 2, 3]
    assert sorted(p.stem for p in tmp_path.glob("*.json")) == ["call_00", "call_03"]
    with pytest.raises(ValueError, match="one .name, identity. key per call"):
        run_resumable(_maybe_fail, [(0,)], label="t", store=store, keys=[])
    assert run_resumable(operator.mul, _calls(2), label="t") == [0, 2]  # no store: run_all


def test_the_environment_names_the_code_and_the_versions():
    env = environment("lfdpipe.evaluate.generalization")
    assert len(env["code_sha256"]) == 64 and env["lfdpipe"] and set(env["packages"]) == {"numpy", "mujoco"}
    assert environment("lfdpipe.parallel")["code_sha256"] != env["code_sha256"]
    env["lfdpipe"] = "changed"  # a copy: the cached value stays
    assert environment("lfdpipe.evaluate.generalization")["lfdpipe"] != "changed"


# --------------------------------------------------------------------------- lfdpipe.cluster


def test_no_scheduler_is_no_executor():
    with executor_for(None) as executor:
        assert executor is None


@pytest.mark.parametrize(("address", "match"), [
    ("localhost", r"^--scheduler localhost: not a Dask scheduler address \(missing port number"),
    ("nope://h:1", r"^--scheduler nope://h:1: not a Dask scheduler address \(unknown address scheme 'nope'"),
    ("tcp://h:port", r"^--scheduler tcp://h:port: not a Dask scheduler address"),
])
def test_a_malformed_address_is_a_one_line_error_at_once(address, match):
    with pytest.raises(ClusterError, match=match) as exc:
        with executor_for(address):
            pass
    assert "\n" not in str(exc.value)


def test_an_executor_on_a_cluster_runs_the_calls_of_a_local_pool(dask_scheduler):
    calls = [(float(k),) for k in range(8)]
    with executor_for(dask_scheduler) as executor:
        assert executor is not None
        on_cluster = run_all(math.sqrt, calls, label="t", executor=executor)
    assert on_cluster == run_all(math.sqrt, calls, label="t", jobs=2)


def test_tasks_cancelled_by_the_cluster_are_one_cluster_error(dask_scheduler):
    """What a lost scheduler does to the block (measured: every pending future is cancelled at once)."""
    from concurrent.futures import CancelledError

    with pytest.raises(ClusterError, match=rf"^--scheduler {dask_scheduler}: the Dask cluster cancelled the tasks"):
        with executor_for(dask_scheduler):
            raise CancelledError()


def test_the_cli_drops_dasks_log_records_unless_verbose():
    import logging

    from lfdpipe.cli import _not_dask

    def record(name, level):
        return logging.LogRecord(name, level, __file__, 1, "m", None, None)

    assert not _not_dask(record("distributed.scheduler", logging.INFO))
    assert not _not_dask(record("distributed.client", logging.ERROR))
    assert not _not_dask(record("tornado.application", logging.ERROR))
    assert _not_dask(record("distributed", logging.CRITICAL))
    assert _not_dask(record("lfdpipe.sweep", logging.INFO)) and _not_dask(record("distributedish", logging.INFO))
