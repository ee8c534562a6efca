"""Golden file: segments.json of a small fixed synthetic grating dataset (seed 11, 6 demos).

Integers, frames, variables and state indices compare exactly; boundaries and state times to
1 ms, λ to 1e-6. Regenerate deliberately with ``pytest tests/test_golden_segments.py --regen-all``
(or ``--force-regen`` to rewrite and fail) and review the diff of tests/golden/.
"""

from lfdpipe.align import align_demos
from lfdpipe.config import load_config
from lfdpipe.criteria import compute_criteria
from lfdpipe.ingest import discover, ingest_files
from lfdpipe.io import load_demoset
from lfdpipe.segment import demo_boundaries, segment, segments_document
from lfdpipe.synthetic import GRATING_TASK, generate

from conftest import grating_pipeline


def test_segments_json_matches_golden(tmp_path, golden):
    cfg = load_config(grating_pipeline(tmp_path))
    generate(GRATING_TASK, cfg.ingest, n=6, seed=11, out_dir=cfg.pipeline.raw)
    assert ingest_files(discover([cfg.pipeline.raw]), cfg.ingest, cfg.pipeline.demos, jobs=1).n_rejected == 0
    alignment = align_demos(load_demoset(cfg.pipeline.demos), cfg.align)
    seg = segment(compute_criteria(alignment.aligned, cfg.criteria), cfg.segment, alignment)
    doc = segments_document(seg, demo_boundaries(seg, alignment), provenance={"options": seg.options.to_dict()})
    golden("segments_grating_seed11", doc, tolerances={"boundaries_s": 1e-3, "start": 1e-3, "end": 1e-3,
                                                       "lambda": 1e-6})


def test_golden_comparison_rules():
    from conftest import compare_json

    exp = {"states": [{"frame": "grater", "lambda": {"z": -0.5}, "start_index": 3}], "t": [1.0, 2.0]}
    assert compare_json(exp, {"states": [{"frame": "grater", "lambda": {"z": -0.5000004}, "start_index": 3}],
                              "t": [1.0, 2.0]}, {"lambda": 1e-6}) is None
    assert "lambda.z" in compare_json(exp, {"states": [{"frame": "grater", "lambda": {"z": -0.51},
                                                        "start_index": 3}], "t": [1.0, 2.0]}, {"lambda": 1e-6})
    assert "start_index: 4 != 3" in compare_json(
        exp, {"states": [{"frame": "grater", "lambda": {"z": -0.5}, "start_index": 4}], "t": [1.0, 2.0]}, {})
    assert "frame: 'bowl' != 'grater'" in compare_json(
        exp, {"states": [{"frame": "bowl", "lambda": {"z": -0.5}, "start_index": 3}], "t": [1.0, 2.0]}, {})
    assert "length 1 != 2" in compare_json(exp, {**exp, "t": [1.0]}, {})
