"""Evaluation of a trained driving policy into its own run directory.

The eval run's run.json carries the keys ``oih report drive`` groups by (scenario,
method, emotion, horizon), so ``oih report drive TRAIN/eval/*`` gives one row per
(scenario, method, emotion). The policy acts on its own observation only: the eval env
computes no critic-only features (NePO's execution is decentralised), and irrational agents
get emotion-driven noise per ``emotion``. Episode k is reset with seed + k. A CoPO actor
observes the checkpoint's mean LCF μ as (μ+1)/2 for every agent (run.json: ``lcf``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from algos.checkpoint import load_checkpoint
from algos.copo import LCFDistribution
from algos.drive.pool import WorkerPool
from algos.drive.workers import PolicySpec
from reports.records import RunDir, RunDirError

CHECKPOINTS = ("latest", "best")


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
    """latest | best."""
    workers: int = 1
    """Processes running episodes in parallel (0: in the calling process)."""
    deterministic: bool = True
    """Act with the mean action tanh(μ) instead of sampling."""
    trajectory_every: int = 5
    """Record positions every this many decisions (trajectories.csv, for oih drive plot)."""


def default_out(run_dir: Path, cfg: EvalConfig) -> Path:
    suffix = "" if cfg.checkpoint == "latest" else f"-{cfg.checkpoint}"
    return Path(run_dir) / "eval" / f"{cfg.emotion}{suffix}"


def evaluate(run_dir: str | Path, cfg: EvalConfig, out: str | Path | None = None, *,
             force: bool = False, on_episode: Callable[[int], None] | None = None) -> RunDir:
    from sumo_nets.config import EMOTION_MODES, DriveConfig

    if cfg.emotion not in EMOTION_MODES:
        raise ValueError(f"unknown emotion mode {cfg.emotion!r}; valid choices: "
                         f"{', '.join(EMOTION_MODES)}")
    if cfg.checkpoint not in CHECKPOINTS:
        raise ValueError(f"unknown checkpoint {cfg.checkpoint!r}; valid choices: "
                         f"{', '.join(CHECKPOINTS)}")
    if cfg.episodes <= 0:
        raise ValueError(f"episodes must be a positive number, got {cfg.episodes}")
    source = RunDir.open(run_dir)
    if source.meta.get("command") != "drive train":
        raise RunDirError(f"{run_dir} is not a drive training run")
    payload = load_checkpoint(source.path / "checkpoints" / f"{cfg.checkpoint}.pt")
    spec = PolicySpec(**{**payload["spec"], "hidden": tuple(payload["spec"]["hidden"])})
    train_cfg = payload["config"]
    # share_sa: the option of runs trained before the critic features moved to infos
    trained = {k: v for k, v in payload["env_options"].items() if k != "share_sa"}
    env_options: dict[str, Any] = {**trained, "central": "none", "emotion": cfg.emotion}
    if cfg.irrational_fraction is not None:
        env_options["irrational_fraction"] = cfg.irrational_fraction
    env_cfg = DriveConfig.from_options(**env_options)
    lcf = _lcf_of(payload, spec)
    out = Path(out) if out is not None else default_out(source.path, cfg)
    config = {"scenario": train_cfg["scenario"], "method": train_cfg["method"],
              "emotion": cfg.emotion, "horizon": env_cfg.horizon,
              "source_run": str(source.path), "train_seed": train_cfg["seed"],
              "checkpoint_update": payload["counters"]["update"],
              "checkpoint_steps": payload["counters"]["steps"], **asdict(cfg),
              "env_options": env_options}
    if spec.lcf_obs:
        config["lcf"] = lcf[0]  # the φ every agent observes (the trained mean)
    run = RunDir.create(out, world="drive", command="drive eval", config=config,
                        seed=cfg.seed, force=force)
    n_workers = min(cfg.workers, cfg.episodes)

    def kwargs_of(w: int) -> dict[str, Any]:
        return {"scenario": train_cfg["scenario"], "env_options": env_options, "spec": spec,
                "seed": cfg.seed, "worker": w}

    params = {k: v.numpy() for k, v in payload["model"].items()}
    pool = None
    try:
        with run.tracking():
            pool = WorkerPool(n_workers, kwargs_of)
            width = pool.size
            for start in range(0, cfg.episodes, width):
                ks = list(range(start, min(start + width, cfg.episodes)))
                seeds_of = [[cfg.seed + k] for k in ks] + [[] for _ in range(width - len(ks))]
                results = pool.episodes(params, seeds_of, cfg.deterministic, cfg.trajectory_every,
                                        lcf)
                for k, res in zip(ks, results, strict=False):
                    rows, traj = res[0]
                    run.append_rows("episodes.csv", [{"episode": k, **r} for r in rows])
                    run.append_rows("trajectories.csv", [{"episode": k, **t} for t in traj])
                    if on_episode is not None:
                        on_episode(k)
    finally:
        if pool is not None:
            pool.close()
    return run


def _lcf_of(payload: dict[str, Any], spec: PolicySpec) -> tuple[float, float]:
    """(μ, σ) of the checkpoint's LCF distribution when its actor observes the LCF (CoPO);
    the actor is then given μ (``Collector.run_episode``). (0, 0) otherwise."""
    if not spec.lcf_obs:
        return (0.0, 0.0)
    lcf = LCFDistribution()
    lcf.load_state_dict(payload["lcf"])
    return (float(lcf.mean.detach()), float(lcf.std.detach()))
