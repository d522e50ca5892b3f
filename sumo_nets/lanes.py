"""Lane geometry in the plane, pure numpy: the one place that turns a lane's centre line
into the strip it covers. The env's frames (`sumo_nets.render`) and the figures of
`reports.maps` both draw lanes with it, so the picture `render()` returns and the one
`oih drive plot` draws agree.

- `offset_polyline`: a polyline shifted sideways (mitred joins, capped at sharp bends);
- `lane_polygon`: the strip of a lane's width around its centre line;
- `GROUND`, `ROAD`: the colours both pictures draw grass and road in.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

Point = tuple[float, float]
GROUND = "#eef2e6"
"""Colour of the grass around the network (frames and maps alike)."""
ROAD = "#8c8c8c"
"""Colour of the lanes and junction areas (frames and maps alike)."""
MITRE_LIMIT = 0.3
"""Smallest cosine of the half bend angle a mitre is scaled by: a sharp bend would throw
the mitre far out, so its length is capped at 1 / MITRE_LIMIT times the offset."""


def offset_polyline(points: np.ndarray, offset: float) -> np.ndarray:
    """`points` (n, 2) shifted sideways by `offset` (positive: left of travel), with mitred
    joins; repeated points are dropped first."""
    d = np.diff(points, axis=0)
    length = np.hypot(d[:, 0], d[:, 1])
    keep = length > 1e-9
    d, length = d[keep], length[keep]
    pts = np.vstack([points[:1], points[1:][keep]])
    if len(d) == 0:
        return pts
    normals = np.column_stack([-d[:, 1], d[:, 0]]) / length[:, None]  # left normals
    vert = np.empty_like(pts)
    vert[0], vert[-1] = normals[0], normals[-1]
    if len(normals) > 1:
        mid = normals[:-1] + normals[1:]
        mid /= np.maximum(np.hypot(mid[:, 0], mid[:, 1]), 1e-9)[:, None]
        cos_half = np.maximum(np.einsum("ij,ij->i", mid, normals[1:]), MITRE_LIMIT)
        vert[1:-1] = mid / cos_half[:, None]
    return pts + offset * vert


def lane_polygon(shape: Sequence[Point], width: float) -> np.ndarray | None:
    """The strip `width` m wide around a lane's centre line `shape` (None for a degenerate
    shape): the left edge forward, then the right edge back."""
    pts = np.asarray(shape, dtype=float)
    if pts.ndim != 2 or len(pts) < 2:
        return None
    return np.vstack([offset_polyline(pts, width / 2), offset_polyline(pts, -width / 2)[::-1]])
