"""PPO's clipped surrogate, clipped value loss, total loss and minibatching."""

import math

import pytest
import torch

from algos.ppo import (
    PPOBatch,
    PPOConfig,
    adapt_kl_coef,
    clipped_surrogate_loss,
    clipped_value_loss,
    kl_estimate,
    minibatch_indices,
    ppo_loss,
    ppo_update,
)

pytestmark = pytest.mark.usefixtures("one_thread")


# Ratios inside and outside [0.8, 1.2], with positive and negative advantages.
RATIOS = [1.1, 1.5, 0.5, 1.5, 0.5, 0.9]
ADVS = [1.0, 1.0, 1.0, -1.0, -1.0, -1.0]
# min(ρA, clip(ρ)A) per sample: inside → ρA; A>0 & ρ>1.2 → 1.2; A>0 & ρ<0.8 → ρA (the
# pessimistic, unclipped term); A<0 & ρ>1.2 → ρA; A<0 & ρ<0.8 → −0.8.
OBJECTIVES = [1.1, 1.2, 0.5, -1.5, -0.8, -0.9]
CLIPPED = [False, True, False, False, True, False]


def _log_probs():
    old = torch.zeros(len(RATIOS))
    new = torch.tensor([math.log(r) for r in RATIOS], requires_grad=True)
    return new, old


def test_clipped_surrogate_hand_example():
    new, old = _log_probs()
    loss = clipped_surrogate_loss(new, old, torch.tensor(ADVS), clip=0.2)
    assert loss.item() == pytest.approx(-sum(OBJECTIVES) / 6, abs=1e-6)


def test_clipped_samples_get_no_gradient():
    new, old = _log_probs()
    clipped_surrogate_loss(new, old, torch.tensor(ADVS), clip=0.2).backward()
    for i, clipped in enumerate(CLIPPED):
        # d(−ρA/6)/d log π = −ρA/6 where the unclipped term is active.
        expected = 0.0 if clipped else -RATIOS[i] * ADVS[i] / 6
        assert new.grad[i].item() == pytest.approx(expected, abs=1e-6)


def test_clipped_value_loss_hand_example():
    values = torch.tensor([1.0, 3.0])
    old = torch.tensor([0.0, 0.0])
    returns = torch.tensor([2.0, 0.0])
    # Sample 0: unclipped (1−2)² = 1, clipped (0.5−2)² = 2.25 → 2.25.
    # Sample 1: unclipped (3−0)² = 9, clipped (0.5−0)² = 0.25 → 9.
    loss = clipped_value_loss(values, old, returns, clip=0.5)
    assert loss.item() == pytest.approx(0.5 * (2.25 + 9.0) / 2)


def test_config_defaults_match_issue():
    cfg = PPOConfig()
    assert (cfg.clip, cfg.gae_lambda, cfg.gamma, cfg.lr) == (0.2, 0.95, 0.99, 3e-4)
    assert (cfg.minibatch_size, cfg.epochs) == (512, 5)


def test_ppo_loss_combines_terms_and_reports_stats():
    cfg = PPOConfig(entropy_coef=0.01, value_clip=0.5, normalize_advantages=False)
    new, old = _log_probs()
    values = torch.tensor([1.0, 3.0, 0.0, 0.0, 0.0, 0.0])
    entropy = torch.full((6,), 2.0)
    out = ppo_loss(
        new, old, torch.tensor(ADVS), values, torch.zeros(6), torch.zeros(6), entropy, cfg
    )
    pg = -sum(OBJECTIVES) / 6
    vf = 0.5 * (1.0 + 9.0) / 6  # max(unclipped 1, 9; clipped 0.25, 0.25) on the non-zero two
    assert out.policy == pytest.approx(pg, abs=1e-6)
    assert out.value == pytest.approx(vf, abs=1e-6)
    assert out.total.item() == pytest.approx(pg + 0.5 * vf - 0.01 * 2.0, abs=1e-6)
    # Ratios 1.5, 0.5, 1.5, 0.5 lie outside [0.8, 1.2].
    assert out.clip_fraction == pytest.approx(4 / 6)
    # KL(old || new) by the k3 estimator, mean of (ρ - 1) - log ρ over the six ratios
    assert out.approx_kl == pytest.approx(0.0975691, abs=1e-6)


def test_minibatches_cover_every_sample_once_per_epoch():
    g = torch.Generator().manual_seed(0)
    batches = list(minibatch_indices(1100, 512, epochs=5, generator=g))
    assert [b.numel() for b in batches] == [512, 512, 76] * 5
    for e in range(5):
        seen = torch.cat(batches[3 * e : 3 * e + 3]).sort().values
        assert torch.equal(seen, torch.arange(1100))
    dropped = list(minibatch_indices(1100, 512, epochs=1, drop_last=True))
    assert [b.numel() for b in dropped] == [512, 512]
    g2 = torch.Generator().manual_seed(0)
    again = list(minibatch_indices(1100, 512, epochs=5, generator=g2))
    assert all(torch.equal(a, b) for a, b in zip(batches, again, strict=True))


def test_package_exports_resolve_lazily():
    import algos
    from algos import copo, gae, mine, policy, ppo

    # each export is the object of its home module, not a copy or a stand-in
    homes = {"LCFDistribution": copo, "compute_gae": gae, "MINE": mine,
             "SquashedGaussian": policy, "ppo_update": ppo}
    assert set(homes) <= set(algos.__all__)
    for name, home in homes.items():
        assert getattr(algos, name) is getattr(home, name)
    with pytest.raises(AttributeError):
        _ = algos.no_such_thing


def test_fused_adam_matches_the_default_loop():
    """``adam`` (fused CPU kernel, for speed) follows torch.optim.Adam's update rule."""
    from algos.ppo import adam

    finals = []
    for make in (adam, lambda p, lr, eps: torch.optim.Adam(p, lr=lr, eps=eps)):
        torch.manual_seed(0)
        net = torch.nn.Sequential(torch.nn.Linear(6, 16), torch.nn.Tanh(), torch.nn.Linear(16, 2))
        opt = make(net.parameters(), lr=3e-4, eps=1e-5)
        g = torch.Generator().manual_seed(1)
        for _ in range(50):
            loss = (net(torch.randn(64, 6, generator=g)) ** 2).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
        finals.append([p.detach().clone() for p in net.parameters()])
    for a, b in zip(*finals, strict=True):
        torch.testing.assert_close(a, b, rtol=0, atol=1e-6)


def test_kl_estimate_is_the_gaussian_kl_on_samples_of_the_old_policy():
    g = torch.Generator().manual_seed(0)
    old = torch.distributions.Normal(0.0, 1.0)
    new = torch.distributions.Normal(0.5, 1.5)
    x = torch.randn(400_000, generator=g)
    # KL(N(0,1) || N(0.5,1.5)) = log 1.5 + (1 + 0.25) / (2 * 2.25) - 1/2 = 0.18324
    truth = math.log(1.5) + 1.25 / 4.5 - 0.5
    est = kl_estimate(new.log_prob(x), old.log_prob(x)).item()
    assert est == pytest.approx(truth, abs=0.003)
    assert kl_estimate(old.log_prob(x), old.log_prob(x)).item() == 0.0


def test_adaptive_kl_coefficient_follows_rllibs_rule():
    assert adapt_kl_coef(0.2, 0.05, 0.01) == pytest.approx(0.3)  # above 2 x target
    assert adapt_kl_coef(0.2, 0.004, 0.01) == pytest.approx(0.1)  # below target / 2
    for kl in (0.005, 0.01, 0.02):  # the band [target / 2, 2 x target] keeps it
        assert adapt_kl_coef(0.2, kl, 0.01) == 0.2


def test_kl_penalty_adds_beta_times_the_estimate_to_the_loss():
    new, old = _log_probs()
    args = (torch.tensor(ADVS), torch.zeros(6, 1), torch.zeros(6, 1), torch.zeros(6, 1),
            torch.zeros(6), PPOConfig(normalize_advantages=False))
    plain, penalised = ppo_loss(new, old, *args), ppo_loss(new, old, *args, kl_coef=0.5)
    kl = sum(r - 1 - math.log(r) for r in RATIOS) / len(RATIOS)
    assert plain.approx_kl == pytest.approx(kl) and penalised.approx_kl == pytest.approx(kl)
    assert (penalised.total - plain.total).item() == pytest.approx(0.5 * kl)


def _batch_and_policy(n=1024, seed=0):
    from algos.policy import ActorCritic

    torch.manual_seed(seed)
    policy = ActorCritic(24, 2, hidden=(128, 128))
    obs = torch.randn(n, 24)
    with torch.no_grad():
        out = policy.act(obs)
    returns = out.values + 5 * torch.randn(n, 1)
    batch = PPOBatch(obs, out.raw, out.log_prob, torch.randn(n), out.values, returns)
    return policy, batch


def test_bf16_update_follows_the_float32_update():
    """--precision bf16: the same minibatches, the same parameters after one update to
    bfloat16's rounding of the hidden layers (the step's direction), and the ratio at the
    rollout parameters is 1 to that rounding."""
    import copy

    policy, batch = _batch_and_policy()
    with torch.autocast("cpu", dtype=torch.bfloat16):
        log_prob, _, values = policy.evaluate(batch.obs, batch.raw)
    assert values.dtype == log_prob.dtype == torch.float32
    assert (log_prob - batch.log_prob).exp().sub(1).abs().max() < 1e-2
    start = {k: v.clone() for k, v in policy.state_dict().items()}
    moved = {}
    for precision in ("fp32", "bf16"):
        p = copy.deepcopy(policy)
        p.load_state_dict(start)
        cfg = PPOConfig(minibatch_size=256, epochs=1, precision=precision)
        stats = ppo_update(p, torch.optim.Adam(p.parameters(), lr=1e-3), batch, cfg,
                           torch.Generator().manual_seed(0))
        assert math.isfinite(stats["policy_loss"])
        moved[precision] = torch.cat([(p.state_dict()[k] - start[k]).flatten()
                                      for k in start])
    cos = torch.nn.functional.cosine_similarity(moved["fp32"], moved["bf16"], dim=0)
    assert cos > 0.98
    assert not torch.equal(moved["fp32"], moved["bf16"])  # the bf16 products did run


def test_unknown_precision_is_refused():
    policy, batch = _batch_and_policy(n=64)
    with pytest.raises(ValueError, match="unknown precision 'fp16'"):
        ppo_update(policy, torch.optim.Adam(policy.parameters()), batch,
                   PPOConfig(precision="fp16"))
