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
    ("[ingest.objects.cup]\nsymmetry = 'radial'\n",
     r"ingest.objects.cup.symmetry: expected one of 'none', 'axial', got 'radial'"),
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


ARMS = """
[ingest.arms.right]
pose_topic = "/lwr_right/ee_pose"
wrench_topic = "/lwr_right/ee_wrench"
tcp_topic = "/tf_static"
tcp_frame = "right_tcp"
[ingest.arms.left]
pose_topic = "/lwr_left/ee_pose"
force = false
[ingest.objects.bowl]
topic = "/optitrack/bowl"
"""


def test_arms_parse_in_file_order_with_the_keys_of_ingest_ee(tmp_path):
    from lfdpipe.config import ArmConfig, EeConfig, IngestConfig

    ing = parse_config(PIPELINE + ARMS, Path("p.toml"), base_dir=tmp_path).ingest
    assert ing.arm_names == ("right", "left") and ing.multi_arm and ing.object_names == ("bowl",)
    right, left = ing.arms
    assert isinstance(right, ArmConfig) and isinstance(right, EeConfig)
    assert right.tcp_frame == "right_tcp" and right.variable_groups == ("pose", "force", "torque")
    assert left.variable_groups == ("pose",) and ing.arm("left") is left
    assert {f.name for f in config_keys(ArmConfig)} == {f.name for f in config_keys(EeConfig)}
    plain = ing.to_dict()  # what the artifacts' metadata holds: the arms, not the unused [ingest.ee]
    assert "ee" not in plain and list(plain["arms"]) == ["right", "left"]
    assert IngestConfig.from_dict(plain) == ing
    single = parse_config(PIPELINE + MCAP_INGEST, Path("p.toml"), base_dir=tmp_path).ingest
    assert single.arm_names == () and not single.multi_arm
    assert "arms" not in single.to_dict() and "ee" in single.to_dict()  # single-arm artifacts as before


def config_keys(cls):
    from lfdpipe.config import keys

    return keys(cls)


@pytest.mark.parametrize("extra, message", [
    (ARMS + "[ingest.ee]\npose_topic = '/x'\n",
     r"p.toml: \[ingest.ee\] and \[ingest.arms\] are both given: a recording has one end effector"),
    ("[ingest.arms.right]\npose_topic = '/x'\n",
     r"p.toml: \[ingest.arms\] expected at least 2 arms, got 1 \('right'\); one arm is \[ingest.ee\]$"),
    (ARMS + "[ingest.objects.left]\ntopic = '/y'\n", r"\[ingest.objects.left\] has the name of arm \[ingest.arms.left\]"),
    (ARMS + "[ingest.objects.right_ee]\ntopic = '/y'\n", r"\[ingest.objects.right_ee\]: object names may not begin"
                                                         r" with 'right_ee'"),
    (ARMS + "[ingest.arms.ee]\npose_topic = '/y'\n", r"\[ingest.arms.ee\]: arm names must be lower-case letters,"
                                                     r" digits and '_' and not one of \['base', 'ee', 't'\], got 'ee'"),
    (ARMS + "[ingest.arms.Third]\n", r"\[ingest.arms.Third\]: arm names must be lower-case"),
    (ARMS + "[ingest.arms.third]\nwrench_topc = '/w'\n",
     r"\[ingest.arms.third\] unknown key 'wrench_topc' .*did you mean 'wrench_topic'\?"),
    (ARMS + "[ingest.arms.third]\nforce = false\ntorque = true\n",
     r"ingest.arms.third.torque: torque = true needs force = true"),
    (ARMS + "[ingest.csv.columns]\nleft_ee_force_x = 'f'\n",
     r"\[ingest.csv.columns\] left_ee_force_x is mapped, but \[ingest.arms.left\] force = false"),
    (ARMS + "[ingest.csv.columns]\nee_pos_x = 'x'\n",
     r"\[ingest.csv.columns\] unknown contract field 'ee_pos_x' \(expected <arm>_ee_pos_x..z.* for arms"
     r" \['right', 'left'\]"),
])
def test_arm_errors_are_one_line_naming_the_key(tmp_path, extra, message):
    with pytest.raises(ConfigError, match=message) as exc:
        parse_config(PIPELINE + extra, Path("p.toml"), base_dir=tmp_path)
    assert "\n" not in str(exc.value)
