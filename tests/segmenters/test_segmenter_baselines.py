"""The baselines behind ``[segment] method`` (hmmlearn's Gaussian HMM, ruptures' PELT + clustering),
the features they see, and the shared labels on real recordings through the segment stage."""

import json
from pathlib import Path

import numpy as np
import pytest
from sklearn.metrics import v_measure_score

from lfdpipe.segmenters import Labelling, changepoint, hmm, relabel_in_order
from lfdpipe.segmenters.features import demo_series, feature_block
from lfdpipe.segmenters.scaling import check_series

from conftest import WIPING_DIR

MEANS = {0: (0.0, 0.0, 0.0), 1: (3.0, 0.0, 1.0), 2: (0.0, 3.0, -1.0)}


def piecewise(runs, seed, noise=0.3):
    """A 3-D series of constant-mean runs ((label, n), ...) with Gaussian noise; and its labels."""
    rng = np.random.default_rng(seed)
    xs = [np.asarray(MEANS[lab]) + noise * rng.normal(size=(n, 3)) for lab, n in runs]
    return np.vstack(xs), np.concatenate([np.full(n, lab) for lab, n in runs])


@pytest.fixture(scope="module")
def recurring():
    """Two series in which primitives recur within and across series (1 appears three times)."""
    a = piecewise([(0, 60), (1, 40), (2, 60), (1, 40)], seed=1)
    b = piecewise([(1, 50), (0, 40), (2, 50), (1, 30)], seed=2)
    return [a[0], b[0]], np.concatenate([a[1], b[1]])


@pytest.mark.parametrize("module", [hmm, changepoint], ids=["hmm", "changepoint"])
def test_recurring_primitives_share_one_label_within_and_across_series(module, recurring):
    series, truth = recurring
    result = module.fit_labels(series, seed=0)
    assert isinstance(result, Labelling) and [len(x) for x in result.labels] == [len(s) for s in series]
    assert result.n_states == 3 and v_measure_score(truth, np.concatenate(result.labels)) > 0.95


@pytest.mark.parametrize("module", [hmm, changepoint], ids=["hmm", "changepoint"])
def test_same_seed_same_labels_and_labels_in_order_of_appearance(module, recurring):
    series, _ = recurring
    one, two = module.fit_labels(series, seed=3), module.fit_labels(series, seed=3)
    assert all(np.array_equal(a, b) for a, b in zip(one.labels, two.labels))
    assert one.labels[0][0] == 0 and set(np.concatenate(one.labels)) == set(range(one.n_states))


def test_the_hmm_chooses_its_size_by_bic_and_takes_a_given_one(recurring):
    series, _ = recurring
    chosen = hmm.fit_labels(series, seed=0, max_states=5)
    assert chosen.info["n_components"] == 3 and min(chosen.info["bic"], key=chosen.info["bic"].get) == "3"
    assert hmm.fit_labels(series, seed=0, n_states=2).n_states <= 2


def test_a_stickier_hmm_switches_less_on_noise():
    x, _ = piecewise([(0, 150), (1, 150)], seed=5, noise=1.2)  # heavy overlap between the two means
    loose = hmm.fit_labels([x], seed=0, n_states=2, stickiness=0.0)
    sticky = hmm.fit_labels([x], seed=0, n_states=2, stickiness=200.0)
    switches = [int(np.count_nonzero(np.diff(r.labels[0]))) for r in (loose, sticky)]
    assert switches[1] <= switches[0] and switches[1] <= 3


def test_change_points_fall_on_the_true_changes():
    x, truth = piecewise([(0, 80), (1, 60), (2, 70)], seed=4)
    ends = changepoint.change_points((x - x.mean(0)) / x.std(0), "normal", min_size=10)
    assert len(ends) == 3 and np.allclose(ends, [80, 140, 210], atol=3)
    assert changepoint.change_points(x[:15], "normal", min_size=10) == [15]  # too short to cut


def test_bad_series_are_refused_naming_the_series():
    good = np.zeros((10, 3))
    with pytest.raises(ValueError, match="series 1: contains NaN"):
        check_series([good, np.full((10, 3), np.nan)])
    with pytest.raises(ValueError, match="series 0: 1 sample"):
        check_series([np.zeros((1, 3))])
    with pytest.raises(ValueError, match="series 1: dimension 2, series 0 has 3"):
        check_series([good, np.zeros((10, 2))])
    with pytest.raises(ValueError, match="expected one of normal, l2, rbf"):
        changepoint.change_points(good, "l1")


def test_relabel_in_order_is_first_appearance_across_series():
    labels, n = relabel_in_order((np.array([7, 7, 2]), np.array([9, 2, 7])))
    assert n == 3 and labels[0].tolist() == [0, 0, 1] and labels[1].tolist() == [2, 1, 0]


def _demo(t, pos, quat, force=None):
    from lfdpipe.records import Demo

    return Demo(demo_id="d", t=t, ee_pos=pos, ee_quat=quat, ee_force=force, ee_torque=None)


def test_features_resample_on_the_demos_own_clock_and_body_velocity_ignores_the_world():
    from scipy.spatial.transform import Rotation

    from lfdpipe.rotations import rotation_from_wxyz, rotation_to_wxyz

    t = np.arange(0, 3.0, 0.01)  # a turn of less than π: the rotation vector does not wrap
    pos = np.column_stack([np.cos(t), np.sin(t), 0.1 * t])  # a helix
    rot = Rotation.from_rotvec(np.column_stack([0 * t, 0 * t, t]))  # turning with it
    demo = _demo(t, pos, rotation_to_wxyz(rot))
    ts, x = demo_series(demo, ("position", "velocity", "force"), 10.0)
    assert np.allclose(np.diff(ts), 0.1) and ts[-1] <= t[-1] and x.shape == (ts.size, 9)
    assert np.allclose(x[:, 6:], 0.0)  # no force recorded: zeros
    world = Rotation.from_euler("xyz", [0.4, -1.1, 2.0])
    moved = _demo(t, world.apply(pos) + [1.0, -2.0, 0.5], rotation_to_wxyz(world * rotation_from_wxyz(demo.ee_quat)))
    a, b = feature_block(demo, "body_velocity"), feature_block(moved, "body_velocity")
    assert np.allclose(a, b, atol=1e-9) and not np.allclose(feature_block(demo, "velocity"),
                                                             feature_block(moved, "velocity"))
    assert np.allclose(feature_block(demo, "orientation")[:, 2], t, atol=1e-9)  # rotation vector from the start


@pytest.mark.skipif(not WIPING_DIR.is_dir(), reason=f"real wiping recordings not found at {WIPING_DIR}")
@pytest.mark.parametrize("method", ["bphmm", "hmm", "changepoint"])
def test_the_segment_stage_writes_shared_labels_for_the_wiping_recordings(tmp_path, method):
    from typer.testing import CliRunner

    from lfdpipe.cli import app
    from lfdpipe.io import load_segments

    repo = Path(__file__).resolve().parents[2]
    pipeline = tmp_path / "wiping.toml"
    pipeline.write_text(f'[pipeline]\nextends = "{repo / "pipelines" / "wiping.toml"}"\nwork = "{tmp_path / "w"}"\n'
                        f'processed = "{tmp_path / "p"}"\nreports = "{tmp_path / "r"}"\n\n'
                        f'[segment]\nmethod = "{method}"\n')
    result = CliRunner().invoke(app, ["--quiet", "run", str(pipeline), "--until", "evaluate segmentation"])
    assert result.exit_code == 0, result.output
    doc = json.loads((tmp_path / "w" / "segments.json").read_text())
    assert doc["method"] == method and doc["n_labels"] >= 2 and set(doc["demos"]) == {f"wiping_0{i}" for i in range(1, 5)}
    for entry in doc["demos"].values():
        starts = [s for s, _ in entry["sequence"]]
        assert starts[0] == 0.0 and starts == sorted(starts) and len(entry["sequence"]) >= 2
    seg = load_segments(tmp_path / "w" / "segments.json")
    assert seg.method == method and seg.n_labels == doc["n_labels"] and len(seg.states) >= 2
    report = (tmp_path / "r" / "segmentation.md").read_text()
    assert f"## Shared labels of `{method}`" in report
    rows = (tmp_path / "r" / "segmentation.csv").read_text()
    assert "pooled (shared labels)" in rows


def test_absorb_short_gives_a_short_run_to_its_predecessor():
    from lfdpipe.segmenters.demos import absorb_short

    labels = np.array([0] * 10 + [1] * 2 + [0] * 5 + [2] * 8)
    assert absorb_short(labels, 3).tolist() == [0] * 17 + [2] * 8
    assert absorb_short(np.array([5, 1, 1, 1, 1]), 2).tolist() == [1] * 5  # the first run: its successor's
    assert absorb_short(np.array([3, 3]), 10).tolist() == [3, 3]


def test_absorb_short_by_likelihood_gives_a_short_run_to_the_neighbour_it_resembles():
    """A 3-sample run between a run at 0 and a run at 4 (1-D, SD 0.5): its samples near 4 make it join
    the run after it (``regroup_absorb = "likelihood"``), where ``"before"`` gives it to the one before;
    at the ends a run has one neighbour either way."""
    from lfdpipe.segmenters.demos import absorb_short

    rng = np.random.default_rng(0)
    x = np.r_[rng.normal(0, 0.5, 20), [3.8, 4.1, 3.9], rng.normal(4, 0.5, 20)][:, None]
    labels = np.r_[[0] * 20, [1] * 3, [2] * 20]
    assert absorb_short(labels, 5).tolist() == [0] * 23 + [2] * 20
    assert absorb_short(labels, 5, x).tolist() == [0] * 20 + [2] * 23
    x_near_before = np.r_[x[:20], [[0.1], [-0.2], [0.3]], x[23:]]
    assert absorb_short(labels, 5, x_near_before).tolist() == [0] * 23 + [2] * 20
    ends = np.r_[[7] * 2, [0] * 20, [9] * 2]
    assert absorb_short(ends, 5, np.zeros((24, 1))).tolist() == [0] * 24


@pytest.mark.parametrize("orientation", ["continuous", "rigid"])
def test_invariant_regrouping_labels_rotated_instances_of_one_primitive_alike(orientation):
    """Exp 3 of the primitives benchmark cut at the true boundaries, every segment its own label: the
    transform-invariant descriptor brings the rotated, translated instances of each PMC together."""
    from lfdpipe.primitives import generate_series
    from lfdpipe.records import Demo, DemoSet
    from lfdpipe.segmenters.demos import regroup_invariant

    series = generate_series(3, 6, 4, orientation=orientation)
    demos, times, labels, truth = [], [], [], []
    for j, s in enumerate(series):
        demos.append(Demo(demo_id=f"s{j}", t=s.t - s.t[0], ee_pos=s.pos, ee_quat=s.quat, ee_force=None, ee_torque=None))
        every = np.arange(0, len(s.t), 10)  # 10 Hz, as the segmenters see it
        times.append(s.t[every] - s.t[0])
        labels.append(np.cumsum(np.r_[0, np.diff(s.labels[every]) != 0]) + 100 * j)  # one label per segment
        truth.append(s.labels[every])
    before = Labelling(labels=tuple(labels), n_states=int(sum(len(np.unique(x)) for x in labels)))
    after = regroup_invariant(DemoSet(demos=tuple(demos)), times, before)
    assert after.info["labels_before_regroup"] == before.n_states and after.n_states == 5
    assert v_measure_score(np.concatenate(truth), np.concatenate(after.labels)) > 0.95


def test_regrouping_relabels_a_change_point_methods_cuts_not_its_label_runs():
    """Exp 3 (6 series of 6 PMCs) cut at the true boundaries, every two neighbouring segments one label (as a
    change-point method's own clustering may): with the cuts in ``Labelling.cuts`` the regrouping
    still sees every segment, so the merged PMCs come apart again; without them it cannot."""
    from lfdpipe.primitives import generate_series
    from lfdpipe.records import Demo, DemoSet
    from lfdpipe.segmenters.demos import regroup_invariant

    series = generate_series(3, 6, 4)
    demos, times, labels, cuts, truth = [], [], [], [], []
    for j, s in enumerate(series):
        demos.append(Demo(demo_id=f"s{j}", t=s.t - s.t[0], ee_pos=s.pos, ee_quat=s.quat, ee_force=None, ee_torque=None))
        every = np.arange(0, len(s.t), 10)
        times.append(s.t[every] - s.t[0])
        segment = np.cumsum(np.r_[0, np.diff(s.labels[every]) != 0])
        labels.append(segment // 2 + 100 * j)  # segments 0-1, 2-3, 4-5: one label each
        cuts.append(np.r_[np.flatnonzero(np.diff(segment)) + 1, len(every)])
        truth.append(s.labels[every])
    merged = Labelling(labels=tuple(labels), n_states=12)
    assert [len(np.unique(c)) for c in merged.segments()] == [3] * 6  # the runs: 3 per series
    with_cuts = Labelling(labels=tuple(labels), n_states=12, cuts=tuple(cuts))
    assert [len(np.unique(c)) for c in with_cuts.segments()] == [6] * 6
    truth = np.concatenate(truth)
    v_runs = v_measure_score(truth, np.concatenate(regroup_invariant(DemoSet(demos=tuple(demos)), times,
                                                                     merged).labels))
    v_cuts = v_measure_score(truth, np.concatenate(regroup_invariant(DemoSet(demos=tuple(demos)), times,
                                                                     with_cuts).labels))
    assert v_cuts > 0.95 and v_runs < 0.8


def test_change_point_labelling_carries_its_own_cuts(recurring):
    (a, b), _ = recurring
    out = changepoint.fit_labels([a, b], seed=0, min_size=10)
    assert out.cuts is not None and [int(c[-1]) for c in out.cuts] == [len(a), len(b)]
    for lab, seg in zip(out.labels, out.segments()):  # every label change is a cut
        assert np.all(np.diff(seg)[np.diff(lab) != 0] == 1)


def test_the_segment_mixtures_variance_floor_recovers_the_true_number_of_groups():
    """3 groups of 6 segments (6-D descriptors, within-group SD a tenth of the centres' spread),
    standardised as the regrouping does: with the floor of 0.01 (``regroup_reg_covar``) BIC picks
    3 on every draw; with sklearn's 1e-3 a component on one or two outlying segments wins on some."""
    ks = {}
    for reg in (1e-3, 1e-2):
        ks[reg] = []
        for seed in range(10):
            rng = np.random.default_rng(seed)
            x = np.vstack([c + rng.normal(0, 0.3, (6, 6)) for c in rng.normal(0, 3, (3, 6))])
            x = (x - x.mean(0)) / x.std(0)
            ks[reg].append(len(np.unique(changepoint.cluster_segments(x, 8, 0, reg))))
    assert ks[1e-2] == [3] * 10
    assert max(ks[1e-3]) > 3
