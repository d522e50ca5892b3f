"""The navigation grid and the discrete state graph, with BFS shortest paths.

States: a free grid point (0.25 m lattice, points 0.25 m from the walls inwards), a yaw in
45° steps (0 = +x, counter-clockwise) and a camera horizon (0° or 30° down). Only points in
the largest connected free region are states. MoveAhead moves one lattice step along the
yaw (a diagonal step at odd yaws, allowed only when both side-neighbours are free so the
agent never cuts a corner); into an obstacle it leaves the agent in place.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

STEP = 0.25
AGENT_RADIUS = 0.18
N_YAW = 8
HORIZONS = (0, 30)
ACTIONS = ("MoveAhead", "RotateLeft", "RotateRight", "LookDown", "LookUp", "Stop")
MOVE, LEFT, RIGHT, DOWN, UP, STOP = range(6)
_DIRS = ((1, 0), (1, 1), (0, 1), (-1, 1), (-1, 0), (-1, -1), (0, -1), (1, -1))


def rect_distance(
    px: np.ndarray, py: np.ndarray, rect: tuple[float, float, float, float]
) -> np.ndarray:
    """Distance from points to an axis-aligned rectangle (x0, y0, x1, y1); 0 inside."""
    x0, y0, x1, y1 = rect
    dx = np.maximum(np.maximum(x0 - px, 0), px - x1)
    dy = np.maximum(np.maximum(y0 - py, 0), py - y1)
    return np.hypot(dx, dy)


@dataclass
class NavGrid:
    """Free lattice points of a room and the state graph over them."""

    width: float
    """Room extent along x (m)."""
    depth: float
    """Room extent along y (m)."""
    cells: np.ndarray
    """(n, 2) int lattice indices (i, j) of states' points."""
    xy: np.ndarray
    """(n, 2) float positions of the points (m)."""
    transitions: np.ndarray
    """(n * 16, 6) int32: next state per action."""

    @classmethod
    def build(
        cls, width: float, depth: float, obstacles: list[tuple[float, float, float, float]]
    ) -> NavGrid:
        nx, ny = round(width / STEP) - 1, round(depth / STEP) - 1
        gx, gy = np.meshgrid(
            STEP * np.arange(1, nx + 1), STEP * np.arange(1, ny + 1), indexing="ij"
        )
        free = np.ones((nx, ny), bool)
        for rect in obstacles:
            free &= rect_distance(gx, gy, rect) > AGENT_RADIUS
        comp = _largest_component(free)
        cells = np.argwhere(comp)
        index = -np.ones((nx, ny), np.int64)
        index[cells[:, 0], cells[:, 1]] = np.arange(len(cells))
        trans = _transitions(cells, index, comp)
        xy = (cells + 1) * STEP
        return cls(width, depth, cells, xy.astype(float), trans)

    @property
    def n_states(self) -> int:
        return len(self.transitions)

    @staticmethod
    def state(cell: int, yaw: int, horizon: int) -> int:
        return (cell * N_YAW + yaw) * len(HORIZONS) + horizon

    @staticmethod
    def unpack(state: int) -> tuple[int, int, int]:
        """state -> (cell, yaw index, horizon index)."""
        cell, rest = divmod(int(state), N_YAW * len(HORIZONS))
        yaw, hor = divmod(rest, len(HORIZONS))
        return cell, yaw, hor

    def pose(self, state: int) -> tuple[float, float, float, float]:
        """state -> (x, y, yaw degrees, horizon degrees down)."""
        cell, yaw, hor = self.unpack(state)
        x, y = self.xy[cell]
        return float(x), float(y), 45.0 * yaw, float(HORIZONS[hor])

    def distances_to(self, goal: np.ndarray) -> np.ndarray:
        """BFS distance (actions) from every state to the nearest goal state; -1 if none."""
        return bfs_to(self.transitions, goal)


def _largest_component(free: np.ndarray) -> np.ndarray:
    label = -np.ones(free.shape, np.int64)
    best, best_size, n = -1, 0, 0
    for start in map(tuple, np.argwhere(free)):
        if label[start] >= 0:
            continue
        queue, size = deque([start]), 0
        label[start] = n
        while queue:
            i, j = queue.popleft()
            size += 1
            for dx, dy in _DIRS:
                a, b = i + dx, j + dy
                if _can_step(free, i, j, dx, dy) and label[a, b] < 0:
                    label[a, b] = n
                    queue.append((a, b))
        if size > best_size:
            best, best_size = n, size
        n += 1
    return label == best


def _can_step(free: np.ndarray, i: int, j: int, dx: int, dy: int) -> bool:
    a, b = i + dx, j + dy
    if not (0 <= a < free.shape[0] and 0 <= b < free.shape[1]) or not free[a, b]:
        return False
    return dx == 0 or dy == 0 or (free[i + dx, j] and free[i, j + dy])


def _transitions(cells: np.ndarray, index: np.ndarray, free: np.ndarray) -> np.ndarray:
    nh = len(HORIZONS)
    trans = np.zeros((len(cells) * N_YAW * nh, len(ACTIONS)), np.int32)
    for c, (i, j) in enumerate(cells):
        for yaw, (dx, dy) in enumerate(_DIRS):
            ahead = index[i + dx, j + dy] if _can_step(free, i, j, dx, dy) else c
            for h in range(nh):
                s = NavGrid.state(c, yaw, h)
                trans[s] = (
                    NavGrid.state(ahead, yaw, h),
                    NavGrid.state(c, (yaw + 1) % N_YAW, h),
                    NavGrid.state(c, (yaw - 1) % N_YAW, h),
                    NavGrid.state(c, yaw, min(h + 1, nh - 1)),
                    NavGrid.state(c, yaw, max(h - 1, 0)),
                    s,
                )
    return trans


def bfs_to(transitions: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """Multi-source reverse BFS: dist[s] = fewest actions from s to any goal state."""
    n = len(transitions)
    dist = -np.ones(n, np.int32)
    frontier = np.zeros(n, bool)
    frontier[np.asarray(goal, dtype=np.int64)] = True
    dist[frontier] = 0
    d = 0
    while frontier.any():
        d += 1
        reach = frontier[transitions].any(axis=1) & (dist < 0)
        dist[reach] = d
        frontier = reach
    return dist
