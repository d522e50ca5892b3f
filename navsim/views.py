"""Where observations come from: live PyBullet rendering (`LiveViews`) or the offline cache.

Both give, per discrete state, the RGB view, the categories visible in it (from the view's
own segmentation mask, the `VisibilityConfig` pixel threshold scaled to the resolution),
the pose and the state graph. `navsim.cache.CachedViews` is the table-look-up twin.
"""

from __future__ import annotations

import numpy as np

from navsim.catalog import CATEGORIES, STRUCTURE
from navsim.generator import generate_scene
from navsim.visibility import VisibilityConfig, pixel_counts
from navsim.world import World

OBJECT_CATEGORY = np.array([c not in STRUCTURE for c in CATEGORIES])


def pixel_threshold(resolution: int, vis: VisibilityConfig = VisibilityConfig()) -> int:
    return max(1, round(vis.min_pixels * (resolution / vis.resolution) ** 2))


def visible_categories(seg: np.ndarray, category_of_item: np.ndarray, threshold: int) -> np.ndarray:
    """Sorted category ids of the non-structure items with >= threshold pixels in `seg`."""
    counts = pixel_counts(seg)
    cats = {int(category_of_item[k]) for k, n in counts.items() if n >= threshold}
    return np.array(sorted(c for c in cats if OBJECT_CATEGORY[c]), np.int16)


class LiveViews:
    """Renders every observation with PyBullet's CPU renderer."""

    has_rgb = True

    def __init__(self, resolution: int):
        self.resolution = int(resolution)
        self.threshold = pixel_threshold(self.resolution)
        self.world = World()
        self._last: tuple[int, np.ndarray, np.ndarray] | None = None

    def load(self, room: str, index: int):
        scene = generate_scene(room, index)
        self.world.load(scene)
        self.grid = scene.grid()
        self.transitions = self.grid.transitions
        self._last = None
        return scene

    def _view(self, state: int) -> tuple[np.ndarray, np.ndarray]:
        if self._last is None or self._last[0] != state:
            x, y, yaw, hor = self.grid.pose(state)
            rgb, seg = self.world.render(x, y, yaw, hor, self.resolution)
            cats = visible_categories(seg, self.world.category_of_item, self.threshold)
            self._last = (state, rgb, cats)
        return self._last[1], self._last[2]

    def observe(self, state: int) -> dict:
        return {"rgb": self._view(state)[0].copy()}

    def rgb(self, state: int) -> np.ndarray:
        return self._view(state)[0]

    def visible(self, state: int) -> tuple[str, ...]:
        return tuple(CATEGORIES[c] for c in self._view(state)[1])

    def pose(self, state: int) -> tuple[float, float, float, float]:
        return self.grid.pose(state)

    def close(self) -> None:
        self.world.close()
