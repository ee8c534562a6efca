"""Seeded toy benchmark of primitive motion categories (PMCs), after RoboHow D5.2, chapter 2 (Table 2.1).

A series is a 7-D pose time series of an end effector (position, m, and unit quaternion
``(w, x, y, z)``, base frame) made of a random sequence of instances of five primitive motion
categories, :data:`PMC_NAMES`. Each PMC is one canonical motion (:func:`pmc_path`), defined in a
local frame with its start at the origin and its orientation path relative to the start
(identity at ``s = 0``); every orientation path is closed (it ends where it starts), so a
trajectory can be continuous in orientation without a rotation between instances, and so is its
quaternion path (it ends at ``+q``, not ``−q``: the screw makes two turns), so that identical
instances are identical 7-D arrays in a sign-continuous series.

=========================  ========  ===================================================================
PMC                        duration  canonical path, ``s`` in [0, 1) (progress, uniform in time)
=========================  ========  ===================================================================
``hyperbolic_paraboloid``  3.0 s     one loop of the saddle ``z = (H/R²)(x² − y²)``:
                                     ``(R cos θ, R sin θ, H cos 2θ)``, θ = 2πs, R = 0.06 m, H = 0.02 m;
                                     the tool follows the surface normal (tilts up to 34°)
``line``                   2.0 s     ``(L s, 0, 0)``, L = 0.20 m; orientation constant
``sine_wave``              3.0 s     ``(L s, A sin 2πks, 0)``, L = 0.20 m, A = 0.03 m, k = 2 periods;
                                     orientation constant
``helix``                  4.0 s     a circle with advance: ``(r cos θ, r sin θ, h θ / 2π)``,
                                     θ = 2πms, r = 0.04 m, m = 2 turns, h = 0.03 m per turn;
                                     orientation constant
``pure_screw``             3.0 s     a rotation about the local x axis with translation along it:
                                     ``(d s, 0, 0)``, d = 0.10 m, while making two turns (4π) about x
=========================  ========  ===================================================================

(Positions are shifted so that each path starts at the origin.) The tool's base orientation is
:data:`TOOL_BASE`, ``Ry(3π/4)``: its z axis forward and 45° below the horizontal (a tool-down
orientation is a half turn, ``w = 0``, whose quaternion sign the noise would pick at random per
series), and the first instance of every series starts at :data:`START_POS` (m).

Instance variation per experiment (``exp``), as the chapter's Table 2.1:

- **Exp 1**, invariant PMCs: every instance of a PMC is identical, starting at :data:`START_POS`
  with orientation :data:`TOOL_BASE` (so the series jumps back at every boundary);
- **Exp 2**, translated: each instance starts where the previous one ended (a continuous
  trajectory); the first start is drawn uniformly within ±:data:`START_BOX_M` of
  :data:`START_POS` per axis. The chapter: "the only difference between motion primitives within a
  PMC is their position in space";
- **Exp 3**, translated and rotated: as Exp 2, and each instance is turned by its own uniformly
  random rotation ``R`` (:meth:`scipy.spatial.transform.Rotation.random`) about its start.

With ``scale=True`` (Exp 2 and 3 only; the chapter's PMCs are "subject to translation, rotation and
scaling in space and time", its Table does not scale) each instance's duration and the size of its
position path are multiplied by factors drawn uniformly from :data:`SCALE_RANGE`, independently;
the orientation path (its angles) is not scaled.

How a rotated instance carries the tool (``orientation``):

- ``"continuous"`` (default): the position path and the rotational motion are turned by ``R``
  (``p = p₀ + R a p_c(s)``, ``q(s) = R Q_c(s) R⁻¹ q₀``, with ``q₀`` where the previous instance left
  the tool): the series is continuous in position and orientation, and the tool's orientation
  relative to the path differs between instances (as a different mounting of the tool would);
- ``"rigid"``: the whole instance, tool included, is a rigid copy (``q(s) = R Q_c(s) Q_base``): the
  orientation jumps at boundaries in Exp 3, and body-frame velocities of instances of one PMC are
  equal (:mod:`lfdpipe.segmenters.invariant`).

In Exp 1 and 2 (``R`` = identity, closed orientation paths) the two coincide.

A series holds :data:`N_PRIMITIVES` instances by default; the first PMC is drawn uniformly and each
next one uniformly from the other four (a PMC recurs within and across series, never twice in a
row, so every boundary is a change of label). Samples are at :data:`RATE_HZ`, instance ``j`` covering
``round(duration · RATE_HZ)`` samples from ``s = 0``; the next instance's first sample is the
previous one's ``s = 1``. Measurement noise is added to every sample: N(0, :data:`POS_NOISE_M`) per
position axis and a world-frame rotation vector N(0, σ) per axis, σ = :data:`ROT_NOISE_DEG` / √3
(RMS angle :data:`ROT_NOISE_DEG`).

Determinism: series ``i`` of ``generate_series(exp, n, seed)`` draws from the ``i``-th child of
``numpy.random.SeedSequence(seed)`` (so it does not depend on ``n``), in a fixed order: the PMC
sequence, the first start (Exp 2, 3), then per instance its rotation (Exp 3) and scale factors
(``scale``), then the noise.

Recordings (:func:`generate`, ``lfdpipe synthetic primitives``): one ROS 2 MCAP per series through
the lab-rig recorder (:func:`lfdpipe.sim.record.record_mcap`, :data:`PRIMITIVES_RIG`): the EE pose
(``PoseStamped`` on the pipeline's ``[ingest.ee] pose_topic``) at 100 Hz without jitter (the
series' own samples), 1–4 ms transport latency, no wrench (position-only: ``[ingest.ee] force =
false``), no objects, joints or tool transform. Ground truth for evaluation only: ``/lfd/phase``
(``std_msgs/msg/String``, the PMC name of every sample, at the sample's time, no latency: what
:func:`lfdpipe.evaluate.labels.true_labels` reads) and ``/lfd/scenario`` (one JSON string: the
experiment, options and every instance — PMC, start and end in s, start position, rotation, scale
factors).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from lfdpipe.config import PRIMITIVE_ORIENTATIONS, EeConfig, IngestConfig
from lfdpipe.errors import ConfigError
from lfdpipe.rotations import rotation_from_wxyz, rotation_to_wxyz, sign_continuous

PMC_NAMES: tuple[str, ...] = ("hyperbolic_paraboloid", "line", "sine_wave", "helix", "pure_screw")
"""The five primitive motion categories; a label index is a position in this tuple."""

DURATIONS_S: dict[str, float] = {"hyperbolic_paraboloid": 3.0, "line": 2.0, "sine_wave": 3.0, "helix": 4.0,
                                 "pure_screw": 3.0}
"""Nominal duration of each PMC, s (before time scaling)."""

EXPERIMENTS = (1, 2, 3)
RATE_HZ = 100.0
"""Sample rate of every series, Hz."""
N_PRIMITIVES = 6
"""Instances per series by default."""
POS_NOISE_M = 0.0003
"""σ of the position measurement noise per axis, m."""
ROT_NOISE_DEG = 0.1
"""RMS angle of the orientation measurement noise, degrees."""
START_POS = (0.45, 0.0, 0.40)
"""Start of the first instance of a series (Exp 1: of every instance), m, base frame."""
START_BOX_M = 0.10
"""Exp 2, 3: the first start is drawn uniformly within ± this of :data:`START_POS` per axis, m."""
SCALE_RANGE = (0.6, 1.5)
"""With ``scale``: the range of the duration and amplitude factors (drawn uniformly, independently)."""
TOOL_BASE = Rotation.from_euler("y", 0.75 * np.pi)
"""The tool's base orientation: its z axis forward (+x) and 45° below the horizontal; ``w = cos 67.5°``."""

PHASE_TOPIC = "/lfd/phase"
SCENARIO_TOPIC = "/lfd/scenario"
POSE_TOPIC = "/lwr/ee_pose"
"""The EE pose topic when no pipeline file names one (``lfdpipe synthetic primitives`` without ``--config``)."""
GENERATOR_VERSION = "1"
"""Version of the series :func:`generate_series` draws for given arguments (bumped when they change)."""

# Canonical parameters (m, periods, turns); see the module docstring's table.
_SADDLE_R, _SADDLE_H = 0.06, 0.02
_LINE_L = 0.20
_SINE_L, _SINE_A, _SINE_K = 0.20, 0.03, 2
_HELIX_R, _HELIX_TURNS, _HELIX_PITCH = 0.04, 2, 0.03
_SCREW_D, _SCREW_ANGLE = 0.10, 4 * np.pi   # two turns: one would end the quaternion path at −q


def _saddle(s: np.ndarray) -> tuple[np.ndarray, Rotation]:
    th = 2 * np.pi * s
    x, y = _SADDLE_R * np.cos(th), _SADDLE_R * np.sin(th)
    pos = np.column_stack([x, y, _SADDLE_H * np.cos(2 * th)])
    k = _SADDLE_H / _SADDLE_R**2                       # z = k (x² − y²)
    normal = np.column_stack([-2 * k * x, 2 * k * y, np.ones_like(x)])
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    axis = np.cross(normal[0], normal)                 # the least rotation taking the start normal to n(s)
    sin = np.linalg.norm(axis, axis=1)
    angle = np.arctan2(sin, normal @ normal[0])
    rotvec = np.where(sin[:, None] > 1e-12, axis * (angle / np.where(sin > 1e-12, sin, 1.0))[:, None], 0.0)
    return pos, Rotation.from_rotvec(rotvec)


def _line(s: np.ndarray) -> tuple[np.ndarray, Rotation]:
    zeros = np.zeros_like(s)
    return np.column_stack([_LINE_L * s, zeros, zeros]), Rotation.identity(s.size)


def _sine(s: np.ndarray) -> tuple[np.ndarray, Rotation]:
    pos = np.column_stack([_SINE_L * s, _SINE_A * np.sin(2 * np.pi * _SINE_K * s), np.zeros_like(s)])
    return pos, Rotation.identity(s.size)


def _helix(s: np.ndarray) -> tuple[np.ndarray, Rotation]:
    th = 2 * np.pi * _HELIX_TURNS * s
    pos = np.column_stack([_HELIX_R * np.cos(th), _HELIX_R * np.sin(th), _HELIX_PITCH * th / (2 * np.pi)])
    return pos, Rotation.identity(s.size)


def _screw(s: np.ndarray) -> tuple[np.ndarray, Rotation]:
    zeros = np.zeros_like(s)
    return (np.column_stack([_SCREW_D * s, zeros, zeros]),
            Rotation.from_rotvec(np.column_stack([_SCREW_ANGLE * s, zeros, zeros])))


_PATHS = {"hyperbolic_paraboloid": _saddle, "line": _line, "sine_wave": _sine, "helix": _helix,
          "pure_screw": _screw}


def pmc_path(name: str, s: np.ndarray) -> tuple[np.ndarray, Rotation]:
    """The canonical motion of a PMC at progress ``s``.

    Parameters
    ----------
    name : str
        One of :data:`PMC_NAMES`.
    s : ndarray, shape (n,)
        Progress, 0 at the start and 1 at the end.

    Returns
    -------
    pos : ndarray, shape (n, 3)
        Position in the PMC's local frame, m, ``pos(0) = 0``.
    rot : Rotation, n rotations
        Orientation change from the start, in the local frame (applied on the left of the start
        orientation); identity at ``s = 0`` and at ``s = 1``.

    Raises
    ------
    ValueError
        An unknown name.
    """
    if name not in _PATHS:
        raise ValueError(f"unknown PMC {name!r} (expected one of: {', '.join(PMC_NAMES)})")
    s = np.asarray(s, dtype=np.float64).reshape(-1)
    pos, rot = _PATHS[name](np.concatenate([[0.0], s]))
    return pos[1:] - pos[0], rot[1:]


@dataclass(frozen=True)
class Instance:
    """One instance of a PMC in a series.

    Attributes
    ----------
    pmc : str
        Its PMC, one of :data:`PMC_NAMES`.
    start_s, end_s : float
        Time of its first sample and of the next instance's first sample (the series' end for the
        last one), s.
    start_pos : tuple of 3 floats
        Its start position ``p₀``, m, base frame.
    rotation_wxyz : tuple of 4 floats
        Its rotation ``R`` (identity but in Exp 3), ``(w, x, y, z)``.
    start_quat_wxyz : tuple of 4 floats
        The tool's orientation at its start ``q₀`` (noise-free), ``(w, x, y, z)``.
    time_scale, amplitude : float
        Its duration and size factors (1 without ``scale``).
    """

    pmc: str
    start_s: float
    end_s: float
    start_pos: tuple[float, float, float]
    rotation_wxyz: tuple[float, float, float, float]
    start_quat_wxyz: tuple[float, float, float, float]
    time_scale: float = 1.0
    amplitude: float = 1.0

    def to_dict(self) -> dict:
        return {"pmc": self.pmc, "start_s": self.start_s, "end_s": self.end_s, "start_pos": list(self.start_pos),
                "rotation_wxyz": list(self.rotation_wxyz), "start_quat_wxyz": list(self.start_quat_wxyz),
                "time_scale": self.time_scale, "amplitude": self.amplitude}


@dataclass(frozen=True, eq=False)
class PrimitiveSeries:
    """One series of the benchmark, sampled at ``rate_hz``.

    Attributes
    ----------
    t : ndarray, shape (n,)
        s from the start, ``k / rate_hz``.
    pos : ndarray, shape (n, 3)
        Measured end-effector position (noise added), m, base frame.
    quat : ndarray, shape (n, 4)
        Measured orientation ``(w, x, y, z)``, unit, sign-continuous.
    clean_pos, clean_quat : ndarray, shapes (n, 3) and (n, 4)
        The same without noise.
    labels : ndarray of int, shape (n,)
        The PMC of every sample, an index into :data:`PMC_NAMES`.
    instances : tuple of Instance
        The instances in order.
    exp : int
        The experiment, 1, 2 or 3.
    rate_hz : float
    """

    t: np.ndarray
    pos: np.ndarray
    quat: np.ndarray
    clean_pos: np.ndarray
    clean_quat: np.ndarray
    labels: np.ndarray
    instances: tuple[Instance, ...]
    exp: int
    rate_hz: float = RATE_HZ

    @property
    def pose(self) -> np.ndarray:
        """Measured pose ``[x, y, z, qw, qx, qy, qz]``, shape (n, 7), m."""
        return np.column_stack([self.pos, self.quat])

    @property
    def label_names(self) -> np.ndarray:
        """The PMC name of every sample, shape (n,), str."""
        return np.asarray(PMC_NAMES)[self.labels]

    @property
    def boundaries_s(self) -> np.ndarray:
        """True boundaries: the start of every instance after the first, shape (n_instances − 1,), s."""
        return np.array([inst.start_s for inst in self.instances[1:]])

    def instance_slice(self, j: int) -> slice:
        """The samples of instance ``j``."""
        lo = int(round(self.instances[j].start_s * self.rate_hz))
        hi = int(round(self.instances[j].end_s * self.rate_hz))
        return slice(lo, hi)


def _sequence(rng: np.random.Generator, n: int) -> list[int]:
    seq = [int(rng.integers(len(PMC_NAMES)))]
    for _ in range(n - 1):
        nxt = int(rng.integers(len(PMC_NAMES) - 1))
        seq.append(nxt + (nxt >= seq[-1]))   # uniform over the other four
    return seq


def _check(exp: int, n_primitives: int, scale: bool, orientation: str, rate_hz: float) -> None:
    if exp not in EXPERIMENTS:
        raise ValueError(f"exp: expected 1, 2 or 3, got {exp!r}")
    if not isinstance(n_primitives, (int, np.integer)) or n_primitives < 1:
        raise ValueError(f"n_primitives: expected an integer >= 1, got {n_primitives!r}")
    if scale and exp == 1:
        raise ValueError("scale: Exp 1 has invariant PMCs (no scaling); scale applies to Exp 2 and 3")
    if orientation not in PRIMITIVE_ORIENTATIONS:
        raise ValueError(f"orientation: expected one of {PRIMITIVE_ORIENTATIONS}, got {orientation!r}")
    if not rate_hz > 0:
        raise ValueError(f"rate_hz: expected a positive rate, got {rate_hz!r}")


def draw_series(rng: np.random.Generator, exp: int, *, n_primitives: int = N_PRIMITIVES, scale: bool = False,
                orientation: str = "continuous", rate_hz: float = RATE_HZ, pos_noise_m: float = POS_NOISE_M,
                rot_noise_deg: float = ROT_NOISE_DEG) -> PrimitiveSeries:
    """Draw one series of experiment ``exp`` (see the module docstring for the model and draw order).

    Parameters
    ----------
    rng : numpy.random.Generator
        Every draw comes from it.
    exp : {1, 2, 3}
        1 invariant instances, 2 translated (continuous), 3 translated and rotated.
    n_primitives : int
        Instances in the series.
    scale : bool
        Scale every instance's duration and size (Exp 2 and 3).
    orientation : {"continuous", "rigid"}
        How a rotated instance carries the tool.
    rate_hz : float
        Sample rate, Hz.
    pos_noise_m, rot_noise_deg : float
        Measurement noise: σ per position axis (m) and RMS rotation angle (degrees).

    Returns
    -------
    PrimitiveSeries

    Raises
    ------
    ValueError
        An argument out of range (the message names it).
    """
    _check(exp, n_primitives, scale, orientation, rate_hz)
    seq = _sequence(rng, n_primitives)
    start = np.asarray(START_POS, dtype=np.float64)
    if exp > 1:
        start = start + rng.uniform(-START_BOX_M, START_BOX_M, 3)
    q_start = TOOL_BASE
    pos_parts, rot_parts, label_parts, instances = [], [], [], []
    k0 = 0
    for idx in seq:
        name = PMC_NAMES[idx]
        rot = Rotation.random(rng=rng) if exp == 3 else Rotation.identity()
        f_t, f_a = (rng.uniform(*SCALE_RANGE), rng.uniform(*SCALE_RANGE)) if scale else (1.0, 1.0)
        n = max(2, int(round(DURATIONS_S[name] * f_t * rate_hz)))
        local_pos, local_rot = pmc_path(name, np.arange(n + 1) / n)   # the last sample is the end (s = 1)
        if exp == 1:
            start, q_start = np.asarray(START_POS, dtype=np.float64), TOOL_BASE
        world_pos = start + rot.apply(f_a * local_pos)
        if orientation == "rigid":
            world_rot = rot * local_rot * TOOL_BASE
        else:
            world_rot = rot * local_rot * rot.inv() * q_start
        instances.append(Instance(pmc=name, start_s=k0 / rate_hz, end_s=(k0 + n) / rate_hz,
                                  start_pos=tuple(float(v) for v in start),
                                  rotation_wxyz=tuple(float(v) for v in rotation_to_wxyz(rot)),
                                  start_quat_wxyz=tuple(float(v) for v in rotation_to_wxyz(world_rot[0])),
                                  time_scale=float(f_t), amplitude=float(f_a)))
        pos_parts.append(world_pos[:-1])
        rot_parts.append(rotation_to_wxyz(world_rot[:-1]))
        label_parts.append(np.full(n, idx))
        start, q_start = world_pos[-1], world_rot[-1]
        k0 += n
    clean_pos = np.concatenate(pos_parts)
    clean_quat = sign_continuous(np.concatenate(rot_parts))
    noise_p = rng.normal(0.0, pos_noise_m, clean_pos.shape)
    noise_r = rng.normal(0.0, np.radians(rot_noise_deg) / np.sqrt(3.0), clean_pos.shape)
    quat = sign_continuous(rotation_to_wxyz(Rotation.from_rotvec(noise_r) * rotation_from_wxyz(clean_quat)))
    t = np.arange(k0) / rate_hz
    return PrimitiveSeries(t=t, pos=clean_pos + noise_p, quat=quat, clean_pos=clean_pos, clean_quat=clean_quat,
                           labels=np.concatenate(label_parts), instances=tuple(instances), exp=int(exp),
                           rate_hz=float(rate_hz))


def generate_series(exp: int, n: int, seed: int, **options) -> list[PrimitiveSeries]:
    """``n`` series of experiment ``exp``; series ``i`` from the ``i``-th child of ``SeedSequence(seed)``.

    ``options`` are those of :func:`draw_series` (``n_primitives``, ``scale``, ``orientation``,
    ``rate_hz``, noise levels).
    """
    return [draw_series(np.random.default_rng(child), exp, **options)
            for child in np.random.SeedSequence(seed).spawn(n)]


# ---------------------------------------------------------------------------------------------
# recordings


def _rig(ingest: IngestConfig, source: str | Path | None = None):
    from lfdpipe.sim.record import RigConfig

    if ingest.ee.force:
        raise ConfigError(source, "ingest.ee.force: the primitives benchmark records position only (set"
                                  " [ingest.ee] force = false)")
    if ingest.objects:
        raise ConfigError(source, f"ingest.objects: the primitives benchmark has no objects (remove"
                                  f" {', '.join(ingest.object_names)})")
    if ingest.ee.pose_topic is None:
        raise ConfigError(source, "ingest.ee.pose_topic not set (the primitives benchmark records MCAP)")
    return RigConfig(pose_hz=RATE_HZ, phase_hz=RATE_HZ, jitter=0.0, latency_s=(0.001, 0.004),
                     ee_pose_topic=ingest.ee.pose_topic, wrench_topic=None, joint_topic=None, tcp_topic=None,
                     recording_topic=None, object_topics=(), phase_topic=PHASE_TOPIC,
                     scenario_topic=SCENARIO_TOPIC)


DEFAULT_INGEST = IngestConfig(rate_hz=RATE_HZ, ee=EeConfig(pose_topic=POSE_TOPIC, force=False))
"""The ``[ingest]`` the recordings are written for when no pipeline file is given."""


def _trace(series: PrimitiveSeries, scenario: dict):
    from lfdpipe.sim.trace import SimTrace

    zeros = np.zeros_like(series.pos)
    return SimTrace(t=series.t, ee_pos=series.pos, ee_quat=series.quat, ee_force=zeros, ee_torque=zeros,
                    objects={}, phase=series.labels, phase_labels=PMC_NAMES, scenario=scenario,
                    rate_hz=series.rate_hz, tcp_offset_m=None)


def generate(exp: int, n: int, seed: int, out_dir: str | Path, ingest: IngestConfig = DEFAULT_INGEST, *,
             n_primitives: int = N_PRIMITIVES, scale: bool = False, orientation: str = "continuous",
             source: str | Path | None = None) -> list[Path]:
    """Write ``n`` series of experiment ``exp`` as ``series_00.mcap`` … into ``out_dir``; same seed, same bytes.

    Series ``i`` is ``generate_series(exp, n, seed, ...)[i]``; its recording's draws (latency)
    continue its generator. The recordings' clocks start at ``1000 (i + 1)`` s: an epoch small
    enough that label times subtract exactly in float64 (:mod:`lfdpipe.evaluate.labels`).

    Parameters
    ----------
    exp, n, seed, n_primitives, scale, orientation
        As :func:`draw_series` and :func:`generate_series`.
    out_dir : str or Path
        Folder, created.
    ingest : IngestConfig
        The pipeline's ``[ingest]``: its EE pose topic; position-only, no objects.
    source : str or Path, optional
        The pipeline file, named in errors.

    Raises
    ------
    ConfigError
        ``ingest`` has force or objects, or no pose topic; an option is out of range.
    """
    from lfdpipe.sim.record import record_mcap

    rig = _rig(ingest, source)
    try:
        _check(exp, n_primitives, scale, orientation, RATE_HZ)
    except ValueError as exc:
        raise ConfigError(source, str(exc)) from None
    out_dir = Path(out_dir)
    width = max(2, len(str(n - 1)))
    paths = []
    for i, child in enumerate(np.random.SeedSequence(seed).spawn(n)):
        rng = np.random.default_rng(child)
        series = draw_series(rng, exp, n_primitives=n_primitives, scale=scale, orientation=orientation)
        scenario = {"benchmark": "primitives", "generator_version": GENERATOR_VERSION, "exp": exp, "seed": seed,
                    "index": i, "scale": scale, "orientation": orientation, "rate_hz": RATE_HZ,
                    "pos_noise_m": POS_NOISE_M, "rot_noise_deg": ROT_NOISE_DEG,
                    "instances": [inst.to_dict() for inst in series.instances]}
        epoch_ns = (i + 1) * 1000 * 1_000_000_000
        paths.append(record_mcap(out_dir / f"series_{i:0{width}d}.mcap", _trace(series, scenario), rng, rig=rig,
                                 epoch_ns=epoch_ns))
    return paths


def run_primitives_stage(cfg=None, n: int | None = None, seed: int | None = None, out=None, exp: int | None = None,
                         progress=None, *, primitives: int | None = None, scale: bool | None = None,
                         orientation: str | None = None) -> list[Path]:
    """The ``synthetic primitives`` stage (``[source] generator = "primitives"``): ``n`` series of experiment
    ``exp`` into ``out`` (default ``[pipeline] raw``), every option defaulting to the pipeline's ``[source]``.

    Without ``cfg`` (``lfdpipe synthetic primitives`` without ``--config``) the defaults are those of
    :class:`~lfdpipe.config.SourceConfig`, the recordings are for :data:`DEFAULT_INGEST`, and ``out`` is
    required.

    Raises
    ------
    ConfigError
        No output folder, an option out of range, or a pipeline file the benchmark cannot record for.
    """
    from lfdpipe.config import SourceConfig

    if cfg is None and out is None:
        raise ConfigError(None, "--out: an output folder is needed without --config")
    src = cfg.source if cfg is not None else SourceConfig()

    def pick(value, default):
        return default if value is None else value

    return generate(pick(exp, src.exp), n=pick(n, src.n), seed=pick(seed, src.seed),
                    out_dir=out or cfg.pipeline.raw, ingest=cfg.ingest if cfg is not None else DEFAULT_INGEST,
                    n_primitives=pick(primitives, src.primitives), scale=pick(scale, src.scale),
                    orientation=pick(orientation, src.orientation), source=cfg.path if cfg is not None else None)
