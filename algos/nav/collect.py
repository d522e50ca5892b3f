"""One rollout of the batched trainer: T steps of n envs with one `Agent`, and its values.

The LSTM state carries over from rollout to rollout (detached at the boundary: truncated
BPTT, as A2C); an episode ends inside a rollout by Stop (no bootstrap) or by the step
limit (bootstrapped from V of the state after its last action), and every env still in an
episode at the rollout's end is bootstrapped from V of its next state. Those bootstrap
states are encoded without gradient from the acting state, never changing it.

ForeSI's critic attends over the whole episode, also over its states from earlier
rollouts: `EpisodeHistory` keeps them (detached), and `rollout_values` runs the batched,
masked attention of `foresi.AttentionCritic.attend` over [history, rollout, bootstrap
states].
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch
import torch.nn.functional as F

from algos.nav.acting import Agent
from algos.nav.vecenv import EpisodeEnd, VecNavEnv


def sample(logits: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
    """Actions by inverse CDF from uniforms u [n] (one draw per env, whatever the batch)."""
    cdf = F.softmax(logits.detach().float(), dim=1).cumsum(1)
    return (cdf < u.to(cdf.device).unsqueeze(1)).sum(1).clamp(max=logits.shape[1] - 1)


@dataclass
class Ended:
    """An episode that ended at step `t` of the rollout (ForeSI: its s0 and g)."""

    t: int
    end: EpisodeEnd
    inner: int = 0
    """SAVN: the inner steps the episode took."""
    s0: torch.Tensor | None = None
    g: torch.Tensor | None = None


@dataclass
class Rollout:
    """What T steps of n envs produced (time-major)."""

    hidden: list[torch.Tensor] = field(default_factory=list)
    """h_t [n, 512] per step, in the graph when training."""
    logits: list[torch.Tensor] = field(default_factory=list)
    """Action logits [n, 6] per step."""
    features: list[torch.Tensor] = field(default_factory=list)
    """Observed features [n, ...] per step."""
    targets: list[torch.Tensor] = field(default_factory=list)
    actions: list[torch.Tensor] = field(default_factory=list)
    rewards: list[np.ndarray] = field(default_factory=list)
    done: list[np.ndarray] = field(default_factory=list)
    valid: list[np.ndarray] = field(default_factory=list)
    """The env played this step (not waiting for an aligned start)."""
    starts: list[torch.Tensor] = field(default_factory=list)
    """The step's observation begins an episode."""
    pos: list[torch.Tensor] = field(default_factory=list)
    """Each env's step index in its episode."""
    trunc: dict[int, tuple[torch.Tensor, torch.Tensor, torch.Tensor]] = field(
        default_factory=dict)
    """Step t -> (rows, h, features) of the states after a truncated episode's last action."""
    end_h: torch.Tensor | None = None
    """The state after the rollout's last action (bootstrap), [n, 512]."""
    end_f: torch.Tensor | None = None
    ended: list[Ended] = field(default_factory=list)
    drops: list = field(default_factory=list)
    """The dropout masks used (replays reuse them)."""
    subgoals: list = field(default_factory=list)
    """ForeSI: the imagined sub-goal each env's actor saw, per step (replays reuse them)."""

    @property
    def steps(self) -> int:
        return len(self.hidden)

    @property
    def frames(self) -> int:
        return int(sum(v.sum() for v in self.valid))


class EpisodeHistory:
    """ForeSI: the detached states of each env's current episode so far, [n, max, 512]."""

    def __init__(self, n: int, max_len: int, dim: int, device):
        self.states = torch.zeros(n, max_len, dim, device=device)
        self.length = torch.zeros(n, dtype=torch.long, device=device)

    def snapshot(self):
        return self.states.clone(), self.length.clone()

    def push(self, h: torch.Tensor, pos: torch.Tensor) -> None:
        rows = torch.arange(len(pos), device=pos.device)
        self.states[rows, pos] = h.detach().to(self.states.dtype)
        self.length = pos + 1


def collect(agent: Agent, vec: VecNavEnv, steps: int, rng: torch.Generator,
            history: EpisodeHistory | None = None, align: int = 0) -> Rollout:
    """Play `steps` steps in every env (see the module docstring). With `align` k > 0 an
    env whose episode ended waits for the next step of the agent's clock that is a
    multiple of k to start the next one (SAVN: then the inner steps of all envs fall on
    the same steps and are taken together); its waiting steps are not `valid`."""
    dev = agent.device
    ro = Rollout()
    pos = history.length.clone() if history is not None else None
    for t in range(steps):
        if align and agent.clock % align == 0:
            for i in np.flatnonzero(~vec.active):
                vec.restart(i)
        agent.clock += 1
        # without `align` every training slot plays every step (it restarts at once)
        valid = vec.active.copy() if align else np.ones(vec.n, bool)
        f = torch.from_numpy(vec.features).to(dev)
        target = torch.from_numpy(vec.targets).to(dev)
        starts = torch.from_numpy(vec.first.copy()).to(dev)
        h, logits, drop = agent.step(f, target, starts)
        a = sample(logits, torch.rand(vec.n, generator=rng))
        a_np = a.cpu().numpy()
        if history is not None:
            pos = torch.where(starts, torch.zeros_like(pos), pos)
            pos = pos.clamp(max=history.states.shape[1] - 1)  # waiting slots count on
            history.push(h, pos)
            ro.pos.append(pos)
        s0g = (agent.s0.clone(), agent.g.clone()) if agent.foresi else (None, None)
        if agent.foresi:
            ro.subgoals.append(agent.subgoal)
        rewards, done, ended = vec.step_no_reset(a_np) if align else vec.step(a_np)
        done_t = torch.from_numpy(done | ~valid).to(dev)
        trunc = [e for e in ended if e.truncated]
        if trunc:
            rows = torch.tensor([e.env for e in trunc], device=dev)
            ff = torch.from_numpy(np.stack([e.final_features for e in trunc])).to(dev)
            ro.trunc[t] = (rows, agent.peek(ff, a, rows), ff)
        for e in ended:
            inner = int(agent.inner[e.env]) if agent.savn else 0
            ro.ended.append(Ended(t, e, inner, None if s0g[0] is None else s0g[0][e.env],
                                  None if s0g[1] is None else s0g[1][e.env]))
        agent.acted(a, done_t)
        ro.hidden.append(h)
        ro.logits.append(logits)
        ro.features.append(f)
        ro.targets.append(target)
        ro.actions.append(a)
        ro.rewards.append(rewards)
        ro.done.append(done)
        ro.valid.append(valid)
        ro.starts.append(starts)
        ro.drops.append(drop)
        if pos is not None:
            pos = pos + 1
    ro.end_f = torch.from_numpy(vec.features).to(dev)
    ro.end_h = agent.peek(ro.end_f, agent.prev)
    return ro
