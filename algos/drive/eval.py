"""Evaluation of a trained driving policy into its own run directory.

The eval run's run.json carries the keys ``oih report drive`` groups by (scenario,
method, emotion, and under ``env`` the resolved env settings: horizon, end_factor,
num_agents, irrational_fraction, life_cap), so ``oih report drive TRAIN/eval/*`` gives one
row per (scenario, method, emotion, settings). A table's protocol can differ from the
training run's: horizon, end_factor and num_agents override the trained env's. The
checkpoint evaluated and what chose it are recorded (``checkpoint``,
``checkpoint_basis``, ``checkpoint_update``). The policy acts on its own observation
only: the eval env computes no critic-only features (NePO's execution is decentralised),
and irrational agents get emotion-driven noise per ``emotion``. Episode k is reset with
seed + k. A CoPO actor observes the checkpoint's mean LCF μ as (μ+1)/2 for every agent
(run.json: ``lcf``).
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
# What picked each checkpoint, recorded with the eval: best.pt is written by training when
# its recent training return improves; there is no separate validation run yet.
CHECKPOINT_BASIS = {"latest": "the last checkpoint written by training",
                    "best": "the best recent training return (not a validation run)"}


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
    """latest | best (best.pt: the best recent training return, `CHECKPOINT_BASIS`)."""
    horizon: int | None = None
    """Decisions during which agents respawn (None: the training env's)."""
    end_factor: int | None = None
    """Episode cut at end_factor x horizon decisions (None: the training env's)."""
    num_agents: int | None = None
    """Agents on the road (None: the training env's)."""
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
    from sumo_nets import resolve_config
    from sumo_nets.config import EMOTION_MODES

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
    overrides = {"irrational_fraction": cfg.irrational_fraction, "horizon": cfg.horizon,
                 "end_factor": cfg.end_factor, "num_agents": cfg.num_agents}
    env_options.update({k: v for k, v in overrides.items() if v is not None})
    env_cfg = resolve_config(train_cfg["scenario"], **env_options)
    lcf = _lcf_of(payload, spec)
    out = Path(out) if out is not None else default_out(source.path, cfg)
    config = {"scenario": train_cfg["scenario"], "method": train_cfg["method"],
              "emotion": cfg.emotion, "source_run": str(source.path),
              "train_seed": train_cfg["seed"],
              "checkpoint_update": payload["counters"]["update"],
              "checkpoint_steps": payload["counters"]["steps"],
              "checkpoint_basis": CHECKPOINT_BASIS[cfg.checkpoint], **asdict(cfg),
              # after asdict: its horizon is the override (None when the training env's)
              "horizon": env_cfg.horizon, "env_options": env_options,
              # the settings in force, resolved: what a table's rows are grouped by
              "env": {"horizon": env_cfg.horizon, "end_factor": env_cfg.end_factor,
                      "num_agents": env_cfg.num_agents,
                      "irrational_fraction": env_cfg.irrational_fraction,
                      "life_cap": env_cfg.agent_life, "step_length": env_cfg.step_length,
                      "decision_repeat": env_cfg.decision_repeat}}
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
    return lcf.params()
