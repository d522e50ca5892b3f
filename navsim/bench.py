"""`oih bench nav`: live env steps/s against raw `getCameraImage`, cached env steps/s,
cache build seconds per scene, peak memory.

`live_over_raw` = (time of the raw `getCameraImage` calls the env needed) / (time of the
env steps). The raw calls render the whole scene with TinyRenderer; the env casts the room
shell and has TinyRenderer draw only the items (`navsim.shell`), so the ratio exceeds 1
by what that saves, less what the env adds. `live_over_own` = (time of the env's own
renders of those views, `World.render`) / (time of the env steps): 1.0 means the env adds
nothing to its rendering. The env renders only when the state changes,
so the raw loop makes the same calls, not one per step; `steps_over_raw_calls` is the plain
ratio of env steps/s to raw calls/s.
"""

from __future__ import annotations

import resource
import tempfile
import time

import numpy as np

from navsim.cache import CacheSettings, build
from navsim.env import ObjectNavEnv
from navsim.grid import STOP
from navsim.world import World

ROOM, INDEX = "kitchen", 21  # a mid-sized scene of the val split


def _actions(n: int, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).integers(0, STOP, n)  # no Stop: long episodes


def _live_and_raw(env: ObjectNavEnv, steps: int, resolution: int
                  ) -> tuple[float, float, float, int]:
    """Seconds of `steps` env steps, of the whole-scene raw renders they needed and of the
    env's own renders of them (`World.render`), and the render count."""
    env.reset(seed=0)
    states = []
    t0 = time.perf_counter()
    for a in _actions(steps):
        _, _, _, _, info = env.step(int(a))
        states.append(info["state"])
    live_s = time.perf_counter() - t0
    # the raw loop makes exactly the getCameraImage calls the env needed: the env renders
    # only when the state changed (MoveAhead into a wall or LookUp at 0° keep the view)
    grid = env.views.grid
    whole = World(cast_shell=False)
    whole.load(env.views.world.scene)
    fresh = [s for k, s in enumerate(states) if k == 0 or s != states[k - 1]]
    views = [whole.view_matrix(*grid.pose(s)) for s in fresh]
    t0 = time.perf_counter()
    for v in views:
        whole.raw(v, resolution, seg=True)
    raw_s = time.perf_counter() - t0
    whole.close()
    poses = [grid.pose(s) for s in fresh]
    t0 = time.perf_counter()
    for p in poses:
        env.views.world.render(*p, resolution)
    return live_s, raw_s, time.perf_counter() - t0, len(fresh)


def bench_nav(resolution: int = 128, steps: int = 600, cached_steps: int = 200_000,
              room: str = ROOM, index: int = INDEX, repeats: int = 3) -> dict:
    """Measure; all figures from the same scene and resolution. Live and raw runs alternate
    `repeats` times and the fastest of each is kept (other load only ever adds time); the
    per-repeat ratios give the spread."""
    kw = dict(split="val", rooms=room, scenes=(index,), resolution=resolution,
              max_steps=10**9)
    env = ObjectNavEnv(**kw)
    runs = [_live_and_raw(env, steps, resolution) for _ in range(max(repeats, 1))]
    env.close()
    live_s, raw_s, own_s = (min(r[k] for r in runs) for k in range(3))
    renders = runs[0][3]
    ratios = [r[1] / r[0] for r in runs]
    live = steps / live_s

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
            "repeats": len(runs), "live_steps_per_s": round(live, 1),
            "raw_renders_per_s": round(renders / raw_s, 1),
            "renders_per_step": round(renders / steps, 3),
            "live_over_raw": round(raw_s / live_s, 3),
            "live_over_raw_min": round(min(ratios), 3), "live_over_raw_max": round(max(ratios), 3),
            "own_renders_per_s": round(renders / own_s, 1),
            "live_over_own": round(own_s / live_s, 3),
            "steps_over_raw_calls": round(live / (renders / raw_s), 3),
            "cached_steps_per_s": round(cached, 1),
            "cache_build_s_per_scene": round(build_s, 2), "cache_states": n_states,
            "peak_memory_mb": round(peak_mb, 1)}
