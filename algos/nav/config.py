"""The configs of the navigation agents; run.json stores them.

- `A3CParams`: the A3C family's hyper-parameters (and SAVN's and ForeSI's);
- `NavTrainConfig` (with `parse_budget` and `config_from_dict`, which rebuilds it from a
  run.json): one `oih nav train` run;
- `NavEvalConfig`: one `oih nav eval` of a training run.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Any

from algos.nav.model import check_method, needs_prior
from algos.ppo import PRECISIONS
from navsim.catalog import parse_rooms
from navsim.env import DEFAULT_START_RULE, FEATURE_VIEWS, check_start_rule
from navsim.truth import nav_cache_dir

BUDGET_UNITS = ("episodes", "frames", "minutes")
ALGORITHMS = ("a2c", "ppo")
DEVICES = ("cpu", "cuda")


@dataclass
class A3CParams:
    """Hyper-parameters of the A3C family (SAVN's defaults, thesis 4.3.1 / 5.3.1)."""

    gamma: float = 0.99
    """Discount factor."""
    tau: float = 1.0
    """GAE parameter."""
    entropy: float = 0.01
    """Entropy bonus coefficient."""
    value_coef: float = 0.5
    """Value loss coefficient."""
    savn_interval: int = 6
    """Steps between SAVN's inner adaptations."""
    savn_steps: int = 4
    """Inner adaptations per episode at most."""
    savn_lr: float = 1e-4
    """Inner SGD learning rate."""
    sigma2_max: float = 0.9
    """ForeSI: noise variance when nothing succeeds (eq. 5.7)."""
    buffer_size: int = 32
    """ForeSI: sub-goal tuples per generator training (M_max of Algorithm 1)."""
    generator_epochs: int = 5
    """ForeSI: passes over a full buffer, one optimiser step per tuple (Algorithm 1)."""
    generator_lr: float = 1e-3
    """ForeSI: learning rate β of f_w's own Adam."""
    subgoal_interval: int = 5
    """foresi-int (table 5.3's Ours-INT) only: a new sub-goal is imagined every this many
    steps of an episode, from the state of that step (the thesis gives no interval; 5 is
    shorter than the median episode of a 300,000-frame run, so most episodes see two or
    more)."""
    dropout: float = 0.0
    """Dropout on the visual embedding while training (the SAVN reference's backbone uses
    0.25 for A3C and SAVN alike; 0 keeps the thesis text's backbone)."""


def parse_budget(text: str) -> tuple[float, str]:
    """'2000episodes', '1e6 frames', '30minutes', '5k frames' -> (value, unit)."""
    m = re.fullmatch(r"\s*([0-9]*\.?[0-9]+(?:e[0-9]+)?)\s*(k\s+|m\s+|k(?=[a-z]))?([a-z]+)\s*",
                     str(text).lower())
    unit = m and next((u for u in BUDGET_UNITS if u.startswith(m.group(3))), None)
    if not m or not unit or len(m.group(3)) < 3:
        raise ValueError(f"budget {text!r} is not N followed by one of {', '.join(BUDGET_UNITS)}"
                         " (e.g. 2000episodes, 1e6frames, 30minutes)")
    value = float(m.group(1)) * {"": 1, "k": 1e3, "m": 1e6}[(m.group(2) or "").strip()]
    if value <= 0:
        raise ValueError(f"budget must be positive, got {text!r}")
    return value, unit


@dataclass
class NavTrainConfig:
    """A navigation training run; run.json stores it."""

    method: str = "a3c"
    """One of `METHODS`: random | a3c | a3c-graph | gve | savn | savn-gve | foresi |
    savn-foresi | foresi-att | foresi-rnd | foresi-int (ForeSI's ablations, thesis table
    5.3)."""
    seed: int = 0
    """Seeds the model init, the episode draws and the action sampling."""
    budget: str = "2000episodes"
    """How long to train: N followed by episodes, frames or minutes (`parse_budget`)."""
    workers: int = 2
    """Learner processes, each with `envs` envs (0 or 1: one, in this process). Their
    gradients are averaged into one synchronous update, so any count is deterministic
    for a seed."""
    envs: int = 32
    """Envs per learner process, stepped together (one batched forward per step)."""
    rollout: int = 20
    """Steps per env between updates (at most 50, SAVN's: an update at least every
    episode or 50 steps of each env)."""
    algorithm: str = "a2c"
    """a2c: synchronous A2C with the A3C loss (one update per rollout); ppo: PPO's clipped
    surrogate, `ppo_epochs` × `ppo_minibatches` updates per rollout (not for SAVN)."""
    ppo_epochs: int = 4
    """PPO: passes over each rollout."""
    ppo_minibatches: int = 4
    """PPO: minibatches (of whole env sequences) per pass."""
    ppo_clip: float = 0.2
    """PPO: clip range of the probability ratio."""
    device: str = "cpu"
    """Where the learner runs: cpu | cuda (one learner process)."""
    threads: int = 1
    """Torch CPU threads per learner process."""
    precision: str = "fp32"
    """fp32, or bf16: the rollout's forward (and so its backward) under bfloat16 autocast,
    float32 weights, optimiser and loss terms (the chained LSTM steps multiply in
    bfloat16 and keep their cell state in float32). bfloat16 products ran 4x fp32's on
    the AVX-512 BF16 VM of the benches; CPUs without bfloat16 units run them slower.
    Evaluation is always float32."""
    rooms: tuple[str, ...] = ("kitchen", "living_room", "bedroom", "bathroom")
    """Room types to train on."""
    setup: int = 1
    """Success within 1.0 m (1) or 1.5 m (2)."""
    scenes: tuple[int, ...] | None = None
    """Training scenes (None: all 20 of the split)."""
    targets: tuple[str, ...] | None = None
    """Restrict to these target categories."""
    start_rule: str = DEFAULT_START_RULE
    """Where training and validation episodes start: uniform (SAVN's) | far
    (`navsim.episodes`)."""
    features: str = "map"
    """What the model reads of the cache: map, the encoder's (C, H, W) feature map (through
    a 1x1 convolution, `NavNet`), or pooled, the map averaged to 2 x 2 cells (512 values,
    the flat input of the runs before the map)."""
    resolution: int = 128
    """The cache's view size (picks the default cache folder)."""
    cache_dir: str | None = None
    """Offline cache (None: the default under the oih cache)."""
    prior: str | None = None
    """Prior graph (None: the default under the oih cache)."""
    lr: float = 1e-4
    """Learning rate of the shared Adam (amsgrad)."""
    grad_clip: float = 100.0
    """Gradient norm clip per update."""
    hp: A3CParams = field(default_factory=A3CParams)
    """γ, τ, loss weights and SAVN's and ForeSI's settings."""
    val_every: int = 500
    """Validate every N training episodes (0: never)."""
    val_episodes: int = 20
    """Val episodes per room type (the first of the fixed lists)."""
    val_scenes: tuple[int, ...] | None = None
    """Val scenes (None: all 5)."""
    log_every: int = 50
    """Progress row every N episodes."""
    checkpoint_every: int = 500
    """Write checkpoints/latest.pt every N episodes."""

    def __post_init__(self) -> None:
        check_method(self.method)
        check_start_rule(self.start_rule)
        if self.features not in FEATURE_VIEWS:
            raise ValueError(f"unknown features {self.features!r}; valid choices: "
                             f"{', '.join(FEATURE_VIEWS)}")
        parse_budget(self.budget)
        self.rooms = parse_rooms(self.rooms)
        for name in ("workers", "val_every", "val_episodes", "log_every", "checkpoint_every"):
            if int(getattr(self, name)) < 0:
                raise ValueError(f"{name.replace('_', ' ')} must not be negative")
        for name in ("envs", "rollout", "ppo_epochs", "ppo_minibatches", "threads"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"{name.replace('_', ' ')} must be positive, got "
                                 f"{getattr(self, name)}")
        if self.rollout > 50:
            raise ValueError(f"rollout must be at most 50 steps (an update at least every 50 "
                             f"steps of each env), got {self.rollout}")
        if self.algorithm == "ppo" and self.ppo_minibatches > self.envs:
            # a minibatch is a set of envs: learner processes count on exactly this many
            raise ValueError(f"ppo minibatches ({self.ppo_minibatches}) cannot exceed the "
                             f"envs ({self.envs}): each minibatch holds at least one env")
        if self.algorithm not in ALGORITHMS:
            raise ValueError(f"unknown algorithm {self.algorithm!r}; valid choices: "
                             f"{', '.join(ALGORITHMS)}")
        if self.algorithm == "ppo" and "savn" in self.method:
            raise ValueError("PPO replays minibatches of the rollout, SAVN's second-order inner "
                             "steps are not replayed: train savn methods with --algorithm a2c")
        if self.precision not in PRECISIONS:
            raise ValueError(f"unknown precision {self.precision!r}; valid choices: "
                             f"{', '.join(PRECISIONS)}")
        if self.device not in DEVICES:
            raise ValueError(f"unknown device {self.device!r}; valid choices: "
                             f"{', '.join(DEVICES)}")
        if self.device == "cuda" and self.workers > 1:
            raise ValueError("--device cuda trains in one learner process: use --workers 1 "
                             "(and more --envs)")
        if self.log_every == 0 or self.checkpoint_every == 0:
            raise ValueError("log every and checkpoint every must be positive")
        if not self.lr > 0:
            raise ValueError(f"learning rate must be positive, got {self.lr}")
        if isinstance(self.hp, dict):
            self.hp = A3CParams(**self.hp)
        if not 0 <= self.hp.dropout < 1:
            raise ValueError(f"dropout must be within [0, 1), got {self.hp.dropout}")
        if not self.hp.sigma2_max >= 0:
            raise ValueError(f"sigma2 max must not be negative, got {self.hp.sigma2_max}")
        if not self.hp.subgoal_interval >= 1:
            raise ValueError(f"sub-goal interval must be at least 1, got "
                             f"{self.hp.subgoal_interval}")

    def env_options(self, split: str = "train") -> dict[str, Any]:
        scenes = self.scenes if split == "train" else self.val_scenes
        return {"split": split, "rooms": tuple(self.rooms), "setup": self.setup, "cached": True,
                "cache_dir": self.cache_dir, "scenes": scenes, "targets": self.targets,
                "resolution": self.resolution, "start_rule": self.start_rule,
                "features": self.features}

    def prior_path(self) -> str | None:
        if not needs_prior(self.method):
            return None
        return self.prior or str(nav_cache_dir() / "prior.npz")


# What a run.json written before the start rule was recorded had: every start was far.
LEGACY_START_RULE = "far"
# ... and before the model could read the map: the 512-d vector (`features="pooled"`).
LEGACY_FEATURES = "pooled"


def config_from_dict(d: dict[str, Any]) -> NavTrainConfig:
    """The config of a run.json (unknown keys ignored, lists back to tuples; a run recorded
    before the start rule existed ran the far rule, one before the feature choice read the
    512-d vector)."""
    known = NavTrainConfig.__dataclass_fields__
    d = {"start_rule": LEGACY_START_RULE, "features": LEGACY_FEATURES,
         **{k: v for k, v in d.items() if k in known}}
    for k in ("rooms", "scenes", "val_scenes", "targets"):
        if d.get(k) is not None:
            d[k] = tuple(d[k])
    return NavTrainConfig(**d)


@dataclass
class NavEvalConfig:
    """An evaluation of a nav training run."""

    split: str = "test"
    """Which fixed list: val | test."""
    episodes: int = 250
    """Episodes per room type (the first N of each fixed list)."""
    checkpoint: str = "best"
    """Which checkpoint: best (by val SR; latest if the run has none) | latest."""
    seed: int | None = None
    """Seed of the action sampling (None: the training run's seed)."""
    greedy: bool = False
    """Act with the most probable action instead of sampling."""
    scenes: tuple[int, ...] | None = None
    """Scenes of the split (None: all five)."""
    start_rule: str | None = None
    """Which fixed list: uniform | far (None: the training run's rule)."""

    def __post_init__(self) -> None:
        if self.start_rule is not None:
            check_start_rule(self.start_rule)
