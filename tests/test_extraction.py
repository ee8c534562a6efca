"""End to end on synthetic recordings with known truth: ingest → align → criteria → segment → evaluate.

The grating task must give the paper's three states; a task with other object names, another
object count, another rate and a tool-frame wrench must work with only a new pipeline file.
"""

import textwrap


from lfdpipe.align import align_demos
from lfdpipe.config import load_config
from lfdpipe.criteria import compute_criteria
from lfdpipe.evaluate.labels import true_labels
from lfdpipe.evaluate.segmentation import evaluate
from lfdpipe.ingest import discover, ingest_files
from lfdpipe.io import load_demoset
from lfdpipe.segment import demo_boundaries, segment
from lfdpipe.synthetic import GRATING_TASK, ObjectLayout, Press, Reach, SyntheticTask, generate

from conftest import grating_pipeline, write_pipeline


def extract(cfg, task, n, seed):
    generate(task, cfg.ingest, n=n, seed=seed, out_dir=cfg.pipeline.raw)
    report = ingest_files(discover([cfg.pipeline.raw]), cfg.ingest, cfg.pipeline.demos, jobs=1)
    assert report.n_rejected == 0
    demos = load_demoset(cfg.pipeline.demos)
    alignment = align_demos(demos, cfg.align)
    seg = segment(compute_criteria(alignment.aligned, cfg.criteria), cfg.segment, alignment)
    bounds = demo_boundaries(seg, alignment)
    ev = evaluate({d.demo_id: (d.t, true_labels(d, cfg.evaluate), bounds[d.demo_id]) for d in demos}, 1.0)
    return seg, ev


def summary(seg):
    return [(s.frame, "".join(v[0] for v in s.variables.values())) for s in seg.states]


def test_grating_gives_the_three_states_of_the_paper(tmp_path):
    cfg = load_config(grating_pipeline(tmp_path))
    seg, ev = extract(cfg, GRATING_TASK, n=9, seed=1)
    assert summary(seg) == [("grater", "ppp"), ("grater", "ppf"), ("bowl", "ppp")]
    assert ev.pooled["recall"] == 1.0 and ev.pooled["precision"] == 1.0  # every boundary within 1 s
    assert ev.pooled["mean_abs_error_s"] < 0.5
    assert seg.states[1].lam["z"] < 0  # force matters on the grater normal: stiffness lowered


def test_a_new_task_runs_with_only_a_pipeline_file(tmp_path):
    task = SyntheticTask(name="shelf", objects={
        "cup": ObjectLayout(distances_m=(0.3, 0.45, 0.6), bearing_rad=(-0.8, -0.3)),
        "board": ObjectLayout(distances_m=(0.4, 0.5), bearing_rad=(0.2, 0.6), tilt_rad=(0.0, 0.3)),
        "shelf": ObjectLayout(distances_m=(0.35, 0.5), bearing_rad=(1.2, 1.8), height_m=(-0.2, -0.1))},
        phases=(Reach("pick", "cup", (0, 0, 0.05)), Press("wipe", "board", (-0.05, 0, 0), stroke_m=0.1,
                                                         force_n=8.0, passes=(3, 4)),
                Reach("place", "shelf", (0, 0, 0.08))))
    cfg = load_config(write_pipeline(tmp_path, textwrap.dedent("""
        [ingest]
        rate_hz = 50
        [ingest.ee]
        pose_topic = "/arm/pose"
        wrench_topic = "/arm/ft"
        wrench_frame = "ee"
        [ingest.objects.cup]
        topic = "/mocap/cup"
        [ingest.objects.board]
        topic = "/tf"
        child_frame = "board"
        [ingest.objects.shelf]
        topic = "/mocap/shelf"
    """), name="shelf"))
    seg, ev = extract(cfg, task, n=9, seed=3)
    assert seg.frames == ("base", "cup", "board", "shelf")
    assert summary(seg) == [("cup", "ppp"), ("board", "ppf"), ("shelf", "ppp")]
    assert ev.pooled["f_measure"] == 1.0
