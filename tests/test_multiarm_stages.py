"""Several arms through align, criteria, segment and dominance: one warping per demonstration for all its
arms, per-arm criteria and segments on the clock they share, and the arm dominance stage."""

from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from lfdpipe.align import _contact_span, align_demos
from lfdpipe.cli import app
from lfdpipe.config import AlignConfig, load_config
from lfdpipe.contact import ContactRule
from lfdpipe.errors import InputError
from lfdpipe.fsm.validate import validate_document
from lfdpipe.io import load_arm_criteria, load_arm_segments, load_criteria, load_segments, read_json, read_parquet
from lfdpipe.records import ArmTrack, DemoSet, MultiArmDemo, MultiArmDemoSet, ObjectTrack
from lfdpipe.stages import stages_of

from conftest import write_pipeline

FIXTURE = Path(__file__).resolve().parent / "fixtures" / "bimanual_csv"
IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])


def _phase_demo(demo_id: str, n: int, warp: float) -> MultiArmDemo:
    """Both arms follow one task phase s(t) in [0, 1], warped per demo (s = u^warp): the right arm sweeps
    0.3 m along x while pressing (force bump in the middle), the left arm rises 0.1 m in z and holds."""
    u = np.linspace(0.0, 1.0, n)
    s = u ** warp
    bump = np.exp(-0.5 * ((s - 0.5) / 0.08) ** 2)
    right = ArmTrack(pos=np.column_stack([0.5 + 0.3 * s, 0.2 + 0 * s, 0.1 + 0 * s]),
                     quat=np.tile(IDENTITY, (n, 1)), force=np.column_stack([0 * s, 0 * s, -10.0 * bump]))
    left = ArmTrack(pos=np.column_stack([0.5 + 0 * s, -0.2 + 0 * s, 0.1 + 0.1 * np.minimum(2 * s, 1.0)]),
                    quat=np.tile(IDENTITY, (n, 1)), force=np.column_stack([0 * s, 0 * s, 10.0 * bump]))
    bowl = ObjectTrack(pos=np.tile([0.6, 0.0, 0.0], (n, 1)), quat=np.tile(IDENTITY, (n, 1)))
    return MultiArmDemo(demo_id=demo_id, t=np.arange(n) / 100.0, arms={"right": right, "left": left},
                        objects={"bowl": bowl})


def test_every_arm_of_a_demo_moves_along_its_one_warping():
    demos = MultiArmDemoSet(tuple(_phase_demo(f"d{k}", n, warp)
                                  for k, (n, warp) in enumerate(((400, 1.0), (520, 1.4), (450, 0.75)))))
    alignment = align_demos(demos, AlignConfig(anchors="none"))
    assert alignment.multi_arm and alignment.arm_names == ("right", "left")
    aligned = alignment.aligned
    assert isinstance(aligned, MultiArmDemoSet) and len({d.n_steps for d in aligned}) == 1
    for arm, column in (("right", 0), ("left", 2)):  # both arms line up across the demos, not only the one DTW saw best
        spread = np.ptp(np.stack([d.arms[arm].pos[:, column] for d in aligned]), axis=0)
        raw_spread = np.ptp(np.stack([np.interp(np.linspace(0, 1, 400), np.linspace(0, 1, d.n_steps),
                                                d.arms[arm].pos[:, column]) for d in demos]), axis=0)
        assert spread.max() < 0.25 * raw_spread.max(), arm
    for demo_id, m in alignment.index_maps.items():
        assert np.all(np.diff(m) >= 0) and m[0] == 0.0 and m[-1] == demos[demo_id].n_steps - 1
    view = alignment.arm("left")
    assert isinstance(view.aligned, DemoSet) and view.aligned.object_names == ("bowl", "right")
    np.testing.assert_array_equal(view.aligned["d1"].ee_pos, aligned["d1"].arms["left"].pos)
    assert view.index_maps is alignment.index_maps
    with pytest.raises(ValueError, match="single-arm"):
        align_demos(demos.arm("right"), AlignConfig(anchors="none")).arm("right")


def test_the_contact_span_of_several_arms_is_the_earliest_onset_to_the_latest_release():
    rate, n = 100.0, 600
    a, b = np.zeros((n, 3)), np.zeros((n, 3))
    a[100:300, 2], b[200:450, 2] = -8.0, 6.0
    rule = ContactRule(fraction=0.2)
    span_a, span_b = _contact_span([a], rate, rule), _contact_span([b], rate, rule)
    assert span_a[0] < span_b[0] and span_a[1] < span_b[1]
    assert _contact_span([a, b], rate, rule) == (span_a[0], span_b[1])
    assert _contact_span([np.zeros((n, 3))], rate, rule) is None


@pytest.fixture(scope="module")
def fixture_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("bimanual")
    ingest = "[ingest]" + (FIXTURE / "pipeline.toml").read_text().split("[ingest]", 1)[1]
    pipeline = write_pipeline(tmp, ingest, name="bimanual_csv")
    pipeline.write_text(pipeline.read_text().replace(f'raw = "{tmp / "raw"}"', f'raw = "{FIXTURE / "raw"}"'))
    result = CliRunner().invoke(app, ["--quiet", "run", str(pipeline)])
    assert result.exit_code == 0, result.output
    return load_config(pipeline), result


def test_a_two_arm_pipeline_runs_up_to_the_spec_of_both_arms(fixture_run):
    cfg, _ = fixture_run
    assert [s.command for s in stages_of(cfg)] == ["ingest", "align", "criteria", "segment", "dominance", "fit", "report"]
    crits = load_arm_criteria(cfg.pipeline.criteria_table)
    assert list(crits) == ["right", "left"]
    assert crits["right"].variables == ("position", "force") and crits["left"].variables == ("position",)
    assert crits["right"].frames == ("base", "left") and crits["left"].frames == ("base", "right")
    np.testing.assert_array_equal(crits["right"].t, crits["left"].t)  # one shared clock
    segs = load_arm_segments(cfg.pipeline.segments)
    assert list(segs) == ["right", "left"] and all(seg.states for seg in segs.values())
    # the right hand stirs, the left holds the bowl: the right arm dominates in position and leads
    report = (cfg.pipeline.reports / "dominance.md").read_text()
    assert "| right (9" in report and report.rstrip().endswith("![dominance](figures/dominance.png)")
    _, meta = read_parquet(cfg.pipeline.dominance_table)
    assert [s["leader"] for s in meta["joint_states"]] == ["right"] * len(meta["joint_states"])
    assert (cfg.pipeline.figures / "dominance.png").stat().st_size > 10_000
    spec, problems = validate_document(read_json(cfg.pipeline.fsm))
    assert problems == [] and spec.schema == "lfdpipe.fsm/3" and [a.name for a in spec.arms] == ["right", "left"]
    assert spec.couplings == []  # the left arm has no force sensor: nothing to couple
    assert "## Arm right:" in (cfg.pipeline.reports / "fsm.md").read_text()
    report = (cfg.pipeline.reports / "report.md").read_text()
    assert "### Arm left:" in report and "## Arm dominance" in report and "figures/dominance.png" in report


def test_the_one_arm_readers_refuse_the_artifacts_of_several_arms_in_one_line(fixture_run):
    cfg, _ = fixture_run
    with pytest.raises(InputError, match=r"the criteria of several arms \(right, left; .*runs up to `lfdpipe dominance`"):
        load_criteria(cfg.pipeline.criteria_table)
    with pytest.raises(InputError, match=r"the segments of several arms \(right, left; .*runs up to `lfdpipe dominance`"):
        load_segments(cfg.pipeline.segments)
    result = CliRunner().invoke(app, ["evaluate", "segmentation", "--config", str(cfg.path)])
    assert result.exit_code == 1 and "Traceback" not in result.output
    assert result.output.count("\n") == 1 and result.output.startswith(f"Error: {cfg.pipeline.segments}: the segments")


def test_a_second_run_of_the_two_arm_pipeline_is_up_to_date(fixture_run):
    cfg, _ = fixture_run
    result = CliRunner().invoke(app, ["run", str(cfg.path)])
    assert result.exit_code == 0 and "everything is up to date (7 stages checked" in result.output
