"""Human–robot joint transport (Agravante et al., ICRA 2014; reference chapter 4): spec, controllers, evaluation.

:mod:`lfdpipe.transport.spec` is the FSM spec (``lfdpipe.transport/1``) a learner writes and the robot
carrier executes; the world is :mod:`lfdpipe.sim.transport`. See ``docs/joint-transport.md``.
"""
