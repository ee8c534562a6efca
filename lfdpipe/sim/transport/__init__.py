"""The joint-transport world (Agravante et al., ICRA 2014): a table carried by two carriers, a ball on it.

:mod:`~lfdpipe.sim.transport.scene` (table, ball), :mod:`~lfdpipe.sim.transport.carriers` (robot and human
carriers, one interface), :mod:`~lfdpipe.sim.transport.world` (:class:`TransportWorld`, camera, coupling,
:class:`TransportTrace`), :mod:`~lfdpipe.sim.transport.recording` (MCAP). See ``docs/joint-transport.md``.
"""

from lfdpipe.sim.transport.carriers import (BallGoal, CameraSample, Carrier, CarrierObservation, Gait, HoldReference,
                                            HumanCarrier, Intention, IntentionPhase, RobotCarrier, draw_intention)
from lfdpipe.sim.transport.scene import BallSpec, TableSpec
from lfdpipe.sim.transport.world import (BallPush, CameraSpec, CouplingSpec, TransportTrace, TransportWorld,
                                         WorldConfig)

__all__ = ["BallGoal", "BallPush", "BallSpec", "CameraSample", "CameraSpec", "Carrier", "CarrierObservation",
           "CouplingSpec", "Gait", "HoldReference", "HumanCarrier", "Intention", "IntentionPhase", "RobotCarrier",
           "TableSpec", "TransportTrace", "TransportWorld", "WorldConfig", "draw_intention"]
