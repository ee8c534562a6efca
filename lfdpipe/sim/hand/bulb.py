"""Screwing the bulb in the hand world: the demonstrator (Fig. 12's schedule) and Algorithm 1's executor.

**The demonstrator** (:func:`demonstrate_bulb`) stands in for the paper's human: it turns the bulb from
engaged to seated in grasp cycles (Algorithm 1's loop body: SetGrasp, turn, open, back to the initial
grasp) with the object-level controller, whose rotational stiffness about the socket axis it sets from a
known ground-truth schedule of the bulb's true progress φ = angle / 2π
(:class:`~lfdpipe.hand.impedance.StiffnessSchedule`: constant ``k_start`` up to ``phi_break``, then linear
to ``k_end``; nominal the paper's 1 → 4 N·mm/deg, break 0.8). Human-like variability, all from the demonstration's
generator (:func:`draw_bulb_demo`, then :func:`demonstrate_bulb`): the schedule's levels (±10 %) and break (±0.03), the
bulb's placement (±2 mm, ±10°) and start (φ0 in [0, 0.04]); per cycle the reference turn (60° ± 10 %),
split into 3–5 sub-turns of random share, each a minimum-jerk rise of 40–60 ms then a hold of 0.20–0.30 s.
The reference moves in sub-turns and holds still in between (its velocity is zero: the controller's
``ref_omega`` stays 0), which is what makes ``K`` and ``x_r`` identifiable apart in a window: while the
reference holds, the bulb creeps towards it and the torque falls with the gap (``f = K (x_r − x) − D ẋ``).

The stiffness is set at the start of every sub-turn from the progress the bulb will be at halfway through
it (the progress then plus half the sub-turn: the demonstrator anticipates) and held through the sub-turn
(a window must see one stiffness, as eq. 11 assumes: set at every step from the moving φ, the stiffness rose inside a window with the bulb's turn and the windowed fit read half the stiffness late in
the task). Other object stiffness is zero (``k_t = 0``, ``k_rx = k_ry = 0``, Algorithm 1's parameters),
translational damping 1 N·s/m, no rotational damping about the axis (the controller's angular velocity,
fitted to the fingertips' material velocities, differs from the virtual frame's turn rate by about
1 rad/s RMS as the pads roll on the glass, so a damping torque there is one the recorded motion cannot
explain; eq. 13 drops the damping too), the default 3 N squeeze per pad.

**The executor** (:func:`run_bulb_trial`) is Algorithm 1 with a strategy (:class:`BulbStrategy`):
InitialGrasp (the world's start), then repeat: SetGrasp, stiffness ``K(φ̂)``, the reference turned by
``cycle_turn`` over ``turn_time`` (a linear slerp), DetectSlip (:class:`~lfdpipe.hand.slip.SlipDetector` on
the three pads) stops the turn, open and move back (InitialGrasp), until no progress. The robot does not
see the bulb: its progress estimate φ̂ is odometry, the virtual frame's turn per grasp times the
``rolling_ratio`` learned from the demonstrations (the pads roll on the glass, so the frame turns less than
the bulb), and, as the paper observed that a slip marks the break point, a slip raises φ̂ to at least
``slip_phase`` and the squeeze by ``squeeze_step`` (Algorithm 1's ``K_g`` increase). The loop ends after a
grasp that turns the bulb (by odometry) less than ``stall_deg`` (seated, or stalled), unless the grasp ended
in a slip (then the next grasp, with the firmer squeeze, decides), or after ``max_cycles`` grasps.

Frames and units: world = hand frame (z up, the socket axis), rad, N·m, N·m/rad, s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import mujoco
import numpy as np

from lfdpipe.hand.impedance import StiffnessSchedule
from lfdpipe.hand.slip import PAPER_MU, SlipDetector
from lfdpipe.sim.hand.controller import ObjectImpedanceController, grasp_gains
from lfdpipe.sim.hand.objects import BULB_TURN, bulb_resisting_torque
from lfdpipe.sim.hand.world import HandTrace, HandWorld
from lfdpipe.sim.paths import min_jerk
from lfdpipe.sim.world import SimulationError, trace_decimation

__all__ = ["BulbDemoSetup", "BulbOutcome", "BulbStrategy", "BulbTrial", "MODE_CLOSING", "MODE_FREE", "MODE_TURNING",
           "NOMINAL_SCHEDULE", "PAPER_K_END", "PAPER_K_START", "demonstrate_bulb", "draw_bulb_demo",
           "draw_bulb_trial", "run_bulb_trial", "yaw_of"]

#: The paper's stiffness about the socket axis before the break, 1 N·mm/deg in N·m/rad.
PAPER_K_START: float = math.degrees(1e-3)
#: Its upper bound at the end of the task, 4 N·mm/deg in N·m/rad.
PAPER_K_END: float = math.degrees(4e-3)
#: The demonstrator's nominal ground-truth schedule (each demonstration varies it, :func:`draw_bulb_demo`).
NOMINAL_SCHEDULE = StiffnessSchedule(PAPER_K_START, PAPER_K_END, 0.8)
#: Nominal rotational damping about the socket axis, N·m·s/rad.
NOMINAL_DAMPING: float = 0.0
#: Seated: the bulb within this of the hinge's upper limit, rad.
SEATED_TOL: float = math.radians(1.0)

#: Controller modes, recorded per sample: fingers moving freely (open, InitialGrasp), closing on the bulb
#: (grasp springs only), turning (the object impedance on: SetGrasp done).
MODE_FREE, MODE_CLOSING, MODE_TURNING = 0, 1, 2


def yaw_of(rotation: np.ndarray) -> float:
    """Heading of a frame's x axis about world z, rad (the turn of a frame about the socket axis).

    Parameters
    ----------
    rotation : ndarray, shape (3, 3)
        Columns = the frame's axes in the world.
    """
    return math.atan2(rotation[1, 0], rotation[0, 0])


def _rz(th: float) -> np.ndarray:
    return np.array([math.cos(th / 2), 0.0, 0.0, math.sin(th / 2)])


@dataclass(frozen=True)
class BulbDemoSetup:
    """One demonstration's drawn conditions (:func:`draw_bulb_demo`).

    Attributes
    ----------
    seed : int
    schedule : StiffnessSchedule
        Ground-truth stiffness about the socket axis, N·m/rad, over the true progress φ.
    damping : float
        Rotational damping about the axis, N·m·s/rad.
    offset : tuple of 3 float
        Bulb placement shift, m.
    yaw : float
        Placement rotation about z, rad.
    phi_start : float
        Progress at the start.
    squeeze : float
        Grasp-spring force per pad, N.
    max_cycles : int
    """

    seed: int
    schedule: StiffnessSchedule
    damping: float
    offset: tuple[float, float, float]
    yaw: float
    phi_start: float
    squeeze: float = 3.0
    max_cycles: int = 24


def draw_bulb_demo(rng: np.random.Generator, seed: int = 0, schedule: StiffnessSchedule = NOMINAL_SCHEDULE,
                   ) -> BulbDemoSetup:
    """The conditions of one demonstration drawn from ``rng`` around ``schedule`` (module docstring); ``seed``
    (the demonstration's index) is only recorded. :func:`demonstrate_bulb` then draws the sub-turns and their
    timings from the same generator."""
    k0 = schedule.k_start * rng.uniform(0.9, 1.1)
    k1 = schedule.k_end * rng.uniform(0.9, 1.1)
    pb = float(np.clip(schedule.phi_break + rng.uniform(-0.03, 0.03), 0.05, 0.95))
    return BulbDemoSetup(seed=int(seed), schedule=StiffnessSchedule(k0, k1, pb), damping=NOMINAL_DAMPING,
                         offset=tuple(float(v) for v in rng.uniform(-0.002, 0.002, 3)),
                         yaw=float(rng.uniform(-math.radians(10), math.radians(10))),
                         phi_start=float(rng.uniform(0.0, 0.04)))


def _bulb_gains(squeeze: float, k_axis: float, damping: float):
    return grasp_gains("bulb", squeeze=squeeze, k_trans=(0.0, 0.0, 0.0), d_trans=(1.0, 1.0, 1.0),
                       k_rot=(0.0, 0.0, float(k_axis)), d_rot=(0.0, 0.0, float(damping)))


class _Logged:
    """The controller as the world's callback, logging the demonstrator's quantities at the trace's samples."""

    def __init__(self, ctrl: ObjectImpedanceController, every: int, schedule=None):
        self.ctrl, self.every, self.schedule = ctrl, every, schedule
        self.mode = MODE_CLOSING
        self.rows: list[tuple] = []

    def __getattr__(self, name):  # close_grasp's contact_points, start_closing, set_grasp
        return getattr(self.ctrl, name)

    def set_stiffness(self, world: HandWorld, ahead: float = 0.0) -> None:
        """The schedule's stiffness at the bulb's progress plus ``ahead``, held until the next call."""
        k = self.schedule(world.bulb_angle / BULB_TURN + ahead)
        self.ctrl.gains = self.ctrl.gains.with_(k_rot=(0.0, 0.0, float(k)))

    def __call__(self, world: HandWorld) -> np.ndarray:
        c = self.ctrl
        tau = c(world)
        if world.step_count % self.every == 0:
            rr = np.empty(9)
            mujoco.mju_quat2Mat(rr, c.ref_quat)
            mode = MODE_TURNING if c.manipulation else MODE_CLOSING
            self.rows.append((mode, c.gains.k_rot[2] if c.manipulation else 0.0,
                              yaw_of(rr.reshape(3, 3)) if c.manipulation else math.nan,
                              float(c.state.torque[2]), yaw_of(c.state.rotation), *c.ref_pos, *c.ref_quat))
        return tau

    def pad_free(self, world: HandWorld) -> None:
        """Rows for the samples taken while another controller moved the fingers (open, InitialGrasp)."""
        n = -(-world.step_count // self.every)
        while len(self.rows) < n:
            last = self.rows[-1][5:] if self.rows else (0.0,) * 3 + (1.0, 0.0, 0.0, 0.0)
            self.rows.append((MODE_FREE, 0.0, math.nan, 0.0, math.nan, *last))


def demonstrate_bulb(setup: BulbDemoSetup, rng: np.random.Generator) -> tuple[HandTrace, dict[str, np.ndarray]]:
    """One demonstration (module docstring): the 240 Hz trace and its ground truth.

    Returns
    -------
    trace : HandTrace
        ``info`` has the setup (seed, schedule, damping, placement) and ``seated``.
    truth : dict of ndarray, each shape (n,), one value per trace sample
        ``mode`` (int: :data:`MODE_FREE`, :data:`MODE_CLOSING`, :data:`MODE_TURNING`), ``phi`` (true progress),
        ``resisting_torque`` (τ(φ), N·m), ``stiffness`` (the commanded K about the axis, N·m/rad, 0 unless
        turning), ``reference`` (the reference's heading x_r, rad, NaN unless turning), ``torque`` (the
        commanded object torque about the axis, N·m: the manipulating torque of eq. 11), ``frame_yaw`` (the
        virtual frame's heading, rad, NaN while free); ``ref_pos`` (n, 3) and ``ref_quat`` (n, 4), the
        controller's reference (meaningful while turning).

    The sub-turns and their timings are drawn from ``rng``.
    """
    w = HandWorld("bulb", offset=setup.offset, yaw=setup.yaw)
    w.data.qpos[w.index.bulb_turn_qpos] = setup.phi_start * BULB_TURN
    mujoco.mj_forward(w.model, w.data)
    every = trace_decimation(w.trace_hz, w.dt)
    c = ObjectImpedanceController(w.model, w.index, _bulb_gains(setup.squeeze, setup.schedule(setup.phi_start),
                                                                 setup.damping))
    log = _Logged(c, every, setup.schedule)
    seated = False
    for _ in range(setup.max_cycles):
        w.close_grasp(log)
        q0 = c.ref_quat.copy()
        total = math.radians(60.0) * rng.uniform(0.9, 1.1)
        n_sub = int(rng.integers(3, 6))
        shares = rng.dirichlet(np.full(n_sub, 4.0))
        th = 0.0
        for share in shares:
            start, size = th, total * share
            log.set_stiffness(w, ahead=0.5 * size / BULB_TURN)
            rise = round(rng.uniform(0.04, 0.06) / w.dt)
            hold = round(rng.uniform(0.20, 0.30) / w.dt)
            for i in range(rise + hold):
                th = start + size * min_jerk((i + 1) / rise)[0]
                mujoco.mju_mulQuat(c.ref_quat, _rz(th), q0)
                w.step(log)
        seated = w.bulb_angle >= BULB_TURN - SEATED_TOL
        w.open_to_pregrasp()
        log.pad_free(w)
        if seated:
            break
    trace = w.trace(info={"seed": setup.seed, "schedule": setup.schedule.to_dict(), "damping": setup.damping,
                          "offset": list(setup.offset), "yaw": setup.yaw, "phi_start": setup.phi_start,
                          "squeeze": setup.squeeze, "seated": bool(seated)})
    rows = log.rows[:len(trace.t)]
    if len(rows) != len(trace.t):
        raise SimulationError(f"bulb demo {setup.seed}: {len(rows)} logged rows for {len(trace.t)} samples")
    arr = np.array(rows, dtype=float)
    phi = np.clip(trace.bulb_angle / BULB_TURN, 0.0, 1.0)
    truth = {"mode": arr[:, 0].astype(np.int64), "phi": phi,
             "resisting_torque": np.asarray(bulb_resisting_torque(trace.bulb_angle), dtype=float),
             "stiffness": arr[:, 1], "reference": arr[:, 2], "torque": arr[:, 3], "frame_yaw": arr[:, 4],
             "ref_pos": arr[:, 5:8], "ref_quat": arr[:, 8:12]}
    return trace, truth


# ------------------------------------------------------------------------------------------ executor --
@dataclass(frozen=True)
class BulbStrategy:
    """How Algorithm 1 turns the bulb (module docstring).

    Attributes
    ----------
    name : str
    schedule : StiffnessSchedule
        Stiffness about the axis over the estimated progress φ̂, N·m/rad (a constant: ``k_start == k_end``).
    cycle_turn : float
        Reference turn per grasp, rad (Algorithm 1: 60°).
    turn_time : float
        Duration of the reference's slerp, s, then ``hold_time`` s held.
    rolling_ratio : float
        Bulb turn per turn of the virtual frame while grasped (odometry).
    slip_phase : float or None
        On a slip, φ̂ becomes at least this (the learned break point); None: no phase update.
    damping : float
        N·m·s/rad about the axis.
    squeeze, squeeze_step : float
        Grasp-spring force per pad at the start, and its increase after each slip, N.
    mu : float
        Slip test's friction coefficient.
    slip_hold : int
        Samples (of 240 Hz) outside the cone for a slip.
    stall_deg : float
        A grasp that turns the bulb (by odometry) less than this makes no progress, deg.
    max_cycles : int
    hold_time : float
    """

    name: str
    schedule: StiffnessSchedule
    cycle_turn: float = math.radians(60.0)
    turn_time: float = 0.8
    rolling_ratio: float = 1.0
    slip_phase: float | None = None
    damping: float = NOMINAL_DAMPING
    squeeze: float = 1.5
    squeeze_step: float = 0.25
    mu: float = PAPER_MU
    slip_hold: int = 3
    stall_deg: float = 2.0
    max_cycles: int = 16
    hold_time: float = 0.15

    def to_dict(self) -> dict:
        d = {k: getattr(self, k) for k in self.__dataclass_fields__ if k != "schedule"}
        d["schedule"] = self.schedule.to_dict()
        return d


@dataclass(frozen=True)
class BulbTrial:
    """One trial's conditions (:func:`draw_bulb_trial`): placement and start, unseen by the demonstrations.

    Attributes
    ----------
    seed : int
    offset : tuple of 3 float
        m.
    yaw : float
        rad.
    phi_start : float
        True progress at the start.
    phi_known : float
        What the executor is told the start is (its φ̂ at the start).
    """

    seed: int
    offset: tuple[float, float, float]
    yaw: float
    phi_start: float
    phi_known: float


def draw_bulb_trial(seed: int, k: int, phi_known: float = 0.7, phi_jitter: float = 0.03) -> BulbTrial:
    """Trial ``k`` of an evaluation seeded ``seed`` (``default_rng([seed, k])``): placement ±3 mm, ±15° (wider
    than the demonstrations' ±2 mm, ±10°) and true start ``phi_known`` ± ``phi_jitter`` (the executor is
    told ``phi_known``)."""
    rng = np.random.default_rng([seed, k])
    return BulbTrial(seed=int(k), offset=tuple(float(v) for v in rng.uniform(-0.003, 0.003, 3)),
                     yaw=float(rng.uniform(-math.radians(15), math.radians(15))),
                     phi_start=float(phi_known + rng.uniform(-phi_jitter, phi_jitter)), phi_known=float(phi_known))


@dataclass
class BulbOutcome:
    """What one trial did.

    Attributes
    ----------
    success : bool
        Seated at the end and no grasp lost during a turn.
    seated : bool
    lost_grasp : bool
        A pad lost contact while turning (the bulb dropped from the grasp).
    phi_end : float
        True progress at the end.
    phi_estimate : float
        The executor's φ̂ at the end.
    grasps : int
        SetGrasp calls; ``regrasps = grasps − 1``.
    slips : int
        Slips detected (each ends its grasp).
    peak_torque : float
        Largest commanded torque about the axis, N·m.
    max_friction_ratio : float
        Largest |f_t| / f_n of the three pads while turning.
    sim_time : float
        s.
    cycles : list of dict
        Per grasp: phi_estimate, stiffness, turned_deg (true), odometry_deg, slip.
    """

    success: bool
    seated: bool
    lost_grasp: bool
    phi_end: float
    phi_estimate: float
    grasps: int
    slips: int
    peak_torque: float
    max_friction_ratio: float
    sim_time: float
    cycles: list = field(default_factory=list)

    @property
    def regrasps(self) -> int:
        return max(0, self.grasps - 1)

    def to_dict(self) -> dict:
        return {"success": self.success, "seated": self.seated, "lost_grasp": self.lost_grasp,
                "phi_end": self.phi_end, "phi_estimate": self.phi_estimate, "grasps": self.grasps,
                "regrasps": self.regrasps, "slips": self.slips, "peak_torque": self.peak_torque,
                "max_friction_ratio": self.max_friction_ratio, "sim_time": self.sim_time, "cycles": self.cycles}


def run_bulb_trial(strategy: BulbStrategy, trial: BulbTrial) -> BulbOutcome:
    """Algorithm 1 with ``strategy`` on the world of ``trial`` (module docstring)."""
    w = HandWorld("bulb", offset=trial.offset, yaw=trial.yaw)
    w.data.qpos[w.index.bulb_turn_qpos] = trial.phi_start * BULB_TURN
    mujoco.mj_forward(w.model, w.data)
    squeeze = strategy.squeeze
    phi_hat = trial.phi_known
    c = ObjectImpedanceController(w.model, w.index, _bulb_gains(squeeze, strategy.schedule(phi_hat),
                                                                 strategy.damping))
    det = SlipDetector(strategy.mu, strategy.slip_hold)
    every = trace_decimation(w.trace_hz, w.dt)
    n_turn = max(1, round(strategy.turn_time / w.dt))
    n_all = n_turn + round(strategy.hold_time / w.dt)
    stall = math.radians(strategy.stall_deg)
    grasps = slips = still = 0
    lost = False
    peak = ratio = 0.0
    cycles = []
    for _ in range(strategy.max_cycles):
        c.gains = _bulb_gains(squeeze, strategy.schedule(phi_hat), strategy.damping)
        try:
            w.close_grasp(c)
        except SimulationError:
            lost = True
            break
        grasps += 1
        det.reset()
        q0 = c.ref_quat.copy()
        yaw0 = yaw_of(c.state.rotation)
        a0 = w.bulb_angle
        k_used = []
        slipped = False
        for i in range(n_all):
            frame_turn = (yaw_of(c.state.rotation) - yaw0 + math.pi) % (2 * math.pi) - math.pi
            k = strategy.schedule(phi_hat + strategy.rolling_ratio * frame_turn / BULB_TURN)
            c.gains = c.gains.with_(k_rot=(0.0, 0.0, float(k)))
            th = strategy.cycle_turn * min(1.0, (i + 1) / n_turn)
            mujoco.mju_mulQuat(c.ref_quat, _rz(th), q0)
            w.step(c)
            k_used.append(k)
            peak = max(peak, abs(float(c.state.torque[2])))
            cts = w.contacts
            if not cts.in_contact[:3].all():
                lost = True
                break
            ratio = max(ratio, float(np.nanmax(cts.friction_ratio()[:3])))
            if w.step_count % every == 0 and det.update(cts.tangential_force[:3], cts.normal_force[:3]):
                slipped = True
                break
        frame_turn = (yaw_of(c.state.rotation) - yaw0 + math.pi) % (2 * math.pi) - math.pi
        odo = strategy.rolling_ratio * frame_turn
        cycles.append({"phi_estimate": phi_hat, "stiffness": float(np.mean(k_used)),
                       "turned_deg": math.degrees(w.bulb_angle - a0), "odometry_deg": math.degrees(odo),
                       "slip": slipped})
        if lost:
            break
        phi_hat = phi_hat + odo / BULB_TURN
        if slipped:
            slips += 1
            squeeze += strategy.squeeze_step
            if strategy.slip_phase is not None:
                phi_hat = max(phi_hat, strategy.slip_phase)
        w.open_to_pregrasp()
        still = still + 1 if odo < stall else 0
        if (still and not slipped) or still >= 2:  # no progress: seated or stalled (after a slip, one retry)
            break
    seated = w.bulb_angle >= BULB_TURN - SEATED_TOL
    return BulbOutcome(success=bool(seated and not lost), seated=bool(seated), lost_grasp=bool(lost),
                       phi_end=float(w.bulb_angle / BULB_TURN), phi_estimate=float(phi_hat), grasps=grasps,
                       slips=slips, peak_torque=peak, max_friction_ratio=ratio, sim_time=w.time, cycles=cycles)
