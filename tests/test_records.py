"""Contract tests for the Demo / DemoSet record and its Parquet form."""

import json

import numpy as np
import pyarrow.parquet as pq
import pytest

from lfdpipe.errors import InputError
from lfdpipe.io import load_demo, load_demoset, save_demo, save_demoset
from lfdpipe.records import Demo, DemoSet, ObjectTrack

from conftest import rotation_about_z


def make_demo(demo_id="demo_00", n=50, rate=100.0, seed=0, objects=("grater",)):
    rng = np.random.default_rng(seed)
    t = np.arange(n) / rate
    quat = rotation_about_z(np.linspace(0, 1, n))
    return Demo(
        demo_id=demo_id, t=t, ee_pos=rng.normal(size=(n, 3)), ee_quat=quat,
        ee_force=rng.normal(size=(n, 3)), ee_torque=rng.normal(size=(n, 3)),
        objects={o: ObjectTrack(pos=rng.normal(size=(n, 3)), quat=quat[::-1].copy()) for o in objects},
        meta={"source": {"path": "/x.mcap", "sha256": "ab"}, "rate_hz": rate},
    )


def test_demo_round_trips_through_parquet(tmp_path):
    demo = make_demo()
    path = save_demo(tmp_path / "demo_00.parquet", demo)
    back = load_demo(path)
    assert back.demo_id == demo.demo_id and back.object_names == ("grater",)
    for name, col in demo.columns().items():
        np.testing.assert_array_equal(back.columns()[name], col)
    assert back.meta["source"] == {"path": "/x.mcap", "sha256": "ab"}
    assert back.meta["schema"] == "lfdpipe.demo/1"
    # The Parquet file is readable outside lfdpipe: float64 columns and JSON key-value metadata.
    table = pq.read_table(path)
    assert table.column_names[:5] == ["t", "ee_pos_x", "ee_pos_y", "ee_pos_z", "ee_quat_w"]
    assert all(str(f.type) == "double" for f in table.schema)
    assert json.loads(table.schema.metadata[b"lfdpipe"])["demo_id"] == "demo_00"


def test_demoset_round_trip_sorted_by_id(tmp_path):
    ds = DemoSet((make_demo("b", seed=1), make_demo("a", seed=2)))
    assert ds.ids == ("a", "b")
    save_demoset(tmp_path, ds)
    back = load_demoset(tmp_path)
    assert back.ids == ("a", "b") and back.rate_hz == pytest.approx(100.0)
    np.testing.assert_array_equal(back["b"].ee_force, ds["b"].ee_force)


@pytest.mark.parametrize("change, message", [
    (dict(ee_pos=np.zeros((49, 3))), r"field ee_pos: expected shape \(n, 3\) with n=50"),
    (dict(ee_quat=np.tile([1.0, 0.1, 0, 0], (50, 1))), r"field ee_quat: quaternion at sample 0 has norm"),
    (dict(ee_force=np.full((50, 3), np.nan)), r"field ee_force: non-finite value at sample 0"),
    (dict(t=np.arange(50) / 100.0 + 1.0), r"field t: expected the first sample at 0 s"),
    (dict(t=np.zeros(50)), r"field t: expected strictly increasing times"),
])
def test_demo_validation_names_the_field(change, message):
    base = make_demo()
    kwargs = dict(demo_id="d", t=base.t, ee_pos=base.ee_pos, ee_quat=base.ee_quat, ee_force=base.ee_force,
                  ee_torque=base.ee_torque)
    kwargs.update(change)
    with pytest.raises(InputError, match=message):
        Demo(**kwargs)


def test_demoset_rejects_mixed_objects_rates_and_duplicates():
    with pytest.raises(InputError, match="appears more than once"):
        DemoSet((make_demo("a"), make_demo("a")))
    with pytest.raises(InputError, match="tracks objects"):
        DemoSet((make_demo("a"), make_demo("b", objects=("bowl",))))
    with pytest.raises(InputError, match="sampled at 50 Hz"):
        DemoSet((make_demo("a"), make_demo("b", rate=50.0)))


def test_load_errors_name_the_file(tmp_path):
    with pytest.raises(InputError, match="dataset folder not found"):
        load_demoset(tmp_path / "none")
    (tmp_path / "x.parquet").write_bytes(b"not parquet")
    with pytest.raises(InputError, match=r"x.parquet: not a readable Parquet file"):
        load_demo(tmp_path / "x.parquet")


def test_atomic_write_leaves_no_temp_files(tmp_path):
    save_demo(tmp_path / "d.parquet", make_demo())
    save_demo(tmp_path / "d.parquet", make_demo(seed=3))
    assert [p.name for p in tmp_path.iterdir()] == ["d.parquet"]
