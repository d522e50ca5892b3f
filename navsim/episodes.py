"""Episodes: training episodes drawn from the env's RNG, fixed seeded lists for val and test.

An episode is a scene, a target category present in it and a start state: a free point
farther than the success distance from every instance of the target (so Stop at the start
never succeeds), a yaw, horizon 0°. Val and test hold 250 episodes per room type (50 per
scene), as SAVN's evaluation, identical for every method and machine.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from functools import lru_cache

import numpy as np

from navsim.catalog import ROOM_TYPES, SPLITS, TARGETS, check_room, check_split
from navsim.generator import generate_scene
from navsim.grid import N_YAW, NavGrid, rect_distance

EVAL_EPISODES_PER_ROOM = 250
# Keeps the stream of the fixed val/test lists apart from other seeded draws.
FIXED_LIST_SALT = 3


@dataclass(frozen=True)
class Episode:
    """One navigation task."""

    room_type: str
    """Room type."""
    scene: int
    """Scene index 1..30."""
    target: str
    """Target category."""
    cell: int
    """Start point: index into the scene grid's cells."""
    yaw: int
    """Start yaw index (45° steps)."""

    @property
    def start_state(self) -> int:
        return NavGrid.state(self.cell, self.yaw, 0)

    def to_dict(self) -> dict:
        return asdict(self)


def start_cells(room: str, index: int, target: str, distance: float) -> np.ndarray:
    """Cells farther than `distance` from every instance of `target`."""
    scene = generate_scene(room, index)
    grid = scene.grid()
    px, py = grid.xy[:, 0], grid.xy[:, 1]
    far = np.ones(len(grid.cells), bool)
    for k in scene.instances(target):
        far &= rect_distance(px, py, scene.items[k].footprint) > distance
    return np.flatnonzero(far)


@lru_cache(maxsize=4096)
def _start_cells(room: str, index: int, target: str, distance: float) -> np.ndarray:
    return start_cells(room, index, target, distance)


def sample_episode(
    rng: np.random.Generator,
    rooms: tuple[str, ...],
    scenes: tuple[int, ...],
    targets: dict[str, tuple[str, ...]],
    distance: float,
) -> Episode:
    """A random episode: room type, scene, target and start drawn from `rng`."""
    room = rooms[int(rng.integers(len(rooms)))]
    index = int(scenes[int(rng.integers(len(scenes)))])
    options = targets[room]
    target = options[int(rng.integers(len(options)))]
    cells = _start_cells(room, index, target, distance)
    return Episode(
        room, index, target, int(cells[int(rng.integers(len(cells)))]), int(rng.integers(N_YAW))
    )


@lru_cache(maxsize=64)
def fixed_episodes(split: str, room: str, distance: float) -> tuple[Episode, ...]:
    """The evaluation list of `split` (val or test) for `room`: 250 seeded episodes."""
    check_split(split)
    check_room(room)
    if split == "train":
        raise ValueError("fixed episode lists exist for val and test only")
    seed = [ROOM_TYPES.index(room), list(SPLITS).index(split), int(round(distance * 100)),
            FIXED_LIST_SALT]
    rng = np.random.default_rng(seed)
    scenes = tuple(SPLITS[split])
    out = []
    for e in range(EVAL_EPISODES_PER_ROOM):
        index = scenes[e % len(scenes)]
        target = TARGETS[room][int(rng.integers(len(TARGETS[room])))]
        cells = _start_cells(room, index, target, distance)
        out.append(
            Episode(
                room,
                index,
                target,
                int(cells[int(rng.integers(len(cells)))]),
                int(rng.integers(N_YAW)),
            )
        )
    return tuple(out)
