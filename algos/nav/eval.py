"""Evaluation of a trained navigation agent on the fixed val/test episodes, and the
value-estimation error study (thesis figure 4.3).

Episodes run batched (`EVAL_ENVS` at once on a `VecNavEnv`, one forward per step), and
every episode samples its actions from its own generator seeded per (seed, room type,
rank of the episode in that room's list), so two evaluations of one checkpoint agree,
whatever the batch, and methods see the same episodes. SAVN adapts during evaluation too
(first order), as at test time in the thesis. ForeSI imagines its sub-goal with the
noise its policy was trained with at the checkpoint (σ² of eq 5.7 from the training
success rate, the model's ``noise_sigma2``): the thesis applies eq 5.6 whenever the policy
acts and gives no noise-free test mode, and a policy trained on noisy sub-goals would see
inputs at test time it never saw in training.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch

from algos.checkpoint import CheckpointError, load_checkpoint
from algos.nav.acting import Agent
from algos.nav.collect import sample
from algos.nav.config import A3CParams, NavEvalConfig, config_from_dict
from algos.nav.episode import random_episode
from algos.nav.model import FEATURES, NavNet, build_model
from algos.nav.vecenv import VecNavEnv
from navsim.catalog import ROOM_TYPES
from navsim.env import NavConfig, ObjectNavEnv
from navsim.rollout import episode_list, spl
from reports.records import RunDir, RunDirError

CHECKPOINTS = ("best", "latest")
# Keeps the action stream of an evaluated episode apart from the rollout policies' streams.
EVAL_ACTION_SALT = 29
EVAL_ENVS = 16  # episodes evaluated at once


def _episodes(env_options: dict[str, Any], n: int):
    return episode_list(NavConfig(**env_options), n, 0)


def evaluate_model(model: NavNet | None, env_options: dict[str, Any], episodes: int, *,
                   seed: int, hp: A3CParams, greedy: bool = False, values: bool = False,
                   on_episode: Callable[[int], None] | None = None, envs: int = EVAL_ENVS,
                   sigma2: float = 0.0) -> list[dict[str, Any]]:
    """One row per episode (the nav episodes.csv columns); `values` adds per-step V and
    rewards. `envs` episodes run at once (the rows do not depend on it)."""
    return _rows(model, env_options, _episodes(env_options, episodes), seed, hp, greedy,
                 values, on_episode, envs, sigma2)


def _stream(seed: int, room: str, k: int) -> torch.Generator:
    """The action (and ForeSI noise) stream of the k-th episode of `room`'s list."""
    stream = [seed, EVAL_ACTION_SALT, ROOM_TYPES.index(room), k]
    return torch.Generator().manual_seed(int(np.random.SeedSequence(stream).generate_state(1)[0]))


def _rows(model, env_options, eps, seed, hp, greedy, values, on_episode, envs=EVAL_ENVS,
          sigma2=0.0):
    torch.set_num_threads(1)
    if model is None:
        return _random_rows(env_options, eps, seed, on_episode)
    was_training = model.training
    model.eval()
    try:
        with torch.no_grad():
            rows = _play(model, env_options, eps, seed, hp, greedy, values, on_episode,
                         max(1, min(envs, len(eps))), sigma2)
    finally:
        if was_training:
            model.train()
    return sorted(rows, key=lambda r: r["episode"])


def _play(model, env_options, eps, seed, hp, greedy, values, on_episode, n, sigma2):
    """The episodes of `eps` on n slots of a `VecNavEnv`: a slot takes the next episode of
    the list when its episode ends; each episode samples from its own stream."""
    vec = VecNavEnv(env_options, n)
    agent = Agent(model, n, hp, train=False, sigma2=sigma2)
    dev = agent.device
    per_room: dict[str, int] = {}
    slot_ep: list[int] = [-1] * n
    streams: list[torch.Generator | None] = [None] * n
    trace: list[dict] = [{} for _ in range(n)]
    rows, nxt = [], 0

    def assign(slot):
        nonlocal nxt
        if nxt >= len(eps):
            vec.idle(slot)
            slot_ep[slot] = -1
            return
        ep = eps[nxt]
        k = per_room[ep.room_type] = per_room.get(ep.room_type, -1) + 1
        streams[slot] = _stream(seed, ep.room_type, k)
        vec.assign(slot, ep, seed=seed + nxt)
        slot_ep[slot] = nxt
        trace[slot] = {"h": [], "f": [], "rewards": []}
        nxt += 1

    for slot in range(n):
        assign(slot)
    try:
        while vec.active.any():
            f = torch.from_numpy(vec.features).to(dev)
            target = torch.from_numpy(vec.targets).to(dev)
            starts = torch.from_numpy(vec.first & vec.active).to(dev)
            noise = None
            if agent.foresi:  # η of a sub-goal comes before that step's action draw
                noise = torch.zeros(n, agent.noise_width)
                for i in np.flatnonzero(agent.imagines(starts).cpu().numpy() & vec.active):
                    noise[i] = torch.randn(agent.noise_width, generator=streams[i])
            h, logits, _ = agent.step(f, target, starts, noise)
            if greedy:
                a = logits.argmax(1)
            else:
                u = torch.zeros(n)
                for i in np.flatnonzero(vec.active):
                    u[i] = torch.rand((), generator=streams[i])
                a = sample(logits, u)
            active = vec.active.copy()
            if values:
                for i in np.flatnonzero(active):
                    trace[i]["h"].append(h[i].cpu())
                    trace[i]["f"].append(f[i].cpu())
            rewards, done, ended = vec.step_no_reset(a.cpu().numpy())
            for i in np.flatnonzero(active):
                trace[i]["rewards"].append(float(rewards[i]))
            agent.acted(a, torch.from_numpy(done | ~active).to(dev))
            for e in ended:
                rows.append(_row(model, eps, slot_ep[e.env], e, trace[e.env], values))
                if on_episode:
                    on_episode(slot_ep[e.env])
                assign(e.env)
    finally:
        vec.close()
    return rows


def _row(model, eps, index, end, trace, values) -> dict[str, Any]:
    ep, info = eps[index], end.info
    row = {"episode": index, "room_type": ep.room_type, "scene": ep.scene,
           "target": ep.target, "success": int(info["success"]), "steps": end.steps,
           "shortest_path": info["shortest_path"],
           "spl": spl(bool(info["success"]), info["shortest_path"], end.steps),
           "return": round(float(end.reward), 4), "start_state": ep.start_state}
    if values:
        H = torch.stack(trace["h"]).to(model.device)
        if "foresi" in model.parts:
            v, _ = model.attention.forward_all(H)
        else:
            v = model.values(H, torch.stack(trace["f"]).to(model.device))
        row["values"], row["rewards"] = v.cpu().numpy(), trace["rewards"]
    return row


def _random_rows(env_options, eps, seed, on_episode):
    env = ObjectNavEnv(**env_options)
    rows, per_room = [], {}
    try:
        for i, ep in enumerate(eps):
            k = per_room[ep.room_type] = per_room.get(ep.room_type, -1) + 1
            env.reset(seed=seed + i, options={"episode": ep})
            e = random_episode(env, _stream(seed, ep.room_type, k))
            rows.append({"episode": i, "room_type": ep.room_type, "scene": ep.scene,
                         "target": ep.target, "success": int(e.success), "steps": e.steps,
                         "shortest_path": e.shortest, "spl": spl(e.success, e.shortest, e.steps),
                         "return": round(float(e.reward), 4), "start_state": ep.start_state})
            if on_episode:
                on_episode(i)
    finally:
        env.close()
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
    model = build_model(cfg.method, cfg.prior_path(), cfg.seed,
                        tuple(payload.get("feature_shape", (FEATURES,))))
    if model is not None:
        try:
            model.load_state_dict(payload["model"])
        except (RuntimeError, KeyError) as exc:
            raise CheckpointError(f"checkpoint {folder / name}.pt does not fit method "
                                  f"{cfg.method}: {exc}") from None
    return model, cfg, name


def _sigma2(model) -> float:
    """ForeSI: the σ² the policy was trained with at its checkpoint (0 otherwise)."""
    return float(model.noise_sigma2) if model is not None and "foresi" in model.parts else 0.0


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
    ObjectNavEnv(**env_options).close()  # a missing cache fails before anything is written
    eps = _episodes(env_options, cfg.episodes)
    out = Path(out) if out else Path(run_dir) / "eval" / cfg.split
    run = RunDir.create(out, world="nav", command="nav eval", seed=cfg.seed, force=force,
                        config={"method": tcfg.method, "env": env_options, "eval": asdict(cfg),
                                "checkpoint": used, "train_run": str(run_dir),
                                "sigma2": _sigma2(model)})
    with run.tracking():
        rows = _rows(model, env_options, eps, cfg.seed, tcfg.hp, cfg.greedy, False, on_episode,
                     sigma2=_sigma2(model))
        run.append_rows("episodes.csv", [{**r, "split": cfg.split, "setup": tcfg.setup,
                                          "method": tcfg.method} for r in rows])
    return run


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
    eps = _episodes(env_options, episodes)
    rows = []
    while not rows or len(rows) < min_trajectories:
        rows += _rows(model, env_options, eps, seed + len(rows), tcfg.hp, False, True,
                      on_episode, sigma2=_sigma2(model))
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
