"""Robust grasping end to end on a small pipeline: simulate → hand ingest → learn grasp → evaluate grasp."""

from __future__ import annotations

import json
import textwrap

import numpy as np
import pytest

from lfdpipe.config import load_config
from lfdpipe.hand.grasp.evaluate import _angle_errors
from lfdpipe.stages import entry_point, stages_of


def test_angle_errors_rank_the_truth_axes_and_measure_the_learned_eigenvectors():
    k_true = np.array([300.0, 100.0, 200.0])  # soft y, mid z, stiff x
    assert np.allclose(_angle_errors(np.diag(k_true), k_true), 0.0)
    r = np.array([[1, 0, 0], [0, np.cos(0.1), -np.sin(0.1)], [0, np.sin(0.1), np.cos(0.1)]])  # 0.1 rad about x
    errs = _angle_errors(r @ np.diag(k_true) @ r.T, k_true)
    assert np.allclose(errs, np.degrees([0.1, 0.1, 0.0]))


@pytest.mark.slow
def test_the_grasp_pipeline_runs_from_simulation_to_the_report(tmp_path):
    path = tmp_path / "grasp.toml"
    path.write_text(textwrap.dedent(f"""
        [pipeline]
        name = "grasp"
        raw = "{tmp_path / 'raw'}"
        work = "{tmp_path / 'work'}"
        processed = "{tmp_path / 'processed'}"
        reports = "{tmp_path / 'reports'}"
        [source]
        generator = "simulate"
        world = "hand"
        [hand]
        objects = ["glass"]
        n = 2
        [grasp]
        gmm_max_components = 2
        eval_n = 2
        eval_s = 0.15
        [grasp.demo]
        demo_s = 1.5
        sweeps = 1
        sweep_s = 2.0
    """))
    cfg = load_config(path)
    assert [s.command for s in stages_of(cfg)] == ["simulate hand", "hand ingest", "learn grasp", "evaluate grasp"]
    for stage in stages_of(cfg):
        entry_point(stage)(cfg)
        for out in stage.outputs(cfg.pipeline):
            assert out.exists(), (stage.command, out)
    assert sorted(p.name for p in cfg.pipeline.raw.iterdir()) == [
        "glass-perturb-000.mcap", "glass-perturb-001.mcap", "glass-sweep-000.mcap"]
    spec = json.loads((cfg.pipeline.processed / "grasp.json").read_text())
    assert spec["schema"] == "lfdpipe.grasp/1" and [o["object"] for o in spec["objects"]] == ["glass"]
    assert spec["objects"][0]["demos"] == ["glass-perturb-000", "glass-perturb-001"]
    result = json.loads((cfg.pipeline.reports / "grasp.json").read_text())
    assert len(result["recovery"]) == 2 and len(result["summary"]) == 4
    assert {(r["stiffness"], r["boundary"]) for r in result["summary"]} == {
        ("learned", "on"), ("learned", "off"), ("isotropic", "on"), ("isotropic", "off")}
    md = (cfg.pipeline.reports / "report.md").read_text()
    assert "Recovery of the commanded stiffness" in md and str(tmp_path) not in md
