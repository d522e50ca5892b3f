"""Curves: training curves from progress.csv and the value-estimation error per time step.

- `plot_curves` (`load_curves`): drive training runs, one panel per scenario, one line per
  method (mean over seeds, shaded ± std), x = agent-steps (thesis figure 6.2).
- `nav_curves`: nav training runs, one panel per success setup, x = training episodes or
  frames.
- `training_figures`: both for the training runs `reports.runs.find_runs` found.
- `value_error_figure`: value_error.csv files (`oih nav value-error`), thesis figure 4.3.
- `plot_bands`: the panels of mean ± std bands the training curves are drawn with: solid
  with its band where every seed has a value, dotted where only some have (before a late
  seed's first value or after an early seed's last; `seed_band`).

A drive line is one method under one set of training settings
(`reports.runs.training_settings`, without the budget: a longer run is the same curve,
longer): where runs of a method differ in one, its lines are labelled with it ("ippo
(batch 2048)"), so that runs of another protocol are never averaged into one curve as
seeds.

Runs of one group are put on a common grid of steps (each run's rows are interpolated
onto the grid points its range covers), so seeds with different update sizes still
average. Rows whose metric is NaN (no episode ended in that update) are dropped first.
"""

from __future__ import annotations

import warnings
from collections.abc import Iterable
from pathlib import Path

import numpy as np
import pandas as pd

from reports.records import RunDirError
from reports.runs import (
    FoundRuns,
    read_progress,
    settings_text,
    training_settings,
    varying_settings,
)


def _curve_settings(cfg: dict) -> dict[str, str]:
    shared, method = training_settings(cfg)
    return {k: v for k, v in {**shared, **method}.items() if k != "steps"}


def load_curves(run_dirs: Iterable[str | Path], metric: str = "episode_return"
                ) -> pd.DataFrame:
    """Tidy frame: scenario, method, seed, steps, value (one row per progress row); the
    method is suffixed with the training settings its runs differ in."""
    frames, keys = [], []
    for path in run_dirs:
        run, prog = read_progress(path, "drive", ("steps", metric))
        cfg = run.config
        frame = pd.DataFrame({"steps": prog["steps"], "value": prog[metric]}).dropna()
        frame["scenario"] = cfg.get("scenario")
        frame["seed"] = run.meta.get("seed")
        frames.append(frame)
        keys.append((cfg.get("scenario"), cfg.get("method"), _curve_settings(cfg)))
    if not frames:
        raise RunDirError("no run directories given")
    for frame, (scenario, method, own) in zip(frames, keys, strict=True):
        peers = [s for sc, m, s in keys if (sc, m) == (scenario, method)]
        said = settings_text(own, varying_settings(peers))
        frame["method"] = f"{method} ({said})" if said else method
    return pd.concat(frames, ignore_index=True)


def plot_curves(run_dirs: Iterable[str | Path], out: str | Path,
                metric: str = "episode_return", smooth: int = 3, points: int = 60) -> Path:
    """Write the figure; ``smooth`` is a centred rolling mean over updates per run."""
    data = load_curves(run_dirs, metric).rename(columns={"scenario": "panel", "steps": "x"})
    return plot_bands(data, out, "agent-steps", metric.replace("_", " "), smooth, points)


def seed_band(curves: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean and std over seeds (rows of `curves`, NaN where a seed has no value) per grid
    point, and where every seed has one. Where only some do, mean and std are those
    seeds'; NaN where none does."""
    with warnings.catch_warnings():  # a point no seed reaches is NaN, said or not
        warnings.simplefilter("ignore", RuntimeWarning)
        mean, std = np.nanmean(curves, axis=0), np.nanstd(curves, axis=0)
    return mean, std, ~np.isnan(curves).any(axis=0)


def plot_bands(data: pd.DataFrame, out: str | Path, xlabel: str, ylabel: str,
               smooth: int = 3, points: int = 60) -> Path:
    """Panels of mean ± std bands over seeds: ``data`` has panel, method, seed, x, value."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker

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
            mean, std, every = seed_band(np.vstack(curves))
            label = f"{method} ({len(curves)} seed{'s' if len(curves) > 1 else ''})"
            line, = ax.plot(grid, np.where(every, mean, np.nan), label=label)
            # where only some seeds have a value (one has not begun or has ended): their
            # mean, dotted, without a band (the mean of fewer seeds jumps where one drops out)
            some = ~every & ~np.isnan(mean)
            if some.any():
                near = np.convolve(some.astype(int), [1, 1, 1], "same") > 0
                edge = some | (near & every)  # joined to the solid part
                ax.plot(grid, np.where(edge, mean, np.nan), ":", color=line.get_color())
            ax.fill_between(grid, mean - std, mean + std, where=every, color=line.get_color(),
                            alpha=0.2)
        ax.set_title(str(panel))
        ax.set_xlabel(xlabel)
        # 200k, 1.5M: frames and agent-steps run to millions, whose plain ticks collide
        ax.xaxis.set_major_formatter(matplotlib.ticker.EngFormatter(sep=""))
        ax.set_ylabel(ylabel)
        ax.legend(fontsize=8)
    out = Path(out)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


NAV_X = {"episodes": "training episodes", "frames": "training frames"}
"""What a nav curve's x axis can count, and its label."""


def nav_curves(run_dirs: Iterable[str | Path], out: str | Path, metric: str = "sr",
               x: str = "episodes") -> Path:
    """Training success rate (or another progress.csv column, e.g. val_sr) against
    training episodes or frames (`NAV_X`: methods that differ in speed per episode are
    compared at equal frames); one panel per success setup, mean ± std over seeds per
    method."""
    if x not in NAV_X:
        raise ValueError(f"unknown x axis {x!r}; valid choices: {', '.join(NAV_X)}")
    frames = []
    for path in run_dirs:
        run, prog = read_progress(path, "nav", (x, metric))
        frame = pd.DataFrame({"x": prog[x], "value": prog[metric]}).dropna()
        cfg = run.config
        setup = cfg.get("setup", (cfg.get("env") or {}).get("setup", "-"))
        frame["panel"] = f"nav, setup {setup}"
        frame["method"] = cfg.get("method")
        frame["seed"] = run.meta.get("seed")
        frames.append(frame)
    if not frames:
        raise RunDirError("no nav training runs given")
    label = {"sr": "success rate (%)", "spl": "SPL (%)", "val_sr": "val success rate (%)",
             "val_spl": "val SPL (%)"}.get(metric, metric)
    return plot_bands(pd.concat(frames, ignore_index=True), out, NAV_X[x], label)


def training_figures(found: FoundRuns, out: Path, metric: str | None = None,
                     nav_x: str = "episodes") -> dict[str, Path]:
    """World -> the training-curve figure of its training runs: drive into `out`, nav into
    `out` too when there are no drive runs, else beside it with a -nav suffix. `metric`:
    the progress.csv column (default: drive episode_return, nav sr); `nav_x`: the nav
    curves' x axis (`NAV_X`; drive's is agent-steps)."""
    written: dict[str, Path] = {}
    if found.train["drive"]:
        written["drive"] = plot_curves(found.train["drive"], out, metric or "episode_return")
    if found.train["nav"]:
        nav_out = out if not written else out.with_name(f"{out.stem}-nav{out.suffix}")
        written["nav"] = nav_curves(found.train["nav"], nav_out, metric or "sr", nav_x)
    if not written:
        raise RunDirError("no training runs found")
    return written


def value_error_figure(csv_files: Iterable[str | Path], out: str | Path) -> Path:
    """Figure 4.3: mean L2 value error per time step, one line per method; the band is the
    mean over seeds of each file's per-step std (the spread over trajectories)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    frames = []
    for f in csv_files:
        df = pd.read_csv(f)
        missing = {"step", "mean_error", "std_error", "method"} - set(df.columns)
        if missing:
            raise RunDirError(f"{f} lacks column(s) {', '.join(sorted(missing))}")
        frames.append(df)
    if not frames:
        raise RunDirError("no value_error.csv files given")
    data = pd.concat(frames, ignore_index=True)
    fig, ax = plt.subplots(figsize=(5.5, 3.6), constrained_layout=True)
    for method, group in data.groupby("method", sort=False):
        per_step = group.groupby("step").agg(mean=("mean_error", "mean"),
                                             std=("std_error", "mean"))
        line, = ax.plot(per_step.index, per_step["mean"], label=str(method))
        ax.fill_between(per_step.index, per_step["mean"] - per_step["std"],
                        per_step["mean"] + per_step["std"], color=line.get_color(), alpha=0.2)
    ax.set_xlabel("time step")
    ax.set_ylabel("|V(s_t) - return| (L2)")
    ax.set_title("value-estimation error on the test split")
    ax.legend(fontsize=8)
    out = Path(out)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
