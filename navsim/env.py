"""`ObjectNavEnv`: object-goal navigation in the procedural rooms, as a Gymnasium env.

Observation: ``{"rgb": uint8 HxWx3, "target": category index}`` plus ``"features"``
when `cached` with an encoder: float32, the frozen encoder's (C, H, W) map (`features="map"`,
(128, 4, 4) by default; its shape is the observation space's) or that map pooled to 2 x 2
cells and flattened (`features="pooled"`, 512 values). Actions: MoveAhead,
RotateLeft, RotateRight, LookDown, LookUp, Stop. Reward +5 for a successful Stop, -0.01
for every other step. Stop always ends the episode; so does the step limit (50 in
training, 200 in evaluation), as a truncation.

Starts follow `NavConfig.start_rule` (`navsim.episodes`): ``uniform`` over the scene's
states with horizon 0° as SAVN draws them (some starts already succeed), or ``far`` from
every instance of the target (the earlier rule, for ablations).

`info["shortest_path"]` is L*: the fewest actions from the start state to a state where
Stop succeeds, *counting that final Stop* (the same way `steps` counts it), so an oracle
scores SPL = 1, and a start that already succeeds has L* = 1. `info["visible_objects"]`
lists the categories in view, from the observation's own segmentation mask; success uses
the resolution-independent rule of `navsim.visibility`.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from navsim import truth
from navsim.cache import FEATURE_VIEWS, CachedViews
from navsim.catalog import (
    CATEGORIES,
    CATEGORY_INDEX,
    ROOM_TYPES,
    SPLITS,
    TARGETS,
    CatalogError,
    check_index,
    check_split,
    parse_rooms,
)
from navsim.episodes import (
    DEFAULT_START_RULE,
    Episode,
    check_start_rule,
    fixed_episodes,
    sample_episode,
)
from navsim.grid import ACTIONS, STOP
from navsim.views import LiveViews

SUCCESS_REWARD = 5.0
STEP_PENALTY = -0.01


@dataclass
class NavConfig:
    """Options of the ObjectNav env."""

    split: str = "train"
    """Which scenes: train | val | test."""
    rooms: tuple[str, ...] = ROOM_TYPES
    """Room types episodes are drawn from."""
    setup: int = 1
    """1: success within 1.0 m; 2: within 1.5 m."""
    resolution: int = 128
    """Square RGB observation side (16..300 px)."""
    max_steps: int | None = None
    """Step limit; None -> 50 for train, 200 for val/test."""
    cached: bool = False
    """Read views and features from the offline cache."""
    cache_dir: str | None = None
    """Cache folder; None -> the default under the oih cache."""
    encoder: str | None = None
    """Cached: insist on this encoder file (None: the cache's own)."""
    features: str = "pooled"
    """Cached: the `features` observation, "map" (C, H, W) or "pooled" (the map averaged to
    2 x 2 cells, flattened: the 512-d input of the navigation model before the map)."""
    scenes: tuple[int, ...] | None = None
    """Restrict to these scene indices of the split."""
    targets: tuple[str, ...] | None = None
    """Restrict to these target categories."""
    start_rule: str = DEFAULT_START_RULE
    """Where episodes start: uniform (SAVN's: any state, horizon 0°) | far (farther than the
    success distance from every target instance)."""

    def __post_init__(self) -> None:
        check_split(self.split)
        check_start_rule(self.start_rule)
        self.rooms = parse_rooms(self.rooms)
        truth.setup_distance(self.setup)
        if not 16 <= int(self.resolution) <= 300:
            raise ValueError(f"resolution must be within 16..300, got {self.resolution}")
        if self.max_steps is None:
            self.max_steps = 50 if self.split == "train" else 200
        if self.features not in FEATURE_VIEWS:
            raise ValueError(f"unknown features {self.features!r}; valid choices: "
                             f"{', '.join(FEATURE_VIEWS)}")
        if int(self.max_steps) <= 0:
            raise ValueError(f"max steps must be a positive number, got {self.max_steps}")
        if self.scenes is not None:
            self.scenes = tuple(check_index(i) for i in self.scenes)
            bad = [i for i in self.scenes if i not in SPLITS[self.split]]
            if bad:
                r = SPLITS[self.split]
                raise CatalogError(
                    f"scene {bad[0]} is not in the {self.split} split ({r.start}..{r.stop - 1})"
                )
        if self.targets is not None:
            known = {t for r in self.rooms for t in TARGETS[r]}
            for t in self.targets:
                if t not in known:
                    raise CatalogError(
                        f"unknown target {t!r} for rooms {', '.join(self.rooms)}; "
                        f"valid choices: {', '.join(sorted(known))}"
                    )

    @property
    def distance(self) -> float:
        return truth.setup_distance(self.setup)

    @property
    def scene_indices(self) -> tuple[int, ...]:
        return self.scenes or tuple(SPLITS[self.split])

    def room_targets(self) -> dict[str, tuple[str, ...]]:
        out = {}
        for r in self.rooms:
            ts = tuple(t for t in TARGETS[r] if self.targets is None or t in self.targets)
            if ts:
                out[r] = ts
        return out

    def to_dict(self) -> dict:
        return asdict(self)


class ObjectNavEnv(gym.Env):
    """Object-goal navigation in PyBullet rooms (see the module docstring)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 4}

    def __init__(
        self, config: NavConfig | None = None, render_mode: str | None = None, **options
    ) -> None:
        self.config = config if config is not None else NavConfig(**options)
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"unknown render mode {render_mode!r}; valid: rgb_array")
        self.render_mode = render_mode
        cfg = self.config
        self._room_targets = cfg.room_targets()
        if not self._room_targets:
            raise CatalogError("no room type has any of the requested targets")
        self._rooms = tuple(self._room_targets)
        if cfg.cached:
            self.views = CachedViews(cfg.resolution, cfg.cache_dir, cfg.encoder, cfg.features)
            self.views.require([(r, i) for r in self._rooms for i in cfg.scene_indices],
                               cfg.split)
        else:
            self.views = LiveViews(cfg.resolution)
        res = cfg.resolution
        obs = {"target": spaces.Discrete(len(CATEGORIES))}
        if self.views.has_rgb:
            obs["rgb"] = spaces.Box(0, 255, (res, res, 3), np.uint8)
        if getattr(self.views, "has_features", False):
            obs["features"] = spaces.Box(-np.inf, np.inf, self.views.feature_shape, np.float32)
        self.observation_space = spaces.Dict(obs)
        self.action_space = spaces.Discrete(len(ACTIONS))
        self.eval_episodes: tuple[Episode, ...] = ()
        if cfg.split != "train":
            self.eval_episodes = tuple(
                e
                for r in self._rooms
                for e in fixed_episodes(cfg.split, r, cfg.distance, cfg.start_rule)
                if e.target in self._room_targets[r] and e.scene in cfg.scene_indices
            )
        self.episode: Episode | None = None
        self._state = 0
        self._steps = 0
        self._done = True

    # ---- episodes -------------------------------------------------------------------
    def _pick(self, options: dict | None) -> Episode:
        options = options or {}
        ep = options.get("episode")
        if isinstance(ep, Episode):
            return ep
        if ep is not None:
            if not self.eval_episodes:
                raise ValueError("options['episode'] as an index needs a val or test split")
            if not 0 <= int(ep) < len(self.eval_episodes):
                raise ValueError(
                    f"episode index {ep} out of range 0..{len(self.eval_episodes) - 1}"
                )
            return self.eval_episodes[int(ep)]
        if self.eval_episodes:
            return self.eval_episodes[int(self.np_random.integers(len(self.eval_episodes)))]
        return sample_episode(
            self.np_random,
            self._rooms,
            self.config.scene_indices,
            self._room_targets,
            self.config.distance,
            self.config.start_rule,
        )

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        info = self.begin(seed=seed, options=options)
        return self._observe(), info

    def begin(self, *, seed: int | None = None, options: dict | None = None) -> dict:
        """`reset` without building the observation: its info (a batched env reads the
        features of many envs with `raw_features` and casts them at once)."""
        super().reset(seed=seed)
        ep = self._pick(options)
        self.episode = ep
        self.views.load(ep.room_type, ep.scene)
        if self.config.cached:
            self._dist = self.views.distances(ep.target, self.config.setup)
        else:
            self._dist = truth.distances(ep.room_type, ep.scene, ep.target, self.config.distance)
        self._goal = self._dist == 0
        self._target = CATEGORY_INDEX[ep.target]
        self._state = ep.start_state
        self._steps = 0
        self._done = False
        self._shortest = int(self._dist[self._state]) + 1
        return self._info(False)

    # ---- stepping -------------------------------------------------------------------
    def step(self, action):
        reward, terminated, truncated, info = self.advance(action)
        return self._observe(), reward, terminated, truncated, info

    def advance(self, action) -> tuple[float, bool, bool, dict]:
        """`step` without building the observation: (reward, terminated, truncated,
        info)."""
        if self._done:
            raise RuntimeError("step() called on a finished episode; call reset() first")
        a = int(action)
        if not 0 <= a < len(ACTIONS):
            raise ValueError(f"action {action} out of range 0..{len(ACTIONS) - 1}")
        self._steps += 1
        success = False
        if a == STOP:
            success = bool(self._goal[self._state])
            terminated = True
        else:
            self._state = int(self.views.transitions[self._state, a])
            terminated = False
        reward = SUCCESS_REWARD if success else STEP_PENALTY
        truncated = not terminated and self._steps >= self.config.max_steps
        self._done = terminated or truncated
        return reward, terminated, truncated, self._info(success)

    @property
    def target_index(self) -> int:
        """The current target's category index (the observation's ``target``)."""
        return self._target

    def raw_features(self) -> np.ndarray:
        """The current state's ``features`` in the cache's own dtype (float16 for a map;
        the observation casts it to float32). Cached envs with encoder features only."""
        return self.views.raw_features(self._state)

    def _observe(self) -> dict:
        obs = self.views.observe(self._state)
        obs["target"] = self._target
        return obs

    def _info(self, success: bool) -> dict:
        ep = self.episode
        return {
            "shortest_path": self._shortest,
            "success": success,
            "steps": self._steps,
            "state": self._state,
            "position": self.views.pose(self._state),
            "visible_objects": self.views.visible(self._state),
            "target_visible": bool(self._goal[self._state]),
            "room_type": ep.room_type,
            "scene": ep.scene,
            "target": ep.target,
        }

    def oracle_action(self) -> int:
        """A shortest-path action from the current state (Stop when Stop succeeds)."""
        if self._goal[self._state]:
            return STOP
        nxt = self.views.transitions[self._state, :STOP]
        return int(np.argmin(np.where(self._dist[nxt] < 0, 1 << 30, self._dist[nxt])))

    def render(self):
        if self.render_mode == "rgb_array":
            return self.views.rgb(self._state)
        return None

    def close(self) -> None:
        self.views.close()
