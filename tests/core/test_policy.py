"""The shared actor-critic: tanh-Gaussian log-probability, reparameterised gradients,
and a centralised critic the actor never reads."""

import copy
import math

import pytest
import torch
from torch.distributions import Normal, TanhTransform, TransformedDistribution

from algos.policy import ActorCritic, SquashedGaussian

pytestmark = pytest.mark.usefixtures("one_thread")


@pytest.fixture(autouse=True)
def _seed():
    torch.manual_seed(0)


def test_log_prob_matches_change_of_variables_analytically():
    mean = torch.tensor([[0.3, -1.2], [2.0, 0.0]])
    log_std = torch.tensor([-0.5, 0.4])
    dist = SquashedGaussian(mean, log_std)
    raw = torch.tensor([[0.1, -2.5], [3.0, 0.7]])
    # p(a) = N(atanh a) / (1 − a²) per dim; torch's own TanhTransform agrees.
    a = torch.tanh(raw).double()
    base = Normal(mean.double(), log_std.exp().double())
    expected = (base.log_prob(torch.atanh(a)) - torch.log1p(-(a**2))).sum(-1)
    torch.testing.assert_close(dist.log_prob(raw).double(), expected, rtol=1e-5, atol=1e-5)
    ref = TransformedDistribution(Normal(mean, log_std.exp()), [TanhTransform()])
    torch.testing.assert_close(dist.log_prob(raw), ref.log_prob(torch.tanh(raw)).sum(-1))


def test_squashed_density_integrates_to_one_and_matches_monte_carlo():
    mean, log_std = torch.tensor([[0.8]], dtype=torch.float64), torch.tensor([-1.6])
    dist = SquashedGaussian(mean, log_std.double())
    # exp(log_prob) is a density over the action a ∈ (−1, 1): integrate it on a grid.
    a = torch.linspace(-1 + 1e-9, 1 - 1e-9, 400_001, dtype=torch.float64)
    density = dist.log_prob(torch.atanh(a).unsqueeze(-1)).exp()
    assert torch.trapezoid(density, a).item() == pytest.approx(1.0, abs=1e-6)
    # Monte Carlo: the share of sampled actions in [0.5, 0.7] equals ∫ p(a) da there.
    n = 200_000
    g = torch.Generator().manual_seed(1)
    actions, _ = SquashedGaussian(mean.expand(n, 1), log_std.double()).sample(g)
    mc = ((actions >= 0.5) & (actions <= 0.7)).double().mean().item()
    window = (a >= 0.5) & (a <= 0.7)
    integral = torch.trapezoid(density[window], a[window]).item()
    stderr = math.sqrt(integral * (1 - integral) / n)
    assert 0.2 < integral < 0.8  # the window holds real mass
    assert abs(mc - integral) < 4 * stderr


def test_log_prob_is_finite_for_saturated_actions():
    dist = SquashedGaussian(torch.zeros(1, 2), torch.zeros(2))
    lp = dist.log_prob(torch.tensor([[25.0, -25.0]]))
    # log N(±25; 0, 1) - log(1 - tanh²(25)) per dim, the Jacobian term in its stable form
    # 2 (log 2 - 25 - softplus(-50)): a naive log(1 - tanh²) would be log 0 = -inf here
    per_dim = -0.5 * 25.0 ** 2 - 0.5 * math.log(2 * math.pi) \
        - 2 * (math.log(2) - 25.0 - math.log1p(math.exp(-50.0)))
    assert lp.item() == pytest.approx(2 * per_dim, rel=1e-6)


def test_act_outputs_and_evaluate_agree():
    net = ActorCritic(obs_dim=6, act_dim=2, hidden=(16, 16), value_heads=("ego", "global"))
    obs = torch.randn(5, 6)
    out = net.act(obs, generator=torch.Generator().manual_seed(0))
    assert out.action.shape == (5, 2) and out.values.shape == (5, 2)
    torch.testing.assert_close(out.action, torch.tanh(out.raw))
    log_prob, entropy, values = net.evaluate(obs, out.raw)
    torch.testing.assert_close(log_prob, out.log_prob)
    torch.testing.assert_close(values, out.values)
    # the pre-squash Gaussian's entropy, summed over the two dims
    torch.testing.assert_close(entropy, torch.distributions.Normal(
        net.actor(obs), net.log_std.exp()).entropy().sum(-1))
    assert net.head("global") == 1
    det = net.act(obs, deterministic=True)
    torch.testing.assert_close(det.action, torch.tanh(net.actor(obs)))


def test_reparameterised_action_passes_gradient_to_policy_parameters(
        assert_gradient_matches_central_differences):
    """The gradient of Σ a² through a = tanh(μ(o) + σ·ε), ε fixed: for log σ_j the closed
    form Σ_b 2 a (1 − a²) σ_j ε_bj; for the actor's parameters the central difference
    (float64, h = 1e-5: errors ≤ 3e-10 on derivatives ≥ 1e-3)."""
    net = ActorCritic(obs_dim=4, act_dim=2, hidden=(8,)).double()
    obs = torch.randn(32, 4, dtype=torch.float64)

    def objective():
        action, _, _ = net.rsample(obs, generator=torch.Generator().manual_seed(0))
        return (action**2).sum()

    objective().backward()
    with torch.no_grad():
        eps = torch.randn(32, 2, generator=torch.Generator().manual_seed(0), dtype=torch.float64)
        std = net.log_std.exp()
        a = torch.tanh(net.actor(obs) + std * eps)
        by_hand = (2 * a * (1 - a**2) * std * eps).sum(0)
    torch.testing.assert_close(net.log_std.grad, by_hand, rtol=1e-10, atol=0)
    assert by_hand.abs().min() > 1.0  # so a cut path (gradient 0) fails
    assert_gradient_matches_central_differences(
        objective, dict(net.actor.named_parameters()),
        [("0.weight", (2, 1)), ("0.bias", (5,)), ("2.weight", (1, 3)), ("2.bias", (0,))],
        1e-5, floor=1e-4, rel=1e-6, abs_tol=1e-8)
    # The critic is not on the action's path.
    assert all(p.grad is None for p in net.critic.parameters())


def test_centralised_critic_reads_neighbourhood_but_actor_does_not():
    net = ActorCritic(obs_dim=4, act_dim=2, hidden=(8,), central_dim=3)
    obs = torch.randn(6, 4)
    central = torch.randn(6, 3)
    a1 = net.act(obs, central, deterministic=True)
    a2 = net.act(obs, central * 10.0, deterministic=True)
    torch.testing.assert_close(a1.action, a2.action)
    assert not torch.allclose(a1.values, a2.values)
    # The critic's Jacobian in the central features is the central difference's (on a
    # float64 copy; each row has entries of 0.2–0.9, far above atol: a cut path fails).
    net64 = copy.deepcopy(net).double()
    central64 = central.double().requires_grad_(True)
    assert torch.autograd.gradcheck(lambda c: net64.values(obs.double(), c), (central64,),
                                    eps=1e-6, atol=1e-8, rtol=1e-6)
    with pytest.raises(ValueError, match="central"):
        net.values(obs)


def test_output_layers_keep_float32_resolution_under_autocast():
    """Values of a few hundred (driving returns) keep float32's resolution under bfloat16
    autocast: a bfloat16 output layer would round 250.3 to a whole number."""
    policy = ActorCritic(12, 2, hidden=(64, 64))
    with torch.no_grad():
        policy.critic[-1].bias.fill_(250.3)
    obs = torch.randn(256, 12)
    exact = policy.values(obs)
    with torch.autocast("cpu", dtype=torch.bfloat16):
        low = policy.values(obs)
        mean = policy.distribution(obs).mean
    assert low.dtype == mean.dtype == torch.float32
    # the hidden layers' bfloat16 rounding only, far below bfloat16's spacing of 1 at 250
    assert (low - exact).abs().max() < 0.05
    assert (low - 250.3).abs().min() < 0.2 and not torch.equal(low, low.round())


def test_numpy_forward_is_the_torch_policy():
    """The rollout workers' numpy forward against the torch policy it mirrors, with three
    critic heads on centralised features, a log-std beyond its clamp and actions deep in
    tanh's saturation: the mean, the action, its log-probability and every value agree."""
    import numpy as np

    from algos.policy import NumpyForward

    net = ActorCritic(obs_dim=7, act_dim=2, hidden=(16, 12), value_heads=("a", "b", "c"),
                      central_dim=3)
    with torch.no_grad():
        net.log_std.copy_(torch.tensor([3.0, -0.7]))  # the first clamps to LOG_STD_MAX
        for p in net.parameters():
            p.add_(0.3 * torch.randn_like(p))  # far from the small-output init
    fwd = NumpyForward({k: v.numpy() for k, v in net.state_dict().items()})
    obs, central = torch.randn(9, 7), torch.randn(9, 3)
    eps = torch.randn(9, 2)
    eps[0] = torch.tensor([6.0, -9.0])  # |raw| near 40 and 6: saturated actions
    mean, raw, log_prob, values = fwd.act(obs.numpy(), eps.numpy(), central.numpy())
    with torch.no_grad():
        dist = net.distribution(obs)
        np.testing.assert_allclose(mean, dist.mean.numpy(), rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(raw, (dist.mean + dist.std * eps).numpy(), rtol=1e-5,
                                   atol=1e-5)
        assert abs(raw[0, 0]) > 30
        np.testing.assert_allclose(log_prob, dist.log_prob(torch.as_tensor(raw)).numpy(),
                                   rtol=1e-5, atol=1e-4)
        np.testing.assert_allclose(values, net.values(obs, central).numpy(), rtol=1e-5,
                                   atol=1e-5)
    with pytest.raises(ValueError, match="reads 10 features, got 7"):
        fwd.values(obs.numpy())  # the centralised critic without its features
