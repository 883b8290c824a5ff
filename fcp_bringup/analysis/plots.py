"""The paper's figures from a WalkSeries (matplotlib, Agg backend, no display needed).

- :func:`plot_errors` -> errors.png: position error [m], orientation error [deg] and tilt [deg] vs u [m] for the
  segments 1, middle and S, three stacked panels (Fig. 10). Only samples where the segment is on f are drawn.
- :func:`plot_path` -> path.png: top view of the desired trajectory f, the CPs (dots) and the head and tail
  paths (Fig. 9).
"""
from typing import List, Optional

import numpy as np

from .geometry import body_errors
from .series import WalkSeries

DPI = 120


def _pyplot():
    """matplotlib.pyplot on the Agg backend (imported when a figure is drawn: the summary needs none)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def plotted_segments(S: int) -> List[int]:
    """Segments 1, middle and S (the paper used 1, 5, 10 for S = 10), without repeats."""
    if S <= 0:
        return []
    mid = max(1, (S + 1) // 2)
    return sorted({1, mid, S})


def plot_errors(series: WalkSeries, u_end: Optional[float], path: str, title: str = "") -> str:
    """Write errors.png (Fig. 10) to `path`; returns path. An empty figure with a note if there is no data."""
    plt = _pyplot()
    fig, axes = plt.subplots(3, 1, figsize=(7.5, 7.5), sharex=True)
    ok = u_end is not None and len(series.traj) >= 2 and len(series.body_t) > 0
    if ok:
        errs = body_errors(series, u_end)
        for s in plotted_segments(series.segments):
            e = errs[s]
            label = f"segment {s}" + (" (head)" if s == 1 else " (tail)" if s == series.segments else "")
            for ax, y in zip(axes, (e.position, e.orientation_deg, e.tilt_deg)):
                yy = np.where(e.on_f, y, np.nan)
                ax.plot(e.u, yy, lw=1.2, label=label)
        axes[0].legend(loc="upper right", fontsize=8)
        axes[2].set_xlim(0.0, u_end)
    else:
        axes[0].text(0.5, 0.5, "no ground truth / trajectory in this run", ha="center", va="center",
                     transform=axes[0].transAxes)
    axes[0].set_ylabel("position error [m]")
    axes[1].set_ylabel("orientation error [deg]")
    axes[2].set_ylabel("tilt [deg]")
    axes[2].set_xlabel("u [m]")
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.set_ylim(bottom=0.0)
    if title:
        axes[0].set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def plot_path(series: WalkSeries, u_end: Optional[float], path: str, title: str = "") -> str:
    """Write path.png (Fig. 9, top view) to `path`; returns path."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7.5, 6.0))
    if len(series.traj):
        ax.plot(series.traj[:, 0], series.traj[:, 1], "-", color="0.4", lw=1.5, label="desired trajectory f")
    if len(series.cp_pos):
        ax.plot(series.cp_pos[:, 0], series.cp_pos[:, 1], "o", ms=3.5, color="tab:orange",
                label="contact points")
    if len(series.body_t) and series.segments:
        ax.plot(series.body_pos[:, 0, 0], series.body_pos[:, 0, 1], "-", lw=1.2, color="tab:blue",
                label="head (segment 1)")
        S = series.segments
        ax.plot(series.body_pos[:, S - 1, 0], series.body_pos[:, S - 1, 1], "--", lw=1.2, color="tab:red",
                label=f"tail (segment {S})")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="best", fontsize=8)
    else:
        ax.text(0.5, 0.5, "no plan / ground truth in this run", ha="center", va="center", transform=ax.transAxes)
    if title:
        ax.set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path
