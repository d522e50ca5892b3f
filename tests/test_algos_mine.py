"""MINE against the closed-form MI of Gaussian pairs, its EMA, and the MI gradient that
NePO sends through reparameterised actions."""

import math

import pytest
import torch

from algos.mine import MINE, estimate_mi, mi_lower_bound, train_mine
from algos.policy import ActorCritic

# Measured over 12 seeds with these settings (8192 train / 8192 held-out pairs, hidden
# 64, Adam 3e-3, 30 epochs of 512-pair minibatches): ρ = 0.8 in 1-D gave 0.493–0.521
# (truth 0.511, max error 0.018); 2-D (two independent ρ = 0.8 pairs) 0.967–1.024
# (truth 1.022, max error 0.055); independent pairs |estimate| ≤ 0.004. The tolerances
# below are 2–3× those errors. With only 5 epochs on one buffer MINE is still far
# from converged here (≈ 0.25 of 0.51): the training loop keeps one estimator across
# buffers, so it accumulates many such passes.
TOL_1D, TOL_2D, TOL_INDEP = 0.05, 0.12, 0.02
N_PAIRS, EPOCHS, LR = 8192, 30, 3e-3


@pytest.fixture(autouse=True)
def _one_thread():
    torch.set_num_threads(1)


def _pairs(n: int, rho: float, dim: int, g: torch.Generator):
    x = torch.randn(n, dim, generator=g)
    z = rho * x + math.sqrt(1 - rho**2) * torch.randn(n, dim, generator=g)
    return x, z


def _fit_and_estimate(rho: float, dim: int, seed: int = 0) -> tuple[float, MINE]:
    g = torch.Generator().manual_seed(seed)
    torch.manual_seed(seed)
    x, z = _pairs(N_PAIRS, rho, dim, g)
    x_test, z_test = _pairs(N_PAIRS, rho, dim, g)
    mine = MINE(dim, dim, hidden=64)
    opt = torch.optim.Adam(mine.parameters(), lr=LR)
    train_mine(mine, opt, x, z, epochs=EPOCHS, minibatch_size=512, generator=g)
    return estimate_mi(mine, x_test, z_test, generator=g), mine


def _gaussian_mi(rho: float, dim: int) -> float:
    return -0.5 * dim * math.log(1 - rho**2)


def test_mine_estimates_correlated_gaussian_1d():
    est, _ = _fit_and_estimate(0.8, 1)
    assert est == pytest.approx(_gaussian_mi(0.8, 1), abs=TOL_1D)


def test_mine_estimates_correlated_gaussian_2d():
    est, _ = _fit_and_estimate(0.8, 2)
    assert est == pytest.approx(_gaussian_mi(0.8, 2), abs=TOL_2D)


def test_mine_is_near_zero_for_independent_pair():
    est, _ = _fit_and_estimate(0.0, 2)
    assert abs(est) < TOL_INDEP


def test_ema_is_a_detached_finite_buffer():
    _, mine = _fit_and_estimate(0.8, 1)
    assert torch.isfinite(mine.ema) and mine.ema.grad_fn is None
    assert not mine.ema.requires_grad
    assert "ema" in mine.state_dict()


def test_train_mine_default_is_five_epochs_of_512_pairs():
    g = torch.Generator().manual_seed(0)
    x, z = _pairs(1024, 0.8, 1, g)
    mine = MINE(1, 1, hidden=16)
    bounds = train_mine(mine, torch.optim.Adam(mine.parameters(), 1e-3), x, z, generator=g)
    assert len(bounds) == 5 * 2


def test_mi_term_sends_gradient_to_policy_through_reparameterised_action():
    torch.manual_seed(0)
    policy = ActorCritic(obs_dim=3, act_dim=2, hidden=(8,))
    mine = MINE(x_dim=3 + 1, z_dim=2, hidden=16)
    obs = torch.randn(64, 3)
    neighbour_sa = torch.rand(64, 1)
    action, _, _ = policy.rsample(obs, generator=torch.Generator().manual_seed(0))
    x = torch.cat([obs, neighbour_sa], dim=-1)
    mi_lower_bound(mine, x, action, generator=torch.Generator().manual_seed(1)).backward()
    grads = [p.grad for p in policy.actor.parameters()] + [policy.log_std.grad]
    assert all(gr is not None and gr.abs().sum() > 0 for gr in grads)
