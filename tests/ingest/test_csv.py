"""CSV ingest: column mapping, units, tool-frame wrenches, bad files."""

import numpy as np
import pandas as pd
import pytest

from lfdpipe.config import load_config
from lfdpipe.errors import InputError
from lfdpipe.ingest import ingest_file

from conftest import rotation_about_z, write_pipeline

CSV_INGEST = """
    [ingest]
    rate_hz = 100
    max_gap_s = 0.5
    [ingest.ee]
    wrench_frame = "{frame}"
    [ingest.objects.cup]
    [ingest.csv]
    time_column = "stamp_ms"
    time_scale = 0.001
    position_scale = 0.001
    [ingest.csv.columns]
    ee_pos_x = "X"
    ee_quat_w = "qw"
    ee_quat_x = "qx"
    ee_quat_y = "qy"
    ee_quat_z = "qz"
    cup_pos_x = "cupX"
"""


def write_csv(path, n=300, rate=50.0, spin=1.0, force_local=(5.0, 0.0, 0.0)):
    """A demo rotating about z at ``spin`` rad/s, holding a constant force in the EE frame."""
    t = np.arange(n) / rate
    q = rotation_about_z(spin * t)
    df = pd.DataFrame({
        "stamp_ms": 1000 * (t + 17.0),  # an arbitrary clock origin
        "X": 1000 * 0.1 * t, "ee_pos_y": 0.2 + 0 * t, "ee_pos_z": 0.3 + 0 * t,
        "qx": q[:, 1], "qy": q[:, 2], "qz": q[:, 3], "qw": q[:, 0],
        "ee_force_x": force_local[0], "ee_force_y": force_local[1], "ee_force_z": force_local[2],
        "ee_torque_x": 0.0, "ee_torque_y": 0.0, "ee_torque_z": 0.5,
        "cupX": 1000 * 0.4 + 0 * t, "cup_pos_y": 0.0, "cup_pos_z": 0.0,
        "cup_quat_w": 1.0, "cup_quat_x": 0.0, "cup_quat_y": 0.0, "cup_quat_z": 0.0,
    })
    df.to_csv(path, index=False)
    return df


@pytest.fixture
def cfg_for(tmp_path):
    def make(frame="ee"):
        return load_config(write_pipeline(tmp_path, CSV_INGEST.format(frame=frame))).ingest
    return make


def test_csv_maps_columns_scales_units_and_resamples(tmp_path, cfg_for):
    write_csv(tmp_path / "demo_a.csv")
    demo = ingest_file(tmp_path / "demo_a.csv", cfg_for("base"))
    assert demo.demo_id == "demo_a" and demo.object_names == ("cup",)
    assert demo.n_steps == 599 and demo.rate_hz == pytest.approx(100.0)  # 5.98 s at 100 Hz
    np.testing.assert_allclose(demo.ee_pos[:, 0], 0.1 * demo.t, atol=1e-12)  # mm → m
    np.testing.assert_allclose(demo.objects["cup"].pos[:, 0], 0.4)
    np.testing.assert_allclose(demo.ee_quat, rotation_about_z(demo.t), atol=1e-12)  # (w, x, y, z)
    np.testing.assert_allclose(demo.ee_force, [[5.0, 0, 0]] * demo.n_steps)  # kept in base
    assert demo.meta["t0_s"] == pytest.approx(17.0)
    assert demo.meta["source"]["format"] == "csv" and len(demo.meta["source"]["sha256"]) == 64


def test_tool_frame_wrench_is_rotated_into_base(tmp_path, cfg_for):
    write_csv(tmp_path / "d.csv")
    demo = ingest_file(tmp_path / "d.csv", cfg_for("ee"))
    # A force of 5 N along the EE x axis, EE rotating about z at 1 rad/s: in base it turns with it.
    expected = 5.0 * np.column_stack([np.cos(demo.t), np.sin(demo.t), 0 * demo.t])
    np.testing.assert_allclose(demo.ee_force, expected, atol=1e-9)
    np.testing.assert_allclose(demo.ee_torque[:, 2], 0.5, atol=1e-12)  # about z: unchanged


@pytest.mark.parametrize("mutate, message", [
    (lambda df: df.drop(columns=["qw"]),
     r"missing column 'qw' \(mapped by ingest.csv.columns.ee_quat_w\); columns present: stamp_ms, X"),
    (lambda df: df.drop(columns=["ee_force_z"]),
     r"missing column 'ee_force_z' \(contract field ee_force_z; map it with ingest.csv.columns.ee_force_z\)"),
    (lambda df: df.drop(columns=["stamp_ms"]), r"missing column 'stamp_ms' \(ingest.csv.time_column\)"),
    (lambda df: df.assign(ee_force_x=["x"] + [1.0] * (len(df) - 1)),
     r"column 'ee_force_x': non-numeric value 'x' in data row 1"),
    (lambda df: df.iloc[:0], r"no data rows after the header"),
    (lambda df: df.assign(cupX=np.where(np.arange(len(df)) > 100, np.nan, 400.0)),
     r"columns cupX,cup_pos_y,cup_pos_z,cup_quat_w,cup_quat_x,cup_quat_y,cup_quat_z: dropout of 3.980 s at t=2.000 s is longer than max_gap_s=0.5 s"),
])
def test_bad_csv_gives_one_line_error_naming_file_and_field(tmp_path, cfg_for, mutate, message):
    df = write_csv(tmp_path / "bad.csv")
    mutate(df).to_csv(tmp_path / "bad.csv", index=False)
    with pytest.raises(InputError, match=message) as info:
        ingest_file(tmp_path / "bad.csv", cfg_for())
    assert str(info.value).startswith(str(tmp_path / "bad.csv") + ": ")
    assert "\n" not in str(info.value)


def test_empty_csv_file(tmp_path, cfg_for):
    (tmp_path / "empty.csv").write_text("")
    with pytest.raises(InputError, match=r"empty.csv: empty file"):
        ingest_file(tmp_path / "empty.csv", cfg_for())


def test_input_is_not_modified(tmp_path, cfg_for):
    write_csv(tmp_path / "d.csv")
    before = (tmp_path / "d.csv").read_bytes()
    ingest_file(tmp_path / "d.csv", cfg_for())
    assert (tmp_path / "d.csv").read_bytes() == before
