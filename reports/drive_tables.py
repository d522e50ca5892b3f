"""Driving tables: runs grouped by (scenario, method, emotion) and their env and training
settings, mean ± 95 % t-interval over runs.

- `drive_summary` (numbers), `format_summary` (display strings; `drive_table`: both),
  `summary_note`, `to_markdown`, `summary_to_csv`: the table of `oih report drive`.
- `drive_runs_frame`: one row of metrics per run.
- `drive_result_table`, `DRIVE_METRICS`: the drive table of `oih report table` (a
  `reports.result_table.ResultTable`, with bold best and thesis columns).
- `load_runs`, `group_keys`, `run_keys`, `aggregate`, `key_frame`: the grouping and the
  numbers over runs every drive table shares (`reports.crashes` too).

Each run directory gives one value per metric (`reports.metrics.run_metrics`: the mean
over its env episodes). Runs share a row only when they also share their env settings
(`reports.runs.ENV_SETTINGS`: horizon, episode cut, agents, irrational fraction, life cap,
background vehicles,
where agents respawn, how long an agent that ended without success stays (delay_done), the
emotion model of a noisy evaluation, the checkpoint evaluated and whether its actions were
sampled or the mean) and the settings their policies were trained with (`run_keys`: batch,
budget, PPO's and the method's own settings...), since a return over a horizon of 100 and
one over 1000, or of a policy trained on batches of 2,048 and one of 16,384, are not two
samples of one number. A setting that differs between rows is a key column (the training
settings: one "Training" column saying those that differ, and a method's own ones after
its name); an env setting that every row shares is named in the note instead, to keep the
table narrow. A group's cell is the mean over its runs ± the half-width of the 95 %
t-interval (n - 1 degrees of freedom); with a single run there is no interval ("± n/a").
The CSV keeps the sample std (ddof=1) beside the interval.
"""

from __future__ import annotations

import io
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from reports.metrics import METRICS, episode_metrics
from reports.records import RunDirError
from reports.result_table import CI_NOTE, Metric, ResultTable, mean_ci, t_halfwidth
from reports.runs import (
    TABLE_SETTINGS,
    DriveRun,
    load_drive_run,
    settings_text,
    training_settings,
    varying_settings,
)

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
# The labels the method key can get (`key_label`); every other key is context for "best".
METHOD_LABELS = ("Method", "Policy", "Method / Policy")
TABLE_NOTE = (f"{CI_NOTE}. Safety, Crash Rate, Off-route Rate and CV: lower is better.")
ENV_LABELS = {"horizon": "Horizon", "cut": "Cut", "agents": "Agents",
              "irrational": "Irrational", "life_cap": "Life cap", "respawn": "Respawn",
              "delay_done": "Delay done", "background": "Background",
              "emotion_model": "Emotion model",
              "checkpoint": "Checkpoint", "actions": "Actions", "training": "Training"}
ENV_TEXT = {"horizon": "horizon", "cut": "episode cut (end_factor x horizon)",
            "agents": "agents", "irrational": "irrational fraction", "life_cap": "life cap",
            "respawn": "respawn slots (entry | any)",
            "delay_done": "delay_done (decisions an agent that ended without success stays)",
            "background": "background vehicles (SUMO-driven)",
            "emotion_model": "emotion model (stall | peak-drop | sa-level)",
            "checkpoint": "checkpoint", "actions": "actions (sample | mean)",
            "training": "training settings:"}
NO_TRAINING = "-"
"""The training key of a rollout, and of every run when their training settings agree."""
NOT_FOUND = "training run not found"


def load_runs(run_dirs: Iterable[str | Path | DriveRun]) -> list[DriveRun]:
    """Drive runs (loaded from their directories where paths are given), each once."""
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


def key_label(name: str, runs: Sequence[DriveRun]) -> str:
    if name == "method":
        has_method = [("method" in r.config) for r in runs]
        if all(has_method):
            return "Method"
        if not any(has_method):
            return "Policy"
        return "Method / Policy"
    if name in ENV_LABELS:
        return ENV_LABELS[name]
    return name.replace("_", " ").capitalize()


def drive_runs_frame(run_dirs: Iterable[str | Path | DriveRun],
                     group_by: Sequence[str] | None = None) -> pd.DataFrame:
    """One row per run: ``path``, ``status``, ``source`` (the training run evaluated, "-"
    for a rollout), the group keys and the env and training settings (`run_keys`),
    ``method_name`` (the method without the settings `run_keys` may add to it),
    ``episodes`` and each metric."""
    keys = group_keys(group_by)
    rows = []
    runs = load_runs(run_dirs)
    for run, own in zip(runs, run_keys(runs, keys), strict=True):
        row: dict[str, Any] = {"path": str(run.path), "status": run.status,
                               "source": run.source_id()}
        row.update(own)
        # the bare method: the thesis' orderings name methods, and test each variant
        row["method_name"] = run.key("method")
        per_episode = episode_metrics(run.episodes, run.horizon)
        row["eval_seed"], row["episodes"] = run.run.meta.get("seed"), len(per_episode)
        for name in METRICS:
            values = per_episode[name].dropna()
            row[name] = float(values.mean()) if len(values) else float("nan")
            # the evaluation's own noise: the standard error of the run's mean over episodes
            row[f"{name}_se"] = (float(values.std(ddof=1) / np.sqrt(len(values)))
                                 if len(values) > 1 else float("nan"))
        rows.append(row)
    return pd.DataFrame(rows)


NOISE_METRICS = ("episode_return", "cv", "success_rate", "safety")


def noise_lines(per_run: pd.DataFrame, summary: pd.DataFrame) -> list[str]:
    """Whether the runs share their evaluation episodes (seed of episode 0, episode count),
    and the evaluation noise (median over runs of the standard error over episodes) against
    the spread over seeds (median over rows of the std over runs), per headline metric."""
    seeds = per_run.groupby(["eval_seed", "episodes"], dropna=False, sort=False).size()
    if len(seeds) == 1:
        (seed, n), = seeds.index
        lines = [f"Evaluation episodes: {n} per run, env seeds {seed} to "
                 f"{int(seed) + n - 1 if seed is not None else '?'}, the same in every run."]
    else:
        said = "; ".join(f"seed {s} x {n} episodes ({k} runs)" for (s, n), k in seeds.items())
        lines = [f"Evaluation episodes differ between runs: {said}."]
    parts = []
    for name in NOISE_METRICS:
        header, decimals = COLUMNS[name]
        se = per_run[f"{name}_se"].median(skipna=True)
        spread = summary[f"{name}_std"].median(skipna=True)
        if np.isnan(se) or np.isnan(spread):
            continue
        # a spread at rounding level (seeds that agree) has no meaningful ratio
        ratio = f" ({se / spread:.2f} x)" if spread > 1e-9 * max(1.0, abs(se)) else ""
        parts.append(f"{header} {se:.{decimals + 1}f} vs {spread:.{decimals + 1}f}{ratio}")
    if parts:
        lines.append("Evaluation noise against the spread over seeds (median standard error "
                     "of a run's mean over its episodes vs median std over a row's runs): "
                     + "; ".join(parts) + ".")
    return lines


def group_keys(group_by: Sequence[str] | None) -> list[str]:
    """The group keys, then every env and training setting not among them: runs whose
    settings differ never share a row, whatever the caller groups by. The emotion model
    qualifies the emotion, so it splits rows only where the emotion does."""
    keys = list(group_by or DEFAULT_GROUP_BY)
    return keys + [k for k in TABLE_SETTINGS if k not in keys
                   and (k != "emotion_model" or "emotion" in keys)]


def run_keys(runs: Sequence[DriveRun], keys: Sequence[str]) -> list[dict[str, str]]:
    """Each run's values of `keys` (`DriveRun.key`). Two of them depend on the runs together,
    from the training settings of the policies the evaluations evaluated
    (`DriveRun.training_config`, `reports.runs.training_settings`): ``training`` says the
    settings every method has that differ between the runs ("-" where none does, and for
    rollouts), and ``method`` gets the settings its method compares only among its own runs
    (the reward, the central critic, NePO's or CoPO's own) where they differ, as "nepo (MI
    coef 0.2)". So runs trained differently are never pooled as seeds of one row."""
    found: dict[tuple, dict | None] = {}
    for run in runs:  # evaluations recorded before they recorded the training settings:
        key = run.source_key()  # one lookup per training run, wherever they are
        if key is not None and not run.config.get("training") and found.get(key) is None:
            found[key] = run.training_config()
    parts = []
    for run in runs:
        key = run.source_key()
        cfg = None if key is None else (run.config.get("training") or found[key])
        parts.append(None if cfg is None else training_settings(cfg, run.config))
    vary = varying_settings([p[0] for p in parts if p is not None])
    out = []
    for run, part in zip(runs, parts, strict=True):
        own = {k: run.key(k) for k in keys if k != "training"}
        if "training" in keys:
            if part is not None:
                own["training"] = settings_text(part[0], vary) if vary else NO_TRAINING
            else:
                own["training"] = NO_TRAINING if run.source_key() is None else NOT_FOUND
        out.append(own)
    if "method" in keys:
        for method in {o["method"] for o in out}:
            mine = [(o, p[1]) for o, p in zip(out, parts, strict=True)
                    if o["method"] == method and p is not None]
            differ = varying_settings([m for _, m in mine])
            for o, m in mine if differ else ():
                o["method"] = f"{method} ({settings_text(m, differ)})"
    return out


def drive_summary(run_dirs: Iterable[str | Path | DriveRun],
                  group_by: Sequence[str] | None = None) -> pd.DataFrame:
    """Numeric table: index = group keys and env and training settings, columns
    ``<metric>_mean``, ``<metric>_std``, ``<metric>_n``, ``<metric>_ci``, ``runs``.

    ``_std`` is the sample std over the group's runs (ddof=1), ``_n`` the runs whose value
    is defined, ``_ci`` the half-width of the 95 % t-interval; both NaN for a single run.
    Groups keep the order in which their first run was given.
    """
    keys = group_keys(group_by)
    runs = load_runs(run_dirs)
    per_run = drive_runs_frame(runs, keys)
    out = aggregate(per_run, keys, METRICS)
    out.attrs["key_labels"] = [key_label(k, runs) for k in keys]
    # two evaluations of one policy in a row (eval/off and eval/off-e30, say) are not two
    # seeds: the row's interval is then not over seeds, and the note says so
    own = per_run["source"].where(per_run["source"] != "-", per_run["path"])
    out["policies"] = own.groupby([per_run[k] for k in keys], sort=False,
                                  dropna=False).nunique()
    return out


def aggregate(per_run: pd.DataFrame, keys: Sequence[str], columns: Iterable[str]
              ) -> pd.DataFrame:
    """Per group of `keys` (in first-seen order), for each of `columns`: ``<col>_mean``,
    ``<col>_std`` (ddof=1), ``<col>_n`` (runs with a value) and ``<col>_ci`` (the 95 %
    t-interval's half-width), and ``runs``."""
    grouped = per_run.groupby(list(keys), sort=False, dropna=False)
    out = pd.DataFrame(index=grouped.size().index)
    for name in columns:
        out[f"{name}_mean"] = grouped[name].mean()
        out[f"{name}_std"] = grouped[name].std(ddof=1)
        out[f"{name}_n"] = grouped[name].count()
        out[f"{name}_ci"] = [t_halfwidth(s, n) for s, n in
                             zip(out[f"{name}_std"], out[f"{name}_n"], strict=True)]
    out["runs"] = grouped.size()
    return out


def _shared_env(summary: pd.DataFrame) -> dict[str, str]:
    """The env and training settings every row of a `drive_summary` frame shares:
    name -> value."""
    frame = summary.index.to_frame(index=False)
    shared = {k: str(frame[k].iloc[0]) for k in TABLE_SETTINGS
              if k in frame.columns and frame[k].nunique(dropna=False) == 1}
    if "emotion_model" in frame.columns and "emotion_model" not in shared:
        # emotion-off rows have no model ("-"); one model over the noisy rows is shared
        named = set(frame["emotion_model"].astype(str)) - {"-"}
        if len(named) == 1:
            shared["emotion_model"] = named.pop()
    return shared


def key_frame(summary: pd.DataFrame) -> pd.DataFrame:
    """The group keys of a `drive_summary` frame as columns headed by their labels, without
    the settings every row shares (`summary_note` names the env ones)."""
    frame = summary.index.to_frame(index=False)
    frame.columns = summary.attrs.get("key_labels") or list(summary.index.names)
    shared = _shared_env(summary)
    names = list(summary.index.names)
    return frame[[c for c, n in zip(frame.columns, names, strict=True) if n not in shared]]


def summary_note(summary: pd.DataFrame, base: str = TABLE_NOTE) -> str:
    """`base` (`TABLE_NOTE`) and the env settings every row shares ("-": not recorded)."""
    # training settings every row shares are not worth a word, unless they are unknown;
    # nor is an emotion model no row names (emotion off everywhere, or not recorded)
    shared = {k: v for k, v in _shared_env(summary).items()
              if (k, v) not in (("training", NO_TRAINING), ("emotion_model", "-"))}
    note = base
    if shared:
        said = ", ".join(f"{ENV_TEXT[k]} {'not recorded' if v == '-' else v}"
                         for k, v in shared.items())
        note = f"{base} Env settings of every row: {said}."
    if "policies" in summary.columns:
        # a row is named by its group keys, not by the settings behind them
        grouped = [i for i, k in enumerate(summary.index.names) if k not in TABLE_SETTINGS]
        repeated = [f"{' / '.join(str(idx[i]) for i in grouped)} ({r} evaluations of {n} "
                    "policies)" for idx, r, n in zip(summary.index, summary["runs"],
                                                    summary["policies"], strict=True) if n < r]
        if repeated:
            note += (" Warning: rows that evaluate one training run more than once, so that "
                     f"their Runs and intervals are not over seeds: {'; '.join(repeated)}.")
    return note


def format_summary(summary: pd.DataFrame) -> pd.DataFrame:
    """The display table of a `drive_summary` frame: "mean ± CI half-width" strings, plus
    "Runs"."""
    table = key_frame(summary)
    for name in METRICS:
        header, decimals = COLUMNS[name]
        table[header] = [mean_ci(m, h, decimals) for m, h in
                         zip(summary[f"{name}_mean"], summary[f"{name}_ci"], strict=True)]
    table["Runs"] = summary["runs"].to_numpy()
    return table


def drive_table(run_dirs: Iterable[str | Path | DriveRun],
                group_by: Sequence[str] | None = None) -> pd.DataFrame:
    """`drive_summary` and `format_summary` in one call: the thesis-style table, one row per
    group, "mean ± CI" cells over runs (what `oih report drive` prints, without the note)."""
    return format_summary(drive_summary(run_dirs, group_by))


def to_markdown(table: pd.DataFrame, note: str | None = TABLE_NOTE) -> str:
    """A display table as GitHub Markdown, with an explanatory note below it."""
    text = table.to_markdown(index=False, disable_numparse=True)
    return f"{text}\n\n{note}\n" if note else f"{text}\n"


def summary_to_csv(summary: pd.DataFrame) -> str:
    """A `drive_summary` frame as CSV with numbers (not strings): ``<Header> mean/std/ci95``
    (ci95: the 95 % t-interval's half-width)."""
    frame = key_frame(summary)
    for name in METRICS:
        header, _ = COLUMNS[name]
        frame[f"{header} mean"] = summary[f"{name}_mean"].to_numpy()
        frame[f"{header} std"] = summary[f"{name}_std"].to_numpy()
        frame[f"{header} ci95"] = summary[f"{name}_ci"].to_numpy()
    frame["Runs"] = summary["runs"].to_numpy()
    buf = io.StringIO()
    frame.to_csv(buf, index=False)
    return buf.getvalue()


def drive_result_table(run_dirs: Iterable[str | Path | DriveRun]) -> ResultTable:
    """The drive table of `oih report table`: `drive_summary`'s groups and numbers, and the
    per-run values (`ResultTable.per_run`) the thesis' orderings are tested on."""
    runs = load_runs(run_dirs)
    summary = drive_summary(runs)
    per_run = drive_runs_frame(runs)
    keys = key_frame(summary)

    def of(suffix: str) -> pd.DataFrame:
        return pd.DataFrame({m.header: summary[f"{m.key}_{suffix}"].to_numpy()
                             for m in DRIVE_METRICS})

    context = [c for c in keys.columns if c not in METHOD_LABELS]
    return ResultTable(keys, of("mean"), of("std"), summary["runs"].astype(int).tolist(),
                       DRIVE_METRICS, context, note=summary_note(summary), counts=of("n"),
                       verdicts=noise_lines(per_run, summary), per_run=per_run)
