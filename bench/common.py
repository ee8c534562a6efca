"""Shared helpers for the benchmarks: timing, machine description, Markdown output."""

from __future__ import annotations

import os
import platform
import statistics
import time
from datetime import datetime, timezone
from importlib.metadata import version
from pathlib import Path
from typing import Callable


def best_of(fn: Callable[[], object], repeat: int = 3) -> tuple[float, float]:
    """(min, median) wall-clock seconds of ``repeat`` calls of ``fn``."""
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times), statistics.median(times)


def busy_cpu_s() -> float:
    """Busy CPU seconds of the whole machine since boot (/proc/stat), all cores summed."""
    fields = Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:]
    user, nice, system, _idle, _iowait, irq, softirq, steal = (int(x) for x in fields[:8])
    return (user + nice + system + irq + softirq + steal) / os.sysconf("SC_CLK_TCK")


def load_average() -> tuple[float, float, float]:
    """The 1, 5 and 15 min load averages (/proc/loadavg)."""
    one, five, fifteen = Path("/proc/loadavg").read_text().split()[:3]
    return float(one), float(five), float(fifteen)


def machine(packages: list[str]) -> str:
    """A Markdown line describing where the numbers were measured."""
    libs = ", ".join(f"{p} {version(p)}" for p in packages)
    return (f"Measured {datetime.now(timezone.utc):%Y-%m-%d %H:%M} UTC on {platform.machine()}, "
            f"{os.cpu_count()} cores, Python {platform.python_version()}; {libs}.")


def table(header: list[str], rows: list[list[object]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def write_report(path: str | Path, text: str) -> None:
    from lfdpipe.io import atomic_write_bytes

    atomic_write_bytes(path, text.encode("utf-8"))
    print(f"wrote {path}")


def write_pipeline_file(folder: Path, name: str, body: str, raw: Path | None = None) -> Path:
    """``folder/<name>.toml``: a [pipeline] table with every folder under ``folder``, then ``body``.

    ``raw`` defaults to ``folder / "raw"``.
    """
    raw = folder / "raw" if raw is None else raw
    text = (f'[pipeline]\nname = "{name}"\nraw = "{raw}"\nwork = "{folder / "work"}"\n'
            f'processed = "{folder / "processed"}"\nreports = "{folder / "reports"}"\n\n') + body
    path = folder / f"{name}.toml"
    path.write_text(text)
    return path
