"""Driving metrics, computed from a run's ``episodes.csv``.

One row of ``episodes.csv`` is one agent-episode: an agent spawned during env episode
``episode`` and ended with ``outcome`` in {success, crash, off_route, timeout}. For one
env episode with ``n`` agents spawned (rows), ``S`` successes, ``C`` crashes and ``O``
off-route ends, agent returns ``R_1..R_n`` and horizon ``H`` (decisions):

- episode_return   = sum_i R_i
- cv               = std(R, ddof=1) / mean(R)       (NaN if n < 2 or mean(R) == 0)
- success_rate     = S / n
- crash_rate       = C / n
- off_route_rate   = O / n
- safety           = (C + O) / n                     (lower is better)
- avg_velocity_kmh = mean_i mean_speed_kmh_i
- efficiency       = (S - C - O) / H                 (CoPO's efficiency)

A run's value of each metric is the mean over its env episodes (NaN episodes, i.e. an
undefined CV, are skipped). Pure pandas: no run-directory reading here.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

OUTCOMES = ("success", "crash", "off_route", "timeout")
REQUIRED_COLUMNS = ("episode", "agent", "outcome", "return", "mean_speed_kmh")

# Metric keys, in table order.
METRICS = ("episode_return", "cv", "success_rate", "safety", "crash_rate", "off_route_rate",
           "avg_velocity_kmh", "efficiency")


class MetricsError(ValueError):
    """Episode rows that cannot be turned into metrics (missing columns, bad values)."""


def check_episodes(episodes: pd.DataFrame) -> None:
    """Raise `MetricsError` unless `episodes` has the columns and outcomes the metrics need."""
    missing = [c for c in REQUIRED_COLUMNS if c not in episodes.columns]
    if missing:
        raise MetricsError(f"episodes table lacks column(s): {', '.join(missing)}")
    for col in ("episode", "return", "mean_speed_kmh"):
        values = pd.to_numeric(episodes[col], errors="coerce")
        if values.isna().any():
            first = int(values.isna().to_numpy().argmax())
            raise MetricsError(f"column {col!r} has a missing or non-numeric value in data "
                               f"row {first + 1}: {episodes[col].iloc[first]!r}")
    bad = sorted(set(episodes["outcome"].astype(str)) - set(OUTCOMES))
    if bad:
        raise MetricsError(f"episodes table has unknown outcome(s) {', '.join(bad)}; "
                           f"valid: {', '.join(OUTCOMES)}")


def coefficient_of_variation(returns: pd.Series | np.ndarray) -> float:
    """Sample std (ddof=1) over mean; NaN with fewer than 2 values or a zero mean."""
    values = np.asarray(returns, dtype=float)
    if values.size < 2:
        return float("nan")
    mean = values.mean()
    if mean == 0:
        return float("nan")
    return float(values.std(ddof=1) / mean)


def episode_metrics(episodes: pd.DataFrame, horizon: int) -> pd.DataFrame:
    """One row per env episode (index ``episode``), one column per name in `METRICS`."""
    check_episodes(episodes)
    if horizon is None or horizon <= 0:
        raise MetricsError(f"horizon must be a positive number of decisions, got {horizon}")
    rows = {}
    for ep, group in episodes.groupby("episode", sort=True):
        n = len(group)
        outcome = group["outcome"].astype(str)
        succ = int((outcome == "success").sum())
        crash = int((outcome == "crash").sum())
        off = int((outcome == "off_route").sum())
        returns = group["return"].astype(float)
        rows[ep] = {
            "episode_return": float(returns.sum()),
            "cv": coefficient_of_variation(returns),
            "success_rate": succ / n,
            "safety": (crash + off) / n,
            "crash_rate": crash / n,
            "off_route_rate": off / n,
            "avg_velocity_kmh": float(group["mean_speed_kmh"].astype(float).mean()),
            "efficiency": (succ - crash - off) / horizon,
            "agents": n,
        }
    frame = pd.DataFrame.from_dict(rows, orient="index")
    frame.index.name = "episode"
    if frame.empty:
        frame = pd.DataFrame(columns=[*METRICS, "agents"])
    return frame


def run_metrics(episodes: pd.DataFrame, horizon: int) -> dict[str, float]:
    """The run's metrics: the mean over its env episodes, plus ``episodes`` (their count)."""
    per_episode = episode_metrics(episodes, horizon)
    out = {name: float(per_episode[name].mean(skipna=True)) if len(per_episode) else float("nan")
           for name in METRICS}
    out["episodes"] = int(len(per_episode))
    return out
