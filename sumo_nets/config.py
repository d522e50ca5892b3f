"""Options of the driving env, as one dataclass the CLI builds and run.json stores."""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields

EMOTION_MODES = ("off", "obs", "act", "both")
EMOTION_MODELS = ("stall", "peak-drop", "sa-level")
DRIVERS = ("learning", "sumo")
RESPAWN_SLOTS = ("entry", "any")
DEFAULT_RESPAWN_SLOTS = "entry"
LEGACY_RESPAWN_SLOTS = "any"
"""The rule of runs recorded before `DriveConfig.respawn_slots` existed."""
CENTRAL_FEATURES = ("none", "nbr_sa", "nbr_mean")
DEFAULT_LIFE_CAP = 1000
"""Per-agent step limit of MetaDrive's multi-agent envs (its horizon), in decisions."""
SHORTEST_TRIP_S = 14.0
"""Seconds of the shortest trips SUMO's own drivers make on the shipped scenarios (the
bottleneck's; 14-20 s over the three)."""


@dataclass
class DriveConfig:
    """Everything that defines a driving episode besides the scenario and the seed."""

    num_agents: int | None = None
    """Agents kept on the road until the horizon (None: the scenario's default)."""
    horizon: int = 1000
    """Decisions during which agents respawn (MetaDrive: 1000)."""
    end_factor: int = 5
    """The episode is cut at end_factor x horizon decisions (MetaDrive: 5)."""
    life_cap: int | None = None
    """Decisions an agent may drive before it times out (outcome "timeout", a truncation),
    as MetaDrive's per-agent step limit. None: MetaDrive's 1000 decisions (100 s), or
    (end_factor - 1) x horizon if the cut leaves less. With SUMO's own drivers the shortest
    trips take 14-20 s, the median 30-50 s and the longest up to 97 s (the roundabout's
    jams of 40 agents), so a cap much below 1000 cuts congested trips short. It may not
    exceed (end_factor - 1) x horizon: the cut (end_factor x horizon) must leave an agent
    spawned at the horizon its whole life."""
    decision_repeat: int = 5
    """SUMO steps per decision."""
    step_length: float = 0.02
    """SUMO step length (s); 5 x 0.02 s = one 0.1 s decision, as MetaDrive."""
    respawn: bool = True
    """Replace agents that leave, at free spawn slots (`respawn_slots`), until the
    horizon."""
    respawn_slots: str = DEFAULT_RESPAWN_SLOTS
    """Where respawns go. 'entry' (MetaDrive's spawn manager): only each lane's first slot,
    at the start of the entry, so that a new car at rest never appears in front of a moving
    one. 'any': every free slot, as the first agents of an episode are placed (the rule of
    runs recorded before this option: on the T-intersection a fifth to a half of their
    crashes were rear-ends, in 50-64 % of them one car had been on the road under 3 s)."""
    delay_done: int = 0
    """Decisions an agent that ended without success (crash, off route, timeout) stays on
    the road, stopped where it ended, before it is taken out; a vehicle it collides with
    stops and stays as long. MetaDrive's multi-agent envs keep such "dying" vehicles as static
    obstacles for 25 decisions (2.5 s), so that a crash blocks the road behind it. 0: taken
    out at once (the rule of runs recorded before this option)."""
    spawn_length: float | None = None
    """Spawn slots cover this many metres of each entry (None: the scenario's 40 m)."""
    max_spawns: int | None = None
    """Size of the agent-id pool (None: 20 x num_agents); no respawn once it is used up."""
    driver: str = "learning"
    """'learning': actions drive, safety checks off; 'sumo': SUMO's driver model drives."""
    background_vehicles: int = 0
    """SUMO-driven vehicles kept on the road besides the agents (mixed autonomy)."""
    emotion: str = "off"
    """Emotion-driven noise for irrational agents: off | obs | act | both."""
    irrational_fraction: float = 0.3
    """Probability that a spawned agent is irrational (its noise scales with its emotion)."""
    max_speed: float = 20.0
    """Speed cap and reward normaliser (m/s)."""
    max_accel: float = 3.0
    """Acceleration at action +1 (m/s^2)."""
    max_decel: float = 5.0
    """Deceleration at action -1 (m/s^2)."""
    max_lat_speed: float = 1.5
    """Lateral speed at action +-1 (m/s), through SUMO's sublane model."""
    lateral_resolution: float = 0.8
    """SUMO sublane width (m)."""
    lidar_beams: int = 72
    """Pseudo-lidar beams over 360 degrees."""
    lidar_range: float = 40.0
    """Pseudo-lidar range (m)."""
    num_neighbours: int = 4
    """K nearest vehicles in the observation."""
    neighbour_radius: float = 40.0
    """Neighbourhood radius (m) for observation and infos['neighbours'] (CoPO: 40 m)."""
    central: str = "none"
    """Critic-only features in ``infos[agent]["central"]`` (centralised training): none |
    nbr_sa (the K nearest vehicles' SA) | nbr_mean (the mean observation of the neighbour
    agents and their count); see `sumo_nets.env.DrivingEnv`."""
    success_reward: float = 10.0
    """Reward on reaching the destination (eq. 6.7)."""
    speed_coef: float = 0.1
    """alpha of eq. 6.7: weight of speed / max_speed while on route."""
    distance_coef: float = 1.0
    """beta of eq. 6.7: weight of metres progressed while on route."""
    crash_penalty: float = 10.0
    """Subtracted on a crash (MetaDrive: 10)."""
    off_route_penalty: float = 10.0
    """Subtracted when the agent can no longer follow its route (MetaDrive: 10)."""
    sa_gamma: float = 0.98
    """Discount of the self-awareness sum (eq. 6.3, speed term only), per decision."""
    emotion_model: str = "stall"
    """How emotion follows SA (`sumo_nets.emotion`): stall (a stall clock W that runs while
    SA is low and not improving, drains while it improves; e = min(1, 2^(W/T) - 1)) |
    peak-drop (e = min(1, exp(kappa * drop of SA from its held peak) - 1), for ablations) |
    sa-level (e = min(1, 2^(1 - SA / emotion_sa_calm) - 1): noise as an inverse function of SA
    itself, the thesis' wording in 6.3.4, for ablations; it also fires while a new agent's SA
    warms up)."""
    emotion_window: int = 10
    """Decisions over which SA must rise to count as improving (stall, peak-drop)."""
    emotion_gain: float = 3.0
    """peak-drop: kappa in e = min(1, exp(kappa * SA drop) - 1)."""
    emotion_stall_time: float = 6.0
    """stall: T (s); e reaches 0.5 after 0.585 T (3.5 s) and 1 after T seconds without
    progress (the clock is capped at T). Shorter T (4-5 s) made 10-14 % of SUMO's drivers
    that never waited 2 s angry in a few-second crawl at the bottleneck's neck."""
    emotion_sa_threshold: float = 0.08
    """stall: the clock runs only while SA is below this (SA 0.08: a running-average speed
    of 1.6 m/s at max_speed 20 m/s); steady driving above it holds the clock. At 0.3, agents
    that merely slowed from 7 to 2 m/s in traffic (SA still warming up) got angry; lower
    values delay anger after a stop (from SA 0.25, a 5 m/s cruise, SA falls below 0.08 in
    5.6 s, so e > 0.5 after about 9 s of waiting)."""
    emotion_sa_calm: float = 0.5
    """sa-level: the SA at and above which e = 0 (SA 0.5: a running-average speed of 10 m/s,
    36 km/h, at max_speed 20 m/s); e = 1 at SA 0 and 0.41 at half of it. From rest at a
    steady 15 m/s, SA passes 0.5 after about 5.4 s."""
    emotion_drain_rate: float = 2.0
    """stall: seconds of stall clock drained per second of improving SA."""
    emotion_min_gain: float = 0.005
    """stall: SA must rise by more than this over emotion_window decisions to count as
    improving (with sa_gamma 0.98 and 10 decisions: speed about 0.5 m/s above SA's
    running average)."""
    obs_noise_std: float = 0.2
    """Std of Gaussian observation noise at emotion 1."""
    obs_drop_prob: float = 0.5
    """Probability of dropping a lidar return or a neighbour at emotion 1."""
    act_noise_std: float = 0.5
    """Std of Gaussian action noise at emotion 1."""

    def validate(self) -> DriveConfig:
        for name in ("num_agents", "horizon", "end_factor", "life_cap", "decision_repeat",
                     "max_spawns", "background_vehicles", "lidar_beams", "num_neighbours",
                     "emotion_window", "delay_done"):
            value = getattr(self, name)
            if value is not None and (isinstance(value, bool) or not isinstance(value, int)):
                raise ValueError(f"{name} must be an integer, got {value!r}")
        if self.emotion not in EMOTION_MODES:
            raise ValueError(f"unknown emotion mode {self.emotion!r}; valid choices: "
                             f"{', '.join(EMOTION_MODES)}")
        if self.central not in CENTRAL_FEATURES:
            raise ValueError(f"unknown central features {self.central!r}; valid choices: "
                             f"{', '.join(CENTRAL_FEATURES)}")
        if self.driver not in DRIVERS:
            raise ValueError(f"unknown driver {self.driver!r}; valid choices: {', '.join(DRIVERS)}")
        if self.driver == "sumo" and self.emotion in ("act", "both"):
            raise ValueError(f"emotion {self.emotion!r} perturbs actions, which SUMO-driven "
                             f"vehicles do not take; use emotion 'obs' or a learning driver")
        for name in ("horizon", "decision_repeat", "end_factor", "lidar_beams", "emotion_window"):
            if int(getattr(self, name)) <= 0:
                raise ValueError(f"{name} must be a positive integer, got {getattr(self, name)}")
        for name in ("num_agents", "max_spawns", "life_cap"):
            if getattr(self, name) is not None and getattr(self, name) <= 0:
                raise ValueError(f"{name} must be a positive integer, got {getattr(self, name)}")
        for name in ("step_length", "max_speed", "max_accel", "max_decel", "max_lat_speed",
                     "lateral_resolution", "lidar_range", "neighbour_radius"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be positive, got {getattr(self, name)}")
        if self.end_factor < 2:
            raise ValueError(f"end_factor must be at least 2 (got {self.end_factor}): the cut "
                             f"at end_factor x horizon must leave an agent spawned at the "
                             f"horizon time to finish")
        if self.life_cap is not None and self.life_cap > self.late_spawn_room:
            raise ValueError(f"life_cap {self.life_cap} exceeds the {self.late_spawn_room} "
                             f"decisions the cut (end_factor x horizon = "
                             f"{self.end_factor * self.horizon}) leaves an agent spawned at the "
                             f"horizon {self.horizon}: raise end_factor or lower life_cap")
        if self.respawn_slots not in RESPAWN_SLOTS:
            raise ValueError(f"unknown respawn_slots {self.respawn_slots!r}; valid choices: "
                             f"{', '.join(RESPAWN_SLOTS)}")
        if self.spawn_length is not None and not self.spawn_length >= 8.0:
            raise ValueError(f"spawn_length must be at least one 8 m slot, got {self.spawn_length}")
        if self.background_vehicles < 0 or self.num_neighbours < 0 or self.delay_done < 0:
            raise ValueError("background_vehicles, num_neighbours and delay_done must be zero "
                             "or positive")
        if not 0.0 <= self.irrational_fraction <= 1.0:
            raise ValueError(f"irrational_fraction must lie in [0, 1], got "
                             f"{self.irrational_fraction}")
        if self.emotion_model not in EMOTION_MODELS:
            raise ValueError(f"unknown emotion model {self.emotion_model!r}; valid choices: "
                             f"{', '.join(EMOTION_MODELS)}")
        if not self.emotion_stall_time > 0 or not self.emotion_drain_rate >= 0:
            raise ValueError("emotion_stall_time must be positive and emotion_drain_rate "
                             "zero or positive")
        if not 0.0 < self.emotion_sa_calm <= 1.0:
            raise ValueError(f"emotion_sa_calm must lie in (0, 1], got {self.emotion_sa_calm}")
        if not 0.0 < self.emotion_sa_threshold <= 1.0 or not self.emotion_min_gain >= 0:
            raise ValueError("emotion_sa_threshold must lie in (0, 1] and emotion_min_gain "
                             "be zero or positive")
        if not 0.0 < self.sa_gamma < 1.0:
            raise ValueError(f"sa_gamma must lie in (0, 1), got {self.sa_gamma}")
        return self

    @property
    def late_spawn_room(self) -> int:
        """Decisions between the horizon (the last spawn) and the episode cut."""
        return (self.end_factor - 1) * self.horizon

    def short_life_warning(self) -> str | None:
        """A warning when an agent's life (`agent_life`) is shorter than the shortest trips
        SUMO's own drivers make (`SHORTEST_TRIP_S`): then few agents can finish, whatever
        the policy, and success measures the cap. None otherwise."""
        seconds = self.agent_life * self.decision_repeat * self.step_length
        if seconds >= SHORTEST_TRIP_S:
            return None
        return (f"agents live at most {self.agent_life} decisions ({seconds:g} s), less than "
                f"the {SHORTEST_TRIP_S:g} s of the shortest trips with SUMO's own drivers: few "
                f"can finish (raise --end-factor or --life-cap)")

    @property
    def agent_life(self) -> int:
        """The life cap in force: `life_cap`, by default `DEFAULT_LIFE_CAP` or
        `late_spawn_room` if less."""
        if self.life_cap is None:
            return min(DEFAULT_LIFE_CAP, self.late_spawn_room)
        return self.life_cap

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_options(cls, **options) -> DriveConfig:
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(options) - known)
        if unknown:
            raise ValueError(f"unknown env option(s) {', '.join(unknown)}; valid: "
                             f"{', '.join(sorted(known))}")
        try:
            return cls(**options).validate()
        except TypeError as exc:  # e.g. a string where a number belongs
            raise ValueError(f"bad env option value: {exc}") from None
