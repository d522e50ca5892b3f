"""The room shell (floor, ceiling, four walls) drawn by casting one ray per pixel.

PyBullet's TinyRenderer tests every pixel of each triangle's screen bounding box, so the
six faces of the shell, which fill every view, cost about three quarters of a 128 px
render (4.3 of 5.7 ms in a kitchen). The shell is the box [0, W] x [0, D] x [0, H], seen
from inside, and each of its faces has one colour: TinyRenderer's shading of a flat face
depends on the face's normal and the light, not on the viewer. So the first face a
pixel's ray leaves the box through, and its depth, are a few array operations.

`World` renders the other items with TinyRenderer and lays them over the shell where they
are nearer. The face colours are read from TinyRenderer itself (one small render of the
shell alone per face when a scene is loaded), the pixel rays sample where TinyRenderer
samples (pixel corners, `ndc = 2 i / R - 1`), so a composed view equals TinyRenderer's
whole-scene render but for pixels on the seams between faces (`tests/nav` bounds them).
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

SHELL_CATEGORIES = ("floor", "ceiling", "wall")
"""Items whose main box is a face of the shell (a wall's skirting board is not)."""

# faces: 0 x = 0 (west), 1 x = W (east), 2 y = 0 (south), 3 y = D (north), 4 floor, 5 ceiling
WALL_FACE_OF_SIDE = (2, 1, 3, 0)
"""Face of the wall on side s (0 south, 1 east, 2 north, 3 west; `navsim.walls`)."""


@lru_cache(maxsize=8)
def _ndc(size: int) -> tuple[np.ndarray, np.ndarray]:
    """Normalised device x (columns) and y (rows, top row first) of every pixel, as
    TinyRenderer samples them: at integer screen coordinates, with row 0 at the top
    after its final flip."""
    i = np.arange(size, dtype=np.float32)
    x = 2.0 * i / size - 1.0
    y = 2.0 * (size - 1 - i) / size - 1.0
    return x[None, :], y[:, None]


def camera_basis(yaw_deg: float, horizon_deg: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Forward, right and up unit vectors of the camera, as `computeViewMatrix` builds them."""
    yaw, hor = math.radians(yaw_deg), math.radians(horizon_deg)
    f = np.array([math.cos(yaw) * math.cos(hor), math.sin(yaw) * math.cos(hor), -math.sin(hor)])
    up = np.array([math.cos(yaw) * math.sin(hor), math.sin(yaw) * math.sin(hor), math.cos(hor)])
    s = np.cross(f, up)
    s /= np.linalg.norm(s)
    return f, s, np.cross(s, f)


class RoomShell:
    """The shell of one scene: its size, each face's colour and item index."""

    def __init__(self, width: float, depth: float, height: float, colors: np.ndarray,
                 items: np.ndarray, fov_deg: float):
        self.size = np.array([width, depth, height], np.float32)
        self.colors = np.asarray(colors, np.uint8).reshape(6, 3)
        self.items = np.asarray(items, np.int32).reshape(6)
        rgba = np.concatenate([self.colors, np.full((6, 1), 255, np.uint8)], axis=1)
        self.words = np.ascontiguousarray(rgba).view(np.uint32)[:, 0]
        """Each face's colour as the 32-bit word of an RGBA pixel (views are composed so)."""
        self.tan = np.float32(math.tan(math.radians(fov_deg) / 2.0))

    def cast(self, eye: tuple[float, float, float], yaw_deg: float, horizon_deg: float,
             size: int) -> tuple[np.ndarray, np.ndarray]:
        """Face index (size x size) and z-depth along the optical axis (float32, m) of the
        shell at every pixel of a square view from `eye`, strictly inside the box (from an
        eye on a face, a ray along that face divides 0 by 0: its hit is undefined)."""
        ahead, dist, faces = _rays(float(yaw_deg), float(horizon_deg), size, float(self.tan))
        e, room = np.asarray(eye, np.float32), self.size
        # per axis the ray leaves through the wall it moves towards; its parameter there is
        # the hit's z-depth (the ray has unit forward component). The first of the three
        # (ties to the lower axis) is the face it sees.
        with np.errstate(divide="ignore"):
            t = [np.where(ahead[a], room[a] - e[a], e[a]) / dist[a] for a in range(3)]
        y_first = t[1] < t[0]
        nearest = np.minimum(t[0], t[1])
        z_first = t[2] < nearest
        depth = np.where(z_first, t[2], nearest)
        face = np.where(z_first, faces[2], np.where(y_first, faces[1], faces[0]))
        return face, depth


@lru_cache(maxsize=64)
def _rays(yaw_deg: float, horizon_deg: float, size: int, tan: float
          ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """What the rays of one camera direction share at every eye: per axis (3, size, size)
    whether each ray moves towards the box's upper wall, the absolute component it moves
    by, and the face it leaves through on that axis. A grid has a few directions (yaws x
    horizons), so a cache build computes each once."""
    f, s, u = (v.astype(np.float32)[:, None, None] for v in camera_basis(yaw_deg, horizon_deg))
    x, y = _ndc(size)
    tan = np.float32(tan)
    d = f + (tan * x) * s + (tan * y) * u
    ahead = d > 0
    faces = (2 * np.arange(3)[:, None, None] + ahead).astype(np.int64)
    out = (ahead, np.abs(d), faces)
    for a in out:
        a.setflags(write=False)
    return out
