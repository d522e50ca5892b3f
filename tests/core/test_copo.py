"""CoPO: the LCF distribution, the coordinated advantage and the LCF meta-gradient."""

import math

import pytest
import torch

from algos.copo import (
    LCFDistribution,
    coordinated_advantage,
    global_surrogate_grad,
    grad_dots_per_sample,
    lcf_cross_fit_dots,
    lcf_grad_dots,
    lcf_meta_update,
    lcf_reference_update,
    policy_log_prob_fn,
)
from algos.policy import ActorCritic

pytestmark = pytest.mark.usefixtures("one_thread")


@pytest.fixture(autouse=True)
def _seed():
    torch.manual_seed(0)


def test_coordinated_advantage_angle_mode():
    ego, nei = torch.tensor([2.0, 2.0, 2.0, 2.0]), torch.tensor([4.0, 4.0, 4.0, 4.0])
    phi = torch.tensor([0.0, 1.0, 0.5, -1.0])
    expected = torch.tensor([2.0, 4.0, 6.0 / math.sqrt(2.0), -4.0])
    torch.testing.assert_close(coordinated_advantage(ego, nei, phi), expected)


def test_lcf_distribution_starts_at_std_01_and_clips_to_unit_interval():
    lcf = LCFDistribution()
    assert lcf.std.item() == pytest.approx(0.1)
    phi = lcf.sample(20_000, generator=torch.Generator().manual_seed(0))
    assert phi.std().item() == pytest.approx(0.1, rel=0.05)
    edge = LCFDistribution(init_mean=0.95).sample(20_000, torch.Generator().manual_seed(0))
    assert edge.max().item() == 1.0 and edge.min().item() >= -1.0
    assert (edge == 1.0).float().mean().item() == pytest.approx(0.31, abs=0.03)  # P(z > 0.5)


def test_lcf_mean_is_tanh_of_its_parameter():
    lcf = LCFDistribution(init_mean=0.3)
    assert lcf.mean.item() == pytest.approx(0.3)
    with torch.no_grad():
        lcf.mean_param.fill_(-0.5)
    assert lcf.mean.item() == pytest.approx(math.tanh(-0.5))  # μ = tanh(param)
    with torch.no_grad():
        lcf.mean_param.fill_(4.0)
    lcf.mean.backward()  # dμ/dparam = 1 - tanh²: the optimiser's push fades near ±1
    assert lcf.mean_param.grad.item() == pytest.approx(1 - math.tanh(4.0) ** 2, rel=1e-3)
    with pytest.raises(ValueError, match="LCF mean"):
        LCFDistribution(init_mean=1.0)


def test_lcf_meta_update_takes_one_step_per_minibatch_of_each_pass():
    n = 250
    g = torch.Generator().manual_seed(0)
    adv_ego, adv_nei = torch.randn(n, generator=g), torch.randn(n, generator=g)
    lcf = LCFDistribution()
    opt = torch.optim.Adam(lcf.parameters(), lr=1e-4)
    losses = lcf_meta_update(lcf, opt, adv_ego, adv_nei, adv_nei, 5, g, minibatch_size=100)
    assert len(losses) == 5 * 3  # 3 minibatches per pass: 100, 100, 50
    # every step went the same way, each ≈ lr (Adam): 15 steps move μ by ≈ 15 × 1e-4
    assert lcf.mean.item() == pytest.approx(15e-4, rel=0.05)


def _policy_batch(n: int = 16):
    policy = ActorCritic(obs_dim=3, act_dim=2, hidden=(8,))
    obs = torch.randn(n, 3)
    out = policy.act(obs, generator=torch.Generator().manual_seed(0))
    return policy, obs, out


def test_grad_dots_per_sample_match_explicit_per_sample_gradients():
    policy, obs, out = _policy_batch()
    adv_global = torch.randn(16)
    g = global_surrogate_grad(policy, obs, out.raw, out.log_prob, adv_global)
    assert g and all(not k.startswith("critic") for k in g)
    params = dict(policy.named_parameters())
    dots = grad_dots_per_sample(policy_log_prob_fn(policy, obs, out.raw), params, g)
    names = list(g)
    for i in range(16):
        lp = policy.distribution(obs[i : i + 1]).log_prob(out.raw[i : i + 1]).sum()
        grads = torch.autograd.grad(lp, [params[k] for k in names])
        explicit = sum((gr * g[k]).sum() for gr, k in zip(grads, names, strict=True))
        assert dots[i].item() == pytest.approx(explicit.item(), rel=1e-4, abs=1e-6)


def test_lcf_meta_update_moves_phi_towards_helping_the_global_objective():
    n = 256
    g = torch.Generator().manual_seed(0)
    adv_ego, adv_nei = torch.randn(n, generator=g), torch.randn(n, generator=g)
    # c_i aligned with A_nei: the global objective gains when the policy weights the
    # neighbours' advantage more, so μ must rise; anti-aligned, it must fall.
    for sign in (1.0, -1.0):
        lcf = LCFDistribution()
        opt = torch.optim.Adam(lcf.parameters(), lr=1e-2)
        losses = lcf_meta_update(lcf, opt, adv_ego, adv_nei, sign * adv_nei, 5, g)
        assert len(losses) == 5
        assert sign * lcf.mean.item() > 0.04  # Adam moves ≈ lr per step: 5 × 0.01


def test_lcf_meta_gradient_equals_differentiating_through_one_policy_step():
    # Exact check of the first-order meta-gradient: take one SGD step on
    # J_φ(θ) = mean log π_θ · A_φ with autograd keeping the graph, evaluate the global
    # surrogate at θ', and differentiate it in φ; CoPO's formula must give the same
    # dJ_G/dφ_i = (α / n) · c_i · ∂A_φi/∂φ_i.
    n, alpha = 12, 0.3
    policy = ActorCritic(obs_dim=3, act_dim=2, hidden=(6,)).double()
    obs = torch.randn(n, 3, dtype=torch.float64)
    out = policy.act(obs, generator=torch.Generator().manual_seed(0))
    old_log_prob = out.log_prob
    adv_ego, adv_nei, adv_global = torch.randn(3, n, dtype=torch.float64)
    phi = torch.full((n,), 0.2, dtype=torch.float64, requires_grad=True)

    log_prob = policy_log_prob_fn(policy, obs, out.raw)
    theta = {k: v for k, v in policy.named_parameters() if k.startswith(("actor", "log_std"))}
    j_phi = (log_prob(theta) * coordinated_advantage(adv_ego, adv_nei, phi)).mean()
    grads = torch.autograd.grad(j_phi, list(theta.values()), create_graph=True)
    theta_new = {k: v + alpha * gr for (k, v), gr in zip(theta.items(), grads, strict=True)}
    j_global = (torch.exp(log_prob(theta_new) - old_log_prob) * adv_global).mean()
    (exact,) = torch.autograd.grad(j_global, phi)

    old_params = {k: v.detach().clone() for k, v in theta.items()}
    with torch.no_grad():
        for k, p in policy.named_parameters():
            if k in theta_new:
                p.copy_(theta_new[k])
    dots = lcf_grad_dots(policy, old_params, obs, out.raw, old_log_prob, adv_global)
    angle = phi.detach() * math.pi / 2
    d_adv = math.pi / 2 * (-torch.sin(angle) * adv_ego + torch.cos(angle) * adv_nei)
    torch.testing.assert_close(alpha / n * dots * d_adv, exact, rtol=1e-8, atol=1e-10)


def test_cross_fit_dots_of_a_fold_depend_on_the_other_folds_global_advantage_only():
    policy, obs, out = _policy_batch()
    params = {k: v.detach().clone() for k, v in policy.named_parameters()}
    fold = torch.arange(16) % 2 == 1
    adv = torch.randn(16)
    base = lcf_cross_fit_dots(policy, params, obs, out.raw, out.log_prob, adv, fold)
    moved = adv.clone()
    moved[fold] += 5.0 * torch.randn(int(fold.sum()))  # fold 1's global advantages only
    again = lcf_cross_fit_dots(policy, params, obs, out.raw, out.log_prob, moved, fold)
    torch.testing.assert_close(again[fold], base[fold])  # fold 1 reads g of fold 0
    assert (again[~fold] - base[~fold]).abs().max() > 1e-3 * base.abs().max()
    # one fold only (a single agent life): g from its own rows, the per-sample dots
    alone = lcf_cross_fit_dots(policy, params, obs, out.raw, out.log_prob, adv,
                               torch.zeros(16, dtype=torch.bool))
    torch.testing.assert_close(alone, lcf_grad_dots(policy, params, obs, out.raw,
                                                    out.log_prob, adv))


@pytest.mark.parametrize("nei_mean", [1.0, -1.0])
def test_reference_lcf_update_follows_the_sign_of_its_two_gradients(nei_mean):
    """Stored actions shifted +1 above the policy's mean in dimension 0 (off-policy) make
    ∇ mean log π point along +μ₀; A_G = ε₀ makes the global surrogate rise along +μ₀ too,
    so grad_value = ∇L_G · ∇ mean log π < 0 (L_G is a loss). With A_ego = 0 the
    reference's loss grad_value · mean (A_φ − m)/s falls as φ rises exactly when the
    neighbours' advantage is positive on average: μ rises for mean A_nei = +1 and falls
    for −1 (a sign error either way flips it)."""
    n = 512
    gen = torch.Generator().manual_seed(1)
    policy = ActorCritic(obs_dim=3, act_dim=2, hidden=(8,))
    obs = torch.randn(n, 3, generator=gen)
    with torch.no_grad():
        dist = policy.distribution(obs)
        eps = torch.randn(n, 2, generator=gen)
        raw = dist.mean + dist.std * eps
        raw[:, 0] += 1.0
        log_prob = dist.log_prob(raw)
    params = {k: v.detach().clone() for k, v in policy.named_parameters()}
    batch = {"obs": obs, "raw": raw, "log_prob": log_prob, "adv_ego": torch.zeros(n),
             "adv_nei": nei_mean + 0.1 * torch.randn(n, generator=gen),
             "adv_global": eps[:, 0].clone(), "phi": torch.zeros(n)}
    lcf = LCFDistribution()
    opt = torch.optim.Adam(lcf.parameters(), lr=1e-2)
    losses = lcf_reference_update(lcf, opt, policy, params, batch, passes=2,
                                  minibatch_size=128, generator=gen)
    assert len(losses) == 2 * 4  # one Adam step per minibatch of each pass
    assert nei_mean * lcf.mean.item() > 0.06  # 8 steps of ≈ lr, all one way
