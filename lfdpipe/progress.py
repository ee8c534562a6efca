"""How a stage reports progress: a small protocol the CLI implements with rich, silent by default.

A stage calls ``progress.start(description, total)`` once per phase of work, then
``progress.advance()`` per item done, and ``progress.message(line)`` for a line the user should
see while the work goes on (e.g. a rejected recording), so that lines do not interleave with a
progress bar. Library calls that pass nothing get :data:`SILENT`.
"""

from __future__ import annotations

from typing import Protocol


class Progress(Protocol):
    def start(self, description: str, total: int) -> None:
        """A phase of ``total`` items begins."""

    def advance(self, n: int = 1) -> None:
        """``n`` more items of the current phase are done."""

    def message(self, line: str) -> None:
        """Show ``line`` now (above the bar, if any)."""


class _Silent:
    def start(self, description: str, total: int) -> None:
        pass

    def advance(self, n: int = 1) -> None:
        pass

    def message(self, line: str) -> None:
        pass


SILENT: Progress = _Silent()
