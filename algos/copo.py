"""CoPO (Peng et al. 2021): the local coordination factor (LCF) φ, the coordinated
advantage and the LCF meta-gradient update. (The neighbourhood and global rewards come
from the env's per-agent neighbour lists; the drive collector averages them.)

φ ∈ [−1, 1] is an angle in units of π/2 ("angle" mode): φ = 0 is selfish, φ = 1 cares
only about the neighbours, φ = −1 about their loss. The coordinated advantage is
cos(φπ/2)·A_ego + sin(φπ/2)·A_nei.

Meta-gradient, first order, for one policy step θ' = θ + α ∇θ J_φ(θ) with the LCF
objective J_φ(θ) = mean_i log π_θ(a_i|o_i) · A_φ,i: the global objective after the step,
J_G(θ'), changes with φ as

    dJ_G/dφ_i ∝ (g · ∇θ log π_θ(a_i|o_i)) · ∂A_φ,i/∂φ_i,    g = ∇θ' J_G(θ'),

g the gradient of the *new* policy's surrogate with the global advantage, dotted with
the gradient of the *old* policy's log-probability per sample. ``grad_dots_per_sample``
computes these dots with one forward-mode pass (a Jacobian-vector product), not one
backward pass per sample; ``lcf_meta_update`` then ascends the resulting objective with
a reparameterised φ sample.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Mapping

import numpy as np
import torch
from torch import Tensor, nn
from torch.func import functional_call, jvp

from algos.ppo import minibatch_indices, normalize


def coordinated_advantage(adv_ego: Tensor, adv_nei: Tensor, phi: Tensor) -> Tensor:
    """cos(φπ/2)·A_ego + sin(φπ/2)·A_nei (CoPO's "angle" mode)."""
    angle = phi * (math.pi / 2.0)
    return torch.cos(angle) * adv_ego + torch.sin(angle) * adv_nei


class LCFDistribution(nn.Module):
    """φ ~ N(μ, σ²) clipped to [−1, 1]; one draw per agent per episode.

    μ = tanh(param), as the CoPO reference implementation parameterises the LCF mean
    (github:decisionforce/CoPO, ``copo_code/copo/torch_copo/algo_copo.py``, ``lcf_mean``):
    μ stays inside (−1, 1) however far Adam pushes the parameter, and near μ = 0, where
    it starts, the parameter moves μ one for one. σ is stored as log σ so it stays
    positive under Adam. Clipping the draws (not squashing them) follows CoPO; a
    reparameterised draw that lands outside [−1, 1] gets no gradient, which with
    σ ≈ 0.1 is rare unless μ approaches ±1.
    """

    def __init__(self, init_mean: float = 0.0, init_std: float = 0.1) -> None:
        super().__init__()
        if not -1.0 < init_mean < 1.0:
            raise ValueError(f"the LCF mean must lie in (-1, 1), got {init_mean}")
        self.mean_param = nn.Parameter(torch.tensor(math.atanh(float(init_mean))))
        self.log_std = nn.Parameter(torch.tensor(math.log(init_std)))

    @property
    def mean(self) -> Tensor:
        """μ = tanh(param) ∈ (−1, 1)."""
        return torch.tanh(self.mean_param)

    @property
    def std(self) -> Tensor:
        """σ."""
        return self.log_std.exp()

    def params(self) -> tuple[float, float]:
        """(μ, σ) as plain floats: what the rollout processes and evaluation are sent."""
        return float(self.mean.detach()), float(self.std.detach())

    def rsample(self, n: int, generator: torch.Generator | None = None) -> Tensor:
        """n reparameterised draws μ + σ·ε, clipped; differentiable in μ and σ."""
        eps = torch.randn(n, generator=generator)
        return torch.clamp(self.mean + self.std * eps, -1.0, 1.0)

    @torch.no_grad()
    def sample(self, n: int, generator: torch.Generator | None = None) -> Tensor:
        """n draws without gradient, for assigning φ to new agents."""
        return self.rsample(n, generator)


def lcf_input(phi: Tensor | np.ndarray | float) -> Tensor | np.ndarray | float:
    """What the CoPO actor observes of its LCF: (φ + 1) / 2 ∈ [0, 1], the column the
    CoPO reference implementation appends to every observation
    (``copo_code/copo/torch_copo/utils/env_wrappers.py``, ``LCFEnv._add_lcf``)."""
    return (phi + 1.0) / 2.0


def grad_dots_per_sample(
    log_prob_fn: Callable[[Mapping[str, Tensor]], Tensor],
    params: Mapping[str, Tensor],
    direction: Mapping[str, Tensor],
) -> Tensor:
    """c_i = direction · ∇_params log_prob_i for every sample i, via one Jacobian-vector
    product. ``log_prob_fn(params)`` returns the per-sample log-probabilities (batch,)
    of the stored actions under ``params`` (the old policy's), ``direction`` is g (same
    keys and shapes as ``params``)."""
    keys = list(direction)
    primals = {k: params[k].detach() for k in keys}
    tangents = {k: direction[k].detach() for k in keys}
    with warnings.catch_warnings():
        # torch's first forward-mode call scripts its JVP decompositions and warns that
        # torch.jit.script is deprecated: torch-internal, nothing for the caller to do.
        warnings.filterwarnings("ignore", message=".*torch.jit.script.*deprecated")
        _, dots = jvp(lambda p: log_prob_fn(p), (primals,), (tangents,))
    return dots.detach()


class _LogProb(nn.Module):
    """Wraps an actor so ``functional_call`` can evaluate log π(raw | obs) under any
    parameter values (it only calls ``forward``)."""

    def __init__(self, policy: nn.Module) -> None:
        super().__init__()
        self.policy = policy

    def forward(self, obs: Tensor, raw: Tensor) -> Tensor:
        return self.policy.distribution(obs).log_prob(raw)


def policy_log_prob_fn(
    policy: nn.Module, obs: Tensor, raw: Tensor
) -> Callable[[Mapping[str, Tensor]], Tensor]:
    """``log_prob_fn`` for ``grad_dots_per_sample`` over an ``ActorCritic``: parameter
    names are the policy's own (``policy.named_parameters()``); missing names keep the
    module's current values."""
    wrapper = _LogProb(policy)

    def fn(params: Mapping[str, Tensor]) -> Tensor:
        named = {f"policy.{k}": v for k, v in params.items()}
        return functional_call(wrapper, named, (obs, raw), strict=False)

    return fn


def lcf_meta_loss(
    lcf: LCFDistribution,
    adv_ego: Tensor,
    adv_nei: Tensor,
    grad_dots: Tensor,
    generator: torch.Generator | None = None,
) -> Tensor:
    """−mean_i c_i · A_φi with φ_i a fresh reparameterised draw per sample; its gradient
    in (μ, log σ) is minus the first-order meta-gradient of the global objective."""
    phi = lcf.rsample(adv_ego.shape[0], generator)
    adv = coordinated_advantage(adv_ego.detach(), adv_nei.detach(), phi)
    return -(grad_dots.detach() * adv).mean()


def lcf_meta_update(
    lcf: LCFDistribution,
    optimizer: torch.optim.Optimizer,
    adv_ego: Tensor,
    adv_nei: Tensor,
    grad_dots: Tensor,
    passes: int = 5,
    generator: torch.Generator | None = None,
    *,
    minibatch_size: int | None = None,
) -> list[float]:
    """CoPO's LCF step: ``passes`` passes over the batch in shuffled minibatches of
    ``minibatch_size`` rows (None: the whole batch, one step per pass), one optimiser
    step on ``lcf_meta_loss`` per minibatch; returns the loss of each step.

    This is the schedule of the CoPO reference implementation
    (``copo_code/copo/torch_copo/algo_copo.py``, ``CoPOTrainer.training_step``):
    ``lcf_num_iters`` = 5 passes over the training batch, minibatches of
    ``lcf_sgd_minibatch_size`` (default: PPO's ``sgd_minibatch_size``), Adam at
    ``lcf_lr`` = 1e-4. So the LCF takes as many steps per update as PPO does; five steps
    in all would leave μ almost where it started (Adam moves about lr per step)."""
    n = adv_ego.shape[0]
    size = n if minibatch_size is None else minibatch_size
    losses: list[float] = []
    for idx in minibatch_indices(n, size, passes, generator):
        loss = lcf_meta_loss(lcf, adv_ego[idx], adv_nei[idx], grad_dots[idx], generator)
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
        losses.append(loss.item())
    return losses


def global_surrogate_grad(
    policy: nn.Module,
    obs: Tensor,
    raw: Tensor,
    old_log_prob: Tensor,
    adv_global: Tensor,
) -> dict[str, Tensor]:
    """g = ∇θ' mean(π_θ'(a|o)/π_old(a|o) · A_G) at the policy's current (new)
    parameters, keyed by parameter name; only parameters the surrogate depends on (the
    actor's) are returned."""
    named = [(k, p) for k, p in policy.named_parameters() if p.requires_grad]
    log_prob = policy.distribution(obs).log_prob(raw)
    surrogate = (torch.exp(log_prob - old_log_prob.detach()) * adv_global.detach()).mean()
    grads = torch.autograd.grad(surrogate, [p for _, p in named], allow_unused=True)
    return {k: g for (k, _), g in zip(named, grads, strict=True) if g is not None}


def lcf_grad_dots(
    policy: nn.Module,
    old_params: Mapping[str, Tensor],
    obs: Tensor,
    raw: Tensor,
    old_log_prob: Tensor,
    adv_global: Tensor,
) -> Tensor:
    """The per-sample c_i for ``lcf_meta_update``, after the PPO step: g from the
    policy's current (new) parameters, dotted with ∇ log π under ``old_params`` (a
    snapshot such as ``{k: v.clone() for k, v in policy.named_parameters()}`` taken
    before the PPO step)."""
    g = global_surrogate_grad(policy, obs, raw, old_log_prob, adv_global)
    return grad_dots_per_sample(policy_log_prob_fn(policy, obs, raw), old_params, g)


# ---- the forms of the LCF meta-gradient: cross-fitted, and the reference implementation's ----
LCF_GRADIENTS = ("cross-fit", "per-sample", "reference")


def lcf_cross_fit_dots(
    policy: nn.Module,
    old_params: Mapping[str, Tensor],
    obs: Tensor,
    raw: Tensor,
    old_log_prob: Tensor,
    adv_global: Tensor,
    fold: Tensor,
) -> Tensor:
    """``lcf_grad_dots`` with g taken on the other fold: rows of fold 0 are dotted with the
    global surrogate's gradient on fold 1's rows, and the other way round. ``fold`` (bool,
    per row) splits by agent, so no row's c_i holds its own term g_i·∇log π_i, nor its
    own trajectory's: that term is positive wherever the global and the neighbours'
    advantages agree on a row, and so pushes φ up whether or not a step toward the
    neighbours improves the global objective anywhere else (an in-sample bias). A batch
    whose agents all fall in one fold (a single agent life) has no other fold: it gets
    ``lcf_grad_dots``' dots, g from its own rows.

    As in ``lcf_grad_dots``, g is the gradient of the unclipped global surrogate (the
    reference clips it: ``lcf_reference_update``)."""
    if fold.all() or not fold.any():
        return lcf_grad_dots(policy, old_params, obs, raw, old_log_prob, adv_global)
    dots = obs.new_zeros(obs.shape[0])
    for side in (False, True):
        here, there = fold == side, fold != side
        g = global_surrogate_grad(policy, obs[there], raw[there], old_log_prob[there],
                                  adv_global[there])
        dots[here] = grad_dots_per_sample(policy_log_prob_fn(policy, obs[here], raw[here]),
                                          old_params, g)
    return dots


def _mean_log_prob_grad(policy: nn.Module, params: Mapping[str, Tensor], obs: Tensor,
                        raw: Tensor) -> dict[str, Tensor]:
    """∇ of mean_i log π(raw_i | obs_i) at ``params`` (the old policy's), by name."""
    names = [k for k, p in policy.named_parameters() if p.requires_grad]
    primals = {k: params[k].detach().requires_grad_(True) for k in names}
    fn = policy_log_prob_fn(policy, obs, raw)
    grads = torch.autograd.grad(fn(primals).mean(), list(primals.values()), allow_unused=True)
    return {k: g for k, g in zip(names, grads, strict=True) if g is not None}


def _clipped_global_loss_grad(policy: nn.Module, obs: Tensor, raw: Tensor,
                              old_log_prob: Tensor, adv_global: Tensor,
                              clip: float) -> dict[str, Tensor]:
    """∇ at the current (new) parameters of PPO's clipped surrogate *loss* on the global
    advantage, −mean min(ρ·A_G, clip(ρ, 1 ± ε)·A_G), by name."""
    named = [(k, p) for k, p in policy.named_parameters() if p.requires_grad]
    ratio = torch.exp(policy.distribution(obs).log_prob(raw) - old_log_prob.detach())
    adv = adv_global.detach()
    loss = -torch.min(ratio * adv, torch.clamp(ratio, 1.0 - clip, 1.0 + clip) * adv).mean()
    grads = torch.autograd.grad(loss, [p for _, p in named], allow_unused=True)
    return {k: g for (k, _), g in zip(named, grads, strict=True) if g is not None}


def lcf_reference_update(
    lcf: LCFDistribution,
    optimizer: torch.optim.Optimizer,
    policy: nn.Module,
    old_params: Mapping[str, Tensor],
    batch: Mapping[str, Tensor],
    *,
    clip: float = 0.2,
    passes: int = 5,
    minibatch_size: int = 512,
    generator: torch.Generator | None = None,
) -> list[float]:
    """The LCF step of the CoPO reference implementation (``CoPOPolicy.meta_update`` in
    ``copo_code/copo/torch_copo/algo_copo.py``), after the PPO step. Per minibatch:

        grad_value = ∇θ' L_G(θ') · ∇θ mean log π_θ(a|o),
        loss       = grad_value · mean (A_φ − m) / s,

    L_G the clipped surrogate loss on the batch-standardised global advantage at the new
    parameters θ', θ the parameters that acted, A_φ = cos(φπ/2)·A_ego + sin(φπ/2)·A_nei
    of the raw advantages with φ a fresh reparameterised draw per row, and m, s the batch
    mean and std of the coordinated advantage the PPO step used (each row's own φ). One
    Adam step per minibatch, ``passes`` passes. ``batch`` holds ``obs``, ``raw``,
    ``log_prob``, ``adv_ego``, ``adv_nei``, ``adv_global`` and ``phi`` (rows).

    The two gradients are of minibatch *means*, so grad_value is a scalar and the loss
    has no per-row product c_i·A_φ,i (``lcf_meta_update``'s per-sample form): that form
    contains each row's own term, whose gradient on a row raises its own log-probability,
    so rows where the global and the neighbours' advantages agree push φ up whether or not
    a step toward the neighbours helps the global objective elsewhere. Returns the loss
    of each step."""
    adv_g = normalize(batch["adv_global"])
    used = coordinated_advantage(batch["adv_ego"], batch["adv_nei"], batch["phi"])
    m = used.mean()
    s = torch.clamp(used.std(), min=1e-4) if used.numel() > 1 else torch.ones(())
    losses: list[float] = []
    n = adv_g.shape[0]
    for idx in minibatch_indices(n, minibatch_size, passes, generator):
        obs, raw = batch["obs"][idx], batch["raw"][idx]
        new = _clipped_global_loss_grad(policy, obs, raw, batch["log_prob"][idx], adv_g[idx],
                                        clip)
        old = _mean_log_prob_grad(policy, old_params, obs, raw)
        grad_value = sum((new[k] * old[k]).sum() for k in new if k in old)
        phi = lcf.rsample(idx.numel(), generator)
        adv = coordinated_advantage(batch["adv_ego"][idx], batch["adv_nei"][idx], phi)
        loss = grad_value.detach() * ((adv - m) / s).mean()
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
        losses.append(loss.item())
    return losses
