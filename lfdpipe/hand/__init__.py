"""Learning object-level impedance from hand demonstrations (Li, Yin, Tahara & Billard, ICRA 2014).

Pure functions over arrays (no MuJoCo): :mod:`lfdpipe.hand.impedance` (the windowed, constrained least
squares of eq. 11–14 and the stiffness schedule of Fig. 12), :mod:`lfdpipe.hand.slip` (the fingertip
friction-cone slip test), :mod:`lfdpipe.hand.bulb` (the bulb-screwing skill: learning from demonstrations
and its versioned spec ``lfdpipe.bulb/1``). docs/object-impedance.md has the method and the choices.
"""
