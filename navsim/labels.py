"""Per-cell supervision the renderer gives for free: which categories each cell of a view
shows, how far away they are, and how deep the cell is.

A view of side R is cut into G x G cells (row-major, row 0 at the top of the image, as
PyBullet returns it). For a view rendered at (x, y, yaw, horizon):

- ``counts[c, i, j]``: pixels of category c (segmentation mask -> item -> category) in
  cell (i, j), at the view's own resolution;
- ``distance[c, i, j]``: the smallest floor distance from the agent to the footprint of an
  instance of c that is *visible* by the success rule (`navsim.visibility`: at least
  `min_pixels` pixels in the 64 px mask) and has a pixel in the cell; +inf when none. So
  ``distance[c] <= d`` somewhere exactly when Stop for target c succeeds within d;
- ``depth[i, j]``: the mean z-depth (m, along the optical axis) of the cell's pixels, from
  the depth buffer (TinyRenderer leaves NaN in some pixels of some walls seen at grazing
  angles: those are left out, and a cell with nothing else is NaN, no label);
- ``visible[c]``: the view-level label of today's mAP, category c visible by the success
  rule's mask.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from navsim.catalog import CATEGORIES
from navsim.grid import rect_distance
from navsim.visibility import VisibilityConfig, pixel_counts
from navsim.world import FAR, NEAR, World

N_CATEGORIES = len(CATEGORIES)


def metric_depth(buffer: np.ndarray, near: float = NEAR, far: float = FAR) -> np.ndarray:
    """z-depth in metres from an OpenGL-style depth buffer in [0, 1] (PyBullet's)."""
    d = np.asarray(buffer, np.float64)
    return (far * near / (far - (far - near) * d)).astype(np.float32)


def cell_of_pixel(resolution: int, grid: int) -> np.ndarray:
    """(R, R) cell index (row-major over G x G) of every pixel; R need not divide by G."""
    if not 1 <= grid <= resolution:
        raise ValueError(f"a {resolution} px view cannot be cut into {grid} x {grid} cells")
    band = np.arange(resolution) * grid // resolution
    return band[:, None] * grid + band[None, :]


def cell_counts(values: np.ndarray, n_values: int, grid: int) -> np.ndarray:
    """(n_values, G, G) pixel counts of each value in each cell; values < 0 are ignored."""
    cells = cell_of_pixel(values.shape[0], grid)
    keep = values >= 0
    flat = values[keep].astype(np.int64) * grid * grid + cells[keep]
    return np.bincount(flat, minlength=n_values * grid * grid).reshape(n_values, grid, grid)


def cell_mean(values: np.ndarray, grid: int) -> np.ndarray:
    """(G, G) mean of a per-pixel float image over each cell, NaN pixels left out (NaN for a
    cell without any other)."""
    cells = cell_of_pixel(values.shape[0], grid).ravel()
    v = values.ravel()
    ok = np.isfinite(v)
    sums = np.bincount(cells[ok], weights=v[ok], minlength=grid * grid)
    n = np.bincount(cells[ok], minlength=grid * grid)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(n > 0, sums / np.maximum(n, 1), np.nan).reshape(grid, grid)


def cell_min_distance(seg: np.ndarray, item_distance: np.ndarray, eligible: np.ndarray,
                      category_of_item: np.ndarray, grid: int) -> np.ndarray:
    """(N_CATEGORIES, G, G): per category and cell, the least `item_distance` of the
    `eligible` items with a pixel in the cell (+inf when none)."""
    out = np.full((N_CATEGORIES, grid * grid), np.inf, np.float32)
    cells = cell_of_pixel(seg.shape[0], grid)
    for k in np.flatnonzero(eligible):
        hit = np.unique(cells[seg == k])
        if hit.size:
            c = category_of_item[k]
            out[c, hit] = np.minimum(out[c, hit], item_distance[k])
    return out.reshape(N_CATEGORIES, grid, grid)


@dataclass
class ViewLabels:
    """The supervision of one view (see the module docstring)."""

    counts: np.ndarray
    """(N_CATEGORIES, G, G) uint16 pixels per category and cell."""
    distance: np.ndarray
    """(N_CATEGORIES, G, G) float16 floor distance (m) of the nearest visible instance."""
    depth: np.ndarray
    """(G, G) float16 mean z-depth (m)."""
    visible: np.ndarray
    """(N_CATEGORIES,) uint8, visible by the success rule."""


def render_labelled(world: World, pose: tuple[float, float, float, float], resolution: int,
                    grid: int, vis: VisibilityConfig = VisibilityConfig()
                    ) -> tuple[np.ndarray, ViewLabels]:
    """RGB (R x R x 3 uint8) of `pose` in the world's loaded scene, and its labels. Costs
    one render at `resolution` and one at the visibility resolution (the success rule's
    mask, a quarter of the pixels at 128 px)."""
    rgb, seg, depth = world.render_depth(*pose, resolution)
    if resolution == vis.resolution:
        seg_vis = seg
    else:
        _, seg_vis = world.render(*pose, vis.resolution)
    scene = world.scene
    n_items = len(scene.items)
    eligible = np.zeros(n_items, bool)
    for k, n in pixel_counts(seg_vis).items():
        eligible[k] = n >= vis.min_pixels
    x, y = pose[0], pose[1]
    dist = np.array([float(rect_distance(np.float64(x), np.float64(y), it.footprint))
                     for it in scene.items], np.float32)
    cat = world.category_of_item
    seg_cat = np.where(seg >= 0, cat[np.maximum(seg, 0)], -1)
    visible = np.zeros(N_CATEGORIES, np.uint8)
    visible[cat[eligible]] = 1
    labels = ViewLabels(
        counts=np.minimum(cell_counts(seg_cat, N_CATEGORIES, grid), 65535).astype(np.uint16),
        distance=cell_min_distance(seg, dist, eligible, cat, grid).astype(np.float16),
        depth=cell_mean(metric_depth(depth), grid).astype(np.float16),
        visible=visible)
    return rgb, labels
