"""The losses of the batched trainer over one `collect.Rollout`: values of every state (and
of the bootstrap states), GAE(γ, τ) with episode ends inside the rollout, and the A3C loss
(SAVN's: policy gradient with GAE, entropy bonus, ½(R − V)², summed over each env's steps
and averaged over the envs, so one env's share is one A3C worker's rollout loss).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F

from algos.nav.collect import Rollout
from algos.nav.config import A3CParams


@dataclass
class Values:
    """V of a rollout's states [T, n], of its truncation states [T, n] (0 elsewhere) and of
    the states after its last step [n]; ForeSI adds each step's attention (for sub-goals)."""

    v: torch.Tensor
    trunc: torch.Tensor
    end: torch.Tensor
    alpha: torch.Tensor | None = None
    """ForeSI: α [n, T, L] of every step over the sequence `states`."""
    states: torch.Tensor | None = None
    """ForeSI: [n, L, 512]: the episode history before the rollout, then the rollout."""
    labels: torch.Tensor | None = None
    """ForeSI: [n, L] the episode of each state of `states` (0: the one running at the
    rollout's start)."""
    valid: torch.Tensor | None = None
    """ForeSI: [n, L] the state was played (not padding, not a waiting slot)."""
    first: int = 0
    """ForeSI: the index in `states` of the rollout's first step (the history's length)."""

    def episode(self, env: int, t: int) -> tuple[torch.Tensor, torch.Tensor]:
        """ForeSI: the states of the episode that env `env` plays at rollout step `t`, from
        its first to step t in time order (T_e, 512), and step t's attention over them
        (T_e,): the states that attention may weigh (`AttentionCritic.attend`)."""
        q = self.first + t
        index = torch.arange(self.states.shape[1], device=self.states.device)
        mine = (self.labels[env] == self.labels[env, q]) & self.valid[env] & (index <= q)
        return self.states[env, mine], self.alpha[env, t, mine]


def rollout_values(model, ro: Rollout, history=None) -> Values:
    """Every value of the rollout in one batched call (the critic is not needed to act)."""
    T, n = ro.steps, len(ro.done[0])
    H = torch.stack(ro.hidden)  # (T, n, 512)
    dev = H.device
    trunc = torch.zeros(T, n, device=dev)
    if "foresi" in model.parts:
        return _foresi_values(model, ro, H, history)
    Fe = torch.stack(ro.features)
    v = model.values(H.flatten(0, 1), Fe.flatten(0, 1)).view(T, n).float()
    with torch.no_grad():
        end = model.values(ro.end_h, ro.end_f).float()
        for t, (rows, h, f) in ro.trunc.items():
            trunc[t, rows] = model.values(h, f).float()
    return Values(v, trunc, end)


def _foresi_values(model, ro: Rollout, H, history) -> Values:
    """ForeSI: sequences [history (P), rollout (T), truncation state, next state] per env;
    each step attends over its own episode's states up to itself (eqs 5.3-5.4)."""
    prev, prev_len = history
    T, n = H.shape[:2]
    dev = H.device
    P = int(prev_len.max()) if len(prev_len) else 0
    starts = torch.stack(ro.starts)  # (T, n)
    pos = torch.stack(ro.pos)  # (T, n)
    label = starts.long().cumsum(0)  # episode label within the rollout; 0 = continuing one
    trunc_h = torch.zeros(n, H.shape[2], device=dev)
    trunc_pos = torch.zeros(n, dtype=torch.long, device=dev)
    trunc_label = torch.full((n,), -1, dtype=torch.long, device=dev)
    for t, (rows, h, _) in ro.trunc.items():
        trunc_h[rows] = h
        trunc_pos[rows] = pos[t, rows] + 1
        trunc_label[rows] = label[t, rows]
    states = torch.cat([prev[:, :P], H.transpose(0, 1), trunc_h[:, None], ro.end_h[:, None]], 1)
    arange = torch.arange(P, device=dev)
    positions = torch.cat([arange.expand(n, P), pos.T, trunc_pos[:, None],
                           (pos[-1] + 1)[:, None]], 1)
    labels = torch.cat([torch.zeros(n, P, dtype=torch.long, device=dev), label.T,
                        trunc_label[:, None], label[-1][:, None]], 1)
    played = torch.from_numpy(np.stack(ro.valid)).to(dev).T  # waiting steps are no state
    valid = torch.cat([arange[None] < prev_len[:, None], played, (trunc_label >= 0)[:, None],
                       torch.ones(n, 1, dtype=torch.bool, device=dev)], 1)
    values, alpha = model.attention.attend(states, positions.clamp(min=0), labels, valid, P)
    values = values.float()
    trunc = torch.zeros(T, n, device=dev)
    for t, (rows, _, _) in ro.trunc.items():
        trunc[t, rows] = values[rows, T].detach()
    return Values(values[:, :T].T, trunc, values[:, T + 1].detach(), alpha[:, :T].detach(),
                  states.detach(), labels, valid, P)


def gae(rewards: torch.Tensor, v: torch.Tensor, done: torch.Tensor, truncated: torch.Tensor,
        v_trunc: torch.Tensor, v_end: torch.Tensor, gamma: float, tau: float):
    """(advantages, returns) [T, n]: GAE(γ, τ) and the discounted returns, restarting at
    each episode end: from V of the truncation state, or 0 after Stop; the rollout's last
    step bootstraps from `v_end`."""
    T = rewards.shape[0]
    vd = v.detach()
    adv = torch.zeros_like(vd)
    ret = torch.zeros_like(vd)
    next_v, next_r = v_end.detach(), v_end.detach()
    running = torch.zeros_like(v_end)
    for t in range(T - 1, -1, -1):
        cut = torch.where(truncated[t], v_trunc[t], torch.zeros_like(next_v))
        nv = torch.where(done[t], cut, next_v)
        nr = torch.where(done[t], cut, next_r)
        ret[t] = rewards[t] + gamma * nr
        delta = rewards[t] + gamma * nv - vd[t]
        running = delta + gamma * tau * torch.where(done[t], torch.zeros_like(running), running)
        adv[t] = running
        next_v, next_r = vd[t], ret[t]
    return adv, ret


def rollout_tensors(ro: Rollout, device):
    """rewards, done, truncated [T, n] (a waiting step's reward is 0 and it is not done:
    the episode before it ended at its last played step)."""
    rewards = torch.from_numpy(np.stack(ro.rewards)).to(device)
    done = torch.from_numpy(np.stack(ro.done)).to(device)
    truncated = torch.zeros_like(done)
    for t, (rows, _, _) in ro.trunc.items():
        truncated[t, rows] = True
    return rewards, done, truncated


def valid_mask(ro: Rollout, device) -> torch.Tensor:
    """1 where the env played the step (see `collect`'s `align`), [T, n]."""
    return torch.from_numpy(np.stack(ro.valid)).to(device, torch.float32)


def a2c_loss(model, ro: Rollout, hp: A3CParams, history=None):
    """(loss, logs, values) of the rollout (see the module docstring)."""
    vals = rollout_values(model, ro, history)
    rewards, done, truncated = rollout_tensors(ro, vals.v.device)
    adv, ret = gae(rewards, vals.v, done, truncated, vals.trunc, vals.end, hp.gamma, hp.tau)
    logp_all = F.log_softmax(torch.stack(ro.logits).float(), dim=2)
    logp = logp_all.gather(2, torch.stack(ro.actions).unsqueeze(2)).squeeze(2)
    ent = -(logp_all.exp() * logp_all).sum(2)
    n = rewards.shape[1]
    played = valid_mask(ro, rewards.device)
    policy_loss = -(played * (logp * adv + hp.entropy * ent)).sum()
    value_loss = 0.5 * (played * (ret - vals.v) ** 2).sum()
    total = (policy_loss + hp.value_coef * value_loss) / n
    logs = {"policy_loss": float(policy_loss.detach()) / n,
            "value_loss": float(value_loss.detach()) / n,
            "entropy": float((played * ent.detach()).sum() / played.sum())}
    return total, logs, vals
