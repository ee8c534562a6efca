"""The two-arm stirring world (Pais & Billard, HRI'14): one arm stirs a bowl the other holds.

Modules
-------
layout
    :class:`~lfdpipe.sim.stirring.layout.StirringScenario`: role assignment, bowl pose, grasp, start.
scene
    The MuJoCo model (two LWR 4+ arms attached with ``MjSpec``, bowl, spoon, gripper, grasp weld).
process
    The process model: wall coverage, rounds, bowl motion, peak forces (:class:`StirringMetrics`).
world
    The stepping loop and the per-arm traces.
teacher, variability
    The bimanual demonstrator and the seeded draw of setups.
recording, demos
    The MCAP topic contract, :func:`record_stirring_mcap`, :func:`read_stirring_ground_truth`, and
    :func:`simulate_stirring_demos`.
"""
