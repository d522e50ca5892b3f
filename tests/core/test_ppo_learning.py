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


def _actor_after_update(batch: PPOBatch, grad_clip: str, return_scale: float):
    """The actor's parameters after one SGD step from fixed weights, with the returns (the
    critic's targets) scaled."""
    torch.manual_seed(0)
    policy = ActorCritic(2, 1, hidden=(8,))
    scaled = PPOBatch(batch.obs, batch.raw, batch.log_prob, batch.advantages,
                      batch.values * return_scale, batch.returns * return_scale)
    cfg = PPOConfig(minibatch_size=N, epochs=1, grad_clip=grad_clip)
    opt = torch.optim.SGD(policy.parameters(), lr=0.1)
    stats = ppo_update(policy, opt, scaled, cfg, torch.Generator().manual_seed(1))
    actor = [p.detach().clone() for n, p in policy.named_parameters()
             if not n.startswith("critic.")]
    return actor, stats


def test_separate_clipping_keeps_the_actor_step_free_of_the_value_loss_scale():
    """Returns 100x larger make the value loss 10^4 x larger. With one norm over actor and
    critic (joint) the clip then shrinks the actor's step; clipped apart (separate), the
    actor takes exactly the same step, since its gradient does not depend on the critic."""
    g = torch.Generator().manual_seed(0)
    torch.manual_seed(0)
    batch, _ = _batch(ActorCritic(2, 1, hidden=(8,)), g, PPOConfig())
    torch.manual_seed(0)
    start = [p.detach().clone() for n, p in ActorCritic(2, 1, hidden=(8,)).named_parameters()
             if not n.startswith("critic.")]

    def moved(actor):
        return float(sum(((a - s) ** 2).sum() for a, s in zip(actor, start, strict=True)) ** 0.5)

    small, stats_small = _actor_after_update(batch, "separate", 1.0)
    large, stats_large = _actor_after_update(batch, "separate", 100.0)
    assert moved(small) > 0
    for a, b in zip(small, large, strict=True):
        torch.testing.assert_close(a, b, rtol=0, atol=0)
    assert stats_large["critic_grad_norm"] > 50 * stats_small["critic_grad_norm"]
    assert stats_large["actor_grad_norm"] == pytest.approx(stats_small["actor_grad_norm"])
    joint_small, _ = _actor_after_update(batch, "joint", 1.0)
    joint_large, stats = _actor_after_update(batch, "joint", 100.0)
    # the joint clip scales the whole step by max_grad_norm / joint norm
    ratio = moved(joint_large) / moved(joint_small)
    assert ratio < 0.1
    assert stats["grad_norm"] == pytest.approx(
        (stats["actor_grad_norm"] ** 2 + stats["critic_grad_norm"] ** 2) ** 0.5, rel=1e-5)


def test_runs_made_before_grad_clip_resume_with_the_joint_clip():
    from algos.drive.train import config_from_dict

    old = config_from_dict({"scenario": "t-intersection", "method": "ippo",
                            "ppo": {"lr": 3e-4}})
    assert old.ppo.grad_clip == "joint"
    assert config_from_dict({"scenario": "t-intersection", "method": "ippo",
                             "ppo": {"grad_clip": "separate"}}).ppo.grad_clip == "separate"


def _kl_after_one_update(kl_coef: float) -> float:
    """KL(old‖new) on fresh samples of the toy bandit after one PPO update with penalty
    coefficient `kl_coef`, at a learning rate large enough to overshoot."""
    torch.manual_seed(0)
    g = torch.Generator().manual_seed(0)
    policy = ActorCritic(2, 1, hidden=(32, 32))
    cfg = PPOConfig(minibatch_size=256, epochs=10, clip=10.0)  # the clip alone barely binds
    opt = torch.optim.Adam(policy.parameters(), lr=30 * cfg.lr)
    batch, _ = _batch(policy, g, cfg)
    old = {k: v.detach().clone() for k, v in policy.state_dict().items()}
    ppo_update(policy, opt, batch, cfg, g, kl_coef=kl_coef)
    obs = torch.randn(4096, 2, generator=g)
    new_policy = ActorCritic(2, 1, hidden=(32, 32))
    new_policy.load_state_dict(policy.state_dict())
    policy.load_state_dict(old)
    with torch.no_grad():
        d_old, d_new = policy.distribution(obs), new_policy.distribution(obs)
        # both pre-squash Gaussians: KL is invariant under the tanh, so the analytic one
        var_old, var_new = d_old.std ** 2, d_new.std ** 2
        kl = (torch.log(d_new.std / d_old.std)
              + (var_old + (d_old.mean - d_new.mean) ** 2) / (2 * var_new) - 0.5)
    return float(kl.sum(-1).mean())


def test_the_kl_penalty_keeps_the_new_policy_near_the_old():
    # measured: 1.81 without the penalty, 0.17 at β = 1, 0.012 at β = 5
    free, held = _kl_after_one_update(0.0), _kl_after_one_update(5.0)
    assert free > 0.05  # the overshoot the penalty must prevent
    assert held < 0.3 * free, (free, held)
