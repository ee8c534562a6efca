"""`lfdpipe simulate demos`: topics from the pipeline file, determinism independent of worker count."""

from dataclasses import replace

import pytest

from lfdpipe.config import load_config
from lfdpipe.errors import ConfigError
from lfdpipe.sim.demos import rig_for, simulate_demos


def test_rig_takes_the_pipeline_topics():
    cfg = load_config("pipelines/grating.toml").ingest
    rig = rig_for(cfg)
    assert rig.ee_pose_topic == "/lwr/ee_pose" and rig.wrench_topic == "/lwr/ee_wrench"
    assert dict(rig.object_topics) == {"grater": "/optitrack/grater", "bowl": "/optitrack/bowl"}


def test_rig_refuses_objects_the_world_does_not_have():
    cfg = load_config("pipelines/grating.toml").ingest
    cup = replace(cfg.objects[0], name="cup")
    with pytest.raises(ConfigError, match=r"the grating world has objects \['grater', 'bowl'\], not \['cup'\]"):
        rig_for(replace(cfg, objects=(cup, cfg.objects[1])))


@pytest.mark.slow
def test_same_seed_same_bytes_whatever_the_number_of_workers(tmp_path):
    cfg = load_config("pipelines/grating.toml").ingest
    one = simulate_demos(cfg, n=2, seed=5, out_dir=tmp_path / "a", jobs=1)
    two = simulate_demos(cfg, n=2, seed=5, out_dir=tmp_path / "b", jobs=2)
    for a, b in zip(one, two):
        assert open(a.path, "rb").read() == open(b.path, "rb").read()
    assert all(r.successful_passes == r.n_passes for r in one)
