"""Parts: the primitives every model is built from, and colour helpers.

A model is a list of `Part`s in the item's local frame: origin at the centre of its
footprint on the surface it stands on, +y is its front (away from the wall it backs onto),
z up. Sizes are (width along x, depth along y, height).
"""

from __future__ import annotations

import colorsys
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

RGBA = tuple[float, float, float, float]


@dataclass(frozen=True)
class Part:
    """One primitive of a model."""

    shape: str
    """"box" | "cylinder" | "sphere"."""
    dims: tuple[float, ...]
    """Box: half extents; cylinder: (radius, height); sphere: (radius,)."""
    offset: tuple[float, float, float]
    """Centre in the item frame (m)."""
    rgba: RGBA
    """Colour (red, green, blue, alpha in [0, 1])."""
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Orientation in the item frame (rad)."""


def jitter(rng: np.random.Generator, rgb: tuple[float, float, float], amount: float = 0.12) -> RGBA:
    """A per-instance variant of a base colour (hue, saturation and value jitter)."""
    h, s, v = colorsys.rgb_to_hsv(*rgb)
    h = (h + rng.uniform(-0.03, 0.03)) % 1.0
    s = float(np.clip(s + rng.uniform(-amount, amount), 0, 1))
    v = float(np.clip(v + rng.uniform(-amount, amount), 0.05, 1))
    return (*colorsys.hsv_to_rgb(h, s, v), 1.0)


def shade(rgba: RGBA, f: float) -> RGBA:
    return (rgba[0] * f, rgba[1] * f, rgba[2] * f, 1.0)


def box(w: float, d: float, h: float, x: float, y: float, z0: float, c: RGBA) -> Part:
    """A box of size w x d x h whose bottom centre is at (x, y, z0)."""
    return Part("box", (w / 2, d / 2, h / 2), (x, y, z0 + h / 2), c)


def cyl(r: float, h: float, x: float, y: float, z0: float, c: RGBA) -> Part:
    return Part("cylinder", (r, h), (x, y, z0 + h / 2), c)


def ball(r: float, x: float, y: float, z: float, c: RGBA) -> Part:
    return Part("sphere", (r,), (x, y, z), c)


DARK: RGBA = (0.08, 0.08, 0.09, 1.0)
METAL: RGBA = (0.72, 0.73, 0.75, 1.0)
WHITE: RGBA = (0.95, 0.95, 0.93, 1.0)
Builder = Callable[[np.random.Generator, float, float, float, RGBA], list[Part]]
