"""The offline cache: cached observations equal live ones; mismatched caches are refused."""

import json

import numpy as np
import pytest

from navsim.cache import CachedViews, CacheError, CacheSettings, build
from navsim.env import ObjectNavEnv
from navsim.generator import generate_scene
from navsim.world import World

ROOM, INDEX, RES = "bathroom", 21, 32


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    folder = tmp_path_factory.mktemp("cache")
    build(folder, CacheSettings(RES), [(ROOM, INDEX)], images=True, encoder_path=None,
          workers=1)
    return folder


def test_cached_views_equal_live_rendering_for_every_state(cache):
    views = CachedViews(RES, cache)
    scene = views.load(ROOM, INDEX)
    grid = scene.grid()
    assert np.array_equal(views.transitions, grid.transitions)
    world = World()
    world.load(scene)
    for s in range(grid.n_states):
        rgb, _ = world.render(*grid.pose(s), RES, seg=False)
        assert np.array_equal(views.observe(s)["rgb"], rgb), s
        assert views.pose(s) == grid.pose(s)
    world.close()


def test_cached_env_passes_the_gymnasium_checker(cache):
    from gymnasium.utils.env_checker import check_env

    env = ObjectNavEnv(split="val", rooms=ROOM, scenes=(INDEX,), resolution=RES, cached=True,
                       cache_dir=str(cache))
    check_env(env, skip_render_check=True)
    env.close()


def test_cached_env_matches_live_env_step_by_step(cache):
    kw = dict(split="val", rooms=ROOM, scenes=(INDEX,), resolution=RES)
    live, cached = ObjectNavEnv(**kw), ObjectNavEnv(cached=True, cache_dir=str(cache), **kw)
    assert cached.observation_space == live.observation_space
    rng = np.random.default_rng(0)
    for ep in range(4):
        a, ia = live.reset(seed=ep)
        b, ib = cached.reset(seed=ep)
        assert np.array_equal(a["rgb"], b["rgb"]) and a["target"] == b["target"] and ia == ib
        for _ in range(40):
            act = int(rng.integers(6))
            a, ra, ta, tra, ia = live.step(act)
            b, rb, tb, trb, ib = cached.step(act)
            assert np.array_equal(a["rgb"], b["rgb"]) and (ra, ta, tra) == (rb, tb, trb)
            assert ia == ib
            if ta or tra:
                break
    live.close()
    cached.close()


def test_mismatched_or_missing_caches_are_refused(cache, tmp_path):
    with pytest.raises(CacheError, match="other settings.*resolution"):
        CachedViews(48, cache)
    with pytest.raises(CacheError, match="no view cache"):
        CachedViews(RES, tmp_path / "nothing")
    with pytest.raises(CacheError, match="not in the cache"):
        CachedViews(RES, cache).load(ROOM, 22)
    with pytest.raises(CacheError, match="lacks 1 scene.*--split val --rooms bathroom"):
        ObjectNavEnv(split="val", rooms=ROOM, scenes=(21, 22), resolution=RES, cached=True,
                     cache_dir=str(cache))
    with pytest.raises(CacheError, match="other settings"):
        build(cache, CacheSettings(RES, grid_step=0.5), [(ROOM, INDEX)], True, None, 1)
    with pytest.raises(CacheError, match="other settings.*images"):
        build(cache, CacheSettings(RES), [(ROOM, INDEX)], False, None, 1)
    # a cache whose recorded settings were tampered with no longer matches its fingerprint
    copy = tmp_path / "copy"
    copy.mkdir()
    man = json.loads((cache / "manifest.json").read_text())
    man["settings"]["grid_step"] = 0.5
    man["fingerprint"] = CacheSettings(RES, grid_step=0.5).fingerprint()
    (copy / "manifest.json").write_text(json.dumps(man))
    with pytest.raises(CacheError, match="grid_step"):
        CachedViews(RES, copy)
    # a scene whose generator output changed is stale
    man = json.loads((cache / "manifest.json").read_text())
    man["scenes"][generate_scene(ROOM, INDEX).name]["scene_hash"] = "0" * 16
    (copy / "manifest.json").write_text(json.dumps(man))
    with pytest.raises(CacheError, match="stale"):
        CachedViews(RES, copy).load(ROOM, INDEX)


def test_cli_cache_build_and_refusal(oih, tmp_path):
    base = ["nav", "cache", "build", "--split", "val", "--rooms", ROOM, "--scenes", str(INDEX),
            "--encoder", "none", "--workers", "1", "--cache-dir", str(tmp_path / "c")]
    # neither views nor features: nothing to observe, refused before any work
    res = oih(*base, "--resolution", "24")
    assert res.returncode == 2 and "needs a visual input" in res.stderr
    base.append("--images")
    res = oih(*base, "--resolution", "24")
    assert res.returncode == 0, res.stderr
    assert "cached 1 scenes" in res.stdout and "1 rendered now, 0 already there" in res.stdout
    res = oih(*base, "--resolution", "24")  # a second build renders nothing
    assert res.returncode == 0 and "0 rendered now, 1 already there" in res.stdout
    assert "nothing to render" in res.stdout
    res = oih(*base, "--resolution", "40")
    assert res.returncode == 2 and "other settings" in res.stderr and "Traceback" not in res.stderr
    res = oih("nav", "cache", "build", "--split", "val", "--scenes", "3", "--encoder", "none")
    assert res.returncode == 2 and "not in the val split" in res.stderr
    res = oih("nav", "rollout", "--split", "val", "--rooms", ROOM, "--episodes", "1",
              "--cached", "--resolution", "40", "--out", str(tmp_path / "run"))
    assert res.returncode == 2 and res.stderr.startswith("error:") and "cache" in res.stderr


def test_bench_counts_the_renders_the_env_needed():
    """The benchmark's render count is the number of state changes of its action sequence
    (replayed here on the state graph, independently of the env); its cached part covers
    every state of the scene."""
    from navsim.bench import _actions, bench_nav

    steps = 40
    res = bench_nav(resolution=16, steps=steps, cached_steps=2000, room=ROOM, index=INDEX,
                    repeats=1)
    env = ObjectNavEnv(split="val", rooms=ROOM, scenes=(INDEX,), resolution=16,
                       max_steps=10**9)
    env.reset(seed=0)
    state, visited = env.unwrapped._state, []
    grid = generate_scene(ROOM, INDEX).grid()
    for a in _actions(steps):
        state = int(grid.transitions[state, a])
        visited.append(state)
    env.close()
    # the first view after the first step, then one render per change of state
    renders = 1 + sum(b != a for a, b in zip(visited, visited[1:], strict=False))
    assert res["renders_per_step"] == round(renders / steps, 3)
    assert res["cache_states"] == grid.n_states


def test_a_stopped_build_continues_where_it_stopped(tmp_path):
    """Without --force a scene the manifest holds with its files is not rendered again; one
    whose files went missing is."""
    folder = tmp_path / "c"
    build(folder, CacheSettings(RES), [(ROOM, INDEX)], True, None, 1)
    first = folder / "scenes" / generate_scene(ROOM, INDEX).name
    stamp = {f.name: f.stat().st_mtime_ns for f in first.iterdir()}
    man = build(folder, CacheSettings(RES), [(ROOM, INDEX), (ROOM, 22)], True, None, 1)
    assert set(man["scenes"]) == {generate_scene(ROOM, INDEX).name, generate_scene(ROOM, 22).name}
    assert {f.name: f.stat().st_mtime_ns for f in first.iterdir()} == stamp
    (first / "rgb.npy").unlink()
    build(folder, CacheSettings(RES), [(ROOM, INDEX), (ROOM, 22)], True, None, 1)
    assert (first / "rgb.npy").is_file() and (first / "graph.npz").stat().st_mtime_ns > stamp[
        "graph.npz"]


def test_force_keeps_other_scenes_and_wipes_other_settings(tmp_path):
    folder = tmp_path / "c"
    build(folder, CacheSettings(RES), [(ROOM, INDEX)], True, None, 1)
    build(folder, CacheSettings(RES), [(ROOM, 22)], True, None, 1, force=True)
    names = set(json.loads((folder / "manifest.json").read_text())["scenes"])
    assert names == {generate_scene(ROOM, INDEX).name, generate_scene(ROOM, 22).name}
    build(folder, CacheSettings(RES + 8), [(ROOM, 22)], True, None, 1, force=True)
    man = json.loads((folder / "manifest.json").read_text())
    assert set(man["scenes"]) == {generate_scene(ROOM, 22).name}
    assert sorted(p.name for p in (folder / "scenes").iterdir()) == [generate_scene(ROOM, 22).name]
