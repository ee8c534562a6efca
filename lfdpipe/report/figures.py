"""Figures of constraint extraction, in the spirit of Pais et al. Figs. 8–11.

- :func:`plot_aligned` (Fig. 8): aligned EE position and force in every frame,
  the across-trial mean and a ±1 standard deviation envelope, with the states.
- :func:`plot_criteria` (Fig. 9): normalised ``var_win``, ``var_trial`` and the
  criterion per frame, variable and axis.
- :func:`plot_decisions` (Figs. 10 and 11a): the voted frame and, per axis, the
  voted variable of interest over time, with the segmentation points.

Each returns a matplotlib ``Figure``; :func:`save_figure` writes it atomically.
The non-interactive Agg backend is used, so figures render on machines without
a display.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402

from lfdpipe.config import AXES  # noqa: E402
from lfdpipe.frames import demo_in_frames  # noqa: E402
from lfdpipe.records import Criteria, DemoSet, Segmentation  # noqa: E402

AXIS_COLOURS = {"x": "tab:red", "y": "tab:green", "z": "tab:blue"}
VARIABLE_COLOURS = {"position": "tab:blue", "force": "tab:orange", "torque": "tab:purple", "velocity": "tab:cyan"}


def _mark_states(ax, seg: Segmentation | None, t: np.ndarray) -> None:
    if seg is None:
        return
    for b in seg.boundaries:
        ax.axvline(t[b], color="k", lw=0.8, ls="--")


def plot_aligned(aligned: DemoSet, seg: Segmentation | None = None, tool: bool = False) -> Figure:
    """Fig. 8 from aligned demos (the frames computed here; see :func:`plot_frames`)."""
    return plot_frames([demo_in_frames(d, tool) for d in aligned], aligned.demos[0].t, aligned.has_force, seg)


def plot_frames(views: list, t: np.ndarray, has_force: bool, seg: Segmentation | None = None) -> Figure:
    """Fig. 8: aligned position and force per frame with the across-trial ±1 σ envelope.

    ``views``: per aligned demo, frame name → :class:`~lfdpipe.frames.FrameView` (``frames.parquet``);
    ``t`` (T,) s, the aligned clock. Position-only data (no force group) gets the position column alone.
    """
    frames = list(views[0])
    panels = (("position", "m"), ("force", "N")) if has_force else (("position", "m"),)
    fig, axes = plt.subplots(len(frames), len(panels), figsize=(6 * len(panels), 2.6 * len(frames)), sharex=True,
                             squeeze=False)
    for r, frame in enumerate(frames):
        for c, (var, unit) in enumerate(panels):
            ax = axes[r, c]
            data = np.stack([v[frame].variable(var) for v in views])  # (N, T, 3)
            for a, axis in enumerate(AXES):
                mean, std = data[:, :, a].mean(axis=0), data[:, :, a].std(axis=0)
                ax.plot(t, mean, color=AXIS_COLOURS[axis], lw=1.2, label=axis)
                ax.fill_between(t, mean - std, mean + std, color=AXIS_COLOURS[axis], alpha=0.2, lw=0)
            _mark_states(ax, seg, t)
            ax.set_ylabel(f"{var} in {frame} [{unit}]")
            if r == 0:
                ax.set_title(f"aligned {var} (mean ± 1 σ over {len(views)} demos)")
                ax.legend(loc="upper right", fontsize=8, ncol=3)
    for ax in axes[-1]:
        ax.set_xlabel("aligned time [s]")
    fig.tight_layout()
    return fig


def plot_criteria(crit: Criteria, seg: Segmentation | None = None) -> Figure:
    """Fig. 9: normalised windowed and across-trial variances and the criterion."""
    rows = [(f, v) for f in range(len(crit.frames)) for v in range(len(crit.variables))]
    fig, axes = plt.subplots(len(rows), 3, figsize=(14, 2.2 * len(rows)), sharex=True, sharey="col", squeeze=False)
    for r, (f, v) in enumerate(rows):
        for c, (name, title) in enumerate((("var_win_n", "Var_win (normalised)"),
                                           ("var_trial_n", "Var_trial (normalised)"),
                                           ("criterion", "C = Var_win − Var_trial"))):
            ax = axes[r, c]
            for a, axis in enumerate(AXES):
                ax.plot(crit.t, getattr(crit, name)[f, v, a], color=AXIS_COLOURS[axis], lw=1, label=axis)
            _mark_states(ax, seg, crit.t)
            if r == 0:
                ax.set_title(title)
            if c == 0:
                ax.set_ylabel(f"{crit.variables[v]}\nin {crit.frames[f]}")
        axes[r, 2].axhline(0, color="grey", lw=0.5)
    axes[0, 2].legend(loc="upper right", fontsize=8, ncol=3)
    for ax in axes[-1]:
        ax.set_xlabel("aligned time [s]")
    fig.tight_layout()
    return fig


def plot_decisions(crit: Criteria, seg: Segmentation) -> Figure:
    """Figs. 10–11a: voted frame and variable of interest per axis, and the states."""
    t = crit.t
    frame_colours = plt.get_cmap("tab10")
    fig, axes = plt.subplots(4, 1, figsize=(12, 5), sharex=True,
                             gridspec_kw={"height_ratios": [1, 1, 1, 1]})
    dt = t[1] - t[0]

    def band(ax, labels, colour_of):
        starts = np.flatnonzero(np.concatenate([[True], labels[1:] != labels[:-1]]))
        ends = np.append(starts[1:], labels.size)
        for s, e in zip(starts, ends):
            ax.axvspan(t[s], t[e - 1] + dt, color=colour_of(labels[s]), alpha=0.8, lw=0)
        ax.set_yticks([])

    band(axes[0], seg.frame_label, lambda k: frame_colours(k))
    axes[0].set_ylabel("frame", rotation=0, ha="right", va="center")
    axes[0].legend(handles=[Patch(color=frame_colours(k), label=f) for k, f in enumerate(crit.frames)],
                   loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=8)
    for a, axis in enumerate(AXES):
        band(axes[a + 1], seg.variable_label[a], lambda k: VARIABLE_COLOURS[crit.variables[k]])
        axes[a + 1].set_ylabel(f"{axis}", rotation=0, ha="right", va="center")
    axes[1].legend(handles=[Patch(color=VARIABLE_COLOURS[v], label=v) for v in crit.variables],
                   loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=8)
    for ax in axes:
        for b in seg.boundaries:
            ax.axvline(t[b], color="k", lw=1.5)
    for s in seg.states:
        vars_ = "".join(v[0].upper() for v in s.variables.values())
        axes[0].text((s.start + s.end) / 2, 0.5, f"ψ{s.index + 1}: {s.frame} {vars_}", ha="center", va="center",
                     transform=axes[0].get_xaxis_transform(), fontsize=9, color="white", weight="bold")
    axes[0].set_title("per-sample votes (frame; variable of interest per axis of that frame) and the states")
    axes[-1].set_xlabel("aligned time [s]")
    fig.tight_layout()
    return fig


def save_figure(fig: Figure, path: str | Path, dpi: int = 110) -> Path:
    """Write ``fig`` as PNG atomically and close it."""
    import io

    from lfdpipe.io import atomic_write_bytes

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    plt.close(fig)
    return atomic_write_bytes(path, buf.getvalue())


def run_figures(cfg) -> list[Path]:
    """The ``figures`` stage: frames.parquet, criteria.parquet and segments.json → ``<reports>/figures/``."""
    from lfdpipe.io import load_criteria, load_frames_table, load_segments

    table = load_frames_table(cfg.pipeline.frames_table)
    crit = load_criteria(cfg.pipeline.criteria_table)
    seg = load_segments(cfg.pipeline.segments)
    out = cfg.pipeline.figures
    return [save_figure(plot_frames(list(table.views.values()), table.t, table.has_force, seg),
                        out / "aligned_frames.png"),
            save_figure(plot_criteria(crit, seg), out / "criteria.png"),
            save_figure(plot_decisions(crit, seg), out / "decisions.png")]
