"""Nav tables: SPL, SR, SPL>5, SR>5 (percent, mean ± std over runs) and per-room SPL / SR.

- `nav_metrics`, `per_room`, `nav_group`: one run's numbers and the group it averages in.
- `nav_tables`, `nav_markdown`, `nav_csv`: the two tables of `oih report nav`.
- `nav_result_table`, `NAV_METRICS`: the nav table of `oih report table` (a
  `reports.result_table.ResultTable`, with bold best and thesis columns).
- `nav_runs_frame`: one row per evaluation run (its group, the bare method as
  ``method_name``, and metrics), the per-seed values the thesis' orderings are tested on
  (`reports.claims`).

A run's value is over its episodes; a group's cell is the mean over its runs ± their
sample std (ddof=1), a run whose value is undefined (no episode with L* >= 5) left out.
Runs share a group only when they also share the training and evaluation settings that
differ between the table's runs (`reports.nav_settings`: A3C after 15 minutes and after
600k frames are two rows, not six seeds of one).
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from pathlib import Path

import numpy as np
import pandas as pd

from reports.nav_settings import settings_columns
from reports.result_table import CI_NOTE, MISSING, Metric, ResultTable, mean_and_std, mean_std
from reports.runs import MOOT, NavRun, load_nav_run

ROOM_ORDER = ("bathroom", "bedroom", "kitchen", "living_room")  # the thesis' table 4.4 order
LONG = 5  # SR>5 and SPL>5 use episodes with L* >= LONG
NAV_METRIC_KEYS = ("SPL", "SR", "SPL>5", "SR>5")
NAV_METRICS = [Metric(k, k, 2, True) for k in NAV_METRIC_KEYS]
# A group's key columns (`nav_group`, then the training and evaluation settings that differ
# between the table's runs, `reports.nav_settings`) in the summary table; the per-room table
# has all but "rooms", and `oih report table` heads them capitalised. The two settings
# columns are shown only where some runs differ in them.
GROUP_COLUMNS = ("method", "split", "setup", "starts", "rooms", "training", "evaluation")
SETTINGS_COLUMNS = ("training", "evaluation")
ROOM_TABLE_KEYS = ["method", "split", "setup", "starts", "training", "evaluation"]
RESULT_KEYS = [c.capitalize() for c in GROUP_COLUMNS]
RESULT_CONTEXT = RESULT_KEYS[1:]  # rows sharing these compete for "best"
# The start rule of a run recorded before the rule was (every start was far then).
LEGACY_STARTS = "far"
DECIMALS = 2


def nav_metrics(df: pd.DataFrame) -> dict[str, float]:
    """SPL, SR, SPL>5, SR>5 (percent) of one run's episodes.csv rows."""
    long = df[df.shortest_path >= LONG]
    nan = float("nan")
    return {
        "SPL": 100 * df.spl.mean(),
        "SR": 100 * df.success.mean(),
        "SPL>5": 100 * long.spl.mean() if len(long) else nan,
        "SR>5": 100 * long.success.mean() if len(long) else nan,
        "episodes": float(len(df)),
    }


def per_room(df: pd.DataFrame) -> dict[str, tuple[float, float]]:
    """room type -> (SPL, SR) in percent."""
    out = {}
    for room in ROOM_ORDER:
        sub = df[df.room_type == room]
        if len(sub):
            out[room] = (100 * sub.spl.mean(), 100 * sub.success.mean())
    return out


def nav_group(config: dict) -> tuple[str, str, str, str, str]:
    """(method, split, setup, starts, rooms) of a run's config. Runs are averaged together
    only when they measure the same thing: the same method on the same split's fixed list
    (success setup and start rule) and room types."""
    env = config.get("env", {})
    rooms = env.get("rooms") or []
    return (str(config.get("method", "?")), str(env.get("split", "-")),
            str(env.get("setup", "-")), str(env.get("start_rule", LEGACY_STARTS)),
            "all" if not rooms or len(rooms) == len(ROOM_ORDER) else "+".join(rooms))


def _loaded(runs: Iterable[str | Path | NavRun]) -> list[NavRun]:
    return [item if isinstance(item, NavRun) else load_nav_run(item) for item in runs]


def _keys(runs: list[NavRun]) -> list[tuple[str, ...]]:
    """Each run's `GROUP_COLUMNS` values: `nav_group`, the method named with the own
    settings its variant differs in ("savn (hp.savn_steps 9)"), and the settings texts."""
    out = []
    for run, (train, ev, variant) in zip(runs, settings_columns(runs), strict=True):
        method, *rest = nav_group(run.config)
        out.append((f"{method} ({variant})" if variant else method, *rest, train, ev))
    return out


def _groups(runs: list[NavRun]) -> dict[tuple, list[pd.DataFrame]]:
    """Episodes of each run by `_keys`, groups in the order of their first run."""
    groups: dict[tuple, list[pd.DataFrame]] = {}
    for run, key in zip(runs, _keys(runs), strict=True):
        groups.setdefault(key, []).append(run.episodes)
    return groups


NO_LEARNING = "none (no learning)"
"""How a table says the settings of a run that has none (random's)."""


def _shown(frame: pd.DataFrame) -> pd.DataFrame:
    """`frame` without the settings columns in which no run differs, and with random's
    moot settings named."""
    cols = [c for c in frame.columns if c.lower() in SETTINGS_COLUMNS]
    same = [c for c in cols if set(frame[c].astype(str)) <= {"-", MOOT}
            or frame[c].astype(str).nunique() == 1]
    frame = frame.drop(columns=same)
    for c in cols:
        if c not in same:
            frame[c] = frame[c].replace(MOOT, NO_LEARNING)
    return frame


def nav_runs_frame(runs: Iterable[str | Path | NavRun]) -> pd.DataFrame:
    """One row per run: `GROUP_COLUMNS`, its metrics (`nav_metrics`) and `source` (the
    run directory)."""
    runs = _loaded(runs)
    rows = [{**dict(zip(GROUP_COLUMNS, key, strict=True)),
             "method_name": nav_group(run.config)[0], **nav_metrics(run.episodes),
             "source": str(run.path)} for run, key in zip(runs, _keys(runs), strict=True)]
    return pd.DataFrame(rows, columns=[*GROUP_COLUMNS, "method_name", *NAV_METRIC_KEYS,
                                       "episodes", "source"])


def _cell(values: Iterable[float]) -> str:
    return mean_std(*mean_and_std(values), DECIMALS)


def nav_tables(runs: Iterable[str | Path | NavRun]) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The summary table (mean ± std over runs per group) and the per-room SPL / SR table."""
    summary, rooms = [], []
    for key, dfs in _groups(_loaded(runs)).items():
        ms = [nav_metrics(df) for df in dfs]
        group = dict(zip(GROUP_COLUMNS, key, strict=True))
        summary.append({**group, "runs": len(dfs),
                        **{k: _cell([m[k] for m in ms]) for k in NAV_METRIC_KEYS},
                        "episodes/run": int(np.mean([m["episodes"] for m in ms]))})
        prs = [per_room(df) for df in dfs]
        row = {c: group[c] for c in ROOM_TABLE_KEYS}
        for room in ROOM_ORDER:
            vals = [p[room] for p in prs if room in p]
            if vals:
                row[room] = f"{_cell([v[0] for v in vals])} / {_cell([v[1] for v in vals])}"
        rooms.append(row)
    return _shown(pd.DataFrame(summary)), _shown(pd.DataFrame(rooms).fillna(MISSING))


def nav_markdown(summary: pd.DataFrame, rooms: pd.DataFrame) -> str:
    """Both tables of `nav_tables` as Markdown, the per-room one under a caption."""
    return (summary.to_markdown(index=False) + "\n\nPer room type, SPL / SR (%):\n\n"
            + rooms.to_markdown(index=False) + "\n")


def nav_csv(summary: pd.DataFrame, rooms: pd.DataFrame) -> str:
    """Both tables of `nav_tables` as one CSV: a group's summary and per-room cells."""
    on = [c for c in ROOM_TABLE_KEYS if c in summary.columns and c in rooms.columns]
    return summary.merge(rooms, on=on).to_csv(index=False)


def nav_result_table(runs: Iterable[str | Path | NavRun]) -> ResultTable:
    """The nav table of `oih report table`: `nav_tables`' groups, numbers kept, and the
    per-run values (`ResultTable.per_run`) the thesis' orderings are tested on."""
    runs = _loaded(runs)
    groups = {key: [nav_metrics(df) for df in dfs] for key, dfs in _groups(runs).items()}
    keys = _shown(pd.DataFrame(list(groups), columns=RESULT_KEYS))
    means, stds, counts = {}, {}, {}
    for m in NAV_METRICS:
        values = [[r[m.key] for r in group] for group in groups.values()]
        pairs = [mean_and_std(v) for v in values]
        means[m.header] = [mean for mean, _ in pairs]
        stds[m.header] = [std for _, std in pairs]
        counts[m.header] = [sum(not math.isnan(x) for x in v) for v in values]
    return ResultTable(keys, pd.DataFrame(means), pd.DataFrame(stds),
                       [len(r) for r in groups.values()], NAV_METRICS,
                       [c for c in RESULT_CONTEXT if c in keys.columns],
                       note=f"SPL, SR, SPL>5, SR>5 in percent: {CI_NOTE}.",
                       counts=pd.DataFrame(counts), per_run=nav_runs_frame(runs))
