"""Shared-parameter actor-critic for vector observations, with a tanh-squashed Gaussian.

Squashing, not clipping: a = tanh(u), u ~ N(μ(o), σ). Clipping a Gaussian puts point
masses at ±1 whose log-density is not defined, which breaks both the PPO ratio at the
bounds and NePO's reparameterised MI gradient (zero gradient once clipped); tanh keeps a
proper density and a gradient everywhere. The rollout buffer stores the pre-squash
``raw`` action u, because inverting tanh near ±1 (atanh) is numerically unstable.

One network serves every agent (parameters shared, as in CoPO's IPPO); a batch holds all
agents' observations of one env step.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F
from torch import Tensor, nn

from algos.tanh import Tanh

LOG_STD_MIN, LOG_STD_MAX = -5.0, 2.0
_LOG_2PI = math.log(2.0 * math.pi)


def tanh_log_det_jacobian(raw: Tensor) -> Tensor:
    """log |d tanh(u)/du| = log(1 − tanh²u), summed over the last dim, written as
    2·(log 2 − u − softplus(−2u)) because 1 − tanh²u underflows to 0 for |u| ≳ 9."""
    return (2.0 * (math.log(2.0) - raw - F.softplus(-2.0 * raw))).sum(-1)


class SquashedGaussian:
    """a = tanh(u), u ~ N(mean, exp(log_std)²) independently per action dimension."""

    def __init__(self, mean: Tensor, log_std: Tensor) -> None:
        self.mean = mean
        self.log_std = log_std.expand_as(mean)
        self.std = self.log_std.exp()

    def rsample(self, generator: torch.Generator | None = None) -> tuple[Tensor, Tensor]:
        """Reparameterised (action, raw): u = mean + std·ε, so gradients reach the net."""
        eps = torch.randn(self.mean.shape, generator=generator, dtype=self.mean.dtype)
        raw = self.mean + self.std * eps
        return torch.tanh(raw), raw

    def sample(self, generator: torch.Generator | None = None) -> tuple[Tensor, Tensor]:
        """(action, raw) without gradient."""
        with torch.no_grad():
            return self.rsample(generator)

    def base_log_prob(self, raw: Tensor) -> Tensor:
        """log N(raw; mean, std), summed over action dims."""
        z = (raw - self.mean) / self.std
        return (-0.5 * z**2 - self.log_std - 0.5 * _LOG_2PI).sum(-1)

    def log_prob(self, raw: Tensor) -> Tensor:
        """log density of the squashed action tanh(raw): the Gaussian density minus the
        log-Jacobian of tanh (change of variables)."""
        return self.base_log_prob(raw) - tanh_log_det_jacobian(raw)

    def entropy(self) -> Tensor:
        """Entropy of the *pre-squash* Gaussian, summed over dims. The squashed entropy
        has no closed form; this is the usual PPO bonus and is monotone in std."""
        return (self.log_std + 0.5 * (1.0 + _LOG_2PI)).sum(-1)

    @property
    def mode(self) -> Tensor:
        """Deterministic action tanh(mean), for evaluation."""
        return torch.tanh(self.mean)


class OutputLinear(nn.Linear):
    """A network's last layer, in float32 even under autocast: the policy mean and the
    values keep float32's resolution (a value of 250 in bfloat16 is rounded to a whole
    number), for a negligible share of the products."""

    def forward(self, x: Tensor) -> Tensor:
        with torch.autocast(x.device.type, enabled=False):
            return super().forward(x.to(self.weight.dtype))


def mlp(in_dim: int, hidden: Sequence[int], out_dim: int, out_gain: float) -> nn.Sequential:
    """Tanh MLP with orthogonal init (PPO practice: gain √2 hidden, small policy output
    so the initial policy is near its prior, gain 1 for values); tanh is `algos.tanh`'s
    (torch's CPU tanh was a sixth of a learner update)."""
    layers: list[nn.Module] = []
    d = in_dim
    for h in hidden:
        lin = nn.Linear(d, h)
        nn.init.orthogonal_(lin.weight, math.sqrt(2.0))
        nn.init.zeros_(lin.bias)
        layers += [lin, Tanh()]
        d = h
    out = OutputLinear(d, out_dim)
    nn.init.orthogonal_(out.weight, out_gain)
    nn.init.zeros_(out.bias)
    layers.append(out)
    return nn.Sequential(*layers)


@dataclass
class ActOutput:
    """What a rollout stores per agent-step."""

    action: Tensor
    """Squashed action in [-1, 1]^act_dim, sent to the env."""
    raw: Tensor
    """Pre-squash action u, stored for the PPO ratio."""
    log_prob: Tensor
    """log π(action | obs) at rollout time."""
    values: Tensor
    """Critic values, shape (batch, number of value heads)."""


class ActorCritic(nn.Module):
    """Gaussian actor on the agent's own observation; critics on the observation plus,
    optionally, a centralised neighbourhood feature vector (``central_dim`` > 0). The
    actor never reads the central features, so execution stays decentralised.

    ``value_heads`` names the critics (e.g. ``("ego", "neighbour", "global")`` for
    CoPO); they share one trunk and output one column each, in that order.
    """

    def __init__(
        self,
        obs_dim: int,
        act_dim: int,
        hidden: Sequence[int] = (256, 256),
        value_heads: Sequence[str] = ("ego",),
        central_dim: int = 0,
        init_log_std: float = 0.0,
    ) -> None:
        super().__init__()
        if not value_heads:
            raise ValueError("at least one value head is needed")
        self.obs_dim, self.act_dim, self.central_dim = obs_dim, act_dim, central_dim
        self.value_heads = tuple(value_heads)
        self.actor = mlp(obs_dim, hidden, act_dim, out_gain=0.01)
        # State-independent log-std: PPO's usual choice, stable under large batches.
        self.log_std = nn.Parameter(torch.full((act_dim,), float(init_log_std)))
        self.critic = mlp(obs_dim + central_dim, hidden, len(self.value_heads), out_gain=1.0)

    def head(self, name: str) -> int:
        """Column of the value head called ``name``."""
        return self.value_heads.index(name)

    def distribution(self, obs: Tensor) -> SquashedGaussian:
        """π(· | obs)."""
        log_std = self.log_std.clamp(LOG_STD_MIN, LOG_STD_MAX)
        return SquashedGaussian(self.actor(obs), log_std)

    def values(self, obs: Tensor, central: Tensor | None = None) -> Tensor:
        """All critics' values, shape (batch, len(value_heads))."""
        if self.central_dim:
            if central is None or central.shape[-1] != self.central_dim:
                raise ValueError(f"central features of size {self.central_dim} are required")
            obs = torch.cat([obs, central], dim=-1)
        elif central is not None:
            raise ValueError("this critic is not centralised (central_dim=0)")
        return self.critic(obs)

    @torch.no_grad()
    def act(
        self,
        obs: Tensor,
        central: Tensor | None = None,
        deterministic: bool = False,
        generator: torch.Generator | None = None,
    ) -> ActOutput:
        """One batched forward for all agents of an env step (no gradient)."""
        dist = self.distribution(obs)
        if deterministic:
            raw = dist.mean
            action = dist.mode
        else:
            action, raw = dist.sample(generator)
        return ActOutput(action, raw, dist.log_prob(raw), self.values(obs, central))

    def evaluate(
        self, obs: Tensor, raw: Tensor, central: Tensor | None = None
    ) -> tuple[Tensor, Tensor, Tensor]:
        """(log_prob, entropy, values) of stored raw actions under the current
        parameters, for the PPO update."""
        dist = self.distribution(obs)
        return dist.log_prob(raw), dist.entropy(), self.values(obs, central)

    def rsample(
        self, obs: Tensor, generator: torch.Generator | None = None
    ) -> tuple[Tensor, Tensor, Tensor]:
        """Reparameterised (action, raw, log_prob) with gradient to the actor's
        parameters: the path NePO's MI term uses to push on the policy."""
        dist = self.distribution(obs)
        action, raw = dist.rsample(generator)
        return action, raw, dist.log_prob(raw)


class NumpyForward:
    """An ``ActorCritic``'s no-gradient forward in numpy, for rollout workers: the same
    Gaussian, log-probability and values from the same parameters (equal to float32
    rounding), at about 130 µs instead of 300–400 µs per env step for a dozen agents
    (torch's per-op cost dominates at that batch). Built from a state dict of numpy
    arrays, the form parameters travel to the workers in. Run it with one BLAS thread
    (``threadpoolctl``): OpenBLAS splits these small products over every core, and then
    a step took 0.7–1.9 ms with the other core busy."""

    def __init__(self, params: dict[str, np.ndarray]) -> None:
        self.actor = self._layers(params, "actor")
        self.critic = self._layers(params, "critic")
        self.log_std = np.clip(np.asarray(params["log_std"], np.float32),
                               LOG_STD_MIN, LOG_STD_MAX)
        self.std = np.exp(self.log_std)

    @staticmethod
    def _layers(params: dict[str, np.ndarray], net: str) -> list[tuple[np.ndarray, np.ndarray]]:
        """(Wᵀ, b) of each linear layer of ``net`` in order (tanh between them, `mlp`)."""
        index = sorted(int(k.split(".")[1]) for k in params
                       if k.startswith(f"{net}.") and k.endswith(".weight"))
        # copies: a view of a torch parameter would change with it, half-updating the copy
        return [(np.array(np.asarray(params[f"{net}.{i}.weight"], np.float32).T, order="C"),
                 np.array(params[f"{net}.{i}.bias"], np.float32)) for i in index]

    @staticmethod
    def _mlp(x: np.ndarray, layers: list[tuple[np.ndarray, np.ndarray]]) -> np.ndarray:
        for w, b in layers[:-1]:
            x = np.tanh(x @ w + b)
        w, b = layers[-1]
        return x @ w + b

    def values(self, obs: np.ndarray, central: np.ndarray | None = None) -> np.ndarray:
        """All critics' values (batch, heads); ``central`` as ``ActorCritic.values``."""
        x = obs if central is None else np.concatenate([obs, central], axis=-1)
        x = x.astype(np.float32, copy=False)
        if x.shape[-1] != self.critic[0][0].shape[0]:
            raise ValueError(f"the critic reads {self.critic[0][0].shape[0]} features, "
                             f"got {x.shape[-1]}")
        return self._mlp(x, self.critic)

    def act(self, obs: np.ndarray, eps: np.ndarray, central: np.ndarray | None = None
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(pre-tanh mean, raw = mean + std·eps, log π(tanh(raw) | obs), values) for the
        standard-normal noise ``eps`` (batch, act_dim)."""
        obs = obs.astype(np.float32, copy=False)
        mean = self._mlp(obs, self.actor)
        raw = mean + self.std * eps
        z = (raw - mean) / self.std  # as the learner recomputes it (`base_log_prob`), not eps
        gauss = (-0.5 * z**2 - self.log_std - 0.5 * _LOG_2PI).sum(-1)
        # log(1 − tanh²u) as `tanh_log_det_jacobian`: 2·(log 2 − u − softplus(−2u))
        jac = (2.0 * (math.log(2.0) - raw - np.logaddexp(0.0, -2.0 * raw))).sum(-1)
        return mean, raw, (gauss - jac).astype(np.float32), self.values(obs, central)
