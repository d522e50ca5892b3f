"""Which settings make two navigation runs' numbers different quantities.

Two evaluations average together as seeds only when the policies they evaluated were
trained alike and were evaluated alike. A3C after 15 minutes and A3C after 600,000
frames, or with 32 and 128 envs, are two results, not six seeds of one. So each
evaluation run carries:

- its training settings (`training_settings`): the training run's config (found by
  `training_config`), flattened ("hp.entropy"), without what does not change what is
  learned (the seed, device, threads, logging and checkpoint cadence, paths) or what the
  table already groups by (method, room types, success setup, start rule), with the
  encoder the training cache was built with where the run recorded it. A setting the
  method never reads is moot (`MOOT`): PPO's with A2C, SAVN's and ForeSI's without those
  parts, and every one for ``random``, which learns nothing;
- its evaluation settings (`evaluation_settings`): the checkpoint evaluated (best |
  latest), how it acted (sample | greedy) and the scenes it was restricted to.

`settings_columns` turns a table's runs into two short texts per run, "budget
15minutes, envs 32", naming only the settings that differ between the table's runs, so
identical runs get identical texts and group together. A run whose every setting is moot
gets "" (`MOOT`), which the claims' tests (`reports.claims`) let stand beside any
context: random is the baseline of every budget.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from reports.records import RunDir, RunDirError
from reports.runs import (
    MOOT,
    TRAIN_COMMANDS,
    NavRun,
    _flatten,
    _text,
    varying_settings,
)

NOT_TRAINING = ("method", "seed", "device", "threads", "log_every", "checkpoint_every",
                "cache_dir", "prior", "rooms", "setup", "start_rule")
"""Config keys that do not change what is learned, or that the table already groups by."""
LEGACY_SETTINGS = {"features": "pooled"}
"""What a run recorded before a setting existed did (the trainer reads it so on resume)."""
PART_SETTINGS = {"savn": ("hp.savn_",),
                 "foresi": ("hp.sigma2_max", "hp.buffer_size", "hp.generator_")}
"""A method part -> the prefixes of the settings only it reads."""
PART_OF = {"savn": "savn", "savn-gve": "savn", "savn-foresi": "savn"}
LABELS = {"budget": "budget", "workers": "learners", "envs": "envs", "rollout": "rollout",
          "algorithm": "algorithm", "features": "features", "encoder": "encoder",
          "lr": "lr", "grad_clip": "grad clip", "precision": "precision",
          "hp.entropy": "entropy", "hp.dropout": "dropout", "val_every": "val every",
          "val_episodes": "val episodes", "scenes": "scenes", "targets": "targets",
          "checkpoint": "checkpoint", "actions": "actions"}
"""Short names, in the order they are said; other settings by their dotted key."""


def _parts(method: str) -> set[str]:
    parts = {part for part, prefixes in PART_SETTINGS.items() if part in method}
    return parts | ({PART_OF[method]} if method in PART_OF else set())


def training_config(run: NavRun) -> tuple[dict[str, Any], dict[str, Any]] | None:
    """(config, meta) of the training run an evaluation evaluated: the run holding its
    folder (RUN/eval/SPLIT), else its recorded ``train_run``, whichever is a nav training
    run of the same method; a training run's own. None when none is found."""
    if run.run.meta.get("command") == TRAIN_COMMANDS["nav"]:
        return run.config, run.run.meta
    method = run.config.get("method")
    for where in (run.path.parent.parent, run.config.get("train_run")):
        if not where:
            continue
        try:
            trained = RunDir.open(Path(str(where)))
        except RunDirError:
            continue
        if (trained.meta.get("command") == TRAIN_COMMANDS["nav"]
                and trained.config.get("method") == method):
            return trained.config, trained.meta
    return None


def training_settings(config: dict[str, Any], meta: dict[str, Any]) -> dict[str, str]:
    """Dotted key -> value as text of a nav training run (see the module docstring)."""
    method = str(config.get("method"))
    config = {**LEGACY_SETTINGS, **config}
    flat = _flatten({k: v for k, v in config.items() if k not in NOT_TRAINING})
    encoder = (meta.get("cache") or {}).get("encoder")
    if encoder is not None:
        flat["encoder"] = encoder
    parts = _parts(method)
    out = {}
    for key, value in flat.items():
        moot = (method == "random"
                or (key.startswith("ppo_") and config.get("algorithm") != "ppo")
                or any(key.startswith(prefixes) for part, prefixes in PART_SETTINGS.items()
                       if part not in parts))
        out[key] = MOOT if moot else _text(value)
    return out


def evaluation_settings(run: NavRun) -> dict[str, str]:
    """checkpoint, actions (sample | greedy) and scenes of an evaluation; {} for a
    training run's own episodes; all moot for ``random`` (no checkpoint, no policy)."""
    if run.run.meta.get("command") != "nav eval":
        return {}
    ev = run.config.get("eval") or {}
    out = {"checkpoint": _text(run.config.get("checkpoint", ev.get("checkpoint"))),
           "actions": "greedy" if ev.get("greedy") else "sample",
           "scenes": _text(ev.get("scenes"))}
    if run.config.get("method") == "random":
        out = dict.fromkeys(out, MOOT)
    return out


def _said(settings: list[dict[str, str]]) -> list[str]:
    """One text per run: the settings that differ between the runs ("" if all moot)."""
    order = list(LABELS)
    vary = sorted(varying_settings(settings),
                  key=lambda k: (order.index(k) if k in order else len(order), k))
    out = []
    for s in settings:
        if vary and all(s.get(k, MOOT) == MOOT for k in s):
            out.append(MOOT)
            continue
        out.append(", ".join(f"{LABELS.get(k, k)} {s.get(k) or '-'}" for k in vary)
                   if vary else "-")
    return out


def settings_columns(runs: Sequence[NavRun]) -> list[tuple[str, str]]:
    """(training, evaluation) text of each run: the settings that differ between `runs`
    ("-" when none does; `MOOT` for a run whose every setting is moot)."""
    train = []
    for run in runs:
        found = training_config(run)
        train.append({} if found is None else training_settings(*found))
    return list(zip(_said(train), _said([evaluation_settings(r) for r in runs]), strict=True))
