"""The PettingZoo ParallelEnv of the driving world, over libsumo.

Observation of each agent (float32, all entries in [-1, 1]), in this order:

| slice            | size | content                                                       |
|------------------|------|---------------------------------------------------------------|
| 0                | 1    | speed / max_speed                                             |
| 1-2              | 2    | last action (longitudinal, lateral)                           |
| 3-4              | 2    | sin, cos of heading minus lane direction                      |
| 5                | 1    | lateral offset from the lane centre / half lane width         |
| 6-7              | 2    | gap to the right and left road edges / 10 m                   |
| 8                | 1    | on-route indicator: the current lane leads on along the route |
| 9                | 1    | distance to the end of the current lane / 100 m               |
| 10-11            | 2    | route fraction driven; distance left / 300 m                  |
| 12-13            | 2    | unit vector to the destination in the ego frame               |
| 14 .. 14+B       | B    | pseudo-lidar, B beams (72) over 360 deg from forward, CCW:    |
|                  |      | distance to the nearest vehicle body / range (40 m), 1 = none |
| next 5K          | 5K   | K (4) nearest vehicles within the radius, nearest first:      |
|                  |      | dx, dy / radius, dvx, dvy / (2 max_speed) in the ego frame,   |
|                  |      | present flag (all zero when the slot is empty)                |
| last             | 1    | own self-awareness SA in [0, 1]                               |

Action: Box([-1, 1]^2): longitudinal (x max_accel forward, x max_decel braking) and lateral
(x max_lat_speed, SUMO's sublane model, positive = left). Learning vehicles run with speed
mode 0 and lane-change mode 0: SUMO neither brakes nor yields for them, and its collision
detection (junctions included) decides crashes.

Each agent leaves on success (end of its route: +success_reward), crash, off-route (at the
end of a lane that does not lead on along its route) or timeout (truncation: it has driven
its life cap, `DriveConfig.life_cap`, or the episode is cut at end_factor x horizon
decisions). New agents take free spawn slots until the horizon (respawns only each entry
lane's first slot, `DriveConfig.respawn_slots`), each given an exit its spawn lane leads
to; agent ids are never reused within an episode. The cut leaves an agent spawned at the
horizon its whole life cap (`DriveConfig` refuses settings where it would not), so every
agent can finish. With `DriveConfig.delay_done` an agent that ended without success stays,
stopped, for that many decisions, an obstacle to the others (as MetaDrive's dying vehicles),
and no longer counts as anyone's neighbour. `DrivingEnv` documents the
infos, the critic-only features and rendering.
"""

from __future__ import annotations

from collections.abc import Collection

import libsumo
import numpy as np
from gymnasium import logger, spaces
from pettingzoo import ParallelEnv

from sumo_nets import observe, sim
from sumo_nets.agents import AgentRecord
from sumo_nets.config import DriveConfig
from sumo_nets.emotion import Mood, noisy_action, noisy_observation
from sumo_nets.render import AGENT, BACKGROUND, IRRATIONAL, WRECK, TopDown
from sumo_nets.scenarios import get_spec, load_geometry

_FREE_RADIUS = 8.0  # a spawn slot is free when no vehicle centre is this close (m)
_LANE_END_MARGIN = 1.0  # at the end of a dead-end lane within this margin -> off route (m)
_TERMINAL = ("success", "crash", "off_route")  # outcomes that terminate; "timeout" truncates
_NO_ACTION = np.zeros(2)  # the last action of an agent that sent none (shared, read-only)
_NO_ACTION.flags.writeable = False


def resolve_config(scenario: str, **options) -> DriveConfig:
    """The validated `DriveConfig` of ``make_env(scenario, **options)``, with the scenario's
    defaults filled in (what a run directory records as used)."""
    spec = get_spec(scenario)
    cfg = DriveConfig.from_options(**options)
    if cfg.num_agents is None:
        cfg.num_agents = spec.num_agents
    if cfg.spawn_length is None:
        cfg.spawn_length = spec.spawn_length
    cfg.max_spawns = cfg.max_spawns or 20 * cfg.num_agents
    return cfg


def _action_array(given: list) -> np.ndarray:
    """(n, 2) float actions from one entry per agent (None: no action, zeros)."""
    if all(a is None for a in given):  # SUMO drivers, or a policy that sent nothing
        return np.zeros((len(given), 2))
    zero = np.zeros(2)
    rows = [zero if a is None else a for a in given]
    try:  # one conversion for the usual (2,) arrays; anything else is reshaped one by one
        raw = np.array(rows, dtype=float)
        if raw.shape == (len(given), 2):
            return raw
    except (TypeError, ValueError):
        pass
    try:
        return np.array([np.asarray(a, dtype=float).reshape(2) for a in rows])
    except (TypeError, ValueError):
        raise ValueError("each action must be 2 numbers (longitudinal, lateral)") from None


class DrivingEnv(ParallelEnv):
    """PettingZoo ParallelEnv of one scenario; `options` are `DriveConfig` fields.

    Observations and actions are described in the module docstring. ``cfg`` is the
    resolved `DriveConfig`. Dicts returned by ``reset`` and ``step`` are keyed by the
    agents that acted in (or, for ``reset``, start) the step, plus agents spawned in it.

    ``infos[agent]`` (from ``reset`` and every ``step``):

    - ``outcome``: None while driving; on the step the agent ends "success", "crash",
      "off_route" (all three terminated) or "timeout" (truncated: older than the life cap,
      or at the episode cut).
    - ``crash_with``: id of the other vehicle of a crash, else None.
    - ``sa``, ``emotion``: self-awareness and emotion in [0, 1] after the step
      (`DriveConfig.emotion_model`); ``speed``: the vehicle's speed at the step (m/s).
    - ``irrational``: whether emotion-driven noise applies to the agent.
    - ``noise``: the noise applied in the step, empty for a rational agent: ``obs_std``,
      ``dropped_beams``, ``dropped_neighbours`` (emotion obs/both), ``act_std``,
      ``act_noise`` (emotion act/both).
    - ``x``, ``y``: the vehicle's centre (m); ``entry``, ``exit``: its movement (edge ids).
    - ``neighbours``: ids of the agents whose centre is within ``neighbour_radius`` m
      (CoPO's and NePO's neighbourhood), agents that went off route or timed out in this
      step included; an agent that crashed is out of SUMO (or, with ``delay_done``, a
      stopped obstacle) and no one's neighbour from its crash on.
    - ``neighbour_reward``: mean reward of this step over the ``neighbours`` that acted in
      it, 0.0 without any (and from ``reset``): CoPO's neighbourhood reward.
    - ``central`` (only with ``central`` other than "none"): critic-only features for
      centralised training, float32.
      ``nbr_sa``: the SA of the K nearest vehicles of the observation's neighbour slots
      (0 for an empty slot, a background vehicle or a stopped one); the emotion noise of
      the observation covers them too (a dropped neighbour's SA reads 0). ``nbr_mean``:
      the mean of the ``neighbours``' observations of this step and their count / 10
      (observation size + 1). An agent gone from SUMO keeps its last ``nbr_sa``; its
      ``nbr_mean`` is over its last neighbours' observations of this step. Sizes:
      `sumo_nets.observe.central_size`.
    - ``record`` (only on the step the agent ends): its episodes.csv row, the keys of
      `sumo_nets.agents.AgentRecord.record`: agent, spawn_step, end_step, outcome, return,
      distance_m, mean_speed_kmh, irrational, mean_emotion, max_emotion, entry, exit,
      end_x, end_y, crash_with, crash_kind. Collected in infos order, step by step, they
      give an env episode's rows in the order agents end.

    ``state()`` is not provided: the critic-only features are per agent (``central``).

    ``add_agent(entry, exit_, lane, pos)`` places an agent by hand (it departs with the next
    step), for scripted situations such as a queue at the bottleneck's neck.

    ``render_mode="rgb_array"``: ``render()`` returns a top-down frame (H x W x 3 uint8) of
    the network and every vehicle (`sumo_nets.render`); it reads the simulation only, so
    rendering leaves every record unchanged.
    """

    metadata = {"name": "oih_drive_v0", "render_modes": ["rgb_array"]}

    def __init__(self, scenario: str, render_mode: str | None = None, **options):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"unknown render_mode {render_mode!r}; valid choices: "
                             f"{', '.join(self.metadata['render_modes'])}")
        self.render_mode = render_mode
        self.scenario = scenario
        self.cfg = resolve_config(scenario, **options)
        self.metadata = {**self.metadata, "render_fps": 1.0 / self.decision_dt}
        self.geo = load_geometry(scenario, self.cfg.spawn_length)
        if self.cfg.num_agents > len(self.geo.slots):
            raise ValueError(f"{scenario} has {len(self.geo.slots)} spawn slots; num_agents "
                             f"must not exceed it (or raise spawn_length)")
        self.possible_agents = [f"agent{i}" for i in range(self.cfg.max_spawns)]
        k, beams = self.cfg.num_neighbours, self.cfg.lidar_beams
        self._obs_dim = observe.obs_size(beams, k)
        # the nbr_sa features ride behind the observation through the emotion noise
        self._view_dim = self._obs_dim + (k if self.cfg.central == "nbr_sa" else 0)
        self._obs_space = spaces.Box(-1.0, 1.0, (self._obs_dim,), np.float32)
        self._act_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
        n_ego = len(observe.EGO_FEATURES)
        self._lidar = slice(n_ego, n_ego + beams)
        self._nbrs = slice(n_ego + beams, n_ego + beams + k * len(observe.NEIGHBOUR_FEATURES))
        self._nbr_sa = slice(self._obs_dim, self._view_dim) if self._view_dim > self._obs_dim \
            else None
        self._routes = {key: f"r_{key[0]}_{key[1]}" for key in self.geo.routes}
        self._slot_xy = np.array([slot.xy for slot in self.geo.slots])
        self._respawn_ok = np.array([self.cfg.respawn_slots == "any" or slot.order == 0
                                     for slot in self.geo.slots])
        self._lane_length = {lid: float(self.geo.lane_length[i])
                             for lid, i in self.geo.lane_index.items()}
        self._life = self.cfg.agent_life
        self._rng = np.random.default_rng()
        self._open = False
        self._manual: list[str] = []  # agents placed by hand, inserted with the next step
        self._renderer: TopDown | None = None
        self._recs: dict[str, AgentRecord] = {}
        self._dying: dict[str, int] = {}  # stopped vehicle -> the decision it ended in
        self._state = sim.empty_state()
        self.agents: list[str] = []
        self._t = 0

    # ---- PettingZoo API ---------------------------------------------------------------
    def observation_space(self, agent):
        return self._obs_space

    def action_space(self, agent):
        return self._act_space

    @property
    def decision_dt(self) -> float:
        return self.cfg.step_length * self.cfg.decision_repeat

    def reset(self, seed=None, options=None):
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        sumo_seed = int(self._rng.integers(0, 2**31 - 1))
        sim.start(self, str(self.geo.net_file), self.cfg, sumo_seed)
        self._open = True
        for (entry, ex), rid in self._routes.items():
            libsumo.route.add(rid, list(self.geo.routes[(entry, ex)]))
        self._t = 0
        self._manual.clear()
        self._next_id = 0
        self._next_bg = 0
        self._recs = {}
        self._background: set[str] = set()
        self._dying = {}
        # not read_state(): libsumo may still hold the last simulation's subscription results
        self._state = sim.empty_state()
        self._taken: set[int] = set()
        initial = (options or {}).get("initial_agents", self.cfg.num_agents)
        new = self._spawn(int(initial))
        self._refill_background()
        self._advance(1)
        new = self._confirm_departures(new)
        self.agents = new
        obs, noise, central = self._observe(self.agents)
        return obs, self._infos(self.agents, noise, central, {}, {})

    def step(self, actions):
        """One decision: apply actions, respawn, advance SUMO, settle outcomes, observe."""
        if not self._open:
            raise RuntimeError("call reset() before step()")
        self._t += 1
        if self._dying:
            self._clear_dying()
        acting = list(self.agents)
        noise = self._apply_actions(acting, actions)
        spawned = self._respawn(len(acting))
        self._advance(self.cfg.decision_repeat)
        spawned = self._confirm_departures(spawned)
        cut = self._t >= self.cfg.end_factor * self.cfg.horizon
        rewards, terms, truncs, alive, ended = self._settle(acting, spawned, cut)
        obs, obs_noise, central = self._observe(acting + spawned)
        for aid, extra in obs_noise.items():
            noise.setdefault(aid, {}).update(extra)
        infos = self._infos(acting + spawned, noise, central, rewards, ended, set(acting))
        self.agents = [] if cut else alive
        if not self.agents:
            self._remove_leftovers()
        return obs, rewards, terms, truncs, infos

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            logger.warn("render() was called without a render_mode; make the env with "
                        "render_mode='rgb_array'")
            return None
        if self._renderer is None:
            self._renderer = TopDown(self.geo.lane_shapes, self.geo.junction_shapes)
        st = self._state
        show, colours = [], []
        for row, vid in enumerate(st.ids):
            rec = self._recs.get(vid)
            if vid in self._dying:
                show.append(row)
                colours.append(WRECK)
                continue
            if rec is not None and rec.outcome is not None:
                continue  # ended in this step: already out of SUMO
            show.append(row)
            colours.append(BACKGROUND if rec is None else IRRATIONAL if rec.irrational
                           else AGENT)
        label = f"{self.scenario}  decision {self._t}  agents {len(self.agents)}"
        return self._renderer.frame(st.centre[show], st.direction[show], colours, label)

    def close(self):
        if self._open:
            sim.close(self)
            self._open = False

    def __del__(self):
        try:
            self.close()
        except Exception:  # noqa: BLE001 - interpreter shutdown
            pass

    # ---- staging (tests and scripted experiments) -----------------------------------
    def add_agent(self, entry: str, exit_: str, lane: int, pos: float, speed: float = 0.0,
                  irrational: bool | None = None) -> str:
        """Place an agent by hand (takes effect with the next step); returns its id."""
        if (entry, exit_) not in self._routes:
            raise ValueError(f"no movement {entry} -> {exit_} in {self.scenario}; valid: "
                             f"{', '.join(f'{a}->{b}' for a, b in self._routes)}")
        aid = self._new_agent(entry, exit_, lane, pos, speed, irrational)
        self._manual.append(aid)
        return aid

    # ---- the steps of a decision --------------------------------------------------------
    def _apply_actions(self, acting: list[str], actions: dict) -> dict[str, dict]:
        """Send every agent's action to SUMO; returns the action noise applied per agent."""
        noise: dict[str, dict] = {a: {} for a in acting}
        if not acting:
            return noise
        cfg = self.cfg
        if cfg.driver == "sumo" and not any(actions.get(a) is not None for a in acting):
            # SUMO drives and nobody sent an action (the usual SUMO-driver loop): every last
            # action is zero and nothing goes to SUMO (`DriveConfig` refuses action noise
            # with SUMO drivers), so skip the array round trip
            for aid in acting:
                self._recs[aid].last_action = _NO_ACTION
            return noise
        raw = _action_array([actions.get(a) for a in acting])
        if not np.isfinite(raw).all():
            bad = [a for a, row in zip(acting, raw, strict=True) if not np.isfinite(row).all()]
            raise ValueError(f"actions must be finite; got NaN or inf for {', '.join(bad)}")
        acts = np.clip(raw, -1.0, 1.0)
        if cfg.emotion in ("act", "both"):
            for i, aid in enumerate(acting):
                rec = self._recs[aid]
                if rec.irrational:
                    acts[i], noise[aid] = noisy_action(acts[i], rec.mood.emotion, self._rng,
                                                       cfg.act_noise_std)
        for aid, act in zip(acting, acts, strict=True):
            self._recs[aid].last_action = act
        if cfg.driver != "learning":
            return noise
        st = self._state
        speed = st.speed[[st.index[a] for a in acting]]
        acc = acts[:, 0] * np.where(acts[:, 0] >= 0, cfg.max_accel, cfg.max_decel)
        # SUMO does not cap a commanded acceleration at the type's max speed
        acc = np.minimum(acc, (cfg.max_speed - speed) / self.decision_dt).tolist()
        lat = (acts[:, 1] * cfg.max_lat_speed * self.decision_dt).tolist()
        dt = self.decision_dt
        dying = self._dying
        for aid, a, d in zip(acting, acc, lat, strict=True):
            if aid in dying:  # hit in reset's first SUMO step: it stays stopped
                continue
            libsumo.vehicle.setAcceleration(aid, a, dt)
            if abs(d) > 1e-3:
                libsumo.vehicle.changeSublane(aid, d)
        return noise

    def _respawn(self, n_acting: int) -> list[str]:
        """Agents placed by hand and respawns into free slots (until the horizon), and the
        background refill. They go in before SUMO advances: they depart within this
        decision's SUMO steps."""
        self._taken = set()
        spawned = list(self._manual)
        self._manual.clear()
        if self.cfg.respawn and self._t < self.cfg.horizon:
            spawned += self._spawn(self.cfg.num_agents - n_acting - len(spawned), respawn=True)
        self._refill_background()
        return spawned

    def _advance(self, steps: int) -> None:
        """Run SUMO steps, recording arrivals (success) and collisions (crash) of agents."""
        for _ in range(steps):
            departed, arrived, collisions = sim.step_and_collect()
            sim.subscribe(departed)
            # collisions first: SUMO also lists vehicles it removed after a crash as arrived
            for collider, victim, kind in collisions:
                for vid, other in ((collider, victim), (victim, collider)):
                    rec = self._recs.get(vid)
                    if rec is not None and rec.outcome is None:
                        rec.outcome = "crash"
                        rec.crash_with = other
                        rec.crash_kind = kind
                    self._background.discard(vid)
                    if self.cfg.delay_done:
                        self._stop_dying(vid)
            for vid in arrived:
                rec = self._recs.get(vid)
                if rec is not None and rec.outcome is None:
                    rec.outcome = "success"
                self._background.discard(vid)
        self._state = sim.read_state()

    def _settle(self, acting: list[str], spawned: list[str], cut: bool
                ) -> tuple[dict[str, float], dict[str, bool], dict[str, bool], list[str],
                           dict[str, dict]]:
        """Outcomes and rewards of the decision: (rewards, terminations, truncations, agents
        still driving, {agent: episodes.csv row} of the agents that ended)."""
        state = self._state
        rewards: dict[str, float] = {}
        # most agents drive on: only the ones that end are set True below
        terms: dict[str, bool] = dict.fromkeys(acting, False)
        truncs: dict[str, bool] = dict.fromkeys(acting, False)
        alive: list[str] = []
        ended: dict[str, dict] = {}
        # plain lists: indexing them per agent is much cheaper than numpy scalars
        speeds, odos = state.speed.tolist(), state.odometer.tolist()
        lane_pos, lane_len = state.lane_pos.tolist(), self._lane_length
        kin = self._kinematics()
        recs, index, lanes, cfg = self._recs, state.index, state.lane, self.cfg
        learning = cfg.driver == "learning"
        t, life = self._t, self._life
        for aid in acting:
            rec = recs[aid]
            row = index.get(aid)
            if rec.outcome is None and row is None:
                rec.outcome = "crash"  # removed by SUMO without a recorded reason
            if rec.outcome is None:
                self._update_kinematics(rec, row, kin)
                if learning and not rec.on_route:
                    lane = lanes[row]
                    if not lane.startswith(":") and \
                            lane_len.get(lane, 0.0) - lane_pos[row] <= _LANE_END_MARGIN:
                        rec.outcome = "off_route"
                r = rec.step_reward(speeds[row], odos[row], cfg)
            else:
                r = rec.step_reward(0.0, 0.0, cfg)
            rec.ret += r
            rewards[aid] = r
            if rec.outcome is None and not cut and t - rec.spawn_step < life:
                alive.append(aid)
                continue
            # it ends: a terminal outcome, else a timeout (life cap or the cut)
            if rec.outcome in _TERMINAL:
                terms[aid] = True
            else:
                truncs[aid] = True
                rec.outcome = "timeout"
            ended[aid] = self._finish(rec, row)
        for aid in spawned:
            rec = self._recs[aid]
            if rec.outcome is not None:  # crashed within the decision it departed in
                rewards[aid] = rec.ret = rec.step_reward(0.0, 0.0, self.cfg)
                terms[aid], truncs[aid] = True, False
                ended[aid] = self._finish(rec, state.index.get(aid))
                continue
            rewards[aid], terms[aid], truncs[aid] = 0.0, False, cut
            if cut:
                rec.outcome = "timeout"
                ended[aid] = self._finish(rec, state.index.get(aid))
            else:
                alive.append(aid)
        return rewards, terms, truncs, alive, ended

    def _observe(self, aids: list[str]
                 ) -> tuple[dict[str, np.ndarray], dict[str, dict], dict[str, np.ndarray]]:
        """Observations, obs-noise infos and central features of `aids`; agents gone from
        SUMO get their last ones."""
        st = self._state
        present = [a for a in aids if a in st.index]
        views: dict[str, np.ndarray] = {}
        noise: dict[str, dict] = {}
        if present:
            rows = np.array([st.index[a] for a in present])
            recs = [self._recs[a] for a in present]
            cfg = self.cfg
            nrows, nmask, dist = observe.nearest(st, rows, cfg.neighbour_radius,
                                                 cfg.num_neighbours)
            # each block is written into its columns (float32: the same rounding as one
            # cast of the whole float64 row)
            full = np.empty((len(rows), self._view_dim), np.float32)
            full[:, :self._lidar.start] = observe.ego_block(st, rows, self.geo, recs, cfg)
            full[:, self._lidar] = observe.lidar(st, rows, dist, cfg.lidar_beams,
                                                 cfg.lidar_range)
            full[:, self._nbrs] = observe.neighbour_block(
                st, rows, nrows, nmask, cfg.neighbour_radius, cfg.max_speed
            ).reshape(len(rows), -1)
            full[:, self._obs_dim - 1] = [r.mood.sa for r in recs]
            dead = self._dead() if self._dying else ()
            if self._nbr_sa is not None:
                ids = st.ids
                full[:, self._nbr_sa] = [[self._recs[ids[j]].mood.sa if ok and ids[j] in
                                          self._recs and ids[j] not in dead else 0.0
                                          for j, ok in zip(rr, mm, strict=True)]
                                         for rr, mm in zip(nrows, nmask, strict=True)]
            views = dict(zip(present, full, strict=True))
            if cfg.emotion in ("obs", "both"):
                for aid, rec in zip(present, recs, strict=True):
                    if rec.irrational:
                        o, noise[aid] = noisy_observation(
                            views[aid], rec.mood.emotion, self._rng, lidar=self._lidar,
                            neighbours=self._nbrs,
                            neighbour_width=len(observe.NEIGHBOUR_FEATURES),
                            std=cfg.obs_noise_std, drop_prob=cfg.obs_drop_prob,
                            neighbour_sa=self._nbr_sa)
                        views[aid] = o.astype(np.float32)
            for rec, view in zip(recs, views.values(), strict=True):
                rec.last_view = view
            # agent neighbours within the radius, for infos (CoPO, NePO): one nonzero for all
            is_agent = np.fromiter((v in self._recs and v not in dead for v in st.ids), bool,
                                   len(st.ids))
            pi, pj = np.nonzero((dist <= cfg.neighbour_radius) & is_agent)
            names = list(map(st.ids.__getitem__, pj.tolist()))
            cuts = np.searchsorted(pi, np.arange(len(present) + 1)).tolist()
            for rec, lo, hi in zip(recs, cuts, cuts[1:], strict=False):
                rec.neighbours = names[lo:hi]
        if len(views) < len(aids):
            for aid in aids:
                if aid not in views:  # gone from SUMO this step: its last view
                    last = self._recs[aid].last_view
                    views[aid] = last if last is not None else np.zeros(self._view_dim,
                                                                        np.float32)
        d = self._obs_dim
        obs = {aid: v[:d] for aid, v in views.items()} if self._nbr_sa is not None else views
        central: dict[str, np.ndarray] = {}
        if self.cfg.central == "nbr_sa":
            central = {aid: v[d:] for aid, v in views.items()}
        elif self.cfg.central == "nbr_mean":
            central = {aid: observe.neighbour_mean(obs, self._recs[aid].neighbours, d)
                       for aid in aids}
        return obs, noise, central

    def _infos(self, aids: list[str], noise: dict[str, dict], central: dict[str, np.ndarray],
               rewards: dict[str, float], ended: dict[str, dict],
               acted: Collection[str] = ()) -> dict[str, dict]:
        """``infos`` of `aids` (see the class docstring)."""
        infos = {}
        recs = self._recs
        for aid in aids:
            rec = recs[aid]
            info = rec.info(noise[aid] if aid in noise else {})
            # most agents have few or no neighbours: skip the list for those with none
            nb = [rewards[j] for j in rec.neighbours if j in acted] if rec.neighbours else None
            info["neighbour_reward"] = sum(nb) / len(nb) if nb else 0.0
            if central and aid in central:
                info["central"] = central[aid]
            if ended and aid in ended:
                info["record"] = ended[aid]
            infos[aid] = info
        return infos

    # ---- internals ----------------------------------------------------------------------
    def _new_agent(self, entry, exit_, lane, pos, speed, irrational=None) -> str:
        if self._next_id >= len(self.possible_agents):
            raise ValueError("agent-id pool used up (raise max_spawns)")
        aid = self.possible_agents[self._next_id]
        self._next_id += 1
        libsumo.vehicle.add(aid, self._routes[(entry, exit_)], typeID=sim.AGENT_TYPE,
                            departLane=str(lane), departPos=f"{pos:.2f}",
                            departSpeed=f"{speed:.2f}", arrivalPos="max")
        if self.cfg.driver == "learning":
            libsumo.vehicle.setSpeedMode(aid, 0)
            libsumo.vehicle.setLaneChangeMode(aid, 0)
            # the sublane model's lateral acceleration limit (1 m/s^2) would keep short
            # per-decision moves far below max_lat_speed: the action sets the lateral speed
            libsumo.vehicle.setParameter(aid, "laneChangeModel.lcAccelLat", "100")
        else:
            libsumo.vehicle.setSpeedMode(aid, sim.SUMO_SPEED_MODE)
            libsumo.vehicle.setLaneChangeMode(aid, sim.SUMO_LANE_CHANGE_MODE)
        if irrational is None:
            irrational = bool(self._rng.random() < self.cfg.irrational_fraction)
        self._recs[aid] = AgentRecord(
            aid, entry, exit_, self.geo.routes[(entry, exit_)],
            self.geo.route_length[(entry, exit_)], self.geo.destination_xy[exit_], self._t,
            irrational and self.cfg.emotion != "off", Mood.of(self.cfg, self.decision_dt))
        return aid

    def _free_slots(self, respawn: bool) -> list[int]:
        """Slots with no vehicle centre within `_FREE_RADIUS`, not taken this decision; for
        a respawn, only those `respawn_slots` allows."""
        centres = self._state.centre
        if len(centres):
            # x and y apart: the norm's sqrt(dx^2 + dy^2) without (slots, m, 2) temporaries
            dx = self._slot_xy[:, :1] - centres[:, 0]
            dy = self._slot_xy[:, 1:] - centres[:, 1]
            ok = np.sqrt(dx * dx + dy * dy).min(axis=1) >= _FREE_RADIUS
        else:
            ok = np.ones(len(self._slot_xy), dtype=bool)
        if respawn:
            ok &= self._respawn_ok
        return [i for i in np.flatnonzero(ok).tolist() if i not in self._taken]

    def _spawn(self, count: int, respawn: bool = False) -> list[str]:
        new: list[str] = []
        if count <= 0:
            return new
        free = self._free_slots(respawn)
        room = len(self.possible_agents) - self._next_id
        for i in self._rng.permutation(free)[:min(count, room)]:
            slot = self.geo.slots[int(i)]
            ex = slot.exits[int(self._rng.integers(len(slot.exits)))]
            new.append(self._new_agent(slot.entry, ex, slot.lane, slot.pos, 0.0))
            self._taken.add(int(i))
        return new

    def _refill_background(self) -> None:
        """Keep `background_vehicles` SUMO-driven cars on the road until the horizon.

        They use SUMO's own insertion at the start of a random entry (it waits for a safe
        gap), not the agents' spawn slots, so they never take a slot from an agent.
        """
        missing = self.cfg.background_vehicles - len(self._background)
        if missing <= 0 or self._t >= self.cfg.horizon:
            return
        movements = list(self._routes)
        for _ in range(missing):
            entry, ex = movements[int(self._rng.integers(len(movements)))]
            vid = f"bg{self._next_bg}"
            self._next_bg += 1
            libsumo.vehicle.add(vid, self._routes[(entry, ex)], typeID=sim.BACKGROUND_TYPE,
                                departLane="best", departPos="base", departSpeed="max",
                                arrivalPos="max")
            self._background.add(vid)

    def _confirm_departures(self, new: list[str]) -> list[str]:
        """Drop agents SUMO could not insert (blocked slot): their ids were never exposed."""
        ok = []
        kin = self._kinematics() if new else None
        for aid in new:
            row = self._state.index.get(aid)
            if row is None and self._recs[aid].outcome is None:
                sim.remove(aid)
                del self._recs[aid]
                continue
            rec = self._recs[aid]
            if row is not None:
                rec.odometer0 = rec.odometer = float(self._state.odometer[row])
                self._update_kinematics(rec, row, kin)
            ok.append(aid)
        return ok

    def _kinematics(self) -> tuple[list[float], list[float], list[str], list[int]]:
        """Centre x, y, lane and route index of every vehicle, as lists for per-agent
        reads."""
        st = self._state
        return st.centre[:, 0].tolist(), st.centre[:, 1].tolist(), st.lane, \
            st.route_index.tolist()

    def _update_kinematics(self, rec: AgentRecord, row: int,
                           kin: tuple[list[float], list[float], list[str], list[int]]
                           ) -> None:
        xs, ys, lanes, route_index = kin
        rec.xy = (xs[row], ys[row])
        rec.on_route = self.geo.leads_on(lanes[row], rec.route, route_index[row])

    def _finish(self, rec: AgentRecord, row: int | None) -> dict:
        """Take an ended agent out of SUMO if it is still there; returns its record."""
        if row is not None and rec.outcome in ("off_route", "timeout"):
            if self.cfg.delay_done:
                self._stop_dying(rec.aid)
            else:
                sim.remove(rec.aid)
        return rec.record(self._t)

    def _stop_dying(self, vid: str) -> None:
        """Stop a vehicle that ended (or was hit) where it is, for `delay_done` decisions."""
        if vid not in self._dying:
            sim.halt(vid)
            self._dying[vid] = self._t

    def _clear_dying(self) -> None:
        """Take out the stopped vehicles whose `delay_done` decisions have passed."""
        last = self._t - self.cfg.delay_done
        for vid in [v for v, ended in self._dying.items() if ended < last]:
            sim.remove(vid)
            del self._dying[vid]

    def _dead(self) -> set[str]:
        """Stopped vehicles that are obstacles, no longer agents: a crashed agent at once
        (as SUMO's removal makes it at delay_done 0), one that went off route or timed out
        from the decision after (at 0 it leaves after this decision's observations too)."""
        t, recs = self._t, self._recs
        return {v for v, ended in self._dying.items()
                if ended < t or (v in recs and recs[v].outcome == "crash")}

    def _remove_leftovers(self) -> None:
        for vid in [*self._background, *self._dying]:
            sim.remove(vid)
        self._background.clear()
        self._dying.clear()
