"""Sweep figures the other modules do not draw: nav training curves, value-estimation
error per time step (thesis figure 4.3) and nav top-down episode maps.

Drive training curves (figure 6.2) are `reports.curves.plot_curves`; drive
trajectory and crash maps (figure 2.2) are `reports.maps.plot_trajectories`.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

import pandas as pd

from reports.curves import plot_bands
from reports.records import RunDir, RunDirError


def nav_curves(run_dirs: Iterable[str | Path], out: str | Path, metric: str = "sr") -> Path:
    """Training success rate (or another progress.csv column) against episodes; one panel
    per success setup, mean ± std over seeds per method."""
    frames = []
    for path in run_dirs:
        run = RunDir.open(path)
        prog = run.read_table("progress.csv")
        if metric not in prog.columns or "episodes" not in prog.columns:
            raise RunDirError(f"{path}/progress.csv has no column {metric!r} or 'episodes'")
        frame = pd.DataFrame({"x": prog["episodes"], "value": prog[metric]}).dropna()
        cfg = run.config
        setup = cfg.get("setup", (cfg.get("env") or {}).get("setup", "-"))
        frame["panel"] = f"nav, setup {setup}"
        frame["method"] = cfg.get("method")
        frame["seed"] = run.meta.get("seed")
        frames.append(frame)
    if not frames:
        raise RunDirError("no nav training runs given")
    label = {"sr": "success rate (%)", "spl": "SPL (%)"}.get(metric, metric)
    return plot_bands(pd.concat(frames, ignore_index=True), out, "training episodes", label)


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


def nav_topdown(run_dir: str | Path, out: str | Path, scene_of, episodes: int = 4) -> Path:
    """Top-down maps of the first episodes of a nav run: the scene, the target instances
    (red outline), the start pose and, where the run recorded one (trajectories.csv with
    episode, x, y), the path; titled with target, outcome and L*. `scene_of(room, index)`
    gives the scene (navsim.generator.generate_scene; reports never import the worlds)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from reports.nav_tables import draw_topdown

    run = RunDir.open(run_dir)
    df = run.read_table("episodes.csv").head(episodes)
    traj = None
    if (run.path / "trajectories.csv").is_file():
        traj = run.read_table("trajectories.csv")
    fig, axes = plt.subplots(1, len(df), figsize=(4.2 * len(df), 4.4), squeeze=False,
                             constrained_layout=True)
    for ax, (_, row) in zip(axes[0], df.iterrows(), strict=True):
        scene = scene_of(str(row["room_type"]), int(row["scene"]))
        grid = scene.grid()
        path = None
        if traj is not None and {"episode", "x", "y"} <= set(traj.columns):
            sel = traj[traj["episode"] == row["episode"]]
            path = sel[["x", "y"]].to_numpy(float) if len(sel) else None
        pose = grid.pose(int(row["start_state"])) if "start_state" in row else None
        draw_topdown(ax, scene, targets=(str(row["target"]),), path=path, pose=pose,
                     labels=False)
        outcome = "success" if int(row["success"]) else "failure"
        ax.set_title(f"{scene.name}: {str(row['target']).replace('_', ' ')}\n{outcome}, "
                     f"{int(row['steps'])} steps, L* {row['shortest_path']}", fontsize=9)
    out = Path(out)
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return out


def first_per_group(paths: list[Path], key) -> list[Path]:
    """One run per group (the first given), e.g. one trajectory map per method."""
    seen, out = set(), []
    for p in paths:
        k = key(RunDir.open(p))
        if k not in seen:
            seen.add(k)
            out.append(p)
    return out

