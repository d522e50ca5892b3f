"""`oih bench nav`: live env steps/s against raw `getCameraImage`, cached env steps/s,
cache build seconds per scene, peak memory.

`live_over_raw` = (time of the raw `getCameraImage` calls the env needed) / (time of the
env steps): 1.0 means the env adds nothing to rendering. The env renders only when the
state changes, so the raw loop makes the same calls, not one per step;
`steps_over_raw_calls` is the plain ratio of env steps/s to raw calls/s.
"""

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
    # the raw loop makes exactly the getCameraImage calls the env needed: the env renders
    # only when the state changed (MoveAhead into a wall or LookUp at 0° keep the view)
    world, grid = env.views.world, env.views.grid
    fresh = [s for k, s in enumerate(states) if k == 0 or s != states[k - 1]]
    views = [world.view_matrix(*grid.pose(s)) for s in fresh]
    t0 = time.perf_counter()
    for v in views:
        world.raw(v, resolution, seg=True)
    raw_s = time.perf_counter() - t0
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
            "live_steps_per_s": round(live, 1),
            "raw_renders_per_s": round(len(fresh) / raw_s, 1),
            "renders_per_step": round(len(fresh) / steps, 3),
            "live_over_raw": round(raw_s / (steps / live), 3),
            "steps_over_raw_calls": round(live / (len(fresh) / raw_s), 3),
            "cached_steps_per_s": round(cached, 1),
            "cache_build_s_per_scene": round(build_s, 2), "cache_states": n_states,
            "peak_memory_mb": round(peak_mb, 1)}
