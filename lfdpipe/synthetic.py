"""Seeded kinematic demonstrations of multi-phase tasks, recorded as ROS 2 MCAP.

A physics-free stand-in for a lab rig: a task is a sequence of phases, each in
the frame of one object — :class:`Reach` moves the end effector to a point in
that frame (position matters), :class:`Press` makes passes along the frame's
x axis while pressing along its -z axis with a set force (force matters). The
generator draws object layouts, tempo, force level, tremor and pass count from
a seeded generator, samples every stream at its own rate with sensor noise,
mocap dropouts and transport latency (header stamp ≠ log time), and writes one
MCAP per demonstration with the topics named in the pipeline's ``[ingest]``
section, so ``lfdpipe ingest`` reads the files unchanged.

Ground truth, for evaluation only, goes on separate topics that no learning
stage reads: ``/lfd/phase`` (``std_msgs/msg/String`` at the pose rate: the
phase label) and ``/lfd/scenario`` (one JSON string: layout and parameters).

The MuJoCo grating world (:mod:`lfdpipe.sim`) is the physically faithful
source; this module is the fast one for tests and quick runs.

Conventions: positions in metres, base frame; quaternions (w, x, y, z) inside,
(x, y, z, w) only in the messages; the measured force is the force the
environment exerts on the tool (a press along -z of an object's frame reads
as +F along that frame's z).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from lfdpipe.config import IngestConfig
from lfdpipe.errors import ConfigError
from lfdpipe.rotations import rotation_from_wxyz, rotation_to_wxyz, sign_continuous, wxyz_to_xyzw

PHASE_TOPIC = "/lfd/phase"
SCENARIO_TOPIC = "/lfd/scenario"
_SIM_DT = 0.001  # s, internal trajectory resolution


@dataclass(frozen=True)
class Reach:
    """Move to ``target`` (metres, in ``frame``), the tool along the frame's -z axis."""

    label: str
    frame: str
    target: tuple[float, float, float]
    duration_s: float = 3.0


@dataclass(frozen=True)
class Press:
    """Passes along +x of ``frame`` from ``start`` (metres, in ``frame``), pressing with ``force_n``.

    Each pass: descend to the surface, slide ``stroke_m`` along +x while pressing,
    lift ``lift_m`` along +z, return above the start. The pass count is drawn
    from ``passes`` (inclusive range).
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


@dataclass(frozen=True)
class ObjectLayout:
    """Where an object may be placed: distance from the start (m), yaw and tilt ranges (rad)."""

    distances_m: tuple[float, ...] = (0.30, 0.45, 0.65)
    height_m: tuple[float, float] = (-0.35, -0.30)
    yaw_rad: tuple[float, float] = (-0.5, 0.5)
    tilt_rad: tuple[float, float] = (0.0, 0.0)
    bearing_rad: tuple[float, float] = (-0.6, 0.6)


@dataclass(frozen=True)
class SyntheticTask:
    """A task: objects with their layouts, and the phases in order."""

    name: str
    objects: dict[str, ObjectLayout]
    phases: tuple[Reach | Press, ...]

    def __post_init__(self) -> None:
        for p in self.phases:
            if p.frame not in self.objects:
                raise ValueError(f"phase {p.label!r} uses frame {p.frame!r}, not one of {list(self.objects)}")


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


@dataclass(frozen=True)
class Rates:
    """Stream rates (Hz) and noise levels of the simulated rig."""

    pose_hz: float = 100.0
    wrench_hz: float = 500.0
    mocap_hz: float = 120.0
    force_noise_n: float = 0.15
    torque_noise_nm: float = 0.01
    mocap_noise_m: float = 0.0003
    mocap_dropouts: tuple[int, int] = (0, 2)
    dropout_s: tuple[float, float] = (0.05, 0.25)
    latency_s: tuple[float, float] = (0.001, 0.004)


@dataclass(frozen=True, eq=False)
class SyntheticDemo:
    """A demonstration at the internal 1 kHz resolution, with ground truth.

    ``t`` (n,) s; ``ee_pos`` (n, 3) m; ``ee_quat`` (n, 4) wxyz; ``ee_force``/``ee_torque``
    (n, 3) N, N·m, all base frame; ``objects`` name → (pos (3,), quat wxyz (4,)), static;
    ``phase`` (n,) index into ``labels``.
    """

    t: np.ndarray
    ee_pos: np.ndarray
    ee_quat: np.ndarray
    ee_force: np.ndarray
    ee_torque: np.ndarray
    objects: dict[str, tuple[np.ndarray, np.ndarray]]
    phase: np.ndarray
    labels: tuple[str, ...]
    scenario: dict = field(default_factory=dict)


def _min_jerk(s: np.ndarray) -> np.ndarray:
    return 10 * s**3 - 15 * s**4 + 6 * s**5


def _place_objects(task: SyntheticTask, rng: np.random.Generator, layout_index: int,
                   start: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    placed = {}
    for name, lay in task.objects.items():
        dist = lay.distances_m[layout_index % len(lay.distances_m)] * rng.uniform(0.95, 1.05)
        bearing = rng.uniform(*lay.bearing_rad)
        pos = start + np.array([dist * np.cos(bearing), dist * np.sin(bearing), rng.uniform(*lay.height_m)])
        rot = Rotation.from_euler("zy", [rng.uniform(*lay.yaw_rad), rng.uniform(*lay.tilt_rad)])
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

    def arrays(self) -> tuple[np.ndarray, ...]:
        return (np.concatenate(self.pos), sign_continuous(np.concatenate(self.quat)),
                np.concatenate(self.force), np.concatenate(self.phase))


def _tool_down_in(frame_quat: np.ndarray) -> np.ndarray:
    """Tool orientation whose z axis is the object frame's -z (tool x along frame x)."""
    return rotation_to_wxyz(rotation_from_wxyz(frame_quat) * Rotation.from_euler("x", np.pi))


def simulate_demo(task: SyntheticTask, rng: np.random.Generator, layout_index: int) -> SyntheticDemo:
    """Draw one demonstration of ``task`` (tempo, force, tremor, pass count, layout)."""
    start = np.array([0.45, 0.0, 0.55]) + rng.normal(0, 0.05, 3)
    start_quat = rotation_to_wxyz(Rotation.from_euler("x", np.pi) * Rotation.from_rotvec(rng.normal(0, 0.05, 3)))
    objects = _place_objects(task, rng, layout_index, start)
    tempo = rng.uniform(0.8, 1.25)
    force_gain = rng.uniform(0.8, 1.2)
    path = _Path(start, start_quat)
    params: dict = {"layout_index": layout_index, "tempo": tempo, "force_gain": force_gain, "phases": []}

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
            continue
        n_passes = int(rng.integers(phase.passes[0], phase.passes[1] + 1))
        force = phase.force_n * force_gain
        normal, cut = rot.apply([0.0, 0.0, 1.0]), rot.apply([1.0, 0.0, 0.0])
        top = obj_pos + rot.apply(phase.start)
        hover = top + phase.lift_m * normal

        def pressing(s: np.ndarray, f=force, mu=phase.friction) -> np.ndarray:
            ramp = np.clip(np.minimum(s, 1 - s) / 0.08, 0, 1)  # onset and release over 8 % of the stroke
            return (f * ramp)[:, None] * (normal - mu * cut)

        path.move(hover, tool, 0.3 * tempo, k)
        for p_i in range(n_passes):
            path.move(top, None, 0.4 * tempo, k)
            path.move(top + phase.stroke_m * cut, None, phase.stroke_s * tempo * rng.uniform(0.9, 1.1), k,
                      force=pressing)
            path.move(top + phase.stroke_m * cut + phase.lift_m * normal, None, 0.3 * tempo, k)
            if p_i < n_passes - 1:  # back to the top for the next pass; after the last one, move on
                path.move(hover, None, 0.6 * tempo, k)
        params["phases"].append({"label": phase.label, "passes": n_passes, "force_n": force})

    pos, quat, force, phase_idx = path.arrays()
    t = np.arange(pos.shape[0]) * _SIM_DT
    tremor_f = rng.uniform(8, 12)
    pos = pos + 0.0005 * np.sin(2 * np.pi * tremor_f * t + rng.uniform(0, 2 * np.pi, (3, 1))).T
    params["objects"] = {n: {"pos": p.tolist(), "quat_wxyz": q.tolist()} for n, (p, q) in objects.items()}
    params["tremor_hz"] = tremor_f
    return SyntheticDemo(t=t, ee_pos=pos, ee_quat=quat, ee_force=force, ee_torque=np.zeros_like(force),
                         objects=objects, phase=phase_idx, labels=tuple(p.label for p in task.phases),
                         scenario=params)


def _sample_times(duration: float, rate: float, rng: np.random.Generator) -> np.ndarray:
    """Stamps at ``rate`` with 2 % period jitter, within [0, duration]."""
    n = int(duration * rate)
    t = (np.arange(n) + rng.uniform(-0.02, 0.02, n)) / rate
    t[0] = 0.0
    return np.clip(t, 0.0, duration)


def _at(t_src: np.ndarray, x: np.ndarray, t: np.ndarray) -> np.ndarray:
    return np.column_stack([np.interp(t, t_src, x[:, j]) for j in range(x.shape[1])])


def write_demo(path: Path, demo: SyntheticDemo, ingest: IngestConfig, rates: Rates,
               rng: np.random.Generator, epoch_ns: int) -> Path:
    """Record ``demo`` as an MCAP file with the topics of ``ingest`` (ROS 2 CDR).

    Objects whose config topic is ``/tf``-style (a ``child_frame`` is set) are
    written as ``tf2_msgs/msg/TFMessage``; the others as ``PoseStamped``. With
    ``ingest.ee.force`` false (a rig without a force sensor) no wrench topic is written.
    Messages are written in log-time order, as a recorder would.
    """
    from lfdpipe.ros2msg import Ros2McapWriter

    duration = float(demo.t[-1])
    records: list[tuple[int, int, tuple]] = []  # (log_ns, order, message)

    def stamp(t: float) -> int:
        return epoch_ns + int(round(t * 1e9))

    def latency() -> int:
        return int(rng.uniform(*rates.latency_s) * 1e9)

    t_pose = _sample_times(duration, rates.pose_hz, rng)
    pos, quat = _at(demo.t, demo.ee_pos, t_pose), _at(demo.t, demo.ee_quat, t_pose)
    quat /= np.linalg.norm(quat, axis=1, keepdims=True)
    for i, ti in enumerate(t_pose):
        records.append((stamp(ti) + latency(), 0, ("pose", ingest.ee.pose_topic, stamp(ti), pos[i],
                                                   wxyz_to_xyzw(quat[i]), "base")))
    phase_at = demo.phase[np.clip(np.searchsorted(demo.t, t_pose), 0, demo.t.size - 1)]
    for i, ti in enumerate(t_pose):
        records.append((stamp(ti) + latency(), 4, ("string", PHASE_TOPIC, demo.labels[phase_at[i]])))

    t_w = _sample_times(duration, rates.wrench_hz, rng) if ingest.ee.force else np.zeros(0)  # no sensor: no topic
    force = _at(demo.t, demo.ee_force, t_w) + rng.normal(0, rates.force_noise_n, (t_w.size, 3))
    torque = _at(demo.t, demo.ee_torque, t_w) + rng.normal(0, rates.torque_noise_nm, (t_w.size, 3))
    if ingest.ee.wrench_frame == "ee" and t_w.size:  # a wrist sensor reports in the tool frame
        rot = rotation_from_wxyz(_at(demo.t, demo.ee_quat, t_w))
        force, torque = rot.inv().apply(force), rot.inv().apply(torque)
    for i, ti in enumerate(t_w):
        records.append((stamp(ti) + latency(), 1, ("wrench", ingest.ee.wrench_topic, stamp(ti), force[i],
                                                   torque[i], "ee" if ingest.ee.wrench_frame == "ee" else "base")))

    for k, obj in enumerate(ingest.objects):
        if obj.name not in demo.objects:
            raise ConfigError(None, f"ingest.objects.{obj.name}: the synthetic task has no object {obj.name!r}"
                                    f" (it has {list(demo.objects)})")
        p, q = demo.objects[obj.name]
        t_m = _sample_times(duration, rates.mocap_hz, rng)
        keep = np.ones(t_m.size, dtype=bool)
        for _ in range(int(rng.integers(rates.mocap_dropouts[0], rates.mocap_dropouts[1] + 1))):
            t0 = rng.uniform(0.5, max(0.6, duration - 0.5))
            keep &= ~((t_m > t0) & (t_m < t0 + rng.uniform(*rates.dropout_s)))
        noise = rng.normal(0, rates.mocap_noise_m, (t_m.size, 3))
        q_xyzw = wxyz_to_xyzw(q)
        for i in np.flatnonzero(keep):
            ts = stamp(t_m[i])
            if obj.child_frame is not None:
                msg = ("tf", obj.topic, ts, [(p + noise[i], q_xyzw, "base", obj.child_frame)])
            else:
                msg = ("pose", obj.topic, ts, p + noise[i], q_xyzw, "base")
            records.append((ts + latency(), 2 + k, msg))

    records.sort(key=lambda r: (r[0], r[1]))
    tmp = path.with_name(f".{path.name}.tmp")
    path.parent.mkdir(parents=True, exist_ok=True)
    with Ros2McapWriter(tmp) as w:
        w.write_string(SCENARIO_TOPIC, epoch_ns, json.dumps(demo.scenario, sort_keys=True))
        for log_ns, _order, msg in records:
            kind = msg[0]
            if kind == "pose":
                w.write_pose(msg[1], msg[2], msg[3], msg[4], frame_id=msg[5], log_time_ns=log_ns)
            elif kind == "wrench":
                w.write_wrench(msg[1], msg[2], msg[3], msg[4], frame_id=msg[5], log_time_ns=log_ns)
            elif kind == "tf":
                w.write_tf(msg[1], msg[2], msg[3], log_time_ns=log_ns)
            else:
                w.write_string(msg[1], log_ns, msg[2])
    tmp.replace(path)
    return path


def generate(task: SyntheticTask, ingest: IngestConfig, n: int, seed: int, out_dir: str | Path,
             rates: Rates = Rates()) -> list[Path]:
    """Write ``n`` demonstrations ``demo_00.mcap`` … into ``out_dir``; same seed, same bytes.

    Layouts cycle through each object's distances (demo ``i`` uses layout ``i mod 3``).
    """
    out_dir = Path(out_dir)
    children = np.random.SeedSequence(seed).spawn(n)
    width = max(2, len(str(n - 1)))
    paths = []
    for i, child in enumerate(children):
        rng = np.random.default_rng(child)
        demo = simulate_demo(task, rng, layout_index=i)
        epoch_ns = 1_700_000_000_000_000_000 + i * 1_000_000_000_000
        paths.append(write_demo(out_dir / f"demo_{i:0{width}d}.mcap", demo, ingest, rates, rng, epoch_ns))
    return paths

