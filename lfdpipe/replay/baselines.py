"""The paper's standard control modes (section IV-D): a recorded demonstration replayed as it was.

- ``pos``: the demonstration's flange trajectory (pose over time, the ingested demo) tracked by the
  stiffest stable Cartesian impedance (``POS_STIFFNESS``): the recorded path is followed whatever
  the vegetable does.
- ``imp``: the same trajectory with a Cartesian impedance of fixed stiffness ``IMP_STIFFNESS``, the
  spec's base stiffness (what ``amp`` modulates with λ).

Both run in the demonstration's own setup (grater, bowl, vegetable as recorded on the
demonstration's ``/lfd/scenario`` topic: re-enacting that demonstration, not an input of a
controller) and, by default, compensate the vegetable's shortening as the paper's authors did
("we constantly compensated for the decrease of the vegetable's height"): the target is moved
along the grater normal by the length the vegetable has lost so far *beyond what it had lost at
the same moment of the demonstration* (the recorded path already follows the demonstration's
own shortening: the teacher touched the surface anew every pass). The demonstration's loss over
time comes from its ``/lfd/passes`` record: each pass's grams, spread linearly over the pass.

A replayed vegetable may also start shorter than the demonstration's did: in the paper's Table II
every round replays D_i on the vegetable D_i and the earlier rounds have already grated
(:mod:`lfdpipe.evaluate.table2`). With ``demo_length0_m`` (the length of the demonstration's
vegetable when it began) the target also moves down by that start shortfall, ``demo_length0_m``
minus the replayed vegetable's length at the start, so the compensation is the difference of the
two vegetables' lengths at the same moment of the recording::

    c(t) = ramp(t) * (L_demo(0) - L_replay(0)) + lost_replay(t) - lost_demo(t)

(``L_demo(t) - L_replay(t)``). The shortfall is brought in over the first ``SHORTFALL_RAMP_S``
(minimum jerk): at t = 0 the arm rests where the recording starts, and a step of centimetres
in the stiff ``pos`` target would be a jolt; every recorded reach takes longer than that.

Units: m, s, N, rad; frames: base (= world).
"""

from __future__ import annotations

import math

import numpy as np

from lfdpipe.sim.controller import CartesianCommand, HybridImpedanceController, ImpedanceGains

POS_STIFFNESS = 8000.0   # N/m: the stiffest translational stiffness found stable at 1 ms with the arm's damping
POS_DAMPING = 250.0      # N·s/m
IMP_STIFFNESS = 1500.0   # N/m: the spec's base stiffness
IMP_DAMPING = 60.0       # N·s/m: the executor's
ROT_STIFFNESS = 60.0     # N·m/rad (as the spec and the teacher)
MODES = ("pos", "imp")
SHORTFALL_RAMP_S = 1.0   # s: the start shortfall of a shorter replayed vegetable is brought in over this


class TrajectoryReplay:
    """Replay a flange trajectory with a Cartesian impedance (a world ``Controller``).

    Parameters
    ----------
    world : GratingWorld
    t : ndarray, shape (n,)
        s, from 0 (the demonstration's own clock).
    pos : ndarray, shape (n, 3)
        Flange positions, m, base frame.
    quat : ndarray, shape (n, 4)
        Flange orientations ``(w, x, y, z)``, sign-continuous.
    mode : {"pos", "imp"}
    compensate : bool
        Move the target along the grater normal by the vegetable's lost length beyond the
        demonstration's (``demo_loss``).
    demo_loss : callable, optional
        ``time → m``: the length the demonstration's vegetable had lost at that time (0 if omitted).
    demo_length0_m : float, optional
        Length of the demonstration's vegetable at its start, m; the replayed vegetable's own
        length at the start if omitted (no start shortfall). See the module docstring.
    """

    def __init__(self, world, t: np.ndarray, pos: np.ndarray, quat: np.ndarray, mode: str = "pos",
                 compensate: bool = True, demo_loss=None, demo_length0_m: float | None = None):
        if mode not in MODES:
            raise ValueError(f"mode: expected one of {MODES}, got {mode!r}")
        k, d = (POS_STIFFNESS, POS_DAMPING) if mode == "pos" else (IMP_STIFFNESS, IMP_DAMPING)
        self.law = HybridImpedanceController(world.model, site="ee", gains=ImpedanceGains(
            stiffness=(k, k, k), damping=(d, d, d), rot_stiffness=ROT_STIFFNESS,
            rot_damping=2.0 * math.sqrt(ROT_STIFFNESS * 0.05)))
        self.t, self.pos, self.quat = np.asarray(t), np.asarray(pos), np.asarray(quat)
        self.compensate = compensate
        self.demo_loss = demo_loss or (lambda time: 0.0)
        #: m: how much shorter the replayed vegetable is than the demonstration's was at the start
        self.shortfall_m = 0.0 if demo_length0_m is None else float(demo_length0_m) - world.process.length0
        self.mode = mode
        self.dt = float(world.dt)
        self.cmd = CartesianCommand()
        self._grater = world.model.site("grater_frame").id
        self.done = False

    def target(self, time: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position, velocity and orientation of the recording at ``time`` (held after its end)."""
        t = min(max(time, self.t[0]), self.t[-1])
        k = int(np.clip(np.searchsorted(self.t, t) - 1, 0, self.t.size - 2))
        s = (t - self.t[k]) / (self.t[k + 1] - self.t[k])
        pos = (1 - s) * self.pos[k] + s * self.pos[k + 1]
        vel = (self.pos[k + 1] - self.pos[k]) / (self.t[k + 1] - self.t[k]) if time < self.t[-1] else np.zeros(3)
        q = self.quat[k] if s < 0.5 else self.quat[k + 1]
        return pos, vel, q / np.linalg.norm(q)

    def compensation(self, time: float, lost_m: float) -> float:
        """How far (m) the target moves down the grater normal at ``time`` when the replayed vegetable
        has lost ``lost_m`` in this replay: ``L_demo(t) − L_replay(t)`` (module docstring)."""
        s = min(max(time / SHORTFALL_RAMP_S, 0.0), 1.0)
        ramp = s ** 3 * (10.0 - 15.0 * s + 6.0 * s * s)
        return ramp * self.shortfall_m + lost_m - self.demo_loss(time - self.t[0])

    def __call__(self, world) -> tuple[np.ndarray, int]:
        pos, vel, quat = self.target(world.time)
        if self.compensate:  # the experimenter's compensation: down the grater normal by the lost length
            normal = world.data.site_xmat[self._grater].reshape(3, 3)[:, 2]
            pos = pos - normal * self.compensation(world.time, world.process.length0 - world.process.length)
        cmd = self.cmd
        cmd.pos, cmd.vel, cmd.quat = pos, vel, quat
        tau = self.law.torques(world.data, cmd, world.contacts.force_on_tool, world.in_contact, self.dt)
        self.done = world.time >= self.t[-1] + 1.0
        return tau, 1


def loss_over_time(passes, radius_m: float):
    """``time → m``: length lost by a vegetable of ``radius_m`` through recorded ``passes``
    (:class:`~lfdpipe.sim.trace.PassEvent`), each pass's grams spread linearly over it."""
    from lfdpipe.sim.scene import DENSITY_VEGETABLE

    kg_per_m = DENSITY_VEGETABLE * math.pi * radius_m ** 2
    spans = [(p.t_start, p.t_end, p.grated_g / 1e3 / kg_per_m) for p in passes]

    def lost(time: float) -> float:
        return sum(dl * min(max((time - a) / max(b - a, 1e-9), 0.0), 1.0) for a, b, dl in spans)

    return lost
