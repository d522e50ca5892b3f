"""MINE: mutual information neural estimation (Belghazi et al. 2018).

The statistics network T(x, z) gives the Donsker–Varadhan lower bound

    I ≥ mean T(x, z) − log mean exp T(x, z̃),

joint pairs in the first term, reference pairs (x, z̃) in the second. Which reference
fixes which information is measured:

- z̃ = z shuffled across the batch (the default): samples of p(x)·p(z), the bound targets
  I(X; Z).
- z̃ drawn afresh from each pair's own conditional p(z | c), where x = (c, y) (a
  ``MarginalSampler``): samples of p(c)·p(y | c)·p(z | c), the bound targets the
  conditional I(Z; Y | C). NePO uses this: x = (o_i, SA_j(t+H)), z = a_i, c = o_i and
  z̃ = a′ ~ π(·|o_i), so it measures I(a_i; SA_j | o_i) of eq. 6.4. A shuffled action
  would come from another observation, and the bound would be I(a_i; o_i, SA_j) =
  I(a_i; o_i) + I(a_i; SA_j | o_i): mostly how well o_i predicts the action.

Training uses the bias-corrected gradient: the minibatch estimate of the denominator
E[exp T] is replaced by an exponential moving average, because the gradient of
log(minibatch mean) is biased for small batches.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import torch
import torch.nn.functional as F
from torch import Tensor, nn

MarginalSampler = Callable[[Tensor, "torch.Generator | None"], Tensor]
"""``sample(rows, generator)``: reference z̃ for the buffer's pairs at index ``rows``, one
fresh draw from each pair's own conditional p(z | c) per call (new noise from
``generator``), so the DV bound measures the conditional MI given c."""


def shuffled(z: Tensor, generator: torch.Generator | None = None) -> Tensor:
    """``z`` with its rows permuted: samples of the marginal paired with unrelated x."""
    return z[torch.randperm(z.shape[0], generator=generator)]


class MINE(nn.Module):
    """Statistics network T(x, z): a two-layer MLP with LeakyReLU on [x, z].

    The first layer is linear, so W·[x, z] + b = (W_x·x + b) + W_z·z: the joint pair
    (x, z) and the marginal pair (x, z̃) share the x half, which holds almost all of the
    layer's work (x is the observation, z a 2-D action). ``pair_scores`` computes it once
    for both; ``forward`` is the plain definition (equal up to float rounding)."""

    def __init__(self, x_dim: int, z_dim: int, hidden: int = 128, ema_rate: float = 0.01):
        super().__init__()
        self.x_dim = x_dim
        self.net = nn.Sequential(
            nn.Linear(x_dim + z_dim, hidden), nn.LeakyReLU(), nn.Linear(hidden, 1)
        )
        self.ema_rate = ema_rate
        # A buffer, so checkpoints resume with the same bias correction; NaN = unset.
        self.register_buffer("ema", torch.tensor(float("nan")))

    def forward(self, x: Tensor, z: Tensor) -> Tensor:
        """T(x, z), shape (batch,)."""
        return self.net(torch.cat([x, z], dim=-1)).squeeze(-1)

    def x_part(self, x: Tensor) -> Tensor:
        """W_x·x + b of the first layer, (batch, hidden): the half of T shared by every
        pair with this x."""
        first = self.net[0]
        return F.linear(x, first.weight[:, : self.x_dim], first.bias)

    def from_x_part(self, hx: Tensor, z: Tensor, detach: bool = False) -> Tensor:
        """T(x, z) from ``x_part(x)``, shape (batch,). ``detach``: no gradient to T's
        parameters (gradients still reach z), for the policy's MI term."""
        first, act, last = self.net
        w_z, w_out, b_out = first.weight[:, self.x_dim :], last.weight, last.bias
        if detach:
            w_z, w_out, b_out = w_z.detach(), w_out.detach(), b_out.detach()
        h = act(hx + F.linear(z, w_z))
        return F.linear(h, w_out, b_out).squeeze(-1)

    def pair_scores(self, x: Tensor, z: Tensor, z_marginal: Tensor) -> tuple[Tensor, Tensor]:
        """(T(x, z), T(x, z_marginal)) with the x half of the first layer computed once."""
        hx = self.x_part(x)
        return self.from_x_part(hx, z), self.from_x_part(hx, z_marginal)

    @staticmethod
    def dv_bound(t_joint: Tensor, t_marg: Tensor) -> Tensor:
        """mean T(joint) − log mean exp T(marginal); logsumexp keeps it finite."""
        log_mean_exp = torch.logsumexp(t_marg, 0) - math.log(t_marg.shape[0])
        return t_joint.mean() - log_mean_exp

    def lower_bound(self, x: Tensor, z: Tensor, z_marginal: Tensor) -> Tensor:
        """Donsker–Varadhan bound on a batch (differentiable in x, z and T's
        parameters); logsumexp keeps the second term finite for large T."""
        return self.dv_bound(*self.pair_scores(x, z, z_marginal))

    @torch.no_grad()
    def training_grads(self, x: Tensor, z: Tensor, z_marginal: Tensor) -> list[Tensor]:
        """The gradients of the bias-corrected loss −(mean T(x, z) − mean exp T(x, z̃) / ema),
        after updating the moving average ``ema`` of mean exp T(x, z̃) (detached), in the
        order of ``parameters()``, written out for this two-layer net: about 20 tensor ops
        instead of some 60 plus autograd's bookkeeping, the larger part of a 512-pair
        step's cost. The joint and marginal pairs are stacked and share the x half of the
        first layer. (``tests/core/test_mine.py`` checks them against autograd on the plain
        loss.)"""
        first, act, last = self.net
        w_z, w_out = first.weight[:, self.x_dim :], last.weight[0]
        zs = torch.stack([z, z_marginal])  # (2, B, z_dim)
        h = self.x_part(x) + torch.matmul(zs, w_z.t())  # (2, B, hidden)
        a = act(h)
        t = torch.matmul(a, w_out) + last.bias  # (2, B): T joint, T marginal
        exp_marg_each = torch.exp(t[1])
        exp_marg = exp_marg_each.mean()
        if torch.isnan(self.ema):
            self.ema.copy_(exp_marg)
        else:
            self.ema.mul_(1.0 - self.ema_rate).add_(self.ema_rate * exp_marg)
        b = t.shape[1]
        # d loss / d T: −1/B for each joint pair, exp T / (B · ema) for each marginal one
        g = torch.stack([torch.full_like(t[0], -1.0 / b), exp_marg_each / (b * self.ema)])
        da = g.unsqueeze(-1) * w_out  # (2, B, hidden)
        # LeakyReLU's backward as autograd runs it (torch.where is far slower on CPU)
        dh = torch.ops.aten.leaky_relu_backward(da, h, act.negative_slope, False)
        dh_x = dh[0] + dh[1]
        d_w1z = (zs.reshape(2 * b, -1).t() @ dh.reshape(2 * b, -1)).t()  # skinny: (2, H)ᵀ
        d_w1 = torch.cat([dh_x.t() @ x, d_w1z], dim=1)
        d_b1 = dh_x.sum(0)
        d_w2 = (g.reshape(1, -1) @ a.reshape(2 * b, -1))
        d_b2 = g.sum().reshape(1)
        return [d_w1, d_b1, d_w2, d_b2]

def _mine_step(mine: MINE, optimizer: torch.optim.Optimizer, xb: Tensor, zb: Tensor,
               zm: Tensor) -> None:
    """One Adam step on MINE's bias-corrected gradient, written out without autograd
    (``MINE.training_grads``)."""
    for p, grad in zip(mine.parameters(), mine.training_grads(xb, zb, zm), strict=True):
        p.grad = grad
    optimizer.step()


def _reference(zb: Tensor, rows: Tensor, generator: torch.Generator | None,
               sample_marginal: MarginalSampler | None) -> Tensor:
    """z̃ of a minibatch: fresh conditional draws for its ``rows``, or z shuffled within it."""
    if sample_marginal is None:
        return shuffled(zb, generator)
    return sample_marginal(rows, generator)


def train_mine(
    mine: MINE,
    optimizer: torch.optim.Optimizer,
    x: Tensor,
    z: Tensor,
    epochs: int = 5,
    minibatch_size: int = 512,
    generator: torch.Generator | None = None,
    log_epochs: int | None = None,
    sample_marginal: MarginalSampler | None = None,
) -> list[float]:
    """Fit T on a buffer of joint pairs (x[k], z[k]): ``epochs`` passes of minibatches
    of ``minibatch_size`` joint pairs, each against the same minibatch's x with reference
    z̃: ``sample_marginal`` of the minibatch's rows (fresh conditional draws every
    minibatch, so T never sees the same reference twice), or z shuffled within the
    minibatch without it. Returns the DV bound of every minibatch (after its step), for
    logging; with ``log_epochs`` only those of the last ``log_epochs`` epochs (the
    others are not computed: the training itself is the same)."""
    n = x.shape[0]
    if z.shape[0] != n:
        raise ValueError("x and z must hold the same number of pairs")
    mine.train()
    first_logged = 0 if log_epochs is None else epochs - log_epochs
    bounds: list[float] = []
    for epoch in range(epochs):
        perm = torch.randperm(n, generator=generator)
        # one gather per epoch; the minibatches are then contiguous slices of it
        xp, zp = x[perm], z[perm]
        for start in range(0, n, minibatch_size):
            xb, zb = xp[start : start + minibatch_size], zp[start : start + minibatch_size]
            if xb.shape[0] < 2:
                continue  # one pair gives no estimate of the marginal term
            zm = _reference(zb, perm[start : start + minibatch_size], generator,
                            sample_marginal)
            _mine_step(mine, optimizer, xb, zb, zm)
            if epoch >= first_logged:
                with torch.no_grad():
                    bounds.append(mine.lower_bound(xb, zb, zm).item())
    return bounds


def train_mine_sampled(
    mine: MINE,
    optimizer: torch.optim.Optimizer,
    x: Tensor,
    z: Tensor,
    steps: int,
    minibatch_size: int = 512,
    generator: torch.Generator | None = None,
    sample_marginal: MarginalSampler | None = None,
) -> list[float]:
    """Fit T with ``steps`` Adam steps, each on a minibatch of ``minibatch_size`` joint
    pairs drawn uniformly (without replacement within the minibatch) from the buffer,
    against reference z̃ as in ``train_mine``. A replay that keeps each pair for several
    updates uses this, so a pair is visited as often as ``epochs`` passes over its own
    batch would visit it, not ``epochs`` times per update it stays. Returns the DV bound
    of every minibatch (after its step)."""
    n = x.shape[0]
    if z.shape[0] != n:
        raise ValueError("x and z must hold the same number of pairs")
    if n < 2:
        return []  # one pair gives no estimate of the marginal term
    mine.train()
    size = min(minibatch_size, n)
    bounds: list[float] = []
    for _ in range(steps):
        rows = torch.randperm(n, generator=generator)[:size]
        xb, zb = x[rows], z[rows]
        zm = _reference(zb, rows, generator, sample_marginal)
        _mine_step(mine, optimizer, xb, zb, zm)
        with torch.no_grad():
            bounds.append(mine.lower_bound(xb, zb, zm).item())
    return bounds


@torch.no_grad()
def estimate_mi(
    mine: MINE,
    x: Tensor,
    z: Tensor,
    generator: torch.Generator | None = None,
    n_marginal: int = 4,
    sample_marginal: MarginalSampler | None = None,
) -> float:
    """DV estimate in nats over a whole set of pairs, pooling ``n_marginal`` reference
    sets for the second term to lower its variance: shuffles of z (I(X; Z)), or
    ``sample_marginal`` draws for all rows (the conditional MI, see the module
    docstring). Use pairs T was not trained on, or the estimate is biased upwards by
    over-fitting."""
    hx = mine.x_part(x)  # shared by the joint and all the reference pairs
    rows = torch.arange(x.shape[0])

    def reference() -> Tensor:
        if sample_marginal is None:
            return shuffled(z, generator)
        return sample_marginal(rows, generator)

    t_joint = mine.from_x_part(hx, z).mean()
    t_marg = torch.cat([mine.from_x_part(hx, reference()) for _ in range(n_marginal)])
    log_mean_exp = torch.logsumexp(t_marg, 0) - math.log(t_marg.shape[0])
    return (t_joint - log_mean_exp).item()
