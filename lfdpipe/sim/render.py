"""Pictures and videos of the grating world (MuJoCo offscreen rendering).

- :func:`render_scenario`: a PNG of a :class:`~lfdpipe.sim.scene.Scenario` at
  its initial pose (``home`` or ``q_init``).
- :func:`render_recording`: replay a recorded demonstration (an MCAP written by
  :func:`lfdpipe.sim.record.record_mcap`) as a video, plus a PNG contact sheet.
- :class:`SceneRenderer`: the renderer both use, for other callers (replay).

Headless OpenGL
---------------
MuJoCo picks its OpenGL platform from the environment variable ``MUJOCO_GL``
when ``mujoco`` is first imported. This module sets ``MUJOCO_GL=egl`` with
``os.environ.setdefault`` before it imports ``mujoco`` (EGL works headless with
Mesa; ``osmesa`` needs Debian's ``libosmesa6``; ``glfw`` needs a display). But
importing ``lfdpipe.sim.render`` first runs ``lfdpipe/sim/__init__.py``, which
imports ``mujoco``; so when the renderer is created, the GL context class named
by ``MUJOCO_GL`` *now* is used even if ``mujoco`` was imported before the
variable was set. If no context can be made, :class:`RenderError` (an
:class:`~lfdpipe.errors.LfdpipeError`) says so in one line. Set ``MUJOCO_GL``
yourself to choose another backend.

Video format
------------
``format="auto"`` writes MP4 (H.264) when PyAV (``import av``) is importable
— an optional dependency, not installed by default — and otherwise an
animated **WebP** with Pillow (lossy, quality 80): full colour, several times
smaller than a GIF of the same frames, played by every current browser and
shown inline on GitHub. GIF (256 colours) is the fallback when Pillow lacks
WebP. The suffix of ``out_path`` is set to the format written, and the path
written is returned. Pillow encodes the animation at the end, so its frames
are held in memory (``width × height × 3`` bytes each: 0.9 MB at 640 × 480, so
about 550 MB for 30 s at 20 fps); PyAV streams them.
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import importlib
import importlib.util
import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Self

import mujoco
import numpy as np

from lfdpipe.errors import InputError, LfdpipeError
from lfdpipe.sim.scene import ARM_JOINTS, Scenario, build_model, make_data

__all__ = [
    "DEFAULT_CAMERA",
    "Camera",
    "RenderError",
    "SceneRenderer",
    "render_recording",
    "render_scenario",
    "scenario_camera",
    "video_format",
]

log = logging.getLogger(__name__)

_GL_MODULES = {"egl": "mujoco.egl", "osmesa": "mujoco.osmesa", "glfw": "mujoco.glfw"}
_SUFFIXES = {"mp4": ".mp4", "webp": ".webp", "gif": ".gif"}
#: Rendering-only half-size of the floor plane, m: large enough that no view
#: above the table sees past it (planes are infinite for collisions anyway).
_FLOOR_HALF_SIZE = 12.0


class RenderError(LfdpipeError):
    """Rendering is unavailable (no OpenGL context) or a video cannot be written."""

    def __init__(self, message: str, source: str | Path | None = None):
        super().__init__(source, message)


@dataclass(frozen=True)
class Camera:
    """A free (orbiting) camera.

    Parameters
    ----------
    lookat : tuple of 3 float
        Point looked at, m, base frame.
    distance : float
        From the camera to ``lookat``, m.
    azimuth : float
        Heading of the viewing direction about base z, degrees (MuJoCo's
        convention: at 0 the camera looks along +x, at -90 along -y).
    elevation : float
        Pitch of the viewing direction, degrees (negative looks down).
    """

    lookat: tuple[float, float, float] = (0.38, -0.22, 0.22)
    distance: float = 1.55
    azimuth: float = -135.0
    elevation: float = -38.0

    def to_mjv(self) -> mujoco.MjvCamera:
        cam = mujoco.MjvCamera()
        cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        cam.lookat[:] = self.lookat
        cam.distance = self.distance
        cam.azimuth = self.azimuth
        cam.elevation = self.elevation
        return cam


DEFAULT_CAMERA = Camera()
"""The view of the default :class:`Scenario` (``reports/grating/figures/scene.png``): from the
front left, above, facing the grater's blade, with the bowl behind it and the whole arm."""


def scenario_camera(scenario: Scenario) -> Camera:
    """A camera that shows the robot, the grater's blade and the bowl of ``scenario``.

    It looks at a point between the objects and the arm, from 45° to the side of
    the blade's normal (so the blade face is seen and the arm not hidden behind
    it), 38° from above. For the default scenario it is :data:`DEFAULT_CAMERA`.
    """
    g, b = np.asarray(scenario.grater_position), np.asarray(scenario.bowl_position)
    mid = 0.5 * (g + b)
    lookat = (float(0.5 * mid[0] + 0.5 * 0.285), float(0.5 * mid[1] - 0.095), 0.22)
    azimuth = math.degrees(scenario.grater_yaw) + 135.0
    azimuth = (azimuth + 180.0) % 360.0 - 180.0
    return Camera(lookat=lookat, distance=DEFAULT_CAMERA.distance, azimuth=azimuth,
                  elevation=DEFAULT_CAMERA.elevation)


def _make_renderer(model: mujoco.MjModel, width: int, height: int) -> mujoco.Renderer:
    """``mujoco.Renderer`` with the GL backend named by ``MUJOCO_GL`` now (see module docstring)."""
    glob = model.vis.global_
    glob.offwidth = max(int(glob.offwidth), width)
    glob.offheight = max(int(glob.offheight), height)
    backend = os.environ.get("MUJOCO_GL", "").strip().lower()
    try:
        from mujoco.rendering.classic import gl_context
    except ImportError:  # another mujoco layout: let it choose
        gl_context = None
    context_cls = None
    if gl_context is not None and backend in _GL_MODULES and getattr(gl_context, "_MUJOCO_GL", backend) != backend:
        try:
            context_cls = importlib.import_module(_GL_MODULES[backend]).GLContext
        except Exception as exc:  # noqa: BLE001 - e.g. a missing libEGL / libOSMesa
            raise RenderError(f"rendering is unavailable: MUJOCO_GL={backend} cannot be loaded"
                              f" ({type(exc).__name__}: {exc})") from None
    try:
        if context_cls is None:
            return mujoco.Renderer(model, height=height, width=width)
        previous = gl_context.GLContext
        gl_context.GLContext = context_cls
        try:
            return mujoco.Renderer(model, height=height, width=width)
        finally:
            gl_context.GLContext = previous
    except Exception as exc:  # noqa: BLE001 - mujoco.FatalError, RuntimeError, OSError, ...
        raise RenderError(
            f"rendering is unavailable: MuJoCo could not create an OpenGL context with"
            f" MUJOCO_GL={backend or '(unset)'} ({type(exc).__name__}: {exc}); headless machines need"
            f" MUJOCO_GL=egl (libEGL, e.g. Mesa) or osmesa (libosmesa6)") from None


class SceneRenderer:
    """Offscreen renderer of one scenario; a context manager.

    Parameters
    ----------
    scenario : Scenario, optional
        ``Scenario()`` when ``None``; the model is built with :func:`build_model`.
    width, height : int
        Image size, pixels.
    camera : Camera or str, optional
        A :class:`Camera`, the name of a camera of the model (``"overview"``),
        or ``None`` for :func:`scenario_camera`.

    Attributes
    ----------
    model, data : mujoco.MjModel, mujoco.MjData
        ``data`` starts at the scenario's initial pose (:func:`make_data`).

    Raises
    ------
    RenderError
        No OpenGL context (see the module docstring).
    """

    def __init__(self, scenario: Scenario | None = None, *, width: int = 960, height: int = 720,
                 camera: Camera | str | None = None):
        for name, value in (("width", width), ("height", height)):
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not 16 <= value <= 8192:
                raise ValueError(f"{name}: expected an image size of 16 to 8192 pixels, got {value!r}")
        self.scenario = Scenario() if scenario is None else scenario
        self.width, self.height = int(width), int(height)
        self.model = build_model(self.scenario)
        floor = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM, "floor")
        if floor >= 0:
            self.model.geom_size[floor, :2] = _FLOOR_HALF_SIZE
        self.data = make_data(self.model, self.scenario)
        if camera is None:
            camera = scenario_camera(self.scenario)
        if isinstance(camera, str):
            if mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_CAMERA, camera) < 0:
                raise ValueError(f"camera: the model has no camera named {camera!r}")
            self._camera: Any = camera
        elif isinstance(camera, Camera):
            self._camera = camera.to_mjv()
        else:
            raise TypeError(f"camera: expected a Camera, a camera name or None, got {type(camera).__name__}")
        self._qadr = [int(self.model.joint(name).qposadr[0]) for name in ARM_JOINTS]
        self._renderer = _make_renderer(self.model, self.width, self.height)

    def render(self, qpos: Sequence[float] | None = None) -> np.ndarray:
        """Image of the scene, arm joints at ``qpos`` (rad, ``j1``..``j7``; ``None`` keeps the current).

        Returns
        -------
        ndarray of uint8, shape (height, width, 3)
        """
        if qpos is not None:
            q = np.asarray(qpos, dtype=float)
            if q.shape != (len(ARM_JOINTS),):
                raise ValueError(f"qpos: expected {len(ARM_JOINTS)} joint positions, got shape {q.shape}")
            self.data.qpos[self._qadr] = q
            self.data.qvel[:] = 0.0
        mujoco.mj_forward(self.model, self.data)
        self._renderer.update_scene(self.data, camera=self._camera)
        return self._renderer.render().copy()

    def close(self) -> None:
        """Free the OpenGL context. Idempotent."""
        renderer, self._renderer = getattr(self, "_renderer", None), None
        if renderer is not None:
            renderer.close()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _save_image(image, path: Path) -> None:
    """Write a PIL image as PNG atomically."""
    from lfdpipe.io import atomic_path

    with atomic_path(path) as tmp:
        image.save(tmp, format="PNG", optimize=True)


def render_scenario(scenario: Scenario | None, path_png: str | os.PathLike, *, width: int = 960,
                    height: int = 720, camera: Camera | str | None = None) -> Path:
    """Write a PNG of ``scenario`` at its initial pose (``home`` or ``q_init``).

    Parameters
    ----------
    scenario : Scenario or None
        ``None`` for the default ``Scenario()``.
    path_png : str or PathLike
        Output file (folder created; written atomically).
    width, height : int
        Pixels.
    camera : Camera or str, optional
        See :class:`SceneRenderer`; by default :func:`scenario_camera` (the robot,
        the table, the grater with its blade and the bowl in view).

    Returns
    -------
    Path
        ``path_png``.

    Raises
    ------
    RenderError
        No OpenGL context.
    """
    from PIL import Image

    path = Path(path_png)
    with SceneRenderer(scenario, width=width, height=height, camera=camera) as renderer:
        pixels = renderer.render()
    _save_image(Image.fromarray(pixels), path)
    return path


# ---------------------------------------------------------------------------
# recordings


def video_format(requested: str = "auto") -> str:
    """The video format :func:`render_recording` writes for ``requested``.

    ``"auto"``: ``"mp4"`` when PyAV is importable, else ``"webp"`` when Pillow
    has WebP support, else ``"gif"``. An explicit ``"mp4"`` without PyAV, or
    ``"webp"`` without Pillow WebP support, raises :class:`RenderError`.
    """
    from PIL import features

    has_av = importlib.util.find_spec("av") is not None
    has_webp = bool(features.check("webp"))
    if requested == "auto":
        return "mp4" if has_av else ("webp" if has_webp else "gif")
    if requested not in _SUFFIXES:
        raise ValueError(f"format: expected 'auto' or one of {sorted(_SUFFIXES)}, got {requested!r}")
    if requested == "mp4" and not has_av:
        raise RenderError("format='mp4' needs PyAV (pip install av), which is not installed;"
                          " use format='auto' for an animated WebP")
    if requested == "webp" and not has_webp:
        raise RenderError("format='webp': this Pillow has no WebP support; use 'gif'")
    return requested


def _read_joint_states(path: Path, topic: str, epoch_ns: int | None) -> tuple[np.ndarray, np.ndarray]:
    """Header times (s since ``epoch_ns``, shape (n,)) and arm positions (rad, (n, 7)) of ``topic``."""
    from lfdpipe.ros2.decoded import read_decoded
    from lfdpipe.ros2.names import NS_PER_S

    stamps: list[int] = []
    rows: list[list[float]] = []
    for m in read_decoded(path, [topic]).messages:
        msg = m.msg
        index = {name: k for k, name in enumerate(msg.name)}
        missing = [j for j in ARM_JOINTS if j not in index]
        if missing or len(msg.position) != len(msg.name):
            raise InputError(path, f"topic {topic!r}: a JointState lacks positions of {missing or 'all'}")
        stamps.append(msg.header.stamp.sec * NS_PER_S + msg.header.stamp.nanosec)
        rows.append([msg.position[index[j]] for j in ARM_JOINTS])
    if len(stamps) < 1:
        raise InputError(path, f"topic {topic!r} not found or empty: render_recording needs the joint states")
    t_ns = np.asarray(stamps, dtype=np.int64)
    base = int(t_ns.min()) if epoch_ns is None else int(epoch_ns)
    t = (t_ns - base) / 1e9
    order = np.argsort(t, kind="stable")
    return t[order], np.asarray(rows, dtype=float)[order]


def _scenario_of(path: Path, stored: dict | None) -> Scenario:
    """``Scenario(**stored["scene"])``, or the default when the recording does not say."""
    scene = stored.get("scene") if isinstance(stored, dict) else None
    if not isinstance(scene, dict):
        log.info("%s: no /lfd/scenario 'scene' entry; rendering the default Scenario", path)
        return Scenario()
    try:
        return Scenario(**scene)
    except TypeError as exc:
        raise InputError(path, f"/lfd/scenario 'scene' does not describe a Scenario ({exc})") from None
    except LfdpipeError as exc:
        raise InputError(path, f"/lfd/scenario 'scene': {exc.message}") from None


def _annotate(image, text: str, font) -> None:
    from PIL import ImageDraw

    draw = ImageDraw.Draw(image)
    pad = max(4, image.height // 80)
    box = draw.textbbox((pad, pad), text, font=font)
    draw.rectangle((box[0] - pad // 2, box[1] - pad // 2, box[2] + pad // 2, box[3] + pad // 2), fill=(0, 0, 0))
    draw.text((pad, pad), text, fill=(255, 255, 255), font=font)


def _contact_sheet(frames: list, labels: list[str], columns: int, font_size: int):
    from PIL import Image, ImageFont

    w, h = frames[0].size
    scale = min(1.0, 480.0 / w)
    tw, th = max(1, round(w * scale)), max(1, round(h * scale))
    rows = math.ceil(len(frames) / columns)
    sheet = Image.new("RGB", (columns * tw, rows * th), (255, 255, 255))
    font = ImageFont.load_default(size=font_size)
    for k, (frame, label) in enumerate(zip(frames, labels)):
        tile = frame.resize((tw, th), Image.LANCZOS) if scale < 1.0 else frame.copy()
        _annotate(tile, label, font)
        sheet.paste(tile, ((k % columns) * tw, (k // columns) * th))
    return sheet


def _write_mp4(frames_iter, path: Path, fps: float, width: int, height: int) -> int:  # pragma: no cover
    """Encode RGB frames with PyAV (H.264, yuv420p); returns the frame count."""
    from fractions import Fraction

    import av

    count = 0
    container = av.open(str(path), mode="w", format="mp4")
    try:
        stream = container.add_stream("h264", rate=Fraction(fps).limit_denominator(1000))
        stream.width, stream.height, stream.pix_fmt = width, height, "yuv420p"
        for pixels in frames_iter:
            frame = av.VideoFrame.from_ndarray(pixels, format="rgb24")
            for packet in stream.encode(frame):
                container.mux(packet)
            count += 1
        for packet in stream.encode():
            container.mux(packet)
    finally:
        container.close()
    return count


def render_recording(mcap_path: str | os.PathLike, out_path: str | os.PathLike, *, fps: float = 20.0,
                     width: int = 640, height: int = 480, camera: Camera | str | None = None,
                     speed: float = 1.0, format: str = "auto", contact_sheet: int = 6,
                     annotate: bool = True, joint_topic: str = "/lwr/joint_states",
                     quality: int = 80) -> Path:
    """Replay a recorded demonstration as a video (and a PNG contact sheet).

    The scene is rebuilt from ``/lfd/scenario`` (``Scenario(**scenario["scene"])``;
    the default ``Scenario()`` when the recording has no ``scene`` entry); the
    grater and bowl stay at the scenario's poses. Each frame sets the arm's
    joint positions from ``joint_topic`` (linear interpolation of the header-stamped
    samples at the frame time) into ``qpos`` and calls ``mj_forward``.

    Parameters
    ----------
    mcap_path : str or PathLike
        A recording with ``sensor_msgs/msg/JointState`` on ``joint_topic`` (as
        :func:`lfdpipe.sim.record.record_mcap` writes).
    out_path : str or PathLike
        Video file; its suffix is replaced by the format's (``.mp4``, ``.webp``
        or ``.gif``). Written atomically.
    fps : float
        Frames per second of the video.
    width, height : int
        Pixels (even numbers for MP4).
    camera : Camera or str, optional
        See :class:`SceneRenderer`.
    speed : float
        Playback speed: recording seconds per video second. Frames are at
        recording times ``t0 + k · speed / fps`` from the first joint state ``t0`` up
        to the last one (within half its sample period, so that the jitter of the
        last stamp does not drop the final frame).
    format : {"auto", "mp4", "webp", "gif"}
        See :func:`video_format` and the module docstring.
    contact_sheet : int
        Number of evenly spaced frames tiled (3 per row) into
        ``<out stem>_sheet.png`` beside the video; 0 for none.
    annotate : bool
        Draw the recording time and the ``/lfd/phase`` label into each frame.
    joint_topic : str
    quality : int
        Lossy quality of WebP frames, 0–100.

    Returns
    -------
    Path
        The video written.

    Raises
    ------
    InputError
        Not a readable recording, no joint states, a ``scene`` that is no Scenario.
    RenderError
        No OpenGL context, or the requested format cannot be written.
    """
    from PIL import Image, ImageFont

    from lfdpipe.io import atomic_path
    from lfdpipe.sim.record import RigConfig, read_ground_truth

    mcap_path = Path(mcap_path)
    if not (isinstance(fps, (int, float)) and math.isfinite(fps) and fps > 0):
        raise ValueError(f"fps: expected a positive number, got {fps!r}")
    if not (isinstance(speed, (int, float)) and math.isfinite(speed) and speed > 0):
        raise ValueError(f"speed: expected a positive number, got {speed!r}")
    if isinstance(contact_sheet, bool) or not isinstance(contact_sheet, int) or contact_sheet < 0:
        raise ValueError(f"contact_sheet: expected a number of frames >= 0, got {contact_sheet!r}")
    fmt = video_format(format)
    if fmt == "mp4" and (width % 2 or height % 2):
        raise ValueError(f"MP4 (yuv420p) needs even image sizes, got {width} x {height}")
    out = Path(out_path).with_suffix(_SUFFIXES[fmt])

    gt = read_ground_truth(mcap_path, RigConfig())
    scenario = _scenario_of(mcap_path, gt.scenario)
    t_q, q = _read_joint_states(mcap_path, joint_topic, gt.epoch_ns)
    # up to the last joint state, within half a sample period (its stamp carries the sample-time jitter)
    half_period = 0.5 * float(np.median(np.diff(t_q))) if t_q.size > 1 else 0.0
    duration = float(t_q[-1] - t_q[0]) + half_period
    n_frames = math.floor(duration * fps / speed + 1e-9) + 1
    times = t_q[0] + np.arange(n_frames) * speed / fps
    q_frames = np.column_stack([np.interp(times, t_q, q[:, j]) for j in range(q.shape[1])])
    phases = gt.phase_at(times) if gt.phase.size else None
    labels = [f"t = {t:6.2f} s" + (f"   {phases[k]}" if phases is not None else "") for k, t in enumerate(times)]
    font = ImageFont.load_default(size=max(12, height // 30))
    sheet_index = (set(np.linspace(0, n_frames - 1, min(contact_sheet, n_frames)).round().astype(int).tolist())
                   if contact_sheet else set())
    sheet_frames: list = []
    sheet_labels: list[str] = []

    renderer = SceneRenderer(scenario, width=width, height=height, camera=camera)

    def frames():
        for k in range(n_frames):
            image = Image.fromarray(renderer.render(q_frames[k]))
            if k in sheet_index:
                sheet_frames.append(image.copy())
                sheet_labels.append(labels[k])
            if annotate:
                _annotate(image, labels[k], font)
            yield image

    with renderer, atomic_path(out) as tmp:
        if fmt == "mp4":  # pragma: no cover - PyAV is optional and not installed here
            _write_mp4((np.asarray(im) for im in frames()), tmp, fps, width, height)
        else:
            images = list(frames())
            duration_ms = 1000.0 / fps
            if fmt == "webp":
                images[0].save(tmp, format="WEBP", save_all=True, append_images=images[1:],
                               duration=round(duration_ms), loop=0, quality=quality, method=4)
            else:
                images[0].save(tmp, format="GIF", save_all=True, append_images=images[1:],
                               duration=round(duration_ms / 10) * 10, loop=0, optimize=False)
            del images
    if sheet_frames:
        sheet = _contact_sheet(sheet_frames, sheet_labels, columns=min(3, len(sheet_frames)),
                               font_size=max(12, min(height, 360) // 22))
        _save_image(sheet, out.with_name(out.stem + "_sheet.png"))
    log.info("%s: %d frames (%s, %.3g fps) -> %s", mcap_path, n_frames, fmt, fps, out)
    return out
