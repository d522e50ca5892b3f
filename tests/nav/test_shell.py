"""The cast room shell against known geometry and against TinyRenderer's whole-scene render."""

import dataclasses

import numpy as np
import pytest

from navsim.generator import generate_scene
from navsim.labels import metric_depth
from navsim.shell import SHELL_CATEGORIES, RoomShell
from navsim.world import FOV, World

FACES = np.arange(6)


def _shell(width=4.0, depth=3.0, height=2.6):
    colors = np.arange(18).reshape(6, 3)
    return RoomShell(width, depth, height, colors, FACES + 100, FOV)


def test_cast_hits_the_faces_a_known_room_puts_there():
    # from (1, 1.5) at eye height 1.5 looking east (+x) in a 4 x 3 x 2.6 m room, 90° view
    face, z = _shell().cast((1.0, 1.5, 1.5), 0.0, 0.0, 128)
    assert face[64, 64] == 1 and z[64, 64] == pytest.approx(3.0, abs=1e-5)  # the east wall
    # bottom row: the ray (1, 0, -1) per unit forward meets the floor 1.5 m ahead
    assert face[127, 64] == 4 and z[127, 64] == pytest.approx(1.5, abs=1e-5)
    # top row samples y = 2 * 127 / 128 - 1: the ceiling, 1.1 m above the eye
    assert face[0, 64] == 5 and z[0, 64] == pytest.approx(1.1 / (2 * 127 / 128 - 1), abs=1e-5)
    # left column (x = -1) runs north (+y): the north wall is 1.5 m to the side, so the ray
    # (1, 1, 0) reaches it 1.5 m ahead, before the east wall
    assert face[64, 0] == 3 and z[64, 0] == pytest.approx(1.5, abs=1e-5)
    # right column samples x = 2 * 127 / 128 - 1 < 1, southwards: the south wall at 1.5 m
    assert face[64, 127] == 2 and z[64, 127] == pytest.approx(1.5 / (2 * 127 / 128 - 1), abs=1e-5)
    # the rays of a direction are kept between casts: another eye and another room see
    # their own walls
    face, z = _shell().cast((3.5, 1.5, 1.5), 0.0, 0.0, 128)
    assert face[64, 64] == 1 and z[64, 64] == pytest.approx(0.5, abs=1e-5)
    face, z = _shell(width=7.0, depth=1.0).cast((1.0, 0.5, 1.5), 0.0, 0.0, 128)
    assert face[64, 64] == 1 and z[64, 64] == pytest.approx(6.0, abs=1e-5)
    assert face[64, 0] == 3 and z[64, 0] == pytest.approx(0.5, abs=1e-5)


def test_cast_looking_down_sees_the_floor_at_eye_height():
    face, z = _shell().cast((2.0, 1.5, 1.5), 90.0, 89.0, 32)
    assert (face[12:20, 12:20] == 4).all()
    # pixel (16, 16) samples x = 0, y = 2 * 15 / 32 - 1: its ray falls sin 89° - y cos 89°
    # per unit forward, so it meets the floor 1.5 m below at that z-depth
    y = 2 * 15 / 32 - 1
    drop = np.sin(np.radians(89.0)) - y * np.cos(np.radians(89.0))
    assert z[16, 16] == pytest.approx(1.5 / drop, rel=1e-5)


@pytest.mark.parametrize("room,index", [("kitchen", 21), ("bathroom", 3), ("bedroom", 12),
                                        ("living_room", 27)])
def test_composed_views_match_tinyrenderer_but_for_its_artifacts(room, index):
    scene = generate_scene(room, index)
    grid = scene.grid()
    cast, whole = World(), World(cast_shell=False)
    cast.load(scene)
    whole.load(scene)
    shell = np.array([it.category in SHELL_CATEGORIES for it in scene.items])
    states = np.random.default_rng(index).choice(grid.n_states, 25, replace=False)
    objects = wrong_objects = seams = other = 0
    for s in states:
        pose = grid.pose(int(s))
        ra, sa, da = whole.render_depth(*pose, 96)
        rb, sb, db = cast.render_depth(*pose, 96)
        obj = ((sa >= 0) & ~shell[np.maximum(sa, 0)]) | ((sb >= 0) & ~shell[np.maximum(sb, 0)])
        differ = (ra != rb).any(-1) | (sa != sb)
        objects += obj.sum()
        wrong_objects += (obj & differ).sum()
        # where TinyRenderer shades a shell pixel black (a NaN colour) or leaves a hole,
        # the cast shell has the face's colour; elsewhere only the seams between faces move
        artifact = (ra == 0).all(-1) | (sa < 0)
        edge = _edges(sa) | _edges(sb)
        seams += (differ & ~obj & ~artifact & edge).sum()
        other += (differ & ~obj & ~artifact & ~edge).sum()
        same = (sa == sb) & np.isfinite(metric_depth(da))
        assert np.abs(metric_depth(da) - metric_depth(db))[same].max() < 2e-3
        assert (sb >= 0).all()  # the cast shell leaves no holes
    assert wrong_objects <= max(2, objects // 10_000)
    assert other == 0
    assert seams <= 0.002 * len(states) * 96 * 96


def _edges(seg):
    """Pixels with a 4-neighbour of another item."""
    edge = np.zeros(seg.shape, bool)
    edge[:-1] |= seg[:-1] != seg[1:]
    edge[1:] |= seg[1:] != seg[:-1]
    edge[:, :-1] |= seg[:, :-1] != seg[:, 1:]
    edge[:, 1:] |= seg[:, 1:] != seg[:, :-1]
    return edge


def test_every_face_has_tinyrenderers_colour_and_item():
    """The shell alone (each wall keeps its skirting board), seen square on from the middle
    of the room, face by face: the composed view is TinyRenderer's, pixel for pixel, but
    for the seams where two faces meet."""
    scene = generate_scene("bathroom", 21)
    shell_only = dataclasses.replace(
        scene, items=tuple(it for it in scene.items if it.category in SHELL_CATEGORIES))
    cast, whole = World(), World(cast_shell=False)
    cast.load(shell_only)
    whole.load(shell_only)
    assert sorted(scene.items[k].category for k in cast.shell.items) == \
        ["ceiling", "floor", "wall", "wall", "wall", "wall"]
    for face, (yaw, hor) in enumerate(((180.0, 0.0), (0.0, 0.0), (270.0, 0.0), (90.0, 0.0),
                                       (0.0, 60.0), (0.0, -60.0))):
        pose = (scene.width / 2, scene.depth / 2, yaw, hor)
        ra, sa = whole.render(*pose, 48)
        rb, sb = cast.render(*pose, 48)
        assert sb[24, 24] == cast.shell.items[face] == sa[24, 24]
        differ = (ra != rb).any(-1) | (sa != sb)
        assert not (differ & ~_edges(sa) & ~_edges(sb)).any()
        assert differ.mean() < 0.02


def test_every_generated_scene_is_drawn_with_a_cast_shell():
    """The rays are cast only in a box the scene's floor, ceiling and walls really bound: every
    generated scene passes that check (so none is silently drawn the slow way), and a
    ceiling moved off the wall height fails it."""
    from navsim.catalog import ROOM_TYPES
    from navsim.world import _shell_faces

    for room in ROOM_TYPES:
        for index in range(1, 31):
            assert _shell_faces(generate_scene(room, index)) is not None, (room, index)
    scene = generate_scene("bedroom", 5)
    items = tuple(dataclasses.replace(it, pos=(it.pos[0], it.pos[1], it.pos[2] + 0.1))
                  if it.category == "ceiling" else it for it in scene.items)
    assert _shell_faces(dataclasses.replace(scene, items=items)) is None
