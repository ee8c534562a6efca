"""What a simulated run produces: the hand-off between the physics and the recorder.

A :class:`SimTrace` is the ground-truth time series of one run, sampled at the
trace rate on the simulation clock: a run of the MuJoCo grating world (a teacher
demonstration now, a replayed skill later), with its joint states, the process
model's pass events and Table II metrics, or a demonstration of the kinematic
generator (:mod:`lfdpipe.synthetic`: no joints, passes, vegetable or metrics;
its own phase labels). The recorder (:mod:`lfdpipe.sim.record`) turns either
into the sensor streams a lab rig would log (with noise, rates, dropouts);
replay evaluation reads the metrics directly.

Frames and units: base frame (= MuJoCo world frame), metres, N, N·m, rad,
quaternions ``(w, x, y, z)``; time in seconds from the start of the run.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

PHASE_LABELS = ("reach", "grate", "trash")
PASS_OUTCOMES = ("success", "missed_target", "contact_lost", "force_too_high", "broke")


@dataclass(frozen=True)
class PassEvent:
    """One downward stroke over the blade (a pass), as the process model judged it.

    Attributes
    ----------
    index : int
        0-based pass number within the run.
    t_start, t_end : float
        Start and end of the stroke, s.
    outcome : str
        One of :data:`PASS_OUTCOMES`.
    coverage : float
        Fraction of the blade length swept while pressing with at least the minimum force.
    grated_g : float
        Mass removed by this pass, grams.
    max_force_n : float
        Largest normal contact force during the pass, N.
    """

    index: int
    t_start: float
    t_end: float
    outcome: str
    coverage: float
    grated_g: float
    max_force_n: float

    def __post_init__(self) -> None:
        if self.outcome not in PASS_OUTCOMES:
            raise ValueError(f"PassEvent.outcome: expected one of {PASS_OUTCOMES}, got {self.outcome!r}")

    def to_dict(self) -> dict[str, Any]:
        return {"index": self.index, "t_start": self.t_start, "t_end": self.t_end, "outcome": self.outcome,
                "coverage": self.coverage, "grated_g": self.grated_g, "max_force_n": self.max_force_n}


@dataclass(frozen=True)
class RunMetrics:
    """The fields of the paper's Table II for one run.

    Weights in grams, heights (vegetable lengths) in metres.
    ``w_init - grated_g - w_fin`` is the mass lost to breakage.
    """

    w_init_g: float
    grated_g: float
    w_fin_g: float
    h_init_m: float
    h_fin_m: float
    n_passes: int
    successful_passes: int

    @property
    def height_ratio(self) -> float:
        """``h_fin / h_init``."""
        return self.h_fin_m / self.h_init_m

    def to_dict(self) -> dict[str, Any]:
        return {"w_init_g": self.w_init_g, "grated_g": self.grated_g, "w_fin_g": self.w_fin_g,
                "h_init_m": self.h_init_m, "h_fin_m": self.h_fin_m, "n_passes": self.n_passes,
                "successful_passes": self.successful_passes, "height_ratio": self.height_ratio}


@dataclass(frozen=True, eq=False, kw_only=True)
class SimTrace:
    """Ground truth of one simulated run, sampled uniformly at ``rate_hz``.

    Attributes
    ----------
    t : ndarray, shape (n,)
        s from the start of the run, ``t[k] = k / rate_hz``.
    ee_pos : ndarray, shape (n, 3)
        Flange site ``ee``, m, base frame.
    ee_quat : ndarray, shape (n, 4)
        Flange orientation ``(w, x, y, z)``, base frame.
    ee_force, ee_torque : ndarray, shape (n, 3)
        External wrench on the tool (what the environment exerts on it, without the
        held weight), N and N·m, base frame, about the ``ee`` site — what a
        load-compensated wrist sensor would report after rotation into the base frame.
    joint_pos, joint_vel, joint_torque : ndarray, shape (n, n_joints), or None
        rad, rad/s, N·m (commanded motor torque); the MuJoCo arm has 7 joints.
        ``None`` (all three) for a source without joints (the kinematic generator).
    objects : Mapping[str, tuple[ndarray, ndarray]]
        Object frame per name (``grater``: site ``grater_frame``; ``bowl``: site
        ``bowl_frame``): position (n, 3) and quaternion (n, 4); a static object may
        pass broadcast views (``numpy.broadcast_to``).
    phase : ndarray of int, shape (n,)
        Index into :attr:`phase_labels` of the teacher's current phase.
    phase_labels : tuple of str
        The phase names, :data:`PHASE_LABELS` (the grating world's) by default.
    passes : tuple of PassEvent
        Empty when the source has no process model.
    metrics : RunMetrics or None
        ``None`` when the source has no process model.
    vegetable : Mapping[str, Any] or None
        ``type``, ``length_m``, ``radius_m``, ``mass_g`` at the start; ``None`` without one.
    scenario : Mapping[str, Any]
        Scenario and teacher parameters (plain JSON), for provenance.
    rate_hz : float
    tcp_offset_m : tuple of 3 floats, or None
        The tool centre point of the mounted tool in the ``ee`` frame, m (the grating world: the
        vegetable's tip when it is mounted, ``(0, 0, TOOL_LENGTH + length)``), as a lab calibrates
        it; the recorder publishes it as a static transform. ``None``: no tool.

    All fields are keyword-only.
    """

    t: np.ndarray
    ee_pos: np.ndarray
    ee_quat: np.ndarray
    ee_force: np.ndarray
    ee_torque: np.ndarray
    objects: Mapping[str, tuple[np.ndarray, np.ndarray]]
    phase: np.ndarray
    joint_pos: np.ndarray | None = None
    joint_vel: np.ndarray | None = None
    joint_torque: np.ndarray | None = None
    phase_labels: tuple[str, ...] = PHASE_LABELS
    passes: tuple[PassEvent, ...] = ()
    metrics: RunMetrics | None = None
    vegetable: Mapping[str, Any] | None = None
    scenario: Mapping[str, Any] = field(default_factory=dict)
    rate_hz: float = 500.0
    tcp_offset_m: tuple[float, float, float] | None = None

    def __post_init__(self) -> None:
        n = self.t.shape[0]
        if self.tcp_offset_m is not None:
            tool = tuple(float(v) for v in self.tcp_offset_m)
            if len(tool) != 3 or not all(math.isfinite(v) for v in tool):
                raise ValueError(f"SimTrace.tcp_offset_m: expected 3 finite numbers (m), got {self.tcp_offset_m!r}")
            object.__setattr__(self, "tcp_offset_m", tool)
        shapes = {"ee_pos": 3, "ee_quat": 4, "ee_force": 3, "ee_torque": 3}
        for name, width in shapes.items():
            arr = getattr(self, name)
            if arr.shape != (n, width):
                raise ValueError(f"SimTrace.{name}: expected shape ({n}, {width}), got {arr.shape}")
        joints = [getattr(self, k) for k in ("joint_pos", "joint_vel", "joint_torque")]
        if any(j is None for j in joints) and not all(j is None for j in joints):
            raise ValueError("SimTrace: joint_pos, joint_vel and joint_torque are given together or not at all")
        if joints[0] is not None:
            for name, arr in zip(("joint_pos", "joint_vel", "joint_torque"), joints):
                if arr.ndim != 2 or arr.shape != (n, joints[0].shape[1]):
                    raise ValueError(f"SimTrace.{name}: expected shape ({n}, n_joints) like joint_pos,"
                                     f" got {arr.shape}")
        if self.phase.shape != (n,):
            raise ValueError(f"SimTrace.phase: expected shape ({n},), got {self.phase.shape}")
        labels = tuple(self.phase_labels)
        if not labels or not all(isinstance(x, str) and x for x in labels):
            raise ValueError(f"SimTrace.phase_labels: expected non-empty names, got {self.phase_labels!r}")
        object.__setattr__(self, "phase_labels", labels)
        for name, (pos, quat) in self.objects.items():
            if pos.shape != (n, 3) or quat.shape != (n, 4):
                raise ValueError(f"SimTrace.objects[{name!r}]: expected shapes ({n}, 3) and ({n}, 4),"
                                 f" got {pos.shape} and {quat.shape}")

    @property
    def has_joints(self) -> bool:
        """Whether the trace carries joint states."""
        return self.joint_pos is not None

    @property
    def duration_s(self) -> float:
        return float(self.t[-1])
