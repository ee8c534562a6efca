"""Ingest of the real wiping recordings (../shared/datasets/wiping): CSV, wrench in the sensor frame."""

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from lfdpipe.config import load_config
from lfdpipe.ingest import discover, ingest_file

from conftest import WIPING_DIR

pytestmark = pytest.mark.skipif(not WIPING_DIR.is_dir(),
                                reason=f"real wiping recordings not found at {WIPING_DIR}")
PIPELINE = Path(__file__).resolve().parents[2] / "pipelines" / "wiping.toml"


@pytest.fixture(scope="module")
def demos():
    cfg = load_config(PIPELINE).ingest
    paths = discover([WIPING_DIR], cfg.include, cfg.exclude)
    return [ingest_file(p, cfg) for p in paths]


def test_discovery_skips_label_files(demos):
    assert [d.demo_id for d in demos] == ["wiping_01", "wiping_02", "wiping_03", "wiping_04"]


def test_resampled_to_100hz_over_each_demo(demos):
    for d in demos:
        raw = pd.read_csv(WIPING_DIR / f"{d.demo_id}.csv")
        assert d.rate_hz == pytest.approx(100.0)
        assert d.duration_s == pytest.approx(raw.time_s.iloc[-1] - raw.time_s.iloc[0], abs=0.01)
        assert d.meta["gaps_filled"] == 0


def test_contact_reaction_force_in_base_points_away_from_the_surface(demos):
    """The sensor-frame wrench rotated into base with the EE orientation is physically consistent.

    During wiping the surface pushes the tool back along the way it came; this holds for the
    orientation columns read in (w, x, y, z) order, which pipelines/wiping.toml does (docs/datasets.md).
    """
    for d in demos:
        labels = pd.read_csv(WIPING_DIR / f"{d.demo_id}_labels.csv")
        phase = np.interp(d.t, labels.time_s - labels.time_s.iloc[0], labels.phase).round()
        wipe = phase == 2
        away = d.ee_pos[phase == 1][0] - d.ee_pos[wipe].mean(axis=0)
        reaction = d.ee_force[wipe].mean(axis=0)
        cos = reaction @ away / np.linalg.norm(reaction) / np.linalg.norm(away)
        assert cos > 0.7, (d.demo_id, cos)
        assert 15 < np.linalg.norm(reaction) < 25  # about 20 N of pressing, as the dataset describes


@pytest.mark.slow
def test_tool_frame_extension_finds_force_on_the_pressing_axis_during_wiping(tmp_path):
    """pipelines/wiping_tool.toml on the real recordings: reach, wipe (tool frame, force on the tool
    axis), retract, with the labelled phase changes found (docs/constraint-extraction.md)."""
    from lfdpipe.align import align_demos
    from lfdpipe.criteria import compute_criteria
    from lfdpipe.evaluate.labels import true_labels
    from lfdpipe.evaluate.segmentation import evaluate
    from lfdpipe.records import DemoSet
    from lfdpipe.segment import demo_boundaries, segment

    cfg = load_config(Path(__file__).resolve().parents[2] / "pipelines" / "wiping_tool.toml")
    paths = discover([WIPING_DIR], cfg.ingest.include, cfg.ingest.exclude)
    demos = DemoSet(tuple(ingest_file(p, cfg.ingest) for p in paths))
    alignment = align_demos(demos, cfg.align)
    seg = segment(compute_criteria(alignment.aligned, cfg.criteria), cfg.segment, alignment)
    assert [s.frame for s in seg.states] == ["base", "tool", "base"]
    assert seg.states[1].variables == {"x": "position", "y": "position", "z": "force"}
    bounds = demo_boundaries(seg, alignment)
    ev = evaluate({d.demo_id: (d.t, true_labels(d, cfg.evaluate), bounds[d.demo_id]) for d in demos}, 1.0)
    assert ev.pooled["precision"] == 1.0 and ev.pooled["f_measure"] > 0.9
    assert ev.pooled["clustering_f"] > 0.9 and ev.pooled["hamming"] < 0.1
    # the same recordings with the method as the paper states it stay far from the target
    faithful = load_config(Path(__file__).resolve().parents[2] / "pipelines" / "wiping.toml")
    al_f = align_demos(demos, faithful.align)
    seg_f = segment(compute_criteria(al_f.aligned, faithful.criteria), faithful.segment, al_f)
    assert len(seg_f.states) == 4 and seg_f.states[0].variables["z"] == "force"
