from pathlib import Path

import pytest

from lfdpipe.config import contract_fields, load_config, parse_config
from lfdpipe.errors import ConfigError

from conftest import MCAP_INGEST, write_pipeline

PIPELINE = """
[pipeline]
name = "grating"
raw = "data/raw/grating"
work = "data/interim/grating"
processed = "/abs/processed"
reports = "reports/grating"
"""


def test_mcap_ingest_section_parses_rate_topics_and_frames_exactly(tmp_path):
    cfg = load_config(write_pipeline(tmp_path, MCAP_INGEST))
    ing = cfg.ingest
    assert ing.rate_hz == 100.0 and ing.time_source == "header" and ing.max_gap_s == 0.5
    assert ing.ee.pose_topic == "/lwr/ee_pose" and ing.ee.wrench_frame == "base"
    assert ing.object_names == ("grater", "bowl")
    assert ing.objects[1].topic == "/tf" and ing.objects[1].child_frame == "bowl"


def test_relative_paths_resolve_against_working_dir_absolute_stay(tmp_path):
    cfg = parse_config(PIPELINE, Path("p.toml"), base_dir=tmp_path)
    assert cfg.pipeline.raw == tmp_path / "data/raw/grating"
    assert cfg.pipeline.demos == tmp_path / "data/interim/grating/demos"
    assert cfg.pipeline.processed == Path("/abs/processed")


@pytest.mark.parametrize("extra, message", [
    ("[ingest]\nrate_hz = 100\nrate = 3\n", r"p.toml: \[ingest\] unknown key 'rate'"),
    ("[ingest.ee]\nwrench_topc = 'x'\n", r"unknown key 'wrench_topc' .*did you mean 'wrench_topic'\?"),
    ("[ingest.ee]\nwrench_frame = 'tool'\n", r"ingest.ee.wrench_frame: expected one of 'base', 'ee', got 'tool'"),
    ("[ingest]\nrate_hz = 'fast'\n", r"ingest.rate_hz: expected a number, got 'fast'"),
    ("[ingest]\nrate_hz = -5\n", r"ingest.rate_hz: expected a positive number"),
    ("[ingest]\ntime_source = 'wall'\n", r"ingest.time_source: expected one of 'header', 'log'"),
    ("[ingest.objects.Grater]\ntopic = 'x'\n", r"object names must be lower-case"),
    ("[ingest.objects.ee]\ntopic = 'x'\n", r"object names must be .* not one of"),
    ("[ingest.csv.columns]\nee_force_w = 'f'\n", r"unknown contract field 'ee_force_w'"),
    ("[ingest]\nlowpass_cutoff_ratio = 0.7\n", r"expected a number in \(0, 0.5\)"),
    ("[ingets]\nx = 1\n", r"unknown section \[ingets\].*did you mean '\[ingest\]'\?"),
    ("[ingest]\ninclude = 'x'\n", r"ingest.include: expected a list"),
    ("[align]\nanchors = 'contacts'\n", r"align.anchors: expected 'contact' or 'none', got 'contacts'.*did you mean 'contact'"),
    ("[align]\ncontact_fraction = 1.5\n", r"align.contact_fraction: expected a fraction between 0 and 1"),
    ("[criteria]\nmin_axis_ratio = -1\n", r"criteria.min_axis_ratio: expected a number in \[0, 1\]"),
    ("[fit]\nmotion_components = 0\n", r"fit.motion_components: expected an integer >= 1, got 0"),
    ("[fit]\nbase_stiffness = [1, 2]\n", r"fit.base_stiffness: expected 3 non-negative numbers \(N/m\)"),
    ("[fit]\nobjective = 'l2'\n", r"fit.objective: expected one of 'likelihood', 'mse', got 'l2'"),
    ("[fit]\nstiffness_min = 2.0\n", r"fit.stiffness_min/stiffness_max: expected 0 <= min < max"),
    ("[fit]\nseeds = 1\n", r"\[fit\] unknown key 'seeds'.*did you mean 'seed'"),
])
def test_bad_keys_name_the_key_and_what_was_expected(tmp_path, extra, message):
    with pytest.raises(ConfigError, match=message):
        parse_config(PIPELINE + extra, Path("p.toml"), base_dir=tmp_path)


def test_missing_pipeline_key_and_bad_toml(tmp_path):
    with pytest.raises(ConfigError, match=r"\[pipeline\] missing key 'reports'"):
        parse_config(PIPELINE.replace('reports = "reports/grating"', ""), Path("p.toml"))
    with pytest.raises(ConfigError, match="not valid TOML"):
        parse_config("[pipeline\n", Path("p.toml"))
    with pytest.raises(ConfigError, match="pipeline file not found"):
        load_config(tmp_path / "nope.toml")


def test_csv_column_mapping_accepts_object_fields(tmp_path):
    cfg = parse_config(PIPELINE + "[ingest.objects.bowl]\n[ingest.csv.columns]\nbowl_pos_x = 'bx'\n",
                       Path("p.toml"), base_dir=tmp_path)
    assert cfg.ingest.csv.columns == {"bowl_pos_x": "bx"}


def test_contract_fields_order():
    cols = contract_fields(("grater",))
    assert cols[:4] == ["t", "ee_pos_x", "ee_pos_y", "ee_pos_z"]
    assert cols[4:8] == ["ee_quat_w", "ee_quat_x", "ee_quat_y", "ee_quat_z"]
    assert cols[-4:] == ["grater_quat_w", "grater_quat_x", "grater_quat_y", "grater_quat_z"]
    assert len(cols) == 1 + 13 + 7
