"""MINE against the closed-form MI of Gaussian pairs, its EMA, the MI gradient that
NePO sends through reparameterised actions, and the conditional MI I(a; SA_j | o) of
eq. 6.4 on synthetic pairs through NePO's own path (`CrossEmpowerment`)."""

import math

import pytest
import torch

from algos.mine import MINE, estimate_mi, shuffled, train_mine
from algos.nepo import CrossEmpowerment, NePOConfig, acting_policy_sampler
from algos.policy import SquashedGaussian

# Measured over 12 seeds with these settings (8192 train / 8192 held-out pairs, hidden
# 64, Adam 3e-3, 30 epochs of 512-pair minibatches): ρ = 0.8 in 1-D gave 0.493–0.521
# (truth 0.511, max error 0.018); 2-D (two independent ρ = 0.8 pairs) 0.967–1.024
# (truth 1.022, max error 0.055); independent pairs |estimate| ≤ 0.004. The tolerances
# below are 2–3× those errors. With only 5 epochs on one buffer MINE is still far
# from converged here (≈ 0.25 of 0.51): the training loop keeps one estimator across
# buffers, so it accumulates many such passes.
TOL_1D, TOL_2D, TOL_INDEP = 0.05, 0.12, 0.02
N_PAIRS, EPOCHS, LR = 8192, 30, 3e-3


pytestmark = pytest.mark.usefixtures("one_thread")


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


def test_ema_starts_at_the_first_batch_and_then_moves_by_its_rate():
    """The bias-correcting average of mean exp T(x, z~): set by the first batch, then
    (1 - rate) ema + rate * batch mean; a detached buffer saved with the model."""
    g = torch.Generator().manual_seed(0)
    torch.manual_seed(0)
    mine = MINE(1, 1, hidden=8, ema_rate=0.1)
    x, z = _pairs(64, 0.8, 1, g)
    zm1, zm2 = torch.randn(64, 1, generator=g), 3.0 * torch.randn(64, 1, generator=g)
    with torch.no_grad():
        e1 = mine.pair_scores(x, z, zm1)[1].exp().mean().item()
        e2 = mine.pair_scores(x, z, zm2)[1].exp().mean().item()
    assert abs(e1 - e2) > 1e-3  # two batches that move the average
    mine.training_grads(x, z, zm1)
    assert mine.ema.item() == pytest.approx(e1, rel=1e-6)
    mine.training_grads(x, z, zm2)  # training_grads does not step the parameters
    assert mine.ema.item() == pytest.approx(0.9 * e1 + 0.1 * e2, rel=1e-6)
    assert mine.ema.grad_fn is None and not mine.ema.requires_grad
    assert mine.state_dict()["ema"].item() == pytest.approx(0.9 * e1 + 0.1 * e2, rel=1e-6)


def test_train_mine_default_is_five_epochs_of_512_pairs():
    g = torch.Generator().manual_seed(0)
    x, z = _pairs(1024, 0.8, 1, g)
    mine = MINE(1, 1, hidden=16)
    bounds = train_mine(mine, torch.optim.Adam(mine.parameters(), 1e-3), x, z, generator=g)
    assert len(bounds) == 5 * 2


# ---- the fast paths equal the plain definitions ----------------

def _plain_forward(mine: MINE, x, z):
    """T(x, z) as first written: one linear layer on the concatenation [x, z]."""
    return mine.net(torch.cat([x, z], dim=-1)).squeeze(-1)


def _plain_training_loss(mine: MINE, x, z, zm):
    t_joint = _plain_forward(mine, x, z)
    exp_marg = torch.exp(_plain_forward(mine, x, zm)).mean()
    with torch.no_grad():
        if torch.isnan(mine.ema):
            mine.ema.copy_(exp_marg.detach())
        else:
            mine.ema.mul_(1.0 - mine.ema_rate).add_(mine.ema_rate * exp_marg.detach())
    return -(t_joint.mean() - exp_marg / mine.ema.clone())


def _plain_train_mine(mine, optimizer, x, z, epochs, minibatch_size, generator,
                      sample_marginal=None):
    """train_mine as first written: autograd, a gather per minibatch, every bound logged."""
    n = x.shape[0]
    bounds = []
    for _ in range(epochs):
        perm = torch.randperm(n, generator=generator)
        for start in range(0, n, minibatch_size):
            idx = perm[start : start + minibatch_size]
            if idx.numel() < 2:
                continue
            xb, zb = x[idx], z[idx]
            zm = (shuffled(zb, generator) if sample_marginal is None
                  else sample_marginal(idx, generator))
            loss = _plain_training_loss(mine, xb, zb, zm)
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            optimizer.step()
            with torch.no_grad():
                tj, tm = _plain_forward(mine, xb, zb), _plain_forward(mine, xb, zm)
                bound = tj.mean() - (torch.logsumexp(tm, 0) - math.log(tm.shape[0]))
                bounds.append(bound.item())
    return bounds


def _data(n=300, x_dim=9, z_dim=2, seed=0):
    g = torch.Generator().manual_seed(seed)
    x = torch.randn(n, x_dim, generator=g)
    z = torch.tanh(x[:, :z_dim] + 0.5 * torch.randn(n, z_dim, generator=g))
    return x, z, g


def test_shared_x_half_equals_the_concatenated_forward():
    torch.manual_seed(0)
    mine = MINE(9, 2, hidden=16)
    x, z, g = _data()
    zm = shuffled(z, g)
    tj, tm = mine.pair_scores(x, z, zm)
    torch.testing.assert_close(tj, _plain_forward(mine, x, z))
    torch.testing.assert_close(tm, _plain_forward(mine, x, zm))
    # gradients to z (the policy's path) and to T's parameters agree too
    za = z.clone().requires_grad_(True)
    zb = z.clone().requires_grad_(True)
    mine.lower_bound(x, za, zm).backward()
    new = [p.grad.clone() for p in mine.parameters()]
    mine.zero_grad()
    tj, tm = _plain_forward(mine, x, zb), _plain_forward(mine, x, zm)
    (tj.mean() - (torch.logsumexp(tm, 0) - math.log(tm.shape[0]))).backward()
    torch.testing.assert_close(za.grad, zb.grad)
    for a, b in zip(new, [p.grad for p in mine.parameters()], strict=True):
        torch.testing.assert_close(a, b)
    # detach=True: the same scores and the same gradient to z, none to T's parameters
    mine.zero_grad()
    zc = z.clone().requires_grad_(True)
    hx = mine.x_part(x).detach()
    scores = mine.from_x_part(hx, zc, detach=True)
    scores.sum().backward()
    assert all(p.grad is None for p in mine.parameters())
    zd = z.clone().requires_grad_(True)
    plain = _plain_forward(mine, x, zd)
    torch.testing.assert_close(scores, plain)
    torch.testing.assert_close(zc.grad, torch.autograd.grad(plain.sum(), zd)[0])


def _conditional_draw(x, g):
    """Fresh z′ ~ p(z | x) of `_data`'s z: NePO's marginal a′ ~ π(·|o)."""
    return torch.tanh(x[:, : 2] + 0.5 * torch.randn(x.shape[0], 2, generator=g))


@pytest.mark.parametrize("marginal", ["shuffled", "conditional"])
def test_training_grads_equal_autograd_of_training_loss(marginal):
    torch.manual_seed(1)
    x, z, g = _data(n=512)
    zm = shuffled(z, g) if marginal == "shuffled" else _conditional_draw(x, g)
    # float64: the two paths sum in different orders, and float32 rounding alone had one
    # entry of 32 off by 5e-4 relative on one machine, where a formula error is O(1)
    x, z, zm = x.double(), z.double(), zm.double()
    a, b = MINE(9, 2, hidden=32).double(), MINE(9, 2, hidden=32).double()
    b.load_state_dict(a.state_dict())
    for _ in range(3):  # first call sets the EMA, later ones move it
        grads = a.training_grads(x, z, zm)
        b.zero_grad()
        _plain_training_loss(b, x, z, zm).backward()
        torch.testing.assert_close(a.ema, b.ema)
        for got, (name, p) in zip(grads, b.named_parameters(), strict=True):
            assert got.shape == p.shape, name
            torch.testing.assert_close(got, p.grad, rtol=1e-9, atol=1e-12)


def _conditional_sampler(x):
    return lambda rows, g: _conditional_draw(x[rows], g)


@pytest.mark.parametrize("marginal", ["shuffled", "conditional"])
def test_train_mine_matches_the_plain_loop(marginal):
    # SGD, not Adam: Adam's m/√v turns a rounding-level difference in a near-zero
    # gradient component into a full step, which would hide what is compared here
    x, z, _ = _data(n=1100)  # 3 minibatches of 512 per epoch, the last one of 76
    sampler = None if marginal == "shuffled" else _conditional_sampler(x)
    runs = []
    for fast in (True, False):
        torch.manual_seed(2)
        mine = MINE(9, 2, hidden=32)
        opt = torch.optim.SGD(mine.parameters(), lr=0.1)
        g = torch.Generator().manual_seed(3)
        if fast:
            bounds = train_mine(mine, opt, x, z, 5, 512, g, sample_marginal=sampler)
        else:
            bounds = _plain_train_mine(mine, opt, x, z, 5, 512, g, sampler)
        runs.append((bounds, [p.detach().clone() for p in mine.parameters()], mine.ema))
    (fb, fp, fe), (pb, pp, pe) = runs
    assert len(fb) == len(pb) == 15
    assert fb == pytest.approx(pb, abs=1e-6)  # |bound| ~ 1e-2: float32 rounding
    torch.testing.assert_close(fe, pe)
    for a, b in zip(fp, pp, strict=True):
        torch.testing.assert_close(a, b)
    # log_epochs=1: the same training, only the last epoch's bounds
    torch.manual_seed(2)
    mine = MINE(9, 2, hidden=32)
    last = train_mine(mine, torch.optim.SGD(mine.parameters(), lr=0.1), x, z, 5, 512,
                      torch.Generator().manual_seed(3), log_epochs=1, sample_marginal=sampler)
    assert last == pytest.approx(fb[-3:], rel=1e-6)


@pytest.mark.parametrize("marginal", ["shuffled", "conditional"])
def test_estimate_mi_equals_the_plain_formula(marginal):
    torch.manual_seed(4)
    mine = MINE(9, 2, hidden=16)
    x, z, _ = _data()
    sampler = None if marginal == "shuffled" else _conditional_sampler(x)
    est = estimate_mi(mine, x, z, torch.Generator().manual_seed(5), sample_marginal=sampler)
    g = torch.Generator().manual_seed(5)
    with torch.no_grad():
        tj = _plain_forward(mine, x, z).mean()
        tm = torch.cat([_plain_forward(mine, x, shuffled(z, g) if sampler is None
                                       else _conditional_draw(x, g)) for _ in range(4)])
        ref = (tj - (torch.logsumexp(tm, 0) - math.log(tm.shape[0]))).item()
    assert est == pytest.approx(ref, rel=1e-5, abs=1e-6)


# ---- the conditional MI of eq. 6.4, through CrossEmpowerment -----------------------
# o ~ N(0, I_6); the acting policy is the Gaussian raw = f(o) + σ·ε (f linear, each
# action's f with std 0.6, σ = 0.3), a = tanh(raw); SA_j = g(o) + c·(raw_0 − f_0(o)) + s·ξ
# (g linear with std 0.5, s = 0.2). Given o, raw_0 and SA_j are jointly Gaussian, and tanh
# is a bijection, so I(a; SA_j | o) = ½ log(1 + c²σ²/s²): 0 for c = 0 (case A, SA_j ⟂ a | o)
# and ½ log 4 = 0.693 for cσ = √3·s (case B). I(a; o) = 2 · ½ log(1 + 0.6²/0.3²) = log 5
# = 1.609: what the shuffled marginal adds. Production settings (NePOConfig defaults:
# hidden 128, Adam 3e-4, each pair visited 5 times in minibatches of 512 drawn from a
# 16384-pair replay), 48 updates of 4096 pairs (1,920 MINE steps; a 3M-step NePO run
# takes about 30,000), then the estimate NePO logs ("mi": fresh pairs before T trains on
# them). Measured over seeds 0–2: case A −0.0004 to −0.0001 nats; case B 0.48–0.52 (16
# updates: 0.18–0.19, 96: 0.53–0.55, converging from below, as a lower bound does); the
# shuffled marginal on case A 1.48 (the bias of I(a; o)). About 3.5 s per run.
OBS, ACT, SIGMA, NOISE = 6, 2, 0.3, 0.2
ROUNDS, PAIRS = 48, 4096


def _empowerment_pairs(n, c, g, f, w):
    o = torch.randn(n, OBS, generator=g)
    mean = o @ f
    eps = torch.randn(n, ACT, generator=g)
    raw = mean + SIGMA * eps
    sa = o @ w + c * (raw[:, 0] - mean[:, 0]) + NOISE * torch.randn(n, generator=g)
    return {"obs": o.numpy(), "raw": raw.numpy(), "eps": eps.numpy(), "mean": mean.numpy(),
            "std": torch.full((n, ACT), SIGMA).numpy(), "sa": sa.numpy()}


def _nepo_estimate(c: float, seed: int = 0, marginal: str = "conditional") -> float:
    g = torch.Generator().manual_seed(seed)
    torch.manual_seed(seed)
    f = torch.randn(OBS, ACT, generator=g)
    f = 0.6 * f / f.norm(dim=0)
    w = torch.randn(OBS, generator=g)
    w = 0.5 * w / w.norm()
    ce = CrossEmpowerment(OBS, ACT, NePOConfig(marginal=marginal),
                          torch.Generator().manual_seed(seed + 1))
    for _ in range(ROUNDS):
        ce.add([_empowerment_pairs(PAIRS, c, g, f, w)])
        ce.train()
    ce.add([_empowerment_pairs(8192, c, g, f, w)])
    return ce.train()["mi"]


def test_nepo_mi_is_zero_when_neighbour_sa_ignores_the_action_given_o():
    """Case A: truth 0 (measured ≈ −0.0005)."""
    assert abs(_nepo_estimate(0.0)) < 0.05


def test_shuffled_marginal_measures_how_o_predicts_the_action():
    """Case A under the ablation's shuffled marginals (`NePOConfig.marginal`): ≈ I(a; o) =
    1.609 (measured 1.48), not 0. o predicts the action well, so case A tells the
    conditional MI from I(a; o, SA)."""
    assert _nepo_estimate(0.0, marginal="shuffled") > 1.0


class _LinearPolicy:
    """The acting policy of `_empowerment_pairs`: raw ~ N(o f, SIGMA²)."""

    def __init__(self, f: torch.Tensor) -> None:
        self.f = f

    def distribution(self, obs: torch.Tensor) -> SquashedGaussian:
        return SquashedGaussian(obs @ self.f, torch.full((ACT,), math.log(SIGMA)))


def _policy_acting_as(f: torch.Tensor) -> _LinearPolicy:
    return _LinearPolicy(f)


def test_the_policy_term_uses_the_configured_marginal():
    """The policy's bound pairs each action with a fresh a' ~ pi(.|o) (conditional) or with
    another pair's action (shuffled): on case A's data with T fitted to the shuffled
    marginal, the shuffled bound is large, the conditional one near 0."""
    g = torch.Generator().manual_seed(3)
    f = torch.randn(OBS, ACT, generator=g)
    f = 0.6 * f / f.norm(dim=0)
    w = torch.randn(OBS, generator=g)
    w = 0.5 * w / w.norm()
    ce = CrossEmpowerment(OBS, ACT, NePOConfig(marginal="shuffled"),
                          torch.Generator().manual_seed(4))
    for _ in range(ROUNDS):
        ce.add([_empowerment_pairs(PAIRS, 0.0, g, f, w)])
        ce.train()
    policy = _policy_acting_as(f)
    with torch.no_grad():
        shuffled_bound = ce.mi_bound(policy).item()
        ce.cfg = NePOConfig(marginal="conditional")
        conditional_bound = ce.mi_bound(policy).item()
    # a' and a are alike given o in case A: E T(joint) − log E exp T(a') ≤ 0 by Jensen
    assert shuffled_bound > 1.0 and conditional_bound < 0.05


def test_nepo_mi_detects_neighbour_sa_that_depends_on_the_action():
    """Case B: truth ½ log 4 = 0.693 nats; a DV lower bound from a finite fit stays below
    it (measured 0.48–0.52)."""
    truth = 0.5 * math.log(1 + 3.0)
    est = _nepo_estimate(math.sqrt(3.0) * NOISE / SIGMA)
    assert 0.2 <= est <= truth + 0.05


def test_acting_policy_sampler_draws_from_the_stored_gaussian():
    """a′ = tanh(mean + std·ε′) per row, new noise on every call."""
    n = 20000
    mean = torch.linspace(-1, 1, n).unsqueeze(1).repeat(1, 2)
    std = torch.full((n, 2), 0.3)
    sample = acting_policy_sampler({"mean": mean, "std": std})
    g = torch.Generator().manual_seed(0)
    rows = torch.arange(n)
    a, b = sample(rows, g), sample(rows, g)
    assert not torch.equal(a, b)
    u = torch.atanh(a.clamp(-1 + 1e-6, 1 - 1e-6))
    assert (u - mean).mean().abs() < 0.01 and (u - mean).std() == pytest.approx(0.3, rel=0.02)
    sub = sample(rows[:5], g)
    assert sub.shape == (5, 2)


def test_replay_without_the_acting_gaussian_is_not_resumed():
    """A checkpoint's replay from before pairs stored (mean, std) cannot give the
    conditional marginal: it is dropped (MINE and its optimiser are kept)."""
    ce = CrossEmpowerment(OBS, ACT, NePOConfig())
    g = torch.Generator().manual_seed(0)
    pairs = _empowerment_pairs(8, 0.0, g, torch.ones(OBS, ACT), torch.ones(OBS))
    ce.add([pairs])
    state = ce.state_dict()
    fresh = CrossEmpowerment(OBS, ACT, NePOConfig())
    fresh.load_state_dict(state)
    assert set(fresh.replay) == set(pairs)
    old = {**state, "replay": {k: v for k, v in state["replay"].items()
                               if k not in ("mean", "std")}}
    fresh.load_state_dict(old)
    assert fresh.replay == {}
    with pytest.raises(ValueError, match="fields"):
        fresh.add([{k: v for k, v in pairs.items() if k != "std"}])


def test_nepo_visits_each_pair_mine_epochs_times_on_average():
    """Each update takes ceil(5 · fresh / 512) MINE steps on the whole replay (not five
    passes over it): 2,000 fresh pairs give 20 steps, the next 2,000 another 20, although
    the replay then holds 4,000; every minibatch is 512 pairs from the replay."""
    g = torch.Generator().manual_seed(0)
    f, w = torch.randn(OBS, ACT, generator=g), torch.randn(OBS, generator=g)
    ce = CrossEmpowerment(OBS, ACT, NePOConfig(), torch.Generator().manual_seed(1))
    first = next(ce.mine.parameters())
    for expected in (20, 40):
        ce.add([_empowerment_pairs(2000, 1.0, g, f, w)])
        ce.train()
        assert int(ce.optimizer.state[first]["step"]) == expected
    assert ce.replay["sa"].shape[0] == 4000
