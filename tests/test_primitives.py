"""The primitives benchmark (RoboHow D5.2 Table 2.1): seeded series, their ground truth, the per-experiment
variation of the instances, and the recordings' round trip through ingest and the label reader."""

from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from lfdpipe.cli import app
from lfdpipe.config import EvaluateConfig, load_config
from lfdpipe.errors import ConfigError
from lfdpipe.evaluate.labels import true_labels
from lfdpipe.io import load_demo
from lfdpipe.primitives import (DURATIONS_S, PMC_NAMES, POS_NOISE_M, RATE_HZ, SCALE_RANGE, START_POS, TOOL_BASE,
                                generate, generate_series, pmc_path)
from lfdpipe.rotations import rotation_from_wxyz
from lfdpipe.stages import stages_of

REPO = Path(__file__).resolve().parents[1]
PIPELINE = REPO / "pipelines" / "primitives.toml"


@pytest.fixture(scope="module")
def series():
    """Four series of each experiment (and Exp 3 with a rigid tool), seed 11."""
    out = {exp: generate_series(exp, 4, 11) for exp in (1, 2, 3)}
    out["3r"] = generate_series(3, 4, 11, orientation="rigid")
    return out


def instances_of(series_list, name):
    """``(series, j)`` of every instance of PMC ``name``."""
    return [(s, j) for s in series_list for j, inst in enumerate(s.instances) if inst.pmc == name]


def rot(q):
    return rotation_from_wxyz(np.atleast_2d(q))


def same_rotations(qa, qb, atol=1e-9):
    return np.all((rot(qa).inv() * rot(qb)).magnitude() < atol)


# ------------------------------------------------------------------ determinism and ground truth


def test_same_seed_same_series_other_seed_differs():
    a, b = generate_series(3, 3, 5), generate_series(3, 3, 5)
    for x, y in zip(a, b):
        assert np.array_equal(x.pos, y.pos) and np.array_equal(x.quat, y.quat)
        assert np.array_equal(x.labels, y.labels) and x.instances == y.instances
    assert not np.array_equal(generate_series(3, 1, 6)[0].pos[:50], a[0].pos[:50])
    assert np.array_equal(generate_series(3, 1, 5)[0].pos, a[0].pos)   # series i does not depend on n


@pytest.mark.parametrize("exp", [1, 2, 3, "3r"])
def test_labels_cover_the_series_and_change_exactly_at_the_boundaries(series, exp):
    for s in series[exp]:
        n = s.t.size
        assert s.labels.shape == (n,) and s.pos.shape == (n, 3) and s.quat.shape == (n, 4)
        assert s.pose.shape == (n, 7) and set(s.label_names) <= set(PMC_NAMES)
        changes = (np.flatnonzero(np.diff(s.labels)) + 1) / RATE_HZ
        assert np.array_equal(changes, s.boundaries_s)
        assert s.instances[0].start_s == 0.0 and s.instances[-1].end_s == n / RATE_HZ
        for a, b in zip(s.instances, s.instances[1:]):
            assert a.end_s == b.start_s and a.pmc != b.pmc   # no PMC twice in a row
        for j, inst in enumerate(s.instances):
            assert np.all(s.label_names[s.instance_slice(j)] == inst.pmc)
            assert inst.end_s - inst.start_s == pytest.approx(DURATIONS_S[inst.pmc])
        assert len({i.pmc for i in s.instances}) < len(s.instances)   # 6 instances of 5 PMCs: one recurs


def test_quaternions_are_unit_and_sign_continuous(series):
    for key in (1, 2, 3, "3r"):
        for s in series[key]:
            for q in (s.quat, s.clean_quat):
                assert np.allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-12)
                assert np.all(np.einsum("ij,ij->i", q[1:], q[:-1]) > 0) and q[0, 0] >= 0


def test_the_canonical_paths_start_at_the_origin_and_close_in_orientation():
    for name in PMC_NAMES:
        pos, r = pmc_path(name, np.array([0.0, 0.5, 1.0]))
        assert np.allclose(pos[0], 0.0) and r[0].magnitude() < 1e-12 and r[2].magnitude() < 1e-9
    pos, r = pmc_path("pure_screw", np.linspace(0, 1, 9))
    assert np.allclose(pos[:, 1:], 0.0)                       # translation along the axis
    assert np.allclose(r.as_rotvec()[1:-1, 1:], 0.0)          # rotation about it
    pos, r = pmc_path("hyperbolic_paraboloid", np.linspace(0, 1, 50))
    x, y, z = (pos + [0.06, 0.0, 0.02]).T                     # back on the saddle z = (H/R²)(x² − y²)
    assert np.allclose(z, 0.02 / 0.06**2 * (x**2 - y**2))
    with pytest.raises(ValueError, match="unknown PMC 'circle'"):
        pmc_path("circle", np.zeros(2))


# ------------------------------------------------------------------ variation per experiment


def test_exp1_instances_of_a_pmc_are_identical(series):
    for name in PMC_NAMES:
        found = instances_of(series[1], name)
        ref_s, ref_j = found[0]
        ref = ref_s.instance_slice(ref_j)
        for s, j in found[1:]:
            sl = s.instance_slice(j)
            assert np.array_equal(s.clean_pos[sl], ref_s.clean_pos[ref]) or np.allclose(
                s.clean_pos[sl], ref_s.clean_pos[ref], atol=1e-12)
            assert np.allclose(s.clean_quat[sl], ref_s.clean_quat[ref], atol=1e-12)   # the same sign too
            assert np.abs(s.pose[sl] - ref_s.pose[ref]).max() < 15 * POS_NOISE_M     # measured: within the noise
        assert np.allclose(ref_s.clean_pos[ref][0], START_POS)


def test_exp2_instances_are_translated_only(series):
    for name in PMC_NAMES:
        found = instances_of(series[2], name)
        ref_s, ref_j = found[0]
        ref = ref_s.clean_pos[ref_s.instance_slice(ref_j)]
        starts = set()
        for s, j in found:
            sl = s.instance_slice(j)
            assert np.allclose(s.clean_pos[sl] - s.clean_pos[sl][0], ref - ref[0], atol=1e-12)
            assert np.allclose(s.clean_quat[sl], ref_s.clean_quat[ref_s.instance_slice(ref_j)], atol=1e-12)
            starts.add(tuple(np.round(s.clean_pos[sl][0], 6)))
        assert len(starts) == len(found)   # at different places


@pytest.mark.parametrize("key", [3, "3r"])
def test_exp3_instances_are_equal_after_their_inverse_rigid_transform(series, key):
    for name in PMC_NAMES:
        canon = None
        for s, j in instances_of(series[key], name):
            inst, sl = s.instances[j], s.instance_slice(j)
            r = rot(inst.rotation_wxyz)
            local_pos = r.inv().apply(s.clean_pos[sl] - inst.start_pos)
            q = rotation_from_wxyz(s.clean_quat[sl])
            if key == "3r":   # the tool turned with the path: R⁻¹ q is the canonical orientation
                local_rot = r.inv() * q
            else:             # the rotational motion turned: R⁻¹ (q q₀⁻¹) R
                local_rot = r.inv() * q * q[0].inv() * r
            if canon is None:
                canon = local_pos, local_rot
                continue
            assert np.allclose(local_pos, canon[0], atol=1e-12)
            assert np.all((canon[1].inv() * local_rot).magnitude() < 1e-9)
    rotations = [i.rotation_wxyz for s in series[3] for i in s.instances]
    assert len(set(rotations)) == len(rotations)   # every instance turned its own way


def test_rigid_exp3_tool_orientation_is_the_turned_tool_down(series):
    for s in series["3r"]:
        for inst in s.instances:
            assert same_rotations(inst.start_quat_wxyz, (rot(inst.rotation_wxyz) * TOOL_BASE).as_quat(scalar_first=True))


def steps(s, clean=True):
    """Position and orientation change between consecutive samples: (m, rad), shape (n − 1,) each."""
    pos, quat = (s.clean_pos, s.clean_quat) if clean else (s.pos, s.quat)
    r = rotation_from_wxyz(quat)
    return np.linalg.norm(np.diff(pos, axis=0), axis=1), (r[:-1].inv() * r[1:]).magnitude()


@pytest.mark.parametrize("exp", [2, 3])
def test_exp2_and_exp3_are_continuous_at_the_boundaries(series, exp):
    for s in series[exp]:
        at = np.round(s.boundaries_s * RATE_HZ).astype(int) - 1   # the step into each boundary sample
        interior = np.setdiff1d(np.arange(s.t.size - 1), at)
        for clean in (True, False):
            d_pos, d_rot = steps(s, clean)
            slack_pos, slack_rot = (0, 0) if clean else (8 * POS_NOISE_M, np.radians(0.5))
            assert d_pos[at].max() <= d_pos[interior].max() + slack_pos + 1e-12
            assert d_rot[at].max() <= d_rot[interior].max() + slack_rot + 1e-12


def test_exp1_jumps_back_and_rigid_exp3_turns_the_tool_at_boundaries(series):
    d_pos, _ = steps(series[1][0])
    at = np.round(series[1][0].boundaries_s * RATE_HZ).astype(int) - 1
    assert d_pos[at].max() > 0.05                      # back to the start of every instance
    s = series["3r"][0]
    _, d_rot = steps(s)
    at = np.round(s.boundaries_s * RATE_HZ).astype(int) - 1
    assert d_rot[at].min() > 0.05                      # a new rigid rotation at every boundary


def test_noise_is_small_and_as_documented(series):
    resid = np.concatenate([s.pos - s.clean_pos for s in series[3]])
    assert resid.std() == pytest.approx(POS_NOISE_M, rel=0.05)
    angle = np.concatenate([(rotation_from_wxyz(s.clean_quat).inv() * rotation_from_wxyz(s.quat)).magnitude()
                            for s in series[3]])
    assert np.sqrt(np.mean(angle**2)) == pytest.approx(np.radians(0.1), rel=0.05)


def test_scaling_draws_durations_and_sizes_in_the_documented_range():
    lo, hi = SCALE_RANGE
    for s in generate_series(2, 3, 4, scale=True):
        for j, inst in enumerate(s.instances):
            assert lo <= inst.time_scale <= hi and lo <= inst.amplitude <= hi
            sl = s.instance_slice(j)
            assert inst.end_s - inst.start_s == pytest.approx(DURATIONS_S[inst.pmc] * inst.time_scale, abs=0.006)
            n = sl.stop - sl.start
            local, _ = pmc_path(inst.pmc, np.arange(n) / n)
            assert np.allclose(s.clean_pos[sl] - inst.start_pos, inst.amplitude * local, atol=1e-12)
    with pytest.raises(ValueError, match="Exp 1 has invariant PMCs"):
        generate_series(1, 1, 0, scale=True)


@pytest.mark.parametrize("kwargs, match", [({"exp": 4}, "exp: expected 1, 2 or 3"),
                                           ({"exp": 2, "orientation": "free"}, "orientation: expected one of"),
                                           ({"exp": 2, "n_primitives": 0}, "n_primitives: expected an integer")])
def test_bad_options_are_refused_with_their_name(kwargs, match):
    exp = kwargs.pop("exp")
    with pytest.raises(ValueError, match=match):
        generate_series(exp, 1, 0, **kwargs)


# ------------------------------------------------------------------ recordings, CLI and pipeline


def _pipeline(tmp_path: Path, exp: int = 2, n: int = 2) -> Path:
    path = tmp_path / "primitives.toml"
    path.write_text(textwrap.dedent(f"""
        [pipeline]
        extends = "{PIPELINE}"
        raw = "{tmp_path / 'raw'}"
        work = "{tmp_path / 'work'}"
        processed = "{tmp_path / 'processed'}"
        reports = "{tmp_path / 'reports'}"
        [source]
        exp = {exp}
        n = {n}
        seed = 4
    """))
    return path


def test_the_pipeline_file_has_the_source_and_ingest_stages():
    cfg = load_config(PIPELINE)
    assert cfg.source.generator == "primitives" and not cfg.ingest.ee.force and not cfg.ingest.objects
    assert [s.command for s in stages_of(cfg)] == ["synthetic primitives", "ingest"]


def test_run_writes_ingests_and_the_labels_read_back(tmp_path):
    path = _pipeline(tmp_path, exp=3)
    result = CliRunner().invoke(app, ["run", str(path)])
    assert result.exit_code == 0, result.output
    cfg = load_config(path)
    expected = generate_series(3, 2, 4)
    recordings = sorted(cfg.pipeline.raw.glob("*.mcap"))
    assert [p.name for p in recordings] == ["series_00.mcap", "series_01.mcap"]
    for rec, s in zip(recordings, expected):
        demo = load_demo(cfg.pipeline.demos / f"{rec.stem}.parquet")
        assert demo.n_steps == s.t.size and np.allclose(demo.t, s.t, atol=1e-9)
        assert np.allclose(demo.ee_pos, s.pos, atol=1e-9)
        assert np.allclose(np.abs(np.einsum("ij,ij->i", demo.ee_quat, s.quat)), 1.0, atol=1e-9)
        labels = true_labels(demo, EvaluateConfig())
        assert np.array_equal(labels, s.label_names)
        assert demo.ee_force is None and demo.object_names == ()   # position-only, base frame only
    again = CliRunner().invoke(app, ["run", str(path)])
    assert again.exit_code == 0 and "up to date" in again.stdout


def test_the_command_writes_the_same_bytes_for_a_seed(tmp_path):
    runner = CliRunner()
    for folder in ("a", "b"):
        result = runner.invoke(app, ["synthetic", "primitives", "--exp", "1", "--n", "2", "--seed", "9",
                                     "--out", str(tmp_path / folder)])
        assert result.exit_code == 0, result.output
        assert "wrote 2 series" in result.stdout
    a, b = sorted((tmp_path / "a").iterdir()), sorted((tmp_path / "b").iterdir())
    assert [p.read_bytes() for p in a] == [p.read_bytes() for p in b]
    other = runner.invoke(app, ["synthetic", "primitives", "--exp", "2", "--n", "1", "--seed", "9",
                                "--out", str(tmp_path / "c")])
    assert other.exit_code == 0 and (tmp_path / "c" / "series_00.mcap").read_bytes() != a[0].read_bytes()


def test_the_ground_truth_is_on_its_own_topics(tmp_path):
    from mcap.reader import make_reader

    (path,) = generate(2, 1, 0, tmp_path)
    with open(path, "rb") as fh:
        topics = {c.topic for c in make_reader(fh).get_summary().channels.values()}
    assert topics == {"/lwr/ee_pose", "/lfd/phase", "/lfd/scenario"}


@pytest.mark.parametrize("args, match", [
    ([], "--out: an output folder is needed without --config"),
    (["--out", "x", "--exp", "1", "--scale"], "Exp 1 has invariant PMCs"),
    (["--out", "x", "--orientation", "free"], "orientation: expected one of"),
])
def test_command_errors_are_one_line(tmp_path, args, match):
    result = CliRunner().invoke(app, ["synthetic", "primitives", *[str(tmp_path / a) if a == "x" else a
                                                                   for a in args]])
    assert result.exit_code == 1 and match in result.stderr and result.stderr.count("\n") == 1


def test_a_pipeline_with_force_or_objects_is_refused(tmp_path):
    path = _pipeline(tmp_path)
    path.write_text(path.read_text() + '[ingest.ee]\nforce = true\nwrench_topic = "/w"\n')
    with pytest.raises(ConfigError, match=r"ingest.ee.force: the primitives benchmark records position only"):
        generate(2, 1, 0, tmp_path / "raw", load_config(path).ingest, source=path)


def test_source_keys_are_checked(tmp_path):
    path = _pipeline(tmp_path, exp=4)
    with pytest.raises(ConfigError, match="source.exp: expected 1, 2 or 3, got 4"):
        load_config(path)
    path = _pipeline(tmp_path, exp=1)
    path.write_text(path.read_text() + "scale = true\n")
    with pytest.raises(ConfigError, match="source.scale: Exp 1 has invariant instances"):
        load_config(path)
