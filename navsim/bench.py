"""`oih bench nav`: live env steps/s against raw `getCameraImage`, cached env steps/s,
cache build seconds per scene, peak memory."""

from __future__ import annotations

import resource
import tempfile
import time

import numpy as np

from navsim.cache import CacheSettings, build
from navsim.env import ObjectNavEnv
from navsim.grid import STOP

ROOM, INDEX = "kitchen", 21  # a mid-sized scene of the val split


def _actions(n: int, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).integers(0, STOP, n)  # no Stop: long episodes


def bench_nav(resolution: int = 128, steps: int = 600, cached_steps: int = 200_000,
              room: str = ROOM, index: int = INDEX) -> dict:
    """Measure; all figures from the same scene and resolution."""
    kw = dict(split="val", rooms=room, scenes=(index,), resolution=resolution,
              max_steps=10**9)
    env = ObjectNavEnv(**kw)
    env.reset(seed=0)
    acts = _actions(steps)
    states = []
    t0 = time.perf_counter()
    for a in acts:
        _, _, _, _, info = env.step(int(a))
        states.append(info["state"])
    live = steps / (time.perf_counter() - t0)
    world, grid = env.views.world, env.views.grid
    views = [world.view_matrix(*grid.pose(s)) for s in states]
    t0 = time.perf_counter()
    for v in views:
        world.raw(v, resolution, seg=True)
    raw = steps / (time.perf_counter() - t0)
    env.close()

    with tempfile.TemporaryDirectory(prefix="oih-bench-cache-") as folder:
        t0 = time.perf_counter()
        man = build(folder, CacheSettings(resolution), [(room, index)], images=True,
                    encoder_path=None, workers=1)
        build_s = time.perf_counter() - t0
        n_states = next(iter(man["scenes"].values()))["n_states"]
        cenv = ObjectNavEnv(cached=True, cache_dir=folder, **kw)
        cenv.reset(seed=0)
        acts = _actions(cached_steps, 1)
        t0 = time.perf_counter()
        for a in acts:
            cenv.step(int(a))
        cached = cached_steps / (time.perf_counter() - t0)
        cenv.close()
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    return {"scene": f"{room}_{index:02d}", "resolution": resolution,
            "live_steps_per_s": round(live, 1), "raw_renders_per_s": round(raw, 1),
            "live_over_raw": round(live / raw, 3), "cached_steps_per_s": round(cached, 1),
            "cache_build_s_per_scene": round(build_s, 2), "cache_states": n_states,
            "peak_memory_mb": round(peak_mb, 1)}
