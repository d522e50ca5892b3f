"""PPO's losses (clipped surrogate, clipped value loss, entropy bonus, adaptive KL penalty)
and minibatching.

Every loss here is a quantity to *minimise*, averaged over the minibatch.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass

import torch
from torch import Tensor


@dataclass
class PPOConfig:
    """PPO hyper-parameters; defaults are CoPO's IPPO settings."""

    clip: float = 0.2
    """Clip range ε of the probability ratio in the surrogate objective."""
    gae_lambda: float = 0.95
    """λ of GAE(λ): bias/variance trade-off of the advantage estimate."""
    gamma: float = 0.99
    """Discount factor γ of the individual (and neighbourhood) returns."""
    lr: float = 3e-4
    """Adam learning rate of the policy and value networks."""
    minibatch_size: int = 512
    """Transitions per SGD minibatch."""
    epochs: int = 5
    """SGD passes over each training batch."""
    value_clip: float = 10.0
    """Clip range of the value change per update, in return units (RLlib's vf_clip_param);
    absolute rather than 0.2 because driving returns are tens to hundreds."""
    value_coef: float = 0.5
    """Weight of the value loss in the total loss."""
    entropy_coef: float = 0.0
    """Weight of the entropy bonus (CoPO's IPPO uses none; raise it to explore more)."""
    max_grad_norm: float = 0.5
    """Gradient-norm clip applied before each optimiser step, to each group of
    ``grad_clip`` (0 or less: no clip)."""
    grad_clip: str = "separate"
    """separate: the actor's parameters (everything but ``policy.critic``) and the critic's
    are clipped to ``max_grad_norm`` apart, so the value loss, whose scale is the returns'
    (hundreds here: rewards are not normalised), cannot shrink the actor's step by a factor
    that changes from minibatch to minibatch | joint: one norm over all parameters
    (CleanRL's, which normalises rewards first)."""
    normalize_advantages: bool = True
    """Standardise advantages per minibatch (mean 0, std 1) before the surrogate."""
    kl_coef: float = 0.0
    """Initial coefficient β of an adaptive KL(old‖new) penalty β·KL added to the loss (the
    CoPO reference's RLlib PPO: 0.2); 0: no penalty. After each update β is adapted to
    ``kl_target`` by `adapt_kl_coef`."""
    kl_target: float = 0.01
    """The KL per update the adaptive penalty steers to (RLlib's kl_target)."""
    precision: str = "fp32"
    """fp32 | bf16: the minibatches' forward (and so their backward) under bfloat16
    autocast on the CPU: the hidden layers multiply in bfloat16, the output layers, the
    losses, the gradients and Adam stay float32 (`algos.policy.OutputLinear`). The
    rollouts and any ``extra_loss`` term stay float32, so the first minibatch's ratio is 1
    to bfloat16's rounding of the policy mean. bfloat16 products ran 4x float32's on the
    AVX-512 BF16 CPU of the benches; CPUs without bfloat16 units run them slower. Not shown
    to learn as well: two IPPO seeds trained under bf16 evaluated lower (success 0.73 and
    0.74 against 0.79 and 0.78, T-intersection, 1M agent-steps)."""


PRECISION_DTYPES = {"fp32": torch.float32, "bf16": torch.bfloat16}
"""A learner's precision setting (PPO's here, the nav trainer's too) -> its products' dtype."""
PRECISIONS = tuple(PRECISION_DTYPES)


def adam(params: Iterable[Tensor], lr: float, eps: float = 1e-8) -> torch.optim.Adam:
    """Adam with its fused CPU kernel: one kernel per step for all parameters instead of
    about ten ops per tensor (the optimiser step was ~1/6 of a PPO minibatch). Same
    update rule as ``torch.optim.Adam``'s default loop (equal to float rounding)."""
    return torch.optim.Adam(params, lr=lr, eps=eps, fused=True)


def normalize(adv: Tensor, eps: float = 1e-8) -> Tensor:
    """Standardise to mean 0 and std 1; a single-element batch is only centred."""
    if adv.numel() < 2:
        return adv - adv.mean()
    return (adv - adv.mean()) / (adv.std() + eps)


def clipped_surrogate_loss(
    log_prob: Tensor, old_log_prob: Tensor, advantages: Tensor, clip: float = 0.2
) -> Tensor:
    """−mean(min(ρ·A, clip(ρ, 1−ε, 1+ε)·A)), ρ = exp(log_prob − old_log_prob)."""
    ratio = torch.exp(log_prob - old_log_prob)
    unclipped = ratio * advantages
    clipped = torch.clamp(ratio, 1.0 - clip, 1.0 + clip) * advantages
    return -torch.min(unclipped, clipped).mean()


def clipped_value_loss(
    values: Tensor, old_values: Tensor, returns: Tensor, clip: float = 10.0
) -> Tensor:
    """0.5·mean(max((V − R)², (V_old + clip(V − V_old, ±c) − R)²)), PPO2's value loss:
    the pessimistic of the unclipped and clipped errors, so the critic cannot profit
    from moving further than ``clip`` from its rollout-time prediction."""
    v_clipped = old_values + torch.clamp(values - old_values, -clip, clip)
    err = (values - returns) ** 2
    err_clipped = (v_clipped - returns) ** 2
    return 0.5 * torch.max(err, err_clipped).mean()


def entropy_loss(entropy: Tensor) -> Tensor:
    """−mean entropy: adding ``coef × this`` to the loss is the entropy bonus."""
    return -entropy.mean()


@dataclass
class PPOLoss:
    """The total loss to backpropagate and its detached parts for logging."""

    total: Tensor
    """The loss to backpropagate (policy + weighted value − weighted entropy)."""
    policy: float
    """Clipped surrogate loss."""
    value: float
    """Value loss."""
    entropy: float
    """Mean policy entropy."""
    approx_kl: float
    """Mean of (ρ − 1) − log ρ, a low-variance, non-negative KL(old‖new) estimate."""
    clip_fraction: float
    """Share of samples whose ratio lies outside [1 − ε, 1 + ε]."""


def kl_estimate(log_prob: Tensor, old_log_prob: Tensor) -> Tensor:
    """mean((ρ − 1) − log ρ) over samples of the old policy: an unbiased, non-negative
    estimate of KL(old‖new) (Schulman's k3), differentiable in the new log-probabilities."""
    log_ratio = log_prob - old_log_prob
    return (log_ratio.exp() - 1.0 - log_ratio).mean()


def adapt_kl_coef(coef: float, kl: float, target: float) -> float:
    """RLlib PPO's rule for the KL coefficient after an update whose mean KL was `kl`:
    ×1.5 above 2·target, ×0.5 below target / 2, unchanged between."""
    if kl > 2.0 * target:
        return coef * 1.5
    if kl < 0.5 * target:
        return coef * 0.5
    return coef


def ppo_loss(
    log_prob: Tensor,
    old_log_prob: Tensor,
    advantages: Tensor,
    values: Tensor,
    old_values: Tensor,
    returns: Tensor,
    entropy: Tensor,
    cfg: PPOConfig,
    kl_coef: float = 0.0,
) -> PPOLoss:
    """Surrogate + value_coef · value loss − entropy_coef · entropy + kl_coef · KL, with
    statistics (``kl_coef``: the adaptive penalty's current β).

    ``values``/``old_values``/``returns`` may carry extra trailing dimensions (one column
    per critic, as CoPO's ego/neighbour/global critics); the value loss averages them.
    """
    adv = normalize(advantages) if cfg.normalize_advantages else advantages
    pg = clipped_surrogate_loss(log_prob, old_log_prob, adv, cfg.clip)
    vf = clipped_value_loss(values, old_values, returns, cfg.value_clip)
    ent = entropy_loss(entropy)
    total = pg + cfg.value_coef * vf + cfg.entropy_coef * ent
    kl = kl_estimate(log_prob, old_log_prob)
    if kl_coef > 0:
        total = total + kl_coef * kl
    approx_kl = kl.item()
    with torch.no_grad():
        ratio = (log_prob - old_log_prob).exp()
        clip_fraction = ((ratio - 1.0).abs() > cfg.clip).float().mean().item()
    return PPOLoss(total, pg.item(), vf.item(), -ent.item(), approx_kl, clip_fraction)


def minibatch_indices(
    n: int,
    minibatch_size: int,
    epochs: int = 1,
    generator: torch.Generator | None = None,
    drop_last: bool = False,
) -> Iterator[Tensor]:
    """Index tensors of SGD minibatches: ``epochs`` passes over a fresh permutation of
    ``range(n)``; each pass covers every sample once. The last minibatch of a pass is
    smaller when ``minibatch_size`` does not divide ``n``, unless ``drop_last`` (then it
    is skipped, except when it is the only one)."""
    if n <= 0 or minibatch_size <= 0:
        raise ValueError("n and minibatch_size must be positive")
    for _ in range(epochs):
        perm = torch.randperm(n, generator=generator)
        for start in range(0, n, minibatch_size):
            idx = perm[start : start + minibatch_size]
            if drop_last and idx.numel() < minibatch_size and start > 0:
                continue
            yield idx


@dataclass
class PPOBatch:
    """One training batch, flat over agents and steps (rollout-time quantities)."""

    obs: Tensor
    """Observations, (n, obs_dim)."""
    raw: Tensor
    """Pre-squash actions, (n, act_dim)."""
    log_prob: Tensor
    """log π_old(a | o), (n,)."""
    advantages: Tensor
    """Advantages the surrogate uses (CoPO: the coordinated advantage), (n,)."""
    values: Tensor
    """V_old per value head, (n, heads)."""
    returns: Tensor
    """Value targets per head (GAE λ-returns), (n, heads)."""
    central: Tensor | None = None
    """Centralised critic features, (n, central_dim), or None."""

    def __len__(self) -> int:
        return self.obs.shape[0]


GRAD_CLIPS = ("separate", "joint")


def clip_gradients(policy: torch.nn.Module, cfg: PPOConfig) -> dict[str, float]:
    """Clip the gradients as ``cfg.grad_clip`` says; returns the norms before clipping
    (``actor_grad_norm`` and ``critic_grad_norm``; with ``joint`` also ``grad_norm``)."""
    critic = getattr(policy, "critic", None)
    critic_ids = {id(p) for p in critic.parameters()} if critic is not None else set()
    groups = {"actor": [p for p in policy.parameters() if id(p) not in critic_ids],
              "critic": [p for p in policy.parameters() if id(p) in critic_ids]}
    grads = {name: [p.grad for p in ps if p.grad is not None] for name, ps in groups.items()}
    total = {name: torch.nn.utils.get_total_norm(g) for name, g in grads.items() if g}
    norms = {f"{name}_grad_norm": float(t) for name, t in total.items()}
    if cfg.max_grad_norm <= 0:
        return norms
    # each norm is taken once: clipping reuses it instead of clip_grad_norm_ re-measuring
    if cfg.grad_clip == "joint":
        joint = torch.linalg.vector_norm(torch.stack(list(total.values())))
        norms["grad_norm"] = float(joint)
        torch.nn.utils.clip_grads_with_norm_(policy.parameters(), cfg.max_grad_norm, joint)
        return norms
    for name, t in total.items():
        torch.nn.utils.clip_grads_with_norm_(groups[name], cfg.max_grad_norm, t)
    return norms


def ppo_update(
    policy: torch.nn.Module,
    optimizer: torch.optim.Optimizer,
    batch: PPOBatch,
    cfg: PPOConfig,
    generator: torch.Generator | None = None,
    extra_loss: Callable[[Tensor], Tensor] | None = None,
    kl_coef: float = 0.0,
) -> dict[str, float]:
    """``cfg.epochs`` passes of minibatch SGD on the PPO loss; returns the mean of each
    logged statistic. ``policy`` is an ``ActorCritic`` (anything with ``evaluate``).
    ``extra_loss(idx)`` adds a term per minibatch (NePO: −coef · MI bound of the
    minibatch's reparameterised actions); ``kl_coef``: the KL penalty's current β (the
    caller adapts it with `adapt_kl_coef` from the returned ``approx_kl``)."""
    if cfg.precision not in PRECISIONS:
        raise ValueError(f"unknown precision {cfg.precision!r}; valid choices: "
                         f"{', '.join(PRECISIONS)}")
    totals: dict[str, float] = {}
    count = 0
    for idx in minibatch_indices(len(batch), cfg.minibatch_size, cfg.epochs, generator):
        central = None if batch.central is None else batch.central[idx]
        with torch.autocast(batch.obs.device.type, dtype=PRECISION_DTYPES[cfg.precision],
                            enabled=cfg.precision != "fp32"):
            log_prob, entropy, values = policy.evaluate(batch.obs[idx], batch.raw[idx],
                                                        central)
        out = ppo_loss(
            log_prob,
            batch.log_prob[idx],
            batch.advantages[idx],
            values,
            batch.values[idx],
            batch.returns[idx],
            entropy,
            cfg,
            kl_coef,
        )
        total = out.total
        stats = {
            "policy_loss": out.policy,
            "value_loss": out.value,
            "entropy": out.entropy,
            "approx_kl": out.approx_kl,
            "clip_fraction": out.clip_fraction,
        }
        if extra_loss is not None:
            extra = extra_loss(idx)
            total = total + extra
            stats["extra_loss"] = extra.item()
        optimizer.zero_grad(set_to_none=True)
        total.backward()
        stats.update(clip_gradients(policy, cfg))
        optimizer.step()
        for k, v in stats.items():
            totals[k] = totals.get(k, 0.0) + v
        count += 1
    return {k: v / count for k, v in totals.items()}
