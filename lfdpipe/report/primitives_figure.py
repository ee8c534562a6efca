"""The figure of docs/primitives.md: one instance of each PMC, and the position path of an Exp 3 series.

``python -m lfdpipe.report.primitives_figure OUT.png [SEED]`` writes it (Agg backend, no display needed).
"""

from __future__ import annotations

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from lfdpipe.primitives import PMC_NAMES, generate_series, pmc_path  # noqa: E402
from lfdpipe.rotations import rotation_from_wxyz  # noqa: E402

PMC_COLOURS = dict(zip(PMC_NAMES, ("tab:purple", "tab:blue", "tab:green", "tab:orange", "tab:red")))


def plot_primitives(seed: int = 0) -> Figure:
    """Left: the five canonical PMCs (m, local frames, side by side; short ticks show the tool's z axis).
    Right: series 0 of Exp 3 with ``seed``, its position path coloured by PMC (m, base frame)."""
    fig = plt.figure(figsize=(10, 4.4))
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    for k, name in enumerate(PMC_NAMES):
        s = np.linspace(0, 1, 300)
        pos, rot = pmc_path(name, s)
        pos = pos + [0.0, 0.25 * k, 0.0]
        ax.plot(*pos.T, color=PMC_COLOURS[name], label=name.replace("_", " "))
        tool = rot.apply([0.0, 0.0, 0.03])[::20]
        for p, d in zip(pos[::20], tool):
            ax.plot(*np.column_stack([p, p + d]), color=PMC_COLOURS[name], lw=0.6, alpha=0.6)
    ax.set_title("the PMCs (local frames)")
    ax.legend(loc="upper left", fontsize=7)
    ax.set_box_aspect((1.2, 4, 1))
    ax.set_xticks([-0.1, 0.0, 0.1, 0.2])
    ax.set_yticks([])
    ax.tick_params(labelsize=6)

    series = generate_series(3, 1, seed)[0]
    ax = fig.add_subplot(1, 2, 2, projection="3d")
    for j, inst in enumerate(series.instances):
        sl = series.instance_slice(j)
        ax.plot(*series.pos[sl].T, color=PMC_COLOURS[inst.pmc], lw=1.2)
        ax.scatter(*series.pos[sl][0], color="k", s=6)
    z_axis = rotation_from_wxyz(series.quat[::25]).apply([0.0, 0.0, 0.03])
    for p, d in zip(series.pos[::25], z_axis):
        ax.plot(*np.column_stack([p, p + d]), color="0.5", lw=0.5)
    ax.set_title(f"Exp 3, seed {seed}: {' → '.join(i.pmc.split('_')[0] for i in series.instances)}", fontsize=8)
    ax.set_box_aspect(np.ptp(series.pos, axis=0))
    ax.tick_params(labelsize=6)
    fig.tight_layout()
    return fig


def main(argv: list[str]) -> None:
    from lfdpipe.report.figures import save_figure

    out = Path(argv[0]) if argv else Path("docs/figures/primitives.png")
    seed = int(argv[1]) if len(argv) > 1 else 0
    print(save_figure(plot_primitives(seed), out, dpi=90))


if __name__ == "__main__":  # pragma: no cover
    main(sys.argv[1:])
