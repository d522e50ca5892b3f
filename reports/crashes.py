"""Where driving agents crash: SUMO's collision type of each crash, per method.

A table of crash rates alone cannot say whether a method crashes because it will not yield
at a junction or because it runs into the car ahead after its spawn. SUMO names the kind of
every collision it detects (`libsumo.simulation.getCollisions()`; the env records it as
``crash_kind``): ``junction`` (inside a junction), ``collision`` (on a lane, one vehicle
into another along it: rear-end), ``side`` (lateral, a lane change), ``frontal``, ``swap``.

For one env episode with ``n`` agents spawned, the rate of kind k is (crashes of kind k) / n,
so the kinds of a run add up to its ``crash_rate`` (`reports.metrics`); a run's value is the
mean over its env episodes, as for every drive metric. Beside the rates: the median metres an
agent had driven when it crashed, per kind (where on its route). Runs are grouped as
`oih report drive` groups them (method and every env setting) and each cell is the mean over
the group's runs ± the half-width of the 95 % t-interval.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

import numpy as np
import pandas as pd

from reports.drive_tables import (
    aggregate,
    group_keys,
    key_frame,
    key_label,
    load_runs,
    run_keys,
    summary_note,
)
from reports.records import RunDirError
from reports.result_table import CI_NOTE, mean_ci
from reports.runs import DriveRun

KINDS = {"junction": "Junction", "collision": "Rear-end", "side": "Side"}
"""SUMO collision types shown in their own columns; the rest are summed as "Other"."""
OTHER = "Other"
NOTE = (f"{CI_NOTE}. Rates are crashes of each kind per agent spawned (they add up to the "
        "crash rate); metres: the median distance an agent had driven when it crashed. "
        "SUMO's collision types: junction (inside a junction), rear-end (SUMO's "
        "'collision': along a lane), side (lateral); other: frontal, swap and crashes SUMO "
        "gave no type. A metres cell averages only the runs that had crashes of its kind.")


def _kind(raw: pd.Series) -> pd.Series:
    names = raw.fillna("").astype(str)
    return names.where(names.isin(list(KINDS)), OTHER)


def crash_kinds(episodes: pd.DataFrame) -> dict[str, float]:
    """One run's crash rate per kind (mean over env episodes of kind crashes / agents) and,
    per kind, the median metres driven at the crash (NaN without crashes of that kind)."""
    missing = [c for c in ("crash_kind", "distance_m") if c not in episodes.columns]
    if missing:
        raise RunDirError(f"episodes table lacks column(s) {', '.join(missing)} "
                          "(recorded by oih drive eval since the crash records)")
    kind = _kind(episodes["crash_kind"]).where(episodes["outcome"].astype(str) == "crash")
    frame = pd.DataFrame({"episode": episodes["episode"], "kind": kind,
                          "metres": pd.to_numeric(episodes["distance_m"], errors="coerce")})
    agents = frame.groupby("episode").size()
    out: dict[str, float] = {}
    for name in [*KINDS, OTHER]:
        hits = frame[frame["kind"] == name]
        per_episode = hits.groupby("episode").size().reindex(agents.index, fill_value=0)
        out[name] = float((per_episode / agents).mean())
        out[f"{name}_m"] = float(hits["metres"].median()) if len(hits) else float("nan")
    return out


def crash_frame(run_dirs: Iterable[str | Path | DriveRun]) -> pd.DataFrame:
    """One row per run: the group keys and env settings, then `crash_kinds`' values."""
    keys = group_keys(None)
    rows = []
    runs = load_runs(run_dirs)
    for run, row in zip(runs, run_keys(runs, keys), strict=True):
        try:
            row.update(crash_kinds(run.episodes))
        except RunDirError as exc:
            raise RunDirError(f"{run.path}: {exc}") from None
        rows.append(row)
    return pd.DataFrame(rows)


def crash_table(run_dirs: Iterable[str | Path | DriveRun]
                ) -> tuple[pd.DataFrame, pd.DataFrame, str]:
    """(numbers, display, note): per group the mean, std and 95 % t half-width over runs of
    every kind's rate and metres; the display table of "mean ± CI" strings; the note under
    it (`NOTE` and the env settings every row shares)."""
    keys = group_keys(None)
    runs = load_runs(run_dirs)
    per_run = crash_frame(runs)
    numbers = aggregate(per_run, keys, [c for c in per_run.columns if c not in keys])
    numbers.attrs["key_labels"] = [key_label(k, runs) for k in keys]
    display = key_frame(numbers)
    for name, label in [*KINDS.items(), (OTHER, OTHER)]:
        display[label] = [mean_ci(m, h, 3) for m, h in
                          zip(numbers[f"{name}_mean"], numbers[f"{name}_ci"], strict=True)]
    for name, label in KINDS.items():
        display[f"{label} m"] = [("-" if np.isnan(m) else mean_ci(m, h, 0)) for m, h in
                                 zip(numbers[f"{name}_m_mean"], numbers[f"{name}_m_ci"],
                                     strict=True)]
    display["Runs"] = numbers["runs"].to_numpy()
    return numbers, display, summary_note(numbers, NOTE)


def crash_csv(numbers: pd.DataFrame) -> str:
    """`crash_table`'s numbers as CSV: the keys, then ``<Column> mean/std/ci95`` (ci95: the
    95 % t-interval's half-width) per rate and metres column, and ``Runs``."""
    frame = key_frame(numbers)
    labels = {**KINDS, OTHER: OTHER, **{f"{k}_m": f"{v} m" for k, v in KINDS.items()}}
    for name, label in labels.items():
        for stat, suffix in (("mean", "mean"), ("std", "std"), ("ci", "ci95")):
            frame[f"{label} {suffix}"] = numbers[f"{name}_{stat}"].to_numpy()
    frame["Runs"] = numbers["runs"].to_numpy()
    return frame.to_csv(index=False)
