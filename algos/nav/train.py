"""Training the navigation agents (thesis chapters 4 and 5): `oih nav train`.

Synchronous and batched: each of W learner processes (`--workers`; 0 or 1: this process
alone) steps `envs` cached envs together (`vecenv.VecNavEnv`, one forward per step for
all of them, `acting.Agent`) for `rollout` steps, computes the A3C loss of its rollout
(`losses.a2c_loss`) and its gradients; the gradients of all processes are averaged (a
shared-memory buffer and a barrier, in rank order, so the result is deterministic for a
seed), clipped, and rank 0 takes one step of the shared Adam on the shared parameters
while the others wait (A2C: A3C's loss, without its asynchrony). `--algorithm ppo` takes
PPO's clipped-surrogate steps on the rollout instead (`ppo`).

Rank 0 (this process) also keeps the records: every episode's statistics reach
`_account` in a fixed order (rank, step, env): progress.csv every `log_every` episodes,
TensorBoard, validation on the first episodes of the fixed val lists (`eval`) →
``best.pt`` (best val SR), and ``latest.pt`` at the first update after every
`checkpoint_every` episodes. ForeSI's sub-goals of all processes fill one buffer; when it
is full rank 0 trains f_w on it (Algorithm 1, `foresi.train_generator`).

``--resume`` restores the model, optimisers, counters and RNG states and cuts the records
back to what latest.pt saw; the envs then draw new episodes (their seeds include the
episodes done), start with a fresh LSTM state, and ForeSI's buffer starts empty.
"""

from __future__ import annotations

import math
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from algos.checkpoint import load_checkpoint, rng_states, save_checkpoint, set_rng_states
from algos.nav.acting import Agent
from algos.nav.collect import EpisodeHistory, collect
from algos.nav.config import NavTrainConfig, config_from_dict, parse_budget
from algos.nav.eval import evaluate_model
from algos.nav.foresi import (
    SubgoalBuffer,
    SuccessTracker,
    interval_subgoals,
    noise_variance,
    select_subgoal,
    train_generator,
)
from algos.nav.losses import a2c_loss
from algos.nav.model import N_ACTIONS, build_model
from algos.nav.vecenv import VecNavEnv, feature_shape
from navsim import cache_identity
from navsim.env import ObjectNavEnv
from navsim.rollout import spl
from reports.records import RunDir, RunDirError

# Episode statistics averaged over the last `log_every` episodes.
WINDOW_MEANS = ("return", "steps", "policy_loss", "value_loss", "entropy", "grad_norm",
                "inner_steps", "sigma2", "generator_loss", "generator_fit")
PROGRESS_COLUMNS = ("episodes", "frames", "wall_s", "fps", "sr", "spl", *WINDOW_MEANS,
                    "val_sr", "val_spl", "updates")
# Seed streams of a learner process: its envs' episodes, its action sampling and torch's
# global RNG (dropout, ForeSI's noise).
ENV_SALT, TORCH_SALT = 1, 2
BARRIER_TIMEOUT = 600.0  # s; a process that has not reached the barrier by then has died


def _seed(*parts: int) -> int:
    return int(np.random.SeedSequence([int(p) for p in parts]).generate_state(1)[0])


# ---- one learner process's share: a rollout and its gradients -----------------------------
@dataclass
class RankSpec:
    """Everything a learner process needs (picklable)."""

    cfg: NavTrainConfig
    rank: int
    episode0: int
    """Episodes done before this start (resume): new seeds."""
    sigma2: float = 0.9


@dataclass
class Report:
    """What one process's rollout produced, for rank 0."""

    frames: int
    episodes: list[dict[str, Any]] = field(default_factory=list)
    logs: dict[str, float] = field(default_factory=dict)
    subgoals: list[tuple[torch.Tensor, torch.Tensor, torch.Tensor]] = field(default_factory=list)


class RankActor:
    """One process's envs, agent and RNG; `rollout_grads` leaves the rollout's loss
    gradients in the model's ``.grad``."""

    def __init__(self, spec: RankSpec, model):
        cfg = spec.cfg
        self.cfg, self.model, self.hp = cfg, model, cfg.hp
        torch.set_num_threads(cfg.threads)
        base = (cfg.seed, spec.rank, spec.episode0)
        state = np.random.SeedSequence([*base, ENV_SALT]).generate_state(cfg.envs)
        self.vec = VecNavEnv(cfg.env_options("train"), cfg.envs, [int(s) for s in state])
        self.rng = torch.Generator().manual_seed(_seed(*base))
        torch.manual_seed(_seed(*base, TORCH_SALT))
        self.agent = None
        self.history = None
        if model is not None:
            self.agent = Agent(model, cfg.envs, cfg.hp, train=True, sigma2=spec.sigma2)
            if "foresi" in model.parts:
                self.history = EpisodeHistory(cfg.envs, self.vec.envs[0].config.max_steps,
                                              model.lstm.hidden_size, model.device)

    def _precision(self):
        """bfloat16 autocast of the forward passes (`NavTrainConfig.precision`)."""
        return torch.autocast(self.model.device.type, dtype=torch.bfloat16,
                              enabled=self.cfg.precision == "bf16")

    def steps_per_rollout(self) -> int:
        """Gradient steps per rollout (every process takes the same)."""
        if self.model is None or self.cfg.algorithm == "a2c":
            return 1
        return self.cfg.ppo_epochs * self.cfg.ppo_minibatches

    def gradients(self):
        """One rollout, then its gradient steps: each yield leaves a gradient in the
        model's ``.grad``; the first `Report` carries the rollout's frames and episodes."""
        if self.model is None:
            yield self._random()
            return
        cfg, agent, model = self.cfg, self.agent, self.model
        agent.detach()
        snap = self.history.snapshot() if self.history is not None else None
        start = agent.snapshot() if cfg.algorithm == "ppo" else None
        with torch.set_grad_enabled(cfg.algorithm == "a2c"), self._precision():
            ro = collect(agent, self.vec, cfg.rollout, self.rng, self.history,
                         align=self.hp.savn_interval if agent.savn else 0)
        if cfg.algorithm == "ppo":
            from algos.nav.ppo import ppo_steps

            steps = ppo_steps(model, ro, start, snap, cfg, self.rng, self._precision)
            logs, vals = next(steps)
        else:
            model.zero_grad(set_to_none=True)
            with self._precision():
                loss, logs, vals = a2c_loss(model, ro, self.hp, snap)
            loss.backward()
        report = Report(ro.frames, logs=logs)
        for e in ro.ended:
            info = e.end.info
            report.episodes.append({
                "success": int(info["success"]), "steps": e.end.steps, "return": e.end.reward,
                "spl": spl(bool(info["success"]), info["shortest_path"], e.end.steps),
                "room_type": info["room_type"],
                "inner_steps": e.inner if agent.savn else math.nan,
                "sigma2": agent.sigma2 if agent.foresi else math.nan})
            if agent.foresi and info["success"] and model.subgoal_rule != "random":
                g = e.g.detach().cpu()
                if agent.interval:  # Ours-INT: one tuple per sub-goal it imagined
                    states, alpha = vals.episode(e.end.env, e.t)
                    report.subgoals += [(s.cpu(), g, sub.cpu()) for s, sub in
                                        interval_subgoals(states, alpha, agent.interval)]
                else:  # Algorithm 1: ŝ = s_t*, t* = argmax α (Ours-ATT: Σ α_t s_t)
                    sub = select_subgoal(vals.states[e.end.env],
                                         vals.alpha[e.end.env, e.t], model.subgoal_rule)
                    report.subgoals.append((e.s0.detach().cpu(), g, sub.detach().cpu()))
        yield report
        if cfg.algorithm == "ppo":
            for logs, _ in steps:
                yield Report(0, logs=logs)

    def _random(self) -> Report:
        report = Report(0)
        for _ in range(self.cfg.rollout):
            a = torch.randint(N_ACTIONS, (self.vec.n,), generator=self.rng).numpy()
            _, _, ended = self.vec.step(a)
            report.frames += self.vec.n
            for e in ended:
                info = e.info
                report.episodes.append({
                    "success": int(info["success"]), "steps": e.steps, "return": e.reward,
                    "spl": spl(bool(info["success"]), info["shortest_path"], e.steps),
                    "room_type": info["room_type"]})
        return report

    def close(self) -> None:
        self.vec.close()


# ---- gradient averaging between processes --------------------------------------------------
class GradSync:
    """W processes' gradients averaged in shared memory: each writes its flat gradient
    into its row, rank 0 averages the rows in rank order and steps; two barriers per
    update. `control` carries rank 0's decisions: [stop, σ²]."""

    def __init__(self, model, world: int, ctx):
        n = sum(p.numel() for p in model.parameters())
        self.world = world
        self.grads = torch.zeros(world, n).share_memory_()
        self.control = torch.zeros(2).share_memory_()
        self.barrier = ctx.Barrier(world)

    def write(self, rank: int, model) -> None:
        row = self.grads[rank]
        i = 0
        for p in model.parameters():
            k = p.numel()
            if p.grad is None:
                row[i:i + k].zero_()
            else:
                row[i:i + k].copy_(p.grad.reshape(-1))
            i += k

    def average_into(self, model) -> None:
        """Rank 0: p.grad = mean over ranks (its own included, written first)."""
        mean = self.grads.sum(0) / self.world
        i = 0
        for p in model.parameters():
            k = p.numel()
            p.grad = mean[i:i + k].view_as(p).clone()
            i += k

    def wait(self) -> None:
        self.barrier.wait(timeout=BARRIER_TIMEOUT)


def _exit_with_parent() -> None:
    """A learner process ends when rank 0 is gone (even killed), not at a barrier's timeout."""
    import os

    parent = os.getppid()

    def watch():
        while os.getppid() == parent:
            time.sleep(1.0)
        os._exit(1)

    threading.Thread(target=watch, daemon=True).start()


def rank_process(spec: RankSpec, model, sync: GradSync, queue) -> None:
    """A learner process of rank >= 1: rollouts and gradients until rank 0 says stop."""
    _exit_with_parent()
    actor = None
    try:
        actor = RankActor(spec, model)
        while sync.control[0] == 0:
            for report in actor.gradients():
                sync.write(spec.rank, model)
                queue.put(("report", spec.rank, report))
                sync.wait()  # every gradient is written
                sync.wait()  # rank 0 has stepped
            if actor.agent is not None:
                actor.agent.sigma2 = float(sync.control[1])
    except threading.BrokenBarrierError:
        pass  # rank 0 stopped the run
    except KeyboardInterrupt:
        pass
    except BaseException as exc:  # noqa: BLE001 - reported to rank 0, which fails the run
        queue.put(("error", spec.rank, f"{type(exc).__name__}: {exc}"))
        sync.barrier.abort()
    finally:
        if actor is not None:
            actor.close()


# ---- rank 0: the learner ---------------------------------------------------------------
class Learner:
    """The shared model, optimisers and counters of one run."""

    def __init__(self, cfg: NavTrainConfig):
        self.cfg = cfg
        if cfg.device == "cuda" and not torch.cuda.is_available():
            raise ValueError("--device cuda: no CUDA device is available here")
        self.device = torch.device(cfg.device)
        self.feature_shape = feature_shape(cfg.env_options("train"))
        self.model = build_model(cfg.method, cfg.prior_path(), cfg.seed, self.feature_shape)
        self.optimizer = self.generator_optimizer = None
        if self.model is not None:
            self.model.to(self.device)
            if self.device.type == "cpu" and cfg.workers > 1:
                self.model.share_memory()
            policy = [p for n, p in self.model.named_parameters()
                      if not n.startswith("generator.")]
            self.optimizer = torch.optim.Adam(policy, lr=cfg.lr, amsgrad=True,
                                              fused=self.device.type == "cpu" or None)
            if hasattr(self.model, "generator"):
                # fused on the CPU as the policy's: Algorithm 1 steps once per tuple, and
                # the per-tensor loop's ~120 small ops took most of f_w's training time
                self.generator_optimizer = torch.optim.Adam(
                    self.model.generator.parameters(), lr=cfg.hp.generator_lr,
                    fused=self.device.type == "cpu" or None)
        self.counters = {"episodes": 0, "frames": 0, "wall_s": 0.0, "best_sr": -1.0,
                         "updates": 0}
        self.window: deque = deque(maxlen=cfg.log_every)
        self.buffer = SubgoalBuffer(cfg.hp.buffer_size)
        self.tracker = SuccessTracker(100)

    @property
    def sigma2(self) -> float:
        return noise_variance(self.tracker.rate, self.cfg.hp.sigma2_max)

    def state(self) -> dict[str, Any]:
        opt = self.generator_optimizer
        if self.model is not None and "foresi" in self.model.parts:
            self.model.noise_sigma2.fill_(self.sigma2)
        return {"model": self.model.state_dict() if self.model is not None else {},
                "optimizer": self.optimizer.state_dict() if self.optimizer else None,
                "generator_optimizer": opt.state_dict() if opt else None,
                "counters": dict(self.counters), "config": asdict(self.cfg),
                "method": self.cfg.method, "rng": rng_states(),
                "feature_shape": list(self.feature_shape)}

    def load(self, payload: dict[str, Any]) -> None:
        try:
            if self.model is not None:
                self.model.load_state_dict(payload["model"])
                self.optimizer.load_state_dict(payload["optimizer"])
                if self.generator_optimizer is not None and payload.get("generator_optimizer"):
                    self.generator_optimizer.load_state_dict(payload["generator_optimizer"])
        except (RuntimeError, KeyError, ValueError, TypeError) as exc:
            raise RunDirError(f"checkpoint does not fit method {self.cfg.method}: {exc}") \
                from None
        self.counters.update(payload["counters"])
        self.counters.setdefault("updates", 0)
        set_rng_states(payload["rng"])

    def done(self, value: float, unit: str, started: float) -> bool:
        if unit == "episodes":
            return self.counters["episodes"] >= value
        if unit == "frames":
            return self.counters["frames"] >= value
        return self.counters["wall_s"] + time.perf_counter() - started >= value * 60

    def step(self, reports: list[Report]) -> dict[str, float]:
        """Clip the averaged gradient and step; ForeSI's buffer and f_w (Algorithm 1)."""
        logs: dict[str, float] = {}
        if self.model is None:
            return logs
        self.counters["updates"] += 1
        norm = torch.nn.utils.clip_grad_norm_(self.optimizer.param_groups[0]["params"],
                                              self.cfg.grad_clip)
        self.optimizer.step()
        logs["grad_norm"] = float(norm)
        for key in ("policy_loss", "value_loss", "entropy"):
            vals = [r.logs[key] for r in reports if key in r.logs]
            if vals:
                logs[key] = float(np.mean(vals))
        fits = []
        learns = self.generator_optimizer is not None  # Ours-RND has no f_w to buffer for
        for r in reports:
            for s in r.subgoals if learns else ():
                self.buffer.add(*s)
                if self.buffer.full:  # Algorithm 1: train on M as soon as it is full, empty it
                    fits.append(train_generator(self.model.generator, self.generator_optimizer,
                                                self.buffer.drain(),
                                                self.cfg.hp.generator_epochs))
            for e in r.episodes:
                self.tracker.add(bool(e["success"]))
        if fits:
            logs["generator_loss"] = float(np.mean([before for before, _ in fits]))
            logs["generator_fit"] = float(np.mean([after for _, after in fits]))
        return logs


def _resume(cfg: NavTrainConfig, out: Path) -> tuple[NavTrainConfig, RunDir, dict]:
    run = RunDir.open(out)
    if run.meta.get("world") != "nav" or run.meta.get("command") != "nav train":
        raise RunDirError(f"cannot resume {out}: it is not a nav training run")
    payload = load_checkpoint(out / "checkpoints" / "latest.pt")
    old = run.config
    prev = config_from_dict(old)  # a run.json older than the start rule: far starts
    for key in ("method", "seed", "setup", "start_rule", "features"):
        if getattr(prev, key) != getattr(cfg, key):
            raise RunDirError(f"cannot resume {out}: it was trained with {key} "
                              f"{getattr(prev, key)!r}, not {getattr(cfg, key)!r}")
    resumed = config_from_dict({**old, "budget": cfg.budget, "workers": cfg.workers,
                                "device": cfg.device})
    # the same cache and encoder, or the run would go on seeing other views (a run.json
    # from before runs recorded them cannot be checked)
    was = run.meta.get("cache") or {}
    now = cache_identity(resumed.resolution, resumed.cache_dir)
    for key in ("fingerprint", "encoder"):
        if was.get(key) and was.get(key) != now.get(key):
            raise RunDirError(f"cannot resume {out}: it was trained on a cache with {key} "
                              f"{was[key]}, the cache now has {now.get(key)} (rebuilt or "
                              f"another encoder); train a new run")
    return resumed, run, payload


def train(cfg: NavTrainConfig, out: str | Path, *, resume: bool = False, force: bool = False,
          on_row: Callable[[dict[str, Any]], None] | None = None) -> RunDir:
    """Train until the budget is spent, writing the run directory `out`. On `resume` the
    records (progress.csv, TensorBoard) are first cut back to what latest.pt saw, so rows
    written after it by a run that crashed are not there twice."""
    out = Path(out)
    purge_step = None
    if resume:
        cfg, run, payload = _resume(cfg, out)
        learner = Learner(cfg)
        learner.load(payload)
        purge_step = run.cut_back(_records_of(payload, run))
        run.set_status("running")
    else:
        # refuse a missing cache before anything is written
        for split in ("train", "val") if cfg.val_every else ("train",):
            ObjectNavEnv(**cfg.env_options(split)).close()
        learner = Learner(cfg)
        run = RunDir.create(out, world="nav", command="nav train", seed=cfg.seed,
                            config=asdict(cfg), force=force)
        run.set_status("running", cache=cache_identity(cfg.resolution, cfg.cache_dir))
    value, unit = parse_budget(cfg.budget)
    with run.tracking():
        try:
            _loop(learner, run, value, unit, on_row, purge_step)
        finally:  # also on Ctrl-C: --resume then continues from here, not the last periodic one
            if learner.counters["episodes"]:
                _save(learner, run, "latest.pt")
    run.set_status("complete", episodes=learner.counters["episodes"],
                   frames=learner.counters["frames"])
    return run


def _save(learner: Learner, run: RunDir, name: str) -> None:
    """checkpoints/NAME with the records' marks (TensorBoard steps are frames), so that a
    resume from it cuts the records back to what it saw."""
    save_checkpoint(run.path / "checkpoints" / name,
                    {**learner.state(), "records": run.marks(learner.counters["frames"])})


def _records_of(payload: dict[str, Any], run: RunDir) -> dict[str, Any]:
    """The records' marks of a checkpoint. One written before checkpoints stored them is
    judged by its counters: progress rows up to its episodes, TensorBoard up to its frames
    (training writes no other table)."""
    if "records" in payload:
        return payload["records"]
    ctr = payload["counters"]
    return run.marks_by_column({"progress.csv": ("episodes", ctr["episodes"])}, ctr["frames"])


def _loop(learner: Learner, run: RunDir, value: float, unit: str, on_row,
          purge_step: int | None = None) -> None:
    from torch.utils.tensorboard import SummaryWriter

    started = time.perf_counter()
    marks = {"t": started, "frames": learner.counters["frames"]}
    writer = SummaryWriter(str(run.path / "tb"), purge_step=purge_step)
    try:
        for reports, logs in _updates(learner, value, unit, started):
            _account(learner, run, writer, reports, logs, started, marks, on_row)
    finally:
        learner.counters["wall_s"] += time.perf_counter() - started
        writer.close()


def _updates(learner: Learner, value: float, unit: str, started: float):
    """(the rollout's reports of every process in rank order, the last step's logs), one
    per rollout, until the budget is spent. The first process is this one."""
    cfg = learner.cfg
    world = max(cfg.workers, 1) if learner.model is not None else 1
    specs = [RankSpec(cfg, r, learner.counters["episodes"], learner.sigma2)
             for r in range(world)]
    actor = RankActor(specs[0], learner.model)
    sync = queue = None
    procs = []
    if world > 1:
        import torch.multiprocessing as mp

        ctx = mp.get_context("spawn")
        sync = GradSync(learner.model, world, ctx)
        queue = ctx.Queue()
        procs = [ctx.Process(target=rank_process, daemon=True,
                             args=(s, learner.model, sync, queue)) for s in specs[1:]]
        for p in procs:
            p.start()
    finished = False
    try:
        while True:
            first, n = None, actor.steps_per_rollout()
            for k, report in enumerate(actor.gradients()):
                reports = [report] if sync is None else _gather(sync, queue, procs, learner,
                                                                  report)
                logs = learner.step(reports)
                first = first or reports
                if sync is not None and k < n - 1:
                    sync.wait()  # release the others for the rollout's next step
            yield first, logs  # the caller counts the episodes: the budget is judged after
            stop = learner.done(value, unit, started)
            if actor.agent is not None:
                actor.agent.sigma2 = learner.sigma2
            if sync is not None:
                sync.control[0], sync.control[1] = float(stop), learner.sigma2
                sync.wait()  # the others may go on (or stop)
            if stop:
                finished = True
                return
    finally:
        if sync is not None and not finished:
            sync.barrier.abort()
        for p in procs:
            p.join(timeout=30)
            if p.is_alive():
                p.terminate()
        actor.close()


def _gather(sync: GradSync, queue, procs, learner: Learner, report: Report) -> list[Report]:
    """Rank 0's half of one synchronous step: every gradient written, averaged into the
    model; the others' reports in rank order. The second barrier (release) is the caller's,
    after the optimiser step."""
    import queue as queues

    sync.write(0, learner.model)
    got = {}
    while len(got) < sync.world - 1:  # each process reports before its barrier
        try:
            kind, rank, item = queue.get(timeout=1.0)
        except queues.Empty:
            if not all(p.is_alive() for p in procs):
                raise RuntimeError("a learner process died") from None
            continue
        if kind == "error":
            raise RuntimeError(f"learner process {rank} failed: {item}")
        got[rank] = item
    try:
        sync.wait()
    except threading.BrokenBarrierError:
        raise RuntimeError("a learner process died") from None
    sync.average_into(learner.model)
    return [report] + [got[r] for r in range(1, sync.world)]


def _account(learner, run, writer, reports, logs, started, marks, on_row) -> None:
    """Count the update's episodes in order; a progress row every `log_every` episodes
    (validation every `val_every`), latest.pt after the update when a multiple of
    `checkpoint_every` was passed."""
    cfg, ctr = learner.cfg, learner.counters
    before = ctr["episodes"]
    for r in reports:
        ctr["frames"] += r.frames
    for r in reports:
        for stats in r.episodes:
            ctr["episodes"] += 1
            learner.window.append({**stats, **logs})
            val_due = cfg.val_every and ctr["episodes"] % cfg.val_every == 0
            if ctr["episodes"] % cfg.log_every and not val_due:
                continue
            _row(learner, run, writer, started, marks, on_row, val_due)
    if ctr["episodes"] // cfg.checkpoint_every > before // cfg.checkpoint_every:
        _save(learner, run, "latest.pt")


def _row(learner, run, writer, started, marks, on_row, val_due) -> None:
    ctr = learner.counters
    now = time.perf_counter()
    w = list(learner.window)
    row = {"episodes": ctr["episodes"], "frames": ctr["frames"], "updates": ctr["updates"],
           "wall_s": round(ctr["wall_s"] + now - started, 2),
           "fps": (ctr["frames"] - marks["frames"]) / max(now - marks["t"], 1e-9)}
    marks.update(t=now, frames=ctr["frames"])
    for key in WINDOW_MEANS:
        vals = [s[key] for s in w if key in s and not math.isnan(s[key])]
        row[key] = float(np.mean(vals)) if vals else math.nan
    row["sr"] = 100 * float(np.mean([s["success"] for s in w]))
    row["spl"] = 100 * float(np.mean([s["spl"] for s in w]))
    row["val_sr"] = row["val_spl"] = math.nan
    if val_due:
        row["val_sr"], row["val_spl"] = validate(learner)
        if row["val_sr"] > ctr["best_sr"]:
            ctr["best_sr"] = row["val_sr"]
            _save(learner, run, "best.pt")
    row = {k: row.get(k, math.nan) for k in PROGRESS_COLUMNS}
    run.append_rows("progress.csv", [row])
    for key in ("sr", "spl", "return", "steps", "fps", "val_sr", "val_spl", "sigma2"):
        if not math.isnan(row[key]):
            writer.add_scalar(f"charts/{key}", row[key], ctr["frames"])
    for key in ("policy_loss", "value_loss", "entropy", "grad_norm", "generator_loss",
                "generator_fit"):
        if not math.isnan(row[key]):
            writer.add_scalar(f"losses/{key}", row[key], ctr["frames"])
    if on_row is not None:
        on_row(row)


def validate(learner: Learner) -> tuple[float, float]:
    """SR and SPL (percent) on the first `val_episodes` of each room's val list."""
    cfg = learner.cfg
    rows = evaluate_model(learner.model, cfg.env_options("val"), cfg.val_episodes, seed=cfg.seed,
                          hp=cfg.hp, envs=cfg.envs, sigma2=learner.sigma2)
    torch.set_num_threads(cfg.threads)
    return (100 * float(np.mean([r["success"] for r in rows])),
            100 * float(np.mean([r["spl"] for r in rows])))
