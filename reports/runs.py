"""Reading run directories for reports: the one module of reports/ that opens them.

- `find_runs` / `FoundRuns`: every run directory in or under sweep roots or run paths, by
  world (drive, nav) and role (evaluation runs for tables, training runs for curves), and
  the value_error.csv files among them.
- `load_drive_run` / `DriveRun`, `load_nav_run` / `NavRun`: one run's episodes.csv, checked.
- `read_progress`: one training run's progress.csv, checked for the columns a curve needs.
- `first_per_group`, `value_error_files`, `sweep_manifest`: which runs to draw, which
  value-error files to read, and ROOT/sweep.json.

Everything comes from the files on disk: every folder with a run.json is a run; its
`world` and `command` say what it is. ROOT/sweep.json (written by `oih sweep`) names the
preset's thesis table or figure, if any.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Hashable, Iterable, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import pandas as pd

from reports.metrics import MetricsError, check_episodes
from reports.records import RunDir, RunDirError

# Runs whose episodes make table rows (evaluations and reference-policy rollouts), and
# training runs, whose progress.csv makes curves.
TABLE_COMMANDS = {"drive": ("drive eval", "drive rollout"), "nav": ("nav eval", "nav rollout")}
TRAIN_COMMANDS = {"drive": "drive train", "nav": "nav train"}
# The settings of a drive run that make two runs incomparable (`DriveRun.env_settings`):
# the horizon, the episode cut (end_factor x horizon, in decisions), the agents on the road,
# the irrational fraction, the per-agent life cap, where agents respawn (entry | any), the
# decisions an agent that ended without success stays on the road (delay_done), the
# SUMO-driven background vehicles beside the agents (background), how emotion
# follows SA (emotion_model: "-" when the run's emotion is off, where it is moot), the
# checkpoint an evaluation ran (latest | best: one training run evaluated both ways is one
# seed, not two), and how it acted (sample | mean).
ENV_SETTINGS = ("horizon", "cut", "agents", "irrational", "life_cap", "respawn",
                "delay_done", "background", "emotion_model", "checkpoint", "actions")
TABLE_SETTINGS = (*ENV_SETTINGS, "training")
"""The env settings and the training settings (`training_settings`, the ones that differ
between a table's runs): runs that differ in any never share a row."""
LEGACY_RESPAWN_SLOTS = "any"
"""The respawn rule of drive runs recorded before they recorded one (every free slot)."""
# A drive training run's settings (`training_settings`): its config, flattened ("ppo.lr"),
# without what does not change what is learned (the seed, worker count, checkpoint
# cadence, the env options derived from the rest) or what names the run (scenario,
# method). The reward (a method's alias sets it: ippo-shaped), the central critic and the
# settings of one algorithm are compared only between runs of one method
# (`METHOD_SETTINGS`); a setting the run's method or other settings make moot is left out
# (`_moot`).
NOT_TRAINING = ("scenario", "method", "seed", "workers", "checkpoint_every",
                "snapshot_every", "env_options")
METHOD_SETTINGS = {"nepo": ("nepo.",), "copo": ("lcf_",)}
"""Method -> the prefixes of the settings only its runs use."""
EVERY_METHOD_OWN = ("reward", "central_critic")
"""Settings each method has but compares only among its own runs."""
SETTING_LABELS = {"batch_size": "batch", "steps": "steps", "respawn_slots": "respawn",
                  "delay_done": "delay", "horizon": "horizon", "end_factor": "end factor",
                  "num_agents": "agents", "ppo.lr": "lr", "ppo.kl_coef": "KL",
                  "ppo.max_grad_norm": "grad clip", "reward": "reward",
                  "nepo.mi_coef": "MI coef", "nepo.mi_horizon": "MI horizon",
                  "nepo.marginal": "MI marginal", "ppo.precision": "precision"}
"""Short names of settings, in the order they are said; others by their dotted key."""
LEGACY_SETTINGS = {"respawn_slots": LEGACY_RESPAWN_SLOTS, "delay_done": 0,
                   "ppo.kl_coef": 0.0, "ppo.kl_target": 0.01, "ppo.grad_clip": "joint",
                   "lcf_gradient": "per-sample", "nepo.marginal": "conditional",
                   "ppo.precision": "fp32"}
"""What runs recorded before a setting existed did (as the trainer reads them on resume)."""
STALL_SINCE = "2026-12-16T16:33:28+00:00"
"""When the stall model became the default emotion model (peak-drop before): what a noisy
run that does not record its model ran, by its run.json ``created``."""
# The episodes.csv columns the nav tables need (drive's are `reports.metrics.REQUIRED_COLUMNS`).
NAV_EPISODE_COLUMNS = ("room_type", "success", "spl", "shortest_path")


# ---- one run ----------------------------------------------------------------------------
def open_run(path: str | Path, world: str | None = None) -> RunDir:
    """`RunDir.open`, refusing a run of another world than `world` (when given)."""
    run = RunDir.open(path)
    found = run.meta.get("world")
    if world is not None and found != world:
        raise RunDirError(f"{run.path} is a {found!r} run, not a {world} run")
    return run


@dataclass
class EpisodeRun:
    """A run directory and its episodes.csv, read and checked."""

    run: RunDir
    """The run directory (run.json: world, command, config, status)."""
    episodes: pd.DataFrame
    """episodes.csv: one row per agent-episode (drive) or per episode (nav)."""

    @property
    def path(self) -> Path:
        return self.run.path

    @property
    def config(self) -> dict[str, Any]:
        return self.run.config

    @property
    def status(self) -> str:
        return self.run.status

    def trajectories(self) -> pd.DataFrame:
        """trajectories.csv: sampled positions (drive: per agent; nav: where recorded)."""
        return self.run.read_table("trajectories.csv")


class DriveRun(EpisodeRun):
    """A drive run directory: episodes checked for the metrics, a positive horizon."""

    @property
    def horizon(self) -> int:
        return int(self.config["horizon"])

    def key(self, name: str) -> str:
        """The run's value of a grouping key; ``method`` falls back to ``policy``; the names
        of `ENV_SETTINGS` give `env_settings`' values."""
        cfg = self.config
        if name in ENV_SETTINGS:
            return self.env_settings()[name]
        if name == "method":
            value = cfg.get("method", cfg.get("policy"))
        else:
            value = cfg.get(name)
        return "-" if value is None else str(value)

    def source_key(self) -> tuple[str, Any] | None:
        """(recorded source_run, train_seed) of an evaluation; None for a rollout."""
        source = self.config.get("source_run")
        if self.run.meta.get("command") != "drive eval" or not source:
            return None
        return str(source), self.config.get("train_seed")

    def source_id(self) -> str:
        """The training run an evaluation evaluated, one string however its path was typed
        (relative, absolute, through a symlinked sweep root): the run holding the
        evaluation's folder (RUN/eval/NAME), else the recorded ``source_run``, resolved;
        "-" for a rollout. Evaluations of one policy pair by it (table 6.3's changes)."""
        if self.source_key() is None:
            return "-"
        holder = self.path.parent.parent
        if self.path.parent.name == "eval" and (holder / "run.json").is_file():
            return str(holder.resolve())
        return str(Path(str(self.config["source_run"])).resolve())

    def training_config(self) -> dict[str, Any] | None:
        """The training config of the policy an evaluation evaluated: the one it recorded,
        or (evaluations recorded before they did) that of the training run that holds its
        folder (RUN/eval/NAME), else its ``source_run``, whichever is that run (its
        scenario, method and seed); None for a rollout, or when none is found."""
        cfg = self.config
        if self.source_key() is None:
            return None
        if isinstance(cfg.get("training"), dict):
            return cfg["training"]
        for where in (self.path.parent.parent, Path(str(cfg["source_run"]))):
            try:
                run = RunDir.open(where)
            except RunDirError:
                continue
            trained = run.config
            if (run.meta.get("command") == TRAIN_COMMANDS["drive"]
                    and isinstance(trained, dict)
                    and all(trained.get(k) == cfg.get(k) for k in ("scenario", "method"))
                    and run.meta.get("seed") == cfg.get("train_seed")):
                return trained
        return None

    def env_settings(self) -> dict[str, str]:
        """The env settings that decide what a table's numbers mean (`ENV_SETTINGS`), as
        text; "-" where the run does not record one. An evaluation stores the resolved
        settings under ``env`` (older ones: overrides at the top, the training env's
        options under ``env_options``), a rollout its resolved env config at the top: the
        first value found wins."""
        sources = [self.config.get("env") or {}, self.config,
                   self.config.get("env_options") or {}]

        def find(name: str) -> Any:
            return next((s[name] for s in sources if s.get(name) is not None), None)

        horizon, factor = find("horizon"), find("end_factor")
        values = {"horizon": horizon,
                  "cut": None if factor is None else int(factor) * int(horizon),
                  "agents": find("num_agents"),
                  "irrational": find("irrational_fraction"),
                  "life_cap": find("life_cap"),
                  "respawn": find("respawn_slots") or LEGACY_RESPAWN_SLOTS,
                  # runs recorded before the option took ended agents out at once
                  "delay_done": find("delay_done") or 0,
                  # SUMO-driven traffic beside the agents (rollouts; 0 before the option)
                  "background": find("background_vehicles") or 0,
                  # moot without noise, so an eval with emotion off pairs with any model's
                  "emotion_model": (self._emotion_model(find("emotion_model"))
                                    if self.config.get("emotion", "off") != "off" else None),
                  # an eval's own keys (its env_options never hold them)
                  "checkpoint": self.config.get("checkpoint"),
                  "actions": self._actions()}
        return {k: "-" if v is None else str(v) for k, v in values.items()}

    def _emotion_model(self, recorded: str | None) -> str | None:
        """The recorded model, or the default of the day the run was made (`STALL_SINCE`)."""
        if recorded is not None:
            return recorded
        try:
            created = datetime.fromisoformat(str(self.run.meta.get("created")))
        except ValueError:
            return None
        if created.tzinfo is None:  # run.json writes UTC
            created = created.replace(tzinfo=UTC)
        return "stall" if created >= datetime.fromisoformat(STALL_SINCE) else "peak-drop"

    def _actions(self) -> str | None:
        """sample | mean for a learned policy's evaluation; None for a rollout."""
        flag = self.config.get("deterministic")
        return None if flag is None else ("mean" if flag else "sample")


class NavRun(EpisodeRun):
    """A nav run directory: episodes with the columns of `NAV_EPISODE_COLUMNS`."""


def load_drive_run(path: str | Path) -> DriveRun:
    """Open a drive run directory; `RunDirError` (a ValueError) with one line if unusable."""
    run = open_run(path, "drive")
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


def load_nav_run(path: str | Path) -> NavRun:
    """Open a nav run directory; `RunDirError` with one line if unusable."""
    run = open_run(path, "nav")
    episodes = run.read_table("episodes.csv")
    missing = set(NAV_EPISODE_COLUMNS) - set(episodes.columns)
    if missing:
        raise RunDirError(f"{run.path}/episodes.csv lacks columns {', '.join(sorted(missing))}")
    return NavRun(run, episodes)


def read_progress(path: str | Path, world: str, columns: Sequence[str]
                  ) -> tuple[RunDir, pd.DataFrame]:
    """A training run of `world` and its progress.csv, which must hold `columns`."""
    run = open_run(path)
    if run.meta.get("command") != TRAIN_COMMANDS[world]:
        raise RunDirError(f"{run.path} is not a {world} training run")
    progress = run.read_table("progress.csv")
    missing = [c for c in dict.fromkeys(columns) if c not in progress.columns]
    if missing:
        raise RunDirError(f"{run.path / 'progress.csv'} has no column "
                          f"{', '.join(map(repr, missing))}")
    return run, progress


# ---- training settings ------------------------------------------------------------------
def _flatten(cfg: dict, prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in cfg.items():
        if isinstance(value, dict):
            out.update(_flatten(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


def _text(value: Any) -> str:
    """A setting's value as text, numbers by value (0 and 0.0 are one setting)."""
    if value is None:
        return "default"
    if isinstance(value, bool) or not isinstance(value, int | float):
        return str(list(value) if isinstance(value, tuple) else value)
    return str(int(value)) if float(value).is_integer() else repr(float(value))


MOOT = ""
"""`training_settings`' value of a setting that changes nothing for its run."""


def _moot(key: str, flat: dict[str, Any], method: str) -> bool:
    """Settings that change nothing for this run: KL's target without a KL penalty, the
    clipping rule without clipping, the central critic for NePO (its critic reads SA)."""
    clip = flat.get("ppo.max_grad_norm")  # not recorded: the trainer's default, clipping
    return ((key == "ppo.kl_target" and not flat.get("ppo.kl_coef"))
            or (key == "ppo.grad_clip" and clip is not None and not clip > 0)
            or (key == "central_critic" and method == "nepo"))


def training_settings(cfg: dict, evaluated: dict | None = None
                      ) -> tuple[dict[str, str], dict[str, str]]:
    """A drive training config as (settings every method has, settings only its method
    uses): dotted key -> value as text, missing ones filled from `LEGACY_SETTINGS` (a
    setting neither recorded nor listed there is absent, and agrees with any value). With an
    evaluation's config (`evaluated`), ``steps`` is the budget of the policy it evaluated:
    the run's own, unless its checkpoint (the latest) had not reached it."""
    method = str(cfg.get("method"))
    flat = _flatten({k: v for k, v in cfg.items() if k not in NOT_TRAINING})
    # None: the legacy value where one is known, else the default in force ("default")
    flat = {**LEGACY_SETTINGS,
            **{k: v for k, v in flat.items() if v is not None or k not in LEGACY_SETTINGS}}
    done = (evaluated or {}).get("checkpoint_steps")
    if (done is not None and flat.get("steps") is not None and done < flat["steps"]
            and (evaluated or {}).get("checkpoint") != "best"):
        flat["steps"] = done
    own = METHOD_SETTINGS.get(method, ())
    every = {p for prefixes in METHOD_SETTINGS.values() for p in prefixes}
    shared, mine = {}, {}
    for key, value in flat.items():
        prefix = next((p for p in every if key.startswith(p)), None)
        # a moot setting says "" (`MOOT`): it agrees with any value
        text = MOOT if _moot(key, flat, method) else _text(value)
        if key in EVERY_METHOD_OWN or (prefix is not None and prefix in own):
            mine[key] = text
        elif prefix is None:
            shared[key] = text
    return shared, mine


def varying_settings(settings: Sequence[dict[str, str]]) -> list[str]:
    """The keys whose value differs between `settings` (a `MOOT` or absent one differs from
    none: a run recorded before a setting existed, unless `LEGACY_SETTINGS` says what it
    did), in the order of `SETTING_LABELS`, then the rest sorted."""
    keys = {k for s in settings for k in s}
    vary = [k for k in keys if len({s.get(k) for s in settings} - {MOOT, None}) > 1]
    order = list(SETTING_LABELS)
    return sorted(vary, key=lambda k: (order.index(k) if k in order else len(order), k))


def settings_text(settings: dict[str, str], keys: Sequence[str]) -> str:
    """"batch 2048, KL 0": `keys` of `settings` with their short names ("-": absent or
    moot)."""
    return ", ".join(f"{SETTING_LABELS.get(k, k)} {settings.get(k) or '-'}" for k in keys)


# ---- many runs --------------------------------------------------------------------------
@dataclass
class FoundRuns:
    """The run directories found, by world and role."""

    table: dict[str, list[Path]]
    """world -> runs whose episodes.csv gives table rows."""
    train: dict[str, list[Path]]
    """world -> training runs."""
    value_error: list[Path]
    """value_error.csv files (`oih nav value-error`) inside run directories."""
    thesis: str | None
    """The thesis table/figure id of the sweep(s), from ROOT/sweep.json."""

    def empty(self) -> bool:
        return not any(self.table.values()) and not any(self.train.values())


def _run_dirs(path: Path) -> Iterable[Path]:
    """Run directories in and under `path`; a sweep's in its trial order (the preset's)."""
    if (path / "run.json").is_file():
        yield path
    order = {t["name"]: i for i, t in enumerate(sweep_manifest(path).get("trials", []))
             if isinstance(t, dict) and "name" in t}
    found = [m.parent for m in path.rglob("run.json")
             if m.parent != path and not any(p.name.startswith(".") for p in m.parents)]
    yield from sorted(found, key=lambda d: (order.get(d.relative_to(path).parts[0], len(order)),
                                            str(d)))


def sweep_manifest(root: Path) -> dict:
    """ROOT/sweep.json as written by `oih sweep` ({} when there is none or it is unreadable)."""
    try:
        data = json.loads((Path(root) / "sweep.json").read_text())
    except (OSError, json.JSONDecodeError):
        return {}
    return data if isinstance(data, dict) else {}


def sweep_thesis(paths: Iterable[str | Path]) -> str | None:
    """The `thesis` id recorded in the sweep.json of the given roots (the first found)."""
    for p in paths:
        thesis = sweep_manifest(Path(p)).get("thesis")
        if thesis:
            return str(thesis)
    return None


def value_error_files(paths: Iterable[str | Path]) -> list[Path]:
    """value_error.csv files: the files given, then every one in or under the folders given."""
    paths = [Path(p) for p in paths]
    return ([p for p in paths if p.is_file()]
            + sorted(f for p in paths if p.is_dir() for f in p.rglob("value_error.csv")))


def find_runs(paths: Iterable[str | Path]) -> FoundRuns:
    """Every run directory in or under `paths` (sweep roots or run directories)."""
    paths = [Path(p) for p in paths]
    table: dict[str, list[Path]] = {"drive": [], "nav": []}
    train: dict[str, list[Path]] = {"drive": [], "nav": []}
    errors, seen = [], set()
    for path in paths:
        if not path.is_dir():
            raise RunDirError(f"{path} is not a folder")
        for run_dir in _run_dirs(path):
            if run_dir.resolve() in seen:
                continue
            seen.add(run_dir.resolve())
            try:
                run = open_run(run_dir)
            except RunDirError as exc:
                errors.append(str(exc))
                continue
            world, command = run.meta.get("world"), run.meta.get("command")
            if world in table and command in TABLE_COMMANDS[world]:
                if (run_dir / "episodes.csv").is_file():
                    table[world].append(run_dir)
            elif world in train and command == TRAIN_COMMANDS[world]:
                train[world].append(run_dir)
    found = FoundRuns(table, train, value_error_files(paths), sweep_thesis(paths))
    if found.empty():
        extra = f" ({errors[0]})" if errors else ""
        raise RunDirError(f"no run directories under {', '.join(map(str, paths))}{extra}")
    return found


def first_per_group(paths: Iterable[Path], key: Callable[[RunDir], Hashable]) -> list[Path]:
    """One run per group (the first given), e.g. one trajectory map per method."""
    seen, out = set(), []
    for p in paths:
        k = key(open_run(p))
        if k not in seen:
            seen.add(k)
            out.append(p)
    return out
