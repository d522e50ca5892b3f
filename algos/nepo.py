"""NePO's cross-empowerment term (thesis eqs. 6.2–6.6, section 6.2.3).

Joint pairs (o_i(t), a_i(t), SA_j(t+H)) come from the rollout workers (j a neighbour of
i within 40 m at time t, SA_j read H decisions later, or at j's end if j crashes,
succeeds or leaves its route before t+H; SA is shared within the neighbourhood during
training only). Each pair also holds the acting policy's Gaussian at o_i (pre-tanh mean
and std), so that the marginal of eq. 6.4 can be drawn afresh.

How the code matches eq. 6.4's I(a_i; SA_j(t+H) | o_i): MINE's statistics network
T(x, z) with x = [o_i, SA_j(t+H)] and z = a_i gives the Donsker–Varadhan bound

    mean T(o_i, SA_j, a_i) − log mean exp T(o_i, SA_j, a′),   a′ ~ π(·|o_i) fresh,

i.e. the joint p(o) π(a|o) p(SA|o, a) against the product of the conditionals
p(o) p(SA|o) π(a|o): its optimum is the conditional MI. (Shuffling the actions across
the batch instead, ``NePOConfig.marginal="shuffled"`` for ablations, pairs a_i with another
pair's observation and measures I(a_i; o_i, SA_j) = I(a_i; o_i) + I(a_i; SA_j | o_i),
which rewards actions that o_i predicts, not actions that move the neighbour's SA.) The
thesis re-samples actions separately to simulate the marginal action distribution; here
that sample is explicit.

Where a′ comes from:

- MINE training (``train``, a FIFO replay over several updates): a′ = tanh(μ + σ·ε′)
  with the stored (μ, σ) of the policy that *acted*, ε′ new standard-normal noise from
  the seeded generator in every minibatch. The joint action was drawn from that policy,
  so this is exactly its conditional; resampling with the current policy would add
  KL(π_acting ‖ π_current) to the bound on older pairs (policy drift across the
  replay), and k pre-drawn samples would be reused every epoch, which T can over-fit.
  It needs no policy forward in MINE's training and 2·act_dim floats per pair.
- The policy's term (``mi_bound``, fresh pairs only): both actions are reparameterised
  through the current policy, a = tanh(μ_θ(o) + σ_θ·ε) with ε the rollout's noise (at
  the rollout parameters exactly the action taken) and a′ = tanh(μ_θ(o) + σ_θ·ε′) with
  new ε′. The bound is a function of θ through both expectations (both are over
  π_θ(·|o)), so both carry its gradient. Detaching a′ would let the policy climb T's
  part that depends on (o, a) only, which the DV bound cancels between its two terms and
  which is no information about SA_j; differentiated, that part cancels in the gradient
  too. T itself is held fixed (it is trained in ``train``); SA_j is the observed outcome
  (the simulator is not differentiable).

The MI estimate (``mi``) is taken on the fresh pairs before T trains on them, so it is
not over-fitted. The actor reads only o_i: neighbours' SA enters MINE's x, never the
policy input, so execution stays decentralised.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch
from torch import Tensor

from algos.mine import MINE, MarginalSampler, estimate_mi, shuffled, train_mine_sampled
from algos.policy import ActorCritic
from algos.ppo import adam


@dataclass
class NePOConfig:
    """Cross-empowerment settings."""

    mi_coef: float = 0.1
    """Weight of the MI bound in the policy objective (thesis: 0.1)."""
    mi_horizon: int = 50
    """H: decisions between a_i(t) and the neighbour's SA_j(t+H). The thesis gives no
    value; 50 decisions (5 s) is SA's time constant 1 / (1 − sa_gamma) at the env's
    default sa_gamma = 0.98: SA is a moving average of speed, so a change of j's speed
    caused at t has reached 1 − 0.98⁵⁰ ≈ 64 % of its effect on SA by t+H (18 % at
    H = 10)."""
    pairs_per_step: int = 1
    """Neighbours sampled per agent-step to form joint pairs."""
    mine_epochs: int = 5
    """Passes of MINE over each pair (thesis: "5 epochs on every replay buffer"). Each
    update takes ceil(mine_epochs · fresh pairs / mine_minibatch) Adam steps on
    minibatches drawn uniformly from the replay, so a pair is visited mine_epochs times
    on average while it is kept, mixed with older pairs. (Five passes over the whole
    FIFO replay every update would visit each pair mine_epochs × mine_replay / fresh
    times, 40 with the defaults, at 8× the cost.)"""
    mine_minibatch: int = 512
    """Joint pairs per MINE minibatch (thesis: 512)."""
    mine_replay: int = 16384
    """Pairs kept in the FIFO replay of recent episodes."""
    mine_hidden: int = 128
    """Hidden width of MINE's two-layer MLP."""
    mine_lr: float = 3e-4
    """Adam learning rate of MINE."""
    marginal: str = "conditional"
    """Where MINE's marginal actions come from: conditional (a′ ~ π(·|o_i) afresh, so the
    bound is eq. 6.4's I(a_i; SA_j | o_i)) | shuffled (the actions of the other pairs of
    the minibatch: I(a_i; o_i, SA_j) = I(a_i; o_i) + I(a_i; SA_j | o_i), which also rewards
    actions that o_i predicts; the estimator of a literal reading of the thesis' MINE,
    for ablations)."""


MARGINALS = ("conditional", "shuffled")


PAIR_FIELDS = ("obs", "raw", "eps", "mean", "std", "sa")
"""A pair's columns: o_i, the pre-tanh action a_i = tanh(raw), its noise ε (raw = mean +
std·ε), the acting policy's pre-tanh mean and std at o_i, SA_j(t+H)."""


def _pairs_to_tensors(pairs: dict[str, np.ndarray]) -> dict[str, Tensor]:
    return {k: torch.as_tensor(v, dtype=torch.float32) for k, v in pairs.items()}


def acting_policy_sampler(pairs: dict[str, Tensor]) -> MarginalSampler:
    """a′ = tanh(mean + std·ε′) for the pairs at ``rows``, ε′ fresh from ``generator``: one
    draw from π_acting(·|o_i), the conditional the joint action came from."""
    mean, std = pairs["mean"], pairs["std"]

    def sample(rows: Tensor, generator: torch.Generator | None) -> Tensor:
        m = mean[rows]
        eps = torch.randn(m.shape, generator=generator, dtype=m.dtype)
        return torch.tanh(m + std[rows] * eps)

    return sample


class CrossEmpowerment:
    """MINE, its optimiser, the replay of pairs and the policy's extra loss."""

    def __init__(self, obs_dim: int, act_dim: int, cfg: NePOConfig,
                 generator: torch.Generator | None = None) -> None:
        self.cfg = cfg
        self.mine = MINE(obs_dim + 1, act_dim, cfg.mine_hidden)
        self.optimizer = adam(self.mine.parameters(), lr=cfg.mine_lr)
        self.gen = generator
        self.replay: dict[str, Tensor] = {}
        self.fresh: dict[str, Tensor] = {}

    @staticmethod
    def x_of(pairs: dict[str, Tensor]) -> Tensor:
        """MINE's x = [o_i, SA_j(t+H)]."""
        return torch.cat([pairs["obs"], pairs["sa"].unsqueeze(-1)], dim=-1)

    def add(self, pair_sets: list[dict[str, np.ndarray]]) -> int:
        """Add the pairs of this update's fragments; returns how many were added."""
        for p in pair_sets:
            if p and set(p) != set(PAIR_FIELDS):
                raise ValueError(f"NePO pairs need the fields {PAIR_FIELDS}, got {tuple(p)}")
        sets = [_pairs_to_tensors(p) for p in pair_sets if p]
        if not sets:
            self.fresh = {}
            return 0
        self.fresh = {k: torch.cat([s[k] for s in sets]) for k in sets[0]}
        if self.replay:
            merged = {k: torch.cat([self.replay[k], self.fresh[k]]) for k in self.fresh}
        else:
            merged = dict(self.fresh)
        self.replay = {k: v[-self.cfg.mine_replay:] for k, v in merged.items()}
        return int(self.fresh["sa"].shape[0])

    def train(self) -> dict[str, float]:
        """MI estimate on the fresh pairs (before T has seen them: not over-fitted), then
        MINE's steps on the replay (``NePOConfig.mine_epochs``); returns ``mi`` and
        ``mine_bound`` (mean bound of this update's minibatches)."""
        stats = {"mi": float("nan"), "mine_bound": float("nan")}
        if not self.fresh or self.fresh["sa"].shape[0] < 2:
            return stats
        conditional = self.cfg.marginal == "conditional"
        if not torch.isnan(self.mine.ema):
            stats["mi"] = estimate_mi(
                self.mine, self.x_of(self.fresh), torch.tanh(self.fresh["raw"]), self.gen,
                sample_marginal=acting_policy_sampler(self.fresh) if conditional else None)
        x, z = self.x_of(self.replay), torch.tanh(self.replay["raw"])
        steps = math.ceil(self.cfg.mine_epochs * self.fresh["sa"].shape[0]
                          / self.cfg.mine_minibatch)
        bounds = train_mine_sampled(
            self.mine, self.optimizer, x, z, steps, self.cfg.mine_minibatch, self.gen,
            sample_marginal=acting_policy_sampler(self.replay) if conditional else None)
        stats["mine_bound"] = float(np.mean(bounds)) if bounds else float("nan")
        return stats

    def mi_bound(self, policy: ActorCritic, idx: Tensor | None = None,
                 hx: Tensor | None = None) -> Tensor:
        """Differentiable DV bound of I(a; SA_j | o) on fresh pairs ``idx`` (all when
        None), through the reparameterised joint action (rollout noise) and marginal
        action (new noise from the generator) of the current policy (see the module
        docstring); with ``marginal="shuffled"`` the marginal actions are the joint ones
        permuted, a bound of I(a; o, SA_j) whose (o, a) part no longer cancels, so it also
        rewards actions that o predicts (a smaller σ). Only the policy gets a gradient (T
        is held fixed: it is trained in ``train``). ``hx`` is ``mine.x_part`` of all
        fresh pairs' x: it does not depend on the policy, so
        ``extra_loss`` computes it once per update instead of once per minibatch."""
        if hx is None:
            with torch.no_grad():
                hx = self.mine.x_part(self.x_of(self.fresh))
        obs, eps = self.fresh["obs"], self.fresh["eps"]
        if idx is not None:
            obs, eps, hx = obs[idx], eps[idx], hx[idx]
        dist = policy.distribution(obs)
        action = torch.tanh(dist.mean + dist.std * eps)
        if self.cfg.marginal == "conditional":
            marginal, _ = dist.rsample(self.gen)  # a' ~ π(·|o_i) with new noise
        else:  # the other pairs' actions, as MINE trained on them
            marginal = shuffled(action, self.gen)
        return MINE.dv_bound(self.mine.from_x_part(hx, action, detach=True),
                             self.mine.from_x_part(hx, marginal, detach=True))

    def extra_loss(self, policy: ActorCritic) -> Callable[[Tensor], Tensor] | None:
        """ppo_update's hook: −mi_coef · bound on a random minibatch of fresh pairs."""
        if not self.fresh or self.fresh["sa"].shape[0] < 2 or self.cfg.mi_coef == 0:
            return None
        n = int(self.fresh["sa"].shape[0])
        size = min(self.cfg.mine_minibatch, n)
        with torch.no_grad():  # T is fixed during the PPO update
            hx = self.mine.x_part(self.x_of(self.fresh))

        def loss(_idx: Tensor) -> Tensor:
            pick = torch.randperm(n, generator=self.gen)[:size]
            return -self.cfg.mi_coef * self.mi_bound(policy, pick, hx)

        return loss

    def state_dict(self) -> dict:
        """MINE, its optimiser and the replay (so a resumed run trains on the same pairs)."""
        return {"mine": self.mine.state_dict(), "optimizer": self.optimizer.state_dict(),
                "replay": dict(self.replay)}

    def load_state_dict(self, state: dict) -> None:
        self.mine.load_state_dict(state["mine"])
        self.optimizer.load_state_dict(state["optimizer"])
        replay = dict(state.get("replay", {}))
        # a replay written before pairs held the acting policy's (mean, std) cannot give
        # the conditional marginal: start it afresh rather than train on shuffled actions
        self.replay = replay if all(k in replay for k in PAIR_FIELDS) else {}
