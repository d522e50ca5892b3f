"""Which settings make two navigation runs' numbers different quantities.

Two evaluations average together as seeds only when the policies they evaluated were
trained alike and were evaluated alike. A3C after 15 minutes and A3C after 600,000
frames, or with 32 and 128 envs, are two results, not six seeds of one. So each
evaluation run carries:

- its training settings (`training_settings`): the training run's config (found by
  `training_config`), flattened ("hp.entropy"), without what does not change what is
  learned (the seed, device, threads, logging and checkpoint cadence, paths) or what the
  table already groups by (method, room types, success setup), with the encoder the
  training cache was built with where the run recorded it. PPO's settings are moot
  (`MOOT`) with A2C. The settings only a method's parts read (SAVN's inner steps,
  ForeSI's generator) are its own: compared among that method's runs only, they name a
  variant of the method ("savn (hp.savn_steps 9)") instead of a context, so that the
  orderings between methods are still tested;
- its evaluation settings (`evaluation_settings`): the checkpoint evaluated (best |
  latest), how it acted (sample | greedy) and the scenes it was restricted to.

`settings_columns` turns a table's runs into short texts per run, "budget 15minutes,
envs 32", naming only the settings that differ between the table's runs, so identical
runs get identical texts and group together. A run that learned nothing (random, a
reference-policy rollout) gets "" (`MOOT`) for its training, and for its evaluation when
it played the whole split: the claims' tests (`reports.claims`) let it stand in every
context the learned runs have, as the baseline of every budget. An evaluation whose
training run is not found says so (`NOT_FOUND`) and is a group of its own.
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
                "cache_dir", "prior", "rooms", "setup")
"""Config keys that do not change what is learned, or that the table already groups by (the
start rule stays: an evaluation may play other starts than its policy trained on)."""
NOT_FOUND = "training run not found"
"""The training text of an evaluation whose training run is not where it says."""
LEGACY_SETTINGS = {"features": "pooled"}
"""What a run recorded before a setting existed did (the trainer reads it so on resume)."""
PART_SETTINGS = {"savn": ("hp.savn_",),
                 "foresi": ("hp.sigma2_max", "hp.buffer_size", "hp.generator_")}
"""A method part -> the prefixes of the settings only it reads."""
METHOD_SETTINGS = {"hp.subgoal_interval": ("foresi-int",)}
"""A setting -> the only methods that read it (Ours-INT's interval): own settings of those,
moot for every other method."""
LABELS = {"budget": "budget", "workers": "learners", "envs": "envs", "rollout": "rollout",
          "algorithm": "algorithm", "features": "features", "encoder": "encoder",
          "lr": "lr", "grad_clip": "grad clip", "precision": "precision",
          "start_rule": "train starts",
          "hp.entropy": "entropy", "hp.dropout": "dropout", "val_every": "val every",
          "val_episodes": "val episodes", "scenes": "scenes", "targets": "targets",
          "checkpoint": "checkpoint", "actions": "actions"}
"""Short names, in the order they are said; other settings by their dotted key."""


def _parts(method: str) -> set[str]:
    """The parts a method has, by name: savn-gve has SAVN's, savn-foresi both."""
    return {part for part in PART_SETTINGS if part in method}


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


NO_LEARNING = {"random"}
"""Methods that learn nothing: their training settings are all moot."""


def learns(run: NavRun) -> bool:
    """A run whose policy was trained: not random, and not a reference-policy rollout."""
    return (run.run.meta.get("command") != "nav rollout"
            and str(run.config.get("method")) not in NO_LEARNING)


def training_settings(config: dict[str, Any], meta: dict[str, Any]
                      ) -> tuple[dict[str, str], dict[str, str]]:
    """A nav training run's settings as (shared, own): dotted key -> value as text. Own
    settings are those only its method's parts read (SAVN's inner steps, ForeSI's
    generator): they are compared among runs of one method only, so that a SAVN variant
    does not take SAVN out of the comparisons with A3C. PPO's settings are moot (`MOOT`)
    with A2C. See the module docstring for what is left out."""
    method = str(config.get("method"))
    config = {**LEGACY_SETTINGS, **config}
    flat = _flatten({k: v for k, v in config.items() if k not in NOT_TRAINING})
    encoder = (meta.get("cache") or {}).get("encoder")
    if encoder is not None:
        flat["encoder"] = encoder
    parts = _parts(method)
    shared, own = {}, {}
    for key, value in flat.items():
        if key in METHOD_SETTINGS:
            if method in METHOD_SETTINGS[key]:
                own[key] = _text(value)
            continue
        part = next((p for p, prefixes in PART_SETTINGS.items() if key.startswith(prefixes)),
                    None)
        if part is not None:
            if part in parts:
                own[key] = _text(value)
            continue
        moot = key.startswith("ppo_") and config.get("algorithm") != "ppo"
        shared[key] = MOOT if moot else _text(value)
    return shared, own


def evaluation_settings(run: NavRun) -> dict[str, str]:
    """checkpoint, actions (sample | greedy) and scenes of an evaluation; {} for other
    runs' episodes. Without a learned policy (random) the checkpoint and the actions are
    moot; so are the scenes when it played the whole split."""
    if run.run.meta.get("command") != "nav eval":
        return {}
    ev = run.config.get("eval") or {}
    out = {"checkpoint": _text(run.config.get("checkpoint", ev.get("checkpoint"))),
           "actions": "greedy" if ev.get("greedy") else "sample",
           "scenes": _text(ev.get("scenes"))}
    if not learns(run):
        out["checkpoint"] = out["actions"] = MOOT
        if ev.get("scenes") is None:
            out["scenes"] = MOOT
    return out


def _said(settings: list[dict[str, str] | None]) -> list[str]:
    """One text per run: the settings that differ between the runs; `NOT_FOUND` where a
    run's settings are unknown (None), `MOOT` where every one is moot."""
    order = list(LABELS)
    known = [s for s in settings if s is not None]
    vary = sorted(varying_settings(known),
                  key=lambda k: (order.index(k) if k in order else len(order), k))
    out = []
    for s in settings:
        if s is None:
            out.append(NOT_FOUND)
        elif s and all(v == MOOT for v in s.values()):
            out.append(MOOT)
        elif vary:
            out.append(", ".join(f"{LABELS.get(k, k)} {s.get(k) or '-'}" for k in vary))
        else:
            out.append("-")
    return out


def settings_columns(runs: Sequence[NavRun]) -> list[tuple[str, str, str]]:
    """(training, evaluation, variant) text of each run. Training and evaluation name the
    settings that differ between `runs` ("-" when none does; `MOOT` for a run that learned
    nothing; `NOT_FOUND` for an evaluation whose training run is not found); the variant
    names the method's own settings that differ between the runs of its method ("" when
    none does)."""
    shared: list[dict[str, str] | None] = []
    own: list[dict[str, str]] = []
    for run in runs:
        found = training_config(run) if learns(run) else None
        a, b = training_settings(*found) if found is not None else (None, {})
        shared.append(a if learns(run) else {"learning": MOOT})
        own.append(b)
    variants = [""] * len(runs)
    methods = [str(r.config.get("method")) for r in runs]
    for method in dict.fromkeys(methods):
        idx = [i for i, m in enumerate(methods) if m == method]
        said = _said([own[i] for i in idx])
        for i, text in zip(idx, said, strict=True):
            variants[i] = "" if text in ("-", MOOT) else text
    return list(zip(_said(shared), _said([evaluation_settings(r) for r in runs]), variants,
                    strict=True))
