"""Procedural rooms, deterministic from (room type, index).

Furniture is anchored to walls, corners or the middle (or beside / in front of / around
other furniture) with clearance kept in front; small objects are placed on receptacles
with p(child | receptacle) from `navsim.recipes`; every target of the room type is
guaranteed to exist and to stand within reach of the free floor. A layout that breaks a
rule is redrawn from the next sub-seed, so the result is still a pure function of
(room type, index).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from navsim import recipes as R
from navsim.catalog import ROOM_TYPES, TARGETS, check_index, check_room
from navsim.grid import rect_distance
from navsim.scene import Item, Rect, Scene
from navsim.shapes import BUILDERS, jitter
from navsim.surfaces import surfaces
from navsim.walls import WallPlanner

# Keeps the layout stream of a (room, index, attempt) apart from other seeded draws.
LAYOUT_SALT = 7
REACH = 0.85  # a target must have a free point this close (m) (success needs <= 1.0 m)
LOOK_UP_LIMIT = 1.6  # instances standing higher (on a fridge) are hidden by their host
# from any point close enough, so they do not count as the reachable instance of a target


def rotate(quarter: int, lx: float, ly: float) -> tuple[float, float]:
    c, s = [(1, 0), (0, 1), (-1, 0), (0, -1)][quarter % 4]
    return c * lx - s * ly, s * lx + c * ly


def _overlap(a: Rect, b: Rect, gap: float = 0.0) -> bool:
    return a[0] < b[2] + gap and b[0] < a[2] + gap and a[1] < b[3] + gap and b[1] < a[3] + gap


def _color(rng: np.random.Generator, category: str):
    pal = R.PALETTE.get(category, ((0.6, 0.6, 0.6),))
    return jitter(rng, pal[rng.integers(len(pal))])


def _u(rng, r: tuple[float, float]) -> float:
    return float(rng.uniform(*r))


@dataclass
class _Placed:
    item: Item
    zone: Rect | None
    """Floor kept free in front (or around, for middle items)."""
    children: list[tuple[int, Rect]] = field(default_factory=list)
    """(surface, local rect)."""


class _Layout:
    def __init__(self, room: str, rng: np.random.Generator):
        self.room, self.rng = room, rng
        (wr, dr) = R.ROOM_SIZE[room]
        q = lambda r: 0.25 * round(_u(rng, r) / 0.25)  # noqa: E731
        self.W, self.D = q(wr), q(dr)
        self.placed: list[_Placed] = []
        self.walls = WallPlanner(self.W, self.D, rng)

    # ---- helpers ----------------------------------------------------------------
    def make(self, category, pos, quarter, size, parent=-1, blocks=False) -> Item:
        parts = BUILDERS[category](self.rng, *size, _color(self.rng, category))
        return Item(
            category,
            tuple(float(v) for v in pos),
            quarter % 4,
            tuple(float(v) for v in size),
            tuple(parts),
            parent,
            blocks,
        )

    def add(self, item: Item, zone: Rect | None = None) -> int:
        self.placed.append(_Placed(item, zone))
        return len(self.placed) - 1

    def inside(self, r: Rect) -> bool:
        return r[0] >= -1e-6 and r[1] >= -1e-6 and r[2] <= self.W + 1e-6 and r[3] <= self.D + 1e-6

    def free(self, fp: Rect, zone: Rect | None, parent: int | None = None) -> bool:
        if not self.inside(fp) or (zone is not None and not self.inside(zone)):
            return False
        for k, p in enumerate(self.placed):
            if not p.item.blocks and p.item.category != "door":
                continue
            if k == parent:
                continue
            if _overlap(fp, p.item.footprint, 0.03):
                return False
            if p.zone is not None and _overlap(fp, p.zone):
                return False
            if zone is not None and _overlap(zone, p.item.footprint):
                return False
        return True

    def front_zone(self, fp: Rect, quarter: int, depth: float) -> Rect | None:
        if depth <= 0:
            return None
        x0, y0, x1, y1 = fp
        return [
            (x0, y1, x1, y1 + depth),
            (x0 - depth, y0, x0, y1),
            (x0, y0 - depth, x1, y0),
            (x1, y0, x1 + depth, y1),
        ][quarter % 4]

    # ---- furniture ----------------------------------------------------------------
    def furniture(self, spec: R.FurnitureSpec) -> bool:
        """Place one instance of `spec`; False if no valid spot was found."""
        rng = self.rng
        for _ in range(80):
            w, d, h = _u(rng, spec.w), _u(rng, spec.d), _u(rng, spec.h)
            cand = self._candidate(spec, w, d)
            if cand is None:
                return False
            (x, y), quarter, parent = cand
            item = self.make(spec.category, (x, y, 0.0), quarter, (w, d, h), blocks=spec.blocks)
            fp = item.footprint
            if not spec.blocks:
                if self.inside(fp):
                    self.add(item)
                    return True
                continue
            if spec.anchor == "middle":
                c = spec.clearance
                zone = (fp[0] - c, fp[1] - c, fp[2] + c, fp[3] + c)
            else:
                zone = self.front_zone(fp, quarter, spec.clearance)
            if self.free(fp, zone, parent):
                self.add(item, zone)
                if spec.anchor in ("wall", "corner") or spec.anchor.startswith("beside"):
                    self.walls.occupy_furniture(fp, h)
                return True
        return False

    def _candidate(self, spec, w, d):
        rng, anchor = self.rng, spec.anchor
        if anchor in ("wall", "corner"):
            side = int(rng.integers(4))
            length = self.walls.length(side)
            if length < w + 0.1:
                return (-9.0, -9.0), 0, None
            if anchor == "wall":
                t = _u(rng, (w / 2 + 0.02, length - w / 2 - 0.02))
            else:
                t = w / 2 + 0.02 if rng.random() < 0.5 else length - w / 2 - 0.02
            return self.walls.point(side, t, d / 2 + 0.02), side, None
        if anchor == "middle":
            m = 0.8
            if self.W - 2 * m < 0 or self.D - 2 * m < 0:
                return None
            return (_u(rng, (m, self.W - m)), _u(rng, (m, self.D - m))), int(rng.integers(2)), None
        kind, cat = anchor.split(":")
        parents = [k for k, p in enumerate(self.placed) if p.item.category == cat]
        if not parents:
            return None
        k = parents[int(rng.integers(len(parents)))]
        par = self.placed[k].item
        pw, pd, _ = par.size
        if kind == "beside":
            lx = (pw / 2 + w / 2 + 0.04) * (1 if rng.random() < 0.5 else -1)
            ly = -pd / 2 + d / 2
            dx, dy = rotate(par.quarter, lx, ly)
            return (par.pos[0] + dx, par.pos[1] + dy), par.quarter, k
        if kind == "front":
            gap = -0.12 if spec.category == "chair" else 0.4
            ly = pd / 2 + gap + d / 2
            dx, dy = rotate(par.quarter, _u(rng, (-0.1, 0.1)), ly)
            turn = 2 if spec.category == "chair" else 0
            return (par.pos[0] + dx, par.pos[1] + dy), par.quarter + turn, k
        # around: a chair at one of the table's four sides, facing it
        side = int(rng.integers(4))
        half = (pd if side % 2 == 0 else pw) / 2
        dx, dy = rotate(side, _u(rng, (-0.15, 0.15)), -(half + d / 2 - 0.12))
        dx, dy = rotate(par.quarter, dx, dy)
        return (par.pos[0] + dx, par.pos[1] + dy), par.quarter + side, k

    # ---- small objects -------------------------------------------------------------
    def child(self, k: int, category: str) -> bool:
        """Place `category` on receptacle `k`; False if nothing fits."""
        rng, par = self.rng, self.placed[k]
        host = par.item
        sw, sd, sh = R.OBJECT_SIZE[category]
        for _ in range(25):
            w = _u(rng, sw)
            d = w if sd is None else _u(rng, sd)
            h = _u(rng, sh)
            options = [(i, s) for i, s in enumerate(surfaces(host, category)) if s[5] >= h]
            if not options:
                return False
            si, (z, x0, x1, y0, y1, _) = options[int(rng.integers(len(options)))]
            if x1 - x0 < w or y1 - y0 < d:
                continue
            lx = _u(rng, (x0 + w / 2, x1 - w / 2))
            ly = _u(rng, (y0 + d / 2, y1 - d / 2))
            local = (lx - w / 2, ly - d / 2, lx + w / 2, ly + d / 2)
            if any(s == si and _overlap(local, r, 0.02) for s, r in par.children):
                continue
            par.children.append((si, local))
            dx, dy = rotate(host.quarter, lx, ly)
            pos = (host.pos[0] + dx, host.pos[1] + dy, host.pos[2] + z)
            self.add(self.make(category, pos, host.quarter, (w, d, h), parent=k))
            return True
        return False


def _build(room: str, index: int, attempt: int) -> Scene | None:
    rng = np.random.default_rng([ROOM_TYPES.index(room), index, attempt, LAYOUT_SALT])
    lay = _Layout(room, rng)
    for item, zone in lay.walls.door_and_switch(lay.make):
        lay.add(item, zone)
    for spec in R.FURNITURE[room]:
        if rng.random() >= spec.p:
            continue
        n = int(rng.integers(spec.count[0], spec.count[1] + 1))
        ok = sum(lay.furniture(spec) for _ in range(n))
        if spec.p >= 1.0 and ok == 0 and ":" not in spec.anchor:
            return None
    for item in lay.walls.decorations(room, lay.make, lay.placed):
        lay.add(item)
    children = R.CHILDREN[room]
    for k in range(len(lay.placed)):
        probs = children.get(lay.placed[k].item.category, {})
        for cat, p in probs.items():
            for _ in range(R.MAX_PER_TYPE.get(cat, 1)):
                if rng.random() < p:
                    lay.child(k, cat)
    present = {p.item.category for p in lay.placed}
    for target in TARGETS[room]:
        if target in present:
            continue
        hosts = [
            (k, children[p.item.category][target])
            for k, p in enumerate(lay.placed)
            if children.get(p.item.category, {}).get(target, 0) > 0
        ]
        if not hosts:
            return None
        w = np.array([p for _, p in hosts])
        order = rng.choice(len(hosts), size=len(hosts), replace=False, p=w / w.sum())
        if not any(lay.child(hosts[i][0], target) for i in order):
            return None
    items = tuple(lay.walls.structure(lay.make, room)) + tuple(p.item for p in lay.placed)
    scene = Scene(room, index, lay.W, lay.D, _reindex(items, len(items) - len(lay.placed)), attempt)
    return scene if _valid(scene) else None


def _reindex(items: tuple[Item, ...], offset: int) -> tuple[Item, ...]:
    out = []
    for it in items:
        if it.parent >= 0:
            it = Item(
                it.category, it.pos, it.quarter, it.size, it.parts, it.parent + offset, it.blocks
            )
        out.append(it)
    return tuple(out)


def _valid(scene: Scene) -> bool:
    grid = scene.grid()
    if len(grid.cells) < 20:
        return False
    px, py = grid.xy[:, 0], grid.xy[:, 1]
    for target in TARGETS[scene.room_type]:
        near = [
            rect_distance(px, py, scene.items[i].footprint).min()
            for i in scene.instances(target)
            if scene.items[i].pos[2] < LOOK_UP_LIMIT
        ]
        if not near or min(near) > REACH:
            return False
    return True


@lru_cache(maxsize=256)
def generate_scene(room: str, index: int) -> Scene:
    """The scene `index` (1..30) of `room`: the same every time, on every machine."""
    check_room(room)
    check_index(index)
    for attempt in range(200):
        scene = _build(room, index, attempt)
        if scene is not None:
            return scene
    raise RuntimeError(f"no valid layout for {room} {index} after 200 attempts")


__all__ = ["generate_scene"]
