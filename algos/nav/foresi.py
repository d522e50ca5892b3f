"""ForeSI parts (thesis ch. 5): attention critic, sub-goal generator, buffer and noise.

Hindsight (5.2.1): the critic values the attended state s*_t = Σ_j α_j v(s_j) + s_t
(eq 5.3) with α = softmax(q(s_t) k(s_0:t)ᵀ / √(t+1)) (eq 5.4); at the end of a successful
episode the state of maximal attention is the sub-goal (Algorithm 1).
Foresight (5.2.2): f_w([s_0 : g]) is trained on a buffer of 32 such tuples with a smooth
L1 loss (eq 5.5): when the buffer is full, `train_generator` runs the epochs of Algorithm 1,
one gradient step per tuple, and the buffer is emptied. Integration (5.2.3): the policy
sees I = f_w(·) + η, η ~ N(0, σ² I) (eq 5.6), σ² = max(σ²_max − ρ, 0) (eq 5.7) from the
success rate ρ of the last 100 episodes. Eq 5.6 and the text ("adding Gaussian noise to the
imagined states") put η on f_w's output; Algorithm 1's line writes it inside the bracket,
which we read as a typesetting slip.
Ablations (table 5.3): Ours-ATT trains f_w on the attention-weighted average of the
episode's states instead of its state of maximal attention (`select_subgoal`'s
"attended"); Ours-RND replaces f_w's output by tanh(s), s ~ N(0, 0.5 I)
(`random_subgoal`), and η is added to it as to f_w's; Ours-INT imagines a new sub-goal
every few steps from that step's state, and f_w learns each from the state of maximal
attention still ahead of it (`interval_subgoals`).
"""

from __future__ import annotations

import math
from collections import deque

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from algos.tanh import Tanh


def sinusoidal_positions(max_len: int, dim: int) -> Tensor:
    """Transformer position embedding (Vaswani et al.): (max_len, dim)."""
    pos = torch.arange(max_len, dtype=torch.float32)[:, None]
    freq = torch.exp(torch.arange(0, dim, 2, dtype=torch.float32) * (-math.log(10000.0) / dim))
    pe = torch.zeros(max_len, dim)
    pe[:, 0::2] = torch.sin(pos * freq)
    pe[:, 1::2] = torch.cos(pos * freq)[:, : dim // 2]  # odd dim: one fewer cosine
    return pe


class AttentionCritic(nn.Module):
    """V(s*_t) with s*_t from eqs 5.3–5.4; positions are added so the order matters (5.2.1)."""

    def __init__(self, dim: int = 512, max_len: int = 256, hidden: int = 512):
        super().__init__()
        self.dim, self.max_len = dim, max_len
        self.register_buffer("positions", sinusoidal_positions(max_len, dim))
        self.q = nn.Linear(dim, dim)
        self.k = nn.Linear(dim, dim)
        self.v = nn.Linear(dim, dim)
        # "a two-layer MLP that maps the attended state representation to a single scalar"
        self.value = nn.Sequential(nn.Linear(dim, hidden), nn.ReLU(), nn.Linear(hidden, 1))

    def _embed(self, history: Tensor) -> Tensor:
        T = history.shape[0]
        if history.ndim != 2 or history.shape[1] != self.dim:
            raise ValueError(f"history must be (T, {self.dim}), got {tuple(history.shape)}")
        if not 1 <= T <= self.max_len:
            raise ValueError(f"history length {T} outside 1..{self.max_len}")
        return history + self.positions[:T]

    def forward(self, history: Tensor) -> tuple[Tensor, Tensor, Tensor]:
        """history s_0..s_t (t+1, dim) -> (value (1,), s*_t (dim,), α (t+1,))."""
        x = self._embed(history)
        t1 = x.shape[0]
        scores = self.k(x) @ self.q(x[-1]) / math.sqrt(t1)  # eq 5.4: √(t+1), not √dim
        alpha = torch.softmax(scores, dim=0)
        # Residual on the raw state s_t (eq 5.3); positions only steer the attention.
        s_star = alpha @ self.v(x) + history[-1]
        return self.value(s_star), s_star, alpha

    def forward_all(self, history: Tensor) -> tuple[Tensor, Tensor]:
        """Every prefix of one episode at once: (values (T,), α (T, T)).

        Row t of α is the attention of step t over s_0..s_t, zero after t; it equals
        ``forward(history[:t+1])[2]`` padded with zeros."""
        T = history.shape[0]
        self._embed(history)  # checks the shape
        dev = history.device
        zeros = torch.zeros(1, T, dtype=torch.long, device=dev)
        values, alpha = self.attend(history.unsqueeze(0), torch.arange(T, device=dev)[None],
                                    zeros, torch.ones(1, T, dtype=torch.bool, device=dev), 0)
        return values[0], alpha[0]

    def attend(self, states: Tensor, pos: Tensor, episode: Tensor, valid: Tensor,
               first_query: int) -> tuple[Tensor, Tensor]:
        """Batched eqs 5.3-5.4 over E sequences of L states that may hold several episodes:
        states (E, L, dim), pos (E, L) each state's step in its episode, episode (E, L) an
        episode label, valid (E, L). The queries are the states from `first_query` on;
        each attends over the valid states of its own episode at or before it (index order
        is time order). Returns (values (E, Q), α (E, Q, L)), Q = L − first_query."""
        if states.shape[-1] != self.dim:
            raise ValueError(f"states must be (E, L, {self.dim}), got {tuple(states.shape)}")
        if int(pos.max()) >= self.max_len:
            raise ValueError(f"episode step {int(pos.max())} outside 0..{self.max_len - 1}")
        x = states + self.positions[pos]
        xq = x[:, first_query:]
        L = x.shape[1]
        scale = (pos[:, first_query:].to(x.dtype) + 1).sqrt().unsqueeze(2)  # √(t+1), eq 5.4
        # q·k(x_j) = (q W_k)·x_j + q·b_k, and q·b_k is the same for every key of a query,
        # which softmax ignores: so the keys need no projection, only the Q queries do
        scores = (self.q(xq) @ self.k.weight) @ x.transpose(1, 2) / scale
        index = torch.arange(L, device=x.device)
        qi = index[first_query:]
        allowed = (episode[:, first_query:, None] == episode[:, None, :]) \
            & (index[None, None, :] <= qi[None, :, None]) & valid[:, None, :]
        allowed |= index[None, None, :] == qi[None, :, None]  # itself: no empty row
        alpha = torch.softmax(scores.masked_fill(~allowed, float("-inf")), dim=-1)
        # Residual on the raw state s_t (eq 5.3); positions only steer the attention.
        # Σ_j α_j v(x_j) = v(Σ_j α_j x_j), as each row of α sums to 1: Q projections, not L
        s_star = self.v(alpha @ x) + states[:, first_query:]
        return self.value(s_star).squeeze(-1), alpha


class SubgoalGenerator(nn.Module):
    """f_w (5.2.2, 5.3.1): 6 fully connected layers with a bottleneck, tanh in all of them.

    tanh also on the output, as the thesis says "in all layers to mimic the LSTM state
    encoder": the targets are LSTM hidden states, which lie in (−1, 1).
    """

    def __init__(self, dim: int = 512, goal_dim: int = 512,
                 widths: tuple[int, ...] = (512, 256, 64, 256, 512)):
        super().__init__()
        sizes = [dim + goal_dim, *widths, dim]
        layers: list[nn.Module] = []
        for a, b in zip(sizes[:-1], sizes[1:], strict=True):
            layers += [nn.Linear(a, b), Tanh()]
        self.net = nn.Sequential(*layers)

    def forward(self, s0: Tensor, g: Tensor) -> Tensor:
        """[s_0 : g] (B, dim + goal_dim) -> imagined sub-goal state (B, dim)."""
        return self.net(torch.cat([s0, g], dim=-1))


def generator_loss(gen: SubgoalGenerator, s0: Tensor, g: Tensor, target: Tensor) -> Tensor:
    """Smooth L1 between f_w([s_0 : g]) and the selected sub-goal, mean (eq 5.5)."""
    return F.smooth_l1_loss(gen(s0, g), target)


class SubgoalBuffer:
    """Replay buffer M of (s_0, g, ŝ) of one learner (Algorithm 1); trained on when full,
    then emptied."""

    def __init__(self, capacity: int = 32):
        self.capacity = capacity
        self._items: list[tuple[Tensor, Tensor, Tensor]] = []

    def add(self, s0: Tensor, g: Tensor, subgoal: Tensor) -> None:
        if self.full:
            raise RuntimeError("buffer is full: drain it before adding (Algorithm 1)")
        # Detached CPU copies: the buffer outlives the episode's graph and device.
        self._items.append(tuple(x.detach().to("cpu").clone() for x in (s0, g, subgoal)))

    @property
    def full(self) -> bool:
        return len(self._items) >= self.capacity

    def __len__(self) -> int:
        return len(self._items)

    def drain(self) -> tuple[Tensor, Tensor, Tensor]:
        """Stacked (S0, G, SUB), each (len, ·); the buffer is empty afterwards."""
        if not self._items:
            raise RuntimeError("buffer is empty")
        S0, G, SUB = (torch.stack(x) for x in zip(*self._items, strict=True))
        self._items = []
        return S0, G, SUB


class SuccessTracker:
    """ρ: success rate over the last ``window`` episodes (5.3.1: 100)."""

    def __init__(self, window: int = 100):
        self._recent: deque[bool] = deque(maxlen=window)

    def add(self, success: bool) -> None:
        self._recent.append(bool(success))

    @property
    def rate(self) -> float:
        return sum(self._recent) / len(self._recent) if self._recent else 0.0

    def __len__(self) -> int:
        return len(self._recent)


def noise_variance(rho: float, sigma2_max: float = 0.9) -> float:
    """σ² = max(σ²_max − ρ, 0) (eq 5.7)."""
    return max(sigma2_max - rho, 0.0)


def imagine(gen: SubgoalGenerator, s0: Tensor, g: Tensor, sigma2: float,
            generator: torch.Generator | None = None, noise: Tensor | None = None) -> Tensor:
    """I = f_w([s_0 : g]) + η, η ~ N(0, σ² I) (eq 5.6), detached.

    `noise` (standard normal, the shape of the output) is drawn from `generator` unless
    given (evaluation gives each episode its own stream). Detached because f_w learns only
    from its buffer (eq 5.5), never from the policy loss.
    """
    with torch.no_grad():
        return perturb(gen(s0, g), sigma2, generator, noise)


def perturb(out: Tensor, sigma2: float, generator: torch.Generator | None = None,
            noise: Tensor | None = None) -> Tensor:
    """out + η, η ~ N(0, σ² I): eq 5.6's noise on an imagined sub-goal (see `imagine`)."""
    if sigma2 < 0:
        raise ValueError("sigma2 must be >= 0")
    out = out.detach()
    if sigma2 > 0:
        if noise is None:
            noise = torch.randn(out.shape, generator=generator, dtype=out.dtype,
                                device="cpu" if generator is not None else out.device)
        out = out + math.sqrt(sigma2) * noise.to(out.device, out.dtype)
    return out


RANDOM_VARIANCE = 0.5
"""Ours-RND's s ~ N(0, 0.5 I) (table 5.3): a variance."""


def random_subgoal(z: Tensor) -> Tensor:
    """Ours-RND's sub-goal tanh(s), s = √0.5 z ~ N(0, 0.5 I), from standard normal z: values
    in (−1, 1) like f_w's, carrying nothing about the episode."""
    return torch.tanh(math.sqrt(RANDOM_VARIANCE) * z)


def train_generator(gen: SubgoalGenerator, optimizer: torch.optim.Optimizer,
                    batch: tuple[Tensor, Tensor, Tensor], epochs: int) -> tuple[float, float]:
    """Algorithm 1 on a full buffer: `epochs` passes, each one optimiser step per tuple
    (w ← w − β ∇_w smooth-L1(ŝ, f_w([s_0 : g]))), in buffer order. Returns the buffer's mean
    loss before (f_w has never seen these tuples: its prediction error on new successes)
    and after training."""
    s0, g, sub = (x.to(next(gen.parameters()).device) for x in batch)
    with torch.no_grad():
        before = float(generator_loss(gen, s0, g, sub))
    for _ in range(epochs):
        for i in range(len(s0)):
            optimizer.zero_grad(set_to_none=True)
            generator_loss(gen, s0[i:i + 1], g[i:i + 1], sub[i:i + 1]).backward()
            optimizer.step()
    with torch.no_grad():
        after = float(generator_loss(gen, s0, g, sub))
    return before, after


def select_subgoal(history: Tensor, alpha: Tensor, rule: str = "argmax") -> Tensor:
    """f_w's target from a successful episode's states s_0..s_T (T, dim) and the final step's
    attention α (T,): argmax: ŝ = s_t*, t* = argmax_t α_t (Algorithm 1); attended:
    ŝ = Σ_t α_t s_t (Ours-ATT)."""
    if alpha.shape != history.shape[:1]:
        raise ValueError(f"alpha {tuple(alpha.shape)} does not match history length")
    if rule == "argmax":
        return history[int(torch.argmax(alpha))]
    if rule == "attended":
        return alpha.to(history.dtype) @ history
    raise ValueError(f"no sub-goal target under rule {rule!r}; targets: argmax, attended")


def interval_subgoals(history: Tensor, alpha: Tensor, interval: int
                      ) -> list[tuple[Tensor, Tensor]]:
    """Ours-INT's f_w tuples from a successful episode's states s_0..s_T (T, dim) and the
    final step's attention α (T,): for each step t = 0, k, 2k, ... (k = `interval`) at
    which a sub-goal was imagined, (s_t, s_t*) with t* the step of maximal attention from
    t on (Algorithm 1's rule over the part of the episode still ahead of s_t)."""
    if interval < 1:
        raise ValueError(f"interval must be at least 1, got {interval}")
    if alpha.shape != history.shape[:1]:
        raise ValueError(f"alpha {tuple(alpha.shape)} does not match history length")
    return [(history[t], select_subgoal(history[t:], alpha[t:]))
            for t in range(0, len(history), interval)]
