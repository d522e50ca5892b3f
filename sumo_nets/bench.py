"""Speed of the driving env against a raw libsumo loop on the same simulation.

For each agent count both runs start from the same `reset(seed)`. The ratio is measured
with SUMO's driver model driving (`driver="sumo"`): SUMO is deterministic for a seed and
nobody crashes, so the env run and the raw run advance exactly the same simulation with the
same vehicles. The raw run is the least a hand-written loop does: the same SUMO steps with
collision reads and one subscription read per decision. What the env adds is observations
(lidar, neighbours), rewards, self-awareness and emotion, outcomes, respawns and infos.

A second env run with learning drivers and a cruise controller (speed mode 0, one
acceleration command per agent per decision, crashes and respawns) is reported beside it,
as `learning_ms`: the cost a training loop actually sees.
"""

from __future__ import annotations

import resource
import time
from dataclasses import asdict, dataclass

import libsumo
import numpy as np

from sumo_nets.config import DriveConfig
from sumo_nets.env import DrivingEnv

CRUISE_SPEED = 10.0  # m/s


def _cruise_accel(speed: np.ndarray) -> np.ndarray:
    """Action in [-1, 1] that drives towards CRUISE_SPEED (deterministic, no learning)."""
    return np.clip((CRUISE_SPEED - speed) / 3.0, -1.0, 1.0)


@dataclass
class BenchRow:
    agents: int
    """Agents kept on the road."""
    decisions: int
    """Decisions per run."""
    env_ms: float
    """Env step time per decision, SUMO drivers (ms, fastest repeat)."""
    raw_ms: float
    """Raw libsumo loop time per decision (ms, fastest repeat)."""
    env_over_raw: float
    """env_ms / raw_ms."""
    ratio_min: float
    """Lowest per-repeat env / raw ratio."""
    ratio_max: float
    """Highest per-repeat env / raw ratio."""
    learning_ms: float
    """Env step time per decision with learning drivers and crashes (ms)."""
    env_vehicles: float
    """Mean vehicles in the env run's simulation."""
    raw_vehicles: float
    """Mean vehicles in the raw run's simulation."""
    agent_steps_per_s: float
    """Agent-steps per second of the env run."""
    us_per_agent_step: float
    """Microseconds per agent-step of the env run."""
    peak_rss_mb: float
    """The process' peak resident memory once this count has run (MB)."""


def _env_run(env: DrivingEnv, seed: int, decisions: int) -> tuple[float, float, float]:
    obs, _ = env.reset(seed=seed)
    spent, alive, vehicles = 0.0, 0, 0
    for _ in range(decisions):
        speed = np.array([obs[a][0] for a in env.agents]) * env.cfg.max_speed
        acc = _cruise_accel(speed)
        actions = {a: np.array([acc[i], 0.0], dtype=np.float32)
                   for i, a in enumerate(env.agents)}
        if env.cfg.driver == "sumo":
            actions = {}
        alive += len(env.agents)
        t0 = time.perf_counter()
        obs, *_ = env.step(actions)
        spent += time.perf_counter() - t0
        vehicles += libsumo.vehicle.getIDCount()
    return spent, alive / decisions, vehicles / decisions


def _raw_run(env: DrivingEnv, seed: int, decisions: int) -> tuple[float, float]:
    """The same simulation stepped by hand: SUMO steps, collision reads, one subscription read."""
    env.reset(seed=seed)
    spent, vehicles = 0.0, 0
    for _ in range(decisions):
        t0 = time.perf_counter()
        for _ in range(env.cfg.decision_repeat):
            libsumo.simulation.step()
            libsumo.simulation.getCollisions()
        res = libsumo.vehicle.getAllSubscriptionResults()
        spent += time.perf_counter() - t0
        vehicles += len(res)
    return spent, vehicles / decisions


def bench_drive(scenario: str, agent_counts: list[int], *, decisions: int = 150, seed: int = 0,
                spawn_length: float = 100.0, repeats: int = 5) -> dict:
    """Measure each agent count; returns rows plus the headline figures."""
    rows = []
    for n in agent_counts:
        opts = {"num_agents": n, "spawn_length": spawn_length, "horizon": 10 * decisions}
        env = DrivingEnv(scenario, driver="sumo", **opts)
        learner = DrivingEnv(scenario, driver="learning", **opts)
        env_t, raw_t, learn_t = [], [], []
        try:
            # alternate the runs; the fastest repeat of each is the figure (load on the
            # machine only ever adds time), the spread of the per-repeat ratios is shown too
            for _ in range(repeats):
                t, alive, env_veh = _env_run(env, seed, decisions)
                env_t.append(t)
                t, raw_veh = _raw_run(env, seed, decisions)
                raw_t.append(t)
                env.close()
                learn_t.append(_env_run(learner, seed, decisions)[0])
                learner.close()
        finally:
            env.close()
            learner.close()
        env_s, raw_s, learn_s = min(env_t), min(raw_t), min(learn_t)
        ratios = [e / r for e, r in zip(env_t, raw_t, strict=True)]
        env_ms, raw_ms = 1e3 * env_s / decisions, 1e3 * raw_s / decisions
        rows.append(BenchRow(n, decisions, round(env_ms, 3), round(raw_ms, 3),
                             round(env_ms / raw_ms, 3), round(min(ratios), 3),
                             round(max(ratios), 3), round(1e3 * learn_s / decisions, 3),
                             round(env_veh, 1), round(raw_veh, 1),
                             round(alive * decisions / env_s, 1),
                             round(1e6 * env_s / (alive * decisions), 2),
                             round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1)))
    out = {"scenario": scenario, "decision_repeat": DriveConfig().decision_repeat,
           "repeats": repeats, "rows": [asdict(r) for r in rows],
           "peak_rss_mb": rows[-1].peak_rss_mb if rows else None}
    at40 = [r for r in rows if r.agents == 40] or rows[-1:]
    out["env_over_raw"] = at40[0].env_over_raw if at40 else None
    out["agent_steps_per_s"] = at40[0].agent_steps_per_s if at40 else None
    if len(rows) >= 2:
        # growth exponent of time per step in agents: 1 = linear
        x = np.log([r.agents for r in rows])
        y = np.log([r.env_ms for r in rows])
        out["step_time_growth_exponent"] = round(float(np.polyfit(x, y, 1)[0]), 3)
    return out
