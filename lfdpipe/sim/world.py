"""One simulated run of the grating world: stepping, process model, trace.

:class:`GratingWorld` wraps a private ``MjModel`` / ``MjData`` pair built for
one :class:`~lfdpipe.sim.scene.Scenario`, a
:class:`~lfdpipe.sim.process.GratingProcess` and a trace sampler.  Each
:meth:`GratingWorld.step`:

1. ``mj_step1`` (positions, velocities, collisions of the current state);
2. ``tau, phase = controller(world)``: the controller reads fresh kinematics
   (``world.data``) and the contact forces of the previous step
   (``world.contacts``); torques are clipped to ``TORQUE_LIMITS``;
3. the sample of this state is taken if due (pose, joints, torque, phase);
4. ``mj_step2`` (constraint forces, integration); any MuJoCo warning raises
   :class:`SimulationError`;
5. the contacts of the state are read (``mj_contactForce``) and the process
   model is advanced (removal, shrink, break, passes); the sample gets its
   wrench.

The trace's wrench (``ee_force`` / ``ee_torque``) is computed from the
contact forces on the tool (holder + vegetable): the force the environment
exerts on the tool and its moment about the ``ee`` site, in the base frame.
This is what a load-compensated wrist sensor reports after rotation into the
base frame (the held weight is never in it), without the inertial error a
real tare would leave.

Frames and units: base (= world) frame, m, rad, N, N m, s; quaternions
``(w, x, y, z)``, their sign kept continuous along the trace.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping
from typing import Any, Protocol

import mujoco
import numpy as np

from lfdpipe.sim.process import (
    MATERIALS,
    ContactReading,
    GratingProcess,
    ProcessParams,
    VegetableMaterial,
    _ContactIds,
    read_contacts,
)
from lfdpipe.sim.scene import (
    TOOL_LENGTH,
    TORQUE_LIMITS,
    Scenario,
    build_model,
    make_data,
    vegetable_mass,
    warning_counts,
)
from lfdpipe.sim.trace import PHASE_LABELS, SimTrace

__all__ = ["TRACE_HZ", "Controller", "GratingWorld", "SimulationError"]

#: Default trace rate, Hz.
TRACE_HZ: float = 500.0


def trace_decimation(trace_hz: float, timestep: float) -> int:
    """Physics steps per trace sample, ``1 / (trace_hz · timestep)`` (trace_hz in Hz, timestep in s);
    ``ValueError`` unless it is a positive integer (every world samples its trace on exact steps)."""
    ratio = 1.0 / (trace_hz * timestep) if trace_hz > 0 else math.nan
    if not (trace_hz > 0 and abs(ratio - round(ratio)) < 1e-9 and round(ratio) >= 1):
        raise ValueError(f"trace_hz={trace_hz} Hz: 1 / (trace_hz * timestep) must be a positive integer "
                         f"(timestep {timestep} s)")
    return round(ratio)


class SimulationError(RuntimeError):
    """The simulation became invalid (MuJoCo warning) or a run did not finish."""


class Controller(Protocol):
    """What :meth:`GratingWorld.step` drives.

    ``__call__(world) -> (tau, phase)``: joint torques, shape (7,), N m, and
    the current phase index into ``PHASE_LABELS``.  Called between
    ``mj_step1`` and ``mj_step2``.  An optional boolean attribute ``done``
    tells :meth:`GratingWorld.run` that the controller has finished.
    """

    def __call__(self, world: GratingWorld) -> tuple[np.ndarray, int]: ...


def _continuous(quat: np.ndarray, prev: np.ndarray | None) -> np.ndarray:
    if prev is None:
        return quat if quat[0] >= 0 else -quat
    return quat if quat @ prev >= 0 else -quat


class GratingWorld:
    """A grating scene being simulated, with its process model and trace.

    Parameters
    ----------
    scenario : Scenario
        Object poses, vegetable, initial joints.  The model is compiled here
        and is private to the world (the process model rewrites it).
    material : VegetableMaterial, optional
        ``MATERIALS[scenario.vegetable]`` by default; its ``friction`` is set
        on ``grater_blade``.
    process_params : ProcessParams, optional
    trace_hz : float
        Trace rate, Hz; ``1 / (trace_hz * timestep)`` must be an integer.

    Attributes
    ----------
    model, data : mujoco.MjModel, mujoco.MjData
    process : GratingProcess
    contacts : ContactReading
        Contacts of the last completed step (what a controller may read).
    step_count : int
    """

    def __init__(self, scenario: Scenario, *, material: VegetableMaterial | None = None,
                 process_params: ProcessParams | None = None, trace_hz: float = TRACE_HZ):
        self.scenario = scenario
        self.material = MATERIALS[scenario.vegetable] if material is None else material
        if self.material.name != scenario.vegetable:
            raise ValueError(f"material {self.material.name!r} does not match the scenario's "
                             f"vegetable {scenario.vegetable!r}")
        self.process_params = ProcessParams() if process_params is None else process_params
        self.model = build_model(scenario)
        self.model.geom_friction[self.model.geom("grater_blade").id, 0] = self.material.friction
        self.data = make_data(self.model, scenario)
        self.dt = float(self.model.opt.timestep)
        self._every = trace_decimation(trace_hz, self.dt)
        self.trace_hz = float(trace_hz)
        self.process = GratingProcess(self.model, self.material, self.process_params,
                                      scenario.vegetable_length, scenario.vegetable_radius)
        self._ids = _ContactIds(self.model)
        self._ee = self.model.site("ee").id
        self._objects = {"grater": self.model.site("grater_frame").id,
                         "bowl": self.model.site("bowl_frame").id}
        self._lim = np.asarray(TORQUE_LIMITS)
        self._neg_lim = -self._lim
        self.contacts = ContactReading()
        self.step_count = 0
        self.phase = 0
        # trace samples; the orientations are kept as site matrices and turned into quaternions
        # only when trace() is asked for (a replay never asks)
        self._sites = np.array([self._ee, *self._objects.values()])
        self._site_rows: list[tuple[np.ndarray, np.ndarray]] = []  # (site_xpos, site_xmat) rows of _sites
        self._rows: dict[str, list[np.ndarray]] = {
            k: [] for k in ("ee_force", "ee_torque", "joint_pos", "joint_vel", "joint_torque")}
        self._phase_rows: list[int] = []
        self._warnings = self.data.warning.number  # a live view of MjData's warning counters

    # ------------------------------------------------------------- state --
    @property
    def time(self) -> float:
        """Time of the current state, s (``step_count * timestep``)."""
        return self.step_count * self.dt

    @property
    def in_contact(self) -> bool:
        """Whether the tool touched anything in the last step."""
        return self.contacts.n_contacts > 0

    def site_pose(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """Position (3,) and rotation matrix (3, 3) of a site, world (copies)."""
        sid = self.model.site(name).id
        return self.data.site_xpos[sid].copy(), self.data.site_xmat[sid].reshape(3, 3).copy()

    # -------------------------------------------------------------- step --
    def step(self, controller: Controller) -> None:
        """Advance one timestep under ``controller`` (see the module docstring)."""
        m, d = self.model, self.data
        mujoco.mj_step1(m, d)
        tau, phase = controller(self)
        tau = np.minimum(np.maximum(tau, self._neg_lim), self._lim)
        d.ctrl[:] = tau
        self.phase = int(phase)
        qvel = d.qvel.copy()
        sample = self.step_count % self._every == 0
        if sample:
            self._site_rows.append((d.site_xpos[self._sites], d.site_xmat[self._sites]))
            r = self._rows
            r["joint_pos"].append(d.qpos.copy())
            r["joint_vel"].append(qvel)
            r["joint_torque"].append(tau)
            self._phase_rows.append(self.phase)
        mujoco.mj_step2(m, d)
        if np.count_nonzero(self._warnings):
            raise SimulationError(
                f"MuJoCo warning at t={self.time:.3f} s (step {self.step_count}): "
                f"{warning_counts(d)}; scenario {self.scenario}")
        self.contacts = read_contacts(m, d, self._ids, qvel)
        self.process.update(self.time, self.dt, self.contacts, d)
        if sample:
            self._rows["ee_force"].append(self.contacts.force_on_tool.copy())
            self._rows["ee_torque"].append(self.contacts.torque_on_tool.copy())
        self.step_count += 1

    def _sampled_poses(self) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Position (n, 3) and sign-continuous quaternion (n, 4) of every sampled site, by name."""
        n = len(self._site_rows)
        names = ["ee", *self._objects]
        pos = np.array([p for p, _ in self._site_rows], dtype=float).reshape(n, len(names), 3)
        quat = np.zeros((n, len(names), 4))
        q = np.empty(4)
        for j in range(len(names)):
            prev = None
            for k, (_, mats) in enumerate(self._site_rows):
                mujoco.mju_mat2Quat(q, mats[j])
                prev = _continuous(q.copy(), prev)
                quat[k, j] = prev
        return {name: (np.ascontiguousarray(pos[:, j]), np.ascontiguousarray(quat[:, j]))
                for j, name in enumerate(names)}

    def run(self, controller: Controller, *, max_time: float,
            stop: Callable[[GratingWorld], bool] | None = None) -> None:
        """Step until ``controller.done`` (or ``stop(world)``) is true.

        Raises
        ------
        SimulationError
            If neither happens within ``max_time`` seconds of simulated time.
        """
        n_max = self.step_count + math.ceil(max_time / self.dt)
        while self.step_count < n_max:
            self.step(controller)
            if getattr(controller, "done", False) or (stop is not None and stop(self)):
                return
        raise SimulationError(
            f"run did not finish within {max_time:.1f} s of simulated time "
            f"(t={self.time:.2f} s, phase {PHASE_LABELS[self.phase]!r}, "
            f"{len(self.process.passes)} passes); scenario {self.scenario}")

    # ------------------------------------------------------------- trace --
    def trace(self, scenario_info: Mapping[str, Any] | None = None) -> SimTrace:
        """The run so far as a :class:`SimTrace` (closes an open pass).

        Parameters
        ----------
        scenario_info : mapping, optional
            Extra provenance merged into ``SimTrace.scenario`` (plain JSON);
            ``scene`` (``dataclasses.asdict(scenario)``), ``material`` and
            ``process`` are always there.
        """
        metrics = self.process.finish(self.time)
        n = len(self._phase_rows)
        poses = self._sampled_poses()
        arrays = {k: (np.array(v, dtype=float) if v else np.zeros((0, w)))
                  for (k, v), w in zip(self._rows.items(), (3, 3, 7, 7, 7))}
        arrays["ee_pos"], arrays["ee_quat"] = poses.pop("ee")
        objects = {name: (p.reshape(n, 3), q.reshape(n, 4)) for name, (p, q) in poses.items()}
        info: dict[str, Any] = {
            "scene": dataclasses.asdict(self.scenario),
            "material": dataclasses.asdict(self.material),
            "process": dataclasses.asdict(self.process_params),
        }
        if scenario_info:
            info.update(scenario_info)
        s = self.scenario
        return SimTrace(
            t=np.arange(n) / self.trace_hz,
            objects=objects,
            phase=np.array(self._phase_rows, dtype=int),
            passes=tuple(self.process.passes),
            metrics=metrics,
            vegetable={"type": s.vegetable, "length_m": s.vegetable_length,
                       "radius_m": s.vegetable_radius,
                       "mass_g": 1e3 * vegetable_mass(s.vegetable_length, s.vegetable_radius)},
            scenario=info,
            rate_hz=self.trace_hz,
            tcp_offset_m=(0.0, 0.0, TOOL_LENGTH + s.vegetable_length),
            **arrays,
        )
