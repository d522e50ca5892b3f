"""MINE: mutual information neural estimation (Belghazi et al. 2018).

The statistics network T(x, z) gives the Donsker–Varadhan lower bound

    I(X; Z) ≥ mean T(x, z) − log mean exp T(x, z̃),    z̃ = z shuffled across the batch,

joint pairs in the first term, product-of-marginals pairs in the second. For NePO, x is
(o_i, SA_j(t+H)) and z the action a_i, so shuffling the actions gives the marginal
pairs; with o_i inside x the bound targets the conditional I(a_i; SA_j | o_i) only
approximately (a shuffled action comes from another observation), as in the thesis.

Training uses the bias-corrected gradient: the minibatch estimate of the denominator
E[exp T] is replaced by an exponential moving average, because the gradient of
log(minibatch mean) is biased for small batches.
"""

from __future__ import annotations

import math

import torch
from torch import Tensor, nn


def shuffled(z: Tensor, generator: torch.Generator | None = None) -> Tensor:
    """``z`` with its rows permuted: samples of the marginal paired with unrelated x."""
    return z[torch.randperm(z.shape[0], generator=generator)]


class MINE(nn.Module):
    """Statistics network T(x, z): a two-layer MLP with LeakyReLU on [x, z]."""

    def __init__(self, x_dim: int, z_dim: int, hidden: int = 128, ema_rate: float = 0.01):
        super().__init__()
        self.net = nn.Sequential(
            nn.Linear(x_dim + z_dim, hidden), nn.LeakyReLU(), nn.Linear(hidden, 1)
        )
        self.ema_rate = ema_rate
        # A buffer, so checkpoints resume with the same bias correction; NaN = unset.
        self.register_buffer("ema", torch.tensor(float("nan")))

    def forward(self, x: Tensor, z: Tensor) -> Tensor:
        """T(x, z), shape (batch,)."""
        return self.net(torch.cat([x, z], dim=-1)).squeeze(-1)

    def lower_bound(self, x: Tensor, z: Tensor, z_marginal: Tensor) -> Tensor:
        """Donsker–Varadhan bound on a batch (differentiable in x, z and T's
        parameters); logsumexp keeps the second term finite for large T."""
        t_joint = self(x, z)
        t_marg = self(x, z_marginal)
        log_mean_exp = torch.logsumexp(t_marg, 0) - math.log(t_marg.shape[0])
        return t_joint.mean() - log_mean_exp

    def training_loss(self, x: Tensor, z: Tensor, z_marginal: Tensor) -> Tensor:
        """Loss whose gradient is MINE's bias-corrected gradient of −bound, and update
        the moving average of mean exp T on marginal pairs. The EMA is detached:
        otherwise every step's graph stays attached to it and memory grows without end."""
        t_joint = self(x, z)
        exp_marg = torch.exp(self(x, z_marginal)).mean()
        with torch.no_grad():
            if torch.isnan(self.ema):
                self.ema.copy_(exp_marg.detach())
            else:
                self.ema.mul_(1.0 - self.ema_rate).add_(self.ema_rate * exp_marg.detach())
        # d/dθ [mean exp T / ema] = ∇ mean exp T / ema ≈ ∇ log mean exp T, unbiased-ish.
        return -(t_joint.mean() - exp_marg / self.ema.clone())


def train_mine(
    mine: MINE,
    optimizer: torch.optim.Optimizer,
    x: Tensor,
    z: Tensor,
    epochs: int = 5,
    minibatch_size: int = 512,
    generator: torch.Generator | None = None,
) -> list[float]:
    """Fit T on a buffer of joint pairs (x[k], z[k]): ``epochs`` passes of minibatches
    of ``minibatch_size`` joint pairs, each against the same minibatch with z shuffled
    (the marginal pairs). Returns the DV bound of every minibatch, for logging."""
    n = x.shape[0]
    if z.shape[0] != n:
        raise ValueError("x and z must hold the same number of pairs")
    mine.train()
    bounds: list[float] = []
    for _ in range(epochs):
        perm = torch.randperm(n, generator=generator)
        for start in range(0, n, minibatch_size):
            idx = perm[start : start + minibatch_size]
            if idx.numel() < 2:
                continue  # a single pair has no other z to shuffle with
            xb, zb = x[idx], z[idx]
            zm = shuffled(zb, generator)
            loss = mine.training_loss(xb, zb, zm)
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            optimizer.step()
            with torch.no_grad():
                bounds.append(mine.lower_bound(xb, zb, zm).item())
    return bounds


@torch.no_grad()
def estimate_mi(
    mine: MINE,
    x: Tensor,
    z: Tensor,
    generator: torch.Generator | None = None,
    n_shuffles: int = 4,
) -> float:
    """DV estimate of I(X; Z) in nats over a whole set of pairs, pooling
    ``n_shuffles`` permutations for the marginal term to lower its variance. Use pairs
    T was not trained on, or the estimate is biased upwards by over-fitting."""
    t_joint = mine(x, z).mean()
    t_marg = torch.cat([mine(x, shuffled(z, generator)) for _ in range(n_shuffles)])
    log_mean_exp = torch.logsumexp(t_marg, 0) - math.log(t_marg.shape[0])
    return (t_joint - log_mean_exp).item()


def mi_lower_bound(
    mine: MINE, x: Tensor, z: Tensor, generator: torch.Generator | None = None
) -> Tensor:
    """Differentiable DV bound for a policy update: gradients flow through z (e.g. the
    reparameterised actions) to whatever produced it. It also fills T's .grad; only
    step the policy's optimiser (``train_mine`` zeroes T's gradients before use)."""
    return mine.lower_bound(x, z, shuffled(z, generator))
