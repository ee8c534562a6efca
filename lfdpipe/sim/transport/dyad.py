"""Two simulated people carrying the table: the dyad demonstrations of the primitives' learning.

Bussy et al. (2012; reference chapter 4) recorded two people carrying a beam and found its motion made
of constant-velocity phases; the robot learns those primitives and when to switch between them from
the haptic cues the leading partner gives. Here both carriers of :class:`~lfdpipe.sim.transport.world.
TransportWorld` are people (docs/joint-transport.md, "Learning the primitives"):

- the **leader** (front end, :data:`~lfdpipe.sim.transport.carriers.HUMAN_IMPEDANCE`) follows its own plan (:class:`DyadPlan`): the table centre's velocity —
  forward (m/s), lateral (m/s), turning (rad/s), in the table's heading frame — per phase (stand,
  forward, stop, turn, lateral), reached with limited accelerations (ramps);
- the **follower** (rear end, where the robot stands in the evaluation; compliant in the plane,
  :data:`FOLLOWER_IMPEDANCE`) has no plan of its own timing.
  It senses the tared wrench the table exerts on its hands in its walking frame; once one of
  ``fx``, ``fy``, ``tz`` has exceeded its threshold (either sign) for ``hold_s`` continuously, it waits
  its ``reaction_s`` and then ramps to the velocity the pair agreed on for the leader's current phase
  (what to do is the shared task, *when* comes from the forces), off by a drawn factor (±``mismatch``).
  After a switch it ignores cues until its ramp has ended (a force beyond a threshold counts from then
  on). A cue while the agreed velocity is the one it already has is ignored.

Both give way (their reference drifts towards their hands, ``relax_s``: no lasting tug of war after a
stop) and neither drags harder than ``max_force_n``. Both transport the centre's velocity to their grip (a grip at ``r_x`` along the table moves laterally
by ``ω r_x`` in a turn), so the pair turns the table about its centre. Per-run variability
(:func:`draw_dyad`): the plan (order, speeds, durations), each partner's accelerations, the follower's
thresholds, hold and reaction delay; the draw is the partner model's truth and is recorded.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from lfdpipe.sim.transport.carriers import (HUMAN_IMPEDANCE, CarrierObservation, _Impedance, check_phases, limit_lead,
                                           phase_at, to_walking)
from lfdpipe.transport.admittance import AdmittanceParams

__all__ = ["DYAD_PHASES", "DyadPhase", "DyadPlan", "FollowerCarrier", "FollowerModel", "LeaderCarrier",
           "draw_dyad", "draw_follower", "draw_plan", "CUE_COMPONENTS", "FOLLOWER_IMPEDANCE"]

#: The leader's phases (the ``plan`` status of the leader, in ``/lfd/status`` of a recording).
DYAD_PHASES = ("stand", "forward", "stop", "turn_left", "turn_right", "left", "right")
#: The wrench components the follower watches, and their index in a 6-vector wrench.
CUE_COMPONENTS = {"fx": 0, "fy": 1, "tz": 5}
#: The follower's impedance: :data:`HUMAN_IMPEDANCE` made compliant in the plane (x, y, φ_z), as a person
#: who lets themselves be led (M kg / kg·m², B N·s/m / N·m·s/rad, K N/m / N·m/rad; x, y, z, φ_x, φ_y, φ_z).
FOLLOWER_IMPEDANCE = AdmittanceParams(mass=np.array([10.0, 10.0, 6.0, 0.5, 0.5, 0.8]),
                                      damping=np.array([60.0, 60.0, 150.0, 4.0, 4.0, 8.0]),
                                      stiffness=np.array([100.0, 100.0, 1500.0, 15.0, 10.0, 20.0]))


@dataclass(frozen=True)
class DyadPhase:
    """From ``t_start`` s, the table centre's velocity ``(forward m/s, lateral m/s, turn rad/s)``, heading frame,
    reached with the accelerations ``accel`` (m/s², m/s², rad/s²; None: the plan's)."""

    name: str
    t_start: float
    velocity: tuple[float, float, float]
    accel: tuple[float, float, float] | None = None


@dataclass(frozen=True)
class DyadPlan:
    """The leader's plan: phases in time order (the first at 0) and its accelerations (m/s², m/s², rad/s²)."""

    phases: tuple[DyadPhase, ...]
    accel: tuple[float, float, float] = (0.5, 0.4, 0.6)

    def __post_init__(self) -> None:
        check_phases("DyadPlan", "DyadPhase", self.phases, DYAD_PHASES)

    def at(self, t: float) -> DyadPhase:
        """The phase in effect at ``t`` s."""
        return phase_at(self.phases, t)

    def to_dict(self) -> dict:
        return {"phases": [asdict(p) for p in self.phases], "accel": list(self.accel)}


def draw_plan(rng: np.random.Generator, duration_s: float) -> DyadPlan:
    """A random leader's plan over ``duration_s``: stand 1.5–3 s, then moves separated by stops of
    1.5–3 s — forward (0.3–0.6 m/s, 3–6 s; half the time a speed change of ±0.15–0.25 m/s midway),
    turn left/right (0.2–0.35 rad/s, 2.5–4 s), step left/right (0.15–0.3 m/s, 1.5–2.5 s) — drawn with
    probabilities 0.5, 0.3, 0.2 while time is left (a move ends at least 3 s before the end). The leader's
    accelerations (0.4–0.7 m/s² forward, 0.3–0.5 m/s² lateral, 0.4–0.8 rad/s² turning) are the person's,
    times a factor drawn in [0.6, 1.5] per phase: some pulls are brisk, some gentle."""
    acc = np.array([rng.uniform(0.4, 0.7), rng.uniform(0.3, 0.5), rng.uniform(0.4, 0.8)])

    def phase(name: str, t0: float, v) -> DyadPhase:  # a person pulls harder or softer from move to move
        return DyadPhase(name, t0, tuple(float(x) for x in v), tuple(float(x) for x in acc * rng.uniform(0.6, 1.5)))

    phases = [DyadPhase("stand", 0.0, (0.0, 0.0, 0.0))]
    t = float(rng.uniform(1.5, 3.0))
    while t < duration_s - 6.0:
        kind = rng.choice(3, p=[0.5, 0.3, 0.2])
        if kind == 0:
            v = float(rng.uniform(0.3, 0.6))
            d = float(rng.uniform(3.0, 6.0))
            phases.append(phase("forward", t, (v, 0.0, 0.0)))
            if rng.random() < 0.5:
                dv = float(rng.uniform(0.15, 0.25)) * (1 if v < 0.45 else -1)
                phases.append(phase("forward", t + d / 2, (v + dv, 0.0, 0.0)))
                d = d / 2 + float(rng.uniform(2.0, 3.0))
        elif kind == 1:
            w = float(rng.uniform(0.2, 0.35)) * (1 if rng.random() < 0.5 else -1)
            d = float(rng.uniform(2.5, 4.0))
            phases.append(phase("turn_left" if w > 0 else "turn_right", t, (0.0, 0.0, w)))
        else:
            u = float(rng.uniform(0.15, 0.3)) * (1 if rng.random() < 0.5 else -1)
            d = float(rng.uniform(1.5, 2.5))
            phases.append(phase("left" if u > 0 else "right", t, (0.0, u, 0.0)))
        t += d
        phases.append(phase("stop", t, (0.0, 0.0, 0.0)))
        t += float(rng.uniform(1.5, 3.0))
    return DyadPlan(tuple(phases), tuple(float(x) for x in acc))


@dataclass(frozen=True)
class FollowerModel:
    """The follower's haptic decision rule (the partner model's truth).

    thresholds : per watched component (``fx``, ``fy`` N; ``tz`` N·m), the magnitude that triggers.
    hold_s : s the threshold must be exceeded continuously. reaction_s : s from the decision to the start
    of the ramp. accel : its ramp accelerations (m/s², m/s², rad/s²). mismatch : the velocity it ramps to
    is the agreed one times a factor drawn in ``1 ± mismatch`` per switch.
    """

    thresholds: Mapping[str, float]
    hold_s: float = 0.15
    reaction_s: float = 0.25
    accel: tuple[float, float, float] = (0.5, 0.4, 0.6)
    mismatch: float = 0.08

    def to_dict(self) -> dict:
        return {"thresholds": dict(self.thresholds), "hold_s": self.hold_s, "reaction_s": self.reaction_s,
                "accel": list(self.accel), "mismatch": self.mismatch}


class _Walker(_Impedance):
    """A person walking the table centre's planned velocity from their grip at ``r_x`` m along the table."""

    def __init__(self, params: AdmittanceParams, r_x: float, accel, max_force_n: float, relax_s: float, name: str):
        super().__init__(params, None, 0.0)
        self.r_x, self.accel, self.max_force_n, self.name = float(r_x), np.asarray(accel, float), max_force_n, name
        self.relax_s = float(relax_s)

    def start(self, pose: np.ndarray, wrench0: np.ndarray) -> None:
        self._start(pose, wrench0)
        self._ref = np.array(pose, dtype=float)
        self._vel = np.zeros(3)  # centre velocity (fwd, lat, yaw rate) the person walks now

    def _walk(self, dt: float, obs: CarrierObservation, target: np.ndarray) -> None:
        step = self.accel * dt
        self._vel += np.clip(target - self._vel, -step, step)
        fwd, lat, w = self._vel
        lat = lat + w * self.r_x
        yaw = float(self._ref[5])
        c, s = math.cos(yaw), math.sin(yaw)
        vd = np.zeros(6)
        vd[0], vd[1], vd[5] = c * fwd - s * lat, s * fwd + c * lat, w
        ref = self._ref + dt * vd
        # a person gives way: the plan's x, y, yaw drift towards where the hands are (no lasting tug of war)
        gain = dt / self.relax_s
        ref[[0, 1, 5]] += gain * (self.adm.x[[0, 1, 5]] - ref[[0, 1, 5]])
        limit_lead(ref, vd, self.adm.x, self.max_force_n / float(self.params.stiffness[0]))
        self._ref = ref
        self._move(dt, obs.wrench - self.tare, ref, vd, np.zeros(6))


class LeaderCarrier(_Walker):
    """The leading person (see the module docstring); status: ``plan`` (the phase's name) and the walked
    centre velocity ``v_fwd, v_lat, v_yaw``."""

    kind = "human"

    def __init__(self, plan: DyadPlan, r_x: float, params: AdmittanceParams = HUMAN_IMPEDANCE,
                 max_force_n: float = 60.0, relax_s: float = 2.0, name: str = "leader"):
        super().__init__(params, r_x, plan.accel, max_force_n, relax_s, name)
        self.plan = plan

    def start(self, pose: np.ndarray, wrench0: np.ndarray) -> None:
        super().start(pose, wrench0)
        self._phase = self.plan.at(0.0)

    def control(self, dt: float, obs: CarrierObservation) -> None:
        self._phase = self.plan.at(obs.t)
        self.accel = np.asarray(self._phase.accel if self._phase.accel is not None else self.plan.accel, float)
        self._walk(dt, obs, np.asarray(self._phase.velocity, float))

    def status(self) -> Mapping[str, float | str]:
        # "plan", not "phase": the recorder's /lfd/phase holds the world's own intention phases only
        return {"plan": self._phase.name, "v_fwd": float(self._vel[0]), "v_lat": float(self._vel[1]),
                "v_yaw": float(self._vel[2])}


class FollowerCarrier(_Walker):
    """The following person (see the module docstring).

    Status per sample: ``v_fwd, v_lat, v_yaw`` (walked centre velocity), ``cue`` (the component of the
    last cue that made it switch, ``""`` before any), ``n_switches``, ``t_cross`` (s, when that cue's
    force crossed its threshold), ``t_decide`` (s, ``t_cross + hold_s``), ``t_switch`` (s, the ramp's
    start), ``f_cross`` (the signed force at ``t_cross``, N or N·m).
    """

    kind = "human"

    def __init__(self, model: FollowerModel, plan: DyadPlan, r_x: float, rng: np.random.Generator,
                 params: AdmittanceParams = FOLLOWER_IMPEDANCE, max_force_n: float = 60.0, relax_s: float = 1.0,
                 name: str = "follower"):
        super().__init__(params, r_x, model.accel, max_force_n, relax_s, name)
        self.model, self.plan, self.rng = model, plan, rng

    def start(self, pose: np.ndarray, wrench0: np.ndarray) -> None:
        super().start(pose, wrench0)
        self._target = np.zeros(3)
        self._agreed = np.zeros(3)
        self._above = {c: None for c in CUE_COMPONENTS}  # since when each component is beyond its threshold
        self._pending: tuple[float, np.ndarray] | None = None  # (ramp start time, target)
        self._busy_until = 0.0
        self._cue, self._n = "", 0
        self._t_cross = self._t_decide = self._t_switch = self._f_cross = math.nan

    def control(self, dt: float, obs: CarrierObservation) -> None:
        t = obs.t
        f = to_walking(obs.wrench - self.tare, float(self.adm.x[5]))
        agreed = np.asarray(self.plan.at(t).velocity, float)
        for comp, j in CUE_COMPONENTS.items():
            # while its own ramp runs, the follower does not listen: a cue needs a crossing after it
            beyond = abs(f[j]) > self.model.thresholds[comp] and t >= self._busy_until
            if not beyond:
                self._above[comp] = None
            elif self._above[comp] is None:
                self._above[comp] = (t, float(f[j]))
        if self._pending is None and t >= self._busy_until and not np.allclose(agreed, self._agreed):
            fired = [(since[0], comp, since[1]) for comp, since in self._above.items()
                     if since is not None and t - since[0] >= self.model.hold_s]
            if fired:
                t_cross, comp, f_cross = min(fired)
                factor = 1.0 + float(self.rng.uniform(-self.model.mismatch, self.model.mismatch))
                self._pending = (t + self.model.reaction_s, agreed * factor)
                self._agreed = agreed
                self._cue, self._t_cross, self._t_decide, self._f_cross = comp, t_cross, t, f_cross
                self._above = {c: None for c in CUE_COMPONENTS}  # the next cue needs a fresh crossing
        if self._pending is not None and t >= self._pending[0]:
            self._target = self._pending[1]
            self._t_switch, self._n = t, self._n + 1
            ramp = float(np.max(np.abs(self._target - self._vel) / self.accel))
            self._busy_until = t + ramp + 0.3
            self._pending = None
        self._walk(dt, obs, self._target)

    def status(self) -> Mapping[str, float | str]:
        return {"v_fwd": float(self._vel[0]), "v_lat": float(self._vel[1]), "v_yaw": float(self._vel[2]),
                "cue": self._cue, "n_switches": float(self._n), "t_cross": self._t_cross,
                "t_decide": self._t_decide, "t_switch": self._t_switch, "f_cross": self._f_cross}


def draw_follower(rng: np.random.Generator) -> FollowerModel:
    """A follower drawn from the population: thresholds fx 6–10 N, fy 2–3.5 N, tz 0.8–1.4 N·m; hold
    0.1–0.2 s; reaction 0.15–0.35 s; accelerations 0.4–0.7 m/s², 0.3–0.5 m/s², 0.4–0.8 rad/s²."""
    th = {"fx": float(rng.uniform(6.0, 10.0)), "fy": float(rng.uniform(2.0, 3.5)), "tz": float(rng.uniform(0.8, 1.4))}
    acc = (float(rng.uniform(0.4, 0.7)), float(rng.uniform(0.3, 0.5)), float(rng.uniform(0.4, 0.8)))
    return FollowerModel(th, float(rng.uniform(0.1, 0.2)), float(rng.uniform(0.15, 0.35)), acc)


def draw_dyad(rng: np.random.Generator, duration_s: float, table_length_m: float = 1.2):
    """The two carriers of one dyad run: ``(rear follower, front leader, truth dict)`` (the plan and the
    follower model, plain JSON)."""
    plan = draw_plan(rng, duration_s)
    model = draw_follower(rng)
    half = table_length_m / 2
    follower = FollowerCarrier(model, plan, -half, np.random.default_rng(rng.integers(2**32)))
    leader = LeaderCarrier(plan, +half)
    # the carriers' stiffness in x, y, φ_z: the table sits between the two springs (the truth's weights)
    stiffness = {"rear": [float(follower.params.stiffness[j]) for j in (0, 1, 5)],
                 "front": [float(leader.params.stiffness[j]) for j in (0, 1, 5)]}
    return follower, leader, {"dyad": {"plan": plan.to_dict(), "follower": model.to_dict(), "duration_s": duration_s,
                                       "stiffness": stiffness}}


#: Version of the bytes ``simulate dyads`` writes for a seed: bump on any change of the carriers or draws.
DYAD_VERSION = "1"
EPOCH_NS = 1_700_000_000_000_000_000


def dyad_seeds(seed: int, n: int) -> list[np.random.SeedSequence]:
    """The seed of every run ``0 … n-1`` of a batch with ``seed``."""
    return np.random.SeedSequence(seed).spawn(n)


def run_dyad(seed_seq: np.random.SeedSequence, duration_s: float):
    """One dyad run: ``(trace, rng)`` — the :class:`~lfdpipe.sim.transport.world.TransportTrace` (its
    ``scenario["dyad"]`` is the partner model's truth) and the generator, for the recorder's noise."""
    from lfdpipe.sim.transport.world import TransportWorld

    rng = np.random.default_rng(seed_seq)
    follower, leader, truth = draw_dyad(rng, duration_s)
    world = TransportWorld(follower, leader, rng=rng, scenario={"kind": "dyad", **truth})
    return world.run(duration_s, stop_when_fallen=False), rng


def record_dyad(index: int, seed_seq: np.random.SeedSequence, out_dir: Path, duration_s: float, width: int) -> Path:
    """Run dyad ``index`` and record it as ``dyad_<index>.mcap`` (deterministic in ``seed_seq``)."""
    from lfdpipe.sim.transport.recording import record_transport_mcap

    trace, rng = run_dyad(seed_seq, duration_s)
    path = Path(out_dir) / f"dyad_{index:0{width}d}.mcap"
    return record_transport_mcap(path, trace, rng, epoch_ns=EPOCH_NS + index * 1_000_000_000_000)


def simulate_dyads(n: int, seed: int, out_dir: str | Path, duration_s: float, progress=None) -> list[Path]:
    """Record ``n`` dyad runs into ``out_dir`` (``dyad_00.mcap`` …), one after the other; ``progress``
    counts the runs."""
    from lfdpipe.progress import SILENT

    progress = progress or SILENT
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    width = max(2, len(str(n - 1)))
    progress.start("simulate dyads", n)
    paths = []
    for i, child in enumerate(dyad_seeds(seed, n)):
        paths.append(record_dyad(i, child, out_dir, duration_s, width))
        progress.advance()
    return paths


def run_simulate_dyads_stage(cfg, n: int | None = None, seed: int | None = None, out=None, progress=None) -> list[Path]:
    """The ``simulate dyads`` stage (``[source] generator = "dyads"``): ``[source] n`` runs of
    ``[dyads] duration_s`` with ``[source] seed`` into ``[pipeline] raw`` (options override)."""
    return simulate_dyads(cfg.source.n if n is None else n, cfg.source.seed if seed is None else seed,
                          out or cfg.pipeline.raw, cfg.dyads.duration_s, progress)
