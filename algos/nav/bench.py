"""Navigation training throughput (`oih bench train --world nav`): training frames/s of the
batched trainer on the cached env, against env-only frames/s (uniform random actions, the
same processes and envs, no model).

Training frames/s counts the frames of the progress rows of the run's second half, over
their wall time: the first half holds the start-up of the processes and each process's
first visit to every scene (scene generation, start cells, transitions), which a long run
pays once. Each process also reports its CPU time, so a figure measured on a shared
machine can be read beside the CPU the run actually got.

Beside them stands the roofline (`algos.roofline`): the matrix-product FLOPs of one
training frame (the rollout's forward and the loss's backward, counted on real rollouts
after the timed run, once per method in a bench run; ForeSI's generator fits, made by
the learner between updates, are not counted), this machine's best one-thread product
rate, and the frames/s those two allow on the cores the run uses. A goal above that
bound cannot be met by a faster trainer.
"""

from __future__ import annotations

import multiprocessing as mp
import tempfile
import time
from dataclasses import replace
from typing import Any

import numpy as np
import pandas as pd

from algos.nav.config import NavTrainConfig
from algos.nav.train import Learner, RankActor, RankSpec, train
from algos.nav.vecenv import VecNavEnv
from algos.ppo import PRECISION_DTYPES
from algos.roofline import bound, flops_of, matmul_rate, usable_cores


def _env_only(args) -> tuple[int, float, float]:
    """Random actions in one process's envs for `seconds`: (frames, wall s, CPU s)."""
    env_options, n, seconds, seed = args
    vec = VecNavEnv(env_options, n, list(range(seed, seed + n)))
    rng = np.random.default_rng(seed)
    frames, t0, c0 = 0, time.perf_counter(), time.process_time()
    while time.perf_counter() - t0 < seconds:
        vec.step(rng.integers(6, size=n))
        frames += n
    out = frames, time.perf_counter() - t0, time.process_time() - c0
    vec.close()
    return out


def training_flops_per_frame(cfg: NavTrainConfig, rollouts: int = 3) -> float:
    """Matrix-product FLOPs per training frame of `cfg`'s method: `rollouts` rollouts of
    one process's envs with their gradients (forward in the rollout, backward of the loss;
    SAVN's inner steps included), over the frames they played."""
    cfg = replace(cfg, workers=1, device="cpu")
    learner = Learner(cfg)
    actor = RankActor(RankSpec(cfg, 0, 0), learner.model)

    def rollouts_of_frames() -> int:
        return sum(r.frames for _ in range(rollouts) for r in actor.gradients())

    try:
        actor.model.zero_grad(set_to_none=True)
        flops, frames = flops_of(rollouts_of_frames)
    finally:
        actor.close()
    if frames <= 0:
        raise ValueError("the rollouts played no frames")
    return flops / frames


def bench_train_nav(cfg: NavTrainConfig, seconds: float = 60.0,
                    flops: float | None = None) -> dict[str, Any]:
    """Figures for ``oih bench train --world nav``; budget and validation are overridden.
    `flops`: FLOPs per frame already counted for this method and env setting (they do not
    depend on workers or threads); None counts them."""
    n = max(cfg.workers, 1)
    cfg = replace(cfg, budget=f"{seconds / 60:.4f}minutes", val_every=0,
                  log_every=max(50, cfg.envs * n), checkpoint_every=10**9)
    with mp.get_context("spawn").Pool(n) as pool:
        res = pool.map(_env_only, [(cfg.env_options("train"), cfg.envs, seconds / 4,
                                    cfg.seed + 1000 * w) for w in range(n)])
    env_fps = sum(f for f, _, _ in res) / max(t for _, t, _ in res)
    env_cpu = sum(f for f, _, _ in res) / sum(c for _, _, c in res)
    with tempfile.TemporaryDirectory() as tmp:
        c0 = time.process_time()
        run = train(cfg, tmp)
        cpu0 = time.process_time() - c0
        prog = pd.read_csv(run.path / "progress.csv")
    half = prog[prog.wall_s >= prog.wall_s.iloc[-1] / 2]
    if len(prog) < 3 or len(half) < 2:
        raise ValueError("the run was too short to measure; raise --seconds")
    if flops is None:  # after the timed run: its rollouts would warm rank 0's scene caches
        flops = training_flops_per_frame(cfg)
    rate = matmul_rate(1, dtype=PRECISION_DTYPES[cfg.precision])  # the products' own
    ceiling = bound(flops, rate, min(n * cfg.threads, usable_cores()))
    frames = half.frames.iloc[-1] - half.frames.iloc[0]
    wall = half.wall_s.iloc[-1] - half.wall_s.iloc[0]
    train_fps = float(frames / wall)
    return {"method": cfg.method, "algorithm": cfg.algorithm, "workers": cfg.workers,
            "envs": cfg.envs, "rollout": cfg.rollout, "threads": cfg.threads,
            "precision": cfg.precision,
            "rooms": ",".join(cfg.rooms), "features": cfg.features, "start_rule": cfg.start_rule,
            "train_frames_per_s": round(train_fps, 1), "env_frames_per_s": round(env_fps, 1),
            "train_over_env": round(train_fps / env_fps, 4),
            "gflop_per_frame": round(flops / 1e9, 5), "flops_per_frame": flops,
            "matmul_gflop_per_s": round(rate / 1e9, 1),
            "bound_frames_per_s": round(ceiling, 1),
            "train_over_bound": round(train_fps / ceiling, 3),
            "env_frames_per_cpu_s": round(env_cpu, 1),
            "rank0_cpu_share": round(cpu0 / float(prog.wall_s.iloc[-1]), 3),
            "frames_timed": int(frames), "episodes": int(prog.episodes.iloc[-1]),
            "updates": int(prog.updates.iloc[-1]),
            "mean_episode_steps": round(float(prog.steps.mean()), 2)}
