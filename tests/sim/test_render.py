"""Offscreen pictures of the grating world and video replays of recordings."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from test_record import make_trace, record

from lfdpipe.errors import InputError, LfdpipeError
from lfdpipe.sim.render import (
    DEFAULT_CAMERA,
    RenderError,
    SceneRenderer,
    render_recording,
    render_scenario,
    scenario_camera,
    video_format,
)
from lfdpipe.sim.scene import Scenario

REPO = Path(__file__).resolve().parents[2]


def test_scene_png_has_the_size_and_is_not_blank(tmp_path):
    out = render_scenario(None, tmp_path / "figs" / "scene.png", width=320, height=240)
    assert out == tmp_path / "figs" / "scene.png"
    image = np.asarray(Image.open(out).convert("RGB"), dtype=float)
    assert image.shape == (240, 320, 3)
    assert image.std() > 20.0  # not a blank or uniform picture
    assert (image.reshape(-1, 3) == 0).all(axis=1).mean() < 0.01  # no black sky: the floor fills the view
    assert sorted(p.name for p in out.parent.iterdir()) == ["scene.png"]  # atomic, no temp left


def test_default_camera_is_the_scenario_camera_of_the_default_scenario():
    cam = scenario_camera(Scenario())
    np.testing.assert_allclose(cam.lookat, DEFAULT_CAMERA.lookat, atol=1e-9)
    assert cam.azimuth == pytest.approx(DEFAULT_CAMERA.azimuth)


def test_the_arm_moves_in_the_picture():
    with SceneRenderer(None, width=160, height=120) as renderer:
        home = renderer.render()
        moved = renderer.render([0.8, 0.0, 0.0, 1.0, 0.0, -1.0, 0.0])
        with pytest.raises(ValueError, match="qpos"):
            renderer.render([0.0, 1.0])
    assert np.abs(home.astype(int) - moved.astype(int)).sum(axis=2).astype(bool).mean() > 0.01


def test_named_camera_and_bad_camera():
    with SceneRenderer(None, width=64, height=48, camera="overview") as renderer:
        assert renderer.render().shape == (48, 64, 3)
    with pytest.raises(ValueError, match="no camera named"):
        SceneRenderer(None, width=64, height=48, camera="nope")


def test_unavailable_rendering_is_a_clear_error(monkeypatch, tmp_path):
    from lfdpipe.sim import render

    def no_gl(*args, **kwargs):
        raise render.mujoco.FatalError("an OpenGL platform library has not been loaded")

    monkeypatch.setattr(render.mujoco, "Renderer", no_gl)
    with pytest.raises(RenderError, match="rendering is unavailable.*MUJOCO_GL") as info:
        render_scenario(None, tmp_path / "x.png", width=64, height=48)
    assert isinstance(info.value, LfdpipeError)
    assert not (tmp_path / "x.png").exists()


def test_video_format_choice(monkeypatch):
    import importlib.util

    assert video_format("gif") == "gif"
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "av" else real(name, *a))
    assert video_format("auto") == "webp"
    with pytest.raises(RenderError, match="PyAV"):
        video_format("mp4")
    with pytest.raises(ValueError, match="format"):
        video_format("avi")


@pytest.mark.slow  # about 2.5 s, more on a busy machine
def test_recording_render_has_one_frame_per_tick_and_a_contact_sheet(tmp_path):
    trace = make_trace(duration_s=2.0, rate_hz=200.0, joint_amplitude=0.4)
    mcap = record(tmp_path / "demo.mcap", seed=4, trace=trace)
    out = render_recording(mcap, tmp_path / "video" / "demo.mp4", fps=10, width=160, height=120,
                           format="webp", contact_sheet=4)
    assert out == tmp_path / "video" / "demo.webp"
    with Image.open(out) as video:
        assert video.size == (160, 120)
        assert video.n_frames == 21  # 0, 0.1, ..., 2.0 s
        video.seek(0)
        first = np.asarray(video.convert("RGB"), dtype=int)
        video.seek(10)
        middle = np.asarray(video.convert("RGB"), dtype=int)
    assert np.abs(first - middle).mean() > 1.0  # the arm moved
    sheet = Image.open(tmp_path / "video" / "demo_sheet.png")
    assert sheet.size == (3 * 160, 2 * 120)
    assert sorted(p.name for p in out.parent.iterdir()) == ["demo.webp", "demo_sheet.png"]


def test_gif_at_double_speed(tmp_path):
    mcap = record(tmp_path / "demo.mcap", seed=4, trace=make_trace(duration_s=2.0, rate_hz=200.0))
    out = render_recording(mcap, tmp_path / "demo", fps=5, speed=2.0, width=96, height=72, format="gif",
                           contact_sheet=0, annotate=False)
    assert out.suffix == ".gif"
    with Image.open(out) as video:
        assert video.n_frames == 6  # 0, 0.4, ..., 2.0 s
    assert not (tmp_path / "demo_sheet.png").exists()


def test_a_recording_without_joint_states_is_a_clear_error(tmp_path):
    from lfdpipe.config import load_config
    from lfdpipe.synthetic import GRATING_TASK, generate

    cfg = load_config(REPO / "pipelines" / "grating.toml")
    path = generate(GRATING_TASK, cfg.ingest, n=1, seed=1, out_dir=tmp_path)[0]
    with pytest.raises(InputError, match="joint_states"):
        render_recording(path, tmp_path / "x.webp", width=64, height=48)


def test_renders_when_mujoco_was_imported_before_mujoco_gl_was_set(tmp_path):
    """lfdpipe.sim's __init__ imports mujoco before render.py can set MUJOCO_GL."""
    script = textwrap.dedent(f"""
        import os
        os.environ.pop("MUJOCO_GL", None)
        import mujoco  # picks its GL platform now, with MUJOCO_GL unset
        from lfdpipe.sim.render import render_scenario
        assert os.environ["MUJOCO_GL"] == "egl"
        render_scenario(None, {str(tmp_path / "s.png")!r}, width=64, height=48)
    """)
    env = {k: v for k, v in os.environ.items() if k != "MUJOCO_GL"}
    result = subprocess.run([sys.executable, "-c", script], check=False, env=env, capture_output=True, text=True,
                            timeout=120, cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert Image.open(tmp_path / "s.png").size == (64, 48)


def test_mp4_when_pyav_is_installed(tmp_path):
    av = pytest.importorskip("av", reason="PyAV (the `video` extra) not installed: MP4 falls back to WebP")
    mcap = record(tmp_path / "demo.mcap", seed=4, trace=make_trace(duration_s=2.0, rate_hz=200.0,
                                                                   joint_amplitude=0.4))
    out = render_recording(mcap, tmp_path / "demo.mp4", fps=10, width=160, height=120, contact_sheet=0)
    assert out.suffix == ".mp4"
    with av.open(str(out)) as container:
        stream = container.streams.video[0]
        frames = [f.to_ndarray(format="rgb24") for f in container.decode(stream)]
    assert len(frames) == 21 and frames[0].shape == (120, 160, 3)
    assert np.abs(frames[0].astype(int) - frames[10].astype(int)).mean() > 1.0  # the arm moved
