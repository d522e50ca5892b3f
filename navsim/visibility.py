"""Which objects the agent sees, and the states where Stop succeeds.

An item is *visible* in a state when at least `min_pixels` pixels of the segmentation mask
(rendered at `resolution`, a setting independent of the observation size) belong to it.
A state *satisfies the success rule* for a target category when an instance of the target
is visible and the agent's position is within `distance` metres (on the floor plane) of
the instance's footprint.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from navsim.grid import HORIZONS, N_YAW, NavGrid, rect_distance
from navsim.scene import Scene
from navsim.world import EYE_HEIGHT, NEAR, World


@dataclass(frozen=True)
class VisibilityConfig:
    """How visibility is decided (part of every cache fingerprint)."""

    resolution: int = 64
    """Side of the segmentation image used for visibility (px)."""
    min_pixels: int = 2
    """Pixels an item needs in it to count as visible."""


def pixel_counts(seg: np.ndarray) -> dict[int, int]:
    """item index -> number of pixels, for every item in a segmentation image."""
    flat = np.asarray(seg).ravel()
    counts = np.bincount(flat[flat >= 0])  # a scene holds tens of items: no sort needed
    ids = np.flatnonzero(counts)
    return dict(zip(ids.tolist(), counts[ids].tolist(), strict=True))


def _corners(item, margin: float = 0.08) -> np.ndarray:
    x0, y0, x1, y1 = item.footprint
    z0, z1 = item.pos[2] - margin, item.pos[2] + item.size[2] + margin
    return np.array(
        [
            (x, y, z)
            for x in (x0 - margin, x1 + margin)
            for y in (y0 - margin, y1 + margin)
            for z in (z0, z1)
        ]
    )


def may_see(corners: np.ndarray, x: float, y: float, yaw_deg: float, hor_deg: float) -> bool:
    """Conservative frustum test (FOV 90°): False only if the box is surely out of view."""
    yaw, hor = math.radians(yaw_deg), math.radians(hor_deg)
    f = np.array([math.cos(yaw) * math.cos(hor), math.sin(yaw) * math.cos(hor), -math.sin(hor)])
    r = np.array([math.sin(yaw), -math.cos(yaw), 0.0])
    u = np.cross(r, f)
    v = corners - np.array([x, y, EYE_HEIGHT])
    zc, xc, yc = v @ f, v @ r, v @ u
    return not (
        np.all(xc > zc)
        or np.all(xc < -zc)
        or np.all(yc > zc)
        or np.all(yc < -zc)
        or np.all(zc < NEAR)
    )


def candidate_states(scene: Scene, grid: NavGrid, targets, distance: float) -> dict[int, list]:
    """state -> target items it may see within `distance` (the frustum test is conservative)."""
    px, py = grid.xy[:, 0], grid.xy[:, 1]
    out: dict[int, list] = {}
    for target in targets:
        for k in scene.instances(target):
            item = scene.items[k]
            corners = _corners(item)
            for cell in np.flatnonzero(rect_distance(px, py, item.footprint) <= distance):
                x, y = grid.xy[cell]
                for yaw in range(N_YAW):
                    for h, hor in enumerate(HORIZONS):
                        if may_see(corners, x, y, 45.0 * yaw, hor):
                            out.setdefault(grid.state(int(cell), yaw, h), []).append(k)
    return out


def success_sets(
    scene: Scene, grid: NavGrid, world: World, targets, distance: float, vis: VisibilityConfig
) -> dict[str, np.ndarray]:
    """target -> every state where Stop succeeds (sorted state ids); one render per state."""
    return success_sets_within(scene, grid, world, targets, (distance,), vis)[distance]


def success_sets_within(
    scene: Scene, grid: NavGrid, world: World, targets, distances, vis: VisibilityConfig
) -> dict[float, dict[str, np.ndarray]]:
    """`success_sets` for several distances at once: the candidates of the largest include
    every other's, so each state is rendered once."""
    world.load(scene)
    far = max(distances)
    found = {d: {t: [] for t in targets} for d in distances}
    px, py = grid.xy[:, 0], grid.xy[:, 1]
    for s, items in sorted(candidate_states(scene, grid, targets, far).items()):
        x, y, yaw, hor = grid.pose(s)
        _, seg = world.render(x, y, yaw, hor, vis.resolution)
        counts = pixel_counts(seg)
        cell = grid.unpack(s)[0]
        for k in items:
            if counts.get(k, 0) >= vis.min_pixels:
                item = scene.items[k]
                gap = float(rect_distance(px[cell], py[cell], item.footprint))
                for d in distances:
                    if gap <= d:
                        found[d][item.category].append(s)
    return {d: {t: np.unique(np.asarray(v, np.int64)) for t, v in f.items()}
            for d, f in found.items()}
