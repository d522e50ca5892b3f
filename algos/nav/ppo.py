"""`--algorithm ppo`: PPO's clipped surrogate on the batched rollouts (an option beside the
default A2C; not for SAVN, whose second-order inner steps are not replayed).

The rollout is collected without gradients; its advantages are GAE(γ, τ) from the
acting-time values. Each of `ppo_epochs` passes splits the envs into `ppo_minibatches`
groups and replays each group's whole T-step sequences from the state that entered the
rollout, with the same dropout masks and ForeSI sub-goals, so the recomputed policy is the
acting one until the parameters move (in float32 to rounding; under `--precision bf16` the
replay's chained LSTM steps round their bfloat16 products apart from the acting cell's one
product, and the first ratios are 1 to about 5e-4); one optimiser step per group
(`algos.ppo.ppo_loss`: clipped surrogate, clipped value loss, entropy bonus, advantages
standardised).
"""

from __future__ import annotations

import contextlib

import torch
import torch.nn.functional as F

from algos.nav.acting import Agent
from algos.nav.collect import Rollout
from algos.nav.losses import gae, rollout_tensors, rollout_values
from algos.ppo import PPOConfig, ppo_loss


def replay(model, ro: Rollout, start: dict, rows: torch.Tensor, hp) -> Rollout:
    """The rollout of the envs `rows` recomputed with the current parameters."""
    agent = Agent(model, len(rows), hp, train=True)
    agent.restore(start, rows)
    out = Rollout()
    cpu_rows = rows.cpu().numpy()
    for t in range(ro.steps):
        drop = ro.drops[t][rows] if ro.drops[t] is not None else None
        sub = ro.subgoals[t][rows] if ro.subgoals else None
        h, logits, _ = agent.step(ro.features[t][rows], ro.targets[t][rows],
                                  ro.starts[t][rows], drop=drop, subgoal=sub)
        agent.acted(ro.actions[t][rows], torch.zeros(len(rows), dtype=torch.bool))
        out.hidden.append(h)
        out.logits.append(logits)
        out.features.append(ro.features[t][rows])
        out.starts.append(ro.starts[t][rows])
        out.done.append(ro.done[t][cpu_rows])
        out.valid.append(ro.valid[t][cpu_rows])
        if ro.pos:
            out.pos.append(ro.pos[t][rows])
    index = {int(r): i for i, r in enumerate(cpu_rows)}
    for t, (r, h, f) in ro.trunc.items():
        keep = [k for k, e in enumerate(r.tolist()) if e in index]
        if keep:
            out.trunc[t] = (torch.tensor([index[int(r[k])] for k in keep], device=r.device),
                            h[keep], f[keep])
    out.end_h, out.end_f = ro.end_h[rows], ro.end_f[rows]
    return out


def ppo_steps(model, ro: Rollout, start: dict, history, cfg, rng: torch.Generator,
              precision=contextlib.nullcontext):
    """Yields (logs, the acting-time values) after each minibatch's backward; `precision`
    is the forward passes' autocast context."""
    hp = cfg.hp
    with torch.no_grad(), precision():
        old = rollout_values(model, ro, history)
        rewards, done, truncated = rollout_tensors(ro, old.v.device)
        adv, ret = gae(rewards, old.v, done, truncated, old.trunc, old.end, hp.gamma, hp.tau)
        logits = torch.stack(ro.logits).float()
        actions = torch.stack(ro.actions)
        old_logp = F.log_softmax(logits, 2).gather(2, actions.unsqueeze(2)).squeeze(2)
    pcfg = PPOConfig(clip=cfg.ppo_clip, value_coef=hp.value_coef, entropy_coef=hp.entropy)
    n = actions.shape[1]
    for _ in range(cfg.ppo_epochs):
        order = torch.randperm(n, generator=rng).to(actions.device)
        # exactly ppo_minibatches parts (chunk can give fewer: 6 envs in 4 gives 3), the
        # number of steps the learner processes synchronise on
        for rows in order.tensor_split(cfg.ppo_minibatches):
            model.zero_grad(set_to_none=True)
            with precision():
                sub = replay(model, ro, start, rows, hp)
                hist = None if history is None else (history[0][rows], history[1][rows])
                v = rollout_values(model, sub, hist).v
            logp_all = F.log_softmax(torch.stack(sub.logits).float(), 2)
            logp = logp_all.gather(2, actions[:, rows].unsqueeze(2)).squeeze(2)
            ent = -(logp_all.exp() * logp_all).sum(2)
            loss = ppo_loss(logp.flatten(), old_logp[:, rows].flatten(),
                            adv[:, rows].flatten(), v.flatten(), old.v[:, rows].flatten(),
                            ret[:, rows].flatten(), ent.flatten(), pcfg)
            loss.total.backward()
            yield {"policy_loss": loss.policy, "value_loss": loss.value,
                   "entropy": loss.entropy}, old
