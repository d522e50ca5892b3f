"""The ObjectNav env: API conformance, dynamics, rewards, episodes, reachability, bad input."""


import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import navsim
from navsim import truth
from navsim.catalog import ROOM_TYPES, TARGETS, CatalogError
from navsim.episodes import EVAL_EPISODES_PER_ROOM, fixed_episodes
from navsim.generator import generate_scene
from navsim.grid import DOWN, LEFT, MOVE, RIGHT, STOP, UP


@pytest.fixture(scope="module")
def env():
    e = navsim.ObjectNavEnv(split="train", rooms=("bathroom",), scenes=(1, 2), resolution=64)
    yield e
    e.close()


def test_check_env_and_registration():
    e = navsim.ObjectNavEnv(split="val", rooms="bathroom", scenes=(21,), resolution=64)
    check_env(e, skip_render_check=True)
    e.close()
    made = gym.make(navsim.ENV_ID, split="train", rooms="bedroom", scenes=(1,), resolution=48)
    obs, info = made.reset(seed=3)
    assert obs["rgb"].shape == (48, 48, 3) and obs["rgb"].dtype == np.uint8
    assert navsim.CATEGORIES[obs["target"]] == info["target"] in TARGETS["bedroom"]
    assert made.unwrapped.config.max_steps == 50
    made.close()


def test_actions_move_rotate_look(env):
    env.reset(seed=0)
    grid = env.views.grid
    blocked = [s for s in range(grid.n_states) if grid.transitions[s, MOVE] == s]
    assert blocked, "some state faces a wall or furniture"
    env._state = blocked[0]
    before = env._state
    _, r, term, trunc, info = env.step(MOVE)
    assert info["state"] == before and r == pytest.approx(-0.01) and not term  # stays put
    x, y, yaw, hor = info["position"]
    _, _, _, _, info = env.step(LEFT)
    assert info["position"][2] == (yaw + 45) % 360 and info["position"][:2] == (x, y)
    _, _, _, _, info = env.step(RIGHT)
    _, _, _, _, info = env.step(RIGHT)
    assert info["position"][2] == (yaw - 45) % 360
    _, _, _, _, info = env.step(DOWN)
    _, _, _, _, info = env.step(DOWN)
    assert info["position"][3] == 30.0
    _, _, _, _, info = env.step(UP)
    _, _, _, _, info = env.step(UP)
    assert info["position"][3] == 0.0
    free = [s for s in range(grid.n_states) if grid.transitions[s, MOVE] != s]
    env._state = free[0]
    _, _, _, _, info = env.step(MOVE)
    moved = np.hypot(*(np.subtract(info["position"][:2], grid.pose(free[0])[:2])))
    assert moved == pytest.approx(0.25) or moved == pytest.approx(0.25 * 2**0.5)


def test_stop_rewards_and_truncation(env):
    _, info = env.reset(seed=1)
    assert not info["target_visible"] and info["shortest_path"] >= 2
    _, r, term, trunc, info = env.step(STOP)
    assert term and not trunc and not info["success"] and r == pytest.approx(-0.01)
    with pytest.raises(RuntimeError):
        env.step(MOVE)
    env.reset(seed=1)
    total, steps = 0.0, 0
    while True:
        _, r, term, trunc, info = env.step(env.oracle_action())
        total, steps = total + r, steps + 1
        if term or trunc:
            break
    assert info["success"] and term and steps == info["shortest_path"]
    assert r == 5.0 and total == pytest.approx(5.0 - 0.01 * (steps - 1))
    assert info["target"] in info["visible_objects"]
    env.reset(seed=2)
    for _t in range(50):
        _, _, term, trunc, _ = env.step(LEFT)
    assert trunc and not term


def test_multi_step_determinism():
    runs = []
    for _ in range(2):
        e = navsim.ObjectNavEnv(split="train", rooms="kitchen", scenes=(4, 5), resolution=32)
        e.action_space.seed(9)
        obs, info = e.reset(seed=9)
        trace = [obs["rgb"].copy()]
        for _t in range(40):
            obs, r, term, trunc, info = e.step(e.action_space.sample())
            trace.append((obs["rgb"].copy(), r, info["state"], info["visible_objects"]))
            if term or trunc:
                obs, info = e.reset()
                trace.append(obs["rgb"].copy())
        runs.append(trace)
        e.close()
    for a, b in zip(*runs, strict=True):
        if isinstance(a, tuple):
            assert np.array_equal(a[0], b[0]) and a[1:] == b[1:]
        else:
            assert np.array_equal(a, b)


def test_fixed_eval_lists():
    for room in ROOM_TYPES:
        for split in ("val", "test"):
            eps = fixed_episodes(split, room, 1.0)
            assert len(eps) == EVAL_EPISODES_PER_ROOM
            assert {e.scene for e in eps} == set(navsim.SPLITS[split])
            assert {e.target for e in eps} <= set(TARGETS[room])
    fixed_episodes.cache_clear()
    assert fixed_episodes("val", "kitchen", 1.0) == fixed_episodes("val", "kitchen", 1.0)
    e = navsim.ObjectNavEnv(split="test", resolution=32)
    assert len(e.eval_episodes) == 4 * EVAL_EPISODES_PER_ROOM
    e.close()


@pytest.mark.parametrize("split", ["val", "test"])
def test_every_target_of_every_scene_is_reachable(split):
    """Every target of every scene has success states (the starts of the fixed lists:
    tests/nav/test_episodes.py)."""
    for room in ROOM_TYPES:
        for index in navsim.SPLITS[split]:
            sets = truth.scene_success(room, index, 1.0)
            assert all(len(sets[t]) for t in TARGETS[room]), generate_scene(room, index).name


@pytest.mark.slow
def test_every_target_of_every_training_scene_is_reachable():
    """About 90 s on a fresh cache; it once found a box hidden on top of a fridge."""
    for room in ROOM_TYPES:
        for index in navsim.SPLITS["train"]:
            sets = truth.scene_success(room, index, 1.0)
            assert all(len(sets[t]) for t in TARGETS[room]), generate_scene(room, index).name


def test_second_setup_only_widens_success():
    """Setup 2 (1.5 m) keeps every setup-1 success state, and its far starts lie farther
    out, so the setup-1 reachability test covers it too."""
    for room, index in (("kitchen", 21), ("bathroom", 26)):
        near, far = truth.scene_success(room, index, 1.0), truth.scene_success(room, index, 1.5)
        for t in TARGETS[room]:
            assert set(near[t]) <= set(far[t]) and len(far[t]) > len(near[t])
    eps = [e for e in fixed_episodes("val", "kitchen", 1.5, "far") if e.scene == 21]
    assert len(eps) == 50
    assert all(truth.distances("kitchen", 21, e.target, 1.5)[e.start_state] >= 1 for e in eps)


@pytest.mark.parametrize(
    "options, message",
    [
        (dict(split="dev"), "unknown split"),
        (dict(rooms="garage"), "unknown room type"),
        (dict(rooms="kitchen", targets=("toilet",)), "unknown target"),
        (dict(split="val", scenes=(3,)), "not in the val split"),
        (dict(scenes=(31,)), "out of range"),
        (dict(resolution=400), "resolution"),
        (dict(setup=3), "setup"),
        (dict(max_steps=0), "max steps"),
    ],
)
def test_bad_input_is_a_value_error(options, message):
    with pytest.raises(ValueError, match=message):
        navsim.ObjectNavEnv(**options)
    assert issubclass(CatalogError, ValueError)


def test_success_sets_of_both_setups_in_one_pass_equal_each_alone():
    from navsim.visibility import VisibilityConfig, success_sets, success_sets_within
    from navsim.world import World

    scene = generate_scene("bathroom", 21)
    world, vis = World(), VisibilityConfig()
    both = success_sets_within(scene, scene.grid(), world, TARGETS["bathroom"], (1.0, 1.5), vis)
    for d in (1.0, 1.5):
        alone = success_sets(scene, scene.grid(), world, TARGETS["bathroom"], d, vis)
        assert {t: v.tolist() for t, v in alone.items()} == \
            {t: v.tolist() for t, v in both[d].items()}
    world.close()
    assert len(both[1.5]["sink"]) > len(both[1.0]["sink"]) > 0
