"""Models of furniture, fixtures and wall-mounted items (see `navsim.parts`)."""

from __future__ import annotations

import numpy as np  # noqa: F401

from navsim.parts import DARK, METAL, WHITE, ball, box, cyl, jitter, shade


def _legs(w, d, h, c, t=0.05):
    return [
        box(t, t, h, sx * (w / 2 - t), sy * (d / 2 - t), 0, c) for sx in (-1, 1) for sy in (-1, 1)
    ]


def counter(rng, w, d, h, c):
    top = jitter(rng, (0.85, 0.84, 0.8), 0.1)
    parts = [
        box(w, d - 0.04, h - 0.04, 0, -0.02, 0, c),
        box(w + 0.02, d, 0.04, 0, 0, h - 0.04, top),
    ]
    n = max(1, int(w / 0.5))
    for i in range(n):
        x = -w / 2 + (i + 0.5) * w / n
        parts.append(box(0.02, 0.01, h * 0.5, x, d / 2 - 0.035, h * 0.3, shade(c, 0.55)))
    return parts


def fridge(rng, w, d, h, c):
    split = h * rng.uniform(0.62, 0.7)
    return [
        box(w, d, h, 0, 0, 0, c),
        box(w * 0.96, 0.01, 0.015, 0, d / 2 + 0.004, split, DARK),
        box(0.03, 0.03, 0.35, w / 2 - 0.08, d / 2 + 0.02, split + 0.1, METAL),
        box(0.03, 0.03, 0.3, w / 2 - 0.08, d / 2 + 0.02, split - 0.45, METAL),
    ]


def stove(rng, w, d, h, c):
    parts = [
        box(w, d, h, 0, 0, 0, c),
        box(w, 0.05, 0.12, 0, -d / 2 + 0.025, h, shade(c, 0.8)),
        box(w * 0.7, 0.01, h * 0.35, 0, d / 2 + 0.003, h * 0.3, DARK),
    ]
    for sx in (-1, 1):
        for sy in (-1, 1):
            parts.append(cyl(0.09, 0.015, sx * w / 4, sy * d / 5, h, DARK))
    return parts


def table(rng, w, d, h, c):
    return [box(w, d, 0.04, 0, 0, h - 0.04, c), *_legs(w, d, h - 0.04, shade(c, 0.8))]


def chair(rng, w, d, h, c):
    seat = 0.45
    return [
        box(w, d, 0.05, 0, 0, seat - 0.05, c),
        *_legs(w, d, seat - 0.05, shade(c, 0.8), 0.04),
        box(w, 0.05, h - seat, 0, -d / 2 + 0.025, seat, c),
    ]


def shelf(rng, w, d, h, c, levels=None):
    levels = levels or max(2, int(h / 0.4))
    t = 0.03
    parts = [
        box(t, d, h, -w / 2 + t / 2, 0, 0, c),
        box(t, d, h, w / 2 - t / 2, 0, 0, c),
        box(w, 0.02, h, 0, -d / 2 + 0.01, 0, shade(c, 0.8)),
    ]
    for i in range(levels + 1):
        parts.append(box(w, d, t, 0, 0, min(h - t, i * (h - t) / levels), c))
    return parts


def sofa(rng, w, d, h, c):
    seat, arm = 0.42, 0.18
    cushion = shade(c, 1.12)
    parts = [
        box(w, d, seat - 0.1, 0, 0, 0, shade(c, 0.85)),
        box(w, 0.22, h, 0, -d / 2 + 0.11, 0, c),
        box(arm, d, 0.62, -w / 2 + arm / 2, 0, 0, c),
        box(arm, d, 0.62, w / 2 - arm / 2, 0, 0, c),
    ]
    n = 1 if w < 1.2 else (2 if w < 2.0 else 3)
    inner = w - 2 * arm
    for i in range(n):
        x = -inner / 2 + (i + 0.5) * inner / n
        parts.append(box(inner / n - 0.02, d - 0.24, 0.12, x, 0.11, seat - 0.1, cushion))
    return parts


def bed(rng, w, d, h, c):
    sheet = jitter(rng, (0.93, 0.93, 0.9), 0.05)
    blanket = jitter(rng, tuple(rng.uniform(0.2, 0.8, 3)), 0.1)
    return [
        box(w, d, 0.3, 0, 0, 0, c),
        box(w - 0.04, d - 0.06, 0.2, 0, 0.02, 0.3, sheet),
        box(w, 0.06, h, 0, -d / 2 + 0.03, 0, shade(c, 0.9)),
        box(w + 0.02, d * 0.62, 0.05, 0, d * 0.19, 0.48, blanket),
    ]


def cabinet(rng, w, d, h, c, drawers=3):
    parts = [box(w, d, h, 0, 0, 0, c)]
    for i in range(1, drawers):
        parts.append(box(w * 0.96, 0.01, 0.012, 0, d / 2 + 0.003, i * h / drawers, shade(c, 0.5)))
    for i in range(drawers):
        parts.append(box(0.12, 0.02, 0.02, 0, d / 2 + 0.01, (i + 0.5) * h / drawers, METAL))
    return parts


def wardrobe(rng, w, d, h, c):
    return [
        box(w, d, h, 0, 0, 0, c),
        box(0.012, 0.01, h * 0.95, 0, d / 2 + 0.003, 0.02, DARK),
        box(0.02, 0.02, 0.25, -0.05, d / 2 + 0.01, h * 0.5, METAL),
        box(0.02, 0.02, 0.25, 0.05, d / 2 + 0.01, h * 0.5, METAL),
    ]


def desk(rng, w, d, h, c):
    return [
        box(w, d, 0.04, 0, 0, h - 0.04, c),
        box(0.04, d, h - 0.04, -w / 2 + 0.02, 0, 0, c),
        box(w * 0.35, d - 0.04, h - 0.04, w / 2 - w * 0.175, 0, 0, shade(c, 0.9)),
    ]


def toilet(rng, w, d, h, c):
    return [
        box(w * 0.6, d * 0.5, 0.38, 0, 0.05, 0, c),
        cyl(w / 2, 0.06, 0, d * 0.12, 0.36, c),
        box(w, 0.2, h - 0.35, 0, -d / 2 + 0.1, 0.35, c),
        box(w * 0.2, 0.05, 0.02, 0, -d / 2 + 0.1, h, METAL),
    ]


def bathtub(rng, w, d, h, c):
    water = (0.55, 0.75, 0.9, 1.0)
    return [
        box(w, d, h, 0, 0, 0, c),
        box(w - 0.14, d - 0.14, 0.01, 0, 0, h - 0.08, water),
        box(0.05, 0.15, 0.05, -w / 2 + 0.12, -d / 2 + 0.08, h, METAL),
    ]


def sink(rng, w, d, h, c):
    """A vanity with a basin (bathroom) or, when short (h < 0.3), a basin set in a counter."""
    basin = WHITE
    if h < 0.3:
        return [
            box(w, d, 0.02, 0, 0, 0, METAL),
            box(w - 0.08, d - 0.1, 0.01, 0, 0, 0.02, DARK),
            cyl(0.015, 0.25, 0, -d / 2 + 0.03, 0, METAL),
            box(0.03, 0.15, 0.02, 0, -d / 2 + 0.1, 0.23, METAL),
        ]
    return [
        *cabinet(rng, w, d, h - 0.1, c, drawers=2),
        box(w, d, 0.1, 0, 0, h - 0.1, basin),
        cyl(min(w, d) * 0.32, 0.012, 0, 0.03, h, (0.6, 0.62, 0.65, 1)),
        cyl(0.015, 0.2, 0, -d / 2 + 0.06, h, METAL),
        box(0.03, 0.12, 0.02, 0, -d / 2 + 0.11, h + 0.18, METAL),
    ]


def rack(rng, w, d, h, c):
    return [
        box(w, 0.02, 0.02, 0, d / 2 - 0.01, h - 0.02, METAL),
        box(0.02, d, 0.04, -w / 2, 0, h - 0.04, METAL),
        box(0.02, d, 0.04, w / 2, 0, h - 0.04, METAL),
    ]


def panel(rng, w, d, h, c):
    return [box(w, d, h, 0, 0, 0, c)]


def framed(rng, w, d, h, c):
    inner = jitter(rng, tuple(rng.uniform(0.15, 0.9, 3)), 0.2)
    return [box(w, d, h, 0, 0, 0, c), box(w * 0.85, 0.005, h * 0.82, 0, d / 2, h * 0.09, inner)]


def mirror(rng, w, d, h, c):
    return [
        box(w, d, h, 0, 0, 0, c),
        box(w - 0.06, 0.005, h - 0.06, 0, d / 2, 0.03, (0.75, 0.85, 0.9, 1)),
    ]


def window(rng, w, d, h, c):
    glass = (0.62, 0.8, 0.95, 1.0)
    return [
        box(w, d, h, 0, 0, 0, c),
        box(w - 0.1, 0.005, h - 0.1, 0, d / 2, 0.05, glass),
        box(0.04, 0.01, h - 0.1, 0, d / 2 + 0.003, 0.05, c),
    ]


def door(rng, w, d, h, c):
    return [box(w, d, h, 0, 0, 0, c), box(0.12, 0.04, 0.03, w / 2 - 0.12, d / 2 + 0.02, 1.0, METAL)]


def garbage_can(rng, w, d, h, c):
    r = min(w, d) / 2
    return [cyl(r, h, 0, 0, 0, c), cyl(r * 1.05, 0.03, 0, 0, h - 0.03, shade(c, 0.7))]


def floor_lamp(rng, w, d, h, c):
    return [
        cyl(0.14, 0.03, 0, 0, 0, DARK),
        cyl(0.015, h - 0.3, 0, 0, 0.03, METAL),
        cyl(w / 2, 0.3, 0, 0, h - 0.3, c),
    ]


def house_plant(rng, w, d, h, c):
    leaf = jitter(rng, (0.2, 0.55, 0.2), 0.15)
    pot = h * 0.35
    parts = [cyl(w * 0.32, pot, 0, 0, 0, c)]
    for _ in range(4):
        dx, dy = rng.uniform(-w * 0.2, w * 0.2, 2)
        parts.append(
            ball(
                w * rng.uniform(0.25, 0.35),
                dx,
                dy,
                pot + h * rng.uniform(0.25, 0.45),
                shade(leaf, rng.uniform(0.8, 1.15)),
            )
        )
    return parts


def television(rng, w, d, h, c):
    return [
        box(w * 0.3, 0.18, 0.03, 0, 0, 0, DARK),
        box(0.05, 0.04, 0.08, 0, 0, 0.03, DARK),
        box(w, d, h - 0.11, 0, 0, 0.11, c),
        box(
            w * 0.94,
            0.005,
            (h - 0.11) * 0.9,
            0,
            d / 2,
            0.11 + (h - 0.11) * 0.05,
            (0.05, 0.1, 0.2, 1.0),
        ),
    ]


def rug(rng, w, d, h, c):
    return [box(w, d, h, 0, 0, 0, c), box(w * 0.8, d * 0.8, 0.002, 0, 0, h, shade(c, 0.75))]
