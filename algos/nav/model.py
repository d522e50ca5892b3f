"""The navigation actor-critic: one network class, its parts switched on per method.

Backbone (every method, thesis 4.3.1 / 5.3.1): the frozen encoder's features and the
target's word vector, plus the previous action, feed an LSTM cell (512); the actor is one
linear layer over 6 actions (softmax). GloVe cannot be downloaded here, so word vectors
are learned (an embedding of every category name, mapped 300 -> 512 as in the thesis).

The visual input reads the feature shape of the cache: a flat vector goes through one
linear layer; a (C, H, W) map through a 1×1 convolution to `MAP_CHANNELS` channels (a
linear layer over each cell's channels, as SAVN's ``conv1``), ReLU, flattened, then one
linear layer. Graph parts see the map's mean over its cells.

Method parts:

- ``a3c-graph``: the prior graph encoded by a GCN is part of the LSTM input (scene priors).
- ``gve``: the critic is V = W1·Q + W2·h with Q the GTN encoding of the prior graph whose
  node features are the visual features ⊕ the object word vectors (eqs. 4.2-4.5).
- ``foresi``: the critic attends over the episode's past hidden states (eqs. 5.3-5.4); the
  actor also sees the imagined sub-goal I (eq. 5.6), made once per episode by f_w.
  ``foresi-att`` trains f_w on the attended average of the states instead (table 5.3's
  Ours-ATT); ``foresi-rnd`` has no f_w and sees a random sub-goal (Ours-RND);
  ``foresi-int`` imagines a new sub-goal every ``A3CParams.subgoal_interval`` steps, from
  that step's state (Ours-INT).
- ``savn``: a learned loss drives inner SGD steps on the backbone and actor during the
  episode (eq. 4.1); the critic and the learned loss are never adapted.

Every piece works on a batch of envs. SAVN's per-env adapted weights enter as `ctx`
(`savn.Deltas`): each linear map of the acting path is ``ctx.apply(name, x, base(x))``,
the shared weights' output plus that env's inner-step updates. `forward` dispatches on
``part`` so that `torch.func.functional_call` can run the acting path with a whole set
of (adapted) parameters, the dense one-env form of the same thing.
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
from algos.tanh import tanh
from navsim.catalog import CATEGORIES, CATEGORY_INDEX
from navsim.grid import ACTIONS

METHODS = ("random", "a3c", "a3c-graph", "gve", "savn", "savn-gve", "foresi", "savn-foresi",
           "foresi-att", "foresi-rnd", "foresi-int")
PARTS = {
    "random": frozenset(),
    "a3c": frozenset(),
    "a3c-graph": frozenset({"graph"}),
    "gve": frozenset({"gve"}),
    "savn": frozenset({"savn"}),
    "savn-gve": frozenset({"savn", "gve"}),
    "foresi": frozenset({"foresi"}),
    "savn-foresi": frozenset({"savn", "foresi"}),
    "foresi-att": frozenset({"foresi"}),
    "foresi-rnd": frozenset({"foresi"}),
    "foresi-int": frozenset({"foresi"}),
}
SUBGOAL_RULE = {"foresi-att": "attended", "foresi-rnd": "random"}
"""What f_w learns to imagine in ForeSI's ablations of table 5.3: the attention-weighted
average of the states (Ours-ATT, `foresi.select_subgoal`) or nothing, a random sub-goal in
f_w's place (Ours-RND, `foresi.random_subgoal`); every other ForeSI method imagines the
state of maximal attention ("argmax", Algorithm 1)."""
INTERVAL_METHODS = frozenset({"foresi-int"})
"""ForeSI methods that imagine again every `A3CParams.subgoal_interval` steps (table 5.3's
Ours-INT); the others imagine once, at the episode's first state."""
N_ACTIONS = len(ACTIONS)
NO_ACTION = N_ACTIONS  # the previous action at an episode's first step
HIDDEN = 512
FEATURES = 512  # the flat feature vector of today's caches (the default shape)
WORD_DIM = 300
MAP_CHANNELS = 32  # a spatial feature map is reduced to this many channels per cell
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


def check_feature_shape(shape) -> tuple[int, ...]:
    shape = tuple(int(s) for s in shape)
    if len(shape) not in (1, 3) or min(shape) < 1:
        raise ValueError(f"features must be a vector (D,) or a map (C, H, W), got {shape}")
    return shape


class NavNet(nn.Module):
    """Actor-critic for one method (see the module docstring)."""

    def __init__(self, method: str, prior: tuple[np.ndarray, list[int]] | None = None,
                 feature_shape: tuple[int, ...] = (FEATURES,)):
        super().__init__()
        self.method = check_method(method)
        self.parts = PARTS[method]
        self.feature_shape = check_feature_shape(feature_shape)
        if needs_prior(method) and prior is None:
            raise ValueError(f"method {method} needs the prior graph")
        channels = self.feature_shape[0]  # the graph parts' view of the features
        self.words = nn.Embedding(len(CATEGORIES), WORD_DIM)
        self.word_proj = nn.Linear(WORD_DIM, 512)
        if len(self.feature_shape) == 3:
            C, H, W = self.feature_shape
            self.visual_conv = nn.Linear(C, MAP_CHANNELS)  # a 1×1 conv over each cell
            self.visual = nn.Linear(MAP_CHANNELS * H * W, 256)
        else:
            self.visual = nn.Linear(channels, 256)
        self.goal = nn.Linear(512, 256)
        self.prev_action = nn.Embedding(N_ACTIONS + 1, 10)  # index NO_ACTION: none yet
        width = 256 + 256 + 10
        if prior is not None:
            self.register_buffer("nodes", torch.as_tensor(prior[1], dtype=torch.long))
        if "graph" in self.parts:
            self.graph = PriorGCN(prior[0], feat_dim=channels, word_dim=512, out_dim=256)
            width += 256
        self.lstm = nn.LSTMCell(width, HIDDEN)
        actor_in = HIDDEN
        self.subgoal_rule = SUBGOAL_RULE.get(method, "argmax") if "foresi" in self.parts \
            else None
        if "foresi" in self.parts:
            self.attention = AttentionCritic(HIDDEN)
            if self.subgoal_rule != "random":
                self.generator = SubgoalGenerator(HIDDEN, goal_dim=512)
            # σ² of eq 5.7 the policy was trained with (set at each checkpoint): evaluation
            # imagines with it, so the actor sees the sub-goals of its training
            self.register_buffer("noise_sigma2", torch.tensor(0.0))
            actor_in += HIDDEN
        else:
            self.critic = nn.Linear(HIDDEN, 1)
        if "gve" in self.parts:
            self.gve = GVEHead(prior[0], feat_dim=channels, word_dim=512, out_dim=512)
            self.gve_value = nn.Linear(512, 1, bias=False)  # W1 of eq. 4.5 (W2 = critic)
        self.actor = nn.Linear(actor_in, N_ACTIONS)
        if "savn" in self.parts:
            self.learned_loss = LearnedLoss(HIDDEN, N_ACTIONS)

    @property
    def device(self) -> torch.device:
        return self.actor.weight.device

    # ---- the linear maps SAVN adapts ----------------------------------------------------
    def adapted_maps(self) -> dict[str, tuple[str, str | None, int, int]]:
        """name -> (weight, bias or None, in, out) of every map of the acting path, in the
        ``x @ W`` orientation (`savn.Deltas` keeps per-env updates of each)."""
        maps = {"words": ("words.weight", None, len(CATEGORIES), WORD_DIM),
                "word_proj": ("word_proj.weight", "word_proj.bias", WORD_DIM, 512),
                "goal": ("goal.weight", "goal.bias", 512, 256),
                "visual": ("visual.weight", "visual.bias", self.visual.in_features, 256),
                "prev_action": ("prev_action.weight", None, N_ACTIONS + 1, 10),
                "lstm_ih": ("lstm.weight_ih", "lstm.bias_ih", self.lstm.input_size, 4 * HIDDEN),
                "lstm_hh": ("lstm.weight_hh", "lstm.bias_hh", HIDDEN, 4 * HIDDEN),
                "actor": ("actor.weight", "actor.bias", self.actor.in_features, N_ACTIONS)}
        if len(self.feature_shape) == 3:
            maps["visual_conv"] = ("visual_conv.weight", "visual_conv.bias",
                                   self.feature_shape[0], MAP_CHANNELS)
        if "graph" in self.parts:
            raise NotImplementedError("SAVN does not adapt the graph branch")
        return maps

    def _lin(self, name, layer: nn.Linear, x, ctx):
        y = layer(x)
        return y if ctx is None else ctx.apply(name, x, y)

    def _emb(self, name, table: nn.Embedding, index, ctx):
        y = table(index)
        if ctx is None:
            return y
        return ctx.apply(name, F.one_hot(index, table.num_embeddings).to(y.dtype), y)

    # ---- pieces ---------------------------------------------------------------------
    def word_vectors(self, categories: torch.Tensor, ctx=None) -> torch.Tensor:
        return F.relu(self._lin("word_proj", self.word_proj,
                                self._emb("words", self.words, categories, ctx), ctx))

    def goal_input(self, target: torch.Tensor, ctx=None) -> torch.Tensor:
        """The target's part of the LSTM input [B, 256] (constant over an episode)."""
        return F.relu(self._lin("goal", self.goal, self.word_vectors(target, ctx), ctx))

    def goal_table(self) -> torch.Tensor:
        """`goal_input` of every category [n_categories, 256]: one call per rollout instead
        of one per step (without SAVN's per-env weights the input depends on the target
        only)."""
        return self.goal_input(torch.arange(len(CATEGORIES), device=self.device))

    def pooled(self, features: torch.Tensor) -> torch.Tensor:
        """The features as one vector per sample (a map's mean over its cells)."""
        return features.mean((2, 3)) if features.ndim == 4 else features

    def visual_input(self, features, ctx=None, drop=None):
        """relu(visual(features)) [B, 256], times the dropout mask `drop` in training."""
        x = features
        if len(self.feature_shape) == 3:  # (B, C, H, W) -> per cell (B, HW, C) -> C'
            cells = x.flatten(2).transpose(1, 2)
            x = F.relu(self._lin("visual_conv", self.visual_conv, cells, ctx)).flatten(1)
        v = F.relu(self._lin("visual", self.visual, x, ctx))
        return v if drop is None else v * drop

    def lstm_input(self, features, target, prev_action, goal=None, ctx=None, drop=None):
        if goal is None:
            goal = self.goal_input(target, ctx)
        x = [self.visual_input(features, ctx, drop), goal,
             self._emb("prev_action", self.prev_action, prev_action, ctx)]
        if "graph" in self.parts:
            x.append(self.graph_input(features))
        return torch.cat(x, dim=1)

    def graph_input(self, features):
        """The scene-prior GCN's part of the LSTM input [B, 256] (``a3c-graph``)."""
        return self.graph(self.pooled(features), self.word_vectors(self.nodes))

    def cell(self, x, h, c, ctx=None):
        """One LSTM cell step (torch's gate order i, f, g, o)."""
        m = self.lstm
        if ctx is None:
            return m(x, (h, c))
        gates = self._lin("lstm_ih", _Affine(m.weight_ih, m.bias_ih), x, ctx) \
            + self._lin("lstm_hh", _Affine(m.weight_hh, m.bias_hh), h, ctx)
        i, f, g, o = gates.chunk(4, 1)
        c = torch.sigmoid(f) * c + torch.sigmoid(i) * tanh(g)
        return torch.sigmoid(o) * tanh(c), c

    def step(self, features, target, prev_action, h, c, goal=None, ctx=None, drop=None,
             chain=None):
        """The recurrent state after one observation: (h, c), each [B, 512]. With a
        `lstm_chain.Chain` (and no per-env weights) the step is chained when autograd
        records it: the same state, its weight gradients taken once per chain."""
        if chain is not None and ctx is None and chain.active(h):
            return self._chained_step(features, target, prev_action, h, c, chain, drop)
        return self.cell(self.lstm_input(features, target, prev_action, goal, ctx, drop),
                         h, c, ctx)

    def _chained_step(self, features, target, prev_action, h, c, chain, drop):
        """`step` through the chain. The target's and the previous action's inputs take
        a few values only, so their share of the gates is multiplied once per chain for
        every category and action (`Chain.tables`) and looked up per step; the visual
        input (and the graph's) goes through the gate weights' other columns."""
        m = self.lstm
        if chain.tables is None:
            w, cols = m.weight_ih, _input_columns(self)
            goal = self.goal_table() @ w[:, cols["goal"]].t()
            prev = self.prev_action.weight @ w[:, cols["prev"]].t()
            chain.tables = (goal, prev, w[:, cols["step"]].contiguous())
        goal, prev, w_step = chain.tables
        x = self.visual_input(features, None, drop)
        if "graph" in self.parts:
            x = torch.cat([x, self.graph_input(features)], dim=1)
        return chain.step(x, goal[target] + prev[prev_action], h, c, w_step, m.weight_hh,
                          m.bias_ih, m.bias_hh)

    def logits(self, h, subgoal=None, ctx=None):
        """Action logits [B, 6] from the state (and ForeSI's imagined sub-goal)."""
        x = h if subgoal is None else torch.cat([h, subgoal], dim=1)
        return self._lin("actor", self.actor, x, ctx)

    def values(self, hidden, features):
        """V of states [N] from their hidden states [N, 512] and features [N, ...]
        (not ForeSI's: its critic attends over the episode, `foresi.episode_values`)."""
        v = self.critic(hidden).reshape(-1)
        if "gve" in self.parts:
            v = v + self.gve.readout(self.pooled(features), self.word_vectors(self.nodes),
                                     self.gve_value.weight).reshape(-1)
        return v

    def forward(self, *args, part: str = "step"):
        if part == "step":
            return self.step(*args)
        if part == "logits":
            return self.logits(*args)
        if part == "values":
            return self.values(*args)
        raise ValueError(f"unknown part {part!r}")

    def initial_state(self, batch: int = 1) -> tuple[torch.Tensor, torch.Tensor]:
        z = torch.zeros(batch, HIDDEN, device=self.device)
        return z, z.clone()


def _input_columns(model: NavNet) -> dict[str, list[int] | slice]:
    """Columns of the LSTM input (`lstm_input`'s order: visual, target, previous action,
    graph) that are the target's, the previous action's and the rest (per step)."""
    v = model.visual.out_features
    g = v + model.goal.out_features
    p = g + model.prev_action.embedding_dim
    step = list(range(v)) + list(range(p, model.lstm.input_size))
    return {"goal": slice(v, g), "prev": slice(g, p),
            "step": slice(0, v) if p == model.lstm.input_size else step}


class _Affine:
    """A weight and bias used like an `nn.Linear` (the LSTM cell's two halves)."""

    def __init__(self, weight, bias):
        self.weight, self.bias = weight, bias

    def __call__(self, x):
        return F.linear(x, self.weight, self.bias)


def build_model(method: str, prior_path: str | Path | None, seed: int,
                feature_shape: tuple[int, ...] = (FEATURES,)) -> NavNet | None:
    """The model of `method` initialised from `seed` (None for `random`)."""
    if check_method(method) == "random":
        return None
    prior = load_prior(prior_path) if needs_prior(method) else None
    torch.manual_seed(seed)
    return NavNet(method, prior, feature_shape)
