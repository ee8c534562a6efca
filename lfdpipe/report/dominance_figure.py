"""Arm dominance over time, in the style of Pais & Billard (HRI 2014) Fig. 2.

:func:`plot_dominance`: per variable (position, force), a panel with every arm's score (the
3-vector criterion on the arms' shared scale, :mod:`lfdpipe.dominance`) over the aligned clock
and the score floor, and below it the dominance band: the dominant arm's colour, white where
no arm dominates; optional state boundaries (aligned samples) and each state's roles as text.
Agg backend, as :mod:`lfdpipe.report.figures`; :func:`lfdpipe.report.figures.save_figure` writes it.
"""

from __future__ import annotations

from typing import Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402

from lfdpipe.records import NO_ARM, Dominance, StateRoles  # noqa: E402

ARM_COLOURS = ("tab:blue", "tab:red", "tab:green", "tab:purple")
ROLE_LETTERS = {"active": "A", "passive": "P", "independent": "–"}


def plot_dominance(dom: Dominance, roles: Sequence[StateRoles] | None = None) -> Figure:
    """Per variable: both arms' scores over time, the floor, and the dominance band.

    ``roles`` (from :func:`lfdpipe.dominance.state_roles`) adds the state boundaries and, per
    state, each arm's role in that variable (A active, P passive, – independent).
    """
    t = dom.t
    dt = float(t[1] - t[0]) if t.size > 1 else 1.0
    V = len(dom.variables)
    fig, axes = plt.subplots(2 * V, 1, figsize=(12, 2.9 * V), sharex=True, squeeze=False,
                             gridspec_kw={"height_ratios": [3, 0.6] * V})
    axes = axes[:, 0]
    floor = float(dom.options.get("min_score", 0.0))
    colours = {a: ARM_COLOURS[i % len(ARM_COLOURS)] for i, a in enumerate(dom.arms)}
    for v, var in enumerate(dom.variables):
        ax, band = axes[2 * v], axes[2 * v + 1]
        for i, arm in enumerate(dom.arms):
            ax.plot(t, dom.score[i, v], color=colours[arm], lw=1.2, label=arm)
        ax.axhline(floor, color="grey", lw=0.6, ls=":")
        ax.set_ylabel(f"{var}\nscore")
        ax.set_ylim(-1.05, 1.05)
        labels = dom.dominant[v]
        starts = np.flatnonzero(np.concatenate([[True], labels[1:] != labels[:-1]])) if labels.size else []
        ends = np.append(starts[1:], labels.size)
        for s, e in zip(starts, ends):
            if labels[s] != NO_ARM:
                band.axvspan(t[s], t[e - 1] + dt, color=colours[dom.arms[labels[s]]], alpha=0.8, lw=0)
        band.set_yticks([])
        band.set_ylabel("dominant", rotation=0, ha="right", va="center", fontsize=8)
        for r in roles or ():
            for a in (ax, band):
                a.axvline(t[r.start_index], color="k", lw=0.8, ls="--")
            text = " ".join(f"{arm}: {ROLE_LETTERS[r.roles[arm][var]]}" for arm in dom.arms)
            ax.text(t[r.start_index] + 0.5 * (r.end_index - r.start_index) * dt, 0.93, text, ha="center",
                    va="top", fontsize=8)
        if v == 0:
            ax.set_title("arm dominance: each arm's score (3-vector criterion, shared scale) and the dominant arm")
            ax.legend(loc="lower right", fontsize=8, ncol=len(dom.arms))
    band.legend(handles=[Patch(color=colours[a], label=f"{a} dominates") for a in dom.arms]
                + [Patch(facecolor="white", edgecolor="grey", label="none")],
                loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=7)
    axes[-1].set_xlabel("aligned time [s]")
    fig.tight_layout()
    return fig
