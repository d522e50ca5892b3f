"""Evaluation of a trained navigation agent on the fixed val/test episodes, and the
value-estimation error study (thesis figure 4.3).

Every method acts by sampling its policy with a generator seeded per (seed, room type,
rank of the episode in that room's list), so two evaluations of one checkpoint agree and
methods see the same episodes. SAVN adapts during evaluation too (first order), as at
test time in the thesis; ForeSI imagines its sub-goal without noise.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch

from algos.checkpoint import CheckpointError, load_checkpoint
from algos.nav.config import A3CParams, NavEvalConfig, config_from_dict
from algos.nav.episode import random_episode, run_episode
from algos.nav.model import NavNet, build_model
from navsim.catalog import ROOM_TYPES
from navsim.env import NavConfig, ObjectNavEnv
from navsim.rollout import episode_list, spl
from reports.records import RunDir, RunDirError

CHECKPOINTS = ("best", "latest")
# Keeps the action stream of an evaluated episode apart from the rollout policies' streams.
EVAL_ACTION_SALT = 29


def _episodes(env_options: dict[str, Any], n: int):
    return episode_list(NavConfig(**env_options), n, 0)


def evaluate_model(model: NavNet | None, env_options: dict[str, Any], episodes: int, *,
                   seed: int, hp: A3CParams, greedy: bool = False, values: bool = False,
                   on_episode: Callable[[int], None] | None = None) -> list[dict[str, Any]]:
    """One row per episode (the nav episodes.csv columns); `values` adds per-step V and rewards."""
    torch.set_num_threads(1)  # batch-1 steps: more threads only contend (measured 100x slower)
    env, eps = _env_and_episodes(env_options, episodes)
    try:
        return _rows(model, env, eps, seed, hp, greedy, values, on_episode)
    finally:
        env.close()


def _rows(model, env, eps, seed, hp, greedy, values, on_episode):
    torch.set_num_threads(1)  # batch-1 steps: more threads only contend (measured 100x slower)
    rows, per_room = [], {}
    was_training = model.training if model is not None else False
    if model is not None:
        model.eval()
    try:
        for i, ep in enumerate(eps):
            k = per_room[ep.room_type] = per_room.get(ep.room_type, -1) + 1
            stream = [seed, EVAL_ACTION_SALT, ROOM_TYPES.index(ep.room_type), k]
            rng = torch.Generator().manual_seed(
                int(np.random.SeedSequence(stream).generate_state(1)[0]))
            obs, info = env.reset(seed=seed + i, options={"episode": ep})
            if model is None:
                e = random_episode(env, rng)
            else:
                e = run_episode(model, env, obs, info, rng, hp, train=False, greedy=greedy,
                                values=values)
            out = {"success": e.success, "steps": e.steps, "return": e.reward,
                   "values": e.values, "rewards": e.rewards}
            row = {"episode": i, "room_type": ep.room_type, "scene": ep.scene,
                   "target": ep.target, "success": int(out["success"]), "steps": out["steps"],
                   "shortest_path": info["shortest_path"],
                   "spl": spl(out["success"], info["shortest_path"], out["steps"]),
                   "return": round(float(out["return"]), 4), "start_state": ep.start_state}
            if values:
                row["values"], row["rewards"] = out.get("values"), out.get("rewards")
            rows.append(row)
            if on_episode:
                on_episode(i)
    finally:
        if model is not None and was_training:
            model.train()
    return rows


def load_run_model(run_dir: str | Path, checkpoint: str = "best"):
    """(model or None for random, training config dict, the checkpoint used)."""
    if checkpoint not in CHECKPOINTS:
        raise ValueError(f"unknown checkpoint {checkpoint!r}; valid choices: "
                         f"{', '.join(CHECKPOINTS)}")
    run = RunDir.open(run_dir)
    if run.meta.get("command") != "nav train":
        raise RunDirError(f"{run_dir} is not a nav training run")
    cfg = config_from_dict(run.config)
    folder = Path(run_dir) / "checkpoints"
    name = checkpoint if (folder / f"{checkpoint}.pt").is_file() or checkpoint == "latest" \
        else "latest"
    payload = load_checkpoint(folder / f"{name}.pt")
    model = build_model(cfg.method, cfg.prior_path(), cfg.seed)
    if model is not None:
        try:
            model.load_state_dict(payload["model"])
        except (RuntimeError, KeyError) as exc:
            raise CheckpointError(f"checkpoint {folder / name}.pt does not fit method "
                                  f"{cfg.method}: {exc}") from None
    return model, cfg, name


def evaluate(run_dir: str | Path, cfg: NavEvalConfig, out: str | Path | None = None, *,
             force: bool = False, on_episode: Callable[[int], None] | None = None) -> RunDir:
    """Run the fixed episodes of `cfg.split` and write the run directory (default
    RUN_DIR/eval/<split>) that `oih report nav` reads."""
    if cfg.split not in ("val", "test"):
        raise ValueError(f"evaluation split must be val or test, got {cfg.split!r}")
    if cfg.episodes <= 0:
        raise ValueError(f"episodes must be a positive number, got {cfg.episodes}")
    model, tcfg, used = load_run_model(run_dir, cfg.checkpoint)
    if cfg.seed is None:  # seeds of a method differ in their actions, random ones included
        cfg = replace(cfg, seed=tcfg.seed)
    env_options = {**tcfg.env_options(cfg.split), "scenes": cfg.scenes,
                   "start_rule": cfg.start_rule or tcfg.start_rule}
    env, eps = _env_and_episodes(env_options, cfg.episodes)
    out = Path(out) if out else Path(run_dir) / "eval" / cfg.split
    run = RunDir.create(out, world="nav", command="nav eval", seed=cfg.seed, force=force,
                        config={"method": tcfg.method, "env": env_options, "eval": asdict(cfg),
                                "checkpoint": used, "train_run": str(run_dir)})
    with run.tracking():
        try:
            rows = _rows(model, env, eps, cfg.seed, tcfg.hp, cfg.greedy, False, on_episode)
        finally:
            env.close()
        run.append_rows("episodes.csv", [{**r, "split": cfg.split, "setup": tcfg.setup,
                                          "method": tcfg.method} for r in rows])
    return run


def _env_and_episodes(env_options: dict[str, Any], n: int):
    env = ObjectNavEnv(**env_options)
    return env, _episodes(env_options, n)


def discounted_returns(rewards: list[float], gamma: float) -> np.ndarray:
    """G_t = Σ_k γ^k r_{t+k} over the rest of the episode."""
    out = np.zeros(len(rewards))
    g = 0.0
    for t in range(len(rewards) - 1, -1, -1):
        g = rewards[t] + gamma * g
        out[t] = g
    return out


def value_error(run_dir: str | Path, episodes: int = 250, checkpoint: str = "best",
                seed: int = 0, on_episode: Callable[[int], None] | None = None,
                scenes: tuple[int, ...] | None = None, min_trajectories: int = 1000):
    """Per-step |V(s_t) − G_t| over the test episodes (figure 4.3): a DataFrame with
    step, mean_error, std_error, n, mean_value, mean_return, method. The episode list is
    played again with new action seeds until there are `min_trajectories` trajectories
    (the fixed list holds 250 per room type)."""
    import pandas as pd

    model, tcfg, _ = load_run_model(run_dir, checkpoint)
    if model is None:
        raise ValueError("the random baseline has no critic to measure")
    env_options = {**tcfg.env_options("test"), "scenes": scenes}
    env, eps = _env_and_episodes(env_options, episodes)
    rows = []
    try:
        while not rows or len(rows) < min_trajectories:
            rows += _rows(model, env, eps, seed + len(rows), tcfg.hp, False, True, on_episode)
    finally:
        env.close()
    per_step: dict[int, list[tuple[float, float]]] = {}
    for r in rows:
        G = discounted_returns(r["rewards"], tcfg.hp.gamma)
        for t, (v, g) in enumerate(zip(r["values"], G, strict=True)):
            per_step.setdefault(t, []).append((float(v), float(g)))
    table = []
    for t in sorted(per_step):
        v, g = np.array(per_step[t]).T
        err = np.abs(v - g)
        table.append({"step": t, "mean_error": err.mean(), "std_error": err.std(),
                      "n": len(err), "mean_value": v.mean(), "mean_return": g.mean(),
                      "method": tcfg.method})
    return pd.DataFrame(table), len(rows)
