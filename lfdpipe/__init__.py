"""lfdpipe: kinesthetic demonstrations to a finite-state-machine skill spec.

Implements Pais, Umezawa, Nakamura & Billard, "Task Parametrization Using
Continuous Constraints Extracted from Human Demonstrations" as a chain of
command-line stages: ``ingest``, ``align``, ``criteria``, ``segment`` and ``fit``, which
writes the FSM spec that ``fsm validate`` and ``fsm show`` check and display. ``frames``,
``figures`` and ``evaluate`` inspect the intermediate results; ``simulate`` (the MuJoCo
grating world) and ``synthetic`` (kinematic) make demonstrations. See ``docs/cli.md``.
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("lfdpipe")
except PackageNotFoundError:  # running from a source tree without install
    __version__ = "0.0.0+unknown"

__all__ = ["__version__"]
