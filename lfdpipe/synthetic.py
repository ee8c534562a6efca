"""Seeded kinematic demonstrations of multi-phase tasks, recorded as ROS 2 MCAP.

A physics-free stand-in for a lab rig: a task is a sequence of phases, each in
the frame of one object — :class:`Reach` moves the end effector to a point in
that frame (position matters), :class:`Press` makes passes along the frame's
x axis while pressing along its -z axis with a set force (force matters). The
generator draws object layouts, tempo, force level, tremor and pass count from
a seeded generator and adds the uncompensated weight of the tool when the task
has one (:attr:`SyntheticTask.tool_weight_n`). The result is a
:class:`~lfdpipe.sim.trace.SimTrace` at 1 kHz (no joints, passes, vegetable or
metrics; the task's phase labels), which the lab-rig recorder of the MuJoCo
world, :func:`lfdpipe.sim.record.record_mcap`, writes as one MCAP per
demonstration: every stream at its own rate with sensor noise, mocap dropouts
and transport latency (header stamp ≠ log time), with the topics named in the
pipeline's ``[ingest]`` section (:func:`rig_for`), so ``lfdpipe ingest`` reads
the files unchanged. The rates and noise levels are :data:`KINEMATIC_RIG`; the
noise model itself is documented once, in :mod:`lfdpipe.sim.record`. The end
effector is its own tool centre point: the trace's ``tcp_offset_m`` is zero (the
static tool transform ``/tf_static`` says so).

Ground truth, for evaluation only, goes on separate topics that no learning
stage reads: ``/lfd/phase`` (``std_msgs/msg/String``, one per EE pose message
and logged with it: the phase label) and ``/lfd/scenario`` (one JSON string:
layout and parameters).

The built-in tasks are in :data:`TASKS` (``lfdpipe synthetic demos --task``):
``grating`` (the paper's task), ``grating_fixed`` (the grater fixed to the robot
base), ``polish_rack`` (polish a plate, then a short carry to a rack placed
independently of it), ``scoop`` (3–4 s demonstrations with a resting tool
whose weight the wrist sensor reads) and ``peeling`` (12–24 strokes and
returns, each labelled as such: the recurring phases of a cycle).

The MuJoCo grating world (:mod:`lfdpipe.sim`) is the physically faithful
source; this module is the fast one for tests and quick runs.

Conventions: positions in metres, base frame; quaternions (w, x, y, z) inside,
(x, y, z, w) only in the messages; the measured force is the force the
environment exerts on the tool (a press along -z of an object's frame reads
as +F along that frame's z).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from lfdpipe.config import IngestConfig
from lfdpipe.errors import ConfigError
from lfdpipe.rotations import rotation_from_wxyz, rotation_to_wxyz, sign_continuous
from lfdpipe.sim.record import RECORDER_VERSION, RigConfig, record_mcap
from lfdpipe.sim.trace import SimTrace

PHASE_TOPIC = "/lfd/phase"
SCENARIO_TOPIC = "/lfd/scenario"
_SIM_DT = 0.001  # s, internal trajectory resolution

GENERATOR_VERSION = f"2.r{RECORDER_VERSION}"
"""Version of the bytes :func:`generate` writes for a task, pipeline and seed (caches of recordings key on
it): the generator's own number, bumped when a change to this module changes its draws or traces, and the
recorder's :data:`~lfdpipe.sim.record.RECORDER_VERSION`. 2: recorded with :func:`~lfdpipe.sim.record.record_mcap`
(1: this module's own sampler and writer)."""


@dataclass(frozen=True)
class Reach:
    """Move to ``target`` (metres, in ``frame``), the tool along the frame's -z axis.

    The move takes ``duration_s`` × the demo's tempo (s). Then the tool rests at the target for
    a time drawn uniformly from ``hold_s`` (s; no rest by default), still labelled with this
    phase.
    """

    label: str
    frame: str
    target: tuple[float, float, float]
    duration_s: float = 3.0
    hold_s: tuple[float, float] = (0.0, 0.0)


@dataclass(frozen=True)
class Press:
    """Passes along +x of ``frame`` from ``start`` (metres, in ``frame``), pressing with ``force_n``.

    First move ``lift_m`` above the start (``approach_s``). Each pass: descend to the
    surface (``descend_s``), slide ``stroke_m`` along +x while pressing (``stroke_s``,
    ±10 % per pass), lift ``lift_m`` along +z (``rise_s``), return above the start
    (``return_s``; not after the last pass). Times are in seconds before the demo's
    tempo scales them; ``force_n`` (N) is scaled by the demo's force gain. The pass
    count is drawn from ``passes`` (inclusive range).

    With a ``return_label`` the ground truth tells the stroke (descend and slide, labelled
    ``label``) from the return (lift and back above the start; after the last pass the lift
    alone), labelled ``return_label``: a cycle of two recurring phases. Then each pass also
    varies as a person's would: its start moves by up to ``pass_jitter_m`` (m, uniform, along
    the frame's x and y), its length by ±15 % and its force by ±15 %, and its return takes
    ±20 % of ``return_s`` (drawn only for such a phase, so the other tasks draw as before).
    """

    label: str
    frame: str
    start: tuple[float, float, float]
    stroke_m: float = 0.12
    force_n: float = 10.0
    passes: tuple[int, int] = (3, 5)
    stroke_s: float = 1.2
    lift_m: float = 0.03
    friction: float = 0.4
    approach_s: float = 0.3
    descend_s: float = 0.4
    rise_s: float = 0.3
    return_s: float = 0.6
    return_label: str | None = None
    pass_jitter_m: float = 0.0


@dataclass(frozen=True)
class ObjectLayout:
    """Where an object may be placed, relative to the demo's start point.

    Demo ``i`` puts the object at horizontal distance ``distances_m[i mod len]`` (m, ±5 %)
    in a direction drawn from ``bearing_rad`` (rad, about base z), at a height drawn from
    ``height_m`` (m, below the start), turned by a yaw and then tilted about its y axis by
    angles drawn from ``yaw_rad`` and ``tilt_rad`` (rad).

    A ``fixed`` object (e.g. clamped to the robot's base) has the same pose in the base
    frame in every demo: the middle of every range, ``distances_m[0]`` and no ±5 %,
    relative to the nominal start (0.45, 0, 0.55) m rather than the drawn one. Its draws
    are still made, so every other object and the teacher draw as for the unfixed task.
    """

    distances_m: tuple[float, ...] = (0.30, 0.45, 0.65)
    height_m: tuple[float, float] = (-0.35, -0.30)
    yaw_rad: tuple[float, float] = (-0.5, 0.5)
    tilt_rad: tuple[float, float] = (0.0, 0.0)
    bearing_rad: tuple[float, float] = (-0.6, 0.6)
    fixed: bool = False


@dataclass(frozen=True)
class SyntheticTask:
    """A task: objects with their layouts, the phases in order, and the demonstrator's ranges.

    Attributes
    ----------
    name : str
        Task name.
    objects : dict of str to ObjectLayout
        The tracked objects.
    phases : tuple of Reach or Press
        The phases, in order; each names one object as its frame.
    tempo : (float, float)
        Range of the per-demo tempo factor, which scales every phase's times.
    tool_weight_n : float
        Weight of the tool (N) that the wrist sensor reads uncompensated: a constant force
        along base -z in every sample, in free air and added to the contact force. 0 for a
        calibrated sensor.
    """

    name: str
    objects: dict[str, ObjectLayout]
    phases: tuple[Reach | Press, ...]
    tempo: tuple[float, float] = (0.8, 1.25)
    tool_weight_n: float = 0.0

    @property
    def labels(self) -> tuple[str, ...]:
        """The ground-truth phase labels: one per phase, then each ``Press.return_label`` (in phase order)."""
        extra = tuple(p.return_label for p in self.phases if isinstance(p, Press) and p.return_label)
        return tuple(p.label for p in self.phases) + extra

    def __post_init__(self) -> None:
        if len(set(self.labels)) != len(self.labels):
            raise ValueError(f"task {self.name!r}: phase labels must differ, got {self.labels}")
        for p in self.phases:
            if p.frame not in self.objects:
                raise ValueError(f"phase {p.label!r} uses frame {p.frame!r}, not one of {list(self.objects)}")
        if self.tempo[0] <= 0 or self.tempo[1] < self.tempo[0]:
            raise ValueError(f"task {self.name!r}: tempo must be a range of positive factors, got {self.tempo}")


GRATING_TASK = SyntheticTask(
    name="grating",
    objects={
        "grater": ObjectLayout(distances_m=(0.30, 0.45, 0.65), tilt_rad=(0.5, 0.8)),
        "bowl": ObjectLayout(distances_m=(0.35, 0.45), bearing_rad=(1.2, 1.9), height_m=(-0.38, -0.34)),
    },
    phases=(
        Reach("reach", "grater", (-0.06, 0.0, 0.02), duration_s=3.5),
        Press("grate", "grater", (-0.06, 0.0, 0.0), stroke_m=0.12, force_n=10.0, passes=(3, 5)),
        Reach("trash", "bowl", (0.0, 0.0, 0.10), duration_s=3.0),
    ),
)

# The grating task with the grater clamped to the robot's base: the same base pose in every demo
# (0.45 m ahead of the nominal start, 0.325 m below it, tilted 0.65 rad); the bowl placed as in GRATING_TASK.
GRATING_FIXED_TASK = SyntheticTask(
    name="grating_fixed",
    objects={
        "grater": ObjectLayout(distances_m=(0.45,), height_m=(-0.325, -0.325), yaw_rad=(0.0, 0.0),
                               tilt_rad=(0.65, 0.65), bearing_rad=(0.0, 0.0), fixed=True),
        "bowl": GRATING_TASK.objects["bowl"],
    },
    phases=GRATING_TASK.phases,
)

# Approach a plate (3.5 s), polish it with 2-4 passes pressing 8 N along its normal (each pass ~2.7 s),
# then carry the tool to a rack (2 s; 1.6-2.5 s with the tempo): a short last phase to a second object.
# The rack's bearing and distance are drawn apart from the plate's, so their relative position changes
# by tens of cm between demos and only the rack frame is consistent at the end of the carry.
POLISH_RACK_TASK = SyntheticTask(
    name="polish_rack",
    objects={
        "plate": ObjectLayout(distances_m=(0.35, 0.50, 0.60), height_m=(-0.40, -0.36), yaw_rad=(-0.6, 0.6),
                              tilt_rad=(0.15, 0.35), bearing_rad=(-0.5, 0.5)),
        "rack": ObjectLayout(distances_m=(0.30, 0.50), height_m=(-0.25, -0.15), yaw_rad=(-0.8, 0.8),
                             bearing_rad=(-2.0, -1.0)),
    },
    phases=(
        Reach("approach", "plate", (-0.08, 0.0, 0.02), duration_s=3.5),
        Press("polish", "plate", (-0.08, 0.0, 0.0), stroke_m=0.16, force_n=8.0, passes=(2, 4), stroke_s=1.4,
              friction=0.3),
        Reach("carry", "rack", (0.0, 0.0, 0.08), duration_s=2.0),
    ),
)

# Short demonstrations, 3-4 s: reach a fruit (0.9 s), one scoop pressing 6 N into it (~0.9 s), carry
# the tool to a bowl (0.9 s), then rest in free air for 0.5-1 s (part of the carry's label), the tempo
# within ±5 %. The scoop's 4 N weight reads on the uncalibrated wrist sensor throughout.
SCOOP_TASK = SyntheticTask(
    name="scoop",
    objects={
        "fruit": ObjectLayout(distances_m=(0.25, 0.32, 0.40), height_m=(-0.38, -0.34), tilt_rad=(0.0, 0.3)),
        "bowl": ObjectLayout(distances_m=(0.25, 0.35), height_m=(-0.36, -0.32), bearing_rad=(1.2, 1.9)),
    },
    phases=(
        Reach("reach", "fruit", (-0.03, 0.0, 0.02), duration_s=0.9),
        Press("scoop", "fruit", (-0.03, 0.0, 0.0), stroke_m=0.06, force_n=6.0, passes=(1, 1), stroke_s=0.45,
              lift_m=0.02, friction=0.5, approach_s=0.1, descend_s=0.2, rise_s=0.15),
        Reach("carry", "bowl", (0.0, 0.0, 0.10), duration_s=0.9, hold_s=(0.5, 1.0)),
    ),
    tempo=(0.95, 1.05),
    tool_weight_n=4.0,
)

# Peeling a vegetable that the other hand holds (a static frame here): reach above it (3 s), then 12-24
# strokes, each a short descent and a 7 cm slide along the vegetable's x pressing about 5 N (0.55 s), then a
# lift and a return above the start (0.5 s) with no contact; each pass's start, length, force and timing
# vary (Press.return_label); then retract 15 cm up (2.5 s). Ground truth: reach, stroke, retract, return.
PEELING_TASK = SyntheticTask(
    name="peeling",
    objects={"vegetable": ObjectLayout(distances_m=(0.30, 0.40, 0.50), height_m=(-0.30, -0.25),
                                       tilt_rad=(0.0, 0.3))},
    phases=(
        Reach("reach", "vegetable", (-0.04, 0.0, 0.02), duration_s=3.0),
        Press("stroke", "vegetable", (-0.04, 0.0, 0.0), stroke_m=0.07, force_n=5.0, passes=(12, 24),
              stroke_s=0.55, lift_m=0.02, friction=0.5, approach_s=0.3, descend_s=0.15, rise_s=0.15,
              return_s=0.35, return_label="return", pass_jitter_m=0.005),
        Reach("retract", "vegetable", (0.0, 0.0, 0.15), duration_s=2.5),
    ),
)

TASKS: dict[str, SyntheticTask] = {t.name: t for t in (GRATING_TASK, GRATING_FIXED_TASK, POLISH_RACK_TASK,
                                                       SCOOP_TASK, PEELING_TASK)}
"""The built-in tasks by name (``lfdpipe synthetic demos --task NAME``)."""


KINEMATIC_RIG = RigConfig(
    pose_hz=100.0, wrench_hz=500.0, mocap_hz=120.0, phase_hz=100.0, jitter=0.02, latency_s=(0.001, 0.004),
    force_noise_n=0.15, torque_noise_nm=0.01, force_bias_n=0.0, torque_bias_nm=0.0,
    mocap_pos_noise_m=0.0003, mocap_rot_noise_deg=0.0, mocap_dropouts=(0, 2), dropout_s=(0.05, 0.25),
    dropout_margin_s=0.5, joint_topic=None, recording_topic=None, phase_with_pose=True,
    phase_topic=PHASE_TOPIC, scenario_topic=SCENARIO_TOPIC,
)
"""The kinematic generator's rig: EE pose at 100 Hz, F/T at 500 Hz (σ 0.15 N, 0.01 N·m, no bias), motion
capture at 120 Hz (σ 0.3 mm, no orientation noise; 0–2 dropouts of 0.05–0.25 s per object), 2 % jitter,
1–4 ms latency; no joint states and no ``/lfd/recording``; the phase labels tagged on the EE pose messages.
Its topics are replaced by the pipeline's (:func:`rig_for`)."""


def _min_jerk(s: np.ndarray) -> np.ndarray:
    return 10 * s**3 - 15 * s**4 + 6 * s**5


_NOMINAL_START = np.array([0.45, 0.0, 0.55])  # m, base frame; each demo's start is drawn around it


def _place_objects(task: SyntheticTask, rng: np.random.Generator, layout_index: int,
                   start: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    placed = {}
    for name, lay in task.objects.items():
        dist = lay.distances_m[layout_index % len(lay.distances_m)] * rng.uniform(0.95, 1.05)
        bearing = rng.uniform(*lay.bearing_rad)
        height, yaw, tilt = rng.uniform(*lay.height_m), rng.uniform(*lay.yaw_rad), rng.uniform(*lay.tilt_rad)
        origin = start
        if lay.fixed:  # the draws above are made all the same, so the rest of the demo draws as unfixed
            dist, bearing, origin = lay.distances_m[0], float(np.mean(lay.bearing_rad)), _NOMINAL_START
            height, yaw, tilt = (float(np.mean(r)) for r in (lay.height_m, lay.yaw_rad, lay.tilt_rad))
        pos = origin + np.array([dist * np.cos(bearing), dist * np.sin(bearing), height])
        rot = Rotation.from_euler("zy", [yaw, tilt])
        placed[name] = (pos, rotation_to_wxyz(rot))
    return placed


class _Path:
    """Accumulates the 1 kHz end-effector trajectory segment by segment."""

    def __init__(self, pos: np.ndarray, quat: np.ndarray):
        self.pos, self.quat = [pos[None]], [quat[None]]
        self.force, self.phase = [np.zeros((1, 3))], [np.zeros(1, dtype=int)]

    @property
    def here(self) -> tuple[np.ndarray, np.ndarray]:
        return self.pos[-1][-1], self.quat[-1][-1]

    def move(self, target: np.ndarray, quat: np.ndarray | None, duration: float, phase: int,
             force: np.ndarray | None = None) -> None:
        n = max(2, int(round(duration / _SIM_DT)))
        s = _min_jerk(np.arange(1, n + 1) / n)
        p0, q0 = self.here
        self.pos.append(p0 + s[:, None] * (target - p0))
        if quat is None:
            self.quat.append(np.repeat(q0[None], n, axis=0))
        else:
            slerp = Slerp([0.0, 1.0], rotation_from_wxyz(np.stack([q0, quat])))
            self.quat.append(rotation_to_wxyz(slerp(s)))
        self.force.append(np.zeros((n, 3)) if force is None else force(np.arange(1, n + 1) / n))
        self.phase.append(np.full(n, phase))

    def hold(self, duration: float, phase: int) -> None:
        """Stay still for ``duration`` s."""
        n = max(1, int(round(duration / _SIM_DT)))
        p0, q0 = self.here
        self.pos.append(np.repeat(p0[None], n, axis=0))
        self.quat.append(np.repeat(q0[None], n, axis=0))
        self.force.append(np.zeros((n, 3)))
        self.phase.append(np.full(n, phase))

    def arrays(self) -> tuple[np.ndarray, ...]:
        return (np.concatenate(self.pos), sign_continuous(np.concatenate(self.quat)),
                np.concatenate(self.force), np.concatenate(self.phase))


def _tool_down_in(frame_quat: np.ndarray) -> np.ndarray:
    """Tool orientation whose z axis is the object frame's -z (tool x along frame x)."""
    return rotation_to_wxyz(rotation_from_wxyz(frame_quat) * Rotation.from_euler("x", np.pi))


def _cycled_passes(path: _Path, phase: Press, rng: np.random.Generator, n_passes: int, top: np.ndarray,
                   hover: np.ndarray, normal: np.ndarray, cut: np.ndarray, force: float, tempo: float,
                   k: int, k_return: int, rot: Rotation) -> None:
    """The passes of a phase with a ``return_label`` (see :class:`Press`): stroke ``k``, return ``k_return``."""
    for p_i in range(n_passes):
        shift = rot.apply([*rng.uniform(-phase.pass_jitter_m, phase.pass_jitter_m, 2), 0.0])
        length = phase.stroke_m * rng.uniform(0.85, 1.15)
        f = force * rng.uniform(0.85, 1.15)

        def pressing(s: np.ndarray, f=f, mu=phase.friction) -> np.ndarray:
            ramp = np.clip(np.minimum(s, 1 - s) / 0.08, 0, 1)
            return (f * ramp)[:, None] * (normal - mu * cut)

        start = top + shift
        path.move(start, None, phase.descend_s * tempo, k)
        path.move(start + length * cut, None, phase.stroke_s * tempo * rng.uniform(0.85, 1.15), k, force=pressing)
        path.move(start + length * cut + phase.lift_m * normal, None, phase.rise_s * tempo, k_return)
        if p_i < n_passes - 1:
            path.move(hover + shift, None, phase.return_s * tempo * rng.uniform(0.8, 1.2), k_return)


def simulate_demo(task: SyntheticTask, rng: np.random.Generator, layout_index: int) -> SimTrace:
    """Draw one demonstration of ``task`` (tempo, force, tremor, pass count, layout).

    Returns its ground truth at 1 kHz: EE pose and the wrench on the tool (base frame; no torque),
    static objects (``objects[name]`` is (position (n, 3), quaternion (n, 4)): read-only broadcast
    views of the placed pose), the phase as an index into the task's labels, and the drawn
    parameters as ``scenario``; no joints, passes, vegetable or metrics.
    """
    start = _NOMINAL_START + rng.normal(0, 0.05, 3)
    start_quat = rotation_to_wxyz(Rotation.from_euler("x", np.pi) * Rotation.from_rotvec(rng.normal(0, 0.05, 3)))
    objects = _place_objects(task, rng, layout_index, start)
    tempo = rng.uniform(*task.tempo)
    force_gain = rng.uniform(0.8, 1.2)
    path = _Path(start, start_quat)
    params: dict = {"layout_index": layout_index, "tempo": tempo, "force_gain": force_gain, "phases": []}

    labels = task.labels
    for k, phase in enumerate(task.phases):
        obj_pos, obj_quat = objects[phase.frame]
        rot = rotation_from_wxyz(obj_quat)
        tool = _tool_down_in(obj_quat)
        if isinstance(phase, Reach):
            target = obj_pos + rot.apply(phase.target)
            nxt = task.phases[k + 1] if k + 1 < len(task.phases) else None
            if isinstance(nxt, Press) and nxt.frame == phase.frame:
                # a reach that leads into pressing ends above the first contact point
                nrot = rotation_from_wxyz(objects[nxt.frame][1])
                target = objects[nxt.frame][0] + nrot.apply(nxt.start) + nxt.lift_m * nrot.apply([0.0, 0.0, 1.0])
            path.move(target, tool, phase.duration_s * tempo, k)
            params["phases"].append({"label": phase.label})
            if phase.hold_s[1] > 0:  # drawn only for a phase with a rest, so other tasks draw as before
                rest = float(rng.uniform(*phase.hold_s))
                path.hold(rest, k)
                params["phases"][-1]["hold_s"] = rest
            continue
        n_passes = int(rng.integers(phase.passes[0], phase.passes[1] + 1))
        force = phase.force_n * force_gain
        normal, cut = rot.apply([0.0, 0.0, 1.0]), rot.apply([1.0, 0.0, 0.0])
        top = obj_pos + rot.apply(phase.start)
        hover = top + phase.lift_m * normal

        def pressing(s: np.ndarray, f=force, mu=phase.friction) -> np.ndarray:
            ramp = np.clip(np.minimum(s, 1 - s) / 0.08, 0, 1)  # onset and release over 8 % of the stroke
            return (f * ramp)[:, None] * (normal - mu * cut)

        path.move(hover, tool, phase.approach_s * tempo, k)
        if phase.return_label is not None:
            _cycled_passes(path, phase, rng, n_passes, top, hover, normal, cut, force, tempo, k,
                           labels.index(phase.return_label), rot)
            params["phases"].append({"label": phase.label, "return_label": phase.return_label,
                                     "passes": n_passes, "force_n": force})
            continue
        for p_i in range(n_passes):
            path.move(top, None, phase.descend_s * tempo, k)
            path.move(top + phase.stroke_m * cut, None, phase.stroke_s * tempo * rng.uniform(0.9, 1.1), k,
                      force=pressing)
            path.move(top + phase.stroke_m * cut + phase.lift_m * normal, None, phase.rise_s * tempo, k)
            if p_i < n_passes - 1:  # back to the top for the next pass; after the last one, move on
                path.move(hover, None, phase.return_s * tempo, k)
        params["phases"].append({"label": phase.label, "passes": n_passes, "force_n": force})

    pos, quat, force, phase_idx = path.arrays()
    if task.tool_weight_n:  # gravity on the tool, read by an uncalibrated wrist sensor in every sample
        force = force + np.array([0.0, 0.0, -task.tool_weight_n])
        params["tool_weight_n"] = task.tool_weight_n
    t = np.arange(pos.shape[0]) * _SIM_DT
    tremor_f = rng.uniform(8, 12)
    pos = pos + 0.0005 * np.sin(2 * np.pi * tremor_f * t + rng.uniform(0, 2 * np.pi, (3, 1))).T
    params["objects"] = {n: {"pos": p.tolist(), "quat_wxyz": q.tolist()} for n, (p, q) in objects.items()}
    params["tremor_hz"] = tremor_f
    n = t.size
    frames = {name: (np.broadcast_to(p, (n, 3)), np.broadcast_to(q, (n, 4))) for name, (p, q) in objects.items()}
    return SimTrace(t=t, ee_pos=pos, ee_quat=quat, ee_force=force, ee_torque=np.zeros_like(force),
                    objects=frames, phase=phase_idx, phase_labels=labels,
                    scenario=params, rate_hz=1.0 / _SIM_DT, tcp_offset_m=(0.0, 0.0, 0.0))


def rig_for(ingest: IngestConfig, base: RigConfig = KINEMATIC_RIG, source: str | Path | None = None) -> RigConfig:
    """``base`` with the topics of ``ingest``: its EE pose and wrench topics and wrench frame, one topic per
    object, ``/tf``-style (``tf2_msgs/msg/TFMessage``) for an object with a ``child_frame``; no wrench topic
    when ``ingest.ee.force`` is false (a rig without a force sensor).

    Raises
    ------
    ConfigError
        A topic the recording needs is not set.
    """
    missing = [k for k, v in (("ingest.ee.pose_topic", ingest.ee.pose_topic),
                              ("ingest.ee.wrench_topic", ingest.ee.wrench_topic if ingest.ee.force else "-"))
               if v is None]
    missing += [f"ingest.objects.{o.name}.topic" for o in ingest.objects if o.topic is None]
    if missing:
        raise ConfigError(source, f"{', '.join(missing)} not set (the kinematic generator records MCAP)")
    return replace(base, ee_pose_topic=ingest.ee.pose_topic,
                   wrench_topic=ingest.ee.wrench_topic if ingest.ee.force else None,
                   wrench_frame=ingest.ee.wrench_frame,
                   object_topics=tuple((o.name, o.topic) for o in ingest.objects),
                   object_frames=tuple((o.name, o.child_frame) for o in ingest.objects if o.child_frame is not None),
                   tcp_topic=ingest.ee.tcp_topic or base.tcp_topic, tcp_frame=ingest.ee.tcp_frame or base.tcp_frame)


def generate(task: SyntheticTask, ingest: IngestConfig, n: int, seed: int, out_dir: str | Path,
             rig: RigConfig = KINEMATIC_RIG) -> list[Path]:
    """Write ``n`` demonstrations ``demo_00.mcap`` … into ``out_dir``; same seed, same bytes.

    Layouts cycle through each object's distances (demo ``i`` uses layout ``i mod 3``). Each demo is
    drawn (:func:`simulate_demo`) and then recorded (:func:`~lfdpipe.sim.record.record_mcap`) from the
    same generator, the ``i``-th child of ``SeedSequence(seed)``, with ``rig``'s rates and noise and the
    topics of ``ingest`` (:func:`rig_for`).

    Raises
    ------
    ConfigError
        ``ingest`` names an object the task does not have, or lacks a topic.
    """
    for obj in ingest.objects:
        if obj.name not in task.objects:
            raise ConfigError(None, f"ingest.objects.{obj.name}: the synthetic task has no object {obj.name!r}"
                                    f" (it has {list(task.objects)})")
    recording_rig = rig_for(ingest, rig)
    out_dir = Path(out_dir)
    children = np.random.SeedSequence(seed).spawn(n)
    width = max(2, len(str(n - 1)))
    paths = []
    for i, child in enumerate(children):
        rng = np.random.default_rng(child)
        trace = simulate_demo(task, rng, layout_index=i)
        epoch_ns = 1_700_000_000_000_000_000 + i * 1_000_000_000_000
        paths.append(record_mcap(out_dir / f"demo_{i:0{width}d}.mcap", trace, rng, rig=recording_rig,
                                 epoch_ns=epoch_ns))
    return paths



def run_synthetic_stage(cfg, n: int | None = None, seed: int | None = None, out=None, task: str | None = None,
                        progress=None) -> list[Path]:
    """The ``synthetic demos`` stage (``[source] generator = "synthetic"``): ``n`` demonstrations of the
    built-in ``task`` (defaults: ``[source]``) into ``out`` (default ``[pipeline] raw``)."""
    from lfdpipe.errors import ConfigError

    task = cfg.source.task if task is None else task
    if task not in TASKS:
        raise ConfigError(None, f"--task: unknown task {task!r} (expected one of: {', '.join(TASKS)})")
    return generate(TASKS[task], cfg.ingest, n=cfg.source.n if n is None else n,
                    seed=cfg.source.seed if seed is None else seed, out_dir=out or cfg.pipeline.raw)
