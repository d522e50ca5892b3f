"""One navigation episode's outcome, and the uniform-random baseline that plays one."""

from __future__ import annotations

from dataclasses import dataclass, field

import torch

from algos.nav.model import N_ACTIONS


@dataclass
class Episode:
    """What one episode produced."""

    success: bool
    """Whether it ended with a successful Stop."""
    steps: int
    """Actions taken, the final Stop included."""
    reward: float
    """Undiscounted return."""
    shortest: int
    """L*: the fewest actions to success from the start, Stop included (for SPL)."""
    room_type: str
    """Room type of its scene."""
    scene: int
    """Scene index."""
    target: str
    """Target category."""
    rewards: list[float] = field(default_factory=list)
    """Reward per step."""


def random_episode(env, rng: torch.Generator) -> Episode:
    """The uniform-random baseline on the episode that `env.reset` just started."""
    rewards, done = [], False
    while not done:
        _, r, term, trunc, info = env.step(int(torch.randint(N_ACTIONS, (1,), generator=rng)))
        rewards.append(float(r))
        done = term or trunc
    return Episode(success=bool(info["success"]), steps=len(rewards), reward=float(sum(rewards)),
                   shortest=int(info["shortest_path"]), room_type=info["room_type"],
                   scene=int(info["scene"]), target=info["target"], rewards=rewards)
