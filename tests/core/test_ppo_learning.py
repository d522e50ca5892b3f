"""The PPO pieces assembled (ActorCritic + GAE + ppo_update) learn a toy continuous
contextual bandit: no env needed, a few seconds."""

import numpy as np
import pytest
import torch

from algos.gae import compute_gae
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


def test_extra_loss_hook_is_added_to_each_minibatch_loss():
    """With plain SGD and no clipping, a hook loss ½‖W‖² on the actor's first weight W
    (gradient W) changes that step's update by exactly −lr·W: the term enters the loss
    with weight one, before the step, once per minibatch, and its value is logged."""
    torch.manual_seed(0)
    g = torch.Generator().manual_seed(0)
    cfg = PPOConfig(minibatch_size=N, epochs=1, max_grad_norm=1e9)
    policy = ActorCritic(2, 1, hidden=(8,))
    batch, _ = _batch(policy, g, cfg)
    lr = 0.1
    start = {k: v.clone() for k, v in policy.state_dict().items()}
    w0 = policy.actor[0].weight.detach().clone()

    def updated(hook):
        policy.load_state_dict(start)
        opt = torch.optim.SGD(policy.parameters(), lr=lr)
        stats = ppo_update(policy, opt, batch, cfg, torch.Generator().manual_seed(1), hook)
        return policy.actor[0].weight.detach().clone(), stats

    calls = []

    def half_square(idx):
        calls.append(idx)
        return 0.5 * (policy.actor[0].weight ** 2).sum()

    plain, _ = updated(None)
    hooked, stats = updated(half_square)
    torch.testing.assert_close(hooked - plain, -lr * w0, rtol=1e-5, atol=1e-7)
    assert len(calls) == 1 and sorted(calls[0].tolist()) == list(range(N))
    assert stats["extra_loss"] == pytest.approx(0.5 * float((w0 ** 2).sum()), rel=1e-6)
