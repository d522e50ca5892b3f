"""Driving tables: runs grouped by (scenario, method, emotion), mean ± std over runs.

Each run directory gives one value per metric (`reports.metrics.run_metrics`: the mean
over its env episodes). A group's cell is the mean over its runs ± their sample standard
deviation (ddof=1). With a single run the standard deviation is undefined, so the cell
shows the mean alone and the "Runs" column says 1.
"""

from __future__ import annotations

import io
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from reports.metrics import METRICS, MetricsError, check_episodes, run_metrics
from reports.records import RunDir, RunDirError

DEFAULT_GROUP_BY = ("scenario", "method", "emotion")

# Metric key -> (column header, decimals)
COLUMNS: dict[str, tuple[str, int]] = {
    "episode_return": ("Episode Return", 2),
    "cv": ("CV", 2),
    "success_rate": ("Success Rate", 2),
    "safety": ("Safety", 2),
    "crash_rate": ("Crash Rate", 2),
    "off_route_rate": ("Off-route Rate", 2),
    "avg_velocity_kmh": ("Average Velocity (km/h)", 2),
    "efficiency": ("Efficiency", 3),
}
TABLE_NOTE = ("mean ± sample std (ddof=1) over runs; a value without ± comes from a "
              "single run (std undefined). Safety, Crash Rate, Off-route Rate and CV: lower "
              "is better.")


@dataclass
class DriveRun:
    """One drive run directory, read and checked."""

    run: RunDir
    episodes: pd.DataFrame

    @property
    def path(self) -> Path:
        return self.run.path

    @property
    def config(self) -> dict[str, Any]:
        return self.run.config

    @property
    def horizon(self) -> int:
        return int(self.config["horizon"])

    def key(self, name: str) -> str:
        """The run's value of a grouping key; ``method`` falls back to ``policy``."""
        cfg = self.config
        if name == "method":
            value = cfg.get("method", cfg.get("policy"))
        else:
            value = cfg.get(name)
        return "-" if value is None else str(value)

    def trajectories(self) -> pd.DataFrame:
        return self.run.read_table("trajectories.csv")


def load_drive_run(path: str | Path) -> DriveRun:
    """Open a drive run directory; `RunDirError` (a ValueError) with one line if unusable."""
    run = RunDir.open(path)
    world = run.meta.get("world")
    if world != "drive":
        raise RunDirError(f"{run.path} is a {world!r} run, not a drive run")
    cfg = run.config
    if not isinstance(cfg, dict):
        raise RunDirError(f"{run.path / 'run.json'} is corrupt: config is not a mapping")
    try:
        horizon = int(cfg["horizon"])
    except (KeyError, TypeError, ValueError):
        raise RunDirError(f"{run.path / 'run.json'} has no valid config.horizon") from None
    if horizon <= 0:
        raise RunDirError(f"{run.path / 'run.json'} has a non-positive horizon {horizon}")
    episodes = run.read_table("episodes.csv")
    if episodes.empty:
        raise RunDirError(f"{run.path} has no episodes yet (episodes.csv holds only a header)")
    try:
        check_episodes(episodes)
    except MetricsError as exc:
        raise RunDirError(f"{run.path / 'episodes.csv'}: {exc}") from None
    return DriveRun(run, episodes)


def _load_all(run_dirs: Iterable[str | Path | DriveRun]) -> list[DriveRun]:
    runs, seen = [], set()
    for item in run_dirs:
        run = item if isinstance(item, DriveRun) else load_drive_run(item)
        where = run.path.resolve()
        if where in seen:
            raise RunDirError(f"{run.path} is given twice")
        seen.add(where)
        runs.append(run)
    if not runs:
        raise RunDirError("no run directories given")
    return runs


def _key_label(name: str, runs: Sequence[DriveRun]) -> str:
    if name == "method":
        has_method = [("method" in r.config) for r in runs]
        if all(has_method):
            return "Method"
        if not any(has_method):
            return "Policy"
        return "Method / Policy"
    return name.replace("_", " ").capitalize()


def drive_runs_frame(run_dirs: Iterable[str | Path | DriveRun],
                     group_by: Sequence[str] | None = None) -> pd.DataFrame:
    """One row per run: ``path``, ``status``, the group keys, ``episodes`` and each metric."""
    keys = tuple(group_by or DEFAULT_GROUP_BY)
    rows = []
    for run in _load_all(run_dirs):
        row: dict[str, Any] = {"path": str(run.path), "status": run.run.status}
        row.update({k: run.key(k) for k in keys})
        row.update(run_metrics(run.episodes, run.horizon))
        rows.append(row)
    return pd.DataFrame(rows)


def drive_summary(run_dirs: Iterable[str | Path | DriveRun],
                  group_by: Sequence[str] | None = None) -> pd.DataFrame:
    """Numeric table: index = group keys, columns ``<metric>_mean``, ``<metric>_std``, ``runs``.

    ``_std`` is the sample std over the group's runs (ddof=1), NaN for a single run.
    Groups keep the order in which their first run was given.
    """
    keys = list(group_by or DEFAULT_GROUP_BY)
    runs = _load_all(run_dirs)
    per_run = drive_runs_frame(runs, keys)
    grouped = per_run.groupby(keys, sort=False, dropna=False)
    out = pd.DataFrame(index=grouped.size().index)
    for name in METRICS:
        out[f"{name}_mean"] = grouped[name].mean()
        out[f"{name}_std"] = grouped[name].std(ddof=1)
    out["runs"] = grouped.size()
    out.attrs["key_labels"] = [_key_label(k, runs) for k in keys]
    return out


def _cell(mean: float, std: float, decimals: int) -> str:
    if mean is None or math.isnan(mean):
        return "n/a"
    if std is None or math.isnan(std):
        return f"{mean:.{decimals}f}"
    return f"{mean:.{decimals}f} ± {std:.{decimals}f}"


def format_summary(summary: pd.DataFrame) -> pd.DataFrame:
    """The display table of a `drive_summary` frame: "mean ± std" strings, plus "Runs"."""
    labels = summary.attrs.get("key_labels") or list(summary.index.names)
    table = summary.index.to_frame(index=False)
    table.columns = labels
    for name in METRICS:
        header, decimals = COLUMNS[name]
        table[header] = [_cell(m, s, decimals) for m, s in
                         zip(summary[f"{name}_mean"], summary[f"{name}_std"], strict=True)]
    table["Runs"] = summary["runs"].to_numpy()
    return table


def drive_table(run_dirs: Iterable[str | Path | DriveRun],
                group_by: Sequence[str] | None = None) -> pd.DataFrame:
    """The thesis-style table: one row per group, "mean ± std" cells over runs."""
    return format_summary(drive_summary(run_dirs, group_by))


def to_markdown(table: pd.DataFrame, note: str | None = TABLE_NOTE) -> str:
    """A display table as GitHub Markdown, with an explanatory note below it."""
    text = table.to_markdown(index=False, disable_numparse=True)
    return f"{text}\n\n{note}\n" if note else f"{text}\n"


def summary_to_csv(summary: pd.DataFrame) -> str:
    """A `drive_summary` frame as CSV with numbers (not strings): ``<Header> mean/std``."""
    labels = summary.attrs.get("key_labels") or list(summary.index.names)
    frame = summary.index.to_frame(index=False)
    frame.columns = labels
    for name in METRICS:
        header, _ = COLUMNS[name]
        frame[f"{header} mean"] = summary[f"{name}_mean"].to_numpy()
        frame[f"{header} std"] = summary[f"{name}_std"].to_numpy()
    frame["Runs"] = summary["runs"].to_numpy()
    buf = io.StringIO()
    frame.to_csv(buf, index=False)
    return buf.getvalue()
