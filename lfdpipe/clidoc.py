"""The CLI reference (``docs/cli.md``), generated from the commands' own ``--help``.

Regenerate with ``python -m lfdpipe.clidoc > docs/cli.md``; ``tests/test_clidoc.py`` fails when
the file and the commands disagree.
"""

from __future__ import annotations

import typer.main


def _walk(cmd, path: list[str]):
    """Every command below ``cmd`` (typer's command tree; groups have ``commands``), sorted."""
    yield path, cmd
    for name in sorted(getattr(cmd, "commands", {}) or {}):
        yield from _walk(cmd.commands[name], [*path, name])


def render_cli_reference() -> str:
    """Markdown: every command's ``--help``, at a fixed width of 100 columns."""
    from typer.testing import CliRunner

    from lfdpipe.cli import app

    root = typer.main.get_command(app)
    runner = CliRunner()
    parts = ["# CLI reference", "",
             "Generated from `--help` by `python -m lfdpipe.clidoc > docs/cli.md`; a test keeps it current.", ""]
    for path, _cmd in _walk(root, []):
        result = runner.invoke(app, [*path, "--help"], env={"COLUMNS": "100", "TERM": "dumb"}, color=False,
                               prog_name="lfdpipe")
        title = " ".join(["lfdpipe", *path])
        parts += [f"## `{title}`", "", "```", result.output.rstrip(), "```", ""]
    return "\n".join(parts)


if __name__ == "__main__":  # pragma: no cover
    print(render_cli_reference(), end="")
