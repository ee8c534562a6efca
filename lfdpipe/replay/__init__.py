"""Replay: an FSM spec (or a recorded demonstration) executed on the simulated arm.

- :mod:`lfdpipe.replay.executor`: the learned skill through Alg. 3 and the hybrid impedance law
  (the ``amp`` mode), with contact establishment on force axes and the safety stops.
- :mod:`lfdpipe.replay.run`: one run and its report; the ``replay`` stage over drawn setups or
  scenario files.
- :mod:`lfdpipe.replay.scenario`: replay scenario files (TOML): world, noise seed, tracking dropouts.
- :mod:`lfdpipe.replay.tracking`: object tracking with dropouts (held poses, recorded holds).
- :mod:`lfdpipe.replay.recording`: ``--record``, a run as MCAP with the executor's own topics.
- :mod:`lfdpipe.replay.baselines`: the ``pos`` and ``imp`` trajectory replays.
"""
