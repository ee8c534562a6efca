"""The hand family of issue 16 (Li, Yin, Tahara & Billard): object-level impedance learned from demonstration.

The data layer shared by its tasks (docs/object-impedance.md, docs/data-contract.md):

records
    :class:`~lfdpipe.hand.records.HandDemo`, the typed demo of one hand recording, and its Parquet file.
ingest
    :func:`~lfdpipe.hand.ingest.ingest_hand_file`: a recording's sensor topics → a ``HandDemo``;
    :func:`~lfdpipe.hand.ingest.run_hand_ingest`, the ``hand ingest`` stage.
simulate
    :func:`~lfdpipe.hand.simulate.run_simulate_hand`, the ``simulate hand`` stage (by ``[hand] task``).

The recorder and the truth reader are in :mod:`lfdpipe.sim.hand.recording` (they need the simulator's types).
Tasks: :mod:`lfdpipe.hand.grasp` (robust grasping, eq. 9–10); the bulb (issue 16 b): :mod:`lfdpipe.hand.impedance`
(the windowed, constrained least squares of eq. 11–14 and Fig. 12's stiffness schedule, pure),
:mod:`lfdpipe.hand.slip` (the fingertip friction-cone slip test, pure), :mod:`lfdpipe.hand.bulb_features`
(a ``HandDemo`` → progress, virtual-frame turn, torque), :mod:`lfdpipe.hand.bulb` (learning and the spec
``lfdpipe.bulb/1``).
"""
