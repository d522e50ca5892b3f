"""Where small objects can stand on a receptacle: rectangles in its local frame.

Each surface is (z, x0, x1, y0, y1, max_height): the height of the surface above the
receptacle's base, the rectangle objects must fit in, and the free height above it.
"""

from __future__ import annotations

import math

Surface = tuple[float, float, float, float, float, float]
INF = math.inf


def _top(w: float, d: float, h: float, m: float = 0.04) -> list[Surface]:
    return [(h, -w / 2 + m, w / 2 - m, -d / 2 + m, d / 2 - m, INF)]


def surfaces(host, child: str) -> list[Surface]:
    """The surfaces of `host` (an Item) that `child` may be placed on."""
    w, d, h = host.size
    cat = host.category
    if cat in (
        "counter",
        "stove",
        "dining_table",
        "coffee_table",
        "tv_stand",
        "nightstand",
        "dresser",
        "desk",
    ):
        return _top(w, d, h)
    if cat == "fridge":
        return _top(w, d, h, 0.08)
    if cat in ("shelf", "bookshelf"):
        t = 0.03
        levels = max(2, int(h / 0.4))
        gap = (h - t) / levels
        out = [
            (
                i * gap + t,
                -w / 2 + t + 0.02,
                w / 2 - t - 0.02,
                -d / 2 + 0.04,
                d / 2 - 0.02,
                gap - t - 0.03,
            )
            for i in range(levels)
        ]
        if h < 1.5:
            out += _top(w, d, h)
        return out
    if cat in ("sofa", "armchair"):
        seat, arm = 0.44, 0.2
        back = -d / 2 + 0.22
        if child == "pillow":
            return [(seat, -w / 2 + arm, w / 2 - arm, back, back + 0.19, INF)]
        return [(seat, -w / 2 + arm, w / 2 - arm, back + 0.05, d / 2 - 0.06, INF)]
    if cat == "bed":
        if child == "pillow":
            return [(0.5, -w / 2 + 0.05, w / 2 - 0.05, -d / 2 + 0.07, -d / 2 + 0.26, INF)]
        return [(0.53, -w / 2 + 0.1, w / 2 - 0.1, -d / 2 + 0.6, d / 2 - 0.15, INF)]
    if cat == "toilet":
        return [(h, -w / 2 + 0.02, w / 2 - 0.02, -d / 2 + 0.01, -d / 2 + 0.19, INF)]
    if cat == "sink":
        strip = min(0.15, w * 0.2)
        return [
            (h, -w / 2 + 0.01, -w / 2 + strip, -d / 2 + 0.03, d / 2 - 0.03, INF),
            (h, w / 2 - strip, w / 2 - 0.01, -d / 2 + 0.03, d / 2 - 0.03, INF),
        ]
    if cat == "bathtub":
        return [(h, w / 2 - 0.13, w / 2 - 0.01, -d / 2 + 0.03, d / 2 - 0.03, INF)]
    if cat == "towel_rack":  # hangs from the bar: z is negative (top at the bar)
        return [(0.06 - 0.62, -w / 2 + 0.03, w / 2 - 0.03, d / 2 - 0.06, d / 2 - 0.02, INF)]
    return []
