"""Ground truth per scene: success states per target and BFS distances to them.

Success sets cost about a second of rendering per scene, so they are memoised in memory
and on disk (under the oih cache folder), keyed by a hash of the scene itself, the success
distance and the visibility settings: a changed generator or setting never reuses them.
"""

from __future__ import annotations

import hashlib
from functools import lru_cache
from pathlib import Path

import numpy as np

from navsim.catalog import TARGETS
from navsim.generator import generate_scene
from navsim.scene import Scene
from navsim.visibility import VisibilityConfig, success_sets, success_sets_within
from navsim.world import RENDERER, World
from reports.records import atomic_write, cache_root

SETUP_DISTANCE = {1: 1.0, 2: 1.5}


def nav_cache_dir() -> Path:
    """The house world's part of the oih cache (caches, encoder, prior, success sets)."""
    return cache_root() / "nav"


def setup_distance(setup: int) -> float:
    if setup not in SETUP_DISTANCE:
        raise ValueError(f"unknown setup {setup}; valid choices: 1 (1.0 m), 2 (1.5 m)")
    return SETUP_DISTANCE[setup]


def scene_hash(scene: Scene) -> str:
    return hashlib.sha1(repr(scene).encode()).hexdigest()[:16]


_world: World | None = None


def _shared_world() -> World:
    global _world
    if _world is None:
        _world = World()
    return _world


def _success_path(scene: Scene, distance: float, vis: VisibilityConfig) -> Path:
    key = (f"{scene.name}-{scene_hash(scene)}-d{distance:g}-r{vis.resolution}-p{vis.min_pixels}"
           f"-{RENDERER}")
    return nav_cache_dir() / "success" / f"{key}.npz"


def _read_success(path: Path, room: str) -> dict[str, np.ndarray] | None:
    if not path.is_file():
        return None
    try:
        with np.load(path) as data:
            return {t: data[t] for t in TARGETS[room]}
    except (OSError, KeyError, ValueError):
        return None


def _write_success(path: Path, sets: dict[str, np.ndarray]) -> None:
    def write(tmp: Path) -> None:
        with tmp.open("wb") as fh:
            np.savez(fh, **sets)

    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        atomic_write(path, write)  # parallel workers may compute the same scene
    except OSError:
        pass  # a read-only cache only costs time


@lru_cache(maxsize=512)
def scene_success(
    room: str, index: int, distance: float, vis: VisibilityConfig = VisibilityConfig()
) -> dict[str, np.ndarray]:
    """target -> success states of scene (room, index), from disk when already computed."""
    scene = generate_scene(room, index)
    path = _success_path(scene, distance, vis)
    sets = _read_success(path, room)
    if sets is None:
        sets = success_sets(scene, scene.grid(), _shared_world(), TARGETS[room], distance, vis)
        _write_success(path, sets)
    return sets


def precompute_success(room: str, index: int, vis: VisibilityConfig = VisibilityConfig()
                       ) -> None:
    """Put the success sets of every setup of a scene on disk in one rendering pass (the
    candidate states of the widest setup include the others'); `scene_success` then reads
    them."""
    scene = generate_scene(room, index)
    paths = {d: _success_path(scene, d, vis) for d in SETUP_DISTANCE.values()}
    missing = [d for d, p in paths.items() if _read_success(p, room) is None]
    if not missing:
        return
    sets = success_sets_within(scene, scene.grid(), _shared_world(), TARGETS[room], missing,
                               vis)
    for d in missing:
        _write_success(paths[d], sets[d])


@lru_cache(maxsize=2048)
def distances(
    room: str, index: int, target: str, distance: float, vis: VisibilityConfig = VisibilityConfig()
) -> np.ndarray:
    """BFS distance (actions, Stop excluded) from every state to the nearest success state."""
    goal = scene_success(room, index, distance, vis)[target]
    return generate_scene(room, index).grid().distances_to(goal)
