"""Scenario specs: which network, how many agents, where agents enter and where they go.

Geometry (spawn slots, routes, lane tables) is read from the built network with sumolib,
never written by hand, so it stays true when a source changes.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cache
from pathlib import Path

import numpy as np
import sumolib

from sumo_nets.build import build_network

_NO_EDGES: frozenset[str] = frozenset()  # the next edges of a lane without connections


@dataclass(frozen=True)
class ScenarioSpec:
    """A driving scenario: network, default population and entry -> exit movements."""

    name: str
    """Scenario name (``SCENARIOS`` key)."""
    network: str
    """Network built by `sumo_nets.build`."""
    num_agents: int
    """Default number of agents on the road."""
    movements: dict[str, tuple[str, ...]]
    """Entry edge -> exit edges reachable from it."""
    spawn_length: float = 40.0
    """Spawn slots cover this many metres at the start of an entry."""
    slot_length: float = 8.0
    """Length of one spawn slot (MetaDrive: 8 m x lane width)."""
    description: str = ""
    """One line for listings."""


SCENARIOS: dict[str, ScenarioSpec] = {
    "bottleneck": ScenarioSpec(
        "bottleneck", "bottleneck", 20,
        {"we_in": ("we_out",), "ew_in": ("ew_out",)},
        description="4 lanes each way narrow to a 20 m single-lane neck and widen again"),
    "t-intersection": ScenarioSpec(
        "t-intersection", "t-intersection", 30,
        {"w_in": ("e_out", "s_out"), "e_in": ("w_out", "s_out"), "s_in": ("e_out", "w_out")},
        description="2-lane main road east-west, 2-lane minor road from the south that yields"),
    "roundabout": ScenarioSpec(
        "roundabout", "roundabout", 40,
        {f"{a}_in": tuple(f"{b}_out" for b in ("east", "north", "west", "south") if b != a)
         for a in ("east", "north", "west", "south")},
        description="4 arms of 2 lanes each way on a 2-lane ring (inner radius about 30 m)"),
}


class ScenarioError(ValueError):
    """Unknown scenario name."""


def get_spec(name: str) -> ScenarioSpec:
    if name not in SCENARIOS:
        raise ScenarioError(f"unknown scenario {name!r}; valid choices: {', '.join(SCENARIOS)}")
    return SCENARIOS[name]


@dataclass(frozen=True)
class SpawnSlot:
    entry: str
    """Entry edge."""
    lane: int
    """Lane index on the entry (0: rightmost)."""
    pos: float
    """Front-bumper lane position at departure (m)."""
    xy: tuple[float, float]
    """Vehicle centre at departure (m)."""
    exits: tuple[str, ...]
    """The entry's exits this lane leads to (its connections reach the route's next edge);
    an agent spawned here is given one of them, so every task is achievable without a
    lane change on the entry."""
    order: int
    """Place along its lane: 0 is the first slot, at the start of the entry (no agent can
    come from behind it; SUMO inserts background cars there only into a safe gap), 1 the
    next one downstream, and so on."""


@dataclass
class Geometry:
    """Everything the env needs about the network, precomputed once per process."""

    net_file: Path
    """The built .net.xml."""
    slots: list[SpawnSlot]
    """Spawn slots of every entry."""
    routes: dict[tuple[str, str], tuple[str, ...]]
    """(entry, exit) -> edge ids."""
    route_length: dict[tuple[str, str], float]
    """(entry, exit) -> route length (m)."""
    destination_xy: dict[str, tuple[float, float]]
    """Exit edge -> end point of its centre."""
    lane_index: dict[str, int]
    """Lane id -> row in the lane arrays below (internal lanes included)."""
    lane_width: np.ndarray
    """Lane width (m)."""
    lane_right_offset: np.ndarray
    """Distance of the lane's centre from its edge's right side (m)."""
    edge_width: np.ndarray
    """Width of the lane's edge (m)."""
    lane_length: np.ndarray
    """Lane length (m)."""
    lane_next_edges: dict[str, frozenset[str]] = field(default_factory=dict)
    """Lane id -> edges its connections lead to."""
    lane_shapes: list[tuple[list[tuple[float, float]], float]] = field(default_factory=list)
    """(shape, width) of every non-internal lane, for drawing."""
    junction_shapes: list[list[tuple[float, float]]] = field(default_factory=list)
    """Junction polygons, for drawing."""
    lane_polyline: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)
    """Lane id -> (cumulative lengths along the shape, direction of each segment in
    radians)."""

    def lane_angles(self, lane_rows: np.ndarray, pos: np.ndarray) -> np.ndarray:
        """Direction (radians) of lanes given by row in the lane arrays, at lane positions."""
        base, starts, angles = self._segments
        # segment starts of all lanes in one sorted array: lane row r is offset by r * 1e6 m
        k = np.searchsorted(starts, pos + 1e6 * lane_rows, side="right") - 1
        k = np.clip(k, base[lane_rows], base[lane_rows + 1] - 1)
        return angles[k]

    def __post_init__(self):
        ids = sorted(self.lane_index, key=self.lane_index.get)
        base = np.cumsum([0] + [len(self.lane_polyline[i][1]) for i in ids])
        starts = np.concatenate([self.lane_polyline[i][0][:-1] + 1e6 * r
                                 for r, i in enumerate(ids)]) if ids else np.zeros(0)
        angles = np.concatenate([self.lane_polyline[i][1] for i in ids]) if ids else starts
        self._segments = (base, starts, angles)

    def leads_on(self, lane_id: str, route: tuple[str, ...], edge_pos: int) -> bool:
        """Whether `lane_id` (on route edge `edge_pos`) connects to the next route edge."""
        if lane_id.startswith(":") or edge_pos >= len(route) - 1:
            return True
        return route[edge_pos + 1] in self.lane_next_edges.get(lane_id, _NO_EDGES)


def _lane_end_xy(shape: list[tuple[float, float]]) -> tuple[float, float]:
    return float(shape[-1][0]), float(shape[-1][1])


@cache
def _read_net(name: str):
    net_file = build_network(get_spec(name).network)
    return net_file, sumolib.net.readNet(str(net_file), withInternal=True)


@cache
def load_geometry(name: str, spawn_length: float | None = None) -> Geometry:
    """Geometry of scenario `name`; spawn slots cover `spawn_length` m (None: the spec's)."""
    spec = get_spec(name)
    net_file, net = _read_net(name)
    reach = spec.spawn_length if spawn_length is None else float(spawn_length)
    routes, lengths, dest = {}, {}, {}
    for entry, exits in spec.movements.items():
        for ex in exits:
            path, _cost = net.getShortestPath(net.getEdge(entry), net.getEdge(ex))
            if path is None:
                raise ScenarioError(f"{name}: no route from {entry} to {ex}")
            ids = tuple(e.getID() for e in path)
            routes[(entry, ex)] = ids
            lengths[(entry, ex)] = float(sum(e.getLength() for e in path))
            lanes = net.getEdge(ex).getLanes()
            ends = np.array([_lane_end_xy(ln.getShape()) for ln in lanes])
            dest[ex] = tuple(float(v) for v in ends.mean(axis=0))
    lane_ids, widths, right_off, edge_w, lens, nxt, polylines = [], [], [], [], [], {}, {}
    for edge in net.getEdges(withInternal=True):
        lanes = edge.getLanes()
        total = float(sum(ln.getWidth() for ln in lanes))
        acc = 0.0
        for ln in lanes:  # index 0 is the rightmost lane
            lane_ids.append(ln.getID())
            widths.append(ln.getWidth())
            right_off.append(acc + ln.getWidth() / 2)
            acc += ln.getWidth()
            edge_w.append(total)
            lens.append(ln.getLength())
            nxt[ln.getID()] = frozenset(c.getTo().getID() for c in ln.getOutgoing())
            pts = np.asarray(ln.getShape(), dtype=float)
            seg = np.diff(pts, axis=0)
            if len(seg) == 0:
                seg = np.array([[1.0, 0.0]])
            # shapes are drawn lengths; SUMO lane positions use the lane's length, so scale
            seglen = np.hypot(seg[:, 0], seg[:, 1])
            scale = ln.getLength() / max(seglen.sum(), 1e-9)
            polylines[ln.getID()] = (np.concatenate([[0.0], np.cumsum(seglen * scale)]),
                                     np.arctan2(seg[:, 1], seg[:, 0]))
    slots: list[SpawnSlot] = []
    for entry, exits in spec.movements.items():
        edge = net.getEdge(entry)
        for lane in edge.getLanes():
            goes = tuple(ex for ex in exits if len(routes[(entry, ex)]) < 2
                         or routes[(entry, ex)][1] in nxt[lane.getID()])
            if not goes:
                continue  # a lane that leads to none of the entry's exits gets no slots
            n = int(min(reach, lane.getLength() - 1.0) // spec.slot_length)
            for k in range(n):
                pos = spec.slot_length * (k + 1) - 1.0
                x, y = sumolib.geomhelper.positionAtShapeOffset(lane.getShape(), pos - 2.25)
                slots.append(SpawnSlot(entry, lane.getIndex(), pos, (x, y), goes, k))
    shapes = [([tuple(map(float, p)) for p in ln.getShape()], float(ln.getWidth()))
              for e in net.getEdges(withInternal=False) for ln in e.getLanes()]
    junctions = [[tuple(map(float, p)) for p in n.getShape()] for n in net.getNodes()
                 if len(n.getShape()) >= 3]
    return Geometry(
        net_file=net_file, slots=slots, routes=routes, route_length=lengths,
        destination_xy=dest, lane_index={lid: i for i, lid in enumerate(lane_ids)},
        lane_width=np.array(widths), lane_right_offset=np.array(right_off),
        edge_width=np.array(edge_w), lane_length=np.array(lens), lane_next_edges=nxt,
        lane_polyline=polylines, lane_shapes=shapes, junction_shapes=junctions)
