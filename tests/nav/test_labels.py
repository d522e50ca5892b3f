"""Per-cell labels from the renderer, on a staged scene whose pixels are known in advance.

The camera stands at (1, 1), eye height 1.5 m, looking along +x (FOV 90°, so the focal
length is R/2 px). A panel facing it 1 m ahead, spanning y 1.0..1.5 and z 1.5..2.0, fills
exactly the columns and rows R/4..R/2 (left of and above the centre): cell (1, 1) of a 4 x 4
grid. Behind it a wall at x = 3 (2 m deep); behind the wall a bowl nobody can see.
"""

import numpy as np
import pytest

from navsim.catalog import CATEGORY_INDEX
from navsim.labels import (
    cell_counts,
    cell_mean,
    cell_min_distance,
    cell_of_pixel,
    metric_depth,
    render_labelled,
)
from navsim.parts import Part
from navsim.scene import Item, Scene
from navsim.world import World

POSE = (1.0, 1.0, 0.0, 0.0)
INSET = 0.004  # keeps the panel's edges off the cell borders' pixel centres


def _panel_scene() -> Scene:
    def item(cat, pos, half, colour):
        size = tuple(2 * h for h in half)
        return Item(cat, pos, 0, size, (Part("box", half, (0, 0, half[2]), colour),))

    h = 0.25 - INSET
    panel = item("box", (2.005, 1.25, 1.5 + INSET), (0.005, h, h), (0.8, 0.2, 0.2, 1))
    wall = item("wall", (3.05, 1.0, -2.0), (0.05, 4.0, 4.0), (0.9, 0.9, 0.9, 1))
    hidden = item("bowl", (3.5, 1.0, 1.0), (0.1, 0.1, 0.1), (0.2, 0.2, 0.9, 1))
    return Scene("kitchen", 1, 4.0, 2.0, (wall, panel, hidden))


@pytest.fixture(scope="module")
def labelled():
    world = World()
    world.load(_panel_scene())
    out = {res: render_labelled(world, POSE, res, grid=4) for res in (64, 128)}
    world.close()
    return out


@pytest.mark.parametrize("res", [64, 128])
def test_panel_pixels_fall_in_the_cell_geometry_predicts(labelled, res):
    _, lab = labelled[res]
    box, wall, bowl = (CATEGORY_INDEX[c] for c in ("box", "wall", "bowl"))
    side = res // 4
    cell = side**2
    panel = lab.counts[box]
    # TinyRenderer samples pixels at integer coordinates: the inset costs one row and one
    # column of the cell, never a pixel of a neighbour
    assert (side - 1) ** 2 <= panel[1, 1] <= cell
    assert panel.sum() == panel[1, 1]  # and nothing anywhere else
    # the wall fills every other cell completely (it spans the whole field of view)
    others = np.ones((4, 4), bool)
    others[1, 1] = False
    assert (lab.counts[wall][others] == cell).all()
    assert lab.counts[bowl].sum() == 0 and lab.visible[bowl] == 0
    assert lab.visible[box] == lab.visible[wall] == 1


@pytest.mark.parametrize("res", [64, 128])
def test_depth_and_distance_labels_are_the_staged_metres(labelled, res):
    _, lab = labelled[res]
    box, bowl = CATEGORY_INDEX["box"], CATEGORY_INDEX["bowl"]
    side = res // 4
    depth = lab.depth.astype(np.float32)
    # a fronto-parallel wall has the same z-depth in every pixel: 2 m; the panel 1 m
    others = np.ones((4, 4), bool)
    others[1, 1] = False
    assert np.allclose(depth[others], 2.0, atol=1e-2)
    n = int(lab.counts[box, 1, 1])  # the rest of the cell shows the wall
    assert depth[1, 1] == pytest.approx((n * 1.0 + (side**2 - n) * 2.0) / side**2, abs=2e-3)
    # floor distance from the agent to the panel's footprint (its front face at x = 2.0)
    dist = lab.distance.astype(np.float32)
    assert dist[box, 1, 1] == pytest.approx(1.0, abs=1e-3)
    assert np.isinf(np.delete(dist[box].ravel(), 5)).all()
    assert np.isinf(dist[bowl]).all()  # behind the wall: never a distance label


def test_rgb_is_the_plain_render(labelled):
    world = World()
    world.load(_panel_scene())
    rgb, _ = world.render(*POSE, 128, seg=False)
    world.close()
    assert np.array_equal(labelled[128][0], rgb)


def test_cell_helpers_on_hand_made_images():
    assert cell_of_pixel(10, 3)[0].tolist() == [0, 0, 0, 0, 1, 1, 1, 2, 2, 2]
    assert cell_of_pixel(10, 3)[:, 0].tolist() == [0, 0, 0, 0, 3, 3, 3, 6, 6, 6]
    values = -np.ones((4, 4), int)
    values[0, 0] = values[0, 1] = 2
    values[3, 3] = 0
    counts = cell_counts(values, 3, 2)
    assert counts.shape == (3, 2, 2)
    assert counts[2, 0, 0] == 2 and counts[0, 1, 1] == 1 and counts.sum() == 3
    img = np.arange(16, dtype=float).reshape(4, 4)
    assert cell_mean(img, 2).tolist() == [[2.5, 4.5], [10.5, 12.5]]
    # near plane 0.02 m, far plane 12 m: buffer 0 is the near plane, 1 the far one
    assert metric_depth(np.array([0.0, 1.0])) == pytest.approx([0.02, 12.0], rel=1e-5)
    # two instances of category 7 (items 0, 1) and one of 9 (item 2, not visible by the
    # success rule): the nearer instance wins where both show, item 2 never counts
    seg = -np.ones((4, 4), int)
    seg[0, :] = 0
    seg[0, 3] = seg[1, 3] = 1
    seg[3, 0] = 2
    dist = cell_min_distance(seg, np.array([2.0, 0.5, 0.1]), np.array([True, True, False]),
                             np.array([7, 7, 9]), 2)
    assert dist[7].tolist() == [[2.0, 0.5], [np.inf, np.inf]]
    assert np.isinf(dist[9]).all()
    with pytest.raises(ValueError, match="cannot be cut"):
        cell_of_pixel(4, 5)


def test_cell_mean_leaves_out_nan_pixels():
    # TinyRenderer's depth buffer holds NaN in some pixels of walls seen at grazing angles
    img = np.ones((4, 4))
    img[0, 0] = np.nan
    img[2:, 2:] = np.nan
    out = cell_mean(img, 2)
    assert out[0, 0] == 1.0 and out[0, 1] == 1.0 and np.isnan(out[1, 1])
