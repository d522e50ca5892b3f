"""Top-down frames of the driving world, for ``render_mode="rgb_array"``.

The picture is the network `oih drive plot` draws (lanes as strips of their real width on
grass, junction areas) with every vehicle as a rectangle of its real size: agents blue,
irrational agents orange, SUMO-driven background vehicles grey. matplotlib is imported
only when the first frame is drawn, onto an offscreen Agg canvas (no window, no pyplot
state), so the env itself needs no plotting library. The network is drawn once; each frame
restores it and draws the vehicles on top.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from sumo_nets.lanes import GROUND, ROAD, Point, lane_polygon
from sumo_nets.sim import VEHICLE_LENGTH, VEHICLE_WIDTH

LANE_LINE = "#b4b4b4"
AGENT = "#1f5fbf"
IRRATIONAL = "#f28e2b"
BACKGROUND = "#d0d0d0"
WRECK = "#7f2704"  # stopped after a crash, off route or timeout (delay_done)
MAX_PIXELS = 800
"""Frame size along the network's longer side (px)."""
_MARGIN = 5.0  # metres of grass around the network
_DPI = 100


def vehicle_boxes(centre: np.ndarray, direction: np.ndarray) -> np.ndarray:
    """(m, 4, 2) corners of vehicle bodies from their centres and unit headings."""
    fwd = direction * (VEHICLE_LENGTH / 2)
    side = np.column_stack([-direction[:, 1], direction[:, 0]]) * (VEHICLE_WIDTH / 2)
    return np.stack([centre + fwd + side, centre - fwd + side, centre - fwd - side,
                     centre + fwd - side], axis=1)


class TopDown:
    """Draws frames of one network; the canvas is built on the first frame."""

    def __init__(self, lanes: Sequence[tuple[Sequence[Point], float]],
                 junctions: Sequence[Sequence[Point]]) -> None:
        self.lanes = [(list(s), float(w)) for s, w in lanes]
        self.junctions = [list(j) for j in junctions]  # polygons (load_geometry)
        self._canvas = None

    def _build(self) -> None:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.collections import PolyCollection
        from matplotlib.figure import Figure

        lanes = [p for p in (lane_polygon(s, w) for s, w in self.lanes) if p is not None]
        junctions = [np.asarray(j, dtype=float) for j in self.junctions]
        road = lanes + junctions
        allp = np.vstack(road) if road else np.zeros((1, 2))
        lo = allp.min(axis=0) - _MARGIN
        span = allp.max(axis=0) + _MARGIN - lo
        scale = MAX_PIXELS / float(span.max())  # px per metre, the same on both axes
        w_px, h_px = (int(np.ceil(v * scale)) for v in span)
        fig = Figure(figsize=(w_px / _DPI, h_px / _DPI), dpi=_DPI, facecolor=GROUND)
        canvas = FigureCanvasAgg(fig)
        ax = fig.add_axes((0.0, 0.0, 1.0, 1.0))
        ax.set_axis_off()
        ax.set_xlim(lo[0], lo[0] + w_px / scale)
        ax.set_ylim(lo[1], lo[1] + h_px / scale)
        ax.add_collection(PolyCollection(junctions, facecolors=ROAD, edgecolors=ROAD,
                                         linewidths=0.3))
        # lighter outlines of the lane strips mark the lanes
        ax.add_collection(PolyCollection(lanes, facecolors=ROAD, edgecolors=LANE_LINE,
                                         linewidths=0.4))
        canvas.draw()
        self._network = canvas.copy_from_bbox(fig.bbox)
        self._vehicles = PolyCollection([], edgecolors="black", linewidths=0.3, animated=True)
        ax.add_collection(self._vehicles)
        self._label = ax.text(0.01, 0.99, "", transform=ax.transAxes, va="top", ha="left",
                              fontsize=8, animated=True)
        self._ax, self._canvas = ax, canvas

    def frame(self, centre: np.ndarray, direction: np.ndarray, colours: Sequence[str],
              label: str = "") -> np.ndarray:
        """An (H, W, 3) uint8 frame with the vehicles at `centre` heading along `direction`."""
        if self._canvas is None:
            self._build()
        canvas = self._canvas
        canvas.restore_region(self._network)
        self._vehicles.set_verts(list(vehicle_boxes(centre, direction)))
        self._vehicles.set_facecolors(list(colours))
        self._ax.draw_artist(self._vehicles)
        self._label.set_text(label)
        self._ax.draw_artist(self._label)
        return np.asarray(canvas.buffer_rgba())[..., :3].copy()
