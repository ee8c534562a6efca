"""Project exception hierarchy.

Every user-facing error names the file (or config key), the field and what was
expected, so that the CLI can print it as one line: ``Error: <file>: <message>``.
"""

from __future__ import annotations

from pathlib import Path


class LfdpipeError(Exception):
    """Base class of every error that is the user's input, not a bug.

    Parameters
    ----------
    source : str or Path or None
        The file (or config file) the problem is in; ``None`` when no file applies.
    message : str
        What was wrong and what was expected.
    """

    def __init__(self, source: str | Path | None, message: str):
        self.source = None if source is None else str(source)
        self.message = message
        super().__init__(self.__str__())

    def __str__(self) -> str:
        return f"{self.source}: {self.message}" if self.source else self.message


class ConfigError(LfdpipeError):
    """A pipeline file is missing, malformed, or has an unknown or invalid key."""


class InputError(LfdpipeError):
    """A recording or artifact cannot be read or does not satisfy its contract."""


class ClusterError(LfdpipeError):
    """A Dask scheduler cannot be reached at the address given, or the cluster dropped the work."""
