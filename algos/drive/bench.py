"""Training throughput against the env alone, same scenario and worker processes.

- env-only: every worker steps its env with uniform random actions (no policy, no
  learning); agent-steps/s = total agent-steps / wall time of the slowest worker.
- training: ``train`` for a few updates into a temporary run directory; agent-steps/s
  over the updates after the first (warm-up), rollout + learning, wall time.

``train_over_env`` = training / env-only (goal ≥ 0.5).

The roofline (`algos.roofline`) stands beside them: the matrix-product FLOPs the learner
process spends per agent-step (counted in a separate two-update run, since counting
slows the ops it counts), this machine's best one-thread product rate, and the
agent-steps/s the learner's one thread could reach at that rate. The rollout forwards are
not counted: they run in numpy (`algos.policy.NumpyForward`), in the rollout processes.
"""

from __future__ import annotations

import dataclasses
import tempfile
from typing import Any

import numpy as np

from algos.drive.pool import WorkerPool
from algos.drive.train import TrainConfig, env_options_for, policy_spec, train
from algos.ppo import PRECISION_DTYPES
from algos.roofline import bound, flops_of, matmul_rate


def bench_train(cfg: TrainConfig, updates: int = 6) -> dict[str, Any]:
    """Figures for ``oih bench train --world drive``; ``cfg.steps`` is overridden."""
    if updates < 2:
        raise ValueError(f"updates must be at least 2 (the first is warm-up), got {updates}")
    # no checkpoint but the final one: writing them is not what is timed
    cfg = dataclasses.replace(cfg, steps=updates * cfg.batch_size, checkpoint_every=updates + 1)
    env_options = env_options_for(cfg)
    spec = policy_spec(cfg, env_options)
    n = max(cfg.workers, 1)
    each = -(-cfg.batch_size // n)

    def kwargs_of(w: int) -> dict[str, Any]:
        return {"scenario": cfg.scenario, "env_options": env_options, "spec": spec,
                "seed": cfg.seed, "worker": w}

    pool = WorkerPool(cfg.workers, kwargs_of)
    try:
        pool.random_steps(each)  # warm-up: first reset, SUMO start
        timed = pool.random_steps(each * (updates - 1))
    finally:
        pool.close()
    env_steps = sum(s for s, _ in timed)
    env_rate = env_steps / max(t for _, t in timed)

    rows: list[dict] = []
    with tempfile.TemporaryDirectory(prefix="oih-bench-train-") as tmp:
        train(cfg, tmp, on_update=rows.append)
    later = rows[1:]
    flops = learner_flops_per_step(cfg)
    rate = matmul_rate(1, dtype=PRECISION_DTYPES[cfg.ppo.precision])  # the products' own
    ceiling = bound(flops, rate)
    steps = sum(r["steps"] - p["steps"] for p, r in zip(rows[:-1], rows[1:], strict=True))
    wall = sum(r["rollout_s"] + r["learn_s"] for r in later)
    train_rate = steps / wall
    return {
        "scenario": cfg.scenario, "method": cfg.method, "workers": cfg.workers,
        "overlap": cfg.overlap, "precision": cfg.ppo.precision, "batch_size": cfg.batch_size,
        "agents": env_options.get("num_agents", "scenario default"),
        "updates_timed": len(later),
        "train_agent_steps_per_s": round(train_rate, 1),
        "env_agent_steps_per_s": round(env_rate, 1),
        "train_over_env": round(train_rate / env_rate, 3),
        "rollout_s_per_update": round(float(np.mean([r["rollout_s"] for r in later])), 3),
        "learn_s_per_update": round(float(np.mean([r["learn_s"] for r in later])), 3),
        "gflop_per_agent_step": round(flops / 1e9, 6),
        "matmul_gflop_per_s": round(rate / 1e9, 1),
        "bound_agent_steps_per_s": round(ceiling, 1),
        "train_over_bound": round(train_rate / ceiling, 3),
    }


def learner_flops_per_step(cfg: TrainConfig, updates: int = 2) -> float:
    """Matrix-product FLOPs of the learner process per agent-step (`updates` updates of
    `cfg`, rollouts in worker processes as configured)."""
    cfg = dataclasses.replace(cfg, steps=updates * cfg.batch_size,
                              checkpoint_every=updates + 1)
    rows: list[dict] = []
    with tempfile.TemporaryDirectory(prefix="oih-bench-flops-") as tmp:
        flops, _ = flops_of(lambda: train(cfg, tmp, on_update=rows.append))
    return flops / rows[-1]["steps"]
