"""The stirring world behind `[source] world = "stirring"`: its pipeline files, the topic check, and (slow) the
whole chain from the simulator to the spec of both arms with the active arm recovered."""

import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from lfdpipe.cli import app
from lfdpipe.config import load_config
from lfdpipe.errors import ConfigError
from lfdpipe.sim.stirring.demos import check_stirring_topics
from lfdpipe.stages import stages_of

REPO = Path(__file__).resolve().parents[3]


def test_the_stirring_pipelines_are_the_papers_two_phases_and_read_what_the_world_records():
    right, left = (load_config(REPO / "pipelines" / name) for name in ("stirring.toml", "stirring_left.toml"))
    assert (right.source.world, right.source.active_arm, left.source.active_arm) == ("stirring", "right", "left")
    assert right.ingest.arm_names == left.ingest.arm_names == ("right", "left")
    assert [s.command for s in stages_of(right)] == ["simulate demos", "ingest", "align", "criteria", "segment",
                                                     "dominance", "fit", "evaluate bimanual", "replay", "report"]
    check_stirring_topics(right.ingest)   # no error: the pipeline reads the world's topics
    check_stirring_topics(left.ingest)


@pytest.mark.parametrize("edit, message", [
    (('pose_topic = "/lwr_left/ee_pose"', 'pose_topic = "/left/pose"'),
     "ingest.arms.left.pose_topic: the stirring world records '/lwr_left/ee_pose', got '/left/pose'"),
    (('tcp_frame = "right_tcp"', 'tcp_frame = "spoon"'),
     "ingest.arms.right.tcp_frame: the stirring world records 'right_tcp', got 'spoon'"),
    (('topic = "/optitrack/bowl"', 'topic = "/mocap/bowl"'),
     "ingest.objects.bowl: the stirring world tracks only bowl on '/optitrack/bowl'"),
])
def test_a_pipeline_that_would_not_read_the_worlds_recordings_is_refused_naming_the_key(tmp_path, edit, message):
    text = (REPO / "pipelines" / "stirring.toml").read_text().replace(*edit)
    path = tmp_path / "stirring.toml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=message.replace("(", r"\(").replace(")", r"\)")):
        check_stirring_topics(load_config(path).ingest, path)


@pytest.mark.slow
def test_the_stirring_chain_recovers_the_active_arm_and_couples_the_holding_arm_to_it(tmp_path):
    path = tmp_path / "stirring.toml"
    path.write_text(f'[pipeline]\nextends = "{REPO / "pipelines" / "stirring.toml"}"\nraw = "{tmp_path / "raw"}"\n'
                    f'work = "{tmp_path / "work"}"\nprocessed = "{tmp_path / "processed"}"\n'
                    f'reports = "{tmp_path / "reports"}"\n[source]\nn = 4\nactive_arm = "left"\n'
                    '[evaluate.bimanual]\nn = 1\n')
    result = CliRunner().invoke(app, ["--quiet", "run", str(path)])
    assert result.exit_code == 0, result.output
    cfg = load_config(path)
    report = json.loads((cfg.pipeline.raw / "simulation_report.json").read_text())
    assert report["active"] == "left" and {d["active_arm"] for d in report["demos"]} == {"left"}
    spec = json.loads(cfg.pipeline.fsm.read_text())
    assert spec["schema"] == "lfdpipe.fsm/3" and [a["name"] for a in spec["arms"]] == ["right", "left"]
    assert spec["couplings"] and {(c["active"], c["passive"]) for c in spec["couplings"]} == {("left", "right")}
    assert "| left |" in (cfg.pipeline.reports / "dominance.md").read_text()
    bimanual = (cfg.pipeline.reports / "bimanual.md").read_text()  # the spec ran on both arms, in the 3 modes
    assert all(f"| {mode} |" in bimanual for mode in ("coupled", "stiff_hold", "fixed_impedance"))
    assert "| stiff_hold |" in (cfg.pipeline.reports / "report.md").read_text()  # and the task's report shows it
