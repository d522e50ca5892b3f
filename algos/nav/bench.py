"""Navigation training throughput (`oih bench train --world nav`): training frames/s with
W A3C workers on the cached env, against env-only frames/s (uniform random actions, the
same W processes, no model).

Training frames/s counts the frames of the progress rows after the first (start-up of the
worker processes and the first updates are warm-up), over their wall time.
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
from algos.nav.train import train
from algos.nav.workers import make_env


def _env_only(args) -> tuple[int, float]:
    env_options, seconds, seed = args

    env = make_env(env_options)
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    frames, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        done = False
        while not done:
            _, _, term, trunc, _ = env.step(int(rng.integers(6)))
            frames += 1
            done = term or trunc
        env.reset()
    return frames, time.perf_counter() - t0


def bench_train_nav(cfg: NavTrainConfig, seconds: float = 60.0) -> dict[str, Any]:
    """Figures for ``oih bench train --world nav``; budget and validation are overridden."""
    n = max(cfg.workers, 1)
    cfg = replace(cfg, budget=f"{seconds / 60:.4f}minutes", val_every=0, log_every=100,
                  checkpoint_every=10**9)
    with mp.get_context("spawn").Pool(n) as pool:
        res = pool.map(_env_only, [(cfg.env_options("train"), seconds / 3, cfg.seed + w)
                                   for w in range(n)])
    env_fps = sum(f for f, _ in res) / max(t for _, t in res)
    with tempfile.TemporaryDirectory() as tmp:
        run = train(cfg, tmp)
        prog = pd.read_csv(run.path / "progress.csv")
    if len(prog) < 3:
        raise ValueError("the run was too short to measure; raise --seconds")
    after = prog.iloc[1:]
    train_fps = float((after.frames.iloc[-1] - prog.frames.iloc[0])
                      / (after.wall_s.iloc[-1] - prog.wall_s.iloc[0]))
    return {"method": cfg.method, "workers": cfg.workers, "rooms": ",".join(cfg.rooms),
            "train_frames_per_s": round(train_fps, 1), "env_frames_per_s": round(env_fps, 1),
            "train_over_env": round(train_fps / env_fps, 4),
            "frames_timed": int(after.frames.iloc[-1] - prog.frames.iloc[0]),
            "episodes": int(prog.episodes.iloc[-1]),
            "mean_episode_steps": round(float(prog.steps.mean()), 2)}
