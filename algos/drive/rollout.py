"""Rollouts of the reference driving policies (`random`, `sumo`) into a run directory.

`sumo` hands every vehicle to SUMO's own driver model (car following, sublane lane
changing, right of way): the human-driver reference. `random` samples uniform actions from a
generator seeded by the run's seed. Episode k is reset with seed + k, so the same seed gives
the same records.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from reports.records import RunDir
from sumo_nets import make_env

POLICIES = ("random", "sumo")


@dataclass
class RolloutConfig:
    """A reference-policy rollout."""

    scenario: str = "bottleneck"
    """Scenario name."""
    policy: str = "sumo"
    """random | sumo."""
    episodes: int = 1
    """Env episodes to run."""
    seed: int = 0
    """Seed of episode 0 (episode k uses seed + k) and of the random policy."""
    trajectory_every: int = 5
    """Record agent positions every this many decisions (trajectories.csv)."""


def _policy_actions(policy: str, agents: list[str], rng: np.random.Generator) -> dict:
    if policy == "random":
        acts = rng.uniform(-1.0, 1.0, size=(len(agents), 2)).astype(np.float32)
        return dict(zip(agents, acts, strict=True))
    return {}


def run_drive_rollout(cfg: RolloutConfig, out, env_options: dict | None = None, *,
                      force: bool = False,
                      on_step: Callable[[int, int], None] | None = None) -> RunDir:
    """Run `cfg.episodes` episodes, appending records to the run directory `out`."""
    if cfg.policy not in POLICIES:
        raise ValueError(f"unknown policy {cfg.policy!r}; valid choices: {', '.join(POLICIES)}")
    options = dict(env_options or {})
    options["driver"] = "sumo" if cfg.policy == "sumo" else "learning"
    env = make_env(cfg.scenario, **options)  # validates scenario and options before writing
    config = {"scenario": cfg.scenario, "policy": cfg.policy, "episodes": cfg.episodes,
              "trajectory_every": cfg.trajectory_every, **env.cfg.to_dict()}
    if cfg.seed < 0 or cfg.episodes <= 0:
        raise ValueError("seed must be >= 0 and episodes > 0")
    rng = np.random.default_rng(cfg.seed)
    run = RunDir.create(out, world="drive", command="drive rollout", config=config,
                        seed=cfg.seed, force=force)
    try:
        with run.tracking():
            for ep in range(cfg.episodes):
                _obs, infos = env.reset(seed=cfg.seed + ep)
                traj = []
                while env.agents:
                    if env.t % cfg.trajectory_every == 0:
                        traj += [{"episode": ep, "agent": a, "step": env.t,
                                  "x": round(infos[a]["x"], 2), "y": round(infos[a]["y"], 2)}
                                 for a in env.agents]
                    _obs, _r, _te, _tr, infos = env.step(
                        _policy_actions(cfg.policy, env.agents, rng))
                    if on_step is not None:
                        on_step(ep, env.t)
                run.append_rows("episodes.csv", [{"episode": ep, **rec} for rec in env.finished])
                run.append_rows("trajectories.csv", traj)
    finally:
        env.close()
    return run
