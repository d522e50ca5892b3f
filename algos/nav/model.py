"""The navigation actor-critic: one network class, its parts switched on per method.

Backbone (every method, thesis 4.3.1 / 5.3.1): the frozen encoder's 512-d features and the
target's word vector, plus the previous action, feed an LSTMCell(512); the actor is one
linear layer over 6 actions (softmax). GloVe cannot be downloaded here, so word vectors
are learned (an embedding of every category name, mapped 300 -> 512 as in the thesis).

Method parts:

- ``a3c-graph``: the prior graph encoded by a GCN is part of the LSTM input (scene priors).
- ``gve``: the critic is V = W1·Q + W2·h with Q the GTN encoding of the prior graph whose
  node features are the visual features ⊕ the object word vectors (eqs. 4.2-4.5).
- ``foresi``: the critic attends over the episode's past hidden states (eqs. 5.3-5.4); the
  actor also sees the imagined sub-goal I (eq. 5.6), made once per episode by f_w.
- ``savn``: a learned loss drives inner SGD steps on the backbone and actor during the
  episode (eq. 4.1); the critic and the learned loss are never adapted.

``forward`` dispatches on ``part`` so that `torch.func.functional_call` can run the
acting path with SAVN's adapted parameters.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from algos.nav.foresi import AttentionCritic, SubgoalGenerator
from algos.nav.graph import GVEHead, PriorGCN
from algos.nav.savn import LearnedLoss
from navsim.catalog import CATEGORIES, CATEGORY_INDEX
from navsim.grid import ACTIONS

METHODS = ("random", "a3c", "a3c-graph", "gve", "savn", "savn-gve", "foresi", "savn-foresi")
PARTS = {
    "random": frozenset(),
    "a3c": frozenset(),
    "a3c-graph": frozenset({"graph"}),
    "gve": frozenset({"gve"}),
    "savn": frozenset({"savn"}),
    "savn-gve": frozenset({"savn", "gve"}),
    "foresi": frozenset({"foresi"}),
    "savn-foresi": frozenset({"savn", "foresi"}),
}
N_ACTIONS = len(ACTIONS)
HIDDEN = 512
FEATURES = 512
WORD_DIM = 300
# names of parameters SAVN's inner loop leaves alone: the critic side and the learned loss
CRITIC_PREFIXES = ("critic", "gve", "attention", "learned_loss", "generator")


def check_method(method: str) -> str:
    if method not in METHODS:
        raise ValueError(f"unknown method {method!r}; valid choices: {', '.join(METHODS)}")
    return method


def needs_prior(method: str) -> bool:
    return bool(PARTS[check_method(method)] & {"graph", "gve"})


def load_prior(path: str | Path) -> tuple[np.ndarray, list[int]]:
    """The co-location adjacency (n, n, C) and its nodes' category indices."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"no prior graph at {path}; build it with `oih nav prior build`")
    try:
        with np.load(path) as data:
            A = data["adjacency"].astype(np.float32)
            names = [str(c) for c in data["categories"]]
    except (OSError, KeyError, ValueError) as exc:
        raise ValueError(f"prior graph {path} is corrupt: {exc}") from None
    unknown = [n for n in names if n not in CATEGORY_INDEX]
    if unknown or A.shape[:2] != (len(names), len(names)):
        raise ValueError(f"prior graph {path} does not match the catalogue "
                         f"({unknown[:1] or A.shape})")
    return A, [CATEGORY_INDEX[n] for n in names]


class NavNet(nn.Module):
    """Actor-critic for one method (see the module docstring)."""

    def __init__(self, method: str, prior: tuple[np.ndarray, list[int]] | None = None):
        super().__init__()
        self.method = check_method(method)
        self.parts = PARTS[method]
        if needs_prior(method) and prior is None:
            raise ValueError(f"method {method} needs the prior graph")
        self.words = nn.Embedding(len(CATEGORIES), WORD_DIM)
        self.word_proj = nn.Linear(WORD_DIM, 512)
        self.visual = nn.Linear(FEATURES, 256)
        self.goal = nn.Linear(512, 256)
        self.prev_action = nn.Embedding(N_ACTIONS + 1, 10)  # index N_ACTIONS: no action yet
        width = 256 + 256 + 10
        if prior is not None:
            self.register_buffer("nodes", torch.as_tensor(prior[1], dtype=torch.long))
        if "graph" in self.parts:
            self.graph = PriorGCN(prior[0], feat_dim=FEATURES, word_dim=512, out_dim=256)
            width += 256
        self.lstm = nn.LSTM(width, HIDDEN)  # stepped one cell at a time, replayed whole
        actor_in = HIDDEN
        if "foresi" in self.parts:
            self.attention = AttentionCritic(HIDDEN)
            self.generator = SubgoalGenerator(HIDDEN, goal_dim=512)
            actor_in += HIDDEN
        else:
            self.critic = nn.Linear(HIDDEN, 1)
        if "gve" in self.parts:
            self.gve = GVEHead(prior[0], feat_dim=FEATURES, word_dim=512, out_dim=512)
            self.gve_value = nn.Linear(512, 1, bias=False)  # W1 of eq. 4.5 (W2 = critic)
        self.actor = nn.Linear(actor_in, N_ACTIONS)
        if "savn" in self.parts:
            self.learned_loss = LearnedLoss(HIDDEN, N_ACTIONS)

    # ---- pieces ---------------------------------------------------------------------
    def word_vectors(self, categories: torch.Tensor) -> torch.Tensor:
        return F.relu(self.word_proj(self.words(categories)))

    def initial_state(self, batch: int = 1) -> tuple[torch.Tensor, torch.Tensor]:
        z = torch.zeros(batch, HIDDEN)
        return z, z.clone()

    def forward(self, *args, part: str = "encode"):
        if part == "encode":
            return self._encode(*args)
        if part == "act":
            return self._act(*args)
        if part == "values":
            return self._values(*args)
        raise ValueError(f"unknown part {part!r}")

    def _inputs(self, features, target, prev_action, goal=None):
        if goal is None:  # acting passes the episode's goal input, computed once
            goal = self.goal_input(target)
        x = [F.relu(self.visual(features)), goal, self.prev_action(prev_action)]
        if "graph" in self.parts:
            x.append(self.graph(features, self.word_vectors(self.nodes)))
        return torch.cat(x, dim=1)

    def goal_input(self, target):
        """The target's part of the LSTM input (constant over an episode)."""
        return F.relu(self.goal(self.word_vectors(target)))

    def _encode(self, features, target, prev_action, h, c, goal=None):
        """The recurrent state after one observation: (h, c), each [B, 512]."""
        m = self.lstm
        return torch._VF.lstm_cell(self._inputs(features, target, prev_action, goal), (h, c),
                                   m.weight_ih_l0, m.weight_hh_l0, m.bias_ih_l0, m.bias_hh_l0)

    def replay(self, features, target, prev_action, batch: int = 1):
        """Hidden states of whole episodes from their inputs [T*B, ...] (time-major; B episodes
        padded at the end) in one sequence call, [T, B, 512]:
        the same values as stepping, with the weight gradients of all steps computed at once
        (per-step rank-1 gradients are what makes batch-1 BPTT slow on a CPU)."""
        x = self._inputs(features, target, prev_action)
        out, _ = self.lstm(x.reshape(-1, batch, x.shape[1]))
        return out

    def _act(self, h, subgoal=None):
        """Action logits [B, 6] from the state (and ForeSI's imagined sub-goal)."""
        return self.actor(h if subgoal is None else torch.cat([h, subgoal], dim=1))

    def _values(self, hidden, features, target):
        """V for every step of an episode at once: hidden [T, 512], features [T, 512]."""
        if "foresi" in self.parts:
            values, _ = self.attention.forward_all(hidden)
            return values.reshape(-1)
        v = self.critic(hidden).reshape(-1)
        if "gve" in self.parts:
            q = self.gve(features, self.word_vectors(self.nodes))
            v = v + self.gve_value(q).reshape(-1)
        return v


def build_model(method: str, prior_path: str | Path | None, seed: int) -> NavNet | None:
    """The model of `method` initialised from `seed` (None for `random`)."""
    if check_method(method) == "random":
        return None
    prior = load_prior(prior_path) if needs_prior(method) else None
    torch.manual_seed(seed)
    return NavNet(method, prior)
