"""The [hand] section: the family's pipeline shape, and its one-line errors."""

import pytest

from lfdpipe.config import load_config, parse_config
from lfdpipe.errors import ConfigError
from lfdpipe.stages import stages_of

BASE = """
[pipeline]
name = "grasp"
raw = "raw"
work = "work"
processed = "processed"
reports = "reports"
[source]
generator = "simulate"
world = "hand"
"""


def test_a_hand_pipeline_runs_only_the_hand_stages(tmp_path):
    cfg = parse_config(BASE, tmp_path / "p.toml", tmp_path)
    commands = [s.command for s in stages_of(cfg)]
    assert commands[:2] == ["simulate hand", "hand ingest"]
    assert "ingest" not in commands and "align" not in commands and "simulate demos" not in commands
    cfg = load_config("pipelines/grating.toml")
    assert not any(s.command.startswith(("simulate hand", "hand ")) for s in stages_of(cfg))


@pytest.mark.parametrize("extra, message", [
    ('[hand]\ntask = "bulb"\n', r"hand.objects: task 'bulb' has the one object \['bulb'\]"),
    ('[hand]\nobjects = ["glass", "bulb"]\n', r"hand.objects: the bulb sits in its socket"),
    ('[hand]\nobjects = ["glass", "mug"]\n', r"hand.objects: unknown object 'mug'"),
    ('[hand]\nobjects = ["glass", "glass"]\n', r"hand.objects: expected distinct names"),
    ('[hand]\nobject_topic = "optitrack"\n', r"hand.object_topic: expected a topic name starting with '/'"),
    ('[grasp]\ncoverage = 1.5\n', r"grasp.coverage: expected a share in \(0, 1\)"),
    ('[grasp.demo]\nsweeps = 0\n', r"grasp.demo.sweeps: expected an integer >= 1"),
])
def test_bad_hand_keys_are_one_line_errors(tmp_path, extra, message):
    with pytest.raises(ConfigError, match=message) as err:
        parse_config(BASE + extra, tmp_path / "p.toml", tmp_path)
    assert "\n" not in str(err.value)
