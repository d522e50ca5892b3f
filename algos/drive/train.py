"""Training on the driving world: IPPO, CoPO, NePO and IPPO with reward shaping.

All agents share one actor-critic (CoPO's IPPO). W rollout processes each run an env
and send fragments of ``batch_size / W`` agent-steps; the learner builds one PPO batch
(GAE per critic, bootstrapping truncated segments from V(final observation)), runs the
method's update and writes progress.csv, TensorBoard scalars, episodes.csv (training
episodes) and atomic checkpoints into the run directory.

Methods:

- ``ippo``: PPO with shared parameters; ``central_critic`` adds the neighbourhood's mean
  observation to the critic input (thesis 6.5).
- ``ippo-shaped``: the name of IPPO with the ``shaped`` reward setting (distance_coef
  β = 10, the reward-shaping ablation); its records keep the name.
- ``copo``: critics for the ego, neighbourhood (mean neighbours' reward, 40 m) and global
  (mean reward, γ = 1) returns; φ per agent per episode from the learned LCF
  distribution, observed by the actor as (φ+1)/2; surrogate on
  cos(φπ/2)·A_ego + sin(φπ/2)·A_nei; LCF meta-update.
- ``nepo``: IPPO plus the cross-empowerment term of ``algos.nepo``; neighbours' SA comes
  from the training env's ``central`` infos, read by the critic (centralised) only.

The reward is a setting of the run (``reward``, `REWARDS`), not of the method.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from algos.checkpoint import load_checkpoint, rng_states, save_checkpoint, set_rng_states
from algos.copo import (
    LCF_GRADIENTS,
    LCFDistribution,
    lcf_cross_fit_dots,
    lcf_grad_dots,
    lcf_meta_update,
    lcf_reference_update,
)
from algos.drive.batch import TrainBatch, build_batch
from algos.drive.pool import WorkerPool, numpy_params
from algos.drive.workers import Fragment, PolicySpec, build_policy
from algos.nepo import MARGINALS, CrossEmpowerment, NePOConfig
from algos.ppo import (
    GRAD_CLIPS,
    PRECISIONS,
    PPOConfig,
    adam,
    adapt_kl_coef,
    normalize,
    ppo_update,
)
from reports.records import RunDir, RunDirError
from sumo_nets.config import DEFAULT_RESPAWN_SLOTS, LEGACY_RESPAWN_SLOTS

SHAPED_DISTANCE_COEF = 10.0
REWARDS: dict[str, dict[str, float]] = {
    "default": {},
    "shaped": {"distance_coef": SHAPED_DISTANCE_COEF},
}
"""Reward settings: env options laid over the run's (default: eq. 6.7 as configured)."""
METHOD_ALIASES: dict[str, tuple[str, str]] = {"ippo-shaped": ("ippo", "shaped")}
"""Method names that stand for (algorithm, reward setting); records keep the name, so
reports group them apart."""
METHODS = ("ippo", "copo", "nepo", *METHOD_ALIASES)
PROGRESS_COLUMNS = ("update", "steps", "env_steps", "wall_s", "fps", "episodes",
                    "episode_return", "agent_return", "success_rate", "crash_rate", "safety",
                    "cv", "policy_loss", "value_loss", "entropy", "approx_kl", "clip_fraction",
                    "extra_loss", "mi", "mine_bound", "lcf_mean", "lcf_std", "rollout_s",
                    "learn_s", "actor_grad_norm", "critic_grad_norm")


@dataclass
class TrainConfig:
    """A driving training run; run.json stores it."""

    scenario: str = "bottleneck"
    """Scenario name."""
    method: str = "ippo"
    """ippo | copo | nepo | ippo-shaped (ippo with the shaped reward)."""
    reward: str | None = None
    """Reward setting (`REWARDS`): default | shaped; None: the method's (ippo-shaped:
    shaped, the others: default)."""
    seed: int = 0
    """Seed of the run: policy init, minibatches, env episodes, action noise."""
    steps: int = 200_000
    """Training budget in agent-steps (one agent taking one decision)."""
    workers: int = 2
    """Rollout processes (0: one collector in the learner's process)."""
    batch_size: int = 2048
    """Agent-steps per PPO update, split evenly over the workers."""
    num_agents: int | None = None
    """Agents on the road (None: the scenario's default)."""
    horizon: int = 1000
    """Decisions during which agents respawn."""
    end_factor: int = 5
    """The env episode is cut at end_factor x horizon decisions."""
    respawn_slots: str = DEFAULT_RESPAWN_SLOTS
    """Where agents respawn (``DriveConfig.respawn_slots``): entry | any. Runs recorded
    before this option respawned at any free slot and resume and evaluate so."""
    delay_done: int = 0
    """Decisions an agent that ended without success stays stopped on the road before it
    is taken out (``DriveConfig.delay_done``; MetaDrive: 25). 0: at once, as every run
    recorded before this option."""
    emotion: str = "off"
    """Emotion noise of irrational agents during training: off | obs | act | both."""
    hidden: tuple[int, ...] = (256, 256)
    """Hidden widths of the actor and critic MLPs."""
    init_log_std: float = 0.0
    """Initial log std of the pre-squash Gaussian."""
    central_critic: bool = False
    """IPPO/IPPO-shaped: add the neighbourhood's mean observation to the critic input."""
    checkpoint_every: int = 10
    """Write checkpoints/latest.pt every this many updates (and at the end)."""
    snapshot_every: int = 100
    """Write checkpoints/snapshots/update-N.pt (what evaluation reads: the policy, the
    LCF, the counters) every this many updates; ``oih drive eval --checkpoint best``
    picks among them and latest.pt by a validation run. 0: none."""
    overlap: bool = False
    """Workers collect the next fragment (with the parameters before this update) while the
    learner updates: one update of policy lag, PPO's ratio is taken against the policy that
    acted. Off: strictly synchronous."""
    lcf_lr: float = 1e-4
    """CoPO: Adam learning rate of the LCF distribution (the CoPO reference
    implementation's ``lcf_lr``, 1e-4)."""
    lcf_iterations: int = 5
    """CoPO: passes of the LCF meta-update over the whole batch per update (the
    reference's ``lcf_num_iters``, 5), one Adam step per minibatch of
    ``lcf_minibatch_size``: 5 x ceil(batch_size / 512) steps with the defaults."""
    lcf_minibatch_size: int | None = None
    """CoPO: rows per LCF meta-update minibatch; None: PPO's minibatch size (the
    reference's ``lcf_sgd_minibatch_size``, None, falls back to ``sgd_minibatch_size``)."""
    lcf_gradient: str = "cross-fit"
    """CoPO: the form of the LCF meta-gradient (``algos.copo.LCF_GRADIENTS``). cross-fit:
    the per-row first-order meta-gradient c_i·∂A_φ,i/∂φ with g taken on the other half of
    the agents (``lcf_cross_fit_dots``) | per-sample: the same with g on all rows, whose
    own terms drive φ up wherever the global and neighbours' advantages agree (the LCF
    mean reached 0.74 after 3M agent-steps on the T-intersection; the reference's
    published checkpoints end at 0.32-0.50 after 20-40M) | reference: the CoPO reference
    implementation's product of two minibatch-mean gradients (``lcf_reference_update``),
    which on batches built to favour or to oppose the neighbours moves φ the same way,
    by noise."""
    lcf_init_std: float = 0.1
    """CoPO: initial σ of the LCF distribution (the reference's ``initial_lcf_std``)."""
    ppo: PPOConfig = field(default_factory=PPOConfig)
    """PPO hyper-parameters."""
    nepo: NePOConfig = field(default_factory=NePOConfig)
    """NePO's cross-empowerment settings."""
    env: dict[str, Any] = field(default_factory=dict)
    """Extra env options (sumo_nets.config.DriveConfig fields)."""

    def __post_init__(self) -> None:
        if self.reward is None:
            self.reward = METHOD_ALIASES.get(self.method, (self.method, "default"))[1]

    @property
    def algorithm(self) -> str:
        """The learning algorithm: the method, or what its alias stands for."""
        return METHOD_ALIASES.get(self.method, (self.method,))[0]


def central_features(cfg: TrainConfig) -> str:
    """The env's critic-only features the method's critic reads (``DriveConfig.central``)."""
    if cfg.algorithm == "nepo":
        return "nbr_sa"
    return "nbr_mean" if cfg.central_critic else "none"


def env_options_for(cfg: TrainConfig) -> dict[str, Any]:
    """Resolved, validated env options of the training env."""
    from sumo_nets.config import DriveConfig

    opts: dict[str, Any] = {"horizon": cfg.horizon, "end_factor": cfg.end_factor,
                            "respawn_slots": cfg.respawn_slots, "emotion": cfg.emotion,
                            "delay_done": cfg.delay_done, **cfg.env}
    if cfg.num_agents is not None:
        opts["num_agents"] = cfg.num_agents
    opts.update(REWARDS[cfg.reward])
    opts["central"] = central_features(cfg)
    DriveConfig.from_options(**opts)
    return opts


def policy_spec(cfg: TrainConfig, env_options: dict[str, Any]) -> PolicySpec:
    """The shared actor-critic of `cfg`; its critic reads the env's ``central`` features."""
    from sumo_nets.config import DriveConfig
    from sumo_nets.observe import central_size, obs_size

    dc = DriveConfig.from_options(**env_options)
    copo = cfg.algorithm == "copo"
    # CoPO's actor (and critics) also observe the agent's LCF as one more input, (φ+1)/2
    obs_dim = obs_size(dc.lidar_beams, dc.num_neighbours) + (1 if copo else 0)
    heads = ("ego", "neighbour", "global") if copo else ("ego",)
    central_dim = central_size(dc.central, dc.lidar_beams, dc.num_neighbours)
    return PolicySpec(obs_dim, 2, tuple(cfg.hidden), heads, dc.central, central_dim,
                      cfg.init_log_std, lcf_obs=copo)


FIELD_OPTIONS = {"horizon": "horizon", "end_factor": "end_factor",
                 "respawn_slots": "respawn_slots", "emotion": "emotion",
                 "delay_done": "delay_done",
                 "num_agents": "num_agents", "central": "method and central_critic"}
"""Env options a TrainConfig field decides: an ``env`` entry for one would leave run.json
with two values for it, only one of them in force."""


def validate(cfg: TrainConfig) -> None:
    from sumo_nets import SCENARIOS

    if cfg.method not in METHODS:
        raise ValueError(f"unknown method {cfg.method!r}; valid choices: {', '.join(METHODS)}")
    if cfg.reward not in REWARDS:
        raise ValueError(f"unknown reward setting {cfg.reward!r}; valid choices: "
                         f"{', '.join(REWARDS)}")
    if cfg.method in METHOD_ALIASES and cfg.reward != METHOD_ALIASES[cfg.method][1]:
        algorithm, reward = METHOD_ALIASES[cfg.method]
        raise ValueError(f"{cfg.method} is {algorithm} with the {reward} reward; use method "
                         f"{algorithm} for reward {cfg.reward!r}")
    if cfg.scenario not in SCENARIOS:
        raise ValueError(f"unknown scenario {cfg.scenario!r}; valid choices: "
                         f"{', '.join(SCENARIOS)}")
    for name in ("steps", "batch_size", "checkpoint_every", "lcf_iterations"):
        if getattr(cfg, name) <= 0:
            raise ValueError(f"{name} must be a positive number, got {getattr(cfg, name)}")
    if cfg.snapshot_every < 0:
        raise ValueError(f"snapshot_every must be zero or positive, got {cfg.snapshot_every}")
    if cfg.workers < 0:
        raise ValueError(f"workers must be zero or positive, got {cfg.workers}")
    if cfg.algorithm == "nepo" and cfg.nepo.mi_horizon < 1:
        raise ValueError(f"nepo.mi_horizon must be at least 1, got {cfg.nepo.mi_horizon}")
    if cfg.nepo.marginal not in MARGINALS:
        raise ValueError(f"unknown MI marginal {cfg.nepo.marginal!r}; valid choices: "
                         f"{', '.join(MARGINALS)}")
    if cfg.lcf_minibatch_size is not None and cfg.lcf_minibatch_size <= 0:
        raise ValueError(f"lcf_minibatch_size must be a positive number or None, got "
                         f"{cfg.lcf_minibatch_size}")
    if cfg.central_critic and cfg.algorithm != "ippo":
        raise ValueError("--central-critic applies to ippo and ippo-shaped only")
    if cfg.lcf_gradient not in LCF_GRADIENTS:
        raise ValueError(f"unknown LCF gradient {cfg.lcf_gradient!r}; valid choices: "
                         f"{', '.join(LCF_GRADIENTS)}")
    if cfg.ppo.precision not in PRECISIONS:
        raise ValueError(f"unknown precision {cfg.ppo.precision!r}; valid choices: "
                         f"{', '.join(PRECISIONS)}")
    if cfg.ppo.grad_clip not in GRAD_CLIPS:
        raise ValueError(f"unknown grad clip {cfg.ppo.grad_clip!r}; valid choices: "
                         f"{', '.join(GRAD_CLIPS)}")
    for key in cfg.env:
        if key in FIELD_OPTIONS:
            raise ValueError(f"env option {key!r} is set by TrainConfig's "
                             f"{FIELD_OPTIONS[key]}; set it there")
        if key in REWARDS[cfg.reward]:
            raise ValueError(f"env option {key!r} is set by the reward setting "
                             f"{cfg.reward!r}; choose another reward or method")


def _episode_stats(episodes: list[list[dict]]) -> dict[str, float]:
    if not episodes:
        return {k: float("nan") for k in ("episode_return", "success_rate", "crash_rate",
                                          "safety", "cv")}
    ret, succ, crash, safety, cv = [], [], [], [], []
    for rows in episodes:
        r = np.array([row["return"] for row in rows], dtype=float)
        out = [row["outcome"] for row in rows]
        n = max(len(rows), 1)
        ret.append(r.sum())
        succ.append(out.count("success") / n)
        crash.append(out.count("crash") / n)
        safety.append((out.count("crash") + out.count("off_route")) / n)
        if len(r) > 1 and r.mean() != 0:
            cv.append(r.std(ddof=1) / r.mean())
    return {"episode_return": float(np.mean(ret)), "success_rate": float(np.mean(succ)),
            "crash_rate": float(np.mean(crash)), "safety": float(np.mean(safety)),
            "cv": float(np.mean(cv)) if cv else float("nan")}


class Trainer:
    """Learner state (model, optimisers, counters) and one update at a time."""

    def __init__(self, cfg: TrainConfig) -> None:
        validate(cfg)
        self.cfg = cfg
        self.env_options = env_options_for(cfg)
        self.spec = policy_spec(cfg, self.env_options)
        torch.manual_seed(cfg.seed)
        self.gen = torch.Generator().manual_seed(cfg.seed)
        self.policy = build_policy(self.spec)
        self.optimizer = adam(self.policy.parameters(), lr=cfg.ppo.lr, eps=1e-5)
        self.lcf = LCFDistribution(0.0, cfg.lcf_init_std) if cfg.algorithm == "copo" else None
        self.lcf_opt = (torch.optim.Adam(self.lcf.parameters(), lr=cfg.lcf_lr)
                        if self.lcf is not None else None)
        self.ce = (CrossEmpowerment(self.spec.obs_dim, self.spec.act_dim, cfg.nepo, self.gen)
                   if cfg.algorithm == "nepo" else None)
        self.counters: dict[str, Any] = {"update": 0, "steps": 0, "env_steps": 0,
                                         "episodes": 0, "wall_s": 0.0,
                                         "worker_episodes": [0] * max(cfg.workers, 1),
                                         "kl_coef": cfg.ppo.kl_coef}

    # ---- checkpoints --------------------------------------------------------------
    def state(self) -> dict[str, Any]:
        return {"model": self.policy.state_dict(), "optimizer": self.optimizer.state_dict(),
                "lcf": None if self.lcf is None else self.lcf.state_dict(),
                "lcf_optimizer": None if self.lcf_opt is None else self.lcf_opt.state_dict(),
                "nepo": None if self.ce is None else self.ce.state_dict(),
                "counters": dict(self.counters),
                "rng": rng_states(self.gen), "config": asdict(self.cfg),
                "spec": asdict(self.spec), "env_options": self.env_options}

    def load(self, payload: dict[str, Any]) -> None:
        self.policy.load_state_dict(payload["model"])
        self.optimizer.load_state_dict(payload["optimizer"])
        if self.lcf is not None:
            self.lcf.load_state_dict(payload["lcf"])
            self.lcf_opt.load_state_dict(payload["lcf_optimizer"])
        if self.ce is not None:
            self.ce.load_state_dict(payload["nepo"])
        self.counters.update(payload["counters"])
        set_rng_states(payload["rng"], self.gen)

    def lcf_params(self) -> tuple[float, float]:
        if self.lcf is None:
            return (0.0, 0.0)
        return self.lcf.params()

    # ---- one update ----------------------------------------------------------------
    def learn(self, frags: list[Fragment]) -> dict[str, float]:
        cfg = self.cfg
        batch: TrainBatch = build_batch(frags, self.spec.value_heads, cfg.algorithm,
                                        cfg.ppo.gamma, cfg.ppo.gae_lambda)
        stats: dict[str, float] = {"mi": float("nan"), "mine_bound": float("nan"),
                                   "extra_loss": float("nan")}
        extra = None
        if self.ce is not None:
            self.ce.add([f.pairs for f in frags])
            stats.update(self.ce.train())
            extra = self.ce.extra_loss(self.policy)
        old = ({k: v.detach().clone() for k, v in self.policy.named_parameters()}
               if self.lcf is not None else None)
        stats.update(ppo_update(self.policy, self.optimizer, batch.ppo, cfg.ppo, self.gen,
                                extra, kl_coef=self.counters["kl_coef"]))
        if cfg.ppo.kl_coef > 0:
            stats["kl_coef"] = self.counters["kl_coef"]  # the β this update used
            self.counters["kl_coef"] = adapt_kl_coef(self.counters["kl_coef"],
                                                     stats["approx_kl"], cfg.ppo.kl_target)
        if self.lcf is not None:
            self._meta_update(batch, old)
        mu, sigma = self.lcf_params()
        stats["lcf_mean"], stats["lcf_std"] = (mu, sigma) if self.lcf else (math.nan, math.nan)
        return stats

    def _meta_update(self, batch: TrainBatch, old: dict[str, torch.Tensor]) -> None:
        """The LCF meta-gradient over the whole batch, as the CoPO reference implementation
        (``copo_code/copo/torch_copo/algo_copo.py``): ``lcf_iterations`` passes in
        minibatches, by default of PPO's minibatch size, in the form ``lcf_gradient``
        names. Per-sample: the per-row dots c_i do not depend on φ, so they are computed
        once, then sliced per minibatch."""
        p = batch.ppo
        size = self.cfg.lcf_minibatch_size or self.cfg.ppo.minibatch_size
        if self.cfg.lcf_gradient == "reference":
            rows = {"obs": p.obs, "raw": p.raw, "log_prob": p.log_prob,
                    "adv_ego": batch.adv["ego"], "adv_nei": batch.adv["neighbour"],
                    "adv_global": batch.adv["global"], "phi": batch.phi}
            lcf_reference_update(self.lcf, self.lcf_opt, self.policy, old, rows,
                                 clip=self.cfg.ppo.clip, passes=self.cfg.lcf_iterations,
                                 minibatch_size=size, generator=self.gen)
            return
        adv_global = normalize(batch.adv["global"])
        if self.cfg.lcf_gradient == "cross-fit":
            dots = lcf_cross_fit_dots(self.policy, old, p.obs, p.raw, p.log_prob, adv_global,
                                      batch.keys % 2 == 1)
        else:
            dots = lcf_grad_dots(self.policy, old, p.obs, p.raw, p.log_prob, adv_global)
        lcf_meta_update(self.lcf, self.lcf_opt, normalize(batch.adv["ego"]),
                        normalize(batch.adv["neighbour"]), dots, self.cfg.lcf_iterations,
                        self.gen, minibatch_size=size)


def config_from_dict(d: dict[str, Any]) -> TrainConfig:
    """The TrainConfig stored in run.json or a checkpoint."""
    d = dict(d)
    d.pop("env_options", None)
    # lcf_batch: the meta-update's row subset of runs made before it used the whole batch
    d.pop("lcf_batch", None)
    # lcf_gradient: runs made before it was an option took the per-sample form
    d.setdefault("lcf_gradient", "per-sample")
    # grad_clip: runs made before it clipped one norm over actor and critic
    d["ppo"] = PPOConfig(**{"grad_clip": "joint", **d.get("ppo", {})})
    d["nepo"] = NePOConfig(**d.get("nepo", {}))
    d["hidden"] = tuple(d.get("hidden", (256, 256)))
    d.setdefault("respawn_slots", LEGACY_RESPAWN_SLOTS)
    return TrainConfig(**d)


def _resume(cfg: TrainConfig, out: Path) -> tuple[TrainConfig, RunDir, dict[str, Any]]:
    """The stored config (with the new steps and workers), the run and its checkpoint."""
    run = RunDir.open(out)
    payload = load_checkpoint(run.path / "checkpoints" / "latest.pt")
    old = payload["config"]
    for key in ("scenario", "method"):
        if old.get(key) != getattr(cfg, key):
            raise RunDirError(f"cannot resume {out}: it was trained with {key} "
                              f"{old.get(key)!r}, not {getattr(cfg, key)!r}")
    new = config_from_dict({**old, "steps": cfg.steps, "workers": cfg.workers})
    return new, run, payload


def _save(trainer: Trainer, run: RunDir, name: str) -> None:
    """checkpoints/NAME with the records' marks (TensorBoard steps are agent-steps), so that
    a resume from it cuts the records back to what it saw."""
    save_checkpoint(run.path / "checkpoints" / name,
                    {**trainer.state(), "records": run.marks(trainer.counters["steps"])})


def _records_of(payload: dict[str, Any], run: RunDir) -> dict[str, Any]:
    """The records' marks of a checkpoint. One written before checkpoints stored them is
    judged by its counters: progress rows up to its update, episode rows below its episode
    count, TensorBoard up to its agent-steps (training writes no trajectories.csv)."""
    if "records" in payload:
        return payload["records"]
    ctr = payload["counters"]
    return run.marks_by_column({"progress.csv": ("update", ctr["update"]),
                                "episodes.csv": ("episode", ctr["episodes"] - 1)},
                               ctr["steps"])


def train(cfg: TrainConfig, out: str | Path, *, resume: bool = False, force: bool = False,
          on_update: Callable[[dict[str, float]], None] | None = None) -> RunDir:
    """Train until ``cfg.steps`` agent-steps, writing the run directory ``out``.
    ``resume`` continues from ``out/checkpoints/latest.pt`` (counters, optimisers, RNG);
    the env episodes that were running when it was written restart fresh, and the records
    (CSVs, TensorBoard) are cut back to what it saw, so rows written after it by a run that
    crashed are not there twice."""
    from torch.utils.tensorboard import SummaryWriter

    out = Path(out)
    purge_step = None
    if resume:
        cfg, run, payload = _resume(cfg, out)
        trainer = Trainer(cfg)
        trainer.load(payload)
        purge_step = run.cut_back(_records_of(payload, run))
        run.meta["config"] = {**asdict(cfg), "env_options": trainer.env_options}
        run.set_status("running")
    else:
        trainer = Trainer(cfg)
        run = RunDir.create(out, world="drive", command="drive train", seed=cfg.seed,
                            config={**asdict(cfg), "env_options": trainer.env_options},
                            force=force)
    ctr = trainer.counters
    n_workers = max(cfg.workers, 1)
    ctr["worker_episodes"] = (list(ctr["worker_episodes"]) + [0] * n_workers)[:n_workers]
    start_ep = [e + 1 if resume else e for e in ctr["worker_episodes"]]
    steps_each = math.ceil(cfg.batch_size / n_workers)

    def kwargs_of(w: int) -> dict[str, Any]:
        return {"scenario": cfg.scenario, "env_options": trainer.env_options,
                "spec": trainer.spec, "seed": cfg.seed, "worker": w, "episode0": start_ep[w],
                "mi_horizon": cfg.nepo.mi_horizon if cfg.algorithm == "nepo" else 0,
                "mi_pairs_per_step": cfg.nepo.pairs_per_step}

    writer = None
    pool = None
    status = "failed"
    try:
        torch.set_num_threads(1)
        pool = WorkerPool(cfg.workers, kwargs_of)
        writer = SummaryWriter(str(run.path / "tb"), purge_step=purge_step)
        requested = False
        while ctr["steps"] < cfg.steps:
            row = _one_update(trainer, pool, steps_each, run, requested)
            requested = row.pop("_requested", False)
            _log(writer, row)
            if on_update is not None:
                on_update(row)
            if ctr["update"] % cfg.checkpoint_every == 0:
                _save(trainer, run, "latest.pt")
        status = "complete"
    except KeyboardInterrupt:
        status = "interrupted"
        raise
    finally:
        if pool is not None:
            pool.close()
        if writer is not None:
            writer.close()
        if ctr["update"] > 0:
            _save(trainer, run, "latest.pt")
        run.set_status(status, steps_done=ctr["steps"], updates=ctr["update"])
    return run


def _one_update(trainer: Trainer, pool: WorkerPool, steps_each: int, run: RunDir,
                requested: bool) -> dict[str, Any]:
    """Collect (or receive the fragments requested last time), learn, log."""
    ctr = trainer.counters
    t0 = time.perf_counter()
    if not requested:
        pool.request(numpy_params(trainer.policy), trainer.lcf_params(), steps_each)
    frags = pool.receive()
    t1 = time.perf_counter()
    n = sum(len(f.keys) for f in frags)
    again = (trainer.cfg.overlap and pool.local is None
             and ctr["steps"] + n < trainer.cfg.steps)
    if again:  # the next fragments are collected with these (pre-update) parameters
        pool.request(numpy_params(trainer.policy), trainer.lcf_params(), steps_each)
    stats = trainer.learn(frags)
    t2 = time.perf_counter()
    ctr["update"] += 1
    ctr["steps"] += n
    ctr["env_steps"] += sum(f.env_steps for f in frags)
    ctr["wall_s"] += t2 - t0
    ctr["worker_episodes"] = [f.worker_episode for f in frags]
    episodes = [rows for f in frags for rows in f.episodes]
    records = []
    for rows in episodes:
        records += [{"episode": ctr["episodes"], **r} for r in rows]
        ctr["episodes"] += 1
    run.append_rows("episodes.csv", records)
    returns = [r for f in frags for r in f.finished_returns]
    agent_return = float(np.mean(returns)) if returns else float("nan")
    row = {"update": ctr["update"], "steps": ctr["steps"], "env_steps": ctr["env_steps"],
           "wall_s": round(ctr["wall_s"], 3), "fps": n / (t2 - t0),
           "episodes": ctr["episodes"], **_episode_stats(episodes),
           "agent_return": agent_return, **stats, "rollout_s": t1 - t0, "learn_s": t2 - t1}
    # kl_coef only with the penalty on: the columns of runs recorded before it stay as they
    # were, so that they resume
    columns = PROGRESS_COLUMNS + (("kl_coef",) if trainer.cfg.ppo.kl_coef > 0 else ())
    row = {k: row.get(k, float("nan")) for k in columns}
    run.append_rows("progress.csv", [row])
    row["_requested"] = again
    every = trainer.cfg.snapshot_every
    if every and ctr["update"] % every == 0:
        _snapshot(trainer, run)
    return row


SNAPSHOT_KEYS = ("model", "lcf", "counters", "config", "spec", "env_options")
"""What a snapshot keeps of a checkpoint: what evaluation reads (no optimiser, replay or
RNG: a snapshot is not resumed from)."""


def _snapshot(trainer: Trainer, run: RunDir) -> None:
    state = trainer.state()
    save_checkpoint(run.path / "checkpoints" / "snapshots" /
                    f"update-{trainer.counters['update']:06d}.pt",
                    {k: state[k] for k in SNAPSHOT_KEYS})


_TB = {"episode_return": "charts/episode_return", "agent_return": "charts/agent_return",
       "success_rate": "charts/success_rate", "crash_rate": "charts/crash_rate",
       "safety": "charts/safety", "cv": "charts/cv", "fps": "charts/fps",
       "lcf_mean": "charts/lcf_mean", "lcf_std": "charts/lcf_std",
       "policy_loss": "losses/policy_loss", "value_loss": "losses/value_loss",
       "entropy": "losses/entropy", "approx_kl": "losses/approx_kl",
       "clip_fraction": "losses/clip_fraction", "extra_loss": "losses/mi_loss",
       "mi": "losses/mi_estimate", "mine_bound": "losses/mine_bound",
       "kl_coef": "losses/kl_coef"}


def _log(writer: Any, row: dict[str, float]) -> None:
    for key, tag in _TB.items():
        value = row.get(key)
        if value is not None and not (isinstance(value, float) and math.isnan(value)):
            writer.add_scalar(tag, value, int(row["steps"]))
