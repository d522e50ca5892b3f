"""One libsumo simulation per process: start, vehicle types, subscriptions, state arrays.

libsumo is a process-global singleton, so this module owns it: a second env in the same
process must close the first (parallel envs are processes).
"""

from __future__ import annotations

import operator
import weakref
from dataclasses import dataclass

import libsumo
import numpy as np
from libsumo import constants as tc

from sumo_nets.build import sumo_tool
from sumo_nets.config import DriveConfig

VEHICLE_LENGTH = 4.5
VEHICLE_WIDTH = 1.8
# Read once per decision for every vehicle through subscriptions (not one getter per value).
SUBSCRIBED = (tc.VAR_POSITION, tc.VAR_ANGLE, tc.VAR_SPEED, tc.VAR_LANE_ID,
              tc.VAR_LANEPOSITION, tc.VAR_LANEPOSITION_LAT, tc.VAR_DISTANCE, tc.VAR_ROUTE_INDEX)
_subscribed = operator.itemgetter(*SUBSCRIBED)
AGENT_TYPE = "oih_agent"
BACKGROUND_TYPE = "oih_background"
# SUMO's defaults: all safety checks on, strategic/cooperative/speed-gain changes on.
SUMO_SPEED_MODE = 31
SUMO_LANE_CHANGE_MODE = 1621

_owner: weakref.ref | None = None


class SimulationBusy(RuntimeError):
    """Another env of this process holds the libsumo simulation."""


def start(owner: object, net_file: str, cfg: DriveConfig, seed: int) -> None:
    """(Re)start the process' simulation for `owner`."""
    global _owner
    current = _owner() if _owner is not None else None
    if current is not None and current is not owner:
        raise SimulationBusy("libsumo runs one simulation per process: close the other "
                             "driving env first (use processes for parallel envs)")
    if _owner is not None:
        close(owner)
    args = [sumo_tool("sumo"), "--net-file", net_file,
            "--step-length", str(cfg.step_length),
            "--lateral-resolution", str(cfg.lateral_resolution),
            # delay_done: the env stops the colliders and takes them out itself, later
            "--collision.action", "warn" if cfg.delay_done else "remove",
            "--collision.check-junctions", "true",
            # crash = bodies touch, not "closer than minGap" (SUMO's default factor 1)
            "--collision.mingap-factor", "0",
            "--time-to-teleport", "-1", "--no-step-log", "true", "--no-warnings", "true",
            "--duration-log.disable", "true", "--seed", str(int(seed) % (2**31 - 1))]
    libsumo.start(args)
    _owner = weakref.ref(owner)
    _add_types(cfg)


def close(owner: object) -> None:
    global _owner
    current = _owner() if _owner is not None else None
    if current is not None and current is not owner:
        return
    try:
        libsumo.close()
    except Exception:  # noqa: BLE001 - closing a simulation that never started
        pass
    _owner = None


def _add_types(cfg: DriveConfig) -> None:
    # Krauss' driver imperfection: SUMO's default 0.5 is its human-like reference; learning
    # vehicles are driven by actions, where it plays no part
    agent_sigma = 0.5 if cfg.driver == "sumo" else 0.0
    for tid, sigma in ((AGENT_TYPE, agent_sigma), (BACKGROUND_TYPE, 0.5)):
        libsumo.vehicletype.copy("DEFAULT_VEHTYPE", tid)
        libsumo.vehicletype.setLength(tid, VEHICLE_LENGTH)
        libsumo.vehicletype.setWidth(tid, VEHICLE_WIDTH)
        libsumo.vehicletype.setMaxSpeed(tid, cfg.max_speed)
        libsumo.vehicletype.setAccel(tid, cfg.max_accel)
        libsumo.vehicletype.setDecel(tid, cfg.max_decel)
        libsumo.vehicletype.setMaxSpeedLat(tid, cfg.max_lat_speed)
        libsumo.vehicletype.setImperfection(tid, sigma)
    libsumo.vehicletype.setColor(BACKGROUND_TYPE, (160, 160, 160, 255))


@dataclass
class State:
    """Subscribed state of every vehicle in the simulation, as arrays in one order."""

    ids: list[str]
    """Vehicle ids, the row order of every array."""
    index: dict[str, int]
    """Vehicle id -> row."""
    front: np.ndarray
    """(m, 2) front-bumper position (m)."""
    centre: np.ndarray
    """(m, 2) body centre (m)."""
    heading: np.ndarray
    """(m,) radians, math convention (0 = east, counter-clockwise)."""
    speed: np.ndarray
    """(m,) m/s."""
    lane: list[str]
    """Lane id of each vehicle."""
    lane_pos: np.ndarray
    """(m,) front-bumper position along the lane (m)."""
    lat_pos: np.ndarray
    """(m,) lateral offset from the lane centre (m, positive: left)."""
    odometer: np.ndarray
    """(m,) distance driven (m)."""
    route_index: np.ndarray
    """(m,) index of the current edge in the vehicle's route."""
    direction: np.ndarray | None = None
    """(m, 2) unit heading vectors (computed from heading when not given)."""

    def __post_init__(self):
        if self.direction is None:
            self.direction = np.stack([np.cos(self.heading), np.sin(self.heading)], axis=-1) \
                if len(self.heading) else np.zeros((0, 2))


def subscribe(vids) -> None:
    for vid in vids:
        libsumo.vehicle.subscribe(vid, SUBSCRIBED)


def empty_state() -> State:
    z = np.zeros((0, 2))
    e = np.zeros(0)
    return State([], {}, z, z, e, e, [], e, e, e, np.zeros(0, dtype=np.int64))


def halt(vid: str) -> None:
    """Stop a vehicle where it is and keep it there (no speed or lane-change checks: the
    stop is immediate, as MetaDrive makes a dying vehicle static)."""
    try:
        libsumo.vehicle.setSpeedMode(vid, 0)
        libsumo.vehicle.setLaneChangeMode(vid, 0)
        libsumo.vehicle.setSpeed(vid, 0.0)
    except libsumo.TraCIException:
        pass


def remove(vid: str) -> None:
    """Take a vehicle out; its subscription goes first or the next step fails on it."""
    try:
        libsumo.vehicle.unsubscribe(vid)
    except libsumo.TraCIException:
        pass
    try:
        libsumo.vehicle.remove(vid)
    except libsumo.TraCIException:
        pass


def read_state() -> State:
    res = libsumo.vehicle.getAllSubscriptionResults()
    ids = list(res)
    if not ids:
        return empty_state()
    # one pass over the results, then one array per variable (SUBSCRIBED order)
    pos, angle, speed, lane, lane_pos, lat, dist, route_index = zip(
        *map(_subscribed, res.values()), strict=True)
    front = np.array(pos, dtype=float)
    floats = np.array((angle, speed, lane_pos, lat, dist), dtype=float)
    heading = np.radians(90.0 - floats[0])  # SUMO: degrees, 0 = north, clockwise
    direction = np.empty((len(ids), 2))
    np.cos(heading, out=direction[:, 0])
    np.sin(heading, out=direction[:, 1])
    return State(ids, dict(zip(ids, range(len(ids)), strict=True)), front,
                 front - 0.5 * VEHICLE_LENGTH * direction, heading, floats[1], list(lane),
                 floats[2], floats[3], floats[4], np.array(route_index, dtype=np.int64),
                 direction)


def step_and_collect() -> tuple[list[str], list[str], list[tuple[str, str, str]]]:
    """One SUMO step; returns (departed, arrived, collisions as (collider, victim, type))."""
    libsumo.simulation.step()
    cols = [(c.collider, c.victim, c.type) for c in libsumo.simulation.getCollisions()]
    return (list(libsumo.simulation.getDepartedIDList()),
            list(libsumo.simulation.getArrivedIDList()), cols)
