"""Replay: an FSM spec (or a recorded demonstration) executed on the simulated arm.

- :mod:`lfdpipe.replay.executor`: the learned skill through Alg. 3 and the hybrid impedance law
  (the ``amp`` mode), with contact establishment on force axes and the safety stops.
"""
