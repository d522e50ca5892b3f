"""Evaluation of a trained driving policy into its own run directory.

The eval run's run.json carries the keys ``oih report drive`` groups by (scenario,
method, emotion, and under ``env`` the resolved env settings: horizon, end_factor,
num_agents, irrational_fraction, life_cap, respawn_slots, delay_done), so ``oih report drive
TRAIN/eval/*`` gives one row per (scenario, method, emotion, settings). A table's protocol
can differ from the training run's: horizon, end_factor, num_agents, respawn_slots and
delay_done override the trained env's. The checkpoint evaluated and what chose it are
recorded (``checkpoint``, ``checkpoint_basis``, ``checkpoint_update``). The policy acts on
its own observation only: the eval env computes no critic-only features (NePO's execution
is decentralised), and irrational agents get emotion-driven noise per ``emotion``. Episode
k is reset with seed + k. A CoPO actor observes the checkpoint's mean LCF μ as (μ+1)/2 for
every agent (run.json: ``lcf``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from algos.checkpoint import load_checkpoint
from algos.copo import LCFDistribution
from algos.drive.pool import WorkerPool
from algos.drive.train import config_from_dict
from algos.drive.workers import PolicySpec
from reports.records import RunDir, RunDirError
from sumo_nets.config import LEGACY_RESPAWN_SLOTS

CHECKPOINTS = ("latest", "best")


def checkpoint_basis(cfg: EvalConfig) -> str:
    """What picked the evaluated checkpoint, recorded with the eval."""
    if cfg.checkpoint == "latest":
        return "the last checkpoint written by training"
    last = cfg.validation_seed + cfg.validation_episodes - 1
    return (f"validation: the highest success rate of the snapshots and latest.pt over "
            f"{cfg.validation_episodes} episodes (seeds {cfg.validation_seed}..{last}, "
            f"emotion off, this eval's env settings); ties go to the later update")


@dataclass
class EvalConfig:
    """An evaluation of a training run's checkpoint."""

    episodes: int = 20
    """Env episodes to run."""
    emotion: str = "off"
    """Emotion noise of irrational agents: off | obs | act | both."""
    irrational_fraction: float | None = None
    """Share of irrational agents (None: the training env's value)."""
    seed: int = 10_000
    """Seed of episode 0 (episode k uses seed + k); apart from training seeds."""
    checkpoint: str = "latest"
    """latest | best: the training run's snapshot (or latest.pt) with the highest success
    rate on a validation run (``validation_episodes`` episodes from ``validation_seed``,
    apart from the evaluation and training seeds; never the training return)."""
    validation_episodes: int = 3
    """Episodes per candidate of the validation run that picks ``best``."""
    validation_seed: int = 20_000
    """Seed of the validation run's episode 0 (episode k uses seed + k)."""
    horizon: int | None = None
    """Decisions during which agents respawn (None: the training env's)."""
    end_factor: int | None = None
    """Episode cut at end_factor x horizon decisions (None: the training env's)."""
    num_agents: int | None = None
    """Agents on the road (None: the training env's)."""
    life_cap: int | None = None
    """Decisions an agent may live before it times out (None: the training env's)."""
    respawn_slots: str | None = None
    """Where agents respawn, entry | any (None: the training env's)."""
    delay_done: int | None = None
    """Decisions an agent that ended without success stays stopped on the road (None: the
    training env's)."""
    emotion_model: str | None = None
    """How emotion follows SA, stall | peak-drop | sa-level (`sumo_nets.emotion`; None: the
    training env's). Moot when ``emotion`` is off."""
    workers: int = 1
    """Processes running episodes in parallel (0: in the calling process)."""
    deterministic: bool = False
    """Act with the mean action tanh(μ) instead of sampling. Sampling is the default: the
    thesis evaluates with sampled actions, as the CoPO reference does, and a policy whose
    spread grows in training (no entropy bonus, no KL penalty) can act far from its
    samples at its mean; runs evaluated before this default carry ``deterministic:
    true``."""
    trajectory_every: int = 5
    """Record positions every this many decisions (trajectories.csv, for oih drive plot)."""


def default_out(run_dir: Path, cfg: EvalConfig) -> Path:
    """RUN/eval/EMOTION, with a suffix for each env setting the evaluation overrides
    (-hN horizon, -efN end factor, -nN agents, -lifeN life cap, -irrX irrational
    fraction, -RULE respawn
    rule, -delayN delay_done, -MODEL emotion model), -mean for mean actions and -best for
    the validated checkpoint, so that an evaluation under another protocol never lands on
    (and is refused by, or with --force overwrites) another's folder."""
    parts = [("h", cfg.horizon), ("ef", cfg.end_factor), ("n", cfg.num_agents),
             ("life", cfg.life_cap), ("irr", cfg.irrational_fraction), ("", cfg.respawn_slots),
             ("delay", cfg.delay_done), ("", cfg.emotion_model)]
    suffix = "".join(f"-{tag}{value:g}" if isinstance(value, float) else f"-{tag}{value}"
                     for tag, value in parts if value is not None)
    suffix += "-mean" if cfg.deterministic else ""
    suffix += "" if cfg.checkpoint == "latest" else f"-{cfg.checkpoint}"
    return Path(run_dir) / "eval" / f"{cfg.emotion}{suffix}"


def evaluate(run_dir: str | Path, cfg: EvalConfig, out: str | Path | None = None, *,
             force: bool = False, on_episode: Callable[[int], None] | None = None) -> RunDir:
    from sumo_nets import resolve_config
    from sumo_nets.config import EMOTION_MODELS, EMOTION_MODES

    if cfg.emotion not in EMOTION_MODES:
        raise ValueError(f"unknown emotion mode {cfg.emotion!r}; valid choices: "
                         f"{', '.join(EMOTION_MODES)}")
    if cfg.emotion_model is not None and cfg.emotion_model not in EMOTION_MODELS:
        raise ValueError(f"unknown emotion model {cfg.emotion_model!r}; valid choices: "
                         f"{', '.join(EMOTION_MODELS)}")
    if cfg.emotion_model is not None and cfg.emotion == "off":
        # moot without noise: a second folder of the same evaluation would count twice
        raise ValueError("an emotion model needs an emotion mode (obs, act or both), not off")
    if cfg.checkpoint not in CHECKPOINTS:
        raise ValueError(f"unknown checkpoint {cfg.checkpoint!r}; valid choices: "
                         f"{', '.join(CHECKPOINTS)}")
    for name in ("episodes", "validation_episodes"):
        if getattr(cfg, name) <= 0:
            raise ValueError(f"{name} must be a positive number, got {getattr(cfg, name)}")
    source = RunDir.open(run_dir)
    if source.meta.get("command") != "drive train":
        raise RunDirError(f"{run_dir} is not a drive training run")
    payload = load_checkpoint(source.path / "checkpoints" / "latest.pt")
    spec = PolicySpec(**{**payload["spec"], "hidden": tuple(payload["spec"]["hidden"])})
    train_cfg = payload["config"]
    # share_sa: the option of runs trained before the critic features moved to infos
    trained = {k: v for k, v in payload["env_options"].items() if k != "share_sa"}
    trained.setdefault("respawn_slots", LEGACY_RESPAWN_SLOTS)
    env_options: dict[str, Any] = {**trained, "central": "none", "emotion": cfg.emotion}
    overrides = {"irrational_fraction": cfg.irrational_fraction, "horizon": cfg.horizon,
                 "end_factor": cfg.end_factor, "num_agents": cfg.num_agents,
                 "life_cap": cfg.life_cap, "respawn_slots": cfg.respawn_slots,
                 "delay_done": cfg.delay_done,
                 "emotion_model": cfg.emotion_model}
    env_options.update({k: v for k, v in overrides.items() if v is not None})
    env_cfg = resolve_config(train_cfg["scenario"], **env_options)
    out = Path(out) if out is not None else default_out(source.path, cfg)
    validation: list[dict] = []
    if cfg.checkpoint == "best":
        payload, validation = _validated(source.path, payload, spec, train_cfg["scenario"],
                                         env_options, cfg)
    lcf = _lcf_of(payload, spec)
    config = {"scenario": train_cfg["scenario"], "method": train_cfg["method"],
              "emotion": cfg.emotion, "source_run": str(source.path),
              "train_seed": train_cfg["seed"],
              "checkpoint_update": payload["counters"]["update"],
              "checkpoint_steps": payload["counters"]["steps"],
              "checkpoint_basis": checkpoint_basis(cfg), **asdict(cfg),
              # the evaluated checkpoint's training settings, as the trainer reads them:
              # tables keep policies trained differently apart (reports.runs)
              "training": asdict(config_from_dict(payload["config"])),
              # after asdict: its horizon is the override (None when the training env's)
              "horizon": env_cfg.horizon, "env_options": env_options,
              # the settings in force, resolved: what a table's rows are grouped by
              "env": {"horizon": env_cfg.horizon, "end_factor": env_cfg.end_factor,
                      "num_agents": env_cfg.num_agents,
                      "irrational_fraction": env_cfg.irrational_fraction,
                      "life_cap": env_cfg.agent_life, "respawn_slots": env_cfg.respawn_slots,
                      "delay_done": env_cfg.delay_done,
                      "emotion_model": env_cfg.emotion_model,
                      "step_length": env_cfg.step_length,
                      "decision_repeat": env_cfg.decision_repeat}}
    if spec.lcf_obs:
        config["lcf"] = lcf[0]  # the φ every agent observes (the trained mean)
    run = RunDir.create(out, world="drive", command="drive eval", config=config,
                        seed=cfg.seed, force=force)
    if validation:
        run.append_rows("validation.csv", validation)
    with run.tracking():
        def record(k: int, rows: list[dict], traj: list[dict]) -> None:
            run.append_rows("episodes.csv", [{"episode": k, **r} for r in rows])
            run.append_rows("trajectories.csv", [{"episode": k, **t} for t in traj])
            if on_episode is not None:
                on_episode(k)

        _run_episodes(train_cfg["scenario"], env_options, spec, payload, lcf,
                      [cfg.seed + k for k in range(cfg.episodes)], cfg, record,
                      cfg.trajectory_every)
    return run


def _run_episodes(scenario: str, env_options: dict[str, Any], spec: PolicySpec,
                  payload: dict[str, Any], lcf: tuple[float, float], seeds: list[int],
                  cfg: EvalConfig, record: Callable[[int, list[dict], list[dict]], None],
                  trajectory_every: int) -> None:
    """Episodes at ``seeds`` (``cfg.workers`` processes); ``record(k, rows, trajectory)``
    receives episode k's records, in order."""
    n_workers = min(cfg.workers, len(seeds))

    def kwargs_of(w: int) -> dict[str, Any]:
        return {"scenario": scenario, "env_options": env_options, "spec": spec,
                "seed": cfg.seed, "worker": w}

    params = {k: v.numpy() for k, v in payload["model"].items()}
    pool = WorkerPool(n_workers, kwargs_of)
    try:
        width = pool.size
        for start in range(0, len(seeds), width):
            ks = list(range(start, min(start + width, len(seeds))))
            seeds_of = [[seeds[k]] for k in ks] + [[] for _ in range(width - len(ks))]
            results = pool.episodes(params, seeds_of, cfg.deterministic, trajectory_every, lcf)
            for k, res in zip(ks, results, strict=False):
                record(k, *res[0])
    finally:
        pool.close()


def candidates(run_dir: Path, latest: dict[str, Any]) -> list[tuple[str, dict[str, Any]]]:
    """(name, payload) of the snapshots and latest.pt, by update; a snapshot of the same
    update as latest.pt is the same policy and is left out."""
    out = []
    for path in sorted((run_dir / "checkpoints" / "snapshots").glob("update-*.pt")):
        snap = load_checkpoint(path)
        if snap["counters"]["update"] != latest["counters"]["update"]:
            out.append((f"snapshots/{path.name}", snap))
    out.append(("latest.pt", latest))
    return sorted(out, key=lambda c: c[1]["counters"]["update"])


def _validated(run_dir: Path, latest: dict[str, Any], spec: PolicySpec, scenario: str,
               env_options: dict[str, Any], cfg: EvalConfig
               ) -> tuple[dict[str, Any], list[dict]]:
    """The candidate with the highest validation success rate (pooled over the agents of
    ``cfg.validation_episodes`` episodes, emotion off), and one validation.csv row per
    candidate."""
    options = {**env_options, "emotion": "off"}
    seeds = [cfg.validation_seed + k for k in range(cfg.validation_episodes)]
    rows, best, best_score = [], latest, -1.0
    for name, payload in candidates(run_dir, latest):
        agents: list[dict] = []
        _run_episodes(scenario, options, spec, payload, _lcf_of(payload, spec), seeds, cfg,
                      lambda _k, r, _t, sink=agents.extend: sink(r), 0)
        outcomes = [a["outcome"] for a in agents]
        score = outcomes.count("success") / len(outcomes) if outcomes else 0.0
        rows.append({"checkpoint": name, "update": payload["counters"]["update"],
                     "steps": payload["counters"]["steps"], "agents": len(outcomes),
                     "success_rate": score,
                     "crash_rate": outcomes.count("crash") / max(len(outcomes), 1),
                     "mean_return": (sum(a["return"] for a in agents) / len(agents)
                                     if agents else float("nan"))})
        if score >= best_score:  # candidates go by update: ties go to the later one
            best, best_score = payload, score
    for row in rows:
        row["chosen"] = row["update"] == best["counters"]["update"]
    return best, rows


def _lcf_of(payload: dict[str, Any], spec: PolicySpec) -> tuple[float, float]:
    """(μ, σ) of the checkpoint's LCF distribution when its actor observes the LCF (CoPO);
    the actor is then given μ (``Collector.run_episode``). (0, 0) otherwise."""
    if not spec.lcf_obs:
        return (0.0, 0.0)
    lcf = LCFDistribution()
    lcf.load_state_dict(payload["lcf"])
    return lcf.params()
