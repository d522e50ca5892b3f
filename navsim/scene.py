"""The scene types every part of the house world shares: `Item` (one object instance),
`Scene` (a generated room with its items and its navigation grid), `Rect` (a floor
footprint) and `WALL_HEIGHT`. The generator builds them; walls, the PyBullet world, the
visibility maps and the cache read them.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

from navsim.catalog import scene_name
from navsim.grid import NavGrid
from navsim.parts import Part

Rect = tuple[float, float, float, float]
"""A floor footprint (x0, y0, x1, y1) in metres."""
WALL_HEIGHT = 2.6
"""Height of every room's walls (m)."""


@dataclass(frozen=True)
class Item:
    """One object instance: a category, a pose and the parts it is drawn with."""

    category: str
    """Catalog category (see `navsim.catalog`)."""
    pos: tuple[float, float, float]
    """Base centre (m); z is the surface it stands on."""
    quarter: int
    """Yaw in quarter turns; its front (+y local) faces (-sin, cos)(quarter*90°)."""
    size: tuple[float, float, float]
    """(w, d, h) in its own frame."""
    parts: tuple[Part, ...]
    """The primitives it is drawn with, in its own frame."""
    parent: int = -1
    """Index of the receptacle it stands on, -1 floor or wall."""
    blocks: bool = False
    """An obstacle on the floor for the agent."""

    @property
    def footprint(self) -> Rect:
        w, d, _ = self.size
        if self.quarter % 2:
            w, d = d, w
        x, y, _ = self.pos
        return (x - w / 2, y - d / 2, x + w / 2, y + d / 2)


@dataclass(frozen=True)
class Scene:
    """A generated room: its size and every item (structure included)."""

    room_type: str
    """Room type (see `navsim.catalog.ROOM_TYPES`)."""
    index: int
    """Scene index 1..30 (1-20 train, 21-25 val, 26-30 test)."""
    width: float
    """Extent along x (m)."""
    depth: float
    """Extent along y (m)."""
    items: tuple[Item, ...]
    """Every item, structure (floor, walls, door) included."""
    attempt: int = 0
    """Which sub-seed produced it."""
    height: float = WALL_HEIGHT
    """Wall height (m)."""

    @property
    def name(self) -> str:
        return scene_name(self.room_type, self.index)

    def instances(self, category: str) -> list[int]:
        return [i for i, it in enumerate(self.items) if it.category == category]

    def obstacles(self) -> list[Rect]:
        return [it.footprint for it in self.items if it.blocks]

    def grid(self) -> NavGrid:
        return _grid(self)


@lru_cache(maxsize=256)
def _grid(scene: Scene) -> NavGrid:
    return NavGrid.build(scene.width, scene.depth, scene.obstacles())
