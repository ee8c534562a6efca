"""A state's frame and the state boundaries, on demonstrations built by hand.

- a reach that starts from the same arm pose every time is one state in its target's frame;
- two reaches with a rest between them stay two states, each in its own target's frame;
- a frame rigidly attached to base (or to another frame) ties with it exactly: never a flip;
- a short final move to a second object, compressed by the alignment, keeps its own state and frame;
- every demo's boundaries increase strictly and each state lasts ``min_state_s`` in its own time.
"""

import logging
from pathlib import Path
import textwrap

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from scipy.spatial.transform import Rotation

from lfdpipe.align import align_demos
from lfdpipe.config import CriteriaConfig, SegmentConfig, load_config
from lfdpipe.criteria import compute_criteria
from lfdpipe.evaluate.labels import true_labels
from lfdpipe.evaluate.segmentation import evaluate, match_boundaries
from lfdpipe.ingest import discover, ingest_files
from lfdpipe.io import load_demoset
from lfdpipe.records import Demo, DemoSet, ObjectTrack
from lfdpipe.rotations import rotation_to_wxyz
from lfdpipe.segment import demo_boundaries, segment
from lfdpipe.synthetic import ObjectLayout, Press, Reach, SyntheticTask, generate

from conftest import write_pipeline

RATE = 100.0
IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])


def min_jerk(s):
    s = np.clip(s, 0.0, 1.0)
    return 10 * s**3 - 15 * s**4 + 6 * s**5


def moves(waypoints, durations, rng):
    """A piecewise min-jerk path through ``waypoints`` (m), each move ``durations[k]`` s (0: hold)."""
    pieces = []
    for (p0, p1), d in zip(zip(waypoints[:-1], waypoints[1:]), durations):
        n = int(round(d * RATE))
        s = min_jerk(np.arange(1, n + 1) / n)[:, None]
        pieces.append(p0 + s * (p1 - p0))
    pos = np.concatenate([waypoints[0][None]] + pieces)
    return pos + rng.normal(0, 2e-4, pos.shape)  # sensor noise


def demo(i, pos, force, objects):
    T = pos.shape[0]
    q = np.tile(IDENTITY, (T, 1))
    return Demo(demo_id=f"d{i:02d}", t=np.arange(T) / RATE, ee_pos=pos, ee_quat=q, ee_force=force,
                ee_torque=np.zeros((T, 3)),
                objects={k: ObjectTrack(pos=np.tile(p, (T, 1)), quat=np.tile(qo, (T, 1))) for k, (p, qo) in objects.items()})


def reach_and_press(n=8, seed=0, extra_objects=None):
    """Every demo starts from the same arm pose, reaches a tilted board placed at random (3 s) and
    presses on it along its normal in three 5 cm strokes (1 s on, 0.5 s off)."""
    rng = np.random.default_rng(seed)
    start = np.array([0.5, 0.0, 0.5])
    demos = []
    for i in range(n):
        board = np.array([0.4, 0.3, 0.1]) + rng.uniform(-0.15, 0.15, 3)
        tilt = Rotation.from_euler("x", rng.uniform(0.2, 0.6))
        pos = moves([start, board, board], [3.0, 4.5], rng)
        tt = np.arange(pos.shape[0]) / RATE - 3.0
        on = (tt > 0) & (np.mod(tt, 1.5) < 1.0)
        level = 10.0 * rng.uniform(0.8, 1.2) * np.sin(np.pi * np.mod(tt, 1.5)) ** 2 * on
        pos += (0.05 * np.sin(np.pi * np.clip(tt, 0, None) / 1.5) ** 2)[:, None] * tilt.apply([1.0, 0.0, 0.0])  # strokes
        force = level[:, None] * tilt.apply([0.0, 0.0, 1.0]) + rng.normal(0, 0.1, pos.shape)
        demos.append(demo(i, pos, force, {"board": (board, rotation_to_wxyz(tilt)), **(extra_objects or {})}))
    return DemoSet(tuple(demos))


def pick_then_place(n=8, seed=1):
    """Position only: reach a cup (2.5 s), hold still 0.6 s, carry to a shelf placed independently (2.5 s), hold."""
    rng = np.random.default_rng(seed)
    demos = []
    for i in range(n):
        start = np.array([0.5, 0.0, 0.5]) + rng.normal(0, 0.05, 3)
        cup = np.array([0.5, -0.3, 0.1]) + rng.uniform(-0.15, 0.15, 3)
        shelf = np.array([0.3, 0.4, 0.3]) + rng.uniform(-0.15, 0.15, 3)
        pos = moves([start, cup, cup, shelf, shelf], [2.5, 0.6, 2.5, 0.5], rng)
        demos.append(demo(i, pos, rng.normal(0, 0.1, pos.shape), {"cup": (cup, IDENTITY), "shelf": (shelf, IDENTITY)}))
    return DemoSet(tuple(demos))


def summary(seg):
    return [(s.frame, "".join(v[0] for v in s.variables.values())) for s in seg.states]


def test_a_reach_from_a_common_start_is_one_state_in_its_targets_frame():
    crit = compute_criteria(reach_and_press())
    assert summary(segment(crit)) == [("board", "ppp"), ("board", "ppf")]
    # the literal rules split the reach where its evidence hands over from base to the board
    literal = segment(crit, SegmentConfig(join_handovers=False, frame_rule="vote"))
    assert summary(literal) == [("base", "ppp"), ("board", "ppp"), ("board", "ppf")]


def test_a_rest_between_two_reaches_keeps_them_apart():
    crit = compute_criteria(pick_then_place(), CriteriaConfig(variables=("position",)))
    seg = segment(crit)
    assert summary(seg) == [("cup", "ppp"), ("shelf", "ppp")]
    assert abs(seg.states[1].start - 2.8) < 0.5  # at the rest at the cup (2.5–3.1 s)


@settings(max_examples=12, deadline=None)
@given(rotvec=st.lists(st.floats(-3.0, 3.0), min_size=3, max_size=3),
       offset=st.lists(st.floats(-2.0, 2.0), min_size=3, max_size=3))
def test_a_frame_rigidly_attached_to_base_never_changes_the_segmentation(rotvec, offset):
    plain = segment(compute_criteria(reach_and_press(n=6)))
    fixture = (np.asarray(offset), rotation_to_wxyz(Rotation.from_rotvec(rotvec)))
    crit = compute_criteria(reach_and_press(n=6, extra_objects={"fixture": fixture}))
    assert crit.frames == ("base", "board", "fixture")
    seg = segment(crit)
    assert [(s.frame, dict(s.variables), s.start_index, s.end_index) for s in seg.states] == \
        [(s.frame, dict(s.variables), s.start_index, s.end_index) for s in plain.states]
    # base and the attached frame score the same at every sample, to float rounding
    from lfdpipe.segment import frame_scores
    scores = frame_scores(crit)
    np.testing.assert_allclose(scores[2], scores[0], rtol=1e-9, atol=1e-9)


def test_an_object_bolted_to_base_ties_with_base_in_every_state():
    """A grater fixed to the table of a fixed robot: its frame is a constant transform of base."""
    rng = np.random.default_rng(4)
    grater = (np.array([0.5, 0.2, 0.0]), rotation_to_wxyz(Rotation.from_euler("zy", [0.7, 0.4])))
    demos = []
    for i in range(6):  # the board moves (so base and grater differ from it), the grater does not
        board = np.array([0.4, 0.3, 0.1]) + rng.uniform(-0.15, 0.15, 3)
        pos = moves([np.array([0.5, 0.0, 0.5]) + rng.normal(0, 0.05, 3), board, board], [3.0, 2.0], rng)
        demos.append(demo(i, pos, rng.normal(0, 0.1, pos.shape), {"grater": grater, "board": (board, IDENTITY)}))
    crit = compute_criteria(DemoSet(tuple(demos)), CriteriaConfig(variables=("position",)))
    from lfdpipe.segment import frame_scores
    scores = frame_scores(crit)
    np.testing.assert_allclose(scores[1], scores[0], rtol=1e-9, atol=1e-9)
    seg = segment(crit)
    assert "grater" not in {s.frame for s in seg.states}  # a tie goes to base, the earlier frame


def press_on_a_clamped_board(n=8, seed=3, jitter_m=3e-4):
    """A tilted board clamped to the robot's base (one pose in every demo, tracked with
    ``jitter_m`` of mocap noise per sample); each demo reaches it from its own start (3 s) and
    strokes along the board's x pressing on its normal, with friction along the stroke."""
    rng = np.random.default_rng(seed)
    board, tilt = np.array([0.45, 0.25, 0.1]), Rotation.from_euler("xy", [0.5, 0.3])
    demos = []
    for i in range(n):
        start = np.array([0.5, 0.0, 0.5]) + rng.normal(0, 0.05, 3)
        pos = moves([start, board, board], [3.0, 4.5], rng)
        tt = np.arange(pos.shape[0]) / RATE - 3.0
        stroke = 0.05 * np.sin(np.pi * np.clip(tt, 0, None) / 1.5) ** 2
        pos += stroke[:, None] * tilt.apply([1.0, 0.0, 0.0])
        level = 10.0 * rng.uniform(0.8, 1.2) * (0.5 + np.sin(np.pi * np.clip(tt, 0, None) / 1.5) ** 2) * (tt > 0)
        friction = -0.3 * level * np.sign(np.gradient(stroke))
        force = level[:, None] * tilt.apply([0.0, 0.0, 1.0]) + friction[:, None] * tilt.apply([1.0, 0.0, 0.0])
        d = demo(i, pos, force + rng.normal(0, 0.1, pos.shape), {"board": (board, rotation_to_wxyz(tilt))})
        d.objects["board"].pos[:] += rng.normal(0, jitter_m, d.objects["board"].pos.shape)
        demos.append(d)
    return DemoSet(tuple(demos))


def test_a_clamped_board_is_one_frame_with_base_and_its_press_stays_on_its_normal():
    """Before rigid attachments were detected, the board's 0.3 mm tracking noise broke the base/board
    tie at random samples (frame flips), and a press voted in base split the normal over two base
    axes that both carry stroke motion: no force state at all."""
    crit = compute_criteria(press_on_a_clamped_board())
    assert crit.rigid_to == (0, 0)
    from lfdpipe.segment import frame_scores
    scores = frame_scores(crit)
    np.testing.assert_array_equal(scores[1], scores[0])  # one class, one score, whatever the noise
    assert summary(segment(crit)) == [("base", "ppp"), ("board", "ppf")]


def test_rigid_attachment_needs_one_transform_in_every_demo():
    from lfdpipe.frames import rigid_classes

    jittery = press_on_a_clamped_board(n=4, jitter_m=1e-3)
    assert rigid_classes(jittery, ("base", "board")) == (0, 0)
    moved = reach_and_press(n=4)  # the board is placed anew in each demo, constant within it
    assert rigid_classes(moved, ("base", "board")) == (0, 1)
    fixture = (np.array([1.0, -0.5, 0.2]), rotation_to_wxyz(Rotation.from_rotvec([0.3, -1.0, 2.0])))
    both = reach_and_press(n=4, extra_objects={"fixture": fixture, "copy": fixture})
    assert rigid_classes(both, ("base", "board", "fixture", "copy", "tool")) == (0, 1, 0, 0, 4)


SHORT_LAST = SyntheticTask(
    name="polish_rack",
    objects={"plate": ObjectLayout(distances_m=(0.35, 0.5, 0.6), tilt_rad=(0.0, 0.3)),
             "rack": ObjectLayout(distances_m=(0.3, 0.5), bearing_rad=(1.3, 1.9), height_m=(-0.1, 0.0))},
    phases=(Reach("approach", "plate", (-0.05, 0.0, 0.02), duration_s=3.0),
            Press("polish", "plate", (-0.05, 0.0, 0.0), stroke_m=0.1, force_n=12.0, passes=(2, 4)),
            Reach("carry", "rack", (0.0, 0.0, 0.05), duration_s=1.6)))

SHORT_LAST_INGEST = """
    [ingest]
    rate_hz = 100
    [ingest.ee]
    pose_topic = "/arm/pose"
    wrench_topic = "/arm/wrench"
    [ingest.objects.plate]
    topic = "/mocap/plate"
    [ingest.objects.rack]
    topic = "/mocap/rack"
"""


@pytest.fixture(scope="module")
def short_last(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("short_last")
    cfg = load_config(write_pipeline(tmp, textwrap.dedent(SHORT_LAST_INGEST), name="polish_rack"))
    generate(SHORT_LAST, cfg.ingest, n=8, seed=5, out_dir=cfg.pipeline.raw)
    assert ingest_files(discover([cfg.pipeline.raw]), cfg.ingest, cfg.pipeline.demos, jobs=1).n_rejected == 0
    demos = load_demoset(cfg.pipeline.demos)
    alignment = align_demos(demos, cfg.align)
    crit = compute_criteria(alignment.aligned, cfg.criteria)
    return cfg, demos, alignment, crit


def test_a_short_final_move_to_a_second_object_keeps_its_state_and_frame(short_last):
    cfg, demos, alignment, crit = short_last
    seg = segment(crit, cfg.segment, alignment)
    assert summary(seg) == [("plate", "ppp"), ("plate", "ppf"), ("rack", "ppp")]
    bounds = demo_boundaries(seg, alignment)
    ev = evaluate({d.demo_id: (d.t, true_labels(d, cfg.evaluate), bounds[d.demo_id]) for d in demos}, 1.0)
    assert ev.pooled["f_measure"] >= 0.95


def test_boundaries_increase_and_states_last_min_state_in_every_demo(short_last):
    cfg, demos, alignment, crit = short_last
    for min_state in (0.5, 1.0, 2.5):
        seg = segment(crit, SegmentConfig(min_state_s=min_state), alignment)
        for d in demos:
            edges = [0.0, *demo_boundaries(seg, alignment)[d.demo_id], d.duration_s + 1 / RATE]
            assert np.all(np.diff(edges) >= min_state - 1e-6), (d.demo_id, min_state, edges)


def test_a_window_set_by_hand_over_a_quarter_of_the_timeline_is_warned_about(caplog):
    crit = compute_criteria(reach_and_press(n=4))  # a 7.5 s timeline
    with caplog.at_level(logging.WARNING, logger="lfdpipe.windows"):
        segment(crit, SegmentConfig(variable_window_s=3.0))
    assert "segment.variable_window_s = 3 s spans 40 % of the 7.50 s aligned timeline" in caplog.text
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="lfdpipe.windows"):
        seg = segment(crit)  # derived windows: ω = 7.5/14 s, ω1 = 2ω, ω2 = 3ω, min_state = ω
    assert caplog.text == ""
    assert seg.options.variable_window_s == pytest.approx(3 * crit.window / RATE)
    assert seg.options.variable_window_s < 0.25 * 7.5


def test_the_evaluator_counts_a_repeated_boundary_once():
    score = match_boundaries([1.0, 60.9, 60.9, 60.9], [1.1, 61.0], tolerance_s=1.0)
    assert (score.n_detected, score.hits) == (2, 2)


def test_a_short_task_with_a_weighted_tool_at_rest_gives_its_three_states(tmp_path):
    """Scooping: 3–4 s demos (windows derived from the timeline), a tool whose 4 N weight the wrist
    sensor reads in free air throughout, resting still after the carry: the weight is no contact and
    the still, free tool no force constraint."""
    from lfdpipe.synthetic import TASKS

    repo_ingest = (Path(__file__).resolve().parents[1] / "pipelines" / "scoop.toml").read_text()
    cfg = load_config(write_pipeline(tmp_path, "[ingest]" + repo_ingest.split("[ingest]", 1)[1], name="scoop"))
    generate(TASKS["scoop"], cfg.ingest, n=8, seed=2, out_dir=cfg.pipeline.raw)
    assert ingest_files(discover([cfg.pipeline.raw]), cfg.ingest, cfg.pipeline.demos, jobs=1).n_rejected == 0
    demos = load_demoset(cfg.pipeline.demos)
    alignment = align_demos(demos, cfg.align)
    crit = compute_criteria(alignment.aligned, cfg.criteria)
    seg = segment(crit, cfg.segment, alignment)
    assert summary(seg) == [("fruit", "ppp"), ("fruit", "ppf"), ("bowl", "ppp")]
    assert seg.options.min_state_s < 0.5  # derived from the 3–4 s timeline, not the 20–40 s grating defaults
