"""Optional variable groups of the data contract: position-only and force-only recordings.

The EE pose is always required; force and torque are optional ([ingest.ee] force / torque).
Every stage must run on the variables that exist, and absent ones are None, never zeros.
"""

import json
import logging
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from lfdpipe.align import align_demos
from lfdpipe.cli import app
from lfdpipe.config import AlignConfig, contract_fields, load_config, parse_config
from lfdpipe.errors import ConfigError, InputError
from lfdpipe.ingest import ingest_file
from lfdpipe.io import load_demo, load_demoset, save_demo, write_parquet
from lfdpipe.records import Demo, DemoSet
from lfdpipe.synthetic import GRATING_TASK, generate

from conftest import grating_pipeline, rotation_about_z, write_pipeline

FORCE_COLUMNS = ["ee_force_x", "ee_force_y", "ee_force_z"]
TORQUE_COLUMNS = ["ee_torque_x", "ee_torque_y", "ee_torque_z"]


def position_only_pipeline(tmp_path: Path, extra: str = "") -> Path:
    """The grating pipeline file with [ingest.ee] force = false (and ``extra`` appended)."""
    path = grating_pipeline(tmp_path)
    path.write_text(path.read_text().replace("[ingest.ee]", "[ingest.ee]\nforce = false", 1) + extra)
    return path


def run(*args: str) -> tuple[int, str]:
    result = CliRunner().invoke(app, ["-q", *args])
    return result.exit_code, result.stderr


def chain(config: Path, stages=("ingest", "align", "frames", "criteria", "segment", "fit")) -> None:
    for stage in stages:
        code, err = run(*stage.split(), "--config", str(config))
        assert code == 0, (stage, err)


# ---------------------------------------------------------------------------
# Configuration


def test_torque_without_force_is_refused_in_one_line(tmp_path):
    with pytest.raises(ConfigError) as info:
        load_config(write_pipeline(tmp_path, "[ingest.ee]\nforce = false\ntorque = true\n"))
    msg = str(info.value)
    assert "\n" not in msg and msg.startswith(str(tmp_path / "pipeline.toml"))
    assert "ingest.ee.torque: torque = true needs force = true" in msg
    code, err = run("ingest", "--config", str(tmp_path / "pipeline.toml"))
    assert code == 1 and err.strip().startswith("Error: ") and len(err.strip().splitlines()) == 1


def test_groups_from_the_pipeline_file(tmp_path):
    def groups(ee: str):
        return parse_config(f"[pipeline]\nname='t'\nraw='r'\nwork='w'\nprocessed='p'\nreports='q'\n[ingest.ee]\n{ee}",
                            Path("p.toml"), base_dir=tmp_path).ingest.ee.variable_groups

    assert groups("") == ("pose", "force", "torque")
    assert groups("force = false\n") == ("pose",)        # torque follows force by default
    assert groups("torque = false\n") == ("pose", "force")
    with pytest.raises(ConfigError, match=r"\[ingest.csv.columns\] ee_force_x is mapped, but \[ingest.ee\] force = false"):
        parse_config("[pipeline]\nname='t'\nraw='r'\nwork='w'\nprocessed='p'\nreports='q'\n[ingest.ee]\nforce = false\n"
                     "[ingest.csv.columns]\nee_force_x = 'fx'\n", Path("p.toml"))


def test_contract_fields_take_the_groups():
    assert contract_fields((), ("pose",)) == ["t", "ee_pos_x", "ee_pos_y", "ee_pos_z",
                                              "ee_quat_w", "ee_quat_x", "ee_quat_y", "ee_quat_z"]
    assert contract_fields(("cup",), ("pose", "force"))[8:11] == FORCE_COLUMNS
    assert not set(TORQUE_COLUMNS) & set(contract_fields(("cup",), ("pose", "force")))
    assert contract_fields(("cup",)) == contract_fields(("cup",), ("pose", "force", "torque"))
    with pytest.raises(ValueError, match="'torque' needs 'force'"):
        contract_fields((), ("pose", "torque"))


# ---------------------------------------------------------------------------
# The record and its Parquet form


def make_demo(demo_id="d", n=40, force=True, torque=True):
    rng = np.random.default_rng(0)
    return Demo(demo_id=demo_id, t=np.arange(n) / 100.0, ee_pos=rng.normal(size=(n, 3)),
                ee_quat=rotation_about_z(np.linspace(0, 1, n)),
                ee_force=rng.normal(size=(n, 3)) if force else None,
                ee_torque=rng.normal(size=(n, 3)) if torque else None)


def test_position_only_demo_round_trips_without_force_columns(tmp_path):
    demo = make_demo(force=False, torque=False)
    assert demo.variable_groups == ("pose",) and not demo.has_force and not demo.has_torque
    assert demo.ee_force is None and demo.ee_torque is None
    path = save_demo(tmp_path / "d.parquet", demo)
    table = pq.read_table(path)
    assert table.column_names == contract_fields((), ("pose",))
    assert json.loads(table.schema.metadata[b"lfdpipe"])["variable_groups"] == ["pose"]
    back = load_demo(path)
    assert back.ee_force is None and back.ee_torque is None and back.variable_groups == ("pose",)
    force_only = load_demo(save_demo(tmp_path / "f.parquet", make_demo(torque=False)))
    assert force_only.variable_groups == ("pose", "force") and force_only.ee_torque is None


def test_torque_without_force_is_refused_by_the_record():
    with pytest.raises(InputError, match="ee_torque: given without ee_force"):
        make_demo(force=False, torque=True)


def test_a_partially_present_group_names_the_missing_column(tmp_path):
    cols = make_demo().columns()
    del cols["ee_force_y"]
    with pytest.raises(InputError, match=r"missing column 'ee_force_y' .*variable group 'force'"):
        Demo.from_columns("d", cols, ())
    # the same file on disk, without variable_groups in its metadata (groups inferred from the columns)
    write_parquet(tmp_path / "d.parquet", cols, {"schema": "lfdpipe.demo/1", "demo_id": "d", "objects": []})
    with pytest.raises(InputError, match=r"d.parquet: missing column 'ee_force_y'"):
        load_demo(tmp_path / "d.parquet")
    # metadata declaring force while a column is missing
    write_parquet(tmp_path / "e.parquet", cols, {"schema": "lfdpipe.demo/1", "demo_id": "e", "objects": [],
                                                 "variable_groups": ["pose", "force", "torque"]})
    with pytest.raises(InputError, match=r"e.parquet: missing column 'ee_force_y'"):
        load_demo(tmp_path / "e.parquet")


def test_a_dataset_needs_the_same_groups_in_every_demo():
    with pytest.raises(InputError, match=r"demo 'b' has variable groups \['pose'\], but 'a' has"):
        DemoSet((make_demo("a"), make_demo("b", force=False, torque=False)))


# ---------------------------------------------------------------------------
# Ingest


@pytest.fixture(scope="module")
def position_only(tmp_path_factory):
    """A position-only grating dataset (MCAP without a wrench topic), ingested and run through every stage."""
    tmp = tmp_path_factory.mktemp("position_only")
    path = position_only_pipeline(tmp)
    cfg = load_config(path)
    generate(GRATING_TASK, cfg.ingest, n=3, seed=5, out_dir=cfg.pipeline.raw)
    chain(path, ("ingest", "align", "frames", "criteria", "segment", "evaluate segmentation", "figures", "fit"))
    return path, cfg


def test_position_only_mcap_has_no_wrench_topic_and_ingests_without_force_columns(position_only):
    path, cfg = position_only
    from lfdpipe.ros2.scan import scan_mcap

    raw = sorted(cfg.pipeline.raw.glob("*.mcap"))
    assert len(raw) == 3 and "/lwr/ee_wrench" not in scan_mcap(raw[0], set()).types
    for f in sorted(cfg.pipeline.demos.glob("*.parquet")):
        names = pq.read_schema(f).names
        assert not set(FORCE_COLUMNS + TORQUE_COLUMNS) & set(names) and "ee_pos_x" in names
    demos = load_demoset(cfg.pipeline.demos)
    assert demos.variable_groups == ("pose",) and "ee_wrench" not in demos.demos[0].meta["streams"]


def test_position_only_chain_gives_a_valid_spec_without_force(position_only):
    path, cfg = position_only
    code, err = run("fsm", "validate", str(cfg.pipeline.fsm))
    assert code == 0, err
    spec = json.loads(cfg.pipeline.fsm.read_text())
    assert all(s["force"] == [] and [leg["name"] for leg in s["legs"]] == ["reach"] for s in spec["states"])
    assert all(v != "force" for s in spec["states"] for v in s["variables"].values())
    doc = json.loads(cfg.pipeline.segments.read_text())
    assert all(math.isfinite(v) for s in doc["states"] for v in s["lambda"].values())
    assert "force_x" not in pq.read_schema(cfg.pipeline.frames_table).names
    assert (cfg.pipeline.figures / "aligned_frames.png").stat().st_size > 10_000
    assert (cfg.pipeline.reports / "segmentation.md").is_file()


def test_position_only_csv_runs_the_chain(position_only, tmp_path):
    _, mcap_cfg = position_only
    raw = tmp_path / "raw"
    raw.mkdir()
    for demo in load_demoset(mcap_cfg.pipeline.demos):  # CSV exports with pose and object columns only
        pd.DataFrame(demo.columns()).rename(columns={"ee_pos_x": "px"}).to_csv(raw / f"{demo.demo_id}.csv", index=False)
    path = write_pipeline(tmp_path, """
        [ingest]
        [ingest.ee]
        force = false
        [ingest.objects.grater]
        [ingest.objects.bowl]
        [ingest.csv.columns]
        ee_pos_x = "px"
    """)
    chain(path)
    cfg = load_config(path)
    assert load_demoset(cfg.pipeline.demos).variable_groups == ("pose",)
    code, err = run("fsm", "validate", str(cfg.pipeline.fsm))
    assert code == 0, err


def test_mcap_without_wrench_topic_says_how_to_declare_position_only(tmp_path, position_only):
    _, cfg = position_only
    path = write_pipeline(tmp_path, """
        [ingest]
        [ingest.ee]
        pose_topic = "/lwr/ee_pose"
    """)
    code, err = run("ingest", str(cfg.pipeline.raw), "--config", str(path), "--out", str(tmp_path / "out"))
    assert code == 1 and len(err.strip().splitlines()) == 1
    assert "ingest.ee.wrench_topic not set" in err and "[ingest.ee] force = false" in err
    # a wrench topic that the file lacks: the same hint
    (tmp_path / "g").mkdir()
    with_topic = load_config(grating_pipeline(tmp_path / "g"))
    with pytest.raises(InputError, match=r"topic '/lwr/ee_wrench' \(ingest.ee.wrench_topic\) not found.*"
                                         r"\[ingest.ee\] force = false"):
        ingest_file(sorted(cfg.pipeline.raw.glob("*.mcap"))[0], with_topic.ingest)


def test_force_only_mcap_keeps_force_and_drops_torque(tmp_path):
    path = grating_pipeline(tmp_path)
    path.write_text(path.read_text().replace("[ingest.ee]", "[ingest.ee]\ntorque = false", 1))
    cfg = load_config(path)
    (mcap,) = generate(GRATING_TASK, cfg.ingest, n=1, seed=3, out_dir=cfg.pipeline.raw)
    demo = ingest_file(mcap, cfg.ingest)
    assert demo.variable_groups == ("pose", "force") and demo.ee_torque is None
    assert np.percentile(np.linalg.norm(demo.ee_force, axis=1), 95) > 5.0   # the grating presses ~10 N
    names = pq.read_schema(save_demo(tmp_path / "d.parquet", demo)).names
    assert set(FORCE_COLUMNS) <= set(names) and not set(TORQUE_COLUMNS) & set(names)


# ---------------------------------------------------------------------------
# Constant or all-zero wrench: a warning naming the file


def write_wrench_csv(path: Path, force, torque) -> Path:
    n = 200
    t = np.arange(n) / 100.0
    rng = np.random.default_rng(1)
    q = rotation_about_z(np.linspace(0, 0.5, n))
    cols = {"t": t, "ee_pos_x": np.linspace(0, 0.2, n), "ee_pos_y": np.zeros(n), "ee_pos_z": np.full(n, 0.3),
            "ee_quat_w": q[:, 0], "ee_quat_x": q[:, 1], "ee_quat_y": q[:, 2], "ee_quat_z": q[:, 3]}
    for name, value in (("force", force), ("torque", torque)):
        arr = rng.normal(0, 0.2, (n, 3)) if value is None else np.broadcast_to(value, (n, 3))
        cols.update({f"ee_{name}_{a}": arr[:, j] for j, a in enumerate("xyz")})
    pd.DataFrame(cols).to_csv(path, index=False)
    return path


@pytest.mark.parametrize("force, torque, expected", [
    ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), r"force \(columns .*\) is zero in all 200 samples.*set \[ingest.ee\] force = false"),
    ((1.5, -0.2, 9.81), None, r"force \(columns .*\) is constant over all 200 samples \(1.5, -0.2, 9.81 N.*"
                              r"set \[ingest.ee\] force = false"),
    (None, (0.0, 0.0, 0.0), r"torque \(columns .*\) is zero in all 200 samples.*set \[ingest.ee\] torque = false"),
])
def test_constant_or_zero_wrench_warns_naming_the_file(tmp_path, caplog, force, torque, expected):
    csv = write_wrench_csv(tmp_path / "rig.csv", force, torque)
    cfg = load_config(write_pipeline(tmp_path, "[ingest]\n"))
    with caplog.at_level(logging.WARNING, logger="lfdpipe.ingest.assemble"):
        demo = ingest_file(csv, cfg.ingest)
    warnings = [r for r in caplog.records if r.levelno == logging.WARNING]
    assert len(warnings) == 1, [r.getMessage() for r in warnings]
    message = warnings[0].getMessage()
    assert message.startswith(f"{csv}: ") and __import__("re").search(expected, message), message
    assert demo.has_force  # still ingested as declared: the warning says what to change


def test_a_noisy_wrench_and_a_position_only_recording_do_not_warn(tmp_path, caplog):
    csv = write_wrench_csv(tmp_path / "rig.csv", None, None)
    cfg = load_config(write_pipeline(tmp_path, "[ingest]\n"))
    zero = write_wrench_csv(tmp_path / "zero.csv", (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    no_force = load_config(write_pipeline(tmp_path, "[ingest.ee]\nforce = false\n"))
    with caplog.at_level(logging.WARNING, logger="lfdpipe.ingest.assemble"):
        ingest_file(csv, cfg.ingest)
        demo = ingest_file(zero, no_force.ingest)  # declared position-only: the zero columns are not read
    assert not [r for r in caplog.records if r.levelno >= logging.WARNING]
    assert demo.ee_force is None


# ---------------------------------------------------------------------------
# Stages on the variables that exist


def test_align_drops_force_features_and_refuses_when_none_is_left(position_only, caplog):
    _, cfg = position_only
    demos = load_demoset(cfg.pipeline.demos)
    with caplog.at_level(logging.INFO, logger="lfdpipe.align"):
        al = align_demos(demos, AlignConfig(features=("force", "position"), dtw_rate_hz=5))
    assert al.n_steps > 0 and not al.aligned.has_force
    infos = [r.getMessage() for r in caplog.records if r.name == "lfdpipe.align"]
    assert any("features ['force'] dropped" in m for m in infos)
    assert any("no contact anchors" in m for m in infos)
    assert all(r.levelno < logging.WARNING for r in caplog.records if r.name == "lfdpipe.align")
    with pytest.raises(InputError, match=r"align.features: none of \['force', 'tool_force', 'torque'\] exists"):
        align_demos(demos, AlignConfig(features=("force", "tool_force", "torque")))


def test_position_and_velocity_segment_writes_valid_json_with_finite_lambda(tmp_path):
    # on data with force, as on data without: the λ force term is absent, not NaN
    path = grating_pipeline(tmp_path)
    path.write_text(path.read_text() + '\n[criteria]\nvariables = ["position", "velocity"]\n')
    cfg = load_config(path)
    generate(GRATING_TASK, cfg.ingest, n=3, seed=5, out_dir=cfg.pipeline.raw)
    chain(path, ("ingest", "align", "criteria", "segment"))
    doc = json.loads(cfg.pipeline.segments.read_text())
    lams = [v for s in doc["states"] for v in s["lambda"].values()]
    assert lams and all(isinstance(v, float) and math.isfinite(v) for v in lams)
