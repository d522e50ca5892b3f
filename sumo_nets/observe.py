"""Observations of all agents at once: ego and route state, pseudo-lidar, K nearest neighbours.

Everything is computed with array operations over the agents of one decision, from the
subscribed `sim.State`; no per-beam Python loops.
"""

from __future__ import annotations

import numpy as np

from sumo_nets.sim import VEHICLE_LENGTH, VEHICLE_WIDTH

EGO_FEATURES = (
    ("speed", "speed / max_speed", "[0, 1]"),
    ("last_accel", "last longitudinal action", "[-1, 1]"),
    ("last_lateral", "last lateral action", "[-1, 1]"),
    ("heading_sin", "sin of heading minus lane direction", "[-1, 1]"),
    ("heading_cos", "cos of heading minus lane direction", "[-1, 1]"),
    ("lane_offset", "lateral offset from the lane centre / half lane width", "[-1, 1]"),
    ("edge_right", "gap to the right road edge / 10 m", "[0, 1]"),
    ("edge_left", "gap to the left road edge / 10 m", "[0, 1]"),
    ("on_route", "1 if the current lane leads on along the route", "{0, 1}"),
    ("lane_end", "distance to the end of the lane / 100 m", "[0, 1]"),
    ("progress", "route fraction driven", "[0, 1]"),
    ("remaining", "distance left on the route / 300 m", "[0, 1]"),
    ("goal_x", "unit vector to the destination, ego frame, forward", "[-1, 1]"),
    ("goal_y", "unit vector to the destination, ego frame, left", "[-1, 1]"),
)
NEIGHBOUR_FEATURES = ("dx / radius", "dy / radius", "dvx / (2 max_speed)",
                      "dvy / (2 max_speed)", "present")
_CIRCLES = 3  # each vehicle body is three discs along its length for the lidar


def obs_size(beams: int, k: int, share_sa: bool) -> int:
    return len(EGO_FEATURES) + beams + k * len(NEIGHBOUR_FEATURES) + 1 + (k if share_sa else 0)


def _rotate(vec: np.ndarray, heading: np.ndarray) -> np.ndarray:
    """World-frame vectors (n, ..., 2) into each agent's frame (x forward, y left)."""
    c, s = np.cos(heading), np.sin(heading)
    while c.ndim < vec.ndim - 1:
        c, s = c[..., None], s[..., None]
    x, y = vec[..., 0], vec[..., 1]
    return np.stack([c * x + s * y, -s * x + c * y], axis=-1)


def nearest(state, agent_rows: np.ndarray, radius: float, k: int):
    """K nearest other vehicles within `radius` of each agent: (rows (n, k), mask (n, k))."""
    d = np.linalg.norm(state.centre[agent_rows][:, None, :] - state.centre[None, :, :], axis=-1)
    d[np.arange(len(agent_rows)), agent_rows] = np.inf
    m = d.shape[1]
    kk = min(k, max(m - 1, 0))
    if kk == 0:
        return np.zeros((len(agent_rows), k), dtype=np.int64), np.zeros((len(agent_rows), k),
                                                                         dtype=bool), d
    part = np.argpartition(d, kk - 1, axis=1)[:, :kk] if kk < m else np.argsort(d, axis=1)[:, :kk]
    order = np.take_along_axis(d, part, axis=1).argsort(axis=1)
    rows = np.take_along_axis(part, order, axis=1)
    mask = np.take_along_axis(d, rows, axis=1) <= radius
    if kk < k:
        pad = k - kk
        rows = np.pad(rows, ((0, 0), (0, pad)))
        mask = np.pad(mask, ((0, 0), (0, pad)))
    return rows, mask, d


def lidar(state, agent_rows: np.ndarray, dist: np.ndarray, beams: int, rng_m: float,
          max_targets: int = 16) -> np.ndarray:
    """Normalised distance (n, beams) to the nearest vehicle body along each beam; 1 = none.

    Bodies are three discs of the vehicle's half width along its length; beam 0 points
    forward and beams go counter-clockwise.
    """
    n, m = len(agent_rows), len(state.ids)
    out = np.ones((n, beams))
    if n == 0 or m < 2:
        return out
    t_count = min(max_targets, m - 1)
    targets = np.argpartition(dist, t_count - 1, axis=1)[:, :t_count]  # (n, T)
    in_range = np.take_along_axis(dist, targets, axis=1) <= rng_m + VEHICLE_LENGTH
    r = VEHICLE_WIDTH / 2
    offs = np.linspace(-(VEHICLE_LENGTH / 2 - r), VEHICLE_LENGTH / 2 - r, _CIRCLES)
    hd = state.heading[targets]  # (n, T)
    fwd = np.stack([np.cos(hd), np.sin(hd)], axis=-1)  # (n, T, 2)
    discs = state.centre[targets][:, :, None, :] + offs[None, None, :, None] * fwd[:, :, None, :]
    rel = (discs - state.centre[agent_rows][:, None, None, :]).reshape(n, -1, 2)  # (n, 3T, 2)
    ang = state.heading[agent_rows][:, None] + np.linspace(0, 2 * np.pi, beams,
                                                           endpoint=False)[None, :]
    u = np.stack([np.cos(ang), np.sin(ang)], axis=-1)  # (n, B, 2)
    t = np.einsum("ntc,nbc->ntb", rel, u)
    d2 = (rel * rel).sum(-1)[:, :, None] - t * t
    hit = (t > 0) & (d2 <= r * r)
    hit &= np.repeat(in_range, _CIRCLES, axis=1)[:, :, None]
    depth = np.where(hit, t - np.sqrt(np.clip(r * r - d2, 0.0, None)), np.inf).min(axis=1)
    return np.clip(depth / rng_m, 0.0, 1.0)


def neighbour_block(state, agent_rows, rows, mask, radius, max_speed) -> np.ndarray:
    """(n, K, 5): relative position and velocity of the K nearest, in the ego frame."""
    n, k = rows.shape
    if n == 0:
        return np.zeros((0, k, len(NEIGHBOUR_FEATURES)))
    vel = state.speed[:, None] * np.stack([np.cos(state.heading), np.sin(state.heading)], -1)
    ego_h = state.heading[agent_rows]
    dpos = _rotate(state.centre[rows] - state.centre[agent_rows][:, None, :], ego_h)
    dvel = _rotate(vel[rows] - vel[agent_rows][:, None, :], ego_h)
    block = np.concatenate([dpos / radius, dvel / (2 * max_speed), np.ones((n, k, 1))], axis=-1)
    block[~mask] = 0.0
    return np.clip(block, -1.0, 1.0)


def ego_block(state, agent_rows, geo, agents, cfg) -> np.ndarray:
    """(n, len(EGO_FEATURES)) ego and route features; `agents` are the AgentRecords in order."""
    n = len(agent_rows)
    out = np.zeros((n, len(EGO_FEATURES)))
    if n == 0:
        return out
    lane_rows = np.array([geo.lane_index.get(state.lane[r], -1) for r in agent_rows])
    known = lane_rows >= 0
    lr = np.where(known, lane_rows, 0)
    lat = state.lat_pos[agent_rows]
    half_w = VEHICLE_WIDTH / 2
    right = geo.lane_right_offset[lr] + lat - half_w
    left = geo.edge_width[lr] - geo.lane_right_offset[lr] - lat - half_w
    lane_err = np.array([
        state.heading[r] - geo.lane_angle(state.lane[r], state.lane_pos[r])
        if state.lane[r] in geo.lane_polyline else 0.0 for r in agent_rows])
    lane_end = geo.lane_length[lr] - state.lane_pos[agent_rows]
    driven = np.array([state.odometer[r] - a.odometer0 for r, a in zip(agent_rows, agents,
                                                                        strict=True)])
    length = np.array([a.route_length for a in agents])
    goal = np.array([a.dest_xy for a in agents]) - state.centre[agent_rows]
    goal = _rotate(goal, state.heading[agent_rows])
    goal /= np.maximum(np.linalg.norm(goal, axis=-1, keepdims=True), 1e-6)
    out[:, 0] = state.speed[agent_rows] / cfg.max_speed
    out[:, 1:3] = np.array([a.last_action for a in agents])
    out[:, 3] = np.sin(lane_err)
    out[:, 4] = np.cos(lane_err)
    out[:, 5] = np.where(known, lat / (geo.lane_width[lr] / 2), 0.0)
    out[:, 6] = np.where(known, right / 10.0, 1.0)
    out[:, 7] = np.where(known, left / 10.0, 1.0)
    out[:, 8] = np.array([a.on_route for a in agents], dtype=float)
    out[:, 9] = np.where(known, lane_end / 100.0, 1.0)
    out[:, 10] = driven / length
    out[:, 11] = (length - driven) / 300.0
    out[:, 12:14] = goal
    return np.clip(out, -1.0, 1.0)
