"""`VecNavEnv` against the envs it batches: stepped with the same seeds and actions, every
slot shows what a plain `ObjectNavEnv` shows through `reset`/`step` (the batch reads the
cached float16 maps and casts them together, so this is what could go wrong)."""

import numpy as np
import pytest

from algos.nav.vecenv import VecNavEnv
from navsim.env import NavConfig, ObjectNavEnv

RES = 32  # the resolution of the `world` cache (tests/nav/conftest.py)
N = 6


@pytest.mark.parametrize("features", ["map", "pooled"])
def test_each_slot_observes_what_its_own_env_observes(world, features):
    options = dict(split="train", rooms=("bathroom",), scenes=(1,), cached=True,
                   cache_dir=world["cache"], resolution=RES, features=features,
                   max_steps=4)  # short episodes: truncations and resets on most steps
    seeds = list(range(100, 100 + N))
    vec = VecNavEnv(options, N, seeds)
    plain = [ObjectNavEnv(NavConfig(**options)) for _ in range(N)]
    obs = [env.reset(seed=s)[0] for env, s in zip(plain, seeds, strict=True)]
    rng = np.random.default_rng(0)
    taken = []
    try:
        for _ in range(30):
            f = vec.features
            assert f.dtype == np.float32
            np.testing.assert_array_equal(f, np.stack([o["features"] for o in obs]))
            np.testing.assert_array_equal(vec.targets, [o["target"] for o in obs])
            taken.append((f, f.copy()))
            actions = rng.integers(6, size=N)
            rewards, done, ended = vec.step(actions)
            by_slot = {e.env: e for e in ended}
            for i, env in enumerate(plain):
                o, r, term, trunc, info = env.step(int(actions[i]))
                assert rewards[i] == r and done[i] == (term or trunc)
                if term or trunc:
                    e = by_slot.pop(i)
                    assert e.truncated == trunc and e.info["success"] == info["success"]
                    if trunc:  # V(s_T)'s input: the state after the last action
                        np.testing.assert_array_equal(e.final_features, o["features"])
                    else:
                        assert e.final_features is None
                    o = env.reset()[0]
                obs[i] = o
            assert not by_slot
        # an array read before a step is never changed by it
        for before, copy in taken:
            np.testing.assert_array_equal(before, copy)
    finally:
        vec.close()
        for env in plain:
            env.close()


def test_an_assigned_episode_is_observed_before_the_next_step(world):
    options = dict(split="test", rooms=("bathroom",), scenes=(26,), cached=True,
                   cache_dir=world["cache"], resolution=RES)
    vec = VecNavEnv(options, 2)
    env = ObjectNavEnv(NavConfig(**options))
    try:
        before = vec.features
        assert not before.any()  # no slot has an episode yet
        vec.assign(1, 3, seed=7)
        o, _ = env.reset(seed=7, options={"episode": 3})
        np.testing.assert_array_equal(vec.features[1], o["features"])
        assert vec.targets[1] == o["target"]
        assert not before.any()
    finally:
        vec.close()
        env.close()
