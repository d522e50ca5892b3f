"""Reference policies (random, oracle) and the episode loop that turns episodes into rows.

Rows are the nav `episodes.csv` columns: episode, room_type, scene, target, success, steps,
shortest_path, spl, return (plus split, setup, policy, start_state).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np

from navsim.catalog import ROOM_TYPES, TARGETS
from navsim.env import NavConfig, ObjectNavEnv
from navsim.episodes import Episode, fixed_episodes, sample_episode

POLICIES = ("random", "oracle")
# Salts that keep the seeded streams of one rollout seed apart: the training-episode
# draws, and each episode's policy.
TRAIN_LIST_SALT = 17
POLICY_SALT = 23


@dataclass
class RolloutConfig:
    """What `oih nav rollout` runs."""

    policy: str = "random"
    """Which policy acts: random | oracle."""
    episodes: int = 250
    """Episodes per room type (val/test: the first N of the fixed list)."""
    seed: int = 0
    """Seeds the policy and training-episode draws."""
    video: int = 0
    """Write a GIF of the first `video` episodes."""


def spl(success: bool, shortest: int, steps: int) -> float:
    """Success weighted by path length: S * L* / max(L, L*)."""
    return float(success) * shortest / max(steps, shortest)


def episode_list(env_cfg: NavConfig, n: int, seed: int) -> list[Episode]:
    """The episodes a rollout runs: fixed lists for val/test, seeded draws for train."""
    rooms = env_cfg.room_targets()
    if env_cfg.split != "train":
        out = []
        for room in rooms:
            eps = [
                e
                for e in fixed_episodes(env_cfg.split, room, env_cfg.distance,
                                        env_cfg.start_rule)
                if e.target in rooms[room] and e.scene in env_cfg.scene_indices
            ]
            out += eps[:n]
        return out
    rng = np.random.default_rng([seed, TRAIN_LIST_SALT])
    scenes = env_cfg.scene_indices
    return [
        sample_episode(rng, (room,), scenes, rooms, env_cfg.distance, env_cfg.start_rule)
        for room in rooms
        for _ in range(n)
    ]


def make_policy(name: str, env: ObjectNavEnv, seed: int | list[int]) -> Callable[[dict], int]:
    """A policy for one episode; `seed` seeds its random draws."""
    if name not in POLICIES:
        raise ValueError(f"unknown policy {name!r}; valid choices: {', '.join(POLICIES)}")
    if name == "oracle":
        return lambda obs: env.oracle_action()
    rng = np.random.default_rng(seed)
    return lambda obs: int(rng.integers(env.action_space.n))


def run_episodes(
    env_cfg: NavConfig,
    cfg: RolloutConfig,
    on_frame: Callable[[int, dict, dict], None] | None = None,
) -> Iterator[dict]:
    """Run the episodes; yield one row per episode. `on_frame(episode, obs, info)` sees
    every observation of the first `cfg.video` episodes."""
    env = ObjectNavEnv(env_cfg)
    make_policy(cfg.policy, env, 0)  # refuse an unknown policy before any work
    per_room: dict[str, int] = {}
    try:
        for i, ep in enumerate(episode_list(env_cfg, cfg.episodes, cfg.seed)):
            # an episode's draws depend on the seed, its room type and its rank in that
            # room's list only, so selecting other rooms never changes them
            k = per_room[ep.room_type] = per_room.get(ep.room_type, -1) + 1
            stream = [cfg.seed, POLICY_SALT, ROOM_TYPES.index(ep.room_type), k]
            policy = make_policy(cfg.policy, env, stream)
            obs, info = env.reset(seed=cfg.seed + i, options={"episode": ep})
            if on_frame and i < cfg.video:
                on_frame(i, obs, info)
            ret, steps = 0.0, 0
            while True:
                obs, r, term, trunc, info = env.step(policy(obs))
                ret, steps = ret + r, steps + 1
                if on_frame and i < cfg.video:
                    on_frame(i, obs, info)
                if term or trunc:
                    break
            yield {
                "episode": i,
                "room_type": ep.room_type,
                "scene": ep.scene,
                "target": ep.target,
                "success": int(info["success"]),
                "steps": steps,
                "shortest_path": info["shortest_path"],
                "spl": spl(info["success"], info["shortest_path"], steps),
                "return": round(ret, 4),
                "split": env_cfg.split,
                "setup": env_cfg.setup,
                "policy": cfg.policy,
                "start_state": ep.start_state,
            }
    finally:
        env.close()


__all__ = ["POLICIES", "RolloutConfig", "TARGETS", "episode_list", "run_episodes", "spl"]
