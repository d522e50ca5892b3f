"""Training curves from drive training runs' progress.csv: one panel per scenario, one
line per method (mean over seeds, shaded ± std), x = agent-steps.

Runs of one group are put on a common grid of steps (each run's rows are interpolated
onto the grid points its range covers), so seeds with different update sizes still
average. Rows whose metric is NaN (no episode ended in that update) are dropped first.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

import numpy as np
import pandas as pd

from reports.records import RunDir, RunDirError


def load_curves(run_dirs: Iterable[str | Path], metric: str = "episode_return"
                ) -> pd.DataFrame:
    """Tidy frame: scenario, method, seed, steps, value (one row per progress row)."""
    frames = []
    for path in run_dirs:
        run = RunDir.open(path)
        if run.meta.get("command") != "drive train":
            raise RunDirError(f"{path} is not a drive training run")
        prog = run.read_table("progress.csv")
        if metric not in prog.columns:
            raise RunDirError(f"{path}/progress.csv has no column {metric!r}")
        cfg = run.config
        frame = pd.DataFrame({"steps": prog["steps"], "value": prog[metric]}).dropna()
        frame["scenario"] = cfg.get("scenario")
        frame["method"] = cfg.get("method")
        frame["seed"] = run.meta.get("seed")
        frames.append(frame)
    if not frames:
        raise RunDirError("no run directories given")
    return pd.concat(frames, ignore_index=True)


def plot_curves(run_dirs: Iterable[str | Path], out: str | Path,
                metric: str = "episode_return", smooth: int = 3, points: int = 60) -> Path:
    """Write the figure; ``smooth`` is a centred rolling mean over updates per run."""
    data = load_curves(run_dirs, metric).rename(columns={"scenario": "panel", "steps": "x"})
    return plot_bands(data, out, "agent-steps", metric.replace("_", " "), smooth, points)


def plot_bands(data: pd.DataFrame, out: str | Path, xlabel: str, ylabel: str,
               smooth: int = 3, points: int = 60) -> Path:
    """Panels of mean ± std bands over seeds: ``data`` has panel, method, seed, x, value."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = list(dict.fromkeys(data["panel"]))
    fig, axes = plt.subplots(1, len(panels), figsize=(4.2 * len(panels), 3.4),
                             squeeze=False, constrained_layout=True)
    for ax, panel in zip(axes[0], panels, strict=True):
        sub = data[data["panel"] == panel]
        for method, group in sub.groupby("method", sort=False):
            grid = np.linspace(group["x"].min(), group["x"].max(), points)
            curves = []
            for _seed, run in group.groupby("seed"):
                v = run["value"].rolling(smooth, center=True, min_periods=1).mean()
                y = np.interp(grid, run["x"], v, left=np.nan, right=np.nan)
                curves.append(y)
            arr = np.vstack(curves)
            mean = np.nanmean(arr, axis=0)
            std = np.nanstd(arr, axis=0) if len(curves) > 1 else np.zeros_like(mean)
            label = f"{method} ({len(curves)} seed{'s' if len(curves) > 1 else ''})"
            line, = ax.plot(grid, mean, label=label)
            ax.fill_between(grid, mean - std, mean + std, color=line.get_color(), alpha=0.2)
        ax.set_title(str(panel))
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        ax.legend(fontsize=8)
    out = Path(out)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
