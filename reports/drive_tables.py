"""Driving tables: runs grouped by (scenario, method, emotion), mean ± std over runs.

- `drive_summary` (numbers), `format_summary` (display strings; `drive_table`: both),
  `to_markdown`, `summary_to_csv`: the table of `oih report drive`.
- `drive_runs_frame`: one row of metrics per run.
- `drive_result_table`, `DRIVE_METRICS`: the drive table of `oih report table` (a
  `reports.result_table.ResultTable`, with bold best and thesis columns).

Each run directory gives one value per metric (`reports.metrics.run_metrics`: the mean
over its env episodes). A group's cell is the mean over its runs ± their sample standard
deviation (ddof=1). With a single run the standard deviation is undefined, so the cell
shows the mean alone and the "Runs" column says 1.
"""

from __future__ import annotations

import io
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import pandas as pd

from reports.metrics import METRICS, run_metrics
from reports.records import RunDirError
from reports.result_table import Metric, ResultTable, mean_std
from reports.runs import DriveRun, load_drive_run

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
LOWER_IS_BETTER = ("cv", "safety", "crash_rate", "off_route_rate")
DRIVE_METRICS = [Metric(k, *COLUMNS[k], k not in LOWER_IS_BETTER) for k in METRICS]
# The labels the method key can get (`_key_label`); every other key is context for "best".
METHOD_LABELS = ("Method", "Policy", "Method / Policy")
TABLE_NOTE = ("mean ± sample std (ddof=1) over runs; a value without ± comes from a "
              "single run (std undefined). Safety, Crash Rate, Off-route Rate and CV: lower "
              "is better.")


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
        row: dict[str, Any] = {"path": str(run.path), "status": run.status}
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


def _key_frame(summary: pd.DataFrame) -> pd.DataFrame:
    """The group keys of a `drive_summary` frame as columns headed by their labels."""
    frame = summary.index.to_frame(index=False)
    frame.columns = summary.attrs.get("key_labels") or list(summary.index.names)
    return frame


def format_summary(summary: pd.DataFrame) -> pd.DataFrame:
    """The display table of a `drive_summary` frame: "mean ± std" strings, plus "Runs"."""
    table = _key_frame(summary)
    for name in METRICS:
        header, decimals = COLUMNS[name]
        table[header] = [mean_std(m, s, decimals) for m, s in
                         zip(summary[f"{name}_mean"], summary[f"{name}_std"], strict=True)]
    table["Runs"] = summary["runs"].to_numpy()
    return table


def drive_table(run_dirs: Iterable[str | Path | DriveRun],
                group_by: Sequence[str] | None = None) -> pd.DataFrame:
    """`drive_summary` and `format_summary` in one call: the thesis-style table, one row per
    group, "mean ± std" cells over runs (what `oih report drive` prints, without the note)."""
    return format_summary(drive_summary(run_dirs, group_by))


def to_markdown(table: pd.DataFrame, note: str | None = TABLE_NOTE) -> str:
    """A display table as GitHub Markdown, with an explanatory note below it."""
    text = table.to_markdown(index=False, disable_numparse=True)
    return f"{text}\n\n{note}\n" if note else f"{text}\n"


def summary_to_csv(summary: pd.DataFrame) -> str:
    """A `drive_summary` frame as CSV with numbers (not strings): ``<Header> mean/std``."""
    frame = _key_frame(summary)
    for name in METRICS:
        header, _ = COLUMNS[name]
        frame[f"{header} mean"] = summary[f"{name}_mean"].to_numpy()
        frame[f"{header} std"] = summary[f"{name}_std"].to_numpy()
    frame["Runs"] = summary["runs"].to_numpy()
    buf = io.StringIO()
    frame.to_csv(buf, index=False)
    return buf.getvalue()


def drive_result_table(run_dirs: Iterable[str | Path | DriveRun]) -> ResultTable:
    """The drive table of `oih report table`: `drive_summary`'s groups and numbers."""
    summary = drive_summary(run_dirs)
    keys = _key_frame(summary)
    means = pd.DataFrame({m.header: summary[f"{m.key}_mean"].to_numpy() for m in DRIVE_METRICS})
    stds = pd.DataFrame({m.header: summary[f"{m.key}_std"].to_numpy() for m in DRIVE_METRICS})
    context = [c for c in keys.columns if c not in METHOD_LABELS]
    return ResultTable(keys, means, stds, summary["runs"].astype(int).tolist(), DRIVE_METRICS,
                       context, note=TABLE_NOTE)
