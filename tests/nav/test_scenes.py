"""The procedural rooms: determinism, splits, targets, anchoring, receptacles, rendering."""

import numpy as np
import pytest

from navsim.catalog import (
    CATEGORIES,
    ROOM_TYPES,
    SPLITS,
    TARGETS,
    CatalogError,
    check_index,
    split_of,
)
from navsim.generator import generate_scene
from navsim.recipes import CHILDREN


def _fresh(room, index):
    generate_scene.cache_clear()
    return generate_scene(room, index)


def test_generator_is_deterministic():
    for room in ROOM_TYPES:
        a = _fresh(room, 7)
        b = _fresh(room, 7)
        assert repr(a) == repr(b)
        assert repr(a) != repr(_fresh(room, 8))


def test_splits_partition_thirty_scenes():
    assert [list(r) for r in SPLITS.values()] == [
        list(range(1, 21)),
        list(range(21, 26)),
        list(range(26, 31)),
    ]
    assert split_of(1) == "train" and split_of(21) == "val" and split_of(30) == "test"
    with pytest.raises(CatalogError):
        check_index(31)
    with pytest.raises(CatalogError):
        generate_scene("garage", 1)
    with pytest.raises(CatalogError):
        generate_scene("kitchen", 0)


@pytest.mark.parametrize("room", ROOM_TYPES)
def test_every_scene_has_its_targets_and_varies(room):
    sizes, colours = set(), set()
    for index in range(1, 31):
        scene = generate_scene(room, index)
        cats = {it.category for it in scene.items}
        assert set(TARGETS[room]) <= cats, (scene.name, set(TARGETS[room]) - cats)
        assert {"floor", "wall", "ceiling", "door", "light_switch"} <= cats
        assert all(it.category in CATEGORIES for it in scene.items)
        sizes.add((scene.width, scene.depth))
        for it in scene.items:
            if it.category == TARGETS[room][0]:
                colours.add(tuple(round(c, 3) for c in it.parts[0].rgba))
                sizes.add(it.size)
    assert len(sizes) > 10 and len(colours) > 10  # shapes, sizes and colours vary


@pytest.mark.parametrize("room", ROOM_TYPES)
def test_layout_rules(room):
    for index in (1, 11, 21, 26):
        scene = generate_scene(room, index)
        W, D = scene.width, scene.depth
        blocking = [it for it in scene.items if it.blocks]
        for a in blocking:
            x0, y0, x1, y1 = a.footprint
            assert -1e-6 <= x0 and x1 <= W + 1e-6 and -1e-6 <= y0 and y1 <= D + 1e-6
            wall = min(x0, y0, W - x1, D - y1)
            if a.category not in ("dining_table", "coffee_table", "chair", "rug"):
                assert wall < 0.1, (scene.name, a.category, wall)  # anchored to a wall
        for it in scene.items:
            if it.parent >= 0:  # small objects stand on receptacles that may hold them
                host = scene.items[it.parent]
                assert CHILDREN[room][host.category].get(it.category, 0) > 0
                hx0, hy0, hx1, hy1 = host.footprint
                assert (
                    hx0 - 0.01 <= it.pos[0] <= hx1 + 0.01 and hy0 - 0.01 <= it.pos[1] <= hy1 + 0.01
                )
        grid = scene.grid()
        assert len(grid.cells) >= 20


def test_camera_sees_the_room():
    from navsim.world import World

    scene = generate_scene("kitchen", 3)
    world = World()
    world.load(scene)
    grid = scene.grid()
    x, y, yaw, hor = grid.pose(grid.state(len(grid.cells) // 2, 2, 0))
    rgb, seg = world.render(x, y, yaw, hor, 64)
    assert rgb.shape == (64, 64, 3) and rgb.dtype == np.uint8 and rgb.std() > 5
    assert seg.shape == (64, 64) and seg.min() >= 0  # closed room: every pixel hits an item
    cats = {scene.items[k].category for k in np.unique(seg)}
    assert len(cats) >= 3
    world.close()


def test_high_instances_never_stand_in_for_a_reachable_target():
    """A box on top of a fridge is hidden by the fridge from every point near enough, so a
    layout whose only box is up there is redrawn (kitchen 7 was such a layout once)."""
    from navsim.generator import LOOK_UP_LIMIT

    for index in range(1, 31):
        scene = generate_scene("kitchen", index)
        for target in TARGETS["kitchen"]:
            low = [k for k in scene.instances(target) if scene.items[k].pos[2] < LOOK_UP_LIMIT]
            assert low, (scene.name, target)
