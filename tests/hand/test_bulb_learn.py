"""The bulb learning end to end on synthetic series: the spec, its schema, its checks."""

import copy
import json
import math

import numpy as np
import pytest

from lfdpipe.errors import InputError
from lfdpipe.hand.bulb import BULB_SCHEMA, BulbLearnParams, BulbSeries, learn_bulb, load_bulb_spec, spec_problems
from lfdpipe.hand.impedance import StiffnessSchedule

TRUE = StiffnessSchedule(0.057, 0.229, 0.8)


def _series(seed: int, demo_id: str) -> BulbSeries:
    """A demonstration-like series: grasps of 4 holds each; per hold the reference steps, K = TRUE(φ) is held,
    the frame relaxes towards the reference, ``f = K (x_r − x)`` (+ noise); the bulb turns 1.4 times the frame."""
    rng = np.random.default_rng(seed)
    rate = 240.0
    x_all, f_all, bulb_all, segs = [], [], [], []
    bulb = 0.0
    n = 0
    while bulb < 2 * math.pi:
        start = n
        x = 0.0
        for _ in range(4):
            phi = min(bulb / (2 * math.pi), 1.0)
            k = TRUE(phi)
            xr = x + 0.01 / k + math.radians(rng.uniform(5, 12))
            lag0, tau = xr - x, rng.uniform(0.02, 0.05) * rate
            for i in range(60):
                xi = xr - lag0 * math.exp(-i / tau)
                bulb += 1.4 * (xi - x)
                x = xi
                x_all.append(xi)
                f_all.append(k * (xr - xi) + rng.normal(0, 1e-4))
                bulb_all.append(bulb)
                n += 1
        segs.append((start, n))
    bulb_arr = np.array(bulb_all)
    phi = 1.0 - (bulb_arr[-1] - bulb_arr) / (2 * math.pi)
    return BulbSeries(demo_id=demo_id, t=np.arange(n) / rate, phi=phi, x=np.array(x_all), f=np.array(f_all),
                      bulb=bulb_arr, segments=tuple(segs), rate_hz=rate)


@pytest.fixture(scope="module")
def learned():
    demos = [_series(s, f"bulb-screw-{s:03d}") for s in range(3)]
    return learn_bulb(demos, BulbLearnParams(window_s=0.1, stride_s=0.05))


def test_the_spec_recovers_the_schedule_and_validates(learned):
    spec, table = learned
    assert spec["schema"] == BULB_SCHEMA
    assert spec_problems(spec) == []
    st = spec["stiffness"]
    assert st["phi_break"] == pytest.approx(0.8, abs=0.05)
    assert st["k_start"] == pytest.approx(0.057, rel=0.05)
    assert st["k_end"] == pytest.approx(0.229, rel=0.15)
    assert spec["executor"]["rolling_ratio"] == pytest.approx(1.4, rel=1e-6)
    assert len(spec["per_demo"]) == 3 and all(p["windows"] > 10 for p in spec["per_demo"])
    assert np.all(table.r2 >= 0.9)
    json.dumps(spec, allow_nan=False)


def test_learning_is_deterministic(learned):
    again, _ = learn_bulb([_series(s, f"bulb-screw-{s:03d}") for s in range(3)],
                          BulbLearnParams(window_s=0.1, stride_s=0.05))
    assert json.dumps(again, sort_keys=True) == json.dumps(learned[0], sort_keys=True)


def test_a_bad_spec_is_refused_with_the_field(learned, tmp_path):
    spec = copy.deepcopy(learned[0])
    spec["stiffness"]["phi_break"] = 1.5
    p = tmp_path / "bulb.json"
    p.write_text(json.dumps(spec))
    with pytest.raises(InputError, match=r"bulb.json: \$\.stiffness\.phi_break"):
        load_bulb_spec(p)
    spec = copy.deepcopy(learned[0])
    spec["stiffness"]["k_end"] = 2 * spec["learning"]["k_lim"]
    p.write_text(json.dumps(spec))
    with pytest.raises(InputError, match="k_end.*exceeds learning.k_lim"):
        load_bulb_spec(p)
    p.write_text(json.dumps({"schema": "lfdpipe.grasp/1"}))
    with pytest.raises(InputError, match="schema: expected 'lfdpipe.bulb/1'"):
        load_bulb_spec(p)


def test_too_few_windows_is_an_error():
    s = _series(0, "d")
    still = BulbSeries("d", s.t, s.phi, np.zeros_like(s.x), s.f, s.bulb, s.segments, s.rate_hz)
    with pytest.raises(ValueError, match="windows passed"):
        learn_bulb([still])


def test_the_evaluation_provenance_names_version_pipeline_and_spec(learned, monkeypatch, tmp_path):
    from lfdpipe import __version__
    from lfdpipe.config import load_config
    from lfdpipe.evaluate.bulb import evaluation_provenance, strategies_from_spec

    monkeypatch.chdir(tmp_path)
    cfg = load_config(f"{__file__.rsplit('/tests/', 1)[0]}/pipelines/bulb.toml")
    spec_file = tmp_path / "data" / "bulb.json"
    prov = evaluation_provenance(cfg, 4, 7, spec_file, strategies_from_spec(learned[0], cfg.bulb))
    assert prov["lfdpipe_version"] == __version__ and prov["pipeline"].endswith("pipelines/bulb.toml")
    assert prov["input"] == prov["spec"] == "data/bulb.json"  # relative: the report reads the same everywhere
    assert prov["options"]["n"] == prov["n"] == 4 and prov["options"]["seed"] == prov["seed"] == 7
    assert [s["name"] for s in prov["strategies"]][0] == "learned K(φ)"
    json.dumps(prov, allow_nan=False)


def test_the_windows_table_is_checked_when_read(tmp_path):
    from lfdpipe.hand.bulb import WINDOWS_SCHEMA, load_windows
    from lfdpipe.io import write_parquet

    names = ("demo_id", "sample", "t", "phi", "stiffness", "damping", "reference", "lead", "r2")
    cols = {k: (np.array(["d", "d"]) if k == "demo_id" else np.arange(2) if k == "sample" else np.ones(2))
            for k in names}
    p = tmp_path / "bulb_windows.parquet"
    write_parquet(p, cols, {"schema": WINDOWS_SCHEMA})
    assert set(load_windows(p)) == set(names)
    write_parquet(p, {k: v for k, v in cols.items() if k != "reference"}, {"schema": WINDOWS_SCHEMA})
    with pytest.raises(InputError, match=r"bulb_windows.parquet: column 'reference': missing"):
        load_windows(p)
    write_parquet(p, cols, {"schema": "lfdpipe.demo/2"})
    with pytest.raises(InputError, match="metadata schema is 'lfdpipe.demo/2', expected 'lfdpipe.bulb_windows/1'"):
        load_windows(p)
    with pytest.raises(InputError, match="file not found .run `lfdpipe learn bulb` first"):
        load_windows(tmp_path / "none.parquet")
