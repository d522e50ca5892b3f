"""Training the navigation agents (thesis chapters 4 and 5): `oih nav train`.

The learner process holds the shared model and shared Adam, starts W worker processes
(`algos.nav.workers`), gathers their episode statistics into progress.csv and TensorBoard,
validates on the first episodes of the fixed val lists to keep ``best.pt`` (best val SR),
and writes ``latest.pt`` atomically. ``--resume`` restores model, optimiser, counters and
RNG; workers then draw new episode seeds (their seed includes the episodes done), and
ForeSI's per-worker sub-goal buffers start empty.
"""

from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np
import torch

from algos.checkpoint import load_checkpoint, rng_states, save_checkpoint, set_rng_states
from algos.nav.config import NavTrainConfig, config_from_dict, parse_budget
from algos.nav.eval import evaluate_model
from algos.nav.model import build_model
from algos.nav.workers import SharedAdam, WorkerSpec, worker_episodes, worker_process
from navsim.env import ObjectNavEnv
from reports.records import RunDir, RunDirError

# Episode statistics averaged over the last `log_every` episodes of the workers.
WINDOW_MEANS = ("return", "steps", "policy_loss", "value_loss", "entropy", "grad_norm",
                "inner_steps", "sigma2", "generator_loss")
PROGRESS_COLUMNS = ("episodes", "frames", "wall_s", "fps", "sr", "spl", *WINDOW_MEANS,
                    "val_sr", "val_spl")


class Learner:
    """The shared model, optimiser and counters of one run."""

    def __init__(self, cfg: NavTrainConfig):
        self.cfg = cfg
        self.model = build_model(cfg.method, cfg.prior_path(), cfg.seed)
        self.optimizer = None
        if self.model is not None:
            self.model.share_memory()
            self.optimizer = SharedAdam(self.model.parameters(), lr=cfg.lr).share_memory()
        self.counters = {"episodes": 0, "frames": 0, "wall_s": 0.0, "best_sr": -1.0}
        self.window: deque = deque(maxlen=cfg.log_every)

    def state(self) -> dict[str, Any]:
        return {"model": self.model.state_dict() if self.model is not None else {},
                "optimizer": self.optimizer.state_dict() if self.optimizer else None,
                "counters": dict(self.counters), "config": asdict(self.cfg),
                "method": self.cfg.method, "rng": rng_states()}

    def load(self, payload: dict[str, Any]) -> None:
        try:
            if self.model is not None:
                self.model.load_state_dict(payload["model"])
                self.optimizer.load_state_dict(payload["optimizer"])
                self.optimizer.share_memory()
        except (RuntimeError, KeyError, ValueError, TypeError) as exc:
            raise RunDirError(f"checkpoint does not fit method {self.cfg.method}: {exc}") \
                from None
        self.counters.update(payload["counters"])
        set_rng_states(payload["rng"])

    def done(self, value: float, unit: str, started: float) -> bool:
        if unit == "episodes":
            return self.counters["episodes"] >= value
        if unit == "frames":
            return self.counters["frames"] >= value
        return self.counters["wall_s"] + time.perf_counter() - started >= value * 60


def _resume(cfg: NavTrainConfig, out: Path) -> tuple[NavTrainConfig, RunDir, dict]:
    run = RunDir.open(out)
    if run.meta.get("world") != "nav" or run.meta.get("command") != "nav train":
        raise RunDirError(f"cannot resume {out}: it is not a nav training run")
    payload = load_checkpoint(out / "checkpoints" / "latest.pt")
    old = run.config
    prev = config_from_dict(old)  # a run.json older than the start rule: far starts
    for key in ("method", "seed", "setup", "start_rule"):
        if getattr(prev, key) != getattr(cfg, key):
            raise RunDirError(f"cannot resume {out}: it was trained with {key} "
                              f"{getattr(prev, key)!r}, not {getattr(cfg, key)!r}")
    return config_from_dict({**old, "budget": cfg.budget, "workers": cfg.workers}), run, payload


def train(cfg: NavTrainConfig, out: str | Path, *, resume: bool = False, force: bool = False,
          on_row: Callable[[dict[str, Any]], None] | None = None) -> RunDir:
    """Train until the budget is spent, writing the run directory `out`. On `resume` the
    records (progress.csv, TensorBoard) are first cut back to what latest.pt saw, so rows
    written after it by a run that crashed are not there twice."""
    out = Path(out)
    torch.set_num_threads(1)  # the learner validates with batch-1 steps, beside its workers
    purge_step = None
    if resume:
        cfg, run, payload = _resume(cfg, out)
        learner = Learner(cfg)
        learner.load(payload)
        purge_step = run.cut_back(_records_of(payload, run))
        run.set_status("running")
    else:
        learner = Learner(cfg)
        # refuse a missing cache before anything is written
        for split in ("train", "val") if cfg.val_every else ("train",):
            ObjectNavEnv(**cfg.env_options(split)).close()
        run = RunDir.create(out, world="nav", command="nav train", seed=cfg.seed,
                            config=asdict(cfg), force=force)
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
        for stats in _stream(learner, value, unit, started):
            _account(learner, run, writer, stats, started, marks, on_row)
    finally:
        learner.counters["wall_s"] += time.perf_counter() - started
        writer.close()


def _specs(learner: Learner) -> list[WorkerSpec]:
    cfg = learner.cfg
    return [WorkerSpec(cfg.method, cfg.prior_path(), cfg.env_options("train"), cfg.seed, rank,
                       learner.counters["episodes"], cfg.hp, cfg.grad_clip)
            for rank in range(max(cfg.workers, 1))]


def _stream(learner: Learner, value: float, unit: str, started: float):
    """Episode statistics from the workers until the budget is spent."""
    specs = _specs(learner)
    if learner.cfg.workers == 0:
        yield from worker_episodes(specs[0], learner.model, learner.optimizer,
                                   lambda: learner.done(value, unit, started))
        return
    import torch.multiprocessing as mp

    ctx = mp.get_context("spawn")
    stop, queue = ctx.Event(), ctx.Queue()
    procs = [ctx.Process(target=worker_process, daemon=True,
                         args=(s, learner.model, learner.optimizer, stop, queue)) for s in specs]
    for p in procs:
        p.start()
    running, error = len(procs), None
    try:
        while running:
            if not stop.is_set() and learner.done(value, unit, started):
                stop.set()
            try:
                kind, rank, item = queue.get(timeout=1.0)
            except Exception:  # noqa: BLE001 - queue.Empty: re-check the budget and workers
                if not any(p.is_alive() for p in procs):
                    break
                continue
            if kind == "episode" and not stop.is_set():
                yield item
            elif kind == "error":
                error = error or f"worker {rank} failed: {item}"
                stop.set()
            elif kind == "done":
                running -= 1
    finally:
        stop.set()
        for p in procs:
            p.join(timeout=10)
            if p.is_alive():
                p.terminate()
    if error:
        raise RuntimeError(error)


def _account(learner, run, writer, stats, started, marks, on_row) -> None:
    cfg, ctr = learner.cfg, learner.counters
    ctr["episodes"] += 1
    ctr["frames"] += stats["steps"]
    learner.window.append(stats)
    if ctr["episodes"] % cfg.log_every and not (cfg.val_every and
                                                ctr["episodes"] % cfg.val_every == 0):
        return
    now = time.perf_counter()
    w = list(learner.window)
    row = {"episodes": ctr["episodes"], "frames": ctr["frames"],
           "wall_s": round(ctr["wall_s"] + now - started, 2),
           "fps": (ctr["frames"] - marks["frames"]) / max(now - marks["t"], 1e-9)}
    marks.update(t=now, frames=ctr["frames"])
    for key in WINDOW_MEANS:
        vals = [s[key] for s in w if key in s and not math.isnan(s[key])]
        row[key] = float(np.mean(vals)) if vals else math.nan
    row["sr"] = 100 * float(np.mean([s["success"] for s in w]))
    row["spl"] = 100 * float(np.mean([s["spl"] for s in w]))
    row["val_sr"] = row["val_spl"] = math.nan
    if cfg.val_every and ctr["episodes"] % cfg.val_every == 0:
        row["val_sr"], row["val_spl"] = validate(learner)
        if row["val_sr"] > ctr["best_sr"]:
            ctr["best_sr"] = row["val_sr"]
            _save(learner, run, "best.pt")
    row = {k: row.get(k, math.nan) for k in PROGRESS_COLUMNS}
    run.append_rows("progress.csv", [row])
    for key in ("sr", "spl", "return", "steps", "fps", "val_sr", "val_spl", "sigma2"):
        if not math.isnan(row[key]):
            writer.add_scalar(f"charts/{key}", row[key], ctr["frames"])
    for key in ("policy_loss", "value_loss", "entropy", "grad_norm", "generator_loss"):
        if not math.isnan(row[key]):
            writer.add_scalar(f"losses/{key}", row[key], ctr["frames"])
    if ctr["episodes"] % cfg.checkpoint_every == 0:
        _save(learner, run, "latest.pt")
    if on_row is not None:
        on_row(row)


def validate(learner: Learner) -> tuple[float, float]:
    """SR and SPL (percent) on the first `val_episodes` of each room's val list."""
    cfg = learner.cfg
    rows = evaluate_model(learner.model, cfg.env_options("val"), cfg.val_episodes, seed=cfg.seed,
                          hp=cfg.hp)
    return (100 * float(np.mean([r["success"] for r in rows])),
            100 * float(np.mean([r["spl"] for r in rows])))


