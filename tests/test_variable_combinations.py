"""Every [criteria] variables set the validator accepts runs criteria → segment → fit → figures.

Position is required; any subset of force, torque and velocity may join it. On data with the
whole wrench and on position-only data (where force and torque are dropped), each combination
must give finite λ, a spec that passes the schema and the semantic checks, and the figures.
"""

import itertools
import json
import math
from dataclasses import replace

import pytest

from lfdpipe.align import align_demos
from lfdpipe.config import FitConfig, load_config, parse_config
from lfdpipe.criteria import compute_criteria
from lfdpipe.fit import fit_skill
from lfdpipe.fsm.validate import validate_document
from lfdpipe.ingest import discover, ingest_files
from lfdpipe.io import dumps_json, load_demoset, segmentation_from_document
from lfdpipe.report.figures import plot_aligned, plot_criteria, plot_decisions, save_figure
from lfdpipe.segment import demo_boundaries, segment, segments_document
from lfdpipe.synthetic import GRATING_TASK, Press, Reach, SyntheticTask, generate

from conftest import grating_pipeline

pytestmark = pytest.mark.slow  # 16 fits: about a minute on 2 cores

COMBINATIONS = [("position", *extra) for r in range(4)
                for extra in itertools.combinations(("force", "torque", "velocity"), r)]
SHORT_TASK = SyntheticTask(name="short", objects=GRATING_TASK.objects, phases=(
    Reach("reach", "grater", (-0.06, 0.0, 0.02), duration_s=2.0),
    Press("grate", "grater", (-0.06, 0.0, 0.0), stroke_m=0.1, force_n=10.0, passes=(2, 2), stroke_s=0.8),
    Reach("trash", "bowl", (0.0, 0.0, 0.10), duration_s=2.0)))
SMALL_FIT = FitConfig(motion_components=2, orientation_components=1, coupling_components=1, force_components=1,
                      stiffness_components=1, fit_rate_hz=10.0)


def test_the_validator_accepts_exactly_these_combinations(tmp_path):
    head = "[pipeline]\nname='t'\nraw='r'\nwork='w'\nprocessed='p'\nreports='q'\n[criteria]\nvariables = "
    for combo in COMBINATIONS:
        assert parse_config(head + json.dumps(list(combo)), tmp_path / "p.toml").criteria.variables == combo


@pytest.fixture(scope="module", params=["wrench", "position_only"])
def dataset(request, tmp_path_factory):
    tmp = tmp_path_factory.mktemp(request.param)
    path = grating_pipeline(tmp)
    if request.param == "position_only":
        path.write_text(path.read_text().replace("[ingest.ee]", "[ingest.ee]\nforce = false", 1))
    cfg = load_config(path)
    generate(SHORT_TASK, cfg.ingest, n=3, seed=4, out_dir=cfg.pipeline.raw)
    assert ingest_files(discover([cfg.pipeline.raw]), cfg.ingest, cfg.pipeline.demos, jobs=1).n_rejected == 0
    demos = load_demoset(cfg.pipeline.demos)
    return request.param, cfg, demos, align_demos(demos, cfg.align)


@pytest.mark.parametrize("variables", COMBINATIONS, ids="+".join)
def test_every_accepted_combination_runs_to_a_valid_spec(dataset, variables, tmp_path):
    kind, cfg, demos, alignment = dataset
    crit = compute_criteria(alignment.aligned, replace(cfg.criteria, variables=variables))
    expected = variables if kind == "wrench" else tuple(v for v in variables if v not in ("force", "torque"))
    assert crit.variables == expected
    seg = segment(crit, cfg.segment)
    doc = json.loads(dumps_json(segments_document(seg, demo_boundaries(seg, alignment), provenance={})))
    assert all(math.isfinite(v) for s in doc["states"] for v in s["lambda"].values())
    spec, _ = fit_skill(demos, segmentation_from_document(doc), alignment.aligned, crit, SMALL_FIT, task="short")
    checked, problems = validate_document(json.loads(dumps_json(spec.to_dict())))
    assert checked is not None and problems == []
    assert all(set(vars(s.variables).values()) <= set(crit.variables) for s in spec.states)
    for name, fig in (("aligned", plot_aligned(alignment.aligned, seg)), ("criteria", plot_criteria(crit, seg)),
                      ("decisions", plot_decisions(crit, seg))):
        assert save_figure(fig, tmp_path / f"{name}.png", dpi=40).stat().st_size > 1000
