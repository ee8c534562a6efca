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


# ---------------------------------------------------------------------------
# Several arms


def make_multiarm(demo_id="stir_00", n=40, rate=100.0, seed=0, left_force=False, objects=("bowl",)):
    from lfdpipe.records import ArmTrack, MultiArmDemo

    rng = np.random.default_rng(seed)
    quat = rotation_about_z(np.linspace(0, 1, n))
    right = ArmTrack(pos=rng.normal(size=(n, 3)), quat=quat, force=rng.normal(size=(n, 3)),
                     torque=rng.normal(size=(n, 3)))
    left = ArmTrack(pos=rng.normal(size=(n, 3)), quat=quat[::-1].copy(),
                    force=rng.normal(size=(n, 3)) if left_force else None)
    return MultiArmDemo(demo_id=demo_id, t=np.arange(n) / rate, arms={"right": right, "left": left},
                        objects={o: ObjectTrack(pos=rng.normal(size=(n, 3)), quat=quat) for o in objects},
                        meta={"tcp": {"right": {"offset_m": [0, 0, 0.15]}, "left": {"offset_m": [0, 0, 0.1]}},
                              "wrench_frame_recorded": {"right": "base", "left": None}, "rate_hz": rate})


def test_multiarm_demo_columns_are_arm_prefixed_and_round_trip(tmp_path):
    from lfdpipe.io import load_any_demo
    from lfdpipe.records import MultiArmDemo, multiarm_contract_fields

    demo = make_multiarm()
    assert dict(demo.variable_groups) == {"right": ("pose", "force", "torque"), "left": ("pose",)}
    cols = demo.columns()
    assert list(cols) == multiarm_contract_fields(("right", "left"), ("bowl",), demo.variable_groups)
    assert list(cols)[:8] == ["t", "right_ee_pos_x", "right_ee_pos_y", "right_ee_pos_z", "right_ee_quat_w",
                              "right_ee_quat_x", "right_ee_quat_y", "right_ee_quat_z"]
    assert "left_ee_force_x" not in cols and list(cols)[-7] == "bowl_pos_x"
    again = MultiArmDemo.from_columns("stir_00", cols, ("right", "left"), ("bowl",))  # groups inferred
    assert dict(again.variable_groups) == dict(demo.variable_groups)
    path = save_demo(tmp_path / "stir_00.parquet", demo)
    back = load_any_demo(path)
    assert back.arm_names == ("right", "left") and back.meta["tcp"] == demo.meta["tcp"]
    for arm in ("right", "left"):
        for name in ("pos", "quat", "force", "torque"):
            a, b = getattr(back.arms[arm], name), getattr(demo.arms[arm], name)
            assert (a is None and b is None) or np.array_equal(a, b)
    with pytest.raises(InputError, match=r"stir_00.parquet: a multi-arm demonstration \(arms right, left;"
                                         r" lfdpipe.demo/2\): multi-arm recordings are ingested, but `lfdpipe fit`"):
        load_demo(path, stage="fit")


def test_the_single_arm_view_has_the_other_arm_as_an_object():
    demo = make_multiarm(left_force=True)
    view = demo.arm("right")
    assert isinstance(view, Demo) and view.demo_id == "stir_00"
    assert view.object_names == ("bowl", "left") and view.variable_groups == ("pose", "force", "torque")
    np.testing.assert_array_equal(view.ee_pos, demo.arms["right"].pos)
    np.testing.assert_array_equal(view.ee_force, demo.arms["right"].force)
    np.testing.assert_array_equal(view.objects["left"].pos, demo.arms["left"].pos)
    np.testing.assert_array_equal(view.objects["left"].quat, demo.arms["left"].quat)
    np.testing.assert_array_equal(view.objects["bowl"].pos, demo.objects["bowl"].pos)
    assert np.shares_memory(view.ee_pos, demo.arms["right"].pos)  # a view: nothing copied
    assert np.shares_memory(view.objects["left"].quat, demo.arms["left"].quat)
    assert view.meta["arm"] == "right" and view.meta["other_arms"] == ["left"]
    assert view.meta["tcp"] == {"offset_m": [0, 0, 0.15]} and view.meta["wrench_frame_recorded"] == "base"
    left = demo.arm("left", with_other_arms=False)
    assert left.object_names == ("bowl",) and left.variable_groups == ("pose", "force")
    assert left.meta["tcp"] == {"offset_m": [0, 0, 0.1]} and left.meta["other_arms"] == []
    with pytest.raises(KeyError, match="no arm 'middle' \\(arms: right, left\\)"):
        demo.arm("middle")


@pytest.mark.parametrize("change, message", [
    (lambda kw: kw["arms"].pop("left"), r"arms: expected at least 2 arms"),
    (lambda kw: kw["arms"].update(left=kw["arms"]["left"].__class__(np.zeros((40, 2)), kw["arms"]["left"].quat)),
     r"field left_ee_pos: expected shape \(n, 3\)"),
    (lambda kw: kw["arms"].update(left=kw["arms"]["left"].__class__(kw["arms"]["left"].pos, 2 * kw["arms"]["left"].quat)),
     r"field left_ee_quat: quaternion at sample 0 has norm"),
    (lambda kw: kw["arms"].update(left=kw["arms"]["left"].__class__(kw["arms"]["left"].pos, kw["arms"]["left"].quat,
                                                                    None, np.zeros((40, 3)))),
     r"field left_ee_torque: given without left_ee_force"),
    (lambda kw: kw["arms"].update(bowl=kw["arms"]["left"]), r"arms: arm 'bowl' has the name of a tracked object"),
    (lambda kw: kw["arms"].update(ee=kw["arms"]["left"]), r"arm names must be lower-case .* got 'ee'"),
    (lambda kw: kw["objects"].update(left_ee=kw["objects"]["bowl"]),
     r"objects: object 'left_ee' would collide with the columns of arm 'left'"),
])
def test_multiarm_validation_names_the_arm_field(change, message):
    from lfdpipe.records import MultiArmDemo

    d = make_multiarm()
    kw = {"demo_id": d.demo_id, "t": d.t, "arms": dict(d.arms), "objects": dict(d.objects)}
    change(kw)
    with pytest.raises(InputError, match=message):
        MultiArmDemo(**kw)


def test_multiarm_from_columns_names_the_missing_arm_column():
    from lfdpipe.records import MultiArmDemo

    cols = make_multiarm().columns()
    del cols["right_ee_force_y"]
    with pytest.raises(InputError, match=r"missing column 'right_ee_force_y' .*variable group 'force' is all of"
                                         r" right_ee_force_x, right_ee_force_y, right_ee_force_z or none"):
        MultiArmDemo.from_columns("d", cols, ("right", "left"), ("bowl",))
    with pytest.raises(InputError, match=r"column 'right_ee_torque_x' of variable group 'torque' is present, but the"
                                         r" metadata's variable_groups of arm 'right' \['pose', 'force'\]"):
        MultiArmDemo.from_columns("d", make_multiarm().columns(), ("right", "left"), ("bowl",),
                                  groups={"right": ["pose", "force"], "left": ["pose"]})


def test_multiarm_demoset_checks_arms_groups_and_gives_single_arm_sets():
    from lfdpipe.records import MultiArmDemo, MultiArmDemoSet

    a, b = make_multiarm("a"), make_multiarm("b", seed=1, n=55)
    ds = MultiArmDemoSet((b, a), source="demos")
    assert ds.ids == ("a", "b") and ds.arm_names == ("right", "left") and ds.object_names == ("bowl",)
    right = ds.arm("right")
    assert isinstance(right, DemoSet) and right.ids == ("a", "b") and right.object_names == ("bowl", "left")
    assert right.variable_groups == ("pose", "force", "torque")
    with pytest.raises(InputError, match=r"demo 'b' has variable groups \['pose', 'force'\] for arm 'left', but 'a'"
                                         r" has \['pose'\] .*\[ingest.arms.left\] force/torque"):
        MultiArmDemoSet((a, make_multiarm("b", left_force=True)))
    swapped = MultiArmDemo("b", b.t, {"left": b.arms["left"], "right": b.arms["right"]}, b.objects)
    with pytest.raises(InputError, match=r"demo 'b' has arms \['left', 'right'\], but 'a' has \['right', 'left'\]"):
        MultiArmDemoSet((a, swapped))
    with pytest.raises(InputError, match=r"demo_id 'a' appears more than once"):
        MultiArmDemoSet((a, make_multiarm("a", seed=2)))
    with pytest.raises(InputError, match=r"tracks objects"):
        MultiArmDemoSet((a, make_multiarm("b", objects=())))
