"""``lfdpipe replay --record``: an ``amp`` run as a ROS 2 MCAP recording.

The run's trace (:meth:`lfdpipe.sim.world.GratingWorld.trace`) is recorded by
:func:`lfdpipe.sim.record.record_mcap` with the rig of the default demonstrations (the topics of
the pipeline's ``[ingest]``, :func:`lfdpipe.sim.demos.rig_for`), so ``lfdpipe ingest`` reads it
and ``lfdpipe simulate render --recording`` renders it like a teacher's. Beside the rig's topics
(``/lwr/*``, ``/optitrack/*``, ``/lfd/*``; ``/lfd/phase`` is the executor's phase: reach, grate,
trash) the file has the executor's own, at the trace rate (500 Hz, every law update) unless
marked, stamped on the simulation clock without latency:

=========================  ===================================  ========================================
topic                      type                                 content
=========================  ===================================  ========================================
``/replay/state``          ``std_msgs/msg/String``              JSON ``{"index", "name"}`` of the state
                                                                whose command is executed; one message at
                                                                the start and at each change (up to one
                                                                runtime tick after the report's
                                                                ``entered_s``, when the runner switched)
``/replay/leg``            ``std_msgs/msg/String``              JSON ``{"state", "leg", "cycle"}``; at the
                                                                start and at each change
``/replay/desired_pose``   ``geometry_msgs/msg/PoseStamped``    the law's set-point of the flange (site
                                                                ``ee``), base frame
``/replay/desired_force``  ``geometry_msgs/msg/WrenchStamped``  the force the tool is to apply (the spec's
                                                                sign: the opposite of ``/lwr/ee_wrench``,
                                                                which is the environment's force on the
                                                                tool), base frame, N; torque 0; 0 off the
                                                                force axes and before the touch
``/replay/stiffness``      ``geometry_msgs/msg/Vector3Stamped`` the stiffness factor per axis of the
                                                                state's frame (``header.frame_id``), from
                                                                λ(x); 0 on force axes
``/replay/tracking``       ``std_msgs/msg/String``              JSON ``{"object", "start_s",
                                                                "duration_s"}`` per tracking hold, at its
                                                                start
=========================  ===================================  ========================================
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

__all__ = ["EXECUTOR_TOPICS", "ExecutorSampler", "record_run"]

EXECUTOR_TOPICS = {
    "state": "/replay/state",
    "leg": "/replay/leg",
    "desired_pose": "/replay/desired_pose",
    "desired_force": "/replay/desired_force",
    "stiffness": "/replay/stiffness",
    "tracking": "/replay/tracking",
}


def _dumps(obj) -> str:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"))


class ExecutorSampler:
    """The executor's set-points at the world's trace samples.

    Call it after every ``world.step(executor)``: on a step the world sampled into its trace it
    copies the executor's command (``executor.cmd``, ``executor.runtime_command``,
    ``executor.last``), so the executor topics share the trace's clock.
    """

    def __init__(self, world, executor):
        self.every = max(1, round(1.0 / (world.trace_hz * world.dt)))
        self.frames = [st.frame for st in executor.spec.states]
        self.names = [st.name for st in executor.spec.states]
        self.dt = world.dt
        self.k: list[int] = []
        self.rows: list[tuple] = []  # copies of (pos, quat, frame, force, stiffness, factor)
        self.where: list[tuple[int, int, int]] = []
        self._zero = np.zeros(3)

    def __call__(self, world, executor) -> None:
        k = world.step_count - 1
        if k % self.every:
            return
        cmd, rc = executor.cmd, executor.runtime_command
        last = executor.last
        self.k.append(k)
        self.rows.append((cmd.pos.copy(), cmd.quat.copy(), cmd.frame.copy(), cmd.force.copy(),
                          cmd.stiffness_factor.copy(), self._zero if rc is None else rc.stiffness_factor.copy()))
        self.where.append((last.get("state", 0), last.get("leg", 0), last.get("cycle", 0)))

    def streams(self, holds=()) -> list:
        """The executor topics as :class:`lfdpipe.sim.record.ExtraStream` objects (``holds``:
        :class:`lfdpipe.replay.tracking.Hold` of the run)."""
        from lfdpipe.rotations import wxyz_to_xyzw
        from lfdpipe.sim.record import ExtraStream

        t = np.asarray(self.k, dtype=float) * self.dt
        n = t.size
        cols = [np.asarray([r[j] for r in self.rows], dtype=float) for j in range(6)] if n else \
            [np.zeros((0, 3)), np.zeros((0, 4)), np.zeros((0, 3, 3)), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3))]
        pos, quat = cols[0].reshape(n, 3), wxyz_to_xyzw(cols[1].reshape(n, 4))
        force = np.einsum("nij,nj->ni", cols[2].reshape(n, 3, 3), cols[3].reshape(n, 3))  # base frame
        stiff = np.where(cols[4].reshape(n, 3) > 0, cols[5].reshape(n, 3), 0.0)  # 0 on force axes
        where = [(int(s), int(g), int(c)) for s, g, c in self.where]
        state_rows = [k for k in range(n) if k == 0 or where[k][0] != where[k - 1][0]]
        leg_rows = [k for k in range(n) if k == 0 or where[k] != where[k - 1]]
        names, frames = self.names, self.frames
        topics = EXECUTOR_TOPICS

        def state(w, j, stamp):
            s = where[state_rows[j]][0]
            w.write_string(topics["state"], stamp, _dumps({"index": s, "name": names[s] if s >= 0 else "done"}))

        def leg(w, j, stamp):
            s, g, c = where[leg_rows[j]]
            w.write_string(topics["leg"], stamp, _dumps({"state": s, "leg": g, "cycle": c}))

        def pose(w, k, stamp):
            w.write_pose(topics["desired_pose"], stamp, pos[k], quat[k], "base")

        def wrench(w, k, stamp):
            w.write_wrench(topics["desired_force"], stamp, force[k], (0.0, 0.0, 0.0), "base")

        def stiffness(w, k, stamp):
            s = where[k][0]
            w.write_vector3(topics["stiffness"], stamp, stiff[k], frames[s] if s >= 0 else "base")

        holds = list(holds)

        def hold(w, j, stamp):
            h = holds[j]
            end = h.end_s if h.end_s is not None else (float(t[-1]) if n else h.start_s)
            w.write_string(topics["tracking"], stamp, _dumps({"object": h.object, "start_s": round(h.start_s, 3),
                                                              "duration_s": round(end - h.start_s, 3)}))

        return [ExtraStream(t[state_rows], state), ExtraStream(t[leg_rows], leg), ExtraStream(t, pose),
                ExtraStream(t, wrench), ExtraStream(t, stiffness),
                ExtraStream(np.array([h.start_s for h in holds], dtype=float), hold)]


def record_run(path: str | Path, world, sampler: ExecutorSampler, rig, seed: int, holds=(),
               info: dict | None = None) -> Path:
    """Write the run of ``world`` (and ``sampler``'s executor topics) to ``path`` atomically.

    ``rig`` is the :class:`lfdpipe.sim.record.RigConfig` (``None``: its defaults, the default
    demonstrations' topics); ``seed`` seeds the recorder's own draws (jitter, latency, sensor
    noise, mocap dropouts); ``info`` goes into ``/lfd/scenario`` beside the scene.
    """
    from lfdpipe.sim.demos import EPOCH_NS
    from lfdpipe.sim.record import RigConfig, record_mcap

    trace = world.trace(scenario_info={"replay": info or {}})
    return record_mcap(path, trace, np.random.default_rng([int(seed), 1]), rig=rig or RigConfig(),
                       epoch_ns=EPOCH_NS, extra=sampler.streams(holds))
