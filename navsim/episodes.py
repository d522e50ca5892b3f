"""Episodes: training episodes drawn from the env's RNG, fixed seeded lists for val and test.

An episode is a scene, a target category present in it and a start state: a free lattice
point, a yaw and horizon 0°. Where the point may lie is the *start rule*:

- ``uniform`` (default, SAVN's protocol): any state of the scene's graph, point and yaw
  uniform, horizon 0° (SAVN's offline controller draws a random stored state and sets its
  horizon to 0). Some starts are already successes (then L* = 1: just Stop), which is part
  of why a random agent scores SR 8 % in the thesis.
- ``far`` (the earlier rule, kept for ablations): a point farther than the success
  distance from every instance of the target, so Stop at the start never succeeds.

Every lattice point of a scene lies in its one connected free region, so every start
reaches every target. Val and test hold 250 episodes per room type (50 per scene), as
SAVN's evaluation, identical for every method and machine; the lists of the two rules
differ (their seeds differ), so records made under one rule never pass for the other.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from functools import lru_cache

import numpy as np

from navsim.catalog import ROOM_TYPES, SPLITS, TARGETS, check_room, check_split
from navsim.generator import generate_scene
from navsim.grid import N_YAW, NavGrid, rect_distance

EVAL_EPISODES_PER_ROOM = 250
START_RULES = ("uniform", "far")
DEFAULT_START_RULE = "uniform"
# Keeps the stream of the fixed val/test lists apart from other seeded draws.
FIXED_LIST_SALT = 3


def check_start_rule(rule: str) -> str:
    if rule not in START_RULES:
        raise ValueError(f"unknown start rule {rule!r}; valid choices: {', '.join(START_RULES)}")
    return rule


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


def start_cells(room: str, index: int, target: str, distance: float,
                rule: str = DEFAULT_START_RULE) -> np.ndarray:
    """The cells a start may use under `rule`: every cell (uniform), or those farther than
    `distance` from every instance of `target` (far)."""
    scene = generate_scene(room, index)
    grid = scene.grid()
    if check_start_rule(rule) == "uniform":
        return np.arange(len(grid.cells))
    px, py = grid.xy[:, 0], grid.xy[:, 1]
    far = np.ones(len(grid.cells), bool)
    for k in scene.instances(target):
        far &= rect_distance(px, py, scene.items[k].footprint) > distance
    return np.flatnonzero(far)


@lru_cache(maxsize=4096)
def _start_cells(room: str, index: int, target: str, distance: float, rule: str) -> np.ndarray:
    return start_cells(room, index, target, distance, rule)


def sample_episode(
    rng: np.random.Generator,
    rooms: tuple[str, ...],
    scenes: tuple[int, ...],
    targets: dict[str, tuple[str, ...]],
    distance: float,
    rule: str = DEFAULT_START_RULE,
) -> Episode:
    """A random episode: room type, scene, target and start (by `rule`) drawn from `rng`."""
    room = rooms[int(rng.integers(len(rooms)))]
    index = int(scenes[int(rng.integers(len(scenes)))])
    options = targets[room]
    target = options[int(rng.integers(len(options)))]
    cells = _start_cells(room, index, target, distance, check_start_rule(rule))
    return Episode(
        room, index, target, int(cells[int(rng.integers(len(cells)))]), int(rng.integers(N_YAW))
    )


def _list_seed(split: str, room: str, distance: float, rule: str) -> list[int]:
    seed = [ROOM_TYPES.index(room), list(SPLITS).index(split), int(round(distance * 100)),
            FIXED_LIST_SALT]
    # the far rule keeps the seed its lists always had, so they stay the same lists
    return seed if rule == "far" else [*seed, START_RULES.index(rule)]


@lru_cache(maxsize=64)
def fixed_episodes(split: str, room: str, distance: float,
                   rule: str = DEFAULT_START_RULE) -> tuple[Episode, ...]:
    """The evaluation list of `split` (val or test) for `room` under the start `rule`:
    250 seeded episodes, computed (never stored), the same on every machine."""
    check_split(split)
    check_room(room)
    check_start_rule(rule)
    if split == "train":
        raise ValueError("fixed episode lists exist for val and test only")
    rng = np.random.default_rng(_list_seed(split, room, distance, rule))
    scenes = tuple(SPLITS[split])
    out = []
    for e in range(EVAL_EPISODES_PER_ROOM):
        index = scenes[e % len(scenes)]
        target = TARGETS[room][int(rng.integers(len(TARGETS[room])))]
        cells = _start_cells(room, index, target, distance, rule)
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
