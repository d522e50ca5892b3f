"""A3C workers: each plays training episodes on its own cached env and, after every rollout
of whole episodes (>= 50 frames), applies its gradients to the shared model with the shared
Adam, without locks (Hogwild, as A3C).

`worker_episodes` is the loop; it runs in a worker process (`worker_process`, which sends
each episode's statistics through a queue) or, with 0 workers, in the learner's own
process, where the whole run is deterministic for a seed.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from algos.nav.config import A3CParams
from algos.nav.episode import EpisodeRecord, act_episode, random_episode, replay_loss, run_episode
from algos.nav.foresi import SubgoalBuffer, SuccessTracker, generator_loss, noise_variance
from algos.nav.model import NavNet, build_model
from navsim.env import NavConfig, ObjectNavEnv
from navsim.rollout import spl

# The env of a worker draws from a stream of its own, apart from its action sampler.
ENV_SALT = 1


class SharedAdam(torch.optim.Adam):
    """Adam whose moments live in shared memory, so every worker process updates them."""

    def __init__(self, params, lr: float = 1e-4, amsgrad: bool = True):
        # fused: one CPU kernel per step instead of a dozen passes over 2.6M parameters
        super().__init__(params, lr=lr, amsgrad=amsgrad, fused=True)
        for group in self.param_groups:
            for p in group["params"]:
                state = self.state[p]
                state["step"] = torch.zeros(())
                state["exp_avg"] = torch.zeros_like(p)
                state["exp_avg_sq"] = torch.zeros_like(p)
                if amsgrad:
                    state["max_exp_avg_sq"] = torch.zeros_like(p)

    def share_memory(self) -> SharedAdam:
        for group in self.param_groups:
            for p in group["params"]:
                for v in self.state[p].values():
                    v.share_memory_()
        return self


@dataclass
class WorkerSpec:
    """Everything a worker process needs (picklable)."""

    method: str
    """The method (`algos.nav.model.METHODS`)."""
    prior: str | None
    """Prior graph file of the methods that read one."""
    env: dict[str, Any]
    """NavConfig options of the training env."""
    seed: int
    """The run's seed."""
    rank: int
    """This worker's index (its seed stream)."""
    episode0: int
    """Episodes done before this worker started (resume): new seeds."""
    hp: A3CParams
    """Hyper-parameters of the A3C family."""
    grad_clip: float = 100.0
    """Gradient norm clip per update."""
    rollout: int = 50
    """Frames per update at least: whole episodes until this many."""
    buffer_size: int = 32
    """ForeSI sub-goal buffer per worker."""
    generator_epochs: int = 5
    """ForeSI: passes over a full buffer."""


def make_env(options: dict[str, Any]):
    return ObjectNavEnv(NavConfig(**options))


def _push_grads(local: NavNet, shared: NavNet) -> None:
    for lp, sp in zip(local.parameters(), shared.parameters(), strict=True):
        sp.grad = None if lp.grad is None else lp.grad.clone()


def worker_episodes(spec: WorkerSpec, shared: NavNet | None, optimizer: SharedAdam | None,
                    stop) -> Iterator[dict[str, Any]]:
    """Train on episodes until `stop()` is true; yield each episode's statistics."""
    torch.set_num_threads(1)
    seed = [spec.seed, spec.rank, spec.episode0]
    env = make_env(spec.env)
    rng = torch.Generator().manual_seed(int(np.random.SeedSequence(seed).generate_state(1)[0]))
    local = build_model(spec.method, spec.prior, spec.seed) if shared is not None else None
    foresi = local is not None and "foresi" in local.parts
    if foresi:
        buffer, tracker = SubgoalBuffer(spec.buffer_size), SuccessTracker(100)
    env_seed = int(np.random.SeedSequence(seed + [ENV_SALT]).generate_state(1)[0])
    obs, info = env.reset(seed=env_seed)
    pending: list = []  # episodes of the current rollout, their gradients accumulated
    try:
        while not stop():
            if local is None:  # the random baseline: uniform actions, nothing learned
                yield _stats(random_episode(env, rng), {})
            else:
                ep, logs, subgoals = _train_step(local, shared, optimizer, env, obs, info, rng,
                                                 spec, pending, tracker.rate if foresi else 0.0)
                if foresi:
                    tracker.add(ep.success)
                    for sg in subgoals:
                        if not buffer.full:
                            buffer.add(*sg)
                    if buffer.full and not pending:
                        logs["generator_loss"] = _train_generator(
                            local, shared, optimizer, buffer.drain(), spec, generator_loss)
                yield _stats(ep, logs)
            obs, info = env.reset()
    finally:
        env.close()


def _train_step(local, shared, optimizer, env, obs, info, rng, spec, pending, rho):
    """Play one episode; when the rollout holds >= `spec.rollout` frames, compute its loss,
    push the gradients and step the shared optimiser. Returns (episode, logs)."""
    if not pending:
        local.load_state_dict(shared.state_dict())
    foresi = "foresi" in local.parts
    sigma2 = 0.0
    if foresi:
        sigma2 = noise_variance(rho, spec.hp.sigma2_max)
    logs = {"sigma2": sigma2 if foresi else math.nan}
    if "savn" in local.parts:  # per-episode meta-gradients, accumulated over the rollout
        if not pending:
            local.zero_grad(set_to_none=True)
        ep = run_episode(local, env, obs, info, rng, spec.hp, train=True, sigma2=sigma2)
        ep.loss.backward()
        ep.loss = None
        pending.append(EpisodeRecord(ep, None))
    else:
        with torch.no_grad():
            rec = act_episode(local, env, obs, info, rng, sigma2)
        pending.append(rec)
        ep = rec.episode
    if sum(r.episode.steps for r in pending) < spec.rollout:
        return ep, {**logs, "inner_steps": ep.inner_steps}, []
    if "savn" not in local.parts:
        local.zero_grad(set_to_none=True)
        loss, _ = replay_loss(local, pending, spec.hp)
        loss.backward()
    norm = torch.nn.utils.clip_grad_norm_(local.parameters(), spec.grad_clip)
    _push_grads(local, shared)
    optimizer.step()
    subgoals = [r.episode.subgoal for r in pending if r.episode.subgoal is not None]
    pending.clear()
    return ep, {**ep.logs, **logs, "inner_steps": ep.inner_steps, "grad_norm": float(norm)}, \
        subgoals


def _train_generator(local, shared, optimizer, batch, spec, generator_loss) -> float:
    """Algorithm 1: epochs over the full buffer (eq. 5.5), gradients to the shared f_w."""
    s0, g, sub = batch
    loss = math.nan
    for _ in range(spec.generator_epochs):
        local.load_state_dict(shared.state_dict())
        local.zero_grad(set_to_none=True)
        value = generator_loss(local.generator, s0, g, sub)
        value.backward()
        _push_grads(local, shared)
        optimizer.step()
        loss = float(value)
    return loss


def _stats(ep, logs: dict[str, float]) -> dict[str, Any]:
    return {"success": int(ep.success), "steps": ep.steps, "return": ep.reward,
            "spl": spl(ep.success, ep.shortest, ep.steps), "room_type": ep.room_type, **logs}


def worker_process(spec: WorkerSpec, shared, optimizer, stop_event, queue) -> None:
    """Process entry point: stream episode statistics until the learner sets `stop_event`."""
    try:
        for stats in worker_episodes(spec, shared, optimizer, stop_event.is_set):
            queue.put(("episode", spec.rank, stats))
    except KeyboardInterrupt:
        pass
    except BaseException as exc:  # noqa: BLE001 - reported to the learner, which fails the run
        queue.put(("error", spec.rank, f"{type(exc).__name__}: {exc}"))
    finally:
        queue.put(("done", spec.rank, None))
