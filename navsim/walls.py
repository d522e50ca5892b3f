"""Walls: the room shell, the door with its light switch, and wall-mounted decoration.

Sides are numbered like item quarters: 0 south (y = 0), 1 east (x = W), 2 north (y = D),
3 west (x = 0); an item backing onto side s has quarter s, so it faces into the room.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from navsim import recipes as R
from navsim.parts import Part, box, jitter
from navsim.scene import WALL_HEIGHT, Item, Rect


class WallPlanner:
    """Keeps track of what occupies each wall (as along-wall intervals with heights)."""

    def __init__(self, width: float, depth: float, rng: np.random.Generator):
        self.W, self.D, self.rng = width, depth, rng
        self.used: dict[int, list[tuple[float, float, float, float]]] = {s: [] for s in range(4)}

    def length(self, side: int) -> float:
        return self.W if side % 2 == 0 else self.D

    def point(self, side: int, t: float, e: float) -> tuple[float, float]:
        """Room coordinates of `t` metres along wall `side` and `e` metres in from it."""
        W, D = self.W, self.D
        return [(t, e), (W - e, t), (W - t, D - e), (e, D - t)][side]

    def _t_range(self, side: int, fp: Rect) -> tuple[float, float]:
        x0, y0, x1, y1 = fp
        W, D = self.W, self.D
        return [(x0, x1), (y0, y1), (W - x1, W - x0), (D - y1, D - y0)][side]

    def _touches(self, side: int, fp: Rect, tol: float = 0.15) -> bool:
        x0, y0, x1, y1 = fp
        return [y0 < tol, x1 > self.W - tol, y1 > self.D - tol, x0 < tol][side]

    def occupy_furniture(self, fp: Rect, height: float) -> None:
        for side in range(4):
            if self._touches(side, fp):
                t0, t1 = self._t_range(side, fp)
                self.used[side].append((t0, t1, 0.0, height))

    def is_free(self, side: int, t0: float, t1: float, z0: float, z1: float) -> bool:
        if t0 < 0.1 or t1 > self.length(side) - 0.1:
            return False
        return all(
            t1 <= a - 0.05 or t0 >= b + 0.05 or z1 <= c or z0 >= d for a, b, c, d in self.used[side]
        )

    # ---- door and switch ----------------------------------------------------------
    def door_and_switch(self, make: Callable) -> list:
        rng = self.rng
        side = int(rng.integers(4))
        w, h = float(rng.uniform(0.8, 0.95)), float(rng.uniform(2.0, 2.1))
        length = self.length(side)
        t = float(rng.uniform(0.35 + w / 2, length - 0.35 - w / 2))
        x, y = self.point(side, t, 0.02)
        door = make("door", (x, y, 0.0), side, (w, 0.04, h))
        x0, y0, x1, y1 = door.footprint
        zone = [
            (x0 - 0.1, y1, x1 + 0.1, y1 + 1.0),
            (x0 - 1.0, y0 - 0.1, x0, y1 + 0.1),
            (x0 - 0.1, y0 - 1.0, x1 + 0.1, y0),
            (x1, y0 - 0.1, x1 + 1.0, y1 + 0.1),
        ][side]
        self.used[side].append((t - w / 2, t + w / 2, 0.0, h))
        sign = 1 if rng.random() < 0.5 else -1
        ts = t + sign * (w / 2 + 0.18)
        if not 0.1 < ts < length - 0.1:
            ts = t - sign * (w / 2 + 0.18)
        zs = float(rng.uniform(1.15, 1.3))
        x, y = self.point(side, ts, 0.0075)
        switch = make("light_switch", (x, y, zs), side, (0.08, 0.015, 0.12))
        self.used[side].append((ts - 0.06, ts + 0.06, zs, zs + 0.12))
        return [(door, zone), (switch, None)]

    # ---- decoration -----------------------------------------------------------------
    def decorations(self, room: str, make: Callable, placed: list) -> list:
        rng, out = self.rng, []
        for p in placed:  # a mirror above every bathroom sink
            it = p.item
            if it.category == "sink" and it.parent < 0:
                side, (t0, t1) = it.quarter, self._t_range(it.quarter, it.footprint)
                w, h = (t1 - t0) * 0.8, float(rng.uniform(0.6, 0.8))
                z = it.size[2] + 0.3
                if self.is_free(side, (t0 + t1) / 2 - w / 2, (t0 + t1) / 2 + w / 2, z, z + h):
                    out.append(self._mount(make, "mirror", side, (t0 + t1) / 2, z, (w, 0.02, h)))
        for cat, p in R.WALL_ITEMS[room]:
            if rng.random() >= p:
                continue
            for _ in range(30):
                side = int(rng.integers(4))
                if cat == "window":
                    w, h, z = rng.uniform(0.8, 1.4), rng.uniform(1.0, 1.2), rng.uniform(0.95, 1.05)
                elif cat == "painting":
                    w, h, z = rng.uniform(0.5, 1.0), rng.uniform(0.4, 0.7), rng.uniform(1.35, 1.5)
                else:  # towel rack
                    w, h, z = rng.uniform(0.5, 0.7), 0.06, rng.uniform(1.15, 1.3)
                t = float(
                    rng.uniform(w / 2 + 0.1, max(w / 2 + 0.11, self.length(side) - w / 2 - 0.1))
                )
                zlo = 0.25 if cat == "towel_rack" else z
                if self.is_free(side, t - w / 2, t + w / 2, zlo, z + h):
                    d = 0.08 if cat == "towel_rack" else 0.03
                    out.append(self._mount(make, cat, side, t, float(z), (float(w), d, float(h))))
                    if cat == "towel_rack":
                        self.used[side][-1] = (t - w / 2, t + w / 2, 0.25, z + h)
                    break
        return out

    def _mount(self, make, cat, side, t, z, size):
        x, y = self.point(side, t, size[1] / 2)
        self.used[side].append((t - size[0] / 2, t + size[0] / 2, z, z + size[2]))
        return make(cat, (x, y, z), side, size)

    # ---- the shell -----------------------------------------------------------------
    def structure(self, make: Callable, room: str) -> list:
        rng, W, D, H = self.rng, self.W, self.D, WALL_HEIGHT
        pal = R.PALETTE["floor"]
        if room in ("bathroom", "kitchen"):
            pal = pal[2:]
        floor_c = jitter(rng, pal[rng.integers(len(pal))], 0.08)
        wall_c = jitter(rng, R.PALETTE["wall"][rng.integers(len(R.PALETTE["wall"]))], 0.05)
        base_c = (wall_c[0] * 0.7, wall_c[1] * 0.7, wall_c[2] * 0.7, 1.0)

        def item(cat, pos, size, parts):
            return Item(cat, pos, 0, size, tuple(parts))

        out = [
            item(
                "floor",
                (W / 2, D / 2, -0.05),
                (W, D, 0.05),
                [box(W + 0.2, D + 0.2, 0.05, 0, 0, 0, floor_c)],
            ),
            item(
                "ceiling",
                (W / 2, D / 2, H),
                (W, D, 0.05),
                [box(W + 0.2, D + 0.2, 0.05, 0, 0, 0, R.PALETTE["ceiling"][0] + (1.0,))],
            ),
        ]
        for side in range(4):
            length = self.length(side) + 0.2
            if side % 2 == 0:
                size, pos = (length, 0.1), (W / 2, -0.05 if side == 0 else D + 0.05)
                skirt = (length, 0.01)
            else:
                size, pos = (0.1, length), (W + 0.05 if side == 1 else -0.05, D / 2)
                skirt = (0.01, length)
            inward = [(0, 0.055), (-0.055, 0), (0, -0.055), (0.055, 0)][side]
            parts: list[Part] = [
                box(size[0], size[1], H, 0, 0, 0, wall_c),
                box(skirt[0], skirt[1], 0.08, *inward, 0, base_c),
            ]
            out.append(item("wall", (pos[0], pos[1], 0.0), (size[0], size[1], H), parts))
        return out
