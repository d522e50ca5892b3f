"""The PPO pieces assembled (ActorCritic + GAE + ppo_update) learn a toy continuous
contextual bandit: no env needed, a few seconds."""

import numpy as np
import pytest
import torch

from algos.gae import compute_gae
from algos.mine import MINE, mi_lower_bound
from algos.policy import ActorCritic
from algos.ppo import PPOBatch, PPOConfig, ppo_update

# Measured over seeds 0–4 with these settings: mean reward −0.95 … −1.04 at the first
# iteration, −0.040 … −0.045 after 15 (gain 0.92–1.01). The test asks for a gain of 0.8
# and a final reward above −0.1.
ITERS, N = 15, 1024


pytestmark = pytest.mark.usefixtures("one_thread")


def _target(obs: torch.Tensor) -> torch.Tensor:
    return torch.tanh(1.5 * obs[:, :1] - obs[:, 1:])


def _batch(policy: ActorCritic, g: torch.Generator, cfg: PPOConfig):
    obs = torch.randn(N, 2, generator=g)
    out = policy.act(obs, generator=g)
    reward = -((out.action - _target(obs)) ** 2).sum(-1)
    # One-step episodes: every step terminates, so GAE reduces to r − V.
    adv, ret = compute_gae(
        reward.numpy(),
        out.values[:, 0].numpy(),
        np.zeros(N),
        np.ones(N, dtype=bool),
        np.zeros(N, dtype=bool),
        cfg.gamma,
        cfg.gae_lambda,
    )
    batch = PPOBatch(
        obs,
        out.raw,
        out.log_prob,
        torch.as_tensor(adv, dtype=torch.float32),
        out.values,
        torch.as_tensor(ret, dtype=torch.float32).unsqueeze(-1),
    )
    return batch, reward.mean().item()


@pytest.mark.slow
def test_ppo_update_learns_a_contextual_bandit():
    torch.manual_seed(0)
    g = torch.Generator().manual_seed(0)
    policy = ActorCritic(2, 1, hidden=(32, 32))
    cfg = PPOConfig(minibatch_size=256)
    # 10× the default lr so the toy converges in 15 iterations.
    opt = torch.optim.Adam(policy.parameters(), lr=10 * cfg.lr)
    rewards = []
    for _ in range(ITERS):
        batch, mean_reward = _batch(policy, g, cfg)
        rewards.append(mean_reward)
        stats = ppo_update(policy, opt, batch, cfg, generator=g)
    assert rewards[-1] - rewards[0] > 0.8
    assert rewards[-1] > -0.1
    assert set(stats) >= {"policy_loss", "value_loss", "entropy", "approx_kl", "clip_fraction"}


def test_extra_loss_hook_adds_a_term_with_gradient_to_the_actor():
    torch.manual_seed(0)
    g = torch.Generator().manual_seed(0)
    policy = ActorCritic(2, 1, hidden=(8,))
    mine = MINE(x_dim=2 + 1, z_dim=1, hidden=8)
    cfg = PPOConfig(minibatch_size=256, epochs=1)
    batch, _ = _batch(policy, g, cfg)
    neighbour_sa = torch.rand(N, 1, generator=g)
    seen: list[float] = []

    def mi_term(idx: torch.Tensor) -> torch.Tensor:
        action, _, _ = policy.rsample(batch.obs[idx], generator=g)
        x = torch.cat([batch.obs[idx], neighbour_sa[idx]], dim=-1)
        loss = -0.1 * mi_lower_bound(mine, x, action, generator=g)
        grads = torch.autograd.grad(loss, policy.actor[0].weight, retain_graph=True)
        seen.append(grads[0].abs().sum().item())
        return loss

    stats = ppo_update(policy, torch.optim.Adam(policy.parameters()), batch, cfg, g, mi_term)
    assert len(seen) == N // 256 and all(s > 0 for s in seen)
    assert "extra_loss" in stats
