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
_DISC_OFFSETS = np.linspace(-(VEHICLE_LENGTH / 2 - VEHICLE_WIDTH / 2),
                            VEHICLE_LENGTH / 2 - VEHICLE_WIDTH / 2, _CIRCLES)
"""Disc centres along the body from its centre (m): the end discs touch the bumpers."""
NEIGHBOUR_COUNT_SCALE = 10.0
"""nbr_mean central features: the neighbour count is divided by this."""


def clip_inplace(a: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """np.clip(a, lo, hi, out=a) as two ufunc calls: the same values (NaN stays NaN), but
    np.clip's Python dispatch costs more than the clipping on these small arrays."""
    np.maximum(a, lo, out=a)
    return np.minimum(a, hi, out=a)


def obs_size(beams: int, k: int) -> int:
    """Length of an agent's observation with `beams` lidar beams and `k` neighbour slots."""
    return len(EGO_FEATURES) + beams + k * len(NEIGHBOUR_FEATURES) + 1


def central_size(kind: str, beams: int, k: int) -> int:
    """Length of ``infos[agent]["central"]`` for central features `kind` (0: none)."""
    return {"none": 0, "nbr_sa": k, "nbr_mean": obs_size(beams, k) + 1}[kind]


def neighbour_mean(obs: dict[str, np.ndarray], neighbours: list[str], width: int
                   ) -> np.ndarray:
    """nbr_mean features: the mean of the neighbours' observations (those in `obs`) and
    their count / NEIGHBOUR_COUNT_SCALE; zeros without neighbours."""
    out = np.zeros(width + 1, np.float32)
    nb = [obs[j] for j in neighbours if j in obs]
    if nb:
        out[:width] = np.mean(nb, axis=0)
        out[width] = len(nb) / NEIGHBOUR_COUNT_SCALE
    return out


def _rotate(vec: np.ndarray, direction: np.ndarray) -> np.ndarray:
    """World-frame vectors (n, ..., 2) into each agent's frame (x forward, y left)."""
    c, s = direction[:, 0], direction[:, 1]
    while c.ndim < vec.ndim - 1:
        c, s = c[..., None], s[..., None]
    x, y = vec[..., 0], vec[..., 1]
    return np.stack([c * x + s * y, -s * x + c * y], axis=-1)


def nearest(state, agent_rows: np.ndarray, radius: float, k: int):
    """K nearest other vehicles within `radius` of each agent: (rows (n, k), mask (n, k),
    distances (n, m) with inf at each agent's own row)."""
    # x and y apart: the same sqrt(dx^2 + dy^2) as a norm over (n, m, 2), without the
    # 3-d temporaries and the reduction over an axis of two
    cx, cy = state.centre[:, 0], state.centre[:, 1]
    dx = cx[agent_rows][:, None] - cx
    dy = cy[agent_rows][:, None] - cy
    d = np.sqrt(dx * dx + dy * dy)
    d[np.arange(len(agent_rows)), agent_rows] = np.inf
    m = d.shape[1]
    kk = min(k, max(m - 1, 0))
    if kk == 0:
        return np.zeros((len(agent_rows), k), dtype=np.int64), np.zeros((len(agent_rows), k),
                                                                         dtype=bool), d
    rows = np.argsort(d, axis=1)[:, :kk]  # one sort beats partition + sort at these sizes
    # plain fancy indexing: take_along_axis builds the same index in Python on every call
    mask = d[np.arange(len(agent_rows))[:, None], rows] <= radius
    if kk < k:
        pad = k - kk
        rows = np.pad(rows, ((0, 0), (0, pad)))
        mask = np.pad(mask, ((0, 0), (0, pad)))
    return rows, mask, d


def lidar(state, agent_rows: np.ndarray, dist: np.ndarray, beams: int, rng_m: float) -> np.ndarray:
    """Normalised distance (n, beams) to the nearest vehicle body along each beam; 1 = none.

    Bodies are three discs of the vehicle's half width along its length; beam 0 points
    forward and beams go counter-clockwise. Each (agent, disc) pair only visits the few
    beams inside the disc's angular span, so the cost grows with pairs in range, not with
    agents x vehicles x beams. The arrays are small (a few thousand entries), so the cost
    is the number of numpy calls: x and y ride as the two rows of one (2, ...) array (one
    call for both, no strided (., 2) pairs) and each vehicle's discs are placed once, not
    once per agent that sees it.
    """
    n, m = len(agent_rows), len(state.ids)
    out = np.full(n * beams, np.inf)
    if n == 0 or m < 2:
        return np.ones((n, beams))
    r = VEHICLE_WIDTH / 2
    ai, vj = np.nonzero(dist <= rng_m + VEHICLE_LENGTH / 2)  # pairs in range (self excluded)
    if len(ai):
        # x and y as the two rows of one array: each numpy call below serves both (the
        # same elementwise arithmetic as two separate arrays, half the calls)
        centre = state.centre.T[:, :, None]  # (2, m, 1)
        disc = centre + _DISC_OFFSETS * state.direction.T[:, :, None]  # (2, m, discs)
        rel = (disc[:, vj] - centre[:, agent_rows[ai]]).reshape(2, -1)  # (2, pairs x discs)
        rel_x, rel_y = rel  # pair-major
        d = np.hypot(rel_x, rel_y)
        # a disc around the ego's own centre is a crash
        keep = np.flatnonzero((d > r) & (d - r <= rng_m))
        rel_x, rel_y, d = rel_x[keep], rel_y[keep], d[keep]
        ai = ai[keep // _CIRCLES]
        step = 2 * np.pi / beams
        bearing = np.arctan2(rel_y, rel_x) - state.heading[agent_rows][ai]
        half = np.arcsin(r / d)  # no clip: `keep` holds d > r only, so r / d < 1
        k0 = np.ceil((bearing - half) / step).astype(np.int64)
        k1 = np.floor((bearing + half) / step).astype(np.int64)
        count = np.maximum(k1 - k0 + 1, 0)
        # beam k0, k0 + 1, ..., k1 of each disc, discs one after another
        k = np.arange(count.sum()) + np.repeat(k0 - (np.cumsum(count) - count), count)
        d, bearing = np.repeat(d, count), np.repeat(bearing, count)
        # exact ray-disc distance along beam k: t - sqrt(r^2 - d_perp^2)
        delta = k * step - bearing
        t = d * np.cos(delta)
        perp2 = np.maximum(r * r - (d * np.sin(delta)) ** 2, 0.0)
        np.minimum.at(out, np.repeat(ai, count) * beams + np.mod(k, beams), t - np.sqrt(perp2))
    out /= rng_m
    return clip_inplace(out.reshape(n, beams), 0.0, 1.0)


def neighbour_block(state, agent_rows, rows, mask, radius, max_speed) -> np.ndarray:
    """(n, K, 5): relative position and velocity of the K nearest, in the ego frame."""
    n, k = rows.shape
    block = np.zeros((n, k, len(NEIGHBOUR_FEATURES)))
    if n == 0:
        return block
    # x and y apart, as in `_rotate`: (n, K) arrays instead of (n, K, 2) stacks
    cx, cy = state.centre[:, 0], state.centre[:, 1]
    ux, uy = state.direction[:, 0], state.direction[:, 1]
    vx, vy = state.speed * ux, state.speed * uy
    c, s = ux[agent_rows][:, None], uy[agent_rows][:, None]
    ego = agent_rows[:, None]
    for col, (x, y, scale) in enumerate(((cx, cy, radius), (vx, vy, 2 * max_speed))):
        dx, dy = x[rows] - x[ego], y[rows] - y[ego]
        block[..., 2 * col] = (c * dx + s * dy) / scale
        block[..., 2 * col + 1] = (-s * dx + c * dy) / scale
    block[..., 4] = 1.0
    block[~mask] = 0.0
    return clip_inplace(block, -1.0, 1.0)


def ego_block(state, agent_rows, geo, agents, cfg) -> np.ndarray:
    """(n, len(EGO_FEATURES)) ego and route features; `agents` are the AgentRecords in order."""
    n = len(agent_rows)
    out = np.empty((n, len(EGO_FEATURES)))
    if n == 0:
        return out
    lanes, lane_row = state.lane, geo.lane_index.get
    lr = np.array([lane_row(lanes[r], -1) for r in agent_rows.tolist()])
    per = np.array([(a.odometer0, a.route_length, a.dest_xy[0], a.dest_xy[1], a.last_action[0],
                     a.last_action[1], a.on_route) for a in agents], dtype=float)
    lat = state.lat_pos[agent_rows]
    pos = state.lane_pos[agent_rows]
    right_off = geo.lane_right_offset[lr]
    half_w = VEHICLE_WIDTH / 2
    lane_err = state.heading[agent_rows] - geo.lane_angles(lr, pos)
    driven = state.odometer[agent_rows] - per[:, 0]
    # the destination in the ego frame (as `_rotate`), as a unit vector
    c, s = state.direction[agent_rows, 0], state.direction[agent_rows, 1]
    gx, gy = per[:, 2] - state.centre[agent_rows, 0], per[:, 3] - state.centre[agent_rows, 1]
    gx, gy = c * gx + s * gy, -s * gx + c * gy
    norm = np.maximum(np.hypot(gx, gy), 1e-6)
    # one column per feature, in EGO_FEATURES order
    out[:, 0] = state.speed[agent_rows] / cfg.max_speed
    out[:, 1:3] = per[:, 4:6]
    out[:, 3] = np.sin(lane_err)
    out[:, 4] = np.cos(lane_err)
    out[:, 5] = lat / (geo.lane_width[lr] / 2)
    out[:, 6] = (right_off + lat - half_w) / 10.0
    out[:, 7] = (geo.edge_width[lr] - right_off - lat - half_w) / 10.0
    out[:, 8] = per[:, 6]
    out[:, 9] = (geo.lane_length[lr] - pos) / 100.0
    out[:, 10] = driven / per[:, 1]
    out[:, 11] = (per[:, 1] - driven) / 300.0
    out[:, 12] = gx / norm
    out[:, 13] = gy / norm
    unknown = lr < 0  # a lane the network tables do not know: neutral lane features
    if unknown.any():
        out[unknown, 3:8] = (0.0, 1.0, 0.0, 1.0, 1.0)
        out[unknown, 9] = 1.0
    return clip_inplace(out, -1.0, 1.0)
