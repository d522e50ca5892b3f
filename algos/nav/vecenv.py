"""`VecNavEnv`: n cached `ObjectNavEnv`s stepped together, so the agent makes one batched
forward per step for all of them.

Each env resets itself when its episode ends (the next observation is then the new
episode's first); what the ended episode produced is returned as an `EpisodeEnd` (the
info of its last step, and on truncation the observation after the last action, which
the value bootstrap needs). Training envs draw their episodes from their own seeded
streams; evaluation hands each slot the next episode of a fixed list (`assign`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from navsim.env import NavConfig, ObjectNavEnv


@dataclass
class EpisodeEnd:
    """One finished episode of slot `env`."""

    env: int
    """The slot it ran in."""
    info: dict
    """The env's info on the last step (success, shortest_path, room_type, ...)."""
    steps: int
    """Actions taken, the final Stop included."""
    reward: float
    """Undiscounted return."""
    truncated: bool
    """Ended by the step limit (not by Stop)."""
    final_features: np.ndarray | None
    """Truncated: the features of the state after the last action (for V(s_T))."""


def feature_shape(options: dict[str, Any]) -> tuple[int, ...]:
    """The shape of the cache's features (a vector today; a (C, H, W) map when the cache
    stores one)."""
    env = ObjectNavEnv(NavConfig(**options))
    try:
        return _features_shape(env)
    finally:
        env.close()


def _features_shape(env: ObjectNavEnv) -> tuple[int, ...]:
    space = env.observation_space.spaces.get("features")
    if space is None:
        raise ValueError("training needs a cache with encoder features (this one has none); "
                         "build it with `oih nav cache build --encoder ...`")
    return tuple(space.shape)


class VecNavEnv:
    """n envs of one `NavConfig`, stepped with one action each (see the module docstring)."""

    def __init__(self, options: dict[str, Any], n: int, seeds: list[int] | None = None):
        if n < 1:
            raise ValueError(f"need at least one env, got {n}")
        self.envs = [ObjectNavEnv(NavConfig(**options)) for _ in range(n)]
        self.n = n
        self.feature_shape = _features_shape(self.envs[0])
        self._raw: np.ndarray | None = None  # the slots' features, the cache's dtype
        self._features: np.ndarray | None = None  # their float32 cast, made when read
        self.targets = np.zeros(n, np.int64)
        self.first = np.ones(n, bool)  # the slot's current observation starts an episode
        self.active = np.zeros(n, bool)
        self._steps = np.zeros(n, np.int64)
        self._return = np.zeros(n, np.float64)
        self.info: list[dict | None] = [None] * n
        if seeds is not None:
            for i in range(n):
                self._start(i, self.envs[i].begin(seed=int(seeds[i])))

    @property
    def features(self) -> np.ndarray:
        """Every slot's current features [n, ...], float32. A new array after every change,
        so what a caller took of an earlier observation never changes; the cached float16
        rows are cast together, once per read (one cast per env costs more than the env
        step)."""
        if self._raw is None:  # no slot has started an episode yet
            return np.zeros((self.n, *self.feature_shape), np.float32)
        if self._features is None:
            self._features = torch.from_numpy(self._raw).to(torch.float32, copy=True).numpy()
        return self._features

    def _start(self, i: int, info: dict) -> None:
        self._observe(i)
        self.info[i] = info
        self.first[i], self.active[i] = True, True
        self._steps[i], self._return[i] = 0, 0.0

    def _observe(self, i: int) -> None:
        env = self.envs[i]
        raw = env.raw_features()
        if self._raw is None:
            self._raw = np.zeros((self.n, *self.feature_shape), raw.dtype)
        self._raw[i] = raw
        self._features = None
        self.targets[i] = env.target_index

    def assign(self, i: int, episode, seed: int) -> None:
        """Start slot i on a given episode (evaluation's fixed lists; call it after a step,
        before the observation is read)."""
        self._start(i, self.envs[i].begin(seed=seed, options={"episode": episode}))

    def restart(self, i: int) -> None:
        """Start slot i's next training episode (after `step_no_reset` ended one)."""
        self._start(i, self.envs[i].begin())

    def idle(self, i: int) -> None:
        """Slot i takes no further episodes (its actions are ignored)."""
        self.active[i] = False

    def step(self, actions) -> tuple[np.ndarray, np.ndarray, list[EpisodeEnd]]:
        """Act in every active slot: (rewards, done flags, the episodes that ended); a slot
        whose episode ended starts its next one at once. `step_no_reset` leaves it waiting
        for `restart`, `assign` or `idle`."""
        return self._step(actions, auto_reset=True)

    def step_no_reset(self, actions):
        return self._step(actions, auto_reset=False)

    def _step(self, actions, auto_reset: bool):
        # a new array each step: what a caller took of the last observation never changes
        self.targets = self.targets.copy()
        rewards = np.zeros(self.n, np.float32)
        done = np.zeros(self.n, bool)
        ended: list[EpisodeEnd] = []
        self.first[:] = False
        for i in np.flatnonzero(self.active):
            env = self.envs[i]
            r, term, trunc, info = env.advance(int(actions[i]))
            rewards[i] = r
            self._steps[i] += 1
            self._return[i] += r
            self.info[i] = info
            if term or trunc:
                done[i] = True
                ended.append(EpisodeEnd(int(i), info, int(self._steps[i]),
                                        float(self._return[i]), bool(trunc),
                                        np.asarray(env.raw_features(), np.float32)
                                        if trunc else None))
                if auto_reset:
                    self._start(i, env.begin())
                else:
                    self.active[i] = False
            else:
                self._observe(i)
        return rewards, done, ended

    def close(self) -> None:
        for env in self.envs:
            env.close()
